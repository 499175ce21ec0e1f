//! `preview`: draw a path document as SVG (stdout or -o) and PNG (--png) for the operator.
//! See docs/tools/preview.md.

use clap::Parser;
use muralist::atomic::write_atomic;
use muralist::cli::{self, InOut};
use muralist::render::preview::{self, Options};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Draw a path document for the operator: strokes, drawing order, travel, leads, regions \
             and path indices",
    after_help = "Examples:\n  preview plan.json -o plan.svg --png plan.png\n  \
                  svg2paths --width 30 art.svg | split-corners | preview --png art.png > art.svg\n  \
                  preview --px-per-m 40 --no-labels big.json --png big.png -o big.svg\n\n\
                  With --png and no -o, the SVG goes to stdout only when stdout is not a terminal."
)]
struct Args {
    #[command(flatten)]
    io: InOut,
    /// Also rasterise the preview to this PNG file (written atomically).
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
    /// Scale, pixels per metre (100: a 30 m wall is ~3000 px wide); shrunk when the image would
    /// exceed 16000 px a side or 64 Mpx.
    #[arg(long, value_name = "N", default_value_t = preview::PX_PER_M)]
    px_per_m: f64,
    /// Font size of the path indices, pixels.
    #[arg(long, value_name = "PX", default_value_t = preview::LABEL_PX)]
    label_size: f64,
    /// Do not write path indices.
    #[arg(long)]
    no_labels: bool,
}

fn main() -> ExitCode {
    cli::main("preview", |cli| {
        let args: Args = cli.parse()?;
        let opts = Options {
            px_per_m: args.px_per_m,
            labels: !args.no_labels,
            label_px: args.label_size,
        };
        let doc = cli.read_document(&args.io)?;
        let p = preview::svg(&doc, &opts)?;
        cli.warn_all(&p.warnings);
        if let Some(png) = &args.png {
            let (bytes, warnings) = preview::png(&p, preview::system_fonts())?;
            cli.warn_all(&warnings);
            write_atomic(png, &bytes)?;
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
            cli.write_output(args.io.output.as_deref(), p.svg.as_bytes())?;
        }
        Ok(())
    })
}
