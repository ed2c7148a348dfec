//! The controller: frame processing (any thread) and the 1 kHz `step`, composed from the
//! stages of the method.

use crate::angle::column_to_angle;
use crate::config::{Localizer, Params};
use crate::contact::ContactDetector;
use crate::error::Error;
use crate::fit::{FitParams, fit_parabola};
use crate::frame::{ColumnProfile, FrameView, Pixel};
use crate::record::{Localization, Measurement};

/// Frame side of the controller: turns B-mode frames into [`Measurement`]s (P1–P2, L1–L5).
/// Owns the contact-state machine of its stream; runs on any thread.
#[derive(Clone, Copy, Debug)]
pub struct FrameProcessor {
    params: Params,
    detector: ContactDetector,
    seq: u32,
}

impl FrameProcessor {
    /// A processor for the given (validated) parameters, starting out of contact.
    #[must_use]
    pub fn new(params: &Params) -> Self {
        Self { params: *params, detector: ContactDetector::new(), seq: 0 }
    }

    /// Processes one frame acquired at time `t` (loop clock, s).
    ///
    /// # Errors
    /// [`Error::NonFinitePixel`] for an f32 frame with a NaN or infinite pixel. The contact
    /// state is left unchanged by a rejected frame.
    pub fn process<P: Pixel>(&mut self, frame: &FrameView<'_, P>, t: f64) -> Result<Measurement, Error> {
        let profile = frame.profile()?;
        self.process_profile(&profile, t)
    }

    /// Processes an already computed column profile.
    ///
    /// # Errors
    /// [`Error::NonFinite`] if `t` is not finite.
    pub fn process_profile(&mut self, profile: &ColumnProfile, t: f64) -> Result<Measurement, Error> {
        if !t.is_finite() {
            return Err(Error::NonFinite);
        }
        let image = &self.params.image;
        let peak = profile.peak();
        let contact = self.detector.update(peak, image);
        let loc = if contact { self.localize(profile).ok() } else { None };
        let m = Measurement { t, seq: self.seq, peak, contact, loc };
        self.seq = self.seq.wrapping_add(1);
        Ok(m)
    }

    fn localize(&self, profile: &ColumnProfile) -> Result<Localization, Error> {
        let image = &self.params.image;
        match image.localizer {
            Localizer::Parabola => {
                let fit = fit_parabola(
                    profile.sums(),
                    FitParams { valid_fraction: image.valid_fraction, width_divisor: image.width_divisor },
                )?;
                let theta = column_to_angle(fit.b, profile.len(), self.params.probe.span, image.direction);
                Ok(Localization {
                    a: fit.a,
                    b: fit.b,
                    residual: fit.residual,
                    valid: u16::try_from(fit.valid).unwrap_or(u16::MAX),
                    theta,
                })
            }
        }
    }

    /// Current contact state of the stream.
    #[must_use]
    pub fn in_contact(&self) -> bool {
        self.detector.in_contact()
    }
}

/// The loop side (being written).
#[derive(Debug)]
pub struct Controller;
/// Robot input (being written).
#[derive(Debug)]
pub struct RobotInput;
/// Reference (being written).
#[derive(Debug)]
pub struct Reference;
/// Step output (being written).
#[derive(Debug)]
pub struct StepOutput;
