//! Wrench stage: tare, low-pass filter, force watchdogs, feed-forward bound (method.md §5
//! feed-forward and its bound; §6 tare).
//!
//! ```text
//! offset  = tare(f_raw, S_c, t)                  (§6; held while the stream is stale,
//!                                                 the configured initial offset in the baseline)
//! f_tared = f_raw - offset
//! f_filt += alpha (f_tared - f_filt),  alpha = dt / (dt + 1 / (2 pi wrench_cutoff_hz))
//!           (after a fault reset: f_filt = f_tared, once)
//! |force of f_filt| > force_max      -> Fault::ForceLimit
//! |force of f_raw|  > raw_force_max  -> Fault::RawForceLimit
//! |moment of f_raw| > moment_max     -> Fault::MomentLimit
//! f_ff    = s * f_filt with force and moment scaled down to feedforward_{force,moment}_max
//!           (zero without feed-forward): the F_ext fed forward in (C6)–(C7)
//! turned  = angle(R_tare^T R_E)                  (R_tare: E's orientation when the offset
//!                                                 was taken, or at the first cycle)
//! valid   = false once turned > tare.max_turn; true again once turned < 0.9 tare.max_turn
//!           or a new offset is taken (hysteresis: no chatter at the threshold)
//! s      -> 1 while valid, 0 while not, at 1 / FEEDFORWARD_FADE per second (no force step)
//! ```
//! All wrenches are `[f; m]` in O, N and N m, referred to the E origin, in the FCI
//! `O_F_ext_hat_K` convention (K = E).

use crate::config::{Mode, Params};
use crate::estimator::ThetaEstimate;
use crate::safety::Fault;
use crate::tare::{Tare, TarePhase};
use crate::types::{Mat3, Vec3, Vec6};

/// Time over which the feed-forward fades out when the tare becomes invalid (and back in), s.
pub const FEEDFORWARD_FADE: f64 = 0.2;

/// Fraction of `tare.max_turn` below which an invalid tare is valid again.
pub const TARE_TURN_HYSTERESIS: f64 = 0.9;

/// What the wrench stage hands the law this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchOut {
    /// Tare offset subtracted this cycle, `[f; m]` in O, N and N m.
    pub offset: Vec6,
    /// Tared, filtered wrench at E, `[f; m]` in O, N and N m.
    pub o_f_tared: Vec6,
    /// Bounded wrench to feed forward (C6–C7), `[f; m]` in O, N and N m; zero without
    /// feed-forward and while the tare is invalid.
    pub o_f_ff: Vec6,
    /// Rotation of E since the offset was taken, rad.
    pub turned: f64,
    /// The offset is trusted (see the module docs for the hysteresis).
    pub valid: bool,
}

/// The wrench stage of the loop: the contact-conditioned tare and the first-order filter
/// state, with the watchdogs and the feed-forward bound applied every cycle.
#[derive(Clone, Debug)]
pub struct WrenchStage {
    tare: Tare,
    filtered: Vec6,
    /// Set by a fault reset: the next cycle starts the filter at the current tared sample.
    reseed: bool,
    /// E's orientation when the current offset was taken (the first cycle's for the initial
    /// offset), and the tare count it belongs to.
    posture: Option<(Mat3, u32)>,
    turned: f64,
    valid: bool,
    /// Feed-forward scale `s` in 0..=1.
    ff_scale: f64,
}

impl WrenchStage {
    /// A stage with the configured initial tare offset and a zero filter state.
    #[must_use]
    pub fn new(params: &Params) -> Self {
        Self {
            tare: Tare::new(&params.tare),
            filtered: Vec6::zeros(),
            reseed: false,
            posture: None,
            turned: 0.0,
            valid: true,
            ff_scale: 1.0,
        }
    }

    /// One cycle: `o_f_ext` is the raw wrench (`O_F_ext_hat_K`, O, N and N m), `o_r_e` E's
    /// orientation, `image` the estimator's image state (`contact`, `stale`), `t` the robot
    /// time and `dt` the cycle's time step, s.
    ///
    /// # Errors
    /// The watchdog's [`Fault`] ([`Fault::ForceLimit`] on the filtered tared force,
    /// [`Fault::RawForceLimit`] on the raw force, [`Fault::MomentLimit`] on the raw moment);
    /// the filter state is updated before either
    /// check, so it holds this cycle's sample.
    pub fn step(
        &mut self,
        p: &Params,
        o_f_ext: &Vec6,
        o_r_e: &Mat3,
        image: &ThetaEstimate,
        t: f64,
        dt: f64,
    ) -> Result<WrenchOut, Fault> {
        let (contact, stale) = (image.contact, image.stale);
        let offset = match p.law.mode {
            Mode::Proposed if !stale => self.tare.update(&p.tare, o_f_ext, contact, t),
            Mode::Proposed => self.tare.offset(),
            Mode::Baseline => Vec6::from(p.tare.initial),
        };
        let tares = self.tare.tare_count();
        let (r0, _) = match self.posture {
            Some((r, n)) if n == tares => (r, n),
            _ => {
                let fresh = (*o_r_e, tares);
                self.posture = Some(fresh);
                self.valid = true;
                fresh
            }
        };
        self.turned = crate::geometry::so3_log(&(r0.transpose() * o_r_e)).norm();
        self.valid = if self.valid {
            self.turned <= p.tare.max_turn
        } else {
            self.turned < TARE_TURN_HYSTERESIS * p.tare.max_turn
        };
        let step = if dt.is_finite() && dt > 0.0 { dt / FEEDFORWARD_FADE } else { 0.0 };
        self.ff_scale =
            if self.valid { (self.ff_scale + step).min(1.0) } else { (self.ff_scale - step).max(0.0) };
        let valid = self.valid;
        let tared = o_f_ext - offset;
        let alpha = {
            let tc = 1.0 / (2.0 * core::f64::consts::PI * p.law.wrench_cutoff_hz);
            dt / (dt + tc)
        };
        if self.reseed {
            self.filtered = tared;
            self.reseed = false;
        } else {
            self.filtered += (tared - self.filtered) * alpha;
        }
        if self.filtered.fixed_rows::<3>(0).norm() > p.safety.force_max {
            return Err(Fault::ForceLimit);
        }
        if o_f_ext.fixed_rows::<3>(0).norm() > p.safety.raw_force_max {
            return Err(Fault::RawForceLimit);
        }
        if o_f_ext.fixed_rows::<3>(3).norm() > p.safety.moment_max {
            return Err(Fault::MomentLimit);
        }
        let o_f_ff = if p.law.wrench_feedforward && self.ff_scale > 0.0 {
            let ff = bound_wrench(&self.filtered, p.law.feedforward_force_max, p.law.feedforward_moment_max);
            // Exactly the bounded wrench while valid (the paper's result is unchanged).
            if self.ff_scale >= 1.0 { ff } else { ff * self.ff_scale }
        } else {
            Vec6::zeros()
        };
        Ok(WrenchOut { offset, o_f_tared: self.filtered, o_f_ff, turned: self.turned, valid })
    }

    /// Restart the filter at the next cycle's tared sample (after a fault, during which the
    /// filter was frozen), so the watchdog and the feed-forward do not act on the wrench from
    /// before the fault.
    pub fn reseed(&mut self) {
        self.reseed = true;
    }

    /// Tared, filtered wrench of the last cycle that ran the stage, `[f; m]` in O, N and N m.
    #[must_use]
    pub fn filtered(&self) -> Vec6 {
        self.filtered
    }

    /// Current tare offset, `[f; m]` in O, N and N m.
    #[must_use]
    pub fn tare_offset(&self) -> Vec6 {
        self.tare.offset()
    }

    /// Current tare phase.
    #[must_use]
    pub fn tare_phase(&self) -> TarePhase {
        self.tare.phase()
    }

    /// Rotation of E since the offset was taken, as of the last cycle that ran the stage, rad.
    #[must_use]
    pub fn tare_turned(&self) -> f64 {
        self.turned
    }

    /// The tare offset is trusted, as of the last cycle that ran the stage.
    #[must_use]
    pub fn tare_valid(&self) -> bool {
        self.valid
    }
}

/// Scales the force and moment parts of a wrench down to the given magnitudes.
fn bound_wrench(w: &Vec6, f_max: f64, m_max: f64) -> Vec6 {
    let f = w.fixed_rows::<3>(0).into_owned();
    let m = w.fixed_rows::<3>(3).into_owned();
    let scale = |v: Vec3, max: f64| {
        let n = v.norm();
        if n > max && n > 0.0 { v * (max / n) } else { v }
    };
    let (f, m) = (scale(f, f_max), scale(m, m_max));
    Vec6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}
