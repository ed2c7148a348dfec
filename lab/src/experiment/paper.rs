//! The paper's reference numbers (physical FR3 on 4 % agar; `method.md` §8), in one place:
//! the comparison table, the `paper` blocks of `metrics.json` and the report all read
//! [`PAPER`].
//!
//! ```text
//! phantom            force at 3 mm indentation            about 15 N
//! localize           contact-point Y error RMSE           1.464 +- 0.143 mm
//!                    mean signed error                    1.036 +- 0.130 mm
//! static rolling     position RMSE, proposed vs baseline  1.115 vs 1.210 mm
//!                    roll error                           0.360 vs 0.369 deg
//!                    peak compressive force               20.09 vs 31.56 N
//! scan (Y, X)        RMSE along the sweep                 0.93, 1.60 mm
//!                    orthogonal RMSE                      1.76, 0.25 mm
//!                    surface-normal RMSE                  0.40, 0.47 mm
//!                    max transition excursion (X, Y, Z)   (3.12, 2.43, 2.03), (2.95, 2.63, 0.87) mm
//! ```
//!
//! The peak excess is the peak force minus the nominal 15 N; the transition excursions are the
//! paper's figures for the roll transitions of the scans (not in `method.md`'s table).

use serde::Serialize;

/// Localisation while rolling +-15 deg at a fixed point: the contact point's Y error against
/// the lowest arc point, mm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperLocalize {
    /// RMSE, mm.
    pub rmse_mm: f64,
    /// Its SD across trials, mm.
    pub rmse_sd_mm: f64,
    /// Mean signed error, mm.
    pub mean_signed_mm: f64,
    /// Its SD across trials, mm.
    pub mean_signed_sd_mm: f64,
}

/// Static rolling under one law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperStaticMode {
    /// Position RMSE, mm.
    pub position_rmse_mm: f64,
    /// Roll RMSE, deg.
    pub roll_rmse_deg: f64,
    /// Peak compressive force, N.
    pub peak_force_n: f64,
    /// Peak force over the nominal 15 N, N.
    pub peak_excess_n: f64,
}

/// Static rolling, both laws.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperStatic {
    /// The contact-aware law.
    pub proposed: PaperStaticMode,
    /// The fixed-tip baseline.
    pub baseline: PaperStaticMode,
    /// Peak force, proposed over baseline.
    pub peak_force_ratio: f64,
}

/// Scanning 50 mm at 2.75 mm/s along one axis, rolls -15/0/+15 deg.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperScanAxis {
    /// RMSE along the sweep, mm.
    pub along_rmse_mm: f64,
    /// RMSE orthogonal to it in the surface plane, mm.
    pub orth_rmse_mm: f64,
    /// RMSE along the surface normal, mm.
    pub normal_rmse_mm: f64,
    /// Largest excursion along S's (x, y, z) during the roll transitions, mm.
    pub transition_max_mm: [f64; 3],
}

/// Scanning along Y and X.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperScan {
    /// Sweeps along Y.
    pub y: PaperScanAxis,
    /// Sweeps along X.
    pub x: PaperScanAxis,
}

/// Every reference number of the paper the experiments compare with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Paper {
    /// The phantom's force at 3 mm indentation, N (the calibration point).
    pub phantom_force_at_3mm_n: f64,
    /// Localisation.
    pub localize: PaperLocalize,
    /// Static rolling.
    pub statics: PaperStatic,
    /// Scanning.
    pub scan: PaperScan,
}

const PROPOSED: PaperStaticMode = PaperStaticMode {
    position_rmse_mm: 1.115,
    roll_rmse_deg: 0.360,
    peak_force_n: 20.09,
    peak_excess_n: 5.09,
};
const BASELINE: PaperStaticMode = PaperStaticMode {
    position_rmse_mm: 1.210,
    roll_rmse_deg: 0.369,
    peak_force_n: 31.56,
    peak_excess_n: 16.56,
};

/// The paper's numbers (`method.md` §8).
pub const PAPER: Paper = Paper {
    phantom_force_at_3mm_n: 15.0,
    localize: PaperLocalize {
        rmse_mm: 1.464,
        rmse_sd_mm: 0.143,
        mean_signed_mm: 1.036,
        mean_signed_sd_mm: 0.130,
    },
    statics: PaperStatic {
        proposed: PROPOSED,
        baseline: BASELINE,
        peak_force_ratio: PROPOSED.peak_force_n / BASELINE.peak_force_n,
    },
    scan: PaperScan {
        y: PaperScanAxis {
            along_rmse_mm: 0.93,
            orth_rmse_mm: 1.76,
            normal_rmse_mm: 0.40,
            transition_max_mm: [3.12, 2.43, 2.03],
        },
        x: PaperScanAxis {
            along_rmse_mm: 1.60,
            orth_rmse_mm: 0.25,
            normal_rmse_mm: 0.47,
            transition_max_mm: [2.95, 2.63, 0.87],
        },
    },
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_excess_is_the_peak_over_the_nominal_15_n() {
        for m in [PAPER.statics.proposed, PAPER.statics.baseline] {
            assert!((m.peak_force_n - 15.0 - m.peak_excess_n).abs() < 1e-9, "{m:?}");
        }
    }

    #[test]
    fn the_peak_force_ratio_is_the_paper_s_36_percent_reduction() {
        assert!((1.0 - PAPER.statics.peak_force_ratio - 0.363).abs() < 5e-4);
    }
}
