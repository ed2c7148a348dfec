//! contactus-sim: a deterministic simulator of the paper's setup — an FR3 holding a convex
//! probe against a 4 % agar phantom — for the contact-aware impedance controller in
//! `contactus-core`.
//!
//! One module per part of the world:
//! - [`arm`]: FR3 rigid-body dynamics from the FR3 URDF (franka-rs model), friction, torque
//!   limits, fixed-step integrator, probe mount.
//! - [`phantom`]: flat 4 % agar block, Winkler contact over the arc calibrated to 15 N at
//!   3 mm, damping and friction, per-scan-line penetration and pressure.
//! - [`sensing`]: emulated FR3 `O_F_ext_hat_K` (bias, drift, noise, filter) and a 100 Hz force
//!   plate.
//! - [`bmode`]: 512 x 128 u8 B-mode frames from the per-line coupling, and their ~9 Hz stream.
//! - [`bmode_physics`]: the physics-grade pixel model (apertures masked by the coupled
//!   elements, PSF speckle, TGC, log compression, ring-down), selected by
//!   [`bmode::BModeModel`].
//! - [`fan`]: forward scan conversion of such frames into the fan image a curvilinear scanner
//!   streams (the oracle for the host's fan input).
//! - [`sim`]: the world — all of the above at 1 kHz, without a controller.
//! - [`closed_loop`]: the world under the robot's own loop body (`contactus_core::LoopBody`),
//!   one thread, deterministic: what the experiments, the demo and the fixtures run.
//! - [`torque_arm`]: the simulated arm as a `contactus_fr3::TorqueArm`, so `contactus run
//!   --robot sim` runs its whole host session (threads, hand-offs, log) against it.
//!
//! Frames and conventions follow `contactus-core` (O base, E end effector = probe mount,
//! wrenches `[f; m]` in O with the moment about the origin of E, Jacobians 6x7 linear rows
//! first). Everything random is drawn from seeded `rand_chacha` generators, so a seed fixes a
//! run bit for bit.
#![forbid(unsafe_code)]

pub mod arm;
pub mod bmode;
pub mod bmode_physics;
pub mod closed_loop;
pub mod fan;
pub mod phantom;
pub mod raster;
pub mod sensing;
pub mod sim;
pub mod torque_arm;
