//! The docs are true where a test can tell: every default in the flag tables of docs/tools/*.md
//! is the one the tool's `--help` shows (both come from the one definition of the options), and
//! the paint-density figure of the plan-spray docs is what the tools compute.

use crate::common::{root, run, stderr};

/// `[default: X]` of each flag in a tool's `--help`.
fn help_defaults(exe: &str) -> Vec<(String, String)> {
    let out = run(exe, &["--help"], b"");
    let help = String::from_utf8(out.stdout).unwrap();
    let mut v = Vec::new();
    // An option's block starts with its flag; its default ends the block.
    let mut flag: Option<String> = None;
    for line in help.lines() {
        let t = line.trim_start();
        if t.starts_with("--") || (t.starts_with('-') && t.contains(", --")) {
            let f = t[t.find("--").unwrap()..]
                .split([' ', '='])
                .next()
                .unwrap()
                .to_string();
            flag = Some(f);
        }
        if let (Some(f), Some(i)) = (&flag, line.find("[default: ")) {
            let d = line[i + 10..].split(']').next().unwrap().to_string();
            v.push((f.clone(), d));
            flag = None;
        }
    }
    v
}

/// The numbers in a text (`cap x (1 - overlap) = 0.05` gives 1, 0.05).
fn numbers(t: &str) -> Vec<f64> {
    t.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter_map(|w| w.trim_matches('.').parse::<f64>().ok())
        .collect()
}

/// Whether a docs cell states `default`: the same word, or the default's first number (a
/// derived default's help reads `22.9, what a 0.125 m radius turns over 0.05 m`) among its own.
fn same(doc_cell: &str, default: &str) -> bool {
    let c = doc_cell.trim().trim_matches('`');
    if c == default {
        return true;
    }
    match numbers(default).first() {
        Some(&b) => numbers(c)
            .iter()
            .any(|&a| (a - b).abs() <= 1e-9 * b.abs().max(1.0)),
        None => false,
    }
}

#[test]
fn every_documented_default_is_the_tools_default() {
    let tools = [
        ("erase", env!("CARGO_BIN_EXE_erase")),
        ("extend-paths", env!("CARGO_BIN_EXE_extend-paths")),
        ("infill", env!("CARGO_BIN_EXE_infill")),
        ("plan-spray", env!("CARGO_BIN_EXE_plan-spray")),
        ("preview", env!("CARGO_BIN_EXE_preview")),
        ("score", env!("CARGO_BIN_EXE_score")),
        ("sim", env!("CARGO_BIN_EXE_sim")),
        ("sort-paths", env!("CARGO_BIN_EXE_sort-paths")),
        ("split-corners", env!("CARGO_BIN_EXE_split-corners")),
        ("svg2paths", env!("CARGO_BIN_EXE_svg2paths")),
    ];
    let mut checked = 0;
    let mut wrong = Vec::new();
    for (name, exe) in tools {
        let md = std::fs::read_to_string(root().join(format!("docs/tools/{name}.md"))).unwrap();
        for (flag, default) in help_defaults(exe) {
            let rows: Vec<&str> = md
                .lines()
                .filter(|l| {
                    l.starts_with(&format!("| `{flag} "))
                        || l.starts_with(&format!("| `{flag}`"))
                        || l.starts_with(&format!("| `{flag}="))
                })
                .collect();
            // A default in words with no number ("order of first appearance") is prose: only
            // numbers and single words are compared.
            if rows.is_empty() || (numbers(&default).is_empty() && default.contains(' ')) {
                continue;
            }
            checked += 1;
            let stated = rows
                .iter()
                .any(|row| row.split('|').skip(2).any(|c| same(c, &default)));
            if !stated {
                wrong.push(format!(
                    "{name} {flag}: --help says {default}, docs say: {}",
                    rows.join(" / ")
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "documented defaults differ:\n{}",
        wrong.join("\n")
    );
    assert!(checked >= 40, "only {checked} documented defaults found");
}

#[test]
fn the_documented_fill_density_is_what_the_tools_plan() {
    // A 2 x 2 m square, filled and planned at the defaults.
    let doc = br##"{"format":"muralist/paths","version":1,"units":"m","wall":{"width":10,"height":6,"origin_height":0.5},"regions":[{"id":"r0","color":"#2040a0","fill_rule":"nonzero","rings":[[[2,1],[4,1],[4,3],[2,3]]]}]}"##;
    let filled = run(env!("CARGO_BIN_EXE_infill"), &[], doc);
    assert!(filled.status.success(), "{}", stderr(&filled));
    let extended = run(env!("CARGO_BIN_EXE_extend-paths"), &[], &filled.stdout);
    let dir = tempfile::tempdir().unwrap();
    let sum = dir.path().join("summary.json");
    let planned = run(
        env!("CARGO_BIN_EXE_plan-spray"),
        &["--json-summary", sum.to_str().unwrap()],
        &extended.stdout,
    );
    assert!(planned.status.success(), "{}", stderr(&planned));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&sum).unwrap()).unwrap();
    let density = s["paint_g"].as_f64().unwrap() / 4.0;
    assert!((density - 100.5).abs() < 1.0, "{density} g/m2");
    for doc in ["docs/tools/plan-spray.md", "docs/workflow.md"] {
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        assert!(text.contains("~100 g/m²"), "{doc} states the fill density");
        assert!(
            !text.contains("~60 g/m²") && !text.contains("~93 g/m²") && !text.contains("~97 g/m²"),
            "{doc}"
        );
    }
}

#[test]
fn sims_flags_show_the_librarys_defaults() {
    // One source: the defaults `sim --help` shows are `sim::Config::default()`'s and the sensors'
    // `Options::new`'s, written as the flags take them.
    use muralist::args::list;
    use muralist::sim::devices;
    let c = muralist::sim::Config::default();
    let o = devices::Options::new(std::path::PathBuf::new());
    let want: Vec<(&str, String)> = vec![
        ("--start", list(&c.start)),
        ("--wind", list(&c.wind)),
        ("--valve-latency", list(&[c.valve_latency.0, c.valve_latency.1])),
        ("--nozzle", list(&c.nozzle.offset)),
        ("--cap", c.nozzle.cap.to_string()),
        ("--color", c.color.to_string()),
        ("--wall-origin", list(&c.frame.origin)),
        ("--wall-heading", c.frame.x_heading.to_degrees().to_string()),
        ("--seed", c.seed.to_string()),
        ("--dt", c.dt.to_string()),
        ("--camera-at", list(&devices::DEFAULT_CAMERA_AT)),
        ("--camera-look-at", list(&devices::DEFAULT_CAMERA_LOOK_AT)),
        ("--camera-fps", o.fps.to_string()),
        ("--camera-latency", o.latency.to_string()),
        ("--frame-drop", o.drop.to_string()),
        ("--glints", o.scene.glints.to_string()),
        ("--lidar-clutter", o.wall.clutter.to_string()),
    ];
    let shown = help_defaults(env!("CARGO_BIN_EXE_sim"));
    for (flag, value) in want {
        let got = shown.iter().find(|(f, _)| f == flag).map(|(_, d)| d.clone());
        assert_eq!(got.as_deref(), Some(value.as_str()), "sim {flag}");
    }
    // And the default camera is the one those two flags describe.
    let pose = devices::camera_pose(devices::DEFAULT_CAMERA_AT, devices::DEFAULT_CAMERA_LOOK_AT);
    assert_eq!(devices::default_camera().pose.position(), pose.position());
    assert_eq!(o.camera.pose.position(), pose.position());
}

/// workflow.md's summary is what plan-spray prints for the left half of the example mural, with
/// examples/section.mk's settings.
#[test]
fn the_workflows_summary_is_what_plan_spray_prints() {
    let args = crate::common::harbour_args(&["--origin-height", "0", "--layer", "left"]);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let doc = crate::common::pipeline(
        &argv,
        &[
            (env!("CARGO_BIN_EXE_split-corners"), &[]),
            (
                env!("CARGO_BIN_EXE_infill"),
                &["--cap-width", "0.1", "--overlap", "0.2"],
            ),
            (env!("CARGO_BIN_EXE_sort-paths"), &["--from", "bottom"]),
            (env!("CARGO_BIN_EXE_extend-paths"), &["--min-height", "0.5"]),
        ],
    );
    let spray = [
        "--flight-minutes",
        "10",
        "--reserve-minutes",
        "1.5",
        "--can-grams",
        "300",
        "--latency",
        "0.15",
    ];
    let out = run(env!("CARGO_BIN_EXE_plan-spray"), &spray, &doc);
    assert!(out.status.success(), "plan-spray {spray:?}: {}", stderr(&out));
    let printed = stderr(&out);
    let text = std::fs::read_to_string(root().join("docs/workflow.md")).unwrap();
    let block = text
        .split_once("Read the summary first; it is also on the terminal:\n\n```text\n")
        .and_then(|(_, rest)| rest.split_once("```"))
        .map(|(block, _)| block)
        .expect("workflow.md shows plan-spray's summary");
    assert_eq!(block.trim_end(), printed.trim_end());
}

/// format.md says what inspect does with stale flights, as docs/tools/inspect.md does.
#[test]
fn format_md_says_inspect_drops_stale_flights_with_a_count() {
    let text = std::fs::read_to_string(root().join("docs/format.md")).unwrap();
    assert!(!text.contains("marked\n  stale") && !text.contains("marked stale"));
    assert!(
        text.contains(
            "`inspect` shows the document\n  without them, with how many there were and the first problem"
        ),
        "format.md"
    );
}
