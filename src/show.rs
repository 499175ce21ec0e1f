//! Numbers a crew reads: fixed decimals without `-0.00`, long durations in hours and minutes,
//! lengths in a sensible unit. Used by every summary line and table; [`plus_zero`] keeps `-0.0`
//! out of the JSON a tool writes.
//!
//! ```
//! use muralist::show::{fixed, minutes, metres, plus_zero};
//! assert_eq!(fixed(-0.001, 2), "0.00");
//! assert_eq!(plus_zero(-0.0).to_string(), "0");
//! assert_eq!(fixed(-1.239, 2), "-1.24");
//! assert_eq!(minutes(12.34), "12.3 min");
//! assert_eq!(minutes(0.5), "30 s");
//! assert_eq!(minutes(125.0), "2 h 05 min");
//! assert_eq!(metres(0.05), "0.050 m");
//! assert_eq!(metres(2e-6), "0.002 mm");
//! assert_eq!(metres(1234.5), "1234.5 m");
//! ```

/// `v` with `decimals` decimals; a value that rounds to zero prints without a minus sign.
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

/// `v`, with -0 as 0: the same number, but one that prints (and serialises) without a minus sign.
/// A sum of nothing is -0 (`[].iter().sum::<f64>()`), as is `-x` for an `x` of 0, so a total or a
/// bound a summary or a JSON writer reports goes through this.
pub fn plus_zero(v: f64) -> f64 {
    if v == 0.0 { 0.0 } else { v }
}

/// `v` rounded to `1 / per_unit` (`rounded(8.734000000000002, 1e4)` is 8.734), without -0: a
/// length, mass or area as a JSON file a crew reads holds it.
pub fn rounded(v: f64, per_unit: f64) -> f64 {
    plus_zero((v * per_unit).round() / per_unit)
}

/// Every number of a JSON value with -0 as 0 (see [`plus_zero`]), for a file written from a
/// whole structure (a camera file's rotation of a camera looking straight on has -0 terms).
pub fn json_plus_zero(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Number(n) if n.as_f64().is_some_and(|x| x == 0.0 && x.is_sign_negative()) => {
            *v = serde_json::json!(0.0);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(json_plus_zero),
        serde_json::Value::Object(o) => o.values_mut().for_each(json_plus_zero),
        _ => {}
    }
}

/// A duration given in minutes: `42 s` under a minute, `12.3 min` under an hour, `2 h 05 min`
/// from an hour on.
pub fn minutes(min: f64) -> String {
    if !min.is_finite() {
        return format!("{min} min");
    }
    if min < 0.995 {
        return format!("{} s", fixed(min * 60.0, 0));
    }
    if min < 59.95 {
        return format!("{} min", fixed(min, 1));
    }
    let total = min.round() as u64;
    format!("{} h {:02} min", total / 60, total % 60)
}

/// A duration given in seconds: `12.3 s` under a minute, else as [`minutes`].
pub fn seconds(s: f64) -> String {
    if s < 59.7 {
        format!("{} s", fixed(s, 1))
    } else {
        minutes(s / 60.0)
    }
}

/// A length in metres: `0.050 m` (three decimals, millimetres) from a millimetre up, `1234.5 m`
/// from a kilometre, and `0.002 mm` below a millimetre (so a tiny value never prints as 0.000).
pub fn metres(m: f64) -> String {
    let a = m.abs();
    if a != 0.0 && a < 1e-3 {
        format!("{} mm", fixed(m * 1e3, 3))
    } else if a >= 1e3 {
        format!("{} m", fixed(m, 1))
    } else {
        format!("{} m", fixed(m, 3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_numbers_lose_their_negative_zero() {
        let mut v = serde_json::json!({"rvec": [-0.0, 1.5, -0.0], "t": {"x": -0.0, "n": -2}, "s": "-0"});
        json_plus_zero(&mut v);
        assert_eq!(
            v.to_string(),
            r#"{"rvec":[0.0,1.5,0.0],"t":{"x":0.0,"n":-2},"s":"-0"}"#
        );
    }

    #[test]
    fn no_negative_zero() {
        for v in [-0.0, -0.0001, -0.004] {
            assert_eq!(fixed(v, 2), "0.00", "{v}");
        }
        assert_eq!(fixed(-0.006, 2), "-0.01");
        assert_eq!(fixed(-0.4, 0), "0");
        let empty: [f64; 0] = [];
        let sum = plus_zero(empty.iter().sum());
        assert!(sum == 0.0 && sum.is_sign_positive(), "{sum}");
        assert_eq!(serde_json::to_string(&plus_zero(-0.0)).unwrap(), "0.0");
        assert_eq!(plus_zero(-1.5), -1.5);
    }

    #[test]
    fn hours_from_an_hour_on() {
        assert_eq!(minutes(59.9), "59.9 min");
        assert_eq!(minutes(59.97), "1 h 00 min");
        assert_eq!(minutes(61.4), "1 h 01 min");
        assert_eq!(minutes(600.0), "10 h 00 min");
        assert_eq!(seconds(42.0), "42.0 s");
        assert_eq!(seconds(90.0), "1.5 min");
    }
}
