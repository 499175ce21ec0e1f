//! `inspect` end to end: a real plan (extend-paths | plan-spray) reported as text and JSON, a
//! `jq` subset's stale flights shown, a traced document's next step.

use crate::common;

use common::{run, stderr};
use muralist::doc::{self, Color, FillRule, Region};
use serde_json::Value;

const EXE: &str = env!("CARGO_BIN_EXE_inspect");

fn json(stdin: &[u8], args: &[&str]) -> (Value, String) {
    let mut a = vec!["--json"];
    a.extend_from_slice(args);
    let out = run(EXE, &a, stdin);
    assert!(out.status.success(), "{}", stderr(&out));
    (
        serde_json::from_slice(&out.stdout).expect("JSON on stdout"),
        stderr(&out),
    )
}

#[test]
fn a_plan_is_reported_with_its_flights_colours_and_extent() {
    let plan = crate::select::plan();
    let text = doc::write_string(&plan);
    let (v, err) = json(text.as_bytes(), &[]);
    assert!(err.is_empty(), "nothing wrong, nothing on stderr: {err}");
    assert_eq!(
        (v["format"].as_str(), v["version"].as_u64()),
        (Some("muralist/inspect"), Some(1))
    );
    assert_eq!(v["stage"]["name"], "planned");
    assert_eq!(v["stage"]["next"], "fly");
    assert_eq!(v["counts"]["paths"], 12);
    assert_eq!(v["stage"]["with_spray"], 12);
    assert_eq!(v["history"], serde_json::json!(["extend-paths", "plan-spray"]));
    // The flights table is the document's flights, numbered from 1.
    let flights = v["flights"].as_array().unwrap();
    assert_eq!(flights.len(), plan.flights.len());
    for (k, (row, f)) in flights.iter().zip(&plan.flights).enumerate() {
        assert_eq!(row["number"], k + 1);
        assert_eq!(row["paths"], serde_json::json!(f.paths));
        assert_eq!(row["paint_g"].as_f64(), Some(f.paint_g));
        assert_eq!(row["first"], plan.paths[f.paths[0]].id);
        assert_eq!(row["cap"], "thin");
    }
    // Per colour: 6 paths of 3 m each, the paint of its three flights.
    let colors = v["colors"].as_array().unwrap();
    assert_eq!(colors.len(), 2);
    let red_paint: f64 = plan.flights[..3].iter().map(|f| f.paint_g).sum();
    assert_eq!(colors[0]["color"], "#d03020");
    assert_eq!(colors[0]["paths"], 6);
    assert!((colors[0]["painted_m"].as_f64().unwrap() - 18.0).abs() < 1e-9);
    assert!((colors[0]["paint_g"].as_f64().unwrap() - red_paint).abs() < 1e-9);
    // The strokes span x 2..5, y 1..6.5 on an 8 x 8 m wall.
    assert_eq!(v["extent"]["paint"], serde_json::json!([2.0, 1.0, 5.0, 6.5]));
    assert_eq!(v["extent"]["wall"], serde_json::json!([0.0, 0.0, 8.0, 8.0]));
    assert_eq!(v["extent"]["margins"]["right"], 3.0);
    assert_eq!(v["extent"]["margins"]["top"], 1.5);
    assert_eq!(v["findings"], serde_json::json!([]));

    // The text report says the same for a person.
    let out = run(EXE, &[], text.as_bytes());
    let t = String::from_utf8(out.stdout).unwrap();
    assert!(t.starts_with("<stdin>: planned (next: fly)\n"), "{t}");
    assert!(
        t.contains("12 paths: 12 strokes, 0 fills, 0 erase patches"),
        "{t}"
    );
    for k in 1..=plan.flights.len() {
        let f = &plan.flights[k - 1];
        let row = format!("{k:>6} {:>11}", format!("{}..{}", f.paths[0], f.paths[1]));
        assert!(t.contains(&row), "flight {k} row `{row}` in\n{t}");
    }
}

#[test]
fn stale_flights_are_shown_not_refused_and_bad_heights_are_findings() {
    let plan = crate::select::plan();
    let mut v: Value = serde_json::from_str(&doc::write_string(&plan)).unwrap();
    let paths = v["paths"].as_array().unwrap()[0..5].to_vec();
    v["paths"] = Value::Array(paths);
    let (r, err) = json(v.to_string().as_bytes(), &["--min-height", "150cm"]);
    assert_eq!(r["stage"]["stale_flights"]["count"], 6);
    assert_eq!(r["stage"]["stale_flights"]["at"], "flights[2].paths");
    assert_eq!(r["flights"], serde_json::json!([]));
    assert!(
        err.contains("inspect: warning: <stdin>: 6 stale flight(s) dropped"),
        "{err}"
    );
    // Leads from y = 1 m reach down to it; 1.5 m is above the two lowest paths.
    assert_eq!(r["extent"]["min_height"], 1.5);
    assert_eq!(r["extent"]["paths_below_min_height"], 1);
    assert!(
        err.contains("1 path(s) fly below the minimum height of 1.50 m"),
        "{err}"
    );
}

#[test]
fn sums_of_nothing_and_a_ground_level_wall_have_no_negative_zero() {
    // One path without leads or speed on a wall whose origin is on the ground: the lead and
    // painting totals are sums of nothing and the wall's bottom is -origin_height, all -0 in Rust.
    let mut d = doc::Document {
        wall: Some(doc::Wall {
            width: Some(4.0),
            height: Some(4.0),
            ..Default::default()
        }),
        ..Default::default()
    };
    d.paths.push(doc::Path::new(
        "a",
        doc::Role::Stroke,
        Color::BLACK,
        doc::Cap::Thin,
        0.04,
        vec![[0.2, 1.8], [1.8, 1.8]],
    ));
    let text = doc::write_string(&d);
    let out = run(EXE, &["--json"], text.as_bytes());
    assert!(out.status.success(), "{}", stderr(&out));
    let json = String::from_utf8(out.stdout).unwrap();
    assert!(!json.contains("-0.0"), "{json}");
    let v: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["totals"]["lead_m"].as_f64(), Some(0.0));
    assert_eq!(v["extent"]["wall"], serde_json::json!([0.0, 0.0, 4.0, 4.0]));
    // An empty document: every total a sum of nothing.
    let empty = run(
        EXE,
        &["--json"],
        doc::write_string(&doc::Document::default()).as_bytes(),
    );
    let json = String::from_utf8(empty.stdout).unwrap();
    assert!(
        !json.contains("-0.0") && json.contains("\"painted_m\": 0.0"),
        "{json}"
    );
}

#[test]
fn a_traced_document_says_infill_comes_next() {
    let mut d = doc::Document::default();
    d.regions.push(Region::new(
        "r0",
        Color([0, 90, 0]),
        FillRule::Evenodd,
        vec![vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]],
    ));
    let (v, _) = json(doc::write_string(&d).as_bytes(), &[]);
    assert_eq!(
        (v["stage"]["name"].as_str(), v["stage"]["next"].as_str()),
        (Some("traced"), Some("infill"))
    );
    assert_eq!(v["colors"][0]["regions"], 1);
    assert_eq!(v["extent"]["wall"], Value::Null);
}
