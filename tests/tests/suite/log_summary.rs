//! `contactus log summary` on logs of simulated runs, checked against the same numbers
//! computed here from `contactus log export`'s CSV (another reader of the same file).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use std::path::Path;
use std::process::Command;

use contactus_tests::Csv;

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

fn run(dir: &Path, extra: &[&str]) {
    std::fs::write(dir.join("every.toml"), "[telemetry]\ndecimation = 1\n").unwrap();
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:3", "--task", "approach", "--speed", "max", "--config", "every.toml"])
        .args(extra)
        .args(["--log", "run.mcap"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.code().is_some(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn summary(dir: &Path, file: &str) -> (Option<i32>, serde_json::Value, String) {
    let o = Command::new(BIN).args(["log", "summary", file, "--json"]).current_dir(dir).output().unwrap();
    let v = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (o.status.code(), v, String::from_utf8_lossy(&o.stderr).into_owned())
}

fn export(dir: &Path) -> Csv {
    let o = Command::new(BIN)
        .args(["log", "export", "run.mcap", "--csv", "csv"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success());
    Csv::read(&dir.join("csv/cycle.csv"))
}

#[test]
fn the_summary_agrees_with_the_exported_records() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path(), &[]);
    let (code, s, err) = summary(dir.path(), "run.mcap");
    assert_eq!(code, Some(0), "{err}");
    let c = export(dir.path());
    let n = c.rows.len();
    assert_eq!(s["records"].as_u64(), Some(n as u64));
    let t = c.f64s("t");
    assert!((s["duration_s"].as_f64().unwrap() - (t[n - 1] - t[0])).abs() < 1e-9);
    let contact = c.col("contact").iter().filter(|v| **v == "1").count() as f64 / n as f64;
    assert!((s["contact_share"].as_f64().unwrap() - contact).abs() < 1e-12);
    assert!(contact > 0.3, "the approach touches down ({contact})");
    let (fx, fy, fz) = (c.f64s("o_f_tared_0"), c.f64s("o_f_tared_1"), c.f64s("o_f_tared_2"));
    let mut f: Vec<f64> = (0..n).map(|i| (fx[i] * fx[i] + fy[i] * fy[i] + fz[i] * fz[i]).sqrt()).collect();
    f.sort_by(f64::total_cmp);
    assert!((s["force_max_n"].as_f64().unwrap() - f[n - 1]).abs() < 1e-9);
    assert!((s["force_median_n"].as_f64().unwrap() - f[n.div_ceil(2) - 1]).abs() < 1e-9);
    let sr = c.f64s("success_rate");
    assert_eq!(s["success_rate_min"].as_f64(), sr.iter().copied().reduce(f64::min));
    assert_eq!(s["faults"], serde_json::json!([]));
    assert!(s["outcome"].as_str().unwrap().starts_with("run ended"), "{s}");
    assert!(s["measurements"].as_u64().unwrap() > 20, "{s}");
    assert_eq!(s["losses"], serde_json::json!([]), "nothing was lost");
    // Every frame as an image, one input record per cycle (the summary line's count).
    assert_eq!(s["frames"], s["measurements"], "{s}");
    let cycles: u64 = s["outcome"]
        .as_str()
        .unwrap()
        .split("cycles ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert_eq!(s["input_records"].as_u64(), Some(cycles), "{s}");
    // The table names the same numbers.
    let o = Command::new(BIN).args(["log", "summary", "run.mcap"]).current_dir(dir.path()).output().unwrap();
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains(&format!("cycle records               {n}")), "{table}");
    assert!(table.contains("faults                      none"), "{table}");
}

#[test]
fn a_fault_is_in_the_summary_and_a_bad_or_short_log_is_named() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path(), &["--sim-fault", "wrench_spike@3:100"]);
    let (code, s, _) = summary(dir.path(), "run.mcap");
    assert_eq!(code, Some(0));
    assert_eq!(s["faults"], serde_json::json!(["RawForceLimit"]), "{s}");
    assert!(s["outcome"].as_str().unwrap().starts_with("run failed"), "{s}");
    // A run that drops measurements lists them as losses.
    let lossy = tempfile::tempdir().unwrap();
    run(lossy.path(), &["--sim-fault", "probe_duplicate@2:1"]);
    let (_, s, _) = summary(lossy.path(), "run.mcap");
    let losses = s["losses"].as_array().unwrap();
    // The duplicates are dropped by the loop; on a loaded machine a full hand-off queue may add
    // a loss of its own kind, never an unnamed one.
    let kinds = ["dropped by the loop", "its queue was full"];
    assert!(losses.iter().any(|l| l.as_str().unwrap().contains(kinds[0])), "{s}");
    assert!(losses.iter().all(|l| kinds.iter().any(|k| l.as_str().unwrap().contains(k))), "{s}");
    // Cut short: the summary covers what is readable and exits 1 with a warning.
    let bytes = std::fs::read(dir.path().join("run.mcap")).unwrap();
    std::fs::write(dir.path().join("short.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    let (code, s, err) = summary(dir.path(), "short.mcap");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("reading stopped early"), "{err}");
    assert!(s["records"].as_u64().unwrap() > 0);
    // Not an MCAP file.
    std::fs::write(dir.path().join("not.mcap"), b"hello").unwrap();
    let (code, _, err) = summary(dir.path(), "not.mcap");
    assert_eq!(code, Some(1));
    assert!(err.contains("not.mcap") && err.contains("not a readable MCAP file"), "{err}");
}
