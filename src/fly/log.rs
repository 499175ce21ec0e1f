//! The flight log: MCAP with JSON messages and a JSON Schema per channel, readable by Foxglove.
//!
//! The log is written to `FILE.part` as it goes (chunks finished every two seconds, so a crash
//! loses at most that much; `mcap recover` or Foxglove reads a `.part`), and renamed to `FILE`
//! when the run ends. Every message carries `t`, the vehicle time in seconds; the MCAP log time
//! is the wall time at which `fly` started plus the vehicle time elapsed since, so a rehearsal
//! at `sim --speedup 10` has the same timeline as the flight it stands for. Channels are listed
//! in docs/tools/fly.md.

use crate::error::{Error, Result};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A JSON Schema property: name, type, description.
type Prop = (&'static str, &'static str, &'static str);

/// Each topic, its schema name and its properties.
const TOPICS: &[(&str, &str, &[Prop])] = &[
    (
        "/fly/tracking",
        "fly.Tracking",
        &[
            ("t", "number", "vehicle time, s"),
            ("path", "integer", "path index"),
            (
                "s",
                "number",
                "arc length of the spray point along the flown line, m",
            ),
            ("u", "number", "arc length along the painted points, m"),
            (
                "cross_track",
                "number",
                "cross-track error of the spray point, m, + left of travel",
            ),
            ("distance_error", "number", "wall distance minus standoff, m"),
            ("speed", "number", "speed along the path, m/s"),
            ("wall_distance", "number", "wall distance estimate, m"),
            ("x", "number", "position x, wall frame, m"),
            ("y", "number", "position y, m"),
            ("d", "number", "position d (from the wall), m"),
            ("paint_x", "number", "spray point x, m"),
            ("paint_y", "number", "spray point y, m"),
            ("valve", "boolean", "valve commanded open"),
        ],
    ),
    (
        "/fly/setpoint",
        "fly.Setpoint",
        &[
            ("t", "number", "vehicle time, s"),
            ("kind", "string", "velocity or position"),
            ("x", "number", "position target x, wall frame, m"),
            ("y", "number", "position target y, m"),
            ("d", "number", "position target d, m"),
            ("vx", "number", "velocity target along x, m/s"),
            ("vy", "number", "velocity target along y, m/s"),
            ("vd", "number", "velocity target along d, m/s"),
        ],
    ),
    (
        "/fly/estimate",
        "fly.Estimate",
        &[
            ("t", "number", "vehicle time, s"),
            ("x", "number", "position x, wall frame, m"),
            ("y", "number", "position y, m"),
            ("d", "number", "position d, m"),
            ("vx", "number", "velocity x, m/s"),
            ("vy", "number", "velocity y, m/s"),
            ("vd", "number", "velocity d, m/s"),
            ("wall_distance", "number", "wall distance used, m"),
            ("lidar", "number", "raw LiDAR distance, m"),
            ("age", "number", "age of the position, s"),
        ],
    ),
    (
        "/fly/valve",
        "fly.Valve",
        &[
            ("t", "number", "vehicle time, s"),
            ("command", "string", "open or close (commands sent)"),
            ("pwm", "integer", "servo PWM sent, µs"),
            (
                "event",
                "string",
                "paint started / paint stopped (measured after the latency)",
            ),
            ("path", "integer", "path index"),
            ("from", "number", "painted interval start, m"),
            ("to", "number", "painted interval end, m"),
            ("at", "number", "where paint started, m"),
        ],
    ),
    (
        "/fly/events",
        "fly.Event",
        &[
            ("t", "number", "vehicle time, s"),
            ("level", "string", "info, action, warning or end"),
            ("text", "string", "what happened"),
        ],
    ),
    (
        "/fly/battery",
        "fly.Battery",
        &[
            ("t", "number", "vehicle time, s"),
            ("voltage", "number", "V"),
            ("current", "number", "A"),
            ("remaining", "number", "percent"),
            ("cell", "number", "V a cell, under load"),
        ],
    ),
    (
        "/fly/paint",
        "fly.Paint",
        &[
            ("t", "number", "vehicle time, s"),
            ("used_g", "number", "grams sprayed this flight"),
            ("left_g", "number", "grams left in the can"),
        ],
    ),
    (
        "/fly/state",
        "fly.State",
        &[
            ("t", "number", "vehicle time, s"),
            (
                "paths",
                "object",
                "the state file's paths: painted intervals, retries, skips",
            ),
        ],
    ),
    (
        "/fly/vehicle",
        "fly.Vehicle",
        &[
            ("t", "number", "vehicle time, s"),
            ("mode", "string", "flight mode from the heartbeat"),
            ("armed", "boolean", "armed"),
        ],
    ),
    (
        "/fly/wind",
        "fly.Wind",
        &[
            ("t", "number", "vehicle time, s"),
            ("x", "number", "the wind's estimated push along the wall, m/s²"),
            (
                "d",
                "number",
                "the wind's estimated push away from the wall (negative: towards it), m/s²",
            ),
            (
                "lean",
                "number",
                "the thrust's horizontal acceleration, smoothed over 1 s, m/s²",
            ),
            (
                "push",
                "number",
                "what --max-wind-push is compared with: the larger of the push and the lean, m/s²",
            ),
        ],
    ),
    (
        "/fly/statustext",
        "fly.StatusText",
        &[
            ("t", "number", "vehicle time, s"),
            ("severity", "string", "MAVLink severity"),
            ("text", "string", "the autopilot's text"),
        ],
    ),
];

/// Foxglove's log message schema, so that events show in its Log panel.
const FOXGLOVE_LOG: &str = r#"{"title":"foxglove.Log","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"level":{"type":"integer","description":"1 debug, 2 info, 3 warning, 4 error, 5 fatal"},"message":{"type":"string"},"name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer"}}}"#;

/// An open flight log.
pub struct FlightLog {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: BTreeMap<&'static str, u16>,
    log_channel: u16,
    part: PathBuf,
    path: PathBuf,
    start_ns: u64,
    t0: Option<f64>,
    sequence: u32,
    last_flush: f64,
}

impl std::fmt::Debug for FlightLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlightLog")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

fn mcap_err(path: &Path, e: mcap::McapError) -> Error {
    Error::Runtime(format!("{}: flight log: {e}", path.display()))
}

impl FlightLog {
    /// Starts a log that will be `path` when finished.
    pub fn create(path: &Path) -> Result<FlightLog> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        let file = File::create(&part).map_err(|e| Error::io(path, e))?;
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(format!("muralist fly {}", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(BufWriter::new(file)).map_err(|e| mcap_err(path, e))?;
        let mut channels = BTreeMap::new();
        for (topic, name, props) in TOPICS {
            let mut p = serde_json::Map::new();
            for (k, ty, desc) in *props {
                p.insert((*k).into(), json!({"type": ty, "description": desc}));
            }
            let schema = json!({"title": name, "type": "object", "properties": p});
            let sid = w
                .add_schema(name, "jsonschema", schema.to_string().as_bytes())
                .map_err(|e| mcap_err(path, e))?;
            let cid = w
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(|e| mcap_err(path, e))?;
            channels.insert(*topic, cid);
        }
        let sid = w
            .add_schema("foxglove.Log", "jsonschema", FOXGLOVE_LOG.as_bytes())
            .map_err(|e| mcap_err(path, e))?;
        let log_channel = w
            .add_channel(sid, "/log", "json", &BTreeMap::new())
            .map_err(|e| mcap_err(path, e))?;
        let start_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Ok(FlightLog {
            writer: Some(w),
            channels,
            log_channel,
            part,
            path: path.to_path_buf(),
            start_ns,
            t0: None,
            sequence: 0,
            last_flush: 0.0,
        })
    }

    fn time_ns(&mut self, t: f64) -> u64 {
        let t0 = *self.t0.get_or_insert(t);
        self.start_ns + ((t - t0).max(0.0) * 1e9) as u64
    }

    fn put(&mut self, channel: u16, t: f64, data: &[u8]) -> Result<()> {
        let ns = self.time_ns(t);
        self.sequence += 1;
        let seq = self.sequence;
        let path = self.path.clone();
        if let Some(w) = self.writer.as_mut() {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: seq,
                    log_time: ns,
                    publish_time: ns,
                },
                data,
            )
            .map_err(|e| mcap_err(&path, e))?;
            if t - self.last_flush > 2.0 {
                self.last_flush = t;
                w.flush().map_err(|e| mcap_err(&path, e))?;
            }
        }
        Ok(())
    }

    /// Writes a record on `topic` at vehicle time `t` (adds `t` to it).
    pub fn write(&mut self, topic: &str, t: f64, mut value: Value) -> Result<()> {
        let Some(&ch) = self.channels.get(topic) else {
            return Ok(());
        };
        if let Value::Object(m) = &mut value {
            m.insert("t".into(), json!(t));
        }
        let events = topic == "/fly/events";
        let text = value.get("text").and_then(|v| v.as_str()).map(str::to_string);
        let level = value
            .get("level")
            .and_then(|v| v.as_str())
            .unwrap_or("info")
            .to_string();
        self.put(ch, t, value.to_string().as_bytes())?;
        if events && let Some(text) = text {
            let ns = self.time_ns(t);
            let lvl = match level.as_str() {
                "warning" => 3,
                "end" => 2,
                _ => 2,
            };
            let rec = json!({"timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
                             "level": lvl, "message": text, "name": "fly", "file": "", "line": 0});
            let ch = self.log_channel;
            self.put(ch, t, rec.to_string().as_bytes())?;
        }
        Ok(())
    }

    /// Finishes the file and renames it into place.
    pub fn finish(&mut self) -> Result<()> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| mcap_err(&self.path, e))?;
            let buf = w.into_inner();
            let file = buf
                .into_inner()
                .map_err(|e| Error::io(&self.path, e.into_error()))?;
            file.sync_all().map_err(|e| Error::io(&self.path, e))?;
            std::fs::rename(&self.part, &self.path).map_err(|e| Error::io(&self.path, e))?;
        }
        Ok(())
    }

    /// The final file name.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Reads every message of an MCAP file: (topic, schema name, JSON value).
pub fn read(bytes: &[u8]) -> Result<Vec<(String, String, Value)>> {
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(bytes).map_err(|e| Error::Runtime(format!("not an MCAP file: {e}")))? {
        let m = m.map_err(|e| Error::Runtime(format!("MCAP: {e}")))?;
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        let v: Value =
            serde_json::from_slice(&m.data).map_err(|e| Error::Runtime(format!("MCAP message: {e}")))?;
        out.push((m.channel.topic.clone(), schema, v));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_is_renamed_into_place_and_reads_back_with_schemas() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("flight.mcap");
        let mut log = FlightLog::create(&p).unwrap();
        log.write("/fly/valve", 10.0, json!({"command": "open", "path": 3}))
            .unwrap();
        log.write("/fly/events", 10.5, json!({"level": "warning", "text": "gust"}))
            .unwrap();
        log.write("/nope", 11.0, json!({})).unwrap();
        assert!(!p.exists(), "only the .part exists while flying");
        log.finish().unwrap();
        assert!(p.exists());
        let msgs = read(&std::fs::read(&p).unwrap()).unwrap();
        assert_eq!(msgs.len(), 3);
        assert_eq!(msgs[0].0, "/fly/valve");
        assert_eq!(msgs[0].1, "fly.Valve");
        assert_eq!(msgs[0].2["t"], 10.0);
        assert_eq!(msgs[2].1, "foxglove.Log");
        assert_eq!(msgs[2].2["message"], "gust");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
