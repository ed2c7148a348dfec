//! The closed loop: `contactus-core`'s controller against the simulated arm, phantom, force
//! sensing and B-mode stream, at the FCI's 1 kHz.
//!
//! One cycle at robot time `t = k dt`, in the order a real setup sees it:
//! 1. the phantom is sampled at the arm's current state (contact wrench, plate force, per-line
//!    penetration);
//! 2. if a frame acquisition is due, the frame is rendered from that state and handed to the
//!    stream (which may lose it); frames whose delivery time has come go through the core's
//!    [`FrameProcessor`] (timestamped with their acquisition time) into `Controller::accept`;
//! 3. the emulated `O_F_ext_hat_K` and the force plate sample the contact;
//! 4. `Controller::step` turns the robot input into torques;
//! 5. the arm integrates one period under those torques, the contact re-evaluated at every
//!    sub-step.
//!
//! The phantom's top surface is registered with the controller as a grid of points (the
//! "known, stationary tissue surface" of method.md §4).
//!
//! Every random source has its own generator, seeded from the run's seed, so one seed fixes
//! the run bit for bit.

use contactus_core::geometry::arc_point_e;
use contactus_core::types::{Mat3, Vec3, Vec6, Vec7};
use contactus_core::{
    Controller, FrameProcessor, FrameView, Layout, Params, Reference, RobotInput, StepOutput,
};

use crate::arm::{ArmError, ArmParams, SimArm};
use crate::bmode::{BModeParams, BModeSynth, FrameStream, FrameTimingParams, PIXELS, ROWS};
use crate::phantom::{LINES, Phantom, PhantomParams};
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
    /// Pixel model.
    pub bmode: BModeParams,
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

/// One cycle's record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// Robot time, s.
    pub t: f64,
    /// Joint positions, rad.
    pub q: Vec7,
    /// Torque command from the controller, N m.
    pub tau: Vec7,
    /// Flange/E position, O, m.
    pub o_p_e: Vec3,
    /// True lowest arc point (geometric reference), O, m.
    pub o_p_low: Vec3,
    /// The controller's contact point `p_C`, O, m.
    pub o_p_c: Vec3,
    /// The controller's `theta_C`, rad.
    pub theta: f64,
    /// Emulated `O_F_ext_hat_K`, N and N m.
    pub o_f_ext: Vec6,
    /// True normal force on the phantom, N.
    pub normal_force: f64,
    /// Latest force-plate sample.
    pub plate: PlateSample,
    /// Image contact state as the estimator sees it.
    pub image_contact: bool,
    /// The controller's full diagnostics.
    pub diag: contactus_core::controller::Diagnostics,
    /// The robot input handed to `Controller::step` this cycle (for replays and fixtures).
    pub input: RobotInput,
}

/// A frame delivered to the core, kept when the frame tap is on ([`Sim::set_frame_tap`]).
#[derive(Clone, Debug, PartialEq)]
pub struct TappedFrame {
    /// Acquisition time (the timestamp given to the frame processor), s.
    pub t_acq: f64,
    /// Cycle time at which it was delivered and processed, s.
    pub t_deliver: f64,
    /// Pixels, scan-line-major, `ROWS` x `LINES`.
    pub pixels: Vec<u8>,
    /// What the controller's frame processor made of it (`None` if it rejected the frame).
    pub measurement: Option<contactus_core::Measurement>,
}

/// The closed-loop simulation.
pub struct Sim {
    cfg: SimConfig,
    arm: SimArm,
    phantom: Phantom,
    sensor: WrenchSensor,
    plate: ForcePlate,
    synth: BModeSynth,
    stream: FrameStream,
    controller: Controller<SURFACE_CAPACITY>,
    processor: FrameProcessor,
    k: u64,
    frames_processed: u64,
    tap: Option<Vec<TappedFrame>>,
    indentation: Option<f64>,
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
    /// arc point, the surface registered with the controller.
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
        let mut controller = Controller::<SURFACE_CAPACITY>::new(&cfg.core).map_err(SimError::Core)?;
        let (n, h) = SURFACE_GRID;
        let half = (n as f64 - 1.0) / 2.0;
        for i in 0..n {
            for j in 0..n {
                let p = [low.x + (i as f64 - half) * h, low.y + (j as f64 - half) * h, cfg.phantom.z0];
                // The grid fits the capacity by construction (31^2 < 1024).
                let _ = controller.surface_mut().push(p);
            }
        }
        let processor = controller.frame_processor();
        Ok(Sim {
            phantom: Phantom::new(cfg.phantom, cfg.arm.mount),
            sensor: WrenchSensor::new(cfg.sensor, sub_seed(cfg.seed, 1)),
            plate: ForcePlate::new(cfg.plate, sub_seed(cfg.seed, 2)),
            synth: BModeSynth::new(cfg.bmode, sub_seed(cfg.seed, 3)),
            stream: FrameStream::new(cfg.frames, sub_seed(cfg.seed, 4), 0.0),
            cfg,
            arm,
            controller,
            processor,
            k: 0,
            frames_processed: 0,
            indentation: None,
            tap: None,
        })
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

    /// Frames processed by the core so far.
    #[must_use]
    pub fn frames_processed(&self) -> u64 {
        self.frames_processed
    }

    /// Frames lost by the stream so far.
    #[must_use]
    pub fn frames_lost(&self) -> u64 {
        self.stream.lost
    }

    /// Turns the frame tap on or off: while on, every delivered frame is kept (pixels, times,
    /// the controller's measurement) until [`Sim::take_frames`].
    pub fn set_frame_tap(&mut self, on: bool) {
        self.tap = if on { Some(self.tap.take().unwrap_or_default()) } else { None };
    }

    /// The frames kept by the tap since the last call (empty when the tap is off).
    pub fn take_frames(&mut self) -> Vec<TappedFrame> {
        self.tap.as_mut().map(std::mem::take).unwrap_or_default()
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

    /// One 1 kHz cycle under `reference`.
    pub fn step(&mut self, reference: &Reference) -> Record {
        let sensed = self.sense();
        for frame in sensed.frames {
            let mut measurement = None;
            // The frame side learns the loop's latest indentation (the Edges localizer's hint).
            self.processor.set_indentation(self.indentation);
            if let Ok(view) = FrameView::new(&frame.pixels, ROWS, LINES, Layout::ScanLineMajor)
                && let Ok(m) = self.processor.process(&view, frame.t_acq)
            {
                self.controller.accept(&m);
                self.frames_processed += 1;
                measurement = Some(m);
            }
            if let Some(tap) = self.tap.as_mut() {
                tap.push(TappedFrame {
                    t_acq: frame.t_acq,
                    t_deliver: sensed.t,
                    pixels: frame.pixels,
                    measurement,
                });
            }
        }
        let input = sensed.input;
        let StepOutput { tau, diag } = self.controller.step(&input, reference);
        self.indentation = diag.indentation;
        let record = Record {
            t: sensed.t,
            q: input.q,
            tau,
            o_p_e: input.o_p_e,
            o_p_low: self.lowest_point(),
            o_p_c: diag.o_p_c,
            theta: diag.theta,
            o_f_ext: input.o_f_ext,
            normal_force: sensed.normal_force,
            plate: self.plate.last(),
            image_contact: diag.estimate.contact,
            diag,
            input,
        };
        self.actuate(&tau);
        record
    }

    /// The sensing half of a cycle (steps 1–3 of the module docs): samples the phantom,
    /// renders and delivers frames, emulates `O_F_ext_hat_K` and the plate, and returns the
    /// robot input with the frames delivered this cycle. [`Sim::actuate`] ends the cycle.
    pub(crate) fn sense(&mut self) -> Sensed {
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

    /// The robot input of the current state with the given wrench reading.
    pub(crate) fn robot_input(&self, kin: &crate::arm::Kinematics, o_f_ext: Vec6) -> RobotInput {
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

    /// The actuation half of a cycle (step 5): integrates one period under `tau`.
    pub(crate) fn actuate(&mut self, tau: &Vec7) {
        let phantom = &self.phantom;
        self.arm.step(tau, |k| phantom.sample(k).wrench);
        self.k += 1;
    }

    /// The phantom surface points registered with the controller (O, m): the same set a
    /// controller driving [`crate::torque_arm::SimTorqueArm`] needs.
    #[must_use]
    pub fn surface_points(&self) -> &[[f64; 3]] {
        self.controller.surface().points()
    }

    /// Latest force-plate sample.
    #[must_use]
    pub fn plate(&self) -> PlateSample {
        self.plate.last()
    }
}

/// What the sensing half of a cycle produced.
pub(crate) struct Sensed {
    pub(crate) t: f64,
    pub(crate) input: RobotInput,
    pub(crate) frames: Vec<crate::bmode::Frame>,
    pub(crate) normal_force: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(seed: u64, seconds: f64) -> (Sim, Vec<Record>) {
        let mut sim = Sim::new(SimConfig::paper(seed)).expect("paper setup");
        let target = {
            let low = sim.lowest_point();
            Vec3::new(low.x, low.y, sim.surface_z() - 0.003)
        };
        // Hover at the start pose for 1 s (the tare needs more than 400 samples out of contact,
        // method.md §6), then ask for the point 3 mm below the surface.
        let hover = Reference::hold(sim.lowest_point(), sim.orientation());
        let reference = Reference::hold(target, sim.orientation());
        let n = (seconds / 0.001).round() as usize;
        let records = (0..n).map(|k| sim.step(if k < 1000 { &hover } else { &reference })).collect();
        (sim, records)
    }

    #[test]
    fn holding_3_mm_below_the_surface_presses_with_about_15_newtons() {
        // GIVEN the probe hovering 5 mm above the phantom for 1 s, then a desired contact point
        // 3 mm below its surface at theta = 0, WHEN the loop runs for 2.5 s more, THEN it
        // settles in contact, the lowest point near 3 mm deep and the independent plate
        // reading near the phantom's calibrated 15 N.
        let (sim, rec) = run(1, 3.5);
        let last = rec.last().expect("records");
        assert!(sim.frames_processed() > 20, "{}", sim.frames_processed());
        assert!(last.image_contact);
        let depth = sim.surface_z() - last.o_p_low.z;
        let plate: Vec<f64> = rec.iter().rev().take(500).map(|r| r.plate.force).collect();
        let mean = plate.iter().sum::<f64>() / plate.len() as f64;
        assert!((depth - 0.003).abs() < 0.0005, "depth {depth}");
        assert!((mean - 15.0).abs() < 1.5, "plate {mean}");
        // The tare took the posture bias out: a non-zero offset was set at contact onset.
        assert!(last.diag.tare_offset.fixed_rows::<3>(0).norm() > 0.5, "{:?}", last.diag.tare_offset);
        // Settled: the last half second moves less than 0.2 mm.
        let z: Vec<f64> = rec.iter().rev().take(500).map(|r| r.o_p_low.z).collect();
        let span = z.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - z.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(span < 0.0002, "z span {span}");
    }

    #[test]
    fn sub_stepping_has_converged_while_sliding_in_contact() {
        // GIVEN contact at 3 mm, WHEN the desired point sweeps along x at the paper's
        // 2.75 mm/s (friction is the stiffest term then), THEN the default 4 sub-steps give the
        // same path as 16: to 0.1 mm through the touch-down transient, to 20 um while sliding.
        let path = |substeps: u32| {
            let mut cfg = SimConfig::paper(3);
            cfg.arm.substeps = substeps;
            let mut sim = Sim::new(cfg).expect("paper setup");
            let low = sim.lowest_point();
            let r_d = sim.orientation();
            let (z0, mut out) = (sim.surface_z(), Vec::new());
            for k in 0..2200 {
                let t = k as f64 * 0.001;
                let x = low.x + 0.00275 * (t - 1.7).max(0.0);
                let p_d = if k < 1000 { low } else { Vec3::new(x, low.y, z0 - 0.003) };
                let mut reference = Reference::hold(p_d, r_d);
                if t > 1.7 {
                    reference.o_twist_d[0] = 0.00275;
                }
                out.push(sim.step(&reference).o_p_low);
            }
            out
        };
        let (a, b) = (path(4), path(16));
        let d: Vec<f64> = a.iter().zip(&b).map(|(p, q)| (p - q).norm()).collect();
        let worst = |r: std::ops::Range<usize>| d[r].iter().copied().fold(0.0, f64::max);
        // The touch-down transient (a few mm of motion) agrees to 0.1 mm, the sweep to 20 um.
        assert!(worst(0..1700) < 1e-4, "touch-down paths differ by {} m", worst(0..1700));
        assert!(worst(1700..2200) < 2e-5, "sliding paths differ by {} m", worst(1700..2200));
        // And the probe did slide.
        assert!(a[2199].x - a[1700].x > 0.0008, "{}", a[2199].x - a[1700].x);
    }

    #[test]
    fn the_frame_tap_keeps_every_delivered_frame_with_the_controllers_measurement() {
        // GIVEN the tap on, WHEN the loop runs 1.5 s (hover, then pressing), THEN every frame
        // the core processed is kept, in delivery order, and pressing shows in the images.
        let mut sim = Sim::new(SimConfig::paper(5)).expect("paper setup");
        sim.set_frame_tap(true);
        let low = sim.lowest_point();
        let press = Reference::hold(Vec3::new(low.x, low.y, sim.surface_z() - 0.003), sim.orientation());
        let hover = Reference::hold(low, sim.orientation());
        let mut frames = Vec::new();
        for k in 0..1500 {
            sim.step(if k < 1000 { &hover } else { &press });
            frames.extend(sim.take_frames());
        }
        assert_eq!(frames.iter().filter(|f| f.measurement.is_some()).count() as u64, sim.frames_processed());
        assert!(frames.windows(2).all(|w| w[0].t_deliver <= w[1].t_deliver && w[0].t_acq < w[1].t_acq));
        assert!(frames.iter().all(|f| f.pixels.len() == PIXELS && f.t_deliver > f.t_acq));
        assert!(frames.first().and_then(|f| f.measurement).is_some_and(|m| !m.contact));
        assert!(frames.last().and_then(|f| f.measurement).is_some_and(|m| m.contact));
        sim.set_frame_tap(false);
        sim.step(&press);
        assert!(sim.take_frames().is_empty());
    }

    #[test]
    fn the_same_seed_gives_bit_identical_telemetry() {
        let bits = |rec: &[Record]| -> Vec<u64> {
            rec.iter()
                .flat_map(|r| {
                    r.q.iter()
                        .chain(r.tau.iter())
                        .chain(r.o_p_c.iter())
                        .chain(r.o_f_ext.iter())
                        .chain([r.theta, r.normal_force, r.plate.force].iter())
                        .map(|v| v.to_bits())
                        .collect::<Vec<_>>()
                })
                .collect()
        };
        let (_, a) = run(7, 0.6);
        let (_, b) = run(7, 0.6);
        let (_, c) = run(8, 0.6);
        assert_eq!(bits(&a), bits(&b));
        assert_ne!(bits(&a), bits(&c));
    }
}
