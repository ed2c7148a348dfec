//! Fixed-size linear-algebra aliases, f64 throughout (method.md §3 "Numerics").

/// 3-vector.
pub type Vec3 = nalgebra::Vector3<f64>;
/// 6-vector, linear part first (`[v; w]` or `[f; m]`).
pub type Vec6 = nalgebra::Vector6<f64>;
/// 7-vector, one entry per FR3 joint.
pub type Vec7 = nalgebra::SVector<f64, 7>;
/// 3x3 matrix.
pub type Mat3 = nalgebra::Matrix3<f64>;
/// 6x6 matrix.
pub type Mat6 = nalgebra::Matrix6<f64>;
/// 7x7 matrix.
pub type Mat7 = nalgebra::SMatrix<f64, 7, 7>;
/// 6x7 geometric Jacobian, linear rows first, columns per joint.
pub type Jac = nalgebra::SMatrix<f64, 6, 7>;

/// True when every entry is finite.
#[must_use]
pub fn all_finite<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> bool {
    // No early exit: a branch-free reduction the compiler vectorises (the state check reads
    // 82 values every cycle; almost always all are finite).
    m.as_slice().iter().fold(true, |ok, v| ok & v.is_finite())
}

/// `v` limited to `[lo, hi]`; unlike `f64::clamp` it never panics (bad bounds are applied
/// in order: first `lo`, then `hi`). A NaN `v` gives `lo` (or `hi` if that is smaller).
#[must_use]
pub fn clampf(v: f64, lo: f64, hi: f64) -> f64 {
    v.max(lo).min(hi)
}
