//! Benchmark: simulator steps per second in lock-step, against the wall clock.
//!
//! The peer is real time: a rehearsal must run far faster than the flight it stands for. The
//! workload is a painting flight in gusty wind: take off, then pass after pass along the wall at
//! 0.5 m/s with the valve open, the velocity setpoint renewed at 20 Hz (as `fly` streams it),
//! the seven common telemetry streams on (as `--unasked-streams` sends them) and encoded as
//! MAVLink 2 frames, the paint log and the trace recorded. Prints the steps per second and the
//! ratio of simulated to wall-clock seconds, then the autopilot's responses measured as flight.md
//! measured ArduPilot SITL's, beside ArduPilot's figures. Needs no peer tool, so it runs whether
//! or not VPYPE is set.

use mavlink::MavHeader;
use muralist::mav::dialect::{self, MavCmd, MavMessage};
use muralist::mav::{command_long, copter, typemask};
use muralist::sim::{Config, Sim};
use std::time::Instant;

fn velocity(vx: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(dialect::SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx,
        yaw: -std::f32::consts::FRAC_PI_2,
        type_mask: dialect::PositionTargetTypemask::from_bits_truncate(typemask::VELOCITY_YAW),
        target_system: 1,
        target_component: 1,
        coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
        ..dialect::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    })
}

fn flight(sim_seconds: f64) -> (u64, f64, usize, usize) {
    let hdr = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let mut sim = Sim::new(Config {
        gust: 0.8,
        wind: [1.0, 0.0, 0.3],
        boot_time: 1.0,
        unasked_streams: true,
        start: [0.0, 0.0, 0.675],
        ..Config::default()
    });
    let start = Instant::now();
    let mut steps = 0u64;
    let mut out = 0usize;
    let mut wire = Vec::with_capacity(1 << 16);
    let mut step_to = |sim: &mut Sim, t: f64, steps: &mut u64, out: &mut usize| {
        while sim.t + 1e-9 < t && !sim.finished() {
            sim.step();
            *steps += 1;
            // Encode what the vehicle sends, as the link would.
            for m in sim.take_outbox() {
                let h = MavHeader {
                    system_id: 1,
                    component_id: 1,
                    sequence: (*out & 255) as u8,
                };
                mavlink::write_versioned_msg(&mut wire, mavlink::MavlinkVersion::V2, h, &m)
                    .expect("writing to a Vec cannot fail");
                *out += 1;
            }
            wire.clear();
        }
    };
    step_to(&mut sim, 1.5, &mut steps, &mut out);
    for (cmd, p) in [
        (
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, copter::GUIDED as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        (
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        (MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]),
    ] {
        sim.handle(&hdr, &command_long(cmd, p));
    }
    step_to(&mut sim, 10.0, &mut steps, &mut out);
    sim.handle(
        &hdr,
        &command_long(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    );
    let mut dir = 1.0f32;
    // Painting facing the wall: velocity with the yaw (ArduPilot turns the nose along the travel
    // when the yaw is left out).
    let mut next_turn = sim.t + 8.0;
    while sim.t < sim_seconds && !sim.finished() {
        if sim.t >= next_turn {
            dir = -dir;
            next_turn += 8.0;
        }
        sim.handle(&hdr, &velocity(0.5 * dir));
        let t = sim.t + 0.05;
        step_to(&mut sim, t, &mut steps, &mut out);
    }
    assert!(sim.crash.is_none(), "the benchmark flight does not crash");
    let wall = start.elapsed().as_secs_f64();
    (steps, wall, sim.paint_log().len(), out)
}

fn main() {
    // Warm up, then measure a 20-minute flight (a full battery).
    flight(30.0);
    let sim_seconds = 1200.0;
    let (steps, wall, samples, msgs) = flight(sim_seconds);
    let per_s = steps as f64 / wall;
    println!("sim lock-step: {steps} steps of 5 ms ({sim_seconds:.0} s simulated) in {wall:.3} s wall");
    println!(
        "  {per_s:.0} steps/s; {:.0}x real time (simulated s per wall s)",
        sim_seconds / wall
    );
    println!("  {samples} paint samples, {msgs} telemetry messages generated");
    let t = muralist::sim::measure::timing(&Config {
        boot_time: 2.0,
        start: [0.0, 0.0, 3.0],
        ..Config::default()
    });
    println!("autopilot responses (sim vs ArduPilot Copter 4.7 SITL, flight.md):");
    for (what, sim, ap) in [
        ("0.5 m/s step: first motion, s", t.first_motion, "0.08-0.28"),
        ("0.5 m/s step: 63%, s", t.t63, "0.63-0.69"),
        ("0.5 m/s step: 90%, s", t.t90, "1.0-1.3"),
        ("stop from 0.5 m/s: time to < 0.05 m/s, s", t.stop_time, "1.1-1.5"),
        ("stop from 0.5 m/s: distance, m", t.stop_distance, "0.36-0.40"),
        ("take-off to 2 m: first climb, s", t.takeoff_first, "~3"),
        ("take-off to 2 m: height at 3.75 s, m", t.height_at_3_75, "1.0"),
        ("take-off to 2 m: height at 4.85 s, m", t.height_at_4_85, "1.9"),
        (
            "1 m sideways move, yaw ignored: turn, deg",
            t.yaw_on_1m_move.to_degrees(),
            "63",
        ),
        ("setpoints stop: speed kept, s", t.speed_kept, "3.3"),
        (
            "LOITER, throttle low, from 4 m: lost in 2 s, m",
            t.loiter_drop_2s,
            "2.8",
        ),
    ] {
        println!("  {what:<50} {sim:>6.2}   {ap}");
    }
}
