//! How the library tells the user what happens while it works: warnings and progress go to a
//! [`Report`], which the caller owns. The library never prints; [`crate::cli`] implements
//! [`Report`] for the terminal (grouped warnings on stderr, an indicatif bar when stderr is a
//! terminal), tests and library callers use [`Collect`].
//!
//! # Grouping (bounded by design)
//! [`Grouped`] is the shared facility that keeps stderr readable whatever the input: warnings are
//! grouped by [`Warning::key`] (their kind, else their message). The first [`SHOWN`] warnings of
//! a kind are shown in full; later ones of that kind are only counted, with the locations of the
//! first [`FIRST_AT`] of them; [`Grouped::summary`] gives one line per kind that had more:
//!
//! ```text
//! svg2paths: warning: art.svg: element 'wave': a zero-length stroke (a dot) was skipped
//! ... (two more in full)
//! svg2paths: warning: a zero-length stroke (a dot) was skipped: 4999997 more (art.svg: element 'wave', ...)
//! ```
//!
//! At most [`MAX_KINDS`] kinds are kept; warnings of further kinds are counted in one last line.
//! So five million identical warnings print four lines and hold a few hundred bytes.
//!
//! ```
//! use muralist::report::{Collect, Report};
//! use muralist::Warning;
//! let mut r = Collect::default();
//! for i in 0..1000 {
//!     r.warn(Warning::new(format!("p{i}"), format!("lead shortened to {i} mm")).of_kind("lead shortened"));
//! }
//! assert_eq!(r.warnings.len(), 1000);
//! assert_eq!(
//!     r.grouped.summary(),
//!     vec!["lead shortened: 997 more (p3, p4, p5, p6, p7, ...)".to_string()]
//! );
//! ```

use crate::error::Warning;
use std::collections::HashMap;

/// Warnings of one kind shown in full; later ones are counted.
pub const SHOWN: usize = 3;
/// Locations kept per kind of warning, for the summary line.
pub const FIRST_AT: usize = 5;
/// Kinds of warning kept; warnings of further kinds are only counted.
pub const MAX_KINDS: usize = 64;
/// Warnings [`Collect`] keeps one by one; later ones are only grouped.
pub const COLLECT_MAX: usize = 100_000;

/// Where a stage sends warnings and progress.
pub trait Report {
    /// Something the user should know that did not stop the work.
    fn warn(&mut self, warning: Warning);
    /// Starts a unit of work of `len` steps (e.g. one per path), described by `what`.
    fn start(&mut self, what: &str, len: u64);
    /// Advances the current unit of work by `steps`.
    fn advance(&mut self, steps: u64);
    /// Ends the current unit of work.
    fn finish(&mut self);
}

/// Warnings grouped by kind, with bounded memory (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct Grouped {
    kinds: Vec<Kind>,
    index: HashMap<String, usize>,
    /// Warnings whose kind did not fit in [`MAX_KINDS`].
    overflow: usize,
}

/// One kind of warning.
#[derive(Debug, Clone)]
struct Kind {
    key: String,
    count: usize,
    /// Locations of the warnings not shown (up to [`FIRST_AT`]).
    later_at: Vec<String>,
}

/// What [`Grouped::add`] says to do with a warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seen {
    /// One of the first [`SHOWN`] of its kind: show it.
    First,
    /// Another of a kind already shown enough: counted, shown in the summary.
    Again,
}

impl Grouped {
    /// Counts a warning; says whether it is the first of its kind.
    pub fn add(&mut self, w: &Warning) -> Seen {
        let key = w.key();
        if let Some(&k) = self.index.get(key) {
            let kind = &mut self.kinds[k];
            kind.count += 1;
            if kind.count <= SHOWN {
                return Seen::First;
            }
            if kind.later_at.len() < FIRST_AT && !w.at.is_empty() {
                kind.later_at.push(w.at.clone());
            }
            return Seen::Again;
        }
        if self.kinds.len() >= MAX_KINDS {
            self.overflow += 1;
            return Seen::Again;
        }
        self.index.insert(key.to_string(), self.kinds.len());
        self.kinds.push(Kind {
            key: key.to_string(),
            count: 1,
            later_at: Vec::new(),
        });
        Seen::First
    }

    /// All warnings counted.
    pub fn total(&self) -> usize {
        self.kinds.iter().map(|k| k.count).sum::<usize>() + self.overflow
    }

    /// How many warnings of this kind (or message) were counted.
    pub fn count(&self, key: &str) -> usize {
        self.index.get(key).map_or(0, |&k| self.kinds[k].count)
    }

    /// One line per kind seen more than [`SHOWN`] times (`KIND: N more (AT, AT, ...)`), then one
    /// for the kinds beyond [`MAX_KINDS`], in order of first appearance.
    pub fn summary(&self) -> Vec<String> {
        let mut lines = Vec::new();
        for k in self.kinds.iter().filter(|k| k.count > SHOWN) {
            let more = k.count - SHOWN;
            let mut line = format!("{}: {more} more", k.key);
            if !k.later_at.is_empty() {
                let ellipsis = if more > k.later_at.len() { ", ..." } else { "" };
                line.push_str(&format!(" ({}{ellipsis})", k.later_at.join(", ")));
            }
            lines.push(line);
        }
        if self.overflow > 0 {
            lines.push(format!(
                "{} more warning(s) of other kinds not shown (more than {MAX_KINDS} kinds)",
                self.overflow
            ));
        }
        lines
    }
}

/// A [`Report`] that keeps the warnings (the first [`COLLECT_MAX`] one by one, all of them
/// grouped) and ignores progress: for tests and for callers of the library.
#[derive(Debug, Clone, Default)]
pub struct Collect {
    /// The warnings, in order (at most [`COLLECT_MAX`]).
    pub warnings: Vec<Warning>,
    /// All warnings, grouped.
    pub grouped: Grouped,
}

impl Collect {
    /// A new, empty collector.
    pub fn new() -> Self {
        Collect::default()
    }

    /// Whether any warning's message contains `text`.
    pub fn any(&self, text: &str) -> bool {
        self.warnings.iter().any(|w| w.what.contains(text))
    }
}

impl Report for Collect {
    fn warn(&mut self, warning: Warning) {
        self.grouped.add(&warning);
        if self.warnings.len() < COLLECT_MAX {
            self.warnings.push(warning);
        }
    }
    fn start(&mut self, _what: &str, _len: u64) {}
    fn advance(&mut self, _steps: u64) {}
    fn finish(&mut self) {}
}

/// A [`Report`] that drops everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl Report for Quiet {
    fn warn(&mut self, _warning: Warning) {}
    fn start(&mut self, _what: &str, _len: u64) {}
    fn advance(&mut self, _steps: u64) {}
    fn finish(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_messages_group_without_a_kind() {
        let mut g = Grouped::default();
        for at in ["a", "b", "c"] {
            assert_eq!(g.add(&Warning::new(at, "dash dropped")), Seen::First);
        }
        assert_eq!(g.add(&Warning::new("d", "dash dropped")), Seen::Again);
        assert_eq!(g.add(&Warning::new("", "other")), Seen::First);
        assert_eq!(g.total(), 5);
        assert_eq!(g.summary(), vec!["dash dropped: 1 more (d)".to_string()]);
    }

    #[test]
    fn millions_of_warnings_keep_bounded_memory_and_a_few_lines() {
        let mut g = Grouped::default();
        for i in 0..1_000_000 {
            g.add(&Warning::new(format!("p{i}"), "x").of_kind("k"));
        }
        for i in 0..10_000 {
            g.add(&Warning::new("", format!("unique message {i}")));
        }
        assert_eq!(g.total(), 1_010_000);
        assert!(g.kinds.len() <= MAX_KINDS);
        assert!(g.kinds.iter().all(|k| k.later_at.len() <= FIRST_AT));
        let lines = g.summary();
        assert_eq!(lines[0], "k: 999997 more (p3, p4, p5, p6, p7, ...)");
        assert!(
            lines
                .last()
                .unwrap()
                .starts_with("9937 more warning(s) of other kinds"),
            "{lines:?}"
        );
        assert_eq!(lines.len(), 2);
    }

    #[test]
    fn collect_keeps_a_bounded_list() {
        let mut c = Collect::new();
        for _ in 0..COLLECT_MAX + 10 {
            c.warn(Warning::new("", "same"));
        }
        assert_eq!(c.warnings.len(), COLLECT_MAX);
        assert_eq!(c.grouped.count("same"), COLLECT_MAX + 10);
    }
}
