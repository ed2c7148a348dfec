//! `contactus replay LOG.mcap [--config OTHER.toml]`: the command line (arguments, output,
//! exit status) of `contactus_log::replay`, which re-runs the core's loop body on a run's
//! recorded inputs.
//!
//! Without `--config` a difference from the recorded torques is a failure (exit 1) naming the
//! first divergent cycle and fields; with `--config` the core parameters are that file's (a
//! what-if on a recorded session) and the report says where and by how much the torques part
//! (`--out DIR`: the side-by-side report, its plots drawn here with the lab build's plotter).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use contactus_log::read::damage_line;
use contactus_log::replay::{ReplayContext, Sample, inputs_of, replay_stream, write_report};

use crate::config;

/// Long help of `contactus replay`.
pub const LONG_ABOUT: &str = "Re-run a recorded session through the core's loop body.\n\n\
`contactus replay run.mcap` feeds every recorded cycle (robot state, stop request, measurements) \
to the same controller and plan and checks every torque against the recorded one, bit for bit: \
it prints \"N cycles reproduced bit for bit\" (exit 0) or the first divergent cycle with the \
differing fields (exit 1). `--config other.toml` replays with that file's core parameters \
instead (a what-if on a recorded session; exit 0) and reports where the torques part and by \
how much, with `--out DIR` a report (report.md, metrics.csv, replay.png). A replay is open \
loop: the recorded robot states and measurements are fed as they were (the frame side is not \
re-run, so `[image]` changes have no effect), so a what-if shows the commands the other \
parameters would have sent on the same states, not how the robot would have moved. A log cut short, with dropped input records or ending \
before its motion did replays what it holds and says so (exit 1).";

/// Arguments of `contactus replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The MCAP log of a `contactus run`.
    file: PathBuf,
    /// Replay with this configuration's core parameters (what-if).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// With `--config`: write a side-by-side report here (report.md, metrics.csv,
    /// replay.png; the plots need the lab build).
    #[arg(long, value_name = "DIR", requires = "config")]
    out: Option<PathBuf>,
}

/// Runs `contactus replay`.
pub fn run(args: &ReplayArgs) -> ExitCode {
    let failure = ExitCode::from(super::EXIT_FAILURE);
    // Two bounded passes: the context (setup, measurements, damage), then the input records.
    let ctx = match ReplayContext::from_file(&args.file) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return failure;
        }
    };
    let damage_line = damage_line(&ctx.damage);
    let params = match &args.config {
        None => None,
        Some(path) => match config::load(Some(path)) {
            Ok(c) => Some(c.params),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(super::EXIT_USAGE);
            }
        },
    };
    let report = match inputs_of(&args.file).and_then(|inputs| replay_stream(&ctx, inputs, params, None)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {}: {e}", args.file.display());
            if let Some(d) = &damage_line {
                eprintln!("error: {}: the log is damaged: {d}", args.file.display());
            }
            return failure;
        }
    };
    let mut ok = true;
    if let (Some(out), Some(_)) = (&args.out, &args.config) {
        match write_report(&ctx, &args.file, params, out, plot) {
            Ok(lines) => {
                for l in lines {
                    println!("{l}");
                }
            }
            Err(e) => {
                eprintln!("error: report: {e}");
                ok = false;
            }
        }
    }
    if args.config.is_some() {
        match &report.first {
            None => {
                println!("what-if: {} cycles, the torques are the recorded ones bit for bit", report.cycles)
            }
            Some(d) => println!(
                "what-if: {} cycles; the torques part at cycle {} (robot time {:.4} s): {}; largest difference {:.4} N m at cycle {}",
                report.cycles,
                d.cycle,
                d.t,
                d.fields.join(", "),
                report.max_dtau.0,
                report.max_dtau.1
            ),
        }
    } else if let Some(damage) = &report.damage {
        ok = false;
        let torques = match &report.first {
            None => "every replayed command is the recorded one".to_string(),
            Some(d) => format!(
                "a command differs at cycle {} ({}), which the damage may explain: not a finding about the controller",
                d.cycle,
                d.fields.join(", ")
            ),
        };
        println!("replay: the log is damaged ({damage}); {} cycles replayed; {torques}", report.cycles);
    } else {
        match &report.first {
            None => println!(
                "replay: {} cycles reproduced bit for bit ({} measurements fed)",
                report.cycles, report.measurements
            ),
            Some(d) => {
                ok = false;
                println!(
                    "replay: diverges at cycle {} (robot time {:.4} s): {} (recorded, replayed); largest difference {:.3e} N m at cycle {}",
                    d.cycle,
                    d.t,
                    d.fields.join(", "),
                    report.max_dtau.0,
                    report.max_dtau.1
                );
            }
        }
    }
    if ctx.bad_inputs > 0 {
        eprintln!("warning: {} input records did not parse", ctx.bad_inputs);
        ok = false;
    }
    if let Some(why) = &report.stopped {
        eprintln!("warning: {why}");
        ok = false;
    }
    if let Some(e) = &damage_line {
        eprintln!(
            "warning: {}: reading stopped early or skipped a damaged part: {e} (replayed {} cycles)",
            args.file.display(),
            report.cycles
        );
        ok = false;
    }
    if ok { ExitCode::SUCCESS } else { failure }
}

#[cfg(feature = "lab")]
fn plot(recorded: &[Sample], other: &[Sample], dir: &std::path::Path) -> Result<Option<PathBuf>, String> {
    use contactus_lab::experiment::plot::{COLORS, Panel, Series, draw};
    // Every 10th cycle: 100 points per second of motion.
    let pts =
        |s: &[Sample], f: fn(&Sample) -> f64| s.iter().step_by(10).map(|x| (x.t, f(x))).collect::<Vec<_>>();
    let panel = |title: &str, y: &str, f: fn(&Sample) -> f64| Panel {
        title: title.into(),
        x_label: "time since start, s".into(),
        y_label: y.into(),
        series: vec![
            Series::line("recorded parameters", COLORS[0], pts(recorded, f)),
            Series::line("what-if", COLORS[1], pts(other, f)),
        ],
        shade: Vec::new(),
        band: None,
    };
    let panels = [
        panel("tared force |F|", "N", |s| s.force),
        panel("contact angle theta_C", "deg", |s| s.theta.to_degrees()),
        panel("contact-point error |x_p|", "mm", |s| 1e3 * s.x_p),
        panel("orientation error |x_R|", "deg", |s| s.x_r.to_degrees()),
        panel("torque command |tau|", "N m", |s| s.tau),
    ];
    let path = dir.join("replay.png");
    draw(&path, &panels, 1000, 260).map_err(|e| format!("plot: {e}"))?;
    Ok(Some(path))
}

#[cfg(not(feature = "lab"))]
fn plot(_: &[Sample], _: &[Sample], _: &std::path::Path) -> Result<Option<PathBuf>, String> {
    Ok(None)
}
