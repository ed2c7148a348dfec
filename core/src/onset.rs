//! Echo-onset contact centre: the coupled elements are the scan lines whose tissue echoes
//! start at the probe face. Not in the paper; an option (`Localizer::Onset`), measured
//! against the paper's estimator in the same run.
//!
//! ## Why the column profile is not enough
//! On physics-grade frames (a transmit from the coupled elements only, delay-and-sum with a
//! directivity-limited aperture, log compression), the tissue under the *uncoupled* lines is
//! not dark: beyond the air gap it is insonified and received by the coupled elements at the
//! coupled edge, and log compression turns that weak echo grey. The column sums (P1) of those
//! lines form a ramp beside the coupled plateau, which the paper's valid set (L2) takes in,
//! so the fixed-width parabola reads ramp and plateau as one flank. What separates the two
//! is where each line's echoes *start*:
//! - a coupled line touches tissue at the face, so its echoes start in the first samples;
//! - beside the coupled edge, the lit tissue starts deeper with every line away from the
//!   edge (the edge of the coupled aperture's field runs outwards with depth);
//! - a lens ring-down of an uncoupled element is bright in the first millimetres but ends
//!   within a few millimetres (a short run), and the air gap is dark.
//!
//! ## Method (bounded work: one pass over the pixels, then O(N B))
//! With `B = min(M, 64)` depth bands of equal rows:
//! ```text
//! T(k, j) = mean of I[m, j] over the rows of band k               (band means)
//! tau     = onset_fraction * A_c / M                             (lit level)
//! lit(k, j) = T(k, j) >= tau
//! onset(j) = first band k starting a lit run of >= ceil(onset_run B) bands, a run
//!            continuing across single unlit bands (speckle)
//! coupled(j) = onset(j) < ceil(onset_top B)
//! ```
//! The coupled region is the longest run of coupled columns (single-column gaps bridged);
//! the contact centre is its midpoint (sub-column: half-integer when the run has an even
//! length). `tau` is relative to the brightest column's mean pixel, so the estimator does not
//! depend on the display gain or on the pixel type. With no coupled column (a frame whose
//! brightest column has no early onset), the parabola's vertex is used.
//!
//! Defaults (tuned on the physics-based reference frames of `fixtures/simus/`, `dev` set):
//! `onset_fraction` 0.5, `onset_top` 0.05 of the depth (the first band or two of a DAS image
//! are dim in the near field), `onset_run` 0.25 of the depth.

use crate::error::{Error, Result};
use crate::frame::{FrameView, Layout, Pixel};

/// Number of depth bands (fewer when the frame has fewer rows).
pub const BANDS: usize = 64;

/// Parameters of the echo-onset localiser (`image.onset_*`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OnsetParams {
    /// Lit level as a fraction of the brightest column's mean pixel `A_c / M`.
    pub fraction: f64,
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
        Self { fraction: image.onset_fraction, top: image.onset_top, run: image.onset_run }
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

/// Band means of column `j`: `out[k]` for `k < bands`.
fn band_means<P: Pixel>(frame: &FrameView<'_, P>, j: usize, bands: usize, out: &mut [f64; BANDS]) {
    let rows = frame.rows();
    let cols = frame.cols();
    let data = frame.data();
    for (k, o) in out.iter_mut().enumerate().take(bands) {
        // in u64: k * rows cannot overflow a 32-bit usize on the board
        let edge = |k: usize| (k as u64 * rows as u64 / bands.max(1) as u64) as usize;
        let (m0, m1) = (edge(k), edge(k + 1));
        let mut s = 0.0;
        for m in m0..m1 {
            let idx = match frame.layout() {
                Layout::RowMajor => m * cols + j,
                Layout::ScanLineMajor => j * rows + m,
            };
            s += data.get(idx).map_or(0.0, |&p| p.value());
        }
        *o = s / (m1 - m0).max(1) as f64;
    }
}

/// First band starting a lit run of at least `run` bands (single unlit bands bridged).
fn onset_band(t: &[f64], tau: f64, run: usize) -> Option<usize> {
    let mut k = 0;
    while k < t.len() {
        if t.get(k).is_some_and(|&v| v >= tau) {
            let start = k;
            let mut end = k;
            let mut i = k + 1;
            while i < t.len() {
                let lit = t.get(i).is_some_and(|&v| v >= tau);
                if lit {
                    end = i;
                } else if !t.get(i + 1).is_some_and(|&v| v >= tau) {
                    break;
                }
                i += 1;
            }
            if end + 1 - start >= run {
                return Some(start);
            }
            k = end + 1;
        } else {
            k += 1;
        }
    }
    None
}

/// The coupled region of a frame whose column-sum peak is `peak` (P2).
///
/// # Errors
/// [`Error::NoSignal`] when the peak is not positive and finite, or no column's echoes start
/// at the face.
pub fn coupled_region<P: Pixel>(frame: &FrameView<'_, P>, peak: f64, p: &OnsetParams) -> Result<Coupled> {
    let rows = frame.rows();
    if !(peak.is_finite() && peak > 0.0) || rows == 0 {
        return Err(Error::NoSignal);
    }
    let bands = rows.min(BANDS);
    let tau = p.fraction * peak / rows as f64;
    let top = (libm::ceil(p.top * bands as f64) as usize).max(1);
    let run = (libm::ceil(p.run * bands as f64) as usize).clamp(1, bands);
    let mut t = [0.0; BANDS];
    let mut best: Option<Coupled> = None;
    let mut cur: Option<Coupled> = None;
    for j in 0..frame.cols() {
        band_means(frame, j, bands, &mut t);
        let coupled = onset_band(t.get(..bands).unwrap_or(&[]), tau, run).is_some_and(|k| k < top);
        if coupled {
            cur = match cur {
                // bridge a single uncoupled column (a dark speckle band)
                Some(c) if j <= c.last + 2 => Some(Coupled { first: c.first, last: j }),
                _ => Some(Coupled { first: j, last: j }),
            };
            if let Some(c) = cur
                && best.is_none_or(|b| c.last - c.first > b.last - b.first)
            {
                best = Some(c);
            }
        }
    }
    best.ok_or(Error::NoSignal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_bright_run_at_the_top_is_not_an_onset() {
        // 64 bands: a ring-down over bands 0..5, dark to 20, tissue from 20 on
        let mut t = [0.0; 64];
        for v in t.iter_mut().take(5) {
            *v = 200.0;
        }
        for v in t.iter_mut().skip(20) {
            *v = 150.0;
        }
        assert_eq!(onset_band(&t, 100.0, 16), Some(20));
        // one dark band inside the tissue is bridged, two end the run
        t[30] = 0.0;
        assert_eq!(onset_band(&t, 100.0, 40), Some(20));
        t[31] = 0.0;
        assert_eq!(onset_band(&t, 100.0, 40), None);
    }
}
