//! Checks before motion: the robot state a motion would start from must be one the law can
//! act on (method.md §5, the Jacobian of C3; §6, the wrench the tare starts from).
//!
//! ```text
//! every entry of the state finite
//! J_E (6x7) of full rank:      sigma_min(J_E) = sqrt(lambda_min(J_E J_E^T)) >= JACOBIAN_SIGMA_MIN
//! the wrench at rest near the expected bias:  |f_ext - f_bias| <= rest_force_max
//! ```
//!
//! An all-zero or rank-deficient Jacobian makes the impedance go limp without an error (a
//! libfranka release returned an all-zero zero Jacobian for the stiffness frame); a wrench at
//! rest far from the expected bias means a wrong end-effector load in Desk, a probe already
//! touching something, or a sensor fault — the tare would start from it.

use nalgebra::SymmetricEigen;

use crate::controller::RobotInput;
use crate::types::{Mat6, Vec3, Vec6};

/// Smallest singular value of `J_E` accepted, m/rad (or rad/rad): far below any pose the FR3
/// reaches away from its singularities (about 0.1 at the ready pose), far above rounding.
pub const JACOBIAN_SIGMA_MIN: f64 = 1e-3;

/// Why a motion may not start from a state.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PreflightError {
    /// Some entry of the robot state is NaN or infinite.
    NonFiniteState,
    /// The zero Jacobian of E is all zeros.
    ZeroJacobian,
    /// The zero Jacobian of E is (numerically) rank-deficient.
    SingularJacobian {
        /// Its smallest singular value.
        sigma_min: f64,
    },
    /// The force at rest is far from the expected bias.
    RestForce {
        /// `|f_ext - f_bias|`, N.
        deviation: f64,
        /// The limit, N.
        limit: f64,
    },
}

impl core::fmt::Display for PreflightError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PreflightError::NonFiniteState => f.write_str("the robot state has a NaN or infinite entry"),
            PreflightError::ZeroJacobian => {
                f.write_str("the zero Jacobian of E is all zeros (robot model or library fault)")
            }
            PreflightError::SingularJacobian { sigma_min } => write!(
                f,
                "the zero Jacobian of E is rank-deficient (smallest singular value {sigma_min:.2e}): a singular pose or a model fault"
            ),
            PreflightError::RestForce { deviation, limit } => write!(
                f,
                "the force at rest is {deviation:.1} N from the expected bias (limit {limit:.1} N): check the end-effector load in Desk and that the probe touches nothing"
            ),
        }
    }
}

/// The checks of the module docs on the state a motion would start from; `o_f_bias` is the
/// expected wrench at rest (the tare's initial offset), `rest_force_max` the allowed
/// deviation of its force part, N.
///
/// # Errors
/// The first check that fails, as [`PreflightError`].
pub fn preflight(input: &RobotInput, o_f_bias: &Vec6, rest_force_max: f64) -> Result<(), PreflightError> {
    if !input.is_finite() {
        return Err(PreflightError::NonFiniteState);
    }
    if input.j_e.iter().all(|v| *v == 0.0) {
        return Err(PreflightError::ZeroJacobian);
    }
    let jjt: Mat6 = input.j_e * input.j_e.transpose();
    let lambda_min = SymmetricEigen::new(jjt).eigenvalues.iter().copied().fold(f64::INFINITY, f64::min);
    let sigma_min = libm::sqrt(lambda_min.max(0.0));
    if sigma_min.is_nan() || sigma_min < JACOBIAN_SIGMA_MIN {
        return Err(PreflightError::SingularJacobian { sigma_min });
    }
    let d: Vec3 = (input.o_f_ext - o_f_bias).fixed_rows::<3>(0).into_owned();
    let deviation = d.norm();
    if deviation.is_nan() || deviation > rest_force_max {
        return Err(PreflightError::RestForce { deviation, limit: rest_force_max });
    }
    Ok(())
}
