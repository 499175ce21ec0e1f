//! ArUco marker detection (OpenCV's DICT_4X4_50) with subpixel corners.
//!
//! The pipeline, as OpenCV's `aruco` module runs it in outline but with its own corner step:
//! 1. adaptive threshold at a few window sizes (a pixel is dark when it is [`Params::c`] levels
//!    below its window's mean, from an integral image);
//! 2. connected dark regions whose convex hull is a quadrilateral of plausible size;
//! 3. each edge relocated to subpixel precision: along the edge, the 50% crossing of the
//!    black-to-white profile across it (unbiased under symmetric blur), a total-least-squares line
//!    through those points in *undistorted* coordinates when intrinsics are given (edges are
//!    straight there), and the corners as the lines' intersections;
//! 4. the 6x6 grid sampled through the quad's homography, cells split into black and white by
//!    Otsu's threshold, the black border checked and the 4x4 bits matched against the
//!    dictionary in all four rotations, correcting up to one bit as OpenCV does.
//!
//! Corners come in ArUco's order: the marker's top-left, top-right, bottom-right, bottom-left,
//! pixel centres at integer coordinates (OpenCV's convention).

use super::camera::Intrinsics;
use super::gray::Gray;

/// OpenCV's DICT_4X4_50: the 4x4 inner bits of each id, row-major from the top-left, most
/// significant bit first, white = 1.
pub const DICT_4X4_50: [u16; 50] = [
    0xb532, 0x0f9a, 0x332d, 0x9946, 0x549e, 0x79cd, 0x9e2e, 0xc4f2, 0xfeda, 0xcf56, 0xf991, 0x11a7, 0x0eb7,
    0x2a0f, 0x24b1, 0x263e, 0x4665, 0x6600, 0x6c5e, 0x76af, 0x868b, 0xb02b, 0xccd5, 0xdd82, 0xfe47, 0x9471,
    0xace4, 0xa554, 0x2123, 0x346f, 0x4415, 0x57b2, 0x9ecf, 0xf0cb, 0x08ae, 0x0929, 0x1875, 0x04ff, 0x0df6,
    0x1c5a, 0x1718, 0x2a28, 0x328c, 0x38b2, 0x24e8, 0x2eeb, 0x2d3f, 0x4b64, 0x502e, 0x5013,
];

/// True when cell `(row, col)` of marker `id`'s 6x6 grid (border included) is white.
pub fn marker_cell(id: u16, row: usize, col: usize) -> bool {
    if row == 0 || col == 0 || row >= 5 || col >= 5 {
        return false;
    }
    let bit = 15 - ((row - 1) * 4 + (col - 1));
    (DICT_4X4_50[id as usize % 50] >> bit) & 1 == 1
}

/// A detected marker.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Dictionary id.
    pub id: u16,
    /// Corners in ArUco's order (top-left, top-right, bottom-right, bottom-left), pixels.
    pub corners: [[f64; 2]; 4],
    /// Bits that differed from the dictionary's code (0 or 1).
    pub hamming: u32,
}

impl Detection {
    /// The centre of the four corners, pixels.
    pub fn centre(&self) -> [f64; 2] {
        let mut c = [0.0; 2];
        for p in &self.corners {
            c[0] += p[0] / 4.0;
            c[1] += p[1] / 4.0;
        }
        c
    }
}

/// Detection parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Adaptive threshold windows, pixels (odd).
    pub windows: Vec<usize>,
    /// How far below the window mean a dark pixel is, grey levels.
    pub c: f64,
    /// Smallest marker side, pixels.
    pub min_side: f64,
    /// Largest marker side as a fraction of the image's smaller side.
    pub max_side_fraction: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            windows: vec![15, 41, 101],
            c: 7.0,
            min_side: 14.0,
            max_side_fraction: 0.9,
        }
    }
}

/// Detects DICT_4X4_50 markers. With intrinsics, edges are fitted as straight lines in
/// undistorted coordinates (the right model for a real lens); without, in pixels.
pub fn detect(img: &Gray, k: Option<&Intrinsics>, p: &Params) -> Vec<Detection> {
    let (w, h) = (img.width, img.height);
    if w < 8 || h < 8 {
        return Vec::new();
    }
    let integral = integral_image(img);
    let mut found: Vec<(Detection, f64)> = Vec::new();
    let max_side = p.max_side_fraction * w.min(h) as f64;
    for &win in &p.windows {
        let r = (win / 2).max(1);
        let runs = dark_runs(img, &integral, r, p.c);
        for comp in components(&runs, w, h) {
            let Some(q) = quad_of(&comp) else { continue };
            let sides: Vec<f64> = (0..4).map(|i| dist(q[i], q[(i + 1) % 4])).collect();
            let (smin, smax) = sides
                .iter()
                .fold((f64::MAX, 0f64), |(a, b), &s| (a.min(s), b.max(s)));
            if smin < p.min_side || smax > max_side || smax > 4.0 * smin {
                continue;
            }
            // Decode at the rough corners first (cells are read in their middle half, so a
            // pixel of error does not matter): most dark quadrilaterals are not markers.
            let Some((mut det, contrast)) = decode(img, q) else {
                continue;
            };
            // The same marker found at another window size refines to the same corners.
            let c = det.centre();
            if found
                .iter()
                .any(|(d, _)| d.id == det.id && dist(d.centre(), c) < 0.25 * smin)
            {
                continue;
            }
            let Some(refined) = refine_quad(img, k, det.corners) else {
                continue;
            };
            det.corners = refined;
            found.push((det, contrast));
        }
    }
    let mut out: Vec<Detection> = found.into_iter().map(|(d, _)| d).collect();
    out.sort_by(|a, b| a.id.cmp(&b.id).then(a.corners[0][1].total_cmp(&b.corners[0][1])));
    out
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The summed-area table, `(w + 1) x (h + 1)`, in wrapping 32-bit arithmetic: its entries may
/// wrap on a large bright image, but a window's sum (four entries added and subtracted, modulo
/// 2^32) is exact for any window under 16.8 million pixels ([`MAX_RADIUS`] keeps the
/// threshold's windows far below that).
fn integral_image(img: &Gray) -> Vec<u32> {
    let (w, h) = (img.width, img.height);
    let stride = w + 1;
    let mut s = vec![0u32; stride * (h + 1)];
    for (y, px) in img.data.chunks_exact(w).take(h).enumerate() {
        let (done, rest) = s.split_at_mut((y + 1) * stride);
        let above = &done[y * stride + 1..];
        let here = &mut rest[1..stride];
        let mut row = 0u32;
        for ((o, &a), &p) in here.iter_mut().zip(above).zip(px) {
            row = row.wrapping_add(u32::from(p));
            *o = a.wrapping_add(row);
        }
    }
    s
}

/// The largest threshold window's half-width, pixels: `511 (2r + 1)^2 < 2^32` (a window
/// wider than 2897 pixels says nothing a smaller one does not).
const MAX_RADIUS: usize = 1448;

/// Runs `(y, x0, x1)` of dark pixels, row by row: a pixel is dark when it is below the mean of
/// its (2r+1)^2 window (clipped at the edges) minus `c`, tested in integers as
/// `(pixel + c) * n < sum`.
///
/// Each row is first tested into a byte mask (in the interior, where the window is whole, a
/// branch-free loop the compiler vectorises), then scanned for runs eight bytes at a time.
fn dark_runs(img: &Gray, s: &[u32], r: usize, c: f64) -> Vec<(usize, usize, usize)> {
    let (w, h) = (img.width, img.height);
    // `(p + c) * n` with p + c <= 511 stays in 32 bits for windows of up to 2897^2 pixels.
    let r = r.min(MAX_RADIUS);
    // No pixel is 255 levels below its window's mean: a larger `c` finds nothing either way,
    // and keeps `(p + c) * n` inside 32 bits.
    let c = c.clamp(0.0, 256.0).round() as u32;
    let stride = w + 1;
    let mut runs = Vec::new();
    let mut mask = vec![0u8; w];
    // The interior columns: x - r >= 0 and x + r + 1 <= w.
    let (lo, hi) = (r.min(w), w.saturating_sub(r).max(r.min(w)));
    for y in 0..h {
        let y0 = y.saturating_sub(r);
        let y1 = (y + r + 1).min(h);
        let (top, bot) = (
            &s[y0 * stride..(y0 + 1) * stride],
            &s[y1 * stride..(y1 + 1) * stride],
        );
        let px = &img.data[y * w..(y + 1) * w];
        let rows = (y1 - y0) as u32;
        let edge = |x: usize| {
            let x0 = x.saturating_sub(r);
            let x1 = (x + r + 1).min(w);
            let sum = bot[x1]
                .wrapping_sub(bot[x0])
                .wrapping_sub(top[x1])
                .wrapping_add(top[x0]);
            let n = rows * (x1 - x0) as u32;
            u8::from((u32::from(px[x]) + c) * n < sum)
        };
        for x in (0..lo).chain(hi..w) {
            mask[x] = edge(x);
        }
        if hi > lo {
            let m = hi - lo;
            let n = rows * (2 * r + 1) as u32;
            let (b1, b0) = (&bot[lo + r + 1..][..m], &bot[lo - r..][..m]);
            let (t1, t0) = (&top[lo + r + 1..][..m], &top[lo - r..][..m]);
            let (p, out) = (&px[lo..hi], &mut mask[lo..hi]);
            for i in 0..m {
                let sum = b1[i].wrapping_sub(b0[i]).wrapping_sub(t1[i]).wrapping_add(t0[i]);
                out[i] = u8::from((u32::from(p[i]) + c) * n < sum);
            }
        }
        mask_runs(&mask, y, &mut runs);
    }
    runs
}

/// Appends the runs of ones in one row's 0/1 `mask` as `(y, x0, x1)`, skipping eight bytes at a
/// time where nothing changes.
fn mask_runs(mask: &[u8], y: usize, runs: &mut Vec<(usize, usize, usize)>) {
    const ONES: u64 = 0x0101_0101_0101_0101;
    let w = mask.len();
    let mut open: Option<usize> = None;
    let mut x = 0;
    while x < w {
        if x + 8 <= w {
            let word = u64::from_le_bytes(mask[x..x + 8].try_into().expect("eight bytes"));
            let same = if open.is_some() { ONES } else { 0 };
            if word == same {
                x += 8;
                continue;
            }
        }
        match (mask[x] != 0, open) {
            (true, None) => open = Some(x),
            (false, Some(x0)) => {
                runs.push((y, x0, x - 1));
                open = None;
            }
            _ => {}
        }
        x += 1;
    }
    if let Some(x0) = open {
        runs.push((y, x0, w - 1));
    }
}

/// A dark region: for each row it spans, the leftmost and rightmost pixel.
struct Component {
    extremes: Vec<(usize, usize, usize)>,
    touches_edge: bool,
}

/// 8-connected dark regions, each as its rows' extremes: the runs (in row order) joined to the
/// touching runs of the row above by union-find.
fn components(runs: &[(usize, usize, usize)], w: usize, h: usize) -> Vec<Component> {
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut prev = 0..0;
    let mut start = 0;
    while start < runs.len() {
        let y = runs[start].0;
        let mut end = start;
        while end < runs.len() && runs[end].0 == y {
            end += 1;
        }
        let cur = start..end;
        if prev.start < prev.end && runs[prev.start].0 + 1 != y {
            prev = 0..0;
        }
        let (mut i, mut j) = (cur.start, prev.start);
        while i < cur.end && j < prev.end {
            let (a, b) = (runs[i], runs[j]);
            if b.2 + 1 < a.1 {
                j += 1;
            } else if a.2 + 1 < b.1 {
                i += 1;
            } else {
                let (ra, rb) = (find(&mut parent, i), find(&mut parent, j));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
                if a.2 < b.2 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        prev = cur;
        start = end;
    }
    // Each component's rows, in row order (runs come in row order).
    let mut slot = vec![usize::MAX; runs.len()];
    let mut comps: Vec<(Component, usize)> = Vec::new();
    for (i, &(y, x0, x1)) in runs.iter().enumerate() {
        let r = find(&mut parent, i);
        if slot[r] == usize::MAX {
            slot[r] = comps.len();
            comps.push((
                Component {
                    extremes: Vec::new(),
                    touches_edge: false,
                },
                0,
            ));
        }
        let (c, area) = &mut comps[slot[r]];
        *area += x1 - x0 + 1;
        if x0 == 0 || x1 == w - 1 || y == 0 || y == h - 1 {
            c.touches_edge = true;
        }
        match c.extremes.last_mut() {
            Some(e) if e.0 == y => {
                e.1 = e.1.min(x0);
                e.2 = e.2.max(x1);
            }
            _ => c.extremes.push((y, x0, x1)),
        }
    }
    comps
        .into_iter()
        .filter(|(c, area)| *area >= 40 && c.extremes.len() >= 8)
        .map(|(c, _)| c)
        .collect()
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The quadrilateral a region's convex hull is, corners ordered clockwise on screen; `None` when
/// the hull is far from a quadrilateral.
fn quad_of(c: &Component) -> Option<[[f64; 2]; 4]> {
    if c.touches_edge {
        return None;
    }
    // Pixel squares' outer corners, so that the hull is the region's outline.
    let mut pts: Vec<[f64; 2]> = Vec::with_capacity(c.extremes.len() * 4);
    for &(y, a, b) in &c.extremes {
        let (y, a, b) = (y as f64, a as f64, b as f64);
        pts.extend([
            [a - 0.5, y - 0.5],
            [a - 0.5, y + 0.5],
            [b + 0.5, y - 0.5],
            [b + 0.5, y + 0.5],
        ]);
    }
    pts.sort_by(|p, q| p[0].total_cmp(&q[0]).then(p[1].total_cmp(&q[1])));
    pts.dedup();
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    if hull.len() < 4 {
        return None;
    }
    let n = hull.len() as f64;
    let cen = hull
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let far = |from: [f64; 2]| {
        *hull
            .iter()
            .max_by(|a, b| dist(**a, from).total_cmp(&dist(**b, from)))
            .expect("the hull has points")
    };
    let p0 = far(cen);
    let p2 = far(p0);
    let side = |s: f64| {
        *hull
            .iter()
            .max_by(|a, b| (s * cross(p0, p2, **a)).total_cmp(&(s * cross(p0, p2, **b))))
            .expect("the hull has points")
    };
    let (p1, p3) = (side(1.0), side(-1.0));
    let mut q = [p0, p1, p2, p3];
    let area = |q: &[[f64; 2]; 4]| {
        (0..4)
            .map(|i| q[i][0] * q[(i + 1) % 4][1] - q[(i + 1) % 4][0] * q[i][1])
            .sum::<f64>()
            / 2.0
    };
    if area(&q) < 0.0 {
        q.swap(1, 3);
    }
    let hull_area = (0..hull.len())
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
        / 2.0;
    let qa = area(&q);
    // A marker's hull is its quad; anything whose hull the quad covers badly is not one.
    if qa <= 0.0 || qa < 0.88 * hull_area {
        return None;
    }
    Some(q)
}

/// A point of a line fit: normalised undistorted coordinates with intrinsics, else pixels.
fn to_line_space(k: Option<&Intrinsics>, p: [f64; 2]) -> [f64; 2] {
    match k {
        Some(k) => k.undistort(p[0], p[1]),
        None => p,
    }
}

fn from_line_space(k: Option<&Intrinsics>, p: [f64; 2]) -> [f64; 2] {
    match k {
        Some(k) => k.to_pixel(p[0], p[1]),
        None => p,
    }
}

/// Relocates each edge of a quad (clockwise, black inside) to subpixel precision and returns
/// the corners as the intersections of the fitted edge lines.
fn refine_quad(img: &Gray, k: Option<&Intrinsics>, q: [[f64; 2]; 4]) -> Option<[[f64; 2]; 4]> {
    let mut q = q;
    for pass in 0..3 {
        let mut lines = [[0.0f64; 3]; 4];
        for i in 0..4 {
            let (a, b) = (q[i], q[(i + 1) % 4]);
            let len = dist(a, b);
            let cell = len / 6.0;
            // Profile half-length: within the black border and the white quiet zone (one cell
            // each), wide enough for the initial error.
            let reach = if pass == 0 {
                (0.8 * cell).min(8.0)
            } else {
                (0.6 * cell).min(5.0)
            };
            let t = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
            // Clockwise on screen with y down: the outward normal is (t.y, -t.x).
            let n = [t[1], -t[0]];
            let count = (len * 0.8).clamp(8.0, 200.0) as usize;
            let mut pts = Vec::with_capacity(count);
            for j in 0..count {
                let s = 0.1 + 0.8 * (j as f64 + 0.5) / count as f64;
                let base = [a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s];
                if let Some(off) = edge_crossing(img, base, n, reach) {
                    pts.push(to_line_space(k, [base[0] + n[0] * off, base[1] + n[1] * off]));
                }
            }
            if pts.len() < 5 {
                return None;
            }
            lines[i] = fit_line(&pts);
        }
        let mut next = q;
        for i in 0..4 {
            // Corner i is where edge i-1 (ending at it) meets edge i (starting at it).
            let l1 = lines[(i + 3) % 4];
            let l2 = lines[i];
            let det = l1[0] * l2[1] - l1[1] * l2[0];
            if det.abs() < 1e-12 {
                return None;
            }
            let x = (l1[1] * l2[2] - l2[1] * l1[2]) / det;
            let y = (l2[0] * l1[2] - l1[0] * l2[2]) / det;
            next[i] = from_line_space(k, [x, y]);
        }
        let moved = (0..4).map(|i| dist(next[i], q[i])).fold(0.0, f64::max);
        if !next.iter().all(|p| p[0].is_finite() && p[1].is_finite()) || moved > 4.0 {
            return None;
        }
        q = next;
        if moved < 1e-3 {
            break;
        }
    }
    Some(q)
}

/// Offset along `n` from `base` where the profile crosses halfway from its dark end (negative
/// side) to its bright end, or `None` without a clear dark-to-bright step.
fn edge_crossing(img: &Gray, base: [f64; 2], n: [f64; 2], reach: f64) -> Option<f64> {
    const STEPS: usize = 24;
    let mut prof = [0.0f64; STEPS + 1];
    for (i, v) in prof.iter_mut().enumerate() {
        let o = -reach + 2.0 * reach * i as f64 / STEPS as f64;
        *v = img.sample(base[0] + n[0] * o, base[1] + n[1] * o);
    }
    let q = STEPS / 5;
    let lo = prof[..=q].iter().sum::<f64>() / (q + 1) as f64;
    let hi = prof[STEPS - q..].iter().sum::<f64>() / (q + 1) as f64;
    if hi - lo < 20.0 {
        return None;
    }
    let mid = (lo + hi) / 2.0;
    // The crossing nearest the middle of the profile.
    let mut best: Option<f64> = None;
    for i in 0..STEPS {
        let (a, b) = (prof[i], prof[i + 1]);
        if (a - mid) * (b - mid) <= 0.0 && a != b {
            let f = (mid - a) / (b - a);
            let o = -reach + 2.0 * reach * (i as f64 + f) / STEPS as f64;
            if best.is_none_or(|x| o.abs() < x.abs()) {
                best = Some(o);
            }
        }
    }
    best
}

/// Total least squares line `a x + b y + c = 0` with `a^2 + b^2 = 1`.
fn fit_line(pts: &[[f64; 2]]) -> [f64; 3] {
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // The normal is the eigenvector of the smaller eigenvalue of the scatter matrix.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (a, b) = (-theta.sin(), theta.cos());
    [a, b, -(a * mx + b * my)]
}

/// Homography from grid coordinates (0-6 across the marker) to pixels for corners `q`
/// (grid (0,0), (6,0), (6,6), (0,6)).
fn grid_homography(q: &[[f64; 2]; 4]) -> Option<[f64; 9]> {
    let src = [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [0.0, 6.0]];
    let mut a = nalgebra::SMatrix::<f64, 8, 8>::zeros();
    let mut b = nalgebra::SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let ([x, y], [u, v]) = (src[i], q[i]);
        let r = 2 * i;
        a.row_mut(r)
            .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        a.row_mut(r + 1)
            .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
        b[r] = u;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    Some([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0])
}

/// Reads the marker in quad `q` (clockwise): its id, corners in ArUco order and the contrast of
/// its cells, or `None` when it is not a dictionary marker.
fn decode(img: &Gray, q: [[f64; 2]; 4]) -> Option<(Detection, f64)> {
    let h = grid_homography(&q)?;
    let map = |gx: f64, gy: f64| {
        let w = h[6] * gx + h[7] * gy + h[8];
        [
            (h[0] * gx + h[1] * gy + h[2]) / w,
            (h[3] * gx + h[4] * gy + h[5]) / w,
        ]
    };
    let mut cells = [[0.0f64; 6]; 6];
    for (r, row) in cells.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            let mut s = 0.0;
            for j in 0..4 {
                for i in 0..4 {
                    let gx = c as f64 + 0.25 + 0.5 * (i as f64 + 0.5) / 4.0;
                    let gy = r as f64 + 0.25 + 0.5 * (j as f64 + 0.5) / 4.0;
                    let [x, y] = map(gx, gy);
                    s += img.sample(x, y);
                }
            }
            *v = s / 16.0;
        }
    }
    let flat: Vec<f64> = cells.iter().flatten().copied().collect();
    let thr = otsu(&flat)?;
    let (mut dark, mut nd, mut light, mut nl) = (0.0, 0, 0.0, 0);
    for &v in &flat {
        if v < thr {
            dark += v;
            nd += 1;
        } else {
            light += v;
            nl += 1;
        }
    }
    if nd == 0 || nl == 0 {
        return None;
    }
    let contrast = light / nl as f64 - dark / nd as f64;
    if contrast < 30.0 {
        return None;
    }
    let white = |r: usize, c: usize| cells[r][c] >= thr;
    let border_errors = (0..6)
        .flat_map(|r| (0..6).map(move |c| (r, c)))
        .filter(|&(r, c)| (r == 0 || c == 0 || r == 5 || c == 5) && white(r, c))
        .count();
    if border_errors > 1 {
        return None;
    }
    // Rotation k: the marker's top-left corner is quad corner k. Grid cell (r, c) of the
    // marker's own grid then sits at the quad-grid cell rotated k quarter turns.
    let mut best: Option<(u16, u32, usize)> = None;
    for k in 0..4 {
        let mut code = 0u16;
        for r in 1..5 {
            for c in 1..5 {
                let (qr, qc) = match k {
                    0 => (r, c),
                    1 => (c, 5 - r),
                    2 => (5 - r, 5 - c),
                    _ => (5 - c, r),
                };
                code = (code << 1) | u16::from(white(qr, qc));
            }
        }
        for (id, &want) in DICT_4X4_50.iter().enumerate() {
            let d = (want ^ code).count_ones();
            if d <= 1 && best.is_none_or(|b| d < b.1) {
                best = Some((id as u16, d, k));
            }
        }
    }
    let (id, hamming, k) = best?;
    let corners = [q[k], q[(k + 1) % 4], q[(k + 2) % 4], q[(k + 3) % 4]];
    Some((Detection { id, corners, hamming }, contrast))
}

/// Otsu's threshold of a handful of values.
fn otsu(v: &[f64]) -> Option<f64> {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let total: f64 = s.iter().sum();
    let mut best = (0.0, None);
    let mut left = 0.0;
    for i in 1..n {
        left += s[i - 1];
        let (w0, w1) = (i as f64, (n - i) as f64);
        let (m0, m1) = (left / w0, (total - left) / w1);
        let between = w0 * w1 * (m0 - m1).powi(2);
        if between > best.0 {
            best = (between, Some((s[i - 1] + s[i]) / 2.0));
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::super::camera::{Camera, Intrinsics, Pose};
    use super::super::render::{Degrade, WallMarker, marker_photo};
    use super::*;

    fn small_lens() -> Intrinsics {
        Intrinsics {
            fx: 520.0,
            fy: 520.0,
            cx: 319.5,
            cy: 239.5,
            dist: vec![-0.08, 0.02, 0.0005, -0.0003, 0.0],
            width: 640,
            height: 480,
        }
    }

    #[test]
    fn cells_follow_the_dictionary() {
        // Id 17 is 0x6600: rows 0110 0110 0000 0000.
        assert!(!marker_cell(17, 1, 1) && marker_cell(17, 1, 2) && marker_cell(17, 2, 3));
        assert!(!marker_cell(17, 3, 2) && !marker_cell(17, 0, 2) && !marker_cell(17, 5, 5));
    }

    #[test]
    fn markers_are_found_with_subpixel_corners_in_a_distorted_oblique_view() {
        let k = small_lens();
        let cam = Camera {
            k: k.clone(),
            pose: Pose::looking([0.4, 0.6, 3.0], [0.9, 0.45, -3.0]),
        };
        let markers = [
            WallMarker {
                id: 3,
                centre: [0.2, 0.2],
                size: 0.3,
            },
            WallMarker {
                id: 17,
                centre: [2.4, 0.3],
                size: 0.3,
            },
            WallMarker {
                id: 42,
                centre: [0.4, 1.8],
                size: 0.3,
            },
            WallMarker {
                id: 9,
                centre: [2.3, 1.9],
                size: 0.3,
            },
        ];
        let img = marker_photo(&cam, &markers, Degrade::default());
        let found = detect(&img, Some(&k), &Params::default());
        if std::env::var("ARUCO_DEBUG").is_ok() {
            std::fs::write("/tmp/aruco.png", img.to_png().unwrap()).unwrap();
            eprintln!("{found:?}");
        }
        assert_eq!(found.iter().map(|d| d.id).collect::<Vec<_>>(), vec![3, 9, 17, 42]);
        let mut worst: f64 = 0.0;
        for d in &found {
            let m = markers.iter().find(|m| m.id == d.id).unwrap();
            for (c, w) in d.corners.iter().zip(m.corners()) {
                let truth = cam.project([w[0], w[1], 0.0]).unwrap();
                worst = worst.max(dist(*c, truth));
            }
        }
        assert!(worst < 0.15, "worst corner error {worst} px");
    }

    #[test]
    fn a_rotated_view_still_gives_corners_in_marker_order() {
        let k = small_lens();
        // Camera rolled ~100 degrees: the marker's top-left appears elsewhere in the image.
        let mut pose = Pose::looking([0.0, 0.0, 2.0], [0.0, 0.0, -1.0]);
        let roll = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 1.75);
        pose.r = roll.matrix() * pose.r;
        pose.t = roll.matrix() * pose.t;
        let cam = Camera { k: k.clone(), pose };
        let m = [WallMarker {
            id: 25,
            centre: [0.1, -0.05],
            size: 0.35,
        }];
        let img = marker_photo(&cam, &m, Degrade::default());
        let found = detect(&img, Some(&k), &Params::default());
        assert_eq!(found.len(), 1);
        for (c, w) in found[0].corners.iter().zip(m[0].corners()) {
            let truth = cam.project([w[0], w[1], 0.0]).unwrap();
            assert!(dist(*c, truth) < 0.2, "{c:?} vs {truth:?}");
        }
    }

    /// The threshold as first written: 64-bit sums, a branch per pixel.
    fn dark_runs_plain(img: &Gray, r: usize, c: f64) -> Vec<(usize, usize, usize)> {
        let (w, h) = (img.width, img.height);
        let px = |x: usize, y: usize| u64::from(img.data[y * w + x]);
        let mut runs = Vec::new();
        for y in 0..h {
            let mut open: Option<usize> = None;
            for x in 0..w {
                let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
                let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
                let sum: u64 = (y0..y1)
                    .flat_map(|v| (x0..x1).map(move |u| (u, v)))
                    .map(|(u, v)| px(u, v))
                    .sum();
                let n = ((y1 - y0) * (x1 - x0)) as u64;
                let dark = (px(x, y) as f64 + c.max(0.0).round()) * (n as f64) < sum as f64;
                match (dark, open) {
                    (true, None) => open = Some(x),
                    (false, Some(s)) => {
                        runs.push((y, s, x - 1));
                        open = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = open {
                runs.push((y, s, w - 1));
            }
        }
        runs
    }

    #[test]
    fn the_fast_threshold_finds_the_runs_of_the_plain_one() {
        let mut rng = crate::sim::rng::Noise::new(5);
        for (w, h) in [(37, 23), (9, 40), (64, 64), (3, 3)] {
            // Noise over a gradient, with bright blocks: runs of every length, at the edges too.
            let data: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    let base = if (x / 5 + y / 4) % 3 == 0 {
                        230.0
                    } else {
                        40.0 + 2.0 * x as f64
                    };
                    (base + rng.gauss(20.0)).clamp(0.0, 255.0) as u8
                })
                .collect();
            let img = Gray {
                width: w,
                height: h,
                data,
            };
            let s = integral_image(&img);
            for r in [1, 2, 7, 30] {
                for c in [0.0, 7.0, 300.0] {
                    let fast = dark_runs(&img, &s, r, c);
                    assert_eq!(fast, dark_runs_plain(&img, r, c), "{w}x{h} r {r} c {c}");
                    if c == 7.0 && w > 8 {
                        assert!(!fast.is_empty(), "{w}x{h} r {r}: some pixel is dark");
                    }
                }
            }
        }
    }

    #[test]
    fn window_sums_are_exact_where_the_table_wraps() {
        // 4200 x 4200 white pixels: the table's last entries pass 2^32.
        let (w, h) = (4200, 4200);
        let img = Gray {
            width: w,
            height: h,
            data: vec![255; w * h],
        };
        let s = integral_image(&img);
        let at = |x: usize, y: usize| s[y * (w + 1) + x];
        let (x0, y0, x1, y1) = (4100, 4100, 4200, 4200);
        let sum = at(x1, y1)
            .wrapping_sub(at(x0, y1))
            .wrapping_sub(at(x1, y0))
            .wrapping_add(at(x0, y0));
        assert_eq!(sum, 255 * 100 * 100);
        assert!(255u64 * (w * h) as u64 > u64::from(u32::MAX));
    }

    #[test]
    fn a_blank_or_tiny_image_has_no_markers() {
        assert!(detect(&Gray::new(64, 48), None, &Params::default()).is_empty());
        assert!(detect(&Gray::new(3, 3), None, &Params::default()).is_empty());
    }
}
