//! `contactus bench` end to end, with small counts so the run is quick: the JSON object has
//! exactly the documented keys, and every item's numbers are positive and ordered; the same for
//! `--realtime`'s two runs of the 1 kHz loop over 0.2 s. No timing thresholds here: timing
//! belongs to the benches and the bench command, not to tests.

use std::process::{Command, Output};

use serde_json::Value;

const ITEMS: [&str; 7] = [
    "frame_u8_512x128",
    "frame_u8_512x128_onset",
    "frame_u8_512x128_cold",
    "fit",
    "law",
    "law_c1_c8",
    "step",
];
const STATS: [&str; 4] = ["median_ns", "p99_ns", "p999_ns", "max_ns"];

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
        .arg("bench")
        .args(["--frames", "200", "--steps", "2000", "--cold-mib", "4"])
        .args(args)
        .output()
        .expect("run contactus")
}

#[test]
fn json_output_has_exactly_the_documented_keys_with_ordered_positive_numbers() {
    // GIVEN small counts WHEN the bench runs with --json
    let out = bench(&["--json"]);
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    // THEN stdout is one JSON object ...
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    let obj = v.as_object().unwrap();
    // ... with the five items, in order, each with the four statistics, in order
    assert_eq!(obj.len(), ITEMS.len(), "{stdout}");
    for item in ITEMS {
        let stats =
            obj.get(item).and_then(Value::as_object).unwrap_or_else(|| panic!("missing {item}: {stdout}"));
        assert_eq!(stats.len(), STATS.len(), "{item}: {stdout}");
        let n: Vec<u64> = STATS
            .iter()
            .map(|k| stats.get(*k).and_then(Value::as_u64).unwrap_or_else(|| panic!("{item}.{k}: {stdout}")))
            .collect();
        assert!(n[0] > 0, "{item}: median is not positive: {stdout}");
        assert!(n.windows(2).all(|w| w[0] <= w[1]), "{item}: median <= p99 <= p99.9 <= max fails: {n:?}");
    }
    let text = stdout.trim();
    let positions: Vec<usize> = ITEMS.iter().map(|k| text.find(&format!("\"{k}\"")).unwrap()).collect();
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "items out of order: {text}");
}

#[test]
fn the_table_names_every_item_and_statistic() {
    let out = bench(&[]);
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    for word in ITEMS.iter().chain(["median", "p99", "p99.9", "max"].iter()) {
        assert!(stdout.contains(word), "missing {word}: {stdout}");
    }
}

#[test]
fn zero_counts_are_usage_errors() {
    for flag in ["--frames", "--steps"] {
        let out = Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
            .args(["bench", flag, "0"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag} 0");
    }
}

#[test]
fn help_says_to_build_with_release() {
    let out =
        Command::new(env!("CARGO_BIN_EXE_contactus-under-test")).args(["bench", "--help"]).output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("--release"));
}

fn realtime(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
        .args(["bench", "--realtime", "--duration", "0.2"])
        .args(args)
        .output()
        .expect("run contactus")
}

/// The four statistics of `v`, checked present and ordered.
fn ordered_stats(v: &Value, what: &str) -> Vec<u64> {
    let n: Vec<u64> = STATS
        .iter()
        .map(|k| v.get(*k).and_then(Value::as_u64).unwrap_or_else(|| panic!("{what}.{k}: {v}")))
        .collect();
    assert!(n.windows(2).all(|w| w[0] <= w[1]), "{what}: p50 <= p99 <= p99.9 <= max fails: {n:?}");
    n
}

/// A run of the periodic loop: its policy, 200 cycles, overruns among them, both statistics.
fn assert_run(run: &Value, name: &str, policy: &str) {
    assert_eq!(run["name"], name, "{run}");
    assert_eq!(run["policy"], policy, "{run}");
    assert_eq!(run["cycles"], 200, "{run}");
    assert!(run["overruns"].as_u64().is_some_and(|o| o <= 200), "{run}");
    assert!(run["memory"].is_string(), "{run}");
    ordered_stats(&run["wakeup"], &format!("{name}.wakeup"));
    let body = ordered_stats(&run["body"], &format!("{name}.body"));
    assert!(body[0] > 0, "{name}: the body took no time: {run}");
}

#[test]
fn realtime_mode_runs_briefly_and_reports_both_runs_or_why_the_fifo_run_was_skipped() {
    // GIVEN 0.2 s per run WHEN the bench runs with --realtime --json
    let out = realtime(&["--json"]);
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    // THEN stdout is one JSON object ...
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    let rt = &v["realtime"];
    // ... with the period, the duration and what the kernel says of itself ...
    assert_eq!(rt["period_ns"], 1_000_000, "{stdout}");
    assert_eq!(rt["duration_s"], 0.2, "{stdout}");
    assert!(rt["kernel"]["release"].is_string() && rt["kernel"]["cpu"].is_string(), "{stdout}");
    assert!(rt["kernel"]["preempt_rt"].is_boolean(), "{stdout}");
    // ... the default scheduler's run ...
    assert_run(&rt["default"], "default", "SCHED_OTHER");
    // ... and the SCHED_FIFO run, or, where the scheduler refuses, why
    let fifo = &rt["fifo"];
    if let Some(why) = fifo.get("skipped") {
        assert_eq!(fifo["name"], "fifo", "{stdout}");
        assert!(why.as_str().is_some_and(|w| w.contains("SCHED_FIFO 80")), "{stdout}");
    } else {
        assert_run(fifo, "fifo", "SCHED_FIFO");
        assert_eq!(fifo["priority"], 80, "{stdout}");
    }
}

#[test]
fn the_realtime_table_names_both_runs_and_the_statistics() {
    let out = realtime(&["--priority", "10"]);
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    for word in [
        "default",
        "SCHED_OTHER",
        "fifo",
        "SCHED_FIFO 10",
        "wake-up lateness (us)",
        "body (us)",
        "p50",
        "p99.9",
        "overruns",
    ] {
        assert!(stdout.contains(word), "missing {word}: {stdout}");
    }
}

#[test]
fn a_realtime_duration_out_of_range_or_without_realtime_is_a_usage_error() {
    for args in [
        &["bench", "--realtime", "--duration", "0"][..],
        &["bench", "--realtime", "--duration", "nan"],
        &["bench", "--realtime", "--priority", "0"],
        &["bench", "--duration", "1"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_contactus-under-test")).args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}
