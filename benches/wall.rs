//! The wall against the art (issue 9): a 300 m² mural with a background rect in the wall's
//! colour and 40 near-duplicate colours, planned with today's defaults and with the colour and
//! background handling switched off (`--paint-background --merge-delta-e 0`), flights and cans
//! side by side; and simple-icons composed into murals, the plan painted and compared with
//! resvg's rendering (`render::wall`), with resvg's own rendering time as the peer.
//!
//!     cargo bench --bench wall        (WALL_ICONS=64 sets how many icons, 0 skips that part)

mod common;

use common::Rng;
use muralist::doc::{self, Color, Document};
use muralist::render::raster::Frame;
use muralist::render::wall::{self, Agreement, Placement};
use std::process::{Command, Stdio};
use std::time::Instant;

const WALL_COLOUR: &str = "#f2efe9";

fn exe(name: &str) -> &'static str {
    match name {
        "svg2paths" => env!("CARGO_BIN_EXE_svg2paths"),
        "split-corners" => env!("CARGO_BIN_EXE_split-corners"),
        "infill" => env!("CARGO_BIN_EXE_infill"),
        "sort-paths" => env!("CARGO_BIN_EXE_sort-paths"),
        "extend-paths" => env!("CARGO_BIN_EXE_extend-paths"),
        _ => env!("CARGO_BIN_EXE_plan-spray"),
    }
}

fn run(name: &str, args: &[&str], input: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut child = Command::new(exe(name))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the tool starts");
    let mut stdin = child.stdin.take().unwrap();
    let data = input.to_vec();
    let w = std::thread::spawn(move || {
        let _ = stdin.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    w.join().unwrap();
    assert!(out.status.success(), "{name} {args:?} failed");
    out.stdout
}

/// The 300 m² mural: 20 m x 15 m (1 unit = 1 cm), a background rect in the wall's colour, 300
/// overlapping shapes and 60 strokes in 40 colours: 8 hues, each in 5 shades a few units apart
/// per channel (as anti-aliasing or a careless palette makes them).
fn mural() -> String {
    let mut rng = Rng(9);
    let base: [[u8; 3]; 8] = [
        [0x1d, 0x5f, 0xa8],
        [0xb3, 0x26, 0x1e],
        [0xf2, 0xa9, 0x00],
        [0x2f, 0x8f, 0x3f],
        [0x30, 0x30, 0x30],
        [0x8a, 0x5a, 0x2a],
        [0x6a, 0x2c, 0x91],
        [0xe0, 0x70, 0xa0],
    ];
    let mut colours = Vec::new();
    for b in base {
        for k in 0..5i32 {
            let d = [k - 2, (k * 3) % 5 - 2, 2 - k];
            colours.push(Color(
                [0, 1, 2].map(|i| (i32::from(b[i]) + d[i]).clamp(0, 255) as u8),
            ));
        }
    }
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 2000 1500"><rect id="background" width="2000" height="1500" fill="{WALL_COLOUR}"/>"#
    );
    for i in 0..300 {
        let c = colours[(rng.next() % 40) as usize];
        let (x, y) = (rng.range(0.0, 1900.0), rng.range(0.0, 1400.0));
        let r = rng.range(30.0, 160.0);
        if i % 2 == 0 {
            s.push_str(&format!(
                r#"<circle id="s{i}" cx="{x:.0}" cy="{y:.0}" r="{r:.0}" fill="{c}"/>"#
            ));
        } else {
            s.push_str(&format!(
                r#"<rect id="s{i}" x="{x:.0}" y="{y:.0}" width="{:.0}" height="{:.0}" fill="{c}"/>"#,
                r * 1.6,
                r
            ));
        }
    }
    for i in 0..60 {
        let c = colours[(rng.next() % 40) as usize];
        let (x, y) = (rng.range(50.0, 1500.0), rng.range(50.0, 1450.0));
        let w = if i % 3 == 0 { 15 } else { 4 };
        s.push_str(&format!(
            r#"<path id="l{i}" d="M {x:.0} {y:.0} c 100 -80 200 80 300 0 s 200 -80 300 0" fill="none" stroke="{c}" stroke-width="{w}"/>"#
        ));
    }
    s.push_str("</svg>");
    s
}

struct Plan {
    regions: usize,
    paths: usize,
    colours: usize,
    summary: serde_json::Value,
    seconds: f64,
}

fn plan(svg: &str, extra: &[&str]) -> Plan {
    let t = Instant::now();
    let mut args = vec!["--width", "20", "--wall", "22,16", "--background", WALL_COLOUR];
    args.extend_from_slice(extra);
    args.push("-");
    let paths = run("svg2paths", &args, svg.as_bytes());
    let regions = doc::read_str(std::str::from_utf8(&paths).unwrap())
        .unwrap()
        .regions
        .len();
    let mut d = paths;
    for s in ["split-corners", "infill", "sort-paths", "extend-paths"] {
        d = run(s, &[], &d);
    }
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let out = run("plan-spray", &["--json-summary", summary.to_str().unwrap()], &d);
    let plan: Document = doc::read_str(std::str::from_utf8(&out).unwrap()).unwrap();
    let colours: std::collections::BTreeSet<Color> = plan.paths.iter().map(|p| p.color).collect();
    Plan {
        regions,
        paths: plan.paths.len(),
        colours: colours.len(),
        summary: serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap(),
        seconds: t.elapsed().as_secs_f64(),
    }
}

fn icon_mural(icons: &[std::path::PathBuf]) -> String {
    let colours = ["#2040a0", "#d03020", "#f2a900", "#2f8f3f", "#303030"];
    let cols = (icons.len() as f64).sqrt().ceil() as usize;
    let side = 350 * cols + 50;
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {side} {side}"><rect width="{side}" height="{side}" fill="{WALL_COLOUR}"/>"#
    );
    for (k, f) in icons.iter().enumerate() {
        let text = std::fs::read_to_string(f).unwrap();
        let Some(i) = text.find(" d=\"") else { continue };
        let d = &text[i + 4..];
        let d = &d[..d.find('"').unwrap()];
        let (x, y) = (350 * (k % cols), 350 * (k / cols));
        out.push_str(&format!(
            r#"<svg x="{x}" y="{y}" width="400" height="400" viewBox="0 0 24 24"><path fill="{}" d="{d}"/></svg>"#,
            colours[k % colours.len()]
        ));
    }
    out.push_str("</svg>");
    out
}

fn main() {
    let svg = mural();
    if let Ok(path) = std::env::var("WALL_SVG_OUT") {
        // The mural itself, to plan it with other builds (the "before" row of docs/benchmarks.md).
        std::fs::write(path, &svg).unwrap();
    }
    println!(
        "## 300 m² mural: 20 m x 15 m, background rect, 300 shapes + 60 strokes in 40 near-duplicate colours"
    );
    println!("| run | regions | paths | colours painted | paint kg | flights | cans | air min | plan s |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, extra) in [
        (
            "background painted, no merging (`--paint-background --merge-delta-e 0`)",
            &["--paint-background", "--merge-delta-e", "0"][..],
        ),
        ("defaults (wall colour left out, ΔE < 3 merged)", &[][..]),
    ] {
        let p = plan(&svg, extra);
        let s = &p.summary;
        println!(
            "| {name} | {} | {} | {} | {:.1} | {} | {} | {:.0} | {:.1} |",
            p.regions,
            p.paths,
            p.colours,
            s["paint_g"].as_f64().unwrap_or(0.0) / 1000.0,
            s["flight_count"],
            s["cans"],
            s["air_minutes"].as_f64().unwrap_or(0.0),
            p.seconds
        );
    }

    let n: usize = std::env::var("WALL_ICONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64);
    let corpus = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus/simple-icons/icons");
    if n == 0 || !corpus.is_dir() {
        return;
    }
    let mut files: Vec<_> = std::fs::read_dir(&corpus)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    let step = (files.len() / n).max(1);
    let icons: Vec<_> = files.into_iter().step_by(step).take(n).collect();
    let mut total = Agreement::default();
    let (mut ours_s, mut peer_s, mut used, mut hidden) = (0.0, 0.0, 0.0, 0.0);
    for chunk in icons.chunks(16) {
        let svg = icon_mural(chunk);
        let t = Instant::now();
        let mut d = run(
            "svg2paths",
            &["--scale", "0.01", "--background", WALL_COLOUR, "-"],
            svg.as_bytes(),
        );
        for s in [
            "split-corners",
            "infill",
            "sort-paths",
            "extend-paths",
            "plan-spray",
        ] {
            d = run(s, &[], &d);
        }
        ours_s += t.elapsed().as_secs_f64();
        let plan = doc::read_str(std::str::from_utf8(&d).unwrap()).unwrap();
        let side = 350.0 * (chunk.len() as f64).sqrt().ceil() + 50.0;
        let m = side * 0.01;
        let frame = Frame {
            min_x: 0.0,
            max_y: m,
            px_per_m: 100.0,
            width: (m * 100.0).ceil() as u32,
            height: (m * 100.0).ceil() as u32,
        };
        let place = Placement {
            m_per_unit: 0.01,
            origin: [0.0, 0.0],
        };
        let t = Instant::now();
        let art = wall::reference(svg.as_bytes(), place, &frame).unwrap();
        peer_s += t.elapsed().as_secs_f64();
        let wallc = Color::parse(WALL_COLOUR).unwrap();
        let a = wall::compare(&wall::paint(&plan, &frame), &art, wallc, 48);
        total.add(&a);
        used += plan.flights.iter().map(|f| f.paint_g).sum::<f64>();
        hidden += wall::hidden_paint(&plan, &art, &frame, wallc, 0.1, 48)
            .iter()
            .map(|h| h.1)
            .sum::<f64>();
    }
    let need = total.paint_px as f64 / 1e4 * 100.0;
    println!();
    println!(
        "## simple-icons murals: {} icons, 4 m each, overlapping, 100 px/m",
        icons.len()
    );
    println!(
        "| art pixels | right colour | paint / need | hidden paint m | plan s | resvg render s (peer) | ratio |"
    );
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| {} | {:.2}% | {:.3} | {:.2} | {:.1} | {:.2} | {:.0}x |",
        total.art_px,
        100.0 * total.right(),
        used / need,
        hidden,
        ours_s,
        peer_s,
        ours_s / peer_s.max(1e-9)
    );
}
