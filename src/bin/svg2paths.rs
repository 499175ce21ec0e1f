//! `svg2paths`: an SVG artwork to a path document in wall metres. See docs/tools/svg2paths.md.

use clap::Parser;
use muralist::cli::{self, input_name};
use muralist::plan::svg2paths::{self, Input, Options};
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
    #[command(flatten)]
    options: Options,
}

fn main() -> ExitCode {
    cli::main(svg2paths::NAME, |cli| {
        let args: Args = cli.parse()?;
        svg2paths::check(&args.options)?;
        cli.check_outputs(args.output.iter().map(|p| ("-o", p.as_path())))?;
        let name = input_name(&args.input);
        let svg = cli.read_bytes(&args.input)?;
        let palette = match &args.options.palette {
            Some(p) => Some((p.display().to_string(), cli.read_text(p)?)),
            None => None,
        };
        let input = Input {
            svg: &svg,
            name: &name,
            dir: (args.input.as_os_str() != "-")
                .then(|| args.input.parent())
                .flatten(),
            palette: palette.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
        };
        let (doc, stats) = svg2paths::run(&input, &args.options, cli.report())?;
        cli.flush_warnings();
        for line in stats.to_string().lines() {
            cli.note(line);
        }
        let io = cli::InOut {
            input: args.input.clone(),
            output: args.output.clone(),
        };
        cli.write_document(&io, doc)
    })
}
