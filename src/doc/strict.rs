//! Field readers that hold the document to its JSON Schema (docs/path-document.schema.json):
//! an optional field, when present, has its type (`null` is not "absent"), and an integer may be
//! written `1.0` (JSON Schema counts a number with a zero fraction as an integer).

use serde::de::{self, Deserialize, Deserializer, Visitor};
use std::fmt;
use std::marker::PhantomData;

/// An optional field that, when present, must hold a `T` (not `null`).
pub fn present<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    T::deserialize(d).map(Some)
}

/// Integer types the document uses.
pub trait Int: TryFrom<u64> + Sized {
    /// Its largest value, for the message.
    const MAX: u64;
}
impl Int for u32 {
    const MAX: u64 = u32::MAX as u64;
}
impl Int for usize {
    const MAX: u64 = usize::MAX as u64;
}

struct IntVisitor<T>(PhantomData<T>);

impl<T: Int> IntVisitor<T> {
    fn fit<E: de::Error>(v: u64) -> Result<T, E> {
        T::try_from(v).map_err(|_| E::custom(format!("{v} is out of range (0 to {})", T::MAX)))
    }
}

impl<'de, T: Int> Visitor<'de> for IntVisitor<T> {
    type Value = T;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an integer from 0 to {}", T::MAX)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<T, E> {
        Self::fit(v)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<T, E> {
        u64::try_from(v)
            .map_err(|_| {
                E::custom(format!(
                    "{v} is negative: expected an integer from 0 to {}",
                    T::MAX
                ))
            })
            .and_then(Self::fit)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<T, E> {
        // 2^53: beyond it a float no longer holds every integer.
        if v.fract() == 0.0 && (0.0..=9_007_199_254_740_992.0).contains(&v) {
            Self::fit(v as u64)
        } else {
            Err(E::custom(format!("{v} is not an integer from 0 to {}", T::MAX)))
        }
    }
}

/// An integer field (`3` or `3.0`).
pub fn int<'de, D: Deserializer<'de>, T: Int>(d: D) -> Result<T, D::Error> {
    d.deserialize_any(IntVisitor(PhantomData))
}

/// An optional integer field: present, an integer.
pub fn opt_int<'de, D: Deserializer<'de>, T: Int>(d: D) -> Result<Option<T>, D::Error> {
    int(d).map(Some)
}

/// A pair of integers (a flight's `[first, end)` range).
pub fn int_pair<'de, D: Deserializer<'de>>(d: D) -> Result<[usize; 2], D::Error> {
    struct One(usize);
    impl<'de> Deserialize<'de> for One {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            int(d).map(One)
        }
    }
    let [a, b] = <[One; 2]>::deserialize(d)?;
    Ok([a.0, b.0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    struct T {
        #[serde(default, deserialize_with = "opt_int")]
        n: Option<u32>,
        #[serde(default, deserialize_with = "present")]
        s: Option<String>,
        #[serde(default, deserialize_with = "int_pair")]
        r: [usize; 2],
    }

    fn read(text: &str) -> Result<T, String> {
        serde_json::from_str::<T>(text).map_err(|e| e.to_string())
    }

    #[test]
    fn integers_may_carry_a_zero_fraction_and_optionals_may_not_be_null() {
        let t = read(r#"{"n": 3.0, "s": "x", "r": [1, 2.0]}"#).unwrap();
        assert_eq!((t.n, t.s.as_deref(), t.r), (Some(3), Some("x"), [1, 2]));
        let t = read("{}").unwrap();
        assert_eq!((t.n, t.s, t.r), (None, None, [0, 0]));
        for (text, says) in [
            (r#"{"n": 1.5}"#, "1.5 is not an integer"),
            (r#"{"n": -1}"#, "-1 is negative"),
            (
                r#"{"n": 5000000000}"#,
                "5000000000 is out of range (0 to 4294967295)",
            ),
            (r#"{"n": null}"#, "expected an integer"),
            (r#"{"s": null}"#, "invalid type: null"),
            (r#"{"r": [1]}"#, "invalid length 1"),
        ] {
            let e = read(text).expect_err(text);
            assert!(e.contains(says), "{text}: {e}");
        }
    }
}
