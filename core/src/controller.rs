//! The controller: the 1 kHz `step`, composed from the stages of the method.
//!
//! Two entry points:
//! - [`FrameProcessor::process`] (any thread, defined with the frame side in
//!   [`crate::measurement`]): a frame becomes a small `Copy` [`Measurement`] (P1–P2, L1–L5).
//! - `Controller::step` (the 1 kHz callback, run by [`crate::LoopBody::cycle`]): measurements handed over through a lock-free
//!   single-producer single-consumer queue ([`MeasurementQueue`]) update the estimator; then
//!   tare, potential contact point, geometry, the law (C1–C8) and the safety layer run on the
//!   robot input, and torques come out.
//!
//! One cycle of `step`, in order:
//! 1. every input is checked for NaN/infinity before use (a fault latches, see `safety`);
//! 2. `dt` is the robot-time difference, or the nominal period when it is not in
//!    `(0, 10 period]`;
//! 3. the estimator advances (`theta_C`, `thetadot_C`, image weight, contact, stale); out of
//!    contact its geometric target is the potential contact point from the surface set,
//!    searched by a sweep spread over [`INDENTATION_EVERY`] cycles (a slice of the set per
//!    cycle, S1–S2 on the last) and published every [`INDENTATION_EVERY`] cycles, for the
//!    pose of [`SWEEP_LATENCY`] cycles before;
//! 4. the wrench stage ([`crate::wrench`]): the tare sees the raw wrench and the image contact
//!    state (frozen while the stream is stale); the tared wrench is low-pass filtered, watched
//!    (force watchdogs) and bounded;
//! 5. the contact frame (G1–G3) and the law (C1–C8) give torques; the safety layer clamps and
//!    rate-limits them.
//!
//! In the baseline mode `theta_C = 0`, `thetadot_C = 0` and the tare keeps its initial offset.

use crate::config::{Mode, Params};
use crate::error::Result;
use crate::estimator::{Estimator, Roll, ThetaEstimate};
use crate::geometry::{arc_velocity, contact_pose};
use crate::law::{Gains, LawInput, impedance};
use crate::measurement::Measurement;
use crate::record::Telemetry;
use crate::safety::{Fault, Safety};
use crate::surface::{NearestHint, Surface, Sweep};
use crate::tare::TarePhase;
use crate::types::{Jac, Mat3, Vec3, Vec6, Vec7, all_finite};
use crate::wrench::WrenchStage;
use heapless::HistoryBuf;

// The frame side (`measurement`) and its hand-off to the loop, also reachable from here.
pub use crate::measurement::{
    FrameProcessor, MEASUREMENT_QUEUE, MeasurementConsumer, MeasurementProducer, MeasurementQueue,
};

/// Robot state for one cycle, all in the base frame O.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotInput {
    /// Robot time, s (monotonic).
    pub t: f64,
    /// Joint positions, rad.
    pub q: Vec7,
    /// Joint velocities, rad/s.
    pub dq: Vec7,
    /// Flange/end-effector E position `p_E`, m.
    pub o_p_e: Vec3,
    /// Flange/end-effector E orientation `R_E`.
    pub o_r_e: Mat3,
    /// Zero Jacobian of E (6x7, linear rows first).
    pub j_e: Jac,
    /// Raw external wrench `O_F_ext_hat_K` with K = E: the wrench the robot applies to the
    /// environment, `[f; m]`, N and N m, referred to the E origin, expressed in O.
    pub o_f_ext: Vec6,
    /// Coriolis torques from the robot model, N m.
    pub coriolis: Vec7,
}

/// Number of `f64` in [`RobotInput::to_array`].
pub const ROBOT_INPUT_LEN: usize = 82;

impl RobotInput {
    /// Every field as one array, in declaration order: `t`, `q` (7), `dq` (7), `o_p_e` (3),
    /// `o_r_e` (9, column-major), `j_e` (42, column-major), `o_f_ext` (6), `coriolis` (7).
    /// [`RobotInput::from_array`] is its exact inverse (bits preserved).
    #[must_use]
    pub fn to_array(&self) -> [f64; ROBOT_INPUT_LEN] {
        let mut out = [0.0; ROBOT_INPUT_LEN];
        // Field by field into consecutive slices (a chained iterator costs ~4x more per call).
        let mut rest: &mut [f64] = &mut out;
        for src in [
            core::slice::from_ref(&self.t),
            self.q.as_slice(),
            self.dq.as_slice(),
            self.o_p_e.as_slice(),
            self.o_r_e.as_slice(),
            self.j_e.as_slice(),
            self.o_f_ext.as_slice(),
            self.coriolis.as_slice(),
        ] {
            let n = src.len().min(rest.len());
            let (head, tail) = core::mem::take(&mut rest).split_at_mut(n);
            for (d, s) in head.iter_mut().zip(src) {
                *d = *s;
            }
            rest = tail;
        }
        out
    }

    /// The input whose [`RobotInput::to_array`] is `a`.
    #[must_use]
    pub fn from_array(a: &[f64; ROBOT_INPUT_LEN]) -> Self {
        let mut it = a.iter().copied();
        let t = it.next().unwrap_or(0.0);
        let q = Vec7::from_iterator(it.by_ref().take(7));
        let dq = Vec7::from_iterator(it.by_ref().take(7));
        let o_p_e = Vec3::from_iterator(it.by_ref().take(3));
        let o_r_e = Mat3::from_iterator(it.by_ref().take(9));
        let j_e = Jac::from_iterator(it.by_ref().take(42));
        let o_f_ext = Vec6::from_iterator(it.by_ref().take(6));
        let coriolis = Vec7::from_iterator(it.by_ref().take(7));
        Self { t, q, dq, o_p_e, o_r_e, j_e, o_f_ext, coriolis }
    }

    /// True when every field (time, joints, pose, Jacobian, wrench, Coriolis) is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.t.is_finite()
            && all_finite(&self.q)
            && all_finite(&self.dq)
            && all_finite(&self.o_p_e)
            && all_finite(&self.o_r_e)
            && all_finite(&self.j_e)
            && all_finite(&self.o_f_ext)
            && all_finite(&self.coriolis)
    }
}

/// What the loop should do this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    /// Desired contact point `p_d`, O, m.
    pub o_p_d: Vec3,
    /// Desired orientation of E `R_d`, O.
    pub o_r_d: Mat3,
    /// Desired twist `[v_d; w_d]`, O, m/s and rad/s.
    pub o_twist_d: Vec6,
}

impl Reference {
    /// Hold a pose: `p_d`, `R_d`, zero twist.
    #[must_use]
    pub fn hold(o_p_d: Vec3, o_r_d: Mat3) -> Self {
        Self { o_p_d, o_r_d, o_twist_d: Vec6::zeros() }
    }
}

/// Per-cycle diagnostics, alongside the torques.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diagnostics {
    /// Robot time of the cycle, s.
    pub t: f64,
    /// `theta_C` used by the law, rad.
    pub theta: f64,
    /// `thetadot_C` used by the law, rad/s.
    pub theta_dot: f64,
    /// Estimator output (image weight, contact, stale).
    pub estimate: ThetaEstimate,
    /// Contact point `p_C`, O, m.
    pub o_p_c: Vec3,
    /// Position error `x_p = p_d - p_C` (C1, before the integral term's offset), O, m.
    pub x_p: Vec3,
    /// Orientation error `x_R`, rad.
    pub x_r: Vec3,
    /// Tared, filtered wrench at E, O, N and N m.
    pub o_f_tared: Vec6,
    /// Current tare offset, N and N m.
    pub tare_offset: Vec6,
    /// Tare phase.
    pub tare_phase: TarePhase,
    /// Rotation of E since the tare offset was taken (the first cycle, for the initial
    /// offset), rad; above `tare.max_turn` the tare is invalid and feed-forward is withheld.
    pub tare_turned: f64,
    /// The tare offset is trusted (`wrench` module docs: `tare.max_turn` with hysteresis).
    pub tare_valid: bool,
    /// Latched fault.
    pub fault: Option<Fault>,
    /// Measurements accepted since start.
    pub measurements: u32,
    /// Indentation of the arc into the surface model (`r_p` minus the distance from the arc
    /// centre to the local plane, S1), m; positive when the arc is below the surface.
    /// Refreshed every [`INDENTATION_EVERY`] cycles; `None` without a surface.
    pub indentation: Option<f64>,
}

/// The potential contact point (and so the indentation and the estimator's geometric target)
/// is published every this many cycles and held in between: one sweep of the surface set
/// (`Controller::step`, stage 3).
pub const INDENTATION_EVERY: u32 = 10;

/// Cycles of a sweep that offer points of the surface set (`ceil(len / SWEEP_SLICES)` each);
/// the sweep's first cycle fixes the query and offers the hint alone, its last solves S1–S2
/// alone.
pub const SWEEP_SLICES: u32 = INDENTATION_EVERY - 2;

/// Cycles from the pose a published potential contact point is computed for to the cycle
/// that publishes it (the estimator holds it for `INDENTATION_EVERY - 1` cycles more).
pub const SWEEP_LATENCY: u32 = INDENTATION_EVERY - 1;

/// Insertions into the `k` kept after which a sweep's slice stops (the rest of its points come
/// on the next cycle): bounds a slice's work whatever the order of the set. A hinted sweep
/// inserts a few points per slice and never reaches it.
pub const SWEEP_INSERTIONS: usize = 16;

/// Most cycles from a sweep's first cycle to the cycle that publishes its answer, for a set of
/// `CAP` points: the first cycle, `ceil(CAP / min(slice, SWEEP_INSERTIONS))` slices (every one
/// stopped by [`SWEEP_INSERTIONS`]), then the cycle that solves S1–S2; [`SWEEP_LATENCY`] when
/// no slice is stopped.
#[must_use]
pub const fn sweep_latency_max(cap: usize) -> usize {
    let slice = cap.div_ceil(SWEEP_SLICES as usize);
    let per = if slice < SWEEP_INSERTIONS { slice } else { SWEEP_INSERTIONS };
    let per = if per == 0 { 1 } else { per };
    let cycles = cap.div_ceil(per) + 1;
    if cycles > SWEEP_LATENCY as usize { cycles } else { SWEEP_LATENCY as usize }
}

/// Torques and diagnostics of one cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// Joint torque command without gravity (the FR3 adds gravity itself), N m. Always finite
    /// and within the safety limits.
    pub tau: Vec7,
    /// Diagnostics.
    pub diag: Diagnostics,
}

impl From<&StepOutput> for Telemetry {
    fn from(o: &StepOutput) -> Self {
        let d = &o.diag;
        Self {
            t: d.t,
            theta: d.theta,
            theta_dot: d.theta_dot,
            weight: d.estimate.weight,
            contact: d.estimate.contact,
            stale: d.estimate.stale,
            o_p_c: d.o_p_c.into(),
            x_p: d.x_p.into(),
            x_r: d.x_r.into(),
            o_f_tared: d.o_f_tared.into(),
            tau: o.tau.into(),
            fault: d.fault,
        }
    }
}

/// The loop side of the method, with a surface point set of capacity `S` for the potential
/// contact point.
///
/// Its torques reach an application through [`crate::LoopBody::cycle`] only: `step` and
/// `step_draining` are not public without the `internals` feature (not an API), so stepping a
/// controller from outside the crate does not compile:
///
#[cfg_attr(not(feature = "internals"), doc = "```compile_fail,E0624")]
#[cfg_attr(feature = "internals", doc = "```ignore")]
/// use contactus_core::controller::{Controller, Reference, RobotInput};
/// use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
///
/// let mut c: Controller = Controller::new(&contactus_core::Params::paper()).unwrap();
/// let input = RobotInput {
///     t: 0.0,
///     q: Vec7::zeros(),
///     dq: Vec7::zeros(),
///     o_p_e: Vec3::new(0.4, 0.0, 0.3),
///     o_r_e: Mat3::identity(),
///     j_e: Jac::zeros(),
///     o_f_ext: Vec6::zeros(),
///     coriolis: Vec7::zeros(),
/// };
/// let reference = Reference::hold(Vec3::new(0.4, 0.0, 0.2), Mat3::identity());
/// let _tau = c.step(&input, &reference).tau; // error[E0624]: method `step` is private
/// ```
///
/// (Checked by `cargo test -p contactus-core --doc`, where the feature is off; with it on the
/// example is not run. CI checks the same against the embedded build of the core alone:
/// `tools/visibility/check.sh`.) The same code through the loop body compiles:
///
/// ```
/// use contactus_core::controller::{Controller, MeasurementQueue, Reference, RobotInput};
/// use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
/// use contactus_core::{ArmState, LoopBody, Plan};
///
/// let c: Controller = Controller::new(&contactus_core::Params::paper()).unwrap();
/// let input = RobotInput {
///     t: 0.0,
///     q: Vec7::zeros(),
///     dq: Vec7::zeros(),
///     o_p_e: Vec3::new(0.4, 0.0, 0.3),
///     o_r_e: Mat3::identity(),
///     j_e: Jac::zeros(),
///     o_f_ext: Vec6::zeros(),
///     coriolis: Vec7::zeros(),
/// };
/// let plan = Plan::Hold(Reference::hold(Vec3::new(0.4, 0.0, 0.2), Mat3::identity()));
/// let mut body = LoopBody::new(c, plan, Some(1.0), 10);
/// let mut queue = MeasurementQueue::new();
/// let (_, mut from_frames) = queue.split();
/// let _command = body.cycle(&ArmState { input, success_rate: 1.0 }, &mut from_frames, false);
/// ```
#[derive(Clone, Debug)]
pub struct Controller<const S: usize = 1024> {
    params: Params,
    gains: Gains,
    estimator: Estimator,
    wrench: WrenchStage,
    safety: Safety,
    surface: Surface<S>,
    t_prev: f64,
    measurements: u32,
    indentation: Option<f64>,
    /// The last potential contact point's neighbours, tried first by the next one.
    nearest: NearestHint,
    /// The potential contact point's search under way.
    sweep: Sweep,
    /// This cycle's phase in the sweep, `0..INDENTATION_EVERY` (0: publish).
    sweep_phase: u32,
    /// The integral term's setpoint offset (`law.integral_rate`), O, m.
    integral: Vec3,
    /// The force term's integral offset along the contact normal (`law.force_rate`), m.
    force_offset: f64,
    /// The probe's accumulated roll, for `estimator.roll_compensation`.
    roll: RollHistory,
    /// The latest potential contact point's theta (held between evaluations), rad.
    theta_geo: Option<f64>,
}

impl<const S: usize> Controller<S> {
    /// A controller for validated parameters.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) from [`Params::validate`].
    pub fn new(params: &Params) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            params: *params,
            gains: Gains::new(&params.law),
            estimator: Estimator::new(),
            wrench: WrenchStage::new(params),
            safety: Safety::new(),
            surface: Surface::new(),
            t_prev: f64::NAN,
            measurements: 0,
            indentation: None,
            nearest: NearestHint::default(),
            sweep: Sweep::default(),
            sweep_phase: 0,
            integral: Vec3::zeros(),
            force_offset: 0.0,
            roll: RollHistory::new(),
            theta_geo: None,
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// A frame processor with the same parameters (for the image thread).
    #[must_use]
    pub fn frame_processor(&self) -> FrameProcessor {
        FrameProcessor::new(&self.params)
    }

    /// The surface point set for the potential contact point (O, m); fill it before the loop.
    pub fn surface_mut(&mut self) -> &mut Surface<S> {
        &mut self.surface
    }

    /// The surface point set.
    #[must_use]
    pub fn surface(&self) -> &Surface<S> {
        &self.surface
    }

    /// The latched fault, if any.
    #[must_use]
    pub fn fault(&self) -> Option<Fault> {
        self.safety.fault()
    }

    /// Clears a latched fault (the host decides when that is safe). The wrench filter was
    /// frozen during the fault; the next cycle restarts it at the current tared sample, so the
    /// watchdog and the feed-forward do not act on the wrench from before the fault.
    pub fn reset_fault(&mut self) {
        if self.safety.fault().is_some() {
            self.wrench.reseed();
        }
        self.safety.reset();
    }

    /// Measurements the estimator dropped so far (out of order, duplicate or non-finite;
    /// wrapping).
    #[must_use]
    pub fn dropped_measurements(&self) -> u32 {
        self.estimator.dropped()
    }

    /// Hands one measurement to the estimator (when not using the queue). Only measurements
    /// the estimator keeps (not out of order, finite) count in [`Diagnostics::measurements`].
    pub fn accept(&mut self, m: &Measurement) {
        let dropped = self.estimator.dropped();
        if self.params.estimator.roll_compensation {
            self.estimator.on_measurement_rolled(m, self.roll.at(m.t));
        } else {
            self.estimator.on_measurement(m);
        }
        if self.estimator.dropped() == dropped {
            self.measurements = self.measurements.wrapping_add(1);
        }
    }

    crate::internal! {
    /// Drains the hand-off queue (at most [`MEASUREMENT_QUEUE`] items per cycle), then runs
    /// `Controller::step`. Outside the crate only with the `internals` feature (not an API):
    /// an application's torques come from [`crate::LoopBody::cycle`].
    fn step_draining(
        &mut self,
        queue: &mut MeasurementConsumer<'_>,
        input: &RobotInput,
        reference: &Reference,
    ) -> StepOutput {
        // Bounded: at most what the queue can hold, even if the producer keeps refilling it.
        for _ in 0..MEASUREMENT_QUEUE {
            match queue.dequeue() {
                Some(m) => self.accept(&m),
                None => break,
            }
        }
        self.step(input, reference)
    }
    }

    crate::internal! {
    /// One 1 kHz cycle; see the module docs for its stages. Outside the crate only with the
    /// `internals` feature (not an API): an application's torques come from
    /// [`crate::LoopBody::cycle`].
    fn step(&mut self, input: &RobotInput, reference: &Reference) -> StepOutput {
        let p = self.params;
        if !input.is_finite() {
            self.safety.trip(Fault::NonFiniteInput);
        } else if input.j_e.norm() < crate::safety::JACOBIAN_NORM_MIN {
            self.safety.trip(Fault::DegenerateJacobian);
        }
        if !(all_finite(&reference.o_p_d) && all_finite(&reference.o_r_d) && all_finite(&reference.o_twist_d))
        {
            self.safety.trip(Fault::NonFiniteReference);
        }
        if self.safety.fault().is_some() {
            return self.faulted(input.t);
        }

        let dt = {
            let d = input.t - self.t_prev;
            if d > 0.0 && d <= 10.0 * p.safety.period { d } else { p.safety.period }
        };
        self.t_prev = input.t;
        let half_span = 0.5 * p.probe.span;

        // Estimator, with the potential contact point as the geometric target. The potential
        // contact point is a sweep over INDENTATION_EVERY cycles (`surface_sweep`): it begins
        // with this cycle's pose, offers a slice of the set per cycle, and is published on
        // the last cycle of the sweep and held until the next one is.
        let uses_geometry = self.estimator.uses_geometry(&p.estimator, input.t, dt);
        if p.law.mode == Mode::Proposed && !self.surface.is_empty() {
            self.surface_sweep(&p, input);
        }
        let theta_geo = if uses_geometry { self.theta_geo } else { None };
        let estimate = if p.estimator.roll_compensation {
            let roll = self.roll.advance(input, dt);
            self.estimator.update_rolled(&p.estimator, input.t, dt, theta_geo, half_span, roll)
        } else {
            self.estimator.update(&p.estimator, input.t, dt, theta_geo, half_span)
        };
        let (theta, theta_dot) = match p.law.mode {
            Mode::Proposed => (estimate.theta, estimate.theta_dot),
            Mode::Baseline => (0.0, 0.0),
        };

        // Tare, filter, watchdogs, feed-forward bound (the wrench stage).
        let wrench = match self.wrench.step(&p, &input.o_f_ext, &input.o_r_e, &estimate, input.t, dt) {
            Ok(w) => w,
            Err(fault) => {
                self.safety.trip(fault);
                return self.faulted(input.t);
            }
        };

        // Geometry (G1–G3) and the law (C1–C8).
        let (o_p_c, o_r_c) = contact_pose(&p.probe, &input.o_p_e, &input.o_r_e, theta);
        let o_v_theta = arc_velocity(&p.probe, &input.o_r_e, theta, theta_dot);
        let x_p = reference.o_p_d - o_p_c;
        self.update_integral(&p, &x_p, estimate.contact, dt);
        let o_p_set = reference.o_p_d + self.integral;
        let o_p_set = if p.law.force_target > 0.0 {
            let n_c = o_r_c.column(2).into_owned();
            let f_n = wrench.o_f_tared.fixed_rows::<3>(0).dot(&n_c);
            o_p_set + n_c * self.force_term(&p, f_n, &n_c, estimate.contact && wrench.valid, dt)
        } else {
            o_p_set
        };
        let law = impedance(
            &self.gains,
            &LawInput {
                o_p_e: &input.o_p_e,
                o_r_e: &input.o_r_e,
                o_p_c: &o_p_c,
                o_v_theta: &o_v_theta,
                j_e: &input.j_e,
                q: &input.q,
                dq: &input.dq,
                coriolis: &input.coriolis,
                o_p_d: &o_p_set,
                o_r_d: &reference.o_r_d,
                o_twist_d: &reference.o_twist_d,
                o_f_e: &wrench.o_f_ff,
            },
        );
        let tau = self.safety.limit(&p.safety, &(law.tau + friction_feedforward(&p, &input.dq)));
        StepOutput {
            tau,
            diag: Diagnostics {
                t: input.t,
                theta,
                theta_dot,
                estimate,
                o_p_c,
                x_p,
                x_r: law.x_r,
                o_f_tared: wrench.o_f_tared,
                tare_offset: wrench.offset,
                tare_phase: self.wrench.tare_phase(),
                tare_turned: wrench.turned,
                tare_valid: wrench.valid,
                fault: self.safety.fault(),
                measurements: self.measurements,
                indentation: self.indentation,
            },
        }
    }
    }

    /// One cycle of the potential contact point's sweep (method.md §4, S1–S2). Cycle `n` of
    /// the controller (from 1, in the proposed mode with a surface) is phase
    /// `n mod INDENTATION_EVERY`: phase 1 begins a sweep for this
    /// cycle's probe centre and orientation (and offers the hint), every phase from 2 to
    /// `INDENTATION_EVERY - 1` offers the next `ceil(len / SWEEP_SLICES)` points; phase 0 solves S1–S2 from the `k`
    /// kept and publishes `theta_geo` and the indentation. The answer is the full search's
    /// for the pose of the sweep's first cycle, [`SWEEP_LATENCY`] cycles before it is
    /// published; the first is published on cycle `INDENTATION_EVERY`.
    ///
    /// A slice stops early after [`SWEEP_INSERTIONS`] insertions into the `k` kept (an
    /// unhinted sweep over points that come nearer and nearer): the sweep's remaining points
    /// are then offered on the following cycles, the phase staying at `INDENTATION_EVERY - 1` until
    /// every point has been offered, and the answer is published one cycle later, at most
    /// [`sweep_latency_max`] cycles after the sweep began. The schedule after it shifts by
    /// the same number of cycles.
    fn surface_sweep(&mut self, p: &Params, input: &RobotInput) {
        let slice = self.surface.len().div_ceil(SWEEP_SLICES as usize);
        if self.sweep_phase == INDENTATION_EVERY - 1
            && self.sweep.is_active()
            && !self.surface.sweep_complete(&self.sweep)
        {
            // Over its insertion budget: one more slice, and the publication waits.
            self.surface.sweep_step_bounded(&mut self.sweep, slice, SWEEP_INSERTIONS);
            return;
        }
        // The phase counts cycles modulo INDENTATION_EVERY without wrapping mid-sweep.
        self.sweep_phase = (self.sweep_phase + 1) % INDENTATION_EVERY;
        let phase = self.sweep_phase;
        if phase == 1 {
            let o_c_p = input.o_p_e + input.o_r_e * Vec3::from(p.probe.e_c_p);
            self.surface.sweep_begin(
                &mut self.sweep,
                &o_c_p,
                &input.o_r_e,
                p.estimator.surface_k,
                p.probe.span,
                &self.nearest,
            );
        } else if phase == 0 {
            if self.sweep.is_active() {
                let potential = self.surface.sweep_finish(&mut self.sweep, &mut self.nearest);
                // A degenerate surface answer clears the indentation rather than leaving a stale one.
                self.indentation = potential.map(|pc| p.probe.radius - pc.distance);
                self.theta_geo = potential.map(|pc| pc.theta);
            }
        } else {
            self.surface.sweep_step_bounded(&mut self.sweep, slice, SWEEP_INSERTIONS);
        }
    }

    /// The integral term (`law.integral_rate`): in image contact the offset integrates the
    /// contact-point error `x_p`, bounded per component by `law.integral_max`; out of contact
    /// it decays at the same rate, so it never presses into tissue that is not there.
    fn update_integral(&mut self, p: &Params, x_p: &Vec3, contact: bool, dt: f64) {
        let rate = p.law.integral_rate;
        if rate == 0.0 {
            self.integral = Vec3::zeros();
            return;
        }
        let bound = p.law.integral_max;
        for (d, e) in self.integral.iter_mut().zip(x_p.iter()) {
            let v = if contact { *d + rate * e * dt } else { *d * (1.0 - (rate * dt).min(1.0)) };
            *d = v.clamp(-bound, bound);
        }
    }

    /// The force term (`law.force_target`): the setpoint's offset along the contact normal
    /// `n_C` (into the tissue), m, within `law.integral_max`. Engaged (image contact, a valid
    /// tare), its integral part grows while the measured normal force `f . n_C` is below the
    /// target and shrinks while above, at `force_rate` through the law's stiffness along `n_C`,
    /// and its proportional part is `force_gain (target - f . n_C) / k_n`; otherwise the
    /// integral decays and the proportional part is zero.
    fn force_term(&mut self, p: &Params, f_n: f64, n_c: &Vec3, engaged: bool, dt: f64) -> f64 {
        let l = &p.law;
        let max = l.integral_max;
        let k_n = normal_stiffness(p, n_c);
        let live = engaged && k_n > 0.0 && f_n.is_finite();
        self.force_offset = if l.force_rate == 0.0 {
            0.0
        } else if live {
            (self.force_offset + l.force_rate * (l.force_target - f_n) / k_n * dt).clamp(-max, max)
        } else {
            (self.force_offset * (1.0 - (l.force_rate * dt).min(1.0))).clamp(-max, max)
        };
        let prop = if live && l.force_gain > 0.0 { l.force_gain * (l.force_target - f_n) / k_n } else { 0.0 };
        (self.force_offset + prop).clamp(-max, max)
    }

    /// Output in a latched fault: the previous torque ramped to zero at the rate limit.
    fn faulted(&mut self, t: f64) -> StepOutput {
        self.integral = Vec3::zeros();
        self.force_offset = 0.0;
        let tau = self.safety.limit(&self.params.safety, &Vec7::zeros());
        let filtered = self.wrench.filtered();
        StepOutput {
            tau,
            diag: Diagnostics {
                t: if t.is_finite() { t } else { 0.0 },
                theta: 0.0,
                theta_dot: 0.0,
                estimate: ThetaEstimate { stale: true, ..ThetaEstimate::default() },
                o_p_c: Vec3::zeros(),
                x_p: Vec3::zeros(),
                x_r: Vec3::zeros(),
                o_f_tared: if all_finite(&filtered) { filtered } else { Vec6::zeros() },
                tare_offset: self.wrench.tare_offset(),
                tare_phase: self.wrench.tare_phase(),
                tare_turned: self.wrench.tare_turned(),
                tare_valid: self.wrench.tare_valid(),
                fault: self.safety.fault(),
                measurements: self.measurements,
                indentation: self.indentation,
            },
        }
    }
}

/// The joint friction feed-forward (`law.friction_coulomb`): `f_c tanh(qdot / v_s)` per joint,
/// N m; zero where `f_c` is zero (the paper).
fn friction_feedforward(p: &Params, dq: &Vec7) -> Vec7 {
    let l = &p.law;
    let mut out = Vec7::zeros();
    if l.friction_coulomb == [0.0; 7] {
        return out;
    }
    for (((o, &fc), &vs), &v) in
        out.iter_mut().zip(&l.friction_coulomb).zip(&l.friction_smoothing).zip(dq.iter())
    {
        if fc != 0.0 {
            *o = fc * libm::tanh(v / vs);
        }
    }
    out
}

/// The law's translational stiffness along the unit vector `n`, N/m.
fn normal_stiffness(p: &Params, n: &Vec3) -> f64 {
    p.law.stiffness.iter().zip(n.iter()).map(|(k, v)| k * v * v).sum()
}

/// Samples kept of the probe's accumulated roll: at one per cycle, half a second, more than
/// any frame latency the stale timeout lets through by default.
const ROLL_HISTORY: usize = 512;

/// The probe's roll about its arc axis `x_E`, integrated from the joint velocities
/// (`omega . x_E`, `omega` the angular rows of `J_E qdot`), with the last [`ROLL_HISTORY`]
/// samples and their robot times, to look up the roll at a frame's acquisition.
#[derive(Clone, Debug)]
struct RollHistory {
    /// `(robot time, accumulated roll)` of the last cycles, oldest first.
    samples: HistoryBuf<(f64, f64), ROLL_HISTORY>,
    now: f64,
}

impl RollHistory {
    const fn new() -> Self {
        Self { samples: HistoryBuf::new(), now: 0.0 }
    }

    /// Integrates one cycle; returns the roll now and its rate.
    fn advance(&mut self, input: &RobotInput, dt: f64) -> Roll {
        let w = input.j_e.fixed_rows::<3>(3) * input.dq;
        let rate = w.dot(&input.o_r_e.column(0));
        let rate = if rate.is_finite() { rate } else { 0.0 };
        self.now += rate * dt;
        self.samples.write((input.t, self.now));
        Roll { phi: self.now, phi_dot: rate }
    }

    /// The roll at robot time `t`: the newest sample not after `t` (the oldest kept for older
    /// times, the newest for later ones).
    fn at(&self, t: f64) -> f64 {
        let newest_before = self.samples.oldest_ordered().rev().find(|(ti, _)| *ti <= t);
        match newest_before.or_else(|| self.samples.oldest_ordered().next()) {
            Some(&(_, phi)) => phi,
            None => self.now,
        }
    }
}
