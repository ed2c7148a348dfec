//! Ultrasound confidence maps by random walks, and a contact localiser built on them: the
//! peer against which the project's own localisers are scored on the same frames.
//!
//! Reference: A. Karamalis, W. Wein, T. Klein, N. Navab, "Ultrasound confidence maps using
//! random walks", Medical Image Analysis 16(6), 1101–1112, 2012,
//! doi:10.1016/j.media.2012.07.005. The same maps drive the confidence-based probe servoing
//! of UsTK / ViSP.
//!
//! ## The map
//! A frame of `M` rows (depth samples, row 0 at the probe face) by `N` columns (scan lines)
//! is a graph with one node per pixel and the 8-neighbourhood as edges. The confidence of a
//! pixel is the probability that a random walk started there reaches the transducer (row 0)
//! before the far end of the image (row `M - 1`): the solution of a Dirichlet problem for the
//! graph Laplacian.
//! ```text
//! I(i)  = (v(i) - min v) / (max v - min v)          intensities in [0, 1] (0 if flat)
//! l(i)  = r(i) / (M - 1)                            normalised depth in [0, 1]
//! g(i)  = I(i) * exp(-alpha * l(i))                 Beer–Lambert attenuation weighting
//! d_ij  = |g(i) - g(j)| / max_edges |g - g|         normalised difference (0 if all equal)
//! s_ij  = (d_ij + gamma * h_ij) / (1 + gamma)       h_ij = 1 for horizontal and diagonal
//!                                                   edges, 0 for vertical ones
//! w_ij  = exp(-beta * s_ij) + epsilon               edge weight
//! L     = D - W,  D(i, i) = sum_j w_ij              weighted graph Laplacian
//! x(r = 0) = 1,  x(r = M - 1) = 0                   transducer = source, far end = sink
//! L_U x_U = -B^T x_M = b,  b(i) = sum_{j in row 0} w_ij
//! ```
//! `L_U` is the Laplacian restricted to the free nodes (rows `1..M-1`), symmetric positive
//! definite; `b` collects the weights to the source row. Every free pixel's value is a
//! weighted mean of its neighbours', so the map lies in `[0, 1]`.
//!
//! The two normalisations of `s` follow the authors' published implementation (the
//! differences are scaled to `[0, 1]` before `beta` acts on them, then the horizontal penalty
//! is added and the scale renormalised), so `beta = 90` means the same on every frame whatever
//! its gain. The attenuation is the paper's form `I * exp(-alpha * l)`.
//!
//! Parameters ([`ConfidenceParams`], defaults = the paper's):
//! - `alpha` = 2.0, per unit of normalised depth (the whole frame's depth is 1): attenuation
//!   coefficient of the Beer–Lambert weighting;
//! - `beta` = 90, dimensionless: edge-weight sharpness on the normalised difference;
//! - `gamma` = 0.05, dimensionless (on the same normalised scale): penalty of the lateral
//!   (horizontal and diagonal) steps, which makes the walks follow the scan lines;
//! - `epsilon` = 1e-5: floor of every weight (the authors' value): every edge conducts, so
//!   `L_U` is non-singular and the walks can cross even the strongest reflector;
//! - `depth_step` = 2 rows: the solve runs on the frame averaged over blocks of `depth_step`
//!   rows in depth (512 -> 256 rows for the project's frames), and the map is interpolated
//!   linearly back to every row; `1` solves at full resolution. On a 512 x 128 frame of
//!   `fixtures/simus/` (release build, this project's 2-core machine under a load of ~10):
//!   0.46 s with step 2 against 0.96 s at full resolution, mean |difference| of the two maps
//!   0.022; map and span average 0.53 s a frame over the 60 frames;
//! - `tolerance` = 1e-6: relative residual `||b - L_U x|| / ||b||` at which the solve stops;
//!   `max_iterations` = 5000.
//!
//! ## The solver
//! Preconditioned conjugate gradient on `L_U`, matrix-free (the four edge-weight arrays of the
//! lattice). The preconditioner is block Jacobi with one block per scan line: the tridiagonal
//! part of `L_U` along each column (the full diagonal, the vertical edges) factorised once and
//! solved exactly by the Thomas algorithm. The lateral steps carry at most
//! `exp(-beta gamma / (1 + gamma)) ~ 0.014` of a vertical step's weight, so each column's
//! chain carries most of the operator. Measured on the 256 x 128 solves of
//! `fixtures/simus/`: about 340 iterations on a contact frame, 550 with lens ring-down, 790 on
//! the all-ring-down air frame. The start is the linear ramp from 1 to 0 (the map of a
//! featureless image).
//!
//! ## The contact localiser ([`coupled_span`])
//! The paper reads the map as the likelihood that the transmitted signal reaches a pixel. A
//! scan line is coupled when the signal got into the tissue: echoes that are present *and*
//! confident just beyond the face. In the first millimetres both tests are void: every pixel
//! next to the source row is confident (`C ~ 1`) and a lens ring-down or a reverberation of an
//! uncoupled element is as bright as tissue there. A ring-down is a strong horizontal
//! reflector, so the walks below it do not reach the transducer (the map collapses under
//! it), while below a coupled element the echoes continue with a confidence that decays with
//! attenuation. The measure is therefore taken over the band just below the face band:
//! ```text
//! I~(r, j) = I(r, j) / max I                      pixels scaled to [0, 1]
//! E(j)     = mean of C(r, j) * I~(r, j)           confident echo, rows in [0.1 M, 0.3 M)
//! F(j)     = mean of I~(r, j)                     face echo, rows in [0, 0.1 M)
//! coupled(j) = E(j) >= 0.5 * max_k E(k)           half maximum of the confident echo
//! in contact = max_k E(k) >= 0.15 * max_k F(k)    (and max I > 0)
//! ```
//! The span is the longest run of coupled columns (first, last), its centre the midpoint;
//! out of contact there is none. The half-maximum is the usual width rule of a plateau and is
//! not fitted to any setting. The band and the contact floor were chosen once, after looking
//! at the maps of a few `dev` frames and the two air frames of `fixtures/simus/` (the `check`
//! frames played no part): under a dark uncoupled line the map is that of a featureless
//! medium, `C ~ 1 - l`, higher than under tissue, so confidence alone (without the echo)
//! would pick the uncoupled lines; the floor (a confident echo of at least 15 % of the
//! brightest face echo) sits between the all-ring-down air frame (7 %) and a coupled
//! ring-down frame (`dev_d2_r+0_ring`, 26 %).
//!
//! What the rule cannot see, by construction of the map: a dark air gap under an uncoupled
//! element is featureless and walks cross it freely, so tissue lit beyond the gap (the grey
//! ramp beside the coupled plateau of a physics-grade frame) reads as confident echo and
//! widens the span, and a dip of the echo inside the plateau can split the run. Measured by
//! `lab/tests/confidence.rs` on `fixtures/simus/` (span midpoint, mm of arc): `dev` 2.45 RMSE /
//! 8.25 max (1.25 / 1.65 with ring-down, 3.23 / 8.25 without), `check` 2.26 / 7.26 (1.37 / 1.65
//! with, 2.88 / 7.26 without); contact state right on all 60 frames.

use contactus_core::frame::{FrameView, Layout, Pixel};
use std::fmt;

/// Parameters of the confidence map; see the module documentation for units and meaning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfidenceParams {
    /// Attenuation coefficient per unit of normalised depth.
    pub alpha: f64,
    /// Edge-weight sharpness.
    pub beta: f64,
    /// Penalty of horizontal and diagonal steps (normalised difference units).
    pub gamma: f64,
    /// Floor added to every edge weight.
    pub epsilon: f64,
    /// Rows averaged into one node of the solve (1 = full resolution).
    pub depth_step: usize,
    /// Relative residual at which the conjugate gradient stops.
    pub tolerance: f64,
    /// Iteration cap of the conjugate gradient.
    pub max_iterations: usize,
}

impl Default for ConfidenceParams {
    fn default() -> Self {
        Self {
            alpha: 2.0,
            beta: 90.0,
            gamma: 0.05,
            epsilon: 1e-5,
            depth_step: 2,
            tolerance: 1e-6,
            max_iterations: 5000,
        }
    }
}

/// Why a confidence map could not be computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfidenceError {
    /// The pixel count is not `rows * cols`, a size is zero, or the solve would have fewer
    /// than three rows.
    Shape,
    /// A pixel is NaN or infinite.
    NonFinite,
    /// A parameter is out of range (negative, non-finite, or a zero step / tolerance).
    Params,
    /// The conjugate gradient stopped at the iteration cap above the tolerance.
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// Relative residual reached.
        residual: f64,
    },
}

impl fmt::Display for ConfidenceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Shape => {
                write!(f, "confidence map: frame shape (needs rows * cols pixels, at least 3 rows to solve)")
            }
            Self::NonFinite => write!(f, "confidence map: a pixel is NaN or infinite"),
            Self::Params => write!(f, "confidence map: a parameter is out of range"),
            Self::NotConverged { iterations, residual } => {
                write!(
                    f,
                    "confidence map: conjugate gradient not converged after {iterations} iterations (relative residual {residual:.3e})"
                )
            }
        }
    }
}

impl std::error::Error for ConfidenceError {}

/// A confidence map, `rows x cols`, row-major, values in `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfidenceMap {
    /// Rows (depth samples), as in the input frame.
    pub rows: usize,
    /// Columns (scan lines).
    pub cols: usize,
    /// The confidence of every pixel, `values[r * cols + c]`.
    pub values: Vec<f64>,
    /// Rows of the grid the system was solved on (`ceil(rows / depth_step)`).
    pub solve_rows: usize,
    /// Conjugate-gradient iterations.
    pub iterations: usize,
    /// Relative residual reached.
    pub residual: f64,
}

impl ConfidenceMap {
    /// The confidence at (`row`, `col`), `None` outside the map.
    #[must_use]
    pub fn get(&self, row: usize, col: usize) -> Option<f64> {
        if row >= self.rows || col >= self.cols {
            return None;
        }
        self.values.get(row * self.cols + col).copied()
    }
}

/// Edge weights of the 8-neighbour lattice of an `m x n` grid, each stored at its upper
/// (or left) node: `down[k]` joins `k` and `k + n`, `right[k]` joins `k` and `k + 1`,
/// `down_right[k]` joins `k` and `k + n + 1`, `down_left[k]` joins `k` and `k + n - 1`
/// (0 where the neighbour does not exist).
struct Lattice {
    m: usize,
    n: usize,
    down: Vec<f64>,
    right: Vec<f64>,
    down_right: Vec<f64>,
    down_left: Vec<f64>,
    degree: Vec<f64>,
}

impl Lattice {
    fn new(g: &[f64], m: usize, n: usize, p: &ConfidenceParams) -> Self {
        let len = m * n;
        let mut down = vec![0.0; len];
        let mut right = vec![0.0; len];
        let mut down_right = vec![0.0; len];
        let mut down_left = vec![0.0; len];
        // Raw differences first, then the normalisation by their maximum.
        let mut dmax: f64 = 0.0;
        for r in 0..m {
            for c in 0..n {
                let k = r * n + c;
                let gk = g[k];
                if r + 1 < m {
                    down[k] = (gk - g[k + n]).abs();
                    dmax = dmax.max(down[k]);
                    if c + 1 < n {
                        down_right[k] = (gk - g[k + n + 1]).abs();
                        dmax = dmax.max(down_right[k]);
                    }
                    if c > 0 {
                        down_left[k] = (gk - g[k + n - 1]).abs();
                        dmax = dmax.max(down_left[k]);
                    }
                }
                if c + 1 < n {
                    right[k] = (gk - g[k + 1]).abs();
                    dmax = dmax.max(right[k]);
                }
            }
        }
        let scale = if dmax > 0.0 { 1.0 / dmax } else { 0.0 };
        let weight = |d: f64, lateral: bool| {
            let h = if lateral { p.gamma } else { 0.0 };
            (-p.beta * (d * scale + h) / (1.0 + p.gamma)).exp() + p.epsilon
        };
        let mut degree = vec![0.0; len];
        for r in 0..m {
            for c in 0..n {
                let k = r * n + c;
                if r + 1 < m {
                    let w = weight(down[k], false);
                    down[k] = w;
                    degree[k] += w;
                    degree[k + n] += w;
                    if c + 1 < n {
                        let w = weight(down_right[k], true);
                        down_right[k] = w;
                        degree[k] += w;
                        degree[k + n + 1] += w;
                    }
                    if c > 0 {
                        let w = weight(down_left[k], true);
                        down_left[k] = w;
                        degree[k] += w;
                        degree[k + n - 1] += w;
                    }
                }
                if c + 1 < n {
                    let w = weight(right[k], true);
                    right[k] = w;
                    degree[k] += w;
                    degree[k + 1] += w;
                }
            }
        }
        Self { m, n, down, right, down_right, down_left, degree }
    }

    /// Number of free nodes (rows `1..m-1`).
    fn free(&self) -> usize {
        (self.m - 2) * self.n
    }

    /// `y = L_U x` over the free nodes; free node `u` is lattice node `u + n`.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        let f = self.free();
        // Diagonal.
        for u in 0..f {
            y[u] = self.degree[u + n] * x[u];
        }
        // Each edge between two free nodes once, both directions.
        for u in 0..f {
            let k = u + n;
            let c = u % n;
            let xu = x[u];
            if c + 1 < n {
                let w = self.right[k];
                y[u] -= w * x[u + 1];
                y[u + 1] -= w * xu;
            }
            if u + n < f {
                let w = self.down[k];
                y[u] -= w * x[u + n];
                y[u + n] -= w * xu;
                if c + 1 < n {
                    let w = self.down_right[k];
                    y[u] -= w * x[u + n + 1];
                    y[u + n + 1] -= w * xu;
                }
                if c > 0 {
                    let w = self.down_left[k];
                    y[u] -= w * x[u + n - 1];
                    y[u + n - 1] -= w * xu;
                }
            }
        }
    }

    /// `b`: the weights from every free node of row 1 to the source row 0.
    fn rhs(&self) -> Vec<f64> {
        let n = self.n;
        let mut b = vec![0.0; self.free()];
        for c in 0..n {
            // Row-0 node c joins row-1 nodes c (down), c + 1 (down_right), c - 1 (down_left).
            b[c] += self.down[c];
            if c + 1 < n {
                b[c + 1] += self.down_right[c];
            }
            if c > 0 {
                b[c - 1] += self.down_left[c];
            }
        }
        b
    }
}

/// Block-Jacobi preconditioner: per column, the tridiagonal part of `L_U` (diagonal and
/// vertical edges), LDL-factorised for the Thomas algorithm.
struct LinePreconditioner {
    rows: usize,
    n: usize,
    /// Pivots `d'` per free node.
    pivot: Vec<f64>,
    /// Sub-diagonal multipliers `l(u) = -w_up / d'(u - n)` per free node (0 on the first row).
    lower: Vec<f64>,
}

impl LinePreconditioner {
    fn new(lat: &Lattice) -> Self {
        let n = lat.n;
        let rows = lat.m - 2;
        let f = lat.free();
        let mut pivot = vec![0.0; f];
        let mut lower = vec![0.0; f];
        for c in 0..n {
            pivot[c] = lat.degree[c + n];
            for r in 1..rows {
                let u = r * n + c;
                // Vertical edge between free nodes u - n and u, stored at lattice node u.
                let w = lat.down[u];
                let l = -w / pivot[u - n];
                lower[u] = l;
                pivot[u] = lat.degree[u + n] + l * w;
            }
        }
        Self { rows, n, pivot, lower }
    }

    /// `z = P^{-1} r`.
    fn solve(&self, r: &[f64], z: &mut [f64]) {
        let n = self.n;
        // Forward: y(u) = r(u) - l(u) y(u - n), done row by row over all columns.
        z[..n].copy_from_slice(&r[..n]);
        for u in n..self.rows * n {
            z[u] = r[u] - self.lower[u] * z[u - n];
        }
        // Diagonal and backward: x(u) = y(u) / d'(u) - l(u + n) x(u + n).
        for u in (0..self.rows * n).rev() {
            let mut v = z[u] / self.pivot[u];
            if u + n < self.rows * n {
                v -= self.lower[u + n] * z[u + n];
            }
            z[u] = v;
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Preconditioned conjugate gradient on `L_U x = b` from `x`; returns (iterations, relative
/// residual).
fn pcg(lat: &Lattice, b: &[f64], x: &mut [f64], p: &ConfidenceParams) -> (usize, f64) {
    let f = b.len();
    let pre = LinePreconditioner::new(lat);
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        x.fill(0.0);
        return (0, 0.0);
    }
    let mut r = vec![0.0; f];
    lat.apply(x, &mut r);
    for (ri, bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
    }
    let mut z = vec![0.0; f];
    pre.solve(&r, &mut z);
    let mut d = z.clone();
    let mut q = vec![0.0; f];
    let mut rz = dot(&r, &z);
    let mut res = dot(&r, &r).sqrt() / bnorm;
    let mut it = 0;
    while res > p.tolerance && it < p.max_iterations {
        lat.apply(&d, &mut q);
        let dq = dot(&d, &q);
        if dq <= 0.0 {
            break;
        }
        let a = rz / dq;
        for i in 0..f {
            x[i] += a * d[i];
            r[i] -= a * q[i];
        }
        it += 1;
        res = dot(&r, &r).sqrt() / bnorm;
        if res <= p.tolerance {
            break;
        }
        pre.solve(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..f {
            d[i] = z[i] + beta * d[i];
        }
    }
    (it, res)
}

fn check_params(p: &ConfidenceParams) -> Result<(), ConfidenceError> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    if !(ok(p.alpha) && ok(p.beta) && ok(p.gamma) && ok(p.epsilon))
        || p.depth_step == 0
        || !(p.tolerance.is_finite() && p.tolerance > 0.0)
    {
        return Err(ConfidenceError::Params);
    }
    Ok(())
}

/// The confidence map of a row-major frame of `rows` depth samples by `cols` scan lines
/// (`image[r * cols + c]`, any finite scale: the map normalises it).
///
/// # Errors
/// [`ConfidenceError::Shape`], [`ConfidenceError::NonFinite`], [`ConfidenceError::Params`], or
/// [`ConfidenceError::NotConverged`] when the solve hits `max_iterations`.
pub fn confidence_map(
    image: &[f64],
    rows: usize,
    cols: usize,
    params: &ConfidenceParams,
) -> Result<ConfidenceMap, ConfidenceError> {
    check_params(params)?;
    if rows == 0 || cols == 0 || rows.checked_mul(cols) != Some(image.len()) {
        return Err(ConfidenceError::Shape);
    }
    if image.iter().any(|v| !v.is_finite()) {
        return Err(ConfidenceError::NonFinite);
    }
    let step = params.depth_step;
    let m = rows.div_ceil(step);
    if m < 3 {
        return Err(ConfidenceError::Shape);
    }
    let n = cols;
    // Depth blocks of `step` rows (the last may be shorter), averaged.
    let mut g = vec![0.0; m * n];
    for (k, block) in image.chunks(step * n).enumerate() {
        let count = (block.len() / n) as f64;
        let out = &mut g[k * n..(k + 1) * n];
        for row in block.chunks(n) {
            for (o, v) in out.iter_mut().zip(row) {
                *o += v;
            }
        }
        for o in out.iter_mut() {
            *o /= count;
        }
    }
    let (lo, hi) = g.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let span = hi - lo;
    for (k, v) in g.iter_mut().enumerate() {
        let depth = (k / n) as f64 / (m - 1) as f64;
        let i = if span > 0.0 { (*v - lo) / span } else { 0.0 };
        *v = i * (-params.alpha * depth).exp();
    }
    let lat = Lattice::new(&g, m, n, params);
    let b = lat.rhs();
    let mut x: Vec<f64> = (0..lat.free()).map(|u| 1.0 - (u / n + 1) as f64 / (m - 1) as f64).collect();
    let (iterations, residual) = pcg(&lat, &b, &mut x, params);
    if residual > params.tolerance {
        return Err(ConfidenceError::NotConverged { iterations, residual });
    }
    // Solved grid with its boundary rows.
    let mut solved = vec![0.0; m * n];
    solved[..n].fill(1.0);
    solved[n..(m - 1) * n].copy_from_slice(&x);
    // Back to every input row: block k's centre sits at row k * step + (len_k - 1) / 2.
    let centre = |k: usize| {
        let len = step.min(rows - k * step);
        (k * step) as f64 + (len as f64 - 1.0) / 2.0
    };
    let mut values = vec![0.0; rows * n];
    let mut k = 0;
    for r in 0..rows {
        let rf = r as f64;
        while k + 1 < m - 1 && centre(k + 1) <= rf {
            k += 1;
        }
        let (c0, c1) = (centre(k), centre(k + 1));
        let t = ((rf - c0) / (c1 - c0)).clamp(0.0, 1.0);
        for c in 0..n {
            let a = solved[k * n + c];
            let b = solved[(k + 1) * n + c];
            values[r * n + c] = (a + t * (b - a)).clamp(0.0, 1.0);
        }
    }
    Ok(ConfidenceMap { rows, cols, values, solve_rows: m, iterations, residual })
}

/// [`confidence_map`] of an 8-bit row-major frame.
///
/// # Errors
/// As [`confidence_map`].
pub fn confidence_map_u8(
    pixels: &[u8],
    rows: usize,
    cols: usize,
    params: &ConfidenceParams,
) -> Result<ConfidenceMap, ConfidenceError> {
    let image: Vec<f64> = pixels.iter().map(|&v| f64::from(v)).collect();
    confidence_map(&image, rows, cols, params)
}

/// Fraction of the depth of the face band (rows `[0, FACE_BAND M)`).
pub const FACE_BAND: f64 = 0.1;
/// Fraction of the depth where the confident-echo band ends (rows `[FACE_BAND M, ECHO_BAND_END M)`).
pub const ECHO_BAND_END: f64 = 0.3;
/// A column is coupled when its confident echo is at least this fraction of the frame's
/// largest.
pub const COUPLED_FRACTION: f64 = 0.5;
/// In contact when the largest confident echo is at least this fraction of the brightest
/// face echo.
pub const CONTACT_FLOOR: f64 = 0.15;

/// The coupled span of a frame from its confidence map: first and last coupled column, or
/// `None` when out of contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// First coupled column.
    pub first: f64,
    /// Last coupled column.
    pub last: f64,
}

impl Span {
    /// The span's centre, in columns.
    #[must_use]
    pub fn mid(&self) -> f64 {
        0.5 * (self.first + self.last)
    }
}

/// The coupled span of a row-major frame and its confidence map (the rule in the module
/// documentation).
///
/// # Errors
/// As [`confidence_map`].
pub fn span_from_image(
    image: &[f64],
    rows: usize,
    cols: usize,
    params: &ConfidenceParams,
) -> Result<Option<Span>, ConfidenceError> {
    let map = confidence_map(image, rows, cols, params)?;
    Ok(span_of_map(image, &map))
}

/// The span rule on a frame and its map (same shape).
fn span_of_map(image: &[f64], map: &ConfidenceMap) -> Option<Span> {
    let (rows, cols) = (map.rows, map.cols);
    let peak = image.iter().fold(0.0_f64, |a, &v| a.max(v));
    if peak <= 0.0 || image.len() != rows * cols || map.values.len() != rows * cols {
        return None;
    }
    let face_end = ((FACE_BAND * rows as f64).round() as usize).clamp(1, rows);
    let echo_end = ((ECHO_BAND_END * rows as f64).round() as usize).clamp(face_end, rows);
    if echo_end <= face_end {
        return None;
    }
    let mut echo = vec![0.0; cols];
    let mut face = vec![0.0; cols];
    for r in 0..echo_end {
        let row = &image[r * cols..(r + 1) * cols];
        let conf = &map.values[r * cols..(r + 1) * cols];
        if r < face_end {
            for (f, v) in face.iter_mut().zip(row) {
                *f += v / peak;
            }
        } else {
            for ((e, v), c) in echo.iter_mut().zip(row).zip(conf) {
                *e += c * v / peak;
            }
        }
    }
    let (nf, ne) = (face_end as f64, (echo_end - face_end) as f64);
    let face_max = face.iter().fold(0.0_f64, |a, &v| a.max(v / nf));
    let echo_max = echo.iter().fold(0.0_f64, |a, &v| a.max(v / ne));
    if echo_max <= 0.0 || echo_max < CONTACT_FLOOR * face_max {
        return None;
    }
    let level = COUPLED_FRACTION * echo_max * ne;
    let mut best: Option<(usize, usize)> = None;
    let mut start = None;
    for j in 0..=cols {
        let on = echo.get(j).is_some_and(|&e| e >= level);
        match (on, start) {
            (true, None) => start = Some(j),
            (false, Some(s)) => {
                if best.is_none_or(|(a, b)| j - s > b + 1 - a) {
                    best = Some((s, j - 1));
                }
                start = None;
            }
            _ => {}
        }
    }
    best.map(|(a, b)| Span { first: a as f64, last: b as f64 })
}

/// The coupled span of an 8-bit row-major frame (`rows` depth samples by `cols` scan lines)
/// with the default parameters: `(first, last)` coupled column, `None` out of contact or when
/// the map cannot be computed. The entry point of the scoring table.
#[must_use]
pub fn coupled_span_u8(pixels: &[u8], rows: usize, cols: usize) -> Option<(f64, f64)> {
    let image: Vec<f64> = pixels.iter().map(|&v| f64::from(v)).collect();
    span_from_image(&image, rows, cols, &ConfidenceParams::default())
        .ok()
        .flatten()
        .map(|s| (s.first, s.last))
}

/// The coupled span of a frame of any pixel type and layout with the default parameters:
/// `(first, last)` coupled column, `None` out of contact or when the map cannot be computed.
#[must_use]
pub fn coupled_span<P: Pixel>(frame: &FrameView<'_, P>) -> Option<(f64, f64)> {
    let (rows, cols) = (frame.rows(), frame.cols());
    let data = frame.data();
    let image: Vec<f64> = match frame.layout() {
        Layout::RowMajor => data.iter().map(|p| p.value()).collect(),
        Layout::ScanLineMajor => {
            let mut out = vec![0.0; rows * cols];
            for (j, line) in data.chunks(rows).enumerate() {
                for (m, p) in line.iter().enumerate() {
                    out[m * cols + j] = p.value();
                }
            }
            out
        }
    };
    span_from_image(&image, rows, cols, &ConfidenceParams::default())
        .ok()
        .flatten()
        .map(|s| (s.first, s.last))
}
