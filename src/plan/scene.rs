//! What the wall shows: the artwork flattened in paint order into disjoint coloured pieces and
//! the thin lines over them.
//!
//! A [`Scene`] is built by painting shapes in the SVG's paint order. Painting an opaque shape
//! removes what it covers from every piece painted before (exact polygon booleans with
//! `i_overlay`) and cuts the parts of earlier thin lines under it away, so what is left of each
//! shape is only what stays visible. A translucent shape splits the pieces beneath it: where it
//! lies over a piece it becomes a new piece of the colour it makes over that piece's colour; where
//! it lies over nothing, of the colour it makes over the wall. Thin lines (strokes a thin cap
//! paints in one pass) are kept as centrelines: they are painted over the pieces beneath them (an
//! ordering constraint, see [`layer`](Piece::layer)), and lose what later shapes cover.
//!
//! Every piece and line records its `layer`: the paint-order number of the SVG shape it came from.
//! Where paths of different colours still overlap on the wall, the lower layer must be painted
//! first; `sort-paths` keeps that order.

use crate::doc::Point;
use i_overlay::core::fill_rule::FillRule as IFill;
use i_overlay::core::overlay_rule::OverlayRule;
use i_overlay::float::single::SingleFloatOverlay;
use rstar::primitives::{GeomWithData, Rectangle};
use rstar::{AABB, RTree};

/// Polygons with holes: each shape is an outer contour followed by its holes (as `i_overlay`
/// writes them; inside is decided by the even-odd rule).
pub type Shapes = Vec<Vec<Vec<Point>>>;

/// Area below which a piece counts as gone, m² (a square of 0.1 mm).
pub const MIN_AREA: f64 = 1e-8;

/// A visible part of a filled shape (or of a stroke's outline), in one colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// What is visible, wall metres.
    pub shapes: Shapes,
    /// Its colour, sRGB channels 0-255 (blends are not rounded until the end).
    pub color: [f64; 3],
    /// The SVG element it came from (its id, may be empty).
    pub source: String,
    /// Paint-order number of that element.
    pub layer: u32,
    /// Where its colour came from: a plain fill, a gradient band...
    pub note: Option<String>,
    bbox: [f64; 4],
}

/// A thin line: a stroke painted along its centreline with the thin cap.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Centreline, wall metres, in drawing direction.
    pub points: Vec<Point>,
    /// Whether it is a closed loop (last point equals first).
    pub closed: bool,
    /// Colour, sRGB channels 0-255.
    pub color: [f64; 3],
    /// Painted width, metres.
    pub width: f64,
    /// The SVG element it came from.
    pub source: String,
    /// Paint-order number.
    pub layer: u32,
}

type Boxed = GeomWithData<Rectangle<Point>, usize>;

/// The flattened artwork. See the module docs.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// Visible pieces; `None` where a piece was covered completely.
    pieces: Vec<Option<Piece>>,
    /// Thin lines, in paint order; `None` where covered completely.
    lines: Vec<Option<Line>>,
    piece_tree: RTree<Boxed>,
    line_tree: RTree<Boxed>,
    /// The colour beneath everything (the wall), for translucent paint.
    pub background: [f64; 3],
}

fn rect(b: [f64; 4]) -> Rectangle<Point> {
    Rectangle::from_corners([b[0], b[1]], [b[2], b[3]])
}

fn envelope(b: [f64; 4]) -> AABB<Point> {
    AABB::from_corners([b[0], b[1]], [b[2], b[3]])
}

/// Bounding box of shapes (`None` when empty).
pub fn shapes_bbox(s: &Shapes) -> Option<[f64; 4]> {
    crate::doc::bounds_of(s.iter().flatten().flatten())
}

fn overlaps(a: [f64; 4], b: [f64; 4]) -> bool {
    a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
}

/// Signed area of a contour, positive counter-clockwise.
pub fn contour_area(c: &[Point]) -> f64 {
    let n = c.len();
    (0..n)
        .map(|i| {
            let (a, b) = (c[i], c[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// Area of shapes (outer contours minus holes), m².
pub fn area(s: &Shapes) -> f64 {
    s.iter()
        .map(|shape| {
            let mut it = shape.iter();
            let outer = it.next().map_or(0.0, |c| contour_area(c).abs());
            outer - it.map(|c| contour_area(c).abs()).sum::<f64>()
        })
        .sum::<f64>()
        .max(0.0)
        .abs()
}

/// Normalises rings under a fill rule into disjoint shapes.
pub fn from_rings(rings: &[Vec<Point>], evenodd: bool) -> Shapes {
    use i_overlay::float::simplify::SimplifyShape;
    let rule = if evenodd { IFill::EvenOdd } else { IFill::NonZero };
    let rings: Vec<Vec<Point>> = rings.iter().filter(|r| r.len() >= 3).cloned().collect();
    if rings.is_empty() {
        return Vec::new();
    }
    clean(rings.simplify_shape(rule))
}

/// Drops contours and shapes with no area.
fn clean(s: Shapes) -> Shapes {
    s.into_iter()
        .filter(|shape| {
            shape
                .first()
                .is_some_and(|c| c.len() >= 3 && contour_area(c).abs() > MIN_AREA / 10.0)
        })
        .collect()
}

/// `a` minus `b`.
pub fn difference(a: &Shapes, b: &Shapes) -> Shapes {
    if a.is_empty() || b.is_empty() {
        return a.clone();
    }
    clean(a.overlay(b, OverlayRule::Difference, IFill::EvenOdd))
}

/// `a` and `b`.
pub fn intersection(a: &Shapes, b: &Shapes) -> Shapes {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    clean(a.overlay(b, OverlayRule::Intersect, IFill::EvenOdd))
}

/// `a` or `b`.
pub fn union(a: &Shapes, b: &Shapes) -> Shapes {
    if a.is_empty() {
        return b.clone();
    }
    if b.is_empty() {
        return a.clone();
    }
    clean(a.overlay(b, OverlayRule::Union, IFill::EvenOdd))
}

/// Whether `p` is inside the shapes (even-odd over all contours).
pub fn contains(s: &Shapes, p: Point) -> bool {
    let mut inside = false;
    for c in s.iter().flatten() {
        let n = c.len();
        for i in 0..n {
            let (a, b) = (c[i], c[(i + 1) % n]);
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
    }
    inside
}

/// The parts of a polyline inside (`keep_inside`) or outside the shapes, in drawing direction.
/// A closed polyline cut into parts is re-joined across its seam.
pub fn clip_polyline(points: &[Point], closed: bool, s: &Shapes, keep_inside: bool) -> Vec<Vec<Point>> {
    let edges: Vec<(Point, Point)> = s
        .iter()
        .flatten()
        .flat_map(|c| (0..c.len()).map(move |i| (c[i], c[(i + 1) % c.len()])))
        .collect();
    let mut out: Vec<Vec<Point>> = Vec::new();
    let mut cur: Vec<Point> = Vec::new();
    for w in points.windows(2) {
        let (p, q) = (w[0], w[1]);
        let (lo, hi) = ([p[0].min(q[0]), p[1].min(q[1])], [p[0].max(q[0]), p[1].max(q[1])]);
        let mut ts = vec![0.0, 1.0];
        for &(a, b) in &edges {
            if a[0].max(b[0]) < lo[0]
                || a[0].min(b[0]) > hi[0]
                || a[1].max(b[1]) < lo[1]
                || a[1].min(b[1]) > hi[1]
            {
                continue;
            }
            if let Some(t) = crossing(p, q, a, b) {
                ts.push(t);
            }
        }
        ts.sort_by(f64::total_cmp);
        ts.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        for tw in ts.windows(2) {
            let (t0, t1) = (tw[0], tw[1]);
            let at = |t: f64| [p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t];
            let mid = at((t0 + t1) / 2.0);
            if contains(s, mid) == keep_inside {
                let a = at(t0);
                if cur.last().is_none_or(|l| crate::geom::dist(*l, a) > 1e-12) {
                    if cur.len() >= 2 {
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(a);
                }
                cur.push(at(t1));
            } else if cur.len() >= 2 {
                out.push(std::mem::take(&mut cur));
            } else {
                cur.clear();
            }
        }
    }
    if cur.len() >= 2 {
        out.push(cur);
    }
    // A loop cut open: its last part continues into its first.
    if closed && out.len() >= 2 {
        let first_start = out[0][0];
        let last = out.last().expect("two parts");
        if crate::geom::dist(last[last.len() - 1], first_start) < 1e-12 {
            let first = out.remove(0);
            let last = out.last_mut().expect("one part left");
            last.extend_from_slice(&first[1..]);
        }
    }
    for part in &mut out {
        crate::geom::dedup(part, 1e-9);
    }
    out.retain(|p| p.len() >= 2 && crate::geom::polyline_length(p) > 1e-6);
    out
}

/// Parameter along `p -> q` where it crosses segment `a -> b`, if it does.
fn crossing(p: Point, q: Point, a: Point, b: Point) -> Option<f64> {
    let r = [q[0] - p[0], q[1] - p[1]];
    let s = [b[0] - a[0], b[1] - a[1]];
    let den = r[0] * s[1] - r[1] * s[0];
    if den.abs() < 1e-300 {
        return None;
    }
    let ap = [a[0] - p[0], a[1] - p[1]];
    let t = (ap[0] * s[1] - ap[1] * s[0]) / den;
    let u = (ap[0] * r[1] - ap[1] * r[0]) / den;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some(t)
}

impl Scene {
    /// An empty scene over a wall of this colour.
    pub fn new(background: [f64; 3]) -> Scene {
        Scene {
            background,
            ..Scene::default()
        }
    }

    /// The visible pieces, in paint order.
    pub fn pieces(&self) -> impl Iterator<Item = &Piece> {
        self.pieces.iter().flatten()
    }

    /// The thin lines, in paint order.
    pub fn lines(&self) -> impl Iterator<Item = &Line> {
        self.lines.iter().flatten()
    }

    fn push_piece(&mut self, piece: Piece) {
        let k = self.pieces.len();
        self.piece_tree.insert(GeomWithData::new(rect(piece.bbox), k));
        self.pieces.push(Some(piece));
    }

    fn push_line(&mut self, line: Line) {
        let Some(b) = crate::doc::bounds_of(line.points.iter()) else {
            return;
        };
        let k = self.lines.len();
        self.line_tree.insert(GeomWithData::new(rect(b), k));
        self.lines.push(Some(line));
    }

    fn pieces_near(&self, b: [f64; 4]) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .piece_tree
            .locate_in_envelope_intersecting(&envelope(b))
            .map(|g| g.data)
            .filter(|&k| self.pieces[k].is_some())
            .collect();
        v.sort_unstable();
        v
    }

    /// Paints `shapes` in `color` at opacity `alpha` (see the module docs).
    pub fn paint(
        &mut self,
        shapes: Shapes,
        color: [f64; 3],
        alpha: f64,
        source: &str,
        layer: u32,
        note: Option<String>,
    ) {
        let Some(bbox) = shapes_bbox(&shapes) else { return };
        if area(&shapes) <= MIN_AREA || alpha <= 1e-3 {
            return;
        }
        let opaque = alpha >= 1.0 - 1e-3;
        let near = self.pieces_near(bbox);
        let mut uncovered = shapes.clone();
        let mut blended = Vec::new();
        for k in near {
            let piece = self.pieces[k].as_ref().expect("near pieces exist");
            if !overlaps(piece.bbox, bbox) {
                continue;
            }
            if !opaque {
                let inter = intersection(&piece.shapes, &shapes);
                if inter.is_empty() {
                    continue;
                }
                uncovered = difference(&uncovered, &piece.shapes);
                if area(&inter) > MIN_AREA {
                    blended.push((inter, crate::plan::colour::over(color, alpha, piece.color)));
                }
            }
            let rest = difference(&piece.shapes, &shapes);
            let piece = self.pieces[k].as_mut().expect("near pieces exist");
            if rest == piece.shapes {
                continue;
            }
            if area(&rest) <= MIN_AREA {
                self.pieces[k] = None;
            } else {
                piece.shapes = rest;
            }
        }
        // Thin lines under an opaque or translucent shape lose what it covers (a translucent
        // shape's blended colour is painted over them).
        let near_lines: Vec<usize> = self
            .line_tree
            .locate_in_envelope_intersecting(&envelope(bbox))
            .map(|g| g.data)
            .collect();
        for k in near_lines {
            let Some(line) = self.lines[k].take() else {
                continue;
            };
            let parts = clip_polyline(&line.points, line.closed, &shapes, false);
            let whole = parts.len() == 1 && parts[0] == line.points;
            if whole {
                self.lines[k] = Some(line);
                continue;
            }
            let mut parts = parts.into_iter();
            if let Some(first) = parts.next() {
                let closed = line.closed && first.first() == first.last() && first.len() > 2;
                self.lines[k] = Some(Line {
                    points: first,
                    closed,
                    ..line.clone()
                });
            }
            for p in parts {
                self.push_line(Line {
                    points: p,
                    closed: false,
                    ..line.clone()
                });
            }
        }
        if opaque {
            self.push_piece(Piece {
                shapes,
                color,
                source: source.to_string(),
                layer,
                note,
                bbox,
            });
            return;
        }
        for (s, c) in blended {
            self.piece(s, c, source, layer, note.clone());
        }
        let wall = crate::plan::colour::over(color, alpha, self.background);
        self.piece(uncovered, wall, source, layer, note);
    }

    fn piece(&mut self, shapes: Shapes, color: [f64; 3], source: &str, layer: u32, note: Option<String>) {
        if area(&shapes) <= MIN_AREA {
            return;
        }
        let Some(bbox) = shapes_bbox(&shapes) else { return };
        self.push_piece(Piece {
            shapes,
            color,
            source: source.to_string(),
            layer,
            note,
            bbox,
        });
    }

    /// Paints a thin line at opacity `alpha`: opaque, it lies over everything beneath; translucent,
    /// it is split where it crosses pieces and takes the colour it makes over each (over the wall
    /// where nothing lies beneath).
    pub fn stroke(&mut self, line: Line, alpha: f64) {
        if alpha <= 1e-3 || line.points.len() < 2 {
            return;
        }
        if alpha >= 1.0 - 1e-3 {
            self.push_line(line);
            return;
        }
        let Some(b) = crate::doc::bounds_of(line.points.iter()) else {
            return;
        };
        let b = [
            b[0] - line.width,
            b[1] - line.width,
            b[2] + line.width,
            b[3] + line.width,
        ];
        let mut rest = vec![(line.points.clone(), line.closed)];
        for k in self.pieces_near(b) {
            let piece = self.pieces[k].clone().expect("near pieces exist");
            let mut next = Vec::new();
            for (pts, closed) in rest {
                for inside in clip_polyline(&pts, closed, &piece.shapes, true) {
                    self.push_line(Line {
                        points: inside,
                        closed: false,
                        color: crate::plan::colour::over(line.color, alpha, piece.color),
                        ..line.clone()
                    });
                }
                next.extend(
                    clip_polyline(&pts, closed, &piece.shapes, false)
                        .into_iter()
                        .map(|p| (p, false)),
                );
            }
            rest = next;
        }
        let wall = crate::plan::colour::over(line.color, alpha, self.background);
        for (pts, closed) in rest {
            let closed = closed && pts.len() > 2 && pts.first() == pts.last();
            self.push_line(Line {
                points: pts,
                closed,
                color: wall,
                ..line.clone()
            });
        }
    }

    /// Keeps only what lies inside `clip` (a clip path or a mask's visible area).
    pub fn clip(&mut self, clip: &Shapes) {
        let mut pieces = std::mem::take(&mut self.pieces);
        let lines = std::mem::take(&mut self.lines);
        self.piece_tree = RTree::new();
        self.line_tree = RTree::new();
        for p in pieces.drain(..).flatten() {
            let shapes = intersection(&p.shapes, clip);
            if area(&shapes) > MIN_AREA {
                self.piece(shapes, p.color, &p.source, p.layer, p.note);
            }
        }
        for l in lines.into_iter().flatten() {
            let parts = clip_polyline(&l.points, l.closed, clip, true);
            let whole = parts.len() == 1 && parts[0] == l.points;
            for pts in parts {
                self.push_line(Line {
                    points: pts,
                    closed: l.closed && whole,
                    ..l.clone()
                });
            }
        }
    }

    /// Paints a group flattened on its own (`sub`) over this scene at opacity `alpha`, as SVG
    /// composites a group with `opacity`, a clip path or a mask.
    pub fn composite(&mut self, sub: Scene, alpha: f64) {
        for p in sub.pieces.into_iter().flatten() {
            self.paint(p.shapes, p.color, alpha, &p.source, p.layer, p.note);
        }
        for l in sub.lines.into_iter().flatten() {
            self.stroke(l, alpha);
        }
    }

    /// The union of the pieces whose colour passes `keep` (e.g. a mask's luminance threshold).
    pub fn area_where(&self, keep: impl Fn(&Piece) -> bool) -> Shapes {
        let mut rings: Vec<Vec<Point>> = Vec::new();
        for p in self.pieces().filter(|p| keep(p)) {
            rings.extend(p.shapes.iter().flatten().cloned());
        }
        // The pieces are disjoint: their contours together, even-odd, are their union.
        from_rings(&rings, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> Shapes {
        vec![vec![vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]]]
    }

    const BLUE: [f64; 3] = [0.0, 0.0, 255.0];
    const RED: [f64; 3] = [255.0, 0.0, 0.0];
    const WHITE: [f64; 3] = [255.0; 3];

    #[test]
    fn later_shapes_cut_what_they_cover_out_of_earlier_ones() {
        // A blue square, a red square over its right half, a small blue square on the red.
        let mut s = Scene::new(WHITE);
        s.paint(square(0.0, 0.0, 2.0, 2.0), BLUE, 1.0, "b", 0, None);
        s.paint(square(1.0, 0.0, 3.0, 2.0), RED, 1.0, "r", 1, None);
        s.paint(square(1.5, 0.5, 2.0, 1.0), BLUE, 1.0, "s", 2, None);
        let p: Vec<&Piece> = s.pieces().collect();
        assert_eq!(p.len(), 3);
        assert!(
            (area(&p[0].shapes) - 2.0).abs() < 1e-9,
            "blue keeps its left half"
        );
        assert!((area(&p[1].shapes) - (4.0 - 0.25)).abs() < 1e-9, "red has a hole");
        assert!((area(&p[2].shapes) - 0.25).abs() < 1e-9);
        assert_eq!(p[1].shapes[0].len(), 2, "outer contour and the hole");
        assert!(!contains(&p[1].shapes, [1.75, 0.75]) && contains(&p[1].shapes, [2.5, 1.5]));
        assert_eq!((p[0].layer, p[1].layer, p[2].layer), (0, 1, 2));
    }

    #[test]
    fn a_shape_covered_completely_disappears() {
        let mut s = Scene::new(WHITE);
        s.paint(square(1.0, 1.0, 2.0, 2.0), BLUE, 1.0, "small", 0, None);
        s.paint(square(0.0, 0.0, 3.0, 3.0), RED, 1.0, "big", 1, None);
        assert_eq!(s.pieces().count(), 1);
        assert_eq!(s.pieces().next().unwrap().source, "big");
    }

    #[test]
    fn thin_lines_lose_what_later_fills_cover_and_keep_their_direction() {
        let mut s = Scene::new(WHITE);
        s.stroke(
            Line {
                points: vec![[0.0, 0.5], [3.0, 0.5]],
                closed: false,
                color: BLUE,
                width: 0.04,
                source: "l".into(),
                layer: 0,
            },
            1.0,
        );
        s.paint(square(1.0, 0.0, 2.0, 1.0), RED, 1.0, "r", 1, None);
        let l: Vec<&Line> = s.lines().collect();
        assert_eq!(l.len(), 2);
        assert_eq!(l[0].points, vec![[0.0, 0.5], [1.0, 0.5]]);
        assert_eq!(l[1].points, vec![[2.0, 0.5], [3.0, 0.5]]);
    }

    #[test]
    fn a_loop_cut_once_stays_one_path_across_its_seam() {
        let ring = vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.0]];
        // Cut the right side: what is left runs from the cut round the left back to the cut.
        let parts = clip_polyline(&ring, true, &square(1.5, 0.5, 3.0, 1.5), false);
        assert_eq!(parts.len(), 1, "{parts:?}");
        let len = crate::geom::polyline_length(&parts[0]);
        assert!((len - 7.0).abs() < 1e-9, "{len}");
    }

    #[test]
    fn translucent_paint_takes_the_colour_it_makes_over_each_part_beneath() {
        let mut s = Scene::new(WHITE);
        s.paint(square(0.0, 0.0, 1.0, 1.0), BLUE, 1.0, "b", 0, None);
        s.paint(square(0.5, 0.0, 1.5, 1.0), RED, 0.5, "r", 1, None);
        let p: Vec<&Piece> = s.pieces().collect();
        assert_eq!(p.len(), 3);
        let find = |c: [f64; 3]| p.iter().find(|q| q.color == c).map(|q| area(&q.shapes));
        assert!((find(BLUE).unwrap() - 0.5).abs() < 1e-9);
        assert!(
            (find([127.5, 0.0, 127.5]).unwrap() - 0.5).abs() < 1e-9,
            "red over blue"
        );
        assert!(
            (find([255.0, 127.5, 127.5]).unwrap() - 0.5).abs() < 1e-9,
            "red over the wall"
        );
    }

    #[test]
    fn clipping_keeps_the_inside_of_pieces_and_lines() {
        let mut s = Scene::new(WHITE);
        s.paint(square(0.0, 0.0, 2.0, 2.0), BLUE, 1.0, "b", 0, None);
        s.stroke(
            Line {
                points: vec![[-1.0, 1.0], [3.0, 1.0]],
                closed: false,
                color: RED,
                width: 0.04,
                source: "l".into(),
                layer: 1,
            },
            1.0,
        );
        s.clip(&square(1.0, -1.0, 5.0, 5.0));
        assert!((area(&s.pieces().next().unwrap().shapes) - 2.0).abs() < 1e-9);
        assert_eq!(s.lines().next().unwrap().points, vec![[1.0, 1.0], [3.0, 1.0]]);
    }

    #[test]
    fn rings_are_normalised_by_their_fill_rule() {
        let outer = vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        let inner = vec![[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]];
        assert!((area(&from_rings(&[outer.clone(), inner.clone()], false)) - 16.0).abs() < 1e-9);
        assert!((area(&from_rings(&[outer, inner], true)) - 12.0).abs() < 1e-9);
    }
}
