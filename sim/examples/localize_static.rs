//! Static localisation check: the probe rolled by 0..15 deg with its lowest arc point 3 mm
//! deep; prints the core's fitted theta against the lowest point's, averaged over seeds.
//! `cargo run --release -p contactus-sim --example localize_static [-- onset|lowest]`
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics
use contactus_core::geometry::rot_x;
use contactus_core::types::{Jac, Vec3, Vec6};
use contactus_core::{FrameProcessor, FrameView, Layout, Params};
use contactus_sim::arm::{Kinematics, Mount};
use contactus_sim::bmode::{BModeParams, BModeSynth, PIXELS, ROWS};
use contactus_sim::phantom::{LINES, Phantom, PhantomParams, lowest_point_theta};

fn main() {
    let mount = Mount::default();
    let phantom = Phantom::new(PhantomParams::agar(0.5, &mount), mount);
    let mut params = Params::paper();
    params.probe = mount.probe_params();
    // `-- onset` (or any other localizer name): that localizer instead of the paper's parabola
    use contactus_core::config::Localizer;
    use contactus_core::param::Named;
    for a in std::env::args().skip(1) {
        if let Some(l) = Localizer::from_name(&a) {
            params.image.localizer = l;
        }
    }
    let mut px = vec![0u8; PIXELS];
    println!("roll_deg truth_deg fit_mean_deg fit_sd_deg error_mm(arc) valid_cols");
    for deg in 0..=15 {
        let o_r_e = rot_x(std::f64::consts::PI) * rot_x(f64::from(deg).to_radians());
        let low = lowest_point_theta(&o_r_e);
        let tip_e = Vec3::from(mount.e_c_p) + Vec3::new(0.0, -low.sin(), low.cos()) * mount.radius;
        let o_p_e = Vec3::new(0.3, 0.0, 0.5 - 0.003) - o_r_e * tip_e;
        let kin = Kinematics { o_p_e, o_r_e, j_e: Jac::zeros(), o_twist_e: Vec6::zeros() };
        let pen = phantom.sample(&kin).penetration;
        let mut fits = Vec::new();
        let mut valid = 0;
        for seed in 0..20 {
            let mut synth = BModeSynth::new(BModeParams::default(), seed);
            synth.render(&pen, &mut px);
            let mut fp = FrameProcessor::new(&params);
            let view = FrameView::new(&px, ROWS, LINES, Layout::ScanLineMajor).expect("shape");
            if let Some(l) = fp.process(&view, 0.0).expect("finite").loc {
                fits.push(l.theta);
                valid = l.valid;
            }
        }
        let n = fits.len() as f64;
        let mean = fits.iter().sum::<f64>() / n;
        let sd = (fits.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / n).sqrt();
        println!(
            "{deg:2} {:+7.2} {:+7.2} {:5.2} {:+6.2} {valid}",
            low.to_degrees(),
            mean.to_degrees(),
            sd.to_degrees(),
            (mean - low) * mount.radius * 1e3
        );
    }
}
