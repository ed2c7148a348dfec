//! `contactus`: the command line of the contact-aware ultrasound controller.
//!
//! `host` owns the world (files, sockets, threads, clocks); the method itself lives in
//! `contactus-core`. Two stacks the command line drives are crates of their own: the flight
//! recorder and everything that reads its logs in `contactus-log` ([`contactus_log`]), frame
//! files, fan images, PLUS configurations and the offline frame analysis in
//! `contactus-images` ([`contactus_images`]), and the run configuration (its TOML file: loaded,
//! validated, printed back) in `contactus-config`, re-exported here as [`config`]; the lab side (experiments, demo, report, plots,
//! fixtures, bench) is `contactus-lab`, behind the `lab` feature.
//!
//! Subcommands live in [`cmd`], one module each: the arguments, the long help, the output and
//! the exit status; the work is the library's.
//!
//! | subcommand | command line | the work |
//! | --- | --- | --- |
//! | `frame` | `host/src/cmd/frame.rs` | `images/src/frame.rs` ([`contactus_images::frame`]) |
//! | `calibrate` | `host/src/cmd/calibrate.rs` | `images/src/calibrate.rs` ([`contactus_images::calibrate`]) |
//! | `run` | `host/src/cmd/run.rs` | `host/src/session/` ([`session`]) |
//! | `log export`, `log summary` | `host/src/cmd/log.rs` | `log/src/export.rs`, `log/src/summary.rs` |
//! | `replay` | `host/src/cmd/replay.rs` | `log/src/replay.rs` ([`contactus_log::replay`]) |
//! | `bench`, `experiment`, `demo`, `fixtures` | `lab/src/cmd/` | `lab/src/` |
//!
//! `contactus run`'s threads, one file each:
//!
//! | thread | file |
//! | --- | --- |
//! | session (the caller's) | `host/src/session/mod.rs` |
//! | torque loop (1 kHz, on the session thread) | `host/src/session/callback.rs` |
//! | probe | `host/src/session/probe.rs` (+ `session/fan_stage.rs`) |
//! | status | `host/src/session/status.rs` |
//! | log writer | `log/src/thread.rs` ([`contactus_log::thread`]; the file it writes: `log/src/writer.rs`) |
//!
//! The run path's error is [`Error`]; the run configuration is loaded by [`config`] and
//! written atomically by [`atomic_file`]. The binary is [`main`].
#![forbid(unsafe_code)]

pub mod atomic_file;
pub mod cmd;
pub mod error;
pub mod session;

pub use contactus_config as config;
pub use error::Error;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Contact-aware impedance control for robot-assisted ultrasound.
#[derive(Debug, Parser)]
#[command(name = "contactus", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Contact state, column-profile peak and contact angle of B-mode frame files.
    #[command(long_about = cmd::frame::LONG_ABOUT)]
    Frame(cmd::frame::FrameArgs),
    /// Contact thresholds mu_c / mu_leave from frames in air and in contact, into the config.
    #[command(long_about = cmd::calibrate::LONG_ABOUT)]
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Run the controller on a Franka Research 3 (or franka-sim, or the built-in simulator).
    #[command(long_about = cmd::run::LONG_ABOUT)]
    Run(cmd::run::RunArgs),
    /// Run logs (MCAP): export to CSV, summary.
    #[command(long_about = cmd::log::LONG_ABOUT)]
    Log(cmd::log::LogArgs),
    /// Re-run a recorded session through the core and check every torque bit for bit.
    #[command(long_about = cmd::replay::LONG_ABOUT)]
    Replay(cmd::replay::ReplayArgs),
    /// Worst-case timing of frame processing, fit, law and step (build with --release).
    #[cfg(feature = "lab")]
    #[command(long_about = contactus_lab::cmd::bench::LONG_ABOUT)]
    Bench(contactus_lab::cmd::bench::BenchArgs),
    /// One of the paper's experiments (localize, static, scan) closed loop in the simulator.
    #[cfg(feature = "lab")]
    #[command(long_about = contactus_lab::cmd::experiment::LONG_ABOUT)]
    Experiment(contactus_lab::cmd::experiment::ExperimentArgs),
    /// All three experiments in the simulator, the table beside the paper's, report and plots.
    #[cfg(feature = "lab")]
    #[command(long_about = contactus_lab::cmd::demo::LONG_ABOUT)]
    Demo(contactus_lab::cmd::demo::DemoArgs),
    /// Regenerate fixtures/sim-rolling/ (frames, robot inputs, core outputs) from the simulator.
    #[cfg(feature = "lab")]
    #[command(long_about = contactus_lab::cmd::fixtures::LONG_ABOUT)]
    Fixtures(contactus_lab::cmd::fixtures::FixturesArgs),
}

/// The `contactus` binary: parses the command line and runs the subcommand.
#[must_use]
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Frame(args) => cmd::frame::run(&args),
        Command::Calibrate(args) => cmd::calibrate::run(&args),
        Command::Run(args) => cmd::run::run(&args),
        Command::Log(args) => cmd::log::run(&args),
        Command::Replay(args) => cmd::replay::run(&args),
        #[cfg(feature = "lab")]
        Command::Bench(args) => contactus_lab::cmd::bench::run(&args),
        #[cfg(feature = "lab")]
        Command::Experiment(args) => contactus_lab::cmd::experiment::run(&args),
        #[cfg(feature = "lab")]
        Command::Demo(args) => contactus_lab::cmd::demo::run(&args),
        #[cfg(feature = "lab")]
        Command::Fixtures(args) => contactus_lab::cmd::fixtures::run(&args),
    }
}
