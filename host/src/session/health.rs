//! `contactus run --check`: the health check, read on the session's thread in place of a
//! motion. It reads the robot state for a while without commanding anything and judges what
//! a motion would need (see `health_check`).

use std::time::Instant;

use contactus_fr3::{ArmState, TorqueArm};

use super::signals::Stop;

/// `--check`: reads the state for `seconds` without motion and judges what a motion needs.
/// Checks (each printed with its measurement): the start checks (`contactus_core::preflight`);
/// the robot clock advances on every read (no stall, no step back) with fewer than 1 % of
/// periods longer than 1.5 ms and none over 20 ms; the force noise at rest below 2 N (std).
/// The command success rate is reported, not judged (no command is sent).
pub(crate) fn health_check(
    arm: &mut dyn TorqueArm,
    stop: &Stop,
    preflight: Result<(), contactus_core::preflight::PreflightError>,
    seconds: f64,
) -> Result<String, String> {
    let cap = (seconds * 1000.0).ceil() as usize + 100;
    let mut states: Vec<(f64, f64, [f64; 3])> = Vec::with_capacity(cap);
    let t0 = Instant::now();
    let read = arm.monitor(&mut |a: &ArmState| {
        let f = [a.input.o_f_ext[0], a.input.o_f_ext[1], a.input.o_f_ext[2]];
        if states.len() < states.capacity() {
            states.push((a.input.t, a.success_rate, f));
        }
        states.first().is_none_or(|s| a.input.t - s.0 < seconds) && !stop.is_raised()
    });
    let wall = t0.elapsed().as_secs_f64();
    let n = read.map_err(|e| format!("health check: reading the state failed: {e}"))?;
    let mut lines = Vec::new();
    let mut ok = true;
    // `Some(pass)` judges, `None` only informs.
    let mut note = |pass: Option<bool>, what: String| {
        ok &= pass.unwrap_or(true);
        let tag = match pass {
            Some(true) => "ok  ",
            Some(false) => "FAIL",
            None => "info",
        };
        lines.push(format!("{tag} {what}"));
    };
    note(
        Some(preflight.is_ok()),
        match preflight {
            Ok(()) => "start checks: state finite, Jacobian of full rank, rest force near the bias".into(),
            Err(e) => format!("start checks: {e}"),
        },
    );
    let dts: Vec<f64> = states.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let stalls = dts.iter().filter(|d| d.is_nan() || **d <= 0.0).count();
    let long = dts.iter().filter(|d| **d > 1.5e-3).count();
    let max_dt = dts.iter().copied().fold(0.0, f64::max);
    let mut jitter: Vec<f64> = dts.iter().map(|d| (d - 1e-3).abs()).collect();
    jitter.sort_by(f64::total_cmp);
    let p99 = jitter.get(jitter.len().saturating_mul(99) / 100).copied().unwrap_or(0.0);
    let robot_s = states.last().zip(states.first()).map_or(0.0, |(l, f)| l.0 - f.0);
    note(
        None,
        format!(
            "read {n} states in {wall:.2} s wall, {robot_s:.2} s robot time ({:.0} states/s wall)",
            n as f64 / wall.max(1e-9)
        ),
    );
    note(Some(stalls == 0), format!("robot clock: {stalls} reads without progress"));
    note(
        Some((long as f64) < 0.01 * dts.len().max(1) as f64 && max_dt < 0.02),
        format!(
            "periods: {long} of {} longer than 1.5 ms, longest {:.1} ms, p99 jitter {:.3} ms",
            dts.len(),
            max_dt * 1e3,
            p99 * 1e3
        ),
    );
    let mut sr: Vec<f64> = states.iter().map(|s| s.1).collect();
    sr.sort_by(f64::total_cmp);
    note(
        None,
        format!(
            "command success rate min {:.3} median {:.3} (no command is sent during the check)",
            sr.first().copied().unwrap_or(f64::NAN),
            sr.get(sr.len() / 2).copied().unwrap_or(f64::NAN)
        ),
    );
    let m = states.len().max(1) as f64;
    let mean: [f64; 3] = std::array::from_fn(|i| states.iter().map(|s| s.2[i]).sum::<f64>() / m);
    let var = states.iter().map(|s| (0..3).map(|i| (s.2[i] - mean[i]).powi(2)).sum::<f64>()).sum::<f64>() / m;
    note(
        Some(var.sqrt() < 2.0),
        format!(
            "wrench at rest: bias [{:.2}, {:.2}, {:.2}] N, noise {:.3} N (std of the force)",
            mean[0],
            mean[1],
            mean[2],
            var.sqrt()
        ),
    );
    let report = format!("health check {}:\n  {}", if ok { "passed" } else { "FAILED" }, lines.join("\n  "));
    if ok { Ok(report) } else { Err(report) }
}
