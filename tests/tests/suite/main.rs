//! The cross-crate and end-to-end tests, one test binary: each file of this directory is a
//! module (one binary compiles and links once; some thirty linked each the whole workspace).
//! Run one file's tests with `cargo test -p contactus-tests --test suite <module>::`, e.g.
//! `cargo test -p contactus-tests --test suite e2e_franka_sim::`.
//!
//! The tests that install a counting global allocator (`tests/tests/fan_alloc.rs`,
//! `host_callback_alloc.rs`, `fr3_loop_body.rs`) stay binaries of their own: a count of the
//! allocations of one thread must not see those of tests running beside it.
//! [`every_file_is_a_module`] fails when a file here is not declared below (it would not be
//! compiled at all).

mod bench_cli;
mod calibrate_cli;
mod config_declarations;
mod config_load;
mod e2e_franka_sim;
mod experiment_cli;
mod fan_core_table;
mod fan_geometry;
mod fan_input;
mod fault_campaign;
mod fixtures_regenerate;
mod fixtures_replay;
mod frame_cli;
mod fuzz_corpus;
mod input_records;
mod live_view;
mod log_damage;
mod log_frames;
mod log_stream;
mod log_summary;
mod log_viewers;
mod method_citations;
mod physics_frames;
mod readme;
mod replay;
mod run_cli;
mod run_sim;
mod run_stops;
mod sim_torque_arm;

/// Every `.rs` file of this directory is declared above: a file that is not would never be
/// compiled, and its tests would silently not run.
#[test]
fn every_file_is_a_module() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/suite");
    let root = std::fs::read_to_string(dir.join("main.rs")).expect("main.rs reads");
    let mut missing = Vec::new();
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).expect("the suite directory lists") {
        let path = entry.expect("a directory entry").path();
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else { continue };
        if path.extension().is_none_or(|e| e != "rs") || stem == "main" {
            continue;
        }
        seen += 1;
        if !root.lines().any(|l| l.trim() == format!("mod {stem};")) {
            missing.push(stem.to_owned());
        }
    }
    assert!(seen > 20, "only {seen} module files found in {}", dir.display());
    assert!(missing.is_empty(), "files of tests/tests/suite/ not declared in main.rs: {missing:?}");
}
