//! `svg2paths` as a stage: its options (clap flags, help and defaults, written once, here) and
//! [`run`], the conversion from SVG bytes to a path document with warnings through a
//! [`Report`] and its summary as [`Stats`], so the binary is wiring (read, run, write) like
//! every planning stage's ([`crate::plan::Stage`], which takes a document where this takes SVG).
//! The conversion itself is [`crate::plan::svg`].

use crate::args;
use crate::doc::{Color, Document, Extra, Wall};
use crate::error::{Error, Result};
use crate::plan::colour::Palette;
use crate::plan::svg::{self, Sizing};
use crate::report::Report;
use std::fmt;
use std::path::PathBuf;

/// The tool's name, as in messages and `history`.
pub const NAME: &str = "svg2paths";

/// Most rows of the colour table on stderr; longer lists are counted.
pub const COLOUR_ROWS: usize = 40;

/// The `svg2paths` options: how big the art is on the wall, where, what of it, the caps and
/// the cans.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Width of the canvas (or content, with --fit content) on the wall, metres (or with a unit:
    /// 12m, 1200cm).
    #[arg(long, value_name = "M", group = "size", value_parser = args::positive_metres)]
    pub width: Option<f64>,
    /// Height of the canvas (or content, with --fit content) on the wall, metres (or with a unit).
    #[arg(long, value_name = "M", group = "size", value_parser = args::positive_metres)]
    pub height: Option<f64>,
    /// Metres on the wall per SVG user unit (e.g. 0.01: 1 unit = 1 cm). Without --width, --height
    /// or --scale, --wall W,H scales the canvas to the wall's width.
    #[arg(long, value_name = "M_PER_UNIT", group = "size", value_parser = args::positive)]
    pub scale: Option<f64>,
    /// Use the size the SVG gives itself (its root width="3000mm" or "1.2m"; mm, cm, m, in, pt,
    /// pc) as the canvas's size on the wall.
    #[arg(long, group = "size")]
    pub real_size: bool,
    /// What --width/--height scale: the SVG's `canvas` (viewBox, else width x height) or the drawn `content`.
    #[arg(long, value_name = "WHAT", default_value = "canvas", value_parser = ["canvas", "content"])]
    pub fit: String,
    /// Wall position of the canvas's (with --fit content: the content's) bottom-left corner, metres
    /// (x to the right, y up).
    #[arg(long, value_name = "X,Y", value_parser = args::Numbers::<2>, default_value = "0,0", allow_hyphen_values = true)]
    pub origin: [f64; 2],
    /// Maximum distance between a curve and its flattened polyline on the wall, metres.
    #[arg(long, value_name = "M", default_value_t = svg::DEFAULT_TOLERANCE, value_parser = args::positive_metres)]
    pub tolerance: f64,
    /// Keep only this Inkscape layer (label or id); repeat for more.
    #[arg(long, value_name = "NAME")]
    pub layer: Vec<String>,
    /// Keep only the element with this id and its content; repeat for more.
    #[arg(long, value_name = "ID")]
    pub id: Vec<String>,
    /// Wall size written to the document's wall block, metres.
    #[arg(long, value_name = "W,H", value_parser = args::Numbers::<2>)]
    pub wall: Option<[f64; 2]>,
    /// Height of the wall frame's origin above the ground, metres.
    #[arg(long, value_name = "M", default_value = "0", value_parser = args::metres, allow_negative_numbers = true)]
    pub origin_height: f64,
    /// The wall's colour (#rrggbb): shapes in it with nothing painted beneath are left unpainted
    /// (--paint-background paints them), translucent paint over bare wall blends with it, and
    /// erase paints its patches in it.
    #[arg(long, value_name = "#RRGGBB")]
    pub background: Option<Color>,
    /// Directory of fonts for text (searched before the system fonts); repeat for more.
    #[arg(long, value_name = "DIR")]
    pub font_dir: Vec<PathBuf>,
    /// Do not load the system's fonts (only --font-dir).
    #[arg(long)]
    pub no_system_fonts: bool,
    /// Width the thin cap paints, metres: wider strokes become filled regions (their outline),
    /// narrower ones are painted this wide (with a warning). A unit may be given: 4cm.
    #[arg(long, value_name = "M", default_value_t = svg::DEFAULT_THIN_CAP, value_parser = args::positive_metres)]
    pub thin_cap: f64,
    /// Also paint shapes in the wall's colour (--background); by default they are left out where
    /// nothing lies beneath them.
    #[arg(long)]
    pub paint_background: bool,
    /// The cans: one a line, `#rrggbb NAME`; every colour is painted with the nearest can
    /// (CIEDE2000) and the table is printed on stderr.
    #[arg(long, value_name = "FILE")]
    pub palette: Option<PathBuf>,
    /// Without --palette: colours closer than this CIEDE2000 difference are merged into the most
    /// used one (0: none); also how near the wall's colour a shape must be to count as it.
    #[arg(long, value_name = "DELTA_E", default_value_t = svg::DEFAULT_MERGE_DELTA_E)]
    pub merge_delta_e: f64,
    /// With --palette: warn about colours farther than this CIEDE2000 difference from their can.
    #[arg(long, value_name = "DELTA_E", default_value_t = svg::DEFAULT_MAX_DELTA_E)]
    pub max_delta_e: f64,
    /// Content reaching outside --wall is an error (exit 2) instead of a warning.
    #[arg(long)]
    pub strict: bool,
}

impl Default for Options {
    fn default() -> Self {
        args::defaults()
    }
}

/// What [`run`] reads besides the options: the SVG, the name errors and warnings give it, the
/// folder its relative references resolve against, and the palette file's text.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    /// The SVG file's bytes.
    pub svg: &'a [u8],
    /// How messages name the SVG (`art.svg`, `<stdin>`).
    pub name: &'a str,
    /// Folder of the SVG file (None for stdin).
    pub dir: Option<&'a std::path::Path>,
    /// `--palette`'s file: its name and text.
    pub palette: Option<(&'a str, &'a str)>,
}

/// What the conversion did: the colour table (with a palette, or when colours were merged)
/// and the one-line summary, printed on stderr.
#[derive(Debug, Clone)]
pub struct Stats {
    /// The colour table's lines, empty when no colour changed and there is no palette.
    pub colours: Vec<String>,
    /// The one-line summary ([`svg::summary`]).
    pub summary: String,
}

impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for line in &self.colours {
            writeln!(f, "{line}")?;
        }
        write!(f, "{}", self.summary)
    }
}

/// Checks the options before any input is read (usage errors, exit 2).
pub fn check(o: &Options) -> Result<()> {
    if let Some([w, h]) = o.wall
        && !(w.is_finite() && w > 0.0 && h.is_finite() && h > 0.0)
    {
        return Err(Error::Usage(format!(
            "--wall: width and height must be positive metres, not {w},{h}"
        )));
    }
    if o.real_size && o.fit == "content" {
        return Err(Error::Usage(
            "--real-size gives the canvas's size: it does not go with --fit content".into(),
        ));
    }
    if o.width.is_none() && o.height.is_none() && o.scale.is_none() && !o.real_size && o.wall.is_none() {
        return Err(Error::Usage(
            "give the artwork's size on the wall: --width M, --height M, --scale M_PER_UNIT or --real-size"
                .into(),
        ));
    }
    Ok(())
}

/// The conversion's options for `input` (sizing, wall block, palette).
pub fn conversion_options(o: &Options, input: &Input) -> Result<svg::Options> {
    check(o)?;
    let real = if o.real_size {
        Some(svg::real_size(input.svg).map_err(|e| e.in_file(input.name))?[0])
    } else {
        None
    };
    let sizing = match (o.width.or(real), o.height, o.scale, o.wall) {
        (Some(w), _, _, _) => Sizing::Width(w),
        (_, Some(h), _, _) => Sizing::Height(h),
        (_, _, Some(s), _) => Sizing::Scale(s),
        (_, _, _, Some([w, _])) => Sizing::Width(w),
        (None, None, None, None) => unreachable!("check() asks for a size"),
    };
    let wall = (o.wall.is_some() || o.background.is_some() || o.origin_height != 0.0).then(|| Wall {
        width: o.wall.map(|w| w[0]),
        height: o.wall.map(|w| w[1]),
        origin_height: o.origin_height,
        background: o.background,
        extra: Extra::new(),
    });
    let palette = match input.palette {
        Some((name, text)) => Some(Palette::parse(text).map_err(|e| e.in_file(name))?),
        None => None,
    };
    Ok(svg::Options {
        sizing,
        fit_content: o.fit == "content",
        origin: o.origin,
        tolerance: o.tolerance,
        layers: o.layer.clone(),
        ids: o.id.clone(),
        wall,
        font_dirs: o.font_dir.clone(),
        system_fonts: !o.no_system_fonts,
        resources_dir: input.dir.map(PathBuf::from),
        thin_cap: o.thin_cap,
        paint_background: o.paint_background,
        palette,
        merge_delta_e: o.merge_delta_e,
        max_delta_e: o.max_delta_e,
        strict: o.strict,
    })
}

/// Converts the SVG: the document, its warnings through `report` (each naming the file), and
/// the colour table and summary as [`Stats`]. Errors name the file.
pub fn run(input: &Input, o: &Options, report: &mut dyn Report) -> Result<(Document, Stats)> {
    let opts = conversion_options(o, input)?;
    let conv = svg::convert_full(input.svg, &opts).map_err(|e| e.in_file(input.name))?;
    for mut w in conv.warnings {
        w.at = if w.at.is_empty() {
            input.name.to_string()
        } else {
            format!("{}: {}", input.name, w.at)
        };
        report.warn(w);
    }
    let mut colours = Vec::new();
    let changed = conv.colours.iter().filter(|m| m.to != m.from).count();
    if opts.palette.is_some() || changed > 0 {
        let cans: std::collections::BTreeSet<_> = conv.colours.iter().map(|m| m.to).collect();
        colours.push(format!(
            "colours: {} in the art, {} painted ({})",
            conv.colours.len(),
            cans.len(),
            if opts.palette.is_some() {
                "nearest can, CIEDE2000".to_string()
            } else {
                format!("merged below ΔE {}", opts.merge_delta_e)
            }
        ));
        // The table: colour -> can -> delta E, most used first; long lists are cut.
        for m in conv.colours.iter().take(COLOUR_ROWS) {
            let can = if m.can.is_empty() {
                String::new()
            } else {
                format!(" '{}'", m.can)
            };
            colours.push(format!(
                "  {} -> {}{can}  ΔE {:.1}  {:.2} m²",
                m.from, m.to, m.delta_e, m.weight
            ));
        }
        if conv.colours.len() > COLOUR_ROWS {
            colours.push(format!(
                "  ... and {} more colours",
                conv.colours.len() - COLOUR_ROWS
            ));
        }
    }
    let summary = svg::summary(&conv.doc);
    Ok((conv.doc, Stats { colours, summary }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::Collect;

    const SVG: &[u8] = br##"<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="50mm" viewBox="0 0 100 50"><rect id="r" x="10" y="10" width="20" height="10" fill="#ff0000"/><path id="l" d="M0 40 L100 40" stroke="#000000" stroke-width="0.1"/></svg>"##;

    fn input() -> Input<'static> {
        Input {
            svg: SVG,
            name: "art.svg",
            dir: None,
            palette: None,
        }
    }

    #[test]
    fn the_defaults_are_the_flags_defaults() {
        let o = Options::default();
        assert_eq!(o.tolerance, svg::DEFAULT_TOLERANCE);
        assert_eq!(o.thin_cap, svg::DEFAULT_THIN_CAP);
        assert_eq!(o.origin, [0.0, 0.0]);
        assert_eq!(o.fit, "canvas");
        // No size given: a usage error before anything is read.
        assert!(matches!(check(&o), Err(Error::Usage(m)) if m.contains("--width M")));
    }

    #[test]
    fn run_sizes_the_art_and_names_the_file_in_warnings() {
        let o = Options {
            width: Some(10.0),
            ..Options::default()
        };
        let mut r = Collect::default();
        let (doc, stats) = run(&input(), &o, &mut r).unwrap();
        let b = doc.bounds().unwrap();
        // The 20-unit wide rectangle at 0.1 m a unit: 2 m wide, 1 m tall, its bottom at 2 m.
        let rect = &doc.regions[0];
        let rb = crate::doc::bounds_of(rect.rings.iter().flatten()).unwrap();
        assert!(
            (rb[2] - rb[0] - 2.0).abs() < 1e-6 && (rb[3] - rb[1] - 1.0).abs() < 1e-6,
            "{rb:?}"
        );
        assert!((rb[1] - 3.0).abs() < 1e-6, "{rb:?}");
        assert!(b[2] <= 10.0 + 1e-6);
        // The 0.01 m stroke is thinner than the thin cap: painted at its width, warned, naming
        // the file.
        assert!(
            r.warnings.iter().any(|w| w.at.starts_with("art.svg")),
            "{:?}",
            r.warnings
        );
        assert!(stats.summary.contains("1 stroke path(s)"), "{}", stats.summary);
        assert!(stats.colours.is_empty());
    }

    #[test]
    fn real_size_uses_the_svgs_own_millimetres() {
        let o = Options {
            real_size: true,
            ..Options::default()
        };
        let (doc, _) = run(&input(), &o, &mut Collect::default()).unwrap();
        let rb = crate::doc::bounds_of(doc.regions[0].rings.iter().flatten()).unwrap();
        // 100 mm wide canvas over 100 units: the rectangle is 20 mm wide.
        assert!((rb[2] - rb[0] - 0.02).abs() < 1e-6, "{rb:?}");
        let bad = Options {
            fit: "content".into(),
            ..o
        };
        assert!(matches!(check(&bad), Err(Error::Usage(_))));
    }
}
