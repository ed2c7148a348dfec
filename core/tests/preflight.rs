//! Checks before motion: each refusal on the state that should cause it, and the smallest
//! singular value against nalgebra's SVD (an independent computation).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use contactus_core::controller::RobotInput;
use contactus_core::preflight::{JACOBIAN_SIGMA_MIN, PreflightError, preflight};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use rand::{Rng, SeedableRng};

fn state(j_e: Jac, o_f_ext: Vec6) -> RobotInput {
    RobotInput {
        t: 1.0,
        q: Vec7::zeros(),
        dq: Vec7::zeros(),
        o_p_e: Vec3::new(0.4, 0.0, 0.5),
        o_r_e: Mat3::identity(),
        j_e,
        o_f_ext,
        coriolis: Vec7::zeros(),
    }
}

fn random_jacobian(seed: u64) -> Jac {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    Jac::from_fn(|_, _| rng.random_range(-0.6..0.6))
}

#[test]
fn a_full_rank_jacobian_and_a_rest_wrench_near_the_bias_pass() {
    let bias = Vec6::new(1.5, -1.0, 2.5, 0.1, 0.0, 0.0);
    let near = bias + Vec6::new(3.0, 0.0, -4.0, 0.0, 0.0, 0.0);
    assert_eq!(preflight(&state(random_jacobian(1), near), &bias, 20.0), Ok(()));
}

#[test]
fn a_non_finite_state_is_refused() {
    let mut s = state(random_jacobian(2), Vec6::zeros());
    s.dq[4] = f64::NAN;
    assert_eq!(preflight(&s, &Vec6::zeros(), 20.0), Err(PreflightError::NonFiniteState));
}

#[test]
fn an_all_zero_jacobian_is_refused() {
    assert_eq!(
        preflight(&state(Jac::zeros(), Vec6::zeros()), &Vec6::zeros(), 20.0),
        Err(PreflightError::ZeroJacobian)
    );
}

#[test]
fn a_rank_deficient_jacobian_is_refused_with_its_smallest_singular_value() {
    for seed in 0..20 {
        let mut j = random_jacobian(seed);
        // Row 5 a combination of rows 0 and 3: rank 5.
        let row = j.row(0) * 0.3 - j.row(3) * 0.7;
        j.set_row(5, &row);
        match preflight(&state(j, Vec6::zeros()), &Vec6::zeros(), 20.0) {
            Err(PreflightError::SingularJacobian { sigma_min }) => assert!(sigma_min < 1e-6, "{sigma_min}"),
            other => panic!("seed {seed}: {other:?}"),
        }
    }
}

#[test]
fn the_singular_value_threshold_matches_an_svd() {
    // Scale a random Jacobian's last singular direction so sigma_min sits just above and
    // just below the threshold; the check must agree with nalgebra's SVD on each side.
    for seed in 0..20 {
        let j = random_jacobian(100 + seed);
        let svd = j.svd(true, true);
        let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
        for (target, ok) in [(JACOBIAN_SIGMA_MIN * 1.5, true), (JACOBIAN_SIGMA_MIN * 0.5, false)] {
            let mut s = svd.singular_values;
            let imin = s.imin();
            s[imin] = target;
            let j2 = u * nalgebra::Matrix6::from_diagonal(&s) * vt;
            let sigma = j2.svd(false, false).singular_values.min();
            assert!((sigma - target).abs() < 1e-12, "construction: {sigma} vs {target}");
            let r = preflight(&state(j2, Vec6::zeros()), &Vec6::zeros(), 20.0);
            assert_eq!(r.is_ok(), ok, "seed {seed}, sigma_min {target}: {r:?}");
        }
    }
}

#[test]
fn a_rest_force_far_from_the_bias_is_refused() {
    let bias = Vec6::new(0.0, 0.0, 2.0, 0.0, 0.0, 0.0);
    // A 2 kg load missing from the Desk configuration: about 20 N more downwards.
    let rest = bias + Vec6::new(0.0, 0.0, -19.6, 0.0, 0.0, 0.0);
    let e = preflight(&state(random_jacobian(3), rest), &bias, 15.0).unwrap_err();
    assert!(
        matches!(e, PreflightError::RestForce { deviation, .. } if (deviation - 19.6).abs() < 1e-12),
        "{e:?}"
    );
    assert!(e.to_string().contains("end-effector load"), "{e}");
}

/// Inertia about the centre of mass of a solid box of mass `m` and sides `a, b, c` (m), turned
/// by `r`: `R diag(...) R^T`, column-major. A body's inertia by construction.
fn box_inertia(m: f64, a: f64, b: f64, c: f64, r: &Mat3) -> [f64; 9] {
    let d = Mat3::from_diagonal(&Vec3::new(
        m * (b * b + c * c) / 12.0,
        m * (a * a + c * c) / 12.0,
        m * (a * a + b * b) / 12.0,
    ));
    let i = r * d * r.transpose();
    let mut out = [0.0; 9];
    out.copy_from_slice(i.as_slice());
    out
}

#[test]
fn loads_a_body_can_have_pass_and_implausible_ones_are_named() {
    use contactus_core::preflight::{FR3_PAYLOAD, Load, LoadProblem, PreflightError, check_load};
    let turn =
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vec3::new(1.0, 2.0, -0.5)), 0.7);
    let r: Mat3 = *turn.matrix();
    // A 0.4 kg probe holder, 6 x 4 x 12 cm, centre of mass 6 cm below the flange, turned.
    let probe = Load { mass: 0.4, com: [0.0, 0.01, 0.06], inertia: box_inertia(0.4, 0.06, 0.04, 0.12, &r) };
    assert_eq!(check_load(&probe), Ok(()));
    // Limits of a body: a point mass, a thin rod (one principal moment zero, the other two
    // equal: the triangle inequality with equality), the rated payload.
    assert_eq!(check_load(&Load { mass: 0.0, com: [0.0; 3], inertia: [0.0; 9] }), Ok(()));
    assert_eq!(check_load(&Load { inertia: box_inertia(0.4, 0.0, 0.0, 0.3, &r), ..probe }), Ok(()));
    assert_eq!(check_load(&Load { mass: FR3_PAYLOAD, ..probe }), Ok(()));
    let problem = |l: Load| match check_load(&l) {
        Err(PreflightError::ImplausibleLoad(p)) => p,
        other => panic!("{l:?}: {other:?}"),
    };
    assert_eq!(problem(Load { mass: 3.5, ..probe }), LoadProblem::Mass(3.5));
    assert_eq!(problem(Load { mass: -0.1, ..probe }), LoadProblem::Mass(-0.1));
    assert_eq!(problem(Load { mass: f64::NAN, ..probe }), LoadProblem::NonFinite);
    assert!(
        matches!(problem(Load { com: [0.0, 0.0, 60.0], ..probe }), LoadProblem::CenterOfMass(d) if (d - 60.0).abs() < 1e-12)
    );
    // diag(1, 1, 3) e-3: 3 > 1 + 1, no body has it (turned, so the check is not on the diagonal).
    let d = Mat3::from_diagonal(&Vec3::new(1e-3, 1e-3, 3e-3));
    let mut bad = [0.0; 9];
    bad.copy_from_slice((r * d * r.transpose()).as_slice());
    assert!(matches!(problem(Load { inertia: bad, ..probe }), LoadProblem::Inertia(_)));
    // A negative principal moment; an asymmetric matrix.
    let mut neg = probe.inertia;
    neg[0] = -1e-3;
    assert!(matches!(problem(Load { inertia: neg, ..probe }), LoadProblem::Inertia(_)));
    let mut asym = probe.inertia;
    asym[1] += 1e-3;
    assert!(matches!(problem(Load { inertia: asym, ..probe }), LoadProblem::Inertia(_)));
}
