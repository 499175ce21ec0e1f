//! The morning calibration: the camera's pose in the wall frame from one photo of the wall's
//! ArUco markers and their measured positions.
//!
//! Markers file: one marker a line, `ID X Y SIZE` (its centre on the wall and the side of its
//! black square, metres; edges along the wall's axes, the marker upright); `#` starts a comment.
//! The photo's markers that the file lists are located ([`super::aruco`]), their 4 corners each
//! matched to the measured ones, and the pose solved by planar PnP ([`super::pnp`]).
//!
//! Refusals (bad input, exit 2), each with its reason: a photo whose size is not the
//! intrinsics', fewer than [`MIN_MARKERS`] listed markers found, markers nearly on one line,
//! and a marker whose measured position disagrees with the others (named, with where the photo
//! puts it: the pose from the other markers places it more than [`MAX_DISAGREEMENT`] away).
//! Markers in the photo but not in the file, or listed but not seen, are warnings.

use super::aruco::{self, Detection};
use super::camera::{Camera, Intrinsics, Pose};
use super::gray::Gray;
use super::pnp;
use super::render::WallMarker;
use crate::error::{Error, Result, Warning};
use serde::{Deserialize, Serialize};

/// Fewest markers a calibration uses.
pub const MIN_MARKERS: usize = 4;
/// Largest distance between a marker's measured position and where the others' pose puts it,
/// metres, before the calibration refuses it.
pub const MAX_DISAGREEMENT: f64 = 0.015;
/// Smallest spread of the markers across their best line, as a fraction of their spread along
/// it, below which they count as collinear.
pub const MIN_SPREAD_RATIO: f64 = 0.1;

/// Parses a markers file (`ID X Y SIZE` a line); errors name the line.
pub fn parse_markers(text: &str) -> Result<Vec<WallMarker>> {
    let mut out: Vec<(WallMarker, usize)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let at = format!("line {}", i + 1);
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 4 {
            return Err(Error::invalid(
                at,
                format!("expected `ID X Y SIZE`, got {} fields", f.len()),
            ));
        }
        let id: u16 = f[0]
            .parse()
            .ok()
            .filter(|&v: &u16| (v as usize) < aruco::DICT_4X4_50.len())
            .ok_or_else(|| Error::invalid(&at, format!("marker id `{}` is not 0-49 (DICT_4X4_50)", f[0])))?;
        let mut v = [0.0; 3];
        for (k, (name, s)) in ["X", "Y", "SIZE"].iter().zip(&f[1..]).enumerate() {
            v[k] = s
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| Error::invalid(&at, format!("{name} `{s}` is not a number (metres)")))?;
        }
        if v[2] <= 0.0 {
            return Err(Error::invalid(
                at,
                format!("SIZE must be > 0 metres, not {}", v[2]),
            ));
        }
        if let Some((_, l)) = out.iter().find(|(m, _)| m.id == id) {
            return Err(Error::invalid(
                at,
                format!("marker {id} is listed twice (also line {l})"),
            ));
        }
        out.push((
            WallMarker {
                id,
                centre: [v[0], v[1]],
                size: v[2],
            },
            i + 1,
        ));
    }
    Ok(out.into_iter().map(|(m, _)| m).collect())
}

/// How well one marker fits the calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MarkerReport {
    /// Marker id.
    pub id: u16,
    /// RMS reprojection error of its 4 corners, pixels.
    pub rms_px: f64,
    /// Largest corner error, pixels.
    pub max_px: f64,
}

/// A calibration's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The calibrated camera.
    pub camera: Camera,
    /// Per marker used.
    pub markers: Vec<MarkerReport>,
    /// RMS reprojection error over all corners, pixels.
    pub rms_px: f64,
}

/// Calibrates from a photo; warnings say what was ignored.
pub fn calibrate(img: &Gray, k: &Intrinsics, listed: &[WallMarker]) -> Result<(Calibration, Vec<Warning>)> {
    k.check_size(img.width, img.height)?;
    let found = aruco::detect(img, Some(k), &aruco::Params::default());
    calibrate_detections(&found, k, listed)
}

/// Calibrates from detections already made.
pub fn calibrate_detections(
    found: &[Detection],
    k: &Intrinsics,
    listed: &[WallMarker],
) -> Result<(Calibration, Vec<Warning>)> {
    let mut warnings = Vec::new();
    let mut used: Vec<(WallMarker, Detection)> = Vec::new();
    for d in found {
        let twice = found.iter().filter(|o| o.id == d.id).count() > 1;
        match listed.iter().find(|m| m.id == d.id) {
            None => warnings.push(Warning::new(
                format!("marker {}", d.id),
                "in the photo but not in the markers file: ignored",
            )),
            Some(_) if twice => {
                if !used.iter().any(|(m, _)| m.id == d.id)
                    && !warnings.iter().any(|w| w.at == format!("marker {}", d.id))
                {
                    warnings.push(Warning::new(
                        format!("marker {}", d.id),
                        "appears more than once in the photo: ignored",
                    ));
                }
            }
            Some(m) => used.push((*m, d.clone())),
        }
    }
    for m in listed {
        if !found.iter().any(|d| d.id == m.id) {
            warnings.push(Warning::new(
                format!("marker {}", m.id),
                "listed but not found in the photo",
            ));
        }
    }
    if used.len() < MIN_MARKERS {
        let ids = |v: Vec<u16>| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.iter().map(u16::to_string).collect::<Vec<_>>().join(", ")
            }
        };
        let found_ids = ids(used.iter().map(|(m, _)| m.id).collect());
        let missing = ids(listed
            .iter()
            .filter(|m| !used.iter().any(|(u, _)| u.id == m.id))
            .map(|m| m.id)
            .collect());
        return Err(Error::invalid(
            "",
            format!(
                "too few markers: {} of the listed markers found in the photo ({found_ids}; not found: {missing}); calibration needs at least {MIN_MARKERS}",
                used.len()
            ),
        ));
    }
    check_spread(&used)?;
    let solve = |set: &[(WallMarker, Detection)]| {
        let (obj, img) = correspondences(set);
        pnp::solve_planar(k, &obj, &img)
    };
    let all = solve(&used).ok_or_else(|| Error::invalid("", "the markers give no camera pose"))?;
    // Leave each marker out. The subset that fits best is the one without a wrong marker (if
    // there is one); where that subset's pose puts the left-out marker is the check.
    let mut worst: Option<(usize, f64, [f64; 2], f64)> = None;
    for i in 0..used.len() {
        let others: Vec<_> = used
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, u)| u.clone())
            .collect();
        let Some(s) = solve(&others) else { continue };
        let cam = Camera {
            k: k.clone(),
            pose: s.pose,
        };
        let Some(seen) = seen_centre(&cam, &used[i].1) else {
            continue;
        };
        let m = used[i].0.centre;
        let off = (seen[0] - m[0]).hypot(seen[1] - m[1]);
        if worst.is_none_or(|w| s.rms < w.3) {
            worst = Some((i, off, seen, s.rms));
        }
    }
    if let Some((i, off, seen, _)) = worst
        && off > MAX_DISAGREEMENT
    {
        let m = used[i].0;
        return Err(Error::invalid(
            format!("marker {}", m.id),
            format!(
                "its measured position ({:.3}, {:.3}) m disagrees with the other markers: they put it at ({:.3}, {:.3}) m, {:.3} m away; check its line in the markers file",
                m.centre[0], m.centre[1], seen[0], seen[1], off
            ),
        ));
    }
    let cam = Camera {
        k: k.clone(),
        pose: all.pose,
    };
    let markers = used
        .iter()
        .map(|(m, d)| {
            let errs: Vec<f64> = m
                .corners()
                .iter()
                .zip(&d.corners)
                .map(|(w, px)| {
                    let p = cam.project([w[0], w[1], 0.0]).unwrap_or([f64::INFINITY; 2]);
                    (p[0] - px[0]).hypot(p[1] - px[1])
                })
                .collect();
            MarkerReport {
                id: m.id,
                rms_px: (errs.iter().map(|e| e * e).sum::<f64>() / 4.0).sqrt(),
                max_px: errs.iter().copied().fold(0.0, f64::max),
            }
        })
        .collect();
    Ok((
        Calibration {
            camera: cam,
            markers,
            rms_px: all.rms,
        },
        warnings,
    ))
}

fn correspondences(set: &[(WallMarker, Detection)]) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut obj = Vec::new();
    let mut img = Vec::new();
    for (m, d) in set {
        obj.extend(m.corners());
        img.extend(d.corners);
    }
    (obj, img)
}

/// Where a detected marker's centre (its diagonals' crossing) lies on the wall.
fn seen_centre(cam: &Camera, d: &Detection) -> Option<[f64; 2]> {
    let w: Vec<[f64; 3]> = d
        .corners
        .iter()
        .map(|c| cam.pixel_to_plane(c[0], c[1], 0.0))
        .collect::<Option<_>>()?;
    // The wall-plane corners' diagonals cross at the centre.
    let (a, b, c, e) = (w[0], w[2], w[1], w[3]);
    let (d1, d2) = ([b[0] - a[0], b[1] - a[1]], [e[0] - c[0], e[1] - c[1]]);
    let den = d1[0] * d2[1] - d1[1] * d2[0];
    if den.abs() < 1e-12 {
        return None;
    }
    let s = ((c[0] - a[0]) * d2[1] - (c[1] - a[1]) * d2[0]) / den;
    Some([a[0] + s * d1[0], a[1] + s * d1[1]])
}

/// Refuses markers nearly on one line.
fn check_spread(used: &[(WallMarker, Detection)]) -> Result<()> {
    let n = used.len() as f64;
    let (mx, my) = used.iter().fold((0.0, 0.0), |(a, b), (m, _)| {
        (a + m.centre[0] / n, b + m.centre[1] / n)
    });
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (m, _) in used {
        let (dx, dy) = (m.centre[0] - mx, m.centre[1] - my);
        sxx += dx * dx / n;
        sxy += dx * dy / n;
        syy += dy * dy / n;
    }
    let tr = sxx + syy;
    let disc = ((sxx - syy).powi(2) / 4.0 + sxy * sxy).sqrt();
    let (big, small) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(0.0));
    let (along, across) = (big.sqrt(), small.sqrt());
    if across < MIN_SPREAD_RATIO * along {
        let ids: Vec<String> = used.iter().map(|(m, _)| m.id.to_string()).collect();
        return Err(Error::invalid(
            "",
            format!(
                "markers {} are nearly collinear ({:.3} m across their line, {:.2} m along it): the pose would be unreliable; spread them around the painting area",
                ids.join(", "),
                across,
                along
            ),
        ));
    }
    Ok(())
}

/// `camera.json`: what `calibrate` writes and `track` and `overlay` read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFile {
    /// Format version (1).
    pub version: u32,
    /// The intrinsics used.
    pub intrinsics: Intrinsics,
    /// OpenCV rotation vector, wall -> camera.
    pub rvec: [f64; 3],
    /// OpenCV translation, wall -> camera, metres.
    pub tvec: [f64; 3],
    /// The camera's centre in the wall frame `[x, y, d]`, metres (derived; for people).
    pub position: [f64; 3],
    /// Where the optical axis points, wall frame unit vector (derived; for people).
    pub looking: [f64; 3],
    /// RMS reprojection error, pixels.
    pub reprojection_rms_px: f64,
    /// Per marker.
    pub markers: Vec<MarkerReport>,
}

impl CameraFile {
    /// The file for a calibration.
    pub fn from_calibration(c: &Calibration) -> CameraFile {
        CameraFile {
            reprojection_rms_px: c.rms_px,
            markers: c.markers.clone(),
            ..CameraFile::exact(&c.camera)
        }
    }

    /// The file of a camera known exactly (the simulator's truth, a test's camera): no
    /// reprojection error, no markers.
    pub fn exact(camera: &Camera) -> CameraFile {
        let p = &camera.pose;
        CameraFile {
            version: 1,
            intrinsics: camera.k.clone(),
            rvec: p.rvec(),
            tvec: [p.t.x, p.t.y, p.t.z],
            position: p.position(),
            looking: p.dir_to_wall([0.0, 0.0, 1.0]),
            reprojection_rms_px: 0.0,
            markers: Vec::new(),
        }
    }

    /// Parses and checks a camera file; errors name the field.
    pub fn from_json(text: &str) -> Result<CameraFile> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let f: CameraFile = serde_path_to_error::deserialize(de)
            .map_err(|e| Error::invalid(e.path().to_string(), e.inner()))?;
        if f.version != 1 {
            return Err(Error::invalid(
                "version",
                format!("version {} is not 1", f.version),
            ));
        }
        f.intrinsics.check().map_err(|e| match e {
            Error::Invalid { at, what, .. } => Error::invalid(format!("intrinsics.{at}"), what),
            o => o,
        })?;
        if !f.rvec.iter().chain(&f.tvec).all(|v| v.is_finite()) {
            return Err(Error::invalid("rvec", "rvec and tvec must be finite"));
        }
        Ok(f)
    }

    /// The calibrated camera.
    pub fn camera(&self) -> Camera {
        Camera {
            k: self.intrinsics.clone(),
            pose: Pose::from_rvec(self.rvec, self.tvec),
        }
    }

    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let mut v = serde_json::to_value(self).expect("the camera file serialises");
        crate::show::json_plus_zero(&mut v);
        format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("the camera file serialises")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::render::{Degrade, marker_photo};
    use super::*;

    fn lens() -> Intrinsics {
        Intrinsics {
            fx: 600.0,
            fy: 600.0,
            cx: 319.5,
            cy: 239.5,
            dist: vec![-0.05, 0.01, 0.0, 0.0, 0.0],
            width: 640,
            height: 480,
        }
    }

    fn scene() -> (Camera, Vec<WallMarker>) {
        let cam = Camera {
            k: lens(),
            pose: Pose::looking([1.5, 1.0, 4.0], [-0.1, 0.05, -1.0]),
        };
        let m = vec![
            WallMarker {
                id: 1,
                centre: [0.0, 0.0],
                size: 0.3,
            },
            WallMarker {
                id: 2,
                centre: [2.4, 0.1],
                size: 0.3,
            },
            WallMarker {
                id: 3,
                centre: [0.1, 2.0],
                size: 0.3,
            },
            WallMarker {
                id: 4,
                centre: [2.3, 2.1],
                size: 0.3,
            },
        ];
        (cam, m)
    }

    #[test]
    fn markers_files_parse_and_bad_lines_are_named() {
        let m = parse_markers("# id x y size\n3 0.5 1.0 0.2\n\n7 2 1 0.2 # right\n").unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m[1].centre, [2.0, 1.0]);
        for (text, want) in [
            ("3 0 0\n", "line 1: expected `ID X Y SIZE`, got 3 fields"),
            (
                "1 0 0 0.2\n60 0 0 0.2\n",
                "line 2: marker id `60` is not 0-49 (DICT_4X4_50)",
            ),
            ("1 0 y 0.2\n", "line 1: Y `y` is not a number (metres)"),
            ("1 0 0 -1\n", "line 1: SIZE must be > 0 metres, not -1"),
            (
                "1 0 0 1\n\n1 1 1 1\n",
                "line 3: marker 1 is listed twice (also line 1)",
            ),
        ] {
            assert_eq!(parse_markers(text).unwrap_err().to_string(), want);
        }
    }

    #[test]
    fn a_photo_gives_the_camera_pose_within_millimetres() {
        let (cam, m) = scene();
        let img = marker_photo(&cam, &m, Degrade::default());
        let (c, w) = calibrate(&img, &cam.k, &m).unwrap();
        assert!(w.is_empty(), "{w:?}");
        let (p, q) = (c.camera.pose.position(), cam.pose.position());
        let err = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        assert!(err < 0.01, "position error {err} m");
        assert!(c.camera.pose.angle_to(&cam.pose).to_degrees() < 0.1);
        assert!(c.rms_px < 0.3 && c.markers.len() == 4);
        // The file round-trips to the same camera.
        let f = CameraFile::from_json(&CameraFile::from_calibration(&c).to_json()).unwrap();
        assert!(f.camera().pose.angle_to(&c.camera.pose) < 1e-12);
    }

    #[test]
    fn bad_geometry_is_refused_with_the_reason() {
        let (cam, mut m) = scene();
        let img = marker_photo(&cam, &m, Degrade::default());
        // A wrong measurement: marker 4 written 8 cm off.
        let mut wrong = m.clone();
        wrong[3].centre[0] += 0.08;
        let e = calibrate(&img, &cam.k, &wrong).unwrap_err().to_string();
        assert!(
            e.starts_with("marker 4: its measured position (2.380, 2.100) m disagrees"),
            "{e}"
        );
        // Too few: one listed marker missing from the file.
        let e = calibrate(&img, &cam.k, &m[..3]).unwrap_err().to_string();
        assert!(e.starts_with("too few markers: 3 of the listed markers"), "{e}");
        // The wrong size of photo.
        let small = Gray::new(320, 240);
        assert!(
            calibrate(&small, &cam.k, &m)
                .unwrap_err()
                .to_string()
                .contains("320x240")
        );
        // Collinear markers: all in a row.
        for (i, mm) in m.iter_mut().enumerate() {
            mm.centre = [i as f64 * 0.7, 1.0 + 0.01 * i as f64];
        }
        let img = marker_photo(&cam, &m, Degrade::default());
        let e = calibrate(&img, &cam.k, &m).unwrap_err().to_string();
        assert!(e.contains("nearly collinear"), "{e}");
    }
}
