//! End-to-end tests of the `svg2paths` binary.

use crate::common;

use common::{root, run, run_doc, stderr, temp_file};
use muralist::doc::{Color, FillRule};
use muralist::render::raster::{Frame, region_mask};

const BIN: &str = env!("CARGO_BIN_EXE_svg2paths");

fn fixture(name: &str) -> String {
    root()
        .join("tests/fixtures/svg2paths")
        .join(name)
        .display()
        .to_string()
}

fn area_m2(region: &muralist::doc::Region, px_per_m: f64) -> f64 {
    let b = muralist::doc::bounds_of(region.rings.iter().flatten()).unwrap();
    let frame = Frame::around(b, px_per_m, 0.01);
    region_mask(&frame, region).count() as f64 / (px_per_m * px_per_m)
}

#[test]
fn the_example_mural_lands_inside_its_wall_section() {
    let args = common::harbour_args(&[]);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let d = run_doc(BIN, &argv, b"");
    let b = d.bounds().unwrap();
    // 1200 x 600 canvas -> 12 m x 6 m with its bottom-left corner at (1, 1).
    assert!(b[0] >= 1.0 && b[1] >= 1.0 && b[2] <= 13.0 && b[3] <= 7.0, "{b:?}");
    assert_eq!(
        d.wall.as_ref().unwrap().background,
        Some(Color([0xf2, 0xef, 0xe9]))
    );
    assert_eq!(d.history[0].tool, "svg2paths");
    // The sun's ring is an evenodd region with a hole; the title is text turned into outlines.
    let sun = d
        .regions
        .iter()
        .find(|r| r.source.as_deref() == Some("sun"))
        .unwrap();
    assert_eq!((sun.fill_rule, sun.rings.len()), (FillRule::Evenodd, 2));
    let title = d
        .regions
        .iter()
        .find(|r| r.source.as_deref() == Some("title"))
        .unwrap();
    assert!(title.rings.len() >= 7, "HARBOUR has at least one ring per letter");
    // The waves are two strokes 10 cm wide (10 units at 1 cm per unit), wider than the 4 cm thin
    // cap: each becomes its outline, a region 10 cm thick, cut where the mural's two sections
    // meet (x = 600 units: 1 + 6 m on the wall), each over 5.5 m long.
    let half = |id: &str| {
        let r = d
            .regions
            .iter()
            .find(|r| r.source.as_deref() == Some(id))
            .unwrap_or_else(|| panic!("no region from {id}"));
        muralist::doc::bounds_of(r.rings.iter().flatten()).unwrap()
    };
    let (left, right) = (half("waves-left"), half("waves-right"));
    for b in [left, right] {
        assert!(b[2] - b[0] > 5.5, "{b:?}");
        assert!(b[3] - b[1] > 0.1, "{b:?}");
    }
    // The butt ends are square to the curve, which is not quite horizontal there: within half
    // the stroke's width of x = 7 m.
    assert!(
        (left[2] - 7.0).abs() < 0.05 && (right[0] - 7.0).abs() < 0.05,
        "{left:?} {right:?}"
    );
}

#[test]
fn holes_follow_each_fill_rule() {
    let d = run_doc(BIN, &["--scale", "0.01", &fixture("holes.svg")], b"");
    let nz = d
        .regions
        .iter()
        .find(|r| r.source.as_deref() == Some("nz"))
        .unwrap();
    let eo = d
        .regions
        .iter()
        .find(|r| r.source.as_deref() == Some("eo"))
        .unwrap();
    // The visible parts are written normalised (holes as rings, even-odd), whatever the SVG's rule.
    assert_eq!(nz.fill_rule, FillRule::Evenodd);
    assert_eq!(eo.fill_rule, FillRule::Evenodd);
    // Same-direction hole: nonzero fills it (0.16 m2), evenodd leaves it empty (0.12 m2).
    assert!((area_m2(nz, 1000.0) - 0.16).abs() < 0.003);
    assert!((area_m2(eo, 1000.0) - 0.12).abs() < 0.003);
}

#[test]
fn use_symbol_and_nested_svg_are_placed_and_scaled() {
    let d = run_doc(BIN, &["--scale", "1", &fixture("use.svg")], b"");
    // At 1 m a unit the ticks' strokes are 1 m and 2 m wide: their outlines are regions.
    assert_eq!(d.regions.len(), 3);
    let bb = |k: usize| muralist::doc::bounds_of(d.regions[k].rings.iter().flatten()).unwrap();
    let area = |k: usize| area_m2(&d.regions[k], 20.0);
    let (t0, t1) = (bb(0), bb(1));
    // The second use is twice the size: twice as wide and tall, four times the area.
    assert!(((t1[2] - t1[0]) / (t0[2] - t0[0]) - 2.0).abs() < 1e-6);
    assert!(((t1[3] - t1[1]) / (t0[3] - t0[1]) - 2.0).abs() < 1e-6);
    assert!((area(1) / area(0) - 4.0).abs() < 0.1, "{} {}", area(0), area(1));
    // Placed at (50, 50) in canvas units: x doubles from 50, y (wall, up) from 100 - 50 down.
    let c = |b: [f64; 4]| [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0];
    let (c0, c1) = (c(t0), c(t1));
    assert!((c1[0] - (50.0 + 2.0 * c0[0])).abs() < 1e-6, "{c0:?} {c1:?}");
    assert!((c1[1] - (2.0 * c0[1] - 150.0)).abs() < 1e-6, "{c0:?} {c1:?}");
    let b = bb(2);
    // The nested svg's circle: radius 4 of 10 in a 20-unit viewport at (80, 0) -> centre (90, 90).
    assert!(((b[0] + b[2]) / 2.0 - 90.0).abs() < 0.01 && ((b[1] + b[3]) / 2.0 - 90.0).abs() < 0.01);
    assert!((b[2] - b[0] - 16.0).abs() < 0.01);
}

#[test]
fn text_becomes_outlines_with_a_font_and_warns_without_one() {
    let fonts = root().join("examples/fonts").display().to_string();
    let d = run_doc(
        BIN,
        &[
            "--width",
            "2",
            "--no-system-fonts",
            "--font-dir",
            &fonts,
            &fixture("text.svg"),
        ],
        b"",
    );
    assert_eq!(d.regions.len(), 1);
    // M, U, R, A, L: the R and the A have counters, so at least 7 rings.
    assert!(d.regions[0].rings.len() >= 7);
    let out = run(
        BIN,
        &["--width", "2", "--no-system-fonts", &fixture("text.svg")],
        b"",
    );
    assert_eq!(out.status.code(), Some(0));
    assert!(stderr(&out).contains("no font found"), "{}", stderr(&out));
}

#[test]
fn hidden_content_gives_an_empty_document_and_a_warning() {
    let out = run(BIN, &["--scale", "1", &fixture("hidden.svg")], b"");
    assert_eq!(out.status.code(), Some(0));
    assert!(stderr(&out).contains("draws nothing"));
    let d = muralist::doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    assert!(d.paths.is_empty() && d.regions.is_empty());
}

#[test]
fn bad_svgs_exit_2_naming_the_file() {
    let cases: [(&str, &[u8], &str); 8] = [
        ("empty.svg", b"", "empty input"),
        ("notxml.svg", b"this is not xml", "not valid XML"),
        ("html.svg", b"<html><body/></html>", "not an SVG document"),
        ("truncated.svg", b"<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 10 10\"><rect", "not valid XML"),
        ("binary.svg", &[0xff, 0xfe, 0x00, 0x41], "not UTF-8"),
        (
            "huge.svg",
            b"<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 10 10\"><path d=\"M 0 0 L 1e30 1\" stroke=\"black\"/></svg>",
            "absurd",
        ),
        (
            "nan.svg",
            b"<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 10 10\">\n<path d=\"M 0 0 L NaN 1\" stroke=\"black\"/></svg>",
            "line 2 column 1: <path>: attribute d has the non-finite coordinate 'NaN'",
        ),
        (
            "inf.svg",
            b"<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 10 10\"><rect width=\"1e400\" height=\"1\"/></svg>",
            "non-finite coordinate '1e400'",
        ),
    ];
    for (name, bytes, want) in cases {
        let (_dir, path) = temp_file(name, bytes);
        let p = path.display().to_string();
        let out = run(BIN, &["--width", "1", &p], b"");
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.starts_with(&format!("svg2paths: error: {p}: ")),
            "{name}: {err}"
        );
        assert!(err.contains(want), "{name}: {err}");
        assert!(out.stdout.is_empty(), "{name}: nothing on stdout");
    }
}

#[test]
fn a_missing_size_is_a_usage_error() {
    let out = run(BIN, &[&fixture("holes.svg")], b"");
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--width"));
    // Sizes that are not positive name their flag.
    for (args, flag) in [
        (["--wall", "0,5"], "--wall"),
        (["--width=-2", "--tolerance=0.002"], "--width"),
        (["--scale", "0"], "--scale"),
        (["--width=1", "--tolerance=0"], "--tolerance"),
    ] {
        let out = run(BIN, &[args[0], args[1], &fixture("holes.svg")], b"");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = stderr(&out);
        assert!(
            err.starts_with("svg2paths: error: ") && err.contains(flag),
            "{args:?}: {err}"
        );
        assert!(out.stdout.is_empty());
    }
}

#[test]
fn reads_stdin_and_writes_output_files_atomically() {
    let svg = std::fs::read(fixture("holes.svg")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("paths.json");
    let o = out_path.display().to_string();
    let out = run(BIN, &["--scale", "0.01", "-o", &o, "-"], &svg);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
    let d = muralist::doc::read_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(d.regions.len(), 2);
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary file left"
    );
}

fn source<'a, T>(items: &'a [T], id: &str, get: impl Fn(&T) -> Option<&str>) -> Option<&'a T> {
    items.iter().find(|x| get(x) == Some(id))
}

#[test]
fn layer_and_id_select_parts_by_the_binary() {
    let f = fixture("layers.svg");
    let d = run_doc(BIN, &["--scale", "0.01", "--layer", "sea", &f], b"");
    assert!(source(&d.regions, "boat", |r| r.source.as_deref()).is_some());
    assert!(source(&d.paths, "wave", |p| p.source.as_deref()).is_some());
    assert!(
        source(&d.regions, "cloud", |r| r.source.as_deref()).is_none(),
        "the sky layer is left out"
    );
    let d = run_doc(
        BIN,
        &["--scale", "0.01", "--layer", "layer1", "--id", "boat", &f],
        b"",
    );
    let got: Vec<_> = d.regions.iter().filter_map(|r| r.source.as_deref()).collect();
    // Paint order, whatever the order of the flags.
    assert_eq!(got, ["cloud", "boat"]);
    assert!(d.paths.is_empty());
    // An element inside a selected layer is not drawn twice.
    let d = run_doc(
        BIN,
        &["--scale", "0.01", "--id", "boat", "--layer", "sea", &f],
        b"",
    );
    assert_eq!(d.regions.len(), 1);
    assert_eq!(d.paths.len(), 1);
    let out = run(BIN, &["--scale", "0.01", "--id", "anchor", &f], b"");
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("id 'anchor': no drawable element has this id"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn gradients_are_painted_in_their_average_colour_with_a_warning() {
    let out = run(BIN, &["--scale", "0.01", &fixture("layers.svg")], b"");
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("element 'cloud': linear gradient painted as its average colour #800080"),
        "{err}"
    );
    let d = muralist::doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    let cloud = source(&d.regions, "cloud", |r| r.source.as_deref()).unwrap();
    assert_eq!(cloud.color, Color([0x80, 0, 0x80]));
}

#[test]
fn fit_content_origin_and_wall_place_the_drawing() {
    let f = fixture("layers.svg");
    // Canvas: 200 units -> 4 m, so 2 cm per unit; bottom-left corner of the canvas at (1, 0.5).
    let d = run_doc(BIN, &["--width", "4", "--origin", "1,0.5", &f], b"");
    let boat = source(&d.regions, "boat", |r| r.source.as_deref()).unwrap();
    let b = muralist::doc::bounds_of(boat.rings.iter().flatten()).unwrap();
    // x 100..130 -> 1 + 2..2.6; y 40..60 (down from the top of a 100-unit canvas) -> 0.5 + 0.8..1.2.
    for (got, want) in b.iter().zip([3.0, 1.3, 3.6, 1.7]) {
        assert!((got - want).abs() < 1e-6, "{b:?}");
    }
    assert!(d.wall.is_none(), "no wall flags, no wall block");
    // --fit content: the drawing (x 50..150 plus the wave's 2-unit half width) is 2 m wide, and its
    // bottom-left corner sits on the origin.
    let d = run_doc(
        BIN,
        &[
            "--width",
            "2",
            "--fit",
            "content",
            "--origin",
            "1,0.5",
            "--wall",
            "6,3",
            "--background",
            "#f2efe9",
            &f,
        ],
        b"",
    );
    // 104 units (50..150 and the wave's half widths) -> 2 m. The wave, 4 units = 7.7 cm thick, is
    // wider than the thin cap: its outline is a region, with butt ends where the line ends.
    let unit = 2.0 / 104.0;
    // Coordinates are written to 0.1 mm.
    let tol = muralist::doc::ROUND_TO;
    let wave = source(&d.regions, "wave", |r| r.source.as_deref()).unwrap();
    let b = muralist::doc::bounds_of(wave.rings.iter().flatten()).unwrap();
    assert!((b[3] - b[1] - 4.0 * unit).abs() < tol, "{b:?}");
    assert!((b[0] - (1.0 + 2.0 * unit)).abs() < tol, "{b:?}");
    assert!(
        (b[1] - 0.5).abs() < tol,
        "the lowest thing sits on the origin: {b:?}"
    );
    let all = d.bounds().unwrap();
    assert!((all[2] - 1.0 - 2.0 + 2.0 * unit).abs() < tol, "{all:?}");
    let wall = d.wall.unwrap();
    assert_eq!((wall.width, wall.height), (Some(6.0), Some(3.0)));
    assert_eq!(wall.background, Some(Color([0xf2, 0xef, 0xe9])));
    // --scale sets metres per unit directly, and without a size --wall scales the canvas to it.
    let d = run_doc(BIN, &["--scale", "0.001", &f], b"");
    let b = d.bounds().unwrap();
    assert!((b[2] - b[0] - 0.1).abs() < 1e-6, "{b:?}");
    let d = run_doc(BIN, &["--wall", "8,4", &f], b"");
    let b = d.bounds().unwrap();
    assert!(
        (b[2] - b[0] - 4.0).abs() < 1e-6,
        "100 of 200 units on an 8 m wall: {b:?}"
    );
}

/// `--palette FILE` through the binary: every colour painted with its nearest can, the table
/// colour -> can -> ΔE on stderr, one grouped warning for a colour no can is near; a bad palette
/// line is bad input naming the file and the line.
#[test]
fn palette_maps_every_colour_to_its_nearest_can_with_the_table_on_stderr() {
    use muralist::plan::colour::delta_e;
    let dir = tempfile::tempdir().expect("a temporary directory");
    let svg = dir.path().join("art.svg");
    std::fs::write(
        &svg,
        r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
  <rect id="roof" width="40" height="40" fill="#e01010"/>
  <rect id="sea" x="50" width="40" height="40" fill="#1030c0"/>
  <rect id="grass" y="50" width="40" height="40" fill="#20a020"/>
  <rect id="hedge" x="50" y="50" width="20" height="20" fill="#20a020"/>
  <rect id="sun" x="80" y="80" width="10" height="10" fill="#ff9000"/>
</svg>"##,
    )
    .unwrap();
    let cans = [
        (Color([0xe8, 0x18, 0x18]), "Shock Red"),
        (Color([0x18, 0x38, 0xc8]), "Shock Blue"),
        (Color([0x20, 0xa8, 0x28]), "Shock Green"),
        (Color([0x00, 0x00, 0x00]), "Shock Black"),
    ];
    let mut text = String::from("# the crew's cans\n\n");
    for (c, name) in &cans {
        text.push_str(&format!("{c} {name}\n"));
    }
    let palette = dir.path().join("cans.txt");
    std::fs::write(&palette, &text).unwrap();
    let (svg_s, palette_s) = (svg.display().to_string(), palette.display().to_string());
    let args = ["--scale", "0.01", "--palette", &palette_s, &svg_s];

    let out = run(BIN, &args, b"");
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let d = muralist::doc::read_str(std::str::from_utf8(&out.stdout).unwrap()).unwrap();
    // The nearest can by CIEDE2000 over the whole palette, as the test sees it.
    let nearest = |c: Color| {
        cans.iter()
            .map(|&(can, name)| (can, name, delta_e(c, can)))
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .unwrap()
    };
    let art = [
        ("roof", Color([0xe0, 0x10, 0x10])),
        ("sea", Color([0x10, 0x30, 0xc0])),
        ("grass", Color([0x20, 0xa0, 0x20])),
        ("hedge", Color([0x20, 0xa0, 0x20])),
        ("sun", Color([0xff, 0x90, 0x00])),
    ];
    for (id, c) in art {
        let r = d
            .regions
            .iter()
            .find(|r| r.source.as_deref() == Some(id))
            .unwrap_or_else(|| panic!("no region from {id}"));
        assert_eq!(
            r.color,
            nearest(c).0,
            "{id}: {c} should be painted with its nearest can"
        );
    }
    // The plain cases are what a reader expects.
    assert_eq!(nearest(art[0].1).1, "Shock Red");
    assert_eq!(nearest(art[1].1).1, "Shock Blue");
    assert_eq!(nearest(art[2].1).1, "Shock Green");
    // Every painted colour is a can's.
    let can_colours: Vec<Color> = cans.iter().map(|c| c.0).collect();
    assert!(d.regions.iter().all(|r| can_colours.contains(&r.color)));

    // The table on stderr: a header, then one line per colour of the art.
    let cans_used: std::collections::BTreeSet<Color> = art.iter().map(|(_, c)| nearest(*c).0).collect();
    assert!(
        err.lines().any(|l| l
            == format!(
                "svg2paths: colours: 4 in the art, {} painted (nearest can, CIEDE2000)",
                cans_used.len()
            )),
        "{err}"
    );
    for (_, c) in art {
        let (can, name, de) = nearest(c);
        let row = format!("svg2paths:   {c} -> {can} '{name}'  ΔE {de:.1}  ");
        assert_eq!(
            err.lines().filter(|l| l.starts_with(&row)).count(),
            1,
            "one row {row:?} in: {err}"
        );
    }
    // The sun's orange has no can within the default ΔE 5: one warning names it and its element.
    let (_, sun_can, sun_de) = nearest(art[4].1);
    assert!(sun_de > 5.0, "the test needs a far colour: {sun_de}");
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("no can of the palette"))
        .collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert_eq!(
        warnings[0],
        format!(
            "svg2paths: warning: {svg_s}: 1 colour(s) with no can of the palette within ΔE 5.0 \
             (--max-delta-e), painted with the nearest: #ff9000 -> '{sun_can}' (ΔE {sun_de:.1}) in \
             element 'sun'"
        )
    );

    // A bad line: exit 2, the palette file and the line named, nothing on stdout.
    std::fs::write(&palette, format!("{text}#12345 Short Blue\n")).unwrap();
    let out = run(BIN, &args, b"");
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with(&format!(
            "svg2paths: error: {palette_s}: line 7: '#12345' is not a colour"
        )),
        "{err}"
    );
    assert!(out.stdout.is_empty());
    // A can without a name, likewise.
    std::fs::write(&palette, format!("{text}#123456\n")).unwrap();
    let out = run(BIN, &args, b"");
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("{palette_s}: line 7: the can #123456 has no name")),
        "{err}"
    );
}
