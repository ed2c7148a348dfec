//! Parameter identifiers: one per entry of the parameter table ([`crate::config::PARAMS`]),
//! with its dotted name and doc line. A leaf module (it imports nothing from the crate) so that
//! [`crate::Error`] can name a parameter while `config` reports its errors with that type.
//!
//! The unit, range and accessor of each parameter are in [`crate::config::PARAMS`], in the
//! same order.

macro_rules! param_ids {
    ($( $id:ident, $name:literal, $doc:literal; )*) => {
        /// Identifies one parameter (or one array of parameters) of [`crate::config::Params`].
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
        #[non_exhaustive]
        pub enum ParamId {
            $( #[doc = $doc] $id, )*
        }

        impl ParamId {
            /// Every identifier, in declaration order (the order of the parameter table).
            #[cfg(test)]
            pub(crate) const ALL: &[ParamId] = &[ $( ParamId::$id, )* ];

            /// Dotted name, as in the TOML configuration (`image.mu_c`).
            #[must_use]
            pub const fn name(self) -> &'static str {
                match self { $( ParamId::$id => $name, )* }
            }

            /// One line of documentation (also the variant's doc).
            #[must_use]
            pub(crate) const fn doc(self) -> &'static str {
                match self { $( ParamId::$id => $doc, )* }
            }
        }
    };
}

param_ids! {
    ImageMuC, "image.mu_c", "contact enter threshold on the column-sum peak";
    ImageMuLeave, "image.mu_leave", "contact leave threshold (<= mu_c)";
    ImageDebounce, "image.debounce", "frames of disagreement before the contact state switches";
    ImageValidFraction, "image.valid_fraction", "fraction of the peak a column must exceed to enter the fit";
    ImageWidthDivisor, "image.width_divisor", "parabola width W = N / width_divisor";
    ImageDirection, "image.direction", "+1: column N-1 at positive theta; -1: column 0";
    ImageEdgeFraction, "image.edge_fraction", "edge threshold as a fraction of the peak (Edges localizer)";
    ImageEdgeHalfWidth, "image.edge_half_width", "nominal coupled half-angle (Edges localizer)";
    ImageEdgeLearnRate, "image.edge_learn_rate", "half-width learning rate (Edges localizer)";
    ImageOnsetContrast, "image.onset_contrast_db", "lit level below the tissue level on the frame's speckle scale (Onset, Lowest localizers)";
    ImageOnsetCoherence, "image.onset_coherence", "largest structure-tensor coherence of a lit band: speckle, not a ring-down (Onset, Lowest localizers)";
    ImageOnsetTop, "image.onset_top", "depth fraction within which a coupled line's echoes start (Onset, Lowest localizers)";
    ImageOnsetRun, "image.onset_run", "depth fraction, at least half of it lit, over which echoes continue to count as tissue (Onset, Lowest localizers)";
    ProbeRadius, "probe.radius", "arc radius r_p";
    ProbeSpan, "probe.span", "arc span Psi_p";
    ProbeCentre, "probe.e_c_p", "centre of curvature c_p in E";
    LawStiffness, "law.stiffness", "diagonal Cartesian stiffness K in O";
    LawInertia, "law.inertia", "diagonal desired inertia M_d";
    LawDampingRatio, "law.damping_ratio", "damping ratio zeta";
    LawNullspaceStiffness, "law.nullspace_stiffness", "null-space posture stiffness";
    LawQNullspace, "law.q_nullspace", "null-space posture";
    LawFeedforwardForceMax, "law.feedforward_force_max", "bound on the fed-forward force";
    LawFeedforwardMomentMax, "law.feedforward_moment_max", "bound on the fed-forward moment";
    LawWrenchCutoff, "law.wrench_cutoff_hz", "low-pass cutoff on the tared wrench";
    TareWindow, "tare.window", "tare ring-buffer length";
    TareDiscard, "tare.discard", "newest samples dropped at contact onset";
    TareSettle, "tare.settle", "wait after contact loss before collecting";
    TareInitial, "tare.initial", "offset before the first tare";
    TareSampleMax, "tare.sample_max", "largest wrench component the tare collects";
    TareMaxTurn, "tare.max_turn", "rotation of E beyond which the tare offset is not trusted";
    EstimatorOmega, "estimator.omega", "theta tracker natural frequency";
    EstimatorMaxRate, "estimator.max_rate", "bound on |thetadot_C|";
    EstimatorMaxAccel, "estimator.max_accel", "bound on |thetaddot_C|";
    EstimatorStaleAfter, "estimator.stale_after", "stale-stream timeout";
    EstimatorSurfaceK, "estimator.surface_k", "surface points per local plane (k)";
    EstimatorBlend, "estimator.blend", "cross-fade between image and geometric estimates";
    SafetyTauMax, "safety.tau_max", "per-joint torque bound";
    SafetyDtauMax, "safety.dtau_max", "per-joint torque change bound per cycle";
    SafetyForceMax, "safety.force_max", "force watchdog on the tared force";
    SafetyRawForceMax, "safety.raw_force_max", "force watchdog on the raw (untared) force";
    SafetyMomentMax, "safety.moment_max", "moment watchdog on the raw moment at E";
    SafetyPeriod, "safety.period", "nominal loop period";
    LawFrictionCoulomb, "law.friction_coulomb", "joint Coulomb friction feed-forward (0 = off)";
    LawFrictionSmoothing, "law.friction_smoothing", "smoothing velocity of the friction feed-forward";
    LawIntegralRate, "law.integral_rate", "integral rate on the contact-point error in contact (0 = off)";
    LawIntegralMax, "law.integral_max", "bound on each component of the integral's setpoint offset";
    LawForceTarget, "law.force_target", "target normal force of the force term (0 = off)";
    LawForceRate, "law.force_rate", "rate of the force term";
    LawForceGain, "law.force_gain", "proportional gain of the force term";
}
