//! `sim`: a simulated drone, wall and spray can that speaks MAVLink like ArduPilot Copter.
//!
//! [`Sim`] is the whole world, advanced in fixed steps of [`Config::dt`] simulated seconds by
//! [`Sim::step`]; nothing in it reads a clock, a socket or the terminal, so it is deterministic
//! for a given [`Config::seed`] and the same sequence of messages. Messages from the ground
//! station or companion go in through [`Sim::handle`]; what the vehicle sends comes out of
//! [`Sim::take_outbox`]. [`run()`] ties it to a [`crate::mav::Link`] and the wall clock for the
//! binary (real time, or `speedup` times faster); tests drive the library directly in
//! lock-step, one fixed step at a time.
//!
//! The parts, each in its own module:
//! - [`physics`]: attitude and thrust following the autopilot after a delay and a lag, the
//!   tilted thrust vector, quadratic drag on the air-relative velocity, Dryden-like gusts, wall
//!   wash, the ground.
//! - [`sensors`]: positioning (50 Hz, 5 mm, 40 ms late) and LiDAR (7 Hz) with noise and latency.
//! - [`power`]: battery with voltage sag, paint can, valve with latency and jitter.
//! - [`paint`]: the nozzle's true pose, the cap's footprint with the standoff, range, transfer
//!   and drift, the paint log and the wall image.
//! - [`fault`]: the fault timeline.
//! - [`autopilot`]: the ArduPilot state machine: boot, modes, arming, commands, setpoints,
//!   RC, parameters, failsafes, telemetry; its own unit tests.
//!
//! Lock-step, as a test drives it (the autopilot boots as ArduPilot does: armable after
//! [`Config::boot_time`], 45 s by default; a lock-step test can shorten it, a MAVLink client
//! should wait for it):
//!
//! ```
//! use muralist::mav::{command_long, copter, dialect::MavCmd};
//! use muralist::sim::{Config, Sim};
//! let gcs = mavlink::MavHeader { system_id: 255, component_id: 190, sequence: 0 };
//! let mut sim = Sim::new(Config { boot_time: 2.0, ..Config::default() });
//! sim.run_until(2.5);
//! for (cmd, p) in [
//!     (MavCmd::MAV_CMD_DO_SET_MODE, [1.0, copter::GUIDED as f32, 0.0, 0.0, 0.0, 0.0, 0.0]),
//!     (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
//!     (MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]),
//! ] {
//!     sim.handle(&gcs, &command_long(cmd, p));
//! }
//! sim.run_until(12.0);
//! assert!((sim.body.pos[1] - 2.0).abs() < 0.05, "hovers 2 m up");
//! assert!(!sim.take_outbox().is_empty(), "acks, heartbeats and texts to send");
//! ```
//!
//! Frames: the world is in the wall frame (`x` along the wall, `y` up, `d` out of it); the
//! autopilot thinks in its local NED frame, as ArduPilot does. [`Config::frame`] (a
//! [`crate::mav::frame::WallFrame`], flight.md's mapping by default) converts between them at
//! the one boundary, [`Sim::step`] and the sensors; the drone starts on the ground at
//! [`Config::start`].

pub mod autopilot;
pub mod devices;
pub mod fault;
pub mod flags;
pub mod measure;
pub mod outputs;
pub mod paint;
pub mod physics;
pub mod power;
pub mod rng;
pub mod run;
pub mod sensors;

pub use autopilot::Autopilot;
pub use fault::{Fault, FaultKind};
pub use run::{RunOptions, Stop, run};

use crate::doc::Color;
use crate::error::{Error, Result};
use crate::mav::dialect::MavMessage;
use crate::mav::frame::WallFrame;
use autopilot::{Inputs, Setup, params::Params};
use paint::{Nozzle, PaintSample, Wall};
use physics::{Airframe, Body, V3, Wind};
use power::{Battery, Can, Valve};
use rng::Noise;
use sensors::Sensor;
use serde::Serialize;

/// Everything that sets up a simulation. Units: metres, seconds, radians, unless named.
#[derive(Debug, Clone)]
pub struct Config {
    /// Seed of every random draw.
    pub seed: u64,
    /// Physics step, s.
    pub dt: f64,
    /// Start position on the ground, wall frame `[x, y, d]`; the ground is at this `y`.
    pub start: V3,
    /// Start heading in the wall frame, rad; -pi/2 faces the wall.
    pub start_yaw: f64,
    /// Where the wall frame sits in the autopilot's local NED frame.
    pub frame: WallFrame,
    /// Latitude, longitude (degrees) and altitude (m) of the local NED origin.
    pub origin: [f64; 3],
    /// The airframe and its velocity loop.
    pub airframe: Airframe,
    /// Mean wind, wall frame, m/s.
    pub wind: V3,
    /// Gust standard deviation, m/s.
    pub gust: f64,
    /// Gust correlation time, s.
    pub gust_time: f64,
    /// Wall wash at contact, m/s², pushing off the wall.
    pub wash_peak: f64,
    /// Wall wash decay length, m.
    pub wash_length: f64,
    /// Distance over which the propellers' downwash fades beyond the front discs' edge, m.
    pub downwash_length: f64,
    /// Battery capacity, Ah.
    pub battery_ah: f64,
    /// Battery cells in series.
    pub battery_cells: u32,
    /// Battery internal resistance, ohm.
    pub battery_resistance: f64,
    /// Electrical power to hover, W.
    pub hover_power: f64,
    /// Avionics power, W (always drawn).
    pub avionics_power: f64,
    /// Paint in the can, g.
    pub paint_g: f64,
    /// Paint flow while spraying, g/s.
    pub flow: f64,
    /// The can's colour.
    pub color: Color,
    /// The valve unit's latency (servo travel and paint onset: the mean delay from the servo
    /// output changing to paint starting or stopping), s: drawn once per run from the seed,
    /// uniformly in `[MIN, MAX]` (equal: set).
    pub valve_latency: (f64, f64),
    /// Standard deviation of each event's delay beyond the 50 Hz PWM frame (the servo's own
    /// variation, cut at 2 sigma), s. The frame adds 0-20 ms, centred: +-10 ms.
    pub valve_jitter: f64,
    /// The nozzle.
    pub nozzle: Nozzle,
    /// Servo output (1-16) that drives the valve.
    pub spray_servo: u8,
    /// PWM that presses the valve, µs.
    pub pwm_pressed: u16,
    /// PWM that releases it, µs.
    pub pwm_released: u16,
    /// Positioning: rate Hz, noise sigma m, latency s.
    pub position_sensor: (f64, f64, f64),
    /// LiDAR: rate Hz, distance noise sigma m, latency s.
    pub lidar: (f64, f64, f64),
    /// Boot to armable, s: "ArduPilot Ready" at 8% of it (3 s at most), the GPS fix at 22/45,
    /// the EKF using it at 41/45, armable at the end (ArduPilot SITL: 45 s).
    pub boot_time: f64,
    /// Stream the common telemetry without being asked (a convenience ArduPilot lacks).
    pub unasked_streams: bool,
    /// Parameter overrides `NAME=VALUE` applied over the defaults at boot.
    pub params: Vec<String>,
    /// Faults on the timeline.
    pub faults: Vec<Fault>,
    /// Paint log samples per second while paint lands.
    pub paint_rate: f64,
    /// Trace samples per second.
    pub trace_rate: f64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 1,
            dt: 0.005,
            start: [0.0, 0.0, 2.0],
            start_yaw: -std::f64::consts::FRAC_PI_2,
            frame: WallFrame::default(),
            // ArduPilot SITL's default location (CMAC, Canberra).
            origin: [-35.363_261, 149.165_230, 584.0],
            airframe: Airframe::default(),
            wind: [0.0; 3],
            gust: 0.0,
            gust_time: 2.0,
            wash_peak: 0.6,
            wash_length: 0.25,
            downwash_length: 0.1,
            battery_ah: 10.0,
            battery_cells: 6,
            battery_resistance: 0.03,
            hover_power: 750.0,
            avionics_power: 10.0,
            paint_g: 400.0,
            flow: 1.2,
            color: Color([0, 0, 0]),
            valve_latency: (0.10, 0.20),
            valve_jitter: 0.002,
            nozzle: Nozzle::default(),
            spray_servo: 9,
            pwm_pressed: 1900,
            pwm_released: 1100,
            position_sensor: (50.0, 0.005, 0.04),
            lidar: (7.0, 0.005, 0.05),
            boot_time: 45.0,
            unasked_streams: false,
            params: Vec::new(),
            faults: Vec::new(),
            paint_rate: 50.0,
            trace_rate: 20.0,
        }
    }
}

impl Config {
    /// The autopilot's parameters: the defaults for this battery with [`Config::params`] applied.
    pub fn parameters(&self) -> Result<Params> {
        let mut p = Params::new(1000.0 * self.battery_ah, self.battery_cells);
        for s in &self.params {
            p.set_from(s).map_err(Error::Usage)?;
        }
        Ok(p)
    }

    /// What a crew should know before flying this configuration: a `--nozzle` that cannot come
    /// within the caps' standoff (5-10 cm) of the wall, level and facing it, while the guard stays
    /// clear (paint then lands wider and fainter than the plans expect, or not at all beyond the
    /// jet's range).
    pub fn warnings(&self) -> Vec<crate::Warning> {
        let front = self.airframe.rig.guard_front();
        let closest = front - self.nozzle.offset[0];
        let mut w = Vec::new();
        if closest > self.nozzle.range {
            w.push(
                crate::Warning::new(
                    "--nozzle",
                    format!(
                        "the nozzle {:.3} m ahead of the centre stays at least {closest:.3} m from the wall while the guard ({front:.3} m ahead) is clear: beyond the jet's {:.2} m range, no paint can land",
                        self.nozzle.offset[0], self.nozzle.range
                    ),
                )
                .of_kind("nozzle out of reach of the wall"),
            );
        } else if closest > crate::footprint::STANDOFF_MAX {
            w.push(
                crate::Warning::new(
                    "--nozzle",
                    format!(
                        "the nozzle {:.3} m ahead of the centre stays at least {closest:.3} m from the wall while the guard ({front:.3} m ahead) is clear: lines land wider and fainter than at the plans' 5-10 cm",
                        self.nozzle.offset[0]
                    ),
                )
                .of_kind("nozzle out of reach of the wall"),
            );
        }
        w
    }

    /// Refuses values the simulation cannot run with, naming the `sim` flag that sets each:
    /// a step above 0.05 s or below 0.0001 s, non-positive rates and sizes, a start closer to
    /// the wall than the reach of its guard, an unordered valve latency range (or one over 2 s),
    /// a valve jitter outside 0-0.1 s, a
    /// valve servo that drives a motor (1-6), equal pressed and released PWMs and a `--param`
    /// that is not `NAME=VALUE` of a served parameter.
    pub fn check(&self) -> Result<()> {
        use flags::positive;
        positive(self.dt, "dt")?;
        if self.dt > 0.05 {
            return Err(Error::Usage("--dt must be at most 0.05 s".into()));
        }
        // Bounded by design: the airframe's delay line holds delay/dt steps (5 GB at 1e-9 s).
        if self.dt < 1e-4 {
            return Err(Error::Usage(format!(
                "--dt {} s is below 0.0001 s (10 kHz, 25 times ArduPilot's 400 Hz loop)",
                self.dt
            )));
        }
        if !(self.gust.is_finite() && self.gust >= 0.0) {
            return Err(Error::Usage("--gust must be >= 0".into()));
        }
        positive(self.gust_time, "gust-time")?;
        positive(self.airframe.mass, "mass")?;
        positive(self.airframe.att_tau, "att-tau")?;
        let rig = &self.airframe.rig;
        let (front, what) = if rig.nozzle[0] > rig.guard_front() {
            (rig.nozzle[0], "nozzle")
        } else {
            (rig.guard_front(), "guard")
        };
        if self.start[2] <= front {
            return Err(Error::Usage(format!(
                "--start: d = {} m puts the drone against the wall (its {what} reaches {front:.3} m ahead)",
                self.start[2]
            )));
        }
        positive(self.battery_ah, "battery-ah")?;
        if self.battery_cells == 0 {
            return Err(Error::Usage("--cells must be at least 1".into()));
        }
        positive(self.hover_power, "hover-power")?;
        if !(self.paint_g.is_finite() && self.paint_g >= 0.0) {
            return Err(Error::Usage("--paint-g must be >= 0".into()));
        }
        positive(self.flow, "flow")?;
        let (min, max) = self.valve_latency;
        if !(min >= 0.0 && max >= min && max <= 2.0) {
            return Err(Error::Usage(
                "--valve-latency: expected S or MIN,MAX with 0 <= MIN <= MAX <= 2 s".into(),
            ));
        }
        if !(self.valve_jitter >= 0.0 && self.valve_jitter <= 0.1) {
            return Err(Error::Usage("--valve-jitter must be 0-0.1 s".into()));
        }
        if !(7..=16).contains(&self.spray_servo) {
            return Err(Error::Usage(
                "--spray-servo must be 7-16 (1-6 drive the motors)".into(),
            ));
        }
        if self.pwm_pressed == self.pwm_released {
            return Err(Error::Usage(
                "--pwm-pressed and --pwm-released must differ".into(),
            ));
        }
        if !(self.boot_time.is_finite() && self.boot_time >= 0.0) {
            return Err(Error::Usage("--boot-time must be >= 0".into()));
        }
        self.parameters()?;
        positive(self.paint_rate, "paint-rate")?;
        positive(self.trace_rate, "trace-rate")?;
        Ok(())
    }
}

/// One line of the trace (JSON Lines): the true state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceSample {
    /// Simulated time, s.
    pub t: f64,
    /// Position, wall frame, m.
    pub x: f64,
    /// Height in the wall frame, m.
    pub y: f64,
    /// Distance from the wall, m.
    pub d: f64,
    /// Velocity, wall frame, m/s.
    pub vel: [f64; 3],
    /// Heading (NED yaw), rad.
    pub yaw: f64,
    /// Flight mode name.
    pub mode: String,
    /// Armed.
    pub armed: bool,
    /// Valve open (paint coming out).
    pub valve: bool,
    /// Wind, m/s.
    pub wind: [f64; 3],
    /// Battery voltage, V.
    pub voltage: f64,
}

/// How a run ended in a crash.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Crash {
    /// When, s.
    pub t: f64,
    /// Where, wall frame.
    pub pos: V3,
    /// Speed at impact, m/s.
    pub speed: f64,
    /// What happened, e.g. `touched the wall`.
    pub what: String,
}

impl std::fmt::Display for Crash {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "crashed at t={:.2} s: {} at x={:.2} y={:.2} d={:.2} m, {:.2} m/s",
            self.t, self.what, self.pos[0], self.pos[1], self.pos[2], self.speed
        )
    }
}

/// The summary printed on exit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Simulated time, s.
    pub sim_time: f64,
    /// Time armed and off the ground, s.
    pub flight_time: f64,
    /// Distance flown, m.
    pub distance: f64,
    /// Highest speed, m/s.
    pub max_speed: f64,
    /// The crash, if any.
    pub crash: Option<Crash>,
    /// Paint sprayed, g.
    pub paint_used_g: f64,
    /// Paint that missed the wall (out of range or facing away), g.
    pub paint_wasted_g: f64,
    /// Paint left, g.
    pub paint_left_g: f64,
    /// Paint samples logged.
    pub paint_samples: usize,
    /// This run's valve unit: its latency, s.
    pub valve_latency: f64,
    /// The valve's events (command changes) and their delays, s.
    pub valve_events: power::ValveEvents,
    /// Battery left, percent.
    pub battery_left_pct: f64,
    /// Battery voltage at the end, V.
    pub battery_voltage: f64,
    /// Charge used, mAh.
    pub battery_used_mah: f64,
    /// MAVLink messages received.
    pub messages_in: u64,
    /// MAVLink messages sent.
    pub messages_out: u64,
    /// STATUSTEXT lines sent.
    pub statustexts: Vec<String>,
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "simulated {:.1} s, flew {:.1} s over {:.1} m (max {:.2} m/s)",
            self.sim_time, self.flight_time, self.distance, self.max_speed
        )?;
        match &self.crash {
            Some(c) => writeln!(f, "CRASH: {c}")?,
            None => writeln!(f, "no crash")?,
        }
        writeln!(
            f,
            "paint used {:.1} g ({:.1} g missed the wall), {:.1} g left, {} samples logged",
            self.paint_used_g, self.paint_wasted_g, self.paint_left_g, self.paint_samples
        )?;
        let e = &self.valve_events;
        if e.count > 0 {
            writeln!(
                f,
                "valve latency {:.3} s (this unit); {} changes took {:.3}-{:.3} s (mean {:.3} s)",
                self.valve_latency,
                e.count,
                e.min_delay,
                e.max_delay,
                e.sum_delay / e.count as f64
            )?;
        } else {
            writeln!(
                f,
                "valve latency {:.3} s (this unit); never commanded",
                self.valve_latency
            )?;
        }
        write!(
            f,
            "battery {:.0}% left, {:.2} V, {:.0} mAh used; {} messages in, {} out",
            self.battery_left_pct,
            self.battery_voltage,
            self.battery_used_mah,
            self.messages_in,
            self.messages_out
        )
    }
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct Sim {
    /// The configuration it was built from.
    pub cfg: Config,
    /// Simulated time since boot, s.
    pub t: f64,
    /// The true state of the drone.
    pub body: Body,
    /// The battery.
    pub battery: Battery,
    /// The paint can.
    pub can: Can,
    /// The valve.
    pub valve: Valve,
    /// The paint on the wall.
    pub wall: Wall,
    /// The autopilot: a state machine of its own, in local NED.
    pub ap: Autopilot,
    /// The true trajectory at [`Config::trace_rate`].
    pub trace: Vec<TraceSample>,
    /// The crash that ended the run.
    pub crash: Option<Crash>,
    /// The wind of the last step, m/s.
    pub wind_now: V3,
    /// MAVLink messages sent.
    pub messages_out: u64,
    noise: Noise,
    wind: Wind,
    pos_sensor: Sensor<3>,
    lidar: Sensor<2>,
    fix: Option<(f64, [f64; 3])>,
    outbox: Vec<MavMessage>,
    painting: bool,
    /// The last painting step's sample when it was not logged (the paint rate's interval had
    /// not passed): logged when the paint stops, so that a stroke ends where paint stopped.
    tail: Option<PaintSample>,
    next_paint: f64,
    next_trace: f64,
    flight_time: f64,
    distance: f64,
    max_speed: f64,
    wasted: f64,
    faults_started: Vec<bool>,
}

impl Sim {
    /// A new world: the drone disarmed on the ground at [`Config::start`], booting.
    ///
    /// A [`Config`] that [`Config::check`] refuses still builds (bad `--param` entries are
    /// skipped); check it first.
    pub fn new(cfg: Config) -> Sim {
        let noise = Noise::new(cfg.seed);
        let (pr, ps, pl) = cfg.position_sensor;
        let (lr, ls, ll) = cfg.lidar;
        let mut params = Params::new(1000.0 * cfg.battery_ah, cfg.battery_cells);
        for p in &cfg.params {
            let _ = params.set_from(p);
        }
        let ap = Autopilot::new(Setup {
            seed: cfg.seed,
            boot_time: cfg.boot_time,
            unasked_streams: cfg.unasked_streams,
            params,
            start: cfg.frame.to_ned(cfg.start),
            start_yaw: cfg.frame.heading_to_ned(cfg.start_yaw),
            origin: cfg.origin,
            dt: cfg.dt,
        });
        Sim {
            t: 0.0,
            body: Body::at(cfg.start, cfg.start_yaw),
            battery: Battery::new(cfg.battery_ah, cfg.battery_cells, cfg.battery_resistance),
            can: Can::new(cfg.paint_g, cfg.flow),
            valve: Valve::new(cfg.valve_latency, cfg.valve_jitter, cfg.seed),
            wall: Wall::default(),
            ap,
            trace: Vec::new(),
            crash: None,
            wind_now: cfg.wind,
            messages_out: 0,
            noise,
            wind: Wind::new(cfg.wind, cfg.gust, cfg.gust_time),
            pos_sensor: Sensor::new(pr, [ps; 3], pl),
            lidar: Sensor::new(lr, [ls, 0.2f64.to_radians()], ll),
            fix: None,
            outbox: Vec::new(),
            painting: false,
            tail: None,
            next_paint: 0.0,
            next_trace: 0.0,
            flight_time: 0.0,
            distance: 0.0,
            max_speed: 0.0,
            wasted: 0.0,
            faults_started: vec![false; cfg.faults.len()],
            cfg,
        }
    }

    /// True when a fault of `kind` acts now.
    pub fn fault_active(&self, kind: FaultKind) -> bool {
        self.cfg.faults.iter().any(|f| f.kind == kind && f.active(self.t))
    }

    /// True while the MAVLink link works (no `link-loss` fault now).
    pub fn link_up(&self) -> bool {
        !self.fault_active(FaultKind::LinkLoss)
    }

    /// True once the run is over (a crash).
    pub fn finished(&self) -> bool {
        self.crash.is_some()
    }

    /// Takes what the vehicle has sent since the last call.
    pub fn take_outbox(&mut self) -> Vec<MavMessage> {
        std::mem::take(&mut self.outbox)
    }

    /// Moves the autopilot's messages to the link (lost during a link loss).
    fn transmit(&mut self) {
        let msgs = self.ap.take_outbox();
        if self.link_up() {
            self.messages_out += msgs.len() as u64;
            self.outbox.extend(msgs);
        }
    }

    /// What the autopilot's sensors read now, in its local NED frame.
    fn inputs(&mut self) -> Inputs {
        let f = self.cfg.frame;
        let b = &self.body;
        Inputs {
            t: self.t,
            attitude: [b.roll, b.pitch, f.heading_to_ned(b.yaw)],
            yaw_rate: b.yaw_rate,
            vel: f.vec_to_ned(b.vel),
            fix: self.fix.take().map(|(t, p)| (t, f.to_ned(p))),
            lidar: self.lidar.latest().map(|(_, [d, _])| d),
            voltage: self.battery.voltage(),
            current: self.battery.current,
            used_mah: 1000.0 * self.battery.used_ah,
            used_wh: self.battery.used_wh,
            contact: b.on_ground,
            thrust_ratio: b.thrust_ratio(),
        }
    }

    /// The valve follows the spray servo's output: pressed at or past the midpoint of
    /// released..pressed; no pulses (0) leave it released.
    fn sync_valve(&mut self) {
        let pwm = self.ap.servo[usize::from(self.cfg.spray_servo - 1)];
        let (p, r) = (i32::from(self.cfg.pwm_pressed), i32::from(self.cfg.pwm_released));
        let mid = (p + r) / 2;
        let v = i32::from(pwm);
        let pressed = pwm != 0 && if p >= r { v >= mid } else { v <= mid };
        let t = self.t;
        self.valve.command(pressed, t);
    }

    /// Handles one message from the ground station or companion (dropped during a link loss).
    pub fn handle(&mut self, header: &mavlink::MavHeader, msg: &MavMessage) {
        if !self.link_up() {
            return;
        }
        self.ap.handle(header, msg);
        self.sync_valve();
        self.transmit();
    }

    /// Advances the world by one step of [`Config::dt`].
    pub fn step(&mut self) {
        if self.finished() {
            return;
        }
        let dt = self.cfg.dt;
        self.apply_faults();
        let mut wind = self.wind.step(&mut self.noise, dt);
        let gust: f64 = (self.cfg.faults.iter())
            .filter(|f| f.kind == FaultKind::Gust && f.active(self.t))
            .map(|f| f.size.unwrap_or(fault::GUST_SPEED))
            .sum();
        if gust > 0.0 {
            wind = physics::add(wind, [0.0, 0.0, -gust]);
        }
        self.wind_now = wind;
        let inputs = self.inputs();
        let targets = self.ap.update(&inputs);
        self.sync_valve();
        let control = physics::Control {
            roll: targets.roll,
            pitch: targets.pitch,
            yaw: self.cfg.frame.heading_from_ned(targets.yaw),
            thrust: targets.thrust,
        };
        let before = self.body.pos;
        let af = self.cfg.airframe.clone();
        let gap = physics::guard_gap(&af.rig, &self.pose());
        let wash = physics::wall_wash(gap, self.cfg.wash_peak, self.cfg.wash_length);
        let ground = self.cfg.start[1];
        let impact = self.body.step(&af, &control, wind, wash, ground, dt);
        if !self.body.on_ground {
            self.flight_time += dt;
        }
        self.t += dt;
        let speed = physics::norm(self.body.vel);
        self.max_speed = self.max_speed.max(speed);
        self.distance += physics::norm(physics::sub(self.body.pos, before));
        self.power(dt);
        self.sense();
        self.paint(dt);
        self.record_trace();
        if let Some(v) = impact
            && v > 3.0
        {
            self.crash_now(format!("hit the ground at {v:.1} m/s"));
        }
        if self.crash.is_none() && physics::guard_gap(&self.cfg.airframe.rig, &self.pose()) < 0.0 {
            self.crash_now(format!(
                "the propeller guard touched the wall (centre {:.3} m from the wall)",
                self.body.pos[2]
            ));
        }
        if self.crash.is_none() && physics::nozzle_gap(&self.cfg.airframe.rig, &self.pose()) <= 0.0 {
            self.crash_now(format!(
                "the nozzle hit the wall (centre {:.3} m from the wall)",
                self.body.pos[2]
            ));
        }
        self.transmit();
    }

    /// Runs steps until `t` reaches `until` (or the run ends).
    pub fn run_until(&mut self, until: f64) {
        while self.t + 1e-9 < until && !self.finished() {
            self.step();
        }
    }

    fn crash_now(&mut self, what: String) {
        self.crash = Some(Crash {
            t: self.t,
            pos: self.body.pos,
            speed: physics::norm(self.body.vel),
            what: what.clone(),
        });
        self.valve.command(false, self.t);
        self.end_stroke();
        self.ap.crash(&what);
        self.body.vel = [0.0; 3];
        self.transmit();
    }

    fn apply_faults(&mut self) {
        for i in 0..self.cfg.faults.len() {
            let f = self.cfg.faults[i];
            if !self.faults_started[i] && self.t >= f.at {
                self.faults_started[i] = true;
                match f.kind {
                    FaultKind::RcTakeover => {
                        // The pilot takes the sticks: throttle to mid (hold the height) and the
                        // mode switch to LOITER, or ALT_HOLD without a position estimate.
                        let ch = self.ap.params.get("FLTMODE_CH") as usize;
                        let pos = if self.ap.position_ok() { 3 } else { 2 };
                        if (1..=autopilot::rc::CHANNELS).contains(&ch) {
                            self.ap.rc.radio[ch - 1] = autopilot::rc::position_pwm(pos);
                        }
                        self.ap.rc.radio[2] = autopilot::rc::MID;
                    }
                    FaultKind::PaintOut => {
                        self.can.grams = 0.0;
                    }
                    _ => {}
                }
            }
        }
        self.battery.sag = if self.fault_active(FaultKind::BatterySag) {
            6.0
        } else {
            1.0
        };
    }

    fn power(&mut self, dt: f64) {
        let props = if self.ap.armed {
            self.cfg.hover_power * self.body.thrust_ratio().max(0.0).powf(1.5)
        } else {
            0.0
        };
        self.battery.draw(props + self.cfg.avionics_power, dt);
    }

    fn sense(&mut self) {
        let on = !self.fault_active(FaultKind::PositionLoss);
        let pos = self.body.pos;
        let yaw = self.body.yaw;
        self.pos_sensor.update(self.t, on, || pos, &mut self.noise);
        self.lidar.update(self.t, true, || [pos[2], yaw], &mut self.noise);
        if self.pos_sensor.take_fresh() {
            self.fix = self.pos_sensor.latest();
        }
        self.lidar.take_fresh();
    }

    fn paint(&mut self, dt: f64) {
        self.valve.update(self.t);
        if !self.valve.open {
            self.stop_painting();
            return;
        }
        let fraction = self.can.spray(dt);
        if fraction <= 0.0 {
            self.stop_painting();
            return;
        }
        let air = physics::add(self.wind_now, [0.0, -self.downwash(), 0.0]);
        let Some(hit) = self.cfg.nozzle.hit(&self.pose(), air) else {
            self.wasted += self.can.flow * dt * fraction;
            self.stop_painting();
            return;
        };
        self.wasted += self.can.flow * dt * fraction * (1.0 - hit.transfer);
        let (thickness, angle) = match hit.footprint {
            crate::footprint::Footprint::Bar { thickness, angle, .. } => (Some(thickness), Some(angle)),
            crate::footprint::Footprint::Disc { .. } => (None, None),
        };
        let sample = PaintSample {
            t: self.t,
            x: hit.x,
            y: hit.y,
            width: hit.width(),
            color: self.cfg.color,
            cap: self.cfg.nozzle.cap,
            thickness,
            angle,
            flow: Some(self.can.flow * fraction * hit.transfer),
        };
        if !self.painting || self.t + 1e-9 >= self.next_paint {
            let continues = self.painting;
            self.wall.add(sample, continues);
            self.tail = None;
            self.next_paint = self.t + 1.0 / self.cfg.paint_rate;
        } else {
            self.tail = Some(sample);
        }
        self.painting = true;
    }

    /// Ends a stroke: its last step's sample logged if the paint rate skipped it.
    fn stop_painting(&mut self) {
        if let Some(s) = self.tail.take() {
            debug_assert!(self.painting, "a tail is kept only while painting");
            self.wall.add(s, true);
        }
        self.painting = false;
    }

    /// Ends the stroke in progress, if any, when the run ends (its last step logged, as when
    /// the paint stops); a step after it starts a new stroke.
    pub fn end_stroke(&mut self) {
        self.stop_painting();
    }

    /// The body's true pose.
    pub fn pose(&self) -> paint::Pose {
        paint::Pose {
            pos: self.body.pos,
            roll: self.body.roll,
            pitch: self.body.pitch,
            yaw: self.body.yaw,
        }
    }

    /// The propellers' downwash where the jet crosses to the wall, m/s (downwards): the rotors'
    /// induced velocity `sqrt(T / (2 rho A))` over all six discs, fading with the jet's distance
    /// beyond the front discs' edge over [`Config::downwash_length`].
    pub fn downwash(&self) -> f64 {
        let rig = &self.cfg.airframe.rig;
        let thrust = self.cfg.airframe.mass * self.body.thrust.max(0.0);
        let area = 6.0 * std::f64::consts::PI * rig.prop * rig.prop;
        let induced = (thrust / (2.0 * 1.225 * area)).sqrt();
        let edge = rig.arm * 30f64.to_radians().cos() + rig.prop;
        let beyond = (self.cfg.nozzle.offset[0] - edge).max(0.0);
        induced * (-beyond / self.cfg.downwash_length.max(1e-3)).exp()
    }

    fn record_trace(&mut self) {
        if self.t + 1e-9 < self.next_trace {
            return;
        }
        self.next_trace += 1.0 / self.cfg.trace_rate;
        let b = &self.body;
        self.trace.push(TraceSample {
            t: self.t,
            x: b.pos[0],
            y: b.pos[1],
            d: b.pos[2],
            vel: b.vel,
            yaw: b.yaw,
            mode: crate::mav::copter::name(self.ap.mode),
            armed: self.ap.armed,
            valve: self.valve.open,
            wind: self.wind_now,
            voltage: self.battery.voltage(),
        });
    }

    /// The summary of the run so far.
    pub fn summary(&self) -> Summary {
        Summary {
            sim_time: self.t,
            flight_time: self.flight_time,
            distance: self.distance,
            max_speed: self.max_speed,
            crash: self.crash.clone(),
            paint_used_g: self.can.used,
            paint_wasted_g: self.wasted,
            paint_left_g: self.can.grams,
            paint_samples: self.wall.samples.len(),
            valve_latency: self.valve.latency,
            valve_events: self.valve.events,
            battery_left_pct: 100.0 * self.battery.soc(),
            battery_voltage: self.battery.voltage(),
            battery_used_mah: 1000.0 * self.battery.used_ah,
            messages_in: self.ap.messages_in,
            messages_out: self.messages_out,
            statustexts: self.ap.texts.clone(),
        }
    }

    /// The trace as JSON Lines.
    pub fn trace_jsonl(&self) -> String {
        let mut s = String::new();
        for t in &self.trace {
            s.push_str(&serde_json::to_string(t).expect("trace samples serialise"));
            s.push('\n');
        }
        s
    }

    /// The paint samples so far.
    pub fn paint_log(&self) -> &[PaintSample] {
        &self.wall.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The usage message of `c.check()`, or a panic if `c` passes.
    fn refused(c: Config) -> String {
        match c.check() {
            Err(Error::Usage(m)) => m,
            other => panic!("expected a usage error, got {other:?}"),
        }
    }

    #[test]
    fn a_nozzle_the_guard_keeps_off_the_wall_is_warned() {
        assert!(
            Config::default().warnings().is_empty(),
            "the boom reaches past the guard"
        );
        let at = |f: f64| {
            let mut c = Config::default();
            c.nozzle.offset[0] = f;
            c.warnings()
        };
        // The old 0.3 m: 0.176 m from the wall at best, within the jet's range but not the caps'.
        let w = at(0.3);
        assert_eq!(w.len(), 1);
        assert!(
            w[0].what.contains("at least 0.176 m") && w[0].what.contains("wider"),
            "{}",
            w[0].what
        );
        let w = at(0.1);
        assert!(w[0].what.contains("no paint can land"), "{}", w[0].what);
        assert!(at(0.4).is_empty(), "7.6 cm at best: within 5-10 cm");
    }

    #[test]
    fn the_default_config_and_edge_values_pass() {
        Config::default().check().unwrap();
        let edges = Config {
            dt: 0.05,
            gust: 0.0,
            paint_g: 0.0,
            boot_time: 0.0,
            valve_latency: (0.0, 0.0),
            spray_servo: 16,
            start: [0.0, 0.0, 0.61],
            ..Config::default()
        };
        edges.check().unwrap();
        Config {
            spray_servo: 7,
            pwm_pressed: 1000,
            pwm_released: 2000,
            ..Config::default()
        }
        .check()
        .unwrap();
    }

    #[test]
    fn each_range_check_names_its_flag() {
        let d = Config::default;
        let af = |f: fn(&mut Airframe)| {
            let mut a = Airframe::default();
            f(&mut a);
            Config {
                airframe: a,
                ..Config::default()
            }
        };
        for (c, msg) in [
            (Config { dt: 0.0, ..d() }, "--dt must be a number > 0, not 0"),
            (Config { dt: 0.051, ..d() }, "--dt must be at most 0.05 s"),
            (Config { gust: -0.1, ..d() }, "--gust must be >= 0"),
            (
                Config {
                    gust: f64::NAN,
                    ..d()
                },
                "--gust must be >= 0",
            ),
            (
                Config {
                    gust_time: 0.0,
                    ..d()
                },
                "--gust-time must be a number > 0, not 0",
            ),
            (af(|a| a.mass = -1.0), "--mass must be a number > 0, not -1"),
            (
                af(|a| a.att_tau = f64::INFINITY),
                "--att-tau must be a number > 0, not inf",
            ),
            (
                Config {
                    start: [0.0, 0.0, 0.45],
                    ..d()
                },
                "--start: d = 0.45 m puts the drone against the wall (its nozzle reaches 0.600 m ahead)",
            ),
            (
                Config {
                    battery_ah: 0.0,
                    ..d()
                },
                "--battery-ah must be a number > 0, not 0",
            ),
            (
                Config {
                    battery_cells: 0,
                    ..d()
                },
                "--cells must be at least 1",
            ),
            (
                Config {
                    hover_power: -5.0,
                    ..d()
                },
                "--hover-power must be a number > 0, not -5",
            ),
            (Config { paint_g: -1.0, ..d() }, "--paint-g must be >= 0"),
            (Config { flow: 0.0, ..d() }, "--flow must be a number > 0, not 0"),
            (
                Config {
                    valve_latency: (-0.1, 0.2),
                    ..d()
                },
                "--valve-latency: expected S or MIN,MAX with 0 <= MIN <= MAX <= 2 s",
            ),
            (
                Config {
                    valve_latency: (0.3, 0.2),
                    ..d()
                },
                "--valve-latency: expected S or MIN,MAX with 0 <= MIN <= MAX <= 2 s",
            ),
            (
                Config {
                    valve_latency: (0.1, f64::INFINITY),
                    ..d()
                },
                "--valve-latency: expected S or MIN,MAX with 0 <= MIN <= MAX <= 2 s",
            ),
            (
                Config {
                    valve_jitter: f64::NAN,
                    ..d()
                },
                "--valve-jitter must be 0-0.1 s",
            ),
            (
                Config {
                    spray_servo: 6,
                    ..d()
                },
                "--spray-servo must be 7-16 (1-6 drive the motors)",
            ),
            (
                Config {
                    spray_servo: 17,
                    ..d()
                },
                "--spray-servo must be 7-16 (1-6 drive the motors)",
            ),
            (
                Config {
                    pwm_pressed: 1500,
                    pwm_released: 1500,
                    ..d()
                },
                "--pwm-pressed and --pwm-released must differ",
            ),
            (
                Config {
                    boot_time: -1.0,
                    ..d()
                },
                "--boot-time must be >= 0",
            ),
            (
                Config {
                    params: vec!["GUID_TIMEOUT".into()],
                    ..d()
                },
                "--param GUID_TIMEOUT: expected NAME=VALUE",
            ),
            (
                Config {
                    params: vec!["NO_SUCH=1".into()],
                    ..d()
                },
                "--param NO_SUCH=1: no parameter NO_SUCH (docs/ardupilot.md lists them)",
            ),
            (
                Config {
                    paint_rate: 0.0,
                    ..d()
                },
                "--paint-rate must be a number > 0, not 0",
            ),
            (
                Config {
                    trace_rate: f64::NAN,
                    ..d()
                },
                "--trace-rate must be a number > 0, not NaN",
            ),
        ] {
            assert_eq!(refused(c), msg);
        }
    }
}
