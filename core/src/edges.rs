//! Edge-based contact centre: an alternative to the paper's fixed-width parabola (L1–L4) that
//! stays accurate when the coupled region is cut by the image edge. Not in the paper; an
//! option (`Localizer::Edges`), measured against the paper's estimator in the same run.
//!
//! Against a flat or gently curved surface, the acoustically coupled part of the arc is
//! symmetric about the lowest arc point: its two edges sit at `theta_low +- phi`, where the
//! coupled half-angle `phi` depends on the indentation (`phi = acos(1 - delta / r_p)` for a
//! rigid flat surface). The image shows `+-Psi_p / 2` of the arc, so once the probe rolls by
//! more than `Psi_p / 2 - phi` one edge leaves the image and the visible profile is one-sided;
//! a fixed-width parabola then drifts towards the image centre. This estimator instead:
//! 1. finds the outermost columns whose sum exceeds `edge_fraction * A_c` on each side and
//!    places each edge at the sub-column crossing of that threshold (linear interpolation);
//!    an edge with no crossing inside the image is *cut*;
//! 2. with both edges visible, the centre is their midpoint, and the half-width
//!    `(right - left) / 2` updates a running estimate (exponential average, rate
//!    `edge_learn_rate`);
//! 3. with one edge cut, the centre is the visible edge moved inwards by the expected
//!    half-width;
//!
//! The expected half-width: when the current indentation `delta` is known (the loop derives
//! it from the surface model, [`crate::controller::Diagnostics::indentation`], and the frame
//! side is told with [`crate::FrameProcessor::set_indentation`]), it is the geometric
//! half-angle `acos(1 - delta / r_p)` in columns plus a learned offset (what the image's
//! threshold crossing sits inside the geometric edge, learned in step 2 only while the
//! indentation is steady, [`STEADY_COLUMNS`]), so it follows the
//! indentation as it changes with roll. Without an indentation it is the learned half-width
//! itself (the nominal `edge_half_width` until one is learned).
//! 4. with both edges cut, the edges say nothing about the centre: the parabola's vertex is
//!    used.
//!
//! Work is bounded by `N` (two scans for the outermost crossings).

use crate::error::{Error, Result};

/// The visible edges of the coupled region, in columns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edges {
    /// Left edge (towards column 0), sub-column; 0 when cut.
    pub left: f64,
    /// Right edge (towards column N-1), sub-column; N-1 when cut.
    pub right: f64,
    /// The region runs into column 0.
    pub left_cut: bool,
    /// The region runs into column N-1.
    pub right_cut: bool,
}

/// Finds the outermost threshold crossings of `sums` at `fraction` of the peak.
///
/// # Errors
/// [`Error::EmptyFrame`] for an empty profile, [`Error::NoSignal`] when the peak is not
/// positive and finite.
pub fn find_edges(sums: &[f64], fraction: f64) -> Result<Edges> {
    let n = sums.len();
    if n == 0 {
        return Err(Error::EmptyFrame);
    }
    let peak = sums.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v));
    if !(peak.is_finite() && peak > 0.0) || sums.iter().any(|v| !v.is_finite()) {
        return Err(Error::NoSignal);
    }
    let thr = fraction * peak;
    let first = sums.iter().position(|&v| v > thr).unwrap_or(0);
    let last = sums.iter().rposition(|&v| v > thr).unwrap_or(n - 1);
    let crossing = |outside: usize, inside: usize| -> f64 {
        let (a, b) = (sums.get(outside).copied().unwrap_or(0.0), sums.get(inside).copied().unwrap_or(0.0));
        let frac = if b > a { ((thr - a) / (b - a)).clamp(0.0, 1.0) } else { 0.5 };
        outside as f64 + frac * (inside as f64 - outside as f64)
    };
    let (left, left_cut) = if first == 0 { (0.0, true) } else { (crossing(first - 1, first), false) };
    let (right, right_cut) =
        if last + 1 >= n { ((n - 1) as f64, true) } else { (crossing(last + 1, last), false) };
    Ok(Edges { left, right, left_cut, right_cut })
}

/// The running half-width and the centre rule (steps 2–4 of the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeTracker {
    half_width: Option<f64>,
    offset: Option<f64>,
    /// The geometric half-width of the previous frame, columns.
    last_geometric: Option<f64>,
}

/// The offset is learned only from frames whose geometric half-width moved less than this
/// since the previous frame, columns: the hint is the loop's indentation now, not at the
/// frame's acquisition, so while the indentation changes (a touch-down) the two disagree.
pub const STEADY_COLUMNS: f64 = 0.5;

fn learn(old: Option<f64>, new: f64, rate: f64) -> Option<f64> {
    Some(match old {
        Some(h) => h + rate * (new - h),
        None => new,
    })
}

/// Geometric coupled half-angle of an arc of radius `radius` pressed `delta` into a flat
/// surface, rad: `acos(1 - delta / radius)`, 0 for `delta <= 0`, pi for `delta >= 2 radius`.
#[must_use]
pub fn coupled_half_angle(delta: f64, radius: f64) -> f64 {
    if !(delta > 0.0 && radius > 0.0) {
        return 0.0;
    }
    libm::acos((1.0 - delta / radius).clamp(-1.0, 1.0))
}

impl Default for EdgeTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl EdgeTracker {
    /// No half-width learned yet.
    #[must_use]
    pub const fn new() -> Self {
        Self { half_width: None, offset: None, last_geometric: None }
    }

    /// The learned half-width, columns.
    #[must_use]
    pub fn learned_half_width(&self) -> Option<f64> {
        self.half_width
    }

    /// Centre column from `edges` of an `n`-column image. `geometric` is the geometric
    /// half-width in columns when the indentation is known; `nominal` the half-width to use
    /// before one is learned; `rate` the learning rate in (0, 1]; `fallback` the centre to use
    /// when both edges are cut (the parabola's vertex). The result is limited to `[0, n-1]`,
    /// the box of (L4).
    pub fn centre(
        &mut self,
        edges: &Edges,
        n: usize,
        geometric: Option<f64>,
        nominal: f64,
        rate: f64,
        fallback: f64,
    ) -> f64 {
        let hi = n.saturating_sub(1) as f64;
        let geometric = geometric.filter(|g| g.is_finite());
        let steady =
            matches!((geometric, self.last_geometric), (Some(g), Some(l)) if (g - l).abs() < STEADY_COLUMNS);
        self.last_geometric = geometric;
        let expected = match geometric {
            Some(g) => g + self.offset.unwrap_or(0.0),
            None => self.half_width.unwrap_or(nominal),
        };
        let c = match (edges.left_cut, edges.right_cut) {
            (false, false) => {
                let hw = 0.5 * (edges.right - edges.left);
                self.half_width = learn(self.half_width, hw, rate);
                if let (Some(g), true) = (geometric, steady) {
                    self.offset = learn(self.offset, hw - g, rate);
                }
                0.5 * (edges.left + edges.right)
            }
            (true, false) => edges.right - expected,
            (false, true) => edges.left + expected,
            (true, true) => fallback,
        };
        if c.is_finite() { c.max(0.0).min(hi) } else { 0.5 * hi }
    }
}
