//! `split-corners`: cut stroke paths at sharp corners, join smooth continuations, drop crumbs.
//! See docs/tools/split-corners.md.

use muralist::plan::corners::SplitCorners;

fn main() -> std::process::ExitCode {
    muralist::cli::stage::<SplitCorners>(
        "Cut stroke paths at corners the drone cannot fly at constant speed; join strokes that \
         continue each other smoothly",
        "Examples:\n  svg2paths --width 12 art.svg | split-corners > paths.json\n  \
         split-corners --max-turn 15 --join-tolerance 0.01 paths.json -o split.json\n\n\
         Defaults: a drone painting at 0.5 m/s with 2 m/s^2 of lateral acceleration follows \
         curves of radius >= 0.125 m, which turn 22.9 degrees within the 0.05 m window.",
    )
}
