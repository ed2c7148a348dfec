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
//! Work is bounded: a linear scan of at most `CAP` points (after the previous cycle's `k`
//! neighbours, [`Surface::nearest_hinted`]) keeping the `k <= MAX_K` nearest by insertion of
//! their (distance, index), and a closed-form (trigonometric) 3x3 symmetric eigen-solve.
//!
//! The same search can be spread over cycles ([`Sweep`]): the query (`c_p^O`, `R_E`) is fixed
//! when a sweep begins, each [`Surface::sweep_step`] offers the next slice of the set, and
//! [`Surface::sweep_finish`] solves S1–S2 from the `k` kept. Since the `k` kept do not depend
//! on the order the points are offered in, a completed sweep answers exactly, bit for bit,
//! what [`Surface::potential_contact_hinted`] answers for the sweep's query; only the time of
//! the answer differs (the controller's schedule is in [`crate::controller`]).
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

    /// The `k` points nearest `o_c_p` (`k` clamped to `3..=MAX_K`, squared Euclidean
    /// distance, points whose distance is not finite skipped) into `out`, nearest first; equal
    /// distances in the order of the set. Returns how many were written (`min(k, finite)`).
    pub fn nearest(&self, o_c_p: &Vec3, k: usize, out: &mut [[f64; 3]; MAX_K]) -> usize {
        self.nearest_hinted(o_c_p, k, out, &mut NearestHint::default())
    }

    /// [`Surface::nearest`], trying the points of `hint` (the previous answer) first; `hint`
    /// is then set to this answer. The answer does not depend on the hint, only the work does.
    ///
    /// The `k` best are kept sorted by (squared distance, index), a strict total order, so
    /// the answer is the same whatever order the points are offered in. Offered first, last
    /// cycle's neighbours (the probe moves little in 1 ms) make the `k`-th distance nearly
    /// final before the pass over the set begins, so almost every point of the pass costs one
    /// distance and one comparison; an improving point costs at most `k` more comparisons
    /// and moves 16-byte entries, not the points. The hint only bounds the pass (the `k`-th
    /// of its distinct points): nothing is inserted twice, so the pass has no duplicate
    /// check. Bounded: `hint.len + CAP` offers.
    pub fn nearest_hinted(
        &self,
        o_c_p: &Vec3,
        k: usize,
        out: &mut [[f64; 3]; MAX_K],
        hint: &mut NearestHint,
    ) -> usize {
        let mut sel = self.bounded_by(hint, o_c_p, k);
        // The hot loop: one distance and one comparison per point, the bound in registers.
        let mut worst = sel.worst;
        for (i, p) in self.points.iter().enumerate() {
            let d = sq_dist(p, o_c_p);
            if before((d, i), worst) {
                sel.insert(d, i);
                worst = sel.worst;
            }
        }
        self.collect(&sel, out, hint)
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
        self.potential_contact_hinted(o_c_p, o_r_e, k, span, &mut NearestHint::default())
    }

    /// [`Surface::potential_contact`] with the neighbours from [`Surface::nearest_hinted`]:
    /// the same answer, bit for bit, with less work when `hint` holds the previous cycle's.
    #[must_use]
    pub fn potential_contact_hinted(
        &self,
        o_c_p: &Vec3,
        o_r_e: &Mat3,
        k: usize,
        span: f64,
        hint: &mut NearestHint,
    ) -> Option<PotentialContact> {
        let mut best_p = [[0.0f64; 3]; MAX_K];
        let n = self.nearest_hinted(o_c_p, k, &mut best_p, hint);
        plane(best_p.get(..n)?, o_c_p, o_r_e, span)
    }

    /// Begins a sweep (a search spread over calls) for the probe centre `o_c_p` and flange
    /// orientation `o_r_e`, which stay fixed until it finishes: the `k` kept are reset and the
    /// points of `hint` (the previous answer) bound the points to keep, as in
    /// [`Surface::nearest_hinted`]. Bounded: `hint.len` offers.
    pub fn sweep_begin(
        &self,
        sweep: &mut Sweep,
        o_c_p: &Vec3,
        o_r_e: &Mat3,
        k: usize,
        span: f64,
        hint: &NearestHint,
    ) {
        *sweep = Sweep {
            o_c_p: *o_c_p,
            o_r_e: *o_r_e,
            span,
            sel: self.bounded_by(hint, o_c_p, k),
            next: 0,
            active: true,
        };
    }

    /// An empty selection of `k` (clamped to `3..=MAX_K`) whose bound comes from `hint`: when
    /// the hint names `k` distinct points of the set with finite distances, the `k` nearest
    /// are all at or before the last of them in (distance, index), so nothing after it need
    /// be inserted; otherwise no bound. The hinted points themselves are not inserted (they
    /// come again in the pass), so the pass needs no duplicate check.
    fn bounded_by(&self, hint: &NearestHint, o_c_p: &Vec3, k: usize) -> Selection {
        let k = k.clamp(3, MAX_K);
        let mut offered = Selection::new(k);
        for &i in hint.idx.get(..hint.len).unwrap_or(&[]) {
            if let Some(p) = self.points.get(i) {
                offered.insert_distinct(sq_dist(p, o_c_p), i);
            }
        }
        let mut sel = Selection::new(k);
        if offered.n == k {
            // Strictly before (d_k, i_k + 1) is at or before (d_k, i_k); i_k < CAP.
            sel.worst = (offered.worst.0, offered.worst.1.saturating_add(1));
        }
        sel
    }

    /// Offers the next `count` points of the set to a begun sweep; returns true when every
    /// point has been offered (then [`Surface::sweep_finish`] answers). Bounded: `count`
    /// offers, each one distance, one comparison and at most one insertion.
    pub fn sweep_step(&self, sweep: &mut Sweep, count: usize) -> bool {
        self.sweep_step_bounded(sweep, count, usize::MAX)
    }

    /// [`Surface::sweep_step`] that also stops after `insertions` (at least 1) of the offered
    /// points have been inserted into the `k` kept: the slice's work is then at most `count`
    /// offers and `insertions` insertions whatever the order of the set, and it offers at
    /// least `min(count, insertions)` points, so a sweep of `len` points completes within
    /// `ceil(len / min(count, insertions))` calls. The points not offered come first in the
    /// next call; the answer of the completed sweep is the same.
    pub fn sweep_step_bounded(&self, sweep: &mut Sweep, count: usize, insertions: usize) -> bool {
        if !sweep.active {
            return false;
        }
        let start = sweep.next.min(self.points.len());
        let end = start.saturating_add(count).min(self.points.len());
        let c = sweep.o_c_p;
        let mut worst = sweep.sel.worst;
        let mut left = insertions.max(1);
        let mut next = end;
        for (i, p) in self.points.get(start..end).unwrap_or(&[]).iter().enumerate() {
            let d = sq_dist(p, &c);
            let i = start + i;
            if before((d, i), worst) {
                sweep.sel.insert(d, i);
                worst = sweep.sel.worst;
                left -= 1;
                if left == 0 {
                    next = i + 1;
                    break;
                }
            }
        }
        sweep.next = next;
        next == self.points.len()
    }

    /// True when a begun sweep has offered every point (then [`Surface::sweep_finish`]
    /// answers).
    #[must_use]
    pub fn sweep_complete(&self, sweep: &Sweep) -> bool {
        sweep.active && sweep.next >= self.points.len()
    }

    /// Ends a sweep: once every point has been offered, the potential contact point of the
    /// sweep's query from the `k` kept (the answer of [`Surface::potential_contact_hinted`]
    /// for that query, bit for bit), and `hint` set to those `k`. `None` when no sweep was
    /// begun, when it has not offered every point, or for the degenerate cases of the module
    /// docs. The sweep is inactive afterwards.
    pub fn sweep_finish(&self, sweep: &mut Sweep, hint: &mut NearestHint) -> Option<PotentialContact> {
        let complete = sweep.active && sweep.next >= self.points.len();
        sweep.active = false;
        if !complete {
            return None;
        }
        let mut best_p = [[0.0f64; 3]; MAX_K];
        let n = self.collect(&sweep.sel, &mut best_p, hint);
        plane(best_p.get(..n)?, &sweep.o_c_p, &sweep.o_r_e, sweep.span)
    }

    /// The points of `sel` into `out`, nearest first, and their indices into `hint`.
    fn collect(&self, sel: &Selection, out: &mut [[f64; 3]; MAX_K], hint: &mut NearestHint) -> usize {
        let chosen = sel.entries.get(..sel.n).unwrap_or(&[]);
        for ((o, h), &(_, i)) in out.iter_mut().zip(hint.idx.iter_mut()).zip(chosen) {
            if let Some(p) = self.points.get(i) {
                *o = *p;
            }
            *h = i;
        }
        hint.len = chosen.len();
        sel.n
    }
}

/// S1–S2 from the chosen points `pts` (nearest first) for the probe centre `o_c_p`.
fn plane(pts: &[[f64; 3]], o_c_p: &Vec3, o_r_e: &Mat3, span: f64) -> Option<PotentialContact> {
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let inv = 1.0 / n as f64;
    let centroid = pts.iter().fold(Vec3::zeros(), |s, p| s + Vec3::from(*p)) * inv;
    // The six distinct sums of the outer products (d d^T), each in point order.
    let mut c = [0.0f64; 6];
    for p in pts {
        let [px, py, pz] = *p;
        let [x, y, z] = [px - centroid.x, py - centroid.y, pz - centroid.z];
        let terms = [x * x, x * y, x * z, y * y, y * z, z * z];
        for (acc, t) in c.iter_mut().zip(terms) {
            *acc += t;
        }
    }
    let [xx, xy, xz, yy, yz, zz] = c.map(|v| v * inv);
    let cov = Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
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

/// The indices of the last answer of [`Surface::nearest_hinted`], to be offered first next
/// time. Any content is valid (indices past the set are ignored); the default is empty.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NearestHint {
    idx: [usize; MAX_K],
    len: usize,
}

/// A potential-contact-point search spread over calls ([`Surface::sweep_begin`],
/// [`Surface::sweep_step`], [`Surface::sweep_finish`]): the fixed query, the `k` nearest
/// offered so far and the next point to offer. The default is no sweep.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sweep {
    /// Probe centre `c_p^O` of the query, O, m.
    o_c_p: Vec3,
    /// Flange orientation `R_E` of the query.
    o_r_e: Mat3,
    /// Arc span `Psi_p`, rad.
    span: f64,
    sel: Selection,
    /// Index of the next point to offer.
    next: usize,
    /// Begun and not yet finished.
    active: bool,
}

impl Sweep {
    /// True between [`Surface::sweep_begin`] and [`Surface::sweep_finish`].
    #[must_use]
    pub fn is_active(&self) -> bool {
        self.active
    }
}

/// The `k` best (squared distance, index) offered so far, sorted.
#[derive(Clone, Copy, Debug)]
struct Selection {
    entries: [(f64, usize); MAX_K],
    n: usize,
    k: usize,
    /// The `k`-th entry once `k` are selected, else `(inf, usize::MAX)`, which every finite
    /// distance precedes.
    worst: (f64, usize),
}

/// `(p - c).norm_squared()` as nalgebra evaluates it for a 3-vector (`(x^2 + y^2) + z^2`),
/// without building the vector.
#[inline(always)]
fn sq_dist(p: &[f64; 3], c: &Vec3) -> f64 {
    let [x, y, z] = [p[0] - c.x, p[1] - c.y, p[2] - c.z];
    x * x + y * y + z * z
}

/// Strict total order on (squared distance, index): nearer first, then the earlier point.
fn before(a: (f64, usize), b: (f64, usize)) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

impl Default for Selection {
    fn default() -> Self {
        Self::new(3)
    }
}

impl Selection {
    fn new(k: usize) -> Self {
        Self { entries: [(f64::INFINITY, usize::MAX); MAX_K], n: 0, k, worst: (f64::INFINITY, usize::MAX) }
    }

    /// Inserts `(d, i)` unless it is not finite or not before the bound (`worst`). The
    /// caller offers each index once. At most `k` comparisons and 16-byte moves.
    #[inline(never)]
    fn insert(&mut self, d: f64, i: usize) {
        let e = (d, i);
        if !d.is_finite() || !before(e, self.worst) {
            return;
        }
        // Shift the entries after `e` up by one (the last falls off when full).
        let mut j = self.n.min(self.k - 1);
        while j > 0 {
            let Some(&prev) = self.entries.get(j - 1) else { break };
            if before(prev, e) {
                break;
            }
            if let Some(slot) = self.entries.get_mut(j) {
                *slot = prev;
            }
            j -= 1;
        }
        if let Some(slot) = self.entries.get_mut(j) {
            *slot = e;
        }
        if self.n < self.k {
            self.n += 1;
        }
        if self.n == self.k {
            self.worst = self.entries.get(self.k - 1).copied().unwrap_or((f64::INFINITY, usize::MAX));
        }
    }

    /// [`Selection::insert`] for indices that may be offered more than once (a hint may hold
    /// anything): an index already in is not inserted again.
    fn insert_distinct(&mut self, d: f64, i: usize) {
        let chosen = self.entries.get(..self.n).unwrap_or(&[]);
        if !chosen.iter().any(|c| c.1 == i) {
            self.insert(d, i);
        }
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
