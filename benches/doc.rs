//! `cargo bench --bench doc`: what reading a path document costs against a plain JSON parse.
//!
//! The reader (`doc::read_str`) makes three passes over the text (the header alone, a check that
//! no object repeats a key, the typed parse with its field checks) and then validates the
//! document (ids, points, leads, flights). The peer, timed in the same run on the same text, is
//! `serde_json::from_str::<serde_json::Value>`: one untyped parse, no checks. Plans of 1k, 10k
//! and 100k paths (stroke-like, 20 points each, leads, speed and spray as plan-spray writes
//! them); each figure the best of 5. `DOC_BENCH_SIZES=1000,10000` picks the sizes.

mod common;

use common::{Rng, WALL};
use muralist::doc::{self, Cap, Color, Document, Extra, Path, Role, Spray};
use std::time::{Duration, Instant};

fn plan(n: usize) -> Document {
    let mut rng = Rng(7);
    let mut paths = Vec::with_capacity(n);
    for i in 0..n {
        let (x, y) = (rng.range(0.5, WALL[0] - 1.5), rng.range(0.5, WALL[1] - 1.5));
        let pts: Vec<[f64; 2]> = (0..20)
            .map(|k| [x + 0.05 * k as f64, y + 0.01 * (k % 3) as f64])
            .collect();
        let mut p = Path::new(
            format!("p{i}"),
            Role::Stroke,
            Color([200, 40, 30]),
            Cap::Thin,
            0.03,
            pts,
        );
        p.lead_in = Some(vec![[x - 0.3, y], [x, y]]);
        let e = p.end();
        p.lead_out = Some(vec![e, [e[0] + 0.3, e[1]]]);
        p.speed = Some(0.5);
        p.spray = Some(Spray {
            on: 0.225,
            off: 0.3 + p.length() - 0.075,
            latency: 0.15,
            close_latency: Some(0.15),
            extra: Extra::new(),
        });
        p.layer = Some(i as u32 % 7);
        p.source = Some(format!("shape{}", i / 3));
        paths.push(p);
    }
    Document {
        paths,
        ..Document::default()
    }
}

fn best(mut f: impl FnMut()) -> Duration {
    (0..5)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .min()
        .expect("five runs")
}

fn main() {
    let sizes: Vec<usize> = std::env::var("DOC_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|t| t.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1_000, 10_000, 100_000]);
    println!("| paths | MB | serde_json::Value | doc::read_str | ratio | read_str per path |");
    println!("|---|---|---|---|---|---|");
    for n in sizes {
        let text = doc::write_string(&plan(n));
        let peer = best(|| {
            let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
            std::hint::black_box(v);
        });
        let ours = best(|| {
            let d = doc::read_str(&text).expect("a valid plan");
            std::hint::black_box(d);
        });
        println!(
            "| {n} | {:.1} | {:.1} ms | {:.1} ms | {:.2}x | {:.2} µs |",
            text.len() as f64 / 1e6,
            peer.as_secs_f64() * 1e3,
            ours.as_secs_f64() * 1e3,
            ours.as_secs_f64() / peer.as_secs_f64(),
            ours.as_secs_f64() * 1e6 / n as f64
        );
    }
}
