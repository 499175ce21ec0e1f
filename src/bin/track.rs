//! `track`: the ground station's IR-LED tracker. Replays (or follows) a folder of frames, or reads
//! a V4L2 camera, and prints one fix a line; live, signs each fix and sends it to `fly` over UDP
//! and a serial radio.
//! See docs/tools/track.md.

use clap::Parser;
use muralist::cli;
use muralist::error::{Error, Warning};
use muralist::fixlink::{self, Key, Kind, Signer, Verifier};
use muralist::mav::Address;
use muralist::vision::calibrate::CameraFile;
use muralist::vision::capture::{Camera, Folder, FrameSource, Stream};
use muralist::vision::track::{Pattern, Tracker, TrackerConfig};
use std::io::Write;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The library's defaults, the one place they are written.
fn d() -> TrackerConfig {
    TrackerConfig::default()
}

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Track the drone's three IR LEDs in camera frames: one fix a line (JSON: t, x, y, quality) \
             on stdout, and signed fixes to fly over UDP and a serial radio",
    after_help = "Examples:\n  track --camera camera.json --frames rec/ --standoff 0.45 > fixes.jsonl\n  \
                  track --camera camera.json --device /dev/video0 --send 127.0.0.1:14600 --key fix.key\n  \
                  track --camera camera.json --frames-socket sensors/camera.sock\n  \
                  ffmpeg -i ir.mp4 -f image2pipe -c:v pgm -pix_fmt gray - | track --camera camera.json --frames-stream - --fps 60\n  \
                  track --camera camera.json --frames /run/cam --watch 5 --send 127.0.0.1:14600 --key fix.key\n\n\
                  Frames are PNG or PGM files named in time order; a PGM's `# t=SECONDS` comment is its \
                  capture time, otherwise frame i is at i / --fps. A V4L2 camera (--device) is read at the \
                  camera file's size in GREY, Y16, YUYV or UYVY, each frame timed as it arrives."
)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["frames", "frames_socket", "frames_stream", "device"]))]
struct Args {
    /// The calibrated camera (camera.json from `calibrate`).
    #[arg(long, value_name = "FILE")]
    camera: PathBuf,
    /// Folder of frames (PNG or PGM), named in time order.
    #[arg(long, value_name = "DIR")]
    frames: Option<PathBuf>,
    /// A Unix socket streaming PGM frames (`sim --camera-socket`: SENSORS_DIR/camera.sock).
    #[arg(long, value_name = "PATH")]
    frames_socket: Option<PathBuf>,
    /// A recorded stream of PGM frames, a file or `-` for stdin (a video through `ffmpeg -i
    /// VIDEO -f image2pipe -c:v pgm -pix_fmt gray -`); frames without a `# t=` time at --fps.
    #[arg(long, value_name = "FILE")]
    frames_stream: Option<PathBuf>,
    /// A V4L2 camera to read live, e.g. /dev/video0.
    #[arg(long, value_name = "DEVICE")]
    device: Option<PathBuf>,
    /// The drone's distance from the wall, metres (until fly sends its measurement).
    #[arg(long, value_name = "M", default_value_t = d().standoff, value_parser = muralist::args::positive_metres)]
    standoff: f64,
    /// Frame rate for frames without a capture time, and asked of a --device, Hz.
    #[arg(long, value_name = "HZ", default_value = "60", value_parser = muralist::args::positive)]
    fps: f64,
    /// Grey level (0-255) at or above which a pixel is an LED candidate.
    #[arg(long, value_name = "N", default_value_t = d().threshold)]
    threshold: u8,
    /// Distance between neighbouring LEDs, metres.
    #[arg(long, value_name = "M", default_value_t = d().pattern.spacing, value_parser = muralist::args::positive_metres)]
    spacing: f64,
    /// The middle LED's offset from the drone's reference point, X,Y,D metres (wall frame, the
    /// drone facing the wall); a fix is the reference point.
    #[arg(long, value_name = "X,Y,D", value_parser = muralist::args::Numbers::<3>, default_value = muralist::args::list(&d().led_offset))]
    led_offset: [f64; 3],
    /// Margin of the region of interest around the last fix, pixels.
    #[arg(long, value_name = "PX", default_value_t = d().roi_margin, value_parser = muralist::args::positive)]
    roi_margin: f64,
    /// The LEDs flash on alternate frames: track on each frame minus the previous one.
    #[arg(long)]
    differencing: bool,
    /// Grey level of a difference frame at or above which a pixel is a candidate.
    #[arg(long, value_name = "N", default_value_t = d().diff_threshold)]
    diff_threshold: u8,
    /// Follow the folder as frames arrive; stop after this many seconds without a new one, s
    /// (a --device or --frames-socket: 5 unless given; a --frames-stream ends where it does).
    #[arg(long, value_name = "S", value_parser = muralist::args::seconds)]
    watch: Option<f64>,
    /// Send signed fixes to fly at this UDP address, HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    send: Option<String>,
    /// Also send signed fixes to the backup radio on this serial port.
    #[arg(long, value_name = "DEVICE")]
    serial: Option<String>,
    /// Speed of the serial port, baud.
    #[arg(long, value_name = "BAUD", default_value_t = muralist::fixlink::BACKUP_BAUD)]
    serial_baud: u32,
    /// The shared key file (at least 32 bytes, raw or hex) that signs the fixes.
    #[arg(long, value_name = "FILE")]
    key: Option<PathBuf>,
    /// Allow --send to a non-loopback address.
    #[arg(long)]
    allow_remote: bool,
}

struct Links {
    signer: Signer,
    verifier: Verifier,
    udp: Option<(UdpSocket, std::net::SocketAddr)>,
    serial: Option<Box<dyn serialport::SerialPort>>,
    sent: u64,
    send_errors: u64,
}

fn main() -> ExitCode {
    cli::main("track", |cli| {
        let args: Args = cli.parse()?;
        for (flag, v) in [
            ("standoff", args.standoff),
            ("fps", args.fps),
            ("spacing", args.spacing),
            ("roi-margin", args.roi_margin),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Usage(format!("--{flag} must be a number > 0, not {v}")));
            }
        }
        if args.watch.is_some_and(|w| !(w.is_finite() && w > 0.0)) {
            return Err(Error::Usage("--watch must be a number of seconds > 0".into()));
        }
        let cam_name = args.camera.display().to_string();
        let text = String::from_utf8(cli.read_bytes(&args.camera)?)
            .map_err(|_| Error::invalid("", "not UTF-8 text").in_file(&cam_name))?;
        let camera = CameraFile::from_json(&text)
            .map_err(|e| e.in_file(&cam_name))?
            .camera();
        let mut links = if args.send.is_some() || args.serial.is_some() {
            let key_path = args.key.as_ref().ok_or_else(|| {
                Error::Usage("--send and --serial need --key FILE (the shared secret)".into())
            })?;
            let (key, warning) = Key::from_file(key_path)?;
            if let Some(w) = warning {
                cli.warn(&w);
            }
            let udp = match &args.send {
                Some(a) => {
                    let addr = Address::parse(&format!("udpout:{a}"))?;
                    addr.check_loopback(args.allow_remote)?;
                    let dest = addr.socket_addr()?;
                    let bind = if dest.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
                    let sock = UdpSocket::bind(bind)
                        .map_err(|e| Error::Runtime(format!("cannot open a UDP socket: {e}")))?;
                    sock.set_nonblocking(true)
                        .map_err(|e| Error::Runtime(format!("UDP socket: {e}")))?;
                    Some((sock, dest))
                }
                None => None,
            };
            let serial = match &args.serial {
                Some(dev) => Some(muralist::lidar::driver::open_port(dev, args.serial_baud)?),
                None => None,
            };
            Some(Links {
                signer: Signer::new(key.clone()),
                verifier: Verifier::new(key, 0.5),
                udp,
                serial,
                sent: 0,
                send_errors: 0,
            })
        } else {
            None
        };
        let cfg = TrackerConfig {
            threshold: args.threshold,
            diff_threshold: args.diff_threshold,
            pattern: Pattern {
                spacing: args.spacing,
                ..Pattern::default()
            },
            standoff: args.standoff,
            led_offset: args.led_offset,
            roi_margin: args.roi_margin,
            differencing: args.differencing,
            ..TrackerConfig::default()
        };
        let (want_w, want_h) = (camera.k.width, camera.k.height);
        let mut tracker = Tracker::new(camera, cfg);
        let stop = cli.stop_flag();
        let live_watch = args.watch.unwrap_or(5.0);
        let (mut source, what): (Box<dyn FrameSource>, String) = match (
            &args.frames,
            &args.frames_socket,
            &args.frames_stream,
            &args.device,
        ) {
            (Some(dir), ..) => (
                Box::new(Folder::open(dir, args.watch, args.fps)?),
                dir.display().to_string(),
            ),
            (None, Some(sock), ..) => (
                Box::new(Stream::socket(sock, live_watch)),
                sock.display().to_string(),
            ),
            (None, None, Some(file), _) => {
                let stdin = file.as_os_str() == "-";
                let input: Box<dyn std::io::Read + Send> = if stdin {
                    Box::new(std::io::stdin())
                } else if file.is_dir() {
                    return Err(Error::Usage(format!(
                        "--frames-stream {}: a folder (replay a folder with --frames)",
                        file.display()
                    )));
                } else {
                    Box::new(std::fs::File::open(file).map_err(|e| Error::read(file, e))?)
                };
                let name = if stdin {
                    "<stdin>".to_string()
                } else {
                    file.display().to_string()
                };
                (Box::new(Stream::reader(&name, input, args.fps)), name)
            }
            (None, None, None, Some(dev)) => {
                let cam = Camera::open(dev, (want_w, want_h), args.fps, live_watch)?;
                for n in &cam.notes {
                    cli.warn(&Warning::new("", n.clone()));
                }
                (Box::new(cam), dev.display().to_string())
            }
            (None, None, None, None) => unreachable!("clap requires one frame source"),
        };
        let mut out = std::io::stdout().lock();
        let mut bad = 0u64;
        while let Some(frame) = source.next(&stop, &mut || {
            if let Some(l) = links.as_mut() {
                receive_standoff(l, &mut tracker);
            }
        })? {
            if let Some(l) = links.as_mut() {
                receive_standoff(l, &mut tracker);
            }
            let result = match frame.image {
                Ok((img, t)) => tracker.process(&img, t),
                Err(e) => Err(e),
            };
            match result {
                Ok(Some(found)) => {
                    let f = found.fix;
                    let line = serde_json::to_string(&f).expect("a fix serialises");
                    writeln!(out, "{line}").map_err(|e| Error::io(Path::new("<stdout>"), e))?;
                    if let Some(l) = links.as_mut() {
                        let frame = l.signer.sign(Kind::Fix, f.t, f.x, f.y, f.quality as f32);
                        send(l, &frame);
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    bad += 1;
                    if bad <= 5 {
                        cli.warn(&Warning::new(frame.name, format!("{e}: frame skipped")));
                    }
                }
            }
        }
        if !source.any() {
            return Err(if args.frames.is_some() && args.watch.is_none() {
                Error::invalid("", "no PNG or PGM frames in the folder").in_file(&what)
            } else if args.frames_stream.is_some() {
                Error::invalid("", "no frames in the stream").in_file(&what)
            } else {
                Error::Runtime(format!(
                    "{what}: no frames arrived in {live_watch} s (is the camera delivering?)"
                ))
            });
        }
        if bad > 5 {
            cli.warn(&Warning::new(
                "",
                format!("{} more bad frames not named", bad - 5),
            ));
        }
        let s = tracker.stats;
        // The tracker counts the frames it took; `bad` also those it refused (`s.bad_frames`).
        let total = s.frames + bad;
        if s.frames == 0 {
            // Something arrived, but not one frame could be used: a recording of something else,
            // or a camera delivering garbage.
            let why = if total == 1 {
                "its one frame could not be read (see the warning)".to_string()
            } else {
                format!("none of its {total} frames could be read (see the warnings)")
            };
            return Err(
                if args.device.is_some() || args.frames_socket.is_some() || args.watch.is_some() {
                    Error::Runtime(format!("{what}: {why}"))
                } else {
                    Error::invalid("", why).in_file(&what)
                },
            );
        }
        cli.note(format_args!(
            "{} frames: {} fixes ({} in the region of interest), {} without the pattern, {} bad frames, {} full-frame searches",
            total,
            s.fixes,
            s.roi_fixes,
            s.no_fix,
            bad,
            s.full_frames
        ));
        if let Some(l) = &links {
            cli.note(format_args!(
                "{} signed fixes sent ({} send errors); standoff {:.3} m",
                l.sent, l.send_errors, tracker.cfg.standoff
            ));
        }
        Ok(())
    })
}

fn send(l: &mut Links, frame: &[u8]) {
    if let Some((sock, dest)) = &l.udp {
        match sock.send_to(frame, dest) {
            Ok(_) => l.sent += 1,
            Err(_) => l.send_errors += 1,
        }
    }
    if let Some(port) = l.serial.as_mut()
        && port.write_all(frame).is_err()
    {
        l.send_errors += 1;
    }
}

/// Takes the standoff fly reports (signed, on the UDP socket) into the tracker.
fn receive_standoff(l: &mut Links, tracker: &mut Tracker) {
    let Some((sock, _)) = &l.udp else { return };
    let mut buf = [0u8; 256];
    while let Ok((n, _)) = sock.recv_from(&mut buf) {
        if let Ok(m) = l.verifier.verify(&buf[..n], fixlink::now())
            && m.kind == Kind::Standoff
        {
            tracker.set_standoff(m.x);
        }
    }
}
