//! End-to-end tests of `infill`: the real binary on shapes with holes (both fill rules), concave
//! combs, slanted and self-intersecting shapes, measured by rasterising what the lines paint; bad
//! input; and property tests of the document reader and of the fill on random polygons.

use crate::common;

use muralist::doc::{self, Cap, Color, Document, Extra, FillRule, Path, Point, Region, Role};
use muralist::render::raster::{Frame, paths_mask, region_mask};
use proptest::prelude::*;
use serde_json::{Value, json};

const EXE: &str = env!("CARGO_BIN_EXE_infill");

fn region(id: &str, rule: FillRule, rings: Vec<Vec<Point>>) -> Region {
    Region {
        id: id.into(),
        color: Color([0x20, 0x40, 0xa0]),
        fill_rule: rule,
        rings,
        source: None,
        layer: None,
        extra: Extra::new(),
    }
}

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Point> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

fn circle(cx: f64, cy: f64, r: f64, n: usize) -> Vec<Point> {
    (0..n)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / n as f64;
            [cx + r * a.cos(), cy + r * a.sin()]
        })
        .collect()
}

fn doc_of(regions: Vec<Region>) -> Document {
    Document {
        regions,
        ..Document::default()
    }
}

fn fill(d: &Document, args: &[&str]) -> Document {
    common::run_doc(EXE, args, doc::write_string(d).as_bytes())
}

/// (coverage of the region, paint outside it as a share of its area) of every path infill made
/// (the fill and the outline; the documents here hold only regions), at 200 px/m.
fn measure(r: &Region, paths: &[Path]) -> (f64, f64) {
    let refs: Vec<&Path> = paths.iter().collect();
    measure_refs(r, &refs)
}

/// As [`measure`], of `refs`.
fn measure_refs(r: &Region, refs: &[&Path]) -> (f64, f64) {
    let b = doc::bounds_of(r.rings.iter().flatten()).expect("a region has points");
    let frame = Frame::around(b, 200.0, 0.2);
    let inside = region_mask(&frame, r);
    let painted = paths_mask(&frame, refs);
    let area = inside.count() as f64;
    (
        inside.and_count(&painted) as f64 / area,
        painted.and_not_count(&inside) as f64 / area,
    )
}

fn assert_goals(name: &str, r: &Region, paths: &[Path]) {
    let (cov, out) = measure(r, paths);
    eprintln!(
        "{name}: coverage {:.2}%, outside {:.2}%",
        100.0 * cov,
        100.0 * out
    );
    assert!(cov >= 0.98, "{name}: coverage {cov}");
    assert!(out <= 0.02, "{name}: outside {out}");
}

#[test]
fn holes_are_painted_around_by_both_fill_rules() {
    let outer = rect(0.0, 0.0, 3.0, 2.0);
    let hole = circle(1.5, 1.0, 0.5, 90);
    let mut reversed = hole.clone();
    reversed.reverse();
    let cases = [
        (
            "evenodd, same direction",
            region("r0", FillRule::Evenodd, vec![outer.clone(), hole.clone()]),
        ),
        (
            "nonzero, reversed hole",
            region("r0", FillRule::Nonzero, vec![outer.clone(), reversed]),
        ),
    ];
    for (name, r) in cases {
        let out = fill(&doc_of(vec![r.clone()]), &[]);
        assert!(out.regions.is_empty());
        assert_goals(name, &r, &out.paths);
        // No line crosses the hole.
        for p in &out.paths {
            let mid = [(p.start()[0] + p.end()[0]) / 2.0, p.start()[1]];
            let d = ((mid[0] - 1.5).powi(2) + (mid[1] - 1.0).powi(2)).sqrt();
            assert!(d > 0.45, "{name}: {} crosses the hole", p.id);
        }
    }
    // With nonzero, a hole wound the same way as the outside is not a hole.
    let r = region("r0", FillRule::Nonzero, vec![outer, hole]);
    let out = fill(&doc_of(vec![r.clone()]), &[]);
    assert_goals("nonzero, same direction", &r, &out.paths);
    assert!(
        out.paths
            .iter()
            .any(|p| p.start()[1] > 0.9 && p.start()[1] < 1.1 && p.length() > 2.5)
    );
}

fn comb(teeth: usize, tooth: f64, gap: f64, base: f64, height: f64) -> Vec<Point> {
    let mut ring = vec![[0.0, 0.0]];
    let width = teeth as f64 * tooth + (teeth - 1) as f64 * gap;
    ring.push([width, 0.0]);
    let mut x = width;
    for t in 0..teeth {
        ring.push([x, height]);
        ring.push([x - tooth, height]);
        x -= tooth;
        if t + 1 < teeth {
            ring.push([x, base]);
            ring.push([x - gap, base]);
            x -= gap;
        }
    }
    ring
}

#[test]
fn a_concave_comb_is_covered_and_each_tooth_is_one_run() {
    let r = region("r5", FillRule::Nonzero, vec![comb(4, 0.5, 0.3, 0.6, 2.5)]);
    let out = fill(&doc_of(vec![r.clone()]), &[]);
    assert_goals("comb", &r, &out.paths);
    // Lines of one tooth follow each other: consecutive lines that are both inside the teeth
    // (above the base) belong to the same tooth, except at the 3 changes between teeth.
    let tooth_of = |p: &Path| ((p.start()[0] + p.end()[0]) / 2.0 / 0.8).floor() as i64;
    let teeth: Vec<i64> = out
        .paths
        .iter()
        .filter(|p| p.cap == Cap::Wide && p.start()[1] > 0.7)
        .map(tooth_of)
        .collect();
    let changes = teeth.windows(2).filter(|w| w[0] != w[1]).count();
    assert_eq!(changes, 3, "{teeth:?}");
    // Boustrophedon: within a run, each line starts at the end where the previous one stopped.
    let wide: Vec<&Path> = out.paths.iter().filter(|p| p.cap == Cap::Wide).collect();
    for w in wide.windows(2) {
        if w[0].start()[1] > 0.7 && tooth_of(w[0]) == tooth_of(w[1]) {
            assert!(
                (w[0].end()[0] - w[1].start()[0]).abs() < 1e-9,
                "{} then {}",
                w[0].id,
                w[1].id
            );
        }
    }
    for (n, p) in wide.iter().enumerate() {
        assert_eq!(p.id, format!("r5.{n}"));
        assert_eq!(
            (p.role, p.cap, p.width, p.color),
            (Role::Fill, Cap::Wide, 0.1, r.color)
        );
    }
    // Then the outline round the comb, after the fill: thin-cap strokes cut at its corners, one
    // after another round the ring.
    let outline: Vec<&Path> = out.paths.iter().filter(|p| p.role == Role::Stroke).collect();
    assert!(outline.len() > 4, "{}", outline.len());
    for (k, o) in outline.iter().enumerate() {
        assert_eq!(
            (o.id.clone(), o.cap, o.width),
            (format!("r5.o0.{}", k + 1), Cap::Thin, 0.04)
        );
        let next = outline[(k + 1) % outline.len()];
        assert!(muralist::geom::dist(o.end(), next.start()) < 1e-4, "{}", o.id);
    }
}

/// A 2 m square turned by 0.4 rad about (3, 3).
fn tilted_square() -> Vec<Point> {
    rect(-1.0, -1.0, 1.0, 1.0)
        .into_iter()
        .map(|p| {
            let (s, c) = 0.4f64.sin_cos();
            [3.0 + p[0] * c - p[1] * s, 3.0 + p[0] * s + p[1] * c]
        })
        .collect()
}

#[test]
fn slanted_and_self_intersecting_shapes_meet_the_goals() {
    let tilted = tilted_square();
    let r = region("r1", FillRule::Nonzero, vec![tilted.clone()]);
    assert_goals("tilted square", &r, &fill(&doc_of(vec![r.clone()]), &[]).paths);
    let r = region("r1", FillRule::Nonzero, vec![circle(0.0, 0.0, 1.5, 200)]);
    assert_goals("disc", &r, &fill(&doc_of(vec![r.clone()]), &[]).paths);
    // A pentagram: nonzero fills the centre, evenodd leaves it empty. Its ten sharp corners paint
    // outside (each a fixed area), so it is drawn 5 m across to keep that within the goal.
    let star: Vec<Point> = (0..5)
        .map(|i| {
            let a = std::f64::consts::FRAC_PI_2 + i as f64 * 4.0 * std::f64::consts::PI / 5.0;
            [5.0 * a.cos(), 5.0 * a.sin()]
        })
        .collect();
    for rule in [FillRule::Nonzero, FillRule::Evenodd] {
        let r = region("r2", rule, vec![star.clone()]);
        assert_goals(
            &format!("pentagram {rule:?}"),
            &r,
            &fill(&doc_of(vec![r.clone()]), &[]).paths,
        );
    }
}

/// The combination measured on the corpus (docs/benchmarks.md, 2026-12-23): every band kept
/// inside the region (`--band 0.05`) and the boundary stroked just inside with the thin cap as
/// it paints at the standoff (`--outline --outline-width 0.04`). The tilted square and the disc,
/// fill and outline together, meet the goals with far less paint outside than the defaults.
#[test]
fn whole_bands_inside_and_an_outline_paint_slanted_edges_without_overspill() {
    let tilted = tilted_square();
    let args = ["--band", "0.0499", "--outline", "--outline-width", "0.04"];
    for (name, ring) in [("tilted square", tilted), ("disc", circle(0.0, 0.0, 1.5, 200))] {
        let r = region("r1", FillRule::Nonzero, vec![ring]);
        let d = fill(&doc_of(vec![r.clone()]), &args);
        let all: Vec<&Path> = d.paths.iter().collect();
        assert!(
            all.iter()
                .any(|p| p.role == Role::Stroke && p.cap == Cap::Thin && p.width == 0.04)
        );
        let (cov, out) = measure_refs(&r, &all);
        // Against the balanced band without an outline (the defaults until 2026-12-23).
        let old = ["--band", "0.025", "--no-outline"];
        let (_, out_default) = measure(&r, &fill(&doc_of(vec![r.clone()]), &old).paths);
        eprintln!(
            "{name}: coverage {:.2}%, outside {:.2}% (defaults: {:.2}%)",
            100.0 * cov,
            100.0 * out,
            100.0 * out_default
        );
        assert!(cov >= 0.98, "{name}: coverage {cov}");
        assert!(
            out <= 0.02 && out < out_default / 2.0,
            "{name}: outside {out} (defaults {out_default})"
        );
    }
}

#[test]
fn angle_hatches_in_that_direction_and_still_covers() {
    let r = region(
        "r0",
        FillRule::Evenodd,
        vec![rect(0.0, 0.0, 3.0, 2.0), rect(1.0, 0.5, 2.0, 1.5)],
    );
    let out = fill(&doc_of(vec![r.clone()]), &["--angle", "30"]);
    assert_goals("angle 30", &r, &out.paths);
    for p in out.paths.iter().filter(|p| p.cap == Cap::Wide) {
        let a = (p.end()[1] - p.start()[1])
            .atan2(p.end()[0] - p.start()[0])
            .to_degrees();
        let off = (a - 30.0).rem_euclid(180.0);
        // Ends written to 0.1 mm turn a line by at most atan(0.14 mm / its length).
        let tol = (2.0 * muralist::doc::ROUND_TO / p.length()).atan().to_degrees() + 1e-6;
        assert!(!(tol..=180.0 - tol).contains(&off), "{} at {a} degrees", p.id);
    }
}

#[test]
fn outline_adds_thin_strokes_inside_the_region_cut_at_its_corners() {
    let r = region(
        "r0",
        FillRule::Evenodd,
        vec![rect(0.0, 0.0, 2.0, 2.0), rect(0.5, 0.5, 1.5, 1.5)],
    );
    let out = fill(
        &doc_of(vec![r.clone()]),
        &["--outline", "--outline-width", "0.03"],
    );
    let outlines: Vec<&Path> = out.paths.iter().filter(|p| p.role == Role::Stroke).collect();
    // Two square rings, a side a stroke.
    assert_eq!(outlines.len(), 8);
    let frame = Frame::around([0.0, 0.0, 2.0, 2.0], 200.0, 0.2);
    let inside = region_mask(&frame, &r);
    let painted = paths_mask(&frame, &outlines);
    for (k, o) in outlines.iter().enumerate() {
        assert!(!o.closed && o.cap == Cap::Thin && o.width == 0.03);
        assert_eq!(o.id, format!("r0.o{}.{}", k / 4, k % 4 + 1));
        // A side (the hole's corners bevelled by the offset: a few millimetres of turn kept at
        // an end, which the drone rounds off), with no corner left in it.
        let cut = muralist::plan::corners::cut_path(&o.points, false, &Default::default());
        assert_eq!(cut.parts.len(), 1, "{:?}", o.points);
        assert!(o.length() > 1.0, "{}: {:?}", o.id, o.points);
    }
    // Offset inward by half their width: (almost) no paint outside.
    assert!(painted.and_not_count(&inside) as f64 <= 0.02 * painted.count() as f64);
    // Painted after the region's fill lines.
    let first_outline = out.paths.iter().position(|p| p.role == Role::Stroke).unwrap();
    assert!(out.paths[..first_outline].iter().all(|p| p.role == Role::Fill));
}

#[test]
fn existing_paths_follow_unknown_fields_survive_and_history_grows() {
    let mut d = doc_of(vec![region(
        "r0",
        FillRule::Nonzero,
        vec![rect(0.0, 0.0, 1.0, 1.0)],
    )]);
    d.paths.push(Path::new(
        "p0",
        Role::Stroke,
        Color::BLACK,
        Cap::Thin,
        0.02,
        vec![[0.0, 0.0], [1.0, 1.0]],
    ));
    d.extra.insert("custom".into(), json!({"a": 1}));
    d.regions[0].extra.insert("note".into(), json!("kept?"));
    let out = fill(&d, &[]);
    assert_eq!(out.paths.last().map(|p| p.id.as_str()), Some("p0"));
    assert_eq!(out.extra["custom"], json!({"a": 1}));
    assert_eq!(out.history.last().map(|h| h.tool.as_str()), Some("infill"));
    // Running again on a document without regions changes nothing but the history.
    let again = fill(&out, &[]);
    assert_eq!(again.paths, out.paths);
}

#[test]
fn bad_input_is_named_and_exits_2() {
    let cases: &[(&str, &[&str], &str)] = &[
        ("not json", &[], "not valid JSON"),
        (
            r#"{"format":"muralist/paths","version":9,"units":"m"}"#,
            &[],
            "version",
        ),
        (r#"{"format":"other","version":1,"units":"m"}"#, &[], "format"),
        (
            r##"{"format":"muralist/paths","version":1,"units":"m","regions":[{"id":"r0","color":"#000000",
               "fill_rule":"nonzero","rings":[[[0,0],[1,0],[0,0]]]}]}"##,
            &[],
            "infill: error: <stdin>: regions[0].rings: region r0 has no area",
        ),
        (
            r##"{"format":"muralist/paths","version":1,"units":"m","regions":[{"id":"r0","color":"#000000",
               "fill_rule":"nonzero","rings":[[[0,0],[1,0],[NaN,1]]]}]}"##,
            &[],
            "not valid JSON",
        ),
        (
            r#"{"format":"muralist/paths","version":1,"units":"m"}"#,
            &["--overlap", "1.5"],
            "--overlap",
        ),
        (
            r#"{"format":"muralist/paths","version":1,"units":"m"}"#,
            &["--cap-width", "0"],
            "--cap-width",
        ),
        (
            r#"{"format":"muralist/paths","version":1,"units":"m"}"#,
            &["--bogus"],
            "bogus",
        ),
    ];
    for (input, args, needle) in cases {
        let out = common::run(EXE, args, input.as_bytes());
        let err = common::stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{input} {args:?}: {err}");
        assert!(err.contains(needle), "{input}: {err}");
        assert!(out.stdout.is_empty());
    }
}

#[test]
fn a_spacing_finer_than_the_document_keeps_apart_is_refused_and_the_finest_allowed_repeats_no_line() {
    let empty = br#"{"format":"muralist/paths","version":1,"units":"m"}"#;
    for s in ["0.0001", "0.00005", "0.29mm"] {
        common::refuses(
            "infill",
            EXE,
            &["--spacing", s],
            empty,
            2,
            "m is too fine: the document stores coordinates to 0.0001 m",
        );
    }
    let out = common::run(EXE, &["--spacing", "0.0001"], empty);
    let err = common::stderr(&out);
    assert!(
        err.contains("--spacing 0.0001 m") && err.contains("use at least 0.0003 m"),
        "{err}"
    );
    // Not blamed on --spacing when the default is too fine.
    let out = common::run(EXE, &["--overlap", "0.999"], empty);
    let err = common::stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("infill: error: the default spacing of 0.100 mm") && !err.contains("--spacing 0."),
        "{err}"
    );

    // At the finest spacing, over rectangles along the hatch whose heights leave the lines less
    // than the spacing apart (0.1 mm lines had two on one height over the 0.20003 m one): no two
    // fill lines share a point once written.
    for deg in [0.0_f64, 45.0] {
        let (sin, cos) = deg.to_radians().sin_cos();
        for h in [0.1004, 0.20003, 0.30017] {
            let ring = [[0.0, 0.0], [0.3, 0.0], [0.3, h], [0.0, h]]
                .map(|[x, y]| [1.0 + x * cos - y * sin, 1.0 + x * sin + y * cos])
                .to_vec();
            let d = doc_of(vec![region("r", FillRule::Nonzero, vec![ring])]);
            let out = fill(&d, &["--spacing", "0.3mm", "--angle", &deg.to_string()]);
            let wide: Vec<&Path> = out.paths.iter().filter(|p| p.cap == Cap::Wide).collect();
            assert!(wide.len() >= 2, "{deg} deg, {h} m: {} lines", wide.len());
            let mut points: Vec<[u64; 2]> = wide
                .iter()
                .flat_map(|p| p.points.iter().map(|q| q.map(f64::to_bits)))
                .collect();
            let n = points.len();
            points.sort_unstable();
            points.dedup();
            assert_eq!(points.len(), n, "{deg} deg, {h} m: lines share points");
        }
    }
}

#[test]
fn too_many_lines_at_the_default_spacing_are_not_blamed_on_spacing() {
    // A region 60 km tall (metres taken for millimetres upstream): 1.2 million lines 5 cm apart.
    let d = doc_of(vec![region(
        "r",
        FillRule::Nonzero,
        vec![rect(0.0, 0.0, 1.0, 6e4)],
    )]);
    let input = doc::write_string(&d);
    let out = common::run(EXE, &[], input.as_bytes());
    let err = common::stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("infill: error: the default spacing of 0.050 m ")
            && err.contains("would draw about 1200000 fill lines")
            && err.contains("give a --spacing of at least 6.00e-2 m")
            && !err.contains("--spacing 0.05"),
        "{err}"
    );
    let out = common::run(EXE, &["--spacing", "0.04"], input.as_bytes());
    let err = common::stderr(&out);
    assert!(
        err.contains("infill: error: --spacing 0.04 m would draw about") && err.contains("too fine"),
        "{err}"
    );
}

#[test]
fn min_gap_joins_spans_across_hairline_gaps_only() {
    // Two 1 m squares 3 mm apart (as two abutting shapes often come out of a drawing program).
    let r = region(
        "r0",
        FillRule::Nonzero,
        vec![rect(0.0, 0.0, 1.0, 1.0), rect(1.003, 0.0, 2.003, 1.0)],
    );
    let spans_per_line = |d: &Document| {
        let wide: Vec<&Path> = d.paths.iter().filter(|p| p.cap == Cap::Wide).collect();
        let lines = wide.len();
        let across = wide
            .iter()
            .filter(|p| p.start()[0].min(p.end()[0]) < 0.9 && p.start()[0].max(p.end()[0]) > 1.1)
            .count();
        (lines, across)
    };
    // Default --min-gap 0.005: the gap is bridged, one line per scanline right across.
    let joined = fill(&doc_of(vec![r.clone()]), &[]);
    assert_eq!(spans_per_line(&joined), (19, 19));
    // --min-gap 0.001: the gap counts, two lines per scanline, none crossing it.
    let split = fill(&doc_of(vec![r.clone()]), &["--min-gap", "0.001"]);
    assert_eq!(spans_per_line(&split), (38, 0));
    assert_goals("split squares", &r, &split.paths);
}

#[test]
fn an_empty_document_passes_through() {
    let out = fill(&Document::default(), &[]);
    assert!(out.paths.is_empty() && out.regions.is_empty());
}

#[test]
fn corpus_icons_fill_to_valid_documents() {
    let Some(corpus) = common::corpus() else { return };
    let svg2paths = env!("CARGO_BIN_EXE_svg2paths");
    for name in ["github", "rust", "apple", "mozilla"] {
        let Some(icon) = common::corpus_file(&corpus, &format!("simple-icons/icons/{name}.svg")) else {
            return;
        };
        let conv = common::run(svg2paths, &["--width", "4", icon.to_str().unwrap()], b"");
        assert!(conv.status.success(), "{}", common::stderr(&conv));
        let d = doc::read_str(std::str::from_utf8(&conv.stdout).unwrap()).unwrap();
        let out = common::run_doc(EXE, &["--outline"], &conv.stdout);
        assert!(out.regions.is_empty());
        let (cov, outside) = d.regions.iter().fold((0.0, 0.0), |acc, r| {
            let mine: Vec<Path> = out
                .paths
                .iter()
                .filter(|p| p.id.starts_with(&format!("{}.", r.id)))
                .cloned()
                .collect();
            let (c, o) = measure(r, &mine);
            (
                acc.0 + c / d.regions.len() as f64,
                acc.1 + o / d.regions.len() as f64,
            )
        });
        eprintln!(
            "{name} at 4 m: coverage {:.1}%, outside {:.1}%",
            100.0 * cov,
            100.0 * outside
        );
        // Issue 10's goal under the fan: >= 98% covered, <= 2% outside (measured 99.9-100% and
        // 0-0.1% on these four).
        assert!(cov >= 0.98 && outside <= 0.02, "{name}: {cov} {outside}");
    }
}

// ---- property tests ----

fn valid_document_json() -> Value {
    json!({
        "format": "muralist/paths", "version": 1, "units": "m",
        "wall": {"width": 10.0, "height": 5.0, "origin_height": 0.5},
        "history": [{"tool": "svg2paths", "version": "0.1.0", "args": ["--width", "2"]}],
        "regions": [{"id": "r0", "color": "#2040a0", "fill_rule": "evenodd",
                     "rings": [[[0, 0], [2, 0], [2, 1], [0, 1]], [[0.5, 0.2], [0.8, 0.2], [0.8, 0.5]]]}],
        "paths": [{"id": "p0", "role": "stroke", "color": "#d03020", "cap": "thin", "width": 0.04,
                   "points": [[1.2, 3.05], [1.31, 3.07], [1.52, 3.12]],
                   "lead_in": [[0.91, 2.98], [1.2, 3.05]], "speed": 0.6,
                   "spray": {"on": 0.21, "off": 0.83, "latency": 0.15}}],
        "flights": [{"paths": [0, 1], "color": "#d03020", "paint_g": 310.0, "time_s": 412.0}]
    })
}

/// Every place in a JSON value, as a path of keys and indices.
fn places(v: &Value, here: Vec<Value>, out: &mut Vec<Vec<Value>>) {
    out.push(here.clone());
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                let mut p = here.clone();
                p.push(json!(k));
                places(c, p, out);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                let mut p = here.clone();
                p.push(json!(i));
                places(c, p, out);
            }
        }
        _ => {}
    }
}

fn at_mut<'a>(v: &'a mut Value, path: &[Value]) -> Option<&'a mut Value> {
    let mut cur = v;
    for step in path {
        cur = match step {
            Value::String(k) => cur.get_mut(k.as_str())?,
            Value::Number(i) => cur.get_mut(i.as_u64()? as usize)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn replacement() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<f64>().prop_map(|f| serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number)),
        (-1e6f64..1e6).prop_map(|f| json!(f)),
        any::<i64>().prop_map(|i| json!(i)),
        any::<u64>().prop_map(|i| json!(i)),
        "[a-z#0-9]{0,8}".prop_map(Value::String),
        Just(json!([])),
        Just(json!({})),
        Just(json!([[0, 0]])),
        Just(json!("muralist/paths")),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// The reader returns an error or a document, never panics, on mutated documents.
    #[test]
    fn the_reader_never_panics_on_mutated_documents(
        edits in prop::collection::vec((any::<prop::sample::Index>(), replacement(), 0u8..3), 1..6),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let mut v = valid_document_json();
        for (idx, new, how) in edits {
            let mut all = Vec::new();
            places(&v, vec![], &mut all);
            let target = all[idx.index(all.len())].clone();
            match how {
                0 => if let Some(slot) = at_mut(&mut v, &target) { *slot = new },
                1 => {
                    // Delete the key or element.
                    if let Some((last, parent)) = target.split_last()
                        && let Some(p) = at_mut(&mut v, parent)
                    {
                        match (p, last) {
                            (Value::Object(m), Value::String(k)) => { m.remove(k); }
                            (Value::Array(a), Value::Number(i)) => {
                                let i = i.as_u64().unwrap_or(0) as usize;
                                if i < a.len() { a.remove(i); }
                            }
                            _ => {}
                        }
                    }
                }
                _ => if let Some(slot) = at_mut(&mut v, &target) { *slot = json!([slot.clone()]) },
            }
        }
        let mut text = serde_json::to_string(&v).unwrap();
        if truncate {
            let n = cut.index(text.len() + 1);
            text = text.chars().take(n).collect();
        }
        if let Ok(d) = doc::read_str(&text) {
            prop_assert!(doc::validate(&d).is_ok());
        }
    }

    /// Infill on random polygons (often self-intersecting) never panics, and what it writes is a
    /// valid document whose lines stay within the region's bounding box.
    #[test]
    fn infill_never_panics_and_its_output_validates(
        rings in prop::collection::vec(prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0), 3..12), 1..4),
        evenodd in any::<bool>(),
        // Within ±60 degrees of horizontal (or of its reverse): steeper is refused (the fan is
        // vertical).
        angle in prop_oneof![-60.0f64..60.0, 120.0f64..240.0],
        snap in any::<bool>(),
        outline in any::<bool>(),
    ) {
        // Snapping to a 0.25 m grid makes vertices on scanlines, horizontal edges and overlaps.
        let q = |v: f64| if snap { (v * 4.0).round() / 4.0 } else { v };
        let rings: Vec<Vec<Point>> =
            rings.into_iter().map(|r| r.into_iter().map(|(x, y)| [q(x), q(y)]).collect()).collect();
        let rule = if evenodd { FillRule::Evenodd } else { FillRule::Nonzero };
        let d = doc_of(vec![region("r0", rule, rings.clone())]);
        // Only documents the reader accepts reach infill.
        prop_assume!(doc::validate(&d).is_ok());
        let opts = muralist::plan::infill::Options {
            angle: angle.to_radians(), outline, ..Default::default()
        };
        let out = match muralist::plan::infill::run(d, &opts, &mut muralist::report::Quiet) {
            Ok((out, _)) => out,
            Err(e) => {
                // The one refusal: a region whose rings all lack area.
                prop_assert!(e.exit_code() == 2 && e.to_string().contains("has no area"), "{e}");
                return Ok(());
            }
        };
        prop_assert!(doc::validate(&out).is_ok(), "{:?}", doc::validate(&out));
        let again = doc::read_str(&doc::write_string(&out));
        prop_assert!(again.is_ok());
        let b = doc::bounds_of(rings.iter().flatten()).unwrap();
        for p in &out.paths {
            prop_assert!(p.length() > 0.0);
            for q in &p.points {
                prop_assert!(q[0] >= b[0] - 1e-6 && q[0] <= b[2] + 1e-6 && q[1] >= b[1] - 1e-6 && q[1] <= b[3] + 1e-6,
                    "{} point {:?} outside {:?}", p.id, q, b);
            }
        }
    }
}
