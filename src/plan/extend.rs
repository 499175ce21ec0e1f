//! `extend-paths`: gives every path an unpainted run-up (`lead_in`) and run-out (`lead_out`)
//! along its end tangents, so that the drone reaches painting speed before the first point and
//! brakes after the last one.
//!
//! # Tangents
//! svg2paths writes dense polylines whose first segments may be millimetres long and noisy, so the
//! tangent at an end is the chord from the end point to the point `window` metres along the path
//! (default 3 cm; at most a quarter of the path's length, so that short or closed paths still get
//! a local direction). Closed paths are treated the same way at their seam: the lead-in continues
//! backward along the direction in which painting leaves the seam, the lead-out forward along the
//! direction in which it arrives.
//!
//! # The flyable area
//! Heights above ground are `y + wall.origin_height`. A lead must stay at or above `min_height`
//! above ground, and, when the wall's size is known, within `0 <= x <= wall.width` and below the
//! wall's top, `y + origin_height <= wall.height`. Without a `wall` block the ground is unknown:
//! leads are then not limited, and one warning says so. A lead that would leave this box runs straight
//! to the boundary and then bends along it (for the rest of its length, up to a corner); when it
//! meets the boundary nearly head-on it is shortened instead. Either way a warning names the
//! path. A path whose end is itself outside the box gets no lead at that end (with a warning).
//!
//! # Idempotence
//! Existing leads are replaced, so running the tool twice gives the same result. `length = 0`
//! removes the leads. `spray` trigger points are arc lengths along the whole flown line, lead-in
//! included, so they are dropped when a path's leads change (run `plan-spray` again).
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Path, Role, Wall};
//! use muralist::plan::extend::{Options, run};
//! let mut doc = Document::default();
//! doc.wall = Some(Wall { width: Some(10.0), height: Some(5.0), ..Wall::default() });
//! doc.paths.push(Path::new("p0", Role::Stroke, Color::BLACK, Cap::Thin, 0.02,
//!     vec![[1.0, 2.0], [2.0, 2.0]]));
//! let mut report = muralist::report::Collect::new();
//! let (out, stats) = run(doc, &Options::default(), &mut report).unwrap();
//! assert!(report.warnings.is_empty());
//! assert_eq!((stats.paths, stats.adjusted), (1, 0));
//! assert_eq!(out.paths[0].lead_in, Some(vec![[0.7, 2.0], [1.0, 2.0]]));
//! assert_eq!(out.paths[0].lead_out, Some(vec![[2.0, 2.0], [2.3, 2.0]]));
//! ```

use crate::args;
use crate::doc::{Document, Path, Point};
use crate::error::{Error, Result, Warning};
use crate::geom::polyline_length;
use crate::plan::Stage;
pub use crate::plan::lead::Area;
use crate::plan::lead::{Lead, lead, start_tangent};
use crate::report::Report;
use std::fmt;

/// Default lead length, metres.
pub const DEFAULT_LENGTH: f64 = 0.3;
/// Default lowest flying height above ground, metres (keeps the drone out of ground effect).
pub const DEFAULT_MIN_HEIGHT: f64 = 0.5;
/// Default arc length over which end tangents are estimated, metres.
pub const DEFAULT_WINDOW: f64 = 0.03;

/// How to extend: the `extend-paths` options, their flags and defaults (written once, here).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct Options {
    /// Lead length at each end, metres; 0 removes leads [default: 0.3, or v^2/(2a) with --speed and
    /// --accel].
    #[arg(long, value_name = "M", conflicts_with_all = ["speed", "accel"], value_parser = args::non_negative_metres)]
    pub length: Option<f64>,
    /// Painting speed to reach along the lead-in, m/s (needs --accel).
    #[arg(long, value_name = "M/S", requires = "accel", value_parser = args::positive)]
    pub speed: Option<f64>,
    /// Acceleration available along the lead, m/s^2 (needs --speed).
    #[arg(long, value_name = "M/S2", requires = "speed", value_parser = args::positive)]
    pub accel: Option<f64>,
    /// Lowest height above ground a lead may reach, metres.
    #[arg(long, value_name = "M", default_value_t = DEFAULT_MIN_HEIGHT, value_parser = args::metres,
          allow_negative_numbers = true)]
    pub min_height: f64,
    /// Arc length over which the end tangents are estimated, metres.
    #[arg(long, value_name = "M", default_value_t = DEFAULT_WINDOW, value_parser = args::positive_metres)]
    pub window: f64,
}

impl Default for Options {
    fn default() -> Self {
        args::defaults()
    }
}

impl Options {
    /// Options with leads of `length` metres and the other defaults.
    pub fn with_length(length: f64) -> Self {
        Options {
            length: Some(length),
            ..Options::default()
        }
    }

    /// The lead length, metres: `length`, else `speed^2 / (2 accel)`, else [`DEFAULT_LENGTH`].
    pub fn length(&self) -> f64 {
        match (self.length, self.speed, self.accel) {
            (Some(l), _, _) => l,
            (None, Some(v), Some(a)) => v * v / (2.0 * a),
            _ => DEFAULT_LENGTH,
        }
    }

    /// Checks that the options make sense; errors are usage errors.
    pub fn check(&self) -> Result<()> {
        match (self.length, self.speed, self.accel) {
            (None, Some(v), Some(a)) => {
                length_for(v, a)?;
            }
            (None, Some(_), None) | (None, None, Some(_)) => {
                return Err(Error::Usage("--speed and --accel go together".into()));
            }
            _ => {}
        }
        let length = self.length();
        if !(length.is_finite() && (0.0..1e3).contains(&length)) {
            return Err(Error::Usage(format!(
                "--length must be a number of metres >= 0 and under 1 km, found {length}"
            )));
        }
        if !(self.min_height.is_finite() && self.min_height.abs() < 1e4) {
            return Err(Error::Usage(format!(
                "--min-height must be a finite number of metres, found {}",
                self.min_height
            )));
        }
        if !(self.window.is_finite() && self.window > 0.0) {
            return Err(Error::Usage(format!(
                "--window must be a positive number of metres, found {}",
                self.window
            )));
        }
        Ok(())
    }
}

/// The `extend-paths` stage (see [`crate::plan::Stage`]).
pub struct ExtendPaths;

impl Stage for ExtendPaths {
    const NAME: &'static str = "extend-paths";
    type Options = Options;
    type Stats = Stats;

    fn check(opts: &Options) -> Result<()> {
        opts.check()
    }

    fn run(doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
        run(doc, opts, report)
    }
}

/// What [`run`] did, for the summary line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Paths given leads.
    pub paths: usize,
    /// Lead length asked for, metres.
    pub length: f64,
    /// Paths with a lead bent, shortened or left out to stay in the flyable area.
    pub adjusted: usize,
    /// Paths whose spray trigger points were dropped because their leads changed.
    pub sprays_dropped: usize,
}

impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} path(s) given {:.3} m leads ({} path(s) adjusted)",
            self.paths, self.length, self.adjusted
        )
    }
}

/// The lead length that brings the drone from rest to `speed` (m/s) at `accel` (m/s^2):
/// `v^2 / (2 a)`, metres.
pub fn length_for(speed: f64, accel: f64) -> Result<f64> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(Error::Usage(format!(
            "--speed must be a positive number of m/s, found {speed}"
        )));
    }
    if !(accel.is_finite() && accel > 0.0) {
        return Err(Error::Usage(format!(
            "--accel must be a positive number of m/s^2, found {accel}"
        )));
    }
    Ok(speed * speed / (2.0 * accel))
}

/// Adds leads to every path of `doc` (see the module docs); warnings go to `report`, whose
/// progress advances per path.
pub fn run(mut doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
    opts.check()?;
    let length = opts.length();
    let mut stats = Stats {
        paths: doc.paths.len(),
        length,
        ..Stats::default()
    };
    let area = match Area::of(&doc, opts.min_height) {
        Some(a) => a,
        None => {
            if !doc.paths.is_empty() && length > 0.0 {
                report.warn(Warning::new(
                    "wall",
                    "no wall block: leads are not checked against the ground or the wall's edges",
                ));
            }
            Area::UNLIMITED
        }
    };
    report.start("extending paths", doc.paths.len() as u64);
    for (i, p) in doc.paths.iter_mut().enumerate() {
        let before = (p.lead_in.clone(), p.lead_out.clone());
        let mut adjusted = false;
        extend_path(p, length, opts.window, &area, &mut |w: Warning| {
            adjusted = true;
            report.warn(w);
        })
        .map_err(|what| Error::invalid(format!("paths[{i}]"), format!("path {}: {what}", p.id)))?;
        stats.adjusted += usize::from(adjusted);
        if p.spray.is_some() && (p.lead_in.clone(), p.lead_out.clone()) != before {
            p.spray = None;
            stats.sprays_dropped += 1;
        }
        report.advance(1);
    }
    report.finish();
    if stats.sprays_dropped > 0 {
        report.warn(Warning::new(
            "",
            format!(
                "dropped the spray trigger points of {} paths whose leads changed; run plan-spray again",
                stats.sprays_dropped
            ),
        ));
    }
    Ok((doc, stats))
}

/// Replaces one path's leads; the error says what is wrong with the path.
fn extend_path(
    p: &mut Path,
    length: f64,
    window: f64,
    area: &Area,
    warn: &mut dyn FnMut(Warning),
) -> Result<(), String> {
    let mut back: Vec<Point> = p.points.clone();
    back.reverse();
    let (Some(t0), Some(t1)) = (start_tangent(&p.points, window), start_tangent(&back, window)) else {
        return Err("has zero length: it paints nothing and has no direction for a lead".into());
    };
    if length == 0.0 {
        p.lead_in = None;
        p.lead_out = None;
        return Ok(());
    }
    let outcome = lead(p.start(), [-t0[0], -t0[1]], length, area);
    let out_outcome = lead(p.end(), [-t1[0], -t1[1]], length, area);
    if outcome == Lead::Outside && out_outcome == Lead::Outside {
        warn(Warning::new(
            &p.id,
            "both ends are outside the flyable area: no leads",
        ));
        p.lead_in = None;
        p.lead_out = None;
        return Ok(());
    }
    let lead_in = settle(outcome, &p.id, "lead_in", length, warn).map(|mut pts| {
        pts.reverse();
        pts
    });
    // t1 points backward along the path from its end; the lead-out goes the other way.
    let lead_out = settle(out_outcome, &p.id, "lead_out", length, warn);
    p.lead_in = lead_in;
    p.lead_out = lead_out;
    Ok(())
}

/// The points of a lead, pushing a warning when it was not the full straight one.
fn settle(
    outcome: Lead,
    id: &str,
    which: &str,
    len: f64,
    warn: &mut dyn FnMut(Warning),
) -> Option<Vec<Point>> {
    let mut w = |what: String, kind: &str| warn(Warning::new(id, format!("{which} {what}")).of_kind(kind));
    match outcome {
        Lead::Full(pts) => Some(pts),
        Lead::Bent(pts, limit) => {
            w(
                format!("bent along {} to stay in the flyable area", limit.describe()),
                "lead bent along the edge of the flyable area",
            );
            Some(pts)
        }
        Lead::Short(pts, limit) => {
            let l = polyline_length(&pts);
            w(
                format!(
                    "shortened from {len:.3} m to {l:.3} m: it would cross {}",
                    limit.describe()
                ),
                "lead shortened at the edge of the flyable area",
            );
            Some(pts)
        }
        Lead::None(limit) => {
            w(
                format!("left out: the path ends on {}", limit.describe()),
                "lead left out: the path ends on the edge of the flyable area",
            );
            None
        }
        Lead::Outside => {
            w(
                "left out: the path's end is outside the flyable area".to_string(),
                "lead left out: the path's end is outside the flyable area",
            );
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Role, Wall};
    use crate::geom::direction;

    fn path(points: Vec<Point>) -> Path {
        Path::new("p7", Role::Stroke, Color::BLACK, Cap::Thin, 0.02, points)
    }

    fn doc_with(paths: Vec<Path>, wall: Option<Wall>) -> Document {
        Document {
            paths,
            wall,
            ..Document::default()
        }
    }

    /// A wall block with the origin on the ground and no known size.
    fn ground() -> Option<Wall> {
        Some(Wall::default())
    }

    fn go(doc: Document, opts: &Options) -> (Document, Vec<Warning>) {
        let mut c = crate::report::Collect::new();
        let (doc, _) = run(doc, opts, &mut c).unwrap();
        (doc, c.warnings)
    }

    fn close(a: Point, b: Point) -> bool {
        (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9
    }

    #[test]
    fn tangent_ignores_millimetre_noise_at_the_start() {
        // A dense line along +x with a 1 mm kink in its first 2 mm.
        let mut pts = vec![[0.0, 2.0], [0.001, 2.001], [0.002, 2.0]];
        pts.extend((1..=100).map(|i| [0.002 + i as f64 * 0.01, 2.0]));
        let (d, _) = go(doc_with(vec![path(pts)], None), &Options::default());
        let lead = d.paths[0].lead_in.clone().unwrap();
        let dir = direction(lead[0], lead[1]).unwrap();
        assert!(dir[0] > 0.999, "{dir:?}");
        assert!(close(*lead.last().unwrap(), [0.0, 2.0]));
        assert!((polyline_length(&lead) - 0.3).abs() < 1e-9);
    }

    #[test]
    fn running_twice_gives_the_same_document() {
        let d = doc_with(vec![path(vec![[0.0, 1.0], [1.0, 1.5], [2.0, 1.0]])], None);
        let (once, _) = go(d, &Options::default());
        let (twice, _) = go(once.clone(), &Options::default());
        assert_eq!(once, twice);
        let (none, _) = go(
            twice,
            &Options {
                length: Some(0.0),
                ..Options::default()
            },
        );
        assert!(none.paths[0].lead_in.is_none() && none.paths[0].lead_out.is_none());
    }

    #[test]
    fn a_downward_lead_bends_along_the_minimum_height() {
        // Vertical stroke painted upward from 0.6 m above ground: the lead-in would reach 0.3 m.
        let p = path(vec![[1.0, 0.6], [1.0, 2.0]]);
        let (d, w) = go(doc_with(vec![p], ground()), &Options::default());
        let lead = d.paths[0].lead_in.clone().unwrap();
        // Straight down is head-on: shortened to the 0.5 m line.
        assert!(close(lead[0], [1.0, 0.5]), "{lead:?}");
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].at, "p7");
        assert!(w[0].what.contains("minimum height"), "{}", w[0].what);

        // A slanted stroke: straight to the limit, then along it.
        let p = path(vec![[1.0, 0.6], [2.0, 1.6]]);
        let (d, w) = go(doc_with(vec![p], ground()), &Options::default());
        let lead = d.paths[0].lead_in.clone().unwrap();
        assert_eq!(lead.len(), 3);
        assert!(lead.iter().all(|q| q[1] >= 0.5 - 1e-9));
        assert!((polyline_length(&lead) - 0.3).abs() < 1e-9);
        assert!(lead[0][0] < lead[1][0], "bends further left: {lead:?}");
        assert!(w[0].what.contains("bent"));
    }

    #[test]
    fn wall_edges_and_origin_height_limit_the_leads() {
        let wall = Wall {
            width: Some(5.0),
            height: Some(4.0),
            origin_height: 1.0,
            ..Wall::default()
        };
        // Horizontal stroke from x = 0.1 to 4.8 at y = 1 (2 m above ground).
        let p = path(vec![[0.1, 1.0], [4.8, 1.0]]);
        let (d, w) = go(doc_with(vec![p], Some(wall.clone())), &Options::default());
        let (li, lo) = (
            d.paths[0].lead_in.clone().unwrap(),
            d.paths[0].lead_out.clone().unwrap(),
        );
        assert!(
            close(li[0], [0.0, 1.0]) && close(*lo.last().unwrap(), [5.0, 1.0]),
            "{li:?} {lo:?}"
        );
        assert_eq!(w.len(), 2);
        // Origin 1 m above ground: y = -0.4 is 0.6 m up, fine; the wall top is y = 3.
        let p = path(vec![[2.0, -0.4], [2.0, 2.9]]);
        let (d, w) = go(doc_with(vec![p], Some(wall)), &Options::default());
        assert!(close(d.paths[0].lead_in.clone().unwrap()[0], [2.0, -0.5]));
        assert!(close(
            *d.paths[0].lead_out.clone().unwrap().last().unwrap(),
            [2.0, 3.0]
        ));
        assert_eq!(w.len(), 2, "{w:?}");
    }

    #[test]
    fn closed_paths_lead_along_the_seam_tangents() {
        let sq = vec![[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0], [1.0, 1.0]];
        let mut p = path(sq);
        p.closed = true;
        let (d, _) = go(doc_with(vec![p], None), &Options::default());
        // Leaves the seam along +x, arrives along -y.
        assert_eq!(d.paths[0].lead_in, Some(vec![[0.7, 1.0], [1.0, 1.0]]));
        let lo = d.paths[0].lead_out.clone().unwrap();
        assert!(close(lo[1], [1.0, 0.7]), "{lo:?}");
        crate::doc::validate(&d).unwrap();
    }

    #[test]
    fn zero_length_paths_are_bad_input() {
        let d = doc_with(vec![path(vec![[1.0, 1.0], [1.0, 1.0]])], None);
        let e = run(d, &Options::default(), &mut crate::report::Quiet).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string().starts_with("paths[0]: path p7: has zero length"),
            "{e}"
        );
    }

    #[test]
    fn ends_outside_the_area_get_no_lead() {
        let p = path(vec![[1.0, 0.1], [1.0, 2.0]]);
        let (d, w) = go(doc_with(vec![p], ground()), &Options::default());
        assert!(d.paths[0].lead_in.is_none());
        assert!(d.paths[0].lead_out.is_some());
        assert!(w[0].what.contains("outside"));
        let p = path(vec![[1.0, 0.1], [1.0, 0.2]]);
        let (d, w) = go(doc_with(vec![p], ground()), &Options::default());
        assert!(d.paths[0].lead_in.is_none() && d.paths[0].lead_out.is_none());
        assert_eq!(w.len(), 1, "one warning for both ends: {w:?}");
    }

    #[test]
    fn without_a_wall_leads_are_unlimited_and_one_warning_says_so() {
        let paths = vec![
            path(vec![[1.0, 0.1], [1.0, 2.0]]),
            path(vec![[1.0, -5.0], [1.0, -4.0]]),
        ];
        let mut paths = paths;
        paths[1].id = "p8".into();
        let (d, w) = go(doc_with(paths, None), &Options::default());
        assert!(
            d.paths
                .iter()
                .all(|p| p.lead_in.is_some() && p.lead_out.is_some())
        );
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].at, "wall");
    }

    #[test]
    fn length_from_speed_and_acceleration() {
        assert!((length_for(1.0, 2.0).unwrap() - 0.25).abs() < 1e-12);
        assert!(length_for(0.0, 2.0).is_err());
    }
}
