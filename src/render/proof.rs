//! `preview --proof`: the true-colour proof for the artist and the wall owner, the wall as it will
//! look once painted. Opaque paint in its colour, in drawing order, later over earlier; regions
//! not yet infilled filled in their colour (as they will be painted); eraser patches in their
//! colour over what they cover; no travel, leads, labels or legend. An optional metre grid and
//! the minimum-height line help measure it against the wall.
//!
//! Every path is painted by one call, [`paint_path`], the cap's footprint swept along the path
//! (the shared model of `crate::footprint`: thin, a round cone; wide, a flat vertical fan), so
//! the proof, `render::raster` and `score` agree with the sim.
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Path, Role};
//! use muralist::render::proof::{Options, render};
//! let mut doc = Document::default();
//! doc.paths.push(Path::new("p0", Role::Stroke, Color([200, 0, 0]), Cap::Thin, 0.05,
//!     vec![[0.0, 0.0], [1.0, 0.0]]));
//! let proof = render(&doc, &[], &Options::default()).unwrap();
//! let (x, y) = proof.frame.to_px([0.5, 0.0]);
//! let c = proof.pixmap.pixel(x as u32, y as u32).unwrap();
//! assert_eq!((c.red(), c.green(), c.blue(), c.alpha()), (200, 0, 0, 255));
//! ```

use crate::doc::{Color, Document, Path, Point};
use crate::error::{Error, Result, Warning};
use crate::render::raster::{self, Frame};
use resvg::tiny_skia::{Paint, PathBuilder, Pixmap, Rect, Stroke, StrokeDash, Transform};

/// Largest proof, pixels (about 256 MB of RGBA); a larger one is drawn at a lower resolution.
pub const MAX_AREA_PX: f64 = 64.0e6;
/// Largest side of a proof, pixels.
pub const MAX_SIDE_PX: f64 = 16_384.0;
/// Colour of the image outside the wall.
pub const SURROUND: Color = Color([0xd8, 0xd8, 0xd8]);
/// Colour of the metre grid and the minimum-height line.
pub const GRID: Color = Color([0x60, 0x60, 0x60]);
/// Colour of the minimum-height line.
pub const MIN_HEIGHT_LINE: Color = Color([0xe0, 0x00, 0x70]);

/// How to draw a proof.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Pixels per metre (lowered to fit [`MAX_AREA_PX`] and [`MAX_SIDE_PX`]).
    pub px_per_m: f64,
    /// Draw a grid line every metre (every 5 or 10 m when metres are closer than 8 px).
    pub grid: bool,
    /// Draw a dashed line at this height above ground, metres.
    pub min_height: Option<f64>,
    /// Only these path indices are painted (all when `None`).
    pub focus: Option<std::ops::Range<usize>>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            px_per_m: 100.0,
            grid: false,
            min_height: None,
            focus: None,
        }
    }
}

/// A rendered proof.
#[derive(Debug, Clone)]
pub struct Proof {
    /// The image.
    pub pixmap: Pixmap,
    /// Where the wall is in it.
    pub frame: Frame,
    /// What the user should know.
    pub warnings: Vec<Warning>,
}

/// Paints one path as the drone paints it: its cap's footprint ([`crate::footprint`]) swept
/// along its painted points, in `paint`, as [`raster::stroke_path`] does for `score`.
pub fn paint_path(pixmap: &mut Pixmap, frame: &Frame, path: &Path, paint: &Paint) {
    raster::stroke_path(pixmap, frame, path, paint);
}

fn solid(c: Color) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c.0[0], c.0[1], c.0[2], 255);
    p.anti_alias = true;
    p
}

/// The wall `[x0, y0, x1, y1]`, wall frame metres, when known (see [`crate::inspect::wall_rect`]).
fn wall_of(doc: &Document) -> Option<[f64; 4]> {
    crate::inspect::wall_rect(doc)
}

/// Renders the proof of `doc` painted over `under` (documents painted first, in order: the plan
/// an eraser patch covers), on the wall in its background colour.
pub fn render(doc: &Document, under: &[&Document], opts: &Options) -> Result<Proof> {
    if !(opts.px_per_m.is_finite() && opts.px_per_m > 0.0) {
        return Err(Error::Usage("--px-per-m: must be a positive number".into()));
    }
    let mut warnings = Vec::new();
    let focused = |i: usize| opts.focus.as_ref().is_none_or(|r| r.contains(&i));
    let wall = wall_of(doc).or_else(|| under.iter().find_map(|d| wall_of(d)));
    let background = doc
        .wall
        .as_ref()
        .and_then(|w| w.background)
        .or_else(|| {
            under
                .iter()
                .find_map(|d| d.wall.as_ref().and_then(|w| w.background))
        })
        .unwrap_or(Color([255, 255, 255]));
    let docs: Vec<&Document> = under.iter().copied().chain(std::iter::once(doc)).collect();
    let corners: Vec<Point> = wall.iter().flat_map(|w| [[w[0], w[1]], [w[2], w[3]]]).collect();
    let content = crate::doc::bounds_of(
        docs.iter()
            .flat_map(|d| {
                d.paths
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !std::ptr::eq(*d, doc) || focused(*i))
                    .flat_map(|(_, p)| p.points.iter())
                    .chain(d.regions.iter().flat_map(|r| r.rings.iter().flatten()))
            })
            .chain(corners.iter()),
    );
    let bounds = content.unwrap_or_else(|| {
        warnings.push(Warning::new("", "the document paints nothing"));
        [0.0, 0.0, 1.0, 1.0]
    });
    let widest = docs
        .iter()
        .flat_map(|d| d.paths.iter().map(|p| p.width))
        .fold(0.0, f64::max);
    let margin = widest + 0.02 * (bounds[2] - bounds[0]).max(bounds[3] - bounds[1]).max(0.1);
    let (w_m, h_m) = (
        bounds[2] - bounds[0] + 2.0 * margin,
        bounds[3] - bounds[1] + 2.0 * margin,
    );
    let mut k = opts.px_per_m;
    let fit = (MAX_AREA_PX / (w_m * h_m))
        .sqrt()
        .min(MAX_SIDE_PX / w_m)
        .min(MAX_SIDE_PX / h_m)
        * 0.999;
    if k > fit {
        warnings.push(Warning::new(
            "",
            format!(
                "the proof would be too large at {} px/m: drawn at {:.2} px/m",
                opts.px_per_m, fit
            ),
        ));
        k = fit;
    }
    let frame = Frame {
        min_x: bounds[0] - margin,
        max_y: bounds[3] + margin,
        px_per_m: k,
        width: ((w_m * k).ceil() as u32).clamp(1, MAX_SIDE_PX as u32),
        height: ((h_m * k).ceil() as u32).clamp(1, MAX_SIDE_PX as u32),
    };
    let mut pm = Pixmap::new(frame.width, frame.height)
        .ok_or_else(|| Error::Runtime(format!("cannot make a {}x{} image", frame.width, frame.height)))?;
    match wall {
        Some(w) => {
            pm.fill(resvg::tiny_skia::Color::from_rgba8(
                SURROUND.0[0],
                SURROUND.0[1],
                SURROUND.0[2],
                255,
            ));
            let (x0, y0) = frame.to_px([w[0], w[3]]);
            let (x1, y1) = frame.to_px([w[2], w[1]]);
            if let Some(r) = Rect::from_ltrb(x0, y0, x1, y1) {
                let mut p = solid(background);
                p.anti_alias = false;
                pm.fill_rect(r, &p, Transform::identity(), None);
            }
        }
        None => pm.fill(resvg::tiny_skia::Color::from_rgba8(
            background.0[0],
            background.0[1],
            background.0[2],
            255,
        )),
    }
    for d in &docs {
        let is_doc = std::ptr::eq(*d, doc);
        if !is_doc || opts.focus.is_none() {
            for r in &d.regions {
                raster::fill_region(&mut pm, &frame, r, &solid(r.color));
            }
        }
        for (i, p) in d.paths.iter().enumerate() {
            if !is_doc || focused(i) {
                paint_path(&mut pm, &frame, p, &solid(p.color));
            }
        }
    }
    if opts.grid {
        draw_grid(&mut pm, &frame, wall.unwrap_or(bounds));
    }
    if let Some(h) = opts.min_height {
        let origin = doc.wall.as_ref().map_or(0.0, |w| w.origin_height);
        let y = h - origin;
        let x = wall.map_or([bounds[0] - margin, bounds[2] + margin], |w| [w[0], w[2]]);
        line(
            &mut pm,
            &frame,
            [x[0], y],
            [x[1], y],
            MIN_HEIGHT_LINE,
            2.0,
            Some([8.0, 4.0]),
        );
    }
    Ok(Proof {
        pixmap: pm,
        frame,
        warnings,
    })
}

/// The spacing of grid lines, metres: 1, 5 or 10 (or more) so that lines are at least 8 px apart.
pub fn grid_step(px_per_m: f64) -> f64 {
    let mut step = 1.0;
    while step * px_per_m < 8.0 {
        step *= if (step / 10f64.powi(step.log10().floor() as i32) - 1.0).abs() < 1e-9 {
            5.0
        } else {
            2.0
        };
    }
    step
}

/// Grid lines at whole multiples of the step, over `area` (`[x0, y0, x1, y1]`).
pub fn grid_lines(area: [f64; 4], step: f64) -> (Vec<f64>, Vec<f64>) {
    let along = |a: f64, b: f64| -> Vec<f64> {
        let first = (a / step).ceil() as i64;
        let last = (b / step).floor() as i64;
        (first..=last).map(|k| k as f64 * step).collect()
    };
    (along(area[0], area[2]), along(area[1], area[3]))
}

fn draw_grid(pm: &mut Pixmap, frame: &Frame, area: [f64; 4]) {
    let step = grid_step(frame.px_per_m);
    let (xs, ys) = grid_lines(area, step);
    for x in xs {
        line(pm, frame, [x, area[1]], [x, area[3]], GRID, 1.0, None);
    }
    for y in ys {
        line(pm, frame, [area[0], y], [area[2], y], GRID, 1.0, None);
    }
}

fn line(pm: &mut Pixmap, frame: &Frame, a: Point, b: Point, c: Color, width: f32, dash: Option<[f32; 2]>) {
    let mut pb = PathBuilder::new();
    let (x, y) = frame.to_px(a);
    pb.move_to(x, y);
    let (x, y) = frame.to_px(b);
    pb.line_to(x, y);
    let Some(path) = pb.finish() else { return };
    let mut stroke = Stroke {
        width,
        ..Stroke::default()
    };
    if let Some([on, off]) = dash {
        stroke.dash = StrokeDash::new(vec![on, off], 0.0);
    }
    pm.stroke_path(&path, &solid(c), &stroke, Transform::identity(), None);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Role, Wall};

    const RED: Color = Color([200, 0, 0]);
    const BG: Color = Color([0xf2, 0xef, 0xe9]);

    fn at(p: &Proof, x: f64, y: f64) -> [u8; 3] {
        let (px, py) = p.frame.to_px([x, y]);
        let c = p.pixmap.pixel(px as u32, py as u32).expect("inside");
        assert_eq!(c.alpha(), 255, "opaque");
        [c.red(), c.green(), c.blue()]
    }

    fn wall_doc() -> Document {
        Document {
            wall: Some(Wall {
                width: Some(4.0),
                height: Some(2.0),
                origin_height: 0.0,
                background: Some(BG),
                ..Wall::default()
            }),
            ..Document::default()
        }
    }

    fn line_path(id: &str, c: Color, w: f64, a: Point, b: Point) -> Path {
        Path::new(id, Role::Stroke, c, Cap::Thin, w, vec![a, b])
    }

    #[test]
    fn paint_is_opaque_in_its_colour_on_the_wall_colour() {
        let mut d = wall_doc();
        d.paths.push(line_path("a", RED, 0.1, [1.0, 1.0], [3.0, 1.0]));
        // A later blue line crossing the red one covers it.
        d.paths
            .push(line_path("b", Color([0, 0, 200]), 0.1, [2.0, 0.5], [2.0, 1.5]));
        let p = render(&d, &[], &Options::default()).unwrap();
        assert_eq!(at(&p, 1.5, 1.0), [200, 0, 0]);
        assert_eq!(at(&p, 2.0, 1.0), [0, 0, 200]);
        assert_eq!(at(&p, 1.5, 1.2), [0xf2, 0xef, 0xe9]);
        // Outside the wall, the surround.
        let (x, y) = p.frame.to_px([-0.05, 1.0]);
        let c = p.pixmap.pixel(x as u32, y as u32).unwrap();
        assert_eq!([c.red(), c.green(), c.blue()], SURROUND.0);
    }

    #[test]
    fn the_wide_cap_paints_a_band_sideways_and_a_thin_line_upwards() {
        let mut d = wall_doc();
        let wide = |id: &str, a: Point, b: Point| Path::new(id, Role::Fill, RED, Cap::Wide, 0.1, vec![a, b]);
        d.paths.push(wide("across", [0.5, 1.0], [1.5, 1.0]));
        d.paths.push(wide("up", [3.0, 0.5], [3.0, 1.5]));
        // A millimetre a pixel, for the fan's edge-on line.
        let opts = Options {
            px_per_m: 1000.0,
            ..Options::default()
        };
        let p = render(&d, &[], &opts).unwrap();
        let red = [200, 0, 0];
        let bg = [0xf2, 0xef, 0xe9];
        // Sideways: the fan's 10 cm band, its ends straight (a disc's round end would reach
        // 5 cm past the path's).
        assert_eq!(at(&p, 1.0, 1.045), red);
        assert_eq!(at(&p, 1.0, 1.06), bg);
        assert_eq!(at(&p, 1.52, 1.0), bg, "no round end past the path");
        // Upwards: the fan edge-on, a line millimetres thick, as wide as the fan along it.
        let t = crate::footprint::Footprint::of(Cap::Wide, 0.1);
        let crate::footprint::Footprint::Bar { thickness, .. } = t else {
            panic!("the wide cap is a bar")
        };
        assert!(thickness < 0.02, "thickness {thickness}");
        assert_eq!(at(&p, 3.0, 1.0), red);
        assert_eq!(at(&p, 3.0 + thickness / 2.0 + 0.01, 1.0), bg);
        assert_eq!(at(&p, 3.0, 1.54), red, "the fan reaches 5 cm past the end");
    }

    #[test]
    fn an_eraser_patch_paints_the_wall_colour_over_the_plan_under_it() {
        let mut plan = wall_doc();
        plan.paths.push(line_path("a", RED, 0.05, [1.0, 1.0], [3.0, 1.0]));
        let mut patch = wall_doc();
        let mut e = line_path("e0", BG, 0.12, [1.8, 1.0], [2.2, 1.0]);
        e.role = Role::Erase;
        patch.paths.push(e);
        let p = render(&patch, &[&plan], &Options::default()).unwrap();
        assert_eq!(at(&p, 1.5, 1.0), [200, 0, 0], "the plan under the patch");
        assert_eq!(at(&p, 2.0, 1.0), BG.0, "the patch over it");
    }

    #[test]
    fn focus_paints_only_the_chosen_paths() {
        let mut d = wall_doc();
        d.paths.push(line_path("a", RED, 0.1, [1.0, 1.0], [3.0, 1.0]));
        d.paths
            .push(line_path("b", Color([0, 0, 200]), 0.1, [1.0, 0.5], [3.0, 0.5]));
        let p = render(
            &d,
            &[],
            &Options {
                focus: Some(1..2),
                ..Options::default()
            },
        )
        .unwrap();
        assert_eq!(at(&p, 2.0, 1.0), BG.0);
        assert_eq!(at(&p, 2.0, 0.5), [0, 0, 200]);
    }

    #[test]
    fn grid_and_minimum_height_line_are_drawn_where_they_belong() {
        let mut d = wall_doc();
        d.wall.as_mut().unwrap().origin_height = 0.25;
        d.paths.push(line_path("a", RED, 0.1, [1.0, 1.0], [3.0, 1.0]));
        let p = render(
            &d,
            &[],
            &Options {
                grid: true,
                min_height: Some(0.5),
                ..Options::default()
            },
        )
        .unwrap();
        // The grid line x = 1 m (between the wall's foot and the red line).
        let [r, g, b] = at(&p, 1.0, 0.5);
        assert!(r < 0xb0 && g < 0xb0 && b < 0xb0, "grid: {r},{g},{b}");
        // The minimum-height line at 0.5 m above ground: y = 0.25 in the frame (dashed: look
        // along it for its colour).
        let (x0, y) = p.frame.to_px([0.3, 0.25]);
        let hits = (0..60)
            .filter(|dx| {
                let c = p.pixmap.pixel(x0 as u32 + dx, y as u32).unwrap();
                c.red() > 150 && c.green() < 80 && c.blue() > 60
            })
            .count();
        assert!(hits > 10, "{hits}");
        // No grid pixel in the middle of a metre cell.
        assert_eq!(at(&p, 1.5, 0.5), BG.0);
    }

    #[test]
    fn grid_steps_keep_lines_apart() {
        assert_eq!(grid_step(100.0), 1.0);
        assert_eq!(grid_step(5.0), 5.0);
        assert_eq!(grid_step(1.0), 10.0);
        assert_eq!(grid_step(0.3), 50.0);
        let (xs, ys) = grid_lines([-0.5, 0.0, 2.5, 1.0], 1.0);
        assert_eq!((xs, ys), (vec![0.0, 1.0, 2.0], vec![0.0, 1.0]));
    }

    #[test]
    fn huge_scales_are_bounded() {
        let mut d = Document::default();
        d.paths
            .push(line_path("a", RED, 0.1, [0.0, 0.0], [1000.0, 500.0]));
        let p = render(
            &d,
            &[],
            &Options {
                px_per_m: 1e6,
                ..Options::default()
            },
        )
        .unwrap();
        assert!(f64::from(p.pixmap.width()) * f64::from(p.pixmap.height()) <= MAX_AREA_PX);
        assert_eq!(p.warnings.len(), 1);
    }
}
