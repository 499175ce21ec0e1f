//! The one conversion between the wall frame and the autopilot's local NED frame.
//!
//! The wall frame is the path document's (`docs/format.md`): `x` to the right along the wall as
//! seen facing it, `y` up, `d` out of the wall, metres. The autopilot's local frame is NED (north,
//! east, down). A [`WallFrame`] places the wall frame in the local frame: where the wall frame's
//! origin is (`origin`, NED metres) and which NED heading the wall's `x` axis points to
//! (`x_heading`, radians, clockwise from north as NED yaw is).
//!
//! With the default ([`WallFrame::default`]: origin at the local origin, `x` pointing north) the
//! mapping is flight.md's: north = `x`, east = `d`, down = `-y`, and facing the wall is yaw
//! `-pi/2`. On ArduPilot SITL the local origin is the take-off point, not the wall, so a crew
//! places the wall with [`WallFrame::new`] (e.g. `fly --wall-origin`).
//!
//! `d` is the outward normal: with `x` at heading `h`, `d` points to heading `h + pi/2` (the right
//! of `x` seen from above, as east is the right of north), so `(x, y, d)` is right-handed, as NED
//! is.
//!
//! ```
//! use muralist::mav::frame::WallFrame;
//! let f = WallFrame::default();
//! assert_eq!(f.to_ned([1.0, 2.0, 0.5]), [1.0, 0.5, -2.0]);
//! assert_eq!(f.from_ned([1.0, 0.5, -2.0]), [1.0, 2.0, 0.5]);
//! assert!((f.facing_yaw() + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
//! ```

/// A wall-frame vector `[x, y, d]`, metres (or m/s).
pub type Wall3 = [f64; 3];
/// A local NED vector `[north, east, down]`, metres (or m/s).
pub type Ned3 = [f64; 3];

/// Where the wall frame sits in the autopilot's local NED frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallFrame {
    /// The wall frame's origin in local NED, metres.
    pub origin: Ned3,
    /// NED heading of the wall's `x` axis, radians clockwise from north.
    pub x_heading: f64,
}

impl Default for WallFrame {
    fn default() -> Self {
        WallFrame {
            origin: [0.0; 3],
            x_heading: 0.0,
        }
    }
}

impl WallFrame {
    /// A wall frame with its origin at `origin` (local NED, metres) and its `x` axis at NED heading
    /// `x_heading` (radians).
    pub fn new(origin: Ned3, x_heading: f64) -> Self {
        WallFrame { origin, x_heading }
    }

    /// Rotates a wall-frame vector (no origin shift): a velocity or an offset.
    pub fn vec_to_ned(&self, v: Wall3) -> Ned3 {
        let (s, c) = self.x_heading.sin_cos();
        // x axis = (c, s) in (north, east); d axis = (-s, c).
        [v[0] * c - v[2] * s, v[0] * s + v[2] * c, -v[1]]
    }

    /// Rotates a local NED vector into the wall frame (no origin shift).
    pub fn vec_from_ned(&self, v: Ned3) -> Wall3 {
        let (s, c) = self.x_heading.sin_cos();
        [v[0] * c + v[1] * s, -v[2], -v[0] * s + v[1] * c]
    }

    /// A wall-frame position in local NED.
    pub fn to_ned(&self, p: Wall3) -> Ned3 {
        let v = self.vec_to_ned(p);
        [
            v[0] + self.origin[0],
            v[1] + self.origin[1],
            v[2] + self.origin[2],
        ]
    }

    /// A local NED position in the wall frame.
    pub fn from_ned(&self, p: Ned3) -> Wall3 {
        self.vec_from_ned([
            p[0] - self.origin[0],
            p[1] - self.origin[1],
            p[2] - self.origin[2],
        ])
    }

    /// The NED yaw that faces the wall (nose along `-d`), radians in `(-pi, pi]`.
    pub fn facing_yaw(&self) -> f64 {
        wrap(self.x_heading - std::f64::consts::FRAC_PI_2)
    }

    /// A heading in the wall frame (radians from the wall's `x` axis towards `d`, turning as NED
    /// yaw turns, so `-pi/2` faces the wall) as NED yaw.
    pub fn heading_to_ned(&self, heading: f64) -> f64 {
        wrap(heading + self.x_heading)
    }

    /// A NED yaw as a heading in the wall frame (the inverse of [`WallFrame::heading_to_ned`]).
    pub fn heading_from_ned(&self, ned_yaw: f64) -> f64 {
        wrap(ned_yaw - self.x_heading)
    }

    /// A NED yaw as the angle from facing the wall, radians in `(-pi, pi]`: 0 faces it; positive
    /// is clockwise seen from above, as NED yaw turns, which swings the nose towards `+x`.
    pub fn yaw_from_facing(&self, ned_yaw: f64) -> f64 {
        wrap(ned_yaw - self.facing_yaw())
    }
}

/// An angle wrapped to `(-pi, pi]`.
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r -= t;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn default_frame_is_flight_md_mapping() {
        let f = WallFrame::default();
        assert!(close(f.to_ned([3.0, 4.0, 0.2]), [3.0, 0.2, -4.0]));
        assert!(close(f.vec_to_ned([0.5, -0.1, 0.0]), [0.5, 0.0, 0.1]));
        assert!((f.facing_yaw() + FRAC_PI_2).abs() < 1e-12);
        assert!(f.yaw_from_facing(-FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn a_placed_wall_round_trips_and_rotates() {
        // Wall x pointing east, origin 10 m north of the take-off point, 1 m below it.
        let f = WallFrame::new([10.0, 0.0, 1.0], FRAC_PI_2);
        // x = 2 along the wall is 2 m east; d = 1 out of the wall is 1 m south (right of east).
        assert!(close(f.to_ned([2.0, 0.0, 1.0]), [9.0, 2.0, 1.0]));
        // Facing the wall means facing north.
        assert!(f.facing_yaw().abs() < 1e-12);
        assert!(f.heading_to_ned(-FRAC_PI_2).abs() < 1e-12);
        assert!((f.heading_from_ned(f.heading_to_ned(0.3)) - 0.3).abs() < 1e-12);
        for p in [[0.0, 0.0, 0.0], [1.5, -2.0, 0.3], [-4.0, 7.0, 12.0]] {
            assert!(close(f.from_ned(f.to_ned(p)), p));
            assert!(close(f.vec_from_ned(f.vec_to_ned(p)), p));
        }
    }

    #[test]
    fn the_frame_keeps_lengths_and_up_is_minus_down() {
        let f = WallFrame::new([0.0; 3], 0.7);
        let v = [0.3, 0.4, 1.2];
        let n = f.vec_to_ned(v);
        let len = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        assert!((len(n) - len(v)).abs() < 1e-12);
        assert_eq!(n[2], -v[1]);
    }

    #[test]
    fn wrap_stays_in_half_open_interval() {
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(-PI) - PI).abs() < 1e-12);
        assert!(wrap(0.1).abs() - 0.1 < 1e-12);
    }
}
