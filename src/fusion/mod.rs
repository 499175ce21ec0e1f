//! Fusion of the camera fixes and the LiDAR wall fit into the drone's pose in the wall frame,
//! at the control rate, with the sensors' latency compensated.
//!
//! The estimate is carried forward between measurements with the vehicle's velocity (the
//! autopilot's, [`Fusion::velocity`]). A measurement taken at `t_m` (a camera fix ~40-80 ms old
//! when it arrives, a LiDAR revolution ~70 ms) is compared with the estimate *as it was at
//! `t_m`* (kept in a short history), and the difference, scaled by a gain, corrects the estimate
//! now: a delayed-measurement complementary filter. A late fix is therefore not an error of
//! `velocity x latency`, which at 0.5 m/s and 60 ms would be 3 cm.
//!
//! - `x`, `y` come from the camera ([`Fusion::camera`]); the gain grows with the fix's quality.
//! - `d` (distance of the reference point from the wall) and the yaw from facing the wall come
//!   from the LiDAR ([`Fusion::lidar`]).
//!
//! [`Links`] chooses between the Wi-Fi fixes and the backup radio's: the backup when the Wi-Fi
//! fixes go stale, Wi-Fi again when they have been back for [`Links::recover`] seconds; each
//! switch is an event for the flight log and the operator's voice.

pub mod chain;
pub mod sensors;

use std::collections::VecDeque;

/// The fused pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Time it refers to, s (the clock the measurements are stamped with).
    pub t: f64,
    /// Position `[x, y, d]`, wall frame, metres.
    pub pos: [f64; 3],
    /// Velocity, wall frame, m/s.
    pub vel: [f64; 3],
    /// Yaw from facing the wall, radians (`WallFrame::yaw_from_facing`'s convention), when the
    /// LiDAR has given one.
    pub yaw: Option<f64>,
    /// Time of the last camera fix used, s.
    pub camera_t: f64,
    /// Time of the last LiDAR fit used, s.
    pub lidar_t: Option<f64>,
}

/// Filter settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Gain of a camera fix of quality 1 (0-1; 1 takes it whole).
    pub camera_gain: f64,
    /// Gain of a LiDAR distance (0-1).
    pub lidar_gain: f64,
    /// Gain of a LiDAR yaw (0-1).
    pub yaw_gain: f64,
    /// Fixes of lower quality are ignored.
    pub min_quality: f64,
    /// A correction larger than this (m) resets the estimate to the measurement (a jump: a new
    /// calibration, the first fix after a gap).
    pub reset_jump: f64,
    /// History kept for latency compensation, s.
    pub history: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            camera_gain: 0.6,
            lidar_gain: 0.5,
            yaw_gain: 0.5,
            min_quality: 0.2,
            reset_jump: 0.3,
            history: 1.0,
        }
    }
}

/// The filter.
#[derive(Debug, Clone)]
pub struct Fusion {
    /// Settings.
    pub p: Params,
    est: Option<Estimate>,
    vel: [f64; 3],
    history: VecDeque<(f64, [f64; 3])>,
    /// Camera fixes used.
    pub camera_used: u64,
    /// Camera fixes ignored (too old for the history, low quality).
    pub camera_ignored: u64,
    /// Resets on a jump.
    pub resets: u64,
}

impl Fusion {
    /// An empty filter: no estimate until the first camera fix.
    pub fn new(p: Params) -> Fusion {
        Fusion {
            p,
            est: None,
            vel: [0.0; 3],
            history: VecDeque::new(),
            camera_used: 0,
            camera_ignored: 0,
            resets: 0,
        }
    }

    /// The current estimate, carried forward to `t` with the velocity (at most 0.5 s).
    pub fn estimate(&self, t: f64) -> Option<Estimate> {
        let e = self.est?;
        let dt = (t - e.t).clamp(0.0, 0.5);
        let mut out = e;
        out.t = e.t + dt;
        for i in 0..3 {
            out.pos[i] += e.vel[i] * dt;
        }
        Some(out)
    }

    /// Advances the estimate to `t` with the vehicle's velocity `vel` (wall frame, m/s), as the
    /// autopilot reports it.
    pub fn velocity(&mut self, t: f64, vel: [f64; 3]) {
        self.vel = vel;
        self.advance(t);
        if let Some(e) = self.est.as_mut() {
            e.vel = vel;
        }
    }

    fn advance(&mut self, t: f64) {
        let Some(e) = self.est.as_mut() else { return };
        if t <= e.t {
            return;
        }
        let dt = (t - e.t).min(0.5);
        for i in 0..3 {
            e.pos[i] += e.vel[i] * dt;
        }
        e.t = t;
        self.history.push_back((t, e.pos));
        while self.history.front().is_some_and(|h| h.0 < t - self.p.history) {
            self.history.pop_front();
        }
    }

    /// The estimate as it was at `t` (interpolated in the history), or `None` before it.
    fn past(&self, t: f64) -> Option<[f64; 3]> {
        let e = self.est?;
        if t >= e.t {
            let dt = (t - e.t).min(0.5);
            return Some([
                e.pos[0] + e.vel[0] * dt,
                e.pos[1] + e.vel[1] * dt,
                e.pos[2] + e.vel[2] * dt,
            ]);
        }
        let i = self.history.iter().position(|h| h.0 >= t)?;
        if i == 0 {
            // Before the history: only while the history is younger than its length (just
            // after the first fix), carried back with the velocity.
            let (t0, p0) = self.history[0];
            let young = e.t - t0 < self.p.history;
            return (young && t0 - t <= self.p.history).then(|| {
                let dt = t0 - t;
                [
                    p0[0] - e.vel[0] * dt,
                    p0[1] - e.vel[1] * dt,
                    p0[2] - e.vel[2] * dt,
                ]
            });
        }
        let (a, b) = (self.history[i - 1], self.history[i]);
        let f = (t - a.0) / (b.0 - a.0).max(1e-12);
        Some([
            a.1[0] + (b.1[0] - a.1[0]) * f,
            a.1[1] + (b.1[1] - a.1[1]) * f,
            a.1[2] + (b.1[2] - a.1[2]) * f,
        ])
    }

    fn correct(&mut self, delta: [f64; 3]) {
        let add = |p: &mut [f64; 3]| {
            for (a, d) in p.iter_mut().zip(delta) {
                *a += d;
            }
        };
        if let Some(e) = self.est.as_mut() {
            add(&mut e.pos);
        }
        for h in self.history.iter_mut() {
            add(&mut h.1);
        }
    }

    /// A camera fix of the reference point `(x, y)` taken at `t_m`, received at `now`.
    pub fn camera(&mut self, now: f64, t_m: f64, x: f64, y: f64, quality: f64) {
        if quality.is_nan() || quality < self.p.min_quality || ![t_m, x, y].iter().all(|v| v.is_finite()) {
            self.camera_ignored += 1;
            return;
        }
        self.advance(now);
        let Some(then) = self.past(t_m) else {
            if self.est.is_some() {
                // Older than the history: of no use.
                self.camera_ignored += 1;
                return;
            }
            // The first fix: start there.
            let d0 = 0.0;
            self.est = Some(Estimate {
                t: now,
                pos: [x + self.vel[0] * (now - t_m), y + self.vel[1] * (now - t_m), d0],
                vel: self.vel,
                yaw: None,
                camera_t: t_m,
                lidar_t: None,
            });
            self.history.clear();
            self.history.push_back((now, self.est.expect("just set").pos));
            self.camera_used += 1;
            return;
        };
        let (ex, ey) = (x - then[0], y - then[1]);
        if ex.hypot(ey) > self.p.reset_jump {
            self.resets += 1;
            self.correct([ex, ey, 0.0]);
        } else {
            let k = self.p.camera_gain * quality.clamp(0.0, 1.0);
            self.correct([k * ex, k * ey, 0.0]);
        }
        if let Some(e) = self.est.as_mut() {
            e.camera_t = t_m;
        }
        self.camera_used += 1;
    }

    /// A LiDAR wall fit taken at `t_m`: the reference point's distance from the wall and the yaw
    /// from facing it.
    pub fn lidar(&mut self, now: f64, t_m: f64, distance: f64, yaw: f64) {
        if !(distance.is_finite() && yaw.is_finite()) {
            return;
        }
        self.advance(now);
        let Some(then) = self.past(t_m) else { return };
        let first = self.est.is_some_and(|e| e.lidar_t.is_none());
        let e_d = distance - then[2];
        let k = if first || e_d.abs() > self.p.reset_jump {
            1.0
        } else {
            self.p.lidar_gain
        };
        self.correct([0.0, 0.0, k * e_d]);
        if let Some(e) = self.est.as_mut() {
            e.yaw = Some(match e.yaw {
                Some(y) if !first => y + self.p.yaw_gain * (yaw - y),
                _ => yaw,
            });
            e.lidar_t = Some(t_m);
        }
    }
}

/// Which fix link is in use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// The Wi-Fi (UDP) fixes.
    Wifi,
    /// The backup radio (serial).
    Backup,
}

impl std::fmt::Display for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Link::Wifi => "Wi-Fi",
            Link::Backup => "backup radio",
        })
    }
}

/// Chooses between the two fix links.
#[derive(Debug, Clone)]
pub struct Links {
    /// Wi-Fi fixes older than this (s, by arrival) count as stale.
    pub stale: f64,
    /// How long Wi-Fi fixes must have been arriving again before switching back, s.
    pub recover: f64,
    active: Link,
    last_wifi: Option<f64>,
    wifi_back_since: Option<f64>,
    last_backup: Option<f64>,
    /// Switches made.
    pub switches: u64,
}

impl Links {
    /// Starting on Wi-Fi.
    pub fn new(stale: f64, recover: f64) -> Links {
        Links {
            stale,
            recover,
            active: Link::Wifi,
            last_wifi: None,
            wifi_back_since: None,
            last_backup: None,
            switches: 0,
        }
    }

    /// The link in use.
    pub fn active(&self) -> Link {
        self.active
    }

    /// A fix arrived on `link` at `now`; returns true when the fusion should use it.
    pub fn arrived(&mut self, link: Link, now: f64) -> bool {
        match link {
            Link::Wifi => {
                if self.last_wifi.is_none_or(|t| now - t > self.stale) {
                    self.wifi_back_since = Some(now);
                }
                self.last_wifi = Some(now);
            }
            Link::Backup => self.last_backup = Some(now),
        }
        link == self.active
    }

    /// Re-evaluates at `now`; returns the new link and why when it switched.
    pub fn update(&mut self, now: f64) -> Option<(Link, String)> {
        let wifi_fresh = self.last_wifi.is_some_and(|t| now - t <= self.stale);
        let backup_fresh = self.last_backup.is_some_and(|t| now - t <= self.stale);
        match self.active {
            Link::Wifi if !wifi_fresh && backup_fresh => {
                self.active = Link::Backup;
                self.switches += 1;
                let age = self
                    .last_wifi
                    .map_or("none yet".to_string(), |t| format!("{:.2} s old", now - t));
                Some((
                    Link::Backup,
                    format!("Wi-Fi fixes stale ({age}): using the backup radio"),
                ))
            }
            Link::Backup if wifi_fresh && self.wifi_back_since.is_some_and(|s| now - s >= self.recover) => {
                self.active = Link::Wifi;
                self.switches += 1;
                Some((
                    Link::Wifi,
                    format!("Wi-Fi fixes back for {:.1} s: using Wi-Fi", self.recover),
                ))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A drone moving at 0.5 m/s along x, fixes 60 ms late at 60 Hz, LiDAR 70 ms late at 7 Hz.
    #[test]
    fn late_fixes_are_compensated_with_the_velocity() {
        let mut f = Fusion::new(Params::default());
        let v = [0.5, 0.1, 0.0];
        let truth = |t: f64| [1.0 + v[0] * t, 2.0 + v[1] * t, 0.45];
        let dt = 0.005;
        let mut worst_late: f64 = 0.0;
        let mut worst_naive: f64 = 0.0;
        let mut last_fix = None;
        for k in 0..2000 {
            let t = k as f64 * dt;
            f.velocity(t, v);
            if k % 3 == 0 && t > 0.06 {
                let tm = t - 0.06;
                let p = truth(tm);
                f.camera(t, tm, p[0], p[1], 1.0);
                last_fix = Some(p);
            }
            if k % 29 == 0 && t > 0.07 {
                f.lidar(t, t - 0.07, truth(t - 0.07)[2], 0.01);
            }
            if t > 2.0 {
                let e = f.estimate(t).unwrap();
                let p = truth(t);
                worst_late = worst_late.max((e.pos[0] - p[0]).hypot(e.pos[1] - p[1]));
                let n = last_fix.unwrap();
                worst_naive = worst_naive.max((n[0] - p[0]).hypot(n[1] - p[1]));
                assert!((e.pos[2] - 0.45).abs() < 1e-6);
                assert!((e.yaw.unwrap() - 0.01).abs() < 1e-6);
            }
        }
        assert!(worst_late < 1e-3, "compensated error {worst_late} m");
        assert!(
            worst_naive > 0.03,
            "the late fix itself is {worst_naive} m behind"
        );
    }

    #[test]
    fn noise_is_smoothed_and_jumps_reset() {
        let mut f = Fusion::new(Params::default());
        let mut n = crate::sim::rng::Noise::new(4);
        let mut errs = Vec::new();
        for k in 0..600 {
            let t = k as f64 / 60.0;
            f.velocity(t, [0.0; 3]);
            f.camera(t, t - 0.04, 3.0 + n.gauss(0.004), 1.0 + n.gauss(0.004), 1.0);
            if k > 100 {
                let e = f.estimate(t).unwrap();
                errs.push((e.pos[0] - 3.0).hypot(e.pos[1] - 1.0));
            }
        }
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        assert!(rms < 0.004, "rms {rms}");
        f.camera(10.0, 9.96, 5.0, 1.0, 1.0);
        assert!(
            (f.estimate(10.0).unwrap().pos[0] - 5.0).abs() < 1e-9,
            "a 2 m jump resets"
        );
        assert_eq!(f.resets, 1);
        f.camera(10.0, 9.0, 5.0, 1.0, 1.0);
        f.camera(10.0, 9.99, 5.0, 1.0, 0.05);
        assert_eq!(f.camera_ignored, 2, "too old for the history, and too poor");
    }

    #[test]
    fn the_backup_link_takes_over_when_wifi_goes_stale_and_hands_back() {
        let mut l = Links::new(0.25, 1.0);
        let mut events = Vec::new();
        for k in 0..600 {
            let t = k as f64 / 100.0;
            // Wi-Fi drops out between 2 s and 3.5 s; the backup always runs.
            if !(2.0..3.5).contains(&t) && k % 2 == 0 {
                l.arrived(Link::Wifi, t);
            }
            if k % 3 == 0 {
                l.arrived(Link::Backup, t);
            }
            if let Some(e) = l.update(t) {
                events.push((t, e.0));
            }
        }
        assert_eq!(events.len(), 2, "{events:?}");
        assert_eq!(events[0].1, Link::Backup);
        assert!(events[0].0 > 2.2 && events[0].0 < 2.3, "{events:?}");
        assert_eq!(events[1].1, Link::Wifi);
        assert!(events[1].0 >= 4.5 && events[1].0 < 4.6, "{events:?}");
        assert!(!l.arrived(Link::Backup, 7.0) && l.arrived(Link::Wifi, 7.0));
    }
}
