//! The drone's own localisation, as `fly --sensors real` runs it: camera fixes from `track`
//! and the onboard LiDAR, fused, at the control rate (issue 12).
//!
//! - **Camera fixes** from `track` on the ground station: signed frames ([`crate::fixlink`]) over
//!   UDP (Wi-Fi; the companion listens) and, optionally, the same fixes through the backup radio
//!   on a serial port. Each link has its own [`Verifier`]: tampered, replayed and stale frames
//!   are rejected, counted, and warned in groups (at most one warning per link every 5 s).
//!   [`Links`] uses Wi-Fi while its fixes are fresh, the backup radio when they go stale, and
//!   Wi-Fi again once it has been fresh for a second; each switch is an event.
//! - **The LiDAR**: a YDLidar X4 on a serial port, read by a thread that fits the wall in each
//!   revolution ([`crate::lidar::fit`]): distance and yaw to the wall. The measured distance
//!   goes back to `track` (signed, kind Standoff) so that it intersects the camera's rays at
//!   the drone's true standoff.
//! - **Fusion** ([`Fusion`]): the estimate is carried forward with the autopilot's velocity
//!   and corrected by each measurement *at the time it was taken*, so the camera's 50-80 ms
//!   latency costs no lag.
//! - **To the autopilot**: the fused pose as VISION_POSITION_ESTIMATE (local NED; roll and
//!   pitch from the autopilot's ATTITUDE, yaw from the LiDAR once it has one) at 30 Hz, stamped
//!   in vehicle time, `reset_counter` bumped when the estimate jumps (a new calibration), as
//!   ArduPilot's ExternalNav expects it (EK3_SRC1_POSXY/VELXY/POSZ = 6, VISO_TYPE = 1;
//!   flight.md). `sim` accepts and ignores it.
//!
//! Clocks: a fix carries the ground station's capture time (Unix seconds: the ground station's
//! and the companion's clocks must agree, e.g. by NTP, as the 0.5 s staleness check already
//! requires). [`FusedSensors::poll`] pairs the companion's Unix time with the vehicle time the
//! caller runs on, measures the vehicle clock's rate against it (1 on the drone; `sim
//! --speedup` otherwise) and places every measurement on the vehicle clock by its age.
//!
//! [`FusedCore`] is the same without any I/O, fed measurements in vehicle time: the lock-step
//! closed-loop benchmark renders the sensors from the simulator and feeds it directly.

use super::{Estimate, Fusion, Link, Links, Params};
use crate::error::{Error, Result};
use crate::fixlink::{self, Deframer, Key, Kind, Signer, Verifier};
use crate::lidar::driver::X4;
use crate::lidar::fit::{FitParams, Fitter};
use crate::mav::dialect::{MavMessage, VISION_POSITION_ESTIMATE_DATA};
use crate::mav::frame::{Wall3, WallFrame};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

/// Settings.
#[derive(Debug, Clone)]
pub struct Config {
    /// Where the wall frame sits in the autopilot's local frame.
    pub frame: WallFrame,
    /// UDP address to listen on for `track`'s fixes (Wi-Fi).
    pub listen: SocketAddr,
    /// The backup radio's serial port, if any.
    pub serial: Option<String>,
    /// Its speed, baud.
    pub serial_baud: u32,
    /// The X4 LiDAR's serial port, if any.
    pub lidar: Option<String>,
    /// The LiDAR's offset from the centre of mass, body frame `[forward, right, up]` metres:
    /// its distance is corrected by where the attitude puts it (the seed's 0.12 m above the
    /// centre of mass is 10 mm nearer the wall at 5 degrees nose down).
    pub lidar_offset: [f64; 3],
    /// Frames older than this (or from the future) are stale, s.
    pub max_age: f64,
    /// Wi-Fi fixes older than this switch to the backup radio, s.
    pub link_stale: f64,
    /// Wi-Fi fresh this long switches back, s.
    pub link_recover: f64,
    /// VISION_POSITION_ESTIMATE rate, Hz (0: none).
    pub vision_rate: f64,
    /// The middle LED's offset from the centre of mass as `track --led-offset` has it (wall
    /// frame X,Y,D metres, the drone level and facing the wall): each fix is corrected for the
    /// drone's actual roll, pitch and yaw, which move the LEDs about the centre of mass (0.25 m
    /// behind it, 3 degrees of pitch are 13 mm of height).
    pub led_offset: [f64; 3],
    /// The filter's gains.
    pub fusion: Params,
}

impl Config {
    /// The defaults, listening on `listen`.
    pub fn new(frame: WallFrame, listen: SocketAddr) -> Config {
        Config {
            frame,
            listen,
            serial: None,
            serial_baud: crate::fixlink::BACKUP_BAUD,
            lidar: None,
            lidar_offset: crate::sim::devices::SEED_LIDAR_OFFSET,
            max_age: 0.5,
            link_stale: 0.3,
            link_recover: 1.0,
            vision_rate: 30.0,
            led_offset: [0.0; 3],
            fusion: Params::default(),
        }
    }
}

/// Counts for the log and the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Camera fixes used from Wi-Fi.
    pub wifi_fixes: u64,
    /// Camera fixes used from the backup radio.
    pub backup_fixes: u64,
    /// LiDAR wall fits used.
    pub lidar_fits: u64,
    /// VISION_POSITION_ESTIMATE messages sent.
    pub vision_sent: u64,
    /// Link switches.
    pub switches: u64,
    /// Frames rejected on Wi-Fi.
    pub wifi_rejected: u64,
    /// Frames rejected on the backup radio.
    pub backup_rejected: u64,
}

/// An event for the flight log and the operator's voice.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// A warning (else information).
    pub warning: bool,
    /// What happened.
    pub text: String,
}

/// The fusion without I/O: measurements in vehicle time in; the estimate,
/// VISION_POSITION_ESTIMATE and link events out.
#[derive(Debug, Clone)]
pub struct FusedCore {
    frame: WallFrame,
    vision_rate: f64,
    led_offset: [f64; 3],
    fusion: Fusion,
    links: Links,
    attitude: [f64; 3],
    last_lidar: Option<(f64, f64)>,
    lidar_quiet_warned: bool,
    expect_lidar: bool,
    next_vision: f64,
    resets: u64,
    reset_counter: u8,
    events: Vec<Event>,
    /// What it did.
    pub stats: Stats,
}

impl FusedCore {
    /// An empty core: no estimate until the first camera fix. `expect_lidar`: warn when the
    /// LiDAR's fits stop for a second.
    pub fn new(cfg: &Config, expect_lidar: bool) -> FusedCore {
        FusedCore {
            frame: cfg.frame,
            vision_rate: cfg.vision_rate,
            led_offset: cfg.led_offset,
            fusion: Fusion::new(cfg.fusion.clone()),
            links: Links::new(cfg.link_stale, cfg.link_recover),
            attitude: [0.0; 3],
            last_lidar: None,
            lidar_quiet_warned: false,
            expect_lidar,
            next_vision: f64::NEG_INFINITY,
            resets: 0,
            reset_counter: 0,
            events: Vec::new(),
            stats: Stats::default(),
        }
    }

    /// The active fix link.
    pub fn active_link(&self) -> Link {
        self.links.active()
    }

    /// Forgets the estimate and the measurements (their clock jumped); counts are kept.
    pub fn reset(&mut self) {
        self.fusion = Fusion::new(self.fusion.p.clone());
        self.links = Links::new(self.links.stale, self.links.recover);
        self.last_lidar = None;
        self.lidar_quiet_warned = false;
        self.next_vision = f64::NEG_INFINITY;
    }

    /// A camera fix captured at vehicle time `t` arrived at `now` over `link`; used when that
    /// link is the active one.
    pub fn camera(&mut self, now: f64, link: Link, t: f64, x: f64, y: f64, quality: f64) {
        if self.links.arrived(link, now) {
            // track took the LEDs' offset as level and facing the wall; they sit where the
            // attitude puts them.
            let [ox, oy, od] = self.led_offset;
            let [roll, pitch, yaw] = self.attitude;
            let heading = self.frame.heading_from_ned(yaw);
            let actual = crate::sim::devices::body_to_wall([-od, ox, oy], roll, pitch, heading);
            let (x, y) = (x + ox - actual[0], y + oy - actual[1]);
            self.fusion.camera(now, t, x, y, quality);
            match link {
                Link::Wifi => self.stats.wifi_fixes += 1,
                Link::Backup => self.stats.backup_fixes += 1,
            }
        }
    }

    /// A LiDAR wall fit of a revolution centred on vehicle time `t`: the centre of mass's
    /// distance from the wall and the yaw from facing it (radians, nose towards `+x` positive).
    pub fn lidar(&mut self, now: f64, t: f64, distance: f64, yaw: f64) {
        self.fusion.lidar(now, t, distance, yaw);
        self.last_lidar = Some((t, distance));
        self.stats.lidar_fits += 1;
        self.lidar_quiet_warned = false;
    }

    /// A wall fit as the LiDAR gave it (its centre's distance and yaw in its tilted scan
    /// plane), levelled with the latest attitude ([`crate::lidar::fit::level`]) and moved from
    /// the LiDAR at body offset `offset` (`[forward, right, up]` m) to the centre of mass, into
    /// [`FusedCore::lidar`]. Returns the centre of mass's distance.
    pub fn lidar_fit(&mut self, now: f64, t: f64, distance: f64, yaw: f64, offset: [f64; 3]) -> f64 {
        let [roll, pitch, _] = self.attitude;
        let (d, yaw) = crate::lidar::fit::level(distance, yaw, roll, pitch);
        let v = crate::sim::devices::body_to_wall(offset, roll, pitch, yaw - std::f64::consts::FRAC_PI_2);
        let d = d - v[2];
        self.lidar(now, t, d, yaw);
        d
    }

    /// The vehicle's velocity (wall frame, m/s) at vehicle time `t`, as the autopilot reports it.
    pub fn velocity(&mut self, t: f64, vel: Wall3) {
        self.fusion.velocity(t, vel);
    }

    /// The vehicle's attitude `[roll, pitch, yaw]` (NED, radians).
    pub fn attitude(&mut self, a: [f64; 3]) {
        self.attitude = a;
    }

    /// Brings the outputs up to `now`: link switches, the LiDAR's silence, and a
    /// VISION_POSITION_ESTIMATE into `out` when one is due.
    pub fn update(&mut self, now: f64, out: &mut Vec<MavMessage>) {
        if let Some((link, text)) = self.links.update(now) {
            self.stats.switches += 1;
            self.event(link == Link::Backup, text);
        }
        if self.expect_lidar
            && !self.lidar_quiet_warned
            && self.last_lidar.is_some_and(|(t, _)| now - t > 1.0)
        {
            self.lidar_quiet_warned = true;
            self.event(true, "LiDAR: no wall fit for 1 s".to_string());
        }
        self.vision(now, out);
    }

    /// The fused estimate at `now`.
    pub fn estimate(&self, now: f64) -> Option<Estimate> {
        self.fusion.estimate(now)
    }

    /// The last LiDAR distance used: (vehicle time, metres).
    pub fn last_lidar(&self) -> Option<(f64, f64)> {
        self.last_lidar
    }

    /// Events since the last call.
    pub fn events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Adds an event.
    pub fn event(&mut self, warning: bool, text: String) {
        self.events.push(Event { warning, text });
    }

    fn vision(&mut self, now: f64, out: &mut Vec<MavMessage>) {
        if self.vision_rate <= 0.0 || now < self.next_vision {
            return;
        }
        let Some(e) = self.fusion.estimate(now) else {
            return;
        };
        self.next_vision = now + 1.0 / self.vision_rate;
        if self.fusion.resets != self.resets {
            self.resets = self.fusion.resets;
            self.reset_counter = self.reset_counter.wrapping_add(1);
        }
        let p = self.frame.to_ned(e.pos);
        let yaw = match e.yaw {
            Some(y) => crate::mav::frame::wrap(self.frame.facing_yaw() + y),
            None => self.attitude[2],
        };
        // Unknown covariance (NaN first): ArduPilot then uses VISO_POS_M_NSE and VISO_YAW_M_NSE.
        let mut covariance = [0.0f32; 21];
        covariance[0] = f32::NAN;
        out.push(MavMessage::VISION_POSITION_ESTIMATE(
            VISION_POSITION_ESTIMATE_DATA {
                usec: (now.max(0.0) * 1e6) as u64,
                x: p[0] as f32,
                y: p[1] as f32,
                z: p[2] as f32,
                roll: self.attitude[0] as f32,
                pitch: self.attitude[1] as f32,
                yaw: yaw as f32,
                covariance,
                reset_counter: self.reset_counter,
            },
        ));
        self.stats.vision_sent += 1;
    }
}

/// What the LiDAR thread sends.
enum LidarMsg {
    /// A wall fit: Unix time of the revolution's middle, distance, yaw.
    Fit(f64, f64, f64),
    /// The port failed.
    Error(String),
}

type LidarThread = (
    mpsc::Receiver<LidarMsg>,
    Arc<AtomicBool>,
    std::thread::JoinHandle<()>,
);

/// The fused sensors with their I/O: the fix socket, the backup radio, the LiDAR.
pub struct FusedSensors {
    cfg: Config,
    core: FusedCore,
    udp: UdpSocket,
    track: Option<SocketAddr>,
    signer: Signer,
    wifi: Verifier,
    backup: Option<(Box<dyn serialport::SerialPort>, Deframer, Verifier)>,
    lidar: Option<LidarThread>,
    clock: Option<(f64, f64)>,
    last_poll: Option<(f64, f64)>,
}

impl std::fmt::Debug for FusedSensors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FusedSensors")
            .field("listen", &self.cfg.listen)
            .field("stats", &self.core.stats)
            .finish_non_exhaustive()
    }
}

impl FusedSensors {
    /// Opens the fix socket, the backup radio and the LiDAR (started at once). A serial port
    /// that does not exist is a usage error naming it; a socket that cannot be bound, a
    /// runtime error.
    pub fn open(cfg: Config, key: Key) -> Result<FusedSensors> {
        let udp = UdpSocket::bind(cfg.listen)
            .map_err(|e| Error::Runtime(format!("--fixes {}: cannot listen: {e}", cfg.listen)))?;
        udp.set_nonblocking(true)
            .map_err(|e| Error::Runtime(format!("--fixes {}: {e}", cfg.listen)))?;
        let backup = match &cfg.serial {
            Some(dev) => Some((
                crate::lidar::driver::open_port(dev, cfg.serial_baud)?,
                Deframer::new(),
                Verifier::new(key.clone(), cfg.max_age),
            )),
            None => None,
        };
        let lidar = match &cfg.lidar {
            Some(dev) => {
                let mut x4 = X4::open(dev)?;
                x4.start()?;
                let (tx, rx) = mpsc::channel();
                let stop = Arc::new(AtomicBool::new(false));
                let s = stop.clone();
                let h = std::thread::Builder::new()
                    .name("lidar".into())
                    .spawn(move || lidar_thread(x4, tx, s))
                    .map_err(|e| Error::Runtime(format!("cannot start the LiDAR thread: {e}")))?;
                Some((rx, stop, h))
            }
            None => None,
        };
        Ok(FusedSensors {
            core: FusedCore::new(&cfg, cfg.lidar.is_some()),
            udp,
            track: None,
            signer: Signer::new(key.clone()),
            wifi: Verifier::new(key, cfg.max_age),
            backup,
            lidar,
            clock: None,
            last_poll: None,
            cfg,
        })
    }

    /// The address listened on for fixes.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.udp.local_addr().ok()
    }

    /// The fusion inside.
    pub fn core(&self) -> &FusedCore {
        &self.core
    }

    /// The fusion inside, to feed the vehicle's velocity and attitude.
    pub fn core_mut(&mut self) -> &mut FusedCore {
        &mut self.core
    }

    /// One line for the operator: where the fixes and the LiDAR come from.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "fixes on udp {}",
            self.local_addr()
                .map_or(self.cfg.listen.to_string(), |a| a.to_string())
        );
        if let Some(d) = &self.cfg.serial {
            s.push_str(&format!(", backup radio on {d}"));
        }
        if let Some(d) = &self.cfg.lidar {
            s.push_str(&format!("; X4 LiDAR on {d}"));
        }
        s
    }

    /// True when a LiDAR was opened.
    pub fn has_lidar(&self) -> bool {
        self.cfg.lidar.is_some()
    }

    /// The vehicle clock's rate against the companion's, measured since the pairing (1 until
    /// 2 s have passed).
    fn rate(&self, now: f64, unix: f64) -> f64 {
        match self.clock {
            Some((u0, n0)) if unix - u0 > 2.0 => ((now - n0) / (unix - u0)).clamp(0.01, 100.0),
            _ => 1.0,
        }
    }

    /// The vehicle time of Unix time `t`, by its age and the vehicle clock's measured rate.
    fn to_vehicle(&self, now: f64, unix: f64, t: f64) -> f64 {
        now - (unix - t) * self.rate(now, unix)
    }

    /// Reads everything that arrived, fuses it and brings the outputs up to vehicle time `now`;
    /// VISION_POSITION_ESTIMATE goes into `to_vehicle`.
    pub fn poll(&mut self, now: f64, to_vehicle: &mut Vec<MavMessage>) {
        let unix = fixlink::now();
        // The first pairing, or after a jump of either clock (the caller's first vehicle stamp
        // replacing its own clock, a vehicle reboot, a clock step): measure again.
        let rate = self.rate(now, unix);
        let jumped = self.last_poll.is_none_or(|(u, n)| {
            let (du, dn) = (unix - u, now - n);
            // (The caller's vehicle-clock estimate may step back by a few milliseconds.)
            du < -0.5 || (dn - du * rate).abs() > 0.5
        });
        if jumped {
            if let Some((u, n)) = self.last_poll {
                // What was measured is stamped on the old clock.
                self.core.reset();
                self.core.event(
                    true,
                    format!(
                        "the vehicle clock jumped ({:+.2} s in {:.2} s): the fused pose starts again",
                        now - n,
                        unix - u
                    ),
                );
            }
            self.clock = Some((unix, now));
        }
        self.last_poll = Some((unix, now));
        let mut buf = [0u8; 512];
        let mut got = Vec::new();
        while let Ok((n, from)) = self.udp.recv_from(&mut buf) {
            if let Ok(m) = self.wifi.verify(&buf[..n], unix) {
                self.track = Some(from);
                got.push((Link::Wifi, m));
            }
        }
        if let Some((port, deframer, v)) = self.backup.as_mut() {
            let n = port.bytes_to_read().unwrap_or(0) as usize;
            if n > 0 {
                let mut b = vec![0u8; n.min(4096)];
                if let Ok(k) = port.read(&mut b) {
                    got.extend(
                        deframer
                            .push(&b[..k], v, unix)
                            .into_iter()
                            .map(|m| (Link::Backup, m)),
                    );
                }
            }
        }
        for (link, m) in got {
            if m.kind == Kind::Fix {
                let t = self.to_vehicle(now, unix, m.t);
                self.core.camera(now, link, t, m.x, m.y, f64::from(m.quality));
            }
        }
        let mut fits = Vec::new();
        let mut failed = None;
        if let Some((rx, _, _)) = &self.lidar {
            while let Ok(m) = rx.try_recv() {
                match m {
                    LidarMsg::Fit(t, d, y) => fits.push((t, d, y)),
                    LidarMsg::Error(e) => failed = Some(e),
                }
            }
        }
        for (t, d, yaw) in fits {
            let tv = self.to_vehicle(now, unix, t);
            let d = self.core.lidar_fit(now, tv, d, yaw, self.cfg.lidar_offset);
            // track intersects the camera's rays at the measured standoff.
            if let Some(to) = self.track {
                let frame = self.signer.sign(Kind::Standoff, t, d, 0.0, 1.0);
                let _ = self.udp.send_to(&frame, to);
            }
        }
        if let Some(e) = failed {
            self.lidar = None;
            self.core
                .event(true, format!("LiDAR failed: {e}; no wall distance from it"));
        }
        if let Some(w) = self.wifi.warning(unix, 5.0) {
            self.core.event(true, format!("Wi-Fi fixes: {}", w.what));
        }
        if let Some(w) = self.backup.as_mut().and_then(|b| b.2.warning(unix, 5.0)) {
            self.core.event(true, format!("backup radio fixes: {}", w.what));
        }
        self.core.stats.wifi_rejected = self.wifi.counts.rejected();
        self.core.stats.backup_rejected = self.backup.as_ref().map_or(0, |b| b.2.counts.rejected());
        self.core.update(now, to_vehicle);
    }
}

impl Drop for FusedSensors {
    fn drop(&mut self) {
        if let Some((_, stop, h)) = self.lidar.take() {
            stop.store(true, Ordering::Relaxed);
            let _ = h.join();
        }
    }
}

fn lidar_thread(mut x4: X4, tx: mpsc::Sender<LidarMsg>, stop: Arc<AtomicBool>) {
    let mut fitter = Fitter::default();
    let p = FitParams::default();
    while !stop.load(Ordering::Relaxed) {
        match x4.next_scan(Duration::from_millis(200)) {
            Ok(Some(scan)) => {
                // A revolution takes ~1/7 s: its middle is half of that ago.
                let t = fixlink::now() - 0.07;
                if let Some(f) = fitter.fit(&scan, &p)
                    && tx.send(LidarMsg::Fit(t, f.distance, f.yaw)).is_err()
                {
                    break;
                }
            }
            Ok(None) => {}
            Err(e) => {
                let _ = tx.send(LidarMsg::Error(e.to_string()));
                break;
            }
        }
    }
    let _ = x4.stop();
}

#[cfg(test)]
mod tests {
    use super::*;
    use serialport::SerialPort;
    use std::io::Write;
    use std::time::Instant;

    fn key() -> Key {
        Key::new(vec![7u8; 32]).unwrap()
    }

    fn config() -> Config {
        Config::new(WallFrame::new([0.0; 3], 0.0), "127.0.0.1:0".parse().unwrap())
    }

    #[test]
    fn late_signed_fixes_become_a_current_position_and_a_vision_estimate() {
        let mut src = FusedSensors::open(config(), key()).unwrap();
        let to = src.local_addr().unwrap();
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut signer = Signer::new(key());
        let v = [0.4, 0.0, 0.0];
        let truth = |tv: f64| [1.0 + v[0] * (tv - 100.0), 2.0, 0.5];
        let mut out = Vec::new();
        let start = Instant::now();
        // Vehicle time: 100 s at the start, running with the wall clock.
        let vt = |s: &Instant| 100.0 + s.elapsed().as_secs_f64();
        let mut next_fix = 0.0;
        while start.elapsed() < Duration::from_millis(700) {
            let now = vt(&start);
            src.core_mut().velocity(now, v);
            src.core_mut().attitude([0.0, 0.0, -std::f64::consts::FRAC_PI_2]);
            if now >= next_fix {
                next_fix = now + 1.0 / 60.0;
                // Captured 60 ms ago, as the camera and track deliver it.
                let p = truth(now - 0.06);
                let f = signer.sign(Kind::Fix, fixlink::now() - 0.06, p[0], p[1], 0.95);
                sock.send_to(&f, to).unwrap();
            }
            src.poll(now, &mut out);
            std::thread::sleep(Duration::from_millis(5));
        }
        let now = vt(&start);
        src.poll(now, &mut out);
        let e = src.core().estimate(now).expect("a fused position");
        let t = truth(now);
        // Compensated: not 0.4 m/s x 60 ms = 24 mm behind.
        assert!((e.pos[0] - t[0]).abs() < 0.008, "x {} vs {}", e.pos[0], t[0]);
        assert!((e.pos[1] - t[1]).abs() < 0.002);
        assert!(now - e.camera_t < 0.12, "last fix {} s old", now - e.camera_t);
        assert!(src.core().stats.wifi_fixes > 25, "{:?}", src.core().stats);
        // VISION_POSITION_ESTIMATE at ~30 Hz, local NED: north = x, down = -y.
        let vpe: Vec<_> = out
            .iter()
            .filter_map(|m| match m {
                MavMessage::VISION_POSITION_ESTIMATE(d) => Some(d),
                _ => None,
            })
            .collect();
        assert!((14..=23).contains(&vpe.len()), "{} estimates in 0.7 s", vpe.len());
        let last = vpe.last().unwrap();
        let at = truth(last.usec as f64 / 1e6);
        assert!((f64::from(last.x) - at[0]).abs() < 0.008, "{last:?} vs {at:?}");
        assert!((f64::from(last.z) + 2.0).abs() < 0.01, "{last:?}");
        assert!((f64::from(last.yaw) + std::f64::consts::FRAC_PI_2).abs() < 1e-3);
        assert!(last.usec > 100_000_000, "vehicle time, µs");
        assert!(src.core_mut().events().is_empty());
    }

    #[test]
    fn tampered_replayed_and_stale_frames_are_rejected_counted_and_warned() {
        let mut src = FusedSensors::open(config(), key()).unwrap();
        let to = src.local_addr().unwrap();
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut signer = Signer::new(key());
        let good = signer.sign(Kind::Fix, fixlink::now(), 1.0, 2.0, 1.0);
        let mut bad = good;
        bad[30] ^= 1;
        let stale = signer.sign(Kind::Fix, fixlink::now() - 5.0, 1.0, 2.0, 1.0);
        let other =
            Signer::new(Key::new(vec![9u8; 32]).unwrap()).sign(Kind::Fix, fixlink::now(), 9.0, 9.0, 1.0);
        for f in [&good, &bad, &good, &stale, &other] {
            sock.send_to(f, to).unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
        let mut out = Vec::new();
        src.poll(10.0, &mut out);
        assert_eq!(src.core().stats.wifi_fixes, 1);
        assert_eq!(src.core().stats.wifi_rejected, 4);
        let p = src.core().estimate(10.0).unwrap().pos;
        assert!((p[0] - 1.0).abs() < 1e-6, "only the good frame is used: {p:?}");
        let ev = src.core_mut().events();
        assert_eq!(ev.len(), 1, "{ev:?}");
        assert!(ev[0].warning);
        assert!(
            ev[0]
                .text
                .contains("4 frames rejected (2 tampered or corrupted, 1 replayed, 1 stale)"),
            "{}",
            ev[0].text
        );
    }

    #[test]
    fn stale_wifi_fails_over_to_the_backup_radio_and_back() {
        let (mut radio, far) = serialport::TTYPort::pair().unwrap();
        let mut cfg = config();
        cfg.serial = Some(far.name().unwrap());
        let mut src = FusedSensors::open(cfg, key()).unwrap();
        let to = src.local_addr().unwrap();
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut signer = Signer::new(key());
        let mut out = Vec::new();
        let mut events = Vec::new();
        // Vehicle time advances 1/60 s a frame; both links for 1 s, Wi-Fi silent for 1 s,
        // both again for 2 s.
        for k in 0..240 {
            let t = f64::from(k) / 60.0;
            let f = signer.sign(Kind::Fix, fixlink::now(), 1.0 + t, 2.0, 1.0);
            if !(1.0..2.0).contains(&t) {
                sock.send_to(&f, to).unwrap();
            }
            radio.write_all(&f).unwrap();
            std::thread::sleep(Duration::from_millis(8));
            src.poll(50.0 + t, &mut out);
            for e in src.core_mut().events() {
                events.push((t, e));
            }
        }
        let switches: Vec<_> = events.iter().filter(|(_, e)| e.text.contains("using")).collect();
        assert_eq!(switches.len(), 2, "{events:?}");
        assert!(switches[0].1.text.contains("Wi-Fi fixes stale") && switches[0].1.warning);
        assert!(
            (1.28..1.4).contains(&switches[0].0),
            "failed over at {}",
            switches[0].0
        );
        assert!(switches[1].1.text.contains("using Wi-Fi") && !switches[1].1.warning);
        assert!((2.95..3.1).contains(&switches[1].0), "back at {}", switches[1].0);
        let s = src.core().stats;
        assert!(s.backup_fixes > 50, "{s:?}");
        assert_eq!(s.switches, 2);
        assert_eq!(src.core().active_link(), Link::Wifi);
        // The position kept up through the backup radio.
        let p = src.core().estimate(50.0 + 239.0 / 60.0).unwrap().pos;
        assert!((p[0] - (1.0 + 239.0 / 60.0)).abs() < 0.05, "{p:?}");
    }

    #[test]
    fn the_lidar_gives_the_distance_and_it_goes_back_to_track() {
        use crate::lidar::protocol::START_RESPONSE;
        use crate::lidar::render::{BrickWall, LidarPose};
        use std::io::Read;
        let (mut dev, far) = serialport::TTYPort::pair().unwrap();
        dev.set_timeout(Duration::from_millis(500)).unwrap();
        let mut cfg = config();
        cfg.lidar = Some(far.name().unwrap());
        let mut src = FusedSensors::open(cfg, key()).unwrap();
        assert!(src.has_lidar());
        // The driver stops and starts the device.
        let mut cmd = [0u8; 4];
        dev.read_exact(&mut cmd).unwrap();
        assert_eq!(cmd, [0xA5, 0x65, 0xA5, 0x60]);
        dev.write_all(&START_RESPONSE).unwrap();
        // track's socket: one fix, so fly knows where to send the standoff.
        let track = UdpSocket::bind("127.0.0.1:0").unwrap();
        track.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
        let mut signer = Signer::new(key());
        let f = signer.sign(Kind::Fix, fixlink::now(), 1.0, 2.0, 1.0);
        track.send_to(&f, src.local_addr().unwrap()).unwrap();
        let wall = BrickWall::default();
        let pose = LidarPose::level(1.0, 2.0, 0.62, 0.01);
        let mut noise = crate::sim::rng::Noise::new(3);
        let mut out = Vec::new();
        let start = Instant::now();
        let mut k = 0;
        while src.core().stats.lidar_fits < 3 && start.elapsed() < Duration::from_secs(5) {
            dev.write_all(&wall.bytes(&pose, &mut noise)).unwrap();
            std::thread::sleep(Duration::from_millis(140));
            k += 1;
            src.poll(20.0 + f64::from(k) * 0.14, &mut out);
        }
        assert!(src.core().stats.lidar_fits >= 3, "{:?}", src.core().stats);
        let (_, d) = src.core().last_lidar().unwrap();
        let truth = wall.truth_distance(&pose);
        assert!((d - truth).abs() < 0.003, "{d} vs {truth}");
        let e = src.core().estimate(20.0 + f64::from(k) * 0.14).unwrap();
        assert!((e.pos[2] - truth).abs() < 0.003, "fused d {}", e.pos[2]);
        assert!((e.yaw.unwrap() - 0.01).abs() < 0.3f64.to_radians());
        // The standoff went back to track, signed.
        let mut buf = [0u8; 128];
        let (n, _) = track.recv_from(&mut buf).unwrap();
        let m = Verifier::new(key(), 0.5)
            .verify(&buf[..n], fixlink::now())
            .unwrap();
        assert_eq!(m.kind, Kind::Standoff);
        assert!((m.x - truth).abs() < 0.003);
    }

    #[test]
    fn a_missing_lidar_or_radio_port_is_named() {
        let mut cfg = config();
        cfg.lidar = Some("/dev/nonexistent-muralist-lidar".into());
        let e = FusedSensors::open(cfg.clone(), key()).unwrap_err();
        assert!(
            matches!(&e, Error::Usage(m) if m.contains("/dev/nonexistent-muralist-lidar: no such serial port")),
            "{e}"
        );
        cfg.lidar = None;
        cfg.serial = Some("/dev/nonexistent-muralist-radio".into());
        let e = FusedSensors::open(cfg, key()).unwrap_err();
        assert!(
            matches!(&e, Error::Usage(m) if m.contains("nonexistent-muralist-radio")),
            "{e}"
        );
    }
}
