//! The flown line of a path and the painted-interval bookkeeping.
//!
//! A [`Line`] is `lead_in`, then `points`, then `lead_out` as one polyline parameterised by arc
//! length `s` (metres from the start of the lead-in, as `spray.on`/`spray.off` are). Before
//! `s = 0` and after its end the line continues straight along its end segments, which is where
//! `fly` adds the run-up the vehicle needs to reach painting speed. The painted part runs from
//! [`Line::paint_start`] to [`Line::paint_end`]; painted coordinates `u` (metres along `points`,
//! as the state file and eraser lists use) are `s - paint_start`.
//!
//! [`Intervals`] is a set of painted `u` intervals, merged as they are added.

use crate::doc::{Path, Point};
use serde::{Deserialize, Serialize};

/// A path's flown line.
#[derive(Debug, Clone)]
pub struct Line {
    pts: Vec<Point>,
    cum: Vec<f64>,
    /// Arc length of `points[0]`, m.
    pub paint_start: f64,
    /// Arc length of the last painted point, m.
    pub paint_end: f64,
}

/// Where a point lies relative to a [`Line`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the nearest point, m.
    pub s: f64,
    /// Signed distance, positive to the left of the direction of travel, m.
    pub lateral: f64,
    /// Unit tangent there.
    pub tangent: [f64; 2],
}

fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: Point) -> f64 {
    a[0].hypot(a[1])
}

impl Line {
    /// The flown line of `path`: lead-in, points, lead-out (repeated points dropped).
    pub fn of(path: &Path) -> Line {
        let mut pts: Vec<Point> = Vec::new();
        let push = |p: Point, pts: &mut Vec<Point>| {
            if pts.last().is_none_or(|q| norm(sub(p, *q)) > 1e-6) {
                pts.push(p);
            }
        };
        for p in path.lead_in.iter().flatten() {
            push(*p, &mut pts);
        }
        let lead = crate::geom::polyline_length(path.lead_in.as_deref().unwrap_or(&[]));
        for p in &path.points {
            push(*p, &mut pts);
        }
        for p in path.lead_out.iter().flatten() {
            push(*p, &mut pts);
        }
        if pts.len() < 2 {
            // A degenerate path (validated documents have none): a 1 mm stub along x.
            let p = pts.first().copied().unwrap_or([0.0, 0.0]);
            pts = vec![p, [p[0] + 1e-3, p[1]]];
        }
        let mut cum = vec![0.0];
        for w in pts.windows(2) {
            cum.push(cum[cum.len() - 1] + norm(sub(w[1], w[0])));
        }
        Line {
            pts,
            cum,
            paint_start: lead,
            paint_end: lead + path.length(),
        }
    }

    /// A line straight through `points` with no leads (for tests and run-ups).
    pub fn through(points: &[Point]) -> Line {
        let p = Path::new(
            "",
            crate::doc::Role::Stroke,
            crate::doc::Color::BLACK,
            crate::doc::Cap::Thin,
            0.01,
            points.to_vec(),
        );
        Line::of(&p)
    }

    /// Total arc length, m.
    pub fn len(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }

    /// Always false: a line has at least one segment.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Painted length, m.
    pub fn painted_len(&self) -> f64 {
        self.paint_end - self.paint_start
    }

    fn segment(&self, s: f64) -> usize {
        let n = self.pts.len() - 1;
        match self.cum.partition_point(|&c| c <= s) {
            0 => 0,
            i => (i - 1).min(n - 1),
        }
    }

    /// The point at arc length `s` (extended straight beyond both ends).
    pub fn at(&self, s: f64) -> Point {
        let i = self.segment(s);
        let t = self.tangent(s);
        let a = self.pts[i];
        let ds = s - self.cum[i];
        [a[0] + t[0] * ds, a[1] + t[1] * ds]
    }

    /// The unit tangent at arc length `s`.
    pub fn tangent(&self, s: f64) -> [f64; 2] {
        let i = self.segment(s);
        let d = sub(self.pts[i + 1], self.pts[i]);
        let l = norm(d).max(1e-12);
        [d[0] / l, d[1] / l]
    }

    /// The nearest point of the line to `p` with arc length within `window` of `hint` (so that
    /// a closed or self-crossing path is followed where the drone is on it).
    pub fn project(&self, p: Point, hint: f64, window: f64) -> Projection {
        let (lo, hi) = (hint - window, hint + window);
        let n = self.pts.len() - 1;
        let mut best: Option<(f64, f64)> = None;
        for i in 0..n {
            let (s0, s1) = (self.cum[i], self.cum[i + 1]);
            // The first and last segments extend without end.
            let s_min = if i == 0 { f64::NEG_INFINITY } else { s0 };
            let s_max = if i == n - 1 { f64::INFINITY } else { s1 };
            if s_max < lo || s_min > hi {
                continue;
            }
            let a = self.pts[i];
            let d = sub(self.pts[i + 1], a);
            let l = norm(d).max(1e-12);
            let t = [d[0] / l, d[1] / l];
            let along = (p[0] - a[0]) * t[0] + (p[1] - a[1]) * t[1];
            let s = (s0 + along).clamp(s_min.max(lo), s_max.min(hi));
            let q = [a[0] + t[0] * (s - s0), a[1] + t[1] * (s - s0)];
            let dist = norm(sub(p, q));
            if best.is_none_or(|(_, bd)| dist < bd - 1e-12) {
                best = Some((s, dist));
            }
        }
        let s = best.map_or(hint, |b| b.0);
        let t = self.tangent(s);
        let q = self.at(s);
        let r = sub(p, q);
        Projection {
            s,
            lateral: t[0] * r[1] - t[1] * r[0],
            tangent: t,
        }
    }

    /// The largest distance of the line between `s0` and `s1` from the straight chord joining
    /// its points there, m: how far paint laid along a straight line would stray from it.
    pub fn bulge(&self, s0: f64, s1: f64) -> f64 {
        let (s0, s1) = (s0.min(s1), s0.max(s1));
        let (a, b) = (self.at(s0), self.at(s1));
        let d = sub(b, a);
        let l = norm(d);
        let mut worst: f64 = 0.0;
        for (i, p) in self.pts.iter().enumerate() {
            if self.cum[i] > s0 && self.cum[i] < s1 {
                let r = sub(*p, a);
                let off = if l < 1e-9 {
                    norm(r)
                } else {
                    (d[0] * r[1] - d[1] * r[0]).abs() / l
                };
                worst = worst.max(off);
            }
        }
        worst
    }
}

/// Painted arc-length intervals `[from, to]` along a path's `points`, sorted and merged.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Intervals(pub Vec<[f64; 2]>);

impl Intervals {
    /// Adds `[a, b]` (in either order), merging what it touches.
    pub fn add(&mut self, a: f64, b: f64) {
        let (a, b) = (a.min(b), a.max(b));
        if !(a.is_finite() && b.is_finite()) || b - a <= 0.0 {
            return;
        }
        self.0.push([a, b]);
        self.0.sort_by(|x, y| x[0].total_cmp(&y[0]));
        let mut out: Vec<[f64; 2]> = Vec::with_capacity(self.0.len());
        for iv in self.0.drain(..) {
            match out.last_mut() {
                Some(last) if iv[0] <= last[1] + 1e-9 => last[1] = last[1].max(iv[1]),
                _ => out.push(iv),
            }
        }
        self.0 = out;
    }

    /// Total length covered, m.
    pub fn covered(&self) -> f64 {
        self.0.iter().map(|iv| iv[1] - iv[0]).sum()
    }

    /// What is left to paint of `[0, length]`: gaps at least `min_gap` long (shorter ones count
    /// as painted: a pass cannot paint less than a spray burst).
    pub fn gaps(&self, length: f64, min_gap: f64) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        let mut at = 0.0;
        for iv in &self.0 {
            if iv[0] - at >= min_gap {
                out.push([at, iv[0].min(length)]);
            }
            at = at.max(iv[1]);
        }
        if length - at >= min_gap {
            out.push([at, length]);
        }
        out.retain(|g| g[1] - g[0] >= min_gap);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Role};

    fn path() -> Path {
        let mut p = Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.04,
            vec![[1.0, 1.0], [2.0, 1.0], [3.0, 2.0]],
        );
        p.lead_in = Some(vec![[0.7, 1.0], [1.0, 1.0]]);
        p.lead_out = Some(vec![[3.0, 2.0], [3.2, 2.2]]);
        p
    }

    #[test]
    fn arc_length_runs_over_lead_in_points_and_lead_out() {
        let l = Line::of(&path());
        assert!((l.paint_start - 0.3).abs() < 1e-12);
        assert!((l.paint_end - (1.3 + 2f64.sqrt())).abs() < 1e-12);
        assert!((l.len() - (1.3 + 2f64.sqrt() + 0.08f64.sqrt())).abs() < 1e-12);
        assert_eq!(l.at(0.3), [1.0, 1.0]);
        // Before the start the line goes on straight backwards.
        let p = l.at(-0.5);
        assert!((p[0] - 0.2).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn projection_gives_arc_length_and_signed_lateral_error() {
        let l = Line::of(&path());
        let pr = l.project([1.5, 1.02], 0.8, 0.5);
        assert!((pr.s - 0.8).abs() < 1e-9);
        assert!((pr.lateral - 0.02).abs() < 1e-9, "left of travel is positive");
        let pr = l.project([1.5, 0.97], 0.8, 0.5);
        assert!((pr.lateral + 0.03).abs() < 1e-9);
        // Before the line, on its extension.
        let pr = l.project([0.0, 1.01], 0.0, 2.0);
        assert!((pr.s + 0.7).abs() < 1e-9, "{pr:?}");
    }

    #[test]
    fn projection_stays_near_the_hint_on_a_closed_loop() {
        let sq = Line::through(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]);
        // Near the seam: at the start the hint says s ~ 0, at the end s ~ 4.
        assert!(sq.project([0.01, 0.001], 0.0, 0.3).s < 0.1);
        assert!(sq.project([0.001, 0.01], 4.0, 0.3).s > 3.9);
    }

    #[test]
    fn bulge_is_zero_on_a_straight_run_and_measures_a_corner() {
        let l = Line::of(&path());
        assert!(l.bulge(0.1, 1.2) < 1e-12);
        let b = l.bulge(0.5, 2.0);
        assert!(b > 0.05, "{b}");
    }

    #[test]
    fn intervals_merge_and_leave_gaps() {
        let mut iv = Intervals::default();
        iv.add(0.5, 1.0);
        iv.add(0.0, 0.2);
        iv.add(0.9, 1.5);
        assert_eq!(iv.0, vec![[0.0, 0.2], [0.5, 1.5]]);
        assert!((iv.covered() - 1.2).abs() < 1e-12);
        assert_eq!(iv.gaps(2.0, 0.01), vec![[0.2, 0.5], [1.5, 2.0]]);
        // A gap shorter than the minimum counts as painted.
        iv.add(0.205, 0.5);
        assert_eq!(iv.gaps(1.505, 0.01), Vec::<[f64; 2]>::new());
        iv.add(1.0, f64::NAN);
        assert_eq!(iv.0.len(), 2);
    }
}
