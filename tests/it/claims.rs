//! Claims of docs/tools/*.md that no tool's own tests pinned (docs/testing.md maps every claim
//! to its test): each test names the page and the claim it holds the tool to.

use crate::common::{run, stderr, temp_file};
use serde_json::{Value, json};

fn doc(paths: Value) -> Value {
    json!({"format": "muralist/paths", "version": 1, "units": "m",
           "wall": {"width": 10.0, "height": 6.0, "origin_height": 0.0, "background": "#ffffff"},
           "paths": paths})
}

fn stroke(id: &str, color: &str, points: Value) -> Value {
    json!({"id": id, "role": "stroke", "color": color, "cap": "thin", "width": 0.02,
           "points": points})
}

/// Runs `exe` on `input`, expecting success; returns stdout as JSON and stderr.
fn ok(exe: &str, args: &[&str], input: &Value) -> (Value, String) {
    let out = run(exe, args, input.to_string().as_bytes());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
    let v = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (v, err)
}

/// split-corners.md: "The summary on stderr: `N stroke path(s) in, M out: C cut(s) in P
/// path(s), J join(s) making K path(s), D dropped`", and the warning counting paths that keep
/// an uncut sharp turn, naming them.
#[test]
fn split_corners_summarises_and_names_the_paths_that_keep_a_sharp_turn() {
    let input = doc(json!([
        // A square: cut at its four corners.
        stroke("sq", "#000000", json!([[1, 1], [2, 1], [2, 2], [1, 2], [1, 1]])),
        // A right angle 2 cm from the end: kept (a cut there would make a crumb).
        stroke("hook", "#000000", json!([[4, 1], [5, 1], [5, 1.02]])),
    ]));
    let (out, err) = ok(env!("CARGO_BIN_EXE_split-corners"), &[], &input);
    let last = err.lines().last().unwrap_or_default();
    assert_eq!(
        last,
        "split-corners: 2 stroke path(s) in, 5 out: 4 cut(s) in 1 path(s), 0 join(s) making 0 path(s), 0 dropped",
        "{err}"
    );
    assert!(
        err.contains("split-corners: warning: 1 stroke path(s) keep a turn sharper than 22.9 degrees")
            && err.contains("the drone will round it off: hook"),
        "{err}"
    );
    assert_eq!(out["paths"].as_array().map(Vec::len), Some(5));
}

/// extend-paths.md: a lead that would leave the flyable area is bent along its edge "Either way
/// a warning names the path, e.g. `p12: lead_in bent along the minimum height above ground to
/// stay in the flyable area`", and the summary counts it as adjusted.
#[test]
fn extend_paths_names_a_bent_lead_and_counts_it_in_its_summary() {
    // Rising at about 27 degrees from 0.6 m: the 0.3 m lead-in would end 0.47 m above ground.
    let input = doc(json!([stroke("p12", "#000000", json!([[1.0, 0.6], [2.0, 1.1]]))]));
    let (out, err) = ok(env!("CARGO_BIN_EXE_extend-paths"), &[], &input);
    assert!(
        err.contains("extend-paths: warning: p12: lead_in bent along the minimum height above ground to stay in the flyable area"),
        "{err}"
    );
    assert!(
        err.contains("extend-paths: 1 path(s) given 0.300 m leads (1 path(s) adjusted)"),
        "{err}"
    );
    let lead = out["paths"][0]["lead_in"].as_array().unwrap();
    assert!(
        lead.iter().all(|p| p[1].as_f64().unwrap() >= 0.5 - 1e-9),
        "the lead stays at the minimum height: {lead:?}"
    );
}

/// erase.md: "At least one of `--segments` and `--box` is needed (exit 2 otherwise)", "A
/// segment naming a path that is itself an `erase` path gets a warning", and "The summary on
/// stderr: `N eraser paths`".
#[test]
fn erase_needs_a_list_or_a_box_warns_of_a_patch_of_a_patch_and_counts_its_paths() {
    let exe = env!("CARGO_BIN_EXE_erase");
    let mut patch = stroke("e0", "#ffffff", json!([[1, 1], [2, 1]]));
    patch["role"] = json!("erase");
    let input = doc(json!([stroke("p0", "#000000", json!([[1, 2], [2, 2]])), patch]));
    let out = run(exe, &[], input.to_string().as_bytes());
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).starts_with("erase: error: "), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
    let (_dir, list) = temp_file("bad.txt", b"p0\ne0 0.2 0.4\n");
    let (out, err) = ok(exe, &["--segments", list.to_str().unwrap()], &input);
    assert!(err.contains("path e0 is itself an eraser patch"), "{err}");
    assert_eq!(err.lines().last(), Some("erase: 2 eraser paths"), "{err}");
    assert_eq!(out["paths"].as_array().map(Vec::len), Some(2));
}

/// plan-spray.md: "When a colour comes back after another one ... a warning says how many
/// colour runs there are", "Existing `speed`, `spray` and `flights` are replaced", and
/// `spray.close_latency` is "always written".
#[test]
fn plan_spray_warns_of_a_colour_that_comes_back_and_replaces_old_plans() {
    let mut old = stroke("a", "#aa0000", json!([[1, 2], [2, 2]]));
    old["speed"] = json!(9.0);
    old["spray"] = json!({"on": 0.0, "off": 0.5, "latency": 0.9});
    let mut input = doc(json!([
        old,
        stroke("b", "#0000aa", json!([[1, 3], [2, 3]])),
        stroke("c", "#aa0000", json!([[1, 4], [2, 4]])),
    ]));
    input["flights"] = json!([{"paths": [0, 3], "color": "#aa0000", "paint_g": 1.0, "time_s": 1.0}]);
    // (The old flight is stale: three colours in one flight; the reader drops it, as format.md says.)
    let (out, err) = ok(env!("CARGO_BIN_EXE_plan-spray"), &[], &input);
    assert!(err.contains("2 colours come in 3 runs"), "{err}");
    let paths = out["paths"].as_array().unwrap();
    assert_eq!(paths[0]["speed"], 0.6, "the default --speed replaces the old one");
    for p in paths {
        assert_eq!(p["spray"]["latency"], 0.15, "{p}");
        assert_eq!(p["spray"]["close_latency"], 0.15, "{p}");
    }
    let flights = out["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 3, "one flight per colour run: {flights:?}");
}

/// score.md: "non-positive `--max-offset`, `--max-gap` or `--px-per-m` exit 2".
#[test]
fn score_refuses_non_positive_limits() {
    let (_dir, log) = temp_file("paint.jsonl", b"");
    let log = log.to_str().unwrap();
    let input = doc(json!([stroke("p0", "#000000", json!([[1, 2], [2, 2]]))]));
    for flag in ["--max-offset", "--max-gap", "--px-per-m"] {
        for v in ["0", "-1"] {
            let out = run(
                env!("CARGO_BIN_EXE_score"),
                &["--paint-log", log, flag, v],
                input.to_string().as_bytes(),
            );
            let err = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{flag} {v}: {err}");
            assert!(
                err.starts_with("score: error: ") && err.contains(flag),
                "{flag} {v}: {err}"
            );
        }
    }
}

/// preview.md: "The summary on stderr: `W x H px at K px/m, N path(s), L label(s)`", and "An
/// empty document gives a small blank preview and the warning `the document draws nothing`".
#[test]
fn preview_summarises_its_image_and_warns_of_an_empty_one() {
    let exe = env!("CARGO_BIN_EXE_preview");
    let input = doc(json!([stroke("p0", "#000000", json!([[1, 2], [2, 2]]))]));
    let out = run(exe, &["--px-per-m", "50"], input.to_string().as_bytes());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let last = err.lines().last().unwrap_or_default();
    let rest = last.strip_prefix("preview: ").unwrap_or_else(|| panic!("{err}"));
    let (size, rest) = rest
        .split_once(" px at 50.0 px/m, ")
        .unwrap_or_else(|| panic!("{err}"));
    assert!(size.split(" x ").all(|n| n.parse::<u32>().is_ok()), "{last}");
    assert!(
        rest.starts_with("1 path(s), ") && rest.ends_with(" label(s)"),
        "{last}"
    );
    let empty = json!({"format": "muralist/paths", "version": 1, "units": "m"});
    let out = run(exe, &[], empty.to_string().as_bytes());
    assert_eq!(out.status.code(), Some(0));
    assert!(
        stderr(&out).contains("warning: the document draws nothing"),
        "{}",
        stderr(&out)
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("<svg"));
}

/// svg2paths.md: `--real-size` is "Not with `--fit content`"; "a broken SVGZ" and, with
/// `--strict`, content outside `--wall` exit 2 naming the problem.
#[test]
fn svg2paths_refuses_real_size_with_fit_content_a_broken_svgz_and_strict_overflow() {
    let exe = env!("CARGO_BIN_EXE_svg2paths");
    let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" width="3000mm" height="1000mm" viewBox="0 0 300 100"><path id="long" d="M0 50 L300 50" stroke="blue"/></svg>"#;
    let cases: [(&[&str], &[u8], &str); 3] = [
        (
            &["--real-size", "--fit", "content", "-"],
            svg,
            "--real-size gives the canvas's size: it does not go with --fit content",
        ),
        (
            &["--width", "1", "-"],
            &[0x1f, 0x8b, 0x08, 0x00, 1, 2, 3],
            "not a valid SVGZ (gzip) file",
        ),
        (&["--real-size", "--wall", "2,2", "--strict", "-"], svg, "long"),
    ];
    for (args, stdin, want) in cases {
        crate::common::refuses("svg2paths", exe, args, stdin, 2, want);
    }
    // Without --strict the same overflow is a warning naming the element.
    let out = run(exe, &["--real-size", "--wall", "2,2", "-"], svg);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stderr(&out).contains("long"), "{}", stderr(&out));
}

/// README and docs/testing.md: "progress (indicatif, stderr, hidden when not a terminal)", shown
/// after half a second of work. infill on 3,000 round regions works for seconds in a debug
/// build: on a terminal (a pseudo-terminal, tests/fly_pty.py) its bar appears; with stderr a
/// pipe, no bar is drawn.
#[cfg(unix)]
#[test]
fn the_progress_bar_shows_on_a_terminal_and_not_in_a_pipe() {
    use std::process::Command;
    let regions: Vec<Value> = (0..3000)
        .map(|i| {
            let (cx, cy) = (f64::from(i % 60) * 0.5 + 0.25, f64::from(i / 60) * 0.5 + 0.25);
            let ring: Vec<Value> = (0..32)
                .map(|k| {
                    let a = std::f64::consts::TAU * f64::from(k) / 32.0;
                    json!([cx + 0.2 * a.cos(), cy + 0.2 * a.sin()])
                })
                .collect();
            json!({"id": format!("r{i}"), "color": "#000000", "fill_rule": "nonzero", "rings": [ring]})
        })
        .collect();
    let input =
        json!({"format": "muralist/paths", "version": 1, "units": "m", "regions": regions, "paths": []});
    let (dir, file) = temp_file("regions.json", input.to_string().as_bytes());
    let out_file = dir.path().join("filled.json");
    let args = ["-o", out_file.to_str().unwrap(), file.to_str().unwrap()];
    let script = crate::common::root().join("tests/fly_pty.py");
    let python = std::env::var("MURALIST_TEST_PYTHON").unwrap_or_else(|_| "python3".into());
    let tty = Command::new(&python)
        .arg(&script)
        .arg("--")
        .arg(env!("CARGO_BIN_EXE_infill"))
        .args(args)
        .output();
    let tty = match tty {
        Ok(o) => o,
        Err(e) => return crate::common::skip(&format!("{python} does not run: {e}")),
    };
    let text = String::from_utf8_lossy(&tty.stdout);
    assert_eq!(tty.status.code(), Some(0), "{text}");
    assert!(
        text.contains("infill: filling regions [") && text.contains("/3000"),
        "no progress bar on the terminal: {text}"
    );
    let piped = run(env!("CARGO_BIN_EXE_infill"), &args, b"");
    let err = stderr(&piped);
    assert_eq!(piped.status.code(), Some(0), "{err}");
    assert!(
        !err.contains("filling regions [") && !err.contains("/3000"),
        "a bar in a pipe: {err}"
    );
    assert!(err.contains("3000 region(s) filled"), "{err}");
}
