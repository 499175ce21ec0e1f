//! `extend-paths`: add unpainted run-ups and run-outs along every path's end tangents.
//! See docs/tools/extend-paths.md.

use muralist::plan::extend::ExtendPaths;

fn main() -> std::process::ExitCode {
    muralist::cli::stage::<ExtendPaths>(
        "Add lead-ins and lead-outs along the end tangents of every path, kept in the flyable area",
        "Examples:\n  sort-paths sorted.json | extend-paths > extended.json\n  \
         extend-paths --speed 0.6 --accel 1.5 --min-height 0.8 sorted.json -o extended.json\n  \
         extend-paths --length 0 plan.json    # remove all leads\n\n\
         The flyable area: at least --min-height above ground (y + wall.origin_height), and \
         within the wall's width and height when the document's wall block gives them.",
    )
}
