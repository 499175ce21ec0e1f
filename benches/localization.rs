//! Benchmark: localization against OpenCV in the same run.
//!
//! - LED detection per 1280x1024 IR frame (LEDs, sunlight gradient, glints, a window reflection,
//!   noise), full frame and with a region of interest around the LEDs: muralist's detector
//!   against OpenCV's `threshold` + `connectedComponentsWithStats` (one thread) on the same
//!   frames; centroid error against the renderer's truth.
//! - ArUco detection and pose on a 1280x1024 calibration photo: muralist's `aruco::detect` +
//!   `calibrate` against OpenCV's `ArucoDetector` (subpixel refinement) + `solvePnP`.
//! - Wall fit on simulated X4 revolutions of a brick wall (joints, a window, a person, 5%
//!   clutter): muralist's RANSAC + refit against OpenCV's robust `fitLine` (Huber) on the same
//!   forward-sector points; distance and yaw error against the truth.
//! - Closed loop: fly's bench plan at 4 m/s wind with 2 m/s gusts, fly on the real chain
//!   (rendered camera through track's detector, calibrated from the rendered photo, LiDAR
//!   fits, fused) beside the same flights on the sim's ideal estimate: the estimate's error
//!   against the truth and the painted cross-track error from `score`.
//!
//! OpenCV comes from `MURALIST_BENCH_PYTHON` (make bench sets it to .venv-bench's Python);
//! without it only muralist's figures print.

use muralist::lidar::fit::{FitParams, Fitter};
use muralist::lidar::render::{BrickWall, LidarPose, Person, Window};
use muralist::sim::rng::Noise;
use muralist::vision::camera::{Camera, Intrinsics, Pose};
use muralist::vision::leds::{Detector, Roi};
use muralist::vision::render::{self, Degrade, IrScene, WallMarker};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

fn camera() -> Camera {
    Camera {
        k: Intrinsics {
            fx: 1100.0,
            fy: 1100.0,
            cx: 639.5,
            cy: 511.5,
            dist: vec![-0.11, 0.04, 0.0006, -0.0003, 0.0],
            width: 1280,
            height: 1024,
        },
        pose: Pose::looking([4.0, 1.5, 9.0], [0.3, 0.9, -9.0]),
    }
}

fn python() -> Option<String> {
    std::env::var("MURALIST_BENCH_PYTHON")
        .ok()
        .filter(|p| !p.is_empty())
}

fn run_py(py: &str, script: &str, args: &[&str]) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches").join(script);
    let out = std::process::Command::new(py)
        .arg(path)
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the script prints JSON")
}

fn leds(dir: &Path, py: Option<&str>) {
    let cam = camera();
    let frames = 20;
    let threshold = 160u8;
    let mut imgs = Vec::new();
    let mut truth = Vec::new();
    let mut noise = Noise::new(3);
    let mut clear = Vec::new();
    for i in 0..frames {
        let (x, y) = (noise.between(2.0, 7.0), noise.between(1.5, 6.0));
        let scene = IrScene {
            leds: vec![[x - 0.15, y, 0.45], [x, y, 0.45], [x + 0.15, y, 0.45]],
            velocity: [0.5, 0.1, 0.0],
            glints: 40,
            glint_seed: i,
            reflection: Some(0.3),
            ..IrScene::default()
        };
        let img = render::ir_frame(
            &cam,
            &scene,
            Degrade {
                blur: 0.6,
                noise: 2.5,
                seed: 100 + i,
            },
        );
        let px: Vec<[f64; 2]> = render::led_pixels(&cam, &scene).into_iter().flatten().collect();
        clear.extend(render::clearance(&cam, &scene));
        std::fs::write(dir.join(format!("ir{i:03}.pgm")), img.to_pgm(None)).unwrap();
        truth.push(px);
        imgs.push(img);
    }
    let margin = 40.0;
    let rois: Vec<Roi> = truth
        .iter()
        .map(|p| {
            let xs = p.iter().map(|q| q[0]);
            let ys = p.iter().map(|q| q[1]);
            let b = [
                xs.clone().fold(f64::MAX, f64::min),
                ys.clone().fold(f64::MAX, f64::min),
                xs.fold(f64::MIN, f64::max),
                ys.fold(f64::MIN, f64::max),
            ];
            Roi::around(b, margin, 1280, 1024)
        })
        .collect();
    let mut det = Detector::new(threshold);
    let reps = 200;
    // The median over repetitions of the time per frame of one pass over all frames: robust to
    // the other jobs sharing this machine.
    let time = |det: &mut Detector, roi: &dyn Fn(usize) -> Roi| {
        let mut passes = Vec::with_capacity(reps);
        let mut n = 0usize;
        for _ in 0..reps {
            let t0 = Instant::now();
            for (i, img) in imgs.iter().enumerate() {
                n += det.detect(&img.data, img.width, roi(i)).len();
            }
            passes.push(t0.elapsed().as_secs_f64() / imgs.len() as f64 * 1e3);
        }
        passes.sort_by(f64::total_cmp);
        (passes[reps / 2], n)
    };
    let (full_ms, _) = time(&mut det, &|_| Roi::full(1280, 1024));
    let (roi_ms, _) = time(&mut det, &|i| rois[i]);
    let mut errs = Vec::new();
    for (img, t) in imgs.iter().zip(&truth) {
        let blobs = det.detect(&img.data, img.width, Roi::full(1280, 1024)).to_vec();
        for p in t {
            let e = blobs
                .iter()
                .map(|b| (b.x - p[0]).hypot(b.y - p[1]))
                .fold(f64::MAX, f64::min);
            errs.push(e);
        }
    }
    // Centroid error of the LEDs with no other light (glint, reflection) within 8 px, and of all.
    let isolated: Vec<bool> = clear.iter().map(|&c| c >= 8.0).collect();
    let stats = |errs: &[f64]| {
        let pick: Vec<f64> = errs
            .iter()
            .zip(&isolated)
            .filter(|(_, k)| **k)
            .map(|(e, _)| *e)
            .collect();
        let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        format!(
            "centroid error, {} isolated LEDs: RMS {:.4} px, max {:.4} px; all {}: RMS {:.4} px, max {:.4} px",
            pick.len(),
            rms(&pick),
            max(&pick),
            errs.len(),
            rms(errs),
            max(errs)
        )
    };
    println!(
        "LED detection, 1280x1024, {frames} frames x {reps} repetitions (median per frame), threshold {threshold}:"
    );
    println!(
        "  muralist full frame {full_ms:.4} ms/frame, ROI ({margin} px margin) {roi_ms:.4} ms/frame; {}",
        stats(&errs)
    );
    if let Some(py) = py {
        let truth_file = dir.join("truth.json");
        std::fs::write(&truth_file, serde_json::to_string(&truth).unwrap()).unwrap();
        let roi_file = dir.join("rois.json");
        let r: Vec<[usize; 4]> = rois.iter().map(|r| [r.x0, r.y0, r.x1, r.y1]).collect();
        std::fs::write(&roi_file, serde_json::to_string(&r).unwrap()).unwrap();
        let v = run_py(
            py,
            "opencv_leds.py",
            &[
                dir.to_str().unwrap(),
                &threshold.to_string(),
                truth_file.to_str().unwrap(),
                roi_file.to_str().unwrap(),
                "50",
            ],
        );
        let (cf, cr) = (v["full_ms"].as_f64().unwrap(), v["roi_ms"].as_f64().unwrap());
        let cv_errs: Vec<f64> = v["errors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e.as_f64().unwrap())
            .collect();
        println!(
            "  OpenCV {} full frame {cf:.4} ms/frame, ROI {cr:.4} ms/frame; {} (binary centroids)",
            v["version"].as_str().unwrap_or("?"),
            stats(&cv_errs)
        );
        println!(
            "  time ratio muralist/OpenCV: full {:.3}x, ROI {:.3}x",
            full_ms / cf,
            roi_ms / cr
        );
    }
}

fn markers(dir: &Path, py: Option<&str>) {
    let cam = Camera {
        k: camera().k,
        pose: Pose::looking([3.0, 1.2, 6.0], [0.6, 0.8, -6.0]),
    };
    let m: Vec<WallMarker> = [
        (0u16, 0.5, 0.5),
        (11, 6.5, 0.6),
        (22, 0.6, 4.4),
        (33, 6.4, 4.5),
        (44, 3.5, 2.5),
        (5, 2.0, 3.5),
    ]
    .iter()
    .map(|&(id, x, y)| WallMarker {
        id,
        centre: [x, y],
        size: 0.3,
    })
    .collect();
    let img = render::marker_photo(
        &cam,
        &m,
        Degrade {
            blur: 0.8,
            noise: 2.0,
            seed: 9,
        },
    );
    let photo = dir.join("markers.png");
    std::fs::write(&photo, img.to_png().unwrap()).unwrap();
    let mtxt = dir.join("markers.txt");
    let mut f = std::fs::File::create(&mtxt).unwrap();
    for w in &m {
        writeln!(f, "{} {} {} {}", w.id, w.centre[0], w.centre[1], w.size).unwrap();
    }
    let intr = dir.join("intrinsics.json");
    std::fs::write(&intr, serde_json::to_string(&cam.k).unwrap()).unwrap();
    let reps = 10;
    let t0 = Instant::now();
    let mut found = Vec::new();
    for _ in 0..reps {
        found = muralist::vision::aruco::detect(&img, Some(&cam.k), &Default::default());
    }
    let det_ms = t0.elapsed().as_secs_f64() / reps as f64 * 1e3;
    let t0 = Instant::now();
    let mut cal = None;
    for _ in 0..reps {
        cal = Some(
            muralist::vision::calibrate::calibrate_detections(&found, &cam.k, &m)
                .unwrap()
                .0,
        );
    }
    let pose_ms = t0.elapsed().as_secs_f64() / reps as f64 * 1e3;
    let cal = cal.unwrap();
    let corner_err = |get: &dyn Fn(u16) -> Option<[[f64; 2]; 4]>| {
        let mut worst: f64 = 0.0;
        let mut ss = 0.0;
        let mut n = 0;
        for w in &m {
            let Some(c) = get(w.id) else { continue };
            for (k, wc) in w.corners().iter().enumerate() {
                let t = cam.project([wc[0], wc[1], 0.0]).unwrap();
                let e = (c[k][0] - t[0]).hypot(c[k][1] - t[1]);
                worst = worst.max(e);
                ss += e * e;
                n += 1;
            }
        }
        ((ss / n.max(1) as f64).sqrt(), worst, n / 4)
    };
    let (rms, worst, n) = corner_err(&|id| found.iter().find(|d| d.id == id).map(|d| d.corners));
    let d3 = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let pos_err = d3(cal.camera.pose.position(), cam.pose.position());
    let ang_err = cal.camera.pose.angle_to(&cam.pose).to_degrees();
    println!(
        "ArUco DICT_4X4_50 + pose, 1280x1024 photo, {} markers, camera 6 m out:",
        m.len()
    );
    println!(
        "  muralist detect {det_ms:.2} ms, pose {pose_ms:.3} ms; {n} found; corner error RMS {rms:.3} px, max {worst:.3} px; camera position error {:.2} mm, rotation {ang_err:.4} deg",
        pos_err * 1000.0
    );
    if let Some(py) = py {
        let v = run_py(
            py,
            "opencv_markers.py",
            &[
                photo.to_str().unwrap(),
                intr.to_str().unwrap(),
                mtxt.to_str().unwrap(),
                &reps.to_string(),
            ],
        );
        let get = |id: u16| -> Option<[[f64; 2]; 4]> {
            let a = v["markers"][id.to_string()].as_array()?;
            let mut c = [[0.0; 2]; 4];
            for k in 0..4 {
                c[k] = [a[k][0].as_f64()?, a[k][1].as_f64()?];
            }
            Some(c)
        };
        let (crms, cworst, cn) = corner_err(&get);
        let rv: Vec<f64> = v["rvec"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let tv: Vec<f64> = v["tvec"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let cvp = Pose::from_rvec([rv[0], rv[1], rv[2]], [tv[0], tv[1], tv[2]]);
        let cdet = v["detect_ms"].as_f64().unwrap();
        let cpose = v["pnp_ms"].as_f64().unwrap();
        println!(
            "  OpenCV detect {cdet:.2} ms, solvePnP {cpose:.3} ms; {cn} found; corner error RMS {crms:.3} px, max {cworst:.3} px; camera position error {:.2} mm, rotation {:.4} deg",
            d3(cvp.position(), cam.pose.position()) * 1000.0,
            cvp.angle_to(&cam.pose).to_degrees()
        );
        println!(
            "  muralist vs OpenCV pose: {:.2} mm, {:.4} deg; time ratio detect {:.2}x, pose {:.2}x",
            d3(cal.camera.pose.position(), cvp.position()) * 1000.0,
            cal.camera.pose.angle_to(&cvp).to_degrees(),
            det_ms / cdet,
            pose_ms / cpose
        );
    }
}

fn wall(dir: &Path, py: Option<&str>) {
    let wall = BrickWall {
        windows: vec![Window {
            x0: 1.0,
            x1: 1.8,
            y0: 0.0,
            y1: 10.0,
        }],
        person: Some(Person {
            x: -0.6,
            d: 0.5,
            radius: 0.25,
        }),
        ..BrickWall::default()
    };
    let mut noise = Noise::new(21);
    let scans_n = 500;
    let mut scans = Vec::new();
    let mut truth = Vec::new();
    for _ in 0..scans_n {
        let pose = LidarPose {
            x: noise.between(0.0, 2.0),
            y: noise.between(0.5, 4.0),
            d: noise.between(0.35, 0.8),
            yaw: noise.between(-8.0, 8.0).to_radians(),
            roll: 0.0,
            pitch: 0.0,
        };
        scans.push(wall.samples(&pose, &mut noise));
        truth.push((wall.truth_distance(&pose), pose.yaw));
    }
    let p = FitParams::default();
    let mut fitter = Fitter::default();
    let reps = 20;
    let t0 = Instant::now();
    let mut fits = Vec::new();
    for r in 0..reps {
        for s in &scans {
            let f = fitter.fit(s, &p);
            if r == 0 {
                fits.push(f);
            }
        }
    }
    let us = t0.elapsed().as_secs_f64() / (reps * scans_n) as f64 * 1e6;
    let stats = |errs: &[(f64, f64)]| {
        let n = errs.len() as f64;
        let dr = (errs.iter().map(|e| e.0 * e.0).sum::<f64>() / n).sqrt();
        let dm = errs.iter().map(|e| e.0.abs()).fold(0.0, f64::max);
        let yr = (errs.iter().map(|e| e.1 * e.1).sum::<f64>() / n).sqrt();
        let ym = errs.iter().map(|e| e.1.abs()).fold(0.0, f64::max);
        (dr * 1000.0, dm * 1000.0, yr.to_degrees(), ym.to_degrees())
    };
    let errs: Vec<(f64, f64)> = fits
        .iter()
        .zip(&truth)
        .map(|(f, t)| {
            f.map_or((f64::INFINITY, f64::INFINITY), |f| {
                (f.distance - t.0, f.yaw - t.1)
            })
        })
        .collect();
    let (dr, dm, yr, ym) = stats(&errs);
    println!(
        "Wall fit, {scans_n} X4 revolutions (720 samples, +-{:.0} deg sector) of a brick wall with joints, a window, a person, 5% clutter:",
        p.sector.to_degrees()
    );
    println!(
        "  muralist {us:.1} us/scan; distance error RMS {dr:.3} mm, max {dm:.3} mm; yaw error RMS {yr:.4} deg, max {ym:.4} deg"
    );
    if let Some(py) = py {
        // The same forward-sector points for OpenCV's fitLine.
        let sector = p.sector.to_degrees();
        let pts: Vec<Vec<[f64; 2]>> = scans
            .iter()
            .map(|s| {
                s.iter()
                    .filter(|q| q.range >= p.min_range && q.range <= p.max_range)
                    .filter_map(|q| {
                        let a = if q.angle > 180.0 { q.angle - 360.0 } else { q.angle };
                        (a.abs() <= sector)
                            .then(|| [q.range * a.to_radians().cos(), q.range * a.to_radians().sin()])
                    })
                    .collect()
            })
            .collect();
        let f = dir.join("scans.json");
        std::fs::write(&f, serde_json::to_string(&pts).unwrap()).unwrap();
        let v = run_py(py, "opencv_fitline.py", &[f.to_str().unwrap()]);
        let lines = v["lines"].as_array().unwrap();
        let errs: Vec<(f64, f64)> = lines
            .iter()
            .zip(&truth)
            .map(|(l, t)| (l[0].as_f64().unwrap() - t.0, l[1].as_f64().unwrap() - t.1))
            .collect();
        let (cdr, cdm, cyr, cym) = stats(&errs);
        let cus = v["us_per_scan"].as_f64().unwrap();
        println!(
            "  OpenCV fitLine (DIST_HUBER) {cus:.1} us/scan; distance error RMS {cdr:.3} mm, max {cdm:.3} mm; yaw error RMS {cyr:.4} deg, max {cym:.4} deg"
        );
        println!("  time ratio muralist/OpenCV: {:.2}x", us / cus);
    }
}

fn main() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let py = python();
    if py.is_none() {
        println!("MURALIST_BENCH_PYTHON unset: OpenCV's figures are left out (make bench sets it)");
    }
    // LOC_BENCH=leds|markers|wall|closed-loop runs one part.
    let only = std::env::var("LOC_BENCH").unwrap_or_default();
    let run = |name: &str| only.is_empty() || only == name;
    if run("leds") {
        leds(dir.path(), py.as_deref());
    }
    if run("markers") {
        markers(dir.path(), py.as_deref());
    }
    if run("wall") {
        wall(dir.path(), py.as_deref());
    }
    if run("closed-loop") {
        // fly on the real chain beside the same flights on the sim's ideal estimate, in lock-step.
        println!("\n## Closed loop: fly's bench plan at 4 m/s wind, 2 m/s gusts (fly::fused::closed_loop)\n");
        print!("{}", muralist::fly::fused::closed_loop::table());
    }
}
