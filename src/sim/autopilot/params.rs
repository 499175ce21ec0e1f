//! The autopilot's parameters: the ones a mission executive reads or sets, with ArduPilot's
//! names, units and types, answered over MAVLink as ArduPilot answers them.
//!
//! PARAM_REQUEST_READ (by name, or by index when the index is not -1) and PARAM_SET are
//! answered with PARAM_VALUE about 0.1 s later; PARAM_REQUEST_LIST sends every parameter in
//! table order. A name the table lacks gets no reply at all, as on ArduPilot. Integer
//! parameters are rounded and clamped to their type on PARAM_SET.
//!
//! Defaults are ArduPilot Copter 4.7's where the seed drone keeps them, and the seed's own
//! configuration where a crew must set them (6S battery thresholds, the mode switch): see
//! [`TABLE`]. Every parameter here acts on the simulation; the few that only describe the
//! vehicle (FRAME_CLASS, the EKF source selection) say so in the table.

use crate::mav::dialect::MavParamType;

/// A parameter's MAVLink type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `MAV_PARAM_TYPE_INT8`.
    I8,
    /// `MAV_PARAM_TYPE_INT16`.
    I16,
    /// `MAV_PARAM_TYPE_INT32`.
    I32,
    /// `MAV_PARAM_TYPE_REAL32`.
    F32,
}

impl Kind {
    /// The MAVLink type.
    pub fn mav(self) -> MavParamType {
        match self {
            Kind::I8 => MavParamType::MAV_PARAM_TYPE_INT8,
            Kind::I16 => MavParamType::MAV_PARAM_TYPE_INT16,
            Kind::I32 => MavParamType::MAV_PARAM_TYPE_INT32,
            Kind::F32 => MavParamType::MAV_PARAM_TYPE_REAL32,
        }
    }

    /// `v` as this type holds it: integers rounded and clamped to the type's range.
    pub fn store(self, v: f32) -> f32 {
        let clamp = |lo: f32, hi: f32| v.round().clamp(lo, hi);
        match self {
            Kind::I8 => clamp(-128.0, 127.0),
            Kind::I16 => clamp(-32768.0, 32767.0),
            Kind::I32 => clamp(-2_147_483_648.0, 2_147_483_647.0),
            Kind::F32 => v,
        }
    }
}

/// One row of the table: name, default, type, what it does in the sim.
pub type Row = (&'static str, f32, Kind, &'static str);

/// Every parameter the simulated autopilot serves, in the order PARAM_REQUEST_LIST sends them.
/// Defaults that depend on the simulated vehicle (battery capacity, arming voltage) are
/// replaced by [`Params::new`].
pub const TABLE: &[Row] = &[
    ("ANGLE_MAX", 3000.0, Kind::I16, "lean angle limit, cdeg"),
    (
        "ATC_SLEW_YAW",
        6000.0,
        Kind::F32,
        "yaw slew rate limit of automatic yaw, cdeg/s",
    ),
    (
        "BATT_ARM_MAH",
        2000.0,
        Kind::I32,
        "arming needs this many mAh left",
    ),
    ("BATT_ARM_VOLT", 21.6, Kind::F32, "arming needs this voltage, V"),
    (
        "BATT_CAPACITY",
        10000.0,
        Kind::I32,
        "pack capacity, mAh (the sim's --battery-ah)",
    ),
    (
        "BATT_CRT_MAH",
        500.0,
        Kind::F32,
        "critical failsafe below this many mAh left",
    ),
    (
        "BATT_CRT_VOLT",
        19.2,
        Kind::F32,
        "critical failsafe below this voltage for BATT_LOW_TIMER, V",
    ),
    (
        "BATT_FS_CRT_ACT",
        1.0,
        Kind::I8,
        "critical action: 0 none, 1 LAND, 2 RTL, 3-4 RTL/LAND",
    ),
    (
        "BATT_FS_LOW_ACT",
        2.0,
        Kind::I8,
        "low action: 0 none, 1 LAND, 2 RTL, 3-4 RTL/LAND",
    ),
    (
        "BATT_LOW_MAH",
        1500.0,
        Kind::F32,
        "low failsafe below this many mAh left",
    ),
    (
        "BATT_LOW_TIMER",
        10.0,
        Kind::I8,
        "seconds under a voltage threshold before it counts",
    ),
    (
        "BATT_LOW_VOLT",
        20.4,
        Kind::F32,
        "low failsafe below this voltage for BATT_LOW_TIMER, V",
    ),
    (
        "BATT_MONITOR",
        4.0,
        Kind::I8,
        "analog voltage and current (describes the vehicle)",
    ),
    (
        "DISARM_DELAY",
        10.0,
        Kind::I8,
        "auto-disarm after this long landed, s (0: never)",
    ),
    (
        "EK3_SRC1_POSXY",
        3.0,
        Kind::I8,
        "EKF position source: 3 GPS, 6 ExternalNav (no effect: the sim's positioning plays both)",
    ),
    ("EK3_SRC1_POSZ", 1.0, Kind::I8, "EKF height source (no effect)"),
    ("EK3_SRC1_VELXY", 3.0, Kind::I8, "EKF velocity source (no effect)"),
    (
        "EK3_SRC1_VELZ",
        3.0,
        Kind::I8,
        "EKF vertical velocity source (no effect)",
    ),
    ("EK3_SRC1_YAW", 1.0, Kind::I8, "EKF yaw source (no effect)"),
    (
        "FLTMODE1",
        0.0,
        Kind::I8,
        "mode at switch position 1 (PWM <= 1230): STABILIZE",
    ),
    ("FLTMODE2", 2.0, Kind::I8, "position 2 (1231-1360): ALT_HOLD"),
    ("FLTMODE3", 5.0, Kind::I8, "position 3 (1361-1490): LOITER"),
    ("FLTMODE4", 17.0, Kind::I8, "position 4 (1491-1620): BRAKE"),
    ("FLTMODE5", 9.0, Kind::I8, "position 5 (1621-1749): LAND"),
    ("FLTMODE6", 6.0, Kind::I8, "position 6 (>= 1750): RTL"),
    (
        "FLTMODE_CH",
        5.0,
        Kind::I8,
        "RC channel of the mode switch (0: none)",
    ),
    (
        "FRAME_CLASS",
        2.0,
        Kind::I8,
        "2 = hexacopter (describes the vehicle)",
    ),
    ("FRAME_TYPE", 1.0, Kind::I8, "1 = X (describes the vehicle)"),
    (
        "FS_EKF_ACTION",
        1.0,
        Kind::I8,
        "EKF failsafe: 1 LAND, 2 ALT_HOLD, 3 LAND in any mode",
    ),
    (
        "FS_GCS_ENABLE",
        0.0,
        Kind::I8,
        "GCS heartbeat failsafe: 0 off, 1 RTL, 5 LAND, others RTL",
    ),
    (
        "FS_GCS_TIMEOUT",
        5.0,
        Kind::F32,
        "GCS heartbeat lost this long triggers it, s",
    ),
    (
        "FS_THR_ENABLE",
        1.0,
        Kind::I8,
        "RC failsafe (the sim's radio never fails: no effect)",
    ),
    (
        "GPS1_TYPE",
        1.0,
        Kind::I8,
        "GPS type (no effect: the sim's positioning plays it)",
    ),
    (
        "GUID_TIMEOUT",
        3.0,
        Kind::F32,
        "GUIDED velocity/acceleration targets expire after this, s",
    ),
    ("LAND_SPEED", 50.0, Kind::I16, "final descent speed, cm/s"),
    (
        "LAND_SPEED_HIGH",
        0.0,
        Kind::I16,
        "descent above 10 m, cm/s (0: WPNAV_SPEED_DN)",
    ),
    (
        "MOT_SPOOL_TIME",
        0.5,
        Kind::F32,
        "motor spool-up after a take-off command, s",
    ),
    (
        "MOT_THST_HOVER",
        0.35,
        Kind::F32,
        "hover throttle (manual throttle's mid stick)",
    ),
    (
        "PILOT_ACCEL_Z",
        250.0,
        Kind::I16,
        "vertical acceleration of the pilot's climb rate, cm/s^2",
    ),
    (
        "PILOT_SPEED_DN",
        0.0,
        Kind::I16,
        "descent at full-down throttle, cm/s (0: PILOT_SPEED_UP)",
    ),
    (
        "PILOT_SPEED_UP",
        250.0,
        Kind::I16,
        "climb at full-up throttle, cm/s",
    ),
    (
        "RC_OVERRIDE_TIME",
        3.0,
        Kind::F32,
        "an RC override not renewed for this long is released, s",
    ),
    (
        "RTL_ALT",
        1500.0,
        Kind::I32,
        "RTL climbs to at least this height, cm (0: current)",
    ),
    (
        "RTL_LOIT_TIME",
        5000.0,
        Kind::I32,
        "RTL hovers over home this long before landing, ms",
    ),
    (
        "SERVO10_FUNCTION",
        0.0,
        Kind::I16,
        "output 10 function (0 = none: DO_SET_SERVO may drive it)",
    ),
    ("SERVO11_FUNCTION", 0.0, Kind::I16, "output 11 function"),
    ("SERVO12_FUNCTION", 0.0, Kind::I16, "output 12 function"),
    ("SERVO13_FUNCTION", 0.0, Kind::I16, "output 13 function"),
    ("SERVO14_FUNCTION", 0.0, Kind::I16, "output 14 function"),
    ("SERVO15_FUNCTION", 0.0, Kind::I16, "output 15 function"),
    ("SERVO16_FUNCTION", 0.0, Kind::I16, "output 16 function"),
    ("SERVO1_FUNCTION", 33.0, Kind::I16, "output 1: motor 1"),
    ("SERVO2_FUNCTION", 34.0, Kind::I16, "output 2: motor 2"),
    ("SERVO3_FUNCTION", 35.0, Kind::I16, "output 3: motor 3"),
    ("SERVO4_FUNCTION", 36.0, Kind::I16, "output 4: motor 4"),
    ("SERVO5_FUNCTION", 37.0, Kind::I16, "output 5: motor 5"),
    ("SERVO6_FUNCTION", 38.0, Kind::I16, "output 6: motor 6"),
    ("SERVO7_FUNCTION", 0.0, Kind::I16, "output 7 function"),
    ("SERVO8_FUNCTION", 0.0, Kind::I16, "output 8 function"),
    (
        "SERVO9_FUNCTION",
        0.0,
        Kind::I16,
        "output 9 function (the seed's valve servo)",
    ),
    (
        "SYSID_MYGCS",
        255.0,
        Kind::I16,
        "the GCS whose heartbeats the GCS failsafe watches",
    ),
    (
        "TKOFF_SLEW_TIME",
        2.0,
        Kind::F32,
        "throttle slew of a take-off after spool-up, s",
    ),
    ("VISO_TYPE", 0.0, Kind::I8, "visual odometry type (no effect)"),
    (
        "WPNAV_ACCEL",
        250.0,
        Kind::F32,
        "horizontal acceleration of GUIDED targets, cm/s^2",
    ),
    (
        "WPNAV_SPEED",
        1000.0,
        Kind::F32,
        "horizontal speed of GUIDED position moves, cm/s",
    ),
    (
        "WPNAV_SPEED_DN",
        150.0,
        Kind::F32,
        "descent speed of position moves and RTL, cm/s",
    ),
    (
        "WPNAV_SPEED_UP",
        250.0,
        Kind::F32,
        "climb speed of position moves and take-off, cm/s",
    ),
    (
        "WP_YAW_BEHAVIOR",
        2.0,
        Kind::I8,
        "yaw when a target ignores it: 0 hold, 1-3 towards the travel (2: not in RTL)",
    ),
];

/// The parameter values of one autopilot.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    values: Vec<f32>,
}

impl Params {
    /// The table's defaults, with the battery's capacity and arming voltage set for the pack:
    /// `capacity_mah` and 3.6 V a cell over `cells` (low 3.4 V, critical 3.2 V a cell).
    pub fn new(capacity_mah: f64, cells: u32) -> Params {
        let mut p = Params {
            values: TABLE.iter().map(|r| r.1).collect(),
        };
        let c = cells as f32;
        p.set("BATT_CAPACITY", capacity_mah as f32);
        p.set("BATT_ARM_MAH", (0.2 * capacity_mah) as f32);
        p.set("BATT_LOW_MAH", (0.15 * capacity_mah) as f32);
        p.set("BATT_CRT_MAH", (0.05 * capacity_mah) as f32);
        p.set("BATT_ARM_VOLT", 3.6 * c);
        p.set("BATT_LOW_VOLT", 3.4 * c);
        p.set("BATT_CRT_VOLT", 3.2 * c);
        p
    }

    /// How many parameters there are.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Always false: the table is not empty.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The index of `name`, if served.
    pub fn index(name: &str) -> Option<usize> {
        // Looked up every physics step (the motors' and valve's outputs, the loops' gains): by
        // hash, not by comparing names down the table.
        static INDEX: std::sync::OnceLock<std::collections::HashMap<&'static str, usize>> =
            std::sync::OnceLock::new();
        INDEX
            .get_or_init(|| TABLE.iter().enumerate().map(|(i, r)| (r.0, i)).collect())
            .get(name)
            .copied()
    }

    /// The value of `name`; panics on a name the table lacks (a bug in the simulator).
    pub fn get(&self, name: &str) -> f64 {
        let i = Self::index(name).unwrap_or_else(|| panic!("no parameter {name}"));
        f64::from(self.values[i])
    }

    /// Name, value and type of parameter `i`.
    pub fn at(&self, i: usize) -> Option<(&'static str, f32, Kind)> {
        TABLE.get(i).map(|r| (r.0, self.values[i], r.2))
    }

    /// Sets `name` (rounded to its type); returns its index, or `None` for a name not served.
    pub fn set(&mut self, name: &str, v: f32) -> Option<usize> {
        let i = Self::index(name)?;
        self.values[i] = TABLE[i].2.store(v);
        Some(i)
    }

    /// Parses `NAME=VALUE` (the sim's `--param`) and sets it.
    pub fn set_from(&mut self, s: &str) -> Result<(), String> {
        let (n, v) = s
            .split_once('=')
            .ok_or_else(|| format!("--param {s}: expected NAME=VALUE"))?;
        let v: f32 = v
            .trim()
            .parse()
            .ok()
            .filter(|v: &f32| v.is_finite())
            .ok_or_else(|| format!("--param {s}: the value must be a number"))?;
        self.set(n.trim(), v).map(|_| ()).ok_or_else(|| {
            format!(
                "--param {s}: no parameter {} (docs/ardupilot.md lists them)",
                n.trim()
            )
        })
    }

    /// The function of servo output `n` (1-16), SERVOn_FUNCTION.
    pub fn servo_function(&self, n: u8) -> i32 {
        static AT: std::sync::OnceLock<Vec<Option<usize>>> = std::sync::OnceLock::new();
        let at = AT.get_or_init(|| {
            (0..=16)
                .map(|n| Params::index(&format!("SERVO{n}_FUNCTION")))
                .collect()
        });
        match at.get(usize::from(n)).copied().flatten() {
            Some(i) => self.values[i] as i32,
            None => panic!("no parameter SERVO{n}_FUNCTION"),
        }
    }

    /// The Copter mode of switch position `pos` (1-6), FLTMODEn.
    pub fn flight_mode(&self, pos: u8) -> u32 {
        self.get(&format!("FLTMODE{pos}")).max(0.0) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_unique_names_of_at_most_16_characters() {
        let mut names: Vec<&str> = TABLE.iter().map(|r| r.0).collect();
        assert!(names.iter().all(|n| {
            n.len() <= 16
                && n.bytes()
                    .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_')
        }));
        names.sort();
        names.dedup();
        assert_eq!(names.len(), TABLE.len());
        for (n, v, k, _) in TABLE {
            assert_eq!(k.store(*v), *v, "{n}'s default fits its type");
        }
    }

    #[test]
    fn defaults_follow_the_pack_and_integers_are_rounded() {
        let mut p = Params::new(10_000.0, 6);
        assert_eq!(p.get("GUID_TIMEOUT"), 3.0);
        assert_eq!(p.get("WP_YAW_BEHAVIOR"), 2.0);
        assert!((p.get("BATT_LOW_VOLT") - 20.4).abs() < 1e-5);
        assert_eq!(p.get("BATT_ARM_MAH"), 2000.0);
        assert_eq!(p.servo_function(1), 33);
        assert_eq!(p.servo_function(9), 0);
        assert_eq!(p.flight_mode(3), 5);
        assert_eq!(
            p.set("DISARM_DELAY", 2.6),
            Some(Params::index("DISARM_DELAY").unwrap())
        );
        assert_eq!(p.get("DISARM_DELAY"), 3.0);
        p.set("DISARM_DELAY", 1000.0);
        assert_eq!(p.get("DISARM_DELAY"), 127.0, "clamped to INT8");
        assert_eq!(p.set("NO_SUCH_PARAM", 1.0), None);
        p.set_from("GUID_TIMEOUT=1.5").unwrap();
        assert_eq!(p.get("GUID_TIMEOUT"), 1.5);
        assert!(p.set_from("GUID_TIMEOUT").is_err());
        assert!(p.set_from("GUID_TIMEOUT=x").is_err());
        assert!(p.set_from("NOPE=1").unwrap_err().contains("no parameter NOPE"));
    }
}
