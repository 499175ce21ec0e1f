//! The seed drone as built: the numbers every tool that reasons about the airframe shares (the
//! simulator flies them; `fly` and the planners read the standoff and the caps from here).
//!
//! A Tarot 690S hexacopter frame (690 mm motor-to-motor, so the motors sit 0.345 m from the
//! centre, in an X: the two front arms 30° either side of the nose), 12-inch propellers (0.152 m
//! radius) inside carbon guard rings 2.5 cm outside the tips: the guard's front reaches 0.476 m
//! ahead of the centre. The 500 g can rides on a boom with its nozzle 0.60 m ahead of the centre
//! (battery moved back to keep the centre of mass at the frame's centre), on the body's axis, so
//! at the plans' standoff (the nozzle 7.5 cm from the wall, [`crate::footprint::STANDOFF`]) the
//! centre is 0.675 m from the wall and the guard 0.20 m clear of it. Anywhere in the 5-10 cm
//! band the guard keeps at least 17 cm. docs/rig.md has the numbers and their sources.

/// The airframe's geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig {
    /// Motor axes from the centre, m.
    pub arm: f64,
    /// Propeller radius, m.
    pub prop: f64,
    /// Guard ring outside the propeller tips, m.
    pub guard_gap: f64,
    /// Nozzle position from the centre of mass, body frame `[forward, right, up]`, m.
    pub nozzle: [f64; 3],
}

impl Rig {
    /// The seed drone.
    pub const SEED: Rig = Rig {
        arm: 0.345,
        prop: 0.1524,
        guard_gap: 0.025,
        nozzle: [0.60, 0.0, 0.0],
    };

    /// Radius of each guard ring, m.
    pub fn guard_radius(&self) -> f64 {
        self.prop + self.guard_gap
    }

    /// The six rotor centres in the body frame `[forward, right]`, m (an X hexacopter).
    pub fn rotors(&self) -> [[f64; 2]; 6] {
        let mut r = [[0.0; 2]; 6];
        for (k, c) in r.iter_mut().enumerate() {
            let a = (30.0 + 60.0 * k as f64).to_radians();
            *c = [self.arm * a.cos(), self.arm * a.sin()];
        }
        r
    }

    /// How far ahead of the centre the guard reaches, level, m.
    pub fn guard_front(&self) -> f64 {
        self.arm * 30f64.to_radians().cos() + self.guard_radius()
    }

    /// The centre's distance from the wall when the nozzle is `standoff` from it, level and
    /// facing the wall, m.
    pub fn centre_distance(&self, standoff: f64) -> f64 {
        self.nozzle[0] + standoff
    }

    /// The guard's clearance from the wall at nozzle standoff `standoff`, m.
    pub fn guard_clearance(&self, standoff: f64) -> f64 {
        self.centre_distance(standoff) - self.guard_front()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::footprint::{STANDOFF, STANDOFF_MAX, STANDOFF_MIN};

    #[test]
    fn the_nozzle_reaches_the_wall_while_the_guard_stays_clear() {
        let r = Rig::SEED;
        assert!((r.guard_front() - 0.476).abs() < 0.001, "{}", r.guard_front());
        assert!((r.centre_distance(STANDOFF) - 0.675).abs() < 1e-12);
        assert!(r.guard_clearance(STANDOFF_MIN) > 0.17);
        assert!(r.guard_clearance(STANDOFF_MAX) < 0.23);
        // The nozzle sticks out beyond the guard, so it can get close.
        assert!(r.nozzle[0] > r.guard_front() + 0.1);
        // Neighbouring propellers do not touch (a 690 mm frame takes 12-inch props).
        let c = r.rotors();
        let gap = (c[0][0] - c[1][0]).hypot(c[0][1] - c[1][1]) - 2.0 * r.prop;
        assert!(gap > 0.03, "{gap}");
    }
}
