//! Helpers shared by the end-to-end tests: run a built binary with stdin, parse its output.
#![allow(dead_code)]

use muralist::doc::{self, Document};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Runs binary `exe` with `args`, feeding `stdin`.
pub fn run(exe: &str, args: &[&str], stdin: &[u8]) -> Output {
    run_with(exe, args, stdin, false)
}

/// Runs one pipeline stage, asserting it succeeds: its stdout.
pub fn stage(exe: &str, args: &[&str], stdin: &[u8]) -> Vec<u8> {
    let out = run(exe, args, stdin);
    assert!(out.status.success(), "{exe} {args:?}: {}", stderr(&out));
    out.stdout
}

/// The planning tools after svg2paths, in the pipeline's order.
pub const PLANNING: [&str; 5] = [
    env!("CARGO_BIN_EXE_split-corners"),
    env!("CARGO_BIN_EXE_infill"),
    env!("CARGO_BIN_EXE_sort-paths"),
    env!("CARGO_BIN_EXE_extend-paths"),
    env!("CARGO_BIN_EXE_plan-spray"),
];

/// svg2paths with `svg_args`, then each of `stages` (a tool and its flags) on the last one's
/// output, each asserted to succeed: the last stdout.
pub fn pipeline(svg_args: &[&str], stages: &[(&str, &[&str])]) -> Vec<u8> {
    let mut doc = stage(env!("CARGO_BIN_EXE_svg2paths"), svg_args, b"");
    for (exe, args) in stages {
        doc = stage(exe, args, &doc);
    }
    doc
}

/// svg2paths with `svg_args`, then the first `n` of [`PLANNING`] at their defaults.
pub fn planned(svg_args: &[&str], n: usize) -> Vec<u8> {
    let stages: Vec<(&str, &[&str])> = PLANNING[..n].iter().map(|&e| (e, &[][..])).collect();
    pipeline(svg_args, &stages)
}

/// As [`run`], with stderr a pipe whose reader is gone (`tool 2>&1 >out.json | head` once `head`
/// has exited): the read end is closed before the input is written, so before the tool can
/// print anything.
pub fn run_stderr_closed(exe: &str, args: &[&str], stdin: &[u8]) -> Output {
    run_with(exe, args, stdin, true)
}

fn run_with(exe: &str, args: &[&str], stdin: &[u8], close_stderr: bool) -> Output {
    let mut child = Command::new(exe)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {exe}: {e}"));
    if close_stderr {
        drop(child.stderr.take());
    }
    let mut input = child.stdin.take().expect("stdin is piped");
    let data = stdin.to_vec();
    let writer = std::thread::spawn(move || {
        let _ = input.write_all(&data);
    });
    let out = child.wait_with_output().expect("the child runs to the end");
    writer.join().expect("the stdin writer does not panic");
    out
}

/// Runs `exe`, asserts success, and parses stdout as a validated path document.
pub fn run_doc(exe: &str, args: &[&str], stdin: &[u8]) -> Document {
    let out = run(exe, args, stdin);
    assert!(
        out.status.success(),
        "{exe} {args:?} failed with {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    doc::read_str(&String::from_utf8(out.stdout).expect("stdout is UTF-8"))
        .expect("stdout is a valid document")
}

/// Stderr of an output as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The number in the first `name="..."` of an SVG (or XML) text.
pub fn attr_number(text: &str, name: &str) -> f64 {
    let v = text
        .split(&format!("{name}=\""))
        .nth(1)
        .unwrap_or_else(|| panic!("no {name}=\"...\" in the text"));
    let v = &v[..v.find('"').expect("the attribute's closing quote")];
    v.parse()
        .unwrap_or_else(|_| panic!("{name}=\"{v}\" is not a number"))
}

/// Runs `exe` (the tool `tool`) and asserts it refuses: exit `code`, a line on stderr that
/// starts `TOOL: error: ` (warnings may come before it), `want` in the message, nothing on
/// stdout. The one check of every bad-input table (fly's, sim's sensors', ...).
pub fn refuses(tool: &str, exe: &str, args: &[&str], stdin: &[u8], code: i32, want: &str) {
    let out = run(exe, args, stdin);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(code), "{tool} {args:?}: {err}");
    assert!(
        err.lines().any(|l| l.starts_with(&format!("{tool}: error: "))) && err.contains(want),
        "{tool} {args:?}: expected an error containing {want:?}, got: {err}"
    );
    assert!(out.stdout.is_empty(), "{tool} {args:?} writes nothing to stdout");
}

/// A small camera (640x512: quick to render and track in a debug build) at `pose`, written as
/// an exact camera file `true-camera.json` in `dir` (what `calibrate` would find, without error).
pub fn camera_file(dir: &Path, pose: muralist::vision::camera::Pose) -> PathBuf {
    use muralist::vision::camera::{Camera, Intrinsics};
    let cam = Camera {
        k: Intrinsics::small(),
        pose,
    };
    let path = dir.join("true-camera.json");
    let file = muralist::vision::calibrate::CameraFile::exact(&cam);
    std::fs::write(&path, file.to_json()).expect("write the camera file");
    path
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// svg2paths arguments placing the example mural as examples/ does (12 m wide at (1, 1) on a
/// 14 x 8 m wall, its fonts), with `extra` before the SVG file.
pub fn harbour_args(extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "--width",
        "12",
        "--origin",
        "1,1",
        "--wall",
        "14,8",
        "--background",
        "#f2efe9",
        "--font-dir",
    ]
    .map(String::from)
    .to_vec();
    v.push(root().join("examples/fonts").display().to_string());
    v.extend(extra.iter().map(|s| s.to_string()));
    v.push(root().join("examples/harbour/art.svg").display().to_string());
    v
}

/// Skips the calling test for `why` (return right after calling this); under CI (the env var
/// `CI` set and not empty) a skip is a failure instead, so CI never reports a skip as a pass.
pub fn skip(why: &str) {
    if std::env::var_os("CI").is_some_and(|v| !v.is_empty()) {
        panic!("{why}: under CI a test must not skip (CI is set)");
    }
    eprintln!("skipping: {why}");
}

/// `../shared/corpus` beside the project, or `None` (after [`skip`]) when this clone lacks it.
pub fn corpus() -> Option<PathBuf> {
    let p = root().join("../shared/corpus");
    if p.is_dir() {
        Some(p)
    } else {
        skip(&format!(
            "{} is absent (the shared corpus is only beside CI's clone)",
            p.display()
        ));
        None
    }
}

/// A file of the shared corpus, or `None` (after [`skip`]) when it is missing.
pub fn corpus_file(corpus: &Path, rel: &str) -> Option<PathBuf> {
    let p = corpus.join(rel);
    if p.exists() {
        Some(p)
    } else {
        skip(&format!("{} is missing from the corpus", p.display()));
        None
    }
}

/// Writes `text` to a fresh file in a temporary directory and returns both.
pub fn temp_file(name: &str, text: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let p = dir.path().join(name);
    std::fs::write(&p, text).expect("write temp file");
    (dir, p)
}

/// True if `p` exists.
pub fn exists(p: &Path) -> bool {
    p.exists()
}

/// Only run by [`a_skip_fails_under_ci_and_passes_otherwise`], in a child process.
#[test]
#[ignore = "run by a_skip_fails_under_ci_and_passes_otherwise"]
fn always_skips() {
    skip("this test always skips");
}

#[test]
fn a_skip_fails_under_ci_and_passes_otherwise() {
    let me = std::env::current_exe().expect("the test binary");
    let run = |ci: Option<&str>| {
        let mut c = Command::new(&me);
        c.args(["--ignored", "--exact", "common::always_skips", "--test-threads=1"]);
        match ci {
            Some(v) => c.env("CI", v),
            None => c.env_remove("CI"),
        };
        c.output().expect("the test binary runs")
    };
    assert!(run(None).status.success(), "a skip passes outside CI");
    assert!(run(Some("")).status.success(), "an empty CI is unset");
    let ci = run(Some("true"));
    assert!(!ci.status.success(), "a skip fails under CI");
    assert!(String::from_utf8_lossy(&ci.stdout).contains("must not skip"));
}

/// A spawned binary whose stderr a thread drains (it never blocks on a full pipe), so that it
/// can be waited for with a deadline.
pub struct Watched {
    /// The process.
    pub child: std::process::Child,
    /// Its stderr, whole once it has ended.
    pub reader: std::thread::JoinHandle<String>,
}

impl Watched {
    /// Watches `child`, spawned with `Stdio::piped()` stderr.
    pub fn new(mut child: std::process::Child) -> Watched {
        let mut err = child.stderr.take().expect("stderr piped");
        let reader = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = std::io::Read::read_to_string(&mut err, &mut s);
            s
        });
        Watched { child, reader }
    }

    /// The exit code and stderr, or (killed after `timeout_s`) what it had said.
    pub fn wait_at_most(self, timeout_s: u64) -> Result<(Option<i32>, String), String> {
        let Watched { mut child, reader } = self;
        let end = std::time::Instant::now() + std::time::Duration::from_secs(timeout_s);
        let code = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s.code();
            }
            if std::time::Instant::now() > end {
                let _ = child.kill();
                let _ = child.wait();
                let s = reader.join().unwrap();
                return Err(format!("did not finish in {timeout_s} s:\n{s}"));
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        Ok((code, reader.join().unwrap()))
    }
}
