//! The ground station's tracker: the drone's three IR LEDs in each frame, to a fix on the wall.
//!
//! Per frame: bright blobs ([`super::leds`]) in a region of interest around the last fix (full
//! frame when there is none or the pattern is not in it); each blob's ray met with the plane at
//! the LEDs' distance from the wall (the drone's standoff plus the LEDs' offset, see below); and
//! among those points the pattern: three LEDs in a row, the middle one halfway, the outer two
//! `2 * spacing` apart (within [`Pattern::tolerance`]), the row within [`Pattern::max_tilt`] of
//! horizontal. Sunlight glints, reflections and noise rarely make such a triple at the right
//! size on that plane; among several, the brightest triple nearest the last fix wins.
//!
//! A fix is the reference point of the drone: the middle LED minus [`TrackerConfig::led_offset`]
//! (wall frame, the drone facing the wall; none given: the middle LED itself). Its `quality` is
//! in `[0, 1]`: 1 for a perfect row at the right spacing, falling linearly to 0 at the
//! tolerance on the worse of the midpoint error and the spacing error.
//!
//! With [`TrackerConfig::differencing`] the LEDs are taken to flash on alternate frames: each
//! frame minus the previous one (saturating) cancels what both share, sunlight on the wall
//! included, and only frames with the LEDs on give a fix.

use super::camera::Camera;
use super::gray::Gray;
use super::leds::{Blob, Detector, Roi, difference};
use serde::Serialize;

/// The LED pattern on the drone.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    /// Distance between neighbouring LEDs, metres.
    pub spacing: f64,
    /// Largest relative error of the spacing and of the middle LED's position (fraction of the
    /// outer LEDs' distance).
    pub tolerance: f64,
    /// Largest angle of the row from horizontal, radians.
    pub max_tilt: f64,
}

impl Default for Pattern {
    fn default() -> Self {
        Pattern {
            spacing: 0.15,
            tolerance: 0.15,
            max_tilt: 35f64.to_radians(),
        }
    }
}

/// Tracker settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// Grey level at or above which a pixel is bright.
    pub threshold: u8,
    /// Smallest blob, pixels.
    pub min_area: u32,
    /// Largest blob, pixels.
    pub max_area: u32,
    /// The LED pattern.
    pub pattern: Pattern,
    /// The drone's distance from the wall, metres (measured by `fly`, else planned).
    pub standoff: f64,
    /// The middle LED's offset from the drone's reference point, wall frame `[x, y, d]` metres,
    /// the drone facing the wall.
    pub led_offset: [f64; 3],
    /// Margin around the last fix's LEDs for the region of interest, pixels.
    pub roi_margin: f64,
    /// LED on/off frame differencing.
    pub differencing: bool,
    /// Grey level at or above which a pixel of a difference frame is bright.
    pub diff_threshold: u8,
    /// Most blobs considered for the pattern (the largest by weight).
    pub max_candidates: usize,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            threshold: 160,
            min_area: 2,
            max_area: 5000,
            pattern: Pattern::default(),
            standoff: 0.4,
            led_offset: [0.0; 3],
            roi_margin: 40.0,
            differencing: false,
            diff_threshold: 40,
            max_candidates: 40,
        }
    }
}

/// One fix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fix {
    /// Capture time of the frame, seconds.
    pub t: f64,
    /// The drone's reference point along the wall, metres.
    pub x: f64,
    /// Its height, metres.
    pub y: f64,
    /// Pattern quality, 0-1.
    pub quality: f64,
}

/// The three LEDs as found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Found {
    /// The fix.
    pub fix: Fix,
    /// The LEDs' pixels, left to right on the wall.
    pub pixels: [[f64; 2]; 3],
    /// True when the region of interest held it.
    pub in_roi: bool,
}

/// Counters for the summary `track` prints.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TrackStats {
    /// Frames processed.
    pub frames: u64,
    /// Fixes made.
    pub fixes: u64,
    /// Fixes found in the region of interest.
    pub roi_fixes: u64,
    /// Frames searched in full.
    pub full_frames: u64,
    /// Frames without the pattern.
    pub no_fix: u64,
    /// Frames refused (wrong size).
    pub bad_frames: u64,
    /// Frames where sunlight saturated the detector.
    pub saturated: u64,
}

/// The tracker's state between frames.
#[derive(Debug, Clone)]
pub struct Tracker {
    /// Settings.
    pub cfg: TrackerConfig,
    camera: Camera,
    det: Detector,
    last: Option<Found>,
    prev: Option<Vec<u8>>,
    diff: Vec<u8>,
    /// Counters.
    pub stats: TrackStats,
}

impl Tracker {
    /// A tracker for a calibrated camera.
    pub fn new(camera: Camera, cfg: TrackerConfig) -> Tracker {
        Tracker {
            det: Detector::new(cfg.threshold),
            cfg,
            camera,
            last: None,
            prev: None,
            diff: Vec::new(),
            stats: TrackStats::default(),
        }
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Sets the standoff (a new measurement from `fly`).
    pub fn set_standoff(&mut self, d: f64) {
        if d.is_finite() && d > 0.0 {
            self.cfg.standoff = d;
        }
    }

    /// Processes one frame taken at `t`. `Err` for a frame of the wrong size (counted).
    pub fn process(&mut self, frame: &Gray, t: f64) -> Result<Option<Found>, String> {
        let k = &self.camera.k;
        if frame.width != k.width as usize || frame.height != k.height as usize {
            self.stats.bad_frames += 1;
            return Err(format!(
                "frame is {}x{} pixels, the camera {}x{}",
                frame.width, frame.height, k.width, k.height
            ));
        }
        self.stats.frames += 1;
        let (w, h) = (frame.width, frame.height);
        let roi = self.last.map(|f| {
            let xs = f.pixels.map(|p| p[0]);
            let ys = f.pixels.map(|p| p[1]);
            let b = [
                xs.iter().copied().fold(f64::MAX, f64::min),
                ys.iter().copied().fold(f64::MAX, f64::min),
                xs.iter().copied().fold(f64::MIN, f64::max),
                ys.iter().copied().fold(f64::MIN, f64::max),
            ];
            Roi::around(b, self.cfg.roi_margin, w, h)
        });
        let mut result = None;
        self.det.threshold = if self.cfg.differencing {
            self.cfg.diff_threshold
        } else {
            self.cfg.threshold
        };
        if self.cfg.differencing {
            let Some(prev) = self.prev.take() else {
                self.prev = Some(frame.data.clone());
                self.stats.no_fix += 1;
                return Ok(None);
            };
            for (r, in_roi) in roi
                .map(|r| (r, true))
                .into_iter()
                .chain([(Roi::full(w, h), false)])
            {
                difference(&frame.data, &prev, w, r, &mut self.diff);
                let diff = std::mem::take(&mut self.diff);
                let f = self.search(&diff, w, r, in_roi, t);
                self.diff = diff;
                if f.is_some() {
                    result = f;
                    break;
                }
            }
            self.prev = Some(frame.data.clone());
        } else {
            for (r, in_roi) in roi
                .map(|r| (r, true))
                .into_iter()
                .chain([(Roi::full(w, h), false)])
            {
                result = self.search(&frame.data, w, r, in_roi, t);
                if result.is_some() {
                    break;
                }
            }
        }
        match result {
            Some(f) => {
                self.stats.fixes += 1;
                if f.in_roi {
                    self.stats.roi_fixes += 1;
                }
                self.last = Some(f);
            }
            None => {
                self.stats.no_fix += 1;
                self.last = None;
            }
        }
        Ok(result)
    }

    fn search(&mut self, img: &[u8], w: usize, roi: Roi, in_roi: bool, t: f64) -> Option<Found> {
        if !in_roi {
            self.stats.full_frames += 1;
        }
        let (min_area, max_area) = (self.cfg.min_area, self.cfg.max_area);
        let mut cands: Vec<Blob> = self
            .det
            .detect(img, w, roi)
            .iter()
            .filter(|b| b.area >= min_area && b.area <= max_area)
            .copied()
            .collect();
        if self.det.saturated() {
            self.stats.saturated += 1;
        }
        cands.sort_by(|a, b| b.weight.total_cmp(&a.weight));
        cands.truncate(self.cfg.max_candidates);
        let plane = self.cfg.standoff + self.cfg.led_offset[2];
        let pts: Vec<Option<[f64; 3]>> = cands
            .iter()
            .map(|b| self.camera.pixel_to_plane(b.x, b.y, plane))
            .collect();
        let pat = &self.cfg.pattern;
        let want = 2.0 * pat.spacing;
        let prefer = self.last.map(|f| [f.fix.x, f.fix.y]);
        let mut best: Option<(f64, usize, usize, usize, f64)> = None;
        for i in 0..cands.len() {
            let Some(a) = pts[i] else { continue };
            for j in i + 1..cands.len() {
                let Some(c) = pts[j] else { continue };
                let (dx, dy) = (c[0] - a[0], c[1] - a[1]);
                let span = dx.hypot(dy);
                let size_err = (span - want).abs() / want;
                if size_err > pat.tolerance {
                    continue;
                }
                let tilt = (dy / dx).atan().abs();
                if dx.abs() < 1e-9 || tilt > pat.max_tilt {
                    continue;
                }
                let mid = [(a[0] + c[0]) / 2.0, (a[1] + c[1]) / 2.0];
                for (k, p) in pts.iter().enumerate() {
                    if k == i || k == j {
                        continue;
                    }
                    let Some(b) = p else { continue };
                    let mid_err = (b[0] - mid[0]).hypot(b[1] - mid[1]) / span;
                    if mid_err > pat.tolerance {
                        continue;
                    }
                    let err = size_err.max(mid_err);
                    let quality = (1.0 - err / pat.tolerance).clamp(0.0, 1.0);
                    // Brightness counts; so does staying near the last fix.
                    let weight = cands[i].weight.min(cands[j].weight).min(cands[k].weight);
                    let near = prefer.map_or(0.0, |q| (b[0] - q[0]).hypot(b[1] - q[1]));
                    let score = quality + 0.25 * (weight.ln_1p() / 12.0).min(1.0) - near;
                    if best.is_none_or(|bb| score > bb.0) {
                        best = Some((score, i, k, j, quality));
                    }
                }
            }
        }
        let (_, i, k, j, quality) = best?;
        let (mut l, m, mut r) = (i, k, j);
        if pts[l]?[0] > pts[r]?[0] {
            std::mem::swap(&mut l, &mut r);
        }
        let mp = pts[m]?;
        let px = |n: usize| [cands[n].x, cands[n].y];
        Some(Found {
            fix: Fix {
                t,
                x: mp[0] - self.cfg.led_offset[0],
                y: mp[1] - self.cfg.led_offset[1],
                quality,
            },
            pixels: [px(l), px(m), px(r)],
            in_roi,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::camera::{Intrinsics, Pose};
    use super::super::render::{Degrade, IrScene, ir_frame};
    use super::*;

    fn camera() -> Camera {
        Camera {
            k: Intrinsics {
                fx: 560.0,
                fy: 560.0,
                cx: 319.5,
                cy: 239.5,
                dist: vec![-0.08, 0.02, 0.0, 0.0, 0.0],
                width: 640,
                height: 480,
            },
            // 6 m out, 1.5 m up, looking at the middle of a 5 m wide patch.
            pose: Pose::looking([2.0, 1.5, 6.0], [0.3, 0.6, -6.0]),
        }
    }

    fn leds(x: f64, y: f64, d: f64) -> Vec<[f64; 3]> {
        vec![[x - 0.15, y, d], [x, y, d], [x + 0.15, y, d]]
    }

    #[test]
    fn the_middle_led_is_found_on_the_standoff_plane_among_glints_and_a_reflection() {
        let cam = camera();
        let mut tr = Tracker::new(
            cam.clone(),
            TrackerConfig {
                standoff: 0.45,
                ..TrackerConfig::default()
            },
        );
        let mut worst: f64 = 0.0;
        for (i, (x, y)) in [(2.1, 2.2), (2.12, 2.21), (2.15, 2.19), (2.6, 1.0)]
            .into_iter()
            .enumerate()
        {
            let scene = IrScene {
                leds: leds(x, y, 0.45),
                reflection: Some(0.5),
                glints: 25,
                ..IrScene::default()
            };
            let img = ir_frame(
                &cam,
                &scene,
                Degrade {
                    blur: 0.0,
                    noise: 2.0,
                    seed: i as u64,
                },
            );
            let f = tr.process(&img, i as f64 / 60.0).unwrap().expect("a fix");
            worst = worst.max((f.fix.x - x).hypot(f.fix.y - y));
            assert!(f.fix.quality > 0.7, "{f:?}");
            assert!((f.fix.t - i as f64 / 60.0).abs() < 1e-12);
        }
        assert!(worst < 0.003, "worst fix error {worst} m");
        // The second and third frames were found in the region of interest; the jump to
        // (2.6, 1.0) needed the full frame.
        assert_eq!(tr.stats.roi_fixes, 2, "{:?}", tr.stats);
        assert_eq!(tr.stats.fixes, 4);
    }

    #[test]
    fn the_wall_plane_would_be_wrong_by_centimetres() {
        let cam = camera();
        let scene = IrScene {
            leds: leds(2.5, 2.0, 0.45),
            glints: 0,
            ..IrScene::default()
        };
        let img = ir_frame(
            &cam,
            &scene,
            Degrade {
                blur: 0.0,
                noise: 1.0,
                seed: 3,
            },
        );
        let mut on_wall = Tracker::new(
            cam.clone(),
            TrackerConfig {
                standoff: 0.0,
                ..TrackerConfig::default()
            },
        );
        // Spacing measured on the wrong plane is 7% off: still a pattern, but the fix is off.
        let f = on_wall.process(&img, 0.0).unwrap().expect("a fix");
        assert!((f.fix.x - 2.5).hypot(f.fix.y - 2.0) > 0.05, "{f:?}");
    }

    #[test]
    fn differencing_fixes_only_lit_frames_and_ignores_sunlight() {
        let cam = camera();
        let cfg = TrackerConfig {
            differencing: true,
            standoff: 0.45,
            ..TrackerConfig::default()
        };
        let mut tr = Tracker::new(cam.clone(), cfg);
        let mut fixes = 0;
        for i in 0..4 {
            let scene = IrScene {
                leds: leds(2.3, 2.0, 0.45),
                on: i % 2 == 1,
                // Bright sun: the wall itself is above the threshold in parts of the frame.
                background: 120.0,
                sun: 60.0,
                glints: 30,
                ..IrScene::default()
            };
            let img = ir_frame(
                &cam,
                &scene,
                Degrade {
                    blur: 0.0,
                    noise: 1.5,
                    seed: 10 + i,
                },
            );
            if let Some(f) = tr.process(&img, i as f64).unwrap() {
                assert!(i % 2 == 1, "a fix only when the LEDs are on");
                assert!((f.fix.x - 2.3).hypot(f.fix.y - 2.0) < 0.003, "{f:?}");
                fixes += 1;
            }
        }
        assert_eq!(fixes, 2);
    }

    #[test]
    fn wrong_sized_frames_are_refused_and_counted() {
        let mut tr = Tracker::new(camera(), TrackerConfig::default());
        assert!(
            tr.process(&Gray::new(320, 240), 0.0)
                .unwrap_err()
                .contains("320x240")
        );
        assert_eq!(tr.process(&Gray::new(640, 480), 0.0).unwrap(), None);
        assert_eq!(tr.stats.bad_frames, 1);
        assert_eq!(tr.stats.no_fix, 1);
    }
}
