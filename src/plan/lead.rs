//! Leads: the one builder of the unpainted run-ups (`lead_in`) and run-outs (`lead_out`) that
//! `extend-paths` adds and `plan-spray` lengthens, with one tangent rule and one inside test.
//!
//! - The tangent at an end of a polyline is the chord from the end to the point `window` metres
//!   along it (at most a quarter of its length), so millimetre noise in the first segments of a
//!   flattened curve does not turn the lead ([`start_tangent`], [`end_tangent`]).
//! - The flyable [`Area`]: at least `min_height` above ground and, when the wall's size is known,
//!   on the wall ([`Area::of`]); [`Area::contains`] is the one inside test (1 µm of slack).
//! - [`lead`] builds a lead of a given length from an end along a direction, kept in the area
//!   (bent along the boundary it meets, or shortened); [`lengthen_in`] and [`lengthen_out`]
//!   extend a path's existing leads straight along the flown line's end tangents.

use crate::doc::{Document, Path, Point};
use crate::geom::{direction, point_at, polyline_length};

/// Leads shorter than this are left out, metres.
const TINY: f64 = 1e-6;

/// The window over which `plan-spray` takes the tangent it lengthens leads along, metres (the
/// default of `extend-paths --window`).
pub const WINDOW: f64 = 0.03;

/// The box a lead must stay in, wall frame metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Area {
    /// Lowest x.
    pub x0: f64,
    /// Highest x.
    pub x1: f64,
    /// Lowest y.
    pub y0: f64,
    /// Highest y.
    pub y1: f64,
}

impl Area {
    /// The flyable area of a document (see the module docs).
    ///
    /// `None` when the document has no `wall` block.
    pub fn of(doc: &Document, min_height: f64) -> Option<Area> {
        let wall = doc.wall.as_ref()?;
        let origin = wall.origin_height;
        Some(Area {
            x0: if wall.width.is_some() {
                0.0
            } else {
                f64::NEG_INFINITY
            },
            x1: wall.width.unwrap_or(f64::INFINITY),
            y0: min_height - origin,
            y1: wall.height.map_or(f64::INFINITY, |h| h - origin),
        })
    }

    /// No limits at all.
    pub const UNLIMITED: Area = Area {
        x0: f64::NEG_INFINITY,
        x1: f64::INFINITY,
        y0: f64::NEG_INFINITY,
        y1: f64::INFINITY,
    };

    /// Whether `p` is in the area, with 1 µm of slack (the document's "same point").
    pub fn contains(&self, p: Point) -> bool {
        let e = 1e-6;
        p[0] >= self.x0 - e && p[0] <= self.x1 + e && p[1] >= self.y0 - e && p[1] <= self.y1 + e
    }

    /// Distance along unit `u` from `p` (inside) to the boundary, and the limit met there.
    fn exit(&self, p: Point, u: [f64; 2]) -> (f64, Limit) {
        let mut best = (f64::INFINITY, Limit::Bottom);
        let mut try_face = |t: f64, limit: Limit| {
            if t < best.0 {
                best = (t.max(0.0), limit);
            }
        };
        if u[0] > 0.0 {
            try_face((self.x1 - p[0]) / u[0], Limit::Right);
        } else if u[0] < 0.0 {
            try_face((self.x0 - p[0]) / u[0], Limit::Left);
        }
        if u[1] > 0.0 {
            try_face((self.y1 - p[1]) / u[1], Limit::Top);
        } else if u[1] < 0.0 {
            try_face((self.y0 - p[1]) / u[1], Limit::Bottom);
        }
        best
    }
}

/// Which side of the flyable area a lead met.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// `x = 0` (the wall's left edge).
    Left,
    /// `x = wall.width`.
    Right,
    /// The minimum height above ground.
    Bottom,
    /// The wall's top.
    Top,
}

impl Limit {
    /// The side, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Limit::Left => "the wall's left edge",
            Limit::Right => "the wall's right edge",
            Limit::Bottom => "the minimum height above ground",
            Limit::Top => "the wall's top",
        }
    }
}

/// What became of one lead.
#[derive(Debug, Clone, PartialEq)]
pub enum Lead {
    /// Straight, full length.
    Full(Vec<Point>),
    /// Bent along the boundary after meeting it.
    Bent(Vec<Point>, Limit),
    /// Shortened at the boundary.
    Short(Vec<Point>, Limit),
    /// No room at all.
    None(Limit),
    /// The path's end is outside the area.
    Outside,
}

/// A lead of `len` metres from `p` along unit `u`, kept inside `area`; points go from `p` outward.
pub fn lead(p: Point, u: [f64; 2], len: f64, area: &Area) -> Lead {
    if !area.contains(p) {
        return Lead::Outside;
    }
    let (d, limit) = area.exit(p, u);
    if d >= len {
        return Lead::Full(vec![p, [p[0] + len * u[0], p[1] + len * u[1]]]);
    }
    let hit = [p[0] + d * u[0], p[1] + d * u[1]];
    let rest = len - d;
    // Slide along the face met, in the direction of the lead's component along it.
    let (along, lo, hi, axis) = match limit {
        Limit::Left | Limit::Right => (u[1], area.y0, area.y1, 1),
        Limit::Bottom | Limit::Top => (u[0], area.x0, area.x1, 0),
    };
    let mut pts = if d > TINY { vec![p, hit] } else { vec![p] };
    if along.abs() >= 0.2 {
        let room = if along > 0.0 {
            hi - hit[axis]
        } else {
            hit[axis] - lo
        };
        let slide = rest.min(room.max(0.0));
        if slide > TINY {
            let mut q = hit;
            q[axis] += slide * along.signum();
            if d <= TINY {
                pts = vec![p];
            }
            pts.push(q);
            return Lead::Bent(pts, limit);
        }
    }
    if pts.len() >= 2 {
        Lead::Short(pts, limit)
    } else {
        Lead::None(limit)
    }
}

/// Unit tangent at the start of `points`, in drawing direction, over arc length `window`.
pub fn start_tangent(points: &[Point], window: f64) -> Option<[f64; 2]> {
    let len = polyline_length(points);
    if len <= TINY {
        return None;
    }
    let s = window.min(len / 4.0);
    direction(points[0], point_at(points, s))
        .or_else(|| points.windows(2).find_map(|w| direction(w[0], w[1])))
}

/// Unit tangent at the end of `points`, in drawing direction, over arc length `window`.
pub fn end_tangent(points: &[Point], window: f64) -> Option<[f64; 2]> {
    let back: Vec<Point> = points.iter().rev().copied().collect();
    start_tangent(&back, window).map(|u| [-u[0], -u[1]])
}

/// The whole flown line of a path: lead-in, points, lead-out (shared points not repeated).
pub fn flown_line(path: &Path) -> Vec<Point> {
    let mut line = Vec::new();
    if let Some(l) = &path.lead_in {
        line.extend_from_slice(&l[..l.len() - 1]);
    }
    line.extend_from_slice(&path.points);
    if let Some(l) = &path.lead_out {
        line.extend_from_slice(&l[1..]);
    }
    line
}

/// Extends a path's lead-in backwards by `by` metres along the flown line's start tangent
/// (creating a lead-in when there is none).
pub fn lengthen_in(path: &mut Path, by: f64, window: f64) {
    let dir = start_tangent(&flown_line(path), window).unwrap_or([1.0, 0.0]);
    let lead = path
        .lead_in
        .get_or_insert_with(|| vec![path.points[0], path.points[0]]);
    let first = lead[0];
    let new = [first[0] - dir[0] * by, first[1] - dir[1] * by];
    if lead.len() == 2 && lead[0] == lead[1] {
        lead[0] = new;
    } else {
        lead.insert(0, new);
    }
}

/// Extends a path's lead-out forwards by `by` metres along the flown line's end tangent
/// (creating a lead-out when there is none).
pub fn lengthen_out(path: &mut Path, by: f64, window: f64) {
    let dir = end_tangent(&flown_line(path), window).unwrap_or([1.0, 0.0]);
    let end = path.end();
    let lead = path.lead_out.get_or_insert_with(|| vec![end, end]);
    let last = lead[lead.len() - 1];
    let new = [last[0] + dir[0] * by, last[1] + dir[1] * by];
    let n = lead.len();
    if n == 2 && lead[0] == lead[1] {
        lead[1] = new;
    } else {
        lead.push(new);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Role};

    #[test]
    fn tangents_ignore_millimetre_noise_at_both_ends() {
        // Along +x, with a 1 mm kink in the first and the last 2 mm.
        let pts = vec![
            [0.0, 0.0],
            [0.001, 0.001],
            [0.002, 0.0],
            [0.5, 0.0],
            [0.998, 0.0],
            [0.999, -0.001],
            [1.0, 0.0],
        ];
        let s = start_tangent(&pts, 0.03).unwrap();
        let e = end_tangent(&pts, 0.03).unwrap();
        assert!(s[0] > 0.999 && e[0] > 0.999, "{s:?} {e:?}");
    }

    #[test]
    fn lengthening_continues_the_flown_line_straight() {
        let mut p = Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[1.0, 1.0], [2.0, 1.0]],
        );
        lengthen_in(&mut p, 0.25, WINDOW);
        lengthen_out(&mut p, 0.5, WINDOW);
        assert_eq!(p.lead_in, Some(vec![[0.75, 1.0], [1.0, 1.0]]));
        assert_eq!(p.lead_out, Some(vec![[2.0, 1.0], [2.5, 1.0]]));
        lengthen_in(&mut p, 0.25, WINDOW);
        assert_eq!(p.lead_in, Some(vec![[0.5, 1.0], [0.75, 1.0], [1.0, 1.0]]));
    }

    #[test]
    fn the_area_keeps_one_micrometre_of_slack() {
        let a = Area {
            x0: 0.0,
            x1: 1.0,
            y0: 0.0,
            y1: 1.0,
        };
        assert!(a.contains([1.0 + 5e-7, 0.5]));
        assert!(!a.contains([1.0 + 2e-6, 0.5]));
    }
}
