//! The paint log: what landed on the wall, one JSON object a line (JSON Lines), as `sim
//! --paint-log` writes it and `score` reads it (and as a real rig's logger should write it).
//!
//! ```text
//! {"t":12.345,"x":3.21,"y":2.05,"width":0.041,"color":"#d03020"}
//! ```
//!
//! `t` seconds since the recording started, `x`, `y` the wall point the spray hits (wall frame,
//! metres), `width` the painted line width there (metres, >= 0), `color` the paint's colour.
//! Optional: `cap` (`thin`, the default: a disc `width` across; `wide`: the flat fan's bar,
//! `width` long and `thickness` thick, its length at `angle` radians counter-clockwise from the
//! wall's vertical, see [`crate::footprint`]) and `flow` (grams per second landing on the wall).
//! Blank lines are skipped; unknown fields are allowed and ignored. Errors name the line.

use crate::doc::{Cap, Color};
use crate::error::{Error, Result};
use crate::footprint::Footprint;
use serde::{Deserialize, Serialize};

/// One line of the paint log: paint landing at a point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaintSample {
    /// Simulated time, s.
    pub t: f64,
    /// Wall x, m.
    pub x: f64,
    /// Wall y, m.
    pub y: f64,
    /// Line width here, m.
    pub width: f64,
    /// Paint colour.
    pub color: Color,
    /// The cap (absent: thin).
    #[serde(default = "thin", skip_serializing_if = "is_thin")]
    pub cap: Cap,
    /// The wide cap's bar thickness, m (absent: the fan's at the standoff giving `width`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thickness: Option<f64>,
    /// The wide cap's bar direction, rad counter-clockwise from the wall's vertical (absent: 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<f64>,
    /// Paint landing on the wall, g/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flow: Option<f64>,
}

fn thin() -> Cap {
    Cap::Thin
}

fn is_thin(c: &Cap) -> bool {
    *c == Cap::Thin
}

impl Default for PaintSample {
    fn default() -> Self {
        PaintSample {
            t: 0.0,
            x: 0.0,
            y: 0.0,
            width: 0.0,
            color: Color::BLACK,
            cap: Cap::Thin,
            thickness: None,
            angle: None,
            flow: None,
        }
    }
}

impl PaintSample {
    /// Whether `next` (the sample after this one in a log) continues this one's spray burst:
    /// at most `max_gap` seconds later, time going forward (logs of two flights appended
    /// restart the clock).
    pub fn burst_continues(&self, next: &PaintSample, max_gap: f64) -> bool {
        (0.0..=max_gap).contains(&(next.t - self.t))
    }

    /// What this sample paints around its point.
    pub fn footprint(&self) -> Footprint {
        match (self.cap, Footprint::of(self.cap, self.width)) {
            (Cap::Wide, Footprint::Bar { thickness, .. }) => Footprint::Bar {
                width: self.width,
                thickness: self.thickness.unwrap_or(thickness),
                angle: self.angle.unwrap_or(0.0),
            },
            (_, fp) => fp,
        }
    }
}

/// Reads a paint log (JSON Lines); errors name the line.
pub fn read_log(text: &str) -> Result<Vec<PaintSample>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let s: PaintSample =
            serde_json::from_str(line).map_err(|e| Error::invalid(format!("line {}", i + 1), e))?;
        if ![s.t, s.x, s.y, s.width].iter().all(|v| v.is_finite()) || s.width < 0.0 {
            return Err(Error::invalid(
                format!("line {}", i + 1),
                "t, x, y and width must be finite",
            ));
        }
        let extra = [s.thickness, s.angle, s.flow];
        if !extra.iter().flatten().all(|v| v.is_finite())
            || s.thickness.is_some_and(|v| v < 0.0)
            || s.flow.is_some_and(|v| v < 0.0)
        {
            return Err(Error::invalid(
                format!("line {}", i + 1),
                "thickness, angle and flow must be finite (thickness and flow >= 0)",
            ));
        }
        out.push(s);
    }
    Ok(out)
}

/// Writes a paint log, one sample a line.
pub fn write_log(samples: &[PaintSample]) -> String {
    let mut s = String::new();
    for p in samples {
        let r = |v: f64| (v * 1e5).round() / 1e5;
        s.push_str(&format!(
            "{{\"t\":{},\"x\":{},\"y\":{},\"width\":{},\"color\":\"{}\"",
            r(p.t),
            r(p.x),
            r(p.y),
            r(p.width),
            p.color
        ));
        if p.cap == Cap::Wide {
            s.push_str(",\"cap\":\"wide\"");
        }
        for (k, v) in [("thickness", p.thickness), ("angle", p.angle), ("flow", p.flow)] {
            if let Some(v) = v {
                s.push_str(&format!(",\"{k}\":{}", r(v)));
            }
        }
        s.push_str("}\n");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_round_trips_and_bad_lines_are_named() {
        let s = PaintSample {
            t: 1.5,
            x: -0.25,
            y: 2.0,
            width: 0.04,
            color: Color([1, 2, 3]),
            ..Default::default()
        };
        let text = write_log(&[s.clone(), s.clone()]);
        assert_eq!(
            read_log(&format!("{text}\n")).unwrap(),
            vec![s.clone(), s.clone()]
        );
        let e = read_log("{\"t\":1}\n").unwrap_err().to_string();
        assert!(e.starts_with("line 1: "), "{e}");
        let e = read_log(&format!(
            "{text}{{\"t\":1,\"x\":0,\"y\":0,\"width\":-1,\"color\":\"#000000\"}}\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("line 3: "), "{e}");
        // The wide cap's fields round-trip and give its bar.
        let w = PaintSample {
            cap: Cap::Wide,
            width: 0.1,
            thickness: Some(0.006),
            angle: Some(0.05),
            flow: Some(1.1),
            ..s
        };
        let back = read_log(&write_log(std::slice::from_ref(&w))).unwrap();
        assert_eq!(back, vec![w.clone()]);
        assert_eq!(
            w.footprint(),
            Footprint::Bar {
                width: 0.1,
                thickness: 0.006,
                angle: 0.05
            }
        );
        let e = read_log("{\"t\":0,\"x\":0,\"y\":0,\"width\":0.1,\"color\":\"#000000\",\"flow\":-1}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("flow"), "{e}");
    }
}
