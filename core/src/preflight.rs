//! Checks before motion: the robot state a motion would start from must be one the law can
//! act on (method.md §5, the Jacobian of C3; §6, the wrench the tare starts from).
//!
//! ```text
//! every entry of the state finite
//! J_E (6x7) of full rank:      sigma_min(J_E) = sqrt(lambda_min(J_E J_E^T)) >= JACOBIAN_SIGMA_MIN
//! the wrench at rest near the expected bias:  |f_ext - f_bias| <= rest_force_max
//! ```
//!
//! And on an end-effector load ([`check_load`]: the one configured, and the total the robot
//! reports it uses): finite; `0 <= m <= FR3_PAYLOAD`; centre of mass within `LOAD_COM_MAX` of
//! the flange; an inertia about the centre of mass that a body can have (symmetric, principal
//! moments `>= 0`, each at most the sum of the other two).
//!
//! An all-zero or rank-deficient Jacobian makes the impedance go limp without an error (a
//! libfranka release returned an all-zero zero Jacobian for the stiffness frame); a wrench at
//! rest far from the expected bias means a wrong end-effector load in Desk, a probe already
//! touching something, or a sensor fault — the tare would start from it.

use nalgebra::SymmetricEigen;

use crate::controller::RobotInput;
use crate::types::{Mat3, Mat6, Vec3, Vec6};

/// The FR3's rated payload, kg.
pub const FR3_PAYLOAD: f64 = 3.0;

/// Largest distance of a load's centre of mass from the flange accepted, m (a probe holder's is
/// a few centimetres; metres mean a unit or sign error).
pub const LOAD_COM_MAX: f64 = 0.3;

/// An end-effector load as the FCI takes it (`setLoad`) and reports it (`m_total`, ...).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Load {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the flange frame, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass, kg m^2, 3x3 column-major.
    pub inertia: [f64; 9],
}

/// What is implausible about a load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LoadProblem {
    /// An entry is NaN or infinite.
    NonFinite,
    /// Negative, or beyond [`FR3_PAYLOAD`], kg.
    Mass(f64),
    /// The centre of mass is this far from the flange (beyond [`LOAD_COM_MAX`]), m.
    CenterOfMass(f64),
    /// Not symmetric, a negative principal moment, or one larger than the sum of the other
    /// two (the principal moments, kg m^2).
    Inertia([f64; 3]),
}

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
    /// An end-effector load is implausible.
    ImplausibleLoad(LoadProblem),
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
            PreflightError::ImplausibleLoad(p) => match p {
                LoadProblem::NonFinite => f.write_str("the load has a NaN or infinite entry"),
                LoadProblem::Mass(m) => {
                    write!(
                        f,
                        "the load's mass {m:.3} kg is outside 0 ..= {FR3_PAYLOAD} kg (the FR3's payload)"
                    )
                }
                LoadProblem::CenterOfMass(d) => write!(
                    f,
                    "the load's centre of mass is {d:.3} m from the flange (more than {LOAD_COM_MAX} m: metres for millimetres?)"
                ),
                LoadProblem::Inertia(l) => write!(
                    f,
                    "the load's inertia is not a body's (principal moments {:.2e}, {:.2e}, {:.2e} kg m^2; symmetric, >= 0, each at most the sum of the others)",
                    l[0], l[1], l[2]
                ),
            },
            PreflightError::RestForce { deviation, limit } => write!(
                f,
                "the force at rest is {deviation:.1} N from the expected bias (limit {limit:.1} N): check the end-effector load in Desk and that the probe touches nothing"
            ),
        }
    }
}

/// The load checks of the module docs.
///
/// # Errors
/// [`PreflightError::ImplausibleLoad`] with the first problem found.
pub fn check_load(load: &Load) -> Result<(), PreflightError> {
    let bad = |p| Err(PreflightError::ImplausibleLoad(p));
    let finite = load.mass.is_finite()
        && load.com.iter().all(|v| v.is_finite())
        && load.inertia.iter().all(|v| v.is_finite());
    if !finite {
        return bad(LoadProblem::NonFinite);
    }
    if !(0.0..=FR3_PAYLOAD).contains(&load.mass) {
        return bad(LoadProblem::Mass(load.mass));
    }
    let d = Vec3::from(load.com).norm();
    if d > LOAD_COM_MAX {
        return bad(LoadProblem::CenterOfMass(d));
    }
    let i = Mat3::from_column_slice(&load.inertia);
    let scale = i.abs().max().max(1e-12);
    let tol = 1e-6 * scale + 1e-12;
    let sym = (i + i.transpose()) * 0.5;
    let ev = SymmetricEigen::new(sym).eigenvalues;
    let l = [ev.x, ev.y, ev.z];
    let asymmetric = (i - i.transpose()).abs().max() > tol;
    let negative = l.iter().any(|v| *v < -tol);
    let [a, b, c] = l;
    let triangle = a > b + c + tol || b > a + c + tol || c > a + b + tol;
    if asymmetric || negative || triangle {
        return bad(LoadProblem::Inertia(l));
    }
    Ok(())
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
