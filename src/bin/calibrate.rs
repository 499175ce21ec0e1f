//! `calibrate`: the camera's pose in the wall frame from a photo of the wall's ArUco markers;
//! `calibrate intrinsics`: the lens's intrinsics from chessboard photos. See docs/tools/calibrate.md.

use clap::{Parser, Subcommand};
use muralist::cli;
use muralist::error::Error;
use muralist::vision::calibrate::{self, CameraFile};
use muralist::vision::camera::Intrinsics;
use muralist::vision::chessboard::{self, Board};
use muralist::vision::gray::Gray;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    version,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    about = "Calibrate the ground camera each morning: its pose in the wall frame from one photo of \
             four or more ArUco markers (DICT_4X4_50) at measured places",
    after_help = "Example:\n  calibrate --image wall.jpg --markers markers.txt --intrinsics cam.json -o camera.json\n\n\
                  The markers file has one marker a line, `ID X Y SIZE`: its centre on the wall and the side \
                  of its black square, metres, edges along the wall's axes, upright. The intrinsics are \
                  JSON: fx, fy, cx, cy (pixels), dist (OpenCV's k1 k2 p1 p2 k3), width, height (pixels); \
                  `calibrate intrinsics` makes them from chessboard photos."
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// The photo (PNG, JPEG or PGM), taken with the IR filter off.
    #[arg(long, value_name = "IMG", required = true)]
    image: Option<PathBuf>,
    /// The markers file: `ID X Y SIZE` a line, metres.
    #[arg(long, value_name = "FILE", required = true)]
    markers: Option<PathBuf>,
    /// The camera intrinsics (JSON).
    #[arg(long, value_name = "FILE", required = true)]
    intrinsics: Option<PathBuf>,
    /// Write camera.json here (atomically) instead of stdout.
    #[arg(short = 'o', long, value_name = "FILE")]
    output: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The lens's intrinsics (the JSON `--intrinsics` reads) from photos of a chessboard.
    #[command(
        after_help = "Example:\n  calibrate intrinsics --board 9x6 board/*.png -o cam.json\n\n\
                      Print a chessboard, glue it flat, and take 10-20 photos with the camera and \
                      lens (focus, zoom, resolution) that will track: the whole board in each, tilted \
                      20-45 degrees in different directions, near the image's corners and edges too."
    )]
    Intrinsics(IntrinsicsArgs),
}

#[derive(clap::Args, Debug)]
struct IntrinsicsArgs {
    /// The chessboard photos (PNG, JPEG or PGM), one view each, all the same size.
    #[arg(value_name = "PHOTO", required = true)]
    photos: Vec<PathBuf>,
    /// The board's inner corners, COLSxROWS (OpenCV's pattern size: a board of 10x7 squares is 9x6).
    #[arg(long, value_name = "COLSxROWS", value_parser = Board::parse_size)]
    board: (usize, usize),
    /// The side of a square, metres (or with a unit: 25mm; only the reported board distances
    /// depend on it).
    #[arg(long, value_name = "M", default_value_t = 0.025, value_parser = muralist::args::positive_metres)]
    square: f64,
    /// Write the intrinsics JSON here (atomically) instead of stdout.
    #[arg(short = 'o', long, value_name = "FILE")]
    output: Option<PathBuf>,
}

fn run_intrinsics(cli: &mut cli::Cli, args: IntrinsicsArgs) -> muralist::Result<()> {
    let board = Board {
        cols: args.board.0,
        rows: args.board.1,
        square: args.square,
    };
    let names: Vec<String> = args.photos.iter().map(|p| p.display().to_string()).collect();
    let (fit, warnings) = chessboard::from_photos(&board, &names, |i| Ok(Gray::read(&args.photos[i])?.0))?;
    cli.warn_all(&warnings);
    for (v, n) in fit.views.iter().zip(&names) {
        cli.note(format_args!(
            "{n}: reprojection error {:.3} px RMS, {:.3} px max; board {:.3} m away",
            v.rms_px,
            v.max_px,
            chessboard::middle_distance(&v.pose, &board)
        ));
    }
    let k = &fit.k;
    cli.note(format_args!(
        "fx={:.2} fy={:.2} cx={:.2} cy={:.2} px, dist {:?}; {} views, {:.3} px RMS",
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        k.dist.iter().map(|d| (d * 1e6).round() / 1e6).collect::<Vec<_>>(),
        fit.views.len(),
        fit.rms_px
    ));
    cli.write_output(args.output.as_deref(), fit.to_json(&names, &board).as_bytes())
}

fn main() -> ExitCode {
    cli::main("calibrate", |cli| {
        let args: Args = cli.parse()?;
        if let Some(Command::Intrinsics(a)) = args.command {
            return run_intrinsics(cli, a);
        }
        let need =
            |p: Option<PathBuf>, flag: &str| p.ok_or_else(|| Error::Usage(format!("{flag} is required")));
        let (image, markers, intrinsics) = (
            need(args.image, "--image")?,
            need(args.markers, "--markers")?,
            need(args.intrinsics, "--intrinsics")?,
        );
        let read_text = |p: &PathBuf| -> muralist::Result<String> {
            let name = p.display().to_string();
            String::from_utf8(cli.read_bytes(p)?)
                .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&name))
        };
        let k = Intrinsics::from_json(&read_text(&intrinsics)?)
            .map_err(|e| e.in_file(&intrinsics.display().to_string()))?;
        let markers = calibrate::parse_markers(&read_text(&markers)?)
            .map_err(|e| e.in_file(&markers.display().to_string()))?;
        let (img, _) = Gray::read(&image)?;
        let (cal, warnings) =
            calibrate::calibrate(&img, &k, &markers).map_err(|e| e.in_file(&image.display().to_string()))?;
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
