//! The signals that stop a run: each raises one flag, which the 1 kHz callback reads as its
//! stop request (the torques ramp to zero at `safety.dtau_max` per cycle, then the motion
//! finishes) and which ends every wait before the motion.
//!
//! Caught: SIGINT (Ctrl-C), SIGTERM, SIGHUP (the terminal closed), SIGQUIT (Ctrl-\),
//! SIGUSR1, SIGUSR2 and SIGXFSZ (a file-size limit reached: the write that hit it fails
//! instead, and the log writer reports it). Left to their default: SIGKILL and SIGSTOP (they
//! cannot be caught) and the signals of a program error (SIGSEGV, SIGBUS, SIGILL, SIGFPE,
//! SIGABRT). SIGPIPE stays ignored, as Rust programs start: a closed stdout or stderr is a
//! write error, which the run ignores (see `status.rs`).
//!
//! SIGHUP and SIGXFSZ stay ignored when the process was started with them ignored (`nohup`,
//! `trap '' XFSZ`: with SIGXFSZ ignored, a write past the file-size limit fails with `EFBIG`
//! and `telemetry.on_write_error` decides what the motion does); read from `/proc/self/status`
//! (`SigIgn`) on Linux, elsewhere they are caught. The others are caught whatever the process
//! inherited: a shell starts background jobs with SIGINT and SIGQUIT ignored, and a robot must
//! still stop on them.
//!
//! The flag holds the number of the last signal caught (0: none). A second signal does not
//! end the process: the ramp already running finishes.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use signal_hook::consts::{SIGHUP, SIGINT, SIGQUIT, SIGTERM, SIGUSR1, SIGUSR2, SIGXFSZ};

/// Every signal that stops a run, with its name.
pub const STOP_SIGNALS: [(i32, &str); 7] = [
    (SIGINT, "SIGINT"),
    (SIGTERM, "SIGTERM"),
    (SIGHUP, "SIGHUP"),
    (SIGQUIT, "SIGQUIT"),
    (SIGUSR1, "SIGUSR1"),
    (SIGUSR2, "SIGUSR2"),
    (SIGXFSZ, "SIGXFSZ"),
];

/// The signals left ignored when the process started with them ignored.
const KEEP_IGNORED: [i32; 2] = [SIGHUP, SIGXFSZ];

/// The stop request of a run: raised by a signal, or by hand (tests, the log writer policy).
#[derive(Debug, Clone, Default)]
pub struct Stop {
    /// The last signal number caught, 0 for none; [`Stop::BY_HAND`] for a stop without one.
    flag: Arc<AtomicUsize>,
}

impl Stop {
    /// The value of a stop raised without a signal.
    pub const BY_HAND: usize = usize::MAX;

    /// The process's stop flag, with [`STOP_SIGNALS`] routed to it and lowered: the handlers
    /// are installed once per process; each run starts from a lowered flag.
    ///
    /// # Errors
    /// A handler could not be installed (the OS refused; the message names the signal).
    pub fn from_signals() -> Result<Self, String> {
        static FLAG: OnceLock<Result<Arc<AtomicUsize>, String>> = OnceLock::new();
        let flag = FLAG.get_or_init(|| {
            let flag = Arc::new(AtomicUsize::new(0));
            let ignored = ignored_at_start();
            for (sig, name) in STOP_SIGNALS {
                let inherited_ignore = (1..=64).contains(&sig) && ignored & (1u64 << (sig - 1)) != 0;
                if inherited_ignore && KEEP_IGNORED.contains(&sig) {
                    continue;
                }
                let value = usize::try_from(sig).unwrap_or(Self::BY_HAND);
                signal_hook::flag::register_usize(sig, Arc::clone(&flag), value)
                    .map_err(|e| format!("cannot catch {name}: {e}"))?;
            }
            Ok(flag)
        });
        let flag = Arc::clone(flag.as_ref().map_err(Clone::clone)?);
        flag.store(0, Ordering::SeqCst);
        Ok(Self { flag })
    }

    /// Raises the stop without a signal.
    pub fn raise(&self) {
        self.flag.store(Self::BY_HAND, Ordering::SeqCst);
    }

    /// A stop was requested.
    #[must_use]
    pub fn is_raised(&self) -> bool {
        self.flag.load(Ordering::Relaxed) != 0
    }

    /// The signal that requested the stop, with its name (`None`: none, or raised by hand).
    #[must_use]
    pub fn signal(&self) -> Option<(i32, &'static str)> {
        let v = self.flag.load(Ordering::SeqCst);
        STOP_SIGNALS.iter().copied().find(|(sig, _)| usize::try_from(*sig).is_ok_and(|s| s == v))
    }
}

/// The signals this process started with ignored, as a mask (bit N - 1 for signal N): the
/// `SigIgn` line of `/proc/self/status`; 0 where that cannot be read.
fn ignored_at_start() -> u64 {
    contactus_images::image_io::read_bounded(std::path::Path::new("/proc/self/status"), 64 << 10)
        .ok()
        .and_then(|(bytes, _)| String::from_utf8(bytes).ok())
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("SigIgn:"))
                .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_raised_signal_is_named_and_a_new_run_starts_lowered() {
        let stop = Stop::from_signals().unwrap();
        assert!(!stop.is_raised());
        signal_hook::low_level::raise(SIGUSR2).unwrap();
        assert!(stop.is_raised());
        assert_eq!(stop.signal(), Some((SIGUSR2, "SIGUSR2")));
        let again = Stop::from_signals().unwrap();
        assert!(!again.is_raised() && !stop.is_raised(), "one process flag, lowered per run");
        again.raise();
        assert!(again.is_raised());
        assert_eq!(again.signal(), None);
    }
}
