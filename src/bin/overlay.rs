//! `overlay`: the plan and the paint log reprojected through the calibrated camera onto a photo
//! of the wall, as a PNG for the crew. See docs/tools/overlay.md.

use clap::Parser;
use muralist::atomic::write_atomic;
use muralist::cli;
use muralist::error::Error;
use muralist::render::preview;
use muralist::vision::calibrate::CameraFile;
use muralist::vision::overlay::{self, Options};
use std::path::PathBuf;
use std::process::ExitCode;

/// The library's defaults, the one place they are written.
fn d() -> muralist::vision::overlay::Options {
    muralist::vision::overlay::Options::default()
}

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Draw the plan (path indices and ids, arc-length ticks) and the paint log over a camera photo \
             of the wall, so the crew can point at a wrong segment and write the eraser's `PATH FROM TO`",
    after_help = "Example:\n  overlay --camera camera.json --photo wall.jpg --plan plan.json --paint-log paint.jsonl -o overlay.png\n\n\
                  Cyan: the plan, a tick every --ticks metres along each path (labelled at whole metres), \
                  `INDEX ID` at each path's start. Magenta: the paint as logged."
)]
struct Args {
    /// The calibrated camera (camera.json from `calibrate`).
    #[arg(long, value_name = "FILE")]
    camera: PathBuf,
    /// The photo of the wall (PNG or JPEG), from that camera.
    #[arg(long, value_name = "IMG")]
    photo: PathBuf,
    /// The plan (path document); `-` reads stdin.
    #[arg(long, value_name = "FILE")]
    plan: PathBuf,
    /// The paint log (JSON Lines, as `sim` writes it).
    #[arg(long, value_name = "FILE")]
    paint_log: Option<PathBuf>,
    /// Only paths with these indices, `A..B` (B excluded).
    #[arg(long, value_name = "A..B", value_parser = muralist::args::range)]
    paths: Option<std::ops::Range<usize>>,
    /// Arc length between ticks along each path, metres (0: none).
    #[arg(long, value_name = "M", default_value_t = d().ticks, value_parser = muralist::args::non_negative_metres)]
    ticks: f64,
    /// Label font size, pixels.
    #[arg(long, value_name = "PX", default_value_t = d().label_px, value_parser = muralist::args::non_negative)]
    label_size: f64,
    /// Line width, pixels.
    #[arg(long, value_name = "PX", default_value_t = d().line_px, value_parser = muralist::args::non_negative)]
    line_width: f64,
    /// The PNG to write (atomically).
    #[arg(short = 'o', long, value_name = "FILE")]
    output: PathBuf,
}

fn main() -> ExitCode {
    cli::main("overlay", |cli| {
        let args: Args = cli.parse()?;
        let cam_name = args.camera.display().to_string();
        let text = String::from_utf8(cli.read_bytes(&args.camera)?)
            .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&cam_name))?;
        let camera = CameraFile::from_json(&text)
            .map_err(|e| e.in_file(&cam_name))?
            .camera();
        let doc = cli.read_document_at(&args.plan)?;
        let paint = match &args.paint_log {
            Some(p) => {
                let name = p.display().to_string();
                let text = String::from_utf8(cli.read_bytes(p)?)
                    .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&name))?;
                muralist::doc::paint_log::read_log(&text).map_err(|e| e.in_file(&name))?
            }
            None => Vec::new(),
        };
        let photo = cli.read_bytes(&args.photo)?;
        let photo_name = args.photo.display().to_string();
        let (pw, ph) = image::ImageReader::new(std::io::Cursor::new(&photo))
            .with_guessed_format()
            .ok()
            .and_then(|r| r.into_dimensions().ok())
            .ok_or_else(|| Error::invalid("", "not a PNG or JPEG photo").in_file(&photo_name))?;
        if (pw, ph) != (camera.k.width, camera.k.height) {
            return Err(Error::invalid(
                "",
                format!(
                    "the photo is {pw}x{ph} pixels but the camera is calibrated for {}x{}",
                    camera.k.width, camera.k.height
                ),
            )
            .in_file(&photo_name));
        }
        if let Some(r) = &args.paths
            && r.start >= doc.paths.len()
        {
            return Err(Error::Usage(format!(
                "--paths {}..{}: the plan has {} paths",
                r.start,
                r.end,
                doc.paths.len()
            )));
        }
        let opts = Options {
            paths: args.paths.clone(),
            ticks: args.ticks,
            label_px: args.label_size,
            line_px: args.line_width,
            ..Options::default()
        };
        let (svg, drawn) = overlay::svg(&doc, &paint, &camera, &opts)?;
        let (png, warnings) = overlay::compose(&photo, &photo_name, &svg, preview::system_fonts())?;
        cli.warn_all(&warnings);
        write_atomic(&args.output, &png)?;
        cli.note(format_args!(
            "{} paths drawn ({} outside the photo), {} paint samples; {}",
            drawn.paths,
            drawn.outside,
            drawn.paint_samples,
            args.output.display()
        ));
        Ok(())
    })
}
