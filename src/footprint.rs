//! What one instant of spray paints on the wall: the cap's footprint, shared by everything that
//! draws paint (the simulator's wall, [`crate::render::raster`], `score`, `preview`).
//!
//! The seed drone carries one of two caps ([`Caps::SEED`]):
//! - **thin**: a round cone. At slant distance `s` from the nozzle it paints a disc of diameter
//!   `min_width + 2 s tan(angle / 2)` (0.5 cm + 26°: 4 cm at the 7.5 cm standoff). Moving, it
//!   paints a line with round ends.
//! - **wide**: the Montana Flat Jet Wide, a *flat vertical fan*. Its footprint is a bar: as long as
//!   the fan is wide at the standoff (`min_width + 2 s tan(fan / 2)`, 1 cm + 62°: 10 cm at 7.5 cm)
//!   and a few millimetres thick (`min_thickness + 2 s tan(spread / 2)`, 2 mm + 3°: 6 mm). Moved
//!   sideways it paints a band as tall as the fan with straight (butt) ends; moved up or down, a
//!   thin line. An angled hatch at `a` from horizontal paints a band `width cos(a)` across its
//!   motion.
//!
//! A plan path gives its footprint by its `cap` and `width` ([`Footprint::of_path`]): the wide
//! cap's thickness is the fan's at the standoff that paints that width, and its bar stands
//! vertical (the fan is vertical in the drone's body, and the drone faces the wall level). The
//! simulator computes the footprint of the true nozzle pose instead (tilt turns the bar).
//!
//! [`sweep`] gives the area a footprint paints along a polyline as polygons (for a disc: `None`,
//! draw a round-capped stroke), the one description every renderer fills.

use crate::doc::{Cap, Path, Point};

/// A round spray cone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cone {
    /// Full cone angle, rad.
    pub angle: f64,
    /// Diameter at the nozzle, m.
    pub min_width: f64,
}

/// A flat fan: wide in one plane, thin across it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fan {
    /// Full fan angle in its plane, rad.
    pub angle: f64,
    /// Full spread across the fan's plane, rad.
    pub spread: f64,
    /// Length of the slot at the nozzle, m.
    pub min_width: f64,
    /// Thickness at the nozzle, m.
    pub min_thickness: f64,
}

/// The two caps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Caps {
    /// The thin cap.
    pub thin: Cone,
    /// The wide cap.
    pub wide: Fan,
}

/// The nozzle-to-wall distance the seed's plans are made for, m (the middle of 5-10 cm).
pub const STANDOFF: f64 = 0.075;
/// The closest the nozzle may come, m.
pub const STANDOFF_MIN: f64 = 0.05;
/// The farthest it may be while painting, m.
pub const STANDOFF_MAX: f64 = 0.10;

impl Caps {
    /// The seed's caps (docs/rig.md).
    pub const SEED: Caps = Caps {
        thin: Cone {
            angle: 26.0 * std::f64::consts::PI / 180.0,
            min_width: 0.005,
        },
        wide: Fan {
            angle: 62.0 * std::f64::consts::PI / 180.0,
            spread: 3.0 * std::f64::consts::PI / 180.0,
            min_width: 0.01,
            min_thickness: 0.002,
        },
    };

    /// The width (m) `cap` paints from slant distance `s`: the disc's diameter, or the fan's
    /// length.
    pub fn width(&self, cap: Cap, s: f64) -> f64 {
        let s = s.max(0.0);
        match cap {
            Cap::Thin => self.thin.min_width + 2.0 * s * (self.thin.angle / 2.0).tan(),
            Cap::Wide => self.wide.min_width + 2.0 * s * (self.wide.angle / 2.0).tan(),
        }
    }

    /// The fan's thickness (m) from slant distance `s`.
    pub fn thickness(&self, s: f64) -> f64 {
        self.wide.min_thickness + 2.0 * s.max(0.0) * (self.wide.spread / 2.0).tan()
    }

    /// The slant distance (m) at which `cap` paints `width` (0 when it is narrower than the
    /// nozzle paints at all).
    pub fn standoff_for(&self, cap: Cap, width: f64) -> f64 {
        let (w0, half) = match cap {
            Cap::Thin => (self.thin.min_width, self.thin.angle / 2.0),
            Cap::Wide => (self.wide.min_width, self.wide.angle / 2.0),
        };
        ((width - w0) / (2.0 * half.tan())).max(0.0)
    }

    /// The footprint of `cap` from slant distance `s`, the fan standing at `angle` (rad from the
    /// wall's vertical, counter-clockwise).
    pub fn footprint(&self, cap: Cap, s: f64, angle: f64) -> Footprint {
        match cap {
            Cap::Thin => Footprint::Disc {
                diameter: self.width(cap, s),
            },
            Cap::Wide => Footprint::Bar {
                width: self.width(cap, s),
                thickness: self.thickness(s),
                angle,
            },
        }
    }
}

/// What the spray paints at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Footprint {
    /// A disc (the thin cap's cone).
    Disc {
        /// Diameter, m.
        diameter: f64,
    },
    /// A bar (the wide cap's flat fan).
    Bar {
        /// Length, m.
        width: f64,
        /// Thickness, m.
        thickness: f64,
        /// Direction of the length, rad counter-clockwise from the wall's vertical.
        angle: f64,
    },
}

impl Footprint {
    /// The footprint a plan path is painted with by the seed's caps: a disc of its width (thin),
    /// or a vertical bar of its width, as thick as the fan at the standoff giving that width.
    pub fn of_path(path: &Path) -> Footprint {
        Self::of(path.cap, path.width)
    }

    /// The seed's footprint of `cap` painting `width`.
    pub fn of(cap: Cap, width: f64) -> Footprint {
        match cap {
            Cap::Thin => Footprint::Disc { diameter: width },
            Cap::Wide => {
                let c = Caps::SEED;
                Footprint::Bar {
                    width,
                    thickness: c.thickness(c.standoff_for(Cap::Wide, width)),
                    angle: 0.0,
                }
            }
        }
    }

    /// The extent from the centre in any direction, m (half the longest dimension).
    pub fn reach(&self) -> f64 {
        match *self {
            Footprint::Disc { diameter } => diameter / 2.0,
            Footprint::Bar { width, thickness, .. } => 0.5 * width.hypot(thickness),
        }
    }

    /// The footprint's corners at `p` (a bar), or `None` (a disc).
    pub fn corners(&self, p: Point) -> Option<[Point; 4]> {
        match *self {
            Footprint::Disc { .. } => None,
            Footprint::Bar {
                width,
                thickness,
                angle,
            } => {
                let (s, c) = angle.sin_cos();
                // Along the length: the vertical turned counter-clockwise by `angle`.
                let u = [-s * width / 2.0, c * width / 2.0];
                let v = [c * thickness / 2.0, s * thickness / 2.0];
                Some([
                    [p[0] - u[0] - v[0], p[1] - u[1] - v[1]],
                    [p[0] - u[0] + v[0], p[1] - u[1] + v[1]],
                    [p[0] + u[0] + v[0], p[1] + u[1] + v[1]],
                    [p[0] + u[0] - v[0], p[1] + u[1] - v[1]],
                ])
            }
        }
    }

    /// The width this footprint paints across a motion at `heading` (rad from the wall's `+x`):
    /// a disc its diameter; a bar its length times `|cos|` of the angle between them, plus its
    /// thickness times `|sin|` (a vertical fan moved horizontally paints its full length).
    pub fn band(&self, heading: f64) -> f64 {
        match *self {
            Footprint::Disc { diameter } => diameter,
            Footprint::Bar {
                width,
                thickness,
                angle,
            } => {
                // The bar's length direction is heading pi/2 + angle; the band is its extent
                // across the motion.
                let rel = heading - (std::f64::consts::FRAC_PI_2 + angle);
                width * rel.sin().abs() + thickness * rel.cos().abs()
            }
        }
    }
}

/// The area a footprint paints along `points` as convex polygons (one per segment, the convex
/// hull of the bar at its two ends; a single point gives the bar itself), or `None` for a disc,
/// which renderers draw as a stroke with round caps and joins.
pub fn sweep(points: &[Point], fp: &Footprint) -> Option<Vec<Vec<Point>>> {
    let first = *points.first()?;
    fp.corners(first)?;
    let mut out = Vec::with_capacity(points.len());
    if points.len() == 1 || points.windows(2).all(|w| w[0] == w[1]) {
        out.push(fp.corners(first)?.to_vec());
        return Some(out);
    }
    for w in points.windows(2) {
        let (a, b) = (fp.corners(w[0])?, fp.corners(w[1])?);
        let mut pts: Vec<Point> = a.iter().chain(b.iter()).copied().collect();
        out.push(convex_hull(&mut pts));
    }
    Some(out)
}

/// Per-segment footprints (the paint log's samples each have their own): the hull of the two
/// samples' bars, one polygon a segment.
pub fn sweep_between(a: Point, fa: &Footprint, b: Point, fb: &Footprint) -> Option<Vec<Point>> {
    let (ca, cb) = (fa.corners(a)?, fb.corners(b)?);
    let mut pts: Vec<Point> = ca.iter().chain(cb.iter()).copied().collect();
    Some(convex_hull(&mut pts))
}

/// The convex hull of `pts`, counter-clockwise (Andrew's monotone chain); collinear points are
/// left out, so a segment's hull is its two ends.
pub(crate) fn convex_hull(pts: &mut [Point]) -> Vec<Point> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: Point, a: Point, b: Point| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<Point> = Vec::with_capacity(pts.len() + 1);
    for &p in pts.iter() {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(poly: &[Point]) -> f64 {
        let n = poly.len();
        (0..n)
            .map(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn the_seed_caps_paint_their_widths_at_the_standoff_and_invert() {
        let c = Caps::SEED;
        assert!(
            (c.width(Cap::Thin, STANDOFF) - 0.04).abs() < 0.001,
            "{}",
            c.width(Cap::Thin, STANDOFF)
        );
        assert!(
            (c.width(Cap::Wide, STANDOFF) - 0.10).abs() < 0.001,
            "{}",
            c.width(Cap::Wide, STANDOFF)
        );
        assert!((c.thickness(STANDOFF) - 0.006).abs() < 0.0005);
        for cap in [Cap::Thin, Cap::Wide] {
            for s in [0.05, 0.075, 0.1] {
                assert!((c.standoff_for(cap, c.width(cap, s)) - s).abs() < 1e-12);
            }
        }
        assert_eq!(c.standoff_for(Cap::Thin, 0.001), 0.0);
    }

    #[test]
    fn a_vertical_fan_moved_sideways_paints_its_length_with_butt_ends() {
        let fp = Footprint::of(Cap::Wide, 0.1);
        let Footprint::Bar { thickness, .. } = fp else {
            panic!()
        };
        let polys = sweep(&[[0.0, 0.0], [1.0, 0.0]], &fp).unwrap();
        assert_eq!(polys.len(), 1);
        let a = area(&polys[0]);
        assert!((a - 0.1 * (1.0 + thickness)).abs() < 1e-12, "{a}");
        let xs: Vec<f64> = polys[0].iter().map(|p| p[0]).collect();
        let min = xs.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            (min + thickness / 2.0).abs() < 1e-12,
            "straight end half a thickness out"
        );
        // Moved up, the same fan paints a line as thin as the fan.
        let up = sweep(&[[0.0, 0.0], [0.0, 1.0]], &fp).unwrap();
        assert!((area(&up[0]) - thickness * 1.1).abs() < 1e-12);
        // The band across a motion: full length sideways, w cos(a) at a hatch angle a.
        assert!((fp.band(0.0) - 0.1).abs() < 1e-12);
        let a30 = 30f64.to_radians();
        assert!((fp.band(a30) - (0.1 * a30.cos() + thickness * a30.sin())).abs() < 1e-12);
        assert!((fp.band(std::f64::consts::FRAC_PI_2) - thickness).abs() < 1e-12);
        assert_eq!(Footprint::of(Cap::Thin, 0.04).band(1.0), 0.04);
    }

    #[test]
    fn a_tilted_fan_turns_its_bar() {
        let fp = Caps::SEED.footprint(Cap::Wide, STANDOFF, std::f64::consts::FRAC_PI_2);
        let c = fp.corners([0.0, 0.0]).unwrap();
        let xs = c.iter().map(|p| p[0].abs()).fold(0.0, f64::max);
        let ys = c.iter().map(|p| p[1].abs()).fold(0.0, f64::max);
        assert!(xs > 0.04 && ys < 0.004, "lying down: {c:?}");
        assert!(sweep(&[[0.0, 0.0]], &Footprint::Disc { diameter: 0.04 }).is_none());
        assert_eq!(sweep(&[[0.0, 0.0]], &fp).unwrap().len(), 1);
    }
}
