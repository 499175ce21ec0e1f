//! `preview --proof` and the operator's preview of one flight, a patch over its plan, the grid and
//! minimum-height line, a legend in a narrow image and flight starts in a crowd: real binaries,
//! pixels and SVG elements checked where they must be.

use crate::common;

use common::{run, stderr, temp_file};
use muralist::doc::{self, Cap, Color, Document, Path, Role, Wall};
use resvg::tiny_skia::Pixmap;

const PREVIEW: &str = env!("CARGO_BIN_EXE_preview");
const ERASE: &str = env!("CARGO_BIN_EXE_erase");

const RED: Color = Color([0xd0, 0x30, 0x20]);
const BLUE: Color = Color([0x20, 0x40, 0xa0]);
const BG: Color = Color([0xf2, 0xef, 0xe9]);

/// A 4 x 2 m wall (#f2efe9) whose origin is on the ground: a red line at y = 1.5 (flight 1) and a
/// blue one at y = 0.8 (flight 2).
fn plan() -> Document {
    let mut d = Document {
        wall: Some(Wall {
            width: Some(4.0),
            height: Some(2.0),
            background: Some(BG),
            ..Wall::default()
        }),
        ..Document::default()
    };
    d.paths.push(Path::new(
        "r",
        Role::Stroke,
        RED,
        Cap::Thin,
        0.06,
        vec![[0.5, 1.5], [3.5, 1.5]],
    ));
    d.paths.push(Path::new(
        "b",
        Role::Stroke,
        BLUE,
        Cap::Thin,
        0.06,
        vec![[0.5, 0.8], [3.5, 0.8]],
    ));
    d.flights = vec![
        doc::Flight::new([0, 1], RED, 3.0, 60.0),
        doc::Flight::new([1, 2], BLUE, 3.0, 60.0),
    ];
    d
}

/// Runs preview with `args` on `d`, returns the PNG (from --png) and stdout.
fn png_of(d: &Document, args: &[&str]) -> (Pixmap, Vec<u8>) {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("out.png");
    let mut a: Vec<&str> = args.to_vec();
    a.extend(["--png", png.to_str().unwrap()]);
    let out = run(PREVIEW, &a, doc::write_string(d).as_bytes());
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    (
        Pixmap::decode_png(&std::fs::read(&png).unwrap()).unwrap(),
        out.stdout,
    )
}

/// Pixel colour at wall point (x, y) of a proof at 100 px/m (the wall's top-left corner is found
/// as the first pixel of the wall colour).
fn at(img: &Pixmap, corner: (u32, u32), x: f64, y: f64, wall_h: f64) -> [u8; 3] {
    let px = corner.0 + (x * 100.0) as u32;
    let py = corner.1 + ((wall_h - y) * 100.0) as u32;
    let c = img.pixel(px, py).unwrap();
    assert_eq!(c.alpha(), 255);
    [c.red(), c.green(), c.blue()]
}

fn wall_corner(img: &Pixmap) -> (u32, u32) {
    for y in 0..img.height() {
        for x in 0..img.width() {
            let c = img.pixel(x, y).unwrap();
            if [c.red(), c.green(), c.blue()] == BG.0 {
                return (x, y);
            }
        }
    }
    panic!("no wall in the proof");
}

fn count(img: &Pixmap, f: impl Fn([u8; 3]) -> bool) -> usize {
    img.pixels()
        .iter()
        .filter(|c| f([c.red(), c.green(), c.blue()]))
        .count()
}

#[test]
fn the_proof_is_opaque_paint_as_painted_without_travel_or_labels() {
    let (img, stdout) = png_of(&plan(), &["--proof"]);
    assert!(stdout.is_empty(), "the proof goes to --png only");
    assert!(img.pixels().iter().all(|c| c.alpha() == 255), "opaque");
    let corner = wall_corner(&img);
    assert_eq!(
        at(&img, corner, 2.0, 1.5, 2.0),
        RED.0,
        "the first path in its own colour, not pale"
    );
    assert_eq!(at(&img, corner, 2.0, 0.8, 2.0), BLUE.0);
    assert_eq!(at(&img, corner, 2.0, 1.2, 2.0), BG.0, "the wall's colour between");
    // Nothing but wall, surround and the two paints (and their anti-aliased edges): no travel
    // yellow, no lead orange, no dark label or dot pixels.
    assert_eq!(
        count(&img, |[r, g, b]| r > 200 && g > 160 && b < 100),
        0,
        "no travel"
    );
    assert_eq!(
        count(&img, |[r, g, b]| r < 60 && g < 60 && b < 60),
        0,
        "no text or dots"
    );
    // The red line is 3 m x 6 cm: about 1800 px at 100 px/m.
    let red = count(&img, |c| c == RED.0) as f64;
    assert!((red / 1800.0 - 1.0).abs() < 0.1, "{red}");
}

#[test]
fn one_flight_alone_in_the_proof_and_in_full_in_the_preview() {
    let (img, _) = png_of(&plan(), &["--proof", "--flight", "2"]);
    assert_eq!(count(&img, |c| c == RED.0), 0, "flight 1 is not painted");
    assert!(count(&img, |c| c == BLUE.0) > 1000);
    // The operator's preview of flight 2: flight 1 grey, flight 2 labelled with its index in the
    // whole plan.
    let out = run(PREVIEW, &["--flight", "2"], doc::write_string(&plan()).as_bytes());
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = String::from_utf8(out.stdout).unwrap();
    assert!(svg.contains("stroke=\"#d0d0d0\""), "flight 1 greyed");
    assert!(svg.contains(">1 (F2)</text>"), "{svg}");
    assert!(!svg.contains(">0 (F1)</text>"));
    // Bad focus values exit 2.
    for (args, want) in [
        (
            &["--flight", "3"][..],
            "--flight: the document has 2 flights (1 to 2)",
        ),
        (&["--paths", "5.."][..], "outside the document's 2 paths"),
    ] {
        let out = run(PREVIEW, args, doc::write_string(&plan()).as_bytes());
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(stderr(&out).contains(want), "{}", stderr(&out));
    }
}

#[test]
fn an_eraser_patch_shows_over_the_art_it_covers() {
    let mut p = plan();
    p.flights.clear();
    let (_dir, plan_file) = temp_file("plan.json", doc::write_string(&p).as_bytes());
    let (_d2, bad) = temp_file("bad.txt", b"r 1.0 1.6\n");
    let out = run(
        ERASE,
        &["--segments", bad.to_str().unwrap(), plan_file.to_str().unwrap()],
        b"",
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let patch: Document = doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap();
    let under = plan_file.to_str().unwrap();
    // The proof of the patch over its plan: the patch paints the wall colour over the red line.
    let (img, _) = png_of(&patch, &["--proof", "--under", under]);
    let corner = wall_corner(&img);
    assert_eq!(at(&img, corner, 1.8, 1.5, 2.0), BG.0, "hidden by the patch");
    assert_eq!(at(&img, corner, 2.5, 1.5, 2.0), RED.0, "the rest of the line");
    // The operator's preview: the plan faded beneath, the patch edged in dark dashes.
    let (img, stdout) = png_of(&patch, &["--under", under, "--no-labels", "--no-grid"]);
    let svg = String::from_utf8(stdout).unwrap();
    assert!(svg.contains("class=\"under\"") && svg.contains("class=\"erase-edge\""));
    let dark = count(&img, |[r, g, b]| r < 80 && g < 80 && b < 80);
    let (plain, _) = png_of(&patch, &["--no-labels", "--no-grid"]);
    assert!(dark > 100, "the dashed edge is visible: {dark}");
    assert!(
        count(&plain, |[r, g, b]| r < 80 && g < 80 && b < 80) > 100,
        "visible on the bare wall too"
    );
}

#[test]
fn grid_and_minimum_height_line_sit_on_the_wall() {
    let mut d = plan();
    d.wall.as_mut().unwrap().origin_height = 0.2;
    let out = run(
        PREVIEW,
        &["--min-height", "60cm"],
        doc::write_string(&d).as_bytes(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = String::from_utf8(out.stdout).unwrap();
    let grid = svg
        .split("id=\"grid\"")
        .nth(1)
        .unwrap()
        .split("/>")
        .next()
        .unwrap();
    // The wall spans x 0..4, y -0.2..1.8: vertical lines at 0..=4, horizontal at 0 and 1.
    assert_eq!(grid.matches('M').count(), 5 + 2, "{grid}");
    assert!(svg.contains(">min height 0.60 m</text>"));
    // The line at 0.6 m above ground is y = 0.4 in the frame: 1.4 m below the wall's top.
    let wall_top: f64 = attr(&svg, "<rect id=\"wall\"", "y");
    let line = svg.split("id=\"min-height\"").nth(1).unwrap();
    let y: f64 = line
        .split(" d=\"M")
        .nth(1)
        .unwrap()
        .split(['H', '"'])
        .next()
        .unwrap()
        .split(' ')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!((y - (wall_top + 140.0)).abs() < 0.6, "{y} vs {wall_top}");
    // --no-grid leaves both out.
    let out = run(PREVIEW, &["--no-grid"], doc::write_string(&d).as_bytes());
    let svg = String::from_utf8(out.stdout).unwrap();
    assert!(!svg.contains("id=\"grid\"") && !svg.contains("id=\"min-height\""));
}

fn attr(svg: &str, tag: &str, name: &str) -> f64 {
    let t = svg.split(tag).nth(1).unwrap();
    let v = t.split(&format!(" {name}=\"")).nth(1).unwrap();
    v[..v.find('"').unwrap()].parse().unwrap()
}

#[test]
fn the_legend_wraps_to_fit_a_narrow_image() {
    let mut d = Document::default();
    d.paths.push(Path::new(
        "p",
        Role::Stroke,
        RED,
        Cap::Thin,
        0.02,
        vec![[0.0, 0.0], [0.3, 0.1]],
    ));
    let out = run(PREVIEW, &[], doc::write_string(&d).as_bytes());
    let svg = String::from_utf8(out.stdout).unwrap();
    let width = attr(&svg, "<svg", "width");
    let legend = svg
        .split("id=\"legend\"")
        .nth(1)
        .unwrap()
        .split("</g>")
        .next()
        .unwrap();
    let mut rows = std::collections::BTreeSet::new();
    for t in legend.split("<text ").skip(1) {
        let x = common::attr_number(t, "x");
        let y = common::attr_number(t, "y");
        let text = t.split('>').nth(1).unwrap().split('<').next().unwrap();
        rows.insert(y as i64);
        // 0.62 em a character, at 14 px: the estimate the layout uses, which is above the real
        // width of DejaVu Sans.
        assert!(
            x + 0.62 * 14.0 * text.chars().count() as f64 <= width,
            "'{text}' at {x} in {width} px"
        );
    }
    assert!(rows.len() >= 3, "wrapped onto several lines: {rows:?}");
}

#[test]
fn every_flight_start_is_labelled_in_a_crowd() {
    // 60 paths starting within a few centimetres of each other, in 6 flights of 10.
    let mut d = Document::default();
    for i in 0..60 {
        let x = i as f64 * 0.002;
        d.paths.push(Path::new(
            format!("p{i}"),
            Role::Stroke,
            RED,
            Cap::Thin,
            0.02,
            vec![[x, 0.0], [x, 1.0]],
        ));
    }
    d.flights = (0..6)
        .map(|k| doc::Flight::new([10 * k, 10 * k + 10], RED, 1.0, 10.0))
        .collect();
    for args in [&[][..], &["--no-labels"][..]] {
        let out = run(PREVIEW, args, doc::write_string(&d).as_bytes());
        assert!(out.status.success());
        let svg = String::from_utf8(out.stdout).unwrap();
        for k in 0..6 {
            let label = format!(">{} (F{})</text>", 10 * k, k + 1);
            assert!(svg.contains(&label), "{args:?}: {label}");
        }
        let labels = svg
            .split("id=\"labels\"")
            .nth(1)
            .unwrap()
            .split("</g>")
            .next()
            .unwrap();
        let n = labels.matches("<text ").count();
        if args.is_empty() {
            assert!(n > 6, "other indices too: {n}");
        } else {
            assert_eq!(n, 6, "--no-labels leaves the other indices out");
        }
    }
}
