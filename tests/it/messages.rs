//! Messages say what is wrong with the input the user gave (issue 11's named cases), and the
//! numbers a crew reads are readable.

use crate::common::{run, stderr};

const ONE: &[u8] = br##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"p","role":"stroke","color":"#000000","cap":"thin","width":0.02,"points":[[1,1],[2,1]]}]}"##;

#[test]
fn a_far_home_is_named_as_the_take_off_point_not_as_a_path_to_split() {
    let out = run(env!("CARGO_BIN_EXE_plan-spray"), &["--home", "5e4"], ONE);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("plan-spray: error: --home 50000: the take-off point"),
        "{err}"
    );
    assert!(
        err.contains("from the nearest path (p)") && !err.contains("split it"),
        "{err}"
    );
    // There and back, 2 x 49,999.3 m at the default --travel-speed of 1 m/s: 27.8 h.
    assert!(err.contains("27 h 48 min"), "hours and minutes: {err}");
    let out = run(env!("CARGO_BIN_EXE_plan-spray"), &["--home", "1e9"], ONE);
    assert!(
        stderr(&out).contains("1e9 is more than 100 km: check the unit"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn a_path_no_flight_can_hold_names_the_speed_and_times_that_make_it_so() {
    // 1 m at a nanometre a second: the fault is the speed, and the message shows it.
    let out = run(env!("CARGO_BIN_EXE_plan-spray"), &["--speed", "1e-9"], ONE);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("plan-spray: error: <stdin>: paths[0]: path p cannot be split"),
        "{err}"
    );
    assert!(err.contains("battery flight of 8.5 min"), "{err}");
    // fly's pass: the 1 m, its 5 cm run-up margin, 2 cm to the brake point and the 8 cm left of
    // the shortest lead-out, all at 1e-9 m/s: 1.15e9 s.
    assert!(
        err.contains("its 1.000 m at 0.000000001 m/s take 319444 h"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn a_duplicate_key_and_a_three_number_point_are_named_as_such() {
    let exe = env!("CARGO_BIN_EXE_sort-paths");
    let dup = br#"{"format":"muralist/paths","version":1,"units":"m","version":1}"#;
    let out = run(exe, &[], dup);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("duplicate key `version`"),
        "{}",
        stderr(&out)
    );
    let text = String::from_utf8(ONE.to_vec())
        .unwrap()
        .replace("[2,1]", "[2,1,0]");
    let out = run(exe, &[], text.as_bytes());
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("paths[0].points[1]: point 1 has 3 numbers: a point is [x, y]"),
        "{err}"
    );
    assert!(!err.contains("trailing characters"), "{err}");
}

#[test]
fn written_coordinates_are_rounded_to_a_tenth_of_a_millimetre_without_minus_zero() {
    let doc = br##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"p","role":"stroke","color":"#000000","cap":"thin","width":0.02,"points":[[-0.0000001,1.23456789],[2.00004999,1]]}]}"##;
    let out = run(env!("CARGO_BIN_EXE_split-corners"), &[], doc);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["paths"][0]["points"],
        serde_json::json!([[0.0, 1.2346], [2.0, 1.0]])
    );
    assert!(!String::from_utf8_lossy(&out.stdout).contains("-0.0"));
}

#[test]
fn svg2paths_prints_a_one_line_summary() {
    let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" width="3000mm" height="1000mm" viewBox="0 0 300 100"><rect width="300" height="100" fill="red"/><path d="M0 0 L300 100" stroke="blue"/></svg>"#;
    let out = run(env!("CARGO_BIN_EXE_svg2paths"), &["--real-size", "-"], svg);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let err = stderr(&out);
    let last = err.lines().last().unwrap();
    assert_eq!(
        last,
        "svg2paths: 1 stroke path(s) and 1 filled region(s) in 2 colour(s), 3.00 x 1.00 m from (0.00, 0.00) to (3.00, 1.00)"
    );
    assert_eq!(
        err.lines().filter(|l| !l.contains(": warning: ")).count(),
        1,
        "one line: {err}"
    );
    // The same art at --width 1200cm is four times larger.
    let out = run(env!("CARGO_BIN_EXE_svg2paths"), &["--width", "1200cm", "-"], svg);
    assert!(stderr(&out).contains("12.00 x 4.00 m"), "{}", stderr(&out));
    // An SVG without a physical size cannot give a real size.
    let out = run(
        env!("CARGO_BIN_EXE_svg2paths"),
        &["--real-size", "-"],
        br#"<svg xmlns="http://www.w3.org/2000/svg" width="800" height="600"/>"#,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("'800' has no physical unit"),
        "{}",
        stderr(&out)
    );
}
