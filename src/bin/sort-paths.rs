//! `sort-paths`: put the paths in drawing order, bottom to top with short travel, or for least
//! travel. See docs/tools/sort-paths.md.

use muralist::plan::sort::SortPaths;

fn main() -> std::process::ExitCode {
    muralist::cli::stage::<SortPaths>(
        "Order the paths for painting: bottom to top with short travel (default), or for least \
         pen-up travel; paths of one colour stay together",
        "Examples:\n  infill art.json | sort-paths > sorted.json\n  \
         sort-paths --from top-right --height-weight 0.5 paths.json -o sorted.json\n  \
         sort-paths --objective travel --improve-seconds 10 --color-order '#aa0000,#00ff00' paths.json\n\n\
         The height order takes, from the previous point, the path end of least\n  \
         distance + W * (h(start) + h(end)),\n\
         h being the height above the drawing's bottom (or the distance from the --from side\n\
         or corner), so low, near paths come first.",
    )
}
