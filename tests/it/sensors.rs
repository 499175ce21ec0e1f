//! `sim --sensors real` end to end: the crew's tools on what the simulated sensors give. The
//! calibration photo through `calibrate` finds the true camera, the IR frames through `track`
//! find the drone where it stands, and the emulated X4 on the pseudo-terminal, read by the
//! LiDAR driver and fitted, finds the wall where it is.

use crate::common;

use muralist::lidar::driver::X4;
use muralist::lidar::fit::{FitParams, fit_wall};
use muralist::vision::calibrate::CameraFile;
use muralist::vision::camera::Pose;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A small camera 5 m out, looking at the drone's start.
fn camera_file(dir: &Path) -> std::path::PathBuf {
    common::camera_file(dir, Pose::looking([1.5, 0.6, 5.0], [0.0, 0.6, -5.0]))
}

fn markers_file(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("wall-markers.txt");
    std::fs::write(
        &path,
        "0 0.2 0.3 0.25\n7 2.8 0.3 0.25\n21 0.2 2.4 0.25\n33 2.8 2.4 0.25\n",
    )
    .unwrap();
    path
}

#[test]
fn calibrate_track_and_the_lidar_work_on_what_the_simulated_sensors_give() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sensors");
    let cam = camera_file(tmp.path());
    let markers = markers_file(tmp.path());
    let sim = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "--listen",
            "udpin:127.0.0.1:0",
            "--uptime",
            "60",
            "--duration",
            "6",
        ])
        .args([
            "--start",
            "1.5,0,1.8",
            "--sensors",
            "real",
            "--frame-drop",
            "0.05",
        ])
        .arg("--sensors-dir")
        .arg(&dir)
        .arg("--camera")
        .arg(&cam)
        .arg("--markers")
        .arg(&markers)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The LiDAR while the sim runs: the driver starts it and reads whole revolutions.
    let link = dir.join("lidar");
    let t0 = Instant::now();
    while !link.exists() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut x4 = X4::open(link.to_str().unwrap()).expect("the sim's X4 pseudo-terminal opens");
    x4.start().unwrap();
    let mut fits = Vec::new();
    let t1 = Instant::now();
    while fits.len() < 4 && t1.elapsed() < Duration::from_secs(4) {
        if let Some(scan) = x4.next_scan(Duration::from_millis(300)).unwrap()
            && let Some(f) = fit_wall(&scan, &FitParams::default())
        {
            fits.push(f);
        }
    }
    x4.stop().unwrap();
    let out = sim.wait_with_output().unwrap();
    let err = common::stderr(&out);
    assert!(out.status.success(), "sim failed: {err}");
    assert!(fits.len() >= 4, "{} wall fits from the LiDAR: {err}", fits.len());
    // The drone stands facing the wall 1.8 m out; the LiDAR is on its centre line.
    for f in &fits {
        assert!((f.distance - 1.8).abs() < 0.005, "LiDAR distance {}", f.distance);
        assert!(f.yaw.abs() < 0.2f64.to_radians(), "LiDAR yaw {}", f.yaw);
    }
    assert_eq!(x4.stats().bad_packets, 0);
    assert!(err.contains("LiDAR revolutions"), "{err}");

    // The morning's calibration from the photo, as the crew runs it.
    let camera_json = tmp.path().join("camera.json");
    let out = common::run(
        env!("CARGO_BIN_EXE_calibrate"),
        &[
            "--image",
            dir.join("calibration.png").to_str().unwrap(),
            "--markers",
            dir.join("markers.txt").to_str().unwrap(),
            "--intrinsics",
            dir.join("intrinsics.json").to_str().unwrap(),
            "-o",
            camera_json.to_str().unwrap(),
        ],
        b"",
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    let got = CameraFile::from_json(&std::fs::read_to_string(&camera_json).unwrap()).unwrap();
    let truth =
        CameraFile::from_json(&std::fs::read_to_string(dir.join("camera-truth.json")).unwrap()).unwrap();
    let e = (0..3)
        .map(|i| (got.position[i] - truth.position[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        e < 0.01,
        "calibrated camera {:?} vs {:?}",
        got.position,
        truth.position
    );

    // The frames through track with that calibration: the drone where it stands.
    let frames: Vec<_> = std::fs::read_dir(dir.join("frames")).unwrap().collect();
    assert!(frames.len() >= 100, "{} frames kept", frames.len());
    let out = common::run(
        env!("CARGO_BIN_EXE_track"),
        &[
            "--camera",
            camera_json.to_str().unwrap(),
            "--frames",
            dir.join("frames").to_str().unwrap(),
            "--standoff",
            "1.8",
            "--led-offset",
            "0,0.1,0.25",
        ],
        b"",
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    assert_eq!(
        fixes_where_it_stands(&out.stdout),
        frames.len(),
        "a fix from every frame: {}",
        common::stderr(&out)
    );
}

/// Checks each fix `track` printed: the drone where it stands (1.5 m along, on the ground),
/// stamped on the ground station's clock (Unix time), in capture order. Returns their number.
fn fixes_where_it_stands(stdout: &[u8]) -> usize {
    let mut last_t = 0.0;
    let mut n = 0;
    for line in std::str::from_utf8(stdout).unwrap().lines() {
        let f: serde_json::Value = serde_json::from_str(line).unwrap();
        let (t, x, y) = (
            f["t"].as_f64().unwrap(),
            f["x"].as_f64().unwrap(),
            f["y"].as_f64().unwrap(),
        );
        assert!((x - 1.5).abs() < 0.005 && y.abs() < 0.005, "fix {x}, {y}");
        assert!(t > 1.7e9 && t > last_t, "t {t}");
        last_t = t;
        n += 1;
    }
    n
}

#[test]
fn track_reads_the_frames_sim_streams_on_its_socket() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sensors");
    let cam = camera_file(tmp.path());
    let sim = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "--listen",
            "udpin:127.0.0.1:0",
            "--uptime",
            "60",
            "--duration",
            "5",
        ])
        .args(["--start", "1.5,0,1.8", "--sensors", "real", "--camera-socket"])
        .arg("--sensors-dir")
        .arg(&dir)
        .arg("--camera")
        .arg(&cam)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // track starts beside it and waits for the socket; the stream's end (sim done) ends it.
    let track = Command::new(env!("CARGO_BIN_EXE_track"))
        .args(["--camera", cam.to_str().unwrap()])
        .arg("--frames-socket")
        .arg(dir.join("camera.sock"))
        .args(["--standoff", "1.8", "--led-offset", "0,0.1,0.25", "--watch", "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let sim_out = sim.wait_with_output().unwrap();
    let sim_err = common::stderr(&sim_out);
    assert!(sim_out.status.success(), "sim failed: {sim_err}");
    let out = track.wait_with_output().unwrap();
    let err = common::stderr(&out);
    assert!(out.status.success(), "track failed: {err}");
    assert!(
        sim_err.contains("frames offered on the socket") && sim_err.contains("camera.sock: 1 reader(s)"),
        "{sim_err}"
    );
    assert!(
        !dir.join("camera.sock").exists(),
        "the socket is removed at the end"
    );
    assert!(
        !dir.join("frames").exists(),
        "no frames/ folder for a reader to wait on"
    );
    // 5 s at 60 Hz, less the camera's 2% dropouts and what came before track connected.
    let n = fixes_where_it_stands(&out.stdout);
    assert!(n >= 150, "{n} fixes: {err}");
    assert!(err.contains("0 bad frames"), "{err}");
}

#[test]
fn bad_sensor_settings_are_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    let ds = d.to_str().unwrap();
    let missing = tmp.path().join("nope.json");
    let missing = missing.to_str().unwrap();
    // (the flags beyond --sensors real, what the message says)
    let cases: [(&[&str], &str); 3] = [
        (
            &["--camera-at", "3,1.5,0"],
            "--camera-at 3,1.5,0: the camera must stand in front of the wall",
        ),
        (&["--frame-drop", "1"], "--frame-drop"),
        // A camera file that is not there is bad input, as every input file (exit 2).
        (&["--camera", missing], "nope.json"),
    ];
    for (extra, want) in cases {
        let mut args = vec![
            "--listen",
            "udpin:127.0.0.1:0",
            "--sensors",
            "real",
            "--sensors-dir",
            ds,
        ];
        args.extend_from_slice(extra);
        common::refuses("sim", env!("CARGO_BIN_EXE_sim"), &args, b"", 2, want);
        assert!(!d.join("frames").exists(), "nothing written after a refusal");
    }
    // The folder itself: a file in its place, or in a folder that does not exist, is refused
    // by its flag's name before the run (it listened first, then failed on the file system).
    let file = tmp.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let nowhere = tmp.path().join("no/such/sensors");
    let file_s = file.to_str().unwrap();
    let nowhere_s = nowhere.to_str().unwrap();
    for (dir, want) in [
        (file_s, format!("--sensors-dir {file_s}: is a file, not a folder")),
        (nowhere_s, format!("--sensors-dir {nowhere_s}: the folder")),
    ] {
        let args = [
            "--listen",
            "udpin:127.0.0.1:0",
            "--sensors",
            "real",
            "--sensors-dir",
            dir,
        ];
        common::refuses("sim", env!("CARGO_BIN_EXE_sim"), &args, b"", 2, &want);
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
}
