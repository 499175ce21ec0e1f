//! The whole localisation chain on the simulated world, in lock-step and without files or
//! sockets: what `sim --sensors real` + `calibrate` + `track` + the LiDAR driver do between
//! processes, done in one place for the closed-loop benchmark and tests.
//!
//! At start the calibration photo is rendered and the camera calibrated from it
//! ([`crate::vision::calibrate`]), as the crew does each morning: `track` works with that
//! calibration, not the truth. Then every step, the ground camera's frames
//! ([`SimCamera`]: 60 Hz, drops, latency) go through the LED tracker at the LiDAR's measured
//! standoff, and its fixes, stamped with their capture time, into a [`FusedCore`] as Wi-Fi
//! fixes; at 7 Hz a LiDAR revolution of the brick wall from the LiDAR's true place is fitted
//! and fed too. The vehicle's velocity and attitude reach the core from the autopilot's
//! telemetry, through whoever flies with it (fly's pose source).

use super::Link;
use super::sensors::FusedCore;
use crate::error::{Error, Result};
use crate::lidar::fit::{FitParams, Fitter};
use crate::lidar::render::BrickWall;
use crate::sim::Sim;
use crate::sim::devices::{Options, SimCamera, lidar_pose};
use crate::sim::rng::Noise;
use crate::vision::calibrate::calibrate;
use crate::vision::render::{Degrade, marker_photo};
use crate::vision::track::{Pattern, Tracker, TrackerConfig};

/// What the chain did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChainStats {
    /// Frames delivered by the camera.
    pub frames: u64,
    /// Frames with a fix.
    pub fixes: u64,
    /// Frames the tracker refused.
    pub bad_frames: u64,
    /// LiDAR revolutions fitted.
    pub fits: u64,
    /// The calibration's distance from the true camera centre, m.
    pub calibration_error: f64,
}

/// The chain.
#[derive(Debug)]
pub struct Chain {
    cam: SimCamera,
    tracker: Tracker,
    wall: BrickWall,
    lidar_offset: [f64; 3],
    lidar_rate: f64,
    next_scan: f64,
    pending_fit: Option<(f64, f64, f64, f64)>,
    noise: Noise,
    fitter: Fitter,
    /// What it did.
    pub stats: ChainStats,
}

impl Chain {
    /// Calibrates the camera of `opts` from its rendered photo of the markers, and prepares the
    /// tracker (`led_offset` and `spacing` as `track`'s flags) and the LiDAR.
    pub fn new(opts: &Options, sim: &Sim, led_offset: [f64; 3], spacing: f64) -> Result<Chain> {
        opts.check()?;
        let photo = marker_photo(
            &opts.camera,
            &opts.markers,
            Degrade {
                seed: opts.seed,
                ..Degrade::default()
            },
        );
        let (cal, _) = calibrate(&photo, &opts.camera.k, &opts.markers)
            .map_err(|e| Error::Runtime(format!("the simulated calibration failed: {e}")))?;
        let p = cal.camera.pose.position();
        let q = opts.camera.pose.position();
        let calibration_error = (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt();
        let tracker = Tracker::new(
            cal.camera,
            TrackerConfig {
                pattern: Pattern {
                    spacing,
                    ..Pattern::default()
                },
                standoff: sim.body.pos[2].max(0.2),
                led_offset,
                ..TrackerConfig::default()
            },
        );
        Ok(Chain {
            cam: SimCamera::new(opts, sim.t),
            tracker,
            wall: opts.wall.clone(),
            lidar_offset: opts.lidar_offset,
            lidar_rate: opts.lidar_rate,
            next_scan: sim.t,
            pending_fit: None,
            noise: Noise::new(opts.seed ^ 0x11DA_2000),
            fitter: Fitter::default(),
            stats: ChainStats {
                calibration_error,
                ..ChainStats::default()
            },
        })
    }

    /// Advances the sensors to the simulation's time and feeds `core` what they measured.
    pub fn step(&mut self, sim: &Sim, core: &mut FusedCore) {
        let now = sim.t;
        if now + 1e-9 >= self.next_scan {
            self.next_scan += 1.0 / self.lidar_rate;
            let samples = self
                .wall
                .samples(&lidar_pose(self.lidar_offset, sim), &mut self.noise);
            if let Some(f) = self.fitter.fit(&samples, &FitParams::default()) {
                // Rendered from the pose now (the revolution's middle), delivered when the
                // driver would have it: the rest of the revolution later.
                self.pending_fit = Some((now + 0.5 / self.lidar_rate, now, f.distance, f.yaw));
            }
        }
        if let Some((at, t, d, yaw)) = self.pending_fit
            && at <= now + 1e-9
        {
            self.pending_fit = None;
            let d = core.lidar_fit(now, t, d, yaw, self.lidar_offset);
            self.tracker.set_standoff(d);
            self.stats.fits += 1;
        }
        for (t, img) in self.cam.step(sim) {
            self.stats.frames += 1;
            match self.tracker.process(&img, t) {
                Ok(Some(found)) => {
                    let f = found.fix;
                    core.camera(now, Link::Wifi, f.t, f.x, f.y, f.quality);
                    self.stats.fixes += 1;
                }
                Ok(None) => {}
                Err(_) => self.stats.bad_frames += 1,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::sensors::Config;
    use crate::mav::frame::WallFrame;
    use crate::sim::Config as SimConfig;
    use crate::vision::camera::{Camera, Intrinsics, Pose};

    #[test]
    fn the_chain_finds_a_drone_moving_along_the_wall() {
        let mut sim = Sim::new(SimConfig::default());
        sim.body.pos = [1.0, 1.5, 0.5];
        sim.body.yaw = -std::f64::consts::FRAC_PI_2;
        let mut opts = Options::new(std::path::PathBuf::new());
        // A small camera, quick in a debug build: 640x512, 5 m out.
        opts.camera = Camera {
            k: Intrinsics::small(),
            pose: Pose::looking([1.5, 1.0, 5.0], [0.0, 0.5, -5.0]),
        };
        opts.markers = vec![(0, 0.2, 0.3), (7, 2.8, 0.3), (21, 0.2, 2.6), (33, 2.8, 2.6)]
            .into_iter()
            .map(|(id, x, y)| crate::vision::render::WallMarker {
                id,
                centre: [x, y],
                size: 0.25,
            })
            .collect();
        let mut chain = Chain::new(&opts, &sim, [0.0, 0.1, 0.25], 0.15).unwrap();
        assert!(chain.stats.calibration_error < 0.02, "{:?}", chain.stats);
        let mut core = FusedCore::new(
            &Config::new(WallFrame::new([0.0; 3], 0.0), "127.0.0.1:0".parse().unwrap()),
            true,
        );
        // 1 s at 0.5 m/s along the wall (the body moved by hand, the velocity told to the core
        // as the autopilot would).
        let v = [0.5, 0.0, 0.0];
        let mut worst: f64 = 0.0;
        while sim.t < 1.0 {
            sim.t += 0.005;
            sim.body.pos[0] += v[0] * 0.005;
            sim.body.vel = v;
            core.velocity(sim.t, v);
            chain.step(&sim, &mut core);
            if sim.t > 0.3 {
                let e = core.estimate(sim.t).unwrap();
                worst = worst.max((e.pos[0] - sim.body.pos[0]).hypot(e.pos[1] - sim.body.pos[1]));
            }
        }
        let s = chain.stats;
        assert!(s.frames >= 55 && s.fixes + 2 >= s.frames, "{s:?}");
        assert!(s.fits >= 7, "{s:?}");
        let e = core.estimate(sim.t).unwrap();
        assert!((e.pos[2] - 0.5).abs() < 0.005, "d {}", e.pos[2]);
        assert!(worst < 0.01, "worst horizontal error {worst} m");
    }
}
