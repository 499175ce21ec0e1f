//! The mission executive: one state machine from the first heartbeat to the last disarm.
//!
//! [`Executive`] does no I/O and reads no clock: the runner hands it every message from the
//! vehicle with the vehicle time ([`Executive::on_message`]), ticks it at least 20 times a
//! vehicle second ([`Executive::tick`], and on every position), and carries out the
//! [`Effect`]s it asks for (send a MAVLink message, say something, save the state file, log,
//! ask the operator). The same executive therefore runs against the real `sim` binary, against
//! a [`crate::sim::Sim`] in lock-step (tests, benchmarks) and against ArduPilot.
//!
//! The sequence (flight.md's facts about ArduPilot are in brackets):
//! 1. wait for the vehicle's heartbeat; release the valve; request every stream with
//!    SET_MESSAGE_INTERVAL, again until it arrives [nothing but HEARTBEAT is streamed unasked];
//!    read the parameters it checks (SERVOn_FUNCTION, FLTMODE_CH);
//! 2. preflight: wait for a fresh position estimate at rate [no LOCAL_POSITION_NED before the
//!    EKF is ready], relaying `PreArm:` texts; check the wall distance, battery and paint for the
//!    first path and the way home, the plan inside the wall block, the spray servo free of a
//!    function [DO_SET_SERVO acts only then];
//! 3. the operator confirms (or `--yes`);
//! 4. GUIDED by MAV_CMD_DO_SET_MODE, confirmed in the heartbeat and retried [SET_MODE is not
//!    acked; the RC switch can revert a mode]; arm, relaying the `Arm:` reasons and retrying
//!    while the EKF settles; GUIDED checked again; take off clear of the wall;
//! 5. per path: back off to the transit distance, move along the wall, approach the standoff
//!    at the run-up start, settle, fly the pass with velocity setpoints and the valve timed from
//!    the measured position and speed, brake, back off; then home and LAND [never LOITER or
//!    ALT_HOLD as a pause: holds are GUIDED with zero velocity; every setpoint carries a yaw].
//!
//! Abnormal events are in [`Executive::tick`] and `on_message`: the pilot taking over, stale
//! position or wall distance, link loss, battery and paint, the operator's stop.

use super::control::{Chaser, Gains, Tracker};
use super::disturbance::Disturbance;
use super::line::Line;
use super::safety::{BatteryLimits, Energy, Paint};
use super::source::{Fix, PoseSource, spray_point};
use super::state::{Open, State};
use super::telemetry::Telemetry;
use crate::doc::{Cap, Document};
use crate::mav::dialect::{self, MavCmd, MavMessage, MavResult};
use crate::mav::frame::{Wall3, WallFrame};
use crate::mav::{command_long, copter, gcs_heartbeat};
use serde_json::json;
use std::collections::{BTreeMap, VecDeque};

/// Where a pass lies on its line: arc lengths, m ([`Executive::pass_span`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct PassSpan {
    /// Paint starts.
    s_on: f64,
    /// Paint stops.
    s_off: f64,
    /// The run-up begins (at rest).
    s_begin: f64,
    /// The pass ends (at rest).
    s_stop: f64,
    /// The valve's opening and closing latencies, s.
    lat_on: f64,
    lat_off: f64,
}

/// Valve latency assumed for a path without `spray`, seconds (fly refuses such plans on
/// read; this only keeps the executive total).
const DEFAULT_LATENCY: f64 = 0.15;

/// Bandwidth of the wind observer, rad/s.
const WIND_BANDWIDTH: f64 = 4.0;
/// The wind's push must have stayed under [`Options::max_wind_push`] this long, airborne, before
/// an approach, s: gusts come and go over seconds (the simulator's correlation time is 2 s), so a
/// short lull says little about the next half minute near the wall.
pub const WIND_CALM: f64 = 30.0;
/// Time constant of the lean's smoothing, s.
const LEAN_SMOOTHING: f64 = 1.0;
/// The observer's estimate is trusted after this long in the air, s.
const WIND_OBSERVE: f64 = 3.0;

/// The escape's model of the autopilot answering a closing wall: reaction time, s (its velocity
/// loop first moves 0.08-0.28 s after a step), and the deceleration it then reaches, m/s² (under
/// WPNAV_ACCEL, jerk-limited).
pub const ESCAPE_REACTION: f64 = 0.35;
/// See [`ESCAPE_REACTION`], m/s².
pub const ESCAPE_DECEL: f64 = 1.2;
/// The nozzle's gap to the wall that must remain once stopped, m.
pub const ESCAPE_CLEARANCE: f64 = 0.015;
/// Speed away from the wall while escaping, m/s.
const ESCAPE_SPEED: f64 = 0.8;
/// The nozzle's gap to the wall that a velocity setpoint flown blind must leave, m: every one
/// is limited ([`super::control::blind_limit`]) as if it were the last the autopilot hears (fly
/// killed, the companion computer down), kept for GUID_TIMEOUT.
pub const BLIND_CLEARANCE: f64 = 0.02;
/// Two GUID_TIMEOUTs alike within the float parameter's rounding (5 ms).
fn same_timeout(a: f32, b: f32) -> bool {
    (a - b).abs() < 0.005
}

/// ArduPilot's GUID_TIMEOUT until the vehicle has told its own, s.
const GUID_TIMEOUT_DEFAULT: f64 = 3.0;
/// How long ArduPilot's velocity loop takes to turn the vehicle's speed to a new target, s (63%
/// of a step at 0.63-0.69 s; docs/ardupilot.md).
const VELOCITY_LAG: f64 = 0.65;
/// Acceleration feed-forward away from the wall while still closing on it, m/s² (the autopilot
/// adds it to its velocity loop's output, the quickest lever a companion computer has; 2.5 is
/// ArduPilot's WPNAV_ACCEL default, which caps it).
const ESCAPE_ACCEL: f64 = 2.5;
/// The escape ends this far beyond the standoff, moving away, m.
const ESCAPE_CLEAR: f64 = 0.08;
/// More escapes than this within [`ESCAPE_WINDOW`] and fly flies home and lands (the wind, or a
/// wall distance that keeps reading close, will not let it paint).
const ESCAPES_BEFORE_HOME: usize = 3;
/// See [`ESCAPES_BEFORE_HOME`], s.
const ESCAPE_WINDOW: f64 = 60.0;

/// SET_POSITION_TARGET_LOCAL_NED type mask: position and yaw (flight.md: 2552).
pub const MASK_POSITION_YAW: u16 = 2552;
/// Velocity and yaw (2503).
pub const MASK_VELOCITY_YAW: u16 = crate::mav::typemask::VELOCITY_YAW;
/// Velocity, acceleration feed-forward and yaw (2055).
pub const MASK_VELOCITY_ACCEL_YAW: u16 = crate::mav::typemask::VELOCITY_ACCEL_YAW;

/// The control law while painting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Controller {
    /// fly's: velocity setpoints at constant tangential speed, PID across the path and to the
    /// wall, the valve timed from the measured position and speed.
    Fly,
    /// The baseline: a position setpoint moving along the path at the speed, the valve at the
    /// plan's `spray.on`/`off` as the measured position passes them.
    Waypoint,
}

/// Everything that shapes a flight. Units: metres, seconds, radians.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where the wall frame sits in the autopilot's local frame.
    pub frame: WallFrame,
    /// Spray nozzle offset from the centre of mass, body forward/right/up, m.
    pub nozzle: [f64; 3],
    /// Where the paint lands relative to where the nozzle's axis meets the wall, wall x and y,
    /// m (`score`'s `aim`: the propellers' downwash and the jet's droop put it a few mm low);
    /// fly aims that much the other way.
    pub aim_offset: [f64; 2],
    /// Nozzle to wall while painting, m.
    pub spray_distance: f64,
    /// Centre of mass to wall while moving between paths, m.
    pub transit_distance: f64,
    /// Longest hop from the end of a pass to the next run-up flown at the standoff without
    /// backing off, m (0: always back off; [`super::timing::Profile::hops`]).
    pub hop_distance: f64,
    /// Take-off height above the ground, m.
    pub takeoff_height: f64,
    /// Lowest height above the ground for any flown line, m.
    pub min_height: f64,
    /// Speed between paths, m/s.
    pub travel_speed: f64,
    /// Speed of the last approach to the wall, m/s.
    pub approach_speed: f64,
    /// Servo output of the valve.
    pub spray_servo: u8,
    /// PWM pressing the valve, µs.
    pub pwm_pressed: u16,
    /// PWM releasing it, µs.
    pub pwm_released: u16,
    /// Retries of a path before it is skipped.
    pub retries: u32,
    /// Largest cross-track error at the trigger and while painting, m.
    pub max_cross_track: f64,
    /// Largest wall-distance error at the trigger and while painting, m.
    pub max_distance_error: f64,
    /// Largest speed error at the trigger, a fraction of the speed.
    pub max_speed_error: f64,
    /// A position older than this is stale, s.
    pub stale_after: f64,
    /// A wall distance older than this is stale, s.
    pub wall_stale_after: f64,
    /// Land when the data stays stale this long, s.
    pub stale_land_after: f64,
    /// No message for this long is a lost link, s.
    pub link_timeout: f64,
    /// A link lost longer than this ends the flight (home and land) when it returns, s.
    pub link_land_after: f64,
    /// Wait this long for the position estimate (EKF) and arming, s.
    pub ekf_timeout: f64,
    /// Paint in the can at take-off, g.
    pub paint_g: f64,
    /// Flow of the thin cap, g/s.
    pub flow: f64,
    /// Flow of the wide cap, g/s.
    pub fill_flow: f64,
    /// Battery limits.
    pub battery: BatteryLimits,
    /// The control law.
    pub controller: Controller,
    /// Its gains.
    pub gains: Gains,
    /// Gaps shorter than this are left (painting them would overlap), m.
    pub min_gap: f64,
    /// Skip the operator's confirmation.
    pub yes: bool,
    /// LiDAR latency, s.
    pub lidar_latency: f64,
    /// Use roll and pitch (not only yaw) for where the spray lands.
    pub tilt_compensation: bool,
    /// The strongest push of the wind (its horizontal acceleration, as estimated from the
    /// attitude and velocity) in which `fly` goes near the wall, m/s²: over it paint stops and
    /// the drone backs off to the transit distance; it approaches again after the push has
    /// stayed under it for [`WIND_CALM`] seconds.
    pub max_wind_push: f64,
    /// How long to wait off the wall for the wind to calm before flying home, s.
    pub wind_wait: f64,
    /// GUID_TIMEOUT set for the flight (how long the autopilot flies on along a velocity
    /// setpoint nobody renews: fly dead, the companion computer down), s; 0 leaves the
    /// vehicle's. The vehicle's own value is given back when fly ends.
    pub guided_timeout: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            frame: WallFrame::default(),
            nozzle: crate::rig::Rig::SEED.nozzle,
            aim_offset: [0.0, 0.0],
            spray_distance: crate::footprint::STANDOFF,
            transit_distance: super::timing::TRANSIT_DISTANCE,
            hop_distance: super::timing::HOP_DISTANCE,
            takeoff_height: 1.5,
            min_height: 0.3,
            travel_speed: super::timing::TRAVEL_SPEED,
            approach_speed: super::timing::APPROACH_SPEED,
            spray_servo: 9,
            pwm_pressed: 1900,
            pwm_released: 1100,
            retries: 2,
            max_cross_track: 0.02,
            max_distance_error: 0.04,
            max_speed_error: 0.15,
            stale_after: 0.3,
            wall_stale_after: 0.6,
            stale_land_after: 8.0,
            link_timeout: 1.5,
            link_land_after: 10.0,
            ekf_timeout: 120.0,
            paint_g: 300.0,
            flow: 1.0,
            fill_flow: 2.0,
            battery: BatteryLimits::default(),
            controller: Controller::Fly,
            gains: Gains::default(),
            min_gap: 0.01,
            yes: false,
            lidar_latency: 0.05,
            tilt_compensation: true,
            max_wind_push: 1.5,
            wind_wait: 120.0,
            guided_timeout: 0.5,
        }
    }
}

impl Options {
    /// Centre of mass to wall while painting, m.
    pub fn standoff(&self) -> f64 {
        self.nozzle[0] + self.spray_distance
    }

    /// Centre of mass to wall between paths, m: `--transit-distance`, at least 0.2 m beyond the
    /// standoff.
    pub fn transit(&self) -> f64 {
        self.profile().transit()
    }

    /// Whether a centre of mass `d` metres from the wall is at the painting standoff (a pass
    /// just ended there, not backed off).
    pub fn at_wall(&self, d: f64) -> bool {
        d < self.standoff() + 0.1
    }

    /// What these options make of a flight's time ([`super::timing`]).
    pub fn profile(&self) -> super::timing::Profile {
        super::timing::Profile {
            standoff: self.standoff(),
            transit_distance: self.transit_distance,
            travel_speed: self.travel_speed,
            approach_speed: self.approach_speed,
            hop_distance: self.hop_distance,
            accel: self.gains.accel,
            tau: self.gains.tau,
        }
    }
}

/// How loud a message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Progress.
    Info,
    /// Something fly does on its own account (spoken).
    Action,
    /// Something wrong (spoken).
    Warning,
}

/// What the executive asks the runner to do.
#[derive(Debug, Clone)]
pub enum Effect {
    /// Send a message to the vehicle.
    Send(MavMessage),
    /// Tell the crew (stderr with a timestamp; spoken for actions and warnings).
    Say(Level, String),
    /// Write the state file now.
    SaveState,
    /// A flight-log record on a topic.
    Log(&'static str, serde_json::Value),
    /// Ask the operator to confirm the flight described.
    Confirm(String),
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Done as asked (every path painted or skipped and recorded, or the operator ended it and
    /// the drone landed): exit 0.
    Finished(String),
    /// Could not go on (takeover, failsafe, battery, paint, a refusal): exit 1.
    Aborted(String),
}

/// The vehicle's GUID_TIMEOUT as fly sets it for the flight and gives it back at the end.
#[derive(Debug, Clone, Copy, Default)]
struct GuidTimeout {
    /// The vehicle's own value, as first reported.
    original: Option<f32>,
    /// When it was last asked for (PARAM_REQUEST_READ), s.
    asked: Option<f64>,
    /// How many times it was asked for.
    asks: u32,
    /// When the last PARAM_SET went out, s.
    sent: Option<f64>,
    /// How many PARAM_SETs went out.
    tries: u32,
    /// Settled: taken, given up on, or not to be set.
    done: bool,
    /// When the last PARAM_SET giving the vehicle its own value back went out, s.
    restored: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    WaitHeartbeat,
    Setup { since: f64 },
    Preflight { since: f64, said: f64 },
    Confirm,
    Guided { sent: f64, tries: u32, then_arm: bool },
    Arm { sent: f64, tries: u32, since: f64 },
    Takeoff { sent: f64, tries: u32, since: f64 },
    Fly,
    Landing { sent: f64, tries: u32 },
    Done,
}

#[derive(Debug, Clone)]
enum Leg {
    Move {
        to: Wall3,
        speed: f64,
        start: Option<(Wall3, f64)>,
        tol: f64,
    },
    Settle {
        at: Wall3,
        since: Option<f64>,
        still: Option<f64>,
    },
    Pass(Box<Pass>),
    Brake {
        since: Option<f64>,
    },
    /// Away from the wall at once (velocity and acceleration feed-forward), the valve closed:
    /// the drone is closing on the wall faster than its standoff allows.
    Escape {
        since: Option<f64>,
    },
    Land,
}

#[derive(Debug, Clone)]
struct Pass {
    path: usize,
    /// What was left to paint of the path when the pass was routed, m.
    left: f64,
    from: f64,
    to: f64,
    speed: f64,
    s_on: f64,
    s_off: f64,
    lat_on: f64,
    lat_off: f64,
    tracker: Tracker,
    chaser: Option<Chaser>,
    started: bool,
    opened: bool,
    closing: bool,
    over: u32,
    last_progress_save: f64,
}

#[derive(Debug, Clone, Copy)]
struct Mark {
    at: f64,
    path: usize,
    end: bool,
    s_hint: f64,
    planned: Option<f64>,
    /// The end of a burst the link lost: the drone flew on out of fly's sight along its last
    /// velocity setpoint. (Arc length on the line when the link was lost, vehicle time the link
    /// came back: the position used must be newer.)
    unseen: Option<(f64, f64)>,
    /// When the valve command this mark times went out first (vehicle s): if the vehicle shows
    /// that a later copy is the one that arrived, the mark moves with it.
    cmd: f64,
}

impl Mark {
    /// A start of paint at `at` on `path` near `s_hint`, timed from the command first sent at
    /// `cmd` (struct update for an end, a planned point or an unseen end).
    fn start(at: f64, path: usize, s_hint: f64, cmd: f64) -> Mark {
        Mark {
            at,
            path,
            end: false,
            s_hint,
            planned: None,
            unseen: None,
            cmd,
        }
    }
}

/// The valve command in force (open or close): when each copy went out and when the vehicle
/// first showed it had it (an accepted COMMAND_ACK, or SERVO_OUTPUT_RAW at its PWM).
#[derive(Debug, Clone, Default)]
struct ValveCmd {
    open: bool,
    sends: Vec<f64>,
    shown: Option<f64>,
}

impl ValveCmd {
    /// The copy that arrived: the last one sent a round trip (`rtt`, s, the link's shortest
    /// seen) before the vehicle's answer showed it. Copies go out at least [`VALVE_RESEND`] and
    /// 1.5 round trips apart, over three SERVO_OUTPUT_RAW periods: the answer to the first that
    /// arrived is back before the next goes out.
    fn effective(&self, rtt: f64) -> Option<f64> {
        let shown = self.shown?;
        let first = *self.sends.first()?;
        Some(
            self.sends
                .iter()
                .copied()
                .rfind(|&t| t <= shown - 0.8 * rtt + 1e-9)
                .unwrap_or(first),
        )
    }
}

/// A valve command the vehicle has not shown this long after its last copy is sent again,
/// vehicle s (ArduPilot acks DO_SET_SERVO at once; SERVO_OUTPUT_RAW comes at 20 Hz); on a slower
/// link, 1.5 of its round trips and a SERVO_OUTPUT_RAW period.
const VALVE_RESEND: f64 = 0.15;

/// Copies of one valve command sent on that rule (then every 0.5 s while the servo output
/// shows otherwise).
const VALVE_COPIES: usize = 6;

/// How long the end of paint waits for the vehicle to show the close, vehicle s (then it is
/// recorded from the first copy, the stretch after it marked suspect, with a warning).
const VALVE_SETTLE: f64 = 3.0;

/// What fly says of a burst `from..to` (m) whose opening the vehicle never showed.
fn unshown_opening(from: f64, to: f64) -> String {
    format!(
        "the vehicle never showed the valve opening (no ack, the servo output not seen pressed): {from:.3}..{to:.3} m is painted again, marked suspect"
    )
}

/// A measured start or end of paint this close to the planned one is taken as planned: the
/// measurement (position noise, valve jitter) is not better than that.
const SNAP: f64 = 0.03;

/// The oldest position the valve is timed from (vehicle seconds).
const FRESH_FOR_VALVE: f64 = 0.06;
/// A pass run to its end must leave this much less of its path to paint, or it counts as a
/// retry (its paint went unrecorded), m.
const MIN_PROGRESS: f64 = 0.005;

#[derive(Debug, Clone, Copy)]
struct Hold {
    since: f64,
    fresh_since: Option<f64>,
}

#[derive(Debug, Clone, Copy)]
struct LinkLost {
    since: f64,
    burst: Option<(usize, f64)>,
}

/// The mission executive.
pub struct Executive {
    /// The options.
    pub opts: Options,
    /// The plan.
    pub doc: Document,
    /// The state (painted intervals), saved by the runner on [`Effect::SaveState`].
    pub state: State,
    /// What the vehicle said.
    pub tel: Telemetry,
    /// How the run ended, once it has.
    pub outcome: Option<Outcome>,
    src: Box<dyn PoseSource>,
    picked: Vec<usize>,
    lines: BTreeMap<usize, Line>,
    wind: Disturbance,
    /// Last time the wind's push was over the limit.
    wind_high_at: f64,
    /// First time the wind was observed in the air.
    wind_since: Option<f64>,
    /// The thrust's horizontal acceleration, smoothed over [`LEAN_SMOOTHING`], m/s².
    lean: f64,
    /// The fix time of the last lean.
    lean_t: f64,
    /// The fix time of the last `/fly/wind` record.
    wind_logged: f64,
    /// Waiting off the wall for the wind to calm: since when, holding where.
    wind_hold: Option<(f64, Wall3)>,
    /// When fly escaped from a closing wall, s (the last minute's).
    escapes: VecDeque<f64>,
    /// Setting GUID_TIMEOUT to `--guided-timeout` for the flight.
    guid: GuidTimeout,
    queue: VecDeque<usize>,
    route: VecDeque<Leg>,
    phase: Phase,
    effects: Vec<Effect>,
    vehicle: Option<u8>,
    next_hb: f64,
    streams: Vec<(u32, f32, f64, u32)>,
    expected_mode: Option<u32>,
    mode_sent: f64,
    rc_ref: Option<u16>,
    airborne_resume: bool,
    home: Option<Wall3>,
    ground_y: f64,
    valve_open: bool,
    valve_sent: f64,
    valve_now: ValveCmd,
    /// The link's shortest round trip seen for a valve command shown at its first copy, s.
    valve_rtt: f64,
    /// When the DO_SET_SERVO copies not acked yet went out (acks come back in order; one not
    /// back in 2 s is taken as lost): an ack is the command in force's only when its copy is.
    valve_unacked: std::collections::VecDeque<f64>,
    valve_due: Option<(f64, bool)>,
    valve_path: Option<(usize, f64)>,
    valve_opened_at: Option<f64>,
    marks: Vec<Mark>,
    hold: Option<Hold>,
    lost: Option<LinkLost>,
    stops: u32,
    energy: Energy,
    paint: Paint,
    warned: BTreeMap<&'static str, f64>,
    last_tick: f64,
    texts_seen: Vec<String>,
    failsafe_text: Option<(f64, String)>,
    under_floor_since: Option<f64>,
    trail: VecDeque<Fix>,
    healthy_at: Option<f64>,
    recover_pending: bool,
    ending: Option<String>,
    abort_after_land: bool,
    started: Option<f64>,
    closing_at: Option<f64>,
    /// Per path whose last pass ran to its end: what was left to paint when it was routed (m)
    /// and the path's retries at its end ([`Executive::unrecorded_pass`]).
    last_pass: BTreeMap<usize, (f64, u32)>,
}

fn sub(a: Wall3, b: Wall3) -> Wall3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: Wall3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// The streams fly asks for: message id and interval, µs.
const STREAMS: [(u32, f32); 11] = [
    (32, 20_000.0),   // LOCAL_POSITION_NED 50 Hz
    (30, 20_000.0),   // ATTITUDE 50 Hz
    (132, 100_000.0), // DISTANCE_SENSOR 10 Hz
    (1, 100_000.0),   // SYS_STATUS 10 Hz (position health: a dropout is seen fast)
    (147, 500_000.0), // BATTERY_STATUS 2 Hz
    (65, 200_000.0),  // RC_CHANNELS 5 Hz
    (36, 50_000.0),   // SERVO_OUTPUT_RAW 20 Hz (times the valve commands: VALVE_RESEND)
    (245, 500_000.0), // EXTENDED_SYS_STATE 2 Hz
    (193, 100_000.0), // EKF_STATUS_REPORT 10 Hz
    (2, 1_000_000.0), // SYSTEM_TIME 1 Hz
    (253, 0.0),       // STATUSTEXT: default (on)
];

impl Executive {
    /// An executive for the paths `picked` of `doc`, resuming `state`.
    pub fn new(
        opts: Options,
        doc: Document,
        picked: Vec<usize>,
        state: State,
        src: Box<dyn PoseSource>,
    ) -> Executive {
        let lines = picked.iter().map(|&i| (i, Line::of(&doc.paths[i]))).collect();
        let paint = Paint {
            grams: opts.paint_g,
            used: 0.0,
        };
        let energy = Energy::new(opts.battery);
        let queue = picked.iter().copied().collect();
        Executive {
            src,
            picked,
            lines,
            queue,
            route: VecDeque::new(),
            wind: Disturbance::new(WIND_BANDWIDTH),
            wind_high_at: f64::NEG_INFINITY,
            wind_since: None,
            lean: 0.0,
            lean_t: 0.0,
            wind_logged: f64::NEG_INFINITY,
            wind_hold: None,
            escapes: VecDeque::new(),
            guid: GuidTimeout::default(),
            phase: Phase::WaitHeartbeat,
            effects: Vec::new(),
            vehicle: None,
            next_hb: 0.0,
            streams: STREAMS
                .iter()
                .map(|&(id, iv)| (id, iv, f64::NEG_INFINITY, 0))
                .collect(),
            expected_mode: None,
            mode_sent: f64::NEG_INFINITY,
            rc_ref: None,
            airborne_resume: false,
            home: None,
            ground_y: 0.0,
            valve_open: false,
            valve_sent: f64::NEG_INFINITY,
            valve_now: ValveCmd::default(),
            valve_rtt: 0.0,
            valve_unacked: std::collections::VecDeque::new(),
            valve_due: None,
            valve_path: None,
            valve_opened_at: None,
            marks: Vec::new(),
            hold: None,
            lost: None,
            stops: 0,
            energy,
            paint,
            warned: BTreeMap::new(),
            last_tick: f64::NEG_INFINITY,
            texts_seen: Vec::new(),
            failsafe_text: None,
            under_floor_since: None,
            trail: VecDeque::new(),
            healthy_at: None,
            recover_pending: false,
            ending: None,
            abort_after_land: false,
            started: None,
            closing_at: None,
            last_pass: BTreeMap::new(),
            opts,
            doc,
            state,
            tel: Telemetry::default(),
            outcome: None,
        }
    }

    /// The pose source flown on.
    pub fn source(&self) -> &dyn PoseSource {
        self.src.as_ref()
    }

    /// Takes the effects asked for since the last call.
    pub fn take_effects(&mut self) -> Vec<Effect> {
        std::mem::take(&mut self.effects)
    }

    /// What the executive is doing, in a few words (its phase and the leg flown): for tests'
    /// and logs' messages.
    pub fn doing(&self) -> String {
        let leg = match self.route.front() {
            Some(Leg::Move { .. }) => "move",
            Some(Leg::Settle { .. }) => "settle",
            Some(Leg::Pass(p)) if self.valve_open => return format!("painting path {}", p.path),
            Some(Leg::Pass(p)) => return format!("passing path {} (valve shut)", p.path),
            Some(Leg::Brake { .. }) => "brake",
            Some(Leg::Escape { .. }) => "escape",
            Some(Leg::Land) => "land",
            None => "no leg",
        };
        format!("{:?}, {leg}", self.phase)
    }

    /// The next vehicle time at which the executive must be ticked (a valve command due).
    pub fn next_deadline(&self) -> Option<f64> {
        self.valve_due.map(|v| v.0)
    }

    /// Grams of paint sprayed this flight.
    pub fn paint_used(&self) -> f64 {
        self.paint.used
    }

    fn say(&mut self, level: Level, text: impl Into<String>) {
        let text = text.into();
        self.effects.push(Effect::Log(
            "/fly/events",
            json!({"level": match level { Level::Info => "info", Level::Action => "action", Level::Warning => "warning" }, "text": text}),
        ));
        self.effects.push(Effect::Say(level, text));
    }

    fn send(&mut self, m: MavMessage) {
        self.effects.push(Effect::Send(m));
    }

    fn command(&mut self, cmd: MavCmd, p: [f32; 7]) {
        let mut m = command_long(cmd, p);
        if let (MavMessage::COMMAND_LONG(c), Some(v)) = (&mut m, self.vehicle) {
            c.target_system = v;
        }
        self.send(m);
    }

    fn save(&mut self) {
        self.effects.push(Effect::SaveState);
        let paths: serde_json::Value = serde_json::to_value(&self.state.paths).unwrap_or_default();
        self.effects
            .push(Effect::Log("/fly/state", json!({"paths": paths})));
    }

    fn finish(&mut self, o: Outcome) {
        if self.outcome.is_none() {
            let now = self.last_tick;
            self.restore_guided_timeout(now);
            let text = match &o {
                Outcome::Finished(s) | Outcome::Aborted(s) => s.clone(),
            };
            self.effects
                .push(Effect::Log("/fly/events", json!({"level": "end", "text": text})));
            self.outcome = Some(o);
            self.phase = Phase::Done;
        }
    }

    fn set_mode(&mut self, now: f64, mode: u32) {
        self.expected_mode = Some(mode);
        self.mode_sent = now;
        self.command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }

    // ---------------------------------------------------------------------------------------
    // The valve.

    fn valve_cmd(&mut self, now: f64, open: bool) {
        let pwm = if open {
            self.opts.pwm_pressed
        } else {
            self.opts.pwm_released
        };
        if open != self.valve_now.open || self.valve_now.sends.is_empty() {
            self.valve_now = ValveCmd {
                open,
                sends: vec![now],
                shown: None,
            };
        } else if self.valve_now.sends.len() < 64 {
            self.valve_now.sends.push(now);
        }
        if self.valve_unacked.len() >= 64 {
            self.valve_unacked.pop_front();
        }
        self.valve_unacked.push_back(now);
        self.valve_open = open;
        self.valve_sent = now;
        self.command(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [
                f32::from(self.opts.spray_servo),
                f32::from(pwm),
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        );
        self.effects.push(Effect::Log(
            "/fly/valve",
            json!({"command": if open { "open" } else { "close" }, "pwm": pwm, "path": self.valve_path.map(|v| v.0)}),
        ));
    }

    /// Closes the valve now (cancelling a scheduled command) and records where paint stopped
    /// once the close latency has passed.
    /// The valve's opening latency for `path`, seconds (the plan's `spray.latency`).
    fn open_latency(&self, path: usize) -> f64 {
        self.doc.paths[path]
            .spray
            .as_ref()
            .map_or(DEFAULT_LATENCY, |s| s.latency)
    }

    /// The valve's closing latency for `path`, seconds (`spray.close_latency`).
    fn close_latency(&self, path: usize) -> f64 {
        self.doc.paths[path]
            .spray
            .as_ref()
            .map_or(DEFAULT_LATENCY, |s| s.close_latency())
    }

    fn close_now(&mut self, now: f64) {
        self.close_planned(now, None);
    }

    fn close_planned(&mut self, now: f64, planned: Option<f64>) {
        self.valve_due = None;
        let was_open = self.valve_open;
        self.valve_cmd(now, false);
        if was_open && let Some((path, s_hint)) = self.valve_path.take() {
            let lat = self.close_latency(path);
            self.marks.push(Mark {
                end: true,
                planned,
                ..Mark::start(now + lat, path, s_hint, now)
            });
            self.count_paint(now + lat);
        }
    }

    fn count_paint(&mut self, until: f64) {
        if let Some(t0) = self.valve_opened_at.take()
            && let Some(&(path, _)) =
                self.valve_path
                    .as_ref()
                    .or(self.marks.last().map(|m| (m.path, 0.0)).as_ref())
        {
            let flow = match self.doc.paths[path].cap {
                Cap::Thin => self.opts.flow,
                Cap::Wide => self.opts.fill_flow,
            };
            self.paint.used += flow * (until - t0).max(0.0);
            self.effects.push(Effect::Log(
                "/fly/paint",
                json!({"used_g": self.paint.used, "left_g": self.paint.left()}),
            ));
        }
    }

    /// Keeps the last seconds of position fixes and when the autopilot last called its position
    /// healthy, for [`Executive::trusted_position`].
    fn note_position(&mut self) {
        if let Some(f) = self.src.position()
            && self.trail.back().is_none_or(|b| f.t > b.t)
        {
            self.trail.push_back(f);
            while self.trail.front().is_some_and(|b| f.t - b.t > 3.0) {
                self.trail.pop_front();
            }
        }
        if self.position_unhealthy().is_none() {
            self.healthy_at = self.tel.latest_stamp.or(self.trail.back().map(|f| f.t));
        }
    }

    /// Why the autopilot says its position is not to be trusted now (SYS_STATUS, EKF report).
    fn position_unhealthy(&self) -> Option<&'static str> {
        let now = self.tel.latest_stamp.unwrap_or(f64::NEG_INFINITY);
        if self.tel.health.is_some_and(|h| h.1.0 && now - h.0 < 1.0) {
            return Some("position sensor unhealthy (SYS_STATUS)");
        }
        if self.tel.ekf_ok.is_some_and(|e| !e.1 && now - e.0 < 2.0) {
            return Some("EKF position not usable (EKF_STATUS_REPORT)");
        }
        None
    }

    /// The position of the centre of mass at vehicle time `t` as the paint records use it
    /// (where paint started and stopped, how far it has come): the velocity integrated along the
    /// last fixes, placed by the mean of the fixes of the quarter second up to `t` (each carried
    /// by that integral), so a record rests on a dozen fixes instead of one noisy sample, and on
    /// no fix taken while the autopilot calls its position unhealthy (dead reckoning through a
    /// positioning dropout drifts with a bias its velocity does not show; over the fraction of
    /// a second that matters, the valve closing after the dropout was seen, the velocity holds).
    fn trusted_position(&self, t: f64) -> Option<Wall3> {
        let fix = self.src.position()?;
        let trail = &self.trail;
        if trail.len() < 2 || trail.back().is_some_and(|b| b.t != fix.t) {
            return Some(fix.at(t));
        }
        // The velocity's integral along the trail (trapezoids), from its first fix.
        let mut integral = Vec::with_capacity(trail.len());
        let mut acc = [0.0; 3];
        integral.push(acc);
        for (a, b) in trail.iter().zip(trail.iter().skip(1)) {
            let dt = b.t - a.t;
            for (k, x) in acc.iter_mut().enumerate() {
                *x += 0.5 * (a.vel[k] + b.vel[k]) * dt;
            }
            integral.push(acc);
        }
        let integral_at = |t: f64| -> Wall3 {
            match trail.iter().position(|f| f.t > t) {
                Some(0) => integral[0],
                Some(i) => {
                    let (a, b) = (&trail[i - 1], &trail[i]);
                    let w = (t - a.t) / (b.t - a.t).max(1e-9);
                    std::array::from_fn(|k| integral[i - 1][k] + w * (integral[i][k] - integral[i - 1][k]))
                }
                None => {
                    let last = trail.len() - 1;
                    let dt = (t - trail[last].t).clamp(0.0, 0.2);
                    std::array::from_fn(|k| integral[last][k] + trail[last].vel[k] * dt)
                }
            }
        };
        let cutoff = match (self.position_unhealthy(), self.healthy_at) {
            (Some(_), Some(h)) => h,
            _ => f64::INFINITY,
        };
        let t_ref = t.min(cutoff).min(fix.t);
        let mut sum = [0.0; 3];
        let mut n = 0.0;
        for (f, i) in trail.iter().zip(&integral) {
            if f.t <= t_ref && f.t >= t_ref - 0.5 {
                for k in 0..3 {
                    sum[k] += f.pos[k] - i[k];
                }
                n += 1.0;
            }
        }
        if n == 0.0 {
            return Some(fix.at(t));
        }
        let d = integral_at(t);
        Some(std::array::from_fn(|k| sum[k] / n + d[k]))
    }

    /// The spray point's arc length along `path`'s `points` now, near `s_hint`.
    fn painted_u(&self, now: f64, path: usize, s_hint: f64) -> Option<(f64, f64, f64)> {
        self.painted_u_within(now, path, s_hint, 0.6)
    }

    /// As [`Executive::painted_u`], searching `window` metres of arc either side of the hint.
    fn painted_u_within(&self, now: f64, path: usize, s_hint: f64, window: f64) -> Option<(f64, f64, f64)> {
        let pos = self.trusted_position(now)?;
        let att = self.attitude();
        let p = self.paint_point(pos, att)?;
        let line = self.lines.get(&path)?;
        let pr = line.project(p, s_hint, window);
        let u = (pr.s - line.paint_start).clamp(0.0, line.painted_len());
        Some((u, pr.s, pr.lateral))
    }

    /// Where the paint lands for the drone at `pos` and `att`: where the nozzle's axis meets
    /// the wall, plus [`Options::aim_offset`].
    fn paint_point(&self, pos: Wall3, att: [f64; 3]) -> Option<[f64; 2]> {
        let p = spray_point(&self.opts.frame, pos, att, self.opts.nozzle)?;
        Some([p[0] + self.opts.aim_offset[0], p[1] + self.opts.aim_offset[1]])
    }

    fn attitude(&self) -> [f64; 3] {
        let a = self
            .tel
            .attitude
            .map_or([0.0, 0.0, self.opts.frame.facing_yaw()], |a| a.1);
        if self.opts.tilt_compensation {
            a
        } else {
            [0.0, 0.0, a[2]]
        }
    }

    fn resolve_marks(&mut self, now: f64) {
        // A burst's end after a lost link waits for a position taken after the link came back.
        let fresh_after = |m: &Mark| {
            m.unseen
                .is_none_or(|(_, back)| self.src.position().is_some_and(|f| f.t > back))
        };
        // A record rests on a position measured after the moment it records (or, with none
        // for half a second, the latest carried forward).
        let measured = |m: &Mark| now - m.at > 0.5 || self.src.position().is_some_and(|f| f.t >= m.at);
        // The end of paint waits (up to VALVE_SETTLE) for the vehicle to show the close, whose
        // copy that arrived times it.
        let c = &self.valve_now;
        let settled = |m: &Mark| {
            !m.end
                || m.unseen.is_some()
                || c.sends.first() != Some(&m.cmd)
                || c.shown.is_some()
                || now - m.cmd > VALVE_SETTLE
        };
        let ready = |m: &Mark| m.at <= now && fresh_after(m) && measured(m) && settled(m);
        let unshown = |m: &Mark| m.end && c.sends.first() == Some(&m.cmd) && c.shown.is_none();
        let due: Vec<(Mark, bool)> = self
            .marks
            .iter()
            .copied()
            .filter(|m| ready(m))
            .map(|m| (m, unshown(&m)))
            .collect();
        self.marks.retain(|m| !ready(m));
        for (m, unshown) in due {
            if m.unseen.is_some() {
                self.resolve_unseen(m.at.min(now), m.path);
                continue;
            }
            // Where the spray point was when the valve's latency had passed.
            let u = self
                .painted_u(m.at.min(now), m.path, m.s_hint)
                .map(|u| match m.planned {
                    Some(p) if (u.0 - p).abs() < SNAP => p,
                    _ => u.0,
                });
            let st = self.state.path_mut(&self.doc, m.path);
            if m.end {
                if let Some(open) = st.open.take() {
                    let end = u.unwrap_or(open.progress).max(open.from);
                    let id = st.id.clone();
                    if open.confirmed {
                        st.painted.add(open.from, end);
                    } else {
                        st.suspect.push([open.from, end]);
                    }
                    self.effects.push(Effect::Log(
                        "/fly/valve",
                        json!({"event": "paint stopped", "path": m.path, "id": id, "from": open.from, "to": end, "confirmed": open.confirmed}),
                    ));
                    if !open.confirmed {
                        self.say(
                            Level::Warning,
                            format!("path {id}: {}", unshown_opening(open.from, end)),
                        );
                    }
                    if unshown {
                        // The close not shown in VALVE_SETTLE: the paint may have run on as far
                        // as the drone flew since.
                        let p = &self.doc.paths[m.path];
                        let on = (end + p.speed.unwrap_or(0.5) * VALVE_SETTLE).min(p.length());
                        self.state.path_mut(&self.doc, m.path).suspect.push([end, on]);
                        self.say(
                            Level::Warning,
                            format!(
                                "path {id}: the vehicle has not shown the valve closed {VALVE_SETTLE:.0} s after the command: paint may have run on past {end:.3} m ({end:.3}..{on:.3} m marked suspect)"
                            ),
                        );
                    }
                }
            } else if let (Some(open), Some(u)) = (st.open.as_mut(), u) {
                open.from = u;
                open.progress = u;
                let id = st.id.clone();
                self.effects.push(Effect::Log(
                    "/fly/valve",
                    json!({"event": "paint started", "path": m.path, "id": id, "at": u}),
                ));
            }
            self.save();
        }
    }

    /// Records the end of a burst whose valve closed while the link was down.
    fn resolve_unseen(&mut self, at: f64, path: usize) {
        let Some(open) = self.state.path_mut(&self.doc, path).open else {
            return;
        };
        let (from, to, how) = self.record_unseen(at, path, open);
        let id = self.doc.paths[path].id.clone();
        self.effects.push(Effect::Log(
            "/fly/valve",
            json!({"event": "paint stopped", "path": path, "id": id, "from": from, "to": to, "unseen": true}),
        ));
        self.say(
            Level::Warning,
            format!(
                "path {id}: paint went on while the link was down; painted {from:.3}..{to:.3} m recorded{how}"
            ),
        );
        self.save();
    }

    fn valve_watch(&mut self, now: f64) {
        if let Some((at, open)) = self.valve_due
            && now >= at - 1e-6
        {
            self.valve_due = None;
            if open {
                self.valve_cmd(now, true);
                self.valve_opened_at = Some(
                    now + self
                        .valve_path
                        .map_or(DEFAULT_LATENCY, |(p, _)| self.open_latency(p)),
                );
                if let Some((path, s_hint)) = self.valve_path {
                    let lat = self.open_latency(path);
                    let from = self.current_pass().map_or(0.0, |p| p.from);
                    self.state.path_mut(&self.doc, path).open = Some(Open {
                        from,
                        progress: from,
                        confirmed: false,
                    });
                    self.marks.push(Mark {
                        planned: Some(from),
                        ..Mark::start(now + lat, path, s_hint, now)
                    });
                    self.save();
                }
            } else {
                let planned = self.closing_at.take();
                self.close_planned(now, planned);
            }
        }
        // The servo output at the command's PWM since its first copy went out shows it.
        let want = if self.valve_open {
            self.opts.pwm_pressed
        } else {
            self.opts.pwm_released
        };
        let servo = usize::from(self.opts.spray_servo).saturating_sub(1);
        let output = move |s: &(f64, [u16; 16])| s.1.get(servo).copied().unwrap_or(0);
        if let Some(s) = self.tel.servo
            && self.valve_now.sends.first().is_some_and(|&t| s.0 >= t)
            && output(&s) == want
        {
            self.valve_shown(s.0, "servo output");
        }
        // A command not shown yet goes again (UDP may drop it); the copy that arrived times it.
        let c = &self.valve_now;
        let resend = VALVE_RESEND.max(1.5 * self.valve_rtt + 0.05);
        let unshown = c.shown.is_none()
            && c.sends.len() < VALVE_COPIES
            && c.sends.last().is_some_and(|&t| now - t >= resend);
        // Whatever changed it since, an output shown otherwise half a second on goes again.
        let otherwise = self
            .tel
            .servo
            .filter(|s| s.0 > self.valve_sent + 0.3)
            .is_some_and(|s| output(&s) != want)
            && now - self.valve_sent > 0.5;
        if (unshown || otherwise) && self.vehicle.is_some() && self.lost.is_none() {
            let open = self.valve_open;
            self.valve_cmd(now, open);
        }
        // While paint flows, note how far it has come (for a resume after a hard stop).
        if let Some((path, s_hint)) = self.valve_path
            && self.valve_opened_at.is_none_or(|t| now >= t)
            && let Some((u, s, _)) = self.painted_u(now, path, s_hint)
        {
            self.valve_path = Some((path, s));
            if let Some(open) = self.state.path_mut(&self.doc, path).open.as_mut()
                && u > open.progress
            {
                open.progress = u;
            }
        }
    }

    // ---------------------------------------------------------------------------------------
    // Messages.

    /// Takes one message from the vehicle at vehicle time `now`.
    pub fn on_message(&mut self, now: f64, header: &mavlink::MavHeader, msg: &MavMessage) {
        if let MavMessage::HEARTBEAT(h) = msg
            && self.vehicle.is_none()
            && h.autopilot != dialect::MavAutopilot::MAV_AUTOPILOT_INVALID
        {
            self.vehicle = Some(header.system_id as u8);
        }
        if self.vehicle.is_none_or(|v| u32::from(v) != header.system_id) {
            return;
        }
        self.tel.update(now, msg);
        self.src.on_message(now, msg, &self.tel);
        self.note_position();
        if let Some(lost) = self.lost.take() {
            self.link_back(now, lost);
        }
        match msg {
            MavMessage::HEARTBEAT(_) => self.check_mode(now),
            MavMessage::RC_CHANNELS(_) => self.check_rc(now),
            MavMessage::STATUSTEXT(_) => {
                while let Some((_, sev, text)) = self.tel.texts.pop_front() {
                    self.effects.push(Effect::Log(
                        "/fly/statustext",
                        json!({"severity": format!("{sev:?}"), "text": text}),
                    ));
                    let failsafe = text.contains("ailsafe") || text.starts_with("Battery");
                    if failsafe {
                        self.failsafe_text = Some((now, text.clone()));
                    }
                    if text.starts_with("PreArm:")
                        || text.starts_with("Arm:")
                        || failsafe
                        || text.starts_with("Crash")
                        || text.contains("EKF")
                    {
                        if !self.texts_seen.contains(&text) || !text.starts_with("PreArm:") {
                            self.say(Level::Info, format!("autopilot: {text}"));
                        }
                        if self.texts_seen.len() < 100 {
                            self.texts_seen.push(text);
                        }
                    }
                }
            }
            MavMessage::COMMAND_ACK(a)
                if a.command == MavCmd::MAV_CMD_DO_SET_SERVO
                    && !matches!(
                        a.result,
                        MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
                    ) =>
            {
                let why = format!(
                    "the autopilot refused the valve command on servo output {} ({:?}): set SERVO{}_FUNCTION to 0 and check --spray-servo",
                    self.opts.spray_servo, a.result, self.opts.spray_servo
                );
                self.valve_fault(now, why);
            }
            // DO_SET_SERVO's ack does not say which command it answers: acks come back in the
            // order of the copies, so it is the command in force's when the oldest copy still
            // unanswered is one of its own (an earlier command's copy not answered in 2 s is
            // taken as lost).
            MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_SET_SERVO => {
                while self.valve_unacked.front().is_some_and(|&t| now - t > 2.0) {
                    self.valve_unacked.pop_front();
                }
                let answers = self.valve_unacked.pop_front();
                if answers.is_some_and(|t| self.valve_now.sends.first().is_some_and(|&f| t >= f)) {
                    self.valve_shown(now, "ack");
                }
            }
            _ => {}
        }
    }

    /// The vehicle has shown, at `t`, that it has the valve command in force (`how`: its ack,
    /// the servo output). When the copy that arrived is a later one than the first, the marks
    /// timed from the first move with it: paint began (or stopped) that much later.
    fn valve_shown(&mut self, t: f64, how: &str) {
        if self.valve_now.shown.is_some() || self.valve_now.sends.is_empty() {
            return;
        }
        self.valve_now.shown = Some(t);
        let first = self.valve_now.sends[0];
        if self.valve_now.sends.len() == 1 {
            let rtt = t - first;
            self.valve_rtt = if self.valve_rtt > 0.0 {
                self.valve_rtt.min(rtt)
            } else {
                rtt
            };
        }
        let eff = self.valve_now.effective(self.valve_rtt).unwrap_or(first);
        let late = eff - first;
        self.effects.push(Effect::Log(
            "/fly/valve",
            json!({"event": "shown", "open": self.valve_now.open, "by": how,
                   "after_s": t - first, "copies": self.valve_now.sends.len(), "late_s": late}),
        ));
        if late > 1e-9 {
            for m in self
                .marks
                .iter_mut()
                .filter(|m| m.cmd == first && m.unseen.is_none())
            {
                m.at += late;
            }
            if self.valve_now.open {
                self.valve_opened_at = self.valve_opened_at.map(|o| o + late);
                // A start already recorded from the first copy is recorded again from this one.
                if let Some((path, s_hint)) = self.valve_path
                    && !self.marks.iter().any(|m| m.cmd == first && !m.end)
                {
                    let lat = self.open_latency(path);
                    self.marks.push(Mark::start(eff + lat, path, s_hint, first));
                }
            }
        }
        if self.valve_now.open {
            self.valve_confirmed(t, how);
        }
    }

    /// The autopilot has shown that the open valve command arrived (`how`: its ack, the servo
    /// output): the burst's paint is real.
    fn valve_confirmed(&mut self, now: f64, how: &str) {
        let Some((path, _)) = self.valve_path else {
            return;
        };
        let st = self.state.path_mut(&self.doc, path);
        if let Some(open) = st.open.as_mut().filter(|o| !o.confirmed) {
            open.confirmed = true;
            self.effects.push(Effect::Log(
                "/fly/valve",
                json!({"event": "open confirmed", "path": path, "by": how, "after_s": now - self.valve_sent}),
            ));
            self.save();
        }
    }

    fn valve_fault(&mut self, now: f64, why: String) {
        if self.ending.is_some() {
            return;
        }
        self.say(Level::Warning, why.clone());
        if self.in_air() {
            self.close_now(now);
            self.abort_after_land = true;
            self.go_home(now, why);
        } else {
            self.finish(Outcome::Aborted(why));
        }
    }

    fn commanding(&self) -> bool {
        matches!(
            self.phase,
            Phase::Arm { .. } | Phase::Takeoff { .. } | Phase::Fly | Phase::Landing { .. }
        )
    }

    fn in_air(&self) -> bool {
        matches!(
            self.phase,
            Phase::Takeoff { .. } | Phase::Fly | Phase::Landing { .. }
        )
    }

    fn check_mode(&mut self, now: f64) {
        let Some((mode, armed)) = self.tel.mode() else {
            return;
        };
        self.effects.push(Effect::Log(
            "/fly/vehicle",
            json!({"mode": copter::name(mode), "armed": armed}),
        ));
        if !self.commanding() || self.outcome.is_some() {
            return;
        }
        let Some(expected) = self.expected_mode else {
            return;
        };
        // A mode fly asked for shows in the heartbeat 0.4-0.8 s later (flight.md).
        if mode != expected && now - self.mode_sent > 2.5 {
            let why = match self.failsafe_text.clone().filter(|f| now - f.0 < 3.0) {
                Some((_, text)) => format!(
                    "the autopilot's failsafe changed the mode to {} (autopilot: {text}): fly does not fight it",
                    copter::name(mode)
                ),
                None => format!(
                    "the mode changed to {} by someone else than fly: the pilot has control",
                    copter::name(mode)
                ),
            };
            self.takeover(now, why);
        }
    }

    fn mode_channel(&self) -> usize {
        self.tel
            .param("FLTMODE_CH")
            .filter(|v| (1.0..=16.0).contains(v))
            .map_or(5, |v| v as usize)
    }

    fn check_rc(&mut self, now: f64) {
        let Some((_, rc)) = self.tel.rc else {
            return;
        };
        let pwm = rc[self.mode_channel() - 1];
        if !self.commanding() || pwm == 0 || pwm == u16::MAX {
            self.rc_ref = None;
            return;
        }
        match self.rc_ref {
            None => self.rc_ref = Some(pwm),
            Some(r) if r.abs_diff(pwm) > 100 => {
                let ch = self.mode_channel();
                self.takeover(
                    now,
                    format!(
                        "the RC mode switch (channel {ch}) moved from {r} to {pwm} µs: the pilot has control"
                    ),
                );
            }
            _ => {}
        }
    }

    /// The pilot has control: release the valve, stop commanding, save, say, end (exit 1).
    fn takeover(&mut self, now: f64, why: String) {
        if self.outcome.is_some() {
            return;
        }
        self.close_now(now);
        // Record the paint at once, fly stops here: where the spray point will be when the
        // valve has closed, carried forward from the measured position and velocity.
        let marks = std::mem::take(&mut self.marks);
        for m in marks {
            let u = self.painted_u(m.at.max(now), m.path, m.s_hint).map(|u| u.0);
            let st = self.state.path_mut(&self.doc, m.path);
            if m.end
                && let Some(open) = st.open.take()
            {
                st.painted
                    .add(open.from, u.unwrap_or(open.progress).max(open.from));
            }
        }
        self.save();
        self.say(
            Level::Warning,
            format!("{why}; valve released, fly stops commanding and exits"),
        );
        self.route.clear();
        self.finish(Outcome::Aborted(why));
    }

    // ---------------------------------------------------------------------------------------
    // The operator.

    /// The operator's answer to [`Effect::Confirm`].
    pub fn confirm(&mut self, now: f64, yes: bool) {
        if self.phase != Phase::Confirm {
            return;
        }
        if yes {
            self.say(Level::Action, "confirmed: taking control");
            self.start_guided(now);
        } else {
            self.finish(Outcome::Finished(
                "cancelled by the operator: nothing flown".into(),
            ));
        }
    }

    /// A key in fly's terminal or SIGINT: the first finishes the valve, flies home and lands;
    /// the second lands where the drone is.
    pub fn operator_stop(&mut self, now: f64) {
        self.stops += 1;
        if !self.in_air() {
            if self.outcome.is_none() {
                self.say(Level::Action, "stopped by the operator before take-off");
                self.finish(Outcome::Finished(
                    "stopped by the operator before take-off: nothing flown".into(),
                ));
            }
            return;
        }
        // With the link down nothing reaches the vehicle: the stop and the landing wait for the
        // link to return; a third key leaves fly (the vehicle's own failsafe then in charge).
        if self.lost.is_some() {
            let said = match self.stops {
                1 => {
                    "operator: stop, with the link to the vehicle down: fly closes the valve, flies to the start and lands once it returns (again: land there; a third time: leave fly now)"
                }
                2 => {
                    "operator: land, with the link to the vehicle down: fly lands where the drone is once the link returns (again: leave fly now)"
                }
                _ => {
                    self.say(
                        Level::Action,
                        "operator: leaving fly with the link to the vehicle down",
                    );
                    self.save();
                    self.finish(Outcome::Aborted(
                        "left by the operator with the link to the vehicle down: the drone was last in the air, in GUIDED; its own failsafe (FS_GCS_ENABLE) or the pilot must bring it down".into(),
                    ));
                    return;
                }
            };
            self.say(Level::Action, said);
        }
        if self.stops == 1 {
            if self.lost.is_none() {
                self.say(
                    Level::Action,
                    "operator: stop. Closing the valve, flying to the start and landing (again: land here)",
                );
            }
            self.interrupt_pass(now, "stopped by the operator", false);
            self.go_home(now, "stopped by the operator".into());
        } else if !matches!(self.phase, Phase::Landing { .. }) {
            if self.lost.is_none() {
                self.say(Level::Action, "operator: land here now");
            }
            self.close_now(now);
            self.route.clear();
            self.hold = None;
            self.start_landing(now);
        }
    }

    // ---------------------------------------------------------------------------------------
    // The wind.

    /// Closes the valve of the leg being given up, recording a pass's paint (to be finished
    /// later from where it stopped).
    fn break_off(&mut self, now: f64, leg: Leg, why: &str) {
        if let Leg::Pass(mut p) = leg
            && (p.opened || self.valve_open)
        {
            self.interrupt_pass_with(now, &mut p, why);
        } else if self.valve_open {
            self.close_now(now);
        }
    }

    /// Feeds the disturbance observer a fix it has not seen, with the attitude of its time.
    fn observe_wind(&mut self, fix: &Fix) {
        let Some((ta, att)) = self.tel.attitude else {
            return;
        };
        if (ta - fix.t).abs() > 0.1 {
            return;
        }
        if !self.in_air() {
            self.wind_since = None;
            self.wind.reset();
            return;
        }
        self.wind_since.get_or_insert(fix.t);
        let thrust = Disturbance::thrust_accel(att, &self.opts.frame);
        self.wind.update(fix.t, fix.vel, thrust);
        // The lean, smoothed over a second: a manoeuvre's brief lean is not the wind's.
        let k = (fix.t - self.lean_t).clamp(0.0, 1.0) / LEAN_SMOOTHING;
        self.lean += (thrust[0].hypot(thrust[1]) - self.lean) * k.min(1.0);
        self.lean_t = fix.t;
        if self.wind_push_now() > self.opts.max_wind_push {
            self.wind_high_at = fix.t;
        }
        if fix.t - self.wind_logged >= 0.2 {
            self.wind_logged = fix.t;
            let a = self.wind.accel();
            self.effects.push(Effect::Log(
                "/fly/wind",
                json!({"x": a[0], "d": a[2], "lean": self.lean, "push": self.wind_push_now()}),
            ));
        }
    }

    /// How hard the wind pushes, m/s²: the estimated push, or the lean (the thrust's horizontal
    /// acceleration) if more. A drone the wind carries away feels less push than the wind
    /// would give one holding still, but it leans as far as it may.
    fn wind_push_now(&self) -> f64 {
        let a = self.wind.accel();
        a[0].hypot(a[2]).max(self.lean)
    }

    /// Guards the legs near the wall against wind the control cannot hold: `leg` as it should
    /// go on, or `Err` with the leg to fly instead. An approach waits off the wall until the
    /// push has been under the limit for [`WIND_CALM`] s (and flies home after
    /// [`Options::wind_wait`]); a pass, a settle or an approach in progress near the wall is
    /// broken off (valve closed first) and the drone backs off to the transit distance.
    fn wind_guard(&mut self, now: f64, pos: Wall3, leg: Leg) -> Result<Leg, Option<Leg>> {
        if self.ending.is_some() {
            return Ok(leg);
        }
        let transit = self.opts.transit();
        let limit = self.opts.max_wind_push;
        let push = self.wind_push_now();
        if push > 2.0 * limit && now - self.wind_since.unwrap_or(now) >= WIND_OBSERVE {
            // A push the autopilot cannot hold the drone against even away from the wall.
            let why = format!("wind pushing {push:.1} m/s², over twice --max-wind-push ({limit:.1})");
            self.say(Level::Warning, format!("{why}: flying home to land"));
            self.break_off(now, leg, &why);
            self.wind_hold = None;
            self.abort_after_land = true;
            self.go_home(now, why);
            return Err(self.route.pop_front());
        }
        let towards = match &leg {
            // An approach, or a hop along the wall at the standoff.
            Leg::Move { to, .. } => {
                to[2] < transit - 0.05 && (to[2] < pos[2] - 0.02 || pos[2] < transit - 0.1)
            }
            Leg::Settle { .. } | Leg::Pass(_) => true,
            _ => false,
        };
        if !towards {
            return Ok(leg);
        }
        let near = pos[2] < transit - 0.1;
        if near && push > limit && self.wind_hold.is_none() {
            let why = format!("wind pushing {push:.1} m/s² (limit {limit:.1}, --max-wind-push)");
            let painting = self.valve_open || matches!(&leg, Leg::Pass(p) if p.opened);
            self.say(
                Level::Warning,
                format!(
                    "{why}: {}backing off to {transit:.2} m from the wall",
                    if painting { "paint stopped, " } else { "" }
                ),
            );
            self.break_off(now, leg, &why);
            self.route.clear();
            self.route.push_back(Leg::Brake { since: None });
            self.route.push_back(Leg::Move {
                to: [pos[0], pos[1], transit],
                speed: super::timing::BACK_OFF_SPEED,
                start: None,
                tol: super::timing::BACK_OFF_TOL,
            });
            return Err(self.route.pop_front());
        }
        let starting = matches!(&leg, Leg::Move { start: None, .. });
        if !starting && self.wind_hold.is_none() {
            return Ok(leg);
        }
        let calm_for = now - self.wind_high_at;
        let observed = now - self.wind_since.unwrap_or(now);
        if calm_for >= WIND_CALM && observed >= WIND_OBSERVE {
            if let Some((since, _)) = self.wind_hold.take() {
                self.say(
                    Level::Info,
                    format!(
                        "wind under {limit:.1} m/s² for {WIND_CALM:.0} s (waited {:.0} s): approaching the wall",
                        now - since
                    ),
                );
            }
            return Ok(leg);
        }
        let (since, at) = match self.wind_hold {
            Some(h) => h,
            None if calm_for < WIND_CALM => {
                // Waiting farther out than the transit distance, where a gust has room.
                let out = (transit + 0.5).max(self.home.map_or(0.0, |h| h[2]));
                let at = [pos[0], pos[1], pos[2].max(out)];
                self.say(
                    Level::Warning,
                    format!(
                        "wind: a push over {limit:.1} m/s² (--max-wind-push) in the last {WIND_CALM:.0} s, {push:.1} now: waiting {:.2} m off the wall until it calms (at most {:.0} s)",
                        at[2], self.opts.wind_wait
                    ),
                );
                self.wind_hold = Some((now, at));
                (now, at)
            }
            // Just airborne: a few seconds of the observer before the first approach.
            None => (now, pos),
        };
        if now - since > self.opts.wind_wait {
            self.wind_hold = None;
            let why = format!(
                "the wind did not calm under {limit:.1} m/s² in {:.0} s (--wind-wait)",
                self.opts.wind_wait
            );
            self.say(Level::Warning, format!("{why}: flying home to land"));
            self.abort_after_land = true;
            self.go_home(now, why);
            return Err(None);
        }
        self.setpoint(now, Some(at), None);
        Err(Some(leg))
    }

    // ---------------------------------------------------------------------------------------
    // The tick.

    /// Runs the state machine at vehicle time `now`.
    pub fn tick(&mut self, now: f64) {
        if self.outcome.is_some() {
            return;
        }
        let dt = now - self.last_tick;
        self.last_tick = now;
        if !(-1e-3..=1.0).contains(&dt) {
            // The clock jumped: the first vehicle stamps replace the runner's wall clock (a
            // vehicle that still streams from an earlier connection sends them before its
            // heartbeat), or the vehicle rebooted. Waits restart on the new clock.
            if self.phase == Phase::WaitHeartbeat {
                self.started = Some(now);
            }
            self.next_hb = self.next_hb.min(now);
        }
        if now >= self.next_hb {
            self.next_hb = now + 1.0;
            self.send(gcs_heartbeat());
        }
        let mut out = Vec::new();
        self.src.poll(now, &mut out);
        for m in out {
            self.send(m);
        }
        for (warning, text) in self.src.events() {
            self.say(if warning { Level::Warning } else { Level::Info }, text);
        }
        if let Some((t, b)) = self.tel.battery {
            let flying = self.in_air();
            self.energy.reading(t, b, flying);
        }
        self.resolve_marks(now);
        self.try_recover(now);
        self.valve_watch(now);
        self.set_guided_timeout(now);
        // Link loss.
        if self.lost.is_none()
            && self.vehicle.is_some()
            && self
                .tel
                .last_message
                .is_some_and(|t| now - t > self.opts.link_timeout)
        {
            self.link_lost(now);
        }
        if let Some(lost) = self.lost {
            // Nothing arrives; keep the valve closed and the drone braked for when it does.
            if now - self.valve_sent > 0.5 {
                self.valve_cmd(now, false);
            }
            if self.commanding() {
                self.velocity([0.0; 3], now);
            }
            if !self.in_air() && now - lost.since > self.opts.link_land_after.max(30.0) {
                self.finish(Outcome::Aborted(format!(
                    "no link to the vehicle for {:.0} s",
                    now - lost.since
                )));
            }
            return;
        }
        self.warnings(now);
        let _ = dt;
        match self.phase {
            Phase::WaitHeartbeat => {
                let waited = now - *self.started.get_or_insert(now);
                if self.vehicle.is_none() && waited > 30.0 {
                    self.finish(Outcome::Aborted(
                        "no heartbeat from the vehicle in 30 s: is the address right and the autopilot on?"
                            .into(),
                    ));
                } else if self.vehicle.is_some() {
                    self.say(
                        Level::Info,
                        "vehicle heartbeat: releasing the valve, requesting telemetry",
                    );
                    self.valve_cmd(now, false);
                    for p in [
                        format!("SERVO{}_FUNCTION", self.opts.spray_servo),
                        "FLTMODE_CH".into(),
                        "GUID_TIMEOUT".into(),
                    ] {
                        self.param_request(&p);
                    }
                    self.phase = Phase::Setup { since: now };
                }
            }
            Phase::Setup { since } => {
                self.request_streams(now);
                if self.tel.heartbeat.is_some() && (self.tel.position.is_some() || now - since > 2.0) {
                    self.phase = Phase::Preflight {
                        since: now,
                        said: now,
                    };
                }
            }
            Phase::Preflight { since, said } => self.preflight(now, since, said),
            Phase::Confirm => {}
            Phase::Guided {
                sent,
                tries,
                then_arm,
            } => {
                if self.tel.mode().is_some_and(|m| m.0 == copter::GUIDED) && now - sent > 0.3 {
                    if then_arm {
                        self.say(Level::Info, "GUIDED (confirmed in the heartbeat); arming");
                        self.arm(now, 0, now);
                    } else {
                        self.say(Level::Info, "GUIDED (confirmed in the heartbeat)");
                        self.phase = Phase::Fly;
                        self.hold = Some(Hold {
                            since: now,
                            fresh_since: None,
                        });
                    }
                } else if now - sent > 2.0 {
                    if tries >= 5 {
                        self.finish(Outcome::Aborted(
                            "the vehicle did not switch to GUIDED after 5 tries".into(),
                        ));
                    } else {
                        self.set_mode(now, copter::GUIDED);
                        self.phase = Phase::Guided {
                            sent: now,
                            tries: tries + 1,
                            then_arm,
                        };
                    }
                }
            }
            Phase::Arm { sent, tries, since } => self.arming(now, sent, tries, since),
            Phase::Takeoff { sent, tries, since } => self.taking_off(now, sent, tries, since),
            Phase::Fly => self.fly(now),
            Phase::Landing { sent, tries } => self.landing(now, sent, tries),
            Phase::Done => {}
        }
    }

    fn request_streams(&mut self, now: f64) {
        for i in 0..self.streams.len() {
            let (id, iv, at, tries) = self.streams[i];
            // Every stream once; again while it does not come (or, for the position, comes slow).
            let slow = id == 32 && self.tel.position_rate() < 0.8e6 / f64::from(iv);
            let missing = !self.tel.seen.contains(&id) || slow;
            if tries == 0 || (missing && now - at > 3.0 && tries < 5) {
                self.streams[i] = (id, iv, now, tries + 1);
                self.command(
                    MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    [id as f32, iv, 0.0, 0.0, 0.0, 0.0, 0.0],
                );
            }
        }
    }

    fn warnings(&mut self, now: f64) {
        let mut ws: Vec<(&'static str, String)> = Vec::new();
        if let Some((_, b)) = self.tel.battery
            && self.in_air()
        {
            ws.extend(self.energy.warnings(&b));
            self.effects.push(Effect::Log(
                "/fly/battery",
                json!({"voltage": b.voltage, "current": b.current, "remaining": b.remaining, "cell": self.energy.cell(&b)}),
            ));
        }
        if self.in_air() {
            if let Some((t, _)) = self.tel.position {
                let age = now - t;
                let rate = self.tel.position_rate();
                if age > 0.15 || rate < 15.0 {
                    ws.push((
                        "position-lag",
                        format!("position lagging: {:.0} ms old, {rate:.0} Hz", age * 1000.0),
                    ));
                }
            }
            if let Some(h) = self.tel.heartbeat
                && now - h.0 > 1.6
            {
                ws.push((
                    "link-lag",
                    format!("link lagging: no heartbeat for {:.1} s", now - h.0),
                ));
            }
        }
        for (kind, text) in ws {
            if self.warned.get(kind).is_none_or(|&t| now - t > 30.0) {
                self.warned.insert(kind, now);
                self.say(Level::Warning, text);
            }
        }
    }

    // ---------------------------------------------------------------------------------------
    // Preflight and take-off.

    fn wall_block(&self) -> Option<[f64; 4]> {
        let w = self.doc.wall.as_ref()?;
        let oh = w.origin_height;
        Some([
            0.0,
            self.opts.min_height - oh,
            w.width.unwrap_or(f64::INFINITY),
            w.height.map_or(f64::INFINITY, |h| h - oh),
        ])
    }

    fn inside(&self, p: [f64; 2]) -> bool {
        match self.wall_block() {
            Some(b) => {
                p[0] >= b[0] - 1e-6 && p[0] <= b[2] + 1e-6 && p[1] >= b[1] - 1e-6 && p[1] <= b[3] + 1e-6
            }
            None => true,
        }
    }

    fn preflight(&mut self, now: f64, since: f64, said: f64) {
        let fresh = self
            .tel
            .position
            .is_some_and(|(t, _)| now - t < self.opts.stale_after)
            && self.tel.position_rate() >= 15.0;
        let unhealthy = self.tel.health.is_some_and(|h| h.1.0) || self.tel.ekf_ok.is_some_and(|e| !e.1);
        if !fresh || unhealthy {
            if now - since > self.opts.ekf_timeout {
                let last = self
                    .texts_seen
                    .iter()
                    .rev()
                    .find(|t| t.starts_with("PreArm") || t.starts_with("Arm"))
                    .cloned();
                let why = match (self.tel.position, last) {
                    (None, Some(t)) => {
                        format!("no position estimate after {:.0} s (autopilot: {t})", now - since)
                    }
                    (None, None) => format!(
                        "no position estimate (LOCAL_POSITION_NED) after {:.0} s",
                        now - since
                    ),
                    (Some((t, _)), _) => format!(
                        "the position estimate is not fresh: {:.0} ms old at {:.0} Hz (needs 15 Hz)",
                        (now - t) * 1000.0,
                        self.tel.position_rate()
                    ),
                };
                self.finish(Outcome::Aborted(format!("preflight: {why}")));
            } else if now - said > 10.0 {
                self.say(Level::Info, "waiting for the position estimate (EKF)...");
                self.phase = Phase::Preflight { since, said: now };
            }
            self.request_streams(now);
            return;
        }
        // Airborne already (a resume after a hard stop)?
        let (mode, armed) = self.tel.mode().unwrap_or((0, false));
        self.airborne_resume = armed && !self.tel.on_ground();
        let Some(fix) = self.src.position() else {
            return;
        };
        self.recover_pending = true;
        self.try_recover(now);
        if let Some(home) = self.state_home() {
            self.home = Some(home);
        }
        let mut problems: Vec<String> = Vec::new();
        let mut usage: Vec<String> = Vec::new();
        // Wall distance.
        match self.src.wall() {
            None if self.src.has_wall_sensor() => {
                if now - since < 3.0 {
                    return;
                }
                problems.push("no forward DISTANCE_SENSOR from the vehicle: is the LiDAR connected? (--wall-distance position uses the position instead)".into())
            }
            Some(w) => {
                if let Some(d) = w.sensor
                    && (d - fix.pos[2]).abs() > 0.15
                {
                    problems.push(format!(
                        "the LiDAR says {d:.2} m from the wall but the position says {:.2} m: check --wall-origin / --wall-heading",
                        fix.pos[2]
                    ));
                }
                if now - w.t > 2.0 {
                    problems.push(format!("the wall distance is {:.1} s old", now - w.t));
                }
            }
            None => {}
        }
        // The plan inside the wall block and reachable.
        let first = self
            .queue
            .iter()
            .copied()
            .find(|&i| !self.state.remaining(&self.doc, i, self.opts.min_gap).is_empty());
        for &i in &self.picked {
            let line = &self.lines[&i];
            let n = 20;
            for k in 0..=n {
                let s = line.len() * f64::from(k) / f64::from(n);
                let p = line.at(s);
                if !self.inside(p) {
                    usage.push(format!(
                        "path {i} ({}) leaves the wall block at ({:.2}, {:.2}) m",
                        self.doc.paths[i].id, p[0], p[1]
                    ));
                    break;
                }
            }
        }
        if let Some(i) = first {
            let p = self.lines[&i].at(self.lines[&i].paint_start);
            let dist = ((p[0] - fix.pos[0]).powi(2) + (p[1] - fix.pos[1]).powi(2)).sqrt();
            if dist > 200.0 {
                usage.push(format!("the first path starts {dist:.0} m from the drone: is the wall frame placed right (--wall-origin)?"));
            }
        }
        // Spray servo free of a function.
        let fname = format!("SERVO{}_FUNCTION", self.opts.spray_servo);
        if let Some(f) = self.tel.param(&fname) {
            let f = f.round() as i32;
            if !(f == 0 || f == 1 || f == 22 || f == 23 || (51..=66).contains(&f)) {
                problems.push(format!(
                    "{fname} is {f}: DO_SET_SERVO cannot drive that output; set it to 0 (or choose --spray-servo)"
                ));
            }
        }
        // Battery and paint for the first path and the way home.
        let (secs, grams) = first.map_or((0.0, 0.0), |i| self.cost(i, fix.pos));
        match self.tel.battery {
            Some((_, b)) => {
                if let Some(why) = self.energy.short_for(&b, secs + 60.0) {
                    problems.push(format!("{why}; not enough for the first path and the way home"));
                }
                let cell = self.energy.cell(&b);
                if cell < self.opts.battery.min_cell + 0.1 {
                    problems.push(format!("battery at {:.2} V a cell: charge it", cell));
                }
            }
            None => problems.push("no battery readings (SYS_STATUS / BATTERY_STATUS)".into()),
        }
        if let Some(why) = self.paint.short_for(grams) {
            problems.push(format!("{why} (--paint-g)"));
        }
        if !usage.is_empty() {
            for u in &usage {
                self.say(Level::Warning, format!("preflight: {u}"));
            }
            self.finish(Outcome::Aborted(format!("preflight: {}", usage.join("; "))));
            return;
        }
        if !problems.is_empty() {
            for p in &problems {
                self.say(Level::Warning, format!("preflight: {p}"));
            }
            self.finish(Outcome::Aborted(format!(
                "preflight failed: {}",
                problems.join("; ")
            )));
            return;
        }
        let ground = -self.doc.wall.as_ref().map_or(0.0, |w| w.origin_height);
        if !self.airborne_resume && (fix.pos[1] - ground).abs() > 0.5 {
            self.say(
                Level::Warning,
                format!(
                    "the drone is at y = {:.2} m but the plan's ground is at y = {ground:.2} m: check the wall frame",
                    fix.pos[1]
                ),
            );
        }
        let text = self.describe(mode, armed);
        self.say(Level::Info, "preflight passed");
        if self.opts.yes {
            self.say(Level::Info, text);
            self.start_guided(now);
        } else {
            self.phase = Phase::Confirm;
            self.effects.push(Effect::Confirm(text));
        }
    }

    /// Records the bursts a previous run left open once the valve release sent at connection
    /// has taken effect (its close latency) and a position measured after that has come: the
    /// drone may still be flying on along the dead run's last setpoint (GUID_TIMEOUT), painting.
    fn try_recover(&mut self, now: f64) {
        if !self.recover_pending {
            return;
        }
        let lat = self
            .state
            .paths
            .iter()
            .filter(|(_, p)| p.open.is_some())
            .filter_map(|(&i, _)| self.doc.paths.get(i)?.spray.as_ref().map(|s| s.close_latency()))
            .fold(0.0, f64::max);
        // From the copy of the release that arrived (the first until one is shown).
        let c = &self.valve_now;
        let first = c.sends.first().copied().unwrap_or(self.valve_sent);
        let closed = c.effective(self.valve_rtt).unwrap_or(first) + lat;
        if c.shown.is_none() && now - first < VALVE_SETTLE {
            return;
        }
        let measured = self.src.position().is_some_and(|f| f.t >= closed);
        if (now >= closed && measured) || now - closed > 2.0 {
            self.recover_pending = false;
            self.recover_open(closed.min(now));
        }
    }

    /// A burst left open by a run that ended without closing it (`kill -9`, power cut): the
    /// valve was released at connection; record where the paint went.
    fn recover_open(&mut self, now: f64) {
        let open: Vec<(usize, Open)> = self
            .state
            .paths
            .iter()
            .filter_map(|(&i, p)| p.open.map(|o| (i, o)))
            .filter(|(i, _)| self.lines.contains_key(i))
            .collect();
        for (i, o) in open {
            // The drone flew on along its last setpoint for GUID_TIMEOUT before stopping.
            let (from, to, how) = self.record_unseen(now, i, o);
            let id = self.doc.paths[i].id.clone();
            self.say(
                Level::Warning,
                format!(
                    "path {id}: the last run ended with the valve open; painted {from:.3}..{to:.3} m recorded{how}"
                ),
            );
            self.save();
        }
    }

    /// Records a burst whose end fly did not see (the valve closed while the link was down, or
    /// fly was killed with it open): the drone flew on along its last velocity setpoint, in a
    /// straight line, so the paint went from the last point seen to where the spray point is
    /// now. If that stays within half the line's width of the path, the stretch is painted; within
    /// the width, it is painted and marked `suspect` (to look at); further off (a bend, a drift),
    /// the paint missed the path: the path is recorded up to the last point seen, so the rest is
    /// painted again, and the stray stretch is marked suspect. Returns the interval recorded
    /// and how it was judged.
    fn record_unseen(&mut self, at: f64, path: usize, open: Open) -> (f64, f64, String) {
        let line = self.lines[&path].clone();
        let s_seen = line.paint_start + open.progress;
        let here = self.painted_u_within(at, path, s_seen, 5.0);
        let width = self.doc.paths[path].width.max(0.004);
        let st = self.state.path_mut(&self.doc, path);
        st.open = None;
        if !open.confirmed {
            let to = here.map_or(open.progress, |h| h.0).max(open.progress);
            st.suspect.push([open.from, to]);
            return (
                open.from,
                open.from,
                format!("; {}", unshown_opening(open.from, to)),
            );
        }
        let Some((u, s, lateral)) = here.filter(|h| h.0 > open.progress) else {
            st.painted.add(open.from, open.progress);
            return (open.from, open.progress, String::new());
        };
        let off = line.bulge(s_seen, s) + lateral.abs();
        let cm = off * 100.0;
        if off <= width / 2.0 {
            st.painted.add(open.from, u);
            (
                open.from,
                u,
                format!(" (the paint stayed on the path, {cm:.1} cm off at most)"),
            )
        } else if off <= width {
            st.painted.add(open.from, u);
            st.suspect.push([open.progress, u]);
            (
                open.from,
                u,
                format!(
                    " ({:.3}..{u:.3} m up to {cm:.1} cm off the path: marked suspect)",
                    open.progress
                ),
            )
        } else {
            st.painted.add(open.from, open.progress);
            st.suspect.push([open.progress, u]);
            (
                open.from,
                open.progress,
                format!(
                    "; the paint beyond went {cm:.1} cm off the path: that stretch is painted again, the stray paint marked suspect"
                ),
            )
        }
    }

    fn state_home(&self) -> Option<Wall3> {
        self.state.extra_home()
    }

    fn describe(&self, mode: u32, armed: bool) -> String {
        let mut metres = 0.0;
        let mut secs = 0.0;
        let mut grams = 0.0;
        let mut n = 0;
        let mut at = None;
        for &i in &self.picked {
            let gaps = self.state.remaining(&self.doc, i, self.opts.min_gap);
            if gaps.is_empty() || self.state.paths.get(&i).is_some_and(|p| p.skipped.is_some()) {
                continue;
            }
            n += 1;
            let p = &self.doc.paths[i];
            let v = p.speed.unwrap_or(0.5);
            let len: f64 = gaps.iter().map(|g| g[1] - g[0]).sum();
            metres += len;
            let (t, end) = self.paint_seconds(i, &gaps, at.map(|a| (a, true)));
            secs += t;
            at = Some(end);
            grams += len / v
                * if p.cap == Cap::Wide {
                    self.opts.fill_flow
                } else {
                    self.opts.flow
                };
        }
        let first = self.picked.first().copied().unwrap_or(0);
        let last = self.picked.last().copied().unwrap_or(0);
        let colour = self
            .doc
            .paths
            .get(first)
            .map(|p| p.color.to_string())
            .unwrap_or_default();
        format!(
            "will paint {n} path(s) of {} (indices {first}..{}), {metres:.1} m of {colour}, about {:.1} min and {grams:.0} g of paint; vehicle {}{}{}",
            self.picked.len(),
            last + 1,
            // Off the wall after the last pass, take-off and landing.
            (secs + self.opts.profile().off_wall() + 40.0) / 60.0,
            copter::name(mode),
            if armed { ", armed" } else { "" },
            if self.airborne_resume {
                ", in the air: resuming"
            } else {
                ""
            }
        )
    }

    /// Time to paint the gaps of path `i` (fly's timing model), from a drone at rest at `from`
    /// (its place on the wall, and whether it is at the standoff after a pass, so that the way
    /// to the first run-up may be a hop; `None`: not counted), to rest at the standoff after
    /// the last pass; and where that is.
    fn paint_seconds(&self, i: usize, gaps: &[[f64; 2]], from: Option<([f64; 2], bool)>) -> (f64, [f64; 2]) {
        let prof = self.opts.profile();
        let whole = super::timing::Pass::of(&self.doc.paths[i]);
        let line = &self.lines[&i];
        let mut at = from;
        let mut t = 0.0;
        for g in gaps {
            let span = self.pass_span(i, *g);
            let start = line.at(span.s_begin);
            t += at.map_or(0.0, |(a, at_wall)| {
                let d = crate::geom::dist(a, start);
                if at_wall {
                    prof.between(d)
                } else {
                    prof.onto_wall(d)
                }
            });
            let pass = super::timing::Pass {
                painted: g[1] - g[0],
                ..whole
            };
            t += prof.pass(&pass);
            at = Some((line.at(span.s_stop), true));
        }
        (t, at.map_or_else(|| line.at(line.len()), |(a, _)| a))
    }

    /// Seconds and grams to paint what is left of path `i` from `from`, and to fly home after.
    fn cost(&self, i: usize, from: Wall3) -> (f64, f64) {
        let p = &self.doc.paths[i];
        let v = p.speed.unwrap_or(0.5);
        let gaps = self.state.remaining(&self.doc, i, self.opts.min_gap);
        let painted: f64 = gaps.iter().map(|g| g[1] - g[0]).sum();
        let home = self.home.unwrap_or(from);
        let at_wall = self.opts.at_wall(from[2]);
        let (work, end) = self.paint_seconds(i, &gaps, Some(([from[0], from[1]], at_wall)));
        let back = crate::geom::dist(end, [home[0], home[1]]);
        // Off the wall after the last pass and home.
        let travel = self.opts.profile().off_wall_to(back);
        let landing = (from[1] - self.ground_y).max(0.0) / 0.5 + 5.0;
        let secs = work + travel + landing + 10.0;
        let flow = if p.cap == Cap::Wide {
            self.opts.fill_flow
        } else {
            self.opts.flow
        };
        (secs, flow * painted / v)
    }

    fn start_guided(&mut self, now: f64) {
        if self.airborne_resume {
            self.say(
                Level::Action,
                "the drone is in the air: taking over in GUIDED to resume",
            );
        }
        self.set_mode(now, copter::GUIDED);
        self.phase = Phase::Guided {
            sent: now,
            tries: 1,
            then_arm: !self.airborne_resume,
        };
    }

    fn arm(&mut self, now: f64, tries: u32, since: f64) {
        self.command(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        self.phase = Phase::Arm {
            sent: now,
            tries: tries + 1,
            since,
        };
    }

    fn arming(&mut self, now: f64, sent: f64, tries: u32, since: f64) {
        let (mode, armed) = self.tel.mode().unwrap_or((0, false));
        if armed && now - sent > 0.2 {
            if mode != copter::GUIDED {
                // SITL's RC switch can revert the mode at boot: set it again before the take-off.
                self.say(
                    Level::Info,
                    format!(
                        "armed, but the mode is {}: setting GUIDED again",
                        copter::name(mode)
                    ),
                );
                self.set_mode(now, copter::GUIDED);
                self.phase = Phase::Arm {
                    sent: now,
                    tries,
                    since,
                };
                return;
            }
            let fix = self.src.position();
            let pos = fix.map_or([0.0; 3], |f| f.pos);
            self.ground_y = pos[1];
            if self.home.is_none() {
                self.home = Some(pos);
            }
            self.state.set_home(self.home.unwrap_or(pos));
            self.save();
            self.say(
                Level::Action,
                format!("armed; taking off to {:.1} m", self.opts.takeoff_height),
            );
            self.command(
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.opts.takeoff_height as f32],
            );
            self.phase = Phase::Takeoff {
                sent: now,
                tries: 1,
                since: now,
            };
            return;
        }
        let refused = self.tel.acks.iter().any(|a| {
            a.1 == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
                && a.0 >= sent
                && a.2 != MavResult::MAV_RESULT_ACCEPTED
        });
        self.tel.acks.retain(|a| a.0 >= now - 5.0);
        if (refused && now - sent > 2.0) || now - sent > 4.0 {
            if now - since > self.opts.ekf_timeout {
                let last = self
                    .texts_seen
                    .iter()
                    .rev()
                    .find(|t| t.starts_with("PreArm") || t.starts_with("Arm"))
                    .cloned();
                self.finish(Outcome::Aborted(format!(
                    "the vehicle refused to arm for {:.0} s{}",
                    now - since,
                    last.map(|t| format!(": {t}")).unwrap_or_default()
                )));
            } else {
                if mode != copter::GUIDED {
                    self.set_mode(now, copter::GUIDED);
                }
                self.arm(now, tries, since);
            }
        }
    }

    fn taking_off(&mut self, now: f64, sent: f64, tries: u32, since: f64) {
        let Some(fix) = self.src.position() else {
            return;
        };
        let up = fix.pos[1] - self.ground_y;
        if up >= 0.85 * self.opts.takeoff_height {
            self.say(Level::Info, format!("airborne at {up:.1} m"));
            self.phase = Phase::Fly;
            return;
        }
        let refused = self.tel.acks.iter().any(|a| {
            a.1 == MavCmd::MAV_CMD_NAV_TAKEOFF && a.0 >= sent && a.2 != MavResult::MAV_RESULT_ACCEPTED
        });
        if (refused || (now - sent > 8.0 && up < 0.2)) && now - sent > 1.0 {
            if tries >= 3 || !self.tel.mode().is_some_and(|m| m.1) {
                self.finish(Outcome::Aborted("the take-off was refused".into()));
                return;
            }
            self.command(
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.opts.takeoff_height as f32],
            );
            self.phase = Phase::Takeoff {
                sent: now,
                tries: tries + 1,
                since,
            };
        } else if now - since > 40.0 {
            self.say(Level::Warning, format!("take-off stalled at {up:.1} m: going on"));
            self.phase = Phase::Fly;
        }
    }

    // ---------------------------------------------------------------------------------------
    // Flying.

    fn setpoint(&mut self, now: f64, pos: Option<Wall3>, vel: Option<Wall3>) {
        self.setpoint_acc(now, pos, vel, None);
    }

    /// A setpoint; `acc` (with a velocity) is an acceleration feed-forward.
    fn setpoint_acc(&mut self, now: f64, pos: Option<Wall3>, vel: Option<Wall3>, acc: Option<Wall3>) {
        let f = self.opts.frame;
        let (vel, acc) = self.blind_safe(now, vel, acc);
        let (mask, p, v) = match (pos, vel) {
            (Some(p), _) => (MASK_POSITION_YAW, f.to_ned(p), [0.0; 3]),
            (None, Some(v)) if acc.is_some() => (MASK_VELOCITY_ACCEL_YAW, [0.0; 3], f.vec_to_ned(v)),
            (None, Some(v)) => (MASK_VELOCITY_YAW, [0.0; 3], f.vec_to_ned(v)),
            _ => return,
        };
        let a = match (pos, acc) {
            (None, Some(a)) => f.vec_to_ned(a),
            _ => [0.0; 3],
        };
        self.effects.push(Effect::Log(
            "/fly/setpoint",
            match pos {
                Some(p) => json!({"kind": "position", "x": p[0], "y": p[1], "d": p[2]}),
                None => {
                    let v = vel.unwrap_or_default();
                    let a = acc.unwrap_or_default();
                    json!({"kind": "velocity", "vx": v[0], "vy": v[1], "vd": v[2], "ax": a[0], "ay": a[1], "ad": a[2]})
                }
            },
        ));
        self.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            dialect::SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: (now.max(0.0) * 1000.0) as u32,
                x: p[0] as f32,
                y: p[1] as f32,
                z: p[2] as f32,
                vx: v[0] as f32,
                vy: v[1] as f32,
                vz: v[2] as f32,
                afx: a[0] as f32,
                afy: a[1] as f32,
                afz: a[2] as f32,
                yaw: f.facing_yaw() as f32,
                type_mask: dialect::PositionTargetTypemask::from_bits_truncate(mask),
                target_system: self.vehicle.unwrap_or(1),
                target_component: 1,
                coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
                ..dialect::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
            },
        ));
    }

    fn param_request(&mut self, name: &str) {
        self.send(MavMessage::PARAM_REQUEST_READ(dialect::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: self.vehicle.unwrap_or(1),
            target_component: 1,
            param_id: name.into(),
        }));
    }

    fn param_set(&mut self, name: &str, value: f32) {
        self.send(MavMessage::PARAM_SET(dialect::PARAM_SET_DATA {
            param_value: value,
            target_system: self.vehicle.unwrap_or(1),
            target_component: 1,
            param_id: name.into(),
            param_type: dialect::MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
    }

    /// Sets GUID_TIMEOUT to `--guided-timeout` once the vehicle has reported its own (asked
    /// for every 2 s, three times; then every second, three times at most, until its
    /// PARAM_VALUE echo says it took it); says so, or warns that the longer blind flight stays
    /// (the setpoints are limited for it all the same). Nothing is sent while the link is down.
    fn set_guided_timeout(&mut self, now: f64) {
        let want = self.opts.guided_timeout as f32;
        if self.guid.done || self.vehicle.is_none() || self.lost.is_some() {
            return;
        }
        if want <= 0.0 {
            self.guid.done = true;
            return;
        }
        let Some(have) = self.tel.param("GUID_TIMEOUT") else {
            // Asked for with the setup's parameters first; again if the answer was lost.
            let asked = *self.guid.asked.get_or_insert(now);
            if now - asked > 2.0 {
                if self.guid.asks >= 3 {
                    self.guid.done = true;
                    self.say(
                        Level::Warning,
                        format!(
                            "the autopilot did not report GUID_TIMEOUT: should fly stop, the drone flies on blind for it (ArduPilot's default {GUID_TIMEOUT_DEFAULT} s); the setpoints near the wall are limited for that"
                        ),
                    );
                    return;
                }
                self.param_request("GUID_TIMEOUT");
                self.guid.asked = Some(now);
                self.guid.asks += 1;
            }
            return;
        };
        let original = *self.guid.original.get_or_insert(have);
        if same_timeout(have, want) {
            self.guid.done = true;
            if self.guid.sent.is_some() {
                self.say(
                    Level::Info,
                    format!(
                        "GUID_TIMEOUT {original} s -> {want} s for the flight: should fly stop, the drone flies on blind {want} s (given back at the end)"
                    ),
                );
            }
            return;
        }
        if self.guid.sent.is_some_and(|t| now - t < 1.0) {
            return;
        }
        if self.guid.tries >= 3 {
            self.guid.done = true;
            self.say(
                Level::Warning,
                format!(
                    "the autopilot kept GUID_TIMEOUT at {have} s (asked {want} s): should fly stop, the drone flies on blind {have} s; the setpoints near the wall are limited for that"
                ),
            );
            return;
        }
        self.param_set("GUID_TIMEOUT", want);
        self.guid.sent = Some(now);
        self.guid.tries += 1;
    }

    /// Gives the vehicle its own GUID_TIMEOUT back (when fly set one), as fly ends.
    fn restore_guided_timeout(&mut self, now: f64) {
        if let (Some(o), Some(_)) = (self.guid.original, self.guid.sent)
            && !same_timeout(o, self.opts.guided_timeout as f32)
        {
            self.param_set("GUID_TIMEOUT", o);
            self.guid.restored = Some(now);
        }
    }

    /// After the end: true while the vehicle has not echoed its own GUID_TIMEOUT back, the
    /// PARAM_SET sent again every 0.3 s; the caller gives it a moment (a lost message would
    /// leave the vehicle the flight's value, which ArduPilot stores).
    pub fn restoring(&mut self, now: f64) -> bool {
        let (Some(o), Some(at)) = (self.guid.original, self.guid.restored) else {
            return false;
        };
        if self.tel.param("GUID_TIMEOUT").is_some_and(|v| same_timeout(v, o)) {
            return false;
        }
        if now - at > 0.3 {
            self.param_set("GUID_TIMEOUT", o);
            self.guid.restored = Some(now);
        }
        true
    }

    /// How long the autopilot keeps flying a velocity setpoint that is not renewed, s:
    /// GUID_TIMEOUT as it last reported it.
    fn blind_hold(&self) -> f64 {
        self.tel
            .param("GUID_TIMEOUT")
            .map(f64::from)
            .filter(|t| t.is_finite() && *t > 0.0)
            .unwrap_or(GUID_TIMEOUT_DEFAULT)
    }

    /// A velocity setpoint's wall-normal part limited so that, should it be the last the
    /// autopilot hears, flown for GUID_TIMEOUT then braked, it leaves the nozzle
    /// [`BLIND_CLEARANCE`] off the wall. The wall distance is the last measured, carried on to
    /// `now` at the measured approach speed (else the position estimate's; with neither, no
    /// approach at all), less what the vehicle's own approach adds while its velocity loop
    /// (~[`VELOCITY_LAG`]) turns it to the setpoint's.
    fn blind_safe(&self, now: f64, vel: Option<Wall3>, acc: Option<Wall3>) -> (Option<Wall3>, Option<Wall3>) {
        let Some(mut v) = vel else {
            return (vel, acc);
        };
        let fix = self.src.position();
        let closing = fix.map_or(0.0, |f| (-f.vel[2]).max(0.0));
        let d = match (self.src.wall(), fix) {
            (Some(w), _) => w.distance - closing * (now - w.t).max(0.0),
            (None, Some(f)) => f.pos[2],
            (None, None) => f64::NAN,
        };
        let room = d - self.opts.nozzle[0] - BLIND_CLEARANCE - closing * VELOCITY_LAG;
        let mut a = acc.unwrap_or_default();
        (v[2], a[2]) = super::control::blind_limit(v[2], a[2], room, self.blind_hold());
        (Some(v), acc.map(|_| a))
    }

    fn velocity(&mut self, v: Wall3, now: f64) {
        self.setpoint(now, None, Some(v));
    }

    /// Zero velocity across and along, the wall distance held.
    fn brake(&mut self, now: f64) {
        let d = self.src.wall().map(|w| w.distance);
        let vel = self.src.position().map_or([0.0; 3], |f| f.vel);
        let vd = d.map_or(0.0, |d| {
            let want = self.opts.standoff().max(d.min(self.opts.transit()));
            (-1.5 * (d - want) - 0.3 * vel[2]).clamp(-0.3, 0.3)
        });
        self.velocity([0.0, 0.0, vd], now);
    }

    /// True when the nozzle could not stop [`ESCAPE_CLEARANCE`] short of the wall: its gap now
    /// (the wall distance less the nozzle's reach) under the distance the drone closes at its
    /// measured speed towards the wall (beyond `planned_vd`, the setpoint's own speed along the
    /// wall normal, m/s, negative towards it) in the autopilot's reaction time and deceleration.
    fn closing_on_wall(&self, vel: Wall3, planned_vd: f64) -> bool {
        let Some(d) = self.src.wall().map(|w| w.distance) else {
            return false;
        };
        let gap = d - self.opts.nozzle[0];
        let v = (planned_vd - vel[2]).max(0.0);
        gap - v * ESCAPE_REACTION - v * v / (2.0 * ESCAPE_DECEL) < ESCAPE_CLEARANCE
    }

    /// Valve closed (by the caller), away from the wall first, then brake and back off.
    fn start_escape(&mut self, now: f64, doing: &str) {
        let d = self.src.wall().map_or(f64::NAN, |w| w.distance);
        let v = self.src.position().map_or(0.0, |f| -f.vel[2]);
        self.say(
            Level::Warning,
            format!(
                "closing on the wall while {doing} ({d:.3} m, {v:.2} m/s towards it): escaping away from it"
            ),
        );
        if self.valve_open {
            self.close_now(now);
        }
        self.escapes.retain(|t| now - t < ESCAPE_WINDOW);
        self.escapes.push_back(now);
        if self.escapes.len() > ESCAPES_BEFORE_HOME && self.ending.is_none() {
            let why = format!(
                "closing on the wall {} times in {ESCAPE_WINDOW:.0} s",
                self.escapes.len()
            );
            self.say(Level::Warning, format!("{why}: flying home to land"));
            self.abort_after_land = true;
            self.go_home(now, why);
        }
        self.route
            .retain(|l| !matches!(l, Leg::Brake { .. } | Leg::Escape { .. }));
        let transit = self.opts.transit();
        // Straight off the wall next, unless the route already begins so.
        let backing_off = matches!(self.route.front(), Some(Leg::Move { to, .. }) if to[2] >= transit - 0.05);
        if !backing_off && let Some(f) = self.src.position() {
            self.route.push_front(Leg::Move {
                to: [f.pos[0], f.pos[1], transit],
                speed: super::timing::BACK_OFF_SPEED,
                start: None,
                tol: super::timing::BACK_OFF_TOL,
            });
        }
        self.route.push_front(Leg::Brake { since: None });
        self.route.push_front(Leg::Escape { since: None });
    }

    fn stale(&self, now: f64) -> Option<String> {
        // Ages are judged on the vehicle's own clock as last heard (a stalled link or a paused
        // simulator is the link check's business, not staleness).
        let now = self.tel.latest_stamp.map_or(now, |l| l.min(now));
        let pos = match self.src.position() {
            None => return Some("no position".into()),
            Some(f) => f,
        };
        if now - pos.t > self.opts.stale_after {
            return Some(format!("position stale ({:.1} s old)", now - pos.t));
        }
        if let Some(why) = self.position_unhealthy() {
            return Some(why.into());
        }
        match self.src.wall() {
            None if self.src.has_wall_sensor() => Some("no wall distance".into()),
            Some(w) if now - w.t > self.opts.wall_stale_after => {
                Some(format!("wall distance stale ({:.1} s old)", now - w.t))
            }
            _ => None,
        }
    }

    fn current_pass(&self) -> Option<&Pass> {
        match self.route.front() {
            Some(Leg::Pass(p)) => Some(p),
            _ => None,
        }
    }

    /// The battery under the floor now (not projected: the autopilot's own low-battery
    /// failsafe follows within its BATT_LOW_TIMER): the valve closes at once, the painted part
    /// is kept for a later flight, and fly flies home and lands.
    fn battery_floor(&mut self, now: f64) {
        let Some((t, b)) = self.tel.battery else {
            return;
        };
        let cell = self.energy.cell(&b);
        if cell >= self.opts.battery.min_cell || now - t > 1.0 {
            self.under_floor_since = None;
            return;
        }
        let since = *self.under_floor_since.get_or_insert(now);
        if now - since < 1.0 || self.ending.is_some() {
            return;
        }
        let why = format!(
            "battery: {cell:.2} V a cell under load, under the floor of {:.2} V",
            self.opts.battery.min_cell
        );
        self.say(
            Level::Warning,
            format!("{why}: closing the valve, flying home to land"),
        );
        self.interrupt_pass(now, &why, false);
        self.abort_after_land = true;
        self.go_home(now, why);
    }

    fn fly(&mut self, now: f64) {
        self.battery_floor(now);
        // Stale data: valve off, brake and hold; go on when fresh, land after a timeout.
        if let Some(why) = self.stale(now) {
            match self.hold {
                None => {
                    self.interrupt_pass(now, &why, true);
                    self.say(Level::Warning, format!("{why}: valve off, braking and holding"));
                    self.hold = Some(Hold {
                        since: now,
                        fresh_since: None,
                    });
                }
                Some(h) => {
                    if now - h.since > self.opts.stale_land_after && self.ending.as_deref() != Some("stale") {
                        self.say(
                            Level::Warning,
                            format!("{why} for {:.0} s: landing here", now - h.since),
                        );
                        self.ending = Some("stale".into());
                        self.abort_after_land = true;
                        self.route.clear();
                        self.hold = None;
                        self.start_landing(now);
                        return;
                    }
                    self.hold = Some(Hold {
                        fresh_since: None,
                        ..h
                    });
                }
            }
            self.brake(now);
            return;
        }
        if let Some(h) = self.hold {
            let fresh = h.fresh_since.unwrap_or(now);
            if now - fresh >= 1.0 {
                if now - h.since > 0.2 {
                    self.say(Level::Info, "position and wall distance fresh again: going on");
                }
                self.hold = None;
                self.route.retain(|l| matches!(l, Leg::Land));
            } else {
                self.hold = Some(Hold {
                    fresh_since: Some(fresh),
                    ..h
                });
                self.brake(now);
                return;
            }
        }
        if self.route.is_empty() {
            self.next_work(now);
        }
        let Some(leg) = self.route.pop_front() else {
            return;
        };
        if let Some(next) = self.run_leg(now, leg) {
            self.route.push_front(next);
        }
    }

    /// Runs one leg for one tick; gives it back unless it is done.
    fn run_leg(&mut self, now: f64, leg: Leg) -> Option<Leg> {
        let fix = self.src.position()?;
        self.observe_wind(&fix);
        let pos = fix.at(now);
        let leg = match self.wind_guard(now, pos, leg) {
            Ok(leg) => leg,
            Err(instead) => return instead,
        };
        match leg {
            Leg::Move {
                to,
                speed,
                start,
                tol,
            } => {
                let (from, t0) = start.unwrap_or((pos, now));
                let d = sub(to, from);
                let len = norm(d);
                // A trapezoidal carrot at `speed`.
                let a = super::timing::MOVE_ACCEL;
                let t = now - t0;
                let t_acc = speed / a;
                // Distance along the move and its rate.
                let (s, sv) = if len < speed * t_acc {
                    let th = (len / a).sqrt();
                    if t < th {
                        (0.5 * a * t * t, a * t)
                    } else {
                        let r = (2.0 * th - t).max(0.0);
                        (len - 0.5 * a * r * r, a * r)
                    }
                } else {
                    let cruise = len - speed * t_acc;
                    if t < t_acc {
                        (0.5 * a * t * t, a * t)
                    } else if t < t_acc + cruise / speed {
                        (0.5 * speed * t_acc + speed * (t - t_acc), speed)
                    } else {
                        let tb = t - t_acc - cruise / speed;
                        let r = (t_acc - tb).max(0.0);
                        (len - 0.5 * a * r * r, a * r)
                    }
                };
                // Towards the wall (an approach), the carrot's own speed is no threat.
                let carrot_vd = if len > 1e-9 && s < len {
                    sv * d[2] / len
                } else {
                    0.0
                };
                let near = to[2] < self.opts.transit() - 0.05;
                if (d[2] < 0.0 || near) && self.closing_on_wall(fix.vel, carrot_vd) {
                    self.start_escape(
                        now,
                        if d[2] < 0.0 {
                            "approaching it"
                        } else {
                            "hopping along it"
                        },
                    );
                    return self.route.pop_front();
                }
                let k = if len > 1e-9 {
                    (s / len).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let carrot = [from[0] + d[0] * k, from[1] + d[1] * k, from[2] + d[2] * k];
                self.setpoint(now, Some(carrot), None);
                let arrived = k >= 1.0 && norm(sub(to, pos)) < tol && norm(fix.vel) < 0.15;
                let late = t > len / speed.max(0.05) + 2.0 * t_acc + 15.0;
                if late && !arrived {
                    self.say(
                        Level::Warning,
                        format!(
                            "could not reach ({:.2}, {:.2}, {:.2}) m: going on",
                            to[0], to[1], to[2]
                        ),
                    );
                }
                if arrived || late {
                    None
                } else {
                    Some(Leg::Move {
                        to,
                        speed,
                        start: Some((from, t0)),
                        tol,
                    })
                }
            }
            Leg::Settle { .. } if self.closing_on_wall(fix.vel, 0.0) => {
                self.start_escape(now, "settling at the standoff");
                self.route.pop_front()
            }
            Leg::Settle { at, since, still } => {
                let since = since.unwrap_or(now);
                self.setpoint(now, Some(at), None);
                let e = sub(at, pos);
                let ok = e[0].abs() < 0.02 && e[1].abs() < 0.02 && e[2].abs() < 0.03 && norm(fix.vel) < 0.05;
                let still = if ok { Some(still.unwrap_or(now)) } else { None };
                if still.is_some_and(|s| now - s > 0.3) || now - since > 4.0 {
                    None
                } else {
                    Some(Leg::Settle {
                        at,
                        since: Some(since),
                        still,
                    })
                }
            }
            Leg::Brake { .. } if self.closing_on_wall(fix.vel, 0.0) => {
                self.start_escape(now, "braking");
                self.route.pop_front()
            }
            Leg::Escape { since } => {
                let since = since.unwrap_or(now);
                let d = self.src.wall().map_or(pos[2], |w| w.distance);
                let clear = d > self.opts.standoff() + ESCAPE_CLEAR && fix.vel[2] >= 0.0;
                if clear || now - since > 3.0 {
                    return None;
                }
                let acc = if fix.vel[2] < 0.2 { ESCAPE_ACCEL } else { 0.0 };
                self.setpoint_acc(now, None, Some([0.0, 0.0, ESCAPE_SPEED]), Some([0.0, 0.0, acc]));
                Some(Leg::Escape { since: Some(since) })
            }
            Leg::Brake { since } => {
                let since = since.unwrap_or(now);
                self.brake(now);
                if (norm(fix.vel) < 0.05 && now - since > 0.3) || now - since > 5.0 {
                    None
                } else {
                    Some(Leg::Brake { since: Some(since) })
                }
            }
            Leg::Pass(p) => self.run_pass(now, *p).map(|p| Leg::Pass(Box::new(p))),
            Leg::Land => {
                self.start_landing(now);
                None
            }
        }
    }

    fn run_up(&self, v: f64) -> f64 {
        self.opts.profile().run_up(v)
    }

    /// Builds the route to paint the first gap of the path at the front of the queue.
    fn next_work(&mut self, now: f64) {
        if self.ending.is_some() || self.recover_pending {
            return;
        }
        let pos = self.src.position().map_or([0.0; 3], |f| f.pos);
        while let Some(&i) = self.queue.front() {
            let skipped = self.state.paths.get(&i).is_some_and(|p| p.skipped.is_some());
            let gaps = self.state.remaining(&self.doc, i, self.opts.min_gap);
            if skipped || gaps.is_empty() || self.marks.iter().any(|m| m.path == i) {
                if self.marks.iter().any(|m| m.path == i) {
                    // Wait for the paint's end to be measured first: braking (held, and the
                    // escape watching) while still at the wall.
                    if self.opts.at_wall(pos[2]) {
                        self.route.push_back(Leg::Brake { since: None });
                    }
                    return;
                }
                self.queue.pop_front();
                continue;
            }
            // Battery and paint for this path and the way home.
            let (secs, grams) = self.cost(i, pos);
            let battery = self
                .tel
                .battery
                .and_then(|(_, b)| self.energy.short_for(&b, secs));
            let paint = self.paint.short_for(grams);
            if let Some(why) = battery.or(paint) {
                self.say(Level::Warning, format!("{why}: flying home to land"));
                self.abort_after_land = true;
                self.go_home(now, why);
                return;
            }
            if self.unrecorded_pass(i, &gaps) {
                continue;
            }
            let gap = gaps[0];
            self.route_to(now, i, gap);
            return;
        }
        let left: Vec<String> = self
            .picked
            .iter()
            .filter(|&&i| self.state.paths.get(&i).is_some_and(|p| p.skipped.is_some()))
            .map(|&i| self.doc.paths[i].id.clone())
            .collect();
        let msg = if left.is_empty() {
            "every path painted: flying home to land".to_string()
        } else {
            format!(
                "done, {} path(s) skipped ({}): flying home to land",
                left.len(),
                left.join(", ")
            )
        };
        self.say(Level::Action, msg.clone());
        self.go_home(now, msg);
    }

    /// Where a pass over `gap` of path `i` begins, opens, closes and stops on its line (arc
    /// length, m): the run-up back from the trigger point (kept inside the wall block), the
    /// stop at the lead-out's end for the path's end, else a little past the close.
    fn pass_span(&self, i: usize, gap: [f64; 2]) -> PassSpan {
        let p = &self.doc.paths[i];
        let v = p.speed.unwrap_or(0.5);
        let (lat_on, lat_off) = p.spray.as_ref().map_or((DEFAULT_LATENCY, DEFAULT_LATENCY), |s| {
            (s.latency, s.close_latency())
        });
        let line = &self.lines[&i];
        let s_on = line.paint_start + gap[0];
        let s_off = line.paint_start + gap[1];
        let trigger = s_on - v * lat_on;
        let mut s_begin = trigger - self.run_up(v);
        // Keep the run-up inside the wall block.
        while !self.inside(line.at(s_begin)) && s_begin < trigger - 0.05 {
            s_begin += 0.01;
        }
        let s_stop = if (gap[1] - line.painted_len()).abs() < 1e-6 {
            line.len().max(s_off + 0.1)
        } else {
            (s_off + v * lat_off + 0.25).min(line.len().max(s_off + 0.25))
        };
        PassSpan {
            s_on,
            s_off,
            s_begin,
            s_stop,
            lat_on,
            lat_off,
        }
    }

    fn route_to(&mut self, now: f64, i: usize, gap: [f64; 2]) {
        let p = &self.doc.paths[i];
        let v = p.speed.unwrap_or(0.5);
        let line = &self.lines[&i];
        let span = self.pass_span(i, gap);
        let (s_on, s_off, s_begin, s_stop) = (span.s_on, span.s_off, span.s_begin, span.s_stop);
        let (lat_on, lat_off) = (span.lat_on, span.lat_off);
        let s_brake = s_off + v * lat_off + 0.02;
        let standoff = self.opts.standoff();
        let transit = self.opts.transit();
        let start = line.at(s_begin);
        let pos = self
            .src
            .position()
            .map_or([start[0], start[1], transit], |f| f.pos);
        let tracker = Tracker::new(self.opts.gains, v, standoff, s_begin, s_brake, s_stop, now);
        let chaser = (self.opts.controller == Controller::Waypoint)
            .then(|| Chaser::new(v, standoff, self.opts.gains.accel, s_begin, s_stop, now));
        let left = self
            .state
            .remaining(&self.doc, i, self.opts.min_gap)
            .iter()
            .map(|g| g[1] - g[0])
            .sum();
        let pass = Pass {
            path: i,
            left,
            from: gap[0],
            to: gap[1],
            speed: v,
            s_on,
            s_off,
            lat_on,
            lat_off,
            tracker,
            chaser,
            started: false,
            opened: false,
            closing: false,
            over: 0,
            last_progress_save: now,
        };
        let retries = self.state.paths.get(&i).map_or(0, |p| p.retries);
        self.say(
            Level::Info,
            format!(
                "path {i} ({}): painting {:.3}..{:.3} m of {:.3} m at {v:.2} m/s{}",
                p.id,
                gap[0],
                gap[1],
                line.painted_len(),
                if retries > 0 {
                    format!(" (retry {retries})")
                } else {
                    String::new()
                }
            ),
        );
        let at_run_up = [start[0], start[1], standoff];
        // A pass just ended here at the standoff, and the next run-up is near: hop there along
        // the wall at the standoff (the wind guard and the escape watch it as a pass). Else off
        // the wall to the transit distance, across, and in again.
        let along = crate::geom::dist([start[0], start[1]], [pos[0], pos[1]]);
        let (speed, tol) = if self.opts.at_wall(pos[2]) && self.opts.profile().hops(along) {
            (super::timing::HOP_SPEED, super::timing::HOP_TOL)
        } else {
            if pos[2] < transit - super::timing::BACK_OFF_TOL - 0.01 {
                self.route.push_back(Leg::Move {
                    to: [pos[0], pos[1], transit],
                    speed: super::timing::BACK_OFF_SPEED,
                    start: None,
                    tol: super::timing::BACK_OFF_TOL,
                });
            }
            self.route.push_back(Leg::Move {
                to: [start[0], start[1], transit],
                speed: self.opts.travel_speed,
                start: None,
                tol: 0.1,
            });
            (self.opts.approach_speed, 0.03)
        };
        self.route.push_back(Leg::Move {
            to: at_run_up,
            speed,
            start: None,
            tol,
        });
        self.route.push_back(Leg::Settle {
            at: at_run_up,
            since: None,
            still: None,
        });
        self.route.push_back(Leg::Pass(Box::new(pass)));
    }

    fn run_pass(&mut self, now: f64, mut p: Pass) -> Option<Pass> {
        let fix = self.src.position()?;
        let d = self.src.wall().map_or(fix.pos[2], |w| w.distance);
        let pos = fix.at(now);
        let Some(paint) = self.paint_point(pos, self.attitude()) else {
            self.say(Level::Warning, "the nozzle does not point at the wall: braking");
            self.interrupt_pass_with(now, &mut p, "nozzle not facing the wall");
            self.after_pass(p.path, true);
            return None;
        };
        if !p.started {
            p.started = true;
            p.tracker = Tracker::new(
                self.opts.gains,
                p.speed,
                p.tracker.standoff,
                p.tracker.s(),
                p.tracker.s_brake,
                p.tracker.s_stop,
                now,
            );
            if let Some(c) = p.chaser.as_mut() {
                *c = Chaser::new(
                    p.speed,
                    p.tracker.standoff,
                    self.opts.gains.accel,
                    p.tracker.s(),
                    p.tracker.s_stop,
                    now,
                );
            }
        }
        let line = self.lines[&p.path].clone();
        let (s, lateral, along, d_err, done) = if let Some(c) = p.chaser.as_mut() {
            let (target, proj) = c.step(&line, now, paint);
            let along = fix.vel[0] * proj.tangent[0] + fix.vel[1] * proj.tangent[1];
            let done = c.done(now);
            self.setpoint(now, Some(target), None);
            (proj.s, proj.lateral, along, d - p.tracker.standoff, done)
        } else {
            let st = p.tracker.step(&line, now, paint, fix.vel, d);
            self.setpoint_acc(now, None, Some(st.cmd), Some(st.acc));
            (
                st.proj.s,
                st.proj.lateral,
                st.along,
                st.d_err,
                p.tracker.done(st.along),
            )
        };
        self.effects.push(Effect::Log(
            "/fly/tracking",
            json!({"path": p.path, "s": s, "u": s - line.paint_start, "cross_track": lateral, "distance_error": d_err,
                   "speed": along, "wall_distance": d, "x": pos[0], "y": pos[1], "d": pos[2], "paint_x": paint[0], "paint_y": paint[1],
                   "valve": self.valve_open}),
        ));
        if let Some((_, ref mut hint)) = self.valve_path
            && self.valve_open
        {
            *hint = s;
        }
        if self.closing_on_wall(fix.vel, 0.0) {
            let why = format!(
                "closing on the wall ({d:.3} m, {:.2} m/s towards it)",
                -fix.vel[2]
            );
            self.interrupt_pass_with(now, &mut p, &why);
            // The escape, then its brake and back-off (what after_pass would queue).
            self.start_escape(now, &format!("painting path {}", self.doc.paths[p.path].id));
            return None;
        }
        let v = p.speed;
        let margin = 0.025;
        // The valve's timing rests on the smoothed position the paint records use (a dozen
        // fixes, not one noisy sample: 5 mm of noise is 10 ms at 0.5 m/s).
        let s = self.painted_u(now, p.path, s).map_or(s, |u| u.1);
        // ...and on a position this fresh (a stream of 50 Hz and the link's delay): timed from
        // an older one, carried forward, the valve would open or close where the drone was
        // assumed to be. Without one the decision waits for the next fix (a trigger point
        // passed meanwhile is a retry).
        let fresh = now - fix.t <= FRESH_FOR_VALVE;
        if !fresh {
        } else if p.chaser.is_some() {
            // The baseline: valve at the plan's trigger points as the measured position passes.
            if !p.opened && s >= p.s_on - v * p.lat_on {
                p.opened = true;
                self.valve_path = Some((p.path, s));
                self.valve_due = Some((now, true));
            }
            if p.opened && !p.closing && s >= p.s_off - v * p.lat_off {
                p.closing = true;
                self.closing_at = Some(p.to);
                self.valve_due = Some((now, false));
            }
        } else if !p.opened {
            let tau = if along > 0.3 * v {
                (p.s_on - s) / along
            } else {
                f64::INFINITY
            };
            let late = s > p.s_on - v * p.lat_on + 0.05;
            if tau - p.lat_on <= margin || late {
                // The trigger point: is the drone where it should be?
                let mut bad = Vec::new();
                if lateral.abs() > self.opts.max_cross_track {
                    bad.push(format!("cross-track {:.1} cm", lateral.abs() * 100.0));
                }
                if d_err.abs() > self.opts.max_distance_error {
                    bad.push(format!("wall distance off by {:.1} cm", d_err * 100.0));
                }
                if (along - v).abs() > self.opts.max_speed_error * v {
                    bad.push(format!("speed {along:.2} m/s instead of {v:.2}"));
                }
                if late {
                    bad.push("past the trigger point".into());
                }
                if bad.is_empty() {
                    p.opened = true;
                    self.valve_path = Some((p.path, s));
                    self.valve_due = Some((now + (tau - p.lat_on).max(0.0), true));
                } else {
                    let why = format!("spray could not start properly: {}", bad.join(", "));
                    self.retry(now, p.path, &why);
                    return None;
                }
            }
        } else if !p.closing {
            let over = lateral.abs() > self.opts.max_cross_track * 1.5
                || d_err.abs() > self.opts.max_distance_error * 1.5
                || along < 0.5 * v;
            p.over = if over { p.over + 1 } else { 0 };
            if p.over >= 2 && self.valve_due.is_none() {
                let why = format!(
                    "paint interrupted: cross-track {:.1} cm, wall distance off {:.1} cm, speed {along:.2} m/s",
                    lateral * 100.0,
                    d_err * 100.0
                );
                self.say(
                    Level::Warning,
                    format!("path {}: {why}", self.doc.paths[p.path].id),
                );
                self.interrupt_pass_with(now, &mut p, &why);
                self.after_pass(p.path, true);
                return None;
            }
            let tau = if along > 0.3 * v {
                (p.s_off - s) / along
            } else {
                f64::INFINITY
            };
            if tau - p.lat_off <= margin || s >= p.s_off {
                p.closing = true;
                self.closing_at = Some(p.to);
                self.valve_due = Some((now + (tau - p.lat_off).max(0.0), false));
            }
        }
        if now - p.last_progress_save > 0.5 && self.valve_open {
            p.last_progress_save = now;
            self.save();
        }
        if done {
            if self.valve_open || matches!(self.valve_due, Some((_, true))) {
                self.close_now(now);
            }
            let retries = self.state.paths.get(&p.path).map_or(0, |st| st.retries);
            self.last_pass.insert(p.path, (p.left, retries));
            self.after_pass(p.path, false);
            return None;
        }
        Some(p)
    }

    /// After a pass: brake; after an interrupted one, back off to the transit distance too (a
    /// finished one stays at the standoff, and the next path's route backs off or hops).
    fn after_pass(&mut self, _path: usize, interrupted: bool) {
        let transit = self.opts.transit();
        self.route.push_front(Leg::Brake { since: None });
        if let Some(f) = self.src.position().filter(|_| interrupted) {
            let back = Leg::Move {
                to: [f.pos[0], f.pos[1], transit],
                speed: super::timing::BACK_OFF_SPEED,
                start: None,
                tol: super::timing::BACK_OFF_TOL,
            };
            self.route.insert(1, back);
        }
    }

    fn interrupt_pass_with(&mut self, now: f64, p: &mut Pass, why: &str) {
        if p.opened || self.valve_open {
            self.close_now(now);
            let st = self.state.path_mut(&self.doc, p.path);
            st.retries += 1;
            let (retries, id) = (st.retries, st.id.clone());
            if retries > self.opts.retries {
                let reason = format!("{why} (after {} retries)", retries - 1);
                self.state.path_mut(&self.doc, p.path).skipped = Some(reason.clone());
                self.say(Level::Warning, format!("path {}: skipped: {reason}", id));
            }
            self.save();
        } else {
            self.valve_due = None;
        }
    }

    /// Interrupts the pass in progress, if any (`requeue`: paint its rest later).
    fn interrupt_pass(&mut self, now: f64, why: &str, requeue: bool) {
        if let Some(Leg::Pass(mut p)) = self.route.pop_front() {
            if p.opened && requeue {
                self.interrupt_pass_with(now, &mut p, why);
            } else if self.valve_open || p.opened {
                self.close_now(now);
                self.save();
            }
        } else if self.valve_open {
            self.close_now(now);
        }
        self.route.clear();
    }

    /// Counts a retry for path `i` when its last pass ran to its end (not interrupted nor
    /// retried, which count their own) and left no less of it to paint: the paint went on but
    /// its record did not advance, and flying the same stretch again could repeat without end.
    /// True when that skipped the path.
    fn unrecorded_pass(&mut self, i: usize, gaps: &[[f64; 2]]) -> bool {
        let Some((before, r)) = self.last_pass.remove(&i) else {
            return false;
        };
        let left: f64 = gaps.iter().map(|g| g[1] - g[0]).sum();
        if self.state.path_mut(&self.doc, i).retries != r || left <= before - MIN_PROGRESS {
            return false;
        }
        let why = format!(
            "its last pass was flown but its paint not recorded (a misplaced record, the valve not shown open, paint off the path or stale fixes; {:.1} cm still to paint)",
            left * 100.0
        );
        self.count_retry(i, &why, "painting it again")
    }

    /// Counts a retry of `path` for `why`: past `--retries` the path is skipped with that
    /// reason, else `again` is said with the count; the state is saved. True when skipped.
    fn count_retry(&mut self, path: usize, why: &str, again: &str) -> bool {
        let st = self.state.path_mut(&self.doc, path);
        st.retries += 1;
        let (retries, id) = (st.retries, st.id.clone());
        let skipped = retries > self.opts.retries;
        if skipped {
            let reason = format!("{why} (after {} retries)", self.opts.retries);
            self.state.path_mut(&self.doc, path).skipped = Some(reason.clone());
            self.say(Level::Warning, format!("path {id}: skipped: {reason}"));
        } else {
            self.say(
                Level::Warning,
                format!("path {id}: {why}; {again} ({retries} of {})", self.opts.retries),
            );
        }
        self.save();
        skipped
    }

    fn retry(&mut self, now: f64, path: usize, why: &str) {
        self.valve_due = None;
        self.count_retry(path, why, "looping back to retry");
        let _ = now;
        self.after_pass(path, true);
    }

    fn go_home(&mut self, _now: f64, why: String) {
        if self.ending.is_some() {
            return;
        }
        self.ending = Some(why);
        self.route.clear();
        let Some(fix) = self.src.position() else {
            self.route.push_back(Leg::Land);
            return;
        };
        let home = self.home.unwrap_or(fix.pos);
        let transit = self.opts.transit();
        let y = self.ground_y + self.opts.takeoff_height;
        let out = transit.max(home[2]);
        if self.valve_open {
            self.route.push_back(Leg::Brake { since: None });
        }
        if fix.pos[2] < out - super::timing::BACK_OFF_TOL - 0.01 {
            self.route.push_back(Leg::Move {
                to: [fix.pos[0], fix.pos[1], out],
                speed: super::timing::BACK_OFF_SPEED,
                start: None,
                tol: super::timing::BACK_OFF_TOL,
            });
        }
        self.route.push_back(Leg::Move {
            to: [home[0], y, out],
            speed: self.opts.travel_speed,
            start: None,
            tol: 0.15,
        });
        self.route.push_back(Leg::Move {
            to: [home[0], y, home[2]],
            speed: 0.5,
            start: None,
            tol: 0.1,
        });
        self.route.push_back(Leg::Land);
    }

    fn start_landing(&mut self, now: f64) {
        self.say(Level::Action, "landing");
        self.expected_mode = Some(copter::LAND);
        self.mode_sent = now;
        self.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]);
        self.phase = Phase::Landing { sent: now, tries: 1 };
    }

    fn landing(&mut self, now: f64, sent: f64, tries: u32) {
        let (mode, armed) = self.tel.mode().unwrap_or((copter::LAND, true));
        if !armed && now - sent > 0.5 {
            let why = self.ending.clone().unwrap_or_else(|| "landed".into());
            self.say(Level::Action, "landed and disarmed");
            self.save();
            if self.abort_after_land {
                self.finish(Outcome::Aborted(why));
            } else {
                self.finish(Outcome::Finished(why));
            }
            return;
        }
        if mode != copter::LAND && now - sent > 2.0 && tries < 5 {
            self.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]);
            self.mode_sent = now;
            self.phase = Phase::Landing {
                sent: now,
                tries: tries + 1,
            };
        }
    }

    // ---------------------------------------------------------------------------------------
    // Link loss.

    fn link_lost(&mut self, now: f64) {
        let since = self.tel.last_message.unwrap_or(now);
        let burst = self.valve_path.filter(|_| self.valve_open);
        self.say(
            Level::Warning,
            format!(
                "link to the vehicle lost (nothing for {:.1} s): valve off, holding",
                now - since
            ),
        );
        self.valve_due = None;
        self.valve_cmd(now, false);
        self.save();
        self.lost = Some(LinkLost { since, burst });
    }

    fn link_back(&mut self, now: f64, lost: LinkLost) {
        let gone = now - lost.since;
        self.say(
            Level::Warning,
            format!("link back after {gone:.1} s: valve off again"),
        );
        // A command of its own (the copies sent into the dead link say nothing of this one).
        self.valve_now = ValveCmd::default();
        self.valve_cmd(now, false);
        if !self.in_air() {
            return;
        }
        // Where did the paint stop? The drone went on along its last velocity setpoint for up
        // to GUID_TIMEOUT with the valve open: judged from the first position after the valve
        // off has taken effect (resolve_unseen).
        if let Some((path, s_last)) = lost.burst {
            self.valve_path = None;
            let lat = self.close_latency(path);
            self.marks.push(Mark {
                end: true,
                unseen: Some((s_last, now)),
                ..Mark::start(now + lat, path, s_last, now)
            });
            self.state.path_mut(&self.doc, path).retries += 1;
            self.count_paint(now + lat);
            self.save();
        }
        self.interrupt_pass(now, "link lost", false);
        if gone > self.opts.link_land_after {
            self.abort_after_land = true;
            self.go_home(now, format!("the link was lost for {gone:.0} s"));
        } else {
            self.hold = Some(Hold {
                since: now,
                fresh_since: None,
            });
        }
    }
}

/// The home position kept in the state file (for a resume in the air).
impl State {
    /// The take-off point recorded by the first flight, wall frame.
    pub fn extra_home(&self) -> Option<Wall3> {
        self.home
    }

    /// Records the take-off point.
    pub fn set_home(&mut self, p: Wall3) {
        if self.home.is_none() {
            self.home = Some(p);
        }
    }
}
