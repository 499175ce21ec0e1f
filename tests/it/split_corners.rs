//! End-to-end tests of the `split-corners` binary: real svg2paths output and documents built here.

use crate::common;

use common::{root, run, run_doc, stderr, temp_file};
use muralist::doc::{self, Cap, Color, Document, Path, Role};
use muralist::geom::dist;

const BIN: &str = env!("CARGO_BIN_EXE_split-corners");
const SVG2PATHS: &str = env!("CARGO_BIN_EXE_svg2paths");

fn stroke(id: &str, points: Vec<[f64; 2]>) -> Path {
    Path::new(id, Role::Stroke, Color::BLACK, Cap::Thin, 0.02, points)
}

fn json(paths: Vec<Path>) -> Vec<u8> {
    let d = Document {
        paths,
        ..Document::default()
    };
    doc::write_string(&d).into_bytes()
}

/// The paths whose points all lie in the box `[x0, y0, x1, y1]` (metres).
fn inside(d: &Document, b: [f64; 4]) -> Vec<&Path> {
    d.paths
        .iter()
        .filter(|p| {
            p.points
                .iter()
                .all(|q| q[0] >= b[0] && q[0] <= b[2] && q[1] >= b[1] && q[1] <= b[3])
        })
        .collect()
}

/// svg2paths on the fixture (1 unit = 1 cm; the 300-unit canvas is 3 m high, y flipped), then
/// split-corners.
fn shapes() -> (Document, Document, String) {
    let svg = root().join("tests/fixtures/corners/shapes.svg");
    let svg = svg.display().to_string();
    let before = run_doc(SVG2PATHS, &["--scale", "0.01", &svg], b"");
    let out = run(BIN, &[], doc::write_string(&before).as_bytes());
    assert!(out.status.success(), "{}", stderr(&out));
    let after = doc::read_str(&String::from_utf8(out.stdout.clone()).unwrap()).unwrap();
    (before, after, stderr(&out))
}

#[test]
fn svg_shapes_split_and_join_as_the_drone_needs() {
    let (before, d, err) = shapes();
    // square: x 0.1..1.1, y 1.9..2.9 -> four straight open sides of one metre
    let sq = inside(&d, [0.09, 1.89, 1.11, 2.91]);
    assert_eq!(sq.len(), 4, "{:?}", sq.iter().map(|p| &p.id).collect::<Vec<_>>());
    for p in &sq {
        assert!(
            !p.closed && (p.length() - 1.0).abs() < 1e-3,
            "{} {}",
            p.id,
            p.length()
        );
        assert!((dist(p.start(), p.end()) - 1.0).abs() < 1e-3);
    }
    let mut ids: Vec<&str> = sq.iter().map(|p| p.id.as_str()).collect();
    ids.sort();
    let base = &before.paths[0].id;
    assert_eq!(ids, [1, 2, 3, 4].map(|k| format!("{base}.{k}")));
    // circle: one closed path, unchanged
    let c = inside(&d, [1.99, 1.89, 3.01, 2.91]);
    assert_eq!(c.len(), 1);
    assert!(c[0].closed);
    assert!((c[0].length() - std::f64::consts::PI).abs() < 0.01);
    // the S: one open path
    let s = inside(&d, [3.49, 1.89, 4.31, 2.91]);
    assert_eq!(s.len(), 1);
    // the bevelled triangle: three sides, together as long as the outline
    let t = inside(&d, [4.99, 1.89, 6.01, 2.81]);
    assert_eq!(t.len(), 3, "{:?}", t.iter().map(|p| &p.id).collect::<Vec<_>>());
    let perimeter = before
        .paths
        .iter()
        .find(|p| inside_one(p, [4.99, 1.89, 6.01, 2.81]))
        .unwrap()
        .length();
    let sum: f64 = t.iter().map(|p| p.length()).sum();
    assert!((sum - perimeter).abs() < 1e-6, "{sum} vs {perimeter}");
    // two half circles joined into one closed circle that records both ids
    let arcs = inside(&d, [6.99, 1.89, 8.01, 2.91]);
    assert_eq!(arcs.len(), 1);
    assert!(arcs[0].closed);
    assert_eq!(arcs[0].joined.len(), 2);
    // dashes joined (6 cm, kept), the 2 cm crumb dropped, and said so
    let dashes = inside(&d, [0.09, 0.99, 0.17, 1.01]);
    assert_eq!(dashes.len(), 1);
    assert!((dashes[0].length() - 0.06).abs() < 1e-6);
    assert!(inside(&d, [0.49, 0.99, 0.53, 1.01]).is_empty());
    assert!(
        err.contains("dropped 1 stroke path(s) shorter than 0.04 m"),
        "{err}"
    );
    // legs meeting at a right angle stay apart
    assert_eq!(inside(&d, [0.99, 0.49, 2.01, 1.01]).len(), 2);
    assert_eq!(d.history.last().unwrap().tool, "split-corners");
}

fn inside_one(p: &Path, b: [f64; 4]) -> bool {
    p.points
        .iter()
        .all(|q| q[0] >= b[0] && q[0] <= b[2] && q[1] >= b[1] && q[1] <= b[3])
}

#[test]
fn max_turn_decides_what_is_a_corner() {
    // A 30 degree kink: cut by default (22.9 degrees), kept with --max-turn 45.
    let a = 30f64.to_radians();
    let pts = vec![[0.0, 0.0], [1.0, 0.0], [1.0 + a.cos(), a.sin()]];
    let d = run_doc(BIN, &[], &json(vec![stroke("k", pts.clone())]));
    assert_eq!(d.paths.len(), 2);
    let d = run_doc(BIN, &["--max-turn", "45"], &json(vec![stroke("k", pts)]));
    assert_eq!(d.paths.len(), 1);
}

#[test]
fn join_tolerance_and_min_length_flags_are_metres() {
    let a = stroke("a", vec![[0.0, 0.0], [1.0, 0.0]]);
    let b = stroke("b", vec![[1.008, 0.0], [2.0, 0.0]]);
    // 8 mm apart: not joined by default (5 mm), joined with 1 cm.
    assert_eq!(
        run_doc(BIN, &[], &json(vec![a.clone(), b.clone()])).paths.len(),
        2
    );
    let d = run_doc(
        BIN,
        &["--join-tolerance", "0.01"],
        &json(vec![a.clone(), b.clone()]),
    );
    assert_eq!(d.paths.len(), 1);
    assert_eq!(d.paths[0].points.len(), 4);
    // --min-length 1.5 drops both one-metre lines (and warns), keeps nothing
    let out = run(BIN, &["--min-length", "1.5"], &json(vec![a, b]));
    assert!(out.status.success());
    assert!(
        stderr(&out).contains("dropped 2 stroke path(s)"),
        "{}",
        stderr(&out)
    );
    let d = doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    assert!(d.paths.is_empty());
}

#[test]
fn a_file_argument_and_output_file_work_like_pipes() {
    let (dir, input) = temp_file(
        "in.json",
        &json(vec![stroke("a", vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])]),
    );
    let out_path = dir.path().join("out.json");
    let out = run(
        BIN,
        &[input.to_str().unwrap(), "-o", out_path.to_str().unwrap()],
        b"",
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
    let d = doc::read_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(
        d.paths.iter().map(|p| p.id.as_str()).collect::<Vec<_>>(),
        ["a.1", "a.2"]
    );
}

#[test]
fn bad_input_exits_2_naming_the_file() {
    let (_dir, f) = temp_file("art.json", b"<svg/>");
    let out = run(BIN, &[f.to_str().unwrap()], b"");
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(
        e.starts_with("split-corners: error: ") && e.contains("art.json"),
        "{e}"
    );
    let (_dir, f) = temp_file(
        "v2.json",
        br#"{"format":"muralist/paths","version":2,"units":"m"}"#,
    );
    let out = run(BIN, &[f.to_str().unwrap()], b"");
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(e.contains("v2.json") && e.contains("version 2"), "{e}");
    let out = run(BIN, &["--max-turn", "200"], &json(vec![]));
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--max-turn"));
}

#[test]
fn an_empty_document_passes_through() {
    let d = run_doc(BIN, &[], &json(vec![]));
    assert!(d.paths.is_empty());
    assert_eq!(d.history.len(), 1);
}
