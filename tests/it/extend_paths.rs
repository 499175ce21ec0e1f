//! End-to-end tests of `extend-paths`: lead geometry along robust tangents, the flyable area,
//! idempotence, closed paths, bad input, and the corpus.

use crate::common;

use muralist::doc::{self, Cap, Color, Document, Path, Point, Role, Wall};
use muralist::geom::{direction, dist, polyline_length};
use proptest::prelude::*;

const EXE: &str = env!("CARGO_BIN_EXE_extend-paths");

fn stroke(id: &str, points: Vec<Point>) -> Path {
    Path::new(id, Role::Stroke, Color::BLACK, Cap::Thin, 0.02, points)
}

fn wall(width: f64, height: f64, origin: f64) -> Option<Wall> {
    Some(Wall {
        width: Some(width),
        height: Some(height),
        origin_height: origin,
        ..Wall::default()
    })
}

fn extend(d: &Document, args: &[&str]) -> (Document, String) {
    let out = common::run(EXE, args, doc::write_string(d).as_bytes());
    let err = common::stderr(&out);
    assert!(out.status.success(), "{args:?}: {err}");
    (
        doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap(),
        err,
    )
}

/// A dense, slightly noisy arc as svg2paths would write it: radius 2 m, from angle -0.3 to 0.3.
fn dense_arc() -> Vec<Point> {
    (0..=600)
        .map(|i| {
            let a = -0.3 + 0.6 * i as f64 / 600.0;
            let wiggle = if i % 2 == 0 { 0.0003 } else { -0.0003 };
            [
                5.0 + (2.0 + wiggle) * a.sin(),
                3.0 - (2.0 + wiggle) * a.cos() + 2.0,
            ]
        })
        .collect()
}

#[test]
fn leads_follow_the_end_tangents_of_a_dense_noisy_polyline() {
    let d = Document {
        paths: vec![stroke("p0", dense_arc())],
        wall: wall(20.0, 10.0, 0.5),
        ..Document::default()
    };
    let (out, err) = extend(&d, &[]);
    let p = &out.paths[0];
    let li = p.lead_in.as_ref().unwrap();
    let lo = p.lead_out.as_ref().unwrap();
    // Written coordinates are rounded to 0.1 mm: each end moves by at most 0.07 mm.
    let tol = 2.0 * muralist::doc::ROUND_TO;
    assert!((polyline_length(li) - 0.3).abs() < tol && (polyline_length(lo) - 0.3).abs() < tol);
    assert_eq!(li.last(), Some(&p.start()));
    assert_eq!(lo.first(), Some(&p.end()));
    // The true tangent at angle a is (cos a, sin a); allow 1 degree.
    let want_in = [(-0.3f64).cos(), (-0.3f64).sin()];
    let got_in = direction(li[0], li[1]).unwrap();
    let want_out = [0.3f64.cos(), 0.3f64.sin()];
    let got_out = direction(lo[0], lo[1]).unwrap();
    for (g, w) in [(got_in, want_in), (got_out, want_out)] {
        let angle = (g[0] * w[1] - g[1] * w[0]).atan2(g[0] * w[0] + g[1] * w[1]).abs();
        assert!(angle < 1f64.to_radians(), "{g:?} vs {w:?}");
    }
    assert!(!err.contains("warning"), "{err}");
}

#[test]
fn running_twice_changes_nothing_but_the_history() {
    let d = Document {
        paths: vec![
            stroke("p0", dense_arc()),
            stroke("p1", vec![[1.0, 1.0], [2.0, 3.0]]),
        ],
        wall: wall(20.0, 10.0, 0.5),
        ..Document::default()
    };
    // The first run also rounds the input's coordinates to 0.1 mm, which turns the tangent of a
    // millimetre-dense polyline by up to ~0.2 degrees (a lead's far end moves by a millimetre or
    // two); from then on a run changes nothing.
    let (once, _) = extend(&d, &["--length", "0.5"]);
    let (twice, _) = extend(&once, &["--length", "0.5"]);
    let (thrice, _) = extend(&twice, &["--length", "0.5"]);
    assert_eq!(twice.paths, thrice.paths);
    for (a, b) in once.paths.iter().zip(&twice.paths) {
        let (la, lb) = (a.lead_in.as_ref().unwrap(), b.lead_in.as_ref().unwrap());
        assert!(
            la.iter().zip(lb).all(|(p, q)| dist(*p, *q) <= 0.005),
            "{la:?} {lb:?}"
        );
    }
    assert_eq!(thrice.history.len(), 3);
    let (none, _) = extend(&twice, &["--length", "0"]);
    assert!(
        none.paths
            .iter()
            .all(|p| p.lead_in.is_none() && p.lead_out.is_none())
    );
}

#[test]
fn speed_and_acceleration_set_the_length() {
    let d = Document {
        paths: vec![stroke("p0", vec![[1.0, 2.0], [3.0, 2.0]])],
        wall: wall(20.0, 10.0, 0.0),
        ..Document::default()
    };
    let (out, _) = extend(&d, &["--speed", "1.2", "--accel", "2"]);
    let l = polyline_length(out.paths[0].lead_in.as_ref().unwrap());
    assert!((l - 1.2 * 1.2 / 4.0).abs() < 1e-9, "{l}");
    let bad = common::run(EXE, &["--speed", "1.2"], doc::write_string(&d).as_bytes());
    assert_eq!(bad.status.code(), Some(2));
    let bad = common::run(
        EXE,
        &["--speed", "1", "--accel", "0"],
        doc::write_string(&d).as_bytes(),
    );
    assert_eq!(bad.status.code(), Some(2), "{}", common::stderr(&bad));
}

#[test]
fn leads_stay_in_the_flyable_area_and_warnings_name_the_path() {
    // Wall 4 m wide, 3 m tall, origin 0.2 m above ground, minimum height 0.5 m: y >= 0.3.
    let paths = vec![
        stroke("low", vec![[1.0, 0.4], [2.0, 0.9]]),
        stroke("left", vec![[0.1, 1.5], [1.0, 1.5]]),
        stroke("top", vec![[3.0, 1.0], [3.0, 2.7]]),
        stroke("free", vec![[1.5, 1.5], [2.5, 1.6]]),
    ];
    let d = Document {
        paths,
        wall: wall(4.0, 3.0, 0.2),
        ..Document::default()
    };
    let (out, err) = extend(&d, &[]);
    for p in &out.paths {
        for q in p.lead_in.iter().chain(p.lead_out.iter()).flatten() {
            assert!(
                q[0] >= -1e-9 && q[0] <= 4.0 + 1e-9 && q[1] >= 0.3 - 1e-9 && q[1] <= 2.8 + 1e-9,
                "{} {q:?}",
                p.id
            );
        }
    }
    for id in ["low", "left", "top"] {
        assert!(err.contains(&format!("warning: {id}: lead_")), "{id}: {err}");
    }
    assert!(!err.contains("warning: free"), "{err}");
    assert!(
        err.contains("4 path(s) given 0.300 m leads (3 path(s) adjusted)"),
        "{err}"
    );
    // The low path's lead-in bends along the minimum height and keeps its length.
    let low = out.paths[0].lead_in.as_ref().unwrap();
    assert!((polyline_length(low) - 0.3).abs() < 2.0 * muralist::doc::ROUND_TO);
    assert!((low[0][1] - 0.3).abs() < 1e-9);
}

#[test]
fn without_a_wall_block_leads_are_unlimited_and_one_warning_says_so() {
    // Far below any sensible ground: nothing is known about the wall, so nothing is shortened.
    let d = Document {
        paths: vec![stroke("deep", vec![[0.0, -5.0], [0.0, -6.0]])],
        ..Document::default()
    };
    let (out, err) = extend(&d, &[]);
    let lead_out = out.paths[0].lead_out.as_ref().unwrap();
    assert!((polyline_length(lead_out) - 0.3).abs() < 1e-9, "{lead_out:?}");
    assert_eq!(err.matches("warning:").count(), 1, "{err}");
    assert!(err.contains("warning: wall: no wall block"), "{err}");
    // The wall warning is not a path whose lead was adjusted.
    assert!(err.contains("(0 path(s) adjusted)"), "{err}");
}

#[test]
fn closed_paths_get_leads_at_the_seam() {
    let ring: Vec<Point> = (0..=72)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 72.0;
            [3.0 + a.cos(), 3.0 + a.sin()]
        })
        .collect();
    let mut p = stroke("c", ring);
    p.closed = true;
    let d = Document {
        paths: vec![p],
        wall: wall(10.0, 10.0, 0.5),
        ..Document::default()
    };
    let (out, _) = extend(&d, &[]);
    let p = &out.paths[0];
    let (li, lo) = (p.lead_in.as_ref().unwrap(), p.lead_out.as_ref().unwrap());
    // Seam at (4, 3), tangent straight up: lead-in from below, lead-out continues upward (within
    // the 2.5 degrees by which a 72-gon's first side differs from the circle's tangent).
    assert!((li[0][0] - 4.0).abs() < 0.02 && li[0][1] < 2.75, "{li:?}");
    assert!((lo[1][0] - 4.0).abs() < 0.02 && lo[1][1] > 3.25, "{lo:?}");
}

#[test]
fn bad_input_is_named_and_exits_2() {
    let zero = Document {
        paths: vec![stroke("z", vec![[1.0, 1.0], [1.0, 1.0]])],
        ..Document::default()
    };
    let zero = doc::write_string(&zero);
    let cases: &[(&str, &[&str], &str)] = &[
        ("", &[], "empty input"),
        ("[]", &[], "not a muralist path document"),
        (
            r#"{"format":"muralist/paths","version":2,"units":"m"}"#,
            &[],
            "version",
        ),
        (&zero, &[], "zero length"),
        (
            r#"{"format":"muralist/paths","version":1,"units":"m"}"#,
            &["--length=-1"],
            "--length",
        ),
        (
            r#"{"format":"muralist/paths","version":1,"units":"m"}"#,
            &["--window", "0"],
            "--window",
        ),
    ];
    for (input, args, needle) in cases {
        let out = common::run(EXE, args, input.as_bytes());
        let err = common::stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{input} {args:?}: {err}");
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

#[test]
fn corpus_icons_get_valid_leads() {
    let Some(corpus) = common::corpus() else { return };
    let svg2paths = env!("CARGO_BIN_EXE_svg2paths");
    let infill = env!("CARGO_BIN_EXE_infill");
    for name in ["github", "rust"] {
        let Some(icon) = common::corpus_file(&corpus, &format!("simple-icons/icons/{name}.svg")) else {
            return;
        };
        let args = [
            "--width",
            "4",
            "--wall",
            "6,6",
            "--origin-height",
            "1",
            icon.to_str().unwrap(),
        ];
        let conv = common::run(svg2paths, &args, b"");
        assert!(conv.status.success(), "{}", common::stderr(&conv));
        let filled = common::run(infill, &["--outline"], &conv.stdout);
        assert!(filled.status.success(), "{}", common::stderr(&filled));
        let out = common::run_doc(EXE, &[], &filled.stdout);
        assert!(!out.paths.is_empty());
        assert!(
            out.paths
                .iter()
                .all(|p| p.lead_in.is_some() && p.lead_out.is_some())
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// On random polylines inside a wall, leads never leave the flyable area, end at the path,
    /// are at most the asked length, and the result validates.
    #[test]
    fn leads_never_leave_the_area(
        pts in prop::collection::vec((0.0f64..4.0, 0.0f64..3.0), 2..8),
        origin in 0.0f64..1.0,
        length in 0.0f64..1.5,
    ) {
        let points: Vec<Point> = pts.into_iter().map(|(x, y)| [x, y]).collect();
        prop_assume!(polyline_length(&points) > 1e-3);
        let d = Document { paths: vec![stroke("p", points)], wall: wall(4.0, 3.0 + origin, origin), ..Document::default() };
        let opts = muralist::plan::extend::Options::with_length(length);
        let (out, _) = muralist::plan::extend::run(d, &opts, &mut muralist::report::Quiet).unwrap();
        prop_assert!(doc::validate(&out).is_ok());
        let p = &out.paths[0];
        for lead in p.lead_in.iter().chain(p.lead_out.iter()) {
            prop_assert!(polyline_length(lead) <= length + 1e-9);
            for q in lead {
                prop_assert!(q[0] >= -1e-9 && q[0] <= 4.0 + 1e-9 && q[1] >= 0.5 - origin - 1e-9 && q[1] <= 3.0 + 1e-9);
            }
        }
    }
}
