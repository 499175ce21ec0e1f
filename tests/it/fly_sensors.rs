//! `fly --sensors real` end to end, closed loop: `sim --sensors real` renders the camera and the
//! LiDAR, `calibrate` calibrates from its photo, `track` follows its frames and sends signed
//! fixes to `fly`, and `fly` flies on them and its LiDAR instead of the autopilot's estimate.

use crate::common;

use muralist::doc::paint_log::read_log;
use muralist::fly::run::testing::{path, plan};
use muralist::vision::camera::Pose;
use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Kill(Child);

impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A small camera 5 m out, seeing the flight.
fn camera_file(dir: &Path) -> std::path::PathBuf {
    common::camera_file(dir, Pose::looking([1.8, 0.8, 5.0], [0.0, 0.4, -5.0]))
}

#[test]
fn fly_paints_on_track_and_the_lidar_closed_loop() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let sensors = dir.join("sensors");
    let markers = dir.join("wall-markers.txt");
    std::fs::write(
        &markers,
        "0 0.2 0.3 0.25\n7 3.4 0.3 0.25\n21 0.2 2.4 0.25\n33 3.4 2.4 0.25\n",
    )
    .unwrap();
    let key = dir.join("fix.key");
    std::fs::write(&key, [42u8; 32]).unwrap();
    let doc = plan(vec![path("line", vec![[1.0, 1.2], [2.6, 1.2]], 0.5, 0.15)]);
    let plan_file = dir.join("plan.json");
    std::fs::write(&plan_file, muralist::doc::write_string(&doc)).unwrap();
    // The vehicle.
    let mut sim = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "--listen",
            "udpin:127.0.0.1:0",
            "--speedup",
            "2",
            "--uptime",
            "60",
        ])
        .args([
            "--start",
            "2,0,2",
            "--color",
            "#d03020",
            "--duration",
            "600",
            "--exit-on-disarm",
        ])
        .args(["--valve-latency", "0.15,0.15", "--paint-rate", "200"])
        .args(["--sensors", "real", "--camera-fps", "30"])
        .arg("--sensors-dir")
        .arg(&sensors)
        .arg("--camera")
        .arg(camera_file(dir))
        .arg("--markers")
        .arg(&markers)
        .arg("--paint-log")
        .arg(dir.join("paint.jsonl"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = sim.stderr.take().unwrap();
    let mut line = Vec::new();
    let mut b = [0u8; 1];
    while err.read(&mut b).map(|n| n == 1).unwrap_or(false) && b[0] != b'\n' {
        line.push(b[0]);
    }
    let sim_port = String::from_utf8_lossy(&line)
        .trim()
        .rsplit(':')
        .next()
        .unwrap()
        .to_string();
    let sim_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let sim = Kill(sim);
    let t0 = Instant::now();
    while !sensors.join("lidar").exists() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(50));
    }
    // The morning's calibration.
    let camera = dir.join("camera.json");
    let out = common::run(
        env!("CARGO_BIN_EXE_calibrate"),
        &[
            "--image",
            sensors.join("calibration.png").to_str().unwrap(),
            "--markers",
            sensors.join("markers.txt").to_str().unwrap(),
            "--intrinsics",
            sensors.join("intrinsics.json").to_str().unwrap(),
            "-o",
            camera.to_str().unwrap(),
        ],
        b"",
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    // The ground station.
    let fixes = free_port();
    let track = Command::new(env!("CARGO_BIN_EXE_track"))
        .arg("--camera")
        .arg(&camera)
        .arg("--frames")
        .arg(sensors.join("frames"))
        .args(["--watch", "20", "--led-offset", "0,0.1,0.25", "--standoff", "2"])
        .args(["--send", &format!("127.0.0.1:{fixes}")])
        .arg("--key")
        .arg(&key)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let track = Kill(track);
    // The drone's companion, on its own sensors.
    let fly = Command::new(env!("CARGO_BIN_EXE_fly"))
        .arg(&plan_file)
        .args([
            "--connect",
            &format!("udpout:127.0.0.1:{sim_port}"),
            "--yes",
            "--no-log",
            // What this test checks is the closed loop on the real chain, not the stale-position
            // policy (tests/it/fly.rs has that): three processes rendering, detecting and flying
            // on a loaded 2-core CI machine, at --speedup 2, once starved track for 0.15 s of
            // wall clock (0.3 s of vehicle time, the default) and fly landed.
            "--stale-after",
            "1.0",
            "--stale-land-after",
            "30",
        ])
        .arg("--state")
        .arg(dir.join("state.json"))
        .args(["--sensors", "real", "--fixes", &format!("127.0.0.1:{fixes}")])
        .args(["--led-offset", "0,0.1,0.25"])
        .arg("--lidar")
        .arg(sensors.join("lidar"))
        .arg("--key")
        .arg(&key)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // fly waits for a vehicle that stopped answering (as it must in the air): a run that has
    // not ended in 5 minutes is killed and fails here instead of holding CI.
    let (code, fly_err) = common::Watched::new(fly)
        .wait_at_most(300)
        .unwrap_or_else(|e| panic!("fly {e}"));
    // Let the sim see the disarm and write its outputs.
    let mut sim = sim;
    let end = Instant::now() + Duration::from_secs(20);
    while sim.0.try_wait().unwrap().is_none() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut track = track;
    let _ = Command::new("kill")
        .args(["-INT", &track.0.id().to_string()])
        .status();
    let mut track_err = String::new();
    if let Some(mut e) = track.0.stderr.take() {
        let _ = e.read_to_string(&mut track_err);
    }
    drop(track);
    let sim_err_text = if sim.0.try_wait().unwrap().is_some() {
        sim_err.join().unwrap()
    } else {
        String::from("(still running)")
    };
    assert_eq!(
        code,
        Some(0),
        "fly:\n{fly_err}\nsim:\n{sim_err_text}\ntrack:\n{track_err}"
    );
    assert!(fly_err.contains("fused"), "{fly_err}");
    let paint = read_log(&std::fs::read_to_string(dir.join("paint.jsonl")).unwrap()).unwrap();
    let rep = muralist::score::score(&doc, &paint, &muralist::score::Options::default()).unwrap();
    eprintln!("{}", rep.table());
    assert!(rep.coverage > 0.95, "{}\n{fly_err}", rep.table());
    assert!(rep.cross_track.rms < 0.01, "{}\n{fly_err}", rep.table());
}
