//! `contactus fixtures` is deterministic: regenerating `fixtures/sim-rolling/` into a temporary
//! directory reproduces every committed file byte for byte (and no file more or less).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(root).expect("prefix").to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).expect("read"));
            }
        }
    }
    out
}

#[test]
fn regenerating_the_fixtures_changes_nothing() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let status = Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
        .args(["fixtures", "--out"])
        .arg(tmp.path())
        .status()
        .expect("run contactus fixtures");
    assert!(status.success());
    let committed = files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/sim-rolling"));
    let fresh = files(&tmp.path().join("sim-rolling"));
    assert_eq!(committed.keys().collect::<Vec<_>>(), fresh.keys().collect::<Vec<_>>(), "the same files");
    for (name, bytes) in &committed {
        assert!(fresh[name] == *bytes, "{name} differs from a fresh `contactus fixtures`");
    }
}
