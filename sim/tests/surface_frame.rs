//! The surface frame of the experiments against the simulator's geometry: rolling moves the
//! lowest arc point along S's y only.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::geometry::rot_x;
use contactus_core::plan::SurfaceFrame;
use contactus_core::types::{Mat3, Vec3};
use contactus_sim::phantom::lowest_point_theta;

#[test]
fn rolling_moves_the_lowest_arc_point_along_the_surface_frames_y_only() {
    // GIVEN the FR3 ready pose's flange (turned -45 deg about the vertical, pointing down),
    // WHEN the probe rolls about its x axis, THEN the lowest arc point moves along S's y
    // (the contact "Y") and not along S's x, by about r_p sin(roll).
    let q = -std::f64::consts::FRAC_PI_4;
    let rz = Mat3::new(q.cos(), -q.sin(), 0.0, q.sin(), q.cos(), 0.0, 0.0, 0.0, 1.0);
    let r0 = rz * rot_x(std::f64::consts::PI);
    let frame = SurfaceFrame::aligned(Vec3::zeros(), r0);
    let probe = contactus_core::config::ProbeParams {
        radius: 0.05,
        span: 48f64.to_radians(),
        e_c_p: [0.0, 0.0, 0.05],
    };
    let arc = contactus_core::geometry::arc_point_e;
    let low0 = r0 * arc(&probe, 0.0);
    for deg in [-15.0f64, 15.0] {
        let r = r0 * rot_x(deg.to_radians());
        let low = r * arc(&probe, lowest_point_theta(&r));
        let d = frame.o_r_s.transpose() * (low - low0);
        assert!(d.x.abs() < 1e-12, "{deg}: {d:?}");
        assert!((d.y.abs() - 0.05 * deg.to_radians().sin().abs()).abs() < 1e-3, "{deg}: {d:?}");
    }
    assert!((frame.roll_of(&(r0 * rot_x(0.2))) - 0.2).abs() < 1e-12);
}
