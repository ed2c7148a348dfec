//! The robot-side subcommands of the `contactus` binary, one module each (the lab's are in
//! `contactus_lab::cmd`). `main` only dispatches; a new subcommand adds a module here with its
//! `Args` struct and a `run(&Args) -> ExitCode`, and one variant in the binary's `Command`.
//!
//! Exit statuses shared by every subcommand: 0 success, [`EXIT_FAILURE`] when some input
//! could not be processed (the others still were), [`EXIT_USAGE`] for a usage error (clap's
//! own status for bad arguments, also used for out-of-range parameters).
//! `contactus run` stopped by signal N (after its stop ramp) exits 128 + N
//! ([`crate::Error::exit_code`]).

pub mod calibrate;
pub mod frame;
pub mod log;
pub mod replay;
pub mod run;

/// Some input failed; the rest was processed.
pub const EXIT_FAILURE: u8 = 1;
/// Usage error: bad arguments or parameters out of range (clap exits with 2 as well).
pub const EXIT_USAGE: u8 = 2;
