//! The camera model: OpenCV's pinhole with radial and tangential distortion, and the camera's
//! pose in the wall frame.
//!
//! Frames: the camera frame is OpenCV's (`x` right, `y` down, `z` forward along the optical
//! axis); the wall frame is the path document's (`x` right along the wall, `y` up, `d` out of the
//! wall). A [`Pose`] maps wall to camera, `p_cam = R p_wall + t`, as OpenCV's `rvec`/`tvec` do.
//! A camera facing the wall squarely has `R = diag(1, -1, -1)`.
//!
//! Intrinsics JSON (`calibrate --intrinsics`): `fx`, `fy`, `cx`, `cy` (pixels), `dist` (OpenCV's
//! `k1 k2 p1 p2 k3`, 0 to 5 values, missing ones 0), `width`, `height` (pixels).

use crate::error::{Error, Result};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Camera intrinsics as OpenCV has them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Distortion `k1 k2 p1 p2 k3` (OpenCV's order); fewer values mean the rest are 0.
    #[serde(default)]
    pub dist: Vec<f64>,
    /// Image width the intrinsics belong to, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl Intrinsics {
    /// A small camera: 640 x 512 pixels, 520 px focal length, mild barrel distortion. Quick to
    /// render and track in a debug build, so the tests' simulated ground camera.
    pub fn small() -> Intrinsics {
        Intrinsics {
            fx: 520.0,
            fy: 520.0,
            cx: 319.5,
            cy: 255.5,
            dist: vec![-0.05, 0.01, 0.0, 0.0, 0.0],
            width: 640,
            height: 512,
        }
    }

    /// Parses intrinsics JSON and checks it; errors name the field.
    pub fn from_json(text: &str) -> Result<Intrinsics> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let k: Intrinsics = serde_path_to_error::deserialize(de)
            .map_err(|e| Error::invalid(e.path().to_string(), e.inner()))?;
        k.check()?;
        Ok(k)
    }

    /// Refuses non-finite or non-positive focal lengths, more than five distortion values, an
    /// empty image and a principal point outside it.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a focal length > 0 pixels, not {v}"),
                ));
            }
        }
        if self.width == 0 || self.height == 0 {
            return Err(Error::invalid("width", "width and height must be > 0 pixels"));
        }
        for (name, v, max) in [("cx", self.cx, self.width), ("cy", self.cy, self.height)] {
            if !(v.is_finite() && (0.0..=f64::from(max)).contains(&v)) {
                return Err(Error::invalid(
                    name,
                    format!("{v} is outside the image (0-{max} pixels)"),
                ));
            }
        }
        if self.dist.len() > 5 {
            return Err(Error::invalid(
                "dist",
                format!("{} values; expected at most 5 (k1 k2 p1 p2 k3)", self.dist.len()),
            ));
        }
        if let Some(i) = self.dist.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!("dist[{i}]"), "must be finite"));
        }
        Ok(())
    }

    /// Refuses an image whose size is not the one the intrinsics were made for.
    pub fn check_size(&self, width: usize, height: usize) -> Result<()> {
        if width != self.width as usize || height != self.height as usize {
            return Err(Error::invalid(
                "",
                format!(
                    "the image is {width}x{height} pixels but the intrinsics are for {}x{}",
                    self.width, self.height
                ),
            ));
        }
        Ok(())
    }

    fn coeffs(&self) -> [f64; 5] {
        let mut c = [0.0; 5];
        for (d, s) in c.iter_mut().zip(&self.dist) {
            *d = *s;
        }
        c
    }

    /// Distorts normalised image coordinates (`x/z`, `y/z`).
    pub fn distort(&self, x: f64, y: f64) -> [f64; 2] {
        let [k1, k2, p1, p2, k3] = self.coeffs();
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        [
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        ]
    }

    /// The pixel of normalised coordinates.
    pub fn to_pixel(&self, x: f64, y: f64) -> [f64; 2] {
        let [u, v] = self.distort(x, y);
        [self.fx * u + self.cx, self.fy * v + self.cy]
    }

    /// The pixel where a camera-frame point projects.
    pub fn project(&self, p: [f64; 3]) -> [f64; 2] {
        self.to_pixel(p[0] / p[2], p[1] / p[2])
    }

    /// Normalised undistorted coordinates of a pixel (inverse of [`Intrinsics::to_pixel`]), by
    /// Newton iteration on the distortion; converges to 1e-12 within the image for the lens
    /// distortions cameras have.
    pub fn undistort(&self, u: f64, v: f64) -> [f64; 2] {
        let xd = (u - self.cx) / self.fx;
        let yd = (v - self.cy) / self.fy;
        if self.dist.iter().all(|&c| c == 0.0) {
            return [xd, yd];
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let [fx, fy] = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs() < 1e-14 && ey.abs() < 1e-14 {
                break;
            }
            // Numeric Jacobian of the distortion.
            let h = 1e-7;
            let [ax, ay] = self.distort(x + h, y);
            let [bx, by] = self.distort(x, y + h);
            let (j11, j21) = ((ax - fx) / h, (ay - fy) / h);
            let (j12, j22) = ((bx - fx) / h, (by - fy) / h);
            let det = j11 * j22 - j12 * j21;
            if det.abs() < 1e-12 {
                break;
            }
            x -= (j22 * ex - j12 * ey) / det;
            y -= (-j21 * ex + j11 * ey) / det;
        }
        [x, y]
    }
}

/// A rigid transform from the wall frame to the camera frame: `p_cam = r p_wall + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation wall -> camera.
    pub r: Matrix3<f64>,
    /// Translation, metres (the wall origin in camera coordinates).
    pub t: Vector3<f64>,
}

impl Pose {
    /// A camera at `position` (wall frame, metres) looking along the wall-frame direction
    /// `forward`, with its image `x` axis as close to the wall's `x` as the view allows.
    pub fn looking(position: [f64; 3], forward: [f64; 3]) -> Pose {
        let z = Vector3::from(forward).normalize();
        let up = Vector3::new(0.0, 1.0, 0.0);
        // Camera y is down in the image: minus the wall's up, made perpendicular to z.
        let y = (-(up - z * z.dot(&up))).normalize();
        let x = y.cross(&z);
        // Rows of R are the camera axes in wall coordinates.
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        let c = Vector3::from(position);
        Pose { r, t: -(r * c) }
    }

    /// Wall point to camera frame.
    pub fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        let v = self.r * Vector3::from(p) + self.t;
        [v.x, v.y, v.z]
    }

    /// The camera's centre in the wall frame.
    pub fn position(&self) -> [f64; 3] {
        let c = -(self.r.transpose() * self.t);
        [c.x, c.y, c.z]
    }

    /// A camera-frame direction in the wall frame.
    pub fn dir_to_wall(&self, v: [f64; 3]) -> [f64; 3] {
        let w = self.r.transpose() * Vector3::from(v);
        [w.x, w.y, w.z]
    }

    /// OpenCV's rotation vector (axis times angle) of `r`.
    pub fn rvec(&self) -> [f64; 3] {
        // Through the quaternion: well-conditioned near half a turn, where a camera facing the
        // wall squarely is.
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.r));
        let v = q.scaled_axis();
        [v.x, v.y, v.z]
    }

    /// A pose from OpenCV's `rvec` and `tvec`.
    pub fn from_rvec(rvec: [f64; 3], tvec: [f64; 3]) -> Pose {
        Pose {
            r: *Rotation3::from_scaled_axis(Vector3::from(rvec)).matrix(),
            t: Vector3::from(tvec),
        }
    }

    /// The angle between two poses' rotations, radians.
    pub fn angle_to(&self, other: &Pose) -> f64 {
        let d = self.r.transpose() * other.r;
        (((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0)).acos()
    }
}

/// A calibrated camera: intrinsics and pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Intrinsics.
    pub k: Intrinsics,
    /// Pose wall -> camera.
    pub pose: Pose,
}

impl Camera {
    /// The pixel where a wall-frame point appears, or `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let c = self.pose.to_camera(p);
        (c[2] > 1e-9).then(|| self.k.project(c))
    }

    /// The ray through a pixel: the camera centre and a unit direction, wall frame.
    pub fn ray(&self, u: f64, v: f64) -> ([f64; 3], [f64; 3]) {
        let [x, y] = self.k.undistort(u, v);
        let n = (x * x + y * y + 1.0).sqrt();
        (
            self.pose.position(),
            self.pose.dir_to_wall([x / n, y / n, 1.0 / n]),
        )
    }

    /// Where the ray through a pixel meets the plane `d = standoff` (wall frame), or `None`
    /// when it runs parallel to the plane or meets it behind the camera.
    pub fn pixel_to_plane(&self, u: f64, v: f64, standoff: f64) -> Option<[f64; 3]> {
        let (c, r) = self.ray(u, v);
        if r[2].abs() < 1e-12 {
            return None;
        }
        let s = (standoff - c[2]) / r[2];
        (s > 0.0).then(|| [c[0] + s * r[0], c[1] + s * r[1], standoff])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn lens() -> Intrinsics {
        Intrinsics {
            fx: 1100.0,
            fy: 1100.0,
            cx: 640.0,
            cy: 512.0,
            dist: vec![-0.12, 0.05, 0.001, -0.0005, 0.0],
            width: 1280,
            height: 1024,
        }
    }

    #[test]
    fn undistort_inverts_distortion_across_the_image() {
        let k = lens();
        for (u, v) in [(0.0, 0.0), (1279.0, 1023.0), (640.0, 512.0), (100.0, 900.0)] {
            let [x, y] = k.undistort(u, v);
            let [u2, v2] = k.to_pixel(x, y);
            assert!(
                (u - u2).abs() < 1e-8 && (v - v2).abs() < 1e-8,
                "{u},{v} -> {u2},{v2}"
            );
        }
    }

    #[test]
    fn a_ray_meets_the_standoff_plane_where_the_point_is() {
        let cam = Camera {
            k: lens(),
            pose: Pose::looking([3.0, 1.0, 8.0], [0.1, 0.2, -1.0]),
        };
        let p = [4.2, 3.1, 0.4];
        let [u, v] = cam.project(p).unwrap();
        let q = cam.pixel_to_plane(u, v, 0.4).unwrap();
        for i in 0..3 {
            assert!((p[i] - q[i]).abs() < 1e-9, "{p:?} vs {q:?}");
        }
        // The same pixel on the wall plane is a third of a metre away in this geometry.
        let w = cam.pixel_to_plane(u, v, 0.0).unwrap();
        assert!(((w[0] - p[0]).hypot(w[1] - p[1])) > 0.1);
    }

    #[test]
    fn a_square_camera_has_the_documented_rotation() {
        let p = Pose::looking([0.0, 0.0, 5.0], [0.0, 0.0, -1.0]);
        let want = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        assert!((p.r - want).norm() < 1e-12);
        let q = Pose::from_rvec(p.rvec(), [p.t.x, p.t.y, p.t.z]);
        assert!(p.angle_to(&q) < 1e-9);
        assert!((Vector3::from(q.position()) - Vector3::new(0.0, 0.0, 5.0)).norm() < 1e-9);
    }

    #[test]
    fn intrinsics_are_checked_field_by_field() {
        assert!(
            Intrinsics::from_json(
                r#"{"fx":900,"fy":900,"cx":320,"cy":240,"dist":[0.1],"width":640,"height":480}"#
            )
            .is_ok()
        );
        let e = Intrinsics::from_json(r#"{"fx":-1,"fy":900,"cx":320,"cy":240,"width":640,"height":480}"#)
            .unwrap_err();
        assert!(e.to_string().starts_with("fx: "), "{e}");
        let e = Intrinsics::from_json(r#"{"fx":1,"fy":900,"cx":320,"width":640,"height":480}"#).unwrap_err();
        assert!(e.to_string().contains("cy"), "{e}");
        let e = lens().check_size(640, 480).unwrap_err();
        assert!(e.to_string().contains("640x480"), "{e}");
    }
}
