//! Rigid-body flight of the drone: attitude, thrust, wind, propeller wash and the ground.
//!
//! Vectors are in the wall frame `[x, y, d]`: `x` along the wall, `y` up, `d` out of the wall;
//! metres, seconds. The autopilot (`super::autopilot`) flies the drone as ArduPilot does, by
//! asking for an attitude and a thrust; here the airframe follows them after a delay and a lag,
//! the thrust vector of the tilted body accelerates it, and quadratic drag on the air-relative
//! velocity, the wall's wash and gravity act on it. Nothing here knows the target: a gust moves
//! the drone until the autopilot's loops notice and correct, as on the real vehicle.
//!
//! Headings are in the wall frame, measured as NED yaw would be in flight.md's default frame
//! (0 along `+x`, `+pi/2` along `+d`, `-pi/2` facing the wall); `crate::mav::frame::WallFrame`
//! converts them to the autopilot's NED yaw.

use super::rng::Noise;

/// A wall-frame vector `[x, y, d]`.
pub type V3 = [f64; 3];

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// `a + b`.
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `k a`.
pub fn scale(a: V3, k: f64) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// `|a|`.
pub fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// `a` shortened to at most `max` long.
pub fn clamp_norm(a: V3, max: f64) -> V3 {
    let n = norm(a);
    if n > max && n > 0.0 { scale(a, max / n) } else { a }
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

/// The airframe: mass, drag, and how fast attitude and thrust follow the autopilot.
///
/// The autopilot (ArduPilot's attitude controller) asks for a roll, a pitch, a yaw and a
/// thrust; the airframe follows each after a transport delay (`delay`: the rate loop, the ESCs
/// and the motors together), the attitude through a first-order lag of `att_tau` (ArduPilot's
/// attitude controller with its ATC_INPUT_TC shaping: 0.1 s), the thrust through `motor_tau`. Defaults: the seed
/// hexacopter, fitted so that the velocity and take-off responses match ArduPilot Copter's as
/// measured in SITL (docs/ardupilot.md).
#[derive(Debug, Clone, PartialEq)]
pub struct Airframe {
    /// Take-off mass, kg.
    pub mass: f64,
    /// Quadratic drag coefficient `0.5 rho Cd A`, kg/m (force = `c |v| v`).
    pub drag: f64,
    /// Attitude time constant, s.
    pub att_tau: f64,
    /// Delay from the autopilot's attitude and thrust targets to the airframe acting, s.
    pub delay: f64,
    /// Thrust (motor) time constant, s.
    pub motor_tau: f64,
    /// Most thrust, as a multiple of the weight.
    pub max_thrust: f64,
    /// Yaw time constant, s.
    pub yaw_tau: f64,
    /// Yaw rate limit of the airframe, rad/s.
    pub yaw_rate_max: f64,
    /// The geometry: frame, propellers, guard, the can's boom ([`crate::rig::Rig::SEED`]).
    pub rig: crate::rig::Rig,
}

impl Default for Airframe {
    fn default() -> Self {
        Airframe {
            mass: 5.0,
            drag: 0.25,
            att_tau: 0.10,
            delay: 0.08,
            motor_tau: 0.04,
            max_thrust: 2.0,
            yaw_tau: 0.1,
            yaw_rate_max: 200f64.to_radians(),
            rig: crate::rig::Rig::SEED,
        }
    }
}

/// What the autopilot asks of the airframe this step (its attitude controller's targets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// Roll target, rad (right side down positive).
    pub roll: f64,
    /// Pitch target, rad (nose up positive).
    pub pitch: f64,
    /// Heading target in the wall frame (NED-like: 0 = along +x, -pi/2 = facing the wall), rad.
    pub yaw: f64,
    /// Thrust target as an acceleration along the body's up axis, m/s² (`G` hovers level).
    pub thrust: f64,
}

impl Control {
    /// Motors stopped, level, heading `yaw`.
    pub fn off(yaw: f64) -> Control {
        Control {
            roll: 0.0,
            pitch: 0.0,
            yaw,
            thrust: 0.0,
        }
    }
}

/// The specific thrust (`[x, y, d]`, m/s²) of `thrust` along the body's up axis at `roll`,
/// `pitch` and wall heading `yaw`.
pub fn thrust_vector(roll: f64, pitch: f64, yaw: f64, thrust: f64) -> V3 {
    // Heading frame (forward, right, down): z_body = (cos r sin p, -sin r, cos r cos p) and the
    // thrust is -thrust z_body.
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let fwd = -thrust * cr * sp;
    let right = thrust * sr;
    let down = -thrust * cr * cp;
    let (s, c) = yaw.sin_cos();
    [fwd * c - right * s, -down, fwd * s + right * c]
}

/// The roll, pitch and thrust (rad, rad, m/s²) that give specific force `f` (`[x, y, d]`)
/// at wall heading `yaw`: the inverse of [`thrust_vector`].
pub fn attitude_for(f: V3, yaw: f64) -> (f64, f64, f64) {
    let (s, c) = yaw.sin_cos();
    let fwd = f[0] * c + f[2] * s;
    let right = -f[0] * s + f[2] * c;
    let down = -f[1];
    let t = norm(f);
    if t <= 1e-9 {
        return (0.0, 0.0, 0.0);
    }
    let roll = (right / t).clamp(-1.0, 1.0).asin();
    let pitch = (-fwd).atan2(-down);
    (roll, pitch, t)
}

/// The true state of the drone.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Position of the centre of mass, m.
    pub pos: V3,
    /// Velocity, m/s.
    pub vel: V3,
    /// Acceleration of the last step, m/s².
    pub acc: V3,
    /// Roll, rad.
    pub roll: f64,
    /// Pitch, rad.
    pub pitch: f64,
    /// Heading in the wall frame (0 = along +x, -pi/2 = facing the wall), rad.
    pub yaw: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
    /// Thrust along the body's up axis, m/s².
    pub thrust: f64,
    /// Resting on the ground (the landing gear carries the weight).
    pub on_ground: bool,
    delayed: std::collections::VecDeque<Control>,
}

impl Body {
    /// At rest on the ground at `pos`, heading `yaw`.
    pub fn at(pos: V3, yaw: f64) -> Body {
        Body {
            pos,
            vel: [0.0; 3],
            acc: [0.0; 3],
            roll: 0.0,
            pitch: 0.0,
            yaw,
            yaw_rate: 0.0,
            thrust: 0.0,
            on_ground: true,
            delayed: std::collections::VecDeque::new(),
        }
    }

    /// Advances by `dt` under `control`, in `wind` (m/s) with an external acceleration `ext`,
    /// above the ground at height `ground`. Returns the vertical speed of a touchdown this
    /// step (m/s, positive), if the drone touched down.
    pub fn step(
        &mut self,
        af: &Airframe,
        control: &Control,
        wind: V3,
        ext: V3,
        ground: f64,
        dt: f64,
    ) -> Option<f64> {
        // The transport delay: act on the command of `delay` seconds ago.
        let n = (af.delay / dt).round() as usize;
        if self.delayed.is_empty() {
            // Before the first command: what the airframe does now.
            let now = Control {
                roll: self.roll,
                pitch: self.pitch,
                yaw: self.yaw,
                thrust: self.thrust,
            };
            self.delayed.extend(std::iter::repeat_n(now, n));
        }
        self.delayed.push_back(*control);
        while self.delayed.len() > n + 1 {
            self.delayed.pop_front();
        }
        let c = self.delayed.front().copied().unwrap_or(*control);
        let k_att = 1.0 - (-dt / af.att_tau.max(1e-6)).exp();
        let k_mot = 1.0 - (-dt / af.motor_tau.max(1e-6)).exp();
        let t_max = af.max_thrust * G;
        self.thrust += (c.thrust.clamp(0.0, t_max) - self.thrust) * k_mot;
        if self.on_ground {
            // The landing gear keeps the airframe level.
            self.roll = 0.0;
            self.pitch = 0.0;
        } else {
            self.roll += (c.roll - self.roll) * k_att;
            self.pitch += (c.pitch - self.pitch) * k_att;
        }
        let rate = wrap(c.yaw - self.yaw) / af.yaw_tau.max(1e-6);
        self.yaw_rate = if self.on_ground && self.thrust < 0.5 * G {
            0.0
        } else {
            rate.clamp(-af.yaw_rate_max, af.yaw_rate_max)
        };
        self.yaw = wrap(self.yaw + self.yaw_rate * dt);
        let f = thrust_vector(self.roll, self.pitch, self.yaw, self.thrust);
        let air = sub(self.vel, wind);
        let a_drag = scale(air, -af.drag / af.mass * norm(air));
        let mut acc = add(add(f, [0.0, -G, 0.0]), add(a_drag, ext));
        if self.on_ground {
            if acc[1] <= 0.0 {
                // Still resting: the ground holds it; the wind cannot slide it.
                self.vel = [0.0; 3];
                self.acc = [0.0; 3];
                self.pos[1] = ground;
                return None;
            }
            self.on_ground = false;
            acc[0] = 0.0;
            acc[2] = 0.0;
        }
        // Semi-implicit Euler: position moves with the new velocity.
        self.vel = add(self.vel, scale(acc, dt));
        self.pos = add(self.pos, scale(self.vel, dt));
        self.acc = acc;
        if self.pos[1] < ground {
            let impact = -self.vel[1];
            self.pos[1] = ground;
            self.vel = [0.0; 3];
            self.acc = [0.0; 3];
            self.on_ground = true;
            return Some(impact);
        }
        None
    }

    /// Roll and pitch, rad.
    pub fn roll_pitch(&self) -> (f64, f64) {
        (self.roll, self.pitch)
    }

    /// Thrust as a multiple of hover thrust.
    pub fn thrust_ratio(&self) -> f64 {
        self.thrust / G
    }
}

/// Wind: a mean plus Dryden-like gusts, first-order Gauss-Markov noise on each axis.
///
/// Each gust component is filtered white noise with standard deviation `gust` (vertical: half)
/// and correlation time `gust_time`, discretised exactly, so its spread does not depend on the
/// step. Extra gusts (the `gust` fault) add on top.
#[derive(Debug, Clone)]
pub struct Wind {
    /// Mean wind, m/s.
    pub mean: V3,
    /// Gust standard deviation, m/s.
    pub gust: f64,
    /// Gust correlation time, s.
    pub gust_time: f64,
    state: V3,
}

impl Wind {
    /// Wind with a mean and gust strength.
    pub fn new(mean: V3, gust: f64, gust_time: f64) -> Wind {
        Wind {
            mean,
            gust,
            gust_time: gust_time.max(1e-3),
            state: [0.0; 3],
        }
    }

    /// Advances the gusts by `dt` and returns the wind now.
    pub fn step(&mut self, noise: &mut Noise, dt: f64) -> V3 {
        if self.gust > 0.0 {
            let a = (-dt / self.gust_time).exp();
            let k = (1.0 - a * a).sqrt();
            let sig = [self.gust, 0.5 * self.gust, self.gust];
            for (x, s) in self.state.iter_mut().zip(sig) {
                *x = a * *x + s * k * noise.normal();
            }
        }
        add(self.mean, self.state)
    }
}

/// Propeller wash reflected by the wall: an acceleration pushing off the wall (`+d`),
/// `peak` m/s² when the guard touches it (`gap` 0), decaying over `length` metres.
pub fn wall_wash(gap: f64, peak: f64, length: f64) -> V3 {
    let gap = gap.max(0.0);
    [0.0, 0.0, peak * (-gap / length.max(1e-3)).exp()]
}

/// The guard's distance from the wall (m; negative: through it) for a body at `pos` (wall frame)
/// with `roll`, `pitch` and wall heading `yaw`: the nearest point of the six guard rings, each a
/// circle in the rotor plane around its propeller.
pub fn guard_gap(rig: &crate::rig::Rig, pose: &super::paint::Pose) -> f64 {
    let [_, _, up] = pose.axes();
    // A circle of radius r in the plane with normal `up` reaches r sqrt(1 - up_d^2) along d.
    let spread = rig.guard_radius() * (1.0 - up[2] * up[2]).max(0.0).sqrt();
    rig.rotors()
        .iter()
        .map(|c| pose.point([c[0], c[1], 0.0])[2] - spread)
        .fold(f64::INFINITY, f64::min)
}

/// The nozzle's distance from the wall, m: its tip on the boom, at the body's attitude (the can
/// and its boom reach 12 cm past the guard; a tip at or past the wall is a crash).
pub fn nozzle_gap(rig: &crate::rig::Rig, pose: &super::paint::Pose) -> f64 {
    pose.point(rig.nozzle)[2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: V3, b: V3) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn attitude_for_inverts_the_thrust_vector() {
        for yaw in [0.0, -FRAC_PI_2, 2.5] {
            for f in [[1.0, G, 0.0], [0.0, G + 1.0, -2.0], [-3.0, G - 2.0, 1.5]] {
                let (r, p, t) = attitude_for(f, yaw);
                assert!(close(thrust_vector(r, p, yaw, t), f), "{f:?} at {yaw}");
            }
        }
        // Facing the wall (heading -pi/2), pitching nose down accelerates towards the wall (-d).
        let f = thrust_vector(0.0, -0.1, -FRAC_PI_2, G);
        assert!(f[2] < -0.9 && f[0].abs() < 1e-12, "{f:?}");
        // Rolling right (positive) accelerates to the right of the nose: facing the wall, +x
        // (the wall's x runs to the right as seen facing it).
        let f = thrust_vector(0.1, 0.0, -FRAC_PI_2, G);
        assert!(f[0] > 0.9 && f[2].abs() < 1e-12, "{f:?}");
    }

    #[test]
    fn the_attitude_follows_its_target_after_the_delay_with_its_time_constant() {
        let af = Airframe::default();
        let mut b = Body::at([0.0, 5.0, 2.0], 0.0);
        b.on_ground = false;
        b.thrust = G;
        let c = Control {
            roll: 0.2,
            pitch: 0.0,
            yaw: 0.0,
            thrust: G,
        };
        let dt = 0.001;
        let mut t = 0.0;
        let mut t63 = None;
        while t < 1.0 {
            b.step(&af, &c, [0.0; 3], [0.0; 3], 0.0, dt);
            t += dt;
            if t < af.delay - 2.0 * dt {
                assert_eq!(b.roll, 0.0, "nothing before the delay");
            }
            if t63.is_none() && b.roll >= 0.632 * 0.2 {
                t63 = Some(t);
            }
        }
        let t63 = t63.unwrap();
        assert!((t63 - af.delay - af.att_tau).abs() < 0.01, "63% at {t63} s");
    }

    #[test]
    fn the_ground_holds_the_drone_until_the_thrust_lifts_it_and_catches_it() {
        let af = Airframe::default();
        let mut b = Body::at([0.0, 0.0, 2.0], 0.0);
        let idle = Control {
            thrust: 0.5 * G,
            ..Control::off(0.0)
        };
        for _ in 0..1000 {
            assert_eq!(b.step(&af, &idle, [3.0, 0.0, 0.0], [0.0; 3], 0.0, 0.005), None);
        }
        assert!(
            b.on_ground && b.pos == [0.0, 0.0, 2.0],
            "the wind does not slide it"
        );
        let lift = Control {
            thrust: 1.2 * G,
            ..Control::off(0.0)
        };
        for _ in 0..200 {
            b.step(&af, &lift, [0.0; 3], [0.0; 3], 0.0, 0.005);
        }
        assert!(!b.on_ground && b.pos[1] > 0.5 && b.vel[1] > 1.0, "{:?}", b.pos);
        let mut impact = None;
        for _ in 0..2000 {
            impact = impact.or(b.step(&af, &Control::off(0.0), [0.0; 3], [0.0; 3], 0.0, 0.005));
        }
        let v = impact.expect("it falls back");
        assert!(
            v > 3.0 && b.on_ground && b.pos[1] == 0.0,
            "touched down at {v} m/s"
        );
    }

    #[test]
    fn yaw_is_rate_limited_and_wraps() {
        let af = Airframe {
            delay: 0.0,
            ..Airframe::default()
        };
        let mut b = Body::at([0.0, 5.0, 0.0], 0.0);
        b.on_ground = false;
        b.thrust = G;
        let c = Control {
            yaw: std::f64::consts::PI * 0.99,
            thrust: G,
            ..Control::off(0.0)
        };
        b.step(&af, &c, [0.0; 3], [0.0; 3], 0.0, 0.1);
        assert!((b.yaw - af.yaw_rate_max * 0.1).abs() < 1e-9);
        let mut b = Body::at([0.0, 5.0, 0.0], 3.0);
        b.on_ground = false;
        b.thrust = G;
        let c = Control {
            yaw: -3.0,
            thrust: G,
            ..Control::off(0.0)
        };
        b.step(&af, &c, [0.0; 3], [0.0; 3], 0.0, 0.01);
        assert!(
            b.yaw > 3.0 || b.yaw < -3.0,
            "turns the short way across pi: {}",
            b.yaw
        );
    }

    #[test]
    fn gusts_have_the_stated_spread_and_the_seed_repeats() {
        let mut n = Noise::new(3);
        let mut w = Wind::new([1.0, 0.0, 0.0], 0.8, 0.5);
        let xs: Vec<f64> = (0..400_000).map(|_| w.step(&mut n, 0.01)[0] - 1.0).collect();
        let sd = (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((sd - 0.8).abs() < 0.08, "gust sd {sd}");
        let mut n2 = Noise::new(3);
        let mut w2 = Wind::new([1.0, 0.0, 0.0], 0.8, 0.5);
        assert_eq!(w2.step(&mut n2, 0.01)[0] - 1.0, xs[0]);
    }

    #[test]
    fn wash_pushes_off_the_wall_and_fades() {
        let near = wall_wash(0.05, 0.6, 0.25)[2];
        let far = wall_wash(1.55, 0.6, 0.25)[2];
        assert!(near > 0.4 && far < 0.01 && far > 0.0);
    }

    #[test]
    fn the_nozzle_gap_is_its_tip_on_the_boom() {
        use super::super::paint::Pose;
        let rig = crate::rig::Rig::SEED;
        // Level, facing the wall, centre at the plans' standoff: the nozzle 7.5 cm from it.
        let level = Pose::level([0.0, 2.0, 0.675], -FRAC_PI_2);
        assert!((nozzle_gap(&rig, &level) - 0.075).abs() < 1e-9);
        // Turned 30 degrees the boom points away: 0.675 - 0.6 cos 30.
        let turned = Pose::level([0.0, 2.0, 0.675], -FRAC_PI_2 + 30f64.to_radians());
        let want = 0.675 - 0.6 * 30f64.to_radians().cos();
        assert!((nozzle_gap(&rig, &turned) - want).abs() < 1e-9);
        // 8 cm closer, the tip is past the wall.
        assert!(nozzle_gap(&rig, &Pose::level([0.0, 2.0, 0.595], -FRAC_PI_2)) < 0.0);
    }

    #[test]
    fn the_guard_gap_is_the_nearest_ring_and_tilt_brings_it_closer() {
        use super::super::paint::Pose;
        let rig = crate::rig::Rig::SEED;
        let level = Pose::level([0.0, 2.0, 0.675], -FRAC_PI_2);
        let g = guard_gap(&rig, &level);
        assert!((g - rig.guard_clearance(0.075)).abs() < 1e-9, "{g}");
        // Pitching nose down tips the front rings' far edge towards the wall? No: it turns the
        // rotor plane, so the rings reach less far forward; rolling leaves the front the same.
        let pitched = Pose { pitch: -0.2, ..level };
        assert!(guard_gap(&rig, &pitched) > g);
        // Turned 30 degrees, one front arm points at the wall: the guard comes closer.
        let turned = Pose::level([0.0, 2.0, 0.675], -FRAC_PI_2 + 30f64.to_radians());
        assert!(guard_gap(&rig, &turned) < g - 0.03);
    }
}
