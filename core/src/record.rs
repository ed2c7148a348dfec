//! Records: the image measurement handed to the loop and the per-cycle telemetry, both
//! serde + postcard, and the input record a replay re-runs (a fixed little-endian layout). The
//! byte formats are specified in `docs/records.md` with worked bytes.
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

/// Bytes of an [`InputRecord`]: cycle (u64), the 82 f64 of
/// [`crate::controller::RobotInput::to_array`], the success rate (f64), 7 torques (f64), flags
/// (bit 0 stop, bit 1 finish) and drained (u8), all little-endian (`docs/records.md`, "Input
/// records").
pub const INPUT_RECORD_BYTES: usize = 8 + 8 * crate::controller::ROBOT_INPUT_LEN + 8 + 8 * 7 + 2;

/// Name of the [`InputRecord`] layout (the MCAP message encoding of `/contactus/input`).
pub const INPUT_ENCODING: &str = "contactus.input.le.v1";

/// One cycle as the loop body saw it and answered: what a replay re-runs, bit for bit. Fixed
/// size and `Copy`; [`InputRecord::to_bytes`] is its persisted form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputRecord {
    /// Cycle index (1 for the first cycle of the motion).
    pub cycle: u64,
    /// The state as the loop body read it.
    pub input: crate::controller::RobotInput,
    /// `control_command_success_rate` of the state.
    pub success_rate: f64,
    /// The stop request passed to the loop body.
    pub stop: bool,
    /// Measurements the loop took from its queue this cycle.
    pub drained: u8,
    /// The command: `Finish`.
    pub finish: bool,
    /// The command's torques (the last sent for `Finish`), N m.
    pub tau: [f64; 7],
}

impl InputRecord {
    /// The little-endian layout of [`INPUT_RECORD_BYTES`].
    #[must_use]
    pub fn to_bytes(&self) -> [u8; INPUT_RECORD_BYTES] {
        let mut out = [0u8; INPUT_RECORD_BYTES];
        let words = core::iter::once(self.cycle)
            .chain(self.input.to_array().into_iter().map(f64::to_bits))
            .chain(core::iter::once(self.success_rate.to_bits()))
            .chain(self.tau.iter().map(|v| v.to_bits()));
        for (chunk, w) in out.chunks_exact_mut(8).zip(words) {
            chunk.copy_from_slice(&w.to_le_bytes());
        }
        let [.., flags, drained] = &mut out;
        *flags = u8::from(self.stop) | (u8::from(self.finish) << 1);
        *drained = self.drained;
        out
    }

    /// Parses [`InputRecord::to_bytes`] (`None` for another length).
    #[must_use]
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != INPUT_RECORD_BYTES {
            return None;
        }
        let mut words = b.chunks_exact(8).map(|c| c.try_into().map(u64::from_le_bytes).unwrap_or(0));
        let cycle = words.next()?;
        let mut input = [0.0; crate::controller::ROBOT_INPUT_LEN];
        for v in &mut input {
            *v = f64::from_bits(words.next()?);
        }
        let success_rate = f64::from_bits(words.next()?);
        let mut tau = [0.0; 7];
        for v in &mut tau {
            *v = f64::from_bits(words.next()?);
        }
        let [.., flags, drained] = b else { return None };
        Some(Self {
            cycle,
            input: crate::controller::RobotInput::from_array(&input),
            success_rate,
            stop: flags & 1 != 0,
            drained: *drained,
            finish: flags & 2 != 0,
            tau,
        })
    }
}
