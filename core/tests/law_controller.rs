//! The impedance law against a literal second formulation, the null-space term's task
//! neutrality, the potential contact point against nalgebra's eigen-solver, and the
//! controller's fault behaviour.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::config::{Mode, Params};
use contactus_core::controller::{Reference, RobotInput};
use contactus_core::geometry::{contact_pose, rot_x};
use contactus_core::law::{Gains, LawInput, impedance, nullspace_torque};
use contactus_core::safety::Fault;
use contactus_core::surface::{Surface, sym3_eigen};
use contactus_core::types::{Jac, Mat3, Mat6, Vec3, Vec6, Vec7};
use contactus_core::{Controller, Params as P};
use nalgebra::SymmetricEigen;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(7)
}

fn rv3(r: &mut ChaCha8Rng, s: f64) -> Vec3 {
    Vec3::new(r.random_range(-s..s), r.random_range(-s..s), r.random_range(-s..s))
}

fn axis_angle(w: &Vec3) -> Mat3 {
    nalgebra::Rotation3::new(*w).into_inner()
}

#[test]
fn law_matches_a_literal_transcription_of_c1_to_c8() {
    let mut r = rng();
    let mut params = Params::paper().law;
    params.nullspace_stiffness = 0.0;
    let gains = Gains::new(&params);
    for _ in 0..300 {
        let probe = Params::paper().probe;
        let o_p_e = rv3(&mut r, 0.5);
        let o_r_e = axis_angle(&rv3(&mut r, 1.5));
        let theta = r.random_range(-0.4..0.4);
        let theta_dot = r.random_range(-1.0..1.0);
        let (o_p_c, _) = contact_pose(&probe, &o_p_e, &o_r_e, theta);
        let j_e = Jac::from_fn(|_, _| r.random_range(-1.0..1.0));
        let dq = Vec7::from_fn(|_, _| r.random_range(-1.0..1.0));
        let q = Vec7::zeros();
        let cor = Vec7::from_fn(|_, _| r.random_range(-1.0..1.0));
        let o_p_d = o_p_c + rv3(&mut r, 0.01);
        let o_r_d = axis_angle(&rv3(&mut r, 0.3)) * o_r_e;
        let twist_d = Vec6::from_fn(|_, _| r.random_range(-0.1..0.1));
        let f_e = Vec6::from_fn(|_, _| r.random_range(-10.0..10.0));
        let o_v_theta = o_r_e * (Vec3::x() * theta_dot).cross(&(rot_x(theta) * Vec3::z() * probe.radius));
        let out = impedance(
            &gains,
            &LawInput {
                o_p_e: &o_p_e,
                o_r_e: &o_r_e,
                o_p_c: &o_p_c,
                o_v_theta: &o_v_theta,
                j_e: &j_e,
                q: &q,
                dq: &dq,
                coriolis: &cor,
                o_p_d: &o_p_d,
                o_r_d: &o_r_d,
                o_twist_d: &twist_d,
                o_f_e: &f_e,
            },
        );
        // Literal: 6x6 shift matrix, nalgebra's own rotation log, diagonal matrices.
        let r_ec = o_p_c - o_p_e;
        let mut t = Mat6::identity();
        let sk = r_ec.cross_matrix();
        t.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-sk));
        let j_c = t * j_e;
        let x_r = nalgebra::Rotation3::from_matrix_unchecked(o_r_d * o_r_e.transpose()).scaled_axis();
        let x = Vec6::new(o_p_d.x - o_p_c.x, o_p_d.y - o_p_c.y, o_p_d.z - o_p_c.z, x_r.x, x_r.y, x_r.z);
        let v_task = j_c * dq + Vec6::new(o_v_theta.x, o_v_theta.y, o_v_theta.z, 0.0, 0.0, 0.0);
        let k = Mat6::from_diagonal(&Vec6::from(params.stiffness));
        let d = Mat6::from_diagonal(&Vec6::from(params.stiffness).map(|k| 2.0 * k.sqrt()));
        let f = f_e.fixed_rows::<3>(0).into_owned();
        let m = f_e.fixed_rows::<3>(3).into_owned() - r_ec.cross(&f);
        let f_ext = Vec6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        let f_cmd = k * x + d * (twist_d - v_task) + f_ext;
        let tau = j_c.transpose() * f_cmd + cor;
        assert!((out.tau - tau).norm() < 1e-9 * (1.0 + tau.norm()), "{:?} vs {:?}", out.tau, tau);
    }
}

#[test]
fn the_posture_term_produces_no_task_space_wrench() {
    let mut r = rng();
    let gains = Gains::new(&Params::paper().law);
    for _ in 0..300 {
        let j = Jac::from_fn(|_, _| r.random_range(-1.0..1.0));
        let q = Vec7::from_fn(|_, _| r.random_range(-2.0..2.0));
        let dq = Vec7::from_fn(|_, _| r.random_range(-1.0..1.0));
        let tau = nullspace_torque(&j, &q, &dq, &gains);
        assert!(tau.norm() > 1e-3, "the term is active");
        // The task-space wrench of a joint torque through the pseudo-inverse: (J J^T)^-1 J tau.
        let jjt = j * j.transpose();
        let wrench = jjt.try_inverse().unwrap() * (j * tau);
        assert!(wrench.norm() < 1e-9 * tau.norm().max(1.0), "leak {}", wrench.norm());
    }
    // A singular arm gets no posture term.
    let mut j = Jac::zeros();
    j[(0, 0)] = 1.0;
    assert_eq!(nullspace_torque(&j, &Vec7::zeros(), &Vec7::zeros(), &gains), Vec7::zeros());
}

#[test]
fn closed_form_3x3_eigen_matches_nalgebra() {
    let mut r = rng();
    for _ in 0..2000 {
        let a = nalgebra::Matrix3::from_fn(|_, _| r.random_range(-1.0..1.0));
        let s = a * a.transpose();
        let (vals, vecs) = sym3_eigen(&s);
        let mut reference: Vec<f64> = SymmetricEigen::new(s).eigenvalues.iter().copied().collect();
        reference.sort_by(f64::total_cmp);
        for i in 0..3 {
            assert!((vals[i] - reference[i]).abs() < 1e-9, "{vals:?} vs {reference:?}");
        }
        // Eigenvectors: A v = l v for the well separated smallest one.
        if reference[1] - reference[0] > 1e-3 {
            let v = vecs.column(0);
            assert!((s * v - v * vals[0]).norm() < 1e-7);
            assert!((v.norm() - 1.0).abs() < 1e-12);
        }
    }
}

fn plane_surface(normal: Vec3, offset: f64) -> Surface<400> {
    let n = normal.normalize();
    let u = n.cross(&Vec3::new(0.3, 0.5, 0.7)).normalize();
    let v = n.cross(&u);
    let mut s = Surface::new();
    for i in 0..20 {
        for j in 0..20 {
            let p = n * offset + u * ((i as f64 - 9.5) * 0.005) + v * ((j as f64 - 9.5) * 0.005);
            s.push(p.into()).unwrap();
        }
    }
    s
}

#[test]
fn potential_contact_point_is_the_lowest_arc_point_above_a_plane() {
    let span = 48f64.to_radians();
    let s = plane_surface(Vec3::z(), 0.0);
    let c_p = Vec3::new(0.001, 0.002, 0.08);
    for roll in [-0.3, -0.1, 0.0, 0.2, 0.35] {
        // Probe pointing down (E's z axis along -z_O), rolled about x_E.
        let o_r_e = rot_x(std::f64::consts::PI) * rot_x(roll);
        let pc = s.potential_contact(&c_p, &o_r_e, 10, span).unwrap();
        // The arc point nearest the plane is at theta = -roll (clamped to the span).
        let expected = (-roll).clamp(-span / 2.0, span / 2.0);
        assert!((pc.theta - expected).abs() < 1e-9, "roll {roll}: {} vs {expected}", pc.theta);
        assert!((pc.distance - 0.08).abs() < 1e-12);
        assert!((pc.o_n_s - Vec3::z()).norm() < 1e-9);
        assert!((pc.o_p_pi - Vec3::new(0.001, 0.002, 0.0)).norm() < 1e-12);
    }
}

#[test]
fn degenerate_surfaces_give_defined_results() {
    let span = 48f64.to_radians();
    let c_p = Vec3::new(0.0, 0.0, 0.05);
    let down = rot_x(std::f64::consts::PI);
    let mut s: Surface<16> = Surface::new();
    assert!(s.potential_contact(&c_p, &down, 10, span).is_none(), "no points");
    s.push([0.0, 0.0, 0.0]).unwrap();
    s.push([0.01, 0.0, 0.0]).unwrap();
    assert!(s.potential_contact(&c_p, &down, 10, span).is_none(), "two points");
    // Collinear: a line along x under the probe: p_Pi is the nearest point of the line.
    s.push([0.02, 0.0, 0.0]).unwrap();
    let pc = s.potential_contact(&c_p, &down, 10, span).unwrap();
    assert!((pc.o_p_pi - Vec3::zeros()).norm() < 1e-12 && pc.theta.abs() < 1e-12);
    // Coincident points.
    let mut c: Surface<16> = Surface::new();
    for _ in 0..5 {
        c.push([0.0, 0.01, 0.0]).unwrap();
    }
    let pc = c.potential_contact(&c_p, &down, 10, span).unwrap();
    assert!((pc.o_p_pi - Vec3::new(0.0, 0.01, 0.0)).norm() < 1e-12 && pc.theta.is_finite());
    // Probe centre on the plane.
    let s = plane_surface(Vec3::z(), 0.0);
    assert!(s.potential_contact(&Vec3::zeros(), &down, 10, span).is_none());
    // Tissue normal along x_E: the arc centre.
    let sideways =
        nalgebra::Rotation3::from_axis_angle(&Vec3::y_axis(), std::f64::consts::FRAC_PI_2).into_inner();
    let pc = s.potential_contact(&c_p, &sideways, 10, span).unwrap();
    assert_eq!(pc.theta, 0.0);
    // A full set hands the point back.
    let mut full: Surface<1> = Surface::new();
    full.push([0.0; 3]).unwrap();
    assert_eq!(full.push([1.0, 2.0, 3.0]), Err([1.0, 2.0, 3.0]));
}

fn input(t: f64) -> RobotInput {
    RobotInput {
        t,
        q: Vec7::from(contactus_core::config::FR3_Q_READY),
        dq: Vec7::zeros(),
        o_p_e: Vec3::new(0.3, 0.0, 0.5),
        o_r_e: rot_x(std::f64::consts::PI),
        j_e: Jac::from_fn(|r, c| if r == c { 1.0 } else { 0.1 * ((r + 2 * c) as f64).sin() }),
        o_f_ext: Vec6::zeros(),
        coriolis: Vec7::zeros(),
    }
}

#[test]
fn nan_in_robot_state_latches_a_fault_and_ramps_torque_to_zero() {
    let mut ctrl: Controller<16> = Controller::new(&P::paper()).unwrap();
    let reference = Reference::hold(Vec3::new(0.3, 0.05, 0.43), rot_x(std::f64::consts::PI));
    let mut last = Vec7::zeros();
    for i in 0..200 {
        last = ctrl.step(&input(i as f64 * 1e-3), &reference).tau;
    }
    assert!(last.norm() > 1.0, "the controller pulls towards the reference");
    let mut bad = input(0.2);
    bad.j_e[(2, 3)] = f64::NAN;
    let out = ctrl.step(&bad, &reference);
    assert_eq!(out.diag.fault, Some(Fault::NonFiniteInput));
    assert!((out.tau - last).abs().max() <= 1.0 + 1e-12);
    // The fault stays latched on good input, and the output decays to zero.
    let mut tau = out.tau;
    for i in 0..100 {
        let o = ctrl.step(&input(0.2 + i as f64 * 1e-3), &reference);
        assert!((o.tau - tau).abs().max() <= 1.0 + 1e-12);
        tau = o.tau;
    }
    assert_eq!(tau, Vec7::zeros());
    ctrl.reset_fault();
    assert!(ctrl.step(&input(0.4), &reference).diag.fault.is_none());
}

#[test]
fn an_excessive_tared_force_trips_the_watchdog() {
    // The raw watchdog set out of the way, so that this exercises the tared one.
    let mut params = P::paper();
    params.safety.raw_force_max = 1000.0;
    let mut ctrl: Controller<16> = Controller::new(&params).unwrap();
    let reference = Reference::hold(Vec3::new(0.3, 0.0, 0.45), rot_x(std::f64::consts::PI));
    let mut tripped = None;
    for i in 0..500 {
        let mut inp = input(i as f64 * 1e-3);
        inp.o_f_ext = Vec6::new(0.0, 0.0, -100.0, 0.0, 0.0, 0.0);
        let o = ctrl.step(&inp, &reference);
        if o.diag.fault.is_some() && tripped.is_none() {
            tripped = Some(i);
        }
        assert!(o.tau.iter().zip(Params::paper().safety.tau_max).all(|(t, m)| t.abs() <= m));
    }
    assert_eq!(ctrl.fault(), Some(Fault::ForceLimit));
    // A 100 N step through the 30 Hz filter passes 60 N after about 5 ms.
    assert!(tripped.unwrap() < 20);
}

#[test]
fn baseline_mode_regulates_the_fixed_tip_point() {
    let mut params = P::paper();
    params.law.mode = Mode::Baseline;
    params.tare.initial = [0.0, 0.0, -2.0, 0.0, 0.0, 0.0];
    let mut ctrl: Controller<16> = Controller::new(&params).unwrap();
    let inp = input(0.0);
    let o = ctrl.step(&inp, &Reference::hold(Vec3::zeros(), inp.o_r_e));
    // The tip written out from the probe geometry: p_E + R_E (c_p + r_p e3).
    let tip =
        inp.o_p_e + inp.o_r_e * (Vec3::from(params.probe.e_c_p) + Vec3::new(0.0, 0.0, params.probe.radius));
    assert!((o.diag.o_p_c - tip).norm() < 1e-15, "{:?} vs {tip:?}", o.diag.o_p_c);
    assert_eq!(o.diag.theta, 0.0);
    assert_eq!(o.diag.tare_offset, Vec6::from(params.tare.initial));
}

#[test]
fn invalid_parameters_are_rejected_with_their_name() {
    let mut p = P::paper();
    p.safety.tau_max[4] = 200.0;
    let e = Controller::<16>::new(&p).unwrap_err();
    assert_eq!(e.to_string(), "parameter out of range: safety.tau_max");
    let mut p = P::paper();
    p.image.mu_leave = 3000.0;
    assert!(p.validate().is_err());
    let mut p = P::paper();
    p.estimator.omega = f64::NAN;
    assert!(p.validate().is_err());
    // A tracker too fast for the loop period (unstable when integrated at 10 periods).
    let mut p = P::paper();
    p.estimator.omega = 100.0;
    assert_eq!(p.validate().unwrap_err().to_string(), "parameter out of range: estimator.omega");
    let mut p = P::paper();
    p.safety.dtau_max = 0.0;
    assert!(p.validate().is_err(), "a zero rate limit would output zero torque forever");
    assert!(P::paper().validate().is_ok());
}

#[test]
fn dropped_measurements_are_not_counted_as_accepted() {
    use contactus_core::record::Measurement;
    let mut ctrl: Controller<16> = Controller::new(&P::paper()).unwrap();
    let m = |t: f64| Measurement { t, seq: 0, peak: 0.0, contact: false, loc: None };
    ctrl.accept(&m(1.0));
    ctrl.accept(&m(0.5)); // out of order: dropped
    ctrl.accept(&m(f64::NAN)); // non-finite: dropped
    ctrl.accept(&m(2.0));
    assert_eq!(
        ctrl.step(&input(2.0), &Reference::hold(Vec3::new(0.3, 0.0, 0.45), rot_x(std::f64::consts::PI)))
            .diag
            .measurements,
        2
    );
}

#[test]
fn a_reset_after_a_force_spike_does_not_trip_again_on_the_stale_filter() {
    // GIVEN a watchdog trip on a 1000 N spike
    let mut ctrl: Controller<16> = Controller::new(&P::paper()).unwrap();
    let reference = Reference::hold(Vec3::new(0.3, 0.0, 0.45), rot_x(std::f64::consts::PI));
    ctrl.step(&input(0.0), &reference);
    let mut spike = input(1e-3);
    spike.o_f_ext = Vec6::new(0.0, 0.0, -1000.0, 0.0, 0.0, 0.0);
    assert_eq!(ctrl.step(&spike, &reference).diag.fault, Some(Fault::ForceLimit));
    // WHEN the force is back to zero and the host resets the fault
    for i in 2..50 {
        ctrl.step(&input(i as f64 * 1e-3), &reference);
    }
    ctrl.reset_fault();
    let out = ctrl.step(&input(0.05), &reference);
    // THEN the watchdog and the feed-forward see the current wrench, not the one of the spike
    assert_eq!(out.diag.fault, None);
    assert!(out.diag.o_f_tared.norm() < 1e-12, "filtered wrench {:?}", out.diag.o_f_tared);
}

#[test]
fn a_tare_taken_under_load_cannot_blind_the_force_watchdog() {
    // GIVEN watchdogs at 60 N (tared) and 80 N (raw) and a tare offset of 50 N (as if taken
    // while pressing), WHEN the raw force reaches 90 N (tared: 40 N, under the tared bound),
    // THEN the raw watchdog trips.
    let mut p = P::paper();
    p.law.mode = Mode::Baseline;
    (p.safety.force_max, p.safety.raw_force_max) = (60.0, 80.0);
    p.tare.initial = [0.0, 0.0, -50.0, 0.0, 0.0, 0.0];
    let mut ctrl: Controller<16> = Controller::new(&p).unwrap();
    let reference = Reference::hold(Vec3::new(0.3, 0.0, 0.45), rot_x(std::f64::consts::PI));
    let mut inp = input(0.0);
    inp.o_f_ext = Vec6::new(0.0, 0.0, -70.0, 0.0, 0.0, 0.0);
    assert!(ctrl.step(&inp, &reference).diag.fault.is_none(), "70 N raw, 20 N tared: fine");
    inp.t = 0.001;
    inp.o_f_ext = Vec6::new(0.0, 0.0, -90.0, 0.0, 0.0, 0.0);
    assert_eq!(ctrl.step(&inp, &reference).diag.fault, Some(Fault::RawForceLimit));
}

#[test]
fn the_indentation_follows_the_surface_model_and_clears_when_it_cannot_be_estimated() {
    // GIVEN a flat surface 3 mm above the lowest arc point (probe pointing down), THEN the
    // indentation reads 3 mm; WHEN the arc centre lies on the plane (no potential contact
    // point), THEN it is cleared, not left stale.
    let p = P::paper();
    let mut ctrl: Controller<64> = Controller::new(&p).unwrap();
    let inp = input(0.0);
    let low = inp.o_p_e + inp.o_r_e * contactus_core::geometry::arc_point_e(&p.probe, 0.0);
    for i in 0..5 {
        for j in 0..5 {
            let (x, y) = ((i as f64 - 2.0) * 0.01, (j as f64 - 2.0) * 0.01);
            ctrl.surface_mut().push([low.x + x, low.y + y, low.z + 0.003]).unwrap();
        }
    }
    let reference = Reference::hold(low, inp.o_r_e);
    let mut last = None;
    for k in 0..20 {
        last = ctrl.step(&input(k as f64 * 1e-3), &reference).diag.indentation;
    }
    assert!((last.unwrap() - 0.003).abs() < 1e-9, "{last:?}");
    // THEN the arc centre moves onto the plane: no estimate, so the indentation is cleared.
    let c = inp.o_p_e + inp.o_r_e * Vec3::from(p.probe.e_c_p);
    let lift = low.z + 0.003 - c.z;
    for k in 20..40 {
        let mut moved = input(k as f64 * 1e-3);
        moved.o_p_e.z += lift;
        last = ctrl.step(&moved, &reference).diag.indentation;
    }
    assert_eq!(last, None);
}

#[test]
fn a_moment_beyond_its_bound_trips_the_moment_watchdog_while_the_forces_are_fine() {
    // GIVEN zero force and a 1e308 N m moment (finite but absurd, as a corrupt reading), THEN
    // the moment watchdog latches a fault and the output ramps to zero within the rate bound.
    let p = P::paper();
    let mut ctrl: Controller<16> = Controller::new(&p).unwrap();
    let reference = Reference::hold(Vec3::new(0.3, 0.0, 0.45), rot_x(std::f64::consts::PI));
    let mut prev = ctrl.step(&input(0.0), &reference).tau;
    for k in 1..5 {
        prev = ctrl.step(&input(k as f64 * 1e-3), &reference).tau;
    }
    let mut bad = input(0.005);
    bad.o_f_ext = Vec6::new(0.0, 0.0, 0.0, 1e308, 0.0, 0.0);
    let out = ctrl.step(&bad, &reference);
    assert_eq!(out.diag.fault, Some(Fault::MomentLimit));
    assert!(out.diag.o_f_tared.iter().all(|v| v.is_finite()), "{:?}", out.diag.o_f_tared);
    for (a, b) in out.tau.iter().zip(prev.iter()) {
        assert!((a - b).abs() <= p.safety.dtau_max + 1e-12);
    }
    // WHEN the absurd samples keep coming for a while (out of contact: the tare would collect
    // them), then the readings are sane again and the host resets the fault, THEN the
    // controller recovers: no fault, every diagnostic finite, the tare offset untouched.
    for k in 6..300 {
        let mut i = input(k as f64 * 1e-3);
        if k < 200 {
            i.o_f_ext = bad.o_f_ext;
        }
        ctrl.step(&i, &reference);
    }
    ctrl.reset_fault();
    for k in 300..400 {
        let out = ctrl.step(&input(k as f64 * 1e-3), &reference);
        assert_eq!(out.diag.fault, None, "cycle {k}");
        let d = &out.diag;
        assert!(d.o_f_tared.iter().chain(d.tare_offset.iter()).chain(out.tau.iter()).all(|v| v.is_finite()));
        assert!(d.theta.is_finite() && d.x_p.iter().all(|v| v.is_finite()));
    }
    // Just below the bound is fine.
    let mut ctrl: Controller<16> = Controller::new(&p).unwrap();
    let mut near = input(0.0);
    near.o_f_ext = Vec6::new(0.0, 0.0, 0.0, 0.0, p.safety.moment_max * 0.99, 0.0);
    assert_eq!(ctrl.step(&near, &reference).diag.fault, None);
}

#[test]
fn the_tare_refuses_absurd_samples_and_its_offset_stays_finite_and_bounded() {
    // GIVEN out-of-contact samples of which some carry a 1e308 N m moment (finite: the tare
    // would have summed them to infinity), WHEN contact begins, THEN the offset is the mean of
    // the plausible samples only, and the refused ones are counted.
    use contactus_core::tare::Tare;
    let p = P::paper().tare;
    let mut tare = Tare::new(&p);
    let good = Vec6::new(1.0, -2.0, 3.0, 0.1, 0.2, 0.3);
    let mut absurd = good;
    absurd[3] = 1e308;
    for k in 0..900 {
        let s = if k % 3 == 0 { absurd } else { good };
        tare.update(&p, &s, false, k as f64 * 1e-3);
    }
    let offset = tare.update(&p, &good, true, 0.9);
    assert_eq!(tare.rejected(), 300);
    assert!((offset - good).norm() < 1e-12, "{offset:?}");
}

#[test]
fn an_all_zero_jacobian_mid_run_latches_a_fault_instead_of_going_limp() {
    let p = P::paper();
    let mut ctrl: Controller<16> = Controller::new(&p).unwrap();
    let reference = Reference::hold(Vec3::new(0.32, 0.01, 0.44), rot_x(std::f64::consts::PI));
    let mut prev = [0.0; 7];
    for k in 0..20 {
        prev = ctrl.step(&input(k as f64 * 1e-3), &reference).tau.into();
    }
    assert!(prev.iter().any(|t| t.abs() > 0.1), "the law commands torque before: {prev:?}");
    let mut limp = input(0.02);
    limp.j_e = contactus_core::types::Jac::zeros();
    let out = ctrl.step(&limp, &reference);
    assert_eq!(out.diag.fault, Some(Fault::DegenerateJacobian));
    let tau: [f64; 7] = out.tau.into();
    for (a, b) in tau.iter().zip(prev.iter()) {
        assert!((a - b).abs() <= p.safety.dtau_max + 1e-12, "ramped, not stepped: {b} -> {a}");
    }
}

#[test]
fn the_published_potential_contact_point_is_the_full_search_for_the_pose_of_its_sweeps_first_cycle_within_the_latency_bound()
 {
    // GIVEN a curved surface of 400 points below the probe and a probe sliding and turning
    // every cycle
    use contactus_core::controller::{INDENTATION_EVERY, SWEEP_LATENCY, sweep_latency_max};
    let p = P::paper();
    let mut ctrl: Controller<512> = Controller::new(&p).unwrap();
    let mut full: Surface<512> = Surface::new();
    let start = input(0.0);
    let low = start.o_p_e + start.o_r_e * contactus_core::geometry::arc_point_e(&p.probe, 0.0);
    for i in 0..20 {
        for j in 0..20 {
            let (x, y) = ((f64::from(i) - 9.5) * 0.004, (f64::from(j) - 9.5) * 0.004);
            let pt = [low.x + x, low.y + y, low.z + 0.002 - 3.0 * (x * x + y * y) + 0.5 * x * y];
            ctrl.surface_mut().push(pt).unwrap();
            full.push(pt).unwrap();
        }
    }
    let reference = Reference::hold(low, start.o_r_e);
    let pose = |k: u32| {
        let mut inp = input(f64::from(k) * 1e-3);
        let s = f64::from(k) * 1e-3;
        inp.o_p_e += Vec3::new(0.02 * s, -0.01 * s, 0.0);
        inp.o_r_e = axis_angle(&Vec3::new(0.2 * s, 0.1 * s, 0.0)) * inp.o_r_e;
        inp
    };
    // WHEN the controller steps 80 cycles (cycle n = k + 1)
    let mut began = 1; // the cycle the current sweep began on
    let mut held = None;
    let mut publishes = heapless::Vec::<(u32, u32), 16>::new();
    for k in 0..80u32 {
        let out = ctrl.step(&pose(k), &reference);
        let n = k + 1;
        let got = out.diag.indentation;
        if got == held {
            continue;
        }
        // THEN every change of the indentation is a publication: bit for bit the full search's
        // for the pose of its sweep's first cycle (the cycle after the previous publication),
        // at least SWEEP_LATENCY and at most sweep_latency_max cycles later
        let at = pose(began - 1);
        let c = at.o_p_e + at.o_r_e * Vec3::from(p.probe.e_c_p);
        let expected = full.potential_contact(&c, &at.o_r_e, p.estimator.surface_k, p.probe.span).unwrap();
        assert_eq!(got.unwrap().to_bits(), (p.probe.radius - expected.distance).to_bits(), "cycle {n}");
        assert!(n - began >= SWEEP_LATENCY, "cycle {n}");
        assert!(n - began <= sweep_latency_max(512) as u32, "cycle {n}");
        publishes.push((began, n)).unwrap();
        held = got;
        began = n + 1;
    }
    // the first, unhinted sweep inserts more than SWEEP_INSERTIONS points in a slice and
    // publishes late; every later one is hinted and publishes INDENTATION_EVERY cycles apart
    let (first_began, first) = publishes[0];
    assert_eq!(first_began, 1);
    assert!(first > INDENTATION_EVERY, "the first sweep was not stopped: {first}");
    for w in publishes.windows(2) {
        assert_eq!(w[1].1 - w[0].1, INDENTATION_EVERY, "{publishes:?}");
    }
    assert!(publishes.len() >= 6, "{publishes:?}");
}
