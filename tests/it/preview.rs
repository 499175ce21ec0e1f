//! End-to-end tests of the `preview` binary: it draws what the document says, where it says.

use crate::common;

use common::{run, stderr, temp_file};
use muralist::doc::{self, Cap, Color, Document, Extra, FillRule, Path, Region, Role, Wall};
use resvg::tiny_skia::Pixmap;

const BIN: &str = env!("CARGO_BIN_EXE_preview");

/// A 4 m x 2 m wall with a red line (drawn first), a blue line with an upward lead-in (drawn
/// last), and a green square region with a square hole (evenodd).
fn sample() -> Document {
    let mut d = Document {
        wall: Some(Wall {
            width: Some(4.0),
            height: Some(2.0),
            ..Wall::default()
        }),
        ..Document::default()
    };
    d.paths.push(Path::new(
        "red",
        Role::Stroke,
        Color([255, 0, 0]),
        Cap::Thin,
        0.05,
        vec![[0.5, 1.5], [1.5, 1.5]],
    ));
    let mut blue = Path::new(
        "blue",
        Role::Stroke,
        Color([0, 0, 255]),
        Cap::Thin,
        0.05,
        vec![[2.5, 0.5], [3.5, 0.5]],
    );
    blue.lead_in = Some(vec![[2.5, 0.1], [2.5, 0.5]]);
    d.paths.push(blue);
    let sq = |a: f64, b: f64| vec![[a, a], [b, a], [b, b], [a, b]];
    d.regions.push(Region {
        id: "r0".into(),
        color: Color([0, 160, 0]),
        fill_rule: FillRule::Evenodd,
        rings: vec![sq(0.2, 0.8), sq(0.4, 0.6)],
        source: None,
        layer: None,
        extra: Extra::new(),
    });
    d
}

/// Reads the wall rectangle's attributes from the SVG: the pixel frame of the wall.
fn wall_rect(svg: &str) -> [f64; 4] {
    let tag = svg.split("<rect id=\"wall\"").nth(1).expect("the wall is drawn");
    let attr = |name: &str| -> f64 {
        let v = tag.split(&format!(" {name}=\"")).nth(1).unwrap();
        v[..v.find('"').unwrap()].parse().unwrap()
    };
    [attr("x"), attr("y"), attr("width"), attr("height")]
}

struct Image {
    png: Pixmap,
    svg: String,
    wall: [f64; 4],
}

impl Image {
    /// The pixel at wall point (x, y) metres, as RGB.
    fn at(&self, x: f64, y: f64) -> [u8; 3] {
        let [wx, wy, ww, wh] = self.wall;
        let px = (wx + x / 4.0 * ww) as u32;
        let py = (wy + (2.0 - y) / 2.0 * wh) as u32;
        let c = self.png.pixel(px, py).expect("inside the image");
        [c.red(), c.green(), c.blue()]
    }

    fn dark_pixels(&self) -> usize {
        self.png
            .pixels()
            .iter()
            .filter(|c| c.red() < 90 && c.green() < 90 && c.blue() < 90)
            .count()
    }
}

fn render(d: &Document, extra: &[&str]) -> Image {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("p.png");
    let mut args = vec!["--png", png.to_str().unwrap(), "--px-per-m", "100"];
    args.extend_from_slice(extra);
    let out = run(BIN, &args, doc::write_string(d).as_bytes());
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = String::from_utf8(out.stdout).unwrap();
    let png = Pixmap::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    let wall = wall_rect(&svg);
    Image { png, svg, wall }
}

#[test]
fn strokes_travel_leads_and_regions_are_drawn_where_they_are() {
    // Without the grid and the minimum-height line (tests/it/proof.rs checks those), so that
    // every sample below sees only the paint.
    let img = render(&sample(), &["--no-grid"]);
    // The wall is 4 m x 2 m at 100 px per metre.
    assert!(
        (img.wall[2] - 400.0).abs() < 0.5 && (img.wall[3] - 200.0).abs() < 0.5,
        "{:?}",
        img.wall
    );
    // The red line, drawn first, is pale red; the blue line, drawn last, is full blue.
    let [r, g, b] = img.at(1.0, 1.5);
    assert!(
        r > 220 && g < 200 && b < 200 && r as i32 - g as i32 > 40,
        "red line: {r},{g},{b}"
    );
    assert_eq!(img.at(3.0, 0.5), [0, 0, 255]);
    // Beside the lines the wall is white.
    assert_eq!(img.at(1.0, 1.7), [255, 255, 255]);
    // Travel from the end of the red line to the start of the blue one's lead-in is yellow.
    let [r, g, b] = img.at(2.0, 0.8);
    assert!(r > 200 && g > 160 && b < 120, "travel: {r},{g},{b}");
    // The lead-in is orange.
    let [r, g, b] = img.at(2.5, 0.3);
    assert!(
        r > 200 && (90..200).contains(&g) && b < 80,
        "lead-in: {r},{g},{b}"
    );
    // The region is shaded green, and its evenodd hole is not.
    let [r, g, b] = img.at(0.3, 0.3);
    assert!(g > r && g > b && r < 220, "region: {r},{g},{b}");
    assert_eq!(img.at(0.5, 0.5), [255, 255, 255]);
    // Each path's index is written.
    assert!(img.svg.contains(">0</text>") && img.svg.contains(">1</text>"));
}

#[test]
fn labels_are_rendered_with_a_system_font() {
    if muralist::render::preview::system_fonts().is_empty() {
        common::skip("no system fonts, labels cannot be rasterised (.ci/run installs fonts-dejavu-core)");
        return;
    }
    let with = render(&sample(), &[]);
    let without = render(&sample(), &["--no-labels"]);
    assert!(!without.svg.contains("id=\"labels\""));
    assert!(
        with.dark_pixels() > without.dark_pixels() + 20,
        "{} vs {}",
        with.dark_pixels(),
        without.dark_pixels()
    );
}

#[test]
fn the_svg_goes_to_a_file_and_stays_compact_for_big_murals() {
    let mut d = Document::default();
    for i in 0..10_000 {
        let (x, y) = ((i % 100) as f64 * 0.3, (i / 100) as f64 * 0.1);
        d.paths.push(Path::new(
            format!("p{i}"),
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[x, y], [x + 0.1, y + 0.05], [x + 0.2, y]],
        ));
    }
    let (dir, input) = temp_file("big.json", doc::write_string(&d).as_bytes());
    let svg = dir.path().join("big.svg");
    let out = run(BIN, &[input.to_str().unwrap(), "-o", svg.to_str().unwrap()], b"");
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
    let text = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(text.matches("<path stroke=").count(), 10_000);
    // one short <path> per path, one label at most per path, plus shared layers
    assert!(text.len() < 10_000 * 180, "{} bytes", text.len());
    let labels = text.matches("</text>").count();
    assert!(labels > 1_000 && labels <= 10_000 + 5, "{labels}");
    // 100 px per metre: the 30 m wide mural is about 3000 px wide
    let w = common::attr_number(&text, "width");
    assert!((3000.0..3400.0).contains(&w), "{w}");
}

#[test]
fn bad_input_exits_2_naming_the_file() {
    let (_dir, f) = temp_file("plan.json", b"not json at all");
    let out = run(BIN, &[f.to_str().unwrap()], b"");
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(
        e.starts_with("preview: error: ") && e.contains("plan.json"),
        "{e}"
    );
    let (_dir, f) = temp_file(
        "old.json",
        br#"{"format":"muralist/paths","version":7,"units":"m"}"#,
    );
    let out = run(BIN, &[f.to_str().unwrap()], b"");
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("old.json") && stderr(&out).contains("version 7"));
    let out = run(BIN, &["--px-per-m", "0"], doc::write_string(&sample()).as_bytes());
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--px-per-m"), "{}", stderr(&out));
}

#[test]
fn an_empty_document_gives_a_small_blank_preview() {
    let out = run(BIN, &[], doc::write_string(&Document::default()).as_bytes());
    assert!(out.status.success());
    assert!(stderr(&out).contains("draws nothing"));
    assert!(String::from_utf8(out.stdout).unwrap().starts_with("<svg"));
}
