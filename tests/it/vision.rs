//! Localization end to end: `calibrate`, `track` and `overlay` as a crew runs them, on synthetic
//! photos and frames with known truth, and muralist's marker corners and pose against OpenCV's
//! (`aruco` + `solvePnP` from opencv-python-headless in the test environment).

use crate::common;

use muralist::vision::calibrate::{self, CameraFile};
use muralist::vision::camera::{Camera, Intrinsics, Pose};
use muralist::vision::gray::Gray;
use muralist::vision::render::{self, Degrade, IrScene, WallMarker};
use std::path::{Path, PathBuf};

fn lens() -> Intrinsics {
    Intrinsics {
        fx: 700.0,
        fy: 700.0,
        cx: 399.5,
        cy: 299.5,
        dist: vec![-0.09, 0.03, 0.0008, -0.0004, 0.0],
        width: 800,
        height: 600,
    }
}

/// The camera 3.4 m out from the wall, left of and below the markers' middle, looking at it.
fn truth() -> Camera {
    Camera {
        k: lens(),
        pose: Pose::looking([1.2, 1.0, 3.4], [0.6, 0.45, -3.4]),
    }
}

fn markers() -> Vec<WallMarker> {
    vec![
        WallMarker {
            id: 0,
            centre: [0.3, 0.3],
            size: 0.25,
        },
        WallMarker {
            id: 7,
            centre: [3.3, 0.4],
            size: 0.25,
        },
        WallMarker {
            id: 21,
            centre: [0.4, 2.5],
            size: 0.25,
        },
        WallMarker {
            id: 33,
            centre: [3.2, 2.6],
            size: 0.25,
        },
        WallMarker {
            id: 49,
            centre: [1.8, 1.4],
            size: 0.25,
        },
    ]
}

fn markers_text(m: &[WallMarker]) -> String {
    let mut s = String::from("# id  x  y  size (metres)\n");
    for m in m {
        s.push_str(&format!("{} {} {} {}\n", m.id, m.centre[0], m.centre[1], m.size));
    }
    s
}

/// A scene on disk: photo, markers file, intrinsics.
struct Scene {
    dir: tempfile::TempDir,
    photo: PathBuf,
    markers: PathBuf,
    intrinsics: PathBuf,
}

fn scene(m: &[WallMarker], listed: &[WallMarker]) -> Scene {
    let dir = tempfile::tempdir().unwrap();
    let img = render::marker_photo(
        &truth(),
        m,
        Degrade {
            blur: 0.8,
            noise: 2.0,
            seed: 5,
        },
    );
    let photo = dir.path().join("wall.png");
    std::fs::write(&photo, img.to_png().unwrap()).unwrap();
    let markers = dir.path().join("markers.txt");
    std::fs::write(&markers, markers_text(listed)).unwrap();
    let intrinsics = dir.path().join("intrinsics.json");
    std::fs::write(&intrinsics, serde_json::to_string(&lens()).unwrap()).unwrap();
    Scene {
        dir,
        photo,
        markers,
        intrinsics,
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The test environment's Python with OpenCV, or `None` after [`common::skip`] (which fails
/// under CI).
pub(crate) fn opencv_python() -> Option<String> {
    let Ok(py) = std::env::var("MURALIST_TEST_PYTHON") else {
        common::skip("MURALIST_TEST_PYTHON is unset (make test installs opencv-python-headless and sets it)");
        return None;
    };
    let ok = std::process::Command::new(&py)
        .args(["-c", "import cv2; cv2.aruco.ArucoDetector"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        common::skip(&format!("{py} cannot import OpenCV's aruco"));
        return None;
    }
    Some(py)
}

#[test]
fn calibrate_writes_the_camera_pose_and_reports_each_marker() {
    let m = markers();
    let sc = scene(&m, &m);
    let out = sc.dir.path().join("camera.json");
    let r = common::run(
        env!("CARGO_BIN_EXE_calibrate"),
        &[
            "--image",
            s(&sc.photo),
            "--markers",
            s(&sc.markers),
            "--intrinsics",
            s(&sc.intrinsics),
            "-o",
            s(&out),
        ],
        b"",
    );
    assert!(r.status.success(), "{}", common::stderr(&r));
    let err = common::stderr(&r);
    assert_eq!(err.matches("calibrate: marker ").count(), 5, "{err}");
    let f = CameraFile::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let (p, q) = (f.position, truth().pose.position());
    let e = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
    assert!(e < 0.005, "camera position error {e} m");
    assert!(f.camera().pose.angle_to(&truth().pose).to_degrees() < 0.05);
    assert!(f.reprojection_rms_px < 0.2, "{}", f.reprojection_rms_px);
}

#[test]
fn calibrate_refuses_bad_input_with_the_reason() {
    let m = markers();
    // A marker measured 5 cm off: named.
    let mut wrong = m.clone();
    wrong[2].centre[1] += 0.05;
    let sc = scene(&m, &wrong);
    let args = |sc: &Scene| {
        vec![
            "--image".to_string(),
            s(&sc.photo).into(),
            "--markers".into(),
            s(&sc.markers).into(),
            "--intrinsics".into(),
            s(&sc.intrinsics).into(),
        ]
    };
    let run = |a: &[String]| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        common::run(env!("CARGO_BIN_EXE_calibrate"), &a, b"")
    };
    let r = run(&args(&sc));
    assert_eq!(r.status.code(), Some(2));
    let e = common::stderr(&r);
    assert!(
        e.contains("marker 21: its measured position (0.400, 2.550) m disagrees"),
        "{e}"
    );
    // Too few markers in the photo.
    let sc = scene(&m[..3], &m);
    let r = run(&args(&sc));
    assert_eq!(r.status.code(), Some(2));
    assert!(
        common::stderr(&r).contains("too few markers: 3 of the listed markers found"),
        "{}",
        common::stderr(&r)
    );
    assert!(
        common::stderr(&r).contains("not found: 33, 49"),
        "{}",
        common::stderr(&r)
    );
    // Intrinsics for another image size.
    let sc = scene(&m, &m);
    let mut k = lens();
    k.width = 1280;
    k.cx = 640.0;
    std::fs::write(&sc.intrinsics, serde_json::to_string(&k).unwrap()).unwrap();
    let r = run(&args(&sc));
    assert_eq!(r.status.code(), Some(2));
    assert!(
        common::stderr(&r).contains("the image is 800x600 pixels but the intrinsics are for 1280x600"),
        "{}",
        common::stderr(&r)
    );
    // A missing photo: the file named, exit 2 (bad input, as every missing input); not an
    // image: exit 2.
    let mut a = args(&sc);
    a[1] = sc.dir.path().join("none.png").display().to_string();
    let r = run(&a);
    assert_eq!(r.status.code(), Some(2));
    assert!(common::stderr(&r).starts_with("calibrate: ") && common::stderr(&r).contains("none.png"));
    std::fs::write(&sc.photo, b"not an image").unwrap();
    let r = run(&args(&sc));
    assert_eq!(r.status.code(), Some(2), "{}", common::stderr(&r));
}

#[test]
fn corners_and_pose_agree_with_opencv_on_a_render_with_known_truth() {
    let Some(py) = opencv_python() else { return };
    let m = markers();
    let sc = scene(&m, &m);
    if std::env::var_os("KEEP").is_some() {
        for f in [&sc.photo, &sc.intrinsics, &sc.markers] {
            std::fs::copy(f, std::path::Path::new("/tmp").join(f.file_name().unwrap())).unwrap();
        }
    }
    let cam = truth();
    let (img, _) = muralist::vision::gray::Gray::read(&sc.photo).unwrap();
    let ours = muralist::vision::aruco::detect(&img, Some(&cam.k), &Default::default());
    let (cal, _) = calibrate::calibrate(&img, &cam.k, &m).unwrap();
    let out = std::process::Command::new(&py)
        .arg(common::root().join("tests/opencv_aruco.py"))
        .args([s(&sc.photo), s(&sc.intrinsics), s(&sc.markers)])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let cv: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut ours_worst: f64 = 0.0;
    let mut cv_worst: f64 = 0.0;
    for mk in &m {
        let d = ours
            .iter()
            .find(|d| d.id == mk.id)
            .unwrap_or_else(|| panic!("we find marker {}", mk.id));
        let c = cv["markers"][mk.id.to_string()]
            .as_array()
            .unwrap_or_else(|| panic!("OpenCV finds marker {}", mk.id));
        for (k, w) in mk.corners().iter().enumerate() {
            let t = cam.project([w[0], w[1], 0.0]).unwrap();
            let o = [c[k][0].as_f64().unwrap(), c[k][1].as_f64().unwrap()];
            ours_worst = ours_worst.max(dist(d.corners[k], t));
            cv_worst = cv_worst.max(dist(o, t));
        }
    }
    eprintln!("worst corner error: muralist {ours_worst:.3} px, OpenCV {cv_worst:.3} px");
    assert!(ours_worst <= 0.3, "muralist corner error {ours_worst} px");
    let rv: Vec<f64> = cv["rvec"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let tv: Vec<f64> = cv["tvec"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let cvpose = Pose::from_rvec([rv[0], rv[1], rv[2]], [tv[0], tv[1], tv[2]]);
    let (p, q, t) = (cal.camera.pose.position(), cvpose.position(), cam.pose.position());
    let d3 = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let ang = cal.camera.pose.angle_to(&cvpose).to_degrees();
    eprintln!(
        "camera position: muralist {:.2} mm from truth, OpenCV {:.2} mm; muralist vs OpenCV {:.2} mm, {ang:.4} deg",
        1000.0 * d3(p, t),
        1000.0 * d3(q, t),
        1000.0 * d3(p, q)
    );
    assert!(d3(p, q) <= 0.001, "pose differs from OpenCV's by {} m", d3(p, q));
    assert!(ang <= 0.05, "rotation differs from OpenCV's by {ang} deg");
    // And both are close to the truth the render knows.
    assert!(d3(p, t) < 0.005);
    // Given OpenCV's own corners, muralist's PnP finds OpenCV's pose: the solvers agree, and
    // the difference above is the corners'.
    let (mut obj, mut img_pts) = (Vec::new(), Vec::new());
    for mk in &m {
        let c = cv["markers"][mk.id.to_string()].as_array().unwrap();
        obj.extend(mk.corners());
        img_pts.extend((0..4).map(|k| [c[k][0].as_f64().unwrap(), c[k][1].as_f64().unwrap()]));
    }
    let same = muralist::vision::pnp::solve_planar(&cam.k, &obj, &img_pts).unwrap();
    let gap = d3(same.pose.position(), q);
    eprintln!(
        "muralist PnP on OpenCV's corners vs solvePnP: {:.5} mm, {:.6} deg",
        gap * 1000.0,
        same.pose.angle_to(&cvpose).to_degrees()
    );
    assert!(
        gap < 1e-5 && same.pose.angle_to(&cvpose).to_degrees() < 1e-4,
        "{gap} m"
    );
}

fn tracking_camera() -> (Camera, tempfile::TempDir, PathBuf) {
    let cam = Camera {
        k: lens(),
        pose: Pose::looking([2.0, 1.2, 6.0], [0.2, 0.6, -6.0]),
    };
    let dir = tempfile::tempdir().unwrap();
    let cal = calibrate::Calibration {
        camera: cam.clone(),
        markers: vec![],
        rms_px: 0.0,
    };
    let file = dir.path().join("camera.json");
    std::fs::write(&file, CameraFile::from_calibration(&cal).to_json()).unwrap();
    (cam, dir, file)
}

/// An IR frame of the drone's three LEDs (0.15 m apart) centred at `at` on the wall, `d` in front
/// of it, over `scene`'s glints and reflections, blurred, with sensor noise `noise` and `seed`.
fn led_frame(cam: &Camera, at: [f64; 2], d: f64, scene: IrScene, noise: f64, seed: u64) -> Gray {
    let scene = IrScene {
        leds: [-0.15, 0.0, 0.15].map(|dx| [at[0] + dx, at[1], d]).to_vec(),
        ..scene
    };
    render::ir_frame(
        cam,
        &scene,
        Degrade {
            blur: 0.5,
            noise,
            seed,
        },
    )
}

#[test]
fn track_replays_a_folder_and_keeps_going_through_bad_frames() {
    let (cam, dir, camfile) = tracking_camera();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let truth: Vec<[f64; 2]> = (0..6)
        .map(|i| [2.0 + 0.02 * i as f64, 2.0 + 0.01 * i as f64])
        .collect();
    for (i, p) in truth.iter().enumerate() {
        let scene = IrScene {
            glints: 20,
            reflection: Some(0.4),
            ..IrScene::default()
        };
        let img = led_frame(&cam, *p, 0.5, scene, 2.0, i as u64);
        let t = 100.0 + i as f64 / 60.0;
        let name = frames.join(format!("f{i:04}.pgm"));
        if i == 3 {
            std::fs::write(&name, b"P5\n800 600\n255\ntruncated").unwrap();
        } else if i == 4 {
            std::fs::write(frames.join(format!("f{i:04}.png")), img.to_png().unwrap()).unwrap();
        } else {
            std::fs::write(&name, img.to_pgm(Some(t))).unwrap();
        }
    }
    std::fs::write(frames.join("notes.txt"), "not a frame").unwrap();
    let r = common::run(
        env!("CARGO_BIN_EXE_track"),
        &[
            "--camera",
            s(&camfile),
            "--frames",
            s(&frames),
            "--standoff",
            "0.5",
        ],
        b"",
    );
    assert!(r.status.success(), "{}", common::stderr(&r));
    let lines: Vec<serde_json::Value> = String::from_utf8(r.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5, "a fix for each good frame");
    let idx = [0, 1, 2, 4, 5];
    for (l, &i) in lines.iter().zip(&idx) {
        let (x, y) = (l["x"].as_f64().unwrap(), l["y"].as_f64().unwrap());
        assert!((x - truth[i][0]).hypot(y - truth[i][1]) < 0.003, "frame {i}: {l}");
        assert!(l["quality"].as_f64().unwrap() > 0.5);
        let t = l["t"].as_f64().unwrap();
        // PGM frames carry their time; the PNG (index 4) is at 4 / fps.
        let want = if i == 4 {
            4.0 / 60.0
        } else {
            100.0 + i as f64 / 60.0
        };
        assert!((t - want).abs() < 1e-5, "frame {i}: t {t}");
    }
    let e = common::stderr(&r);
    assert!(
        e.contains("f0003.pgm: PGM raster is truncated") && e.contains("frame skipped"),
        "{e}"
    );
    assert!(
        e.contains("6 frames: 5 fixes (4 in the region of interest)") && e.contains("1 bad frames"),
        "{e}"
    );
}

#[test]
fn track_replays_a_recorded_stream_from_stdin_as_ffmpeg_pipes_a_video() {
    let (cam, _dir, camfile) = tracking_camera();
    // Five frames as `ffmpeg -f image2pipe -c:v pgm` writes them: PGMs back to back, no times.
    let truth: Vec<[f64; 2]> = (0..5).map(|i| [2.0 + 0.03 * i as f64, 2.1]).collect();
    let mut stream = Vec::new();
    for (i, p) in truth.iter().enumerate() {
        let img = led_frame(&cam, *p, 0.5, IrScene::default(), 2.0, i as u64);
        stream.extend(img.to_pgm(None));
    }
    // Cut inside a sixth frame: counted as bad, not a failure.
    stream.extend_from_slice(b"P5\n800 600\n255\nshort");
    let r = common::run(
        env!("CARGO_BIN_EXE_track"),
        &[
            "--camera",
            s(&camfile),
            "--frames-stream",
            "-",
            "--fps",
            "25",
            "--standoff",
            "0.5",
        ],
        &stream,
    );
    assert!(r.status.success(), "{}", common::stderr(&r));
    let fixes: Vec<serde_json::Value> = String::from_utf8(r.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(fixes.len(), 5, "{}", common::stderr(&r));
    for (i, (f, p)) in fixes.iter().zip(&truth).enumerate() {
        let (x, y) = (f["x"].as_f64().unwrap(), f["y"].as_f64().unwrap());
        assert!((x - p[0]).hypot(y - p[1]) < 0.003, "frame {i}: {f}");
        assert!(
            (f["t"].as_f64().unwrap() - i as f64 / 25.0).abs() < 1e-9,
            "frame {i}: {f}"
        );
    }
    let e = common::stderr(&r);
    assert!(
        e.contains("<stdin> frame 5") && e.contains("ended") && e.contains("1 bad frames"),
        "{e}"
    );
}

#[test]
fn track_refuses_bad_input() {
    let (_, dir, camfile) = tracking_camera();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let key = dir.path().join("short.key");
    std::fs::write(&key, b"too short").unwrap();
    // A recording of something else: not one frame in it can be used.
    let junk = dir.path().join("junk.pgms");
    std::fs::write(&junk, b"this is not a frame stream\n".repeat(400)).unwrap();
    let small = dir.path().join("small.pgms");
    std::fs::write(&small, b"P5\n4 4\n255\n0123456789abcdef".repeat(3)).unwrap();
    for (args, code, want) in [
        (
            vec!["--camera", s(&camfile), "--frames-stream", s(&junk)],
            2,
            "junk.pgms: its one frame could not be read",
        ),
        (
            vec!["--camera", s(&camfile), "--frames-stream", s(&small)],
            2,
            "small.pgms: none of its 3 frames could be read",
        ),
        (
            vec!["--camera", s(&camfile), "--frames", s(&empty)],
            2,
            "no PNG or PGM frames in the folder",
        ),
        (
            vec!["--camera", s(&camfile), "--frames", "/nonexistent-frames"],
            2,
            "no such folder",
        ),
        (
            // A camera device (any character device) is not a folder of frames.
            vec!["--camera", s(&camfile), "--frames", "/dev/null", "--watch", "1"],
            2,
            "/dev/null: a device, not a folder: read a V4L2 camera with --device /dev/null",
        ),
        (
            // Any character device opens, but only a V4L2 one answers its queries.
            vec!["--camera", s(&camfile), "--device", "/dev/null"],
            2,
            "--device /dev/null: not a V4L2 device",
        ),
        (
            vec!["--camera", s(&camfile), "--device", "/dev/video-nonexistent"],
            2,
            "--device /dev/video-nonexistent: no such device",
        ),
        (
            vec![
                "--camera",
                s(&camfile),
                "--device",
                "/dev/null",
                "--frames",
                s(&empty),
            ],
            2,
            "cannot be used with",
        ),
        (
            vec!["--camera", s(&camfile)],
            2,
            "--frames <DIR>|--frames-socket <PATH>|--frames-stream <FILE>|--device <DEVICE>",
        ),
        (
            vec![
                "--camera",
                s(&camfile),
                "--frames-stream",
                "/nonexistent-video.pgms",
            ],
            2,
            "/nonexistent-video.pgms: No such file",
        ),
        (
            vec!["--camera", s(&camfile), "--frames", s(&empty), "--watch", "0.3"],
            1,
            "no frames arrived in 0.3 s",
        ),
        (
            vec![
                "--camera",
                s(&camfile),
                "--frames",
                s(&empty),
                "--send",
                "127.0.0.1:9",
            ],
            2,
            "--send and --serial need --key FILE",
        ),
        (
            vec![
                "--camera",
                s(&camfile),
                "--frames",
                s(&empty),
                "--send",
                "127.0.0.1:9",
                "--key",
                s(&key),
            ],
            2,
            "holds 9 bytes; at least 32",
        ),
        (
            vec![
                "--camera",
                s(&camfile),
                "--frames",
                s(&empty),
                "--serial",
                "/dev/nonexistent-radio",
                "--key",
                s(&key),
            ],
            2,
            "holds 9 bytes",
        ),
        (
            vec!["--camera", s(&empty), "--frames", s(&empty)],
            2,
            "Is a directory",
        ),
    ] {
        let r = common::run(env!("CARGO_BIN_EXE_track"), &args, b"");
        assert_eq!(r.status.code(), Some(code), "{args:?}: {}", common::stderr(&r));
        assert!(
            common::stderr(&r).contains(want),
            "{args:?}: {}",
            common::stderr(&r)
        );
        assert!(common::stderr(&r).starts_with("track: "));
    }
    let good_key = dir.path().join("fix.key");
    std::fs::write(&good_key, [7u8; 32]).unwrap();
    let r = common::run(
        env!("CARGO_BIN_EXE_track"),
        &[
            "--camera",
            s(&camfile),
            "--frames",
            s(&empty),
            "--serial",
            "/dev/nonexistent-radio",
            "--key",
            s(&good_key),
        ],
        b"",
    );
    assert_eq!(r.status.code(), Some(2));
    assert!(common::stderr(&r).contains("/dev/nonexistent-radio: no such serial port"));
    assert!(
        !common::stderr(&r).contains("0707070707"),
        "the key is never shown"
    );
}

#[test]
fn track_sends_signed_fixes_that_a_verifier_accepts() {
    use muralist::fixlink::{Key, Kind, Verifier};
    let (cam, dir, camfile) = tracking_camera();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let now = muralist::fixlink::now();
    for i in 0..3 {
        let img = led_frame(&cam, [2.5, 2.1], 0.4, IrScene::default(), 1.0, i);
        std::fs::write(
            frames.join(format!("{i:03}.pgm")),
            img.to_pgm(Some(now + i as f64 / 60.0)),
        )
        .unwrap();
    }
    let key_bytes: Vec<u8> = (100u8..140).collect();
    let keyfile = dir.path().join("fix.key");
    std::fs::write(&keyfile, &key_bytes).unwrap();
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .unwrap();
    let dest = sock.local_addr().unwrap().to_string();
    let r = common::run(
        env!("CARGO_BIN_EXE_track"),
        &[
            "--camera",
            s(&camfile),
            "--frames",
            s(&frames),
            "--send",
            &dest,
            "--key",
            s(&keyfile),
        ],
        b"",
    );
    assert!(r.status.success(), "{}", common::stderr(&r));
    assert!(
        common::stderr(&r).contains("3 signed fixes sent"),
        "{}",
        common::stderr(&r)
    );
    let mut v = Verifier::new(Key::new(key_bytes).unwrap(), 60.0);
    let mut buf = [0u8; 256];
    for _ in 0..3 {
        let (n, _) = sock.recv_from(&mut buf).unwrap();
        let m = v.verify(&buf[..n], muralist::fixlink::now()).unwrap();
        assert_eq!(m.kind, Kind::Fix);
        assert!((m.x - 2.5).abs() < 0.003 && (m.y - 2.1).abs() < 0.003, "{m:?}");
    }
    assert_eq!(v.counts.accepted, 3);
}

#[test]
fn overlay_draws_the_plan_and_paint_over_the_photo() {
    let m = markers();
    let sc = scene(&m, &m);
    let cal_out = sc.dir.path().join("camera.json");
    let r = common::run(
        env!("CARGO_BIN_EXE_calibrate"),
        &[
            "--image",
            s(&sc.photo),
            "--markers",
            s(&sc.markers),
            "--intrinsics",
            s(&sc.intrinsics),
            "-o",
            s(&cal_out),
        ],
        b"",
    );
    assert!(r.status.success(), "{}", common::stderr(&r));
    let plan = sc.dir.path().join("plan.json");
    std::fs::write(
        &plan,
        r##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"wave","role":"stroke","color":"#202020","cap":"thin","width":0.03,"points":[[1.0,1.0],[2.5,1.2]]}]}"##,
    )
    .unwrap();
    let log = sc.dir.path().join("paint.jsonl");
    let mut text = String::new();
    for i in 0..30 {
        text.push_str(&format!(
            "{{\"t\":{},\"x\":{},\"y\":1.5,\"width\":0.03,\"color\":\"#202020\"}}\n",
            i as f64 * 0.02,
            1.0 + 0.05 * i as f64
        ));
    }
    std::fs::write(&log, text).unwrap();
    let png = sc.dir.path().join("overlay.png");
    let r = common::run(
        env!("CARGO_BIN_EXE_overlay"),
        &[
            "--camera",
            s(&cal_out),
            "--photo",
            s(&sc.photo),
            "--plan",
            s(&plan),
            "--paint-log",
            s(&log),
            "-o",
            s(&png),
        ],
        b"",
    );
    assert!(r.status.success(), "{}", common::stderr(&r));
    assert!(
        common::stderr(&r).contains("1 paths drawn (0 outside the photo), 30 paint samples"),
        "{}",
        common::stderr(&r)
    );
    let img = image::open(&png).unwrap().into_rgb8();
    assert_eq!(img.dimensions(), (800, 600));
    let cam = truth();
    // Cyan over the plan's midpoint, magenta over the paint's.
    let c = cam.project([1.75, 1.1, 0.0]).unwrap();
    let px = img.get_pixel(c[0].round() as u32, c[1].round() as u32);
    assert!(px[1] > 150 && px[2] > 150 && px[0] < 120, "plan pixel {px:?}");
    let c = cam.project([1.725, 1.5, 0.0]).unwrap();
    let px = img.get_pixel(c[0].round() as u32, c[1].round() as u32);
    assert!(px[0] > 150 && px[2] > 130 && px[1] < 120, "paint pixel {px:?}");
    // A photo of another size is refused.
    let small = sc.dir.path().join("small.png");
    std::fs::write(
        &small,
        muralist::vision::gray::Gray::new(320, 240).to_png().unwrap(),
    )
    .unwrap();
    let r = common::run(
        env!("CARGO_BIN_EXE_overlay"),
        &[
            "--camera",
            s(&cal_out),
            "--photo",
            s(&small),
            "--plan",
            s(&plan),
            "-o",
            s(&png),
        ],
        b"",
    );
    assert_eq!(r.status.code(), Some(2));
    assert!(
        common::stderr(&r).contains("the photo is 320x240 pixels but the camera is calibrated for 800x600")
    );
}
