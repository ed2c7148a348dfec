//! Parameters: one `Copy` struct, the paper's values as the default preset, `validate()` once
//! before the loop starts (method.md: defaults of §§2–6).
//!
//! Every parameter is declared once, in [`PARAMS`] (dotted key, kind, unit, bounds per
//! element, doc line; `crate::param`): `validate()` checks those bounds, and the edges (the
//! TOML loader, the printed configuration, the README table) read the same declarations.

use core::f64::consts::PI;

use crate::param::{Field, Param, Value, kind_of};

/// Which estimator places the contact centre on the image (method.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Localizer {
    /// The paper's fixed-width constrained parabola over the columns above the valid fraction
    /// (L1–L4).
    #[default]
    Parabola,
    /// The visible edges of the coupled region and its learned half-width (`edges` module);
    /// stays accurate when the image edge cuts the coupled region. Not in the paper.
    Edges,
    /// The lines whose tissue echoes start at the face (`onset` module); from the frame
    /// alone, for frames where beam spread lights the tissue beside the coupled region. Not
    /// in the paper.
    Onset,
    /// The lowest arc point from the onset localiser's coupled region: its midpoint when
    /// both edges are in the image, else the visible edge moved inwards by the expected
    /// half-width (the edge estimator's rule, `edges` module). For the loop, where the
    /// indentation is known. Not in the paper.
    Lowest,
}

// Defaults of fields added after the first records and fixtures were written (absent there).
fn default_onset_contrast_db() -> f64 {
    20.0
}
fn default_onset_coherence() -> f64 {
    0.5
}
fn default_onset_top() -> f64 {
    0.05
}
fn default_onset_run() -> f64 {
    0.25
}
fn default_friction_smoothing() -> [f64; 7] {
    [0.1; 7]
}
fn default_integral_max() -> f64 {
    0.002
}

/// Which control point the law regulates (method.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// Contact-aware: moving contact point from the image/surface, adaptive tare.
    #[default]
    Proposed,
    /// The paper's baseline: `theta_C` frozen at 0 (fixed tip point), no adaptive tare.
    Baseline,
}

/// Image-side parameters: contact state (P2), fit (L1–L4), angle mapping (L5).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ImageParams {
    /// Contact enter threshold on the column-sum peak `A_c` (pixel-sum units). Paper: 2000.
    pub mu_c: f64,
    /// Contact leave threshold (`A_c <= mu_leave` leaves). Equal to `mu_c` = no hysteresis.
    pub mu_leave: f64,
    /// Frames the raw decision must disagree with the state before it switches (0 = off).
    pub debounce: u32,
    /// Fraction of the peak a column must exceed to enter the fit (L2). Paper: 0.2.
    pub valid_fraction: f64,
    /// `W = N / width_divisor` (L3). Paper: 1.25.
    pub width_divisor: f64,
    /// +1 if column N-1 lies at positive `theta_C`, -1 if column 0 does (mounting, L5).
    pub direction: f64,
    /// Estimator of the contact centre.
    pub localizer: Localizer,
    /// `Localizer::Edges`: edge threshold as a fraction of the peak.
    pub edge_fraction: f64,
    /// `Localizer::Edges`: nominal coupled half-angle before one is learned, rad (default:
    /// a rigid flat surface 3 mm deep on the paper's arc, `acos(1 - 3/50)`).
    pub edge_half_width: f64,
    /// `Localizer::Edges`: learning rate of the half-width from frames with both edges.
    pub edge_learn_rate: f64,
    /// `Localizer::Onset`/`Lowest`: lit level below the tissue level, dB, on the frame's
    /// own speckle scale (so independent of the display's gain and dynamic range).
    #[serde(default = "default_onset_contrast_db")]
    pub onset_contrast_db: f64,
    /// `Localizer::Onset`/`Lowest`: largest structure-tensor coherence of a lit band
    /// (speckle; a lens ring-down's stripes are more coherent).
    #[serde(default = "default_onset_coherence")]
    pub onset_coherence: f64,
    /// `Localizer::Onset`: depth fraction within which a coupled line's echoes start.
    #[serde(default = "default_onset_top")]
    pub onset_top: f64,
    /// `Localizer::Onset`: depth fraction over which echoes continue to count as tissue.
    #[serde(default = "default_onset_run")]
    pub onset_run: f64,
}

/// Probe geometry (G1–G3), in the end-effector frame E.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProbeParams {
    /// Arc radius `r_p`, m. Paper: 0.050.
    pub radius: f64,
    /// Arc span `Psi_p`, rad. Paper: 48 deg.
    pub span: f64,
    /// Centre of curvature `c_p` in E, m.
    pub e_c_p: [f64; 3],
}

/// Impedance law (C1–C8) and null-space posture term.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LawParams {
    /// Diagonal stiffness K, expressed in O: N/m (x, y, z), N m/rad (rx, ry, rz).
    pub stiffness: [f64; 6],
    /// Diagonal desired inertia M_d: kg, kg m^2. Damping `D = 2 zeta sqrt(K M_d)`.
    pub inertia: [f64; 6],
    /// Damping ratio zeta.
    pub damping_ratio: f64,
    /// Null-space joint stiffness, N m/rad (0 disables the posture term).
    pub nullspace_stiffness: f64,
    /// Null-space posture, rad.
    pub q_nullspace: [f64; 7],
    /// Feed the tared external wrench forward (C6–C7). The paper does.
    pub wrench_feedforward: bool,
    /// Bound on the fed-forward force magnitude, N.
    pub feedforward_force_max: f64,
    /// Bound on the fed-forward moment magnitude, N m.
    pub feedforward_moment_max: f64,
    /// First-order low-pass cutoff on the tared wrench before feed-forward, Hz.
    pub wrench_cutoff_hz: f64,
    /// Contact-aware or baseline.
    pub mode: Mode,
    /// Joint Coulomb friction feed-forward `f_c` per joint (joints 1 to 7), N m:
    /// `tau += f_c tanh(qdot / v_s)`. Zero (the paper) turns it off. Not in the paper;
    /// `docs/design.md` "Beyond the paper".
    #[serde(default)]
    pub friction_coulomb: [f64; 7],
    /// Smoothing velocity `v_s` of the friction feed-forward per joint, rad/s.
    #[serde(default = "default_friction_smoothing")]
    pub friction_smoothing: [f64; 7],
    /// Integral rate `omega_i` of the contact-point error while the image shows contact, 1/s:
    /// the law's setpoint becomes `p_d + omega_i * integral(p_d - p_C) dt`. Zero (the paper)
    /// turns it off.
    #[serde(default)]
    pub integral_rate: f64,
    /// Bound on each O component of the integral's setpoint offset, and on the force term's
    /// offset along the normal, m.
    #[serde(default = "default_integral_max")]
    pub integral_max: f64,
    /// Target compressive force along the contact normal for the force term, N; zero (the
    /// paper) turns it off. In image contact, with a valid tare, the setpoint moves along the
    /// contact normal `n_C` by `delta`, `delta' = force_rate (force_target - f . n_C) / k_n`.
    #[serde(default)]
    pub force_target: f64,
    /// Rate of the force term, 1/s.
    #[serde(default)]
    pub force_rate: f64,
    /// Proportional gain of the force term (dimensionless): a further setpoint offset
    /// `force_gain (force_target - f . n_C) / k_n` along `n_C`, within the same bound.
    #[serde(default)]
    pub force_gain: f64,
}

/// Contact-conditioned tare (method.md §6).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TareParams {
    /// Samples kept (at most [`crate::tare::TARE_CAPACITY`]). Paper: 1000.
    pub window: usize,
    /// Newest samples dropped at contact onset. Paper: 400.
    pub discard: usize,
    /// Wait after contact loss before collecting again, s. Default 0.5.
    pub settle: f64,
    /// Offset before the first tare, `[f; m]` in O, N and N m.
    pub initial: [f64; 6],
    /// Largest magnitude of any component of a sample the tare collects, N and N m: a sample
    /// outside it (a spike, a corrupt reading) is not collected, so the window's mean is
    /// bounded and cannot overflow. Default 200.
    pub sample_max: f64,
    /// Largest rotation of E since the offset was taken (or since the start, for the initial
    /// offset) for which the offset is trusted, rad. The offset lives in O; what biases
    /// `O_F_ext_hat_K` (a load or centre-of-mass error in the robot's model, cable forces)
    /// changes with the posture, above all its moment part, so beyond this angle the tare is
    /// reported invalid and the wrench feed-forward is withheld until the next tare (the next
    /// contact onset). Default pi/4 (45 deg: within one contact the paper's scan turns 30 deg,
    /// from -15 to +15 deg, its localisation rolls 15 deg); pi never invalidates.
    pub max_turn: f64,
}

/// Estimator between frames and the loop (method.md §7; `estimator` module docs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EstimatorParams {
    /// Natural frequency of the critically damped theta tracker, rad/s.
    pub omega: f64,
    /// Bound on |thetadot_C|, rad/s.
    pub max_rate: f64,
    /// Bound on |thetaddot_C|, rad/s^2.
    pub max_accel: f64,
    /// A stream with no measurement for this long is stale, s.
    pub stale_after: f64,
    /// Duration of the cross-fade between image and geometric estimates, s.
    pub blend: f64,
    /// Surface points used for the local plane of the potential contact point (S1), k.
    pub surface_k: usize,
    /// Carry each image estimate from its frame's acquisition to now by the probe's roll
    /// about its arc axis since then (`estimator` module docs, [`crate::estimator::Roll`]).
    /// Off in the paper (zero-order hold).
    #[serde(default)]
    pub roll_compensation: bool,
}

/// Safety layer (`safety` module docs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SafetyParams {
    /// Per-joint torque bound, N m.
    pub tau_max: [f64; 7],
    /// Per-joint torque change bound per cycle, N m.
    pub dtau_max: f64,
    /// Force watchdog on the tared force magnitude, N.
    pub force_max: f64,
    /// Force watchdog on the raw (untared) force magnitude, N: catches a tare taken under load,
    /// which would blind the tared watchdog by its offset.
    pub raw_force_max: f64,
    /// Moment watchdog on the raw moment magnitude at E, N m.
    pub moment_max: f64,
    /// Nominal loop period, s (used when the robot time does not advance sanely).
    pub period: f64,
}

/// All parameters of the core.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Params {
    /// Image side.
    pub image: ImageParams,
    /// Probe geometry.
    pub probe: ProbeParams,
    /// Impedance law.
    pub law: LawParams,
    /// Tare.
    pub tare: TareParams,
    /// Estimator.
    pub estimator: EstimatorParams,
    /// Safety layer.
    pub safety: SafetyParams,
}

impl Default for Params {
    fn default() -> Self {
        Self::paper()
    }
}

/// Panda joint Coulomb friction, N m: `phi1 / 2` of Gaz et al. (RA-L 2019, Table IV).
pub const PANDA_FRICTION_COULOMB: [f64; 7] =
    [0.273_075, 0.436_12, 0.320_34, 0.639_7, 0.419_52, 0.151_505, 0.282_445];

/// Panda joint friction smoothing velocity, rad/s: `2 / phi2` of Gaz et al. (RA-L 2019).
pub const PANDA_FRICTION_SMOOTHING: [f64; 7] =
    [2.0 / 5.1181, 2.0 / 9.0657, 2.0 / 10.136, 2.0 / 5.5903, 2.0 / 8.3469, 2.0 / 17.133, 2.0 / 10.336];

/// FR3 recommended torque bounds, N m (also the bounds of `safety.tau_max`).
pub const FR3_TAU_MAX: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// A comfortable FR3 posture (the libfranka examples' start pose), rad.
pub const FR3_Q_READY: [f64; 7] = [0.0, -PI / 4.0, 0.0, -3.0 * PI / 4.0, 0.0, PI / 2.0, PI / 4.0];

impl Params {
    /// The paper's values: mu_c = 2000, 20 %, W = N/1.25, r_p = 50 mm, Psi_p = 48 deg,
    /// K = diag(1500, 1500, 1500, 100, 100, 100), D = 2 sqrt(K), tare 1000/400, plus the
    /// documented defaults where the paper is silent.
    #[must_use]
    pub const fn paper() -> Self {
        Self {
            image: ImageParams {
                mu_c: 2000.0,
                mu_leave: 2000.0,
                debounce: 0,
                valid_fraction: 0.2,
                width_divisor: 1.25,
                direction: 1.0,
                localizer: Localizer::Parabola,
                edge_fraction: 0.5,
                edge_half_width: 0.348_201_5,
                edge_learn_rate: 0.3,
                onset_contrast_db: 20.0,
                onset_coherence: 0.5,
                onset_top: 0.05,
                onset_run: 0.25,
            },
            probe: ProbeParams { radius: 0.050, span: 48.0 * PI / 180.0, e_c_p: [0.0, 0.0, 0.0] },
            law: LawParams {
                stiffness: [1500.0, 1500.0, 1500.0, 100.0, 100.0, 100.0],
                inertia: [1.0; 6],
                damping_ratio: 1.0,
                nullspace_stiffness: 10.0,
                q_nullspace: FR3_Q_READY,
                wrench_feedforward: true,
                feedforward_force_max: 40.0,
                feedforward_moment_max: 5.0,
                wrench_cutoff_hz: 30.0,
                mode: Mode::Proposed,
                friction_coulomb: [0.0; 7],
                friction_smoothing: [0.1; 7],
                integral_rate: 0.0,
                integral_max: 0.002,
                force_target: 0.0,
                force_rate: 0.0,
                force_gain: 0.0,
            },
            tare: TareParams {
                window: 1000,
                discard: 400,
                settle: 0.5,
                initial: [0.0; 6],
                sample_max: 200.0,
                max_turn: core::f64::consts::FRAC_PI_4,
            },
            estimator: EstimatorParams {
                omega: 25.0,
                max_rate: 1.0,
                max_accel: 20.0,
                stale_after: 0.5,
                blend: 0.2,
                surface_k: 10,
                roll_compensation: false,
            },
            safety: SafetyParams {
                tau_max: FR3_TAU_MAX,
                dtau_max: 1.0,
                // Below the FR3's Cartesian reflex (70 N upper force set at connect), so the
                // controller's ramped stop comes before the robot's reflex; above the paper's
                // worst baseline peak (31.6 N). docs/design.md "Safety and fault output".
                force_max: 40.0,
                raw_force_max: 50.0,
                moment_max: 10.0,
                period: 0.001,
            },
        }
    }

    /// Our preset: the paper's method with the options that measured better in the
    /// simulator's experiments (`docs/design.md` "Beyond the paper", `docs/experiments.md`):
    /// - a joint Coulomb friction feed-forward with the published Panda identification (Gaz
    ///   et al., RA-L 2019: `phi1 / 2` N m, smoothing `2 / phi2` rad/s; identify your own
    ///   arm's);
    /// - the force term along the contact normal, target 15 N (the paper's nominal), rate
    ///   1/s, gain 1, within +-2 mm of the desired point;
    /// - the image estimate carried to the present by the probe's roll since acquisition;
    /// - the `lowest` estimator (the coupled region's onset edges).
    #[must_use]
    pub const fn contactus() -> Self {
        let mut p = Self::paper();
        p.law.friction_coulomb = PANDA_FRICTION_COULOMB;
        p.law.friction_smoothing = PANDA_FRICTION_SMOOTHING;
        p.law.force_target = 15.0;
        p.law.force_rate = 1.0;
        p.law.force_gain = 1.0;
        p.law.integral_max = 0.002;
        p.estimator.roll_compensation = true;
        p.image.localizer = Localizer::Lowest;
        p
    }

    /// Checks every parameter against its declaration in [`PARAMS`], then the relations
    /// between parameters (`mu_leave <= mu_c`, `discard < window`, …).
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming the first parameter out of range.
    pub fn validate(&self) -> crate::Result<()> {
        for (spec, id) in PARAMS.iter().zip(ParamId::ALL) {
            if spec.check_in(self).is_err() {
                return Err(crate::Error::InvalidParameter(*id));
            }
        }
        let i = &self.image;
        if i.mu_leave > i.mu_c {
            return Err(crate::Error::InvalidParameter(ParamId::ImageMuLeave));
        }
        if i.direction != 1.0 && i.direction != -1.0 {
            return Err(crate::Error::InvalidParameter(ParamId::ImageDirection));
        }
        if self.tare.discard >= self.tare.window {
            return Err(crate::Error::InvalidParameter(ParamId::TareDiscard));
        }
        // The tracker is integrated at up to 10 periods per step (see `controller`); keep its
        // discrete dynamics well inside the semi-implicit scheme's stability bound.
        if self.estimator.omega * 10.0 * self.safety.period > 0.5 {
            return Err(crate::Error::InvalidParameter(ParamId::EstimatorOmega));
        }
        Ok(())
    }
}

/// FR3 joint position limits, lower, rad (Franka's robot and interface specifications).
pub const FR3_Q_MIN: [f64; 7] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];

/// FR3 joint position limits, upper, rad.
pub const FR3_Q_MAX: [f64; 7] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];

/// FR3 joint velocity limits, rad/s.
pub const FR3_DQ_MAX: [f64; 7] = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26];

crate::named!(Localizer { Parabola => "parabola", Edges => "edges", Onset => "onset", Lowest => "lowest" });
crate::named!(Mode { Proposed => "proposed", Baseline => "baseline" });

/// The relations between parameters that [`Params::validate`] checks beyond each
/// parameter's own bounds, by the parameter it reports, in words (for error messages and the
/// README).
pub const RELATIONS: &[(ParamId, &str)] = &[
    (ParamId::ImageMuLeave, "must not exceed image.mu_c"),
    (ParamId::ImageDirection, "must be 1 or -1"),
    (ParamId::TareDiscard, "must be below tare.window"),
    (ParamId::EstimatorOmega, "times 10 * safety.period must not exceed 0.5 (the tracker's stability)"),
];

/// One declaration per parameter: identifier, dotted key, field of [`Params`], unit, bounds
/// per element (`&[one]` for every element, `&[]` for none) and doc line. The kind follows from
/// the field's type. Generates [`ParamId`] (in this order: records carry its index) and
/// [`PARAMS`].
macro_rules! params {
    ($( $id:ident, $name:literal, $($field:ident).+, $unit:literal, $min:expr, $max:expr, $doc:literal; )*) => {
        /// Identifies one parameter of [`Params`] (one entry of [`PARAMS`]).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
        #[non_exhaustive]
        pub enum ParamId {
            $( #[doc = $doc] $id, )*
        }

        impl ParamId {
            /// Every identifier, in declaration order (the order of [`PARAMS`]).
            pub const ALL: &[ParamId] = &[ $( ParamId::$id, )* ];

            /// Dotted name, as in the TOML configuration (`image.mu_c`).
            #[must_use]
            pub const fn name(self) -> &'static str {
                match self { $( ParamId::$id => $name, )* }
            }

            /// The parameter's declaration.
            #[must_use]
            pub fn spec(self) -> &'static Param<Params> {
                match self { $( ParamId::$id => &PARAMS_BY_ID.$id, )* }
            }
        }

        #[allow(non_snake_case)]
        struct ParamsById { $( $id: Param<Params>, )* }

        const PARAMS_BY_ID: ParamsById = ParamsById { $( $id: {
            fn get(p: &Params) -> Option<Value<'_>> { Field::value(&p.$($field).+) }
            fn set(p: &mut Params, v: Value<'_>) { Field::assign(&mut p.$($field).+, v) }
            let (kind, optional) = kind_of(|p: &Params| &p.$($field).+);
            Param { name: $name, kind, unit: $unit, doc: $doc, min: $min, max: $max, optional, get, set }
        }, )* };

        /// The core's parameter declarations, in [`ParamId`] order.
        pub static PARAMS: &[Param<Params>] = &[ $( PARAMS_BY_ID.$id, )* ];
    };
}

params! {
    ImageMuC, "image.mu_c", image.mu_c, "pixel sum", &[0.0], &[1e15], "contact enter threshold on the column-sum peak";
    ImageMuLeave, "image.mu_leave", image.mu_leave, "pixel sum", &[0.0], &[1e15], "contact leave threshold (<= mu_c)";
    ImageDebounce, "image.debounce", image.debounce, "frames", &[0.0], &[1000.0], "frames of disagreement before the contact state switches";
    ImageValidFraction, "image.valid_fraction", image.valid_fraction, "1", &[0.0], &[0.99], "fraction of the peak a column must exceed to enter the fit";
    ImageWidthDivisor, "image.width_divisor", image.width_divisor, "1", &[0.1], &[100.0], "parabola width W = N / width_divisor";
    ImageDirection, "image.direction", image.direction, "1", &[-1.0], &[1.0], "+1: column N-1 at positive theta; -1: column 0";
    ImageEdgeFraction, "image.edge_fraction", image.edge_fraction, "1", &[0.01], &[0.99], "edge threshold as a fraction of the peak (edges localizer)";
    ImageEdgeHalfWidth, "image.edge_half_width", image.edge_half_width, "rad", &[0.0], &[3.2], "nominal coupled half-angle (edges localizer)";
    ImageEdgeLearnRate, "image.edge_learn_rate", image.edge_learn_rate, "1", &[0.001], &[1.0], "half-width learning rate (edges localizer)";
    ImageOnsetContrast, "image.onset_contrast_db", image.onset_contrast_db, "dB", &[1.0], &[120.0], "lit level below the tissue level on the frame's speckle scale (onset, lowest localizers)";
    ImageOnsetCoherence, "image.onset_coherence", image.onset_coherence, "1", &[0.01], &[1.0], "largest structure-tensor coherence of a lit band: speckle, not a ring-down (onset, lowest localizers)";
    ImageOnsetTop, "image.onset_top", image.onset_top, "1", &[0.0], &[1.0], "depth fraction within which a coupled line's echoes start (onset, lowest localizers)";
    ImageOnsetRun, "image.onset_run", image.onset_run, "1", &[0.0], &[1.0], "depth fraction, at least half of it lit, over which echoes continue to count as tissue (onset, lowest localizers)";
    ProbeRadius, "probe.radius", probe.radius, "m", &[0.005], &[0.2], "arc radius r_p (a convex probe: 5 mm to 200 mm)";
    ProbeSpan, "probe.span", probe.span, "rad", &[1e-3], &[2.7], "arc span Psi_p (below 155 deg)";
    ProbeCentre, "probe.e_c_p", probe.e_c_p, "m", &[-0.5], &[0.5], "centre of curvature c_p in E (x, y, z), within 0.5 m of the mount";
    LawStiffness, "law.stiffness", law.stiffness, "N/m, N m/rad", &[0.0], &[1e5, 1e5, 1e5, 1e4, 1e4, 1e4], "diagonal Cartesian stiffness K in O (x, y, z, rx, ry, rz)";
    LawInertia, "law.inertia", law.inertia, "kg, kg m^2", &[1e-6], &[1e3], "diagonal desired inertia M_d (x, y, z, rx, ry, rz)";
    LawDampingRatio, "law.damping_ratio", law.damping_ratio, "1", &[0.0], &[10.0], "damping ratio zeta";
    LawNullspaceStiffness, "law.nullspace_stiffness", law.nullspace_stiffness, "N m/rad", &[0.0], &[1e3], "null-space posture stiffness";
    LawQNullspace, "law.q_nullspace", law.q_nullspace, "rad", &FR3_Q_MIN, &FR3_Q_MAX, "null-space posture, joints 1 to 7, within the FR3's joint limits";
    LawFeedforwardForceMax, "law.feedforward_force_max", law.feedforward_force_max, "N", &[0.0], &[1e3], "bound on the fed-forward force";
    LawFeedforwardMomentMax, "law.feedforward_moment_max", law.feedforward_moment_max, "N m", &[0.0], &[1e3], "bound on the fed-forward moment";
    LawWrenchCutoff, "law.wrench_cutoff_hz", law.wrench_cutoff_hz, "Hz", &[0.1], &[1e4], "low-pass cutoff on the tared wrench";
    TareWindow, "tare.window", tare.window, "samples", &[2.0], &[1000.0], "tare ring-buffer length";
    TareDiscard, "tare.discard", tare.discard, "samples", &[0.0], &[999.0], "newest samples dropped at contact onset (< window)";
    TareSettle, "tare.settle", tare.settle, "s", &[0.0], &[60.0], "wait after contact loss before collecting";
    TareInitial, "tare.initial", tare.initial, "N, N m", &[-1e3], &[1e3], "offset before the first tare, [f; m] in O";
    TareSampleMax, "tare.sample_max", tare.sample_max, "N, N m", &[1.0], &[1e4], "largest wrench component the tare collects";
    TareMaxTurn, "tare.max_turn", tare.max_turn, "rad", &[0.0], &[PI], "rotation of E beyond which the tare offset is not trusted";
    EstimatorOmega, "estimator.omega", estimator.omega, "rad/s", &[0.1], &[1e3], "theta tracker natural frequency (omega * 10 * safety.period <= 0.5)";
    EstimatorMaxRate, "estimator.max_rate", estimator.max_rate, "rad/s", &[1e-3], &[100.0], "bound on |thetadot_C|";
    EstimatorMaxAccel, "estimator.max_accel", estimator.max_accel, "rad/s^2", &[1e-3], &[1e4], "bound on |thetaddot_C|";
    EstimatorStaleAfter, "estimator.stale_after", estimator.stale_after, "s", &[1e-3], &[60.0], "stale-stream timeout";
    EstimatorSurfaceK, "estimator.surface_k", estimator.surface_k, "points", &[3.0], &[32.0], "surface points per local plane (k)";
    EstimatorBlend, "estimator.blend", estimator.blend, "s", &[0.0], &[10.0], "cross-fade between image and geometric estimates";
    SafetyTauMax, "safety.tau_max", safety.tau_max, "N m", &[0.0], &FR3_TAU_MAX, "per-joint torque bound, joints 1 to 7, within the FR3's limits";
    SafetyDtauMax, "safety.dtau_max", safety.dtau_max, "N m per cycle", &[1e-3], &[1.0], "per-joint torque change bound per cycle";
    SafetyForceMax, "safety.force_max", safety.force_max, "N", &[1.0], &[1e3], "force watchdog on the tared force";
    SafetyRawForceMax, "safety.raw_force_max", safety.raw_force_max, "N", &[1.0], &[1e3], "force watchdog on the raw (untared) force";
    SafetyMomentMax, "safety.moment_max", safety.moment_max, "N m", &[0.1], &[1e3], "moment watchdog on the raw moment at E";
    SafetyPeriod, "safety.period", safety.period, "s", &[1e-4], &[0.1], "nominal loop period";
    LawFrictionCoulomb, "law.friction_coulomb", law.friction_coulomb, "N m", &[0.0], &[10.0], "joint Coulomb friction feed-forward, joints 1 to 7 (0 = off)";
    LawFrictionSmoothing, "law.friction_smoothing", law.friction_smoothing, "rad/s", &[1e-3], &FR3_DQ_MAX, "smoothing velocity of the friction feed-forward, joints 1 to 7, within the FR3's joint velocity limits";
    LawIntegralRate, "law.integral_rate", law.integral_rate, "1/s", &[0.0], &[100.0], "integral rate on the contact-point error in contact (0 = off)";
    LawIntegralMax, "law.integral_max", law.integral_max, "m", &[0.0], &[0.02], "bound on each component of the integral's setpoint offset";
    LawForceTarget, "law.force_target", law.force_target, "N", &[0.0], &[100.0], "target normal force of the force term (0 = off)";
    LawForceRate, "law.force_rate", law.force_rate, "1/s", &[0.0], &[100.0], "rate of the force term";
    LawForceGain, "law.force_gain", law.force_gain, "1", &[0.0], &[10.0], "proportional gain of the force term";
    ImageLocalizer, "image.localizer", image.localizer, "", &[], &[], "estimator of the contact centre: the paper's parabola (L1-L4), edges, onset or lowest";
    LawMode, "law.mode", law.mode, "", &[], &[], "proposed (contact-aware) or baseline (fixed tip point, no adaptive tare)";
    LawWrenchFeedforward, "law.wrench_feedforward", law.wrench_feedforward, "", &[], &[], "feed the tared external wrench forward (C6-C7)";
    EstimatorRollCompensation, "estimator.roll_compensation", estimator.roll_compensation, "", &[], &[], "carry each frame's theta to now by the probe's roll since acquisition";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_refuses_a_torque_bound_above_each_fr3_joints_limit() {
        // The FR3's per-joint torque limits, N m (its datasheet), not the table's.
        let fr3 = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
        let mut p = Params::paper();
        p.safety.tau_max = fr3;
        assert_eq!(p.validate(), Ok(()));
        for joint in 0..7 {
            let mut q = p;
            if let Some(t) = q.safety.tau_max.get_mut(joint) {
                *t += 0.01;
            }
            assert_eq!(
                q.validate(),
                Err(crate::Error::InvalidParameter(ParamId::SafetyTauMax)),
                "joint {joint}"
            );
        }
    }

    #[test]
    fn validate_refuses_non_finite_values_in_any_numeric_parameter() {
        for (spec, id) in PARAMS.iter().zip(ParamId::ALL) {
            if !matches!(spec.kind, crate::param::Kind::Number | crate::param::Kind::Vector(_)) {
                continue;
            }
            let mut p = Params::paper();
            let n = spec.elements();
            let mut buf = [0.0; crate::param::MAX_ELEMENTS];
            if let Some(Value::Vector(xs)) = (spec.get)(&p) {
                buf.iter_mut().zip(xs).for_each(|(b, x)| *b = *x);
            }
            if let Some(last) = buf.get_mut(n - 1) {
                *last = f64::NAN;
            }
            let v = if n == 1 { Value::Number(f64::NAN) } else { Value::Vector(&buf[..n]) };
            (spec.set)(&mut p, v);
            assert_eq!(p.validate(), Err(crate::Error::InvalidParameter(*id)), "{}", spec.name);
        }
    }

    #[test]
    fn the_table_has_one_entry_per_parameter_id_in_declaration_order() {
        assert_eq!(PARAMS.len(), ParamId::ALL.len());
        for (spec, id) in PARAMS.iter().zip(ParamId::ALL) {
            assert_eq!(spec.name, id.name());
            assert_eq!(id.spec().name, id.name());
        }
    }
}
