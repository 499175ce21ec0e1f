//! How long `fly` takes: its legs between paths and its passes, timed as [`super::mission`]
//! flies them, so that `plan-spray` cuts flights to what a battery really gives and `fly`'s own
//! estimate and battery check agree with it (one model, owned here).
//!
//! Per path `fly` brakes at the end of the last pass, backs off from the painting standoff to
//! the transit distance ([`BACK_OFF_SPEED`]), moves along the wall to the next run-up point at
//! the travel speed, approaches the standoff at the approach speed, settles, and flies the pass;
//! or, when the next run-up is at most the hop distance away ([`HOP_DISTANCE`]: the next fill
//! line, the next stroke of a letter), hops there along the wall at the standoff
//! ([`HOP_SPEED`]) and settles, without backing off. Then the pass:
//! from rest up to the painting speed over the run-up, the speed held while painting, a brake
//! to rest over the end of the lead-out. Every move is a trapezoidal target at [`MOVE_ACCEL`];
//! the autopilot's position controller trails it, and a move ends only when the drone is within
//! its tolerance and nearly still, which takes a lag more (longest for the approach, which must
//! come within 3 cm). The lags were measured in
//! lock-step against the simulator (`timing_matches_a_flight` in this module's tests, and
//! docs/benchmarks.md "flight time"); ArduPilot's own position controller (PSC_* defaults) is
//! of the same order, so the figures hold to the tolerance the tests give, not to the second.

use super::control::Gains;
use crate::doc::Path;

/// Acceleration of every move's target (between paths, the back-off, the approach), m/s².
pub const MOVE_ACCEL: f64 = 0.5;
/// Speed of the back-off from the wall to the transit distance, m/s.
pub const BACK_OFF_SPEED: f64 = 0.5;
/// Default centre-of-mass distance from the wall while moving between paths, m.
pub const TRANSIT_DISTANCE: f64 = 1.2;
/// Default speed between paths, m/s.
pub const TRAVEL_SPEED: f64 = 1.0;
/// Default speed of the last approach to the wall, m/s.
pub const APPROACH_SPEED: f64 = 0.3;
/// Default longest hop from the end of a pass to the next run-up flown at the standoff without
/// backing off, m.
pub const HOP_DISTANCE: f64 = 1.0;
/// Speed of a hop along the wall at the standoff, m/s (no faster than a pass).
pub const HOP_SPEED: f64 = 0.4;
/// How close to the next run-up a hop must come before the settle, m.
pub const HOP_TOL: f64 = 0.05;
/// How close to the transit distance a back-off must come (and how far short of it a route
/// still counts as backed off), m.
pub const BACK_OFF_TOL: f64 = 0.15;
/// Time after the back-off's target has stopped until the drone is within [`BACK_OFF_TOL`]
/// and slower than 0.15 m/s (the position controller trailing its target), s. Measured.
pub const BACK_OFF_LAG: f64 = 0.5;
/// The same for a move along the wall between paths (within 0.1 m), s. Measured.
pub const TRAVEL_LAG: f64 = 0.6;
/// The same for the approach to the standoff (within 3 cm, the controller's slowest
/// convergence), s. Measured.
pub const APPROACH_LAG: f64 = 3.2;
/// The same for a hop to within [`HOP_TOL`], s. Measured: none beyond the target's own stop
/// (the drone is already at the standoff, and the settle takes the rest).
pub const HOP_LAG: f64 = 0.0;
/// Time to settle at the standoff after a hop, s. Measured (shorter than [`SETTLE`] after an
/// approach: nothing to converge on across the wall).
pub const HOP_SETTLE: f64 = 1.85;
/// Time to settle at the standoff before a pass (within 2 cm and still for 0.3 s), s. Measured.
pub const SETTLE: f64 = 2.1;
/// Time to come to rest after a pass (at least 0.3 s), s. Measured.
pub const BRAKE: f64 = 0.5;
/// Time a pass takes beyond its speed profile, s. Measured: the pass ends within 3 cm of its
/// stop, which makes up for the drone trailing the profile.
pub const PASS_LAG: f64 = 0.0;

/// Time of a rest-to-rest trapezoidal move over `d` metres at top speed `v` and acceleration
/// `a`, s.
pub fn trapezoid(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 || v <= 0.0 || a <= 0.0 {
        0.0
    } else if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    }
}

/// Time of one of fly's moves: its target at [`MOVE_ACCEL`] and `lag`, s.
pub fn move_time(d: f64, v: f64, lag: f64) -> f64 {
    trapezoid(d, v, MOVE_ACCEL) + lag
}

/// What the time of a flight depends on: fly's options that shape it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    /// Centre of mass to wall while painting (nozzle offset + spray distance), m.
    pub standoff: f64,
    /// Centre of mass to wall between paths, m.
    pub transit_distance: f64,
    /// Speed between paths, m/s.
    pub travel_speed: f64,
    /// Speed of the approach to the wall, m/s.
    pub approach_speed: f64,
    /// Longest hop between passes flown at the standoff, m (0: always back off).
    pub hop_distance: f64,
    /// The pass's run-up acceleration, m/s².
    pub accel: f64,
    /// The velocity loop's time constant the run-up allows for, s.
    pub tau: f64,
}

impl Default for Profile {
    fn default() -> Self {
        let g = Gains::default();
        Profile {
            standoff: crate::rig::Rig::SEED.nozzle[0] + crate::footprint::STANDOFF,
            transit_distance: TRANSIT_DISTANCE,
            travel_speed: TRAVEL_SPEED,
            approach_speed: APPROACH_SPEED,
            hop_distance: HOP_DISTANCE,
            accel: g.accel,
            tau: g.tau,
        }
    }
}

/// One pass as fly flies it: the painted stretch and what surrounds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pass {
    /// Painting speed, m/s.
    pub speed: f64,
    /// Length painted, m.
    pub painted: f64,
    /// Lead-out length beyond the painted end, m.
    pub lead_out: f64,
    /// Valve opening latency, s.
    pub latency: f64,
    /// Valve closing latency, s.
    pub close_latency: f64,
}

impl Pass {
    /// The pass over the whole of a planned path (its `speed` and `spray` set by plan-spray;
    /// without them, 0.5 m/s and no latency).
    pub fn of(path: &Path) -> Pass {
        let lead_out = path
            .lead_out
            .as_ref()
            .map_or(0.0, |l| crate::geom::polyline_length(l));
        let (latency, close_latency) = path
            .spray
            .as_ref()
            .map_or((0.0, 0.0), |s| (s.latency, s.close_latency()));
        Pass {
            speed: path.speed.unwrap_or(0.5),
            painted: path.length(),
            lead_out,
            latency,
            close_latency,
        }
    }
}

impl Profile {
    /// Where fly's pass over `path` begins: the run-up back from the paint start along the
    /// path's first segment (fly extends the lead-in backwards where it is shorter), wall frame.
    pub fn pass_start(&self, path: &Path) -> [f64; 2] {
        let p = Pass::of(path);
        let back = p.speed * p.latency + self.run_up(p.speed);
        let a = path.points[0];
        let b = path.points.get(1).copied().unwrap_or(a);
        let l = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if l < 1e-12 {
            return a;
        }
        [a[0] - back * (b[0] - a[0]) / l, a[1] - back * (b[1] - a[1]) / l]
    }

    /// Where fly's pass over `path` ends: at rest at the lead-out's end, wall frame.
    pub fn pass_end(path: &Path) -> [f64; 2] {
        path.lead_out
            .as_ref()
            .and_then(|l| l.last().copied())
            .unwrap_or_else(|| path.end())
    }

    /// The distance fly backs off and approaches by, m.
    fn out(&self) -> f64 {
        (self.transit() - self.standoff).max(0.0)
    }

    /// Centre of mass to wall between paths, m: the transit distance, at least 0.2 m beyond
    /// the standoff.
    pub fn transit(&self) -> f64 {
        self.transit_distance.max(self.standoff + 0.2)
    }

    /// The run-up before the valve's open command, m (as fly's mission computes it).
    pub fn run_up(&self, v: f64) -> f64 {
        v * v / (2.0 * self.accel) + v * 3.0 * self.tau + 0.05
    }

    /// Time of a pass from rest at the run-up's start to rest at the lead-out's end, s.
    pub fn pass(&self, p: &Pass) -> f64 {
        let v = p.speed;
        if v.is_nan() || v <= 0.0 {
            return f64::INFINITY;
        }
        // fly's tracker: a ramp at `accel` from rest, the speed held up to the brake point
        // (the close command's point plus its latency and 2 cm), then a constant deceleration
        // to rest at the lead-out's end (at least 0.1 m beyond the painted end).
        let ramp = v * v / (2.0 * self.accel);
        let to_brake = self.run_up(v) + v * p.latency + p.painted + v * p.close_latency + 0.02;
        let stop = p.lead_out.max(0.1) - v * p.close_latency - 0.02;
        let mut cruise = (to_brake - ramp).max(0.0);
        let brake = if stop > 0.0 {
            // At least 0.2 m/s²: a slow pass holds its speed until the last v²/(2 decel).
            let decel = (v * v / (2.0 * stop)).max(0.2);
            cruise += stop - v * v / (2.0 * decel);
            v / decel
        } else {
            0.0
        };
        v / self.accel + cruise / v + brake + PASS_LAG
    }

    /// Whether fly hops `d` metres along the wall from the end of a pass to the next run-up,
    /// staying at the standoff.
    pub fn hops(&self, d: f64) -> bool {
        d <= self.hop_distance
    }

    /// Time from the end of a pass (at rest at the standoff) to the start of the next one's
    /// run-up `d` metres away along the wall (settled at the standoff), s: a hop, or off the
    /// wall and onto it again.
    pub fn between(&self, d: f64) -> f64 {
        if self.hops(d) {
            BRAKE + move_time(d, HOP_SPEED, HOP_LAG) + HOP_SETTLE
        } else {
            self.off_wall() + self.onto_wall(d)
        }
    }

    /// Time from a hover at the transit distance to the next run-up `d` metres away along the
    /// wall, settled at the standoff: the move, the approach, the settle, s.
    pub fn onto_wall(&self, d: f64) -> f64 {
        self.travel(d) + move_time(self.out(), self.approach_speed, APPROACH_LAG) + SETTLE
    }

    /// Time from the end of a pass to a hover at the transit distance: brake and back off, s.
    pub fn off_wall(&self) -> f64 {
        BRAKE + move_time(self.out(), BACK_OFF_SPEED, BACK_OFF_LAG)
    }

    /// Time of a move `d` metres along the wall at the transit distance (to the next run-up,
    /// or home), s.
    pub fn travel(&self, d: f64) -> f64 {
        move_time(d, self.travel_speed, TRAVEL_LAG)
    }

    /// Time from the end of a pass to a hover `d` metres away along the wall (above home):
    /// off the wall, then the travel, s. The landing is the caller's.
    pub fn off_wall_to(&self, d: f64) -> f64 {
        self.off_wall() + self.travel(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_matches_closed_form() {
        // 2 m at 1 m/s, 0.5 m/s²: 2 s accelerating and braking over 1 m, 1 m at speed.
        assert!((trapezoid(2.0, 1.0, 0.5) - 4.0).abs() < 1e-12);
        // 0.25 m never reaches 1 m/s: two halves of 0.125 m at 0.5 m/s², sqrt(0.5) s each.
        assert!((trapezoid(0.25, 1.0, 0.5) - 2.0 * 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(trapezoid(0.0, 1.0, 0.5), 0.0);
    }

    #[test]
    fn a_pass_takes_its_length_at_speed_plus_the_ramps() {
        let p = Profile::default();
        let short = Pass {
            speed: 0.4,
            painted: 1.0,
            lead_out: 0.3,
            latency: 0.15,
            close_latency: 0.15,
        };
        let long = Pass {
            painted: 3.0,
            ..short
        };
        // Two more metres at 0.4 m/s: exactly 5 s more.
        assert!((p.pass(&long) - p.pass(&short) - 5.0).abs() < 1e-9);
        // The ramp from rest costs time over the line at speed.
        assert!(p.pass(&short) > 1.0 / 0.4);
    }

    #[test]
    fn moves_beyond_the_hop_distance_cost_the_back_off_and_the_approach() {
        let p = Profile {
            hop_distance: 0.5,
            ..Profile::default()
        };
        // Standoff 0.675 m, transit 1.2 m: 0.525 m out at 0.5 m/s and in at 0.3 m/s.
        let out = BRAKE + trapezoid(0.525, 0.5, 0.5) + BACK_OFF_LAG;
        let into = trapezoid(0.525, 0.3, 0.5) + APPROACH_LAG + SETTLE;
        let hop = trapezoid(1.0, 1.0, 0.5) + TRAVEL_LAG;
        assert!((p.between(1.0) - (out + hop + into)).abs() < 1e-9);
        // Farther transit distance, longer hops.
        let far = Profile {
            transit_distance: 2.0,
            ..p
        };
        assert!(far.between(1.0) > p.between(1.0) + 2.0);
    }

    #[test]
    fn a_hop_stays_at_the_wall_and_saves_the_way_out_and_in() {
        let p = Profile::default();
        let hop = BRAKE + trapezoid(0.6, HOP_SPEED, MOVE_ACCEL) + HOP_LAG + HOP_SETTLE;
        assert!((p.between(0.6) - hop).abs() < 1e-9);
        assert!(p.hops(p.hop_distance) && !p.hops(p.hop_distance + 0.01));
        // Just past the hop distance it backs off: several seconds more.
        let d = p.hop_distance + 0.01;
        assert!(
            p.between(d) > p.between(p.hop_distance) + 5.0,
            "{} {}",
            p.between(d),
            p.between(p.hop_distance)
        );
        let never = Profile {
            hop_distance: 0.0,
            ..p
        };
        assert!(never.between(0.05) > p.between(0.05) + 5.0);
    }
}
