//! Estimator between the ~9 Hz frames and the 1 kHz loop (method.md §7).
//!
//! Design (the paper leaves it open):
//! - **Target.** Each in-contact measurement sets the image target `theta_img` (held between
//!   frames). Out of contact the target is the geometric potential point `theta_P` (S1–S2);
//!   without one (no surface, degenerate geometry) the estimate is held where it is.
//! - **Blend, not a jump.** A weight `w` in [0, 1] moves towards 1 while the stream is fresh
//!   and says "contact", towards 0 otherwise, at `1 / blend` per second; the target is
//!   `w theta_img + (1 - w) theta_P`. `blend = 0` switches at once (the tracker still smooths).
//! - **Tracker.** A critically damped second-order filter follows the target:
//!   `thetaddot = omega^2 (target - theta) - 2 omega thetadot`, with `|thetaddot| <= max_accel`
//!   and `|thetadot| <= max_rate`, integrated semi-implicitly at the loop period; theta stays in
//!   `+-Psi_p/2`. With the default `omega = 25 rad/s` the step response settles (2 %) in about
//!   0.23 s, two frame periods, and a 9 Hz staircase becomes a smooth ramp. `thetadot_C`
//!   handed to the law (G3) is the tracker's rate, never a finite difference of frames.
//! - **Timestamps.** Measurements carry their acquisition time; measurements not newer than
//!   the latest (out of order, or a duplicate of it) are dropped and counted. Between frames the target is held (zero-order
//!   hold); no extrapolation.
//! - **Stale stream.** With no measurement for `stale_after` seconds (or none yet) the stream is
//!   stale: the image is ignored (`w -> 0`, so the geometric estimate takes over smoothly), the
//!   reported contact state is false and the tare freezes (see `controller`).
//! - **Clock mismatch.** A measurement stamped more than `stale_after` in the loop's future
//!   (a frame clock ahead of the robot's, or robot time jumping back) would otherwise keep the
//!   stream "fresh" and make every later measurement look out of order; when the loop sees
//!   one, it forgets it (the stream is stale until the next measurement, which is accepted).

use crate::config::EstimatorParams;
use crate::measurement::Measurement;
use crate::types::clampf;

/// What the estimator hands the loop each cycle.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ThetaEstimate {
    /// `theta_C`, rad.
    pub theta: f64,
    /// `thetadot_C`, rad/s.
    pub theta_dot: f64,
    /// Weight of the image estimate in the target, 0..=1.
    pub weight: f64,
    /// The image's contact state (false while stale).
    pub contact: bool,
    /// No fresh measurement within `stale_after`.
    pub stale: bool,
}

/// The probe's accumulated roll about its own x axis (the arc's axis) `phi`, rad, and its rate
/// `phidot`, rad/s, for [`Estimator::update_rolled`]. Rolling E by `a` about x_E on a flat
/// surface moves the lowest arc point by `-a` in theta (G1: the arc direction is
/// `R_x(theta) e3`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Roll {
    /// Accumulated roll, rad (any origin: only differences matter).
    pub phi: f64,
    /// Roll rate, rad/s.
    pub phi_dot: f64,
}

impl Roll {
    /// No roll compensation.
    pub const NONE: Roll = Roll { phi: 0.0, phi_dot: 0.0 };
}

/// Tracker state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimator {
    theta: f64,
    theta_dot: f64,
    weight: f64,
    theta_img: f64,
    has_img: bool,
    contact: bool,
    last_t: f64,
    dropped: u32,
}

impl Default for Estimator {
    fn default() -> Self {
        Self::new()
    }
}

impl Estimator {
    /// At rest at `theta = 0`, no measurement yet (stale).
    #[must_use]
    pub const fn new() -> Self {
        Self {
            theta: 0.0,
            theta_dot: 0.0,
            weight: 0.0,
            theta_img: 0.0,
            has_img: false,
            contact: false,
            last_t: f64::NEG_INFINITY,
            dropped: 0,
        }
    }

    /// Measurements dropped as out of order, duplicate or non-finite.
    #[must_use]
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Acquisition time of the latest accepted measurement (`-inf` before the first).
    #[must_use]
    pub fn last_measurement_time(&self) -> f64 {
        self.last_t
    }

    /// Accepts one measurement.
    pub fn on_measurement(&mut self, m: &Measurement) {
        self.on_measurement_rolled(m, 0.0);
    }

    /// Accepts one measurement whose frame was acquired at the accumulated roll `phi_acq`
    /// (`estimator.roll_compensation`; see [`Roll`]).
    pub fn on_measurement_rolled(&mut self, m: &Measurement, phi_acq: f64) {
        let theta_ok = m.loc.is_none_or(|l| l.theta.is_finite());
        if !m.t.is_finite() || m.t <= self.last_t || !theta_ok {
            self.dropped = self.dropped.wrapping_add(1);
            return;
        }
        self.last_t = m.t;
        self.contact = m.contact;
        if let (true, Some(loc)) = (m.contact, m.loc) {
            self.theta_img = loc.theta + phi_acq;
            self.has_img = true;
        }
        if !m.contact {
            self.has_img = false;
        }
    }

    /// True when [`Estimator::update`] at time `t` will use the geometric estimate (the image
    /// weight will be below 1), so the caller can skip computing it otherwise.
    #[must_use]
    pub fn uses_geometry(&self, params: &EstimatorParams, t: f64, dt: f64) -> bool {
        let step = if params.blend > 0.0 { dt / params.blend } else { 1.0 };
        !(self.image_on(params, t) && self.weight + step >= 1.0)
    }

    fn image_on(&self, params: &EstimatorParams, t: f64) -> bool {
        let age = t - self.last_t;
        let stale = age.is_nan() || age > params.stale_after;
        !stale && self.contact && self.has_img
    }

    /// Advances by `dt` seconds at loop time `t`. `theta_geo` is the geometric potential
    /// point (S1–S2) when available; `half_span` bounds theta.
    pub fn update(
        &mut self,
        params: &EstimatorParams,
        t: f64,
        dt: f64,
        theta_geo: Option<f64>,
        half_span: f64,
    ) -> ThetaEstimate {
        self.update_rolled(params, t, dt, theta_geo, half_span, Roll::NONE)
    }

    /// [`Estimator::update`] with the probe's accumulated roll (`estimator.roll_compensation`):
    /// the tracker then runs on `psi = theta + phi`, which pure rolling on a locally flat
    /// surface leaves unchanged, and hands out `theta = psi - phi`, `thetadot = psidot - phidot`.
    /// With [`Roll::NONE`] this is [`Estimator::update`] bit for bit.
    pub fn update_rolled(
        &mut self,
        params: &EstimatorParams,
        t: f64,
        dt: f64,
        theta_geo: Option<f64>,
        half_span: f64,
        roll: Roll,
    ) -> ThetaEstimate {
        if self.last_t - t > params.stale_after {
            self.last_t = f64::NEG_INFINITY;
            self.contact = false;
            self.has_img = false;
        }
        let age = t - self.last_t;
        let stale = age.is_nan() || age > params.stale_after;
        let image_on = self.image_on(params, t);
        let step = if params.blend > 0.0 { dt / params.blend } else { 1.0 };
        self.weight = if image_on { (self.weight + step).min(1.0) } else { (self.weight - step).max(0.0) };
        let geo = theta_geo.filter(|g| g.is_finite()).map_or(self.theta, |g| g + roll.phi);
        let target = if self.weight >= 1.0 {
            self.theta_img
        } else if self.weight <= 0.0 {
            geo
        } else {
            self.weight * self.theta_img + (1.0 - self.weight) * geo
        };
        // The tracker state (theta, theta_dot) is psi here; phi = 0 makes it theta itself.
        let target = clampf(target - roll.phi, -half_span, half_span) + roll.phi;
        let w = params.omega;
        let accel = clampf(
            w * w * (target - self.theta) - 2.0 * w * self.theta_dot,
            -params.max_accel,
            params.max_accel,
        );
        let max = params.max_rate;
        self.theta_dot = clampf(self.theta_dot + accel * dt, roll.phi_dot - max, roll.phi_dot + max);
        self.theta += self.theta_dot * dt;
        let theta = self.theta - roll.phi;
        if theta > half_span || theta < -half_span {
            self.theta = clampf(theta, -half_span, half_span) + roll.phi;
            self.theta_dot = roll.phi_dot;
        }
        if !(self.theta.is_finite() && self.theta_dot.is_finite()) {
            self.theta = roll.phi;
            self.theta_dot = roll.phi_dot;
        }
        ThetaEstimate {
            theta: self.theta - roll.phi,
            theta_dot: self.theta_dot - roll.phi_dot,
            weight: self.weight,
            contact: !stale && self.contact,
            stale,
        }
    }
}
