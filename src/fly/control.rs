//! The control law while painting, and the waypoint-chasing baseline it is measured against.
//!
//! [`Tracker`] flies one pass along a [`Line`] with velocity setpoints (flight.md's "control
//! while painting"):
//! - **along the path**, the tangential speed follows a profile: a ramp from rest up to the
//!   plan's `speed` over the run-up, constant while the valve is open, and a brake to rest at
//!   the end of the lead-out; the command is the profile plus a feed-forward of its
//!   acceleration times the velocity loop's time constant, plus a proportional term on the
//!   measured speed error (the autopilot's velocity loop lags; this keeps the speed, hence the
//!   line width, uniform). The direction is the path's tangent at the spray point's projection
//!   (a look-ahead of 0.15 s along it, once needed to enter curves on time, cut the arc's
//!   corner once the curve's acceleration was fed forward: 9.5 mm RMS on the benchmark's arc
//!   against 4.6).
//! - **across the path** in the wall plane, a PID on the cross-track error of the spray point
//!   (where the nozzle's axis meets the wall), its derivative from the measured velocity;
//! - **to the wall**, a PID on the distance error, derivative from the measured velocity.
//!
//! With the velocity goes an acceleration feed-forward ([`Step::acc`]; ArduPilot's GUIDED takes
//! it with the velocity, mask 2055): the path's own centripetal `v² κ` on a curve (the
//! profile's tangential acceleration is already led by the velocity command), and the rate of
//! change of the corrections (their derivative from the measured velocity and error). ArduPilot shapes a velocity target through
//! a jerk-limited square-root controller (flight.md: 63% of a step only after ~0.65 s); an
//! acceleration given with it goes through the shaping at once, so the corrections act with the
//! vehicle's own delay (the attitude loop, ~0.2 s), not the shaping's.
//!
//! [`Chaser`] is the baseline: a position setpoint moving along the path at the same speed,
//! which the autopilot's position controller chases (the waypoint approach).

use super::line::{Line, Projection};
use crate::mav::frame::Wall3;

/// Gains and limits of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Cross-track proportional gain, 1/s.
    pub kp: f64,
    /// Cross-track derivative gain (on the measured lateral velocity), dimensionless.
    pub kd: f64,
    /// Cross-track integral gain, 1/s².
    pub ki: f64,
    /// Wall-distance proportional gain, 1/s.
    pub kp_d: f64,
    /// Wall-distance derivative gain.
    pub kd_d: f64,
    /// Wall-distance integral gain, 1/s².
    pub ki_d: f64,
    /// Speed error gain along the path.
    pub k_speed: f64,
    /// Time constant of the autopilot's velocity loop assumed by the feed-forward, s.
    pub tau: f64,
    /// How far ahead on the path the curvature of the centripetal feed-forward is taken, s
    /// (the autopilot's shaping delays an acceleration by about this much).
    pub preview: f64,
    /// Acceleration of the run-up ramp, m/s².
    pub accel: f64,
    /// Largest correction speed across the path and to the wall, m/s.
    pub max_correction: f64,
    /// Share of the corrections' rate of change sent as acceleration feed-forward (0: velocity
    /// setpoints alone), dimensionless.
    pub k_rate: f64,
    /// Largest acceleration feed-forward, m/s².
    pub max_accel: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            kp: 2.5,
            kd: 0.5,
            ki: 1.5,
            kp_d: 2.0,
            kd_d: 0.4,
            ki_d: 0.8,
            k_speed: 0.8,
            tau: 0.25,
            preview: 0.15,
            accel: 1.0,
            max_correction: 0.6,
            k_rate: 1.0,
            max_accel: 2.0,
        }
    }
}

/// What the tracker measured and commanded on one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The spray point's place on the line.
    pub proj: Projection,
    /// Speed along the path, m/s.
    pub along: f64,
    /// Profile speed, m/s.
    pub v_ref: f64,
    /// Wall-distance error (measured minus wanted), m.
    pub d_err: f64,
    /// The velocity setpoint, wall frame, m/s.
    pub cmd: Wall3,
    /// The acceleration feed-forward sent with it, wall frame, m/s².
    pub acc: Wall3,
}

/// One pass along a line with velocity setpoints.
#[derive(Debug, Clone)]
pub struct Tracker {
    /// The gains.
    pub gains: Gains,
    /// Painting speed, m/s.
    pub speed: f64,
    /// Wanted wall distance, m.
    pub standoff: f64,
    /// Arc length where the pass ends (at rest), m.
    pub s_stop: f64,
    /// Arc length from which the brake may begin, m (the paint must have stopped by then).
    pub s_brake: f64,
    s: f64,
    t0: f64,
    last_t: Option<f64>,
    i_ct: f64,
    i_d: f64,
}

impl Tracker {
    /// A pass starting at rest at arc length `s_begin` at vehicle time `t0`.
    pub fn new(
        gains: Gains,
        speed: f64,
        standoff: f64,
        s_begin: f64,
        s_brake: f64,
        s_stop: f64,
        t0: f64,
    ) -> Tracker {
        Tracker {
            gains,
            speed,
            standoff,
            s_stop,
            s_brake,
            s: s_begin,
            t0,
            last_t: None,
            i_ct: 0.0,
            i_d: 0.0,
        }
    }

    /// The arc length reached, m.
    pub fn s(&self) -> f64 {
        self.s
    }

    /// The speed profile at arc length `s`, time `t`: (speed, its acceleration).
    fn profile(&self, s: f64, t: f64) -> (f64, f64) {
        let g = &self.gains;
        let ramp = g.accel * (t - self.t0).max(0.0);
        let (mut v, mut a) = if ramp < self.speed {
            (ramp, g.accel)
        } else {
            (self.speed, 0.0)
        };
        if s > self.s_brake {
            let left = (self.s_stop - s).max(0.0);
            let span = (self.s_stop - self.s_brake).max(1e-3);
            let decel = (self.speed * self.speed / (2.0 * span)).max(0.2);
            let vb = (2.0 * decel * left).sqrt();
            if vb < v {
                v = vb;
                a = -decel;
            }
        }
        (v, a)
    }

    /// True once the pass has come to its end.
    pub fn done(&self, along: f64) -> bool {
        self.s >= self.s_stop - 0.01 || (self.s > self.s_brake && along.abs() < 0.03)
    }

    /// One control step at vehicle time `t`: spray point `paint` (wall x, y), body velocity
    /// `vel` and wall distance `d`; `hold_speed` keeps the profile from braking (the valve is
    /// still open).
    pub fn step(&mut self, line: &Line, t: f64, paint: [f64; 2], vel: Wall3, d: f64) -> Step {
        let g = self.gains;
        let dt = self.last_t.map_or(0.0, |l| (t - l).clamp(0.0, 0.1));
        self.last_t = Some(t);
        let proj = line.project(paint, self.s, 0.5);
        self.s = proj.s;
        let tn = proj.tangent;
        let n = [-tn[1], tn[0]];
        let along = vel[0] * tn[0] + vel[1] * tn[1];
        let lat_v = vel[0] * n[0] + vel[1] * n[1];
        let (v_ref, a_ref) = self.profile(proj.s, t);
        let v_along =
            (v_ref + g.tau * a_ref + g.k_speed * (v_ref - along)).clamp(-0.2, 1.6 * self.speed.max(0.1));
        let e = proj.lateral;
        self.i_ct = (self.i_ct + e * dt).clamp(-0.05, 0.05);
        let raw_n = -g.kp * e - g.kd * lat_v - g.ki * self.i_ct;
        let v_n = raw_n.clamp(-g.max_correction, g.max_correction);
        let d_err = d - self.standoff;
        // Not integrated while the drone closes a gap beyond DISTANCE_I_WINDOW within
        // DISTANCE_I_CLOSING: a run-up begun 2-3 cm out (within the settle's tolerance) wound the
        // integrator up and carried the pass 3 mm inside the standoff on average (lines 3%
        // narrower than planned). A push that holds it off is integrated as before (the gap
        // then closes slowly or not at all).
        let closing = -d_err.signum() * vel[2];
        if d_err.abs() < DISTANCE_I_WINDOW || closing * DISTANCE_I_CLOSING < d_err.abs() {
            self.i_d = (self.i_d + d_err * dt).clamp(-0.1, 0.1);
        }
        let raw_d = -g.kp_d * d_err - g.kd_d * vel[2] - g.ki_d * self.i_d;
        let v_d = raw_d.clamp(-g.max_correction, g.max_correction);
        let cmd = [v_along * tn[0] + v_n * n[0], v_along * tn[1] + v_n * n[1], v_d];
        // The path's own acceleration: v² κ towards the centre of the curve, κ the signed
        // curvature of the circle through the path's points [`CURVE_WINDOW`] before and after
        // the point `preview` s ahead (a polyline's tangent turns only at its vertices; the circle
        // through three points spreads the turn over the window). The tangential acceleration
        // of the profile is not sent: the velocity command already leads it (`tau a_ref`).
        let s_look = proj.s + v_ref * g.preview;
        let kappa = menger(
            line.at(s_look - CURVE_WINDOW),
            line.at(s_look),
            line.at(s_look + CURVE_WINDOW),
        );
        let lk = [-tn[1], tn[0]];
        let a_path = [v_ref * v_ref * kappa * lk[0], v_ref * v_ref * kappa * lk[1]];
        // The corrections' rate of change (zero while a correction is at its limit).
        let rate_n = if raw_n.abs() < g.max_correction {
            -g.kp * lat_v - g.ki * e
        } else {
            0.0
        };
        let rate_d = if raw_d.abs() < g.max_correction {
            -g.kp_d * vel[2] - g.ki_d * d_err
        } else {
            0.0
        };
        let lim = |a: f64| a.clamp(-g.max_accel, g.max_accel);
        let acc = [
            lim(a_path[0] + g.k_rate * rate_n * n[0]),
            lim(a_path[1] + g.k_rate * rate_n * n[1]),
            lim(g.k_rate * rate_d),
        ];
        Step {
            proj,
            along,
            v_ref,
            d_err,
            cmd,
            acc,
        }
    }
}

/// Wall-distance error within which the distance loop integrates while closing it, m.
pub const DISTANCE_I_WINDOW: f64 = 0.01;

/// Beyond [`DISTANCE_I_WINDOW`], the distance loop integrates unless the gap would close within
/// this at the measured speed, s.
pub const DISTANCE_I_CLOSING: f64 = 3.0;

/// How far ArduPilot travels stopping from a speed, per m/s of it, m/(m/s) (from 0.5 m/s after
/// a zero velocity target: 0.36-0.40 m, in 1.1-1.5 s; docs/ardupilot.md).
pub const BRAKE_TIME: f64 = 0.8;

/// The wall-normal part of a velocity setpoint, `v` m/s with its acceleration feed-forward `a`
/// m/s² (positive away from the wall), limited so that it may be the last one the autopilot
/// hears: flown blind for `hold` s (GUID_TIMEOUT: ArduPilot keeps a velocity target that long,
/// integrating its acceleration into it) and then braked ([`BRAKE_TIME`]), it closes at most
/// `room` m on the wall. Half the room is the acceleration's at most; motion away from the
/// wall is never limited; with no room (`room` <= 0) the setpoint may not approach at all.
pub fn blind_limit(v: f64, a: f64, room: f64, hold: f64) -> (f64, f64) {
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    let (v, a) = (finite(v), finite(a));
    let room = finite(room).max(0.0);
    let hold = finite(hold).max(0.0);
    // Closing distance, per unit of approach, of a speed and of an acceleration held `hold` s.
    let per_v = hold + BRAKE_TIME;
    let per_a = 0.5 * hold * hold + hold * BRAKE_TIME;
    let a = if per_a > 0.0 {
        a.max(-0.5 * room / per_a)
    } else {
        a
    };
    let used = (-a).max(0.0) * per_a;
    let v = v.max(-(room - used).max(0.0) / per_v);
    (v, a)
}

/// The baseline: a position setpoint moving along the line at the painting speed.
#[derive(Debug, Clone)]
pub struct Chaser {
    speed: f64,
    standoff: f64,
    accel: f64,
    s_begin: f64,
    s_stop: f64,
    t0: f64,
    s_proj: f64,
}

impl Chaser {
    /// A setpoint starting at rest at `s_begin` at time `t0`, stopping at `s_stop`.
    pub fn new(speed: f64, standoff: f64, accel: f64, s_begin: f64, s_stop: f64, t0: f64) -> Chaser {
        Chaser {
            speed,
            standoff,
            accel,
            s_begin,
            s_stop,
            t0,
            s_proj: s_begin,
        }
    }

    /// The setpoint's arc length at time `t`.
    pub fn s_ref(&self, t: f64) -> f64 {
        let dt = (t - self.t0).max(0.0);
        let t_ramp = self.speed / self.accel;
        let s = if dt < t_ramp {
            0.5 * self.accel * dt * dt
        } else {
            0.5 * self.speed * t_ramp + self.speed * (dt - t_ramp)
        };
        (self.s_begin + s).min(self.s_stop)
    }

    /// The position setpoint `[x, y, d]` at time `t`, and where the spray point is on the line.
    pub fn step(&mut self, line: &Line, t: f64, paint: [f64; 2]) -> (Wall3, Projection) {
        let p = line.at(self.s_ref(t));
        let proj = line.project(paint, self.s_proj, 0.5);
        self.s_proj = proj.s;
        ([p[0], p[1], self.standoff], proj)
    }

    /// True when the setpoint has stopped and the drone has caught up.
    pub fn done(&self, t: f64) -> bool {
        self.s_ref(t) >= self.s_stop && self.s_proj >= self.s_stop - 0.05
    }
}

/// Half the stretch of path the feed-forward's curvature is taken over, m: longer than the
/// segments of a planned curve (a 0.7 m arc in 40 segments has 5.5 cm ones), short against the
/// curves a drone paints (split-corners cuts the sharp turns).
const CURVE_WINDOW: f64 = 0.1;

/// The tightest curve of `line` between arc lengths `from` and `to` as fly's feed-forward sees
/// it: the largest |curvature|, 1/m, of the circles through the points [`CURVE_WINDOW`] before
/// and after each point, sampled every 2 cm (and at both ends).
pub fn max_curvature(line: &Line, from: f64, to: f64) -> f64 {
    if to.partial_cmp(&from) != Some(std::cmp::Ordering::Greater) {
        return 0.0;
    }
    let n = ((to - from) / 0.02).ceil().clamp(1.0, 1e8) as usize;
    (0..=n)
        .map(|i| {
            let s = from + (to - from) * i as f64 / n as f64;
            menger(line.at(s - CURVE_WINDOW), line.at(s), line.at(s + CURVE_WINDOW)).abs()
        })
        .fold(0.0, f64::max)
}

/// The signed curvature (1/m, positive turning left) of the circle through `a`, `b`, `c`.
fn menger(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
    let cross = u[0] * v[1] - u[1] * v[0];
    let l = u[0].hypot(u[1]) * (c[0] - b[0]).hypot(c[1] - b[1]) * v[0].hypot(v[1]);
    if l > 1e-12 { 2.0 * cross / l } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order velocity loop (time constant `tau`) and a steady push across the path.
    fn fly(tau: f64, push: [f64; 3]) -> Vec<(f64, Step)> {
        fly_from(tau, push, 0.6)
    }

    /// [`fly`] from `d0` m off the wall (the standoff is 0.6).
    fn fly_from(tau: f64, push: [f64; 3], d0: f64) -> Vec<(f64, Step)> {
        let line = Line::through(&[[0.0, 1.0], [4.0, 1.0]]);
        let mut tr = Tracker::new(Gains::default(), 0.5, 0.6, 0.0, 3.0, 3.5, 0.0);
        let (mut p, mut v) = ([0.0, 1.0, d0], [0.0; 3]);
        let dt = 0.02;
        let mut out = Vec::new();
        for k in 0..600 {
            let t = k as f64 * dt;
            // The push moves the drone; the velocity measured is its ground speed.
            let measured = [v[0] + push[0], v[1] + push[1], v[2] + push[2]];
            let st = tr.step(&line, t, [p[0], p[1]], measured, p[2]);
            for i in 0..3 {
                v[i] += (st.cmd[i] - v[i]) * dt / tau;
                p[i] += (v[i] + push[i]) * dt;
            }
            out.push((t, st));
        }
        out
    }

    #[test]
    fn in_calm_air_the_pass_reaches_speed_and_tracks_the_line() {
        let run = fly(0.25, [0.0; 3]);
        let steady: Vec<&Step> = run
            .iter()
            .filter(|(t, _)| *t > 2.0 && *t < 5.0)
            .map(|r| &r.1)
            .collect();
        assert!(!steady.is_empty());
        for s in &steady {
            assert!((s.along - 0.5).abs() < 0.01, "speed {}", s.along);
            assert!(s.proj.lateral.abs() < 1e-3, "cross-track {}", s.proj.lateral);
        }
        let last = run.last().unwrap().1;
        assert!(
            last.proj.s > 3.3 && last.along.abs() < 0.05,
            "stops at the end: {last:?}"
        );
    }

    #[test]
    fn a_steady_push_across_the_path_is_integrated_away() {
        let run = fly(0.25, [0.0, 0.05, 0.03]);
        let late: Vec<&Step> = run
            .iter()
            .filter(|(t, _)| *t > 4.0 && *t < 6.0)
            .map(|r| &r.1)
            .collect();
        for s in &late {
            assert!(s.proj.lateral.abs() < 0.004, "cross-track {}", s.proj.lateral);
            assert!(s.d_err.abs() < 0.006, "distance {}", s.d_err);
        }
    }

    #[test]
    fn a_pass_begun_off_the_standoff_closes_on_it_without_winding_into_the_wall() {
        // 3 cm out, as a settle may leave it, behind the loop the gains assume (Gains::tau):
        // the loop closes the gap, and the integrator, held while the gap closes (beyond
        // DISTANCE_I_WINDOW), does not carry it far inside.
        let run = fly_from(0.25, [0.0; 3], 0.63);
        let inside = run.iter().map(|(_, s)| s.d_err).fold(0.0, f64::min);
        let late = run
            .iter()
            .filter(|(t, _)| *t > 6.0)
            .map(|(_, s)| s.d_err.abs())
            .fold(0.0, f64::max);
        // (Integrated all along, it went 5.4 mm inside.)
        assert!(inside > -0.002, "{:.1} mm inside the standoff", inside * 1000.0);
        assert!(late < 0.001, "{:.1} mm off after 6 s", late * 1000.0);
    }

    #[test]
    fn the_acceleration_feed_forward_leads_the_corrections_and_bends_with_the_curve() {
        let g = Gains::default();
        // On a straight line, on it, at speed, drifting 0.1 m/s to the left (+n) and 0.05 m/s
        // towards the wall: the feed-forward opposes both at the corrections' rate.
        let line = Line::through(&[[0.0, 1.0], [4.0, 1.0]]);
        let mut tr = Tracker::new(g, 0.5, 0.6, 0.0, 3.0, 3.5, 0.0);
        let _ = tr.step(&line, 1.9, [1.0, 1.0], [0.5, 0.1, -0.05], 0.6);
        let st = tr.step(&line, 2.0, [1.05, 1.0], [0.5, 0.1, -0.05], 0.6);
        assert!(st.acc[0].abs() < 1e-9, "no curve, no speed change: {:?}", st.acc);
        assert!((st.acc[1] - (-g.kp * 0.1)).abs() < 0.02, "{:?}", st.acc);
        assert!((st.acc[2] - g.kp_d * 0.05).abs() < 0.02, "{:?}", st.acc);
        // On a circle of radius 0.7 m at 0.5 m/s, on the path: v^2 / r towards the centre.
        let c = [2.0, 2.0];
        let arc: Vec<[f64; 2]> = (0..=200)
            .map(|k| {
                let a = std::f64::consts::PI * f64::from(k) / 200.0;
                [c[0] + 0.7 * a.cos(), c[1] + 0.7 * a.sin()]
            })
            .collect();
        let line = Line::through(&arc);
        let mut tr = Tracker::new(g, 0.5, 0.6, 1.0, 1.9, 2.1, 0.0);
        let s = 0.7 * std::f64::consts::FRAC_PI_2;
        let at = line.at(s);
        let tn = line.tangent(s);
        let v = [0.5 * tn[0], 0.5 * tn[1], 0.0];
        let _ = tr.step(&line, 9.98, at, v, 0.6);
        let st = tr.step(&line, 10.0, at, v, 0.6);
        let to_centre = [c[0] - at[0], c[1] - at[1]];
        let r = to_centre[0].hypot(to_centre[1]);
        let inward = (st.acc[0] * to_centre[0] + st.acc[1] * to_centre[1]) / r;
        assert!(
            st.v_ref > 0.45 && (inward - st.v_ref * st.v_ref / 0.7).abs() < 0.03,
            "centripetal {inward} at {} m/s: {:?}",
            st.v_ref,
            st.acc
        );
        assert!(st.acc[0].abs() <= g.max_accel && st.acc[1].abs() <= g.max_accel);
    }

    /// How far a setpoint's wall-normal part, flown blind for `hold` s then braked, closes on
    /// the wall, m: its own speed and acceleration integrated over a fine time step.
    fn closing(v: f64, a: f64, hold: f64) -> f64 {
        let dt = 1e-4;
        let (mut x, mut t) = (0.0, 0.0);
        while t < hold {
            x += (v + a * t) * dt;
            t += dt;
        }
        x += (v + a * hold) * BRAKE_TIME;
        -x
    }

    #[test]
    fn a_setpoint_flown_blind_closes_on_the_wall_at_most_by_the_room() {
        for &(v, a) in &[
            (-0.3, 0.0),
            (-0.05, -0.2),
            (0.0, -1.0),
            (-0.6, -2.0),
            (-0.01, 0.0),
        ] {
            for &room in &[0.0, 0.015, 0.055, 0.3] {
                for &hold in &[0.5, 1.0, 3.0] {
                    let (lv, la) = blind_limit(v, a, room, hold);
                    let c = closing(lv, la, hold);
                    assert!(
                        c <= room + 1e-3,
                        "{v},{a} room {room} hold {hold}: {lv},{la} closes {c}"
                    );
                    // It only ever slows the approach, and keeps a setpoint that fits.
                    assert!(lv >= v && la >= a && lv <= v.max(0.0) && la <= a.max(0.0));
                }
            }
        }
        // Away from the wall: untouched, whatever the room.
        assert_eq!(blind_limit(0.2, 0.5, 0.0, 3.0), (0.2, 0.5));
        // Nothing known (a NaN wall distance, setpoint or hold): no approach.
        assert_eq!(blind_limit(-0.3, -1.0, f64::NAN, 3.0), (0.0, 0.0));
        assert_eq!(blind_limit(f64::NAN, f64::NAN, 0.05, 3.0), (0.0, 0.0));
        let (v, a) = blind_limit(-0.3, 0.0, 0.05, f64::NAN);
        assert!(v == -0.05 / BRAKE_TIME && a == 0.0, "{v} {a}");
        // A 3 s hold at 5.5 cm of room: under 2 cm/s towards the wall; at 1 s, about 3 cm/s.
        let (v3, _) = blind_limit(-1.0, 0.0, 0.055, 3.0);
        let (v1, _) = blind_limit(-1.0, 0.0, 0.055, 1.0);
        assert!(
            (v3 + 0.055 / 3.8).abs() < 1e-9 && (v1 + 0.055 / 1.8).abs() < 1e-9,
            "{v3} {v1}"
        );
        // A small approach that fits is sent as it is.
        assert_eq!(blind_limit(-0.01, 0.0, 0.055, 1.0), (-0.01, 0.0));
    }

    #[test]
    fn the_tightest_curve_is_the_circles_and_a_straight_line_has_none() {
        let circle = |r: f64, n: usize| -> Vec<[f64; 2]> {
            (0..=n)
                .map(|i| {
                    let a = i as f64 / n as f64 * std::f64::consts::TAU;
                    [2.0 + r * a.cos(), 2.0 + r * a.sin()]
                })
                .collect()
        };
        for r in [0.15, 0.25, 0.5, 1.0] {
            // 2 cm segments, as svg2paths flattens curves finely.
            let line = Line::through(&circle(r, (std::f64::consts::TAU * r / 0.02) as usize));
            let k = max_curvature(&line, 0.0, line.len());
            assert!((k * r - 1.0).abs() < 0.03, "r {r}: curvature {k}");
        }
        let straight = Line::through(&[[0.0, 1.0], [1.0, 1.0], [3.0, 1.0]]);
        assert_eq!(max_curvature(&straight, 0.0, straight.len()), 0.0);
        // A line with a curve only beyond the stretch looked at: none within it.
        let mut pts = vec![[0.0, 1.0], [2.0, 1.0]];
        pts.extend(
            circle(0.2, 36)
                .iter()
                .map(|p| [p[0], p[1] - 0.8])
                .skip(27)
                .take(5),
        );
        let l = Line::through(&pts);
        assert!(max_curvature(&l, 0.0, 1.5) < 1e-9 && max_curvature(&l, 0.0, l.len()) > 1.0);
        assert_eq!(max_curvature(&l, 1.0, 1.0), 0.0);
    }

    #[test]
    fn the_chaser_moves_its_setpoint_at_the_speed() {
        let line = Line::through(&[[0.0, 1.0], [4.0, 1.0]]);
        let mut c = Chaser::new(0.5, 0.6, 1.0, 0.0, 3.0, 0.0);
        assert!((c.s_ref(0.5) - 0.125).abs() < 1e-12);
        assert!((c.s_ref(2.5) - (0.125 + 1.0)).abs() < 1e-12);
        assert_eq!(c.s_ref(100.0), 3.0);
        let (p, _) = c.step(&line, 2.5, [1.0, 1.0]);
        assert!((p[0] - 1.125).abs() < 1e-12 && p[2] == 0.6);
    }
}
