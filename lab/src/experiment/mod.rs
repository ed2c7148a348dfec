//! The paper's three experiments (method.md §8): protocols ([`protocol`], independent of the
//! executor), the simulator runner ([`runner`]), per-trial metrics ([`analysis`]), their typed
//! summaries across trials ([`metrics`], serialised as `metrics.json`), the paper's numbers
//! ([`paper`]), outputs (CSV, JSON, PNG plots) and the comparison table ([`table`](mod@table)). Used by
//! `contactus experiment` and `contactus demo`.

pub mod analysis;
pub mod metrics;
pub mod paper;
pub mod plot;
pub mod runner;
pub mod table;

pub use metrics::{DemoMetrics, LocalizeMetrics, ScanMetrics, StaticMetrics, realtime_factor};
pub use paper::PAPER;
pub use table::{Row, table, table_markdown, table_text};

use std::io::Write as _;
use std::path::Path;

use anyhow::Context as _;
use contactus_core::config::{Localizer, Mode};
use contactus_core::plan::{self as protocol, Phase, Protocol, SWEEP_LENGTH, SWEEP_SPEED};
use contactus_core::types::Vec3;
use contactus_sim::bmode::BModeModel;
use indicatif::ProgressBar;
use serde::Serialize;

use analysis::{LOCALIZERS, LocalizeTrial, ScanTrial, StaticTrial, localizer_name};
use plot::{COLORS, Panel, Series};
use runner::{Cycle, RunConfig};
pub use runner::{Preset, World};

/// Scan direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Along S's x.
    X,
    /// Along S's y.
    Y,
}

impl Axis {
    /// `x` / `y`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
        }
    }
    /// Unit vector in S.
    #[must_use]
    pub fn unit(self) -> Vec3 {
        match self {
            Axis::X => Vec3::x(),
            Axis::Y => Vec3::y(),
        }
    }
}

/// Name of a mode.
#[must_use]
pub fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Proposed => "proposed",
        Mode::Baseline => "baseline",
    }
}

/// One kind of run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// The rolling protocol; `localize` taps the frames for the localisation analysis.
    Rolling {
        /// Law.
        mode: Mode,
        /// Analyse localisation too.
        localize: bool,
        /// Baseline variant: tare once, out of contact before the run (the offset a user
        /// would zero by hand), instead of no tare at all.
        static_tare: bool,
    },
    /// The scan along an axis (proposed law).
    Scan(Axis),
}

/// The simulator's B-mode pixel model on the command line (`--bmode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum BModeArg {
    /// Each line from its own element's coupling (the default; the demo's reference table).
    #[default]
    Simple,
    /// The physics-grade model, fast mode (a precomputed speckle texture).
    Physics,
    /// The physics-grade model, faithful mode (fresh scatterers, per-pixel PSF).
    Faithful,
}

impl BModeArg {
    /// The simulator's model.
    #[must_use]
    pub fn model(self) -> BModeModel {
        match self {
            BModeArg::Simple => BModeModel::Simple,
            BModeArg::Physics => BModeModel::Physics(contactus_sim::bmode_physics::PhysicsParams::fast()),
            BModeArg::Faithful => {
                BModeModel::Physics(contactus_sim::bmode_physics::PhysicsParams::faithful())
            }
        }
    }

    /// Name in reports.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            BModeArg::Simple => "simple",
            BModeArg::Physics => "physics",
            BModeArg::Faithful => "faithful",
        }
    }
}

/// Options shared by the experiments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Trials per task.
    pub trials: usize,
    /// Seed of the first trial (trial i uses seed + i, the same across modes and axes).
    pub seed: u64,
    /// The controller's estimator.
    pub localizer: Localizer,
    /// Duration of the rolling phase, s.
    pub roll_duration: f64,
    /// Duration of each scan sweep, s (at 2.75 mm/s).
    pub sweep_duration: f64,
    /// Worker threads.
    pub threads: usize,
    /// The simulator's B-mode pixel model.
    pub bmode: BModeModel,
    /// The proposed law's core parameter preset.
    pub preset: Preset,
    /// The proposed law's core parameters: the preset's, maybe changed (`--set`).
    pub params: contactus_core::Params,
    /// Changes to the simulated world.
    pub world: World,
}

impl Options {
    /// The paper's protocols, 5 trials.
    #[must_use]
    pub fn paper(seed: u64) -> Self {
        Options {
            trials: 5,
            seed,
            localizer: Localizer::Parabola,
            roll_duration: protocol::ROLL_DURATION,
            sweep_duration: SWEEP_LENGTH / SWEEP_SPEED,
            threads: runner::default_threads(),
            bmode: BModeModel::Simple,
            preset: Preset::Paper,
            params: Preset::Paper.params(),
            world: World::NOMINAL,
        }
    }

    /// The same with another preset; its estimator becomes the controller's.
    #[must_use]
    pub fn with_preset(mut self, preset: Preset) -> Self {
        self.preset = preset;
        self.params = preset.params();
        self.localizer = preset.params().image.localizer;
        self
    }
}

/// A task's protocol.
#[must_use]
pub fn task_protocol(task: Task, o: &Options) -> Protocol {
    match task {
        Task::Rolling { mode, .. } => Protocol::rolling(mode_name(mode), o.roll_duration),
        Task::Scan(a) => {
            Protocol::scan(if a == Axis::X { "scan-x" } else { "scan-y" }, a.unit(), o.sweep_duration)
        }
    }
}

/// One finished trial.
#[derive(Clone, Debug)]
pub struct TrialOut {
    /// Task.
    pub task: Task,
    /// Trial index.
    pub trial: usize,
    /// Seed.
    pub seed: u64,
    /// Localisation analysis.
    pub localize: Option<LocalizeTrial>,
    /// Static analysis.
    pub statics: Option<StaticTrial>,
    /// Scan analysis.
    pub scan: Option<ScanTrial>,
    /// Every 10th cycle (100 Hz), for CSV and plots.
    pub series: Vec<Cycle>,
    /// Protocol intervals of the roll transitions (start, end), s.
    pub transitions: Vec<(f64, f64)>,
    /// Simulated time, s.
    pub sim_seconds: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Frames processed, lost.
    pub frames: (u64, u64),
    /// Latched fault.
    pub fault: Option<String>,
    /// Cycles with a joint torque at `tau_max`.
    pub limit_hits: u64,
    /// Cycles with a joint torque change at `dtau_max`.
    pub rate_hits: u64,
}

fn trial(task: Task, i: usize, o: &Options, pb: Option<&ProgressBar>) -> anyhow::Result<TrialOut> {
    let seed = o.seed.wrapping_add(i as u64);
    let (mode, tap) = match task {
        Task::Rolling { mode, localize, .. } => (mode, localize),
        Task::Scan(_) => (Mode::Proposed, false),
    };
    let static_tare = matches!(task, Task::Rolling { static_tare: true, .. });
    let proto = task_protocol(task, o);
    let cfg = RunConfig {
        seed,
        mode,
        localizer: o.localizer,
        tap_frames: tap,
        static_tare,
        bmode: o.bmode,
        params: o.params,
        world: o.world,
    };
    let run = runner::run(&proto, &cfg, pb)?;
    let mut transitions = Vec::new();
    for k in 0..2 {
        let iv: Vec<_> = proto.intervals(Phase::Transition(k)).collect();
        if let (Some(a), Some(b)) = (iv.first(), iv.last()) {
            transitions.push((a.0, b.0 + b.1));
        }
    }
    Ok(TrialOut {
        task,
        trial: i,
        seed,
        localize: tap.then(|| analysis::localize(&run, &LOCALIZERS)),
        statics: matches!(task, Task::Rolling { .. }).then(|| analysis::static_roll(&run)),
        scan: match task {
            Task::Scan(a) => Some(analysis::scan(&run, &a.unit())),
            Task::Rolling { .. } => None,
        },
        series: run.cycles.iter().step_by(10).copied().collect(),
        transitions,
        sim_seconds: run.sim_seconds,
        wall_seconds: run.wall_seconds,
        frames: (run.frames_processed, run.frames_lost),
        fault: run.fault,
        limit_hits: run.limit_hits,
        rate_hits: run.rate_hits,
    })
}

/// Simulated milliseconds of one trial of a task (progress totals).
#[must_use]
pub fn task_millis(task: Task, o: &Options) -> u64 {
    (task_protocol(task, o).duration() * 1000.0).round() as u64
}

/// Runs `o.trials` trials of every task on `o.threads` threads; `bar` gives the progress bar
/// of a task. Results are grouped by task, in trial order.
///
/// # Errors
/// When a run cannot be set up.
pub fn run_tasks(
    tasks: &[Task],
    o: &Options,
    bar: &(dyn Fn(Task) -> Option<ProgressBar> + Sync),
) -> anyhow::Result<Vec<TrialOut>> {
    let mut order: Vec<(Task, usize)> =
        tasks.iter().flat_map(|&t| (0..o.trials).map(move |i| (t, i))).collect();
    // Longest first for balance; the results are put back in task/trial order below.
    order.sort_by_key(|&(t, _)| std::cmp::Reverse(task_millis(t, o)));
    let jobs: Vec<runner::Job<'_, anyhow::Result<TrialOut>>> = order
        .iter()
        .map(|&(t, i)| {
            let job: runner::Job<'_, anyhow::Result<TrialOut>> = Box::new(move || {
                let pb = bar(t);
                trial(t, i, o, pb.as_ref())
            });
            job
        })
        .collect();
    let mut outs = runner::run_parallel(jobs, o.threads)?.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    outs.sort_by_key(|t| (tasks.iter().position(|x| *x == t.task), t.trial));
    Ok(outs)
}

/// The closed loop's real-time factor on one thread, measured alone: `seconds` of the
/// rolling protocol (proposed law, the paper's estimator, the given B-mode model) per wall
/// second.
///
/// # Errors
/// When the simulator cannot be set up.
pub fn measure_realtime(seconds: f64, bmode: BModeModel) -> anyhow::Result<f64> {
    let proto = Protocol::rolling("realtime", (seconds - 4.0).max(0.0));
    let cfg = RunConfig {
        seed: 1,
        mode: Mode::Proposed,
        localizer: Localizer::Parabola,
        tap_frames: false,
        static_tare: false,
        bmode,
        params: Preset::Paper.params(),
        world: World::NOMINAL,
    };
    let run = runner::run(&proto, &cfg, None)?;
    Ok(run.sim_seconds / run.wall_seconds.max(1e-9))
}

/// The phantom's static force with the lowest arc point 3 mm deep at zero roll, N.
///
/// # Errors
/// When the simulator cannot be set up.
pub fn phantom_force_at_3mm() -> anyhow::Result<f64> {
    use contactus_sim::phantom::{CALIBRATION_DEPTH, Phantom};
    let sim = contactus_sim::sim::Sim::new(runner::sim_config(&RunConfig {
        seed: 0,
        mode: Mode::Proposed,
        localizer: Localizer::Parabola,
        tap_frames: false,
        static_tare: false,
        bmode: BModeModel::Simple,
        params: Preset::Paper.params(),
        world: World::NOMINAL,
    }))
    .map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
    let mut kin = sim.arm().kinematics();
    kin.o_p_e.z -= sim.lowest_point().z - (sim.surface_z() - CALIBRATION_DEPTH);
    Ok(Phantom::new(sim.config().phantom, sim.config().arm.mount).sample(&kin).normal_force)
}

fn task_file(t: &TrialOut) -> String {
    match t.task {
        Task::Rolling { mode, localize: true, .. } => format!("rolling_{}_trial{}", mode_name(mode), t.trial),
        Task::Rolling { static_tare: true, .. } => format!("static_baseline_static_tare_trial{}", t.trial),
        Task::Rolling { mode, .. } => format!("static_{}_trial{}", mode_name(mode), t.trial),
        Task::Scan(a) => format!("scan_{}_trial{}", a.name(), t.trial),
    }
}

/// Writes `DIR/<task>_trialN.csv` (100 Hz series) for every trial and
/// `DIR/localize_frames_trialN.csv` for the localisation trials.
///
/// # Errors
/// When a file cannot be written.
pub fn write_csvs(dir: &Path, outs: &[TrialOut]) -> anyhow::Result<()> {
    for t in outs {
        let path = dir.join(format!("{}.csv", task_file(t)));
        let comment = format!(
            "100 Hz series, seed {}; S = surface frame (origin on the surface under the start contact point, z up), mm, deg, N",
            t.seed
        );
        write_csv(&path, &comment, |w| {
            w.write_record(SERIES_HEADER)?;
            for c in &t.series {
                let mm = |v: f64| format!("{:.4}", v * 1e3);
                let deg = |v: f64| format!("{:.4}", v.to_degrees());
                w.write_record([
                    format!("{:.3}", c.t),
                    c.phase.name().to_string(),
                    mm(c.p_d.x),
                    mm(c.p_d.y),
                    mm(c.p_d.z),
                    mm(c.p_c.x),
                    mm(c.p_c.y),
                    mm(c.p_c.z),
                    mm(c.p_low.x),
                    mm(c.p_low.y),
                    mm(c.p_low.z),
                    mm(c.x_p.norm()),
                    deg(c.roll_d),
                    deg(c.roll),
                    deg(c.theta),
                    format!("{:.3}", c.plate),
                    format!("{:.3}", c.normal_force),
                    u8::from(c.image_contact).to_string(),
                ])?;
            }
            Ok(())
        })?;
        if let Some(loc) = &t.localize {
            let path = dir.join(format!("localize_frames_trial{}.csv", t.trial));
            let comment = "one row per frame acquired during the roll; Y in S, mm; empty = no estimate";
            write_csv(&path, comment, |w| {
                let mut header: Vec<String> = ["t_acq_s", "roll_deg", "lowest_y_mm"].map(String::from).into();
                for (l, _) in &loc.estimators {
                    let n = localizer_name(*l);
                    header.extend([format!("{n}_y_mm"), format!("{n}_error_mm")]);
                }
                w.write_record(&header)?;
                for r in &loc.rows {
                    let mut row = vec![
                        format!("{:.4}", r.t_acq),
                        format!("{:.4}", r.roll.to_degrees()),
                        format!("{:.4}", r.low_y * 1e3),
                    ];
                    for y in &r.est_y {
                        match y {
                            Some(y) => {
                                row.extend([format!("{:.4}", y * 1e3), format!("{:.4}", (y - r.low_y) * 1e3)])
                            }
                            None => row.extend([String::new(), String::new()]),
                        }
                    }
                    w.write_record(&row)?;
                }
                Ok(())
            })?;
        }
    }
    Ok(())
}

/// Columns of the 100 Hz series.
const SERIES_HEADER: [&str; 18] = [
    "t_s",
    "phase",
    "pd_x_mm",
    "pd_y_mm",
    "pd_z_mm",
    "pc_x_mm",
    "pc_y_mm",
    "pc_z_mm",
    "plow_x_mm",
    "plow_y_mm",
    "plow_z_mm",
    "xp_norm_mm",
    "roll_d_deg",
    "roll_deg",
    "theta_deg",
    "plate_n",
    "normal_n",
    "image_contact",
];

/// Writes a CSV file: a `# comment` line, then whatever `rows` writes (the header first).
fn write_csv(
    path: &Path,
    comment: &str,
    rows: impl FnOnce(&mut csv::Writer<std::fs::File>) -> csv::Result<()>,
) -> anyhow::Result<()> {
    let mut f = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    writeln!(f, "# {comment}").with_context(|| format!("writing {}", path.display()))?;
    let mut w = csv::Writer::from_writer(f);
    rows(&mut w)
        .and_then(|()| w.flush().map_err(csv::Error::from))
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes the plots of whatever `outs` holds; returns the file names written.
///
/// # Errors
/// When a plot cannot be written.
pub fn write_plots(dir: &Path, outs: &[TrialOut], preset: Preset) -> anyhow::Result<Vec<String>> {
    write_plots_compared(dir, outs, preset, &[])
}

/// [`write_plots`] with the proposed law under our preset (`ours`, may be empty) drawn beside
/// the paper preset's in the static-force and scan plots.
///
/// # Errors
/// When a file cannot be written.
pub fn write_plots_compared(
    dir: &Path,
    outs: &[TrialOut],
    preset: Preset,
    ours: &[TrialOut],
) -> anyhow::Result<Vec<String>> {
    let mut written = Vec::new();
    let loc: Vec<&LocalizeTrial> = outs.iter().filter_map(|t| t.localize.as_ref()).collect();
    if !loc.is_empty() {
        let series = LOCALIZERS
            .iter()
            .enumerate()
            .map(|(k, &l)| {
                let pts = (0..analysis::BINS)
                    .filter_map(|b| {
                        let (s, n) = loc.iter().fold((0.0, 0usize), |(s, n), t| {
                            let e = &t.estimators[k].1.bins[b];
                            (s + e.0, n + e.1)
                        });
                        (n > 0).then(|| (analysis::BIN_MIN_DEG + b as f64 + 0.5, s / n as f64))
                    })
                    .collect();
                let mut s = Series::line(localizer_name(l), COLORS[k], pts);
                s.markers = false;
                s
            })
            .collect();
        let comment =
            "mean contact-point Y error (estimate minus lowest arc point) per 1-deg roll bin, all trials, mm";
        write_csv(&dir.join("localize_error_by_roll.csv"), comment, |w| {
            let mut header = vec!["roll_from_deg".to_string()];
            for &l in &LOCALIZERS {
                let n = localizer_name(l);
                header.extend([format!("{n}_error_mm"), format!("{n}_frames")]);
            }
            w.write_record(&header)?;
            for b in 0..analysis::BINS {
                let mut row = vec![(analysis::BIN_MIN_DEG + b as f64).to_string()];
                for k in 0..LOCALIZERS.len() {
                    let (s, n) = loc.iter().fold((0.0, 0usize), |(s, n), t| {
                        let e = &t.estimators[k].1.bins[b];
                        (s + e.0, n + e.1)
                    });
                    row.push(if n > 0 { format!("{:.4}", s / n as f64) } else { String::new() });
                    row.push(n.to_string());
                }
                w.write_record(&row)?;
            }
            Ok(())
        })?;
        let name = "localize_error_by_roll.png";
        plot::draw(
            &dir.join(name),
            &[Panel {
                title: "Contact-point Y error vs lowest arc point, mean per 1-deg roll bin".into(),
                x_label: "roll (deg)".into(),
                y_label: "error (mm)".into(),
                series,
                shade: vec![],
                band: None,
            }],
            900,
            450,
        )?;
        written.push(name.into());
    }
    let rolling: Vec<&TrialOut> =
        outs.iter().filter(|t| t.trial == 0 && matches!(t.task, Task::Rolling { .. })).collect();
    if !rolling.is_empty() {
        // Each law's trial 0 (label, colour), then our preset's proposed law when given.
        let proposed = format!("proposed, {} preset", preset.name());
        let mut laws: Vec<(String, plotters::style::RGBColor, &TrialOut)> = Vec::new();
        for t in &rolling {
            let Task::Rolling { mode, static_tare, .. } = t.task else { continue };
            let (label, c) = match (mode, static_tare) {
                (Mode::Proposed, _) => (proposed.clone(), COLORS[2]),
                (Mode::Baseline, true) => ("baseline, tared once".into(), COLORS[3]),
                (Mode::Baseline, false) => ("baseline, untared".into(), COLORS[1]),
            };
            laws.push((label, c, t));
        }
        if let Some(t) =
            ours.iter().find(|t| t.trial == 0 && matches!(t.task, Task::Rolling { mode: Mode::Proposed, .. }))
        {
            laws.push(("proposed, contactus preset".into(), COLORS[0], t));
        }
        // The nominal first, so that the laws' lines are drawn over it.
        let end = rolling[0].series.last().map_or(1.0, |c| c.t);
        let mut force = vec![Series::line("nominal 15 N", COLORS[5], vec![(1.0, 15.0), (end, 15.0)])];
        let mut roll = Vec::new();
        for (label, c, t) in &laws {
            let pts =
                |f: fn(&Cycle) -> f64| t.series.iter().filter(|c| c.t >= 1.0).map(|c| (c.t, f(c))).collect();
            force.push(Series::line(label, *c, pts(|c| c.plate)));
            roll.push(Series::line(label, *c, pts(|c| (c.roll - c.roll_d).to_degrees())));
        }
        let name = "static_force.png";
        plot::draw(
            &dir.join(name),
            &[
                Panel {
                    title: "Static rolling: force on the plate (trial 0)".into(),
                    x_label: "t (s)".into(),
                    y_label: "force (N)".into(),
                    series: force,
                    shade: vec![],
                    band: Some((13.0, 17.0, "15 +- 2 N band".into())),
                },
                Panel {
                    title: "Roll error, measured minus desired (trial 0)".into(),
                    x_label: "t (s)".into(),
                    y_label: "roll error (deg)".into(),
                    series: roll,
                    shade: vec![],
                    band: None,
                },
            ],
            900,
            380,
        )?;
        written.push(name.into());
    }
    for axis in [Axis::Y, Axis::X] {
        let Some(t) = outs.iter().find(|t| t.trial == 0 && t.task == Task::Scan(axis)) else { continue };
        let u = axis.unit();
        let w = Vec3::z().cross(&u);
        let from = 3.5;
        let pts = |f: &dyn Fn(&Cycle) -> f64| -> Vec<(f64, f64)> {
            t.series.iter().filter(|c| c.t >= from).map(|c| (c.t, f(c))).collect()
        };
        let an = axis.name().to_uppercase();
        let on = if axis == Axis::X { "Y" } else { "X" };
        let panels = [
            Panel {
                title: format!("Scan along {an}: desired vs measured contact point (trial 0)"),
                x_label: "t (s)".into(),
                y_label: format!("{an} (mm)"),
                series: vec![
                    Series::line("desired", COLORS[5], pts(&|c| c.p_d.dot(&u) * 1e3)),
                    Series::line("controller p_C", COLORS[0], pts(&|c| c.p_c.dot(&u) * 1e3)),
                    Series::line("lowest arc point", COLORS[3], pts(&|c| c.p_low.dot(&u) * 1e3)),
                ]
                .into_iter()
                .chain(ours.iter().find(|o| o.trial == 0 && o.task == Task::Scan(axis)).map(|o| {
                    Series::line(
                        "lowest arc point, contactus preset",
                        COLORS[4],
                        o.series
                            .iter()
                            .filter(|c| c.t >= from)
                            .map(|c| (c.t, c.p_low.dot(&u) * 1e3))
                            .collect(),
                    )
                }))
                .collect(),
                shade: t.transitions.clone(),
                band: None,
            },
            Panel {
                title: format!("Orthogonal ({on}) and normal (Z) error of p_C"),
                x_label: "t (s)".into(),
                y_label: "error (mm)".into(),
                series: vec![
                    Series::line(&format!("{on} error"), COLORS[1], pts(&|c| (c.p_c - c.p_d).dot(&w) * 1e3)),
                    Series::line("Z error", COLORS[2], pts(&|c| (c.p_c - c.p_d).z * 1e3)),
                ],
                shade: t.transitions.clone(),
                band: None,
            },
            Panel {
                title: "Roll: desired, measured, and theta_C".into(),
                x_label: "t (s)".into(),
                y_label: "deg".into(),
                series: vec![
                    Series::line("desired roll", COLORS[5], pts(&|c| c.roll_d.to_degrees())),
                    Series::line("measured roll", COLORS[0], pts(&|c| c.roll.to_degrees())),
                    Series::line("theta_C", COLORS[4], pts(&|c| c.theta.to_degrees())),
                ],
                shade: t.transitions.clone(),
                band: None,
            },
        ];
        let name = format!("scan_{}.png", axis.name());
        plot::draw(&dir.join(&name), &panels, 1000, 330)?;
        written.push(name);
    }
    Ok(written)
}

/// Writes `v` as pretty JSON.
///
/// # Errors
/// When the file cannot be written.
pub fn write_json(path: &Path, v: &impl Serialize) -> anyhow::Result<()> {
    let mut f = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    serde_json::to_writer_pretty(&mut f, v)?;
    f.write_all(b"\n")?;
    Ok(())
}
