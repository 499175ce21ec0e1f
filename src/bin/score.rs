//! `score`: compares a paint log with the plan it was flying.

use clap::Parser;
use muralist::cli::InOut;
use muralist::error::Error;
use muralist::fly::select::{Choice, Selection, pick};
use muralist::score::{Options, score, score_paths};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "score",
    version,
    about = "Compare a paint log (JSON Lines) with the plan it was painting",
    after_help = "Example:\n  score plan.json --paint-log paint.jsonl > score.json\n  \
                  score plan.json --flight 2 --paint-log flown-2/paint.jsonl   # that flight's paths only\n\n\
                  JSON on stdout (or -o FILE): per path painted length, coverage, cross-track error\n\
                  (rms, p95, max, mean; positive = left of the drawing direction, metres), start and end\n\
                  offsets (metres along the path), spot speed (mean, std, cv); overspray. A table on stderr."
)]
struct Args {
    #[command(flatten)]
    io: InOut,
    /// The paint log: JSON Lines with t, x, y, width, color (as `sim --paint-log` writes).
    #[arg(long, value_name = "FILE")]
    paint_log: PathBuf,
    // Which paths to score, as fly chose them (one flight's paint against that flight; paint
    // elsewhere is overspray); without any, the whole plan (the example below says so).
    #[command(flatten)]
    choice: Choice,
    #[command(flatten)]
    opts: Options,
}

fn main() -> ExitCode {
    muralist::cli::main("score", |cli| {
        let args: Args = cli.parse()?;
        if args.opts.max_gap <= 0.0 {
            return Err(Error::Usage("--max-gap must be a number > 0 of seconds".into()));
        }
        let plan = cli.read_document(&args.io)?;
        let name = muralist::cli::input_name(&args.paint_log);
        let text = String::from_utf8(cli.read_bytes(&args.paint_log)?)
            .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&name))?;
        let log = muralist::doc::paint_log::read_log(&text).map_err(|e| e.in_file(&name))?;
        let opts = args.opts.clone();
        let report = match args.choice.selection(plan.paths.len())? {
            Selection::All => score(&plan, &log, &opts)?,
            sel => {
                let name = muralist::cli::input_name(&args.io.input);
                let picked = pick(&plan, &sel).map_err(|e| e.in_file(&name))?;
                score_paths(&plan, &picked, &log, &opts)?
            }
        };
        if report.overspray.area_px_per_m > 0.0 && report.overspray.area_px_per_m < opts.px_per_m {
            cli.warn(&muralist::error::Warning::new(
                "overspray",
                format!(
                    "the plan and the paint span too much for {} px/m; areas measured at {:.2} px/m",
                    opts.px_per_m, report.overspray.area_px_per_m
                ),
            ));
        }
        for line in report.table().lines() {
            muralist::cli::stderr_line(line);
        }
        let json = serde_json::to_string_pretty(&report).expect("the report serialises");
        cli.write_output(args.io.output.as_deref(), format!("{json}\n").as_bytes())
    })
}
