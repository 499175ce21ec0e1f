//! `select`: part of a plan as a plan (by index range, flight, id, colour, source, role or cap),
//! with whole flights kept and cut ones dropped. See docs/tools/select.md.

use muralist::plan::select::Select;

fn main() -> std::process::ExitCode {
    muralist::cli::stage::<Select>(
        "Take part of a path document: paths by index range, flight, id, colour, SVG source, role \
         or cap; flights it takes whole are kept (renumbered), a flight it cuts drops them all",
        "Examples:\n  select --flight 3 plan.json | fly --connect udpout:127.0.0.1:14550\n  \
         select --paths 47.. plan.json | plan-spray > rest.json        # re-plan what is left\n  \
         select --color '#d03020' --role stroke plan.json -o red-lines.json\n  \
         select --ids 'p12*' --invert plan.json | plan-spray > without-p12.json\n\n\
         Criteria narrow each other; the values of one criterion add up. Paths are indexed from 0,\n\
         flights numbered from 1 (as in plan-spray's summary).",
    )
}
