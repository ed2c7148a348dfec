//! Probe geometry (G1–G3), the SO(3) log, the shifted Jacobian (C3) and the wrench shift (C6)
//! against independent formulations: finite differences, Rodrigues' formula, rigid-body
//! velocity, direct moments.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::config::{Params, ProbeParams};
use contactus_core::geometry::{arc_point_e, arc_velocity, contact_pose, rot_x, skew, so3_log};
use contactus_core::law::{contact_jacobian, shift_wrench};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rodrigues(w: &Vec3) -> Mat3 {
    // exp([w]x) via the series-free closed form, written independently of the crate.
    let th = w.norm();
    if th < 1e-12 {
        return Mat3::identity() + skew(w);
    }
    let k = skew(&(w / th));
    Mat3::identity() + k * th.sin() + k * k * (1.0 - th.cos())
}

fn random_rotation(rng: &mut ChaCha8Rng) -> Mat3 {
    let w = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
    rodrigues(&(w.normalize() * rng.random_range(0.0..3.1)))
}

fn probe(rng: &mut ChaCha8Rng) -> ProbeParams {
    ProbeParams {
        radius: rng.random_range(0.02..0.08),
        span: 48f64.to_radians(),
        e_c_p: [rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(0.0..0.2)],
    }
}

#[test]
fn contact_point_velocity_matches_finite_difference_of_the_arc_g2_g3() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..200 {
        let pr = probe(&mut rng);
        let r_e = random_rotation(&mut rng);
        let p_e = Vec3::new(0.3, -0.1, 0.5);
        let theta = rng.random_range(-0.4..0.4);
        let theta_dot = rng.random_range(-2.0..2.0);
        let h = 1e-6;
        let (p_plus, _) = contact_pose(&pr, &p_e, &r_e, theta + h * theta_dot);
        let (p_minus, _) = contact_pose(&pr, &p_e, &r_e, theta - h * theta_dot);
        let fd = (p_plus - p_minus) / (2.0 * h);
        let v = arc_velocity(&pr, &r_e, theta, theta_dot);
        assert!((fd - v).norm() < 1e-8, "fd {fd:?} vs G3 {v:?}");
    }
}

#[test]
fn contact_frame_rotation_is_the_flange_rolled_about_x_g1() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let pr = Params::paper().probe;
    for _ in 0..100 {
        let r_e = random_rotation(&mut rng);
        let theta = rng.random_range(-0.4..0.4);
        let (p_c, r_c) = contact_pose(&pr, &Vec3::zeros(), &r_e, theta);
        // The contact frame's z axis points from the arc centre to the contact point.
        let radial = (p_c - r_e * Vec3::from(pr.e_c_p)).normalize();
        assert!((r_c.column(2) - radial).norm() < 1e-12);
        assert!((r_c.column(0) - r_e.column(0)).norm() < 1e-12, "rolling keeps x_E");
        assert!((arc_point_e(&pr, 0.0) - Vec3::new(0.0, 0.0, pr.radius)).norm() < 1e-15);
        assert!((rot_x(theta) * Vec3::z() - Vec3::new(0.0, -theta.sin(), theta.cos())).norm() < 1e-15);
    }
}

#[test]
fn so3_log_inverts_rodrigues_everywhere_including_near_identity_and_near_pi() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let angles = [
        0.0,
        1e-12,
        1e-9,
        1e-6,
        1e-3,
        0.5,
        2.0,
        3.0,
        std::f64::consts::PI - 1e-2,
        std::f64::consts::PI - 1e-4,
        std::f64::consts::PI - 1e-7,
        std::f64::consts::PI - 1e-10,
    ];
    for &a in &angles {
        for _ in 0..50 {
            let axis = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            let w = axis * a;
            let r = rodrigues(&w);
            let back = so3_log(&r);
            // Compare rotations (the log is unique below pi): exp(log R) == R, and |log| == angle.
            assert!((rodrigues(&back) - r).norm() < 1e-9, "angle {a}: {back:?} vs {w:?}");
            assert!((back.norm() - a).abs() < 1e-7, "angle {a}: |log| {}", back.norm());
            if a < 3.0 {
                assert!((back - w).norm() < 1e-9 * (1.0 + a), "angle {a}");
            }
        }
    }
    // Exactly pi about a coordinate axis.
    let r = rot_x(std::f64::consts::PI);
    assert!((so3_log(&r).norm() - std::f64::consts::PI).abs() < 1e-12);
}

fn random_jac(rng: &mut ChaCha8Rng) -> Jac {
    Jac::from_fn(|_, _| rng.random_range(-1.0..1.0))
}

#[test]
fn shifted_jacobian_gives_the_rigid_body_velocity_of_the_contact_point_c3() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..500 {
        let j_e = random_jac(&mut rng);
        let dq = Vec7::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let r =
            Vec3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
        let twist_e = j_e * dq;
        let v_e = twist_e.fixed_rows::<3>(0).into_owned();
        let w = twist_e.fixed_rows::<3>(3).into_owned();
        // Rigid body: v_C = v_E + w x r_EC.
        let expected = v_e + w.cross(&r);
        let got = contact_jacobian(&j_e, &r) * dq;
        assert!((got.fixed_rows::<3>(0) - expected).norm() < 1e-12);
        assert!((got.fixed_rows::<3>(3) - w).norm() < 1e-15);
    }
}

#[test]
fn wrench_shift_equals_the_moment_of_the_force_about_the_contact_point_c6() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..500 {
        let f = Vec3::new(
            rng.random_range(-20.0..20.0),
            rng.random_range(-20.0..20.0),
            rng.random_range(-20.0..20.0),
        );
        let m =
            Vec3::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
        let r =
            Vec3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
        let shifted = shift_wrench(&Vec6::new(f.x, f.y, f.z, m.x, m.y, m.z), &r);
        // Direct: the moment about C of a force f acting at E plus the couple m is
        // m + (p_E - p_C) x f = m + (-r) x f, written component by component.
        let d = -r;
        let direct =
            Vec3::new(m.x + d.y * f.z - d.z * f.y, m.y + d.z * f.x - d.x * f.z, m.z + d.x * f.y - d.y * f.x);
        assert!((shifted.fixed_rows::<3>(3) - direct).norm() < 1e-12);
        assert!((shifted.fixed_rows::<3>(0) - f).norm() == 0.0);
    }
}

#[test]
fn power_is_invariant_under_the_contact_shift() {
    // J_C^T F_C must equal J_E^T F_E when F_C is F_E referred to C: the same joint torques.
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..200 {
        let j_e = random_jac(&mut rng);
        let r =
            Vec3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
        let f_e = Vec6::from_fn(|_, _| rng.random_range(-10.0..10.0));
        let tau_e = j_e.transpose() * f_e;
        let tau_c = contact_jacobian(&j_e, &r).transpose() * shift_wrench(&f_e, &r);
        assert!((tau_e - tau_c).norm() < 1e-10);
    }
}
