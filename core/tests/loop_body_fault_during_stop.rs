//! Finding F1 of the `controller` fuzz target (fuzz/README.md): a core fault latched while
//! the loop body is ramping a stop to zero makes the torque sent jump.
//!
//! `LoopBody::cycle` sends the stop ramp (`StopRamp`, from the last torque sent) once a stop is
//! asked or the duration has passed, while the controller keeps running the law and its safety
//! layer keeps its own last output. When a fault latches during that ramp, the fault branch
//! wins and sends the controller's fault ramp, which starts from the controller's last output,
//! not from the torque actually sent: the command steps by up to `2 tau_max` in one cycle,
//! breaking the `dtau_max` rate limit and the "a fault ramps monotonically to zero" contract.
//!
//! Ignored until the loop body is fixed (production code is not changed with the finding); run
//! with `cargo test -p contactus-core --test loop_body_fault_during_stop -- --ignored`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use contactus_core::config::FR3_Q_READY;
use contactus_core::controller::{MeasurementQueue, Reference, RobotInput};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_core::{ArmState, Command, Controller, LoopBody, Params, Plan};

/// The probe 0.45 m above the base pointing down, the FR3 ready posture, a fixed full-rank
/// Jacobian and a light contact force (the fuzz target's nominal state).
fn arm(t: f64) -> ArmState {
    let mut j = Jac::zeros();
    for c in 0..7 {
        for r in 0..6 {
            j[(r, c)] = if r == c % 6 { 0.5 } else { 0.05 * (((r + 2 * c) % 5) as f64 - 2.0) };
        }
    }
    let input = RobotInput {
        t,
        q: Vec7::from_column_slice(&FR3_Q_READY),
        dq: Vec7::zeros(),
        o_p_e: Vec3::new(0.45, 0.0, 0.45),
        o_r_e: Mat3::from_diagonal(&Vec3::new(1.0, -1.0, -1.0)),
        j_e: j,
        o_f_ext: Vec6::new(0.0, 0.0, -5.0, 0.0, 0.0, 0.0),
        coriolis: Vec7::from_fn(|i, _| 0.01 * i as f64),
    };
    ArmState { input, success_rate: 1.0 }
}

#[test]
#[ignore = "finding F1 (fuzz/README.md): LoopBody sends a torque step when a fault latches during a stop ramp"]
fn a_fault_latched_during_a_stop_ramp_keeps_the_torque_sent_rate_limited_and_ramping_down() {
    // GIVEN the paper's parameters and a hold target about 15 cm from the probe, so that the
    // law saturates joint torques at their bounds
    let p = Params::paper();
    let ctrl: Controller<16> = Controller::new(&p).unwrap();
    let start = arm(1.0);
    let o_p_c = start.input.o_p_e - Vec3::new(0.0, 0.0, p.probe.radius);
    let reference = Reference::hold(o_p_c + Vec3::new(0.113, -0.057, -0.083), start.input.o_r_e);
    let mut body: LoopBody<16> = LoopBody::new(ctrl, Plan::Hold(reference), None, 10);
    let mut queue: MeasurementQueue = MeasurementQueue::new();
    let (_tx, mut rx) = queue.split();

    let mut prev = [0.0f64; 7];
    let check = |k: usize, tau: [f64; 7], prev: &mut [f64; 7], faulted: bool| {
        for j in 0..7 {
            let step = (tau[j] - prev[j]).abs();
            assert!(
                step <= p.safety.dtau_max + 1e-9,
                "cycle {k}: joint {j} stepped {} -> {} N m (dtau_max {})",
                prev[j],
                tau[j],
                p.safety.dtau_max
            );
            if faulted {
                assert!(tau[j].abs() <= prev[j].abs(), "cycle {k}: joint {j} grew in a fault");
            }
        }
        *prev = tau;
    };

    // WHEN it runs 300 cycles, is asked to stop (Ctrl-C) and ramps down for 40 cycles ...
    let mut k = 0;
    let mut t = 1.0;
    for _ in 0..340 {
        let c = body.cycle(&arm(t), &mut rx, k == 300);
        assert!(matches!(c.command, Command::Torques(_)), "cycle {k}: finished early");
        check(k, c.tau, &mut prev, false);
        k += 1;
        t += p.safety.period;
    }
    let peak = prev.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(peak > 40.0, "the law saturated ({peak} N m) and the ramp is still under way");

    // ... and then the robot sends a NaN joint position, which latches a fault
    let mut bad = arm(t);
    bad.input.q[5] = f64::NAN;
    let c = body.cycle(&bad, &mut rx, false);
    assert!(body.fault().is_some());

    // THEN the torque sent continues from the ramp: within the rate limit, never growing
    check(k, c.tau, &mut prev, true);
}
