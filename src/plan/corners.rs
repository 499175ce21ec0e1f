//! `split-corners`: cut stroke paths at sharp corners and join stroke paths that continue
//! smoothly into one another, so that every path is something the drone can paint in one pass at
//! constant speed.
//!
//! # Why
//! The drone paints at a constant tangential speed (uniform line width), so it cannot stop at a
//! corner: a path must only turn as sharply as its lateral acceleration allows. A sharp corner
//! is therefore painted as two paths, each with its own run-up (`extend-paths`), and pieces of
//! line that meet smoothly are painted as one, which saves a stop, a run-up and a valve cycle.
//!
//! # The turn test
//! `svg2paths` flattens curves into polylines with many short segments (2 mm tolerance), so the
//! turn at one vertex says little: a circle flattened finely turns a few degrees per vertex, and a
//! sharp corner whose SVG join was bevelled turns in two or three tiny steps. The test therefore
//! looks at the *windowed turn*: the signed sum of the vertex turns within half a window
//! (`turn_window`, default 5 cm of arc) on either side of a vertex. Signed, so that wiggles and the
//! inflection of an S cancel. A vertex is a corner candidate when its windowed turn exceeds
//! `max_turn`.
//!
//! A smooth curve of radius `R` turns `turn_window / R` within a window, so the threshold is a
//! minimum radius: `R_min = turn_window / max_turn`. The defaults come from the drone
//! ([`PAINT_SPEED`], [`LATERAL_ACCEL`]): `R_min = v^2 / a`, see `docs/tools/split-corners.md`.
//!
//! # Where to cut
//! Candidates are taken sharpest first (windowed turn, then the vertex's own turn). A candidate
//! is cut unless it is closer (in arc length) than the *spacing*, `max(turn_window / 2,
//! min_length)`, to a cut already made or to an open end: the bevels of one corner give one cut,
//! and a curve tighter than `R_min` (which no cutting can make flyable) is not chopped into
//! crumbs. A corner that close to an end stays in its path (the drone rounds it off).
//!
//! A closed path with corners is opened at its sharpest corner (so it starts there) and cut at
//! the others, so that its pieces are maximal. A closed path without corners stays closed.
//!
//! # Joining
//! Then piece ends of the same colour, width, cap and role that lie within `join_tolerance` of
//! each other are paired, smoothest junction first, when the windowed turn across the junction
//! is at most `max_turn`: the largest windowed turn of the vertices within half a window of the
//! junction, so that the cut step would not cut the joined line there again (the two pieces of
//! one cut are never re-joined, in this run or a later one). The ends are found with
//! an R-tree, so the cost is near-linear in the number of paths. Chains of paired pieces become
//! one path (reversing pieces where needed); a chain that comes back to its start is closed. A
//! joined path keeps the id of its earliest piece in document order, sits at that piece's
//! position, and records the ids of its pieces, in drawing order, in an extra `joined` field.
//!
//! # Ids, dropping and what passes through
//! The parts of a split path `p12` are `p12.1`, `p12.2`, ... (a suffix already used in the
//! document is skipped). Paths shorter than `min_length` after joining are dropped, with one
//! warning that counts them. Paths that are not `stroke`s and all regions pass through
//! unchanged, in order. A path that changed loses its `lead_in`, `lead_out` and `spray` (they
//! no longer fit it; `split-corners` runs before `extend-paths`), and `flights` are dropped when
//! any path changed, with a warning each.
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Path, Role};
//! use muralist::plan::corners::{Options, split_corners};
//! let mut doc = Document::default();
//! let square = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
//! let mut p = Path::new("p0", Role::Stroke, Color::BLACK, Cap::Thin, 0.02, square);
//! p.closed = true;
//! doc.paths.push(p);
//! let out = split_corners(doc, &Options::default()).unwrap();
//! let ids: Vec<&str> = out.doc.paths.iter().map(|p| p.id.as_str()).collect();
//! assert_eq!(ids, ["p0.1", "p0.2", "p0.3", "p0.4"]);
//! ```

use crate::args;
use crate::doc::{Document, Path, Point, Role};
use crate::error::{Error, Result, Warning};
use crate::geom::{direction, dist, polyline_length, sub_polyline, turn_angle};
use crate::plan::Stage;
use crate::report::Report;
use rstar::RTree;
use rstar::primitives::GeomWithData;
use std::collections::{BTreeSet, HashSet};
use std::fmt;

/// Painting speed the defaults assume, m/s (the drone's usual constant speed while spraying).
pub const PAINT_SPEED: f64 = 0.5;
/// Lateral acceleration budget while painting, m/s^2: half of the ~4 m/s^2 the autopilot's
/// velocity loop can give, the other half kept for rejecting gusts.
pub const LATERAL_ACCEL: f64 = 2.0;
/// Tightest radius the drone follows at [`PAINT_SPEED`] within [`LATERAL_ACCEL`], metres
/// (`v^2 / a` = 0.125 m).
pub const MIN_RADIUS: f64 = PAINT_SPEED * PAINT_SPEED / LATERAL_ACCEL;
/// Default arc window of the turn test, metres: 25 times the 2 mm flattening tolerance (so
/// flattening noise and bevels average out) and 0.1 s of flight at [`PAINT_SPEED`], shorter than
/// the autopilot's 0.25 s velocity time constant (so a corner cannot hide in it).
pub const TURN_WINDOW: f64 = 0.05;
/// Default largest turn within [`TURN_WINDOW`], radians: what a curve of [`MIN_RADIUS`] turns
/// over it (0.4 rad, about 22.9 degrees).
pub const MAX_TURN: f64 = TURN_WINDOW / MIN_RADIUS;
/// Default distance within which two path ends count as meeting, metres.
pub const JOIN_TOLERANCE: f64 = 0.005;
/// Default shortest path kept, metres.
pub const MIN_LENGTH: f64 = 0.04;

/// How many nearby ends are considered for each end when joining (bounds the work where many
/// paths meet at one point).
const MAX_NEIGHBOURS: usize = 16;
/// Points closer than this are the same point, metres.
const SAME: f64 = 1e-9;

/// The tuning of [`split_corners`]: the `split-corners` options, their flags and their defaults
/// (the one place they are written). Lengths in metres, angles in radians (degrees on the
/// command line).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct Options {
    /// Largest heading change within --turn-window that is still smooth, degrees [default: 22.9,
    /// what a 0.125 m radius turns over 0.05 m].
    #[arg(long, value_name = "DEG", value_parser = args::degrees)]
    pub max_turn: Option<f64>,
    /// Arc length over which vertex turns are summed, metres.
    #[arg(long, value_name = "M", default_value = "0.05", value_parser = args::positive_metres)]
    pub turn_window: f64,
    /// Path ends closer than this are joined when the line continues smoothly, metres.
    #[arg(long, value_name = "M", default_value = "0.005", value_parser = args::non_negative_metres)]
    pub join_tolerance: f64,
    /// Drop stroke paths shorter than this (after joining), metres.
    #[arg(long, value_name = "M", default_value = "0.04", value_parser = args::non_negative_metres)]
    pub min_length: f64,
}

impl Default for Options {
    fn default() -> Self {
        args::defaults()
    }
}

impl Options {
    /// The largest windowed turn that is still smooth, radians: `max_turn`, else [`MAX_TURN`].
    pub fn max_turn(&self) -> f64 {
        self.max_turn.unwrap_or(MAX_TURN)
    }

    /// Checks that every option is finite and in range.
    pub fn check(&self) -> Result<()> {
        let bad = |name: &str, what: &str| Err(Error::Usage(format!("{name}: {what}")));
        let t = self.max_turn();
        if !(t.is_finite() && t > 0.0 && t < std::f64::consts::PI) {
            return bad("--max-turn", "must be between 0 and 180 degrees (exclusive)");
        }
        if !(self.turn_window.is_finite() && self.turn_window > 0.0) {
            return bad("--turn-window", "must be a positive length in metres");
        }
        if !(self.join_tolerance.is_finite() && self.join_tolerance >= 0.0) {
            return bad("--join-tolerance", "must be a length >= 0 in metres");
        }
        if !(self.min_length.is_finite() && self.min_length >= 0.0) {
            return bad("--min-length", "must be a length >= 0 in metres");
        }
        Ok(())
    }

    fn spacing(&self) -> f64 {
        (self.turn_window / 2.0).max(self.min_length)
    }
}

/// The `split-corners` stage (see [`crate::plan::Stage`]).
pub struct SplitCorners;

impl Stage for SplitCorners {
    const NAME: &'static str = "split-corners";
    type Options = Options;
    type Stats = Stats;

    fn check(opts: &Options) -> Result<()> {
        opts.check()
    }

    fn run(doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
        run(doc, opts, report)
    }
}

/// The stage: [`split_corners`], its warnings sent to `report`.
pub fn run(doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
    let out = split_corners(doc, opts)?;
    for w in out.warnings {
        report.warn(w);
    }
    Ok((out.doc, out.stats))
}

impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} stroke path(s) in, {} out: {} cut(s) in {} path(s), {} join(s) making {} path(s), {} dropped",
            self.strokes_in,
            self.strokes_out,
            self.cuts,
            self.paths_cut,
            self.joins,
            self.joined_paths,
            self.dropped
        )
    }
}

/// Counts of what [`split_corners`] did, for the summary line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Stroke paths read.
    pub strokes_in: usize,
    /// Stroke paths written.
    pub strokes_out: usize,
    /// Cuts made at corners (opening a closed path counts as one).
    pub cuts: usize,
    /// Stroke paths that were cut or opened.
    pub paths_cut: usize,
    /// Junctions where two pieces were joined.
    pub joins: usize,
    /// Output paths made of more than one piece.
    pub joined_paths: usize,
    /// Paths dropped for being shorter than `min_length`.
    pub dropped: usize,
    /// Their total length, metres.
    pub dropped_length: f64,
    /// Stroke paths in which a sharp turn was left uncut (too close to an end or another cut,
    /// or a curve tighter than the minimum radius): the drone rounds these off.
    pub sharp_kept: usize,
}

/// The result of [`split_corners`].
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The new document.
    pub doc: Document,
    /// What the user should know.
    pub warnings: Vec<Warning>,
    /// What was done.
    pub stats: Stats,
}

/// One piece of a stroke path after cutting.
#[derive(Debug, Clone)]
struct Piece {
    /// Index of the input path.
    src: usize,
    /// Index of the piece within its input path.
    part: usize,
    points: Vec<Point>,
    closed: bool,
    id: String,
    /// True when the piece is exactly its input path (not cut, opened or re-closed).
    whole: bool,
}

/// Cuts stroke paths at sharp corners, joins smooth continuations, drops crumbs (see the module
/// docs). Fails only on bad options.
pub fn split_corners(mut doc: Document, opts: &Options) -> Result<Outcome> {
    opts.check()?;
    let mut warnings = Vec::new();
    let mut stats = Stats::default();
    let input = std::mem::take(&mut doc.paths);
    let mut taken: HashSet<String> = input.iter().map(|p| p.id.clone()).collect();

    // 1. Cut every stroke into pieces; forbid re-joining the two sides of a cut.
    let mut pieces: Vec<Piece> = Vec::new();
    let mut forbidden: HashSet<(usize, usize)> = HashSet::new();
    let mut sharp_ids: Vec<String> = Vec::new();
    for (i, path) in input.iter().enumerate() {
        if path.role != Role::Stroke {
            continue;
        }
        stats.strokes_in += 1;
        let cut = cut_path(&path.points, path.closed, opts);
        let first = pieces.len();
        let n = cut.parts.len();
        if cut.sharp_kept {
            stats.sharp_kept += 1;
            if sharp_ids.len() < 5 {
                sharp_ids.push(path.id.clone());
            }
        }
        if cut.cuts > 0 {
            stats.cuts += cut.cuts;
            stats.paths_cut += 1;
        }
        for (k, (points, closed)) in cut.parts.into_iter().enumerate() {
            let id = if n == 1 {
                path.id.clone()
            } else {
                fresh_id(&path.id, k + 1, &mut taken)
            };
            let whole = n == 1 && cut.cuts == 0 && closed == path.closed;
            pieces.push(Piece {
                src: i,
                part: k,
                points,
                closed,
                id,
                whole,
            });
        }
        if cut.cuts > 0 {
            // piece k's end meets piece k+1's start; a cyclic path's last piece meets its first.
            for k in 0..n {
                let next = if k + 1 < n {
                    k + 1
                } else if cut.cyclic {
                    0
                } else {
                    break;
                };
                let (a, b) = (end_id(first + k, true), end_id(first + next, false));
                forbidden.insert((a.min(b), a.max(b)));
            }
        }
    }

    // 2. Pair piece ends that meet smoothly.
    let matched = match_ends(&pieces, &input, &forbidden, opts);

    // 3. Chain the pieces and build the output paths.
    let mut out: Vec<((usize, usize), Path)> = Vec::new();
    for (i, path) in input.iter().enumerate() {
        if path.role != Role::Stroke {
            out.push(((i, 0), path.clone()));
        }
    }
    let mut visited = vec![false; pieces.len()];
    let mut cleared = 0usize;
    let mut dropped_ids = Vec::new();
    for start in 0..pieces.len() {
        if visited[start] {
            continue;
        }
        let (chain, cyclic) = walk_chain(start, &matched, &mut visited);
        if chain.len() > 1 {
            stats.joins += chain.len() - if cyclic { 0 } else { 1 };
            stats.joined_paths += 1;
        } else if cyclic {
            stats.joins += 1;
        }
        let first = &pieces[start]; // the earliest piece of the chain: its id, place and fields
        let src = &input[first.src];
        let mut path = src.clone();
        path.id = first.id.clone();
        path.points = chain_points(&pieces, &chain, cyclic);
        path.closed = if chain.len() == 1 && !cyclic {
            first.closed
        } else {
            cyclic
        };
        let unchanged = chain.len() == 1 && !cyclic && first.whole;
        if !unchanged {
            if path.lead_in.is_some() || path.lead_out.is_some() || path.spray.is_some() {
                cleared += 1;
            }
            path.lead_in = None;
            path.lead_out = None;
            path.spray = None;
        }
        if chain.len() > 1 {
            path.joined = chain
                .iter()
                .flat_map(|&(p, _)| piece_ids(&pieces[p], &input[pieces[p].src]))
                .collect();
        }
        let len = polyline_length(&path.points);
        if len < opts.min_length {
            stats.dropped += 1;
            stats.dropped_length += len;
            if dropped_ids.len() < 5 {
                dropped_ids.push(path.id.clone());
            }
            continue;
        }
        stats.strokes_out += 1;
        out.push(((first.src, first.part), path));
    }
    out.sort_by_key(|(key, _)| *key);
    doc.paths = out.into_iter().map(|(_, p)| p).collect();

    if stats.dropped > 0 {
        let more = if stats.dropped > dropped_ids.len() {
            ", ..."
        } else {
            ""
        };
        warnings.push(Warning::new(
            "",
            format!(
                "dropped {} stroke path(s) shorter than {} m ({:.3} m in all): {}{more}",
                stats.dropped,
                opts.min_length,
                stats.dropped_length,
                dropped_ids.join(", ")
            ),
        ));
    }
    if stats.sharp_kept > 0 {
        let more = if stats.sharp_kept > sharp_ids.len() {
            ", ..."
        } else {
            ""
        };
        warnings.push(Warning::new(
            "",
            format!(
                "{} stroke path(s) keep a turn sharper than {:.1} degrees within {} m that was not cut \
                 (too close to an end or another corner, or a curve tighter than {:.3} m radius); the \
                 drone will round it off: {}{more}",
                stats.sharp_kept,
                opts.max_turn().to_degrees(),
                opts.turn_window,
                opts.turn_window / opts.max_turn(),
                sharp_ids.join(", ")
            ),
        ));
    }
    if cleared > 0 {
        warnings.push(Warning::new(
            "",
            format!(
                "{cleared} changed path(s) lost their lead_in/lead_out/spray; run extend-paths and \
                 plan-spray after split-corners"
            ),
        ));
    }
    let changed = stats.cuts > 0 || stats.joins > 0 || stats.dropped > 0;
    if changed && !doc.flights.is_empty() {
        doc.flights.clear();
        warnings.push(Warning::new(
            "flights",
            "dropped: path indices changed; run plan-spray again",
        ));
    }
    Ok(Outcome { doc, warnings, stats })
}

/// `p12` part `k` -> `p12.k`, skipping ids already used.
fn fresh_id(base: &str, k: usize, taken: &mut HashSet<String>) -> String {
    let mut id = format!("{base}.{k}");
    let mut extra = 1;
    while taken.contains(&id) {
        id = format!("{base}.{k}.{extra}");
        extra += 1;
    }
    taken.insert(id.clone());
    id
}

/// The ids a piece stands for in a `joined` list: an unchanged input path that was itself a
/// join contributes its own `joined` list.
fn piece_ids(piece: &Piece, src: &Path) -> Vec<String> {
    if piece.whole && !src.joined.is_empty() {
        return src.joined.clone();
    }
    vec![piece.id.clone()]
}

/// The end number of a piece's start (`at_end` false) or end.
fn end_id(piece: usize, at_end: bool) -> usize {
    piece * 2 + usize::from(at_end)
}

/// The result of cutting one polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct Cut {
    /// The pieces, each with its `closed` flag, in drawing order.
    pub parts: Vec<(Vec<Point>, bool)>,
    /// Cuts made (opening a closed polyline counts as one).
    pub cuts: usize,
    /// Whether the polyline was treated as a loop.
    pub cyclic: bool,
    /// Whether a sharp turn was left in a piece: a corner closer than the spacing to an end or to
    /// another cut, or a curve tighter than the minimum radius.
    pub sharp_kept: bool,
}

/// Cuts one polyline at its sharp corners (see the module docs). `closed` says it is a loop
/// (its last point equals its first); a polyline whose ends coincide is treated as one too.
pub fn cut_path(points: &[Point], closed: bool, opts: &Options) -> Cut {
    let mut pts: Vec<Point> = Vec::with_capacity(points.len());
    for &p in points {
        if pts.last().is_none_or(|&q| dist(p, q) > SAME) {
            pts.push(p);
        }
    }
    let cyclic = pts.len() >= 4 && dist(pts[0], pts[pts.len() - 1]) <= SAME;
    if pts.len() < 3 {
        return Cut {
            parts: vec![(points.to_vec(), closed)],
            cuts: 0,
            cyclic,
            sharp_kept: false,
        };
    }
    // Vertices (a loop's closing point once), their arc positions and turns.
    let verts: &[Point] = if cyclic { &pts[..pts.len() - 1] } else { &pts };
    let m = verts.len();
    let mut s = Vec::with_capacity(m);
    let mut acc = 0.0;
    for i in 0..m {
        s.push(acc);
        acc += dist(verts[i], verts[(i + 1) % m]);
    }
    let total = if cyclic { acc } else { s[m - 1] };
    let mut turn = vec![0.0; m];
    for (i, t) in turn.iter_mut().enumerate() {
        if !cyclic && (i == 0 || i == m - 1) {
            continue;
        }
        let prev = verts[(i + m - 1) % m];
        let next = verts[(i + 1) % m];
        if let (Some(u), Some(v)) = (direction(prev, verts[i]), direction(verts[i], next)) {
            *t = turn_angle(u, v);
        }
    }
    let half = if cyclic {
        (opts.turn_window / 2.0).min(total * 0.499)
    } else {
        opts.turn_window / 2.0
    };
    let window = windowed(&s, &turn, half, if cyclic { Some(total) } else { None });

    let mut candidates: Vec<usize> = (0..m).filter(|&i| window[i].abs() > opts.max_turn()).collect();
    if candidates.is_empty() {
        return Cut {
            parts: vec![(points.to_vec(), cyclic)],
            cuts: 0,
            cyclic,
            sharp_kept: false,
        };
    }
    candidates.sort_by(|&a, &b| {
        window[b]
            .abs()
            .total_cmp(&window[a].abs())
            .then(turn[b].abs().total_cmp(&turn[a].abs()))
            .then(a.cmp(&b))
    });
    let spacing = opts.spacing();
    let mut accepted: BTreeSet<usize> = BTreeSet::new();
    let mut sharp_kept = false;
    let gap = |a: usize, b: usize| {
        let d = (s[a] - s[b]).abs();
        if cyclic { d.min(total - d) } else { d }
    };
    for c in candidates {
        // The cut goes at the sharpest vertex of the corner: windowed turns of neighbouring
        // vertices are nearly equal, the vertex turns are not.
        let c = sharpest_near(c, &s, &turn, half, cyclic.then_some(total));
        if accepted.contains(&c) {
            continue;
        }
        if !cyclic && (s[c] < spacing || total - s[c] < spacing) {
            sharp_kept = true;
            continue;
        }
        let mut near: Vec<usize> = Vec::new();
        near.extend(accepted.range(..c).next_back());
        near.extend(accepted.range(c..).next());
        if cyclic {
            near.extend(accepted.first());
            near.extend(accepted.last());
        }
        let nearest = near.iter().map(|&a| gap(a, c)).fold(f64::INFINITY, f64::min);
        if nearest >= spacing {
            accepted.insert(c);
        } else if nearest > half {
            // Not a bevel of a corner already cut: a second corner too close, or a tight curve.
            sharp_kept = true;
        }
    }
    if accepted.is_empty() {
        return Cut {
            parts: vec![(points.to_vec(), cyclic)],
            cuts: 0,
            cyclic,
            sharp_kept,
        };
    }
    let cuts = accepted.len();
    let mut parts = Vec::new();
    if cyclic {
        // Open at the sharpest accepted corner, then cut at the others in order.
        let sharpest = *accepted
            .iter()
            .max_by(|&&a, &&b| {
                window[a]
                    .abs()
                    .total_cmp(&window[b].abs())
                    .then(turn[a].abs().total_cmp(&turn[b].abs()))
            })
            .expect("accepted is not empty");
        let order: Vec<usize> = accepted
            .range(sharpest..)
            .chain(accepted.range(..sharpest))
            .copied()
            .collect();
        for k in 0..order.len() {
            let a = order[k];
            let b = order[(k + 1) % order.len()];
            let mut piece = vec![verts[a]];
            let mut i = a;
            loop {
                i = (i + 1) % m;
                piece.push(verts[i]);
                if i == b {
                    break;
                }
            }
            parts.push((piece, false));
        }
    } else {
        let mut from = 0;
        for &c in accepted.iter().chain(std::iter::once(&(m - 1))) {
            parts.push((verts[from..=c].to_vec(), false));
            from = c;
        }
    }
    Cut {
        parts,
        cuts,
        cyclic,
        sharp_kept,
    }
}

/// The vertex with the largest own turn within `half` arc length of vertex `c` (the first such
/// in arc order on ties; `c` itself when it is as sharp).
fn sharpest_near(c: usize, s: &[f64], turn: &[f64], half: f64, period: Option<f64>) -> usize {
    let m = s.len();
    let mut best = c;
    for dir in [-1isize, 1] {
        let mut i = c;
        for _ in 1..m {
            let j = match (dir, period) {
                (-1, Some(_)) => (i + m - 1) % m,
                (-1, None) if i > 0 => i - 1,
                (1, Some(_)) => (i + 1) % m,
                (1, None) if i + 1 < m => i + 1,
                _ => break,
            };
            let d = (s[j] - s[c]).abs();
            let d = period.map_or(d, |l| d.min(l - d));
            if d > half + 1e-12 {
                break;
            }
            if turn[j].abs() > turn[best].abs() + 1e-12 {
                best = j;
            }
            i = j;
        }
    }
    best
}

/// For each vertex, the sum of the turns at vertices within `half` arc length of it. With
/// `period` (a loop of that length) arc distance wraps around.
fn windowed(s: &[f64], turn: &[f64], half: f64, period: Option<f64>) -> Vec<f64> {
    let m = s.len();
    // Unrolled copies for a loop: [-L, 0, +L].
    let (xs, ts): (Vec<f64>, Vec<f64>) = match period {
        Some(l) => (-1..=1)
            .flat_map(|k| (0..m).map(move |i| (s[i] + f64::from(k) * l, turn[i])))
            .unzip(),
        None => (s.to_vec(), turn.to_vec()),
    };
    let mut prefix = Vec::with_capacity(ts.len() + 1);
    prefix.push(0.0);
    for t in &ts {
        prefix.push(prefix[prefix.len() - 1] + t);
    }
    let offset = if period.is_some() { m } else { 0 };
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut out = Vec::with_capacity(m);
    for i in 0..m {
        let x = xs[offset + i];
        while lo < xs.len() && xs[lo] < x - half - 1e-12 {
            lo += 1;
        }
        if hi < lo {
            hi = lo;
        }
        while hi < xs.len() && xs[hi] <= x + half + 1e-12 {
            hi += 1;
        }
        out.push(prefix[hi] - prefix[lo]);
    }
    out
}

/// The windowed turn across a junction: `a` runs into the junction, `b` runs out of it. It is the
/// largest (in size) windowed turn of the vertices within `half` of the junction, each summed
/// over its own window, so a junction is joined only where [`cut_path`] would not cut the joined
/// line again (it cuts near any vertex whose window exceeds the limit).
fn junction_turn(a: &[Point], b: &[Point], half: f64) -> f64 {
    let la = polyline_length(a);
    let lb = polyline_length(b);
    let reach = 2.0 * half;
    let mut line = sub_polyline(a, (la - reach).max(0.0), la);
    let junction = polyline_length(&line);
    for p in sub_polyline(b, 0.0, reach.min(lb)) {
        if line.last().is_none_or(|&q| dist(p, q) > SAME) {
            line.push(p);
        }
    }
    let m = line.len();
    let mut s = Vec::with_capacity(m);
    let mut acc = 0.0;
    for i in 0..m {
        if i > 0 {
            acc += dist(line[i - 1], line[i]);
        }
        s.push(acc);
    }
    let mut turn = vec![0.0; m];
    for i in 1..m.saturating_sub(1) {
        if let (Some(u), Some(v)) = (direction(line[i - 1], line[i]), direction(line[i], line[i + 1])) {
            turn[i] = turn_angle(u, v);
        }
    }
    let window = windowed(&s, &turn, half, None);
    (0..m)
        .filter(|&i| (s[i] - junction).abs() <= half + 1e-12)
        .map(|i| window[i])
        .fold(0.0, |best: f64, w| if w.abs() > best.abs() { w } else { best })
}

/// A piece's points oriented so that they run into (`into` true) or out of its end `e`.
fn oriented(piece: &Piece, at_end: bool, into: bool) -> Vec<Point> {
    let mut pts = piece.points.clone();
    // Forward runs into the end and out of the start.
    if at_end != into {
        pts.reverse();
    }
    pts
}

/// Pairs piece ends, smoothest junction first; returns each end's partner.
fn match_ends(
    pieces: &[Piece],
    input: &[Path],
    forbidden: &HashSet<(usize, usize)>,
    opts: &Options,
) -> Vec<Option<usize>> {
    let mut matched = vec![None; pieces.len() * 2];
    let ends: Vec<GeomWithData<[f64; 2], usize>> = pieces
        .iter()
        .enumerate()
        .filter(|(_, p)| !p.closed && p.points.len() >= 2)
        .flat_map(|(i, p)| {
            [
                GeomWithData::new(p.points[0], end_id(i, false)),
                GeomWithData::new(p.points[p.points.len() - 1], end_id(i, true)),
            ]
        })
        .collect();
    let tree = RTree::bulk_load(ends.clone());
    let tol2 = opts.join_tolerance * opts.join_tolerance;
    let half = opts.turn_window / 2.0;
    let mut pairs: Vec<(f64, f64, usize, usize)> = Vec::new();
    for e in &ends {
        let ea = e.data;
        let pa = &pieces[ea / 2];
        for f in tree
            .nearest_neighbor_iter_with_distance_2(e.geom())
            .take_while(|(_, d2)| *d2 <= tol2)
            .take(MAX_NEIGHBOURS + 1)
            .map(|(f, _)| f)
        {
            let eb = f.data;
            if eb <= ea || forbidden.contains(&(ea, eb)) {
                continue;
            }
            let pb = &pieces[eb / 2];
            if ea / 2 == eb / 2 && polyline_length(&pa.points) <= 3.0 * opts.join_tolerance.max(SAME) {
                continue;
            }
            let (sa, sb) = (&input[pa.src], &input[pb.src]);
            if sa.color != sb.color
                || sa.cap != sb.cap
                || sa.role != sb.role
                || (sa.width - sb.width).abs() > 1e-9
            {
                continue;
            }
            let into = oriented(pa, ea % 2 == 1, true);
            let out = oriented(pb, eb % 2 == 1, false);
            let turn = junction_turn(&into, &out, half).abs();
            if turn <= opts.max_turn() {
                pairs.push((turn, dist(*e.geom(), *f.geom()), ea, eb));
            }
        }
    }
    pairs.sort_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then((a.2, a.3).cmp(&(b.2, b.3)))
    });
    for (_, _, a, b) in pairs {
        if matched[a].is_none() && matched[b].is_none() {
            matched[a] = Some(b);
            matched[b] = Some(a);
        }
    }
    matched
}

/// The chain of pieces through `start`, as (piece, reversed) in drawing order, and whether it is
/// a loop. `start` runs forward; pieces before it are prepended.
fn walk_chain(start: usize, matched: &[Option<usize>], visited: &mut [bool]) -> (Vec<(usize, bool)>, bool) {
    visited[start] = true;
    let mut forward = vec![(start, false)];
    // Walk out of start's end.
    let mut exit = end_id(start, true);
    let mut cyclic = false;
    while let Some(f) = matched[exit] {
        let q = f / 2;
        if q == start {
            cyclic = true;
            break;
        }
        if visited[q] {
            break;
        }
        visited[q] = true;
        let reversed = f % 2 == 1; // entered at its end
        forward.push((q, reversed));
        exit = end_id(q, !reversed);
    }
    if cyclic {
        return (forward, true);
    }
    // Walk back out of start's start.
    let mut backward = Vec::new();
    let mut exit = end_id(start, false);
    while let Some(f) = matched[exit] {
        let q = f / 2;
        if visited[q] {
            break;
        }
        visited[q] = true;
        // Entered at its start while walking backwards: in drawing order it runs reversed.
        let reversed = f % 2 == 0;
        backward.push((q, reversed));
        exit = end_id(q, reversed);
    }
    backward.reverse();
    backward.extend(forward);
    (backward, false)
}

/// The points of a chain, concatenated; a loop ends exactly at its first point.
fn chain_points(pieces: &[Piece], chain: &[(usize, bool)], cyclic: bool) -> Vec<Point> {
    let mut pts: Vec<Point> = Vec::new();
    for &(p, reversed) in chain {
        let mut part = pieces[p].points.clone();
        if reversed {
            part.reverse();
        }
        for q in part {
            if pts.last().is_none_or(|&l| dist(l, q) > SAME) {
                pts.push(q);
            }
        }
    }
    if cyclic && pts.len() >= 2 {
        let first = pts[0];
        let n = pts.len();
        if dist(pts[n - 1], first) <= SAME {
            pts[n - 1] = first;
        } else {
            pts.push(first);
        }
    }
    pts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color};
    use kurbo::BezPath;
    use serde_json::Value;
    use std::f64::consts::PI;

    const RED: Color = Color([0xd0, 0x30, 0x20]);

    fn stroke(id: &str, points: Vec<Point>) -> Path {
        Path::new(id, Role::Stroke, RED, Cap::Thin, 0.02, points)
    }

    fn closed(id: &str, mut points: Vec<Point>) -> Path {
        if points.first() != points.last() {
            points.push(points[0]);
        }
        let mut p = stroke(id, points);
        p.closed = true;
        p
    }

    fn doc_of(paths: Vec<Path>) -> Document {
        Document {
            paths,
            ..Document::default()
        }
    }

    fn run(paths: Vec<Path>) -> Outcome {
        split_corners(doc_of(paths), &Options::default()).unwrap()
    }

    fn ids(o: &Outcome) -> Vec<String> {
        o.doc.paths.iter().map(|p| p.id.clone()).collect()
    }

    /// Points along a segment every `step` metres (a finely flattened straight edge).
    fn densify(a: Point, b: Point, step: f64) -> Vec<Point> {
        let n = (dist(a, b) / step).ceil().max(1.0) as usize;
        (0..n)
            .map(|i| {
                let t = i as f64 / n as f64;
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
            })
            .collect()
    }

    fn polygon(corners: &[Point], step: f64) -> Vec<Point> {
        let mut pts = Vec::new();
        for i in 0..corners.len() {
            pts.extend(densify(corners[i], corners[(i + 1) % corners.len()], step));
        }
        pts.push(corners[0]);
        pts
    }

    /// A circle flattened the way svg2paths does it (kurbo, 2 mm tolerance).
    fn circle(c: Point, r: f64, from: f64, to: f64) -> Vec<Point> {
        let tol = 0.002;
        let step = 2.0 * (1.0 - tol / r).acos();
        let n = ((to - from) / step).ceil().max(1.0) as usize;
        (0..=n)
            .map(|i| {
                let a = from + (to - from) * i as f64 / n as f64;
                [c[0] + r * a.cos(), c[1] + r * a.sin()]
            })
            .collect()
    }

    fn flatten(path: &BezPath) -> Vec<Point> {
        let mut pts = Vec::new();
        kurbo::flatten(path.iter(), 0.002, |el| match el {
            kurbo::PathEl::MoveTo(p) | kurbo::PathEl::LineTo(p) => pts.push([p.x, p.y]),
            _ => {}
        });
        pts
    }

    #[test]
    fn defaults_follow_from_the_drone() {
        assert!((MIN_RADIUS - 0.125).abs() < 1e-12);
        assert!((MAX_TURN.to_degrees() - 22.918).abs() < 0.01);
        Options::default().check().unwrap();
    }

    #[test]
    fn a_closed_square_gives_four_open_sides() {
        let sq = polygon(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], 0.01);
        let o = run(vec![closed("p0", sq)]);
        assert_eq!(ids(&o), ["p0.1", "p0.2", "p0.3", "p0.4"]);
        for p in &o.doc.paths {
            assert!(!p.closed);
            assert!((p.length() - 1.0).abs() < 1e-9, "{}: {}", p.id, p.length());
            // each side is straight: its ends are one metre apart
            assert!((dist(p.start(), p.end()) - 1.0).abs() < 1e-9);
        }
        // opened at a corner: the first side starts at one of the square's corners
        let s = o.doc.paths[0].start();
        assert!(s[0].fract() == 0.0 && s[1].fract() == 0.0, "{s:?}");
        assert_eq!(o.stats.cuts, 4);
    }

    #[test]
    fn a_flattened_circle_stays_one_closed_path() {
        for r in [0.15, 0.5, 3.0] {
            let c = circle([1.0, 1.0], r, 0.0, 2.0 * PI);
            let mut c2 = c.clone();
            *c2.last_mut().unwrap() = c[0];
            let o = run(vec![closed("c", c2.clone())]);
            assert_eq!(ids(&o), ["c"], "r = {r}");
            assert!(o.doc.paths[0].closed);
            assert_eq!(o.doc.paths[0].points, c2);
        }
    }

    #[test]
    fn a_circle_tighter_than_the_drone_can_fly_is_cut_but_not_into_crumbs() {
        let mut c = circle([0.0, 0.0], 0.05, 0.0, 2.0 * PI);
        *c.last_mut().unwrap() = c[0];
        let o = run(vec![closed("c", c)]);
        assert!(!o.doc.paths.is_empty());
        for p in &o.doc.paths {
            assert!(p.length() >= MIN_LENGTH - 1e-9, "{}: {}", p.id, p.length());
        }
        let total: f64 = o.doc.paths.iter().map(Path::length).sum();
        assert!((total - 2.0 * PI * 0.05).abs() < 0.01, "{total}");
        assert_eq!(o.stats.dropped, 0);
        assert_eq!(o.stats.sharp_kept, 1);
        assert!(
            o.warnings.iter().any(|w| w.what.contains("round it off")),
            "{:?}",
            o.warnings
        );
    }

    #[test]
    fn an_s_of_smooth_beziers_stays_one_path() {
        let mut bp = BezPath::new();
        bp.move_to((0.0, 0.0));
        bp.curve_to((0.6, 0.0), (0.6, 0.5), (0.3, 0.5));
        bp.curve_to((0.0, 0.5), (0.0, 1.0), (0.6, 1.0));
        let pts = flatten(&bp);
        assert!(pts.len() > 10);
        let o = run(vec![stroke("s", pts.clone())]);
        assert_eq!(ids(&o), ["s"]);
        assert_eq!(o.doc.paths[0].points, pts);
    }

    #[test]
    fn a_polygon_with_tiny_bevels_is_cut_at_each_corner() {
        // A square whose corners are chamfered by 2 mm bevels: every vertex turns only 45 degrees,
        // far less than a right angle, yet each corner turns 90 degrees within 3 mm.
        let b = 0.002;
        let corners = [
            [b, 0.0],
            [1.0 - b, 0.0],
            [1.0, b],
            [1.0, 1.0 - b],
            [1.0 - b, 1.0],
            [b, 1.0],
            [0.0, 1.0 - b],
            [0.0, b],
        ];
        let pts = polygon(&corners, 0.01);
        let o = run(vec![closed("q", pts)]);
        assert_eq!(o.doc.paths.len(), 4, "{:?}", ids(&o));
        for p in &o.doc.paths {
            assert!(
                (p.length() - (1.0 - 2.0 * b + b * 2f64.sqrt())).abs() < 0.01,
                "{}",
                p.length()
            );
        }
    }

    #[test]
    fn a_gentle_kink_stays_and_a_sharp_one_splits() {
        for (deg, parts) in [(10.0_f64, 1), (20.0, 1), (30.0, 2), (120.0, 2)] {
            let a = deg.to_radians();
            let mut pts = densify([0.0, 0.0], [1.0, 0.0], 0.002);
            pts.extend(densify([1.0, 0.0], [1.0 + a.cos(), a.sin()], 0.002));
            pts.push([1.0 + a.cos(), a.sin()]);
            let o = run(vec![stroke("k", pts)]);
            assert_eq!(o.doc.paths.len(), parts, "{deg} degrees");
            if parts == 2 {
                assert_eq!(o.doc.paths[0].end(), [1.0, 0.0]);
                assert_eq!(ids(&o), ["k.1", "k.2"]);
            }
        }
    }

    #[test]
    fn a_corner_near_an_end_stays_with_a_warning_instead_of_making_a_crumb() {
        // An L whose short leg is 2 cm: cutting would leave a crumb shorter than min_length.
        let o = run(vec![stroke("l", vec![[0.0, 0.0], [1.0, 0.0], [1.0, 0.02]])]);
        assert_eq!(ids(&o), ["l"]);
        assert_eq!(o.doc.paths[0].points.len(), 3);
        assert_eq!(o.stats.sharp_kept, 1);
        assert_eq!(o.warnings.len(), 1);
        // with a long leg it is cut, and nothing is kept
        let o = run(vec![stroke("l", vec![[0.0, 0.0], [1.0, 0.0], [1.0, 0.2]])]);
        assert_eq!(ids(&o), ["l.1", "l.2"]);
        assert_eq!(o.stats.sharp_kept, 0);
    }

    #[test]
    fn arcs_that_continue_each_other_are_joined_into_a_closed_circle() {
        // Four quarter circles, one reversed, in shuffled order, with ends off by a millimetre.
        let r = 1.0;
        let q = |k: f64| circle([0.0, 0.0], r, k * PI / 2.0, (k + 1.0) * PI / 2.0);
        let mut a2 = q(2.0);
        a2.reverse();
        let mut a3 = q(3.0);
        a3[0][0] += 0.001;
        let o = run(vec![
            stroke("a0", q(0.0)),
            stroke("a2", a2),
            stroke("a1", q(1.0)),
            stroke("a3", a3),
        ]);
        assert_eq!(ids(&o), ["a0"]);
        let p = &o.doc.paths[0];
        assert!(p.closed);
        assert_eq!(p.start(), p.end());
        assert!((p.length() - 2.0 * PI * r).abs() < 0.01);
        let joined: Vec<&str> = p.joined.iter().map(String::as_str).collect();
        assert_eq!(joined.len(), 4);
        assert_eq!(joined[0], "a0");
        assert_eq!(o.stats.joins, 4);
    }

    #[test]
    fn strokes_meeting_at_a_corner_or_differing_in_colour_are_not_joined() {
        let a = stroke(
            "a",
            densify([0.0, 0.0], [1.0, 0.0], 0.01)
                .into_iter()
                .chain([[1.0, 0.0]])
                .collect(),
        );
        let b = stroke("b", vec![[1.0, 0.0], [1.0, 1.0]]);
        let mut c = stroke("c", vec![[0.0, 0.0], [-1.0, 0.0]]);
        c.color = Color::BLACK;
        let o = run(vec![a, b, c]);
        assert_eq!(ids(&o), ["a", "b", "c"]);
        // but a straight continuation of the same colour is joined, reversing it as needed
        let a = stroke("a", vec![[0.0, 0.0], [1.0, 0.0]]);
        let d = stroke("d", vec![[2.0, 0.0], [1.0, 0.0]]);
        let o = run(vec![a, d]);
        assert_eq!(ids(&o), ["a"]);
        assert_eq!(o.doc.paths[0].points, vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]);
    }

    #[test]
    fn a_joined_path_keeps_the_id_and_place_of_its_earliest_piece() {
        // "late" continues into "early" (its end meets early's start), but "early" comes first.
        let early = stroke("early", vec![[1.0, 0.0], [2.0, 0.0]]);
        let other = stroke("other", vec![[0.0, 5.0], [1.0, 5.0]]);
        let late = stroke("late", vec![[0.0, 0.0], [1.0, 0.0]]);
        let o = run(vec![early, other, late]);
        assert_eq!(ids(&o), ["early", "other"]);
        let p = &o.doc.paths[0];
        assert_eq!(p.points, vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]);
        assert_eq!(p.joined, ["late", "early"]);
    }

    #[test]
    fn short_paths_are_dropped_unless_joined_into_longer_ones() {
        let crumb = stroke("crumb", vec![[5.0, 5.0], [5.03, 5.0]]);
        let d1 = stroke("d1", vec![[0.0, 0.0], [0.03, 0.0]]);
        let d2 = stroke("d2", vec![[0.03, 0.0], [0.06, 0.0]]);
        let long = stroke("long", vec![[0.0, 2.0], [1.0, 2.0]]);
        let o = run(vec![crumb, d1, d2, long]);
        assert_eq!(ids(&o), ["d1", "long"]);
        assert!((o.doc.paths[0].length() - 0.06).abs() < 1e-12);
        assert_eq!(o.stats.dropped, 1);
        assert_eq!(o.warnings.len(), 1);
        assert!(
            o.warnings[0].what.contains("dropped 1 stroke path"),
            "{}",
            o.warnings[0]
        );
        assert!(o.warnings[0].what.contains("crumb"));
    }

    #[test]
    fn a_closed_path_with_one_corner_is_opened_there() {
        // A teardrop: a circle arc ending in a sharp point at (0, 1.5).
        let mut pts = vec![[0.0, 1.5]];
        let a0 = PI / 2.0 + 0.6;
        pts.extend(circle([0.0, 0.0], 1.0, a0, a0 + 2.0 * PI - 1.2));
        pts.push([0.0, 1.5]);
        // rotate so that the corner is in the middle of the point list
        let n = pts.len() - 1;
        let mut rot: Vec<Point> = pts[n / 2..n]
            .iter()
            .chain(pts[..=n / 2].iter())
            .copied()
            .collect();
        *rot.last_mut().unwrap() = rot[0];
        let o = run(vec![closed("t", rot)]);
        assert_eq!(ids(&o), ["t"]);
        let p = &o.doc.paths[0];
        assert!(!p.closed);
        assert_eq!(p.start(), [0.0, 1.5]);
        assert_eq!(p.end(), [0.0, 1.5]);
    }

    #[test]
    fn other_roles_regions_and_unknown_fields_pass_through() {
        let mut fill = Path::new(
            "f",
            Role::Fill,
            RED,
            Cap::Wide,
            0.1,
            vec![[0.0, 0.0], [0.01, 0.0]],
        );
        fill.extra.insert("tag".into(), Value::from(1));
        let mut s = stroke("s", vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
        s.extra.insert("brush".into(), Value::from("soft"));
        let o = run(vec![fill.clone(), s]);
        assert_eq!(ids(&o), ["f", "s.1", "s.2"]);
        assert_eq!(o.doc.paths[0], fill);
        assert_eq!(o.doc.paths[2].extra["brush"], "soft");
    }

    #[test]
    fn split_ids_skip_ids_already_taken_and_running_twice_changes_nothing() {
        let s = stroke("s", vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
        let t = stroke("s.1", vec![[5.0, 0.0], [6.0, 0.0]]);
        let o = run(vec![s, t]);
        assert_eq!(ids(&o), ["s.1.1", "s.2", "s.1"]);
        let again = split_corners(o.doc.clone(), &Options::default()).unwrap();
        assert_eq!(again.doc, o.doc);
    }

    #[test]
    fn a_second_run_does_not_rejoin_a_corner_the_first_one_cut() {
        // A 115 degree turn and, 1 cm on, a -100 degree one: the window at the first turn sums to
        // 15 degrees, but the window of a vertex 2 cm before it holds the 115 alone, so the line is
        // cut there. The sum across the junction alone (15 degrees) must not join it back.
        let (a, b) = (115f64.to_radians(), 15f64.to_radians());
        let v1 = [0.3, 0.0];
        let v2 = [v1[0] + 0.01 * a.cos(), 0.01 * a.sin()];
        let line = vec![
            [0.0, 0.0],
            [0.28, 0.0],
            v1,
            v2,
            [v2[0] + 0.3 * b.cos(), v2[1] + 0.3 * b.sin()],
        ];
        let o = run(vec![stroke("z", line)]);
        assert_eq!(ids(&o), ["z.1", "z.2"]);
        assert_eq!(o.doc.paths[0].end(), v1);
        let again = split_corners(o.doc.clone(), &Options::default()).unwrap();
        assert_eq!(again.doc, o.doc);
    }

    #[test]
    fn changed_paths_lose_their_leads_and_flights_are_dropped() {
        let mut s = stroke("s", vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
        s.lead_in = Some(vec![[-0.3, 0.0], [0.0, 0.0]]);
        let mut t = stroke("t", vec![[5.0, 0.0], [6.0, 0.0]]);
        t.lead_in = Some(vec![[4.7, 0.0], [5.0, 0.0]]);
        let mut d = doc_of(vec![s, t.clone()]);
        d.flights.push(crate::doc::Flight {
            paths: [0, 2],
            color: RED,
            paint_g: 1.0,
            time_s: 1.0,
            can: None,
            fresh_can: None,
            limit: None,
            extra: crate::doc::Extra::new(),
        });
        let o = split_corners(d, &Options::default()).unwrap();
        assert_eq!(ids(&o), ["s.1", "s.2", "t"]);
        assert!(o.doc.paths[0].lead_in.is_none());
        assert_eq!(o.doc.paths[2], t);
        assert!(o.doc.flights.is_empty());
        assert_eq!(o.warnings.len(), 2, "{:?}", o.warnings);
    }

    /// A random walk: `steps` of (length, turn) from the origin heading east.
    fn walk(steps: &[(f64, f64)]) -> Vec<Point> {
        let (mut p, mut a) = ([0.0, 0.0], 0.0_f64);
        let mut pts = vec![p];
        for &(len, turn) in steps {
            a += turn;
            p = [p[0] + len * a.cos(), p[1] + len * a.sin()];
            pts.push(p);
        }
        pts
    }

    proptest::proptest! {
        #[test]
        fn paint_is_kept_ids_are_unique_and_output_is_valid(
            walks in proptest::collection::vec(
                proptest::collection::vec((0.001f64..0.3, -2.5f64..2.5), 1..40), 1..8),
            close in proptest::collection::vec(proptest::bool::ANY, 8),
        ) {
            let paths: Vec<Path> = walks
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    let pts = walk(w);
                    if close[i] && pts.len() >= 3 { closed(&format!("p{i}"), pts) } else { stroke(&format!("p{i}"), pts) }
                })
                .collect();
            let total: f64 = paths.iter().map(Path::length).sum();
            let inputs: Vec<Point> = paths.iter().flat_map(|p| p.points.clone()).collect();
            let opts = Options { join_tolerance: 0.0, ..Options::default() };
            let o = split_corners(doc_of(paths), &opts).unwrap();
            crate::doc::validate(&o.doc).unwrap();
            let out: f64 = o.doc.paths.iter().map(Path::length).sum();
            proptest::prop_assert!((out + o.stats.dropped_length - total).abs() < 1e-6, "{} + {} vs {}", out, o.stats.dropped_length, total);
            for p in &o.doc.paths {
                proptest::prop_assert!(p.length() >= opts.min_length);
                for q in &p.points {
                    proptest::prop_assert!(inputs.contains(q), "{:?} is not an input point", q);
                }
            }
        }
    }

    #[test]
    fn windowed_turn_sums_within_the_window_and_wraps_on_loops() {
        let s = [0.0, 1.0, 2.0, 3.0];
        let t = [0.1, 0.2, 0.3, 0.4];
        let w = windowed(&s, &t, 1.0, None);
        assert!((w[0] - 0.3).abs() < 1e-12 && (w[1] - 0.6).abs() < 1e-12 && (w[3] - 0.7).abs() < 1e-12);
        let w = windowed(&s, &t, 1.0, Some(4.0));
        assert!((w[0] - 0.7).abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn bad_options_are_usage_errors() {
        let o = Options {
            max_turn: Some(f64::NAN),
            ..Options::default()
        };
        assert_eq!(split_corners(Document::default(), &o).unwrap_err().exit_code(), 2);
        let o = Options {
            min_length: -1.0,
            ..Options::default()
        };
        assert!(o.check().is_err());
    }

    #[test]
    fn many_touching_paths_stay_fast() {
        // 20k unit segments along a line, shuffled: one joined path, found without a quadratic scan.
        let n = 20_000;
        let mut paths: Vec<Path> = (0..n)
            .map(|i| {
                stroke(
                    &format!("p{i}"),
                    vec![[i as f64 * 0.1, 0.0], [(i + 1) as f64 * 0.1, 0.0]],
                )
            })
            .collect();
        paths.reverse();
        let o = run(paths);
        assert_eq!(o.doc.paths.len(), 1);
        assert!((o.doc.paths[0].length() - n as f64 * 0.1).abs() < 1e-6);
    }
}
