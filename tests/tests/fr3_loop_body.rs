//! The callback contract of the core's `LoopBody` on FR3 states: a stop ramps to zero within the rate limit and then
//! finishes; a core fault finishes once the core has ramped to zero; nothing allocates.

use contactus_core::controller::{MeasurementQueue, Reference};
use contactus_core::geometry::contact_pose;
use contactus_core::record::Measurement;
use contactus_core::{Controller, LoopBody, Params, Plan};
use contactus_fr3::fr3::IDENTITY_16;
use contactus_fr3::{ArmState, Command, robot_input};
use contactus_test_support::{CountingAlloc, counted};
use franka::{Model, RobotState};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn model() -> Model {
    Model::from_urdf(include_str!("../../robot/fr3.urdf")).expect("the committed URDF parses")
}

fn state(k: u64) -> RobotState {
    let mut s = RobotState {
        q: contactus_core::config::FR3_Q_READY,
        time: franka::Duration::from_millis(1000 + k),
        ..RobotState::default()
    };
    s.dq[0] = 0.01 * ((k as f64) * 0.01).sin();
    s.O_F_ext_hat_K[2] = -5.0;
    s
}

/// A reference 2 cm away from the start, so the law commands sizeable torques.
fn offset_reference(p: &Params, a: &ArmState) -> Reference {
    let (c, _) = contact_pose(&p.probe, &a.input.o_p_e, &a.input.o_r_e, 0.0);
    Reference::hold(c + contactus_core::types::Vec3::new(0.02, 0.0, -0.02), a.input.o_r_e)
}

#[test]
fn a_stop_ramps_the_torques_to_zero_within_the_rate_limit_and_then_finishes() {
    let (m, p) = (model(), Params::paper());
    let mut q: MeasurementQueue = MeasurementQueue::new();
    let (_tx, mut rx) = q.split();
    let first = ArmState { input: robot_input(&m, &state(0), &IDENTITY_16), success_rate: 1.0 };
    let reference = offset_reference(&p, &first);
    let ctrl: Controller<64> = Controller::new(&p).unwrap();
    let mut d = Box::new(LoopBody::new(ctrl, Plan::Hold(reference), Some(0.5), 10));
    let mut prev = [0.0; 7];
    let mut peak: f64 = 0.0;
    for k in 0..5000u64 {
        let a = ArmState { input: robot_input(&m, &state(k), &IDENTITY_16), success_rate: 1.0 };
        let c = d.cycle(&a, &mut rx, false);
        for (t, p0) in c.tau.iter().zip(&prev) {
            assert!((t - p0).abs() <= p.safety.dtau_max + 1e-12, "cycle {k}: step {p0} -> {t}");
        }
        peak = peak.max(c.tau.iter().fold(0.0, |m: f64, t| m.max(t.abs())));
        prev = c.tau;
        if c.command == Command::Finish {
            assert!(c.tau.iter().all(|t| *t == 0.0));
            assert!(c.elapsed >= 0.5, "finished after the duration");
            assert!(peak > 2.0, "the law did command torque ({peak} N m) before the ramp");
            assert!(d.fault().is_none());
            return;
        }
    }
    panic!("no Finish within 5 s after a 0.5 s duration");
}

#[test]
fn a_core_fault_finishes_once_the_core_has_ramped_to_zero_and_is_reported() {
    let (m, p) = (model(), Params::paper());
    let mut q: MeasurementQueue = MeasurementQueue::new();
    let (_tx, mut rx) = q.split();
    let first = ArmState { input: robot_input(&m, &state(0), &IDENTITY_16), success_rate: 1.0 };
    let reference = offset_reference(&p, &first);
    let ctrl: Controller<64> = Controller::new(&p).unwrap();
    let mut d = Box::new(LoopBody::new(ctrl, Plan::Hold(reference), None, 10));
    for k in 0..300 {
        let a = ArmState { input: robot_input(&m, &state(k), &IDENTITY_16), success_rate: 1.0 };
        assert!(matches!(d.cycle(&a, &mut rx, false).command, Command::Torques(_)));
    }
    let mut bad = ArmState { input: robot_input(&m, &state(300), &IDENTITY_16), success_rate: 1.0 };
    bad.input.dq[3] = f64::NAN;
    let mut n = 0;
    loop {
        let c = d.cycle(&bad, &mut rx, false);
        n += 1;
        if c.command == Command::Finish {
            break;
        }
        assert!(n < 200, "no Finish after a fault");
    }
    assert_eq!(d.fault(), Some(contactus_core::safety::Fault::NonFiniteInput));
}

#[test]
fn conversion_driver_and_core_step_allocate_nothing_over_ten_thousand_cycles() {
    let (m, p) = (model(), Params::paper());
    let mut ctrl: Controller<64> = Controller::new(&p).unwrap();
    for i in 0..50 {
        ctrl.surface_mut().push([0.4 + 0.01 * f64::from(i % 10), 0.01 * f64::from(i / 10), 0.45]).unwrap();
    }
    let mut q: MeasurementQueue = MeasurementQueue::new();
    let (mut tx, mut rx) = q.split();
    let states: Vec<RobotState> = (0..10_000).map(state).collect();
    let first = ArmState { input: robot_input(&m, &states[0], &IDENTITY_16), success_rate: 1.0 };
    let reference = offset_reference(&p, &first);
    let mut d = Box::new(LoopBody::new(ctrl, Plan::Hold(reference), Some(8.0), 10));
    let mut finished = false;
    let ((), n) = counted(|| {
        for (k, s) in states.iter().enumerate() {
            if k % 111 == 0 {
                let contact = k % 2 == 0;
                let _ = tx.enqueue(Measurement {
                    t: s.time.as_secs_f64(),
                    seq: k as u32,
                    peak: 3000.0,
                    contact,
                    loc: None,
                });
            }
            let a = ArmState { input: robot_input(&m, s, &IDENTITY_16), success_rate: 1.0 };
            finished |= d.cycle(&a, &mut rx, false).command == Command::Finish;
        }
    });
    assert_eq!(n, 0, "heap allocations in the callback body");
    assert!(finished, "the 8 s duration ended inside the 10 s of cycles");
}

#[test]
fn the_counter_sees_an_allocation() {
    let (v, n) = counted(|| std::hint::black_box(vec![1u8; 10]));
    drop(v);
    assert!(n >= 1);
}
