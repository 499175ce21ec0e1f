//! The wall as painted against the artwork as drawn: a plan painted in drawing order with opaque
//! paint (each path at its width, round ends; regions never), compared pixel by pixel with
//! resvg's rendering of the SVG at the same scale. Used by `tests/wall.rs` and `benches/wall.rs`.

use crate::doc::{Color, Document};
use crate::error::{Error, Result};
use crate::render::raster::{Frame, stroke_path};
use resvg::tiny_skia::{Paint, Pixmap, PremultipliedColorU8, Transform};

/// Where the SVG's canvas lies on the wall: `svg2paths --scale` (metres per unit) and `--origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Metres on the wall per SVG user unit.
    pub m_per_unit: f64,
    /// Wall position of the canvas's bottom-left corner, metres.
    pub origin: [f64; 2],
}

/// resvg's rendering of the SVG over `frame` (transparent where nothing is drawn).
pub fn reference(svg: &[u8], place: Placement, frame: &Frame) -> Result<Pixmap> {
    let tree = usvg::Tree::from_data(svg, &usvg::Options::default())
        .map_err(|e| Error::invalid("", format!("cannot read the SVG: {e}")))?;
    let h = f64::from(tree.size().height());
    let s = place.m_per_unit * frame.px_per_m;
    let t = Transform::from_row(
        s as f32,
        0.0,
        0.0,
        s as f32,
        ((place.origin[0] - frame.min_x) * frame.px_per_m) as f32,
        ((frame.max_y - place.origin[1] - h * place.m_per_unit) * frame.px_per_m) as f32,
    );
    let mut pm = Pixmap::new(frame.width, frame.height)
        .ok_or_else(|| Error::Runtime("cannot make the reference image".into()))?;
    resvg::render(&tree, t, &mut pm.as_mut());
    Ok(pm)
}

/// The plan painted: every path in drawing order, opaque, at its width (round ends, no
/// anti-aliasing, so every pixel is one can's colour). Regions are not painted.
pub fn paint(doc: &Document, frame: &Frame) -> Pixmap {
    let mut pm = Pixmap::new(frame.width, frame.height).expect("Frame::around keeps sizes valid");
    for p in &doc.paths {
        let mut paint = Paint::default();
        paint.set_color_rgba8(p.color.0[0], p.color.0[1], p.color.0[2], 255);
        paint.anti_alias = false;
        stroke_path(&mut pm, frame, p, &paint);
    }
    pm
}

fn over(c: PremultipliedColorU8, wall: Color) -> [u8; 3] {
    let a = u16::from(c.alpha());
    let mix = |v: u8, w: u8| (u16::from(v) + (u16::from(w) * (255 - a) + 127) / 255).min(255) as u8;
    [
        mix(c.red(), wall.0[0]),
        mix(c.green(), wall.0[1]),
        mix(c.blue(), wall.0[2]),
    ]
}

/// How the painted wall agrees with the artwork.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Agreement {
    /// Pixels where the artwork draws something (alpha at least one half).
    pub art_px: usize,
    /// Of those, pixels the painted wall shows in the right colour.
    pub right_px: usize,
    /// Art pixels not in the wall's colour (what needs paint).
    pub paint_px: usize,
    /// Pixels painted where the artwork draws nothing.
    pub outside_px: usize,
}

impl Agreement {
    /// Share of the art's pixels in the right colour.
    pub fn right(&self) -> f64 {
        self.right_px as f64 / self.art_px.max(1) as f64
    }

    /// Adds another comparison's counts.
    pub fn add(&mut self, o: &Agreement) {
        self.art_px += o.art_px;
        self.right_px += o.right_px;
        self.paint_px += o.paint_px;
        self.outside_px += o.outside_px;
    }
}

/// Compares the painted wall with the artwork, both seen on a wall of colour `wall`: a pixel is
/// right when no channel differs by more than `tolerance` (of 255).
pub fn compare(painted: &Pixmap, art: &Pixmap, wall: Color, tolerance: u8) -> Agreement {
    let mut a = Agreement::default();
    for (p, r) in painted.pixels().iter().zip(art.pixels()) {
        if r.alpha() < 128 {
            if p.alpha() > 0 {
                a.outside_px += 1;
            }
            continue;
        }
        a.art_px += 1;
        let (pc, rc) = (over(*p, wall), over(*r, wall));
        let near = |x: [u8; 3], y: [u8; 3]| x.iter().zip(y).all(|(u, v)| u.abs_diff(v) <= tolerance);
        if near(pc, rc) {
            a.right_px += 1;
        }
        if !near(rc, wall.0) {
            a.paint_px += 1;
        }
    }
    a
}

/// Paint on hidden parts: the length of each path's centreline (sampled every pixel) along which
/// the artwork shows no pixel of the path's colour (within `tolerance`) within `radius` metres.
/// Such paint lies under what is drawn over it (or off the art): it is never seen. Returns
/// `(path id, metres)` for each path with some.
pub fn hidden_paint(
    doc: &Document,
    art: &Pixmap,
    frame: &Frame,
    wall: Color,
    radius: f64,
    tolerance: u8,
) -> Vec<(String, f64)> {
    let r = (radius * frame.px_per_m).ceil() as i64;
    let (w, h) = (i64::from(art.width()), i64::from(art.height()));
    let px = art.pixels();
    let mut out = Vec::new();
    for p in &doc.paths {
        let step = 1.0 / frame.px_per_m;
        let mut stray = 0.0;
        for seg in p.points.windows(2) {
            let len = crate::geom::dist(seg[0], seg[1]);
            let n = (len / step).ceil().max(1.0) as usize;
            for k in 0..n {
                let t = (k as f64 + 0.5) / n as f64;
                let q = [
                    seg[0][0] + (seg[1][0] - seg[0][0]) * t,
                    seg[0][1] + (seg[1][1] - seg[0][1]) * t,
                ];
                let (x, y) = frame.to_px(q);
                let (x, y) = (x as i64, y as i64);
                let mut seen = false;
                'search: for yy in (y - r).max(0)..=(y + r).min(h - 1) {
                    for xx in (x - r).max(0)..=(x + r).min(w - 1) {
                        let c = px[(yy * w + xx) as usize];
                        if c.alpha() >= 128
                            && over(c, wall)
                                .iter()
                                .zip(p.color.0)
                                .all(|(u, v)| u.abs_diff(v) <= tolerance)
                        {
                            seen = true;
                            break 'search;
                        }
                    }
                }
                if !seen {
                    stray += len / n as f64;
                }
            }
        }
        if stray > 0.0 {
            out.push((p.id.clone(), stray));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Path, Role};

    const SVG: &[u8] = br##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><rect x="0" y="0" width="100" height="50" fill="#ff0000"/></svg>"##;

    #[test]
    fn a_plan_covering_the_art_agrees_and_one_off_it_does_not() {
        let place = Placement {
            m_per_unit: 0.01,
            origin: [0.0, 0.0],
        };
        let frame = Frame {
            min_x: 0.0,
            max_y: 1.0,
            px_per_m: 100.0,
            width: 100,
            height: 100,
        };
        let art = reference(SVG, place, &frame).unwrap();
        // The red half is the top half of the wall (y 0.5..1).
        let mut doc = Document::default();
        for k in 0..10 {
            let y = 0.525 + 0.05 * k as f64;
            doc.paths.push(Path::new(
                format!("f{k}"),
                Role::Fill,
                Color([255, 0, 0]),
                Cap::Wide,
                0.05,
                vec![[0.0, y], [1.0, y]],
            ));
        }
        let wall = Color([255, 255, 255]);
        let a = compare(&paint(&doc, &frame), &art, wall, 40);
        assert_eq!(a.art_px, 5000);
        assert!(a.right() > 0.97, "{a:?}");
        assert!(hidden_paint(&doc, &art, &frame, wall, 0.05, 40).is_empty());
        // Painted blue, on the wrong half: nothing right, all of it stray.
        for p in &mut doc.paths {
            p.color = Color([0, 0, 255]);
            for q in &mut p.points {
                q[1] -= 0.5;
            }
        }
        let a = compare(&paint(&doc, &frame), &art, wall, 40);
        assert!(a.right() < 0.01, "{a:?}");
        assert!(a.outside_px > 4000, "{a:?}");
        let stray = hidden_paint(&doc, &art, &frame, wall, 0.05, 40);
        assert_eq!(stray.len(), 10);
        assert!(stray.iter().all(|(_, m)| (m - 1.0).abs() < 0.02), "{stray:?}");
    }
}
