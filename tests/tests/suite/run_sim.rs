//! `contactus run --robot sim`: the whole host session (probe thread, log writer, status thread,
//! the 1 kHz callback around the core's loop body, Ctrl-C) against the built-in simulator, for
//! every task, as a lab would rehearse it. Checks: exit 0, the log exports, contact is seen
//! (every task but the hold, which keeps the start pose 5 mm above the phantom), no fault, the
//! controlled contact point follows the plan within 3 mm at every logged cycle (measured:
//! at most 1.9 mm, on the scan's touch-down), torques within the FR3's bounds.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use contactus_tests::Csv;

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");
/// Largest distance between the controlled contact point `p_C` and the plan's `p_d`, m.
const PATH_BOUND: f64 = 0.003;

fn export(log: &Path, dir: &Path) -> (Csv, Csv) {
    let out = dir.join("csv");
    let o = Command::new(BIN).args(["log", "export"]).arg(log).arg("--csv").arg(&out).output().unwrap();
    assert!(o.status.success(), "log export: {}", String::from_utf8_lossy(&o.stderr));
    (Csv::read(&out.join("cycle.csv")), Csv::read(&out.join("event.csv")))
}

fn run(args: &[&str], dir: &Path) -> Output {
    Command::new(BIN).arg("run").args(args).current_dir(dir).output().expect("run contactus")
}

fn dist(c: &Csv, a: &str, b: &str) -> Vec<f64> {
    let (a, b): (Vec<_>, Vec<_>) =
        (0..3).map(|i| (c.f64s(&format!("{a}_{i}")), c.f64s(&format!("{b}_{i}")))).unzip();
    (0..c.rows.len()).map(|r| (0..3).map(|i| (a[i][r] - b[i][r]).powi(2)).sum::<f64>().sqrt()).collect()
}

fn assert_torques_within_bounds(c: &Csv) {
    let tau_max = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
    for (j, max) in tau_max.iter().enumerate() {
        for t in c.f64s(&format!("tau_{j}")) {
            assert!(t.is_finite() && t.abs() <= *max, "tau_{j} = {t}");
        }
    }
}

#[test]
fn every_task_runs_on_the_simulator_and_follows_its_plan() {
    for task in ["hold", "approach", "localize", "static", "scan"] {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("run.mcap");
        let mut args =
            vec!["--robot", "sim:2", "--task", task, "--speed", "max", "--log", log.to_str().unwrap()];
        if task == "hold" {
            args.extend(["--duration", "3"]);
        }
        let o = run(&args, dir.path());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{task}: exit {:?}\n{stderr}", o.status.code());
        let summary = String::from_utf8_lossy(&o.stdout);
        assert!(summary.contains("run: cycles"), "{task}: {summary}");
        let (cycle, event) = export(&log, dir.path());
        assert!(cycle.rows.len() > 250, "{task}: {} cycle records", cycle.rows.len());
        let contact = cycle.bools("contact").iter().filter(|c| **c).count();
        if task == "hold" {
            assert_eq!(contact, 0, "the hold keeps the start pose above the phantom");
        } else {
            assert!(
                contact > cycle.rows.len() / 3,
                "{task}: contact in {contact} of {} records",
                cycle.rows.len()
            );
        }
        if cycle.has("fault") {
            assert!(cycle.col("fault").iter().all(|f| f.is_empty()), "{task}: a fault was latched");
        }
        let worst = dist(&cycle, "o_p_c", "o_p_d").into_iter().fold(0.0, f64::max);
        assert!(worst < PATH_BOUND, "{task}: p_C strayed {:.2} mm from p_d", worst * 1e3);
        assert_torques_within_bounds(&cycle);
        assert!(event.col("message").iter().any(|m| m.starts_with("run ended")), "{task}: no end event");
    }
}

#[test]
fn ctrl_c_mid_run_ramps_the_torques_to_zero_and_leaves_an_intact_log() {
    let (cycle, _) = stop_with(&["-INT"]);
    let n = cycle.rows.len();
    assert!(n > 2000, "{n} records");
    // Every cycle was logged, in order.
    for (i, c) in cycle.f64s("cycle").iter().enumerate() {
        assert_eq!(*c as usize, i + 1, "cycle records out of order at row {i}");
    }
    // The ramp started from a pressing command, and the motion stopped well before its end.
    let before: f64 =
        (0..7).map(|j| cycle.f64s(&format!("tau_{j}"))[n.saturating_sub(200)].abs()).fold(0.0, f64::max);
    assert!(before > 0.5, "the torques before the stop were already zero ({before})");
    let elapsed = cycle.f64s("elapsed")[n - 1];
    assert!(elapsed > 2.0 && elapsed < 59.0, "stopped at {elapsed} s of robot time");
}

#[test]
fn a_simulated_run_replays_frames_instead_of_its_own_stream_when_given_a_probe() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let frames = contactus_tests::root().join("fixtures/sim-rolling/frames");
    let probe = format!("replay:{}", frames.display());
    let o = run(
        &[
            "--robot",
            "sim",
            "--probe",
            &probe,
            "--replay-hz",
            "20",
            "--duration",
            "2",
            "--log",
            log.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (cycle, _) = export(&log, dir.path());
    // The rolling fixture frames are in contact, so the contact state comes from them although
    // the simulated probe hovers above the phantom.
    assert!(cycle.bools("contact").iter().any(|c| *c), "the replayed frames did not reach the loop");
}

#[test]
fn a_rest_force_far_from_the_expected_bias_refuses_to_start_before_any_cycle() {
    // The simulator's emulated O_F_ext_hat_K carries a posture bias of a few newtons; a limit of
    // 0.1 N stands in for a wrong end-effector load in Desk.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tight.toml"), "[limits]\nrest_force_max = 0.1\n").unwrap();
    let log = dir.path().join("run.mcap");
    let o = run(
        &["--robot", "sim", "--config", "tight.toml", "--duration", "1", "--log", log.to_str().unwrap()],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("refusing to start") && stderr.contains("end-effector load"), "{stderr}");
    let (cycle, event) = export(&log, dir.path());
    assert_eq!(cycle.rows.len(), 0, "no cycle ran");
    assert!(event.col("message").iter().any(|m| m.contains("refusing to start")));
}

#[test]
fn a_health_check_on_the_simulator_passes_without_motion() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let o = run(
        &["--robot", "sim", "--check", "--duration", "1", "--speed", "max", "--log", log.to_str().unwrap()],
        dir.path(),
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("health check passed"), "{out}");
    for item in ["start checks", "robot clock", "periods", "wrench at rest"] {
        assert!(out.lines().any(|l| l.contains(item) && l.trim_start().starts_with("ok")), "{item}: {out}");
    }
    let (cycle, _) = export(&log, dir.path());
    assert_eq!(cycle.rows.len(), 0, "no motion: no cycle records");
}

/// Runs the approach at real time (every cycle logged), sends `signals` (0.1 s apart) 3.5 s in
/// (it presses into the phantom then, so the torques are far from zero), and checks: exit
/// 128 + the first signal's number, naming it,
/// no torque step above `safety.dtau_max` = 1 N m, the last command zero, the end in the log.
/// Returns the exported cycle and event records.
fn stop_with(signals: &[&str]) -> (Csv, Csv) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("every.toml"), "[telemetry]\ndecimation = 1\n").unwrap();
    let log = dir.path().join("run.mcap");
    let mut child = Command::new(BIN)
        .args(["run", "--robot", "sim", "--task", "approach", "--duration", "60", "--speed", "1"])
        .args(["--config", "every.toml", "--log", log.to_str().unwrap()])
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(3500));
    for sig in signals {
        assert!(Command::new("kill").arg(sig).arg(child.id().to_string()).status().unwrap().success());
        std::thread::sleep(Duration::from_millis(100));
    }
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(t0.elapsed() < Duration::from_secs(10), "{signals:?}: no exit");
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    // A stop by signal N exits 128 + N, naming the signal.
    let number = if signals[0] == "-TERM" { 15 } else { 2 };
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(128 + number), "{signals:?}: {stderr}");
    assert!(stderr.contains(&format!("stopped by SIG{}", &signals[0][1..])), "{signals:?}: {stderr}");
    let (cycle, event) = export(&log, dir.path());
    let n = cycle.rows.len();
    for j in 0..7 {
        let tau = cycle.f64s(&format!("tau_{j}"));
        assert_eq!(tau[n - 1], 0.0, "{signals:?}: joint {j} at the end");
        assert!(tau.windows(2).all(|w| (w[1] - w[0]).abs() <= 1.0 + 1e-9), "{signals:?}: joint {j} stepped");
    }
    assert!(event.col("message").iter().any(|m| m.starts_with("run failed: stopped by SIG")), "{signals:?}");
    (cycle, event)
}

#[test]
fn sigterm_mid_run_ramps_to_zero_like_ctrl_c() {
    let _ = stop_with(&["-TERM"]);
}

#[test]
fn ctrl_c_twice_still_ramps_to_zero_and_finishes_the_log() {
    let _ = stop_with(&["-INT", "-INT"]);
}
