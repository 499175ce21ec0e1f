//! The lens's intrinsics from chessboard photos (`calibrate intrinsics`): OpenCV's
//! `findChessboardCorners` + `cornerSubPix` + `calibrateCamera`, done here.
//!
//! A [`Board`] has `cols x rows` inner corners (OpenCV's `patternSize`), `square` metres apart;
//! inner corner `(c, r)` is at `(c * square, r * square)` on the board's plane.
//!
//! Detection ([`find`]): X-junctions are saddle points of the smoothed image (the Hessian's
//! determinant strongly negative), kept where a ring around them crosses from dark to light
//! exactly four times; the grid is grown from a 3x3 seed, one row or column at a time, each new
//! corner predicted by quadratic extrapolation of its row or column (perspective and lens
//! distortion bend them smoothly) and accepted within 30% of the local spacing. Only a board
//! found whole counts. The corners are then refined to subpixel precision as `cornerSubPix`
//! does: the point where every nearby gradient is orthogonal to the line to it (the edges'
//! intersection, unbiased by blur). The order is row by row, the first row along the board's
//! `cols` side, handed like OpenCV's board frame, starting at the corner nearer the top.
//!
//! Calibration ([`calibrate`]): a homography per view, Zhang's closed form for `fx fy cx cy`
//! (zero skew imposed; when the views leave it undetermined, OpenCV's start: the principal
//! point at the image centre and the focal lengths from the homographies), each view's pose
//! from its homography, then Levenberg-Marquardt on the pixel reprojection error of every
//! corner of every view over `fx fy cx cy k1 k2 p1 p2 k3` and the poses (the normal equations
//! reduced to the nine intrinsics by the Schur complement, as each pose only sees its own view).

use super::camera::{Intrinsics, Pose};
use super::gray::{Gray, bilinear};
use super::pnp;
use super::render::gaussian_blur;
use crate::error::{Error, Result, Warning};
use nalgebra::{DMatrix, Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// Fewest views [`calibrate`] accepts.
pub const MIN_VIEWS: usize = 3;

/// A chessboard: its inner corners and their spacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// Inner corners along a row (OpenCV's pattern width).
    pub cols: usize,
    /// Inner corners along a column (OpenCV's pattern height).
    pub rows: usize,
    /// Side of a square, metres.
    pub square: f64,
}

impl Board {
    /// Parses `COLSxROWS` (inner corners, e.g. `9x6`), for clap.
    pub fn parse_size(s: &str) -> std::result::Result<(usize, usize), String> {
        let bad = || format!("`{s}` is not COLSxROWS inner corners (e.g. 9x6)");
        let (a, b) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let c: usize = a.trim().parse().map_err(|_| bad())?;
        let r: usize = b.trim().parse().map_err(|_| bad())?;
        if !(3..=64).contains(&c) || !(3..=64).contains(&r) {
            return Err(format!("`{s}`: a board needs 3-64 inner corners each way"));
        }
        Ok((c, r))
    }

    /// The inner corners on the board's plane, row by row, metres.
    pub fn corners(&self) -> Vec<[f64; 2]> {
        (0..self.rows)
            .flat_map(|r| (0..self.cols).map(move |c| [c as f64 * self.square, r as f64 * self.square]))
            .collect()
    }
}

/// Why a board was not found in a photo.
#[derive(Debug, Clone, PartialEq)]
pub struct NotFound {
    /// Corner-like points seen.
    pub candidates: usize,
    /// The largest regular grid of them, `(cols, rows)`.
    pub largest: (usize, usize),
}

impl std::fmt::Display for NotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} corner-like points, the largest regular grid of them {}x{}",
            self.candidates, self.largest.0, self.largest.1
        )
    }
}

/// Smoothing for the saddle detector, pixels.
const DETECT_SIGMA: f64 = 1.5;
/// Smoothing of the image the subpixel refinement reads, pixels.
const REFINE_SIGMA: f64 = 0.7;

/// A corner candidate: position (pixels).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    p: [f64; 2],
}

/// Finds the board's `cols x rows` inner corners in a photo, subpixel, in the order of
/// [`Board::corners`].
pub fn find(img: &Gray, cols: usize, rows: usize) -> std::result::Result<Vec<[f64; 2]>, NotFound> {
    let (w, h) = (img.width, img.height);
    let raw: Vec<f32> = img.data.iter().map(|&v| f32::from(v)).collect();
    let mut smooth = raw.clone();
    gaussian_blur(&mut smooth, w, h, DETECT_SIGMA);
    let cands = candidates(&smooth, w, h);
    let mut largest = (0, 0);
    let grid = grow_best(&cands, cols, rows, &mut largest);
    let Some(grid) = grid else {
        // The grid's sides in the order `--board` gives them (a photo may hold the board
        // turned by 90 degrees): the longer first when the board's columns are.
        let (a, b) = (largest.0.max(largest.1), largest.0.min(largest.1));
        return Err(NotFound {
            candidates: cands.len(),
            largest: if cols >= rows { (a, b) } else { (b, a) },
        });
    };
    let ordered = orient(grid, cols, rows, &cands);
    let mut fine = raw;
    gaussian_blur(&mut fine, w, h, REFINE_SIGMA);
    let (gx, gy) = gradients(&fine, w, h);
    let step = |i: usize| -> f64 {
        // Distance to the nearest grid neighbour, pixels.
        let (r, c) = (i / cols, i % cols);
        let mut best = f64::MAX;
        for (dr, dc) in [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)] {
            let (rr, cc) = (r as i64 + dr, c as i64 + dc);
            if rr >= 0 && cc >= 0 && (rr as usize) < rows && (cc as usize) < cols {
                best = best.min(dist(ordered[i], ordered[rr as usize * cols + cc as usize]));
            }
        }
        best
    };
    Ok((0..ordered.len())
        .map(|i| {
            let half = (0.4 * step(i)).clamp(2.0, 10.0).round() as i64;
            refine_corner(&gx, &gy, w, h, ordered[i], half)
        })
        .collect())
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Saddle points of the smoothed image that look like X-junctions.
fn candidates(s: &[f32], w: usize, h: usize) -> Vec<Candidate> {
    if w < 16 || h < 16 {
        return Vec::new();
    }
    let at = |x: usize, y: usize| f64::from(s[y * w + x]);
    let mut resp = vec![0f64; w * h];
    let mut max: f64 = 0.0;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = at(x, y);
            let ixx = at(x + 1, y) - 2.0 * c + at(x - 1, y);
            let iyy = at(x, y + 1) - 2.0 * c + at(x, y - 1);
            let ixy = (at(x + 1, y + 1) - at(x + 1, y - 1) - at(x - 1, y + 1) + at(x - 1, y - 1)) / 4.0;
            let r = ixy * ixy - ixx * iyy;
            resp[y * w + x] = r;
            max = max.max(r);
        }
    }
    if max <= 0.0 {
        return Vec::new();
    }
    let floor = 0.01 * max;
    const NMS: usize = 3;
    const RING: f64 = 5.0;
    let margin = NMS.max(RING.ceil() as usize + 2);
    let mut out = Vec::new();
    for y in margin..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let r = resp[y * w + x];
            if r < floor {
                continue;
            }
            let mut peak = true;
            'n: for yy in y - NMS..=y + NMS {
                for xx in x - NMS..=x + NMS {
                    let o = resp[yy * w + xx];
                    if o > r || (o == r && (yy, xx) < (y, x)) {
                        peak = false;
                        break 'n;
                    }
                }
            }
            if !peak {
                continue;
            }
            // A quadratic's peak through the 3x3 for a first subpixel position.
            let f = |dx: i64, dy: i64| resp[(y as i64 + dy) as usize * w + (x as i64 + dx) as usize];
            let sub = |m: f64, c: f64, p: f64| {
                let d = m - 2.0 * c + p;
                if d < 0.0 {
                    (0.5 * (m - p) / d).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            };
            let p = [
                x as f64 + sub(f(-1, 0), r, f(1, 0)),
                y as f64 + sub(f(0, -1), r, f(0, 1)),
            ];
            if is_x_junction(s, w, h, p, RING) {
                out.push(Candidate { p });
            }
        }
    }
    out
}

/// True when a ring around `p` crosses from dark to light exactly four times with contrast.
fn is_x_junction(s: &[f32], w: usize, h: usize, p: [f64; 2], radius: f64) -> bool {
    const N: usize = 32;
    let sample = |x: f64, y: f64| bilinear(s, w, h, x, y);
    let v: Vec<f64> = (0..N)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / N as f64;
            sample(p[0] + radius * a.cos(), p[1] + radius * a.sin())
        })
        .collect();
    let (lo, hi) = v
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    if hi - lo < 20.0 {
        return false;
    }
    let mid = (lo + hi) / 2.0;
    let bright: Vec<bool> = v.iter().map(|&x| x > mid).collect();
    let changes = (0..N).filter(|&k| bright[k] != bright[(k + 1) % N]).count();
    // Each of the four arcs at least two samples long.
    if changes != 4 {
        return false;
    }
    let start = (0..N)
        .find(|&k| bright[k] != bright[(k + N - 1) % N])
        .unwrap_or(0);
    let mut run = 0;
    for i in 0..N {
        let k = (start + i) % N;
        if i > 0 && bright[k] != bright[(k + N - 1) % N] {
            if run < 2 {
                return false;
            }
            run = 0;
        }
        run += 1;
    }
    run >= 2
}

/// A rectangular grid of candidate indices, `g[row][col]`.
type Grid = Vec<Vec<usize>>;

/// Grows grids from seeds until one is the board's size (either way round); records the largest.
fn grow_best(c: &[Candidate], cols: usize, rows: usize, largest: &mut (usize, usize)) -> Option<Grid> {
    if c.len() < 9 {
        return None;
    }
    // Seeds: the strongest candidates near the candidates' middle first.
    let n = c.len() as f64;
    let mid = c
        .iter()
        .fold([0.0, 0.0], |m, q| [m[0] + q.p[0] / n, m[1] + q.p[1] / n]);
    let mut order: Vec<usize> = (0..c.len()).collect();
    order.sort_by(|&a, &b| dist(c[a].p, mid).total_cmp(&dist(c[b].p, mid)));
    let max_side = cols.max(rows);
    for &s in order.iter().take(40) {
        let Some(mut g) = seed(c, s) else { continue };
        grow(c, &mut g, max_side);
        let (gr, gc) = (g.len(), g[0].len());
        if (gc * gr) > largest.0 * largest.1 {
            *largest = (gc, gr);
        }
        if (gr == rows && gc == cols) || (gr == cols && gc == rows) {
            return Some(g);
        }
    }
    None
}

/// The unused candidate nearest `p` within `tol`.
fn nearest(c: &[Candidate], p: [f64; 2], tol: f64, used: &[bool]) -> Option<usize> {
    let mut best = None;
    let mut bd = tol;
    for (i, q) in c.iter().enumerate() {
        if used[i] {
            continue;
        }
        let d = dist(q.p, p);
        if d < bd {
            bd = d;
            best = Some(i);
        }
    }
    best
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// A 3x3 grid around candidate `s`, or `None`.
fn seed(c: &[Candidate], s: usize) -> Option<Grid> {
    let p = c[s].p;
    let mut near: Vec<usize> = (0..c.len()).filter(|&i| i != s).collect();
    near.sort_by(|&a, &b| dist(c[a].p, p).total_cmp(&dist(c[b].p, p)));
    near.truncate(8);
    let a = *near.first()?;
    let d1 = sub(c[a].p, p);
    let l1 = norm(d1);
    if l1 < 3.0 {
        return None;
    }
    let b = near.iter().copied().find(|&i| {
        i != a && {
            let d = sub(c[i].p, p);
            let cos = (d[0] * d1[0] + d[1] * d1[1]) / (norm(d) * l1);
            cos.abs() < 0.6
        }
    })?;
    let d2 = sub(c[b].p, p);
    let l2 = norm(d2);
    if l2 > 3.0 * l1 {
        return None;
    }
    let tol = 0.3 * l1.min(l2);
    let mut used = vec![false; c.len()];
    let mut g = vec![vec![0usize; 3]; 3];
    // Centre first, then the direct neighbours, then the diagonals from them.
    used[s] = true;
    g[1][1] = s;
    for (r, cc, pred) in [
        (1usize, 2usize, c[a].p),
        (2, 1, c[b].p),
        (1, 0, [2.0 * p[0] - c[a].p[0], 2.0 * p[1] - c[a].p[1]]),
        (0, 1, [2.0 * p[0] - c[b].p[0], 2.0 * p[1] - c[b].p[1]]),
    ] {
        let i = nearest(c, pred, tol, &used)?;
        used[i] = true;
        g[r][cc] = i;
    }
    for (r, cc) in [(0usize, 0usize), (0, 2), (2, 0), (2, 2)] {
        let q1 = c[g[r][1]].p;
        let q2 = c[g[1][cc]].p;
        let pred = [q1[0] + q2[0] - p[0], q1[1] + q2[1] - p[1]];
        let i = nearest(c, pred, tol, &used)?;
        used[i] = true;
        g[r][cc] = i;
    }
    Some(g)
}

fn transpose(g: &Grid) -> Grid {
    (0..g[0].len())
        .map(|c| (0..g.len()).map(|r| g[r][c]).collect())
        .collect()
}

/// Adds rows and columns on every side while a whole one matches; at most `max_side` either way.
fn grow(c: &[Candidate], g: &mut Grid, max_side: usize) {
    let mut used = vec![false; c.len()];
    for row in g.iter() {
        for &i in row {
            used[i] = true;
        }
    }
    loop {
        let mut grew = false;
        for side in 0..4 {
            // Bring the side to the end of the rows, grow there, put it back.
            let mut v = if side < 2 { g.clone() } else { transpose(g) };
            if side % 2 == 1 {
                v.reverse();
            }
            if v.len() < max_side.max(3) + 1
                && let Some(row) = next_row(c, &v, &used)
            {
                for &i in &row {
                    used[i] = true;
                }
                v.push(row);
                grew = true;
            }
            if side % 2 == 1 {
                v.reverse();
            }
            *g = if side < 2 { v } else { transpose(&v) };
        }
        if !grew || g.len() > max_side || g[0].len() > max_side {
            return;
        }
    }
}

/// The row after the last of `g`, every corner found, or `None`.
fn next_row(c: &[Candidate], g: &Grid, used: &[bool]) -> Option<Vec<usize>> {
    let n = g.len();
    let mut taken = used.to_vec();
    let mut row = Vec::with_capacity(g[0].len());
    for col in 0..g[0].len() {
        let p0 = c[g[n - 1][col]].p;
        let p1 = c[g[n - 2][col]].p;
        let pred = if n >= 3 {
            let p2 = c[g[n - 3][col]].p;
            [
                3.0 * p0[0] - 3.0 * p1[0] + p2[0],
                3.0 * p0[1] - 3.0 * p1[1] + p2[1],
            ]
        } else {
            [2.0 * p0[0] - p1[0], 2.0 * p0[1] - p1[1]]
        };
        let i = nearest(c, pred, 0.3 * dist(p0, p1), &taken)?;
        taken[i] = true;
        row.push(i);
    }
    Some(row)
}

/// The grid's corners in [`Board::corners`]' order.
fn orient(mut g: Grid, cols: usize, rows: usize, c: &[Candidate]) -> Vec<[f64; 2]> {
    if g.len() != rows || g[0].len() != cols {
        g = transpose(&g);
    }
    let p = |g: &Grid, r: usize, k: usize| c[g[r][k]].p;
    // OpenCV's board frame: x along a row, y down the columns, z into the board; seen from the
    // front, x turns to y clockwise in the image (y down).
    let ex = sub(p(&g, 0, 1), p(&g, 0, 0));
    let ey = sub(p(&g, 1, 0), p(&g, 0, 0));
    if ex[0] * ey[1] - ex[1] * ey[0] < 0.0 {
        for row in &mut g {
            row.reverse();
        }
    }
    // Of the two starts a half turn apart, the one nearer the top of the image.
    let first = p(&g, 0, 0);
    let last = p(&g, rows - 1, cols - 1);
    if last[1] < first[1] {
        g.reverse();
        for row in &mut g {
            row.reverse();
        }
    }
    g.iter().flat_map(|row| row.iter().map(|&i| c[i].p)).collect()
}

/// Central-difference gradients.
fn gradients(s: &[f32], w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
    let mut gx = vec![0f32; w * h];
    let mut gy = vec![0f32; w * h];
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let i = y * w + x;
            gx[i] = (s[i + 1] - s[i - 1]) / 2.0;
            gy[i] = (s[i + w] - s[i - w]) / 2.0;
        }
    }
    (gx, gy)
}

/// `cornerSubPix`: iterates `q` to the point where the gradients in a window of half-size
/// `half` pixels are orthogonal to the lines from `q` to their pixels (Gaussian weights).
fn refine_corner(gx: &[f32], gy: &[f32], w: usize, h: usize, start: [f64; 2], half: i64) -> [f64; 2] {
    let bil = |g: &[f32], x: f64, y: f64| bilinear(g, w, h, x, y);
    let sigma2 = 2.0 * (half as f64 / 1.5).powi(2);
    let mut q = start;
    for _ in 0..30 {
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for dy in -half..=half {
            for dx in -half..=half {
                let (x, y) = (q[0] + dx as f64, q[1] + dy as f64);
                let wt = (-((dx * dx + dy * dy) as f64) / sigma2).exp();
                let (u, v) = (bil(gx, x, y), bil(gy, x, y));
                let (xx, xy, yy) = (u * u * wt, u * v * wt, v * v * wt);
                a11 += xx;
                a12 += xy;
                a22 += yy;
                b1 += xx * x + xy * y;
                b2 += xy * x + yy * y;
            }
        }
        let det = a11 * a22 - a12 * a12;
        if det.abs() < 1e-9 {
            break;
        }
        let n = [(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det];
        let moved = dist(n, q);
        if moved > half as f64 || !n[0].is_finite() || !n[1].is_finite() {
            return q;
        }
        q = n;
        if moved < 1e-3 {
            break;
        }
    }
    q
}

/// One view's fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFit {
    /// The board's pose, board -> camera (`p_cam = R p_board + t`), metres.
    pub pose: Pose,
    /// RMS reprojection error of its corners, pixels.
    pub rms_px: f64,
    /// Its largest corner error, pixels.
    pub max_px: f64,
}

/// A calibration's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The intrinsics.
    pub k: Intrinsics,
    /// RMS reprojection error over all corners (as `calibrateCamera` returns it), pixels.
    pub rms_px: f64,
    /// Per view, in the order given.
    pub views: Vec<ViewFit>,
}

/// Calibrates the intrinsics from each view's corners (in [`Board::corners`]' order) in images
/// of `width x height` pixels. Refuses fewer than [`MIN_VIEWS`] views, and views that leave the
/// intrinsics undetermined (all the board's photos taken from one direction), with the reason.
pub fn calibrate(board: &Board, views: &[Vec<[f64; 2]>], width: u32, height: u32) -> Result<Fit> {
    if views.len() < MIN_VIEWS {
        return Err(Error::invalid(
            "",
            format!(
                "too few views: {} photo(s) of the board; at least {MIN_VIEWS} are needed (10-20 \
                 give good intrinsics: the board tilted different ways, near the image's corners too)",
                views.len()
            ),
        ));
    }
    let obj = board.corners();
    if let Some(i) = views.iter().position(|v| v.len() != obj.len()) {
        return Err(Error::invalid(
            format!("view {}", i + 1),
            format!("{} corners, the board has {}", views[i].len(), obj.len()),
        ));
    }
    let undetermined = || {
        Error::invalid(
            "",
            "the photos do not determine the intrinsics: photograph the board tilted \
             (20-45 degrees) in different directions, not all from straight on",
        )
    };
    let homs: Vec<Matrix3<f64>> = views
        .iter()
        .map(|v| pnp::homography(&obj, v))
        .collect::<Option<_>>()
        .ok_or_else(undetermined)?;
    let (w, h) = (f64::from(width), f64::from(height));
    let start = zhang(&homs, w, h)
        .filter(|k| plausible(k, w, h))
        .or_else(|| centred(&homs, w, h))
        .filter(|k| plausible(k, w, h))
        .ok_or_else(undetermined)?;
    let kmat = Matrix3::new(start[0], 0.0, start[2], 0.0, start[1], start[3], 0.0, 0.0, 1.0);
    let kinv = kmat.try_inverse().ok_or_else(undetermined)?;
    let poses: Vec<Pose> = homs
        .iter()
        .map(|hm| pnp::decompose(&(kinv * hm)))
        .collect::<Option<_>>()
        .ok_or_else(undetermined)?;
    let mut ip = [0.0; 9];
    ip[..4].copy_from_slice(&start);
    let (ip, poses) = refine(&obj, views, ip, poses, width, height);
    let k = intrinsics(&ip, width, height);
    if !plausible(&[k.fx, k.fy, k.cx, k.cy], w, h) || k.check().is_err() {
        return Err(undetermined());
    }
    let mut all = 0.0;
    let fits: Vec<ViewFit> = views
        .iter()
        .zip(&poses)
        .map(|(v, pose)| {
            let e = errors(&k, &obj, v, pose);
            all += e.iter().map(|x| x * x).sum::<f64>();
            ViewFit {
                pose: *pose,
                rms_px: (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt(),
                max_px: e.iter().fold(0.0, |m: f64, &x| m.max(x)),
            }
        })
        .collect();
    let rms_px = (all / (views.len() * obj.len()) as f64).sqrt();
    Ok(Fit {
        k,
        rms_px,
        views: fits,
    })
}

/// A view's reprojection error above this many times the median view's, and above
/// [`OUTLIER_FLOOR_PX`], is warned about (a blurred photo, or the board moved during it).
pub const OUTLIER_RATIO: f64 = 3.0;
/// See [`OUTLIER_RATIO`], pixels.
pub const OUTLIER_FLOOR_PX: f64 = 0.5;

/// `calibrate intrinsics`: finds the board in every photo (`load(i)` reads photo `i`, named
/// `names[i]`; one photo is held at a time) and calibrates. Refusals name the photo: one whose
/// size differs from the first's, one where the board is not found whole (all of them are
/// listed), and too few views. Warnings name views with outlying reprojection errors.
pub fn from_photos(
    board: &Board,
    names: &[String],
    mut load: impl FnMut(usize) -> Result<Gray>,
) -> Result<(Fit, Vec<Warning>)> {
    let mut size: Option<(usize, usize)> = None;
    let mut views = Vec::with_capacity(names.len());
    let mut missing: Vec<(usize, NotFound)> = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let img = load(i)?;
        match size {
            None => size = Some((img.width, img.height)),
            Some((w, h)) if (w, h) != (img.width, img.height) => {
                return Err(Error::invalid(
                    "",
                    format!(
                        "the photo is {}x{} pixels but the first ({}) is {w}x{h}: all the photos \
                         must come from the camera and mode being calibrated",
                        img.width, img.height, names[0]
                    ),
                )
                .in_file(name));
            }
            Some(_) => {}
        }
        match find(&img, board.cols, board.rows) {
            Ok(c) => views.push(c),
            Err(e) => missing.push((i, e)),
        }
    }
    if let Some((first, why)) = missing.first() {
        let mut what = format!(
            "the {}x{} chessboard's inner corners were not found ({why}): the whole board must \
             be in the photo, sharp and evenly lit; leave such photos out, or check --board",
            board.cols, board.rows
        );
        if missing.len() > 1 {
            let others: Vec<&str> = missing[1..].iter().map(|(i, _)| names[*i].as_str()).collect();
            what.push_str(&format!(
                "; not found either in {} more: {}",
                others.len(),
                others.join(", ")
            ));
        }
        return Err(Error::invalid("", what).in_file(&names[*first]));
    }
    let (w, h) = size.unwrap_or((0, 0));
    let fit = calibrate(board, &views, w as u32, h as u32)?;
    let mut rms: Vec<f64> = fit.views.iter().map(|v| v.rms_px).collect();
    rms.sort_by(f64::total_cmp);
    let median = rms[rms.len() / 2];
    let warnings = fit
        .views
        .iter()
        .zip(names)
        .filter(|(v, _)| v.rms_px > OUTLIER_FLOOR_PX && v.rms_px > OUTLIER_RATIO * median)
        .map(|(v, n)| {
            Warning::new(
                n.clone(),
                format!(
                    "reprojection error {:.2} px RMS, over {OUTLIER_RATIO} times the median \
                     view's {median:.2} px: a blurred photo, or the board moved? consider leaving it out",
                    v.rms_px
                ),
            )
            .of_kind("outlying view")
        })
        .collect();
    Ok((fit, warnings))
}

/// The distance from the camera of a view's `pose` to the middle of `board`'s inner corners, m.
pub fn middle_distance(pose: &Pose, board: &Board) -> f64 {
    let c = pose.position();
    let mid = [
        (board.cols - 1) as f64 * board.square / 2.0,
        (board.rows - 1) as f64 * board.square / 2.0,
        0.0,
    ];
    (0..3).map(|i| (c[i] - mid[i]).powi(2)).sum::<f64>().sqrt()
}

impl Fit {
    /// The intrinsics JSON the other tools read (`fx fy cx cy dist width height`), with the
    /// fit's quality: `reprojection_rms_px` and per photo `rms_px`, `max_px`, `distance_m` (the
    /// middle of the board's inner corners from the camera, metres: the same whichever corner
    /// the detection took as the first, a symmetric board being found either way round).
    pub fn to_json(&self, names: &[String], board: &Board) -> String {
        let views: Vec<serde_json::Value> = self
            .views
            .iter()
            .zip(names)
            .map(|(v, n)| {
                serde_json::json!({
                    "photo": n,
                    "rms_px": round(v.rms_px, 4),
                    "max_px": round(v.max_px, 4),
                    "distance_m": round(middle_distance(&v.pose, board), 4),
                })
            })
            .collect();
        let k = &self.k;
        let doc = serde_json::json!({
            "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "dist": k.dist,
            "width": k.width, "height": k.height,
            "board": format!("{}x{}", board.cols, board.rows),
            "square_m": board.square,
            "reprojection_rms_px": round(self.rms_px, 4),
            "views": views,
        });
        let mut s = serde_json::to_string_pretty(&doc).unwrap_or_default();
        s.push('\n');
        s
    }
}

fn round(v: f64, digits: i32) -> f64 {
    let m = 10f64.powi(digits);
    (v * m).round() / m
}

/// Focal lengths positive and within a factor 3 of each other, principal point in the image.
fn plausible(k: &[f64; 4], w: f64, h: f64) -> bool {
    k.iter().all(|v| v.is_finite())
        && k[0] > 0.0
        && k[1] > 0.0
        && k[0] / k[1] < 3.0
        && k[1] / k[0] < 3.0
        && (0.0..=w).contains(&k[2])
        && (0.0..=h).contains(&k[3])
}

fn intrinsics(ip: &[f64; 9], width: u32, height: u32) -> Intrinsics {
    Intrinsics {
        fx: ip[0],
        fy: ip[1],
        cx: ip[2],
        cy: ip[3],
        dist: ip[4..].to_vec(),
        width,
        height,
    }
}

/// Each corner's reprojection error, pixels.
fn errors(k: &Intrinsics, obj: &[[f64; 2]], img: &[[f64; 2]], pose: &Pose) -> Vec<f64> {
    let r = pnp::residuals(k, obj, img, pose);
    r.chunks(2).map(|e| e[0].hypot(e[1])).collect()
}

/// Pixel normalisation for the closed forms: centre at the image's middle, scale ~1.
fn normaliser(w: f64, h: f64) -> Matrix3<f64> {
    let s = 2.0 / (w + h);
    Matrix3::new(s, 0.0, -s * w / 2.0, 0.0, s, -s * h / 2.0, 0.0, 0.0, 1.0)
}

/// Zhang's closed form with zero skew: `[fx, fy, cx, cy]`, or `None` when the views leave the
/// image of the absolute conic undetermined.
fn zhang(homs: &[Matrix3<f64>], w: f64, h: f64) -> Option<[f64; 4]> {
    let n = normaliser(w, h);
    let v = |hm: &Matrix3<f64>, i: usize, j: usize| -> [f64; 6] {
        [
            hm[(0, i)] * hm[(0, j)],
            hm[(0, i)] * hm[(1, j)] + hm[(1, i)] * hm[(0, j)],
            hm[(1, i)] * hm[(1, j)],
            hm[(2, i)] * hm[(0, j)] + hm[(0, i)] * hm[(2, j)],
            hm[(2, i)] * hm[(1, j)] + hm[(1, i)] * hm[(2, j)],
            hm[(2, i)] * hm[(2, j)],
        ]
    };
    let mut a = DMatrix::<f64>::zeros(2 * homs.len() + 1, 6);
    for (k, hm) in homs.iter().enumerate() {
        let hm = n * hm;
        let hm = hm / hm.norm();
        let v12 = v(&hm, 0, 1);
        let v11 = v(&hm, 0, 0);
        let v22 = v(&hm, 1, 1);
        for j in 0..6 {
            a[(2 * k, j)] = v12[j];
            a[(2 * k + 1, j)] = v11[j] - v22[j];
        }
    }
    // Zero skew: B12 = 0.
    a[(2 * homs.len(), 1)] = 1.0;
    let mut b = pnp::null_vector(a)?;
    if b[0] < 0.0 {
        b.iter_mut().for_each(|x| *x = -*x);
    }
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den <= 0.0 || b11 <= 0.0 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if lambda <= 0.0 {
        return None;
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    // Back from normalised pixels: K = N^-1 K'.
    let s = n[(0, 0)];
    Some([alpha / s, beta / s, (u0 - n[(0, 2)]) / s, (v0 - n[(1, 2)]) / s])
}

/// OpenCV's start: the principal point at the image's centre, `fx` and `fy` by least squares
/// from the homographies' orthogonality constraints.
fn centred(homs: &[Matrix3<f64>], w: f64, h: f64) -> Option<[f64; 4]> {
    let n = normaliser(w, h);
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = nalgebra::Vector2::<f64>::zeros();
    for hm in homs {
        let hm = n * hm;
        let hm = hm / hm.norm();
        // With K' = diag(f, g, 1): a = 1/f^2, b = 1/g^2.
        let rows = [
            (
                [hm[(0, 0)] * hm[(0, 1)], hm[(1, 0)] * hm[(1, 1)]],
                -hm[(2, 0)] * hm[(2, 1)],
            ),
            (
                [
                    hm[(0, 0)].powi(2) - hm[(0, 1)].powi(2),
                    hm[(1, 0)].powi(2) - hm[(1, 1)].powi(2),
                ],
                -(hm[(2, 0)].powi(2) - hm[(2, 1)].powi(2)),
            ),
        ];
        for (r, rhs) in rows {
            let r = nalgebra::Vector2::new(r[0], r[1]);
            ata += r * r.transpose();
            atb += r * rhs;
        }
    }
    let x = ata.try_inverse()? * atb;
    if x[0] <= 0.0 || x[1] <= 0.0 {
        return None;
    }
    let s = n[(0, 0)];
    Some([1.0 / x[0].sqrt() / s, 1.0 / x[1].sqrt() / s, w / 2.0, h / 2.0])
}

/// A pose moved by a small rotation vector and translation (on the left, as [`pnp`] does).
fn nudge(p: &Pose, d: &[f64]) -> Pose {
    let dr = *Rotation3::from_scaled_axis(Vector3::new(d[0], d[1], d[2])).matrix();
    Pose {
        r: dr * p.r,
        t: dr * p.t + Vector3::new(d[3], d[4], d[5]),
    }
}

type M9 = SMatrix<f64, 9, 9>;
type M96 = SMatrix<f64, 9, 6>;
type M6 = SMatrix<f64, 6, 6>;
type V9 = SVector<f64, 9>;
type V6 = SVector<f64, 6>;

/// Levenberg-Marquardt over the nine intrinsics and every view's pose.
// One view per pose: the views index the poses, the Jacobian blocks and the residuals alike.
#[allow(clippy::needless_range_loop)]
fn refine(
    obj: &[[f64; 2]],
    views: &[Vec<[f64; 2]>],
    mut ip: [f64; 9],
    mut poses: Vec<Pose>,
    width: u32,
    height: u32,
) -> ([f64; 9], Vec<Pose>) {
    let res = |ip: &[f64; 9], v: usize, pose: &Pose| -> Vec<f64> {
        pnp::residuals(&intrinsics(ip, width, height), obj, &views[v], pose)
    };
    let cost = |ip: &[f64; 9], poses: &[Pose]| -> f64 {
        (0..views.len())
            .map(|v| res(ip, v, &poses[v]).iter().map(|x| x * x).sum::<f64>())
            .sum()
    };
    let mut c = cost(&ip, &poses);
    let mut mu = 1e-3;
    for _ in 0..200 {
        // Jacobian blocks per view: d r / d intrinsics (m x 9) and d r / d pose (m x 6).
        let mut a = M9::zeros();
        let mut ga = V9::zeros();
        let mut blocks: Vec<(M96, M6, V6)> = Vec::with_capacity(views.len());
        for v in 0..views.len() {
            let r0 = res(&ip, v, &poses[v]);
            let m = r0.len();
            let mut ji = vec![[0.0; 9]; m];
            for j in 0..9 {
                let hstep = if j < 4 { 1e-6 * ip[j].abs().max(1.0) } else { 1e-7 };
                let mut p = ip;
                p[j] += hstep;
                let rp = res(&p, v, &poses[v]);
                p[j] = ip[j] - hstep;
                let rm = res(&p, v, &poses[v]);
                for i in 0..m {
                    ji[i][j] = (rp[i] - rm[i]) / (2.0 * hstep);
                }
            }
            let mut jp = vec![[0.0; 6]; m];
            for j in 0..6 {
                let hstep = if j < 3 {
                    1e-7
                } else {
                    1e-7 * poses[v].t.norm().max(1.0)
                };
                let mut d = [0.0; 6];
                d[j] = hstep;
                let rp = res(&ip, v, &nudge(&poses[v], &d));
                d[j] = -hstep;
                let rm = res(&ip, v, &nudge(&poses[v], &d));
                for i in 0..m {
                    jp[i][j] = (rp[i] - rm[i]) / (2.0 * hstep);
                }
            }
            let mut b = M96::zeros();
            let mut cm = M6::zeros();
            let mut gv = V6::zeros();
            for i in 0..m {
                for x in 0..9 {
                    for y in 0..9 {
                        a[(x, y)] += ji[i][x] * ji[i][y];
                    }
                    for y in 0..6 {
                        b[(x, y)] += ji[i][x] * jp[i][y];
                    }
                    ga[x] -= ji[i][x] * r0[i];
                }
                for x in 0..6 {
                    for y in 0..6 {
                        cm[(x, y)] += jp[i][x] * jp[i][y];
                    }
                    gv[x] -= jp[i][x] * r0[i];
                }
            }
            blocks.push((b, cm, gv));
        }
        let mut improved = false;
        for _ in 0..20 {
            let Some((da, dv)) = solve_damped(&a, &ga, &blocks, mu) else {
                mu *= 10.0;
                continue;
            };
            let mut cand = ip;
            for j in 0..9 {
                cand[j] += da[j];
            }
            let cand_poses: Vec<Pose> = poses
                .iter()
                .zip(&dv)
                .map(|(p, d)| nudge(p, d.as_slice()))
                .collect();
            let cc = cost(&cand, &cand_poses);
            if cc.is_finite() && cc < c {
                let rel = (c - cc) / c.max(1e-30);
                ip = cand;
                poses = cand_poses;
                c = cc;
                mu = (mu * 0.3).max(1e-12);
                improved = true;
                if rel < 1e-13 {
                    return (ip, poses);
                }
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (ip, poses)
}

/// Solves the damped normal equations by the Schur complement on the intrinsics.
fn solve_damped(a: &M9, ga: &V9, blocks: &[(M96, M6, V6)], mu: f64) -> Option<(V9, Vec<V6>)> {
    let mut s = *a;
    for i in 0..9 {
        s[(i, i)] += mu * a[(i, i)].max(1e-12);
    }
    let mut rhs = *ga;
    let mut cinv = Vec::with_capacity(blocks.len());
    for (b, cm, gv) in blocks {
        let mut cd = *cm;
        for i in 0..6 {
            cd[(i, i)] += mu * cm[(i, i)].max(1e-12);
        }
        let ci = cd.cholesky()?.inverse();
        let bci = b * ci;
        s -= bci * b.transpose();
        rhs -= bci * gv;
        cinv.push(ci);
    }
    let da = s.cholesky()?.solve(&rhs);
    let dv = blocks
        .iter()
        .zip(&cinv)
        .map(|((b, _, gv), ci)| ci * (gv - b.transpose() * da))
        .collect();
    Some((da, dv))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::camera::Camera;
    use crate::vision::render::{self, Degrade};

    pub(crate) fn lens() -> Intrinsics {
        Intrinsics {
            fx: 620.0,
            fy: 615.0,
            cx: 322.0,
            cy: 236.0,
            dist: vec![-0.21, 0.09, 0.0012, -0.0008, -0.02],
            width: 640,
            height: 480,
        }
    }

    const BOARD: Board = Board {
        cols: 9,
        rows: 6,
        square: 0.03,
    };

    /// A camera `offset` (metres) from the board's middle, looking at `aim` from it; on the
    /// board's `d < 0` side, in front of it in OpenCV's board frame (z into the board).
    pub(crate) fn view(offset: [f64; 3], aim: [f64; 2]) -> Camera {
        let mid = [4.0 * BOARD.square + aim[0], 2.5 * BOARD.square + aim[1], 0.0];
        let pos = [mid[0] + offset[0], mid[1] + offset[1], -offset[2]];
        Camera {
            k: lens(),
            pose: Pose::looking(pos, [mid[0] - pos[0], mid[1] - pos[1], -pos[2]]),
        }
    }

    fn views() -> Vec<Camera> {
        [
            ([0.0, 0.0, 0.45], [0.0, 0.0]),
            ([0.2, 0.05, 0.4], [0.05, 0.03]),
            ([-0.2, 0.1, 0.42], [-0.06, 0.04]),
            ([0.05, 0.22, 0.4], [0.05, -0.05]),
            ([0.1, -0.2, 0.45], [-0.05, -0.04]),
            ([-0.15, -0.15, 0.5], [0.07, 0.05]),
        ]
        .iter()
        .map(|&(o, a)| view(o, a))
        .collect()
    }

    fn truth_corners(cam: &Camera) -> Vec<[f64; 2]> {
        BOARD
            .corners()
            .iter()
            .map(|o| cam.project([o[0], o[1], 0.0]).unwrap())
            .collect()
    }

    #[test]
    fn exact_corners_give_the_exact_intrinsics() {
        let cams = views();
        let v: Vec<Vec<[f64; 2]>> = cams.iter().map(truth_corners).collect();
        let fit = calibrate(&BOARD, &v, 640, 480).unwrap();
        let t = lens();
        assert!((fit.k.fx - t.fx).abs() < 1e-4, "{:?}", fit.k);
        assert!((fit.k.fy - t.fy).abs() < 1e-4, "{:?}", fit.k);
        assert!(
            (fit.k.cx - t.cx).abs() < 1e-4 && (fit.k.cy - t.cy).abs() < 1e-4,
            "{:?}",
            fit.k
        );
        for (a, b) in fit.k.dist.iter().zip(&t.dist) {
            assert!((a - b).abs() < 1e-5, "{:?}", fit.k.dist);
        }
        assert!(fit.rms_px < 1e-5);
        // Each view's pose is the camera's.
        for (f, c) in fit.views.iter().zip(&cams) {
            assert!((f.pose.t - c.pose.t).norm() < 1e-7 && f.pose.angle_to(&c.pose) < 1e-7);
        }
    }

    #[test]
    fn too_few_or_parallel_views_are_refused_with_the_reason() {
        let cams = views();
        let v: Vec<Vec<[f64; 2]>> = cams.iter().take(2).map(truth_corners).collect();
        let e = calibrate(&BOARD, &v, 640, 480).unwrap_err();
        assert!(e.to_string().contains("too few views: 2"), "{e}");
        // Three photos from straight on, only moved: nothing fixes the focal length.
        let v: Vec<Vec<[f64; 2]>> = [0.4, 0.45, 0.5]
            .iter()
            .map(|&d| truth_corners(&view([0.0, 0.0, d], [0.0, 0.0])))
            .collect();
        let e = calibrate(&BOARD, &v, 640, 480).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("do not determine the intrinsics"), "{e}");
    }

    #[test]
    fn the_board_is_found_whole_in_order_and_to_a_tenth_of_a_pixel() {
        let cam = &views()[2];
        let img = render::chessboard_photo(cam, &BOARD, Degrade::default());
        let found = find(&img, BOARD.cols, BOARD.rows).unwrap();
        let truth = truth_corners(cam);
        // The same corner for the same index, up to the board's half-turn symmetry.
        let direct = found
            .iter()
            .zip(&truth)
            .map(|(a, b)| dist(*a, *b))
            .fold(0.0, f64::max);
        let turned = found
            .iter()
            .zip(truth.iter().rev())
            .map(|(a, b)| dist(*a, *b))
            .fold(0.0, f64::max);
        let worst = direct.min(turned);
        assert!(worst < 0.1, "worst corner error {worst} px");
        // Not there: a board with more corners than the photo shows.
        let e = find(&img, 10, 7).unwrap_err();
        assert_eq!(e.largest, (9, 6), "{e}");
        let blank = Gray::new(640, 480);
        assert_eq!(find(&blank, 9, 6).unwrap_err().candidates, 0);
    }

    #[test]
    fn board_sizes_parse() {
        assert_eq!(Board::parse_size("9x6"), Ok((9, 6)));
        assert!(Board::parse_size("9").unwrap_err().contains("COLSxROWS"));
        assert!(Board::parse_size("2x6").unwrap_err().contains("3-64"));
    }
}
