//! The `contactus` command line, built in this package so its tests can run it as a process.
//!
//! With `CONTACTUS_TEST_PEAK_MEMORY` set, it prints its peak resident memory (`VmHWM` of
//! `/proc/self/status`, kB) as `peak memory: N kB` on stderr when the command is over: how
//! `tests/tests/suite/log_stream.rs` checks that the log readers' memory does not grow with the log.
#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    let code = contactus::main();
    if std::env::var_os("CONTACTUS_TEST_PEAK_MEMORY").is_some() {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let kb = status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok());
        match kb {
            Some(kb) => eprintln!("peak memory: {kb} kB"),
            None => eprintln!("peak memory: unknown (no VmHWM in /proc/self/status)"),
        }
    }
    code
}
