//! The lab's subcommands of the `contactus` binary, one module each, with its `Args` struct
//! and a `run(&Args) -> ExitCode`. Exit statuses as the binary's: 0 success, [`EXIT_FAILURE`]
//! when something failed, [`EXIT_USAGE`] for a usage error.

pub mod bench;
pub mod demo;
pub mod experiment;
pub mod fixtures;
pub mod realtime;

/// Something failed.
pub const EXIT_FAILURE: u8 = 1;
/// Usage error: bad arguments or parameters out of range (clap exits with 2 as well).
pub const EXIT_USAGE: u8 = 2;
