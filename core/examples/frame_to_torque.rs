//! From a B-mode frame to a joint-torque command: the two entry points of the core.
//!
//! The image thread turns frames into measurements and hands them over a lock-free queue; the
//! 1 kHz loop body ([`contactus_core::LoopBody`], the only public way to torques) drains the
//! queue and computes torques. Here both run on one thread with a synthetic frame and a
//! made-up robot state.
//!
//! `cargo run -p contactus-core --example frame_to_torque`
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::controller::{MeasurementQueue, Reference, RobotInput};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_core::{ArmState, Command, Controller, FrameView, Layout, LoopBody, Params, Plan};

fn main() -> Result<(), contactus_core::Error> {
    let params = Params::paper();
    let controller: Controller = Controller::new(&params)?;
    let mut frames = controller.frame_processor();
    let mut queue = MeasurementQueue::new();
    let (mut to_loop, mut from_frames) = queue.split();

    // A 512 x 128 frame whose coupled scan lines (40..90) carry echoes.
    let mut pixels = vec![2u8; 512 * 128];
    for (i, p) in pixels.iter_mut().enumerate() {
        let (row, col) = (i / 128, i % 128);
        if (40..90).contains(&col) {
            *p = 40 + ((row * 31 + col * 17) % 50) as u8;
        }
    }
    let frame = FrameView::new(&pixels, 512, 128, Layout::RowMajor)?;
    let m = frames.process(&frame, 0.0)?;
    println!("frame: contact {} peak {:.0} theta {:?} rad", m.contact, m.peak, m.loc.map(|l| l.theta));
    if to_loop.enqueue(m).is_err() {
        eprintln!("queue full");
    }

    // One loop cycle: the probe points down (E's z along -z_O), 2 mm above its target.
    let o_r_e = contactus_core::geometry::rot_x(std::f64::consts::PI);
    let input = RobotInput {
        t: 0.0,
        q: Vec7::from(contactus_core::config::FR3_Q_READY),
        dq: Vec7::zeros(),
        o_p_e: Vec3::new(0.4, 0.0, 0.3),
        o_r_e,
        j_e: Jac::from_fn(|r, c| if r == c { 0.5 } else { 0.05 }),
        o_f_ext: Vec6::zeros(),
        coriolis: Vec7::zeros(),
    };
    let reference =
        Reference::hold(Vec3::new(0.4, 0.0, 0.3 - params.probe.radius - 0.002), o_r_e * Mat3::identity());
    // A hold for one second of robot time, telemetry every 10 cycles.
    let mut body = LoopBody::new(controller, Plan::Hold(reference), Some(1.0), 10);
    let c = body.cycle(&ArmState { input, success_rate: 1.0 }, &mut from_frames, false);
    let out = c.output;
    if let Command::Torques(tau) = c.command {
        println!("tau = {tau:.3?} N m (rate-limited from zero)");
    }
    println!(
        "contact point p_C = {:.4?} m, x_p = {:.4?} m",
        out.diag.o_p_c.as_slice(),
        out.diag.x_p.as_slice()
    );
    Ok(())
}
