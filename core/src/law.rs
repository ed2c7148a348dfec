//! Contact-aware Cartesian impedance law (method.md §5, C1–C8).
//!
//! ```text
//! x_p    = p_d - p_C                                   (C1)
//! x_R    = vee(log(R_d R_E^T))                         (C2)  orientation of E
//! r_EC   = p_C - p_E
//! J_C    = [[I, -[r_EC]x], [0, I]] J_E                 (C3)
//! v_task = J_C qdot + [v_theta; 0]                     (C4)
//! e_v    = [v_d; w_d] - v_task                         (C5)
//! F_ext  = [f_E; m_E - r_EC x f_E]                     (C6)
//! F_cmd  = K [x_p; x_R] + D e_v + F_ext                (C7)
//! tau    = J_C^T F_cmd + c(q, qdot) + tau_null         (C8)
//! ```
//! Everything is expressed in the base frame O. `F_ext` follows the FCI `O_F_ext_hat_K`
//! convention (the wrench the robot applies to the environment, K = E), already tared and
//! filtered by the caller. `D = 2 zeta sqrt(K M_d)` per axis.
//!
//! Null space: `tau_null = (I - J_E^T (J_E J_E^T)^-1 J_E) (k_n (q_n - q) - 2 sqrt(k_n) qdot)`.
//! The projector annihilates every component that maps to a task-space wrench through the
//! pseudo-inverse, so the posture term cannot disturb the task. J_C spans the same row space
//! as J_E. Where `J_E J_E^T` is not positive definite (a singular arm) the term is zero.

use crate::config::LawParams;
use crate::geometry::{skew, so3_log};
use crate::types::{Jac, Mat3, Mat6, Vec3, Vec6, Vec7};

/// Gains derived once from [`LawParams`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Stiffness diagonal `K` (C7), in O, ordered `[x, y, z, rx, ry, rz]` like `[x_p; x_R]`:
    /// N/m for the three translations, N m/rad for the three rotations.
    pub k: Vec6,
    /// Damping diagonal `D = 2 zeta sqrt(K M_d)` (C7), in O, ordered `[x, y, z, rx, ry, rz]`
    /// like `e_v = [v; w]`: N s/m for the three translations, N m s/rad for the three rotations.
    pub d: Vec6,
    /// Null-space joint stiffness `k_n`, the same for every joint, N m/rad.
    pub k_null: f64,
    /// Null-space joint damping `2 sqrt(k_n)`, the same for every joint, N m s/rad.
    pub d_null: f64,
    /// Null-space posture `q_n`, joint space, one entry per FR3 joint (1 to 7), rad.
    pub q_null: Vec7,
}

impl Gains {
    /// `D = 2 zeta sqrt(K M_d)`, `d_null = 2 sqrt(k_null)`.
    #[must_use]
    pub fn new(p: &LawParams) -> Self {
        let k = Vec6::from(p.stiffness);
        let m = Vec6::from(p.inertia);
        let d = k.zip_map(&m, |k, m| 2.0 * p.damping_ratio * libm::sqrt(k * m));
        Self {
            k,
            d,
            k_null: p.nullspace_stiffness,
            d_null: 2.0 * libm::sqrt(p.nullspace_stiffness),
            q_null: Vec7::from(p.q_nullspace),
        }
    }
}

/// Inputs of one evaluation of the law, all in O.
#[derive(Clone, Copy, Debug)]
pub struct LawInput<'a> {
    /// Flange (E) position, m.
    pub o_p_e: &'a Vec3,
    /// Flange orientation.
    pub o_r_e: &'a Mat3,
    /// Contact point (G2), m.
    pub o_p_c: &'a Vec3,
    /// Arc velocity of the contact point (G3), m/s.
    pub o_v_theta: &'a Vec3,
    /// Zero Jacobian of E, linear rows first.
    pub j_e: &'a Jac,
    /// Joint positions, rad.
    pub q: &'a Vec7,
    /// Joint velocities, rad/s.
    pub dq: &'a Vec7,
    /// Coriolis torques, N m.
    pub coriolis: &'a Vec7,
    /// Desired contact point, m.
    pub o_p_d: &'a Vec3,
    /// Desired E orientation.
    pub o_r_d: &'a Mat3,
    /// Desired twist `[v_d; w_d]`, m/s and rad/s.
    pub o_twist_d: &'a Vec6,
    /// Tared, filtered external wrench at E `[f_E; m_E]` (FCI convention), N and N m.
    pub o_f_e: &'a Vec6,
}

/// Result of the law with its intermediate terms (for telemetry and tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawOutput {
    /// Joint torques (without gravity), N m.
    pub tau: Vec7,
    /// Position error `x_p`, m.
    pub x_p: Vec3,
    /// Orientation error `x_R`, rad.
    pub x_r: Vec3,
    /// Commanded wrench `F_cmd` at C, N and N m.
    pub f_cmd: Vec6,
    /// Null-space torque, N m.
    pub tau_null: Vec7,
}

/// Shifts the E Jacobian to the contact point (C3): linear rows `J_v - [r]x J_w`.
#[must_use]
pub fn contact_jacobian(j_e: &Jac, r_ec: &Vec3) -> Jac {
    let jv = j_e.fixed_rows::<3>(0);
    let jw = j_e.fixed_rows::<3>(3);
    let mut j_c = *j_e;
    j_c.fixed_rows_mut::<3>(0).copy_from(&(jv - skew(r_ec) * jw));
    j_c
}

/// Refers a wrench at E to C (C6): `[f; m - r_EC x f]`.
#[must_use]
pub fn shift_wrench(o_f_e: &Vec6, r_ec: &Vec3) -> Vec6 {
    let f = o_f_e.fixed_rows::<3>(0).into_owned();
    let m = o_f_e.fixed_rows::<3>(3).into_owned();
    let mc = m - r_ec.cross(&f);
    Vec6::new(f.x, f.y, f.z, mc.x, mc.y, mc.z)
}

/// Null-space posture torque (see the module docs). Zero where `J J^T` is singular.
#[must_use]
pub fn nullspace_torque(j_e: &Jac, q: &Vec7, dq: &Vec7, gains: &Gains) -> Vec7 {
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

/// Evaluates (C1)–(C8).
#[must_use]
pub fn impedance(gains: &Gains, input: &LawInput<'_>) -> LawOutput {
    let r_ec = input.o_p_c - input.o_p_e;
    let x_p = input.o_p_d - input.o_p_c;
    let x_r = so3_log(&(input.o_r_d * input.o_r_e.transpose()));
    let j_c = contact_jacobian(input.j_e, &r_ec);
    let mut v_task = j_c * input.dq;
    let mut v_lin = v_task.fixed_rows_mut::<3>(0);
    v_lin += input.o_v_theta;
    let e_v = input.o_twist_d - v_task;
    let f_ext = shift_wrench(input.o_f_e, &r_ec);
    let x = Vec6::new(x_p.x, x_p.y, x_p.z, x_r.x, x_r.y, x_r.z);
    let f_cmd = gains.k.component_mul(&x) + gains.d.component_mul(&e_v) + f_ext;
    let tau_null = nullspace_torque(input.j_e, input.q, input.dq, gains);
    let tau = j_c.transpose() * f_cmd + input.coriolis + tau_null;
    LawOutput { tau, x_p, x_r, f_cmd, tau_null }
}
