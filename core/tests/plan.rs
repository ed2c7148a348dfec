//! Task plans: the protocols' shapes against finite differences and their own definition, the
//! surface frame's conversions, and the limit check before motion.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::Reference;
use contactus_core::controller::RobotInput;
use contactus_core::plan::{
    DESCENT, HOVER, HOVER_HEIGHT, INDENTATION, Limits, Phase, Plan, PlanError, Protocol, ROLL_DURATION,
    SETTLE, SWEEP_LENGTH, SWEEP_SPEED, SurfaceFrame, Task, check_plan,
};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};

#[test]
fn the_scan_sweeps_50_mm_three_times_and_rolls_between_sweeps() {
    let p = Protocol::scan("scan-y", Vec3::y(), SWEEP_LENGTH / SWEEP_SPEED);
    let sweeps: Vec<_> = (0..3).flat_map(|i| p.intervals(Phase::Sweep(i)).collect::<Vec<_>>()).collect();
    assert_eq!(sweeps.len(), 3);
    let (t0, d) = sweeps[1];
    let a = p.setpoint(t0 + 1e-9);
    let b = p.setpoint(t0 + d - 1e-9);
    assert!(((b.s_p_d - a.s_p_d).y - 0.05).abs() < 1e-6);
    assert!((a.s_v_d.y - SWEEP_SPEED).abs() < 1e-12);
    assert!(a.roll.abs() < 1e-12);
    let last = p.setpoint(p.duration() - 1e-6);
    assert!((last.roll - 15f64.to_radians()).abs() < 1e-9);
    assert!((last.s_p_d.z + INDENTATION).abs() < 1e-12);
    assert!((p.setpoint(0.0).roll).abs() < 1e-12);
    assert_eq!(p.intervals(Phase::Transition(1)).count(), 3, "pause, roll, pause");
}

#[test]
fn the_rates_are_the_derivatives_of_the_positions_and_rolls() {
    let h = 1e-6;
    for p in [Protocol::rolling("static", 20.0), Protocol::scan("scan-x", Vec3::x(), 4.0)] {
        let mut t = 0.013;
        while t < p.duration() {
            let (a, b, c) = (p.setpoint(t - h), p.setpoint(t), p.setpoint(t + h));
            // Skip the kinks at segment boundaries.
            if a.phase == c.phase && (c.roll_rate - a.roll_rate).abs() < 1e-3 {
                let fd = (c.roll - a.roll) / (2.0 * h);
                assert!(
                    (fd - b.roll_rate).abs() < 1e-5,
                    "{} t {t}: roll rate {fd} vs {}",
                    p.name,
                    b.roll_rate
                );
                let fv = (c.s_p_d - a.s_p_d) / (2.0 * h);
                assert!((fv - b.s_v_d).norm() < 1e-5, "{} t {t}: {fv:?} vs {:?}", p.name, b.s_v_d);
            }
            t += 0.0371;
        }
    }
}

#[test]
fn the_rolling_protocol_touches_down_then_rolls_fifteen_degrees() {
    let p = Protocol::rolling("static", 20.0);
    assert_eq!(p.setpoint(0.5).phase, Phase::Hover);
    assert!((p.setpoint(HOVER + DESCENT + 0.1).s_p_d.z + INDENTATION).abs() < 1e-15);
    let roll_start = HOVER + DESCENT + SETTLE;
    let peak = p.setpoint(roll_start + 2.5).roll;
    assert!((peak - 15f64.to_radians()).abs() < 1e-12, "{peak}");
    // Held at the end afterwards.
    assert_eq!(p.setpoint(p.duration() + 5.0).s_p_d, p.setpoint(p.duration()).s_p_d);
    assert!(Protocol::new("too-long", &[p.segments[0]; 17]).is_none());
}

#[test]
fn the_surface_frame_converts_points_both_ways_and_reads_the_roll() {
    let r0 = Mat3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let s = SurfaceFrame::aligned(Vec3::new(0.5, 0.1, 0.3), r0);
    let p = Vec3::new(0.01, -0.02, 0.03);
    assert!((s.s_from_o(&s.o_from_s(&p)) - p).norm() < 1e-15);
    // z is up and x is E's x made horizontal.
    assert_eq!(s.o_r_s.column(2).into_owned(), Vec3::z());
    assert!((s.o_r_s.column(0).into_owned() - Vec3::y()).norm() < 1e-15);
    let r = contactus_core::geometry::rot_x(0.2);
    assert!((s.roll_of(&(r0 * r)) - 0.2).abs() < 1e-12);
}

fn start(o_p_e: Vec3) -> RobotInput {
    RobotInput {
        t: 0.0,
        q: Vec7::zeros(),
        dq: Vec7::zeros(),
        o_p_e,
        o_r_e: Mat3::identity(),
        j_e: Jac::zeros(),
        o_f_ext: Vec6::zeros(),
        coriolis: Vec7::zeros(),
    }
}

#[test]
fn a_plan_is_checked_against_the_workspace_box_and_the_speed_limit_before_motion() {
    let l = Limits::default();
    let s = start(Vec3::new(0.5, 0.0, 0.4));
    let hold = Plan::Hold(Reference::hold(Vec3::new(0.5, 0.0, 0.35), Mat3::identity()));
    assert_eq!(check_plan(&l, &s, &hold, 10.0), Ok(()));
    let frame = SurfaceFrame::aligned(Vec3::new(0.5, 0.0, 0.3), Mat3::identity());
    // A scan along x at 2.75 mm/s stays within 0.05 m/s and the box.
    let scan = Plan::Protocol { protocol: Protocol::scan("scan-x", Vec3::x(), 18.0), frame };
    assert_eq!(check_plan(&l, &s, &scan, 1e9), Ok(()));
    // The same frame 0.35 m further in +x leaves the box (x up to 0.85 m) during the sweeps.
    let far = SurfaceFrame::aligned(Vec3::new(0.82, 0.0, 0.3), Mat3::identity());
    let out = Plan::Protocol { protocol: Protocol::scan("scan-x", Vec3::x(), 18.0), frame: far };
    let e = check_plan(&l, &s, &out, 1e9).unwrap_err();
    assert!(matches!(e, PlanError::TargetOutside { t, o_p_d } if t > 5.0 && o_p_d[0] > 0.85), "{e:?}");
    assert!(e.to_string().contains("outside the workspace box"), "{e}");
    // A slower speed limit than the sweep is refused, naming the time.
    let slow = Limits { max_speed: 0.002, ..l };
    let e = check_plan(&slow, &s, &scan, 1e9).unwrap_err();
    assert!(matches!(e, PlanError::TooFast { speed, .. } if speed > 0.002), "{e:?}");
    // A start outside the box, or not finite, is refused before anything else.
    for bad in [Vec3::new(0.5, 0.0, 1.5), Vec3::new(f64::NAN, 0.0, 0.4)] {
        assert!(matches!(check_plan(&l, &start(bad), &hold, 1.0), Err(PlanError::StartOutside { .. })));
    }
}

#[test]
fn each_task_becomes_its_plan_from_the_start_pose() {
    let probe = contactus_core::Params::default().probe;
    // A start pose turned 90 deg about z, so that E's axes differ from O's.
    let r0 = Mat3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let s = RobotInput { o_r_e: r0, ..start(Vec3::new(0.45, 0.05, 0.35)) };
    let origin = Vec3::new(0.45, 0.05, 0.2);
    // The hold keeps the arc point at theta_C = 0, E's origin + R (e_c_p + r z_E), and R.
    let arc = s.o_p_e + r0 * (Vec3::from(probe.e_c_p) + Vec3::z() * probe.radius);
    let Plan::Hold(r) = Plan::for_task(Task::Hold, &probe, &s, origin) else { panic!("hold is not a hold") };
    assert!((r.o_p_d - arc).norm() < 1e-15, "{:?} vs {arc:?}", r.o_p_d);
    assert_eq!(r.o_r_d, r0);
    assert_eq!(r.o_twist_d, Vec6::zeros());
    for task in [Task::Approach, Task::Localize, Task::Static, Task::Scan] {
        let plan = Plan::for_task(task, &probe, &s, origin);
        let Plan::Protocol { protocol, frame } = &plan else { panic!("{task:?} is not a protocol") };
        // The surface frame sits at the origin, aligned with the start pose.
        assert_eq!(*frame, SurfaceFrame::aligned(origin, r0), "{task:?}");
        let phases: Vec<Phase> = (0..(protocol.duration() * 10.0) as usize)
            .map(|k| protocol.setpoint(k as f64 / 10.0).phase)
            .collect();
        // Every protocol starts hovering HOVER_HEIGHT above the surface.
        let (r, phase) = plan.at(0.0);
        assert_eq!(phase, Phase::Hover, "{task:?}");
        assert!((frame.s_from_o(&r.o_p_d).z - HOVER_HEIGHT).abs() < 1e-12, "{task:?}");
        let rolls = phases.contains(&Phase::Roll);
        let sweeps = phases.iter().filter(|p| matches!(p, Phase::Sweep(_))).count();
        match task {
            Task::Approach => {
                assert!(!rolls && sweeps == 0 && protocol.duration() == HOVER + DESCENT + SETTLE)
            }
            Task::Localize | Task::Static => {
                assert!(rolls && sweeps == 0);
                assert!((protocol.duration() - (HOVER + DESCENT + SETTLE + ROLL_DURATION)).abs() < 1e-12);
            }
            Task::Scan => {
                assert!(!rolls);
                // Three sweeps of SWEEP_LENGTH at SWEEP_SPEED, sampled every 0.1 s.
                let expected = 3.0 * SWEEP_LENGTH / SWEEP_SPEED * 10.0;
                assert!((sweeps as f64 - expected).abs() <= 3.0, "{sweeps} samples in sweeps");
            }
            Task::Hold => unreachable!(),
        }
    }
    assert_eq!(Task::ALL.map(Task::name), ["hold", "approach", "localize", "static", "scan"]);
}
