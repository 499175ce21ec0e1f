//! The crew's overlay: the plan (path indices and ids, arc-length ticks) and the paint log
//! reprojected through the calibrated camera onto a photo of the wall, so that a wrong segment
//! can be pointed at and written into the eraser's list (`PATH FROM TO`, see `erase`).
//!
//! Wall points (`d = 0`) go through the full camera model, lens distortion included; each path
//! segment is cut into pieces of at most [`Options::step`] so that its image bends as the lens
//! bends it. The plan is drawn in cyan with a tick every [`Options::ticks`] metres of arc length
//! (labelled at whole metres), each path's start dot labelled `INDEX ID`; the paint as magenta
//! lines through consecutive samples of a burst. Labels use the system fonts (as `preview`
//! does): without fonts they are left out, with a warning.

use super::camera::Camera;
use crate::doc::paint_log::PaintSample;
use crate::doc::{Document, Point};
use crate::error::{Error, Result, Warning};
use std::fmt::Write as _;
use std::ops::Range;

/// Overlay options.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Which paths (indices) to draw; all when `None`.
    pub paths: Option<Range<usize>>,
    /// Arc length between ticks along a path, metres (0: none).
    pub ticks: f64,
    /// Longest piece a segment is cut into before projection, metres.
    pub step: f64,
    /// Label font size, pixels.
    pub label_px: f64,
    /// Line width, pixels.
    pub line_px: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            paths: None,
            ticks: 0.5,
            step: 0.02,
            label_px: 14.0,
            line_px: 2.0,
        }
    }
}

/// What an overlay drew.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Drawn {
    /// Paths drawn (at least partly in view).
    pub paths: usize,
    /// Paths wholly outside the photo.
    pub outside: usize,
    /// Paint samples drawn.
    pub paint_samples: usize,
}

fn num(out: &mut String, v: f64) {
    let _ = write!(out, "{:.1}", v);
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The pixels of a wall polyline, cut into pieces of at most `step` metres.
fn project_line(cam: &Camera, pts: &[Point], step: f64) -> Vec<Option<[f64; 2]>> {
    let mut out = Vec::new();
    for (i, w) in pts.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = ((len / step).ceil() as usize).clamp(1, 10_000);
        for k in usize::from(i > 0)..=n {
            let f = k as f64 / n as f64;
            out.push(cam.project([a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, 0.0]));
        }
    }
    if pts.len() == 1 {
        out.push(cam.project([pts[0][0], pts[0][1], 0.0]));
    }
    out
}

fn polyline_svg(out: &mut String, px: &[Option<[f64; 2]>], style: &str) {
    let mut open = false;
    for p in px {
        match p {
            Some(p) => {
                if !open {
                    out.push_str("<polyline ");
                    out.push_str(style);
                    out.push_str(" points=\"");
                    open = true;
                }
                num(out, p[0]);
                out.push(',');
                num(out, p[1]);
                out.push(' ');
            }
            None if open => {
                out.push_str("\"/>\n");
                open = false;
            }
            None => {}
        }
    }
    if open {
        out.push_str("\"/>\n");
    }
}

/// The point at arc length `s` along a polyline and the unit tangent there; `cum` holds the
/// arc length at each point ([`cumulative`]), so a lookup is a binary search.
fn at_length(pts: &[Point], cum: &[f64], s: f64) -> Option<(Point, Point)> {
    // The first segment whose end reaches `s`, skipping zero-length ones.
    let mut k = cum.partition_point(|&c| c < s).max(1);
    while k < pts.len() && cum[k] - cum[k - 1] <= 0.0 {
        k += 1;
    }
    if k >= pts.len() {
        return None;
    }
    let (a, b) = (pts[k - 1], pts[k]);
    let len = cum[k] - cum[k - 1];
    let f = (s - cum[k - 1]) / len;
    Some((
        [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f],
        [(b[0] - a[0]) / len, (b[1] - a[1]) / len],
    ))
}

/// Arc length at each point of a polyline, m.
fn cumulative(pts: &[Point]) -> Vec<f64> {
    let mut acc = 0.0;
    let mut out = Vec::with_capacity(pts.len());
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            acc += (p[0] - pts[i - 1][0]).hypot(p[1] - pts[i - 1][1]);
        }
        out.push(acc);
    }
    out
}

/// Most ticks an overlay draws over all the paths in its photo: the default 0.5 m over the 12 km
/// of fill lines of a 30 m x 20 m wall is 24,000.
pub const MAX_TICKS: usize = 100_000;

fn path_length(points: &[[f64; 2]]) -> f64 {
    points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// The overlay as SVG, `width` x `height` pixels (the photo's size), transparent background.
pub fn svg(doc: &Document, paint: &[PaintSample], cam: &Camera, opts: &Options) -> Result<(String, Drawn)> {
    for (name, v) in [
        ("ticks", opts.ticks),
        ("label-size", opts.label_px),
        ("line-width", opts.line_px),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::Usage(format!("--{name} must be a number >= 0, not {v}")));
        }
    }
    let range = opts.paths.clone().unwrap_or(0..doc.paths.len());
    let (w, h) = (cam.k.width, cam.k.height);
    let in_view = |p: &[f64; 2]| p[0] >= 0.0 && p[1] >= 0.0 && p[0] < f64::from(w) && p[1] < f64::from(h);
    // Each path of the range projected, `None` when none of it is in the photo.
    let projected: Vec<Option<Vec<Option<[f64; 2]>>>> = doc
        .paths
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if !range.contains(&i) {
                return None;
            }
            let px = project_line(cam, &p.points, opts.step.max(1e-3));
            px.iter().flatten().any(in_view).then_some(px)
        })
        .collect();
    if opts.ticks > 0.0 {
        // Bounded by design: the ticks of all the paths drawn together (those in the photo),
        // not per path.
        let total: f64 = doc
            .paths
            .iter()
            .zip(&projected)
            .filter(|(_, px)| px.is_some())
            .map(|(p, _)| path_length(&p.points))
            .sum();
        let n = total / opts.ticks;
        if n > MAX_TICKS as f64 {
            return Err(Error::Usage(format!(
                "--ticks {} m gives {n:.0} ticks over the {total:.1} m of path in the photo; at most {MAX_TICKS} (a tick every {:.3} m or more, or --ticks 0 for none)",
                opts.ticks,
                total / MAX_TICKS as f64
            )));
        }
    }
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n"
    );
    let mut drawn = Drawn::default();
    let lw = opts.line_px;
    let mut labels = String::new();
    let plan_style = format!(
        "fill=\"none\" stroke=\"#00e5ff\" stroke-width=\"{lw}\" stroke-linejoin=\"round\" stroke-opacity=\"0.9\""
    );
    s.push_str("<g id=\"plan\">\n");
    for (i, (p, px)) in doc.paths.iter().zip(projected).enumerate() {
        if !range.contains(&i) {
            continue;
        }
        let Some(px) = px else {
            drawn.outside += 1;
            continue;
        };
        drawn.paths += 1;
        polyline_svg(&mut s, &px, &plan_style);
        if let Some(Some(first)) = px.first() {
            let _ = writeln!(
                s,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{:.1}\" fill=\"#00e5ff\"/>",
                first[0],
                first[1],
                2.0 * lw
            );
            let _ = writeln!(
                labels,
                "<text x=\"{:.1}\" y=\"{:.1}\">{} {}</text>",
                first[0] + 3.0 * lw,
                first[1] - 3.0 * lw,
                i,
                escape(&p.id)
            );
        }
        if opts.ticks > 0.0 {
            let cum = cumulative(&p.points);
            let n = (cum.last().copied().unwrap_or(0.0) / opts.ticks).floor() as usize;
            for k in 1..=n {
                let at = k as f64 * opts.ticks;
                let Some((q, t)) = at_length(&p.points, &cum, at) else {
                    continue;
                };
                let Some(c) = cam.project([q[0], q[1], 0.0]) else {
                    continue;
                };
                // The tick across the path, 4 line widths long, through a nearby point's pixel.
                let Some(c2) = cam.project([q[0] - t[1] * 0.01, q[1] + t[0] * 0.01, 0.0]) else {
                    continue;
                };
                let (dx, dy) = (c2[0] - c[0], c2[1] - c[1]);
                let dl = dx.hypot(dy).max(1e-9);
                let (ux, uy) = (dx / dl * 3.0 * lw, dy / dl * 3.0 * lw);
                let _ = writeln!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#00e5ff\" stroke-width=\"{lw}\"/>",
                    c[0] - ux,
                    c[1] - uy,
                    c[0] + ux,
                    c[1] + uy
                );
                let whole = (at - at.round()).abs() < 1e-9;
                if whole {
                    let _ = writeln!(
                        labels,
                        "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{:.1}\">{}</text>",
                        c[0] + 2.0 * ux,
                        c[1] + 2.0 * uy,
                        opts.label_px * 0.8,
                        at.round()
                    );
                }
            }
        }
    }
    s.push_str("</g>\n<g id=\"paint\">\n");
    let paint_style = format!(
        "fill=\"none\" stroke=\"#ff2bd6\" stroke-width=\"{lw}\" stroke-linejoin=\"round\" stroke-opacity=\"0.85\""
    );
    let mut burst: Vec<Point> = Vec::new();
    let flush = |burst: &mut Vec<Point>, s: &mut String| {
        if burst.len() >= 2 {
            let px: Vec<_> = burst.iter().map(|p| cam.project([p[0], p[1], 0.0])).collect();
            polyline_svg(s, &px, &paint_style);
        } else if let Some(p) = burst.first()
            && let Some(c) = cam.project([p[0], p[1], 0.0])
        {
            let _ = writeln!(
                s,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{lw}\" fill=\"#ff2bd6\"/>",
                c[0], c[1]
            );
        }
        burst.clear();
    };
    let mut prev: Option<&PaintSample> = None;
    for q in paint {
        if let Some(p) = prev
            && (q.t - p.t > 0.1 || (q.x - p.x).hypot(q.y - p.y) > 0.1)
        {
            flush(&mut burst, &mut s);
        }
        burst.push([q.x, q.y]);
        drawn.paint_samples += 1;
        prev = Some(q);
    }
    flush(&mut burst, &mut s);
    s.push_str("</g>\n");
    let _ = writeln!(
        s,
        "<g id=\"labels\" font-family=\"sans-serif\" font-size=\"{:.1}\" fill=\"#000000\" stroke=\"#ffffff\" stroke-width=\"3\" paint-order=\"stroke\">\n{labels}</g>\n</svg>",
        opts.label_px
    );
    Ok((s, drawn))
}

/// Draws the overlay SVG over a photo (PNG or JPEG bytes) and returns the PNG.
pub fn compose(
    photo: &[u8],
    photo_name: &str,
    svg: &str,
    fonts: usvg::fontdb::Database,
) -> Result<(Vec<u8>, Vec<Warning>)> {
    let mut warnings = Vec::new();
    if fonts.is_empty() {
        warnings.push(Warning::new("", "no fonts found: the overlay has no labels"));
    }
    let img = image::load_from_memory(photo)
        .map_err(|e| Error::invalid("", format!("cannot decode the photo: {e}")).in_file(photo_name))?
        .into_rgba8();
    let (w, h) = img.dimensions();
    let size = resvg::tiny_skia::IntSize::from_wh(w, h)
        .ok_or_else(|| Error::invalid("", "the photo is empty").in_file(photo_name))?;
    let pixmap = resvg::tiny_skia::Pixmap::from_vec(img.into_raw(), size)
        .ok_or_else(|| Error::Runtime("cannot make the overlay image".into()))?;
    let bytes = crate::render::svg_onto_png(svg, fonts, pixmap, "overlay")?;
    Ok((bytes, warnings))
}

#[cfg(test)]
mod tests {
    use super::super::camera::{Intrinsics, Pose};
    use super::*;
    use crate::doc::{Cap, Color, Path, Role};

    #[test]
    fn plan_and_paint_land_where_the_camera_sees_them() {
        let cam = Camera {
            k: Intrinsics {
                fx: 500.0,
                fy: 500.0,
                cx: 199.5,
                cy: 149.5,
                dist: vec![-0.1],
                width: 400,
                height: 300,
            },
            pose: Pose::looking([1.0, 1.0, 4.0], [0.0, 0.0, -1.0]),
        };
        let mut doc = Document::default();
        doc.paths.push(Path::new(
            "p1",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[0.5, 1.0], [1.5, 1.0]],
        ));
        doc.paths.push(Path::new(
            "far",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[50.0, 1.0], [51.0, 1.0]],
        ));
        let paint: Vec<PaintSample> = (0..10)
            .map(|i| PaintSample {
                t: i as f64 * 0.02,
                x: 0.5 + 0.1 * i as f64,
                y: 1.02,
                width: 0.02,
                color: Color::BLACK,
                ..PaintSample::default()
            })
            .collect();
        let (svg, drawn) = svg(&doc, &paint, &cam, &Options::default()).unwrap();
        assert_eq!(
            drawn,
            Drawn {
                paths: 1,
                outside: 1,
                paint_samples: 10
            }
        );
        assert!(svg.contains(">0 p1</text>"), "{svg}");
        // The plan's first point is the projection of (0.5, 1.0).
        let c = cam.project([0.5, 1.0, 0.0]).unwrap();
        assert!(svg.contains(&format!("<circle cx=\"{:.1}\" cy=\"{:.1}\"", c[0], c[1])));
        // One tick at 0.5 m; a labelled tick at 1.0 m.
        assert_eq!(svg.matches("<line ").count(), 2);
        assert!(svg.contains(">1</text>"));
        let photo = crate::vision::gray::Gray::new(400, 300).to_png().unwrap();
        let (png, _) = compose(&photo, "photo.png", &svg, usvg::fontdb::Database::new()).unwrap();
        let back = image::load_from_memory(&png).unwrap().into_rgb8();
        let px = back.get_pixel(c[0].round() as u32, c[1].round() as u32);
        assert!(px[2] > 150 && px[0] < 100, "cyan start dot: {px:?}");
        // Ticks are bounded over the paths in the photo, not per path: the 1 m in view at
        // 1/100,001 m would be one tick more than allowed, and is refused as bad input (the
        // path outside the photo does not count).
        let fine = Options {
            ticks: 1.0 / (MAX_TICKS as f64 + 1.0),
            ..Options::default()
        };
        match super::svg(&doc, &paint, &cam, &fine) {
            Err(Error::Usage(m)) => assert!(
                m.contains("--ticks") && m.contains("of path in the photo") && m.contains("at most 100000"),
                "{m}"
            ),
            other => panic!("{:?}", other.map(|r| r.1)),
        }
        let ok = Options {
            ticks: 2.0 / MAX_TICKS as f64,
            paths: Some(0..1),
            ..Options::default()
        };
        let (svg_ok, _) = super::svg(&doc, &paint, &cam, &ok).unwrap();
        let n = svg_ok.matches("<line ").count();
        assert!((MAX_TICKS / 2 - 1..=MAX_TICKS / 2).contains(&n), "{n} ticks");
    }

    #[test]
    fn a_point_at_a_length_is_found_by_search_as_by_walking() {
        let pts = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 2.0], [4.0, 6.0]];
        let cum = cumulative(&pts);
        assert_eq!(cum, vec![0.0, 1.0, 1.0, 3.0, 8.0]);
        for (s, want, tangent) in [
            (0.0, [0.0, 0.0], [1.0, 0.0]),
            (0.5, [0.5, 0.0], [1.0, 0.0]),
            (1.0, [1.0, 0.0], [1.0, 0.0]),
            (2.0, [1.0, 1.0], [0.0, 1.0]),
            (5.5, [2.5, 4.0], [0.6, 0.8]),
            (8.0, [4.0, 6.0], [0.6, 0.8]),
        ] {
            let (q, t) = at_length(&pts, &cum, s).unwrap();
            for i in 0..2 {
                assert!(
                    (q[i] - want[i]).abs() < 1e-12 && (t[i] - tangent[i]).abs() < 1e-12,
                    "{s}: {q:?} {t:?}"
                );
            }
        }
        assert!(at_length(&pts, &cum, 8.5).is_none());
    }
}
