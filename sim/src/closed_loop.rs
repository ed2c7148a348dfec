//! The simulator running the robot's loop body, in one thread and deterministically: the
//! executor of every experiment, the demo and the fixtures.
//!
//! One cycle, the same path `contactus run` takes on the FR3 (only the threads differ):
//!
//! ```text
//! sensed = sim.sense()                         phantom, frames, O_F_ext_hat_K, plate
//! frame side, per delivered frame:             FrameProcessor::hand_off(frame, t_acq,
//!                                                  loop's latest indentation, queue)
//! out = body.cycle(ArmState, queue, stop)      contactus_core::LoopBody (plan, controller,
//!                                                  stop ramp, fault, telemetry record)
//! sim.actuate(out.tau)                         one period of arm dynamics
//! ```
//!
//! On the robot the frame side runs on the probe thread and a frame reaches the queue some
//! time after its delivery; here it is queued in the cycle it is delivered, so a seed fixes a
//! run bit for bit.

use contactus_core::controller::{Diagnostics, MeasurementQueue};
use contactus_core::plan::{Phase, Protocol, Segment, SurfaceFrame};
use contactus_core::types::{Mat3, Vec3, Vec6, Vec7};
use contactus_core::{
    ArmState, Command, CycleOut, FrameProcessor, FrameView, Layout, LoopBody, Measurement, Plan, RobotInput,
};

use crate::bmode::ROWS;
use crate::phantom::LINES;
use crate::sensing::PlateSample;
use crate::sim::{SURFACE_CAPACITY, Sim, SimConfig, SimError};

/// A frame delivered to the frame side, kept when the frame tap is on ([`SimLoop::set_frame_tap`]).
#[derive(Clone, Debug, PartialEq)]
pub struct TappedFrame {
    /// Acquisition time (the timestamp given to the frame processor), s.
    pub t_acq: f64,
    /// Cycle time at which it was delivered and processed, s.
    pub t_deliver: f64,
    /// Pixels, scan-line-major, `ROWS` x `LINES`.
    pub pixels: Vec<u8>,
    /// What the frame processor made of it (`None` if it rejected the frame).
    pub measurement: Option<Measurement>,
}

/// One cycle: what the loop body did and what only the simulator knows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimCycle {
    /// Robot time, s.
    pub t: f64,
    /// The loop body's output.
    pub out: CycleOut,
    /// The robot input handed to the loop body.
    pub input: RobotInput,
    /// True lowest arc point (geometric reference), O, m.
    pub o_p_low: Vec3,
    /// True normal force on the phantom, N.
    pub normal_force: f64,
    /// Latest force-plate sample.
    pub plate: PlateSample,
}

impl SimCycle {
    /// The controller's diagnostics of the cycle.
    #[must_use]
    pub fn diag(&self) -> &Diagnostics {
        &self.out.output.diag
    }

    /// The emulated `O_F_ext_hat_K` of the cycle, N and N m.
    #[must_use]
    pub fn o_f_ext(&self) -> Vec6 {
        self.input.o_f_ext
    }
}

/// The simulator under the robot's loop body.
pub struct SimLoop {
    sim: Sim,
    body: Box<LoopBody<SURFACE_CAPACITY>>,
    processor: FrameProcessor,
    queue: Box<MeasurementQueue>,
    indentation: Option<f64>,
    frames_processed: u64,
    tap: Option<Vec<TappedFrame>>,
    finished: bool,
}

impl std::fmt::Debug for SimLoop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimLoop")
            .field("sim", &self.sim)
            .field("cycles", &self.body.cycles())
            .finish_non_exhaustive()
    }
}

impl SimLoop {
    /// A run of `cfg` executing the plan that `plan` builds from the fresh simulation (its
    /// surface height, lowest point and orientation), for `duration` s of robot time (`None`:
    /// the plan's own). The controller gets the phantom's surface grid.
    ///
    /// # Errors
    /// [`SimError`] if the arm or the core rejects its parameters.
    pub fn new(
        cfg: SimConfig,
        plan: impl FnOnce(&Sim) -> Plan,
        duration: Option<f64>,
    ) -> Result<Self, SimError> {
        let sim = Sim::new(cfg)?;
        let ctrl = sim.controller()?;
        let processor = ctrl.frame_processor();
        let plan = plan(&sim);
        let body = Box::new(LoopBody::new(ctrl, plan, duration, 1));
        Ok(Self {
            sim,
            body,
            processor,
            queue: Box::new(MeasurementQueue::new()),
            indentation: None,
            frames_processed: 0,
            tap: None,
            finished: false,
        })
    }

    /// The simulation.
    #[must_use]
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The loop body.
    #[must_use]
    pub fn body(&self) -> &LoopBody<SURFACE_CAPACITY> {
        &self.body
    }

    /// Frames the frame processor accepted so far.
    #[must_use]
    pub fn frames_processed(&self) -> u64 {
        self.frames_processed
    }

    /// The loop body returned [`Command::Finish`].
    #[must_use]
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Turns the frame tap on or off: while on, every delivered frame is kept (pixels, times,
    /// the frame processor's measurement) until [`SimLoop::take_frames`].
    pub fn set_frame_tap(&mut self, on: bool) {
        self.tap = if on { Some(self.tap.take().unwrap_or_default()) } else { None };
    }

    /// The frames kept by the tap since the last call (empty when the tap is off).
    pub fn take_frames(&mut self) -> Vec<TappedFrame> {
        self.tap.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// One 1 kHz cycle (see the module docs); `stop` asks the loop body to ramp down and
    /// finish. After a [`Command::Finish`] the arm gets zero torques.
    pub fn step(&mut self, stop: bool) -> SimCycle {
        let sensed = self.sim.sense();
        let (mut producer, mut consumer) = self.queue.split();
        for frame in sensed.frames {
            let view = FrameView::new(&frame.pixels, ROWS, LINES, Layout::ScanLineMajor);
            let m = view
                .and_then(|v| self.processor.hand_off(&v, frame.t_acq, self.indentation, Some(&mut producer)))
                .ok()
                .map(|(m, _)| m);
            self.frames_processed += u64::from(m.is_some());
            if let Some(tap) = self.tap.as_mut() {
                tap.push(TappedFrame {
                    t_acq: frame.t_acq,
                    t_deliver: sensed.t,
                    pixels: frame.pixels,
                    measurement: m,
                });
            }
        }
        let out = self.body.cycle(&ArmState { input: sensed.input, success_rate: 1.0 }, &mut consumer, stop);
        self.indentation = out.output.diag.indentation;
        let cycle = SimCycle {
            t: sensed.t,
            out,
            input: sensed.input,
            o_p_low: self.sim.lowest_point(),
            normal_force: sensed.normal_force,
            plate: self.sim.plate(),
        };
        self.finished |= out.command == Command::Finish;
        self.sim.actuate(&if self.finished { Vec7::zeros() } else { Vec7::from(out.tau) });
        cycle
    }
}

/// A surface frame with the axes of O, at the phantom surface under the start's lowest arc
/// point, with the start orientation as zero roll.
#[must_use]
pub fn o_aligned_frame(sim: &Sim) -> SurfaceFrame {
    let low = sim.lowest_point();
    SurfaceFrame {
        o_origin: Vec3::new(low.x, low.y, sim.surface_z()),
        o_r_s: Mat3::identity(),
        o_r_e0: sim.orientation(),
    }
}

/// Hover at the start pose for 1 s (the tare needs more than 400 samples out of contact,
/// method.md §6), then hold the point `depth` m below the surface under it; `then` segments
/// follow after 0.7 s of holding (without any, the hold lasts as long as the run). At most
/// `MAX_SEGMENTS - 2` segments of `then` are used.
#[must_use]
pub fn press_plan(sim: &Sim, depth: f64, then: &[Segment]) -> Plan {
    let gap = sim.lowest_point().z - sim.surface_z();
    let hold = if then.is_empty() { 1e9 } else { 0.7 };
    let mut protocol = Protocol::rolling("press", 0.0);
    protocol.segments.clear();
    for s in [
        Segment::hold(Phase::Hover, 1.0, Vec3::new(0.0, 0.0, gap), 0.0),
        Segment::hold(Phase::Settle, hold, Vec3::new(0.0, 0.0, -depth), 0.0),
    ]
    .iter()
    .chain(then)
    {
        // A full protocol drops the rest (documented above).
        let _ = protocol.segments.push(*s);
    }
    Plan::Protocol { protocol, frame: o_aligned_frame(sim) }
}

#[cfg(test)]
mod tests {
    use contactus_core::plan::Shape;

    use super::*;

    fn run(seed: u64, seconds: f64) -> (SimLoop, Vec<SimCycle>) {
        let mut sl = SimLoop::new(SimConfig::paper(seed), |s| press_plan(s, 0.003, &[]), Some(1e9))
            .expect("paper setup");
        let n = (seconds / 0.001).round() as usize;
        let cycles = (0..n).map(|_| sl.step(false)).collect();
        (sl, cycles)
    }

    #[test]
    fn holding_3_mm_below_the_surface_presses_with_about_15_newtons() {
        // GIVEN the probe hovering 5 mm above the phantom for 1 s, then a desired contact point
        // 3 mm below its surface at theta = 0, WHEN the loop runs for 2.5 s more, THEN it
        // settles in contact, the lowest point near 3 mm deep and the independent plate
        // reading near the phantom's calibrated 15 N.
        let (sl, rec) = run(1, 3.5);
        let last = rec.last().expect("records");
        assert!(sl.frames_processed() > 20, "{}", sl.frames_processed());
        assert!(last.diag().estimate.contact);
        let depth = sl.sim().surface_z() - last.o_p_low.z;
        let plate: Vec<f64> = rec.iter().rev().take(500).map(|r| r.plate.force).collect();
        let mean = plate.iter().sum::<f64>() / plate.len() as f64;
        assert!((depth - 0.003).abs() < 0.0005, "depth {depth}");
        assert!((mean - 15.0).abs() < 1.5, "plate {mean}");
        // The tare took the posture bias out: a non-zero offset was set at contact onset.
        assert!(last.diag().tare_offset.fixed_rows::<3>(0).norm() > 0.5, "{:?}", last.diag().tare_offset);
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
            let down = Vec3::new(0.0, 0.0, -0.003);
            let slide = Segment {
                phase: Phase::Sweep(0),
                duration: 0.5,
                p: [down, down + Vec3::new(0.00275 * 0.5, 0.0, 0.0)],
                roll: [0.0; 2],
                shape: Shape::Linear,
            };
            let mut sl =
                SimLoop::new(cfg, |s| press_plan(s, 0.003, &[slide]), Some(1e9)).expect("paper setup");
            (0..2200).map(|_| sl.step(false).o_p_low).collect::<Vec<_>>()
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
    fn the_frame_tap_keeps_every_delivered_frame_with_the_frame_sides_measurement() {
        // GIVEN the tap on, WHEN the loop runs 1.5 s (hover, then pressing), THEN every frame
        // the frame side processed is kept, in delivery order, and pressing shows in the images.
        let mut sl =
            SimLoop::new(SimConfig::paper(5), |s| press_plan(s, 0.003, &[]), Some(1e9)).expect("paper setup");
        sl.set_frame_tap(true);
        let mut frames = Vec::new();
        for _ in 0..1500 {
            sl.step(false);
            frames.extend(sl.take_frames());
        }
        assert_eq!(frames.iter().filter(|f| f.measurement.is_some()).count() as u64, sl.frames_processed());
        assert!(frames.windows(2).all(|w| w[0].t_deliver <= w[1].t_deliver && w[0].t_acq < w[1].t_acq));
        assert!(frames.iter().all(|f| f.pixels.len() == crate::bmode::PIXELS && f.t_deliver > f.t_acq));
        assert!(frames.first().and_then(|f| f.measurement).is_some_and(|m| !m.contact));
        assert!(frames.last().and_then(|f| f.measurement).is_some_and(|m| m.contact));
        sl.set_frame_tap(false);
        sl.step(false);
        assert!(sl.take_frames().is_empty());
    }

    #[test]
    fn every_measurement_reaches_the_controller_through_the_queue() {
        // The loop's count of accepted measurements equals the frames the frame side queued.
        let (sl, rec) = run(2, 2.0);
        assert_eq!(u64::from(rec.last().expect("records").diag().measurements), sl.frames_processed());
    }

    #[test]
    fn a_stop_ramps_to_zero_and_then_the_arm_gets_zero_torque() {
        let (mut sl, _) = run(4, 2.5);
        let mut n = 0;
        while !sl.finished() {
            let c = sl.step(true);
            assert!(n < 500, "no finish");
            n += 1;
            if c.out.command == Command::Finish {
                assert_eq!(c.out.tau, [0.0; 7]);
            }
        }
        assert!(n > 1, "the ramp took more than one cycle from a pressing torque");
    }

    #[test]
    fn the_same_seed_gives_bit_identical_telemetry() {
        let bits = |rec: &[SimCycle]| -> Vec<u64> {
            rec.iter()
                .flat_map(|r| {
                    r.input
                        .q
                        .iter()
                        .chain(r.out.tau.iter())
                        .chain(r.diag().o_p_c.iter())
                        .chain(r.input.o_f_ext.iter())
                        .chain([r.diag().theta, r.normal_force, r.plate.force].iter())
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
