//! Shared helpers for the integration tests: fixture paths and the pyigtl venv.
#![allow(dead_code)]

use std::path::PathBuf;

/// The workspace root (parent of `igtl/`).
pub fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `fixtures/igtl/`.
pub fn fixtures() -> PathBuf {
    workspace().join("fixtures").join("igtl")
}

/// Bytes of a committed fixture.
pub fn fixture(name: &str) -> Vec<u8> {
    let path = fixtures().join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// The sidecar `fixtures/igtl/vectors.json`.
pub fn sidecar() -> serde_json::Value {
    serde_json::from_slice(&fixture("vectors.json")).expect("vectors.json parses")
}

/// `.venv/bin/python` of the workspace, if it exists (created by `tools/igtl_venv.sh`).
pub fn venv_python() -> Option<PathBuf> {
    let p = workspace().join(".venv").join("bin").join("python");
    p.exists().then_some(p)
}

/// Prints the loud skip line used when the pyigtl venv is missing.
/// Written straight to the process's stderr, so it shows even though the harness captures
/// `println!` of passing tests. With `CONTACTUS_REQUIRE_PYIGTL=1` (set it in CI) a missing
/// venv fails the test instead.
pub fn skip(test: &str) {
    use std::io::Write;
    if std::env::var_os("CONTACTUS_REQUIRE_PYIGTL").is_some_and(|v| v == "1") {
        panic!("{test}: CONTACTUS_REQUIRE_PYIGTL=1 but .venv/bin/python is missing; run tools/igtl_venv.sh");
    }
    let line = format!(
        "SKIP: {test}: {}/.venv/bin/python not found; run tools/igtl_venv.sh (pyigtl 0.3.4)\n",
        workspace().display()
    );
    let _ = std::io::stderr().write_all(line.as_bytes());
}

/// Lowercase hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
