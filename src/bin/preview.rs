//! `preview`: draw a path document as SVG (stdout or -o) and PNG (--png) for the operator, or as a
//! true-colour proof (--proof, a PNG) for the artist and the wall owner. See docs/tools/preview.md.

use clap::Parser;
use muralist::args;
use muralist::atomic::{Batch, write_atomic};
use muralist::cli::{self, InOut};
use muralist::doc::Document;
use muralist::error::Error;
use muralist::plan::select::flight_range;
use muralist::render::{preview, proof};
use std::io::IsTerminal;
use std::ops::Range;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    about = "Draw a path document for the operator (strokes, drawing order, travel, leads, regions, \
             path indices, a metre grid and the minimum height) or, with --proof, as it will be \
             painted",
    after_help = "Examples:\n  preview plan.json -o plan.svg --png plan.png\n  \
                  preview --flight 3 plan.json --png flight3.png > flight3.svg\n  \
                  preview --proof plan.json --png proof.png\n  \
                  preview --under plan.json patch-plan.json --png patch.png > patch.svg\n  \
                  svg2paths --width 30 art.svg | split-corners | preview --png art.png > art.svg\n\n\
                  With --png and no -o, the SVG goes to stdout only when stdout is not a terminal.\n\
                  --proof writes a PNG: to --png FILE, else -o FILE, else stdout (not a terminal)."
)]
struct Args {
    #[command(flatten)]
    io: InOut,
    /// Also rasterise the preview to this PNG file (written atomically); with --proof, the proof.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
    /// A true-colour proof instead: opaque paint in its colours as painted, on the wall's colour,
    /// no travel, leads, labels or legend (a PNG).
    #[arg(long)]
    proof: bool,
    /// Only this flight (or range of flights), numbered from 1 as in plan-spray's summary; the
    /// rest of the plan is drawn grey for context (left out of a proof).
    #[arg(long, value_name = "N", value_parser = flight_range, conflicts_with = "paths")]
    flight: Option<Range<usize>>,
    /// Only these paths, by index from 0: A..B (half-open), A.., ..B, A..=B or N; the rest grey.
    #[arg(long, value_name = "A..B", value_parser = args::range)]
    paths: Option<Range<usize>>,
    /// Draw this document first, faded (in a proof: painted first), e.g. the plan an eraser patch
    /// covers.
    #[arg(long, value_name = "FILE")]
    under: Option<PathBuf>,
    /// Draw the metre grid and the minimum-height line (default for the operator's preview).
    #[arg(long, overrides_with = "no_grid")]
    grid: bool,
    /// Leave out the metre grid and the minimum-height line (default for --proof).
    #[arg(long, overrides_with = "grid")]
    no_grid: bool,
    /// Height of the minimum-height line above ground, metres (or with a unit), as
    /// `extend-paths --min-height`.
    #[arg(long, value_name = "M", default_value_t = muralist::plan::extend::DEFAULT_MIN_HEIGHT,
          value_parser = args::metres, allow_negative_numbers = true)]
    min_height: f64,
    /// Scale, pixels per metre (100: a 30 m wall is ~3000 px wide); shrunk when the image would
    /// exceed 16000 px a side or 64 Mpx.
    #[arg(long, value_name = "N", default_value_t = preview::PX_PER_M)]
    px_per_m: f64,
    /// Font size of the path indices, pixels.
    #[arg(long, value_name = "PX", default_value_t = preview::LABEL_PX)]
    label_size: f64,
    /// Do not write path indices (the first path of each flight stays labelled).
    #[arg(long)]
    no_labels: bool,
}

fn main() -> ExitCode {
    cli::main("preview", |cli| {
        let args: Args = cli.parse()?;
        // Both outputs are checked before the work and written together or not at all.
        let outputs = args
            .png
            .iter()
            .map(|p| ("--png", p.as_path()))
            .chain(args.io.output.iter().map(|p| ("-o", p.as_path())));
        cli.check_outputs(outputs)?;
        let doc = cli.read_document(&args.io)?;
        let under = match &args.under {
            Some(f) => vec![cli.read_document_at(f)?],
            None => Vec::new(),
        };
        let under: Vec<&Document> = under.iter().collect();
        let focus = muralist::plan::select::focus(&doc, args.paths.as_ref(), args.flight.as_ref())?;
        let grid = if args.proof { args.grid } else { !args.no_grid };
        if args.proof {
            let to_terminal =
                args.png.is_none() && args.io.output.is_none() && std::io::stdout().is_terminal();
            if to_terminal {
                return Err(Error::Usage(
                    "--proof writes a PNG: give --png FILE or -o FILE, or redirect stdout".into(),
                ));
            }
            let p = proof::render(
                &doc,
                &under,
                &proof::Options {
                    px_per_m: args.px_per_m,
                    grid,
                    min_height: grid.then_some(args.min_height),
                    focus,
                },
            )?;
            cli.warn_all(&p.warnings);
            let bytes = p
                .pixmap
                .encode_png()
                .map_err(|e| Error::Runtime(format!("cannot encode the PNG: {e}")))?;
            cli.note(format_args!(
                "proof {} x {} px at {:.1} px/m, {} path(s)",
                p.pixmap.width(),
                p.pixmap.height(),
                p.frame.px_per_m,
                doc.paths.len()
            ));
            return match &args.png {
                Some(png) => write_atomic(png, &bytes),
                None => cli.write_output(args.io.output.as_deref(), &bytes),
            };
        }
        let opts = preview::Options {
            px_per_m: args.px_per_m,
            labels: !args.no_labels,
            label_px: args.label_size,
            grid,
            min_height: args.min_height,
            focus,
        };
        let p = preview::svg_over(&doc, &under, &opts)?;
        cli.warn_all(&p.warnings);
        let mut others = Vec::new();
        if let Some(png) = &args.png {
            let (bytes, warnings) = preview::png(&p, preview::system_fonts())?;
            cli.warn_all(&warnings);
            others.push((png.clone(), bytes));
        }
        cli.note(format_args!(
            "{} x {} px at {:.1} px/m, {} path(s), {} label(s)",
            p.width,
            p.height,
            p.px_per_m,
            doc.paths.len(),
            p.labels
        ));
        let to_terminal = args.io.output.is_none() && std::io::stdout().is_terminal();
        if args.png.is_none() || !to_terminal {
            cli.write_outputs(args.io.output.as_deref(), p.svg.as_bytes(), others)
        } else {
            let mut batch = Batch::new();
            for (path, bytes) in &others {
                batch.add(path, bytes)?;
            }
            batch.commit()
        }
    })
}
