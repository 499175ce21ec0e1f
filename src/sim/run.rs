//! Running a [`Sim`] against a MAVLink link and the wall clock.
//!
//! The simulated clock runs `speedup` times faster than the wall clock (1 = real time). Each
//! turn of the loop hands the messages that arrived to [`Sim::handle`], advances the fixed
//! steps that the wall clock says are due, sends what the vehicle said, and sleeps about a
//! millisecond. Message timestamps (`time_boot_ms`) are simulated time. A client that keeps
//! real-time deadlines (a 3 s guided timeout, 20 Hz setpoints) sees them scaled by `speedup`,
//! so `fly` should run against `speedup = 1`; faster runs suit scripted clients and tests.
//! Exact repeatability needs lock-step: drive [`Sim::step`] and [`Sim::handle`] directly.

use super::Sim;
use crate::error::{Error, Result};
use crate::mav::{Address, Link, Transport};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Simulated seconds per wall second.
    pub speedup: f64,
    /// Stop after this much simulated time from the start of the run (after any `--uptime`), s.
    pub duration: Option<f64>,
    /// Stop once the drone has flown and is disarmed again (1.5 s later, after a heartbeat).
    pub exit_on_disarm: bool,
}

impl RunOptions {
    /// Refuses a `speedup` or `duration` that is not a number above zero.
    pub fn check(&self) -> Result<()> {
        super::flags::positive(self.speedup, "speedup")?;
        if let Some(d) = self.duration {
            super::flags::positive(d, "duration")?;
        }
        Ok(())
    }
}

/// The address `sim` listens on (`--listen`): a `udpin:` or `tcpin:` one, on loopback unless
/// `allow_remote`.
pub fn listen_address(s: &str, allow_remote: bool) -> Result<Address> {
    let address = Address::parse(s)?;
    if !matches!(address.transport, Transport::UdpIn | Transport::TcpIn) {
        return Err(Error::Usage(format!(
            "--listen {address}: sim listens: use udpin: or tcpin:"
        )));
    }
    address.check_loopback(allow_remote)?;
    Ok(address)
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// `duration` reached.
    Duration,
    /// The drone crashed.
    Crash,
    /// Disarmed after a flight (`exit_on_disarm`).
    Disarmed,
    /// Interrupted (SIGINT, SIGTERM) or the stop flag was set.
    Interrupted,
}

/// Runs until the duration, a crash, a disarm after flight (if asked) or `stop` is set.
pub fn run(sim: &mut Sim, link: &Link, opts: &RunOptions, stop: &AtomicBool) -> Result<Stop> {
    run_with(sim, link, opts, stop, &mut |_| {})
}

/// [`run`], calling `each_step` after every step (the real sensors, [`super::devices`]).
pub fn run_with(
    sim: &mut Sim,
    link: &Link,
    opts: &RunOptions,
    stop: &AtomicBool,
    each_step: &mut dyn FnMut(&Sim),
) -> Result<Stop> {
    let start = Instant::now();
    let t0 = sim.t;
    let mut flew = false;
    let mut disarmed_at: Option<f64> = None;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(Stop::Interrupted);
        }
        while let Some((h, m)) = link.try_recv() {
            sim.handle(&h, &m);
        }
        let due = t0 + start.elapsed().as_secs_f64() * opts.speedup;
        let end = opts.duration.map_or(due, |d| due.min(t0 + d));
        while sim.t + sim.cfg.dt <= end + 1e-9 && !sim.finished() {
            sim.step();
            each_step(sim);
            flew |= sim.ap.armed && !sim.ap.landed;
            if flew && !sim.ap.armed && opts.exit_on_disarm {
                // Run on long enough for a heartbeat to tell the client.
                let at = *disarmed_at.get_or_insert(sim.t);
                if sim.t - at > 1.5 {
                    flush(sim, link);
                    return Ok(Stop::Disarmed);
                }
            }
            flush(sim, link);
        }
        flush(sim, link);
        if sim.finished() {
            return Ok(Stop::Crash);
        }
        if opts.duration.is_some_and(|d| sim.t + sim.cfg.dt > t0 + d + 1e-9) {
            return Ok(Stop::Duration);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn flush(sim: &mut Sim, link: &Link) {
    for m in sim.take_outbox() {
        link.send(&m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn usage<T: std::fmt::Debug>(r: Result<T>) -> String {
        match r {
            Err(Error::Usage(m)) => m,
            other => panic!("expected a usage error, got {other:?}"),
        }
    }

    #[test]
    fn run_options_want_a_positive_speedup_and_duration() {
        let ok = RunOptions {
            speedup: 8.0,
            duration: Some(4.0),
            exit_on_disarm: false,
        };
        ok.check().unwrap();
        RunOptions {
            duration: None,
            ..ok.clone()
        }
        .check()
        .unwrap();
        assert_eq!(
            usage(
                RunOptions {
                    speedup: 0.0,
                    ..ok.clone()
                }
                .check()
            ),
            "--speedup must be a number > 0, not 0"
        );
        assert_eq!(
            usage(
                RunOptions {
                    duration: Some(-1.0),
                    ..ok
                }
                .check()
            ),
            "--duration must be a number > 0, not -1"
        );
    }

    #[test]
    fn sim_listens_on_loopback_servers_only() {
        assert_eq!(
            listen_address("udpin:127.0.0.1:0", false).unwrap().transport,
            Transport::UdpIn
        );
        assert_eq!(
            listen_address("tcpin:127.0.0.1:0", false).unwrap().transport,
            Transport::TcpIn
        );
        assert_eq!(
            usage(listen_address("udpout:127.0.0.1:14550", false)),
            "--listen udpout:127.0.0.1:14550: sim listens: use udpin: or tcpin:"
        );
        assert!(matches!(
            listen_address("udpin:0.0.0.0:0", false),
            Err(Error::Usage(_))
        ));
        listen_address("udpin:0.0.0.0:0", true).unwrap();
    }
}
