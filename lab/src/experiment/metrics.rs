//! The experiments' summaries across trials, typed: [`LocalizeMetrics`], [`StaticMetrics`],
//! [`ScanMetrics`], and the demo's [`DemoMetrics`] holding all three. `metrics.json` is their
//! serde serialisation (a NaN, e.g. a mean over no frames, is written as `null`); each carries
//! the paper's numbers ([`PAPER`]) under `paper`. Means and SDs are across trials
//! ([`Stat`]); `per_trial` lists the per-trial values they come from.

use std::collections::BTreeMap;

use contactus_core::config::{Localizer, Mode};
use serde::Serialize;

use super::analysis::{
    BIN_MIN_DEG, BINS, EstimatorTrial, LOCALIZERS, LocalizeTrial, ScanTrial, Stat, StaticTrial, SweepErrors,
    localizer_name,
};
use super::paper::{PAPER, PaperLocalize, PaperScan, PaperStatic};
use super::{Axis, Task, TrialOut};

fn stat(v: impl Iterator<Item = f64>) -> Stat {
    Stat::of(&v.collect::<Vec<_>>())
}

/// One 1-deg roll bin of an estimator, all trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BinMetrics {
    /// Lower edge of the bin, deg.
    pub roll_deg_from: f64,
    /// Mean signed Y error in the bin, mm (NaN: no frame).
    pub mean_error_mm: f64,
    /// Frames in the bin.
    pub frames: usize,
}

/// One estimator over the localisation trials.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EstimatorMetrics {
    /// Y-error RMSE, mean across trials, mm.
    pub rmse_mm: f64,
    /// Its SD, mm.
    pub rmse_sd_mm: f64,
    /// Mean signed Y error, mean across trials, mm.
    pub mean_signed_mm: f64,
    /// Its SD, mm.
    pub mean_signed_sd_mm: f64,
    /// Per trial.
    pub per_trial: Vec<EstimatorTrial>,
    /// Per 1-deg roll bin from -15 deg.
    pub bins: Vec<BinMetrics>,
}

/// The localisation experiment: the controller's estimator at the top, every estimator under
/// `estimators`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LocalizeMetrics {
    /// The controller's estimator: RMSE, mm.
    pub rmse_mm: f64,
    /// Its SD, mm.
    pub rmse_sd_mm: f64,
    /// The controller's estimator: mean signed error, mm.
    pub mean_signed_mm: f64,
    /// Its SD, mm.
    pub mean_signed_sd_mm: f64,
    /// The controller's estimator.
    pub localizer: &'static str,
    /// The estimator of the lowest RMSE.
    pub best_estimator: Option<&'static str>,
    /// Localisation trials.
    pub trials: usize,
    /// Every estimator, by name.
    pub estimators: BTreeMap<&'static str, EstimatorMetrics>,
    /// The paper's numbers.
    pub paper: PaperLocalize,
}

impl LocalizeMetrics {
    /// From the localisation analyses of `outs` (trials without one are skipped).
    #[must_use]
    pub fn of(outs: &[&TrialOut], controller: Localizer) -> Self {
        let trials: Vec<&LocalizeTrial> = outs.iter().filter_map(|t| t.localize.as_ref()).collect();
        let mut estimators = BTreeMap::new();
        let mut best: Option<(&'static str, f64)> = None;
        for (k, &l) in LOCALIZERS.iter().enumerate() {
            let per: Vec<EstimatorTrial> =
                trials.iter().filter_map(|t| t.estimators.get(k).map(|e| e.1.clone())).collect();
            let rmse = stat(per.iter().map(|e| e.rmse_mm));
            let signed = stat(per.iter().map(|e| e.mean_signed_mm));
            let bins = (0..BINS)
                .map(|b| {
                    let (s, n) =
                        per.iter().fold((0.0, 0usize), |(s, n), e| (s + e.bins[b].0, n + e.bins[b].1));
                    BinMetrics {
                        roll_deg_from: BIN_MIN_DEG + b as f64,
                        mean_error_mm: if n > 0 { s / n as f64 } else { f64::NAN },
                        frames: n,
                    }
                })
                .collect();
            if best.is_none_or(|(_, r)| rmse.mean < r) {
                best = Some((localizer_name(l), rmse.mean));
            }
            estimators.insert(
                localizer_name(l),
                EstimatorMetrics {
                    rmse_mm: rmse.mean,
                    rmse_sd_mm: rmse.sd,
                    mean_signed_mm: signed.mean,
                    mean_signed_sd_mm: signed.sd,
                    per_trial: per,
                    bins,
                },
            );
        }
        let own = estimators.get(localizer_name(controller));
        let own_of = |f: fn(&EstimatorMetrics) -> f64| own.map_or(f64::NAN, f);
        LocalizeMetrics {
            rmse_mm: own_of(|e| e.rmse_mm),
            rmse_sd_mm: own_of(|e| e.rmse_sd_mm),
            mean_signed_mm: own_of(|e| e.mean_signed_mm),
            mean_signed_sd_mm: own_of(|e| e.mean_signed_sd_mm),
            localizer: localizer_name(controller),
            best_estimator: best.map(|b| b.0),
            trials: trials.len(),
            estimators,
            paper: PAPER.localize,
        }
    }

    /// The estimator named `name` (`parabola`, `edges`).
    #[must_use]
    pub fn estimator(&self, name: &str) -> Option<&EstimatorMetrics> {
        self.estimators.get(name)
    }
}

/// Static rolling under one law (and tare variant), across trials.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StaticModeMetrics {
    /// The controller's position error `|x_p|`, RMSE, mm.
    pub position_rmse_mm: f64,
    /// Its SD, mm.
    pub position_rmse_sd_mm: f64,
    /// The true lowest arc point against the desired point, RMSE, mm.
    pub lowest_point_rmse_mm: f64,
    /// Its SD, mm.
    pub lowest_point_rmse_sd_mm: f64,
    /// Roll RMSE, deg.
    pub roll_rmse_deg: f64,
    /// Its SD, deg.
    pub roll_rmse_sd_deg: f64,
    /// Peak plate force during the roll, N.
    pub peak_force_n: f64,
    /// Its SD, N.
    pub peak_force_sd_n: f64,
    /// Peak over the nominal 15 N, N.
    pub peak_excess_n: f64,
    /// Its SD, N.
    pub peak_excess_sd_n: f64,
    /// Mean plate force over the last second of settling, N.
    pub settled_force_n: f64,
    /// Deepest indentation of the lowest point during the roll, mm.
    pub max_depth_mm: f64,
    /// RMSE of the plate force about the nominal over the roll, N (mean over trials).
    pub plate_rmse_n: f64,
    /// Smallest plate force over the roll, N (the smallest over trials).
    pub plate_min_n: f64,
    /// Largest plate force over the roll, N (the largest over trials).
    pub plate_max_n: f64,
    /// Per trial.
    pub per_trial: Vec<StaticTrial>,
}

impl StaticModeMetrics {
    /// Across `per` (None if empty).
    #[must_use]
    pub fn of(per: Vec<StaticTrial>) -> Option<Self> {
        if per.is_empty() {
            return None;
        }
        let f = |g: fn(&StaticTrial) -> f64| stat(per.iter().map(g));
        let (pos, low, roll) =
            (f(|s| s.position_rmse_mm), f(|s| s.lowest_point_rmse_mm), f(|s| s.roll_rmse_deg));
        let (peak, exc) = (f(|s| s.peak_force_n), f(|s| s.peak_excess_n));
        Some(StaticModeMetrics {
            position_rmse_mm: pos.mean,
            position_rmse_sd_mm: pos.sd,
            lowest_point_rmse_mm: low.mean,
            lowest_point_rmse_sd_mm: low.sd,
            roll_rmse_deg: roll.mean,
            roll_rmse_sd_deg: roll.sd,
            peak_force_n: peak.mean,
            peak_force_sd_n: peak.sd,
            peak_excess_n: exc.mean,
            peak_excess_sd_n: exc.sd,
            settled_force_n: f(|s| s.settled_force_n).mean,
            max_depth_mm: f(|s| s.max_depth_mm).mean,
            plate_rmse_n: f(|s| s.plate_rmse_n).mean,
            plate_min_n: per.iter().map(|s| s.plate_min_n).fold(f64::INFINITY, f64::min),
            plate_max_n: per.iter().map(|s| s.plate_max_n).fold(f64::NEG_INFINITY, f64::max),
            per_trial: per,
        })
    }
}

/// The static-rolling experiment: each law present, and the peak-force ratio.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StaticMetrics {
    /// The contact-aware law.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub proposed: Option<StaticModeMetrics>,
    /// The baseline without a tare.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline: Option<StaticModeMetrics>,
    /// The baseline tared once out of contact.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline_static_tare: Option<StaticModeMetrics>,
    /// Peak force, proposed over baseline (None unless both ran).
    pub peak_force_ratio: Option<f64>,
    /// The paper's numbers.
    pub paper: PaperStatic,
}

impl StaticMetrics {
    /// From the static analyses of the rolling trials in `outs`.
    #[must_use]
    pub fn of(outs: &[&TrialOut]) -> Self {
        let mode = |mode: Mode, tared: bool| {
            StaticModeMetrics::of(
                outs.iter()
                    .filter(|t| matches!(t.task, Task::Rolling { mode: x, static_tare: s, .. } if x == mode && s == tared))
                    .filter_map(|t| t.statics)
                    .collect(),
            )
        };
        let proposed = mode(Mode::Proposed, false);
        let baseline = mode(Mode::Baseline, false);
        let peak_force_ratio = match (&proposed, &baseline) {
            (Some(p), Some(b)) => Some(p.peak_force_n / b.peak_force_n),
            _ => None,
        };
        StaticMetrics {
            proposed,
            baseline,
            baseline_static_tare: mode(Mode::Baseline, true),
            peak_force_ratio,
            paper: PAPER.statics,
        }
    }

    /// The law `mode` without the static tare.
    #[must_use]
    pub fn mode(&self, mode: Mode) -> Option<&StaticModeMetrics> {
        match mode {
            Mode::Proposed => self.proposed.as_ref(),
            Mode::Baseline => self.baseline.as_ref(),
        }
    }
}

/// One point's errors against the desired point over the sweeps, across trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SweepMetrics {
    /// RMSE along the sweep, mm.
    pub along_rmse_mm: f64,
    /// Its SD, mm.
    pub along_rmse_sd_mm: f64,
    /// RMSE orthogonal to it in the surface plane, mm.
    pub orth_rmse_mm: f64,
    /// Its SD, mm.
    pub orth_rmse_sd_mm: f64,
    /// RMSE along the surface normal, mm.
    pub normal_rmse_mm: f64,
    /// Its SD, mm.
    pub normal_rmse_sd_mm: f64,
}

impl SweepMetrics {
    /// Across `per`.
    #[must_use]
    pub fn of(per: &[SweepErrors]) -> Self {
        let a = stat(per.iter().map(|e| e.along_rmse_mm));
        let o = stat(per.iter().map(|e| e.orth_rmse_mm));
        let n = stat(per.iter().map(|e| e.normal_rmse_mm));
        SweepMetrics {
            along_rmse_mm: a.mean,
            along_rmse_sd_mm: a.sd,
            orth_rmse_mm: o.mean,
            orth_rmse_sd_mm: o.sd,
            normal_rmse_mm: n.mean,
            normal_rmse_sd_mm: n.sd,
        }
    }
}

/// Scanning along one axis: the controller's contact point `p_C` at the top, the true lowest
/// point under `lowest_point`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScanAxisMetrics {
    /// The controller's contact point.
    #[serde(flatten)]
    pub contact_point: SweepMetrics,
    /// The true lowest arc point.
    pub lowest_point: SweepMetrics,
    /// Largest |error| of `p_C` along S's (x, y, z) during the roll transitions, over the
    /// trials, mm.
    pub transition_max_mm: [f64; 3],
    /// The same for the lowest point, mm.
    pub transition_max_lowest_point_mm: [f64; 3],
    /// Peak plate force over the scan, mean across trials, N.
    pub peak_force_n: f64,
    /// Per trial.
    pub per_trial: Vec<ScanTrial>,
}

impl ScanAxisMetrics {
    /// Across `per` (None if empty).
    #[must_use]
    pub fn of(per: Vec<ScanTrial>) -> Option<Self> {
        if per.is_empty() {
            return None;
        }
        let max3 = |g: fn(&ScanTrial) -> [f64; 3]| {
            let mut out = [0.0f64; 3];
            for s in &per {
                for (o, x) in out.iter_mut().zip(g(s)) {
                    *o = o.max(x);
                }
            }
            out
        };
        Some(ScanAxisMetrics {
            contact_point: SweepMetrics::of(&per.iter().map(|s| s.contact_point).collect::<Vec<_>>()),
            lowest_point: SweepMetrics::of(&per.iter().map(|s| s.lowest_point).collect::<Vec<_>>()),
            transition_max_mm: max3(|s| s.transition_max_mm),
            transition_max_lowest_point_mm: max3(|s| s.transition_max_lowest_mm),
            peak_force_n: stat(per.iter().map(|s| s.peak_force_n)).mean,
            per_trial: per,
        })
    }
}

/// The scanning experiment: each axis present.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScanMetrics {
    /// Sweeps along Y.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<ScanAxisMetrics>,
    /// Sweeps along X.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x: Option<ScanAxisMetrics>,
    /// The paper's numbers.
    pub paper: PaperScan,
}

impl ScanMetrics {
    /// From the scan analyses of `outs`.
    #[must_use]
    pub fn of(outs: &[&TrialOut]) -> Self {
        let axis = |axis: Axis| {
            ScanAxisMetrics::of(
                outs.iter().filter(|t| t.task == Task::Scan(axis)).filter_map(|t| t.scan).collect(),
            )
        };
        ScanMetrics { y: axis(Axis::Y), x: axis(Axis::X), paper: PAPER.scan }
    }

    /// The axis `a`.
    #[must_use]
    pub fn axis(&self, a: Axis) -> Option<&ScanAxisMetrics> {
        match a {
            Axis::Y => self.y.as_ref(),
            Axis::X => self.x.as_ref(),
        }
    }
}

/// The phantom in the demo's setup.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PhantomMetrics {
    /// Static force with the lowest arc point 3 mm deep at zero roll, N.
    pub force_at_3mm_n: f64,
    /// Mean settled plate force of the rolling trials, N.
    pub settled_plate_force_n: f64,
}

/// How the demo ran.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoRun {
    /// Trials per experiment.
    pub trials: usize,
    /// Seed of the first trial.
    pub seed: u64,
    /// `--quick`.
    pub quick: bool,
    /// Worker threads.
    pub threads: usize,
    /// The controller's estimator.
    pub localizer: &'static str,
    /// The simulator's B-mode model (`--bmode`).
    pub bmode: &'static str,
    /// Roll phase, s.
    pub roll_duration_s: f64,
    /// Each sweep, s.
    pub sweep_duration_s: f64,
    /// Simulated time of all trials, s.
    pub sim_seconds: f64,
    /// Wall time of the trials, s.
    pub simulation_wall_seconds: f64,
    /// Simulated over wall seconds, all threads.
    pub realtime_factor_all_threads: f64,
    /// Simulated over wall seconds per pool thread.
    pub realtime_factor_per_pool_thread: f64,
    /// Frames processed by the core.
    pub frames_processed: u64,
    /// Frames lost by the stream.
    pub frames_lost: u64,
    /// Faults latched, one line each.
    pub faults: Vec<String>,
    /// Cycles with a joint torque at `tau_max`, over all trials.
    pub torque_limit_hits: u64,
    /// Cycles with a joint torque change at the rate bound `dtau_max`, over all trials.
    pub torque_rate_hits: u64,
    /// Wall time of the whole demo (outputs included), s.
    pub wall_seconds: f64,
}

/// `contactus demo`'s `metrics.json`: the three experiments, the phantom and the real-time
/// factor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoMetrics {
    /// Localisation.
    pub localize: LocalizeMetrics,
    /// Static rolling.
    #[serde(rename = "static")]
    pub statics: StaticMetrics,
    /// Scanning.
    pub scan: ScanMetrics,
    /// The phantom.
    pub phantom: PhantomMetrics,
    /// The closed loop's real-time factor on one thread, measured alone.
    pub realtime_factor: f64,
    /// How it ran.
    pub run: DemoRun,
    /// The proposed law under our preset (`Params::contactus`), same protocols and seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contactus: Option<PresetMetrics>,
}

/// The proposed law's experiments under one preset.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PresetMetrics {
    /// The preset's name.
    pub preset: &'static str,
    /// The controller's estimator.
    pub localizer: &'static str,
    /// Localisation (every estimator on this run's frames).
    pub localize: LocalizeMetrics,
    /// Static rolling (proposed law only).
    #[serde(rename = "static")]
    pub statics: StaticMetrics,
    /// Scanning.
    pub scan: ScanMetrics,
    /// Faults latched, one line each.
    pub faults: Vec<String>,
    /// Cycles with a joint torque at `tau_max`.
    pub torque_limit_hits: u64,
    /// Cycles with a joint torque change at the rate bound `dtau_max`.
    pub torque_rate_hits: u64,
}

/// How `contactus experiment` ran.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExperimentRun {
    /// `localize`, `static` or `scan`.
    pub experiment: &'static str,
    /// Trials per task.
    pub trials: usize,
    /// Seed of the first trial.
    pub seed: u64,
    /// The controller's estimator.
    pub localizer: &'static str,
    /// The simulator's B-mode model (`--bmode`).
    pub bmode: &'static str,
    /// Roll phase, s.
    pub roll_duration_s: f64,
    /// Each sweep, s.
    pub sweep_duration_s: f64,
    /// Simulated over wall seconds per pool thread.
    pub realtime_factor: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Frames processed by the core.
    pub frames_processed: u64,
    /// Frames lost by the stream.
    pub frames_lost: u64,
    /// Faults latched, one line each.
    pub faults: Vec<String>,
    /// Cycles with a joint torque at `tau_max`, over all trials.
    pub torque_limit_hits: u64,
    /// Cycles with a joint torque change at the rate bound `dtau_max`, over all trials.
    pub torque_rate_hits: u64,
}

/// `contactus experiment`'s `metrics.json`: one experiment's metrics with `run` beside its
/// keys.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExperimentMetrics<M> {
    /// The experiment's metrics.
    #[serde(flatten)]
    pub metrics: M,
    /// How it ran.
    pub run: ExperimentRun,
}

/// Simulated seconds per wall second of one thread, over the trials.
#[must_use]
pub fn realtime_factor(outs: &[TrialOut]) -> f64 {
    let sim: f64 = outs.iter().map(|t| t.sim_seconds).sum();
    let wall: f64 = outs.iter().map(|t| t.wall_seconds).sum();
    sim / wall.max(1e-9)
}

/// Faults latched over the trials, one line each.
#[must_use]
pub fn faults(outs: &[TrialOut]) -> Vec<String> {
    outs.iter().filter_map(|t| t.fault.clone()).collect()
}

/// Cycles with a joint torque at `tau_max`, over the trials.
#[must_use]
pub fn limit_hits(outs: &[TrialOut]) -> u64 {
    outs.iter().map(|t| t.limit_hits).sum()
}

/// Cycles with a joint torque change at `dtau_max`, over the trials.
#[must_use]
pub fn rate_hits(outs: &[TrialOut]) -> u64 {
    outs.iter().map(|t| t.rate_hits).sum()
}

/// Frames processed and lost over the trials.
#[must_use]
pub fn frames(outs: &[TrialOut]) -> (u64, u64) {
    outs.iter().fold((0, 0), |(p, l), t| (p + t.frames.0, l + t.frames.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run() -> ExperimentRun {
        ExperimentRun {
            experiment: "static",
            trials: 0,
            seed: 1,
            localizer: "parabola",
            bmode: "simple",
            roll_duration_s: 20.0,
            sweep_duration_s: 18.0,
            realtime_factor: 1.0,
            wall_seconds: 0.0,
            frames_processed: 0,
            frames_lost: 0,
            faults: vec![],
            torque_limit_hits: 0,
            torque_rate_hits: 0,
        }
    }

    #[test]
    fn a_static_run_without_trials_writes_only_the_ratio_the_paper_and_run() {
        // GIVEN no trials WHEN the static metrics are serialised beside `run`
        let m = ExperimentMetrics { metrics: StaticMetrics::of(&[]), run: run() };
        let v = serde_json::to_value(&m).unwrap();
        // THEN absent laws are absent keys, the ratio is null and `run` sits beside `paper`
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys, ["paper", "peak_force_ratio", "run"]);
        assert!(v["peak_force_ratio"].is_null());
        assert_eq!(v["paper"]["baseline"]["peak_force_n"], 31.56);
        assert_eq!(v["run"]["experiment"], "static");
    }

    #[test]
    fn localize_metrics_name_every_estimator_and_nan_is_null() {
        let m = LocalizeMetrics::of(&[], Localizer::Parabola);
        let v = serde_json::to_value(&m).unwrap();
        for l in LOCALIZERS {
            let e = &v["estimators"][localizer_name(l)];
            assert_eq!(e["bins"].as_array().map(Vec::len), Some(BINS), "{e}");
            // No frame in any bin: the mean is NaN, written as null.
            assert!(e["bins"][0]["mean_error_mm"].is_null());
        }
        assert_eq!(v["localizer"], "parabola");
        assert_eq!(v["paper"]["rmse_mm"], 1.464);
    }
}
