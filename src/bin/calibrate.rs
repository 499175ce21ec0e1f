//! `calibrate`: the camera's pose in the wall frame from a photo of the wall's ArUco markers.
//! See docs/tools/calibrate.md.

use clap::Parser;
use muralist::cli;
use muralist::error::Error;
use muralist::vision::calibrate::{self, CameraFile};
use muralist::vision::camera::Intrinsics;
use muralist::vision::gray::Gray;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Calibrate the ground camera each morning: its pose in the wall frame from one photo of \
             four or more ArUco markers (DICT_4X4_50) at measured places",
    after_help = "Example:\n  calibrate --image wall.jpg --markers markers.txt --intrinsics cam.json -o camera.json\n\n\
                  The markers file has one marker a line, `ID X Y SIZE`: its centre on the wall and the side \
                  of its black square, metres, edges along the wall's axes, upright. The intrinsics are \
                  JSON: fx, fy, cx, cy (pixels), dist (OpenCV's k1 k2 p1 p2 k3), width, height (pixels)."
)]
struct Args {
    /// The photo (PNG, JPEG or PGM), taken with the IR filter off.
    #[arg(long, value_name = "IMG")]
    image: PathBuf,
    /// The markers file: `ID X Y SIZE` a line, metres.
    #[arg(long, value_name = "FILE")]
    markers: PathBuf,
    /// The camera intrinsics (JSON).
    #[arg(long, value_name = "FILE")]
    intrinsics: PathBuf,
    /// Write camera.json here (atomically) instead of stdout.
    #[arg(short = 'o', long, value_name = "FILE")]
    output: Option<PathBuf>,
}

fn main() -> ExitCode {
    cli::main("calibrate", |cli| {
        let args: Args = cli.parse()?;
        let read_text = |p: &PathBuf| -> muralist::Result<String> {
            let name = p.display().to_string();
            String::from_utf8(cli.read_bytes(p)?)
                .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&name))
        };
        let k = Intrinsics::from_json(&read_text(&args.intrinsics)?)
            .map_err(|e| e.in_file(&args.intrinsics.display().to_string()))?;
        let markers = calibrate::parse_markers(&read_text(&args.markers)?)
            .map_err(|e| e.in_file(&args.markers.display().to_string()))?;
        let (img, _) = Gray::read(&args.image)?;
        let (cal, warnings) = calibrate::calibrate(&img, &k, &markers)
            .map_err(|e| e.in_file(&args.image.display().to_string()))?;
        cli.warn_all(&warnings);
        let file = CameraFile::from_calibration(&cal);
        for m in &cal.markers {
            cli.note(format_args!(
                "marker {}: reprojection error {:.3} px RMS, {:.3} px max",
                m.id, m.rms_px, m.max_px
            ));
        }
        let p = file.position;
        cli.note(format_args!(
            "camera at x={:.3} y={:.3} d={:.3} m, looking ({:.3}, {:.3}, {:.3}); {} markers, {:.3} px RMS",
            p[0],
            p[1],
            p[2],
            file.looking[0],
            file.looking[1],
            file.looking[2],
            cal.markers.len(),
            cal.rms_px
        ));
        cli.write_output(args.output.as_deref(), file.to_json().as_bytes())
    })
}
