//! The tare's means and discards, the estimator's bounds and stale handling, and the safety
//! layer's limits under random and non-finite inputs.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::config::{Params, TareParams};
use contactus_core::estimator::{Estimator, ThetaEstimate};
use contactus_core::record::{Localization, Measurement};
use contactus_core::safety::{Fault, Safety};
use contactus_core::tare::{Tare, TarePhase};
use contactus_core::types::{Vec6, Vec7};
use proptest::prelude::*;

/// The paper's tare with a sample bound above the synthetic samples below (up to 7500).
fn paper_tare() -> TareParams {
    TareParams { sample_max: 1e4, ..Params::paper().tare }
}

fn sample(i: usize) -> Vec6 {
    // Distinct, exactly representable values: sample i has entry k = i + 1000 k.
    Vec6::from_fn(|k, _| (i + 1000 * k) as f64)
}

fn mean_of(range: std::ops::Range<usize>) -> Vec6 {
    let n = range.len() as f64;
    range.map(sample).fold(Vec6::zeros(), |a, b| a + b) / n
}

#[test]
fn onset_tares_to_the_mean_of_all_but_the_newest_400_of_the_last_1000() {
    let p = paper_tare();
    let mut tare = Tare::new(&p);
    for i in 0..2500 {
        tare.update(&p, &sample(i), false, i as f64 * 1e-3);
    }
    let off = tare.update(&p, &Vec6::repeat(1e9), true, 2.5);
    // Buffer holds samples 1500..2500; the newest 400 (2100..2500) are dropped.
    assert_eq!(off, mean_of(1500..2100));
    assert_eq!(tare.tare_count(), 1);
    assert_eq!(tare.phase(), TarePhase::InContact);
}

#[test]
fn a_short_buffer_keeps_the_previous_offset() {
    let p = TareParams { initial: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], ..paper_tare() };
    let mut tare = Tare::new(&p);
    for i in 0..400 {
        tare.update(&p, &sample(i), false, 0.0);
    }
    assert_eq!(tare.update(&p, &Vec6::zeros(), true, 0.4), Vec6::from(p.initial));
    assert_eq!(tare.tare_count(), 0);
}

#[test]
fn one_sample_beyond_the_discard_is_the_offset() {
    let p = paper_tare();
    let mut tare = Tare::new(&p);
    for i in 0..401 {
        tare.update(&p, &sample(i), false, 0.0);
    }
    assert_eq!(tare.update(&p, &Vec6::zeros(), true, 0.4), sample(0));
}

#[test]
fn after_contact_loss_collection_waits_for_the_settling_interval() {
    let p = paper_tare();
    let mut tare = Tare::new(&p);
    for i in 0..1000 {
        tare.update(&p, &sample(i), false, i as f64 * 1e-3);
    }
    tare.update(&p, &Vec6::zeros(), true, 1.0);
    // Contact lost at t = 2.0; samples before 2.5 are not collected.
    for i in 0..499 {
        tare.update(&p, &Vec6::repeat(-7.0), false, 2.0 + i as f64 * 1e-3);
    }
    assert_eq!(tare.buffered(), 0);
    assert!(matches!(tare.phase(), TarePhase::Settling { .. }));
    for i in 0..500 {
        tare.update(&p, &Vec6::repeat(3.0), false, 2.5 + i as f64 * 1e-3);
    }
    assert_eq!(tare.buffered(), 500);
    let off = tare.update(&p, &Vec6::zeros(), true, 3.0);
    assert_eq!(off, Vec6::repeat(3.0));
}

#[test]
fn non_finite_samples_are_never_averaged() {
    let p = paper_tare();
    let mut tare = Tare::new(&p);
    for i in 0..900 {
        let s = if i % 7 == 0 { Vec6::repeat(f64::NAN) } else { Vec6::repeat(2.0) };
        tare.update(&p, &s, false, 0.0);
    }
    let off = tare.update(&p, &Vec6::zeros(), true, 1.0);
    assert_eq!(off, Vec6::repeat(2.0));
}

fn meas(t: f64, contact: bool, theta: f64) -> Measurement {
    Measurement {
        t,
        seq: 0,
        peak: if contact { 1e5 } else { 0.0 },
        contact,
        loc: contact.then_some(Localization { a: 1.0, b: 64.0, residual: 0.0, valid: 100, theta }),
    }
}

#[test]
fn estimator_follows_frames_with_bounded_rate_and_acceleration() {
    let p = Params::paper().estimator;
    let half = 0.5 * Params::paper().probe.span;
    let mut e = Estimator::new();
    let dt = 1e-3;
    let mut prev = 0.0;
    let mut prev_rate = 0.0;
    for i in 0..5000 {
        let t = i as f64 * dt;
        if i % 111 == 0 {
            // A 9 Hz staircase alternating between +-0.3 rad: the worst case for the tracker.
            let theta = if (i / 111) % 2 == 0 { 0.3 } else { -0.3 };
            e.on_measurement(&meas(t, true, theta));
        }
        let out = e.update(&p, t, dt, None, half);
        assert!(out.theta_dot.abs() <= p.max_rate + 1e-12);
        assert!(((out.theta - prev) / dt).abs() <= p.max_rate + 1e-9, "theta moves no faster than max_rate");
        assert!(((out.theta_dot - prev_rate) / dt).abs() <= p.max_accel + 1e-9);
        assert!(out.theta.abs() <= half);
        prev = out.theta;
        prev_rate = out.theta_dot;
    }
}

#[test]
fn estimator_converges_to_a_constant_measurement() {
    let p = Params::paper().estimator;
    let mut e = Estimator::new();
    let mut out = Default::default();
    for i in 0..2000 {
        let t = i as f64 * 1e-3;
        if i % 111 == 0 {
            e.on_measurement(&meas(t, true, 0.2));
        }
        out = e.update(&p, t, 1e-3, None, 0.5);
    }
    let out: contactus_core::estimator::ThetaEstimate = out;
    assert!((out.theta - 0.2).abs() < 1e-6 && out.theta_dot.abs() < 1e-5);
    assert!(out.contact && !out.stale && out.weight == 1.0);
}

#[test]
fn a_stale_stream_hands_over_to_the_geometric_estimate_smoothly() {
    let p = Params::paper().estimator;
    let mut e = Estimator::new();
    let dt = 1e-3;
    let mut last_meas = 0.0;
    let mut seen_stale_at = None;
    let mut prev = 0.0;
    for i in 0..4000 {
        let t = i as f64 * dt;
        if t < 1.0 && i % 111 == 0 {
            e.on_measurement(&meas(t, true, 0.25));
            last_meas = t;
        }
        let out = e.update(&p, t, dt, Some(-0.1), 0.5);
        if out.stale && seen_stale_at.is_none() && t > 0.5 {
            seen_stale_at = Some(t);
        }
        if t > 0.1 && t < 1.0 {
            assert!(!out.stale);
        }
        assert!((out.theta - prev).abs() <= p.max_rate * dt + 1e-12, "no jump");
        prev = out.theta;
        if t > 3.0 {
            assert!(out.stale && !out.contact && out.weight == 0.0);
            assert!((out.theta + 0.1).abs() < 1e-3, "geometric estimate took over: {}", out.theta);
        }
    }
    let stale_at = seen_stale_at.unwrap_or(f64::NAN);
    // Stale at the first cycle where the last frame is older than stale_after.
    assert!(
        (stale_at - (last_meas + p.stale_after)).abs() <= 1.5e-3,
        "stale at {stale_at}, last frame {last_meas}"
    );
    let mut e2 = e;
    e2.on_measurement(&meas(10.0, true, 0.0));
    let out = e2.update(&p, 10.0 + p.stale_after - 1e-3, dt, None, 0.5);
    assert!(!out.stale);
    let out = e2.update(&p, 10.0 + p.stale_after + 1e-3, dt, None, 0.5);
    assert!(out.stale);
    // Before any frame the stream is stale.
    let out = Estimator::new().update(&p, 0.0, dt, None, 0.5);
    assert!(out.stale && !out.contact);
}

#[test]
fn out_of_order_and_non_finite_measurements_are_dropped() {
    let mut e = Estimator::new();
    e.on_measurement(&meas(1.0, true, 0.1));
    e.on_measurement(&meas(0.5, true, 0.3));
    e.on_measurement(&meas(f64::NAN, true, 0.3));
    e.on_measurement(&meas(2.0, true, f64::INFINITY));
    assert_eq!(e.dropped(), 3);
    assert_eq!(e.last_measurement_time(), 1.0);
    // A duplicate of the latest (same acquisition time, other content) is dropped too: the
    // target stays the first one's.
    e.on_measurement(&meas(1.0, true, 0.4));
    assert_eq!(e.dropped(), 4);
    let p = Params::paper().estimator;
    let mut theta = 0.0;
    for i in 0..400 {
        theta = e.update(&p, 1.0 + f64::from(i) * 1e-3, 1e-3, None, 0.5).theta;
    }
    assert!((theta - 0.1).abs() < 1e-3, "theta {theta}");
}

proptest! {
    #[test]
    fn safety_output_never_exceeds_a_limit(
        cmds in proptest::collection::vec(proptest::array::uniform7(prop_oneof![
            -1e6f64..1e6,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            -100f64..100.0,
        ]), 1..300),
        trip_at in 0usize..300,
    ) {
        let p = Params::paper().safety;
        let mut s = Safety::new();
        let mut prev = Vec7::zeros();
        for (i, c) in cmds.iter().enumerate() {
            if i == trip_at {
                s.trip(Fault::ForceLimit);
            }
            let out = s.limit(&p, &Vec7::from(*c));
            for j in 0..7 {
                prop_assert!(out[j].is_finite());
                prop_assert!(out[j].abs() <= p.tau_max[j]);
                prop_assert!((out[j] - prev[j]).abs() <= p.dtau_max + 1e-12);
            }
            if c.iter().any(|v| !v.is_finite()) {
                prop_assert!(s.fault().is_some());
            }
            prev = out;
        }
    }
}

#[test]
fn a_fault_ramps_the_torque_to_zero_at_the_rate_limit() {
    let p = Params::paper().safety;
    let mut s = Safety::new();
    for _ in 0..100 {
        s.limit(&p, &Vec7::repeat(50.0));
    }
    assert_eq!(s.last()[0], 50.0);
    assert_eq!(s.last()[6], 12.0);
    s.trip(Fault::ForceLimit);
    let mut cycles = 0;
    while s.last().norm() > 0.0 {
        let before = s.last();
        let out = s.limit(&p, &Vec7::repeat(80.0));
        assert!((out - before).abs().max() <= p.dtau_max + 1e-12);
        cycles += 1;
        assert!(cycles <= 50);
    }
    assert_eq!(cycles, 50);
}

#[test]
fn a_window_shrunk_between_calls_never_panics_at_onset() {
    // The tare takes its parameters per call; a smaller window than the buffered count must
    // not underflow the ring arithmetic.
    let p = paper_tare();
    let mut tare = Tare::new(&p);
    for i in 0..1500 {
        tare.update(&p, &sample(i), false, 0.0);
    }
    let small = TareParams { window: 10, discard: 4, ..p };
    let off = tare.update(&small, &Vec6::zeros(), true, 1.0);
    assert!(off.iter().all(|v| v.is_finite()));
    assert_eq!(tare.phase(), TarePhase::InContact);
}

#[test]
fn a_measurement_from_the_future_does_not_freeze_the_stream() {
    // GIVEN one frame stamped far ahead of the loop clock saying "contact", WHEN real frames
    // saying "no contact" follow, THEN the loop forgets the future one and takes the real ones.
    let p = Params::paper().estimator;
    let mut e = Estimator::new();
    e.on_measurement(&meas(100.0, true, 0.2));
    let out = e.update(&p, 1.0, 1e-3, None, 0.5);
    assert!(out.stale && !out.contact);
    for k in 0..5 {
        let t = 1.0 + 0.111 * f64::from(k);
        e.on_measurement(&meas(t, false, 0.0));
        let out = e.update(&p, t + 0.01, 1e-3, None, 0.5);
        assert!(!out.stale && !out.contact, "frame {k}: {out:?}");
    }
    assert_eq!(e.dropped(), 0);
}

/// A rotation about x by `deg` degrees, written out (not through the crate's geometry).
fn rot_x(deg: f64) -> contactus_core::types::Mat3 {
    let (s, c) = deg.to_radians().sin_cos();
    contactus_core::types::Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// The tare's posture check: turning E beyond `tare.max_turn` since the offset was taken makes
/// the tare invalid (feed-forward withheld); the next onset takes a new offset at the new
/// posture and the tare is valid again.
#[test]
fn a_tare_is_invalid_after_a_large_posture_change_until_the_next_onset() {
    use contactus_core::wrench::WrenchStage;
    let mut p = Params::paper();
    p.law.wrench_feedforward = true;
    assert_eq!(p.tare.max_turn, std::f64::consts::FRAC_PI_4);
    let mut w = WrenchStage::new(&p);
    let dt = 1e-3;
    let bias = Vec6::new(0.5, -0.3, 2.0, 0.05, 0.02, 0.0);
    let press = Vec6::new(0.0, 0.0, 5.0, 0.0, 0.0, 0.0);
    let mut t = 0.0;
    let mut step = |w: &mut WrenchStage, f: &Vec6, contact: bool, deg: f64| {
        t += dt;
        let image = ThetaEstimate { contact, ..ThetaEstimate::default() };
        w.step(&p, f, &rot_x(deg), &image, t, dt).unwrap()
    };
    for _ in 0..1500 {
        step(&mut w, &bias, false, 0.0);
    }
    // Onset at 0 deg: the offset is the bias; rolling 30 deg in contact keeps it valid.
    let on = step(&mut w, &(bias + press), true, 0.0);
    assert!((on.offset - bias).norm() < 1e-12 && on.valid);
    let r = step(&mut w, &(bias + press), true, 30.0);
    assert!(r.valid && (r.turned - 30f64.to_radians()).abs() < 1e-12);
    assert!(r.o_f_ff.norm() > 0.0, "feed-forward while valid");
    let full = r.o_f_ff;
    // 50 deg: invalid; the feed-forward fades out over 0.2 s (no force step), the tared
    // wrench is still reported.
    let r = step(&mut w, &(bias + press), true, -50.0);
    assert!(!r.valid && (r.turned - 50f64.to_radians()).abs() < 1e-12, "turned {}", r.turned);
    // (within the feed-forward bounds, so the fed-forward wrench is the tared one, scaled)
    assert!((r.o_f_ff - r.o_f_tared * (1.0 - dt / 0.2)).norm() < 1e-12, "one fade step: {}", r.o_f_ff);
    for _ in 0..199 {
        step(&mut w, &(bias + press), true, -50.0);
    }
    let r = step(&mut w, &(bias + press), true, -50.0);
    assert_eq!(r.o_f_ff, Vec6::zeros());
    assert!(r.o_f_tared.norm() > 1.0);
    // Hysteresis: back at 44 deg (under 45, over 0.9 x 45 = 40.5) it stays invalid; at 40 deg
    // it is valid again and the feed-forward fades back in.
    assert!(!step(&mut w, &(bias + press), true, 44.0).valid);
    let r = step(&mut w, &(bias + press), true, 40.0);
    assert!(r.valid && (r.o_f_ff - r.o_f_tared * (dt / 0.2)).norm() < 1e-12);
    assert!(full.norm() > 1.0);
    assert!(!step(&mut w, &(bias + press), true, -50.0).valid);
    // Lift off at -50 deg, settle, collect, touch down: a new offset, valid at -50 deg.
    for _ in 0..2000 {
        step(&mut w, &bias, false, -50.0);
    }
    let r = step(&mut w, &(bias + press), true, -50.0);
    assert!(r.valid && r.turned.abs() < 1e-12, "turned {}", r.turned);
    // A compound rotation: 40 deg about x then 20 deg about z from the new posture is
    // acos((tr - 1) / 2) away, an independent formula.
    let rz = {
        let (s, c) = 20f64.to_radians().sin_cos();
        contactus_core::types::Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    };
    let target = rot_x(-50.0) * rot_x(40.0) * rz;
    t += dt;
    let image = ThetaEstimate { contact: true, ..ThetaEstimate::default() };
    let r = w.step(&p, &(bias + press), &target, &image, t, dt).unwrap();
    let rel = rot_x(-50.0).transpose() * target;
    let expect = ((rel.trace() - 1.0) / 2.0).acos();
    assert!((r.turned - expect).abs() < 1e-9, "{} vs {expect}", r.turned);
    assert_eq!(r.valid, expect <= std::f64::consts::FRAC_PI_4);
}
