//! Records: the image measurement handed to the loop and the per-cycle telemetry, both
//! serde + postcard. The byte format is specified in `docs/records.md` with worked bytes.

use serde::{Deserialize, Serialize};

/// Contact-centre estimate of one frame (L1–L5), present in contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Localization {
    /// Parabola amplitude `a*` (normalised intensity).
    pub a: f64,
    /// Vertex column `b*`.
    pub b: f64,
    /// Fit residual.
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
