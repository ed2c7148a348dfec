//! Prints a trace of the closed loop holding a contact point 3 mm below the surface.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics
use contactus_sim::closed_loop::{SimLoop, press_plan};
use contactus_sim::sim::SimConfig;

fn main() {
    let seed = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut cfg = SimConfig::paper(seed);
    if std::env::var("IDEAL").is_ok() {
        cfg.sensor = contactus_sim::sensing::WrenchSensorParams::ideal();
    }
    if std::env::var("NOFF").is_ok() {
        cfg.core.law.wrench_feedforward = false;
    }
    if std::env::var("NOFRIC").is_ok() {
        cfg.phantom.mu = 0.0;
    }
    if let Some(n) = std::env::var("SUBSTEPS").ok().and_then(|s| s.parse().ok()) {
        cfg.arm.substeps = n;
    }
    let mut sl = SimLoop::new(cfg, |s| press_plan(s, 0.003, &[]), Some(1e9)).expect("paper setup");
    let z0 = sl.sim().surface_z();
    for k in 0..4000 {
        let r = sl.step(false);
        if k % 400 == 0 {
            let d = r.diag();
            println!(
                "t {:.2} pe {:+.4} {:+.4} {:+.4} xr {:+.4} {:+.4} {:+.4} fy {:+.2} depth {:+.2} mm plate {:6.2} N fz_ext {:6.2} tared {:6.2} offset {:6.2} img {} x_p {:+.2} {:+.2} {:+.2} mm theta {:+.2} deg {:?} fault {:?}",
                r.t,
                r.input.o_p_e[0],
                r.input.o_p_e[1],
                r.input.o_p_e[2],
                d.x_r[0],
                d.x_r[1],
                d.x_r[2],
                d.o_f_tared[1],
                (z0 - r.o_p_low.z) * 1e3,
                r.plate.force,
                r.input.o_f_ext[2],
                d.o_f_tared[2],
                d.tare_offset[2],
                u8::from(d.estimate.contact),
                d.x_p[0] * 1e3,
                d.x_p[1] * 1e3,
                d.x_p[2] * 1e3,
                d.theta.to_degrees(),
                d.tare_phase,
                d.fault
            );
        }
    }
}
