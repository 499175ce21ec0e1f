//! `inspect`: what a path document holds (stage, counts, colours, extent against the wall,
//! flights) as text or, with `--json`, as JSON for scripts. See docs/tools/inspect.md.

use clap::Parser;
use muralist::cli::{self, InOut};
use muralist::inspect::{self, Options};
use muralist::{Warning, args};

#[derive(Parser, Debug)]
#[command(
    about = "Say what a path document holds: its stage in the pipeline (regions, leads, speeds, \
             spray, flights), counts, colours, its extent against the wall and its flights",
    after_help = "Examples:\n  inspect plan.json\n  \
                  inspect --json plan.json | jq '.flights[] | select(.limit == \"battery\")'\n  \
                  svg2paths --width 12 art.svg | inspect\n\n\
                  The report goes to stdout (it is the tool's output); what looks wrong is also\n\
                  printed on stderr as warnings. Flights that no longer fit the paths are shown\n\
                  as stale, not refused."
)]
struct Args {
    #[command(flatten)]
    io: InOut,
    /// Write the report as JSON (format muralist/inspect, see docs/tools/inspect.md).
    #[arg(long)]
    json: bool,
    /// Lowest height above ground the drone may fly, metres (or with a unit), as
    /// `extend-paths --min-height`.
    #[arg(long, value_name = "M", default_value_t = muralist::plan::extend::DEFAULT_MIN_HEIGHT,
          value_parser = args::metres, allow_negative_numbers = true)]
    min_height: f64,
}

fn main() -> std::process::ExitCode {
    cli::main("inspect", |cli| {
        let args: Args = cli.parse()?;
        let (doc, stale) = cli.read_document_lenient_at(&args.io.input)?;
        let name = cli::input_name(&args.io.input);
        let report = inspect::inspect(
            &doc,
            stale.as_ref(),
            &Options {
                min_height: args.min_height,
            },
        );
        for f in &report.findings {
            cli.warn(&Warning::new(name.clone(), f));
        }
        let out = if args.json {
            let mut s = serde_json::to_string_pretty(&report).expect("the report serialises");
            s.push('\n');
            s
        } else {
            report.text(&name)
        };
        cli.write_output(args.io.output.as_deref(), out.as_bytes())
    })
}
