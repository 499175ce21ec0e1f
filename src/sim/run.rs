//! Running a [`Sim`] against a MAVLink link and the wall clock.
//!
//! The simulated clock runs `speedup` times faster than the wall clock (1 = real time). Each
//! turn of the loop hands the messages that arrived to [`Sim::handle`], advances the fixed
//! steps that the wall clock says are due, sends what the vehicle said, and sleeps about a
//! millisecond. Message timestamps (`time_boot_ms`) are simulated time. A client that keeps
//! wall-clock deadlines sees them scaled by `speedup`; `fly` paces itself on the vehicle's clock
//! (`time_boot_ms`), so it flies the same at any speedup its machine keeps up with.
//!
//! When the sim process itself falls behind (descheduled on a loaded machine), it does not run
//! the missed physics in one burst, which would fly the drone for that long on commands its
//! clients had no chance to renew (a 0.5 s GUID_TIMEOUT is 0.17 wall seconds at speedup 3): it
//! catches up at most [`Pace::max_burst`] per turn and lets the simulated clock slip behind the wall
//! clock by the rest, as if the world had paused. Slips are counted and said at exit.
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

/// How a run ended: why, and how far the machine let the sim fall behind the wall clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ran {
    /// Why it stopped.
    pub stop: Stop,
    /// How often the simulated clock slipped ([`Pace`]).
    pub slips: u32,
    /// By how much in all, simulated s.
    pub slipped: f64,
}

impl Ran {
    /// What a slipping clock means, for stderr; `None` when it never slipped.
    pub fn slips_said(&self) -> Option<String> {
        (self.slips > 0).then(|| {
            format!(
                "the machine fell behind {} time(s): the simulated clock was held back {:.2} s in all (the world paused; no command was flown on unheard)",
                self.slips, self.slipped
            )
        })
    }
}

/// The simulated clock against the wall clock: `speedup` simulated seconds per wall second from
/// `t0`, less what slipped. A sim that falls more than [`Pace::max_burst`] behind (its process
/// descheduled) slips by the excess instead of running it all at once.
#[derive(Debug, Clone)]
pub struct Pace {
    t0: f64,
    speedup: f64,
    slipped: f64,
    slips: u32,
}

impl Pace {
    /// A clock that starts at simulated time `t0`.
    pub fn new(t0: f64, speedup: f64) -> Pace {
        Pace {
            t0,
            speedup,
            slipped: 0.0,
            slips: 0,
        }
    }

    /// The most simulated time run in one turn of the loop, s: 50 ms (a tenth of the 0.5 s
    /// GUID_TIMEOUT fly sets), or at speedups over 10 the 5 ms of wall time a turn may take,
    /// at most 0.2 s.
    pub fn max_burst(&self) -> f64 {
        (0.05_f64).max(0.005 * self.speedup).min(0.2)
    }

    /// The simulated time due `elapsed` wall seconds into the run, the sim being at `t`: at
    /// most [`Pace::max_burst`] past `t`, the clock slipping by the rest.
    pub fn due(&mut self, elapsed: f64, t: f64) -> f64 {
        let due = self.t0 + elapsed * self.speedup - self.slipped;
        let excess = due - t - self.max_burst();
        if excess > 0.0 {
            self.slipped += excess;
            self.slips += 1;
            due - excess
        } else {
            due
        }
    }

    /// How often and by how much (simulated s) the clock has slipped.
    pub fn slipped(&self) -> (u32, f64) {
        (self.slips, self.slipped)
    }
}

/// Runs until the duration, a crash, a disarm after flight (if asked) or `stop` is set.
pub fn run(sim: &mut Sim, link: &Link, opts: &RunOptions, stop: &AtomicBool) -> Result<Ran> {
    run_with(sim, link, opts, stop, &mut |_| {})
}

/// [`run`], calling `each_step` after every step (the real sensors, [`super::devices`]).
pub fn run_with(
    sim: &mut Sim,
    link: &Link,
    opts: &RunOptions,
    stop: &AtomicBool,
    each_step: &mut dyn FnMut(&Sim),
) -> Result<Ran> {
    let start = Instant::now();
    let t0 = sim.t;
    let mut pace = Pace::new(t0, opts.speedup);
    let mut flew = false;
    let mut disarmed_at: Option<f64> = None;
    let ran = |stop: Stop, pace: &Pace| {
        let (slips, slipped) = pace.slipped();
        Ok(Ran { stop, slips, slipped })
    };
    loop {
        if stop.load(Ordering::Relaxed) {
            return ran(Stop::Interrupted, &pace);
        }
        let due = pace.due(start.elapsed().as_secs_f64(), sim.t);
        let end = opts.duration.map_or(due, |d| due.min(t0 + d));
        loop {
            while let Some((h, m)) = link.try_recv() {
                sim.handle(&h, &m);
            }
            if sim.t + sim.cfg.dt > end + 1e-9 || sim.finished() {
                break;
            }
            sim.step();
            each_step(sim);
            flew |= sim.ap.armed && !sim.ap.landed;
            if flew && !sim.ap.armed && opts.exit_on_disarm {
                // Run on long enough for a heartbeat to tell the client.
                let at = *disarmed_at.get_or_insert(sim.t);
                if sim.t - at > 1.5 {
                    flush(sim, link);
                    return ran(Stop::Disarmed, &pace);
                }
            }
            flush(sim, link);
        }
        flush(sim, link);
        if sim.finished() {
            return ran(Stop::Crash, &pace);
        }
        if opts.duration.is_some_and(|d| sim.t + sim.cfg.dt > t0 + d + 1e-9) {
            return ran(Stop::Duration, &pace);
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
    fn a_sim_that_falls_behind_slips_its_clock_instead_of_bursting() {
        let mut p = Pace::new(60.0, 3.0);
        // Keeping up: the wall clock's time, three times faster.
        assert!((p.due(0.01, 60.0) - 60.03).abs() < 1e-12);
        assert!((p.due(0.02, 60.03) - 60.06).abs() < 1e-12);
        assert_eq!(p.slipped(), (0, 0.0));
        // Descheduled for half a wall second (1.5 simulated s): only 50 ms is run at once, the
        // clock held back by the rest, and it goes on from there at the same pace.
        let t = 60.06;
        let due = p.due(0.52, t);
        assert!((due - (t + 0.05)).abs() < 1e-9, "{due}");
        let (n, slipped) = p.slipped();
        assert!(n == 1 && (slipped - 1.45).abs() < 1e-9, "{n} {slipped}");
        assert!((p.due(0.53, due) - (due + 0.03)).abs() < 1e-9);
        // High speedups burst 5 ms of wall time, up to 0.2 s.
        assert!((Pace::new(0.0, 20.0).max_burst() - 0.1).abs() < 1e-12);
        assert!((Pace::new(0.0, 100.0).max_burst() - 0.2).abs() < 1e-12);
        assert_eq!(
            Ran {
                stop: Stop::Duration,
                slips: 0,
                slipped: 0.0
            }
            .slips_said(),
            None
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
