//! Constrained parabola fit, solved exactly (method.md §3, L1–L4). [stub: being written]

use crate::error::Error;

/// Fit configuration (L2, L3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitParams {
    /// A column enters the fit when `I_c(j) / A_c > valid_fraction` (paper 0.2).
    pub valid_fraction: f64,
    /// `W = N / width_divisor` (paper 1.25).
    pub width_divisor: f64,
}

/// Result of (L4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParabolaFit {
    /// Amplitude `a* >= 0` (normalised intensity units).
    pub a: f64,
    /// Vertex column `b*` in `[0, N-1]`.
    pub b: f64,
    /// Residual sum of squares at the optimum.
    pub residual: f64,
    /// Number of valid columns `|V|`.
    pub valid: usize,
}

/// Fits (L4) to the column sums `profile` (un-normalised, `I_c(j)`).
///
/// # Errors
/// [`Error::NoSignal`] if the peak is not positive and finite; [`Error::EmptyFrame`] if
/// `profile` is empty.
pub fn fit_parabola(profile: &[f64], params: FitParams) -> Result<ParabolaFit, Error> {
    let _ = (profile, params);
    Err(Error::NoSignal)
}
