//! Coverage of `infill` on the simple-icons corpus: every icon is converted with svg2paths at a
//! given width, filled with the default options, and rasterised with the shared cap footprint
//! (`render::raster::stroke_path`: wide fill lines as the flat vertical fan's bars, thin detail
//! lines as discs; regions by their fill rule). Prints, per width, the share of icons that meet the goals
//! (coverage >= 98%, paint outside <= 2% of the region's area), the median and 5th/95th
//! percentiles, the total over all icons, and the fill time against the raster time of the same
//! icons (a peer measured in the same run).
//!
//! `cargo bench --bench infill` (env `INFILL_LIMIT=N` to take every k-th icon so that N are used,
//! `INFILL_WIDTHS=2,4` for the widths in metres, `INFILL_NO_DETAIL=1` without the thin-cap detail
//! lines, `INFILL_NO_OUTLINE=1` without the outline (infill's default strokes it), `INFILL_OUTLINE_WIDTH`, `INFILL_BAND`,
//! `INFILL_INSET`, `INFILL_THIN` in metres and `INFILL_OVERLAP` to try other values). Needs
//! ../shared/corpus; skips without it.

use muralist::doc::Document;
use muralist::plan::{infill, svg};
use muralist::render::raster::{Frame, paths_mask, region_mask};
use std::path::PathBuf;
use std::time::{Duration, Instant};

const PX_PER_M: f64 = 500.0;

struct Figures {
    coverage: Vec<f64>,
    outside: Vec<f64>,
    region_px: usize,
    covered_px: usize,
    outside_px: usize,
    fill_time: Duration,
    raster_time: Duration,
    paths: usize,
}

fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn measure(doc: &Document, f: &mut Figures) {
    let Some(bounds) = doc.bounds() else { return };
    let t = Instant::now();
    let env = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<f64>().ok());
    let opts = infill::Options {
        band: env("INFILL_BAND"),
        inset: env("INFILL_INSET"),
        thin: env("INFILL_THIN"),
        overlap: env("INFILL_OVERLAP").unwrap_or(infill::DEFAULT_OVERLAP),
        // infill's default (the outline on) unless INFILL_NO_OUTLINE is set.
        outline: std::env::var("INFILL_NO_OUTLINE").is_err(),
        outline_width: env("INFILL_OUTLINE_WIDTH").unwrap_or(infill::DEFAULT_OUTLINE_WIDTH),
        no_detail: std::env::var("INFILL_NO_DETAIL").is_ok(),
        ..Default::default()
    };
    let (out, _) = infill::run(doc.clone(), &opts, &mut muralist::report::Quiet)
        .expect("infill accepts what svg2paths wrote");
    f.fill_time += t.elapsed();
    f.paths += out.paths.len();
    let t = Instant::now();
    let frame = Frame::around(bounds, PX_PER_M, 0.1);
    let regions: Vec<_> = doc.regions.iter().map(|r| region_mask(&frame, r)).collect();
    let paths: Vec<&muralist::doc::Path> = out.paths.iter().collect();
    let painted = paths_mask(&frame, &paths);
    // The union of the regions, counted pixel by pixel.
    let (mut area, mut covered, mut outside) = (0, 0, 0);
    for y in 0..frame.height {
        for x in 0..frame.width {
            let inside = regions.iter().any(|m| m.get(x, y));
            let paint = painted.get(x, y);
            area += usize::from(inside);
            covered += usize::from(inside && paint);
            outside += usize::from(paint && !inside);
        }
    }
    f.raster_time += t.elapsed();
    if area == 0 {
        return;
    }
    f.region_px += area;
    f.covered_px += covered;
    f.outside_px += outside;
    f.coverage.push(covered as f64 / area as f64);
    f.outside.push(outside as f64 / area as f64);
}

/// Time to fill a wavy disc of `n` vertices and radius `r` metres (a mural-sized region).
fn scaling() {
    println!("scaling: wavy discs (a 40-lobed ring), default options");
    let mut base: Option<f64> = None;
    for (n, r) in [(10_000usize, 3.0f64), (100_000, 10.0), (1_000_000, 30.0)] {
        let ring: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / n as f64;
                let rr = r * (1.0 + 0.1 * (40.0 * a).sin());
                [rr * a.cos(), rr * a.sin()]
            })
            .collect();
        let mut doc = Document::default();
        doc.regions.push(muralist::doc::Region {
            id: "r0".into(),
            color: muralist::doc::Color::BLACK,
            fill_rule: muralist::doc::FillRule::Nonzero,
            rings: vec![ring],
            source: None,
            layer: None,
            extra: muralist::doc::Extra::new(),
        });
        let t = Instant::now();
        let (out, _) =
            infill::run(doc, &infill::Options::default(), &mut muralist::report::Quiet).expect("fills");
        let secs = t.elapsed().as_secs_f64();
        // Work: edges plus crossings (two ends per line, three sub-scanlines per line).
        let work = n as f64 + 6.0 * out.paths.len() as f64;
        let per = secs / work * 1e9;
        let ratio = base.map_or(1.0, |b| per / b);
        base.get_or_insert(per);
        println!(
            "  {n} vertices, radius {r} m: {} lines in {secs:.3} s, {per:.0} ns per edge+crossing ({ratio:.2}x the smallest)",
            out.paths.len()
        );
    }
}

fn main() {
    scaling();
    let corpus = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus/simple-icons/icons");
    if !corpus.is_dir() {
        eprintln!("skipping infill bench: {} is absent", corpus.display());
        return;
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(&corpus)
        .expect("corpus directory is readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    files.sort();
    if let Some(n) = std::env::var("INFILL_LIMIT")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        let step = (files.len() / n.max(1)).max(1);
        files = files.into_iter().step_by(step).take(n).collect();
    }
    let widths: Vec<f64> = std::env::var("INFILL_WIDTHS")
        .unwrap_or_else(|_| "2,4".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let o = infill::Options::default();
    println!(
        "infill on {} simple-icons, default options (the flat fan: cap {} m, spacing {} m, inset {:.4} m, thin {:.3} m, band {:.4} m; detail lines at the thin cap {} m; {}), {PX_PER_M} px/m, wide paths rasterised as the fan's bars",
        files.len(),
        o.cap_width,
        o.spacing(),
        o.inset(),
        o.thin(),
        o.band(),
        o.detail_width,
        if std::env::var("INFILL_NO_OUTLINE").is_err() {
            format!("the outline at {} m", o.outline_width)
        } else {
            "no outline".to_string()
        }
    );
    for w in widths {
        let mut f = Figures {
            coverage: vec![],
            outside: vec![],
            region_px: 0,
            covered_px: 0,
            outside_px: 0,
            fill_time: Duration::ZERO,
            raster_time: Duration::ZERO,
            paths: 0,
        };
        let opts = svg::Options {
            sizing: svg::Sizing::Width(w),
            system_fonts: false,
            ..svg::Options::default()
        };
        for file in &files {
            let Ok(bytes) = std::fs::read(file) else { continue };
            let Ok((doc, _)) = svg::convert(&bytes, &opts) else {
                continue;
            };
            measure(&doc, &mut f);
        }
        let n = f.coverage.len();
        let ok = f
            .coverage
            .iter()
            .zip(&f.outside)
            .filter(|(c, o)| **c >= 0.98 && **o <= 0.02)
            .count();
        let cov_ok = f.coverage.iter().filter(|c| **c >= 0.98).count();
        let out_ok = f.outside.iter().filter(|o| **o <= 0.02).count();
        println!("width {w} m: {n} icons, {} fill paths", f.paths);
        println!(
            "  both goals met: {ok} ({:.1}%); coverage >= 98%: {cov_ok} ({:.1}%); outside <= 2%: {out_ok} ({:.1}%)",
            100.0 * ok as f64 / n as f64,
            100.0 * cov_ok as f64 / n as f64,
            100.0 * out_ok as f64 / n as f64
        );
        println!(
            "  total: coverage {:.2}%, outside {:.2}% of the painted-to area",
            100.0 * f.covered_px as f64 / f.region_px as f64,
            100.0 * f.outside_px as f64 / f.region_px as f64
        );
        let (c5, c50) = (pct(&mut f.coverage, 0.05), pct(&mut f.coverage, 0.5));
        let (o50, o95) = (pct(&mut f.outside, 0.5), pct(&mut f.outside, 0.95));
        println!(
            "  coverage median {:.2}%, 5th percentile {:.2}%; outside median {:.2}%, 95th percentile {:.2}%",
            100.0 * c50,
            100.0 * c5,
            100.0 * o50,
            100.0 * o95
        );
        println!(
            "  time: infill {:.3} s, rasterising the same icons {:.3} s (ratio {:.2})",
            f.fill_time.as_secs_f64(),
            f.raster_time.as_secs_f64(),
            f.fill_time.as_secs_f64() / f.raster_time.as_secs_f64()
        );
    }
}
