//! Running the committed generator again reproduces the committed vectors byte for byte.
//! Needs `.venv/bin/python` with pyigtl 0.3.4 (`tools/igtl_venv.sh`); without it the test
//! prints a loud `SKIP:` line.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

mod common;

use std::collections::BTreeSet;
use std::process::Command;

#[test]
fn regenerating_the_vectors_with_pyigtl_changes_no_byte() {
    let Some(python) = common::venv_python() else {
        common::skip("regenerating_the_vectors_with_pyigtl_changes_no_byte");
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let status = Command::new(&python)
        .arg(common::workspace().join("tools").join("igtl_vectors.py"))
        .arg("--out")
        .arg(out.path())
        .status()
        .expect("run tools/igtl_vectors.py");
    assert!(status.success(), "generator failed: {status}");
    let names = |dir: &std::path::Path| -> BTreeSet<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.ends_with(".bin") || n.ends_with(".json"))
            .collect()
    };
    let generated = names(out.path());
    assert!(generated.len() >= 13, "generator wrote only {generated:?}");
    assert_eq!(generated, names(&common::fixtures()), "generated vs committed file set");
    for name in &generated {
        let fresh = std::fs::read(out.path().join(name)).unwrap();
        assert!(
            fresh == common::fixture(name),
            "{name} differs from the committed fixture; regenerate and review"
        );
    }
}
