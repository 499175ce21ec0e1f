//! The one error type of the library, and the exit codes the binaries derive from it.
//!
//! | variant            | meaning                                   | exit code |
//! |--------------------|-------------------------------------------|-----------|
//! | [`Error::Invalid`] | bad input: a document, SVG or list is wrong | 2        |
//! | [`Error::Usage`]   | bad arguments                              | 2        |
//! | [`Error::Read`]    | an input file cannot be read (missing, a folder, no permission) | 2 |
//! | [`Error::Io`]      | writing a file failed                      | 1        |
//! | [`Error::Runtime`] | anything else that failed while running    | 1        |
//!
//! An input the user named that cannot be read is bad input, as a wrong document is: the user
//! must fix the command line (ripgrep exits 2 the same way; coreutils' 1 is for their "some file
//! failed" alone). A write that fails (disk full, a folder that vanished) is a runtime failure.
//!
//! Messages are lowercase and name where the problem is: a file, a JSON location such as
//! `paths[3].points[1]`, a line number, or a path id. The binaries print them as
//! `TOOL: FILE: WHERE: WHAT`.

use std::fmt;
use std::path::Path;

/// Result with the library's error.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in muralist.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The input is wrong: the user must fix the file.
    #[error("{}", located(file, at, what))]
    Invalid {
        /// The file (or `<stdin>`) the input came from, when known.
        file: Option<String>,
        /// Where in the input: a JSON location, `line 12`, a path id; empty when it is the whole input.
        at: String,
        /// What is wrong.
        what: String,
    },
    /// The arguments are wrong.
    #[error("{0}")]
    Usage(String),
    /// An input file could not be read: the user named a file that is missing, a folder, or not
    /// readable.
    #[error("{file}: {}", io_message(source))]
    Read {
        /// The file concerned (`<stdin>` for standard input).
        file: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file could not be written (or, after it was opened, read).
    #[error("{file}: {}", io_message(source))]
    Io {
        /// The file concerned.
        file: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A failure while running that is not the input's fault.
    #[error("{0}")]
    Runtime(String),
}

/// The operating system's message, without the temporary file's name that `tempfile` appends
/// (` at path "/dir/.muralist-x1y2"`): the user named the target file, not that one.
fn io_message(e: &std::io::Error) -> String {
    let msg = e.to_string();
    match msg.find(" at path \"") {
        Some(i) if msg[i..].contains(".muralist-") => msg[..i].to_string(),
        _ => msg,
    }
}

fn located(file: &Option<String>, at: &str, what: &str) -> String {
    let mut s = String::new();
    if let Some(f) = file {
        s.push_str(f);
        s.push_str(": ");
    }
    if !at.is_empty() {
        s.push_str(at);
        s.push_str(": ");
    }
    s.push_str(what);
    s
}

impl Error {
    /// Bad input at a location (no file yet: [`Error::in_file`] adds it).
    pub fn invalid(at: impl Into<String>, what: impl fmt::Display) -> Self {
        Error::Invalid {
            file: None,
            at: at.into(),
            what: what.to_string(),
        }
    }

    /// An I/O error on a file.
    pub fn io(file: &Path, source: std::io::Error) -> Self {
        Error::Io {
            file: file.display().to_string(),
            source,
        }
    }

    /// An input file that cannot be read (see [`Error::Read`]).
    pub fn read(file: &Path, source: std::io::Error) -> Self {
        Error::Read {
            file: file.display().to_string(),
            source,
        }
    }

    /// Names the input file of an [`Error::Invalid`] that does not name one yet.
    pub fn in_file(self, name: &str) -> Self {
        match self {
            Error::Invalid { file: None, at, what } => Error::Invalid {
                file: Some(name.to_string()),
                at,
                what,
            },
            other => other,
        }
    }

    /// The process exit code for this error: 2 for bad input or usage, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Invalid { .. } | Error::Usage(_) | Error::Read { .. } => 2,
            Error::Io { .. } | Error::Runtime(_) => 1,
        }
    }
}

/// A warning: something the user should know that did not stop the tool.
///
/// Warnings of one *kind* are grouped by the reporter ([`crate::report`]): the first is printed
/// in full, the rest are counted, and one line at the end gives their number and first locations.
/// The kind is [`Warning::kind`] when set, else the message itself, so identical messages group
/// without help; a warning whose message carries numbers of its own (`shortened from 0.300 m to
/// 0.120 m`) should say its kind with [`Warning::of_kind`].
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// Where: a path id, an SVG element id, a line; may be empty.
    pub at: String,
    /// What happened.
    pub what: String,
    /// What kind of warning this is, for grouping (a short phrase, e.g. `lead shortened at the
    /// flyable area's edge`); `None` groups by the message.
    pub kind: Option<String>,
}

impl Warning {
    /// A warning at a location.
    pub fn new(at: impl Into<String>, what: impl fmt::Display) -> Self {
        Warning {
            at: at.into(),
            what: what.to_string(),
            kind: None,
        }
    }

    /// The same warning, grouped under `kind`.
    pub fn of_kind(mut self, kind: impl Into<String>) -> Self {
        self.kind = Some(kind.into());
        self
    }

    /// The grouping key: the kind, else the message.
    pub fn key(&self) -> &str {
        self.kind.as_deref().unwrap_or(&self.what)
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.at.is_empty() {
            write!(f, "{}", self.what)
        } else {
            write!(f, "{}: {}", self.at, self.what)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_names_file_location_and_problem() {
        let e = Error::invalid("paths[3].points[1]", "x is not finite").in_file("art.json");
        assert_eq!(e.to_string(), "art.json: paths[3].points[1]: x is not finite");
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn in_file_keeps_an_existing_file_name() {
        let e = Error::invalid("", "empty").in_file("a.json").in_file("b.json");
        assert_eq!(e.to_string(), "a.json: empty");
    }

    #[test]
    fn an_unreadable_input_is_bad_input_and_a_failed_write_a_runtime_failure() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("plan.json");
        let e = Error::read(&missing, std::fs::read(&missing).unwrap_err());
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().starts_with(&format!("{}: ", missing.display())));
        let e = Error::io(&missing, std::io::Error::other("disk full"));
        assert_eq!(e.exit_code(), 1);
    }

    #[test]
    fn runtime_failures_exit_1() {
        assert_eq!(Error::Runtime("link lost".into()).exit_code(), 1);
    }

    #[test]
    fn io_errors_name_the_target_not_the_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("missing/plan.json");
        let e = crate::atomic::write_atomic(&target, b"{}").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with(&format!("{}: ", target.display())), "{msg}");
        assert!(!msg.contains(".muralist-"), "{msg}");
        assert_eq!(e.exit_code(), 1);
    }
}
