//! Kinematic shaping of targets, as ArduPilot's position controller shapes them.
//!
//! A target (a position to reach, a velocity to fly, or both) is not handed to the vehicle as a
//! step: a [`Shaper`] moves a kinematic target (position, velocity, acceleration) towards it
//! with a speed limit, an acceleration limit and a jerk limit, and the position controller makes
//! the vehicle follow that shaped target. The shaping is ArduPilot's `sqrt_controller` (linear
//! near the goal, square-root far from it, so that the approach never needs more than the
//! limit) applied twice: position error to velocity, velocity error to acceleration; the
//! acceleration then changes at most at the jerk limit.
//!
//! The horizontal shaper works on 2-D vectors (north, east) so that a diagonal move is as fast
//! as a straight one; the vertical one on a scalar. Units: metres, seconds.

/// `sqrt_controller(error, p, limit)`: `p * error` near zero, `sqrt(2 limit (|e| - d/2))` beyond
/// `d = limit / p²`, so that a correction never asks for more than `limit` to stop in time.
pub fn sqrt_controller(error: f64, p: f64, limit: f64) -> f64 {
    if limit <= 0.0 {
        return p * error;
    }
    if p <= 0.0 {
        return error.signum() * (2.0 * limit * error.abs()).sqrt();
    }
    let linear = limit / (p * p);
    if error.abs() > linear {
        error.signum() * (2.0 * limit * (error.abs() - linear / 2.0)).sqrt()
    } else {
        p * error
    }
}

/// A 2-D vector.
pub type V2 = [f64; 2];

fn len2(v: V2) -> f64 {
    v[0].hypot(v[1])
}

fn limit2(v: V2, max: f64) -> V2 {
    let n = len2(v);
    if n > max && n > 0.0 {
        [v[0] * max / n, v[1] * max / n]
    } else {
        v
    }
}

/// [`sqrt_controller`] on a vector: along the error, with its length.
fn sqrt_controller2(e: V2, p: f64, limit: f64) -> V2 {
    let n = len2(e);
    if n <= 0.0 {
        return [0.0; 2];
    }
    let c = sqrt_controller(n, p, limit);
    [e[0] / n * c, e[1] / n * c]
}

/// Limits of a shaper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Speed limit, m/s (up, for the vertical shaper).
    pub speed: f64,
    /// Speed limit downwards, m/s (vertical shaper only).
    pub speed_down: f64,
    /// Acceleration limit, m/s².
    pub accel: f64,
    /// Jerk limit, m/s³.
    pub jerk: f64,
    /// Gain from position error to velocity, 1/s.
    pub pos_gain: f64,
    /// Gain from velocity error to acceleration, 1/s.
    pub vel_gain: f64,
}

/// What a shaper moves towards.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Goal<T> {
    /// A position to reach (stopping there), if any.
    pub pos: Option<T>,
    /// A velocity: flown as is without a position, a feed-forward with one.
    pub vel: T,
    /// An acceleration feed-forward.
    pub accel: T,
}

/// The horizontal shaped target.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaper2 {
    /// Shaped position, m.
    pub pos: V2,
    /// Shaped velocity, m/s.
    pub vel: V2,
    /// Shaped acceleration, m/s².
    pub accel: V2,
}

impl Shaper2 {
    /// A shaped target starting at rest where the vehicle is now, moving as it moves.
    pub fn at(pos: V2, vel: V2) -> Shaper2 {
        Shaper2 {
            pos,
            vel,
            accel: [0.0; 2],
        }
    }

    /// The velocity this shaper wants for `goal` now.
    pub fn desired_vel(&self, goal: &Goal<V2>, lim: &Limits) -> V2 {
        let mut v = goal.vel;
        if let Some(p) = goal.pos {
            let e = [p[0] - self.pos[0], p[1] - self.pos[1]];
            // Half the acceleration for the approach: the jerk limit costs the rest.
            let c = sqrt_controller2(e, lim.pos_gain, 0.5 * lim.accel);
            v = [v[0] + c[0], v[1] + c[1]];
        }
        limit2(v, lim.speed)
    }

    /// Advances by `dt` towards `goal`.
    pub fn step(&mut self, goal: &Goal<V2>, lim: &Limits, dt: f64) {
        let vd = self.desired_vel(goal, lim);
        let e = [vd[0] - self.vel[0], vd[1] - self.vel[1]];
        let c = sqrt_controller2(e, lim.vel_gain, lim.jerk);
        let target = limit2([c[0] + goal.accel[0], c[1] + goal.accel[1]], lim.accel);
        let da = limit2(
            [target[0] - self.accel[0], target[1] - self.accel[1]],
            lim.jerk * dt,
        );
        self.accel = [self.accel[0] + da[0], self.accel[1] + da[1]];
        for i in 0..2 {
            self.vel[i] += self.accel[i] * dt;
            self.pos[i] += self.vel[i] * dt;
        }
    }
}

/// The vertical shaped target (NED down is positive; speeds are limited up and down).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaper1 {
    /// Shaped position (down), m.
    pub pos: f64,
    /// Shaped velocity (down), m/s.
    pub vel: f64,
    /// Shaped acceleration (down), m/s².
    pub accel: f64,
}

impl Shaper1 {
    /// A shaped target at `pos` moving at `vel`.
    pub fn at(pos: f64, vel: f64) -> Shaper1 {
        Shaper1 { pos, vel, accel: 0.0 }
    }

    /// Advances by `dt` towards `goal`.
    pub fn step(&mut self, goal: &Goal<f64>, lim: &Limits, dt: f64) {
        let mut vd = goal.vel;
        if let Some(p) = goal.pos {
            vd += sqrt_controller(p - self.pos, lim.pos_gain, 0.5 * lim.accel);
        }
        // Down is positive: `speed` limits climbing (negative), `speed_down` descending.
        let vd = vd.clamp(-lim.speed, lim.speed_down);
        let c = sqrt_controller(vd - self.vel, lim.vel_gain, lim.jerk);
        let target = (c + goal.accel).clamp(-lim.accel, lim.accel);
        self.accel += (target - self.accel).clamp(-lim.jerk * dt, lim.jerk * dt);
        self.vel += self.accel * dt;
        self.pos += self.vel * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> Limits {
        Limits {
            speed: 10.0,
            speed_down: 10.0,
            accel: 2.5,
            jerk: 5.0,
            pos_gain: 1.0,
            vel_gain: 1.5,
        }
    }

    #[test]
    fn the_sqrt_controller_is_linear_near_zero_and_stops_within_the_limit() {
        assert!((sqrt_controller(0.1, 2.0, 4.0) - 0.2).abs() < 1e-12);
        assert!((sqrt_controller(-0.1, 2.0, 4.0) + 0.2).abs() < 1e-12);
        // Far away: the speed from which `limit` stops in the remaining distance (minus half the
        // linear zone).
        let v = sqrt_controller(10.0, 2.0, 4.0);
        assert!((v - (2.0f64 * 4.0 * (10.0 - 0.5)).sqrt()).abs() < 1e-12);
        assert!(v * v / (2.0 * 4.0) <= 10.0);
        // Continuous at the boundary d = limit / p^2 = 1.
        let a = sqrt_controller(1.0 - 1e-9, 2.0, 4.0);
        let b = sqrt_controller(1.0 + 1e-9, 2.0, 4.0);
        assert!((a - b).abs() < 1e-6);
    }

    #[test]
    fn a_velocity_goal_is_reached_within_the_jerk_and_acceleration_limits() {
        let l = lim();
        let mut s = Shaper2::default();
        let goal = Goal {
            vel: [3.0, 0.0],
            ..Goal::default()
        };
        let dt = 0.001;
        let mut last = [0.0; 2];
        for _ in 0..6000 {
            s.step(&goal, &l, dt);
            assert!(len2(s.accel) <= l.accel + 1e-9);
            let j = len2([s.accel[0] - last[0], s.accel[1] - last[1]]) / dt;
            assert!(j <= l.jerk + 1e-6, "jerk {j}");
            last = s.accel;
        }
        assert!((s.vel[0] - 3.0).abs() < 0.01 && s.vel[1].abs() < 1e-12);
    }

    #[test]
    fn a_position_goal_is_reached_without_overshoot_worth_the_name() {
        let l = Limits {
            speed: 10.0,
            jerk: 6.0,
            pos_gain: 1.1,
            vel_gain: 4.0,
            ..lim()
        };
        let mut s = Shaper2::default();
        let goal = Goal {
            pos: Some([0.0, 1.0]),
            ..Goal::default()
        };
        let mut max = 0.0f64;
        for _ in 0..10_000 {
            s.step(&goal, &l, 0.001);
            max = max.max(s.pos[1]);
        }
        assert!((s.pos[1] - 1.0).abs() < 0.005, "reaches 1 m: {}", s.pos[1]);
        assert!(max < 1.001, "overshoot {max}");
        assert!(len2(s.vel) < 0.01);
    }

    #[test]
    fn the_vertical_shaper_keeps_its_up_and_down_speed_limits() {
        let l = Limits {
            speed: 2.5,
            speed_down: 1.5,
            ..lim()
        };
        let mut s = Shaper1::default();
        let mut fastest = 0.0f64;
        let up = Goal {
            pos: Some(-50.0),
            ..Goal::default()
        };
        for _ in 0..20_000 {
            s.step(&up, &l, 0.001);
            fastest = fastest.min(s.vel);
        }
        assert!((fastest + 2.5).abs() < 0.01, "climbs at {fastest}");
        let down = Goal {
            pos: Some(50.0),
            ..Goal::default()
        };
        let mut fastest = 0.0f64;
        for _ in 0..40_000 {
            s.step(&down, &l, 0.001);
            fastest = fastest.max(s.vel);
        }
        assert!((fastest - 1.5).abs() < 0.01, "descends at {fastest}");
    }
}
