//! The files a `sim` run writes when it ends: paint log, trace, wall image and summary.
//!
//! [`Outputs::check`] runs before the flight so that a bad folder, resolution or frame does
//! not cost one; [`write()`] writes each file atomically after it.

use super::Sim;
use crate::atomic::Batch;
use crate::doc::{Color, Document};
use crate::error::{Error, Result};
use std::path::PathBuf;

/// Where the outputs go and how the wall image is framed.
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// The paint log (JSON Lines), `--paint-log`.
    pub paint_log: Option<PathBuf>,
    /// The true trajectory (JSON Lines), `--trace`.
    pub trace: Option<PathBuf>,
    /// The painted wall as a PNG, `--wall-png`.
    pub wall_png: Option<PathBuf>,
    /// The exit summary as JSON, `--summary-json`.
    pub summary_json: Option<PathBuf>,
    /// Resolution of the wall image, pixels per metre, `--px-per-m`.
    pub px_per_m: f64,
    /// Part of the wall in the image, `[x0, y0, x1, y1]` m, `--wall-bounds` (default: the plan's
    /// paths, else the paint, with 0.25 m all round).
    pub wall_bounds: Option<[f64; 4]>,
    /// A path document whose wall colour and extent frame the image, `--plan`.
    pub plan: Option<Document>,
}

impl Outputs {
    /// Refuses an output whose folder does not exist, a resolution that is not above zero and
    /// empty wall bounds.
    pub fn check(&self) -> Result<()> {
        for (flag, p) in [
            ("paint-log", &self.paint_log),
            ("trace", &self.trace),
            ("wall-png", &self.wall_png),
            ("summary-json", &self.summary_json),
        ] {
            if let Some(p) = p {
                if p.is_dir() {
                    return Err(Error::Usage(format!("--{flag} {}: is a directory", p.display())));
                }
                let dir = p.parent().filter(|d| !d.as_os_str().is_empty());
                if dir.is_some_and(|d| !d.is_dir()) {
                    return Err(Error::Usage(format!(
                        "--{flag} {}: the folder does not exist",
                        p.display()
                    )));
                }
            }
        }
        super::flags::positive(self.px_per_m, "px-per-m")?;
        if let Some(v) = self.wall_bounds
            && !(v[2] > v[0] && v[3] > v[1])
        {
            return Err(Error::Usage("--wall-bounds: expected X0 < X1 and Y0 < Y1".into()));
        }
        Ok(())
    }

    /// The wall image's frame, `[x0, y0, x1, y1]` m: the bounds given, else the plan's paths,
    /// else the paint, else the unit square, with 0.25 m all round.
    pub fn frame(&self, sim: &Sim) -> [f64; 4] {
        match self.wall_bounds {
            Some(b) => b,
            None => {
                let b = self
                    .plan
                    .as_ref()
                    .and_then(|d| d.bounds())
                    .or_else(|| sim.wall.bounds());
                let b = b.unwrap_or([0.0, 0.0, 1.0, 1.0]);
                [b[0] - 0.25, b[1] - 0.25, b[2] + 0.25, b[3] + 0.25]
            }
        }
    }
}

/// Writes each output that `out` names from the finished `sim`, all or none (the wall image is
/// drawn before any file appears).
pub fn write(out: &Outputs, sim: &Sim) -> Result<()> {
    let mut batch = Batch::new();
    if let Some(p) = &out.paint_log {
        batch.add(p, super::paint::write_log(sim.paint_log()).as_bytes())?;
    }
    if let Some(p) = &out.trace {
        batch.add(p, sim.trace_jsonl().as_bytes())?;
    }
    if let Some(p) = &out.wall_png {
        let background = out
            .plan
            .as_ref()
            .and_then(|d| d.wall.as_ref())
            .and_then(|w| w.background)
            .unwrap_or(Color([255, 255, 255]));
        batch.add(p, &sim.wall.png(out.frame(sim), out.px_per_m, background)?)?;
    }
    if let Some(p) = &out.summary_json {
        let json = serde_json::to_string_pretty(&sim.summary()).expect("the summary serialises");
        batch.add(p, format!("{json}\n").as_bytes())?;
    }
    batch.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn usage(r: Result<()>) -> String {
        match r {
            Err(Error::Usage(m)) => m,
            other => panic!("expected a usage error, got {other:?}"),
        }
    }

    fn ok() -> Outputs {
        Outputs {
            px_per_m: 200.0,
            ..Outputs::default()
        }
    }

    #[test]
    fn output_folders_must_exist() {
        let dir = tempfile::tempdir().unwrap();
        let good = Outputs {
            paint_log: Some(dir.path().join("paint.jsonl")),
            trace: Some("trace.jsonl".into()),
            ..ok()
        };
        good.check().unwrap();
        let p = PathBuf::from("/nonexistent-muralist-dir/trace.jsonl");
        assert_eq!(
            usage(
                Outputs {
                    trace: Some(p),
                    ..ok()
                }
                .check()
            ),
            "--trace /nonexistent-muralist-dir/trace.jsonl: the folder does not exist"
        );
    }

    #[test]
    fn the_wall_image_wants_a_resolution_and_non_empty_bounds() {
        assert_eq!(
            usage(
                Outputs {
                    px_per_m: 0.0,
                    ..ok()
                }
                .check()
            ),
            "--px-per-m must be a number > 0, not 0"
        );
        Outputs {
            wall_bounds: Some([0.0, 0.0, 2.0, 1.0]),
            ..ok()
        }
        .check()
        .unwrap();
        for b in [[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 1.0, 2.0, 1.0]] {
            assert_eq!(
                usage(
                    Outputs {
                        wall_bounds: Some(b),
                        ..ok()
                    }
                    .check()
                ),
                "--wall-bounds: expected X0 < X1 and Y0 < Y1"
            );
        }
    }

    #[test]
    fn the_frame_is_the_bounds_given_or_the_paint_with_a_margin() {
        let sim = Sim::new(crate::sim::Config::default());
        let given = Outputs {
            wall_bounds: Some([0.0, 0.0, 2.0, 1.0]),
            ..ok()
        };
        assert_eq!(given.frame(&sim), [0.0, 0.0, 2.0, 1.0]);
        assert_eq!(
            ok().frame(&sim),
            [-0.25, -0.25, 1.25, 1.25],
            "nothing painted: unit square"
        );
    }
}
