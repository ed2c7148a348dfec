//! contactus-core: the contact-aware impedance method for robot-assisted ultrasound, `no_std`.
//!
//! The crate reads like the method (`docs/method.md` in the project, section numbers in
//! brackets): a B-mode frame becomes a column profile and a contact state ([`frame`],
//! [`contact`], P1–P2); in contact, an exact constrained parabola fit places the acoustic
//! contact centre ([`fit`], L1–L4) and maps it to an angle on the probe arc ([`angle`], L5);
//! out of contact, a potential contact point comes from a known surface ([`surface`], S1–S2).
//! The probe arc ([`geometry`], G1–G3) turns the angle into a contact frame, and the 1 kHz
//! contact-aware impedance law ([`law`], C1–C8) regulates that frame, with a contact-conditioned
//! force tare ([`tare`]) inside the wrench stage ([`wrench`]: tare, filter, force watchdogs,
//! feed-forward bound), an estimator between the ~9 Hz frames and the loop ([`estimator`])
//! and a safety layer ([`safety`]). [`measurement`] composes the frame side (P1–P2, L1–L5)
//! and [`controller`] the 1 kHz loop side; [`record`] holds the postcard-serialisable
//! records; [`config`] holds the parameters, their declarations and the presets ([`param`]
//! is the declaration type).
//!
//! Frames: `O` robot base, `E` end effector (probe mount, also the FCI stiffness frame `K`),
//! `C` the instantaneous contact frame. Units are SI (m, rad, s, N, N m) unless a name says
//! otherwise (`_deg`, `_mm`). Vectors named `o_*` are expressed in `O`, `e_*` in `E`.
//!
//! Nothing here allocates, panics by design, or touches the world: the edges own threads,
//! sockets, files and clocks.
#![no_std]
#![forbid(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::todo,
        clippy::unimplemented,
        clippy::unreachable
    )
)]
#![warn(missing_docs)]

/// Declares a function `pub` with the `internals` feature and `pub(crate)` without it: the
/// pieces of the torque path (`Controller::step`, `Controller::step_draining`,
/// `law::impedance`) that an application reaches only through [`LoopBody`]. The feature exists
/// for the benches, the fixture generator, the board replay and the core's own integration
/// tests; it is not an API (`docs/design.md`, "One torque path").
macro_rules! internal {
    ($(#[$meta:meta])* fn $name:ident $($rest:tt)*) => {
        #[cfg(feature = "internals")]
        $(#[$meta])*
        pub fn $name $($rest)*
        #[cfg(not(feature = "internals"))]
        $(#[$meta])*
        pub(crate) fn $name $($rest)*
    };
}
pub(crate) use internal;

pub mod angle;
pub mod config;
pub mod contact;
pub mod controller;
pub mod cycle;
pub mod edges;
pub mod error;
pub mod estimator;
pub mod fan;
pub mod fit;
pub mod frame;
pub mod geometry;
pub mod law;
pub mod measurement;
pub mod onset;
pub mod param;
pub mod plan;
pub mod preflight;
pub mod record;
pub mod safety;
pub mod shape;
pub mod surface;
pub mod tare;
pub mod types;
pub mod wrench;

pub use config::Params;
pub use controller::{Controller, Reference, RobotInput, StepOutput};
pub use cycle::{ArmState, Command, CycleOut, CycleRecord, LoopBody};
pub use error::{Error, Result};
pub use frame::{FrameView, Layout};
pub use measurement::{FrameProcessor, Measurement};
pub use plan::Plan;
pub use record::Telemetry;
