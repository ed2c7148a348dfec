//! Safety layer: every torque the core hands out passes through here.
//!
//! - Inputs are checked for NaN/infinity before any of them is used ([`Fault::NonFiniteInput`]).
//! - The computed command is checked too ([`Fault::NonFiniteCommand`]).
//! - The force watchdog trips when the tared force magnitude exceeds `force_max`
//!   ([`Fault::ForceLimit`]), or the raw force magnitude exceeds `raw_force_max`
//!   ([`Fault::RawForceLimit`]: a tare taken under load must not blind the watchdog), or the
//!   raw moment magnitude exceeds `moment_max` ([`Fault::MomentLimit`]).
//! - Each joint torque is clamped to `+-tau_max[i]` and may change by at most `dtau_max` per
//!   cycle relative to the previous output (1 N m per 1 ms = the FR3's 1000 N m/s).
//!
//! Output in a fault (latched until [`Safety::reset`]): the previous output ramped towards zero
//! at the rate limit, i.e. at most `dtau_max` per cycle, reaching zero torque (the FR3 keeps
//! compensating gravity itself). It is always finite and within the limits, and never a step.

use crate::config::SafetyParams;
use crate::types::{Vec7, clampf};

/// Why the safety layer stopped the law. Payload-free, `Copy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[non_exhaustive]
pub enum Fault {
    /// A robot input (pose, Jacobian, joints, wrench, Coriolis, time) was NaN or infinite.
    NonFiniteInput,
    /// A reference input (desired pose or twist) was NaN or infinite.
    NonFiniteReference,
    /// The law produced a NaN or infinite torque.
    NonFiniteCommand,
    /// The tared contact force exceeded the watchdog bound.
    ForceLimit,
    /// The raw (untared) force exceeded its watchdog bound (e.g. after a tare taken under
    /// load).
    RawForceLimit,
    /// The raw moment magnitude at E exceeded `safety.moment_max` (a collision of the probe's
    /// side, or a corrupt reading: the force watchdogs do not look at moments).
    MomentLimit,
    /// The zero Jacobian of E is (nearly) all zeros: the impedance would go limp without an
    /// error (a libfranka release did this). Checked every cycle on its Frobenius norm, below
    /// `JACOBIAN_NORM_MIN`.
    DegenerateJacobian,
}

/// Smallest Frobenius norm of the zero Jacobian of E accepted every cycle, m/rad (the FR3's is
/// about 1.5 anywhere in its workspace; the full rank check runs before motion,
/// `crate::preflight`).
pub const JACOBIAN_NORM_MIN: f64 = 1e-3;

impl Fault {
    /// Stable snake-case name (logs, telemetry).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Fault::NonFiniteInput => "non_finite_input",
            Fault::NonFiniteReference => "non_finite_reference",
            Fault::NonFiniteCommand => "non_finite_command",
            Fault::ForceLimit => "force_limit",
            Fault::RawForceLimit => "raw_force_limit",
            Fault::MomentLimit => "moment_limit",
            Fault::DegenerateJacobian => "degenerate_jacobian",
        }
    }
}

/// Torque limiter and fault latch.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Safety {
    last: Vec7,
    fault: Option<Fault>,
}

impl Safety {
    /// No fault, previous output zero.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The latched fault, if any.
    #[must_use]
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// The previous output.
    #[must_use]
    pub fn last(&self) -> Vec7 {
        self.last
    }

    /// Latches a fault (the first one is kept).
    pub fn trip(&mut self, fault: Fault) {
        if self.fault.is_none() {
            self.fault = Some(fault);
        }
    }

    /// Clears the latch; the next output still starts from the previous one.
    pub fn reset(&mut self) {
        self.fault = None;
    }

    /// Limits a desired command (or, in a fault, ramps to zero) and records the output.
    pub fn limit(&mut self, params: &SafetyParams, desired: &Vec7) -> Vec7 {
        if self.fault.is_none() && !desired.iter().all(|v| v.is_finite()) {
            self.trip(Fault::NonFiniteCommand);
        }
        let target = if self.fault.is_some() { Vec7::zeros() } else { *desired };
        let dmax = if params.dtau_max.is_finite() { params.dtau_max.max(0.0) } else { 0.0 };
        let mut out = Vec7::zeros();
        for i in 0..7 {
            let lim = params.tau_max.get(i).copied().filter(|v| v.is_finite()).unwrap_or(0.0).max(0.0);
            let prev = self.last.get(i).copied().unwrap_or(0.0);
            let want = clampf(target.get(i).copied().unwrap_or(0.0), -lim, lim);
            let v = clampf(clampf(want, prev - dmax, prev + dmax), -lim, lim);
            if let Some(o) = out.get_mut(i) {
                *o = if v.is_finite() { v } else { 0.0 };
            }
        }
        self.last = out;
        out
    }
}
