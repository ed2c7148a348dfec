//! Atomic file replacement: every configuration the host writes goes through [`replace`].
//!
//! ```text
//! DIR/.NAME.tmp-PID-N   create (same directory: same file system), write, fsync
//! rename -> DIR/NAME    atomic on POSIX: readers see the old file or the new one, never a part
//! fsync DIR             the rename itself is on the disk
//! ```
//! A failed write (a full disk, a file-size limit, an I/O error) removes the temporary file and
//! leaves the old file byte for byte as it was; only the rename publishes the new content.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Replaces `path` with `bytes` atomically (module documentation).
///
/// # Errors
/// The first I/O error, with the file it concerns; `path` is then unchanged.
pub fn replace(path: &Path, bytes: &[u8]) -> Result<(), String> {
    replace_with(path, |f| f.write_all(bytes))
}

/// [`replace`] with the content written by `write` into the temporary file (a test hands a
/// writer that fails half way).
///
/// # Errors
/// As [`replace`].
pub fn replace_with(path: &Path, write: impl FnOnce(&mut File) -> io::Result<()>) -> Result<(), String> {
    let name = path.file_name().ok_or_else(|| format!("{}: not a file name", path.display()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{}.tmp-{}-{n}", name.to_string_lossy(), std::process::id()));
    let fail = |what: &str, p: &Path, e: io::Error| format!("{what} {}: {e}", p.display());
    let mut f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| fail("cannot create", &tmp, e))?;
    // The old file's permissions carry over (a config may be kept private).
    if let Ok(meta) = std::fs::metadata(path) {
        let _ = f.set_permissions(meta.permissions());
    }
    let written = write(&mut f).and_then(|()| f.flush()).and_then(|()| f.sync_all());
    drop(f);
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail("cannot write", path, e));
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail("cannot replace", path, e));
    }
    // The rename is durable once the directory is synced.
    File::open(&dir).and_then(|d| d.sync_all()).map_err(|e| fail("cannot sync directory", &dir, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes `n` bytes, then fails as a full disk does.
    fn full_after(n: usize) -> impl FnOnce(&mut File) -> io::Result<()> {
        move |f| {
            f.write_all(&vec![b'x'; n])?;
            Err(io::Error::from(io::ErrorKind::StorageFull))
        }
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_write_that_fails_half_way_leaves_the_old_file_byte_identical_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        let old = b"# lab\n[image]\nmu_c = 2000.0\n".to_vec();
        std::fs::write(&path, &old).unwrap();
        let e = replace_with(&path, full_after(4096)).unwrap_err();
        assert!(e.contains("cannot write") && e.contains("run.toml"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), old);
        assert_eq!(listing(dir.path()), ["run.toml"], "the temporary file is removed");
    }

    #[test]
    fn a_failed_first_write_creates_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("new.toml");
        assert!(replace_with(&path, full_after(10)).is_err());
        assert!(listing(dir.path()).is_empty());
    }

    #[test]
    fn a_write_to_dev_full_is_an_error_not_a_truncated_config() {
        // /dev/full refuses every write with ENOSPC: the same call the temporary file gets.
        let Ok(mut full) = OpenOptions::new().write(true).open("/dev/full") else { return };
        let e = full.write_all(b"[image]\n").and_then(|()| full.flush()).unwrap_err();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        std::fs::write(&path, "old").unwrap();
        assert!(replace_with(&path, |_| Err(e)).is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
    }

    #[test]
    fn a_successful_replace_writes_the_new_bytes_and_keeps_the_permissions() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        std::fs::write(&path, "old").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        replace(&path, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(std::fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o600);
        assert_eq!(listing(dir.path()), ["run.toml"]);
        // a path without a file name is refused before anything is created
        assert!(replace(Path::new("/"), b"x").is_err());
    }
}
