//! The committed seed inputs of the `frame_processor` fuzz target (`fuzz/corpus/frame_processor/`,
//! the saved crash input of the missing onset gate among them) replayed through the target's own
//! model on a normal `cargo test`: the model and the core's rule for the contact state cannot
//! part without this failing (CI also replays every target's corpus under libFuzzer,
//! `tools/fuzz_smoke.sh`).

#[path = "../../../fuzz/fuzz_targets/frame_processor_model.rs"]
mod frame_processor_model;

use std::path::{Path, PathBuf};

fn corpus(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn every_committed_frame_processor_input_keeps_the_targets_model() {
    let files = corpus("frame_processor");
    assert!(files.len() >= 3, "seeds in fuzz/corpus/frame_processor/: {files:?}");
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        let run = std::panic::catch_unwind(|| frame_processor_model::check(&bytes));
        assert!(run.is_ok(), "{}: the frame_processor model and the core disagree", f.display());
    }
}

#[test]
fn the_saved_crash_input_of_the_missing_onset_gate_passes_the_gated_model() {
    // The crash input of the missing gate: a frame without a coupled region above mu_c, which
    // the gated core keeps out of contact.
    let gate = corpus("frame_processor").into_iter().find(|f| f.to_string_lossy().contains("onset_gate"));
    let gate = gate.expect("fuzz/corpus/frame_processor/regression_onset_gate.bin");
    frame_processor_model::check(&std::fs::read(gate).unwrap());
}
