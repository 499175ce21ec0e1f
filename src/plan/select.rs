//! `select`: part of a plan, as a plan: paths by index range, flight, id, colour, SVG source,
//! role or cap, with `flights` kept or dropped so that the result is a document every tool
//! accepts (a `jq` subset keeps flights that point at the wrong paths; see
//! [`crate::doc::flights`]).
//!
//! # What is selected
//! Each criterion picks a set of paths; the values of one criterion add up (`--color
//! '#aa0000,#0000aa'` is either colour, `--paths 0..10 --paths 40..50` both ranges) and different
//! criteria narrow each other (`--flight 3 --role stroke`: the strokes of flight 3). `--invert`
//! keeps what the criteria do not pick. Without any criterion everything is kept. The paths keep
//! their drawing order and everything in them (leads, speed, spray, unknown fields).
//!
//! - `--paths A..B` are indices in `paths` (from 0, half-open, as `fly --paths`); `A..`, `..B`,
//!   `A..=B` and `N` work too.
//! - `--flight N` (or `A..B`) are flights numbered from 1, as in `plan-spray`'s summary.
//! - `--ids` and `--source` match exactly, or by prefix when the value ends in `*` (`p12*` is
//!   `p12` and its pieces `p12.1`, `p12.2`; `r3.*` the infill lines of region `r3`).
//!
//! Regions (not yet infilled) are kept by `--ids`, `--color` and `--source` as paths are; the
//! other criteria name paths only, so with any of them no region is kept (with a warning when
//! some are lost), or, with `--invert`, every region.
//!
//! # Flights
//! A flight the selection takes whole is kept, with its range renumbered and all its fields
//! (paint, time, can, unknown fields: its figures still hold, for the same paths flown the same
//! way; its `can` still counts the cans of the whole plan). When the selection cuts a flight (takes
//! some of its paths but not all), that flight's paint and time no longer hold and the rest would
//! not cover the paths, so all flights are dropped, with a warning naming the flight: run
//! `plan-spray` on the selection to plan its flights. Stale flights (cut by hand before) are
//! dropped by the reader already, so `--flight` then finds none.
//!
//! # Bad selections
//! A range or flight beyond the document, an id or source that matches nothing, and `--flight`
//! on a document without flights are usage errors (exit 2) naming the value: they are typos or
//! the wrong file. A colour, role or cap that matches nothing, and a selection that keeps
//! nothing, are warnings (an empty document is a valid answer).
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Flight, Path, Role};
//! use muralist::plan::select::{Options, flight_range, run};
//! let red = Color([200, 0, 0]);
//! let mut doc = Document::default();
//! for i in 0..4 {
//!     let y = i as f64;
//!     doc.paths.push(Path::new(format!("p{i}"), Role::Stroke, red, Cap::Thin, 0.02,
//!         vec![[0.0, y], [1.0, y]]));
//! }
//! doc.flights = vec![Flight::new([0, 2], red, 5.0, 60.0), Flight::new([2, 4], red, 6.0, 70.0)];
//! let opts = Options { flight: vec![flight_range("2").unwrap()], ..Options::default() };
//! let (out, stats) = run(doc, &opts, &mut muralist::report::Quiet).unwrap();
//! assert_eq!(out.paths.iter().map(|p| p.id.as_str()).collect::<Vec<_>>(), ["p2", "p3"]);
//! assert_eq!((out.flights[0].paths, out.flights[0].paint_g), ([0, 2], 6.0));
//! assert_eq!(stats.to_string(), "kept 2 of 4 paths; 1 of 2 flights kept whole");
//! ```

use crate::args;
use crate::doc::{Cap, Color, Document, Role};
use crate::error::{Error, Result, Warning};
use crate::plan::Stage;
use crate::report::Report;
use std::fmt;
use std::ops::Range;

/// What to keep: the `select` options.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Paths by index in `paths`, from 0: a half-open range A..B (also A.., ..B, A..=B) or one
    /// index N; repeatable.
    #[arg(long, value_name = "A..B", value_parser = args::range)]
    pub paths: Vec<Range<usize>>,
    /// Flights by number, from 1 as in plan-spray's summary: N, or a range A..B (A..=B, A..);
    /// repeatable. (Stored from 0: flight 1 is `0..1`.)
    #[arg(long, value_name = "N", value_parser = flight_range)]
    pub flight: Vec<Range<usize>>,
    /// Paths (and regions) by id, comma-separated; a value ending in `*` matches by prefix
    /// (`p12*`: p12 and its pieces p12.1, p12.2).
    #[arg(long, value_name = "ID,..", value_delimiter = ',')]
    pub ids: Vec<String>,
    /// Paths (and regions) by colour, comma-separated #rrggbb.
    #[arg(
        long = "color",
        alias = "colour",
        value_name = "#RRGGBB,..",
        value_delimiter = ','
    )]
    pub colors: Vec<Color>,
    /// Paths (and regions) by the SVG element they came from (`source`), comma-separated; a value
    /// ending in `*` matches by prefix.
    #[arg(long, value_name = "ID,..", value_delimiter = ',')]
    pub source: Vec<String>,
    /// Paths by role: stroke, fill or erase, comma-separated.
    #[arg(long, value_name = "ROLE,..", value_delimiter = ',', value_parser = args::role)]
    pub role: Vec<Role>,
    /// Paths by cap: thin or wide, comma-separated.
    #[arg(long, value_name = "CAP,..", value_delimiter = ',', value_parser = args::cap)]
    pub cap: Vec<Cap>,
    /// Keep what the criteria do not pick.
    #[arg(long)]
    pub invert: bool,
}

impl Default for Options {
    fn default() -> Self {
        args::defaults()
    }
}

/// Parses a flight number or range counted from 1 (`3`, `2..4`, `2..=4`, `2..`, `..3`) into
/// 0-based indices.
pub fn flight_range(s: &str) -> std::result::Result<Range<usize>, String> {
    let Some((a, b)) = s.trim().split_once("..") else {
        let n = flight_number(s)?;
        return Ok(n - 1..n);
    };
    let number = |v: &str| {
        let v = v.trim();
        v.parse::<usize>().ok().filter(|&n| n >= 1).ok_or_else(|| {
            format!("'{v}' is not a flight number in '{s}' (flights are numbered from 1, as in plan-spray's summary)")
        })
    };
    // Counted from 1, the end excluded.
    let start = if a.trim().is_empty() { 1 } else { number(a)? };
    let end = if let Some(b) = b.strip_prefix('=') {
        number(b)?
            .checked_add(1)
            .ok_or_else(|| format!("'{s}' is out of range"))?
    } else if b.trim().is_empty() {
        usize::MAX
    } else {
        number(b)?
    };
    if start >= end {
        return Err(format!(
            "'{s}' is an empty range of flights: the end must come after the start"
        ));
    }
    let end = if end == usize::MAX { end } else { end - 1 };
    Ok(start - 1..end)
}

/// Parses one flight number, counted from 1 as in plan-spray's summary (`fly --flight`).
pub fn flight_number(s: &str) -> std::result::Result<usize, String> {
    s.trim().parse::<usize>().ok().filter(|&n| n >= 1).ok_or_else(|| {
        format!("'{s}' is not a flight number (flights are numbered from 1, as in plan-spray's summary)")
    })
}

/// Whether `id` matches `pattern`: exactly, or by prefix when the pattern ends in `*`.
pub fn id_matches(pattern: &str, id: &str) -> bool {
    match pattern.strip_suffix('*') {
        Some(prefix) => id.starts_with(prefix),
        None => id == pattern,
    }
}

/// What `select` did.
#[derive(Debug, Clone, PartialEq)]
pub struct Stats {
    /// Paths kept.
    pub paths: usize,
    /// Paths in the input.
    pub paths_in: usize,
    /// Regions kept.
    pub regions: usize,
    /// Regions in the input.
    pub regions_in: usize,
    /// Flights kept whole (renumbered).
    pub flights: usize,
    /// Flights in the input.
    pub flights_in: usize,
    /// The first flight the selection cut (0-based), when it cut one (then no flight is kept).
    pub cut: Option<usize>,
}

impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "kept {} of {} paths", self.paths, self.paths_in)?;
        if self.regions_in > 0 {
            write!(f, " and {} of {} regions", self.regions, self.regions_in)?;
        }
        if self.flights_in > 0 {
            match self.cut {
                Some(k) => write!(
                    f,
                    "; flights dropped (flight {} is cut): run plan-spray on the selection",
                    k + 1
                )?,
                None => write!(f, "; {} of {} flights kept whole", self.flights, self.flights_in)?,
            }
        }
        Ok(())
    }
}

/// The `select` stage.
pub struct Select;

impl Stage for Select {
    const NAME: &'static str = "select";
    type Options = Options;
    type Stats = Stats;

    fn check(_opts: &Options) -> Result<()> {
        Ok(())
    }

    fn run(doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
        run(doc, opts, report)
    }
}

/// Which paths (by index) and regions the options pick, before `--invert`; checks every value
/// against the document.
fn picks(doc: &Document, o: &Options, report: &mut dyn Report) -> Result<(Vec<bool>, Vec<bool>)> {
    let n = doc.paths.len();
    let mut paths = vec![true; n];
    let mut regions = vec![true; doc.regions.len()];
    let narrow = |keep: &mut Vec<bool>, pick: &dyn Fn(usize) -> bool| {
        for (i, k) in keep.iter_mut().enumerate() {
            *k = *k && pick(i);
        }
    };
    if !o.paths.is_empty() {
        for r in &o.paths {
            let open = r.end == usize::MAX;
            if r.start >= n || (!open && r.end > n) {
                return Err(Error::Usage(format!(
                    "--paths {}: the document has {n} paths (0..{n})",
                    show_range(r)
                )));
            }
        }
        narrow(&mut paths, &|i| o.paths.iter().any(|r| r.contains(&i)));
    }
    if !o.flight.is_empty() {
        let nf = doc.flights.len();
        if nf == 0 {
            return Err(Error::Usage(
                "--flight: the document has no flights (run plan-spray, or select by --paths)".into(),
            ));
        }
        for r in &o.flight {
            let open = r.end == usize::MAX;
            if r.start >= nf || (!open && r.end > nf) {
                let shown = if r.end == r.start + 1 {
                    format!("{}", r.start + 1)
                } else if open {
                    format!("{}..", r.start + 1)
                } else {
                    format!("{}..{}", r.start + 1, r.end + 1)
                };
                return Err(Error::Usage(format!(
                    "--flight {shown}: the document has {nf} flights (1 to {nf})"
                )));
            }
        }
        let of: Vec<Option<usize>> = (0..n)
            .map(|i| doc.flights.iter().position(|f| f.paths[0] <= i && i < f.paths[1]))
            .collect();
        narrow(&mut paths, &|i| {
            of[i].is_some_and(|k| o.flight.iter().any(|r| r.contains(&k)))
        });
    }
    if !o.ids.is_empty() {
        for pat in &o.ids {
            let any = doc.paths.iter().any(|p| id_matches(pat, &p.id))
                || doc.regions.iter().any(|r| id_matches(pat, &r.id));
            if !any {
                return Err(Error::Usage(format!(
                    "--ids {pat}: no path or region has this id"
                )));
            }
        }
        narrow(&mut paths, &|i| {
            o.ids.iter().any(|p| id_matches(p, &doc.paths[i].id))
        });
        narrow(&mut regions, &|i| {
            o.ids.iter().any(|p| id_matches(p, &doc.regions[i].id))
        });
    }
    if !o.source.is_empty() {
        let src = |s: &Option<String>, pat: &str| s.as_deref().is_some_and(|s| id_matches(pat, s));
        for pat in &o.source {
            let any = doc.paths.iter().any(|p| src(&p.source, pat))
                || doc.regions.iter().any(|r| src(&r.source, pat));
            if !any {
                return Err(Error::Usage(format!(
                    "--source {pat}: no path or region came from this SVG element"
                )));
            }
        }
        narrow(&mut paths, &|i| {
            o.source.iter().any(|p| src(&doc.paths[i].source, p))
        });
        narrow(&mut regions, &|i| {
            o.source.iter().any(|p| src(&doc.regions[i].source, p))
        });
    }
    if !o.colors.is_empty() {
        for c in &o.colors {
            if !doc.paths.iter().any(|p| p.color == *c) && !doc.regions.iter().any(|r| r.color == *c) {
                report.warn(
                    Warning::new("--color", format!("no path or region is {c}")).of_kind("colour not found"),
                );
            }
        }
        narrow(&mut paths, &|i| o.colors.contains(&doc.paths[i].color));
        narrow(&mut regions, &|i| o.colors.contains(&doc.regions[i].color));
    }
    if !o.role.is_empty() {
        for r in &o.role {
            if !doc.paths.iter().any(|p| p.role == *r) {
                report.warn(Warning::new("--role", format!("no path is a {}", role_name(*r))));
            }
        }
        narrow(&mut paths, &|i| o.role.contains(&doc.paths[i].role));
    }
    if !o.cap.is_empty() {
        for c in &o.cap {
            if !doc.paths.iter().any(|p| p.cap == *c) {
                report.warn(Warning::new(
                    "--cap",
                    format!("no path has the {} cap", cap_name(*c)),
                ));
            }
        }
        narrow(&mut paths, &|i| o.cap.contains(&doc.paths[i].cap));
    }
    let path_only = !(o.paths.is_empty() && o.flight.is_empty() && o.role.is_empty() && o.cap.is_empty());
    if path_only {
        regions.iter_mut().for_each(|k| *k = false);
    }
    Ok((paths, regions))
}

fn show_range(r: &Range<usize>) -> String {
    if r.end == usize::MAX {
        format!("{}..", r.start)
    } else if r.end == r.start + 1 {
        r.start.to_string()
    } else {
        format!("{}..{}", r.start, r.end)
    }
}

fn role_name(r: Role) -> &'static str {
    match r {
        Role::Stroke => "stroke",
        Role::Fill => "fill",
        Role::Erase => "erase",
    }
}

fn cap_name(c: Cap) -> &'static str {
    match c {
        Cap::Thin => "thin",
        Cap::Wide => "wide",
    }
}

/// The stage: keeps the selected paths and regions, and the flights taken whole (see the
/// module docs).
pub fn run(mut doc: Document, opts: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
    let (mut paths, mut regions) = picks(&doc, opts, report)?;
    if opts.invert {
        paths.iter_mut().for_each(|k| *k = !*k);
        regions.iter_mut().for_each(|k| *k = !*k);
    }
    let path_only =
        !(opts.paths.is_empty() && opts.flight.is_empty() && opts.role.is_empty() && opts.cap.is_empty());
    let regions_lost = regions.iter().filter(|k| !**k).count();
    if path_only && !opts.invert && regions_lost > 0 {
        report.warn(Warning::new(
            "regions",
            format!(
                "{regions_lost} region(s) left out: --paths, --flight, --role and --cap select paths only"
            ),
        ));
    }
    let mut stats = Stats {
        paths: paths.iter().filter(|k| **k).count(),
        paths_in: paths.len(),
        regions: regions.iter().filter(|k| **k).count(),
        regions_in: regions.len(),
        flights: 0,
        flights_in: doc.flights.len(),
        cut: None,
    };
    // Flights: whole ones renumbered, a cut one drops them all.
    let mut new_index = vec![usize::MAX; paths.len()];
    let mut next = 0;
    for (i, k) in paths.iter().enumerate() {
        if *k {
            new_index[i] = next;
            next += 1;
        }
    }
    stats.cut = doc.flights.iter().position(|f| {
        let taken = (f.paths[0]..f.paths[1]).filter(|&i| paths[i]).count();
        taken > 0 && taken < f.paths[1] - f.paths[0]
    });
    let flights = std::mem::take(&mut doc.flights);
    if let Some(k) = stats.cut {
        let f = &flights[k];
        let taken = (f.paths[0]..f.paths[1]).filter(|&i| paths[i]).count();
        report.warn(Warning::new(
            format!("flights[{k}]"),
            format!(
                "the selection cuts flight {} (paths {}..{}: {taken} of its {} paths): its paint and \
                 time no longer hold, so the {} flight(s) are dropped; run plan-spray on the selection",
                k + 1,
                f.paths[0],
                f.paths[1],
                f.paths[1] - f.paths[0],
                flights.len()
            ),
        ));
    } else {
        for mut f in flights {
            if paths[f.paths[0]] {
                f.paths = [new_index[f.paths[0]], new_index[f.paths[1] - 1] + 1];
                doc.flights.push(f);
            }
        }
        stats.flights = doc.flights.len();
    }
    let mut keep = paths.iter();
    doc.paths.retain(|_| *keep.next().expect("one flag per path"));
    let mut keep = regions.iter();
    doc.regions.retain(|_| *keep.next().expect("one flag per region"));
    if stats.paths == 0 && stats.regions == 0 && stats.paths_in + stats.regions_in > 0 {
        report.warn(Warning::new(
            "",
            "the selection keeps nothing: the document is empty",
        ));
    }
    Ok((doc, stats))
}

/// The path indices a drawing focuses on (`preview --paths` / `--flight`), checked against the
/// document: `paths` as given (an open end runs to the last path), or the paths of the flights
/// `flights` (0-based indices of `doc.flights`); `None` when neither is given.
pub fn focus(
    doc: &Document,
    paths: Option<&Range<usize>>,
    flights: Option<&Range<usize>>,
) -> Result<Option<Range<usize>>> {
    let n = doc.paths.len();
    if let Some(r) = paths {
        let open = r.end == usize::MAX;
        if r.start >= n || (!open && r.end > n) {
            return Err(Error::Usage(format!(
                "--paths: {}..{} is outside the document's {n} paths (0..{n})",
                r.start,
                if open { String::new() } else { r.end.to_string() }
            )));
        }
        return Ok(Some(r.start..r.end.min(n)));
    }
    if let Some(r) = flights {
        let nf = doc.flights.len();
        if nf == 0 {
            return Err(Error::Usage(
                "--flight: the document has no flights (run plan-spray, or use --paths)".into(),
            ));
        }
        let open = r.end == usize::MAX;
        if r.start >= nf || (!open && r.end > nf) {
            return Err(Error::Usage(format!(
                "--flight: the document has {nf} flights (1 to {nf})"
            )));
        }
        let fl = &doc.flights[r.start..r.end.min(nf)];
        return Ok(Some(fl[0].paths[0]..fl[fl.len() - 1].paths[1]));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{FillRule, Flight, Path, Region};
    use crate::report::Collect;

    const RED: Color = Color([200, 0, 0]);
    const BLUE: Color = Color([0, 0, 200]);

    /// Six paths: p0..p2 red strokes (flight 1: p0, p1; flight 2: p2), p3, p4 blue fills (flight
    /// 3), p5 a blue stroke (flight 4); p1 came from SVG element `gull`, p3 and p4 from `sea`.
    fn plan() -> Document {
        let mut d = Document::default();
        let spec = [
            (RED, Role::Stroke, Cap::Thin, None),
            (RED, Role::Stroke, Cap::Thin, Some("gull")),
            (RED, Role::Stroke, Cap::Thin, None),
            (BLUE, Role::Fill, Cap::Wide, Some("sea")),
            (BLUE, Role::Fill, Cap::Wide, Some("sea")),
            (BLUE, Role::Stroke, Cap::Thin, None),
        ];
        for (i, (c, role, cap, src)) in spec.into_iter().enumerate() {
            let y = i as f64;
            let mut p = Path::new(format!("p{i}"), role, c, cap, 0.02, vec![[0.0, y], [1.0, y]]);
            p.source = src.map(String::from);
            p.speed = Some(0.5);
            d.paths.push(p);
        }
        d.flights = vec![
            Flight::new([0, 2], RED, 1.0, 10.0),
            Flight::new([2, 3], RED, 2.0, 20.0),
            Flight::new([3, 5], BLUE, 3.0, 30.0),
            Flight::new([5, 6], BLUE, 4.0, 40.0),
        ];
        d.flights[2].extra.insert("pilot".into(), "kim".into());
        crate::doc::validate(&d).unwrap();
        d
    }

    fn sel(o: Options) -> (Document, Stats, Collect) {
        let mut r = Collect::new();
        let (d, s) = run(plan(), &o, &mut r).unwrap();
        crate::doc::validate(&d).unwrap();
        (d, s, r)
    }

    fn ids(d: &Document) -> Vec<&str> {
        d.paths.iter().map(|p| p.id.as_str()).collect()
    }

    #[test]
    fn whole_flights_are_kept_renumbered_with_their_fields() {
        let (d, s, r) = sel(Options {
            flight: vec![flight_range("2..=3").unwrap()],
            ..Options::default()
        });
        assert_eq!(ids(&d), ["p2", "p3", "p4"]);
        let ranges: Vec<[usize; 2]> = d.flights.iter().map(|f| f.paths).collect();
        assert_eq!(ranges, [[0, 1], [1, 3]]);
        assert_eq!((d.flights[0].paint_g, d.flights[1].time_s), (2.0, 30.0));
        assert_eq!(d.flights[1].extra["pilot"], "kim");
        assert_eq!(d.paths[0].speed, Some(0.5));
        assert_eq!((s.flights, s.cut), (2, None));
        assert!(r.warnings.is_empty());
    }

    #[test]
    fn a_cut_flight_drops_all_flights_with_a_warning() {
        let (d, s, r) = sel(Options {
            paths: vec![std::ops::Range { start: 1, end: 4 }],
            ..Options::default()
        });
        assert_eq!(ids(&d), ["p1", "p2", "p3"]);
        assert!(d.flights.is_empty());
        assert_eq!(s.cut, Some(0));
        assert!(r.any("the selection cuts flight 1 (paths 0..2: 1 of its 2 paths)"));
        assert_eq!(
            s.to_string(),
            "kept 3 of 6 paths; flights dropped (flight 1 is cut): run plan-spray on the selection"
        );
    }

    #[test]
    fn criteria_narrow_each_other_and_values_add_up() {
        let (d, ..) = sel(Options {
            colors: vec![BLUE],
            role: vec![Role::Stroke],
            ..Options::default()
        });
        assert_eq!(ids(&d), ["p5"]);
        assert_eq!(d.flights[0].paths, [0, 1]);
        let (d, ..) = sel(Options {
            paths: vec![0..1, 5..usize::MAX],
            ..Options::default()
        });
        assert_eq!(ids(&d), ["p0", "p5"]);
        let (d, ..) = sel(Options {
            source: vec!["se*".into()],
            ..Options::default()
        });
        assert_eq!(ids(&d), ["p3", "p4"]);
        assert_eq!(d.flights.len(), 1);
        let (d, ..) = sel(Options {
            ids: vec!["p1".into(), "p2".into()],
            invert: true,
            ..Options::default()
        });
        assert_eq!(ids(&d), ["p0", "p3", "p4", "p5"]);
        assert!(d.flights.is_empty(), "flight 1 is cut");
        let (d, ..) = sel(Options {
            cap: vec![Cap::Wide],
            invert: true,
            ..Options::default()
        });
        assert_eq!(ids(&d), ["p0", "p1", "p2", "p5"]);
        assert_eq!(d.flights.len(), 3);
    }

    #[test]
    fn no_criterion_keeps_everything() {
        let (d, s, r) = sel(Options::default());
        assert_eq!(d, plan());
        assert_eq!(s.to_string(), "kept 6 of 6 paths; 4 of 4 flights kept whole");
        assert!(r.warnings.is_empty());
    }

    #[test]
    fn bad_values_are_usage_errors_naming_them() {
        let err = |o: Options| run(plan(), &o, &mut Collect::new()).unwrap_err();
        let e = err(Options {
            paths: vec![std::ops::Range { start: 4, end: 9 }],
            ..Options::default()
        });
        assert_eq!(e.to_string(), "--paths 4..9: the document has 6 paths (0..6)");
        assert_eq!(e.exit_code(), 2);
        let e = err(Options {
            flight: vec![flight_range("5").unwrap()],
            ..Options::default()
        });
        assert_eq!(e.to_string(), "--flight 5: the document has 4 flights (1 to 4)");
        let e = err(Options {
            ids: vec!["p9*".into()],
            ..Options::default()
        });
        assert_eq!(e.to_string(), "--ids p9*: no path or region has this id");
        let mut d = plan();
        d.flights.clear();
        let e = run(
            d,
            &Options {
                flight: vec![std::ops::Range { start: 0, end: 1 }],
                ..Options::default()
            },
            &mut Collect::new(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("no flights"));
        assert!(flight_range("0").unwrap_err().contains("numbered from 1"));
        assert_eq!(flight_range("..3"), Ok(0..2));
        assert_eq!(flight_range("2.."), Ok(1..usize::MAX));
    }

    #[test]
    fn bad_flight_numbers_are_called_flights_not_paths() {
        assert_eq!(flight_range("3"), Ok(2..3));
        assert_eq!(flight_range("2..4"), Ok(1..3));
        assert_eq!(flight_range("2..=4"), Ok(1..4));
        for (bad, want) in [
            ("abc", "'abc' is not a flight number (flights are numbered from 1"),
            ("-3", "'-3' is not a flight number (flights are numbered from 1"),
            ("0", "'0' is not a flight number (flights are numbered from 1"),
            (
                "x..3",
                "'x' is not a flight number in 'x..3' (flights are numbered from 1",
            ),
            ("0..3", "'0' is not a flight number in '0..3'"),
            ("2..=y", "'y' is not a flight number in '2..=y'"),
            ("3..2", "'3..2' is an empty range of flights"),
        ] {
            let e = flight_range(bad).unwrap_err();
            assert!(e.contains(want), "{bad}: {e}");
            assert!(!e.contains("path"), "{bad}: {e}");
        }
        assert_eq!(flight_number("2"), Ok(2));
        for bad in ["-3", "abc", "2..3", "0", ""] {
            let e = flight_number(bad).unwrap_err();
            assert_eq!(
                e,
                format!(
                    "'{bad}' is not a flight number (flights are numbered from 1, as in plan-spray's summary)"
                )
            );
        }
    }

    #[test]
    fn unmatched_colours_and_empty_selections_warn() {
        let (d, _, r) = sel(Options {
            colors: vec![Color([1, 2, 3])],
            ..Options::default()
        });
        assert!(d.paths.is_empty());
        assert!(r.any("no path or region is #010203"));
        assert!(r.any("keeps nothing"));
    }

    #[test]
    fn regions_follow_ids_colours_and_sources_only() {
        let mut d = plan();
        d.flights.clear();
        let sq = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let mut r0 = Region::new("r0", BLUE, FillRule::Nonzero, vec![sq.clone()]);
        r0.source = Some("sea".into());
        d.regions = vec![r0, Region::new("r1", RED, FillRule::Nonzero, vec![sq])];
        let go = |o: Options| {
            let mut r = Collect::new();
            let (d, _) = run(d.clone(), &o, &mut r).unwrap();
            (d.regions.iter().map(|r| r.id.clone()).collect::<Vec<_>>(), r)
        };
        let (kept, _) = go(Options {
            colors: vec![BLUE],
            ..Options::default()
        });
        assert_eq!(kept, ["r0"]);
        let (kept, _) = go(Options {
            source: vec!["sea".into()],
            ..Options::default()
        });
        assert_eq!(kept, ["r0"]);
        let (kept, _) = go(Options {
            ids: vec!["r1".into()],
            ..Options::default()
        });
        assert_eq!(kept, ["r1"]);
        let (kept, r) = go(Options {
            paths: vec![std::ops::Range { start: 0, end: 2 }],
            ..Options::default()
        });
        assert!(kept.is_empty());
        assert!(r.any("2 region(s) left out"));
        let (kept, _) = go(Options {
            paths: vec![std::ops::Range { start: 0, end: 2 }],
            invert: true,
            ..Options::default()
        });
        assert_eq!(kept, ["r0", "r1"]);
    }

    #[test]
    fn a_focus_is_checked_against_the_document() {
        let mut doc = Document::default();
        for i in 0..6 {
            doc.paths.push(crate::doc::Path::new(
                format!("p{i}"),
                crate::doc::Role::Stroke,
                crate::doc::Color::BLACK,
                crate::doc::Cap::Thin,
                0.02,
                vec![[0.0, f64::from(i)], [1.0, f64::from(i)]],
            ));
        }
        assert_eq!(focus(&doc, None, None).unwrap(), None);
        assert_eq!(focus(&doc, Some(&(2..usize::MAX)), None).unwrap(), Some(2..6));
        let e = focus(&doc, Some(&(4..7)), None).unwrap_err().to_string();
        assert!(
            e.contains("--paths: 4..7 is outside the document's 6 paths"),
            "{e}"
        );
        let e = focus(&doc, None, Some(&(0..1))).unwrap_err().to_string();
        assert!(e.contains("no flights"), "{e}");
        doc.flights.push(crate::doc::Flight::new(
            [0, 2],
            crate::doc::Color::BLACK,
            1.0,
            1.0,
        ));
        doc.flights.push(crate::doc::Flight::new(
            [2, 6],
            crate::doc::Color::BLACK,
            1.0,
            1.0,
        ));
        assert_eq!(focus(&doc, None, Some(&(1..2))).unwrap(), Some(2..6));
        assert_eq!(focus(&doc, None, Some(&(0..usize::MAX))).unwrap(), Some(0..6));
        let e = focus(&doc, None, Some(&(2..3))).unwrap_err().to_string();
        assert!(e.contains("has 2 flights (1 to 2)"), "{e}");
    }
}
