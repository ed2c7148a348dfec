//! The replay channel is never lost on the simulator: at `--speed 10`, every cycle logged
//! (`telemetry.decimation = 1`) and frame images on, beside a CPU hog that keeps both cores
//! busy, every cycle's input record reaches the file (the simulator's callback waits for the
//! writer when the input queue is full), and the log replays bit for bit.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

#[test]
fn beside_a_cpu_hog_every_cycle_of_a_simulated_run_has_its_input_record() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("all.toml"), "[telemetry]\ndecimation = 1\n").unwrap();
    // One busy loop per core, for as long as the run lasts.
    let hog = Arc::new(AtomicBool::new(true));
    let threads: Vec<_> = (0..std::thread::available_parallelism().map_or(2, usize::from))
        .map(|_| {
            let hog = hog.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while hog.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:9", "--speed", "10", "--task", "scan", "--duration", "3"])
        .args(["--config", "all.toml", "--log", "run.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    hog.store(false, Ordering::Relaxed);
    for t in threads {
        t.join().unwrap();
    }
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{text}");
    let cycles: usize = text
        .split("cycles ")
        .nth(1)
        .and_then(|r| r.split([',', ' ']).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no cycle count in {text}"));
    let log = contactus_log::read::read_log(&dir.path().join("run.mcap")).unwrap();
    assert!(log.damage.is_empty(), "{:?}", log.damage);
    assert_eq!(log.inputs.len(), cycles, "input records == cycles");
    assert!(log.inputs.iter().zip(1u64..).all(|(r, c)| r.cycle == c), "every cycle once, in order");
    let report = contactus_log::replay::replay(&log, None).unwrap();
    assert_eq!(report.verdict(), contactus_log::replay::Verdict::Reproduced, "{:?}", report.first);
    assert_eq!(report.stopped, None);
}
