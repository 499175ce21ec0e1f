//! The wind's push, estimated from what the vehicle reports, so that `fly` can lean into a gust
//! before the autopilot's velocity loop has noticed it.
//!
//! A multirotor accelerates with its thrust, which points along the body's up axis: from the
//! autopilot's attitude (ATTITUDE) and vertical balance, the thrust's horizontal acceleration is
//! `g` times the up axis' horizontal part over its vertical one. Whatever else accelerates the
//! vehicle (wind drag, wash off the wall) is the disturbance: the measured velocity's rate of
//! change minus the thrust's. A second-order observer estimates it from the velocity stream
//! (position fixes' velocity, 50 Hz) without differentiating the noisy velocity:
//!
//! ```text
//! v̂' = a_thrust + â + l1 (v - v̂)        â' = l2 (v - v̂)
//! ```
//!
//! with `l1 = 2 ω`, `l2 = ω²` (critically damped at bandwidth `ω`). Sent with every setpoint
//! near the wall as an acceleration feed-forward of `-â` (ArduPilot adds it to its velocity
//! loop's output; flight.md), it cancels the push within the observer's lag instead of the
//! velocity loop's integrator (PSC_VELXY_I, ~1 s). Only the wall plane's horizontal axes
//! (along the wall and towards it) are estimated: the autopilot's altitude loop is stiff.

use crate::mav::frame::{Wall3, WallFrame};

/// Standard gravity, m/s².
const G: f64 = 9.80665;

/// The observer: velocity and disturbance estimates on the wall's horizontal axes `[x, d]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// Bandwidth, rad/s.
    pub omega: f64,
    v: [f64; 2],
    a: [f64; 2],
    last: Option<f64>,
}

impl Disturbance {
    /// An observer of bandwidth `omega` rad/s.
    pub fn new(omega: f64) -> Disturbance {
        Disturbance {
            omega,
            v: [0.0; 2],
            a: [0.0; 2],
            last: None,
        }
    }

    /// The thrust's acceleration on the wall's `[x, d]` axes for the autopilot's attitude
    /// `[roll, pitch, yaw]` (NED, rad; ATTITUDE), held up against gravity, in `frame`.
    pub fn thrust_accel(att: [f64; 3], frame: &WallFrame) -> [f64; 2] {
        let (sr, cr) = att[0].sin_cos();
        let (sp, cp) = att[1].sin_cos();
        let (sy, cy) = att[2].sin_cos();
        // The body's down axis in NED (yaw, then pitch, then roll).
        let down = [cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr];
        if down[2] < 0.2 {
            return [0.0; 2];
        }
        let w = frame.vec_from_ned([-G * down[0] / down[2], -G * down[1] / down[2], 0.0]);
        [w[0], w[2]]
    }

    /// Takes in one velocity `vel` (wall frame) measured at vehicle time `t`, with the thrust's
    /// acceleration `thrust` (from [`Disturbance::thrust_accel`]) at that time.
    pub fn update(&mut self, t: f64, vel: Wall3, thrust: [f64; 2]) {
        let v = [vel[0], vel[2]];
        let Some(last) = self.last else {
            self.v = v;
            self.last = Some(t);
            return;
        };
        let dt = t - last;
        if dt <= 0.0 {
            return;
        }
        self.last = Some(t);
        if dt > 0.5 {
            // A gap in the stream: start again from the measurement.
            self.v = v;
            return;
        }
        let (l1, l2) = (2.0 * self.omega, self.omega * self.omega);
        // Substeps keep the explicit integration stable for any stream rate.
        let n = (dt * l1 / 0.2).ceil().max(1.0);
        let h = dt / n;
        for _ in 0..n as usize {
            for k in 0..2 {
                let e = v[k] - self.v[k];
                self.v[k] += (thrust[k] + self.a[k] + l1 * e) * h;
                self.a[k] += l2 * e * h;
            }
        }
    }

    /// The estimated disturbance, wall frame `[x, y, d]`, m/s² (`y` is not estimated: 0).
    pub fn accel(&self) -> Wall3 {
        [self.a[0], 0.0, self.a[1]]
    }

    /// Forgets the estimate (after a gap in telemetry).
    pub fn reset(&mut self) {
        *self = Disturbance::new(self.omega);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thrust_accel_is_the_simulated_bodys_tilt() {
        // Against the simulator's own body axes (sim::paint::Pose), wall frame [x, y up, d].
        let frame = WallFrame::new([0.0; 3], 0.7);
        for (roll, pitch, yaw) in [
            (0.0, 0.0, 0.3),
            (0.1, 0.0, -1.2),
            (0.0, -0.15, 2.0),
            (0.2, 0.1, -0.4),
        ] {
            let wall_yaw = frame.heading_from_ned(yaw);
            let pose = crate::sim::paint::Pose {
                pos: [0.0; 3],
                roll,
                pitch,
                yaw: wall_yaw,
            };
            let up = pose.axes()[2];
            let a = Disturbance::thrust_accel([roll, pitch, yaw], &frame);
            let want = [G * up[0] / up[1], G * up[2] / up[1]];
            assert!(
                (a[0] - want[0]).abs() < 1e-9 && (a[1] - want[1]).abs() < 1e-9,
                "{a:?} {want:?}"
            );
        }
        let level = Disturbance::thrust_accel([0.0, 0.0, 1.0], &frame);
        assert!(level[0].abs() < 1e-12 && level[1].abs() < 1e-12);
    }

    #[test]
    fn a_steady_push_is_found_within_a_second_and_noise_is_smoothed() {
        let mut d = Disturbance::new(4.0);
        let mut rng = crate::sim::rng::Noise::new(3);
        let (mut v, push, dt) = (0.0, -1.5, 0.02);
        let mut worst_after: f64 = 0.0;
        for k in 0..300 {
            let t = f64::from(k) * dt;
            // The vehicle holds a tilt giving +0.5 m/s² against the push: net -1 m/s².
            let thrust = 0.5;
            v += (thrust + push) * dt;
            let meas = v + rng.gauss(0.01);
            d.update(t, [0.0, 0.0, meas], [0.0, thrust]);
            if t > 1.5 {
                worst_after = worst_after.max((d.accel()[2] - push).abs());
            }
        }
        assert!(worst_after < 0.3, "estimate off by {worst_after}");
        assert_eq!(d.accel()[1], 0.0);
    }
}
