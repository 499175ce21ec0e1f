//! Unit tests of the autopilot state machine alone: inputs in, targets and messages out. The
//! vehicle sits still on the ground unless a test moves it; no physics is involved.

use super::*;
use crate::mav::command_long;
use dialect::MavModeFlag;

const GCS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 190,
    sequence: 0,
};

struct Bench {
    ap: Autopilot,
    t: f64,
    got: Vec<(f64, MavMessage)>,
    contact: bool,
}

impl Bench {
    fn new(boot_time: f64) -> Bench {
        Bench::with(boot_time, Params::new(10_000.0, 6))
    }

    fn with(boot_time: f64, params: Params) -> Bench {
        let ap = Autopilot::new(Setup {
            seed: 1,
            boot_time,
            unasked_streams: false,
            params,
            start: [0.0, 2.0, 0.0],
            start_yaw: -std::f64::consts::FRAC_PI_2,
            origin: [-35.0, 149.0, 584.0],
            dt: 0.01,
        });
        Bench {
            ap,
            t: 0.0,
            got: Vec::new(),
            contact: true,
        }
    }

    fn inputs(&self) -> Inputs {
        Inputs {
            t: self.t,
            attitude: [0.0, 0.0, -std::f64::consts::FRAC_PI_2],
            yaw_rate: 0.0,
            vel: [0.0; 3],
            fix: Some((self.t - 0.04, [0.0, 2.0, 0.0])),
            lidar: Some(2.0),
            voltage: 25.0,
            current: 1.0,
            used_mah: 10.0,
            used_wh: 0.2,
            contact: self.contact,
            thrust_ratio: 0.0,
        }
    }

    fn collect(&mut self) {
        let t = self.t;
        self.got.extend(self.ap.take_outbox().into_iter().map(|m| (t, m)));
    }

    fn run(&mut self, secs: f64) {
        let end = self.t + secs;
        while self.t + 1e-9 < end {
            self.t += 0.01;
            let i = self.inputs();
            self.ap.update(&i);
            self.collect();
        }
    }

    fn send(&mut self, m: MavMessage) -> Vec<MavMessage> {
        let before = self.got.len();
        self.ap.handle(&GCS, &m);
        self.collect();
        self.got[before..].iter().map(|(_, m)| m.clone()).collect()
    }

    fn cmd(&mut self, cmd: MavCmd, p: [f32; 7]) -> Option<MavResult> {
        self.send(command_long(cmd, p)).iter().find_map(|m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.result),
            _ => None,
        })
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

    fn texts_since(&self, t: f64) -> Vec<String> {
        self.got
            .iter()
            .filter(|(at, _)| *at >= t)
            .filter_map(|(_, m)| match m {
                MavMessage::STATUSTEXT(s) => Some(crate::mav::statustext(s)),
                _ => None,
            })
            .collect()
    }

    fn ids(&self, from: f64, to: f64) -> Vec<u32> {
        let mut v: Vec<u32> = self
            .got
            .iter()
            .filter(|(t, _)| *t >= from && *t < to)
            .map(|(_, m)| mavlink::Message::message_id(m))
            .collect();
        v.sort();
        v.dedup();
        v
    }

    fn last_heartbeat(&self) -> dialect::HEARTBEAT_DATA {
        self.got
            .iter()
            .rev()
            .find_map(|(_, m)| match m {
                MavMessage::HEARTBEAT(h) => Some(h.clone()),
                _ => None,
            })
            .expect("a heartbeat")
    }
}

fn interval(id: u32, us: f32) -> MavMessage {
    command_long(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [id as f32, us, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

#[test]
fn nothing_but_heartbeat_statustext_and_timesync_is_sent_unasked() {
    let mut b = Bench::new(45.0);
    b.run(60.0);
    assert_eq!(
        b.ids(0.0, 60.0),
        [0, 111, 253],
        "HEARTBEAT, TIMESYNC, STATUSTEXT only"
    );
    let beats = b
        .got
        .iter()
        .filter(|(_, m)| matches!(m, MavMessage::HEARTBEAT(_)))
        .count();
    assert!((59..=61).contains(&beats), "1 Hz heartbeat: {beats} in 60 s");
}

#[test]
#[allow(deprecated)]
fn message_intervals_start_and_stop_streams_and_zero_means_off() {
    let mut b = Bench::new(2.0);
    b.run(3.0);
    assert_eq!(
        b.cmd(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [32.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    let t = b.t;
    b.run(2.0);
    let n = b
        .got
        .iter()
        .filter(|(at, m)| *at > t && matches!(m, MavMessage::LOCAL_POSITION_NED(_)))
        .count();
    assert!((19..=21).contains(&n), "10 Hz asked, {n} in 2 s");
    let reply = b.send(command_long(
        MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL,
        [32.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert!(reply.iter().any(
        |m| matches!(m, MavMessage::MESSAGE_INTERVAL(i) if i.message_id == 32 && i.interval_us == 100_000)
    ));
    // 0 is the default, which is off.
    b.send(interval(32, 0.0));
    let t = b.t;
    b.run(2.0);
    assert!(!b.ids(t + 0.001, b.t).contains(&32), "interval 0: off");
    let reply = b.send(command_long(
        MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL,
        [32.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert!(
        reply
            .iter()
            .any(|m| matches!(m, MavMessage::MESSAGE_INTERVAL(i) if i.interval_us == -1))
    );
    // REQUEST_DATA_STREAM groups, then stop.
    #[allow(deprecated)]
    let req = |id, rate, start| {
        MavMessage::REQUEST_DATA_STREAM(dialect::REQUEST_DATA_STREAM_DATA {
            req_message_rate: rate,
            target_system: 1,
            target_component: 1,
            req_stream_id: id,
            start_stop: start,
        })
    };
    #[allow(deprecated)]
    b.send(req(dialect::MavDataStream::MAV_DATA_STREAM_EXTRA3, 4, 1));
    let t = b.t;
    b.run(1.0);
    assert_eq!(
        b.ids(t + 0.001, b.t),
        [0, 132, 147, 193],
        "EXTRA3: DISTANCE_SENSOR, BATTERY_STATUS, EKF_STATUS_REPORT"
    );
    // EXTENDED_STATUS as ArduCopter's: SYS_STATUS and GPS_RAW_INT of what the sim sends, not
    // POSITION_TARGET_LOCAL_NED (85) or EXTENDED_SYS_STATE (245), which no group carries.
    #[allow(deprecated)]
    b.send(req(dialect::MavDataStream::MAV_DATA_STREAM_EXTRA3, 0, 0));
    #[allow(deprecated)]
    b.send(req(dialect::MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS, 4, 1));
    let t = b.t;
    b.run(1.0);
    let mut got = b.ids(t + 0.001, b.t);
    got.retain(|&id| id != 111);
    assert_eq!(
        got,
        [0, 1, 24],
        "EXTENDED_STATUS: SYS_STATUS, GPS_RAW_INT (and TIMESYNC)"
    );
    #[allow(deprecated)]
    b.send(req(dialect::MavDataStream::MAV_DATA_STREAM_ALL, 4, 1));
    let t = b.t;
    b.run(1.0);
    let all = b.ids(t + 0.001, b.t);
    assert!(
        !all.contains(&85) && !all.contains(&245),
        "ALL: the groups' messages only: {all:?}"
    );
    #[allow(deprecated)]
    b.send(req(dialect::MavDataStream::MAV_DATA_STREAM_ALL, 0, 0));
    let t = b.t;
    b.run(2.0);
    let mut left = b.ids(t + 0.001, b.t);
    left.retain(|&id| id != 111);
    assert_eq!(left, [0], "all stopped but the heartbeat (and TIMESYNC)");
}

#[test]
fn boot_takes_its_time_and_says_why_arming_is_refused() {
    let mut b = Bench::new(45.0);
    b.run(1.0);
    assert_eq!(
        b.last_heartbeat().system_status,
        dialect::MavState::MAV_STATE_BOOT
    );
    // GUIDED is accepted during boot, and silently undone by the mode switch at Ready.
    assert_eq!(b.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    b.run(1.5);
    assert_eq!(b.last_heartbeat().custom_mode, copter::GUIDED);
    let t = b.t;
    b.run(2.0);
    assert_eq!(b.ap.mode, copter::STABILIZE, "reverted at ArduPilot Ready");
    assert!(b.texts_since(t).iter().any(|s| s == "ArduPilot Ready"));
    assert!(!b.texts_since(t).iter().any(|s| s.contains("Mode")), "silently");
    assert_eq!(
        b.last_heartbeat().system_status,
        dialect::MavState::MAV_STATE_STANDBY
    );
    // After Ready GUIDED sticks, before the EKF is ready: arming then fails with its reason.
    assert_eq!(b.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    let t = b.t;
    assert_eq!(b.arm(), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(b.texts_since(t), ["Arm: GPS 1: Bad fix"]);
    b.run(25.0 - b.t);
    let t = b.t;
    assert_eq!(b.arm(), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(b.texts_since(t), ["Arm: Need Position Estimate"]);
    assert!(!b.ids(0.0, b.t).contains(&32));
    b.run(44.5 - b.t);
    assert_eq!(b.arm(), Some(MavResult::MAV_RESULT_FAILED), "not yet at 44.5 s");
    b.run(1.0);
    assert_eq!(
        b.arm(),
        Some(MavResult::MAV_RESULT_ACCEPTED),
        "armable after 45 s"
    );
    // PreArm texts came on their own every 30 s.
    let prearm: Vec<f64> = b
        .got
        .iter()
        .filter_map(|(t, m)| match m {
            MavMessage::STATUSTEXT(s) if crate::mav::statustext(s).starts_with("PreArm: ") => Some(*t),
            _ => None,
        })
        .collect();
    assert_eq!(prearm.len(), 2, "{prearm:?}");
    assert!((prearm[1] - prearm[0] - 30.0).abs() < 0.05);
}

#[test]
#[allow(deprecated)]
fn set_mode_is_not_acknowledged_and_do_set_mode_is() {
    let mut b = Bench::new(2.0);
    b.run(3.0);
    let out = b.send(MavMessage::SET_MODE(dialect::SET_MODE_DATA {
        custom_mode: copter::LOITER,
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    }));
    assert!(out.is_empty(), "no ack: {out:?}");
    assert_eq!(b.ap.mode, copter::LOITER);
    assert_eq!(b.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        b.cmd(MavCmd::MAV_CMD_DO_SET_MODE, [0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Some(MavResult::MAV_RESULT_DENIED),
        "without the custom-mode flag"
    );
    let t = b.t;
    b.run(1.01);
    let hb = b.got.iter().find_map(|(at, m)| match m {
        MavMessage::HEARTBEAT(h) if *at > t => Some((*at - t, h.custom_mode)),
        _ => None,
    });
    let (after, mode) = hb.expect("a heartbeat within a second");
    assert_eq!(mode, copter::GUIDED);
    assert!(after <= 1.0);
    let hb = b.last_heartbeat();
    assert!(hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED));
}

#[test]
fn parameters_are_read_listed_and_set_with_replies_and_unknown_names_get_none() {
    let mut b = Bench::new(2.0);
    b.run(1.0);
    let read = |name: &str| {
        MavMessage::PARAM_REQUEST_READ(dialect::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        })
    };
    let values = |b: &Bench, from: f64| -> Vec<(String, f32, f64)> {
        b.got
            .iter()
            .filter(|(t, _)| *t >= from)
            .filter_map(|(t, m)| match m {
                MavMessage::PARAM_VALUE(p) => {
                    Some((p.param_id.to_str().unwrap().to_string(), p.param_value, *t))
                }
                _ => None,
            })
            .collect()
    };
    let t = b.t;
    b.send(read("GUID_TIMEOUT"));
    b.send(read("NO_SUCH_PARAM"));
    b.run(0.5);
    let v = values(&b, t);
    assert_eq!(v.len(), 1, "one reply, none for the unknown name: {v:?}");
    assert_eq!((v[0].0.as_str(), v[0].1), ("GUID_TIMEOUT", 3.0));
    assert!((v[0].2 - t - 0.1).abs() < 0.02, "answered in about 0.1 s");
    let t = b.t;
    b.send(MavMessage::PARAM_SET(dialect::PARAM_SET_DATA {
        param_value: 1.5,
        target_system: 1,
        target_component: 1,
        param_id: "GUID_TIMEOUT".into(),
        param_type: dialect::MavParamType::MAV_PARAM_TYPE_REAL32,
    }));
    b.run(0.5);
    assert_eq!(
        values(&b, t)
            .iter()
            .map(|v| (v.0.as_str(), v.1))
            .collect::<Vec<_>>(),
        [("GUID_TIMEOUT", 1.5)]
    );
    assert_eq!(b.ap.params.get("GUID_TIMEOUT"), 1.5);
    let t = b.t;
    b.send(MavMessage::PARAM_REQUEST_LIST(dialect::PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    b.run(0.5);
    let all = values(&b, t);
    assert_eq!(all.len(), params::TABLE.len());
    assert!(all.iter().any(|v| v.0 == "WP_YAW_BEHAVIOR" && v.1 == 2.0));
}

#[test]
fn do_set_servo_drives_only_outputs_without_a_function() {
    let mut b = Bench::new(2.0);
    b.run(3.0);
    b.send(interval(36, 100_000.0));
    b.run(0.2);
    let servo9 = |b: &Bench| {
        b.got.iter().rev().find_map(|(_, m)| match m {
            MavMessage::SERVO_OUTPUT_RAW(s) => Some((s.servo1_raw, s.servo9_raw)),
            _ => None,
        })
    };
    assert_eq!(
        servo9(&b),
        Some((1000, 0)),
        "motors at minimum; output 9 sends nothing yet"
    );
    let set = |b: &mut Bench, n: f32, pwm: f32| {
        b.cmd(MavCmd::MAV_CMD_DO_SET_SERVO, [n, pwm, 0.0, 0.0, 0.0, 0.0, 0.0])
    };
    assert_eq!(set(&mut b, 9.0, 1900.0), Some(MavResult::MAV_RESULT_ACCEPTED));
    b.run(0.2);
    assert_eq!(servo9(&b), Some((1000, 1900)));
    let t = b.t;
    assert_eq!(set(&mut b, 3.0, 1500.0), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(b.texts_since(t), ["ServoRelayEvent: Channel 3 is already in use"]);
    b.ap.params.set("SERVO9_FUNCTION", 33.0);
    assert_eq!(
        set(&mut b, 9.0, 1100.0),
        Some(MavResult::MAV_RESULT_FAILED),
        "SERVO9_FUNCTION acts"
    );
    assert_eq!(set(&mut b, 17.0, 1100.0), Some(MavResult::MAV_RESULT_FAILED));
}

#[test]
fn the_mode_channel_override_selects_a_mode_and_its_release_restores_the_switch() {
    let mut b = Bench::new(2.0);
    b.run(3.0);
    assert_eq!(b.ap.mode, copter::STABILIZE);
    let ov = |ch5: u16| {
        MavMessage::RC_CHANNELS_OVERRIDE(dialect::RC_CHANNELS_OVERRIDE_DATA {
            chan1_raw: u16::MAX,
            chan2_raw: u16::MAX,
            chan3_raw: u16::MAX,
            chan4_raw: u16::MAX,
            chan5_raw: ch5,
            chan6_raw: u16::MAX,
            chan7_raw: u16::MAX,
            chan8_raw: u16::MAX,
            target_system: 1,
            target_component: 1,
            ..dialect::RC_CHANNELS_OVERRIDE_DATA::DEFAULT
        })
    };
    assert_eq!(b.set_mode(copter::GUIDED), Some(MavResult::MAV_RESULT_ACCEPTED));
    b.send(ov(rc::position_pwm(3)));
    b.run(0.1);
    assert_eq!(b.ap.mode, copter::LOITER, "the override's switch position");
    b.send(interval(65, 100_000.0));
    b.run(0.2);
    let ch5 = b.got.iter().rev().find_map(|(_, m)| match m {
        MavMessage::RC_CHANNELS(c) => Some(c.chan5_raw),
        _ => None,
    });
    assert_eq!(ch5, Some(rc::position_pwm(3)));
    b.send(ov(0));
    b.run(0.1);
    assert_eq!(b.ap.mode, copter::STABILIZE, "released: the radio's switch again");
    // An override that is not renewed lapses after RC_OVERRIDE_TIME (3 s).
    b.send(ov(rc::position_pwm(2)));
    b.run(0.1);
    assert_eq!(b.ap.mode, copter::ALT_HOLD);
    b.run(3.1);
    assert_eq!(b.ap.mode, copter::STABILIZE);
}

#[test]
fn battery_and_status_fields_are_clean_on_a_full_pack() {
    let mut b = Bench::new(2.0);
    b.run(3.0);
    let req = |id: u32| {
        command_long(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    };
    let out = b.send(req(147));
    assert_eq!(
        out.iter().map(mavlink::Message::message_id).collect::<Vec<_>>(),
        [77, 147],
        "ack, then the message"
    );
    let MavMessage::BATTERY_STATUS(bs) = &out[1] else {
        unreachable!()
    };
    assert_eq!(bs.fault_bitmask, dialect::MavBatteryFault::empty());
    let out = b.send(req(1));
    let MavMessage::SYS_STATUS(s) = &out[1] else {
        unreachable!()
    };
    assert!(s.onboard_control_sensors_present_extended.is_empty());
    assert!(s.onboard_control_sensors_enabled_extended.is_empty());
    assert!(s.onboard_control_sensors_health_extended.is_empty());
    // The rest of the extra messages answer too.
    for id in [24, 33, 148, 193, 242, 245] {
        let out = b.send(req(id));
        assert_eq!(out.len(), 2, "message {id}");
        assert_eq!(mavlink::Message::message_id(&out[1]), id);
    }
    let mut early = Bench::new(45.0);
    early.run(1.0);
    assert_eq!(
        early.cmd(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ),
        Some(MavResult::MAV_RESULT_FAILED),
        "no home before the EKF origin"
    );
    let out = b.send(MavMessage::TIMESYNC(dialect::TIMESYNC_DATA {
        tc1: 0,
        ts1: 42,
        target_system: 1,
        target_component: 1,
    }));
    assert!(matches!(&out[..], [MavMessage::TIMESYNC(t)] if t.ts1 == 42 && t.tc1 > 0));
}

#[test]
fn lean_angles_give_back_the_asked_acceleration_through_the_airframe() {
    use crate::sim::physics::thrust_vector;
    let f = crate::mav::frame::WallFrame::default();
    for yaw in [0.0, -1.2, 2.9] {
        for a in [[1.0, 0.0, 0.0], [0.0, -0.5, -1.0], [-2.0, 1.5, 0.8]] {
            let (r, p, t) = lean_for(a, yaw, 1.0);
            // The airframe works in the wall frame; back to NED, plus gravity.
            let thrust = f.vec_to_ned(thrust_vector(r, p, f.heading_from_ned(yaw), t));
            let got = [thrust[0], thrust[1], thrust[2] + G];
            for i in 0..3 {
                assert!((got[i] - a[i]).abs() < 1e-9, "{a:?} at {yaw}: {got:?}");
            }
        }
    }
    // The lean limit keeps the vertical part and shortens the horizontal one.
    let (r, p, _) = lean_for([20.0, 0.0, 0.0], 0.0, 30f64.to_radians());
    assert!(r.abs() < 1e-12 && (p + 30f64.to_radians()).abs() < 1e-9);
}
