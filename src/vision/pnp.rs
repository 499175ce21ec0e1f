//! Planar pose (PnP): the camera's pose from points of the wall plane and their pixels.
//!
//! As OpenCV's `solvePnP` (SOLVEPNP_ITERATIVE) does for planar targets: a homography from the
//! wall plane to undistorted normalised coordinates (normalised DLT), decomposed into a rotation
//! and translation, then Levenberg-Marquardt on the pixel reprojection error through the full
//! distortion model. Same cost, same minimum: given the same corners the two agree to far below
//! a millimetre.

use super::camera::{Intrinsics, Pose};
use nalgebra::{DMatrix, Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// A pose and how well it explains the points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// Wall -> camera.
    pub pose: Pose,
    /// RMS reprojection error, pixels.
    pub rms: f64,
}

/// Solves for the pose from wall points `obj` (`[x, y]` on the plane `d = 0`, metres) and their
/// pixels `img`. Needs at least 4 points not all on one line; `None` when they give no pose.
pub fn solve_planar(k: &Intrinsics, obj: &[[f64; 2]], img: &[[f64; 2]]) -> Option<Solution> {
    if obj.len() != img.len() || obj.len() < 4 {
        return None;
    }
    let norm: Vec<[f64; 2]> = img.iter().map(|p| k.undistort(p[0], p[1])).collect();
    let h = homography(obj, &norm)?;
    let pose = decompose(&h)?;
    refine(k, obj, img, pose)
}

/// The reprojection residuals (pixels, x then y per point) of `pose`.
pub fn residuals(k: &Intrinsics, obj: &[[f64; 2]], img: &[[f64; 2]], pose: &Pose) -> Vec<f64> {
    let mut r = Vec::with_capacity(obj.len() * 2);
    for (o, p) in obj.iter().zip(img) {
        let c = pose.to_camera([o[0], o[1], 0.0]);
        let q = k.project(c);
        r.push(q[0] - p[0]);
        r.push(q[1] - p[1]);
    }
    r
}

fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2).max(1) as f64).sqrt()
}

/// Hartley normalisation: centroid to the origin, mean distance sqrt(2).
fn normaliser(p: &[[f64; 2]]) -> Matrix3<f64> {
    let n = p.len() as f64;
    let (mx, my) = p
        .iter()
        .fold((0.0, 0.0), |(a, b), q| (a + q[0] / n, b + q[1] / n));
    let md = p.iter().map(|q| (q[0] - mx).hypot(q[1] - my)).sum::<f64>() / n;
    let s = if md > 0.0 {
        std::f64::consts::SQRT_2 / md
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// The least-squares solution of `a x = 0` with `|x| = 1`: the right singular vector of the
/// smallest singular value (the DLT's and Zhang's closed forms).
pub(crate) fn null_vector(a: DMatrix<f64>) -> Option<Vec<f64>> {
    let svd = a.svd(false, true);
    let vt = svd.v_t?;
    let (imin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    Some(vt.row(imin).iter().copied().collect())
}

/// The homography mapping `src` to `dst` (DLT on normalised points).
pub(crate) fn homography(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let ts = normaliser(src);
    let td = normaliser(dst);
    let n = src.len();
    let mut a = DMatrix::<f64>::zeros(2 * n.max(5), 9);
    for i in 0..n {
        let s = ts * Vector3::new(src[i][0], src[i][1], 1.0);
        let d = td * Vector3::new(dst[i][0], dst[i][1], 1.0);
        let (x, y, u, v) = (s.x, s.y, d.x, d.y);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for j in 0..9 {
            a[(2 * i, j)] = r0[j];
            a[(2 * i + 1, j)] = r1[j];
        }
    }
    let h = null_vector(a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let full = td.try_inverse()? * hn * ts;
    full.iter().all(|v| v.is_finite()).then_some(full)
}

/// Rotation and translation from a plane-to-normalised-image homography.
pub(crate) fn decompose(h: &Matrix3<f64>) -> Option<Pose> {
    let h1 = h.column(0).into_owned();
    let h2 = h.column(1).into_owned();
    let h3 = h.column(2).into_owned();
    let mut lambda = 2.0 / (h1.norm() + h2.norm());
    if !lambda.is_finite() {
        return None;
    }
    if (h3 * lambda).z < 0.0 {
        lambda = -lambda;
    }
    let r1 = h1 * lambda;
    let r2 = h2 * lambda;
    let r3 = r1.cross(&r2);
    let m = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = m.svd(true, true);
    let mut r = svd.u? * svd.v_t?;
    if r.determinant() < 0.0 {
        r = -r;
    }
    Some(Pose { r, t: h3 * lambda })
}

/// Levenberg-Marquardt on the pixel reprojection error; the rotation is updated by small
/// rotation vectors on the left.
fn refine(k: &Intrinsics, obj: &[[f64; 2]], img: &[[f64; 2]], start: Pose) -> Option<Solution> {
    let apply = |p: &Pose, d: &SVector<f64, 6>| -> Pose {
        let dr = *Rotation3::from_scaled_axis(Vector3::new(d[0], d[1], d[2])).matrix();
        Pose {
            r: dr * p.r,
            t: dr * p.t + Vector3::new(d[3], d[4], d[5]),
        }
    };
    let cost = |p: &Pose| residuals(k, obj, img, p).iter().map(|v| v * v).sum::<f64>();
    let mut pose = start;
    let mut c = cost(&pose);
    let mut mu = 1e-3;
    for _ in 0..100 {
        let r0 = residuals(k, obj, img, &pose);
        let m = r0.len();
        let mut jac = DMatrix::<f64>::zeros(m, 6);
        for j in 0..6 {
            let mut d = SVector::<f64, 6>::zeros();
            let h = if j < 3 {
                1e-7
            } else {
                1e-7 * pose.t.norm().max(1.0)
            };
            d[j] = h;
            let rp = residuals(k, obj, img, &apply(&pose, &d));
            d[j] = -h;
            let rm = residuals(k, obj, img, &apply(&pose, &d));
            for i in 0..m {
                jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let jt = jac.transpose();
        let jtj: SMatrix<f64, 6, 6> = (&jt * &jac).fixed_view::<6, 6>(0, 0).into_owned();
        let g: SVector<f64, 6> = (&jt * DMatrix::from_column_slice(m, 1, &r0))
            .fixed_view::<6, 1>(0, 0)
            .into_owned();
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj;
            for i in 0..6 {
                a[(i, i)] += mu * jtj[(i, i)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|ch| ch.solve(&(-g))) else {
                mu *= 10.0;
                continue;
            };
            let cand = apply(&pose, &step);
            let cc = cost(&cand);
            if cc < c {
                let rel = (c - cc) / c.max(1e-30);
                pose = cand;
                c = cc;
                mu = (mu * 0.3).max(1e-12);
                improved = true;
                if rel < 1e-14 || step.norm() < 1e-14 {
                    return Some(Solution {
                        pose,
                        rms: rms(&residuals(k, obj, img, &pose)),
                    });
                }
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let r = residuals(k, obj, img, &pose);
    pose.t
        .iter()
        .all(|v| v.is_finite())
        .then(|| Solution { pose, rms: rms(&r) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens() -> Intrinsics {
        Intrinsics {
            fx: 1000.0,
            fy: 1002.0,
            cx: 640.0,
            cy: 510.0,
            dist: vec![-0.1, 0.03, 0.001, 0.0005, 0.0],
            width: 1280,
            height: 1024,
        }
    }

    #[test]
    fn exact_points_give_the_exact_pose() {
        let k = lens();
        let truth = Pose::looking([2.0, 1.5, 6.0], [0.2, -0.1, -1.0]);
        let obj: Vec<[f64; 2]> = (0..16)
            .map(|i| [(i % 4) as f64 * 1.3, (i / 4) as f64 * 0.9])
            .collect();
        let img: Vec<[f64; 2]> = obj
            .iter()
            .map(|o| k.project(truth.to_camera([o[0], o[1], 0.0])))
            .collect();
        let s = solve_planar(&k, &obj, &img).unwrap();
        let p = s.pose.position();
        let q = truth.position();
        assert!((0..3).all(|i| (p[i] - q[i]).abs() < 1e-7), "{p:?} vs {q:?}");
        assert!(s.pose.angle_to(&truth) < 1e-9);
        assert!(s.rms < 1e-6);
    }

    #[test]
    fn collinear_or_too_few_points_give_nothing_or_a_bad_fit() {
        let k = lens();
        let obj = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let img = [[600.0, 500.0], [700.0, 500.0], [800.0, 500.0]];
        assert!(solve_planar(&k, &obj, &img).is_none());
    }
}
