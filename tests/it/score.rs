//! `score` end to end: synthetic paint logs with known errors against a plan, through the binary.

use crate::common;

use muralist::doc::paint_log::{PaintSample, write_log};
use muralist::doc::{self, Cap, Color, Document, Path, Role};

fn plan() -> Document {
    let red = Color([208, 48, 32]);
    let mut d = Document::default();
    d.paths.push(Path::new(
        "h",
        Role::Stroke,
        red,
        Cap::Thin,
        0.04,
        vec![[0.0, 1.0], [3.0, 1.0]],
    ));
    d.paths.push(Path::new(
        "v",
        Role::Stroke,
        red,
        Cap::Thin,
        0.04,
        vec![[4.0, 0.0], [4.0, 2.0]],
    ));
    d
}

/// Paints segment a->b with a constant offset `off` to the left, from arc `s0` to `len + s1`.
fn paint(a: [f64; 2], b: [f64; 2], off: f64, s0: f64, s1: f64, t0: f64) -> Vec<PaintSample> {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let u = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
    let n = [-u[1], u[0]];
    let v = 0.5;
    let step = 0.01;
    let count = ((len + s1 - s0) / step).round() as usize;
    (0..=count)
        .map(|i| {
            let s = s0 + i as f64 * step;
            PaintSample {
                t: t0 + i as f64 * step / v,
                x: a[0] + u[0] * s + n[0] * off,
                y: a[1] + u[1] * s + n[1] * off,
                width: 0.04,
                color: Color([208, 48, 32]),
                ..Default::default()
            }
        })
        .collect()
}

#[test]
fn score_reports_known_offsets_per_path_as_json() {
    let mut log = paint([0.0, 1.0], [3.0, 1.0], 0.015, 0.1, -0.2, 0.0);
    log.extend(paint([4.0, 0.0], [4.0, 2.0], -0.005, -0.03, 0.05, 100.0));
    let (_d, plan_file) = common::temp_file("plan.json", doc::write_string(&plan()).as_bytes());
    let (_d2, log_file) = common::temp_file("paint.jsonl", write_log(&log).as_bytes());
    let out = score(&plan_file, &log_file);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let h = &r["paths"][0];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    assert_eq!(h["id"], "h");
    assert!((f(&h["cross_track"]["rms"]) - 0.015).abs() < 1e-4);
    assert!(
        (f(&h["cross_track"]["mean"]) - 0.015).abs() < 1e-4,
        "offset to the left is positive"
    );
    assert!((f(&h["start_offset"]) - 0.1).abs() < 1e-4);
    assert!((f(&h["end_offset"]) + 0.2).abs() < 1e-4);
    assert!((f(&h["painted_length"]) - 2.7).abs() < 1e-3);
    assert!((f(&h["speed"]["mean"]) - 0.5).abs() < 1e-3 && f(&h["speed"]["cv"]) < 0.01);
    let v = &r["paths"][1];
    assert!((f(&v["cross_track"]["max"]) - 0.005).abs() < 1e-4);
    assert!(
        (f(&v["cross_track"]["mean"]) + 0.005).abs() < 1e-4,
        "to the right is negative"
    );
    assert!((f(&v["start_offset"]) + 0.03).abs() < 1e-4);
    assert!((f(&v["end_offset"]) - 0.05).abs() < 1e-4);
    assert_eq!(r["overspray"]["samples"], 0);
    // One aim offset explains both: 1.5 cm above the horizontal path, 5 mm right of the
    // vertical one; the table says what to fly with.
    let aim = &r["aim"];
    assert!(
        (f(&aim["x"]) - 0.005).abs() < 1e-4 && (f(&aim["y"]) - 0.015).abs() < 1e-4,
        "{aim}"
    );
    assert!(
        common::stderr(&out).contains("fly with --aim-offset 0.0050,0.0150"),
        "{}",
        common::stderr(&out)
    );
    // Off the plan: the 1.5 cm strip beside "h" (2.7 m long), the 0.5 cm strip beside "v"
    // (2.08 m) and the overshoots at v's ends, about 0.055 m² in all.
    let area = f(&r["overspray"]["area_m2"]);
    assert!((0.045..0.065).contains(&area), "overspray area {area}");
    let table = common::stderr(&out);
    assert!(
        table.contains("xt_rms") && table.lines().any(|l| l.starts_with("h ")),
        "{table}"
    );
}

#[test]
fn score_rejects_a_bad_log_line_naming_it() {
    let (_d, plan_file) = common::temp_file("plan.json", doc::write_string(&plan()).as_bytes());
    let (_d2, log_file) = common::temp_file(
        "paint.jsonl",
        b"{\"t\":0,\"x\":0,\"y\":1,\"width\":0.04,\"color\":\"#d03020\"}\nnot json\n",
    );
    let out = score(&plan_file, &log_file);
    assert_eq!(out.status.code(), Some(2));
    let e = common::stderr(&out);
    assert!(e.contains("paint.jsonl: line 2: "), "{e}");
}

#[test]
fn a_simulated_straight_pass_scores_like_its_physics() {
    // Fly the simulator in lock-step along a plan path at 0.5 m from the wall, spraying, and
    // score the log: the line is on the path within the positioning noise.
    use muralist::mav::dialect::{self, MavCmd, MavMessage};
    use muralist::mav::{command_long, copter, typemask};
    use muralist::sim::{Config, Sim};
    let hdr = mavlink::MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let mut sim = Sim::new(Config {
        boot_time: 0.5,
        start: [0.0, 0.0, 0.675],
        ..Config::default()
    });
    sim.run_until(1.0);
    sim.handle(
        &hdr,
        &command_long(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, copter::GUIDED as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    );
    sim.handle(
        &hdr,
        &command_long(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    );
    sim.handle(
        &hdr,
        &command_long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
    );
    sim.run_until(10.0);
    assert!((sim.body.pos[1] - 1.0).abs() < 0.05);
    sim.handle(
        &hdr,
        &command_long(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    );
    let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(dialect::SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx: 0.5,
        type_mask: dialect::PositionTargetTypemask::from_bits_truncate(typemask::VELOCITY),
        target_system: 1,
        coordinate_frame: dialect::MavFrame::MAV_FRAME_LOCAL_NED,
        ..dialect::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    });
    while sim.t < 16.0 {
        sim.handle(&hdr, &sp);
        sim.run_until(sim.t + 0.05);
    }
    sim.handle(
        &hdr,
        &command_long(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1100.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    );
    sim.run_until(17.0);
    let mut d = Document::default();
    d.paths.push(Path::new(
        "p",
        Role::Stroke,
        Color::BLACK,
        Cap::Thin,
        0.04,
        vec![[0.0, 1.0], [3.0, 1.0]],
    ));
    let r = muralist::score::score(&d, sim.paint_log(), &muralist::score::Options::default()).unwrap();
    let p = &r.paths[0];
    assert!(p.samples > 200);
    // A straight line at a constant offset below the path (flown at the centre's height): the
    // drone pitches about 1.4 degrees into the wall's wash, which lowers the nozzle on its 0.6 m
    // boom by 1.5 cm, and the downwash carries the droplets a few millimetres further down
    // (docs/rig.md). Around that offset, only the positioning noise.
    let xt = &p.cross_track;
    assert!((-0.025..-0.01).contains(&xt.mean), "{xt:?}");
    assert!(xt.rms - xt.mean.abs() < 0.003 && xt.max < 0.03, "{xt:?}");
    // The valve opened 0.1-0.2 s after the command, as the drone (hovering at the path's start
    // within the positioning noise) began to move.
    assert!(
        p.start_offset.unwrap() > -0.02 && p.start_offset.unwrap() < 0.1,
        "{:?}",
        p.start_offset
    );
    assert!(p.painted_length > 2.5, "{}", p.painted_length);
}

/// Runs the score binary on a plan file and a paint log file.
fn score(plan: &std::path::Path, log: &std::path::Path) -> std::process::Output {
    let (plan, log) = (plan.to_str().unwrap(), log.to_str().unwrap());
    common::run(env!("CARGO_BIN_EXE_score"), &[plan, "--paint-log", log], b"")
}

#[test]
fn the_stderr_table_of_a_big_plan_shows_the_least_covered_paths_and_counts_the_rest() {
    // 60 one-metre strokes, path i painted along its first 1.5 i cm (1.5 i % covered): the 40
    // least covered are p0..p39, shown in plan order; the 20 others are counted on one line.
    let red = Color([208, 48, 32]);
    let mut d = Document::default();
    let mut log = Vec::new();
    for i in 0..60 {
        let y = i as f64 * 0.1;
        d.paths.push(Path::new(
            format!("p{i}"),
            Role::Stroke,
            red,
            Cap::Thin,
            0.04,
            vec![[0.0, y], [1.0, y]],
        ));
        let covered = 0.015 * i as f64;
        if covered > 0.02 {
            log.extend(paint(
                [0.0, y],
                [1.0, y],
                0.0,
                0.0,
                covered - 1.0,
                10.0 * i as f64,
            ));
        }
    }
    let (_d, plan_file) = common::temp_file("plan.json", doc::write_string(&d).as_bytes());
    let (_d2, log_file) = common::temp_file("paint.jsonl", write_log(&log).as_bytes());
    let out = score(&plan_file, &log_file);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let table = common::stderr(&out);
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.starts_with('p') && !l.starts_with("path "))
        .collect();
    assert_eq!(rows.len(), muralist::score::TABLE_ROWS, "{table}");
    for (k, row) in rows.iter().enumerate() {
        assert!(row.starts_with(&format!("p{k} ")), "{table}");
    }
    let more = table
        .lines()
        .find(|l| l.starts_with("... 20 more paths, each at least "))
        .unwrap_or_else(|| panic!("{table}"));
    let floor: f64 = more["... 20 more paths, each at least ".len()..]
        .split('%')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((58.0..=61.0).contains(&floor), "{more}");
    // The JSON still has every path.
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["paths"].as_array().unwrap().len(), 60);
}

/// A crew scores one flight's paint against that flight: with `--flight`, `--paths` or `--ids`
/// (fly's selection flags) the paths of other flights are left out, so paint is not taken for a
/// neighbouring line that flight never flew; the report keeps the plan's indices.
#[test]
fn score_of_one_flight_leaves_the_other_flights_paths_out() {
    let mut d = plan();
    // The next flight's line 5 cm above "h": the paint, 3 cm off "h", is nearer to it.
    let mut above = d.paths[0].clone();
    above.id = "h2".into();
    above.points = vec![[0.0, 1.05], [3.0, 1.05]];
    d.paths.insert(1, above);
    let mut v: serde_json::Value = serde_json::from_str(&doc::write_string(&d)).unwrap();
    v["flights"] = serde_json::json!([
        {"paths": [0, 1], "color": "#d03020", "paint_g": 1.0, "time_s": 10.0},
        {"paths": [1, 3], "color": "#d03020", "paint_g": 2.0, "time_s": 20.0},
    ]);
    let (_d, plan_file) = common::temp_file("plan.json", v.to_string().as_bytes());
    let log = paint([0.0, 1.0], [3.0, 1.0], 0.03, 0.0, 0.0, 0.0);
    let (_d2, log_file) = common::temp_file("paint.jsonl", write_log(&log).as_bytes());
    let run = |extra: &[&str]| {
        let mut args = vec![
            plan_file.to_str().unwrap(),
            "--paint-log",
            log_file.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        common::run(env!("CARGO_BIN_EXE_score"), &args, b"")
    };
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    // The whole plan: the paint is taken for h2's.
    let out = run(&[]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        f(&r["paths"][0]["coverage"]) < 0.01 && f(&r["paths"][1]["coverage"]) > 0.99,
        "{r}"
    );
    for extra in [&["--flight", "1"][..], &["--paths", "0..1"], &["--ids", "h"]] {
        let out = run(extra);
        assert!(out.status.success(), "{extra:?}: {}", common::stderr(&out));
        let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let paths = r["paths"].as_array().unwrap();
        assert_eq!(paths.len(), 1, "{extra:?}");
        let h = &paths[0];
        assert_eq!((h["index"].as_u64(), h["id"].as_str()), (Some(0), Some("h")));
        assert!(f(&h["coverage"]) > 0.99, "{extra:?}: {h}");
        assert!((f(&h["cross_track"]["mean"]) - 0.03).abs() < 1e-4, "{h}");
    }
    // The second flight's paths keep the plan's indices; paint off them is overspray.
    let out = run(&["--flight", "2"]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let idx: Vec<u64> = r["paths"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["index"].as_u64().unwrap())
        .collect();
    assert_eq!(idx, [1, 2]);
    // A log of the second flight's "v", and paint beside "h" (not the second flight's): the
    // latter is overspray when the second flight is scored.
    let mut log2 = paint([4.0, 0.0], [4.0, 2.0], 0.0, 0.0, 0.0, 0.0);
    log2.extend(paint([0.0, 0.9], [1.0, 0.9], 0.0, 0.0, 0.0, 50.0));
    let (_d3, log2_file) = common::temp_file("paint2.jsonl", write_log(&log2).as_bytes());
    let plan_arg = plan_file.to_str().unwrap();
    let log2_arg = log2_file.to_str().unwrap();
    let out = common::run(
        env!("CARGO_BIN_EXE_score"),
        &[plan_arg, "--paint-log", log2_arg, "--flight", "2"],
        b"",
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(f(&r["paths"][1]["coverage"]) > 0.99, "{r}");
    assert_eq!(r["overspray"]["samples"].as_u64(), Some(101), "{r}");
    for (extra, want) in [
        (&["--flight", "3"][..], "--flight 3: the plan has flights 1..2"),
        (&["--paths", "2..9"], "--paths 2..9: the plan has paths 0..3"),
        (&["--ids", "nope"], "--ids: no path has the id `nope`"),
        (&["--flight", "1", "--ids", "h"], "cannot be used with"),
    ] {
        let mut args = vec![plan_arg, "--paint-log", log2_arg];
        args.extend_from_slice(extra);
        common::refuses("score", env!("CARGO_BIN_EXE_score"), &args, b"", 2, want);
    }
}
