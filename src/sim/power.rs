//! The battery, the paint can and the spray valve.
//!
//! - [`Battery`]: charge in ampere-hours; the open-circuit voltage falls linearly with the state
//!   of charge from 4.2 to 3.5 V a cell, and the terminal voltage sags by `I R` (the `battery-sag`
//!   fault multiplies `R`). The current comes from the power the propellers need: hover power
//!   times `(thrust / hover thrust)^1.5` (momentum theory), plus the avionics.
//! - [`Can`]: grams of paint left; while the valve is open it empties at the flow rate.
//! - [`Valve`]: follows its command after the unit's latency (drawn once per run, 0.10-0.20 s by
//!   default) give or take the 50 Hz PWM frame and a few milliseconds of the servo's own jitter,
//!   in order: a later command never overtakes an earlier one.

use super::rng::Noise;

/// A lithium polymer pack.
#[derive(Debug, Clone, PartialEq)]
pub struct Battery {
    /// Capacity, Ah.
    pub capacity_ah: f64,
    /// Cells in series.
    pub cells: u32,
    /// Internal resistance of the pack, ohm.
    pub resistance: f64,
    /// Charge drawn so far, Ah.
    pub used_ah: f64,
    /// Multiplier on the resistance (1 normally; the battery-sag fault raises it).
    pub sag: f64,
    /// The current of the last step, A.
    pub current: f64,
    /// Energy drawn so far, Wh.
    pub used_wh: f64,
}

impl Battery {
    /// A full pack.
    pub fn new(capacity_ah: f64, cells: u32, resistance: f64) -> Battery {
        Battery {
            capacity_ah,
            cells,
            resistance,
            used_ah: 0.0,
            sag: 1.0,
            current: 0.0,
            used_wh: 0.0,
        }
    }

    /// State of charge, 0..1.
    pub fn soc(&self) -> f64 {
        (1.0 - self.used_ah / self.capacity_ah).clamp(0.0, 1.0)
    }

    /// Open-circuit voltage, V.
    pub fn ocv(&self) -> f64 {
        f64::from(self.cells) * (3.5 + 0.7 * self.soc())
    }

    /// Terminal voltage at the last step's current, V.
    pub fn voltage(&self) -> f64 {
        (self.ocv() - self.current * self.resistance * self.sag).max(0.0)
    }

    /// Draws `power` watts for `dt` seconds: solves `P = (OCV - I R) I` for the current.
    pub fn draw(&mut self, power: f64, dt: f64) {
        let e = self.ocv();
        let r = self.resistance * self.sag;
        let disc = e * e - 4.0 * r * power.max(0.0);
        // Past the maximum power point the pack delivers what it can: I = E / 2R.
        self.current = if r <= 0.0 {
            power / e.max(1e-6)
        } else if disc >= 0.0 {
            (e - disc.sqrt()) / (2.0 * r)
        } else {
            e / (2.0 * r)
        };
        let v = (e - self.current * r).max(0.0);
        self.used_ah += self.current * dt / 3600.0;
        self.used_wh += v * self.current * dt / 3600.0;
    }
}

/// A spray can.
#[derive(Debug, Clone, PartialEq)]
pub struct Can {
    /// Paint left, g.
    pub grams: f64,
    /// Flow while the valve is open, g/s.
    pub flow: f64,
    /// Paint sprayed so far, g.
    pub used: f64,
}

impl Can {
    /// A can with `grams` of paint flowing at `flow` g/s.
    pub fn new(grams: f64, flow: f64) -> Can {
        Can {
            grams,
            flow,
            used: 0.0,
        }
    }

    /// Sprays for `dt` seconds; returns the fraction of the step during which paint came out.
    pub fn spray(&mut self, dt: f64) -> f64 {
        if self.grams <= 0.0 || dt <= 0.0 {
            return 0.0;
        }
        let want = self.flow * dt;
        let got = want.min(self.grams);
        self.grams -= got;
        self.used += got;
        if want > 0.0 { got / want } else { 0.0 }
    }

    /// True when no paint is left.
    pub fn empty(&self) -> bool {
        self.grams <= 0.0
    }
}

/// The 50 Hz PWM frame of the servo output, s: a changed output reaches the servo with the
/// next pulse, 0-20 ms later.
pub const PWM_FRAME: f64 = 0.02;

/// How the valve's delays came out over a run (each change of the servo output is one event).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ValveEvents {
    /// Changes of the valve's command.
    pub count: u64,
    /// Shortest delay from command to paint starting or stopping, s.
    pub min_delay: f64,
    /// Longest such delay, s.
    pub max_delay: f64,
    /// Sum of the delays, s (the mean is `sum / count`).
    pub sum_delay: f64,
}

/// The spray valve: an MG946R servo pressing the cap, as one unit behaves.
///
/// Its latency (servo travel plus paint onset, from the servo output changing to paint starting
/// or stopping on the wall) is a property of the unit and the can: drawn once per run, uniformly
/// from [`Valve::new`]'s range, and the mean delay of every event. Each event adds the wait for
/// the next 50 Hz PWM pulse ([`PWM_FRAME`], the frames' phase drawn once per run; centred, so
/// +-10 ms about the latency) and the servo's own variation, normal with standard deviation
/// `jitter`, cut at 2 sigma. Changes apply in order: a later command never overtakes an
/// earlier one.
#[derive(Debug, Clone)]
pub struct Valve {
    /// This unit's latency, s: the mean delay of an event.
    pub latency: f64,
    /// Standard deviation of an event's delay beyond the PWM frame, s.
    pub jitter: f64,
    /// Where the PWM frames start, s (0..PWM_FRAME).
    pub frame_phase: f64,
    /// Whether the valve is open now.
    pub open: bool,
    /// The delays so far.
    pub events: ValveEvents,
    commanded: bool,
    pending: Vec<(f64, bool)>,
    noise: Noise,
}

impl Valve {
    /// A closed valve whose latency is drawn from `[min, max]` seconds (`min == max` sets it)
    /// and whose PWM phase and per-event jitter come from `seed`.
    pub fn new(latency: (f64, f64), jitter: f64, seed: u64) -> Valve {
        // A stream of its own (the seed's, mixed): the valve's draws do not shift the wind's.
        let mut noise = Noise::new(seed ^ 0x7661_6c76_655f_6d67);
        let (min, max) = (latency.0, latency.1.max(latency.0));
        let latency = if max > min { noise.between(min, max) } else { min };
        let frame_phase = noise.between(0.0, PWM_FRAME);
        Valve {
            latency,
            jitter: jitter.max(0.0),
            frame_phase,
            open: false,
            events: ValveEvents::default(),
            commanded: false,
            pending: Vec::new(),
            noise,
        }
    }

    /// The last command.
    pub fn commanded(&self) -> bool {
        self.commanded
    }

    /// The delay of an event commanded at `t`, s: the latency, the wait for the next PWM pulse
    /// less half a frame, and the servo's variation.
    fn delay(&mut self, t: f64) -> f64 {
        let since = (t - self.frame_phase).rem_euclid(PWM_FRAME);
        let wait = PWM_FRAME - since;
        let servo = self
            .noise
            .gauss(self.jitter)
            .clamp(-2.0 * self.jitter, 2.0 * self.jitter);
        (self.latency + wait - PWM_FRAME / 2.0 + servo).max(0.0)
    }

    /// Commands the valve at time `t`; a repeated command changes nothing.
    pub fn command(&mut self, open: bool, t: f64) {
        if open == self.commanded {
            return;
        }
        self.commanded = open;
        let after = self.pending.last().map_or(f64::NEG_INFINITY, |p| p.0);
        let at = (t + self.delay(t)).max(after);
        let d = at - t;
        let e = &mut self.events;
        if e.count == 0 {
            e.min_delay = d;
            e.max_delay = d;
        }
        e.count += 1;
        e.min_delay = e.min_delay.min(d);
        e.max_delay = e.max_delay.max(d);
        e.sum_delay += d;
        self.pending.push((at, open));
    }

    /// Applies the changes due by time `t`.
    pub fn update(&mut self, t: f64) {
        let due = self.pending.iter().take_while(|p| p.0 <= t).count();
        if due > 0 {
            self.open = self.pending[due - 1].1;
            self.pending.drain(..due);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn battery_charge_falls_by_current_times_time() {
        // 500 W for 10 minutes from a full 6S pack: I = P / V with V between 21 and 25.2 V.
        let mut b = Battery::new(10.0, 6, 0.02);
        let mut expect_ah = 0.0;
        for _ in 0..600 {
            b.draw(500.0, 1.0);
            expect_ah += 500.0 / b.voltage() / 3600.0;
        }
        assert!(
            (b.used_ah - expect_ah).abs() < 1e-3 * expect_ah,
            "{} vs {expect_ah}",
            b.used_ah
        );
        assert!(
            b.used_ah > 500.0 / 25.2 / 6.0 && b.used_ah < 500.0 / 21.0 / 6.0,
            "{}",
            b.used_ah
        );
        assert!((b.soc() - (1.0 - b.used_ah / 10.0)).abs() < 1e-12);
        assert!((b.used_wh - 500.0 / 6.0).abs() < 1e-6, "energy {}", b.used_wh);
        let mut b = Battery::new(10.0, 6, 0.02);
        let e = b.ocv();
        b.draw(500.0, 1.0);
        let p = (e - b.current * b.resistance) * b.current;
        assert!((p - 500.0).abs() < 1e-6, "delivers the asked power: {p}");
    }

    #[test]
    fn sag_lowers_the_voltage_under_load() {
        let mut b = Battery::new(10.0, 6, 0.02);
        b.draw(800.0, 0.01);
        let v1 = b.voltage();
        b.sag = 5.0;
        b.draw(800.0, 0.01);
        assert!(b.voltage() < v1 - 1.0, "{} vs {v1}", b.voltage());
        assert!(b.voltage() * b.current > 799.0);
    }

    #[test]
    fn can_empties_at_the_flow_rate() {
        let mut c = Can::new(10.0, 2.0);
        for _ in 0..400 {
            c.spray(0.01);
        }
        assert!((c.grams - 2.0).abs() < 1e-9 && (c.used - 8.0).abs() < 1e-9);
        assert!(c.spray(2.0) < 1.0);
        assert!(c.empty());
        assert_eq!(c.spray(1.0), 0.0);
    }

    #[test]
    fn a_unit_has_one_latency_drawn_from_the_seed() {
        let units: Vec<f64> = (0..200)
            .map(|s| Valve::new((0.1, 0.2), 0.002, s).latency)
            .collect();
        assert!(units.iter().all(|l| (0.1..0.2).contains(l)), "{units:?}");
        let lo = units.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = units.iter().cloned().fold(0.0, f64::max);
        assert!(lo < 0.11 && hi > 0.19, "spread over the range: {lo}..{hi}");
        assert_eq!(
            Valve::new((0.1, 0.2), 0.002, 7).latency,
            Valve::new((0.1, 0.2), 0.002, 7).latency
        );
        assert_eq!(Valve::new((0.15, 0.15), 0.002, 7).latency, 0.15);
    }

    #[test]
    fn each_event_is_the_units_latency_give_or_take_a_pwm_frame_and_the_servo() {
        let mut v = Valve::new((0.1, 0.2), 0.002, 3);
        let mut n = Noise::new(9);
        let mut t = 0.0;
        let mut delays = Vec::new();
        for i in 0..2000 {
            t += n.between(0.3, 2.0);
            v.command(i % 2 == 0, t);
            let before = v.open;
            let mut s = t;
            while v.open == before {
                s += 1e-4;
                v.update(s);
            }
            delays.push(s - t);
        }
        let mean = delays.iter().sum::<f64>() / delays.len() as f64;
        let lo = delays.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = delays.iter().cloned().fold(0.0, f64::max);
        // Half a frame (10 ms) plus 2 sigma of the servo (4 ms), and the 0.1 ms polling step.
        assert!(
            (mean - v.latency).abs() < 1e-3,
            "mean {mean} vs the unit's {}",
            v.latency
        );
        assert!(
            lo >= v.latency - 0.0141 && hi <= v.latency + 0.0142,
            "{lo}..{hi} about {}",
            v.latency
        );
        assert!(hi - lo > 0.02, "the PWM frame shows: {lo}..{hi}");
        assert_eq!(v.events.count, 2000);
        assert!((v.events.sum_delay / 2000.0 - mean).abs() < 2e-4);
        assert!(v.events.min_delay <= lo && v.events.max_delay >= hi - 2e-4);
        // Without the servo's variation, the delay is set by where the command falls in the frame.
        let mut v = Valve::new((0.15, 0.15), 0.0, 3);
        let p = v.frame_phase;
        v.command(true, 10.0 + p + 0.001);
        v.update(10.0 + p + 0.001 + 0.15 + 0.009 - 1e-9);
        assert!(!v.open);
        v.update(10.0 + p + 0.001 + 0.15 + 0.009 + 1e-9);
        assert!(v.open, "19 ms to the next pulse, less half a frame");
    }

    #[test]
    fn valve_changes_apply_in_order() {
        let mut v = Valve::new((0.1, 0.2), 0.002, 1);
        v.command(true, 1.0);
        v.update(1.0 + v.latency - 0.015);
        assert!(!v.open);
        v.update(1.0 + v.latency + 0.015);
        assert!(v.open);
        v.command(false, 2.0);
        v.command(true, 2.01);
        v.update(2.05);
        assert!(v.open);
        v.update(2.5);
        assert!(v.open && v.commanded());
        assert_eq!(v.events.count, 3);
    }
}
