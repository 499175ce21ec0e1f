//! `sim` end to end: the simulated vehicle in lock-step through the library (fixed steps, no
//! clock), and the real binary over loopback MAVLink with a Rust client.

use crate::common;

use mavlink::MavHeader;
use muralist::mav::dialect::{self, MavCmd, MavMessage, MavResult};
use muralist::mav::{Address, Link, command_long, copter, gcs_heartbeat, statustext, typemask};
use muralist::sim::{Config, Fault, FaultKind, Sim};
use std::time::{Duration, Instant};

const GCS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 190,
    sequence: 0,
};

/// A scripted ground station driving a [`Sim`] in lock-step.
struct Gcs {
    sim: Sim,
    got: Vec<(f64, MavMessage)>,
}

impl Gcs {
    fn new(cfg: Config) -> Gcs {
        Gcs {
            sim: Sim::new(cfg),
            got: Vec::new(),
        }
    }

    fn collect(&mut self) {
        let t = self.sim.t;
        self.got
            .extend(self.sim.take_outbox().into_iter().map(|m| (t, m)));
    }

    fn send(&mut self, m: MavMessage) {
        self.sim.handle(&GCS, &m);
        self.collect();
    }

    /// Sends a command and returns the result of its COMMAND_ACK (sent at once).
    fn cmd(&mut self, cmd: MavCmd, p: [f32; 7]) -> Option<MavResult> {
        let before = self.got.len();
        self.send(command_long(cmd, p));
        self.got[before..].iter().find_map(|(_, m)| match m {
            MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.result),
            _ => None,
        })
    }

    fn run(&mut self, secs: f64) {
        self.run_with(secs, f64::INFINITY, |_| {});
    }

    /// Runs `secs`, calling `f` every `every` seconds (first call at once).
    fn run_with(&mut self, secs: f64, every: f64, mut f: impl FnMut(&mut Gcs)) {
        let end = self.sim.t + secs;
        let mut next = self.sim.t;
        while self.sim.t + 1e-9 < end && !self.sim.finished() {
            if self.sim.t + 1e-9 >= next {
                f(self);
                next += every;
            }
            self.sim.step();
            self.collect();
        }
    }

    fn set_mode(&mut self, mode: u32) -> Option<MavResult> {
        self.cmd(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    fn arm(&mut self) -> Option<MavResult> {
        self.cmd(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    fn takeoff(&mut self, alt: f32) -> Option<MavResult> {
        self.cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt])
    }

    /// Asks for message `id` every `secs` seconds (ArduPilot sends nothing unasked).
    fn stream(&mut self, id: u32, secs: f64) {
        assert_eq!(
            self.cmd(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                [id as f32, (secs * 1e6) as f32, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            Some(MavResult::MAV_RESULT_ACCEPTED)
        );
    }

    /// Waits for the boot, GUIDED, arms, takes off to `alt` m and settles.
    fn airborne(&mut self, alt: f32) {
        self.run(self.sim.cfg.boot_time + 0.1 - self.sim.t);
        assert_eq!(
            self.set_mode(copter::GUIDED),
            Some(MavResult::MAV_RESULT_ACCEPTED)
        );
        assert_eq!(self.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
        assert_eq!(self.takeoff(alt), Some(MavResult::MAV_RESULT_ACCEPTED));
        self.run(10.0);
        let y = self.sim.body.pos[1] - self.sim.cfg.start[1];
        assert!((y - f64::from(alt)).abs() < 0.1, "took off to {y} m");
    }

    fn texts(&self) -> Vec<String> {
        self.got
            .iter()
            .filter_map(|(_, m)| match m {
                MavMessage::STATUSTEXT(s) => Some(statustext(s)),
                _ => None,
            })
            .collect()
    }

    fn count(&self, from: f64, to: f64, pick: impl Fn(&MavMessage) -> bool) -> usize {
        self.got
            .iter()
            .filter(|(t, m)| *t >= from && *t < to && pick(m))
            .count()
    }
}

/// A SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED with wall-frame velocity `[vx, vy, vd]`.
fn velocity(v: [f64; 3], mask: u16, yaw: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(dialect::SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx: v[0] as f32,
        vy: v[2] as f32,
        vz: -v[1] as f32,
        yaw,
        type_mask: dialect::PositionTargetTypemask::from_bits_truncate(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
        ..dialect::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    })
}

/// A position target at wall-frame `p`.
fn position(p: [f64; 3]) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(dialect::SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: p[0] as f32,
        y: p[2] as f32,
        z: -p[1] as f32,
        type_mask: dialect::PositionTargetTypemask::from_bits_truncate(typemask::POSITION),
        target_system: 1,
        target_component: 1,
        coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
        ..dialect::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    })
}

/// A short boot (2 s): the sim's own tests of other things need not wait the 45 s of ArduPilot's
/// (which `boot_takes_45_s_...` pins).
fn calm() -> Config {
    Config {
        boot_time: 2.0,
        // The nozzle (0.6 m ahead on its boom) at the plans' 7.5 cm standoff.
        start: [0.0, 0.0, 0.675],
        ..Config::default()
    }
}

/// The trajectory of 20 s at 0.5 m/s along the wall (facing it) under `gust`.
fn fly_along(gust: f64, seed: u64) -> Vec<[f64; 3]> {
    let mut g = Gcs::new(Config { gust, seed, ..calm() });
    g.airborne(3.0);
    let mut track = Vec::new();
    g.run_with(20.0, 0.05, |g| {
        g.send(velocity(
            [0.5, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ));
        track.push(g.sim.body.pos);
    });
    track
}

#[test]
fn under_gusts_a_constant_velocity_command_drifts() {
    let still = fly_along(0.0, 3);
    let gusty = fly_along(1.5, 3);
    // In calm air the line is straight: height and standoff held to a few millimetres.
    let off_line = still
        .iter()
        .skip(40)
        .map(|p| (p[1] - still[0][1]).abs().max((p[2] - still[0][2]).abs()))
        .fold(0.0f64, f64::max);
    assert!(off_line < 0.01, "calm: {off_line} m off the line");
    let drift = still
        .iter()
        .zip(&gusty)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt())
        .fold(0.0f64, f64::max);
    assert!(drift > 0.1, "gusts push the drone {drift} m off the calm track");
    assert!(drift < 1.0, "but the loops bring it back: {drift} m");
}

#[test]
fn flying_into_the_wall_is_a_crash_that_ends_the_run() {
    let mut g = Gcs::new(calm());
    g.airborne(2.0);
    g.run_with(10.0, 0.05, |g| {
        g.send(velocity([0.0, 0.0, -1.0], typemask::VELOCITY, 0.0))
    });
    let c = g.sim.crash.clone().expect("a crash");
    assert!(c.what.contains("wall"), "{}", c.what);
    // The nozzle's tip on its boom (0.60 m ahead of the centre, 12 cm past the guard) met the
    // wall first, a few cm of travel at most past it in one step.
    let front = g.sim.cfg.airframe.rig.nozzle[0];
    assert!(front > g.sim.cfg.airframe.rig.guard_front());
    assert!(c.pos[2] <= front && c.pos[2] > front - 0.05, "{c:?}");
    assert!(c.what.contains("nozzle"), "{}", c.what);
    assert!(g.sim.finished() && !g.sim.ap.armed);
    assert!(g.texts().iter().any(|t| t.starts_with("Crash:")));
    let t = g.sim.t;
    g.sim.step();
    assert_eq!(g.sim.t, t, "a crashed run does not go on");
    assert!(g.sim.summary().crash.is_some());
}

#[test]
fn battery_and_paint_run_down_at_the_stated_rates() {
    let mut g = Gcs::new(calm());
    g.airborne(2.0);
    let used0 = g.sim.battery.used_ah;
    let mut expect = 0.0;
    let (p, a) = (g.sim.cfg.hover_power, g.sim.cfg.avionics_power);
    g.run_with(60.0, 0.1, |g| {
        expect += (p + a) / g.sim.battery.voltage() * 0.1 / 3600.0;
    });
    let used = g.sim.battery.used_ah - used0;
    assert!(
        (used - expect).abs() < 0.03 * expect,
        "hover draws {used} Ah in 60 s, expected {expect}"
    );
    // Paint: open the valve facing the wall for 10 s.
    let grams0 = g.sim.can.grams;
    assert_eq!(
        g.cmd(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    g.run(10.0);
    g.cmd(
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [9.0, 1100.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    g.run(1.0);
    let sprayed = grams0 - g.sim.can.grams;
    let flow = g.sim.cfg.flow;
    // 10 s minus the opening latency plus the closing latency: within 0.1 s of 10 s.
    assert!(
        (sprayed - 10.0 * flow).abs() <= 0.1 * flow + 1e-9,
        "sprayed {sprayed} g"
    );
    let n = g.sim.paint_log().len() as f64;
    assert!(
        (n - 10.0 * g.sim.cfg.paint_rate).abs() <= 6.0,
        "{n} paint samples"
    );
}

/// The times paint started on the wall after each of 20 presses of the valve, hovering at the
/// standoff, less the time of the press; and the sim.
fn valve_delays(cfg: Config) -> (Vec<f64>, Sim) {
    let mut g = Gcs::new(cfg);
    g.airborne(2.0);
    let servo = |g: &mut Gcs, pwm: f32| {
        let r = g.cmd(MavCmd::MAV_CMD_DO_SET_SERVO, [9.0, pwm, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(r, Some(MavResult::MAV_RESULT_ACCEPTED));
    };
    let mut delays = Vec::new();
    for i in 0..20 {
        // Presses fall anywhere in the 20 ms PWM frame.
        g.run(0.5 + 0.0035 * f64::from(i));
        let pressed = g.sim.t;
        servo(&mut g, 1900.0);
        g.run(0.6);
        servo(&mut g, 1100.0);
        let first = g
            .sim
            .paint_log()
            .iter()
            .find(|s| s.t > pressed)
            .expect("paint landed");
        delays.push(first.t - pressed);
    }
    (delays, g.sim)
}

#[test]
fn the_valve_is_one_unit_late_by_its_latency_give_or_take_a_pwm_frame() {
    let (delays, sim) = valve_delays(calm());
    let unit = sim.valve.latency;
    assert!((0.10..0.20).contains(&unit), "drawn from 0.10-0.20 s: {unit}");
    let (lo, hi) = (
        delays.iter().cloned().fold(f64::INFINITY, f64::min),
        delays.iter().cloned().fold(0.0, f64::max),
    );
    // Half a 20 ms frame and 2 sigma (4 ms) of the servo either side; paint shows at the next
    // 5 ms physics step.
    let dt = sim.cfg.dt;
    assert!(
        lo >= unit - 0.014 - 1e-9 && hi <= unit + 0.014 + dt + 1e-9,
        "paint {lo:.4}-{hi:.4} s after the press, the unit's latency {unit:.4} s"
    );
    assert!(hi - lo > 0.008, "events differ by the PWM frame: {lo:.4}-{hi:.4}");
    let s = sim.summary();
    assert_eq!(s.valve_events.count, 40, "20 presses and 20 releases");
    assert!(s.valve_events.min_delay >= unit - 0.014 && s.valve_events.max_delay <= unit + 0.014);
    // Another seed is another unit; a set latency is kept, and the jitter is the frame's alone.
    let other = valve_delays(Config { seed: 2, ..calm() }).1.valve.latency;
    assert!((other - unit).abs() > 1e-6, "seed 2's unit {other} vs {unit}");
    let (set, sim) = valve_delays(Config {
        valve_latency: (0.15, 0.15),
        valve_jitter: 0.0,
        ..calm()
    });
    assert_eq!(sim.valve.latency, 0.15);
    assert!(
        set.iter().all(|d| (0.14 - 1e-9..=0.16 + dt + 1e-9).contains(d)),
        "{set:?}"
    );
}

#[test]
fn arming_and_takeoff_are_refused_as_ardupilot_refuses_them() {
    let mut g = Gcs::new(Config {
        boot_time: 45.0,
        ..Config::default()
    });
    g.run(5.0);
    // Before the EKF is ready GUIDED is accepted, as on ArduPilot, and arming says why not.
    assert_eq!(g.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_FAILED));
    assert!(
        g.texts().iter().any(|t| t.starts_with("Arm: ")),
        "{:?}",
        g.texts()
    );
    g.run(41.0);
    // Takeoff outside GUIDED, or disarmed: FAILED.
    assert_eq!(
        g.set_mode(copter::STABILIZE),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!(g.takeoff(2.0), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(g.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.takeoff(2.0), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(g.set_mode(copter::AUTO), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.takeoff(2.0), Some(MavResult::MAV_RESULT_ACCEPTED));
    g.run(4.0);
    // Disarming in flight is refused; unknown commands are unsupported.
    assert_eq!(
        g.cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]),
        Some(MavResult::MAV_RESULT_FAILED)
    );
    assert_eq!(
        g.cmd(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [3.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_FAILED),
        "servo 3 drives a motor"
    );
    assert!(
        g.texts()
            .iter()
            .any(|t| t == "ServoRelayEvent: Channel 3 is already in use")
    );
    assert_eq!(
        g.cmd(MavCmd::MAV_CMD_DO_DIGICAM_CONTROL, [0.0; 7]),
        Some(MavResult::MAV_RESULT_UNSUPPORTED)
    );
    // A low battery refuses to arm.
    let mut g = Gcs::new(calm());
    g.sim.battery.used_ah = 0.85 * g.sim.battery.capacity_ah;
    g.run(2.5);
    assert_eq!(g.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_FAILED));
    assert!(g.texts().iter().any(|t| t.starts_with("Arm: Battery 1 below")));
}

#[test]
fn type_masks_are_read_as_ardupilot_reads_them() {
    let mut g = Gcs::new(calm());
    g.airborne(3.0);
    // Position only (3576): goes there.
    let target = [1.0, 4.0, 2.5];
    g.send(position(target));
    g.run(10.0);
    let p = g.sim.body.pos;
    assert!(
        (p[0] - 1.0).abs() < 0.05 && (p[1] - 4.0).abs() < 0.05 && (p[2] - 2.5).abs() < 0.05,
        "{p:?}"
    );
    // The yaw was left out: the nose turned along the travel (WP_YAW_BEHAVIOR 2), away from the
    // wall, as ArduPilot's does.
    let off = (g.sim.body.yaw + std::f64::consts::FRAC_PI_2).abs();
    assert!(off > 20f64.to_radians(), "turned {} degrees", off.to_degrees());
    // Velocity + yaw (2503): moves and turns.
    let yaw = -80f32.to_radians();
    g.run_with(4.0, 0.05, |g| {
        g.send(velocity([0.3, 0.0, 0.0], typemask::VELOCITY_YAW, yaw))
    });
    assert!((g.sim.body.vel[0] - 0.3).abs() < 0.03);
    assert!(
        (g.sim.body.yaw - f64::from(yaw)).abs() < 0.01,
        "yaw {}",
        g.sim.body.yaw
    );
    // Velocity only (3527) keeps the heading.
    g.run_with(1.0, 0.05, |g| {
        g.send(velocity([0.0, 0.0, 0.0], typemask::VELOCITY, 1.0))
    });
    assert!((g.sim.body.yaw - f64::from(yaw)).abs() < 0.01);
    // Acceleration only (ArduPilot's set_accel): 0.5 m/s² along x for 1 s gives about 0.5 m/s.
    let accel_only = 0b1100_0011_1111; // position and velocity ignored, acceleration used
    let accel = |a: f32| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(dialect::SET_POSITION_TARGET_LOCAL_NED_DATA {
            afx: a,
            type_mask: dialect::PositionTargetTypemask::from_bits_truncate(accel_only),
            target_system: 1,
            target_component: 1,
            coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
            ..dialect::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
        })
    };
    g.run_with(1.0, 0.05, |g| g.send(accel(0.5)));
    let v = g.sim.body.vel[0];
    assert!((0.35..0.65).contains(&v), "accelerated to {v} m/s");
    // What ArduPilot cannot use stops the drone at once (no 3 s wait), silently: a mask that
    // ignores everything, an unsupported frame, a NaN velocity.
    let texts = g.texts().len();
    let moving = |g: &mut Gcs| {
        g.run_with(3.0, 0.05, |g| {
            g.send(velocity([0.5, 0.0, 0.0], typemask::VELOCITY, 0.0))
        });
        assert!((g.sim.body.vel[0] - 0.5).abs() < 0.03);
    };
    let mut nan = velocity([0.5, 0.0, 0.0], typemask::VELOCITY, 0.0);
    if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) = &mut nan {
        sp.vx = f32::NAN;
    }
    let mut global = velocity([0.5, 0.0, 0.0], typemask::VELOCITY, 0.0);
    if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) = &mut global {
        sp.coordinate_frame = dialect::MavFrame::MAV_FRAME_GLOBAL;
    }
    for (what, bad) in [
        ("all ignored", velocity([0.5, 0.0, 0.0], 0x0FFF, 0.0)),
        ("frame GLOBAL", global),
        ("NaN", nan),
    ] {
        moving(&mut g);
        g.send(bad);
        g.run(2.0);
        assert!(
            g.sim.body.vel[0].abs() < 0.05,
            "{what}: stops within 2 s, v = {}",
            g.sim.body.vel[0]
        );
    }
    assert_eq!(g.texts().len(), texts, "silently, as ArduPilot");
}

#[test]
#[allow(deprecated)]
fn mode_changes_and_heartbeats_look_like_ardupilot() {
    let mut g = Gcs::new(calm());
    g.run(1.5);
    let last_hb = |g: &Gcs| {
        g.got
            .iter()
            .rev()
            .find_map(|(_, m)| match m {
                MavMessage::HEARTBEAT(h) => Some(h.clone()),
                _ => None,
            })
            .expect("a heartbeat")
    };
    let hb = last_hb(&g);
    assert_eq!(hb.custom_mode, copter::STABILIZE, "boots in STABILIZE");
    assert_eq!(hb.system_status, dialect::MavState::MAV_STATE_STANDBY);
    assert!(
        hb.base_mode
            .contains(dialect::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    );
    // MAV_CMD_DO_SET_MODE without the custom-mode flag: DENIED, as ArduPilot's _set_mode_common.
    assert_eq!(
        g.cmd(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [0.0, copter::GUIDED as f32, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_DENIED)
    );
    assert_eq!(g.sim.ap.mode, copter::STABILIZE);
    // SET_MODE changes the mode; ArduPilot's ack of it (command 11) is not a MAV_CMD, so none.
    let before = g.got.len();
    g.send(MavMessage::SET_MODE(dialect::SET_MODE_DATA {
        custom_mode: copter::LOITER,
        target_system: 1,
        base_mode: dialect::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    }));
    assert_eq!(g.sim.ap.mode, copter::LOITER);
    assert!(
        !g.got[before..]
            .iter()
            .any(|(_, m)| matches!(m, MavMessage::COMMAND_ACK(_)))
    );
    g.run(1.1);
    let hb = last_hb(&g);
    assert_eq!(hb.custom_mode, copter::LOITER);
    assert!(
        hb.base_mode
            .contains(dialect::MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED),
        "LOITER runs the position controller"
    );
    // Armed on the ground is still STANDBY; in flight ACTIVE.
    assert_eq!(g.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    g.run(1.1);
    let hb = last_hb(&g);
    assert_eq!(hb.system_status, dialect::MavState::MAV_STATE_STANDBY);
    assert!(
        hb.base_mode
            .contains(dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    );
    assert_eq!(g.takeoff(2.0), Some(MavResult::MAV_RESULT_ACCEPTED));
    g.run(3.0);
    assert_eq!(last_hb(&g).system_status, dialect::MavState::MAV_STATE_ACTIVE);
    // Takeoff again while flying: FAILED, as ArduPilot (do_user_takeoff needs land_complete).
    assert_eq!(g.takeoff(3.0), Some(MavResult::MAV_RESULT_FAILED));
}

#[test]
fn a_velocity_target_that_is_not_renewed_for_3_s_stops_the_drone() {
    let mut g = Gcs::new(calm());
    g.airborne(3.0);
    g.run_with(3.0, 0.05, |g| {
        g.send(velocity(
            [0.4, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ))
    });
    g.run(2.9);
    assert!(
        (g.sim.body.vel[0] - 0.4).abs() < 0.03,
        "still flying the old target: {}",
        g.sim.body.vel[0]
    );
    g.run(2.0);
    assert!(
        g.sim.body.vel[0].abs() < 0.05,
        "stopped after GUID_TIMEOUT: {}",
        g.sim.body.vel[0]
    );
    let x = g.sim.body.pos[0];
    g.run(3.0);
    assert!((g.sim.body.pos[0] - x).abs() < 0.05, "and holds");
    // GUID_TIMEOUT acts: at 1 s the same target stops sooner.
    let mut g = Gcs::new(Config {
        params: vec!["GUID_TIMEOUT=1".into()],
        ..calm()
    });
    g.airborne(3.0);
    g.run_with(3.0, 0.05, |g| {
        g.send(velocity(
            [0.4, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ))
    });
    g.run(2.8);
    assert!(
        g.sim.body.vel[0].abs() < 0.05,
        "GUID_TIMEOUT=1: {}",
        g.sim.body.vel[0]
    );
}

#[test]
fn rc_takeover_switches_to_loiter_and_guided_setpoints_stop_working() {
    let mut cfg = calm();
    cfg.faults = vec![Fault::parse("rc-takeover@16").unwrap()];
    let mut g = Gcs::new(cfg);
    g.airborne(3.0);
    assert!(g.sim.t < 16.0);
    g.run_with(16.0 - g.sim.t + 3.0, 0.05, |g| {
        g.send(velocity([0.4, 0.0, 0.0], typemask::VELOCITY, 0.0))
    });
    assert_eq!(g.sim.ap.mode, copter::LOITER);
    let mode_at = |t: f64| {
        g.got
            .iter()
            .filter(|(tt, _)| *tt <= t)
            .filter_map(|(_, m)| match m {
                MavMessage::HEARTBEAT(h) => Some(h.custom_mode),
                _ => None,
            })
            .next_back()
    };
    assert_eq!(mode_at(15.9), Some(copter::GUIDED));
    assert_eq!(
        mode_at(17.1),
        Some(copter::LOITER),
        "the heartbeat tells within a second"
    );
    assert!(
        g.sim.body.vel[0].abs() < 0.05,
        "LOITER ignores velocity setpoints and holds"
    );
}

#[test]
fn link_loss_silences_the_link_and_the_guided_timeout_stops_the_drone() {
    let mut cfg = calm();
    cfg.faults = vec![Fault::parse("link-loss@16:6").unwrap()];
    let mut g = Gcs::new(cfg);
    g.airborne(3.0);
    g.run_with(26.0 - g.sim.t, 0.05, |g| {
        g.send(velocity([0.4, 0.0, 0.0], typemask::VELOCITY, 0.0))
    });
    assert_eq!(
        g.count(16.01, 22.0, |_| true),
        0,
        "nothing is sent during the loss"
    );
    assert!(g.count(22.0, 26.0, |m| matches!(m, MavMessage::HEARTBEAT(_))) >= 1);
    // The setpoints stopped arriving at 16 s: kept for GUID_TIMEOUT (3 s), then the drone stops,
    // and flies on after the link returns at 22 s.
    let v_at = |t: f64| g.sim.trace.iter().find(|s| s.t >= t).unwrap().vel[0];
    assert!((v_at(15.5) - 0.4).abs() < 0.03, "{}", v_at(15.5));
    assert!((v_at(18.8) - 0.4).abs() < 0.03, "kept: {}", v_at(18.8));
    assert!(v_at(21.0).abs() < 0.05, "stopped: {}", v_at(21.0));
    assert!((v_at(25.5) - 0.4).abs() < 0.05, "resumed: {}", v_at(25.5));
}

#[test]
fn position_loss_stops_local_position_and_the_ekf_failsafe_lands() {
    // 1.5 m off the wall: dead-reckoned and then landing, the drone drifts (at the standoff
    // its nozzle would touch the wall: a crash, which is fly's business to avoid).
    let mut cfg = Config {
        start: [0.0, 0.0, 1.5],
        ..calm()
    };
    cfg.faults = vec![Fault::parse("position-loss@12:10").unwrap()];
    let mut g = Gcs::new(cfg);
    g.stream(32, 0.1);
    g.airborne(3.0);
    g.run(20.0 - g.sim.t);
    let pos = |m: &MavMessage| matches!(m, MavMessage::LOCAL_POSITION_NED(_));
    assert!(g.count(10.0, 12.0, pos) >= 15);
    assert_eq!(g.count(15.5, 20.0, pos), 0, "no position after the EKF gave up");
    assert_eq!(g.sim.ap.mode, copter::LAND);
    assert!(g.texts().iter().any(|t| t.contains("EKF")));
    assert!(g.sim.fault_active(FaultKind::PositionLoss));
}

#[test]
fn the_gcs_failsafe_acts_on_lost_heartbeats_only_when_enabled() {
    // FS_GCS_ENABLE 0 (ArduCopter's default): heartbeats stopping change nothing; 1: RTL after
    // FS_GCS_TIMEOUT (5 s) with "GCS Failsafe"; 5: LAND.
    let fly = |enable: Option<&str>| {
        let mut cfg = calm();
        cfg.params = enable
            .map(|e| vec![format!("FS_GCS_ENABLE={e}")])
            .unwrap_or_default();
        let mut g = Gcs::new(cfg);
        g.airborne(3.0);
        // Heartbeats at 1 Hz for 10 s, then none.
        g.run_with(10.0, 1.0, |g| g.send(gcs_heartbeat()));
        let t = g.sim.t;
        g.run(4.0);
        let early = g.sim.ap.mode;
        g.run(3.0);
        let texts: Vec<String> = g
            .got
            .iter()
            .filter(|(at, _)| *at >= t)
            .filter_map(|(_, m)| match m {
                MavMessage::STATUSTEXT(s) => Some(statustext(s)),
                _ => None,
            })
            .collect();
        (early, g.sim.ap.mode, texts)
    };
    let (early, late, texts) = fly(None);
    assert_eq!((early, late), (copter::GUIDED, copter::GUIDED), "{texts:?}");
    assert!(!texts.iter().any(|t| t.contains("GCS Failsafe")), "{texts:?}");
    let (early, late, texts) = fly(Some("1"));
    assert_eq!(early, copter::GUIDED, "not before FS_GCS_TIMEOUT");
    assert_eq!(late, copter::RTL, "{texts:?}");
    assert!(texts.iter().any(|t| t == "GCS Failsafe"), "{texts:?}");
    let (_, late, _) = fly(Some("5"));
    assert_eq!(late, copter::LAND);
}

#[test]
fn wp_yaw_behavior_0_keeps_the_nose_on_a_position_target_without_a_yaw() {
    // Default 2: the nose turns along the travel (type_masks_are_read_as_ardupilot_reads_them);
    // 0: it never turns by itself.
    let mut cfg = calm();
    cfg.params = vec!["WP_YAW_BEHAVIOR=0".into()];
    let mut g = Gcs::new(cfg);
    g.airborne(3.0);
    let before = g.sim.body.yaw;
    g.send(position([1.0, 4.0, 2.5]));
    g.run(10.0);
    let p = g.sim.body.pos;
    assert!((p[0] - 1.0).abs() < 0.05 && (p[1] - 4.0).abs() < 0.05, "{p:?}");
    assert!(
        (g.sim.body.yaw - before).abs() < 1f64.to_radians(),
        "turned {} degrees",
        (g.sim.body.yaw - before).to_degrees()
    );
}

#[test]
fn battery_sag_drops_the_voltage_and_triggers_the_failsafe() {
    let mut cfg = calm();
    cfg.faults = vec![Fault::parse("battery-sag@16").unwrap()];
    let mut g = Gcs::new(cfg);
    g.airborne(3.0);
    g.run(15.9 - g.sim.t);
    let v0 = g.sim.battery.voltage();
    g.run(0.5);
    let v1 = g.sim.battery.voltage();
    assert!(v1 < v0 - 3.0, "sags from {v0} V to {v1} V");
    g.run(12.0);
    assert!(
        g.texts().iter().any(|t| t.starts_with("Battery 1 is")),
        "{:?}",
        g.texts()
    );
    assert!(matches!(g.sim.ap.mode, copter::RTL | copter::LAND));
}

#[test]
fn the_battery_failsafe_follows_its_parameters() {
    // The same sag under other thresholds and actions (as a crew sets them for its pack).
    let after_sag = |params: &[&str]| {
        let mut cfg = calm();
        cfg.faults = vec![Fault::parse("battery-sag@16").unwrap()];
        cfg.params = params.iter().map(|p| p.to_string()).collect();
        let mut g = Gcs::new(cfg);
        g.airborne(3.0);
        g.run(28.0 - g.sim.t);
        let said = g.texts().iter().any(|t| t.starts_with("Battery 1 is"));
        (said, g.sim.ap.mode)
    };
    // Actions off: the autopilot says so but flies on in GUIDED.
    let (said, mode) = after_sag(&["BATT_FS_LOW_ACT=0", "BATT_FS_CRT_ACT=0"]);
    assert!(said && mode == copter::GUIDED, "{said} {mode}");
    // Thresholds below the sagged voltage: nothing at all.
    let (said, mode) = after_sag(&[
        "BATT_LOW_VOLT=10",
        "BATT_CRT_VOLT=9",
        "BATT_LOW_MAH=0",
        "BATT_CRT_MAH=0",
    ]);
    assert!(!said && mode == copter::GUIDED, "{said} {mode}");
    // LAND instead of RTL for the low stage.
    let (said, mode) = after_sag(&["BATT_FS_LOW_ACT=1", "BATT_FS_CRT_ACT=1"]);
    assert!(said && mode == copter::LAND, "{said} {mode}");
}

#[test]
fn paint_out_stops_the_paint_though_the_valve_stays_open() {
    let mut cfg = calm();
    cfg.faults = vec![Fault::parse("paint-out@15").unwrap()];
    let mut g = Gcs::new(cfg);
    g.airborne(2.0);
    g.cmd(
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    g.run(18.0 - g.sim.t);
    assert!(g.sim.valve.open);
    let last = g.sim.paint_log().last().expect("paint landed before").t;
    assert!((last - 15.0).abs() < 0.03, "the last paint at {last} s");
    assert!(g.sim.can.empty());
}

#[test]
fn a_gust_fault_pushes_the_drone_towards_the_wall() {
    let run = |faults: Vec<Fault>| {
        // Hovering 1.5 m off the wall, no companion computer answering the push.
        let mut cfg = Config {
            start: [0.0, 0.0, 1.5],
            ..calm()
        };
        cfg.faults = faults;
        let mut g = Gcs::new(cfg);
        g.airborne(2.0);
        g.run(15.0 - g.sim.t);
        g.sim
            .trace
            .iter()
            .filter(|s| s.t > 12.0)
            .map(|s| s.d)
            .fold(f64::INFINITY, f64::min)
    };
    let calm_min = run(vec![]);
    let gust_min = run(vec![Fault::parse("gust@12:2").unwrap()]);
    assert!(
        gust_min < calm_min - 0.1,
        "closest approach {gust_min} m vs {calm_min} m"
    );
    // A gust of 3 m/s (its SIZE) pushes less: drag grows with the square of the wind.
    let small_min = run(vec![Fault::parse("gust@12:2:3").unwrap()]);
    assert!(
        small_min > gust_min + 0.03 && small_min < calm_min - 0.01,
        "closest approach {small_min} m (3 m/s) vs {gust_min} m (6 m/s) and {calm_min} m"
    );
}

#[test]
fn the_same_seed_gives_the_same_flight_and_another_seed_does_not() {
    let fly = |seed: u64| {
        let mut g = Gcs::new(Config {
            seed,
            gust: 0.8,
            ..calm()
        });
        g.airborne(2.0);
        g.run_with(5.0, 0.05, |g| {
            g.send(velocity([0.3, 0.0, 0.0], typemask::VELOCITY, 0.0))
        });
        g.sim.trace_jsonl()
    };
    assert_eq!(fly(11), fly(11));
    assert_ne!(fly(11), fly(12));
}

#[test]
fn message_intervals_and_data_streams_set_the_rates() {
    let mut g = Gcs::new(calm());
    g.run(3.0);
    let pos = |m: &MavMessage| matches!(m, MavMessage::LOCAL_POSITION_NED(_));
    assert_eq!(g.count(0.0, 3.0, pos), 0, "nothing unasked");
    g.stream(32, 0.02);
    let t = g.sim.t;
    g.run(2.0);
    let n = g.count(t + 0.5, t + 1.5, pos);
    assert!((49..=51).contains(&n), "50 Hz asked, got {n}");
    assert_eq!(
        g.cmd(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [9999.0, 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_FAILED)
    );
    // MAV_CMD_REQUEST_MESSAGE: the ack, then the message.
    let before = g.got.len();
    assert_eq!(
        g.cmd(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [147.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    let kinds: Vec<u32> = g.got[before..]
        .iter()
        .map(|(_, m)| mavlink::Message::message_id(m))
        .collect();
    assert_eq!(kinds, [77, 147], "COMMAND_ACK, then BATTERY_STATUS");
    assert_eq!(
        g.cmd(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [9999.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_FAILED)
    );
    #[allow(deprecated)]
    let stream = |id, rate, start| {
        MavMessage::REQUEST_DATA_STREAM(dialect::REQUEST_DATA_STREAM_DATA {
            req_message_rate: rate,
            target_system: 1,
            target_component: 1,
            req_stream_id: id,
            start_stop: start,
        })
    };
    #[allow(deprecated)]
    g.send(stream(dialect::MavDataStream::MAV_DATA_STREAM_EXTRA3, 5, 1));
    g.run(1.0);
    #[allow(deprecated)]
    g.send(stream(dialect::MavDataStream::MAV_DATA_STREAM_ALL, 0, 0));
    let t = g.sim.t;
    g.run(2.0);
    assert_eq!(g.count(t + 0.01, t + 2.0, pos), 0, "streams stopped");
    assert!(
        g.count(t, t + 2.0, |m| matches!(m, MavMessage::HEARTBEAT(_))) >= 1,
        "heartbeats go on"
    );
    let dist = g
        .got
        .iter()
        .rev()
        .find_map(|(_, m)| match m {
            MavMessage::DISTANCE_SENSOR(d) => Some(d.current_distance),
            _ => None,
        })
        .expect("EXTRA3 carried DISTANCE_SENSOR");
    let d = (g.sim.cfg.start[2] * 100.0).round() as u16;
    assert!(
        dist.abs_diff(d) <= 1,
        "the LiDAR sees the wall {dist} cm away, truly {d} cm"
    );
}

// ---------------------------------------------------------------------------------------------
// The binary over loopback MAVLink.

struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `sim` with `args` and returns it, the address it listens on, and its stderr.
fn spawn_sim(args: &[&str]) -> (Child, String, std::process::ChildStderr) {
    use std::io::Read;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("sim starts");
    let mut err = child.stderr.take().expect("stderr is piped");
    // Read the first line byte by byte so that nothing after it is buffered away.
    let mut line = Vec::new();
    let mut b = [0u8; 1];
    while err.read(&mut b).map(|n| n == 1).unwrap_or(false) && b[0] != b'\n' {
        line.push(b[0]);
    }
    let line = String::from_utf8_lossy(&line).into_owned();
    let addr = line
        .trim()
        .strip_prefix("sim: listening on ")
        .unwrap_or_else(|| panic!("unexpected first line: {line}"))
        .to_string();
    (Child(child), addr, err)
}

/// A MAVLink client of the running binary.
struct Client {
    link: Link,
    last_hb: Instant,
    heartbeat: Option<dialect::HEARTBEAT_DATA>,
    position: Option<dialect::LOCAL_POSITION_NED_DATA>,
    servo9: Vec<u16>,
}

impl Client {
    fn connect(addr: &str) -> Client {
        let out = addr
            .replacen("udpin:", "udpout:", 1)
            .replacen("tcpin:", "tcpout:", 1);
        let link = Link::open(&Address::parse(&out).unwrap(), 255, 190).expect("connect");
        Client {
            link,
            last_hb: Instant::now() - Duration::from_secs(10),
            heartbeat: None,
            position: None,
            servo9: Vec::new(),
        }
    }

    /// Receives until `pred` holds for a message, sending our heartbeat twice a second.
    fn wait(&mut self, secs: f64, what: &str, mut pred: impl FnMut(&MavMessage) -> bool) -> MavMessage {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        while Instant::now() < end {
            if self.last_hb.elapsed() > Duration::from_millis(500) {
                self.link.send(&gcs_heartbeat());
                self.last_hb = Instant::now();
            }
            if let Some((h, m)) = self.link.recv_timeout(Duration::from_millis(20)) {
                assert_eq!(h.system_id, 1, "the vehicle is system 1");
                match &m {
                    MavMessage::HEARTBEAT(hb) => self.heartbeat = Some(hb.clone()),
                    MavMessage::LOCAL_POSITION_NED(p) => self.position = Some(p.clone()),
                    MavMessage::SERVO_OUTPUT_RAW(s) => self.servo9.push(s.servo9_raw),
                    _ => {}
                }
                if pred(&m) {
                    return m;
                }
            }
        }
        panic!("timed out waiting for {what}");
    }

    fn command(&mut self, cmd: MavCmd, p: [f32; 7]) -> MavResult {
        self.link.send(&command_long(cmd, p));
        match self.wait(
            5.0,
            &format!("the ack of {cmd:?}"),
            |m| matches!(m, MavMessage::COMMAND_ACK(a) if a.command == cmd),
        ) {
            MavMessage::COMMAND_ACK(a) => a.result,
            _ => unreachable!("wait returns what matched"),
        }
    }

    /// Asks for LOCAL_POSITION_NED and SERVO_OUTPUT_RAW at 10 Hz (nothing comes unasked).
    fn request_streams(&mut self) {
        for id in [32.0, 36.0] {
            assert_eq!(
                self.command(
                    MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    [id, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0]
                ),
                MavResult::MAV_RESULT_ACCEPTED
            );
        }
    }

    /// Streams asked for, and the first position come.
    fn streaming(&mut self) {
        self.request_streams();
        self.wait(10.0, "a position", |m| {
            matches!(m, MavMessage::LOCAL_POSITION_NED(_))
        });
    }

    /// Streams asked for, GUIDED, armed and `alt` m up, each step confirmed by the vehicle.
    fn airborne(&mut self, alt: f32) {
        self.streaming();
        assert_eq!(
            self.command(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            MavResult::MAV_RESULT_ACCEPTED
        );
        self.wait(
            5.0,
            "GUIDED in the heartbeat",
            |m| matches!(m, MavMessage::HEARTBEAT(h) if h.custom_mode == copter::GUIDED),
        );
        assert_eq!(
            self.command(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavResult::MAV_RESULT_ACCEPTED
        );
        self.wait(5.0, "armed", |m| {
            matches!(m, MavMessage::HEARTBEAT(h) if h.base_mode.contains(dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
        });
        assert_eq!(
            self.command(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt]),
            MavResult::MAV_RESULT_ACCEPTED
        );
        self.wait(
            20.0,
            &format!("{alt} m up"),
            |m| matches!(m, MavMessage::LOCAL_POSITION_NED(p) if p.z < 0.1 - alt),
        );
        assert!(self.armed());
    }

    fn armed(&self) -> bool {
        self.heartbeat.as_ref().is_some_and(|h| {
            h.base_mode
                .contains(dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        })
    }
}

#[test]
fn a_rust_ground_station_flies_the_binary_over_udp_loopback() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("paint.jsonl");
    let png = dir.path().join("wall.png");
    let summary = dir.path().join("summary.json");
    let trace = dir.path().join("trace.jsonl");
    let (mut child, addr, _err) = spawn_sim(&[
        "--listen",
        "udpin:127.0.0.1:0",
        "--uptime",
        "46",
        "--speedup",
        "2",
        "--duration",
        "200",
        "--exit-on-disarm",
        "--start",
        "0,0,0.675",
        "--color",
        "#d03020",
        "--paint-log",
        log.to_str().unwrap(),
        "--wall-png",
        png.to_str().unwrap(),
        "--wall-bounds",
        "-1,0,4,4",
        "--px-per-m",
        "100",
        "--trace",
        trace.to_str().unwrap(),
        "--summary-json",
        summary.to_str().unwrap(),
    ]);
    let mut c = Client::connect(&addr);
    let hb = c.wait(10.0, "a heartbeat", |m| matches!(m, MavMessage::HEARTBEAT(_)));
    let MavMessage::HEARTBEAT(hb) = hb else {
        unreachable!()
    };
    assert_eq!(hb.mavtype, dialect::MavType::MAV_TYPE_HEXAROTOR);
    assert_eq!(hb.autopilot, dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    c.airborne(2.0);
    let x0 = c.position.as_ref().unwrap().x;
    assert_eq!(
        c.command(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // A velocity leg along the wall: 0.5 m/s for 2 wall seconds = 4 simulated seconds.
    let leg = Instant::now();
    while leg.elapsed() < Duration::from_secs(2) {
        c.link.send(&velocity(
            [0.5, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ));
        let until = Instant::now() + Duration::from_millis(50);
        while Instant::now() < until {
            if let Some((_, m)) = c.link.recv_timeout(Duration::from_millis(10)) {
                match m {
                    MavMessage::LOCAL_POSITION_NED(p) => c.position = Some(p),
                    MavMessage::SERVO_OUTPUT_RAW(s) => c.servo9.push(s.servo9_raw),
                    _ => {}
                }
            }
        }
    }
    assert_eq!(
        c.command(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1100.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let dx = c.position.as_ref().unwrap().x - x0;
    assert!((1.5..2.3).contains(&dx), "flew {dx} m along the wall");
    assert!(
        c.servo9.contains(&1900),
        "SERVO_OUTPUT_RAW showed the pressed valve: {:?}",
        c.servo9
    );
    assert_eq!(
        c.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    c.wait(30.0, "disarmed after landing", |m| {
        matches!(m, MavMessage::HEARTBEAT(h) if !h.base_mode.contains(dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
    });
    let p = c.position.as_ref().unwrap();
    assert!(p.z > -0.1, "on the ground: z = {}", p.z);
    // The sim exits by itself and writes its outputs.
    let end = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < end, "sim did not exit after the disarm");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success());
    let samples = muralist::sim::paint::read_log(&std::fs::read_to_string(&log).unwrap()).unwrap();
    assert!(samples.len() > 50, "{} samples", samples.len());
    let xs: Vec<f64> = samples.iter().map(|s| s.x).collect();
    let span = xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!((1.3..2.4).contains(&span), "painted {span} m");
    assert!(
        samples
            .iter()
            .all(|s| (s.y - 2.0).abs() < 0.1 && s.color.to_string() == "#d03020")
    );
    // The wall image shows the line where the log says it is: -1..4 m by 0..4 m at 100 px/m.
    let pm = resvg::tiny_skia::Pixmap::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!((pm.width(), pm.height()), (500, 400));
    let mid = &samples[samples.len() / 2];
    let px = |x: f64, y: f64| {
        pm.pixel(((x + 1.0) * 100.0) as u32, ((4.0 - y) * 100.0) as u32)
            .unwrap()
    };
    let p = px(mid.x, mid.y);
    assert_eq!(
        (p.red(), p.green(), p.blue()),
        (208, 48, 32),
        "paint at ({}, {})",
        mid.x,
        mid.y
    );
    let q = px(mid.x, mid.y + 0.5);
    assert_eq!(
        (q.red(), q.green(), q.blue()),
        (255, 255, 255),
        "bare wall above the line"
    );
    let sum: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert!(sum["crash"].is_null());
    assert!(sum["paint_used_g"].as_f64().unwrap() > 3.0);
    assert!(std::fs::read_to_string(&trace).unwrap().lines().count() > 100);
}

/// Sends a signal (`-STOP`, `-CONT`, `-TERM`) to a child.
fn signal(child: &Child, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([sig, &child.0.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success(), "kill {sig}");
}

#[test]
fn a_stalled_sim_pauses_its_world_instead_of_flying_on_unheard_commands() {
    // A loaded machine deschedules sim for a while. Running the missed physics at once would fly
    // the drone on a velocity command its client had no time to renew: at speedup 3 fly's 0.5 s
    // GUID_TIMEOUT is 0.17 wall seconds, so the drone would brake mid-stroke (a CI run saw a
    // stroke interrupted so). The sim slips its clock instead: the world pauses, then goes on.
    let (child, addr, mut err) = spawn_sim(&[
        "--listen",
        "udpin:127.0.0.1:0",
        "--uptime",
        "46",
        "--speedup",
        "3",
        "--duration",
        "120",
        "--param",
        "GUID_TIMEOUT=0.5",
        "--start",
        "0,0,1.5",
    ]);
    let mut c = Client::connect(&addr);
    c.wait(10.0, "a heartbeat", |m| matches!(m, MavMessage::HEARTBEAT(_)));
    c.airborne(2.0);
    // 0.5 m/s along the wall, renewed 20 times a wall second (every 0.15 simulated s); the
    // speed seen in LOCAL_POSITION_NED, by simulated time.
    let mut seen: Vec<(f64, f32)> = Vec::new();
    let mut stalled: Option<f64> = None;
    let leg = Instant::now();
    let stall = (Duration::from_millis(1500), Duration::from_millis(2000));
    while leg.elapsed() < Duration::from_secs(3) {
        if stalled.is_none() && leg.elapsed() >= stall.0 {
            let before = seen.last().map_or(0.0, |s| s.0);
            signal(&child, "-STOP");
            std::thread::sleep(stall.1 - stall.0);
            signal(&child, "-CONT");
            stalled = Some(before);
        }
        c.link.send(&velocity(
            [0.5, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ));
        let until = Instant::now() + Duration::from_millis(50);
        while Instant::now() < until {
            if let Some((_, MavMessage::LOCAL_POSITION_NED(p))) =
                c.link.recv_timeout(Duration::from_millis(10))
            {
                seen.push((f64::from(p.time_boot_ms) / 1e3, p.vx));
            }
        }
    }
    let wall = leg.elapsed().as_secs_f64();
    let before = stalled.expect("stalled");
    // The world paused: the leg's 3 wall seconds were 9 simulated ones less the stall's 1.5.
    let span = seen.last().unwrap().0 - seen[0].0;
    assert!(
        span < 3.0 * wall - 1.2,
        "{span:.2} simulated s in {wall:.2} wall s"
    );
    // Up to speed before the stall, and still at it after: no stop on the old command.
    let slowest = seen
        .iter()
        .filter(|s| s.0 > before - 1.0)
        .map(|s| s.1)
        .fold(f32::INFINITY, f32::min);
    assert!(slowest > 0.4, "slowed to {slowest} m/s: {seen:?}");
    signal(&child, "-TERM");
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    // Said at exit: at least the stall's 1.5 s less the 50 ms run at once.
    let held: f64 = rest
        .split_once("the simulated clock was held back ")
        .and_then(|(_, r)| r.split_once(" s in all"))
        .and_then(|(n, _)| n.parse().ok())
        .unwrap_or_else(|| panic!("no slip said: {rest}"));
    assert!(held >= 1.4, "{held} s: {rest}");
}

#[test]
fn the_binary_serves_tcp_and_writes_its_outputs_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let (child, addr, mut err) = spawn_sim(&[
        "--listen",
        "tcpin:127.0.0.1:0",
        "--uptime",
        "46",
        "--summary-json",
        summary.to_str().unwrap(),
    ]);
    assert!(addr.starts_with("tcpin:127.0.0.1:"), "{addr}");
    let mut c = Client::connect(&addr);
    c.wait(10.0, "a heartbeat over TCP", |m| {
        matches!(m, MavMessage::HEARTBEAT(_))
    });
    c.streaming();
    assert_eq!(
        c.command(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]),
        MavResult::MAV_RESULT_FAILED
    );
    signal(&child, "-TERM");
    let mut child = child;
    let end = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < end, "sim did not stop on SIGTERM");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "{status:?}");
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    assert!(rest.contains("no crash"), "{rest}");
    assert!(summary.exists());
}

#[test]
fn the_binary_refuses_remote_addresses_and_bad_flags() {
    let (_dir, bad_plan) = common::temp_file("plan.json", b"not json");
    for args in [
        &["--listen", "udpin:0.0.0.0:0"][..],
        &["--listen", "udpout:127.0.0.1:14550"][..],
        &["--fault", "wobble@3"][..],
        &["--color", "red"][..],
        &["--start", "0,0,0.2"][..],
        &["--param", "NO_SUCH_PARAM=1"][..],
        &["--param", "GUID_TIMEOUT"][..],
        &["--uptime", "-1"][..],
        &["--wall-origin", "1,2"][..],
        &["--valve-latency", "0.3,0.2"][..],
        &["--valve-latency", "fast"][..],
        &["--valve-latency", "5"][..],
        &["--valve-jitter", "0.5"][..],
        // Checked before the run, not after it: a bad output folder, resolution or plan.
        &["--paint-log", "/nonexistent-muralist-dir/paint.jsonl"][..],
        &["--wall-png", "wall.png", "--px-per-m", "0"][..],
        &["--wall-bounds", "1,1,0,0"][..],
        &["--plan", bad_plan.to_str().unwrap()][..],
    ] {
        let out = common::run(env!("CARGO_BIN_EXE_sim"), args, b"");
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", common::stderr(&out));
        assert!(
            common::stderr(&out).starts_with("sim: error: "),
            "{}",
            common::stderr(&out)
        );
    }
}

#[test]
fn a_pymavlink_ground_station_flies_the_binary() {
    let Ok(python) = std::env::var("MURALIST_TEST_PYTHON") else {
        common::skip("MURALIST_TEST_PYTHON is unset (make test installs pymavlink and sets it)");
        return;
    };
    let (child, addr, _err) = spawn_sim(&[
        "--listen",
        "udpin:127.0.0.1:0",
        "--uptime",
        "46",
        "--speedup",
        "2",
        "--start",
        "0,0,0.675",
        "--duration",
        "400",
    ]);
    let out_addr = addr.replacen("udpin:", "udpout:", 1);
    let script = common::root().join("tests/pymavlink_gcs.py");
    let mut gcs = std::process::Command::new(&python)
        .arg(&script)
        .args([&out_addr, "2"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
    let end = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = gcs.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > end {
            let _ = gcs.kill();
            panic!("the pymavlink ground station did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = gcs.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        status.success() && stdout.starts_with("OK"),
        "pymavlink: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    drop(child);
}

#[test]
fn the_binary_stops_at_its_duration_and_writes_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("trace.jsonl");
    let start = Instant::now();
    let out = common::run(
        env!("CARGO_BIN_EXE_sim"),
        &[
            "--listen",
            "udpin:127.0.0.1:0",
            "--duration",
            "4",
            "--speedup",
            "8",
            "--trace",
            trace.to_str().unwrap(),
            "--valve-latency",
            "0.137",
            "--nozzle",
            "0.3,0,0",
        ],
        b"",
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    // A nozzle the guard keeps 0.176 m off the wall runs, with a warning naming the flag.
    assert!(
        common::stderr(&out).contains("sim: warning: --nozzle: the nozzle 0.300 m ahead of the centre stays at least 0.176 m from the wall"),
        "{}",
        common::stderr(&out)
    );
    assert!(
        common::stderr(&out).contains("valve latency 0.137 s (this unit); never commanded"),
        "{}",
        common::stderr(&out)
    );
    let wall = start.elapsed().as_secs_f64();
    assert!(wall < 3.0, "4 simulated s at 8x took {wall} s");
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&trace)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(
        (79..=81).contains(&lines.len()),
        "{} trace lines at 20 Hz over 4 s",
        lines.len()
    );
    assert_eq!(lines[0]["mode"], "STABILIZE");
    assert!(
        common::stderr(&out).contains("simulated 4.0 s"),
        "{}",
        common::stderr(&out)
    );
}

#[test]
fn a_mavproxy_ground_station_flies_the_binary() {
    let Ok(python) = std::env::var("MURALIST_TEST_PYTHON") else {
        common::skip("MURALIST_TEST_PYTHON is unset (make test installs MAVProxy and sets it)");
        return;
    };
    let mavproxy = std::path::Path::new(&python).with_file_name("mavproxy.py");
    assert!(
        mavproxy.exists(),
        "{} is missing: make test installs it (tests/requirements-mavproxy.txt)",
        mavproxy.display()
    );
    let state = tempfile::tempdir().unwrap();
    let (child, addr, _err) = spawn_sim(&[
        "--listen",
        "udpin:127.0.0.1:0",
        "--uptime",
        "46",
        "--speedup",
        "4",
        "--duration",
        "600",
        "--exit-on-disarm",
    ]);
    let out_addr = addr.replacen("udpin:", "udpout:", 1);
    let script = common::root().join("tests/mavproxy_gcs.py");
    let mut gcs = std::process::Command::new(&python)
        .arg(&script)
        .arg(&mavproxy)
        .arg(&out_addr)
        .arg(state.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
    let end = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = gcs.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > end {
            let _ = gcs.kill();
            panic!("the MAVProxy ground station did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = gcs.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        status.success() && stdout.starts_with("OK"),
        "MAVProxy: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    drop(child);
}

/// Hovers at the plans' standoff with the valve open in `wind` (wall frame, m/s), facing the
/// wall; returns the mean paint point minus where the jet's axis meets the wall (the drift the
/// air causes) with the mean slant distance, the mean paint point minus the nozzle (everything: drift and the attitude
/// holding against the wind and the wash), and the log.
#[allow(clippy::type_complexity)]
fn spray_offset(
    cap: muralist::doc::Cap,
    wind: [f64; 3],
) -> ([f64; 3], [f64; 2], Vec<muralist::doc::paint_log::PaintSample>) {
    let mut cfg = calm();
    cfg.wind = wind;
    cfg.nozzle.cap = cap;
    let mut g = Gcs::new(cfg);
    g.airborne(2.0);
    // Settle in the wind.
    g.run_with(10.0, 0.05, |g| {
        g.send(velocity(
            [0.0, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ))
    });
    g.cmd(
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let (mut drift, mut total, mut k, mut slant) = ([0.0; 2], [0.0; 2], 0.0, 0.0);
    let t0 = g.sim.t;
    let mut last = 0;
    g.run_with(4.0, 0.005, |g| {
        g.send(velocity(
            [0.0, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ));
        let log = g.sim.paint_log();
        if g.sim.t > t0 + 2.0 && log.len() > last {
            let s = log.last().unwrap();
            let axis = g.sim.cfg.nozzle.hit(&g.sim.pose(), [0.0; 3]).unwrap();
            let n = g.sim.cfg.nozzle.position(&g.sim.pose());
            drift = [drift[0] + s.x - axis.x, drift[1] + s.y - axis.y];
            total = [total[0] + s.x - n[0], total[1] + s.y - n[1]];
            slant += axis.standoff;
            k += 1.0;
        }
        last = log.len();
    });
    (
        [drift[0] / k, drift[1] / k, slant / k],
        [total[0] / k, total[1] / k],
        g.sim.paint_log().to_vec(),
    )
}

#[test]
fn crosswind_and_propeller_wash_move_the_paint_by_what_the_model_says() {
    use muralist::doc::Cap;
    let (calm, calm_total, calm_log) = spray_offset(Cap::Thin, [0.0; 3]);
    let (windy, windy_total, _) = spray_offset(Cap::Thin, [3.0, 0.0, 0.0]);
    eprintln!(
        "drift at {:.1} cm: calm {:.1} / {:.1} mm (x / y), 3 m/s crosswind {:.1} / {:.1} mm; paint minus nozzle: calm {:.1} / {:.1} mm, windy {:.1} / {:.1} mm",
        calm[2] * 100.0,
        calm[0] * 1e3,
        calm[1] * 1e3,
        windy[0] * 1e3,
        windy[1] * 1e3,
        calm_total[0] * 1e3,
        calm_total[1] * 1e3,
        windy_total[0] * 1e3,
        windy_total[1] * 1e3
    );
    // The jet crosses the standoff s at 25 m/s (3 ms at 7.5 cm): a 3 m/s crosswind carries it
    // 3 s / 25 along the wall (9 mm at 7.5 cm), the propellers' downwash (about 1.5 m/s where the
    // jet passes) 1.5 s / 25 down (4.6 mm).
    let jet = g_jet();
    assert!(
        (windy[0] - 3.0 * windy[2] / jet).abs() < 0.0005,
        "crosswind drift {} m",
        windy[0]
    );
    assert!(
        (calm[1] + 1.53 * calm[2] / jet).abs() < 0.0005,
        "downwash drift {} m",
        calm[1]
    );
    assert!(
        calm[2] > 0.05 && calm[2] < 0.1,
        "hovering in the 5-10 cm band: {}",
        calm[2]
    );
    assert!(calm[0].abs() < 1e-6, "no sideways drift in calm air: {}", calm[0]);
    // The whole offset of the line from the nozzle stays under a centimetre or so.
    assert!(
        calm_total[0].abs() < 0.002 && calm_total[1].abs() < 0.012,
        "{calm_total:?}"
    );
    // All of it lands in the 5-10 cm band, with the thin cap's disc (4 cm at 7.5 cm).
    let s = calm_log.last().unwrap();
    assert!((s.width - 0.04).abs() < 0.012 && s.cap == Cap::Thin, "{s:?}");
    assert!((s.flow.unwrap() - g_flow()).abs() < 1e-9);
}

fn g_flow() -> f64 {
    Config::default().flow
}

fn g_jet() -> f64 {
    Config::default().nozzle.jet_speed
}

#[test]
fn tilting_to_accelerate_turns_the_fan_and_moves_the_spray_point() {
    use muralist::doc::Cap;
    let mut cfg = calm();
    cfg.nozzle.cap = Cap::Wide;
    let mut g = Gcs::new(cfg);
    g.airborne(2.0);
    g.cmd(
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    g.run(0.5);
    let t0 = g.sim.t;
    g.run_with(6.0, 0.05, |g| {
        g.send(velocity(
            [0.5, 0.0, 0.0],
            typemask::VELOCITY_YAW,
            -std::f32::consts::FRAC_PI_2,
        ))
    });
    let log = g.sim.paint_log();
    let angle = |from: f64, to: f64| {
        log.iter()
            .filter(|s| s.t >= from && s.t < to)
            .map(|s| s.angle.unwrap().abs())
            .fold(0.0f64, f64::max)
    };
    // Accelerating along the wall the drone rolls (facing the wall, x is to its right): the
    // vertical fan's bar turns with it, then straightens at constant speed.
    let accelerating = angle(t0, t0 + 1.0).to_degrees();
    let cruising = angle(t0 + 4.0, t0 + 6.0).to_degrees();
    eprintln!("fan angle: {accelerating:.2} deg accelerating, {cruising:.2} deg cruising");
    assert!(accelerating > 1.0, "{accelerating}");
    assert!(cruising < 0.3, "{cruising}");
    // The fan's length from 5-10 cm: 7-13 cm.
    assert!(
        log.iter()
            .all(|s| s.cap == Cap::Wide && (0.07..0.13).contains(&s.width))
    );
    // The score of the pass counts the fan's bar, not a disc: a 10 cm band.
    let y = log[log.len() / 2].y;
    let mut d = muralist::doc::Document::default();
    d.paths.push(muralist::doc::Path::new(
        "f",
        muralist::doc::Role::Fill,
        muralist::doc::Color::BLACK,
        Cap::Wide,
        0.1,
        vec![[0.5, y], [2.0, y]],
    ));
    let r = muralist::score::score(&d, log, &muralist::score::Options::default()).unwrap();
    let band = r.overspray.covered_area_m2 / 1.5;
    assert!(
        (band - 0.1).abs() < 0.012,
        "covered {} m2 over 1.5 m",
        r.overspray.covered_area_m2
    );
}
