//! The simulator behind the `TorqueArm` trait runs the robot's callback body (LoopDriver +
//! core controller) and gives exactly what the built-in closed loop gives.

use contactus_core::controller::{MeasurementQueue, Reference};
use contactus_core::types::Vec3;
use contactus_core::{Controller, FrameView, Layout};
use contactus_fr3::{ArmState, Command, LoopDriver, TorqueArm};
use contactus_sim::bmode::ROWS;
use contactus_sim::phantom::LINES;
use contactus_sim::sim::{SURFACE_CAPACITY, Sim, SimConfig};
use contactus_sim::torque_arm::SimTorqueArm;

const HOVER: u64 = 1000;
const CYCLES: u64 = 2500;

fn references(sim: &Sim) -> (Reference, Reference) {
    let low = sim.lowest_point();
    let r = sim.orientation();
    (Reference::hold(low, r), Reference::hold(Vec3::new(low.x, low.y, sim.surface_z() - 0.003), r))
}

#[test]
fn the_robots_callback_body_against_the_sim_matches_the_built_in_loop_bit_for_bit() {
    // GIVEN the same seed, WHEN the built-in loop and the TorqueArm path (frames through a
    // frame processor and the lock-free hand-off, LoopDriver around a separate controller)
    // run the same hover-then-press task, THEN every torque agrees to the bit.
    let cfg = SimConfig::paper(11);
    let mut reference_sim = Sim::new(cfg).unwrap();
    let (hover, press) = references(&reference_sim);
    let built_in: Vec<[f64; 7]> =
        (0..CYCLES).map(|k| reference_sim.step(if k < HOVER { &hover } else { &press }).tau.into()).collect();

    let mut queue = MeasurementQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut ctrl: Controller<SURFACE_CAPACITY> = Controller::new(&reference_sim.config().core).unwrap();
    for p in reference_sim.surface_points() {
        ctrl.surface_mut().push(*p).unwrap();
    }
    let mut processor = ctrl.frame_processor();
    let sink = |frame: contactus_sim::bmode::Frame| {
        let view = FrameView::new(&frame.pixels, ROWS, LINES, Layout::ScanLineMajor).unwrap();
        if let Ok(m) = processor.process(&view, frame.t_acq) {
            producer.enqueue(m).unwrap();
        }
    };
    let mut arm = SimTorqueArm::new(cfg, sink, 10 * CYCLES).unwrap();
    let start = arm.read_state().unwrap();
    assert_eq!(start.input.t, 0.0);
    let mut driver = LoopDriver::new(&cfg.core, Some((CYCLES - 1) as f64 * 1e-3));
    let mut sent = Vec::new();
    let summary = arm
        .run(&mut |a: &ArmState| {
            let k = sent.len() as u64;
            let out =
                driver.cycle(a, &mut ctrl, if k < HOVER { &hover } else { &press }, &mut consumer, false);
            sent.push(out.tau);
            out.command
        })
        .unwrap();
    assert!(summary.cycles >= CYCLES && summary.min_success_rate == 1.0);
    let n = CYCLES as usize - 1;
    let same = built_in[..n]
        .iter()
        .zip(&sent[..n])
        .all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(same, "the two paths diverge");
    // The motion ended with the stop ramp: the last command sent was zero torque.
    assert_eq!(sent.last().copied(), Some([0.0; 7]));
    // And it pressed: the plate reads near the calibrated 15 N.
    assert!((arm.sim().plate().force - 15.0).abs() < 2.0, "{}", arm.sim().plate().force);
}

#[test]
fn a_non_finite_command_or_a_motion_that_never_finishes_is_an_error() {
    let cfg = SimConfig::paper(12);
    let mut arm = SimTorqueArm::new(cfg, |_| {}, 100).unwrap();
    let err = arm.run(&mut |_| Command::Torques([f64::NAN; 7])).unwrap_err();
    assert!(err.to_string().contains("non-finite"), "{err}");
    let err = arm.run(&mut |_| Command::Torques([0.0; 7])).unwrap_err();
    assert!(err.to_string().contains("budget"), "{err}");
    let summary = arm.run(&mut |_| Command::Finish).unwrap();
    assert_eq!(summary.cycles, 1);
}
