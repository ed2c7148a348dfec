//! The hand-unrolled impedance law against its previous nalgebra formulation, kept here
//! verbatim as `reference_impedance`: every output field agrees within 1e-12 on random
//! inputs, near-singular and singular Jacobians, zero and large wrenches and rotation errors
//! near pi, and both make the same decision to drop the null-space term.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use contactus_core::config::Params;
use contactus_core::geometry::{skew, so3_log};
use contactus_core::law::{Gains, LawInput, LawOutput, impedance, nullspace_torque};
use contactus_core::types::{Jac, Mat3, Mat6, Vec3, Vec6, Vec7};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ---- the oracle: core/src/law.rs as of 7a83957, unchanged but for the names ----

fn reference_contact_jacobian(j_e: &Jac, r_ec: &Vec3) -> Jac {
    let jv = j_e.fixed_rows::<3>(0);
    let jw = j_e.fixed_rows::<3>(3);
    let mut j_c = *j_e;
    j_c.fixed_rows_mut::<3>(0).copy_from(&(jv - skew(r_ec) * jw));
    j_c
}

fn reference_shift_wrench(o_f_e: &Vec6, r_ec: &Vec3) -> Vec6 {
    let f = o_f_e.fixed_rows::<3>(0).into_owned();
    let m = o_f_e.fixed_rows::<3>(3).into_owned();
    let mc = m - r_ec.cross(&f);
    Vec6::new(f.x, f.y, f.z, mc.x, mc.y, mc.z)
}

fn reference_nullspace_torque(j_e: &Jac, q: &Vec7, dq: &Vec7, gains: &Gains) -> Vec7 {
    if gains.k_null == 0.0 {
        return Vec7::zeros();
    }
    let raw = (gains.q_null - q) * gains.k_null - dq * gains.d_null;
    let jjt: Mat6 = j_e * j_e.transpose();
    match jjt.cholesky() {
        Some(ch) => {
            let task = ch.solve(&(j_e * raw));
            let out = raw - j_e.transpose() * task;
            if out.iter().all(|v| v.is_finite()) { out } else { Vec7::zeros() }
        }
        None => Vec7::zeros(),
    }
}

fn reference_impedance(gains: &Gains, input: &LawInput<'_>) -> LawOutput {
    let r_ec = input.o_p_c - input.o_p_e;
    let x_p = input.o_p_d - input.o_p_c;
    let x_r = so3_log(&(input.o_r_d * input.o_r_e.transpose()));
    let j_c = reference_contact_jacobian(input.j_e, &r_ec);
    let mut v_task = j_c * input.dq;
    let mut v_lin = v_task.fixed_rows_mut::<3>(0);
    v_lin += input.o_v_theta;
    let e_v = input.o_twist_d - v_task;
    let f_ext = reference_shift_wrench(input.o_f_e, &r_ec);
    let x = Vec6::new(x_p.x, x_p.y, x_p.z, x_r.x, x_r.y, x_r.z);
    let f_cmd = gains.k.component_mul(&x) + gains.d.component_mul(&e_v) + f_ext;
    let tau_null = reference_nullspace_torque(input.j_e, input.q, input.dq, gains);
    let tau = j_c.transpose() * f_cmd + input.coriolis + tau_null;
    LawOutput { tau, x_p, x_r, f_cmd, tau_null }
}

// ---- inputs ----

/// Owned inputs of one evaluation.
#[derive(Clone, Copy, Debug)]
struct Case {
    o_p_e: Vec3,
    o_r_e: Mat3,
    o_p_c: Vec3,
    o_v_theta: Vec3,
    j_e: Jac,
    q: Vec7,
    dq: Vec7,
    coriolis: Vec7,
    o_p_d: Vec3,
    o_r_d: Mat3,
    o_twist_d: Vec6,
    o_f_e: Vec6,
}

impl Case {
    fn input(&self) -> LawInput<'_> {
        LawInput {
            o_p_e: &self.o_p_e,
            o_r_e: &self.o_r_e,
            o_p_c: &self.o_p_c,
            o_v_theta: &self.o_v_theta,
            j_e: &self.j_e,
            q: &self.q,
            dq: &self.dq,
            coriolis: &self.coriolis,
            o_p_d: &self.o_p_d,
            o_r_d: &self.o_r_d,
            o_twist_d: &self.o_twist_d,
            o_f_e: &self.o_f_e,
        }
    }
}

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(13)
}

fn rv3(r: &mut ChaCha8Rng, s: f64) -> Vec3 {
    Vec3::new(r.random_range(-s..s), r.random_range(-s..s), r.random_range(-s..s))
}

fn rotation(w: &Vec3) -> Mat3 {
    nalgebra::Rotation3::new(*w).into_inner()
}

/// A random unit axis.
fn axis(r: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = rv3(r, 1.0);
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// A Jacobian of the given kind: 0 dense random, 1 near-singular (one row almost a
/// combination of the others), 2 exactly rank-deficient (a zero row), 3 a repeated row,
/// 4 tiny (all entries ~1e-9), 5 zero.
fn jacobian(r: &mut ChaCha8Rng, kind: u32) -> Jac {
    let mut j = Jac::from_fn(|_, _| r.random_range(-1.0..1.0));
    match kind {
        1 => {
            let eps = 10f64.powi(-r.random_range(4..12));
            let (a, b) = (r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            let row = j.row(0) * a + j.row(1) * b + Jac::from_fn(|_, _| r.random_range(-eps..eps)).row(0);
            j.set_row(5, &row);
        }
        2 => j.set_row(r.random_range(0..6), &nalgebra::RowSVector::<f64, 7>::zeros()),
        3 => {
            let row = j.row(2).into_owned();
            j.set_row(4, &row);
        }
        4 => j *= 1e-9,
        5 => j = Jac::zeros(),
        _ => {}
    }
    j
}

/// One random case; `kind` also picks the wrench (zero, large) and the rotation error (near
/// pi, exactly pi, zero).
fn case(r: &mut ChaCha8Rng, kind: u32) -> Case {
    let probe = Params::paper().probe;
    let o_p_e = rv3(r, 0.8);
    let o_r_e = rotation(&(axis(r) * r.random_range(0.0..std::f64::consts::PI)));
    let theta = r.random_range(-0.4..0.4);
    let (o_p_c, _) = contactus_core::geometry::contact_pose(&probe, &o_p_e, &o_r_e, theta);
    let o_p_d = o_p_c + rv3(r, 0.02);
    let err = match kind % 4 {
        0 => axis(r) * r.random_range(0.0..0.5),
        1 => axis(r) * (std::f64::consts::PI - 10f64.powi(-r.random_range(1..12))),
        2 => axis(r) * std::f64::consts::PI,
        _ => Vec3::zeros(),
    };
    let o_r_d = rotation(&err) * o_r_e;
    let o_f_e = match kind % 3 {
        0 => Vec6::from_fn(|_, _| r.random_range(-20.0..20.0)),
        1 => Vec6::zeros(),
        _ => Vec6::from_fn(|_, _| r.random_range(-1e5..1e5)),
    };
    Case {
        o_p_e,
        o_r_e,
        o_p_c,
        o_v_theta: rv3(r, 0.2),
        j_e: jacobian(r, kind % 6),
        q: Vec7::from_fn(|_, _| r.random_range(-2.8..2.8)),
        dq: Vec7::from_fn(|_, _| r.random_range(-2.0..2.0)),
        coriolis: Vec7::from_fn(|_, _| r.random_range(-5.0..5.0)),
        o_p_d,
        o_r_d,
        o_twist_d: Vec6::from_fn(|_, _| r.random_range(-0.5..0.5)),
        o_f_e,
    }
}

fn max_abs_diff<const R: usize>(a: &nalgebra::SVector<f64, R>, b: &nalgebra::SVector<f64, R>) -> f64 {
    a.iter().zip(b.iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Asserts every field agrees within `tol` absolute, and the null-space decision is the same.
fn assert_agrees(got: &LawOutput, want: &LawOutput, tol: f64, what: &str) {
    let fields = [
        ("tau", max_abs_diff(&got.tau, &want.tau)),
        ("x_p", max_abs_diff(&got.x_p, &want.x_p)),
        ("x_r", max_abs_diff(&got.x_r, &want.x_r)),
        ("f_cmd", max_abs_diff(&got.f_cmd, &want.f_cmd)),
        ("tau_null", max_abs_diff(&got.tau_null, &want.tau_null)),
    ];
    for (name, d) in fields {
        assert!(d <= tol, "{what}: {name} differs by {d:e}\n got  {got:?}\n want {want:?}");
    }
    assert_eq!(
        got.tau_null == Vec7::zeros(),
        want.tau_null == Vec7::zeros(),
        "{what}: the null-space term is dropped by one and not the other"
    );
}

fn gains(k_null: f64) -> Gains {
    let mut p = Params::paper().law;
    p.nullspace_stiffness = k_null;
    Gains::new(&p)
}

// ---- tests ----

#[test]
fn the_law_agrees_with_the_nalgebra_formulation_on_random_inputs() {
    let mut r = rng();
    for k_null in [Params::paper().law.nullspace_stiffness, 0.0, 37.5] {
        let g = gains(k_null);
        for i in 0..20_000 {
            let c = case(&mut r, i % 12);
            let got = impedance(&g, &c.input());
            let want = reference_impedance(&g, &c.input());
            assert_agrees(&got, &want, 1e-12, &format!("case {i}, k_null {k_null}"));
        }
    }
}

#[test]
fn the_law_is_bit_identical_to_the_nalgebra_formulation() {
    // Same operations in the same order: not only close, equal (fixtures replay bit for bit).
    let mut r = rng();
    let g = gains(Params::paper().law.nullspace_stiffness);
    for i in 0..20_000 {
        let c = case(&mut r, i % 12);
        let got = impedance(&g, &c.input());
        let want = reference_impedance(&g, &c.input());
        let bits = |o: &LawOutput| {
            o.tau
                .iter()
                .chain(o.x_p.iter())
                .chain(o.x_r.iter())
                .chain(o.f_cmd.iter())
                .chain(o.tau_null.iter())
                .map(|v| v.to_bits())
                .collect::<Vec<u64>>()
        };
        assert_eq!(bits(&got), bits(&want), "case {i}");
    }
}

#[test]
fn singular_and_degenerate_jacobians_drop_the_null_space_term_like_the_oracle() {
    let g = gains(Params::paper().law.nullspace_stiffness);
    let mut r = rng();
    let q = Vec7::from_fn(|_, _| r.random_range(-2.0..2.0));
    let dq = Vec7::from_fn(|_, _| r.random_range(-1.0..1.0));
    let mut single = Jac::zeros();
    single[(0, 0)] = 1.0;
    let mut nan = Jac::from_fn(|_, _| r.random_range(-1.0..1.0));
    nan[(3, 2)] = f64::NAN;
    let mut inf = Jac::from_fn(|_, _| r.random_range(-1.0..1.0));
    inf[(1, 6)] = f64::INFINITY;
    let huge = Jac::from_fn(|_, _| r.random_range(-1.0..1.0)) * 1e200;
    for (name, j, dropped) in [
        ("zero", Jac::zeros(), true),
        ("one entry", single, true),
        ("nan", nan, true),
        ("inf", inf, true),
        ("huge (J J^T overflows)", huge, true),
        ("tiny", Jac::from_fn(|_, _| r.random_range(-1.0..1.0)) * 1e-150, false),
    ] {
        let got = nullspace_torque(&j, &q, &dq, &g);
        let want = reference_nullspace_torque(&j, &q, &dq, &g);
        assert_eq!(got == Vec7::zeros(), dropped, "{name}: {got:?}");
        assert_eq!(got == Vec7::zeros(), want == Vec7::zeros(), "{name}");
        assert!(max_abs_diff(&got, &want) <= 1e-12, "{name}: {got:?} vs {want:?}");
    }
    for i in 0..5_000 {
        for kind in [1, 2, 3, 4, 5] {
            let j = jacobian(&mut r, kind);
            let got = nullspace_torque(&j, &q, &dq, &g);
            let want = reference_nullspace_torque(&j, &q, &dq, &g);
            assert_eq!(got == Vec7::zeros(), want == Vec7::zeros(), "case {i}, kind {kind}");
            assert!(max_abs_diff(&got, &want) <= 1e-12, "case {i}, kind {kind}: {got:?} vs {want:?}");
        }
    }
}

#[test]
fn rotation_errors_near_pi_agree_with_the_oracle() {
    let g = gains(0.0);
    let mut r = rng();
    for i in 0..5_000 {
        let mut c = case(&mut r, 0);
        let a = axis(&mut r);
        let angle = std::f64::consts::PI - 10f64.powi(-(i % 16));
        c.o_r_d = rotation(&(a * angle)) * c.o_r_e;
        let got = impedance(&g, &c.input());
        let want = reference_impedance(&g, &c.input());
        assert_agrees(&got, &want, 1e-12, &format!("case {i}"));
    }
}
