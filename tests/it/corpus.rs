//! The shared corpus (../shared/corpus, present beside CI's clone): every SVG converts or is
//! rejected cleanly, and what svg2paths draws is compared with resvg's reference renderings.
//!
//! Skips with a message when the corpus is absent.

use crate::common;

use common::corpus;
use muralist::doc::{self, Document};
use muralist::render::raster::{Frame, render};
use resvg::tiny_skia::Pixmap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_svg2paths");

/// resvg test folders whose SVGs draw shapes a drone can paint.
const RESVG_DIRS: [&str; 5] = ["shapes", "structure", "painting", "paint-servers", "masking"];

/// A pixel differs when a channel is off by more than this (of 255) after compositing on white.
const CHANNEL_TOLERANCE: u8 = 80;
/// A file matches its reference when at most this share of its pixels differ.
const PIXEL_TOLERANCE: f64 = 0.02;
/// Files that matched when this floor was last raised (689 with visibility, clips and masks,
/// 2026-12-16; 535 before); the count must not fall below it.
const MATCH_FLOOR: usize = 689;

/// How long one conversion may take before it counts as a hang.
const TIMEOUT: Duration = Duration::from_secs(20);

fn svgs(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "svg") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Runs svg2paths with a time limit; `None` means it hung.
fn convert(svg: &Path, args: &[&str], fonts: &Path) -> Option<std::process::Output> {
    let mut child = Command::new(BIN)
        .args(args)
        .arg("--no-system-fonts")
        .arg("--font-dir")
        .arg(fonts)
        .arg(svg)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("svg2paths starts");
    // Drain the pipes while waiting, or a large output would block the child forever.
    let drain = |r: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut r) = r {
                let _ = r.read_to_end(&mut buf);
            }
            buf
        })
    };
    let out = drain(
        child
            .stdout
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
    );
    let err = drain(
        child
            .stderr
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
    );
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait works") {
            break status;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    Some(std::process::Output {
        status,
        stdout: out.join().expect("the reader does not panic"),
        stderr: err.join().expect("the reader does not panic"),
    })
}

/// Runs `f` over the items on two threads.
fn par_each<T: Sync>(items: &[T], f: impl Fn(&T) + Sync) {
    let next = Mutex::new(0usize);
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap();
                        *n += 1;
                        *n - 1
                    };
                    let Some(item) = items.get(i) else { break };
                    f(item);
                }
            });
        }
    });
}

enum Verdict {
    Converted(Box<Document>),
    Rejected,
}

/// Converts one file and checks the contract: exit 0 with a valid document, or exit 2 with a
/// message naming the file; never a panic, a hang or another exit code.
fn check(svg: &Path, args: &[&str], fonts: &Path, failures: &Mutex<Vec<String>>) -> Option<Verdict> {
    let name = svg.display().to_string();
    let Some(out) = convert(svg, args, fonts) else {
        failures
            .lock()
            .unwrap()
            .push(format!("{name}: hung for more than {TIMEOUT:?}"));
        return None;
    };
    let err = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => match doc::read_str(&String::from_utf8_lossy(&out.stdout)) {
            Ok(d) => Some(Verdict::Converted(Box::new(d))),
            Err(e) => {
                failures
                    .lock()
                    .unwrap()
                    .push(format!("{name}: output does not validate: {e}"));
                None
            }
        },
        Some(2) if err.starts_with(&format!("svg2paths: error: {name}: ")) => Some(Verdict::Rejected),
        code => {
            failures
                .lock()
                .unwrap()
                .push(format!("{name}: exit {code:?}: {err}"));
            None
        }
    }
}

#[test]
fn every_corpus_svg_converts_or_is_rejected_cleanly() {
    let Some(corpus) = corpus() else { return };
    let fonts = corpus.join("resvg-tests/fonts");
    let mut files: Vec<PathBuf> = RESVG_DIRS
        .iter()
        .flat_map(|d| svgs(&corpus.join("resvg-tests").join(d)))
        .collect();
    files.extend(svgs(&corpus.join("simple-icons/icons")));
    assert!(
        files.len() > 4000,
        "the corpus is complete: {} files",
        files.len()
    );
    let failures = Mutex::new(Vec::new());
    let counts = Mutex::new((0usize, 0usize));
    par_each(&files, |svg| {
        match check(svg, &["--width", "1"], &fonts, &failures) {
            Some(Verdict::Converted(_)) => counts.lock().unwrap().0 += 1,
            Some(Verdict::Rejected) => counts.lock().unwrap().1 += 1,
            None => {}
        }
    });
    let (ok, rejected) = *counts.lock().unwrap();
    eprintln!(
        "corpus: {} files: {ok} converted, {rejected} rejected with exit 2",
        files.len()
    );
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Composites a pixel over white.
fn on_white(c: resvg::tiny_skia::PremultipliedColorU8) -> [u8; 3] {
    let a = 255 - c.alpha();
    [c.red() + a, c.green() + a, c.blue() + a]
}

/// Share of pixels that differ between our rendering and the reference.
fn difference(ours: &Pixmap, reference: &Pixmap) -> f64 {
    let differ = ours
        .pixels()
        .iter()
        .zip(reference.pixels())
        .filter(|(a, b)| {
            let (a, b) = (on_white(**a), on_white(**b));
            a.iter().zip(b).any(|(x, y)| x.abs_diff(y) > CHANNEL_TOLERANCE)
        })
        .count();
    differ as f64 / reference.pixels().len() as f64
}

#[test]
fn resvg_reference_renderings_are_matched() {
    let Some(corpus) = corpus() else { return };
    let fonts = corpus.join("resvg-tests/fonts");
    let files: Vec<PathBuf> = RESVG_DIRS
        .iter()
        .flat_map(|d| svgs(&corpus.join("resvg-tests").join(d)))
        .filter(|p| p.with_extension("png").exists())
        .collect();
    let failures = Mutex::new(Vec::new());
    let matched = Mutex::new(Vec::new());
    let misses = Mutex::new(Vec::new());
    par_each(&files, |svg| {
        let Ok(reference) = Pixmap::load_png(svg.with_extension("png")) else {
            return;
        };
        let (w, h) = (reference.width(), reference.height());
        // One wall "metre" per reference pixel: the wall frame is the reference image, y flipped.
        let width = w.to_string();
        let Some(Verdict::Converted(d)) = check(svg, &["--width", &width], &fonts, &failures) else {
            return;
        };
        let frame = Frame {
            min_x: 0.0,
            max_y: f64::from(h),
            px_per_m: 1.0,
            width: w,
            height: h,
        };
        let ours = render(&d, &frame);
        let diff = difference(&ours, &reference);
        if diff <= PIXEL_TOLERANCE {
            matched.lock().unwrap().push(svg.clone());
        } else {
            misses
                .lock()
                .unwrap()
                .push(format!("{:.3} {}", diff, svg.display()));
        }
    });
    let matched = matched.into_inner().unwrap();
    if let Ok(report) = std::env::var("MURALIST_CORPUS_REPORT") {
        // For developers: the files that do not match, with their share of differing pixels.
        let mut misses = misses.into_inner().unwrap();
        misses.sort();
        std::fs::write(&report, misses.join("\n")).expect("the report file is writable");
    }
    eprintln!(
        "resvg references: {} of {} files match within {:.0}% of pixels (channel tolerance {CHANNEL_TOLERANCE})",
        matched.len(),
        files.len(),
        PIXEL_TOLERANCE * 100.0
    );
    assert!(
        failures.lock().unwrap().is_empty(),
        "{:?}",
        failures.lock().unwrap()
    );
    assert!(
        matched.len() >= MATCH_FLOOR,
        "{} files match, fewer than the floor {MATCH_FLOOR}",
        matched.len()
    );
}
