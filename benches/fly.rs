//! Benchmark: painted accuracy of `fly` against the waypoint-chasing baseline, in wind.
//!
//! The same executive (`muralist::fly`) flies the same plan in the simulator in lock-step (so
//! each figure is exactly reproducible), once with fly's control law and once with the
//! baseline (`--controller waypoint`: a position setpoint moving along the path at the same
//! speed, the valve at the plan's trigger points), at mean wind 0, 2, 4 and 6 m/s along the wall
//! with gusts (standard deviation) of half that. `score` measures the paint log. Prints a
//! markdown table for docs/benchmarks.md.

use muralist::doc::Document;
use muralist::fly::mission::{Controller, Options, Outcome};
use muralist::fly::run::testing::{harness, path, plan, sim_config};
use muralist::sim::Config;

fn bench_plan() -> Document {
    let arc: Vec<[f64; 2]> = (0..=40)
        .map(|k| {
            let a = std::f64::consts::PI * f64::from(k) / 40.0;
            [3.0 + 0.7 * a.cos(), 2.6 + 0.7 * a.sin()]
        })
        .collect();
    plan(vec![
        path("horizontal", vec![[0.8, 1.2], [3.3, 1.2]], 0.5, 0.15),
        path("vertical", vec![[4.2, 1.0], [4.2, 2.8]], 0.5, 0.15),
        path("diagonal", vec![[3.6, 3.3], [1.8, 2.0]], 0.5, 0.15),
        path("arc", arc, 0.4, 0.15),
        path("fast", vec![[1.0, 3.4], [3.0, 3.4]], 0.6, 0.15),
    ])
}

struct Row {
    rms: f64,
    p95: f64,
    start: f64,
    stop: f64,
    cv: f64,
    duty: f64,
    coverage: f64,
    crashed: bool,
}

fn run(doc: &Document, controller: Controller, wind: f64, seed: u64) -> Row {
    let cfg = Config {
        wind: [wind, 0.0, 0.0],
        gust: wind / 2.0,
        seed,
        ..sim_config()
    };
    let opts = Options {
        controller,
        // The baseline is not held to fly's trigger checks; fly's limits are kept wide enough
        // that gusty passes are painted rather than retried, so both paint every path.
        max_cross_track: 0.05,
        max_distance_error: 0.08,
        max_speed_error: 0.3,
        ..Options::default()
    };
    let mut h = harness(doc.clone(), cfg, opts);
    let out = h.run(900.0, |_| {});
    let crashed = h.sim.crash.is_some() || !matches!(out, Some(Outcome::Finished(_)));
    let rep = muralist::score::score(doc, h.sim.paint_log(), &muralist::score::Options::default())
        .expect("the plan scores");
    let n = rep.paths.len() as f64;
    let mean_abs = |f: &dyn Fn(&muralist::score::PathScore) -> Option<f64>| {
        rep.paths.iter().filter_map(f).map(f64::abs).sum::<f64>() / n
    };
    let sum = h.sim.summary();
    Row {
        rms: rep.cross_track.rms,
        p95: rep.cross_track.p95,
        start: mean_abs(&|p| p.start_offset),
        stop: mean_abs(&|p| p.end_offset),
        cv: rep.paths.iter().map(|p| p.speed.cv).sum::<f64>() / n,
        duty: sum.paint_used_g / h.sim.cfg.flow / sum.flight_time.max(1e-9),
        coverage: rep.coverage,
        crashed,
    }
}

fn main() {
    let doc = bench_plan();
    println!(
        "| wind m/s (gust) | controller | xt rms mm | xt p95 mm | start mm | stop mm | speed cv | duty | coverage |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for wind in [0.0, 2.0, 4.0, 6.0] {
        let mut rows = Vec::new();
        for (name, c) in [("fly", Controller::Fly), ("waypoint", Controller::Waypoint)] {
            let r = run(&doc, c, wind, 7);
            println!(
                "| {wind:.0} ({:.0}) | {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {:.2} | {:.0}%{} |",
                wind / 2.0,
                r.rms * 1000.0,
                r.p95 * 1000.0,
                r.start * 1000.0,
                r.stop * 1000.0,
                r.cv,
                r.duty,
                r.coverage * 100.0,
                if r.crashed { " (did not finish)" } else { "" }
            );
            rows.push(r);
        }
        println!(
            "| {wind:.0} | waypoint / fly | {:.1}x | {:.1}x | {:.1}x | {:.1}x | | | |",
            rows[1].rms / rows[0].rms.max(1e-9),
            rows[1].p95 / rows[0].p95.max(1e-9),
            rows[1].start / rows[0].start.max(1e-9),
            rows[1].stop / rows[0].stop.max(1e-9),
        );
    }
}
