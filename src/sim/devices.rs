//! What the real sensors would give, rendered from the simulated world (`sim --sensors real`):
//! the ground camera's IR frames, the onboard YDLidar X4's byte stream on a pseudo-terminal, and
//! the morning's calibration photo of the wall's ArUco markers.
//!
//! Everything goes into one folder (`--sensors-dir`), laid out for the crew's own tools:
//!
//! | file | for | what |
//! |---|---|---|
//! | `calibration.png` | `calibrate --image` | the wall and its markers seen by the true camera |
//! | `markers.txt` | `calibrate --markers` | the markers' ids, centres and sides (`ID X Y SIZE`) |
//! | `intrinsics.json` | `calibrate --intrinsics` | the camera's intrinsics, as a lab calibration gives them |
//! | `camera-truth.json` | tests | the true camera (camera.json's format) |
//! | `frames/` | `track --frames DIR --watch S` | IR frames, PGM with a `# t=` capture time |
//! | `lidar` | `fly`'s LiDAR port | a symlink to the pseudo-terminal the emulated X4 talks on |
//!
//! The camera: frames at [`Options::fps`] (60 Hz) of the three LEDs at their true places (the
//! drone's pose, attitude included, and the LEDs' body offsets) through the true camera model,
//! with motion blur, optical blur, noise, sunlight glints, an optional window reflection, a
//! fraction of dropped frames, written [`Options::latency`] after capture (exposure, read-out,
//! transfer), atomically (a hidden temporary renamed), the last [`Options::keep`] kept. Each
//! frame's `# t=` is its capture time on the ground station's clock: Unix time, as a real
//! capture program stamps it ([`Clock`] maps the simulated time to it).
//!
//! The LiDAR: an X4 on a pseudo-terminal. It answers the start command (`A5 60`) with the X4's
//! response header and then sends a revolution of a brick wall with joints and clutter
//! ([`crate::lidar::render::BrickWall`]) every `1 / lidar_rate` s until the stop command
//! (`A5 65`), as the device does. The scan plane is the drone's heading (its roll and pitch do not
//! tilt it: the renderer is 2D).

use super::Sim;
use super::rng::Noise;
use crate::error::{Error, Result};
use crate::lidar::protocol::{CMD_START, CMD_STOP, START_RESPONSE};
use crate::lidar::render::{BrickWall, LidarPose};
use crate::vision::calibrate::CameraFile;
use crate::vision::camera::{Camera, Intrinsics, Pose};
use crate::vision::gray::Gray;
use crate::vision::render::{Degrade, IrScene, IrStream, WallMarker, marker_photo};
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The sensors' settings.
#[derive(Debug, Clone)]
pub struct Options {
    /// The folder everything goes into.
    pub dir: PathBuf,
    /// The true ground camera (pose in the wall frame and intrinsics).
    pub camera: Camera,
    /// The ArUco markers on the wall, for the calibration photo.
    pub markers: Vec<WallMarker>,
    /// Camera frames per second.
    pub fps: f64,
    /// From capture to the frame in the folder, s.
    pub latency: f64,
    /// Fraction of frames the camera drops (0-1).
    pub drop: f64,
    /// Frames kept in the folder (older ones are deleted).
    pub keep: usize,
    /// Stream the frames on the Unix socket `camera.sock` in the folder instead of writing
    /// them into `frames/` (`track --frames-socket`).
    pub socket: bool,
    /// The IR scene's light: background, sunlight gradient, glints, reflection, LED spot (its
    /// `leds`, `velocity` and `on` are set from the drone each frame).
    pub scene: IrScene,
    /// Optical blur and sensor noise of the frames.
    pub degrade: Degrade,
    /// The LEDs' offsets from the centre of mass, body frame `[forward, right, up]` metres.
    pub leds: [[f64; 3]; 3],
    /// The LiDAR's offset from the centre of mass, body frame `[forward, right, up]` metres.
    pub lidar_offset: [f64; 3],
    /// The brick wall the LiDAR sees.
    pub wall: BrickWall,
    /// LiDAR revolutions per second.
    pub lidar_rate: f64,
    /// Give the LiDAR on a pseudo-terminal (false: camera and photo only).
    pub lidar: bool,
    /// Seed of the sensors' random draws.
    pub seed: u64,
}

/// Where the default ground camera stands: wall frame X,Y,D metres (`--camera-at`).
pub const DEFAULT_CAMERA_AT: [f64; 3] = [3.0, 1.5, 10.0];

/// The wall point the default ground camera looks at, X,Y metres (`--camera-look-at`).
pub const DEFAULT_CAMERA_LOOK_AT: [f64; 2] = [3.0, 2.5];

/// The camera standing at `at` (wall frame X,Y,D) looking at the wall point `look_at`.
pub fn camera_pose(at: [f64; 3], look_at: [f64; 2]) -> Pose {
    let [x, y, d] = at;
    Pose::looking(at, [look_at[0] - x, look_at[1] - y, -d])
}

/// The default ground camera: 1280 x 1024 pixels, 1000 px focal length (65 x 54 degrees), on a
/// tripod 10 m from the wall, 1.5 m up, looking at the wall at x = 3 m, y = 2.5 m.
pub fn default_camera() -> Camera {
    Camera {
        k: Intrinsics {
            fx: 1000.0,
            fy: 1000.0,
            cx: 639.5,
            cy: 511.5,
            dist: vec![-0.06, 0.02, 0.0, 0.0, 0.0],
            width: 1280,
            height: 1024,
        },
        pose: camera_pose(DEFAULT_CAMERA_AT, DEFAULT_CAMERA_LOOK_AT),
    }
}

/// The default markers: four 0.3 m markers at the corners of a 6 x 5 m area of the wall.
pub fn default_markers() -> Vec<WallMarker> {
    [(0, 0.2, 0.3), (7, 5.8, 0.3), (21, 0.2, 5.0), (33, 5.8, 5.0)]
        .into_iter()
        .map(|(id, x, y)| WallMarker {
            id,
            centre: [x, y],
            size: 0.3,
        })
        .collect()
}

/// The seed drone's LiDAR: 0.12 m above the centre of mass, body frame `[forward, right, up]`
/// metres (`fusion::sensors::Config::lidar_offset` by default).
pub const SEED_LIDAR_OFFSET: [f64; 3] = [0.0, 0.0, 0.12];

/// The seed drone's LEDs: three in a row across its back, 0.15 m apart, 0.25 m behind and 0.1 m
/// above the centre of mass (`track --led-offset 0,0.1,0.25` when it faces the wall).
pub const SEED_LEDS: [[f64; 3]; 3] = [[-0.25, -0.15, 0.1], [-0.25, 0.0, 0.1], [-0.25, 0.15, 0.1]];

impl Options {
    /// The defaults, writing into `dir`.
    pub fn new(dir: PathBuf) -> Options {
        Options {
            dir,
            camera: default_camera(),
            markers: default_markers(),
            fps: 60.0,
            latency: 0.03,
            drop: 0.02,
            keep: 120,
            socket: false,
            scene: IrScene {
                // A 5 W LED at 10 m: a small, saturated spot.
                led_sigma: 1.2,
                ..IrScene::default()
            },
            degrade: Degrade {
                blur: 0.6,
                noise: 2.0,
                seed: 1,
            },
            leds: SEED_LEDS,
            lidar_offset: SEED_LIDAR_OFFSET,
            wall: BrickWall::default(),
            lidar_rate: 7.0,
            lidar: true,
            seed: 1,
        }
    }

    /// Refuses settings that cannot work, naming the flag.
    pub fn check(&self) -> Result<()> {
        let bad = |f: &str, what: &str| Err(Error::Usage(format!("--{f} {what}")));
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 1000.0) {
            return bad("camera-fps", "must be a number of frames per second, 0-1000");
        }
        if !(self.latency.is_finite() && (0.0..=1.0).contains(&self.latency)) {
            return bad("camera-latency", "must be 0-1 s");
        }
        if !(0.0..1.0).contains(&self.drop) {
            return bad("frame-drop", "must be a fraction 0 to below 1");
        }
        // Bounded by design: each glint is drawn in every frame (1e9 allocated 32 GB).
        if self.scene.glints > MAX_GLINTS {
            return bad(
                "glints",
                &format!("{} is more than {MAX_GLINTS}", self.scene.glints),
            );
        }
        self.camera.k.check()?;
        let (w, h) = (self.camera.k.width as usize, self.camera.k.height as usize);
        if w > crate::vision::gray::MAX_SIDE || h > crate::vision::gray::MAX_SIDE || w * h > 16 << 20 {
            return Err(Error::Usage(format!(
                "--camera: a {w}x{h} pixel camera is too large to simulate (at most 16 megapixels)"
            )));
        }
        Ok(())
    }
}

/// Which estimate the drone flies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[allow(missing_docs)]
pub enum SensorMode {
    // (Plain comments: documented variants would switch clap's help to its long layout.)
    // The sim's ideal position sensor only (nothing rendered).
    Ideal,
    // Also render the real sensors into `--sensors-dir` for `calibrate`, `track` and `fly`.
    Real,
}

/// Most sunlight glints in a frame (`--glints`).
pub const MAX_GLINTS: usize = 1000;

/// The sensors' defaults, the one place they are written (the flags show them).
fn d() -> Options {
    Options::new(PathBuf::new())
}

/// `sim`'s flags for the real sensors (flattened into its arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct SensorArgs {
    /// `real`: render the ground camera's IR frames, the X4 LiDAR's byte stream on a
    /// pseudo-terminal and a calibration photo into --sensors-dir (docs/tools/sim.md).
    #[arg(long, value_enum, value_name = "MODE", default_value = "ideal")]
    pub sensors: SensorMode,
    /// Folder for the real sensors: calibration.png, markers.txt, intrinsics.json,
    /// camera-truth.json, frames/, lidar (a link to the pseudo-terminal).
    #[arg(long, value_name = "DIR", default_value = "sensors")]
    pub sensors_dir: PathBuf,
    /// The true ground camera, camera.json's format (default: 1280x1024, 1000 px focal length,
    /// at --camera-at looking at --camera-look-at).
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Where the default camera stands, wall frame X,Y,D metres.
    #[arg(long, value_name = "X,Y,D", default_value = crate::args::list(&DEFAULT_CAMERA_AT), value_parser = crate::args::Numbers::<3>, allow_hyphen_values = true)]
    pub camera_at: [f64; 3],
    /// The wall point the default camera looks at, X,Y metres.
    #[arg(long, value_name = "X,Y", default_value = crate::args::list(&DEFAULT_CAMERA_LOOK_AT), value_parser = crate::args::Numbers::<2>, allow_hyphen_values = true)]
    pub camera_look_at: [f64; 2],
    /// The ArUco markers on the wall, `ID X Y SIZE` a line, metres (default: ids 0, 7, 21, 33,
    /// 0.3 m, at x 0.2 and 5.8, y 0.3 and 5.0).
    #[arg(long, value_name = "FILE")]
    pub markers: Option<PathBuf>,
    /// Camera frame rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = d().fps, value_parser = crate::args::positive)]
    pub camera_fps: f64,
    /// Camera latency from capture to the frame in the folder, seconds.
    #[arg(long, value_name = "S", default_value_t = d().latency, value_parser = crate::args::seconds)]
    pub camera_latency: f64,
    /// Fraction of camera frames dropped, 0-1.
    #[arg(long, value_name = "FRACTION", default_value_t = d().drop)]
    pub frame_drop: f64,
    /// Stream the IR frames on the Unix socket camera.sock in --sensors-dir (for `track
    /// --frames-socket`) instead of writing them into frames/.
    #[arg(long)]
    pub camera_socket: bool,
    /// Sunlight glints on the wall in the IR frames (at most 1000).
    #[arg(long, value_name = "N", default_value_t = d().scene.glints)]
    pub glints: usize,
    /// A window reflects the LEDs at this fraction of their brightness, 0-1 (default none).
    #[arg(long, value_name = "FRACTION")]
    pub reflection: Option<f64>,
    /// Fraction of LiDAR returns that are clutter (dust, a person, multipath), 0-1.
    #[arg(long, value_name = "FRACTION", default_value_t = d().wall.clutter)]
    pub lidar_clutter: f64,
}

impl SensorArgs {
    /// The sensors' options, `None` for `--sensors ideal`; `read` reads a named file.
    pub fn options(&self, seed: u64, read: &dyn Fn(&Path) -> Result<String>) -> Result<Option<Options>> {
        if self.sensors == SensorMode::Ideal {
            return Ok(None);
        }
        // Checked before the run, as the other outputs are: the folder is made if missing, in
        // a folder that exists.
        let dir = &self.sensors_dir;
        if dir.exists() && !dir.is_dir() {
            return Err(Error::Usage(format!(
                "--sensors-dir {}: is a file, not a folder",
                dir.display()
            )));
        }
        if let Some(parent) = dir.parent().filter(|d| !d.as_os_str().is_empty())
            && !parent.is_dir()
        {
            return Err(Error::Usage(format!(
                "--sensors-dir {}: the folder {} does not exist",
                dir.display(),
                parent.display()
            )));
        }
        let mut o = Options::new(self.sensors_dir.clone());
        o.seed = seed;
        o.degrade.seed = seed;
        if let Some(f) = &self.camera {
            o.camera = CameraFile::from_json(&read(f)?)
                .map_err(|e| e.in_file(&f.display().to_string()))?
                .camera();
        } else {
            let [x, y, d] = self.camera_at;
            if d.is_nan() || d <= 0.3 {
                return Err(Error::Usage(format!(
                    "--camera-at {x},{y},{d}: the camera must stand in front of the wall (D > 0.3 m)"
                )));
            }
            o.camera.pose = camera_pose(self.camera_at, self.camera_look_at);
        }
        if let Some(f) = &self.markers {
            o.markers = crate::vision::calibrate::parse_markers(&read(f)?)
                .map_err(|e| e.in_file(&f.display().to_string()))?;
        }
        o.fps = self.camera_fps;
        o.latency = self.camera_latency;
        o.drop = self.frame_drop;
        o.socket = self.camera_socket;
        o.scene.glints = self.glints;
        if let Some(r) = self.reflection
            && !(0.0..=1.0).contains(&r)
        {
            return Err(Error::Usage(format!("--reflection {r}: a fraction 0-1")));
        }
        o.scene.reflection = self.reflection;
        if !(0.0..=1.0).contains(&self.lidar_clutter) {
            return Err(Error::Usage(format!(
                "--lidar-clutter {}: a fraction 0-1",
                self.lidar_clutter
            )));
        }
        o.wall.clutter = self.lidar_clutter;
        o.check()?;
        Ok(Some(o))
    }
}

/// Maps the simulated time to the ground station's clock (Unix time, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// Simulated time at `unix0`, s.
    pub t0: f64,
    /// Unix time at `t0`, s.
    pub unix0: f64,
    /// Simulated seconds per wall second.
    pub speedup: f64,
}

impl Clock {
    /// The Unix time of simulated time `t`.
    pub fn unix(&self, t: f64) -> f64 {
        self.unix0 + (t - self.t0) / self.speedup
    }
}

/// What the sensors did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Frames written.
    pub frames: u64,
    /// Frames dropped on purpose (the camera's dropouts).
    pub dropped: u64,
    /// LiDAR revolutions sent.
    pub revolutions: u64,
    /// LiDAR bytes that found the pseudo-terminal full (nobody reading) and were lost.
    pub lidar_lost_bytes: u64,
    /// Files that could not be written.
    pub write_errors: u64,
    /// The first write error.
    pub first_error: Option<String>,
}

/// An emulated X4 on a pseudo-terminal.
struct X4Pty {
    master: serialport::TTYPort,
    _slave: serialport::TTYPort,
    link: PathBuf,
    running: bool,
    next: f64,
    cmd: Vec<u8>,
}

/// The sensors, advanced with the simulation.
pub struct Devices {
    /// Settings.
    pub opts: Options,
    clock: Clock,
    cam: SimCamera,
    noise: Noise,
    index: u64,
    written: VecDeque<PathBuf>,
    lidar: Option<X4Pty>,
    /// The frames' socket (`Options::socket`).
    server: Option<crate::vision::capture::FrameServer>,
    /// What happened.
    pub stats: Stats,
}

impl std::fmt::Debug for Devices {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Devices")
            .field("dir", &self.opts.dir)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// The rotation of a body-frame offset `[forward, right, up]` into the wall frame for a body
/// at `roll`, `pitch` and wall heading `yaw` (as [`super::physics::thrust_vector`]).
pub fn body_to_wall(v: [f64; 3], roll: f64, pitch: f64, yaw: f64) -> [f64; 3] {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (f, r, d) = (v[0], v[1], -v[2]);
    // Rx(roll), then Ry(pitch): body to the heading frame (forward, right, down).
    let (a1, a2) = (cr * r - sr * d, sr * r + cr * d);
    let fwd = cp * f + sp * a2;
    let right = a1;
    let down = -sp * f + cp * a2;
    let (s, c) = yaw.sin_cos();
    [fwd * c - right * s, -down, fwd * s + right * c]
}

fn markers_text(markers: &[WallMarker]) -> String {
    let mut s = String::from("# id  x  y  size (metres, wall frame): written by sim --sensors real\n");
    for m in markers {
        s.push_str(&format!(
            "{} {:.4} {:.4} {:.4}\n",
            m.id, m.centre[0], m.centre[1], m.size
        ));
    }
    s
}

impl Devices {
    /// Prepares the folder: the calibration photo, the markers and intrinsics files, the true
    /// camera, an empty `frames/` (unless the frames go to the socket), and (with `opts.lidar`)
    /// the X4's pseudo-terminal linked at `lidar`.
    pub fn new(opts: Options, clock: Clock, t: f64) -> Result<Devices> {
        opts.check()?;
        let dir = &opts.dir;
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        // Frames of an earlier run would confuse `track` (and, in socket mode, a reader of
        // the folder that would see no new frame).
        if let Ok(rd) = std::fs::read_dir(dir.join("frames")) {
            for e in rd.flatten() {
                let _ = std::fs::remove_file(e.path());
            }
        }
        if opts.socket {
            let _ = std::fs::remove_dir(dir.join("frames"));
        } else {
            std::fs::create_dir_all(dir.join("frames")).map_err(|e| Error::io(dir, e))?;
        }
        let photo = marker_photo(
            &opts.camera,
            &opts.markers,
            Degrade {
                seed: opts.seed,
                ..Degrade::default()
            },
        );
        crate::atomic::write_atomic(&dir.join("calibration.png"), &photo.to_png()?)?;
        crate::atomic::write_atomic(&dir.join("markers.txt"), markers_text(&opts.markers).as_bytes())?;
        let k = serde_json::to_string_pretty(&opts.camera.k).expect("intrinsics serialise") + "\n";
        crate::atomic::write_atomic(&dir.join("intrinsics.json"), k.as_bytes())?;
        let truth = CameraFile::exact(&opts.camera);
        crate::atomic::write_atomic(&dir.join("camera-truth.json"), truth.to_json().as_bytes())?;
        let lidar = if opts.lidar {
            Some(open_pty(&dir.join("lidar"))?)
        } else {
            None
        };
        let server = if opts.socket {
            Some(crate::vision::capture::FrameServer::bind(
                &dir.join("camera.sock"),
            )?)
        } else {
            None
        };
        Ok(Devices {
            server,
            cam: SimCamera::new(&opts, t),
            noise: Noise::new(opts.seed ^ 0xC0FF_EE00),
            clock,
            index: 0,
            written: VecDeque::new(),
            lidar,
            stats: Stats::default(),
            opts,
        })
    }

    /// [`Devices::new`] for a run starting now on the wall clock (the frames stamped in Unix
    /// time), at `speedup` simulated seconds per second.
    pub fn start(opts: Options, sim: &Sim, speedup: f64) -> Result<Devices> {
        let clock = |unix0| Clock {
            t0: sim.t,
            unix0,
            speedup,
        };
        let mut d = Devices::new(opts, clock(0.0), sim.t)?;
        // The clock starts when the run does, after the photo is rendered.
        d.clock = clock(crate::fixlink::now());
        Ok(d)
    }

    /// One line for the operator: where the sensors are.
    pub fn describe(&self) -> String {
        let o = &self.opts;
        let p = o.camera.pose.position();
        let mut s = format!(
            "sensors in {}: calibration.png, markers.txt, intrinsics.json; IR frames {}x{} at {} Hz {} (camera at {:.2},{:.2},{:.2} m)",
            o.dir.display(),
            o.camera.k.width,
            o.camera.k.height,
            o.fps,
            if o.socket {
                "on the socket camera.sock"
            } else {
                "in frames/"
            },
            p[0],
            p[1],
            p[2]
        );
        if let Some(dev) = self.lidar_device() {
            s.push_str(&format!(
                "; X4 LiDAR on {dev} (linked as {})",
                o.dir.join("lidar").display()
            ));
        }
        s
    }

    /// One line for the operator: what the sensors did.
    pub fn summary(&self) -> String {
        let st = &self.stats;
        let mut s = format!(
            "sensors: {} frames {}, {} dropped; {} LiDAR revolutions ({} bytes lost to a full pseudo-terminal)",
            st.frames,
            if self.server.is_some() {
                "offered on the socket"
            } else {
                "written"
            },
            st.dropped,
            st.revolutions,
            st.lidar_lost_bytes
        );
        if let Some(srv) = &self.server {
            s.push_str(&format!(
                "; {}: {} reader(s), {} frames missed by a reader too slow for them",
                srv.path().display(),
                srv.connected,
                srv.dropped
            ));
        }
        if let Some(e) = &st.first_error {
            s.push_str(&format!(
                "; {} frames not written, the first: {e}",
                st.write_errors
            ));
        }
        s
    }

    /// The pseudo-terminal's device path (what `lidar` links to).
    pub fn lidar_device(&self) -> Option<String> {
        self.lidar.as_ref().and_then(|l| l.master_name())
    }

    /// Where the LEDs are now, wall frame.
    pub fn led_positions(&self, sim: &Sim) -> Vec<[f64; 3]> {
        led_positions(&self.opts.leds, sim)
    }

    /// Where the LiDAR is now.
    pub fn lidar_pose(&self, sim: &Sim) -> LidarPose {
        lidar_pose(self.opts.lidar_offset, sim)
    }

    /// Advances the sensors to the simulation's time: captures the frames due, writes those
    /// whose latency has passed, serves the LiDAR.
    pub fn step(&mut self, sim: &Sim) {
        for (at, img) in self.cam.step(sim) {
            let stamp = self.clock.unix(at);
            self.write_frame(&img, stamp);
        }
        self.stats.dropped = self.cam.dropped;
        self.serve_lidar(sim);
    }

    fn write_frame(&mut self, img: &Gray, stamp: f64) {
        if let Some(server) = self.server.as_mut() {
            server.send(img, stamp);
            self.stats.frames += 1;
            return;
        }
        let dir = self.opts.dir.join("frames");
        let name = format!("f{:09}.pgm", self.index);
        self.index += 1;
        let path = dir.join(&name);
        let tmp = dir.join(format!(".{name}.tmp"));
        let r = std::fs::write(&tmp, img.to_pgm(Some(stamp))).and_then(|_| std::fs::rename(&tmp, &path));
        match r {
            Ok(()) => {
                self.stats.frames += 1;
                self.written.push_back(path);
                while self.written.len() > self.opts.keep.max(1) {
                    if let Some(old) = self.written.pop_front() {
                        let _ = std::fs::remove_file(old);
                    }
                }
            }
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                self.stats.write_errors += 1;
                if self.stats.first_error.is_none() {
                    self.stats.first_error = Some(format!("{}: {e}", path.display()));
                }
            }
        }
    }

    fn serve_lidar(&mut self, sim: &Sim) {
        let Some(mut l) = self.lidar.take() else {
            return;
        };
        let mut buf = [0u8; 64];
        while let Ok(n) = l.master.read(&mut buf) {
            if n == 0 {
                break;
            }
            l.cmd.extend_from_slice(&buf[..n]);
        }
        // Commands: A5 60 start, A5 65 stop; anything else is ignored, as the device does.
        while let Some(i) = l.cmd.iter().position(|&b| b == 0xA5) {
            if l.cmd.len() < i + 2 {
                l.cmd.drain(..i);
                break;
            }
            let c = [l.cmd[i], l.cmd[i + 1]];
            l.cmd.drain(..i + 2);
            if c == CMD_START {
                l.running = true;
                l.next = sim.t;
                self.send(&mut l, &START_RESPONSE);
            } else if c == CMD_STOP {
                l.running = false;
            }
        }
        if l.cmd.len() > 16 && !l.cmd.contains(&0xA5) {
            l.cmd.clear();
        }
        if l.running && sim.t + 1e-9 >= l.next {
            l.next += 1.0 / self.opts.lidar_rate;
            let pose = self.lidar_pose(sim);
            let bytes = self.opts.wall.bytes(&pose, &mut self.noise);
            self.send(&mut l, &bytes);
            self.stats.revolutions += 1;
        }
        self.lidar = Some(l);
    }

    fn send(&mut self, l: &mut X4Pty, bytes: &[u8]) {
        let mut done = 0;
        while done < bytes.len() {
            match l.master.write(&bytes[done..]) {
                Ok(0) | Err(_) => break,
                Ok(n) => done += n,
            }
        }
        self.stats.lidar_lost_bytes += (bytes.len() - done) as u64;
    }
}

/// Where LEDs at body offsets `leds` are for the simulated drone now, wall frame.
pub fn led_positions(leds: &[[f64; 3]], sim: &Sim) -> Vec<[f64; 3]> {
    let b = &sim.body;
    leds.iter()
        .map(|o| {
            let v = body_to_wall(*o, b.roll, b.pitch, b.yaw);
            [b.pos[0] + v[0], b.pos[1] + v[1], b.pos[2] + v[2]]
        })
        .collect()
}

/// Where a LiDAR at body offset `offset` is for the simulated drone now.
pub fn lidar_pose(offset: [f64; 3], sim: &Sim) -> LidarPose {
    let b = &sim.body;
    let v = body_to_wall(offset, b.roll, b.pitch, b.yaw);
    LidarPose {
        x: b.pos[0] + v[0],
        y: b.pos[1] + v[1],
        d: b.pos[2] + v[2],
        yaw: crate::mav::frame::wrap(b.yaw + std::f64::consts::FRAC_PI_2),
        roll: b.roll,
        pitch: b.pitch,
    }
}

/// The ground camera on the simulated world: captures at the frame rate (dropping some), and
/// delivers each frame its latency later.
#[derive(Debug, Clone)]
pub struct SimCamera {
    camera: Camera,
    scene: IrScene,
    leds: [[f64; 3]; 3],
    fps: f64,
    latency: f64,
    drop: f64,
    stream: IrStream,
    noise: Noise,
    next: f64,
    pending: VecDeque<(f64, f64, Gray)>,
    /// Frames dropped.
    pub dropped: u64,
}

impl SimCamera {
    /// The camera of `opts`, first capturing at simulated time `t`.
    pub fn new(opts: &Options, t: f64) -> SimCamera {
        SimCamera {
            camera: opts.camera.clone(),
            scene: opts.scene.clone(),
            leds: opts.leds,
            fps: opts.fps,
            latency: opts.latency,
            drop: opts.drop,
            stream: IrStream::new(
                &opts.camera,
                Degrade {
                    seed: opts.seed,
                    ..opts.degrade
                },
            ),
            noise: Noise::new(opts.seed ^ 0xCA3E_7A00),
            next: t,
            pending: VecDeque::new(),
            dropped: 0,
        }
    }

    /// Captures the frames due at the simulation's time and returns those delivered by now,
    /// with their capture times (simulated), oldest first.
    pub fn step(&mut self, sim: &Sim) -> Vec<(f64, Gray)> {
        let t = sim.t;
        while self.next <= t + 1e-9 {
            let at = self.next;
            self.next += 1.0 / self.fps;
            if self.noise.uniform() < self.drop {
                self.dropped += 1;
                continue;
            }
            let scene = IrScene {
                leds: led_positions(&self.leds, sim),
                velocity: sim.body.vel,
                on: true,
                ..self.scene.clone()
            };
            let img = self.stream.frame(&self.camera, &scene);
            self.pending.push_back((at + self.latency, at, img));
        }
        let mut out = Vec::new();
        while self.pending.front().is_some_and(|p| p.0 <= t + 1e-9) {
            let (_, at, img) = self.pending.pop_front().expect("a pending frame");
            out.push((at, img));
        }
        out
    }
}

impl X4Pty {
    fn master_name(&self) -> Option<String> {
        std::fs::read_link(&self.link)
            .ok()
            .map(|p| p.display().to_string())
    }
}

impl Drop for X4Pty {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.link);
    }
}

/// Opens a pseudo-terminal pair and links `link` to its device.
fn open_pty(link: &Path) -> Result<X4Pty> {
    use serialport::SerialPort;
    let err = |e: serialport::Error| Error::Runtime(format!("cannot open a pseudo-terminal: {e}"));
    let (mut master, slave) = serialport::TTYPort::pair().map_err(err)?;
    master.set_timeout(std::time::Duration::ZERO).map_err(err)?;
    let name = slave
        .name()
        .ok_or_else(|| Error::Runtime("the pseudo-terminal has no name".into()))?;
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(&name, link).map_err(|e| Error::io(link, e))?;
    Ok(X4Pty {
        master,
        _slave: slave,
        link: link.to_path_buf(),
        running: false,
        next: 0.0,
        cmd: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::driver::X4;
    use crate::lidar::fit::{FitParams, fit_wall};
    use crate::sim::Config;
    use crate::vision::calibrate::{calibrate, parse_markers};
    use crate::vision::track::{Pattern, Tracker, TrackerConfig};

    fn hovering(dir: &Path, lidar: bool) -> (Sim, Devices) {
        let mut sim = Sim::new(Config::default());
        sim.body.pos = [2.5, 3.0, 0.55];
        sim.body.yaw = -std::f64::consts::FRAC_PI_2 + 0.02;
        let clock = Clock {
            t0: 0.0,
            unix0: 1.0e9,
            speedup: 1.0,
        };
        let dev = Devices::new(
            Options {
                lidar,
                ..Options::new(dir.to_path_buf())
            },
            clock,
            0.0,
        )
        .unwrap();
        (sim, dev)
    }

    #[test]
    fn body_offsets_turn_with_heading_and_attitude() {
        let facing = -std::f64::consts::FRAC_PI_2;
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(&b).all(|(p, q)| (p - q).abs() < 1e-12);
        // Facing the wall: forward is -d, right is +x, up is +y.
        assert!(close(
            body_to_wall([1.0, 0.0, 0.0], 0.0, 0.0, facing),
            [0.0, 0.0, -1.0]
        ));
        assert!(close(
            body_to_wall([0.0, 1.0, 0.0], 0.0, 0.0, facing),
            [1.0, 0.0, 0.0]
        ));
        assert!(close(
            body_to_wall([0.0, 0.0, 1.0], 0.0, 0.0, facing),
            [0.0, 1.0, 0.0]
        ));
        // The body's up axis is the thrust's direction.
        let (r, p, y) = (0.1, -0.2, 0.7);
        let up = body_to_wall([0.0, 0.0, 1.0], r, p, y);
        let thrust = super::super::physics::thrust_vector(r, p, y, 1.0);
        assert!(close(up, thrust), "{up:?} vs {thrust:?}");
    }

    #[test]
    fn the_calibration_photo_gives_the_true_camera() {
        let dir = tempfile::tempdir().unwrap();
        let (_, dev) = hovering(dir.path(), false);
        let (img, _) = Gray::read(&dir.path().join("calibration.png")).unwrap();
        let k = Intrinsics::from_json(&std::fs::read_to_string(dir.path().join("intrinsics.json")).unwrap())
            .unwrap();
        let markers =
            parse_markers(&std::fs::read_to_string(dir.path().join("markers.txt")).unwrap()).unwrap();
        assert_eq!(markers.len(), 4);
        let (cal, _) = calibrate(&img, &k, &markers).unwrap();
        let truth = dev.opts.camera.pose.position();
        let got = cal.camera.pose.position();
        let err = (0..3).map(|i| (got[i] - truth[i]).powi(2)).sum::<f64>().sqrt();
        assert!(err < 0.02, "camera {got:?} vs truth {truth:?}: {err} m");
        assert!(cal.rms_px < 0.2, "{} px", cal.rms_px);
    }

    #[test]
    fn the_frames_show_the_drone_where_it_is_late_and_stamped() {
        let dir = tempfile::tempdir().unwrap();
        let (mut sim, mut dev) = hovering(dir.path(), false);
        dev.opts.drop = 0.0;
        dev.opts.keep = 5;
        dev.cam = SimCamera::new(&dev.opts, 0.0);
        let mut tracker = Tracker::new(
            dev.opts.camera.clone(),
            TrackerConfig {
                pattern: Pattern {
                    spacing: 0.15,
                    ..Pattern::default()
                },
                standoff: sim.body.pos[2],
                led_offset: [0.0, 0.1, 0.25],
                ..TrackerConfig::default()
            },
        );
        // 0.2 s at 60 Hz, the drone still; the sim's physics are not stepped.
        let mut t = 0.0;
        while t < 0.2 {
            t += 0.005;
            sim.t = t;
            dev.step(&sim);
        }
        // Frames 0..=10 captured (0, 1/60, ... 0.1667), written 30 ms after capture: 0..=10.
        assert_eq!(dev.stats.frames, 11);
        let mut files: Vec<_> = std::fs::read_dir(dir.path().join("frames"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        assert_eq!(files.len(), 5, "the last 5 kept: {files:?}");
        let (img, stamp) = Gray::read(files.last().unwrap()).unwrap();
        assert!((stamp.unwrap() - (1.0e9 + 10.0 / 60.0)).abs() < 1e-5);
        let fix = tracker.process(&img, stamp.unwrap()).unwrap().unwrap().fix;
        let (x, y) = (sim.body.pos[0], sim.body.pos[1]);
        // The nose turned 0.02 rad towards +x: the middle LED, 0.25 m behind, moves 5 mm to -x.
        let expect_x = x - 0.25 * 0.02f64.sin();
        assert!((fix.x - expect_x).abs() < 0.004, "x {} vs {expect_x}", fix.x);
        assert!((fix.y - y).abs() < 0.004, "y {} vs {y}", fix.y);
    }

    #[test]
    fn the_lidar_talks_x4_on_a_pseudo_terminal() {
        let dir = tempfile::tempdir().unwrap();
        let (mut sim, mut dev) = hovering(dir.path(), true);
        let link = dir.path().join("lidar");
        assert!(link.exists(), "the pseudo-terminal is linked");
        let mut x4 = X4::open(link.to_str().unwrap()).unwrap();
        // Nothing until started.
        for _ in 0..40 {
            sim.t += 0.005;
            dev.step(&sim);
        }
        assert_eq!(dev.stats.revolutions, 0);
        x4.start().unwrap();
        let mut scans = Vec::new();
        for _ in 0..200 {
            sim.t += 0.005;
            dev.step(&sim);
            if let Some(s) = x4.next_scan(std::time::Duration::from_millis(1)).unwrap() {
                scans.push(s);
            }
        }
        // 1 s at 7 Hz: 7 revolutions sent; the scanner completes one when the next begins.
        assert_eq!(dev.stats.revolutions, 7);
        assert!(scans.len() >= 5, "{} scans", scans.len());
        let pose = dev.lidar_pose(&sim);
        let fit = fit_wall(scans.last().unwrap(), &FitParams::default()).unwrap();
        let truth = dev.opts.wall.truth_distance(&pose);
        assert!(
            (fit.distance - truth).abs() < 0.004,
            "{} vs {truth}",
            fit.distance
        );
        assert!(
            (fit.yaw - pose.yaw).abs() < 0.3f64.to_radians(),
            "{} vs {}",
            fit.yaw,
            pose.yaw
        );
        assert_eq!(x4.stats().bad_packets, 0);
        x4.stop().unwrap();
        for _ in 0..10 {
            sim.t += 0.005;
            dev.step(&sim);
        }
        let sent = dev.stats.revolutions;
        for _ in 0..100 {
            sim.t += 0.005;
            dev.step(&sim);
        }
        assert_eq!(dev.stats.revolutions, sent, "stopped");
        drop(dev);
        assert!(!link.exists(), "the link goes with the device");
    }
}
