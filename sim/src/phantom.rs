//! The phantom: a flat 4 % agar block, top surface `z = z0` in O, in contact with the probe's
//! convex face through a Winkler (elastic-foundation) law with Kelvin–Voigt damping and
//! regularised Coulomb friction, distributed over the arc.
//!
//! ```text
//! penetration   d(s)  = z0 - z(s)                    (s: point of the face, z in O)
//! pressure      p(s)  = max(0, k_w d(s) + c_w d'(s))  where d(s) > 0, else 0     (N/m^2)
//! line load     q(s)  = w_p p(s)                     (N per m of arc)
//! normal force  f_n   = e3 * q(s) ds ;  friction f_t = -mu q(s) ds * v_t / sqrt(|v_t|^2 + v_s^2)
//! wrench on E   F     = sum over the face of [f; (p(s) - p_E) x f]
//! ```
//!
//! The face is the arc `c_p + r_p (0, -sin t, cos t)` of E for `t` in `[-Psi_p/2, Psi_p/2]`
//! (method.md G2), swept over the probe's width `w_p` along x_E. It is integrated with the
//! trapezoid rule with one node per scan line (128 nodes, 0.33 mm of arc apart, the first and
//! last on the ends of the face) and a two-point
//! Gauss rule across the width (exact while the penetration is linear across it, so a pitched
//! probe gets its moment). Only the face touches: the housing beyond the span is taken to
//! curve away, as on real convex probes.
//!
//! ## Calibration of `k_w` (the paper's one datum: about 15 N at 3 mm, theta = 0)
//!
//! For an arc of radius `R` pressed to depth `delta` with its lowest point, the penetration at
//! arc angle `phi` from that point is `delta - R (1 - cos phi)`, positive for
//! `|phi| < phi0 = acos(1 - delta / R)`. With `s = R phi`,
//!
//! ```text
//! F(delta) = k_w w_p  int_{-phi0}^{phi0} (delta - R + R cos phi) R dphi
//!          = k_w w_p  2 R [ (delta - R) phi0 + R sin phi0 ]
//! ```
//!
//! (`phi0` is capped at the half span). For `R` = 50 mm, `delta` = 3 mm: `phi0` = 19.95 deg
//! (the coupled arc is about +-20 deg, as method.md notes), the integral is
//! 6.944e-5 m^2, and with `w_p` = 20 mm, 15 N needs `k_w` = 1.080e7 N/m^3
//! ([`winkler_modulus`] computes it). Plausibility: a Winkler layer of a solid of Young's
//! modulus `E` and depth `h` has `k_w ~ E / h`; 4 % agar has `E` of a few hundred kPa, so
//! `h` of a few centimetres — the size of a phantom block. The law is nonlinear, `F ~
//! delta^1.5` for small `delta`, with a tangent stiffness of `1.5 F / delta` = 7.5 kN/m at
//! 3 mm.
//!
//! ## Other parameters (physical reasoning, not fitted to any experiment's result)
//! - `w_p` = 20 mm: the elevation width of the face of an abdominal convex probe (assumption).
//! - `c_w = k_w tau_r`, `tau_r` = 10 ms: Kelvin–Voigt retardation time from agar gels' loss
//!   tangent of about 0.1 at 1–2 Hz (`tan delta = omega tau_r`, so `tau_r ~ 0.1 / (2 pi 1.5)`).
//!   The pressure never pulls (no adhesion): `p >= 0`.
//! - `mu` = 0.1: probe face on gel-lubricated agar (assumption, order of wet hydrogel
//!   friction); regularised with `v_s` = 1 mm/s, below the paper's slowest sweep (2.75 mm/s).
//!
//! Scan lines: line `j` of `N = 128` looks along the arc angle
//! `t_j = ((j - (N-1)/2) / ((N-1)/2)) Psi_p / 2` (the core's L5 with `direction = +1`); the
//! phantom reports each line's penetration and pressure at its face element for the image
//! synthesis.

use contactus_core::types::{Mat3, Vec3, Vec6};

use crate::arm::{Kinematics, Mount};

/// Scan lines of the probe (and arc cells of the quadrature).
pub const LINES: usize = 128;

/// The phantom's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhantomParams {
    /// Height of the top surface in O, m.
    pub z0: f64,
    /// Winkler modulus `k_w`, N/m^3.
    pub k_w: f64,
    /// Kelvin–Voigt retardation time `tau_r` (`c_w = k_w tau_r`), s.
    pub tau_r: f64,
    /// Width of the face along x_E, m.
    pub width: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
    /// Friction regularisation velocity, m/s.
    pub v_s: f64,
}

/// The calibration datum: force at the calibration depth, N (paper: about 15 N).
pub const CALIBRATION_FORCE: f64 = 15.0;
/// The calibration depth, m (paper: 3 mm).
pub const CALIBRATION_DEPTH: f64 = 0.003;
/// Face width, m (module docs).
pub const FACE_WIDTH: f64 = 0.020;

/// `int (delta - R + R cos phi) R dphi` over the penetrating part of an arc of radius `r` and
/// half span `half_span` pressed to `delta` at its middle, m^2 (module docs).
#[must_use]
pub fn penetration_integral(r: f64, half_span: f64, delta: f64) -> f64 {
    if delta <= 0.0 {
        return 0.0;
    }
    let phi0 = (1.0 - delta / r).clamp(-1.0, 1.0).acos().min(half_span);
    2.0 * r * ((delta - r) * phi0 + r * phi0.sin())
}

/// The Winkler modulus that gives `force` at `depth` for the given face, N/m^3.
#[must_use]
pub fn winkler_modulus(force: f64, depth: f64, r: f64, half_span: f64, width: f64) -> f64 {
    force / (width * penetration_integral(r, half_span, depth))
}

impl PhantomParams {
    /// 4 % agar calibrated to the paper's datum for the given probe (module docs).
    #[must_use]
    pub fn agar(z0: f64, mount: &Mount) -> Self {
        PhantomParams {
            z0,
            k_w: winkler_modulus(
                CALIBRATION_FORCE,
                CALIBRATION_DEPTH,
                mount.radius,
                mount.span / 2.0,
                FACE_WIDTH,
            ),
            tau_r: 0.010,
            width: FACE_WIDTH,
            mu: 0.1,
            v_s: 0.001,
        }
    }
}

/// What the phantom feels and sees at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactSample {
    /// Wrench the phantom applies to the probe, `[f; m]` in O, moment about the origin of E.
    pub wrench: Vec6,
    /// Normal (vertical, compressive positive) force on the phantom, N — what a force plate
    /// under it reads.
    pub normal_force: f64,
    /// Per scan line: penetration of the face element (negative = gap), m.
    pub penetration: [f64; LINES],
    /// Per scan line: contact pressure at the face element, N/m^2.
    pub pressure: [f64; LINES],
    /// Centre of pressure on the arc, as an arc angle `theta` (rad); `None` out of contact.
    pub cop_theta: Option<f64>,
}

/// Arc angle of scan line `j`, rad (the core's L5 with direction +1).
#[must_use]
pub fn line_angle(j: usize, span: f64) -> f64 {
    let half = (LINES as f64 - 1.0) / 2.0;
    (j as f64 - half) / half * span / 2.0
}

/// Arc angle of the lowest point of the face (towards -z of O), `atan2(-y, z)` of the down
/// direction in E (as the core's S2), unclamped, rad.
#[must_use]
pub fn lowest_point_theta(o_r_e: &Mat3) -> f64 {
    let d = o_r_e.transpose() * Vec3::new(0.0, 0.0, -1.0);
    (-d.y).atan2(d.z)
}

/// The phantom.
#[derive(Clone, Copy, Debug)]
pub struct Phantom {
    params: PhantomParams,
    mount: Mount,
    /// Arc length between neighbouring scan lines, m.
    ds: f64,
    /// Face element of each scan line, in E, m.
    e_points: [Vec3; LINES],
    /// Arc angle of each scan line, rad.
    angles: [f64; LINES],
}

impl Phantom {
    /// A phantom touched by a probe on `mount`.
    #[must_use]
    pub fn new(params: PhantomParams, mount: Mount) -> Self {
        let ds = mount.radius * mount.span / (LINES as f64 - 1.0);
        let angles: [f64; LINES] = std::array::from_fn(|j| line_angle(j, mount.span));
        let c_e = Vec3::from(mount.e_c_p);
        let e_points = angles.map(|t| c_e + Vec3::new(0.0, -t.sin(), t.cos()) * mount.radius);
        Phantom { params, mount, ds, e_points, angles }
    }

    /// Parameters.
    #[must_use]
    pub fn params(&self) -> &PhantomParams {
        &self.params
    }

    /// Quick check: can any point of the face be below the surface?
    fn may_touch(&self, kin: &Kinematics) -> bool {
        let c = kin.o_p_e + kin.o_r_e * Vec3::from(self.mount.e_c_p);
        c.z - self.mount.radius - self.params.width < self.params.z0
    }

    /// The contact wrench on the probe, the plate force and the per-line state.
    #[must_use]
    pub fn sample(&self, kin: &Kinematics) -> ContactSample {
        let mut out = ContactSample {
            wrench: Vec6::zeros(),
            normal_force: 0.0,
            penetration: [0.0; LINES],
            pressure: [0.0; LINES],
            cop_theta: None,
        };
        let p = &self.params;
        let c_w = p.k_w * p.tau_r;
        let v = kin.o_twist_e.fixed_rows::<3>(0).into_owned();
        let w = kin.o_twist_e.fixed_rows::<3>(3).into_owned();
        let x_e = kin.o_r_e.column(0).into_owned();
        // Two-point Gauss across the width: +-w/(2 sqrt 3), weight w/2 each.
        let gx = p.width / (2.0 * 3f64.sqrt());
        let touch = self.may_touch(kin);
        let (mut f, mut m) = (Vec3::zeros(), Vec3::zeros());
        let (mut load, mut load_theta) = (0.0, 0.0);
        for j in 0..LINES {
            let t = self.angles[j];
            let r_o = kin.o_r_e * self.e_points[j]; // from E's origin, in O
            out.penetration[j] = p.z0 - (kin.o_p_e.z + r_o.z);
            if !touch {
                continue;
            }
            let mut line_p = 0.0;
            // Trapezoid weights: the first and last lines sit on the ends of the face.
            let ds = if j == 0 || j == LINES - 1 { 0.5 * self.ds } else { self.ds };
            for sgn in [-1.0, 1.0] {
                let r = r_o + x_e * (sgn * gx);
                let d = p.z0 - (kin.o_p_e.z + r.z);
                if d <= 0.0 {
                    continue;
                }
                let vp = v + w.cross(&r);
                let pressure = (p.k_w * d + c_w * (-vp.z)).max(0.0);
                line_p += 0.5 * pressure;
                let qn = pressure * 0.5 * p.width * ds; // N
                let vt = Vec3::new(vp.x, vp.y, 0.0);
                let ft = -vt * (p.mu * qn / (vt.norm_squared() + p.v_s * p.v_s).sqrt());
                let fi = Vec3::new(ft.x, ft.y, qn);
                f += fi;
                m += r.cross(&fi);
                load += qn;
                load_theta += qn * t;
            }
            out.pressure[j] = line_p;
        }
        out.wrench = Vec6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        out.normal_force = f.z;
        if load > 0.0 {
            out.cop_theta = Some(load_theta / load);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contactus_core::geometry::rot_x;
    use contactus_core::types::Jac;

    /// Kinematics of E that put the face's arc point `theta_low` (the lowest one for a probe
    /// pointing down and rolled by `roll` about x_E) at depth `depth` below `z0`.
    fn pressed(mount: &Mount, z0: f64, depth: f64, roll: f64) -> Kinematics {
        // Flange pointing down: R = R_x(pi), then roll about x_E.
        let o_r_e = rot_x(std::f64::consts::PI) * rot_x(roll);
        let theta_low = lowest_point_theta(&o_r_e);
        let tip_e =
            Vec3::from(mount.e_c_p) + Vec3::new(0.0, -theta_low.sin(), theta_low.cos()) * mount.radius;
        let tip_o = Vec3::new(0.3, 0.0, z0 - depth);
        Kinematics { o_p_e: tip_o - o_r_e * tip_e, o_r_e, j_e: Jac::zeros(), o_twist_e: Vec6::zeros() }
    }

    fn setup() -> (Mount, Phantom) {
        let mount = Mount::default();
        (mount, Phantom::new(PhantomParams::agar(0.5, &mount), mount))
    }

    #[test]
    fn the_calibration_integral_matches_the_small_depth_expansion() {
        // Independent oracle: for delta << R, int = (4/3) delta sqrt(2 R delta).
        let (r, d) = (0.05, 1e-5);
        let exact = penetration_integral(r, 1.0, d);
        let approx = 4.0 / 3.0 * d * (2.0 * r * d).sqrt();
        assert!(((exact - approx) / approx).abs() < 1e-3, "{exact} vs {approx}");
        // And the modulus is physically plausible (module docs): ~1e7 N/m^3.
        let k = winkler_modulus(15.0, 0.003, 0.05, 24f64.to_radians(), 0.02);
        assert!((k - 1.080e7).abs() < 0.005e7, "{k}");
    }

    #[test]
    fn pressing_3_mm_at_theta_0_gives_15_newtons() {
        let (mount, ph) = setup();
        let s = ph.sample(&pressed(&mount, 0.5, 0.003, 0.0));
        assert!((s.normal_force - 15.0).abs() < 0.1, "{}", s.normal_force);
        assert!((s.wrench[2] - s.normal_force).abs() < 1e-12);
        // Symmetric: no lateral force, no moment about E's origin (E is on the symmetry axis).
        assert!(s.wrench.fixed_rows::<2>(0).norm() < 1e-9 && s.wrench.fixed_rows::<3>(3).norm() < 1e-9);
        // The coupled arc is about +-20 deg: count the penetrating lines.
        let n = s.penetration.iter().filter(|d| **d > 0.0).count();
        let expected = 2.0 * 19.95 / (48.0 / 127.0);
        assert!((n as f64 - expected).abs() <= 2.0, "{n} vs {expected}");
    }

    #[test]
    fn no_force_out_of_contact() {
        let (mount, ph) = setup();
        let s = ph.sample(&pressed(&mount, 0.5, -0.0005, 0.0));
        assert_eq!(s.wrench, Vec6::zeros());
        assert_eq!(s.cop_theta, None);
        assert!(s.penetration.iter().all(|d| *d < 0.0));
        assert!(s.pressure.iter().all(|p| *p == 0.0));
    }

    #[test]
    fn centre_of_pressure_follows_the_lowest_arc_point_under_roll() {
        let (mount, ph) = setup();
        let mut last = 0.0;
        for deg in [2.0f64, 4.0, 6.0, 8.0] {
            let roll = deg.to_radians();
            let kin = pressed(&mount, 0.5, 0.002, roll);
            let low = lowest_point_theta(&kin.o_r_e);
            assert!((low.abs() - roll).abs() < 1e-9);
            let cop = ph.sample(&kin).cop_theta.expect("in contact");
            // 2 mm: the coupled arc is +-16.3 deg, inside the face up to 7.7 deg of roll, so by
            // symmetry the centre of pressure is the lowest point.
            if deg < 7.0 {
                assert!((cop - low).abs() < 0.2f64.to_radians(), "roll {deg}: cop {cop} low {low}");
            }
            // It moves monotonically with roll, towards the lowest point.
            assert!(cop.signum() == low.signum() && cop.abs() > last, "roll {deg}: {cop}");
            last = cop.abs();
        }
    }

    #[test]
    fn sinking_in_is_damped_and_sliding_is_resisted() {
        let (mount, ph) = setup();
        let mut kin = pressed(&mount, 0.5, 0.003, 0.0);
        let f0 = ph.sample(&kin).normal_force;
        kin.o_twist_e = Vec6::new(0.01, 0.0, -0.001, 0.0, 0.0, 0.0);
        let s = ph.sample(&kin);
        // Kelvin–Voigt: sinking at 1 mm/s adds k_w tau_r v over the coupled arc (2 R phi0).
        let phi0 = (1.0 - 0.003f64 / 0.05).acos();
        let expected = ph.params().k_w * 0.010 * 0.001 * FACE_WIDTH * 2.0 * 0.05 * phi0;
        let extra = s.normal_force - f0;
        assert!((extra - expected).abs() < 0.03 * expected, "{extra} vs {expected}");
        // Sliding along +x at 10 mm/s meets mu times the load, nearly saturated.
        let ratio = -s.wrench[0] / s.normal_force;
        assert!((ratio - 0.1 * 0.01 / (0.01f64.powi(2) + 1e-6).sqrt()).abs() < 1e-9, "{ratio}");
    }
}
