//! End-to-end: `contactus experiment localize` on one short trial, and `contactus demo --quick`,
//! write metrics.json with the documented keys and finite numbers, plus CSV and plots.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn run(args: &[&str], out: &Path) -> Value {
    let output = Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("run contactus");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let text = std::fs::read_to_string(out.join("metrics.json")).expect("metrics.json");
    serde_json::from_str(&text).expect("json")
}

fn finite(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    let n = x.as_f64().unwrap_or_else(|| panic!("{path:?} is {x}"));
    assert!(n.is_finite(), "{path:?} = {n}");
    n
}

#[test]
fn a_short_localize_run_reports_every_estimator_with_finite_errors() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let m = run(&["experiment", "localize", "--trials", "1", "--duration", "3", "--seed", "4"], tmp.path());
    let rmse = finite(&m, &["rmse_mm"]);
    finite(&m, &["mean_signed_mm"]);
    for e in ["parabola", "edges"] {
        let r = finite(&m, &["estimators", e, "rmse_mm"]);
        finite(&m, &["estimators", e, "mean_signed_mm"]);
        // Millimetre-level, not garbage: the arc is 50 mm in radius.
        assert!(r > 0.0 && r < 10.0, "{e}: {r}");
    }
    // The controller's estimator (the paper's parabola by default) is the top-level number.
    assert_eq!(m["localizer"], "parabola");
    assert_eq!(rmse.to_bits(), finite(&m, &["estimators", "parabola", "rmse_mm"]).to_bits());
    assert!(finite(&m, &["run", "realtime_factor"]) > 0.0);
    assert!(m["estimators"]["parabola"]["per_trial"][0]["frames"].as_u64().unwrap_or(0) > 10);
    assert!(tmp.path().join("localize_frames_trial0.csv").is_file());
    assert!(tmp.path().join("localize_error_by_roll.png").is_file());
}

#[test]
fn the_quick_demo_writes_the_documented_metrics_shape_and_a_report() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let m = run(&["demo", "--quick"], tmp.path());
    finite(&m, &["localize", "rmse_mm"]);
    finite(&m, &["localize", "mean_signed_mm"]);
    for e in ["parabola", "edges"] {
        finite(&m, &["localize", "estimators", e, "rmse_mm"]);
    }
    for mode in ["proposed", "baseline"] {
        for k in ["position_rmse_mm", "roll_rmse_deg", "peak_force_n"] {
            finite(&m, &["static", mode, k]);
        }
    }
    for axis in ["y", "x"] {
        for k in ["along_rmse_mm", "orth_rmse_mm", "normal_rmse_mm"] {
            finite(&m, &["scan", axis, k]);
        }
    }
    let f = finite(&m, &["phantom", "force_at_3mm_n"]);
    assert!((f - 15.0).abs() < 0.5, "phantom {f}");
    assert!(finite(&m, &["realtime_factor"]) > 0.0);
    let report = std::fs::read_to_string(tmp.path().join("report.md")).expect("report.md");
    assert!(report.contains("| metric |") && report.contains("scan_x.png"), "{report}");
    for png in ["localize_error_by_roll.png", "static_force.png", "scan_y.png", "scan_x.png"] {
        let bytes = std::fs::read(tmp.path().join(png)).expect(png);
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
}
