//! `infill`: turn every region into wide-cap `fill` lines (and optional outlines).
//! See docs/tools/infill.md.

use muralist::plan::infill::Infill;

fn main() -> std::process::ExitCode {
    muralist::cli::stage::<Infill>(
        "Fill every region with parallel wide-cap lines, cropped to the region by its fill rule",
        "Examples:\n  svg2paths --width 12 art.svg | infill > filled.json\n  \
         infill --cap-width 0.15 --overlap 0.25 --angle 30 --outline art.json -o filled.json\n\n\
         Defaults: a 0.10 m wide cap with 50% overlap gives lines 0.05 m apart; line ends \
         stop half a cap width inside the boundary, so the round spray footprint ends on it.",
    )
}
