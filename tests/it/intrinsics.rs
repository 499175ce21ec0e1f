//! `calibrate intrinsics` end to end: chessboard photos rendered through a known lens (with
//! distortion, blur and noise), the intrinsics the tool writes against that lens, against
//! OpenCV's `findChessboardCorners` + `cornerSubPix` + `calibrateCamera` on the same photos
//! (opencv-python-headless in the test environment), and its refusals.

use crate::common;

use muralist::vision::camera::{Camera, Intrinsics, Pose};
use muralist::vision::chessboard::Board;
use muralist::vision::render::{self, Degrade};
use std::path::PathBuf;
use std::sync::OnceLock;

const BOARD: Board = Board {
    cols: 9,
    rows: 6,
    square: 0.03,
};

/// The lens being calibrated: 640 x 480, strong barrel distortion, off-centre principal point.
fn lens() -> Intrinsics {
    Intrinsics {
        fx: 610.0,
        fy: 606.0,
        cx: 326.0,
        cy: 233.0,
        dist: vec![-0.24, 0.11, 0.0015, -0.001, -0.03],
        width: 640,
        height: 480,
    }
}

/// A camera `offset` metres from the board's middle (in front of it: OpenCV's board frame has
/// z into the board), looking `aim` metres away from that middle.
fn view(offset: [f64; 3], aim: [f64; 2]) -> Camera {
    let mid = [4.0 * BOARD.square + aim[0], 2.5 * BOARD.square + aim[1]];
    let pos = [mid[0] + offset[0], mid[1] + offset[1], -offset[2]];
    Camera {
        k: lens(),
        pose: Pose::looking(pos, [mid[0] - pos[0], mid[1] - pos[1], offset[2]]),
    }
}

/// Eight views as a crew takes them: tilted each way, the board near the edges and corners.
fn cameras() -> Vec<Camera> {
    [
        ([0.0, 0.0, 0.42], [0.0, 0.0]),
        ([0.22, 0.04, 0.38], [0.06, 0.04]),
        ([-0.22, 0.08, 0.4], [-0.07, 0.05]),
        ([0.05, 0.22, 0.38], [0.07, -0.06]),
        ([0.08, -0.22, 0.42], [-0.07, -0.05]),
        ([-0.16, -0.16, 0.46], [0.08, 0.06]),
        ([0.17, 0.15, 0.46], [-0.08, 0.06]),
        ([-0.12, 0.18, 0.44], [0.08, -0.05]),
    ]
    .iter()
    .map(|&(o, a)| view(o, a))
    .collect()
}

/// The rendered photos, once for all the tests here.
struct Photos {
    _dir: tempfile::TempDir,
    paths: Vec<PathBuf>,
    cams: Vec<Camera>,
}

fn photos() -> &'static Photos {
    static P: OnceLock<Photos> = OnceLock::new();
    P.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cams = cameras();
        let imgs: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = cams
                .iter()
                .enumerate()
                .map(|(i, cam)| {
                    s.spawn(move || {
                        render::chessboard_photo(
                            cam,
                            &BOARD,
                            Degrade {
                                blur: 0.8,
                                noise: 2.0,
                                seed: 40 + i as u64,
                            },
                        )
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let paths = imgs
            .iter()
            .enumerate()
            .map(|(i, img)| {
                let p = dir.path().join(format!("board{i:02}.png"));
                std::fs::write(&p, img.to_png().unwrap()).unwrap();
                p
            })
            .collect();
        Photos {
            _dir: dir,
            paths,
            cams,
        }
    })
}

fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

/// The largest pixel difference between two lenses' images of the same rays, over a grid
/// across the image: what a wrong set of parameters costs, whatever the correlation between
/// them (k1/k3, cx/p2) does to each one.
fn mapping_error(a: &Intrinsics, t: &Intrinsics) -> f64 {
    let mut worst: f64 = 0.0;
    for j in 0..=12 {
        for i in 0..=16 {
            let (u, v) = (i as f64 * 639.0 / 16.0, j as f64 * 479.0 / 12.0);
            let [x, y] = t.undistort(u, v);
            let [u2, v2] = a.to_pixel(x, y);
            worst = worst.max((u2 - u).hypot(v2 - v));
        }
    }
    worst
}

fn run_intrinsics(args: &[&str]) -> std::process::Output {
    let mut a = vec!["intrinsics"];
    a.extend_from_slice(args);
    common::run(env!("CARGO_BIN_EXE_calibrate"), &a, b"")
}

#[test]
fn calibrate_intrinsics_recovers_the_lens_from_chessboard_photos() {
    let ph = photos();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cam.json");
    let mut args = vec!["--board", "9x6", "--square", "0.03", "-o", s(&out)];
    args.extend(ph.paths.iter().map(|p| s(p)));
    let r = run_intrinsics(&args);
    let err = common::stderr(&r);
    assert_eq!(r.status.code(), Some(0), "{err}");
    assert!(r.stdout.is_empty());
    // The file is what --intrinsics reads.
    let text = std::fs::read_to_string(&out).unwrap();
    let k = Intrinsics::from_json(&text).unwrap();
    let t = lens();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rms = v["reprojection_rms_px"].as_f64().unwrap();
    eprintln!("{err}");
    assert_eq!((k.width, k.height), (640, 480));
    assert!((k.fx - t.fx).abs() < 2.0 && (k.fy - t.fy).abs() < 2.0, "{k:?}");
    assert!((k.cx - t.cx).abs() < 2.0 && (k.cy - t.cy).abs() < 2.0, "{k:?}");
    let map = mapping_error(&k, &t);
    assert!(map < 0.3, "the fitted lens puts pixels up to {map} px off");
    assert!(rms < 0.2, "reprojection RMS {rms} px");
    // One line per photo on stderr, and each view's board distance in the file.
    for (p, (cam, view)) in ph
        .paths
        .iter()
        .zip(ph.cams.iter().zip(v["views"].as_array().unwrap()))
    {
        assert!(
            err.contains(&format!("{}: reprojection error", p.display())),
            "{err}"
        );
        let c = cam.pose.position();
        let mid = [4.0 * BOARD.square, 2.5 * BOARD.square, 0.0];
        let truth = (0..3).map(|i| (c[i] - mid[i]).powi(2)).sum::<f64>().sqrt();
        let got = view["distance_m"].as_f64().unwrap();
        assert!(
            (got - truth).abs() < 0.003,
            "{}: {got} m, truly {truth} m",
            p.display()
        );
    }
}

#[test]
fn calibrate_intrinsics_matches_or_beats_opencv_on_the_same_photos() {
    let Some(py) = crate::vision::opencv_python() else {
        return;
    };
    let ph = photos();
    let names: Vec<String> = ph.paths.iter().map(|p| p.display().to_string()).collect();
    let (fit, _) = muralist::vision::chessboard::from_photos(&BOARD, &names, |i| {
        Ok(muralist::vision::gray::Gray::read(&ph.paths[i])?.0)
    })
    .unwrap();
    let out = std::process::Command::new(&py)
        .arg(common::root().join("tests/opencv_chessboard.py"))
        .args(["9x6", "0.03", "1"])
        .args(&names)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let cv: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Corners against the truth, both sides' (OpenCV's in its own order: nearest truth).
    let mut ours: f64 = 0.0;
    let mut theirs: f64 = 0.0;
    for (i, cam) in ph.cams.iter().enumerate() {
        let truth: Vec<[f64; 2]> = BOARD
            .corners()
            .iter()
            .map(|o| cam.project([o[0], o[1], 0.0]).unwrap())
            .collect();
        let near = |p: [f64; 2]| {
            truth
                .iter()
                .map(|t| (t[0] - p[0]).hypot(t[1] - p[1]))
                .fold(f64::MAX, f64::min)
        };
        let found = muralist::vision::chessboard::find(
            &muralist::vision::gray::Gray::read(&ph.paths[i]).unwrap().0,
            9,
            6,
        )
        .unwrap();
        ours = found.iter().fold(ours, |m, &p| m.max(near(p)));
        let c = cv["corners"][i]
            .as_array()
            .unwrap_or_else(|| panic!("OpenCV finds the board in {}", names[i]));
        theirs = c.iter().fold(theirs, |m, p| {
            m.max(near([p[0].as_f64().unwrap(), p[1].as_f64().unwrap()]))
        });
    }
    let t = lens();
    let cvk = Intrinsics {
        fx: cv["fx"].as_f64().unwrap(),
        fy: cv["fy"].as_f64().unwrap(),
        cx: cv["cx"].as_f64().unwrap(),
        cy: cv["cy"].as_f64().unwrap(),
        dist: cv["dist"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect(),
        width: 640,
        height: 480,
    };
    let (m_ours, m_cv) = (mapping_error(&fit.k, &t), mapping_error(&cvk, &t));
    let cv_rms = cv["rms"].as_f64().unwrap();
    eprintln!(
        "worst corner: muralist {ours:.3} px, OpenCV {theirs:.3} px; reprojection RMS: muralist {:.3} px, \
         OpenCV {cv_rms:.3} px; lens mapping error: muralist {m_ours:.3} px, OpenCV {m_cv:.3} px; \
         fx {:.2}/{:.2} fy {:.2}/{:.2} cx {:.2}/{:.2} cy {:.2}/{:.2} (truth {} {} {} {})",
        fit.rms_px,
        fit.k.fx,
        cvk.fx,
        fit.k.fy,
        cvk.fy,
        fit.k.cx,
        cvk.cx,
        fit.k.cy,
        cvk.cy,
        t.fx,
        t.fy,
        t.cx,
        t.cy
    );
    assert!(
        ours <= 0.15,
        "muralist's worst corner is {ours} px from the truth"
    );
    assert!(ours <= theirs, "muralist {ours} px, OpenCV {theirs} px");
    assert!(
        fit.rms_px <= cv_rms,
        "reprojection RMS {} px, OpenCV's {cv_rms} px",
        fit.rms_px
    );
    assert!(
        m_ours <= m_cv.max(0.1),
        "lens mapping error {m_ours} px, OpenCV's {m_cv} px"
    );
}

#[test]
fn calibrate_intrinsics_refuses_bad_input_naming_it() {
    let ph = photos();
    let dir = tempfile::tempdir().unwrap();
    // Too few views.
    let r = run_intrinsics(&["--board", "9x6", s(&ph.paths[0]), s(&ph.paths[1])]);
    assert_eq!(r.status.code(), Some(2), "{}", common::stderr(&r));
    assert!(
        common::stderr(&r).contains("too few views: 2 photo(s)"),
        "{}",
        common::stderr(&r)
    );
    // A photo without the board (a blank wall), among good ones: named.
    let blank = dir.path().join("blank.png");
    std::fs::write(
        &blank,
        muralist::vision::gray::Gray::new(640, 480).to_png().unwrap(),
    )
    .unwrap();
    let mut args = vec!["--board", "9x6"];
    args.extend(ph.paths.iter().take(3).map(|p| s(p)));
    args.push(s(&blank));
    let r = run_intrinsics(&args);
    let err = common::stderr(&r);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with(&format!(
            "calibrate: error: {}: the 9x6 chessboard's inner corners were not found",
            blank.display()
        )),
        "{err}"
    );
    // The wrong board size: every photo named.
    let r = run_intrinsics(&[
        "--board",
        "8x6",
        s(&ph.paths[0]),
        s(&ph.paths[1]),
        s(&ph.paths[2]),
    ]);
    let err = common::stderr(&r);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("largest regular grid of them 9x6") && err.contains("not found either in 2 more"),
        "{err}"
    );
    // A photo of another size.
    let small = dir.path().join("small.png");
    std::fs::write(
        &small,
        muralist::vision::gray::Gray::new(320, 240).to_png().unwrap(),
    )
    .unwrap();
    let r = run_intrinsics(&["--board", "9x6", s(&ph.paths[0]), s(&small), s(&ph.paths[2])]);
    let err = common::stderr(&r);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("small.png: the photo is 320x240 pixels but the first"),
        "{err}"
    );
    // A bad board size, a missing photo (exit 2, named: an unreadable input is bad input).
    let r = run_intrinsics(&["--board", "9", s(&ph.paths[0])]);
    assert_eq!(r.status.code(), Some(2));
    assert!(common::stderr(&r).contains("COLSxROWS"), "{}", common::stderr(&r));
    let none = dir.path().join("none.png");
    let r = run_intrinsics(&["--board", "9x6", s(&ph.paths[0]), s(&none), s(&ph.paths[2])]);
    assert_eq!(r.status.code(), Some(2));
    assert!(common::stderr(&r).contains("none.png"), "{}", common::stderr(&r));
    // The morning calibration still asks for its own flags.
    let r = common::run(
        env!("CARGO_BIN_EXE_calibrate"),
        &["--image", s(&ph.paths[0])],
        b"",
    );
    assert_eq!(r.status.code(), Some(2));
    assert!(common::stderr(&r).contains("--markers"), "{}", common::stderr(&r));
}
