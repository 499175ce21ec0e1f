//! Synthetic X4 revolutions of a brick wall, with known truth, as samples and as the byte stream
//! the device sends.
//!
//! The wall is the plane `d = 0` of the wall frame: bricks 215 x 65 mm with 10 mm mortar joints
//! recessed 8 mm, each brick's face a little proud or shy of the plane (sigma 0.7 mm), courses
//! offset by half a brick; optional windows (glass the laser mostly passes: returns from the room
//! 3.5 m behind, no return, or the glass 12 cm deep); an optional person (a vertical cylinder);
//! a fraction of stray returns anywhere short of the true range (dust, rain, multipath). Range
//! noise is Gaussian ([`BrickWall::range_sigma`]) and ranges are quantised to the X4's 0.25 mm.
//!
//! A revolution is 720 samples 0.5 degrees apart (the X4 gives ~714 at 7 Hz), sent as one start
//! packet and packets of 40 samples. The X4 reports raw angles that [`super::protocol`] corrects
//! by the triangulation term; the renderer inverts that, so a corrected angle is the beam's true
//! direction.

use super::protocol::{Sample, angle_correction, encode_packet};
use crate::sim::rng::Noise;

/// A window: a recess in the wall, metres, wall frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Left edge x.
    pub x0: f64,
    /// Right edge x.
    pub x1: f64,
    /// Bottom y.
    pub y0: f64,
    /// Top y.
    pub y1: f64,
}

/// A person on the lift: a vertical cylinder, wall frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Person {
    /// Centre x, metres.
    pub x: f64,
    /// Centre distance from the wall, metres.
    pub d: f64,
    /// Radius, metres.
    pub radius: f64,
}

/// The wall the LiDAR sees.
#[derive(Debug, Clone, PartialEq)]
pub struct BrickWall {
    /// Brick length, metres.
    pub brick: f64,
    /// Brick height, metres.
    pub course: f64,
    /// Mortar joint width, metres.
    pub joint: f64,
    /// Joint recess, metres.
    pub joint_depth: f64,
    /// Brick face irregularity, sigma, metres.
    pub face_sigma: f64,
    /// Windows.
    pub windows: Vec<Window>,
    /// A person, if any.
    pub person: Option<Person>,
    /// Fraction of samples that are stray returns.
    pub clutter: f64,
    /// Range noise sigma, metres.
    pub range_sigma: f64,
}

impl Default for BrickWall {
    fn default() -> Self {
        BrickWall {
            brick: 0.215,
            course: 0.065,
            joint: 0.010,
            joint_depth: 0.008,
            face_sigma: 0.0007,
            windows: Vec::new(),
            person: None,
            clutter: 0.05,
            range_sigma: 0.0015,
        }
    }
}

/// Where the LiDAR is: its centre in the wall frame, the drone's yaw from facing the wall, and
/// its roll and pitch (the scan plane is the body's horizontal plane: tilted, it cuts the wall
/// in a line further away than the wall, [`crate::lidar::fit::level`] undoes that).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarPose {
    /// Along the wall, metres.
    pub x: f64,
    /// Height of the scan plane, metres.
    pub y: f64,
    /// Distance of the LiDAR's centre from the wall face, metres.
    pub d: f64,
    /// Yaw from facing the wall, radians (positive: nose towards `+x`).
    pub yaw: f64,
    /// Roll, radians (NED body convention, right side down positive).
    pub roll: f64,
    /// Pitch, radians (nose up positive).
    pub pitch: f64,
}

impl LidarPose {
    /// A level LiDAR at `x`, `y`, `d` with `yaw` from facing the wall.
    pub fn level(x: f64, y: f64, d: f64, yaw: f64) -> LidarPose {
        LidarPose {
            x,
            y,
            d,
            yaw,
            roll: 0.0,
            pitch: 0.0,
        }
    }

    /// The beam at body angle `a` (radians, clockwise from ahead) as a wall-frame unit vector
    /// `[x, y, d]`.
    pub fn beam(&self, a: f64) -> [f64; 3] {
        crate::sim::devices::body_to_wall(
            [a.cos(), a.sin(), 0.0],
            self.roll,
            self.pitch,
            self.yaw - std::f64::consts::FRAC_PI_2,
        )
    }
}

/// Samples per revolution and their spacing (a multiple of the protocol's 1/64 degree).
pub const SAMPLES: usize = 720;
const STEP_DEG: f64 = 0.5;
const PACKET: usize = 40;

/// A deterministic per-brick offset in [-1, 1] (hash of the brick's indices).
fn brick_hash(i: i64, j: i64) -> f64 {
    let mut z =
        (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z ^= z >> 31;
    z = z.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^= z >> 29;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

impl BrickWall {
    /// Depth of the wall surface behind the plane `d = 0` at `(x, y)`: 0 on a brick face (plus
    /// its irregularity), the joint depth in a joint.
    pub fn surface_depth(&self, x: f64, y: f64) -> f64 {
        let pitch_y = self.course + self.joint;
        let row = (y / pitch_y).floor();
        if y - row * pitch_y >= self.course {
            return self.joint_depth;
        }
        let pitch_x = self.brick + self.joint;
        let shift = if (row as i64).rem_euclid(2) == 1 {
            pitch_x / 2.0
        } else {
            0.0
        };
        let col = ((x + shift) / pitch_x).floor();
        if x + shift - col * pitch_x >= self.brick {
            return self.joint_depth;
        }
        // 1.7 sigma bound of a uniform variable with this standard deviation.
        -self.face_sigma * 3f64.sqrt() * brick_hash(col as i64, row as i64)
    }

    /// The true distance from the LiDAR to the wall *surface* its scan plane cuts at this
    /// height (the brick faces' plane, or the mortar's in a bed joint), perpendicular to the
    /// wall: what a fit should read, levelled ([`crate::lidar::fit::level`]) when tilted.
    pub fn truth_distance(&self, pose: &LidarPose) -> f64 {
        let pitch_y = self.course + self.joint;
        let row = (pose.y / pitch_y).floor();
        if pose.y - row * pitch_y >= self.course {
            pose.d + self.joint_depth
        } else {
            pose.d
        }
    }

    /// The range along the beam at body angle `a` (radians, clockwise from ahead), without
    /// noise: `None` for no return.
    fn trace(&self, pose: &LidarPose, a: f64, noise: &mut Noise) -> Option<f64> {
        let [ex, ey, ed] = pose.beam(a);
        let mut best: Option<f64> = None;
        if let Some(pp) = self.person {
            // The person is an upright cylinder: the ray against its circle in the (x, d) plane.
            let (ox, od) = (pose.x - pp.x, pose.d - pp.d);
            let aa = ex * ex + ed * ed;
            let b = ox * ex + od * ed;
            let cc = ox * ox + od * od - pp.radius * pp.radius;
            let disc = b * b - aa * cc;
            if disc >= 0.0 && aa > 1e-12 {
                let t = (-b - disc.sqrt()) / aa;
                if t > 0.0 {
                    best = Some(t);
                }
            }
        }
        // How fast the beam closes on the wall.
        let c = -ed;
        if c > 1e-6 {
            let t0 = pose.d / c;
            let x = pose.x + t0 * ex;
            let y = pose.y + t0 * ey;
            if let Some(_w) = self
                .windows
                .iter()
                .find(|w| x >= w.x0 && x <= w.x1 && y >= w.y0 && y <= w.y1)
            {
                let u = noise.uniform();
                let t = if u < 0.6 {
                    Some((pose.d + 3.5) / c)
                } else if u < 0.85 {
                    None
                } else {
                    Some((pose.d + 0.12) / c)
                };
                if let Some(t) = t {
                    best = Some(best.map_or(t, |b| b.min(t)));
                }
            } else {
                let depth = self.surface_depth(x, y);
                let t = (pose.d + depth) / c;
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        }
        best
    }

    /// One revolution's samples, corrected angles (degrees) and ranges (metres, 0 = no return),
    /// `phase` degrees (a multiple of 1/64) being the first raw angle.
    pub fn revolution(&self, pose: &LidarPose, phase: f64, noise: &mut Noise) -> (Vec<f64>, Vec<u16>) {
        let mut raw_angles = Vec::with_capacity(SAMPLES);
        let mut words = Vec::with_capacity(SAMPLES);
        for i in 0..SAMPLES {
            let raw = phase + i as f64 * STEP_DEG;
            // The true direction is raw + correction(range along it): fixed-point iteration.
            let mut ang = raw;
            for _ in 0..4 {
                // Probes draw from copies of the noise, so each sees the same window draw.
                let r = self.trace(pose, ang.to_radians(), &mut noise.clone());
                ang = raw + angle_correction(r.map_or(0.0, |r| r * 1000.0));
            }
            let range = self.trace(pose, ang.to_radians(), noise);
            let mut r = match range {
                Some(r) if (0.12..10.0).contains(&r) => r + noise.gauss(self.range_sigma),
                _ => 0.0,
            };
            if r > 0.0 && noise.uniform() < self.clutter {
                r *= noise.between(0.15, 0.95);
            }
            let word = (r * 4000.0).round().clamp(0.0, f64::from(u16::MAX)) as u16;
            raw_angles.push(raw);
            words.push(word);
        }
        (raw_angles, words)
    }

    /// One revolution as the samples [`super::protocol::Parser`] would decode.
    pub fn samples(&self, pose: &LidarPose, noise: &mut Noise) -> Vec<Sample> {
        let (raw, words) = self.revolution(pose, 0.0, noise);
        raw.iter()
            .zip(&words)
            .filter(|(_, w)| **w > 0)
            .map(|(&a, &w)| {
                let mm = f64::from(w) / 4.0;
                Sample {
                    angle: (a + angle_correction(mm)).rem_euclid(360.0),
                    range: mm / 1000.0,
                }
            })
            .collect()
    }

    /// One revolution as X4 bytes: a start packet, then packets of 40 samples.
    pub fn bytes(&self, pose: &LidarPose, noise: &mut Noise) -> Vec<u8> {
        let (raw, words) = self.revolution(pose, 0.0, noise);
        let mut out = encode_packet(true, raw[0], raw[0], &words[..1]);
        let mut i = 1;
        while i < SAMPLES {
            let j = (i + PACKET).min(SAMPLES);
            out.extend(encode_packet(false, raw[i], raw[j - 1], &words[i..j]));
            i = j;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::super::fit::{FitParams, fit_wall};
    use super::super::protocol::{Parser, Scanner};
    use super::*;

    fn busy_wall() -> BrickWall {
        BrickWall {
            windows: vec![Window {
                x0: 0.9,
                x1: 1.5,
                y0: 0.5,
                y1: 2.0,
            }],
            person: Some(Person {
                x: 0.5,
                d: 0.35,
                radius: 0.2,
            }),
            ..BrickWall::default()
        }
    }

    #[test]
    fn the_byte_stream_parses_back_to_a_wall_the_fit_finds() {
        let wall = busy_wall();
        let mut noise = Noise::new(11);
        let mut parser = Parser::new();
        let mut scanner = Scanner::new();
        let mut scans = Vec::new();
        let poses = [
            LidarPose::level(1.0, 1.03, 0.45, 0.03),
            LidarPose::level(1.1, 1.5, 0.52, -0.05),
            LidarPose::level(1.2, 1.2, 0.40, 0.0),
        ];
        for p in &poses {
            for pk in parser.push(&wall.bytes(p, &mut noise)) {
                scans.extend(scanner.push(&pk));
            }
        }
        // The last revolution completes when the next one starts.
        for pk in parser.push(&wall.bytes(&poses[0], &mut noise)) {
            scans.extend(scanner.push(&pk));
        }
        assert_eq!(scans.len(), 3);
        assert_eq!(parser.stats.bad_packets, 0);
        for (scan, p) in scans.iter().zip(&poses) {
            let f = fit_wall(scan, &FitParams::default()).unwrap();
            let truth = wall.truth_distance(p);
            assert!(
                (f.distance - truth).abs() < 0.002,
                "distance {} vs {truth}",
                f.distance
            );
            assert!(
                (f.yaw - p.yaw).abs().to_degrees() < 0.1,
                "yaw {} vs {}",
                f.yaw,
                p.yaw
            );
        }
    }

    #[test]
    fn joints_are_recessed_and_bricks_are_nearly_flush() {
        let w = BrickWall::default();
        assert_eq!(w.surface_depth(0.22, 0.03), w.joint_depth, "head joint");
        assert_eq!(w.surface_depth(0.1, 0.07), w.joint_depth, "bed joint");
        assert!(w.surface_depth(0.1, 0.03).abs() <= w.face_sigma * 1.8);
        // The next course is offset by half a brick.
        assert_ne!(w.surface_depth(0.22, 0.1), w.joint_depth);
    }
}
