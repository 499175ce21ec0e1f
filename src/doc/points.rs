//! Reading lists of points with messages that say what is wrong with a point: `[1, 2, 3]` is
//! "point 4 has 3 numbers: a point is [x, y]", not serde's "trailing characters".

use super::Point;
use serde::Deserializer;
use serde::de::{self, SeqAccess, Visitor};
use std::fmt;

/// One `[x, y]`, counting what it holds.
struct OnePoint(Point);

impl<'de> de::Deserialize<'de> for OnePoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Result<Point, usize>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a point [x, y]")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut p = [0.0; 2];
                let mut n = 0;
                while let Some(v) = seq.next_element::<f64>()? {
                    if n < 2 {
                        p[n] = v;
                    }
                    n += 1;
                }
                Ok(if n == 2 { Ok(p) } else { Err(n) })
            }
        }
        match d.deserialize_seq(V)? {
            Ok(p) => Ok(OnePoint(p)),
            Err(n) => Err(de::Error::custom(format!("COUNT {n}"))),
        }
    }
}

/// A list of points, as a visitor.
struct Points;

impl<'de> Visitor<'de> for Points {
    type Value = Vec<Point>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a list of points [[x, y], ...]")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 16));
        loop {
            match seq.next_element::<OnePoint>() {
                Ok(Some(p)) => out.push(p.0),
                Ok(None) => return Ok(out),
                Err(e) => {
                    let msg = e.to_string();
                    let k = out.len();
                    return Err(match msg.strip_prefix("COUNT ") {
                        Some(n) => {
                            let n = n.split_whitespace().next().unwrap_or(n);
                            let numbers = if n == "1" { "number" } else { "numbers" };
                            de::Error::custom(format!("point {k} has {n} {numbers}: a point is [x, y]"))
                        }
                        None => e,
                    });
                }
            }
        }
    }
}

/// `points`.
pub fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Point>, D::Error> {
    d.deserialize_seq(Points)
}

/// `lead_in`, `lead_out`: optional, but when present a list of points (not `null`, as the
/// schema has it).
pub fn de_opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<Point>>, D::Error> {
    de(d).map(Some)
}

/// `rings`: a list of lists of points.
pub fn de_rings<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<Point>>, D::Error> {
    struct Ring(Vec<Point>);
    impl<'de> de::Deserialize<'de> for Ring {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            de(d).map(Ring)
        }
    }
    struct Rings;
    impl<'de> Visitor<'de> for Rings {
        type Value = Vec<Vec<Point>>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a list of rings [[[x, y], ...], ...]")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            loop {
                match seq.next_element::<Ring>() {
                    Ok(Some(r)) => out.push(r.0),
                    Ok(None) => return Ok(out),
                    Err(e) => return Err(e),
                }
            }
        }
    }
    d.deserialize_seq(Rings)
}
