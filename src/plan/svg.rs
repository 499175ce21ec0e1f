//! `svg2paths`: an SVG artwork to a path document in wall metres, y up.
//!
//! The SVG is parsed and simplified by usvg, which resolves transforms, groups, `use`/`symbol`,
//! nested `svg`, CSS, `display`, markers and text (converted to glyph outlines with the fonts in
//! the font database). What is left is a tree of paths with a fill and/or a stroke:
//!
//! - a stroke becomes one `stroke` path per subpath, along the centreline, with `width` = the
//!   stroke width on the wall and `cap: thin`; a closed subpath is a `closed` path whose last
//!   point repeats its first; dashes (`stroke-dasharray`) become one path per dash;
//! - a fill becomes one region, its subpaths the rings, with the SVG's fill rule;
//! - a gradient or pattern paint becomes its average colour, with a warning;
//! - hidden content (`visibility`, zero opacity anywhere up the tree) is skipped; raster images
//!   are skipped with a warning; masks, and clip paths that would hide part of their content, are
//!   ignored with a warning (the content is painted unclipped); the rectangular clips usvg makes
//!   for nested `svg`, `symbol` and marker viewports around content they do not cut pass silently;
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
}

impl Default for Options {
    fn default() -> Self {
        Options {
            sizing: Sizing::Scale(0.01),
            fit_content: false,
            origin: [0.0, 0.0],
            tolerance: 0.002,
            layers: Vec::new(),
            ids: Vec::new(),
            wall: None,
            font_dirs: Vec::new(),
            system_fonts: true,
            resources_dir: None,
        }
    }
}

const INKSCAPE_NS: &str = "http://www.inkscape.org/namespaces/inkscape";

/// Converts SVG bytes to a path document.
///
/// Errors (exit 2) on input that is not XML, not SVG, or whose coordinates are not finite or
/// absurd on a wall. A valid SVG that draws nothing gives an empty document and a warning.
pub fn convert(svg: &[u8], opts: &Options) -> Result<(Document, Vec<Warning>)> {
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
    let mut items = Vec::new();
    let mut c = Collector {
        items: &mut items,
        warnings: &mut warnings,
        text_drawn: false,
    };
    if selected.is_empty() {
        c.group(tree.root(), 1.0);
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
        c.selected(tree.root(), 1.0, &selected);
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
        content_box(&items).unwrap_or(canvas)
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

    let mut doc = Document {
        wall: opts.wall.clone(),
        ..Document::default()
    };
    for item in &items {
        emit(&mut doc, item, to_wall, scale, opts.tolerance, &mut warnings)?;
    }
    if doc.paths.is_empty() && doc.regions.is_empty() {
        warnings.push(Warning::new(
            "",
            "the SVG is valid but draws nothing: the document is empty",
        ));
    }
    doc::validate(&doc)?;
    Ok((doc, warnings))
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
    if !(o.origin[0].is_finite() && o.origin[1].is_finite()) {
        return Err(Error::Usage("--origin must be finite".into()));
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

/// One painted SVG shape in canvas units (y down).
struct Item {
    source: String,
    geometry: BezPath,
    fill: Option<(Color, FillRule)>,
    stroke: Option<(Color, f64)>,
}

struct Collector<'a> {
    items: &'a mut Vec<Item>,
    warnings: &'a mut Vec<Warning>,
    /// Whether any text produced glyph outlines.
    text_drawn: bool,
}

impl Collector<'_> {
    fn group(&mut self, g: &usvg::Group, opacity: f64) {
        let opacity = opacity * f64::from(g.opacity().get());
        if opacity <= 1e-3 {
            return;
        }
        if g.mask().is_some() || !clips_nothing(g) {
            self.warnings.push(Warning::new(
                label(g.id()),
                "clip path or mask ignored: its content is painted unclipped",
            ));
        }
        if !g.filters().is_empty() {
            self.warnings
                .push(Warning::new(label(g.id()), "filter effects ignored"));
        }
        for n in g.children() {
            self.node(n, opacity);
        }
    }

    /// Walks `g` in paint order and collects the nodes whose id is in `ids`, with everything
    /// inside them, under the opacity of their ancestors.
    fn selected(&mut self, g: &usvg::Group, opacity: f64, ids: &[String]) {
        let opacity = opacity * f64::from(g.opacity().get());
        if opacity <= 1e-3 {
            return;
        }
        for n in g.children() {
            if !n.id().is_empty() && ids.iter().any(|id| id == n.id()) {
                self.node(n, opacity);
            } else if let usvg::Node::Group(inner) = n {
                self.selected(inner, opacity, ids);
            }
        }
    }

    fn node(&mut self, n: &usvg::Node, opacity: f64) {
        match n {
            usvg::Node::Group(g) => self.group(g, opacity),
            usvg::Node::Path(p) => self.path(p, opacity, p.id()),
            usvg::Node::Image(i) => self.warnings.push(Warning::new(
                label(i.id()),
                "raster image skipped: a drone paints vectors",
            )),
            usvg::Node::Text(t) => {
                let before = self.items.len();
                self.text_group(t.flattened(), opacity, t.id());
                if self.items.len() == before {
                    self.warnings.push(Warning::new(
                        label(t.id()),
                        "text drew nothing: no font found for it (add one with --font-dir)",
                    ));
                } else {
                    self.text_drawn = true;
                }
            }
        }
    }

    fn text_group(&mut self, g: &usvg::Group, opacity: f64, text_id: &str) {
        let opacity = opacity * f64::from(g.opacity().get());
        for n in g.children() {
            match n {
                usvg::Node::Group(inner) => self.text_group(inner, opacity, text_id),
                usvg::Node::Path(p) => self.path(p, opacity, text_id),
                other => self.node(other, opacity),
            }
        }
    }

    fn path(&mut self, p: &usvg::Path, opacity: f64, source: &str) {
        if !p.is_visible() {
            return;
        }
        let t = p.abs_transform();
        let affine = Affine::new([t.sx, t.ky, t.kx, t.sy, t.tx, t.ty].map(f64::from));
        let user = to_bez(p.data());
        let fill = p.fill().and_then(|f| {
            let o = opacity * f64::from(f.opacity().get());
            (o > 1e-3).then(|| (self.colour(f.paint(), source), fill_rule(f.rule())))
        });
        let mut stroke = None;
        let mut dashed = None;
        if let Some(s) = p.stroke() {
            let o = opacity * f64::from(s.opacity().get());
            if o > 1e-3 {
                let width = f64::from(s.width().get()) * affine.determinant().abs().sqrt();
                stroke = Some((self.colour(s.paint(), source), width));
                if let Some(d) = s.dasharray() {
                    let dashes: Vec<f64> = d.iter().map(|v| f64::from(*v)).collect();
                    if dashes.iter().sum::<f64>() > 0.0 {
                        let els = kurbo::dash(user.iter(), f64::from(s.dashoffset()), &dashes);
                        dashed = Some(BezPath::from_vec(els.collect()));
                    }
                }
            }
        }
        if fill.is_none() && stroke.is_none() {
            return;
        }
        let source = source.to_string();
        match dashed {
            Some(d) => {
                if let Some(f) = fill {
                    self.push(Item {
                        source: source.clone(),
                        geometry: affine * user,
                        fill: Some(f),
                        stroke: None,
                    });
                }
                self.push(Item {
                    source,
                    geometry: affine * d,
                    fill: None,
                    stroke,
                });
            }
            None => self.push(Item {
                source,
                geometry: affine * user,
                fill,
                stroke,
            }),
        }
    }

    fn push(&mut self, item: Item) {
        self.items.push(item);
    }

    fn colour(&mut self, paint: &usvg::Paint, source: &str) -> Color {
        match paint {
            usvg::Paint::Color(c) => Color([c.red, c.green, c.blue]),
            usvg::Paint::LinearGradient(g) => self.average(g.stops(), source, "linear gradient"),
            usvg::Paint::RadialGradient(g) => self.average(g.stops(), source, "radial gradient"),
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
                    label(source),
                    format!("pattern painted as its average colour {c}"),
                ));
                c
            }
        }
    }

    fn average(&mut self, stops: &[usvg::Stop], source: &str, what: &str) -> Color {
        let c = average_stops(stops);
        self.warnings.push(Warning::new(
            label(source),
            format!("{what} painted as its average colour {c}"),
        ));
        c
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

/// The bounding box `[x0, y0, x1, y1]` (canvas units) of what the items paint, strokes included.
fn content_box(items: &[Item]) -> Option<[f64; 4]> {
    let mut out: Option<kurbo::Rect> = None;
    for it in items {
        let mut r = it.geometry.bounding_box();
        if let Some((_, w)) = it.stroke {
            r = r.inflate(w / 2.0, w / 2.0);
        }
        out = Some(out.map_or(r, |o| o.union(r)));
    }
    out.filter(|r| r.width() > 0.0 && r.height() > 0.0)
        .map(|r| [r.x0, r.y0, r.x1, r.y1])
}

/// Flattens an item on the wall and appends its region and stroke paths.
fn emit(
    doc: &mut Document,
    item: &Item,
    to_wall: Affine,
    scale: f64,
    tolerance: f64,
    warnings: &mut Vec<Warning>,
) -> Result<()> {
    let wall = to_wall * item.geometry.clone();
    let subpaths = flatten(&wall, tolerance);
    let at = if item.source.is_empty() {
        "an element without an id".to_string()
    } else {
        format!("element '{}'", item.source)
    };
    for (pts, _) in &subpaths {
        for p in pts {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(Error::invalid(at, "a coordinate is not finite"));
            }
            if p[0].abs() > doc::MAX_COORD || p[1].abs() > doc::MAX_COORD {
                return Err(Error::invalid(
                    at,
                    format!(
                        "coordinate ({:.0}, {:.0}) m is absurd for a wall: check the scale",
                        p[0], p[1]
                    ),
                ));
            }
        }
    }
    let source = (!item.source.is_empty()).then(|| item.source.clone());
    if let Some((color, rule)) = item.fill {
        let rings: Vec<Vec<Point>> = subpaths
            .iter()
            .filter_map(|(pts, _)| {
                let mut ring = pts.clone();
                if ring.len() > 1 && crate::geom::dist(ring[0], ring[ring.len() - 1]) < 1e-9 {
                    ring.pop();
                }
                let mut distinct = ring.clone();
                distinct.dedup_by(|a, b| crate::geom::dist(*a, *b) <= 1e-6);
                (distinct.len() >= 3 && ring_area(&distinct).abs() > 1e-12).then_some(distinct)
            })
            .collect();
        if !rings.is_empty() {
            let mut region = Region::new(format!("r{}", doc.regions.len()), color, rule, rings);
            region.source = source.clone();
            doc.regions.push(region);
        }
    }
    if let Some((color, width_units)) = item.stroke {
        let width = width_units * scale;
        for (pts, closed) in &subpaths {
            let mut pts = pts.clone();
            crate::geom::dedup(&mut pts, 1e-6);
            if pts.len() < 2 || crate::geom::polyline_length(&pts) <= 1e-6 {
                warnings.push(Warning::new(
                    at.clone(),
                    "a zero-length stroke (a dot) was skipped",
                ));
                continue;
            }
            let mut path = Path::new(
                format!("p{}", doc.paths.len()),
                Role::Stroke,
                color,
                Cap::Thin,
                width,
                pts,
            );
            if *closed {
                let first = path.points[0];
                let n = path.points.len();
                path.points[n - 1] = first;
                path.closed = path.points.len() >= 3;
            }
            path.source = source.clone();
            doc.paths.push(path);
        }
    }
    Ok(())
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
        let (d, _) = conv(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><circle cx="50" cy="50" r="40" fill="none" stroke="black" stroke-width="2"/></svg>"#,
            Sizing::Scale(0.01),
        );
        assert_eq!(d.paths.len(), 1);
        let p = &d.paths[0];
        assert!(p.closed);
        assert!((p.width - 0.02).abs() < 1e-9);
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
        let (d, _) = conv(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100"><g transform="translate(10 0) scale(2)"><line x1="0" y1="10" x2="10" y2="10" stroke="blue" stroke-width="3"/></g></svg>"#,
            Sizing::Scale(1.0),
        );
        let p = &d.paths[0];
        assert_eq!(p.points, vec![[10.0, 80.0], [30.0, 80.0]]);
        assert!((p.width - 6.0).abs() < 1e-9);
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
    fn fill_and_stroke_give_both_with_the_source_id() {
        let (d, _) = conv(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"><rect id="r" width="5" height="5" fill="red" stroke="black"/></svg>"#,
            Sizing::Scale(1.0),
        );
        assert_eq!((d.regions.len(), d.paths.len()), (1, 1));
        assert_eq!(d.paths[0].source.as_deref(), Some("r"));
        assert_eq!(d.regions[0].source.as_deref(), Some("r"));
    }

    #[test]
    fn dashes_become_separate_paths() {
        let (d, _) = conv(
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
    fn only_a_clip_that_hides_something_is_reported() {
        let warned = |svg: &str| {
            conv(svg, Sizing::Scale(1.0))
                .1
                .iter()
                .any(|w| w.what.contains("clip path"))
        };
        let head = r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">"#;
        // A nested svg or symbol viewport around its content clips nothing.
        assert!(!warned(&format!(
            r#"{head}<svg x="10" y="10" width="20" height="20" viewBox="0 0 10 10"><rect width="10" height="10"/></svg></svg>"#
        )));
        assert!(!warned(&format!(
            r#"{head}<clipPath id="c"><rect width="50" height="50"/></clipPath><g clip-path="url(#c)"><rect x="10" y="10" width="5" height="5"/></g></svg>"#
        )));
        // Content overflowing the viewport, or a round clip, is clipped: reported.
        assert!(warned(&format!(
            r#"{head}<svg width="20" height="20" viewBox="0 0 10 10"><rect width="30" height="10"/></svg></svg>"#
        )));
        assert!(warned(&format!(
            r#"{head}<clipPath id="c"><circle cx="50" cy="50" r="5"/></clipPath><g clip-path="url(#c)"><rect x="48" y="48" width="4" height="4"/></g></svg>"#
        )));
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
