//! Whether a document's `flights` still fit its paths, and what a tool does when they do not.
//!
//! `flights` name path indices. They fit the paths they were planned for when they cover every
//! path, in order and without gaps (the first starts at path 0, each starts where the one before
//! ended, the last ends at the last path), and every path of a flight has the flight's colour
//! (one can per flight). A document whose paths were cut, reordered or added to by hand (`jq
//! '.paths |= .[10:20]'`) keeps flights that no longer fit: *stale* flights.
//!
//! - [`check`] says whether they fit; [`crate::doc::validate`] (so [`crate::doc::read_str`])
//!   refuses stale flights, for a tool that flies them.
//! - [`crate::doc::read_str_lenient`] drops them instead and says so ([`StaleFlights`]): every
//!   tool that reads a document through [`crate::cli`] does this, since a document without
//!   flights is one every tool already handles (it is what `plan-spray` takes), while flights that
//!   point at the wrong paths are not.
//! - `select` ([`crate::plan::select`]) takes part of a plan properly: whole flights are kept
//!   (renumbered), a flight it cuts makes it drop them all.
//!
//! ```
//! use muralist::doc::{self, Cap, Color, Document, Flight, Path, Role};
//! let mut d = Document::default();
//! for i in 0..3 {
//!     let y = i as f64;
//!     d.paths.push(Path::new(format!("p{i}"), Role::Stroke, Color::BLACK, Cap::Thin, 0.02,
//!         vec![[0.0, y], [1.0, y]]));
//! }
//! d.flights.push(Flight::new([0, 3], Color::BLACK, 10.0, 60.0));
//! doc::flights::check(&d).unwrap();
//! d.paths.truncate(2); // as `jq 'del(.paths[2])'` would
//! let e = doc::flights::check(&d).unwrap_err();
//! assert_eq!(e.to_string(), "flights[0].paths: [0, 3) is not a non-empty range within the 2 paths");
//! ```

use super::{Document, Flight};
use crate::error::{Error, Result, Warning};

/// Checks that the flights fit the paths (see the module docs); the error names the first
/// flight that does not.
pub fn check(doc: &Document) -> Result<()> {
    if doc.flights.is_empty() {
        return Ok(());
    }
    let n = doc.paths.len();
    let mut next = 0;
    for (i, f) in doc.flights.iter().enumerate() {
        let [a, b] = f.paths;
        let at = format!("flights[{i}].paths");
        if a >= b || b > n {
            return Err(Error::invalid(
                at,
                format!("[{a}, {b}) is not a non-empty range within the {n} paths"),
            ));
        }
        if a < next {
            return Err(Error::invalid(at, "overlaps the previous flight"));
        }
        if a > next {
            return Err(Error::invalid(
                at,
                format!("paths {next}..{a} are in no flight: flights cover every path, in order"),
            ));
        }
        if let Some(k) = (a..b).find(|&k| doc.paths[k].color != f.color) {
            let p = &doc.paths[k];
            return Err(Error::invalid(
                format!("flights[{i}].color"),
                format!(
                    "path {k} ({}) is {}, not the flight's colour {}: one can per flight",
                    p.id, p.color, f.color
                ),
            ));
        }
        next = b;
    }
    if next < n {
        return Err(Error::invalid(
            "flights",
            format!("paths {next}..{n} are in no flight: flights cover every path, in order"),
        ));
    }
    Ok(())
}

/// Flights a lenient reader dropped because they no longer fit the paths.
#[derive(Debug)]
pub struct StaleFlights {
    /// The flights as they were in the document.
    pub flights: Vec<Flight>,
    /// Why they do not fit (the first problem, located like any validation error).
    pub reason: Error,
}

impl StaleFlights {
    /// The warning a tool prints when it drops them.
    pub fn warning(&self) -> Warning {
        let (at, what) = match &self.reason {
            Error::Invalid { at, what, .. } => (at.clone(), what.clone()),
            other => (String::new(), other.to_string()),
        };
        Warning::new(
            at,
            format!(
                "{what}: the {} flight(s) were planned for other paths (cut or reordered by hand?) \
                 and are dropped; take part of a plan with `select`, or run plan-spray again",
                self.flights.len()
            ),
        )
        .of_kind("stale flights dropped")
    }
}

/// Drops the flights when they do not fit the paths, and says which and why.
pub fn drop_stale(doc: &mut Document) -> Option<StaleFlights> {
    let reason = check(doc).err()?;
    Some(StaleFlights {
        flights: std::mem::take(&mut doc.flights),
        reason,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Path, Role};

    const RED: Color = Color([200, 0, 0]);
    const BLUE: Color = Color([0, 0, 200]);

    /// Paths red, red, blue, blue in two flights.
    fn plan() -> Document {
        let mut d = Document::default();
        for (i, c) in [RED, RED, BLUE, BLUE].into_iter().enumerate() {
            let y = i as f64;
            d.paths.push(Path::new(
                format!("p{i}"),
                Role::Stroke,
                c,
                Cap::Thin,
                0.02,
                vec![[0.0, y], [1.0, y]],
            ));
        }
        d.flights = vec![
            Flight::new([0, 2], RED, 5.0, 60.0),
            Flight::new([2, 4], BLUE, 5.0, 60.0),
        ];
        d
    }

    fn msg(d: &Document) -> String {
        check(d).unwrap_err().to_string()
    }

    #[test]
    fn flights_that_cover_the_paths_in_their_colours_fit() {
        check(&plan()).unwrap();
        check(&Document::default()).unwrap();
    }

    #[test]
    fn cut_added_and_reordered_paths_make_flights_stale() {
        let mut d = plan();
        d.paths.remove(1);
        assert_eq!(
            msg(&d),
            "flights[0].color: path 1 (p2) is #0000c8, not the flight's colour #c80000: one can per flight"
        );
        let mut d = plan();
        d.paths.truncate(3);
        assert!(msg(&d).starts_with("flights[1].paths: [2, 4) is not a non-empty range within the 3"));
        let mut d = plan();
        d.paths.push(d.paths[3].clone());
        d.paths[4].id = "p4".into();
        assert_eq!(
            msg(&d),
            "flights: paths 4..5 are in no flight: flights cover every path, in order"
        );
        let mut d = plan();
        d.paths.reverse();
        assert!(msg(&d).starts_with("flights[0].color: path 0 (p3)"));
    }

    #[test]
    fn gaps_and_overlaps_are_named() {
        let mut d = plan();
        d.flights[1].paths = [3, 4];
        assert_eq!(
            msg(&d),
            "flights[1].paths: paths 2..3 are in no flight: flights cover every path, in order"
        );
        let mut d = plan();
        d.flights[0].paths = [1, 2];
        assert!(msg(&d).starts_with("flights[0].paths: paths 0..1 are in no flight"));
        let mut d = plan();
        d.flights[1].paths = [1, 4];
        assert_eq!(msg(&d), "flights[1].paths: overlaps the previous flight");
    }

    #[test]
    fn drop_stale_takes_the_flights_and_keeps_everything_else() {
        let mut d = plan();
        assert!(drop_stale(&mut d).is_none());
        assert_eq!(d.flights.len(), 2);
        d.paths.truncate(3);
        let stale = drop_stale(&mut d).unwrap();
        assert!(d.flights.is_empty());
        assert_eq!(d.paths.len(), 3);
        assert_eq!(stale.flights.len(), 2);
        let w = stale.warning();
        assert_eq!(w.at, "flights[1].paths");
        assert!(
            w.what.contains("the 2 flight(s) were planned for other paths"),
            "{}",
            w.what
        );
        assert_eq!(w.key(), "stale flights dropped");
    }
}
