//! Probe and contact-frame geometry (method.md §1, G1–G3) and the SO(3) helpers the law needs.
//!
//! ```text
//! R_C     = R_E R_x(theta_C)                                   (G1)
//! p_C     = p_E + R_E (c_p + r_p R_x(theta_C) e3)              (G2)
//! v_theta = R_E ((thetadot_C e1) x (r_p R_x(theta_C) e3))      (G3)
//! ```
//! The arc lies in the YZ plane of E, centred at `c_p`; `theta_C` is measured from +z_E about
//! +x_E, so `R_x(t) e3 = [0, -sin t, cos t]`.

use crate::config::ProbeParams;
use crate::types::{Mat3, Vec3};

/// Rotation about x by `t` rad.
#[must_use]
pub fn rot_x(t: f64) -> Mat3 {
    let (s, c) = (libm::sin(t), libm::cos(t));
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// The skew matrix `[v]x`, so that `[v]x w = v x w`.
#[must_use]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `vee(log(R))`: the rotation vector (axis times angle in [0, pi]) of a rotation matrix.
///
/// Accurate near the identity (first-order series) and near pi (axis from the symmetric
/// part, sign from the antisymmetric part). The angle comes from `atan2(|w|/2, (tr-1)/2)`,
/// which keeps full precision everywhere. For a non-orthogonal input the result is the
/// rotation vector of the nearest-looking rotation and always finite for finite input.
#[must_use]
pub fn so3_log(r: &Mat3) -> Vec3 {
    let w = Vec3::new(r.m32 - r.m23, r.m13 - r.m31, r.m21 - r.m12);
    let s = 0.5 * w.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let angle = libm::atan2(s, c);
    if c < 0.0 && s < 1e-3 {
        // Near pi: n n^T = ((R + R^T)/2 - c I) / (1 - c); take the best-conditioned column.
        let sym = (r + r.transpose()) * 0.5 - Mat3::identity() * c;
        let denom = 1.0 - c;
        let d = [sym.m11, sym.m22, sym.m33];
        let (mut best, mut best_v) = (0usize, d[0]);
        for (i, &v) in d.iter().enumerate() {
            if v > best_v {
                best = i;
                best_v = v;
            }
        }
        let col = sym.column(best).into_owned();
        let norm = col.norm();
        if norm <= 0.0 || denom <= 0.0 {
            return Vec3::zeros();
        }
        let mut n = col / norm;
        if n.dot(&w) < 0.0 {
            n = -n;
        }
        return n * angle;
    }
    if s < 1e-8 {
        // theta / sin(theta) = 1 + theta^2 / 6 + O(theta^4)
        return w * (0.5 * (1.0 + angle * angle / 6.0));
    }
    w * (angle / (2.0 * s))
}

/// Point of the arc at `theta`, in E (G2 without the base transform).
#[must_use]
pub fn arc_point_e(probe: &ProbeParams, theta: f64) -> Vec3 {
    let c = Vec3::from(probe.e_c_p);
    c + Vec3::new(0.0, -libm::sin(theta), libm::cos(theta)) * probe.radius
}

/// Contact frame in O: `(p_C, R_C)` from the flange pose and `theta_C` (G1, G2).
#[must_use]
pub fn contact_pose(probe: &ProbeParams, o_p_e: &Vec3, o_r_e: &Mat3, theta: f64) -> (Vec3, Mat3) {
    // One sine and cosine for both (the same values `arc_point_e` and `rot_x` compute).
    let (s, c) = (libm::sin(theta), libm::cos(theta));
    let arc = Vec3::from(probe.e_c_p) + Vec3::new(0.0, -s, c) * probe.radius;
    (o_p_e + o_r_e * arc, o_r_e * Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
}

/// Velocity of the contact point along the arc caused by `thetadot`, in O (G3).
#[must_use]
pub fn arc_velocity(probe: &ProbeParams, o_r_e: &Mat3, theta: f64, theta_dot: f64) -> Vec3 {
    let radial = Vec3::new(0.0, -libm::sin(theta), libm::cos(theta)) * probe.radius;
    o_r_e * Vec3::new(theta_dot, 0.0, 0.0).cross(&radial)
}
