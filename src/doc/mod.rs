//! The path document: the JSON contract between the tools (see `docs/format.md`).
//!
//! [`Document`] mirrors the JSON one to one. Every struct keeps the fields it does not know in
//! an `extra` map that is written back unchanged, so a later tool still sees what an earlier one
//! added. [`read`](read()) parses and validates; [`write`](write()) serialises.

pub mod flights;
mod io;
pub mod paint_log;
mod points;
mod strict;
mod validate;

pub use io::{read, read_str, read_str_lenient, write, write_string};
pub use validate::{MAX_COORD, validate};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::fmt;

/// The value of the top-level `format` field.
pub const FORMAT: &str = "muralist/paths";
/// The document version this build reads and writes.
pub const VERSION: u32 = 1;

/// The resolution coordinates are written with, metres (0.1 mm).
pub const ROUND_TO: f64 = 1e-4;
/// `1 / ROUND_TO`: dividing by it gives the double nearest the rounded decimal.
const PER_METRE: f64 = 1e4;

/// A point on the wall, metres: `[x, y]`, x to the right, y up.
pub type Point = [f64; 2];

/// Fields a struct does not know, kept and written back.
pub type Extra = Map<String, Value>;

/// A whole path document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Document {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`] for documents this build reads.
    #[serde(deserialize_with = "strict::int")]
    pub version: u32,
    /// Always `"m"`.
    pub units: String,
    /// The wall the mural goes on, when known.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub wall: Option<Wall>,
    /// One entry per tool that touched the document, oldest first.
    #[serde(default)]
    pub history: Vec<HistoryEntry>,
    /// Filled areas not yet turned into paths.
    #[serde(default)]
    pub regions: Vec<Region>,
    /// What the drone flies, in drawing order.
    #[serde(default)]
    pub paths: Vec<Path>,
    /// Flights planned by `plan-spray`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flights: Vec<Flight>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

impl Default for Document {
    fn default() -> Self {
        Document {
            format: FORMAT.to_string(),
            version: VERSION,
            units: "m".to_string(),
            wall: None,
            history: Vec::new(),
            regions: Vec::new(),
            paths: Vec::new(),
            flights: Vec::new(),
            extra: Extra::new(),
        }
    }
}

impl Document {
    /// Appends this tool's entry to `history`.
    pub fn push_history(&mut self, tool: &str, args: Vec<String>) {
        self.history.push(HistoryEntry {
            tool: tool.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            args,
            extra: Extra::new(),
        });
    }

    /// The index of the path with this id.
    pub fn path_index(&self, id: &str) -> Option<usize> {
        self.paths.iter().position(|p| p.id == id)
    }

    /// Rounds every wall coordinate (points, leads, rings, eraser boxes) to [`ROUND_TO`] (0.1 mm,
    /// far below what a spray can places), as the tools do before writing: the JSON stays short
    /// and readable. A lead still ends exactly at its path's end, a closed path still ends at its
    /// first point. Spray arc lengths are rounded the same way, latencies to the microsecond, a
    /// flight's paint and time to the milligram and millisecond.
    pub fn round_coordinates(&mut self) {
        let micro = |v: f64| crate::show::plus_zero((v * 1e6).round() / 1e6);
        let r = |v: f64| {
            // No -0: it would print as "-0.0".
            crate::show::plus_zero((v * PER_METRE).round() / PER_METRE)
        };
        let round = |ps: &[Point]| -> Vec<Point> { ps.iter().map(|p| [r(p[0]), r(p[1])]).collect() };
        for p in &mut self.paths {
            // A path shorter than the grid keeps its exact points: rounding would leave it without
            // length (an invalid document), and dropping it would move every later index.
            let pts = round(&p.points);
            if crate::geom::polyline_length(&pts) > validate::SAME_POINT {
                p.points = pts;
            }
            if let Some(l) = &mut p.lead_in {
                *l = round(l);
                if let Some(last) = l.last_mut() {
                    *last = p.points[0];
                }
            }
            if let Some(l) = &mut p.lead_out {
                *l = round(l);
                if let (Some(first), Some(end)) = (l.first_mut(), p.points.last()) {
                    *first = *end;
                }
            }
            for c in [&mut p.erases, &mut p.repaints].into_iter().flatten() {
                if let Covers::Box(b) = c {
                    b.rect = b.rect.map(r);
                }
            }
            // The valve's trigger points are arc lengths: the same 0.1 mm (monotone, so `on`
            // stays before `off`), and its latencies to the microsecond.
            if let Some(sp) = &mut p.spray {
                sp.on = r(sp.on);
                sp.off = r(sp.off);
                sp.latency = micro(sp.latency);
                sp.close_latency = sp.close_latency.map(micro);
            }
            // A speed to 0.1 mm/s (a slowed path's 0.32801673610868476 m/s is 0.328 m/s); one
            // so slow it would round to 0 keeps its exact value (0 is not a speed).
            if let Some(v) = &mut p.speed {
                let s = crate::show::rounded(*v, 1e4);
                if s > 0.0 {
                    *v = s;
                }
            }
        }
        // What a crew reads of a flight: paint to the milligram, time to the millisecond.
        for f in &mut self.flights {
            f.paint_g = crate::show::plus_zero((f.paint_g * 1e3).round() / 1e3);
            f.time_s = crate::show::plus_zero((f.time_s * 1e3).round() / 1e3);
        }
        for reg in &mut self.regions {
            for ring in &mut reg.rings {
                // A ring the grid would flatten (fewer than three distinct points, or no area)
                // keeps its exact points, for the same reasons.
                let rounded = round(ring);
                let mut distinct = rounded.clone();
                distinct.dedup_by(|a, b| crate::geom::dist(*a, *b) <= validate::SAME_POINT);
                if distinct.len() > 1
                    && crate::geom::dist(distinct[0], distinct[distinct.len() - 1]) <= validate::SAME_POINT
                {
                    distinct.pop();
                }
                if distinct.len() >= 3 && twice_area(&rounded) > 1e-12 {
                    *ring = rounded;
                }
            }
        }
    }

    /// Bounding box `[min_x, min_y, max_x, max_y]` of all painted points and rings, if any.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        let pts = self
            .paths
            .iter()
            .flat_map(|p| p.points.iter())
            .chain(self.regions.iter().flat_map(|r| r.rings.iter().flatten()));
        bounds_of(pts)
    }
}

/// Twice the absolute signed area of a ring (shoelace), square metres.
fn twice_area(ring: &[Point]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|i| {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
}

/// Bounding box `[min_x, min_y, max_x, max_y]` of points, `None` when there are none.
pub fn bounds_of<'a>(points: impl IntoIterator<Item = &'a Point>) -> Option<[f64; 4]> {
    let mut it = points.into_iter();
    let first = it.next()?;
    let mut b = [first[0], first[1], first[0], first[1]];
    for p in it {
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    Some(b)
}

/// The wall block.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Wall {
    /// Wall width, metres.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub width: Option<f64>,
    /// Wall height, metres.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub height: Option<f64>,
    /// Height of the wall frame's origin above the ground, metres.
    #[serde(default)]
    pub origin_height: f64,
    /// The wall's colour, used by the eraser.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub background: Option<Color>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

/// One tool's entry in `history`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryEntry {
    /// Tool name, e.g. `svg2paths`.
    pub tool: String,
    /// The tool's version.
    pub version: String,
    /// The arguments it was run with.
    #[serde(default)]
    pub args: Vec<String>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

/// What a path is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// A line of the artwork.
    Stroke,
    /// An infill line of a region.
    Fill,
    /// An eraser patch in the background colour.
    Erase,
}

/// The spray cap fitted for a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Cap {
    /// Round fine cap for lines.
    Thin,
    /// Flat fan cap for fills.
    Wide,
}

impl Cap {
    /// The name written in the document and taken on the command line: `thin`, `wide`.
    pub fn name(self) -> &'static str {
        match self {
            Cap::Thin => "thin",
            Cap::Wide => "wide",
        }
    }
}

impl fmt::Display for Cap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A region's fill rule, as in SVG.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FillRule {
    /// Inside where the winding number is not zero.
    Nonzero,
    /// Inside where the number of crossings is odd.
    Evenodd,
}

/// A path the drone flies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Unique, stable id (`p12`, `p12.1`, `r3.0`).
    pub id: String,
    /// What the path is for.
    pub role: Role,
    /// Paint colour.
    pub color: Color,
    /// Spray cap.
    pub cap: Cap,
    /// Painted line width, metres.
    pub width: f64,
    /// The painted part, at least two points, in drawing direction.
    #[serde(deserialize_with = "points::de")]
    pub points: Vec<Point>,
    /// True when the path is a closed loop: its last point equals its first.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub closed: bool,
    /// Unpainted run-up ending at `points[0]`.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "points::de_opt"
    )]
    pub lead_in: Option<Vec<Point>>,
    /// Unpainted run-out starting at the last point.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "points::de_opt"
    )]
    pub lead_out: Option<Vec<Point>>,
    /// Constant painting speed, m/s.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub speed: Option<f64>,
    /// Valve trigger points.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub spray: Option<Spray>,
    /// The SVG element id it came from (`svg2paths`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub source: Option<String>,
    /// Paint-order number of the SVG shape it came from (`svg2paths`): where paths of different
    /// colours overlap, the lower layer is painted first (`sort-paths`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::opt_int"
    )]
    pub layer: Option<u32>,
    /// Ids of the pieces `split-corners` joined into this path, in drawing order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joined: Vec<String>,
    /// On an `erase` path: what the patch covers.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub erases: Option<Covers>,
    /// On a path written by `erase --repaint`: the segment it paints again.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub repaints: Option<Covers>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

/// What an eraser patch covers, or what a repaint paints again: a segment of a path of the plan
/// it was made from, or a box on the wall.
///
/// Read as a box when the object has a `box` field, as a segment otherwise.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Covers {
    /// A segment of a path of the source plan.
    Segment(SegmentRef),
    /// A rectangle on the wall.
    Box(BoxRef),
}

impl Covers {
    /// The segment, when it covers one.
    pub fn segment(&self) -> Option<&SegmentRef> {
        match self {
            Covers::Segment(s) => Some(s),
            Covers::Box(_) => None,
        }
    }

    /// The box `[x0, y0, x1, y1]`, when it covers one.
    pub fn rect(&self) -> Option<[f64; 4]> {
        match self {
            Covers::Box(b) => Some(b.rect),
            Covers::Segment(_) => None,
        }
    }
}

impl<'de> Deserialize<'de> for Covers {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        let v = Map::<String, Value>::deserialize(d)?;
        let what = if v.contains_key("box") {
            "a box {box}"
        } else {
            "a segment {path, index, from, to}"
        };
        let value = Value::Object(v);
        let is_box = value.get("box").is_some();
        let r = if is_box {
            serde_json::from_value(value).map(Covers::Box)
        } else {
            serde_json::from_value(value).map(Covers::Segment)
        };
        r.map_err(|e| D::Error::custom(format!("{e} (expected {what})")))
    }
}

/// A segment of a path of the plan an eraser patch was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentRef {
    /// The source path's id.
    pub path: String,
    /// The source path's index in its plan.
    #[serde(deserialize_with = "strict::int")]
    pub index: usize,
    /// Arc length along the source path's points where the segment starts, metres.
    pub from: f64,
    /// Arc length where it ends, metres, `>= from`.
    pub to: f64,
    /// The line of the segment list that named it, from 1.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::opt_int"
    )]
    pub line: Option<usize>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

/// A rectangle on the wall an eraser patch covers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxRef {
    /// `[x0, y0, x1, y1]`, wall metres, `x0 <= x1`, `y0 <= y1`.
    #[serde(rename = "box")]
    pub rect: [f64; 4],
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

impl Path {
    /// A new path with no lead-in, lead-out, speed or spray.
    pub fn new(
        id: impl Into<String>,
        role: Role,
        color: Color,
        cap: Cap,
        width: f64,
        points: Vec<Point>,
    ) -> Self {
        Path {
            id: id.into(),
            role,
            color,
            cap,
            width,
            points,
            closed: false,
            lead_in: None,
            lead_out: None,
            speed: None,
            spray: None,
            source: None,
            layer: None,
            joined: Vec::new(),
            erases: None,
            repaints: None,
            extra: Extra::new(),
        }
    }

    /// Length of the painted part, metres.
    pub fn length(&self) -> f64 {
        crate::geom::polyline_length(&self.points)
    }

    /// First painted point.
    pub fn start(&self) -> Point {
        self.points[0]
    }

    /// Last painted point.
    pub fn end(&self) -> Point {
        self.points[self.points.len() - 1]
    }

    /// Reverses the drawing direction, swapping and reversing lead-in and lead-out.
    pub fn reverse(&mut self) {
        self.points.reverse();
        let lead_in = self.lead_out.take().map(|mut v| {
            v.reverse();
            v
        });
        let lead_out = self.lead_in.take().map(|mut v| {
            v.reverse();
            v
        });
        self.lead_in = lead_in;
        self.lead_out = lead_out;
        self.spray = None;
    }
}

/// Valve trigger points along the whole flown line (lead-in, points, lead-out).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spray {
    /// Arc length, metres, at which the open command is sent.
    pub on: f64,
    /// Arc length, metres, at which the close command is sent.
    pub off: f64,
    /// Valve (opening) latency assumed, seconds.
    pub latency: f64,
    /// Closing latency assumed, seconds; `None` means the same as `latency`.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub close_latency: Option<f64>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

impl Spray {
    /// The closing latency, seconds: `close_latency`, else `latency`.
    pub fn close_latency(&self) -> f64 {
        self.close_latency.unwrap_or(self.latency)
    }
}

impl Region {
    /// A region with no `source`, no `layer` and no unknown fields.
    pub fn new(id: impl Into<String>, color: Color, fill_rule: FillRule, rings: Vec<Vec<Point>>) -> Self {
        Region {
            id: id.into(),
            color,
            fill_rule,
            rings,
            source: None,
            layer: None,
            extra: Extra::new(),
        }
    }
}

/// A filled area not yet turned into paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Unique id (`r3`).
    pub id: String,
    /// Fill colour.
    pub color: Color,
    /// What counts as inside.
    pub fill_rule: FillRule,
    /// Closed rings; the last point need not repeat the first.
    #[serde(deserialize_with = "points::de_rings")]
    pub rings: Vec<Vec<Point>>,
    /// The SVG element id it came from (`svg2paths`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub source: Option<String>,
    /// Paint-order number of the SVG shape (as on paths); `infill` gives it to the region's lines.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::opt_int"
    )]
    pub layer: Option<u32>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

/// Paths flown on one battery with one can.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// Half-open range `[first, end)` of path indices.
    #[serde(deserialize_with = "strict::int_pair")]
    pub paths: [usize; 2],
    /// The can's colour.
    pub color: Color,
    /// Paint used, grams.
    pub paint_g: f64,
    /// Flight time, seconds.
    pub time_s: f64,
    /// Which can of its colour the flight uses, from 1 (`plan-spray`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::opt_int"
    )]
    pub can: Option<u32>,
    /// Whether the flight starts a fresh can (`plan-spray`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub fresh_can: Option<bool>,
    /// Which budget ended the flight (`plan-spray`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict::present"
    )]
    pub limit: Option<Limit>,
    /// Unknown fields, kept.
    #[serde(flatten)]
    pub extra: Extra,
}

impl Flight {
    /// A flight over paths `[first, end)` with no `can`, `fresh_can` or `limit`.
    pub fn new(paths: [usize; 2], color: Color, paint_g: f64, time_s: f64) -> Self {
        Flight {
            paths,
            color,
            paint_g,
            time_s,
            can: None,
            fresh_can: None,
            limit: None,
            extra: Extra::new(),
        }
    }
}

/// What ended a flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Limit {
    /// The battery budget.
    Battery,
    /// The paint left in the can.
    Can,
    /// The next path has another colour.
    Colour,
    /// The next path needs the other cap (one cap per flight).
    Cap,
    /// The last path of the document.
    Last,
}

impl Limit {
    /// The name written in the document.
    pub fn name(self) -> &'static str {
        match self {
            Limit::Battery => "battery",
            Limit::Can => "can",
            Limit::Colour => "colour",
            Limit::Cap => "cap",
            Limit::Last => "last",
        }
    }
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An sRGB colour, written `#rrggbb`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Color(pub [u8; 3]);

impl Color {
    /// Black.
    pub const BLACK: Color = Color([0, 0, 0]);

    /// Parses `#rrggbb` (either case).
    pub fn parse(s: &str) -> Option<Color> {
        let hex = s.strip_prefix('#')?;
        if hex.len() != 6 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).ok();
        Some(Color([byte(0)?, byte(2)?, byte(4)?]))
    }
}

impl fmt::Display for Color {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [r, g, b] = self.0;
        write!(f, "#{r:02x}{g:02x}{b:02x}")
    }
}

impl std::str::FromStr for Color {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Color::parse(s).ok_or_else(|| format!("'{s}' is not a colour of the form #rrggbb"))
    }
}

impl Serialize for Color {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Color {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_round_trips_and_rejects_bad_forms() {
        let c = Color::parse("#D03020").unwrap();
        assert_eq!(c, Color([0xd0, 0x30, 0x20]));
        assert_eq!(c.to_string(), "#d03020");
        for bad in ["d03020", "#d0302", "#d03020ff", "#gg0000", "red", "#ééé"] {
            assert!(Color::parse(bad).is_none(), "{bad}");
        }
    }

    #[test]
    fn reverse_swaps_leads() {
        let mut p = Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.01,
            vec![[0.0, 0.0], [1.0, 0.0]],
        );
        p.lead_in = Some(vec![[-0.3, 0.0], [0.0, 0.0]]);
        p.lead_out = Some(vec![[1.0, 0.0], [1.3, 0.0]]);
        p.reverse();
        assert_eq!(p.points, vec![[1.0, 0.0], [0.0, 0.0]]);
        assert_eq!(p.lead_in, Some(vec![[1.3, 0.0], [1.0, 0.0]]));
        assert_eq!(p.lead_out, Some(vec![[0.0, 0.0], [-0.3, 0.0]]));
    }

    #[test]
    fn bounds_cover_paths_and_regions() {
        let mut d = Document::default();
        assert_eq!(d.bounds(), None);
        d.paths.push(Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.01,
            vec![[0.0, 1.0], [2.0, 3.0]],
        ));
        d.regions.push(Region {
            id: "r".into(),
            color: Color::BLACK,
            fill_rule: FillRule::Nonzero,
            rings: vec![vec![[-1.0, 0.0], [0.0, 5.0], [1.0, 0.0]]],
            source: None,
            layer: None,
            extra: Extra::new(),
        });
        assert_eq!(d.bounds(), Some([-1.0, 0.0, 2.0, 5.0]));
    }

    #[test]
    fn rounding_keeps_every_document_valid() {
        let mut d = Document::default();
        // Ends that straddle a rounding boundary: the path's and the leads' round apart.
        let mut p = Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[1.0000499999, 2.0], [3.00006, 2.0]],
        );
        p.lead_in = Some(vec![[0.7, 2.0], [1.0000500001, 2.0]]);
        p.lead_out = Some(vec![[3.0000600001, 2.0], [3.3, 2.0]]);
        d.paths.push(p);
        // 30 micrometres long: rounding would leave it no length.
        d.paths.push(Path::new(
            "dot",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[5.00001, 1.0], [5.00004, 1.0]],
        ));
        // A triangle 30 micrometres across, and a normal square.
        d.regions.push(Region::new(
            "tiny",
            Color::BLACK,
            FillRule::Nonzero,
            vec![vec![[1.00001, 1.00001], [1.00003, 1.00001], [1.00002, 1.00004]]],
        ));
        d.regions.push(Region::new(
            "sq",
            Color::BLACK,
            FillRule::Nonzero,
            vec![vec![[0.123456, 0.0], [1.0, 0.0], [1.0, 1.0], [-0.00001, 1.0]]],
        ));
        super::validate(&d).unwrap();
        d.round_coordinates();
        super::validate(&d).unwrap();
        let p = &d.paths[0];
        assert_eq!(p.points, vec![[1.0, 2.0], [3.0001, 2.0]]);
        assert_eq!(
            p.lead_in.as_ref().unwrap().last(),
            Some(&[1.0, 2.0]),
            "the lead still meets the path"
        );
        assert_eq!(p.lead_out.as_ref().unwrap()[0], [3.0001, 2.0]);
        assert_eq!(
            d.paths[1].points,
            vec![[5.00001, 1.0], [5.00004, 1.0]],
            "a dot keeps its exact points"
        );
        assert_eq!(
            d.regions[0].rings[0][0],
            [1.00001, 1.00001],
            "a speck keeps its exact points"
        );
        assert_eq!(
            d.regions[1].rings[0],
            vec![[0.1235, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
        );
        assert!(d.regions[1].rings[0][3][0].is_sign_positive(), "no -0");
    }

    #[test]
    fn rounding_gives_spray_and_flights_numbers_a_crew_reads() {
        let mut d = Document::default();
        let mut p = Path::new(
            "p",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[0.0, 1.0], [2.0, 1.0]],
        );
        p.spray = Some(Spray {
            on: 0.23999999999999982,
            off: 1.7600000000000002,
            latency: 0.15000000000000002,
            close_latency: Some(0.12000000000000001),
            extra: Extra::new(),
        });
        p.speed = Some(0.32801673610868476);
        d.paths.push(p);
        // A speed that would round to 0 keeps its value.
        let mut slow = d.paths[0].clone();
        slow.speed = Some(3e-5);
        d.paths.push(slow);
        d.flights
            .push(Flight::new([0, 1], Color::BLACK, 3.0000000000000004, 12.345678));
        d.round_coordinates();
        assert_eq!((d.paths[0].speed, d.paths[1].speed), (Some(0.328), Some(3e-5)));
        let s = d.paths[0].spray.as_ref().unwrap();
        assert_eq!(
            (s.on, s.off, s.latency, s.close_latency),
            (0.24, 1.76, 0.15, Some(0.12))
        );
        assert_eq!((d.flights[0].paint_g, d.flights[0].time_s), (3.0, 12.346));
        let text = write_string(&d);
        assert!(
            text.contains("\"on\": 0.24") || text.contains("\"on\":0.24"),
            "{text}"
        );
        assert!(!text.contains("0000000"), "{text}");
    }
}
