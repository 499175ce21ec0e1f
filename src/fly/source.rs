//! Where the drone is: the position and wall-distance sources `fly` controls with.
//!
//! [`PoseSource`] is the seam for localisation: `fly`'s control law and safety checks use only
//! what a source gives ([`Fix`]: position and velocity in the wall frame; [`WallFix`]: distance
//! from the wall), each stamped with the vehicle time it refers to so staleness is judged the
//! same way for every source. [`AutopilotPose`] is today's source: the autopilot's
//! LOCAL_POSITION_NED placed in the wall frame by a [`WallFrame`], and the wall distance from
//! the forward DISTANCE_SENSOR (the LiDAR, as the sim and the seed drone's autopilot send it)
//! or, with [`WallDistance::Position`], from the position itself (ArduPilot SITL has no
//! rangefinder on a wall). The LiDAR corrects the position's `d` through a slow bias filter, so
//! the distance is as smooth and frequent as the position and as true as the LiDAR.
//!
//! A fused camera + LiDAR source (issue 12) implements the same trait: it reads its own
//! sensors in [`PoseSource::poll`], may send VISION_POSITION_ESTIMATE to the autopilot through
//! the `to_vehicle` buffer, and gives `fly` its fused estimate.

use super::telemetry::Telemetry;
use crate::mav::dialect::MavMessage;
use crate::mav::frame::{Wall3, WallFrame};
use std::collections::VecDeque;

/// A position fix in the wall frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// Vehicle time it refers to, s.
    pub t: f64,
    /// Position `[x, y, d]` of the centre of mass, m.
    pub pos: Wall3,
    /// Velocity, m/s.
    pub vel: Wall3,
}

impl Fix {
    /// The position carried forward to vehicle time `t` with the velocity.
    pub fn at(&self, t: f64) -> Wall3 {
        let dt = (t - self.t).clamp(0.0, 0.2);
        [
            self.pos[0] + self.vel[0] * dt,
            self.pos[1] + self.vel[1] * dt,
            self.pos[2] + self.vel[2] * dt,
        ]
    }
}

/// The distance of the centre of mass from the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallFix {
    /// Vehicle time of the measurement it rests on, s.
    pub t: f64,
    /// Distance, m.
    pub distance: f64,
    /// The raw sensor reading, when there is a sensor, m.
    pub sensor: Option<f64>,
}

/// A source of position and wall distance.
pub trait PoseSource: Send {
    /// A short name for logs (`autopilot`, `fused`).
    fn name(&self) -> &'static str;
    /// Takes in a message from the vehicle (after [`Telemetry::update`]).
    fn on_message(&mut self, now: f64, msg: &MavMessage, tel: &Telemetry);
    /// Reads the source's own sensors, if any; may queue messages for the autopilot.
    fn poll(&mut self, _now: f64, _to_vehicle: &mut Vec<MavMessage>) {}
    /// The latest position fix.
    fn position(&self) -> Option<Fix>;
    /// The latest wall distance.
    fn wall(&self) -> Option<WallFix>;
    /// True when the source has a wall sensor (false: the distance is the position's `d`).
    fn has_wall_sensor(&self) -> bool;
    /// What happened to the source's own sensors since the last call (warning?, text): fly
    /// logs and speaks each (a fix link failing over, a sensor falling silent).
    fn events(&mut self) -> Vec<(bool, String)> {
        Vec::new()
    }
}

/// Where the wall distance comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallDistance {
    /// The forward DISTANCE_SENSOR.
    Sensor,
    /// The position estimate's `d`.
    Position,
}

/// The autopilot's position estimate and rangefinder.
#[derive(Debug, Clone)]
pub struct AutopilotPose {
    frame: WallFrame,
    mode: WallDistance,
    lidar_latency: f64,
    fix: Option<Fix>,
    history: VecDeque<(f64, f64)>,
    bias: Option<f64>,
    last_sensor: Option<(f64, f64)>,
}

impl AutopilotPose {
    /// A source placing the autopilot's local frame by `frame`; `lidar_latency` is how late the
    /// rangefinder's readings are, s.
    pub fn new(frame: WallFrame, mode: WallDistance, lidar_latency: f64) -> AutopilotPose {
        AutopilotPose {
            frame,
            mode,
            lidar_latency,
            fix: None,
            history: VecDeque::new(),
            bias: None,
            last_sensor: None,
        }
    }

    fn d_at(&self, t: f64) -> Option<f64> {
        // The position's d nearest to time t.
        self.history
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .map(|h| h.1)
    }
}

impl PoseSource for AutopilotPose {
    fn name(&self) -> &'static str {
        "autopilot"
    }

    fn on_message(&mut self, _now: f64, msg: &MavMessage, tel: &Telemetry) {
        match msg {
            MavMessage::LOCAL_POSITION_NED(_) => {
                if let Some((t, p)) = tel.position {
                    let fix = Fix {
                        t,
                        pos: self.frame.from_ned(p.pos),
                        vel: self.frame.vec_from_ned(p.vel),
                    };
                    self.history.push_back((t, fix.pos[2]));
                    while self.history.len() > 100 {
                        self.history.pop_front();
                    }
                    self.fix = Some(fix);
                }
            }
            MavMessage::DISTANCE_SENSOR(_) if self.mode == WallDistance::Sensor => {
                if let Some((t, d)) = tel.distance
                    && self.last_sensor.is_none_or(|l| l.0 != t)
                {
                    self.last_sensor = Some((t, d));
                    if let Some(dp) = self.d_at(t - self.lidar_latency) {
                        let e = d - dp;
                        self.bias = Some(match self.bias {
                            // A jump (the wall changed, a new calibration) is taken at once.
                            Some(b) if (e - b).abs() < 0.1 => b + 0.15 * (e - b),
                            _ => e,
                        });
                    }
                }
            }
            _ => {}
        }
    }

    fn position(&self) -> Option<Fix> {
        self.fix
    }

    fn wall(&self) -> Option<WallFix> {
        let fix = self.fix?;
        match self.mode {
            WallDistance::Position => Some(WallFix {
                t: fix.t,
                distance: fix.pos[2],
                sensor: None,
            }),
            WallDistance::Sensor => {
                let (t, d) = self.last_sensor?;
                Some(WallFix {
                    t,
                    distance: fix.pos[2] + self.bias.unwrap_or(d - fix.pos[2]),
                    sensor: Some(d),
                })
            }
        }
    }

    fn has_wall_sensor(&self) -> bool {
        self.mode == WallDistance::Sensor
    }
}

/// Where the spray from a nozzle at body offset `nozzle` (forward, right, up, m) meets the wall,
/// `[x, y]`, for a drone at `pos` (wall frame) with attitude `[roll, pitch, yaw]` (NED, rad);
/// `None` when the nozzle does not point at the wall.
pub fn spray_point(frame: &WallFrame, pos: Wall3, attitude: [f64; 3], nozzle: [f64; 3]) -> Option<[f64; 2]> {
    let [r, p, y] = attitude;
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    // Body (forward, right, down) to NED.
    let m = [
        [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
        [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
        [-sp, sr * cp, cr * cp],
    ];
    let body = |v: [f64; 3]| {
        let ned = [
            m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
        ];
        frame.vec_from_ned(ned)
    };
    let off = body([nozzle[0], nozzle[1], -nozzle[2]]);
    let fwd = body([1.0, 0.0, 0.0]);
    let tip = [pos[0] + off[0], pos[1] + off[1], pos[2] + off[2]];
    if fwd[2] > -1e-3 {
        return None;
    }
    let k = tip[2] / -fwd[2];
    Some([tip[0] + k * fwd[0], tip[1] + k * fwd[1]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mav::dialect;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn facing_the_wall_the_spray_lands_in_front_of_the_body() {
        let f = WallFrame::default();
        let p = spray_point(&f, [1.0, 2.0, 0.6], [0.0, 0.0, -FRAC_PI_2], [0.3, 0.0, 0.0]).unwrap();
        assert!((p[0] - 1.0).abs() < 1e-9 && (p[1] - 2.0).abs() < 1e-9, "{p:?}");
        // A nozzle 5 cm up and to the right lands 5 cm up and 5 cm along +x.
        let p = spray_point(&f, [1.0, 2.0, 0.6], [0.0, 0.0, -FRAC_PI_2], [0.3, 0.05, 0.05]).unwrap();
        assert!((p[0] - 1.05).abs() < 1e-9 && (p[1] - 2.05).abs() < 1e-9, "{p:?}");
        // Yawed 10 degrees towards +x: the spray lands d * tan(10 deg) further along x.
        let yaw = -FRAC_PI_2 + 10f64.to_radians();
        let p = spray_point(&f, [1.0, 2.0, 0.6], [0.0, 0.0, yaw], [0.3, 0.0, 0.0]).unwrap();
        let expect = 1.0
            + 0.3 * 10f64.to_radians().sin()
            + (0.6 - 0.3 * 10f64.to_radians().cos()) * 10f64.to_radians().tan();
        assert!((p[0] - expect).abs() < 1e-9, "{p:?} vs {expect}");
        // Facing away: no paint.
        assert!(spray_point(&f, [1.0, 2.0, 0.6], [0.0, 0.0, FRAC_PI_2], [0.3, 0.0, 0.0]).is_none());
    }

    #[test]
    fn the_lidar_corrects_the_position_distance() {
        let mut src = AutopilotPose::new(WallFrame::default(), WallDistance::Sensor, 0.0);
        let mut tel = Telemetry::default();
        let lp = |ms: u32| {
            MavMessage::LOCAL_POSITION_NED(dialect::LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms,
                x: 1.0,
                y: 0.62,
                z: -2.0,
                ..Default::default()
            })
        };
        let ds = |ms: u32| {
            MavMessage::DISTANCE_SENSOR(dialect::DISTANCE_SENSOR_DATA {
                time_boot_ms: ms,
                min_distance: 10,
                max_distance: 1000,
                current_distance: 60,
                orientation: dialect::MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
                ..Default::default()
            })
        };
        for k in 0..50u32 {
            let m = lp(k * 20);
            tel.update(f64::from(k) * 0.02, &m);
            src.on_message(0.0, &m, &tel);
            if k % 7 == 0 {
                let m = ds(k * 20);
                tel.update(f64::from(k) * 0.02, &m);
                src.on_message(0.0, &m, &tel);
            }
        }
        let w = src.wall().unwrap();
        assert!((w.distance - 0.60).abs() < 1e-3, "{w:?}");
        assert_eq!(w.sensor, Some(0.6));
        let pos = AutopilotPose::new(WallFrame::default(), WallDistance::Position, 0.0);
        assert!(pos.wall().is_none(), "nothing before a position");
    }
}
