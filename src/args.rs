//! Typed values for command-line options, shared by every tool, and the one way options get
//! their defaults.
//!
//! Each parser is a clap `value_parser` (`fn(&str) -> Result<T, String>`); its error says what
//! was expected, and clap names the flag. Lengths take a unit where an artist writes one:
//! `12`, `12m`, `1200cm`, `12000mm` are all 12 metres (a bare number is metres). Angles are
//! degrees on the command line (`30`, `30deg`, `0.5rad`) and radians inside the code.
//!
//! An option struct is a `clap::Args` whose defaults live in its `#[arg(default_value...)]`
//! attributes only; its `Default` is [`defaults`], which parses an empty command line, so the
//! library and the binary cannot disagree.
//!
//! ```
//! use muralist::args::{metres, positive_metres, numbers, range, degrees};
//! assert_eq!(metres("1200cm"), Ok(12.0));
//! assert_eq!(positive_metres("3000 mm"), Ok(3.0));
//! assert!(positive_metres("0").unwrap_err().contains("positive"));
//! assert_eq!(numbers::<3>("0,-1.5,2"), Ok([0.0, -1.5, 2.0]));
//! assert_eq!(numbers::<2>("1,2,3").unwrap_err(), "expected 2 numbers X,Y separated by commas, found 3: '1,2,3'");
//! assert_eq!(range("10..20"), Ok(10..20));
//! assert!((degrees("90").unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
//! ```

use crate::doc::MAX_COORD;
use std::ops::Range;

/// The default of an options struct: its clap defaults, parsed from an empty command line.
///
/// Panics only if the struct has a required argument or a default its own parser rejects: both
/// programming errors that every unit test calling `Default` catches.
pub fn defaults<T: clap::Args + clap::FromArgMatches>() -> T {
    let cmd = T::augment_args(clap::Command::new("defaults").no_binary_name(true));
    let matches = cmd
        .try_get_matches_from(std::iter::empty::<&str>())
        .unwrap_or_else(|e| panic!("an options struct's defaults must parse: {e}"));
    T::from_arg_matches(&matches).unwrap_or_else(|e| panic!("an options struct's defaults must parse: {e}"))
}

/// A finite number (no unit).
pub fn number(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("'{s}' is not a finite number"))
    }
}

/// A number > 0 (no unit).
pub fn positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive number, found {s}"))
    }
}

/// A number >= 0 (no unit).
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v >= 0.0 {
        Ok(v.abs())
    } else {
        Err(format!("must be a number >= 0, found {s}"))
    }
}

/// A length: a number with an optional unit `m`, `cm` or `mm` (default metres), in metres, at
/// most 100 km either way (more is a unit mistake).
pub fn metres(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (num, scale) = if let Some(n) = t.strip_suffix("mm") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("cm") {
        (n, 1e-2)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    let v: f64 = num.trim().parse().map_err(|_| {
        format!("'{s}' is not a length (a number of metres, or with a unit: 12m, 1200cm, 12000mm)")
    })?;
    let v = v * scale;
    if !v.is_finite() {
        return Err(format!("'{s}' is not a finite length"));
    }
    if v.abs() > MAX_COORD {
        return Err(format!(
            "{s} is more than {} km: check the unit",
            MAX_COORD / 1000.0
        ));
    }
    Ok(v)
}

/// A length > 0, metres (see [`metres`]).
pub fn positive_metres(s: &str) -> Result<f64, String> {
    let v = metres(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive length, found {s}"))
    }
}

/// A length >= 0, metres (see [`metres`]).
pub fn non_negative_metres(s: &str) -> Result<f64, String> {
    let v = metres(s)?;
    if v >= 0.0 {
        Ok(v.abs())
    } else {
        Err(format!("must be a length >= 0, found {s}"))
    }
}

/// An angle in degrees (`30`, `30deg`, `30°`) or radians (`0.5rad`), returned in radians.
pub fn degrees(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (num, to_rad) = if let Some(n) = t.strip_suffix("rad") {
        (n, 1.0)
    } else if let Some(n) = t.strip_suffix("deg").or_else(|| t.strip_suffix('°')) {
        (n, std::f64::consts::PI / 180.0)
    } else {
        (t, std::f64::consts::PI / 180.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not an angle (degrees, or with a unit: 30deg, 0.5rad)"))?;
    if !v.is_finite() {
        Err(format!("'{s}' is not a finite angle"))
    } else if v.abs() > 1e6 {
        let unit = if to_rad == 1.0 { "radians" } else { "degrees" };
        Err(format!("'{s}' is more than 1e6 {unit}"))
    } else {
        Ok(v * to_rad)
    }
}

/// Seconds >= 0, with an optional unit `s`, `min` or `h`, returned in seconds.
pub fn seconds(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (num, scale) = if let Some(n) = t.strip_suffix("min") {
        (n, 60.0)
    } else if let Some(n) = t.strip_suffix('h') {
        (n, 3600.0)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a time (seconds, or with a unit: 90s, 1.5min, 2h)"))?;
    let v = v * scale;
    if !(v.is_finite() && v >= 0.0) {
        return Err(format!("must be a finite time >= 0, found {s}"));
    }
    if v > 1e7 {
        return Err(format!("{s} is more than 100 days"));
    }
    Ok(v)
}

/// A duration > 0, as [`seconds`] reads it.
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    let v = seconds(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a time > 0, found {s}"))
    }
}

/// Names for the components of an `N`-number list, for messages that have no flag to name them.
fn component_names(n: usize) -> Vec<String> {
    let names: &[&str] = match n {
        1 => &["V"],
        2 => &["X", "Y"],
        3 => &["X", "Y", "Z"],
        4 => &["X0", "Y0", "X1", "Y1"],
        _ => return (1..=n).map(|i| format!("#{i}")).collect(),
    };
    names.iter().map(|s| s.to_string()).collect()
}

/// Exactly `N` finite numbers separated by commas (`X,Y`, `X,Y,D`, `X0,Y0,X1,Y1`); each may carry
/// a length unit (see [`metres`]) and comes back in metres. Messages call the components `X,Y`,
/// `X,Y,Z` or `X0,Y0,X1,Y1`; a flag's parser is [`Numbers`], which uses the flag's own names.
pub fn numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    named_numbers(s, &component_names(N))
}

/// [`numbers`] with the components named `names` in messages (`W`, `H` for `--wall W,H`).
pub fn named_numbers<const N: usize>(s: &str, names: &[String]) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} numbers {} separated by commas, found {}: '{s}'",
            names.join(","),
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for ((o, p), name) in out.iter_mut().zip(&parts).zip(names) {
        *o = metres(p).map_err(|e| format!("{name}: {e}"))?;
    }
    Ok(out)
}

/// The clap value parser of a flag taking `N` numbers (`--wall W,H`, `--origin X,Y`,
/// `--nozzle F,R,U`): [`numbers`], its messages naming the components as the flag's value name
/// does, so the help and the message cannot disagree (`--wall 12` says `expected 2 numbers W,H`,
/// `--wall 12,x` says `H: 'x' is not a length`). Without a value name of `N` comma-separated
/// names it falls back to [`numbers`]' own.
///
/// ```
/// use clap::Parser;
/// #[derive(Parser)]
/// struct A {
///     #[arg(long, value_name = "W,H", value_parser = muralist::args::Numbers::<2>)]
///     wall: [f64; 2],
/// }
/// assert_eq!(A::try_parse_from(["t", "--wall", "12,4m"]).unwrap().wall, [12.0, 4.0]);
/// let e = A::try_parse_from(["t", "--wall", "12,x"]).err().unwrap().to_string();
/// assert!(e.contains("H: 'x' is not a length"), "{e}");
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct Numbers<const N: usize>;

impl<const N: usize> clap::builder::TypedValueParser for Numbers<N> {
    type Value = [f64; N];

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<[f64; N], clap::Error> {
        let names: Vec<String> = arg
            .and_then(|a| a.get_value_names())
            .and_then(|v| v.first())
            .map(|n| n.as_str().split(',').map(str::to_string).collect::<Vec<_>>())
            .filter(|v| v.len() == N && v.iter().all(|n| !n.is_empty()))
            .unwrap_or_else(|| component_names(N));
        let parse = move |s: &str| named_numbers::<N>(s, &names);
        clap::builder::TypedValueParser::parse_ref(&parse, cmd, arg, value)
    }
}

/// Numbers as a flag takes them, `0,0,2`: the default of a [`Numbers`] flag written from the
/// value it stands for (`default_value = args::list(&Config::default().start)`), so the help
/// shows the library's default and no second copy of it.
pub fn list(v: &[f64]) -> String {
    // -0 shows as 0: the same number, and the one a crew types.
    v.iter()
        .map(|x| crate::show::plus_zero(*x).to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// A point `X,Y`, metres (see [`numbers`]).
pub fn pair(s: &str) -> Result<[f64; 2], String> {
    numbers::<2>(s)
}

/// A half-open range of indices: `A..B` (A to B-1), `A..=B` (A to B), `A..` (A to the end, as
/// `A..usize::MAX`), `..B`, or one index `N` (`N..N+1`). Empty ranges are refused.
pub fn range(s: &str) -> Result<Range<usize>, String> {
    let t = s.trim();
    let idx = |v: &str, what: &str| -> Result<usize, String> {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("'{v}' is not a {what} index (a whole number >= 0) in '{s}'"))
    };
    let r = if let Some((a, b)) = t.split_once("..") {
        let start = if a.is_empty() { 0 } else { idx(a, "first")? };
        let end = if let Some(b) = b.strip_prefix('=') {
            idx(b, "last")?
                .checked_add(1)
                .ok_or_else(|| format!("'{s}' is out of range"))?
        } else if b.is_empty() {
            usize::MAX
        } else {
            idx(b, "end")?
        };
        start..end
    } else {
        let n = idx(t, "path")?;
        n..n + 1
    };
    if r.start >= r.end {
        return Err(format!(
            "'{s}' is an empty range: the end must come after the start"
        ));
    }
    Ok(r)
}

/// A cap: `thin` or `wide` (`select --cap`, `sim --cap`).
pub fn cap(s: &str) -> Result<crate::doc::Cap, String> {
    match s.trim() {
        "thin" => Ok(crate::doc::Cap::Thin),
        "wide" => Ok(crate::doc::Cap::Wide),
        _ => Err(format!("'{s}' is not a cap: thin or wide")),
    }
}

/// A path's role: `stroke`, `fill` or `erase` (`select --role`).
pub fn role(s: &str) -> Result<crate::doc::Role, String> {
    match s.trim() {
        "stroke" => Ok(crate::doc::Role::Stroke),
        "fill" => Ok(crate::doc::Role::Fill),
        "erase" => Ok(crate::doc::Role::Erase),
        _ => Err(format!("'{s}' is not a role: stroke, fill or erase")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_take_units_and_refuse_junk() {
        assert_eq!(metres("12"), Ok(12.0));
        assert_eq!(metres("12m"), Ok(12.0));
        assert_eq!(metres(" 12 m "), Ok(12.0));
        assert!((metres("1200cm").unwrap() - 12.0).abs() < 1e-12);
        assert!((metres("-25mm").unwrap() + 0.025).abs() < 1e-15);
        for bad in ["", "m", "12ft", "1e9", "inf", "nan", "12 metres"] {
            assert!(metres(bad).is_err(), "{bad}");
        }
        assert!(metres("1e9").unwrap_err().contains("check the unit"));
        assert!(positive_metres("-1").is_err());
        assert_eq!(non_negative_metres("0"), Ok(0.0));
        assert_eq!(non_negative_metres("-0"), Ok(0.0));
    }

    #[test]
    fn angles_are_degrees_unless_radians() {
        assert!((degrees("180").unwrap() - std::f64::consts::PI).abs() < 1e-15);
        assert!((degrees("180deg").unwrap() - std::f64::consts::PI).abs() < 1e-15);
        assert!((degrees("45°").unwrap() - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
        assert_eq!(degrees("0.5rad"), Ok(0.5));
        assert!(degrees("north").is_err());
        assert_eq!(degrees("1e9"), Err("'1e9' is more than 1e6 degrees".to_string()));
        assert_eq!(
            degrees("-2e6deg"),
            Err("'-2e6deg' is more than 1e6 degrees".to_string())
        );
        assert_eq!(
            degrees("1e7rad"),
            Err("'1e7rad' is more than 1e6 radians".to_string())
        );
        assert_eq!(degrees("inf"), Err("'inf' is not a finite angle".to_string()));
        assert!(degrees("1e6").is_ok());
    }

    #[test]
    fn times_take_units() {
        assert_eq!(seconds("90"), Ok(90.0));
        assert_eq!(seconds("1.5min"), Ok(90.0));
        assert_eq!(seconds("2h"), Ok(7200.0));
        assert!(seconds("-1").is_err());
        assert!(seconds("1e300").is_err());
        assert_eq!(positive_seconds("0.5min"), Ok(30.0));
        assert_eq!(positive_seconds("0"), Err("must be a time > 0, found 0".into()));
        assert!(positive_seconds("-2s").is_err());
    }

    #[test]
    fn lists_name_the_count_they_expect() {
        assert_eq!(pair("-1.5, 2"), Ok([-1.5, 2.0]));
        assert_eq!(
            pair("1").unwrap_err(),
            "expected 2 numbers X,Y separated by commas, found 1: '1'"
        );
        assert!(pair("1,x").unwrap_err().starts_with("Y: 'x' is not a length"));
        assert!(pair("inf,0").is_err());
        assert_eq!(numbers::<4>("0,0,1,1"), Ok([0.0, 0.0, 1.0, 1.0]));
        assert!(numbers::<3>("1,2").unwrap_err().contains("expected 3 numbers"));
    }

    #[test]
    fn a_flags_numbers_are_named_as_its_value_name_names_them() {
        #[derive(clap::Parser, Debug)]
        struct A {
            #[arg(long, value_name = "W,H", value_parser = Numbers::<2>)]
            wall: Option<[f64; 2]>,
            #[arg(long, value_name = "F,R,U", value_parser = Numbers::<3>, allow_hyphen_values = true)]
            nozzle: Option<[f64; 3]>,
            // A value name that does not list 2 names: the generic ones.
            #[arg(long, value_name = "POINT", value_parser = Numbers::<2>)]
            at: Option<[f64; 2]>,
        }
        let err = |args: &[&str]| {
            use clap::Parser;
            let mut v = vec!["t"];
            v.extend_from_slice(args);
            A::try_parse_from(v).unwrap_err().to_string()
        };
        let e = err(&["--wall", "12"]);
        assert!(
            e.contains("expected 2 numbers W,H separated by commas, found 1: '12'"),
            "{e}"
        );
        assert!(err(&["--wall", "12,x"]).contains("H: 'x' is not a length"));
        assert!(err(&["--nozzle", "-0.6,0"]).contains("expected 3 numbers F,R,U"));
        assert!(err(&["--nozzle", "0.6,0,1e9"]).contains("U: 1e9 is more than 100 km"));
        assert!(err(&["--at", "1,2,3"]).contains("expected 2 numbers X,Y"));
        use clap::Parser;
        let a = A::try_parse_from(["t", "--nozzle", "-0.6,0,2m"]).unwrap();
        assert_eq!(a.nozzle, Some([-0.6, 0.0, 2.0]));
    }

    #[test]
    fn a_list_reads_back_as_the_numbers_it_shows() {
        assert_eq!(list(&[0.0, -0.0, 2.0]), "0,0,2");
        assert_eq!(list(&[0.6, 1e-3, 0.1 + 0.2]), "0.6,0.001,0.30000000000000004");
        for v in [[0.6, 0.0, 0.0], [0.1 + 0.2, -1.5, 1e-3]] {
            assert_eq!(numbers::<3>(&list(&v)), Ok(v));
        }
    }

    #[test]
    fn ranges_are_half_open() {
        assert_eq!(range("0..40"), Ok(0..40));
        assert_eq!(range("3..=5"), Ok(3..6));
        assert_eq!(range("7"), Ok(7..8));
        assert_eq!(range("..4"), Ok(0..4));
        assert_eq!(range("12.."), Ok(12..usize::MAX));
        assert!(range("5..5").unwrap_err().contains("empty range"));
        assert!(range("a..b").is_err());
        assert!(range("-1..3").is_err());
    }

    #[test]
    fn defaults_come_from_the_clap_attributes() {
        #[derive(clap::Args, Debug)]
        struct O {
            #[arg(long, default_value = "30cm", value_parser = positive_metres)]
            length: f64,
            #[arg(long)]
            name: Option<String>,
        }
        let o: O = defaults();
        assert!((o.length - 0.3).abs() < 1e-15);
        assert_eq!(o.name, None);
    }
}
