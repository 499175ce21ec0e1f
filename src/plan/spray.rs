//! `plan-spray`: painting speed, valve timing, a time model, and the split into flights.
//!
//! For every path this sets the constant painting `speed` and the valve trigger points
//! `spray.on` / `spray.off` (arc lengths along the whole flown line `lead_in + points + lead_out`);
//! then it cuts the path list into [`Flight`]s that fit one battery and one can, and returns a
//! [`Summary`] the crew plans the day with.
//!
//! # The motion model
//! Every flown line is flown from rest to rest: the drone accelerates at `accel` from the start
//! of the lead-in up to the painting speed `v`, holds `v` exactly while the valve is open, and
//! brakes at `accel` on the lead-out ([`Motion`]); that sets the leads and the valve timing.
//! The flight *time* is fly's own ([`crate::fly::timing`]): every path costs its pass as fly's
//! tracker flies it, and the way off the wall, along it at the transit distance and back onto
//! it (back-off, move, approach, settle), with the position controller's measured lags.
//! Takeoff and landing add fixed overheads.
//!
//! # Curves
//! A path with curves is painted at most at `sqrt(max_lateral_accel * r)`, `r` the radius of its
//! tightest curve as fly's feed-forward sees it ([`crate::fly::control::max_curvature`]): fly
//! follows a curve within a centimetre only up to about 0.7 m/s² across the path. The whole path
//! is slowed (a uniform line, more paint per metre), never under `min_speed`.
//!
//! # Valve timing
//! The valve opens `latency` seconds after its command and closes `close_latency` seconds after
//! its command. Both are settable because they need not be equal: pressing a cap against its
//! spring and building up the spray takes a servo longer than the spring takes to shut it, so
//! closing is often a little quicker (measure both on the rig). At constant speed `v`:
//!
//! ```text
//! on  = len(lead_in)                 - v * latency
//! off = len(lead_in) + len(points)   - v * close_latency
//! ```
//!
//! so paint starts at the first point and stops at the last. For this to hold, the drone must
//! already be at `v` when the open command goes out, so the lead-in must be at least
//! `v²/(2 accel) + v * latency` long, and the lead-out at least `v²/(2 accel)` to brake without
//! slowing over paint. Where a lead is shorter, [`ShortLead`] says what happens:
//! - `Lengthen` (default): the lead is extended straight along its end tangent (the lead-in
//!   backwards from its first point, the lead-out forwards from its last). The painted line keeps
//!   its speed and so its paint density; the drone flies a little further. Where the longer lead
//!   would leave the flyable area of `extend-paths` (below `min_height` above ground, outside the
//!   wall), the path is slowed instead; if even that would go under `min_speed`, it is lengthened
//!   anyway with a warning.
//! - `Slow`: the path is painted at the highest speed the existing leads allow (more paint per
//!   metre: a darker, wider line). Below `min_speed` it falls back to lengthening.
//!
//! # Paint and flights
//! Paint flows only while the valve is open: `flow * len(points) / v` grams per path (`flow` by
//! cap: `flow` for thin caps, `fill_flow` for wide ones). A flight carries one can with one cap,
//! and a cap swap means landing, so first, within each run of consecutive paths of one colour,
//! the paths of one cap are put together (each group in its order): in a colour's first run the
//! wide-cap paths before the thin-cap ones (fills under strokes), in a run of a colour that comes
//! back (layers split colours into runs) first those with the cap its can had at the end of the
//! last run, so the can goes on without a swap. At most one cap swap per run of a colour that uses
//! both caps, and no change to the picture (only paint of the same colour is reordered; no other
//! colour is painted in between). Then flights are cut
//! greedily in drawing order: a flight holds one colour and one cap, never splits a path between
//! flights, and ends when the next path would
//! exceed the battery budget (`flight_minutes - reserve_minutes`, including the flight back to
//! the home point and the landing) or the paint left in the can. A flight starts with the can of
//! its colour opened last if that still holds enough for its first path (after a battery change,
//! or when a colour comes back), with a fresh can otherwise. A path that alone exceeds either
//! budget is first split into parts that fit (`split_long`); only one of which not even 1 mm
//! fits is an error naming it.
//!
//! Edge cases: an empty document gets no flights and a zero summary; a path without leads gets
//! them under either policy (with no lead, slowing cannot help); existing `speed`, `spray` and
//! `flights` are replaced.
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Path, Role};
//! use muralist::plan::spray::{Params, plan};
//! let mut doc = Document::default();
//! let mut p = Path::new("p0", Role::Stroke, Color::BLACK, Cap::Thin, 0.04, vec![[1.0, 2.0], [3.0, 2.0]]);
//! p.lead_in = Some(vec![[0.7, 2.0], [1.0, 2.0]]);
//! p.lead_out = Some(vec![[3.0, 2.0], [3.3, 2.0]]);
//! doc.paths.push(p);
//! let (out, summary, warnings) = plan(doc, &Params::default()).unwrap();
//! let spray = out.paths[0].spray.as_ref().unwrap();
//! // 0.6 m/s and 0.15 s: the valve opens 9 cm before the first point and closes 9 cm before the last.
//! assert!((spray.on - 0.21).abs() < 1e-9 && (spray.off - 2.21).abs() < 1e-9);
//! assert_eq!((out.flights.len(), summary.cans), (1, 1));
//! assert!(warnings.is_empty());
//! ```

use crate::args;
use crate::doc::{Cap, Color, Document, Extra, Flight, Limit, Path, Point, Spray};
use crate::error::{Error, Result, Warning};
use crate::fly::timing::{self, Profile};
use crate::geom::{dist, polyline_length};
use crate::plan::Stage;
use crate::plan::extend::DEFAULT_MIN_HEIGHT;
use crate::plan::lead::{self, Area};
use crate::report::Report;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;

/// What to do when a lead-in or lead-out is too short for the valve latency and braking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ShortLead {
    /// Extend the lead straight along its tangent; the painting speed stays.
    Lengthen,
    /// Paint at the highest speed the leads allow (falls back to lengthening below `min_speed`).
    Slow,
}

/// The planning options of `plan-spray`, their flags and their defaults (written once, here).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct Options {
    /// Painting speed for thin-cap paths (lines), m/s.
    #[arg(long, default_value = "0.6", value_name = "M/S", value_parser = args::positive)]
    pub speed: f64,
    /// Painting speed for wide-cap paths (fills), m/s.
    #[arg(long, default_value = "0.4", value_name = "M/S", value_parser = args::positive)]
    pub fill_speed: f64,
    /// Target paint density, g/m²: sets every path's speed to flow / (density * width),
    /// overriding --speed and --fill-speed. Default: unset.
    #[arg(long, value_name = "G/M2", value_parser = args::positive)]
    pub density: Option<f64>,
    /// Paint flow through a thin cap, g/s.
    #[arg(long, default_value = "1.0", value_name = "G/S", value_parser = args::positive)]
    pub flow: f64,
    /// Paint flow through a wide (fat/fan) cap, g/s.
    #[arg(long, default_value = "2.0", value_name = "G/S", value_parser = args::positive)]
    pub fill_flow: f64,
    /// Valve opening latency: command to paint on the wall, seconds.
    #[arg(long, default_value = "0.15", value_name = "S", value_parser = args::seconds)]
    pub latency: f64,
    /// Valve closing latency: command to paint stopping, seconds. Default: --latency.
    #[arg(long, value_name = "S", value_parser = args::seconds)]
    pub close_latency: Option<f64>,
    /// Largest acceleration across the path its curves may ask at its speed, m/s²: a path
    /// whose tightest curve (radius r) asks more is painted at sqrt(a r), not under
    /// --min-speed (more paint per metre). fly follows a curve within 1 cm up to about 0.7
    /// (docs/benchmarks.md, circles).
    #[arg(long, default_value = "0.7", value_name = "M/S2", value_parser = args::positive)]
    pub max_lateral_accel: f64,
    /// Too-short lead-in/out: `lengthen` it along its tangent (keeps the speed) or `slow` the
    /// path to what the leads allow (more paint per metre).
    #[arg(long, value_enum, value_name = "POLICY", default_value_t = ShortLead::Lengthen)]
    pub short_lead: ShortLead,
    /// Slowest painting speed `--short-lead slow` may choose before lengthening instead, m/s.
    #[arg(long, default_value = "0.1", value_name = "M/S", value_parser = args::positive)]
    pub min_speed: f64,
    /// Acceleration and braking limit, m/s².
    #[arg(long, default_value = "1.0", value_name = "M/S2", value_parser = args::positive)]
    pub accel: f64,
    /// Lowest height above ground a lengthened lead may reach (else the path is slowed), metres.
    #[arg(long, default_value_t = DEFAULT_MIN_HEIGHT, value_name = "M", value_parser = args::metres,
          allow_negative_numbers = true)]
    pub min_height: f64,
    /// Speed between paths, m/s (fly's --travel-speed: give both the same).
    #[arg(long, default_value_t = timing::TRAVEL_SPEED, value_name = "M/S", value_parser = args::positive)]
    pub travel_speed: f64,
    /// Centre-of-mass distance from the wall between paths, metres (fly's --transit-distance:
    /// every path costs the back-off to it and the approach from it).
    #[arg(long, default_value_t = timing::TRANSIT_DISTANCE, value_name = "M", value_parser = args::positive_metres)]
    pub transit_distance: f64,
    /// Speed of the last approach to the wall before each path, m/s (fly's --approach-speed).
    #[arg(long, default_value_t = timing::APPROACH_SPEED, value_name = "M/S", value_parser = args::positive)]
    pub approach_speed: f64,
    /// Longest hop from the end of a path to the next one's run-up flown at the standoff
    /// without backing off, metres (fly's --hop-distance; 0: every path backs off).
    #[arg(long, default_value_t = timing::HOP_DISTANCE, value_name = "M", value_parser = args::non_negative_metres)]
    pub hop_distance: f64,
    /// Fixed time to arm and take off to a hover, seconds.
    #[arg(long = "takeoff-s", default_value = "20", value_name = "S", value_parser = args::seconds)]
    pub takeoff_s: f64,
    /// Fixed time for touch-down and disarm, seconds.
    #[arg(long = "landing-s", default_value = "20", value_name = "S", value_parser = args::seconds)]
    pub landing_s: f64,
    /// Wall x of the take-off/landing spot on the ground, metres. Default: the middle of the paths.
    #[arg(long = "home", value_name = "M", value_parser = args::metres, allow_negative_numbers = true)]
    pub home_x: Option<f64>,
    /// Usable battery time per flight, minutes.
    #[arg(long, default_value = "10", value_name = "MIN", value_parser = args::positive)]
    pub flight_minutes: f64,
    /// Battery time held back for a safe landing, minutes.
    #[arg(long, default_value = "1.5", value_name = "MIN", value_parser = args::non_negative)]
    pub reserve_minutes: f64,
    /// Usable paint per can, grams.
    #[arg(long, default_value = "300", value_name = "G", value_parser = args::positive)]
    pub can_grams: f64,
    /// Ground time per battery/can change, minutes (only for the day's total).
    #[arg(long, default_value = "5", value_name = "MIN", value_parser = args::non_negative)]
    pub swap_minutes: f64,
    /// Also write the summary as JSON to FILE (with the document: both or neither).
    #[arg(long, value_name = "FILE")]
    pub json_summary: Option<PathBuf>,
}

/// The older name of [`Options`].
pub type Params = Options;

impl Default for Options {
    fn default() -> Self {
        args::defaults()
    }
}

/// The `plan-spray` stage (see [`crate::plan::Stage`]).
pub struct PlanSpray;

impl Stage for PlanSpray {
    const NAME: &'static str = "plan-spray";
    type Options = Options;
    type Stats = Summary;

    fn check(opts: &Options) -> Result<()> {
        opts.check()
    }

    fn run(doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Summary)> {
        run(doc, opts, report)
    }

    fn output_paths(opts: &Options) -> Vec<(&'static str, PathBuf)> {
        opts.json_summary
            .iter()
            .map(|p| ("--json-summary", p.clone()))
            .collect()
    }

    fn outputs(opts: &Options, summary: &Summary) -> Result<Vec<(PathBuf, Vec<u8>)>> {
        let Some(path) = &opts.json_summary else {
            return Ok(Vec::new());
        };
        let mut json = serde_json::to_string_pretty(&summary.rounded())
            .map_err(|e| Error::Runtime(format!("cannot serialise the summary: {e}")))?;
        json.push('\n');
        Ok(vec![(path.clone(), json.into_bytes())])
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.lines().join("\n"))
    }
}

impl Options {
    /// The closing latency, seconds: `close_latency`, else `latency`.
    pub fn close_latency(&self) -> f64 {
        self.close_latency.unwrap_or(self.latency)
    }

    /// Checks that every parameter is finite and in range (a usage error otherwise).
    pub fn check(&self) -> Result<()> {
        let positive = [
            (self.speed, "--speed"),
            (self.fill_speed, "--fill-speed"),
            (self.flow, "--flow"),
            (self.fill_flow, "--fill-flow"),
            (self.min_speed, "--min-speed"),
            (self.accel, "--accel"),
            (self.max_lateral_accel, "--max-lateral-accel"),
            (self.travel_speed, "--travel-speed"),
            (self.transit_distance, "--transit-distance"),
            (self.approach_speed, "--approach-speed"),
            (self.flight_minutes, "--flight-minutes"),
            (self.can_grams, "--can-grams"),
        ];
        for (v, name) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Usage(format!(
                    "{name} must be a positive number, found {v}"
                )));
            }
        }
        let non_negative = [
            (self.latency, "--latency"),
            (self.close_latency(), "--close-latency"),
            (self.takeoff_s, "--takeoff-s"),
            (self.landing_s, "--landing-s"),
            (self.reserve_minutes, "--reserve-minutes"),
            (self.swap_minutes, "--swap-minutes"),
        ];
        for (v, name) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Usage(format!("{name} must be a number >= 0, found {v}")));
            }
        }
        if let Some(d) = self.density
            && !(d.is_finite() && d > 0.0)
        {
            return Err(Error::Usage(format!(
                "--density must be a positive number, found {d}"
            )));
        }
        if !self.min_height.is_finite() {
            return Err(Error::Usage(format!(
                "--min-height must be a finite number, found {}",
                self.min_height
            )));
        }
        if let Some(x) = self.home_x
            && !x.is_finite()
        {
            return Err(Error::Usage(format!("--home must be a finite number, found {x}")));
        }
        if self.budget_s() <= self.takeoff_s + self.landing_s {
            return Err(Error::Usage(format!(
                "--flight-minutes {} minus --reserve-minutes {} leaves no time after take-off and landing",
                self.flight_minutes, self.reserve_minutes
            )));
        }
        Ok(())
    }

    /// fly's timing with these options ([`crate::fly::timing`]).
    pub fn profile(&self) -> Profile {
        Profile {
            transit_distance: self.transit_distance,
            travel_speed: self.travel_speed,
            approach_speed: self.approach_speed,
            hop_distance: self.hop_distance,
            ..Profile::default()
        }
    }

    /// Flight time available per battery, seconds: usable minus reserve.
    pub fn budget_s(&self) -> f64 {
        (self.flight_minutes - self.reserve_minutes) * 60.0
    }

    /// Paint flow for a cap, g/s.
    pub fn flow_for(&self, cap: Cap) -> f64 {
        match cap {
            Cap::Thin => self.flow,
            Cap::Wide => self.fill_flow,
        }
    }

    /// The speed a path should be painted at before lead constraints, m/s.
    pub fn target_speed(&self, path: &Path) -> f64 {
        match self.density {
            Some(d) => self.flow_for(path.cap) / (d * path.width),
            None => match path.cap {
                Cap::Thin => self.speed,
                Cap::Wide => self.fill_speed,
            },
        }
    }

    /// Lead-in length needed at speed `v`: run-up to `v` plus the distance flown during the latency.
    pub fn lead_in_needed(&self, v: f64) -> f64 {
        v * v / (2.0 * self.accel) + v * self.latency
    }

    /// Lead-out length needed at speed `v`: braking from `v` to rest.
    pub fn lead_out_needed(&self, v: f64) -> f64 {
        v * v / (2.0 * self.accel)
    }
}

/// Time of a rest-to-rest move over `d` metres with top speed `v` and acceleration `a`, seconds.
///
/// Trapezoidal when `d >= v²/a` (`d/v + v/a`), triangular otherwise (`2 sqrt(d/a)`).
pub fn trapezoid_time(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        0.0
    } else if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    }
}

/// A rest-to-rest motion along a line of `length` metres with top speed `v` and acceleration `a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Top speed, m/s.
    pub v: f64,
    /// Acceleration and braking, m/s².
    pub a: f64,
    /// Length of the line, metres.
    pub length: f64,
}

impl Motion {
    /// The speed actually reached (lower than `v` on a line too short to reach it).
    fn peak(&self) -> f64 {
        self.v.min((self.a * self.length).sqrt())
    }

    /// Total time, seconds.
    pub fn duration(&self) -> f64 {
        trapezoid_time(self.length, self.v, self.a)
    }

    /// Arc length reached `t` seconds after the start (clamped to the line).
    pub fn s_at(&self, t: f64) -> f64 {
        let (vp, a) = (self.peak(), self.a);
        let t_acc = vp / a;
        let d_acc = vp * vp / (2.0 * a);
        let t_cruise_end = t_acc + (self.length - 2.0 * d_acc) / vp;
        if t <= 0.0 {
            0.0
        } else if t < t_acc {
            0.5 * a * t * t
        } else if t < t_cruise_end {
            d_acc + vp * (t - t_acc)
        } else {
            let tb = (t - t_cruise_end).min(t_acc);
            (self.length - d_acc + vp * tb - 0.5 * a * tb * tb).min(self.length)
        }
    }

    /// Time at which arc length `s` is reached, seconds (the inverse of [`Motion::s_at`]).
    pub fn t_at(&self, s: f64) -> f64 {
        let (vp, a) = (self.peak(), self.a);
        let s = s.clamp(0.0, self.length);
        let t_acc = vp / a;
        let d_acc = vp * vp / (2.0 * a);
        if s <= d_acc {
            (2.0 * s / a).sqrt()
        } else if s <= self.length - d_acc {
            t_acc + (s - d_acc) / vp
        } else {
            let t_cruise_end = t_acc + (self.length - 2.0 * d_acc) / vp;
            let left = (self.length - s).max(0.0);
            t_cruise_end + t_acc - (2.0 * left / a).sqrt()
        }
    }

    /// Speed at time `t`, m/s.
    pub fn v_at(&self, t: f64) -> f64 {
        let (vp, a) = (self.peak(), self.a);
        let total = self.duration();
        if t <= 0.0 || t >= total {
            0.0
        } else {
            vp.min(a * t).min(a * (total - t))
        }
    }
}

/// Length of an optional lead, metres.
fn lead_len(lead: &Option<Vec<Point>>) -> f64 {
    lead.as_deref().map_or(0.0, polyline_length)
}

/// The whole flown line of a path: lead-in, points, lead-out (see [`lead::flown_line`]).
pub fn flown_line(path: &Path) -> Vec<Point> {
    lead::flown_line(path)
}

/// The motion along a planned path's flown line (`speed` must be set).
pub fn path_motion(path: &Path, p: &Params) -> Motion {
    Motion {
        v: path.speed.unwrap_or(p.speed),
        a: p.accel,
        length: lead_len(&path.lead_in) + path.length() + lead_len(&path.lead_out),
    }
}

/// Time fly takes over a planned path's pass, from rest at its run-up to rest at the end of its
/// lead-out, s ([`crate::fly::timing`]).
pub fn path_time(path: &Path, p: &Params) -> f64 {
    p.profile().pass(&timing::Pass::of(path))
}

/// Time from the take-off hover over the home point `h` onto the wall at `path`'s run-up, s:
/// the move at the transit distance, the approach, the settle.
pub fn arrive_time(h: Point, path: &Path, p: &Params) -> f64 {
    let prof = p.profile();
    prof.onto_wall(dist(h, prof.pass_start(path)))
}

/// Time from the end of path `a`'s pass to the start of `b`'s: brake, then a hop along the wall
/// at the standoff ([`timing::Profile::hops`]) or the back-off, the move along the wall, the
/// approach; the settle, s.
pub fn between_time(a: &Path, b: &Path, p: &Params) -> f64 {
    let prof = p.profile();
    prof.between(dist(Profile::pass_end(a), prof.pass_start(b)))
}

/// Time from the end of `path`'s pass back over the home point `h`: brake, back off, the move,
/// s (the landing is `--landing-s`).
pub fn return_time(path: &Path, h: Point, p: &Params) -> f64 {
    p.profile().off_wall_to(dist(Profile::pass_end(path), h))
}

/// Paint a planned path uses, grams: flow times the time the valve is open.
pub fn paint_g(path: &Path, p: &Params) -> f64 {
    let v = path.speed.unwrap_or(p.speed);
    p.flow_for(path.cap) * path.length() / v
}

fn flown_start(path: &Path) -> Point {
    path.lead_in.as_ref().map_or(path.start(), |l| l[0])
}

fn flown_end(path: &Path) -> Point {
    path.lead_out.as_ref().map_or(path.end(), |l| l[l.len() - 1])
}

/// The take-off and landing point: `[home_x, -origin_height]` (the ground below the wall frame).
pub fn home(doc: &Document, p: &Params) -> Point {
    let x = p
        .home_x
        .unwrap_or_else(|| bounds_x(doc).map_or(0.0, |(a, b)| 0.5 * (a + b)));
    [x, -doc.wall.as_ref().map_or(0.0, |w| w.origin_height)]
}

fn bounds_x(doc: &Document) -> Option<(f64, f64)> {
    let b = crate::doc::bounds_of(doc.paths.iter().flat_map(|p| p.points.iter()))?;
    Some((b[0], b[2]))
}

/// Transit time between two points at `travel_speed`, s.
pub fn transit_time(a: Point, b: Point, p: &Params) -> f64 {
    trapezoid_time(dist(a, b), p.travel_speed, p.accel)
}

/// Time of a flight over paths `range` (half-open) of a planned document, seconds: take-off,
/// the way from home onto the wall, the paths and the hops between them as fly flies them, the
/// way back, landing.
pub fn flight_time(doc: &Document, range: [usize; 2], p: &Params) -> f64 {
    let h = home(doc, p);
    let paths = &doc.paths[range[0]..range[1]];
    let (Some(first), Some(last)) = (paths.first(), paths.last()) else {
        return p.takeoff_s + p.landing_s;
    };
    let hops: f64 = paths.windows(2).map(|w| between_time(&w[0], &w[1], p)).sum();
    let passes: f64 = paths.iter().map(|x| path_time(x, p)).sum();
    p.takeoff_s + arrive_time(h, first, p) + passes + hops + return_time(last, h, p) + p.landing_s
}

/// One flight in the [`Summary`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightSummary {
    /// Half-open range of path indices.
    pub paths: [usize; 2],
    /// The colour of the can.
    pub color: Color,
    /// Which can of this colour (1 = the first opened).
    pub can: usize,
    /// Whether the flight starts with a fresh can.
    pub fresh_can: bool,
    /// Paint sprayed, grams.
    pub paint_g: f64,
    /// Painted length, metres.
    pub painted_m: f64,
    /// Flight time, minutes.
    pub minutes: f64,
    /// The cap on the can.
    pub cap: Cap,
    /// What ended the flight: `battery`, `can`, `colour`, `cap` or `last`.
    pub limit: Limit,
}

/// Totals for one colour in the [`Summary`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColorSummary {
    /// The colour.
    pub color: Color,
    /// Number of paths.
    pub paths: usize,
    /// Painted length, metres.
    pub painted_m: f64,
    /// Paint, grams.
    pub paint_g: f64,
    /// Cans opened.
    pub cans: usize,
    /// Flights.
    pub flights: usize,
}

/// What the crew plans the day with; written by `--json-summary`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Number of paths.
    pub paths: usize,
    /// Total painted length, metres.
    pub painted_m: f64,
    /// Total paint, grams.
    pub paint_g: f64,
    /// Number of flights.
    pub flight_count: usize,
    /// Total cans opened.
    pub cans: usize,
    /// Times the crew changes the cap between consecutive flights of one colour (landing for it).
    pub cap_swaps: usize,
    /// Time in the air over all flights, minutes.
    pub air_minutes: f64,
    /// Time with the valve open, minutes.
    pub painting_minutes: f64,
    /// Air time plus a battery/can change between flights, minutes.
    pub day_minutes: f64,
    /// Flight time allowed per battery, minutes (usable minus reserve).
    pub budget_minutes: f64,
    /// Usable paint per can, grams.
    pub can_grams: f64,
    /// Paths whose lead-in was lengthened.
    pub lengthened_lead_ins: usize,
    /// Paths whose lead-out was lengthened.
    pub lengthened_lead_outs: usize,
    /// Paths painted slower than their target speed.
    pub slowed: usize,
    /// Per colour, in order of first use.
    pub colors: Vec<ColorSummary>,
    /// Per flight, in order.
    pub flights: Vec<FlightSummary>,
}

impl Summary {
    /// The summary as `--json-summary` writes it: metres to 0.1 mm, grams to the milligram.
    pub fn rounded(&self) -> Summary {
        use crate::show::rounded;
        let (m, g) = (|v: f64| rounded(v, 1e4), |v: f64| rounded(v, 1e3));
        // Minutes to a thousandth (0.06 s).
        let min = |v: f64| rounded(v, 1e3);
        let mut s = self.clone();
        s.painted_m = m(s.painted_m);
        s.paint_g = g(s.paint_g);
        s.air_minutes = min(s.air_minutes);
        s.painting_minutes = min(s.painting_minutes);
        s.day_minutes = min(s.day_minutes);
        s.budget_minutes = min(s.budget_minutes);
        for c in &mut s.colors {
            c.painted_m = m(c.painted_m);
            c.paint_g = g(c.paint_g);
        }
        for f in &mut s.flights {
            f.painted_m = m(f.painted_m);
            f.paint_g = g(f.paint_g);
            f.minutes = min(f.minutes);
        }
        s
    }

    /// The summary as lines of text for stderr.
    pub fn lines(&self) -> Vec<String> {
        use crate::show::{fixed, minutes};
        let mut out = vec![format!(
            "{}, {} m painted, {} g of paint, {}, {}, {}, {} in the air ({} painting; {} with \
             battery changes)",
            count(self.paths, "path"),
            fixed(self.painted_m, 1),
            fixed(self.paint_g, 0),
            count(self.flight_count, "flight"),
            count(self.cans, "can"),
            count(self.cap_swaps, "cap swap"),
            minutes(self.air_minutes),
            minutes(self.painting_minutes),
            minutes(self.day_minutes)
        )];
        for c in self.colors.iter().take(SUMMARY_COLORS) {
            out.push(format!(
                "{}: {}, {:.1} m, {:.0} g, {}, {}",
                c.color,
                count(c.paths, "path"),
                c.painted_m,
                c.paint_g,
                count(c.cans, "can"),
                count(c.flights, "flight")
            ));
        }
        if self.colors.len() > SUMMARY_COLORS {
            out.push(format!(
                "... and {} (every colour in --json-summary)",
                count(self.colors.len() - SUMMARY_COLORS, "more colour")
            ));
        }
        let caps: Vec<String> = [Cap::Thin, Cap::Wide]
            .into_iter()
            .filter_map(|cap| {
                let fs: Vec<&FlightSummary> = self.flights.iter().filter(|f| f.cap == cap).collect();
                (!fs.is_empty()).then(|| {
                    format!(
                        "{} cap: {}, {}, {} m, {} g",
                        cap.name(),
                        count(fs.len(), "flight"),
                        count(fs.iter().map(|f| f.paths[1] - f.paths[0]).sum(), "path"),
                        fixed(fs.iter().map(|f| f.painted_m).sum(), 1),
                        fixed(fs.iter().map(|f| f.paint_g).sum(), 0)
                    )
                })
            })
            .collect();
        if !caps.is_empty() {
            out.push(caps.join("; "));
        }
        for (i, f) in self.flights.iter().enumerate().take(SUMMARY_FLIGHTS) {
            out.push(format!(
                "flight {}: paths {}..{}, {} can {}{}, {} cap, {} g, {} m, {} (ends: {})",
                i + 1,
                f.paths[0],
                f.paths[1],
                f.color,
                f.can,
                if f.fresh_can { " (fresh)" } else { "" },
                f.cap.name(),
                fixed(f.paint_g, 0),
                fixed(f.painted_m, 1),
                minutes(f.minutes),
                f.limit
            ));
        }
        if self.flights.len() > SUMMARY_FLIGHTS {
            out.push(format!(
                "... and {} (every flight in --json-summary and `inspect`)",
                count(self.flights.len() - SUMMARY_FLIGHTS, "more flight")
            ));
        }
        out
    }
}

/// Flights the summary on stderr lists one by one; the rest are counted, so a big mural's
/// summary stays a screenful (every flight is in `--json-summary` and `inspect`).
pub const SUMMARY_FLIGHTS: usize = 5;

/// Colours the summary on stderr lists one by one; the rest are counted.
pub const SUMMARY_COLORS: usize = 12;

/// `1 can`, `2 cans`.
fn count(n: usize, what: &str) -> String {
    if n == 1 {
        format!("1 {what}")
    } else {
        format!("{n} {what}s")
    }
}

#[derive(Default)]
struct Adjusted {
    lead_in: Vec<(String, f64)>,
    lead_out: Vec<(String, f64)>,
    slowed: Vec<(String, f64)>,
    /// Slowed for a curve: the speed, and the curve's radius.
    curved: Vec<(String, (f64, f64))>,
    slowed_area: Vec<(String, f64)>,
    outside: Vec<(String, ())>,
    fallback: Vec<String>,
    close_early: Vec<String>,
}

impl Adjusted {
    fn record(&mut self, id: &str, grew_in: f64, grew_out: f64) {
        if grew_in > 0.0 {
            self.lead_in.push((id.to_string(), grew_in));
        }
        if grew_out > 0.0 {
            self.lead_out.push((id.to_string(), grew_out));
        }
    }
}

fn first_ids<T>(v: &[(String, T)]) -> String {
    let mut s: Vec<&str> = v.iter().take(5).map(|(id, _)| id.as_str()).collect();
    if v.len() > 5 {
        s.push("...");
    }
    s.join(", ")
}

/// Lengthens whichever leads are shorter than speed `v` needs; returns how much each grew.
fn lengthen_for(path: &mut Path, v: f64, p: &Params) -> (f64, f64) {
    let (lin, lout) = (lead_len(&path.lead_in), lead_len(&path.lead_out));
    // Two tenths of a millimetre over the need: the document is written to 0.1 mm, and that
    // rounding must never put the valve command before the run-up ends.
    let margin = 2.0 * crate::doc::ROUND_TO;
    let need_in = p.lead_in_needed(v) * (1.0 + 1e-9) + margin;
    let need_out = p.lead_out_needed(v) * (1.0 + 1e-9) + margin;
    let (mut grew_in, mut grew_out) = (0.0, 0.0);
    if lin < need_in {
        lead::lengthen_in(path, need_in - lin, lead::WINDOW);
        grew_in = need_in - lin;
    }
    if lout < need_out {
        lead::lengthen_out(path, need_out - lout, lead::WINDOW);
        grew_out = need_out - lout;
    }
    (grew_in, grew_out)
}

/// Sets one path's speed and valve timing, adjusting short leads.
fn plan_path(path: &mut Path, at: &str, p: &Params, area: Option<&Area>, adj: &mut Adjusted) -> Result<()> {
    let target = p.target_speed(path);
    if !(target.is_finite() && target > 0.0) {
        return Err(Error::invalid(
            at,
            format!("path {}: no usable painting speed ({target} m/s)", path.id),
        ));
    }
    // The tightest curve of the painted stretch, as fly's feed-forward sees it, sets a speed
    // limit: v^2 / r at most --max-lateral-accel.
    let target = {
        let line = crate::fly::line::Line::of(path);
        let k = crate::fly::control::max_curvature(&line, line.paint_start, line.paint_end);
        // Rounded down to the mm/s: what the document holds is what the figures use.
        let v_curve = ((p.max_lateral_accel / k).sqrt() * 1000.0).floor() / 1000.0;
        let v_curve = v_curve.max(p.min_speed);
        if k > 0.0 && v_curve < target * (1.0 - 1e-9) {
            adj.curved.push((path.id.clone(), (v_curve, 1.0 / k)));
            v_curve
        } else {
            target
        }
    };
    let (lin, lout) = (lead_len(&path.lead_in), lead_len(&path.lead_out));
    let (a, lat) = (p.accel, p.latency);
    // The fastest speed the existing leads allow.
    let v_in = a * (-lat + (lat * lat + 2.0 * lin / a).sqrt());
    let v_out = (2.0 * a * lout).sqrt();
    let v_fit = target.min(v_in).min(v_out);
    let mut v = target;
    if v_fit < target * (1.0 - 1e-9) {
        let can_slow = v_fit >= p.min_speed;
        match p.short_lead {
            ShortLead::Slow if can_slow => {
                adj.slowed.push((path.id.clone(), v_fit));
                v = v_fit;
            }
            ShortLead::Slow => {
                adj.fallback.push(path.id.clone());
                let (gi, go) = lengthen_for(path, v, p);
                adj.record(&path.id, gi, go);
            }
            ShortLead::Lengthen => {
                let mut longer = path.clone();
                let (gi, go) = lengthen_for(&mut longer, v, p);
                let ends = [flown_start(&longer), flown_end(&longer)];
                let leaves = area.is_some_and(|ar| ends.iter().any(|q| !ar.contains(*q)));
                if leaves && can_slow {
                    adj.slowed_area.push((path.id.clone(), v_fit));
                    v = v_fit;
                } else {
                    if leaves {
                        adj.outside.push((path.id.clone(), ()));
                    }
                    *path = longer;
                    adj.record(&path.id, gi, go);
                }
            }
        }
    }
    let lin = lead_len(&path.lead_in);
    let on = (lin - v * p.latency).max(0.0);
    let mut off = lin + path.length() - v * p.close_latency();
    if off < on {
        adj.close_early.push(path.id.clone());
        off = on;
    }
    path.speed = Some(v);
    // A re-plan keeps what others wrote in the spray block (the unknown-field rule).
    let extra = path.spray.take().map(|s| s.extra).unwrap_or_default();
    path.spray = Some(Spray {
        on,
        off,
        latency: p.latency,
        close_latency: Some(p.close_latency()),
        extra,
    });
    Ok(())
}

/// The stage: plans a document (speeds, valve timing, flights); warnings go to `report`, and the
/// summary comes back as the stats.
///
/// Flights are rebuilt; a new flight over the same path range as an old one keeps the old one's
/// unknown fields (a crew's notes on a flight survive a re-plan that does not move it).
pub fn run(mut doc: Document, p: &Options, report: &mut dyn Report) -> Result<(Document, Summary)> {
    p.check()?;
    if !doc.regions.is_empty() {
        return Err(Error::invalid(
            "regions",
            format!(
                "{} region(s) are not infilled yet: only paths can be flown; run infill (and sort-paths, extend-paths) first",
                doc.regions.len()
            ),
        ));
    }
    let mut adj = Adjusted::default();
    let area = Area::of(&doc, p.min_height);
    caps_together(&mut doc);
    report.start("planning paths", doc.paths.len() as u64);
    for (i, path) in doc.paths.iter_mut().enumerate() {
        plan_path(path, &format!("paths[{i}]"), p, area.as_ref(), &mut adj)?;
        report.advance(1);
    }
    report.finish();
    check_reach(&doc, p)?;
    let split = split_long(&mut doc, p, area.as_ref(), &mut adj)?;
    for w in adjustment_warnings(&adj, p) {
        report.warn(w);
    }
    if !split.is_empty() {
        let ids: Vec<(String, ())> = split.iter().map(|(id, _)| (id.clone(), ())).collect();
        report.warn(Warning::new(
            "",
            format!(
                "{} path(s) too long for one battery or one can: split into {} parts that abut \
                 (each part's valve timing starts and stops the paint at the cut) ({})",
                split.len(),
                split.iter().map(|(_, n)| n).sum::<usize>(),
                first_ids(&ids)
            ),
        ));
    }
    let (mut flights, fsum) = split_flights(&doc, p)?;
    let old: std::collections::HashMap<[usize; 2], Extra> = std::mem::take(&mut doc.flights)
        .into_iter()
        .map(|f| (f.paths, f.extra))
        .collect();
    for f in &mut flights {
        if let Some(extra) = old.get(&f.paths) {
            f.extra = extra.clone();
        }
    }
    doc.flights = flights;
    if let Some(w) = colour_run_warning(&doc) {
        report.warn(w);
    }
    let summary = summarise(&doc, p, fsum, &adj);
    Ok((doc, summary))
}

/// Within each run of consecutive same-colour paths, puts the paths of one cap together, each
/// group in its order: a colour's first run wide first (fills under strokes), a run of a colour
/// that comes back first with the cap its can had at the end of the last run (see the module
/// docs).
fn caps_together(doc: &mut Document) {
    let paths = std::mem::take(&mut doc.paths);
    let mut out = Vec::with_capacity(paths.len());
    let mut run: Vec<Path> = Vec::new();
    let mut can_cap: BTreeMap<Color, Cap> = BTreeMap::new();
    let mut flush = |run: &mut Vec<Path>, out: &mut Vec<Path>| {
        let Some(color) = run.first().map(|p| p.color) else {
            return;
        };
        let first = can_cap.get(&color).copied().unwrap_or(Cap::Wide);
        let (lead, rest): (Vec<Path>, Vec<Path>) = run.drain(..).partition(|p| p.cap == first);
        out.extend(lead);
        out.extend(rest);
        if let Some(last) = out.last() {
            can_cap.insert(color, last.cap);
        }
    };
    for p in paths {
        if run.last().is_some_and(|l| l.color != p.color) {
            flush(&mut run, &mut out);
        }
        run.push(p);
    }
    flush(&mut run, &mut out);
    doc.paths = out;
}

/// [`run`] with the warnings returned in a list: for callers without a reporter.
pub fn plan(doc: Document, p: &Options) -> Result<(Document, Summary, Vec<Warning>)> {
    let mut c = crate::report::Collect::new();
    let (doc, summary) = run(doc, p, &mut c)?;
    Ok((doc, summary, c.warnings))
}

/// A part of a split path may use at most this share of a battery or a can, so that a flight
/// still has room for the way to and from it.
const SPLIT_SHARE: f64 = 0.9;

/// Splits every path that alone needs more than a battery flight or a can into equal parts (by
/// arc length) that fit, ids `p12.1`, `p12.2`, ...: the first part keeps the lead-in, the last
/// the lead-out, and each part is planned again (its leads lengthened as `--short-lead` says), so
/// the parts abut and the valve timing of each starts and stops the paint exactly at the cut.
/// Returns the ids split and their number of parts.
fn split_long(
    doc: &mut Document,
    p: &Params,
    area: Option<&Area>,
    adj: &mut Adjusted,
) -> Result<Vec<(String, usize)>> {
    let h = home(doc, p);
    let fits_share = |x: &Path, share: f64| {
        let alone = p.takeoff_s + arrive_time(h, x, p) + path_time(x, p) + return_time(x, h, p) + p.landing_s;
        alone <= p.budget_s() * share && paint_g(x, p) <= p.can_grams * share
    };
    // Only paths that cannot be flown at all are split; their parts aim at 90% of a battery and
    // a can (room for the way there), and must at least fit.
    let fits = |x: &Path| fits_share(x, 1.0);
    if doc.paths.iter().all(fits) {
        return Ok(Vec::new());
    }
    let mut taken: std::collections::HashSet<String> = doc.paths.iter().map(|x| x.id.clone()).collect();
    let mut out = Vec::with_capacity(doc.paths.len());
    let mut split = Vec::new();
    for (i, path) in std::mem::take(&mut doc.paths).into_iter().enumerate() {
        if fits(&path) {
            out.push(path);
            continue;
        }
        let len = path.length();
        let need = paint_g(&path, p) / (p.can_grams * SPLIT_SHARE);
        let mut n = (need.ceil() as usize).max(2);
        let parts = loop {
            if n > 100_000 || len / n as f64 <= 1e-3 {
                // Say what the options make of the whole path, so the one at fault shows.
                use crate::show::{fixed, metres, seconds};
                let (there, back) = (arrive_time(h, &path, p), return_time(&path, h, p));
                return Err(Error::invalid(
                    format!("paths[{i}]"),
                    format!(
                        "path {} cannot be split into parts that fit a battery flight of {} \
                         (--flight-minutes minus --reserve-minutes) and a can of {} g \
                         (--can-grams): even 1 mm of it does not. Alone, its {} at {} m/s \
                         take {} with its leads and {} g of paint, plus {} to and from home \
                         (--travel-speed, --transit-distance, --approach-speed) and {} for \
                         take-off and landing",
                        path.id,
                        seconds(p.budget_s()),
                        fixed(p.can_grams, 0),
                        metres(len),
                        path.speed.unwrap_or(p.speed),
                        seconds(path_time(&path, p)),
                        fixed(paint_g(&path, p), 1),
                        seconds(there + back),
                        seconds(p.takeoff_s + p.landing_s),
                    ),
                ));
            }
            let mut parts = Vec::with_capacity(n);
            for k in 0..n {
                let mut part = path.clone();
                part.points = crate::geom::sub_polyline(
                    &path.points,
                    len * k as f64 / n as f64,
                    len * (k + 1) as f64 / n as f64,
                );
                crate::geom::dedup(&mut part.points, 1e-9);
                part.closed = false;
                part.spray = None;
                part.speed = None;
                if k > 0 {
                    part.lead_in = None;
                }
                if k + 1 < n {
                    part.lead_out = None;
                }
                let mut id = format!("{}.{}", path.id, k + 1);
                while taken.contains(&id) {
                    id.push('a');
                }
                taken.insert(id.clone());
                part.id = id;
                plan_path(&mut part, &format!("paths[{i}]"), p, area, adj)?;
                parts.push(part);
            }
            if parts.iter().all(|x| fits_share(x, SPLIT_SHARE)) || (n > 1000 && parts.iter().all(fits)) {
                break parts;
            }
            for part in &parts {
                taken.remove(&part.id);
            }
            n = n * 3 / 2 + 1;
        };
        split.push((path.id.clone(), parts.len()));
        out.extend(parts);
    }
    doc.paths = out;
    Ok(split)
}

fn adjustment_warnings(adj: &Adjusted, p: &Params) -> Vec<Warning> {
    let mut w = Vec::new();
    let max = |v: &[(String, f64)]| v.iter().map(|x| x.1).fold(0.0, f64::max);
    if !adj.lead_in.is_empty() {
        w.push(Warning::new(
            "",
            format!(
                "{} path(s): lead-in shorter than the run-up to speed plus {:.2} s of valve latency; \
                 lengthened along its tangent by up to {:.3} m ({})",
                adj.lead_in.len(),
                p.latency,
                max(&adj.lead_in),
                first_ids(&adj.lead_in)
            ),
        ));
    }
    if !adj.lead_out.is_empty() {
        w.push(Warning::new(
            "",
            format!(
                "{} path(s): lead-out shorter than the braking distance; lengthened along its tangent \
                 by up to {:.3} m ({})",
                adj.lead_out.len(),
                max(&adj.lead_out),
                first_ids(&adj.lead_out)
            ),
        ));
    }
    if !adj.slowed.is_empty() {
        let slowest = adj.slowed.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        w.push(Warning::new(
            "",
            format!(
                "{} path(s): leads too short for the target speed; painted slower (down to {:.2} m/s: \
                 more paint per metre) ({})",
                adj.slowed.len(),
                slowest,
                first_ids(&adj.slowed)
            ),
        ));
    }
    if !adj.curved.is_empty() {
        let (v, r) = adj
            .curved
            .iter()
            .map(|x| x.1)
            .fold(
                (f64::INFINITY, f64::INFINITY),
                |a, b| if b.1 < a.1 { b } else { a },
            );
        w.push(Warning::new(
            "",
            format!(
                "{} path(s): curves too tight for the speed (over --max-lateral-accel {} m/s² across \
                 the path); painted slower, the tightest (r {:.2} m) at {:.2} m/s: more paint per metre ({})",
                adj.curved.len(),
                p.max_lateral_accel,
                r,
                v,
                first_ids(&adj.curved)
            ),
        ));
    }
    if !adj.fallback.is_empty() {
        let ids: Vec<(String, ())> = adj.fallback.iter().map(|s| (s.clone(), ())).collect();
        w.push(Warning::new(
            "",
            format!(
                "{} path(s): would have to be painted under --min-speed {} m/s; their leads were \
                 lengthened instead ({})",
                adj.fallback.len(),
                p.min_speed,
                first_ids(&ids)
            ),
        ));
    }
    if !adj.slowed_area.is_empty() {
        let slowest = adj.slowed_area.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        w.push(Warning::new(
            "",
            format!(
                "{} path(s): leads too short, and lengthening them would leave the flyable area \
                 (--min-height {} m, the wall's edges); painted slower instead (down to {:.2} m/s) ({})",
                adj.slowed_area.len(),
                p.min_height,
                slowest,
                first_ids(&adj.slowed_area)
            ),
        ));
    }
    if !adj.outside.is_empty() {
        w.push(Warning::new(
            "",
            format!(
                "{} path(s): lengthened leads leave the flyable area (slowing below --min-speed was not \
                 an option): check them in the preview ({})",
                adj.outside.len(),
                first_ids(&adj.outside)
            ),
        ));
    }
    for id in &adj.close_early {
        w.push(Warning::new(
            id.clone(),
            "shorter than the valve can open and close: the close command goes with the open one",
        ));
    }
    w
}

fn colour_run_warning(doc: &Document) -> Option<Warning> {
    let mut colours = std::collections::BTreeSet::new();
    let mut runs = 0;
    let mut last = None;
    for p in &doc.paths {
        if last != Some(p.color) {
            runs += 1;
            last = Some(p.color);
        }
        colours.insert(p.color);
    }
    (runs > colours.len()).then(|| {
        Warning::new(
            "",
            format!(
                "{} colours come in {runs} runs: a colour that comes back needs another flight and can \
                 (sort-paths groups colours)",
                colours.len()
            ),
        )
    })
}

struct FlightInfo {
    can: usize,
    fresh: bool,
    limit: Limit,
}

/// Refuses a take-off point from which no flight even reaches the nearest path and comes back
/// within the battery: that, not any path, is what the crew must fix.
fn check_reach(doc: &Document, p: &Params) -> Result<()> {
    let budget = p.budget_s();
    let h = home(doc, p);
    // A take-off point so far away that no flight can even reach the nearest path and come back
    // is the problem to name, not the first path.
    if let Some((i, reach)) = doc
        .paths
        .iter()
        .map(|x| p.takeoff_s + arrive_time(h, x, p) + return_time(x, h, p) + p.landing_s)
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        && reach > budget
        // The take-off point is to blame when the crew chose it (--home), or when the climb from
        // the ground to the wall frame alone does not fit (an absurd wall.origin_height).
        && (p.home_x.is_some() || 2.0 * trapezoid_time(h[1].abs(), p.travel_speed, p.accel) > budget)
    {
        let d = dist(h, flown_start(&doc.paths[i]));
        let what = format!(
            "is {} from the nearest path ({}): the flight there and back alone takes {}, more than \
             the {} a battery allows (--flight-minutes minus --reserve-minutes)",
            crate::show::metres(d),
            doc.paths[i].id,
            crate::show::minutes(reach / 60.0),
            crate::show::minutes(budget / 60.0)
        );
        return Err(match p.home_x {
            Some(x) => Error::Usage(format!(
                "--home {x}: the take-off point ({x}, {}) {what}",
                crate::show::fixed(h[1], 2)
            )),
            None => Error::invalid(
                "wall.origin_height",
                format!(
                    "the take-off point on the ground, ({}, {}), {what}",
                    crate::show::fixed(h[0], 2),
                    crate::show::fixed(h[1], 2)
                ),
            ),
        });
    }
    Ok(())
}

/// Cuts the planned paths into flights (greedy, in drawing order).
fn split_flights(doc: &Document, p: &Params) -> Result<(Vec<Flight>, Vec<FlightInfo>)> {
    let budget = p.budget_s();
    let h = home(doc, p);
    let n = doc.paths.len();
    let times: Vec<f64> = doc.paths.iter().map(|x| path_time(x, p)).collect();
    let paints: Vec<f64> = doc.paths.iter().map(|x| paint_g(x, p)).collect();
    let back = |x: &Path| return_time(x, h, p) + p.landing_s;
    let mut flights = Vec::new();
    let mut info = Vec::new();
    let mut cans: BTreeMap<Color, usize> = BTreeMap::new();
    // Grams left in the can last opened of each colour (put back on when the colour returns).
    let mut open: BTreeMap<Color, f64> = BTreeMap::new();
    let mut i = 0;
    while i < n {
        let first = &doc.paths[i];
        let color = first.color;
        let alone = p.takeoff_s + arrive_time(h, first, p) + times[i] + back(first);
        if alone > budget {
            return Err(Error::invalid(
                format!("paths[{i}]"),
                format!(
                    "path {} needs {:.1} min of flight on its own, more than the {:.1} min a battery \
                     allows (--flight-minutes minus --reserve-minutes): split it",
                    first.id,
                    alone / 60.0,
                    budget / 60.0
                ),
            ));
        }
        if paints[i] > p.can_grams {
            return Err(Error::invalid(
                format!("paths[{i}]"),
                format!(
                    "path {} needs {:.0} g of paint, more than a can holds (--can-grams {}): split it",
                    first.id, paints[i], p.can_grams
                ),
            ));
        }
        let fresh = open.get(&color).is_none_or(|&left| left < paints[i]);
        if fresh {
            open.insert(color, p.can_grams);
            *cans.entry(color).or_default() += 1;
        }
        let mut left = open.get(&color).copied().unwrap_or(p.can_grams) - paints[i];
        let mut t = p.takeoff_s + arrive_time(h, first, p) + times[i];
        let mut paint = paints[i];
        let mut prev = first;
        let mut j = i + 1;
        let limit = loop {
            if j == n {
                break Limit::Last;
            }
            let next = &doc.paths[j];
            if next.color != color {
                break Limit::Colour;
            }
            if next.cap != first.cap {
                break Limit::Cap;
            }
            let t_next = t + between_time(prev, next, p) + times[j];
            if t_next + back(next) > budget {
                break Limit::Battery;
            }
            if paints[j] > left {
                break Limit::Can;
            }
            t = t_next;
            paint += paints[j];
            left -= paints[j];
            prev = next;
            j += 1;
        };
        open.insert(color, left);
        flights.push(Flight::new([i, j], color, paint, t + back(prev)));
        info.push(FlightInfo {
            can: cans[&color],
            fresh,
            limit,
        });
        i = j;
    }
    for (f, inf) in flights.iter_mut().zip(&info) {
        f.can = Some(inf.can as u32);
        f.fresh_can = Some(inf.fresh);
        f.limit = Some(inf.limit);
    }
    Ok((flights, info))
}

fn summarise(doc: &Document, p: &Params, info: Vec<FlightInfo>, adj: &Adjusted) -> Summary {
    let mut colors: Vec<ColorSummary> = Vec::new();
    for path in &doc.paths {
        let idx = match colors.iter().position(|c| c.color == path.color) {
            Some(k) => k,
            None => {
                colors.push(ColorSummary {
                    color: path.color,
                    paths: 0,
                    painted_m: 0.0,
                    paint_g: 0.0,
                    cans: 0,
                    flights: 0,
                });
                colors.len() - 1
            }
        };
        let c = &mut colors[idx];
        c.paths += 1;
        c.painted_m += path.length();
        c.paint_g += paint_g(path, p);
    }
    let mut flights = Vec::new();
    // A cap swap: a flight continues a colour's open can with the other cap on it (a fresh can
    // gets the right cap when it is opened).
    let mut can_cap: BTreeMap<Color, Cap> = BTreeMap::new();
    let mut cap_swaps = 0;
    for (f, inf) in doc.flights.iter().zip(&info) {
        if let Some(c) = colors.iter_mut().find(|c| c.color == f.color) {
            c.flights += 1;
            c.cans = c.cans.max(inf.can);
        }
        let cap = doc.paths[f.paths[0]].cap;
        if !inf.fresh && can_cap.get(&f.color).is_some_and(|&c| c != cap) {
            cap_swaps += 1;
        }
        can_cap.insert(f.color, cap);
        flights.push(FlightSummary {
            paths: f.paths,
            color: f.color,
            can: inf.can,
            fresh_can: inf.fresh,
            cap,
            paint_g: f.paint_g,
            painted_m: doc.paths[f.paths[0]..f.paths[1]].iter().map(Path::length).sum(),
            minutes: f.time_s / 60.0,
            limit: inf.limit,
        });
    }
    // Sums of nothing (an empty document) are -0: written as 0 in the JSON summary.
    use crate::show::plus_zero;
    let air_s = plus_zero(doc.flights.iter().map(|f| f.time_s).sum());
    let painting_s = plus_zero(
        doc.paths
            .iter()
            .map(|x| x.length() / x.speed.unwrap_or(p.speed))
            .sum(),
    );
    let swaps = doc.flights.len().saturating_sub(1) as f64;
    Summary {
        paths: doc.paths.len(),
        painted_m: plus_zero(doc.paths.iter().map(Path::length).sum()),
        paint_g: plus_zero(colors.iter().map(|c| c.paint_g).sum()),
        flight_count: doc.flights.len(),
        cans: colors.iter().map(|c| c.cans).sum(),
        cap_swaps,
        air_minutes: air_s / 60.0,
        painting_minutes: painting_s / 60.0,
        day_minutes: air_s / 60.0 + swaps * p.swap_minutes,
        budget_minutes: p.budget_s() / 60.0,
        can_grams: p.can_grams,
        lengthened_lead_ins: adj.lead_in.len(),
        lengthened_lead_outs: adj.lead_out.len(),
        slowed: adj.slowed.len() + adj.slowed_area.len(),
        colors,
        flights,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::Role;

    fn line(id: &str, color: Color, cap: Cap, x0: f64, y: f64, len: f64, lead: f64) -> Path {
        let mut p = Path::new(id, Role::Stroke, color, cap, 0.04, vec![[x0, y], [x0 + len, y]]);
        if lead > 0.0 {
            p.lead_in = Some(vec![[x0 - lead, y], [x0, y]]);
            p.lead_out = Some(vec![[x0 + len, y], [x0 + len + lead, y]]);
        }
        p
    }

    #[test]
    fn trapezoid_matches_closed_form() {
        // 10 m at 2 m/s, 1 m/s²: 2 s up (2 m), 6 m cruise (3 s), 2 s down.
        assert!((trapezoid_time(10.0, 2.0, 1.0) - 7.0).abs() < 1e-12);
        // 1 m cannot reach 2 m/s: triangle, 2 * sqrt(1) = 2 s.
        assert!((trapezoid_time(1.0, 2.0, 1.0) - 2.0).abs() < 1e-12);
        assert_eq!(trapezoid_time(0.0, 2.0, 1.0), 0.0);
    }

    #[test]
    fn motion_s_and_t_are_inverse() {
        for m in [
            Motion {
                v: 0.6,
                a: 1.0,
                length: 3.0,
            },
            Motion {
                v: 2.0,
                a: 1.0,
                length: 1.0,
            },
        ] {
            for k in 0..=100 {
                let s = m.length * k as f64 / 100.0;
                assert!((m.s_at(m.t_at(s)) - s).abs() < 1e-9, "{m:?} s={s}");
            }
            assert!((m.s_at(m.duration()) - m.length).abs() < 1e-9);
            assert_eq!(m.v_at(m.duration()), 0.0);
        }
    }

    #[test]
    fn spray_on_and_off_follow_the_formula() {
        let mut d = Document::default();
        d.paths
            .push(line("p", Color::BLACK, Cap::Thin, 0.0, 1.0, 2.0, 0.5));
        let (d, _, w) = plan(d, &Params::default()).unwrap();
        assert!(w.is_empty(), "{w:?}");
        let s = d.paths[0].spray.as_ref().unwrap();
        assert!((s.on - (0.5 - 0.6 * 0.15)).abs() < 1e-12);
        assert!((s.off - (2.5 - 0.6 * 0.15)).abs() < 1e-12);
        assert_eq!(d.paths[0].speed, Some(0.6));
    }

    #[test]
    fn wide_caps_use_fill_speed_and_density_sets_speed() {
        let mut d = Document::default();
        let mut p = line("f", Color::BLACK, Cap::Wide, 0.0, 1.0, 2.0, 1.0);
        p.width = 0.2;
        d.paths.push(p);
        let (out, _, _) = plan(d.clone(), &Params::default()).unwrap();
        assert_eq!(out.paths[0].speed, Some(0.4));
        let params = Params {
            density: Some(25.0),
            ..Params::default()
        };
        let (out, _, _) = plan(d, &params).unwrap();
        // 2 g/s over 0.2 m at 25 g/m²: 0.4 m/s.
        let v = out.paths[0].speed.unwrap();
        assert!((v - 2.0 / (25.0 * 0.2)).abs() < 1e-12);
        // The density holds: paint per square metre of painted line.
        let g = paint_g(&out.paths[0], &params);
        assert!((g / (2.0 * 0.2) - 25.0).abs() < 1e-9);
    }

    #[test]
    fn short_leads_are_lengthened_along_the_tangent() {
        let mut d = Document::default();
        d.paths
            .push(line("p", Color::BLACK, Cap::Thin, 0.0, 1.0, 2.0, 0.05));
        let (out, s, w) = plan(d, &Params::default()).unwrap();
        assert_eq!(w.len(), 2, "{w:?}");
        assert_eq!((s.lengthened_lead_ins, s.lengthened_lead_outs), (1, 1));
        let p = &out.paths[0];
        let lin = p.lead_in.as_ref().unwrap();
        // Still on the line y = 1, further left, and long enough.
        assert!(lin.iter().all(|q| (q[1] - 1.0).abs() < 1e-12));
        assert!(polyline_length(lin) >= Params::default().lead_in_needed(0.6));
        assert!(p.spray.as_ref().unwrap().on >= 0.6 * 0.6 / 2.0 - 1e-9);
    }

    #[test]
    fn slow_mode_lowers_the_speed_to_fit_the_leads() {
        let mut d = Document::default();
        d.paths
            .push(line("p", Color::BLACK, Cap::Thin, 0.0, 1.0, 2.0, 0.1));
        let params = Params {
            short_lead: ShortLead::Slow,
            ..Params::default()
        };
        let (out, s, _) = plan(d, &params).unwrap();
        assert_eq!(s.slowed, 1);
        let p = &out.paths[0];
        let v = p.speed.unwrap();
        assert!(v < 0.6 && v >= params.min_speed);
        assert!(params.lead_in_needed(v) <= 0.1 + 1e-9);
        assert!(params.lead_out_needed(v) <= 0.1 + 1e-9);
        assert!((polyline_length(p.lead_in.as_ref().unwrap()) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_lead_that_would_dig_into_the_ground_slows_the_path_instead() {
        let mut d = Document {
            wall: Some(crate::doc::Wall::default()),
            ..Document::default()
        };
        // A downward path starting just above the 0.5 m minimum height: its lead-in (upwards)
        // is fine, its short lead-out points at the ground.
        let mut p = Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.04,
            vec![[1.0, 2.0], [1.0, 0.55]],
        );
        p.lead_in = Some(vec![[1.0, 2.5], [1.0, 2.0]]);
        p.lead_out = Some(vec![[1.0, 0.55], [1.0, 0.5]]);
        d.paths.push(p);
        let (out, s, w) = plan(d, &Params::default()).unwrap();
        assert_eq!((s.slowed, s.lengthened_lead_outs), (1, 0), "{w:?}");
        let v = out.paths[0].speed.unwrap();
        assert!(Params::default().lead_out_needed(v) <= 0.05 + 1e-9);
        assert_eq!(out.paths[0].lead_out.as_ref().unwrap()[1], [1.0, 0.5]);
    }

    #[test]
    fn a_path_too_long_for_a_can_is_split_into_parts_that_abut() {
        let mut d = Document::default();
        d.paths
            .push(line("huge", Color::BLACK, Cap::Thin, 0.0, 1.0, 400.0, 1.0));
        let p = Params::default();
        let (out, _, w) = plan(d.clone(), &p).unwrap();
        assert!(
            out.paths.len() >= 3,
            "400 m at 1 g/s and 0.6 m/s is 667 g: {}",
            out.paths.len()
        );
        let mut at = [0.0, 1.0];
        for (k, part) in out.paths.iter().enumerate() {
            assert_eq!(part.id, format!("huge.{}", k + 1));
            assert!(
                crate::geom::dist(part.start(), at) < 1e-9,
                "part {k} starts where the last ended"
            );
            at = part.end();
            assert!(paint_g(part, &p) <= p.can_grams * SPLIT_SHARE + 1e-9);
            let s = part.spray.as_ref().expect("each part gets its valve timing");
            assert!(s.on < s.off);
            // Flown at constant speed, each part's paint starts at its first point and stops at
            // its last, so the parts' paint abuts at the cuts.
            let m = path_motion(part, &p);
            let lead_in = lead_len(&part.lead_in);
            let starts = m.s_at(m.t_at(s.on) + s.latency);
            let stops = m.s_at(m.t_at(s.off) + s.close_latency());
            assert!(
                (starts - lead_in).abs() < 1e-6,
                "part {k}: paint starts at {starts} m, not {lead_in} m"
            );
            assert!(
                (stops - lead_in - part.length()).abs() < 1e-6,
                "part {k}: paint stops at {stops} m, not {} m",
                lead_in + part.length()
            );
        }
        assert!(crate::geom::dist(at, [400.0, 1.0]) < 1e-9);
        let total: f64 = out.paths.iter().map(Path::length).sum();
        assert!((total - 400.0).abs() < 1e-6);
        assert!(out.flights.iter().all(|f| f.paint_g <= p.can_grams));
        assert!(
            w.iter()
                .any(|w| w.what.contains("split into") && w.what.contains("huge")),
            "{w:?}"
        );
        // A path that no part of can be flown (home a thousand km away) is an error naming it.
        let far = Params {
            home_x: Some(1e6),
            ..Params::default()
        };
        let e = plan(d, &far).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("huge"), "{e}");
    }

    #[test]
    fn the_json_summary_gives_minutes_to_a_thousandth() {
        let mut d = Document::default();
        d.paths
            .push(line("a", Color::BLACK, Cap::Thin, 0.0, 1.0, 1.234567, 0.3));
        let (_, summary, _) = plan(d, &Params::default()).unwrap();
        let r = summary.rounded();
        let thousandths = |v: f64| (v * 1e3 - (v * 1e3).round()).abs() < 1e-6;
        assert!(
            !thousandths(summary.air_minutes),
            "the raw figure has more digits"
        );
        for v in [
            r.air_minutes,
            r.painting_minutes,
            r.day_minutes,
            r.budget_minutes,
            r.flights[0].minutes,
        ] {
            assert!(thousandths(v), "{v}");
        }
        assert!((r.air_minutes - summary.air_minutes).abs() <= 5e-4 + 1e-12);
    }

    #[test]
    fn a_document_with_regions_is_refused() {
        let mut d = Document::default();
        d.regions.push(crate::doc::Region::new(
            "r0",
            Color::BLACK,
            crate::doc::FillRule::Nonzero,
            vec![vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]],
        ));
        let e = plan(d, &Params::default()).unwrap_err().to_string();
        assert!(e.starts_with("regions: 1 region(s) are not infilled yet"), "{e}");
    }

    #[test]
    fn flights_change_with_colour_and_reuse_a_can_after_a_battery_cut() {
        let red = Color([200, 0, 0]);
        let mut d = Document::default();
        for k in 0..3 {
            d.paths.push(line(
                &format!("b{k}"),
                Color::BLACK,
                Cap::Thin,
                0.0,
                k as f64,
                2.0,
                0.5,
            ));
        }
        d.paths.push(line("r0", red, Cap::Thin, 0.0, 5.0, 2.0, 0.5));
        let (out, s, _) = plan(d.clone(), &Params::default()).unwrap();
        assert_eq!(out.flights.len(), 2);
        assert_eq!(out.flights[0].paths, [0, 3]);
        assert_eq!(out.flights[1].color, red);
        assert_eq!(s.cans, 2);
        // A tight battery: one path per flight, the can carries over.
        let one = (0..4)
            .map(|i| flight_time(&out, [i, i + 1], &Params::default()))
            .fold(0.0, f64::max);
        let params = Params {
            flight_minutes: (one + 1.0) / 60.0,
            reserve_minutes: 0.0,
            ..Params::default()
        };
        let (out, s, _) = plan(d, &params).unwrap();
        assert_eq!(out.flights.len(), 4);
        assert!(!s.flights[1].fresh_can);
        assert_eq!(s.colors[0].cans, 1);
        for f in &out.flights {
            assert!(f.time_s <= params.budget_s());
        }
    }

    #[test]
    fn one_cap_per_flight_with_the_wide_paths_of_a_colour_first() {
        let red = Color([200, 0, 0]);
        let mut d = Document::default();
        // Black: thin, wide, thin, wide (as sort-paths may leave them); then red, thin only.
        for (k, cap) in [Cap::Thin, Cap::Wide, Cap::Thin, Cap::Wide]
            .into_iter()
            .enumerate()
        {
            d.paths
                .push(line(&format!("b{k}"), Color::BLACK, cap, 0.0, k as f64, 2.0, 0.5));
        }
        d.paths.push(line("r0", red, Cap::Thin, 0.0, 5.0, 2.0, 0.5));
        let (out, s, _) = plan(d, &Params::default()).unwrap();
        let ids: Vec<&str> = out.paths.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(
            ids,
            ["b1", "b3", "b0", "b2", "r0"],
            "wide first within the colour, in order"
        );
        assert_eq!(out.flights.len(), 3);
        assert_eq!(out.flights[0].paths, [0, 2]);
        assert_eq!(out.flights[0].limit, Some(Limit::Cap));
        for f in &out.flights {
            let caps: std::collections::BTreeSet<_> = out.paths[f.paths[0]..f.paths[1]]
                .iter()
                .map(|p| p.cap == Cap::Wide)
                .collect();
            assert_eq!(caps.len(), 1, "one cap per flight");
        }
        assert_eq!(
            s.cap_swaps, 1,
            "black's can changes cap once; red's fresh can gets its own"
        );
        assert_eq!((s.flights[0].cap, s.flights[1].cap), (Cap::Wide, Cap::Thin));
        assert!(!s.flights[1].fresh_can, "the same can, another cap");
    }

    #[test]
    fn a_colour_that_comes_back_starts_with_the_cap_its_can_has() {
        let red = Color([200, 0, 0]);
        let mut d = Document::default();
        // Black wide + thin, red over it, black again wide + thin (a layer split black's run).
        for (id, color, cap, y) in [
            ("b0", Color::BLACK, Cap::Wide, 0.0),
            ("b1", Color::BLACK, Cap::Thin, 1.0),
            ("r0", red, Cap::Thin, 2.0),
            ("b2", Color::BLACK, Cap::Wide, 3.0),
            ("b3", Color::BLACK, Cap::Thin, 4.0),
        ] {
            d.paths.push(line(id, color, cap, 0.0, y, 2.0, 0.5));
        }
        let (out, s, _) = plan(d, &Params::default()).unwrap();
        let ids: Vec<&str> = out.paths.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(
            ids,
            ["b0", "b1", "r0", "b3", "b2"],
            "black's can still has the thin cap"
        );
        let caps: Vec<Cap> = s.flights.iter().map(|f| f.cap).collect();
        assert_eq!(caps, [Cap::Wide, Cap::Thin, Cap::Thin, Cap::Thin, Cap::Wide]);
        assert!(!s.flights[3].fresh_can, "black's can carries on");
        // Wide first again would have swapped twice on black's return (thin -> wide -> thin).
        assert_eq!(s.cap_swaps, 2);
    }

    #[test]
    fn empty_document_plans_to_nothing() {
        let (d, s, w) = plan(Document::default(), &Params::default()).unwrap();
        assert!(d.flights.is_empty() && w.is_empty());
        assert_eq!((s.paths, s.flight_count, s.cans), (0, 0, 0));
        assert_eq!(s.lines().len(), 1, "the totals alone: {:?}", s.lines());
    }

    #[test]
    fn the_summary_of_a_big_plan_lists_a_few_flights_and_counts_the_rest() {
        // 30 colours, two 1 m lines each, the wide cap on every third: 30 flights.
        let mut d = Document::default();
        for k in 0..30u8 {
            let cap = if k % 3 == 0 { Cap::Wide } else { Cap::Thin };
            let c = Color([k * 8, 0, 255 - k * 8]);
            for j in 0..2 {
                let y = 1.0 + f64::from(k) * 0.2 + f64::from(j) * 0.1;
                d.paths.push(line(&format!("p{k}.{j}"), c, cap, 1.0, y, 1.0, 0.5));
            }
        }
        let (out, s, _) = plan(d, &Params::default()).unwrap();
        assert_eq!(out.flights.len(), 30);
        let lines = s.lines();
        // Totals, 12 colours and their count, the caps, 5 flights and their count.
        assert_eq!(
            lines.len(),
            1 + SUMMARY_COLORS + 1 + 1 + SUMMARY_FLIGHTS + 1,
            "{lines:#?}"
        );
        assert_eq!(
            lines[SUMMARY_COLORS + 1],
            "... and 18 more colours (every colour in --json-summary)"
        );
        let caps = &lines[SUMMARY_COLORS + 2];
        assert!(
            caps.starts_with("thin cap: 20 flights, 40 paths, 40.0 m, "),
            "{caps}"
        );
        assert!(
            caps.contains("; wide cap: 10 flights, 20 paths, 20.0 m, "),
            "{caps}"
        );
        assert!(
            lines[SUMMARY_COLORS + 3].starts_with("flight 1: paths 0..2, "),
            "{lines:#?}"
        );
        assert!(
            lines[SUMMARY_COLORS + 7].starts_with("flight 5: paths 8..10, "),
            "{lines:#?}"
        );
        assert_eq!(
            lines.last().unwrap(),
            "... and 25 more flights (every flight in --json-summary and `inspect`)"
        );
        // The JSON summary keeps every flight and colour.
        assert_eq!((s.flights.len(), s.colors.len()), (30, 30));
    }
}
