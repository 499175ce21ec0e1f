//! `svg2paths`: an SVG artwork to a path document in wall metres. See docs/tools/svg2paths.md.

use clap::Parser;
use muralist::Error;
use muralist::cli::{self, input_name};
use muralist::doc::{Color, Extra, Wall};
use muralist::plan::colour::Palette;
use muralist::plan::svg::{self, Sizing};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Convert an SVG artwork into a muralist path document (wall metres, y up)",
    after_help = "Examples:\n  svg2paths --width 12 art.svg > paths.json\n  \
                  svg2paths --height 6 --origin 1,0.5 --wall 14,8 --background '#f2efe9' art.svg\n  \
                  svg2paths --scale 0.01 --layer sea --font-dir fonts art.svg | split-corners"
)]
struct Args {
    /// SVG file; `-` reads stdin.
    #[arg(value_name = "SVG", default_value = "-")]
    input: PathBuf,
    /// Write the document to FILE (atomically) instead of stdout.
    #[arg(short = 'o', long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Width of the canvas (or content, with --fit content) on the wall, metres (or with a unit:
    /// 12m, 1200cm).
    #[arg(long, value_name = "M", group = "size", value_parser = muralist::args::positive_metres)]
    width: Option<f64>,
    /// Height of the canvas (or content, with --fit content) on the wall, metres (or with a unit).
    #[arg(long, value_name = "M", group = "size", value_parser = muralist::args::positive_metres)]
    height: Option<f64>,
    /// Metres on the wall per SVG user unit (e.g. 0.01: 1 unit = 1 cm). Without --width, --height
    /// or --scale, --wall W,H scales the canvas to the wall's width.
    #[arg(long, value_name = "M_PER_UNIT", group = "size", value_parser = muralist::args::positive)]
    scale: Option<f64>,
    /// Use the size the SVG gives itself (its root width="3000mm" or "1.2m"; mm, cm, m, in, pt,
    /// pc) as the canvas's size on the wall.
    #[arg(long, group = "size")]
    real_size: bool,
    /// What --width/--height scale: the SVG's `canvas` (viewBox, else width x height) or the drawn `content`.
    #[arg(long, value_name = "WHAT", default_value = "canvas", value_parser = ["canvas", "content"])]
    fit: String,
    /// Wall position of the canvas's (with --fit content: the content's) bottom-left corner, metres
    /// (x to the right, y up).
    #[arg(long, value_name = "X,Y", value_parser = muralist::args::pair, default_value = "0,0", allow_hyphen_values = true)]
    origin: [f64; 2],
    /// Maximum distance between a curve and its flattened polyline on the wall, metres.
    #[arg(long, value_name = "M", default_value_t = svg::DEFAULT_TOLERANCE, value_parser = muralist::args::positive_metres)]
    tolerance: f64,
    /// Keep only this Inkscape layer (label or id); repeat for more.
    #[arg(long, value_name = "NAME")]
    layer: Vec<String>,
    /// Keep only the element with this id and its content; repeat for more.
    #[arg(long, value_name = "ID")]
    id: Vec<String>,
    /// Wall size written to the document's wall block, metres.
    #[arg(long, value_name = "W,H", value_parser = muralist::args::pair)]
    wall: Option<[f64; 2]>,
    /// Height of the wall frame's origin above the ground, metres.
    #[arg(long, value_name = "M", default_value = "0", value_parser = muralist::args::metres, allow_negative_numbers = true)]
    origin_height: f64,
    /// Wall background colour (#rrggbb), used by the eraser.
    #[arg(long, value_name = "#RRGGBB")]
    background: Option<Color>,
    /// Directory of fonts for text (searched before the system fonts); repeat for more.
    #[arg(long, value_name = "DIR")]
    font_dir: Vec<PathBuf>,
    /// Do not load the system's fonts (only --font-dir).
    #[arg(long)]
    no_system_fonts: bool,
    /// Width the thin cap paints, metres: wider strokes become filled regions (their outline),
    /// narrower ones are painted this wide (with a warning). A unit may be given: 4cm.
    #[arg(long, value_name = "M", default_value_t = svg::DEFAULT_THIN_CAP, value_parser = muralist::args::positive_metres)]
    thin_cap: f64,
    /// Also paint shapes in the wall's colour (--background); by default they are left out where
    /// nothing lies beneath them.
    #[arg(long)]
    paint_background: bool,
    /// The cans: one a line, `#rrggbb NAME`; every colour is painted with the nearest can
    /// (CIEDE2000) and the table is printed on stderr.
    #[arg(long, value_name = "FILE")]
    palette: Option<PathBuf>,
    /// Without --palette: colours closer than this CIEDE2000 difference are merged into the most
    /// used one (0: none); also how near the wall's colour a shape must be to count as it.
    #[arg(long, value_name = "DELTA_E", default_value_t = svg::DEFAULT_MERGE_DELTA_E)]
    merge_delta_e: f64,
    /// With --palette: warn about colours farther than this CIEDE2000 difference from their can.
    #[arg(long, value_name = "DELTA_E", default_value_t = svg::DEFAULT_MAX_DELTA_E)]
    max_delta_e: f64,
    /// Content reaching outside --wall is an error (exit 2) instead of a warning.
    #[arg(long)]
    strict: bool,
}

fn main() -> ExitCode {
    cli::main("svg2paths", |cli| {
        let args: Args = cli.parse()?;
        if let Some([w, h]) = args.wall
            && !(w.is_finite() && w > 0.0 && h.is_finite() && h > 0.0)
        {
            return Err(Error::Usage(format!(
                "--wall: width and height must be positive metres, not {w},{h}"
            )));
        }
        let name = input_name(&args.input);
        let bytes = cli.read_bytes(&args.input)?;
        let real = if args.real_size {
            if args.fit == "content" {
                return Err(Error::Usage(
                    "--real-size gives the canvas's size: it does not go with --fit content".into(),
                ));
            }
            Some(svg::real_size(&bytes).map_err(|e| e.in_file(&name))?[0])
        } else {
            None
        };
        let sizing = match (args.width.or(real), args.height, args.scale, args.wall) {
            (Some(w), _, _, _) => Sizing::Width(w),
            (_, Some(h), _, _) => Sizing::Height(h),
            (_, _, Some(s), _) => Sizing::Scale(s),
            (None, None, None, Some([w, _])) => Sizing::Width(w),
            _ => {
                return Err(Error::Usage(
                    "give the artwork's size on the wall: --width M, --height M, --scale M_PER_UNIT or --real-size".into(),
                ));
            }
        };
        let wall =
            (args.wall.is_some() || args.background.is_some() || args.origin_height != 0.0).then(|| Wall {
                width: args.wall.map(|w| w[0]),
                height: args.wall.map(|w| w[1]),
                origin_height: args.origin_height,
                background: args.background,
                extra: Extra::new(),
            });
        let resources_dir = (args.input.as_os_str() != "-")
            .then(|| args.input.parent().map(PathBuf::from))
            .flatten();
        let palette = match &args.palette {
            Some(p) => {
                let pname = p.display().to_string();
                let text = String::from_utf8(cli.read_bytes(p)?)
                    .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&pname))?;
                Some(Palette::parse(&text).map_err(|e| e.in_file(&pname))?)
            }
            None => None,
        };
        let opts = svg::Options {
            sizing,
            fit_content: args.fit == "content",
            origin: args.origin,
            tolerance: args.tolerance,
            layers: args.layer.clone(),
            ids: args.id.clone(),
            wall,
            font_dirs: args.font_dir.clone(),
            system_fonts: !args.no_system_fonts,
            resources_dir,
            thin_cap: args.thin_cap,
            paint_background: args.paint_background,
            palette,
            merge_delta_e: args.merge_delta_e,
            max_delta_e: args.max_delta_e,
            strict: args.strict,
        };
        let conv = svg::convert_full(&bytes, &opts).map_err(|e| e.in_file(&name))?;
        let (doc, warnings) = (conv.doc, conv.warnings);
        let changed = conv.colours.iter().filter(|m| m.to != m.from).count();
        if opts.palette.is_some() || changed > 0 {
            let cans: std::collections::BTreeSet<_> = conv.colours.iter().map(|m| m.to).collect();
            cli.note(format!(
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
            for m in conv.colours.iter().take(40) {
                let can = if m.can.is_empty() {
                    String::new()
                } else {
                    format!(" '{}'", m.can)
                };
                cli.note(format!(
                    "  {} -> {}{can}  ΔE {:.1}  {:.2} m²",
                    m.from, m.to, m.delta_e, m.weight
                ));
            }
            if conv.colours.len() > 40 {
                cli.note(format!("  ... and {} more colours", conv.colours.len() - 40));
            }
        }
        for mut w in warnings {
            w.at = if w.at.is_empty() {
                name.clone()
            } else {
                format!("{name}: {}", w.at)
            };
            cli.warn(&w);
        }
        cli.flush_warnings();
        cli.note(svg::summary(&doc));
        let io = cli::InOut {
            input: args.input.clone(),
            output: args.output.clone(),
        };
        cli.write_document(&io, doc)
    })
}
