//! `svg2paths`: an SVG artwork to a path document in wall metres, y up.
//!
//! The SVG is parsed and simplified by usvg, which resolves transforms, groups, `use`/`symbol`,
//! nested `svg`, CSS, `display`, markers and text (converted to glyph outlines with the fonts in
//! the font database). What is left is a tree of paths with a fill and/or a stroke, painted in
//! paint order onto a [`Scene`] of the wall, which keeps only what stays visible:
//!
//! - a fill becomes regions: the visible parts of the shape (what later shapes cover is cut away
//!   by exact polygon booleans), `fill_rule: evenodd`;
//! - a stroke more than 25% wider than the thin cap becomes its outline (the SVG's caps, joins and
//!   dashes), filled like a fill; a narrower one a `stroke` path per subpath (or dash) along its
//!   centreline, `cap: thin`, painted at the thin cap's width (with a warning when more than 25%
//!   narrower); it loses what later fills cover;
//! - translucent paint is the colour it makes over what lies beneath (over bare wall: over the
//!   wall's colour); visible parts in the wall's colour are left unpainted (with a warning) unless
//!   [`Options::paint_background`];
//! - a gradient fill is painted in bands of the palette's cans with [`Options::palette`], else as
//!   its average colour with a warning; a gradient stroke always as its average colour, and a
//!   pattern as the average of its solid colours, each with a warning;
//! - clip paths are applied by polygon intersection (the union of their shapes, within their own
//!   clip paths); masks by their luminance (`mask-type: alpha`: opacity) threshold of one half,
//!   within the mask's rectangle and its own mask. The rectangular clips usvg makes for nested
//!   `svg`, `symbol` and marker viewports around content they do not cut are skipped;
//! - hidden content (`visibility`, zero opacity anywhere up the tree) is skipped; raster images
//!   are skipped with a warning;
//! - colours are mapped to the palette's nearest cans (CIEDE2000), or merged below
//!   [`Options::merge_delta_e`] without a palette;
//! - `--id`/`--layer` selections are drawn in paint order, each element once;
//! - a geometry attribute holding a non-finite number (`NaN`, `Infinity`, `1e400`) is an error
//!   naming its line, where usvg alone would silently drop the shape.
//!
//! Curves are flattened by kurbo *after* scaling, so [`Options::tolerance`] is a distance on the
//! wall. The canvas (the SVG's viewport: its viewBox, else width x height) or, with
//! [`Options::fit_content`], the drawn content's bounding box, is scaled by [`Sizing`] and its
//! bottom-left corner placed at [`Options::origin`]; y is flipped to point up.

use crate::doc::{self, Cap, Color, Document, FillRule, Path, Point, Region, Role, Wall};
use crate::error::{Error, Result, Warning};
use crate::plan::colour::{self, Mapping, Palette};
use crate::plan::scene::{self, Scene, Shapes};
use kurbo::{Affine, BezPath, PathEl, Shape};
use std::path::PathBuf;
use usvg::tiny_skia_path::PathSegment;

/// How the artwork is scaled onto the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sizing {
    /// The canvas (or content) is this wide, metres.
    Width(f64),
    /// The canvas (or content) is this tall, metres.
    Height(f64),
    /// Metres per SVG user unit.
    Scale(f64),
}

/// Options of `svg2paths`.
#[derive(Debug, Clone)]
pub struct Options {
    /// Scaling onto the wall.
    pub sizing: Sizing,
    /// Scale and place the drawn content's bounding box instead of the canvas.
    pub fit_content: bool,
    /// Wall position of the canvas's (or content's) bottom-left corner, metres.
    pub origin: Point,
    /// Maximum distance between a curve and its flattened polyline on the wall, metres.
    pub tolerance: f64,
    /// Keep only these Inkscape layers (by label or id); empty keeps all.
    pub layers: Vec<String>,
    /// Keep only these elements (by id) and their content; empty keeps all.
    pub ids: Vec<String>,
    /// The wall block to write, if any.
    pub wall: Option<Wall>,
    /// Extra font directories for text.
    pub font_dirs: Vec<PathBuf>,
    /// Also load the system's fonts.
    pub system_fonts: bool,
    /// Directory that relative references in the SVG resolve against.
    pub resources_dir: Option<PathBuf>,
    /// Width the thin cap paints, metres: strokes wider than it (by more than
    /// [`THIN_TOLERANCE`]) become regions, narrower ones are painted at this width.
    pub thin_cap: f64,
    /// Paint shapes in the wall's colour (`wall.background`) too.
    pub paint_background: bool,
    /// The cans to paint with: every colour is mapped to the nearest (CIEDE2000).
    pub palette: Option<Palette>,
    /// Without a palette, colours closer than this (CIEDE2000) are merged into the most used;
    /// also how close to the wall's colour a shape must be to count as it. 0 merges nothing.
    pub merge_delta_e: f64,
    /// With a palette, colours farther than this from their can are warned about.
    pub max_delta_e: f64,
    /// Content outside the wall (`wall.width` x `wall.height`) is an error, not a warning.
    pub strict: bool,
}

/// Default `--tolerance`: largest distance between a curve and its polyline on the wall, metres.
pub const DEFAULT_TOLERANCE: f64 = 0.002;
/// Finest `--tolerance`, metres: half the 0.1 mm to which coordinates are written.
pub const MIN_TOLERANCE: f64 = 5e-5;
/// Default width the thin cap paints, metres (a fine round cap at the drone's standoff).
pub const DEFAULT_THIN_CAP: f64 = 0.04;
/// Default `--merge-delta-e`: about the step between neighbouring shades of a spray-can range;
/// `#111111` and `#000000` (ΔE 2.7) merge, anti-aliasing shades of one colour merge.
pub const DEFAULT_MERGE_DELTA_E: f64 = 3.0;
/// Default `--max-delta-e`: a difference anyone sees side by side.
pub const DEFAULT_MAX_DELTA_E: f64 = 5.0;

impl Default for Options {
    fn default() -> Self {
        Options {
            sizing: Sizing::Scale(0.01),
            fit_content: false,
            origin: [0.0, 0.0],
            tolerance: DEFAULT_TOLERANCE,
            layers: Vec::new(),
            ids: Vec::new(),
            wall: None,
            font_dirs: Vec::new(),
            system_fonts: true,
            resources_dir: None,
            thin_cap: DEFAULT_THIN_CAP,
            paint_background: false,
            palette: None,
            merge_delta_e: DEFAULT_MERGE_DELTA_E,
            max_delta_e: DEFAULT_MAX_DELTA_E,
            strict: false,
        }
    }
}

const INKSCAPE_NS: &str = "http://www.inkscape.org/namespaces/inkscape";

/// Most dashes one dashed path may become; a finer pattern is painted solid (with a warning).
pub const MAX_DASHES: f64 = 10_000.0;

/// Converts SVG bytes to a path document.
///
/// Errors (exit 2) on input that is not XML, not SVG, or whose coordinates are not finite or
/// absurd on a wall. A valid SVG that draws nothing gives an empty document and a warning.
pub fn convert(svg: &[u8], opts: &Options) -> Result<(Document, Vec<Warning>)> {
    let c = convert_full(svg, opts)?;
    Ok((c.doc, c.warnings))
}

/// Converts SVG bytes to a path document, with the colour table and what was left unpainted.
pub fn convert_full(svg: &[u8], opts: &Options) -> Result<Conversion> {
    check_options(opts)?;
    if svg.iter().all(u8::is_ascii_whitespace) {
        return Err(Error::invalid("", "empty input: expected an SVG document"));
    }
    let text = decode(svg)?;
    let xml = roxmltree::Document::parse_with_options(
        &text,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .map_err(|e| {
        let pos = e.pos();
        Error::invalid(
            format!("line {} column {}", pos.row, pos.col),
            format!("not valid XML: {e}"),
        )
    })?;
    let root = xml.root_element();
    if root.tag_name().name() != "svg" {
        return Err(Error::invalid(
            "",
            format!(
                "not an SVG document: the root element is <{}>, not <svg>",
                root.tag_name().name()
            ),
        ));
    }
    check_numbers(&xml)?;
    let mut selected: Vec<String> = opts.ids.clone();
    for layer in &opts.layers {
        selected.push(layer_id(&xml, layer)?);
    }

    let mut uopt = usvg::Options {
        resources_dir: opts.resources_dir.clone(),
        ..Default::default()
    };
    let has_text = xml.descendants().any(|n| n.tag_name().name() == "text");
    if has_text {
        load_fonts(&mut uopt, opts);
    }
    let tree = usvg::Tree::from_xmltree(&xml, &uopt).map_err(|e| Error::invalid("", usvg_error(&e)))?;

    let mut warnings = Vec::new();
    let mut ops = Vec::new();
    let mut c = Collector {
        warnings: &mut warnings,
        banded: opts.palette.is_some(),
        text_drawn: false,
    };
    if selected.is_empty() {
        c.group(tree.root(), Affine::IDENTITY, &mut ops);
    } else {
        if let Some(k) = selected.iter().position(|id| tree.node_by_id(id).is_none()) {
            let id = &selected[k];
            return Err(match k.checked_sub(opts.ids.len()) {
                None => Error::invalid(format!("id '{id}'"), "no drawable element has this id"),
                Some(l) => Error::invalid(
                    format!("layer '{}'", opts.layers[l]),
                    format!("the layer (id '{id}') draws nothing: it is hidden or empty"),
                ),
            });
        }
        // In paint order, each selected element once (also when it lies inside another).
        c.selected(tree.root(), Affine::IDENTITY, &selected, &mut ops);
    }

    if has_text && !c.text_drawn {
        warnings.push(Warning::new(
            "",
            "the SVG's text drew nothing: no font found for it (add one with --font-dir)",
        ));
    }
    let canvas = [
        0.0,
        0.0,
        f64::from(tree.size().width()),
        f64::from(tree.size().height()),
    ];
    let bbox = if opts.fit_content {
        content_box(&ops).unwrap_or(canvas)
    } else {
        canvas
    };
    let (w, h) = (bbox[2] - bbox[0], bbox[3] - bbox[1]);
    let scale = match opts.sizing {
        Sizing::Scale(s) => s,
        Sizing::Width(m) => m / w,
        Sizing::Height(m) => m / h,
    };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::invalid(
            "",
            format!("cannot scale a {w} x {h} canvas to the requested size"),
        ));
    }
    // Canvas units (y down) to wall metres (y up).
    let to_wall = Affine::new([
        scale,
        0.0,
        0.0,
        -scale,
        opts.origin[0] - bbox[0] * scale,
        opts.origin[1] + bbox[3] * scale,
    ]);

    let background = opts
        .wall
        .as_ref()
        .and_then(|w| w.background)
        .map_or([255.0; 3], colour::rgb);
    let mut scene = Scene::new(background);
    let mut painter = Painter {
        to_wall,
        palette: opts.palette.as_ref(),
        scale,
        tolerance: opts.tolerance,
        thin_cap: opts.thin_cap,
        layer: 0,
        warnings: &mut warnings,
        outline_all: false,
        white: false,
    };
    painter.run(&ops, &mut scene)?;
    let (doc, colours, background_area) = emit(&scene, opts, &mut warnings)?;
    if doc.paths.is_empty() && doc.regions.is_empty() && background_area == 0.0 {
        warnings.push(Warning::new(
            "",
            "the SVG is valid but draws nothing: the document is empty",
        ));
    }
    doc::validate(&doc)?;
    Ok(Conversion {
        doc,
        warnings: group_warnings(warnings),
        colours,
        background_area,
    })
}

fn check_options(o: &Options) -> Result<()> {
    let (v, flag, unit) = match o.sizing {
        Sizing::Width(v) => (v, "--width", "metres"),
        Sizing::Height(v) => (v, "--height", "metres"),
        Sizing::Scale(v) => (v, "--scale", "metres per SVG unit"),
    };
    if !(v.is_finite() && v > 0.0) {
        return Err(Error::Usage(format!(
            "{flag} must be a positive number of {unit}, not {v}"
        )));
    }
    if !(o.tolerance.is_finite() && o.tolerance > 0.0) {
        return Err(Error::Usage(format!(
            "--tolerance must be positive metres, not {}",
            o.tolerance
        )));
    }
    // Bounded by design: the points grow as 1/sqrt(tolerance) (1e-9 m made a 12 m mural 60 MB),
    // and a document's coordinates are written to 0.1 mm, so a finer tolerance buys nothing.
    if o.tolerance < MIN_TOLERANCE {
        return Err(Error::Usage(format!(
            "--tolerance {} m is finer than {MIN_TOLERANCE} m: the document's coordinates are \
             written to 0.1 mm, so a finer tolerance only adds points",
            o.tolerance
        )));
    }
    if !(o.origin[0].is_finite() && o.origin[1].is_finite()) {
        return Err(Error::Usage("--origin must be finite".into()));
    }
    if !(o.thin_cap.is_finite() && o.thin_cap > 0.0 && o.thin_cap <= 1.0) {
        return Err(Error::Usage(format!(
            "--thin-cap must be positive metres, at most 1, not {}",
            o.thin_cap
        )));
    }
    for (v, flag) in [
        (o.merge_delta_e, "--merge-delta-e"),
        (o.max_delta_e, "--max-delta-e"),
    ] {
        if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
            return Err(Error::Usage(format!(
                "{flag} must be a CIEDE2000 difference between 0 and 100, not {v}"
            )));
        }
    }
    Ok(())
}

/// Attributes whose numbers place geometry; a non-finite number in one of them is an error
/// (usvg would silently drop the shape, leaving the artist with a missing line).
const GEOMETRY_ATTRS: [&str; 18] = [
    "d",
    "points",
    "x",
    "y",
    "x1",
    "y1",
    "x2",
    "y2",
    "cx",
    "cy",
    "r",
    "rx",
    "ry",
    "width",
    "height",
    "transform",
    "viewBox",
    "stroke-width",
];

/// Rejects geometry attributes holding a number that is not finite (`NaN`, `Infinity`, `1e400`)
/// or too large for the single precision usvg computes in.
fn check_numbers(xml: &roxmltree::Document) -> Result<()> {
    for n in xml.descendants().filter(roxmltree::Node::is_element) {
        for a in n.attributes() {
            if a.namespace().is_some() || !GEOMETRY_ATTRS.contains(&a.name()) {
                continue;
            }
            if let Some(bad) = non_finite_number(a.value()) {
                let pos = xml.text_pos_at(n.range().start);
                let what = match n.attribute("id") {
                    Some(id) => format!("element '{id}'"),
                    None => format!("<{}>", n.tag_name().name()),
                };
                return Err(Error::invalid(
                    format!("line {} column {}", pos.row, pos.col),
                    format!(
                        "{what}: attribute {} has the non-finite coordinate '{bad}'",
                        a.name()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The first number in `s` that is not finite in single precision, or a `NaN`/`Infinity` word.
fn non_finite_number(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let starts_number = c.is_ascii_digit()
            || (c == b'.' && b.get(i + 1).is_some_and(u8::is_ascii_digit))
            || ((c == b'-' || c == b'+') && b.get(i + 1).is_some_and(|&d| d.is_ascii_digit() || d == b'.'));
        if starts_number {
            let start = i;
            if c == b'-' || c == b'+' {
                i += 1;
            }
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            if i < b.len() && b[i] == b'.' {
                i += 1;
                while i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                let mut j = i + 1;
                if j < b.len() && (b[j] == b'-' || b[j] == b'+') {
                    j += 1;
                }
                if j < b.len() && b[j].is_ascii_digit() {
                    while j < b.len() && b[j].is_ascii_digit() {
                        j += 1;
                    }
                    i = j;
                }
            }
            let token = &s[start..i];
            if token
                .parse::<f64>()
                .is_ok_and(|v| !v.is_finite() || v.abs() > f64::from(f32::MAX))
            {
                return Some(token.to_string());
            }
        } else if c.is_ascii_alphabetic() {
            let start = i;
            while i < b.len() && b[i].is_ascii_alphabetic() {
                i += 1;
            }
            let word = s[start..i].to_ascii_lowercase();
            if matches!(word.as_str(), "nan" | "inf" | "infinity") {
                // Keep a sign written just before the word.
                let from = if start > 0 && matches!(b[start - 1], b'-' | b'+') {
                    start - 1
                } else {
                    start
                };
                return Some(s[from..i].to_string());
            }
        } else {
            i += 1;
        }
    }
    None
}

/// True when a group's clip path cannot hide any of its content: it is a plain axis-aligned
/// rectangle (as usvg makes for nested `svg`, `symbol` and marker viewports) around the content.
fn clips_nothing(g: &usvg::Group) -> bool {
    let Some(clip) = g.clip_path() else {
        return true;
    };
    if clip.clip_path().is_some() || clip.transform().has_skew() {
        return false;
    }
    let [usvg::Node::Path(p)] = clip.root().children() else {
        return false;
    };
    if !p.abs_transform().is_identity() {
        return false;
    }
    let data = p.data();
    let r = data.bounds();
    let corner = |q: &usvg::tiny_skia_path::Point| {
        let on = |v: f32, a: f32, b: f32| {
            (v - a).abs() <= 1e-4 * (1.0 + a.abs()) || (v - b).abs() <= 1e-4 * (1.0 + b.abs())
        };
        on(q.x, r.left(), r.right()) && on(q.y, r.top(), r.bottom())
    };
    let lines_only = data.segments().all(|s| {
        matches!(
            s,
            PathSegment::MoveTo(_) | PathSegment::LineTo(_) | PathSegment::Close
        )
    });
    if !lines_only || !data.points().iter().all(corner) {
        return false;
    }
    let Some(rect) = r.transform(clip.transform()) else {
        return false;
    };
    let content = g.stroke_bounding_box();
    let eps = 1e-3 * (1.0 + rect.width().max(rect.height()));
    content.left() >= rect.left() - eps
        && content.top() >= rect.top() - eps
        && content.right() <= rect.right() + eps
        && content.bottom() <= rect.bottom() + eps
}

/// The real size the SVG gives itself: its root `width` and `height` with a physical unit (`mm`,
/// `cm`, `in`, `pt`, `pc`, or `m`), in metres, for `svg2paths --real-size`.
///
/// Errors (bad input, exit 2) when the root has no such width: a unitless or `px` width is screen
/// pixels, not a size on a wall, and a `%` width is relative to nothing.
///
/// ```
/// let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" width="3000mm" height="1.2m" viewBox="0 0 300 120"/>"#;
/// let [w, h] = muralist::plan::svg::real_size(svg).unwrap();
/// assert!((w - 3.0).abs() < 1e-12 && (h - 1.2).abs() < 1e-12);
/// assert!(muralist::plan::svg::real_size(br#"<svg xmlns="http://www.w3.org/2000/svg" width="800"/>"#).is_err());
/// ```
pub fn real_size(svg: &[u8]) -> Result<[f64; 2]> {
    let text = decode(svg)?;
    let xml = roxmltree::Document::parse_with_options(
        &text,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .map_err(|e| Error::invalid("", format!("not valid XML: {e}")))?;
    let root = xml.root_element();
    let mut out = [0.0; 2];
    for (o, name) in out.iter_mut().zip(["width", "height"]) {
        let raw = root.attribute(name).unwrap_or("").trim();
        let (num, unit) = raw.split_at(
            raw.find(|c: char| c.is_ascii_alphabetic() || c == '%')
                .unwrap_or(raw.len()),
        );
        let per_unit = match unit {
            "mm" => 1e-3,
            "cm" => 1e-2,
            "m" => 1.0,
            "in" => 0.0254,
            "pt" => 0.0254 / 72.0,
            "pc" => 0.0254 / 6.0,
            _ if raw.is_empty() => {
                return Err(Error::invalid(
                    "<svg>",
                    format!(
                        "the root has no {name}: the SVG gives no real size; give --width, --height \
                         or --scale instead of --real-size"
                    ),
                ));
            }
            _ => {
                return Err(Error::invalid(
                    format!("<svg {name}>"),
                    format!(
                        "'{raw}' has no physical unit (mm, cm, m, in, pt, pc): the SVG gives no real \
                         size; give --width, --height or --scale instead of --real-size"
                    ),
                ));
            }
        };
        let v: f64 = num
            .trim()
            .parse()
            .map_err(|_| Error::invalid(format!("<svg {name}>"), format!("'{raw}' is not a length")))?;
        if !(v.is_finite() && v > 0.0 && v * per_unit <= doc::MAX_COORD) {
            return Err(Error::invalid(
                format!("<svg {name}>"),
                format!("'{raw}' is not a positive size a wall can have"),
            ));
        }
        *o = v * per_unit;
    }
    Ok(out)
}

/// The one-line summary `svg2paths` prints: what it drew and where it lies on the wall.
pub fn summary(doc: &Document) -> String {
    let colours: std::collections::BTreeSet<Color> = doc
        .paths
        .iter()
        .map(|p| p.color)
        .chain(doc.regions.iter().map(|r| r.color))
        .collect();
    let mut s = format!(
        "{} stroke path(s) and {} filled region(s) in {} colour(s)",
        doc.paths.len(),
        doc.regions.len(),
        colours.len()
    );
    if let Some(b) = doc.bounds() {
        use crate::show::fixed;
        s.push_str(&format!(
            ", {} x {} m from ({}, {}) to ({}, {})",
            fixed(b[2] - b[0], 2),
            fixed(b[3] - b[1], 2),
            fixed(b[0], 2),
            fixed(b[1], 2),
            fixed(b[2], 2),
            fixed(b[3], 2)
        ));
    }
    s
}

fn decode(svg: &[u8]) -> Result<String> {
    if svg.starts_with(&[0x1f, 0x8b]) {
        use std::io::Read;
        let mut out = String::new();
        flate2::read::GzDecoder::new(svg)
            .read_to_string(&mut out)
            .map_err(|e| Error::invalid("", format!("not a valid SVGZ (gzip) file: {e}")))?;
        return Ok(out);
    }
    String::from_utf8(svg.to_vec()).map_err(|e| {
        Error::invalid(
            format!("byte {}", e.utf8_error().valid_up_to()),
            "not UTF-8 text: not an SVG file",
        )
    })
}

fn usvg_error(e: &usvg::Error) -> String {
    match e {
        usvg::Error::InvalidSize => {
            "the SVG has no valid size: give it a viewBox or positive width and height".to_string()
        }
        usvg::Error::ElementsLimitReached => "the SVG has more than 1,000,000 elements".to_string(),
        other => format!("cannot read the SVG: {other}"),
    }
}

/// The id of the Inkscape layer labelled (or with id) `name`.
fn layer_id(xml: &roxmltree::Document, name: &str) -> Result<String> {
    let layers: Vec<_> = xml
        .descendants()
        .filter(|n| n.attribute((INKSCAPE_NS, "groupmode")) == Some("layer"))
        .collect();
    let found = layers
        .iter()
        .find(|n| n.attribute((INKSCAPE_NS, "label")) == Some(name))
        .or_else(|| layers.iter().find(|n| n.attribute("id") == Some(name)));
    match found {
        Some(n) => n.attribute("id").map(str::to_string).ok_or_else(|| {
            Error::invalid(
                format!("layer '{name}'"),
                "the layer has no id attribute; give it one to select it",
            )
        }),
        None => {
            let names: Vec<_> = layers
                .iter()
                .filter_map(|n| n.attribute((INKSCAPE_NS, "label")).or(n.attribute("id")))
                .collect();
            Err(Error::invalid(
                format!("layer '{name}'"),
                if names.is_empty() {
                    "no such layer: the SVG has no Inkscape layers".to_string()
                } else {
                    format!("no such layer; the layers are: {}", names.join(", "))
                },
            ))
        }
    }
}

fn load_fonts(uopt: &mut usvg::Options, opts: &Options) {
    let db = uopt.fontdb_mut();
    for dir in &opts.font_dirs {
        db.load_fonts_dir(dir);
    }
    let own = db.faces().next().map(|f| f.families[0].0.clone());
    if opts.system_fonts {
        db.load_system_fonts();
    }
    // Generic families default to Windows fonts; point them at fonts that exist here, the
    // user's own font directory first.
    let fallback = own.or_else(|| {
        ["Noto Sans", "DejaVu Sans", "Liberation Sans"]
            .into_iter()
            .find(|f| db.faces().any(|face| face.families.iter().any(|(n, _)| n == f)))
            .map(str::to_string)
            .or_else(|| db.faces().next().map(|f| f.families[0].0.clone()))
    });
    if let Some(f) = fallback {
        db.set_sans_serif_family(f.clone());
        db.set_serif_family(f.clone());
        uopt.font_family = f;
    }
}

/// A stroke as SVG describes it, in the element's user units.
struct StrokeSpec {
    color: Color,
    alpha: f64,
    /// The stroke's width, canvas units (user width times the transform's scale).
    width: f64,
    /// The centreline in canvas units, dashed when the stroke is.
    centreline: BezPath,
    /// The user-space path, its stroke style (caps, joins, dashes) and transform to the canvas,
    /// for the outline of a wide stroke.
    user: usvg::tiny_skia_path::Path,
    style: usvg::tiny_skia_path::Stroke,
    transform: Affine,
}

/// A gradient fill as SVG describes it, for bands of palette colours.
#[derive(Clone)]
struct GradientSpec {
    /// Linear: from `a` to `b`; radial: centre `a`, radius `r` (the focal point is not used).
    linear: bool,
    a: kurbo::Point,
    b: kurbo::Point,
    r: f64,
    /// Gradient space to canvas.
    transform: Affine,
    /// `(offset, colour)` of the stops.
    stops: Vec<(f64, [f64; 3])>,
}

impl GradientSpec {
    fn of(paint: &usvg::Paint, t: Affine) -> Option<GradientSpec> {
        let rgb = |s: &usvg::Stop| [s.color().red, s.color().green, s.color().blue].map(f64::from);
        let stops = |st: &[usvg::Stop]| -> Vec<(f64, [f64; 3])> {
            st.iter().map(|s| (f64::from(s.offset().get()), rgb(s))).collect()
        };
        match paint {
            usvg::Paint::LinearGradient(g) => Some(GradientSpec {
                linear: true,
                a: kurbo::Point::new(f64::from(g.x1()), f64::from(g.y1())),
                b: kurbo::Point::new(f64::from(g.x2()), f64::from(g.y2())),
                r: 0.0,
                transform: t * affine(g.transform()),
                stops: stops(g.stops()),
            }),
            usvg::Paint::RadialGradient(g) => Some(GradientSpec {
                linear: false,
                a: kurbo::Point::new(f64::from(g.cx()), f64::from(g.cy())),
                b: kurbo::Point::new(f64::from(g.cx()), f64::from(g.cy())),
                r: f64::from(g.r().get()),
                transform: t * affine(g.transform()),
                stops: stops(g.stops()),
            }),
            usvg::Paint::Pattern(_) | usvg::Paint::Color(_) => None,
        }
    }

    /// The gradient's colour at `t` (padded outside 0..1).
    fn at(&self, t: f64) -> [f64; 3] {
        let t = t.clamp(0.0, 1.0);
        let Some(first) = self.stops.first() else {
            return [0.0; 3];
        };
        if t <= first.0 {
            return first.1;
        }
        for w in self.stops.windows(2) {
            if t <= w[1].0 {
                let span = (w[1].0 - w[0].0).max(1e-12);
                let u = ((t - w[0].0) / span).clamp(0.0, 1.0);
                return [0, 1, 2].map(|i| w[0].1[i] + (w[1].1[i] - w[0].1[i]) * u);
            }
        }
        self.stops[self.stops.len() - 1].1
    }

    /// Bands `[t0, t1)` of the gradient parameter painted by one can each: the gradient sampled
    /// at 256 points, each sample's nearest can, a band where the can changes (between samples).
    fn bands(&self, palette: &Palette) -> Vec<(f64, f64, Color)> {
        const N: usize = 256;
        let mut out: Vec<(f64, f64, Color)> = Vec::new();
        for k in 0..=N {
            let t = k as f64 / N as f64;
            let can = palette
                .nearest(colour::to_color(self.at(t)))
                .map_or(Color::BLACK, |(c, _)| c.color);
            match out.last_mut() {
                Some(last) if last.2 == can => last.1 = t,
                Some(last) => {
                    let mid = t - 0.5 / N as f64;
                    last.1 = mid;
                    out.push((mid, t, can));
                }
                None => out.push((t, t, can)),
            }
        }
        out
    }
}

/// One painted SVG shape in canvas units (y down).
struct Item {
    source: String,
    geometry: BezPath,
    fill: Option<(Color, FillRule, f64)>,
    /// The fill's gradient, when it is one (painted in bands with a palette).
    gradient: Option<Box<GradientSpec>>,
    stroke: Option<StrokeSpec>,
    /// `paint-order: stroke`: the stroke is painted first.
    stroke_first: bool,
}

/// A clip path in canvas units: the union of its parts, within its own clip path.
struct ClipSpec {
    parts: Vec<ClipPart>,
    inner: Option<Box<ClipSpec>>,
}

/// Shapes of a clip path (their union), within the clip path of their own group, if any.
struct ClipPart {
    geometry: Vec<(BezPath, FillRule)>,
    clip: Option<Box<ClipSpec>>,
}

/// A mask in canvas units: its content, its rectangle, its kind, within its own mask.
struct MaskSpec {
    ops: Vec<Op>,
    rect: BezPath,
    alpha: bool,
    inner: Option<Box<MaskSpec>>,
}

/// How a gradient paint is painted.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Gradient {
    /// In bands of the palette's cans (a fill with `--palette`).
    Bands,
    /// As its average colour, with a warning: a fill without a palette.
    FillAverage,
    /// As its average colour, with a warning: a stroke, with or without a palette.
    StrokeAverage,
}

/// What the SVG paints, in paint order.
enum Op {
    Shape(Item),
    /// A group composited on its own: with opacity, a clip path or a mask.
    Group {
        ops: Vec<Op>,
        opacity: f64,
        clip: Option<ClipSpec>,
        mask: Option<MaskSpec>,
    },
}

fn affine(t: usvg::Transform) -> Affine {
    Affine::new([t.sx, t.ky, t.kx, t.sy, t.tx, t.ty].map(f64::from))
}

struct Collector<'a> {
    warnings: &'a mut Vec<Warning>,
    /// A palette is given: gradient fills are painted in bands of it.
    banded: bool,
    /// Whether any text produced glyph outlines.
    text_drawn: bool,
}

impl Collector<'_> {
    /// The ops of a group's children, `t` the transform of the group's user space to the canvas.
    fn children(&mut self, g: &usvg::Group, t: Affine, out: &mut Vec<Op>) {
        for n in g.children() {
            self.node(n, t, out);
        }
    }

    fn group(&mut self, g: &usvg::Group, parent: Affine, out: &mut Vec<Op>) {
        let opacity = f64::from(g.opacity().get());
        if opacity <= 1e-3 {
            return;
        }
        let t = parent * affine(g.transform());
        if !g.filters().is_empty() {
            self.warnings
                .push(Warning::new(label(g.id()), "filter effects ignored"));
        }
        let clip = if clips_nothing(g) {
            None
        } else {
            g.clip_path().map(|c| self.clip_spec(c, t))
        };
        let mask = g.mask().map(|m| self.mask_spec(m, t));
        if opacity >= 1.0 - 1e-3 && clip.is_none() && mask.is_none() {
            self.children(g, t, out);
            return;
        }
        let mut ops = Vec::new();
        self.children(g, t, &mut ops);
        out.push(Op::Group {
            ops,
            opacity,
            clip,
            mask,
        });
    }

    fn clip_spec(&mut self, c: &usvg::ClipPath, t: Affine) -> ClipSpec {
        let tc = t * affine(c.transform());
        let mut parts = Vec::new();
        self.clip_parts(c.root(), tc, &mut parts);
        ClipSpec {
            parts,
            // A clip path's own clip path is in the clipped element's space.
            inner: c.clip_path().map(|inner| Box::new(self.clip_spec(inner, t))),
        }
    }

    fn clip_parts(&mut self, g: &usvg::Group, t: Affine, parts: &mut Vec<ClipPart>) {
        for n in g.children() {
            match n {
                usvg::Node::Path(p) if p.is_visible() => {
                    let rule = p.fill().map_or(FillRule::Nonzero, |f| fill_rule(f.rule()));
                    parts.push(ClipPart {
                        geometry: vec![(t * to_bez(p.data()), rule)],
                        clip: None,
                    });
                }
                usvg::Node::Text(text) => {
                    let f = text.flattened();
                    self.clip_parts(f, t * affine(f.transform()), parts);
                }
                usvg::Node::Group(inner) => {
                    let ti = t * affine(inner.transform());
                    match inner.clip_path() {
                        Some(c) => {
                            // A child with its own clip path: its union, clipped by it, is one part.
                            let mut sub = Vec::new();
                            self.clip_parts(inner, ti, &mut sub);
                            parts.push(ClipPart {
                                geometry: sub.into_iter().flat_map(|p| p.geometry).collect(),
                                clip: Some(Box::new(self.clip_spec(c, ti))),
                            });
                        }
                        None => self.clip_parts(inner, ti, parts),
                    }
                }
                _ => {}
            }
        }
    }

    fn mask_spec(&mut self, m: &usvg::Mask, t: Affine) -> MaskSpec {
        let r = m.rect();
        let rect = t * kurbo::Rect::new(
            f64::from(r.left()),
            f64::from(r.top()),
            f64::from(r.right()),
            f64::from(r.bottom()),
        )
        .to_path(0.1);
        let mut ops = Vec::new();
        self.children(m.root(), t, &mut ops);
        MaskSpec {
            ops,
            rect,
            alpha: m.kind() == usvg::MaskType::Alpha,
            inner: m.mask().map(|inner| Box::new(self.mask_spec(inner, t))),
        }
    }

    /// Walks `g` in paint order and collects the nodes whose id is in `ids`, with everything
    /// inside them, under the opacity, clips and masks of their ancestors.
    fn selected(&mut self, g: &usvg::Group, parent: Affine, ids: &[String], out: &mut Vec<Op>) {
        let opacity = f64::from(g.opacity().get());
        if opacity <= 1e-3 {
            return;
        }
        let t = parent * affine(g.transform());
        let mut ops = Vec::new();
        for n in g.children() {
            if !n.id().is_empty() && ids.iter().any(|id| id == n.id()) {
                self.node(n, t, &mut ops);
            } else if let usvg::Node::Group(inner) = n {
                self.selected(inner, t, ids, &mut ops);
            }
        }
        if ops.is_empty() {
            return;
        }
        let clip = if clips_nothing(g) {
            None
        } else {
            g.clip_path().map(|c| self.clip_spec(c, t))
        };
        let mask = g.mask().map(|m| self.mask_spec(m, t));
        if opacity >= 1.0 - 1e-3 && clip.is_none() && mask.is_none() {
            out.extend(ops);
        } else {
            out.push(Op::Group {
                ops,
                opacity,
                clip,
                mask,
            });
        }
    }

    fn node(&mut self, n: &usvg::Node, t: Affine, out: &mut Vec<Op>) {
        match n {
            usvg::Node::Group(g) => self.group(g, t, out),
            usvg::Node::Path(p) => self.path(p, t, p.id(), out),
            usvg::Node::Image(i) => self.warnings.push(Warning::new(
                label(i.id()),
                "raster image skipped: a drone paints vectors",
            )),
            usvg::Node::Text(text) => {
                let mut ops = Vec::new();
                self.text_group(text.flattened(), t, text.id(), &mut ops);
                if ops.is_empty() {
                    self.warnings.push(Warning::new(
                        label(text.id()),
                        "text drew nothing: no font found for it (add one with --font-dir)",
                    ));
                } else {
                    self.text_drawn = true;
                    out.extend(ops);
                }
            }
        }
    }

    fn text_group(&mut self, g: &usvg::Group, parent: Affine, text_id: &str, out: &mut Vec<Op>) {
        if g.opacity().get() <= 1e-3 {
            return;
        }
        let t = parent * affine(g.transform());
        for n in g.children() {
            match n {
                usvg::Node::Group(inner) => self.text_group(inner, t, text_id, out),
                usvg::Node::Path(p) => self.path(p, t, text_id, out),
                other => self.node(other, t, out),
            }
        }
    }

    fn path(&mut self, p: &usvg::Path, t: Affine, source: &str, out: &mut Vec<Op>) {
        if !p.is_visible() {
            return;
        }
        let user = to_bez(p.data());
        let fill = p.fill().and_then(|f| {
            let o = f64::from(f.opacity().get());
            let how = if self.banded {
                Gradient::Bands
            } else {
                Gradient::FillAverage
            };
            let (c, a) = self.colour(f.paint(), source, how);
            (o * a > 1e-3).then(|| (c, fill_rule(f.rule()), o * a))
        });
        let gradient = p
            .fill()
            .and_then(|f| GradientSpec::of(f.paint(), t))
            .map(Box::new);
        let mut stroke = None;
        if let Some(s) = p.stroke() {
            let o = f64::from(s.opacity().get());
            let (color, a) = self.colour(s.paint(), source, Gradient::StrokeAverage);
            if o * a > 1e-3 {
                let width = f64::from(s.width().get()) * t.determinant().abs().sqrt();
                let mut centreline = user.clone();
                let mut style = s.to_tiny_skia();
                if let Some(d) = s.dasharray() {
                    let dashes: Vec<f64> = d.iter().map(|v| f64::from(*v)).collect();
                    let period: f64 = dashes.iter().sum();
                    if period > 0.0 {
                        // Bounded by design: a pattern of more than MAX_DASHES dashes along one
                        // path (a unit mistake, or a texture no drone can paint) is painted
                        // solid, with one warning, instead of millions of crumbs.
                        let count = user.perimeter(1e-2) / period * dashes.len() as f64 / 2.0;
                        if count > MAX_DASHES {
                            self.warnings.push(
                                Warning::new(
                                    element(source),
                                    format!(
                                        "stroke-dasharray would cut this path into {count:.0} dashes (at most \
                                         {MAX_DASHES}): painted as a solid line"
                                    ),
                                )
                                .of_kind("dash pattern too fine to paint: painted solid"),
                            );
                            // The outline of a wide stroke is solid too.
                            style.dash = None;
                        } else {
                            let els = kurbo::dash(user.iter(), f64::from(s.dashoffset()), &dashes);
                            centreline = BezPath::from_vec(els.collect());
                        }
                    }
                }
                stroke = Some(StrokeSpec {
                    color,
                    alpha: o * a,
                    width,
                    centreline: t * centreline,
                    user: p.data().clone(),
                    style,
                    transform: t,
                });
            }
        }
        if fill.is_none() && stroke.is_none() {
            return;
        }
        out.push(Op::Shape(Item {
            source: source.to_string(),
            geometry: t * user,
            fill,
            gradient,
            stroke,
            stroke_first: p.paint_order() == usvg::PaintOrder::StrokeAndFill,
        }));
    }

    /// A paint's colour and its own opacity (a gradient's stops may be translucent); `how` a
    /// gradient is painted (in bands: no average warning).
    fn colour(&mut self, paint: &usvg::Paint, source: &str, how: Gradient) -> (Color, f64) {
        match paint {
            usvg::Paint::Color(c) => (Color([c.red, c.green, c.blue]), 1.0),
            usvg::Paint::LinearGradient(g) => self.average(g.stops(), source, "linear gradient", how),
            usvg::Paint::RadialGradient(g) => self.average(g.stops(), source, "radial gradient", how),
            usvg::Paint::Pattern(p) => {
                let mut sum = [0.0; 3];
                let mut n = 0.0;
                pattern_colours(p.root(), &mut |c| {
                    for (s, v) in sum.iter_mut().zip(c.0) {
                        *s += f64::from(v);
                    }
                    n += 1.0;
                });
                let c = if n > 0.0 {
                    Color(sum.map(|s| (s / n).round() as u8))
                } else {
                    Color::BLACK
                };
                self.warnings.push(Warning::new(
                    element(source),
                    format!("pattern painted as its average colour {c}"),
                ));
                (c, 1.0)
            }
        }
    }

    fn average(&mut self, stops: &[usvg::Stop], source: &str, what: &str, how: Gradient) -> (Color, f64) {
        let c = average_stops(stops);
        let alpha = if stops.is_empty() {
            1.0
        } else {
            stops.iter().map(|s| f64::from(s.opacity().get())).sum::<f64>() / stops.len() as f64
        };
        let note = match how {
            Gradient::Bands => None,
            Gradient::FillAverage => Some(format!(
                "{what} painted as its average colour {c} (with --palette: in bands of its cans)"
            )),
            Gradient::StrokeAverage => Some(format!(
                "{what} stroke painted as its average colour {c} (gradient strokes are always averaged, with \
                 or without --palette)"
            )),
        };
        if let Some(note) = note {
            self.warnings.push(Warning::new(element(source), note));
        }
        (c, alpha)
    }
}

fn pattern_colours(g: &usvg::Group, f: &mut dyn FnMut(Color)) {
    for n in g.children() {
        match n {
            usvg::Node::Group(g) => pattern_colours(g, f),
            usvg::Node::Path(p) => {
                for paint in [p.fill().map(|x| x.paint()), p.stroke().map(|x| x.paint())]
                    .into_iter()
                    .flatten()
                {
                    if let usvg::Paint::Color(c) = paint {
                        f(Color([c.red, c.green, c.blue]));
                    }
                }
            }
            _ => {}
        }
    }
}

/// The average colour of a gradient: each stop's colour weighted by the share of the gradient
/// vector it is nearest to (piecewise-linear colours average to the mean of their ends).
pub fn average_stops(stops: &[usvg::Stop]) -> Color {
    let Some(first) = stops.first() else {
        return Color::BLACK;
    };
    let rgb = |s: &usvg::Stop| [s.color().red, s.color().green, s.color().blue].map(f64::from);
    if stops.len() == 1 {
        return Color(rgb(first).map(|v| v.round() as u8));
    }
    let mut sum = [0.0; 3];
    let mut total = 0.0;
    let off = |s: &usvg::Stop| f64::from(s.offset().get());
    // Flat colour before the first and after the last stop.
    for (s, w) in [
        (first, off(first)),
        (&stops[stops.len() - 1], 1.0 - off(&stops[stops.len() - 1])),
    ] {
        for (a, v) in sum.iter_mut().zip(rgb(s)) {
            *a += v * w;
        }
        total += w;
    }
    for pair in stops.windows(2) {
        let w = (off(&pair[1]) - off(&pair[0])).max(0.0);
        let (a, b) = (rgb(&pair[0]), rgb(&pair[1]));
        for ((s, x), y) in sum.iter_mut().zip(a).zip(b) {
            *s += (x + y) / 2.0 * w;
        }
        total += w;
    }
    if total <= 0.0 {
        return Color(rgb(first).map(|v| v.round() as u8));
    }
    Color(sum.map(|v| (v / total).round().clamp(0.0, 255.0) as u8))
}

fn fill_rule(r: usvg::FillRule) -> FillRule {
    match r {
        usvg::FillRule::NonZero => FillRule::Nonzero,
        usvg::FillRule::EvenOdd => FillRule::Evenodd,
    }
}

fn label(id: &str) -> String {
    if id.is_empty() {
        String::new()
    } else {
        format!("element '{id}'")
    }
}

fn to_bez(data: &usvg::tiny_skia_path::Path) -> BezPath {
    let mut b = BezPath::new();
    let pt = |p: usvg::tiny_skia_path::Point| kurbo::Point::new(f64::from(p.x), f64::from(p.y));
    for seg in data.segments() {
        match seg {
            PathSegment::MoveTo(p) => b.move_to(pt(p)),
            PathSegment::LineTo(p) => b.line_to(pt(p)),
            PathSegment::QuadTo(p1, p) => b.quad_to(pt(p1), pt(p)),
            PathSegment::CubicTo(p1, p2, p) => b.curve_to(pt(p1), pt(p2), pt(p)),
            PathSegment::Close => b.close_path(),
        }
    }
    b
}

/// The bounding box `[x0, y0, x1, y1]` (canvas units) of what the ops paint, strokes included.
fn content_box(ops: &[Op]) -> Option<[f64; 4]> {
    fn walk(ops: &[Op], out: &mut Option<kurbo::Rect>) {
        for op in ops {
            match op {
                Op::Shape(it) => {
                    let mut r = it.geometry.bounding_box();
                    if let Some(s) = &it.stroke {
                        r = r.inflate(s.width / 2.0, s.width / 2.0);
                    }
                    *out = Some(out.map_or(r, |o| o.union(r)));
                }
                Op::Group { ops, .. } => walk(ops, out),
            }
        }
    }
    let mut out = None;
    walk(ops, &mut out);
    out.filter(|r| r.width() > 0.0 && r.height() > 0.0)
        .map(|r| [r.x0, r.y0, r.x1, r.y1])
}

/// A stroke whose width on the wall is within this fraction of the thin cap's width is painted by
/// the thin cap in one pass; a wider one becomes a region, a narrower one is painted at the
/// cap's width with a warning.
pub const THIN_TOLERANCE: f64 = 0.25;

/// Paint a square metre of fill takes at `plan-spray`'s and `infill`'s defaults, grams (2 g/s of
/// the wide cap at 0.4 m/s over lines 0.05 m apart): used only for the paint saved on the wall's
/// colour.
pub const FILL_G_PER_M2: f64 = 100.0;
/// Paint in one can, grams (`plan-spray --can-grams`).
pub const CAN_G: f64 = 300.0;

/// Evaluates the ops on the wall into a [`Scene`].
struct Painter<'a> {
    to_wall: Affine,
    /// The cans, when given: gradients are painted in bands of them.
    palette: Option<&'a Palette>,
    scale: f64,
    tolerance: f64,
    thin_cap: f64,
    /// Paint-order number of the next shape painted.
    layer: u32,
    warnings: &'a mut Vec<Warning>,
    /// Every stroke as its outline (inside masks).
    outline_all: bool,
    /// Every colour white (an alpha mask).
    white: bool,
}

fn element(source: &str) -> String {
    if source.is_empty() {
        "an element without an id".to_string()
    } else {
        format!("element '{source}'")
    }
}

impl Painter<'_> {
    fn run(&mut self, ops: &[Op], scene: &mut Scene) -> Result<()> {
        for op in ops {
            match op {
                Op::Shape(item) => self.shape(item, scene)?,
                Op::Group {
                    ops,
                    opacity,
                    clip,
                    mask,
                    ..
                } => {
                    let mut sub = Scene::new(scene.background);
                    self.run(ops, &mut sub)?;
                    if let Some(c) = clip {
                        let s = self.clip_shapes(c)?;
                        sub.clip(&s);
                    }
                    if let Some(m) = mask {
                        let s = self.mask_shapes(m)?;
                        sub.clip(&s);
                    }
                    scene.composite(sub, *opacity);
                }
            }
        }
        Ok(())
    }

    /// Flattens canvas geometry on the wall; errors name the element when a coordinate is absurd.
    fn polylines(&self, geom: &BezPath, source: &str) -> Result<Vec<(Vec<Point>, bool)>> {
        let wall = self.to_wall * geom.clone();
        let subpaths = flatten(&wall, self.tolerance);
        for (pts, _) in &subpaths {
            for p in pts {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(Error::invalid(element(source), "a coordinate is not finite"));
                }
                if p[0].abs() > doc::MAX_COORD || p[1].abs() > doc::MAX_COORD {
                    return Err(Error::invalid(
                        element(source),
                        format!(
                            "coordinate ({:.0}, {:.0}) m is absurd for a wall: check the scale",
                            p[0], p[1]
                        ),
                    ));
                }
            }
        }
        Ok(subpaths)
    }

    /// Canvas geometry filled by its rule, on the wall, as disjoint shapes.
    fn shapes(&self, geom: &BezPath, rule: FillRule, source: &str) -> Result<Shapes> {
        let rings: Vec<Vec<Point>> = self
            .polylines(geom, source)?
            .into_iter()
            .filter_map(|(mut ring, _)| {
                if ring.len() > 1 && crate::geom::dist(ring[0], ring[ring.len() - 1]) < 1e-9 {
                    ring.pop();
                }
                ring.dedup_by(|a, b| crate::geom::dist(*a, *b) <= 1e-9);
                (ring.len() >= 3).then_some(ring)
            })
            .collect();
        Ok(scene::from_rings(&rings, rule == FillRule::Evenodd))
    }

    fn colour(&self, c: Color) -> [f64; 3] {
        if self.white { [255.0; 3] } else { colour::rgb(c) }
    }

    fn next_layer(&mut self) -> u32 {
        self.layer += 1;
        self.layer - 1
    }

    fn shape(&mut self, item: &Item, scene: &mut Scene) -> Result<()> {
        if item.stroke_first {
            self.stroke(item, scene)?;
            self.fill(item, scene)
        } else {
            self.fill(item, scene)?;
            self.stroke(item, scene)
        }
    }

    fn fill(&mut self, item: &Item, scene: &mut Scene) -> Result<()> {
        let Some((c, rule, alpha)) = item.fill else {
            return Ok(());
        };
        let shapes = self.shapes(&item.geometry, rule, &item.source)?;
        let layer = self.next_layer();
        if let (Some(g), Some(palette), false) = (&item.gradient, self.palette, self.white) {
            // Bands of palette colours across the gradient, each cut out of the shape.
            let bands = g.bands(palette);
            let inv = g.transform.inverse();
            let bb = item.geometry.bounding_box();
            let corners = [
                kurbo::Point::new(bb.x0, bb.y0),
                kurbo::Point::new(bb.x1, bb.y0),
                kurbo::Point::new(bb.x1, bb.y1),
                kurbo::Point::new(bb.x0, bb.y1),
            ]
            .map(|p| inv * p);
            let reach = corners.iter().map(|p| p.distance(g.a)).fold(0.0, f64::max) + 1.0;
            let n = bands.len();
            for (k, &(t0, t1, can)) in bands.iter().enumerate() {
                let band = if g.linear {
                    let d = g.b - g.a;
                    let len2 = d.hypot2().max(1e-12);
                    let u = d / len2.sqrt();
                    let nrm = kurbo::Vec2::new(-u.y, u.x) * (reach * 2.0 + d.hypot());
                    let lo = if k == 0 { -reach / len2.sqrt() - 1.0 } else { t0 };
                    let hi = if k + 1 == n {
                        reach / len2.sqrt() + 1.0 + 1.0
                    } else {
                        t1
                    };
                    let (pa, pb) = (g.a + d * lo, g.a + d * hi);
                    let mut bp = BezPath::new();
                    bp.move_to(pa - nrm);
                    bp.line_to(pb - nrm);
                    bp.line_to(pb + nrm);
                    bp.line_to(pa + nrm);
                    bp.close_path();
                    bp
                } else {
                    let r0 = if k == 0 { 0.0 } else { t0 * g.r };
                    let r1 = if k + 1 == n {
                        reach.max(g.r) + 1.0
                    } else {
                        t1 * g.r
                    };
                    let mut bp = kurbo::Circle::new(g.a, r1).to_path(1e-3 * g.r.max(1e-6));
                    if r0 > 0.0 {
                        bp.extend(kurbo::Circle::new(g.a, r0).to_path(1e-3 * g.r.max(1e-6)));
                    }
                    bp
                };
                let band = self.shapes(&(g.transform * band), FillRule::Evenodd, &item.source)?;
                let part = scene::intersection(&shapes, &band);
                scene.paint(part, colour::rgb(can), alpha, &item.source, layer, None);
            }
            self.warnings.push(Warning::new(
                element(&item.source),
                "gradient painted in bands of the palette's cans",
            ));
            return Ok(());
        }
        scene.paint(shapes, self.colour(c), alpha, &item.source, layer, None);
        Ok(())
    }

    fn stroke(&mut self, item: &Item, scene: &mut Scene) -> Result<()> {
        let Some(s) = &item.stroke else {
            return Ok(());
        };
        let width = s.width * self.scale;
        let layer = self.next_layer();
        if self.outline_all || width > self.thin_cap * (1.0 + THIN_TOLERANCE) {
            // Wider than the thin cap paints: the stroke's outline, with its caps, joins and
            // dashes, becomes a region.
            let res = ((s.transform.determinant().abs().sqrt() * self.scale / self.tolerance) as f32)
                .clamp(1e-3, 1e6);
            let dashed = match &s.style.dash {
                Some(d) => s.user.dash(d, res),
                None => Some(s.user.clone()),
            };
            let Some(outline) = dashed.and_then(|p| p.stroke(&s.style, res)) else {
                return Ok(());
            };
            let geom = s.transform * to_bez(&outline);
            let shapes = self.shapes(&geom, FillRule::Nonzero, &item.source)?;
            scene.paint(shapes, self.colour(s.color), s.alpha, &item.source, layer, None);
            return Ok(());
        }
        if width < self.thin_cap * (1.0 - THIN_TOLERANCE) {
            self.warnings.push(Warning::new(
                element(&item.source),
                format!(
                    "stroke narrower than the thin cap: painted {:.3} m wide (--thin-cap)",
                    self.thin_cap
                ),
            ));
        }
        let wall = self.polylines(&s.centreline, &item.source)?;
        for (mut pts, closed) in wall {
            crate::geom::dedup(&mut pts, 1e-6);
            // Shorter than the 0.1 mm coordinates are written with: a dot, not a line.
            if pts.len() < 2 || crate::geom::polyline_length(&pts) < doc::ROUND_TO {
                self.warnings.push(Warning::new(
                    element(&item.source),
                    "a zero-length stroke (a dot) was skipped",
                ));
                continue;
            }
            let closed = closed && pts.len() >= 3;
            if closed {
                let n = pts.len();
                pts[n - 1] = pts[0];
            }
            scene.stroke(
                scene::Line {
                    points: pts,
                    closed,
                    color: self.colour(s.color),
                    width: self.thin_cap,
                    source: item.source.clone(),
                    layer,
                },
                s.alpha,
            );
        }
        Ok(())
    }

    fn clip_shapes(&mut self, c: &ClipSpec) -> Result<Shapes> {
        let mut acc: Shapes = Vec::new();
        for part in &c.parts {
            let mut s: Shapes = Vec::new();
            for (g, rule) in &part.geometry {
                s = scene::union(&s, &self.shapes(g, *rule, "")?);
            }
            if let Some(pc) = &part.clip {
                s = scene::intersection(&s, &self.clip_shapes(pc)?);
            }
            acc = scene::union(&acc, &s);
        }
        if let Some(inner) = &c.inner {
            acc = scene::intersection(&acc, &self.clip_shapes(inner)?);
        }
        Ok(acc)
    }

    /// Where a mask lets its content show: its content flattened over black, kept where its
    /// luminance (or, for `mask-type: alpha`, its opacity) is at least one half; within the
    /// mask's rectangle and its own mask.
    fn mask_shapes(&mut self, m: &MaskSpec) -> Result<Shapes> {
        let saved = (self.outline_all, self.white);
        self.outline_all = true;
        self.white = m.alpha;
        let mut sub = Scene::new([0.0; 3]);
        let done = self.run(&m.ops, &mut sub);
        (self.outline_all, self.white) = saved;
        done?;
        let mut s = sub.area_where(|p| colour::luminance(p.color) >= 0.5);
        s = scene::intersection(&s, &self.shapes(&m.rect, FillRule::Nonzero, "")?);
        if let Some(inner) = &m.inner {
            s = scene::intersection(&s, &self.mask_shapes(inner)?);
        }
        Ok(s)
    }
}

/// What a conversion found besides the document.
#[derive(Debug, Clone, Default)]
pub struct Conversion {
    /// The path document.
    pub doc: Document,
    /// Warnings, grouped: one per kind, naming the first elements.
    pub warnings: Vec<Warning>,
    /// How each colour of the art is painted (to a can of the palette, or merged), most used
    /// first.
    pub colours: Vec<Mapping>,
    /// Area in the wall's colour left unpainted, m².
    pub background_area: f64,
}

/// Merges warnings of one kind (the same text) into one that names the first three places and
/// counts every occurrence (an element without an id warned 500 times is 500, not one place).
/// Linear in the number of warnings.
pub fn group_warnings(ws: Vec<Warning>) -> Vec<Warning> {
    struct Kind {
        what: String,
        ats: Vec<String>,
        count: usize,
    }
    let mut index: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut kinds: Vec<Kind> = Vec::new();
    for w in ws {
        let k = match index.get(&w.what) {
            Some(&k) => k,
            None => {
                index.insert(w.what.clone(), kinds.len());
                kinds.push(Kind {
                    what: w.what,
                    ats: Vec::new(),
                    count: 0,
                });
                kinds.len() - 1
            }
        };
        let kind = &mut kinds[k];
        kind.count += 1;
        if kind.ats.len() < 3 && !kind.ats.contains(&w.at) {
            kind.ats.push(w.at);
        }
    }
    kinds
        .into_iter()
        .map(|k| {
            let mut at = k.ats.join(", ");
            let more = k.count - k.ats.len();
            if more > 0 {
                at.push_str(&format!(" and {more} more ({} in all)", k.count));
            }
            Warning::new(at, k.what)
        })
        .collect()
}

/// Colours the palette warning names, the farthest from their cans first.
const FAR_COLOURS_NAMED: usize = 3;
/// Elements it names per colour.
const ELEMENTS_NAMED: usize = 3;

/// The SVG elements (ids, "" for one without) whose visible pieces or lines have colour `c`, each
/// once, in paint order.
fn colour_sources(
    pieces: &[(&scene::Piece, Color, f64)],
    lines: &[(&scene::Line, Color, f64)],
    c: Color,
) -> Vec<String> {
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    let all = pieces
        .iter()
        .filter(|(_, x, _)| *x == c)
        .map(|(p, _, _)| (p.layer, &p.source))
        .chain(
            lines
                .iter()
                .filter(|(_, x, _)| *x == c)
                .map(|(l, _, _)| (l.layer, &l.source)),
        );
    let mut all: Vec<(u32, &String)> = all.collect();
    all.sort_by_key(|(layer, _)| *layer);
    for (_, s) in all {
        if seen.insert(s.as_str()) {
            out.push(s.clone());
        }
    }
    out
}

/// Distance from a box to the inside of the wall `[0, w] x [0, h]`, metres (0 when inside).
fn outside(b: [f64; 4], w: f64, h: f64) -> f64 {
    [-b[0], b[2] - w, -b[1], b[3] - h].into_iter().fold(0.0, f64::max)
}

/// Turns the flattened scene into regions and paths: the wall's colour left out, colours mapped
/// to cans, the wall's bounds checked.
fn emit(scene: &Scene, opts: &Options, warnings: &mut Vec<Warning>) -> Result<(Document, Vec<Mapping>, f64)> {
    let mut doc = Document {
        wall: opts.wall.clone(),
        ..Document::default()
    };
    let background = opts.wall.as_ref().and_then(|w| w.background);
    let is_wall =
        |c: Color| background.is_some_and(|bg| c == bg || colour::delta_e(c, bg) < opts.merge_delta_e);
    let mut saved_area = 0.0;
    let mut saved_shapes: Vec<String> = Vec::new();
    let mut saved_seen: std::collections::HashSet<String> = std::collections::HashSet::new();
    let mut pieces: Vec<(&scene::Piece, Color, f64)> = Vec::new();
    for p in scene.pieces() {
        let c = colour::to_color(p.color);
        let a = scene::area(&p.shapes);
        if !opts.paint_background && is_wall(c) {
            saved_area += a;
            if saved_seen.insert(p.source.clone()) {
                saved_shapes.push(p.source.clone());
            }
            continue;
        }
        pieces.push((p, c, a));
    }
    let mut lines: Vec<(&scene::Line, Color, f64)> = Vec::new();
    for l in scene.lines() {
        let c = colour::to_color(l.color);
        let a = crate::geom::polyline_length(&l.points) * l.width;
        if !opts.paint_background && is_wall(c) {
            saved_area += a;
            if saved_seen.insert(l.source.clone()) {
                saved_shapes.push(l.source.clone());
            }
            continue;
        }
        lines.push((l, c, a));
    }
    if !saved_shapes.is_empty() {
        let grams = saved_area * FILL_G_PER_M2;
        for s in &saved_shapes {
            warnings.push(Warning::new(
                element(s),
                format!(
                    "in the wall's colour with nothing beneath: not painted, {saved_area:.2} m² in all, about {:.1} kg of paint ({:.0} cans at {FILL_G_PER_M2:.0} g/m²); --paint-background paints it",
                    grams / 1000.0,
                    (grams / CAN_G).ceil()
                ),
            ));
        }
    }

    // Colours, weighted by painted area.
    let mut weights: Vec<(Color, f64)> = Vec::new();
    for (c, a) in pieces
        .iter()
        .map(|(_, c, a)| (*c, *a))
        .chain(lines.iter().map(|(_, c, a)| (*c, *a)))
    {
        match weights.iter_mut().find(|(x, _)| *x == c) {
            Some((_, w)) => *w += a,
            None => weights.push((c, a)),
        }
    }
    let mappings = match &opts.palette {
        Some(p) => colour::map_to_palette(&weights, p),
        None => colour::merge(&weights, opts.merge_delta_e),
    };
    if opts.palette.is_some() {
        let mut far: Vec<&Mapping> = mappings.iter().filter(|m| m.delta_e > opts.max_delta_e).collect();
        if !far.is_empty() {
            far.sort_by(|a, b| b.delta_e.total_cmp(&a.delta_e));
            let listed: Vec<String> = far
                .iter()
                .take(FAR_COLOURS_NAMED)
                .map(|m| {
                    let sources = colour_sources(&pieces, &lines, m.from);
                    let mut named = sources
                        .iter()
                        .take(ELEMENTS_NAMED)
                        .map(|s| element(s))
                        .collect::<Vec<String>>()
                        .join(", ");
                    if sources.len() > ELEMENTS_NAMED {
                        named.push_str(&format!(
                            " and {} more ({} elements)",
                            sources.len() - ELEMENTS_NAMED,
                            sources.len()
                        ));
                    }
                    format!("{} -> '{}' (ΔE {:.1}) in {named}", m.from, m.can, m.delta_e)
                })
                .collect();
            let rest = far.len().saturating_sub(FAR_COLOURS_NAMED);
            warnings.push(Warning::new(
                "",
                format!(
                    "{} colour(s) with no can of the palette within ΔE {:.1} (--max-delta-e), painted with the nearest: {}{}",
                    far.len(),
                    opts.max_delta_e,
                    listed.join("; "),
                    if rest > 0 {
                        format!("; and {rest} more colour(s)")
                    } else {
                        String::new()
                    }
                ),
            ));
        }
    }
    let to = |c: Color| mappings.iter().find(|m| m.from == c).map_or(c, |m| m.to);

    // The wall's bounds.
    let mut out_of_wall: Vec<(String, f64)> = Vec::new();
    let mut check = |source: &str, b: Option<[f64; 4]>| {
        let (Some(w), Some(b)) = (opts.wall.as_ref(), b) else {
            return;
        };
        let (Some(ww), Some(wh)) = (w.width, w.height) else {
            return;
        };
        let d = outside(b, ww, wh);
        if d > 1e-3 {
            match out_of_wall.iter_mut().find(|(s, _)| s == source) {
                Some((_, e)) => *e = e.max(d),
                None => out_of_wall.push((source.to_string(), d)),
            }
        }
    };
    for (p, c, _) in &pieces {
        let rings: Vec<Vec<Point>> = p
            .shapes
            .iter()
            .flatten()
            .filter(|r| r.len() >= 3 && scene::contour_area(r).abs() > 1e-12)
            .cloned()
            .collect();
        if rings.is_empty() {
            continue;
        }
        check(&p.source, scene::shapes_bbox(&p.shapes));
        let mut region = Region::new(
            format!("r{}", doc.regions.len()),
            to(*c),
            FillRule::Evenodd,
            rings,
        );
        region.source = (!p.source.is_empty()).then(|| p.source.clone());
        region.layer = Some(p.layer);
        doc.regions.push(region);
    }
    for (l, c, _) in &lines {
        let b = doc::bounds_of(l.points.iter()).map(|b| {
            let r = l.width / 2.0;
            [b[0] - r, b[1] - r, b[2] + r, b[3] + r]
        });
        check(&l.source, b);
        let mut path = Path::new(
            format!("p{}", doc.paths.len()),
            Role::Stroke,
            to(*c),
            Cap::Thin,
            l.width,
            l.points.clone(),
        );
        path.closed = l.closed;
        path.source = (!l.source.is_empty()).then(|| l.source.clone());
        path.layer = Some(l.layer);
        doc.paths.push(path);
    }
    if !out_of_wall.is_empty() {
        out_of_wall.sort_by(|a, b| b.1.total_cmp(&a.1));
        if opts.strict {
            let list: Vec<String> = out_of_wall
                .iter()
                .take(5)
                .map(|(s, d)| format!("{} {d:.3} m", element(s)))
                .collect();
            return Err(Error::invalid(
                "",
                format!(
                    "{} element(s) reach outside the {} x {} m wall (--strict): {}{}",
                    out_of_wall.len(),
                    opts.wall.as_ref().and_then(|w| w.width).unwrap_or(0.0),
                    opts.wall.as_ref().and_then(|w| w.height).unwrap_or(0.0),
                    list.join(", "),
                    if out_of_wall.len() > 5 { ", ..." } else { "" }
                ),
            ));
        }
        for (s, d) in &out_of_wall {
            warnings.push(Warning::new(
                format!("{} ({d:.3} m out)", element(s)),
                "reaches outside the wall (--wall): it is planned as it is; --strict makes this an error",
            ));
        }
    }
    let mut table = mappings;
    table.sort_by(|a, b| b.weight.total_cmp(&a.weight).then(a.from.cmp(&b.from)));
    Ok((doc, table, saved_area))
}

/// Flattens a path into polylines, each with whether its subpath was closed. A closed
/// subpath's polyline ends with its first point.
fn flatten(path: &BezPath, tolerance: f64) -> Vec<(Vec<Point>, bool)> {
    let mut out: Vec<(Vec<Point>, bool)> = Vec::new();
    let mut cur: Vec<Point> = Vec::new();
    kurbo::flatten(path.iter(), tolerance, |el| match el {
        PathEl::MoveTo(p) => {
            if cur.len() > 1 {
                out.push((std::mem::take(&mut cur), false));
            }
            cur.clear();
            cur.push([p.x, p.y]);
        }
        PathEl::LineTo(p) => cur.push([p.x, p.y]),
        PathEl::ClosePath => {
            if let Some(&first) = cur.first() {
                if cur.last() != Some(&first) {
                    cur.push(first);
                }
                let start = first;
                out.push((std::mem::take(&mut cur), true));
                // A segment after a close starts again at the subpath's start.
                cur.push(start);
            }
        }
        PathEl::QuadTo(..) | PathEl::CurveTo(..) => unreachable!("kurbo::flatten emits lines only"),
    });
    if cur.len() > 1 {
        out.push((cur, false));
    }
    out
}

/// Signed area of a ring (shoelace), positive counter-clockwise.
pub fn ring_area(ring: &[Point]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|i| {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn conv(svg: &str, sizing: Sizing) -> (Document, Vec<Warning>) {
        let opts = Options {
            sizing,
            system_fonts: false,
            ..Options::default()
        };
        convert(svg.as_bytes(), &opts).unwrap()
    }

    /// As `conv`, with a 1 m thin cap (so that 1-unit strokes at 1 m a unit stay lines).
    fn conv_thin(svg: &str, sizing: Sizing) -> (Document, Vec<Warning>) {
        let opts = Options {
            sizing,
            thin_cap: 1.0,
            system_fonts: false,
            ..Options::default()
        };
        convert(svg.as_bytes(), &opts).unwrap()
    }

    fn with(svg: &str, opts: Options) -> Conversion {
        convert_full(
            svg.as_bytes(),
            &Options {
                system_fonts: false,
                ..opts
            },
        )
        .unwrap()
    }

    fn region_area(r: &Region) -> f64 {
        let rings: Vec<Vec<Point>> = r.rings.clone();
        scene::area(&scene::from_rings(&rings, r.fill_rule == FillRule::Evenodd))
    }

    fn err(svg: &str) -> String {
        convert(svg.as_bytes(), &Options::default())
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_rect_fill_becomes_a_region_scaled_and_flipped() {
        let (d, _) = conv(
            r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 50"><rect x="10" y="10" width="20" height="10" fill="#ff0000"/></svg>"##,
            Sizing::Width(10.0),
        );
        assert_eq!(d.paths.len(), 0);
        assert_eq!(d.regions.len(), 1);
        let r = &d.regions[0];
        assert_eq!(r.color, Color([255, 0, 0]));
        let b = crate::doc::bounds_of(r.rings[0].iter()).unwrap();
        // canvas 100 x 50 -> 10 m x 5 m; rect from x 1..3 m, y (top 1 m down) 3..4 m
        for (got, want) in b.iter().zip([1.0, 3.0, 3.0, 4.0]) {
            assert!((got - want).abs() < 1e-9, "{b:?}");
        }
    }

    #[test]
    fn a_stroked_circle_is_one_closed_path_within_tolerance() {
        let (d, w) = conv(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><circle id="c" cx="50" cy="50" r="40" fill="none" stroke="black" stroke-width="2"/></svg>"#,
            Sizing::Scale(0.01),
        );
        assert_eq!(d.paths.len(), 1);
        let p = &d.paths[0];
        assert!(p.closed);
        // 2 cm is narrower than the 4 cm thin cap: painted at the cap's width, with a warning.
        assert!((p.width - DEFAULT_THIN_CAP).abs() < 1e-9);
        assert!(
            w.iter()
                .any(|w| w.at == "element 'c'" && w.what.contains("narrower than the thin cap")),
            "{w:?}"
        );
        assert_eq!(p.points[0], p.end());
        for q in &p.points {
            let r = (q[0] - 0.5).hypot(q[1] - 0.5);
            assert!((r - 0.4).abs() <= 0.002 + 1e-6, "radius {r}");
        }
        // Flattened close to tolerance: the perimeter is within the chord error.
        assert!((p.length() - 2.0 * std::f64::consts::PI * 0.4).abs() < 0.01);
    }

    #[test]
    fn transforms_compose_and_scale_stroke_width() {
        let (d, w) = conv(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100"><g transform="translate(10 0) scale(2)"><line x1="0" y1="10" x2="10" y2="10" stroke="blue" stroke-width="2"/></g></svg>"#,
            Sizing::Scale(0.01),
        );
        let p = &d.paths[0];
        for (got, want) in p.points.iter().zip([[0.1, 0.8], [0.3, 0.8]]) {
            assert!(crate::geom::dist(*got, want) < 1e-9, "{:?}", p.points);
        }
        // 2 units x 2 (the group's scale) x 0.01 m = the 4 cm thin cap: no warning.
        assert!((p.width - 0.04).abs() < 1e-9);
        assert!(w.is_empty(), "{w:?}");
    }

    #[test]
    fn hidden_and_transparent_content_is_skipped() {
        let (d, w) = conv(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10">
              <rect width="5" height="5" display="none"/>
              <rect width="5" height="5" visibility="hidden"/>
              <rect width="5" height="5" opacity="0"/>
              <rect width="5" height="5" fill-opacity="0"/>
              <g opacity="0"><rect width="5" height="5"/></g>
            </svg>"#,
            Sizing::Scale(1.0),
        );
        assert!(d.paths.is_empty() && d.regions.is_empty());
        assert!(w.iter().any(|w| w.what.contains("draws nothing")));
    }

    #[test]
    fn gradients_average_their_stops() {
        let (d, w) = conv(
            r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10">
              <linearGradient id="g"><stop offset="0" stop-color="#000000"/><stop offset="1" stop-color="#ffffff"/></linearGradient>
              <rect id="box" width="5" height="5" fill="url(#g)"/></svg>"##,
            Sizing::Scale(1.0),
        );
        assert_eq!(d.regions[0].color, Color([128, 128, 128]));
        assert!(
            w.iter()
                .any(|w| w.at == "element 'box'" && w.what.contains("average colour"))
        );
    }

    #[test]
    fn grouped_warnings_name_elements_without_ids() {
        let lines: String = (0..300)
            .map(|i| {
                format!(
                    r#"<line x1="0" y1="{i}" x2="100" y2="{i}" stroke="black" stroke-dasharray="0.001 0.001"/>"#
                )
            })
            .collect();
        let (_, w) = conv_thin(
            &format!(r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 300">{lines}</svg>"#),
            Sizing::Scale(1.0),
        );
        let dashes: Vec<&Warning> = w.iter().filter(|w| w.what.contains("stroke-dasharray")).collect();
        assert_eq!(dashes.len(), 1, "{w:?}");
        assert_eq!(dashes[0].at, "an element without an id and 299 more (300 in all)");
        let rects: String = (0..5)
            .map(|i| format!(r#"<rect x="{}" width="1" height="1" fill="url(#g)"/>"#, 2 * i))
            .collect();
        let (_, w) = conv(
            &format!(
                r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10">
                  <linearGradient id="g"><stop offset="0" stop-color="#000000"/><stop offset="1" stop-color="#ffffff"/></linearGradient>
                  {rects}</svg>"##
            ),
            Sizing::Scale(1.0),
        );
        let gradients: Vec<&Warning> = w.iter().filter(|w| w.what.contains("linear gradient")).collect();
        assert_eq!(gradients.len(), 1, "{w:?}");
        assert_eq!(gradients[0].at, "an element without an id and 4 more (5 in all)");
    }

    #[test]
    fn fill_and_stroke_give_both_with_the_source_id() {
        let (d, _) = conv_thin(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"><rect id="r" width="5" height="5" fill="red" stroke="black"/></svg>"#,
            Sizing::Scale(1.0),
        );
        assert_eq!((d.regions.len(), d.paths.len()), (1, 1));
        assert_eq!(d.paths[0].source.as_deref(), Some("r"));
        assert_eq!(d.regions[0].source.as_deref(), Some("r"));
    }

    #[test]
    fn dashes_become_separate_paths() {
        let (d, _) = conv_thin(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 10"><line x1="0" y1="5" x2="100" y2="5" stroke="black" stroke-dasharray="10 10"/></svg>"#,
            Sizing::Scale(1.0),
        );
        assert_eq!(d.paths.len(), 5);
        for p in &d.paths {
            assert!((p.length() - 10.0).abs() < 1e-6);
        }
    }

    #[test]
    fn bad_input_is_named() {
        assert!(err("").starts_with("empty input"));
        assert!(err("<svg").contains("not valid XML"));
        assert!(err("<html xmlns='x'/>").contains("root element is <html>"));
        assert!(
            err(r#"<svg xmlns="http://www.w3.org/2000/svg" width="0" height="0"/>"#)
                .contains("no valid size")
        );
        let huge = r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"><rect width="1e9" height="1" x="1e9"/></svg>"#;
        assert!(err(huge).contains("absurd"), "{}", err(huge));
    }

    #[test]
    fn non_finite_numbers_are_named_with_their_line() {
        let e = err(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 10 10\">\n<path id=\"w\" d=\"M0 0 L NaN 5\" stroke=\"black\"/></svg>",
        );
        assert!(e.starts_with("line 2 column 1: element 'w': attribute d"), "{e}");
        assert!(e.contains("'NaN'"), "{e}");
        let e = err(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"><rect width="1e39" height="1"/></svg>"#,
        );
        assert!(
            e.contains("<rect>: attribute width") && e.contains("'1e39'"),
            "{e}"
        );
        for bad in ["1e400", "-Infinity", "translate(inf 0)", "M0,0L3.4e39-1"] {
            assert!(non_finite_number(bad).is_some(), "{bad}");
        }
        for good in [
            "M10-20.5.5e-3 1E+2z",
            "matrix(1 0 0 1 -5 .5)",
            "100%",
            "none",
            "3.4e38",
        ] {
            assert_eq!(non_finite_number(good), None, "{good}");
        }
    }

    #[test]
    fn clip_paths_and_viewports_clip_by_polygon_intersection() {
        let head = r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">"#;
        // Content overflowing a nested svg's viewport is cut at it: the 30 x 10 rect at scale 2
        // keeps 10 x 10, 400 square units (unclipped it would be 1200).
        let (d, _) = conv(
            &format!(
                r#"{head}<svg width="20" height="20" viewBox="0 0 10 10"><rect width="30" height="10"/></svg></svg>"#
            ),
            Sizing::Scale(1.0),
        );
        assert_eq!(d.regions.len(), 1);
        assert!(
            (region_area(&d.regions[0]) - 400.0).abs() < 1e-6,
            "{}",
            region_area(&d.regions[0])
        );
        // A round clip: the square keeps only its part inside the circle.
        let (d, _) = conv(
            &format!(
                r#"{head}<clipPath id="c"><circle cx="50" cy="50" r="10"/></clipPath><g clip-path="url(#c)"><rect x="50" y="0" width="50" height="100"/></g></svg>"#
            ),
            Sizing::Scale(1.0),
        );
        let half_disc = std::f64::consts::PI * 100.0 / 2.0;
        assert!(
            (region_area(&d.regions[0]) - half_disc).abs() < 0.5,
            "{}",
            region_area(&d.regions[0])
        );
        // A clip around content it does not cut changes nothing.
        let (d, w) = conv(
            &format!(
                r#"{head}<clipPath id="c"><rect width="50" height="50"/></clipPath><g clip-path="url(#c)"><rect x="10" y="10" width="5" height="5"/></g></svg>"#
            ),
            Sizing::Scale(1.0),
        );
        assert!((region_area(&d.regions[0]) - 25.0).abs() < 1e-6);
        assert!(w.is_empty(), "{w:?}");
    }

    #[test]
    fn masks_keep_what_their_luminance_lets_through() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <mask id="m"><rect width="100" height="100" fill="white"/><rect x="0" y="0" width="50" height="100" fill="#202020"/></mask>
            <rect id="a" width="100" height="100" fill="#2040a0" mask="url(#m)"/></svg>"##;
        let (d, _) = conv(svg, Sizing::Scale(1.0));
        assert_eq!(d.regions.len(), 1);
        let r = &d.regions[0];
        assert!((region_area(r) - 5000.0).abs() < 1e-6, "{}", region_area(r));
        let b = crate::doc::bounds_of(r.rings.iter().flatten()).unwrap();
        assert!((b[0] - 50.0).abs() < 1e-6, "the dark half is masked out: {b:?}");
    }

    #[test]
    fn only_the_visible_parts_are_painted_in_paint_order() {
        // The issue's example: a blue rectangle, a red circle over it, a small blue square on
        // the red.
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <rect id="blue" x="0" y="0" width="100" height="100" fill="#2040a0"/>
            <circle id="red" cx="50" cy="50" r="30" fill="#d03020"/>
            <rect id="small" x="45" y="45" width="10" height="10" fill="#2040a0"/></svg>"##;
        let (d, _) = conv(svg, Sizing::Scale(1.0));
        let by = |s: &str| d.regions.iter().find(|r| r.source.as_deref() == Some(s)).unwrap();
        let disc = scene::area(&scene::from_rings(&[by("red").rings[0].clone()], false));
        assert!(
            (region_area(by("blue")) - (10_000.0 - disc)).abs() < 1e-3,
            "blue loses the circle"
        );
        assert!(
            (region_area(by("red")) - (disc - 100.0)).abs() < 1e-3,
            "red loses the square"
        );
        assert!((region_area(by("small")) - 100.0).abs() < 1e-6);
        let layers: Vec<u64> = d.regions.iter().map(|r| u64::from(r.layer.unwrap())).collect();
        assert_eq!(layers, vec![0, 1, 2]);
        // A stroke loses what a later fill covers, and keeps its direction.
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <path id="line" d="M 0 50 L 100 50" stroke="#000000" stroke-width="0.04"/>
            <rect id="box" x="40" y="40" width="20" height="20" fill="#d03020"/></svg>"##;
        let (d, _) = conv(svg, Sizing::Scale(0.01));
        let pts: Vec<Vec<Point>> = d.paths.iter().map(|p| p.points.clone()).collect();
        assert_eq!(pts.len(), 2, "{pts:?}");
        assert!(
            (pts[0][1][0] - 0.4).abs() < 1e-9 && (pts[1][0][0] - 0.6).abs() < 1e-9,
            "{pts:?}"
        );
    }

    #[test]
    fn wide_strokes_become_their_outline_with_the_svgs_caps() {
        // 20 units at 1 cm = 0.2 m, wider than the thin cap: a region 1 m x 0.2 m plus square
        // caps of 0.1 m at both ends.
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 200 100">
            <path id="w" d="M 50 50 L 150 50" stroke="#000000" stroke-width="20" stroke-linecap="square"/></svg>"##;
        let (d, w) = conv(svg, Sizing::Scale(0.01));
        assert!(d.paths.is_empty() && w.is_empty(), "{w:?}");
        assert_eq!(d.regions.len(), 1);
        assert!((region_area(&d.regions[0]) - 1.2 * 0.2).abs() < 1e-6);
        let b = crate::doc::bounds_of(d.regions[0].rings.iter().flatten()).unwrap();
        for (g, e) in b.iter().zip([0.4, 0.4, 1.6, 0.6]) {
            assert!((g - e).abs() < 1e-6, "{b:?}");
        }
        // Round caps: the caps are half discs.
        let round = svg.replace("square", "round");
        let (d, _) = conv(&round, Sizing::Scale(0.01));
        let want = 0.2 + std::f64::consts::PI * 0.01;
        assert!(
            (region_area(&d.regions[0]) - want).abs() < 1e-3,
            "{}",
            region_area(&d.regions[0])
        );
    }

    #[test]
    fn the_walls_colour_is_left_out_unless_asked() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <rect id="bg" width="100" height="100" fill="#f2efe9"/>
            <rect id="art" x="10" y="10" width="10" height="10" fill="#d03020"/></svg>"##;
        let wall = Wall {
            background: Color::parse("#f2efe9"),
            ..Wall::default()
        };
        let c = with(
            svg,
            Options {
                sizing: Sizing::Scale(0.1),
                wall: Some(wall.clone()),
                ..Options::default()
            },
        );
        assert_eq!(c.doc.regions.len(), 1);
        assert_eq!(c.doc.regions[0].source.as_deref(), Some("art"));
        assert!((c.background_area - 99.0).abs() < 1e-6, "{}", c.background_area);
        let w = c
            .warnings
            .iter()
            .find(|w| w.at == "element 'bg'")
            .expect("the saving is reported");
        assert!(
            w.what.contains("99.00 m²") && w.what.contains("--paint-background"),
            "{w:?}"
        );
        let c = with(
            svg,
            Options {
                sizing: Sizing::Scale(0.1),
                wall: Some(wall),
                paint_background: true,
                ..Options::default()
            },
        );
        assert_eq!(c.doc.regions.len(), 2);
    }

    #[test]
    fn near_duplicate_colours_merge_and_palettes_map_to_cans() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <rect id="a" width="50" height="50" fill="#000000"/>
            <rect id="b" x="50" width="10" height="10" fill="#111111"/>
            <rect id="c" y="60" width="10" height="10" fill="#d03020"/></svg>"##;
        let c = with(
            svg,
            Options {
                sizing: Sizing::Scale(1.0),
                ..Options::default()
            },
        );
        let colours: Vec<String> = c.doc.regions.iter().map(|r| r.color.to_string()).collect();
        assert_eq!(colours, ["#000000", "#000000", "#d03020"]);
        let m = c.colours.iter().find(|m| m.from == Color([0x11; 3])).unwrap();
        assert!(m.delta_e > 2.0 && m.delta_e < DEFAULT_MERGE_DELTA_E, "{m:?}");
        // --merge-delta-e 0 keeps both.
        let c = with(
            svg,
            Options {
                sizing: Sizing::Scale(1.0),
                merge_delta_e: 0.0,
                ..Options::default()
            },
        );
        assert_eq!(c.doc.regions[1].color, Color([0x11; 3]));
        // A palette: every colour to its nearest can; far ones are warned about.
        let palette = Palette::parse(
            "#101010 Shock Black
#c8281e Shock Red
",
        )
        .unwrap();
        let c = with(
            svg,
            Options {
                sizing: Sizing::Scale(1.0),
                palette: Some(palette),
                max_delta_e: 2.0,
                ..Options::default()
            },
        );
        let colours: Vec<String> = c.doc.regions.iter().map(|r| r.color.to_string()).collect();
        assert_eq!(colours, ["#101010", "#101010", "#c8281e"]);
        assert!(c.colours.iter().all(|m| !m.can.is_empty()));
        // One grouped line names each far colour's can, ΔE and elements, the farthest first.
        assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
        assert_eq!(
            c.warnings[0].what,
            "2 colour(s) with no can of the palette within ΔE 2.0 (--max-delta-e), painted with the \
             nearest: #000000 -> 'Shock Black' (ΔE 2.7) in element 'a'; #d03020 -> 'Shock Red' \
             (ΔE 2.4) in element 'c'"
        );
    }

    #[test]
    fn the_palette_warning_names_the_elements_of_each_far_colour_grouped() {
        // Green in five elements (one without an id), four more colours far from every can, and
        // a near-black that has one: one line, the count, the three farthest colours with their
        // first three elements and how many there are, then how many colours are left.
        let mut svg = String::from(r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">"##);
        for k in 0..5 {
            let id = if k == 3 {
                String::new()
            } else {
                format!(" id=\"g{k}\"")
            };
            svg.push_str(&format!(
                r##"<rect{id} x="{}" width="5" height="5" fill="#00ff00"/>"##,
                k * 10
            ));
        }
        for (k, c) in ["#ff00ff", "#ffff00", "#00ffff", "#ff8000", "#010101"]
            .iter()
            .enumerate()
        {
            svg.push_str(&format!(
                r##"<rect id="o{k}" x="{}" y="20" width="5" height="5" fill="{c}"/>"##,
                k * 10
            ));
        }
        svg.push_str("</svg>");
        let palette = Palette::parse(
            "#000000 black\n#ffffff white\n#f000f0 magenta\n#f08000 orange\n#f0f000 yellow\n#00f0f0 cyan\n",
        )
        .unwrap();
        let c = with(
            &svg,
            Options {
                sizing: Sizing::Scale(0.01),
                palette: Some(palette),
                max_delta_e: 1.0,
                ..Options::default()
            },
        );
        let far: Vec<&Warning> = c
            .warnings
            .iter()
            .filter(|w| w.what.contains("no can of the palette"))
            .collect();
        assert_eq!(far.len(), 1, "{:?}", c.warnings);
        let what = &far[0].what;
        assert!(
            what.starts_with("5 colour(s) with no can of the palette within ΔE 1.0"),
            "{what}"
        );
        let listed: Vec<&str> = what.split_once("nearest: ").unwrap().1.split("; ").collect();
        assert_eq!(listed.len(), 4, "{what}");
        assert_eq!(
            listed[0],
            "#00ff00 -> 'yellow' (ΔE 22.8) in element 'g0', element 'g1', element 'g2' and 2 more (5 elements)"
        );
        assert_eq!(listed[1], "#ff00ff -> 'magenta' (ΔE 3.2) in element 'o0'");
        assert!(listed[2].ends_with("in element 'o1'"), "{what}");
        assert_eq!(listed[3], "and 2 more colour(s)");
        assert!(
            !what.contains("#010101"),
            "a colour near its can is not named: {what}"
        );
    }

    #[test]
    fn gradients_are_painted_in_bands_of_the_palettes_cans() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 300 100">
            <linearGradient id="g"><stop offset="0" stop-color="#000000"/><stop offset="1" stop-color="#ffffff"/></linearGradient>
            <rect id="fade" width="300" height="100" fill="url(#g)"/></svg>"##;
        let palette = Palette::parse("#000000 black\n#777777 grey\n#ffffff white\n").unwrap();
        let c = with(
            svg,
            Options {
                sizing: Sizing::Scale(0.01),
                palette: Some(palette),
                ..Options::default()
            },
        );
        let d = &c.doc;
        assert_eq!(
            d.regions.len(),
            3,
            "{:?}",
            d.regions.iter().map(|r| r.color).collect::<Vec<_>>()
        );
        let total: f64 = d.regions.iter().map(region_area).sum();
        assert!((total - 3.0).abs() < 1e-6, "the bands tile the rect: {total}");
        // Black on the left, then grey, then white on the right; all in one paint layer.
        let left = |r: &Region| crate::doc::bounds_of(r.rings.iter().flatten()).unwrap()[0];
        let mut by_x: Vec<&Region> = d.regions.iter().collect();
        by_x.sort_by(|a, b| left(a).total_cmp(&left(b)));
        let colours: Vec<String> = by_x.iter().map(|r| r.color.to_string()).collect();
        assert_eq!(colours, ["#000000", "#777777", "#ffffff"]);
        assert!(
            c.warnings.iter().any(|w| w.what.contains("bands")),
            "{:?}",
            c.warnings
        );
        assert!(!c.warnings.iter().any(|w| w.what.contains("average")));
    }

    #[test]
    fn gradient_strokes_are_averaged_with_or_without_a_palette_and_say_so() {
        // A thin gradient stroke (1 cm at 0.01 m/unit) and a gradient fill: with --palette the
        // fill is banded (no warning), the stroke averaged, and its warning does not promise bands.
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 300 200">
            <linearGradient id="g"><stop offset="0" stop-color="#000000"/><stop offset="1" stop-color="#ffffff"/></linearGradient>
            <rect id="fade" width="300" height="100" fill="url(#g)"/>
            <path id="wire" d="M0 120 L300 190" fill="none" stroke="url(#g)" stroke-width="1"/></svg>"##;
        for palette in [
            None,
            Some(Palette::parse("#000000 black\n#777777 grey\n#ffffff white\n").unwrap()),
        ] {
            let banded = palette.is_some();
            let c = with(
                svg,
                Options {
                    sizing: Sizing::Scale(0.01),
                    palette,
                    ..Options::default()
                },
            );
            let wire: Vec<&Warning> = c
                .warnings
                .iter()
                .filter(|w| w.at == "element 'wire'" && w.what.contains("gradient"))
                .collect();
            assert_eq!(wire.len(), 1, "{:?}", c.warnings);
            assert!(
                wire[0]
                    .what
                    .starts_with("linear gradient stroke painted as its average colour #")
                    && wire[0].what.contains("gradient strokes are always averaged"),
                "{}",
                wire[0].what
            );
            assert!(!wire[0].what.contains("in bands"), "{}", wire[0].what);
            let fade: Vec<&Warning> = c.warnings.iter().filter(|w| w.at == "element 'fade'").collect();
            if banded {
                assert!(fade.iter().all(|w| !w.what.contains("average")), "{fade:?}");
            } else {
                assert!(
                    fade.iter()
                        .any(|w| w.what.contains("(with --palette: in bands of its cans)")),
                    "{fade:?}"
                );
            }
        }
    }

    #[test]
    fn translucent_paint_is_the_colour_it_makes_over_what_is_beneath() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <rect id="under" width="50" height="100" fill="#0000ff"/>
            <rect id="glass" width="100" height="100" fill="#ff0000" fill-opacity="0.5"/></svg>"##;
        let c = with(
            svg,
            Options {
                sizing: Sizing::Scale(1.0),
                merge_delta_e: 0.0,
                ..Options::default()
            },
        );
        let mut colours: Vec<(String, f64)> = c
            .doc
            .regions
            .iter()
            .map(|r| (r.color.to_string(), region_area(r)))
            .collect();
        colours.sort_by(|a, b| a.0.cmp(&b.0));
        // Over blue: #800080 (half red, half blue); over the (white, by default) wall: #ff8080.
        assert_eq!(colours.len(), 2, "{colours:?}");
        assert_eq!(colours[0].0, "#800080");
        assert_eq!(colours[1].0, "#ff8080");
        assert!((colours[0].1 - 5000.0).abs() < 1e-6 && (colours[1].1 - 5000.0).abs() < 1e-6);
    }

    #[test]
    fn content_outside_the_wall_is_named_or_refused() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <rect id="in" width="10" height="10"/><rect id="out" x="95" y="0" width="10" height="10"/></svg>"##;
        let wall = Wall {
            width: Some(1.0),
            height: Some(1.0),
            ..Wall::default()
        };
        let opts = Options {
            sizing: Sizing::Width(1.0),
            wall: Some(wall),
            ..Options::default()
        };
        let c = with(svg, opts.clone());
        let w = c
            .warnings
            .iter()
            .find(|w| w.what.contains("outside the wall"))
            .expect("warned");
        assert_eq!(w.at, "element 'out' (0.050 m out)");
        let e = convert(
            svg.as_bytes(),
            &Options {
                strict: true,
                system_fonts: false,
                ..opts
            },
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("element 'out' 0.050 m") && e.contains("--strict"),
            "{e}"
        );
    }

    #[test]
    fn warnings_of_one_kind_are_one_line_with_a_count() {
        let ws: Vec<Warning> = (0..7)
            .map(|i| {
                Warning::new(
                    format!("element 'e{i}'"),
                    "a zero-length stroke (a dot) was skipped",
                )
            })
            .chain([Warning::new("element 'x'", "filter effects ignored")])
            .collect();
        let g = group_warnings(ws);
        assert_eq!(g.len(), 2);
        assert_eq!(
            g[0].at,
            "element 'e0', element 'e1', element 'e2' and 4 more (7 in all)"
        );
        assert_eq!(g[1].at, "element 'x'");
        // The same place warned many times (elements without ids) is counted, not merged away.
        let same: Vec<Warning> = (0..500)
            .map(|_| {
                Warning::new(
                    "an element without an id",
                    "a zero-length stroke (a dot) was skipped",
                )
            })
            .collect();
        let g = group_warnings(same);
        assert_eq!(g.len(), 1);
        assert_eq!(g[0].at, "an element without an id and 499 more (500 in all)");
        // Many kinds, each counted in full.
        let many: Vec<Warning> = (0..20_000)
            .map(|i| Warning::new(format!("element 'e{i}'"), format!("kind {}", i % 1000)))
            .collect();
        let g = group_warnings(many);
        assert_eq!(g.len(), 1000);
        assert_eq!(
            g[999].at,
            "element 'e999', element 'e1999', element 'e2999' and 17 more (20 in all)"
        );
    }

    #[test]
    fn layers_and_ids_select_content() {
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" viewBox="0 0 10 10">
            <g id="layer1" inkscape:groupmode="layer" inkscape:label="sky"><rect id="a" width="5" height="5"/></g>
            <g id="layer2" inkscape:groupmode="layer" inkscape:label="sea"><rect id="b" width="5" height="5"/><rect id="c" width="1" height="1"/></g></svg>"#;
        let run = |layers: Vec<&str>, ids: Vec<&str>| {
            let opts = Options {
                sizing: Sizing::Scale(1.0),
                layers: layers.into_iter().map(String::from).collect(),
                ids: ids.into_iter().map(String::from).collect(),
                system_fonts: false,
                ..Options::default()
            };
            convert(svg.as_bytes(), &opts)
        };
        assert_eq!(run(vec!["sea"], vec![]).unwrap().0.regions.len(), 2);
        assert_eq!(run(vec![], vec!["c"]).unwrap().0.regions.len(), 1);
        let e = run(vec!["land"], vec![]).unwrap_err().to_string();
        assert!(e.contains("the layers are: sky, sea"), "{e}");
        let hidden = svg.replace(
            r#"inkscape:label="sky""#,
            r#"inkscape:label="sky" style="display:none""#,
        );
        let opts = Options {
            sizing: Sizing::Scale(1.0),
            layers: vec!["sky".into()],
            system_fonts: false,
            ..Options::default()
        };
        let e = convert(hidden.as_bytes(), &opts).unwrap_err().to_string();
        assert_eq!(
            e,
            "layer 'sky': the layer (id 'layer1') draws nothing: it is hidden or empty"
        );
    }

    #[test]
    fn fit_content_places_the_drawing_bbox_at_the_origin() {
        let opts = Options {
            sizing: Sizing::Width(2.0),
            fit_content: true,
            origin: [1.0, 1.0],
            system_fonts: false,
            ..Options::default()
        };
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><rect x="50" y="50" width="20" height="10"/></svg>"#;
        let (d, _) = convert(svg.as_bytes(), &opts).unwrap();
        let b = d.bounds().unwrap();
        for (got, want) in b.iter().zip([1.0, 1.0, 3.0, 2.0]) {
            assert!((got - want).abs() < 1e-9, "{b:?}");
        }
    }
}
