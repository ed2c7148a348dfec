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
use crate::geometry::so3_log;
use crate::types::{Jac, Mat3, Vec3, Vec6, Vec7};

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

// The arithmetic below is written out on arrays (nalgebra's column-major storage, one
// `[v; w]` column per joint) instead of nalgebra's generic products, views and Cholesky,
// with which the null-space term took about twice as long. It performs the same floating-point operations
// in the same order as the nalgebra formulation it replaced (kept as the oracle in
// `core/tests/law_oracle.rs`), so the outputs are bit for bit the same: every sum runs
// over its terms in nalgebra's order, divisions stay divisions. The one difference: the
// products with the structural zeros of `[r]x` are left out, which changes nothing for
// finite entries except, at most, the sign of an intermediate exact zero.

/// One joint's column of a 6x7 Jacobian, `[v_x, v_y, v_z, w_x, w_y, w_z]` (linear rows first).
type Col = [f64; 6];

/// A 6x7 Jacobian as its seven columns (nalgebra's storage of [`Jac`]).
type Cols = [Col; 7];

/// The lower triangle of a symmetric 6x6 matrix, row by row: `(0,0), (1,0), (1,1), (2,0), ..`.
type Lower6 = [f64; 21];

/// `a . b`, summed left to right.
#[inline(always)]
fn dot6(a: &Col, b: &[f64; 6]) -> f64 {
    let [a0, a1, a2, a3, a4, a5] = *a;
    let [b0, b1, b2, b3, b4, b5] = *b;
    a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3 + a4 * b4 + a5 * b5
}

/// `J x` over the columns: `sum_k J[:, k] x_k`, summed in joint order.
#[inline(always)]
fn mul_cols(j: &Cols, x: &[f64; 7]) -> [f64; 6] {
    let mut y = [0.0; 6];
    let mut terms = j.iter().zip(x);
    if let Some((c, &xk)) = terms.next() {
        for (yi, &a) in y.iter_mut().zip(c) {
            *yi = a * xk;
        }
    }
    for (c, &xk) in terms {
        for (yi, &a) in y.iter_mut().zip(c) {
            *yi += a * xk;
        }
    }
    y
}

/// `J^T v`: one dot product per column.
#[inline(always)]
fn mul_tr_cols(j: &Cols, v: &[f64; 6]) -> [f64; 7] {
    let mut y = [0.0; 7];
    for (yk, c) in y.iter_mut().zip(j) {
        *yk = dot6(c, v);
    }
    y
}

/// The contact Jacobian's columns (C3): linear rows `v - [r]x w`, angular rows unchanged.
#[inline(always)]
fn contact_cols(j_e: &Cols, r: &Vec3) -> Cols {
    let (rx, ry, rz) = (r.x, r.y, r.z);
    let mut j_c = *j_e;
    for c in &mut j_c {
        let [v0, v1, v2, w0, w1, w2] = *c;
        // Rows of [r]x = [[0, -rz, ry], [rz, 0, -rx], [-ry, rx, 0]] times w.
        let s0 = -rz * w1 + ry * w2;
        let s1 = rz * w0 + -rx * w2;
        let s2 = -ry * w0 + rx * w1;
        *c = [v0 - s0, v1 - s1, v2 - s2, w0, w1, w2];
    }
    j_c
}

/// `[f; m - r x f]` (C6).
#[inline(always)]
fn shift_wrench_arr(w: &[f64; 6], r: &Vec3) -> [f64; 6] {
    let [fx, fy, fz, mx, my, mz] = *w;
    let (rx, ry, rz) = (r.x, r.y, r.z);
    [fx, fy, fz, mx - (ry * fz - rz * fy), my - (rz * fx - rx * fz), mz - (rx * fy - ry * fx)]
}

/// `A B^T` for 3x3 matrices, each entry summed over `k` in order.
#[inline(always)]
fn mul_transpose3(a: &Mat3, b: &Mat3) -> Mat3 {
    let row = |i: [f64; 3], j: [f64; 3]| i[0] * j[0] + i[1] * j[1] + i[2] * j[2];
    let (a0, a1, a2) = ([a.m11, a.m12, a.m13], [a.m21, a.m22, a.m23], [a.m31, a.m32, a.m33]);
    let (b0, b1, b2) = ([b.m11, b.m12, b.m13], [b.m21, b.m22, b.m23], [b.m31, b.m32, b.m33]);
    Mat3::new(
        row(a0, b0),
        row(a0, b1),
        row(a0, b2),
        row(a1, b0),
        row(a1, b1),
        row(a1, b2),
        row(a2, b0),
        row(a2, b1),
        row(a2, b2),
    )
}

/// The lower triangle of `J J^T`, each entry summed over the joints in order.
#[inline(always)]
fn gram_lower(j: &Cols) -> Lower6 {
    let outer = |&[a, b, c, d, e, f]: &Col| -> Lower6 {
        [
            a * a,
            b * a,
            b * b,
            c * a,
            c * b,
            c * c,
            d * a,
            d * b,
            d * c,
            d * d,
            e * a,
            e * b,
            e * c,
            e * d,
            e * e,
            f * a,
            f * b,
            f * c,
            f * d,
            f * e,
            f * f,
        ]
    };
    let mut cols = j.iter();
    let mut g = cols.next().map_or([0.0; 21], outer);
    for c in cols {
        for (gi, p) in g.iter_mut().zip(outer(c)) {
            *gi += p;
        }
    }
    g
}

/// `sqrt(d)` for a usable Cholesky pivot: `None` for zero, negative or NaN.
#[inline(always)]
fn pivot(d: f64) -> Option<f64> {
    if d > 0.0 { Some(libm::sqrt(d)) } else { None }
}

/// `(J J^T)^-1 b` by the Cholesky factor `L L^T = J J^T` (unblocked, column by column) and
/// two triangular solves; `None` where `J J^T` is not positive definite.
#[inline(always)]
#[allow(clippy::many_single_char_names, clippy::similar_names)]
fn solve_gram(g: &Lower6, b: &[f64; 6]) -> Option<[f64; 6]> {
    let [
        a00,
        a10,
        a11,
        a20,
        a21,
        a22,
        a30,
        a31,
        a32,
        a33,
        a40,
        a41,
        a42,
        a43,
        a44,
        a50,
        a51,
        a52,
        a53,
        a54,
        a55,
    ] = *g;
    // L, column by column: l_ij = (a_ij - sum_{k<j} l_jk l_ik) / l_jj.
    let l00 = pivot(a00)?;
    let (l10, l20, l30, l40, l50) = (a10 / l00, a20 / l00, a30 / l00, a40 / l00, a50 / l00);
    let l11 = pivot(a11 - l10 * l10)?;
    let l21 = (a21 - l10 * l20) / l11;
    let l31 = (a31 - l10 * l30) / l11;
    let l41 = (a41 - l10 * l40) / l11;
    let l51 = (a51 - l10 * l50) / l11;
    let l22 = pivot(a22 - l20 * l20 - l21 * l21)?;
    let l32 = (a32 - l20 * l30 - l21 * l31) / l22;
    let l42 = (a42 - l20 * l40 - l21 * l41) / l22;
    let l52 = (a52 - l20 * l50 - l21 * l51) / l22;
    let l33 = pivot(a33 - l30 * l30 - l31 * l31 - l32 * l32)?;
    let l43 = (a43 - l30 * l40 - l31 * l41 - l32 * l42) / l33;
    let l53 = (a53 - l30 * l50 - l31 * l51 - l32 * l52) / l33;
    let l44 = pivot(a44 - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43)?;
    let l54 = (a54 - l40 * l50 - l41 * l51 - l42 * l52 - l43 * l53) / l44;
    let l55 = pivot(a55 - l50 * l50 - l51 * l51 - l52 * l52 - l53 * l53 - l54 * l54)?;
    // L y = b.
    let [b0, b1, b2, b3, b4, b5] = *b;
    let y0 = b0 / l00;
    let y1 = (b1 - y0 * l10) / l11;
    let y2 = (b2 - y0 * l20 - y1 * l21) / l22;
    let y3 = (b3 - y0 * l30 - y1 * l31 - y2 * l32) / l33;
    let y4 = (b4 - y0 * l40 - y1 * l41 - y2 * l42 - y3 * l43) / l44;
    let y5 = (b5 - y0 * l50 - y1 * l51 - y2 * l52 - y3 * l53 - y4 * l54) / l55;
    // L^T x = y; each dot product starts from +0 like nalgebra's.
    let x5 = y5 / l55;
    let x4 = (y4 - (0.0 + l54 * x5)) / l44;
    let x3 = (y3 - (0.0 + l43 * x4 + l53 * x5)) / l33;
    let x2 = (y2 - (0.0 + l32 * x3 + l42 * x4 + l52 * x5)) / l22;
    let x1 = (y1 - (0.0 + l21 * x2 + l31 * x3 + l41 * x4 + l51 * x5)) / l11;
    let x0 = (y0 - (0.0 + l10 * x1 + l20 * x2 + l30 * x3 + l40 * x4 + l50 * x5)) / l00;
    Some([x0, x1, x2, x3, x4, x5])
}

/// The null-space term on arrays (see [`nullspace_torque`]). Kept out of line: the C1–C8
/// path stays small when `k_null = 0`.
#[inline(never)]
fn nullspace_arr(j: &Cols, q: &[f64; 7], dq: &[f64; 7], gains: &Gains) -> [f64; 7] {
    let [qn] = gains.q_null.data.0;
    let mut raw = [0.0; 7];
    for (((r, &qn), &q), &dq) in raw.iter_mut().zip(&qn).zip(q).zip(dq) {
        *r = (qn - q) * gains.k_null - dq * gains.d_null;
    }
    let Some(task) = solve_gram(&gram_lower(j), &mul_cols(j, &raw)) else {
        return [0.0; 7];
    };
    let mut out = raw;
    for (o, jt) in out.iter_mut().zip(mul_tr_cols(j, &task)) {
        *o -= jt;
    }
    if out.iter().all(|v| v.is_finite()) { out } else { [0.0; 7] }
}

/// Shifts the E Jacobian to the contact point (C3): linear rows `J_v - [r]x J_w`.
#[must_use]
pub fn contact_jacobian(j_e: &Jac, r_ec: &Vec3) -> Jac {
    Jac::from_data(nalgebra::ArrayStorage(contact_cols(&j_e.data.0, r_ec)))
}

/// Refers a wrench at E to C (C6): `[f; m - r_EC x f]`.
#[must_use]
pub fn shift_wrench(o_f_e: &Vec6, r_ec: &Vec3) -> Vec6 {
    let [w] = o_f_e.data.0;
    Vec6::from(shift_wrench_arr(&w, r_ec))
}

/// Null-space posture torque (see the module docs). Zero where `J J^T` is singular.
#[must_use]
pub fn nullspace_torque(j_e: &Jac, q: &Vec7, dq: &Vec7, gains: &Gains) -> Vec7 {
    if gains.k_null == 0.0 {
        return Vec7::zeros();
    }
    let ([q], [dq]) = (q.data.0, dq.data.0);
    Vec7::from(nullspace_arr(&j_e.data.0, &q, &dq, gains))
}

crate::internal! {
/// Evaluates (C1)–(C8). Outside the crate only with the `internals` feature (not an API): an
/// application's torques come from [`crate::LoopBody::cycle`].
#[must_use]
fn impedance(gains: &Gains, input: &LawInput<'_>) -> LawOutput {
    let r_ec = input.o_p_c - input.o_p_e;
    let x_p = input.o_p_d - input.o_p_c;
    let x_r = so3_log(&mul_transpose3(input.o_r_d, input.o_r_e));
    let j_e = &input.j_e.data.0;
    let j_c = contact_cols(j_e, &r_ec);
    let ([q], [dq], [cor]) = (&input.q.data.0, &input.dq.data.0, &input.coriolis.data.0);
    // v_task = J_C qdot + [v_theta; 0] (C4), e_v = [v_d; w_d] - v_task (C5).
    let [v0, v1, v2, w0, w1, w2] = mul_cols(&j_c, dq);
    let [td] = &input.o_twist_d.data.0;
    let vt = input.o_v_theta;
    let v_task = [v0 + vt.x, v1 + vt.y, v2 + vt.z, w0, w1, w2];
    let [f_e] = &input.o_f_e.data.0;
    let f_ext = shift_wrench_arr(f_e, &r_ec);
    let x = [x_p.x, x_p.y, x_p.z, x_r.x, x_r.y, x_r.z];
    let ([k], [d]) = (&gains.k.data.0, &gains.d.data.0);
    // F_cmd = K x + D e_v + F_ext (C7).
    let mut f_cmd = [0.0; 6];
    for (((((f, &k), &x), &d), (&td, &v)), &fe) in
        f_cmd.iter_mut().zip(k).zip(&x).zip(d).zip(td.iter().zip(&v_task)).zip(&f_ext)
    {
        *f = k * x + d * (td - v) + fe;
    }
    // tau = J_C^T F_cmd + c + tau_null (C8), the posture term added last.
    let mut tau = mul_tr_cols(&j_c, &f_cmd);
    for (t, &c) in tau.iter_mut().zip(cor) {
        *t += c;
    }
    let tau_null = if gains.k_null == 0.0 { [0.0; 7] } else { nullspace_arr(j_e, q, dq, gains) };
    for (t, &n) in tau.iter_mut().zip(&tau_null) {
        *t += n;
    }
    LawOutput { tau: Vec7::from(tau), x_p, x_r, f_cmd: Vec6::from(f_cmd), tau_null: Vec7::from(tau_null) }
}
}
