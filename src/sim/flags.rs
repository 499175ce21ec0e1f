//! Checks of the `sim` binary's flag values, shared by [`super::Config::check`] and the
//! output checks, so that every message names the flag the user typed.

use crate::error::{Error, Result};

/// `v` if it is finite and above zero, else a usage error naming `--flag`.
pub fn positive(v: f64, flag: &str) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::Usage(format!("--{flag} must be a number > 0, not {v}")))
    }
}

/// `--wind`: `X,Y,D` m/s in the wall frame, or one number along x (a clap value parser).
pub fn wind(s: &str) -> std::result::Result<[f64; 3], String> {
    let v = s
        .split(',')
        .map(crate::args::number)
        .collect::<std::result::Result<Vec<f64>, String>>()?;
    match v[..] {
        [x] => Ok([x, 0.0, 0.0]),
        [x, y, d] => Ok([x, y, d]),
        _ => Err(format!(
            "expected X,Y,D (m/s, wall frame) or one number along x, found {} numbers: '{s}'",
            v.len()
        )),
    }
}

/// `--valve-latency`: `S` seconds, or a range `MIN,MAX` to draw from (a clap value parser).
pub fn latency(s: &str) -> std::result::Result<[f64; 2], String> {
    let v = s
        .split(',')
        .map(crate::args::seconds)
        .collect::<std::result::Result<Vec<f64>, String>>()?;
    match v[..] {
        [l] => Ok([l, l]),
        [lo, hi] => Ok([lo, hi]),
        _ => Err(format!(
            "expected S or MIN,MAX seconds, found {} numbers: '{s}'",
            v.len()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn usage(r: Result<impl std::fmt::Debug>) -> String {
        match r {
            Err(Error::Usage(m)) => m,
            other => panic!("expected a usage error, got {other:?}"),
        }
    }

    #[test]
    fn positive_rejects_zero_negative_and_non_finite() {
        assert_eq!(usage(positive(0.0, "mass")), "--mass must be a number > 0, not 0");
        assert_eq!(
            usage(positive(-2.5, "tau")),
            "--tau must be a number > 0, not -2.5"
        );
        assert_eq!(
            usage(positive(f64::NAN, "dt")),
            "--dt must be a number > 0, not NaN"
        );
        assert_eq!(
            usage(positive(f64::INFINITY, "dt")),
            "--dt must be a number > 0, not inf"
        );
        assert_eq!(positive(0.25, "tau").unwrap(), 0.25);
    }

    #[test]
    fn wind_and_latency_take_one_value_or_the_full_set() {
        assert_eq!(wind("1.5").unwrap(), [1.5, 0.0, 0.0]);
        assert_eq!(wind(" 1, -2.5 ,3").unwrap(), [1.0, -2.5, 3.0]);
        assert!(wind("1,2").unwrap_err().contains("found 2 numbers"));
        assert!(wind("1,x,3").is_err() && wind("inf").is_err());
        assert_eq!(latency("0.15").unwrap(), [0.15, 0.15]);
        assert_eq!(latency("0.1,0.2").unwrap(), [0.1, 0.2]);
        assert!(latency("120ms").is_err());
        assert!(latency("1,2,3").unwrap_err().contains("found 3 numbers"));
    }
}
