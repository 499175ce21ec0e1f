//! Bright-blob detection for the IR LEDs: threshold, grouping of bright pixels, and
//! intensity-weighted centroids, in one pass over the frame or a region of interest.
//!
//! The frame is scanned row by row in 64-byte chunks; a chunk with no pixel at the threshold
//! (nearly all of an IR-filtered frame) costs eight word-wide (SWAR) tests. Bright pixels form
//! horizontal runs, and runs that touch (8-connected) across neighbouring rows are joined by
//! union-find, so a blob's pixels are visited once. Each pixel above the threshold `T` weighs
//! `I - T + 1` in the centroid, which keeps the weights of a blob's symmetric rim symmetric and
//! suppresses pixels that only just pass.
//!
//! Coordinates are pixels with pixel centres at integers (OpenCV's convention).

/// A bright blob.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Intensity-weighted centroid x, pixels.
    pub x: f64,
    /// Intensity-weighted centroid y, pixels.
    pub y: f64,
    /// Pixels above the threshold.
    pub area: u32,
    /// Sum of the weights (brightness above the threshold).
    pub weight: f64,
    /// Brightest pixel.
    pub peak: u8,
    /// Bounding box `[x0, y0, x1, y1]`, inclusive.
    pub bbox: [u32; 4],
}

/// A rectangle of the frame, `x0..x1` by `y0..y1` (exclusive ends), pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl Roi {
    /// The whole frame.
    pub fn full(width: usize, height: usize) -> Roi {
        Roi {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// The box around `[x0, y0, x1, y1]` grown by `margin`, clipped to the frame.
    pub fn around(b: [f64; 4], margin: f64, width: usize, height: usize) -> Roi {
        let c = |v: f64, max: usize| (v.max(0.0) as usize).min(max);
        Roi {
            x0: c((b[0] - margin).floor(), width),
            y0: c((b[1] - margin).floor(), height),
            x1: c((b[2] + margin).ceil() + 1.0, width),
            y1: c((b[3] + margin).ceil() + 1.0, height),
        }
    }

    /// Pixels inside.
    pub fn area(&self) -> usize {
        self.x1.saturating_sub(self.x0) * self.y1.saturating_sub(self.y0)
    }
}

#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
    sw: u64,
    swx: u64,
    peak: u8,
}

/// Reusable blob detector (its buffers survive between frames).
#[derive(Debug, Clone)]
pub struct Detector {
    /// Pixels at or above this grey level are bright.
    pub threshold: u8,
    /// Most runs kept per frame: a frame washed out by sunlight stops here instead of growing
    /// without bound ([`Detector::saturated`] then says so).
    pub max_runs: usize,
    runs: Vec<Run>,
    parent: Vec<u32>,
    slot: Vec<u32>,
    blobs: Vec<Blob>,
    saturated: bool,
}

const CHUNK: usize = 64;

impl Detector {
    /// A detector with a threshold.
    pub fn new(threshold: u8) -> Detector {
        Detector {
            threshold,
            max_runs: 100_000,
            runs: Vec::new(),
            parent: Vec::new(),
            slot: Vec::new(),
            blobs: Vec::new(),
            saturated: false,
        }
    }

    /// True when the last frame had more bright runs than [`Detector::max_runs`].
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// The blobs of `img` (row-major, `width` wide) inside `roi`.
    pub fn detect(&mut self, img: &[u8], width: usize, roi: Roi) -> &[Blob] {
        let t = self.threshold;
        self.runs.clear();
        self.parent.clear();
        self.blobs.clear();
        self.saturated = false;
        let height = img.len() / width.max(1);
        let roi = Roi {
            x0: roi.x0.min(width),
            x1: roi.x1.min(width),
            y0: roi.y0.min(height),
            y1: roi.y1.min(height),
        };
        if roi.area() == 0 {
            return &self.blobs;
        }
        let mut prev = 0..0usize;
        // Full-width regions are contiguous: blocks of rows are tested with one vectorised max
        // (few horizontal reductions, a streaming read), and a dark block is skipped whole.
        let contiguous = roi.x0 == 0 && roi.x1 == width;
        const BLOCK: usize = 8;
        let mut y = roi.y0;
        while y < roi.y1 {
            if contiguous && y.is_multiple_of(BLOCK) && y + BLOCK <= roi.y1 {
                let block = &img[y * width..(y + BLOCK) * width];
                if block.iter().fold(0u8, |a, &b| a.max(b)) < t {
                    prev = self.runs.len()..self.runs.len();
                    y += BLOCK;
                    continue;
                }
            }
            let row = &img[y * width + roi.x0..y * width + roi.x1];
            let start = self.runs.len();
            // Most rows hold nothing bright: one vectorised max over the row says so.
            if row.iter().fold(0u8, |a, &b| a.max(b)) >= t {
                scan_row(row, t, y as u32, roi.x0 as u32, &mut self.runs);
            }
            let cur = start..self.runs.len();
            for i in cur.clone() {
                self.parent.push(i as u32);
            }
            // Join runs of this row to the runs of the previous row they touch.
            let (mut i, mut j) = (cur.start, prev.start);
            while i < cur.end && j < prev.end {
                let (a, b) = (self.runs[i], self.runs[j]);
                if b.x1 + 1 < a.x0 {
                    j += 1;
                } else if a.x1 + 1 < b.x0 {
                    i += 1;
                } else {
                    union(&mut self.parent, i as u32, j as u32);
                    if a.x1 < b.x1 {
                        i += 1;
                    } else {
                        j += 1;
                    }
                }
            }
            prev = cur;
            if self.runs.len() > self.max_runs {
                self.saturated = true;
                break;
            }
            y += 1;
        }
        // Gather each component's sums.
        self.slot.clear();
        self.slot.resize(self.runs.len(), u32::MAX);
        let mut acc: Vec<(u64, u64, u64, u32, u8, [u32; 4])> = Vec::new();
        for i in 0..self.runs.len() {
            let r = find(&mut self.parent, i as u32) as usize;
            let k = if self.slot[r] == u32::MAX {
                self.slot[r] = acc.len() as u32;
                acc.push((0, 0, 0, 0, 0, [u32::MAX, u32::MAX, 0, 0]));
                acc.len() - 1
            } else {
                self.slot[r] as usize
            };
            let run = self.runs[i];
            let a = &mut acc[k];
            a.0 += run.sw;
            a.1 += run.swx;
            a.2 += run.sw * u64::from(run.y);
            a.3 += run.x1 - run.x0 + 1;
            a.4 = a.4.max(run.peak);
            a.5 = [
                a.5[0].min(run.x0),
                a.5[1].min(run.y),
                a.5[2].max(run.x1),
                a.5[3].max(run.y),
            ];
        }
        self.blobs
            .extend(acc.iter().map(|&(sw, swx, swy, area, peak, bbox)| Blob {
                x: swx as f64 / sw as f64,
                y: swy as f64 / sw as f64,
                area,
                weight: sw as f64,
                peak,
                bbox,
            }));
        &self.blobs
    }
}

const LO: u64 = 0x0101_0101_0101_0101;
const HI: u64 = 0x8080_8080_8080_8080;

/// True when any byte of the word is `>= t` (SWAR: eight pixels in a few integer operations).
/// For `t > 128`: a byte qualifies when its top bit is set and its low 7 bits plus `256 - t`
/// reach 128, added lane by lane without carries. For `t <= 128`: the classic "has a byte
/// greater than `t - 1`" test, exact as an "any" test (a carry between lanes only comes from a
/// byte that qualifies already).
#[inline(always)]
fn word_hot(x: u64, t: u8) -> u64 {
    if t > 128 {
        let add = LO * (256 - u64::from(t));
        ((x & !HI) + add) & (x & HI)
    } else {
        let n = u64::from(t.max(1) - 1);
        (x.wrapping_add(LO * (127 - n)) | x) & HI
    }
}

/// True when any pixel of the chunk is `>= t`.
#[inline(always)]
fn chunk_hot(c: &[u8], t: u8) -> bool {
    if t == 0 {
        return !c.is_empty();
    }
    let mut words = c.chunks_exact(8);
    let mut acc = 0u64;
    for w in &mut words {
        acc |= word_hot(u64::from_le_bytes(w.try_into().expect("8 bytes")), t);
    }
    acc != 0 || words.remainder().iter().any(|&p| p >= t)
}

/// Appends the runs of bright pixels of one row.
fn scan_row(row: &[u8], t: u8, y: u32, x_base: u32, runs: &mut Vec<Run>) {
    let mut open: Option<Run> = None;
    for (ci, chunk) in row.chunks(CHUNK).enumerate() {
        let base = (ci * CHUNK) as u32 + x_base;
        if !chunk_hot(chunk, t) {
            if let Some(r) = open.take() {
                runs.push(r);
            }
            continue;
        }
        for (i, &p) in chunk.iter().enumerate() {
            let x = base + i as u32;
            if p >= t {
                let w = u64::from(p - t) + 1;
                let r = open.get_or_insert(Run {
                    y,
                    x0: x,
                    x1: x,
                    sw: 0,
                    swx: 0,
                    peak: 0,
                });
                r.x1 = x;
                r.sw += w;
                r.swx += w * u64::from(x);
                r.peak = r.peak.max(p);
            } else if let Some(r) = open.take() {
                runs.push(r);
            }
        }
    }
    if let Some(r) = open {
        runs.push(r);
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

/// `a - b` per pixel, saturating at 0, over `roi`: the LED-on frame minus the LED-off frame
/// (sunlight, which both frames share, cancels). Pixels outside `roi` are left as they are.
pub fn difference(on: &[u8], off: &[u8], width: usize, roi: Roi, out: &mut Vec<u8>) {
    out.resize(on.len(), 0);
    for y in roi.y0..roi.y1 {
        let s = y * width + roi.x0;
        let e = y * width + roi.x1;
        for ((o, &a), &b) in out[s..e].iter_mut().zip(&on[s..e]).zip(&off[s..e]) {
            *o = a.saturating_sub(b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(w: usize, h: usize, spots: &[(f64, f64, f64, f64)]) -> Vec<u8> {
        let mut img = vec![20u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut v = 20.0;
                for &(cx, cy, s, peak) in spots {
                    let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                    v += peak * (-d2 / (2.0 * s * s)).exp();
                }
                img[y * w + x] = v.min(255.0) as u8;
            }
        }
        img
    }

    #[test]
    fn blobs_have_weighted_centroids_areas_and_boxes() {
        let (w, h) = (200, 120);
        let img = frame(w, h, &[(50.3, 40.7, 2.0, 230.0), (150.8, 90.2, 1.5, 200.0)]);
        let mut d = Detector::new(100);
        let mut blobs = d.detect(&img, w, Roi::full(w, h)).to_vec();
        blobs.sort_by(|a, b| a.x.total_cmp(&b.x));
        assert_eq!(blobs.len(), 2);
        assert!(
            (blobs[0].x - 50.3).abs() < 0.05 && (blobs[0].y - 40.7).abs() < 0.05,
            "{:?}",
            blobs[0]
        );
        assert!(
            (blobs[1].x - 150.8).abs() < 0.05 && (blobs[1].y - 90.2).abs() < 0.05,
            "{:?}",
            blobs[1]
        );
        assert!(blobs[0].area > blobs[1].area);
        assert!(blobs[0].bbox[0] <= 50 && blobs[0].bbox[2] >= 51);
    }

    #[test]
    fn a_region_of_interest_sees_only_its_blobs_and_touching_runs_join() {
        let (w, h) = (300, 100);
        // A ring-ish U shape joins through its bottom row: one blob.
        let mut img = vec![0u8; w * h];
        for y in 10..30 {
            img[y * w + 100] = 255;
            img[y * w + 110] = 255;
        }
        for x in 100..=110 {
            img[30 * w + x] = 255;
        }
        // A diagonal chain: 8-connected.
        for i in 0..10 {
            img[(50 + i) * w + 200 + i] = 255;
        }
        let mut d = Detector::new(128);
        assert_eq!(d.detect(&img, w, Roi::full(w, h)).len(), 2);
        let roi = Roi {
            x0: 150,
            y0: 0,
            x1: 300,
            y1: 100,
        };
        let b = d.detect(&img, w, roi);
        assert_eq!(b.len(), 1);
        assert!((b[0].x - 204.5).abs() < 1e-9 && b[0].area == 10);
        // Runs that cross a 64-byte chunk boundary stay one run.
        let mut img = vec![0u8; w * 2];
        for x in 60..70 {
            img[w + x] = 200;
        }
        let b = d.detect(&img, w, Roi::full(w, 2));
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].area, 10);
        assert!((b[0].x - 64.5).abs() < 1e-9);
    }

    #[test]
    fn a_washed_out_frame_stops_at_the_run_cap() {
        let (w, h) = (64, 64);
        let img: Vec<u8> = (0..w * h).map(|i| if i % 2 == 0 { 255 } else { 0 }).collect();
        let mut d = Detector::new(128);
        d.max_runs = 100;
        d.detect(&img, w, Roi::full(w, h));
        assert!(d.saturated());
    }

    #[test]
    fn the_word_test_agrees_with_a_byte_by_byte_test_for_every_threshold() {
        let mut n = crate::sim::rng::Noise::new(2);
        for t in 0..=255u8 {
            for _ in 0..300 {
                let bytes: [u8; 8] = std::array::from_fn(|_| {
                    (n.uniform() * 256.0) as u8 / if n.uniform() < 0.5 { 1 } else { 3 }
                });
                let want = bytes.iter().any(|&b| b >= t);
                assert_eq!(chunk_hot(&bytes, t), want, "t {t} bytes {bytes:?}");
            }
            for b in [t, t.saturating_sub(1)] {
                let bytes = [0, 0, 0, b, 0, 0, 0, 0];
                assert_eq!(chunk_hot(&bytes, t), b >= t, "t {t} byte {b}");
            }
        }
    }

    #[test]
    fn differencing_cancels_what_both_frames_share() {
        let on = vec![200u8, 250, 10];
        let off = vec![200u8, 50, 30];
        let mut out = Vec::new();
        difference(&on, &off, 3, Roi::full(3, 1), &mut out);
        assert_eq!(out, vec![0, 200, 0]);
    }
}
