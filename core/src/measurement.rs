//! Frame side: a B-mode frame becomes a measurement (method.md §2 P1–P2, §3 L1–L5).
//!
//! ```text
//! I_c(j)   = sum_m I[m, j],  A_c = max_j I_c(j)                  (P1)
//! S_c      = A_c > mu_c  (optional hysteresis/debounce)          (P2)
//! Ibar, V, parabola fit (a*, b*) on the valid columns            (L1–L4)
//! theta_C  = direction ((b* - (N-1)/2) / ((N-1)/2)) Psi_p / 2    (L5)
//! ```
//!
//! [`FrameProcessor::process`] runs on any thread: the column profile and contact state
//! ([`crate::frame`], [`crate::contact`]), in contact the parabola fit or the edge estimate
//! ([`crate::fit`], [`crate::edges`]) and the column-to-angle map ([`crate::angle`]) give a
//! small `Copy` [`Measurement`]. [`FrameProcessor::hand_off`] queues it for the loop through
//! the lock-free single-producer single-consumer [`MeasurementQueue`]; the loop drains it in
//! `Controller::step_draining` (run by [`crate::LoopBody::cycle`]).

use serde::{Deserialize, Serialize};

use crate::angle::column_to_angle;
use crate::config::{Localizer, Params};
use crate::contact::ContactDetector;
use crate::edges::{EdgeTracker, Edges, coupled_half_angle, find_edges};
use crate::error::{Error, Result};
use crate::fit::{FitParams, fit_parabola};
use crate::frame::{ColumnProfile, FrameView, Pixel};
use crate::onset::{Coupled, OnsetParams, coupled_region};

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

/// What one B-mode frame says: produced by [`FrameProcessor`], consumed by the loop.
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

/// Lines from the image border within which the `lowest` estimator's coupled region counts as
/// cut by the image (see [`Localizer::Lowest`]): a dark outermost line (the outermost element
/// sees least) and the two lines the onset region may lose beside it (`onset` module).
pub const CUT_MARGIN: usize = 4;

/// Frame side of the method: turns B-mode frames into [`Measurement`]s (P1–P2, L1–L5).
/// Owns the contact-state machine of its stream; runs on any thread.
#[derive(Clone, Copy, Debug)]
pub struct FrameProcessor {
    params: Params,
    detector: ContactDetector,
    edges: EdgeTracker,
    indentation: Option<f64>,
    seq: u32,
}

impl FrameProcessor {
    /// A processor for the given (validated) parameters, starting out of contact.
    #[must_use]
    pub fn new(params: &Params) -> Self {
        Self {
            params: *params,
            detector: ContactDetector::new(),
            edges: EdgeTracker::new(),
            indentation: None,
            seq: 0,
        }
    }

    /// Processes one frame acquired at time `t` (loop clock, s).
    ///
    /// # Errors
    /// [`Error::NonFinitePixel`] for an f32 frame with a NaN or infinite pixel. The contact
    /// state is left unchanged by a rejected frame.
    pub fn process<P: Pixel>(&mut self, frame: &FrameView<'_, P>, t: f64) -> Result<Measurement> {
        let profile = frame.profile()?;
        if !matches!(self.params.image.localizer, Localizer::Onset | Localizer::Lowest) {
            return self.process_profile(&profile, t);
        }
        // The onset localiser reads the frame itself, and gates the contact state: a frame
        // where no line's echoes start at the face (air, a lens ring-down alone) counts as a
        // peak of 0 for P2 (hysteresis and debounce still apply). The profile's fit is the
        // fallback centre while the state machine still holds contact.
        let region = coupled_region(frame, profile.peak(), &OnsetParams::of(&self.params.image)).ok();
        self.measure(&profile, t, region.is_some(), region)
    }

    /// Processes an already computed column profile.
    ///
    /// # Errors
    /// [`Error::NonFinite`] if `t` is not finite.
    pub fn process_profile(&mut self, profile: &ColumnProfile, t: f64) -> Result<Measurement> {
        self.measure(profile, t, true, None)
    }

    /// P2 on the profile's peak (0 when `gate` is false), then localisation in contact.
    fn measure(
        &mut self,
        profile: &ColumnProfile,
        t: f64,
        gate: bool,
        region: Option<Coupled>,
    ) -> Result<Measurement> {
        if !t.is_finite() {
            return Err(Error::NonFinite);
        }
        let peak = profile.peak();
        let contact = self.detector.update(if gate { peak } else { 0.0 }, &self.params.image);
        let loc = if contact { self.localize(profile, region).ok() } else { None };
        let m = Measurement { t, seq: self.seq, peak, contact, loc };
        self.seq = self.seq.wrapping_add(1);
        Ok(m)
    }

    /// `region`: the onset localiser's coupled region of the frame, when it has one.
    fn localize(&mut self, profile: &ColumnProfile, region: Option<Coupled>) -> Result<Localization> {
        let image = &self.params.image;
        let n = profile.len();
        let fit = fit_parabola(
            profile.sums(),
            FitParams { valid_fraction: image.valid_fraction, width_divisor: image.width_divisor },
        )?;
        let half = (n as f64 - 1.0) / 2.0;
        let to_cols = half / (0.5 * self.params.probe.span);
        let geometric = self.indentation.map(|d| coupled_half_angle(d, self.params.probe.radius) * to_cols);
        let nominal = image.edge_half_width * to_cols;
        let b = match (image.localizer, region) {
            // Without a region (from a profile alone, or none found) the onset localisers
            // fall back to the parabola's vertex.
            (Localizer::Parabola, _) | (Localizer::Onset | Localizer::Lowest, None) => fit.b,
            (Localizer::Onset, Some(r)) => r.centre(),
            (Localizer::Lowest, Some(r)) => {
                // The coupled columns' outer boundaries, half a column beyond the last ones. A
                // region ending within `CUT_MARGIN` lines of the image border counts as cut: the
                // outermost elements see least (directivity), and one dark last line must not
                // pass for the region's own edge.
                let last = n.saturating_sub(1);
                let edges = Edges {
                    left: r.first as f64 - 0.5,
                    right: r.last as f64 + 0.5,
                    left_cut: r.first <= CUT_MARGIN,
                    right_cut: r.last + CUT_MARGIN >= last,
                };
                self.edges.centre(&edges, n, geometric, nominal, image.edge_learn_rate, fit.b)
            }
            (Localizer::Edges, _) => {
                let edges = find_edges(profile.sums(), image.edge_fraction)?;
                self.edges.centre(&edges, n, geometric, nominal, image.edge_learn_rate, fit.b)
            }
        };
        Ok(Localization {
            a: fit.a,
            b,
            residual: fit.residual,
            valid: u16::try_from(fit.valid).unwrap_or(u16::MAX),
            theta: column_to_angle(b, n, self.params.probe.span, image.direction),
        })
    }

    /// Tells the frame side the current indentation of the arc into the surface model, m
    /// ([`Diagnostics::indentation`](crate::controller::Diagnostics::indentation) of the latest loop cycle), or `None`. Only the
    /// `Edges` localizer uses it (see the `edges` module).
    pub fn set_indentation(&mut self, delta: Option<f64>) {
        self.indentation = delta.filter(|d| d.is_finite());
    }

    /// The frame side of the hand-off to the loop, the same wherever the loop runs: takes the
    /// loop's latest indentation hint ([`Diagnostics::indentation`](crate::controller::Diagnostics::indentation), for the `Edges`
    /// localizer), processes the frame acquired at `t` (loop clock, s) and, when a queue is
    /// given, queues the measurement for `Controller::step_draining` (the loop body's). Returns the
    /// measurement and whether it was queued (a full queue hands it back: the loop is not
    /// draining).
    ///
    /// # Errors
    /// As [`FrameProcessor::process`]; nothing is queued then.
    pub fn hand_off<P: Pixel>(
        &mut self,
        frame: &FrameView<'_, P>,
        t: f64,
        indentation: Option<f64>,
        queue: Option<&mut MeasurementProducer<'_>>,
    ) -> Result<(Measurement, bool)> {
        self.set_indentation(indentation);
        let m = self.process(frame, t)?;
        let queued = queue.is_some_and(|q| q.enqueue(m).is_ok());
        Ok((m, queued))
    }

    /// Current contact state of the stream.
    #[must_use]
    pub fn in_contact(&self) -> bool {
        self.detector.in_contact()
    }
}

/// Capacity of the measurement hand-off (holds `MEASUREMENT_QUEUE - 1` items).
pub const MEASUREMENT_QUEUE: usize = 8;

/// The lock-free single-producer single-consumer hand-off from the frame thread to the loop.
/// Split it with `heapless::spsc::Queue::split`; a full queue hands the measurement back to
/// the producer (the loop drains it every cycle, so this means the loop is not running).
pub type MeasurementQueue = heapless::spsc::Queue<Measurement, MEASUREMENT_QUEUE>;

/// Loop side of the hand-off.
pub type MeasurementConsumer<'a> = heapless::spsc::Consumer<'a, Measurement>;

/// Frame side of the hand-off.
pub type MeasurementProducer<'a> = heapless::spsc::Producer<'a, Measurement>;
