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
    // Our preset's column: the proposed law again, with its own estimator.
    assert_eq!(m["contactus"]["preset"], "contactus");
    assert_eq!(m["contactus"]["localizer"], "lowest");
    for k in ["position_rmse_mm", "lowest_point_rmse_mm", "plate_rmse_n", "plate_min_n", "plate_max_n"] {
        finite(&m, &["contactus", "static", "proposed", k]);
    }
    finite(&m, &["contactus", "scan", "y", "lowest_point", "along_rmse_mm"]);
    let f = finite(&m, &["phantom", "force_at_3mm_n"]);
    assert!((f - 15.0).abs() < 0.5, "phantom {f}");
    assert!(finite(&m, &["realtime_factor"]) > 0.0);
    let report = std::fs::read_to_string(tmp.path().join("report.md")).expect("report.md");
    assert!(report.contains("| metric |") && report.contains("scan_x.png"), "{report}");
    assert!(report.contains("contactus preset"), "{report}");
    for png in ["localize_error_by_roll.png", "static_force.png", "scan_y.png", "scan_x.png"] {
        let bytes = std::fs::read(tmp.path().join(png)).expect(png);
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
}

fn static_run(extra: &[&str], out: &Path) -> Value {
    let mut args =
        vec!["experiment", "static", "--mode", "proposed", "--trials", "1", "--duration", "6", "--seed", "3"];
    args.extend_from_slice(extra);
    run(&args, out)
}

#[test]
fn presets_and_set_change_the_proposed_law_and_bad_values_are_refused() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let paper = static_run(&[], &tmp.path().join("paper"));
    let ours = static_run(&["--preset", "contactus"], &tmp.path().join("ours"));
    // The force term holds the plate nearer 15 N than the position target alone.
    let rp = finite(&paper, &["proposed", "plate_rmse_n"]);
    let ro = finite(&ours, &["proposed", "plate_rmse_n"]);
    assert!(ro < 0.5 * rp, "plate RMSE about 15 N: contactus {ro} vs paper {rp}");
    assert_eq!(ours["run"]["localizer"], "lowest");
    // `--set` turning every option of our preset off gives the paper preset's numbers back,
    // bit for bit (the options are off, not approximately off).
    let off = static_run(
        &[
            "--preset",
            "contactus",
            "--set",
            "law.friction_coulomb=[0,0,0,0,0,0,0]",
            "--set",
            "law.force_target=0",
            "--set",
            "estimator.roll_compensation=false",
            "--localizer",
            "parabola",
        ],
        &tmp.path().join("off"),
    );
    for k in ["position_rmse_mm", "peak_force_n", "plate_rmse_n"] {
        assert_eq!(
            finite(&off, &["proposed", k]).to_bits(),
            finite(&paper, &["proposed", k]).to_bits(),
            "{k}"
        );
    }
    // The world flags reach the simulator: a phantom twice as stiff settles near 30 N.
    let stiff = static_run(&["--phantom-stiffness", "2"], &tmp.path().join("stiff"));
    assert!(finite(&stiff, &["proposed", "settled_force_n"]) > 25.0);
    for bad in [
        vec!["--set", "law.no_such_key=1"],
        vec!["--set", "law.force_target=-5"],
        vec!["--phantom-stiffness", "0"],
        vec!["--latency-ms", "80,40"],
        vec!["--frame-loss", "1.5"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
            .args(["experiment", "static", "--trials", "1", "--duration", "1"])
            .args(&bad)
            .arg("--out")
            .arg(tmp.path().join("bad"))
            .output()
            .expect("run contactus");
        assert!(!out.status.success(), "{bad:?} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("error:") && !err.contains("panicked"), "{bad:?}: {err}");
    }
}
