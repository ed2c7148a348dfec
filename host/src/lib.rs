//! `contactus`: the command line of the contact-aware ultrasound controller.
//!
//! `host` owns the world (files, sockets, threads, clocks); the method itself lives in
//! `contactus-core`, the lab side (experiments, demo, report, plots, fixtures, bench) in
//! `contactus-lab` behind the `lab` feature. Subcommands live in [`cmd`], one module each, `contactus run`'s threads in [`session`], one file each; the run path's error is [`Error`];
//! image files are read by [`image_io`], scan-converted fan images turned back into scan
//! lines by [`fan`], run logs written and read by `contactus-log` (the flight recorder: the
//! writer thread, the bounded CRC-checking reader, summary, export and replay), the run
//! configuration loaded by [`config`] and written atomically by [`atomic_file`]. The binary
//! is [`main`].
#![forbid(unsafe_code)]

pub mod atomic_file;
pub mod cmd;
pub mod config;
pub mod error;
pub mod fan;
pub mod image_io;
pub mod plus;
pub mod session;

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
