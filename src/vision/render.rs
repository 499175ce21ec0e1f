//! Synthetic camera images with known truth: the morning's calibration photo of the wall with
//! its ArUco markers, chessboard photos for the lens's intrinsics, and the tracking camera's IR
//! frames of the drone's three LEDs.
//!
//! All are rendered through the full camera model ([`Camera`]: pose and OpenCV distortion):
//! every pixel integrates the scene over its area (supersampled where it is not uniform), then
//! the optics blur it (Gaussian), the sensor adds Gaussian noise, and values clip to 0-255.
//! The tests and benchmarks measure detectors against the truth these renderers know, and the
//! simulator uses them to give `calibrate` and `track` what a real camera would.

use super::aruco;
use super::camera::Camera;
use super::chessboard::Board;
use super::gray::Gray;
use crate::sim::rng::Noise;

/// An ArUco marker on the wall: its dictionary id, its centre (wall frame, metres) and the side
/// of its black square (metres). Edges run along the wall's axes, the marker upright.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallMarker {
    /// DICT_4X4_50 id, 0-49.
    pub id: u16,
    /// Centre `[x, y]`, metres.
    pub centre: [f64; 2],
    /// Side of the black square, metres.
    pub size: f64,
}

impl WallMarker {
    /// Its four corners on the wall in ArUco's order: top-left, top-right, bottom-right,
    /// bottom-left (as seen facing the wall), `[x, y]` metres.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let h = self.size / 2.0;
        let [x, y] = self.centre;
        [[x - h, y + h], [x + h, y + h], [x + h, y - h], [x - h, y - h]]
    }
}

/// How a photo is degraded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Degrade {
    /// Gaussian blur sigma, pixels (0: none).
    pub blur: f64,
    /// Sensor noise sigma, grey levels.
    pub noise: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for Degrade {
    fn default() -> Self {
        Degrade {
            blur: 0.7,
            noise: 2.0,
            seed: 1,
        }
    }
}

/// Grey levels of the calibration scene.
const WALL: f64 = 120.0;
const BLACK: f64 = 25.0;
const WHITE: f64 = 225.0;

/// The scene's brightness at a wall point: markers (with a white quiet zone one cell wide) on a
/// mid-grey wall.
fn wall_texture(markers: &[WallMarker], x: f64, y: f64) -> f64 {
    for m in markers {
        let cell = m.size / 6.0;
        let lx = x - (m.centre[0] - m.size / 2.0);
        let ly = (m.centre[1] + m.size / 2.0) - y;
        if lx < -cell || ly < -cell || lx >= m.size + cell || ly >= m.size + cell {
            continue;
        }
        if lx < 0.0 || ly < 0.0 || lx >= m.size || ly >= m.size {
            return WHITE;
        }
        let c = (lx / cell) as usize;
        let r = (ly / cell) as usize;
        return if aruco::marker_cell(m.id, r, c) {
            WHITE
        } else {
            BLACK
        };
    }
    WALL
}

/// Renders the calibration photo: the wall with `markers`, seen by `cam`.
pub fn marker_photo(cam: &Camera, markers: &[WallMarker], deg: Degrade) -> Gray {
    photo(
        cam,
        |x, y| wall_texture(markers, x, y),
        |c| straddles(markers, c),
        deg,
    )
}

/// Renders a chessboard lying in the plane `d = 0` (its inner corner `(c, r)` at
/// `(c * square, r * square)`, [`Board::corners`]) with a white margin one square wide, on a
/// mid-grey background: the photos `calibrate intrinsics` reads, with known truth.
pub fn chessboard_photo(cam: &Camera, board: &Board, deg: Degrade) -> Gray {
    let s = board.square;
    let (cols, rows) = (board.cols as f64, board.rows as f64);
    let texture = |x: f64, y: f64| {
        let (i, j) = ((x / s).floor(), (y / s).floor());
        if i < -2.0 || j < -2.0 || i > cols || j > rows {
            WALL
        } else if i < -1.0 || j < -1.0 || i > cols - 1.0 || j > rows - 1.0 {
            WHITE
        } else if (i + j).rem_euclid(2.0) == 0.0 {
            BLACK
        } else {
            WHITE
        }
    };
    // Every square's edges are grid lines: a pixel crossing one is supersampled.
    let crosses = |c: &[[f64; 2]; 4]| {
        let cell = |p: &[f64; 2]| ((p[0] / s).floor(), (p[1] / s).floor());
        let first = cell(&c[0]);
        c.iter().any(|p| cell(p) != first)
    };
    photo(cam, texture, crosses, deg)
}

/// Renders a plane `d = 0` whose brightness at `(x, y)` is `texture`, seen by `cam`: every
/// pixel is the mean of the texture over its footprint, supersampled where its corners disagree
/// or `crosses` (given the footprint's four corners on the plane) says an edge runs through it.
fn photo(
    cam: &Camera,
    texture: impl Fn(f64, f64) -> f64,
    crosses: impl Fn(&[[f64; 2]; 4]) -> bool,
    deg: Degrade,
) -> Gray {
    let (w, h) = (cam.k.width as usize, cam.k.height as usize);
    // Plane coordinates of every pixel corner (pixel (i, j) spans i-0.5..i+0.5).
    let gw = w + 1;
    let mut grid = vec![[f64::NAN; 2]; gw * (h + 1)];
    for j in 0..=h {
        for i in 0..=w {
            if let Some(p) = cam.pixel_to_plane(i as f64 - 0.5, j as f64 - 0.5, 0.0) {
                grid[j * gw + i] = [p[0], p[1]];
            }
        }
    }
    let mut img = vec![0f32; w * h];
    const SS: usize = 6;
    for j in 0..h {
        for i in 0..w {
            let c = [
                grid[j * gw + i],
                grid[j * gw + i + 1],
                grid[(j + 1) * gw + i],
                grid[(j + 1) * gw + i + 1],
            ];
            if c.iter().any(|p| p[0].is_nan()) {
                img[j * w + i] = 0.0;
                continue;
            }
            let v: Vec<f64> = c.iter().map(|p| texture(p[0], p[1])).collect();
            let val = if v.iter().all(|&a| a == v[0]) && !crosses(&c) {
                v[0]
            } else {
                let mut s = 0.0;
                for b in 0..SS {
                    let fy = (b as f64 + 0.5) / SS as f64;
                    for a in 0..SS {
                        let fx = (a as f64 + 0.5) / SS as f64;
                        let x = (c[0][0] * (1.0 - fx) + c[1][0] * fx) * (1.0 - fy)
                            + (c[2][0] * (1.0 - fx) + c[3][0] * fx) * fy;
                        let y = (c[0][1] * (1.0 - fx) + c[1][1] * fx) * (1.0 - fy)
                            + (c[2][1] * (1.0 - fx) + c[3][1] * fx) * fy;
                        s += texture(x, y);
                    }
                }
                s / (SS * SS) as f64
            };
            img[j * w + i] = val as f32;
        }
    }
    finish(img, w, h, deg)
}

/// True when a pixel (its four corners on the wall) could hold a marker cell boundary although
/// its corners agree: it is small against a cell, so only when a marker's corner lies inside.
fn straddles(markers: &[WallMarker], c: &[[f64; 2]; 4]) -> bool {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in c {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    markers.iter().any(|m| {
        let cell = m.size / 6.0;
        let (mx0, my1) = (
            m.centre[0] - m.size / 2.0 - cell,
            m.centre[1] + m.size / 2.0 + cell,
        );
        let inside = x1 > mx0 && x0 < mx0 + 8.0 * cell && y0 < my1 && y1 > my1 - 8.0 * cell;
        // Any grid line of the marker (7 + 2 lines each way) inside the pixel's box.
        inside
            && ((0..=8)
                .map(|k| mx0 + k as f64 * cell)
                .any(|gx| gx > x0 && gx < x1)
                || (0..=8)
                    .map(|k| my1 - k as f64 * cell)
                    .any(|gy| gy > y0 && gy < y1))
    })
}

/// Blur, noise, clip and quantise a float image.
pub(crate) fn finish(mut img: Vec<f32>, w: usize, h: usize, deg: Degrade) -> Gray {
    if deg.blur > 0.0 {
        gaussian_blur(&mut img, w, h, deg.blur);
    }
    let mut noise = Noise::new(deg.seed);
    let mut out = Gray::new(w, h);
    for (o, v) in out.data.iter_mut().zip(&img) {
        let n = if deg.noise > 0.0 {
            noise.gauss(deg.noise)
        } else {
            0.0
        };
        *o = (f64::from(*v) + n).round().clamp(0.0, 255.0) as u8;
    }
    out
}

/// Separable Gaussian blur in place, edges clamped.
pub(crate) fn gaussian_blur(img: &mut [f32], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / sum).collect();
    let mut tmp = vec![0f32; img.len()];
    for y in 0..h {
        let row = &img[y * w..(y + 1) * w];
        for x in 0..w {
            let mut s = 0.0;
            for (o, kv) in k.iter().enumerate() {
                let xx = (x as isize + o as isize - r).clamp(0, w as isize - 1) as usize;
                s += row[xx] * kv;
            }
            tmp[y * w + x] = s;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (o, kv) in k.iter().enumerate() {
                let yy = (y as isize + o as isize - r).clamp(0, h as isize - 1) as usize;
                s += tmp[yy * w + x] * kv;
            }
            img[y * w + x] = s;
        }
    }
}

/// What the IR camera sees in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct IrScene {
    /// The LEDs' centres at mid-exposure, wall frame, metres.
    pub leds: Vec<[f64; 3]>,
    /// The drone's velocity, wall frame, m/s (motion blur over the exposure).
    pub velocity: [f64; 3],
    /// Exposure time, s.
    pub exposure: f64,
    /// Spot size of an LED (optics and emitter), Gaussian sigma, pixels.
    pub led_sigma: f64,
    /// An LED's peak grey level before clipping (above 255 saturates, as bright LEDs do).
    pub led_peak: f64,
    /// LEDs lit in this frame.
    pub on: bool,
    /// Mean background grey level (sunlit wall through the IR filter).
    pub background: f64,
    /// Extra sunlight across the frame, grey levels from left to right.
    pub sun: f64,
    /// Sunlight glints: small bright specks at places fixed by `glint_seed`.
    pub glints: usize,
    /// Seed of the glints' places (the same seed: the same glints, as on a static wall).
    pub glint_seed: u64,
    /// The LEDs reflected by a window in the wall (mirrored in the wall plane), at this fraction
    /// of their brightness; `None`: no reflection.
    pub reflection: Option<f64>,
}

impl Default for IrScene {
    fn default() -> Self {
        IrScene {
            leds: Vec::new(),
            velocity: [0.0; 3],
            exposure: 0.002,
            led_sigma: 1.6,
            led_peak: 400.0,
            on: true,
            background: 40.0,
            sun: 30.0,
            glints: 12,
            glint_seed: 7,
            reflection: None,
        }
    }
}

/// Adds a Gaussian spot (clipped to 4.5 sigma).
fn add_spot(img: &mut [f32], w: usize, h: usize, c: [f64; 2], sigma: f64, peak: f64) {
    let r = (4.5 * sigma).ceil();
    let (x0, x1) = ((c[0] - r).floor().max(0.0), (c[0] + r).ceil().min(w as f64 - 1.0));
    let (y0, y1) = ((c[1] - r).floor().max(0.0), (c[1] + r).ceil().min(h as f64 - 1.0));
    if x1 < x0 || y1 < y0 {
        return;
    }
    let k = -1.0 / (2.0 * sigma * sigma);
    for y in y0 as usize..=y1 as usize {
        let dy = y as f64 - c[1];
        for x in x0 as usize..=x1 as usize {
            let dx = x as f64 - c[0];
            img[y * w + x] += (peak * ((dx * dx + dy * dy) * k).exp()) as f32;
        }
    }
}

/// The pixels of the LEDs as the renderer places them (mid-exposure projection): the truth a
/// detector is measured against.
pub fn led_pixels(cam: &Camera, s: &IrScene) -> Vec<Option<[f64; 2]>> {
    s.leds.iter().map(|p| cam.project(*p)).collect()
}

/// The glints of a scene in a `w` x `h` frame: centre (pixels), sigma (pixels), peak.
pub fn glints(w: usize, h: usize, s: &IrScene) -> Vec<([f64; 2], f64, f64)> {
    let mut g = Noise::new(s.glint_seed);
    (0..s.glints)
        .map(|_| {
            let c = [g.between(0.0, w as f64), g.between(0.0, h as f64)];
            let sigma = g.between(0.5, 1.4);
            (c, sigma, g.between(150.0, 450.0))
        })
        .collect()
}

/// Where other light (glints, the LEDs' reflection) falls near the LEDs: for each LED, the
/// distance in pixels from its pixel to the nearest other light source of the scene.
pub fn clearance(cam: &Camera, s: &IrScene) -> Vec<f64> {
    let (w, h) = (cam.k.width as usize, cam.k.height as usize);
    let mut others: Vec<[f64; 2]> = glints(w, h, s).into_iter().map(|g| g.0).collect();
    if s.reflection.is_some() {
        others.extend(s.leds.iter().filter_map(|p| cam.project([p[0], p[1], -p[2]])));
    }
    led_pixels(cam, s)
        .iter()
        .map(|p| match p {
            Some(p) => others
                .iter()
                .map(|o| (o[0] - p[0]).hypot(o[1] - p[1]))
                .fold(f64::INFINITY, f64::min),
            None => 0.0,
        })
        .collect()
}

/// Renders one IR frame.
pub fn ir_frame(cam: &Camera, s: &IrScene, deg: Degrade) -> Gray {
    let (w, h) = (cam.k.width as usize, cam.k.height as usize);
    let mut img = vec![0f32; w * h];
    for y in 0..h {
        let row = &mut img[y * w..(y + 1) * w];
        for (x, v) in row.iter_mut().enumerate() {
            *v = (s.background + s.sun * x as f64 / w as f64) as f32;
        }
    }
    for (c, sigma, peak) in glints(w, h, s) {
        add_spot(&mut img, w, h, c, sigma, peak);
    }
    if s.on {
        // Motion blur: the spot integrated over the exposure, symmetric about mid-exposure.
        const SUB: usize = 7;
        let mut draw = |p: [f64; 3], peak: f64| {
            for i in 0..SUB {
                let f = (i as f64 + 0.5) / SUB as f64 - 0.5;
                let q = [
                    p[0] + s.velocity[0] * s.exposure * f,
                    p[1] + s.velocity[1] * s.exposure * f,
                    p[2] + s.velocity[2] * s.exposure * f,
                ];
                if let Some(px) = cam.project(q) {
                    add_spot(&mut img, w, h, px, s.led_sigma, peak / SUB as f64);
                }
            }
        };
        for &p in &s.leds {
            draw(p, s.led_peak);
        }
        if let Some(f) = s.reflection {
            for &p in &s.leds {
                draw([p[0], p[1], -p[2]], s.led_peak * f);
            }
        }
    }
    finish(img, w, h, deg)
}

/// IR frames of one camera for a stream (the simulator's tracking camera at 60 Hz or more): the
/// scene of [`ir_frame`], rendered in about a millisecond instead of tens.
///
/// Equivalent by construction rather than pixel for pixel: the background varies linearly across
/// the frame, which the optical blur leaves unchanged; a Gaussian spot blurred by a Gaussian is a
/// Gaussian of the combined sigma with the same energy, so every spot (LED, reflection, glint) is
/// drawn already blurred (a glint smaller than a pixel is integrated, not point-sampled as
/// [`ir_frame`] does); and the sensor noise comes from a table of Gaussian draws entered at a
/// random row for each frame, so one pixel's noise is independent from frame to frame. A frame
/// is then the table's quantised background-plus-noise copied whole, with only the spots' boxes
/// computed.
#[derive(Debug, Clone)]
pub struct IrStream {
    w: usize,
    h: usize,
    blur: f64,
    rows: usize,
    noise: Vec<f32>,
    base: Vec<u8>,
    light: (f64, f64),
    background: Vec<f32>,
    draw: Noise,
    spots: Vec<f32>,
    boxes: Vec<[usize; 4]>,
}

impl IrStream {
    /// A stream for `cam`'s image size, degraded by `deg` (blur, noise, seed).
    pub fn new(cam: &Camera, deg: Degrade) -> IrStream {
        let (w, h) = (cam.k.width as usize, cam.k.height as usize);
        let mut g = Noise::new(deg.seed ^ 0x5EED_1A5E);
        // A table of the frame plus 251 rows (a prime, against patterns).
        let rows = h + 251;
        let noise = (0..w * rows)
            .map(|_| {
                if deg.noise > 0.0 {
                    g.gauss(deg.noise) as f32
                } else {
                    0.0
                }
            })
            .collect();
        IrStream {
            w,
            h,
            blur: deg.blur.max(0.0),
            rows,
            noise,
            base: Vec::new(),
            light: (f64::NAN, f64::NAN),
            background: Vec::new(),
            draw: g,
            spots: vec![0.0; w * h],
            boxes: Vec::new(),
        }
    }

    fn spot(&mut self, c: [f64; 2], sigma: f64, peak: f64) {
        let s2 = sigma * sigma + self.blur * self.blur;
        let s = s2.sqrt();
        let r = (4.5 * s).ceil();
        let (w, h) = (self.w as f64, self.h as f64);
        let (x0, x1) = ((c[0] - r).floor().max(0.0), (c[0] + r).ceil().min(w - 1.0));
        let (y0, y1) = ((c[1] - r).floor().max(0.0), (c[1] + r).ceil().min(h - 1.0));
        if x1 < x0 || y1 < y0 {
            return;
        }
        self.boxes
            .push([x0 as usize, y0 as usize, x1 as usize, y1 as usize]);
        add_spot(&mut self.spots, self.w, self.h, c, s, peak * sigma * sigma / s2);
    }

    /// Renders one frame of scene `s` as `cam` sees it.
    pub fn frame(&mut self, cam: &Camera, s: &IrScene) -> Gray {
        let (w, h) = (self.w, self.h);
        if self.light != (s.background, s.sun) {
            self.light = (s.background, s.sun);
            self.background = (0..w)
                .map(|x| (s.background + s.sun * x as f64 / w as f64) as f32)
                .collect();
            let bg = &self.background;
            self.base = self
                .noise
                .iter()
                .enumerate()
                .map(|(i, n)| quantise(bg[i % w] + n))
                .collect();
        }
        for (c, sigma, peak) in glints(w, h, s) {
            self.spot(c, sigma, peak);
        }
        if s.on {
            const SUB: usize = 7;
            let mut lights: Vec<([f64; 3], f64)> = s.leds.iter().map(|&p| (p, s.led_peak)).collect();
            if let Some(f) = s.reflection {
                lights.extend(s.leds.iter().map(|&p| ([p[0], p[1], -p[2]], s.led_peak * f)));
            }
            for (p, peak) in lights {
                for i in 0..SUB {
                    let f = (i as f64 + 0.5) / SUB as f64 - 0.5;
                    let q = [
                        p[0] + s.velocity[0] * s.exposure * f,
                        p[1] + s.velocity[1] * s.exposure * f,
                        p[2] + s.velocity[2] * s.exposure * f,
                    ];
                    if let Some(px) = cam.project(q) {
                        self.spot(px, s.led_sigma, peak / SUB as f64);
                    }
                }
            }
        }
        let off = w * (self.draw.uniform() * (self.rows - h) as f64) as usize;
        let mut out = Gray::new(w, h);
        out.data.copy_from_slice(&self.base[off..off + w * h]);
        for &[x0, y0, x1, y1] in &self.boxes {
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let i = y * w + x;
                    out.data[i] = quantise(self.background[x] + self.noise[off + i] + self.spots[i]);
                }
            }
        }
        for [x0, y0, x1, y1] in self.boxes.drain(..) {
            for y in y0..=y1 {
                self.spots[y * w + x0..=y * w + x1].fill(0.0);
            }
        }
        out
    }
}

/// A grey level: clamped, then rounded by truncation (`f32::round` is a library call here).
fn quantise(v: f32) -> u8 {
    (v.clamp(0.0, 255.0) + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::super::camera::{Intrinsics, Pose};
    use super::*;

    fn camera() -> Camera {
        Camera {
            k: Intrinsics {
                fx: 800.0,
                fy: 800.0,
                cx: 319.5,
                cy: 239.5,
                dist: vec![-0.04, 0.0, 0.0, 0.0, 0.0],
                width: 640,
                height: 480,
            },
            pose: Pose::looking([2.0, 1.5, 6.0], [0.0, 0.1, -1.0]),
        }
    }

    #[test]
    fn the_stream_renders_the_scene_of_the_slow_renderer() {
        let cam = camera();
        let scene = IrScene {
            leds: vec![[1.85, 2.0, 0.6], [2.0, 2.0, 0.6], [2.15, 2.0, 0.6]],
            velocity: [0.5, 0.0, 0.0],
            reflection: Some(0.3),
            // Glints are point-sampled by the slow renderer (aliased below a pixel's sigma).
            glints: 0,
            ..IrScene::default()
        };
        let deg = Degrade {
            noise: 0.0,
            ..Degrade::default()
        };
        let slow = ir_frame(&cam, &scene, deg);
        let fast = IrStream::new(&cam, deg).frame(&cam, &scene);
        // Away from the frame's edges (where the slow blur clamps) the two agree to a grey level
        // or two; the spots are where they differ most.
        let mut worst = 0i32;
        for y in 4..476 {
            for x in 4..636 {
                let d = i32::from(slow.at(x, y)) - i32::from(fast.at(x, y));
                worst = worst.max(d.abs());
            }
        }
        assert!(worst <= 3, "the renderers differ by {worst} grey levels");
        // And the LEDs are lit where the camera model puts them.
        for p in led_pixels(&cam, &scene).into_iter().flatten() {
            assert_eq!(fast.at(p[0].round() as usize, p[1].round() as usize), 255);
        }
    }

    #[test]
    fn consecutive_frames_have_independent_noise() {
        let cam = camera();
        let deg = Degrade::default();
        let mut s = IrStream::new(&cam, deg);
        let a = s.frame(&cam, &IrScene::default());
        let b = s.frame(&cam, &IrScene::default());
        let same = a.data.iter().zip(&b.data).filter(|(p, q)| p == q).count();
        // Noise sigma 2 grey levels: two independent draws round to the same level ~14% of the
        // time (the same noise: every pixel).
        let f = same as f64 / a.data.len() as f64;
        assert!((0.1..0.2).contains(&f), "{f} of the pixels equal");
    }
}
