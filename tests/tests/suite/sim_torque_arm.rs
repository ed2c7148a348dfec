//! The simulator behind the `TorqueArm` trait, driven by a callback around the core's loop
//! body with the frame side in the frame sink (the shape of `contactus run --robot sim`), gives
//! exactly what the single-threaded `SimLoop` gives — for both localizers, so the `Edges`
//! hint travels the same way on both paths.

use std::cell::Cell;

use contactus_core::config::Localizer;
use contactus_core::controller::MeasurementQueue;
use contactus_core::plan::{Phase, Protocol, Segment, SurfaceFrame};
use contactus_core::types::Vec3;
use contactus_core::{FrameView, Layout, LoopBody, Plan};
use contactus_fr3::{ArmState, Command, TorqueArm};
use contactus_sim::bmode::ROWS;
use contactus_sim::closed_loop::SimLoop;
use contactus_sim::phantom::LINES;
use contactus_sim::sim::{Sim, SimConfig};
use contactus_sim::torque_arm::SimTorqueArm;

const CYCLES: usize = 2500;

/// Hover 1 s at the start, then press 3 mm deep and roll 10 deg: contact, tare and a moving
/// contact point all happen within `CYCLES`.
fn plan(sim: &Sim) -> Plan {
    let low = sim.lowest_point();
    let gap = low.z - sim.surface_z();
    let frame = SurfaceFrame::aligned(Vec3::new(low.x, low.y, sim.surface_z()), sim.orientation());
    let down = Vec3::new(0.0, 0.0, -0.003);
    let segments = [
        Segment::hold(Phase::Hover, 1.0, Vec3::new(0.0, 0.0, gap), 0.0),
        Segment::hold(Phase::Settle, 0.8, down, 0.0),
        Segment {
            phase: Phase::Roll,
            duration: 1.0,
            p: [down, down],
            roll: [0.0, 10f64.to_radians()],
            shape: contactus_core::plan::Shape::Smooth,
        },
    ];
    Plan::Protocol { protocol: Protocol::new("press-roll", &segments).unwrap(), frame }
}

fn both_paths(localizer: Localizer) {
    let mut cfg = SimConfig::paper(11);
    cfg.core.image.localizer = localizer;
    let duration = Some((CYCLES - 1) as f64 * 1e-3);
    let mut reference = SimLoop::new(cfg, plan, duration).unwrap();
    let built_in: Vec<[f64; 7]> = (0..CYCLES).map(|_| reference.step(false).out.tau).collect();

    let mut queue = MeasurementQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let sim = Sim::new(cfg).unwrap();
    let ctrl = sim.controller().unwrap();
    let mut processor = ctrl.frame_processor();
    let mut body = Box::new(LoopBody::new(ctrl, plan(&sim), duration, 10));
    let indentation = Cell::new(None);
    let sink = |frame: contactus_sim::bmode::Frame| {
        let view = FrameView::new(&frame.pixels, ROWS, LINES, Layout::ScanLineMajor).unwrap();
        let _ = processor.hand_off(&view, frame.t_acq, indentation.get(), Some(&mut producer));
    };
    let mut arm = SimTorqueArm::new(cfg, sink, 10 * CYCLES as u64).unwrap();
    assert_eq!(arm.read_state().unwrap().input.t, 0.0);
    let mut sent = Vec::new();
    let summary = arm
        .run(&mut |a: &ArmState| {
            let out = body.cycle(a, &mut consumer, false);
            indentation.set(out.output.diag.indentation);
            sent.push(out.tau);
            out.command
        })
        .unwrap();
    assert!(summary.cycles >= CYCLES as u64 && summary.min_success_rate == 1.0);
    let same = built_in
        .iter()
        .zip(&sent)
        .take(CYCLES)
        .all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(same, "{localizer:?}: the two paths diverge");
    // The motion ended with the stop ramp: the last command sent was zero torque.
    assert_eq!(sent.last().copied(), Some([0.0; 7]));
    // It pressed: the plate still reads a contact force after the ramp down.
    assert!(arm.sim().plate().force > 5.0, "{}", arm.sim().plate().force);
    // The frame side had a hint to pass: the loop reported an indentation.
    assert!(indentation.get().is_some(), "no indentation from the loop");
}

#[test]
fn the_torque_arm_path_matches_the_single_threaded_loop_bit_for_bit_with_the_parabola() {
    both_paths(Localizer::Parabola);
}

#[test]
fn the_torque_arm_path_matches_the_single_threaded_loop_bit_for_bit_with_the_edges_hint() {
    both_paths(Localizer::Edges);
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

#[test]
fn pacing_at_a_speed_keeps_robot_time_behind_wall_time() {
    // 200 cycles (0.2 s of robot time) at 4x real time take at least 50 ms of wall time.
    let mut arm = SimTorqueArm::new(SimConfig::paper(13), |_| {}, 1000).unwrap();
    arm.set_speed(Some(4.0));
    let t0 = std::time::Instant::now();
    let mut k = 0;
    arm.run(&mut |_| {
        k += 1;
        if k >= 200 { Command::Finish } else { Command::Torques([0.0; 7]) }
    })
    .unwrap();
    assert!(t0.elapsed().as_secs_f64() >= 0.199 / 4.0, "{:?}", t0.elapsed());
}
