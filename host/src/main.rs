//! `contactus`: the command line of the contact-aware ultrasound controller.
//!
//! `host` owns the world (files, sockets, threads, clocks); the method itself lives in
//! `contactus-core`. Subcommands live in [`cmd`], one module each; image files are read by
//! [`image_io`].
#![forbid(unsafe_code)]

mod cmd;
mod config;
mod experiment;
mod image_io;
mod telemetry;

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
    /// Worst-case timing of frame processing, fit, law and step (build with --release).
    #[command(long_about = cmd::bench::LONG_ABOUT)]
    Bench(cmd::bench::BenchArgs),
    /// Run the controller on a Franka Research 3 (or franka-sim) with a live probe stream.
    #[command(long_about = cmd::run::LONG_ABOUT)]
    Run(cmd::run::RunArgs),
    /// Run logs (MCAP): export to CSV.
    #[command(long_about = cmd::log::LONG_ABOUT)]
    Log(cmd::log::LogArgs),
    /// One of the paper's experiments (localize, static, scan) closed loop in the simulator.
    #[command(long_about = cmd::experiment::LONG_ABOUT)]
    Experiment(cmd::experiment::ExperimentArgs),
    /// All three experiments in the simulator, the table beside the paper's, report and plots.
    #[command(long_about = cmd::demo::LONG_ABOUT)]
    Demo(cmd::demo::DemoArgs),
    /// Regenerate fixtures/sim-rolling/ (frames, robot inputs, core outputs) from the simulator.
    #[command(long_about = cmd::fixtures::LONG_ABOUT)]
    Fixtures(cmd::fixtures::FixturesArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Frame(args) => cmd::frame::run(&args),
        Command::Bench(args) => cmd::bench::run(&args),
        Command::Run(args) => cmd::run::run(&args),
        Command::Log(args) => cmd::log::run(&args),
        Command::Experiment(args) => cmd::experiment::run(&args),
        Command::Demo(args) => cmd::demo::run(&args),
        Command::Fixtures(args) => cmd::fixtures::run(&args),
    }
}
