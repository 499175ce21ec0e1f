//! `preview`: a path document drawn the way an operator needs to see it, as SVG (and PNG through
//! resvg).
//!
//! What is drawn, bottom to top (docs/tools/preview.md has the colours):
//! - a legend band at the top, its keys flowed into as many lines as the image's width needs;
//! - the wall ([`crate::inspect::wall_rect`]: from the ground, `origin_height` below the frame's
//!   origin, to its top), filled with `wall.background` when known, with a grey outline;
//! - a metre grid numbered along the bottom and left, and the minimum-height line
//!   ([`Options::grid`], [`Options::min_height`]), under the paint;
//! - the documents of [`svg_over`]'s `under` (the plan an eraser patch covers), faded;
//! - regions, shaded: their colour at 35 % opacity, by their fill rule, with a thin outline;
//! - lead-ins and lead-outs as thin orange lines (`#ff7f00`), under the paths;
//! - paths in their colour as their cap paints them ([`crate::footprint`], the simulator's
//!   model): the thin cap's round-ended line of its width, the wide cap's flat vertical fan as the
//!   bars it sweeps (a band with straight ends moving sideways, a thin line moving up), in drawing
//!   order. The drawing order is shown as saturation: path `i` of `n` is its colour mixed with
//!   white, from 30 % colour for the first path to full colour for the last, so early paths look
//!   pale and later ones cover them at full strength. Eraser patches keep their own colour inside
//!   a dark dashed edge, visible over the wall and over the art they hide. Paths outside
//!   [`Options::focus`] (`--flight`, `--paths`) are light grey, with no leads, travel or labels;
//! - travel between consecutive paths (from the end of one flown line, lead-out included, to the
//!   start of the next, lead-in included) as thin yellow lines (`#e6c200`); no travel is drawn
//!   between paths of different `flights` (the drone lands in between);
//! - a dot at each path's start and its index in `paths` next to it, so the operator can pick
//!   `fly --paths 12..30`. Labels that would overlap one already placed (an R-tree of label boxes)
//!   try the four corners around the start and are skipped when all collide; they are placed by
//!   priority: flight starts, then multiples of 100, of 10, of 5, then the rest, each by index. A
//!   flight's first path is always labelled (`120 (F3)`, bold), over others if it must be.
//!
//! The true-colour proof for the artist is [`crate::render::proof`].
//!
//! The SVG uses pixels (`--px-per-m`, default [`PX_PER_M`]: a 30 m wall is about 3000 px wide),
//! one `<path>` per document path with coordinates rounded to 0.1 px and repeated pixels left
//! out, and one `<path>` for all travel, all leads and all start dots, so that 10k-path murals
//! stay compact. [`png`] rasterises it with resvg, with the system fonts for the labels; without
//! fonts the labels are left out of the PNG (with a warning), not an error.
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Path, Role};
//! use muralist::render::preview::{Options, svg};
//! let mut doc = Document::default();
//! doc.paths.push(Path::new("p0", Role::Stroke, Color([255, 0, 0]), Cap::Thin, 0.05,
//!     vec![[0.0, 0.0], [1.0, 0.0]]));
//! let p = svg(&doc, &Options::default()).unwrap();
//! assert!(p.svg.starts_with("<svg") && p.svg.contains(">0</text>"));
//! ```

use crate::doc::{Cap, Color, Document, FillRule, Point, Role};
use crate::error::{Error, Result, Warning};
use rstar::primitives::Rectangle;
use rstar::{AABB, RTree};
use std::fmt::Write as _;
use std::ops::Range;

/// Default scale, pixels per metre: a 30 m wall gives a ~3000 px image.
pub const PX_PER_M: f64 = 100.0;
/// Default label font size, pixels.
pub const LABEL_PX: f64 = 14.0;
/// Largest image side, pixels; a larger preview is scaled down to fit.
pub const MAX_SIDE_PX: f64 = 16_000.0;
/// Largest image area, pixels (about 256 MB of RGBA); a larger preview is scaled down to fit.
pub const MAX_AREA_PX: f64 = 64.0e6;
/// Largest label font size, pixels: labels and the legend (about 8 label sizes of fixed margins)
/// stay well inside the largest image.
pub const MAX_LABEL_PX: f64 = MAX_SIDE_PX / 40.0;
/// Colour of travel lines.
pub const TRAVEL: &str = "#e6c200";
/// Colour of lead-ins and lead-outs.
pub const LEAD: &str = "#ff7f00";
/// Colour of the dashed edge drawn around eraser patches.
pub const ERASE_EDGE: &str = "#303030";
/// Colour of the minimum-height line.
pub const MIN_HEIGHT: &str = "#e00070";
/// Colour of paths outside `--flight` / `--paths`.
pub const OUT_OF_FOCUS: &str = "#d0d0d0";
/// Share of a path's colour for the first path (the last has all of it).
const FIRST_SATURATION: f64 = 0.3;
/// Font families asked for, in order.
const FONT_FAMILY: &str = "DejaVu Sans, Liberation Sans, Arial, Helvetica, sans-serif";

/// How to draw a preview.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Pixels per metre.
    pub px_per_m: f64,
    /// Draw path indices (flight starts are labelled even without).
    pub labels: bool,
    /// Label font size, pixels.
    pub label_px: f64,
    /// Draw the metre grid and the minimum-height line.
    pub grid: bool,
    /// Height above ground of the minimum-height line, metres (as `extend-paths --min-height`).
    pub min_height: f64,
    /// Only these path indices are drawn in full (the rest pale grey, for context); all when
    /// `None`. Labels keep the indices of the whole document.
    pub focus: Option<Range<usize>>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            px_per_m: PX_PER_M,
            labels: true,
            label_px: LABEL_PX,
            grid: true,
            min_height: crate::plan::extend::DEFAULT_MIN_HEIGHT,
            focus: None,
        }
    }
}

/// A rendered preview.
#[derive(Debug, Clone)]
pub struct Preview {
    /// The SVG text.
    pub svg: String,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The scale used, pixels per metre (smaller than asked when the image had to shrink).
    pub px_per_m: f64,
    /// Labels written.
    pub labels: usize,
    /// Labels left out because they would overlap others.
    pub labels_skipped: usize,
    /// What the user should know.
    pub warnings: Vec<Warning>,
}

/// Maps wall metres (y up) to image pixels (y down).
#[derive(Debug, Clone, Copy)]
struct View {
    min_x: f64,
    max_y: f64,
    k: f64,
    left: f64,
    top: f64,
}

impl View {
    fn px(&self, p: Point) -> [f64; 2] {
        [
            self.left + (p[0] - self.min_x) * self.k,
            self.top + (self.max_y - p[1]) * self.k,
        ]
    }
}

/// Appends `v` rounded to 0.1 (no trailing `.0`).
fn num(out: &mut String, v: f64) {
    let n = (v * 10.0).round() as i64;
    if n < 0 {
        out.push('-');
    }
    let a = n.unsigned_abs();
    let _ = write!(out, "{}", a / 10);
    if !a.is_multiple_of(10) {
        out.push('.');
        out.push(char::from(b'0' + (a % 10) as u8));
    }
}

/// Appends `M x y L x y ...` for a polyline, leaving out points that round to the previous one.
fn polyline(out: &mut String, view: &View, pts: &[Point], close: bool) {
    let mut last: Option<(i64, i64)> = None;
    let mut n = 0;
    for &p in pts {
        let [x, y] = view.px(p);
        let key = ((x * 10.0).round() as i64, (y * 10.0).round() as i64);
        if last == Some(key) {
            continue;
        }
        out.push(if last.is_none() { 'M' } else { 'L' });
        num(out, x);
        out.push(' ');
        num(out, y);
        last = Some(key);
        n += 1;
    }
    if n == 1 {
        // A path shorter than a pixel: draw it as a dot.
        out.push_str("h0.1");
    }
    if close {
        out.push('Z');
    }
}

/// Mixes a colour with white: `f` = 1 keeps it, 0 gives white.
fn pale(c: Color, f: f64) -> Color {
    let mix = |v: u8| (255.0 - (255.0 - f64::from(v)) * f).round().clamp(0.0, 255.0) as u8;
    Color([mix(c.0[0]), mix(c.0[1]), mix(c.0[2])])
}

/// Draws `doc` as an SVG preview.
pub fn svg(doc: &Document, opts: &Options) -> Result<Preview> {
    svg_over(doc, &[], opts)
}

/// One entry of the legend: a swatch (a line in a colour, dashed or not) and a text, or a text.
struct Key {
    swatch: Option<(String, Option<&'static str>)>,
    text: String,
}

/// Estimated width of `text` at font size `fs`, pixels (generous: 0.62 em a character).
fn text_px(text: &str, fs: f64) -> f64 {
    0.62 * fs * text.chars().count() as f64
}

/// Lays the legend's keys out in lines no wider than `width` px: (line, x) of each key, and the
/// number of lines. A key wider than the line gets a line of its own.
fn legend_layout(keys: &[Key], fs: f64, width: f64) -> (Vec<(usize, f64)>, usize) {
    let mut out = Vec::with_capacity(keys.len());
    let (mut line, mut x) = (0, 4.0);
    for k in keys {
        let w = key_px(k, fs);
        if x > 4.0 && x + w > width - 4.0 {
            line += 1;
            x = 4.0;
        }
        out.push((line, x));
        x += w + fs;
    }
    (out, line + 1)
}

fn key_px(k: &Key, fs: f64) -> f64 {
    k.swatch.as_ref().map_or(0.0, |_| 2.0 * fs + 4.0) + text_px(&k.text, fs)
}

/// Draws `doc` as an SVG preview over `under` (documents drawn first, pale and without labels:
/// the plan an eraser patch covers).
pub fn svg_over(doc: &Document, under: &[&Document], opts: &Options) -> Result<Preview> {
    if !(opts.px_per_m.is_finite() && opts.px_per_m > 0.0) {
        return Err(Error::Usage("--px-per-m: must be a positive number".into()));
    }
    if !(opts.label_px.is_finite() && opts.label_px > 0.0) {
        return Err(Error::Usage(
            "--label-size: must be a positive number of pixels".into(),
        ));
    }
    // Bounded by design: labels and the legend take room in pixels that no shrinking of the
    // scale can give back, so their size is limited by the largest image.
    if opts.label_px > MAX_LABEL_PX {
        return Err(Error::Usage(format!(
            "--label-size {} px is too large: at most {MAX_LABEL_PX} px (the image is at most \
             {MAX_SIDE_PX} px a side)",
            opts.label_px
        )));
    }
    if let Some(i) = doc.paths.iter().position(|p| p.points.is_empty()) {
        return Err(Error::invalid(
            format!("paths[{i}].points"),
            "a path needs at least one point",
        ));
    }
    let mut warnings = Vec::new();
    let focused = |i: usize| opts.focus.as_ref().is_none_or(|r| r.contains(&i));
    let wall_box =
        crate::inspect::wall_rect(doc).or_else(|| under.iter().find_map(|d| crate::inspect::wall_rect(d)));
    let background = doc.wall.as_ref().and_then(|w| w.background).or_else(|| {
        under
            .iter()
            .find_map(|d| d.wall.as_ref().and_then(|w| w.background))
    });
    let origin = doc.wall.as_ref().map_or(0.0, |w| w.origin_height);
    let leads = doc
        .paths
        .iter()
        .flat_map(|p| p.lead_in.iter().chain(p.lead_out.iter()).flatten());
    let wall_pts = wall_box.map(|w| [[w[0], w[1]], [w[2], w[3]]]);
    let mut bounds = crate::doc::bounds_of(
        doc.paths
            .iter()
            .flat_map(|p| p.points.iter())
            .chain(doc.regions.iter().flat_map(|r| r.rings.iter().flatten()))
            .chain(leads)
            .chain(
                under
                    .iter()
                    .flat_map(|d| d.paths.iter().flat_map(|p| p.points.iter())),
            )
            .chain(wall_pts.iter().flatten()),
    )
    .unwrap_or_else(|| {
        warnings.push(Warning::new("", "the document draws nothing"));
        [0.0, 0.0, 1.0, 1.0]
    });
    // Give a degenerate (a horizontal line) extent some size.
    for (lo, hi) in [(0, 2), (1, 3)] {
        if bounds[hi] - bounds[lo] < 1e-6 {
            bounds[lo] -= 0.05;
            bounds[hi] += 0.05;
        }
    }
    let (wm, hm) = (bounds[2] - bounds[0], bounds[3] - bounds[1]);
    let margin_m = 0.03 * wm.max(hm);
    let fs = opts.label_px;
    let label_room = 3.0 * fs;
    let n = doc.paths.len();
    let flight_of = |i: usize| doc.flights.iter().position(|f| f.paths[0] <= i && i < f.paths[1]);

    // The legend's keys, laid out once the width is known.
    let mut keys = vec![
        Key {
            swatch: Some((TRAVEL.to_string(), None)),
            text: "travel".into(),
        },
        Key {
            swatch: Some((LEAD.to_string(), None)),
            text: "lead-in/out".into(),
        },
    ];
    if doc.paths.iter().any(|p| p.role == Role::Erase) {
        keys.push(Key {
            swatch: Some((ERASE_EDGE.to_string(), Some("4 2"))),
            text: "eraser patch edge".into(),
        });
    }
    if opts.grid {
        keys.push(Key {
            swatch: Some((MIN_HEIGHT.to_string(), Some("6 3"))),
            text: format!("min height {} m", crate::show::fixed(opts.min_height, 2)),
        });
    }
    keys.push(Key {
        swatch: None,
        text: format!("{n} paths, {} regions", doc.regions.len()),
    });
    if !under.is_empty() {
        keys.push(Key {
            swatch: None,
            text: "faded: the plan underneath".into(),
        });
    }
    if opts.focus.is_some() {
        keys.push(Key {
            swatch: None,
            text: "grey: paths not shown".into(),
        });
    }
    keys.push(Key {
        swatch: None,
        text: "number: path index at its start".into(),
    });
    // The flight label's key, with a flight whose label the picture has: the first whose first
    // path is in focus (none without flights, or with none in focus).
    if let Some(f) = doc.flights.iter().position(|f| focused(f.paths[0])) {
        let f = f + 1;
        keys.push(Key {
            swatch: None,
            text: format!("(F{f}): first path of flight {f}"),
        });
    }
    keys.push(Key {
        swatch: None,
        text: "pale to full colour: drawn early to late".into(),
    });
    let widest_key = keys.iter().map(|k| key_px(k, fs)).fold(0.0, f64::max) + 8.0;
    let line_px = (fs * 1.4).ceil();

    let mut k = opts.px_per_m;
    let size = |k: f64| {
        let margin = margin_m * k + label_room;
        let w = (wm * k + 2.0 * margin).ceil().max(widest_key.ceil());
        let (_, lines) = legend_layout(&keys, fs, w);
        let legend_px = lines as f64 * line_px + (fs * 0.6).ceil();
        (w, (hm * k + 2.0 * margin + legend_px).ceil(), margin, legend_px)
    };
    let (mut w, mut h, _, _) = size(k);
    if w > MAX_SIDE_PX || h > MAX_SIDE_PX || w * h > MAX_AREA_PX {
        // The margins and the legend in pixels do not shrink with the scale: shrink until the
        // image fits, a bounded number of times (each at least 2 %); if the fixed part alone is
        // too large (a large label size with many legend keys), say so.
        let too_large = |w: f64, h: f64| w > MAX_SIDE_PX || h > MAX_SIDE_PX || w * h > MAX_AREA_PX;
        for _ in 0..200 {
            if !too_large(w, h) {
                break;
            }
            let shrink = (MAX_SIDE_PX / w)
                .min(MAX_SIDE_PX / h)
                .min((MAX_AREA_PX / (w * h)).sqrt());
            k *= shrink * 0.98;
            (w, h, _, _) = size(k);
        }
        if too_large(w, h) {
            return Err(Error::Usage(format!(
                "--label-size {} px: the labels and legend alone need {w} x {h} px, more than the \
                 largest image ({MAX_SIDE_PX} px a side, {} Mpx); give a smaller --label-size",
                opts.label_px,
                MAX_AREA_PX / 1e6
            )));
        }
        warnings.push(Warning::new(
            "",
            format!(
                "the image would be too large at {} px/m: drawn at {:.2} px/m",
                opts.px_per_m, k
            ),
        ));
    }
    let (_, _, margin, legend_px) = size(k);
    let view = View {
        min_x: bounds[0],
        max_y: bounds[3],
        k,
        left: margin,
        top: margin + legend_px,
    };
    let (width, height) = (w as u32, h as u32);

    let mut s = String::with_capacity(256 + doc.paths.len() * 64);
    let _ = write!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" \
         viewBox=\"0 0 {width} {height}\">\n<title>muralist preview</title>\n\
         <!-- {} paths, {} regions; {k} px per metre; wall origin at pixel (",
        doc.paths.len(),
        doc.regions.len(),
    );
    let o = view.px([0.0, 0.0]);
    num(&mut s, o[0]);
    s.push_str(", ");
    num(&mut s, o[1]);
    s.push_str(") -->\n");
    let _ = writeln!(
        s,
        "<rect width=\"{width}\" height=\"{height}\" fill=\"#ffffff\"/>"
    );

    // Wall: x from 0 to its width, y from the ground to its top (see inspect::wall_rect).
    if let Some(wb) = wall_box {
        let a = view.px([wb[0], wb[3]]);
        s.push_str("<rect id=\"wall\" x=\"");
        num(&mut s, a[0]);
        s.push_str("\" y=\"");
        num(&mut s, a[1]);
        s.push_str("\" width=\"");
        num(&mut s, (wb[2] - wb[0]) * k);
        s.push_str("\" height=\"");
        num(&mut s, (wb[3] - wb[1]) * k);
        let fill = background.map_or("none".to_string(), |c| c.to_string());
        let _ = writeln!(s, "\" fill=\"{fill}\" stroke=\"#808080\" stroke-width=\"1.5\"/>");
    }

    // The metre grid, under everything painted, with its numbers along the bottom and left.
    let grid_area = wall_box.unwrap_or(bounds);
    if opts.grid {
        let step = crate::render::proof::grid_step(k);
        let (xs, ys) = crate::render::proof::grid_lines(grid_area, step);
        let mut d = String::new();
        for &x in &xs {
            polyline(&mut d, &view, &[[x, grid_area[1]], [x, grid_area[3]]], false);
        }
        for &y in &ys {
            polyline(&mut d, &view, &[[grid_area[0], y], [grid_area[2], y]], false);
        }
        let _ = writeln!(
            s,
            "<path id=\"grid\" fill=\"none\" stroke=\"#000000\" stroke-opacity=\"0.15\" stroke-width=\"1\" d=\"{d}\"/>"
        );
        let gs = (fs * 0.75).round();
        let _ = writeln!(
            s,
            "<g id=\"grid-labels\" font-family=\"{FONT_FAMILY}\" font-size=\"{gs}\" fill=\"#606060\">"
        );
        let bottom = view.px([0.0, grid_area[1]])[1] + gs + 2.0;
        for &x in &xs {
            let p = view.px([x, 0.0]);
            let t = crate::show::fixed(x, 0);
            s.push_str("<text x=\"");
            num(&mut s, p[0] - text_px(&t, gs) / 2.0);
            s.push_str("\" y=\"");
            num(&mut s, bottom);
            let _ = writeln!(s, "\">{t}</text>");
        }
        let left = view.px([grid_area[0], 0.0])[0] - 3.0;
        for &y in &ys {
            let p = view.px([0.0, y]);
            let t = crate::show::fixed(y, 0);
            s.push_str("<text x=\"");
            num(&mut s, left - text_px(&t, gs));
            s.push_str("\" y=\"");
            num(&mut s, p[1] + gs * 0.35);
            let _ = writeln!(s, "\">{t}</text>");
        }
        s.push_str("</g>\n");
    }

    // The minimum-height line, under the paint: the drone flies nowhere below it.
    if opts.grid {
        let y = opts.min_height - origin;
        let a = view.px([grid_area[0], y]);
        let b = view.px([grid_area[2], y]);
        let _ = write!(
            s,
            "<path id=\"min-height\" fill=\"none\" stroke=\"{MIN_HEIGHT}\" stroke-width=\"1.5\" stroke-dasharray=\"6 3\" d=\"M"
        );
        num(&mut s, a[0]);
        s.push(' ');
        num(&mut s, a[1]);
        s.push('H');
        num(&mut s, b[0]);
        s.push_str("\"/>\n");
    }

    // The plans underneath, faded, without leads, travel or labels.
    for d in under {
        s.push_str("<g class=\"under\" opacity=\"0.45\" fill=\"none\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n");
        for r in &d.regions {
            let _ = write!(s, "<path fill=\"{}\" stroke=\"none\" d=\"", r.color);
            for ring in &r.rings {
                polyline(&mut s, &view, ring, true);
            }
            s.push_str("\"/>\n");
        }
        for p in &d.paths {
            let _ = write!(s, "<path stroke=\"{}\" stroke-width=\"", p.color);
            num(&mut s, (p.width * k).max(0.8));
            s.push_str("\" d=\"");
            polyline(&mut s, &view, &p.points, false);
            s.push_str("\"/>\n");
        }
        s.push_str("</g>\n");
    }

    // Regions.
    if !doc.regions.is_empty() {
        s.push_str("<g id=\"regions\" fill-opacity=\"0.35\" stroke-opacity=\"0.6\" stroke-width=\"1\">\n");
        for r in &doc.regions {
            let rule = match r.fill_rule {
                FillRule::Nonzero => "nonzero",
                FillRule::Evenodd => "evenodd",
            };
            let _ = write!(
                s,
                "<path fill=\"{}\" stroke=\"{}\" fill-rule=\"{rule}\" d=\"",
                r.color, r.color
            );
            for ring in &r.rings {
                polyline(&mut s, &view, ring, true);
            }
            s.push_str("\"/>\n");
        }
        s.push_str("</g>\n");
    }

    // Leads, under the paths: only what sticks out beyond the paint shows.
    let mut d = String::new();
    for (_, p) in doc.paths.iter().enumerate().filter(|(i, _)| focused(*i)) {
        for lead in p.lead_in.iter().chain(p.lead_out.iter()) {
            polyline(&mut d, &view, lead, false);
        }
    }
    if !d.is_empty() {
        let _ = writeln!(
            s,
            "<path id=\"leads\" fill=\"none\" stroke=\"{LEAD}\" stroke-width=\"1.5\" d=\"{d}\"/>"
        );
    }

    // Paths, pale to full in drawing order; those out of focus grey. Eraser patches in their
    // colour inside a dark dashed edge, so they show over the wall and over the art they hide.
    s.push_str("<g id=\"paths\" fill=\"none\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n");
    for (i, p) in doc.paths.iter().enumerate() {
        let f = if n > 1 {
            FIRST_SATURATION + (1.0 - FIRST_SATURATION) * i as f64 / (n - 1) as f64
        } else {
            1.0
        };
        let width = (p.width * k).max(0.8);
        let cap = if p.cap == Cap::Wide {
            " stroke-linecap=\"butt\""
        } else {
            ""
        };
        let in_focus = focused(i);
        // The wide cap's flat vertical fan: the bars it sweeps (crate::footprint), as filled
        // polygons, so a slanted or vertical wide line shows what the fan really paints (an
        // eraser patch's too: what it covers is what the fan sprays).
        let fan = (p.cap == Cap::Wide)
            .then(|| {
                let fp = crate::footprint::Footprint::of_path(p);
                let mut pts = p.points.clone();
                if p.closed && pts.len() > 2 {
                    pts.push(pts[0]);
                }
                crate::footprint::sweep(&pts, &fp)
            })
            .flatten();
        if p.role == Role::Erase && in_focus {
            let _ = write!(
                s,
                "<path class=\"erase-edge\" stroke=\"{ERASE_EDGE}\" stroke-dasharray=\"4 2\" stroke-width=\""
            );
            match &fan {
                Some(polys) => {
                    // Around the fan's bars: 1.5 px outside them once the patch covers the rest.
                    s.push_str("3\" d=\"");
                    for poly in polys {
                        polyline(&mut s, &view, poly, true);
                    }
                }
                None => {
                    num(&mut s, width + 3.0);
                    let _ = write!(s, "\"{cap} d=\"");
                    polyline(&mut s, &view, &p.points, false);
                }
            }
            s.push_str("\"/>\n");
        }
        let colour = if !in_focus {
            OUT_OF_FOCUS.to_string()
        } else if p.role == Role::Erase {
            p.color.to_string()
        } else {
            pale(p.color, f).to_string()
        };
        if let Some(polys) = &fan {
            let _ = write!(s, "<path fill=\"{colour}\" stroke=\"none\" d=\"");
            for poly in polys {
                polyline(&mut s, &view, poly, true);
            }
            s.push_str("\"/>\n");
            continue;
        }
        let _ = write!(s, "<path stroke=\"{colour}\" stroke-width=\"");
        num(&mut s, width);
        let _ = write!(s, "\"{cap} d=\"");
        polyline(&mut s, &view, &p.points, false);
        s.push_str("\"/>\n");
    }
    s.push_str("</g>\n");

    // Travel between paths in focus, not across flights.
    let mut d = String::new();
    for (i, w2) in doc.paths.windows(2).enumerate() {
        if !(focused(i) && focused(i + 1)) {
            continue;
        }
        if !doc.flights.is_empty() && flight_of(i) != flight_of(i + 1) {
            continue;
        }
        let from = w2[0]
            .lead_out
            .as_ref()
            .and_then(|l| l.last())
            .copied()
            .unwrap_or(w2[0].end());
        let to = w2[1]
            .lead_in
            .as_ref()
            .and_then(|l| l.first())
            .copied()
            .unwrap_or(w2[1].start());
        polyline(&mut d, &view, &[from, to], false);
    }
    if !d.is_empty() {
        let _ = writeln!(
            s,
            "<path id=\"travel\" fill=\"none\" stroke=\"{TRAVEL}\" stroke-width=\"1\" d=\"{d}\"/>"
        );
    }

    // Start dots and labels.
    let (mut labels, mut skipped) = (0, 0);
    let shown: Vec<usize> = (0..n).filter(|&i| focused(i)).collect();
    if !shown.is_empty() {
        // Dots as tiny round-capped strokes: 4 px across, a dozen bytes each.
        let mut d = String::new();
        for &i in &shown {
            let [x, y] = view.px(doc.paths[i].start());
            d.push('M');
            num(&mut d, x);
            d.push(' ');
            num(&mut d, y);
            d.push_str("h.1");
        }
        let _ = writeln!(
            s,
            "<path id=\"starts\" fill=\"none\" stroke=\"#202020\" stroke-width=\"4\" \
             stroke-linecap=\"round\" d=\"{d}\"/>"
        );
    }
    let flight_start = |i: usize| doc.flights.iter().position(|f| f.paths[0] == i);
    let any_flight_start = shown.iter().any(|&i| flight_start(i).is_some());
    if (opts.labels || any_flight_start) && !shown.is_empty() {
        let _ = writeln!(
            s,
            "<g id=\"labels\" font-family=\"{FONT_FAMILY}\" font-size=\"{}\" fill=\"#101010\" \
             stroke=\"#ffffff\" stroke-width=\"3\" stroke-linejoin=\"round\" paint-order=\"stroke\">",
            opts.label_px
        );
        let mut order: Vec<(u8, usize)> = shown
            .iter()
            .filter(|&&i| opts.labels || flight_start(i).is_some())
            .map(|&i| {
                let rank = if flight_start(i).is_some() {
                    0
                } else if i.is_multiple_of(100) {
                    1
                } else if i.is_multiple_of(10) {
                    2
                } else if i.is_multiple_of(5) {
                    3
                } else {
                    4
                };
                (rank, i)
            })
            .collect();
        order.sort_unstable();
        let mut placed: RTree<Rectangle<[f64; 2]>> = RTree::new();
        let legend_bottom = legend_px;
        let mut text = String::new();
        let mut bodies: Vec<(usize, String)> = Vec::new();
        for (rank, i) in order {
            let [x, y] = view.px(doc.paths[i].start());
            text.clear();
            match flight_start(i) {
                Some(f) => {
                    let _ = write!(text, "{i} (F{})", f + 1);
                }
                None => {
                    let _ = write!(text, "{i}");
                }
            }
            let tw = text_px(&text, fs) + 2.0;
            // Baseline-left corners of the four places around the start dot.
            let spots = [
                (x + 3.0, y - 3.0),
                (x - 3.0 - tw, y - 3.0),
                (x + 3.0, y + 3.0 + fs * 0.8),
                (x - 3.0 - tw, y + 3.0 + fs * 0.8),
            ];
            let boxed = |(bx, by): (f64, f64)| {
                AABB::from_corners([bx - 1.0, by - fs * 0.8 - 1.0], [bx + tw, by + fs * 0.25])
            };
            let inside = |b: &AABB<[f64; 2]>| {
                b.lower()[0] >= 0.0 && b.lower()[1] >= legend_bottom && b.upper()[0] <= w && b.upper()[1] <= h
            };
            let free = spots.into_iter().find_map(|spot| {
                let b = boxed(spot);
                (inside(&b) && placed.locate_in_envelope_intersecting(&b).next().is_none())
                    .then_some((spot, b))
            });
            // A flight's first path is always labelled: where it fits, else over the others.
            let spot = free.or_else(|| {
                (rank == 0).then(|| {
                    let (bx, by) = spots
                        .into_iter()
                        .find(|sp| inside(&boxed(*sp)))
                        .unwrap_or((x.clamp(0.0, (w - tw).max(0.0)), y.clamp(legend_bottom + fs, h)));
                    ((bx, by), boxed((bx, by)))
                })
            });
            match spot {
                Some(((bx, by), b)) => {
                    placed.insert(Rectangle::from_aabb(b));
                    let mut t = String::from("<text x=\"");
                    num(&mut t, bx);
                    t.push_str("\" y=\"");
                    num(&mut t, by);
                    if rank == 0 {
                        t.push_str("\" font-weight=\"bold");
                    }
                    let _ = writeln!(t, "\">{text}</text>");
                    bodies.push((i, t));
                    labels += 1;
                }
                None => skipped += 1,
            }
        }
        bodies.sort_unstable_by_key(|(i, _)| *i);
        for (_, t) in bodies {
            s.push_str(&t);
        }
        s.push_str("</g>\n");
    }

    // Legend: keys flowed into lines that fit the image.
    let (at, _) = legend_layout(&keys, fs, w);
    let _ = writeln!(
        s,
        "<g id=\"legend\" font-family=\"{FONT_FAMILY}\" font-size=\"{fs}\" fill=\"#202020\">"
    );
    for (key, (line, x)) in keys.iter().zip(at) {
        let base = ((line as f64 + 1.0) * line_px).round();
        let mid = (base - fs * 0.35).round();
        let mut tx = x;
        if let Some((colour, dash)) = &key.swatch {
            let dash = dash.map_or(String::new(), |d| format!(" stroke-dasharray=\"{d}\""));
            let _ = write!(
                s,
                "<line x1=\"{x}\" y1=\"{mid}\" x2=\"{}\" y2=\"{mid}\" stroke=\"{colour}\" stroke-width=\"2\"{dash}/>",
                x + 2.0 * fs
            );
            tx += 2.0 * fs + 4.0;
        }
        s.push_str("<text x=\"");
        num(&mut s, tx);
        let _ = writeln!(s, "\" y=\"{base}\">{}</text>", key.text);
    }
    s.push_str("</g>\n");
    s.push_str("</svg>\n");
    if skipped > 0 {
        warnings.push(Warning::new(
            "",
            format!(
                "{skipped} of {} path labels left out where they would overlap others",
                shown.len()
            ),
        ));
    }
    Ok(Preview {
        svg: s,
        width,
        height,
        px_per_m: k,
        labels,
        labels_skipped: skipped,
        warnings,
    })
}

/// Loads the system fonts, and points the generic `sans-serif` at a family that exists.
pub fn system_fonts() -> usvg::fontdb::Database {
    let mut db = usvg::fontdb::Database::new();
    db.load_system_fonts();
    let wanted = [
        "DejaVu Sans",
        "Liberation Sans",
        "Arial",
        "Helvetica",
        "Noto Sans",
    ];
    let families: Vec<String> = db
        .faces()
        .flat_map(|f| f.families.iter().map(|(n, _)| n.clone()))
        .collect();
    if let Some(f) = wanted
        .iter()
        .find(|w| families.iter().any(|f| f == *w))
        .map(|w| w.to_string())
        .or_else(|| families.first().cloned())
    {
        db.set_sans_serif_family(f);
    }
    db
}

/// Rasterises a preview's SVG to PNG bytes with resvg, using `fonts` for the labels (see
/// [`system_fonts`]). Without fonts the labels are left out, with a warning.
pub fn png(preview: &Preview, fonts: usvg::fontdb::Database) -> Result<(Vec<u8>, Vec<Warning>)> {
    let mut warnings = Vec::new();
    if fonts.is_empty() {
        warnings.push(Warning::new("", "no fonts found: the PNG has no path labels"));
    }
    let pixmap =
        resvg::tiny_skia::Pixmap::new(preview.width.max(1), preview.height.max(1)).ok_or_else(|| {
            Error::Runtime(format!(
                "cannot make a {}x{} image",
                preview.width, preview.height
            ))
        })?;
    let bytes = super::svg_onto_png(&preview.svg, fonts, pixmap, "preview")?;
    Ok((bytes, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Extra, Flight, Path, Region, Wall};

    fn line(id: &str, c: Color, pts: Vec<Point>) -> Path {
        Path::new(id, Role::Stroke, c, Cap::Thin, 0.05, pts)
    }

    #[test]
    fn numbers_are_rounded_to_a_tenth_without_trailing_zeros() {
        let mut s = String::new();
        for v in [1.0, 1.26, -0.04, -2.35, 1234.0] {
            num(&mut s, v);
            s.push(' ');
        }
        assert_eq!(s, "1 1.3 0 -2.4 1234 ");
    }

    #[test]
    fn pale_mixes_with_white() {
        assert_eq!(pale(Color([255, 0, 0]), 1.0), Color([255, 0, 0]));
        assert_eq!(pale(Color([255, 0, 0]), 0.0), Color([255, 255, 255]));
        assert_eq!(pale(Color([0, 0, 0]), 0.5), Color([128, 128, 128]));
    }

    #[test]
    fn a_wide_cap_eraser_patch_is_drawn_as_the_fan_paints_it() {
        // Wide-cap patches, one moving up and one sideways, drawn from the bars the flat
        // vertical fan sweeps (crate::footprint), as the fills are, not as round-capped strokes.
        let wall = Color([242, 239, 233]);
        let up = Path::new(
            "e0",
            Role::Erase,
            wall,
            Cap::Wide,
            0.1,
            vec![[1.0, 1.0], [1.0, 2.0]],
        );
        let side = Path::new(
            "e1",
            Role::Erase,
            wall,
            Cap::Wide,
            0.1,
            vec![[2.0, 1.0], [3.0, 1.0]],
        );
        let doc = Document {
            paths: vec![up, side],
            ..Document::default()
        };
        let p = svg(&doc, &Options::default()).unwrap();
        // Each patch: a dashed edge around its fan polygons and the polygons filled in its colour.
        assert_eq!(p.svg.matches("class=\"erase-edge\"").count(), 2, "{}", p.svg);
        let fills = p
            .svg
            .matches(&format!("<path fill=\"{wall}\" stroke=\"none\""))
            .count();
        assert_eq!(fills, 2, "{}", p.svg);
        // No stroked polyline the cap's width across (the round-footprint drawing).
        assert!(!p.svg.contains(&format!("<path stroke=\"{wall}\"")), "{}", p.svg);
    }

    #[test]
    fn a_30_m_wall_is_about_3000_px_wide() {
        let doc = Document {
            wall: Some(Wall {
                width: Some(30.0),
                height: Some(10.0),
                ..Wall::default()
            }),
            ..Document::default()
        };
        let p = svg(&doc, &Options::default()).unwrap();
        assert!((3000..3400).contains(&p.width), "{}", p.width);
    }

    #[test]
    fn later_paths_are_more_saturated_and_travel_skips_flight_changes() {
        let red = Color([200, 0, 0]);
        let mut doc = Document::default();
        for i in 0..3 {
            let y = i as f64;
            doc.paths
                .push(line(&format!("p{i}"), red, vec![[0.0, y], [1.0, y]]));
        }
        let p = svg(&doc, &Options::default()).unwrap();
        assert!(p.svg.contains("stroke=\"#efb3b3\""), "{}", p.svg); // 30 % red
        assert!(p.svg.contains("stroke=\"#c80000\""));
        let travel = |s: &str| {
            let t = s
                .split("id=\"travel\"")
                .nth(1)
                .map(|t| t.split("/>").next().unwrap().to_string());
            t.map_or(0, |t| t.matches('M').count())
        };
        assert_eq!(travel(&p.svg), 2);
        doc.flights = vec![
            Flight {
                paths: [0, 2],
                color: red,
                paint_g: 1.0,
                time_s: 1.0,
                can: None,
                fresh_can: None,
                limit: None,
                extra: Extra::new(),
            },
            Flight {
                paths: [2, 3],
                color: red,
                paint_g: 1.0,
                time_s: 1.0,
                can: None,
                fresh_can: None,
                limit: None,
                extra: Extra::new(),
            },
        ];
        assert_eq!(travel(&svg(&doc, &Options::default()).unwrap().svg), 1);
    }

    #[test]
    fn the_flight_key_names_a_flight_the_picture_labels() {
        let red = Color([200, 0, 0]);
        let mut doc = Document::default();
        for i in 0..4 {
            let y = i as f64;
            doc.paths
                .push(line(&format!("p{i}"), red, vec![[0.0, y], [1.0, y]]));
        }
        let key = |doc: &Document, focus: Option<Range<usize>>| {
            let p = svg(
                doc,
                &Options {
                    focus,
                    ..Options::default()
                },
            )
            .unwrap();
            let legend = p.svg.split("id=\"legend\"").nth(1).unwrap().to_string();
            (p.svg, legend)
        };
        let (_, legend) = key(&doc, None);
        assert!(!legend.contains("(F"), "no flights, no flight key: {legend}");
        let flight = |paths: [usize; 2]| Flight {
            paths,
            color: red,
            paint_g: 1.0,
            time_s: 1.0,
            can: None,
            fresh_can: None,
            limit: None,
            extra: Extra::new(),
        };
        // Two flights: the key's example is flight 1, labelled at path 0; there is no flight 3.
        doc.flights = vec![flight([0, 2]), flight([2, 4])];
        let (s, legend) = key(&doc, None);
        assert!(legend.contains("(F1): first path of flight 1"), "{legend}");
        assert!(!s.contains("(F3)"), "{s}");
        assert!(s.contains(">0 (F1)</text>"), "{s}");
        // Only the second flight shown: its number.
        let (s, legend) = key(&doc, Some(2..4));
        assert!(legend.contains("(F2): first path of flight 2"), "{legend}");
        assert!(s.contains(">2 (F2)</text>") && !s.contains("(F1)"), "{s}");
        // No flight starts in focus: no flight labels, no key.
        let (s, _) = key(&doc, Some(1..2));
        assert!(!s.contains("(F"), "{s}");
    }

    #[test]
    fn overlapping_labels_are_skipped_and_round_numbers_win() {
        let mut doc = Document::default();
        // 60 short paths all starting within a few centimetres of each other.
        for i in 0..60 {
            let x = i as f64 * 0.002;
            doc.paths
                .push(line(&format!("p{i}"), Color::BLACK, vec![[x, 0.0], [x, 1.0]]));
        }
        let p = svg(&doc, &Options::default()).unwrap();
        assert!(p.labels_skipped > 0);
        assert_eq!(p.labels + p.labels_skipped, 60);
        assert!(p.svg.contains(">0</text>") && p.svg.contains(">10</text>"));
        assert_eq!(p.warnings.len(), 1);
    }

    #[test]
    fn regions_are_shaded_by_their_fill_rule() {
        let mut doc = Document::default();
        doc.regions.push(Region {
            id: "r0".into(),
            color: Color([0, 0, 255]),
            fill_rule: FillRule::Evenodd,
            rings: vec![vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]],
            source: None,
            layer: None,
            extra: Extra::new(),
        });
        let p = svg(&doc, &Options::default()).unwrap();
        assert!(p.svg.contains("fill-rule=\"evenodd\""));
        assert!(p.svg.contains("fill=\"#0000ff\""));
    }

    #[test]
    fn huge_scales_shrink_and_bad_options_are_usage_errors() {
        let mut doc = Document::default();
        doc.paths
            .push(line("p", Color::BLACK, vec![[0.0, 0.0], [100.0, 100.0]]));
        let p = svg(
            &doc,
            &Options {
                px_per_m: 1000.0,
                ..Options::default()
            },
        )
        .unwrap();
        assert!(f64::from(p.width) <= MAX_SIDE_PX && f64::from(p.width) * f64::from(p.height) <= MAX_AREA_PX);
        assert!(p.px_per_m < 1000.0);
        let e = svg(
            &doc,
            &Options {
                px_per_m: -1.0,
                ..Options::default()
            },
        )
        .unwrap_err();
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn png_without_fonts_still_renders() {
        let mut doc = Document::default();
        doc.paths
            .push(line("p", Color([255, 0, 0]), vec![[0.0, 0.0], [1.0, 0.0]]));
        let p = svg(&doc, &Options::default()).unwrap();
        let (bytes, warnings) = png(&p, usvg::fontdb::Database::new()).unwrap();
        assert_eq!(warnings.len(), 1);
        let img = resvg::tiny_skia::Pixmap::decode_png(&bytes).unwrap();
        assert_eq!((img.width(), img.height()), (p.width, p.height));
        // The red line (1 m by 5 cm) is there in red.
        let red = img
            .pixels()
            .iter()
            .filter(|c| c.red() > 200 && c.green() < 60 && c.blue() < 60)
            .count();
        assert!(red as f64 > 0.6 * p.px_per_m * 0.05 * p.px_per_m, "{red}");
    }
}
