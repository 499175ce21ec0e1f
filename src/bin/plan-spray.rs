//! `plan-spray`: painting speeds, valve timing, flights and the crew's summary.
//! See docs/tools/plan-spray.md.

use muralist::plan::spray::PlanSpray;

fn main() -> std::process::ExitCode {
    muralist::cli::stage::<PlanSpray>(
        "Plan painting speeds, valve timing and flights",
        "Example:\n  svg2paths --width 12 art.svg | split-corners | infill | sort-paths | extend-paths \\\n    \
         | plan-spray --flight-minutes 11 --can-grams 320 --json-summary summary.json > plan.json\n\n\
         Sets each path's constant painting speed and the valve's on/off arc lengths (compensating the\n\
         valve latency), splits the paths into flights by battery and can (one colour per flight, never\n\
         splitting a path), and prints the day's summary on stderr. With --json-summary, the summary\n\
         file and the plan are written together or not at all.",
    )
}
