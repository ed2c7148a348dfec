//! contactus-fr3: the robot edge of contactus — one trait for "an arm that runs a 1 kHz torque
//! callback" ([`TorqueArm`]) and its implementation for the Franka Research 3 on the
//! `franka-rs` FCI client ([`Fr3`]).
//!
//! The core (`contactus-core`) takes numbers and returns numbers; this crate converts robot
//! types and keeps the callback contract:
//!
//! ```text
//! TorqueArm::run(cb):  every cycle   state -> ArmState { RobotInput, success rate }
//!                                    cb(&ArmState) -> Command
//!                      Command::Torques(tau)  send tau (N m, without gravity), keep going
//!                      Command::Finish        send zero torques flagged motion_finished, return Ok
//!                      robot/communication fault  -> Err(ArmError) naming the FCI errors
//! ```
//!
//! A callback that wants to stop must first bring its torques to zero within the torque-rate
//! limit ([`StopRamp`] does that) and only then return [`Command::Finish`]; the arm never
//! steps the torque itself. [`LoopDriver`] is such a callback body around the core's
//! controller (stop ramp, fault handling), shared by every arm. Nothing an implementation does inside the cycle may allocate,
//! lock, block or log; the callback is held to the same rule by the host.
//!
//! Frames and units follow `contactus-core`: O base, E the probe mount (also the FCI
//! stiffness frame K), SI units. See [`fr3`] for how the FR3's state becomes a
//! [`contactus_core::RobotInput`] (and why the pose comes from the model, not `O_T_EE`).
#![forbid(unsafe_code)]

pub mod cycle;
pub mod fr3;

pub use cycle::{CycleOut, LoopDriver};
pub use fr3::{CollisionThresholds, Fr3, Fr3Config, Realtime, robot_input};

use contactus_core::RobotInput;

/// What the arm hands the callback every cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// The core's robot input (time, joints, E pose, zero Jacobian of E, wrench, Coriolis).
    pub input: RobotInput,
    /// Fraction of the last 100 commands that reached the robot in time (FCI
    /// `control_command_success_rate`, 0..=1; a simulator without a network reports 1).
    pub success_rate: f64,
}

/// What the callback asks the arm to do this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// Send these joint torques (N m, without gravity: the FR3 adds gravity itself).
    Torques([f64; 7]),
    /// End the motion: the arm sends zero torques flagged as the last command and `run`
    /// returns `Ok`. Ramp the torques to zero first ([`StopRamp`]).
    Finish,
}

/// What a completed (or failed) torque loop did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Callback invocations.
    pub cycles: u64,
    /// Robot time from the first to the last cycle, s.
    pub robot_time: f64,
    /// Smallest `control_command_success_rate` seen after the first 100 cycles (1 if fewer).
    pub min_success_rate: f64,
    /// `control_command_success_rate` of the last cycle.
    pub last_success_rate: f64,
}

/// An arm that runs a 1 kHz torque callback: the real FR3 ([`Fr3`]) or a simulator.
pub trait TorqueArm {
    /// A short name for logs (`"fr3 172.16.0.2"`, `"sim"`).
    fn name(&self) -> String;

    /// One state read outside a motion (for the start pose and pre-motion checks).
    ///
    /// # Errors
    /// Communication failures, as [`ArmError`].
    fn read_state(&mut self) -> Result<ArmState, ArmError>;

    /// Runs the torque loop until the callback returns [`Command::Finish`] (then `Ok`) or the
    /// robot ends the motion (then `Err`). The callback runs on the calling thread, once per
    /// cycle, and must not allocate, lock or block.
    ///
    /// # Errors
    /// Reflexes, communication faults and rejected commands, as [`ArmError`].
    fn run(&mut self, cb: &mut dyn FnMut(&ArmState) -> Command) -> Result<RunSummary, ArmError>;
}

/// Why the arm could not start or finish a motion. Messages carry the FCI error names
/// (`cartesian_reflex`, `communication_constraints_violation`, ...) when the robot sent any.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum ArmError {
    /// The robot could not be reached or the connection was lost.
    #[error("robot communication: {0}")]
    Network(String),
    /// Realtime scheduling was required but is unavailable (use `--realtime ignore` only off a
    /// real robot, e.g. against franka-sim).
    #[error("realtime: {0} (a real robot needs a PREEMPT_RT kernel; `--realtime ignore` runs anyway)")]
    Realtime(String),
    /// The robot speaks another FCI version.
    #[error("incompatible robot: {0}")]
    Incompatible(String),
    /// A configuration command was rejected.
    #[error("robot rejected {what}: {message}")]
    Command {
        /// Which command (`set_collision_behavior`, `set_ee`, ...).
        what: &'static str,
        /// The robot's message.
        message: String,
    },
    /// The robot model could not be loaded or does not fit.
    #[error("robot model: {0}")]
    Model(String),
    /// The robot is in a state that does not allow a motion.
    #[error("robot not ready: {0}")]
    NotReady(String),
    /// A reflex (or other robot-side error) aborted the motion.
    #[error("motion aborted by the robot: {message} [errors: {}]{}", errors.join(", "),
        if *recovered { " (automatic error recovery done)" } else { "" })]
    Reflex {
        /// The robot's message.
        message: String,
        /// FCI error names set in `last_motion_errors`.
        errors: Vec<&'static str>,
        /// Automatic error recovery was configured and succeeded.
        recovered: bool,
    },
    /// The motion ended abnormally without robot error flags (preempted, rejected command ...).
    #[error("motion ended: {0}")]
    Control(String),
    /// Anything else reported by the robot library.
    #[error("{0}")]
    Other(String),
}

/// Brings a torque command to zero at a bounded rate: the contract a callback keeps when it
/// is told to stop (Ctrl-C, end of task) before it returns [`Command::Finish`].
///
/// ```
/// use contactus_fr3::StopRamp;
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
