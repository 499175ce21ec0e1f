//! `sort-paths`: put the paths in drawing order.
//!
//! Two objectives:
//!
//! - [`Objective::Height`] (the default, the seed system's order): from the anchor (the centre of
//!   the drawing's bottom edge, or `--start`) as the previous point, repeatedly take the candidate
//!   endpoint of least
//!
//!   ```text
//!   rank = distance(previous point, endpoint) + W * (h(start) + h(end))
//!   ```
//!
//!   The first pick too is the least rank, height terms included: painting starts low near the
//!   anchor, not at whatever endpoint lies nearest to it.
//!
//!   where `h` is a point's height above the drawing's bottom (more generally: its distance from
//!   the side or corner named by [`Side`], measured towards the opposite one) and `W` the height
//!   weight. The path is reversed when its last point is the one chosen. Low paths rank first, so
//!   the drone works from the bottom up while keeping travel short; `W = 0` is plain nearest
//!   neighbour. (The seed system wrote this as `distance - y(start) - y(end)` in SVG's y-down
//!   coordinates, where a large `y` is low on the wall; the two forms differ by a constant and
//!   give the same order.) A closed path (`closed: true`) may start at any of its vertices: each
//!   vertex `v` is a candidate of rank `distance(previous, v) + W * 2 h(v)` and the loop is
//!   rotated to start there.
//!
//!   The order is exactly that of the obvious O(n²) scan, ties broken by the path's index in the
//!   input, then its candidate (first point, then last point; a loop's vertices in order). It is
//!   found in near-linear time: the candidates live in a 3-D R-tree at `(x, y, W*(h(start)+h(end)))`,
//!   and a best-first search over its nodes, keyed by the lower bound `distance to the node's box +
//!   its least height term`, visits candidates in order of that bound and stops as soon as no
//!   unvisited node can beat the best rank found. Chosen paths leave the tree.
//!
//! - [`Objective::Travel`]: least pen-up travel, in any direction. The starting order comes from
//!   greedy matching (candidate travel edges between each path end and its 8 nearest ends of other
//!   paths, taken shortest first when both ends are free and no cycle closes; the resulting chains
//!   joined nearest end first): on 100k paths it leaves 4-5% less travel after improvement than
//!   nearest neighbour, in less time, because it leaves fewer long jumps to repair. It is improved
//!   by 2-opt and or-opt (runs of 1 to 3 paths moved elsewhere, possibly reversed), both driven by
//!   the 8-nearest-neighbour lists and don't-look bits, so a pass costs O(n k) gain evaluations; a
//!   reversal takes the shorter side of the cycle and moves that would reverse more than
//!   5000 paths are skipped. At the local optimum, an iterated local search follows: up to 2n
//!   times, two adjacent short runs of paths swap places at a seeded random spot (a local double
//!   bridge, which neither move can undo in one step), the local search repairs around it, and the
//!   result is kept only if shorter (otherwise the logged reversals are undone). Everything stops
//!   when the time box [`Options::improve`] is spent; without it the result is deterministic.
//!   Closed paths are finally rotated to the vertex that minimises the travel to and from them.
//!
//! Paths of one colour stay together (one can holds one colour): the colour groups are painted in
//! the order of [`Options::color_order`], then in order of first appearance; each group is sorted
//! starting from where the previous one ended. Where paths of different colours and layers
//! overlap (what their caps paint, deeper than [`TOUCH`]), the lower layer is painted first: the
//! groups are cut into runs that keep that order (`layer_constraints`, `layered_runs`), and a
//! colour may come back. Regions must have been infilled first (an error
//! otherwise, unless [`Options::allow_regions`]); flights are dropped with a warning, because they
//! name path indices that sorting changes. Reversing a path swaps its lead-in and lead-out and
//! drops its `spray` (which depends on the direction); rotating a loop drops its leads and spray.

use crate::args;
use crate::doc::{Color, Document, Path, Point, bounds_of};
use crate::error::{Error, Result, Warning};
use crate::footprint::Footprint;
use crate::geom::dist;
use crate::plan::Stage;
use crate::report::Report;
use rstar::primitives::GeomWithData;
use rstar::{AABB, RTree, RTreeNode};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};
use std::fmt;
use std::time::{Duration, Instant};

/// What the order optimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Objective {
    /// Short travel while painting from the start side towards the opposite one (bottom to top).
    Height,
    /// Least pen-up travel, in any direction.
    Travel,
}

/// The side or corner the painting starts from; heights are measured from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Side {
    /// From the bottom edge upwards: `h = y - ymin`.
    Bottom,
    /// From the top edge downwards: `h = ymax - y`.
    Top,
    /// From the left edge rightwards: `h = x - xmin`.
    Left,
    /// From the right edge leftwards: `h = xmax - x`.
    Right,
    /// From the lower-left corner towards the upper-right one, along the bounding box's diagonal.
    #[value(alias = "lower-left")]
    BottomLeft,
    /// From the lower-right corner towards the upper-left one.
    #[value(alias = "lower-right")]
    BottomRight,
    /// From the upper-left corner towards the lower-right one.
    #[value(alias = "upper-left")]
    TopLeft,
    /// From the upper-right corner towards the lower-left one.
    #[value(alias = "upper-right")]
    TopRight,
}

/// How to sort: the `sort-paths` options, their flags and defaults (written once, here).
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// What to optimise: `height` (short travel while painting from the --from side onwards) or
    /// `travel` (least pen-up travel: greedy matching, then 2-opt, or-opt and perturbations).
    #[arg(long, value_enum, default_value = "height")]
    pub objective: Objective,
    /// Weight W of the height terms in the rank, dimensionless, >= 0; 0 is plain nearest neighbour.
    #[arg(long, value_name = "W", default_value = "1", value_parser = args::non_negative)]
    pub height_weight: f64,
    /// Where painting starts: bottom, top, left, right (an edge: heights are distances from it), or
    /// bottom-left, bottom-right, top-left, top-right (a corner: heights are measured from it along
    /// the bounding box's diagonal, towards the opposite corner).
    #[arg(long = "from", value_enum, value_name = "SIDE", default_value = "bottom")]
    pub from: Side,
    /// The first point X,Y, metres, wall frame [default: the middle of the --from side of the
    /// drawing's bounding box, or its --from corner].
    #[arg(long, value_name = "X,Y", value_parser = args::Numbers::<2>, allow_hyphen_values = true)]
    pub start: Option<Point>,
    /// Colours in painting order, comma-separated `#rrggbb`; unlisted colours follow in order of
    /// first appearance [default: order of first appearance].
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub color_order: Vec<Color>,
    /// Keep regions that were not infilled instead of refusing the document (they stay unsorted).
    #[arg(long)]
    pub allow_regions: bool,
    /// Time box of the improvement phase of `--objective travel`, seconds.
    #[arg(long = "improve-seconds", value_name = "S", default_value = "2", value_parser = improve_time)]
    pub improve: Duration,
}

/// Parses `--improve-seconds` (see [`args::seconds`]).
fn improve_time(s: &str) -> std::result::Result<Duration, String> {
    args::seconds(s).map(Duration::from_secs_f64)
}

impl Default for Options {
    fn default() -> Self {
        args::defaults()
    }
}

/// The `sort-paths` stage (see [`crate::plan::Stage`]).
pub struct SortPaths;

impl Stage for SortPaths {
    const NAME: &'static str = "sort-paths";
    type Options = Options;
    type Stats = Summary;

    fn check(opts: &Options) -> Result<()> {
        check_options(opts)
    }

    fn run(doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Summary)> {
        run(doc, opts, report)
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} path(s): travel {} m -> {} m, {} reversed, {} loop(s) rotated",
            self.paths,
            crate::show::fixed(self.travel_before, 2),
            crate::show::fixed(self.travel_after, 2),
            self.reversed,
            self.rotated
        )?;
        if self.objective == Objective::Travel {
            write!(
                f,
                ", {} 2-opt + {} or-opt move(s), {} kick(s) kept{}",
                self.two_opt_moves,
                self.or_opt_moves,
                self.kicks_kept,
                if self.converged {
                    ""
                } else {
                    " (stopped by --improve-seconds)"
                }
            )?;
        }
        if self.constraints > 0 {
            write!(
                f,
                ", {} layer constraint(s) kept in {} colour run(s)",
                self.constraints, self.colour_runs
            )?;
        }
        Ok(())
    }
}

/// What sorting did, for the summary line.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Paths sorted.
    pub paths: usize,
    /// The objective used.
    pub objective: Objective,
    /// Pen-up travel of the input order, metres (sum of gaps between consecutive paths).
    pub travel_before: f64,
    /// Pen-up travel of the output order, metres.
    pub travel_after: f64,
    /// Paths drawn in the opposite direction to the input.
    pub reversed: usize,
    /// Closed paths that now start at another vertex.
    pub rotated: usize,
    /// Improving 2-opt moves made ([`Objective::Travel`]).
    pub two_opt_moves: u64,
    /// Improving or-opt moves made ([`Objective::Travel`]).
    pub or_opt_moves: u64,
    /// Perturbations (swaps of two short runs of paths followed by local search) kept because
    /// they shortened the order ([`Objective::Travel`]).
    pub kicks_kept: u64,
    /// False when the time box stopped the improvement before no move improved.
    pub converged: bool,
    /// Pairs of paths of different colours and layers that overlap: the lower is painted first.
    pub constraints: usize,
    /// Colour runs painted (more than the colours when the layer order splits a colour).
    pub colour_runs: usize,
}

/// Pen-up travel of paths in this order: the sum of distances from each path's last point to the
/// next path's first point, metres (0, not -0, for fewer than two paths).
pub fn travel(paths: &[Path]) -> f64 {
    crate::show::plus_zero(paths.windows(2).map(|w| dist(w[0].end(), w[1].start())).sum())
}

/// Sorts the document's paths (see the module docs); warnings go to `report`, whose progress
/// counts placed paths.
pub fn run(doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Summary)> {
    let (doc, warnings, summary) = sort(doc, opts, report)?;
    for w in warnings {
        report.warn(w);
    }
    Ok((doc, summary))
}

fn sort(
    mut doc: Document,
    opts: &Options,
    progress: &mut dyn Report,
) -> Result<(Document, Vec<Warning>, Summary)> {
    check_options(opts)?;
    let mut warnings = Vec::new();
    if !doc.regions.is_empty() && !opts.allow_regions {
        return Err(Error::invalid(
            "regions",
            format!(
                "{} region(s) are not infilled yet: run infill first (or pass --allow-regions to keep them)",
                doc.regions.len()
            ),
        ));
    }
    if !doc.flights.is_empty() {
        warnings.push(Warning::new(
            "flights",
            format!(
                "dropped {} flight(s): they name path indices, which sorting changes; run plan-spray again",
                doc.flights.len()
            ),
        ));
        doc.flights.clear();
    }
    let mut summary = Summary {
        paths: doc.paths.len(),
        objective: opts.objective,
        travel_before: travel(&doc.paths),
        travel_after: 0.0,
        reversed: 0,
        rotated: 0,
        two_opt_moves: 0,
        or_opt_moves: 0,
        kicks_kept: 0,
        converged: true,
        constraints: 0,
        colour_runs: 0,
    };
    let Some(bbox) = bounds_of(doc.paths.iter().flat_map(|p| p.points.iter())) else {
        return Ok((doc, warnings, summary));
    };
    let frame = Frame::new(opts.from, bbox);
    let anchor = opts.start.unwrap_or_else(|| frame.anchor());
    let groups = colour_groups(&doc.paths, &opts.color_order, &mut warnings);
    let colours = groups.len();
    let succ = layer_constraints(&doc.paths);
    summary.constraints = succ.iter().map(Vec::len).sum();
    let groups = layered_runs(&doc.paths, groups, &succ);
    summary.colour_runs = groups.len();
    if groups.len() > colours {
        warnings.push(Warning::new(
            "layers",
            format!(
                "{colours} colour(s) are painted in {} runs: where shapes of different colours overlap, the lower is painted first ({} overlapping pair(s))",
                groups.len(),
                summary.constraints
            ),
        ));
    }

    progress.start("sorting", doc.paths.len() as u64);
    // The improvement budget, shared by the groups in proportion to their sizes.
    let mut budget = opts.improve;
    let mut remaining = doc.paths.len();
    let mut order: Vec<Choice> = Vec::with_capacity(doc.paths.len());
    let mut prev = anchor;
    for (gi, group) in groups.iter().enumerate() {
        let chosen = match opts.objective {
            Objective::Height => greedy(
                &doc.paths,
                group,
                &frame,
                opts.height_weight,
                prev,
                &mut *progress,
            ),
            Objective::Travel => {
                // The first group's start is free unless --start fixes it.
                let fixed_start = (gi > 0 || opts.start.is_some()).then_some(prev);
                let mut chosen = greedy_matching(&doc.paths, group, prev);
                rotate_loops(&doc.paths, &mut chosen, fixed_start);
                progress.advance(group.len() as u64);
                let now = Instant::now();
                if chosen.len() > 1 {
                    let share = budget.mul_f64(group.len() as f64 / remaining.max(1) as f64);
                    // A time box of a year is as good as none, and cannot overflow the clock.
                    let deadline = now + share.min(Duration::from_secs(365 * 86_400));
                    // The time box as a bar of its milliseconds, then back to the sorting bar.
                    let done = (doc.paths.len() - remaining + group.len()) as u64;
                    progress.start(
                        "improving the order (ms of --improve-seconds)",
                        share.as_millis() as u64,
                    );
                    let stats = improve(
                        &doc.paths,
                        &mut chosen,
                        fixed_start,
                        prev,
                        (now, deadline),
                        &mut *progress,
                    );
                    progress.start("sorting", doc.paths.len() as u64);
                    progress.advance(done);
                    summary.two_opt_moves += stats.two_opt;
                    summary.or_opt_moves += stats.or_opt;
                    summary.kicks_kept += stats.kicks;
                    summary.converged &= stats.converged;
                    rotate_loops(&doc.paths, &mut chosen, fixed_start);
                }
                budget = budget.saturating_sub(now.elapsed());
                chosen
            }
        };
        remaining -= group.len();
        if let Some(last) = chosen.last() {
            prev = last.end(&doc.paths);
        }
        order.extend(chosen);
    }

    let mut slots: Vec<Option<Path>> = std::mem::take(&mut doc.paths).into_iter().map(Some).collect();
    let mut dropped_leads = 0;
    for c in &order {
        let mut p = slots[c.path].take().expect("every path is chosen exactly once");
        if p.closed && c.vertex != 0 {
            let had = p.lead_in.is_some() || p.lead_out.is_some() || p.spray.is_some();
            rotate(&mut p, c.vertex);
            summary.rotated += 1;
            dropped_leads += usize::from(had);
        }
        if c.reverse {
            p.reverse();
            summary.reversed += 1;
        }
        doc.paths.push(p);
    }
    if dropped_leads > 0 {
        warnings.push(Warning::new(
            "",
            format!(
                "{dropped_leads} rotated closed path(s) lost their lead-in/lead-out/spray: run extend-paths and plan-spray after sorting"
            ),
        ));
    }
    summary.travel_after = travel(&doc.paths);
    progress.finish();
    Ok((doc, warnings, summary))
}

fn check_options(opts: &Options) -> Result<()> {
    if !(opts.height_weight.is_finite() && opts.height_weight >= 0.0) {
        return Err(Error::Usage(format!(
            "--height-weight must be a finite number >= 0, found {}",
            opts.height_weight
        )));
    }
    if let Some(s) = opts.start
        && !(s[0].is_finite() && s[1].is_finite())
    {
        return Err(Error::Usage(
            "--start must be two finite numbers X,Y (metres)".into(),
        ));
    }
    if opts.improve > Duration::from_secs(10_000_000) {
        return Err(Error::Usage(format!(
            "--improve-seconds must be at most 10^7 seconds, found {}",
            opts.improve.as_secs_f64()
        )));
    }
    Ok(())
}

/// Rotates a closed path so that it starts (and ends) at vertex `k`; drops leads and spray.
fn rotate(p: &mut Path, k: usize) {
    let m = p.points.len();
    let mut pts = Vec::with_capacity(m);
    pts.extend_from_slice(&p.points[k..m - 1]);
    pts.extend_from_slice(&p.points[..=k]);
    p.points = pts;
    p.lead_in = None;
    p.lead_out = None;
    p.spray = None;
}

/// Paths grouped by colour, each group in input order, groups in painting order.
fn colour_groups(paths: &[Path], order: &[Color], warnings: &mut Vec<Warning>) -> Vec<Vec<usize>> {
    let mut colours: Vec<Color> = Vec::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        match colours.iter().position(|c| *c == p.color) {
            Some(g) => groups[g].push(i),
            None => {
                colours.push(p.color);
                groups.push(vec![i]);
            }
        }
    }
    if order.is_empty() {
        return groups;
    }
    let mut out = Vec::with_capacity(groups.len());
    let mut taken = vec![false; groups.len()];
    for c in order {
        match colours.iter().position(|x| x == c) {
            Some(g) if !taken[g] => {
                taken[g] = true;
                out.push(std::mem::take(&mut groups[g]));
            }
            Some(_) => {}
            None => warnings.push(Warning::new("--color-order", format!("no path has colour {c}"))),
        }
    }
    for (g, group) in groups.into_iter().enumerate() {
        if !taken[g] {
            warnings.push(Warning::new(
                "--color-order",
                format!(
                    "colour {} is not listed: painted after the listed ones",
                    colours[g]
                ),
            ));
            out.push(group);
        }
    }
    out
}

/// Overlap of at most this depth (metres) does not count: bands that merely touch need no order.
/// The depth is the least distance one band must move to stop overlapping, so two bands whose
/// edges meet (neighbouring pieces' fill lines ending on their shared edge, coordinates rounded to
/// 0.1 mm) stay well under it.
const TOUCH: f64 = 1e-3;

/// What one segment of a path paints, as the cap paints it ([`Footprint::of_path`]): a convex
/// `core` grown by `radius`. The thin cap's disc makes the segment grown by half its width (a
/// band with round ends); the wide cap's vertical fan makes the hull of its bar at the two ends
/// (straight ends, half the fan's thickness past the end points), radius 0.
struct Painted {
    core: Vec<Point>,
    radius: f64,
}

impl Painted {
    fn of(fp: &Footprint, a: Point, b: Point) -> Painted {
        match crate::footprint::sweep_between(a, fp, b, fp) {
            Some(core) => Painted { core, radius: 0.0 },
            None => Painted {
                core: vec![a, b],
                radius: fp.reach(),
            },
        }
    }

    /// How deep the two painted areas overlap: the least distance one must move for them to
    /// stop overlapping (the penetration depth), 0 or less when they are apart. Exact for these
    /// shapes: it is the sum of the radii less the signed distance from the origin to the
    /// difference of the two cores (a convex polygon, negative inside).
    fn depth(&self, other: &Painted) -> f64 {
        let mut diff: Vec<Point> = self
            .core
            .iter()
            .flat_map(|p| other.core.iter().map(move |q| [p[0] - q[0], p[1] - q[1]]))
            .collect();
        let hull = crate::footprint::convex_hull(&mut diff);
        self.radius + other.radius - signed_distance(&hull, [0.0, 0.0])
    }
}

/// Distance from `p` to segment `s-e`.
fn point_segment_distance(p: Point, s: Point, e: Point) -> f64 {
    let v = [e[0] - s[0], e[1] - s[1]];
    let l2 = v[0] * v[0] + v[1] * v[1];
    let t = if l2 > 0.0 {
        (((p[0] - s[0]) * v[0] + (p[1] - s[1]) * v[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, [s[0] + v[0] * t, s[1] + v[1] * t])
}

/// Signed distance from `p` to the boundary of the convex polygon `hull` (counter-clockwise; one
/// or two points are a point or a segment): negative inside.
fn signed_distance(hull: &[Point], p: Point) -> f64 {
    let n = hull.len();
    match n {
        0 => f64::INFINITY,
        1 => dist(hull[0], p),
        _ => {
            let mut d = f64::INFINITY;
            let mut inside = n >= 3;
            for k in 0..n {
                let (s, e) = (hull[k], hull[(k + 1) % n]);
                d = d.min(point_segment_distance(p, s, e));
                if (e[0] - s[0]) * (p[1] - s[1]) - (e[1] - s[1]) * (p[0] - s[0]) < 0.0 {
                    inside = false;
                }
            }
            if inside { -d } else { d }
        }
    }
}

/// The layer order between paths: for each path, the paths that must come after it. Two paths
/// are ordered when both have a `layer`, their colours and layers differ, and what their caps
/// paint overlaps deeper than [`TOUCH`] (see [`Painted`]: the thin cap's round-ended band, the
/// wide cap's straight-ended one): the lower layer first. An R-tree of the segments keeps this
/// near-linear.
fn layer_constraints(paths: &[Path]) -> Vec<Vec<u32>> {
    use rstar::primitives::Rectangle;
    let layers: Vec<Option<u32>> = paths.iter().map(|p| p.layer).collect();
    let mut succ: Vec<Vec<u32>> = vec![Vec::new(); paths.len()];
    let distinct = {
        let mut v: Vec<(Color, u32)> = paths
            .iter()
            .zip(&layers)
            .filter_map(|(p, l)| l.map(|l| (p.color, l)))
            .collect();
        v.sort_unstable();
        v.dedup_by_key(|x| x.0);
        v.len()
    };
    if distinct < 2 {
        return succ;
    }
    let footprints: Vec<Footprint> = paths.iter().map(Footprint::of_path).collect();
    let mut items = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        if layers[i].is_none() {
            continue;
        }
        let r = footprints[i].reach();
        for (k, w) in p.points.windows(2).enumerate() {
            let lo = [w[0][0].min(w[1][0]) - r, w[0][1].min(w[1][1]) - r];
            let hi = [w[0][0].max(w[1][0]) + r, w[0][1].max(w[1][1]) + r];
            items.push(GeomWithData::new(
                Rectangle::from_corners(lo, hi),
                (i as u32, k as u32),
            ));
        }
    }
    let tree = RTree::bulk_load(items);
    let mut seen = std::collections::HashSet::new();
    let painted = |i: u32, k: u32| {
        let p = &paths[i as usize].points;
        Painted::of(&footprints[i as usize], p[k as usize], p[k as usize + 1])
    };
    for item in tree.iter() {
        let (i, k) = item.data;
        let (pi, li) = (
            &paths[i as usize],
            layers[i as usize].expect("indexed paths have a layer"),
        );
        let env = rstar::RTreeObject::envelope(item.geom());
        let mut mine = None;
        for other in tree.locate_in_envelope_intersecting(&env) {
            let (j, m) = other.data;
            if j <= i || seen.contains(&(i, j)) {
                continue;
            }
            let (pj, lj) = (
                &paths[j as usize],
                layers[j as usize].expect("indexed paths have a layer"),
            );
            if pi.color == pj.color || li == lj {
                continue;
            }
            let a = mine.get_or_insert_with(|| painted(i, k));
            if a.depth(&painted(j, m)) > TOUCH {
                seen.insert((i, j));
                if li < lj {
                    succ[i as usize].push(j);
                } else {
                    succ[j as usize].push(i);
                }
            }
        }
    }
    succ
}

/// Splits the colour groups (in painting preference order) into runs that keep the layer order:
/// repeatedly, a colour's paths whose lower neighbours are all painted form the next run. The
/// colour chosen is the first (in preference order) whose remaining paths are all ready, so that
/// it is finished in one run; when none is, the one with the most ready paths. Without
/// constraints this is the colour groups unchanged.
fn layered_runs(paths: &[Path], groups: Vec<Vec<usize>>, succ: &[Vec<u32>]) -> Vec<Vec<usize>> {
    if succ.iter().all(Vec::is_empty) {
        return groups;
    }
    let mut rank = vec![0usize; paths.len()];
    for (g, group) in groups.iter().enumerate() {
        for &i in group {
            rank[i] = g;
        }
    }
    let mut preds = vec![0u32; paths.len()];
    for s in succ {
        for &j in s {
            preds[j as usize] += 1;
        }
    }
    let mut ready: Vec<Vec<usize>> = groups
        .iter()
        .map(|g| g.iter().copied().filter(|&i| preds[i] == 0).collect())
        .collect();
    let mut left: Vec<usize> = groups.iter().map(Vec::len).collect();
    let mut runs = Vec::new();
    while left.iter().any(|&n| n > 0) {
        let g = (0..groups.len())
            .find(|&g| left[g] > 0 && ready[g].len() == left[g])
            .or_else(|| {
                (0..groups.len())
                    .filter(|&g| !ready[g].is_empty())
                    .max_by_key(|&g| (ready[g].len(), std::cmp::Reverse(g)))
            })
            .expect("layers only grow along constraints, so some path is always ready");
        let mut run = std::mem::take(&mut ready[g]);
        run.sort_unstable();
        left[g] -= run.len();
        for &i in &run {
            for &j in &succ[i] {
                preds[j as usize] -= 1;
                if preds[j as usize] == 0 {
                    ready[rank[j as usize]].push(j as usize);
                }
            }
        }
        runs.push(run);
    }
    runs
}

/// The start side or corner and the height function it implies.
#[derive(Debug, Clone, Copy)]
struct Frame {
    side: Side,
    bbox: [f64; 4],
    corner: Point,
    dir: [f64; 2],
}

impl Frame {
    fn new(side: Side, b: [f64; 4]) -> Frame {
        let (corner, opposite) = match side {
            Side::BottomLeft => ([b[0], b[1]], [b[2], b[3]]),
            Side::BottomRight => ([b[2], b[1]], [b[0], b[3]]),
            Side::TopLeft => ([b[0], b[3]], [b[2], b[1]]),
            Side::TopRight => ([b[2], b[3]], [b[0], b[1]]),
            _ => ([0.0, 0.0], [0.0, 0.0]),
        };
        let dir = match crate::geom::direction(corner, opposite) {
            Some(d) => d,
            // A degenerate box: go diagonally at 45 degrees.
            None => {
                let s = std::f64::consts::FRAC_1_SQRT_2;
                match side {
                    Side::BottomLeft => [s, s],
                    Side::BottomRight => [-s, s],
                    Side::TopLeft => [s, -s],
                    _ => [-s, -s],
                }
            }
        };
        Frame {
            side,
            bbox: b,
            corner,
            dir,
        }
    }

    /// Distance of `p` from the start side (or corner) towards the opposite one, metres.
    fn height(&self, p: Point) -> f64 {
        let b = self.bbox;
        match self.side {
            Side::Bottom => p[1] - b[1],
            Side::Top => b[3] - p[1],
            Side::Left => p[0] - b[0],
            Side::Right => b[2] - p[0],
            _ => (p[0] - self.corner[0]) * self.dir[0] + (p[1] - self.corner[1]) * self.dir[1],
        }
    }

    /// The default first point: the middle of the start side, or the start corner.
    fn anchor(&self) -> Point {
        let b = self.bbox;
        let (cx, cy) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
        match self.side {
            Side::Bottom => [cx, b[1]],
            Side::Top => [cx, b[3]],
            Side::Left => [b[0], cy],
            Side::Right => [b[2], cy],
            _ => self.corner,
        }
    }
}

/// One placed path: which, from which vertex, in which direction.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Choice {
    path: usize,
    /// For a closed path, the vertex it starts at; 0 for an open one.
    vertex: usize,
    reverse: bool,
}

impl Choice {
    /// The first point painted.
    fn start(&self, paths: &[Path]) -> Point {
        let p = &paths[self.path];
        if p.closed {
            p.points[self.vertex]
        } else if self.reverse {
            p.end()
        } else {
            p.start()
        }
    }

    /// The last point painted.
    fn end(&self, paths: &[Path]) -> Point {
        let p = &paths[self.path];
        if p.closed {
            p.points[self.vertex]
        } else if self.reverse {
            p.start()
        } else {
            p.end()
        }
    }
}

/// A place a path may start from.
#[derive(Debug, Clone, Copy)]
struct Cand {
    choice: Choice,
    at: Point,
    /// `W * (h(start) + h(end))` of the path started here.
    z: f64,
}

type Item = GeomWithData<[f64; 3], u32>;

/// The candidates of the paths of one group: open paths have two (first point, then last point),
/// closed ones one per distinct vertex, in vertex order. Returns them and each path's range.
fn candidates(paths: &[Path], group: &[usize], frame: &Frame, w: f64) -> (Vec<Cand>, Vec<[u32; 2]>) {
    let mut cands = Vec::with_capacity(group.len() * 2);
    let mut ranges = Vec::with_capacity(group.len());
    for &i in group {
        let p = &paths[i];
        let first = cands.len() as u32;
        if p.closed {
            for k in 0..(p.points.len() - 1).max(1) {
                let h = frame.height(p.points[k]);
                cands.push(Cand {
                    choice: Choice {
                        path: i,
                        vertex: k,
                        reverse: false,
                    },
                    at: p.points[k],
                    z: w * (h + h),
                });
            }
        } else {
            let z = w * (frame.height(p.start()) + frame.height(p.end()));
            for reverse in [false, true] {
                let choice = Choice {
                    path: i,
                    vertex: 0,
                    reverse,
                };
                cands.push(Cand {
                    choice,
                    at: choice.start(paths),
                    z,
                });
            }
        }
        ranges.push([first, cands.len() as u32]);
    }
    (cands, ranges)
}

/// The exact greedy order of one group, starting from `prev`; the first pick too is by rank
/// (distance plus height terms), so painting starts low.
fn greedy(
    paths: &[Path],
    group: &[usize],
    frame: &Frame,
    w: f64,
    mut prev: Point,
    progress: &mut dyn Report,
) -> Vec<Choice> {
    let (cands, ranges) = candidates(paths, group, frame, w);
    let items: Vec<Item> = cands
        .iter()
        .enumerate()
        .map(|(k, c)| GeomWithData::new([c.at[0], c.at[1], c.z], k as u32))
        .collect();
    let mut tree = RTree::bulk_load(items);
    // The group's position of each candidate's path, to find its range.
    let mut slot_of = vec![0u32; cands.len()];
    for (slot, r) in ranges.iter().enumerate() {
        for k in r[0]..r[1] {
            slot_of[k as usize] = slot as u32;
        }
    }
    let mut out = Vec::with_capacity(group.len());
    let use_z = true;
    while let Some(k) = best_candidate(&tree, &cands, prev, use_z) {
        let c = cands[k as usize];
        out.push(c.choice);
        prev = c.choice.end(paths);
        let r = ranges[slot_of[k as usize] as usize];
        for j in r[0]..r[1] {
            let cj = &cands[j as usize];
            let removed = tree.remove(&GeomWithData::new([cj.at[0], cj.at[1], cj.z], j));
            debug_assert!(removed.is_some(), "every candidate is in the tree once");
        }
        if out.len().is_multiple_of(1024) {
            progress.advance(1024);
        }
    }
    progress.advance((out.len() % 1024) as u64);
    out
}

/// An entry of the best-first search: a node of the tree and a lower bound of its ranks.
struct Entry<'a> {
    key: f64,
    node: &'a RTreeNode<Item>,
}

impl PartialEq for Entry<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.key.total_cmp(&other.key) == Ordering::Equal
    }
}
impl Eq for Entry<'_> {}
impl PartialOrd for Entry<'_> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry<'_> {
    /// Reversed, so that the max-heap pops the least key first.
    fn cmp(&self, other: &Self) -> Ordering {
        other.key.total_cmp(&self.key)
    }
}

/// Rank of a candidate from `prev`: distance plus (when `use_z`) its height term.
fn rank(prev: Point, c: &Cand, use_z: bool) -> f64 {
    let d = dist(prev, c.at);
    if use_z { d + c.z } else { d }
}

/// Lower bound of the ranks in a box: distance from `prev` to its footprint plus its least height term.
fn bound(prev: Point, env: &AABB<[f64; 3]>, use_z: bool) -> f64 {
    let (lo, hi) = (env.lower(), env.upper());
    let dx = (lo[0] - prev[0]).max(prev[0] - hi[0]).max(0.0);
    let dy = (lo[1] - prev[1]).max(prev[1] - hi[1]).max(0.0);
    let d = dx.hypot(dy);
    if use_z { d + lo[2] } else { d }
}

/// The candidate of least `(rank, index)`, by best-first search over the tree.
fn best_candidate(tree: &RTree<Item>, cands: &[Cand], prev: Point, use_z: bool) -> Option<u32> {
    let key_of = |node: &RTreeNode<Item>| match node {
        RTreeNode::Leaf(t) => rank(prev, &cands[t.data as usize], use_z),
        RTreeNode::Parent(p) => bound(prev, &p.envelope(), use_z),
    };
    let mut heap: BinaryHeap<Entry> = tree
        .root()
        .children()
        .iter()
        .map(|node| Entry {
            key: key_of(node),
            node,
        })
        .collect();
    let mut best: Option<(f64, u32)> = None;
    while let Some(Entry { key, node }) = heap.pop() {
        if let Some((b, _)) = best
            && key > b + 1e-9 * (1.0 + b.abs())
        {
            break;
        }
        match node {
            RTreeNode::Leaf(t) => {
                let better = match best {
                    None => true,
                    Some((b, k)) => key < b || (key == b && t.data < k),
                };
                if better {
                    best = Some((key, t.data));
                }
            }
            RTreeNode::Parent(p) => heap.extend(p.children().iter().map(|node| Entry {
                key: key_of(node),
                node,
            })),
        }
    }
    best.map(|(_, k)| k)
}

/// Counters of the improvement phase.
struct Stats {
    two_opt: u64,
    or_opt: u64,
    /// Kicks of the perturbation phase that were kept.
    kicks: u64,
    converged: bool,
}

/// Gains below this (metres) are not worth a move; it also stops cycling on rounding noise.
const EPS: f64 = 1e-9;
/// Length of the neighbour lists.
const NEIGHBOURS: usize = 8;
/// Longest reversal (in paths) a move may make. A reversal costs its length, and on 100k paths
/// unbounded ones made convergence 3x slower for a few percent of travel; below 10k paths this
/// bounds nothing (a reversal never exceeds half the order).
const MAX_REVERSAL: usize = 5_000;

/// The order as a cycle of nodes: the group's paths plus a fixed node `F` whose one end is the
/// point the group starts from and whose other end is free (at zero distance from everything), so
/// that the cycle stands for an open sequence starting at that point. Each node has two ends
/// (`2 * node` is the path's start as chosen by the greedy pass, `2 * node + 1` its end); `rev`
/// says whether the node is traversed end-first in the cycle's current direction.
struct Tour {
    tour: Vec<u32>,
    pos: Vec<u32>,
    rev: Vec<bool>,
    ends: Vec<Option<Point>>,
    /// When `Some`, every reversal done (exact positions), so that it can be undone.
    log: Option<Vec<(u32, u32)>>,
    /// Moves that would reverse more nodes than this are not made (they cost O(length)).
    max_reversal: usize,
}

impl Tour {
    fn len(&self) -> usize {
        self.tour.len()
    }

    fn d(&self, a: u32, b: u32) -> f64 {
        match (self.ends[a as usize], self.ends[b as usize]) {
            (Some(p), Some(q)) => dist(p, q),
            _ => 0.0,
        }
    }

    /// The end of `node` met last when walking the cycle forwards.
    fn right(&self, node: u32) -> u32 {
        2 * node + u32::from(!self.rev[node as usize])
    }

    /// The end of `node` met first when walking the cycle forwards.
    fn left(&self, node: u32) -> u32 {
        2 * node + u32::from(self.rev[node as usize])
    }

    /// How many nodes a reversal from node `a` forwards to node `b` touches (the shorter side).
    fn span(&self, a: u32, b: u32) -> usize {
        let n = self.len();
        let len = (self.pos[b as usize] as usize + n - self.pos[a as usize] as usize) % n + 1;
        len.min(n - len)
    }

    fn is_right(&self, e: u32) -> bool {
        e == self.right(e / 2)
    }

    /// The end joined to `e` by a travel edge.
    fn partner(&self, e: u32) -> u32 {
        let n = self.len();
        let p = self.pos[(e / 2) as usize] as usize;
        if self.is_right(e) {
            self.left(self.tour[(p + 1) % n])
        } else {
            self.right(self.tour[(p + n - 1) % n])
        }
    }

    /// Reverses the nodes at positions `i..=j` (forwards, cyclically), or equivalently the other
    /// side of the cycle when it is shorter.
    fn reverse(&mut self, mut i: usize, mut j: usize) {
        let n = self.len();
        let len = (j + n - i) % n + 1;
        if 2 * len > n {
            (i, j) = ((j + 1) % n, (i + n - 1) % n);
        }
        self.reverse_exact(i, j);
        if let Some(log) = &mut self.log {
            log.push((i as u32, j as u32));
        }
    }

    /// Reverses exactly the nodes at positions `i..=j` (forwards, cyclically).
    fn reverse_exact(&mut self, i: usize, j: usize) {
        let n = self.len();
        let len = (j + n - i) % n + 1;
        for s in 0..len / 2 {
            let (a, b) = ((i + s) % n, (j + n - s) % n);
            self.tour.swap(a, b);
            self.pos[self.tour[a] as usize] = a as u32;
            self.pos[self.tour[b] as usize] = b as u32;
        }
        for s in 0..len {
            let node = self.tour[(i + s) % n] as usize;
            self.rev[node] = !self.rev[node];
        }
    }

    /// Undoes the logged reversals, newest first, and clears the log.
    fn undo(&mut self) {
        let log = self.log.take().unwrap_or_default();
        for &(i, j) in log.iter().rev() {
            self.reverse_exact(i as usize, j as usize);
        }
        self.log = Some(Vec::new());
    }

    /// Replaces travel edges `{a, b}` and `{c, d}` by `{a, c}` and `{b, d}`; valid when `a` and `c`
    /// are on the same side of their edges.
    fn exchange(&mut self, a: u32, b: u32, c: u32, d: u32) {
        debug_assert_eq!(self.partner(a), b);
        debug_assert_eq!(self.partner(c), d);
        debug_assert_eq!(self.is_right(a), self.is_right(c));
        if self.is_right(a) {
            self.reverse(
                self.pos[(b / 2) as usize] as usize,
                self.pos[(c / 2) as usize] as usize,
            );
        } else {
            self.reverse(
                self.pos[(a / 2) as usize] as usize,
                self.pos[(d / 2) as usize] as usize,
            );
        }
    }
}

/// The `NEIGHBOURS` nearest ends of other paths for every end; ends `2k` and `2k + 1` belong to
/// the same path.
fn neighbour_lists(ends: &[Point]) -> Vec<Vec<u32>> {
    let tree = RTree::bulk_load(
        ends.iter()
            .enumerate()
            .map(|(e, p)| GeomWithData::new(*p, e as u32))
            .collect::<Vec<_>>(),
    );
    ends.iter()
        .enumerate()
        .map(|(e, p)| {
            tree.nearest_neighbor_iter(p)
                .map(|x| x.data)
                .filter(|&x| x / 2 != e as u32 / 2)
                .take(NEIGHBOURS)
                .collect()
        })
        .collect()
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let up = parent[parent[x as usize] as usize];
        parent[x as usize] = up;
        x = up;
    }
    x
}

/// The starting order of the travel objective, by greedy matching: the candidate travel edges
/// (each path end to its nearest ends of other paths) are taken shortest first when both ends are
/// still free and the edge closes no cycle, which chains the paths into fragments; the fragments
/// are then joined nearest end first, starting from `start`. This leaves far fewer long jumps than
/// nearest neighbour, so the 2-opt that follows needs fewer and shorter reversals. Loops start at
/// their first vertex here (they are rotated afterwards).
fn greedy_matching(paths: &[Path], group: &[usize], start: Point) -> Vec<Choice> {
    let base: Vec<Choice> = group
        .iter()
        .map(|&path| Choice {
            path,
            vertex: 0,
            reverse: false,
        })
        .collect();
    let ends: Vec<Point> = base.iter().flat_map(|c| [c.start(paths), c.end(paths)]).collect();
    let neigh = neighbour_lists(&ends);
    let mut edges: Vec<(f64, u32, u32)> = Vec::with_capacity(ends.len() * NEIGHBOURS);
    for (e, list) in neigh.iter().enumerate() {
        for &f in list {
            let (a, b) = if (e as u32) < f {
                (e as u32, f)
            } else {
                (f, e as u32)
            };
            edges.push((dist(ends[a as usize], ends[b as usize]), a, b));
        }
    }
    edges.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    edges.dedup_by(|x, y| x.1 == y.1 && x.2 == y.2);
    const FREE: u32 = u32::MAX;
    let mut link = vec![FREE; ends.len()];
    let mut parent: Vec<u32> = (0..base.len() as u32).collect();
    for &(_, a, b) in &edges {
        if link[a as usize] != FREE || link[b as usize] != FREE {
            continue;
        }
        let (ra, rb) = (find(&mut parent, a / 2), find(&mut parent, b / 2));
        if ra != rb {
            parent[ra as usize] = rb;
            link[a as usize] = b;
            link[b as usize] = a;
        }
    }
    let mut tree = RTree::bulk_load(
        (0..ends.len() as u32)
            .filter(|&e| link[e as usize] == FREE)
            .map(|e| GeomWithData::new(ends[e as usize], e))
            .collect::<Vec<_>>(),
    );
    let mut out = Vec::with_capacity(base.len());
    let mut prev = start;
    while let Some(first) = tree.nearest_neighbor(&prev).copied() {
        tree.remove(&first);
        let mut cur = first.data;
        loop {
            let node = (cur / 2) as usize;
            out.push(Choice {
                reverse: cur % 2 == 1,
                ..base[node]
            });
            let other = cur ^ 1;
            if link[other as usize] == FREE {
                tree.remove(&GeomWithData::new(ends[other as usize], other));
                prev = ends[other as usize];
                break;
            }
            cur = link[other as usize];
        }
    }
    out
}

/// Improves the greedy order of one group by 2-opt and or-opt until no move helps or `deadline`,
/// its progress the milliseconds since `began` (the time box's own start: the unit comes back
/// whole when the box ends it).
///
/// With `from`, the order starts there (the travel to the first path counts); without, it may start
/// anywhere, and it is read in the direction that starts nearer `anchor`.
fn improve(
    paths: &[Path],
    chosen: &mut [Choice],
    from: Option<Point>,
    anchor: Point,
    (began, deadline): (Instant, Instant),
    progress: &mut dyn Report,
) -> Stats {
    let m = chosen.len();
    let fixed = m as u32;
    let mut ends = Vec::with_capacity(2 * m + 2);
    for c in chosen.iter() {
        ends.push(Some(c.start(paths)));
        ends.push(Some(c.end(paths)));
    }
    ends.push(None);
    ends.push(from);
    let mut t = Tour {
        tour: std::iter::once(fixed).chain(0..fixed).collect(),
        pos: (1..=fixed).chain(std::iter::once(0)).collect(),
        rev: vec![false; m + 1],
        ends,
        log: None,
        max_reversal: MAX_REVERSAL,
    };
    let path_ends: Vec<Point> = t.ends[..2 * m]
        .iter()
        .map(|e| e.expect("path ends are points"))
        .collect();
    let neigh = neighbour_lists(&path_ends);

    let mut stats = Stats {
        two_opt: 0,
        or_opt: 0,
        kicks: 0,
        converged: true,
    };
    let mut ls = Search {
        queue: (0..fixed).collect(),
        queued: vec![true; m + 1],
        steps: 0,
        deadline,
        progress,
        began,
        ticked: began,
        reported: 0,
    };
    ls.queued[m] = false;
    if ls.run(&mut t, &neigh, &mut stats).is_none() {
        stats.converged = false;
    } else {
        perturb(&mut t, &neigh, &mut ls, &mut stats);
    }
    // The time since the last tick, so the unit ends at the time spent.
    ls.tick(Instant::now());
    // Read the cycle from the fixed node, leaving through its real end.
    let n = t.len();
    let pf = t.pos[m] as usize;
    let forward = !t.rev[m];
    let old = chosen.to_vec();
    for (s, slot) in chosen.iter_mut().enumerate() {
        let p = if forward {
            (pf + 1 + s) % n
        } else {
            (pf + n - 1 - s) % n
        };
        let node = t.tour[p] as usize;
        let flipped = t.rev[node] == forward;
        let mut c = old[node];
        if flipped {
            c.reverse = !c.reverse;
        }
        *slot = c;
    }
    if from.is_none() {
        let first = chosen[0].start(paths);
        let last = chosen[m - 1].end(paths);
        if dist(anchor, last) < dist(anchor, first) {
            chosen.reverse();
            for c in chosen.iter_mut() {
                c.reverse = !c.reverse;
            }
        }
    }
    stats
}

/// The local search's work list: nodes whose neighbourhood may hold an improving move (the
/// nodes not queued have their "don't look" bit set).
struct Search<'a> {
    queue: VecDeque<u32>,
    queued: Vec<bool>,
    steps: u64,
    deadline: Instant,
    /// Advanced by the milliseconds spent since `began`, every [`TICK`] or so.
    progress: &'a mut dyn Report,
    began: Instant,
    ticked: Instant,
    /// Milliseconds reported so far.
    reported: u64,
}

/// How often the improvement phase reports its progress.
const TICK: Duration = Duration::from_millis(50);

impl Search<'_> {
    fn push(&mut self, node: u32) {
        let n = node as usize;
        // The last node is the fixed start: never a move's origin.
        if n + 1 < self.queued.len() && !self.queued[n] {
            self.queued[n] = true;
            self.queue.push_back(node);
        }
    }

    fn out_of_time(&mut self) -> bool {
        self.steps += 1;
        if !self.steps.is_multiple_of(64) {
            return false;
        }
        let now = Instant::now();
        if now.duration_since(self.ticked) >= TICK {
            self.tick(now);
        }
        now >= self.deadline
    }

    /// Reports the milliseconds spent since the last report (whole ones, none lost to rounding).
    fn tick(&mut self, now: Instant) {
        let total = now.duration_since(self.began).as_millis() as u64;
        self.progress.advance(total.saturating_sub(self.reported));
        self.reported = self.reported.max(total);
        self.ticked = now;
    }

    /// Applies improving 2-opt and or-opt moves until none is left; returns their total gain,
    /// metres, or `None` when the deadline came first.
    fn run(&mut self, t: &mut Tour, neigh: &[Vec<u32>], stats: &mut Stats) -> Option<f64> {
        let mut total = 0.0;
        while let Some(node) = self.queue.pop_front() {
            self.queued[node as usize] = false;
            if self.out_of_time() {
                return None;
            }
            let left = t.left(node);
            let mut touched = two_opt(t, neigh, left);
            if touched.is_none() {
                let right = t.right(node);
                touched = two_opt(t, neigh, right);
            }
            if touched.is_some() {
                stats.two_opt += 1;
            } else {
                touched = or_opt(t, neigh, node);
                stats.or_opt += u64::from(touched.is_some());
            }
            if let Some((ends, gain)) = touched {
                total += gain;
                self.push(node);
                for e in ends {
                    self.push(e / 2);
                }
            }
        }
        Some(total)
    }
}

/// Kicks per path of the perturbation phase.
const KICKS_PER_PATH: usize = 2;
/// Largest span, in nodes, of a kick.
const KICK_SPAN: usize = 30;

/// Iterated local search: after the local optimum, up to `KICKS_PER_PATH * n` times swap two
/// adjacent short runs of paths at a random place (a local double bridge, which 2-opt and
/// or-opt cannot undo in one move), re-run the local search around it, and keep the result only
/// if the whole is shorter; otherwise undo. Seeded, so deterministic up to the deadline.
fn perturb(t: &mut Tour, neigh: &[Vec<u32>], ls: &mut Search<'_>, stats: &mut Stats) {
    let n = t.len();
    let span = KICK_SPAN.min(n / 4);
    if span < 4 {
        return;
    }
    let mut rng = 0x5eed_u64 ^ n as u64;
    let mut next = move || {
        rng = rng.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    t.log = Some(Vec::new());
    for _ in 0..KICKS_PER_PATH * (n - 1) {
        if Instant::now() >= ls.deadline {
            stats.converged = false;
            break;
        }
        let p0 = (next() % n as u64) as usize;
        let b = 1 + (next() % (span as u64 / 2)) as usize;
        let c = 1 + (next() % (span as u64 / 2)) as usize;
        let at = |k: usize| t.tour[(p0 + k) % n];
        let (x, b0, b1, c0, c1, d0) = (at(0), at(1), at(b), at(b + 1), at(b + c), at(b + c + 1));
        let (e0, bl, br, cl, cr, dl) = (
            t.right(x),
            t.left(b0),
            t.right(b1),
            t.left(c0),
            t.right(c1),
            t.left(d0),
        );
        let before = t.d(e0, bl) + t.d(br, cl) + t.d(cr, dl);
        let after = t.d(e0, cl) + t.d(cr, bl) + t.d(br, dl);
        // Swap the runs B = p0+1..=p0+b and C = after it, keeping their directions.
        t.reverse(p0 + 1, (p0 + b + c) % n);
        t.reverse(p0 + 1, (p0 + c) % n);
        t.reverse((p0 + c + 1) % n, (p0 + b + c) % n);
        for node in [x, b0, b1, c0, c1, d0] {
            ls.push(node);
        }
        let mut probe = Stats {
            two_opt: 0,
            or_opt: 0,
            kicks: 0,
            converged: true,
        };
        let gain = ls.run(t, neigh, &mut probe);
        match gain {
            Some(g) if after - before - g < -EPS => {
                stats.two_opt += probe.two_opt;
                stats.or_opt += probe.or_opt;
                stats.kicks += 1;
                t.log = Some(Vec::new());
            }
            _ => {
                t.undo();
                while let Some(node) = ls.queue.pop_front() {
                    ls.queued[node as usize] = false;
                }
                if gain.is_none() {
                    stats.converged = false;
                    break;
                }
            }
        }
    }
    t.log = None;
}

/// The first improving 2-opt move that adds a travel edge from end `a` to one of its neighbours;
/// returns the ends it touched.
fn two_opt(t: &mut Tour, neigh: &[Vec<u32>], a: u32) -> Option<([u32; 4], f64)> {
    let list = neigh.get(a as usize)?;
    let b = t.partner(a);
    let dab = t.d(a, b);
    let right = t.is_right(a);
    for &c in list {
        let dac = t.d(a, c);
        if dab - dac <= EPS {
            break;
        }
        if t.is_right(c) != right {
            continue;
        }
        let d = t.partner(c);
        if d == a || c == b {
            continue;
        }
        let gain = dab + t.d(c, d) - dac - t.d(b, d);
        if gain > EPS {
            let (from, to) = if right { (b, c) } else { (a, d) };
            if t.span(from / 2, to / 2) > t.max_reversal {
                continue;
            }
            t.exchange(a, b, c, d);
            return Some(([a, b, c, d], gain));
        }
    }
    None
}

/// The first improving or-opt move of the 1 to 3 nodes starting at `node` (forwards) to a travel
/// edge next to a neighbour of the segment's ends, possibly reversed; returns the ends it touched.
fn or_opt(t: &mut Tour, neigh: &[Vec<u32>], node: u32) -> Option<([u32; 4], f64)> {
    let n = t.len();
    let fixed = (n - 1) as u32;
    let i = t.pos[node as usize] as usize;
    for len in 1..=3usize {
        if len + 2 > n - 1 {
            break;
        }
        let seg: Vec<u32> = (0..len).map(|s| t.tour[(i + s) % n]).collect();
        if seg.contains(&fixed) {
            break;
        }
        let u = t.left(seg[0]);
        let v = t.right(seg[len - 1]);
        let p = t.partner(u);
        let nx = t.partner(v);
        let removal = t.d(p, u) + t.d(v, nx) - t.d(p, nx);
        if removal <= EPS {
            continue;
        }
        for e in [u, v] {
            for &c in neigh.get(e as usize).into_iter().flatten() {
                if removal - t.d(e, c) <= EPS {
                    break;
                }
                if seg.contains(&(c / 2)) {
                    continue;
                }
                let (x, y) = if t.is_right(c) {
                    (c, t.partner(c))
                } else {
                    (t.partner(c), c)
                };
                if seg.contains(&(x / 2)) || seg.contains(&(y / 2)) {
                    continue;
                }
                if t.span(seg[0], x / 2) > t.max_reversal {
                    continue;
                }
                let dxy = t.d(x, y);
                let fwd = t.d(x, u) + t.d(v, y) - dxy;
                let bwd = t.d(x, v) + t.d(u, y) - dxy;
                let gain = removal - fwd.min(bwd);
                if gain > EPS {
                    t.exchange(p, u, x, y);
                    t.exchange(p, x, nx, v);
                    if fwd < bwd {
                        t.exchange(x, v, u, y);
                    }
                    return Some(([p, nx, x, y], gain));
                }
            }
        }
    }
    None
}

/// Rotates each closed path of a sorted group to the vertex that minimises the travel to it from
/// the previous path and from it to the next one.
fn rotate_loops(paths: &[Path], chosen: &mut [Choice], from: Option<Point>) {
    for s in 0..chosen.len() {
        let p = &paths[chosen[s].path];
        if !p.closed {
            continue;
        }
        let before = if s == 0 {
            from
        } else {
            Some(chosen[s - 1].end(paths))
        };
        let after = chosen.get(s + 1).map(|c| c.start(paths));
        let cost = |k: usize| {
            before.map_or(0.0, |b| dist(b, p.points[k])) + after.map_or(0.0, |a| dist(p.points[k], a))
        };
        let mut best = (cost(chosen[s].vertex), chosen[s].vertex);
        for k in 0..p.points.len() - 1 {
            let c = cost(k);
            if c < best.0 - EPS {
                best = (c, k);
            }
        }
        chosen[s].vertex = best.1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Role};

    fn line(id: &str, pts: &[Point]) -> Path {
        Path::new(id, Role::Stroke, Color::BLACK, Cap::Thin, 0.01, pts.to_vec())
    }

    fn ids(d: &Document) -> Vec<&str> {
        d.paths.iter().map(|p| p.id.as_str()).collect()
    }

    fn run(paths: Vec<Path>, opts: &Options) -> (Document, Vec<Warning>, Summary) {
        let doc = Document {
            paths,
            ..Document::default()
        };
        sort(doc, opts, &mut crate::report::Quiet).expect("sorts")
    }

    #[test]
    fn height_order_goes_bottom_up_and_reverses_to_the_near_end() {
        // Three horizontal strokes stacked, given top first, each drawn right to left.
        let paths = vec![
            line("top", &[[1.0, 2.0], [0.0, 2.0]]),
            line("mid", &[[1.0, 1.0], [0.0, 1.0]]),
            line("low", &[[1.0, 0.0], [0.0, 0.0]]),
        ];
        let (d, _, s) = run(paths, &Options::default());
        assert_eq!(ids(&d), ["low", "mid", "top"]);
        // Boustrophedon: low starts at the anchor (0.5, 0) tie broken towards its first point.
        assert_eq!(d.paths[0].start(), [1.0, 0.0]);
        assert_eq!(d.paths[1].start(), [0.0, 1.0]);
        assert_eq!(d.paths[2].start(), [1.0, 2.0]);
        assert_eq!(s.reversed, 1);
        assert!((s.travel_after - 2.0).abs() < 1e-12);
    }

    #[test]
    fn from_top_reverses_the_sweep() {
        let paths = vec![
            line("low", &[[0.0, 0.0], [1.0, 0.0]]),
            line("mid", &[[0.0, 1.0], [1.0, 1.0]]),
            line("top", &[[0.0, 2.0], [1.0, 2.0]]),
        ];
        let opts = Options {
            from: Side::Top,
            ..Options::default()
        };
        assert_eq!(ids(&run(paths, &opts).0), ["top", "mid", "low"]);
    }

    #[test]
    fn closed_loops_start_at_their_best_vertex() {
        // A square loop whose listed start is its top-right corner; from the bottom centre the
        // height order starts it at a bottom corner.
        let sq = {
            let mut p = line(
                "sq",
                &[[1.0, 1.0], [0.0, 1.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
            );
            p.closed = true;
            p
        };
        let (d, _, s) = run(vec![sq], &Options::default());
        assert_eq!(s.rotated, 1);
        let p = &d.paths[0];
        assert_eq!(p.start(), p.end());
        assert_eq!(p.start()[1], 0.0);
        assert_eq!(p.points.len(), 5);
        assert!((p.length() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn colour_groups_stay_together_in_the_given_order() {
        let red = Color([200, 0, 0]);
        let mut paths = Vec::new();
        for k in 0..6 {
            let mut p = line(&format!("p{k}"), &[[k as f64, 0.0], [k as f64 + 0.5, 0.0]]);
            if k % 2 == 0 {
                p.color = red;
            }
            paths.push(p);
        }
        let opts = Options {
            color_order: vec![Color::BLACK],
            ..Options::default()
        };
        let (d, w, _) = run(paths, &opts);
        let colours: Vec<Color> = d.paths.iter().map(|p| p.color).collect();
        assert_eq!(colours[..3], [Color::BLACK; 3]);
        assert_eq!(colours[3..], [red; 3]);
        assert!(w.iter().any(|w| w.what.contains("#c80000")), "{w:?}");
    }

    #[test]
    fn regions_are_refused_and_flights_dropped() {
        let mut doc = Document::default();
        doc.paths.push(line("a", &[[0.0, 0.0], [1.0, 0.0]]));
        doc.regions.push(crate::doc::Region {
            id: "r".into(),
            color: Color::BLACK,
            fill_rule: crate::doc::FillRule::Nonzero,
            rings: vec![vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]],
            source: None,
            layer: None,
            extra: Default::default(),
        });
        let e = sort(doc.clone(), &Options::default(), &mut crate::report::Quiet).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("run infill first"), "{e}");
        doc.flights.push(crate::doc::Flight {
            paths: [0, 1],
            color: Color::BLACK,
            paint_g: 1.0,
            time_s: 1.0,
            can: None,
            fresh_can: None,
            limit: None,
            extra: Default::default(),
        });
        let opts = Options {
            allow_regions: true,
            ..Options::default()
        };
        let (d, w, _) = sort(doc, &opts, &mut crate::report::Quiet).unwrap();
        assert_eq!(d.regions.len(), 1);
        assert!(d.flights.is_empty());
        assert!(w.iter().any(|w| w.at == "flights"));
    }

    /// A tour whose greedy order is poor: 2-opt and or-opt must reach the optimum of a
    /// row of unit strokes (travel 0 when chained end to end).
    #[test]
    fn travel_improvement_untangles_a_row() {
        // Strokes along the x axis, listed shuffled and alternately reversed.
        let xs = [5, 2, 8, 0, 6, 3, 9, 1, 7, 4];
        let paths: Vec<Path> = xs
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let (a, b) = (x as f64, x as f64 + 1.0);
                if k % 2 == 0 {
                    line(&format!("p{x}"), &[[a, 0.0], [b, 0.0]])
                } else {
                    line(&format!("p{x}"), &[[b, 0.0], [a, 0.0]])
                }
            })
            .collect();
        let opts = Options {
            objective: Objective::Travel,
            improve: Duration::from_secs(10),
            ..Options::default()
        };
        let (d, _, s) = run(paths, &opts);
        assert!(s.converged);
        assert!(s.travel_after < 1e-9, "{s:?}");
        assert!(s.travel_before > 10.0);
        assert_eq!(d.paths.len(), 10);
    }

    #[test]
    fn the_improvement_phase_reports_its_time_box_as_progress() {
        // A recording reporter: every unit of work started, and the steps it advanced.
        #[derive(Default)]
        struct Rec(Vec<(String, u64, u64)>);
        impl Report for Rec {
            fn warn(&mut self, _: Warning) {}
            fn start(&mut self, what: &str, len: u64) {
                self.0.push((what.to_string(), len, 0));
            }
            fn advance(&mut self, steps: u64) {
                if let Some(last) = self.0.last_mut() {
                    last.2 += steps;
                }
            }
            fn finish(&mut self) {}
        }
        // 3000 scattered strokes: more than the time box's 300 ms of search (in a debug build).
        let mut rng = crate::sim::rng::Noise::new(3);
        let paths: Vec<Path> = (0..3000)
            .map(|k| {
                let (x, y) = (20.0 * rng.uniform(), 10.0 * rng.uniform());
                line(&format!("p{k}"), &[[x, y], [x + 0.3, y]])
            })
            .collect();
        let opts = Options {
            objective: Objective::Travel,
            improve: Duration::from_millis(300),
            ..Options::default()
        };
        let doc = Document {
            paths,
            ..Document::default()
        };
        let mut rec = Rec::default();
        let (_, _, summary) = sort(doc, &opts, &mut rec).expect("sorts");
        let improving = rec
            .0
            .iter()
            .find(|u| u.0.starts_with("improving the order"))
            .expect("a unit for it");
        assert_eq!(improving.1, 300, "{:?}", rec.0);
        // Cut off by the time box (as here, in a debug build), the unit ran full: the time spent
        // is at least the box. A machine fast enough to converge first ends it sooner.
        if !summary.converged {
            assert!(improving.2 >= 300, "advanced {} ms of 300", improving.2);
        }
        // The sorting bar comes back whole.
        let last = rec.0.last().unwrap();
        assert_eq!(
            (last.0.as_str(), last.1, last.2),
            ("sorting", 3000, 3000),
            "{:?}",
            rec.0
        );
    }

    #[test]
    fn greedy_matching_chains_touching_paths() {
        // A shuffled row of unit strokes, alternately reversed: matching alone chains them end to
        // end with no travel, starting from the end nearest the start point.
        let xs = [5, 2, 8, 0, 6, 3, 9, 1, 7, 4];
        let paths: Vec<Path> = xs
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let (a, b) = (f64::from(x), f64::from(x) + 1.0);
                let pts = if k % 2 == 0 {
                    [[a, 0.0], [b, 0.0]]
                } else {
                    [[b, 0.0], [a, 0.0]]
                };
                line(&format!("p{x}"), &pts)
            })
            .collect();
        let group: Vec<usize> = (0..paths.len()).collect();
        let chosen = greedy_matching(&paths, &group, [10.5, 0.0]);
        assert_eq!(chosen.len(), 10);
        assert_eq!(chosen[0].start(&paths), [10.0, 0.0]);
        for w in chosen.windows(2) {
            assert_eq!(w[0].end(&paths), w[1].start(&paths));
        }
    }

    #[test]
    fn improvement_keeps_every_path_once_and_never_lengthens() {
        // Scattered strokes: the improved order is a permutation of the greedy one, no longer.
        let pt = |k: usize| {
            [
                ((k * 7919) % 101) as f64 / 10.0,
                ((k * 104729) % 97) as f64 / 10.0,
            ]
        };
        let paths: Vec<Path> = (0..60)
            .map(|k| line(&format!("p{k}"), &[pt(2 * k), pt(2 * k + 1)]))
            .collect();
        let group: Vec<usize> = (0..paths.len()).collect();
        let frame = Frame::new(Side::Bottom, [0.0, 0.0, 10.0, 10.0]);
        let mut chosen = greedy(&paths, &group, &frame, 0.0, [0.0, 0.0], &mut crate::report::Quiet);
        let cost = |ch: &[Choice]| -> f64 {
            dist([0.0, 0.0], ch[0].start(&paths))
                + ch.windows(2)
                    .map(|w| dist(w[0].end(&paths), w[1].start(&paths)))
                    .sum::<f64>()
        };
        let greedy_cost = cost(&chosen);
        let stats = improve(
            &paths,
            &mut chosen,
            Some([0.0, 0.0]),
            [0.0, 0.0],
            (Instant::now(), Instant::now() + Duration::from_secs(10)),
            &mut crate::report::Quiet,
        );
        assert!(stats.converged);
        assert!(
            stats.two_opt + stats.or_opt > 0,
            "60 scattered strokes leave room for improvement"
        );
        let mut seen: Vec<usize> = chosen.iter().map(|c| c.path).collect();
        seen.sort();
        assert_eq!(seen, group);
        assert!(
            cost(&chosen) < greedy_cost - 1e-9,
            "{} vs {greedy_cost}",
            cost(&chosen)
        );
    }

    /// A path of `colour` at paint-order `layer`.
    fn layered(id: &str, colour: Color, layer: u32, cap: Cap, width: f64, pts: &[Point]) -> Path {
        let mut p = Path::new(id, Role::Fill, colour, cap, width, pts.to_vec());
        p.layer = Some(layer);
        p
    }

    fn position(d: &Document, id: &str) -> usize {
        d.paths.iter().position(|p| p.id == id).expect("path kept")
    }

    const BLUE: Color = Color([0, 0, 200]);
    const RED: Color = Color([200, 0, 0]);

    #[test]
    fn overlapping_colours_keep_their_paint_order_whatever_the_travel_says() {
        // A red stroke (layer 1) across a blue band (layer 0). Everything else prefers red first:
        // it is listed first, it is nearest the anchor and lowest, and --color-order puts red
        // first. The blue band is under it in the SVG, so it is painted first.
        let paths = || {
            vec![
                layered("red", RED, 1, Cap::Thin, 0.04, &[[0.5, 0.0], [0.5, 1.0]]),
                layered("blue", BLUE, 0, Cap::Wide, 0.1, &[[0.0, 0.5], [1.0, 0.5]]),
            ]
        };
        for objective in [Objective::Height, Objective::Travel] {
            let opts = Options {
                objective,
                color_order: vec![RED, BLUE],
                ..Options::default()
            };
            let (d, w, s) = run(paths(), &opts);
            assert_eq!(ids(&d), ["blue", "red"], "{objective:?}");
            assert_eq!(s.constraints, 1);
            assert_eq!(s.colour_runs, 2);
            assert!(!w.iter().any(|w| w.at == "layers"), "{w:?}");
        }
        // The same paths without layers (not from svg2paths) follow the colour order.
        let free: Vec<Path> = paths()
            .into_iter()
            .map(|mut p| {
                p.layer = None;
                p
            })
            .collect();
        let opts = Options {
            color_order: vec![RED, BLUE],
            ..Options::default()
        };
        let (d, _, s) = run(free, &opts);
        assert_eq!(ids(&d), ["red", "blue"]);
        assert_eq!(s.constraints, 0);
    }

    #[test]
    fn a_colour_comes_back_when_the_layers_interleave() {
        // A blue field, a red disc on it and a small blue square on the red: blue, red, blue.
        let paths = vec![
            layered("field", BLUE, 0, Cap::Wide, 0.1, &[[0.0, 0.5], [2.0, 0.5]]),
            layered("disc", RED, 1, Cap::Wide, 0.1, &[[0.5, 0.5], [1.5, 0.5]]),
            layered("square", BLUE, 2, Cap::Thin, 0.04, &[[0.9, 0.5], [1.1, 0.5]]),
        ];
        let (d, w, s) = run(paths, &Options::default());
        assert_eq!(ids(&d), ["field", "disc", "square"]);
        assert_eq!(s.colour_runs, 3);
        // field-disc and disc-square; field and square are one colour.
        assert_eq!(s.constraints, 2);
        let layers: Vec<&Warning> = w.iter().filter(|w| w.at == "layers").collect();
        assert_eq!(layers.len(), 1, "{w:?}");
        assert!(
            layers[0].what.starts_with("2 colour(s) are painted in 3 runs"),
            "{}",
            layers[0].what
        );
        assert!(
            layers[0].what.contains("(2 overlapping pair(s))"),
            "{}",
            layers[0].what
        );
    }

    #[test]
    fn a_colour_that_can_be_finished_in_one_run_goes_first() {
        // Red is preferred, but one red path lies over a blue one: red cannot be finished in one
        // run before blue, blue can, so blue goes first and red follows whole (2 runs, not 3).
        let paths = vec![
            layered("r-free", RED, 2, Cap::Thin, 0.04, &[[3.0, 0.0], [4.0, 0.0]]),
            layered("r-over", RED, 1, Cap::Thin, 0.04, &[[0.5, 0.0], [0.5, 1.0]]),
            layered("b-under", BLUE, 0, Cap::Thin, 0.04, &[[0.0, 0.5], [1.0, 0.5]]),
        ];
        let opts = Options {
            color_order: vec![RED, BLUE],
            ..Options::default()
        };
        let (d, w, s) = run(paths, &opts);
        assert_eq!(d.paths[0].id, "b-under");
        assert_eq!(s.colour_runs, 2);
        assert!(position(&d, "b-under") < position(&d, "r-over"));
        assert!(!w.iter().any(|w| w.at == "layers"), "{w:?}");
    }

    #[test]
    fn colours_that_do_not_overlap_are_grouped_in_any_layer_order() {
        // Alternating layers of two colours, side by side with gaps: no order is needed, so the
        // colours are grouped (red first, as asked, although its layers are the higher ones).
        let paths: Vec<Path> = (0..4)
            .map(|k| {
                let x = k as f64 * 0.5;
                let c = if k % 2 == 0 { BLUE } else { RED };
                layered(
                    &format!("p{k}"),
                    c,
                    k,
                    Cap::Wide,
                    0.1,
                    &[[x, 0.0], [x + 0.3, 0.0]],
                )
            })
            .collect();
        let opts = Options {
            color_order: vec![RED, BLUE],
            ..Options::default()
        };
        let (d, w, s) = run(paths, &opts);
        let colours: Vec<Color> = d.paths.iter().map(|p| p.color).collect();
        assert_eq!(colours, [RED, RED, BLUE, BLUE]);
        assert_eq!(s.constraints, 0);
        assert_eq!(s.colour_runs, 2);
        assert!(!w.iter().any(|w| w.at == "layers"), "{w:?}");
    }

    #[test]
    fn fill_lines_that_only_meet_at_a_shared_edge_need_no_order() {
        // Two neighbouring pieces sharing the vertical edge x = 1, infilled with wide (0.10 m)
        // lines inset by half the fan's thickness (3 mm): the bands' straight ends meet on the
        // edge, 6 mm between the line ends. They touch, so red (the upper layer, preferred) may
        // go first.
        let pieces = |b_start: f64| {
            let mut v = Vec::new();
            for (k, y) in [0.05, 0.10, 0.15].into_iter().enumerate() {
                v.push(layered(
                    &format!("a{k}"),
                    BLUE,
                    0,
                    Cap::Wide,
                    0.1,
                    &[[0.003, y], [0.997, y]],
                ));
                v.push(layered(
                    &format!("b{k}"),
                    RED,
                    1,
                    Cap::Wide,
                    0.1,
                    &[[b_start, y], [1.997, y]],
                ));
            }
            v
        };
        let opts = Options {
            color_order: vec![RED, BLUE],
            ..Options::default()
        };
        let (d, _, s) = run(pieces(1.003), &opts);
        assert_eq!(s.constraints, 0);
        assert_eq!(d.paths[0].color, RED);
        // Reaching 5 mm into the blue piece's band, the red lines overlap it: blue first. Each
        // red line overlaps the blue one at its height and those 5 cm above and below it.
        let (d, _, s) = run(pieces(0.998), &opts);
        assert_eq!(s.constraints, 3 + 4);
        assert_eq!(d.paths[0].color, BLUE);
        assert!(d.paths[..3].iter().all(|p| p.color == BLUE));
    }
}
