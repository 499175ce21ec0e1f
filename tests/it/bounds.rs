//! Bounded by design: no option or input makes a tool exhaust the machine or flood stderr, and an
//! interrupted tool leaves no temporary file behind. Regression tests named after the blow-ups
//! of issue 11.

use crate::common::{self, run, stderr, temp_file};
use std::time::{Duration, Instant};

const SVG2PATHS: &str = env!("CARGO_BIN_EXE_svg2paths");

#[test]
fn a_dash_pattern_of_a_hundred_thousandth_of_a_unit_is_one_warning_not_five_million() {
    // The 194-byte SVG of the issue: one 100-unit line dashed every 0.00001 units.
    let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><path id="l" d="M0 50 L100 50" stroke="black" stroke-width="2" stroke-dasharray="0.00001 0.00001"/></svg>"#;
    let t = Instant::now();
    let out = run(SVG2PATHS, &["--width", "10", "-"], svg);
    assert!(t.elapsed() < Duration::from_secs(10), "took {:?}", t.elapsed());
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let err = stderr(&out);
    assert_eq!(err.lines().filter(|l| l.contains("warning")).count(), 1, "{err}");
    assert!(
        err.contains("5000000 dashes") && err.contains("painted as a solid line"),
        "{err}"
    );
    // Painted solid: a 0.2 m wide stroke, so its outline, one region 10 m long.
    let d = muralist::doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    let b = d.bounds().unwrap();
    assert!((b[2] - b[0] - 10.0).abs() < 1e-3, "{b:?}");
}

#[test]
fn a_tolerance_finer_than_the_written_coordinates_is_refused_at_once() {
    // A nanometre took 22 s and wrote 60 MB for a 12 m mural; coordinates are written to 0.1 mm.
    let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><circle cx="50" cy="50" r="40" fill="black"/></svg>"#;
    let t = Instant::now();
    let out = run(SVG2PATHS, &["--width", "12", "--tolerance", "1e-9", "-"], svg);
    assert!(t.elapsed() < Duration::from_secs(5), "took {:?}", t.elapsed());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("svg2paths: error: --tolerance 0.000000001 m is finer than 0.00005 m"),
        "{err}"
    );
    // The finest allowed works: the outline is within it of usvg's four-cubic circle (which
    // itself departs from the true circle by 0.027 % of the radius).
    let out = run(SVG2PATHS, &["--width", "12", "--tolerance", "0.05mm", "-"], svg);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let d = muralist::doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    let ring = &d.regions[0].rings[0];
    let worst = ring
        .iter()
        .map(|p| (((p[0] - 6.0).powi(2) + (p[1] - 6.0).powi(2)).sqrt() - 4.8).abs())
        .fold(0.0, f64::max);
    assert!(worst < 4.8 * 2.8e-4 + 5e-5 + 5e-5, "{worst}");
    assert!(ring.len() > 500, "{} points", ring.len());
}

#[test]
fn two_thousand_dots_in_an_svg_print_a_few_lines_not_two_thousand() {
    // 2000 dots (zero-length strokes) in one SVG: three shown, then one line counting the rest.
    let mut svg = String::from(r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">"#);
    for i in 0..2000 {
        svg.push_str(&format!(r#"<path id="d{i}" d="M1 1 L1 1" stroke="black"/>"#));
    }
    svg.push_str(r#"<path d="M0 0 L10 10" stroke="black"/></svg>"#);
    let out = run(SVG2PATHS, &["--width", "1", "-"], svg.as_bytes());
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let err = stderr(&out);
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains(": warning: ")).collect();
    assert!(warnings.len() <= 8, "{err}");
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("a zero-length stroke (a dot) was skipped") && w.contains("2000 in all")),
        "{err}"
    );
}

#[test]
fn the_terminal_reporter_shows_three_of_a_kind_then_counts() {
    // A thousand leads shortened at the wall's edge, one warning each in the library.
    let mut paths = Vec::new();
    for i in 0..1000 {
        let y = 1.0 + i as f64 * 0.004;
        paths.push(format!(
            r##"{{"id":"p{i}","role":"stroke","color":"#000000","cap":"thin","width":0.02,"points":[[0.1,{y}],[1.0,{y}]]}}"##
        ));
    }
    let doc = format!(
        r#"{{"format":"muralist/paths","version":1,"units":"m","wall":{{"width":5,"height":6}},"paths":[{}]}}"#,
        paths.join(",")
    );
    let out = run(env!("CARGO_BIN_EXE_extend-paths"), &[], doc.as_bytes());
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let err = stderr(&out);
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains(": warning: ")).collect();
    assert_eq!(warnings.len(), 4, "{err}");
    assert!(
        warnings[0].starts_with("extend-paths: warning: p0: lead_in shortened"),
        "{err}"
    );
    assert_eq!(
        warnings[3],
        "extend-paths: warning: lead shortened at the edge of the flyable area: 997 more (p3, p4, p5, p6, p7, ...)"
    );
}

#[test]
fn infill_with_a_micrometre_spacing_is_refused_before_it_allocates() {
    let doc = br##"{"format":"muralist/paths","version":1,"units":"m","regions":[{"id":"r0","color":"#000000","fill_rule":"nonzero","rings":[[[0,0],[10,0],[10,10],[0,10]]]}]}"##;
    let t = Instant::now();
    let out = run(env!("CARGO_BIN_EXE_infill"), &["--spacing", "1e-6"], doc);
    assert!(t.elapsed() < Duration::from_secs(5), "took {:?}", t.elapsed());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("infill: error: ") && err.contains("--spacing") && err.contains("too fine"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn erase_over_a_city_sized_box_or_with_hair_thin_strokes_is_refused_before_it_allocates() {
    // Each took 5 GB to 200 GB (an abort) before: one stroke per box_width of the box's height.
    let doc = br##"{"format":"muralist/paths","version":1,"units":"m","wall":{"background":"#ffffff"},"paths":[]}"##;
    let erase = env!("CARGO_BIN_EXE_erase");
    let t = Instant::now();
    let out = run(erase, &["--box", "0,0,10,6", "--box-width", "1e-6"], doc);
    assert!(t.elapsed() < Duration::from_secs(5), "took {:?}", t.elapsed());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("erase: error: --box: covering the boxes would take 7575000 strokes")
            && err.contains("--box-width"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
    let out = run(erase, &["--box", "0,0,1e9,1e9"], doc);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("1e9 is more than 100 km: check the unit"), "{err}");
    // 50 km high is a length, but no patch.
    let out = run(erase, &["--box", "0,0,1,50000"], doc);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    // A box on a real wall: its strokes cover it, edge to edge with the margin.
    let out = run(erase, &["--box", "1,1,2,1.5"], doc);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let patch = muralist::doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    let b = patch.bounds().unwrap();
    assert!((b[0] - 0.97).abs() < 1e-9 && (b[2] - 2.03).abs() < 1e-9, "{b:?}");
    assert!(patch.paths.len() >= 4, "{}", patch.paths.len());
}

#[test]
fn preview_with_a_huge_label_size_is_a_usage_error_not_an_abort() {
    let doc = br##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"p","role":"stroke","color":"#000000","cap":"thin","width":0.02,"points":[[0,0],[1,0]]}]}"##;
    let out = run(env!("CARGO_BIN_EXE_preview"), &["--label-size", "1e6"], doc);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.starts_with("preview: error: --label-size"), "{err}");
    // The largest label allowed still gives an image within the size limits.
    let out = run(
        env!("CARGO_BIN_EXE_preview"),
        &["--label-size", "400", "--px-per-m", "1e5"],
        doc,
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let svg = String::from_utf8(out.stdout).unwrap();
    let width = common::attr_number(&svg, "width");
    assert!(width <= muralist::render::preview::MAX_SIDE_PX, "{width}");
}

/// Sends `signal` to a running tool that writes `-o` in `dir`, and checks that it exits 130 and
/// leaves nothing in `dir`.
#[cfg(unix)]
fn interrupt_leaves_no_temporary(signal: &str) {
    use std::process::{Command, Stdio};
    // A document big enough that sort-paths --objective travel works for seconds on it, even
    // on a fast machine (3000 paths converged in under 0.7 s on an idle one).
    let mut paths = Vec::new();
    for i in 0..20_000 {
        let (x, y) = ((i * 7919 % 997) as f64 * 0.01, (i * 104_729 % 991) as f64 * 0.01);
        paths.push(format!(
            r##"{{"id":"p{i}","role":"stroke","color":"#000000","cap":"thin","width":0.02,"points":[[{x},{y}],[{},{y}]]}}"##,
            x + 0.05
        ));
    }
    let doc = format!(
        r#"{{"format":"muralist/paths","version":1,"units":"m","paths":[{}]}}"#,
        paths.join(",")
    );
    let (dir, input) = temp_file("in.json", doc.as_bytes());
    let out_dir = tempfile::tempdir().unwrap();
    let target = out_dir.path().join("sorted.json");
    let child = Command::new(env!("CARGO_BIN_EXE_sort-paths"))
        .args(["--objective", "travel", "--improve-seconds", "30", "-o"])
        .arg(&target)
        .arg(&input)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = child;
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        child.try_wait().unwrap().is_none(),
        "sort-paths finished before the signal: the test needs a bigger document"
    );
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("sort-paths: interrupted"),
        "{}",
        stderr(&out)
    );
    let left: Vec<_> = std::fs::read_dir(out_dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    drop(dir);
}

/// A batch's commit and the interrupt handler's clean-up racing in one process: the clean-up
/// waits for the renames, so the batch lands whole or (clean-up first) not at all, never in
/// part. (This test binary writes no other files through `muralist::atomic`, whose clean-up is
/// process-wide.)
#[test]
fn an_interrupt_during_a_commit_leaves_all_the_files_or_none() {
    for round in 0..20 {
        let dir = tempfile::tempdir().unwrap();
        let mut b = muralist::atomic::Batch::new();
        let targets: Vec<_> = (0..200).map(|i| dir.path().join(format!("f{i}.json"))).collect();
        for t in &targets {
            b.add(t, b"{}").unwrap();
        }
        let cleaner = std::thread::spawn(muralist::atomic::remove_temporaries);
        let committed = b.commit().is_ok();
        cleaner.join().unwrap();
        let there = targets.iter().filter(|t| t.exists()).count();
        assert!(
            (committed && there == 200) || (!committed && there == 0),
            "round {round}: committed {committed}, {there} of 200 files in place"
        );
        let stray = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(".muralist-"))
            .count();
        assert_eq!(stray, 0, "round {round}: temporaries left");
    }
}

#[cfg(unix)]
#[test]
fn sigint_and_sigterm_leave_no_temporary_file() {
    interrupt_leaves_no_temporary("-INT");
    interrupt_leaves_no_temporary("-TERM");
}

#[test]
fn plan_spray_checks_its_outputs_before_the_work_and_writes_both_or_neither() {
    let doc = br##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"p","role":"stroke","color":"#000000","cap":"thin","width":0.02,"points":[[1,1],[2,1]]}]}"##;
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    // The summary's directory does not exist: refused before the work (a usage error naming the
    // flag), neither file appears.
    let bad = dir.path().join("no/such/dir/summary.json");
    let out = run(
        env!("CARGO_BIN_EXE_plan-spray"),
        &[
            "-o",
            plan.to_str().unwrap(),
            "--json-summary",
            bad.to_str().unwrap(),
        ],
        doc,
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("plan-spray: error: --json-summary ") && err.contains("does not exist"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing written"
    );
    // The plan's target is a directory: refused, the summary not written either.
    let summary = dir.path().join("summary.json");
    let out = run(
        env!("CARGO_BIN_EXE_plan-spray"),
        &[
            "-o",
            dir.path().to_str().unwrap(),
            "--json-summary",
            summary.to_str().unwrap(),
        ],
        doc,
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("-o ") && err.contains("is a directory"), "{err}");
    assert!(!summary.exists(), "the summary waits for the plan");
    // Both fine: both written.
    let out = run(
        env!("CARGO_BIN_EXE_plan-spray"),
        &[
            "-o",
            plan.to_str().unwrap(),
            "--json-summary",
            summary.to_str().unwrap(),
        ],
        doc,
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(plan.exists() && summary.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "no temporary left"
    );
    common::root(); // the helpers stay in use
}

#[test]
fn every_planning_stage_checks_its_output_before_reading_its_input() {
    // A missing directory for -o is reported before the input is read (the input here is not
    // even JSON), so a long run never ends in "cannot write".
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/out.json").display().to_string();
    for bin in [
        env!("CARGO_BIN_EXE_svg2paths"),
        env!("CARGO_BIN_EXE_split-corners"),
        env!("CARGO_BIN_EXE_infill"),
        env!("CARGO_BIN_EXE_sort-paths"),
        env!("CARGO_BIN_EXE_extend-paths"),
        env!("CARGO_BIN_EXE_plan-spray"),
    ] {
        // svg2paths needs the art's size first (a usage check of the options alone).
        let mut args = vec!["-o", missing.as_str()];
        if bin.ends_with("svg2paths") {
            args.extend(["--width", "1"]);
        }
        let out = run(bin, &args, b"not json");
        let err = stderr(&out);
        let name = std::path::Path::new(bin)
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.starts_with(&format!("{name}: error: -o ")) && err.contains("does not exist"),
            "{name}: {err}"
        );
    }
}

#[test]
fn sim_checks_every_output_path_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap().to_string();
    let missing = dir.path().join("no/such/paint.jsonl").display().to_string();
    for (flag, value, want) in [
        ("--paint-log", d.as_str(), "is a directory"),
        ("--trace", d.as_str(), "is a directory"),
        ("--summary-json", missing.as_str(), "does not exist"),
        ("--wall-png", d.as_str(), "is a directory"),
    ] {
        let t = Instant::now();
        let out = run(
            env!("CARGO_BIN_EXE_sim"),
            &["--listen", "udpin:127.0.0.1:0", "--duration", "30", flag, value],
            b"",
        );
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{flag}: {err}");
        assert!(
            err.starts_with(&format!("sim: error: {flag} ")) && err.contains(want),
            "{flag}: {err}"
        );
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "{flag}: refused before the run"
        );
    }
}

#[test]
fn sim_refuses_a_nanosecond_step_and_keeps_its_wall_image_within_64_megapixels() {
    // --dt 1e-9 allocated 5 GB (the airframe's delay line) and aborted.
    let sim = env!("CARGO_BIN_EXE_sim");
    let t = Instant::now();
    let out = run(
        sim,
        &["--listen", "udpin:127.0.0.1:0", "--duration", "1", "--dt", "1e-9"],
        b"",
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("sim: error: --dt 0.000000001 s is below 0.0001 s"),
        "{err}"
    );
    assert!(t.elapsed() < Duration::from_secs(5), "took {:?}", t.elapsed());
    // A 20 m x 10 m wall at a million pixels a metre: drawn smaller, not 1 GB.
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("wall.png");
    let out = run(
        sim,
        &[
            "--listen",
            "udpin:127.0.0.1:0",
            "--duration",
            "0.1",
            "--speedup",
            "10",
            "--wall-bounds",
            "0,0,20,10",
            "--px-per-m",
            "1e6",
            "--wall-png",
            png.to_str().unwrap(),
        ],
        b"",
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let (w, h) = (
        u32::from_be_bytes(bytes[16..20].try_into().unwrap()) as f64,
        u32::from_be_bytes(bytes[20..24].try_into().unwrap()) as f64,
    );
    assert!(w * h <= 64.1e6 && w * h > 60e6, "{w} x {h}");
    assert!((w / h - 2.0).abs() < 0.01, "{w} x {h}: the wall's shape");
}

#[test]
fn sim_refuses_a_billion_glints_before_it_renders() {
    // --glints 1e9 allocated 32 GB and aborted.
    let dir = tempfile::tempdir().unwrap();
    let sensors = dir.path().join("sensors");
    let t = Instant::now();
    let out = run(
        env!("CARGO_BIN_EXE_sim"),
        &[
            "--listen",
            "udpin:127.0.0.1:0",
            "--duration",
            "0.1",
            "--sensors",
            "real",
            "--sensors-dir",
            sensors.to_str().unwrap(),
            "--glints",
            "1000000000",
        ],
        b"",
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("sim: error: --glints 1000000000 is more than 1000"),
        "{err}"
    );
    assert!(t.elapsed() < Duration::from_secs(5), "took {:?}", t.elapsed());
}

#[test]
fn preview_writes_its_png_and_svg_together_or_neither() {
    let doc = br##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"p","role":"stroke","color":"#000000","cap":"thin","width":0.02,"points":[[0,0],[1,0]]}]}"##;
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("p.png");
    let svg = dir.path().join("p.svg");
    let nowhere = dir.path().join("no/such/p.svg");
    let exe = env!("CARGO_BIN_EXE_preview");
    // The SVG cannot be written: no PNG either, and nothing is drawn first.
    let out = run(
        exe,
        &["--png", png.to_str().unwrap(), "-o", nowhere.to_str().unwrap()],
        doc,
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("preview: error: -o ") && err.contains("does not exist"),
        "{err}"
    );
    assert!(!png.exists(), "a PNG without its SVG");
    // Both can: both are there.
    let out = run(
        exe,
        &["--png", png.to_str().unwrap(), "-o", svg.to_str().unwrap()],
        doc,
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}");
}
