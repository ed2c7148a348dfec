//! Fuzz target `config_toml`: the run configuration parser `contactus_config::parse` (what
//! `config::load` runs on a file's text) on arbitrary UTF-8.
//!
//! Checks: it never panics; an accepted configuration has core parameters that pass
//! `Params::validate()` and make a `Controller`, and keeps the documented bounds of the other
//! sections (finite mount within 0.5 m, a non-empty workspace box, 0 < max_speed <= 0.5 m/s,
//! 0 < cutoff_hz <= 1000, 1 <= max_rows <= 65536, 1 <= decimation <= 1000, at most
//! SURFACE_CAPACITY finite surface points); and parsing is deterministic.
//!
//! Hermetic: `[surface] points` is resolved against a scratch directory holding a few point
//! files, and an input whose `points` is not a plain relative name there (absolute, `..`) is
//! skipped, so that the fuzzer never reads the machine's files (`/dev/zero` would never end).
#![no_main]

use contactus_config::{SURFACE_CAPACITY, parse};
use contactus_core::Controller;
use libfuzzer_sys::fuzz_target;
use std::path::{Component, Path, PathBuf};
use std::sync::OnceLock;

fn base() -> &'static Path {
    static BASE: OnceLock<PathBuf> = OnceLock::new();
    BASE.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("contactus-fuzz-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("surface.xyz"),
            "# x y z, m\n0.4 0 0.1\n0.5 0 0.1\n0.4 0.1 0.1\n0.5 0.1 0.1\n",
        )
        .unwrap();
        std::fs::write(dir.join("bad.xyz"), "0.4 0 0.1\n0.5 nan 0.1\n").unwrap();
        std::fs::write(dir.join("empty.xyz"), "\n# nothing\n").unwrap();
        dir
    })
}

/// False when `[surface] points` could name a file outside the scratch directory.
fn hermetic(text: &str) -> bool {
    let Ok(table) = text.parse::<toml::Table>() else { return true };
    let Some(points) = table.get("surface").and_then(|s| s.get("points")).and_then(|p| p.as_str()) else {
        return true;
    };
    let path = Path::new(points);
    path.components().count() > 0 && path.components().all(|c| matches!(c, Component::Normal(_)))
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if !hermetic(text) {
        return;
    }
    let result = parse(text, base());
    assert_eq!(result, parse(text, base()), "parse is not deterministic");
    let Ok(cfg) = result else { return };

    cfg.params.validate().expect("an accepted configuration validates");
    Controller::<16>::new(&cfg.params).expect("an accepted configuration makes a controller");

    let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
    assert!(fin(&cfg.mount.translation) && fin(&cfg.mount.rpy));
    assert!(cfg.mount.translation.iter().all(|t| t.abs() <= 0.5));
    assert!(fin(&cfg.mount.f_t_ee()));
    let l = &cfg.limits;
    assert!(fin(&l.workspace_min) && fin(&l.workspace_max));
    assert!((0..3).all(|i| l.workspace_min[i] < l.workspace_max[i]));
    assert!(l.max_speed > 0.0 && l.max_speed <= 0.5);
    assert!(l.rest_force_max > 0.0 && l.rest_force_max <= 200.0);
    assert!(cfg.robot.cutoff_hz > 0.0 && cfg.robot.cutoff_hz <= 1000.0);
    assert!(cfg.stream.max_rows >= 1 && cfg.stream.max_rows <= 65_536);
    assert!(cfg.telemetry.decimation >= 1 && cfg.telemetry.decimation <= 1000);
    assert!(cfg.surface.len() <= SURFACE_CAPACITY);
    assert!(cfg.surface.iter().all(|p| fin(p)));
    if let Some(o) = &cfg.task.surface_origin {
        assert!(fin(o));
    }
});
