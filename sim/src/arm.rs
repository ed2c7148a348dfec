//! The simulated FR3 arm: rigid-body dynamics from the FR3 URDF, joint friction, torque limits
//! and a fixed-step semi-implicit Euler integrator.
//!
//! ```text
//! (M(q) + A) qdd = sat(tau_cmd) + J_E(q)^T F_contact - c(q, qd) - tau_f(qd)
//! tau_f,i(qd) = f_c,i tanh(qd_i / v_s,i) + b_i qd_i
//! ```
//!
//! - `M`, `c = C(q, qd) qd` and `J_E` come from `franka::Model::from_urdf` over the committed
//!   `robot/fr3.urdf` (franka-rs 0.4, the same evaluator the real bridge gets from
//!   `Robot::load_model`). Gravity is absent: the FR3 compensates it itself, as on the real
//!   robot, so the command `tau_cmd` is the controller's torque without gravity.
//! - `A = diag(armature)`: the drives' rotor inertia reflected through the gears (`N^2 J_rotor`,
//!   with gear ratios of order 100 and rotor inertias of order 1e-5 kg m^2), which the URDF's
//!   link inertias do not contain. Default 0.1 kg m^2 on every joint, the value franka-sim
//!   1.1.7 and its MJCF of the FR3 use (`robot/README.md` of the shared references). Without
//!   it the bare wrist (joint 7: 2.5e-4 kg m^2) is so light that no 1 kHz controller with the
//!   paper's rotational damping could hold it — which the real arm, with its rotors, does.
//! - `F_contact = [f; m]` is the wrench the environment applies to the probe, in O, with the
//!   moment about the origin of E, so `J_E^T F_contact` is its joint-space image (`J_E` is the
//!   zero Jacobian of E: linear rows first).
//! - Friction: the smoothed Coulomb term is the sigmoid model identified on the Franka Emika
//!   Panda by Gaz, Cognetti, Oliva, Robuffo Giordano and De Luca, "Dynamic identification of
//!   the Franka Emika Panda robot with retrieval of feasible parameters using penalty-based
//!   optimization", IEEE RA-L 4(4), 2019, Table: `tau_f = phi1 / (1 + exp(-phi2 (qd + phi3)))
//!   - const`. With the small offset `phi3` dropped this is `(phi1 / 2) tanh(phi2 qd / 2)`,
//!   so `f_c = phi1 / 2` and `v_s = 2 / phi2`. No friction set is published for the FR3; the
//!   Panda's is the nearest identified arm of the same family. The viscous term `b` is an
//!   assumption (0.05 N m s/rad on every joint), small next to the sigmoid's low-speed slope
//!   (`phi1 phi2 / 4` = 0.7–1.9 N m s/rad).
//! - Torque limits: the command is clamped to the FR3's rated joint torques
//!   (87, 87, 87, 87, 12, 12, 12 N m, `<limit effort>` in the URDF). A real FR3 would stop with
//!   a limit violation instead; the controller's safety layer is expected never to get there.
//! - Joint position and velocity limits are not enforced (they are reported by the caller if
//!   needed; none of the paper's protocols comes near them).
//!
//! Integrator: the command is held over one control period `dt` (1 ms, the FCI rate) and
//! integrated in `substeps` equal sub-steps of semi-implicit (symplectic) Euler
//! (`qd += h qdd; q += h qd`), re-evaluating the model and the contact wrench each sub-step.
//! The stiffest terms are the contact and the regularised tangential friction (see
//! `phantom`): an effective translational damping `mu F / v_s` of order 10^3 N s/m against an
//! end-point mass of order 1 kg needs `h` well under 2 m / c ~ 1 ms; the default of 4
//! sub-steps (h = 0.25 ms) keeps `c h / m` below 0.5.
//!
//! Probe mount ([`Mount`]): `F_T_EE` places E relative to the flange (default: E = flange),
//! and the probe's arc centre `c_p` is given in E. The default `c_p = (0, 0, 0.05)` m with
//! `r_p = 0.05` m puts the arc's lowest point (theta = 0) 0.10 m along +z of the flange, a
//! typical length for a convex probe in a printed holder. The stiffness frame K is E
//! (`EE_T_K = I`), as the bridge must configure it (method.md §5).

use franka::{Frame, Model};
use nalgebra::{Cholesky, Matrix3, SMatrix, Vector3};

use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};

/// The FR3 URDF committed in `robot/` (Apache-2.0, see `robot/NOTICE`).
pub const FR3_URDF: &str = include_str!("../../robot/fr3.urdf");

/// The 7x7 mass matrix type.
pub type Mat7 = SMatrix<f64, 7, 7>;

/// Errors building the arm.
#[derive(Debug)]
pub enum ArmError {
    /// The URDF did not parse into a seven-axis arm (franka-rs message).
    Model(String),
    /// A parameter is out of range (name).
    InvalidParameter(&'static str),
}

impl std::fmt::Display for ArmError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ArmError::Model(m) => write!(f, "robot model: {m}"),
            ArmError::InvalidParameter(p) => write!(f, "invalid arm parameter {p}"),
        }
    }
}

impl std::error::Error for ArmError {}

/// Joint friction parameters (module docs give the source).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    /// Coulomb amplitude `f_c` per joint, N m.
    pub coulomb: [f64; 7],
    /// Smoothing velocity `v_s` of the Coulomb term, rad/s.
    pub smoothing: [f64; 7],
    /// Viscous coefficient `b` per joint, N m s/rad.
    pub viscous: [f64; 7],
}

impl Friction {
    /// No friction at all (for energy tests).
    pub const NONE: Friction = Friction { coulomb: [0.0; 7], smoothing: [1.0; 7], viscous: [0.0; 7] };

    /// Gaz et al. (RA-L 2019) Panda sigmoid friction: `phi1 / 2` and `2 / phi2`, plus an assumed
    /// viscous 0.05 N m s/rad.
    #[must_use]
    pub fn panda_identified() -> Self {
        const PHI1: [f64; 7] = [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489];
        const PHI2: [f64; 7] = [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336];
        let mut f = Friction { coulomb: [0.0; 7], smoothing: [0.0; 7], viscous: [0.05; 7] };
        for i in 0..7 {
            f.coulomb[i] = PHI1[i] / 2.0;
            f.smoothing[i] = 2.0 / PHI2[i];
        }
        f
    }

    /// Friction torque opposing `dq`, N m.
    #[must_use]
    pub fn torque(&self, dq: &Vec7) -> Vec7 {
        Vec7::from_fn(|i, _| self.coulomb[i] * (dq[i] / self.smoothing[i]).tanh() + self.viscous[i] * dq[i])
    }
}

/// Where the probe sits on the flange.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mount {
    /// `F_T_EE`: pose of E in the flange frame, 4x4 homogeneous, column-major (libfranka order).
    pub f_t_ee: [f64; 16],
    /// Arc centre of curvature `c_p` in E, m.
    pub e_c_p: [f64; 3],
    /// Arc radius `r_p`, m (paper: 0.050).
    pub radius: f64,
    /// Arc span `Psi_p`, rad (paper: 48 deg).
    pub span: f64,
}

/// The 4x4 identity, column-major.
pub const IDENTITY_16: [f64; 16] =
    [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];

impl Default for Mount {
    /// E at the flange; `c_p = (0, 0, 0.05)` m so the lowest arc point is 0.10 m along +z_E.
    fn default() -> Self {
        Mount { f_t_ee: IDENTITY_16, e_c_p: [0.0, 0.0, 0.05], radius: 0.050, span: 48f64.to_radians() }
    }
}

impl Mount {
    /// The core's probe parameters for this mount.
    #[must_use]
    pub fn probe_params(&self) -> contactus_core::config::ProbeParams {
        contactus_core::config::ProbeParams { radius: self.radius, span: self.span, e_c_p: self.e_c_p }
    }
}

/// Payload carried by the flange (probe + holder), as libfranka's `m_total`, `F_x_Ctotal`,
/// `I_total` expect them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Payload {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the flange frame, m.
    pub f_x_c: [f64; 3],
    /// Inertia about the centre of mass, flange axes, column-major, kg m^2.
    pub inertia: [f64; 9],
}

impl Payload {
    /// A convex probe with its cable and a printed holder: about 0.3 kg, centre of mass 0.05 m
    /// along the flange axis, a solid 0.06 m x 0.1 m cylinder's inertia (assumption; a typical
    /// abdominal convex probe weighs 0.15–0.25 kg).
    #[must_use]
    pub fn probe() -> Self {
        let m: f64 = 0.3;
        let (r, h) = (0.03_f64, 0.10_f64);
        let ixx = m * (3.0 * r * r + h * h) / 12.0;
        let izz = m * r * r / 2.0;
        Payload { mass: m, f_x_c: [0.0, 0.0, 0.05], inertia: [ixx, 0.0, 0.0, 0.0, ixx, 0.0, 0.0, 0.0, izz] }
    }

    /// No payload.
    pub const NONE: Payload = Payload { mass: 0.0, f_x_c: [0.0; 3], inertia: [0.0; 9] };
}

/// Arm parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmParams {
    /// Control period over which a command is held, s (FCI: 0.001).
    pub dt: f64,
    /// Integrator sub-steps per control period.
    pub substeps: u32,
    /// Joint friction.
    pub friction: Friction,
    /// Per-joint torque bound applied to the command, N m.
    pub tau_max: [f64; 7],
    /// Flange payload.
    pub payload: Payload,
    /// Reflected rotor inertia per joint added to the mass matrix, kg m^2.
    pub armature: [f64; 7],
    /// Probe mount.
    pub mount: Mount,
}

impl Default for ArmParams {
    fn default() -> Self {
        ArmParams {
            dt: 0.001,
            substeps: 4,
            friction: Friction::panda_identified(),
            tau_max: contactus_core::config::FR3_TAU_MAX,
            payload: Payload::probe(),
            armature: [0.1; 7],
            mount: Mount::default(),
        }
    }
}

impl ArmParams {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`ArmError::InvalidParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<(), ArmError> {
        if !(self.dt > 0.0 && self.dt <= 0.01) {
            return Err(ArmError::InvalidParameter("dt"));
        }
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(ArmError::InvalidParameter("substeps"));
        }
        if !self.friction.smoothing.iter().all(|v| *v > 0.0) {
            return Err(ArmError::InvalidParameter("friction.smoothing"));
        }
        if !self.armature.iter().all(|v| *v >= 0.0) {
            return Err(ArmError::InvalidParameter("armature"));
        }
        if !self.tau_max.iter().all(|v| *v > 0.0) {
            return Err(ArmError::InvalidParameter("tau_max"));
        }
        if !(self.mount.radius > 0.0 && self.mount.span > 0.0 && self.mount.span < std::f64::consts::PI) {
            return Err(ArmError::InvalidParameter("mount"));
        }
        Ok(())
    }
}

/// Kinematic state of E, as the robot would report it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Position of E in O, m.
    pub o_p_e: Vec3,
    /// Orientation of E in O.
    pub o_r_e: Mat3,
    /// Zero Jacobian of E (6x7, linear rows first), in O.
    pub j_e: Jac,
    /// Twist of E in O, `[v; w]`, m/s and rad/s.
    pub o_twist_e: Vec6,
}

/// The simulated arm.
pub struct SimArm {
    model: Model,
    params: ArmParams,
    q: [f64; 7],
    dq: [f64; 7],
    t: f64,
}

impl std::fmt::Debug for SimArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimArm").field("q", &self.q).field("dq", &self.dq).field("t", &self.t).finish()
    }
}

/// A column-major 4x4 homogeneous matrix as (p, R).
#[must_use]
pub fn split_pose(t: &[f64; 16]) -> (Vec3, Mat3) {
    let r = Matrix3::new(t[0], t[4], t[8], t[1], t[5], t[9], t[2], t[6], t[10]);
    (Vector3::new(t[12], t[13], t[14]), r)
}

impl SimArm {
    /// An arm at rest at `q0`.
    ///
    /// # Errors
    /// [`ArmError`] if the parameters are out of range or the URDF does not parse.
    pub fn new(params: ArmParams, q0: [f64; 7]) -> Result<Self, ArmError> {
        params.validate()?;
        let model = Model::from_urdf(FR3_URDF).map_err(|e| ArmError::Model(e.to_string()))?;
        Ok(SimArm { model, params, q: q0, dq: [0.0; 7], t: 0.0 })
    }

    /// Parameters.
    #[must_use]
    pub fn params(&self) -> &ArmParams {
        &self.params
    }

    /// Joint positions, rad.
    #[must_use]
    pub fn q(&self) -> Vec7 {
        Vec7::from(self.q)
    }

    /// Joint velocities, rad/s.
    #[must_use]
    pub fn dq(&self) -> Vec7 {
        Vec7::from(self.dq)
    }

    /// Simulated time, s.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Overwrites the joint state (for tests and initial conditions).
    pub fn set_state(&mut self, q: [f64; 7], dq: [f64; 7]) {
        self.q = q;
        self.dq = dq;
    }

    /// The franka-rs model.
    #[must_use]
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Pose of E at `q`: `(o_p_e, o_r_e)`.
    #[must_use]
    pub fn pose_at(&self, q: &[f64; 7]) -> (Vec3, Mat3) {
        split_pose(&self.model.pose_q(Frame::EndEffector, q, &self.params.mount.f_t_ee, &IDENTITY_16))
    }

    /// Zero Jacobian of E at `q` (6x7, linear rows first).
    #[must_use]
    pub fn jacobian_at(&self, q: &[f64; 7]) -> Jac {
        let j = self.model.zero_jacobian_q(Frame::EndEffector, q, &self.params.mount.f_t_ee, &IDENTITY_16);
        Jac::from_column_slice(&j)
    }

    /// Mass matrix at `q` (with the payload and the armature), kg m^2.
    #[must_use]
    pub fn mass_at(&self, q: &[f64; 7]) -> Mat7 {
        let p = &self.params.payload;
        let mut m = Mat7::from_column_slice(&self.model.mass_q(q, &p.inertia, p.mass, &p.f_x_c));
        for i in 0..7 {
            m[(i, i)] += self.params.armature[i];
        }
        m
    }

    /// Coriolis and centrifugal torque `C(q, dq) dq`, N m.
    #[must_use]
    pub fn coriolis_at(&self, q: &[f64; 7], dq: &[f64; 7]) -> Vec7 {
        let p = &self.params.payload;
        Vec7::from(self.model.coriolis_q(
            q,
            dq,
            &p.inertia,
            p.mass,
            &p.f_x_c,
            &franka::model::DEFAULT_GRAVITY_EARTH,
        ))
    }

    /// Kinematics of E at the current state.
    #[must_use]
    pub fn kinematics(&self) -> Kinematics {
        let (o_p_e, o_r_e) = self.pose_at(&self.q);
        let j_e = self.jacobian_at(&self.q);
        Kinematics { o_p_e, o_r_e, j_e, o_twist_e: j_e * self.dq() }
    }

    /// Coriolis vector at the current state (what the robot model reports), N m.
    #[must_use]
    pub fn coriolis(&self) -> Vec7 {
        self.coriolis_at(&self.q, &self.dq)
    }

    /// Kinetic energy `dq^T M dq / 2`, J.
    #[must_use]
    pub fn kinetic_energy(&self) -> f64 {
        let dq = self.dq();
        0.5 * (dq.transpose() * self.mass_at(&self.q) * dq)[(0, 0)]
    }

    /// The command after the torque limits.
    #[must_use]
    pub fn saturate(&self, tau: &Vec7) -> Vec7 {
        Vec7::from_fn(|i, _| tau[i].clamp(-self.params.tau_max[i], self.params.tau_max[i]))
    }

    /// Advances one control period holding `tau_cmd` (without gravity). `contact` gives the
    /// wrench the environment applies to the probe (O, moment about E) from the kinematics of
    /// E; it is evaluated at every sub-step. Returns the last sub-step's contact wrench.
    pub fn step<F: FnMut(&Kinematics) -> Vec6>(&mut self, tau_cmd: &Vec7, mut contact: F) -> Vec6 {
        let tau = self.saturate(tau_cmd);
        let n = self.params.substeps;
        let h = self.params.dt / f64::from(n);
        let mut last = Vec6::zeros();
        for _ in 0..n {
            let kin = self.kinematics();
            let w = contact(&kin);
            last = w;
            let dq = self.dq();
            let rhs = tau + kin.j_e.transpose() * w - self.coriolis() - self.params.friction.torque(&dq);
            let m = self.mass_at(&self.q);
            let qdd = match Cholesky::new(m) {
                Some(c) => c.solve(&rhs),
                None => m.lu().solve(&rhs).unwrap_or_else(Vec7::zeros),
            };
            for i in 0..7 {
                self.dq[i] += h * qdd[i];
                self.q[i] += h * self.dq[i];
            }
        }
        self.t += self.params.dt;
        last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contactus_core::config::FR3_Q_READY;
    use contactus_core::geometry::so3_log;

    fn arm(params: ArmParams) -> SimArm {
        SimArm::new(params, FR3_Q_READY).expect("the committed URDF parses")
    }

    #[test]
    fn flange_and_probe_tip_sit_where_the_integration_notes_say() {
        let a = arm(ArmParams::default());
        let k = a.kinematics();
        // integration-notes.md: the flange at the ready pose is at (0.307, 0, 0.590) m.
        assert!((k.o_p_e - Vec3::new(0.307, 0.0, 0.590)).norm() < 2e-3, "{:?}", k.o_p_e);
        // Flange z points down there, so the lowest arc point is 0.10 m below the flange.
        let tip = k.o_p_e + k.o_r_e * Vec3::new(0.0, 0.0, 0.10);
        assert!((tip.z - (k.o_p_e.z - 0.10)).abs() < 1e-6);
    }

    #[test]
    fn model_jacobian_matches_finite_differences_of_the_pose() {
        let mut p = ArmParams::default();
        // A non-trivial mount, so the EE transform is exercised too.
        p.mount.f_t_ee =
            [0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01, -0.02, 0.03, 1.0];
        let a = arm(p);
        let q0 = [0.1, -0.6, 0.2, -2.2, 0.3, 1.7, 0.5];
        let j = a.jacobian_at(&q0);
        let h = 1e-6;
        for c in 0..7 {
            let (mut qp, mut qm) = (q0, q0);
            qp[c] += h;
            qm[c] -= h;
            let (pp, rp) = a.pose_at(&qp);
            let (pm, rm) = a.pose_at(&qm);
            let v = (pp - pm) / (2.0 * h);
            let w = so3_log(&(rp * rm.transpose())) / (2.0 * h);
            for r in 0..3 {
                assert!((j[(r, c)] - v[r]).abs() < 1e-7, "linear ({r},{c}): {} vs {}", j[(r, c)], v[r]);
                assert!(
                    (j[(r + 3, c)] - w[r]).abs() < 1e-7,
                    "angular ({r},{c}): {} vs {}",
                    j[(r + 3, c)],
                    w[r]
                );
            }
        }
    }

    #[test]
    fn free_motion_without_friction_keeps_its_kinetic_energy() {
        // GIVEN no torque, no friction, no contact and a fine step,
        // WHEN the arm coasts for 0.2 s,
        // THEN M qdd = -C qd conserves dq^T M dq / 2 (passivity of the rigid-body model).
        let p = ArmParams { friction: Friction::NONE, substeps: 10, ..ArmParams::default() };
        let mut a = arm(p);
        a.set_state(FR3_Q_READY, [0.4, -0.3, 0.5, 0.3, -0.6, 0.5, 0.8]);
        let e0 = a.kinetic_energy();
        for _ in 0..200 {
            a.step(&Vec7::zeros(), |_| Vec6::zeros());
        }
        let e1 = a.kinetic_energy();
        assert!(e0 > 0.05, "{e0}");
        assert!(((e1 - e0) / e0).abs() < 5e-3, "kinetic energy {e0} -> {e1}");
        // and the motion was real: the posture moved.
        assert!((a.q() - Vec7::from(FR3_Q_READY)).norm() > 0.1);
    }

    #[test]
    fn friction_dissipates_and_torques_are_clamped() {
        let mut a = arm(ArmParams::default());
        a.set_state(FR3_Q_READY, [0.3; 7]);
        let e0 = a.kinetic_energy();
        for _ in 0..100 {
            a.step(&Vec7::zeros(), |_| Vec6::zeros());
        }
        assert!(a.kinetic_energy() < 0.8 * e0);
        let s = a.saturate(&Vec7::from([500.0, -500.0, 1.0, 0.0, 50.0, -50.0, 3.0]));
        assert_eq!(s.as_slice(), &[87.0, -87.0, 1.0, 0.0, 12.0, -12.0, 3.0]);
    }
}
