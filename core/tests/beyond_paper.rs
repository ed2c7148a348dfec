//! The options beyond the paper (`docs/design.md` "Beyond the paper"): each against an oracle
//! written out here, and each off in the paper preset.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::config::EstimatorParams;
use contactus_core::controller::{Reference, RobotInput};
use contactus_core::estimator::{Estimator, Roll, ThetaEstimate};
use contactus_core::geometry::{contact_pose, rot_x};
use contactus_core::law::contact_jacobian;
use contactus_core::measurement::{Localization, Measurement};
use contactus_core::types::{Jac, Vec3, Vec6, Vec7};
use contactus_core::{Controller, Params};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn input(t: f64, dq: Vec7) -> RobotInput {
    RobotInput {
        t,
        q: Vec7::from(contactus_core::config::FR3_Q_READY),
        dq,
        o_p_e: Vec3::new(0.3, 0.0, 0.5),
        o_r_e: rot_x(std::f64::consts::PI),
        j_e: Jac::from_fn(|r, c| if r == c { 1.0 } else { 0.1 * ((r + 2 * c) as f64).sin() }),
        o_f_ext: Vec6::zeros(),
        coriolis: Vec7::zeros(),
    }
}

/// The paper preset without the posture term, so one cycle's torque stays below the rate bound.
fn quiet() -> Params {
    let mut p = Params::paper();
    p.law.nullspace_stiffness = 0.0;
    p
}

/// Holds the contact point the controller starts at (theta = 0).
fn hold(inp: &RobotInput, p: &Params) -> Reference {
    let (o_p_c, _) = contact_pose(&p.probe, &inp.o_p_e, &inp.o_r_e, 0.0);
    Reference::hold(o_p_c, inp.o_r_e)
}

#[test]
fn the_paper_preset_has_every_option_off() {
    let p = Params::paper();
    assert!(p.law.friction_coulomb.iter().all(|&f| f == 0.0));
    assert_eq!(p.law.integral_rate, 0.0);
    assert_eq!(p.law.force_target, 0.0);
    assert!(!p.estimator.roll_compensation);
    assert!(Params::contactus().validate().is_ok());
}

#[test]
fn the_friction_feed_forward_adds_fc_tanh_qdot_over_vs() {
    let dq = Vec7::from_fn(|i, _| 0.001 * (i as f64 - 3.0));
    let inp = input(0.0, dq);
    let a = quiet();
    let mut b = quiet();
    b.law.friction_coulomb = [0.3, 0.4, 0.2, 0.5, 0.1, 0.15, 0.25];
    b.law.friction_smoothing = [0.1, 0.2, 0.05, 0.3, 0.1, 0.1, 0.4];
    let ta = Controller::<16>::new(&a).unwrap().step(&inp, &hold(&inp, &a)).tau;
    let tb = Controller::<16>::new(&b).unwrap().step(&inp, &hold(&inp, &b)).tau;
    for i in 0..7 {
        let want = b.law.friction_coulomb[i] * (dq[i] / b.law.friction_smoothing[i]).tanh();
        assert!(tb[i].abs() < 1.0 && ta[i].abs() < 1.0, "below the rate bound: {ta:?} {tb:?}");
        assert!((tb[i] - ta[i] - want).abs() < 1e-12, "joint {i}: {} vs {want}", tb[i] - ta[i]);
    }
}

/// A controller in image contact at theta = 0 after `cycles` cycles with zero measured force.
fn in_contact(p: &Params, cycles: usize) -> (Controller<16>, RobotInput) {
    let mut c = Controller::<16>::new(p).unwrap();
    let inp = input(0.0, Vec7::zeros());
    let r = hold(&inp, p);
    let loc = Localization { a: 1.0, b: 0.0, residual: 0.0, valid: 100, theta: 0.0 };
    for k in 0..cycles {
        let t = k as f64 * 1e-3;
        if k % 100 == 0 {
            c.accept(&Measurement { t, seq: k as u32, peak: 1e6, contact: true, loc: Some(loc) });
        }
        c.step(&RobotInput { t, ..inp }, &r);
    }
    (c, RobotInput { t: cycles as f64 * 1e-3, ..inp })
}

#[test]
fn the_force_term_commands_the_missing_normal_force_through_the_contact_jacobian() {
    // GIVEN zero measured force, a 1.2 N target and gain 1 (no integral), in image contact
    let mut b = quiet();
    b.law.force_target = 1.2;
    b.law.force_gain = 1.0;
    let a = quiet();
    let (mut ca, inp) = in_contact(&a, 600);
    let (mut cb, _) = in_contact(&b, 600);
    let r = hold(&inp, &a);
    let oa = ca.step(&inp, &r);
    let ob = cb.step(&inp, &r);
    assert!(ob.diag.estimate.contact && ob.diag.tare_valid);
    // THEN the torques differ by J_C^T [f n_C; 0], f the missing 1.2 N, n_C into the tissue
    let (o_p_c, o_r_c) = contact_pose(&b.probe, &inp.o_p_e, &inp.o_r_e, ob.diag.theta);
    let n = o_r_c.column(2).into_owned();
    let f = n * 1.2;
    let want = contact_jacobian(&inp.j_e, &(o_p_c - inp.o_p_e)).transpose()
        * Vec6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
    let got = ob.tau - oa.tau;
    assert!((got - want).abs().max() < 1e-9, "{got:?} vs {want:?}");
    // AND the reported x_p is the error to the desired point itself, not to the moved setpoint
    assert_eq!(ob.diag.x_p, oa.diag.x_p);
}

#[test]
fn the_force_term_stays_within_its_bound_and_off_out_of_contact() {
    let mut b = quiet();
    b.law.force_target = 100.0;
    b.law.force_gain = 10.0;
    b.law.force_rate = 5.0;
    b.law.integral_max = 0.001;
    let a = quiet();
    let (mut ca, inp) = in_contact(&a, 600);
    let (mut cb, _) = in_contact(&b, 600);
    let r = hold(&inp, &a);
    let d = cb.step(&inp, &r).tau - ca.step(&inp, &r).tau;
    // 1 mm at 1500 N/m along a unit normal is 1.5 N through J_C^T.
    let (o_p_c, o_r_c) = contact_pose(&b.probe, &inp.o_p_e, &inp.o_r_e, 0.0);
    let f = o_r_c.column(2).into_owned() * 1.5;
    let bound = contact_jacobian(&inp.j_e, &(o_p_c - inp.o_p_e)).transpose()
        * Vec6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
    assert!((d - bound).abs().max() < 1e-6, "{d:?} vs {bound:?}");
    // Without image contact (never told), nothing changes.
    let mut c0 = Controller::<16>::new(&b).unwrap();
    let mut c1 = Controller::<16>::new(&a).unwrap();
    let i0 = input(0.0, Vec7::zeros());
    assert_eq!(c0.step(&i0, &hold(&i0, &b)).tau, c1.step(&i0, &hold(&i0, &a)).tau);
}

/// The paper preset's tracker as it was written before the roll option (method.md §7, the
/// `estimator` module docs), kept here as the oracle: the estimator without roll must stay it.
#[derive(Default)]
struct PaperTracker {
    theta: f64,
    theta_dot: f64,
    weight: f64,
    theta_img: f64,
    has_img: bool,
    contact: bool,
    last_t: Option<f64>,
}

impl PaperTracker {
    fn on_measurement(&mut self, m: &Measurement) {
        let theta_ok = m.loc.is_none_or(|l| l.theta.is_finite());
        if !m.t.is_finite() || self.last_t.is_some_and(|l| m.t <= l) || !theta_ok {
            return;
        }
        self.last_t = Some(m.t);
        self.contact = m.contact;
        match (m.contact, m.loc) {
            (true, Some(loc)) => {
                self.theta_img = loc.theta;
                self.has_img = true;
            }
            (true, None) => {}
            (false, _) => self.has_img = false,
        }
    }

    fn update(&mut self, p: &EstimatorParams, t: f64, dt: f64, geo: Option<f64>, half: f64) -> ThetaEstimate {
        if self.last_t.is_some_and(|l| l - t > p.stale_after) {
            (self.last_t, self.contact, self.has_img) = (None, false, false);
        }
        let stale = self.last_t.is_none_or(|l| t - l > p.stale_after);
        let image_on = !stale && self.contact && self.has_img;
        let step = if p.blend > 0.0 { dt / p.blend } else { 1.0 };
        self.weight = if image_on { (self.weight + step).min(1.0) } else { (self.weight - step).max(0.0) };
        let geo = geo.filter(|g| g.is_finite()).unwrap_or(self.theta);
        let target = if self.weight >= 1.0 {
            self.theta_img
        } else if self.weight <= 0.0 {
            geo
        } else {
            self.weight * self.theta_img + (1.0 - self.weight) * geo
        };
        let target = target.clamp(-half, half);
        let w = p.omega;
        let accel =
            (w * w * (target - self.theta) - 2.0 * w * self.theta_dot).clamp(-p.max_accel, p.max_accel);
        self.theta_dot = (self.theta_dot + accel * dt).clamp(-p.max_rate, p.max_rate);
        self.theta += self.theta_dot * dt;
        if self.theta.abs() > half {
            self.theta = self.theta.clamp(-half, half);
            self.theta_dot = 0.0;
        }
        ThetaEstimate {
            theta: self.theta,
            theta_dot: self.theta_dot,
            weight: self.weight,
            contact: !stale && self.contact,
            stale,
        }
    }
}

#[test]
fn without_roll_the_estimator_is_the_paper_tracker_bit_for_bit() {
    // Measurements at ~9 Hz (some out of order, some duplicated, some without a centre), stream
    // outages longer than the stale timeout, targets beyond the span, the geometric target on
    // and off: both entry points against the oracle above.
    let p = Params::paper().estimator;
    let half = 0.41;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut plain, mut rolled, mut oracle) = (Estimator::new(), Estimator::new(), PaperTracker::default());
    let mut t_acq = 0.0;
    for k in 0..20_000u32 {
        let t = f64::from(k) * 1e-3;
        let outage = (5000..6200).contains(&k);
        if k % 111 == 0 && !outage {
            t_acq = match rng.random_range(0..10) {
                0 => t_acq - 0.01, // out of order
                1 => t_acq,        // duplicate
                _ => t - rng.random_range(0.04..0.08),
            };
            let theta = rng.random_range(-0.6..0.6);
            let loc = rng.random_bool(0.9).then_some(Localization {
                a: 1.0,
                b: 0.0,
                residual: 0.0,
                valid: 10,
                theta,
            });
            let m = Measurement { t: t_acq, seq: k, peak: 1.0, contact: rng.random_bool(0.8), loc };
            plain.on_measurement(&m);
            rolled.on_measurement_rolled(&m, 0.0);
            oracle.on_measurement(&m);
        }
        let geo = rng.random_bool(0.5).then(|| rng.random_range(-0.6..0.6));
        let want = oracle.update(&p, t, 1e-3, geo, half);
        assert_eq!(plain.update(&p, t, 1e-3, geo, half), want, "update, cycle {k}");
        assert_eq!(
            rolled.update_rolled(&p, t, 1e-3, geo, half, Roll::NONE),
            want,
            "update_rolled, cycle {k}"
        );
    }
}

#[test]
fn with_roll_compensation_a_held_frame_follows_pure_rolling() {
    // GIVEN the probe rolling at a constant rate and one frame, 80 ms old, that saw theta0
    let mut p = Params::paper().estimator;
    p.stale_after = 2.0; // one frame held for a second: the tracker settles meanwhile
    let rate = 0.15; // rad/s about x_E
    let theta0 = 0.1;
    let t_acq = 0.92;
    let mut e = Estimator::new();
    let loc = Localization { a: 1.0, b: 0.0, residual: 0.0, valid: 10, theta: theta0 };
    let mut last = None;
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        if k == 1000 {
            e.on_measurement_rolled(
                &Measurement { t: t_acq, seq: 1, peak: 1.0, contact: true, loc: Some(loc) },
                rate * t_acq,
            );
        }
        last = Some(e.update_rolled(&p, t, 1e-3, None, 0.41, Roll { phi: rate * t, phi_dot: rate }));
    }
    // THEN once settled, theta is theta0 moved by minus the roll since acquisition, and its
    // rate is minus the roll rate (the lowest point of a rolling arc on a flat surface)
    let e = last.unwrap();
    let t_now = 1.999;
    let want = theta0 - rate * (t_now - t_acq);
    assert!((e.theta - want).abs() < 1e-4, "{} vs {want}", e.theta);
    assert!((e.theta_dot + rate).abs() < 1e-4, "{}", e.theta_dot);
}
