//! The contract every tool keeps, checked for all of them at once (one table, as vpype does):
//! what it does on an empty document, a wrong version, broken JSON, a zero-length path and a
//! duplicate id, that unknown fields survive it, that a missing file is bad input, and the
//! conventions every tool shares (one `--version` format, `TOOL: error: ...` for every error,
//! clap's included). A new tool gets a row in [`tools`] (or its own rows, as svg2paths).

use crate::common;

use common::{run, stderr, temp_file};
use serde_json::{Value, json};

/// What a tool writes on stdout.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Writes {
    /// A path document built from its input: keeps the input's paths and their fields.
    Document,
    /// A new document (an eraser patch): keeps the input's top-level fields and wall, not paths.
    Patch,
    /// Something else (an SVG, a score report) or nothing.
    Other,
}

/// A tool that reads a path document: its binary, the arguments it needs, how it takes the
/// document (a positional file, or after a flag), and what it writes.
struct Tool {
    name: &'static str,
    exe: &'static str,
    args: Vec<String>,
    input_flag: Option<&'static str>,
    writes: Writes,
}

/// Files some tools need besides the document: an empty segment list and an empty paint log.
fn fixtures() -> &'static std::path::Path {
    static DIR: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let d = tempfile::tempdir().expect("a temporary directory");
        std::fs::write(d.path().join("none.txt"), "# nothing wrong\n").unwrap();
        std::fs::write(d.path().join("paint.jsonl"), "").unwrap();
        d
    })
    .path()
}

fn tool(name: &'static str, exe: &'static str, args: &[&str], writes: Writes) -> Tool {
    Tool {
        name,
        exe,
        args: args.iter().map(|s| s.to_string()).collect(),
        input_flag: None,
        writes,
    }
}

/// Every tool that reads a path document. (`svg2paths`, which reads SVG, has its own rows below.)
fn tools() -> Vec<Tool> {
    let f = fixtures();
    let segments = f.join("none.txt").display().to_string();
    let log = f.join("paint.jsonl").display().to_string();
    vec![
        tool(
            "split-corners",
            env!("CARGO_BIN_EXE_split-corners"),
            &[],
            Writes::Document,
        ),
        tool("infill", env!("CARGO_BIN_EXE_infill"), &[], Writes::Document),
        tool(
            "sort-paths",
            env!("CARGO_BIN_EXE_sort-paths"),
            &[],
            Writes::Document,
        ),
        tool(
            "extend-paths",
            env!("CARGO_BIN_EXE_extend-paths"),
            &[],
            Writes::Document,
        ),
        tool(
            "plan-spray",
            env!("CARGO_BIN_EXE_plan-spray"),
            &[],
            Writes::Document,
        ),
        tool("select", env!("CARGO_BIN_EXE_select"), &[], Writes::Document),
        tool("inspect", env!("CARGO_BIN_EXE_inspect"), &[], Writes::Other),
        tool("preview", env!("CARGO_BIN_EXE_preview"), &[], Writes::Other),
        tool(
            "erase",
            env!("CARGO_BIN_EXE_erase"),
            &["--segments", &segments, "--color", "#ffffff"],
            Writes::Patch,
        ),
        tool(
            "score",
            env!("CARGO_BIN_EXE_score"),
            &["--paint-log", &log],
            Writes::Other,
        ),
        Tool {
            input_flag: Some("--plan"),
            ..tool(
                "sim",
                env!("CARGO_BIN_EXE_sim"),
                &[
                    "--listen",
                    "udpin:127.0.0.1:0",
                    "--duration",
                    "0.05",
                    "--speedup",
                    "50",
                ],
                Writes::Other,
            )
        },
        // fly reads the plan before it opens the link: bad documents never reach a vehicle
        // (port 9, discard, is never flown to).
        tool(
            "fly",
            env!("CARGO_BIN_EXE_fly"),
            &["--connect", "udpout:127.0.0.1:9", "--yes", "--no-log"],
            Writes::Other,
        ),
    ]
}

/// Every tool, for the conventions that do not depend on the input.
fn all_tools() -> Vec<(&'static str, &'static str)> {
    let mut v: Vec<_> = tools().into_iter().map(|t| (t.name, t.exe)).collect();
    v.push(("svg2paths", env!("CARGO_BIN_EXE_svg2paths")));
    // The localization tools read photos, frames and serial data, not path documents.
    v.push(("calibrate", env!("CARGO_BIN_EXE_calibrate")));
    v.push(("track", env!("CARGO_BIN_EXE_track")));
    v.push(("overlay", env!("CARGO_BIN_EXE_overlay")));
    v
}

fn header() -> Value {
    json!({"format": "muralist/paths", "version": 1, "units": "m"})
}

/// One straight 1 m stroke, with unknown fields at the top level, in the wall and on the path.
fn annotated() -> Value {
    let mut d = header();
    d["custom"] = json!({"crew": "north", "n": 3});
    d["wall"] = json!({"width": 10.0, "height": 6.0, "origin_height": 1.0, "background": "#ffffff", "texture": "brick"});
    d["paths"] = json!([{
        "id": "p0", "role": "stroke", "color": "#aa2200", "cap": "thin", "width": 0.03,
        "points": [[2.0, 2.0], [2.5, 2.0], [3.0, 2.0]], "brush": "soft"
    }]);
    d
}

/// The arguments that give `tool` the document at `path`.
fn args_for<'a>(tool: &'a Tool, path: &'a str) -> Vec<&'a str> {
    let mut args: Vec<&str> = tool.args.iter().map(String::as_str).collect();
    if let Some(flag) = tool.input_flag {
        args.push(flag);
    }
    args.push(path);
    args
}

/// Runs a tool on a document held in a file, so errors must name that file.
fn run_on(tool: &Tool, doc: &[u8]) -> (std::process::Output, String) {
    let (dir, path) = temp_file("input.json", doc);
    let p = path.display().to_string();
    let out = run(tool.exe, &args_for(tool, &p), b"");
    drop(dir);
    (out, p)
}

fn output_doc(tool: &Tool, out: &std::process::Output) -> Value {
    assert_eq!(out.status.code(), Some(0), "{}: {}", tool.name, stderr(out));
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    muralist::doc::read_str(&text).unwrap_or_else(|e| panic!("{}: output does not validate: {e}", tool.name));
    serde_json::from_str(&text).unwrap()
}

#[test]
fn an_empty_document_gives_an_empty_document_with_history() {
    for tool in tools() {
        let (out, _) = run_on(&tool, header().to_string().as_bytes());
        if tool.name == "fly" {
            // Nothing to fly is bad input for fly: it connects to no vehicle.
            assert_eq!(out.status.code(), Some(2), "fly: {}", stderr(&out));
            assert!(stderr(&out).contains("nothing to fly"), "fly: {}", stderr(&out));
            continue;
        }
        if tool.writes == Writes::Other {
            assert_eq!(out.status.code(), Some(0), "{}: {}", tool.name, stderr(&out));
            continue;
        }
        let d = output_doc(&tool, &out);
        assert_eq!(d["paths"].as_array().map(Vec::len), Some(0), "{}", tool.name);
        let last = d["history"]
            .as_array()
            .and_then(|h| h.last())
            .cloned()
            .unwrap_or_default();
        assert_eq!(last["tool"], tool.name, "{} appends its history entry", tool.name);
        // One entry (format.md: "each tool appends one entry"), with the arguments it ran with.
        assert_eq!(d["history"].as_array().map(Vec::len), Some(1), "{}", tool.name);
        assert!(
            last["args"].as_array().is_some_and(|a| a
                .iter()
                .any(|x| x.as_str().is_some_and(|x| x.ends_with("input.json")))),
            "{}: history args {:?}",
            tool.name,
            last["args"]
        );
    }
}

#[test]
fn unknown_fields_survive_every_tool() {
    for tool in tools().into_iter().filter(|t| t.writes != Writes::Other) {
        let (out, _) = run_on(&tool, annotated().to_string().as_bytes());
        let d = output_doc(&tool, &out);
        assert_eq!(d["custom"], json!({"crew": "north", "n": 3}), "{}", tool.name);
        assert_eq!(d["wall"]["texture"], "brick", "{}", tool.name);
        if tool.writes == Writes::Patch {
            continue;
        }
        let paths = d["paths"].as_array().unwrap();
        assert!(!paths.is_empty(), "{} keeps the stroke", tool.name);
        assert!(
            paths.iter().all(|p| p["brush"] == "soft"),
            "{} keeps the path's unknown field",
            tool.name
        );
    }
}

#[test]
fn a_closed_stderr_changes_neither_the_output_nor_the_exit_code() {
    // sim and fly talk to a vehicle; every other tool, its document on stdin.
    for tool in tools()
        .into_iter()
        .filter(|t| t.input_flag.is_none() && t.name != "fly")
    {
        let args: Vec<&str> = tool.args.iter().map(String::as_str).collect();
        let doc = annotated().to_string();
        let open = run(tool.exe, &args, doc.as_bytes());
        let closed = common::run_stderr_closed(tool.exe, &args, doc.as_bytes());
        assert_eq!(open.status.code(), Some(0), "{}: {}", tool.name, stderr(&open));
        assert_eq!(closed.status.code(), Some(0), "{} with stderr closed", tool.name);
        assert!(!closed.stdout.is_empty(), "{} writes its output", tool.name);
        assert_eq!(
            String::from_utf8_lossy(&closed.stdout),
            String::from_utf8_lossy(&open.stdout),
            "{} writes all of it",
            tool.name
        );
        if tool.writes == Writes::Document {
            output_doc(&tool, &closed);
        }
    }
    // A refusal too keeps its exit code (2), not a panic's 101.
    let closed = common::run_stderr_closed(env!("CARGO_BIN_EXE_sort-paths"), &[], b"{");
    assert_eq!(closed.status.code(), Some(2));
    // A planning stage's summary and warnings are printed before the document is written.
    let plan = common::run_stderr_closed(
        env!("CARGO_BIN_EXE_plan-spray"),
        &[],
        annotated().to_string().as_bytes(),
    );
    let d = muralist::doc::read_str(std::str::from_utf8(&plan.stdout).unwrap()).expect("a whole document");
    assert_eq!((d.paths.len(), d.flights.len()), (1, 1));
}

/// Unknown fields at every level of the document: top, wall, history entry, region, path, its
/// spray block and a flight. Two strokes that do not touch, one region.
fn annotated_everywhere() -> Value {
    let mut d = annotated();
    d["history"] = json!([{"tool": "svg2paths", "version": "0.1.0", "args": [], "host": "crew-laptop"}]);
    d["regions"] = json!([{
        "id": "r0", "color": "#00aa00", "fill_rule": "evenodd", "tag": "sea",
        "rings": [[[5.0, 1.0], [6.0, 1.0], [6.0, 2.0], [5.0, 2.0]]]
    }]);
    d["paths"][0]["spray"] = json!({"on": 0.0, "off": 1.0, "latency": 0.05, "valve": "b"});
    d["paths"].as_array_mut().unwrap().push(json!({
        "id": "p1", "role": "stroke", "color": "#aa2200", "cap": "thin", "width": 0.03,
        "points": [[2.0, 4.0], [3.0, 4.0]], "brush": "soft"
    }));
    d["flights"] =
        json!([{"paths": [0, 2], "color": "#aa2200", "paint_g": 2.0, "time_s": 30.0, "pilot": "kim"}]);
    d
}

#[test]
fn unknown_fields_survive_at_every_level() {
    let (mut sprays_kept, mut flights_kept) = (0, 0);
    for mut tool in tools().into_iter().filter(|t| t.writes == Writes::Document) {
        if tool.name == "sort-paths" {
            // It refuses regions not yet infilled unless told to keep them.
            tool.args = vec!["--allow-regions".into()];
        }
        let mut input = annotated_everywhere();
        if tool.name == "plan-spray" {
            // It refuses regions not yet infilled (only paths can be flown).
            input["regions"] = json!([]);
        }
        let (out, _) = run_on(&tool, input.to_string().as_bytes());
        let d = output_doc(&tool, &out);
        let name = tool.name;
        assert_eq!(d["custom"], json!({"crew": "north", "n": 3}), "{name}: top level");
        assert_eq!(d["wall"]["texture"], "brick", "{name}: wall");
        assert_eq!(
            d["history"][0]["host"], "crew-laptop",
            "{name}: earlier history entry"
        );
        let strokes: Vec<&Value> = d["paths"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["role"] == "stroke" && !p["id"].as_str().unwrap().contains(".o"))
            .collect();
        assert_eq!(strokes.len(), 2, "{name} keeps both strokes");
        assert!(
            strokes.iter().all(|p| p["brush"] == "soft"),
            "{name}: every stroke keeps its field"
        );
        // infill turns regions into paths, which carry the region's fields; every other tool
        // passes the region through.
        if name == "infill" {
            let fills: Vec<&Value> = d["paths"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|p| p["role"] == "fill")
                .collect();
            assert!(!fills.is_empty(), "infill fills the region");
            assert!(
                fills.iter().all(|p| p["tag"] == "sea"),
                "infill: fill lines keep the region's field"
            );
        } else if name != "plan-spray" {
            assert_eq!(d["regions"][0]["tag"], "sea", "{name}: region");
        }
        // A spray block and flights survive where the tool keeps them (tools that change the
        // paths or their leads drop them, with a warning, to be planned again).
        let spray = d["paths"]
            .as_array()
            .unwrap()
            .iter()
            .find_map(|p| p.get("spray"))
            .cloned();
        if let Some(s) = spray
            && s["on"] == 0.0
            && s["off"] == 1.0
        {
            assert_eq!(s["valve"], "b", "{name}: a kept spray block keeps its field");
            sprays_kept += 1;
        }
        if name == "plan-spray" {
            // plan-spray replans spray and flights, and keeps what others wrote inside them.
            assert!(
                d["paths"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|p| p["spray"]["valve"] == "b"),
                "plan-spray keeps a spray block's unknown field"
            );
            assert_eq!(d["flights"][0]["paths"], json!([0, 2]), "one flight, as before");
            assert_eq!(
                d["flights"][0]["pilot"], "kim",
                "plan-spray keeps a flight's unknown field"
            );
        }
        if let Some(f) = d["flights"].as_array().and_then(|f| f.first())
            && f["paths"] == json!([0, 2])
            && f["paint_g"] == 2.0
        {
            assert_eq!(f["pilot"], "kim", "{name}: a kept flight keeps its field");
            flights_kept += 1;
        }
    }
    assert!(
        sprays_kept > 0 && flights_kept > 0,
        "the spray and flight checks ran"
    );
}

#[test]
fn bad_documents_exit_2_naming_file_and_location() {
    let mut wrong_version = annotated();
    wrong_version["version"] = json!(7);
    let mut zero_length = annotated();
    zero_length["paths"][0]["points"] = json!([[1.0, 1.0], [1.0, 1.0]]);
    let mut duplicate = annotated();
    let p = duplicate["paths"][0].clone();
    duplicate["paths"].as_array_mut().unwrap().push(p);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "wrong version",
            wrong_version.to_string().into_bytes(),
            "version: version 7 is not supported",
        ),
        (
            "broken JSON",
            b"{\"format\": \"muralist/paths\",\n  nope".to_vec(),
            "line 2 column 3: not valid JSON",
        ),
        ("not a document", b"{\"hello\": 1}".to_vec(), "format: missing"),
        (
            "zero-length path",
            zero_length.to_string().into_bytes(),
            "paths[0].points: path p0 has zero length",
        ),
        (
            "duplicate id",
            duplicate.to_string().into_bytes(),
            "paths[1].id: id 'p0' is already used",
        ),
        ("empty input", Vec::new(), "empty input"),
    ];
    for tool in tools() {
        for (case, bytes, want) in &cases {
            let (out, file) = run_on(&tool, bytes);
            let err = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{} on {case}: {err}", tool.name);
            let prefix = format!("{}: error: {file}: ", tool.name);
            assert!(err.starts_with(&prefix), "{} on {case}: {err}", tool.name);
            assert!(err.contains(want), "{} on {case}: {err}", tool.name);
            assert!(
                out.stdout.is_empty(),
                "{} on {case} writes nothing to stdout",
                tool.name
            );
        }
    }
}

/// A missing input file is bad input (exit 2), as a broken one is: the user named it, and must
/// fix the command line (ripgrep exits 2 alike). A failed write stays a runtime failure (exit 1,
/// `bounds::`'s all-or-none tests).
#[test]
fn a_missing_input_file_is_bad_input_naming_the_file() {
    for tool in tools() {
        let out = run(tool.exe, &args_for(&tool, "/nonexistent/plan.json"), b"");
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", tool.name);
        assert!(
            err.starts_with(&format!("{}: error: /nonexistent/plan.json: ", tool.name)),
            "{}: {err}",
            tool.name
        );
        assert!(out.stdout.is_empty(), "{}", tool.name);
    }
    // Every other input file a tool reads, each alone missing.
    let (_dir, plan) = temp_file("plan.json", annotated().to_string().as_bytes());
    let plan = plan.display().to_string();
    let f = fixtures();
    let log = f.join("paint.jsonl").display().to_string();
    let png = f.join("out.png").display().to_string();
    let m = "/nonexistent/input";
    let cases: Vec<(&str, &str, Vec<&str>)> = vec![
        (
            "svg2paths",
            env!("CARGO_BIN_EXE_svg2paths"),
            vec!["--width", "1", m],
        ),
        (
            "erase",
            env!("CARGO_BIN_EXE_erase"),
            vec!["--segments", m, "--color", "#ffffff", plan.as_str()],
        ),
        (
            "score",
            env!("CARGO_BIN_EXE_score"),
            vec!["--paint-log", m, plan.as_str()],
        ),
        (
            "calibrate",
            env!("CARGO_BIN_EXE_calibrate"),
            vec!["--image", m, "--markers", m, "--intrinsics", m],
        ),
        (
            "track",
            env!("CARGO_BIN_EXE_track"),
            vec!["--camera", m, "--frames", m],
        ),
        (
            "overlay",
            env!("CARGO_BIN_EXE_overlay"),
            vec![
                "--camera",
                m,
                "--photo",
                m,
                "--plan",
                plan.as_str(),
                "--paint-log",
                log.as_str(),
                "-o",
                png.as_str(),
            ],
        ),
    ];
    for (name, exe, args) in cases {
        let out = run(exe, &args, b"");
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{name} {args:?}: {err}");
        assert!(
            err.starts_with(&format!("{name}: error: ")) && err.contains(m),
            "{name} {args:?}: {err}"
        );
        assert!(out.stdout.is_empty(), "{name}");
    }
    assert!(!std::path::Path::new(&png).exists(), "overlay wrote nothing");
}

#[test]
fn every_tool_has_one_version_format_and_help_on_stdout() {
    for (name, exe) in all_tools() {
        let out = run(exe, &["--version"], b"");
        assert_eq!(out.status.code(), Some(0), "{name}");
        assert_eq!(
            String::from_utf8_lossy(&out.stdout),
            format!("{name} {}\n", env!("CARGO_PKG_VERSION")),
            "{name}"
        );
        let out = run(exe, &["--help"], b"");
        assert_eq!(out.status.code(), Some(0), "{name}");
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(help.contains(&format!("Usage: {name}")), "{name}: {help}");
        assert!(out.stderr.is_empty(), "{name}: help goes to stdout");
        // The first line says what the tool does, the same in -h and --help: not the doc comment
        // of its options struct (clap's flatten puts that there unless the tool sets its own).
        let first = help.lines().next().unwrap_or_default().to_string();
        let short = run(exe, &["-h"], b"");
        let short = String::from_utf8_lossy(&short.stdout);
        assert_eq!(short.lines().next(), Some(first.as_str()), "{name}");
        assert!(
            !first.contains("options") && !first.contains("[`") && !first.starts_with("Usage"),
            "{name}: the first line of --help is {first:?}"
        );
    }
}

#[test]
fn usage_errors_name_the_tool_even_from_clap() {
    for (name, exe) in all_tools() {
        for args in [&["--no-such-flag"][..], &["--help-me", "x"][..]] {
            let out = run(exe, args, b"");
            let err = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{name} {args:?}: {err}");
            assert!(
                err.starts_with(&format!("{name}: error: ")),
                "{name} {args:?}: {err}"
            );
            assert!(out.stdout.is_empty(), "{name}");
        }
    }
    // A bad value: the tool, the flag and what is wrong with the value.
    let cases: [(&str, &[&str], &str); 4] = [
        (
            env!("CARGO_BIN_EXE_plan-spray"),
            &["--speed", "abc"],
            "plan-spray: error: invalid value 'abc' for '--speed",
        ),
        (
            env!("CARGO_BIN_EXE_infill"),
            &["--spacing", "0"],
            "infill: error: invalid value '0' for '--spacing",
        ),
        (
            env!("CARGO_BIN_EXE_sort-paths"),
            &["--start", "1,2,3"],
            "expected 2 numbers X,Y separated by commas, found 3",
        ),
        (
            env!("CARGO_BIN_EXE_svg2paths"),
            &["--width", "12ft", "a.svg"],
            "'12ft' is not a length",
        ),
    ];
    for (exe, args, want) in cases {
        let out = run(exe, args, b"");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(stderr(&out).contains(want), "{args:?}: {}", stderr(&out));
    }
}

/// A subcommand's flag takes a negative number too, so its own parser says what is wrong.
#[test]
fn a_subcommands_flag_takes_a_negative_number_to_its_own_parser() {
    let out = run(
        env!("CARGO_BIN_EXE_calibrate"),
        &["intrinsics", "--square", "-3", "x.png"],
        b"",
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.starts_with("calibrate: error: "), "{err}");
    assert!(err.contains("must be a positive length"), "{err}");
    assert!(!err.contains("unexpected argument"), "{err}");
}

/// svg2paths reads SVG, not a document: its own rows of the table.
#[test]
fn svg2paths_refuses_bad_input_naming_the_file_and_writes_history() {
    let exe = env!("CARGO_BIN_EXE_svg2paths");
    let cases: [(&str, &[u8], &str); 4] = [
        ("empty", b"", "empty input: expected an SVG document"),
        (
            "broken XML",
            b"<svg xmlns='http://www.w3.org/2000/svg'>\n<g>",
            "not valid XML",
        ),
        ("not SVG", b"<html/>", "not an SVG document"),
        (
            "a path document",
            br#"{"format":"muralist/paths","version":1,"units":"m"}"#,
            "not valid XML",
        ),
    ];
    for (case, bytes, want) in cases {
        let (_dir, path) = temp_file("art.svg", bytes);
        let p = path.display().to_string();
        let out = run(exe, &["--width", "1", &p], b"");
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{case}: {err}");
        assert!(
            err.starts_with(&format!("svg2paths: error: {p}: ")),
            "{case}: {err}"
        );
        assert!(err.contains(want), "{case}: {err}");
        assert!(out.stdout.is_empty(), "{case}");
    }
    let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"/>"#;
    let out = run(exe, &["--width", "1", "-"], svg);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let d = muralist::doc::read_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    assert!(d.paths.is_empty() && d.regions.is_empty());
    assert_eq!(d.history.last().map(|h| h.tool.as_str()), Some("svg2paths"));
}

/// The options of a `--help` text: (flag, value name, description), the description gathered
/// from the option's line and the indented lines after it.
fn help_options(help: &str) -> Vec<(String, String, String)> {
    let mut out: Vec<(String, String, String)> = Vec::new();
    let mut in_options = false;
    for line in help.lines() {
        if !line.starts_with(' ') {
            in_options = line.starts_with("Options:");
            continue;
        }
        if !in_options {
            continue;
        }
        let t = line.trim_start();
        let t = t
            .strip_prefix("-")
            .filter(|r| r.chars().nth(1) == Some(','))
            .map_or(t, |r| r[2..].trim_start());
        if let Some(rest) = t.strip_prefix("--") {
            let flag = rest.split([' ', '<']).next().unwrap_or_default().to_string();
            let value = rest
                .split_once('<')
                .and_then(|(_, v)| v.split_once('>'))
                .map_or(String::new(), |(v, _)| v.to_string());
            let desc = rest.split_once('>').map_or(rest, |(_, d)| d).trim().to_string();
            out.push((flag, value, desc));
        } else if let Some(last) = out.last_mut() {
            last.2.push(' ');
            last.2.push_str(t);
        }
    }
    out
}

#[test]
fn every_numeric_flag_says_its_unit_in_its_help() {
    // Value names that are quantities; names of files, ids, modes and counts are not.
    const QUANTITIES: &[&str] = &[
        "M",
        "S",
        "M/S",
        "M/S2",
        "DEG",
        "G",
        "G/S",
        "G/M2",
        "MIN",
        "HZ",
        "PX",
        "W",
        "US",
        "KG",
        "AH",
        "X,Y",
        "X,Y,D",
        "X0,Y0,X1,Y1",
        "W,H",
        "N,E,D",
        "F,R,U",
        "MIN,MAX",
        "MEAN",
        "STD",
        "M_PER_UNIT",
        "FRACTION",
        "DELTA_E",
    ];
    const UNITS: &[&str] = &[
        "metre",
        " m ",
        " m,",
        " m.",
        " m)",
        " m;",
        "m/s",
        "m²",
        "second",
        "degree",
        "radian",
        "minute",
        "gram",
        "g/s",
        "g/m",
        "pixel",
        "px",
        "fraction",
        "hz",
        "kg",
        "ah",
        " w ",
        " w,",
        "w)",
        "µs",
        "dimensionless",
        "ciede2000",
        "per second",
    ];
    let mut checked = 0;
    let mut missing = Vec::new();
    for (name, exe) in all_tools() {
        let help = String::from_utf8_lossy(&run(exe, &["--help"], b"").stdout).to_string();
        for (flag, value, desc) in help_options(&help) {
            if !QUANTITIES.contains(&value.as_str()) {
                continue;
            }
            checked += 1;
            let d = format!(" {} ", desc.to_lowercase());
            if !UNITS.iter().any(|u| d.contains(u)) {
                missing.push(format!("{name} --{flag} <{value}>: {desc}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "flags whose help names no unit:\n{}",
        missing.join("\n")
    );
    assert!(
        checked >= 50,
        "only {checked} quantity flags found: is the help parsed?"
    );
}

#[test]
fn number_lists_name_the_flags_own_components() {
    // Every flag whose value name is a list of numbers (`W,H`, `X,Y,D`, `F,R,U`, ...) says, given
    // one number, how many it expects under those very names, and names a bad component.
    let mut checked = 0;
    for (name, exe) in all_tools() {
        let help = String::from_utf8_lossy(&run(exe, &["--help"], b"").stdout).to_string();
        for (flag, value, _) in help_options(&help) {
            let names: Vec<&str> = value.split(',').collect();
            let is_list = names.len() > 1
                && names.iter().all(|n| {
                    n.chars().next().is_some_and(|c| c.is_ascii_uppercase())
                        && n.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit())
                });
            if !is_list {
                continue;
            }
            checked += 1;
            let flag = format!("--{flag}");
            let out = run(exe, &[&flag, "1"], b"");
            let err = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{name} {flag} 1: {err}");
            let want = format!(
                "expected {} numbers {value} separated by commas, found 1",
                names.len()
            );
            assert!(err.contains(&want), "{name} {flag} 1: {err}");
            let mut bad = vec!["1"; names.len()];
            bad[names.len() - 1] = "x";
            let bad = bad.join(",");
            let out = run(exe, &[&flag, &bad], b"");
            let err = stderr(&out);
            let last = names[names.len() - 1];
            assert!(
                err.contains(&format!("{last}: 'x' is not a")),
                "{name} {flag} {bad}: {err}"
            );
        }
    }
    assert!(checked >= 10, "only {checked} number-list flags found");
}
