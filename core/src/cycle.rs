//! The per-cycle body of the 1 kHz loop: the one function that turns a robot state into a
//! torque command, wherever the loop runs (the FR3's FCI callback, the simulator, an
//! interface board).
//!
//! ```text
//! every cycle   elapsed  = t - t_first                      (robot time)
//!               (r, ph)  = plan.at(elapsed)                 (hold, or a protocol in S)
//!               out      = controller.step_draining(queue, input, r)
//!                                                          (measurements, then P/L/S/G/C/T)
//! stop asked    (Ctrl-C, end of the plan or of the duration): ramp the last command to
//!               zero at safety.dtau_max per cycle (StopRamp), then Command::Finish
//! core fault    the safety layer ramps to zero itself; Command::Finish once it is zero, and
//!               the fault is kept for the caller to report (during a stop ramp the stop ramp
//!               goes on: it started from the torque sent)
//! otherwise     Command::Torques(out.tau)
//! telemetry     every `decimation` cycles (and on the last) a fixed-size CycleRecord
//! ```
//!
//! The caller owns the world: it converts its robot's state into an [`ArmState`], hands the
//! measurement queue's consumer in, sends the [`Command`] and forwards the record. Nothing here
//! allocates, locks or does I/O.

use crate::controller::{Reference, RobotInput, StepOutput};
use crate::measurement::MeasurementConsumer;
use crate::plan::{Phase, Plan};
use crate::record::Telemetry;
use crate::safety::Fault;
use crate::{Controller, Params};

/// What the arm hands the loop body every cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// The core's robot input (time, joints, E pose, zero Jacobian of E, wrench, Coriolis).
    pub input: RobotInput,
    /// Fraction of the last 100 commands that reached the robot in time (FCI
    /// `control_command_success_rate`, 0..=1; a simulator without a network reports 1).
    pub success_rate: f64,
}

/// What the loop body asks the arm to do this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// Send these joint torques (N m, without gravity: the FR3 adds gravity itself).
    Torques([f64; 7]),
    /// End the motion: the arm sends zero torques flagged as the last command. The loop
    /// body has ramped the torques to zero before ([`StopRamp`]).
    Finish,
}

/// Brings a torque command to zero at a bounded rate: the contract the loop keeps when it is
/// told to stop (Ctrl-C, end of task) before it returns [`Command::Finish`].
///
/// ```
/// use contactus_core::cycle::StopRamp;
/// let mut r = StopRamp::new([2.5, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0);
/// assert_eq!(r.next_torques()[0], 1.5);
/// assert_eq!(r.next_torques()[0], 0.5);
/// assert_eq!(r.next_torques(), [0.0; 7]);
/// assert!(r.done());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopRamp {
    tau: [f64; 7],
    step: f64,
}

impl StopRamp {
    /// Starts from `tau`, reducing every joint by at most `step` N m per cycle (a
    /// non-positive or non-finite step is raised to 0.1 N m; non-finite torques start at 0).
    #[must_use]
    pub fn new(tau: [f64; 7], step: f64) -> Self {
        let step = if step.is_finite() && step > 0.0 { step } else { 0.1 };
        Self { tau: tau.map(|t| if t.is_finite() { t } else { 0.0 }), step }
    }

    /// The next command of the ramp.
    pub fn next_torques(&mut self) -> [f64; 7] {
        for t in &mut self.tau {
            *t = if t.abs() <= self.step { 0.0 } else { *t - self.step * t.signum() };
        }
        self.tau
    }

    /// All torques are zero.
    #[must_use]
    pub fn done(&self) -> bool {
        self.tau.iter().all(|t| *t == 0.0)
    }
}

/// One logged cycle: the core's telemetry (with the torques actually sent) plus the cycle
/// index, the time since the start and the arm's command success rate. Fixed size, `Copy`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CycleRecord {
    /// Cycle index since the start of the motion, from 1.
    pub cycle: u64,
    /// Robot time since the first cycle, s.
    pub elapsed: f64,
    /// FCI `control_command_success_rate` of this cycle (1 in a simulator).
    pub success_rate: f64,
    /// Desired contact point `p_d` of this cycle, O, m.
    pub o_p_d: [f64; 3],
    /// The core's telemetry; its `tau` is the command sent (zero when finishing).
    pub tel: Telemetry,
}

/// Largest postcard encoding of a [`CycleRecord`], bytes (a `u64` varint of at most 10
/// bytes, five `f64`, the telemetry).
pub const CYCLE_RECORD_MAX_BYTES: usize = 10 + 5 * 8 + crate::record::TELEMETRY_MAX_BYTES;

impl CycleRecord {
    /// Encodes the record into `buf` with postcard (`docs/records.md`); returns the used prefix.
    /// A buffer of [`CYCLE_RECORD_MAX_BYTES`] always suffices. No allocation.
    ///
    /// # Errors
    /// postcard's error if `buf` is too small.
    pub fn encode<'b>(&self, buf: &'b mut [u8]) -> Result<&'b mut [u8], postcard::Error> {
        postcard::to_slice(self, buf)
    }

    /// Decodes a record encoded by [`CycleRecord::encode`].
    ///
    /// # Errors
    /// postcard's error for bytes that are not such a record.
    pub fn decode(bytes: &[u8]) -> Result<Self, postcard::Error> {
        postcard::from_bytes(bytes)
    }
}

/// What one cycle of the loop body did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleOut {
    /// The command for the arm.
    pub command: Command,
    /// The torques sent this cycle (zero when finishing), N m.
    pub tau: [f64; 7],
    /// The core's output of this cycle (its `tau` is the law's, before a stop ramp).
    pub output: StepOutput,
    /// The reference of this cycle.
    pub reference: Reference,
    /// The plan's phase at this cycle.
    pub phase: Phase,
    /// Cycle index since the start, from 1.
    pub cycle: u64,
    /// Robot time since the first cycle, s.
    pub elapsed: f64,
    /// The telemetry record, on every `decimation`-th cycle and on the last.
    pub record: Option<CycleRecord>,
}

/// The loop: the controller, the task plan and the per-motion state (stop ramp, fault,
/// telemetry decimation). One value per motion.
#[derive(Clone, Debug)]
pub struct LoopBody<const S: usize> {
    ctrl: Controller<S>,
    plan: Plan,
    duration: Option<f64>,
    decimation: u64,
    dtau_max: f64,
    t_start: f64,
    cycle: u64,
    last_tau: [f64; 7],
    ramp: Option<StopRamp>,
    fault: Option<Fault>,
}

impl<const S: usize> LoopBody<S> {
    /// A loop running `plan` with `ctrl` for `duration` s of robot time (`None`: the plan's
    /// own duration, or until stopped for a hold), with one telemetry record every
    /// `decimation` cycles (0 counts as 1).
    #[must_use]
    pub fn new(ctrl: Controller<S>, plan: Plan, duration: Option<f64>, decimation: u32) -> Self {
        let params: &Params = ctrl.params();
        let dtau_max = params.safety.dtau_max;
        let duration = duration.or_else(|| plan.duration());
        Self {
            ctrl,
            plan,
            duration,
            decimation: u64::from(decimation.max(1)),
            dtau_max,
            t_start: f64::NAN,
            cycle: 0,
            last_tau: [0.0; 7],
            ramp: None,
            fault: None,
        }
    }

    /// One cycle; `stop` asks for the end of the motion (it is latched).
    pub fn cycle(
        &mut self,
        arm: &ArmState,
        measurements: &mut MeasurementConsumer<'_>,
        stop: bool,
    ) -> CycleOut {
        let t = arm.input.t;
        if self.t_start.is_nan() && t.is_finite() {
            self.t_start = t;
        }
        let elapsed = if self.t_start.is_nan() { 0.0 } else { t - self.t_start };
        let (reference, phase) = self.plan.at(elapsed);
        let output = self.ctrl.step_draining(measurements, &arm.input, &reference);
        let mut tau: [f64; 7] = output.tau.into();
        let stop = stop || self.duration.is_some_and(|d| elapsed >= d);
        let mut finish = false;
        if let Some(f) = output.diag.fault {
            self.fault.get_or_insert(f);
            if let Some(ramp) = self.ramp.as_mut() {
                // A stop ramp under way started from the torque sent, which the controller's
                // own fault ramp does not know (it starts from the law's last output): keep
                // ramping from what was sent.
                tau = ramp.next_torques();
                finish = ramp.done();
            } else {
                finish = tau.iter().all(|x| *x == 0.0);
            }
        } else if stop || self.ramp.is_some() {
            let (last, step) = (self.last_tau, self.dtau_max);
            let ramp = self.ramp.get_or_insert_with(|| StopRamp::new(last, step));
            tau = ramp.next_torques();
            finish = ramp.done();
        }
        self.last_tau = tau;
        self.cycle += 1;
        let command = if finish { Command::Finish } else { Command::Torques(tau) };
        let record = (self.cycle.is_multiple_of(self.decimation) || finish).then(|| {
            let mut tel = Telemetry::from(&output);
            tel.tau = tau;
            CycleRecord {
                cycle: self.cycle,
                elapsed,
                success_rate: arm.success_rate,
                o_p_d: reference.o_p_d.into(),
                tel,
            }
        });
        CycleOut { command, tau, output, reference, phase, cycle: self.cycle, elapsed, record }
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

    /// The motion's duration in robot time, s (`None`: until stopped).
    #[must_use]
    pub fn duration(&self) -> Option<f64> {
        self.duration
    }

    /// The plan.
    #[must_use]
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The controller.
    #[must_use]
    pub fn controller(&self) -> &Controller<S> {
        &self.ctrl
    }

    /// The controller, e.g. to clear a fault between motions.
    pub fn controller_mut(&mut self) -> &mut Controller<S> {
        &mut self.ctrl
    }
}
