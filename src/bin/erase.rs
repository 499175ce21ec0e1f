//! `erase`: eraser patches for wrong segments and smears, in the wall's background colour.

use clap::Parser;
use muralist::plan::erase::{self, Params};
use std::path::PathBuf;
use std::process::ExitCode;

const AFTER_HELP: &str = "\
Example:
  erase --segments bad.txt < plan.json | extend-paths | plan-spray > patch-plan.json

bad.txt holds one wrong segment a line, `PATH [FROM TO]`: PATH is a path index (all digits) or
id, FROM/TO are metres along its painted points (the whole path when absent); `#` comments:
  p12 0.40 0.95   # the gull's wing wobbled
  17              # whole path
With --repaint, erase writes the segments themselves in their own colours instead, to fly once
the patch is dry:
  erase --repaint --segments bad.txt plan.json | extend-paths | plan-spray > repaint-plan.json
The patch keeps the wall block and has one `erase` path per segment (e0, e1, ...), each with an
`erases` field naming the source path and range.";

/// Write eraser patches over wrongly painted segments.
#[derive(Parser, Debug)]
#[command(name = "erase", version, after_help = AFTER_HELP)]
struct Args {
    #[command(flatten)]
    io: muralist::cli::InOut,
    /// Segment list file (PATH [FROM TO] per line). At least one of --segments / --box.
    #[arg(long, value_name = "FILE")]
    segments: Option<PathBuf>,
    /// A rectangle on the wall to cover, X0,Y0,X1,Y1 in metres; repeatable.
    #[arg(long = "box", value_name = "X0,Y0,X1,Y1", value_parser = erase::parse_box,
          allow_hyphen_values = true)]
    boxes: Vec<[f64; 4]>,
    #[command(flatten)]
    params: Params,
    /// Instead of the patch, write the repaint: each wrong segment exactly as planned, in its own
    /// colour, to fly once the patch is dry (ids f0, f1, ...). Segments only.
    #[arg(long)]
    repaint: bool,
}

fn main() -> ExitCode {
    muralist::cli::main("erase", |cli| {
        let args: Args = cli.parse()?;
        let params = &args.params;
        params.check()?;
        if args.segments.is_none() && args.boxes.is_empty() {
            return Err(muralist::Error::Usage(
                "nothing to erase: give --segments FILE and/or --box X0,Y0,X1,Y1".into(),
            ));
        }
        let segments = match &args.segments {
            Some(path) => {
                let text = cli.read_text(path)?;
                erase::parse_segments(&text).map_err(|e| e.in_file(&muralist::cli::input_name(path)))?
            }
            None => Vec::new(),
        };
        if args.repaint && !args.boxes.is_empty() {
            return Err(muralist::Error::Usage(
                "--repaint works on --segments only: a box has nothing to repaint".into(),
            ));
        }
        let doc = cli.read_document(&args.io)?;
        let seg_name = args
            .segments
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        if args.repaint {
            let fix = erase::repaint(&doc, &segments).map_err(|e| e.in_file(&seg_name))?;
            cli.note(format!("{} repaint paths", fix.paths.len()));
            return cli.write_document(&args.io, fix);
        }
        let (patch, warnings) =
            erase::erase(&doc, &segments, &args.boxes, params).map_err(|e| e.in_file(&seg_name))?;
        cli.warn_all(&warnings);
        cli.note(format!("{} eraser paths", patch.paths.len()));
        cli.write_document(&args.io, patch)
    })
}
