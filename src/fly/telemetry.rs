//! What the vehicle has told `fly`, and the vehicle's clock.
//!
//! [`Telemetry`] keeps the latest of each message `fly` uses, stamped with the vehicle time it
//! arrived at. [`VehicleClock`] maps the wall clock to the vehicle's `time_boot_ms`: the
//! control loop, its deadlines and every timeout run on vehicle time, so that `sim --speedup N`
//! rehearses a flight N times faster with the same behaviour. Between messages (and while the
//! link is down) the clock runs on at the rate measured from the stamps.

use crate::mav::dialect::{self, MavMessage, MavResult};
use crate::mav::{statustext, vehicle_state};
use std::collections::VecDeque;
use std::time::Instant;

/// Vehicle time from the wall clock.
#[derive(Debug, Clone)]
pub struct VehicleClock {
    anchor: Option<(Instant, f64)>,
    last: Option<(Instant, f64)>,
    rate: f64,
    start: Instant,
}

impl Default for VehicleClock {
    fn default() -> Self {
        VehicleClock::new()
    }
}

impl VehicleClock {
    /// A clock that runs at wall speed until stamps arrive.
    pub fn new() -> VehicleClock {
        VehicleClock {
            anchor: None,
            last: None,
            rate: 1.0,
            start: Instant::now(),
        }
    }

    /// Vehicle seconds per wall second, as measured.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Feeds a stamp (`time_boot_ms` / 1000) received at `at`.
    pub fn stamp(&mut self, t: f64, at: Instant) {
        if let Some((_, lt)) = self.last
            && t + 1.0 < lt
        {
            // The vehicle rebooted: start over.
            self.anchor = None;
        }
        match self.anchor {
            None => self.anchor = Some((at, t)),
            Some((a, at0)) => {
                let wall = at.duration_since(a).as_secs_f64();
                if wall > 0.5 {
                    let r = ((t - at0) / wall).clamp(0.05, 1000.0);
                    self.rate = r;
                    // Keep the window a few seconds long so a change of speed shows soon.
                    if wall > 4.0 {
                        self.anchor = Some((at, t));
                    }
                }
            }
        }
        if self.last.is_none_or(|(_, lt)| t >= lt || t + 1.0 < lt) {
            self.last = Some((at, t));
        }
    }

    /// Vehicle time now, s: the last stamp carried forward at the measured rate (before any
    /// stamp, wall seconds since the clock was made).
    pub fn now(&self) -> f64 {
        self.at(Instant::now())
    }

    /// Vehicle time at wall instant `i`.
    pub fn at(&self, i: Instant) -> f64 {
        match self.last {
            Some((a, t)) => t + i.saturating_duration_since(a).as_secs_f64() * self.rate,
            None => i.duration_since(self.start).as_secs_f64(),
        }
    }
}

/// The vehicle time a message carries (`time_boot_ms`), s.
pub fn stamp_of(m: &MavMessage) -> Option<f64> {
    let ms = match m {
        MavMessage::LOCAL_POSITION_NED(p) => p.time_boot_ms,
        MavMessage::ATTITUDE(a) => a.time_boot_ms,
        MavMessage::DISTANCE_SENSOR(d) => d.time_boot_ms,
        MavMessage::RC_CHANNELS(r) => r.time_boot_ms,
        MavMessage::SYSTEM_TIME(s) => s.time_boot_ms,
        MavMessage::GLOBAL_POSITION_INT(g) => g.time_boot_ms,
        MavMessage::SERVO_OUTPUT_RAW(s) => s.time_usec / 1000,
        _ => return None,
    };
    Some(f64::from(ms) / 1000.0)
}

/// A timestamped value: vehicle time it refers to, and the value.
pub type Stamped<T> = (f64, T);

/// The latest position estimate, local NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NedPosition {
    /// Position, m.
    pub pos: [f64; 3],
    /// Velocity, m/s.
    pub vel: [f64; 3],
}

/// Battery readings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Battery {
    /// Voltage, V.
    pub voltage: f64,
    /// Current, A (negative: unknown).
    pub current: f64,
    /// Remaining, percent (negative: unknown).
    pub remaining: f64,
}

/// Everything `fly` keeps from the vehicle's messages.
#[derive(Debug, Clone, Default)]
pub struct Telemetry {
    /// Vehicle time of the last message of any kind.
    pub last_message: Option<f64>,
    /// The newest `time_boot_ms` of any message, s: the vehicle's own clock as last heard.
    pub latest_stamp: Option<f64>,
    /// Vehicle time of the last HEARTBEAT and its mode / armed flag / system status.
    pub heartbeat: Option<(f64, u32, bool, dialect::MavState)>,
    /// Heartbeats received.
    pub heartbeats: u64,
    /// LOCAL_POSITION_NED (stamp = its `time_boot_ms`).
    pub position: Option<Stamped<NedPosition>>,
    /// Stamps of recent positions (for the rate).
    pub position_times: VecDeque<f64>,
    /// ATTITUDE roll, pitch, yaw, rad.
    pub attitude: Option<Stamped<[f64; 3]>>,
    /// Forward DISTANCE_SENSOR, m (stamp = its `time_boot_ms`).
    pub distance: Option<Stamped<f64>>,
    /// SYS_STATUS / BATTERY_STATUS.
    pub battery: Option<Stamped<Battery>>,
    /// SYS_STATUS: a position sensor (GPS, vision, laser) present and enabled but unhealthy, or
    /// the pre-arm check failing: (stamp, position unhealthy, pre-arm failing).
    pub health: Option<Stamped<(bool, bool)>>,
    /// EKF_STATUS_REPORT: horizontal absolute position usable.
    pub ekf_ok: Option<Stamped<bool>>,
    /// EXTENDED_SYS_STATE landed state: true on the ground.
    pub landed: Option<Stamped<bool>>,
    /// RC_CHANNELS raw values 1-18, µs.
    pub rc: Option<Stamped<[u16; 18]>>,
    /// SERVO_OUTPUT_RAW outputs 1-16, µs.
    pub servo: Option<Stamped<[u16; 16]>>,
    /// STATUSTEXT lines not yet taken.
    pub texts: VecDeque<(f64, dialect::MavSeverity, String)>,
    /// COMMAND_ACKs not yet taken.
    pub acks: VecDeque<(f64, dialect::MavCmd, MavResult)>,
    /// PARAM_VALUEs received: name, value.
    pub params: Vec<(String, f32)>,
    /// Message ids seen at least once.
    pub seen: std::collections::BTreeSet<u32>,
}

impl Telemetry {
    /// Takes in one message from the vehicle (system 1) at vehicle time `now`; `stamp` is its
    /// own `time_boot_ms` in seconds where it has one.
    pub fn update(&mut self, now: f64, msg: &MavMessage) {
        use mavlink::Message;
        self.last_message = Some(now);
        self.seen.insert(msg.message_id());
        if let Some(t) = stamp_of(msg) {
            self.latest_stamp = Some(
                self.latest_stamp
                    .map_or(t, |l| if t + 1.0 < l { t } else { l.max(t) }),
            );
        }
        match msg {
            MavMessage::HEARTBEAT(h) => {
                let (mode, armed) = vehicle_state(h);
                self.heartbeat = Some((now, mode, armed, h.system_status));
                self.heartbeats += 1;
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                let t = f64::from(p.time_boot_ms) / 1000.0;
                let f = |v: f32| f64::from(v);
                self.position = Some((
                    t,
                    NedPosition {
                        pos: [f(p.x), f(p.y), f(p.z)],
                        vel: [f(p.vx), f(p.vy), f(p.vz)],
                    },
                ));
                self.position_times.push_back(t);
                while self.position_times.len() > 2
                    && self.position_times.front().is_some_and(|&a| t - a > 1.0)
                {
                    self.position_times.pop_front();
                }
            }
            MavMessage::ATTITUDE(a) => {
                let t = f64::from(a.time_boot_ms) / 1000.0;
                self.attitude = Some((t, [f64::from(a.roll), f64::from(a.pitch), f64::from(a.yaw)]));
            }
            MavMessage::DISTANCE_SENSOR(d) => {
                let forward = d.orientation == dialect::MavSensorOrientation::MAV_SENSOR_ROTATION_NONE;
                let ok = d.current_distance >= d.min_distance && d.current_distance <= d.max_distance;
                if forward && ok {
                    let t = f64::from(d.time_boot_ms) / 1000.0;
                    self.distance = Some((t, f64::from(d.current_distance) / 100.0));
                }
            }
            MavMessage::SYS_STATUS(s) => {
                use dialect::MavSysStatusSensor as S;
                // The position sensors, and the AHRS (ArduPilot clears it when the EKF is not
                // healthy, e.g. dead-reckoning through a positioning dropout).
                let pos = S::MAV_SYS_STATUS_SENSOR_GPS
                    | S::MAV_SYS_STATUS_SENSOR_VISION_POSITION
                    | S::MAV_SYS_STATUS_SENSOR_LASER_POSITION
                    | S::MAV_SYS_STATUS_AHRS;
                let watched = s.onboard_control_sensors_present & s.onboard_control_sensors_enabled & pos;
                let unhealthy = !(watched & !s.onboard_control_sensors_health).is_empty();
                let prearm = s
                    .onboard_control_sensors_present
                    .contains(S::MAV_SYS_STATUS_PREARM_CHECK)
                    && !s
                        .onboard_control_sensors_health
                        .contains(S::MAV_SYS_STATUS_PREARM_CHECK);
                self.health = Some((now, (unhealthy, prearm)));
                let mut b = self.battery.map(|b| b.1).unwrap_or_default();
                b.voltage = f64::from(s.voltage_battery) / 1000.0;
                b.current = if s.current_battery < 0 {
                    -1.0
                } else {
                    f64::from(s.current_battery) / 100.0
                };
                b.remaining = f64::from(s.battery_remaining);
                if s.voltage_battery != u16::MAX && s.voltage_battery > 0 {
                    self.battery = Some((now, b));
                }
            }
            MavMessage::BATTERY_STATUS(s) => {
                let mut b = self.battery.map(|b| b.1).unwrap_or_default();
                let cells: Vec<f64> = s
                    .voltages
                    .iter()
                    .filter(|&&v| v != u16::MAX)
                    .map(|&v| f64::from(v) / 1000.0)
                    .collect();
                if !cells.is_empty() {
                    b.voltage = cells.iter().sum();
                }
                if s.current_battery >= 0 {
                    b.current = f64::from(s.current_battery) / 100.0;
                }
                b.remaining = f64::from(s.battery_remaining);
                if b.voltage > 0.0 {
                    self.battery = Some((now, b));
                }
            }
            MavMessage::EKF_STATUS_REPORT(e) => {
                use dialect::EkfStatusFlags as F;
                let ok = e.flags.contains(F::EKF_POS_HORIZ_ABS) && !e.flags.contains(F::EKF_CONST_POS_MODE);
                self.ekf_ok = Some((now, ok));
            }
            MavMessage::EXTENDED_SYS_STATE(e) => {
                self.landed = Some((
                    now,
                    e.landed_state == dialect::MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                ));
            }
            MavMessage::RC_CHANNELS(r) => {
                self.rc = Some((
                    now,
                    [
                        r.chan1_raw,
                        r.chan2_raw,
                        r.chan3_raw,
                        r.chan4_raw,
                        r.chan5_raw,
                        r.chan6_raw,
                        r.chan7_raw,
                        r.chan8_raw,
                        r.chan9_raw,
                        r.chan10_raw,
                        r.chan11_raw,
                        r.chan12_raw,
                        r.chan13_raw,
                        r.chan14_raw,
                        r.chan15_raw,
                        r.chan16_raw,
                        r.chan17_raw,
                        r.chan18_raw,
                    ],
                ));
            }
            MavMessage::SERVO_OUTPUT_RAW(s) => {
                self.servo = Some((
                    now,
                    [
                        s.servo1_raw,
                        s.servo2_raw,
                        s.servo3_raw,
                        s.servo4_raw,
                        s.servo5_raw,
                        s.servo6_raw,
                        s.servo7_raw,
                        s.servo8_raw,
                        s.servo9_raw,
                        s.servo10_raw,
                        s.servo11_raw,
                        s.servo12_raw,
                        s.servo13_raw,
                        s.servo14_raw,
                        s.servo15_raw,
                        s.servo16_raw,
                    ],
                ));
            }
            MavMessage::STATUSTEXT(t) if self.texts.len() < 64 => {
                self.texts.push_back((now, t.severity, statustext(t)));
            }
            MavMessage::COMMAND_ACK(a) if self.acks.len() < 64 => {
                self.acks.push_back((now, a.command, a.result));
            }
            MavMessage::PARAM_VALUE(p) => {
                let name = p.param_id.to_str().unwrap_or("").to_string();
                if let Some(e) = self.params.iter_mut().find(|e| e.0 == name) {
                    e.1 = p.param_value;
                } else if self.params.len() < 256 {
                    self.params.push((name, p.param_value));
                }
            }
            _ => {}
        }
    }

    /// The mode and armed flag of the last heartbeat.
    pub fn mode(&self) -> Option<(u32, bool)> {
        self.heartbeat.map(|h| (h.1, h.2))
    }

    /// Positions per second over the last second of stamps.
    pub fn position_rate(&self) -> f64 {
        match (self.position_times.front(), self.position_times.back()) {
            (Some(a), Some(b)) if b > a => (self.position_times.len() - 1) as f64 / (b - a),
            _ => 0.0,
        }
    }

    /// A parameter's value, if the vehicle sent it.
    pub fn param(&self, name: &str) -> Option<f32> {
        self.params.iter().find(|p| p.0 == name).map(|p| p.1)
    }

    /// True when the vehicle says it is on the ground (EXTENDED_SYS_STATE), else when the
    /// heartbeat says STANDBY.
    pub fn on_ground(&self) -> bool {
        match (self.landed, self.heartbeat) {
            (Some((_, l)), _) => l,
            (None, Some(h)) => h.3 == dialect::MavState::MAV_STATE_STANDBY || !h.2,
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_clock_follows_the_stamps_at_their_rate() {
        let mut c = VehicleClock::new();
        let t0 = Instant::now();
        for k in 0..=20 {
            // The vehicle runs 10 times faster than the wall clock.
            c.stamp(100.0 + k as f64, t0 + Duration::from_millis(100 * k));
        }
        assert!((c.rate() - 10.0).abs() < 1e-6, "{}", c.rate());
        let later = t0 + Duration::from_millis(2500);
        assert!((c.at(later) - 125.0).abs() < 1e-6, "{}", c.at(later));
        // A reboot starts over.
        c.stamp(1.0, t0 + Duration::from_millis(2600));
        assert!((c.at(t0 + Duration::from_millis(2600)) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn messages_update_what_fly_keeps() {
        let mut tel = Telemetry::default();
        tel.update(
            1.0,
            &MavMessage::LOCAL_POSITION_NED(dialect::LOCAL_POSITION_NED_DATA {
                time_boot_ms: 950,
                x: 1.0,
                y: 2.0,
                z: -3.0,
                ..Default::default()
            }),
        );
        let (t, p) = tel.position.unwrap();
        assert_eq!(t, 0.95);
        assert_eq!(p.pos, [1.0, 2.0, -3.0]);
        tel.update(
            1.1,
            &MavMessage::DISTANCE_SENSOR(dialect::DISTANCE_SENSOR_DATA {
                time_boot_ms: 1100,
                min_distance: 10,
                max_distance: 1000,
                current_distance: 61,
                orientation: dialect::MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
                ..Default::default()
            }),
        );
        assert_eq!(tel.distance, Some((1.1, 0.61)));
        // A downward rangefinder is not the wall.
        tel.update(
            1.2,
            &MavMessage::DISTANCE_SENSOR(dialect::DISTANCE_SENSOR_DATA {
                time_boot_ms: 1200,
                min_distance: 10,
                max_distance: 1000,
                current_distance: 200,
                orientation: dialect::MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
                ..Default::default()
            }),
        );
        assert_eq!(tel.distance, Some((1.1, 0.61)));
    }
}
