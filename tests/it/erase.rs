//! erase: patches cover the wrong segments (rasterised), boxes are covered, bad lists rejected.

use crate::common;

use muralist::doc::{self, Cap, Color, Document, FillRule, Path, Point, Region, Role, Wall};
use muralist::geom::{polyline_length, sub_polyline};
use muralist::render::raster::{Frame, paths_mask, region_mask};

const EXE: &str = env!("CARGO_BIN_EXE_erase");
const SPRAY: &str = env!("CARGO_BIN_EXE_plan-spray");
const WALL: Color = Color([0xf2, 0xef, 0xe9]);

/// A plan with an S-curve, a sharp zig-zag, a closed circle and a short fill line.
fn plan() -> Document {
    let s_curve: Vec<Point> = (0..=60)
        .map(|k| k as f64 / 10.0)
        .map(|x| [x, 2.0 + 0.6 * (x * 1.3).sin()])
        .collect();
    let zigzag = vec![[0.0, 4.0], [0.5, 4.8], [1.0, 4.0], [1.5, 4.8], [2.0, 4.0]];
    let mut circle: Vec<Point> = (0..72)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 72.0;
            [4.0 + 0.8 * a.cos(), 5.0 + 0.8 * a.sin()]
        })
        .collect();
    circle.push(circle[0]);
    let mut ring = Path::new(
        "circle",
        Role::Stroke,
        Color([0x1d, 0x5f, 0xa8]),
        Cap::Thin,
        0.05,
        circle,
    );
    ring.closed = true;
    Document {
        wall: Some(Wall {
            width: Some(8.0),
            height: Some(7.0),
            background: Some(WALL),
            ..Wall::default()
        }),
        paths: vec![
            Path::new("wave", Role::Stroke, Color::BLACK, Cap::Thin, 0.04, s_curve),
            Path::new(
                "zig",
                Role::Stroke,
                Color([0xd0, 0x30, 0x20]),
                Cap::Thin,
                0.03,
                zigzag,
            ),
            ring,
            Path::new(
                "r1.0",
                Role::Fill,
                Color([0xf2, 0xa9, 0x00]),
                Cap::Wide,
                0.12,
                vec![[0.5, 0.5], [3.0, 0.5]],
            ),
        ],
        ..Document::default()
    }
}

fn run_erase(plan: &Document, segments: &str, extra: &[&str]) -> std::process::Output {
    let (_dir, file) = common::temp_file("bad.txt", segments.as_bytes());
    let mut args = vec!["--segments", file.to_str().unwrap()];
    args.extend_from_slice(extra);
    common::run(EXE, &args, doc::write_string(plan).as_bytes())
}

fn patch_of(plan: &Document, segments: &str, extra: &[&str]) -> Document {
    let out = run_erase(plan, segments, extra);
    assert!(out.status.success(), "{}", common::stderr(&out));
    doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap()
}

/// The original painted segment `from..to` of `p`, shifted by `offset` (a line painted off its place).
fn segment(p: &Path, from: f64, to: f64, offset: [f64; 2]) -> Path {
    let mut s = p.clone();
    s.points = sub_polyline(&p.points, from, to)
        .iter()
        .map(|q| [q[0] + offset[0], q[1] + offset[1]])
        .collect();
    s.closed = false;
    s
}

/// Fraction of the segment's pixels that the patch covers.
fn covered(patch: &Path, seg: &Path) -> f64 {
    let b = doc::bounds_of(patch.points.iter().chain(&seg.points)).unwrap();
    let frame = Frame::around(b, 500.0, 0.3);
    let pm = paths_mask(&frame, &[patch]);
    let sm = paths_mask(&frame, &[seg]);
    assert!(sm.count() > 0);
    sm.and_count(&pm) as f64 / sm.count() as f64
}

#[test]
fn patches_cover_their_segments_even_when_the_line_was_painted_off_place() {
    let plan = plan();
    let lengths: Vec<f64> = plan.paths.iter().map(|p| polyline_length(&p.points)).collect();
    // Segments in the middle, at the ends, over a sharp corner, across a closed loop's seam, whole.
    let list = format!(
        "# a day's mistakes\n\
         wave 1.0 2.5\n\
         0 0 0.4      # from the very start\n\
         wave {} {}\n\
         zig 0.7 1.3  # over a corner\n\
         circle 4.8 {} # up to the seam\n\
         2 0 0.5      # from the seam\n\
         zig\n\
         r1.0 0.2 0.9 # a fill line\n",
        lengths[0] - 0.5,
        lengths[0],
        lengths[2]
    );
    let margin = 0.03;
    let patch = patch_of(&plan, &list, &["--margin", "0.03"]);
    assert_eq!(patch.paths.len(), 8);
    assert_eq!(patch.wall, plan.wall, "the wall block is kept");
    assert!(patch.regions.is_empty() && patch.flights.is_empty());
    for (k, e) in patch.paths.iter().enumerate() {
        assert_eq!(e.id, format!("e{k}"));
        assert_eq!(e.role, Role::Erase);
        assert_eq!(e.color, WALL);
        let erases = e
            .erases
            .as_ref()
            .and_then(|c| c.segment())
            .expect("a segment patch");
        let src = &plan.paths[erases.index];
        assert_eq!(erases.path, src.id);
        assert!((e.width - (src.width + 2.0 * margin)).abs() < 1e-9);
        let (from, to) = (erases.from, erases.to);
        // Where it should be, and painted up to 0.8 margin off in any direction.
        for off in [
            [0.0, 0.0],
            [0.8 * margin, 0.0],
            [0.0, -0.8 * margin],
            [-0.56 * margin, 0.56 * margin],
        ] {
            let c = covered(e, &segment(src, from, to, off));
            assert!(
                c >= 0.99,
                "{} over {} {from}..{to} offset {off:?}: {:.4} covered",
                e.id,
                src.id,
                c
            );
        }
    }
}

#[test]
fn without_a_margin_a_shifted_line_shows_through() {
    // Guards the coverage check itself: it does see a line the patch misses.
    let plan = plan();
    let patch = patch_of(&plan, "wave 1 2.5\n", &["--margin", "0"]);
    let seg = segment(&plan.paths[0], 1.0, 2.5, [0.0, 0.03]);
    assert!(covered(&patch.paths[0], &seg) < 0.9);
}

#[test]
fn a_box_is_covered_with_horizontal_strokes() {
    let plan = plan();
    let out = common::run(
        EXE,
        &[
            "--box",
            "1,1,2.3,1.7",
            "--box",
            "5,0.2,5.1,0.3",
            "--color",
            "#ffffff",
        ],
        doc::write_string(&plan).as_bytes(),
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    let patch = doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    assert!(
        patch
            .paths
            .iter()
            .all(|p| p.color == Color([255, 255, 255]) && p.cap == Cap::Wide)
    );
    for b in [[1.0, 1.0, 2.3, 1.7], [5.0, 0.2, 5.1, 0.3]] {
        let strokes: Vec<&Path> = patch
            .paths
            .iter()
            .filter(|p| p.erases.as_ref().and_then(|c| c.rect()).map(|r| r[0]) == Some(b[0]))
            .collect();
        assert!(!strokes.is_empty());
        assert!(
            strokes
                .iter()
                .all(|s| (s.points[0][1] - s.points[1][1]).abs() < 1e-12),
            "horizontal"
        );
        let rect = Region {
            id: "box".into(),
            color: Color::BLACK,
            fill_rule: FillRule::Nonzero,
            rings: vec![vec![[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]]],
            source: None,
            layer: None,
            extra: Default::default(),
        };
        let frame = Frame::around(b, 500.0, 0.3);
        let rm = region_mask(&frame, &rect);
        let pm = paths_mask(&frame, &strokes);
        assert_eq!(rm.and_not_count(&pm), 0, "box {b:?} fully covered");
    }
}

#[test]
fn bad_segment_lists_name_the_line_and_exit_2() {
    let plan = plan();
    for (list, needle) in [
        (
            "wave 0 1\nwave 1\n",
            "bad.txt: line 2: expected PATH [FROM TO], found 2 fields",
        ),
        (
            "# ok\nwave one 2\n",
            "bad.txt: line 2: FROM 'one' is not a number",
        ),
        ("wave 2 1\n", "bad.txt: line 1: FROM 2 must be less than TO 1"),
        (
            "wave 0 1\n\nnope 0 1\n",
            "bad.txt: line 3: no path with id 'nope'",
        ),
        (
            "7\n",
            "bad.txt: line 1: path index 7 is out of range: the plan has 4 paths",
        ),
        (
            "zig 0.5 99\n",
            "bad.txt: line 1: segment 0.5..99 m is outside path zig",
        ),
        // From a Windows editor: a byte-order mark and CRLF line ends; line 1 is fine.
        (
            "\u{feff}wave 0 1\r\nnope 0 1\r\n",
            "bad.txt: line 2: no path with id 'nope' in the plan",
        ),
    ] {
        let out = run_erase(&plan, list, &[]);
        assert_eq!(out.status.code(), Some(2), "{list:?}");
        let err = common::stderr(&out);
        assert!(
            err.starts_with("erase: error: ") && err.contains(needle),
            "{list:?}: {err}"
        );
        assert!(out.stdout.is_empty(), "no document on error");
    }
}

#[test]
fn usage_errors_exit_2() {
    let input = doc::write_string(&plan());
    for args in [
        &[][..],
        &["--box", "1,1,1,2"],
        &["--box", "1,2,3"],
        &["--color", "red", "--box", "0,0,1,1"],
    ] {
        let out = common::run(EXE, args, input.as_bytes());
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", common::stderr(&out));
    }
    let mut bare = plan();
    bare.wall = None;
    let out = run_erase(&bare, "0\n", &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(common::stderr(&out).contains("--color"));
}

#[test]
fn a_patch_plans_like_any_plan() {
    let plan = plan();
    let patch = patch_of(&plan, "wave 1 2.5\nzig\n", &[]);
    let planned = common::run_doc(SPRAY, &[], doc::write_string(&patch).as_bytes());
    assert_eq!(planned.paths.len(), 2);
    assert!(
        planned
            .paths
            .iter()
            .all(|p| p.spray.is_some() && p.role == Role::Erase)
    );
    assert_eq!(planned.flights.len(), 1, "one colour: the wall's");
    assert_eq!(planned.wall, plan.wall);
    let tools: Vec<&str> = planned.history.iter().map(|h| h.tool.as_str()).collect();
    assert_eq!(&tools[tools.len() - 2..], ["erase", "plan-spray"]);
}

#[test]
fn a_repaint_paints_back_exactly_the_erased_segments() {
    let plan = plan();
    let list = "wave 1.0 2.5\nzig\n";
    let fix = patch_of(&plan, list, &["--repaint"]);
    let patch = patch_of(&plan, list, &[]);
    assert_eq!(fix.paths.len(), 2);
    for (f, e) in fix.paths.iter().zip(&patch.paths) {
        let r = f.repaints.as_ref().and_then(|c| c.segment()).expect("a repaint");
        let src = &plan.paths[r.index];
        assert_eq!(
            (f.color, f.cap, f.width, f.role),
            (src.color, src.cap, src.width, src.role)
        );
        let (from, to) = (r.from, r.to);
        let seg = segment(src, from, to, [0.0, 0.0]);
        // The repaint is the segment: each covers the other, and the patch hides the repaint.
        assert!(covered(f, &seg) >= 0.99 && covered(&seg, f) >= 0.99, "{}", f.id);
        assert!(covered(e, f) >= 0.99, "{} under {}", f.id, e.id);
    }
    let out = common::run(
        EXE,
        &["--repaint", "--box", "0,0,1,1"],
        doc::write_string(&plan).as_bytes(),
    );
    assert_eq!(out.status.code(), Some(2));
}
