//! contactus-tests: the workspace's cross-crate and end-to-end tests live in `tests/tests/`;
//! this library only holds what they share. The binary they run is `contactus-under-test`,
//! the `contactus` command line (`contactus::main`) under another file name.
#![forbid(unsafe_code)]

use std::path::PathBuf;

/// The repository root.
#[must_use]
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}
