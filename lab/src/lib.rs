//! contactus-lab: the lab side of contactus — the paper's three experiments closed loop on the
//! simulator (the robot's own loop body, `contactus_sim::closed_loop::SimLoop`), their metrics,
//! CSV series, PNG plots and the report beside the paper's numbers; the demo; the generator of
//! `fixtures/sim-rolling/`; the timing bench and the benches' random inputs
//! ([`bench_inputs`]); the confidence-map peer localiser ([`confidence`]), scored beside the
//! project's own localisers; `.npy` files for the side-by-side harness's Python references
//! ([`npy`]). The `contactus` binary dispatches to [`cmd`] when built with its
//! `lab` feature (the default).
#![forbid(unsafe_code)]

pub mod bench_inputs;
pub mod cmd;
pub mod confidence;
pub mod experiment;
pub mod npy;
