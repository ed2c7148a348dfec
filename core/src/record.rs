//! Records: the image measurement handed to the loop and the per-cycle telemetry, both
//! serde + postcard. The byte format is specified in `docs/records.md` with worked bytes.

use serde::{Deserialize, Serialize};

/// Contact-centre estimate of one frame (L1–L5), present in contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Localization {
    /// Parabola amplitude `a*` (normalised intensity; the parabola is always fitted).
    pub a: f64,
    /// Contact-centre column: the parabola vertex `b*` (`Localizer::Parabola`) or the edge
    /// estimate (`Localizer::Edges`).
    pub b: f64,
    /// Parabola fit residual.
    pub residual: f64,
    /// Valid columns `|V|`.
    pub valid: u16,
    /// Contact angle `theta_C`, rad (L5).
    pub theta: f64,
}

/// What one B-mode frame says: produced by [`crate::FrameProcessor`], consumed by the loop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Acquisition time of the frame on the loop's clock, s.
    pub t: f64,
    /// Frame sequence number (wraps).
    pub seq: u32,
    /// Column-profile peak `A_c` (P2), pixel-sum units.
    pub peak: f64,
    /// Contact state `S_c` after hysteresis/debounce.
    pub contact: bool,
    /// Contact-centre estimate when in contact.
    pub loc: Option<Localization>,
}

/// One cycle of the loop, flattened to plain arrays (frames and units as in
/// [`crate::controller::Diagnostics`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Robot time, s.
    pub t: f64,
    /// `theta_C`, rad.
    pub theta: f64,
    /// `thetadot_C`, rad/s.
    pub theta_dot: f64,
    /// Image weight of the estimator target, 0..=1.
    pub weight: f64,
    /// Image contact state (false while stale).
    pub contact: bool,
    /// Image stream stale.
    pub stale: bool,
    /// Contact point `p_C`, O, m.
    pub o_p_c: [f64; 3],
    /// Position error `x_p`, O, m.
    pub x_p: [f64; 3],
    /// Orientation error `x_R`, O, rad.
    pub x_r: [f64; 3],
    /// Tared, filtered wrench at E, O, N and N m.
    pub o_f_tared: [f64; 6],
    /// Torque command, N m.
    pub tau: [f64; 7],
    /// Latched fault.
    pub fault: Option<crate::safety::Fault>,
}

impl From<&crate::controller::StepOutput> for Telemetry {
    fn from(o: &crate::controller::StepOutput) -> Self {
        let d = &o.diag;
        Self {
            t: d.t,
            theta: d.theta,
            theta_dot: d.theta_dot,
            weight: d.estimate.weight,
            contact: d.estimate.contact,
            stale: d.estimate.stale,
            o_p_c: d.o_p_c.into(),
            x_p: d.x_p.into(),
            x_r: d.x_r.into(),
            o_f_tared: d.o_f_tared.into(),
            tau: o.tau.into(),
            fault: d.fault,
        }
    }
}

/// Largest postcard encoding of a [`Measurement`], bytes.
pub const MEASUREMENT_MAX_BYTES: usize = 64;
/// Largest postcard encoding of a [`Telemetry`], bytes.
pub const TELEMETRY_MAX_BYTES: usize = 256;

/// Encodes a measurement into `buf` with postcard; returns the used prefix.
///
/// # Errors
/// postcard's error if `buf` is too small.
pub fn encode_measurement<'b>(m: &Measurement, buf: &'b mut [u8]) -> Result<&'b mut [u8], postcard::Error> {
    postcard::to_slice(m, buf)
}

/// Encodes a telemetry record into `buf` with postcard; returns the used prefix.
///
/// # Errors
/// postcard's error if `buf` is too small.
pub fn encode_telemetry<'b>(t: &Telemetry, buf: &'b mut [u8]) -> Result<&'b mut [u8], postcard::Error> {
    postcard::to_slice(t, buf)
}
