//! `contactus replay LOG.mcap [--config OTHER.toml]`: re-runs the core's loop body on a run's
//! recorded inputs.
//!
//! A log written by `contactus run` holds every cycle's input record (`/contactus/input`: the
//! robot state bit for bit, the stop request, how many measurements the loop took, the command
//! it returned), every measurement with whether it was handed to the loop, and a
//! `contactus.replay` metadata record (parameters, surface, task, start state, surface-frame
//! origin). The replay builds the same controller and plan, feeds the cycles in order (the
//! recorded measurements enter the queue at the cycles the loop took them) and compares each
//! command with the recorded one, every bit. Without `--config` a difference is a failure
//! (exit 1) naming the first divergent cycle and fields; with `--config` the core parameters
//! are that file's (a what-if on a recorded session) and the report says where and by how
//! much the torques part.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use contactus_core::controller::{Controller, MeasurementQueue, ROBOT_INPUT_LEN, RobotInput};
use contactus_core::{ArmState, Command, LoopBody, Measurement};

use crate::config::{self, SURFACE_CAPACITY};
use crate::telemetry::{LogContents, TOPIC_MEASUREMENT, read_log};

use super::run::{ReplaySetup, plan_for};

/// Long help of `contactus replay`.
pub const LONG_ABOUT: &str = "Re-run a recorded session through the core's loop body.\n\n\
`contactus replay run.mcap` feeds every recorded cycle (robot state, stop request, measurements) \
to the same controller and plan and checks every torque against the recorded one, bit for bit: \
it prints \"N cycles reproduced bit for bit\" (exit 0) or the first divergent cycle with the \
differing fields (exit 1). `--config other.toml` replays with that file's core parameters \
instead (a what-if on a recorded session; exit 0) and reports where the torques part and by \
how much; the recorded measurements are fed as they were (the frame side is not re-run, so \
`[image]` changes have no effect). A log cut short, with dropped input records or ending \
before its motion did replays what it holds and says so (exit 1).";

/// Arguments of `contactus replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The MCAP log of a `contactus run`.
    file: PathBuf,
    /// Replay with this configuration's core parameters (what-if).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

/// The first cycle whose command differs, and how.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// Cycle index.
    pub cycle: u64,
    /// Robot time of the cycle, s.
    pub t: f64,
    /// `field recorded replayed` for every differing field.
    pub fields: Vec<String>,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplayReport {
    /// Cycles replayed.
    pub cycles: usize,
    /// Measurements fed to the loop.
    pub measurements: usize,
    /// The first divergence, if any.
    pub first: Option<Divergence>,
    /// Largest torque difference over the replay, N m, and its cycle.
    pub max_dtau: (f64, u64),
    /// Why the replay stopped before the end of the records, if it did.
    pub stopped: Option<String>,
}

/// Replays `log`; `params` overrides the recorded core parameters.
///
/// # Errors
/// The log has no replay record, its setup does not parse, or the controller refuses the
/// parameters.
pub fn replay(log: &LogContents, params: Option<contactus_core::Params>) -> Result<ReplayReport, String> {
    if log.replay.is_empty() {
        return Err("the log has no `contactus.replay` record (a log of another version, or a run that never started its motion)".into());
    }
    if log.inputs.is_empty() {
        return Err("the log has no input records: nothing to replay".into());
    }
    let setup = ReplaySetup::from_metadata(&log.replay)?;
    let params = params.unwrap_or(setup.params);
    let mut ctrl = Controller::<SURFACE_CAPACITY>::new(&params).map_err(|e| format!("parameters: {e:?}"))?;
    for p in &setup.surface {
        ctrl.surface_mut().push(*p).map_err(|_| "surface: too many points".to_string())?;
    }
    let start: [f64; ROBOT_INPUT_LEN] = setup
        .start
        .as_slice()
        .try_into()
        .map_err(|_| "replay metadata: start state of the wrong length".to_string())?;
    let start = RobotInput::from_array(&start);
    let plan = plan_for(setup.task, &params, &start, setup.origin.into());
    let mut body = Box::new(LoopBody::new(ctrl, plan, setup.duration, setup.decimation));
    let empty = Vec::new();
    let queued: Vec<Measurement> = log
        .topics
        .get(TOPIC_MEASUREMENT)
        .unwrap_or(&empty)
        .iter()
        .filter(|(_, v)| v.get("queued").and_then(serde_json::Value::as_bool) == Some(true))
        .map(|(_, v)| {
            serde_json::from_value::<Measurement>(v.clone()).map_err(|e| format!("measurement: {e}"))
        })
        .collect::<Result<_, _>>()?;
    let mut q: Box<MeasurementQueue> = Box::new(heapless::spsc::Queue::new());
    let (mut tx, mut rx) = q.split();
    let mut report = ReplayReport::default();
    let mut next = queued.iter();
    for (expected_cycle, rec) in (1u64..).zip(log.inputs.iter()) {
        if rec.cycle != expected_cycle {
            report.stopped = Some(format!(
                "cycle {expected_cycle} is missing (input records dropped while recording); replay stops there"
            ));
            break;
        }
        for _ in 0..rec.drained {
            let Some(m) = next.next() else {
                report.stopped =
                    Some(format!("cycle {}: the loop took a measurement the log does not hold", rec.cycle));
                return Ok(report);
            };
            if tx.enqueue(*m).is_err() {
                report.stopped = Some(format!("cycle {}: more measurements than the queue holds", rec.cycle));
                return Ok(report);
            }
            report.measurements += 1;
        }
        let arm = ArmState { input: RobotInput::from_array(&rec.input), success_rate: rec.success_rate };
        let out = body.cycle(&arm, &mut rx, rec.stop);
        report.cycles += 1;
        let (finish, tau) = match out.command {
            Command::Finish => (true, out.tau),
            Command::Torques(t) => (false, t),
        };
        let mut fields = Vec::new();
        if finish != rec.finish {
            fields.push(format!("finish {} {}", rec.finish, finish));
        }
        for (j, (a, b)) in rec.tau.iter().zip(&tau).enumerate() {
            if a.to_bits() != b.to_bits() {
                fields.push(format!("tau_{j} {a:e} {b:e}"));
            }
            let d = (a - b).abs();
            if d > report.max_dtau.0 || (d.is_nan() && !report.max_dtau.0.is_nan()) {
                report.max_dtau = (d, rec.cycle);
            }
        }
        if !fields.is_empty() && report.first.is_none() {
            report.first = Some(Divergence { cycle: rec.cycle, t: arm.input.t, fields });
        }
    }
    // Where the records end: the motion's own end (`Finish`), a robot error (the run failed
    // without a Finish), or a log that stops early.
    let events: Vec<&str> = log
        .topics
        .get(crate::telemetry::TOPIC_EVENT)
        .map(|e| e.iter().filter_map(|(_, v)| v.get("message").and_then(serde_json::Value::as_str)).collect())
        .unwrap_or_default();
    if report.stopped.is_none() {
        if let Some(e) = events.iter().find(|m| m.contains("input records dropped")) {
            report.stopped = Some(format!("the log says: {e}"));
        } else if log.inputs.last().is_some_and(|r| !r.finish)
            && !events.iter().any(|m| m.starts_with("run failed"))
        {
            report.stopped = Some("the records end before the motion did (the log was cut short)".into());
        }
    }
    Ok(report)
}

/// Runs `contactus replay`.
pub fn run(args: &ReplayArgs) -> ExitCode {
    let failure = ExitCode::from(super::EXIT_FAILURE);
    let log = match read_log(&args.file) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return failure;
        }
    };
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
    let report = match replay(&log, params) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {}: {e}", args.file.display());
            return failure;
        }
    };
    let mut ok = true;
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
    if log.bad_inputs > 0 {
        eprintln!("warning: {} input records did not parse", log.bad_inputs);
        ok = false;
    }
    if let Some(why) = &report.stopped {
        eprintln!("warning: {why}");
        ok = false;
    }
    if let Some(e) = &log.error {
        eprintln!(
            "warning: {}: reading stopped early: {e} (replayed the {} cycles before it)",
            args.file.display(),
            report.cycles
        );
        ok = false;
    }
    if ok { ExitCode::SUCCESS } else { failure }
}
