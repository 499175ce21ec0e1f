//! Where the paint lands, how wide the line is, and the painted wall.
//!
//! The nozzle sits at a fixed offset from the centre of mass (body frame: forward, right, up)
//! and sprays along the body's forward axis. Paint lands where that axis meets the wall plane
//! `d = 0`, if the wall is within the spray's range; the line's width is the spray cone's
//! diameter there: `min_width + 2 s tan(angle / 2)` at slant distance `s`. A yaw error therefore
//! both shifts the line along the wall and widens it.
//!
//! The paint log ([`PaintSample`], one JSON object a line, owned by [`crate::doc::paint_log`]) is
//! the record `score` reads.

use crate::doc::{Cap, Color, Path, Role};
use crate::error::{Error, Result};
use crate::render::raster::{Frame, stroke_path};
use resvg::tiny_skia::Paint;

/// The spray nozzle.
#[derive(Debug, Clone, PartialEq)]
pub struct Nozzle {
    /// Offset from the centre of mass, body frame `[forward, right, up]`, m.
    pub offset: [f64; 3],
    /// Full cone angle of the spray, rad.
    pub angle: f64,
    /// Width at zero distance, m.
    pub min_width: f64,
    /// Farthest slant distance at which paint still makes a line, m.
    pub range: f64,
}

impl Default for Nozzle {
    fn default() -> Self {
        Nozzle {
            offset: [0.30, 0.0, 0.0],
            angle: 7.6f64.to_radians(),
            min_width: 0.004,
            range: 1.5,
        }
    }
}

/// Where a spray axis meets the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Wall x, m.
    pub x: f64,
    /// Wall y, m.
    pub y: f64,
    /// Slant distance from the nozzle, m.
    pub standoff: f64,
    /// Line width, m.
    pub width: f64,
}

impl Nozzle {
    /// The nozzle's position for a body at `pos` (wall frame) with heading `yaw`.
    pub fn position(&self, pos: [f64; 3], yaw: f64) -> [f64; 3] {
        let (s, c) = yaw.sin_cos();
        let [f, r, u] = self.offset;
        // NED: north = x, east = d; forward = (cos, sin), right = (-sin, cos).
        [pos[0] + f * c - r * s, pos[1] + u, pos[2] + f * s + r * c]
    }

    /// Where the spray lands, if it reaches the wall.
    pub fn hit(&self, pos: [f64; 3], yaw: f64) -> Option<Hit> {
        let n = self.position(pos, yaw);
        let (s, c) = yaw.sin_cos();
        // The axis must point at the wall (towards -d) and the nozzle must be in front of it.
        if s >= -1e-6 || n[2] <= 0.0 {
            return None;
        }
        let standoff = n[2] / -s;
        if standoff > self.range {
            return None;
        }
        Some(Hit {
            x: n[0] + standoff * c,
            y: n[1],
            standoff,
            width: self.width(standoff),
        })
    }

    /// Line width at slant distance `s`, m.
    pub fn width(&self, s: f64) -> f64 {
        self.min_width + 2.0 * s * (self.angle / 2.0).tan()
    }
}

// The paint log is a format of the contract, owned by `doc` (so that `score` does not depend on
// the simulator); re-exported here for the simulator's code.
pub use crate::doc::paint_log::{PaintSample, read_log, write_log};

/// Paint on the wall: samples grouped into strokes (one per valve opening).
#[derive(Debug, Clone, Default)]
pub struct Wall {
    /// Every sample, in time order.
    pub samples: Vec<PaintSample>,
    /// Index of the first sample of each stroke.
    pub strokes: Vec<usize>,
}

impl Wall {
    /// Adds a sample; `continues` says whether it joins the previous one.
    pub fn add(&mut self, s: PaintSample, continues: bool) {
        if !continues || self.samples.is_empty() {
            self.strokes.push(self.samples.len());
        }
        self.samples.push(s);
    }

    /// Bounds `[min_x, min_y, max_x, max_y]` of the paint, widths included.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        let mut it = self.samples.iter();
        let f = it.next()?;
        let h = f.width / 2.0;
        let mut b = [f.x - h, f.y - h, f.x + h, f.y + h];
        for s in it {
            let h = s.width / 2.0;
            b = [
                b[0].min(s.x - h),
                b[1].min(s.y - h),
                b[2].max(s.x + h),
                b[3].max(s.y + h),
            ];
        }
        Some(b)
    }

    /// The painted wall as PNG bytes: `bounds` (wall metres) at `px_per_m`, on `background`.
    pub fn png(&self, bounds: [f64; 4], px_per_m: f64, background: Color) -> Result<Vec<u8>> {
        let frame = Frame::around(bounds, px_per_m, 0.0);
        let mut pm = resvg::tiny_skia::Pixmap::new(frame.width, frame.height)
            .ok_or_else(|| Error::Runtime("the wall image has no pixels".into()))?;
        pm.fill(resvg::tiny_skia::Color::from_rgba8(
            background.0[0],
            background.0[1],
            background.0[2],
            255,
        ));
        let ends: Vec<usize> = self
            .strokes
            .iter()
            .skip(1)
            .copied()
            .chain([self.samples.len()])
            .collect();
        for (&a, &b) in self.strokes.iter().zip(&ends) {
            let stroke = &self.samples[a..b];
            let mut paint = Paint::default();
            let c = stroke[0].color.0;
            paint.set_color_rgba8(c[0], c[1], c[2], 255);
            if stroke.len() == 1 {
                let s = &stroke[0];
                let p = Path::new(
                    "",
                    Role::Stroke,
                    s.color,
                    Cap::Thin,
                    s.width,
                    vec![[s.x, s.y], [s.x, s.y]],
                );
                stroke_path(&mut pm, &frame, &p, &paint);
            }
            for w in stroke.windows(2) {
                let width = 0.5 * (w[0].width + w[1].width);
                let p = Path::new(
                    "",
                    Role::Stroke,
                    w[1].color,
                    Cap::Thin,
                    width,
                    vec![[w[0].x, w[0].y], [w[1].x, w[1].y]],
                );
                stroke_path(&mut pm, &frame, &p, &paint);
            }
        }
        pm.encode_png()
            .map_err(|e| Error::Runtime(format!("cannot encode the wall image: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn facing_the_wall_paint_lands_ahead_of_the_nozzle_with_the_cone_width() {
        let n = Nozzle::default();
        let h = n.hit([2.0, 3.0, 0.8], -FRAC_PI_2).unwrap();
        assert!((h.x - 2.0).abs() < 1e-9 && (h.y - 3.0).abs() < 1e-9);
        assert!((h.standoff - 0.5).abs() < 1e-9);
        let w = 0.004 + 2.0 * 0.5 * (3.8f64.to_radians()).tan();
        assert!((h.width - w).abs() < 1e-12);
        // Farther out, wider.
        assert!(n.hit([2.0, 3.0, 1.2], -FRAC_PI_2).unwrap().width > h.width);
        // Facing away or out of range: nothing lands.
        assert!(n.hit([2.0, 3.0, 0.8], FRAC_PI_2).is_none());
        assert!(n.hit([2.0, 3.0, 3.0], -FRAC_PI_2).is_none());
    }

    #[test]
    fn a_yaw_error_shifts_the_line_along_the_wall() {
        let n = Nozzle::default();
        let e = 5f64.to_radians();
        let h = n.hit([0.0, 0.0, 0.8], -FRAC_PI_2 + e).unwrap();
        // Turning towards +x (heading increases from west towards north) moves paint to +x.
        assert!(h.x > 0.03, "{}", h.x);
        assert!(h.standoff > 0.5);
    }

    #[test]
    fn the_log_round_trips_and_bad_lines_are_named() {
        let s = PaintSample {
            t: 1.25,
            x: 0.5,
            y: 2.0,
            width: 0.04,
            color: Color([208, 48, 32]),
        };
        let text = write_log(&[s.clone(), s.clone()]);
        assert_eq!(read_log(&text).unwrap(), vec![s.clone(), s]);
        let e = read_log("{\"t\":1}\n").unwrap_err();
        assert!(e.to_string().starts_with("line 1: "), "{e}");
    }

    #[test]
    fn the_png_shows_paint_where_it_landed() {
        let mut w = Wall::default();
        for i in 0..=10 {
            let s = PaintSample {
                t: i as f64,
                x: i as f64 * 0.1,
                y: 0.5,
                width: 0.05,
                color: Color([255, 0, 0]),
            };
            w.add(s, i > 0);
        }
        let png = w
            .png([0.0, 0.0, 1.0, 1.0], 100.0, Color([255, 255, 255]))
            .unwrap();
        let pm = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap();
        assert_eq!((pm.width(), pm.height()), (100, 100));
        let px = |x: u32, y: u32| pm.pixel(x, y).unwrap();
        assert_eq!((px(50, 50).red(), px(50, 50).green()), (255, 0));
        assert_eq!(px(50, 10).green(), 255, "unpainted wall stays white");
    }
}
