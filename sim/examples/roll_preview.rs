//! Preview of the paper's static-rolling protocol: fixed desired contact point 3 mm below the
//! surface, roll +-15 deg (sinusoid, 10 s period), proposed vs baseline mode; prints peak
//! plate force and the contact-point error against the lowest arc point.
//! `cargo run --release -p contactus-sim --example roll_preview [seed]`
use contactus_core::Reference;
use contactus_core::config::Mode;
use contactus_core::geometry::rot_x;
use contactus_core::types::{Vec3, Vec6};
use contactus_sim::sim::{Sim, SimConfig};

fn main() {
    let seed: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    for mode in [Mode::Proposed, Mode::Baseline] {
        let mut cfg = SimConfig::paper(seed);
        cfg.core.law.mode = mode;
        let mut sim = Sim::new(cfg).expect("paper setup");
        let low = sim.lowest_point();
        let r0 = sim.orientation();
        let p_d = Vec3::new(low.x, low.y, sim.surface_z() - 0.003);
        let (amp, period) = (15f64.to_radians(), 10.0);
        let (mut peak, mut se, mut n) = (0.0f64, 0.0, 0);
        let (mut se_c, mut peak_depth) = (0.0, 0.0f64);
        for k in 0..23_000 {
            let t = k as f64 * 0.001;
            let reference = if t < 1.0 {
                Reference::hold(low, r0)
            } else if t < 3.0 {
                Reference::hold(p_d, r0)
            } else {
                let w = std::f64::consts::TAU / period;
                let psi = amp * (w * (t - 3.0)).sin();
                let psi_dot = amp * w * (w * (t - 3.0)).cos();
                let axis = r0.column(0).into_owned();
                let mut r = Reference::hold(p_d, r0 * rot_x(psi));
                r.o_twist_d = Vec6::new(0.0, 0.0, 0.0, axis.x * psi_dot, axis.y * psi_dot, axis.z * psi_dot);
                r
            };
            let rec = sim.step(&reference);
            if t >= 3.0 {
                peak = peak.max(rec.plate.force);
                let e = rec.o_p_low - p_d;
                se += e.norm_squared();
                se_c += (rec.diag.o_p_c - rec.o_p_low).norm_squared();
                peak_depth = peak_depth.max(sim.surface_z() - rec.o_p_low.z);
                n += 1;
            }
        }
        println!(
            "{mode:?}: peak plate force {peak:.2} N, lowest-point RMSE vs p_d {:.3} mm, p_C vs lowest point RMSE {:.3} mm, max depth {:.2} mm",
            (se / f64::from(n)).sqrt() * 1e3,
            (se_c / f64::from(n)).sqrt() * 1e3,
            peak_depth * 1e3
        );
    }
}
