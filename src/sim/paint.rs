//! Where the paint lands, what it paints, and the painted wall.
//!
//! The can's nozzle sits at a fixed offset from the centre of mass (body frame: forward, right,
//! up; the seed's boom puts it 0.60 m ahead, [`crate::rig::Rig::SEED`]) and sprays along the
//! body's forward axis, from its **true pose**: the body's roll, pitch and heading move the nozzle
//! and turn the jet, so a drone tilting to accelerate paints off its centre line. Paint lands
//! where the jet meets the wall plane `d = 0`:
//!
//! - only within [`Nozzle::range`] (0.30 m of slant distance: beyond it the spray is mist), and
//!   not all of it: the transfer efficiency is 1 up to [`Nozzle::full_transfer`] (0.10 m) and
//!   falls linearly to 0 at the range; the rest is counted as wasted. The paint log records the
//!   grams per second landing (`flow`), so a consumer can derive the density (g/m²) from the
//!   footprint's width and the spot's speed;
//! - with the cap's footprint at that distance ([`crate::footprint`]): the thin cap's disc, or
//!   the wide cap's bar, its length along the body's up axis as seen on the wall (a roll turns
//!   it);
//! - shifted by the air it crosses: the droplets take `s / jet_speed` to reach the wall, and the
//!   air's velocity along the wall (the wind, and the propellers' downwash where the jet passes
//!   near it, see `super::Sim`) carries them that far. Small at 5-10 cm: docs/rig.md has the
//!   figures.
//!
//! The paint log ([`PaintSample`], one JSON object a line) is the record `score` reads.

use crate::doc::{Cap, Color};
use crate::error::{Error, Result};
use crate::footprint::{Caps, Footprint};
use crate::render::raster::{Frame, paint_samples};
use resvg::tiny_skia::Paint;

/// The spray nozzle and its cap.
#[derive(Debug, Clone, PartialEq)]
pub struct Nozzle {
    /// Offset from the centre of mass, body frame `[forward, right, up]`, m.
    pub offset: [f64; 3],
    /// The cap on the can.
    pub cap: Cap,
    /// The caps' geometry.
    pub caps: Caps,
    /// Farthest slant distance at which paint still lands, m.
    pub range: f64,
    /// Up to this slant distance all the paint lands, m.
    pub full_transfer: f64,
    /// Mean speed of the droplets from the nozzle to the wall, m/s.
    pub jet_speed: f64,
}

impl Default for Nozzle {
    fn default() -> Self {
        Nozzle {
            offset: crate::rig::Rig::SEED.nozzle,
            cap: Cap::Thin,
            caps: Caps::SEED,
            range: 0.30,
            full_transfer: 0.10,
            jet_speed: 25.0,
        }
    }
}

/// The body's pose: position (wall frame) and attitude (roll, pitch; heading in the wall frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Centre of mass, wall frame `[x, y, d]`, m.
    pub pos: [f64; 3],
    /// Roll, rad.
    pub roll: f64,
    /// Pitch, rad.
    pub pitch: f64,
    /// Heading in the wall frame (-pi/2 faces the wall), rad.
    pub yaw: f64,
}

impl Pose {
    /// Level at `pos`, heading `yaw`.
    pub fn level(pos: [f64; 3], yaw: f64) -> Pose {
        Pose {
            pos,
            roll: 0.0,
            pitch: 0.0,
            yaw,
        }
    }

    /// The body's forward, right and up axes in the wall frame.
    pub fn axes(&self) -> [[f64; 3]; 3] {
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        // NED-like (north = x, east = d, down = -y) rotation yaw-pitch-roll.
        let fwd = [cy * cp, sy * cp, -sp];
        let right = [cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr];
        let down = [cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr];
        let wall = |v: [f64; 3]| [v[0], -v[2], v[1]];
        let up = [-down[0], -down[1], -down[2]];
        [wall(fwd), wall(right), wall(up)]
    }

    /// A body-frame offset `[forward, right, up]` as a wall-frame point.
    pub fn point(&self, offset: [f64; 3]) -> [f64; 3] {
        let [f, r, u] = self.axes();
        let mut p = self.pos;
        for i in 0..3 {
            p[i] += offset[0] * f[i] + offset[1] * r[i] + offset[2] * u[i];
        }
        p
    }
}

/// Where the spray lands and what it paints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Wall x, m.
    pub x: f64,
    /// Wall y, m.
    pub y: f64,
    /// Slant distance from the nozzle along the jet, m.
    pub standoff: f64,
    /// The nozzle's distance from the wall, m.
    pub distance: f64,
    /// What it paints.
    pub footprint: Footprint,
    /// Fraction of the paint that lands.
    pub transfer: f64,
}

impl Hit {
    /// The footprint's width (the disc's diameter, the bar's length), m.
    pub fn width(&self) -> f64 {
        match self.footprint {
            Footprint::Disc { diameter } => diameter,
            Footprint::Bar { width, .. } => width,
        }
    }
}

impl Nozzle {
    /// The nozzle's position for a body in `pose`.
    pub fn position(&self, pose: &Pose) -> [f64; 3] {
        pose.point(self.offset)
    }

    /// Where the spray lands from `pose` with the air moving at `air` (wall frame, m/s) between
    /// the nozzle and the wall, if it reaches the wall.
    pub fn hit(&self, pose: &Pose, air: [f64; 3]) -> Option<Hit> {
        let n = self.position(pose);
        let [a, _, up] = pose.axes();
        // The jet must point at the wall (towards -d) and the nozzle must be in front of it.
        if a[2] >= -1e-6 || n[2] <= 0.0 {
            return None;
        }
        let s = n[2] / -a[2];
        if s > self.range {
            return None;
        }
        let flight = s / self.jet_speed.max(1e-3);
        let x = n[0] + s * a[0] + air[0] * flight;
        let y = n[1] + s * a[1] + air[1] * flight;
        // The fan's length runs along the body's up axis as the wall sees it.
        let angle = (-up[0]).atan2(up[1]);
        let transfer = if s <= self.full_transfer {
            1.0
        } else {
            ((self.range - s) / (self.range - self.full_transfer).max(1e-9)).clamp(0.0, 1.0)
        };
        Some(Hit {
            x,
            y,
            standoff: s,
            distance: n[2],
            footprint: self.caps.footprint(self.cap, s, angle),
            transfer,
        })
    }
}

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

    /// Bounds `[min_x, min_y, max_x, max_y]` of the paint, footprints included.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        let mut it = self.samples.iter();
        let f = it.next()?;
        let h = f.footprint().reach();
        let mut b = [f.x - h, f.y - h, f.x + h, f.y + h];
        for s in it {
            let h = s.footprint().reach();
            b = [
                b[0].min(s.x - h),
                b[1].min(s.y - h),
                b[2].max(s.x + h),
                b[3].max(s.y + h),
            ];
        }
        Some(b)
    }

    /// The painted wall as PNG bytes: `bounds` (wall metres) at `px_per_m`, on `background`;
    /// each stroke swept with its samples' footprints.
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
        let colour = |c: Color| {
            let mut paint = Paint::default();
            paint.set_color_rgba8(c.0[0], c.0[1], c.0[2], 255);
            paint
        };
        for (&a, &b) in self.strokes.iter().zip(&ends) {
            paint_samples(&mut pm, &frame, &self.samples[a..b], f64::INFINITY, &colour);
        }
        pm.encode_png()
            .map_err(|e| Error::Runtime(format!("cannot encode the wall image: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::footprint::STANDOFF;
    use std::f64::consts::FRAC_PI_2;

    /// Facing the wall with the nozzle `s` from it.
    fn facing(s: f64) -> Pose {
        Pose::level([2.0, 3.0, 0.6 + s], -FRAC_PI_2)
    }

    #[test]
    fn facing_the_wall_paint_lands_ahead_of_the_nozzle_with_the_cap_footprint() {
        let n = Nozzle::default();
        let h = n.hit(&facing(STANDOFF), [0.0; 3]).unwrap();
        assert!((h.x - 2.0).abs() < 1e-9 && (h.y - 3.0).abs() < 1e-9);
        assert!((h.standoff - STANDOFF).abs() < 1e-9 && h.transfer == 1.0);
        assert!((h.width() - 0.04).abs() < 0.001, "{}", h.width());
        // Farther out, wider, and less of it lands; out of range or facing away, none.
        let far = n.hit(&facing(0.2), [0.0; 3]).unwrap();
        assert!(far.width() > h.width() && (far.transfer - 0.5).abs() < 1e-9);
        assert!(n.hit(&facing(0.31), [0.0; 3]).is_none());
        assert!(
            n.hit(&Pose::level([2.0, 3.0, 0.7], FRAC_PI_2), [0.0; 3])
                .is_none()
        );
        // The wide cap paints its vertical bar.
        let wide = Nozzle {
            cap: Cap::Wide,
            ..Nozzle::default()
        };
        let Footprint::Bar {
            width,
            thickness,
            angle,
        } = wide.hit(&facing(STANDOFF), [0.0; 3]).unwrap().footprint
        else {
            panic!("a bar")
        };
        assert!((width - 0.1).abs() < 0.001 && (thickness - 0.006).abs() < 0.001 && angle.abs() < 1e-9);
    }

    #[test]
    fn tilt_moves_the_spray_point_and_turns_the_fan() {
        let n = Nozzle {
            cap: Cap::Wide,
            ..Nozzle::default()
        };
        let level = n.hit(&facing(STANDOFF), [0.0; 3]).unwrap();
        // Pitched 5 degrees nose down (accelerating towards the wall): the nozzle dips and the
        // jet points down; the paint lands below the level line.
        let pitched = Pose {
            pitch: -5f64.to_radians(),
            ..facing(STANDOFF)
        };
        let h = n.hit(&pitched, [0.0; 3]).unwrap();
        let dip = 0.6 * 5f64.to_radians().sin() + 0.075 * 5f64.to_radians().tan();
        assert!((level.y - h.y - dip).abs() < 0.005, "{} below", level.y - h.y);
        // Rolled 10 degrees: the bar turns with it on the wall.
        let rolled = Pose {
            roll: 10f64.to_radians(),
            ..facing(STANDOFF)
        };
        let Footprint::Bar { angle, .. } = n.hit(&rolled, [0.0; 3]).unwrap().footprint else {
            panic!()
        };
        assert!(
            (angle.abs() - 10f64.to_radians()).abs() < 1e-6,
            "{}",
            angle.to_degrees()
        );
    }

    #[test]
    fn a_yaw_error_shifts_the_line_along_the_wall() {
        let n = Nozzle::default();
        let e = 5f64.to_radians();
        let h = n
            .hit(&Pose::level([0.0, 0.0, 0.675], -FRAC_PI_2 + e), [0.0; 3])
            .unwrap();
        // Turning towards +x (heading increases from west towards north) moves paint to +x.
        assert!(h.x > 0.05, "{}", h.x);
        assert!(h.standoff > STANDOFF);
    }

    #[test]
    fn crosswind_carries_the_droplets_along_the_wall() {
        let n = Nozzle::default();
        let calm = n.hit(&facing(STANDOFF), [0.0; 3]).unwrap();
        let windy = n.hit(&facing(STANDOFF), [3.0, -1.0, 0.0]).unwrap();
        let t = STANDOFF / n.jet_speed;
        assert!((windy.x - calm.x - 3.0 * t).abs() < 1e-12 && (windy.y - calm.y + t).abs() < 1e-12);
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
                ..Default::default()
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
