//! The simulator's responses measured the way flight.md measured ArduPilot Copter SITL:
//! lock-step flights driven by MAVLink messages only (as a client would), timed in simulated
//! seconds. [`timing`] returns the figures; the unit test pins them to ArduPilot's ranges and
//! `make bench` prints them for docs/ardupilot.md.

use super::{Config, Sim};
use crate::mav::dialect::{self, MavCmd, MavMessage};
use crate::mav::{command_long, copter, typemask};
use mavlink::MavHeader;

const GCS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 190,
    sequence: 0,
};

/// The figures, each in simulated seconds or metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// After a 0.5 m/s velocity step: first motion (speed over 0.01 m/s), s.
    pub first_motion: f64,
    /// ... 63% of the step, s.
    pub t63: f64,
    /// ... 90% of the step, s.
    pub t90: f64,
    /// After a zero setpoint from 0.5 m/s: time until the speed is under 0.05 m/s, s.
    pub stop_time: f64,
    /// ... distance flown from the zero setpoint to rest, m.
    pub stop_distance: f64,
    /// Take-off to 2 m: first climb (over 2 cm), s after the command.
    pub takeoff_first: f64,
    /// ... height 3.75 s after the command, m.
    pub height_at_3_75: f64,
    /// ... height 4.85 s after the command, m.
    pub height_at_4_85: f64,
    /// A 1 m sideways position move with YAW_IGNORE: how far the nose turned, rad.
    pub yaw_on_1m_move: f64,
    /// Velocity setpoints stopping: how long the speed is kept, s (GUID_TIMEOUT 3 s).
    pub speed_kept: f64,
    /// LOITER selected with the throttle stick low at 4 m: height lost in 2 s, m.
    pub loiter_drop_2s: f64,
}

fn cmd(sim: &mut Sim, c: MavCmd, p: [f32; 7]) {
    sim.handle(&GCS, &command_long(c, p));
}

fn target(mask: u16, p: [f32; 3], v: [f32; 3], yaw: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(dialect::SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: p[0],
        y: p[1],
        z: p[2],
        vx: v[0],
        vy: v[1],
        vz: v[2],
        yaw,
        type_mask: dialect::PositionTargetTypemask::from_bits_truncate(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
        ..dialect::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    })
}

/// A simulator booted, in GUIDED, armed and hovering `alt` m up (default airframe, calm air).
pub fn hovering(cfg: Config, alt: f32) -> Sim {
    let mut sim = Sim::new(cfg);
    sim.run_until(sim.cfg.boot_time + 0.5);
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, copter::GUIDED as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt],
    );
    let t = sim.t;
    sim.run_until(t + 10.0);
    sim.take_outbox();
    sim
}

/// Streams a velocity (NED north, m/s; yaw held facing the wall) at 20 Hz for `secs`, calling
/// `each` after every step.
fn stream_velocity(sim: &mut Sim, vn: f32, secs: f64, mut each: impl FnMut(&Sim)) {
    let end = sim.t + secs;
    let yaw = sim.cfg.frame.facing_yaw() as f32;
    let mut next = sim.t;
    while sim.t + 1e-9 < end {
        if sim.t + 1e-9 >= next {
            sim.handle(
                &GCS,
                &target(typemask::VELOCITY_YAW, [0.0; 3], [vn, 0.0, 0.0], yaw),
            );
            next += 0.05;
        }
        sim.step();
        each(sim);
    }
    sim.take_outbox();
}

/// Measures every figure (about 2 minutes of simulated flight; a fraction of a second in a
/// release build).
pub fn timing(cfg: &Config) -> Timing {
    // Velocity step and stop.
    let mut sim = hovering(cfg.clone(), 3.0);
    let t0 = sim.t;
    let (mut first, mut t63, mut t90) = (None, None, None);
    stream_velocity(&mut sim, 0.5, 4.0, |s| {
        let v = s.body.vel[0];
        let dt = s.t - t0;
        if first.is_none() && v > 0.01 {
            first = Some(dt);
        }
        if t63.is_none() && v >= 0.632 * 0.5 {
            t63 = Some(dt);
        }
        if t90.is_none() && v >= 0.9 * 0.5 {
            t90 = Some(dt);
        }
    });
    let x0 = sim.body.pos[0];
    let t0 = sim.t;
    let mut stop = None;
    stream_velocity(&mut sim, 0.0, 4.0, |s| {
        if stop.is_none() && s.body.vel[0].abs() < 0.05 {
            stop = Some(s.t - t0);
        }
    });
    let stop_distance = sim.body.pos[0] - x0;
    // Setpoints stopping: how long the last one is kept.
    stream_velocity(&mut sim, 0.5, 3.0, |_| {});
    let t0 = sim.t;
    let mut kept = None;
    let end = sim.t + 6.0;
    while sim.t < end {
        sim.step();
        if kept.is_none() && sim.body.vel[0] < 0.45 {
            kept = Some(sim.t - t0);
        }
    }
    // Yaw on a 1 m sideways position move with the yaw ignored.
    let yaw0 = sim.body.yaw;
    let p = sim
        .cfg
        .frame
        .to_ned([sim.body.pos[0] + 1.0, sim.body.pos[1], sim.body.pos[2]]);
    sim.handle(
        &GCS,
        &target(
            typemask::POSITION,
            [p[0] as f32, p[1] as f32, p[2] as f32],
            [0.0; 3],
            0.0,
        ),
    );
    let t = sim.t;
    sim.run_until(t + 6.0);
    let yaw_on_1m_move = crate::mav::frame::wrap(sim.body.yaw - yaw0).abs();
    // LOITER with the throttle stick low (the radio's default): the drop in 2 s from 4 m.
    let mut sim = hovering(cfg.clone(), 4.0);
    let y0 = sim.body.pos[1];
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, copter::LOITER as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let t = sim.t;
    sim.run_until(t + 2.0);
    let loiter_drop_2s = y0 - sim.body.pos[1];
    // Take-off.
    let mut sim = Sim::new(cfg.clone());
    sim.run_until(sim.cfg.boot_time + 0.5);
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, copter::GUIDED as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let ground = sim.body.pos[1];
    cmd(
        &mut sim,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0],
    );
    let t0 = sim.t;
    let (mut takeoff_first, mut h375, mut h485) = (None, None, None);
    while sim.t < t0 + 8.0 {
        sim.step();
        let h = sim.body.pos[1] - ground;
        let dt = sim.t - t0;
        if takeoff_first.is_none() && h > 0.02 {
            takeoff_first = Some(dt);
        }
        if h375.is_none() && dt >= 3.75 {
            h375 = Some(h);
        }
        if h485.is_none() && dt >= 4.85 {
            h485 = Some(h);
        }
    }
    let nan = f64::NAN;
    Timing {
        first_motion: first.unwrap_or(nan),
        t63: t63.unwrap_or(nan),
        t90: t90.unwrap_or(nan),
        stop_time: stop.unwrap_or(nan),
        stop_distance,
        takeoff_first: takeoff_first.unwrap_or(nan),
        height_at_3_75: h375.unwrap_or(nan),
        height_at_4_85: h485.unwrap_or(nan),
        yaw_on_1m_move,
        speed_kept: kept.unwrap_or(nan),
        loiter_drop_2s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Asks for message `id` (MAV_CMD_REQUEST_MESSAGE) and returns it.
    fn request(sim: &mut Sim, id: u32) -> MavMessage {
        sim.take_outbox();
        cmd(
            sim,
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        sim.step();
        sim.take_outbox()
            .into_iter()
            .find(|m| mavlink::Message::message_id(m) == id)
            .unwrap_or_else(|| panic!("message {id} answers"))
    }

    fn landed_state(sim: &mut Sim) -> dialect::MavLandedState {
        let MavMessage::EXTENDED_SYS_STATE(e) = request(sim, 245) else {
            unreachable!()
        };
        e.landed_state
    }

    #[test]
    #[allow(deprecated)] // MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: superseded, still answered
    fn the_messages_a_client_may_use_say_what_the_vehicle_does() {
        use dialect::MavLandedState as L;
        let cfg = Config {
            boot_time: 2.0,
            start: [0.0, 0.0, 3.0],
            ..Config::default()
        };
        let mut ground = Sim::new(cfg.clone());
        ground.run_until(3.0);
        assert_eq!(landed_state(&mut ground), L::MAV_LANDED_STATE_ON_GROUND);
        let MavMessage::GLOBAL_POSITION_INT(g0) = request(&mut ground, 33) else {
            unreachable!()
        };
        // The local origin at SITL's default location (CMAC), the drone a few metres from it.
        assert!((f64::from(g0.lat) * 1e-7 - cfg.origin[0]).abs() < 1e-4, "{g0:?}");
        assert!((f64::from(g0.lon) * 1e-7 - cfg.origin[1]).abs() < 1e-4, "{g0:?}");
        assert!(g0.relative_alt.abs() < 50, "{g0:?}");
        // AUTOPILOT_VERSION also answers the capabilities request, after its ack.
        ground.take_outbox();
        cmd(
            &mut ground,
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        ground.step();
        let out = ground.take_outbox();
        let ack = out.iter().position(|m| {
            matches!(m, MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
                && a.result == dialect::MavResult::MAV_RESULT_ACCEPTED)
        });
        let version = out.iter().position(|m| matches!(m, MavMessage::AUTOPILOT_VERSION(v)
            if v.flight_sw_version >> 16 == (4 << 8) | 7
                && v.capabilities.contains(dialect::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)));
        assert!(matches!((ack, version), (Some(a), Some(v)) if a < v), "{out:?}");

        let mut sim = hovering(cfg.clone(), 3.0);
        assert_eq!(landed_state(&mut sim), L::MAV_LANDED_STATE_IN_AIR);
        let MavMessage::GLOBAL_POSITION_INT(g) = request(&mut sim, 33) else {
            unreachable!()
        };
        assert!((g.relative_alt - 3000).abs() < 100, "3 m up: {g:?}");
        assert!(
            g.vx.abs() < 10 && g.vy.abs() < 10 && g.vz.abs() < 10,
            "hovering: {g:?}"
        );
        let hdg = (cfg.frame.facing_yaw().to_degrees().rem_euclid(360.0) * 100.0).round();
        let off = (f64::from(g.hdg) - hdg + 18000.0).rem_euclid(36000.0) - 18000.0;
        assert!(off.abs() < 100.0, "heading {} against {hdg}", g.hdg);
        // The target the autopilot flies to, as it was given.
        let yaw = cfg.frame.facing_yaw() as f32;
        sim.handle(
            &GCS,
            &target(typemask::VELOCITY_YAW, [0.0; 3], [0.3, -0.2, 0.1], yaw),
        );
        sim.step();
        let MavMessage::POSITION_TARGET_LOCAL_NED(v) = request(&mut sim, 85) else {
            unreachable!()
        };
        assert_eq!((v.vx, v.vy, v.vz), (0.3, -0.2, 0.1), "{v:?}");
        assert!(
            v.type_mask
                .contains(dialect::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE)
        );
        sim.handle(&GCS, &target(typemask::POSITION, [1.0, 2.0, -3.5], [0.0; 3], 0.0));
        sim.step();
        let MavMessage::POSITION_TARGET_LOCAL_NED(p) = request(&mut sim, 85) else {
            unreachable!()
        };
        assert_eq!((p.x, p.y, p.z), (1.0, 2.0, -3.5), "{p:?}");
        assert!(
            p.type_mask
                .contains(dialect::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE)
        );
        // Landing, then on the ground again.
        cmd(
            &mut sim,
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, copter::LAND as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        sim.step();
        assert_eq!(landed_state(&mut sim), L::MAV_LANDED_STATE_LANDING);
        let t = sim.t;
        sim.run_until(t + 12.0);
        assert_eq!(landed_state(&mut sim), L::MAV_LANDED_STATE_ON_GROUND);
    }

    #[test]
    fn the_responses_match_ardupilot_sitl() {
        let t = timing(&Config {
            boot_time: 2.0,
            start: [0.0, 0.0, 3.0],
            ..Config::default()
        });
        eprintln!("{t:#?}");
        // flight.md, measured on ArduPilot Copter 4.7 SITL.
        assert!(
            (0.08..=0.28).contains(&t.first_motion),
            "first motion {}",
            t.first_motion
        );
        assert!((0.63..=0.69).contains(&t.t63), "63% at {}", t.t63);
        assert!((1.0..=1.3).contains(&t.t90), "90% at {}", t.t90);
        assert!(
            (1.1..=1.5).contains(&t.stop_time),
            "stopped after {}",
            t.stop_time
        );
        assert!(
            (0.36..=0.40).contains(&t.stop_distance),
            "stopped in {} m",
            t.stop_distance
        );
        assert!(
            (2.6..=3.3).contains(&t.takeoff_first),
            "take-off starts at {}",
            t.takeoff_first
        );
        assert!(
            (0.9..=1.1).contains(&t.height_at_3_75),
            "{} m at 3.75 s",
            t.height_at_3_75
        );
        assert!(
            (1.85..=1.95).contains(&t.height_at_4_85),
            "{} m at 4.85 s",
            t.height_at_4_85
        );
        // ArduPilot turned 63 degrees; the sim's shaped move is over the 0.5 m/s threshold a
        // little less long (docs/ardupilot.md): the nose leaves the wall all the same.
        let yaw = t.yaw_on_1m_move.to_degrees();
        assert!((40.0..=75.0).contains(&yaw), "turned {yaw} degrees");
        assert!(
            (3.0..=3.6).contains(&t.speed_kept),
            "speed kept {} s",
            t.speed_kept
        );
        assert!(
            (2.4..=3.2).contains(&t.loiter_drop_2s),
            "LOITER lost {} m",
            t.loiter_drop_2s
        );
    }
}
