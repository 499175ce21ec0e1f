//! Which paths of a plan one `fly` run paints, and whether the plan can be flown at all; the
//! same flags ([`Choice`]) tell `score` which flight's paths to score ([`pick`]: the indices
//! only, without fly's checks of speed, spray and colour).
//!
//! `--paths A..B` is a half-open range of path indices (as `flights[].paths` and plan-spray's
//! summary write them; `A..` runs to the end, a single `N` is one path), `--flight N` is the
//! N-th flight of plan-spray's summary (1-based, as the summary prints it), `--ids a,b` lists
//! path ids. Without any, the whole plan is flown when it has at most one flight; a plan of
//! several flights must name one (each flight is one can on the drone).
//!
//! A selection is refused (exit 2, nothing flown) when a chosen path has no `speed` or `spray`
//! (the plan did not go through `plan-spray`), when an index or id is not in the document, or
//! when it mixes colours (the drone carries one can).

use crate::doc::Document;
use crate::error::{Error, Result};

/// What the operator asked to fly.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Selection {
    /// The whole plan (one flight at most).
    All,
    /// Path indices `[first, end)`.
    Range(usize, usize),
    /// The N-th flight, 1-based.
    Flight(usize),
    /// Paths by id.
    Ids(Vec<String>),
}

/// The selection flags, shared by `fly` (what to paint) and `score` (what a flight painted).
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct Choice {
    /// Paths to fly (or score): a half-open range of indices A..B (or A.., or N).
    #[arg(long, value_name = "A..B", conflicts_with_all = ["flight", "ids"])]
    pub paths: Option<String>,
    /// The N-th flight of plan-spray's summary (1-based).
    #[arg(long, value_name = "N", conflicts_with = "ids", value_parser = crate::plan::select::flight_number)]
    pub flight: Option<usize>,
    /// Paths to fly (or score) by id, comma-separated.
    #[arg(long, value_name = "ID,..", value_delimiter = ',')]
    pub ids: Option<Vec<String>>,
}

impl Choice {
    /// The selection the flags make for a plan of `n` paths ([`Selection::All`] without any).
    pub fn selection(&self, n: usize) -> Result<Selection> {
        Ok(match (&self.paths, self.flight, &self.ids) {
            (Some(p), _, _) => {
                let (a, b) = parse_range(p)?;
                Selection::Range(a, b.unwrap_or(n))
            }
            (_, Some(f), _) => Selection::Flight(f),
            (_, _, Some(ids)) => Selection::Ids(ids.clone()),
            _ => Selection::All,
        })
    }
}

/// Parses `A..B`, `A..`, `A..=B` or `N` (path indices; `A..B` is half-open), with the shared
/// range parser ([`crate::args::range`]); `A..` runs to the end (`None`).
pub fn parse_range(s: &str) -> Result<(usize, Option<usize>)> {
    let r = crate::args::range(s).map_err(|e| Error::Usage(format!("--paths {s}: {e}")))?;
    Ok((r.start, (r.end != usize::MAX).then_some(r.end)))
}

/// The indices a selection picks, in drawing order, after checking that each can be flown.
pub fn select(doc: &Document, sel: &Selection) -> Result<Vec<usize>> {
    let picked = pick(doc, sel)?;
    if picked.is_empty() {
        return Err(Error::Usage("nothing to fly: the selection has no paths".into()));
    }
    for &i in &picked {
        let p = &doc.paths[i];
        if p.speed.is_none_or(|v| !(v > 0.0 && v.is_finite())) {
            return Err(Error::invalid(
                format!("paths[{i}]"),
                format!("path {} has no speed: run plan-spray before fly", p.id),
            ));
        }
        if p.spray.is_none() {
            return Err(Error::invalid(
                format!("paths[{i}]"),
                format!(
                    "path {} has no spray trigger points: run plan-spray before fly",
                    p.id
                ),
            ));
        }
    }
    let first = doc.paths[picked[0]].color;
    if let Some(&i) = picked.iter().find(|&&i| doc.paths[i].color != first) {
        return Err(Error::Usage(format!(
            "the selection mixes colours ({} and {} at path {i}, {}): the drone carries one can; fly one flight at a time",
            first, doc.paths[i].color, doc.paths[i].id
        )));
    }
    Ok(picked)
}

/// The indices a selection picks, in drawing order (each in the document; a plan of several
/// flights must be given a selection), whatever the paths are.
pub fn pick(doc: &Document, sel: &Selection) -> Result<Vec<usize>> {
    let n = doc.paths.len();
    let picked: Vec<usize> = match sel {
        Selection::All => {
            if doc.flights.len() > 1 {
                return Err(Error::Usage(format!(
                    "the plan has {} flights (one can each): choose one with --flight 1..{} or --paths A..B",
                    doc.flights.len(),
                    doc.flights.len()
                )));
            }
            (0..n).collect()
        }
        Selection::Range(a, b) => {
            if *b > n || a >= b {
                return Err(Error::Usage(format!(
                    "--paths {a}..{b}: the plan has paths 0..{n}"
                )));
            }
            (*a..*b).collect()
        }
        Selection::Flight(k) => {
            let f = k.checked_sub(1).and_then(|i| doc.flights.get(i)).ok_or_else(|| {
                Error::Usage(if doc.flights.is_empty() {
                    format!("--flight {k}: the plan has no flights (run plan-spray)")
                } else {
                    format!("--flight {k}: the plan has flights 1..{}", doc.flights.len())
                })
            })?;
            let [a, b] = f.paths;
            if b > n || a >= b {
                return Err(Error::invalid(
                    format!("flights[{}].paths", k - 1),
                    format!("[{a}, {b}] is outside the plan's {n} paths"),
                ));
            }
            (a..b).collect()
        }
        Selection::Ids(ids) => {
            let mut v = Vec::new();
            for id in ids {
                let i = doc
                    .path_index(id)
                    .ok_or_else(|| Error::Usage(format!("--ids: no path has the id `{id}`")))?;
                if !v.contains(&i) {
                    v.push(i);
                }
            }
            v.sort_unstable();
            v
        }
    };
    Ok(picked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Flight, Path, Role, Spray};

    fn plan(n: usize) -> Document {
        let mut d = Document::default();
        for i in 0..n {
            let mut p = Path::new(
                format!("p{i}"),
                Role::Stroke,
                Color([200, 0, 0]),
                Cap::Thin,
                0.04,
                vec![[0.0, i as f64], [1.0, i as f64]],
            );
            p.speed = Some(0.5);
            p.spray = Some(Spray {
                on: 0.0,
                off: 1.0,
                latency: 0.15,
                close_latency: None,
                extra: Default::default(),
            });
            d.paths.push(p);
        }
        d
    }

    #[test]
    fn ranges_parse_half_open() {
        assert_eq!(parse_range("0..40").unwrap(), (0, Some(40)));
        assert_eq!(parse_range("3..").unwrap(), (3, None));
        assert_eq!(parse_range("7").unwrap(), (7, Some(8)));
        assert_eq!(parse_range("2..=4").unwrap(), (2, Some(5)));
        for bad in ["a..b", "5..5", "9..2", "-1..3"] {
            assert!(parse_range(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn selections_pick_indices_and_refuse_what_is_not_there() {
        let mut d = plan(5);
        assert_eq!(select(&d, &Selection::All).unwrap(), vec![0, 1, 2, 3, 4]);
        assert_eq!(select(&d, &Selection::Range(1, 3)).unwrap(), vec![1, 2]);
        assert!(
            select(&d, &Selection::Range(3, 9))
                .unwrap_err()
                .to_string()
                .contains("0..5")
        );
        let ids = Selection::Ids(vec!["p4".into(), "p1".into()]);
        assert_eq!(select(&d, &ids).unwrap(), vec![1, 4]);
        let e = select(&d, &Selection::Ids(vec!["zz".into()])).unwrap_err();
        assert!(e.to_string().contains("`zz`"), "{e}");
        assert!(select(&d, &Selection::Flight(1)).is_err());
        for (a, b) in [(0, 2), (2, 5)] {
            d.flights.push(Flight::new([a, b], Color([200, 0, 0]), 1.0, 10.0));
        }
        assert_eq!(select(&d, &Selection::Flight(2)).unwrap(), vec![2, 3, 4]);
        assert!(select(&d, &Selection::Flight(3)).is_err());
        assert!(select(&d, &Selection::Flight(0)).is_err());
        let e = select(&d, &Selection::All).unwrap_err();
        assert!(e.to_string().contains("2 flights"), "{e}");
    }

    #[test]
    fn a_plan_without_speed_or_spray_or_with_two_colours_is_refused() {
        let mut d = plan(3);
        d.paths[1].speed = None;
        let e = select(&d, &Selection::All).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("p1 has no speed"), "{e}");
        let mut d = plan(3);
        d.paths[2].spray = None;
        assert!(
            select(&d, &Selection::Range(2, 3))
                .unwrap_err()
                .to_string()
                .contains("spray")
        );
        assert!(select(&d, &Selection::Range(0, 2)).is_ok());
        let mut d = plan(3);
        d.paths[2].color = Color([0, 0, 200]);
        let e = select(&d, &Selection::All).unwrap_err();
        assert!(e.to_string().contains("mixes colours"), "{e}");
    }
}
