//! Echo-onset contact centre: the coupled elements are the scan lines whose tissue echoes
//! start at the probe face and continue. Not in the paper; an option (`Localizer::Onset`, and
//! the region behind `Localizer::Lowest`), measured against the paper's estimator in the same
//! run (docs/design.md "The onset localiser", method.md §3 for the paper's L1–L5).
//!
//! ## Why the column profile is not enough
//! On physics-grade frames (a transmit from the coupled elements, delay-and-sum with a
//! directivity-limited aperture, log compression), the tissue under the *uncoupled* lines is
//! not dark: beyond the air gap it is insonified and received by the coupled elements at the
//! coupled edge, and log compression turns that weak echo grey. The column sums (P1) of those
//! lines form a ramp beside the coupled plateau, which the paper's valid set (L2) takes in.
//! What separates the two is where each line's echoes *start*:
//! - a coupled line touches tissue at the face, so its echoes start in the first samples;
//! - beside the coupled edge, the lit tissue starts deeper with every line away from the
//!   edge (the edge of the coupled aperture's field runs outwards with depth);
//! - a lens ring-down of an uncoupled element is bright in the first millimetres, but it is a
//!   reverberation: smooth stripes and arcs, not speckle, and it ends within a few
//!   millimetres; the air gap is dark.
//!
//! ## Independent of the display (gain, dynamic range, TGC)
//! A scanner's display maps the echo level in dB linearly to grey (`g = a dB + b`, clipped):
//! gain moves `b`, dynamic range sets `a`. The lit level is therefore set in dB below the
//! tissue level, with `a` measured on the frame itself from speckle statistics: in fully
//! developed speckle the envelope is Rayleigh distributed, so the difference of two
//! independent log-envelope samples follows a logistic law whose mean magnitude is
//! `2 ln 2 * 10 / ln 10 = 6.02 dB` whatever the echo level. Two samples of one line `LAG`
//! lines apart are independent (farther than a speckle cell). So:
//! ```text
//! ref     = mean over the REF_LINES brightest lines of their mean pixel in the reference zone
//! a       = mean |I[m, j] - I[m, j + LAG]| over those lines and the zone / 6.02   (grey per dB)
//! tau     = max(ref - contrast_db * a, FLOOR * ref)                               (lit level)
//! ```
//! The reference zone is 2–30 % of the depth (below the near field, above most of the
//! attenuation a flat TGC leaves).
//!
//! ## Reverberation rejection
//! Speckle has no preferred direction; a ring-down's stripes and arcs have one. With the
//! gradient `g = (dI/dcol, dI/drow)` (central differences), the structure tensor `J` summed
//! over a band of rows and three lines gives the coherence
//! `c = ((Jxx - Jzz)^2 + 4 Jxz^2) / (Jxx + Jzz)^2` in `[0, 1]`: near 1 for stripes, well below
//! for speckle (a band without any gradient is 1: air, or a flat ring-down band). A band is
//! lit when it is bright and not coherent, or saturated:
//! ```text
//! T(k, j)    = mean of I[m, j] over the rows of band k        (B = min(M, 64) bands)
//! lit(k, j)  = T(k, j) >= tau  and  (c(k, j) < coherence  or  T(k, j) >= SATURATED * brightest)
//! coupled(j) = the first lit band is one of the first ceil(top B)
//!              and at least FILL of the first ceil(run B) bands are lit
//! ```
//! (A fraction, not an unbroken run: at low frequency a speckle grain fills a band and three
//! lines, so a band of tissue now and then looks oriented; a vessel or a shadow under a
//! reflector interrupts the tissue.) The coupled region is the longest run of coupled lines,
//! gaps of up to [`BRIDGE`] lines bridged (a dark speckle patch); the contact centre is its
//! midpoint (sub-column: half-integer when the run has an even length).
//!
//! ## Noise is not tissue
//! Electronic noise is Rayleigh speckle too, so an air frame at a high gain and dynamic range
//! (its noise floor displayed grey) would pass the tests above on every line. What separates
//! them is level: the tissue level `ref / a` in dB above the display's black level must be at
//! least [`MIN_DB`], and a region that reaches within [`FULL_MARGIN`] lines of both image
//! borders (no uncoupled line to compare with) at least [`FULL_DB`]. On the reference grid
//! (`fixtures/simus-grid/`, dev split) the noise of an air frame sits at most 6.1 dB above
//! black where it forms a partial region and 13 dB where it spans the image (80 dB dynamic
//! range, +6 dB gain); tissue at least 7.5 dB (6 MHz, flat TGC, 40 dB, -9 dB gain), a nearly
//! full contact at 20 dB. At such displays (the noise floor shown grey, or the tissue nearly
//! black) `contactus calibrate` sets the absolute threshold `mu_c` that decides.
//!
//! Bounded work: two passes over the pixels (the reference zone, then every pixel with its
//! four neighbours, row by row), then `O(N B)`; no allocation (three rows, one band's sums and
//! a bit set of lit bands per line on the stack, about 16 KiB).
//!
//! Defaults (`image.onset_*`, chosen on the development frames of `fixtures/simus/` and
//! `fixtures/simus-grid/`, never on a check set): `contrast_db` 20 dB, `coherence` 0.5,
//! `top` 0.05 of the depth (the first band or two of a DAS image are dim in the near field),
//! `run` 0.25 of the depth.

use crate::error::{Error, Result};
use crate::frame::{FrameView, Layout, MAX_COLUMNS, Pixel};

/// Number of depth bands (fewer when the frame has fewer rows).
pub const BANDS: usize = 64;

/// Lines of the brightest set that fixes the tissue level.
pub const REF_LINES: usize = 8;

/// Line distance of the speckle-spread samples (beyond a speckle cell on 128-line frames).
pub const LAG: usize = 4;

/// Largest gap of uncoupled lines inside the coupled region that is bridged.
pub const BRIDGE: usize = 3;

/// Mean magnitude of the difference of two independent Rayleigh log-envelopes, dB.
pub const SPECKLE_DIFF_DB: f64 = 6.020_599_913_279_624;

/// Lowest lit level as a fraction of the tissue level (a frame with no speckle spread).
pub const FLOOR: f64 = 0.05;

/// A band whose mean is at least this fraction of the brightest pixel of the reference zone
/// is saturated (no texture left to judge) and counts as lit when above `tau`.
pub const SATURATED: f64 = 0.98;

/// Fraction of the first `run` bands of a coupled line that must be lit.
pub const FILL: f64 = 0.5;

/// Least tissue level above the display's black level, dB (below: noise or nothing).
pub const MIN_DB: f64 = 7.0;

/// Least tissue level above black for a region that spans the image, dB.
pub const FULL_DB: f64 = 16.0;

/// A region starting and ending within this many lines of the borders spans the image (on
/// frames of at least 128 lines; `cols / 32` on narrower ones).
pub const FULL_MARGIN: usize = 4;

/// Parameters of the echo-onset localiser (`image.onset_*`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OnsetParams {
    /// Lit level below the tissue level, dB (measured on the frame's own speckle).
    pub contrast_db: f64,
    /// Largest structure-tensor coherence of a lit band (speckle, not a reverberation).
    pub coherence: f64,
    /// Depth, as a fraction of the frame's, within which a coupled line's echoes start.
    pub top: f64,
    /// Depth, as a fraction of the frame's, over which a line's echoes must continue to count
    /// as tissue (a lens ring-down is shorter).
    pub run: f64,
}

impl OnsetParams {
    /// The localiser's parameters in a parameter set.
    #[must_use]
    pub fn of(image: &crate::config::ImageParams) -> Self {
        Self {
            contrast_db: image.onset_contrast_db,
            coherence: image.onset_coherence,
            top: image.onset_top,
            run: image.onset_run,
        }
    }
}

/// The coupled region the echo onsets show, in columns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coupled {
    /// First coupled column.
    pub first: usize,
    /// Last coupled column.
    pub last: usize,
}

impl Coupled {
    /// Midpoint of the region, sub-column.
    #[must_use]
    pub fn centre(&self) -> f64 {
        0.5 * (self.first as f64 + self.last as f64)
    }
}

/// Pixel `I[m, j]` as f64, 0 outside the frame.
fn px<P: Pixel>(frame: &FrameView<'_, P>, m: usize, j: usize) -> f64 {
    let idx = match frame.layout() {
        Layout::RowMajor => m * frame.cols() + j,
        Layout::ScanLineMajor => j * frame.rows() + m,
    };
    frame.data().get(idx).map_or(0.0, |&p| p.value())
}

/// First row of band `k` of `bands` over `rows` rows (in u64: no overflow on a 32-bit board).
fn band_edge(k: usize, rows: usize, bands: usize) -> usize {
    (k as u64 * rows as u64 / bands.max(1) as u64) as usize
}

/// Row `m` of the frame as f64 into `out[..cols]`.
fn row_into<P: Pixel>(frame: &FrameView<'_, P>, m: usize, out: &mut [f64; MAX_COLUMNS]) {
    let cols = frame.cols();
    match frame.layout() {
        Layout::RowMajor => {
            let row = frame.data().get(m * cols..(m + 1) * cols).unwrap_or(&[]);
            for (o, &v) in out.iter_mut().zip(row) {
                *o = v.value();
            }
        }
        Layout::ScanLineMajor => {
            for (j, o) in out.iter_mut().enumerate().take(cols) {
                *o = px(frame, m, j);
            }
        }
    }
}

/// Adds one row's pixels and structure-tensor terms into `acc` (per line: sum, `gx^2`, `gz^2`,
/// `gx gz`; central differences, one-sided at the borders, `wz` the row's axial weight).
fn accumulate_row(here: &[f64], above: &[f64], below: &[f64], wz: f64, acc: &mut [[f64; 4]]) {
    let cols = here.len().min(above.len()).min(below.len()).min(acc.len());
    let add = |a: &mut [f64; 4], v: f64, gx: f64, gz: f64| {
        a[0] += v;
        a[1] += gx * gx;
        a[2] += gz * gz;
        a[3] += gx * gz;
    };
    let at = |r: &[f64], i: usize| r.get(i).copied().unwrap_or(0.0);
    if cols < 3 {
        for (j, a) in acc.iter_mut().enumerate().take(cols) {
            let (jl, jr) = (j.saturating_sub(1), (j + 1).min(cols.saturating_sub(1)));
            let wx = if jr > jl { 1.0 / (jr - jl) as f64 } else { 0.0 };
            add(a, at(here, j), (at(here, jr) - at(here, jl)) * wx, (at(below, j) - at(above, j)) * wz);
        }
        return;
    }
    if let Some(a) = acc.first_mut() {
        add(a, at(here, 0), at(here, 1) - at(here, 0), (at(below, 0) - at(above, 0)) * wz);
    }
    // interior lines: contiguous windows, no bounds checks in the loop
    let inner = acc.get_mut(1..cols - 1).unwrap_or(&mut []);
    let h = here.windows(3);
    let ab = above.get(1..).unwrap_or(&[]).iter().zip(below.get(1..).unwrap_or(&[]));
    for ((a, w), (&u, &d)) in inner.iter_mut().zip(h).zip(ab) {
        if let [l, c, r] = *w {
            add(a, c, (r - l) * 0.5, (d - u) * wz);
        }
    }
    if let Some(a) = acc.get_mut(cols - 1) {
        let j = cols - 1;
        add(a, at(here, j), at(here, j) - at(here, j - 1), (at(below, j) - at(above, j)) * wz);
    }
}

/// Lit bands of every line (bit `k` of `lit[j]`: band `k` of line `j` is lit), one pass over
/// the rows: per band, each line's pixel sum and structure-tensor sums `Jxx, Jzz, Jxz`, then the
/// tensor summed over the line and its two neighbours.
fn lit_bands<P: Pixel>(
    frame: &FrameView<'_, P>,
    bands: usize,
    tau: f64,
    saturated: f64,
    coherence_max: f64,
    lit: &mut [u64; MAX_COLUMNS],
) {
    let (rows, cols) = (frame.rows(), frame.cols());
    let last_col = cols.saturating_sub(1);
    // rows m - 1, m, m + 1 (clamped at the frame's first and last rows)
    let mut above = [0.0; MAX_COLUMNS];
    let mut here = [0.0; MAX_COLUMNS];
    let mut below = [0.0; MAX_COLUMNS];
    row_into(frame, 0, &mut here);
    above.copy_from_slice(&here);
    row_into(frame, 1.min(rows.saturating_sub(1)), &mut below);
    let mut acc = [[0.0f64; 4]; MAX_COLUMNS];
    let mut m = 0;
    for k in 0..bands {
        for a in acc.iter_mut() {
            *a = [0.0; 4];
        }
        let end = band_edge(k + 1, rows, bands);
        let n = (end - band_edge(k, rows, bands)).max(1) as f64;
        while m < end {
            let wz = match (m > 0, m + 1 < rows) {
                (true, true) => 0.5,
                (false, false) => 0.0,
                _ => 1.0,
            };
            accumulate_row(
                here.get(..cols).unwrap_or(&[]),
                above.get(..cols).unwrap_or(&[]),
                below.get(..cols).unwrap_or(&[]),
                wz,
                acc.get_mut(..cols).unwrap_or(&mut []),
            );
            m += 1;
            core::mem::swap(&mut above, &mut here);
            core::mem::swap(&mut here, &mut below);
            if m + 1 < rows {
                row_into(frame, m + 1, &mut below);
            } else {
                below.copy_from_slice(&here);
            }
        }
        for j in 0..cols {
            let mut jt = [0.0; 3];
            for i in j.saturating_sub(1)..=(j + 1).min(last_col) {
                if let Some(b) = acc.get(i) {
                    jt[0] += b[1];
                    jt[1] += b[2];
                    jt[2] += b[3];
                }
            }
            let trace = jt[0] + jt[1];
            let coherence = if trace > 0.0 {
                ((jt[0] - jt[1]) * (jt[0] - jt[1]) + 4.0 * jt[2] * jt[2]) / (trace * trace)
            } else {
                1.0
            };
            let mean = acc.get(j).map_or(0.0, |b| b[0]) / n;
            if mean >= tau
                && (coherence < coherence_max || mean >= saturated)
                && let Some(l) = lit.get_mut(j)
            {
                *l |= 1 << k;
            }
        }
    }
}

/// Tissue level, speckle spread (grey per dB) and brightest pixel of the reference zone.
fn reference<P: Pixel>(frame: &FrameView<'_, P>) -> Option<(f64, f64, f64)> {
    let (rows, cols) = (frame.rows(), frame.cols());
    let z0 = rows / 50;
    let z1 = (rows * 3 / 10).max(z0 + 1).min(rows);
    // the REF_LINES brightest lines by their mean over the zone (insertion into a short list)
    let mut top: [(f64, usize); REF_LINES] = [(f64::NEG_INFINITY, 0); REF_LINES];
    let mut brightest: f64 = 0.0;
    for j in 0..cols {
        let mut s = 0.0;
        for m in z0..z1 {
            let v = px(frame, m, j);
            s += v;
            brightest = brightest.max(v);
        }
        let mean = s / (z1 - z0) as f64;
        if let Some(last) = top.last_mut()
            && mean > last.0
        {
            *last = (mean, j);
            top.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        }
    }
    let used = top.iter().filter(|t| t.0.is_finite());
    let n = used.clone().count();
    if n == 0 {
        return None;
    }
    let level = used.clone().map(|t| t.0).sum::<f64>() / n as f64;
    let (mut d, mut count) = (0.0, 0usize);
    for &(_, j) in used {
        let other = if j + LAG < cols { j + LAG } else { j.saturating_sub(LAG) };
        if other == j {
            continue;
        }
        for m in z0..z1 {
            d += libm::fabs(px(frame, m, j) - px(frame, m, other));
            count += 1;
        }
    }
    let per_db = if count > 0 { d / count as f64 / SPECKLE_DIFF_DB } else { 0.0 };
    Some((level, per_db, brightest))
}

/// The coupled region of a frame whose column-sum peak is `peak` (P2).
///
/// # Errors
/// [`Error::NoSignal`] when the peak is not positive and finite, the frame has no tissue
/// level, or no line's echoes start at the face.
pub fn coupled_region<P: Pixel>(frame: &FrameView<'_, P>, peak: f64, p: &OnsetParams) -> Result<Coupled> {
    let (rows, cols) = (frame.rows(), frame.cols());
    if !(peak.is_finite() && peak > 0.0) || rows == 0 || cols == 0 {
        return Err(Error::NoSignal);
    }
    let (level, per_db, brightest) = reference(frame).ok_or(Error::NoSignal)?;
    if !(level > 0.0 && level.is_finite() && per_db.is_finite()) {
        return Err(Error::NoSignal);
    }
    let above_black = if per_db > 0.0 { level / per_db } else { f64::INFINITY };
    if above_black < MIN_DB {
        return Err(Error::NoSignal);
    }
    let tau = (level - p.contrast_db * per_db).max(FLOOR * level);
    let saturated = SATURATED * brightest;
    let bands = rows.min(BANDS);
    let top = (libm::ceil(p.top * bands as f64) as usize).max(1);
    let run = (libm::ceil(p.run * bands as f64) as usize).clamp(1, bands);

    let mut lit = [0u64; MAX_COLUMNS];
    lit_bands(frame, bands, tau, saturated, p.coherence, &mut lit);
    let mut best: Option<Coupled> = None;
    let mut region: Option<Coupled> = None;
    let run_mask = if run >= 64 { u64::MAX } else { (1u64 << run) - 1 };
    for (j, &l) in lit.iter().enumerate().take(cols) {
        let first_lit = l.trailing_zeros() as usize;
        let filled = (l & run_mask).count_ones();
        let coupled = l != 0 && first_lit < top && f64::from(filled) >= FILL * run as f64;
        if coupled {
            region = match region {
                Some(c) if j <= c.last + BRIDGE + 1 => Some(Coupled { first: c.first, last: j }),
                _ => Some(Coupled { first: j, last: j }),
            };
            if let Some(c) = region
                && best.is_none_or(|b| c.last - c.first > b.last - b.first)
            {
                best = Some(c);
            }
        }
    }
    // FULL_MARGIN lines on a 128-line frame, fewer on narrower ones
    let margin = FULL_MARGIN.min(cols / 32);
    match best {
        Some(b) if b.first <= margin && b.last + 1 + margin >= cols && above_black < FULL_DB => {
            Err(Error::NoSignal)
        }
        Some(b) => Ok(b),
        None => Err(Error::NoSignal),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_speckle_constant_is_the_mean_logistic_magnitude() {
        // |X| of a logistic law of scale s has mean 2 s ln 2; s = 10 / ln 10 dB for the
        // difference of two Rayleigh amplitudes' log-envelopes (Gumbel intensities)
        let s = 10.0 / core::f64::consts::LN_10;
        assert!((2.0 * s * core::f64::consts::LN_2 - SPECKLE_DIFF_DB).abs() < 1e-12);
    }
}
