//! Metrics of the three experiments, computed from a run's cycles and frames (method.md §8
//! lists the paper's numbers they are compared with).
//!
//! - localize: for every frame acquired during the roll and in image contact, the contact
//!   point the estimator places on the arc (`p_E + R_E (c_p + r_p R_x(theta) e3)` at the
//!   acquisition pose) against the true lowest arc point at the same pose; signed Y error.
//! - static: over the roll phase, the controller's position error `|x_p|` (controlled point vs
//!   desired), the true lowest point vs the desired point, the roll error, the peak force on
//!   the plate and its excess over the nominal 15 N.
//! - scan: over the sweeps, the controller's contact point `p_C` vs the desired point along
//!   the sweep, orthogonal to it in the surface plane, and along the normal; the same for the
//!   true lowest point; the largest coordinate-wise excursions during the roll transitions.

use contactus_core::config::Localizer;
use contactus_core::geometry::arc_point_e;
use contactus_core::param::Named;
use contactus_core::plan::Phase;
use contactus_core::types::Vec3;
use contactus_core::{FrameProcessor, FrameView, Layout};
use contactus_sim::bmode::ROWS;
use contactus_sim::phantom::{CALIBRATION_FORCE, LINES};
use serde::Serialize;

use super::runner::{Cycle, RunOutput};

/// Mean and standard deviation across trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one trial).
    pub sd: f64,
}

impl Stat {
    /// Of a list of per-trial values.
    #[must_use]
    pub fn of(v: &[f64]) -> Self {
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Stat { mean, sd }
    }
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 { f64::NAN } else { (s / n as f64).sqrt() }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn sd(v: &[f64]) -> f64 {
    let m = mean(v.iter().copied());
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// Name of an estimator in reports and JSON: the configuration's name (`Localizer::NAMES`).
#[must_use]
pub fn localizer_name(l: Localizer) -> &'static str {
    l.name()
}

/// Every estimator the core offers, the paper's first (the order of `Localizer::ALL`; a test
/// checks they agree).
pub const LOCALIZERS: [Localizer; 4] =
    [Localizer::Parabola, Localizer::Edges, Localizer::Onset, Localizer::Lowest];

/// Parses a name of `Localizer::NAMES` (`parabola`, `edges`, `onset`, `lowest`).
#[must_use]
pub fn parse_localizer(s: &str) -> Option<Localizer> {
    Localizer::from_name(s)
}

/// Roll bins of 1 deg from -15 to +15 deg.
pub const BINS: usize = 30;
/// Lower edge of the first bin, deg.
pub const BIN_MIN_DEG: f64 = -15.0;

/// One frame of a localisation trial.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRow {
    /// Acquisition time, s.
    pub t_acq: f64,
    /// Measured roll at acquisition, rad.
    pub roll: f64,
    /// True lowest point's Y in S, m.
    pub low_y: f64,
    /// Each estimator's contact point Y in S, m (`None` out of contact).
    pub est_y: Vec<Option<f64>>,
}

/// One estimator over one trial.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EstimatorTrial {
    /// Y-error RMSE, mm.
    pub rmse_mm: f64,
    /// Mean signed Y error (estimate minus lowest point), mm.
    pub mean_signed_mm: f64,
    /// Frames used.
    pub frames: usize,
    /// Per 1-deg roll bin: (sum of errors mm, count).
    #[serde(skip)]
    pub bins: Vec<(f64, usize)>,
}

/// Localisation analysis of a rolling run.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalizeTrial {
    /// Estimators, in the order given.
    pub estimators: Vec<(Localizer, EstimatorTrial)>,
    /// Every frame of the roll phase.
    pub rows: Vec<FrameRow>,
}

/// Runs each estimator (its own `FrameProcessor`, same parameters otherwise) over the run's
/// tapped frames and compares the contact Y with the lowest arc point.
#[must_use]
pub fn localize(run: &RunOutput, localizers: &[Localizer]) -> LocalizeTrial {
    let mut processors: Vec<FrameProcessor> = localizers
        .iter()
        .map(|&l| {
            let mut p = run.sim.core;
            p.image.localizer = l;
            FrameProcessor::new(&p)
        })
        .collect();
    let probe = run.sim.core.probe;
    let mut rows = Vec::new();
    for f in &run.frames {
        let Ok(view) = FrameView::new(&f.pixels, ROWS, LINES, Layout::ScanLineMajor) else { continue };
        let c: &Cycle = run.cycle_at(f.t_acq);
        let est_y: Vec<Option<f64>> = processors
            .iter_mut()
            .map(|p| {
                p.set_indentation(c.indentation);
                let m = p.process(&view, f.t_acq).ok()?;
                let loc = m.loc?;
                let o = c.o_p_e + c.o_r_e * arc_point_e(&probe, loc.theta);
                Some(run.frame.s_from_o(&o).y)
            })
            .collect();
        if c.phase == Phase::Roll {
            rows.push(FrameRow { t_acq: f.t_acq, roll: c.roll, low_y: c.p_low.y, est_y });
        }
    }
    let estimators = localizers
        .iter()
        .enumerate()
        .map(|(i, &l)| {
            let errs: Vec<(f64, f64)> =
                rows.iter().filter_map(|r| r.est_y[i].map(|y| (r.roll, (y - r.low_y) * 1e3))).collect();
            let mut bins = vec![(0.0, 0usize); BINS];
            for &(roll, e) in &errs {
                let b = (roll.to_degrees() - BIN_MIN_DEG).floor().clamp(0.0, (BINS - 1) as f64) as usize;
                bins[b].0 += e;
                bins[b].1 += 1;
            }
            let trial = EstimatorTrial {
                rmse_mm: rms(errs.iter().map(|e| e.1)),
                mean_signed_mm: mean(errs.iter().map(|e| e.1)),
                frames: errs.len(),
                bins,
            };
            (l, trial)
        })
        .collect();
    LocalizeTrial { estimators, rows }
}

/// Static-rolling metrics of one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StaticTrial {
    /// RMSE of the controller's position error `|x_p|` over the roll, mm.
    pub position_rmse_mm: f64,
    /// SD of the raw `|x_p|`, mm.
    pub position_sd_mm: f64,
    /// RMSE of the true lowest arc point against the desired point, mm.
    pub lowest_point_rmse_mm: f64,
    /// Roll RMSE (measured minus desired), deg.
    pub roll_rmse_deg: f64,
    /// Peak compressive force on the plate during the roll, N.
    pub peak_force_n: f64,
    /// Peak excess over the nominal 15 N (on every phantom), N.
    pub peak_excess_n: f64,
    /// The nominal force, N (15 N, the paper's force at 3 mm on its phantom).
    pub nominal_force_n: f64,
    /// RMSE of the plate force about the nominal over the roll, N.
    pub plate_rmse_n: f64,
    /// Smallest plate force over the roll, N.
    pub plate_min_n: f64,
    /// Largest plate force over the roll (the peak), N.
    pub plate_max_n: f64,
    /// Mean plate force over the last second of settling (before the roll), N.
    pub settled_force_n: f64,
    /// Deepest indentation of the lowest point during the roll, mm.
    pub max_depth_mm: f64,
}

/// Static-rolling analysis.
#[must_use]
pub fn static_roll(run: &RunOutput) -> StaticTrial {
    let roll: Vec<&Cycle> = run.cycles.iter().filter(|c| c.phase == Phase::Roll).collect();
    let xp: Vec<f64> = roll.iter().map(|c| c.x_p.norm() * 1e3).collect();
    let peak = roll.iter().map(|c| c.plate).fold(f64::NEG_INFINITY, f64::max);
    let settle_end = roll.first().map_or(0.0, |c| c.t);
    // The protocol's nominal force, also on a phantom of another stiffness (the robustness
    // runs): 15 N is what the protocol asks for; the paper's 3 mm is how it gets it.
    let nominal = CALIBRATION_FORCE;
    StaticTrial {
        position_rmse_mm: rms(xp.iter().copied()),
        position_sd_mm: sd(&xp),
        lowest_point_rmse_mm: rms(roll.iter().map(|c| (c.p_low - c.p_d).norm() * 1e3)),
        roll_rmse_deg: rms(roll.iter().map(|c| (c.roll - c.roll_d).to_degrees())),
        peak_force_n: peak,
        peak_excess_n: peak - nominal,
        nominal_force_n: nominal,
        plate_rmse_n: rms(roll.iter().map(|c| c.plate - nominal)),
        plate_min_n: roll.iter().map(|c| c.plate).fold(f64::INFINITY, f64::min),
        plate_max_n: peak,
        settled_force_n: mean(
            run.cycles
                .iter()
                .filter(|c| c.phase == Phase::Settle && c.t >= settle_end - 1.0)
                .map(|c| c.plate),
        ),
        max_depth_mm: roll.iter().map(|c| -c.p_low.z * 1e3).fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Errors of one point against the desired point, split along / orthogonal / normal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SweepErrors {
    /// RMSE along the sweep direction, mm.
    pub along_rmse_mm: f64,
    /// RMSE orthogonal to it in the surface plane, mm.
    pub orth_rmse_mm: f64,
    /// RMSE along the surface normal, mm.
    pub normal_rmse_mm: f64,
}

/// Scan metrics of one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ScanTrial {
    /// The controller's (image-derived) contact point over the sweeps.
    pub contact_point: SweepErrors,
    /// The true lowest arc point over the sweeps.
    pub lowest_point: SweepErrors,
    /// Largest |error| of the contact point along S's (x, y, z) during the roll transitions,
    /// mm.
    pub transition_max_mm: [f64; 3],
    /// The same for the true lowest point, mm.
    pub transition_max_lowest_mm: [f64; 3],
    /// Peak plate force over the whole scan, N.
    pub peak_force_n: f64,
}

fn sweep_errors(sweep: &[&Cycle], axis: &Vec3, point: impl Fn(&Cycle) -> Vec3) -> SweepErrors {
    let orth = Vec3::z().cross(axis);
    let e = |c: &Cycle| (point(c) - c.p_d) * 1e3;
    SweepErrors {
        along_rmse_mm: rms(sweep.iter().map(|c| e(c).dot(axis))),
        orth_rmse_mm: rms(sweep.iter().map(|c| e(c).dot(&orth))),
        normal_rmse_mm: rms(sweep.iter().map(|c| e(c).z)),
    }
}

fn max_abs(cycles: &[&Cycle], point: impl Fn(&Cycle) -> Vec3) -> [f64; 3] {
    let mut m = [0.0f64; 3];
    for c in cycles {
        let e = (point(c) - c.p_d) * 1e3;
        for (mi, ei) in m.iter_mut().zip(e.iter()) {
            *mi = mi.max(ei.abs());
        }
    }
    m
}

/// Scan analysis along the unit `axis` of S.
#[must_use]
pub fn scan(run: &RunOutput, axis: &Vec3) -> ScanTrial {
    let sweep: Vec<&Cycle> = run.cycles.iter().filter(|c| matches!(c.phase, Phase::Sweep(_))).collect();
    let trans: Vec<&Cycle> = run.cycles.iter().filter(|c| matches!(c.phase, Phase::Transition(_))).collect();
    ScanTrial {
        contact_point: sweep_errors(&sweep, axis, |c| c.p_c),
        lowest_point: sweep_errors(&sweep, axis, |c| c.p_low),
        transition_max_mm: max_abs(&trans, |c| c.p_c),
        transition_max_lowest_mm: max_abs(&trans, |c| c.p_low),
        peak_force_n: run.cycles.iter().map(|c| c.plate).fold(f64::NEG_INFINITY, f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_order_lists_every_localizer_once_in_the_cores_order() {
        assert_eq!(&LOCALIZERS[..], Localizer::ALL);
        for l in LOCALIZERS {
            assert_eq!(parse_localizer(localizer_name(l)), Some(l));
        }
    }
}
