//! Rasterising path documents into pixels, for measurements (coverage, overspray, comparisons
//! with reference renderings) and for the PNG of the painted result.
//!
//! A [`Frame`] maps wall metres (y up) to pixels (y down). Paths are drawn along their painted
//! `points` with their cap's footprint ([`crate::footprint`], the simulator's too): the thin cap
//! as a line of its `width` with round ends and joins, the wide cap's vertical flat fan as the bar
//! it sweeps (a band `width` tall with straight ends moving sideways, a thin line moving up);
//! regions are filled by their fill rule. Anti-aliasing is off in masks so that counts are exact.

use crate::doc::{Document, FillRule, Path, Point, Region};
use crate::footprint::{Footprint, sweep};
use resvg::tiny_skia::{
    self, FillRule as SkFillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Stroke, Transform,
};

/// The pixel grid laid over a part of the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Wall x of the image's left edge, metres.
    pub min_x: f64,
    /// Wall y of the image's top edge, metres.
    pub max_y: f64,
    /// Pixels per metre.
    pub px_per_m: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// Most pixels of a raster frame (`sim --wall-png`, `score`'s areas, proofs): 64 Mpx, 256 MB of
/// RGBA, as [`crate::render::preview::MAX_AREA_PX`].
pub const MAX_FRAME_PX: f64 = crate::render::preview::MAX_AREA_PX;

impl Frame {
    /// A frame over `bounds` = `[min_x, min_y, max_x, max_y]` with `margin_m` metres all round.
    ///
    /// The image is at least 1 x 1 pixel, at most 16384 pixels on a side and at most
    /// [`MAX_FRAME_PX`] pixels in all, as large as preview's (the resolution is lowered to fit).
    pub fn around(bounds: [f64; 4], px_per_m: f64, margin_m: f64) -> Frame {
        let w_m = (bounds[2] - bounds[0]).max(0.0) + 2.0 * margin_m;
        let h_m = (bounds[3] - bounds[1]).max(0.0) + 2.0 * margin_m;
        let max_side = 16384.0;
        let ppm = px_per_m
            .min(max_side / w_m.max(1e-9))
            .min(max_side / h_m.max(1e-9))
            .min((MAX_FRAME_PX / (w_m * h_m).max(1e-18)).sqrt());
        Frame {
            min_x: bounds[0] - margin_m,
            max_y: bounds[3] + margin_m,
            px_per_m: ppm,
            width: ((w_m * ppm).ceil() as u32).max(1),
            height: ((h_m * ppm).ceil() as u32).max(1),
        }
    }

    /// Pixel coordinates of a wall point.
    pub fn to_px(&self, p: Point) -> (f32, f32) {
        (
            ((p[0] - self.min_x) * self.px_per_m) as f32,
            ((self.max_y - p[1]) * self.px_per_m) as f32,
        )
    }

    fn pixmap(&self) -> Pixmap {
        Pixmap::new(self.width, self.height).expect("Frame::around keeps sizes between 1 and 16384")
    }
}

/// A boolean mask of pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    bits: Vec<bool>,
}

impl Mask {
    fn from_alpha(p: &Pixmap) -> Mask {
        Mask {
            width: p.width(),
            height: p.height(),
            bits: p.pixels().iter().map(|c| c.alpha() >= 128).collect(),
        }
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.bits.iter().filter(|b| **b).count()
    }

    /// Number of pixels set in both masks.
    pub fn and_count(&self, other: &Mask) -> usize {
        self.zip(other).filter(|(a, b)| *a && *b).count()
    }

    /// Number of pixels set here but not in `other`.
    pub fn and_not_count(&self, other: &Mask) -> usize {
        self.zip(other).filter(|(a, b)| *a && !*b).count()
    }

    /// Whether the pixel at column `x`, row `y` is set (false outside).
    pub fn get(&self, x: u32, y: u32) -> bool {
        x < self.width && y < self.height && self.bits[(y * self.width + x) as usize]
    }

    fn zip<'a>(&'a self, other: &'a Mask) -> impl Iterator<Item = (bool, bool)> + 'a {
        assert_eq!(
            (self.width, self.height),
            (other.width, other.height),
            "masks of one frame"
        );
        self.bits.iter().copied().zip(other.bits.iter().copied())
    }
}

fn polyline(frame: &Frame, points: &[Point], close: bool) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    let (x, y) = frame.to_px(*points.first()?);
    pb.move_to(x, y);
    for p in &points[1..] {
        let (x, y) = frame.to_px(*p);
        pb.line_to(x, y);
    }
    if close {
        pb.close();
    }
    pb.finish()
}

/// Draws one path as its cap paints it ([`Footprint::of_path`]).
pub fn stroke_path(pixmap: &mut Pixmap, frame: &Frame, path: &Path, paint: &Paint) {
    let mut pts = path.points.clone();
    if path.closed && pts.len() > 2 {
        pts.push(pts[0]);
    }
    paint_footprint(pixmap, frame, &pts, &Footprint::of_path(path), paint);
}

/// Paints `fp` swept along `points`: a disc as a round-capped, round-joined stroke of its
/// diameter; a bar as the convex polygons it sweeps ([`sweep`]).
pub fn paint_footprint(pixmap: &mut Pixmap, frame: &Frame, points: &[Point], fp: &Footprint, paint: &Paint) {
    if let Some(polys) = sweep(points, fp) {
        for poly in &polys {
            fill_polygon(pixmap, frame, poly, paint);
        }
        return;
    }
    let Footprint::Disc { diameter } = *fp else {
        return;
    };
    let Some(&first) = points.first() else {
        return;
    };
    let stroke = Stroke {
        width: ((diameter * frame.px_per_m) as f32).max(0.5),
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    };
    match polyline(frame, points, false) {
        Some(sk) if sk.bounds().width() > 0.0 || sk.bounds().height() > 0.0 => {
            pixmap.stroke_path(&sk, paint, &stroke, Transform::identity(), None);
        }
        _ => {
            // A dot (a lone sample, or points on one spot): tiny-skia does not cap zero-length
            // lines; paint the round cap as a circle.
            let (x, y) = frame.to_px(first);
            if let Some(c) = PathBuilder::from_circle(x, y, stroke.width / 2.0) {
                pixmap.fill_path(&c, paint, SkFillRule::Winding, Transform::identity(), None);
            }
        }
    }
}

/// Fills one polygon (wall metres).
pub fn fill_polygon(pixmap: &mut Pixmap, frame: &Frame, poly: &[Point], paint: &Paint) {
    if let Some(sk) = polyline(frame, poly, true) {
        pixmap.fill_path(&sk, paint, SkFillRule::Winding, Transform::identity(), None);
    }
}

/// Fills a region by its fill rule.
pub fn fill_region(pixmap: &mut Pixmap, frame: &Frame, region: &Region, paint: &Paint) {
    let mut pb = PathBuilder::new();
    for ring in &region.rings {
        let Some(first) = ring.first() else { continue };
        let (x, y) = frame.to_px(*first);
        pb.move_to(x, y);
        for p in &ring[1..] {
            let (x, y) = frame.to_px(*p);
            pb.line_to(x, y);
        }
        pb.close();
    }
    let Some(sk) = pb.finish() else { return };
    let rule = match region.fill_rule {
        FillRule::Nonzero => SkFillRule::Winding,
        FillRule::Evenodd => SkFillRule::EvenOdd,
    };
    pixmap.fill_path(&sk, paint, rule, Transform::identity(), None);
}

/// The paint masks are drawn with: opaque black, aliased (a pixel is in or out).
pub fn mask_paint() -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color_rgba8(0, 0, 0, 255);
    paint.anti_alias = false;
    paint
}

/// The pixels that `paths` paint.
pub fn paths_mask(frame: &Frame, paths: &[&Path]) -> Mask {
    let mut pm = frame.pixmap();
    let paint = mask_paint();
    for p in paths {
        stroke_path(&mut pm, frame, p, &paint);
    }
    Mask::from_alpha(&pm)
}

/// The pixels that `draw` paints (with an opaque, aliased paint) on an empty frame.
pub fn mask_with(frame: &Frame, draw: impl FnOnce(&mut Pixmap, &Paint)) -> Mask {
    let mut pm = frame.pixmap();
    draw(&mut pm, &mask_paint());
    Mask::from_alpha(&pm)
}

/// Paints a paint log: consecutive samples of one burst (at most `max_gap` seconds apart, time
/// going forward: logs of two flights appended restart the clock) as the area their footprints
/// sweep between them, lone samples as their footprint.
pub fn paint_samples(
    pixmap: &mut Pixmap,
    frame: &Frame,
    samples: &[crate::doc::paint_log::PaintSample],
    max_gap: f64,
    paint: &dyn Fn(crate::doc::Color) -> Paint<'static>,
) {
    let pt = |s: &crate::doc::paint_log::PaintSample| [s.x, s.y];
    for (k, s) in samples.iter().enumerate() {
        let fp = s.footprint();
        let next = samples
            .get(k + 1)
            .filter(|n| s.burst_continues(n, max_gap) && n.color == s.color);
        let p = paint(s.color);
        match next {
            Some(n) => match (fp, n.footprint()) {
                (Footprint::Disc { diameter: a }, Footprint::Disc { diameter: b }) => {
                    let fp = Footprint::Disc {
                        diameter: 0.5 * (a + b),
                    };
                    paint_footprint(pixmap, frame, &[pt(s), pt(n)], &fp, &p);
                }
                (fa, fb) => match crate::footprint::sweep_between(pt(s), &fa, pt(n), &fb) {
                    Some(poly) => fill_polygon(pixmap, frame, &poly, &p),
                    None => paint_footprint(pixmap, frame, &[pt(s), pt(n)], &fa, &p),
                },
            },
            None => paint_footprint(pixmap, frame, &[pt(s)], &fp, &p),
        }
    }
}

/// The pixels inside a region.
pub fn region_mask(frame: &Frame, region: &Region) -> Mask {
    let mut pm = frame.pixmap();
    fill_region(&mut pm, frame, region, &mask_paint());
    Mask::from_alpha(&pm)
}

/// Renders a document in its colours on a transparent background: regions first, then paths in
/// drawing order. Anti-aliased.
pub fn render(doc: &Document, frame: &Frame) -> Pixmap {
    let mut pm = frame.pixmap();
    let colour = |c: crate::doc::Color| {
        let mut paint = Paint::default();
        paint.set_color_rgba8(c.0[0], c.0[1], c.0[2], 255);
        paint
    };
    for r in &doc.regions {
        fill_region(&mut pm, frame, r, &colour(r.color));
    }
    for p in &doc.paths {
        stroke_path(&mut pm, frame, p, &colour(p.color));
    }
    pm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Extra, Role};

    fn region(rule: FillRule, rings: Vec<Vec<Point>>) -> Region {
        Region {
            id: "r".into(),
            color: Color::BLACK,
            fill_rule: rule,
            rings,
            source: None,
            layer: None,
            extra: Extra::new(),
        }
    }

    #[test]
    fn a_line_paints_its_length_times_its_width() {
        let frame = Frame::around([0.0, 0.0, 1.0, 1.0], 200.0, 0.1);
        let p = Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.05,
            vec![[0.0, 0.5], [1.0, 0.5]],
        );
        let area_px = paths_mask(&frame, &[&p]).count() as f64;
        // 1 m x 5 cm plus two round caps of radius 2.5 cm.
        let expected = (0.05 + std::f64::consts::PI * 0.025 * 0.025) * 200.0 * 200.0;
        assert!((area_px / expected - 1.0).abs() < 0.03, "{area_px} vs {expected}");
    }

    #[test]
    fn a_burst_is_samples_close_in_time_and_in_order() {
        use crate::doc::paint_log::PaintSample;
        let frame = Frame::around([0.0, 0.0, 1.0, 1.0], 200.0, 0.1);
        let at = |t: f64, x: f64| PaintSample {
            t,
            x,
            y: 0.5,
            width: 0.04,
            color: Color::BLACK,
            cap: Cap::Thin,
            thickness: None,
            angle: None,
            flow: None,
        };
        let area = |samples: &[PaintSample]| {
            mask_with(&frame, |pm, _| {
                paint_samples(pm, &frame, samples, 0.1, &|_| mask_paint())
            })
            .count() as f64
                / (200.0 * 200.0)
        };
        // 5 cm apart, 0.05 s: one stroke, 5 cm x 4 cm plus its round ends.
        let swept = area(&[at(1.0, 0.2), at(1.05, 0.25)]);
        assert!(
            (swept - (0.002 + std::f64::consts::PI * 0.0004)).abs() < 3e-4,
            "{swept}"
        );
        // A log of a second flight appended (its clock starts again): two dots, not a stroke
        // back across the wall.
        let dots = area(&[at(9.0, 0.2), at(8.95, 0.9)]);
        assert!(
            (dots - 2.0 * std::f64::consts::PI * 0.0004).abs() < 3e-4,
            "{dots}"
        );
    }

    #[test]
    fn the_wide_cap_paints_a_band_with_straight_ends_sideways_and_a_thin_line_upwards() {
        let frame = Frame::around([0.0, 0.0, 1.0, 1.0], 500.0, 0.1);
        let side = Path::new(
            "s",
            Role::Fill,
            Color::BLACK,
            Cap::Wide,
            0.1,
            vec![[0.0, 0.5], [1.0, 0.5]],
        );
        let px = 1.0 / (500.0 * 500.0);
        let a = paths_mask(&frame, &[&side]).count() as f64 * px;
        // 1 m (plus a fan thickness of 6 mm) by 10 cm: no round ends.
        assert!((a - 0.1 * 1.006).abs() < 0.002, "{a}");
        let up = Path::new(
            "u",
            Role::Fill,
            Color::BLACK,
            Cap::Wide,
            0.1,
            vec![[0.5, 0.0], [0.5, 1.0]],
        );
        let a = paths_mask(&frame, &[&up]).count() as f64 * px;
        // 6 mm is 3 px here: the aliased mask rounds it to whole pixels.
        assert!(
            (a - 0.006 * 1.1).abs() < 0.0025,
            "moving up paints the fan's thickness: {a}"
        );
        let thin = Path::new(
            "t",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.1,
            vec![[0.5, 0.0], [0.5, 1.0]],
        );
        assert!(paths_mask(&frame, &[&thin]).count() as f64 * px > 0.1);
    }

    #[test]
    fn fill_rules_decide_whether_a_same_direction_hole_is_filled() {
        let outer = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let inner = vec![[0.25, 0.25], [0.75, 0.25], [0.75, 0.75], [0.25, 0.75]];
        let frame = Frame::around([0.0, 0.0, 1.0, 1.0], 100.0, 0.0);
        let nonzero = region_mask(
            &frame,
            &region(FillRule::Nonzero, vec![outer.clone(), inner.clone()]),
        );
        let evenodd = region_mask(&frame, &region(FillRule::Evenodd, vec![outer, inner]));
        assert!((nonzero.count() as f64 - 10_000.0).abs() < 300.0);
        assert!((evenodd.count() as f64 - 7_500.0).abs() < 300.0);
        assert_eq!(evenodd.and_not_count(&nonzero), 0);
    }

    #[test]
    fn y_points_up_on_the_wall_and_down_in_pixels() {
        let frame = Frame::around([0.0, 0.0, 1.0, 1.0], 10.0, 0.0);
        assert_eq!(frame.to_px([0.0, 1.0]), (0.0, 0.0));
        assert_eq!(frame.to_px([1.0, 0.0]), (10.0, 10.0));
    }
}
