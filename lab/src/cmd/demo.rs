//! `contactus demo [--out DIR]`: the paper's three experiments in the simulator (5 trials
//! each, both laws for static rolling), the table of our numbers beside the paper's, and
//! `DIR/report.md` + `DIR/metrics.json` + CSV + plots.
//!
//! The proposed-law rolling runs serve both the localisation and the static experiment (the
//! same protocol and seeds; the frame tap does not change the run).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use contactus_core::config::Mode;

use crate::experiment::analysis::{localizer_name, parse_localizer};
use crate::experiment::metrics::{DemoRun, PhantomMetrics, PresetMetrics};
use crate::experiment::{
    self, Axis, DemoMetrics, LocalizeMetrics, Options, Preset, ScanMetrics, StaticMetrics, Task, TrialOut,
};

/// Long help of `contactus demo`.
pub const LONG_ABOUT: &str = "The paper's three experiments closed loop in the simulator: \
localize (every estimator side by side), static rolling (proposed and baseline) and scanning \
along X and Y, 5 trials each on up to 2 threads. Prints our numbers beside the paper's and writes \
DIR/report.md, DIR/metrics.json, CSV series and PNG plots. --quick runs one short trial of each \
(a smoke test of the whole pipeline, not the paper's protocol).";

/// `contactus demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output directory (created if missing).
    #[arg(long, default_value = "contactus-demo")]
    pub out: PathBuf,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trials per experiment.
    #[arg(long, default_value_t = 5)]
    pub trials: usize,
    /// The controller's contact-centre estimator: parabola (the paper's), edges, onset or
    /// lowest.
    #[arg(long, default_value = "parabola", value_parser = clap::builder::PossibleValuesParser::new(<contactus_core::config::Localizer as contactus_core::param::Named>::NAMES))]
    pub localizer: String,
    /// The simulator's B-mode frames: simple (each line from its own element's coupling),
    /// physics (apertures, beam spread, PSF speckle, TGC, log compression; fast mode) or
    /// faithful (the physics model with fresh scatterers and per-pixel PSF every frame).
    #[arg(long, value_enum, default_value = "simple")]
    pub bmode: crate::experiment::BModeArg,
    /// One trial, 3 s roll and 3 s sweeps (pipeline check).
    #[arg(long)]
    pub quick: bool,
    /// Worker threads (default: up to 2).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs `contactus demo`.
pub fn run(args: &DemoArgs) -> ExitCode {
    match execute(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(super::EXIT_FAILURE)
        }
    }
}

/// The proposed law's metrics from one preset's runs.
fn preset_metrics(outs: &[TrialOut], o: &Options) -> PresetMetrics {
    let refs: Vec<&TrialOut> = outs.iter().collect();
    let rolling: Vec<&TrialOut> = refs.iter().copied().filter(|t| t.statics.is_some()).collect();
    let scans: Vec<&TrialOut> = refs.iter().copied().filter(|t| t.scan.is_some()).collect();
    PresetMetrics {
        preset: o.preset.name(),
        localizer: localizer_name(o.localizer),
        localize: LocalizeMetrics::of(&rolling, o.localizer),
        statics: StaticMetrics::of(&rolling),
        scan: ScanMetrics::of(&scans),
        faults: experiment::metrics::faults(outs),
        torque_limit_hits: experiment::metrics::limit_hits(outs),
        torque_rate_hits: experiment::metrics::rate_hits(outs),
    }
}

fn execute(args: &DemoArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    let Some(localizer) = parse_localizer(&args.localizer) else {
        anyhow::bail!(
            "--localizer: unknown estimator {:?} ({})",
            args.localizer,
            <contactus_core::config::Localizer as contactus_core::param::Named>::NAMES.join(", ")
        );
    };
    let mut o = Options::paper(args.seed);
    o.localizer = localizer;
    o.bmode = args.bmode.model();
    o.trials = args.trials.max(1);
    if args.quick {
        o.trials = 1;
        o.roll_duration = 3.0;
        o.sweep_duration = 3.0;
    }
    if let Some(t) = args.threads {
        o.threads = t.max(1);
    }
    std::fs::create_dir_all(&args.out)?;
    let tasks = [
        (
            Task::Rolling { mode: Mode::Proposed, localize: true, static_tare: false },
            "localize + static prop".to_string(),
        ),
        (
            Task::Rolling { mode: Mode::Baseline, localize: false, static_tare: false },
            "static baseline".to_string(),
        ),
        (
            Task::Rolling { mode: Mode::Baseline, localize: false, static_tare: true },
            "baseline static tare".to_string(),
        ),
        (Task::Scan(Axis::Y), "scan y".to_string()),
        (Task::Scan(Axis::X), "scan x".to_string()),
    ];
    let outs = super::experiment::run_with_bars(&tasks, &o)?;
    // The proposed law again under our preset, the same protocols and seeds.
    let o_ours = o.with_preset(Preset::Contactus);
    let ours_tasks = [
        (
            Task::Rolling { mode: Mode::Proposed, localize: true, static_tare: false },
            "contactus: localize + static".to_string(),
        ),
        (Task::Scan(Axis::Y), "contactus: scan y".to_string()),
        (Task::Scan(Axis::X), "contactus: scan x".to_string()),
    ];
    let ours_outs = super::experiment::run_with_bars(&ours_tasks, &o_ours)?;
    let sim_wall = start.elapsed().as_secs_f64();
    let refs: Vec<&TrialOut> = outs.iter().collect();
    let proposed: Vec<&TrialOut> = refs.iter().copied().filter(|t| t.localize.is_some()).collect();
    let rolling: Vec<&TrialOut> = refs.iter().copied().filter(|t| t.statics.is_some()).collect();
    let scans: Vec<&TrialOut> = refs.iter().copied().filter(|t| t.scan.is_some()).collect();
    let sim_seconds: f64 = outs.iter().chain(&ours_outs).map(|t| t.sim_seconds).sum();
    let rtf_pool = experiment::realtime_factor(&outs);
    // Measured alone after the pool, on one thread (the pool's own figure shares the cores
    // with the other worker and whatever else runs on the machine).
    let rtf = experiment::measure_realtime(if args.quick { 5.0 } else { 14.0 }, o.bmode)?;
    let (frames_processed, frames_lost) = experiment::metrics::frames(&outs);
    let mut metrics = DemoMetrics {
        localize: LocalizeMetrics::of(&proposed, localizer),
        statics: StaticMetrics::of(&rolling),
        scan: ScanMetrics::of(&scans),
        phantom: PhantomMetrics {
            force_at_3mm_n: experiment::phantom_force_at_3mm()?,
            settled_plate_force_n: experiment::analysis::Stat::of(
                &rolling.iter().filter_map(|t| t.statics.map(|s| s.settled_force_n)).collect::<Vec<_>>(),
            )
            .mean,
        },
        realtime_factor: rtf,
        run: DemoRun {
            trials: o.trials,
            seed: o.seed,
            quick: args.quick,
            threads: o.threads,
            localizer: localizer_name(localizer),
            bmode: args.bmode.name(),
            roll_duration_s: o.roll_duration,
            sweep_duration_s: o.sweep_duration,
            sim_seconds,
            simulation_wall_seconds: sim_wall,
            realtime_factor_all_threads: sim_seconds / sim_wall.max(1e-9),
            realtime_factor_per_pool_thread: rtf_pool,
            frames_processed,
            frames_lost,
            faults: experiment::metrics::faults(&outs),
            torque_limit_hits: experiment::metrics::limit_hits(&outs),
            torque_rate_hits: experiment::metrics::rate_hits(&outs),
            wall_seconds: f64::NAN,
        },
        contactus: Some(preset_metrics(&ours_outs, &o_ours)),
    };
    experiment::write_csvs(&args.out, &outs)?;
    let ours_dir = args.out.join("contactus");
    std::fs::create_dir_all(&ours_dir)?;
    experiment::write_csvs(&ours_dir, &ours_outs)?;
    let plots = experiment::write_plots_compared(&args.out, &outs, o.preset, &ours_outs)?;
    let rows = experiment::table(&metrics);
    let wall = start.elapsed().as_secs_f64();
    metrics.run.wall_seconds = wall;
    experiment::write_json(&args.out.join("metrics.json"), &metrics)?;
    let text = experiment::table_text(&rows);
    println!("\n{text}");
    println!(
        "{:.0} s simulated in {wall:.1} s wall ({} threads, {rtf_pool:.1}x real time per pool thread); \
         one thread alone: {rtf:.1}x real time",
        sim_seconds, o.threads
    );
    let mut report = String::from("# contactus demo: the paper's experiments in the simulator\n\n");
    let _ = writeln!(
        report,
        "`contactus demo{}` — {} trial(s) per experiment, seeds {}..{}, controller estimator `{}`; \
         {:.0} s simulated in {:.1} s wall on {} thread(s); the closed loop alone on one thread \
         runs {:.1}x faster than real time.\n",
        if args.quick { " --quick" } else { "" },
        o.trials,
        o.seed,
        o.seed + o.trials as u64 - 1,
        localizer_name(localizer),
        sim_seconds,
        wall,
        o.threads,
        rtf
    );
    report.push_str(
        "Our numbers come from the simulator (contactus-sim); the paper's from a physical FR3 on \
         agar (method.md §8). Position RMSE is the controller's own error |x_p| (controlled \
         point vs desired), as the robot reports it; the lowest-point row is the geometric \
         truth the simulator knows. Scan errors are of the controller's contact point p_C; \
         `metrics.json` has the lowest-point versions under `lowest_point`. The protocols, the \
         metric definitions and why targets are missed: `docs/experiments.md` in the repository.\n\n",
    );
    report.push_str(&experiment::table_markdown(&rows));
    report.push_str("\n## Plots\n\n");
    for p in &plots {
        let _ = writeln!(report, "![{p}]({p})\n");
    }
    if !metrics.run.faults.is_empty() {
        let _ = writeln!(report, "\nFaults latched: {}\n", serde_json::to_string(&metrics.run.faults)?);
    }
    std::fs::write(args.out.join("report.md"), report)?;
    println!("wrote {}/report.md, metrics.json, CSV and {} plots", args.out.display(), plots.len());
    Ok(())
}
