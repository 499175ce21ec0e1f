//! The offline planning steps, one algorithm per module.
//!
//! # One shape for a stage
//! A document-to-document tool (`split-corners`, `infill`, `sort-paths`, `extend-paths`,
//! `plan-spray`) is a [`Stage`]: an options struct that is also its clap arguments and holds its
//! defaults (written once, in the `#[arg]` attributes; `Default` parses an empty command line with
//! [`crate::args::defaults`]), and a pure
//! `run(Document, &Options, &mut dyn Report) -> Result<(Document, Stats)>` whose warnings and
//! progress go to the [`Report`] and whose `Stats` print as the one-line summary. The binary is
//! wiring: `cli::stage::<S>(about, after_help)` parses, checks, reads, runs, reports and writes.
//!
//! The tools with other inputs (`svg2paths` reads SVG, `erase` a segment list, `preview` and
//! `score` write no document) keep their own small binaries but use the same parts: options
//! with [`crate::args`] parsers, a [`Report`], [`crate::cli`]'s error format and outputs.

use crate::doc::Document;
use crate::error::Result;
use crate::report::Report;
use std::path::PathBuf;

pub mod colour;
pub mod corners;
pub mod erase;
pub mod extend;
pub mod infill;
pub mod lead;
pub mod scene;
pub mod select;
pub mod sort;
pub mod spray;
pub mod svg;
pub mod svg2paths;

/// A planning stage: a tool that reads a path document and writes one.
pub trait Stage {
    /// The tool's name, as in messages and `history`.
    const NAME: &'static str;
    /// The options: clap arguments, their defaults and help, in one struct.
    type Options: clap::Args + clap::FromArgMatches + Clone + std::fmt::Debug;
    /// What the run did; its `Display` is the summary line printed on stderr.
    type Stats: std::fmt::Display;

    /// Checks the options before any input is read (usage errors, exit 2).
    fn check(opts: &Self::Options) -> Result<()>;

    /// The stage itself: a pure function of the document and the options.
    fn run(doc: Document, opts: &Self::Options, report: &mut dyn Report) -> Result<(Document, Self::Stats)>;

    /// The paths of the files [`Stage::outputs`] will write, each with its flag, so that the
    /// caller can check them before the work (a missing directory found after a long run).
    fn output_paths(_opts: &Self::Options) -> Vec<(&'static str, PathBuf)> {
        Vec::new()
    }

    /// Files the stage writes besides the document (e.g. `plan-spray --json-summary`), as
    /// (target, bytes): the caller writes them and the document all or none.
    fn outputs(_opts: &Self::Options, _stats: &Self::Stats) -> Result<Vec<(PathBuf, Vec<u8>)>> {
        Ok(Vec::new())
    }
}
