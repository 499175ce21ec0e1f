//! Faults on a timeline: `KIND@T[:DURATION[:SIZE]]`, seconds of simulated time; `SIZE` only for
//! `gust` (its speed towards the wall, m/s; 6 when not given).
//!
//! | kind           | effect                                                                    | default duration |
//! |----------------|---------------------------------------------------------------------------|------------------|
//! | `rc-takeover`  | the pilot flips the mode switch: mode goes to LOITER (stays there)       | instant          |
//! | `link-loss`    | no MAVLink in or out                                                      | 5 s              |
//! | `position-loss`| the positioning stops; after 3 s the EKF failsafe lands                   | 5 s              |
//! | `battery-sag`  | the pack's internal resistance is multiplied by 6                          | to the end       |
//! | `paint-out`    | the can is empty from T on                                                 | to the end       |
//! | `gust`         | an extra gust towards the wall, SIZE m/s (6), arriving as a step           | 2 s              |

use crate::error::{Error, Result};

/// The kinds of fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// The pilot takes over: mode becomes LOITER.
    RcTakeover,
    /// The MAVLink link is cut.
    LinkLoss,
    /// The position estimate stops.
    PositionLoss,
    /// The battery sags under load.
    BatterySag,
    /// The can runs empty.
    PaintOut,
    /// A strong gust towards the wall.
    Gust,
}

impl FaultKind {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::RcTakeover => "rc-takeover",
            FaultKind::LinkLoss => "link-loss",
            FaultKind::PositionLoss => "position-loss",
            FaultKind::BatterySag => "battery-sag",
            FaultKind::PaintOut => "paint-out",
            FaultKind::Gust => "gust",
        }
    }

    fn default_duration(self) -> f64 {
        match self {
            FaultKind::RcTakeover => 0.0,
            FaultKind::LinkLoss | FaultKind::PositionLoss => 5.0,
            FaultKind::BatterySag | FaultKind::PaintOut => f64::INFINITY,
            FaultKind::Gust => 2.0,
        }
    }
}

/// One fault on the timeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// What happens.
    pub kind: FaultKind,
    /// When it starts, s.
    pub at: f64,
    /// How long it lasts, s (`inf`: to the end).
    pub duration: f64,
    /// A gust's speed towards the wall, m/s (`None`: [`GUST_SPEED`]); no other kind has a size.
    pub size: Option<f64>,
}

/// The gust fault's speed towards the wall when none is given, m/s.
pub const GUST_SPEED: f64 = 6.0;

impl Fault {
    /// Parses `KIND@T[:DURATION[:SIZE]]`.
    pub fn parse(s: &str) -> Result<Fault> {
        let bad =
            |what: &str| Error::Usage(format!("--fault {s}: {what} (expected KIND@T[:DURATION[:SIZE]])"));
        let (kind, rest) = s.split_once('@').ok_or_else(|| bad("missing @T"))?;
        let kind = [
            FaultKind::RcTakeover,
            FaultKind::LinkLoss,
            FaultKind::PositionLoss,
            FaultKind::BatterySag,
            FaultKind::PaintOut,
            FaultKind::Gust,
        ]
        .into_iter()
        .find(|k| k.name() == kind)
        .ok_or_else(|| {
            bad("unknown kind; one of rc-takeover, link-loss, position-loss, battery-sag, paint-out, gust")
        })?;
        let (at, dur) = match rest.split_once(':') {
            Some((a, d)) => (a, Some(d)),
            None => (rest, None),
        };
        let (dur, size) = match dur.map(|d| d.split_once(':')) {
            Some(Some((d, z))) => (Some(d), Some(z)),
            Some(None) => (dur, None),
            None => (None, None),
        };
        let num = |x: &str| x.parse::<f64>().ok().filter(|v| v.is_finite() && *v >= 0.0);
        let at = num(at).ok_or_else(|| bad("T must be a number of seconds >= 0"))?;
        let duration = match dur {
            Some(d) => num(d).ok_or_else(|| bad("DURATION must be a number of seconds >= 0"))?,
            None => kind.default_duration(),
        };
        let size = match size {
            None => None,
            Some(_) if kind != FaultKind::Gust => return Err(bad("only a gust has a SIZE")),
            Some(z) => Some(
                z.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v > 0.0 && *v <= 30.0)
                    .ok_or_else(|| bad("SIZE must be a gust speed in m/s, over 0 and at most 30"))?,
            ),
        };
        Ok(Fault {
            kind,
            at,
            duration,
            size,
        })
    }

    /// True while the fault acts at time `t`.
    pub fn active(&self, t: f64) -> bool {
        t >= self.at && t < self.at + self.duration
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_with_default_and_given_durations() {
        let f = Fault::parse("link-loss@12.5").unwrap();
        assert_eq!((f.kind, f.at, f.duration), (FaultKind::LinkLoss, 12.5, 5.0));
        assert!(f.active(13.0) && !f.active(17.5) && !f.active(12.0));
        let f = Fault::parse("gust@3:0.5").unwrap();
        assert_eq!((f.kind, f.duration), (FaultKind::Gust, 0.5));
        assert!(Fault::parse("paint-out@1").unwrap().active(1e9));
        let f = Fault::parse("gust@3:0.5:2.5").unwrap();
        assert_eq!((f.duration, f.size), (0.5, Some(2.5)));
        assert_eq!(Fault::parse("gust@3").unwrap().size, None);
        for bad in [
            "gust",
            "wobble@3",
            "gust@-1",
            "gust@x",
            "gust@1:y",
            "gust@1:2:0",
            "gust@1:2:x",
            "gust@1:2:31",
            "link-loss@1:2:3",
        ] {
            assert!(Fault::parse(bad).is_err(), "{bad}");
        }
    }
}
