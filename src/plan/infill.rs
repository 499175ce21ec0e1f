//! `infill`: turns every region into parallel `fill` lines painted with the wide cap.
//!
//! # The lines
//! The region's rings are rotated by `-angle` so that the hatch direction is horizontal, and
//! scanlines are laid across their bounding box, `spacing` apart at most (the default spacing is
//! the cap width times `1 - overlap`). The first and last scanline sit half a cap width inside the
//! bounding box, so that flat tops and bottoms are painted up to their edge and not past it; the
//! lines in between are spread evenly. Along each scanline the crossings with the ring edges are
//! found with a sweep (edges sorted by their lower end, an active list updated line by line), so
//! the cost is `O(E log E + C)` for `E` edges and `C` crossings.
//!
//! # Inside and outside
//! Every edge crossing counts with its direction (+1 upward, -1 downward); crossings are sorted
//! along the line and accumulated into a winding number. `nonzero` is inside where the winding
//! number is not zero, `evenodd` where it is odd, exactly as SVG does, so self-intersecting rings
//! are fine. An edge counts on a scanline when `min(y0, y1) <= y < max(y0, y1)` (half-open), so a
//! vertex exactly on a scanline is counted once for an edge pair that passes through it and zero
//! or two times for a local extremum; horizontal edges never count. Rings without area (all their
//! points on one line) contribute nothing and are reported; a region with no other ring is bad
//! input.
//!
//! Inside spans separated by less than `min_gap` are joined and inside spans shorter than
//! `min_gap` are dropped, so slivers and near-coincident crossings make no stray dots.
//!
//! # The footprint: a flat vertical fan
//! The wide cap is a flat vertical fan ([`crate::footprint`], the model the simulator, `score`
//! and the rasteriser share): its footprint is a vertical bar `cap_width` long and a few
//! millimetres thick (6 mm for the 10 cm fan). Moved sideways it paints a band `cap_width` tall
//! with straight ends; the defaults follow from that footprint:
//! - **hatch angle** 0: horizontal lines, across the fan, the only direction in which it paints
//!   its full width. `--angle a` lays the lines at `a`, but the fan stays vertical (the drone
//!   cannot roll its can), so each line paints only `cap_width cos(a) + thickness sin(a)` across
//!   its motion; the default spacing shrinks with it (more lines), and angles beyond ±60° (less
//!   than half the width) are refused.
//! - **spacing** that band times `1 - overlap`;
//! - **end inset** half the fan's thickness along the line (`thickness / (2 cos(a))`, 3 mm for
//!   horizontal lines): the straight ends then stop on a vertical boundary. (A round footprint
//!   would want half a cap width, which under the fan left the left and right edges of every
//!   region unpainted.)
//!
//! # Slanted edges
//! A line paints a band, but its span is found at one height: where the boundary is slanted, the
//! band's end would poke out on one side of the line and fall short on the other (a staircase
//! along the edge). A line's span is therefore the intersection of the spans at its own height
//! and at `band` above and below it, by default half the band width (less 0.1 mm, so that a flat
//! top or bottom half a band from the line is still inside): no part of its band is let out of
//! the region, and the staircase it leaves inside is painted by the outline (below) and the
//! detail lines. (Until 2026-12-23 `band` was `(band width - spacing) / 2`, balancing gaps and
//! overspill: 65% of every 10th simple-icon at 4 m met both goals, >= 98% covered and <= 2%
//! outside; now 98%, docs/benchmarks.md.)
//!
//! A span left shorter than `min_length` after the inset is painted with a centred line of
//! `min_length` when it is at least `thin` wide (0.8 cap widths by default: some paint lands
//! outside such narrow parts, in exchange for covering them) and at least `min_length` long (so
//! the line never reaches past the span), and dropped otherwise: parts of a region narrower than
//! that are not painted.
//!
//! # Detail the fan cannot paint
//! What the wide lines leave (parts narrower than the fan, the staircase along slanted edges,
//! corners) is painted with the thin cap's round disc ([`detail_lines`]): lines parallel to the
//! hatch, `thin cap x (1 - overlap)` apart, each placed from what is left on the sub-scanlines it
//! answers for, its ends where one more millimetre would paint half as much outside the region
//! as it covers (paint outside weighs twice a miss). The same sub-scanlines measure each region's painted share for the `--min-coverage`
//! warning. All of it is span arithmetic along 5 mm sub-scanlines: linear in the outline and the
//! region's height, not its area.
//!
//! # Order and ids
//! The spans of consecutive scanlines are grouped into monotone *columns* (a boustrophedon cell
//! decomposition): a span continues the column of the span below when each overlaps only the
//! other; where a concave shape splits or merges scanlines, columns end and new ones begin. Each
//! column is flown bottom to top, alternating direction line by line; the next column is the one
//! whose first line starts nearest to where the last one ended (an `rstar` nearest-neighbour
//! query). Lines of region `r3` get ids `r3.0`, `r3.1`, ... in that order, role `fill`, cap
//! `wide`, width the cap width. Unless `--no-outline`, each region also gets thin-cap strokes
//! along its boundary, the thin cap's width at the standoff (4 cm) and offset inward by half of
//! it, so that they paint up to the boundary and not past it (the boundary is first normalised
//! by its fill rule with `i_overlay`), painted after the fill: one closed stroke `r3.o0`, `r3.o1`,
//! ... per ring, or, where a ring has sharp corners, the pieces `split-corners` (at its
//! defaults) would cut it into, `r3.o0.1`, `r3.o0.2`, ..., since the drone cannot turn a corner
//! at its constant speed.
//!
//! All fill and outline paths are placed before the document's existing paths (fills go under
//! strokes); the regions are removed. Existing `flights` refer to path indices that move, so they
//! are dropped with a warning.
//!
//! ```
//! use muralist::doc::{Color, Document, FillRule, Region};
//! use muralist::plan::infill::{Options, run};
//! use muralist::report::Collect;
//! let mut doc = Document::default();
//! doc.regions.push(Region::new("r0", Color::BLACK, FillRule::Nonzero,
//!     vec![vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]]));
//! let (out, stats) = run(doc, &Options::default(), &mut Collect::new()).unwrap();
//! assert_eq!(stats.paths, 23);
//! assert!(out.regions.is_empty());
//! // 1 m tall, 0.1 m fan, 0.05 m spacing: 19 lines from y = 0.05 to 0.95, their straight ends
//! // half the fan's thickness (3 mm) inside; then the outline, 2 cm inside the edge, in four
//! // pieces, one a side (cut at the corners).
//! assert_eq!(out.paths.len(), 23);
//! assert_eq!(out.paths[0].id, "r0.0");
//! assert_eq!(out.paths[19].id, "r0.o0.1");
//! assert_eq!(out.paths[22].id, "r0.o0.4");
//! let [a, b] = [out.paths[0].points[0], out.paths[0].points[1]];
//! assert!((a[0] - 0.003).abs() < 1e-4 && (b[0] - 0.997).abs() < 1e-4 && a[1] == 0.05);
//! ```

use crate::args;
use crate::doc::{Cap, Document, FillRule, Path, Point, Region, Role};
use crate::error::{Error, Result, Warning};
use crate::footprint::Footprint;
use crate::plan::Stage;
use crate::report::Report;
use rstar::RTree;
use rstar::primitives::GeomWithData;
use std::collections::HashSet;
use std::fmt;

/// Default wide-cap spray width, metres: the seed's flat fan at the plans' standoff
/// ([`crate::footprint::Caps::SEED`] at [`crate::footprint::STANDOFF`]).
pub const DEFAULT_CAP_WIDTH: f64 = 0.10;
/// Default overlap of neighbouring lines, as a fraction of the cap width: each pass half covers
/// the last, the usual rule for an even spray coat (and it halves the staircase at slanted edges).
pub const DEFAULT_OVERLAP: f64 = 0.5;
/// Default narrowest span still painted (with a short centred line), as a fraction of the cap
/// width (measured on the corpus, see docs/benchmarks.md: it trades some paint outside narrow
/// parts for their coverage).
pub const DEFAULT_THIN: f64 = 0.8;
/// How far inside half the band width the default span intersection stays, metres.
const BAND_MARGIN: f64 = 1e-4;
/// Default gap under which crossings are merged, metres.
pub const DEFAULT_MIN_GAP: f64 = 0.005;
/// Default shortest fill line kept, metres.
pub const DEFAULT_MIN_LENGTH: f64 = 0.02;
/// Default outline stroke width, metres: what the thin cap paints at the plans' standoff (7.5
/// cm: `footprint::Caps::SEED.width(Cap::Thin, 0.075)`, 4 cm), as the detail lines.
pub const DEFAULT_OUTLINE_WIDTH: f64 = 0.04;
/// Default width of the thin cap that paints what the wide cap's lines leave uncovered, metres
/// (the same thin cap as `svg2paths --thin-cap`).
pub const DEFAULT_DETAIL_WIDTH: f64 = 0.04;
/// Default painted share of a region under which it is warned about.
pub const DEFAULT_MIN_COVERAGE: f64 = 0.95;

/// Finest spacing between lines, metres (0.3 mm, three grid steps): a written document rounds
/// every coordinate to [`crate::doc::ROUND_TO`] (0.1 mm), and lines are spread evenly at most the
/// spacing apart (as little as half of it); points of two lines less than `ROUND_TO x sqrt(2)`
/// apart can round onto the same grid point, and two lines onto the same points (one line
/// painted twice).
pub const MIN_SPACING: f64 = 3e-4;
/// Most scanlines over one region: beyond this the spacing is surely a unit mistake.
const MAX_LINES: f64 = 5.0e6;
/// Most fill lines over a whole document (a 100 m x 50 m wall at 5 cm spacing needs 1000 per
/// column of regions): beyond this the spacing is a unit mistake.
pub const MAX_FILL_LINES: f64 = 1.0e6;

/// How to fill: the `infill` options, their flags and defaults (written once, here).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct Options {
    /// Painted width of the wide (flat fan) cap, metres; the width of every fill line.
    #[arg(long, value_name = "M", default_value_t = DEFAULT_CAP_WIDTH, value_parser = args::positive_metres)]
    pub cap_width: f64,
    /// Overlap of neighbouring lines, fraction of the cap width in [0, 1).
    #[arg(long, value_name = "FRACTION", default_value_t = DEFAULT_OVERLAP, value_parser = args::non_negative)]
    pub overlap: f64,
    /// Distance between lines, metres [default: the band the vertical fan paints across the hatch
    /// (cap width x cos(angle)) x (1 - overlap), 0.05].
    #[arg(long, value_name = "M", value_parser = args::positive_metres)]
    pub spacing: Option<f64>,
    /// Hatch direction, degrees counter-clockwise from horizontal, within ±60 (radians inside the
    /// code): the fan stays vertical, so it paints cap width x cos(angle) across each line.
    #[arg(long, value_name = "DEG", default_value = "0", value_parser = args::degrees, allow_negative_numbers = true)]
    pub angle: f64,
    /// Crossings closer than this are merged (no stray dots from slivers), metres.
    #[arg(long, value_name = "M", default_value_t = DEFAULT_MIN_GAP, value_parser = args::non_negative_metres)]
    pub min_gap: f64,
    /// Shortest fill line kept, metres.
    #[arg(long, value_name = "M", default_value_t = DEFAULT_MIN_LENGTH, value_parser = args::positive_metres)]
    pub min_length: f64,
    /// How far line ends stay inside the boundary, metres [default: half the fan's thickness along
    /// the line, 0.003 for horizontal lines].
    #[arg(long, value_name = "M", value_parser = args::non_negative_metres)]
    pub inset: Option<f64>,
    /// Narrowest part of a region still painted (with a short centred line), metres [default: 0.8 x
    /// cap width, 0.08].
    #[arg(long, value_name = "M", value_parser = args::non_negative_metres)]
    pub thin: Option<f64>,
    /// Half-height of the band over which a line's span is intersected along slanted edges,
    /// metres: by default no band is let out of the region (with the outline, the corpus meets
    /// both goals on 98% of icons at 4 m; docs/benchmarks.md) [default: half the band width less
    /// 0.1 mm, 0.0499].
    #[arg(long, value_name = "M", value_parser = args::non_negative_metres)]
    pub band: Option<f64>,
    /// Do not stroke each region's boundary with the thin cap (the default strokes it just
    /// inside, painting the staircase the fill's bands leave along slanted edges).
    #[arg(long = "no-outline", action = clap::ArgAction::SetFalse)]
    pub outline: bool,
    /// The outline is the default; kept for scripts (see --no-outline).
    #[arg(long = "outline", hide = true, conflicts_with = "outline")]
    pub outline_flag: bool,
    /// Width of the outline stroke, metres.
    #[arg(long, value_name = "M", default_value_t = DEFAULT_OUTLINE_WIDTH, value_parser = args::positive_metres)]
    pub outline_width: f64,
    /// Width the thin cap paints, metres: what the wide-cap lines leave of a region (detail
    /// narrower than the wide cap) is filled with thin-cap lines this wide.
    #[arg(long = "thin-cap", value_name = "M", default_value_t = DEFAULT_DETAIL_WIDTH, value_parser = args::positive_metres)]
    pub detail_width: f64,
    /// Leave what the wide cap cannot paint unpainted (no thin-cap detail lines).
    #[arg(long)]
    pub no_detail: bool,
    /// Warn about regions whose painted share of their area (wide and detail lines together) is
    /// under this fraction.
    #[arg(long, value_name = "FRACTION", default_value_t = DEFAULT_MIN_COVERAGE, value_parser = args::non_negative)]
    pub min_coverage: f64,
}

impl Default for Options {
    fn default() -> Self {
        args::defaults()
    }
}

/// The `infill` stage (see [`crate::plan::Stage`]).
pub struct Infill;

impl Stage for Infill {
    const NAME: &'static str = "infill";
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
    /// Regions filled.
    pub regions: usize,
    /// Fill and outline paths made.
    pub paths: usize,
    /// Distance between lines, metres.
    pub spacing: f64,
}

impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} region(s) filled with {} path(s), {} apart",
            self.regions,
            self.paths,
            crate::show::metres(self.spacing)
        )
    }
}

impl Options {
    /// The wide cap's footprint: the seed's flat vertical fan painting `cap_width`.
    pub fn footprint(&self) -> Footprint {
        Footprint::of(Cap::Wide, self.cap_width)
    }

    /// The band one line paints across its motion, metres: the vertical fan's width x
    /// `cos(angle)` plus its thickness x `sin(angle)`.
    pub fn band_width(&self) -> f64 {
        self.footprint().band(self.angle)
    }

    /// The distance between neighbouring lines, metres.
    pub fn spacing(&self) -> f64 {
        self.spacing.unwrap_or(self.band_width() * (1.0 - self.overlap))
    }

    /// How far line ends stay inside the boundary, metres: half the fan's thickness, measured
    /// along the line (`thickness / (2 cos(angle))`), so that at a vertical edge the fan's straight
    /// edge stops on it.
    pub fn inset(&self) -> f64 {
        self.inset.unwrap_or_else(|| {
            let Footprint::Bar { thickness, .. } = self.footprint() else {
                unreachable!("the wide cap's footprint is a bar")
            };
            thickness / (2.0 * self.angle.cos().abs().max(0.5))
        })
    }

    /// Narrowest span painted, metres.
    pub fn thin(&self) -> f64 {
        self.thin.unwrap_or(self.cap_width * DEFAULT_THIN)
    }

    /// Half-height of the band over which a line's span is intersected, metres: `(band width -
    /// spacing) / 2` (at least 0) unless set.
    pub fn band(&self) -> f64 {
        // A hair less than half: the first and last lines sit half a band inside the region's
        // box, so a flat top or bottom is then still inside at the band's edge.
        self.band.unwrap_or(self.band_width() / 2.0 - BAND_MARGIN)
    }

    /// Checks that the options make sense; errors are usage errors.
    pub fn check(&self) -> Result<()> {
        let positive = |v: f64, name: &str| {
            if v.is_finite() && v > 0.0 && v < 1e3 {
                Ok(())
            } else {
                Err(Error::Usage(format!(
                    "{name} must be a positive number of metres, found {v}"
                )))
            }
        };
        let non_negative = |v: f64, name: &str| {
            if v.is_finite() && (0.0..1e3).contains(&v) {
                Ok(())
            } else {
                Err(Error::Usage(format!(
                    "{name} must be a number of metres >= 0, found {v}"
                )))
            }
        };
        positive(self.cap_width, "--cap-width")?;
        if !(self.overlap.is_finite() && (0.0..1.0).contains(&self.overlap)) {
            return Err(Error::Usage(format!(
                "--overlap must be a fraction in [0, 1), found {}",
                self.overlap
            )));
        }
        positive(self.spacing(), "--spacing")?;
        // A hair of tolerance: `0.3mm` parses to 0.3 x 0.001, which need not be exactly 3e-4.
        if self.spacing() < MIN_SPACING * (1.0 - 1e-9) {
            let why = format!(
                "the document stores coordinates to {} m, and lines closer than {MIN_SPACING} m can \
                 round onto the same points",
                crate::doc::ROUND_TO
            );
            return Err(Error::Usage(match self.spacing {
                Some(s) => format!("--spacing {s} m is too fine: {why}; use at least {MIN_SPACING} m"),
                None => format!(
                    "the default spacing of {} (the band the --cap-width fan paints x \
                     (1 - --overlap)) is too fine: {why}; use a wider --cap-width or a smaller \
                     --overlap, or give --spacing of at least {MIN_SPACING} m",
                    crate::show::metres(self.spacing())
                ),
            }));
        }
        if !self.angle.is_finite() {
            return Err(Error::Usage("--angle must be finite".into()));
        }
        // Lines more than 60 degrees from horizontal: the vertical fan paints less than half its
        // width across them.
        if self.angle.cos().abs() < 0.5 - 1e-9 {
            return Err(Error::Usage(format!(
                "--angle {:.1}: the wide cap's fan is vertical, so it paints only {:.0}% of its width across lines at that angle; use an angle within ±60 degrees",
                self.angle.to_degrees(),
                100.0 * self.band_width() / self.cap_width
            )));
        }
        non_negative(self.min_gap, "--min-gap")?;
        positive(self.min_length, "--min-length")?;
        non_negative(self.inset(), "--inset")?;
        non_negative(self.band(), "band")?;
        non_negative(self.thin(), "--thin")?;
        positive(self.outline_width, "--outline-width")?;
        positive(self.detail_width, "--thin-cap")?;
        if self.cap_width / self.detail_width > 100.0 {
            return Err(Error::Usage(format!(
                "--thin-cap {} m is more than 100 times finer than the {} m wide cap",
                self.detail_width, self.cap_width
            )));
        }
        if !(self.min_coverage.is_finite() && (0.0..=1.0).contains(&self.min_coverage)) {
            return Err(Error::Usage(format!(
                "--min-coverage must be a fraction in [0, 1], found {}",
                self.min_coverage
            )));
        }
        Ok(())
    }
}

/// A region as warnings name it: its id and, when it has one, the SVG element it came from
/// (`r12 (element 'sky')`).
fn named(region: &Region) -> String {
    match region.source.as_deref() {
        Some(src) if !src.is_empty() => format!("{} (element '{src}')", region.id),
        _ => region.id.clone(),
    }
}

/// Fills every region of `doc`, removing them; warnings go to `report`, whose progress advances
/// by one per region.
pub fn run(mut doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
    opts.check()?;
    let mut stats = Stats {
        regions: doc.regions.len(),
        spacing: opts.spacing(),
        ..Stats::default()
    };
    if doc.regions.is_empty() {
        return Ok((doc, stats));
    }
    if opts.spacing() > opts.band_width() + 1e-12 {
        report.warn(Warning::new(
            "--spacing",
            format!(
                "lines {} m apart with a {:.3} m band across them leave unpainted stripes between them",
                opts.spacing(),
                opts.band_width()
            ),
        ));
    }
    // Bounded by design: the number of fill lines follows from the regions' heights across the
    // hatch and the spacing; past MAX_FILL_LINES the spacing is a unit mistake, refused before any
    // memory is spent on it.
    let (sin, cos) = opts.angle.sin_cos();
    let height: f64 = doc
        .regions
        .iter()
        .filter_map(|r| {
            let ys = r.rings.iter().flatten().map(|p| -p[0] * sin + p[1] * cos);
            let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                (a.min(y), b.max(y))
            });
            (hi >= lo).then_some(hi - lo)
        })
        .sum();
    let lines = height / opts.spacing();
    if lines > MAX_FILL_LINES {
        let draws = format!(
            "would draw about {lines:.0} fill lines over the regions' {height:.1} m of height (at \
             most {MAX_FILL_LINES})"
        );
        let least = height / MAX_FILL_LINES;
        return Err(Error::Usage(match opts.spacing {
            Some(s) => {
                format!("--spacing {s} m {draws}: the spacing is too fine; use at least {least:.2e} m")
            }
            // Not the user's spacing: regions this tall are more likely a unit mistake upstream.
            None => format!(
                "the default spacing of {} (the band the --cap-width fan paints x (1 - --overlap)) \
                 {draws}: are the regions that large (svg2paths --width is in metres)? If they are, \
                 give a --spacing of at least {least:.2e} m",
                crate::show::metres(opts.spacing())
            ),
        }));
    }
    let mut ids: HashSet<String> = doc.paths.iter().map(|p| p.id.clone()).collect();
    let mut new_paths = Vec::new();
    report.start("filling regions", doc.regions.len() as u64);
    let mut low: Vec<(String, f64)> = Vec::new();
    for (i, region) in doc.regions.iter().enumerate() {
        let at = format!("regions[{i}]");
        let (mut paths, w) = fill_region(region, opts, &at)?;
        let (detail, coverage) = detail_lines(region, &paths, opts);
        paths.extend(detail);
        if coverage < opts.min_coverage {
            low.push((named(region), coverage));
        }
        for p in &paths {
            if !ids.insert(p.id.clone()) {
                return Err(Error::invalid(
                    format!("{at}.id"),
                    format!(
                        "region {} would make path id '{}', which is already used",
                        region.id, p.id
                    ),
                ));
            }
        }
        if paths.is_empty() {
            report.warn(Warning::new(
                named(region),
                "region is too small or thin for the cap: no fill lines",
            ));
        }
        for w in w {
            report.warn(w);
        }
        new_paths.extend(paths);
        report.advance(1);
    }
    report.finish();
    if !low.is_empty() {
        low.sort_by(|a, b| a.1.total_cmp(&b.1));
        let first: Vec<String> = low
            .iter()
            .take(5)
            .map(|(name, c)| format!("{name} {:.1}%", c * 100.0))
            .collect();
        report.warn(Warning::new(
            "",
            format!(
                "{} region(s) painted under {:.0}% of their area (detail finer than the caps, sharp corners): {}{}",
                low.len(),
                opts.min_coverage * 100.0,
                first.join(", "),
                if low.len() > 5 { ", ..." } else { "" }
            ),
        ));
    }
    if !doc.flights.is_empty() {
        report.warn(Warning::new(
            "flights",
            "dropped: infill changes path indices; run plan-spray again",
        ));
        doc.flights.clear();
    }
    stats.paths = new_paths.len();
    doc.regions.clear();
    new_paths.append(&mut doc.paths);
    doc.paths = new_paths;
    Ok((doc, stats))
}

/// Fill (and outline) paths for one region, in drawing order. `at` names it in errors.
pub fn fill_region(region: &Region, opts: &Options, at: &str) -> Result<(Vec<Path>, Vec<Warning>)> {
    let mut warnings = Vec::new();
    let (sin, cos) = opts.angle.sin_cos();
    let rotate = |p: &Point| [p[0] * cos + p[1] * sin, -p[0] * sin + p[1] * cos];
    let unrotate = |p: [f64; 2]| [p[0] * cos - p[1] * sin, p[0] * sin + p[1] * cos];
    let mut rings: Vec<Vec<Point>> = Vec::with_capacity(region.rings.len());
    for (j, ring) in region.rings.iter().enumerate() {
        if ring.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(Error::invalid(
                format!("{at}.rings[{j}]"),
                "coordinate is not finite",
            ));
        }
        if !has_area(ring) {
            warnings.push(Warning::new(
                &region.id,
                format!("ring {j} has no area (its points are on one line); ignored"),
            ));
            continue;
        }
        rings.push(ring.iter().map(rotate).collect());
    }
    let mut out = Vec::new();
    if rings.is_empty() {
        return Err(Error::invalid(
            format!("{at}.rings"),
            format!(
                "region {} has no area: the points of each ring are on one line",
                region.id
            ),
        ));
    }
    let Some(b) = crate::doc::bounds_of(rings.iter().flatten()) else {
        return Ok((out, warnings));
    };
    let lines = (b[3] - b[1]) / opts.spacing();
    if lines > MAX_LINES {
        return Err(Error::Usage(format!(
            "region {} would need {lines:.0} scanlines at a spacing of {} m (at most {MAX_LINES}): \
             the spacing is too fine",
            region.id,
            opts.spacing()
        )));
    }
    let ys = scanlines(b[1], b[3], opts.band_width() / 2.0, opts.spacing());
    let raw = banded_spans(&rings, region.fill_rule, &ys, opts.band(), opts.min_gap);
    let inset = opts.inset();
    let lines: Vec<Vec<(f64, f64)>> = raw
        .into_iter()
        .map(|line| {
            line.into_iter()
                .filter_map(|s| crop(s, inset, opts.min_length, opts.thin()))
                .collect()
        })
        .collect();
    for (n, (k, a, b)) in order(&columns(&lines), &ys).into_iter().enumerate() {
        let y = ys[k];
        out.push(region_path(
            region,
            format!("{}.{n}", region.id),
            Role::Fill,
            Cap::Wide,
            opts.cap_width,
            [unrotate([a, y]), unrotate([b, y])]
                .map(|q| [clean(q[0]), clean(q[1])])
                .to_vec(),
        ));
    }
    if opts.outline {
        // The drone cannot turn a sharp corner at its constant speed: a ring is cut where
        // `split-corners` (at its defaults) would cut it, each piece flown with its own run-up.
        static CORNERS: std::sync::LazyLock<crate::plan::corners::Options> =
            std::sync::LazyLock::new(Default::default);
        let mut sharp = false;
        for (n, ring) in outline_rings(region, opts.outline_width / 2.0)
            .into_iter()
            .enumerate()
        {
            let cut = crate::plan::corners::cut_path(&ring, true, &CORNERS);
            sharp |= cut.sharp_kept;
            let whole = cut.cuts == 0;
            for (k, (points, closed)) in cut.parts.into_iter().enumerate() {
                let id = if whole {
                    format!("{}.o{n}", region.id)
                } else {
                    format!("{}.o{n}.{}", region.id, k + 1)
                };
                let mut p = region_path(region, id, Role::Stroke, Cap::Thin, opts.outline_width, points);
                p.closed = closed;
                out.push(p);
            }
        }
        if sharp {
            warnings.push(Warning::new(
                &region.id,
                "its outline keeps a turn sharper than split-corners cuts (corners closer than its spacing, or a curve tighter than its radius): the drone rounds it off",
            ));
        }
    }
    Ok((out, warnings))
}

/// A path of `region`: its colour, and its SVG `source`, layer and unknown fields (a crew's
/// notes), which live on in every line made from it.
fn region_path(region: &Region, id: String, role: Role, cap: Cap, width: f64, points: Vec<Point>) -> Path {
    let mut p = Path::new(id, role, region.color, cap, width, points);
    p.source = region.source.clone();
    p.layer = region.layer;
    p.extra = region.extra.clone();
    p
}

/// What a line paints on the wall, as polygons, with its cap's footprint ([`crate::footprint`],
/// the model [`crate::render::raster`] and the simulator draw): the wide cap's vertical fan as
/// the bars it sweeps, the thin cap's disc as capsules (the points widened by half the width, with
/// round ends and joins).
pub fn footprint(p: &Path) -> Vec<Vec<Point>> {
    if let Some(bars) = crate::footprint::sweep(&p.points, &Footprint::of_path(p)) {
        return bars;
    }
    const SIDES: usize = 16;
    let r = p.width / 2.0;
    let mut out = Vec::new();
    for w in p.points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let Some(d) = crate::geom::direction(a, b) else {
            continue;
        };
        let base = d[1].atan2(d[0]) - std::f64::consts::FRAC_PI_2;
        let mut c = Vec::with_capacity(SIDES + 2);
        // A capsule, counter-clockwise: the half circle round `b`, then the one round `a`.
        for (centre, from) in [(b, base), (a, base + std::f64::consts::PI)] {
            for k in 0..=SIDES / 2 {
                let t = from + std::f64::consts::PI * k as f64 / (SIDES / 2) as f64;
                c.push([centre[0] + r * t.cos(), centre[1] + r * t.sin()]);
            }
        }
        out.push(c);
    }
    out
}

/// Sub-scanlines per thin-line spacing on which the detail pass and the coverage are measured.
const SUB: usize = 4;

/// Spans of convex polygons along horizontal lines visited bottom to top.
struct Convex {
    /// `(lowest y, highest y, polygon)`, by lowest y.
    polys: Vec<(f64, f64, Vec<Point>)>,
    next: usize,
    active: Vec<usize>,
}

impl Convex {
    fn new(mut polys: Vec<Vec<Point>>) -> Convex {
        polys.retain(|p| p.len() >= 2);
        let mut polys: Vec<(f64, f64, Vec<Point>)> = polys
            .into_iter()
            .map(|p| {
                let (lo, hi) = p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                    (a.min(q[1]), b.max(q[1]))
                });
                (lo, hi, p)
            })
            .collect();
        polys.sort_by(|a, b| a.0.total_cmp(&b.0));
        Convex {
            polys,
            next: 0,
            active: Vec::new(),
        }
    }

    /// The union of the polygons' spans at `y` (not below the last `y` asked), sorted.
    fn at(&mut self, y: f64) -> Vec<(f64, f64)> {
        let polys = &self.polys;
        self.active.retain(|&i| polys[i].1 >= y);
        while self.next < polys.len() && polys[self.next].0 <= y {
            if polys[self.next].1 >= y {
                self.active.push(self.next);
            }
            self.next += 1;
        }
        let mut out: Vec<(f64, f64)> = Vec::with_capacity(self.active.len());
        for &i in &self.active {
            let poly = &polys[i].2;
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..poly.len() {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                if (a[1] - y) * (b[1] - y) > 0.0 {
                    continue;
                }
                let x = if a[1] == b[1] {
                    lo = lo.min(a[0].min(b[0]));
                    hi = hi.max(a[0].max(b[0]));
                    continue;
                } else {
                    a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
                };
                lo = lo.min(x);
                hi = hi.max(x);
            }
            if hi > lo {
                out.push((lo, hi));
            }
        }
        union(out)
    }
}

/// The union of spans, sorted and disjoint.
fn union(mut s: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    s.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(s.len());
    for (a, b) in s {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

/// `a` minus `b` (both sorted and disjoint), pieces shorter than `min` dropped.
fn minus(a: &[(f64, f64)], b: &[(f64, f64)], min: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut j = 0;
    for &(mut lo, hi) in a {
        while j < b.len() && b[j].1 <= lo {
            j += 1;
        }
        let mut k = j;
        while k < b.len() && b[k].0 < hi {
            if b[k].0 - lo >= min {
                out.push((lo, b[k].0));
            }
            lo = lo.max(b[k].1);
            k += 1;
        }
        if hi - lo >= min {
            out.push((lo, hi));
        }
    }
    out
}

/// Total length of sorted disjoint spans.
fn length(s: &[(f64, f64)]) -> f64 {
    s.iter().map(|(a, b)| b - a).sum()
}

/// Length of the intersection of sorted disjoint spans.
fn overlap(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    let (mut i, mut j, mut sum) = (0, 0, 0.0);
    while i < a.len() && j < b.len() {
        let lo = a[i].0.max(b[j].0);
        let hi = a[i].1.min(b[j].1);
        if hi > lo {
            sum += hi - lo;
        }
        if a[i].1 < b[j].1 {
            i += 1;
        } else {
            j += 1;
        }
    }
    sum
}

/// What a metre of thin-line paint outside the region costs against a metre it covers of what
/// the wide lines left, in the detail pass: paint outside lands on the bare wall or another
/// colour and cannot be taken back, a miss can be touched up. Twice the weight keeps the corpus's
/// overspray where the polygon-boolean pass had it (1.63% at 4 m against 1.94% with equal
/// weights, every 3rd simple-icon; docs/benchmarks.md) for 0.4 points of coverage.
const OUTSIDE_WEIGHT: f64 = 2.0;

/// One sub-scanline of the detail pass: the region's spans, what the wide lines paint, what the
/// thin lines placed so far paint.
struct Sub {
    y: f64,
    region: Vec<(f64, f64)>,
    wide: Vec<(f64, f64)>,
    thin: Vec<(f64, f64)>,
}

/// The thin-cap lines that paint what the wide-cap `lines` leave of the region (ids `r3.d0`,
/// `r3.d1`, ...), and the share of the region that all of them together paint.
///
/// Everything is measured along sub-scanlines across the hatch, [`SUB`] per thin-line spacing
/// (5 mm for the 4 cm thin cap at 50% overlap): on each, the region's spans (the sweep the fill
/// uses), the spans the wide lines' footprints cover (their swept fan bars, exactly) and the
/// spans of the thin lines' discs. What the wide lines leave is a set of spans per sub-scanline;
/// each thin line, `thin spacing` apart, takes care of the sub-scanlines nearest it: it runs
/// where its disc reaches every one of their uncovered spans, and each of its ends then moves to
/// where painting a millimetre more would paint half as much outside the region as it covers of
/// the uncovered part (the least missed plus twice the outside, [`OUTSIDE_WEIGHT`]); a line that
/// paints more than half as much outside as it covers is not made. The cost is linear in the number of sub-scanlines plus the edges and
/// crossings, never in the region's area; the coverage is exact along each sub-scanline (a
/// midpoint rule across them).
pub fn detail_lines(region: &Region, lines: &[Path], opts: &Options) -> (Vec<Path>, f64) {
    let (sin, cos) = opts.angle.sin_cos();
    let rotate = |p: &Point| [p[0] * cos + p[1] * sin, -p[0] * sin + p[1] * cos];
    let unrotate = |p: [f64; 2]| [p[0] * cos - p[1] * sin, p[0] * sin + p[1] * cos];
    let rings: Vec<Vec<Point>> = region
        .rings
        .iter()
        .filter(|r| has_area(r))
        .map(|r| r.iter().map(rotate).collect())
        .collect();
    let Some(b) = crate::doc::bounds_of(rings.iter().flatten()) else {
        return (Vec::new(), 1.0);
    };
    let r = opts.detail_width / 2.0;
    let st = opts.detail_width * (1.0 - opts.overlap);
    let delta = st / SUB as f64;
    let (lo, hi) = (b[1], b[3]);
    let n = (((hi - lo) / st).ceil() as usize).max(1);
    let base = lo + (hi - lo - n as f64 * st) / 2.0;
    let y_line = |m: usize| base + (m as f64 + 0.5) * st;
    let y_sub = |j: usize| base + (j as f64 + 0.5) * delta;
    let mut sweep = Sweep::new(&rings, region.fill_rule);
    let mut wide = Convex::new(
        lines
            .iter()
            .flat_map(footprint)
            .map(|poly| poly.iter().map(rotate).collect())
            .collect(),
    );
    let reach = |dy: f64| (r * r - dy * dy).max(0.0).sqrt();
    let subs_total = n * SUB;
    let mut window: std::collections::VecDeque<(usize, Sub)> = std::collections::VecDeque::new();
    let mut made = 0usize;
    let (mut area, mut covered) = (0.0f64, 0.0f64);
    let mut thin_lines: Vec<Vec<(f64, f64)>> = vec![Vec::new(); if opts.no_detail { 0 } else { n }];
    let finish = |s: &Sub, area: &mut f64, covered: &mut f64| {
        let all = union(s.wide.iter().chain(&s.thin).copied().collect());
        *area += length(&s.region) * delta;
        *covered += overlap(&s.region, &all) * delta;
    };
    for m in 0..n {
        let ym = y_line(m);
        // Sub-scanlines up to the disc's reach above this line.
        while made < subs_total && y_sub(made) < ym + r {
            let y = y_sub(made);
            window.push_back((
                made,
                Sub {
                    y,
                    region: sweep.at(y, opts.min_gap),
                    wide: wide.at(y),
                    thin: Vec::new(),
                },
            ));
            made += 1;
        }
        if !opts.no_detail {
            let spans = thin_line(&window, m, ym, r, opts.min_length, &reach);
            for &(x0, x1) in &spans {
                for (_, s) in window.iter_mut() {
                    let dy = s.y - ym;
                    if dy.abs() < r {
                        let h = reach(dy);
                        s.thin.push((x0 - h, x1 + h));
                    }
                }
            }
            for (_, s) in window.iter_mut() {
                s.thin = union(std::mem::take(&mut s.thin));
            }
            if let Some(slot) = thin_lines.get_mut(m) {
                *slot = spans;
            }
        }
        // No later line reaches the sub-scanlines below the next line's reach.
        let next = y_line(m + 1) - r;
        while window.front().is_some_and(|(_, s)| s.y < next) {
            let (_, s) = window.pop_front().expect("not empty");
            finish(&s, &mut area, &mut covered);
        }
    }
    while made < subs_total {
        let y = y_sub(made);
        let s = Sub {
            y,
            region: sweep.at(y, opts.min_gap),
            wide: wide.at(y),
            thin: Vec::new(),
        };
        finish(&s, &mut area, &mut covered);
        made += 1;
    }
    for (_, s) in window {
        finish(&s, &mut area, &mut covered);
    }
    let ys: Vec<f64> = (0..n).map(y_line).collect();
    let mut out = Vec::new();
    for (k, (i, x0, x1)) in order(&columns(&thin_lines), &ys).into_iter().enumerate() {
        let y = ys[i];
        out.push(region_path(
            region,
            format!("{}.d{k}", region.id),
            Role::Fill,
            Cap::Thin,
            opts.detail_width,
            [unrotate([x0, y]), unrotate([x1, y])]
                .map(|q| [clean(q[0]), clean(q[1])])
                .to_vec(),
        ));
    }
    let coverage = if area > 0.0 {
        (covered / area).min(1.0)
    } else if lines.is_empty() && out.is_empty() {
        0.0
    } else {
        1.0
    };
    (out, coverage)
}

/// The spans of thin line `m` at height `ym` (see [`detail_lines`]): `window` holds the
/// sub-scanlines within the disc's reach `r` of it, by index; line `m` answers for sub-scanlines
/// `m SUB .. (m + 1) SUB`.
fn thin_line(
    window: &std::collections::VecDeque<(usize, Sub)>,
    m: usize,
    ym: f64,
    r: f64,
    min_length: f64,
    reach: &dyn Fn(f64) -> f64,
) -> Vec<(f64, f64)> {
    let owned = |j: usize| j / SUB == m;
    // How far the region reaches on every one of those sub-scanlines (the line lies between
    // them, so along a straight edge the region reaches at least as far at the line).
    let extent = window
        .iter()
        .filter(|(j, _)| owned(*j))
        .map(|(_, s)| {
            s.region
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |e, &(a, b)| {
                    (e.0.min(a), e.1.max(b))
                })
        })
        .fold((f64::NEG_INFINITY, f64::INFINITY), |e, (a, b)| {
            (e.0.max(a), e.1.min(b))
        });
    // What is left to paint on the sub-scanlines this line answers for.
    let left: Vec<(f64, Vec<(f64, f64)>)> = window
        .iter()
        .filter(|(j, _)| owned(*j))
        .map(|(_, s)| {
            let done = union(s.wide.iter().chain(&s.thin).copied().collect());
            (s.y, minus(&s.region, &done, 1e-3))
        })
        .collect();
    // Where the disc reaches all of it: each uncovered span less the disc's half-width at its
    // height (its middle, when narrower).
    let mut need: Vec<(f64, f64)> = Vec::new();
    for (y, spans) in &left {
        let h = reach(y - ym);
        for &(a, b) in spans {
            need.push(if b - a >= 2.0 * h {
                (a + h, b - h)
            } else {
                let c = (a + b) / 2.0;
                (c, c)
            });
        }
    }
    if need.is_empty() {
        return Vec::new();
    }
    // Candidates: the needs, joined where the disc would paint their gap anyway (closer than the
    // disc's width) and the gap is inside the region on every sub-scanline the disc reaches.
    need.sort_by(|a, b| a.0.total_cmp(&b.0));
    let near: Vec<&Sub> = window
        .iter()
        .map(|(_, s)| s)
        .filter(|s| (s.y - ym).abs() < r)
        .collect();
    let inside = |a: f64, b: f64| {
        near.iter().all(|s| {
            let h = reach(s.y - ym);
            s.region
                .iter()
                .any(|&(lo, hi)| lo <= a - h + 1e-9 && hi >= b + h - 1e-9)
        })
    };
    let mut cands: Vec<(f64, f64)> = Vec::new();
    for (a, b) in need {
        match cands.last_mut() {
            Some(last) if a <= last.1 || (a - last.1 < 2.0 * r && inside(last.1, a)) => {
                last.1 = last.1.max(b)
            }
            _ => cands.push((a, b)),
        }
    }
    // Missed plus outside, on the reached sub-scanlines, with the line at [x0, x1].
    let near: Vec<(f64, &[(f64, f64)])> = near
        .iter()
        .map(|s| (reach(s.y - ym), s.region.as_slice()))
        .collect();
    let gain: Vec<(f64, &[(f64, f64)])> = left.iter().map(|(y, s)| (reach(y - ym), s.as_slice())).collect();
    let cost = |x0: f64, x1: f64| {
        let mut c = 0.0;
        for &(h, region) in &near {
            let d = [(x0 - h, x1 + h)];
            c += OUTSIDE_WEIGHT * (length(&d) - overlap(&d, region));
        }
        for &(h, spans) in &gain {
            c -= overlap(&[(x0 - h, x1 + h)], spans);
        }
        c
    };
    // Each end walks (in steps of an eighth of the disc's radius, at most a radius) to where one
    // step more would cost more (twice the paint outside) than it covers.
    let step = r / 8.0;
    let walk = |best: &mut f64, at: f64, other: f64, left_end: bool| -> f64 {
        let ok = |x: f64| {
            if left_end {
                other - x >= min_length
            } else {
                x - other >= min_length
            }
        };
        let eval = |x: f64| if left_end { cost(x, other) } else { cost(other, x) };
        let mut x = at;
        for dir in [-1.0, 1.0] {
            let mut moved = false;
            for _ in 0..8 {
                let next = x + dir * step;
                if !ok(next) {
                    break;
                }
                let c = eval(next);
                if c < *best {
                    (*best, x, moved) = (c, next, true);
                } else {
                    break;
                }
            }
            if moved {
                break;
            }
        }
        x
    };
    let mut out = Vec::new();
    for (a, b) in cands {
        let (mut x0, mut x1) = (a, b);
        if x1 - x0 < min_length {
            let c = (x0 + x1) / 2.0;
            (x0, x1) = (c - min_length / 2.0, c + min_length / 2.0);
        }
        let mut best = cost(x0, x1);
        x0 = walk(&mut best, x0, x1, true);
        x1 = walk(&mut best, x1, x0, false);
        // The disc's centre stays over the region on the line's own sub-scanlines: the ends
        // may paint past the edge, the line itself does not leave the region.
        let (x0, x1) = (x0.max(extent.0), x1.min(extent.1));
        if best < 0.0 && x1 - x0 >= min_length {
            out.push((x0, x1));
        }
    }
    union(out)
}

/// Rounds away float noise below a nanometre, so that axis-aligned results stay exact.
fn clean(v: f64) -> f64 {
    let r = (v * 1e9).round() / 1e9;
    if (r - v).abs() < 1e-12 { r } else { v }
}

/// True when a ring encloses some area: not all its points on one line.
fn has_area(ring: &[Point]) -> bool {
    let Some(p0) = ring.first() else { return false };
    let scale = ring
        .iter()
        .map(|p| (p[0] - p0[0]).abs().max((p[1] - p0[1]).abs()))
        .fold(0.0, f64::max);
    if scale == 0.0 {
        return false;
    }
    // The largest triangle spanned with p0, compared to the ring's size: collinear rings give ~0.
    let mut twice_area = 0.0f64;
    for w in ring.windows(2) {
        let c = (w[0][0] - p0[0]) * (w[1][1] - p0[1]) - (w[0][1] - p0[1]) * (w[1][0] - p0[0]);
        twice_area = twice_area.max(c.abs());
    }
    twice_area > 1e-12 * scale * scale && twice_area > 1e-14
}

/// Scanline heights over `[lo, hi]`: the first and last `edge` inside the ends, evenly spread at
/// most `spacing` apart; one line in the middle when the range is narrower than `2 edge`.
pub fn scanlines(lo: f64, hi: f64, edge: f64, spacing: f64) -> Vec<f64> {
    let first = lo + edge;
    let last = hi - edge;
    if last <= first {
        return vec![(lo + hi) / 2.0];
    }
    let gaps = ((last - first) / spacing - 1e-9).ceil().max(1.0);
    let n = gaps as usize;
    let step = (last - first) / gaps;
    (0..=n)
        .map(|i| if i == n { last } else { first + step * i as f64 })
        .collect()
}

/// One ring edge, with `y0 < y1` and the winding direction of the original edge.
#[derive(Debug, Clone, Copy)]
struct Edge {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    dir: i32,
}

impl Edge {
    fn x_at(&self, y: f64) -> f64 {
        self.x0 + (y - self.y0) * (self.x1 - self.x0) / (self.y1 - self.y0)
    }
}

/// The inside spans `(x_start, x_end)` of `rings` along each horizontal line `ys` (ascending), by
/// `rule`, sorted along the line. Spans closer than `min_gap` are joined, and spans shorter than
/// `min_gap` dropped.
///
/// An edge counts on line `y` when `min(y0, y1) <= y < max(y0, y1)`. The sweep visits each edge
/// once per line it crosses, so the cost is near-linear in edges plus crossings.
pub fn spans(rings: &[Vec<Point>], rule: FillRule, ys: &[f64], min_gap: f64) -> Vec<Vec<(f64, f64)>> {
    let mut sweep = Sweep::new(rings, rule);
    ys.iter().map(|&y| sweep.at(y, min_gap)).collect()
}

/// The scanline sweep behind [`spans`], one line at a time, bottom to top.
struct Sweep {
    edges: Vec<Edge>,
    next: usize,
    active: Vec<Edge>,
    crossings: Vec<(f64, i32)>,
    rule: FillRule,
}

impl Sweep {
    fn new(rings: &[Vec<Point>], rule: FillRule) -> Sweep {
        let mut edges: Vec<Edge> = Vec::new();
        for ring in rings {
            let n = ring.len();
            for i in 0..n {
                let a = ring[i];
                let b = ring[(i + 1) % n];
                if a[1] == b[1] {
                    continue;
                }
                edges.push(if a[1] < b[1] {
                    Edge {
                        x0: a[0],
                        y0: a[1],
                        x1: b[0],
                        y1: b[1],
                        dir: 1,
                    }
                } else {
                    Edge {
                        x0: b[0],
                        y0: b[1],
                        x1: a[0],
                        y1: a[1],
                        dir: -1,
                    }
                });
            }
        }
        edges.sort_by(|a, b| a.y0.total_cmp(&b.y0));
        Sweep {
            edges,
            next: 0,
            active: Vec::new(),
            crossings: Vec::new(),
            rule,
        }
    }

    /// The inside spans at `y`, which is not below the last `y` asked.
    fn at(&mut self, y: f64, min_gap: f64) -> Vec<(f64, f64)> {
        self.active.retain(|e| e.y1 > y);
        while self.next < self.edges.len() && self.edges[self.next].y0 <= y {
            if self.edges[self.next].y1 > y {
                self.active.push(self.edges[self.next]);
            }
            self.next += 1;
        }
        self.crossings.clear();
        self.crossings
            .extend(self.active.iter().map(|e| (e.x_at(y), e.dir)));
        self.crossings.sort_by(|a, b| a.0.total_cmp(&b.0));
        line_spans(&self.crossings, self.rule, min_gap)
    }
}

/// The spans of each line `ys[k]` that are inside on the whole band `ys[k] +- band`: the
/// intersection of the spans at `ys[k] - band`, `ys[k]` and `ys[k] + band`.
pub fn banded_spans(
    rings: &[Vec<Point>],
    rule: FillRule,
    ys: &[f64],
    band: f64,
    min_gap: f64,
) -> Vec<Vec<(f64, f64)>> {
    if band <= 0.0 {
        return spans(rings, rule, ys, min_gap);
    }
    let mut sub: Vec<(f64, usize)> = ys
        .iter()
        .enumerate()
        .flat_map(|(k, &y)| [(y - band, k), (y, k), (y + band, k)])
        .collect();
    sub.sort_by(|a, b| a.0.total_cmp(&b.0));
    let heights: Vec<f64> = sub.iter().map(|s| s.0).collect();
    let found = spans(rings, rule, &heights, min_gap);
    let mut out: Vec<Option<Vec<(f64, f64)>>> = vec![None; ys.len()];
    for ((_, k), line) in sub.into_iter().zip(found) {
        out[k] = Some(match out[k].take() {
            None => line,
            Some(acc) => intersect(&acc, &line, min_gap),
        });
    }
    out.into_iter().map(Option::unwrap_or_default).collect()
}

/// Intersection of two sorted lists of disjoint spans, dropping pieces shorter than `min_gap`.
fn intersect(a: &[(f64, f64)], b: &[(f64, f64)], min_gap: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let lo = a[i].0.max(b[j].0);
        let hi = a[i].1.min(b[j].1);
        if hi - lo >= min_gap && hi > lo {
            out.push((lo, hi));
        }
        if a[i].1 < b[j].1 {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

/// Inside spans from crossings sorted along a line.
fn line_spans(crossings: &[(f64, i32)], rule: FillRule, min_gap: f64) -> Vec<(f64, f64)> {
    let inside = |w: i32| match rule {
        FillRule::Nonzero => w != 0,
        FillRule::Evenodd => w % 2 != 0,
    };
    let mut raw: Vec<(f64, f64)> = Vec::new();
    let mut winding = 0;
    let mut start = None;
    let mut i = 0;
    while i < crossings.len() {
        let x = crossings[i].0;
        while i < crossings.len() && crossings[i].0 == x {
            winding += crossings[i].1;
            i += 1;
        }
        match (start, inside(winding)) {
            (None, true) => start = Some(x),
            (Some(s), false) => {
                raw.push((s, x));
                start = None;
            }
            _ => {}
        }
    }
    // Join spans across tiny gaps, then drop slivers.
    let mut joined: Vec<(f64, f64)> = Vec::with_capacity(raw.len());
    for s in raw {
        match joined.last_mut() {
            Some(last) if s.0 - last.1 < min_gap => last.1 = s.1,
            _ => joined.push(s),
        }
    }
    joined.retain(|s| s.1 - s.0 >= min_gap && s.1 > s.0);
    joined
}

/// Shortens a span by `inset` at both ends (see the module docs for short spans). A centred
/// `min_length` line never reaches past the span itself: a span shorter than `min_length` goes.
fn crop(s: (f64, f64), inset: f64, min_length: f64, thin: f64) -> Option<(f64, f64)> {
    let (a, b) = (s.0 + inset, s.1 - inset);
    if b - a >= min_length {
        Some((a, b))
    } else if s.1 - s.0 >= thin && s.1 - s.0 >= min_length {
        let mid = (s.0 + s.1) / 2.0;
        Some((mid - min_length / 2.0, mid + min_length / 2.0))
    } else {
        None
    }
}

/// A monotone run of spans on consecutive scanlines: `(line index, x_start, x_end)`.
type Column = Vec<(usize, f64, f64)>;

/// Groups the spans of consecutive lines into monotone columns (see the module docs).
fn columns(lines: &[Vec<(f64, f64)>]) -> Vec<Column> {
    let mut cols: Vec<Column> = Vec::new();
    // Columns whose last span is on the previous line, sorted along it: (column, span).
    let mut open: Vec<(usize, (f64, f64))> = Vec::new();
    for (k, line) in lines.iter().enumerate() {
        // For every new span, the open columns it overlaps (a contiguous run of `open`).
        let mut below: Vec<(usize, usize)> = Vec::with_capacity(line.len());
        let mut above_count = vec![0usize; open.len()];
        let mut j = 0;
        for s in line {
            while j < open.len() && open[j].1.1 <= s.0 {
                j += 1;
            }
            let mut m = j;
            while m < open.len() && open[m].1.0 < s.1 {
                above_count[m] += 1;
                m += 1;
            }
            below.push((j, m));
        }
        let mut next_open = Vec::with_capacity(line.len());
        for (s, &(from, to)) in line.iter().zip(&below) {
            let col = if to == from + 1 && above_count[from] == 1 {
                let c = open[from].0;
                cols[c].push((k, s.0, s.1));
                c
            } else {
                cols.push(vec![(k, s.0, s.1)]);
                cols.len() - 1
            };
            next_open.push((col, *s));
        }
        open = next_open;
    }
    cols
}

/// Flight order of the lines: `(line index, from x, to x)`, columns one after another, each
/// bottom to top in alternating directions, the next column the nearest to the last end.
fn order(cols: &[Column], ys: &[f64]) -> Vec<(usize, f64, f64)> {
    let mut out = Vec::with_capacity(cols.iter().map(Vec::len).sum());
    if cols.is_empty() {
        return out;
    }
    type Start = GeomWithData<[f64; 2], (usize, bool)>;
    let key = |c: &Column, right: bool| {
        let (k, a, b) = c[0];
        [if right { b } else { a }, ys[k]]
    };
    let mut tree: RTree<Start> = RTree::bulk_load(
        cols.iter()
            .enumerate()
            .flat_map(|(i, c)| {
                [
                    Start::new(key(c, false), (i, false)),
                    Start::new(key(c, true), (i, true)),
                ]
            })
            .collect(),
    );
    let first = cols
        .iter()
        .enumerate()
        .min_by(|a, b| {
            (a.1[0].0, a.1[0].1)
                .partial_cmp(&(b.1[0].0, b.1[0].1))
                .expect("finite")
        })
        .map(|(i, _)| i)
        .expect("cols is not empty");
    let mut pick = Some((first, false));
    while let Some((ci, start_right)) = pick {
        let c = &cols[ci];
        tree.remove(&Start::new(key(c, false), (ci, false)));
        tree.remove(&Start::new(key(c, true), (ci, true)));
        let mut right_to_left = start_right;
        for &(k, a, b) in c {
            out.push(if right_to_left { (k, b, a) } else { (k, a, b) });
            right_to_left = !right_to_left;
        }
        let &(k, _, b) = out.last().expect("a column has a line");
        pick = tree.nearest_neighbor(&[b, ys[k]]).map(|s| s.data);
    }
    out
}

/// The region's boundary, normalised by its fill rule and offset inward by `d`, as closed rings
/// at least `2 d` (the outline's width) long.
fn outline_rings(region: &Region, d: f64) -> Vec<Vec<Point>> {
    use i_overlay::core::fill_rule::FillRule as IFill;
    use i_overlay::float::simplify::SimplifyShape;
    use i_overlay::mesh::outline::offset::OutlineOffset;
    use i_overlay::mesh::style::{LineJoin, OutlineStyle};
    let rule = match region.fill_rule {
        FillRule::Nonzero => IFill::NonZero,
        FillRule::Evenodd => IFill::EvenOdd,
    };
    let shapes = region.rings.simplify_shape(rule);
    let style = OutlineStyle::new(-d).line_join(LineJoin::Miter(2.0));
    let offset = shapes.outline(&style);
    let mut rings = Vec::new();
    for shape in offset {
        for contour in shape {
            if contour.len() < 3 {
                continue;
            }
            let mut ring: Vec<Point> = contour;
            ring.push(ring[0]);
            // A sliver the inward offset leaves (a contour shorter than the line is wide) is a
            // dot, not an outline: nothing to paint, and no zero-length path to write.
            if crate::geom::polyline_length(&ring) < 2.0 * d {
                continue;
            }
            rings.push(ring);
        }
    }
    rings
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::Color;
    use crate::report::Collect;

    fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Point> {
        vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    }

    fn region(rule: FillRule, rings: Vec<Vec<Point>>) -> Region {
        Region::new("r3", Color::BLACK, rule, rings)
    }

    #[test]
    fn lines_and_outlines_carry_the_regions_unknown_fields() {
        let mut r = region(FillRule::Nonzero, vec![square(0.0, 0.0, 1.0, 1.0)]);
        r.source = Some("hull".into());
        r.extra.insert("crew".into(), "north".into());
        let opts = Options {
            outline: true,
            ..Options::default()
        };
        let (paths, _) = fill_region(&r, &opts, "regions[0]").unwrap();
        assert!(paths.iter().any(|p| p.role == Role::Stroke), "an outline is made");
        assert!(paths.len() > 5);
        assert!(
            paths
                .iter()
                .all(|p| p.source.as_deref() == Some("hull") && p.extra["crew"] == "north")
        );
    }

    #[test]
    fn scanlines_sit_half_a_cap_inside_and_no_further_apart_than_spacing() {
        let ys = scanlines(0.0, 1.0, 0.05, 0.08);
        assert_eq!(ys.len(), 13);
        assert!((ys[0] - 0.05).abs() < 1e-12 && (ys[12] - 0.95).abs() < 1e-12);
        assert!(ys.windows(2).all(|w| w[1] - w[0] <= 0.08 + 1e-12));
        assert_eq!(scanlines(0.0, 0.06, 0.05, 0.08), vec![0.03]);
    }

    #[test]
    fn same_direction_hole_is_filled_by_nonzero_and_empty_by_evenodd() {
        let rings = vec![square(0.0, 0.0, 4.0, 4.0), square(1.0, 1.0, 3.0, 3.0)];
        assert_eq!(spans(&rings, FillRule::Nonzero, &[2.0], 0.0)[0], vec![(0.0, 4.0)]);
        assert_eq!(
            spans(&rings, FillRule::Evenodd, &[2.0], 0.0)[0],
            vec![(0.0, 1.0), (3.0, 4.0)]
        );
        // A hole wound the other way is a hole under both rules.
        let mut hole = square(1.0, 1.0, 3.0, 3.0);
        hole.reverse();
        let rings = vec![square(0.0, 0.0, 4.0, 4.0), hole];
        assert_eq!(
            spans(&rings, FillRule::Nonzero, &[2.0], 0.0)[0],
            vec![(0.0, 1.0), (3.0, 4.0)]
        );
    }

    #[test]
    fn vertex_on_a_scanline_counts_once_and_an_apex_not_at_all() {
        // A diamond: the scanline through its left and right vertices, and one through its apex.
        let diamond = vec![vec![[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]];
        assert_eq!(
            spans(&diamond, FillRule::Evenodd, &[0.0], 0.0)[0],
            vec![(-1.0, 1.0)]
        );
        assert_eq!(spans(&diamond, FillRule::Nonzero, &[1.0], 0.0)[0], vec![]);
        assert_eq!(spans(&diamond, FillRule::Nonzero, &[-1.0], 0.0)[0], vec![]);
    }

    #[test]
    fn horizontal_edges_and_near_coincident_crossings_make_no_stray_spans() {
        // Two squares touching along x = 1 (with a hair gap): one span when the gap is tiny.
        let rings = vec![square(0.0, 0.0, 1.0, 1.0), square(1.001, 0.0, 2.0, 1.0)];
        assert_eq!(
            spans(&rings, FillRule::Nonzero, &[0.5], 0.005)[0],
            vec![(0.0, 2.0)]
        );
        // A sliver 1 mm wide is not a span.
        let sliver = vec![square(0.0, 0.0, 0.001, 1.0)];
        assert!(spans(&sliver, FillRule::Nonzero, &[0.5], 0.005)[0].is_empty());
        // On the square's bottom edge (horizontal) the line is inside, on its top edge outside.
        let sq = vec![square(0.0, 0.0, 1.0, 1.0)];
        assert_eq!(
            spans(&sq, FillRule::Nonzero, &[0.0, 1.0], 0.0),
            vec![vec![(0.0, 1.0)], vec![]]
        );
    }

    #[test]
    fn self_intersecting_star_fills_its_centre_only_with_nonzero() {
        // A pentagram: the centre pentagon has winding number 2.
        let star: Vec<Point> = (0..5)
            .map(|i| {
                let a = std::f64::consts::FRAC_PI_2 + i as f64 * 4.0 * std::f64::consts::PI / 5.0;
                [a.cos(), a.sin()]
            })
            .collect();
        let nz = spans(std::slice::from_ref(&star), FillRule::Nonzero, &[0.1], 0.0);
        let eo = spans(&[star], FillRule::Evenodd, &[0.1], 0.0);
        assert_eq!(nz[0].len(), 1);
        assert_eq!(eo[0].len(), 2);
        assert!((nz[0][0].0 - eo[0][0].0).abs() < 1e-12 && (nz[0][0].1 - eo[0][1].1).abs() < 1e-12);
    }

    #[test]
    fn comb_teeth_become_one_column_each() {
        // A comb: a base 0..0.5 high and 3 teeth up to 2 m.
        let comb = vec![vec![
            [0.0, 0.0],
            [2.5, 0.0],
            [2.5, 2.0],
            [2.0, 2.0],
            [2.0, 0.5],
            [1.5, 0.5],
            [1.5, 2.0],
            [1.0, 2.0],
            [1.0, 0.5],
            [0.5, 0.5],
            [0.5, 2.0],
            [0.0, 2.0],
        ]];
        let r = region(FillRule::Nonzero, comb);
        let (all, w) = fill_region(&r, &Options::default(), "regions[0]").unwrap();
        assert!(w.is_empty());
        // The fill lines, then the outline (round the comb, cut at its 12 corners).
        let paths: Vec<&Path> = all.iter().filter(|p| p.role == Role::Fill).collect();
        let outline: Vec<&Path> = all.iter().filter(|p| p.role == Role::Stroke).collect();
        assert_eq!(outline.len(), 12);
        assert_eq!((outline[0].id.as_str(), outline[0].cap), ("r3.o0.1", Cap::Thin));
        assert!(
            all[..paths.len()].iter().all(|p| p.role == Role::Fill),
            "outline after the fill"
        );
        // Consecutive lines of one tooth stay within the tooth: never jump across a gap.
        let mut jumps = 0;
        for pair in paths.windows(2) {
            let d = crate::geom::dist(pair[0].end(), pair[1].start());
            if d > 0.3 {
                jumps += 1;
            }
        }
        // Base column, then three teeth: at most 3 jumps between columns.
        assert!(jumps <= 3, "{jumps} jumps");
        for (n, p) in paths.iter().enumerate() {
            assert_eq!(p.id, format!("r3.{n}"));
            assert_eq!((p.role, p.cap, p.width), (Role::Fill, Cap::Wide, 0.10));
        }
    }

    #[test]
    fn short_spans_get_a_centred_min_length_line_that_stays_within_them() {
        // Default inset 0.05, thin 0.08, min length 0.02: a 0.1 m span is painted as its middle
        // 0.02 m, a 0.05 m span is dropped.
        let (inset, thin) = (0.05, 0.08);
        assert_eq!(crop((1.0, 1.1), inset, 0.02, thin), Some((1.04, 1.06)));
        assert_eq!(crop((1.0, 1.05), inset, 0.02, thin), None);
        // A long minimum length does not stretch a short span's line beyond the span.
        assert_eq!(crop((1.0, 1.1), inset, 0.3, thin), None);
        let (a, b) = crop((1.0, 1.35), inset, 0.3, thin).unwrap();
        assert!(a >= 1.0 && b <= 1.35 && (b - a - 0.3).abs() < 1e-12, "{a} {b}");
        // Long enough after the inset: just inset.
        assert_eq!(crop((1.0, 2.0), inset, 0.3, thin), Some((1.05, 1.95)));
    }

    #[test]
    fn spacing_wider_than_the_cap_warns_of_stripes() {
        let doc = |r: Region| Document {
            regions: vec![r],
            ..Document::default()
        };
        let r = region(FillRule::Nonzero, vec![square(0.0, 0.0, 1.0, 1.0)]);
        let mut c = Collect::new();
        run(doc(r.clone()), &Options::default(), &mut c).unwrap();
        assert!(c.warnings.is_empty(), "{:?}", c.warnings);
        let wide = Options {
            spacing: Some(0.15),
            ..Options::default()
        };
        let mut c = Collect::new();
        run(doc(r), &wide, &mut c).unwrap();
        let w = c.warnings;
        assert_eq!(w.len(), 1);
        assert!(w[0].what.contains("unpainted stripes"), "{}", w[0].what);
    }

    #[test]
    fn spacing_finer_than_the_document_keeps_apart_is_a_usage_error_naming_its_source() {
        let with = |spacing: Option<f64>, overlap: f64| Options {
            spacing,
            overlap,
            ..Options::default()
        };
        for s in [MIN_SPACING, 0.3 * 0.001, 0.05] {
            with(Some(s), DEFAULT_OVERLAP).check().unwrap();
        }
        let e = with(Some(1e-4), DEFAULT_OVERLAP).check().unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string().starts_with("--spacing 0.0001 m is too fine")
                && e.to_string().ends_with("use at least 0.0003 m"),
            "{e}"
        );
        // The default, 0.1 m x (1 - 0.999): not the user's --spacing.
        let e = with(None, 0.999).check().unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string().starts_with("the default spacing of 0.100 mm")
                && e.to_string().contains("--overlap")
                && e.to_string().ends_with("give --spacing of at least 0.0003 m"),
            "{e}"
        );
    }

    #[test]
    fn absurdly_fine_spacing_is_a_usage_error_not_an_exhausted_memory() {
        let r = region(FillRule::Nonzero, vec![square(0.0, 0.0, 1.0, 1000.0)]);
        let opts = Options {
            spacing: Some(1e-5),
            ..Options::default()
        };
        let e = fill_region(&r, &opts, "regions[0]").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("too fine"), "{e}");
    }

    #[test]
    fn angle_rotates_the_hatch_and_the_vertical_fan_narrows_the_spacing() {
        let r = region(FillRule::Nonzero, vec![square(0.0, 0.0, 1.0, 1.0)]);
        let a = 45f64.to_radians();
        let opts = Options {
            angle: a,
            ..Options::default()
        };
        opts.check().unwrap();
        // The vertical fan paints w cos(a) + t sin(a) across a 45 degree line.
        let Footprint::Bar { thickness, .. } = opts.footprint() else {
            panic!()
        };
        let band = 0.1 * a.cos() + thickness * a.sin();
        assert!((opts.band_width() - band).abs() < 1e-12);
        assert!((opts.spacing() - band / 2.0).abs() < 1e-12);
        let (paths, _) = fill_region(&r, &opts, "regions[0]").unwrap();
        for p in paths.iter().filter(|p| p.role == Role::Fill) {
            let d = [p.end()[0] - p.start()[0], p.end()[1] - p.start()[1]];
            assert!(
                (d[0].abs() - d[1].abs()).abs() < 1e-3,
                "45 degree lines: {:?}",
                p.points
            );
        }
        // Near vertical lines the fan would paint little more than its thickness: refused.
        let steep = Options {
            angle: 61f64.to_radians(),
            ..Options::default()
        };
        let e = steep.check().unwrap_err().to_string();
        assert!(e.contains("--angle 61.0") && e.contains("vertical"), "{e}");
        Options {
            angle: 180f64.to_radians(),
            ..Options::default()
        }
        .check()
        .unwrap();
    }

    #[test]
    fn collinear_rings_are_ignored_with_a_warning_and_a_region_of_them_is_bad_input() {
        let line = vec![[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]];
        let r = region(FillRule::Nonzero, vec![line.clone(), square(0.0, 0.0, 1.0, 1.0)]);
        let (paths, w) = fill_region(&r, &Options::default(), "regions[0]").unwrap();
        // 19 fill lines and the square's outline, a piece a side.
        assert_eq!(paths.iter().filter(|p| p.role == Role::Fill).count(), 19);
        assert_eq!(paths.iter().filter(|p| p.role == Role::Stroke).count(), 4);
        assert_eq!(w.len(), 1);
        assert!(w[0].what.starts_with("ring 0 has no area"), "{}", w[0].what);
        let r = region(FillRule::Nonzero, vec![line]);
        let e = fill_region(&r, &Options::default(), "regions[0]").unwrap_err();
        assert_eq!(
            e.to_string(),
            "regions[0].rings: region r3 has no area: the points of each ring are on one line"
        );
    }

    #[test]
    fn an_outline_is_cut_at_its_sharp_corners_and_a_round_one_stays_whole() {
        let corners = crate::plan::corners::Options::default();
        let r = region(FillRule::Nonzero, vec![square(0.0, 0.0, 1.0, 0.6)]);
        let (paths, w) = fill_region(&r, &Options::default(), "regions[0]").unwrap();
        assert!(w.is_empty(), "{w:?}");
        let outline: Vec<&Path> = paths.iter().filter(|p| p.role == Role::Stroke).collect();
        let ids: Vec<&str> = outline.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(ids, ["r3.o0.1", "r3.o0.2", "r3.o0.3", "r3.o0.4"]);
        for (k, p) in outline.iter().enumerate() {
            // A side each, 2 cm inside the edge, meeting the next at the corner.
            assert!(!p.closed && p.cap == Cap::Thin && p.width == 0.04);
            let next = outline[(k + 1) % 4];
            assert!(crate::geom::dist(p.end(), next.start()) < 1e-9, "{:?}", p.points);
            let cut = crate::plan::corners::cut_path(&p.points, false, &corners);
            assert_eq!(cut.parts.len(), 1, "no corner left in {}", p.id);
            for q in &p.points {
                let edge = q[0].min(1.0 - q[0]).min(q[1]).min(0.6 - q[1]);
                assert!((edge - 0.02).abs() < 1e-6, "{q:?}");
            }
        }
        let total: f64 = outline.iter().map(|p| p.length()).sum();
        assert!((total - 2.0 * (0.96 + 0.56)).abs() < 1e-6, "{total}");
        // A disc's outline turns smoothly: one closed stroke.
        let disc: Vec<Point> = (0..200)
            .map(|i| {
                let a = i as f64 / 200.0 * std::f64::consts::TAU;
                [1.0 + 0.5 * a.cos(), 1.0 + 0.5 * a.sin()]
            })
            .collect();
        let (paths, _) = fill_region(
            &region(FillRule::Nonzero, vec![disc]),
            &Options::default(),
            "regions[0]",
        )
        .unwrap();
        let outline: Vec<&Path> = paths.iter().filter(|p| p.role == Role::Stroke).collect();
        assert_eq!(outline.len(), 1);
        assert!(outline[0].closed && outline[0].id == "r3.o0");
        // A strip 7 cm tall: its outline's short sides, 3 cm, are closer than split-corners cuts
        // corners apart; the turn kept in a piece is said.
        let strip = region(FillRule::Nonzero, vec![square(0.0, 0.0, 1.0, 0.07)]);
        let (paths, w) = fill_region(&strip, &Options::default(), "regions[0]").unwrap();
        assert!(paths.iter().any(|p| p.role == Role::Stroke));
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].what.contains("keeps a turn sharper than split-corners cuts"),
            "{w:?}"
        );
    }

    #[test]
    fn no_outline_is_a_dot() {
        // Found by tests/it/infill.rs's property test: two crossing triangles whose inward
        // offset leaves a sliver contour of (nearly) no length.
        let r = region(
            FillRule::Nonzero,
            vec![
                vec![[2.25, -2.0], [1.0, 1.75], [2.5, -0.5]],
                vec![[3.0, 2.0], [-1.5, 1.25], [0.0, 0.0]],
            ],
        );
        let opts = Options {
            outline: true,
            ..Options::default()
        };
        let (paths, _) = fill_region(&r, &opts, "regions[0]").unwrap();
        let outlines: Vec<&Path> = paths.iter().filter(|p| p.role == Role::Stroke).collect();
        assert!(!outlines.is_empty(), "the region has outlines");
        for o in outlines {
            assert!(
                o.length() >= opts.outline_width,
                "{} is {} m long",
                o.id,
                o.length()
            );
        }
    }

    #[test]
    fn span_lists_unite_subtract_and_overlap() {
        assert_eq!(
            union(vec![(3.0, 4.0), (0.0, 1.0), (0.5, 2.0)]),
            vec![(0.0, 2.0), (3.0, 4.0)]
        );
        let a = [(0.0, 10.0), (20.0, 30.0)];
        let b = [(2.0, 3.0), (9.0, 21.0), (29.5, 40.0)];
        assert_eq!(minus(&a, &b, 0.0), vec![(0.0, 2.0), (3.0, 9.0), (21.0, 29.5)]);
        assert_eq!(minus(&a, &b, 2.5), vec![(3.0, 9.0), (21.0, 29.5)]);
        assert_eq!(overlap(&a, &b), 1.0 + 1.0 + 1.0 + 0.5);
        assert_eq!(length(&a), 20.0);
    }

    #[test]
    fn convex_spans_follow_the_polygons_bottom_to_top() {
        let mut c = Convex::new(vec![
            square(0.0, 0.0, 1.0, 1.0),
            vec![[2.0, 0.5], [4.0, 0.5], [3.0, 1.5]],
            square(0.5, 0.2, 1.5, 0.4),
        ]);
        assert_eq!(c.at(-0.5), vec![]);
        assert_eq!(c.at(0.3), vec![(0.0, 1.5)]);
        let at1 = c.at(1.0);
        assert_eq!(at1.len(), 2);
        assert_eq!(at1[0], (0.0, 1.0));
        assert!((at1[1].0 - 2.5).abs() < 1e-12 && (at1[1].1 - 3.5).abs() < 1e-12);
        assert_eq!(c.at(2.0), vec![]);
    }

    /// The painted share of `region` by exact polygon booleans (`i_overlay`): the union of the
    /// paths' footprints intersected with the region.
    fn exact_coverage(region: &Region, paths: &[Path]) -> f64 {
        use crate::plan::scene;
        use i_overlay::core::fill_rule::FillRule as IFill;
        use i_overlay::float::simplify::SimplifyShape;
        let shape = scene::from_rings(&region.rings, region.fill_rule == FillRule::Evenodd);
        let mut contours: Vec<Vec<Point>> = paths.iter().flat_map(footprint).collect();
        for p in paths.iter().filter(|p| p.cap == Cap::Thin) {
            // Round ends (the capsules' polygons are 16-gons; add finer discs at the ends).
            for q in [p.start(), p.end()] {
                contours.push(
                    (0..64)
                        .map(|k| {
                            let a = k as f64 * std::f64::consts::TAU / 64.0;
                            [q[0] + p.width / 2.0 * a.cos(), q[1] + p.width / 2.0 * a.sin()]
                        })
                        .collect(),
                );
            }
        }
        let painted = contours.simplify_shape(IFill::NonZero);
        scene::area(&scene::intersection(&shape, &painted)) / scene::area(&shape)
    }

    #[test]
    fn detail_narrower_than_the_fan_gets_thin_lines_and_the_coverage_is_measured() {
        // A 1 m square with a 6 cm wide, 0.4 m tall spike on top and a slanted side: the fan
        // cannot paint the spike (narrower than --thin, 8 cm), the thin cap (4 cm) can.
        let spiked = |w: f64| {
            vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [1.3, 1.0],
                [0.5 + w, 1.0],
                [0.5 + w, 1.4],
                [0.5, 1.4],
                [0.5, 1.0],
                [0.0, 1.0],
            ]
        };
        let opts = Options::default();
        // A spike narrower than the thin cap: a line across it would paint more outside than it
        // covers, so none is made there.
        let narrow = region(FillRule::Nonzero, vec![spiked(0.02)]);
        let (wide, _) = fill_region(&narrow, &opts, "regions[0]").unwrap();
        let (thin, _) = detail_lines(&narrow, &wide, &opts);
        assert!(
            thin.iter().all(|p| p.start()[1] < 1.05),
            "no thin line across a 2 cm spike"
        );
        // A 1 m square with a slanted side and a horizontal arm 3 cm tall and 0.6 m long: the
        // fan's lines, 5 cm apart, each keep only what their 2.5 cm band holds, so they miss the
        // arm; a thin line runs along it.
        let r = region(
            FillRule::Nonzero,
            vec![vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [1.0, 0.51],
                [1.6, 0.51],
                [1.6, 0.54],
                [1.0, 0.54],
                [1.2, 1.0],
                [0.0, 1.0],
            ]],
        );
        let (wide, _) = fill_region(&r, &opts, "regions[0]").unwrap();
        let (thin, coverage) = detail_lines(&r, &wide, &opts);
        assert!(!thin.is_empty());
        for (n, p) in thin.iter().enumerate() {
            assert_eq!(p.id, format!("r3.d{n}"));
            assert_eq!((p.role, p.cap, p.width), (Role::Fill, Cap::Thin, 0.04));
            assert!(p.length() >= opts.min_length - 1e-9, "{} {}", p.id, p.length());
        }
        // The arm is painted along its length.
        let arm: f64 = thin
            .iter()
            .filter(|p| (0.51..0.54).contains(&p.start()[1]))
            .map(|p| (p.start()[0].max(p.end()[0]).min(1.6) - p.start()[0].min(p.end()[0]).max(1.0)).max(0.0))
            .sum();
        assert!(arm > 0.5, "{arm} m of thin line along the 0.6 m arm: {thin:?}");
        let all: Vec<Path> = wide.iter().chain(&thin).cloned().collect();
        let exact = exact_coverage(&r, &all);
        let wide_only = exact_coverage(&r, &wide);
        assert!(exact > wide_only + 0.005, "{exact} {wide_only}");
        assert!(
            (coverage - exact).abs() < 0.005,
            "measured {coverage}, exact {exact}"
        );
        // Without the thin pass, the coverage of the wide lines alone.
        let none = Options {
            no_detail: true,
            ..Options::default()
        };
        let (nothing, c) = detail_lines(&r, &wide, &none);
        assert!(nothing.is_empty());
        assert!((c - wide_only).abs() < 0.005, "measured {c}, exact {wide_only}");
    }

    #[test]
    fn a_region_the_caps_cannot_paint_is_warned_with_its_id_and_coverage() {
        let doc = Document {
            regions: vec![
                Region::new(
                    "hair",
                    Color::BLACK,
                    FillRule::Nonzero,
                    vec![square(0.0, 0.0, 0.012, 1.0)],
                ),
                Region::new(
                    "ok",
                    Color::BLACK,
                    FillRule::Nonzero,
                    vec![square(1.0, 0.0, 2.0, 1.0)],
                ),
            ],
            ..Document::default()
        };
        let low = low_coverage_warnings(doc);
        assert_eq!(low.len(), 1, "{low:?}");
        assert!(
            low[0].what.contains("1 region(s)") && low[0].what.contains("hair 0.0%"),
            "{}",
            low[0].what
        );
    }

    /// The warnings about regions painted under 95% of their area when `doc` is filled with the
    /// defaults.
    fn low_coverage_warnings(doc: Document) -> Vec<Warning> {
        let mut c = Collect::new();
        run(doc, &Options::default(), &mut c).unwrap();
        c.warnings
            .into_iter()
            .filter(|w| w.what.contains("painted under 95%"))
            .collect()
    }

    #[test]
    fn the_coverage_warning_names_the_svg_elements_grouped_worst_first() {
        // Seven regions, each a 20 cm square and a hairline strip (narrower than the thin
        // cap, left unpainted) that grows from region to region, so the coverage falls; all from
        // SVG elements but the last. A 1 m square is painted whole. One warning line: the count,
        // the five worst first with their elements, then "...".
        let mut regions: Vec<Region> = (0..7)
            .map(|k| {
                let x = k as f64 * 0.5;
                let strip = 0.1 * (k + 2) as f64;
                let mut r = Region::new(
                    format!("r{k}"),
                    Color::BLACK,
                    FillRule::Nonzero,
                    vec![
                        square(x, 0.0, x + 0.2, 0.2),
                        square(x + 0.3, 0.0, x + 0.312, strip),
                    ],
                );
                if k != 6 {
                    r.source = Some(format!("hair{k}"));
                }
                r
            })
            .collect();
        let mut ok = Region::new(
            "big",
            Color::BLACK,
            FillRule::Nonzero,
            vec![square(1.0, 0.0, 2.0, 1.0)],
        );
        ok.source = Some("field".into());
        regions.push(ok);
        let doc = Document {
            regions,
            ..Document::default()
        };
        let low = low_coverage_warnings(doc);
        assert_eq!(low.len(), 1, "{low:?}");
        let what = &low[0].what;
        assert!(what.starts_with("7 region(s) painted under 95%"), "{what}");
        let listed: Vec<&str> = what
            .split(": ")
            .nth(1)
            .expect("a list after the colon")
            .split(", ")
            .collect();
        assert_eq!(listed.len(), 6, "five regions and ...: {what}");
        assert_eq!(listed[5], "...");
        let names: Vec<&str> = listed[..5]
            .iter()
            .map(|e| e.rsplit_once(' ').expect("name then coverage").0)
            .collect();
        assert_eq!(
            names,
            [
                "r6",
                "r5 (element 'hair5')",
                "r4 (element 'hair4')",
                "r3 (element 'hair3')",
                "r2 (element 'hair2')"
            ]
        );
        let coverages: Vec<f64> = listed[..5]
            .iter()
            .map(|e| {
                e.rsplit_once(' ')
                    .unwrap()
                    .1
                    .trim_end_matches('%')
                    .parse()
                    .unwrap()
            })
            .collect();
        assert!(coverages.windows(2).all(|w| w[0] <= w[1]), "worst first: {what}");
        assert!(!what.contains("field") && !what.contains("big"), "{what}");
    }

    #[test]
    fn outline_goes_round_each_ring_inside() {
        let r = region(
            FillRule::Evenodd,
            vec![square(0.0, 0.0, 1.0, 1.0), square(0.4, 0.4, 0.6, 0.6)],
        );
        let opts = Options {
            outline: true,
            ..Options::default()
        };
        let (paths, _) = fill_region(&r, &opts, "regions[0]").unwrap();
        let outlines: Vec<&Path> = paths.iter().filter(|p| p.role == Role::Stroke).collect();
        // Both rings, each cut at its four corners into sides that chain round it.
        assert_eq!(outlines.len(), 8);
        for (k, o) in outlines.iter().enumerate() {
            let ring = k / 4;
            assert_eq!(o.id, format!("r3.o{ring}.{}", k % 4 + 1));
            let next = outlines[ring * 4 + (k + 1) % 4];
            assert!(crate::geom::dist(o.end(), next.start()) < 1e-9);
            for q in &o.points {
                let inner = q[0] > 0.39 && q[0] < 0.61 && q[1] > 0.39 && q[1] < 0.61;
                let outer_ok = q[0] > 0.0 && q[0] < 1.0 && q[1] > 0.0 && q[1] < 1.0;
                assert!(outer_ok && !(inner && q[0] > 0.4 && q[0] < 0.6 && q[1] > 0.4 && q[1] < 0.6));
            }
        }
    }
}
