//! The paint log: what landed on the wall, one JSON object a line (JSON Lines), as `sim
//! --paint-log` writes it and `score` reads it (and as a real rig's logger should write it).
//!
//! ```text
//! {"t":12.345,"x":3.21,"y":2.05,"width":0.041,"color":"#d03020"}
//! ```
//!
//! `t` seconds since the recording started, `x`, `y` the wall point the spray hits (wall frame,
//! metres), `width` the painted line width there (metres, >= 0), `color` the paint's colour.
//! Blank lines are skipped; unknown fields are allowed and ignored. Errors name the line.

use crate::doc::Color;
use crate::error::{Error, Result};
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
            "{{\"t\":{},\"x\":{},\"y\":{},\"width\":{},\"color\":\"{}\"}}\n",
            r(p.t),
            r(p.x),
            r(p.y),
            r(p.width),
            p.color
        ));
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
        };
        let text = write_log(&[s.clone(), s.clone()]);
        assert_eq!(read_log(&format!("{text}\n")).unwrap(), vec![s.clone(), s]);
        let e = read_log("{\"t\":1}\n").unwrap_err().to_string();
        assert!(e.starts_with("line 1: "), "{e}");
        let e = read_log(&format!(
            "{text}{{\"t\":1,\"x\":0,\"y\":0,\"width\":-1,\"color\":\"#000000\"}}\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("line 3: "), "{e}");
    }
}
