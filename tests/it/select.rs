//! `select` and stale flights end to end: a real plan (extend-paths | plan-spray) cut by flight,
//! by range and by colour, re-planned; and what every tool does with flights a `jq` subset left
//! stale.

use crate::common;

use common::{run, run_doc, stderr};
use muralist::doc::{self, Cap, Color, Document, Path, Role, Wall};
use serde_json::Value;

const SELECT: &str = env!("CARGO_BIN_EXE_select");
const EXTEND: &str = env!("CARGO_BIN_EXE_extend-paths");
const SPRAY: &str = env!("CARGO_BIN_EXE_plan-spray");
const PREVIEW: &str = env!("CARGO_BIN_EXE_preview");
const SORT: &str = env!("CARGO_BIN_EXE_sort-paths");

const RED: Color = Color([0xd0, 0x30, 0x20]);
const BLUE: Color = Color([0x20, 0x40, 0xa0]);

/// Twelve 3 m strokes, six red then six blue, planned with 12 g cans (two 5 g paths a can): six
/// flights of two paths, three red then three blue.
pub(crate) fn plan() -> Document {
    let mut d = Document {
        wall: Some(Wall {
            width: Some(8.0),
            height: Some(8.0),
            ..Wall::default()
        }),
        ..Document::default()
    };
    for i in 0..12 {
        let c = if i < 6 { RED } else { BLUE };
        let y = 1.0 + 0.5 * i as f64;
        d.paths.push(Path::new(
            format!("p{i}"),
            Role::Stroke,
            c,
            Cap::Thin,
            0.04,
            vec![[2.0, y], [5.0, y]],
        ));
    }
    let extended = run(EXTEND, &[], doc::write_string(&d).as_bytes());
    assert!(extended.status.success(), "{}", stderr(&extended));
    let planned = run_doc(SPRAY, &["--can-grams", "12"], &extended.stdout);
    assert_eq!(planned.flights.len(), 6, "{:?}", planned.flights);
    planned
}

fn ids(d: &Document, range: std::ops::Range<usize>) -> Vec<String> {
    d.paths[range].iter().map(|p| p.id.clone()).collect()
}

fn text(d: &Document) -> Vec<u8> {
    doc::write_string(d).into_bytes()
}

#[test]
fn one_flight_is_selected_whole_and_keeps_its_figures() {
    let plan = plan();
    let out = run(SELECT, &["--flight", "2"], &text(&plan));
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("select: kept 2 of 12 paths; 1 of 6 flights kept whole"),
        "{}",
        stderr(&out)
    );
    let got = doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap();
    let f = &plan.flights[1];
    let [a, b] = f.paths;
    assert_eq!(ids(&got, 0..got.paths.len()), ids(&plan, a..b));
    assert_eq!(got.flights.len(), 1);
    assert_eq!(got.flights[0].paths, [0, b - a]);
    assert_eq!(
        (got.flights[0].paint_g, got.flights[0].time_s, got.flights[0].can),
        (f.paint_g, f.time_s, f.can)
    );
    // The paths are exactly as planned (speed, spray, leads), and select is in the history.
    assert_eq!(got.paths[0], plan.paths[a]);
    assert_eq!(got.history.last().unwrap().tool, "select");
}

#[test]
fn a_colour_keeps_its_flights_and_a_cut_is_replanned() {
    let plan = plan();
    let blue = run_doc(SELECT, &["--color", "#2040A0"], &text(&plan));
    assert_eq!(blue.paths.len(), 6);
    assert!(blue.paths.iter().all(|p| p.color == BLUE));
    let want: Vec<f64> = plan.flights[3..].iter().map(|f| f.paint_g).collect();
    let got: Vec<f64> = blue.flights.iter().map(|f| f.paint_g).collect();
    assert_eq!(got, want);
    assert_eq!(blue.flights[0].paths, [0, 2]);

    // Paths 3..9 cut flights 2 and 5: the flights go, with a warning, and plan-spray plans the
    // selection again: its flights cover exactly those six paths.
    let out = run(SELECT, &["--paths", "3..9"], &text(&plan));
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains(
            "select: warning: flights[1]: the selection cuts flight 2 (paths 2..4: 1 of its 2 paths)"
        ),
        "{err}"
    );
    let cut = doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap();
    assert!(cut.flights.is_empty());
    assert_eq!(ids(&cut, 0..6), ids(&plan, 3..9));
    let replanned = run_doc(SPRAY, &["--can-grams", "12"], &out.stdout);
    let covered: Vec<[usize; 2]> = replanned.flights.iter().map(|f| f.paths).collect();
    assert_eq!(
        covered,
        [[0, 2], [2, 3], [3, 5], [5, 6]],
        "red 3,4 | red 5 | blue 6,7 | blue 8"
    );
}

#[test]
fn bad_selections_exit_2_naming_the_value() {
    let plan = text(&plan());
    for (args, want) in [
        (&["--flight", "0"][..], "flights are numbered from 1"),
        (
            &["--flight", "7"][..],
            "--flight 7: the document has 6 flights (1 to 6)",
        ),
        (
            &["--paths", "10..20"][..],
            "--paths 10..20: the document has 12 paths (0..12)",
        ),
        (&["--ids", "q1"][..], "--ids q1: no path or region has this id"),
        (&["--role", "line"][..], "'line' is not a role"),
    ] {
        let out = run(SELECT, args, &plan);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).starts_with("select: error: "), "{}", stderr(&out));
        assert!(stderr(&out).contains(want), "{args:?}: {}", stderr(&out));
        assert!(out.stdout.is_empty());
    }
}

/// `jq '.paths |= .[from:to]'`, done on the JSON as jq does it.
fn jq_slice(d: &Document, from: usize, to: usize) -> Vec<u8> {
    let mut v: Value = serde_json::from_str(&doc::write_string(d)).unwrap();
    let paths = v["paths"].as_array().unwrap()[from..to].to_vec();
    v["paths"] = Value::Array(paths);
    serde_json::to_vec(&v).unwrap()
}

#[test]
fn stale_flights_from_a_jq_subset_are_dropped_with_a_warning_not_refused() {
    let plan = plan();
    let sliced = jq_slice(&plan, 2, 5);
    // The strict reader (a tool that flies) refuses it, naming the flight that no longer fits.
    let e = doc::read_str(std::str::from_utf8(&sliced).unwrap()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "flights[1].paths: [2, 4) is not a non-empty range within the 3 paths"
    );
    // plan-spray plans it afresh; the warning says why the old flights went.
    let out = run(SPRAY, &["--can-grams", "12"], &sliced);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("plan-spray: warning: <stdin>: flights[1].paths: [2, 4) is not")
            && err.contains("the 6 flight(s) were planned for other paths"),
        "{err}"
    );
    let replanned = doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap();
    assert_eq!(
        replanned.flights.iter().map(|f| f.paths).collect::<Vec<_>>(),
        [[0, 2], [2, 3]]
    );
    // preview and sort-paths draw / sort it too, with the same warning.
    for (exe, args) in [(PREVIEW, &[][..]), (SORT, &[][..])] {
        let out = run(exe, args, &sliced);
        assert!(out.status.success(), "{exe}: {}", stderr(&out));
        assert!(
            stderr(&out).contains("were planned for other paths"),
            "{exe}: {}",
            stderr(&out)
        );
    }
    // A subset made with select keeps its flights and no warning is printed downstream.
    let out = run(SELECT, &["--flight", "3..=4"], &text(&plan));
    let again = run(PREVIEW, &[], &out.stdout);
    assert!(again.status.success());
    assert!(!stderr(&again).contains("warning"), "{}", stderr(&again));
}
