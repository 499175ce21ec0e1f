//! The pilot's radio and RC_CHANNELS_OVERRIDE, as ArduPilot reads them.
//!
//! The radio is always there (the seed's crew keeps a pilot on the transmitter): sticks centred
//! (1500) but the throttle, which rests low (1000) unless the pilot holds it; the mode switch on
//! channel FLTMODE_CH. RC_CHANNELS_OVERRIDE replaces channels as ArduPilot does: channels 1-8
//! with 0 released and 65535 left alone; channels 9-18 with 0 and 65535 left alone and 65534
//! released. An override that is not renewed within RC_OVERRIDE_TIME seconds lapses. What the
//! autopilot reads ([`Rc::channel`]) is the override where one holds, else the radio.

/// Number of RC channels.
pub const CHANNELS: usize = 18;

/// Stick centre, µs.
pub const MID: u16 = 1500;
/// Throttle low, µs.
pub const LOW: u16 = 1000;

/// The radio and the overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct Rc {
    /// What the pilot's transmitter sends, µs, channels 1-18.
    pub radio: [u16; CHANNELS],
    overrides: [Option<(u16, f64)>; CHANNELS],
}

impl Rc {
    /// Sticks centred, throttle low, the mode switch at `mode_pwm` on `mode_channel` (1-based).
    pub fn new(mode_channel: usize, mode_pwm: u16) -> Rc {
        let mut radio = [MID; CHANNELS];
        radio[2] = LOW;
        radio[5..].fill(LOW);
        if (1..=CHANNELS).contains(&mode_channel) {
            radio[mode_channel - 1] = mode_pwm;
        }
        Rc {
            radio,
            overrides: [None; CHANNELS],
        }
    }

    /// Applies one RC_CHANNELS_OVERRIDE received at `t`; `values` are channels 1-18 as sent.
    pub fn apply_override(&mut self, values: [u16; CHANNELS], t: f64) {
        for (i, &v) in values.iter().enumerate() {
            let release = if i < 8 { v == 0 } else { v == u16::MAX - 1 };
            let ignore = v == u16::MAX || (i >= 8 && v == 0);
            if release {
                self.overrides[i] = None;
            } else if !ignore {
                self.overrides[i] = Some((v, t));
            }
        }
    }

    /// Drops overrides older than `timeout` seconds at `t` (`timeout` <= 0: they never lapse).
    pub fn expire(&mut self, t: f64, timeout: f64) {
        if timeout <= 0.0 {
            return;
        }
        for o in &mut self.overrides {
            if o.is_some_and(|(_, at)| t - at > timeout) {
                *o = None;
            }
        }
    }

    /// What channel `n` (1-based) reads now, µs.
    pub fn channel(&self, n: usize) -> u16 {
        if !(1..=CHANNELS).contains(&n) {
            return 0;
        }
        self.overrides[n - 1].map_or(self.radio[n - 1], |(v, _)| v)
    }

    /// True while channel `n` is overridden.
    pub fn overridden(&self, n: usize) -> bool {
        (1..=CHANNELS).contains(&n) && self.overrides[n - 1].is_some()
    }

    /// The throttle stick as -1 (low) .. 1 (high), 0 in the centre dead zone (1450-1550), as
    /// ArduPilot's climb-rate modes read it.
    pub fn climb_stick(&self) -> f64 {
        let v = f64::from(self.channel(3).clamp(1000, 2000));
        let dz = 50.0;
        if v < 1500.0 - dz {
            (v - (1500.0 - dz)) / (500.0 - dz)
        } else if v > 1500.0 + dz {
            (v - (1500.0 + dz)) / (500.0 - dz)
        } else {
            0.0
        }
    }

    /// The throttle stick as 0 (low) .. 1 (high).
    pub fn throttle(&self) -> f64 {
        (f64::from(self.channel(3).clamp(1000, 2000)) - 1000.0) / 1000.0
    }
}

/// The switch position (1-6) of a mode channel reading `pwm`, as ArduPilot bands it.
pub fn switch_position(pwm: u16) -> u8 {
    match pwm {
        0..=1230 => 1,
        1231..=1360 => 2,
        1361..=1490 => 3,
        1491..=1620 => 4,
        1621..=1749 => 5,
        _ => 6,
    }
}

/// A PWM in the middle of switch position `pos` (1-6).
pub fn position_pwm(pos: u8) -> u16 {
    [1165, 1295, 1425, 1555, 1685, 1815][usize::from(pos.clamp(1, 6)) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_follow_the_mavlink_rules_and_lapse() {
        let mut rc = Rc::new(5, position_pwm(1));
        assert_eq!((rc.channel(3), rc.channel(5), rc.channel(1)), (1000, 1165, 1500));
        let mut v = [u16::MAX; CHANNELS];
        v[2] = 1500;
        v[4] = position_pwm(3);
        v[9] = 0; // channel 10: 0 is "leave alone" above channel 8
        rc.apply_override(v, 1.0);
        assert_eq!((rc.channel(3), rc.channel(5), rc.channel(10)), (1500, 1425, 1000));
        assert!(rc.overridden(5) && !rc.overridden(10));
        // 0 releases channels 1-8; 65535 leaves them alone.
        let mut v = [u16::MAX; CHANNELS];
        v[4] = 0;
        rc.apply_override(v, 2.0);
        assert_eq!(rc.channel(5), 1165, "released to the radio's switch");
        assert_eq!(rc.channel(3), 1500, "throttle still overridden");
        rc.expire(4.5, 3.0);
        assert_eq!(rc.channel(3), 1000, "lapsed after RC_OVERRIDE_TIME");
        let mut v = [u16::MAX; CHANNELS];
        v[11] = 1700;
        rc.apply_override(v, 5.0);
        assert_eq!(rc.channel(12), 1700);
        v[11] = u16::MAX - 1;
        rc.apply_override(v, 5.1);
        assert_eq!(rc.channel(12), 1000, "65534 releases channels 9-18");
    }

    #[test]
    fn sticks_and_switch_positions_read_as_ardupilot_reads_them() {
        let mut rc = Rc::new(5, 1165);
        assert_eq!(rc.climb_stick(), -1.0);
        assert_eq!(rc.throttle(), 0.0);
        rc.radio[2] = 1520;
        assert_eq!(rc.climb_stick(), 0.0, "dead zone");
        rc.radio[2] = 2000;
        assert_eq!(rc.climb_stick(), 1.0);
        for pos in 1..=6 {
            assert_eq!(switch_position(position_pwm(pos)), pos);
        }
        assert_eq!(switch_position(1230), 1);
        assert_eq!(switch_position(1750), 6);
    }
}
