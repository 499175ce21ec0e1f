//! The only code that touches stdin, stdout, stderr, progress bars, signals and exit codes.
//!
//! A planning stage's binary is one call, [`stage`]; other tools are
//! `fn main() -> ExitCode { cli::main("tool", |cli| { let args: Args = cli.parse()?; ... }) }`.
//!
//! # What the user sees
//! - Errors: `TOOL: error: FILE: WHERE: WHAT` (file and location when known), and clap's own
//!   usage errors the same way (`plan-spray: error: invalid value 'abc' for '--speed <M/S>'`),
//!   so in a pipeline the message says which tool complained. Exit 2 for bad input or usage, 1
//!   for a runtime failure, 130 when interrupted (SIGINT, SIGTERM).
//! - Warnings: `TOOL: warning: AT: WHAT`, the first of each kind as it happens, then one line per
//!   kind that came back, with its count and first locations ([`crate::report::Grouped`]).
//! - Notes and the summary: `TOOL: ...` on stderr. Stdout carries data only.
//! - Progress: an indicatif bar on stderr, drawn only when stderr is a terminal and the work has
//!   run for half a second.
//! - `--version`: `TOOL 0.1.0` for every tool.
//!
//! # Interrupts
//! [`main`] installs the SIGINT/SIGTERM handler: it deletes the temporary files of writes in
//! progress ([`crate::atomic`]) and exits 130, so an interrupted tool leaves no temporary behind
//! and never a half-written output. A tool that must finish cleanly instead (the simulator
//! writes its outputs on a signal) asks for [`Cli::stop_flag`]: the first signal then only sets
//! the flag; a second one exits as above.

use crate::atomic::{self, Batch};
use crate::doc::{self, Document};
use crate::error::{Error, Result, Warning};
use crate::plan::Stage;
use crate::report::{Grouped, Report, Seen};
use clap::{Args, Command, FromArgMatches};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Exit code after SIGINT or SIGTERM.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Input and output arguments shared by every document tool.
#[derive(clap::Args, Debug, Clone)]
pub struct InOut {
    /// Input path document (JSON); `-` reads stdin.
    #[arg(value_name = "FILE", default_value = "-")]
    pub input: PathBuf,
    /// Write the result to FILE (atomically) instead of stdout.
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// What a binary uses to talk to the user: the tool's name and its terminal reporter.
pub struct Cli {
    tool: &'static str,
    terminal: Terminal,
}

/// Runs a tool's body: installs the signal handler, prints its error, flushes its warnings and
/// chooses the exit code.
pub fn main(tool: &'static str, body: impl FnOnce(&mut Cli) -> Result<()>) -> ExitCode {
    install_signal_handler(tool);
    let mut cli = Cli {
        tool,
        terminal: Terminal::new(tool),
    };
    let result = body(&mut cli);
    cli.terminal.finish();
    cli.flush_warnings();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Error::Io { source, .. }) if source.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            stderr_line(&format!("{tool}: error: {e}"));
            ExitCode::from(e.exit_code())
        }
    }
}

/// The binary of a planning stage: parses its options (`about` and `after_help` are its help
/// text), checks them, reads the document, runs the stage, prints its warnings and summary, and
/// writes the document and the stage's other outputs all or none.
pub fn stage<S: Stage>(about: &'static str, after_help: &'static str) -> ExitCode {
    main(S::NAME, |cli| {
        // The about is set after the options are added: a flattened `Args` struct's doc comment
        // would otherwise replace it as the first line of `--help`.
        let cmd = S::Options::augment_args(InOut::augment_args(command(S::NAME)))
            .about(about)
            .long_about(None)
            .after_help(after_help);
        let m = cli.matches(cmd)?;
        let io = InOut::from_arg_matches(&m).map_err(|e| cli.clap_error(e))?;
        let opts = S::Options::from_arg_matches(&m).map_err(|e| cli.clap_error(e))?;
        S::check(&opts)?;
        // Every output checked before the input is read and the work done.
        let others = S::output_paths(&opts);
        let outputs = io.output.iter().map(|p| ("-o", p.as_path()));
        cli.check_outputs(outputs.chain(others.iter().map(|(f, p)| (*f, p.as_path()))))?;
        let doc = cli.read_document(&io)?;
        let name = input_name(&io.input);
        let (out, stats) = S::run(doc, &opts, cli.report()).map_err(|e| e.in_file(&name))?;
        let extra = S::outputs(&opts, &stats)?;
        cli.flush_warnings();
        for line in stats.to_string().lines() {
            cli.note(line);
        }
        cli.write_document_with(&io, out, extra)
    })
}

/// Writes a line on stderr, ignoring a failure: a closed stderr (`tool 2>&1 >out.json | head`
/// with `head` gone) must not stop a tool before it writes its outputs, as `eprintln!` does by
/// panicking (exit 101, the output left empty).
pub fn stderr_line(line: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}

/// A clap command named `tool`, with the version format every tool shares (`TOOL 0.1.0`).
pub fn command(tool: &'static str) -> Command {
    Command::new(tool).version(env!("CARGO_PKG_VERSION"))
}

/// The arguments after the program name, as recorded in `history`.
pub fn args() -> Vec<String> {
    std::env::args().skip(1).collect()
}

/// A display name for an input path: `<stdin>` for `-`.
pub fn input_name(path: &Path) -> String {
    if path == Path::new("-") {
        "<stdin>".to_string()
    } else {
        path.display().to_string()
    }
}

impl Cli {
    /// The tool's name.
    pub fn tool(&self) -> &str {
        self.tool
    }

    /// Parses the command line into `A` (a clap `Parser`), with this tool's name and version
    /// format. `--help` and `--version` print and exit 0; a usage error comes back as
    /// [`Error::Usage`] holding clap's message (printed `TOOL: error: ...`, exit 2).
    pub fn parse<A: clap::Parser>(&self) -> Result<A> {
        let cmd = A::command().name(self.tool).version(env!("CARGO_PKG_VERSION"));
        let m = self.matches(cmd)?;
        A::from_arg_matches(&m).map_err(|e| self.clap_error(e))
    }

    /// Every flag that takes a value takes a negative number too (`--flight-minutes -3`), so the
    /// flag's own parser says what is wrong with it rather than clap calling `-3` an unknown flag.
    /// Subcommands' flags too (`calibrate intrinsics --square -3`).
    fn matches(&self, cmd: Command) -> Result<clap::ArgMatches> {
        negative_numbers(cmd)
            .try_get_matches()
            .map_err(|e| self.clap_error(e))
    }

    fn clap_error(&self, e: clap::Error) -> Error {
        use clap::error::ErrorKind;
        match e.kind() {
            ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                let _ = e.print();
                std::process::exit(0);
            }
            _ => {
                let text = e.render().to_string();
                let text = text.strip_prefix("error: ").unwrap_or(&text);
                Error::Usage(text.trim_end().to_string())
            }
        }
    }

    /// The reporter to pass to the library: warnings grouped on stderr, progress on a terminal.
    pub fn report(&mut self) -> &mut dyn Report {
        &mut self.terminal
    }

    /// Prints a warning on stderr (grouped with others of its kind).
    pub fn warn(&mut self, w: &Warning) {
        self.terminal.warn(w.clone());
    }

    /// Prints all warnings (grouped by kind).
    pub fn warn_all(&mut self, ws: &[Warning]) {
        for w in ws {
            self.warn(w);
        }
    }

    /// Prints, for every kind of warning that came more than once, its count and first
    /// locations, and starts counting afresh.
    pub fn flush_warnings(&mut self) {
        let grouped = std::mem::take(&mut self.terminal.grouped);
        for line in grouped.summary() {
            self.terminal.print(&format!("{}: warning: {line}", self.tool));
        }
    }

    /// Prints a summary or note line on stderr.
    pub fn note(&self, line: impl std::fmt::Display) {
        self.terminal.print(&format!("{}: {line}", self.tool));
    }

    /// A flag set by the first SIGINT or SIGTERM, for a tool that stops cleanly (writes its
    /// outputs) instead of exiting at once; a second signal exits 130.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        let flag = Arc::new(AtomicBool::new(false));
        if let Ok(mut s) = STOP.lock() {
            *s = Some(flag.clone());
        }
        flag
    }

    /// For a tool that must never stop abruptly (`fly`: the drone is in the air): every SIGINT
    /// and SIGTERM only counts here, and the tool decides what each means.
    pub fn signal_counter(&self) -> Arc<AtomicU32> {
        let c = Arc::new(AtomicU32::new(0));
        if let Ok(mut s) = COUNT.lock() {
            *s = Some(c.clone());
        }
        c
    }

    /// Reads a whole input file, or stdin for `-`.
    pub fn read_bytes(&self, path: &Path) -> Result<Vec<u8>> {
        let mut buf = Vec::new();
        if path == Path::new("-") {
            std::io::stdin()
                .read_to_end(&mut buf)
                .map_err(|e| Error::read(Path::new("<stdin>"), e))?;
        } else {
            buf = std::fs::read(path).map_err(|e| Error::read(path, e))?;
        }
        Ok(buf)
    }

    /// Reads a whole input file as UTF-8 text; errors name the file.
    pub fn read_text(&self, path: &Path) -> Result<String> {
        let name = input_name(path);
        String::from_utf8(self.read_bytes(path)?)
            .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&name))
    }

    /// Reads and validates the input document; errors name the file. Flights that no longer
    /// fit the paths are dropped with a warning (see [`crate::doc::flights`]).
    pub fn read_document(&self, io: &InOut) -> Result<Document> {
        self.read_document_at(&io.input)
    }

    /// Reads and validates a document from a file or stdin (`-`), dropping stale flights with a
    /// warning (see [`crate::doc::flights`]).
    pub fn read_document_at(&self, path: &Path) -> Result<Document> {
        let (doc, stale) = self.read_document_lenient_at(path)?;
        if let Some(s) = stale {
            let name = input_name(path);
            let mut w = s.warning();
            w.at = if w.at.is_empty() {
                name
            } else {
                format!("{name}: {}", w.at)
            };
            // One warning per document read: printed at once, not grouped.
            self.terminal.print(&format!("{}: warning: {w}", self.tool));
        }
        Ok(doc)
    }

    /// Reads a document and returns the stale flights it dropped, if any, without a warning (for
    /// a tool that reports them itself, as `inspect`).
    pub fn read_document_lenient_at(
        &self,
        path: &Path,
    ) -> Result<(Document, Option<doc::flights::StaleFlights>)> {
        let name = input_name(path);
        let text = self.read_text(path)?;
        doc::read_str_lenient(&text).map_err(|e| e.in_file(&name))
    }

    /// Reads a document and refuses it when its flights no longer fit the paths (exit 2), for a
    /// tool that flies them.
    pub fn read_document_strict_at(&self, path: &Path) -> Result<Document> {
        let name = input_name(path);
        let text = self.read_text(path)?;
        doc::read_str(&text).map_err(|e| e.in_file(&name))
    }

    /// Writes bytes to `-o FILE` atomically, or to stdout.
    pub fn write_output(&self, output: Option<&Path>, bytes: &[u8]) -> Result<()> {
        self.write_outputs(output, bytes, Vec::new())
    }

    /// Writes `main` to `-o FILE` (or stdout) and every `(file, bytes)` of `others`, all or none:
    /// the files are written to temporaries first and renamed into place only once the main
    /// output (stdout included) is written.
    pub fn write_outputs(
        &self,
        output: Option<&Path>,
        main: &[u8],
        others: Vec<(PathBuf, Vec<u8>)>,
    ) -> Result<()> {
        let mut batch = Batch::new();
        for (path, bytes) in &others {
            batch.add(path, bytes)?;
        }
        match output {
            Some(p) if p != Path::new("-") => batch.add(p, main)?,
            _ => {
                let mut out = std::io::stdout().lock();
                out.write_all(main)
                    .and_then(|()| out.flush())
                    .map_err(|e| Error::io(Path::new("<stdout>"), e))?;
            }
        }
        batch.commit()
    }

    /// Appends this tool's history entry and writes the document.
    pub fn write_document(&self, io: &InOut, doc: Document) -> Result<()> {
        self.write_document_with(io, doc, Vec::new())
    }

    /// Appends this tool's history entry and writes the document and `others`, all or none.
    /// Coordinates are rounded to 0.1 mm ([`Document::round_coordinates`]).
    pub fn write_document_with(
        &self,
        io: &InOut,
        mut doc: Document,
        others: Vec<(PathBuf, Vec<u8>)>,
    ) -> Result<()> {
        doc.push_history(self.tool, args());
        doc.round_coordinates();
        self.write_outputs(io.output.as_deref(), doc::write_string(&doc).as_bytes(), others)
    }

    /// Checks that every output path can be written before a long run: its directory exists and
    /// it is not itself a directory. Errors name the flag.
    pub fn check_outputs<'a>(&self, outputs: impl IntoIterator<Item = (&'a str, &'a Path)>) -> Result<()> {
        for (flag, p) in outputs {
            if p == Path::new("-") {
                continue;
            }
            if p.is_dir() {
                return Err(Error::Usage(format!("{flag} {}: is a directory", p.display())));
            }
            let dir = match p.parent() {
                Some(d) if !d.as_os_str().is_empty() => d,
                _ => Path::new("."),
            };
            if !dir.is_dir() {
                return Err(Error::Usage(format!(
                    "{flag} {}: the directory {} does not exist",
                    p.display(),
                    dir.display()
                )));
            }
        }
        Ok(())
    }
}

/// `cmd` with every flag that takes a value, its subcommands' too, taking a negative number.
fn negative_numbers(cmd: Command) -> Command {
    cmd.mut_args(|a| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    })
    .mut_subcommands(negative_numbers)
}

/// The terminal [`Report`]: warnings grouped on stderr, a progress bar when stderr is a terminal.
struct Terminal {
    tool: &'static str,
    grouped: Grouped,
    bar: Option<(ProgressBar, Instant, bool)>,
    tty: bool,
}

/// How long work runs before its progress bar appears.
const BAR_AFTER: Duration = Duration::from_millis(500);

impl Terminal {
    fn new(tool: &'static str) -> Self {
        Terminal {
            tool,
            grouped: Grouped::default(),
            bar: None,
            tty: std::io::stderr().is_terminal(),
        }
    }

    /// Prints a line on stderr, above the progress bar if one is drawn.
    fn print(&self, line: &str) {
        match &self.bar {
            Some((bar, _, true)) => bar.suspend(|| stderr_line(line)),
            _ => stderr_line(line),
        }
    }
}

impl Report for Terminal {
    fn warn(&mut self, w: Warning) {
        if self.grouped.add(&w) == Seen::First {
            self.print(&format!("{}: warning: {w}", self.tool));
        }
    }

    fn start(&mut self, what: &str, len: u64) {
        self.finish();
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{prefix}: {msg} [{bar:30}] {pos}/{len} ({eta})")
                .expect("the template is valid")
                .progress_chars("=> "),
        );
        bar.set_prefix(self.tool.to_string());
        bar.set_message(what.to_string());
        self.bar = Some((bar, Instant::now(), false));
    }

    fn advance(&mut self, steps: u64) {
        if let Some((bar, started, shown)) = &mut self.bar {
            bar.inc(steps);
            if !*shown && self.tty && started.elapsed() >= BAR_AFTER {
                bar.set_draw_target(ProgressDrawTarget::stderr());
                *shown = true;
            }
        }
    }

    fn finish(&mut self) {
        if let Some((bar, _, _)) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// The flag of a tool that stops cleanly on the first signal ([`Cli::stop_flag`]).
static STOP: Mutex<Option<Arc<AtomicBool>>> = Mutex::new(None);
/// Signals received.
static SIGNALS: AtomicU8 = AtomicU8::new(0);
/// The counter of a tool that handles every signal itself ([`Cli::signal_counter`]).
static COUNT: Mutex<Option<Arc<AtomicU32>>> = Mutex::new(None);

fn install_signal_handler(tool: &'static str) {
    // Fails only when a handler is already installed (a second `main` in one process, as in a
    // test): that one does the same.
    let _ = ctrlc::set_handler(move || {
        if let Ok(c) = COUNT.lock()
            && let Some(c) = c.as_ref()
        {
            c.fetch_add(1, Ordering::SeqCst);
            return;
        }
        let n = SIGNALS.fetch_add(1, Ordering::SeqCst);
        if n == 0
            && let Ok(s) = STOP.lock()
            && let Some(flag) = s.as_ref()
        {
            flag.store(true, Ordering::SeqCst);
            return;
        }
        atomic::remove_temporaries();
        stderr_line(&format!("{tool}: interrupted"));
        std::process::exit(i32::from(EXIT_INTERRUPTED));
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_checks_name_the_flag() {
        let cli = Cli {
            tool: "t",
            terminal: Terminal::new("t"),
        };
        let dir = tempfile::tempdir().unwrap();
        let e = cli.check_outputs([("--trace", dir.path())]).unwrap_err();
        assert!(e.to_string().starts_with("--trace ") && e.to_string().ends_with("is a directory"));
        let missing = dir.path().join("no/such/file.json");
        let e = cli
            .check_outputs([("--paint-log", missing.as_path())])
            .unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        cli.check_outputs([("-o", dir.path().join("ok.json").as_path())])
            .unwrap();
    }
}
