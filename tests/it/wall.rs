//! The wall shows what the SVG shows (issue 9, measured): the whole pipeline
//! (`svg2paths | split-corners | infill | sort-paths | extend-paths | plan-spray`) on overlapping
//! artwork and on simple-icons composed into murals; the plan painted in drawing order with
//! opaque paint (each path at its width, regions never) is compared pixel by pixel with resvg's
//! rendering of the SVG at the same scale (`muralist::render::wall`).
//!
//! Goals: at least 97% of the art's pixels the right colour; the plan's paint within 10% of what
//! the visible area needs; no paint where the artwork never shows the path's colour (hidden parts).

use crate::common;
use muralist::doc::{self, Color, Document};
use muralist::render::raster::Frame;
use muralist::render::wall::{self, Agreement, Placement};

const PX_PER_M: f64 = 100.0;
/// A pixel is the right colour when no channel is off by more than this (of 255).
const TOLERANCE: u8 = 48;
/// Paint a square metre of fill gets at infill's and plan-spray's defaults: 2 g/s of the wide
/// cap at 0.4 m/s over lines 0.05 m apart.
const FILL_G_PER_M2: f64 = 100.0;
const WALL: &str = "#ffffff";
/// Least paint, as a share of the visible area's need: the issue's 10%. (0.91-0.94 measured
/// under the flat fan's 3 mm end inset; 0.80-0.89 with the round footprint's half-cap inset.)
const PAINT_FLOOR: f64 = 0.90;

fn stage(name: &str) -> String {
    match name {
        "svg2paths" => env!("CARGO_BIN_EXE_svg2paths"),
        "split-corners" => env!("CARGO_BIN_EXE_split-corners"),
        "infill" => env!("CARGO_BIN_EXE_infill"),
        "sort-paths" => env!("CARGO_BIN_EXE_sort-paths"),
        "extend-paths" => env!("CARGO_BIN_EXE_extend-paths"),
        _ => env!("CARGO_BIN_EXE_plan-spray"),
    }
    .to_string()
}

/// The plan of an SVG placed `m_per_unit` metres a unit with its bottom-left corner at the origin.
fn plan(svg: &str, m_per_unit: f64) -> Document {
    let scale = m_per_unit.to_string();
    let mut bytes = common::run_doc(
        &stage("svg2paths"),
        &["--scale", &scale, "--background", WALL, "-"],
        svg.as_bytes(),
    );
    for s in [
        "split-corners",
        "infill",
        "sort-paths",
        "extend-paths",
        "plan-spray",
    ] {
        bytes = common::run_doc(&stage(s), &[], doc::write_string(&bytes).as_bytes());
    }
    bytes
}

struct Measured {
    agreement: Agreement,
    paint_ratio: f64,
    hidden_m: f64,
    hidden: Vec<(String, f64)>,
}

fn measure(svg: &str, m_per_unit: f64) -> Measured {
    let d = plan(svg, m_per_unit);
    assert!(d.regions.is_empty() && !d.flights.is_empty());
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default()).unwrap();
    let (w, h) = (
        f64::from(tree.size().width()) * m_per_unit,
        f64::from(tree.size().height()) * m_per_unit,
    );
    let frame = Frame {
        min_x: 0.0,
        max_y: h,
        px_per_m: PX_PER_M,
        width: (w * PX_PER_M).ceil() as u32,
        height: (h * PX_PER_M).ceil() as u32,
    };
    let place = Placement {
        m_per_unit,
        origin: [0.0, 0.0],
    };
    let art = wall::reference(svg.as_bytes(), place, &frame).unwrap();
    let wall_colour = Color::parse(WALL).unwrap();
    let agreement = wall::compare(&wall::paint(&d, &frame), &art, wall_colour, TOLERANCE);
    let need = agreement.paint_px as f64 / (PX_PER_M * PX_PER_M) * FILL_G_PER_M2;
    let used: f64 = d.flights.iter().map(|f| f.paint_g).sum();
    let hidden = wall::hidden_paint(&d, &art, &frame, wall_colour, 0.1, TOLERANCE);
    Measured {
        agreement,
        paint_ratio: used / need,
        hidden_m: hidden.iter().map(|h| h.1).sum::<f64>().abs(),
        hidden,
    }
}

const LAYERS: &str = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 400 300">
  <rect id="background" width="400" height="300" fill="#ffffff"/>
  <rect id="blue" x="20" y="20" width="360" height="260" fill="#2040a0"/>
  <circle id="red" cx="200" cy="150" r="110" fill="#d03020"/>
  <rect id="small-blue" x="160" y="110" width="80" height="80" fill="#2040a0"/>
  <rect id="yellow" x="300" y="40" width="80" height="200" fill="#f2a900"/>
</svg>"##;

const STROKES: &str = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 400 300">
  <rect id="field" x="20" y="20" width="360" height="260" fill="#2f8f3f" stroke="#101010" stroke-width="4"/>
  <circle id="sun" cx="140" cy="150" r="90" fill="#f2a900"/>
  <path id="road" d="M 20 260 C 120 120 260 260 380 60" fill="none" stroke="#404040" stroke-width="30"/>
  <path id="wire" d="M 20 100 L 380 100" fill="none" stroke="#d03020" stroke-width="4"/>
  <rect id="sign" x="250" y="170" width="90" height="60" fill="#ffffff" stroke="#2040a0" stroke-width="20" stroke-linejoin="round"/>
</svg>"##;

const HOLES: &str = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 400 300">
  <rect id="ground" x="0" y="150" width="400" height="150" fill="#8a5a2a"/>
  <path id="donut" fill="#2040a0" fill-rule="evenodd" d="M 110 40 a 90 90 0 1 0 0.1 0 Z M 110 90 a 40 40 0 1 1 -0.1 0 Z"/>
  <path id="frame" fill="#d03020" fill-rule="nonzero" d="M 230 40 L 380 40 L 380 260 L 230 260 Z M 260 70 L 260 230 L 350 230 L 350 70 Z"/>
  <rect id="inside" x="280" y="100" width="50" height="100" fill="#f2a900"/>
</svg>"##;

const CLIPS: &str = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 400 300">
  <clipPath id="round"><circle cx="130" cy="150" r="110"/></clipPath>
  <mask id="half"><rect width="400" height="300" fill="#000000"/><rect x="250" y="20" width="130" height="130" fill="#ffffff"/></mask>
  <g id="stripes" clip-path="url(#round)">
    <rect x="0" y="0" width="400" height="100" fill="#2040a0"/>
    <rect x="0" y="100" width="400" height="100" fill="#f2a900"/>
    <rect x="0" y="200" width="400" height="100" fill="#d03020"/>
  </g>
  <rect id="masked" x="250" y="20" width="130" height="260" fill="#2f8f3f" mask="url(#half)"/>
</svg>"##;

fn check(name: &str, m: &Measured) {
    let a = &m.agreement;
    eprintln!(
        "{name}: {:.2}% of {} art pixels right, paint {:.3}x the need, {:.3} m painted where hidden",
        100.0 * a.right(),
        a.art_px,
        m.paint_ratio,
        m.hidden_m
    );
    assert!(a.right() >= 0.97, "{name}: {:.2}% right", 100.0 * a.right());
    // No paint goes on hidden parts, so the plan never needs more than the visible area; within
    // 10% of it either way (the issue's goal). What is short is the edges: the fan's lines stop
    // half its thickness inside them and thin detail lines paint less per square metre than the
    // fill; see docs/benchmarks.md.
    assert!(
        (PAINT_FLOOR..=1.1).contains(&m.paint_ratio),
        "{name}: paint {:.3}x the visible area's need",
        m.paint_ratio
    );
    assert!(
        m.hidden.is_empty(),
        "{name}: paint where it is never seen: {:?}",
        m.hidden
    );
}

#[test]
fn overlapping_artwork_is_painted_as_drawn() {
    // 4 m x 3 m each, 1 cm a unit.
    for (name, svg) in [
        ("layers", LAYERS),
        ("strokes", STROKES),
        ("holes", HOLES),
        ("clips", CLIPS),
    ] {
        check(name, &measure(svg, 0.01));
    }
}

/// Every `step`-th icon of simple-icons, `n` of them, composed on a grid into one mural: each icon
/// 400 units (4 m) square, 350 units apart so that neighbours overlap, in five colours, over a
/// background rect in the wall's colour.
fn icon_mural(corpus: &std::path::Path, n: usize, step: usize) -> String {
    let mut files: Vec<_> = std::fs::read_dir(corpus.join("simple-icons/icons"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    files.sort();
    let colours = ["#2040a0", "#d03020", "#f2a900", "#2f8f3f", "#303030"];
    let cols = (n as f64).sqrt().ceil() as usize;
    let side = 350 * cols + 50;
    let mut out = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {side} {side}"><rect width="{side}" height="{side}" fill="{WALL}"/>"##
    );
    for (k, f) in files.iter().step_by(step).take(n).enumerate() {
        let text = std::fs::read_to_string(f).unwrap();
        let xml = roxmltree::Document::parse(&text).unwrap();
        let Some(d) = xml.descendants().find_map(|n| n.attribute("d")) else {
            continue;
        };
        let (x, y) = (350 * (k % cols), 350 * (k / cols));
        out.push_str(&format!(
            r#"<svg x="{x}" y="{y}" width="400" height="400" viewBox="0 0 24 24"><path fill="{}" d="{d}"/></svg>"#,
            colours[k % colours.len()]
        ));
    }
    out.push_str("</svg>");
    out
}

#[test]
fn simple_icons_composed_into_murals_are_painted_as_drawn() {
    // Without the corpus this skips, and fails when CI is set (common::skip).
    let Some(corpus) = common::corpus() else {
        return;
    };
    // Two murals of 16 icons (every 109th and every 211th of the 3,453), 14.5 m square.
    let mut total = Agreement::default();
    for step in [109, 211] {
        let svg = icon_mural(&corpus, 16, step);
        let m = measure(&svg, 0.01);
        total.add(&m.agreement);
        check(&format!("icons every {step}th"), &m);
    }
    assert!(total.right() >= 0.97);
}
