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

/// `s` as exactly `n` finite comma-separated numbers, else a usage error naming `--flag`.
pub fn numbers(s: &str, flag: &str, n: usize) -> Result<Vec<f64>> {
    let bad = || Error::Usage(format!("--{flag} {s}: expected {n} comma-separated numbers"));
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad())?;
    if v.len() != n || !v.iter().all(|x| x.is_finite()) {
        return Err(bad());
    }
    Ok(v)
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
    fn numbers_wants_exactly_n_finite_values() {
        assert_eq!(numbers(" 1, -2.5 ,3", "start", 3).unwrap(), vec![1.0, -2.5, 3.0]);
        let msg = "--start 1,2: expected 3 comma-separated numbers";
        assert_eq!(usage(numbers("1,2", "start", 3)), msg);
        assert_eq!(
            usage(numbers("1,x,3", "start", 3)),
            "--start 1,x,3: expected 3 comma-separated numbers"
        );
        assert_eq!(
            usage(numbers("1,inf", "valve-latency", 2)),
            "--valve-latency 1,inf: expected 2 comma-separated numbers"
        );
    }
}
