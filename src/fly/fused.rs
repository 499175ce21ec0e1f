//! `fly --sensors real`: fly's pose from the drone's own sensors ([`crate::fusion::sensors`]:
//! `track`'s signed camera fixes over Wi-Fi and the backup radio, the X4 LiDAR, fused with the
//! autopilot's velocity) as a [`PoseSource`], and the same fusion fed in lock-step by the
//! simulated chain ([`crate::fusion::chain`]) for the closed-loop benchmark.
//!
//! The position fix is stamped with the last camera fix's capture time (on the vehicle clock), so
//! fly judges it stale exactly as it judges the autopilot's; its value is the fused estimate now
//! carried back to that time, so [`Fix::at`] gives the estimate now. The wall fix is the fused
//! distance, stamped with the last LiDAR revolution. Link switches, the LiDAR falling silent and
//! rejected frames are [`PoseSource::events`]: fly logs and speaks them.

use super::source::{Fix, PoseSource, WallFix};
use super::telemetry::Telemetry;
use crate::fusion::sensors::{FusedCore, FusedSensors};
use crate::mav::dialect::MavMessage;
use crate::mav::frame::WallFrame;
use std::sync::{Arc, Mutex};

/// Feeds the vehicle's velocity and attitude into the core.
fn feed(core: &mut FusedCore, frame: &WallFrame, now: f64, msg: &MavMessage, tel: &Telemetry) {
    match msg {
        MavMessage::LOCAL_POSITION_NED(_) => {
            if let Some((t, p)) = tel.position {
                core.velocity(t.min(now), frame.vec_from_ned(p.vel));
            }
        }
        MavMessage::ATTITUDE(_) => {
            if let Some((_, a)) = tel.attitude {
                core.attitude(a);
            }
        }
        _ => {}
    }
}

/// The position and wall fixes of the core's estimate at `now`.
fn fixes(core: &FusedCore, now: f64) -> (Option<Fix>, Option<WallFix>) {
    let Some(e) = core.estimate(now) else {
        return (None, None);
    };
    let age = (now - e.camera_t).max(0.0);
    let fix = Fix {
        t: e.camera_t,
        pos: [
            e.pos[0] - e.vel[0] * age,
            e.pos[1] - e.vel[1] * age,
            e.pos[2] - e.vel[2] * age,
        ],
        vel: e.vel,
    };
    let wall = match (e.lidar_t, core.last_lidar()) {
        (Some(t), Some((_, d))) => Some(WallFix {
            t,
            distance: e.pos[2],
            sensor: Some(d),
        }),
        _ => None,
    };
    (Some(fix), wall)
}

fn take_events(core: &mut FusedCore) -> Vec<(bool, String)> {
    core.events().into_iter().map(|e| (e.warning, e.text)).collect()
}

/// The fused sensors as fly's pose source.
#[derive(Debug)]
pub struct FusedPose {
    sensors: FusedSensors,
    frame: WallFrame,
    fix: Option<Fix>,
    wall: Option<WallFix>,
}

impl FusedPose {
    /// A source on opened sensors, the wall frame placed by `frame`.
    pub fn new(sensors: FusedSensors, frame: WallFrame) -> FusedPose {
        FusedPose {
            sensors,
            frame,
            fix: None,
            wall: None,
        }
    }

    /// The sensors (their counts, for the summary).
    pub fn sensors(&self) -> &FusedSensors {
        &self.sensors
    }

    /// One line for the operator: where the fixes and the LiDAR come from.
    pub fn describe(&self) -> String {
        self.sensors.describe()
    }
}

impl PoseSource for FusedPose {
    fn name(&self) -> &'static str {
        "fused"
    }

    fn on_message(&mut self, now: f64, msg: &MavMessage, tel: &Telemetry) {
        feed(self.sensors.core_mut(), &self.frame, now, msg, tel);
    }

    fn poll(&mut self, now: f64, to_vehicle: &mut Vec<MavMessage>) {
        self.sensors.poll(now, to_vehicle);
        (self.fix, self.wall) = fixes(self.sensors.core(), now);
    }

    fn position(&self) -> Option<Fix> {
        self.fix
    }

    fn wall(&self) -> Option<WallFix> {
        self.wall
    }

    fn has_wall_sensor(&self) -> bool {
        self.sensors.has_lidar()
    }

    fn events(&mut self) -> Vec<(bool, String)> {
        take_events(self.sensors.core_mut())
    }
}

/// A core shared with whoever feeds it measurements (the lock-step chain) as fly's pose source.
#[derive(Debug, Clone)]
pub struct SharedPose {
    /// The core.
    pub core: Arc<Mutex<FusedCore>>,
    frame: WallFrame,
    fix: Option<Fix>,
    wall: Option<WallFix>,
}

impl SharedPose {
    /// A source on `core`.
    pub fn new(core: Arc<Mutex<FusedCore>>, frame: WallFrame) -> SharedPose {
        SharedPose {
            core,
            frame,
            fix: None,
            wall: None,
        }
    }
}

impl PoseSource for SharedPose {
    fn name(&self) -> &'static str {
        "fused"
    }

    fn on_message(&mut self, now: f64, msg: &MavMessage, tel: &Telemetry) {
        let mut c = self.core.lock().expect("the core is not poisoned");
        feed(&mut c, &self.frame, now, msg, tel);
    }

    fn poll(&mut self, now: f64, to_vehicle: &mut Vec<MavMessage>) {
        let mut c = self.core.lock().expect("the core is not poisoned");
        c.update(now, to_vehicle);
        (self.fix, self.wall) = fixes(&c, now);
    }

    fn position(&self) -> Option<Fix> {
        self.fix
    }

    fn wall(&self) -> Option<WallFix> {
        self.wall
    }

    fn has_wall_sensor(&self) -> bool {
        true
    }

    fn events(&mut self) -> Vec<(bool, String)> {
        take_events(&mut self.core.lock().expect("the core is not poisoned"))
    }
}

/// The closed-loop benchmark (`make bench`, benches/localization.rs): the same flights in
/// 4 m/s wind with 2 m/s gusts, fly on the sim's ideal estimate (the autopilot's) and on the
/// real chain (camera + LiDAR, calibrated from the rendered photo), in lock-step, scored.
pub mod closed_loop {
    use super::SharedPose;
    use crate::doc::Document;
    use crate::fly::mission::{Executive, Options, Outcome};
    use crate::fly::run::LockStep;
    use crate::fly::run::accuracy::bench_plan;
    use crate::fly::run::testing::sim_config;
    use crate::fly::source::{AutopilotPose, PoseSource, WallDistance};
    use crate::fly::state::State;
    use crate::fusion::chain::Chain;
    use crate::fusion::sensors::{Config as FusedConfig, FusedCore};
    use crate::sim::devices::Options as SensorOptions;
    use crate::sim::{Config, Sim};
    use std::sync::{Arc, Mutex};

    /// One flight's figures.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Flight {
        /// Every path painted and landed without a crash.
        pub finished: bool,
        /// Painted cross-track RMS (score), m.
        pub cross_track_rms: f64,
        /// Its 95th percentile, m.
        pub cross_track_p95: f64,
        /// Coverage (score), 0-1.
        pub coverage: f64,
        /// The estimate fly flew on against the truth while airborne: horizontal (x, y) RMS, m.
        pub estimate_rms: f64,
        /// Its 95th percentile, m.
        pub estimate_p95: f64,
        /// Wall distance error RMS, m.
        pub distance_rms: f64,
        /// Camera frames, fixes (real chain only).
        pub frames: (u64, u64),
        /// How the flight ended.
        pub ending: String,
    }

    fn percentile(v: &mut [f64], q: f64) -> f64 {
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    }

    /// Flies `doc` in `wind` m/s with gusts of standard deviation `gust` m/s on the ideal
    /// estimate or the real chain; `sensors` gives the camera and markers (its defaults: the
    /// 1280x1024 camera 10 m out).
    pub fn fly(
        doc: &Document,
        wind: f64,
        gust: f64,
        seed: u64,
        real: bool,
        sensors: &SensorOptions,
    ) -> Flight {
        let cfg = Config {
            wind: [wind, 0.0, 0.0],
            gust,
            seed,
            ..sim_config()
        };
        let opts = Options {
            yes: true,
            max_cross_track: 0.05,
            max_distance_error: 0.08,
            max_speed_error: 0.3,
            ..Options::default()
        };
        let mut sim = Sim::new(cfg);
        sim.run_until(60.0);
        sim.take_outbox();
        let mut fcfg = FusedConfig::new(opts.frame, "127.0.0.1:0".parse().expect("an address"));
        fcfg.led_offset = [0.0, 0.1, 0.25];
        let core = Arc::new(Mutex::new(FusedCore::new(&fcfg, true)));
        let mut chain = real
            .then(|| Chain::new(sensors, &sim, [0.0, 0.1, 0.25], 0.15).expect("the simulated chain starts"));
        let src: Box<dyn PoseSource> = if real {
            Box::new(SharedPose::new(core.clone(), opts.frame))
        } else {
            Box::new(AutopilotPose::new(
                opts.frame,
                WallDistance::Sensor,
                opts.lidar_latency,
            ))
        };
        let picked: Vec<usize> = (0..doc.paths.len()).collect();
        let state = State::new(doc, "bench");
        let mut h = LockStep::new(sim, Executive::new(opts, doc.clone(), picked, state, src));
        let mut err = Vec::new();
        let mut derr = Vec::new();
        let out = h.run(900.0, |h| {
            if let Some(c) = chain.as_mut() {
                c.step(&h.sim, &mut core.lock().expect("the core"));
            }
            if h.sim.ap.armed && !h.sim.ap.landed && h.sim.body.pos[1] > 0.5 {
                let now = h.sim.t;
                let p = h.sim.body.pos;
                let est = if real {
                    core.lock().expect("the core").estimate(now).map(|e| e.pos)
                } else {
                    h.exec.source().position().map(|f| f.at(now))
                };
                if let Some(e) = est {
                    err.push((e[0] - p[0]).hypot(e[1] - p[1]));
                    if let Some(w) = h.exec.source().wall() {
                        derr.push(w.distance - p[2]);
                    }
                }
            }
        });
        let finished = h.sim.crash.is_none() && matches!(out, Some(Outcome::Finished(_)));
        let ending = match (&h.sim.crash, &out) {
            (Some(c), _) => format!("crash: {c}"),
            (None, Some(o)) => format!("{o:?}"),
            (None, None) => "still flying at 900 s".into(),
        };
        let rep = crate::score::score(doc, h.sim.paint_log(), &crate::score::Options::default())
            .expect("the plan scores");
        let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
        Flight {
            finished,
            cross_track_rms: rep.cross_track.rms,
            cross_track_p95: rep.cross_track.p95,
            coverage: rep.coverage,
            estimate_rms: rms(&err),
            estimate_p95: percentile(&mut err, 0.95),
            distance_rms: rms(&derr),
            frames: chain.as_ref().map_or((0, 0), |c| (c.stats.frames, c.stats.fixes)),
            ending,
        }
    }

    /// The benchmark's markdown table: fly's bench plan calm, and at 4 m/s wind with gusts of
    /// 2 m/s standard deviation and with gusts peaking at 2 m/s (standard deviation 0.8; see
    /// `fly::run::accuracy::peak_gust_table`), on each estimate.
    pub fn table() -> String {
        let doc = bench_plan();
        let sensors = SensorOptions::new(std::path::PathBuf::new());
        let mut out = String::from(
            "| wind m/s (gust sd) | estimate | est. xy rms mm | est. xy p95 mm | d rms mm | painted xt rms mm | xt p95 mm | coverage | frames (fixes) | ending |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for (wind, gust) in [(0.0, 0.0), (4.0, 2.0), (4.0, 0.8)] {
            for (name, real) in [
                ("sim's ideal (autopilot)", false),
                ("real chain (camera + LiDAR)", true),
            ] {
                let f = fly(&doc, wind, gust, 7, real, &sensors);
                out += &format!(
                    "| {wind:.0} ({gust:.1}) | {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0}% | {} | {} |\n",
                    f.estimate_rms * 1e3,
                    f.estimate_p95 * 1e3,
                    f.distance_rms * 1e3,
                    f.cross_track_rms * 1e3,
                    f.cross_track_p95 * 1e3,
                    f.coverage * 100.0,
                    if real {
                        format!("{} ({})", f.frames.0, f.frames.1)
                    } else {
                        "-".into()
                    },
                    f.ending.chars().take(90).collect::<String>().replace('|', "/"),
                );
            }
        }
        out
    }
}

/// Which pose fly flies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[allow(missing_docs)]
pub enum Sensors {
    // (Plain comments: documented variants would switch clap's help to its long layout.)
    // The autopilot's LOCAL_POSITION_NED and DISTANCE_SENSOR.
    Autopilot,
    // The drone's own: track's camera fixes and the X4 LiDAR, fused.
    Real,
}

/// fly's flags for its own sensors (flattened into its arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct SensorFlags {
    /// Where the pose comes from: `autopilot` (its estimate) or `real` (track's camera fixes and
    /// the X4 LiDAR, fused; VISION_POSITION_ESTIMATE to the autopilot).
    #[arg(long, value_enum, value_name = "MODE", default_value = "autopilot")]
    pub sensors: Sensors,
    /// With --sensors real: listen for track's signed fixes here (Wi-Fi), HOST:PORT.
    #[arg(long, value_name = "HOST:PORT", default_value = "127.0.0.1:14600")]
    pub fixes: String,
    /// With --sensors real: the backup radio's serial port (the same fixes, used when Wi-Fi's go stale).
    #[arg(long, value_name = "DEVICE")]
    pub fixes_serial: Option<String>,
    /// Speed of the backup radio's port, baud.
    #[arg(long, value_name = "BAUD", default_value_t = crate::fixlink::BACKUP_BAUD)]
    pub fixes_baud: u32,
    /// With --sensors real: the X4 LiDAR's serial port.
    #[arg(long, value_name = "DEVICE")]
    pub lidar: Option<String>,
    /// With --sensors real: the key file shared with track (at least 32 bytes, raw or hex).
    #[arg(long, value_name = "FILE")]
    pub key: Option<std::path::PathBuf>,
    /// With --sensors real: the LEDs' offset as given to track (X,Y,D metres, level, facing the
    /// wall); fly corrects each fix for the drone's roll, pitch and yaw.
    #[arg(long, value_name = "X,Y,D", default_value = "0,0,0", value_parser = crate::args::Numbers::<3>, allow_hyphen_values = true)]
    pub led_offset: [f64; 3],
}

impl SensorFlags {
    /// The fused source for `--sensors real` (`None` for `autopilot`), its sockets and ports
    /// open and the LiDAR started; warnings (a key file others can read) go to `warn`.
    pub fn open(
        &self,
        frame: WallFrame,
        allow_remote: bool,
        warn: &mut dyn FnMut(&crate::error::Warning),
    ) -> crate::error::Result<Option<FusedPose>> {
        use crate::error::Error;
        if self.sensors == Sensors::Autopilot {
            return Ok(None);
        }
        let key_path = self.key.as_ref().ok_or_else(|| {
            Error::Usage("--sensors real needs --key FILE (the secret shared with track)".into())
        })?;
        if self.lidar.is_none() {
            return Err(Error::Usage(
                "--sensors real needs --lidar DEVICE (the X4's serial port): the wall distance comes from it"
                    .into(),
            ));
        }
        let (key, w) = crate::fixlink::Key::from_file(key_path)?;
        if let Some(w) = w {
            warn(&w);
        }
        let addr = crate::mav::Address::parse(&format!("udpin:{}", self.fixes))
            .map_err(|e| Error::Usage(format!("--fixes {}: {e}", self.fixes)))?;
        addr.check_loopback(allow_remote)?;
        let listen = addr.socket_addr()?;
        let mut cfg = crate::fusion::sensors::Config::new(frame, listen);
        cfg.serial = self.fixes_serial.clone();
        cfg.serial_baud = self.fixes_baud;
        cfg.lidar = self.lidar.clone();
        cfg.led_offset = self.led_offset;
        let sensors = FusedSensors::open(cfg, key)?;
        Ok(Some(FusedPose::new(sensors, frame)))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    #[ignore]
    fn closed_loop_table() {
        println!("{}", super::closed_loop::table());
    }
}
