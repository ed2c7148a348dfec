//! The fault campaign on the robot path: `contactus run --robot sim --task approach` with one
//! scripted robot fault 3 s into the motion (touch-down done, pressing about 15 N), every
//! cycle logged. For every case: no panic; every torque within the FR3 bounds and within
//! 1 N m of the previous cycle's; the log exports, with the reaction in its events; the exit
//! status and message say what happened. The table of cases is in docs/robot.md.

use std::path::Path;
use std::process::Command;

use contactus_tests::Csv;

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

struct Outcome {
    code: Option<i32>,
    stderr: String,
    cycle: Csv,
    events: String,
}

fn run_with(fault: &str, dir: &Path) -> Outcome {
    std::fs::write(dir.join("every.toml"), "[telemetry]\ndecimation = 1\n").unwrap();
    let log = dir.join("run.mcap");
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:5", "--task", "approach", "--speed", "max", "--config", "every.toml"])
        .args(["--sim-fault", fault, "--log"])
        .arg(&log)
        .current_dir(dir)
        .output()
        .unwrap();
    let out = dir.join("csv");
    let e = Command::new(BIN).args(["log", "export"]).arg(&log).arg("--csv").arg(&out).output().unwrap();
    assert!(e.status.success(), "{fault}: log export: {}", String::from_utf8_lossy(&e.stderr));
    let events = Csv::read(&out.join("event.csv")).col("message").join("\n");
    Outcome {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        cycle: Csv::read(&out.join("cycle.csv")),
        events,
    }
}

fn assert_torques_bounded_and_rate_limited(fault: &str, c: &Csv) {
    let tau_max = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
    for (j, max) in tau_max.iter().enumerate() {
        let tau = c.f64s(&format!("tau_{j}"));
        for (i, t) in tau.iter().enumerate() {
            assert!(t.is_finite() && t.abs() <= *max, "{fault}: row {i} tau_{j} = {t}");
        }
        for w in tau.windows(2) {
            assert!((w[1] - w[0]).abs() <= 1.0 + 1e-9, "{fault}: joint {j} step {} -> {}", w[0], w[1]);
        }
    }
}

/// The robot ends the motion: exit 1, the FCI's name in the message and in the log.
#[test]
fn robot_side_errors_end_the_run_with_their_names_and_an_intact_log() {
    for (fault, name) in [
        ("reflex@3", "cartesian_reflex"),
        ("communication_violation@3", "communication_constraints_violation"),
        ("network_timeout@3", "robot communication"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let o = run_with(fault, dir.path());
        assert_eq!(o.code, Some(1), "{fault}: {}", o.stderr);
        assert!(o.stderr.contains(name), "{fault}: {}", o.stderr);
        assert!(o.events.contains("run failed") && o.events.contains(name), "{fault}: {}", o.events);
        assert!(o.cycle.rows.len() >= 2900, "{fault}: {} records before the fault", o.cycle.rows.len());
        assert_torques_bounded_and_rate_limited(fault, &o.cycle);
    }
}

/// The core latches a fault and ramps to zero: exit 1 naming the fault, the last command zero.
#[test]
fn bad_states_and_wrenches_latch_a_core_fault_and_ramp_to_zero() {
    for (fault, name) in [
        ("jacobian_zero@3", "DegenerateJacobian"),
        ("jacobian_nan@3", "NonFiniteInput"),
        ("wrench_spike@3:100", "RawForceLimit"),
        ("bias_drift@3:20", "ForceLimit"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let o = run_with(fault, dir.path());
        assert_eq!(o.code, Some(1), "{fault}: {}", o.stderr);
        assert!(o.stderr.contains(&format!("core safety fault {name}")), "{fault}: {}", o.stderr);
        assert!(o.events.contains(name), "{fault}: {}", o.events);
        let n = o.cycle.rows.len();
        for j in 0..7 {
            assert_eq!(o.cycle.f64s(&format!("tau_{j}"))[n - 1], 0.0, "{fault}: joint {j} at the end");
        }
        let faults = o.cycle.col("fault");
        assert!(faults.iter().any(|f| !f.is_empty()), "{fault}: the fault is in the cycle records");
        assert_torques_bounded_and_rate_limited(fault, &o.cycle);
    }
}

/// A robot clock that jumps or stalls: the loop uses the nominal period, the motion goes on.
#[test]
fn a_robot_clock_that_jumps_or_stalls_is_ridden_out_without_a_torque_step() {
    for fault in ["clock_jump@3:0.5", "clock_stall@3:0.2"] {
        let dir = tempfile::tempdir().unwrap();
        let o = run_with(fault, dir.path());
        assert_eq!(o.code, Some(0), "{fault}: {}", o.stderr);
        assert!(o.events.contains("run ended"), "{fault}: {}", o.events);
        // (the export has no fault column when no record carries one)
        assert!(
            !o.cycle.has("fault") || o.cycle.col("fault").iter().all(|f| f.is_empty()),
            "{fault}: no fault"
        );
        assert_torques_bounded_and_rate_limited(fault, &o.cycle);
    }
}

#[test]
fn a_scripted_fault_needs_the_simulator_and_a_known_kind() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .args(["run", "--robot", "127.0.0.1", "--probe", "igtl://127.0.0.1", "--sim-fault", "reflex@1"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--sim-fault needs --robot sim"));
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim", "--sim-fault", "meteor@1"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("unknown fault `meteor`"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A lossy network (the success rate falls to 0.5): the run goes on (the FCI, not the host,
/// stops a robot that loses 20 commands in a row), and the log warns with the cause.
#[test]
fn a_low_command_success_rate_is_warned_about_in_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let o = run_with("success_rate@2:0.5", dir.path());
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(o.events.contains("command success rate fell to 0.50"), "{}", o.events);
    let sr = o.cycle.f64s("success_rate");
    assert!(sr.contains(&0.5) && sr.first() == Some(&1.0), "the log records the success rate");
    assert_torques_bounded_and_rate_limited("success_rate@2:0.5", &o.cycle);
}
