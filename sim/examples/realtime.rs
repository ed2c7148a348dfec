//! Measures the closed loop's real-time factor (simulated seconds per wall second, one
//! thread) and prints the phantom's force at 3 mm. Run with
//! `cargo run --release -p contactus-sim --example realtime [seconds] [seed]`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics
use std::time::Instant;

use contactus_sim::closed_loop::{SimLoop, press_plan};
use contactus_sim::phantom::{CALIBRATION_DEPTH, Phantom};
use contactus_sim::sim::{Sim, SimConfig};

fn main() {
    let mut args = std::env::args().skip(1);
    let seconds: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let cfg = SimConfig::paper(seed);
    let sim = Sim::new(cfg).expect("paper setup");

    // Static phantom force with the lowest arc point 3 mm deep at theta = 0.
    let mut kin = sim.arm().kinematics();
    kin.o_p_e.z -= sim.lowest_point().z - (sim.surface_z() - CALIBRATION_DEPTH);
    let phantom = Phantom::new(sim.config().phantom, sim.config().arm.mount);
    println!("phantom force at 3 mm, theta = 0: {:.3} N", phantom.sample(&kin).normal_force);

    let mut sl = SimLoop::new(cfg, |s| press_plan(s, 0.003, &[]), Some(1e9)).expect("paper setup");
    let n = (seconds / 0.001).round() as u64;
    let start = Instant::now();
    let mut last = None;
    for _ in 0..n {
        last = Some(sl.step(false));
    }
    let wall = start.elapsed().as_secs_f64();
    let r = last.expect("at least one step");
    println!(
        "simulated {seconds:.1} s in {wall:.3} s wall: real-time factor {:.1}x ({} frames processed, {} lost)",
        seconds / wall,
        sl.frames_processed(),
        sl.sim().frames_lost()
    );
    println!("final: depth {:.3} mm, plate {:.2} N", (sim.surface_z() - r.o_p_low.z) * 1e3, r.plate.force);
}
