//! `inspect`: what a path document holds, for the operator: how far through the pipeline it is
//! (regions, leads, speeds, spray, flights), counts, colours, where it lies on the wall, the
//! flights table, and what looks wrong. [`inspect`] computes an [`Inspection`], which prints as
//! text ([`Inspection::text`]) or serialises as the JSON that `inspect --json` writes (specified in
//! docs/tools/inspect.md; its field names are the struct fields below).
//!
//! # The wall
//! The wall is the rectangle `x` in `[0, wall.width]`, `y` in `[-origin_height, wall.height -
//! origin_height]`: its foot is the ground, `origin_height` below the frame's origin, and
//! `wall.height` is its height above the ground (as `extend-paths` and `plan-spray` read it).
//! Heights above ground are `y + origin_height`.
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Path, Role, Wall};
//! use muralist::inspect::{Options, inspect};
//! let mut doc = Document::default();
//! doc.wall = Some(Wall { width: Some(10.0), height: Some(5.0), ..Wall::default() });
//! doc.paths.push(Path::new("p0", Role::Stroke, Color::BLACK, Cap::Thin, 0.02,
//!     vec![[1.0, 2.0], [4.0, 2.0]]));
//! let i = inspect(&doc, None, &Options::default());
//! assert_eq!(i.stage.name, "infilled");
//! assert_eq!(i.extent.margins.unwrap().right, 6.0);
//! assert!(i.text("plan.json").contains("1 path: 1 stroke"));
//! ```

use crate::doc::flights::StaleFlights;
use crate::doc::{Cap, Color, Document, Path, Role, bounds_of};
use crate::plan::extend::DEFAULT_MIN_HEIGHT;
use crate::show::{fixed, plus_zero, rounded};
use serde::Serialize;
use std::fmt::Write as _;

/// The value of the JSON's `format` field.
pub const FORMAT: &str = "muralist/inspect";
/// The version of the JSON `inspect --json` writes.
pub const VERSION: u32 = 1;

/// What to check against.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Lowest height above ground the drone may fly, metres (as `extend-paths --min-height`).
    pub min_height: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            min_height: DEFAULT_MIN_HEIGHT,
        }
    }
}

/// Everything `inspect` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inspection {
    /// Always [`FORMAT`].
    pub format: &'static str,
    /// Always [`VERSION`].
    pub version: u32,
    /// How far through the pipeline the document is.
    pub stage: Stage,
    /// The tools that made it, oldest first (from `history`).
    pub history: Vec<String>,
    /// Counts of paths and regions.
    pub counts: Counts,
    /// Totals over all paths.
    pub totals: Totals,
    /// One entry per colour, in order of first appearance (paths, then regions).
    pub colors: Vec<ColorRow>,
    /// Where the document lies, wall frame metres.
    pub extent: Extent,
    /// The flights, in order; empty when there are none (or they were stale).
    pub flights: Vec<FlightRow>,
    /// What looks wrong, one sentence each (also printed on stderr as warnings).
    pub findings: Vec<String>,
}

/// How far through the pipeline the document is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stage {
    /// `empty`, `traced` (regions not yet infilled), `infilled` (paths without leads),
    /// `extended` (leads, not planned), `partly planned` (some paths planned), or `planned`.
    pub name: &'static str,
    /// The next tools to run, e.g. `infill`; `fly` when planned.
    pub next: String,
    /// Regions not yet infilled.
    pub regions: usize,
    /// Paths.
    pub paths: usize,
    /// Paths with a lead-in and a lead-out.
    pub with_leads: usize,
    /// Paths with a `speed`.
    pub with_speed: usize,
    /// Paths with a `spray` block.
    pub with_spray: usize,
    /// Flights that fit the paths.
    pub flights: usize,
    /// Flights the reader dropped because they no longer fit the paths, if any.
    pub stale_flights: Option<Stale>,
}

/// Flights that no longer fit the paths.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stale {
    /// How many there were.
    pub count: usize,
    /// The JSON location of the first problem.
    pub at: String,
    /// What the problem is.
    pub reason: String,
}

/// Counts of paths and regions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Counts {
    /// Paths.
    pub paths: usize,
    /// `stroke` paths.
    pub strokes: usize,
    /// `fill` paths.
    pub fills: usize,
    /// `erase` paths.
    pub erases: usize,
    /// Paths with the thin cap.
    pub thin: usize,
    /// Paths with the wide cap.
    pub wide: usize,
    /// Closed paths.
    pub closed: usize,
    /// Painted points over all paths.
    pub points: usize,
    /// Regions.
    pub regions: usize,
    /// Rings over all regions.
    pub rings: usize,
}

/// Totals over all paths.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Totals {
    /// Painted length, metres.
    pub painted_m: f64,
    /// Painted area, square metres: length times width summed over the paths (overlaps counted
    /// twice).
    pub painted_m2: f64,
    /// Length of the leads, metres.
    pub lead_m: f64,
    /// Painting time at the planned speeds, seconds (paths with a `speed` only).
    pub painting_s: f64,
    /// Paint over all flights, grams (`None` without flights).
    pub paint_g: Option<f64>,
    /// Air time over all flights, seconds (`None` without flights).
    pub air_s: Option<f64>,
}

/// One colour.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColorRow {
    /// The colour.
    pub color: Color,
    /// Paths of this colour.
    pub paths: usize,
    /// Regions of this colour.
    pub regions: usize,
    /// Painted length, metres.
    pub painted_m: f64,
    /// Painted area (length times width), square metres.
    pub painted_m2: f64,
    /// Flights of this colour.
    pub flights: usize,
    /// Paint over its flights, grams (`None` without flights).
    pub paint_g: Option<f64>,
}

/// Where the document lies, wall frame metres; boxes are `[x0, y0, x1, y1]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Extent {
    /// The painted points (and regions' rings), if any.
    pub paint: Option<[f64; 4]>,
    /// Everything the drone flies along: painted points and leads, if any.
    pub flown: Option<[f64; 4]>,
    /// The wall, when its width and height are known (see the module docs).
    pub wall: Option<[f64; 4]>,
    /// Height of the frame's origin above the ground, metres.
    pub origin_height: f64,
    /// Room between the paint and the wall's edges, metres (negative: the paint is outside).
    pub margins: Option<Margins>,
    /// Height above ground of the lowest painted point, metres.
    pub lowest_paint_above_ground: Option<f64>,
    /// Height above ground of the lowest point flown (leads included), metres.
    pub lowest_flown_above_ground: Option<f64>,
    /// The minimum flying height checked against, metres above ground.
    pub min_height: f64,
    /// Paths with a painted point outside the wall.
    pub paths_outside_wall: usize,
    /// Paths with a point (painted or lead) below the minimum flying height.
    pub paths_below_min_height: usize,
}

/// Room between the paint and the wall's edges, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Margins {
    /// From the wall's left edge to the leftmost paint.
    pub left: f64,
    /// From the rightmost paint to the wall's right edge.
    pub right: f64,
    /// From the ground to the lowest paint.
    pub bottom: f64,
    /// From the highest paint to the wall's top.
    pub top: f64,
}

/// One flight.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightRow {
    /// Its number, from 1 (as in plan-spray's summary and `select --flight`).
    pub number: usize,
    /// Half-open range of path indices.
    pub paths: [usize; 2],
    /// Number of paths.
    pub count: usize,
    /// The can's colour.
    pub color: Color,
    /// The cap of its paths: `thin`, `wide`, or `mixed`.
    pub cap: &'static str,
    /// Which can of its colour, from 1, when planned.
    pub can: Option<u32>,
    /// Whether it starts a fresh can, when planned.
    pub fresh_can: Option<bool>,
    /// What ended it, when planned.
    pub limit: Option<String>,
    /// Paint, grams.
    pub paint_g: f64,
    /// Flight time, seconds.
    pub time_s: f64,
    /// Painted length, metres.
    pub painted_m: f64,
    /// Id of its first path.
    pub first: String,
    /// Id of its last path.
    pub last: String,
}

/// The wall rectangle `[0, -origin_height, width, height - origin_height]`, when the document
/// knows the wall's width and height (see the module docs).
pub fn wall_rect(doc: &Document) -> Option<[f64; 4]> {
    let w = doc.wall.as_ref()?;
    let (width, height) = (w.width?, w.height?);
    let o = w.origin_height;
    Some([0.0, plus_zero(-o), width, height - o])
}

fn flown_points(p: &Path) -> impl Iterator<Item = &[f64; 2]> {
    p.points
        .iter()
        .chain(p.lead_in.iter().flatten())
        .chain(p.lead_out.iter().flatten())
}

fn lead_length(p: &Path) -> f64 {
    p.lead_in
        .iter()
        .chain(p.lead_out.iter())
        .map(|l| crate::geom::polyline_length(l))
        .sum()
}

/// Inspects a document; `stale` is what a lenient reader dropped (see
/// [`crate::doc::read_str_lenient`]).
pub fn inspect(doc: &Document, stale: Option<&StaleFlights>, opts: &Options) -> Inspection {
    let n = doc.paths.len();
    let count = |f: &dyn Fn(&Path) -> bool| doc.paths.iter().filter(|p| f(p)).count();
    let counts = Counts {
        paths: n,
        strokes: count(&|p| p.role == Role::Stroke),
        fills: count(&|p| p.role == Role::Fill),
        erases: count(&|p| p.role == Role::Erase),
        thin: count(&|p| p.cap == Cap::Thin),
        wide: count(&|p| p.cap == Cap::Wide),
        closed: count(&|p| p.closed),
        points: doc.paths.iter().map(|p| p.points.len()).sum(),
        regions: doc.regions.len(),
        rings: doc.regions.iter().map(|r| r.rings.len()).sum(),
    };
    let stale_row = stale.map(|s| {
        let (at, reason) = match &s.reason {
            crate::Error::Invalid { at, what, .. } => (at.clone(), what.clone()),
            other => (String::new(), other.to_string()),
        };
        Stale {
            count: s.flights.len(),
            at,
            reason,
        }
    });
    let with_leads = count(&|p| p.lead_in.is_some() && p.lead_out.is_some());
    let with_speed = count(&|p| p.speed.is_some());
    let with_spray = count(&|p| p.spray.is_some());
    let history: Vec<String> = doc.history.iter().map(|h| h.tool.clone()).collect();
    let sorted = history.iter().any(|t| t == "sort-paths");
    let (name, next) = if n == 0 && doc.regions.is_empty() {
        ("empty", "svg2paths".to_string())
    } else if !doc.regions.is_empty() {
        ("traced", "infill".to_string())
    } else if with_spray == n && with_speed == n && !doc.flights.is_empty() {
        ("planned", "fly".to_string())
    } else if with_spray > 0 || with_speed > 0 || !doc.flights.is_empty() {
        ("partly planned", "plan-spray".to_string())
    } else if with_leads > 0 {
        ("extended", "plan-spray".to_string())
    } else if sorted {
        ("infilled", "extend-paths, plan-spray".to_string())
    } else {
        ("infilled", "sort-paths, extend-paths, plan-spray".to_string())
    };
    let stage = Stage {
        name,
        next,
        regions: doc.regions.len(),
        paths: n,
        with_leads,
        with_speed,
        with_spray,
        flights: doc.flights.len(),
        stale_flights: stale_row.clone(),
    };

    let has_flights = !doc.flights.is_empty();
    // Sums of nothing (no leads, no speeds) are -0: written as 0. What the JSON holds is what
    // a crew reads: metres to 0.1 mm, square metres to 1e-6, grams to the milligram, seconds
    // to the millisecond (not 1.1459800000000002 m²).
    let (m, m2, g, s) = (
        |v: f64| rounded(v, 1e4),
        |v: f64| rounded(v, 1e6),
        |v: f64| rounded(v, 1e3),
        |v: f64| rounded(v, 1e3),
    );
    let totals = Totals {
        painted_m: m(doc.paths.iter().map(Path::length).sum()),
        painted_m2: m2(doc.paths.iter().map(|p| p.length() * p.width).sum()),
        lead_m: m(doc.paths.iter().map(lead_length).sum()),
        painting_s: s(doc
            .paths
            .iter()
            .filter_map(|p| p.speed.map(|v| p.length() / v))
            .sum()),
        paint_g: has_flights.then(|| g(doc.flights.iter().map(|f| f.paint_g).sum())),
        air_s: has_flights.then(|| s(doc.flights.iter().map(|f| f.time_s).sum())),
    };

    let mut colors: Vec<ColorRow> = Vec::new();
    let row = |colors: &mut Vec<ColorRow>, c: Color| -> usize {
        match colors.iter().position(|r| r.color == c) {
            Some(k) => k,
            None => {
                colors.push(ColorRow {
                    color: c,
                    paths: 0,
                    regions: 0,
                    painted_m: 0.0,
                    painted_m2: 0.0,
                    flights: 0,
                    paint_g: has_flights.then_some(0.0),
                });
                colors.len() - 1
            }
        }
    };
    for p in &doc.paths {
        let k = row(&mut colors, p.color);
        let r = &mut colors[k];
        r.paths += 1;
        r.painted_m += p.length();
        r.painted_m2 += p.length() * p.width;
    }
    for reg in &doc.regions {
        let k = row(&mut colors, reg.color);
        colors[k].regions += 1;
    }
    for f in &doc.flights {
        let k = row(&mut colors, f.color);
        let r = &mut colors[k];
        r.flights += 1;
        r.paint_g = r.paint_g.map(|g| g + f.paint_g);
    }
    for r in &mut colors {
        r.painted_m = m(r.painted_m);
        r.painted_m2 = m2(r.painted_m2);
        r.paint_g = r.paint_g.map(g);
    }

    let origin = doc.wall.as_ref().map_or(0.0, |w| w.origin_height);
    let wall = wall_rect(doc);
    let paint = doc.bounds();
    let flown = bounds_of(
        doc.paths
            .iter()
            .flat_map(flown_points)
            .chain(doc.regions.iter().flat_map(|r| r.rings.iter().flatten())),
    );
    let margins = match (paint, wall) {
        (Some(p), Some(w)) => Some(Margins {
            left: p[0] - w[0],
            right: w[2] - p[2],
            bottom: p[1] - w[1],
            top: w[3] - p[3],
        }),
        _ => None,
    };
    let inside = |q: &[f64; 2], w: &[f64; 4]| {
        let e = 1e-9;
        q[0] >= w[0] - e && q[0] <= w[2] + e && q[1] >= w[1] - e && q[1] <= w[3] + e
    };
    let paths_outside_wall = wall.map_or(0, |w| {
        doc.paths
            .iter()
            .filter(|p| p.points.iter().any(|q| !inside(q, &w)))
            .count()
    });
    let floor = opts.min_height - origin;
    let paths_below_min_height = doc
        .paths
        .iter()
        .filter(|p| flown_points(p).any(|q| q[1] < floor - 1e-9))
        .count();
    let extent = Extent {
        paint,
        flown,
        wall,
        origin_height: origin,
        margins,
        lowest_paint_above_ground: paint.map(|b| b[1] + origin),
        lowest_flown_above_ground: flown.map(|b| b[1] + origin),
        min_height: opts.min_height,
        paths_outside_wall,
        paths_below_min_height,
    };

    let flights: Vec<FlightRow> = doc
        .flights
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let ps = &doc.paths[f.paths[0]..f.paths[1]];
            let cap = if ps.iter().all(|p| p.cap == Cap::Thin) {
                "thin"
            } else if ps.iter().all(|p| p.cap == Cap::Wide) {
                "wide"
            } else {
                "mixed"
            };
            FlightRow {
                number: i + 1,
                paths: f.paths,
                count: ps.len(),
                color: f.color,
                cap,
                can: f.can,
                fresh_can: f.fresh_can,
                limit: f.limit.map(|l| l.name().to_string()),
                paint_g: g(f.paint_g),
                time_s: s(f.time_s),
                painted_m: m(ps.iter().map(Path::length).sum()),
                first: ps.first().map(|p| p.id.clone()).unwrap_or_default(),
                last: ps.last().map(|p| p.id.clone()).unwrap_or_default(),
            }
        })
        .collect();

    let mut findings = Vec::new();
    if let Some(s) = &stale_row {
        findings.push(format!(
            "{} stale flight(s) dropped: {}: {} (run plan-spray, or take parts of a plan with select)",
            s.count, s.at, s.reason
        ));
    }
    if paths_outside_wall > 0 {
        findings.push(format!("{paths_outside_wall} path(s) paint outside the wall"));
    }
    if paths_below_min_height > 0 {
        findings.push(format!(
            "{paths_below_min_height} path(s) fly below the minimum height of {} m above ground",
            fixed(opts.min_height, 2)
        ));
    }
    if name == "partly planned" {
        findings.push(format!(
            "partly planned: {with_speed} of {n} paths have a speed, {with_spray} a spray block, \
             {} flight(s): run plan-spray",
            doc.flights.len()
        ));
    }
    let mixed: Vec<usize> = flights
        .iter()
        .filter(|f| f.cap == "mixed")
        .map(|f| f.number)
        .collect();
    if !mixed.is_empty() {
        findings.push(format!(
            "flight(s) {} mix thin and wide caps: a cap swap needs a landing",
            join(mixed.iter().map(|k| k.to_string()))
        ));
    }

    Inspection {
        format: FORMAT,
        version: VERSION,
        stage,
        history,
        counts,
        totals,
        colors,
        extent,
        flights,
        findings,
    }
}

fn join(it: impl Iterator<Item = String>) -> String {
    it.collect::<Vec<_>>().join(", ")
}

/// A duration in seconds as a crew reads it: `45 s`, `12.5 min`, `1 h 05 min`.
fn duration(seconds: f64) -> String {
    crate::show::minutes(seconds / 60.0)
}

fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

impl Inspection {
    /// The report as text, `name` being the file inspected.
    pub fn text(&self, name: &str) -> String {
        let mut s = String::new();
        let st = &self.stage;
        let _ = writeln!(s, "{name}: {} (next: {})", st.name, st.next);
        if !self.history.is_empty() {
            let _ = writeln!(s, "  made by    {}", self.history.join(" | "));
        }
        let c = &self.counts;
        let _ = writeln!(
            s,
            "  paths      {}: {}, {}, {}; {} thin, {} wide; {} closed; {} points",
            plural(c.paths, "path", "paths"),
            plural(c.strokes, "stroke", "strokes"),
            plural(c.fills, "fill", "fills"),
            plural(c.erases, "erase patch", "erase patches"),
            c.thin,
            c.wide,
            c.closed,
            c.points
        );
        let _ = writeln!(s, "  regions    {} ({} rings) not infilled", c.regions, c.rings);
        let _ = writeln!(
            s,
            "  planned    leads on {} of {n}, speed on {} of {n}, spray on {} of {n}; {}",
            st.with_leads,
            st.with_speed,
            st.with_spray,
            match &st.stale_flights {
                Some(x) => format!("{} stale flight(s) dropped", x.count),
                None => plural(st.flights, "flight", "flights"),
            },
            n = st.paths
        );
        let t = &self.totals;
        let _ = write!(
            s,
            "  painted    {} m ({} m2 at the planned widths), leads {} m",
            fixed(t.painted_m, 1),
            fixed(t.painted_m2, 2),
            fixed(t.lead_m, 1)
        );
        if t.painting_s > 0.0 {
            let _ = write!(s, ", {} painting", duration(t.painting_s));
        }
        s.push('\n');
        if let (Some(g), Some(air)) = (t.paint_g, t.air_s) {
            let _ = writeln!(
                s,
                "  flights    {} g of paint, {} in the air",
                fixed(g, 0),
                duration(air)
            );
        }

        if !self.colors.is_empty() {
            s.push_str("\ncolours\n");
            let _ = writeln!(
                s,
                "  {:<8} {:>6} {:>7} {:>10} {:>8} {:>7} {:>8}",
                "colour", "paths", "regions", "painted m", "m2", "flights", "paint g"
            );
            for r in &self.colors {
                let _ = writeln!(
                    s,
                    "  {:<8} {:>6} {:>7} {:>10} {:>8} {:>7} {:>8}",
                    r.color.to_string(),
                    r.paths,
                    r.regions,
                    fixed(r.painted_m, 1),
                    fixed(r.painted_m2, 2),
                    r.flights,
                    r.paint_g.map_or("-".to_string(), |g| fixed(g, 0))
                );
            }
        }

        let e = &self.extent;
        s.push_str("\nextent (wall frame, metres)\n");
        let _ = writeln!(s, "  {:<7} {:>8} {:>8} {:>8} {:>8}", "", "x0", "y0", "x1", "y1");
        for (label, b) in [("paint", e.paint), ("flown", e.flown), ("wall", e.wall)] {
            match b {
                Some(b) => {
                    let _ = writeln!(
                        s,
                        "  {label:<7} {:>8} {:>8} {:>8} {:>8}",
                        fixed(b[0], 2),
                        fixed(b[1], 2),
                        fixed(b[2], 2),
                        fixed(b[3], 2)
                    );
                }
                None if label == "wall" => {
                    let _ = writeln!(s, "  {label:<7} unknown (no wall width and height)");
                }
                None => {}
            }
        }
        if let Some(m) = e.margins {
            let _ = writeln!(
                s,
                "  margins  left {}, right {}, bottom {}, top {}{}",
                fixed(m.left, 2),
                fixed(m.right, 2),
                fixed(m.bottom, 2),
                fixed(m.top, 2),
                if e.paths_outside_wall > 0 {
                    format!(" ({} path(s) outside the wall)", e.paths_outside_wall)
                } else {
                    String::new()
                }
            );
        }
        if let Some(low) = e.lowest_flown_above_ground {
            let _ = writeln!(
                s,
                "  lowest   paint {} m, flown {} m above ground (minimum height {} m{})",
                e.lowest_paint_above_ground.map_or("-".into(), |v| fixed(v, 2)),
                fixed(low, 2),
                fixed(e.min_height, 2),
                if e.paths_below_min_height > 0 {
                    format!(": {} path(s) below it", e.paths_below_min_height)
                } else {
                    String::new()
                }
            );
        }

        if !self.flights.is_empty() {
            s.push_str("\nflights\n");
            let _ = writeln!(
                s,
                "  {:>6} {:>11} {:>5} {:<8} {:<5} {:>4} {:<5} {:<8} {:>7} {:>11} {:>9}  first..last",
                "flight",
                "paths",
                "n",
                "colour",
                "cap",
                "can",
                "fresh",
                "ends",
                "paint g",
                "time",
                "painted m"
            );
            for f in &self.flights {
                let _ = writeln!(
                    s,
                    "  {:>6} {:>11} {:>5} {:<8} {:<5} {:>4} {:<5} {:<8} {:>7} {:>11} {:>9}  {}..{}",
                    f.number,
                    format!("{}..{}", f.paths[0], f.paths[1]),
                    f.count,
                    f.color.to_string(),
                    f.cap,
                    f.can.map_or("-".into(), |c| c.to_string()),
                    f.fresh_can.map_or("-", |b| if b { "yes" } else { "no" }),
                    f.limit.as_deref().unwrap_or("-"),
                    fixed(f.paint_g, 0),
                    duration(f.time_s),
                    fixed(f.painted_m, 1),
                    f.first,
                    f.last
                );
            }
        }
        if !self.findings.is_empty() {
            s.push_str("\nfindings\n");
            for f in &self.findings {
                let _ = writeln!(s, "  - {f}");
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{FillRule, Flight, Limit, Region, Spray, Wall};

    const RED: Color = Color([200, 0, 0]);
    const BLUE: Color = Color([0, 0, 200]);

    /// A 10 x 5 m wall whose origin is 0.5 m above the ground: two red strokes 2 m long (y = 1
    /// and 2) and a blue 3 m fill at y = 3, all with 0.3 m leads, planned in two flights.
    fn plan() -> Document {
        let mut d = Document {
            wall: Some(Wall {
                width: Some(10.0),
                height: Some(5.0),
                origin_height: 0.5,
                ..Wall::default()
            }),
            ..Document::default()
        };
        for (i, (c, cap, y, len)) in [
            (RED, Cap::Thin, 1.0, 2.0),
            (RED, Cap::Thin, 2.0, 2.0),
            (BLUE, Cap::Wide, 3.0, 3.0),
        ]
        .into_iter()
        .enumerate()
        {
            let role = if cap == Cap::Wide {
                Role::Fill
            } else {
                Role::Stroke
            };
            let mut p = Path::new(
                format!("p{i}"),
                role,
                c,
                cap,
                0.05,
                vec![[1.0, y], [1.0 + len, y]],
            );
            p.lead_in = Some(vec![[0.7, y], [1.0, y]]);
            p.lead_out = Some(vec![[1.0 + len, y], [1.3 + len, y]]);
            p.speed = Some(0.5);
            p.spray = Some(Spray {
                on: 0.2,
                off: len + 0.2,
                latency: 0.1,
                close_latency: None,
                extra: Default::default(),
            });
            d.paths.push(p);
        }
        let mut f1 = Flight::new([0, 2], RED, 8.0, 300.0);
        f1.can = Some(1);
        f1.fresh_can = Some(true);
        f1.limit = Some(Limit::Colour);
        d.flights = vec![f1, Flight::new([2, 3], BLUE, 6.0, 4000.0)];
        d.push_history("svg2paths", vec![]);
        d.push_history("plan-spray", vec![]);
        d
    }

    #[test]
    fn the_json_figures_are_rounded_as_a_crew_reads_them() {
        let mut d = plan();
        // 1.1459800000000002 m² and 8.734000000000002 m unrounded.
        d.paths.truncate(1);
        d.paths[0].width = 0.13121;
        d.paths[0].points = vec![[1.0, 1.0], [1.0 + 8.734000000000002, 1.0]];
        d.flights = vec![Flight::new([0, 1], RED, 47.154865571661965, 3.0)];
        let i = inspect(&d, None, &Options::default());
        assert_eq!(i.totals.painted_m, 8.734);
        assert_eq!(i.totals.painted_m2, 1.145988);
        assert_eq!(i.totals.paint_g, Some(47.155));
        assert_eq!(
            (i.colors[0].painted_m, i.colors[0].painted_m2, i.colors[0].paint_g),
            (8.734, 1.145988, Some(47.155))
        );
        let json = serde_json::to_string(&i).unwrap();
        assert!(json.contains("\"painted_m2\":1.145988,"), "{json}");
        let flight = serde_json::to_string(&i.flights).unwrap();
        assert!(
            flight.contains("\"paint_g\":47.155,") && flight.contains("\"painted_m\":8.734,"),
            "{flight}"
        );
    }

    #[test]
    fn a_planned_document_is_ready_to_fly_with_its_figures() {
        let i = inspect(&plan(), None, &Options::default());
        assert_eq!((i.stage.name, i.stage.next.as_str()), ("planned", "fly"));
        assert_eq!((i.counts.strokes, i.counts.fills, i.counts.wide), (2, 1, 1));
        assert!((i.totals.painted_m - 7.0).abs() < 1e-12);
        assert!((i.totals.painted_m2 - 0.35).abs() < 1e-12);
        assert!((i.totals.lead_m - 1.8).abs() < 1e-12);
        assert!((i.totals.painting_s - 14.0).abs() < 1e-12);
        assert_eq!((i.totals.paint_g, i.totals.air_s), (Some(14.0), Some(4300.0)));
        assert_eq!(i.colors.len(), 2);
        assert_eq!(
            (i.colors[0].paths, i.colors[0].flights, i.colors[0].paint_g),
            (2, 1, Some(8.0))
        );
        assert_eq!(i.flights[1].number, 2);
        assert_eq!((i.flights[1].first.as_str(), i.flights[1].cap), ("p2", "wide"));
        assert!(i.findings.is_empty(), "{:?}", i.findings);
        let t = i.text("plan.json");
        assert!(t.starts_with("plan.json: planned (next: fly)\n"), "{t}");
        assert!(t.contains("1 h 07 min"), "{t}"); // 4000 s
        assert!(t.contains("5.0 min"), "{t}"); // 300 s
    }

    #[test]
    fn the_wall_stands_on_the_ground_below_the_origin() {
        let i = inspect(&plan(), None, &Options::default());
        assert_eq!(i.extent.wall, Some([0.0, -0.5, 10.0, 4.5]));
        let m = i.extent.margins.unwrap();
        assert_eq!((m.left, m.right, m.bottom, m.top), (1.0, 6.0, 1.5, 1.5));
        assert_eq!(i.extent.lowest_paint_above_ground, Some(1.5));
        assert_eq!(i.extent.flown, Some([0.7, 1.0, 4.3, 3.0]));
    }

    #[test]
    fn outside_the_wall_and_below_the_minimum_height_are_findings() {
        let mut d = plan();
        d.paths[2].points = vec![[8.0, 3.0], [11.0, 3.0]];
        d.paths[2].lead_in = None;
        d.paths[2].lead_out = None;
        d.paths[0].lead_in = Some(vec![[0.7, -0.2], [1.0, 1.0]]);
        let i = inspect(&d, None, &Options { min_height: 0.5 });
        assert_eq!(i.extent.paths_outside_wall, 1);
        assert_eq!(i.extent.paths_below_min_height, 1);
        assert!(i.extent.margins.unwrap().right < 0.0);
        assert_eq!(i.findings.len(), 2, "{:?}", i.findings);
        assert!(i.findings[1].contains("below the minimum height of 0.50 m"));
    }

    #[test]
    fn stages_follow_the_pipeline() {
        let stage = |d: &Document| inspect(d, None, &Options::default()).stage.name;
        assert_eq!(stage(&Document::default()), "empty");
        let mut d = plan();
        d.regions.push(Region::new(
            "r0",
            BLUE,
            FillRule::Nonzero,
            vec![vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]],
        ));
        assert_eq!(stage(&d), "traced");
        d.regions.clear();
        d.flights.clear();
        assert_eq!(stage(&d), "partly planned");
        for p in &mut d.paths {
            p.speed = None;
            p.spray = None;
        }
        assert_eq!(stage(&d), "extended");
        for p in &mut d.paths {
            p.lead_in = None;
            p.lead_out = None;
        }
        let i = inspect(&d, None, &Options::default());
        assert_eq!(
            (i.stage.name, i.stage.next.as_str()),
            ("infilled", "sort-paths, extend-paths, plan-spray")
        );
    }

    #[test]
    fn stale_flights_are_reported() {
        let mut d = plan();
        d.paths.truncate(2);
        let stale = crate::doc::flights::drop_stale(&mut d).unwrap();
        let i = inspect(&d, Some(&stale), &Options::default());
        let s = i.stage.stale_flights.as_ref().unwrap();
        assert_eq!((s.count, s.at.as_str()), (2, "flights[1].paths"));
        assert_eq!(i.stage.name, "partly planned");
        assert!(i.findings[0].starts_with("2 stale flight(s) dropped: flights[1].paths: [2, 3) is not"));
        assert!(i.text("x").contains("2 stale flight(s) dropped"));
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(fixed(-0.001, 2), "0.00");
        assert_eq!(fixed(-0.01, 2), "-0.01");
        assert_eq!(duration(42.0), "42 s");
        assert_eq!(duration(750.0), "12.5 min");
        assert_eq!(duration(3600.0 * 2.0 + 5.0 * 60.0), "2 h 05 min");
    }

    #[test]
    fn the_json_has_the_documented_top_level_fields() {
        let v = serde_json::to_value(inspect(&plan(), None, &Options::default())).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "format", "version", "stage", "history", "counts", "totals", "colors", "extent", "flights",
                "findings"
            ]
        );
        assert_eq!(v["flights"][0]["limit"], "colour");
        assert_eq!(v["colors"][1]["color"], "#0000c8");
    }
}
