//! `score`: how well a paint log (from `sim`, or measured) matches the plan it was flying.
//!
//! Each paint sample (a centreline point with its width and colour) is matched to the nearest
//! segment of a plan path *of the same colour* (an [`rstar`] index of segments per colour;
//! wide-cap paint to the nearest wide-cap path of its colour first, so that a fill's paint is
//! not taken for its thin outline's); a
//! sample farther than [`Options::max_offset`] from every such path, or of a colour the plan
//! does not use, is overspray. For every path, from the samples matched to it:
//!
//! - `painted_length`: the union of the arc-length intervals between consecutive samples of one
//!   spray burst (samples less than [`Options::max_gap`] seconds apart), clipped to the path,
//!   leaving out a pair whose arc lengths differ by more than twice (their distance +
//!   `max_offset`): the seam of a closed path, a jump to another leg; `coverage` = painted
//!   length / path length.
//! - `cross_track`: the signed distance of the painted centreline from the path (positive to the
//!   left of the drawing direction): RMS, 95th percentile and maximum of its magnitude, and the
//!   mean (a constant offset shows as mean = ±RMS).
//! - `start_offset`: arc length of the first painted point from the path's start (positive: the
//!   paint started late; negative: it started before the start, measured along the first
//!   segment's line). `end_offset`: last painted point minus the path's length (negative: stopped
//!   short; positive: overshoot).
//! - `speed`: the speed of the paint spot between consecutive samples of a burst: mean, standard
//!   deviation and their ratio `cv` (0 = perfectly uniform, hence uniform line width).
//!
//! `overspray` counts unmatched samples and their painted length, and, rasterised at
//! [`Options::px_per_m`], the area painted outside the plan's painted area: plan paths and paint
//! samples alike with their cap's footprint ([`crate::footprint`]: round for the thin cap, the
//! wide cap's flat vertical fan as a bar), as the simulator paints them. Interior vertices: a sample nearest to a vertex is measured by its distance to it.
//! Paths with fewer than two points, or a plan without paths, are reported with zero coverage.

use crate::doc::paint_log::PaintSample;
use crate::doc::{Cap, Color, Document, Path};
use crate::error::{Error, Result};
use crate::render::raster::{Frame, mask_paint, mask_with, paint_samples, paths_mask};
use rstar::primitives::{GeomWithData, Line};
use rstar::{PointDistance, RTree};
use serde::Serialize;
use std::collections::HashMap;

/// Scoring options: `score`'s flags, their help and their defaults (written once, here).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct Options {
    /// Farthest a sample may be from a path of its colour and still count for it, metres.
    #[arg(long, value_name = "M", default_value = "0.1", value_parser = crate::args::positive_metres, allow_negative_numbers = true)]
    pub max_offset: f64,
    /// Longest time between two samples of one spray burst, seconds.
    #[arg(long, value_name = "S", default_value = "0.1", value_parser = crate::args::seconds, allow_negative_numbers = true)]
    pub max_gap: f64,
    /// Resolution of the area measurements, pixels per metre.
    #[arg(long, value_name = "N", default_value = "100", value_parser = crate::args::positive, allow_negative_numbers = true)]
    pub px_per_m: f64,
}

impl Default for Options {
    fn default() -> Self {
        crate::args::defaults()
    }
}

/// Statistics of the cross-track error, m.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct CrossTrack {
    /// Root mean square.
    pub rms: f64,
    /// 95th percentile of the magnitude.
    pub p95: f64,
    /// Largest magnitude.
    pub max: f64,
    /// Signed mean (positive: left of the drawing direction).
    pub mean: f64,
}

/// Statistics of the spot speed, m/s.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Speed {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// `std / mean` (0 when nothing moved).
    pub cv: f64,
}

/// The score of one plan path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathScore {
    /// Index in the plan's `paths`.
    pub index: usize,
    /// The path's id.
    pub id: String,
    /// Length of the painted part of the plan, m.
    pub length: f64,
    /// Length actually painted along it, m.
    pub painted_length: f64,
    /// `painted_length / length`.
    pub coverage: f64,
    /// Samples matched to this path.
    pub samples: usize,
    /// Cross-track error of the painted centreline.
    pub cross_track: CrossTrack,
    /// First painted arc length, m (None when nothing was painted).
    pub start_offset: Option<f64>,
    /// Last painted arc length minus the length, m.
    pub end_offset: Option<f64>,
    /// Spot speed.
    pub speed: Speed,
}

/// Paint that landed where the plan has none.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Overspray {
    /// Samples matched to no path.
    pub samples: usize,
    /// Length painted by them (consecutive unmatched samples of a burst), m.
    pub length: f64,
    /// Painted area outside the plan's painted area, m².
    pub area_m2: f64,
    /// Whole painted area, m².
    pub painted_area_m2: f64,
    /// The plan's painted area, m².
    pub plan_area_m2: f64,
    /// Plan area that was painted, m².
    pub covered_area_m2: f64,
    /// Resolution the areas were measured at, px/m: [`Options::px_per_m`], or lower when the
    /// plan and the paint together span more than 16384 pixels a side or 64 Mpx (a stray far
    /// sample).
    pub area_px_per_m: f64,
}

/// The whole score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// One entry per plan path, in plan order.
    pub paths: Vec<PathScore>,
    /// Paint off the plan.
    pub overspray: Overspray,
    /// Samples in the log.
    pub samples: usize,
    /// Samples matched to a path.
    pub matched: usize,
    /// Cross-track error over all matched samples.
    pub cross_track: CrossTrack,
    /// Sum of painted lengths / sum of lengths.
    pub coverage: f64,
    /// The valve's latency as the paint shows it (None without a path to fit it on).
    pub valve: Option<ValveFit>,
    /// Where the paint lands against where it was aimed (None without a matched sample).
    pub aim: Option<AimFit>,
}

/// Where the paint lands against the paths, one offset for the whole flight, a calibration for
/// the crew's drone (fly's `--aim-offset`): the wall-plane vector `o` that best explains every
/// matched sample's signed cross-track error `e` as `n . o` (`n` its segment's left normal),
/// least squares over the samples. Lines of one direction fix only the offset across them: a
/// direction the paths hardly cross ([`AIM_FIT_MIN_SHARE`]) gets 0, not noise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AimFit {
    /// Samples the fit rests on.
    pub samples: usize,
    /// The offset along the wall's x, m (positive: the paint lands to the right of its aim).
    pub x: f64,
    /// The offset along y, m (positive: above).
    pub y: f64,
}

/// An aim offset under this is not worth correcting, m (the noise of a flight's fit).
pub const AIM_FIT_TOLERANCE: f64 = 0.001;

/// Share of the samples' weight a direction must carry to be fitted ([`aim_fit`]).
pub const AIM_FIT_MIN_SHARE: f64 = 0.05;

/// Fits [`AimFit`] to samples' `(normal, signed error)` pairs.
pub fn aim_fit(pairs: &[([f64; 2], f64)]) -> Option<AimFit> {
    if pairs.is_empty() {
        return None;
    }
    // Normal equations of min sum (n.o - e)^2, solved along the eigenvectors of sum n n^T: a
    // direction the paths cross with under AIM_FIT_MIN_SHARE of the samples' weight is left at
    // 0 (lines a few degrees apart would otherwise turn a 1 mm difference between them into a
    // centimetre along them).
    let (mut a, mut b) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
    for (n, e) in pairs {
        for i in 0..2 {
            b[i] += n[i] * e;
            for j in 0..2 {
                a[i][j] += n[i] * n[j];
            }
        }
    }
    // The symmetric 2x2's eigenvalues and eigenvectors.
    let (p, q, r) = (a[0][0], a[0][1], a[1][1]);
    let mid = 0.5 * (p + r);
    let rad = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    let theta = 0.5 * (2.0 * q).atan2(p - r);
    let v1 = [theta.cos(), theta.sin()];
    let v2 = [-theta.sin(), theta.cos()];
    let floor = AIM_FIT_MIN_SHARE * pairs.len() as f64;
    let mut o = [0.0; 2];
    for (lam, v) in [(mid + rad, v1), (mid - rad, v2)] {
        if lam.is_finite() && lam > floor {
            let k = (v[0] * b[0] + v[1] * b[1]) / lam;
            o = [o[0] + k * v[0], o[1] + k * v[1]];
        }
    }
    if !(o[0].is_finite() && o[1].is_finite()) {
        return None;
    }
    Some(AimFit {
        samples: pairs.len(),
        x: o[0],
        y: o[1],
    })
}

/// The valve's latencies as the paint shows them, a calibration for the crew's unit: a path
/// painted `start_offset` late at `speed` opened `start_offset / speed` later than its plan
/// assumed, one that overshot by `end_offset` closed that much later. The medians over the
/// paths painted whole in one go (coverage >= 95%, both ends within 10 cm of the path's, with
/// `speed` and `spray`), so an interrupted or skipped path does not pull the fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValveFit {
    /// Paths the fit rests on.
    pub paths: usize,
    /// Mean start offset over them, m (positive: late).
    pub start_offset: f64,
    /// Mean end offset over them, m (positive: overshoot).
    pub end_offset: f64,
    /// The plan's opening latency (median over them), s.
    pub planned_open: f64,
    /// The plan's closing latency (median), s.
    pub planned_close: f64,
    /// The opening latency the paint shows (median), s.
    pub open: f64,
    /// The closing latency the paint shows (median), s.
    pub close: f64,
}

/// A fit differing from the plan by less than this is not worth re-planning for, s (5 mm at
/// 0.5 m/s, half the 1 cm the ends are held to; a flight's fit wanders by a few ms).
pub const VALVE_FIT_TOLERANCE: f64 = 0.010;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Fits [`ValveFit`] to the scored paths of `plan`.
pub fn valve_fit(plan: &Document, paths: &[PathScore]) -> Option<ValveFit> {
    let mut rows = Vec::new();
    for ps in paths {
        let path = &plan.paths[ps.index];
        let (Some(spray), Some(v), Some(a), Some(b)) =
            (&path.spray, path.speed, ps.start_offset, ps.end_offset)
        else {
            continue;
        };
        if v <= 0.0 || ps.coverage < 0.95 || a.abs() > 0.1 || b.abs() > 0.1 {
            continue;
        }
        let close = spray.close_latency.unwrap_or(spray.latency);
        rows.push([a, b, spray.latency, close, spray.latency + a / v, close + b / v]);
    }
    if rows.is_empty() {
        return None;
    }
    let n = rows.len() as f64;
    // Per path: start and end offsets, planned open and close latencies, fitted ones.
    let col = |k: usize| rows.iter().map(|r: &[f64; 6]| r[k]).collect::<Vec<f64>>();
    Some(ValveFit {
        paths: rows.len(),
        start_offset: col(0).iter().sum::<f64>() / n,
        end_offset: col(1).iter().sum::<f64>() / n,
        planned_open: median(col(2)),
        planned_close: median(col(3)),
        open: median(col(4)),
        close: median(col(5)),
    })
}

type Seg = GeomWithData<Line<[f64; 2]>, (usize, usize)>;

struct Matched {
    t: f64,
    s: f64,
    e: f64,
    p: [f64; 2],
}

/// Projects `p` on segment `k` of `path`: (arc length, signed offset, distance).
fn project(path: &Path, cum: &[f64], k: usize, p: [f64; 2]) -> (f64, f64, f64) {
    let a = path.points[k];
    let b = path.points[k + 1];
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if len < 1e-12 {
        let dist = ((p[0] - a[0]).powi(2) + (p[1] - a[1]).powi(2)).sqrt();
        return (cum[k], 0.0, dist);
    }
    let u = [d[0] / len, d[1] / len];
    let w = [p[0] - a[0], p[1] - a[1]];
    let along = w[0] * u[0] + w[1] * u[1];
    let cross = u[0] * w[1] - u[1] * w[0];
    let first = k == 0;
    let last = k + 2 == path.points.len();
    let lo = if first { f64::NEG_INFINITY } else { 0.0 };
    let hi = if last { f64::INFINITY } else { len };
    let c = along.clamp(lo, hi);
    // Distance to the (end-extended) segment; the sign is the side of the line.
    let q = [a[0] + u[0] * c, a[1] + u[1] * c];
    let dist = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
    let sign = if cross < 0.0 { -1.0 } else { 1.0 };
    (cum[k] + c, sign * dist, dist)
}

fn cross_track(es: &[f64]) -> CrossTrack {
    if es.is_empty() {
        return CrossTrack::default();
    }
    let n = es.len() as f64;
    let mut mags: Vec<f64> = es.iter().map(|e| e.abs()).collect();
    mags.sort_by(f64::total_cmp);
    // Nearest-rank percentile.
    let rank = ((0.95 * n).ceil() as usize).clamp(1, mags.len());
    CrossTrack {
        rms: (es.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        p95: mags[rank - 1],
        max: mags[mags.len() - 1],
        mean: es.iter().sum::<f64>() / n,
    }
}

fn speed(vs: &[f64]) -> Speed {
    if vs.is_empty() {
        return Speed::default();
    }
    let n = vs.len() as f64;
    let mean = vs.iter().sum::<f64>() / n;
    let std = (vs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    Speed {
        mean,
        std,
        cv: if mean > 1e-9 { std / mean } else { 0.0 },
    }
}

/// Length of the union of intervals.
fn union_length(mut iv: Vec<(f64, f64)>) -> f64 {
    iv.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut total = 0.0;
    let mut cur: Option<(f64, f64)> = None;
    for (a, b) in iv {
        match cur {
            Some((ca, cb)) if a <= cb => cur = Some((ca, cb.max(b))),
            Some((ca, cb)) => {
                total += cb - ca;
                cur = Some((a, b));
            }
            None => cur = Some((a, b)),
        }
    }
    if let Some((a, b)) = cur {
        total += b - a;
    }
    total
}

/// Scores `samples` against the plan's paths.
pub fn score(plan: &Document, samples: &[PaintSample], opts: &Options) -> Result<Report> {
    if !(opts.max_offset > 0.0 && opts.max_gap > 0.0 && opts.px_per_m > 0.0) {
        return Err(Error::Usage(
            "max offset, max gap and px per m must be > 0".into(),
        ));
    }
    let cums: Vec<Vec<f64>> = plan
        .paths
        .iter()
        .map(|p| {
            let mut c = vec![0.0];
            for w in p.points.windows(2) {
                let l = crate::geom::dist(w[0], w[1]);
                c.push(c[c.len() - 1] + l);
            }
            c
        })
        .collect();
    // An index per colour, and one of the wide-cap paths per colour: paint the log says is of
    // the wide cap is matched to the wide-cap paths of its colour first (a region's fill lines),
    // not to its thin outline 2 cm inside the edge, which a flight of the fill alone never
    // flew. Paint without a cap in the log reads as thin (a measured log cannot tell), so thin
    // paint is matched among all the paths of its colour, as is wide paint no wide path is
    // near.
    let mut wide: HashMap<Color, Vec<Seg>> = HashMap::new();
    let mut by_colour: HashMap<Color, Vec<Seg>> = HashMap::new();
    for (i, p) in plan.paths.iter().enumerate() {
        for (k, w) in p.points.windows(2).enumerate() {
            let seg = GeomWithData::new(Line::new(w[0], w[1]), (i, k));
            if p.cap == Cap::Wide {
                wide.entry(p.color).or_default().push(seg);
            }
            by_colour.entry(p.color).or_default().push(seg);
        }
    }
    let wide: HashMap<Color, RTree<Seg>> = wide.into_iter().map(|(c, v)| (c, RTree::bulk_load(v))).collect();
    let by_colour: HashMap<Color, RTree<Seg>> = by_colour
        .into_iter()
        .map(|(c, v)| (c, RTree::bulk_load(v)))
        .collect();
    let mut matched: Vec<Vec<Matched>> = (0..plan.paths.len()).map(|_| Vec::new()).collect();
    let mut over = Overspray::default();
    let mut prev_unmatched: Option<&PaintSample> = None;
    let mut all_e = Vec::new();
    let mut aim_pairs = Vec::new();
    let mut n_matched = 0;
    for s in samples {
        let p = [s.x, s.y];
        // The nearest segment by Euclidean distance within max_offset; its projection gives s
        // and e.
        let nearest = |t: &RTree<Seg>| {
            t.nearest_neighbor(&p).and_then(|seg| {
                let (i, k) = seg.data;
                if seg.geom().distance_2(&p) > opts.max_offset * opts.max_offset {
                    return None;
                }
                let (arc, e, _) = project(&plan.paths[i], &cums[i], k, p);
                let (a, b) = (plan.paths[i].points[k], plan.paths[i].points[k + 1]);
                let l = crate::geom::dist(a, b);
                let n = if l > 1e-12 {
                    [-(b[1] - a[1]) / l, (b[0] - a[0]) / l]
                } else {
                    [0.0, 0.0]
                };
                Some((i, arc, e, n))
            })
        };
        let hit = (s.cap == Cap::Wide)
            .then(|| wide.get(&s.color).and_then(nearest))
            .flatten()
            .or_else(|| by_colour.get(&s.color).and_then(nearest));
        match hit {
            Some((i, arc, e, n)) => {
                matched[i].push(Matched { t: s.t, s: arc, e, p });
                all_e.push(e);
                // Beyond the ends the error is partly along the path: left out of the aim.
                if arc > 0.0 && arc < cums[i][cums[i].len() - 1] {
                    aim_pairs.push((n, e));
                }
                n_matched += 1;
                prev_unmatched = None;
            }
            None => {
                over.samples += 1;
                if let Some(q) = prev_unmatched
                    && q.burst_continues(s, opts.max_gap)
                {
                    over.length += crate::geom::dist([q.x, q.y], p);
                }
                prev_unmatched = Some(s);
            }
        }
    }
    let mut scores = Vec::new();
    let (mut len_sum, mut painted_sum) = (0.0, 0.0);
    for (i, path) in plan.paths.iter().enumerate() {
        let length = cums[i][cums[i].len() - 1];
        // In the log's order (time order within a flight's log; appended flights' logs follow
        // one another, their clocks restarting: a pair across them is no burst).
        let m = std::mem::take(&mut matched[i]);
        let mut iv = Vec::new();
        let mut vs = Vec::new();
        for w in m.windows(2) {
            let dt = w[1].t - w[0].t;
            // Consecutive samples of one burst paint the arc between them, unless the arc jumps
            // far more than the spot moved: round the seam of a closed path, or across to
            // another leg of the same path.
            let chord = crate::geom::dist(w[0].p, w[1].p);
            if dt > 0.0 && dt <= opts.max_gap && (w[1].s - w[0].s).abs() <= 2.0 * (chord + opts.max_offset) {
                let (a, b) = (w[0].s.min(w[1].s), w[0].s.max(w[1].s));
                iv.push((a.max(0.0), b.min(length)));
                vs.push(chord / dt);
            }
        }
        iv.retain(|(a, b)| b > a);
        let painted = union_length(iv);
        let es: Vec<f64> = m.iter().map(|x| x.e).collect();
        let smin = m.iter().map(|x| x.s).reduce(f64::min);
        let smax = m.iter().map(|x| x.s).reduce(f64::max);
        len_sum += length;
        painted_sum += painted;
        scores.push(PathScore {
            index: i,
            id: path.id.clone(),
            length,
            painted_length: painted,
            coverage: if length > 0.0 { painted / length } else { 0.0 },
            samples: m.len(),
            cross_track: cross_track(&es),
            start_offset: smin,
            end_offset: smax.map(|s| s - length),
            speed: speed(&vs),
        });
    }
    areas(plan, samples, opts, &mut over);
    let valve = valve_fit(plan, &scores);
    Ok(Report {
        valve,
        aim: aim_fit(&aim_pairs),
        paths: scores,
        overspray: over,
        samples: samples.len(),
        matched: n_matched,
        cross_track: cross_track(&all_e),
        coverage: if len_sum > 0.0 { painted_sum / len_sum } else { 0.0 },
    })
}

/// Scores `samples` against the paths `picked` of `plan` alone (indices, as
/// [`crate::fly::select::pick`] gives them): one flight's paint against that flight, the rest
/// of the plan left out (paint on it is overspray). The report's path indices are the plan's.
pub fn score_paths(
    plan: &Document,
    picked: &[usize],
    samples: &[PaintSample],
    opts: &Options,
) -> Result<Report> {
    let mut sub = Document {
        wall: plan.wall.clone(),
        ..Document::default()
    };
    sub.paths = picked.iter().map(|&i| plan.paths[i].clone()).collect();
    let mut report = score(&sub, samples, opts)?;
    for ps in &mut report.paths {
        ps.index = picked[ps.index];
    }
    Ok(report)
}

/// Rasterised areas: painted, planned, covered and outside the plan, every sample and path with
/// its cap's footprint ([`crate::footprint`], as the simulator paints).
fn areas(plan: &Document, samples: &[PaintSample], opts: &Options, over: &mut Overspray) {
    let b_plan = plan.bounds();
    let b_paint = crate::doc::bounds_of(samples.iter().map(|s| [s.x, s.y]).collect::<Vec<_>>().iter());
    let bounds = match (b_plan, b_paint) {
        (Some(a), Some(b)) => [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])],
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => return,
    };
    let widest = plan
        .paths
        .iter()
        .map(|p| p.width)
        .chain(samples.iter().map(|s| 2.0 * s.footprint().reach()))
        .fold(0.0, f64::max);
    let frame = Frame::around(bounds, opts.px_per_m, widest + 0.01);
    over.area_px_per_m = frame.px_per_m;
    let px = 1.0 / (frame.px_per_m * frame.px_per_m);
    let plan_refs: Vec<&Path> = plan.paths.iter().filter(|p| p.points.len() >= 2).collect();
    let plan_mask = paths_mask(&frame, &plan_refs);
    let paint_mask = mask_with(&frame, |pm, _| {
        paint_samples(pm, &frame, samples, opts.max_gap, &|_| mask_paint())
    });
    over.area_m2 = paint_mask.and_not_count(&plan_mask) as f64 * px;
    over.painted_area_m2 = paint_mask.count() as f64 * px;
    over.plan_area_m2 = plan_mask.count() as f64 * px;
    over.covered_area_m2 = plan_mask.and_count(&paint_mask) as f64 * px;
}

/// Most path rows in [`Report::table`].
pub const TABLE_ROWS: usize = 40;

impl Report {
    /// A table for the terminal, one row per path (at most [`TABLE_ROWS`]: the least covered),
    /// then the totals.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<12} {:>8} {:>8} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>6}\n",
            "path", "length", "painted", "cover", "xt_rms", "xt_p95", "xt_max", "start", "end", "spd_cv"
        );
        let opt = |v: Option<f64>| {
            v.map_or("-".to_string(), |v| {
                let t = crate::show::fixed(v, 3);
                if t.starts_with('-') { t } else { format!("+{t}") }
            })
        };
        // Bounded: a big mural's thousands of paths would flood the terminal; the table shows
        // the TABLE_ROWS least covered (in plan order) and counts the rest (all are in the JSON).
        let mut hidden_floor = None;
        let shown: Vec<&PathScore> = if self.paths.len() > TABLE_ROWS {
            let mut order: Vec<usize> = (0..self.paths.len()).collect();
            order.sort_by(|&a, &b| {
                self.paths[a]
                    .coverage
                    .total_cmp(&self.paths[b].coverage)
                    .then(a.cmp(&b))
            });
            hidden_floor = Some(self.paths[order[TABLE_ROWS]].coverage);
            order.truncate(TABLE_ROWS);
            order.sort_unstable();
            order.iter().map(|&i| &self.paths[i]).collect()
        } else {
            self.paths.iter().collect()
        };
        for p in &shown {
            s.push_str(&format!(
                "{:<12} {:>8.3} {:>8.3} {:>5.0}% {:>8.4} {:>8.4} {:>8.4} {:>8} {:>8} {:>6.3}\n",
                p.id,
                p.length,
                p.painted_length,
                100.0 * p.coverage,
                p.cross_track.rms,
                p.cross_track.p95,
                p.cross_track.max,
                opt(p.start_offset),
                opt(p.end_offset),
                p.speed.cv
            ));
        }
        if let Some(floor) = hidden_floor {
            s.push_str(&format!(
                "... {} more paths, each at least {}% covered (the {TABLE_ROWS} least covered are \
                 shown; every path is in the JSON)\n",
                self.paths.len() - shown.len(),
                crate::show::fixed(100.0 * floor, 0)
            ));
        }
        s.push_str(&format!(
            "all: {} samples, {} on paths, coverage {:.0}%, cross-track rms {:.4} m, max {:.4} m\n",
            self.samples,
            self.matched,
            100.0 * self.coverage,
            self.cross_track.rms,
            self.cross_track.max
        ));
        s.push_str(&format!(
            "overspray: {} samples, {:.3} m, {:.4} m² outside the plan ({:.4} m² painted, {:.4} of {:.4} m² of the plan covered)",
            self.overspray.samples,
            self.overspray.length,
            self.overspray.area_m2,
            self.overspray.painted_area_m2,
            self.overspray.covered_area_m2,
            self.overspray.plan_area_m2
        ));
        if let Some(v) = &self.valve {
            // Rounded first, so that -0.4 mm reads +0, not -0.
            let mm = |m: f64| format!("{:+.0} mm", (m * 1000.0).round() + 0.0);
            s.push_str(&format!(
                "\nvalve: over {} whole paths paint started {} (late +) and stopped {} (long +) \
                 from the ends: the unit's latency looks like {:.3} s opening, {:.3} s closing \
                 (the plan assumed {:.3}, {:.3})",
                v.paths,
                mm(v.start_offset),
                mm(v.end_offset),
                v.open,
                v.close,
                v.planned_open,
                v.planned_close
            ));
            if (v.open - v.planned_open).abs() > VALVE_FIT_TOLERANCE
                || (v.close - v.planned_close).abs() > VALVE_FIT_TOLERANCE
            {
                s.push_str(&format!(
                    "; re-plan with plan-spray --latency {:.3} --close-latency {:.3}",
                    v.open, v.close
                ));
            }
        }
        if let Some(a) = &self.aim {
            let mm = |m: f64| format!("{:+.1}", (m * 1000.0 * 10.0).round() / 10.0 + 0.0);
            s.push_str(&format!(
                "\naim: over {} samples the paint landed {} mm along x (right +), {} mm along y (up +) from the paths",
                a.samples,
                mm(a.x),
                mm(a.y)
            ));
            if a.x.hypot(a.y) > AIM_FIT_TOLERANCE {
                s.push_str(&format!(
                    "; fly with --aim-offset {:.4},{:.4} (added to the flight's own)",
                    a.x, a.y
                ));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Role};

    #[test]
    fn two_flights_logs_appended_are_not_joined_into_one_burst() {
        let doc = plan(vec![Path::new(
            "a",
            Role::Stroke,
            Color([0, 0, 0]),
            Cap::Thin,
            0.02,
            vec![[0.0, 0.0], [3.0, 0.0]],
        )]);
        // The first flight paints 0..1 m, the second (its clock starting again) 2..3 m.
        let burst = |from: f64| {
            (0..=100).map(move |i| PaintSample {
                t: i as f64 * 0.02,
                x: from + i as f64 * 0.01,
                y: 0.0,
                width: 0.02,
                color: Color([0, 0, 0]),
                ..PaintSample::default()
            })
        };
        let log: Vec<PaintSample> = burst(0.0).chain(burst(2.0)).collect();
        let r = score(&doc, &log, &Options::default()).unwrap();
        let p = &r.paths[0];
        assert!((p.painted_length - 2.0).abs() < 1e-9, "{p:?}");
        assert_eq!((p.start_offset, p.end_offset), (Some(0.0), Some(0.0)));
    }

    #[test]
    fn the_valve_fit_reads_the_units_latency_from_where_paint_started_and_stopped() {
        let mut p = Path::new(
            "a",
            Role::Stroke,
            crate::doc::Color([0, 0, 0]),
            Cap::Thin,
            0.02,
            vec![[0.0, 0.0], [2.0, 0.0]],
        );
        p.speed = Some(0.5);
        p.spray = Some(crate::doc::Spray {
            on: 0.0,
            off: 2.0,
            latency: 0.15,
            close_latency: Some(0.12),
            extra: crate::doc::Extra::new(),
        });
        let mut q = p.clone();
        q.id = "b".into();
        let mut broken = p.clone();
        broken.id = "c".into();
        let doc = plan(vec![p, q, broken]);
        let row = |i: usize, a: f64, b: f64, coverage: f64| PathScore {
            index: i,
            id: doc.paths[i].id.clone(),
            length: 2.0,
            painted_length: 2.0 * coverage,
            coverage,
            samples: 100,
            cross_track: CrossTrack::default(),
            start_offset: Some(a),
            end_offset: Some(b),
            speed: Speed::default(),
        };
        // Paint started 20 mm late and overshot 10 mm at 0.5 m/s: 40 ms later opening, 20 ms
        // later closing; the half-painted third path is left out.
        let rows = [
            row(0, 0.02, 0.01, 0.99),
            row(1, 0.02, 0.01, 0.99),
            row(2, 0.5, -0.9, 0.3),
        ];
        let v = valve_fit(&doc, &rows).unwrap();
        assert_eq!(v.paths, 2);
        assert!(
            (v.open - 0.19).abs() < 1e-9 && (v.close - 0.14).abs() < 1e-9,
            "{v:?}"
        );
        assert!((v.planned_open - 0.15).abs() < 1e-12 && (v.planned_close - 0.12).abs() < 1e-12);
        let rep = Report {
            paths: rows.to_vec(),
            overspray: Overspray::default(),
            samples: 0,
            matched: 0,
            cross_track: CrossTrack::default(),
            coverage: 1.0,
            valve: Some(v),
            aim: None,
        };
        assert!(
            rep.table()
                .contains("re-plan with plan-spray --latency 0.190 --close-latency 0.140"),
            "{}",
            rep.table()
        );
        assert!(valve_fit(&doc, &rows[2..]).is_none(), "nothing whole to fit on");
    }

    fn plan(paths: Vec<Path>) -> Document {
        Document {
            paths,
            ..Document::default()
        }
    }

    fn red() -> Color {
        Color([200, 0, 0])
    }

    fn line(id: &str, pts: Vec<[f64; 2]>) -> Path {
        Path::new(id, Role::Stroke, red(), Cap::Thin, 0.04, pts)
    }

    /// Samples every `step` m along x from `x0` to `x1` at height `y`, at `v` m/s.
    fn samples(x0: f64, x1: f64, y: f64, step: f64, v: f64, color: Color) -> Vec<PaintSample> {
        let n = ((x1 - x0) / step).round() as usize;
        (0..=n)
            .map(|i| PaintSample {
                t: i as f64 * step / v,
                x: x0 + i as f64 * step,
                y,
                width: 0.04,
                color,
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn lines_a_few_degrees_apart_fix_the_offset_across_them_only() {
        // Two lines 5 degrees apart whose paint lies 2 and 3 mm to their left: solved in full
        // the difference would read as 11 mm along them; the fit keeps the well-seen direction.
        let a = 5f64.to_radians();
        let mut pairs = vec![([0.0, 1.0], 0.002); 500];
        pairs.extend(vec![([-a.sin(), a.cos()], 0.003); 500]);
        let f = aim_fit(&pairs).unwrap();
        assert!(f.x.abs() < 0.0005 && (f.y - 0.0025).abs() < 0.0003, "{f:?}");
    }

    #[test]
    fn the_aim_fit_reads_one_offset_from_lines_of_two_directions_and_leaves_an_unseen_one_at_zero() {
        // Paint landing 2 mm right and 3 mm above: a line along +x, one along -x, one up +y.
        let (dx, dy) = (0.002, 0.003);
        let doc = plan(vec![
            line("right", vec![[0.0, 0.0], [2.0, 0.0]]),
            line("left", vec![[2.0, 0.5], [0.0, 0.5]]),
            line("up", vec![[3.0, 0.0], [3.0, 1.0]]),
        ]);
        let mut log = samples(0.05, 1.95, dy, 0.01, 0.5, red());
        let mut back = samples(0.05, 1.95, 0.5 + dy, 0.01, 0.5, red());
        for p in back.iter_mut() {
            p.x = 2.0 - p.x + dx;
            p.t += 10.0;
        }
        for p in log.iter_mut() {
            p.x += dx;
        }
        let up: Vec<PaintSample> = samples(0.05, 0.95, 0.0, 0.01, 0.5, red())
            .into_iter()
            .map(|p| PaintSample {
                x: 3.0 + dx,
                y: p.x + dy,
                t: p.t + 20.0,
                ..p
            })
            .collect();
        let horizontal: Vec<PaintSample> = log.iter().chain(&back).cloned().collect();
        let all: Vec<PaintSample> = horizontal.iter().chain(&up).cloned().collect();
        let r = score(&doc, &all, &Options::default()).unwrap();
        let a = r.aim.clone().unwrap();
        assert!(a.samples <= all.len() && a.samples > all.len() * 9 / 10, "{a:?}");
        assert!((a.x - dx).abs() < 2e-5 && (a.y - dy).abs() < 2e-5, "{a:?}");
        assert!(
            r.table().contains("fly with --aim-offset 0.0020,0.0030"),
            "{}",
            r.table()
        );
        // Horizontal lines alone see only the offset across them: x stays 0.
        let r = score(&doc, &horizontal, &Options::default()).unwrap();
        let a = r.aim.unwrap();
        assert!(a.x.abs() < 1e-9 && (a.y - dy).abs() < 1e-5, "{a:?}");
        // Paint on its paths: no correction offered.
        let exact = samples(0.05, 1.95, 0.0, 0.01, 0.5, red());
        let r = score(&doc, &exact, &Options::default()).unwrap();
        assert!(r.aim.as_ref().unwrap().y.abs() < 1e-12);
        assert!(!r.table().contains("--aim-offset"), "{}", r.table());
        assert!(score(&doc, &[], &Options::default()).unwrap().aim.is_none());
    }

    #[test]
    fn a_constant_offset_and_trimmed_ends_are_measured_exactly() {
        let doc = plan(vec![line("p0", vec![[0.0, 0.0], [2.0, 0.0]])]);
        // 1 cm to the left (above, drawing towards +x), from x = 0.05 to x = 1.9, 0.5 m/s.
        let log = samples(0.05, 1.9, 0.01, 0.01, 0.5, red());
        let r = score(&doc, &log, &Options::default()).unwrap();
        let p = &r.paths[0];
        assert_eq!(p.samples, log.len());
        assert!((p.cross_track.rms - 0.01).abs() < 1e-9);
        assert!((p.cross_track.max - 0.01).abs() < 1e-9 && (p.cross_track.p95 - 0.01).abs() < 1e-9);
        assert!((p.cross_track.mean - 0.01).abs() < 1e-9, "left is positive");
        assert!((p.start_offset.unwrap() - 0.05).abs() < 1e-9);
        assert!((p.end_offset.unwrap() + 0.1).abs() < 1e-9);
        assert!((p.painted_length - 1.85).abs() < 1e-9);
        assert!((p.coverage - 1.85 / 2.0).abs() < 1e-9);
        assert!((p.speed.mean - 0.5).abs() < 1e-6 && p.speed.cv < 1e-6);
        assert_eq!(r.overspray.samples, 0);
    }

    #[test]
    fn overshoot_before_the_start_is_negative_and_after_the_end_positive() {
        let doc = plan(vec![line("p0", vec![[0.0, 0.0], [1.0, 0.0]])]);
        let log = samples(-0.04, 1.06, -0.02, 0.01, 0.5, red());
        let r = score(&doc, &log, &Options::default()).unwrap();
        let p = &r.paths[0];
        assert!((p.start_offset.unwrap() + 0.04).abs() < 1e-9);
        assert!((p.end_offset.unwrap() - 0.06).abs() < 1e-9);
        assert!((p.cross_track.mean + 0.02).abs() < 1e-9, "right is negative");
        assert!((p.painted_length - 1.0).abs() < 1e-9, "clipped to the path");
    }

    #[test]
    fn samples_go_to_the_nearest_path_of_their_colour_and_the_rest_is_overspray() {
        let blue = Color([0, 0, 200]);
        let mut b = line("b", vec![[0.0, 0.05], [1.0, 0.05]]);
        b.color = blue;
        let doc = plan(vec![line("r", vec![[0.0, 0.0], [1.0, 0.0]]), b]);
        // Red paint at y = 0.04 is nearer the blue path but belongs to the red one.
        let mut log = samples(0.0, 1.0, 0.04, 0.01, 0.5, red());
        // Green paint, and red paint far away: overspray.
        let far: Vec<PaintSample> = samples(0.0, 0.5, 1.0, 0.01, 0.5, red())
            .into_iter()
            .map(|mut s| {
                s.t += 100.0;
                s
            })
            .collect();
        let green: Vec<PaintSample> = samples(0.0, 0.2, 0.0, 0.01, 0.5, Color([0, 200, 0]))
            .into_iter()
            .map(|mut s| {
                s.t += 200.0;
                s
            })
            .collect();
        let n_over = far.len() + green.len();
        log.extend(far);
        log.extend(green);
        let r = score(&doc, &log, &Options::default()).unwrap();
        assert_eq!(r.paths[0].samples, 101);
        assert_eq!(r.paths[1].samples, 0);
        assert_eq!(r.paths[1].start_offset, None);
        assert!((r.paths[0].cross_track.mean - 0.04).abs() < 1e-9);
        assert_eq!(r.overspray.samples, n_over);
        assert!((r.overspray.length - 0.7).abs() < 1e-6, "{}", r.overspray.length);
        // Outside the plan: the far stroke (0.5 m x 4 cm plus round caps) and the 1 cm strip
        // between the red and blue paths that the red paint at y = 0.04 (2 cm half width) covers;
        // the green paint lies on the red path's area.
        let cap = std::f64::consts::PI * 0.02 * 0.02;
        let expect = 0.5 * 0.04 + cap + 1.0 * 0.01;
        assert!(
            (r.overspray.area_m2 - expect).abs() < 0.002,
            "{} vs {expect}",
            r.overspray.area_m2
        );
    }

    #[test]
    fn wide_cap_paint_goes_to_the_wide_paths_of_its_colour_not_a_nearer_thin_outline() {
        // A fill line and, 2 cm above it, the region's thin outline (infill's default); the
        // flight painted the fill only, its paint 1.5 cm above the line: nearer the outline.
        let mut fill = line("r0.0", vec![[0.0, 0.0], [1.0, 0.0]]);
        (fill.cap, fill.width, fill.role) = (Cap::Wide, 0.1, Role::Fill);
        let outline = line("r0.o0", vec![[0.0, 0.02], [1.0, 0.02]]);
        let doc = plan(vec![fill, outline]);
        let wide: Vec<PaintSample> = samples(0.0, 1.0, 0.015, 0.01, 0.4, red())
            .into_iter()
            .map(|s| PaintSample {
                cap: Cap::Wide,
                width: 0.1,
                ..s
            })
            .collect();
        let r = score(&doc, &wide, &Options::default()).unwrap();
        assert_eq!((r.paths[0].samples, r.paths[1].samples), (101, 0));
        assert!((r.paths[0].cross_track.rms - 0.015).abs() < 1e-9);
        // Paint without a cap (thin, as in a measured log) goes to the nearest path of its
        // colour, whatever its cap.
        let thin = samples(0.0, 1.0, 0.015, 0.01, 0.4, red());
        let r = score(&doc, &thin, &Options::default()).unwrap();
        assert_eq!((r.paths[0].samples, r.paths[1].samples), (0, 101));
        // Wide paint with no wide path of its colour near goes to the nearest path too.
        let only_outline = plan(vec![doc.paths[1].clone()]);
        let r = score(&only_outline, &wide, &Options::default()).unwrap();
        assert_eq!(r.paths[0].samples, 101);
    }

    #[test]
    fn corners_use_the_distance_to_the_vertex_and_speed_changes_show_in_cv() {
        let doc = plan(vec![line("l", vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])]);
        // Along the first leg at 1 cm below (right of the direction), alternating 0.4 and 0.6 m/s.
        let mut log = Vec::new();
        let mut t = 0.0;
        for i in 0..=50 {
            let x = i as f64 * 0.02;
            log.push(PaintSample {
                t,
                x,
                y: -0.01,
                width: 0.04,
                color: red(),
                ..Default::default()
            });
            t += if i % 2 == 0 { 0.02 / 0.4 } else { 0.02 / 0.6 };
        }
        let r = score(&doc, &log, &Options::default()).unwrap();
        let p = &r.paths[0];
        assert!((p.cross_track.max - 0.01).abs() < 1e-9);
        // Speeds 0.4 and 0.6 alternately: mean 0.5, std 0.1.
        assert!(
            (p.speed.mean - 0.5).abs() < 1e-3 && (p.speed.cv - 0.2).abs() < 1e-3,
            "{:?}",
            p.speed
        );
        assert!((p.length - 2.0).abs() < 1e-12);
        assert!((p.coverage - 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_sinusoidal_offset_has_its_known_rms_and_p95() {
        // Offset A sin(2 pi x / 0.5) over 2 m: 4 whole periods, 2000 samples.
        let a = 0.02;
        let doc = plan(vec![line("s", vec![[0.0, 0.0], [2.0, 0.0]])]);
        let log: Vec<PaintSample> = (0..2000)
            .map(|i| {
                let x = (i as f64 + 0.5) * 0.001;
                PaintSample {
                    t: x / 0.5,
                    x,
                    y: a * (std::f64::consts::TAU * x / 0.5).sin(),
                    width: 0.04,
                    color: red(),
                    ..Default::default()
                }
            })
            .collect();
        let r = score(&doc, &log, &Options::default()).unwrap();
        let ct = &r.paths[0].cross_track;
        assert!((ct.rms - a / 2f64.sqrt()).abs() < 1e-5, "{ct:?}");
        // |sin| of a uniform phase: P(|sin| <= q) = 2 asin(q) / pi, so p95 = sin(0.95 pi / 2).
        let p95 = a * (0.95 * std::f64::consts::FRAC_PI_2).sin();
        assert!((ct.p95 - p95).abs() < 2e-5, "{} vs {p95}", ct.p95);
        assert!((ct.max - a).abs() < 1e-6 && ct.mean.abs() < 1e-6);
    }

    #[test]
    fn painting_across_the_seam_of_a_closed_path_counts_only_what_was_painted() {
        // A 1 m square loop from (0, 0), anticlockwise; paint from arc 0.5 round the seam to
        // arc 0.3 (4.3 m of travel): 3.8 of its 4 m are painted.
        let sq = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
        let doc = plan(vec![line("sq", sq.clone())]);
        let at = |s: f64| {
            let s = s.rem_euclid(4.0);
            let k = (s.floor() as usize).min(3);
            let f = s - k as f64;
            let (a, b) = (sq[k], sq[k + 1]);
            [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f]
        };
        let log: Vec<PaintSample> = (0..=380)
            .map(|i| {
                let s = 0.5 + i as f64 * 0.01;
                let p = at(s);
                PaintSample {
                    t: s,
                    x: p[0],
                    y: p[1],
                    width: 0.04,
                    color: red(),
                    ..Default::default()
                }
            })
            .collect();
        let r = score(&doc, &log, &Options::default()).unwrap();
        let p = &r.paths[0];
        assert!(
            (p.painted_length - 3.8).abs() < 0.02,
            "painted {} m",
            p.painted_length
        );
        assert!(p.cross_track.max < 1e-9);
    }

    #[test]
    fn a_far_stray_sample_lowers_the_area_resolution_and_says_so() {
        let doc = plan(vec![line("p0", vec![[0.0, 0.0], [2.0, 0.0]])]);
        let mut log = samples(0.0, 2.0, 0.0, 0.01, 0.5, red());
        let r = score(&doc, &log, &Options::default()).unwrap();
        assert_eq!(r.overspray.area_px_per_m, 100.0);
        log.push(PaintSample {
            t: 100.0,
            x: 5000.0,
            y: 0.0,
            width: 0.04,
            color: red(),
            ..Default::default()
        });
        let r = score(&doc, &log, &Options::default()).unwrap();
        assert!(r.overspray.area_px_per_m < 4.0, "{}", r.overspray.area_px_per_m);
    }

    #[test]
    fn empty_inputs_score_zero_without_failing() {
        let r = score(&plan(vec![]), &[], &Options::default()).unwrap();
        assert!(r.paths.is_empty() && r.samples == 0 && r.coverage == 0.0);
        let doc = plan(vec![line("p", vec![[0.0, 0.0], [1.0, 0.0]])]);
        let r = score(&doc, &[], &Options::default()).unwrap();
        assert_eq!(r.paths[0].painted_length, 0.0);
        assert!(r.table().contains("p "));
    }
}
