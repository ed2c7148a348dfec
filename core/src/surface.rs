//! Potential contact point out of contact (method.md §4, S1–S2).
//!
//! ```text
//! c_p^O = p_E + R_E c_p
//! k points of S nearest c_p^O -> centroid s_bar, unit normal n_s (least-variance direction,
//!   signed so that n_s . (c_p^O - s_bar) > 0)
//! p_Pi  = c_p^O - n_s n_s^T (c_p^O - s_bar)                    (S1)
//! r_P   = (p_Pi - c_p^O) / |p_Pi - c_p^O|                      (S2)
//! r_P^E = R_E^T r_P, x dropped, normalised; theta_P = atan2(-y, z), clamped to +-Psi_p/2
//! ```
//! Work is bounded: a linear scan of at most `CAP` points keeping the `k <= MAX_K` nearest by
//! insertion, and a closed-form (trigonometric) 3x3 symmetric eigen-solve.
//!
//! Degenerate cases, all defined:
//! - fewer than 3 points: `None` (no plane can be estimated);
//! - collinear or coincident nearest points (plane undefined): the surface is treated as the
//!   line (or point) itself: `p_Pi` is the point of that line nearest `c_p^O`;
//! - probe centre on the plane (`|p_Pi - c_p^O| < 1e-9` m): `None`;
//! - tissue direction along x_E (its YZ part shorter than 1e-9): `theta_P = 0`, the arc centre.
//!
//! The caller (the estimator) treats `None` as "no geometric estimate" and holds `theta_C`.

use crate::types::{Mat3, Vec3, clampf};

/// Largest supported neighbour count `k`.
pub const MAX_K: usize = 32;

/// A stationary tissue surface point set in O, at most `CAP` points.
#[derive(Clone, Debug, Default)]
pub struct Surface<const CAP: usize> {
    points: heapless::Vec<[f64; 3], CAP>,
}

/// The potential contact point and its plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PotentialContact {
    /// `theta_P`, rad, clamped to the arc span.
    pub theta: f64,
    /// Projection of the probe centre onto the local plane, O, m (S1).
    pub o_p_pi: Vec3,
    /// Unit normal of the local plane, pointing to the probe centre, O.
    pub o_n_s: Vec3,
    /// Distance from the probe centre to the plane, m.
    pub distance: f64,
}

impl<const CAP: usize> Surface<CAP> {
    /// An empty surface.
    #[must_use]
    pub const fn new() -> Self {
        Self { points: heapless::Vec::new() }
    }

    /// Adds a point (O, m). A full set hands the point back.
    ///
    /// # Errors
    /// The point itself when the set holds `CAP` points already.
    pub fn push(&mut self, o_p: [f64; 3]) -> Result<(), [f64; 3]> {
        self.points.push(o_p)
    }

    /// Number of points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there are no points.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The points.
    #[must_use]
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    /// Potential contact point for the probe centre `o_c_p` and flange orientation `o_r_e`,
    /// from the `k` nearest points (`k` is clamped to `3..=MAX_K`). See the module docs for
    /// the degenerate cases.
    #[must_use]
    pub fn potential_contact(
        &self,
        o_c_p: &Vec3,
        o_r_e: &Mat3,
        k: usize,
        span: f64,
    ) -> Option<PotentialContact> {
        let k = k.clamp(3, MAX_K);
        let mut best_d = [f64::INFINITY; MAX_K];
        let mut best_p = [[0.0f64; 3]; MAX_K];
        let mut found = 0usize;
        for p in self.points.iter() {
            let d = (Vec3::from(*p) - o_c_p).norm_squared();
            if !d.is_finite() {
                continue;
            }
            // Insert into the sorted prefix of length min(found, k).
            let len = found.min(k);
            let worst =
                if len == k { best_d.get(k - 1).copied().unwrap_or(f64::INFINITY) } else { f64::INFINITY };
            if d >= worst {
                continue;
            }
            let mut i = len.min(k - 1);
            while i > 0 {
                let prev = best_d.get(i - 1).copied().unwrap_or(f64::INFINITY);
                if prev <= d {
                    break;
                }
                if let (Some(&pd), Some(&pp)) = (best_d.get(i - 1), best_p.get(i - 1)) {
                    if let Some(slot) = best_d.get_mut(i) {
                        *slot = pd;
                    }
                    if let Some(slot) = best_p.get_mut(i) {
                        *slot = pp;
                    }
                }
                i -= 1;
            }
            if let Some(slot) = best_d.get_mut(i) {
                *slot = d;
            }
            if let Some(slot) = best_p.get_mut(i) {
                *slot = *p;
            }
            found += 1;
        }
        let n = found.min(k);
        if n < 3 {
            return None;
        }
        let pts = best_p.get(..n)?;
        let inv = 1.0 / n as f64;
        let centroid = pts.iter().fold(Vec3::zeros(), |s, p| s + Vec3::from(*p)) * inv;
        let cov = pts.iter().fold(Mat3::zeros(), |s, p| {
            let d = Vec3::from(*p) - centroid;
            s + d * d.transpose()
        }) * inv;
        let to_centre = o_c_p - centroid;
        let (vals, vecs) = sym3_eigen(&cov);
        // Variances below (1 nm)^2 count as zero: coincident points or a line.
        const TINY: f64 = 1e-18;
        let scale = vals[2].max(0.0);
        let o_p_pi = if scale > TINY && vals[1] > (1e-12 * scale).max(TINY) {
            let mut normal = vecs.column(0).into_owned();
            if normal.dot(&to_centre) < 0.0 {
                normal = -normal;
            }
            o_c_p - normal * normal.dot(&to_centre)
        } else if scale > TINY {
            // Collinear: the nearest point of the principal line.
            let dir = vecs.column(2).into_owned();
            centroid + dir * dir.dot(&to_centre)
        } else {
            // Coincident points.
            centroid
        };
        let radial = o_p_pi - o_c_p;
        let distance = radial.norm();
        if distance.is_nan() || distance < 1e-9 {
            return None;
        }
        let o_r_p = radial / distance;
        let e_r = o_r_e.transpose() * o_r_p;
        let yz = libm::hypot(e_r.y, e_r.z);
        let half = 0.5 * span;
        let theta = if yz < 1e-9 { 0.0 } else { clampf(libm::atan2(-e_r.y, e_r.z), -half, half) };
        if !theta.is_finite() {
            return None;
        }
        Some(PotentialContact { theta, o_p_pi, o_n_s: -o_r_p, distance })
    }
}

/// Eigen-decomposition of a symmetric 3x3 matrix in closed form: eigenvalues ascending, and
/// the matrix whose columns are the matching unit eigenvectors. Bounded work (no iteration).
#[must_use]
pub fn sym3_eigen(a: &Mat3) -> ([f64; 3], Mat3) {
    let p1 = a.m12 * a.m12 + a.m13 * a.m13 + a.m23 * a.m23;
    let q = a.trace() / 3.0;
    let (l0, l1, l2) = if p1 <= 1e-30 * (a.m11 * a.m11 + a.m22 * a.m22 + a.m33 * a.m33) {
        let mut d = [a.m11, a.m22, a.m33];
        d.sort_unstable_by(|x, y| x.total_cmp(y));
        (d[0], d[1], d[2])
    } else {
        let p2 = (a.m11 - q) * (a.m11 - q) + (a.m22 - q) * (a.m22 - q) + (a.m33 - q) * (a.m33 - q) + 2.0 * p1;
        let p = libm::sqrt(p2 / 6.0);
        let b = (a - Mat3::identity() * q) / p;
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = libm::acos(r) / 3.0;
        let big = q + 2.0 * p * libm::cos(phi);
        let small = q + 2.0 * p * libm::cos(phi + 2.0 * core::f64::consts::PI / 3.0);
        (small, 3.0 * q - big - small, big)
    };
    let vals = [l0, l1, l2];
    // Eigenvectors: the largest cross product of rows of (A - l I); fall back for repeats.
    let v0 = eigvec(a, l0, None);
    let v2 = eigvec(a, l2, Some(&v0));
    let v1 = v2.cross(&v0);
    (vals, Mat3::from_columns(&[v0, v1, v2]))
}

fn eigvec(a: &Mat3, lambda: f64, orth: Option<&Vec3>) -> Vec3 {
    let m = a - Mat3::identity() * lambda;
    let (r0, r1, r2) = (m.row(0).transpose(), m.row(1).transpose(), m.row(2).transpose());
    let cands = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let mut best = Vec3::zeros();
    for c in cands {
        if c.norm_squared() > best.norm_squared() {
            best = c;
        }
    }
    let scale = m.norm().max(f64::MIN_POSITIVE);
    if best.norm() > 1e-10 * scale * scale {
        let v = best.normalize();
        return match orth {
            Some(o) => {
                let w = v - o * o.dot(&v);
                if w.norm() > 1e-6 { w.normalize() } else { any_orthogonal(o) }
            }
            None => v,
        };
    }
    // Repeated eigenvalue: any vector orthogonal to the other eigenspace, or to `orth`.
    match orth {
        Some(o) => {
            // Rows of m span the complement of the eigenspace; pick a direction orthogonal to
            // `o` and to the largest row.
            let mut row = r0;
            for r in [r1, r2] {
                if r.norm_squared() > row.norm_squared() {
                    row = r;
                }
            }
            let c = o.cross(&row);
            if c.norm() > 1e-12 { c.normalize() } else { any_orthogonal(o) }
        }
        None => {
            let mut row = r0;
            for r in [r1, r2] {
                if r.norm_squared() > row.norm_squared() {
                    row = r;
                }
            }
            if row.norm() > 0.0 { any_orthogonal(&row.normalize()) } else { Vec3::x() }
        }
    }
}

fn any_orthogonal(v: &Vec3) -> Vec3 {
    let other = if libm::fabs(v.x) < 0.9 { Vec3::x() } else { Vec3::y() };
    v.cross(&other).normalize()
}
