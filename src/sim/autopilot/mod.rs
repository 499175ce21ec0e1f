//! The simulated ArduPilot Copter, as a state machine of its own.
//!
//! [`Autopilot`] knows nothing of the world: each step it gets [`Inputs`] (the time, what its
//! sensors read: attitude, inertial velocity, a positioning fix when one arrives, the LiDAR,
//! the battery, ground contact) and returns [`Targets`] for the airframe (roll, pitch, yaw,
//! thrust: what ArduPilot's attitude controller asks of the motors); between steps it takes
//! MAVLink messages ([`Autopilot::handle`]) and queues its own ([`Autopilot::take_outbox`]).
//! Its servo outputs ([`Autopilot::servo`]) drive the spray valve. Everything is in the
//! autopilot's local NED frame, as ArduPilot's is; `crate::sim::Sim` converts at the boundary
//! with [`crate::mav::frame::WallFrame`].
//!
//! What it does, where a client can tell, is ArduPilot Copter 4.7's behaviour as measured in
//! SITL (docs/ardupilot.md lists each item with the test that pins it):
//! - Boot: system status BOOT until "ArduPilot Ready", a GPS fix at about half the boot time,
//!   the EKF using it a little before the end, armable after `boot_time` (45 s). The mode switch
//!   asserts its mode at "ArduPilot Ready", silently undoing a mode set during boot.
//! - Telemetry: HEARTBEAT (1 Hz), STATUSTEXT and TIMESYNC (every 10 s) only, until a message is
//!   asked for by MAV_CMD_SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM; interval 0 is the
//!   default, which is off.
//! - Modes STABILIZE, ALT_HOLD, GUIDED, LOITER, RTL, LAND, BRAKE; while disarmed any of them is
//!   accepted (GUIDED before the EKF is ready too: arming then fails with `Arm: ...`); armed,
//!   modes that need a position need a position estimate. SET_MODE is not acknowledged
//!   (ArduPilot answers it with a COMMAND_ACK for "command" 11, SET_MODE's message id, which the
//!   `mavlink` crate can neither encode nor decode: docs/ardupilot.md); MAV_CMD_DO_SET_MODE is,
//!   at once; the heartbeat shows the mode at its next beat.
//! - The pilot's radio (throttle low, mode switch on FLTMODE_CH) and RC_CHANNELS_OVERRIDE: LOITER
//!   and ALT_HOLD follow the throttle stick, so with the stick low they descend at full rate.
//! - GUIDED targets are shaped (speed, acceleration and jerk limits) and flown by a position and
//!   velocity controller; yaw left out of a target turns the nose along the travel
//!   (WP_YAW_BEHAVIOR). Velocity targets lapse after GUID_TIMEOUT.
//! - Parameters over MAVLink, acting ([`params`]); servo functions; failsafes (EKF, battery,
//!   GCS heartbeat).

pub mod params;
pub mod rc;
pub mod shaping;
mod telemetry;

use crate::mav::copter;
use crate::mav::dialect::{self, MavCmd, MavMessage, MavResult, MavSeverity};
use crate::mav::frame::wrap;
use crate::sim::rng::Noise;
use mavlink::MavHeader;
use params::Params;
use rc::Rc;
use shaping::{Goal, Limits, Shaper1, Shaper2, sqrt_controller};
use std::collections::VecDeque;

/// A local NED vector `[north, east, down]`, m (or m/s, m/s²).
pub type Ned = [f64; 3];

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;
/// The force-arm / force-disarm magic number.
pub const FORCE: f32 = 21196.0;
/// Time without positioning after which the EKF failsafe acts, s.
pub const EKF_FAILSAFE: f64 = 3.0;
/// Ground contact this long (with the motors not lifting) is a landing, s.
pub const LAND_DETECT: f64 = 1.0;
/// LAND disarms this long after the landing is detected, s.
pub const LAND_DISARM: f64 = 1.5;

// Gains of the position controller, fitted so that the responses match ArduPilot SITL's as
// measured (flight.md; `super::measure` and docs/ardupilot.md): the velocity shaping gain (1/s)
// and jerk (m/s³) of velocity targets, the velocity loop's P (1/s) and I (1/s²), the position
// P (1/s); the same vertically. ArduPilot derives its effective jerk from PSC_JERK_XY and the
// attitude time constant; the sim uses the fitted value.
const XY_SHAPE: f64 = 1.4;
const XY_JERK: f64 = 6.0;
const XY_VEL_P: f64 = 2.75;
const XY_POS_P: f64 = 0.75;
const XY_VEL_I: f64 = 1.0;
/// Position targets: the gains from distance to speed (1/s) and from speed error to acceleration
/// (1/s) of their shaping, chosen so that the approach does not overshoot (under 1 mm on 1 m)
/// and a 1 m sideways move turns the nose about as far as ArduPilot's 63 degrees (the nose turns
/// while the shaped speed is over 5% of WPNAV_SPEED).
const WP_SHAPE: f64 = 1.1;
const WP_VEL_SHAPE: f64 = 4.0;
const Z_SHAPE: f64 = 3.0;
const Z_POS_SHAPE: f64 = 1.0;
const Z_VEL_P: f64 = 5.0;
const Z_POS_P: f64 = 1.0;
const Z_VEL_I: f64 = 1.0;
const Z_JERK: f64 = 5.0;
/// Yaw: acceleration limit of automatic yaw (ATC_ACCEL_Y_MAX 27000 cdeg/s²) and its angle P.
const YAW_ACCEL: f64 = 270.0 * std::f64::consts::PI / 180.0;
const YAW_P: f64 = 4.5;
/// The pilot's yaw stick at full deflection, rad/s.
const PILOT_YAW_RATE: f64 = std::f64::consts::FRAC_PI_2;
/// LOITER speed at full stick, m/s (LOIT_SPEED 1250 cm/s).
const LOITER_SPEED: f64 = 12.5;

/// What the autopilot's sensors read this step (local NED).
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// Time since boot, s.
    pub t: f64,
    /// Roll, pitch, yaw (NED), rad.
    pub attitude: [f64; 3],
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
    /// Inertial velocity, m/s.
    pub vel: Ned,
    /// A positioning fix that arrived this step: (time it was taken, position).
    pub fix: Option<(f64, Ned)>,
    /// The LiDAR's latest wall distance, m.
    pub lidar: Option<f64>,
    /// Battery terminal voltage, V.
    pub voltage: f64,
    /// Battery current, A.
    pub current: f64,
    /// Charge used, mAh.
    pub used_mah: f64,
    /// Energy used, Wh.
    pub used_wh: f64,
    /// The landing gear touches the ground.
    pub contact: bool,
    /// Thrust as a multiple of hover thrust (for the motor outputs).
    pub thrust_ratio: f64,
}

/// What the autopilot asks of the airframe: its attitude controller's targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Targets {
    /// Roll, rad.
    pub roll: f64,
    /// Pitch, rad.
    pub pitch: f64,
    /// Yaw (NED), rad.
    pub yaw: f64,
    /// Thrust along the body's up axis, m/s².
    pub thrust: f64,
}

/// How the autopilot is set up (from the simulator's configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// Seed of the autopilot's own noise (telemetry noise).
    pub seed: u64,
    /// Boot to armable, s (ArduPilot: ~45).
    pub boot_time: f64,
    /// Stream the common telemetry without being asked (a convenience ArduPilot lacks).
    pub unasked_streams: bool,
    /// Parameters (defaults and `--param` overrides).
    pub params: Params,
    /// Where the vehicle boots, local NED.
    pub start: Ned,
    /// Heading at boot (NED), rad.
    pub start_yaw: f64,
    /// Latitude, longitude (degrees) and altitude (m AMSL) of the local origin.
    pub origin: [f64; 3],
    /// Physics step, s (the shortest message interval).
    pub dt: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Guided {
    /// Hold (or go to and hold) a position.
    Pos(Ned),
    /// A position moving at a velocity (position + velocity targets).
    PosVel(Ned, Ned, f64),
    /// A velocity with an acceleration feed-forward (velocity, acceleration, or both).
    Vel(Ned, Ned, f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum YawMode {
    /// Keep the attitude controller's heading.
    Hold,
    /// Turn to a heading at most at a rate, rad and rad/s.
    Fixed(f64, f64),
    /// Turn at a rate, rad/s.
    Rate(f64),
    /// Nose along the travel (WP_YAW_BEHAVIOR 1-3).
    Travel,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Takeoff {
    start: f64,
    down: f64,
    climbing: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Rtl {
    Climb(f64),
    Return(f64),
    Loiter(f64),
    Land,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Failsafe {
    low_v_since: Option<f64>,
    crit_v_since: Option<f64>,
    low: bool,
    critical: bool,
    gcs_last: Option<f64>,
    gcs: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Stream {
    id: u32,
    interval: f64,
    next: f64,
}

/// The simulated ArduPilot Copter.
#[derive(Debug, Clone)]
pub struct Autopilot {
    /// Copter mode (`custom_mode`).
    pub mode: u32,
    /// Armed.
    pub armed: bool,
    /// Landed (ArduPilot's `land_complete`): on the ground and not taking off.
    pub landed: bool,
    /// Position estimate (EKF), local NED.
    pub est: Ned,
    /// Home (set when the EKF finds its origin and at arming), local NED.
    pub home: Ned,
    /// Parameters.
    pub params: Params,
    /// Servo outputs 1-16, µs (0: no pulses yet).
    pub servo: [u16; 16],
    /// The pilot's radio and RC overrides.
    pub rc: Rc,
    /// MAVLink messages received.
    pub messages_in: u64,
    /// STATUSTEXT lines sent.
    pub texts: Vec<String>,
    /// The simulator crashed the vehicle (motors stopped, EMERGENCY).
    pub crashed: bool,
    t: f64,
    dt: f64,
    boot_time: f64,
    boot_stage: u8,
    att: [f64; 3],
    yaw_rate: f64,
    vel: Ned,
    lidar: Option<f64>,
    battery: [f64; 4],
    contact: bool,
    thrust_ratio: f64,
    has_fix: bool,
    last_fix: f64,
    lost_since: Option<f64>,
    drift: Ned,
    ekf_failed: bool,
    xy: Shaper2,
    z: Shaper1,
    i_xy: [f64; 2],
    i_z: f64,
    guided: Guided,
    yaw_mode: YawMode,
    yaw_target: f64,
    yaw_slew: f64,
    takeoff: Option<Takeoff>,
    rtl: Rtl,
    hold: Ned,
    sticks_moved: bool,
    contact_since: Option<f64>,
    landed_at: f64,
    last_thrust: f64,
    switch_pos: Option<u8>,
    nav_speed: Option<f64>,
    fs: Failsafe,
    streams: Vec<Stream>,
    next_timesync: f64,
    next_prearm: f64,
    param_queue: VecDeque<(f64, usize)>,
    after_ack: Vec<MavMessage>,
    outbox: Vec<MavMessage>,
    noise: Noise,
    origin: [f64; 3],
}

/// Modes whose position controller needs a position estimate.
fn needs_position(mode: u32) -> bool {
    matches!(
        mode,
        copter::GUIDED | copter::LOITER | copter::RTL | copter::BRAKE | copter::AUTO
    )
}

/// Modes the sim flies.
const MODES: [u32; 7] = [
    copter::STABILIZE,
    copter::ALT_HOLD,
    copter::GUIDED,
    copter::LOITER,
    copter::RTL,
    copter::LAND,
    copter::BRAKE,
];

/// Roll, pitch and thrust (rad, rad, m/s²) for a desired acceleration `a` (NED, gravity not
/// included) at heading `yaw`, the lean limited to `max_lean`: ArduPilot's accel-to-lean.
pub fn lean_for(a: Ned, yaw: f64, max_lean: f64) -> (f64, f64, f64) {
    // Specific force: what the thrust must provide against gravity.
    let mut f = [a[0], a[1], a[2] - G];
    let up = (-f[2]).max(0.1 * G);
    f[2] = -up;
    let h = f[0].hypot(f[1]);
    let h_max = up * max_lean.tan();
    if h > h_max {
        f[0] *= h_max / h;
        f[1] *= h_max / h;
    }
    let (s, c) = yaw.sin_cos();
    let fwd = f[0] * c + f[1] * s;
    let right = -f[0] * s + f[1] * c;
    let t = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    let roll = (right / t).clamp(-1.0, 1.0).asin();
    let pitch = (-fwd).atan2(up);
    (roll, pitch, t)
}

impl Autopilot {
    /// A disarmed autopilot booting in STABILIZE, on the ground at `setup.start`.
    pub fn new(setup: Setup) -> Autopilot {
        let mut noise = Noise::new(setup.seed ^ 0x5eed_a1a1_0f0f_1234);
        let mode_ch = setup.params.get("FLTMODE_CH") as usize;
        // Heartbeats start at a random phase: when the next one comes after a mode change is
        // the luck of the draw, 0 to 1 s (the 0.4-0.8 s measured is that).
        let hb_phase = noise.uniform();
        let mut streams = vec![Stream {
            id: 0,
            interval: 1.0,
            next: hb_phase,
        }];
        if setup.unasked_streams {
            for (id, iv) in telemetry::UNASKED {
                streams.push(Stream {
                    id,
                    interval: iv,
                    next: 0.0,
                });
            }
        }
        Autopilot {
            mode: copter::STABILIZE,
            armed: false,
            landed: true,
            est: setup.start,
            home: setup.start,
            rc: Rc::new(mode_ch, rc::position_pwm(1)),
            params: setup.params,
            servo: [0; 16],
            messages_in: 0,
            texts: Vec::new(),
            crashed: false,
            t: 0.0,
            dt: setup.dt,
            boot_time: setup.boot_time,
            boot_stage: 0,
            att: [0.0, 0.0, setup.start_yaw],
            yaw_rate: 0.0,
            vel: [0.0; 3],
            lidar: None,
            battery: [0.0; 4],
            contact: true,
            thrust_ratio: 0.0,
            has_fix: false,
            last_fix: 0.0,
            lost_since: None,
            drift: [0.0; 3],
            ekf_failed: false,
            xy: Shaper2::at([setup.start[0], setup.start[1]], [0.0; 2]),
            z: Shaper1::at(setup.start[2], 0.0),
            i_xy: [0.0; 2],
            i_z: 0.0,
            guided: Guided::Pos(setup.start),
            yaw_mode: YawMode::Hold,
            yaw_target: setup.start_yaw,
            yaw_slew: 0.0,
            takeoff: None,
            rtl: Rtl::Land,
            hold: setup.start,
            sticks_moved: false,
            contact_since: Some(0.0),
            landed_at: 0.0,
            last_thrust: 0.0,
            switch_pos: None,
            nav_speed: None,
            fs: Failsafe::default(),
            streams,
            next_timesync: 10.0 * noise.uniform(),
            next_prearm: f64::INFINITY,
            param_queue: VecDeque::new(),
            after_ack: Vec::new(),
            outbox: Vec::new(),
            noise,
            origin: setup.origin,
        }
    }

    /// Time of the last update, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Takes the messages queued since the last call.
    pub fn take_outbox(&mut self) -> Vec<MavMessage> {
        std::mem::take(&mut self.outbox)
    }

    /// "ArduPilot Ready": the end of the boot stage (system status BOOT before it).
    pub fn ready_time(&self) -> f64 {
        (0.08 * self.boot_time).min(3.0)
    }

    /// When the positioning (GPS) gets its first 3D fix.
    pub fn gps_time(&self) -> f64 {
        self.boot_time * 22.0 / 45.0
    }

    /// When the EKF starts using the positioning (LOCAL_POSITION_NED from then on).
    pub fn ekf_time(&self) -> f64 {
        self.boot_time * 41.0 / 45.0
    }

    /// When the position estimate is good enough to arm.
    pub fn armable_time(&self) -> f64 {
        self.boot_time
    }

    fn ready(&self) -> bool {
        self.t >= self.ready_time()
    }

    fn gps_fix(&self) -> bool {
        self.t >= self.gps_time() && self.has_fix && self.t - self.last_fix < 0.5
    }

    /// The EKF has a position (from its origin on, until the failsafe gives up).
    pub fn ekf_position(&self) -> bool {
        self.t >= self.ekf_time() && self.has_fix && !self.ekf_failed
    }

    /// ArduPilot's `position_ok`: good enough to arm and to fly the position modes.
    pub fn position_ok(&self) -> bool {
        self.t >= self.armable_time() && self.has_fix && self.lost_since.is_none() && !self.ekf_failed
    }

    /// True while a failsafe is active (the heartbeat shows CRITICAL).
    pub fn failsafe(&self) -> bool {
        self.ekf_failed || self.fs.low || self.fs.critical || self.fs.gcs
    }

    /// True while a take-off (spool-up or climb) is in progress.
    pub fn taking_off(&self) -> bool {
        self.takeoff.is_some()
    }

    fn send(&mut self, m: MavMessage) {
        self.outbox.push(m);
    }

    /// Sends a STATUSTEXT (and records it).
    pub fn statustext(&mut self, severity: MavSeverity, text: &str) {
        // STATUSTEXT carries 50 bytes; keep the record the same as what is sent.
        let mut end = text.len().min(50);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let text = &text[..end];
        self.texts.push(text.to_string());
        self.send(MavMessage::STATUSTEXT(dialect::STATUSTEXT_DATA {
            severity,
            text: text.into(),
            ..dialect::STATUSTEXT_DATA::DEFAULT
        }));
    }

    /// The simulator crashed the vehicle: motors stop, the vehicle lies on the ground.
    pub fn crash(&mut self, what: &str) {
        self.crashed = true;
        self.armed = false;
        self.landed = true;
        self.takeoff = None;
        self.statustext(MavSeverity::MAV_SEVERITY_EMERGENCY, &format!("Crash: {what}"));
    }

    // ---------------------------------------------------------------------------------------
    // One step.

    /// Advances the autopilot to `inp.t` and returns the airframe's targets.
    pub fn update(&mut self, inp: &Inputs) -> Targets {
        let dt = (inp.t - self.t).max(0.0);
        self.t = inp.t;
        self.att = inp.attitude;
        self.yaw_rate = inp.yaw_rate;
        self.vel = inp.vel;
        self.lidar = inp.lidar;
        self.battery = [inp.voltage, inp.current, inp.used_mah, inp.used_wh];
        self.contact = inp.contact;
        self.thrust_ratio = inp.thrust_ratio;
        self.estimate(inp.fix, dt);
        self.boot();
        let timeout = self.params.get("RC_OVERRIDE_TIME");
        self.rc.expire(self.t, timeout);
        self.mode_switch();
        self.land_detector();
        self.failsafes();
        let targets = self.control(dt);
        self.last_thrust = targets.thrust;
        self.motor_outputs();
        self.telemetry();
        targets
    }

    fn estimate(&mut self, fix: Option<(f64, Ned)>, dt: f64) {
        let v = self.vel;
        match fix {
            Some((taken, p)) => {
                // The EKF compensates the fix's known latency with the inertial velocity.
                let age = self.t - taken;
                self.est = [p[0] + v[0] * age, p[1] + v[1] * age, p[2] + v[2] * age];
                self.has_fix = true;
                self.last_fix = self.t;
                if self.lost_since.take().is_some() && self.ekf_failed {
                    self.ekf_failed = false;
                    self.statustext(MavSeverity::MAV_SEVERITY_INFO, "EKF Failsafe Cleared");
                }
                self.drift = [0.0; 3];
            }
            None => {
                for ((e, v), d) in self.est.iter_mut().zip(v).zip(self.drift) {
                    *e += (v + d) * dt;
                }
                if self.has_fix && self.lost_since.is_none() && self.t - self.last_fix > 0.2 {
                    self.lost_since = Some(self.t);
                    // Dead reckoning drifts: a random velocity bias for the dropout.
                    self.drift = [
                        self.noise.gauss(0.05),
                        self.noise.gauss(0.05),
                        self.noise.gauss(0.02),
                    ];
                }
            }
        }
    }

    fn boot(&mut self) {
        let t = self.t;
        let info = MavSeverity::MAV_SEVERITY_INFO;
        if self.boot_stage == 0 && t >= 0.02 * self.boot_time.min(25.0) {
            self.boot_stage = 1;
            self.statustext(info, "ArduCopter V4.7.0-dev (muralist sim)");
            self.statustext(info, "Frame: HEXA/X");
        }
        if self.boot_stage == 1 && self.ready() {
            self.boot_stage = 2;
            self.statustext(info, "EKF3 IMU0 initialised");
            self.statustext(info, "ArduPilot Ready");
            self.next_prearm = t;
        }
        if self.boot_stage == 2 && t >= self.ekf_time() && self.has_fix {
            self.boot_stage = 3;
            self.statustext(info, "EKF3 IMU0 origin set");
            self.statustext(info, "EKF3 IMU0 is using GPS");
            self.home = self.est;
        }
        // Pre-arm failures are reported every 30 s while disarmed, unasked.
        if !self.armed && t >= self.next_prearm {
            self.next_prearm = t + 30.0;
            if let Some(why) = self.arm_problem(self.mode) {
                self.statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &format!("PreArm: {why}"));
            }
        }
    }

    /// The mode switch: a new switch position selects its mode (as ArduPilot, only on change;
    /// at "ArduPilot Ready" the switch is read for the first time).
    fn mode_switch(&mut self) {
        if !self.ready() {
            return;
        }
        let ch = self.params.get("FLTMODE_CH") as usize;
        if ch == 0 {
            return;
        }
        let pos = rc::switch_position(self.rc.channel(ch));
        if self.switch_pos != Some(pos) {
            self.switch_pos = Some(pos);
            let mode = self.params.flight_mode(pos);
            self.set_mode(mode, false);
        }
    }

    fn land_detector(&mut self) {
        if !self.contact || self.takeoff.is_some_and(|k| !k.climbing) {
            self.contact_since = None;
        }
        if self.contact {
            let since = *self.contact_since.get_or_insert(self.t);
            let not_lifting = self.last_thrust < G;
            if !self.landed && self.takeoff.is_none() && not_lifting && self.t - since >= LAND_DETECT {
                self.landed = true;
                self.landed_at = self.t;
            }
        } else if self.landed && self.armed {
            self.landed = false;
        }
        if !self.armed {
            return;
        }
        // Auto-disarm: LAND shortly after the landing; other modes after DISARM_DELAY landed
        // with the throttle down.
        if self.landed && self.takeoff.is_none() {
            let delay = if self.mode == copter::LAND {
                LAND_DISARM
            } else {
                self.params.get("DISARM_DELAY")
            };
            let pilot_throttle = match self.mode {
                copter::STABILIZE => self.rc.throttle() > 0.05,
                copter::ALT_HOLD | copter::LOITER => self.rc.climb_stick() > 0.0,
                _ => false,
            };
            if pilot_throttle {
                self.landed_at = self.t;
            }
            if delay > 0.0 && self.t - self.landed_at >= delay {
                self.disarm();
                self.statustext(MavSeverity::MAV_SEVERITY_INFO, "Disarming motors");
            }
        }
    }

    fn disarm(&mut self) {
        self.armed = false;
        self.takeoff = None;
        self.landed = true;
    }

    fn failsafes(&mut self) {
        let t = self.t;
        let airborne = self.armed && !self.landed;
        let crit = MavSeverity::MAV_SEVERITY_CRITICAL;
        // EKF: positioning lost for EKF_FAILSAFE seconds.
        if let Some(since) = self.lost_since
            && !self.ekf_failed
            && t - since > EKF_FAILSAFE
        {
            self.ekf_failed = true;
            self.statustext(crit, "EKF Failsafe: changed to LAND");
            if airborne {
                match self.params.get("FS_EKF_ACTION") as i32 {
                    2 => {
                        self.set_mode(copter::ALT_HOLD, true);
                    }
                    3 => {
                        self.set_mode(copter::LAND, true);
                    }
                    _ if needs_position(self.mode) => {
                        self.set_mode(copter::LAND, true);
                    }
                    _ => {}
                }
            }
        }
        // Battery: voltage under a threshold for BATT_LOW_TIMER, or capacity left under one.
        let [v, _, used, _] = self.battery;
        let timer = self.params.get("BATT_LOW_TIMER");
        let left = self.params.get("BATT_CAPACITY") - used;
        let timed = |since: &mut Option<f64>, threshold: f64| {
            if threshold > 0.0 && v < threshold {
                t - *since.get_or_insert(t) >= timer
            } else {
                *since = None;
                false
            }
        };
        let low_v = timed(&mut self.fs.low_v_since, self.params.get("BATT_LOW_VOLT"));
        let crit_v = timed(&mut self.fs.crit_v_since, self.params.get("BATT_CRT_VOLT"));
        let low_mah = self.params.get("BATT_LOW_MAH");
        let crit_mah = self.params.get("BATT_CRT_MAH");
        let low = low_v || (low_mah > 0.0 && left < low_mah);
        let critical = crit_v || (crit_mah > 0.0 && left < crit_mah);
        for (is, done, name, action) in [
            (low, self.fs.low, "low", "BATT_FS_LOW_ACT"),
            (critical, self.fs.critical, "critical", "BATT_FS_CRT_ACT"),
        ] {
            if is && !done {
                if name == "low" {
                    self.fs.low = true;
                } else {
                    self.fs.critical = true;
                }
                self.statustext(crit, &format!("Battery 1 is {name} {v:.2}V used {used:.0} mAh"));
                if airborne {
                    match self.params.get(action) as i32 {
                        1 => {
                            self.set_mode(copter::LAND, true);
                        }
                        2..=4 if self.mode != copter::LAND => {
                            self.set_mode(copter::RTL, true);
                        }
                        _ => {}
                    }
                }
            }
        }
        // GCS: heartbeats from SYSID_MYGCS stop for FS_GCS_TIMEOUT.
        let enable = self.params.get("FS_GCS_ENABLE") as i32;
        if let Some(last) = self.fs.gcs_last {
            let lost = t - last > self.params.get("FS_GCS_TIMEOUT");
            if lost && !self.fs.gcs && enable != 0 && airborne {
                self.fs.gcs = true;
                self.statustext(crit, "GCS Failsafe");
                let mode = if enable == 5 { copter::LAND } else { copter::RTL };
                if self.mode != copter::LAND {
                    self.set_mode(mode, true);
                }
            } else if !lost && self.fs.gcs {
                self.fs.gcs = false;
                self.statustext(crit, "GCS Failsafe Cleared");
            }
        }
    }

    // ---------------------------------------------------------------------------------------
    // Modes and arming.

    /// Changes mode. `forced` (failsafes) skips the position requirement.
    fn set_mode(&mut self, mode: u32, forced: bool) -> MavResult {
        let warn = MavSeverity::MAV_SEVERITY_WARNING;
        if !MODES.contains(&mode) {
            self.statustext(
                warn,
                &format!("Mode change to {} failed: not available", copter::name(mode)),
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        // Disarmed, ArduPilot skips the checks (GUIDED is accepted before the EKF is ready).
        if self.armed && !forced && needs_position(mode) && !self.position_ok() {
            self.statustext(
                warn,
                &format!("Mode change failed: {} requires position", copter::name(mode)),
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        // As ArduPilot: asking for the current mode changes nothing (targets are kept).
        if self.mode != mode {
            self.enter(mode);
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn stop_point(&self) -> Ned {
        let a = self.params.get("WPNAV_ACCEL") / 100.0;
        let v = self.vel;
        let stop = |v: f64| v * v.abs() / (2.0 * a.max(0.1));
        [self.est[0] + stop(v[0]), self.est[1] + stop(v[1]), self.est[2]]
    }

    fn reset_shapers(&mut self) {
        self.xy = Shaper2::at([self.est[0], self.est[1]], [self.vel[0], self.vel[1]]);
        self.z = Shaper1::at(self.est[2], self.vel[2]);
    }

    fn enter(&mut self, mode: u32) {
        self.mode = mode;
        self.reset_shapers();
        let stop = self.stop_point();
        self.hold = stop;
        self.guided = Guided::Pos(stop);
        self.yaw_mode = YawMode::Hold;
        self.yaw_target = self.att[2];
        self.yaw_slew = 0.0;
        self.sticks_moved = false;
        if mode != copter::GUIDED {
            self.takeoff = None;
        }
        if mode == copter::RTL {
            let rtl_alt = self.params.get("RTL_ALT") / 100.0;
            let down = if rtl_alt > 0.0 {
                self.est[2].min(self.home[2] - rtl_alt)
            } else {
                self.est[2]
            };
            self.rtl = Rtl::Climb(down);
        }
    }

    /// Why arming would be refused now in `mode`, if it would.
    fn arm_problem(&self, mode: u32) -> Option<String> {
        if self.crashed {
            return Some("Crashed".into());
        }
        if !self.ready() {
            return Some("System not initialised".into());
        }
        if matches!(mode, copter::RTL | copter::LAND | copter::BRAKE | copter::AUTO) {
            return Some("Mode not armable".into());
        }
        // Modes without a position controller skip the GPS checks, as ArduPilot's do.
        if needs_position(mode) && !self.position_ok() {
            return Some(if self.gps_fix() {
                "Need Position Estimate".into()
            } else {
                "GPS 1: Bad fix".into()
            });
        }
        let [v, _, used, _] = self.battery;
        let left = self.params.get("BATT_CAPACITY") - used;
        if left < self.params.get("BATT_ARM_MAH") {
            return Some("Battery 1 below minimum arming capacity".into());
        }
        if v < self.params.get("BATT_ARM_VOLT") {
            return Some(format!("Battery 1 below minimum arming voltage {v:.1}V"));
        }
        None
    }

    fn arm(&mut self, arm: bool, force: bool) -> MavResult {
        if !arm {
            if !self.armed {
                return MavResult::MAV_RESULT_ACCEPTED;
            }
            if !self.landed && !force {
                self.statustext(MavSeverity::MAV_SEVERITY_CRITICAL, "Disarm: vehicle is flying");
                return MavResult::MAV_RESULT_FAILED;
            }
            self.disarm();
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if self.armed {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if let Some(why) = self.arm_problem(self.mode)
            && (!force || self.crashed)
        {
            self.statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &format!("Arm: {why}"));
            return MavResult::MAV_RESULT_FAILED;
        }
        self.armed = true;
        self.landed = self.contact;
        self.landed_at = self.t;
        self.home = self.est;
        self.reset_shapers();
        self.i_xy = [0.0; 2];
        self.i_z = 0.0;
        self.yaw_target = self.att[2];
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn takeoff_cmd(&mut self, alt: f64) -> MavResult {
        if self.mode != copter::GUIDED
            || !self.armed
            || !self.landed
            || self.takeoff.is_some()
            || !alt.is_finite()
            || alt <= 0.0
        {
            return MavResult::MAV_RESULT_FAILED;
        }
        self.takeoff = Some(Takeoff {
            start: self.t,
            down: self.est[2] - alt,
            climbing: false,
        });
        self.guided = Guided::Pos([self.est[0], self.est[1], self.est[2] - alt]);
        MavResult::MAV_RESULT_ACCEPTED
    }

    // ---------------------------------------------------------------------------------------
    // Control.

    fn xy_limits(&self, position: bool) -> Limits {
        let speed = self.params.get("WPNAV_SPEED") / 100.0;
        Limits {
            speed: if position {
                self.nav_speed.unwrap_or(speed)
            } else {
                speed
            },
            speed_down: 0.0,
            accel: self.params.get("WPNAV_ACCEL") / 100.0,
            jerk: XY_JERK,
            pos_gain: WP_SHAPE,
            vel_gain: if position { WP_VEL_SHAPE } else { XY_SHAPE },
        }
    }

    fn z_limits(&self, up: f64, down: f64) -> Limits {
        Limits {
            speed: up,
            speed_down: down,
            accel: self.params.get("PILOT_ACCEL_Z") / 100.0,
            jerk: Z_JERK,
            pos_gain: Z_POS_SHAPE,
            vel_gain: Z_SHAPE,
        }
    }

    fn nav_z_limits(&self) -> Limits {
        self.z_limits(
            self.params.get("WPNAV_SPEED_UP") / 100.0,
            self.params.get("WPNAV_SPEED_DN") / 100.0,
        )
    }

    fn pilot_z_limits(&self) -> Limits {
        let up = self.params.get("PILOT_SPEED_UP") / 100.0;
        let dn = self.params.get("PILOT_SPEED_DN") / 100.0;
        self.z_limits(up, if dn > 0.0 { dn } else { up })
    }

    /// The horizontal controller: shaped target, then position P and velocity PI.
    fn xy_accel(&mut self, goal: &Goal<[f64; 2]>, lim: &Limits, dt: f64) -> [f64; 2] {
        self.xy.step(goal, lim, dt);
        let mut out = [0.0; 2];
        for (i, o) in out.iter_mut().enumerate() {
            let ep = self.xy.pos[i] - self.est[i];
            let ev = self.xy.vel[i] + XY_POS_P * ep - self.vel[i];
            self.i_xy[i] = (self.i_xy[i] + XY_VEL_I * ev * dt).clamp(-2.0, 2.0);
            *o = self.xy.accel[i] + XY_VEL_P * ev + self.i_xy[i];
        }
        out
    }

    /// The vertical controller (down positive).
    fn z_accel(&mut self, goal: &Goal<f64>, lim: &Limits, dt: f64) -> f64 {
        self.z.step(goal, lim, dt);
        let ep = self.z.pos - self.est[2];
        let ev = self.z.vel + Z_POS_P * ep - self.vel[2];
        self.i_z = (self.i_z + Z_VEL_I * ev * dt).clamp(-4.0, 4.0);
        self.z.accel + Z_VEL_P * ev + self.i_z
    }

    /// Moves the attitude controller's yaw target for this step.
    fn yaw_step(&mut self, dt: f64, travel_speed: f64) {
        let slew = (self.params.get("ATC_SLEW_YAW") / 100.0).to_radians();
        let toward = |this: &mut Autopilot, target: f64, rate: f64| {
            let err = wrap(target - this.yaw_target);
            let want = sqrt_controller(err, YAW_P, YAW_ACCEL).clamp(-rate, rate);
            this.yaw_slew += (want - this.yaw_slew).clamp(-YAW_ACCEL * dt, YAW_ACCEL * dt);
            this.yaw_target = wrap(this.yaw_target + this.yaw_slew * dt);
        };
        match self.yaw_mode {
            YawMode::Hold => self.yaw_slew = 0.0,
            YawMode::Fixed(target, rate) => toward(self, target, rate),
            YawMode::Rate(r) => {
                self.yaw_slew = r;
                self.yaw_target = wrap(self.yaw_target + r * dt);
            }
            YawMode::Travel => {
                // ArduPilot's position controller points the nose along the desired velocity
                // while it is faster than 5% of the speed limit; slower, the heading stays.
                let v = self.xy.vel;
                if v[0].hypot(v[1]) > 0.05 * travel_speed {
                    toward(self, v[1].atan2(v[0]), slew);
                } else {
                    self.yaw_slew = 0.0;
                }
            }
        }
    }

    fn default_yaw(&self) -> YawMode {
        match self.params.get("WP_YAW_BEHAVIOR") as i32 {
            0 => YawMode::Hold,
            2 if self.mode == copter::RTL => YawMode::Hold,
            _ => YawMode::Travel,
        }
    }

    fn idle(&self) -> Targets {
        // Armed on the ground: the motors spin at MOT_SPIN_ARM, far from lifting.
        Targets {
            roll: 0.0,
            pitch: 0.0,
            yaw: self.att[2],
            thrust: if self.armed { 0.1 * G } else { 0.0 },
        }
    }

    fn control(&mut self, dt: f64) -> Targets {
        if !self.armed || self.crashed {
            self.reset_shapers();
            self.i_xy = [0.0; 2];
            self.i_z = 0.0;
            self.yaw_target = self.att[2];
            return Targets {
                thrust: 0.0,
                ..self.idle()
            };
        }
        let max_lean = (self.params.get("ANGLE_MAX") / 100.0).to_radians();
        // Take-off: spool up, slew the throttle to hover, then climb.
        if let Some(k) = self.takeoff {
            let spool = self.params.get("MOT_SPOOL_TIME").max(0.0);
            let slew = self.params.get("TKOFF_SLEW_TIME").max(0.0);
            let since = self.t - k.start;
            if !k.climbing {
                if since < spool + slew {
                    let ramp = ((since - spool) / slew.max(1e-6)).clamp(0.0, 1.0);
                    self.reset_shapers();
                    return Targets {
                        thrust: 0.1 * G + ramp * 0.88 * G,
                        ..self.idle()
                    };
                }
                self.takeoff = Some(Takeoff { climbing: true, ..k });
                self.landed = false;
                self.reset_shapers();
                self.i_z = 0.0;
                self.yaw_target = self.att[2];
            } else if (self.est[2] - k.down).abs() < 0.1 {
                self.takeoff = None;
            }
        }
        let on_ground = self.landed && self.takeoff.is_none();
        if on_ground {
            // Landed: the controllers rest; the pilot's sticks can lift off in the manual modes.
            let lift = match self.mode {
                copter::STABILIZE => self.rc.throttle() > 0.05,
                copter::ALT_HOLD | copter::LOITER => self.rc.climb_stick() > 0.0,
                _ => false,
            };
            if !lift {
                self.reset_shapers();
                self.i_xy = [0.0; 2];
                self.i_z = 0.0;
                self.yaw_target = self.att[2];
                return self.idle();
            }
            self.landed = false;
        }
        let stick = |ch: usize| (f64::from(self.rc.channel(ch)) - 1500.0).clamp(-500.0, 500.0) / 500.0;
        let (roll_s, pitch_s, yaw_s) = (stick(1), stick(2), stick(4));
        let horizontal_ok = self.ekf_position() && !self.ekf_failed;
        let mut travel_speed = self.params.get("WPNAV_SPEED") / 100.0;
        // Horizontal: a shaped goal, or the pilot's lean (manual modes, no position).
        let mut xy_goal: Option<(Goal<[f64; 2]>, Limits)> = None;
        let mut z_goal: Option<(Goal<f64>, Limits)> = None;
        let mut manual_thrust: Option<f64> = None;
        let two = |p: Ned| Some([p[0], p[1]]);
        match self.mode {
            copter::GUIDED => {
                let timeout = self.params.get("GUID_TIMEOUT");
                // GUID_TIMEOUT: a velocity (or acceleration) target not renewed lapses to zero.
                match &mut self.guided {
                    Guided::Vel(v, a, at) if self.t - *at > timeout => {
                        *v = [0.0; 3];
                        *a = [0.0; 3];
                    }
                    Guided::PosVel(_, v, at) if self.t - *at > timeout => *v = [0.0; 3],
                    _ => {}
                }
                let g = self.guided;
                let (xg, zg, position) = match g {
                    Guided::Pos(p) => (
                        Goal {
                            pos: two(p),
                            ..Goal::default()
                        },
                        Goal {
                            pos: Some(p[2]),
                            ..Goal::default()
                        },
                        true,
                    ),
                    Guided::PosVel(p, v, at) => {
                        let p = [p[0] + v[0] * dt, p[1] + v[1] * dt, p[2] + v[2] * dt];
                        self.guided = Guided::PosVel(p, v, at);
                        (
                            Goal {
                                pos: two(p),
                                vel: [v[0], v[1]],
                                ..Goal::default()
                            },
                            Goal {
                                pos: Some(p[2]),
                                vel: v[2],
                                ..Goal::default()
                            },
                            true,
                        )
                    }
                    Guided::Vel(v, a, at) => {
                        let v2 = [v[0] + a[0] * dt, v[1] + a[1] * dt, v[2] + a[2] * dt];
                        self.guided = Guided::Vel(v2, a, at);
                        (
                            Goal {
                                pos: None,
                                vel: [v2[0], v2[1]],
                                accel: [a[0], a[1]],
                            },
                            Goal {
                                pos: None,
                                vel: v2[2],
                                accel: a[2],
                            },
                            false,
                        )
                    }
                };
                let lim = self.xy_limits(position);
                travel_speed = lim.speed;
                xy_goal = Some((xg, lim));
                z_goal = Some((zg, self.nav_z_limits()));
            }
            copter::LOITER | copter::BRAKE => {
                let moving = self.mode == copter::LOITER && (roll_s != 0.0 || pitch_s != 0.0);
                let g = if moving {
                    self.sticks_moved = true;
                    // Sticks: a velocity in the heading frame (pitch forward is low PWM).
                    let (s, c) = self.att[2].sin_cos();
                    let (fwd, right) = (-pitch_s * LOITER_SPEED, roll_s * LOITER_SPEED);
                    Goal {
                        pos: None,
                        vel: [fwd * c - right * s, fwd * s + right * c],
                        ..Goal::default()
                    }
                } else {
                    if self.sticks_moved {
                        self.sticks_moved = false;
                        self.hold = self.stop_point();
                    }
                    Goal {
                        pos: two(self.hold),
                        ..Goal::default()
                    }
                };
                xy_goal = Some((g, self.xy_limits(true)));
                if self.mode == copter::BRAKE {
                    z_goal = Some((
                        Goal {
                            pos: Some(self.hold[2]),
                            ..Goal::default()
                        },
                        self.nav_z_limits(),
                    ));
                }
            }
            copter::LAND => {
                xy_goal = Some((
                    Goal {
                        pos: two(self.hold),
                        ..Goal::default()
                    },
                    self.xy_limits(true),
                ));
                let speed = self.params.get("LAND_SPEED") / 100.0;
                let lim = self.z_limits(speed, speed);
                z_goal = Some((
                    Goal {
                        vel: speed,
                        ..Goal::default()
                    },
                    lim,
                ));
            }
            copter::RTL => {
                let lim = self.xy_limits(true);
                let near = |this: &Autopilot, p: Ned| {
                    let e = [p[0] - this.est[0], p[1] - this.est[1], p[2] - this.est[2]];
                    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() < 0.3
                };
                match self.rtl {
                    Rtl::Climb(down) => {
                        let p = [self.hold[0], self.hold[1], down];
                        if near(self, p) {
                            self.rtl = Rtl::Return(down);
                            self.yaw_mode = self.default_yaw();
                        }
                        xy_goal = Some((
                            Goal {
                                pos: two(p),
                                ..Goal::default()
                            },
                            lim,
                        ));
                        z_goal = Some((
                            Goal {
                                pos: Some(down),
                                ..Goal::default()
                            },
                            self.nav_z_limits(),
                        ));
                    }
                    Rtl::Return(down) => {
                        let p = [self.home[0], self.home[1], down];
                        if near(self, p) {
                            self.rtl = Rtl::Loiter(self.t);
                        }
                        xy_goal = Some((
                            Goal {
                                pos: two(p),
                                ..Goal::default()
                            },
                            lim,
                        ));
                        z_goal = Some((
                            Goal {
                                pos: Some(down),
                                ..Goal::default()
                            },
                            self.nav_z_limits(),
                        ));
                    }
                    Rtl::Loiter(since) => {
                        if self.t - since >= self.params.get("RTL_LOIT_TIME") / 1000.0 {
                            self.rtl = Rtl::Land;
                            self.yaw_mode = YawMode::Hold;
                        }
                        xy_goal = Some((
                            Goal {
                                pos: two(self.home),
                                ..Goal::default()
                            },
                            lim,
                        ));
                        z_goal = Some((
                            Goal {
                                pos: Some(self.z.pos),
                                ..Goal::default()
                            },
                            self.nav_z_limits(),
                        ));
                    }
                    Rtl::Land => {
                        let speed = self.params.get("LAND_SPEED") / 100.0;
                        xy_goal = Some((
                            Goal {
                                pos: two(self.home),
                                ..Goal::default()
                            },
                            lim,
                        ));
                        z_goal = Some((
                            Goal {
                                vel: speed,
                                ..Goal::default()
                            },
                            self.z_limits(speed, speed),
                        ));
                    }
                }
                travel_speed = lim.speed;
            }
            copter::STABILIZE => {
                // Manual throttle: mid stick is MOT_THST_HOVER; low stick, the motors idle.
                let hover = self.params.get("MOT_THST_HOVER").clamp(0.1, 0.9);
                let s = self.rc.throttle();
                let throttle = if s < 0.5 {
                    2.0 * s * hover
                } else {
                    hover + (s - 0.5) * 2.0 * (1.0 - hover)
                };
                manual_thrust = Some(G * throttle / hover);
            }
            _ => {}
        }
        // Climb-rate modes: the throttle stick sets the climb rate; centred holds the height.
        if matches!(self.mode, copter::ALT_HOLD | copter::LOITER) {
            let lim = self.pilot_z_limits();
            let s = self.rc.climb_stick();
            let vel = if s > 0.0 {
                -s * lim.speed
            } else {
                -s * lim.speed_down
            };
            z_goal = Some((
                Goal {
                    pos: None,
                    vel,
                    ..Goal::default()
                },
                lim,
            ));
        }
        if !horizontal_ok {
            xy_goal = None;
        }
        // Yaw.
        if matches!(self.mode, copter::STABILIZE | copter::ALT_HOLD | copter::LOITER) && yaw_s != 0.0 {
            self.yaw_mode = YawMode::Rate(yaw_s * PILOT_YAW_RATE);
        } else if matches!(self.mode, copter::STABILIZE | copter::ALT_HOLD | copter::LOITER)
            && matches!(self.yaw_mode, YawMode::Rate(_))
        {
            self.yaw_mode = YawMode::Hold;
        }
        self.yaw_step(dt, travel_speed);
        let a_xy = match &xy_goal {
            Some((g, lim)) => {
                let (g, lim) = (*g, *lim);
                self.xy_accel(&g, &lim, dt)
            }
            None => {
                self.xy = Shaper2::at([self.est[0], self.est[1]], [self.vel[0], self.vel[1]]);
                self.i_xy = [0.0; 2];
                [0.0; 2]
            }
        };
        let a_z = match &z_goal {
            Some((g, lim)) => {
                let (g, lim) = (*g, *lim);
                Some(self.z_accel(&g, &lim, dt))
            }
            None => None,
        };
        let yaw = self.yaw_target;
        let (roll, pitch, thrust) = match (xy_goal.is_some(), a_z, manual_thrust) {
            (true, Some(az), _) => lean_for([a_xy[0], a_xy[1], az], yaw, max_lean),
            (false, Some(az), _) => {
                let (_, _, t) = lean_for([0.0, 0.0, az], yaw, max_lean);
                let (r, p) = (roll_s * max_lean, pitch_s * max_lean);
                (r, p, t / (r.cos() * p.cos()).max(0.5))
            }
            (_, None, Some(t)) => (roll_s * max_lean, pitch_s * max_lean, t),
            _ => (0.0, 0.0, G),
        };
        Targets {
            roll,
            pitch,
            yaw,
            thrust,
        }
    }

    fn motor_outputs(&mut self) {
        let hover = self.params.get("MOT_THST_HOVER").clamp(0.1, 0.9);
        let pwm = if self.armed {
            let throttle = (hover * self.thrust_ratio).clamp(0.0, 1.0);
            (1100.0 + 800.0 * throttle).round() as u16
        } else {
            1000
        };
        for n in 1..=16u8 {
            if (33..=38).contains(&self.params.servo_function(n)) {
                self.servo[usize::from(n - 1)] = pwm;
            }
        }
    }

    // ---------------------------------------------------------------------------------------
    // Messages in.

    /// Handles one message from a ground station or companion.
    // SET_MODE and REQUEST_DATA_STREAM are deprecated in MAVLink; ArduPilot and pymavlink use them.
    #[allow(deprecated)]
    pub fn handle(&mut self, header: &MavHeader, msg: &MavMessage) {
        self.messages_in += 1;
        let ours = |t: u8| t == 0 || t == 1;
        match msg {
            MavMessage::HEARTBEAT(h)
                if header.system_id == self.params.get("SYSID_MYGCS") as u32
                    && h.mavtype == dialect::MavType::MAV_TYPE_GCS =>
            {
                self.fs.gcs_last = Some(self.t);
            }
            MavMessage::COMMAND_LONG(c) if ours(c.target_system) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                let r = self.command(c.command, p);
                self.ack(header, c.command, r);
                let after = std::mem::take(&mut self.after_ack);
                self.outbox.extend(after);
            }
            MavMessage::COMMAND_INT(c) if ours(c.target_system) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                let r = self.command(c.command, p);
                self.ack(header, c.command, r);
                let after = std::mem::take(&mut self.after_ack);
                self.outbox.extend(after);
            }
            // ArduPilot acks SET_MODE with a COMMAND_ACK whose command is 11 (the message's id, no
            // MAV_CMD): the mavlink crate cannot encode it, so no ack here; clients see the mode
            // in the heartbeat.
            MavMessage::SET_MODE(m)
                if ours(m.target_system)
                    && m.base_mode
                        .contains(dialect::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) =>
            {
                self.set_mode(m.custom_mode, false);
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) if ours(sp.target_system) => self.setpoint(sp),
            MavMessage::REQUEST_DATA_STREAM(r) if ours(r.target_system) => {
                let iv = if r.start_stop == 0 || r.req_message_rate == 0 {
                    0.0
                } else {
                    (1.0 / f64::from(r.req_message_rate)).max(self.dt)
                };
                for &id in telemetry::group(r.req_stream_id) {
                    self.set_interval(id, iv);
                }
            }
            MavMessage::RC_CHANNELS_OVERRIDE(o) if ours(o.target_system) => {
                let v = [
                    o.chan1_raw,
                    o.chan2_raw,
                    o.chan3_raw,
                    o.chan4_raw,
                    o.chan5_raw,
                    o.chan6_raw,
                    o.chan7_raw,
                    o.chan8_raw,
                    o.chan9_raw,
                    o.chan10_raw,
                    o.chan11_raw,
                    o.chan12_raw,
                    o.chan13_raw,
                    o.chan14_raw,
                    o.chan15_raw,
                    o.chan16_raw,
                    o.chan17_raw,
                    o.chan18_raw,
                ];
                self.rc.apply_override(v, self.t);
            }
            MavMessage::PARAM_REQUEST_READ(r) if ours(r.target_system) => {
                let i = if r.param_index >= 0 {
                    Some(r.param_index as usize).filter(|&i| i < self.params.len())
                } else {
                    Params::index(r.param_id.to_str().unwrap_or(""))
                };
                if let Some(i) = i {
                    self.param_queue.push_back((self.t + 0.1, i));
                }
            }
            MavMessage::PARAM_REQUEST_LIST(r) if ours(r.target_system) => {
                for i in 0..self.params.len() {
                    self.param_queue.push_back((self.t + 0.02, i));
                }
            }
            MavMessage::PARAM_SET(p) if ours(p.target_system) => {
                if let Some(i) = self.params.set(p.param_id.to_str().unwrap_or(""), p.param_value) {
                    self.param_queue.push_back((self.t + 0.1, i));
                }
            }
            MavMessage::TIMESYNC(ts) if ts.tc1 == 0 => {
                let now = (self.t * 1e9) as i64;
                self.send(MavMessage::TIMESYNC(dialect::TIMESYNC_DATA {
                    tc1: now,
                    ts1: ts.ts1,
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                }));
            }
            _ => {}
        }
    }

    fn ack(&mut self, header: &MavHeader, command: MavCmd, result: MavResult) {
        self.send(MavMessage::COMMAND_ACK(dialect::COMMAND_ACK_DATA {
            command,
            result,
            target_system: header.system_id as u8,
            target_component: header.component_id,
            ..dialect::COMMAND_ACK_DATA::DEFAULT
        }));
    }

    fn set_interval(&mut self, id: u32, interval: f64) -> bool {
        if !telemetry::STREAMABLE.contains(&id) {
            return false;
        }
        let t = self.t;
        match self.streams.iter_mut().find(|s| s.id == id) {
            Some(s) => {
                s.interval = interval;
                s.next = t;
            }
            None => self.streams.push(Stream {
                id,
                interval,
                next: t,
            }),
        }
        true
    }

    fn set_servo(&mut self, n: f32, pwm: f32) -> MavResult {
        let n = n.round();
        if !(1.0..=16.0).contains(&n) || !(pwm == 0.0 || (500.0..=2500.0).contains(&pwm)) {
            return MavResult::MAV_RESULT_FAILED;
        }
        let n = n as u8;
        // ArduPilot's ServoRelayEvents: only outputs with no function, RCPassThru, the
        // gripper-like functions or RCINn may be set.
        let f = self.params.servo_function(n);
        if !(f == 0 || f == 1 || f == 22 || f == 23 || (51..=66).contains(&f)) {
            self.statustext(
                MavSeverity::MAV_SEVERITY_INFO,
                &format!("ServoRelayEvent: Channel {n} is already in use"),
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        self.servo[usize::from(n - 1)] = pwm.round() as u16;
        MavResult::MAV_RESULT_ACCEPTED
    }

    // GET_MESSAGE_INTERVAL and REQUEST_AUTOPILOT_CAPABILITIES are deprecated; ArduPilot serves them.
    #[allow(deprecated)]
    fn command(&mut self, cmd: MavCmd, p: [f32; 7]) -> MavResult {
        match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm(p[0] > 0.5, p[1] == FORCE),
            MavCmd::MAV_CMD_DO_SET_MODE => {
                // ArduPilot's _set_mode_common: only custom modes.
                if (p[0] as u32) & 1 == 0 {
                    return MavResult::MAV_RESULT_DENIED;
                }
                self.set_mode(p[1] as u32, false)
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => self.takeoff_cmd(f64::from(p[6])),
            MavCmd::MAV_CMD_NAV_LAND => self.set_mode(copter::LAND, false),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => self.set_mode(copter::RTL, false),
            MavCmd::MAV_CMD_DO_SET_SERVO => self.set_servo(p[0], p[1]),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let us = f64::from(p[1]);
                // -1 stops, 0 is the default (off for all but HEARTBEAT), else microseconds.
                let id = p[0] as u32;
                let interval = if us < 0.0 {
                    0.0
                } else if us == 0.0 {
                    if id == 0 { 1.0 } else { 0.0 }
                } else {
                    (us * 1e-6).max(self.dt)
                };
                if self.set_interval(id, interval) {
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_FAILED
                }
            }
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                let id = p[0] as u32;
                if !telemetry::STREAMABLE.contains(&id) {
                    return MavResult::MAV_RESULT_FAILED;
                }
                // MESSAGE_INTERVAL follows the ack: -1 for a message not streamed.
                let iv = self
                    .streams
                    .iter()
                    .find(|s| s.id == id)
                    .map_or(0.0, |s| s.interval);
                let us = if iv > 0.0 { (iv * 1e6).round() as i32 } else { -1 };
                self.after_ack
                    .push(MavMessage::MESSAGE_INTERVAL(dialect::MESSAGE_INTERVAL_DATA {
                        interval_us: us,
                        message_id: id as u16,
                    }));
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                // Sent after the ack, as ArduPilot queues it.
                match self.message(p[0] as u32) {
                    Some(m) if telemetry::REQUESTABLE.contains(&(p[0] as u32)) => {
                        self.after_ack.push(m);
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    _ => MavResult::MAV_RESULT_FAILED,
                }
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                if let Some(m) = self.message(telemetry::AUTOPILOT_VERSION) {
                    self.after_ack.push(m);
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_CONDITION_YAW => {
                if self.mode != copter::GUIDED {
                    return MavResult::MAV_RESULT_FAILED;
                }
                let angle = f64::from(p[0]).to_radians();
                let target = if p[3] > 0.5 {
                    let dir = if p[2] < 0.0 { -1.0 } else { 1.0 };
                    self.yaw_target + dir * angle
                } else {
                    angle
                };
                let slew = (self.params.get("ATC_SLEW_YAW") / 100.0).to_radians();
                let rate = if p[1] > 0.0 {
                    f64::from(p[1]).to_radians()
                } else {
                    slew
                };
                self.yaw_mode = YawMode::Fixed(wrap(target), rate);
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                if p[1] > 0.0 {
                    self.nav_speed = Some(f64::from(p[1]));
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    // BODY_NED frames are deprecated in MAVLink but ArduPilot still accepts them.
    #[allow(deprecated)]
    fn setpoint(&mut self, sp: &dialect::SET_POSITION_TARGET_LOCAL_NED_DATA) {
        use dialect::{MavFrame, PositionTargetTypemask as M};
        // Ignored (no ack, as ArduPilot) outside GUIDED, disarmed, landed or spooling up.
        if self.mode != copter::GUIDED
            || !self.armed
            || (self.landed && self.takeoff.is_none())
            || self.takeoff.is_some_and(|k| !k.climbing)
        {
            return;
        }
        // As ArduCopter's handle_message_set_position_target_local_ned: an input it cannot use
        // stops the drone (no ack, no text).
        let (body, offset) = match sp.coordinate_frame {
            MavFrame::MAV_FRAME_LOCAL_NED => (false, false),
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => (false, true),
            MavFrame::MAV_FRAME_BODY_NED => (true, true),
            MavFrame::MAV_FRAME_BODY_OFFSET_NED => (true, true),
            _ => return self.guided_stop(),
        };
        let m = sp.type_mask;
        let pos_ignore = m.intersects(
            M::POSITION_TARGET_TYPEMASK_X_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Z_IGNORE,
        );
        let vel_ignore = m.intersects(
            M::POSITION_TARGET_TYPEMASK_VX_IGNORE
                | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
                | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
        );
        let acc_ignore = m.intersects(
            M::POSITION_TARGET_TYPEMASK_AX_IGNORE
                | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
                | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE,
        );
        if m.contains(M::POSITION_TARGET_TYPEMASK_FORCE_SET) && !acc_ignore {
            return self.guided_stop();
        }
        let yaw = self.att[2];
        let rotate = |v: Ned| {
            if body {
                let (s, c) = yaw.sin_cos();
                [v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2]]
            } else {
                v
            }
        };
        let f = |a: f32, b: f32, c: f32| [f64::from(a), f64::from(b), f64::from(c)];
        let mut pos = rotate(f(sp.x, sp.y, sp.z));
        if offset {
            pos = [pos[0] + self.est[0], pos[1] + self.est[1], pos[2] + self.est[2]];
        }
        let vel = f(sp.vx, sp.vy, sp.vz);
        // ArduPilot's sane_vel_or_acc_vector: no NaN, no component over 1000 m/s.
        if !vel_ignore && !vel.iter().all(|v| v.abs() <= 1000.0) {
            return self.guided_stop();
        }
        let vel = rotate(vel);
        let acc = rotate(f(sp.afx, sp.afy, sp.afz));
        if (!pos_ignore && !pos.iter().all(|v| v.is_finite()))
            || (!acc_ignore && !acc.iter().all(|v| v.is_finite()))
        {
            return self.guided_stop();
        }
        let acc = if acc_ignore { [0.0; 3] } else { acc };
        let t = self.t;
        let new = match (pos_ignore, vel_ignore, acc_ignore) {
            (false, false, _) => Guided::PosVel(pos, vel, t),
            (true, false, _) => Guided::Vel(vel, acc, t),
            (true, true, false) => {
                // Acceleration only: the velocity target starts from the shaped one.
                Guided::Vel([self.xy.vel[0], self.xy.vel[1], self.z.vel], acc, t)
            }
            (false, true, true) => Guided::Pos(pos),
            _ => return self.guided_stop(),
        };
        // A change of kind restarts the shaping from where the vehicle is.
        if std::mem::discriminant(&new) != std::mem::discriminant(&self.guided) {
            self.xy = Shaper2 {
                accel: self.xy.accel,
                ..Shaper2::at([self.est[0], self.est[1]], [self.vel[0], self.vel[1]])
            };
        }
        self.guided = new;
        if self.takeoff.is_some() {
            // A target during the climb ends the take-off, as in ArduPilot.
            self.takeoff = None;
        }
        let relative = if body { yaw } else { 0.0 };
        let slew = (self.params.get("ATC_SLEW_YAW") / 100.0).to_radians();
        self.yaw_mode = if !m.contains(M::POSITION_TARGET_TYPEMASK_YAW_IGNORE) && sp.yaw.is_finite() {
            YawMode::Fixed(wrap(relative + f64::from(sp.yaw)), slew)
        } else if !m.contains(M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE) && sp.yaw_rate.is_finite() {
            YawMode::Rate(f64::from(sp.yaw_rate))
        } else {
            self.default_yaw()
        };
    }

    /// ArduPilot's `mode_guided.init(true)`: stop and hold where the braking ends.
    fn guided_stop(&mut self) {
        self.guided = Guided::Pos(self.stop_point());
        self.yaw_mode = YawMode::Hold;
    }
}

#[cfg(test)]
mod tests;
