//! Records: the image measurement handed to the loop and the per-cycle telemetry, both
//! serde + postcard. The byte format is specified in `docs/records.md` with worked bytes.
//!
//! Data only: [`Measurement`] and [`Localization`] are defined with the frame side
//! ([`crate::measurement`]) and re-exported here; [`Telemetry`] is filled from a
//! `StepOutput` by the controller (`impl From<&StepOutput> for Telemetry`).

use serde::{Deserialize, Serialize};

pub use crate::measurement::{Localization, Measurement};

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
