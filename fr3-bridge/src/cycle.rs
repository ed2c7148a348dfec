//! The body of a torque callback that keeps the [`crate::TorqueArm`] contract: drain the
//! measurement hand-off, step the core, and end the motion cleanly.
//!
//! ```text
//! every cycle   out = controller.step_draining(measurements, input, reference)
//! stop asked    (Ctrl-C, end of duration): ramp the last command to zero at dtau_max per
//!               cycle (StopRamp), then Command::Finish
//! core fault    the core's safety layer ramps to zero itself; Command::Finish once it is zero,
//!               and the fault is kept for the caller to report
//! otherwise     Command::Torques(out.tau)
//! ```
//!
//! No allocation, lock or I/O: everything here is fixed-size (tests/no_alloc.rs counts).

use contactus_core::controller::{MeasurementConsumer, Reference, StepOutput};
use contactus_core::safety::Fault;
use contactus_core::{Controller, Params};

use crate::{ArmState, Command, StopRamp};

/// What one cycle did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleOut {
    /// The command for the arm.
    pub command: Command,
    /// The torques sent this cycle (zero when finishing), N m.
    pub tau: [f64; 7],
    /// The core's output of this cycle (its `tau` is the law's, before a stop ramp).
    pub output: StepOutput,
    /// Cycle index since the start, from 1.
    pub cycle: u64,
    /// Robot time since the first cycle, s.
    pub elapsed: f64,
}

/// Per-motion state of the callback.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopDriver {
    duration: Option<f64>,
    dtau_max: f64,
    t_start: f64,
    cycle: u64,
    last_tau: [f64; 7],
    ramp: Option<StopRamp>,
    fault: Option<Fault>,
}

impl LoopDriver {
    /// A driver for a motion of `duration` s of robot time (`None`: until stopped), ramping
    /// at the core's `safety.dtau_max`.
    #[must_use]
    pub fn new(params: &Params, duration: Option<f64>) -> Self {
        Self {
            duration,
            dtau_max: params.safety.dtau_max,
            t_start: f64::NAN,
            cycle: 0,
            last_tau: [0.0; 7],
            ramp: None,
            fault: None,
        }
    }

    /// One cycle; `stop` asks for the end of the motion (it is latched).
    pub fn cycle<const S: usize>(
        &mut self,
        a: &ArmState,
        ctrl: &mut Controller<S>,
        reference: &Reference,
        measurements: &mut MeasurementConsumer<'_>,
        stop: bool,
    ) -> CycleOut {
        let t = a.input.t;
        if self.t_start.is_nan() && t.is_finite() {
            self.t_start = t;
        }
        let output = ctrl.step_draining(measurements, &a.input, reference);
        let mut tau: [f64; 7] = output.tau.into();
        let elapsed = if self.t_start.is_nan() { 0.0 } else { t - self.t_start };
        let stop = stop || self.duration.is_some_and(|d| elapsed >= d);
        let mut finish = false;
        if let Some(f) = output.diag.fault {
            self.fault.get_or_insert(f);
            finish = tau.iter().all(|x| *x == 0.0);
        } else if stop || self.ramp.is_some() {
            let (last, step) = (self.last_tau, self.dtau_max);
            let ramp = self.ramp.get_or_insert_with(|| StopRamp::new(last, step));
            tau = ramp.next_torques();
            finish = ramp.done();
        }
        self.last_tau = tau;
        self.cycle += 1;
        let command = if finish { Command::Finish } else { Command::Torques(tau) };
        CycleOut { command, tau, output, cycle: self.cycle, elapsed }
    }

    /// The first core fault of the motion, if any.
    #[must_use]
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// Cycles run.
    #[must_use]
    pub fn cycles(&self) -> u64 {
        self.cycle
    }
}
