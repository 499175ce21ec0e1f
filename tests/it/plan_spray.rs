//! plan-spray: valve timing against the time model, flight budgets, the summary, bad input.

use crate::common::{self, stage};

use muralist::doc::{self, Cap, Color, Document, Path, Point, Role, Wall};
use muralist::geom::{dist, point_at, polyline_length};
use muralist::plan::spray::{self, Params, ShortLead};
use proptest::prelude::*;

const EXE: &str = env!("CARGO_BIN_EXE_plan-spray");

/// A wavy path from `x0` at height `y`, with a curved lead-in and a straight lead-out of `lead` m.
/// A wavy line, its points on the 0.1 mm grid the tools write (so a tool's output compares
/// exactly with it).
fn wavy(id: &str, color: Color, cap: Cap, x0: f64, y: f64, len: f64, lead: Option<f64>) -> Path {
    let n = 40;
    let grid = |v: f64| (v * 1e4).round() / 1e4;
    let pts: Vec<Point> = (0..=n)
        .map(|k| {
            let x = x0 + len * k as f64 / n as f64;
            [grid(x), grid(y + 0.2 * (x * 2.0).sin())]
        })
        .collect();
    let mut p = Path::new(id, Role::Stroke, color, cap, 0.05, pts);
    if let Some(l) = lead {
        let s = p.start();
        // Two segments bending into the first point.
        p.lead_in = Some(vec![
            [grid(s[0] - l * 0.7), grid(s[1] - l * 0.7)],
            [grid(s[0] - l * 0.5), s[1]],
            s,
        ]);
        let e = p.end();
        p.lead_out = Some(vec![e, [grid(e[0] + l), e[1]]]);
    }
    p
}

fn document(paths: Vec<Path>) -> Document {
    Document {
        wall: Some(Wall {
            width: Some(30.0),
            height: Some(12.0),
            origin_height: 0.5,
            ..Wall::default()
        }),
        paths,
        ..Document::default()
    }
}

/// Where paint starts and stops on a planned path in the time model: the flown-line positions at
/// `t(on) + latency` and `t(off) + close_latency`, and the speeds there.
fn paint_ends(p: &Path, params: &Params) -> (Point, Point, f64, f64) {
    let m = spray::path_motion(p, params);
    let s = p.spray.as_ref().expect("planned");
    let close = s.close_latency.expect("close_latency written");
    let line = spray::flown_line(p);
    let t_start = m.t_at(s.on) + s.latency;
    let t_stop = m.t_at(s.off) + close;
    (
        point_at(&line, m.s_at(t_start)),
        point_at(&line, m.s_at(t_stop)),
        m.v_at(t_start),
        m.v_at(t_stop),
    )
}

#[test]
fn paint_starts_and_stops_within_a_centimetre_at_painting_speeds() {
    // Leads of every sort: none, too short, just enough, generous; speeds 0.3 to 1.0 m/s; both
    // short-lead policies; open and close latencies that differ.
    let leads = [None, Some(0.02), Some(0.12), Some(0.3), Some(1.0)];
    for speed in [0.3, 0.45, 0.6, 0.8, 1.0] {
        for policy in ["lengthen", "slow"] {
            let paths: Vec<Path> = leads
                .iter()
                .enumerate()
                .map(|(k, l)| {
                    wavy(
                        &format!("p{k}"),
                        Color::BLACK,
                        Cap::Thin,
                        1.0,
                        2.0 + k as f64,
                        3.0,
                        *l,
                    )
                })
                .collect();
            let input = doc::write_string(&document(paths.clone()));
            let speed_s = speed.to_string();
            let args = [
                "--speed",
                &speed_s,
                "--latency",
                "0.15",
                "--close-latency",
                "0.1",
                "--short-lead",
                policy,
                // The wavy paths' curves would slow them: the curve limit is tested below.
                "--max-lateral-accel",
                "1000",
            ];
            let out = common::run_doc(EXE, &args, input.as_bytes());
            let params = Params {
                speed,
                max_lateral_accel: 1000.0,
                latency: 0.15,
                close_latency: Some(0.1),
                short_lead: if policy == "slow" {
                    ShortLead::Slow
                } else {
                    ShortLead::Lengthen
                },
                ..Params::default()
            };
            for (p, orig) in out.paths.iter().zip(&paths) {
                // The painted part is untouched, whatever happened to the leads.
                assert_eq!(p.points.len(), orig.points.len());
                assert!(
                    p.points
                        .iter()
                        .zip(&orig.points)
                        .all(|(a, b)| dist(*a, *b) < 1e-12)
                );
                let (start, stop, v_start, v_stop) = paint_ends(p, &params);
                let v = p.speed.unwrap();
                assert!(
                    dist(start, p.start()) < 0.01,
                    "{policy} {speed} m/s {}: paint starts {:.4} m from the first point",
                    p.id,
                    dist(start, p.start())
                );
                assert!(dist(stop, p.end()) < 0.01, "{policy} {speed} {}: stops off", p.id);
                // At full painting speed when paint lands: uniform line width.
                assert!(
                    (v_start - v).abs() < 1e-6 && (v_stop - v).abs() < 1e-6,
                    "{policy} {}",
                    p.id
                );
                if policy == "lengthen" {
                    assert!((v - speed).abs() < 1e-12);
                } else {
                    assert!(v <= speed + 1e-12 && v >= params.min_speed - 1e-12);
                }
            }
        }
    }
}

#[test]
fn the_summary_file_matches_the_plan() {
    let red = Color([0xd0, 0x30, 0x20]);
    let paths = vec![
        wavy("a", Color::BLACK, Cap::Thin, 0.0, 1.0, 5.0, Some(0.5)),
        wavy("b", Color::BLACK, Cap::Thin, 0.0, 2.0, 5.0, Some(0.5)),
        wavy("c", red, Cap::Wide, 0.0, 3.0, 5.0, Some(0.5)),
    ];
    let input = doc::write_string(&document(paths));
    let dir = tempfile::tempdir().unwrap();
    let sum = dir.path().join("summary.json");
    let out = common::run(EXE, &["--json-summary", sum.to_str().unwrap()], input.as_bytes());
    assert!(out.status.success(), "{}", common::stderr(&out));
    let plan = doc::read_str(&String::from_utf8(out.stdout.clone()).unwrap()).unwrap();
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&sum).unwrap()).unwrap();
    assert_eq!(s["paths"], 3);
    assert_eq!(s["flight_count"].as_u64().unwrap() as usize, plan.flights.len());
    assert_eq!(plan.flights.len(), 2);
    let painted: f64 = plan.paths.iter().map(|p| polyline_length(&p.points)).sum();
    assert!((s["painted_m"].as_f64().unwrap() - painted).abs() < 5.1e-5);
    // Metres to 0.1 mm, grams to the milligram, in the totals, the colours and the flights.
    let text = std::fs::read_to_string(&sum).unwrap();
    let mut seen = 0;
    for line in text.lines() {
        for (key, decimals) in [("\"painted_m\": ", 4), ("\"paint_g\": ", 3)] {
            if let Some(v) = line.trim().strip_prefix(key) {
                let v = v.trim_end_matches(',');
                let d = v.split_once('.').map_or(0, |(_, f)| f.len());
                assert!(d <= decimals, "{line}");
                seen += 1;
            }
        }
    }
    assert_eq!(seen, 2 * (1 + 2 + 2), "{text}");
    let air: f64 = plan.flights.iter().map(|f| f.time_s).sum();
    // The plan's flight times are to the millisecond, the summary's minutes to a thousandth.
    let ms = plan.flights.len() as f64 * 0.0005 / 60.0 + 0.0005;
    assert!((s["air_minutes"].as_f64().unwrap() - air / 60.0).abs() < ms + 1e-9);
    assert_eq!(s["colors"][1]["color"], "#d03020");
    assert_eq!(s["cans"], 2);
    // The stderr summary names the flights and colours.
    let err = common::stderr(&out);
    assert!(
        err.contains("3 paths") && err.contains("2 flights") && err.contains("#d03020"),
        "{err}"
    );
    assert_eq!(plan.history.last().unwrap().tool, "plan-spray");
    // No stray temporary file next to the summary (atomic write).
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_path_over_a_budget_is_split_or_named() {
    let long = wavy("too-long", Color::BLACK, Cap::Thin, 0.0, 1.0, 30.0, Some(0.5));
    let input = doc::write_string(&document(vec![long.clone()]));
    // More paint than a can holds: split into parts that each fit, abutting, in order.
    let out = common::run(EXE, &["--can-grams", "20"], input.as_bytes());
    assert_eq!(out.status.code(), Some(0), "{}", common::stderr(&out));
    let plan = doc::read_str(&String::from_utf8(out.stdout.clone()).unwrap()).unwrap();
    assert!(plan.paths.len() > 1);
    for (k, w) in plan.paths.windows(2).enumerate() {
        assert_eq!(w[0].id, format!("too-long.{}", k + 1));
        assert!(muralist::geom::dist(w[0].end(), w[1].start()) < 1e-9);
    }
    let total: f64 = plan.paths.iter().map(|p| p.length()).sum();
    assert!((total - long.length()).abs() < 1e-6);
    assert!(plan.flights.iter().all(|f| f.paint_g <= 20.0 + 1e-9));
    assert!(
        common::stderr(&out).contains("split into"),
        "{}",
        common::stderr(&out)
    );
}

#[test]
fn a_document_with_regions_is_refused() {
    let d = doc::read_str(
        r##"{"format":"muralist/paths","version":1,"units":"m","regions":[{"id":"r0","color":"#ff0000","fill_rule":"nonzero","rings":[[[0,0],[1,0],[1,1]]]}]}"##,
    )
    .unwrap();
    let out = common::run(EXE, &[], doc::write_string(&d).as_bytes());
    assert_eq!(out.status.code(), Some(2));
    assert!(
        common::stderr(&out).contains("not infilled yet"),
        "{}",
        common::stderr(&out)
    );
}

#[test]
fn bad_flags_and_documents_exit_2() {
    let input = doc::write_string(&document(vec![wavy(
        "a",
        Color::BLACK,
        Cap::Thin,
        0.0,
        1.0,
        1.0,
        None,
    )]));
    for args in [
        &["--speed", "0"][..],
        &["--latency", "-1"],
        &["--flight-minutes", "0.5"],
    ] {
        let out = common::run(EXE, args, input.as_bytes());
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
    let out = common::run(EXE, &[], b"{\"format\": \"nope\"}");
    assert_eq!(out.status.code(), Some(2));
    assert!(common::stderr(&out).starts_with("plan-spray: error: <stdin>: format"));
}

#[test]
fn an_empty_document_plans_to_no_flights() {
    let out = common::run_doc(EXE, &[], doc::write_string(&Document::default()).as_bytes());
    assert!(out.flights.is_empty() && out.paths.is_empty());
}

#[test]
fn an_empty_documents_json_summary_has_no_negative_zero() {
    // Its totals are sums of nothing, -0 in Rust: written as 0.
    let dir = tempfile::tempdir().unwrap();
    let sum = dir.path().join("summary.json");
    let input = doc::write_string(&Document::default());
    let out = common::run(EXE, &["--json-summary", sum.to_str().unwrap()], input.as_bytes());
    assert!(out.status.success(), "{}", common::stderr(&out));
    let text = std::fs::read_to_string(&sum).unwrap();
    assert!(!text.contains("-0"), "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["painted_m"].as_f64(), Some(0.0));
    assert!(!common::stderr(&out).contains("-0"), "{}", common::stderr(&out));
}

/// Checks every flight of a plan against the budgets, independently of the planner's loop.
fn check_flights(plan: &Document, params: &Params) {
    let n = plan.paths.len();
    let mut next = 0;
    // Grams left in the last can opened of each colour.
    let mut open: std::collections::HashMap<Color, f64> = Default::default();
    for (k, f) in plan.flights.iter().enumerate() {
        let [a, b] = f.paths;
        assert_eq!(a, next, "flights are contiguous and cover every path");
        assert!(b > a);
        next = b;
        let paths = &plan.paths[a..b];
        assert!(
            paths.iter().all(|p| p.color == f.color),
            "flight {k} has one colour"
        );
        assert!(
            paths.iter().all(|p| p.cap == paths[0].cap),
            "flight {k} has one cap"
        );
        let time = spray::flight_time(plan, f.paths, params);
        // A flight's time is written to the millisecond, its paint to the milligram.
        assert!(
            (time - f.time_s).abs() < 5e-4 + 1e-9,
            "flight {k}: recorded time {} is the model's {time}",
            f.time_s
        );
        assert!(
            time <= params.budget_s() + 1e-9,
            "flight {k}: {time} s over the battery"
        );
        let paint: f64 = paths.iter().map(|p| spray::paint_g(p, params)).sum();
        assert!(
            (paint - f.paint_g).abs() < 5e-4 + 1e-9,
            "flight {k}: {paint} g, {} recorded",
            f.paint_g
        );
        let fresh = f.fresh_can.unwrap();
        let left = match open.get(&f.color) {
            Some(&left) if !fresh => left,
            None if !fresh => panic!("flight {k}: no can of {} to carry on with", f.color),
            _ => params.can_grams,
        };
        assert!(
            paint <= left + 1e-9,
            "flight {k}: {paint} g from a can with {left} g left"
        );
        if fresh && let Some(&was) = open.get(&f.color) {
            let first = spray::paint_g(&plan.paths[a], params);
            assert!(
                was < first,
                "flight {k}: a fresh can while the open one had {was} g for {first} g"
            );
        }
        open.insert(f.color, left - paint);
        // Greedy: a flight that ended on a budget could not have taken the next path.
        if b < n && plan.paths[b].color == f.color && plan.paths[b].cap == paths[0].cap {
            let more_time = spray::flight_time(plan, [a, b + 1], params) > params.budget_s();
            let more_paint = paint + spray::paint_g(&plan.paths[b], params) > left;
            assert!(more_time || more_paint, "flight {k} stopped early");
        }
    }
    assert_eq!(next, n);
}

fn arb_paths() -> impl Strategy<Value = Vec<(u8, f64, f64, f64, f64, bool)>> {
    // (colour, x, y, length, lead, wide cap)
    prop::collection::vec(
        (
            0u8..3,
            0.0..20.0f64,
            0.0..10.0f64,
            0.1..40.0f64,
            0.0..1.0f64,
            any::<bool>(),
        ),
        0..40,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn flights_never_exceed_the_battery_or_the_can(
        specs in arb_paths(),
        minutes in 1.5..12.0f64,
        can in 30.0..400.0f64,
        sorted in any::<bool>(),
    ) {
        let colours = [Color([200, 30, 30]), Color([30, 30, 200]), Color([20, 20, 20])];
        let mut specs = specs;
        if sorted {
            specs.sort_by_key(|s| s.0);
        }
        let paths: Vec<Path> = specs
            .iter()
            .enumerate()
            .map(|(i, &(c, x, y, len, lead, wide))| {
                let cap = if wide { Cap::Wide } else { Cap::Thin };
                wavy(&format!("p{i}"), colours[c as usize], cap, x, y, len, (lead > 0.1).then_some(lead))
            })
            .collect();
        let params = Params { flight_minutes: minutes, reserve_minutes: 1.0, can_grams: can, ..Params::default() };
        prop_assume!(params.check().is_ok());
        match spray::plan(document(paths.clone()), &params) {
            Ok((plan, summary, _)) => {
                check_flights(&plan, &params);
                prop_assert_eq!(summary.flight_count, plan.flights.len());
                let fresh = plan.flights.iter().filter(|f| f.fresh_can == Some(true)).count();
                prop_assert_eq!(summary.cans, fresh);
            }
            Err(e) => {
                // Only when some path alone is over a budget, and the error names it.
                prop_assert_eq!(e.exit_code(), 2);
                let roomy = Params { flight_minutes: 1e4, can_grams: 1e9, ..params.clone() };
                let (plan, _, _) = spray::plan(document(paths), &roomy).unwrap();
                let over: Vec<&str> = (0..plan.paths.len())
                    .filter(|&i| {
                        spray::flight_time(&plan, [i, i + 1], &params) > params.budget_s()
                            || spray::paint_g(&plan.paths[i], &params) > params.can_grams
                    })
                    .map(|i| plan.paths[i].id.as_str())
                    .collect();
                prop_assert!(!over.is_empty(), "error without an over-budget path: {}", e);
                let msg = e.to_string();
                prop_assert!(over.iter().any(|id| msg.contains(&format!("path {id} "))), "{}", msg);
            }
        }
    }
}

#[test]
fn the_harbour_section_plans_end_to_end_and_its_patch_too() {
    let args = common::harbour_args(&["--layer", "left"]);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let doc = common::planned(&argv, 4);
    let dir = tempfile::tempdir().unwrap();
    let sum = dir.path().join("summary.json").display().to_string();
    // A small can, so that the section needs several flights of some colours.
    let planned = stage(EXE, &["--can-grams", "60", "--json-summary", &sum], &doc);
    let plan = doc::read_str(std::str::from_utf8(&planned).unwrap()).unwrap();
    let params = Params {
        can_grams: 60.0,
        ..Params::default()
    };
    assert!(
        plan.paths.len() > 50,
        "strokes, fills and lettering: {}",
        plan.paths.len()
    );
    assert!(
        plan.paths.iter().any(|p| p.role == Role::Fill) && plan.paths.iter().any(|p| p.role == Role::Stroke)
    );
    for p in &plan.paths {
        let (start, stop, _, _) = paint_ends(p, &params);
        assert!(
            dist(start, p.start()) < 0.01 && dist(stop, p.end()) < 0.01,
            "{}",
            p.id
        );
    }
    check_flights(&plan, &params);
    assert!(
        plan.flights.len() > 4,
        "several colours and cans: {}",
        plan.flights.len()
    );
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&sum).unwrap()).unwrap();
    assert_eq!(s["flight_count"].as_u64().unwrap() as usize, plan.flights.len());
    // A wrong segment on the longest stroke, erased, extended and planned like any plan.
    let (k, long) = plan
        .paths
        .iter()
        .enumerate()
        .filter(|(_, p)| p.role == Role::Stroke)
        .max_by(|a, b| a.1.length().total_cmp(&b.1.length()))
        .unwrap();
    let (_d, plan_file) = common::temp_file("plan.json", &planned);
    let (_d2, bad) = common::temp_file("bad.txt", format!("{} 1.0 1.6\n{k}\n", long.id).as_bytes());
    let patch = stage(
        env!("CARGO_BIN_EXE_erase"),
        &["--segments", bad.to_str().unwrap(), plan_file.to_str().unwrap()],
        b"",
    );
    let patch = stage(env!("CARGO_BIN_EXE_extend-paths"), &[], &patch);
    let patch_plan = doc::read_str(std::str::from_utf8(&stage(EXE, &[], &patch)).unwrap()).unwrap();
    assert_eq!(patch_plan.paths.len(), 2);
    assert!(
        patch_plan
            .flights
            .iter()
            .all(|f| f.color == Color([0xf2, 0xef, 0xe9]))
    );
    for p in &patch_plan.paths {
        assert_eq!(p.erases.as_ref().and_then(|c| c.segment()).unwrap().path, long.id);
        let (start, _, _, _) = paint_ends(p, &Params::default());
        assert!(dist(start, p.start()) < 0.01);
    }
}

/// `make` in a section folder of examples/, with the test's binaries and a private output folder.
fn make(
    section: &std::path::Path,
    out: &std::path::Path,
    bad: &std::path::Path,
    args: &[&str],
) -> std::process::Output {
    let bin = std::path::Path::new(EXE).parent().unwrap();
    std::process::Command::new("make")
        .arg("-C")
        .arg(section)
        .arg(format!("BIN={}", bin.display()))
        .arg(format!("OUT={}", out.display()))
        .arg(format!("BAD={}", bad.display()))
        .args(args)
        .output()
        .expect("make runs")
}

#[test]
fn a_section_makefile_replans_only_what_changed() {
    if std::process::Command::new("make")
        .arg("--version")
        .output()
        .is_err()
    {
        common::skip("make is not installed");
        return;
    }
    let section = common::root().join("examples/harbour/right");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, "p0 0.1 0.4\n").unwrap();
    let first = make(&section, &out, &bad, &["-j2"]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    for f in [
        "plan.json",
        "summary.json",
        "preview.png",
        "patch.json",
        "patch-plan.json",
        "repaint-plan.json",
    ] {
        assert!(out.join(f).is_file(), "{f} made");
    }
    let plan = doc::read_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    assert!(!plan.flights.is_empty());
    let patch = doc::read_str(&std::fs::read_to_string(out.join("patch-plan.json")).unwrap()).unwrap();
    assert_eq!(patch.paths.len(), 1);
    assert!(patch.paths[0].spray.is_some());
    // Up to date: `make -q` says so.
    assert_eq!(make(&section, &out, &bad, &["-q"]).status.code(), Some(0));
    // A new bad.txt: the plan stays, the patch is out of date.
    std::thread::sleep(std::time::Duration::from_millis(1100));
    std::fs::write(&bad, "p0 0.1 0.4\np1 0.1 0.3\n").unwrap();
    let plan_target = out.join("plan.json").display().to_string();
    let patch_target = out.join("patch-plan.json").display().to_string();
    assert_eq!(
        make(&section, &out, &bad, &["-q", &plan_target]).status.code(),
        Some(0)
    );
    assert_eq!(
        make(&section, &out, &bad, &["-q", &patch_target]).status.code(),
        Some(1)
    );
    // Other plan-spray arguments: plan-spray runs again, svg2paths .. extend-paths do not.
    let run = make(&section, &out, &bad, &["SPRAY_ARGS=--can-grams 50"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let log = String::from_utf8_lossy(&run.stdout);
    assert!(log.contains("plan-spray --can-grams 50"), "{log}");
    for stage in ["svg2paths ", "split-corners ", "infill ", "sort-paths "] {
        assert!(!log.contains(stage), "{stage} ran again: {log}");
    }
    let patch = doc::read_str(&std::fs::read_to_string(out.join("patch-plan.json")).unwrap()).unwrap();
    assert_eq!(patch.paths.len(), 2, "the new bad.txt was used");
}

/// Where paint started and stopped when a planned path is flown in small time steps, and the
/// speed at those moments: `(start_s, stop_s, v_start, v_stop)`, arc lengths along the flown line.
///
/// Independent of the planner's motion formulas: the drone starts at rest at the start of the
/// flown line, speeds up at `accel` to the path's `speed`, and brakes at `accel` so as to stop at
/// the end (speed capped by `sqrt(2 accel * distance left)`), integrated with the trapezoid rule
/// at `dt`. The valve command goes out the moment the drone passes `spray.on` (`spray.off`);
/// paint starts `latency` (stops `close_latency`) seconds after it.
fn fly_valve(p: &Path, accel: f64, dt: f64) -> (f64, f64, f64, f64) {
    let spray = p.spray.as_ref().expect("planned");
    let close = spray.close_latency.expect("close_latency");
    let (vt, len) = (p.speed.expect("planned"), polyline_length(&spray::flown_line(p)));
    let (on, off) = (spray.on, spray.off);
    let (mut t, mut s, mut v) = (0.0f64, 0.0f64, 0.0f64);
    // Times of the open and close commands, then where and how fast paint started and stopped.
    let (mut cmd_on, mut cmd_off) = (None::<f64>, None::<f64>);
    let (mut start, mut stop) = (None::<(f64, f64)>, None::<(f64, f64)>);
    if on <= 0.0 {
        cmd_on = Some(0.0);
    }
    let t_max = 100.0 + 10.0 * len / vt;
    while stop.is_none() {
        assert!(t < t_max, "{}: the valve never closed", p.id);
        let v1 = (v + accel * dt)
            .min(vt)
            .min((2.0 * accel * (len - s)).max(0.0).sqrt());
        let s1 = s + 0.5 * (v + v1) * dt;
        let t1 = t + dt;
        // Crossing a trigger point inside this step: the command time, interpolated.
        let cross = |x: f64| t + dt * ((x - s) / (s1 - s)).clamp(0.0, 1.0);
        if cmd_on.is_none() && s1 >= on {
            cmd_on = Some(cross(on));
        }
        if cmd_off.is_none() && s1 >= off {
            cmd_off = Some(cross(off));
        }
        // Paint starting or stopping inside this step: position and speed, interpolated.
        let at = |tc: f64| {
            let f = ((tc - t) / dt).clamp(0.0, 1.0);
            (s + f * (s1 - s), v + f * (v1 - v))
        };
        if start.is_none()
            && let Some(c) = cmd_on
            && c + spray.latency <= t1
        {
            start = Some(at(c + spray.latency));
        }
        if stop.is_none()
            && let Some(c) = cmd_off
            && c + close <= t1
        {
            stop = Some(at(c + close));
        }
        (t, s, v) = (t1, s1, v1);
    }
    let (start, stop) = (start.expect("paint started"), stop.expect("paint stopped"));
    (start.0, stop.0, start.1, stop.1)
}

#[test]
fn a_time_stepped_flight_with_valve_delays_paints_from_the_first_point_to_the_last() {
    // Speeds from 0.3 to 1.0 m/s, open/close latencies equal and not, both short-lead policies,
    // leads missing, too short, curved and generous.
    let leads = [None, Some(0.02), Some(0.12), Some(0.3), Some(1.0)];
    let mut flown = 0;
    for k in 0..=14 {
        let speed = 0.3 + 0.05 * k as f64;
        for (latency, close) in [(0.15, 0.15), (0.2, 0.1), (0.1, 0.18)] {
            for policy in [ShortLead::Lengthen, ShortLead::Slow] {
                let paths: Vec<Path> = leads
                    .iter()
                    .enumerate()
                    .map(|(i, l)| {
                        wavy(
                            &format!("p{i}"),
                            Color::BLACK,
                            Cap::Thin,
                            1.0,
                            2.0 + i as f64,
                            3.0,
                            *l,
                        )
                    })
                    .collect();
                let params = Params {
                    speed,
                    latency,
                    close_latency: Some(close),
                    short_lead: policy,
                    ..Params::default()
                };
                let (plan, _, _) = spray::plan(document(paths), &params).unwrap();
                for p in &plan.paths {
                    let what = format!("{policy:?} {speed:.2} m/s {latency}/{close} s {}", p.id);
                    let (s0, s1, v0, v1) = fly_valve(p, params.accel, 1e-4);
                    let line = spray::flown_line(p);
                    let (a, b) = (point_at(&line, s0), point_at(&line, s1));
                    assert!(
                        dist(a, p.start()) < 0.01,
                        "{what}: paint starts {:.4} m from the first point",
                        dist(a, p.start())
                    );
                    assert!(
                        dist(b, p.end()) < 0.01,
                        "{what}: paint stops {:.4} m from the last point",
                        dist(b, p.end())
                    );
                    // Already at painting speed when paint lands, still at it when it stops.
                    let v = p.speed.unwrap();
                    assert!(
                        (v0 - v).abs() < 1e-3 && (v1 - v).abs() < 1e-3,
                        "{what}: {v0} {v1} vs {v}"
                    );
                    flown += 1;
                }
            }
        }
    }
    assert_eq!(flown, 15 * 3 * 2 * leads.len());
}

#[test]
fn a_path_with_a_tight_curve_is_slowed_to_what_fly_follows() {
    // A straight line keeps --speed; circles of 0.2 and 0.45 m radius are painted at
    // sqrt(0.7 r) (0.374 and 0.561 m/s: fly follows up to 0.7 m/s² across the path within a
    // centimetre), rounded down to the mm/s; one warning counts them and names the tightest.
    let circle = |id: &str, r: f64| {
        let pts: Vec<Point> = (0..=90)
            .map(|i| {
                let a = i as f64 / 90.0 * std::f64::consts::TAU;
                [3.0 + r * a.cos(), 2.0 + r * a.sin()]
            })
            .collect();
        Path::new(id, Role::Stroke, Color::BLACK, Cap::Thin, 0.04, pts)
    };
    let line = Path::new(
        "line",
        Role::Stroke,
        Color::BLACK,
        Cap::Thin,
        0.04,
        vec![[1.0, 3.0], [4.0, 3.0]],
    );
    let input = doc::write_string(&document(vec![line, circle("tight", 0.2), circle("wide", 0.45)]));
    let out = common::run(EXE, &[], input.as_bytes());
    assert!(out.status.success(), "{}", common::stderr(&out));
    let plan = doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap();
    let speed = |id: &str| plan.paths.iter().find(|p| p.id == id).unwrap().speed.unwrap();
    assert_eq!(speed("line"), 0.6);
    for (id, r) in [("tight", 0.2), ("wide", 0.45)] {
        let want = (0.7_f64 * r).sqrt();
        // The polygon's curvature as fly sees it is within 5% of the circle's.
        assert!(
            speed(id) <= want * 1.03 && speed(id) >= want * 0.95,
            "{id}: {}",
            speed(id)
        );
        assert_eq!(
            (speed(id) * 1000.0).round() / 1000.0,
            speed(id),
            "{id}: whole mm/s"
        );
    }
    let err = common::stderr(&out);
    assert!(
        err.contains("2 path(s): curves too tight for the speed")
            && err.contains("(r 0.2")
            && err.contains("tight, wide"),
        "{err}"
    );
    // A higher limit leaves the wide circle alone; the flag is checked.
    let out = common::run(EXE, &["--max-lateral-accel", "1.0"], input.as_bytes());
    let plan = doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap();
    assert_eq!(
        plan.paths.iter().find(|p| p.id == "wide").unwrap().speed,
        Some(0.6)
    );
    common::refuses(
        "plan-spray",
        EXE,
        &["--max-lateral-accel", "0"],
        input.as_bytes(),
        2,
        "--max-lateral-accel",
    );
}

#[test]
fn the_time_stepped_check_sees_an_uncompensated_valve() {
    // Guards the check above: with the commands sent at the ends themselves (no latency
    // compensation), paint lands speed * latency late, over a centimetre at 0.3 m/s and up.
    for speed in [0.3, 0.6, 1.0] {
        let params = Params {
            speed,
            max_lateral_accel: 1000.0,
            ..Params::default()
        };
        let path = wavy("p", Color::BLACK, Cap::Thin, 1.0, 2.0, 3.0, Some(1.0));
        let (mut plan, _, _) = spray::plan(document(vec![path]), &params).unwrap();
        let p = &mut plan.paths[0];
        let lin = polyline_length(p.lead_in.as_ref().unwrap());
        let spray = p.spray.as_mut().unwrap();
        (spray.on, spray.off) = (lin, lin + polyline_length(&p.points));
        let (s0, s1, _, _) = fly_valve(p, params.accel, 1e-4);
        let late = s0 - lin;
        assert!(
            (late - speed * 0.15).abs() < 1e-3 && late > 0.01,
            "{speed}: {late}"
        );
        assert!(s1 - (lin + polyline_length(&p.points)) > 0.01);
    }
}
