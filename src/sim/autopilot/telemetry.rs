//! What the autopilot sends: the messages it can build, the streams that send them, and the
//! parameter replies. ArduPilot streams nothing but HEARTBEAT (1 Hz), STATUSTEXT and its own
//! TIMESYNC (every 10 s) until asked: MAV_CMD_SET_MESSAGE_INTERVAL per message,
//! REQUEST_DATA_STREAM per group ([`group`]), MAV_CMD_REQUEST_MESSAGE for one copy.

use super::{Autopilot, Guided, Ned};
use crate::mav::copter;
#[allow(deprecated)]
use crate::mav::dialect::MavDataStream;
use crate::mav::dialect::{self, MavMessage};
use mavlink::Message;

/// AUTOPILOT_VERSION.
pub(super) const AUTOPILOT_VERSION: u32 = 148;

/// The sim's convenience (`--unasked-streams`): what it streamed without being asked before it
/// behaved as ArduPilot, message id and interval (s).
pub(super) const UNASKED: [(u32, f64); 7] = [
    (1, 0.5),         // SYS_STATUS
    (30, 0.1),        // ATTITUDE
    (32, 0.1),        // LOCAL_POSITION_NED
    (36, 0.25),       // SERVO_OUTPUT_RAW
    (65, 0.25),       // RC_CHANNELS
    (132, 1.0 / 7.0), // DISTANCE_SENSOR
    (147, 0.5),       // BATTERY_STATUS
];

/// Messages that can be streamed at an interval.
pub(super) const STREAMABLE: [u32; 13] = [0, 1, 24, 30, 32, 33, 36, 65, 85, 132, 147, 193, 245];

/// Messages MAV_CMD_REQUEST_MESSAGE sends one of.
pub(super) const REQUESTABLE: [u32; 15] = [0, 1, 24, 30, 32, 33, 36, 65, 85, 132, 147, 148, 193, 242, 245];

/// The messages of a REQUEST_DATA_STREAM group, as ArduCopter groups them (its
/// `STREAM_*_msgs` tables in ArduCopter/GCS_Mavlink.cpp), only those the sim sends:
/// EXTENDED_STATUS carries SYS_STATUS and GPS_RAW_INT (ArduCopter's also MEMINFO,
/// MISSION_CURRENT, NAV_CONTROLLER_OUTPUT, POSITION_TARGET_GLOBAL_INT, ...); POSITION_TARGET_LOCAL_NED
/// and EXTENDED_SYS_STATE are in no group and come only by SET_MESSAGE_INTERVAL.
#[allow(deprecated)]
pub(super) fn group(stream: MavDataStream) -> &'static [u32] {
    use MavDataStream as S;
    match stream {
        S::MAV_DATA_STREAM_ALL => &[1, 24, 30, 32, 33, 36, 65, 132, 147, 193],
        S::MAV_DATA_STREAM_EXTENDED_STATUS => &[1, 24],
        S::MAV_DATA_STREAM_RC_CHANNELS => &[36, 65],
        S::MAV_DATA_STREAM_POSITION => &[32, 33],
        S::MAV_DATA_STREAM_EXTRA1 => &[30],
        S::MAV_DATA_STREAM_EXTRA3 => &[132, 147, 193],
        _ => &[],
    }
}

const EARTH_RADIUS: f64 = 6_378_137.0;

impl Autopilot {
    /// Sends what is due: parameter replies, streams, TIMESYNC.
    pub(super) fn telemetry(&mut self) {
        let t = self.t;
        while self.param_queue.front().is_some_and(|(due, _)| *due <= t + 1e-9) {
            let (_, i) = self.param_queue.pop_front().expect("front exists");
            if let Some((name, value, kind)) = self.params.at(i) {
                let count = self.params.len() as u16;
                self.send(MavMessage::PARAM_VALUE(dialect::PARAM_VALUE_DATA {
                    param_value: value,
                    param_count: count,
                    param_index: i as u16,
                    param_id: name.into(),
                    param_type: kind.mav(),
                }));
            }
        }
        for i in 0..self.streams.len() {
            let s = self.streams[i];
            if s.interval > 0.0 && t + 1e-9 >= s.next {
                let mut next = s.next + s.interval;
                if next < t {
                    next = t + s.interval;
                }
                self.streams[i].next = next;
                if let Some(m) = self.message(s.id) {
                    self.send(m);
                }
            }
        }
        if t >= self.next_timesync {
            self.next_timesync = t + 10.0;
            self.send(MavMessage::TIMESYNC(dialect::TIMESYNC_DATA {
                tc1: 0,
                ts1: (t * 1e9) as i64,
                target_system: 0,
                target_component: 0,
            }));
        }
    }

    fn lat_lon(&self, p: Ned) -> (i32, i32, i32) {
        let [lat0, lon0, alt0] = self.origin;
        let lat = lat0 + (p[0] / EARTH_RADIUS).to_degrees();
        let lon = lon0 + (p[1] / (EARTH_RADIUS * lat0.to_radians().cos())).to_degrees();
        (
            (lat * 1e7).round() as i32,
            (lon * 1e7).round() as i32,
            ((alt0 - p[2]) * 1000.0).round() as i32,
        )
    }

    /// Message `id` as the autopilot would send it now; `None` when it has nothing to say
    /// (no position yet, no LiDAR reading, not in GUIDED for the target).
    pub(super) fn message(&mut self, id: u32) -> Option<MavMessage> {
        let ms = (self.t * 1000.0) as u32;
        let m = match id {
            0 => self.heartbeat(),
            1 => self.sys_status(),
            24 => {
                let fix = self.gps_fix();
                let (lat, lon, alt) = if fix { self.lat_lon(self.est) } else { (0, 0, 0) };
                let v = self.vel;
                MavMessage::GPS_RAW_INT(dialect::GPS_RAW_INT_DATA {
                    time_usec: (self.t * 1e6) as u64,
                    lat,
                    lon,
                    alt,
                    eph: if fix { 70 } else { u16::MAX },
                    epv: if fix { 120 } else { u16::MAX },
                    vel: (v[0].hypot(v[1]) * 100.0) as u16,
                    cog: ((v[1].atan2(v[0]).to_degrees().rem_euclid(360.0)) * 100.0) as u16,
                    fix_type: if fix {
                        dialect::GpsFixType::GPS_FIX_TYPE_3D_FIX
                    } else {
                        dialect::GpsFixType::GPS_FIX_TYPE_NO_FIX
                    },
                    satellites_visible: if fix { 14 } else { 0 },
                    ..dialect::GPS_RAW_INT_DATA::DEFAULT
                })
            }
            30 => {
                let n = self.noise.gauss(0.002);
                MavMessage::ATTITUDE(dialect::ATTITUDE_DATA {
                    time_boot_ms: ms,
                    roll: self.att[0] as f32,
                    pitch: self.att[1] as f32,
                    yaw: crate::mav::frame::wrap(self.att[2] + n) as f32,
                    rollspeed: 0.0,
                    pitchspeed: 0.0,
                    yawspeed: self.yaw_rate as f32,
                })
            }
            32 => {
                if !self.ekf_position() {
                    return None;
                }
                let e = self.est;
                let v = self.vel;
                let mut n = || self.noise.gauss(0.01);
                let nz = [n(), n(), n()];
                MavMessage::LOCAL_POSITION_NED(dialect::LOCAL_POSITION_NED_DATA {
                    time_boot_ms: ms,
                    x: e[0] as f32,
                    y: e[1] as f32,
                    z: e[2] as f32,
                    vx: (v[0] + nz[0]) as f32,
                    vy: (v[1] + nz[1]) as f32,
                    vz: (v[2] + nz[2]) as f32,
                })
            }
            33 => {
                let known = self.ekf_position();
                let (lat, lon, alt) = if known { self.lat_lon(self.est) } else { (0, 0, 0) };
                let v = self.vel;
                MavMessage::GLOBAL_POSITION_INT(dialect::GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: ms,
                    lat,
                    lon,
                    alt,
                    relative_alt: if known {
                        ((self.home[2] - self.est[2]) * 1000.0).round() as i32
                    } else {
                        0
                    },
                    vx: (v[0] * 100.0) as i16,
                    vy: (v[1] * 100.0) as i16,
                    vz: (v[2] * 100.0) as i16,
                    hdg: (self.att[2].to_degrees().rem_euclid(360.0) * 100.0) as u16 % 36000,
                })
            }
            36 => {
                let s = self.servo;
                MavMessage::SERVO_OUTPUT_RAW(dialect::SERVO_OUTPUT_RAW_DATA {
                    time_usec: (self.t * 1e6) as u32,
                    servo1_raw: s[0],
                    servo2_raw: s[1],
                    servo3_raw: s[2],
                    servo4_raw: s[3],
                    servo5_raw: s[4],
                    servo6_raw: s[5],
                    servo7_raw: s[6],
                    servo8_raw: s[7],
                    port: 0,
                    servo9_raw: s[8],
                    servo10_raw: s[9],
                    servo11_raw: s[10],
                    servo12_raw: s[11],
                    servo13_raw: s[12],
                    servo14_raw: s[13],
                    servo15_raw: s[14],
                    servo16_raw: s[15],
                })
            }
            65 => {
                let c = |n: usize| self.rc.channel(n);
                MavMessage::RC_CHANNELS(dialect::RC_CHANNELS_DATA {
                    time_boot_ms: ms,
                    chan1_raw: c(1),
                    chan2_raw: c(2),
                    chan3_raw: c(3),
                    chan4_raw: c(4),
                    chan5_raw: c(5),
                    chan6_raw: c(6),
                    chan7_raw: c(7),
                    chan8_raw: c(8),
                    chan9_raw: c(9),
                    chan10_raw: c(10),
                    chan11_raw: c(11),
                    chan12_raw: c(12),
                    chan13_raw: c(13),
                    chan14_raw: c(14),
                    chan15_raw: c(15),
                    chan16_raw: c(16),
                    chan17_raw: c(17),
                    chan18_raw: c(18),
                    chancount: 16,
                    rssi: 255,
                })
            }
            85 => {
                if self.mode != copter::GUIDED {
                    return None;
                }
                let (mask, p, v) = match self.guided {
                    Guided::Pos(p) => (0x0FF8, p, [0.0; 3]),
                    Guided::Vel(v, _, _) => (0x0FC7, [0.0; 3], v),
                    Guided::PosVel(p, v, _) => (0x0FC0, p, v),
                };
                MavMessage::POSITION_TARGET_LOCAL_NED(dialect::POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms: ms,
                    x: p[0] as f32,
                    y: p[1] as f32,
                    z: p[2] as f32,
                    vx: v[0] as f32,
                    vy: v[1] as f32,
                    vz: v[2] as f32,
                    type_mask: dialect::PositionTargetTypemask::from_bits_truncate(mask),
                    coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
                    ..dialect::POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
                })
            }
            132 => {
                let d = self.lidar?;
                MavMessage::DISTANCE_SENSOR(dialect::DISTANCE_SENSOR_DATA {
                    time_boot_ms: ms,
                    min_distance: 12,
                    max_distance: 1000,
                    current_distance: (d * 100.0).round().clamp(0.0, 65535.0) as u16,
                    mavtype: dialect::MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
                    id: 0,
                    orientation: dialect::MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
                    covariance: 1,
                    ..dialect::DISTANCE_SENSOR_DATA::DEFAULT
                })
            }
            147 => self.battery_status(),
            148 => MavMessage::AUTOPILOT_VERSION(dialect::AUTOPILOT_VERSION_DATA {
                capabilities: {
                    use dialect::MavProtocolCapability as C;
                    C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                        | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                        | C::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                        | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                        | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                },
                // 4.7.0, firmware type 0 (dev).
                flight_sw_version: (4 << 24) | (7 << 16),
                ..dialect::AUTOPILOT_VERSION_DATA::DEFAULT
            }),
            193 => self.ekf_status(),
            242 => {
                if self.boot_stage < 3 && !self.armed {
                    return None;
                }
                let (lat, lon, alt) = self.lat_lon(self.home);
                MavMessage::HOME_POSITION(dialect::HOME_POSITION_DATA {
                    latitude: lat,
                    longitude: lon,
                    altitude: alt,
                    x: self.home[0] as f32,
                    y: self.home[1] as f32,
                    z: self.home[2] as f32,
                    q: [1.0, 0.0, 0.0, 0.0],
                    time_usec: (self.t * 1e6) as u64,
                    ..dialect::HOME_POSITION_DATA::DEFAULT
                })
            }
            245 => {
                use dialect::MavLandedState as L;
                let landed_state = if self.landed && self.takeoff.is_none() {
                    L::MAV_LANDED_STATE_ON_GROUND
                } else if self.takeoff.is_some() {
                    L::MAV_LANDED_STATE_TAKEOFF
                } else if self.mode == copter::LAND
                    || (self.mode == copter::RTL && self.rtl == super::Rtl::Land)
                {
                    L::MAV_LANDED_STATE_LANDING
                } else {
                    L::MAV_LANDED_STATE_IN_AIR
                };
                MavMessage::EXTENDED_SYS_STATE(dialect::EXTENDED_SYS_STATE_DATA {
                    vtol_state: dialect::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                    landed_state: if self.armed || self.landed {
                        landed_state
                    } else {
                        L::MAV_LANDED_STATE_ON_GROUND
                    },
                })
            }
            _ => return None,
        };
        debug_assert_eq!(m.message_id(), id);
        Some(m)
    }

    fn heartbeat(&self) -> MavMessage {
        use dialect::{MavModeFlag as F, MavState as S};
        let mut base = F::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | F::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            | F::MAV_MODE_FLAG_STABILIZE_ENABLED;
        // As ArduCopter's base_mode(): GUIDED_ENABLED in the modes that navigate.
        if matches!(
            self.mode,
            copter::GUIDED | copter::LOITER | copter::RTL | copter::BRAKE | copter::AUTO
        ) {
            base |= F::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        if self.armed {
            base |= F::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        // As ArduCopter's vehicle_system_status: BOOT until initialised, CRITICAL in a failsafe,
        // STANDBY when landed (armed or not), ACTIVE in flight. A crash (the sim's own) shows as
        // EMERGENCY.
        let status = if self.crashed {
            S::MAV_STATE_EMERGENCY
        } else if !self.ready() {
            S::MAV_STATE_BOOT
        } else if self.failsafe() {
            S::MAV_STATE_CRITICAL
        } else if self.landed && self.takeoff.is_none() {
            S::MAV_STATE_STANDBY
        } else {
            S::MAV_STATE_ACTIVE
        };
        MavMessage::HEARTBEAT(dialect::HEARTBEAT_DATA {
            custom_mode: self.mode,
            mavtype: dialect::MavType::MAV_TYPE_HEXAROTOR,
            autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: base,
            system_status: status,
            mavlink_version: 3,
        })
    }

    fn sys_status(&self) -> MavMessage {
        use dialect::MavSysStatusSensor as S;
        let present = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
            | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | S::MAV_SYS_STATUS_SENSOR_3D_MAG
            | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | S::MAV_SYS_STATUS_SENSOR_GPS
            | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | S::MAV_SYS_STATUS_SENSOR_RC_RECEIVER
            | S::MAV_SYS_STATUS_SENSOR_BATTERY
            | S::MAV_SYS_STATUS_AHRS
            | S::MAV_SYS_STATUS_PREARM_CHECK;
        let mut health = present;
        if !self.gps_fix() {
            health.remove(S::MAV_SYS_STATUS_SENSOR_GPS);
        }
        if !self.ekf_position() || self.lost_since.is_some() {
            health.remove(S::MAV_SYS_STATUS_AHRS);
        }
        if !self.armed && self.arm_problem(self.mode).is_some() {
            health.remove(S::MAV_SYS_STATUS_PREARM_CHECK);
        }
        if self.fs.low || self.fs.critical {
            health.remove(S::MAV_SYS_STATUS_SENSOR_BATTERY);
        }
        let [v, i, used, _] = self.battery;
        let cap = self.params.get("BATT_CAPACITY");
        let empty = dialect::MavSysStatusSensorExtended::empty();
        MavMessage::SYS_STATUS(dialect::SYS_STATUS_DATA {
            onboard_control_sensors_present: present,
            onboard_control_sensors_enabled: present,
            onboard_control_sensors_health: health,
            load: 300,
            voltage_battery: (v * 1000.0) as u16,
            current_battery: (i * 100.0).clamp(0.0, 32767.0) as i16,
            battery_remaining: (100.0 * (1.0 - used / cap)).round().clamp(0.0, 100.0) as i8,
            onboard_control_sensors_present_extended: empty,
            onboard_control_sensors_enabled_extended: empty,
            onboard_control_sensors_health_extended: empty,
            ..dialect::SYS_STATUS_DATA::DEFAULT
        })
    }

    fn battery_status(&self) -> MavMessage {
        let [v, i, used, wh] = self.battery;
        let cap = self.params.get("BATT_CAPACITY");
        let mut voltages = [u16::MAX; 10];
        voltages[0] = (v * 1000.0).min(65534.0) as u16;
        MavMessage::BATTERY_STATUS(dialect::BATTERY_STATUS_DATA {
            current_consumed: used as i32,
            energy_consumed: (wh * 36.0) as i32,
            temperature: i16::MAX,
            voltages,
            current_battery: (i * 100.0).clamp(0.0, 32767.0) as i16,
            id: 0,
            battery_function: dialect::MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
            mavtype: dialect::MavBatteryType::MAV_BATTERY_TYPE_LIPO,
            battery_remaining: (100.0 * (1.0 - used / cap)).round().clamp(0.0, 100.0) as i8,
            time_remaining: 0,
            charge_state: dialect::MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
            voltages_ext: [0; 4],
            mode: dialect::MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
            fault_bitmask: dialect::MavBatteryFault::empty(),
        })
    }

    fn ekf_status(&self) -> MavMessage {
        use dialect::EkfStatusFlags as F;
        let mut flags = F::EKF_ATTITUDE;
        let (mut pos_var, mut vel_var) = (1.0f32, 1.0f32);
        if self.ekf_position() {
            flags |= F::EKF_VELOCITY_HORIZ | F::EKF_VELOCITY_VERT | F::EKF_POS_VERT_ABS;
            flags |= F::EKF_POS_HORIZ_REL | F::EKF_PRED_POS_HORIZ_REL;
            if self.position_ok() {
                flags |= F::EKF_POS_HORIZ_ABS | F::EKF_PRED_POS_HORIZ_ABS;
                pos_var = 0.05;
                vel_var = 0.05;
            } else {
                pos_var = 0.6;
                vel_var = 0.3;
            }
        } else {
            flags |= F::EKF_CONST_POS_MODE;
        }
        if self.lost_since.is_some() {
            pos_var = 1.2;
        }
        MavMessage::EKF_STATUS_REPORT(dialect::EKF_STATUS_REPORT_DATA {
            velocity_variance: vel_var,
            pos_horiz_variance: pos_var,
            pos_vert_variance: 0.1,
            compass_variance: 0.05,
            terrain_alt_variance: 0.0,
            flags,
            airspeed_variance: 0.0,
        })
    }
}
