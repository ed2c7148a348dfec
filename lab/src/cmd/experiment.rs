//! `contactus experiment localize|static|scan`: one of the paper's experiments closed loop in
//! the simulator; writes `DIR/metrics.json`, CSV time series and PNG plots.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, ValueEnum};
use contactus_core::config::Mode;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::experiment::analysis::{localizer_name, parse_localizer};
use crate::experiment::metrics::{ExperimentMetrics, ExperimentRun};
use crate::experiment::{self, Axis, LocalizeMetrics, Options, ScanMetrics, StaticMetrics, Task, TrialOut};

/// Long help of `contactus experiment`.
pub const LONG_ABOUT: &str = "One of the paper's experiments, closed loop in the simulator \
(contactus-sim: FR3 dynamics, agar phantom, FR3-like wrench sensing, force plate, B-mode stream).\n\n\
localize: fixed desired point 3 mm deep, roll 15 deg sin(2 pi t / 10 s); image-derived contact Y \
vs the lowest arc point, every estimator side by side, per 1-deg roll bin.\n\
static:   the same rolling, proposed and/or baseline law: position and roll RMSE, peak plate force.\n\
scan:     contact at -15 deg, 50 mm sweep at 2.75 mm/s, roll to 0, sweep, roll to +15, sweep; \
along X and Y.\n\n\
Writes DIR/metrics.json, DIR/*.csv (100 Hz series, per-frame localisation) and DIR/*.png.";

/// Which experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Which {
    /// Contact-point localisation while rolling.
    Localize,
    /// Static rolling, proposed vs baseline.
    Static,
    /// Scanning at -15/0/+15 deg roll.
    Scan,
}

/// `--mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Contact-aware law.
    Proposed,
    /// Fixed tip point, no adaptive tare.
    Baseline,
    /// Both (static).
    Both,
}

/// `--axis`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AxisArg {
    /// Sweep along X.
    X,
    /// Sweep along Y.
    Y,
    /// Both.
    Both,
}

/// `contactus experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// The experiment.
    #[arg(value_enum)]
    pub which: Which,
    /// Trials (seeds seed, seed+1, ...).
    #[arg(long, default_value_t = 5)]
    pub trials: usize,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (created if missing).
    #[arg(long, default_value = "contactus-experiment")]
    pub out: PathBuf,
    /// Law: localize and scan default to proposed, static to both.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// The controller's contact-centre estimator: parabola (the paper's), edges, onset or
    /// lowest; default: the preset's.
    #[arg(long)]
    pub localizer: Option<String>,
    /// The proposed law's core parameter preset (the baseline always runs the paper's).
    #[arg(long, value_enum, default_value = "paper")]
    pub preset: crate::experiment::Preset,
    /// Changes a core parameter of the proposed law, `KEY=VALUE` with the configuration's dotted
    /// key and the configuration's values (`law.integral_rate=0`,
    /// `law.friction_coulomb=[0,0,0,0,0,0,0]`, `image.localizer=lowest`); repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The simulated world: factor on the phantom's stiffness.
    #[arg(long, default_value_t = 1.0)]
    pub phantom_stiffness: f64,
    /// The simulated world: factor on the arm's joint friction.
    #[arg(long, default_value_t = 1.0)]
    pub friction: f64,
    /// The simulated world: frame latency, ms: `LO,HI` (uniform) or one value.
    #[arg(long, value_name = "MS[,MS]")]
    pub latency_ms: Option<String>,
    /// The simulated world: probability that a frame is lost (default 0.03).
    #[arg(long)]
    pub frame_loss: Option<f64>,
    /// The simulator's B-mode frames: simple (each line from its own element's coupling),
    /// physics (apertures, beam spread, PSF speckle, TGC, log compression; fast mode) or
    /// faithful (the physics model with fresh scatterers and per-pixel PSF every frame).
    #[arg(long, value_enum, default_value = "simple")]
    pub bmode: crate::experiment::BModeArg,
    /// Duration of the main phase, s: the roll (localize, static; default 20) or each sweep
    /// (scan; default 50 mm / 2.75 mm/s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Scan direction(s).
    #[arg(long, value_enum, default_value = "both")]
    pub axis: AxisArg,
    /// Worker threads (default: up to 2).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Progress bars, one per task, of `millis` simulated milliseconds each trial.
pub fn bars(tasks: &[(Task, String)], o: &Options) -> (MultiProgress, Vec<(Task, ProgressBar)>) {
    let multi = MultiProgress::new();
    let style =
        ProgressStyle::with_template("{prefix:>22} [{bar:32}] {percent:>3}% sim {pos}/{len} ms, {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
    let out = tasks
        .iter()
        .map(|(t, label)| {
            let pb = multi.add(ProgressBar::new(experiment::task_millis(*t, o) * o.trials as u64));
            pb.set_style(style.clone());
            pb.set_prefix(label.clone());
            (*t, pb)
        })
        .collect();
    (multi, out)
}

/// Runs tasks with progress bars.
///
/// # Errors
/// When a run cannot be set up.
pub fn run_with_bars(tasks: &[(Task, String)], o: &Options) -> anyhow::Result<Vec<TrialOut>> {
    let (_multi, pbs) = bars(tasks, o);
    let list: Vec<Task> = tasks.iter().map(|t| t.0).collect();
    let lookup = |t: Task| pbs.iter().find(|p| p.0 == t).map(|p| p.1.clone());
    let outs = experiment::run_tasks(&list, o, &lookup)?;
    for (_, pb) in &pbs {
        pb.finish();
    }
    Ok(outs)
}

/// Runs `contactus experiment`.
pub fn run(args: &ExperimentArgs) -> ExitCode {
    match execute(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(super::EXIT_FAILURE)
        }
    }
}

fn execute(args: &ExperimentArgs) -> anyhow::Result<()> {
    if args.trials == 0 {
        anyhow::bail!("--trials must be at least 1");
    }
    let mut o = Options::paper(args.seed).with_preset(args.preset);
    for kv in &args.set {
        o.params = set_param(&o.params, kv)?;
    }
    // --localizer, else the (maybe changed) preset's.
    o.localizer = match &args.localizer {
        Some(name) => parse_localizer(name).ok_or_else(|| {
            anyhow::anyhow!("--localizer: unknown estimator {name:?} (parabola, edges, onset, lowest)")
        })?,
        None => o.params.image.localizer,
    };
    let localizer = o.localizer;
    o.world = world(args)?;
    o.trials = args.trials;
    o.bmode = args.bmode.model();
    if let Some(t) = args.threads {
        o.threads = t.max(1);
    }
    if let Some(d) = args.duration {
        anyhow::ensure!(d.is_finite() && d > 0.0, "--duration must be positive");
        match args.which {
            Which::Scan => o.sweep_duration = d,
            _ => o.roll_duration = d,
        }
    }
    let modes = |default: ModeArg| match args.mode.unwrap_or(default) {
        ModeArg::Proposed => vec![Mode::Proposed],
        ModeArg::Baseline => vec![Mode::Baseline],
        ModeArg::Both => vec![Mode::Proposed, Mode::Baseline],
    };
    let tasks: Vec<(Task, String)> = match args.which {
        Which::Localize => modes(ModeArg::Proposed)
            .into_iter()
            .map(|m| {
                (
                    Task::Rolling { mode: m, localize: true, static_tare: false },
                    format!("localize {}", experiment::mode_name(m)),
                )
            })
            .collect(),
        Which::Static => {
            let mut t: Vec<(Task, String)> = modes(ModeArg::Both)
                .into_iter()
                .map(|m| {
                    let task = Task::Rolling { mode: m, localize: false, static_tare: false };
                    (task, format!("static {}", experiment::mode_name(m)))
                })
                .collect();
            if t.iter().any(|x| matches!(x.0, Task::Rolling { mode: Mode::Baseline, .. })) {
                t.push((
                    Task::Rolling { mode: Mode::Baseline, localize: false, static_tare: true },
                    "static baseline, static tare".into(),
                ));
            }
            t
        }
        Which::Scan => {
            let axes = match args.axis {
                AxisArg::X => vec![Axis::X],
                AxisArg::Y => vec![Axis::Y],
                AxisArg::Both => vec![Axis::Y, Axis::X],
            };
            axes.into_iter().map(|a| (Task::Scan(a), format!("scan {}", a.name()))).collect()
        }
    };
    std::fs::create_dir_all(&args.out)?;
    let start = Instant::now();
    let outs = run_with_bars(&tasks, &o)?;
    let wall = start.elapsed().as_secs_f64();
    let refs: Vec<&TrialOut> = outs.iter().collect();
    let (frames_processed, frames_lost) = experiment::metrics::frames(&outs);
    let run = ExperimentRun {
        experiment: match args.which {
            Which::Localize => "localize",
            Which::Static => "static",
            Which::Scan => "scan",
        },
        trials: o.trials,
        seed: o.seed,
        localizer: localizer_name(localizer),
        bmode: args.bmode.name(),
        roll_duration_s: o.roll_duration,
        sweep_duration_s: o.sweep_duration,
        realtime_factor: experiment::realtime_factor(&outs),
        wall_seconds: wall,
        frames_processed,
        frames_lost,
        faults: experiment::metrics::faults(&outs),
        torque_limit_hits: experiment::metrics::limit_hits(&outs),
        torque_rate_hits: experiment::metrics::rate_hits(&outs),
    };
    let path = args.out.join("metrics.json");
    let metrics = match args.which {
        Which::Localize => {
            let m = ExperimentMetrics { metrics: LocalizeMetrics::of(&refs, localizer), run };
            experiment::write_json(&path, &m)?;
            serde_json::to_value(&m)?
        }
        Which::Static => {
            let m = ExperimentMetrics { metrics: StaticMetrics::of(&refs), run };
            experiment::write_json(&path, &m)?;
            serde_json::to_value(&m)?
        }
        Which::Scan => {
            let m = ExperimentMetrics { metrics: ScanMetrics::of(&refs), run };
            experiment::write_json(&path, &m)?;
            serde_json::to_value(&m)?
        }
    };
    experiment::write_csvs(&args.out, &outs)?;
    let plots = experiment::write_plots(&args.out, &outs, o.preset)?;
    println!("{}", serde_json::to_string_pretty(&strip(&metrics))?);
    println!(
        "wrote {}/metrics.json, CSV series and {} plot(s) in {wall:.1} s",
        args.out.display(),
        plots.len()
    );
    Ok(())
}

/// `params` with `KEY=VALUE` applied: a dotted key of the configuration
/// (`contactus_core::config::PARAMS`) and a JSON value of its kind (an enum's name may be
/// given bare, in any case: `image.localizer=lowest`).
///
/// # Errors
/// An unknown key, a value of the wrong kind or length, outside its bounds, or breaking a
/// relation `Params::validate` checks.
pub fn set_param(params: &contactus_core::Params, kv: &str) -> anyhow::Result<contactus_core::Params> {
    use contactus_core::param::{Kind, MAX_ELEMENTS, Value};
    use serde_json::Value as Json;
    let Some((key, value)) = kv.split_once('=') else { anyhow::bail!("--set {kv:?}: expected KEY=VALUE") };
    let key = key.trim();
    let spec = contactus_core::config::PARAMS.iter().find(|p| p.name == key).ok_or_else(|| {
        anyhow::anyhow!("--set {kv:?}: no parameter {key:?} (see `contactus run --print-config`)")
    })?;
    let value = value.trim();
    let given = serde_json::from_str(value).unwrap_or_else(|_| Json::String(value.to_owned()));
    let mut buf = [0.0; MAX_ELEMENTS];
    let wrong = || anyhow::anyhow!("--set {kv:?}: {key} takes {:?}", spec.kind);
    let v = match (spec.kind, &given) {
        (Kind::Number | Kind::NumberOrVector(_), Json::Number(n)) => {
            Value::Number(n.as_f64().ok_or_else(wrong)?)
        }
        (Kind::Integer, Json::Number(n)) => Value::Integer(n.as_u64().ok_or_else(wrong)?),
        (Kind::Bool, Json::Bool(b)) => Value::Bool(*b),
        (Kind::Enum(names), Json::String(s)) => Value::Enum(
            names
                .iter()
                .position(|n| n.eq_ignore_ascii_case(s))
                .ok_or_else(|| anyhow::anyhow!("--set {kv:?}: {key} is one of {}", names.join(", ")))?,
        ),
        (Kind::Vector(n) | Kind::NumberOrVector(n), Json::Array(a)) if a.len() == n => {
            for (slot, x) in buf.iter_mut().zip(a) {
                *slot = x.as_f64().ok_or_else(wrong)?;
            }
            Value::Vector(buf.get(..n).unwrap_or(&[]))
        }
        _ => return Err(wrong()),
    };
    spec.check(v).map_err(|e| anyhow::anyhow!("--set {kv:?}: {key}: {}", spec.explain(e)))?;
    let mut p = *params;
    (spec.set)(&mut p, v);
    p.validate().map_err(|e| anyhow::anyhow!("--set {kv:?}: {e}"))?;
    Ok(p)
}

/// The simulated world from the arguments.
fn world(args: &ExperimentArgs) -> anyhow::Result<crate::experiment::World> {
    let mut w = crate::experiment::World::NOMINAL;
    anyhow::ensure!(
        args.phantom_stiffness.is_finite() && args.phantom_stiffness > 0.0,
        "--phantom-stiffness must be a positive factor"
    );
    anyhow::ensure!(args.friction.is_finite() && args.friction >= 0.0, "--friction must be a factor >= 0");
    w.phantom_stiffness = args.phantom_stiffness;
    w.friction = args.friction;
    if let Some(s) = &args.latency_ms {
        let v: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| anyhow::anyhow!("--latency-ms {s:?}: {e}"))?;
        let (lo, hi) = match v.as_slice() {
            [a] => (*a, *a),
            [a, b] => (*a, *b),
            _ => anyhow::bail!("--latency-ms {s:?}: one value or LO,HI"),
        };
        anyhow::ensure!(
            lo.is_finite() && lo >= 0.0 && hi >= lo && hi < 10_000.0,
            "--latency-ms {s:?}: need 0 <= LO <= HI"
        );
        w.latency = Some((lo * 1e-3, hi * 1e-3));
    }
    if let Some(l) = args.frame_loss {
        anyhow::ensure!((0.0..1.0).contains(&l), "--frame-loss must be in [0, 1)");
        w.loss = Some(l);
    }
    Ok(w)
}

/// The metrics without the long per-trial and per-bin lists (for the terminal).
#[must_use]
pub fn strip(v: &serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => serde_json::Value::Object(
            m.iter()
                .filter(|(k, _)| *k != "per_trial" && *k != "bins")
                .map(|(k, v)| (k.clone(), strip(v)))
                .collect(),
        ),
        other => other.clone(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics
    use super::set_param;
    use contactus_core::Params;
    use contactus_core::config::Localizer;

    #[test]
    fn set_takes_an_enum_in_either_spelling_and_names_a_bad_one() {
        let p = Params::paper();
        for v in ["lowest", "Lowest", "LOWEST", "\"lowest\""] {
            let q = set_param(&p, &format!("image.localizer={v}")).unwrap();
            assert_eq!(q.image.localizer, Localizer::Lowest, "{v}");
        }
        let e = set_param(&p, "image.localizer=lowst").unwrap_err().to_string();
        assert!(e.contains("image.localizer") && e.contains("lowest"), "{e}");
        let e = set_param(&p, "safety.tau_max=[87, 87, 87, 87, 87, 12, 12]").unwrap_err().to_string();
        assert!(
            e.contains("safety.tau_max") && e.contains("element 5 of 7 is 87, allowed 0 ..= 12 N m"),
            "{e}"
        );
        // Numbers and booleans are untouched by the enum rule.
        let q = set_param(&p, "estimator.roll_compensation=true").unwrap();
        assert!(q.estimator.roll_compensation);
        assert!(set_param(&p, "estimator.roll_compensation=yes").is_err());
    }
}
