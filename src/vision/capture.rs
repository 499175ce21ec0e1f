//! Where `track`'s frames come from: a folder of frame files (replayed, or followed as a capture
//! program fills it), a local socket that streams them (`sim --camera-socket`), or a V4L2
//! camera read live; or a recorded stream of the same frames from a file or a pipe (a video
//! through `ffmpeg -f image2pipe -c:v pgm`).
//!
//! The socket's stream is binary PGMs back to back, each with its `# t=SECONDS` capture time
//! ([`Gray::to_pgm`]): self-delimiting, the same bytes a frame file holds. [`FrameServer`] writes
//! it (each reader on its own thread behind a short queue, so a slow reader loses frames, as a
//! camera would, instead of holding up the writer) and [`Stream`] reads it.
//!
//! Each is a [`FrameSource`]: each call gives the next frame with its capture time, a frame
//! that could not be read (named, so `track` counts and skips it), or the end. A source waits
//! for frames in short slices, calling back between them so that `track` can take in what `fly`
//! sends meanwhile; a live one (a followed folder, the socket, a camera) gives up after its
//! `watch` seconds without a frame, a recording ends where it does.

use super::gray::Gray;
use crate::error::{Error, Result};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// One frame from a source.
#[derive(Debug)]
pub struct Frame {
    /// What the frame is called in messages: its file, or the device and frame number.
    pub name: String,
    /// The image and its capture time (s), or why it could not be read.
    pub image: std::result::Result<(Gray, f64), String>,
}

/// A source of frames.
pub trait FrameSource {
    /// The next frame, or `None` at the end (a replayed folder done, nothing new for the watch
    /// time, or `stop` set). `idle` is called every few milliseconds while waiting.
    fn next(&mut self, stop: &AtomicBool, idle: &mut dyn FnMut()) -> Result<Option<Frame>>;
    /// Whether any frame at all has come.
    fn any(&self) -> bool;
}

/// A source's count of frames given and its watch: how long it waits for the next one.
#[derive(Debug)]
struct Pace {
    /// Frames given so far (the next one's number).
    index: u64,
    /// When the last frame came (or the source opened).
    idle_since: Instant,
    /// Give up after this many seconds without a frame; `None`: never (a recording ends where
    /// it does).
    watch: Option<f64>,
}

impl Pace {
    fn new(watch: Option<f64>) -> Pace {
        Pace {
            index: 0,
            idle_since: Instant::now(),
            watch,
        }
    }

    /// A frame came: its number.
    fn took(&mut self) -> u64 {
        self.idle_since = Instant::now();
        self.index += 1;
        self.index - 1
    }

    /// Whether the watch has run out.
    fn waited(&self) -> bool {
        self.watch
            .is_some_and(|w| self.idle_since.elapsed().as_secs_f64() > w)
    }

    fn any(&self) -> bool {
        self.index > 0
    }
}

/// A folder of PNG or PGM frames named in time order.
#[derive(Debug)]
pub struct Folder {
    dir: PathBuf,
    /// Follows the folder with a watch (ending after that many seconds without a new frame);
    /// without one, replays what is there.
    pace: Pace,
    /// Frame rate for frames without a capture time, Hz.
    fps: f64,
    last: Option<PathBuf>,
    pending: VecDeque<PathBuf>,
}

impl Folder {
    /// A folder source; fails (usage) for a missing folder or a device given as one.
    pub fn open(dir: &Path, watch: Option<f64>, fps: f64) -> Result<Folder> {
        let mut f = Folder {
            dir: dir.to_path_buf(),
            pace: Pace::new(watch),
            fps,
            last: None,
            pending: VecDeque::new(),
        };
        f.pending = f.list()?.into();
        Ok(f)
    }

    /// Frame files newer (by name) than the last one taken, sorted by name; hidden files, such
    /// as a writer's temporaries, left out.
    fn list(&self) -> Result<Vec<PathBuf>> {
        use std::os::unix::fs::FileTypeExt;
        if std::fs::metadata(&self.dir).is_ok_and(|m| m.file_type().is_char_device()) {
            return Err(Error::Usage(format!(
                "--frames {}: a device, not a folder: read a V4L2 camera with --device {}",
                self.dir.display(),
                self.dir.display()
            )));
        }
        let rd = std::fs::read_dir(&self.dir).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => {
                Error::Usage(format!("--frames {}: no such folder", self.dir.display()))
            }
            _ => Error::read(&self.dir, e),
        })?;
        let mut v: Vec<PathBuf> = rd
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| {
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                let ext = p
                    .extension()
                    .and_then(|e| e.to_str())
                    .unwrap_or("")
                    .to_ascii_lowercase();
                !name.starts_with('.') && (ext == "png" || ext == "pgm")
            })
            .filter(|p| self.last.as_ref().is_none_or(|l| p > l))
            .collect();
        v.sort();
        Ok(v)
    }
}

impl FrameSource for Folder {
    fn next(&mut self, stop: &AtomicBool, idle: &mut dyn FnMut()) -> Result<Option<Frame>> {
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            if let Some(p) = self.pending.pop_front() {
                self.last = Some(p.clone());
                let i = self.pace.took();
                let image = Gray::read(&p)
                    .map(|(g, t)| (g, t.unwrap_or(i as f64 / self.fps)))
                    .map_err(|e| e.to_string());
                return Ok(Some(Frame {
                    name: p.display().to_string(),
                    image,
                }));
            }
            if self.pace.watch.is_none() || self.pace.waited() {
                return Ok(None);
            }
            idle();
            std::thread::sleep(Duration::from_millis(2));
            self.pending = self.list()?.into();
        }
    }

    fn any(&self) -> bool {
        self.pace.any()
    }
}

/// The longest header a frame stream may carry before its raster, bytes (a PGM header with a
/// time is about 40): past it the stream is not one of frames.
const MAX_HEADER: usize = 4096;

/// Frames queued for one socket reader before new ones are dropped.
const SOCKET_QUEUE: usize = 4;

/// A socket reader that takes no byte for this long is dropped.
const WRITE_TIMEOUT: Duration = Duration::from_secs(2);

/// The writing end of a frame stream: a Unix stream socket listening at a path.
#[derive(Debug)]
pub struct FrameServer {
    path: PathBuf,
    listener: std::os::unix::net::UnixListener,
    readers: Vec<std::sync::mpsc::SyncSender<std::sync::Arc<Vec<u8>>>>,
    /// The readers' writing threads, joined at the end so that no frame is cut.
    writers: Vec<std::thread::JoinHandle<()>>,
    /// Frames a reader's full queue did not take (counted once per reader and frame).
    pub dropped: u64,
    /// Readers that connected.
    pub connected: u64,
}

impl FrameServer {
    /// Listens at `path` (a stale socket there, from an earlier run, is replaced; any other
    /// file is not).
    pub fn bind(path: &Path) -> Result<FrameServer> {
        use std::os::unix::fs::FileTypeExt;
        if let Ok(m) = std::fs::symlink_metadata(path) {
            if !m.file_type().is_socket() {
                return Err(Error::Usage(format!(
                    "{}: exists and is not a socket (not replaced)",
                    path.display()
                )));
            }
            std::fs::remove_file(path).map_err(|e| Error::io(path, e))?;
        }
        let listener = std::os::unix::net::UnixListener::bind(path)
            .map_err(|e| Error::Runtime(format!("{}: cannot listen: {e}", path.display())))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| Error::Runtime(format!("{}: {e}", path.display())))?;
        Ok(FrameServer {
            path: path.to_path_buf(),
            listener,
            readers: Vec::new(),
            writers: Vec::new(),
            dropped: 0,
            connected: 0,
        })
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Readers connected now.
    pub fn readers(&self) -> usize {
        self.readers.len()
    }

    /// Takes in readers that connected, then queues `frame` (captured at Unix time `t`) for
    /// each; a reader whose queue is full misses it, one that has gone is forgotten.
    pub fn send(&mut self, frame: &Gray, t: f64) {
        while let Ok((stream, _)) = self.listener.accept() {
            let (tx, rx) = std::sync::mpsc::sync_channel::<std::sync::Arc<Vec<u8>>>(SOCKET_QUEUE);
            // Accepted sockets may inherit the listener's non-blocking mode: the writer blocks,
            // but not for ever on a reader that stopped reading (its thread then ends).
            if stream.set_nonblocking(false).is_err()
                || stream.set_write_timeout(Some(WRITE_TIMEOUT)).is_err()
            {
                continue;
            }
            self.writers.push(std::thread::spawn(move || {
                use std::io::Write;
                let mut stream = stream;
                while let Ok(bytes) = rx.recv() {
                    if stream.write_all(&bytes).is_err() {
                        break;
                    }
                }
            }));
            self.readers.push(tx);
            self.connected += 1;
        }
        if self.readers.is_empty() {
            return;
        }
        let bytes = std::sync::Arc::new(frame.to_pgm(Some(t)));
        let mut dropped = 0;
        self.readers.retain(|tx| match tx.try_send(bytes.clone()) {
            Ok(()) => true,
            Err(std::sync::mpsc::TrySendError::Full(_)) => {
                dropped += 1;
                true
            }
            Err(std::sync::mpsc::TrySendError::Disconnected(_)) => false,
        });
        self.dropped += dropped;
    }
}

impl Drop for FrameServer {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        // The queues end; each writer finishes the frames it holds (a stalled reader within
        // its write timeout), so the stream ends between frames, not inside one.
        self.readers.clear();
        for w in self.writers.drain(..) {
            let _ = w.join();
        }
    }
}

/// Where a frame stream comes from.
enum Input {
    /// A [`FrameServer`]'s Unix socket, connected to once it appears.
    Socket {
        path: PathBuf,
        conn: Option<std::os::unix::net::UnixStream>,
    },
    /// A file or a pipe (`ffmpeg -i video.mp4 -f image2pipe -c:v pgm -` turns a video into one),
    /// read on its own thread so that a stalled pipe does not keep `track` from stopping: its
    /// chunks, then the read's end (an empty chunk) or error.
    Reader(std::sync::mpsc::Receiver<std::io::Result<Vec<u8>>>),
}

/// The reading end of a frame stream (binary PGMs back to back): a [`FrameServer`]'s socket
/// (waiting for it to appear), or a file or pipe; it ends where the stream does.
pub struct Stream {
    name: String,
    input: Input,
    buf: Vec<u8>,
    chunk: Vec<u8>,
    /// Frames given (bad stretches too), and the watch: giving up after that many seconds
    /// without a frame (or without the socket).
    pace: Pace,
    /// Frame rate for frames without a `# t=` time (frame `i` at `i / fps`); `None`: timed as
    /// they arrive.
    fps: Option<f64>,
    /// Whole frames read (what `i / fps` counts: not the bad stretches).
    frames: u64,
    ended: bool,
}

impl std::fmt::Debug for Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stream")
            .field("name", &self.name)
            .field("index", &self.pace.index)
            .finish_non_exhaustive()
    }
}

impl Stream {
    fn new(name: String, input: Input, watch: Option<f64>, fps: Option<f64>) -> Stream {
        Stream {
            name,
            input,
            buf: Vec::new(),
            chunk: vec![0; 1 << 16],
            pace: Pace::new(watch),
            fps,
            frames: 0,
            ended: false,
        }
    }

    /// The socket at `path` (live: untimed frames timed as they arrive), ending after `watch`
    /// seconds without a frame.
    pub fn socket(path: &Path, watch: f64) -> Stream {
        let input = Input::Socket {
            path: path.to_path_buf(),
            conn: None,
        };
        Stream::new(path.display().to_string(), input, Some(watch), None)
    }

    /// A recorded stream read from `input` (called `name` in messages), untimed frames at
    /// `fps`; it ends at the stream's end.
    pub fn reader(name: &str, mut input: Box<dyn std::io::Read + Send>, fps: f64) -> Stream {
        let (tx, rx) = std::sync::mpsc::sync_channel(4);
        std::thread::spawn(move || {
            let mut chunk = vec![0u8; 1 << 16];
            loop {
                let r = match input.read(&mut chunk) {
                    Ok(n) => Ok(chunk[..n].to_vec()),
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => Err(e),
                };
                let last = !matches!(&r, Ok(v) if !v.is_empty());
                if tx.send(r).is_err() || last {
                    break;
                }
            }
        });
        Stream::new(name.to_string(), Input::Reader(rx), None, Some(fps))
    }

    /// A whole frame at the front of the buffer, taken out of it, or a stretch that is not one
    /// (a bad header, or none in the first [`MAX_HEADER`] bytes); `None` until more arrives.
    fn take_frame(&mut self) -> Option<std::result::Result<(Gray, f64), String>> {
        let hd = match super::gray::pgm_header(&self.buf) {
            Ok(Some(h)) => h,
            Ok(None) if self.buf.len() > MAX_HEADER => {
                return Some(Err(self.resync("no frame header in the first 4 KiB".into())));
            }
            Ok(None) => return None,
            Err(e) => return Some(Err(self.resync(e))),
        };
        let end = hd.raster + hd.width * hd.height;
        if self.buf.len() < end {
            return None;
        }
        let g = Gray {
            width: hd.width,
            height: hd.height,
            data: self.buf[hd.raster..end].to_vec(),
        };
        self.buf.drain(..end);
        let untimed = match self.fps {
            Some(fps) => self.frames as f64 / fps,
            None => crate::fixlink::now(),
        };
        self.frames += 1;
        Some(Ok((g, hd.t.unwrap_or(untimed))))
    }

    /// Skips to the next `P5` after a bad header (keeping a last `P` that may begin one);
    /// returns the message for the bad frame.
    fn resync(&mut self, why: String) -> String {
        let next = match self.buf.windows(2).skip(1).position(|w| w == b"P5") {
            Some(p) => p + 1,
            None if self.buf.last() == Some(&b'P') => self.buf.len() - 1,
            None => self.buf.len(),
        };
        self.buf.drain(..next);
        format!("{why} (skipped {next} bytes of the stream)")
    }

    /// A frame (or a stretch that is not one) came: its name in messages.
    fn took(&mut self) -> String {
        format!("{} frame {}", self.name, self.pace.took())
    }
}

impl FrameSource for Stream {
    fn next(&mut self, stop: &AtomicBool, idle: &mut dyn FnMut()) -> Result<Option<Frame>> {
        use std::io::Read;
        loop {
            if let Some(image) = self.take_frame() {
                return Ok(Some(Frame {
                    name: self.took(),
                    image,
                }));
            }
            if self.ended && !self.buf.is_empty() {
                // The writer stopped inside a frame.
                let n = std::mem::take(&mut self.buf).len();
                return Ok(Some(Frame {
                    name: self.took(),
                    image: Err(format!("the stream ended {n} bytes into a frame")),
                }));
            }
            if self.ended || stop.load(Ordering::Relaxed) || self.pace.waited() {
                return Ok(None);
            }
            let read = match &mut self.input {
                Input::Reader(rx) => match rx.recv_timeout(Duration::from_millis(5)) {
                    Ok(Ok(bytes)) => {
                        self.ended = bytes.is_empty();
                        self.buf.extend_from_slice(&bytes);
                        continue;
                    }
                    Ok(Err(e)) => Err(e),
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                        idle();
                        continue;
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => Ok(0),
                },
                Input::Socket { conn: Some(c), .. } => c.read(&mut self.chunk),
                Input::Socket { path, conn } => {
                    match std::os::unix::net::UnixStream::connect(&*path) {
                        Ok(c) => {
                            c.set_read_timeout(Some(Duration::from_millis(5)))
                                .map_err(|e| Error::Runtime(format!("{}: {e}", path.display())))?;
                            *conn = Some(c);
                        }
                        Err(e) if is_not_socket(path) => {
                            return Err(Error::Usage(format!(
                                "--frames-socket {}: not a socket ({e})",
                                path.display()
                            )));
                        }
                        Err(e)
                            if matches!(
                                e.kind(),
                                std::io::ErrorKind::NotFound | std::io::ErrorKind::ConnectionRefused
                            ) =>
                        {
                            // Not there yet (the simulator or camera program still starting).
                            idle();
                            std::thread::sleep(Duration::from_millis(20));
                        }
                        Err(e) => {
                            return Err(Error::Usage(format!(
                                "--frames-socket {}: cannot connect: {e}",
                                path.display()
                            )));
                        }
                    }
                    continue;
                }
            };
            match read {
                Ok(0) => self.ended = true,
                Ok(n) => self.buf.extend_from_slice(&self.chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    idle()
                }
                Err(e) => return Err(Error::Runtime(format!("{}: reading frames: {e}", self.name))),
            }
        }
    }

    fn any(&self) -> bool {
        self.pace.any()
    }
}

/// Whether something other than a socket is at `path`.
fn is_not_socket(path: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::symlink_metadata(path).is_ok_and(|m| !m.file_type().is_socket())
}

/// A camera's pixel layout that `track` can read as grey levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `GREY`: one byte a pixel.
    Grey,
    /// `Y16 `: 16-bit little-endian grey; the high byte is kept.
    Y16,
    /// `YUYV`: packed 4:2:2, luma in the even bytes.
    Yuyv,
    /// `UYVY`: packed 4:2:2, luma in the odd bytes.
    Uyvy,
}

impl Layout {
    /// The layout of a V4L2 fourcc, if `track` reads it. An IR camera offers `GREY` (preferred)
    /// or `Y16 `; a colour camera with its IR filter removed, `YUYV` or `UYVY`.
    pub fn of_fourcc(f: [u8; 4]) -> Option<Layout> {
        match &f {
            b"GREY" => Some(Layout::Grey),
            b"Y16 " => Some(Layout::Y16),
            b"YUYV" => Some(Layout::Yuyv),
            b"UYVY" => Some(Layout::Uyvy),
            _ => None,
        }
    }

    /// The fourccs in the order `track` asks for them.
    pub const PREFERRED: [[u8; 4]; 4] = [*b"GREY", *b"Y16 ", *b"YUYV", *b"UYVY"];

    /// Bytes a pixel.
    fn bytes(self) -> usize {
        match self {
            Layout::Grey => 1,
            _ => 2,
        }
    }

    /// The grey image of one buffer of `w` x `h` pixels, rows `stride` bytes apart (0: packed).
    pub fn to_gray(
        self,
        data: &[u8],
        w: usize,
        h: usize,
        stride: usize,
    ) -> std::result::Result<Gray, String> {
        let row = w * self.bytes();
        let stride = if stride == 0 { row } else { stride };
        if stride < row {
            return Err(format!("rows of {stride} bytes are shorter than {w} pixels"));
        }
        let need = stride * h.saturating_sub(1) + row;
        if h == 0 || w == 0 || data.len() < need {
            return Err(format!(
                "a {}-byte buffer for a {w}x{h} frame of {need} bytes (a torn frame?)",
                data.len()
            ));
        }
        let mut g = Gray::new(w, h);
        for (y, out) in g.data.chunks_exact_mut(w).enumerate() {
            let src = &data[y * stride..y * stride + row];
            match self {
                Layout::Grey => out.copy_from_slice(src),
                Layout::Y16 => out
                    .iter_mut()
                    .zip(src.chunks_exact(2))
                    .for_each(|(o, p)| *o = p[1]),
                Layout::Yuyv => out
                    .iter_mut()
                    .zip(src.chunks_exact(2))
                    .for_each(|(o, p)| *o = p[0]),
                Layout::Uyvy => out
                    .iter_mut()
                    .zip(src.chunks_exact(2))
                    .for_each(|(o, p)| *o = p[1]),
            }
        }
        Ok(g)
    }
}

/// A V4L2 capture device, streaming.
pub struct Camera {
    /// What the device could not do as asked, for `track` to print (the frame rate).
    pub notes: Vec<String>,
    path: PathBuf,
    stream: linuxvideo::stream::ReadStream,
    layout: Layout,
    size: (usize, usize, usize),
    /// Frames given, and the watch: ending after that many seconds without a frame.
    pace: Pace,
}

impl std::fmt::Debug for Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Camera")
            .field("path", &self.path)
            .field("layout", &self.layout)
            .field("size", &self.size)
            .finish()
    }
}

impl Camera {
    /// Opens `path`, asks for `size` (width, height: the calibrated camera's) in the first
    /// grey-readable layout it offers, at `fps`, and starts streaming.
    /// Errors say what the device is or lacks: no such device (usage), not a V4L2 capture
    /// device (usage), no grey-readable format (usage), busy or failing (runtime).
    pub fn open(path: &Path, size: (u32, u32), fps: f64, watch: f64) -> Result<Camera> {
        use linuxvideo::format::{PixFormat, PixelFormat};
        use linuxvideo::{BufType, CapabilityFlags, Device, Fract};
        let name = path.display().to_string();
        let not_v4l2 = |e: &std::io::Error| Error::Usage(format!("--device {name}: not a V4L2 device ({e})"));
        let dev = Device::open(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::Usage(format!("--device {name}: no such device")),
            _ if e.raw_os_error() == Some(rustix::io::Errno::NOTTY.raw_os_error()) => not_v4l2(&e),
            std::io::ErrorKind::PermissionDenied => Error::Usage(format!(
                "--device {name}: permission denied (is the user in the `video` group?)"
            )),
            _ => Error::Runtime(format!("--device {name}: cannot open: {e}")),
        })?;
        let caps = dev.capabilities().map_err(|e| not_v4l2(&e))?;
        if !caps
            .device_capabilities()
            .contains(CapabilityFlags::VIDEO_CAPTURE)
        {
            return Err(Error::Usage(format!(
                "--device {name}: {} is not a video capture device",
                caps.card()
            )));
        }
        let offered: Vec<[u8; 4]> = dev
            .formats(BufType::VIDEO_CAPTURE)
            .filter_map(|f| f.ok())
            .map(|f| f.pixel_format().as_fourcc())
            .collect();
        let Some(fourcc) = Layout::PREFERRED.into_iter().find(|f| offered.contains(f)) else {
            let list: Vec<String> = offered
                .iter()
                .map(|f| String::from_utf8_lossy(f).into_owned())
                .collect();
            return Err(Error::Usage(format!(
                "--device {name}: offers no grey-readable format (GREY, Y16, YUYV, UYVY); it offers: {}",
                if list.is_empty() {
                    "none".into()
                } else {
                    list.join(", ")
                }
            )));
        };
        let (w, h) = size;
        let capture = dev
            .video_capture(PixFormat::new(w, h, PixelFormat::from_fourcc(fourcc)))
            .map_err(|e| Error::Runtime(format!("--device {name}: cannot set the format: {e}")))?;
        let got = capture.format();
        let layout = Layout::of_fourcc(got.pixel_format().as_fourcc()).ok_or_else(|| {
            Error::Runtime(format!(
                "--device {name}: asked for {}, the driver chose {} instead",
                String::from_utf8_lossy(&fourcc),
                got.pixel_format()
            ))
        })?;
        if size != (got.width(), got.height()) {
            return Err(Error::Usage(format!(
                "--device {name}: cannot deliver {w}x{h}; the driver offers {}x{} (the camera file's size must match the frames)",
                got.width(),
                got.height()
            )));
        }
        let mut notes = Vec::new();
        // Many drivers round the rate to one they have, and some cannot set it at all: a
        // note, not a failure (track times each frame as it arrives either way).
        let den = (fps * 1000.0).round().max(1.0) as u32;
        match capture.set_frame_interval(Fract::new(1000, den)) {
            Ok(f) if f.numerator() > 0 && f.denominator() > 0 => {
                let got = f64::from(f.denominator()) / f64::from(f.numerator());
                if (got - fps).abs() > 0.05 * fps {
                    notes.push(format!(
                        "{name}: asked for {fps} frames a second, the driver runs at {got:.1}"
                    ));
                }
            }
            Ok(_) => {}
            Err(e) => notes.push(format!(
                "{name}: cannot set {fps} frames a second ({e}); running at the driver's rate"
            )),
        }
        let size = (
            got.width() as usize,
            got.height() as usize,
            got.bytes_per_line() as usize,
        );
        let stream = capture
            .into_stream()
            .map_err(|e| Error::Runtime(format!("--device {name}: cannot start streaming: {e}")))?;
        Ok(Camera {
            notes,
            path: path.to_path_buf(),
            stream,
            layout,
            size,
            pace: Pace::new(Some(watch)),
        })
    }
}

impl FrameSource for Camera {
    fn next(&mut self, stop: &AtomicBool, idle: &mut dyn FnMut()) -> Result<Option<Frame>> {
        use rustix::event::{PollFd, PollFlags, Timespec, poll};
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            if self.pace.waited() {
                return Ok(None);
            }
            let mut fds = [PollFd::new(&self.stream, PollFlags::IN)];
            let slice = Timespec {
                tv_sec: 0,
                tv_nsec: 5_000_000,
            };
            match poll(&mut fds, Some(&slice)) {
                Ok(0) => {
                    idle();
                    continue;
                }
                Ok(_) => {}
                Err(rustix::io::Errno::INTR) => continue,
                Err(e) => return Err(Error::Runtime(format!("{}: {e}", self.path.display()))),
            }
            // The capture time: when the buffer is handed over (the crate does not expose the
            // driver's monotonic timestamp); exposure and transfer before it are not in it.
            let t = crate::fixlink::now();
            let (w, h, stride) = self.size;
            let layout = self.layout;
            let image = self
                .stream
                .dequeue(|buf| {
                    Ok(if buf.is_error() {
                        Err("the driver marked the frame as corrupt".to_string())
                    } else {
                        layout.to_gray(&buf, w, h, stride).map(|g| (g, t))
                    })
                })
                .map_err(|e| Error::Runtime(format!("{}: reading a frame: {e}", self.path.display())))?;
            let i = self.pace.took();
            return Ok(Some(Frame {
                name: format!("{} frame {i}", self.path.display()),
                image,
            }));
        }
    }

    fn any(&self) -> bool {
        self.pace.any()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_layout_reads_the_luma_with_padded_rows() {
        // A 3x2 image with levels 10, 20, .. 60, rows padded to 8 bytes (Grey) or 10 (2 bytes/px).
        let levels = [10u8, 20, 30, 40, 50, 60];
        for layout in [Layout::Grey, Layout::Y16, Layout::Yuyv, Layout::Uyvy] {
            let bpp = layout.bytes();
            let stride = if bpp == 1 { 8 } else { 10 };
            let mut data = vec![0xEEu8; stride * 2];
            for (i, &l) in levels.iter().enumerate() {
                let (x, y) = (i % 3, i / 3);
                let at = y * stride + x * bpp;
                match layout {
                    Layout::Grey => data[at] = l,
                    // Y16: the low byte is noise below the grey level kept.
                    Layout::Y16 => data[at..at + 2].copy_from_slice(&[0x37, l]),
                    Layout::Yuyv => data[at..at + 2].copy_from_slice(&[l, 0x80]),
                    Layout::Uyvy => data[at..at + 2].copy_from_slice(&[0x80, l]),
                }
            }
            let g = layout.to_gray(&data, 3, 2, stride).unwrap();
            assert_eq!(g.data, levels, "{layout:?}");
            // Packed rows (stride 0) read the same.
            let packed: Vec<u8> = (0..2)
                .flat_map(|y| data[y * stride..y * stride + 3 * bpp].to_vec())
                .collect();
            assert_eq!(
                layout.to_gray(&packed, 3, 2, 0).unwrap().data,
                levels,
                "{layout:?}"
            );
        }
    }

    #[test]
    fn short_buffers_and_rows_are_refused_not_read_past() {
        let e = Layout::Yuyv.to_gray(&[0; 11], 3, 2, 0).unwrap_err();
        assert!(e.contains("11-byte buffer") && e.contains("12 bytes"), "{e}");
        let e = Layout::Grey.to_gray(&[0; 100], 8, 2, 4).unwrap_err();
        assert!(e.contains("shorter than 8 pixels"), "{e}");
        assert!(Layout::Grey.to_gray(&[], 0, 0, 0).is_err());
    }

    #[test]
    fn fourccs_map_to_layouts_in_preference_order() {
        let got: Vec<Option<Layout>> = Layout::PREFERRED.iter().map(|f| Layout::of_fourcc(*f)).collect();
        assert_eq!(
            got,
            [
                Some(Layout::Grey),
                Some(Layout::Y16),
                Some(Layout::Yuyv),
                Some(Layout::Uyvy)
            ]
        );
        assert_eq!(Layout::of_fourcc(*b"MJPG"), None);
    }

    #[test]
    fn a_folder_replays_in_name_order_and_names_bad_frames() {
        let dir = tempfile::tempdir().unwrap();
        let g = Gray::new(4, 3);
        std::fs::write(dir.path().join("b.pgm"), g.to_pgm(Some(2.5))).unwrap();
        std::fs::write(dir.path().join("a.pgm"), g.to_pgm(None)).unwrap();
        std::fs::write(dir.path().join("c.png"), b"not a png").unwrap();
        std::fs::write(dir.path().join(".d.pgm"), g.to_pgm(None)).unwrap();
        std::fs::write(dir.path().join("e.txt"), b"x").unwrap();
        let mut f = Folder::open(dir.path(), None, 10.0).unwrap();
        let stop = AtomicBool::new(false);
        let mut got = Vec::new();
        while let Some(fr) = f.next(&stop, &mut || {}).unwrap() {
            got.push((
                fr.name.rsplit('/').next().unwrap().to_string(),
                fr.image.map(|(_, t)| t),
            ));
        }
        assert_eq!(got.len(), 3, "{got:?}");
        assert_eq!(got[0], ("a.pgm".to_string(), Ok(0.0)));
        assert_eq!(got[1], ("b.pgm".to_string(), Ok(2.5)));
        assert!(got[2].0 == "c.png" && got[2].1.is_err(), "{got:?}");
        assert!(f.any());
    }

    #[test]
    fn a_followed_folder_takes_new_frames_and_ends_after_the_watch_time() {
        let dir = tempfile::tempdir().unwrap();
        let mut f = Folder::open(dir.path(), Some(0.3), 10.0).unwrap();
        let stop = AtomicBool::new(false);
        let path = dir.path().join("0001.pgm");
        let mut wrote = false;
        let mut idles = 0;
        let first = f
            .next(&stop, &mut || {
                idles += 1;
                if !wrote {
                    std::fs::write(&path, Gray::new(2, 2).to_pgm(Some(7.0))).unwrap();
                    wrote = true;
                }
            })
            .unwrap()
            .expect("the frame written while waiting");
        assert_eq!(first.image.unwrap().1, 7.0);
        assert!(idles >= 1);
        let t = Instant::now();
        assert!(f.next(&stop, &mut || {}).unwrap().is_none());
        assert!(t.elapsed().as_secs_f64() >= 0.3);
    }

    #[test]
    fn a_missing_folder_or_a_device_is_a_usage_error() {
        let e = Folder::open(Path::new("/no/such/frames"), None, 60.0).unwrap_err();
        assert!(
            matches!(&e, Error::Usage(m) if m.contains("no such folder")),
            "{e}"
        );
        let e = Folder::open(Path::new("/dev/null"), None, 60.0).unwrap_err();
        assert!(
            matches!(&e, Error::Usage(m) if m.contains("--device /dev/null")),
            "{e}"
        );
    }

    /// A frame whose pixels say which one it is.
    fn numbered(i: u8) -> Gray {
        Gray {
            width: 5,
            height: 3,
            data: vec![i; 15],
        }
    }

    #[test]
    fn frames_cross_the_socket_whole_and_in_order_and_the_stream_end_ends_them() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let mut server = FrameServer::bind(&path).unwrap();
        let stop = AtomicBool::new(false);
        let mut src = Stream::socket(&path, 2.0);
        // The reader connects while the server waits for it (as track starts after sim).
        let reader = std::thread::spawn(move || {
            let mut got = Vec::new();
            while let Some(f) = src.next(&stop, &mut || {}).unwrap() {
                let (g, t) = f.image.unwrap();
                got.push((g.data[0], g.width, t));
            }
            got
        });
        let t0 = Instant::now();
        while server.readers() == 0 && t0.elapsed() < Duration::from_secs(5) {
            server.send(&numbered(0), 0.0);
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(server.connected, 1);
        let before = server.dropped;
        for i in 1..=3u8 {
            server.send(&numbered(i), 100.0 + f64::from(i));
            // Within the queue: none of these is dropped.
            std::thread::sleep(Duration::from_millis(20));
        }
        assert_eq!(server.dropped, before);
        drop(server);
        assert!(!path.exists(), "the socket file goes with the server");
        let got = reader.join().unwrap();
        let tail: Vec<_> = got.iter().filter(|g| g.0 > 0).cloned().collect();
        assert_eq!(tail, [(1, 5, 101.0), (2, 5, 102.0), (3, 5, 103.0)], "{got:?}");
    }

    #[test]
    fn a_slow_reader_loses_frames_and_the_writer_does_not_wait() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let mut server = FrameServer::bind(&path).unwrap();
        // Connected, never read: the kernel's buffer and the queue fill, then frames drop.
        let _idle = std::os::unix::net::UnixStream::connect(&path).unwrap();
        let big = Gray::new(1024, 1024);
        let t = Instant::now();
        for i in 0..40 {
            server.send(&big, f64::from(i));
        }
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "the writer waited for the reader"
        );
        assert_eq!(server.connected, 1);
        assert!(server.dropped >= 30, "{} dropped", server.dropped);
    }

    #[test]
    fn garbage_in_the_stream_is_a_bad_frame_and_the_next_frame_is_found() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let listener = std::os::unix::net::UnixListener::bind(&path).unwrap();
        let writer = std::thread::spawn(move || {
            use std::io::Write;
            let (mut s, _) = listener.accept().unwrap();
            s.write_all(b"junk P7 not a frame\n").unwrap();
            s.write_all(&numbered(9).to_pgm(Some(5.0))).unwrap();
        });
        let stop = AtomicBool::new(false);
        let mut src = Stream::socket(&path, 2.0);
        let mut got = Vec::new();
        while let Some(f) = src.next(&stop, &mut || {}).unwrap() {
            got.push(f.image.map(|(g, t)| (g.data[0], t)));
        }
        writer.join().unwrap();
        assert_eq!(got.len(), 2, "{got:?}");
        assert!(
            got[0].as_ref().is_err_and(|e| e.contains("not a binary PGM")),
            "{got:?}"
        );
        assert_eq!(got[1], Ok((9, 5.0)));
    }

    #[test]
    fn a_stream_cut_inside_a_frame_ends_with_one_bad_frame() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        let listener = std::os::unix::net::UnixListener::bind(&path).unwrap();
        let writer = std::thread::spawn(move || {
            use std::io::Write;
            let (mut s, _) = listener.accept().unwrap();
            s.write_all(&numbered(3).to_pgm(Some(1.0))).unwrap();
            let second = numbered(4).to_pgm(Some(2.0));
            s.write_all(&second[..second.len() - 5]).unwrap();
        });
        let stop = AtomicBool::new(false);
        let mut src = Stream::socket(&path, 2.0);
        let mut got = Vec::new();
        while let Some(f) = src.next(&stop, &mut || {}).unwrap() {
            got.push(f.image.map(|(g, t)| (g.data[0], t)));
        }
        writer.join().unwrap();
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got[0], Ok((3, 1.0)));
        assert!(
            got[1]
                .as_ref()
                .is_err_and(|e| e.contains("ended") && e.contains("into a frame")),
            "{got:?}"
        );
    }

    #[test]
    fn a_recorded_stream_replays_at_its_frame_rate_where_frames_have_no_time() {
        // As `ffmpeg -f image2pipe -c:v pgm` writes a video: PGMs without a time.
        let mut bytes = Vec::new();
        for i in 1..=3u8 {
            bytes.extend(numbered(i).to_pgm(None));
        }
        bytes.extend(numbered(9).to_pgm(Some(42.0)));
        let mut src = Stream::reader("video.pgms", Box::new(std::io::Cursor::new(bytes)), 25.0);
        let stop = AtomicBool::new(false);
        let mut got = Vec::new();
        while let Some(f) = src.next(&stop, &mut || {}).unwrap() {
            got.push((f.name.clone(), f.image.map(|(g, t)| (g.data[0], t)).unwrap()));
        }
        assert_eq!(got.len(), 4);
        assert_eq!(got[0], ("video.pgms frame 0".to_string(), (1, 0.0)));
        assert_eq!(got[2].1, (3, 2.0 / 25.0));
        assert_eq!(got[3].1, (9, 42.0), "a frame's own time wins");
        // A stretch of junk between frames is a bad frame, and does not move the times after it.
        let mut bytes = numbered(1).to_pgm(None);
        bytes.extend_from_slice(b"junk");
        bytes.extend(numbered(2).to_pgm(None));
        let mut src = Stream::reader("v", Box::new(std::io::Cursor::new(bytes)), 25.0);
        let mut times = Vec::new();
        while let Some(f) = src.next(&stop, &mut || {}).unwrap() {
            times.push(f.image.map(|(_, t)| t).ok());
        }
        assert_eq!(times, [Some(0.0), None, Some(1.0 / 25.0)]);
    }

    #[test]
    fn a_stalled_pipe_does_not_keep_the_stream_from_stopping() {
        // A reader that never returns (a camera program that hangs).
        struct Stalled;
        impl std::io::Read for Stalled {
            fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
                std::thread::sleep(Duration::from_secs(3600));
                Ok(0)
            }
        }
        let mut src = Stream::reader("stalled", Box::new(Stalled), 25.0);
        let stop = AtomicBool::new(false);
        let mut idles = 0;
        let t = Instant::now();
        let got = src
            .next(&stop, &mut || {
                idles += 1;
                if idles == 10 {
                    stop.store(true, Ordering::Relaxed);
                }
            })
            .unwrap();
        assert!(got.is_none() && t.elapsed() < Duration::from_secs(5));
    }

    #[test]
    fn a_file_where_the_socket_should_be_is_a_usage_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.sock");
        std::fs::write(&path, b"a file").unwrap();
        let mut src = Stream::socket(&path, 1.0);
        let e = src.next(&AtomicBool::new(false), &mut || {}).unwrap_err();
        assert!(matches!(&e, Error::Usage(m) if m.contains("not a socket")), "{e}");
    }

    #[test]
    fn resynchronising_keeps_a_last_p_that_may_begin_the_next_frame() {
        let mut src = Stream::socket(Path::new("/nonexistent.sock"), 1.0);
        src.buf = b"garbage P".to_vec();
        let why = src.resync("bad".into());
        assert_eq!(src.buf, b"P", "{why}");
        src.buf = b"xx P5\n".to_vec();
        src.resync("bad".into());
        assert_eq!(src.buf, b"P5\n");
        src.buf = b"nothing here".to_vec();
        src.resync("bad".into());
        assert!(src.buf.is_empty());
    }

    #[test]
    fn a_socket_that_never_appears_ends_after_the_watch_time_and_a_file_is_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let mut src = Stream::socket(&dir.path().join("none.sock"), 0.2);
        let t = Instant::now();
        assert!(src.next(&AtomicBool::new(false), &mut || {}).unwrap().is_none());
        assert!(t.elapsed() >= Duration::from_millis(200) && !src.any());
        let file = dir.path().join("frames.sock");
        std::fs::write(&file, b"keep me").unwrap();
        let e = FrameServer::bind(&file).unwrap_err();
        assert!(e.to_string().contains("not a socket"), "{e}");
        assert_eq!(std::fs::read(&file).unwrap(), b"keep me");
    }

    #[test]
    fn a_device_that_is_missing_or_not_a_camera_is_a_usage_error() {
        let e = Camera::open(Path::new("/dev/video-none"), (640, 480), 60.0, 5.0).unwrap_err();
        assert!(
            matches!(&e, Error::Usage(m) if m.contains("no such device")),
            "{e}"
        );
        // /dev/null opens but answers no V4L2 query.
        let e = Camera::open(Path::new("/dev/null"), (640, 480), 60.0, 5.0).unwrap_err();
        assert!(
            matches!(&e, Error::Usage(m) if m.contains("not a V4L2 device")),
            "{e}"
        );
    }
}
