//! The wall from one LiDAR revolution: RANSAC for the line, then a least-squares refit.
//!
//! Only samples in the forward sector (|angle| <= [`FitParams::sector`], 80 degrees: close to
//! the wall a wide sector gives the line a long baseline, which is what makes the yaw good to
//! a few hundredths of a degree) and range gate are used. RANSAC draws pairs of points at least
//! 10 cm apart and keeps the line with the most points within [`FitParams::inlier`]; the inliers are refitted by total least squares, the
//! inliers re-selected around the refit and refitted once more. Brick joints, window recesses,
//! a person on the lift and stray returns are all points off that line, so they do not pull it.
//!
//! The result is the distance from the LiDAR's centre to the line and the drone's yaw relative
//! to facing the wall, in [`crate::mav::frame::WallFrame::yaw_from_facing`]'s convention
//! (positive: the nose turned clockwise seen from above, towards the wall's `+x`). The X4 turns
//! clockwise seen from above with 0 ahead, so a sample at angle `a` is at `(r cos a, r sin a)`
//! in the body's (forward, right) plane.

use super::protocol::Sample;

/// Fit parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct FitParams {
    /// Half-angle of the forward sector, radians.
    pub sector: f64,
    /// Nearest range used, metres.
    pub min_range: f64,
    /// Farthest range used, metres.
    pub max_range: f64,
    /// Largest distance from the line of an inlier, metres.
    pub inlier: f64,
    /// Most RANSAC draws.
    pub iterations: usize,
    /// Fewest inliers for a fit.
    pub min_inliers: usize,
}

impl Default for FitParams {
    fn default() -> Self {
        FitParams {
            sector: 80f64.to_radians(),
            min_range: 0.05,
            max_range: 4.0,
            inlier: 0.006,
            iterations: 60,
            min_inliers: 12,
        }
    }
}

/// The wall as one revolution saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallFit {
    /// Distance from the LiDAR's centre to the wall, metres.
    pub distance: f64,
    /// Yaw relative to facing the wall, radians (positive: nose towards `+x`).
    pub yaw: f64,
    /// RMS distance of the inliers from the line, metres (the fit's quality: small is good).
    pub residual: f64,
    /// Points on the line.
    pub inliers: usize,
    /// Points in the sector.
    pub points: usize,
}

/// A fit of a tilted LiDAR, levelled: the perpendicular distance from the LiDAR's centre to the
/// wall and the yaw from facing it, from the fit's `distance` and `yaw` in the scan plane and
/// the body's `roll` and `pitch` (radians, the autopilot's ATTITUDE).
///
/// The scan plane is the body's horizontal plane. With the body's forward and right axes
/// having wall-normal components `F_d = -cos(p) cos(h)` and `R_d = cos(r) sin(h) - sin(p)
/// sin(r) cos(h)` (yaw `h` from facing the wall), the plane cuts the wall in a line at
/// `d / hypot(F_d, R_d)` from the LiDAR, at the in-plane angle `atan2(R_d, -F_d)`: 5 degrees of
/// pitch read 0.4% too far, 1.9 mm at 0.5 m. Solved for `h` and `d` here.
pub fn level(distance: f64, yaw: f64, roll: f64, pitch: f64) -> (f64, f64) {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sm, cm) = yaw.sin_cos();
    let h = (cp * sm + sp * sr * cm).atan2(cr * cm);
    let (sh, ch) = h.sin_cos();
    let f_d = -cp * ch;
    let r_d = cr * sh - sp * sr * ch;
    (distance * f_d.hypot(r_d), h)
}

/// Reusable fitter: its point buffer survives between scans.
#[derive(Debug, Clone, Default)]
pub struct Fitter {
    pts: Vec<[f64; 2]>,
    mask: Vec<bool>,
}

/// Fits the wall to one revolution (convenience for [`Fitter::fit`]).
pub fn fit_wall(samples: &[Sample], p: &FitParams) -> Option<WallFit> {
    Fitter::default().fit(samples, p)
}

/// A line `n . q = c` with `|n| = 1` and `c >= 0`.
type Line = ([f64; 2], f64);

fn tls(pts: &[[f64; 2]], mask: &[bool]) -> Option<Line> {
    let (mut n, mut mx, mut my) = (0.0, 0.0, 0.0);
    for (p, _) in pts.iter().zip(mask).filter(|(_, m)| **m) {
        n += 1.0;
        mx += p[0];
        my += p[1];
    }
    if n < 2.0 {
        return None;
    }
    mx /= n;
    my /= n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (p, _) in pts.iter().zip(mask).filter(|(_, m)| **m) {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut nrm = [-theta.sin(), theta.cos()];
    let mut c = nrm[0] * mx + nrm[1] * my;
    if c < 0.0 {
        nrm = [-nrm[0], -nrm[1]];
        c = -c;
    }
    Some((nrm, c))
}

impl Fitter {
    /// Fits the wall, or `None` when too few points lie on any line.
    pub fn fit(&mut self, samples: &[Sample], p: &FitParams) -> Option<WallFit> {
        self.pts.clear();
        let sector = p.sector.to_degrees();
        for s in samples {
            if !(s.range >= p.min_range && s.range <= p.max_range) {
                continue;
            }
            let a = if s.angle > 180.0 { s.angle - 360.0 } else { s.angle };
            if a.abs() > sector {
                continue;
            }
            let (sn, cs) = a.to_radians().sin_cos();
            self.pts.push([s.range * cs, s.range * sn]);
        }
        let n = self.pts.len();
        if n < p.min_inliers.max(2) {
            return None;
        }
        // Deterministic draws (xorshift), so a scan always gives the same fit.
        let mut state = 0x9E37_79B9_7F4A_7C15u64 ^ n as u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut best: Option<(usize, Line)> = None;
        let mut iterations = p.iterations;
        let mut it = 0;
        while it < iterations {
            it += 1;
            let i = (next() % n as u64) as usize;
            let j = (next() % n as u64) as usize;
            let (a, b) = (self.pts[i], self.pts[j]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            if len < 0.1 {
                continue;
            }
            let mut nrm = [-dy / len, dx / len];
            let mut c = nrm[0] * a[0] + nrm[1] * a[1];
            if c < 0.0 {
                nrm = [-nrm[0], -nrm[1]];
                c = -c;
            }
            let count = self
                .pts
                .iter()
                .filter(|q| (nrm[0] * q[0] + nrm[1] * q[1] - c).abs() < p.inlier)
                .count();
            // More inliers wins; at a tie the nearer line (the wall face, not a recess).
            if best.is_none_or(|(bc, (_, bd))| count > bc || (count == bc && c < bd)) {
                best = Some((count, (nrm, c)));
                // Enough draws to hit two inliers with 99.9% probability at this inlier ratio.
                let w = count as f64 / n as f64;
                let need = ((1.0 - 0.999f64).ln() / (1.0 - w * w).max(1e-9).ln()).ceil();
                if need.is_finite() {
                    iterations = iterations.min((need as usize).max(8));
                }
            }
        }
        let (_, mut line) = best?;
        for _ in 0..2 {
            self.mask.clear();
            let (nrm, c) = line;
            self.mask.extend(
                self.pts
                    .iter()
                    .map(|q| (nrm[0] * q[0] + nrm[1] * q[1] - c).abs() < p.inlier),
            );
            line = tls(&self.pts, &self.mask)?;
        }
        let (nrm, c) = line;
        let (mut ss, mut k) = (0.0, 0usize);
        for q in &self.pts {
            let e = nrm[0] * q[0] + nrm[1] * q[1] - c;
            if e.abs() < p.inlier {
                ss += e * e;
                k += 1;
            }
        }
        if k < p.min_inliers {
            return None;
        }
        Some(WallFit {
            distance: c,
            yaw: -nrm[1].atan2(nrm[0]),
            residual: (ss / k as f64).sqrt(),
            inliers: k,
            points: n,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of a straight wall at distance `d` with the drone yawed by `yaw`.
    fn wall(d: f64, yaw: f64) -> Vec<Sample> {
        (0..720)
            .filter_map(|i| {
                let a = (i as f64 * 0.5).to_radians();
                let c = (a + yaw).cos();
                (c > 0.05).then(|| Sample {
                    angle: (i as f64 * 0.5),
                    range: d / c,
                })
            })
            .collect()
    }

    #[test]
    fn a_clean_wall_gives_its_distance_and_yaw() {
        for (d, yaw) in [(0.5, 0.0), (0.4, 0.1), (1.2, -0.2)] {
            let f = fit_wall(&wall(d, yaw), &FitParams::default()).unwrap();
            assert!((f.distance - d).abs() < 1e-9, "{f:?}");
            assert!((f.yaw - yaw).abs() < 1e-9, "yaw {} vs {yaw}", f.yaw);
            assert!(f.residual < 1e-9);
        }
    }

    #[test]
    fn outliers_off_the_line_do_not_pull_it() {
        let mut s = wall(0.5, 0.05);
        // A person 0.3 m in front of the wall over part of the sector, and junk returns.
        for (i, x) in s.iter_mut().enumerate() {
            let a = if x.angle > 180.0 { x.angle - 360.0 } else { x.angle };
            if (10.0..25.0).contains(&a) {
                x.range *= 0.4;
            } else if i % 17 == 0 {
                x.range *= 0.6;
            }
        }
        let f = fit_wall(&s, &FitParams::default()).unwrap();
        assert!(
            (f.distance - 0.5).abs() < 1e-9 && (f.yaw - 0.05).abs() < 1e-9,
            "{f:?}"
        );
        assert!(f.inliers < f.points);
    }

    #[test]
    fn a_tilted_scan_reads_too_far_and_levelling_gives_the_wall_back() {
        use crate::lidar::render::{BrickWall, LidarPose};
        let wall = BrickWall {
            clutter: 0.0,
            ..BrickWall::default()
        };
        let mut noise = crate::sim::rng::Noise::new(4);
        for (roll, pitch, yaw) in [
            (6.0f64, -5.0f64, 3.0f64),
            (-8.0, 4.0, -6.0),
            (0.0, 9.0, 0.0),
            (10.0, 0.0, 5.0),
        ] {
            let pose = LidarPose {
                roll: roll.to_radians(),
                pitch: pitch.to_radians(),
                ..LidarPose::level(1.0, 1.03, 0.5, yaw.to_radians())
            };
            let mut dist = Vec::new();
            let mut yaws = Vec::new();
            for _ in 0..8 {
                let f = fit_wall(&wall.samples(&pose, &mut noise), &FitParams::default()).unwrap();
                let (d, h) = level(f.distance, f.yaw, pose.roll, pose.pitch);
                dist.push((f.distance, d));
                yaws.push(h);
            }
            let n = dist.len() as f64;
            let raw = dist.iter().map(|p| p.0).sum::<f64>() / n;
            let lev = dist.iter().map(|p| p.1).sum::<f64>() / n;
            let h = yaws.iter().sum::<f64>() / n;
            let truth = wall.truth_distance(&pose);
            // The tilted plane meets the wall further away than the wall is: by 1.2 mm or more
            // with 4 degrees of pitch at 0.5 m; roll alone with a small yaw tilts the line of
            // the cut, hardly its distance (0.25 mm at 10 degrees and 5 of yaw).
            if pitch != 0.0 {
                assert!(raw - truth > 0.001, "{roll} {pitch}: raw {raw} vs {truth}");
            }
            // Levelled: within 1 mm, and at most half of what the tilt made of it (a residual of
            // 0.6 mm is left at -8 / 4 degrees of roll / pitch, not explained yet).
            assert!(
                (lev - truth).abs() < 0.001 && (lev - truth).abs() < 0.5 * (raw - truth).abs().max(0.001),
                "{roll} {pitch}: levelled {lev} vs {truth}"
            );
            assert!(
                (h - yaw.to_radians()).abs() < 0.05f64.to_radians(),
                "{roll} {pitch}: yaw {} vs {yaw}",
                h.to_degrees()
            );
        }
        // Level: nothing changes.
        let (d, h) = level(0.5, 0.1, 0.0, 0.0);
        assert!((d - 0.5).abs() < 1e-12 && (h - 0.1).abs() < 1e-12, "{d} {h}");
    }

    #[test]
    fn nothing_ahead_gives_no_fit() {
        assert!(fit_wall(&[], &FitParams::default()).is_none());
        let behind: Vec<Sample> = (0..100)
            .map(|i| Sample {
                angle: 150.0 + i as f64 * 0.5,
                range: 1.0,
            })
            .collect();
        assert!(fit_wall(&behind, &FitParams::default()).is_none());
    }
}
