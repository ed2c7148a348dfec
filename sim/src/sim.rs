//! The simulated world at the FCI's 1 kHz: the arm, the phantom, force sensing and the B-mode
//! stream — everything but the controller, which is the robot's own loop body
//! (`contactus_core::LoopBody`, driven by [`crate::closed_loop::SimLoop`] or, through the
//! `TorqueArm` trait, by [`crate::torque_arm::SimTorqueArm`]).
//!
//! One cycle at robot time `t = k dt`, in the order a real setup sees it:
//! 1. [`Sim::sense`]: the phantom is sampled at the arm's current state (contact wrench, plate
//!    force, per-line penetration); if a frame acquisition is due, the frame is rendered from
//!    that state and handed to the stream (which may lose it); the frames whose delivery time
//!    has come are returned; the emulated `O_F_ext_hat_K` and the force plate sample the
//!    contact; the robot input is returned;
//! 2. the caller's loop body turns the robot input into torques;
//! 3. [`Sim::actuate`]: the arm integrates one period under those torques, the contact
//!    re-evaluated at every sub-step.
//!
//! The phantom's top surface is offered to the controller as a grid of points
//! ([`Sim::surface_points`], the "known, stationary tissue surface" of method.md §4).
//!
//! Every random source has its own generator, seeded from the run's seed, so one seed fixes
//! the run bit for bit.

use contactus_core::geometry::arc_point_e;
use contactus_core::types::{Mat3, Vec3, Vec6, Vec7};
use contactus_core::{Controller, Params, RobotInput};

use crate::arm::{ArmError, ArmParams, SimArm};
use crate::bmode::{BModeModel, BModeParams, Frame, FrameStream, FrameTimingParams, PIXELS, Renderer};
use crate::phantom::{Phantom, PhantomParams};
use crate::sensing::{ForcePlate, ForcePlateParams, PlateSample, WrenchSensor, WrenchSensorParams};

/// Capacity of the controller's surface point set.
pub const SURFACE_CAPACITY: usize = 1024;
/// Surface grid: points per side and spacing (m), centred under the probe's start position.
pub const SURFACE_GRID: (usize, f64) = (31, 0.005);

/// Everything that defines a run.
#[derive(Clone, Copy, Debug)]
pub struct SimConfig {
    /// Seed of every random source.
    pub seed: u64,
    /// Initial joint positions, rad.
    pub q0: [f64; 7],
    /// Gap between the lowest arc point and the phantom surface at the start, m; the surface
    /// is placed this far below the probe's lowest point at `q0`.
    pub initial_gap: f64,
    /// Arm.
    pub arm: ArmParams,
    /// Core parameters (the probe geometry is taken from `arm.mount`).
    pub core: Params,
    /// Phantom, except `z0` (set from `initial_gap`).
    pub phantom: PhantomParams,
    /// `O_F_ext_hat_K` emulation.
    pub sensor: WrenchSensorParams,
    /// Force plate.
    pub plate: ForcePlateParams,
    /// Parameters of the simple pixel model.
    pub bmode: BModeParams,
    /// Which pixel model renders the frames (`Simple` in [`SimConfig::paper`]).
    pub bmode_model: BModeModel,
    /// Frame stream.
    pub frames: FrameTimingParams,
}

impl SimConfig {
    /// The paper's setup: FR3 at the ready pose, 4 % agar calibrated to 15 N at 3 mm, the
    /// paper's controller preset, the documented sensing and imaging models.
    #[must_use]
    pub fn paper(seed: u64) -> Self {
        let arm = ArmParams::default();
        let mut core = Params::paper();
        core.probe = arm.mount.probe_params();
        SimConfig {
            seed,
            q0: contactus_core::config::FR3_Q_READY,
            initial_gap: 0.005,
            arm,
            core,
            phantom: PhantomParams::agar(0.0, &arm.mount),
            sensor: WrenchSensorParams::default(),
            plate: ForcePlateParams::default(),
            bmode: BModeParams::default(),
            bmode_model: BModeModel::Simple,
            frames: FrameTimingParams::default(),
        }
    }
}

/// Errors setting a run up.
#[derive(Debug)]
pub enum SimError {
    /// The arm could not be built.
    Arm(ArmError),
    /// The core rejected its parameters.
    Core(contactus_core::Error),
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimError::Arm(e) => write!(f, "{e}"),
            SimError::Core(e) => write!(f, "core parameters: {e:?}"),
        }
    }
}

impl std::error::Error for SimError {}

/// The simulated world (arm, phantom, sensing, frame stream), without a controller.
pub struct Sim {
    cfg: SimConfig,
    arm: SimArm,
    phantom: Phantom,
    sensor: WrenchSensor,
    plate: ForcePlate,
    synth: Renderer,
    stream: FrameStream,
    surface: Vec<[f64; 3]>,
    k: u64,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim").field("t", &self.time()).field("arm", &self.arm).finish_non_exhaustive()
    }
}

/// Independent sub-seeds from one seed (SplitMix64 steps), one per random source.
fn sub_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed.wrapping_add(stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Sim {
    /// Builds a run: the arm at rest at `q0`, the phantom surface `initial_gap` below the lowest
    /// arc point, its surface grid for the controller.
    ///
    /// # Errors
    /// [`SimError`] if the arm or the core rejects its parameters.
    pub fn new(mut cfg: SimConfig) -> Result<Self, SimError> {
        cfg.core.probe = cfg.arm.mount.probe_params();
        let arm = SimArm::new(cfg.arm, cfg.q0).map_err(SimError::Arm)?;
        let kin = arm.kinematics();
        let low = kin.o_p_e
            + kin.o_r_e * arc_point_e(&cfg.core.probe, crate::phantom::lowest_point_theta(&kin.o_r_e));
        cfg.phantom.z0 = low.z - cfg.initial_gap;
        cfg.core.validate().map_err(SimError::Core)?;
        let (n, h) = SURFACE_GRID;
        let half = (n as f64 - 1.0) / 2.0;
        let surface = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| [low.x + (i as f64 - half) * h, low.y + (j as f64 - half) * h, cfg.phantom.z0])
            .collect();
        Ok(Sim {
            phantom: Phantom::new(cfg.phantom, cfg.arm.mount),
            sensor: WrenchSensor::new(cfg.sensor, sub_seed(cfg.seed, 1)),
            plate: ForcePlate::new(cfg.plate, sub_seed(cfg.seed, 2)),
            synth: Renderer::new(
                cfg.bmode_model,
                cfg.bmode,
                cfg.arm.mount.radius,
                cfg.arm.mount.span,
                sub_seed(cfg.seed, 3),
            ),
            stream: FrameStream::new(cfg.frames, sub_seed(cfg.seed, 4), 0.0),
            cfg,
            arm,
            surface,
            k: 0,
        })
    }

    /// A controller for this run: the core parameters of the configuration, the phantom's
    /// surface grid registered for the potential contact point.
    ///
    /// # Errors
    /// [`SimError::Core`] if the core rejects its parameters.
    pub fn controller(&self) -> Result<Controller<SURFACE_CAPACITY>, SimError> {
        let mut c = Controller::<SURFACE_CAPACITY>::new(&self.cfg.core).map_err(SimError::Core)?;
        for p in &self.surface {
            c.surface_mut().push(*p).map_err(|_| SimError::Core(contactus_core::Error::SurfaceFull))?;
        }
        Ok(c)
    }

    /// The configuration (with `z0` filled in).
    #[must_use]
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Height of the phantom surface, m.
    #[must_use]
    pub fn surface_z(&self) -> f64 {
        self.cfg.phantom.z0
    }

    /// The arm.
    #[must_use]
    pub fn arm(&self) -> &SimArm {
        &self.arm
    }

    /// Robot time, s.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.k as f64 * self.cfg.arm.dt
    }

    /// Frames lost by the stream so far.
    #[must_use]
    pub fn frames_lost(&self) -> u64 {
        self.stream.lost
    }

    /// The true lowest arc point at the current state, O.
    #[must_use]
    pub fn lowest_point(&self) -> Vec3 {
        let kin = self.arm.kinematics();
        let t = crate::phantom::lowest_point_theta(&kin.o_r_e)
            .clamp(-self.cfg.core.probe.span / 2.0, self.cfg.core.probe.span / 2.0);
        kin.o_p_e + kin.o_r_e * arc_point_e(&self.cfg.core.probe, t)
    }

    /// Flange orientation now (for holding it).
    #[must_use]
    pub fn orientation(&self) -> Mat3 {
        self.arm.kinematics().o_r_e
    }

    /// The sensing half of a cycle (step 1 of the module docs): samples the phantom, renders
    /// and delivers frames, emulates `O_F_ext_hat_K` and the plate, and returns the robot
    /// input with the frames delivered this cycle. [`Sim::actuate`] ends the cycle.
    pub fn sense(&mut self) -> Sensed {
        let t = self.time();
        let kin = self.arm.kinematics();
        let contact = self.phantom.sample(&kin);
        if self.stream.acquisition_due(t) {
            let mut px = vec![0u8; PIXELS];
            self.synth.render(&contact.penetration, &mut px);
            self.stream.acquired(t, px);
        }
        let mut frames = Vec::new();
        while let Some(frame) = self.stream.deliver(t) {
            frames.push(frame);
        }
        let q = self.arm.q();
        let o_f_ext = self.sensor.sample(&q, &contact.wrench);
        self.plate.offer(t, contact.normal_force);
        let input = self.robot_input(&kin, o_f_ext);
        Sensed { t, input, frames, normal_force: contact.normal_force }
    }

    /// The robot input of the current state as a read outside the motion reports it: the
    /// wrench sensor's noise-free reading (bias, drift, contact), the generators untouched.
    #[must_use]
    pub fn peek_input(&self) -> RobotInput {
        let kin = self.arm.kinematics();
        let contact = self.phantom.sample(&kin);
        let o_f_ext = self.sensor.peek(&self.arm.q(), &contact.wrench);
        self.robot_input(&kin, o_f_ext)
    }

    /// The robot input of the current state with the given wrench reading.
    pub fn robot_input(&self, kin: &crate::arm::Kinematics, o_f_ext: Vec6) -> RobotInput {
        RobotInput {
            t: self.time(),
            q: self.arm.q(),
            dq: self.arm.dq(),
            o_p_e: kin.o_p_e,
            o_r_e: kin.o_r_e,
            j_e: kin.j_e,
            o_f_ext,
            coriolis: self.arm.coriolis(),
        }
    }

    /// The actuation half of a cycle (step 3): integrates one period under `tau`.
    pub fn actuate(&mut self, tau: &Vec7) {
        let phantom = &self.phantom;
        self.arm.step(tau, |k| phantom.sample(k).wrench);
        self.k += 1;
    }

    /// The phantom's surface grid (O, m): the point set for the controller's potential
    /// contact point ([`Sim::controller`] registers it).
    #[must_use]
    pub fn surface_points(&self) -> &[[f64; 3]] {
        &self.surface
    }

    /// Latest force-plate sample.
    #[must_use]
    pub fn plate(&self) -> PlateSample {
        self.plate.last()
    }
}

/// What the sensing half of a cycle produced.
#[derive(Debug)]
pub struct Sensed {
    /// Robot time, s.
    pub t: f64,
    /// The robot input of this cycle.
    pub input: RobotInput,
    /// Frames delivered this cycle (scan-line-major, timestamped with their acquisition).
    pub frames: Vec<Frame>,
    /// True normal force on the phantom, N.
    pub normal_force: f64,
}
