//! `erase`: eraser patches for wrongly painted segments and smeared rectangles.
//!
//! Input: a planned document (the one the drone flew) and a *segment list*, plain text, one
//! wrong segment a line:
//!
//! ```text
//! # flight 3: the gull's wing wobbled
//! p12 0.40 0.95     # path id, from/to arc length (metres along its painted points)
//! 17                # path index: the whole path
//! ```
//!
//! `PATH` is a path's index in `paths` when it is all digits, its id otherwise. `FROM TO` are
//! arc lengths along the path's `points` (not its leads), `0 <= FROM < TO <= length` (1 mm of
//! slack past the end is clamped); absent, the whole path. `#` starts a comment; blank lines are
//! skipped; Windows line ends and a leading byte-order mark are accepted. Any other line is an
//! error naming its line number.
//!
//! Output: a *patch document*: the input's wall block, history and unknown top-level fields, no
//! regions or flights, and one `erase` path per segment (ids `e0`, `e1`, ... in list order, then
//! the boxes), in the wall's background colour (or [`Params::color`]).
//!
//! # Geometry of a patch
//! A patch follows the wrong segment from `FROM - margin` to `TO + margin` along the path; where
//! that runs past an end of an open path, it is extended straight along the end tangent (a closed
//! path wraps around instead). Its width is the original width plus `2 * margin`, so a line
//! painted up to `margin` off its planned place is still covered, and its (round) ends reach
//! `margin + width/2` past the segment's ends (a wide-cap patch, whose ends are straight, is
//! extended by the thin line's half width as well). Patches wider than [`Params::wide_above`] get the
//! wide cap where it can paint them: its flat fan is vertical ([`crate::footprint`]), so only
//! along a segment within 30° of horizontal (everywhere) does it paint its width across the
//! patch; a steeper patch keeps the original's cap. Each patch carries an `erases` field:
//! `{"path": "p12", "index": 12, "from": 0.4, "to": 0.95, "line": 2}`.
//!
//! A box `X0,Y0,X1,Y1` (wall metres) is covered by horizontal wide-cap strokes, alternating in
//! direction, `box_width` wide with `box_overlap` of overlap, over the box grown by `margin`;
//! their `erases` field is `{"box": [x0, y0, x1, y1]}`.
//!
//! [`repaint`] writes the other half of a fix: the wrong segments themselves, in their colours,
//! to fly once the patch is dry.
//!
//! ```
//! use muralist::doc::{Cap, Color, Document, Path, Role, Wall};
//! use muralist::plan::erase::{Params, erase, parse_segments};
//! let mut plan = Document::default();
//! plan.wall = Some(Wall { background: Some(Color([0xf2, 0xef, 0xe9])), ..Wall::default() });
//! plan.paths.push(Path::new("p0", Role::Stroke, Color::BLACK, Cap::Thin, 0.04,
//!     vec![[0.0, 1.0], [4.0, 1.0]]));
//! let segments = parse_segments("# a gust\np0 1.0 2.0\n").unwrap();
//! let (patch, _) = erase(&plan, &segments, &[], &Params::default()).unwrap();
//! let e = &patch.paths[0];
//! // 3 cm of margin: 10 cm wide, in the wall's colour, with the wide cap (a horizontal segment)
//! // whose straight ends reach 2 cm further, past the line's round ends: 0.95 m to 2.05 m.
//! assert_eq!((e.id.as_str(), e.role, e.color), ("e0", Role::Erase, Color([0xf2, 0xef, 0xe9])));
//! assert!((e.width - 0.10).abs() < 1e-12 && e.cap == Cap::Wide);
//! assert!((e.points[0][0] - 0.95).abs() < 1e-12 && (e.points[1][0] - 2.05).abs() < 1e-12);
//! ```

use crate::args;
use crate::doc::{BoxRef, Cap, Color, Covers, Document, Extra, Path, Point, Role, SegmentRef};
use crate::error::{Error, Result, Warning};
use crate::geom::{dedup, direction, polyline_length, sub_polyline};

/// Slack past a path's end accepted (and clamped) in a segment list, metres.
const END_SLACK: f64 = 1e-3;

/// Parameters of the eraser: the `erase` options, their flags and defaults (written once, here).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct Params {
    /// Extra cover on every side of a segment (and box), metres.
    #[arg(long, default_value = "0.03", value_name = "M", value_parser = args::non_negative_metres)]
    pub margin: f64,
    /// Patch colour, #rrggbb. Default: the wall's background colour.
    #[arg(long, value_name = "#RRGGBB")]
    pub color: Option<Color>,
    /// Patches wider than this get the wide cap, metres.
    #[arg(long, default_value = "0.08", value_name = "M", value_parser = args::positive_metres)]
    pub wide_above: f64,
    /// Width of the strokes covering a box, metres.
    #[arg(long, default_value = "0.15", value_name = "M", value_parser = args::positive_metres)]
    pub box_width: f64,
    /// Overlap of neighbouring box strokes, fraction of their width (0 to 0.9).
    #[arg(long, default_value = "0.2", value_name = "FRACTION", value_parser = args::non_negative)]
    pub box_overlap: f64,
}

impl Default for Params {
    fn default() -> Self {
        args::defaults()
    }
}

/// Which path a segment line names.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// An index into `paths`.
    Index(usize),
    /// A path id.
    Id(String),
}

/// One line of a segment list.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Line number in the list, from 1.
    pub line: usize,
    /// The path.
    pub path: Target,
    /// Arc lengths `(from, to)` along its points, metres; `None`: the whole path.
    pub range: Option<(f64, f64)>,
}

/// Parses a segment list; errors name the line (`line 3: ...`).
pub fn parse_segments(text: &str) -> Result<Vec<Segment>> {
    let mut out = Vec::new();
    // A byte-order mark, as Windows editors write it, is not part of the first path's id.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let at = format!("line {line}");
        let body = raw.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let fields: Vec<&str> = body.split_whitespace().collect();
        let path = if fields[0].bytes().all(|b| b.is_ascii_digit()) {
            Target::Index(
                fields[0]
                    .parse()
                    .map_err(|_| Error::invalid(&at, format!("path index '{}' is too large", fields[0])))?,
            )
        } else {
            Target::Id(fields[0].to_string())
        };
        let range = match fields.len() {
            1 => None,
            3 => {
                let num = |s: &str, name: &str| -> Result<f64> {
                    match s.parse::<f64>() {
                        Ok(v) if v.is_finite() => Ok(v),
                        _ => Err(Error::invalid(
                            &at,
                            format!("{name} '{s}' is not a number of metres"),
                        )),
                    }
                };
                let (from, to) = (num(fields[1], "FROM")?, num(fields[2], "TO")?);
                if from < 0.0 {
                    return Err(Error::invalid(&at, format!("FROM {from} is negative")));
                }
                if from >= to {
                    return Err(Error::invalid(
                        &at,
                        format!("FROM {from} must be less than TO {to}"),
                    ));
                }
                Some((from, to))
            }
            n => {
                return Err(Error::invalid(
                    &at,
                    format!("expected PATH [FROM TO], found {n} fields: '{body}'"),
                ));
            }
        };
        out.push(Segment { line, path, range });
    }
    Ok(out)
}

/// Parses a box `X0,Y0,X1,Y1` (metres); the corners may come in any order.
///
/// Each corner is a length as [`crate::args::metres`] reads it (a unit allowed, at most 100 km).
pub fn parse_box(s: &str) -> std::result::Result<[f64; 4], String> {
    let v = crate::args::numbers::<4>(s)?;
    let b = [v[0].min(v[2]), v[1].min(v[3]), v[0].max(v[2]), v[1].max(v[3])];
    if b[2] - b[0] <= 0.0 || b[3] - b[1] <= 0.0 {
        return Err(format!("box '{s}' has no area"));
    }
    Ok(b)
}

impl Params {
    /// Checks the parameters (a usage error otherwise).
    pub fn check(&self) -> Result<()> {
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(Error::Usage(format!(
                "--margin must be >= 0 metres, found {}",
                self.margin
            )));
        }
        for (v, name) in [(self.wide_above, "--wide-above"), (self.box_width, "--box-width")] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Usage(format!(
                    "{name} must be a positive number of metres, found {v}"
                )));
            }
        }
        if !(0.0..=0.9).contains(&self.box_overlap) {
            return Err(Error::Usage(format!(
                "--box-overlap must be a fraction in [0, 0.9], found {}",
                self.box_overlap
            )));
        }
        Ok(())
    }
}

/// Builds the patch document for `segments` and `boxes` of the planned document `doc`.
pub fn erase(
    doc: &Document,
    segments: &[Segment],
    boxes: &[[f64; 4]],
    p: &Params,
) -> Result<(Document, Vec<Warning>)> {
    p.check()?;
    let color = match p.color.or(doc.wall.as_ref().and_then(|w| w.background)) {
        Some(c) => c,
        None => {
            return Err(Error::Usage(
                "the document's wall has no background colour: pass --color #rrggbb".into(),
            ));
        }
    };
    // Bounded by design: a box as large as a city, or a stroke as thin as a hair, would need
    // more strokes than any patch (a 100 m x 50 m wall at the default width needs ~420).
    let strokes: f64 = boxes.iter().map(|b| box_stroke_count(*b, p)).sum();
    if strokes > MAX_BOX_STROKES {
        return Err(Error::Usage(format!(
            "--box: covering the boxes would take {strokes:.0} strokes {} wide (at most \
             {MAX_BOX_STROKES}): check the box corners and --box-width",
            crate::show::metres(p.box_width)
        )));
    }
    let mut warnings = Vec::new();
    let mut paths = Vec::new();
    let ids = Ids::new(doc);
    for seg in segments {
        let at = format!("line {}", seg.line);
        let (index, from, to) = resolve_in(doc, &ids, seg)?;
        let src = &doc.paths[index];
        if src.role == Role::Erase {
            warnings.push(
                Warning::new(&at, format!("path {} is itself an eraser patch", src.id))
                    .of_kind("the segment is on an eraser patch itself"),
            );
        }
        let (mut points, mut closed) = cover_points(src, from, to, p.margin);
        let width = src.width + 2.0 * p.margin;
        // The wide cap's vertical fan paints its width only across near-horizontal motion.
        let flat = points
            .windows(2)
            .filter_map(|w| direction(w[0], w[1]))
            .all(|d| d[0].abs() >= 30f64.to_radians().cos());
        let cap = if width > p.wide_above && flat {
            Cap::Wide
        } else {
            src.cap
        };
        if cap == Cap::Wide && src.cap == Cap::Thin {
            // The fan's ends are straight: reach past the thin line's round ends as well.
            (points, closed) = cover_points(src, from, to, p.margin + src.width / 2.0);
        }
        let mut patch = Path::new(
            format!("e{}", paths.len()),
            Role::Erase,
            color,
            cap,
            width,
            points,
        );
        patch.closed = closed;
        patch.erases = Some(segment_ref(src, index, from, to, seg.line));
        paths.push(patch);
    }
    for b in boxes {
        for pts in box_strokes(*b, p) {
            let mut patch = Path::new(
                format!("e{}", paths.len()),
                Role::Erase,
                color,
                Cap::Wide,
                p.box_width,
                pts,
            );
            patch.erases = Some(Covers::Box(BoxRef {
                rect: *b,
                extra: Extra::new(),
            }));
            paths.push(patch);
        }
    }
    let mut out = doc.clone();
    out.paths = paths;
    out.regions.clear();
    out.flights.clear();
    Ok((out, warnings))
}

/// The path index and the clamped `(from, to)` a segment line names; errors name the line.
///
/// Builds an id index for this one call; [`erase`] and [`repaint`] build it once per list.
pub fn resolve(doc: &Document, seg: &Segment) -> Result<(usize, f64, f64)> {
    resolve_in(doc, &Ids::new(doc), seg)
}

/// Path ids to indices, built once per document.
struct Ids<'a>(std::collections::HashMap<&'a str, usize>);

impl<'a> Ids<'a> {
    fn new(doc: &'a Document) -> Self {
        Ids(doc
            .paths
            .iter()
            .enumerate()
            .map(|(i, p)| (p.id.as_str(), i))
            .collect())
    }
}

fn resolve_in(doc: &Document, ids: &Ids, seg: &Segment) -> Result<(usize, f64, f64)> {
    let at = format!("line {}", seg.line);
    let index = match &seg.path {
        Target::Index(i) => {
            if *i >= doc.paths.len() {
                return Err(Error::invalid(
                    at,
                    format!(
                        "path index {i} is out of range: the plan has {} paths",
                        doc.paths.len()
                    ),
                ));
            }
            *i
        }
        Target::Id(id) => *ids
            .0
            .get(id.as_str())
            .ok_or_else(|| Error::invalid(&at, format!("no path with id '{id}' in the plan")))?,
    };
    let src = &doc.paths[index];
    let len = src.length();
    let (from, to) = match seg.range {
        None => (0.0, len),
        Some((f, t)) => {
            if f >= len || t > len + END_SLACK {
                return Err(Error::invalid(
                    at,
                    format!(
                        "segment {f}..{t} m is outside path {} ({index}), which is {len:.3} m long",
                        src.id
                    ),
                ));
            }
            (f, t.min(len))
        }
    };
    Ok((index, from, to))
}

/// The repaint document for `segments`: once the patches are dry, each wrong segment painted
/// again exactly as planned (the original's colour, cap and width, no margin), ids `f0`, `f1`, ...
/// with a `repaints` field like the patches' `erases`. A whole closed path stays closed.
pub fn repaint(doc: &Document, segments: &[Segment]) -> Result<Document> {
    let mut paths = Vec::new();
    let ids = Ids::new(doc);
    for seg in segments {
        let (index, from, to) = resolve_in(doc, &ids, seg)?;
        let src = &doc.paths[index];
        let whole = from <= 0.0 && to >= src.length();
        let mut points = if whole {
            src.points.clone()
        } else {
            sub_polyline(&src.points, from, to)
        };
        dedup(&mut points, 1e-6);
        let mut fix = Path::new(
            format!("f{}", paths.len()),
            src.role,
            src.color,
            src.cap,
            src.width,
            points,
        );
        fix.closed = whole && src.closed;
        fix.repaints = Some(segment_ref(src, index, from, to, seg.line));
        paths.push(fix);
    }
    let mut out = doc.clone();
    out.paths = paths;
    out.regions.clear();
    out.flights.clear();
    Ok(out)
}

/// What a patch or repaint of `from..to` along path `index` covers.
fn segment_ref(src: &Path, index: usize, from: f64, to: f64, line: usize) -> Covers {
    Covers::Segment(SegmentRef {
        path: src.id.clone(),
        index,
        from,
        to,
        line: Some(line),
        extra: Extra::new(),
    })
}

/// The centre line of a patch over `from..to` of `src`, and whether it is a closed loop.
fn cover_points(src: &Path, from: f64, to: f64, margin: f64) -> (Vec<Point>, bool) {
    let pts = &src.points;
    let len = src.length();
    let (a, b) = (from - margin, to + margin);
    if src.closed && b - a >= len {
        return (pts.clone(), true);
    }
    let mut line = if src.closed && a < 0.0 {
        let mut l = sub_polyline(pts, len + a, len);
        l.extend(sub_polyline(pts, 0.0, b.min(len)).into_iter().skip(1));
        l
    } else if src.closed && b > len {
        let mut l = sub_polyline(pts, a.max(0.0), len);
        l.extend(sub_polyline(pts, 0.0, b - len).into_iter().skip(1));
        l
    } else {
        let mut l = sub_polyline(pts, a.max(0.0), b.min(len));
        if a < 0.0
            && let Some(d) = pts.windows(2).find_map(|w| direction(w[0], w[1]))
        {
            l.insert(0, [pts[0][0] + d[0] * a, pts[0][1] + d[1] * a]);
        }
        if b > len
            && let Some(d) = pts.windows(2).rev().find_map(|w| direction(w[0], w[1]))
        {
            let e = src.end();
            l.push([e[0] + d[0] * (b - len), e[1] + d[1] * (b - len)]);
        }
        l
    };
    dedup(&mut line, 1e-6);
    if line.len() < 2 || polyline_length(&line) == 0.0 {
        // A degenerate source (all points equal): a dot of the margin's length.
        let c = pts[0];
        line = vec![[c[0] - margin.max(1e-3), c[1]], [c[0] + margin.max(1e-3), c[1]]];
    }
    (line, false)
}

/// Most strokes all the boxes of one patch may take.
pub const MAX_BOX_STROKES: f64 = 1.0e5;

/// How many strokes [`box_strokes`] lays over box `b` (as a float: it may be huge).
fn box_stroke_count(b: [f64; 4], p: &Params) -> f64 {
    let h = b[3] - b[1] + 2.0 * p.margin;
    let w = p.box_width;
    if h <= w {
        1.0
    } else {
        ((h - w) / (w * (1.0 - p.box_overlap))).ceil() + 1.0
    }
}

/// Horizontal strokes covering box `b` grown by the margin, alternating direction.
fn box_strokes(b: [f64; 4], p: &Params) -> Vec<Vec<Point>> {
    let m = p.margin;
    let (x0, x1) = (b[0] - m, b[2] + m);
    let (y0, y1) = (b[1] - m, b[3] + m);
    let w = p.box_width;
    let step = w * (1.0 - p.box_overlap);
    let h = y1 - y0;
    let (n, spacing) = if h <= w {
        (1, 0.0)
    } else {
        let n = ((h - w) / step).ceil() as usize + 1;
        (n, (h - w) / (n - 1) as f64)
    };
    (0..n)
        .map(|k| {
            let y = if n == 1 {
                0.5 * (y0 + y1)
            } else {
                y0 + 0.5 * w + spacing * k as f64
            };
            if k % 2 == 0 {
                vec![[x0, y], [x1, y]]
            } else {
                vec![[x1, y], [x0, y]]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::Wall;

    fn plan() -> Document {
        let mut d = Document {
            wall: Some(Wall {
                background: Some(Color([0xf2, 0xef, 0xe9])),
                ..Wall::default()
            }),
            ..Document::default()
        };
        d.paths.push(Path::new(
            "p0",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.04,
            vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]],
        ));
        d
    }

    #[test]
    fn parses_ids_indices_ranges_and_comments() {
        let s = parse_segments("# header\n\np0 0.5 1\n  3   # whole\n").unwrap();
        assert_eq!(
            s,
            vec![
                Segment {
                    line: 3,
                    path: Target::Id("p0".into()),
                    range: Some((0.5, 1.0))
                },
                Segment {
                    line: 4,
                    path: Target::Index(3),
                    range: None
                },
            ]
        );
    }

    #[test]
    fn a_list_from_a_windows_editor_parses_like_any_other() {
        let s = parse_segments("\u{feff}p0 0.5 1\r\n# note\r\n3\r\n").unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(
            (s[0].path.clone(), s[0].range),
            (Target::Id("p0".into()), Some((0.5, 1.0)))
        );
        assert_eq!((s[1].line, s[1].path.clone()), (3, Target::Index(3)));
    }

    #[test]
    fn malformed_lines_name_their_line() {
        for (text, needle) in [
            ("p0\np0 1\n", "line 2: expected PATH [FROM TO], found 2 fields"),
            ("p0 a 1\n", "line 1: FROM 'a'"),
            ("\n\np0 1 0.5\n", "line 3: FROM 1 must be less than TO 0.5"),
            ("p0 -1 0.5\n", "line 1: FROM -1 is negative"),
            ("p0 0 inf\n", "line 1: TO 'inf'"),
        ] {
            let e = parse_segments(text).unwrap_err();
            assert!(e.to_string().contains(needle), "{text:?}: {e}");
            assert_eq!(e.exit_code(), 2);
        }
    }

    #[test]
    fn a_patch_follows_the_segment_with_margins() {
        let segs = parse_segments("p0 1.0 2.5").unwrap();
        let (out, w) = erase(&plan(), &segs, &[], &Params::default()).unwrap();
        assert!(w.is_empty());
        let e = &out.paths[0];
        assert_eq!((e.id.as_str(), e.role), ("e0", Role::Erase));
        assert_eq!(e.color, Color([0xf2, 0xef, 0xe9]));
        assert!((e.width - 0.1).abs() < 1e-12);
        // Round the corner the patch runs up: the vertical fan could not paint its width there.
        assert_eq!(e.cap, Cap::Thin);
        let flat = parse_segments("p0 0.2 0.8").unwrap();
        let (flat, _) = erase(&plan(), &flat, &[], &Params::default()).unwrap();
        assert_eq!(flat.paths[0].cap, Cap::Wide, "along the horizontal leg it can");
        let want = [[0.97, 0.0], [2.0, 0.0], [2.0, 0.53]];
        assert_eq!(e.points.len(), 3);
        assert!(
            e.points
                .iter()
                .zip(want)
                .all(|(a, b)| crate::geom::dist(*a, b) < 1e-12),
            "{:?}",
            e.points
        );
        assert!(matches!(&e.erases, Some(Covers::Segment(s)) if s.path == "p0" && s.index == 0));
    }

    #[test]
    fn a_whole_path_patch_is_extended_along_its_end_tangents() {
        let segs = parse_segments("0").unwrap();
        let (out, _) = erase(&plan(), &segs, &[], &Params::default()).unwrap();
        let pts = &out.paths[0].points;
        assert_eq!(pts[0], [-0.03, 0.0]);
        let last = pts[pts.len() - 1];
        assert!((last[0] - 2.0).abs() < 1e-12 && (last[1] - 1.03).abs() < 1e-12);
    }

    #[test]
    fn unknown_ids_and_out_of_range_segments_are_errors() {
        for (text, needle) in [
            ("p9", "line 1: no path with id 'p9'"),
            ("\n4", "line 2: path index 4 is out of range"),
            ("p0 2.9 3.5", "line 1: segment 2.9..3.5 m is outside path p0"),
            ("p0 3.5 4", "outside path p0"),
        ] {
            let segs = parse_segments(text).unwrap();
            let e = erase(&plan(), &segs, &[], &Params::default()).unwrap_err();
            assert!(e.to_string().contains(needle), "{text:?}: {e}");
            assert_eq!(e.exit_code(), 2);
        }
    }

    #[test]
    fn box_strokes_cover_the_box_and_its_margin() {
        let p = Params::default();
        let strokes = box_strokes([0.0, 0.0, 1.0, 0.5], &p);
        let ys: Vec<f64> = strokes.iter().map(|s| s[0][1]).collect();
        assert!(ys[0] - p.box_width / 2.0 <= -p.margin + 1e-12);
        assert!(ys[ys.len() - 1] + p.box_width / 2.0 >= 0.5 + p.margin - 1e-12);
        for w in ys.windows(2) {
            assert!(w[1] - w[0] <= p.box_width * (1.0 - p.box_overlap) + 1e-12);
        }
        assert!(parse_box("1,2,1,3").is_err());
        assert_eq!(parse_box("1,3,0,2"), Ok([0.0, 2.0, 1.0, 3.0]));
    }

    #[test]
    fn a_repaint_is_the_segment_itself_in_its_colour() {
        let d = plan();
        let out = repaint(&d, &parse_segments("p0 1.0 2.5\n0").unwrap()).unwrap();
        assert_eq!(out.paths.len(), 2);
        let f = &out.paths[0];
        assert_eq!(
            (f.id.as_str(), f.color, f.width, f.role),
            ("f0", Color::BLACK, 0.04, Role::Stroke)
        );
        assert!((f.length() - 1.5).abs() < 1e-12);
        assert_eq!(f.points[0], [1.0, 0.0]);
        assert_eq!(out.paths[1].points, d.paths[0].points);
        assert!(matches!(&out.paths[1].repaints, Some(Covers::Segment(s)) if s.line == Some(2)));
    }

    #[test]
    fn no_background_and_no_colour_is_a_usage_error() {
        let mut d = plan();
        d.wall = None;
        let e = erase(&d, &parse_segments("0").unwrap(), &[], &Params::default()).unwrap_err();
        assert!(matches!(e, Error::Usage(_)));
    }
}
