//! Preview of the paper's static-rolling protocol (`contactus_core::plan::Protocol::rolling`:
//! hover, touch down to 3 mm, roll +-15 deg sin(2 pi t / 10 s) for 20 s), proposed vs baseline
//! mode, on the robot's loop body; prints the peak plate force and the contact-point errors
//! against the lowest arc point.
//! `cargo run --release -p contactus-sim --example roll_preview [seed]`
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics
use contactus_core::Plan;
use contactus_core::config::Mode;
use contactus_core::plan::{Phase, Protocol, ROLL_DURATION, SurfaceFrame};
use contactus_core::types::Vec3;
use contactus_sim::closed_loop::SimLoop;
use contactus_sim::sim::SimConfig;

fn main() {
    let seed: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    for mode in [Mode::Proposed, Mode::Baseline] {
        let mut cfg = SimConfig::paper(seed);
        cfg.core.law.mode = mode;
        let protocol = Protocol::rolling("static", ROLL_DURATION);
        let n = (protocol.duration() / 0.001).round() as usize;
        let mut sl = SimLoop::new(
            cfg,
            |sim| {
                let low = sim.lowest_point();
                let frame =
                    SurfaceFrame::aligned(Vec3::new(low.x, low.y, sim.surface_z()), sim.orientation());
                Plan::Protocol { protocol, frame }
            },
            None,
        )
        .expect("paper setup");
        let z0 = sl.sim().surface_z();
        let (mut peak, mut se, mut se_c, mut peak_depth, mut count) = (0.0f64, 0.0, 0.0, 0.0f64, 0);
        for _ in 0..n {
            let rec = sl.step(false);
            if rec.out.phase == Phase::Roll {
                peak = peak.max(rec.plate.force);
                se += (rec.o_p_low - rec.out.reference.o_p_d).norm_squared();
                se_c += (rec.diag().o_p_c - rec.o_p_low).norm_squared();
                peak_depth = peak_depth.max(z0 - rec.o_p_low.z);
                count += 1;
            }
        }
        let n = f64::from(count);
        println!(
            "{mode:?}: peak plate force {peak:.2} N, lowest-point RMSE vs p_d {:.3} mm, p_C vs lowest point RMSE {:.3} mm, max depth {:.2} mm",
            (se / n).sqrt() * 1e3,
            (se_c / n).sqrt() * 1e3,
            peak_depth * 1e3
        );
    }
}
