//! Battery and paint projected forward, and the early warnings.
//!
//! [`Energy`] keeps the battery readings of the flight and answers "does this much more flying,
//! plus the way home and the landing, fit?": the loaded cell voltage projected along its
//! measured slope must stay above the floor, and the remaining charge along its measured drain
//! must stay above the reserve. [`Paint`] counts grams from valve-open time and the cap's flow.

use super::telemetry::Battery;

/// Battery limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryLimits {
    /// Cells in series (`None`: from the first reading, ceil(V / 4.25)).
    pub cells: Option<u32>,
    /// Loaded cell voltage that must remain at the end of the way home, V.
    pub min_cell: f64,
    /// Loaded cell voltage that is warned, V.
    pub warn_cell: f64,
    /// Charge held back, percent.
    pub reserve: f64,
    /// Current that is warned, A.
    pub max_current: f64,
}

impl Default for BatteryLimits {
    fn default() -> Self {
        BatteryLimits {
            cells: None,
            min_cell: 3.5,
            warn_cell: 3.6,
            reserve: 25.0,
            max_current: 80.0,
        }
    }
}

/// The battery over the flight.
#[derive(Debug, Clone, Default)]
pub struct Energy {
    /// The limits.
    pub limits: BatteryLimits,
    cells: Option<u32>,
    history: Vec<(f64, Battery)>,
}

fn slope(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mt = points.iter().map(|p| p.0).sum::<f64>() / n;
    let mv = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mt).powi(2)).sum();
    if sxx < 1e-9 {
        return None;
    }
    Some(points.iter().map(|p| (p.0 - mt) * (p.1 - mv)).sum::<f64>() / sxx)
}

impl Energy {
    /// A battery watched with `limits`.
    pub fn new(limits: BatteryLimits) -> Energy {
        Energy {
            limits,
            cells: limits.cells,
            history: Vec::new(),
        }
    }

    /// Takes a reading at vehicle time `t` (`flying`: only readings under load project).
    pub fn reading(&mut self, t: f64, b: Battery, flying: bool) {
        if self.cells.is_none() && b.voltage > 1.0 {
            self.cells = Some((b.voltage / 4.25).ceil().max(1.0) as u32);
        }
        if flying {
            if self.history.last().is_none_or(|h| t - h.0 >= 0.2) {
                self.history.push((t, b));
            }
            // Two minutes of history are enough for a slope.
            let keep = self.history.iter().position(|h| t - h.0 < 120.0).unwrap_or(0);
            self.history.drain(..keep);
        }
    }

    /// Cells in series.
    pub fn cells(&self) -> u32 {
        self.cells.unwrap_or(1)
    }

    /// Voltage per cell of a reading.
    pub fn cell(&self, b: &Battery) -> f64 {
        b.voltage / f64::from(self.cells())
    }

    /// Why `seconds` more of flying would not fit, given the latest reading `b`; `None` if it
    /// fits.
    pub fn short_for(&self, b: &Battery, seconds: f64) -> Option<String> {
        let cell = self.cell(b);
        let span = self.history.last().map_or(0.0, |l| l.0) - self.history.first().map_or(0.0, |f| f.0);
        let window: Vec<&(f64, Battery)> = self
            .history
            .iter()
            .filter(|h| self.history.last().is_some_and(|l| l.0 - h.0 <= 30.0))
            .collect();
        let vs: Vec<(f64, f64)> = window.iter().map(|h| (h.0, self.cell(&h.1))).collect();
        let dv = if span >= 10.0 {
            slope(&vs).unwrap_or(0.0).min(0.0)
        } else {
            0.0
        };
        let projected = cell + dv * seconds;
        if projected < self.limits.min_cell {
            return Some(format!(
                "battery: {cell:.2} V a cell now, {projected:.2} V projected after {seconds:.0} s more (floor {:.2} V)",
                self.limits.min_cell
            ));
        }
        if b.remaining >= 0.0 {
            let rs: Vec<(f64, f64)> = self
                .history
                .iter()
                .filter(|h| h.1.remaining >= 0.0)
                .map(|h| (h.0, h.1.remaining))
                .collect();
            let drain = if span >= 10.0 {
                -slope(&rs).unwrap_or(0.0).min(0.0)
            } else {
                0.0
            };
            let left = b.remaining - drain * seconds;
            if left < self.limits.reserve {
                return Some(format!(
                    "battery: {:.0}% left, {left:.0}% projected after {seconds:.0} s more (reserve {:.0}%)",
                    b.remaining, self.limits.reserve
                ));
            }
        }
        None
    }

    /// Early warnings for a reading: low voltage, high current.
    pub fn warnings(&self, b: &Battery) -> Vec<(&'static str, String)> {
        let mut w = Vec::new();
        let cell = self.cell(b);
        if cell < self.limits.warn_cell {
            w.push((
                "low-voltage",
                format!("battery low: {:.1} V ({cell:.2} V a cell under load)", b.voltage),
            ));
        }
        if b.current > self.limits.max_current {
            w.push((
                "high-current",
                format!("battery current high: {:.0} A", b.current),
            ));
        }
        w
    }
}

/// The paint in the can.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paint {
    /// Grams in the can at take-off.
    pub grams: f64,
    /// Grams sprayed so far.
    pub used: f64,
}

impl Paint {
    /// Grams left.
    pub fn left(&self) -> f64 {
        (self.grams - self.used).max(0.0)
    }

    /// Why a pass needing `need` grams would not fit (5 % margin), `None` if it fits.
    pub fn short_for(&self, need: f64) -> Option<String> {
        if need * 1.05 > self.left() {
            Some(format!(
                "paint: {:.1} g left in the can, the next path needs {:.1} g",
                self.left(),
                need
            ))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(v: f64, rem: f64) -> Battery {
        Battery {
            voltage: v,
            current: 30.0,
            remaining: rem,
        }
    }

    #[test]
    fn cells_come_from_the_first_reading_and_a_falling_voltage_is_projected() {
        let mut e = Energy::new(BatteryLimits::default());
        e.reading(0.0, b(25.1, 100.0), false);
        assert_eq!(e.cells(), 6);
        // 23.4 V falling 0.01 V/s: fine for 30 s, not for 300 s.
        for k in 0..100 {
            let t = f64::from(k);
            e.reading(t, b(23.4 - 0.01 * t, 90.0 - 0.05 * t), true);
        }
        let now = b(23.4 - 0.99, 85.0);
        assert!(e.short_for(&now, 10.0).is_none());
        let why = e.short_for(&now, 300.0).unwrap();
        assert!(why.contains("V a cell"), "{why}");
    }

    #[test]
    fn the_reserve_is_kept() {
        let mut e = Energy::new(BatteryLimits::default());
        for k in 0..60 {
            let t = f64::from(k);
            e.reading(t, b(24.0, 60.0 - 0.5 * t), true);
        }
        let now = b(24.0, 30.5);
        assert!(e.short_for(&now, 2.0).is_none());
        assert!(e.short_for(&now, 20.0).unwrap().contains("reserve"));
    }

    #[test]
    fn warnings_for_low_voltage_and_high_current() {
        let e = Energy::new(BatteryLimits {
            cells: Some(6),
            ..BatteryLimits::default()
        });
        assert!(e.warnings(&b(24.0, 50.0)).is_empty());
        let w = e.warnings(&Battery {
            voltage: 21.0,
            current: 95.0,
            remaining: 40.0,
        });
        assert_eq!(w.len(), 2);
    }

    #[test]
    fn paint_is_counted_with_a_margin() {
        let p = Paint {
            grams: 10.0,
            used: 6.0,
        };
        assert!(p.short_for(3.0).is_none());
        assert!(p.short_for(3.9).unwrap().contains("4.0 g left"));
    }
}
