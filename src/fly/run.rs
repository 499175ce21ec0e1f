//! Running an [`Executive`]: over a MAVLink link on the vehicle's clock, or in lock-step with
//! a [`crate::sim::Sim`].
//!
//! [`run`] is the binary's loop: it hands every message to the executive with the vehicle time
//! ([`VehicleClock`] follows the messages' `time_boot_ms`), ticks it on every position and at
//! least 50 times a vehicle second (and exactly when a valve command is due), and carries out
//! its effects: messages out, timestamped lines on stderr (and the voice), the state file, the
//! flight log, the confirmation. The operator's keys and SIGINT/SIGTERM become
//! [`Executive::operator_stop`].
//!
//! [`LockStep`] drives the same executive against the simulator library one physics step at a
//! time, with no socket and no clock: deterministic, for tests and benchmarks.

use super::log::FlightLog;
use super::mission::{Effect, Executive, Level, Outcome};
use super::operator::{Keys, Voice};
use super::telemetry::VehicleClock;
use crate::error::Result;
use crate::mav::Link;
use crate::mav::dialect::MavMessage;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

pub use super::telemetry::stamp_of;

/// Where the runner writes.
pub struct RunIo {
    /// The state file.
    pub state_path: PathBuf,
    /// The flight log.
    pub log: Option<FlightLog>,
    /// The voice.
    pub voice: Option<Voice>,
    /// The operator's keys.
    pub keys: Option<Keys>,
    /// SIGINT/SIGTERM count, from the signal handler.
    pub signals: Arc<AtomicU32>,
}

fn utc_hms() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    format!("{:02}:{:02}:{:02}Z", (s / 3600) % 24, (s / 60) % 60, s % 60)
}

/// The line printed on stderr for a message.
pub fn stderr_line(t: f64, level: Level, text: &str) -> String {
    let tag = match level {
        Level::Info => "",
        Level::Action => "ACTION: ",
        Level::Warning => "WARNING: ",
    };
    format!("fly: {} T+{t:.1}s {tag}{text}", utc_hms())
}

struct Runner<'a> {
    io: &'a mut RunIo,
    confirming: bool,
    t0: Option<f64>,
}

impl Runner<'_> {
    fn effects(&mut self, exec: &mut Executive, link: &Link, now: f64) {
        for e in exec.take_effects() {
            match e {
                Effect::Send(m) => {
                    link.send(&m);
                }
                Effect::Say(level, text) => {
                    let t = now - *self.t0.get_or_insert(now);
                    crate::cli::stderr_line(&stderr_line(t, level, &text));
                    if level != Level::Info
                        && let Some(v) = &self.io.voice
                    {
                        v.say(&text);
                    }
                }
                Effect::SaveState => {
                    if let Err(e) = exec.state.save(&self.io.state_path) {
                        crate::cli::stderr_line(&format!("fly: WARNING: cannot write the state file: {e}"));
                    }
                }
                Effect::Log(topic, v) => {
                    if let Some(log) = self.io.log.as_mut()
                        && let Err(e) = log.write(topic, now, v)
                    {
                        crate::cli::stderr_line(&format!("fly: WARNING: {e}; the flight log stops here"));
                        self.io.log = None;
                    }
                }
                Effect::Confirm(text) => {
                    crate::cli::stderr_line(&format!("fly: {text}"));
                    crate::cli::stderr_line("fly: press y to fly, any other key to cancel");
                    self.confirming = true;
                }
            }
        }
    }
}

/// Runs `exec` over `link` until it ends; returns how.
pub fn run(exec: &mut Executive, link: &Link, io: &mut RunIo) -> Result<Outcome> {
    let mut clock = VehicleClock::new();
    let mut r = Runner {
        io,
        confirming: false,
        t0: None,
    };
    let mut last_tick = f64::NEG_INFINITY;
    let mut signals_seen = 0;
    loop {
        let now = clock.now();
        let due = exec
            .next_deadline()
            .unwrap_or(f64::INFINITY)
            .min(last_tick + 0.02);
        let wait = ((due - now) / clock.rate()).clamp(0.0002, 0.02);
        if let Some((h, m)) = link.recv_timeout(Duration::from_secs_f64(wait)) {
            let mut batch = vec![(h, m)];
            while let Some(x) = link.try_recv() {
                batch.push(x);
                if batch.len() > 200 {
                    break;
                }
            }
            for (h, m) in batch {
                if h.system_id == 1
                    && let Some(t) = stamp_of(&m)
                {
                    clock.stamp(t, Instant::now());
                }
                let now = clock.now();
                exec.on_message(now, &h, &m);
                if matches!(m, MavMessage::LOCAL_POSITION_NED(_)) {
                    exec.tick(now);
                    last_tick = now;
                }
                r.effects(exec, link, now);
            }
        }
        let now = clock.now();
        // The operator.
        let n = r.io.signals.load(Ordering::Relaxed);
        while signals_seen < n {
            signals_seen += 1;
            if r.confirming {
                r.confirming = false;
                exec.confirm(now, false);
            } else {
                exec.operator_stop(now);
            }
        }
        if let Some(k) = r.io.keys.as_ref().and_then(|k| k.try_key()) {
            if r.confirming {
                r.confirming = false;
                exec.confirm(now, k == b'y' || k == b'Y');
            } else {
                exec.operator_stop(now);
            }
        }
        if now >= due - 1e-4 || now - last_tick >= 0.02 {
            exec.tick(now);
            last_tick = now;
        }
        r.effects(exec, link, now);
        if let Some(o) = exec.outcome.clone() {
            r.effects(exec, link, now);
            // The vehicle's own GUID_TIMEOUT given back: a second at most for its echo.
            let until = Instant::now() + Duration::from_secs(1);
            while exec.restoring(clock.now()) && Instant::now() < until {
                if let Some((h, m)) = link.recv_timeout(Duration::from_millis(20)) {
                    exec.on_message(clock.now(), &h, &m);
                }
                r.effects(exec, link, clock.now());
            }
            if let Err(e) = exec.state.save(&r.io.state_path) {
                crate::cli::stderr_line(&format!("fly: WARNING: cannot write the state file: {e}"));
            }
            if let Some(mut log) = r.io.log.take() {
                log.finish()?;
            }
            // Give the last messages (the valve release) time to leave.
            std::thread::sleep(Duration::from_millis(50));
            return Ok(o);
        }
    }
}

/// Whether a message to the vehicle at vehicle time `t` arrives ([`LockStep::uplink`]).
pub type Uplink = Box<dyn FnMut(f64, &MavMessage) -> bool>;

/// The executive against the simulator library, one physics step at a time.
pub struct LockStep {
    /// The simulated world.
    pub sim: crate::sim::Sim,
    /// The executive.
    pub exec: Executive,
    /// Every line the executive said, with its vehicle time.
    pub said: Vec<(f64, Level, String)>,
    /// Flight-log records, when kept.
    pub records: Vec<(f64, &'static str, serde_json::Value)>,
    /// Keep flight-log records.
    pub keep_records: bool,
    /// Messages sent to the vehicle.
    pub sent: usize,
    /// When set, a message to the vehicle arrives only if this says so (vehicle time, the
    /// message): a lossy uplink.
    pub uplink: Option<Uplink>,
    last_tick: f64,
}

impl LockStep {
    /// Pairs a simulator with an executive.
    pub fn new(sim: crate::sim::Sim, exec: Executive) -> LockStep {
        LockStep {
            sim,
            exec,
            said: Vec::new(),
            records: Vec::new(),
            keep_records: false,
            sent: 0,
            uplink: None,
            last_tick: f64::NEG_INFINITY,
        }
    }

    fn effects(&mut self) {
        let now = self.sim.t;
        let gcs = mavlink::MavHeader {
            system_id: 255,
            component_id: 191,
            sequence: 0,
        };
        for e in self.exec.take_effects() {
            match e {
                Effect::Send(m) => {
                    self.sent += 1;
                    if self.uplink.as_mut().is_none_or(|pass| pass(now, &m)) {
                        self.sim.handle(&gcs, &m);
                    }
                }
                Effect::Say(l, t) => self.said.push((now, l, t)),
                Effect::Confirm(_) => self.exec.confirm(now, true),
                Effect::Log(topic, v) => {
                    if self.keep_records {
                        self.records.push((now, topic, v));
                    }
                }
                Effect::SaveState => {}
            }
        }
    }

    /// Runs until the executive ends or the simulated time reaches `until`; `each` is called
    /// every step (to inject an operator's stop, for instance).
    pub fn run(&mut self, until: f64, mut each: impl FnMut(&mut LockStep)) -> Option<Outcome> {
        let hdr = mavlink::MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        while self.sim.t < until && !self.sim.finished() {
            self.sim.step();
            let now = self.sim.t;
            for m in self.sim.take_outbox() {
                self.exec.on_message(now, &hdr, &m);
                if matches!(m, MavMessage::LOCAL_POSITION_NED(_)) {
                    self.exec.tick(now);
                    self.last_tick = now;
                }
                self.effects();
            }
            let due = self.exec.next_deadline().is_some_and(|d| d <= now + 1e-9);
            if due || now - self.last_tick >= 0.02 - 1e-9 {
                self.exec.tick(now);
                self.last_tick = now;
            }
            self.effects();
            each(self);
            if self.exec.outcome.is_some() {
                return self.exec.outcome.clone();
            }
        }
        self.exec.outcome.clone()
    }
}

/// Plans and harnesses for tests and benchmarks.
pub mod testing {
    use super::LockStep;
    use crate::doc::{Cap, Color, Document, Path, Role, Spray, Wall};
    use crate::fly::mission::{Executive, Options};
    use crate::fly::source::{AutopilotPose, WallDistance};
    use crate::fly::state::State;
    use crate::sim::{Config, Sim};

    /// A path through `points` with straight 0.3 m leads, `speed` and spray trigger points as
    /// plan-spray computes them for `latency`.
    pub fn path(id: &str, points: Vec<[f64; 2]>, speed: f64, latency: f64) -> Path {
        let mut p = Path::new(
            id,
            Role::Stroke,
            Color([0xd0, 0x30, 0x20]),
            Cap::Thin,
            0.04,
            points,
        );
        let n = p.points.len();
        let (a, b) = (p.points[0], p.points[1]);
        let l = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let t = [(b[0] - a[0]) / l, (b[1] - a[1]) / l];
        p.lead_in = Some(vec![[a[0] - 0.3 * t[0], a[1] - 0.3 * t[1]], a]);
        let (c, d) = (p.points[n - 2], p.points[n - 1]);
        let l = ((d[0] - c[0]).powi(2) + (d[1] - c[1]).powi(2)).sqrt();
        let t = [(d[0] - c[0]) / l, (d[1] - c[1]) / l];
        p.lead_out = Some(vec![d, [d[0] + 0.3 * t[0], d[1] + 0.3 * t[1]]]);
        p.speed = Some(speed);
        let len = p.length();
        p.spray = Some(Spray {
            on: 0.3 - speed * latency,
            off: 0.3 + len - speed * latency,
            latency,
            close_latency: Some(latency),
            extra: crate::doc::Extra::new(),
        });
        p
    }

    /// A small plan on a 6 x 4 m wall: the paths given.
    pub fn plan(paths: Vec<Path>) -> Document {
        Document {
            wall: Some(Wall {
                width: Some(6.0),
                height: Some(4.0),
                origin_height: 0.0,
                background: None,
                extra: Default::default(),
            }),
            paths,
            ..Document::default()
        }
    }

    /// The simulator configured as the fly tests use it: calm, on the ground at (2, 0, 2).
    pub fn sim_config() -> Config {
        Config {
            start: [2.0, 0.0, 2.0],
            color: Color([0xd0, 0x30, 0x20]),
            ..Config::default()
        }
    }

    /// When paint starts in a lock-step flight of `doc` (deterministic, so a fault can be placed
    /// into the pass of a second run), simulated seconds.
    pub fn paint_start(doc: &Document, cfg: &Config) -> f64 {
        let mut dry = harness(doc.clone(), cfg.clone(), Options::default());
        dry.run(400.0, |_| {});
        dry.sim.paint_log().first().expect("the dry run paints").t
    }

    /// A lock-step harness flying every path of `doc`, connecting as the autopilot powers up
    /// (fly waits out its 45 s boot).
    pub fn harness(doc: Document, cfg: Config, opts: Options) -> LockStep {
        harness_booted(doc, cfg, opts, 0.0)
    }

    /// As [`harness`], connecting `uptime` simulated seconds after the autopilot powered up,
    /// as `sim --uptime` does (the binary tests use 60: booted and armable).
    pub fn harness_booted(doc: Document, cfg: Config, opts: Options, uptime: f64) -> LockStep {
        let picked: Vec<usize> = (0..doc.paths.len()).collect();
        let state = State::new(&doc, "test");
        let src = AutopilotPose::new(opts.frame, WallDistance::Sensor, opts.lidar_latency);
        let opts = Options { yes: true, ..opts };
        let mut sim = Sim::new(cfg);
        sim.run_until(uptime);
        sim.take_outbox();
        LockStep::new(sim, Executive::new(opts, doc, picked, state, Box::new(src)))
    }
}

/// The painted-accuracy benchmark (`make bench`, benches/fly.rs): fly against the
/// waypoint-chasing baseline in wind, in lock-step, scored by `score`.
pub mod accuracy {
    use super::testing::{harness, path, plan, sim_config};
    use crate::doc::Document;
    use crate::fly::mission::{Controller, Options, Outcome};
    use crate::sim::Config;

    /// The benchmark's plan: five strokes (horizontal, vertical, diagonal, an arc, a faster line).
    pub fn bench_plan() -> Document {
        bench_plan_with(0.15, 0.15)
    }

    /// [`bench_plan`] planned for a valve of these opening and closing latencies, s.
    pub fn bench_plan_with(open: f64, close: f64) -> Document {
        let mut doc = bench_plan_at();
        for p in &mut doc.paths {
            let (v, len) = (p.speed.unwrap_or(0.5), p.length());
            let lead = p
                .lead_in
                .as_ref()
                .map_or(0.0, |l| crate::geom::polyline_length(l));
            if let Some(sp) = p.spray.as_mut() {
                sp.latency = open;
                sp.close_latency = Some(close);
                sp.on = lead - v * open;
                sp.off = lead + len - v * close;
            }
        }
        doc
    }

    fn bench_plan_at() -> Document {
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

    /// One benchmark run's figures.
    struct Row {
        rms: f64,
        p95: f64,
        start: f64,
        stop: f64,
        cv: f64,
        duty: f64,
        coverage: f64,
        crashed: bool,
        /// What the simulator called the crash (the nozzle or the guard on the wall).
        hit_wall: Option<String>,
        /// Ended off the wall because of the wind (`Options::max_wind_push`).
        wind: bool,
        /// Mean painted line width, m, and its coefficient of variation (the wall distance's
        /// steadiness: the thin cap's line widens 0.46 mm per mm of distance).
        width: f64,
        width_cv: f64,
    }

    /// Flies `doc` with `controller` at `wind` m/s (gusts of half), seed `seed`.
    fn run(doc: &Document, controller: Controller, wind: f64, seed: u64) -> Row {
        run_gusts(doc, controller, wind, wind / 2.0, seed)
    }

    /// [`run`] with gusts of standard deviation `gust` m/s.
    fn run_gusts(doc: &Document, controller: Controller, wind: f64, gust: f64, seed: u64) -> Row {
        run_fit(doc, controller, wind, gust, seed).0
    }

    /// [`run`], and the valve's latencies as `score` reads them from the paint.
    fn run_fit(
        doc: &Document,
        controller: Controller,
        wind: f64,
        gust: f64,
        seed: u64,
    ) -> (Row, Option<crate::score::ValveFit>) {
        let cfg = Config {
            wind: [wind, 0.0, 0.0],
            gust,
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
        let rep = crate::score::score(doc, h.sim.paint_log(), &crate::score::Options::default())
            .expect("the plan scores");
        let n = rep.paths.len() as f64;
        let mean_abs = |f: &dyn Fn(&crate::score::PathScore) -> Option<f64>| {
            rep.paths.iter().filter_map(f).map(f64::abs).sum::<f64>() / n
        };
        let widths: Vec<f64> = h.sim.paint_log().iter().map(|s| s.width).collect();
        let width = widths.iter().sum::<f64>() / widths.len().max(1) as f64;
        let width_cv = (widths.iter().map(|w| (w - width).powi(2)).sum::<f64>() / widths.len().max(1) as f64)
            .sqrt()
            / width.max(1e-9);
        let sum = h.sim.summary();
        let fit = rep.valve.clone();
        let row = Row {
            rms: rep.cross_track.rms,
            p95: rep.cross_track.p95,
            start: mean_abs(&|p| p.start_offset),
            stop: mean_abs(&|p| p.end_offset),
            cv: rep.paths.iter().map(|p| p.speed.cv).sum::<f64>() / n,
            duty: sum.paint_used_g / h.sim.cfg.flow / sum.flight_time.max(1e-9),
            coverage: rep.coverage,
            crashed,
            hit_wall: h.sim.crash.as_ref().map(|c| c.what.clone()),
            wind: matches!(&out, Some(Outcome::Aborted(w)) if w.contains("wind")),
            width,
            width_cv,
        };
        (row, fit)
    }

    /// The ends with a calibrated valve, in calm air: fly the plan, let `score` read the unit's
    /// latencies from where paint started and stopped, plan again with them (as the crew does
    /// with `plan-spray --latency --close-latency`), fly again; then both plans in 2 m/s wind
    /// (gusts of 1). The markdown table: before and after, mean |start| and |stop| offsets, mm.
    pub fn calibration_table() -> String {
        let (first, fit, second, refit) = calibration();
        let mut out = String::from(
            "| valve in the plan | wind m/s (gust sd) | open s | close s | start mm | stop mm |\n|---|---|---|---|---|---|\n",
        );
        let mut row = |what: &str, wind: f64, open: f64, close: f64, r: &Row| {
            out += &format!(
                "| {what} | {wind:.0} ({:.1}) | {open:.3} | {close:.3} | {:.1} | {:.1} |\n",
                wind / 2.0,
                r.start * 1000.0,
                r.stop * 1000.0
            );
        };
        row("assumed", 0.0, fit.planned_open, fit.planned_close, &first);
        row("fitted by score", 0.0, fit.open, fit.close, &second);
        // The crew calibrates once, in the morning's calm, and paints in the day's wind.
        let calibrated = bench_plan_with(fit.open, fit.close);
        let wind = 2.0;
        let before = run(&bench_plan(), Controller::Fly, wind, 7);
        let after = run(&calibrated, Controller::Fly, wind, 7);
        row("assumed", wind, fit.planned_open, fit.planned_close, &before);
        row("fitted by score (calm)", wind, fit.open, fit.close, &after);
        out += &format!(
            "(the second calm flight's own fit: {:.3} / {:.3} s)\n",
            refit.open, refit.close
        );
        out
    }

    /// The flights of [`calibration_table`]: the first, `score`'s fit of it, the second (planned
    /// with that fit), its own fit.
    fn calibration() -> (Row, crate::score::ValveFit, Row, crate::score::ValveFit) {
        let (first, fit) = run_fit(&bench_plan(), Controller::Fly, 0.0, 0.0, 7);
        let fit = fit.expect("the calm flight paints every path whole");
        let (second, refit) = run_fit(
            &bench_plan_with(fit.open, fit.close),
            Controller::Fly,
            0.0,
            0.0,
            7,
        );
        (first, fit, second, refit.expect("and again"))
    }

    /// Mean |start| and |stop| offsets, m, before and after the calibration.
    pub fn calibrated_ends() -> ([f64; 2], [f64; 2]) {
        let (a, _, b, _) = calibration();
        ([a.start, a.stop], [b.start, b.stop])
    }

    /// Runs the accuracy benchmark and returns its markdown table: gusts of a standard
    /// deviation of half the mean wind.
    pub fn table() -> String {
        table_with([0.0, 2.0, 4.0, 6.0], 0.5)
    }

    /// The benchmark at 2, 4 and 6 m/s with gusts *peaking* at half the mean wind, as a
    /// forecast's "gusts of 2 m/s" means: a standard deviation of a fifth of the mean (gusts
    /// peak at 2-3 standard deviations).
    pub fn peak_gust_table() -> String {
        table_with([2.0, 4.0, 6.0], 0.2)
    }

    /// Seeds of [`seeds_table`].
    pub const SEEDS: std::ops::RangeInclusive<u64> = 1..=8;

    /// The peak-gust benchmark ([`peak_gust_table`], and calm air) flown with each of [`SEEDS`]:
    /// one seed's figures move by a fifth with any change of timing (the gusts that meet a path
    /// are another stretch of the same draw), so a change of the law is judged on these. Per
    /// wind and controller: the flights that painted to the end, and over them the mean (and
    /// range) of the cross-track RMS, the mean p95, |start|, |stop|; the coverage over all.
    pub fn seeds_table() -> String {
        let doc = bench_plan();
        let mut out = String::new();
        out += "| wind m/s (gust sd) | controller | finished | xt rms mm, mean (range) | xt p95 mm | start mm | stop mm | width mm | width cv | coverage |\n";
        out += "|---|---|---|---|---|---|---|---|---|---|\n";
        let n = SEEDS.count();
        for wind in [0.0, 2.0, 4.0, 6.0] {
            let gust = wind * 0.2;
            let mut means = Vec::new();
            for (name, c) in [("fly", Controller::Fly), ("waypoint", Controller::Waypoint)] {
                let rows: Vec<Row> = SEEDS.map(|seed| run_gusts(&doc, c, wind, gust, seed)).collect();
                let done: Vec<&Row> = rows.iter().filter(|r| !r.crashed).collect();
                let coverage = rows.iter().map(|r| r.coverage).sum::<f64>() / n as f64;
                let mean =
                    |f: &dyn Fn(&Row) -> f64| done.iter().map(|r| f(r)).sum::<f64>() / done.len() as f64;
                let figures = if done.is_empty() {
                    "n/a | n/a | n/a | n/a | n/a | n/a".to_string()
                } else {
                    let lo = done.iter().map(|r| r.rms).fold(f64::INFINITY, f64::min);
                    let hi = done.iter().map(|r| r.rms).fold(0.0, f64::max);
                    means.push([mean(&|r| r.rms), mean(&|r| r.p95)]);
                    format!(
                        "{:.1} ({:.1}-{:.1}) | {:.1} | {:.1} | {:.1} | {:.1} | {:.3}",
                        mean(&|r| r.rms) * 1000.0,
                        lo * 1000.0,
                        hi * 1000.0,
                        mean(&|r| r.p95) * 1000.0,
                        mean(&|r| r.start) * 1000.0,
                        mean(&|r| r.stop) * 1000.0,
                        mean(&|r| r.width) * 1000.0,
                        mean(&|r| r.width_cv)
                    )
                };
                out += &format!(
                    "| {wind:.0} ({gust:.1}) | {name} | {} of {n} | {figures} | {:.0}% |\n",
                    done.len(),
                    coverage * 100.0
                );
            }
            if let [f, w] = means[..] {
                out += &format!(
                    "| {wind:.0} | waypoint / fly | | {:.1}x | {:.1}x | | | | | |\n",
                    w[0] / f[0].max(1e-9),
                    w[1] / f[1].max(1e-9)
                );
            }
        }
        out
    }

    /// The markdown table at `winds` m/s with gusts of standard deviation `gust_share` of each.
    fn table_with<const N: usize>(winds: [f64; N], gust_share: f64) -> String {
        let mut out = String::new();
        let doc = bench_plan();
        out += "| wind m/s (gust sd) | controller | xt rms mm | xt p95 mm | start mm | stop mm | speed cv | duty | coverage |\n";
        out += "|---|---|---|---|---|---|---|---|---|\n";
        for wind in winds {
            let gust = wind * gust_share;
            let mut rows = Vec::new();
            for (name, c) in [("fly", Controller::Fly), ("waypoint", Controller::Waypoint)] {
                let r = run_gusts(&doc, c, wind, gust, 7);
                out += &format!(
                    "| {wind:.0} ({gust:.1}) | {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {:.2} | {:.0}%{} |\n",
                    r.rms * 1000.0 + 0.0,
                    r.p95 * 1000.0 + 0.0,
                    r.start * 1000.0 + 0.0,
                    r.stop * 1000.0 + 0.0,
                    r.cv + 0.0,
                    r.duty + 0.0,
                    r.coverage * 100.0 + 0.0,
                    match (r.crashed, &r.hit_wall) {
                        (_, Some(what)) => format!(" (crashed: {what})"),
                        (true, None) if r.wind => " (flew home: wind over --max-wind-push)".into(),
                        (true, None) => " (did not finish)".into(),
                        _ => String::new(),
                    }
                );
                rows.push(r);
            }
            if rows.iter().any(|r| r.crashed) {
                // Ratios of flights that did not finish compare different stretches of paint.
                out += &format!("| {wind:.0} | waypoint / fly | n/a | n/a | n/a | n/a | | | |\n");
            } else {
                out += &format!(
                    "| {wind:.0} | waypoint / fly | {:.1}x | {:.1}x | {:.1}x | {:.1}x | | | |\n",
                    rows[1].rms / rows[0].rms.max(1e-9),
                    rows[1].p95 / rows[0].p95.max(1e-9),
                    rows[1].start / rows[0].start.max(1e-9),
                    rows[1].stop / rows[0].stop.max(1e-9),
                );
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use crate::fly::mission::{Options, Outcome};

    #[test]
    #[ignore]
    fn accuracy_table() {
        println!("{}", super::accuracy::table());
    }

    #[test]
    fn a_valve_calibrated_from_score_starts_and_stops_paint_within_1_cm_of_the_ends() {
        // The sim's unit (seed 7) is ~45 ms slower than the 0.15 s the plan assumed: paint
        // starts and stops ~2 cm late. Planned again with score's fit, within 1 cm.
        let (before, after) = super::accuracy::calibrated_ends();
        assert!(before[0] > 0.015 && before[1] > 0.015, "{before:?}");
        assert!(after[0] < 0.01 && after[1] < 0.01, "{after:?}");
    }

    /// Closed circles of radius 0.15-0.5 m (thin cap, a 0.3 m straight lead-in) at 0.4 and
    /// 0.6 m/s in calm air: what fly paints as the lateral acceleration v²/R grows (`cargo test
    /// --release --lib circle_table -- --ignored --nocapture`; docs/benchmarks.md).
    #[test]
    #[ignore]
    fn circle_table() {
        println!("| radius m | speed m/s | v²/R m/s² | xt rms mm | xt p95 mm | coverage | fly said |");
        println!("|---|---|---|---|---|---|---|");
        for r in [0.15, 0.23, 0.35, 0.5] {
            for v in [0.4, 0.6] {
                let pts: Vec<[f64; 2]> = (0..=120)
                    .map(|i| {
                        let a = -std::f64::consts::FRAC_PI_2 + i as f64 / 120.0 * std::f64::consts::TAU;
                        [2.0 + r * a.cos(), 2.0 + r + r * a.sin()]
                    })
                    .collect();
                let mut p = path("c", pts, v, 0.15);
                p.closed = true;
                let doc = plan(vec![p]);
                let mut h = harness(doc.clone(), sim_config(), Options::default());
                h.run(600.0, |_| {});
                let rep = crate::score::score(&doc, h.sim.paint_log(), &crate::score::Options::default())
                    .expect("the plan scores");
                let said = h
                    .said
                    .iter()
                    .map(|(_, _, s)| s.as_str())
                    .find(|s| s.contains("skipped:") || s.contains("interrupted"))
                    .unwrap_or("");
                println!(
                    "| {r} | {v} | {:.2} | {:.1} | {:.1} | {:.0}% | {said} |",
                    v * v / r,
                    rep.cross_track.rms * 1000.0,
                    rep.cross_track.p95 * 1000.0,
                    rep.coverage * 100.0
                );
            }
        }
    }

    #[test]
    fn the_aim_score_measures_is_what_fly_corrects() {
        // The crew's calibration: a flight of lines in three directions, score's aim fit (the
        // downwash puts the paint a few mm low), and the same flight again with --aim-offset
        // set to it: the paint then lands on the paths, not beside them.
        let doc = plan(vec![
            path("right", vec![[1.0, 1.5], [3.0, 1.5]], 0.5, 0.15),
            path("left", vec![[3.0, 1.9], [1.0, 1.9]], 0.5, 0.15),
            path("up", vec![[3.6, 1.2], [3.6, 2.4]], 0.5, 0.15),
        ]);
        let fly = |aim: [f64; 2]| {
            let opts = Options {
                aim_offset: aim,
                ..Options::default()
            };
            let mut h = harness(doc.clone(), sim_config(), opts);
            let out = h.run(600.0, |_| {});
            assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?}");
            crate::score::score(&doc, h.sim.paint_log(), &crate::score::Options::default())
                .expect("the plan scores")
        };
        let first = fly([0.0, 0.0]);
        let aim = first.aim.clone().expect("an aim fit");
        eprintln!("{}", first.table());
        assert!(aim.y < -0.001, "the paint lands low: {aim:?}");
        let second = fly([aim.x, aim.y]);
        eprintln!("{}", second.table());
        let left = second.aim.clone().expect("an aim fit");
        assert!(
            left.x.hypot(left.y) < 0.5 * aim.x.hypot(aim.y),
            "{aim:?} then {left:?}"
        );
        for (a, b) in first.paths.iter().zip(&second.paths) {
            assert!(b.coverage > 0.95, "{}: {:.3}", b.id, b.coverage);
            assert!(
                b.cross_track.mean.abs() < 0.001 || b.cross_track.mean.abs() < 0.5 * a.cross_track.mean.abs(),
                "{}: mean cross-track {:.2} mm then {:.2} mm",
                b.id,
                a.cross_track.mean * 1000.0,
                b.cross_track.mean * 1000.0
            );
        }
        assert!(
            second.cross_track.rms < first.cross_track.rms,
            "{} then {}",
            first.cross_track.rms,
            second.cross_track.rms
        );
    }

    #[test]
    #[ignore]
    fn peak_gust_table() {
        println!("{}", super::accuracy::peak_gust_table());
    }

    #[test]
    #[ignore]
    fn seeds_table() {
        println!("{}", super::accuracy::seeds_table());
    }

    #[test]
    #[ignore]
    fn calibration_table() {
        println!("{}", super::accuracy::calibration_table());
    }

    #[test]
    fn a_lock_step_flight_paints_a_line() {
        let doc = plan(vec![path("h", vec![[1.0, 1.5], [3.0, 1.5]], 0.5, 0.15)]);
        let mut h = harness(doc.clone(), sim_config(), Options::default());
        let out = h.run(300.0, |_| {});
        for (t, _, s) in &h.said {
            eprintln!("{t:7.2} {s}");
        }
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?}");
        let rep = crate::score::score(&doc, h.sim.paint_log(), &crate::score::Options::default()).unwrap();
        eprintln!("{}", rep.table());
        assert!(rep.coverage > 0.95);
    }
    /// Times of a lock-step flight of `doc`: when each path was announced (its route begun,
    /// the drone off the wall), when fly said every path was painted, and when it was airborne.
    fn announced(doc: &crate::doc::Document) -> (Vec<f64>, f64, f64) {
        let mut h = harness(doc.clone(), sim_config(), Options::default());
        let out = h.run(1500.0, |_| {});
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?}");
        let marks: Vec<f64> = h
            .said
            .iter()
            .filter(|(_, _, s)| s.starts_with("path ") && s.contains(": painting "))
            .map(|(t, _, _)| *t)
            .collect();
        let first_said = |start: &str| {
            h.said
                .iter()
                .find(|(_, _, s)| s.starts_with(start))
                .map(|(t, _, _)| *t)
                .unwrap_or_else(|| panic!("fly says '{start}...'"))
        };
        let end = first_said("every path painted");
        let airborne = first_said("airborne");
        assert_eq!(marks.len(), doc.paths.len(), "one pass each, no retry");
        (marks, end, airborne)
    }

    /// A plan as infill and plan-spray lay one out: short and long fill lines at 0.4 m/s a fill
    /// spacing apart, strokes at 0.6 m/s, hops from 5 cm to 3 m.
    fn timing_plan() -> crate::doc::Document {
        let mut paths = Vec::new();
        for k in 0..6 {
            let y = 1.2 + 0.05 * f64::from(k);
            let (a, b) = if k % 2 == 0 {
                (1.0, 1.6 + 0.3 * f64::from(k))
            } else {
                (2.9, 1.2)
            };
            paths.push(path(&format!("f{k}"), vec![[a, y], [b, y]], 0.4, 0.15));
        }
        paths.push(path("s0", vec![[1.0, 2.6], [4.0, 2.6]], 0.6, 0.15));
        paths.push(path("s1", vec![[4.5, 1.0], [4.5, 3.0]], 0.6, 0.15));
        paths.push(path("s2", vec![[1.5, 3.2], [1.8, 3.2]], 0.6, 0.15));
        plan(paths)
    }

    #[test]
    fn fly_takes_the_time_its_timing_model_gives() {
        use crate::fly::timing::{Pass, Profile};
        let doc = timing_plan();
        let (marks, end, _) = announced(&doc);
        let prof = Options::default().profile();
        let mut model = Vec::new();
        let mut hops = 0;
        for (i, p) in doc.paths.iter().enumerate() {
            let pass = prof.pass(&Pass::of(p));
            let hop = if i == 0 {
                None
            } else {
                let (a, b) = (Profile::pass_end(&doc.paths[i - 1]), prof.pass_start(p));
                let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                hops += usize::from(prof.hops(d));
                Some(prof.between(d))
            };
            model.push((hop, pass));
        }
        // The plan has both: fill lines a hop apart, strokes farther.
        assert!(hops >= 4 && hops < doc.paths.len() - 1, "{hops} hops");
        // From path i's announcement (after the last pass's brake) to path i+1's: the way from
        // the last pass to i's run-up (brake included), its pass, its brake.
        let mut measured_total = 0.0;
        let mut model_total = 0.0;
        for i in 1..doc.paths.len() {
            let next = marks.get(i + 1).copied().unwrap_or(end);
            let measured = next - marks[i];
            let (hop, pass) = model[i];
            let m = hop.unwrap_or(0.0) + pass;
            eprintln!(
                "{:>3} measured {measured:6.2} s, model {m:6.2} s (hop {:.2}, pass {pass:.2})",
                doc.paths[i].id,
                hop.unwrap_or(0.0)
            );
            assert!(
                (m / measured - 1.0).abs() < 0.15,
                "path {}: model {m:.2} s vs fly {measured:.2} s",
                doc.paths[i].id
            );
            measured_total += measured;
            model_total += m;
        }
        eprintln!("total measured {measured_total:.1} s, model {model_total:.1} s");
        assert!(
            (model_total / measured_total - 1.0).abs() < 0.1,
            "model {model_total:.1} s vs fly {measured_total:.1} s"
        );
    }

    /// Flies three fill lines 5 cm apart, back and forth, with `hop_distance`: how far the
    /// centre of mass got from the wall between the first pass's start and the last pass's
    /// end, the time that took, and the coverage.
    fn fill_lines(hop_distance: f64) -> (f64, f64, f64) {
        let doc = plan(vec![
            path("a", vec![[1.0, 1.5], [2.0, 1.5]], 0.4, 0.15),
            path("b", vec![[2.0, 1.55], [1.0, 1.55]], 0.4, 0.15),
            path("c", vec![[1.0, 1.6], [2.0, 1.6]], 0.4, 0.15),
        ]);
        let opts = Options {
            hop_distance,
            ..Options::default()
        };
        let mut h = harness(doc.clone(), sim_config(), opts);
        let mut track = Vec::new();
        let out = h.run(600.0, |h| track.push((h.sim.t, h.sim.body.pos[2])));
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?}");
        assert!(h.sim.crash.is_none());
        let log = h.sim.paint_log();
        let (first, last) = (log[0].t, log[log.len() - 1].t);
        let farthest = track
            .iter()
            .filter(|(t, _)| (first..=last).contains(t))
            .map(|&(_, d)| d)
            .fold(0.0, f64::max);
        let rep = crate::score::score(&doc, log, &crate::score::Options::default()).unwrap();
        (farthest, last - first, rep.coverage)
    }

    #[test]
    fn neighbouring_fill_lines_are_reached_by_a_hop_along_the_wall() {
        let standoff = Options::default().standoff();
        let (hop_far, hop_time, hop_cover) = fill_lines(crate::fly::timing::HOP_DISTANCE);
        let (out_far, out_time, out_cover) = fill_lines(0.0);
        eprintln!("hop: {hop_far:.3} m, {hop_time:.1} s; back off: {out_far:.3} m, {out_time:.1} s");
        // Hopping, the drone never left the wall between the first line and the third.
        assert!(
            hop_far < standoff + 0.05,
            "{hop_far} m from the wall while hopping"
        );
        // Without hops it backs off to the transit distance between them.
        let transit = Options::default().transit_distance;
        assert!(out_far > transit - 0.2, "{out_far} m");
        // The same paint, seconds sooner for each of the two hops.
        assert!(hop_cover > 0.95 && out_cover > 0.95, "{hop_cover} {out_cover}");
        assert!(
            out_time - hop_time > 2.0 * 5.0,
            "{hop_time} s against {out_time} s"
        );
    }

    #[test]
    fn plan_spray_budgets_the_time_fly_takes() {
        use crate::plan::spray;
        // The same lines with plan-spray's own speeds, valve timing and flight cut.
        let mut doc = timing_plan();
        for p in &mut doc.paths {
            p.speed = None;
            p.spray = None;
            if p.id.starts_with('f') {
                p.cap = crate::doc::Cap::Wide;
                p.width = 0.1;
            }
        }
        let opts = spray::Options::default();
        let (planned, _, _) = spray::plan(doc, &opts).expect("plan-spray plans it");
        // fly paints one colour and one cap a flight: the fills' flight, then the strokes'.
        assert_eq!(planned.flights.len(), 2, "{:?}", planned.flights);
        let f = &planned.flights[0];
        let mut fills = planned.clone();
        fills.paths.truncate(f.paths[1]);
        fills.flights.truncate(1);
        let (_, end, airborne) = announced(&fills);
        // From the hover after take-off to the last path's brake: the plan's flight less its
        // take-off, landing and the way home.
        let last = &fills.paths[fills.paths.len() - 1];
        let h = spray::home(&fills, &opts);
        let planned_s = f.time_s - opts.takeoff_s - opts.landing_s - spray::return_time(last, h, &opts)
            + crate::fly::timing::BRAKE;
        let flown_s = end - airborne;
        eprintln!("planned {planned_s:.1} s, flown {flown_s:.1} s");
        assert!(
            (planned_s / flown_s - 1.0).abs() < 0.15,
            "plan-spray {planned_s:.1} s vs fly {flown_s:.1} s"
        );
    }
}

#[cfg(test)]
mod lockstep_tests {
    use super::testing::*;
    use crate::fly::line::Line;
    use crate::fly::mission::{Options, Outcome};
    use crate::sim::{Config, Fault, FaultKind};

    /// Spray bursts along a line: arc-length intervals along its points.
    fn bursts(line: &Line, samples: &[crate::doc::paint_log::PaintSample]) -> Vec<[f64; 2]> {
        let mut out: Vec<[f64; 2]> = Vec::new();
        let mut last_t = f64::NEG_INFINITY;
        for s in samples {
            let u = line.project([s.x, s.y], line.paint_start + 1.0, 100.0).s - line.paint_start;
            if s.t - last_t > 0.05 || out.is_empty() {
                out.push([u, u]);
            }
            let b = out.last_mut().expect("pushed");
            b[0] = b[0].min(u);
            b[1] = b[1].max(u);
            last_t = s.t;
        }
        out
    }

    #[test]
    fn a_pass_whose_paint_goes_unrecorded_is_flown_again_only_as_a_retry() {
        // Each pass paints the whole line, and each time its record is taken away before fly
        // plans the next (as the camera chain once placed its start 11 cm late, pass after
        // pass): fly must count such a pass as a retry and, after --retries, skip the path,
        // not repaint it until the battery runs out.
        let doc = plan(vec![path("a", vec![[1.0, 1.5], [2.0, 1.5]], 0.5, 0.15)]);
        let opts = Options::default();
        let retries = opts.retries as usize;
        let mut h = harness(doc, sim_config(), opts);
        let mut erased = 0;
        let out = h.run(900.0, |h| {
            if let Some(st) = h.exec.state.paths.get_mut(&0)
                && !st.painted.0.is_empty()
            {
                st.painted.0.clear();
                erased += 1;
            }
        });
        let said: Vec<&String> = h.said.iter().map(|(_, _, s)| s).collect();
        let Some(Outcome::Finished(msg)) = &out else {
            panic!("{out:?} {said:?}");
        };
        assert!(msg.contains("1 path(s) skipped (a)"), "{msg}");
        let st = &h.exec.state.paths[&0];
        let why = st.skipped.as_deref().unwrap_or_default();
        assert!(why.contains("its paint not recorded"), "{why}");
        assert_eq!(st.retries as usize, retries + 1);
        // What the drone did: the line painted once, then again for each retry, then home.
        let line = Line::of(&h.exec.doc.paths[0]);
        let passes = bursts(&line, h.sim.paint_log());
        assert_eq!(passes.len(), retries + 1, "{passes:?}");
        assert_eq!(erased, retries + 1);
        for b in &passes {
            assert!(b[0] < 0.03 && b[1] > 0.97, "a whole pass: {passes:?}");
        }
        assert!(!h.sim.ap.armed && h.sim.body.pos[1] < 0.05, "landed and disarmed");
    }

    #[test]
    fn the_autopilot_refusing_the_valve_in_flight_ends_it_at_home() {
        // fly.md's safety table: the output passed preflight (SERVO9_FUNCTION 0), then the
        // autopilot refuses DO_SET_SERVO (its ack FAILED, as ArduPilot's ServoRelayEvents for an
        // output in use): here the output is given a motor's function once airborne.
        let doc = plan(vec![path("a", vec![[1.0, 1.5], [3.0, 1.5]], 0.5, 0.15)]);
        let mut h = harness(doc, sim_config(), Options::default());
        let mut taken = false;
        let out = h.run(400.0, |h| {
            if !taken && h.sim.body.pos[1] > 1.0 {
                h.sim.ap.params.set("SERVO9_FUNCTION", 33.0_f32);
                taken = true;
            }
        });
        let said: Vec<&String> = h.said.iter().map(|(_, _, s)| s).collect();
        match &out {
            Some(Outcome::Aborted(why)) => assert!(
                why.contains("the autopilot refused the valve command on servo output 9")
                    && why.contains("SERVO9_FUNCTION to 0"),
                "{why}"
            ),
            _ => panic!("{out:?} {said:?}"),
        }
        assert!(taken);
        assert!(h.sim.paint_log().is_empty(), "painted");
        assert!(!h.sim.ap.armed && h.sim.body.pos[1] < 0.05, "landed and disarmed");
        let home = h.sim.cfg.start;
        assert!(
            (h.sim.body.pos[0] - home[0]).abs() < 0.3,
            "at home: {:?}",
            h.sim.body.pos
        );
    }

    #[test]
    fn with_the_link_down_the_third_stop_leaves_fly_and_the_first_two_wait_for_it() {
        // The link cut for a minute while painting: the operator's first two keys are kept for
        // when it returns (nothing can reach the vehicle), the third ends fly (exit 1).
        let doc = plan(vec![path("a", vec![[1.0, 1.5], [3.5, 1.5]], 0.5, 0.15)]);
        let t0 = paint_start(&doc, &sim_config());
        let cfg = Config {
            faults: vec![Fault {
                kind: FaultKind::LinkLoss,
                at: t0 + 1.0,
                duration: 60.0,
                size: None,
            }],
            ..sim_config()
        };
        let mut h = harness(doc, cfg, Options::default());
        let mut pressed: Vec<f64> = Vec::new();
        let out = h.run(t0 + 30.0, |h| {
            let t = h.sim.t;
            if t > t0 + 4.0 && pressed.len() < 3 && pressed.last().is_none_or(|p| t - p > 1.0) {
                pressed.push(t);
                h.exec.operator_stop(t);
            }
        });
        let said: Vec<&String> = h.said.iter().map(|(_, _, s)| s).collect();
        assert_eq!(pressed.len(), 3, "{said:?}");
        match &out {
            Some(Outcome::Aborted(why)) => assert!(why.contains("link to the vehicle down"), "{why}"),
            _ => panic!("{out:?} {said:?}"),
        }
        assert!(
            said.iter().any(|s| s.contains("lands once it returns")),
            "{said:?}"
        );
        assert!(
            said.iter()
                .any(|s| s.contains("lands where the drone is once the link returns")),
            "{said:?}"
        );
        // It ended at the third key, a second after the second one, the link still down.
        assert!(
            h.sim.t < pressed[2] + 0.1 && !h.sim.link_up(),
            "{} {pressed:?}",
            h.sim.t
        );
    }

    /// A valve opening (DO_SET_SERVO to the pressed PWM) as fly sends it.
    fn is_opening(m: &crate::mav::dialect::MavMessage) -> bool {
        matches!(m, crate::mav::dialect::MavMessage::COMMAND_LONG(c)
            if c.command == crate::mav::dialect::MavCmd::MAV_CMD_DO_SET_SERVO
                && c.param2 == f32::from(Options::default().pwm_pressed))
    }

    /// The valve tests' plan: one 2.5 m line at 0.5 m/s, and its line.
    fn valve_line() -> (Line, crate::doc::Document) {
        let p = path("a", vec![[1.0, 1.5], [3.5, 1.5]], 0.5, 0.15);
        (Line::of(&p), plan(vec![p]))
    }

    #[test]
    fn the_paint_log_ends_each_stroke_where_the_valve_closed() {
        // The sim logs paint at --paint-rate (here 16 Hz, out of step with the valve's 50 Hz PWM
        // frames: 3 cm apart at 0.5 m/s) and, when the paint stops between two samples, its
        // last step too: a stroke ends where paint stopped, not up to a sample interval short
        // of it (score's stop errors and fly's seams read it).
        let (_, doc) = valve_line();
        let cfg = Config {
            paint_rate: 16.0,
            ..sim_config()
        };
        let mut h = harness(doc, cfg, Options::default());
        let (mut was_open, mut closed_at) = (false, Vec::new());
        h.run(400.0, |h| {
            if was_open && !h.sim.valve.open {
                closed_at.push(h.sim.t);
            }
            was_open = h.sim.valve.open;
        });
        let log = h.sim.paint_log();
        assert_eq!(closed_at.len(), 1, "one stroke: {closed_at:?}");
        let last = log.last().expect("painted").t;
        let dt = sim_config().dt;
        assert!(
            last < closed_at[0] && closed_at[0] - last <= dt + 1e-9,
            "last sample {last:.4} s, valve closed at {:.4} s (step {dt} s)",
            closed_at[0]
        );
        // Samples stay the paint rate's apart but for that last one, which (here) came between
        // two: only the stroke's last step gives a shorter interval.
        let gaps: Vec<f64> = log.windows(2).map(|w| w[1].t - w[0].t).collect();
        let (last_gap, regular) = gaps.split_last().expect("a stroke of many samples");
        assert!(
            regular.iter().all(|g| (g - 1.0 / 16.0).abs() < 1e-6 + dt),
            "{gaps:?}"
        );
        assert!(
            *last_gap < 1.0 / 16.0 - dt,
            "the last step not logged: {last_gap}"
        );
    }

    /// When `doc`'s first valve opening goes out (vehicle s) and how much of `line` is covered
    /// (m) in a flight without faults (lock-step is deterministic: a second run repeats it).
    fn dry_run(doc: &crate::doc::Document, line: &Line) -> (f64, f64) {
        let mut dry = harness(doc.clone(), sim_config(), Options::default());
        let opens = std::rc::Rc::new(std::cell::Cell::new(f64::NAN));
        let seen = opens.clone();
        dry.uplink = Some(Box::new(move |t, m| {
            if is_opening(m) && seen.get().is_nan() {
                seen.set(t);
            }
            true
        }));
        dry.run(400.0, |_| {});
        let b = bursts(line, dry.sim.paint_log());
        (opens.get(), cover_and_overlap(&b, line.painted_len()).0)
    }

    /// How much of `[0, len]` the bursts cover, and the longest stretch painted twice, m.
    fn cover_and_overlap(b: &[[f64; 2]], len: f64) -> (f64, f64) {
        let mut iv = crate::fly::line::Intervals::default();
        let mut twice = 0.0_f64;
        for (i, x) in b.iter().enumerate() {
            for y in &b[i + 1..] {
                twice = twice.max(x[1].min(y[1]) - x[0].max(y[0]));
            }
            iv.add(x[0].max(0.0), x[1].min(len));
        }
        (iv.covered(), twice)
    }

    #[test]
    fn a_lost_valve_opening_is_sent_again_and_paint_recorded_from_where_it_began() {
        // The first opening lost on the way (UDP drops it): neither an ack nor the servo output
        // shows it, so fly sends it again 0.15 s on; paint begins that much late, and the record
        // says so (the copy that arrived times it), so that the stretch it missed is painted
        // afterwards (not recorded painted, a gap).
        let (line, doc) = valve_line();
        let (_, base) = dry_run(&doc, &line);
        let mut h = harness(doc, sim_config(), Options::default());
        let mut dropped = 0;
        h.uplink = Some(Box::new(move |_, m| {
            let lose = is_opening(m) && dropped == 0;
            dropped += usize::from(lose);
            !lose
        }));
        let out = h.run(400.0, |_| {});
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?} {:?}", h.said);
        let b = bursts(&line, h.sim.paint_log());
        assert_eq!(b.len(), 2, "late, then the start painted after: {b:?}");
        // A copy went out VALVE_RESEND (0.15 s) after the first: 7.5 cm late at 0.5 m/s.
        assert!(
            b[0][0] > 0.05 && b[0][0] < 0.12,
            "the first burst began late: {b:?}"
        );
        let (covered, twice) = cover_and_overlap(&b, 2.5);
        assert!(
            covered > base - 0.01,
            "{covered} m of 2.5 covered ({base} unfaulted): {b:?}"
        );
        assert!(twice < 0.01, "{twice} m painted twice: {b:?}");
        let st = &h.exec.state.paths[&0];
        assert!(st.suspect.is_empty(), "{st:?}");
    }

    #[test]
    fn a_lost_valve_close_is_sent_again_and_the_paint_end_recorded_from_the_copy_that_arrived() {
        // The close at the path's end lost on the way: with nothing showing it (no ack, the
        // servo output still pressed) fly sends it again 0.15 s on, so paint runs on 7.5 cm at
        // 0.5 m/s, not the 30-60 cm of the half-second servo-output check alone (a flight of the
        // example mural had a 16 cm stroke run on 62 cm so).
        let (line, doc) = valve_line();
        let mut h = harness(doc, sim_config(), Options::default());
        let mut dropped = 0;
        let released = f32::from(Options::default().pwm_released);
        h.uplink = Some(Box::new(move |_, m| {
            let close = matches!(m, crate::mav::dialect::MavMessage::COMMAND_LONG(c)
                if c.command == crate::mav::dialect::MavCmd::MAV_CMD_DO_SET_SERVO && c.param2 == released);
            // The first close goes at connection; the second ends the paint.
            let lose = close && dropped < 2 && {
                dropped += 1;
                dropped == 2
            };
            !lose
        }));
        h.keep_records = true;
        let out = h.run(400.0, |_| {});
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?} {:?}", h.said);
        let b = bursts(&line, h.sim.paint_log());
        assert_eq!(b.len(), 1, "{b:?}");
        // 7.5 cm of the resend, 2.5 of the unit's latency over the plan's (~0.2 s against 0.15),
        // up to 1.7 of the latency's jitter and a control step.
        let over = b[0][1] - 2.5;
        assert!(
            over > 0.04 && over < 0.12,
            "ran on {over:.3} m past the end: {b:?}"
        );
        let late: Vec<f64> = h
            .records
            .iter()
            .filter(|r| r.1 == "/fly/valve" && r.2["event"] == "shown" && r.2["open"] == false)
            .filter_map(|r| r.2["late_s"].as_f64())
            .collect();
        assert!(late.iter().any(|&l| (l - 0.15).abs() < 0.03), "{late:?}");
        assert!(h.exec.state.finished(&h.exec.doc, &[0], 0.01));
    }

    #[test]
    fn a_valve_opening_the_link_lost_is_painted_again_and_marked_suspect() {
        // The link drops as the opening goes out (here just before: it did not arrive), and
        // nothing says whether it arrived: the stretch is recorded unpainted, painted again and
        // marked suspect (recording it painted left a 32 cm gap); anything painted twice lies in
        // what is marked. (Lost just after, the ack is back first and the paint is real: an
        // ordinary interruption.)
        let (line, doc) = valve_line();
        let (opens, base) = dry_run(&doc, &line);
        let cfg = Config {
            faults: vec![Fault {
                kind: FaultKind::LinkLoss,
                at: opens - 0.002,
                duration: 0.7,
                size: None,
            }],
            ..sim_config()
        };
        let mut h = harness(doc.clone(), cfg, Options::default());
        let out = h.run(400.0, |_| {});
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?} {:?}", h.said);
        let said: Vec<&String> = h.said.iter().map(|(_, _, s)| s).collect();
        assert!(
            said.iter().any(|s| s.contains("never showed the valve opening")),
            "{said:?}"
        );
        let b = bursts(&line, h.sim.paint_log());
        assert_eq!(
            b.len(),
            1,
            "the whole line in one pass, after the link came back: {b:?}"
        );
        let covered = cover_and_overlap(&b, 2.5).0;
        assert!(
            covered > base - 0.01,
            "{covered} m of 2.5 covered ({base} unfaulted): {b:?}"
        );
        let st = &h.exec.state.paths[&0];
        assert!(!st.suspect.is_empty(), "{st:?}");
        for (i, x) in b.iter().enumerate() {
            for y in &b[i + 1..] {
                let (lo, hi) = (x[0].max(y[0]), x[1].min(y[1]));
                assert!(
                    hi - lo < 0.01 || st.suspect.iter().any(|s| s[0] - 0.02 <= lo && hi <= s[1] + 0.02),
                    "painted twice at {lo:.3}..{hi:.3} m outside what is marked: {b:?} {st:?}"
                );
            }
        }
    }

    /// The link lost for 0.3, 0.7 or 1.6 s from every 60 ms of a 4 m line's pass (from 0.5 s
    /// before paint starts), three seeds, with the valve as planned (its unit's latency drawn
    /// in 0.1-0.2 s, the plan saying 0.15) and calibrated (the unit's latency the plan's): the
    /// worst coverage, seam (the gap, or the overlap outside what fly marked suspect, between
    /// one burst's end and the next one's start), start and end. Prints a table
    /// (docs/benchmarks.md, "Link-loss seams apart from the valve's calibration"); with the
    /// valve calibrated, every seam within 1.2 cm of the valve unit's own spread.
    #[test]
    #[ignore = "a table: 900 lock-step flights"]
    fn link_loss_table() {
        // The line's speed, m/s: a spread of valve delays (s) at it is one of paint (m).
        const SPEED: f64 = 0.5;
        let p = path("long", vec![[0.5, 1.5], [4.5, 1.5]], SPEED, 0.15);
        let line = Line::of(&p);
        let doc = plan(vec![p]);
        println!(
            "| valve | covered m of 4 | seam gap mm | seam overlap mm | seam beyond the valve's spread mm | start mm | end mm | twice outside suspect mm |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for calibrated in [false, true] {
            let (mut least, mut twice_worst) = (f64::INFINITY, 0.0_f64);
            let (mut gap, mut overlap, mut start, mut end) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
            let mut beyond = 0.0_f64;
            for seed in [sim_config().seed, 2, 3] {
                let mut cfg = Config { seed, ..sim_config() };
                if calibrated {
                    cfg.valve_latency = (0.15, 0.15);
                }
                let t0 = paint_start(&doc, &cfg);
                for k in 0..150_u32 {
                    let at = t0 - 0.5 + 0.06 * f64::from(k / 3);
                    let duration = [0.3, 0.7, 1.6][k as usize % 3];
                    let cfg = Config {
                        faults: vec![Fault {
                            kind: FaultKind::LinkLoss,
                            at,
                            duration,
                            size: None,
                        }],
                        ..cfg.clone()
                    };
                    let mut h = harness(doc.clone(), cfg, Options::default());
                    let out = h.run(600.0, |_| {});
                    assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?} {:?}", h.said);
                    let mut b = bursts(&line, h.sim.paint_log());
                    let suspect = h
                        .exec
                        .state
                        .paths
                        .get(&0)
                        .map(|p| p.suspect.clone())
                        .unwrap_or_default();
                    let marked =
                        |lo: f64, hi: f64| suspect.iter().any(|s| s[0] - 0.02 <= lo && hi <= s[1] + 0.02);
                    for (i, x) in b.iter().enumerate() {
                        for y in &b[i + 1..] {
                            let (lo, hi) = (x[0].max(y[0]), x[1].min(y[1]));
                            if !marked(lo, hi) {
                                twice_worst = twice_worst.max(hi - lo);
                            }
                        }
                    }
                    let covered = cover_and_overlap(&b, 4.0).0;
                    let ev = h.sim.summary().valve_events;
                    let spread = SPEED * (ev.max_delay - ev.min_delay);
                    assert!(!b.is_empty(), "nothing painted: {:?}", h.said);
                    b.sort_by(|x, y| x[0].total_cmp(&y[0]));
                    let mut worst_seam = 0.0_f64;
                    for w in b.windows(2) {
                        let seam = w[1][0] - w[0][1];
                        if seam < 0.0 && marked(w[1][0], w[0][1]) {
                            continue;
                        }
                        worst_seam = if seam.abs() > worst_seam.abs() {
                            seam
                        } else {
                            worst_seam
                        };
                        beyond = beyond.max(seam.abs() - spread);
                        gap = gap.max(seam);
                        overlap = overlap.max(-seam);
                    }
                    let (s, e) = (b[0][0], b.iter().map(|x| x[1]).fold(0.0, f64::max) - 4.0);
                    start = if s.abs() > start.abs() { s } else { start };
                    end = if e.abs() > end.abs() { e } else { end };
                    if covered < least || worst_seam.abs() > 0.012 {
                        eprintln!(
                            "calibrated {calibrated}, seed {seed}, lost {:+.2} s after paint began for {duration} s: {covered:.3} m covered, seam {worst_seam:+.3}, {b:.3?}, suspect {suspect:.3?}",
                            at - t0
                        );
                    }
                    least = least.min(covered);
                }
            }
            println!(
                "| {} | {least:.3} | {:.1} | {:.1} | {:.1} | {:+.1} | {:+.1} | {:.1} |",
                if calibrated { "calibrated" } else { "as planned" },
                gap * 1000.0,
                overlap * 1000.0,
                beyond * 1000.0,
                start * 1000.0,
                end * 1000.0,
                twice_worst * 1000.0
            );
            assert!(least > 3.94 && twice_worst < 0.05, "{least} {twice_worst}");
            assert!(
                !calibrated || beyond < 0.012,
                "calibrated: a seam {beyond} m beyond the valve's spread"
            );
        }
    }

    #[test]
    fn an_interrupted_path_is_finished_from_where_paint_stopped_within_1_cm() {
        // Seeds 1-12 gave seams of -0.7..8.8 mm with a jitter-free valve (the position noise,
        // 5 mm a fix, and the valve trigger's timing); five of them are checked here.
        for seed in [sim_config().seed, 2, 3, 6, 9] {
            seam_case(seed);
        }
    }

    fn seam_case(seed: u64) {
        let p = path("long", vec![[0.5, 1.5], [4.5, 1.5]], 0.5, 0.15);
        let line = Line::of(&p);
        let doc = plan(vec![p]);
        let cfg = Config {
            valve_latency: (0.15, 0.15),
            paint_rate: 500.0,
            seed,
            ..sim_config()
        };
        // A dry run (lock-step is deterministic) says when paint starts; the fault comes 2 s in.
        let t0 = paint_start(&doc, &cfg);
        let cfg = Config {
            faults: vec![Fault {
                kind: FaultKind::PositionLoss,
                at: t0 + 2.0,
                duration: 1.5,
                size: None,
            }],
            ..cfg
        };
        let mut h = harness(doc.clone(), cfg, Options::default());
        let out = h.run(400.0, |_| {});
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?} {:?}", h.said);
        let b = bursts(&line, h.sim.paint_log());
        assert_eq!(b.len(), 2, "interrupted once: {b:?}");
        let (first, second) = (b[0], b[1]);
        assert!(first[1] > 0.5 && first[1] < 3.5, "{b:?}");
        // The second burst starts where the first stopped: at most 1 cm of overlap or gap from
        // fly, plus what the valve unit's own spread of delays (the 50 Hz PWM frame and the
        // servo, which no client sees) moves the paint at 0.5 m/s.
        let ev = h.sim.summary().valve_events;
        let spread = 0.5 * (ev.max_delay - ev.min_delay);
        assert!(
            (second[0] - first[1]).abs() <= 0.01 + spread,
            "seed {seed}: seam {:.4} m (valve spread {:.4} m): {b:?}",
            second[0] - first[1],
            spread
        );
        assert!(
            first[0].abs() <= 0.01 + spread / 2.0 && (second[1] - 4.0).abs() <= 0.01 + spread / 2.0,
            "seed {seed}: {b:?}"
        );
        eprintln!(
            "seed {seed}: seam {:.4} m, valve spread {spread:.4} m",
            second[0] - first[1]
        );
    }
}

/// fly dying (killed, the companion computer crashing) leaves the autopilot flying its last
/// setpoint: a velocity (and acceleration, which ArduPilot integrates into it) for GUID_TIMEOUT,
/// then a stop; a position target to its end. Whatever the moment, that must not put the
/// nozzle on the wall.
#[cfg(test)]
mod blind_tests {
    use super::testing::*;
    use crate::fly::mission::{BLIND_CLEARANCE, Options};
    use crate::sim::{Config, physics};

    /// What fly dying at each of the moments of a flight of `doc` does (every `every` s while
    /// the nozzle is within 0.5 m of the wall): the smallest nozzle gap over the `watch` s after
    /// (m) and when fly died for it, the crashes in the 5 s after (a resumed fly has taken over
    /// by then: the binary tests' kill -9 and resume take 2-3 s), with how long after, and
    /// how many moments were tried.
    fn blind_flights(
        doc: crate::doc::Document,
        cfg: Config,
        opts: Options,
        every: f64,
        watch: f64,
    ) -> ((f64, f64), Vec<(f64, String)>, usize) {
        let mut h = harness(doc, cfg, opts);
        let mut next = 0.0;
        let mut worst = (f64::INFINITY, 0.0);
        let mut tried = 0;
        let mut crashes = Vec::new();
        h.run(600.0, |h| {
            let rig = h.sim.cfg.airframe.rig;
            let t = h.sim.t;
            if t < next || !h.sim.ap.armed || physics::nozzle_gap(&rig, &h.sim.pose()) > 0.5 {
                return;
            }
            next = t + every;
            tried += 1;
            let mut alone = h.sim.clone();
            while alone.t < t + 5.0 && !alone.finished() {
                alone.step();
                let g = physics::nozzle_gap(&rig, &alone.pose());
                if alone.t < t + watch && g < worst.0 {
                    worst = (g, t);
                }
            }
            if let Some(c) = &alone.crash {
                crashes.push((
                    c.t - t,
                    format!("fly dead at t={t:.2} s ({}): {c}", h.exec.doing()),
                ));
            }
        });
        (worst, crashes, tried)
    }

    #[test]
    fn guid_timeout_is_set_for_the_flight_and_given_back() {
        let doc = plan(vec![path("line", vec![[0.5, 1.5], [2.0, 1.5]], 0.5, 0.15)]);
        // (--guided-timeout, the vehicle's own, during the flight, said)
        for (asked, own, during, said) in [
            (0.5, 3.0, 0.5, true),
            (1.0, 3.0, 1.0, true),
            (0.0, 3.0, 3.0, false),
            // A resumed fly after a kill -9 finds the dead run's value: nothing to set.
            (0.5, 0.5, 0.5, false),
        ] {
            let opts = Options {
                guided_timeout: asked,
                ..Options::default()
            };
            let mut h = harness(doc.clone(), sim_config(), opts);
            h.sim.ap.params.set("GUID_TIMEOUT", own as f32);
            let mut seen = Vec::new();
            let out = h.run(400.0, |h| {
                if h.sim.ap.armed {
                    seen.push(h.sim.ap.params.get("GUID_TIMEOUT"));
                }
            });
            assert!(
                matches!(out, Some(crate::fly::mission::Outcome::Finished(_))),
                "{out:?}"
            );
            assert!(
                !seen.is_empty() && seen.iter().all(|v| *v == during),
                "{asked}: {seen:?}"
            );
            // Given back by fly's last tick (lock-step delivers it at once).
            assert_eq!(h.sim.ap.params.get("GUID_TIMEOUT"), own, "{asked}");
            let told = h
                .said
                .iter()
                .any(|(_, _, s)| s.contains(&format!("GUID_TIMEOUT {own} s -> {asked} s")));
            assert_eq!(told, said, "{asked}: {:?}", h.said);
        }
    }

    #[test]
    fn fly_dying_at_any_moment_leaves_the_nozzle_off_the_wall() {
        // A straight pass and a round one (the centripetal feed-forward is the largest
        // acceleration fly sends), in calm air and in a gusty wind.
        let doc = plan(vec![
            path("line", vec![[0.5, 1.5], [2.5, 1.5]], 0.5, 0.15),
            path(
                "round",
                (0..=24)
                    .map(|i| {
                        let a = i as f64 / 24.0 * std::f64::consts::TAU;
                        [3.5 + 0.5 * a.cos(), 2.0 + 0.5 * a.sin()]
                    })
                    .collect(),
                0.5,
                0.15,
            ),
        ]);
        // fly sets GUID_TIMEOUT to 0.5 s for the flight (--guided-timeout); an autopilot that
        // keeps its 3 s (--guided-timeout 0 here) gets setpoints limited for a 3 s blind flight.
        // Over the blind flight and the stop after it, the nozzle keeps the clearance the
        // setpoints leave (BLIND_CLEARANCE, 2 cm) less what the vehicle's own motion when fly
        // died adds (1 cm). Afterwards the hover is the autopilot's own: in calm air no crash
        // in the 5 s a resumed fly needs to take over. In gusts the 0.5 s blind flight never
        // reaches the wall, but the sim's hover drifts (its velocity hold has no position
        // feedback) and a gust towards the wall can push the stopped drone onto it 1.5-5 s
        // after fly died (docs/tools/fly.md: a limit); a 3 s blind flight meets such gusts too.
        for hold in [0.5, 0.0] {
            let blind = if hold > 0.0 { hold } else { 3.0 };
            let watch = blind + 1.5;
            let clearance = BLIND_CLEARANCE - 0.01;
            for (wind, gust) in [(0.0, 0.0), (2.0, 1.0)] {
                let cfg = Config {
                    wind: [wind, 0.0, 0.0],
                    gust,
                    ..sim_config()
                };
                let opts = Options {
                    guided_timeout: hold,
                    ..Options::default()
                };
                let ((gap, at), crashes, tried) = blind_flights(doc.clone(), cfg, opts, 0.25, watch);
                let soon: Vec<&String> = crashes.iter().filter(|c| c.0 <= blind).map(|c| &c.1).collect();
                let first = crashes.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
                eprintln!(
                    "--guided-timeout {hold}, wind {wind} m/s: {tried} moments, nearest {gap:.3} m (fly dead at t={at:.2} s); {} crashes within 5 s, the soonest {first:.2} s after",
                    crashes.len()
                );
                assert!(tried > 100, "{tried}");
                assert!(
                    hold == 0.0 || soon.is_empty(),
                    "crashes in the blind flight: {soon:#?}"
                );
                if gust == 0.0 {
                    assert!(crashes.is_empty(), "{crashes:#?}");
                    assert!(
                        gap > clearance,
                        "--guided-timeout {hold}: the nozzle came within {gap:.3} m of the wall (fly dead at t={at:.2} s)"
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod wind_tests {
    use super::testing::*;
    use crate::fly::mission::{Options, Outcome};
    use crate::sim::{Config, Fault, FaultKind};

    #[test]
    fn a_gust_during_a_pass_stops_the_paint_backs_off_and_the_path_is_finished_later() {
        // A step gust of 4 m/s straight at the wall (a push of ~0.8 m/s²) for 6 s, 2 s into
        // the paint: fly sees the wall distance closing, closes the valve and escapes (velocity
        // and acceleration away) before the pass's own limits (1.5 x --max-distance-error) or the
        // wind guard would act; the nozzle, 7.5 cm from the wall at the standoff, stays off it.
        gust_case(Options::default(), 4.0, Some("escaping away from it"), 0.5);
        // With limits too wide to break the pass off the escape acts all the same.
        let wide = Options {
            max_cross_track: 0.3,
            max_distance_error: 0.3,
            ..Options::default()
        };
        gust_case(wide, 4.0, Some("escaping away from it"), 0.5);
    }

    /// The gust tests' plan (one 4 m line at 0.5 m/s) and a simulator with `count` step gusts of
    /// `size` m/s straight at the wall, each `dur` s long, the first 2 s into the paint (as a dry
    /// run paints it) and then every `every` s; and when the first comes, s.
    fn long_line_in_gusts(
        size: f64,
        dur: f64,
        count: u32,
        every: f64,
    ) -> (crate::doc::Document, Config, f64) {
        let doc = plan(vec![path("long", vec![[0.5, 1.5], [4.5, 1.5]], 0.5, 0.15)]);
        let first = paint_start(&doc, &sim_config()) + 2.0;
        let faults = (0..count)
            .map(|k| Fault {
                kind: FaultKind::Gust,
                at: first + every * f64::from(k),
                duration: dur,
                size: Some(size),
            })
            .collect();
        let cfg = Config {
            faults,
            ..sim_config()
        };
        (doc, cfg, first)
    }

    fn gust_case(opts: Options, size: f64, said_first: Option<&str>, close_within: f64) {
        let (doc, cfg, gust) = long_line_in_gusts(size, 6.0, 1, 0.0);
        let mut h = harness(doc.clone(), cfg, opts);
        let mut closest = f64::INFINITY;
        let mut open_until = gust;
        let out = h.run(600.0, |h| {
            closest = closest.min(crate::sim::physics::nozzle_gap(
                &h.sim.cfg.airframe.rig,
                &h.sim.pose(),
            ));
            if h.sim.valve.open && h.sim.t > gust && h.sim.t < gust + 6.0 {
                open_until = open_until.max(h.sim.t);
            }
        });
        eprintln!(
            "valve open {:.2} s into the gust, nozzle at least {:.1} mm from the wall",
            open_until - gust,
            closest * 1000.0
        );
        let said: Vec<&String> = h.said.iter().map(|(_, _, s)| s).collect();
        assert!(h.sim.crash.is_none(), "{:?}", h.sim.crash);
        assert!(matches!(out, Some(Outcome::Finished(_))), "{out:?} {said:?}");
        if let Some(first) = said_first {
            assert!(said.iter().any(|s| s.contains(first)), "{said:?}");
        }
        // The paint stops, the drone waits off the wall until the push has
        // been under the limit for 30 s, and finishes the path.
        let held = said
            .iter()
            .position(|s| s.contains("waiting") && s.contains("until it calms"))
            .unwrap_or_else(|| panic!("{said:?}"));
        assert!(
            said[held..].iter().any(|s| s.contains("approaching the wall")),
            "{said:?}"
        );
        // The valve closed soon after the gust rose and stayed closed while it blew.
        assert!(
            open_until - gust < close_within,
            "valve open {:.2} s into the gust",
            open_until - gust
        );
        let rep = crate::score::score(&doc, h.sim.paint_log(), &crate::score::Options::default()).unwrap();
        assert!(rep.coverage > 0.95, "{}", rep.table());
        // The whole line was painted, the second time from where the first burst stopped.
        let st = &h.exec.state.paths[&0];
        assert!(st.painted.covered() > 3.98, "{:?}", st.painted);
        // The nozzle never touches the wall (the sim would call it a crash) and keeps a margin:
        // 19.8 mm at 4 m/s (before the escape: on the wall; `gusts_up_to_5_m_s...` below).
        assert!(closest > 0.01, "nozzle {:.1} mm from the wall", closest * 1000.0);
    }

    #[test]
    fn gusts_up_to_5_m_s_straight_at_the_wall_leave_the_nozzle_off_it() {
        // Step gusts of 2 s, 2 s into a pass. Up to 2 m/s the pass's own loop holds the wall
        // (no escape: gusty air at working wind speeds must not break off every line); from
        // 3 m/s fly escapes; at 5 m/s the nozzle stops 2 mm short of the wall.
        for size in [2.0, 3.0, 5.0] {
            let (gap, crash, said) = gust_run(size, 2.0);
            let escaped = said.iter().any(|s| s.contains("escaping away from it"));
            assert!(crash.is_none(), "{size} m/s: {crash:?}");
            assert!(
                gap > 0.001,
                "{size} m/s: nozzle {:.1} mm from the wall",
                gap * 1000.0
            );
            assert_eq!(escaped, size >= 3.0, "{size} m/s: {said:?}");
        }
    }

    #[test]
    fn a_wall_that_keeps_closing_in_sends_fly_home() {
        // The wind guard off (a push limit no wind reaches), so fly goes straight back after
        // each escape, and a 4 m/s gust at the wall every 6 s: after the fourth escape within
        // a minute fly gives up, flies home and lands.
        let (doc, cfg, _) = long_line_in_gusts(4.0, 1.0, 40, 6.0);
        let opts = Options {
            max_wind_push: 50.0,
            ..Options::default()
        };
        let mut h = harness(doc, cfg, opts);
        let out = h.run(900.0, |_| {});
        let said: Vec<&String> = h.said.iter().map(|(_, _, s)| s).collect();
        assert!(h.sim.crash.is_none(), "{:?}", h.sim.crash);
        let escapes = said
            .iter()
            .filter(|s| s.contains("escaping away from it"))
            .count();
        match &out {
            Some(Outcome::Aborted(why)) => assert!(why.contains("closing on the wall 4 times"), "{why}"),
            _ => panic!("{out:?} {said:?}"),
        }
        assert_eq!(escapes, 4, "{said:?}");
        assert!(!h.sim.ap.armed, "landed and disarmed");
    }

    /// The gust envelope: step gusts towards the wall of 1..6 m/s, 2 s into a pass, for 0.5 and
    /// 2 s; prints the nozzle's closest approach (`cargo test --lib gust_envelope -- --ignored
    /// --nocapture`; docs/tools/fly.md quotes it). 6 m/s puts the nozzle on the wall.
    #[test]
    #[ignore]
    fn gust_envelope() {
        for spray in [0.075, 0.10] {
            for size in [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0] {
                for dur in [0.5, 2.0] {
                    let (gap, crash, said) = gust_run_at(size, dur, spray);
                    let escaped = said.iter().any(|s| s.contains("escaping"));
                    eprintln!(
                        "--spray-distance {spray}: gust {size} m/s for {dur} s: nozzle closest {:.1} mm, escaped {escaped}, crash {crash:?}",
                        gap * 1000.0
                    );
                }
            }
        }
    }

    /// One pass with a step gust of `size` m/s for `dur` s 2 s into the paint: the nozzle's
    /// closest gap to the wall, m, the crash if any and what fly said.
    fn gust_run(size: f64, dur: f64) -> (f64, Option<String>, Vec<String>) {
        gust_run_at(size, dur, Options::default().spray_distance)
    }

    /// [`gust_run`] with the nozzle `spray` metres from the wall while painting.
    fn gust_run_at(size: f64, dur: f64, spray: f64) -> (f64, Option<String>, Vec<String>) {
        let (doc, cfg, _) = long_line_in_gusts(size, dur, 1, 0.0);
        let opts = Options {
            spray_distance: spray,
            ..Options::default()
        };
        let mut h = harness(doc, cfg, opts);
        let mut gap = f64::INFINITY;
        h.run(400.0, |h| {
            gap = gap.min(crate::sim::physics::nozzle_gap(
                &h.sim.cfg.airframe.rig,
                &h.sim.pose(),
            ));
        });
        let said = h.said.iter().map(|(_, _, s)| s.clone()).collect();
        (gap, h.sim.crash.as_ref().map(|c| c.what.clone()), said)
    }

    #[test]
    fn in_wind_the_loop_cannot_hold_fly_stays_off_the_wall_and_lands() {
        // 4 m/s along the wall with 2 m/s gusts: without the guard the drone touched the wall
        // (docs/benchmarks.md).
        let doc = plan(vec![path("h", vec![[1.0, 1.5], [3.0, 1.5]], 0.5, 0.15)]);
        let cfg = Config {
            wind: [4.0, 0.0, 0.0],
            gust: 2.0,
            seed: 7,
            ..sim_config()
        };
        let opts = Options {
            wind_wait: 40.0,
            ..Options::default()
        };
        let mut h = harness(doc, cfg, opts);
        let out = h.run(600.0, |_| {});
        let said: Vec<&String> = h.said.iter().map(|(_, _, s)| s).collect();
        assert!(h.sim.crash.is_none(), "{:?}", h.sim.crash);
        match &out {
            Some(Outcome::Aborted(why)) => assert!(why.contains("wind"), "{why}"),
            _ => panic!("{out:?} {said:?}"),
        }
        assert!(h.sim.paint_log().is_empty(), "painted in the gusts");
    }
}
