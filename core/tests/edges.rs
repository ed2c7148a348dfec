//! The edge-based contact centre against profiles generated from the probe geometry, and its
//! edge finder against profiles with known crossings.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::FrameProcessor;
use contactus_core::angle::{angle_to_column, column_to_angle};
use contactus_core::config::{Localizer, Params};
use contactus_core::edges::{EdgeTracker, find_edges};
use contactus_core::fit::{FitParams, fit_parabola};
use contactus_core::frame::ColumnProfile;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Column sums of a probe rolled so that its lowest arc point is at `theta_low`, pressing a
/// rigid flat surface `delta` deep: coupled where the arc is below the surface, intensity
/// proportional to the local penetration, plus background and noise.
fn profile(theta_low: f64, delta: f64, noise: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let p = Params::paper().probe;
    (0..128)
        .map(|j| {
            let th = column_to_angle(j as f64, 128, p.span, 1.0);
            let pen = (p.radius * (th - theta_low).cos() - (p.radius - delta)).max(0.0);
            900.0 + 4e6 * pen + noise * rng.random_range(-1.0..1.0)
        })
        .collect()
}

#[test]
fn edges_are_found_at_the_interpolated_threshold_crossings() {
    // A trapezoid: 0 up to column 10, ramps to 100 at column 20, flat, ramps down 80..90.
    let sums: Vec<f64> = (0..128)
        .map(|j| match j {
            0..=10 => 0.0,
            11..=19 => (j - 10) as f64 * 10.0,
            20..=79 => 100.0,
            80..=89 => (90 - j) as f64 * 10.0,
            _ => 0.0,
        })
        .collect();
    let e = find_edges(&sums, 0.45).unwrap();
    assert!((e.left - 14.5).abs() < 1e-12, "{e:?}");
    assert!((e.right - 85.5).abs() < 1e-12, "{e:?}");
    assert!(!e.left_cut && !e.right_cut);
    let mut cut = sums.clone();
    cut[0] = 100.0;
    for v in cut.iter_mut().take(20) {
        *v = 100.0;
    }
    let e = find_edges(&cut, 0.45).unwrap();
    assert!(e.left_cut && e.left == 0.0 && !e.right_cut);
    assert!(find_edges(&[], 0.5).is_err());
    assert!(find_edges(&[0.0, 0.0], 0.5).is_err());
}

#[test]
fn the_edge_estimate_follows_the_lowest_point_when_the_image_edge_cuts_the_region() {
    let span = Params::paper().probe.span;
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut tracker = EdgeTracker::new();
    let mut worst_edges: f64 = 0.0;
    let mut worst_parabola: f64 = 0.0;
    // Roll slowly from 0 to 15 deg either way, as the localisation experiment does.
    for k in 0..=300 {
        let theta_low = (15f64 * (k as f64 / 300.0 * std::f64::consts::TAU).sin()).to_radians();
        let sums = profile(theta_low, 0.003, 50.0, &mut rng);
        let fit = fit_parabola(&sums, FitParams::PAPER).unwrap();
        let e = find_edges(&sums, 0.5).unwrap();
        let b = tracker.centre(&e, 128, None, 40.0, 0.3, fit.b);
        let truth = angle_to_column(theta_low, 128, span, 1.0);
        worst_edges = worst_edges.max((b - truth).abs());
        worst_parabola = worst_parabola.max((fit.b - truth).abs());
    }
    // 1 column = 0.38 deg of arc = 0.33 mm on the 50 mm arc.
    assert!(worst_edges < 1.0, "edge estimate off by {worst_edges} columns");
    assert!(
        worst_parabola > 5.0 * worst_edges,
        "the case this estimator exists for: parabola {worst_parabola}"
    );
}

#[test]
fn the_frame_processor_uses_the_configured_localizer() {
    let mut params = Params::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let theta_low = 14f64.to_radians();
    let warm = profile(0.0, 0.003, 0.0, &mut rng);
    let cut = profile(theta_low, 0.003, 0.0, &mut rng);
    let mut paper = FrameProcessor::new(&params);
    params.image.localizer = Localizer::Edges;
    let mut edges = FrameProcessor::new(&params);
    for fp in [&mut paper, &mut edges] {
        fp.process_profile(&ColumnProfile::from_sums(&warm).unwrap(), 0.0).unwrap();
    }
    let p = paper.process_profile(&ColumnProfile::from_sums(&cut).unwrap(), 0.1).unwrap().loc.unwrap();
    let e = edges.process_profile(&ColumnProfile::from_sums(&cut).unwrap(), 0.1).unwrap().loc.unwrap();
    assert!((e.theta - theta_low).abs() < 0.5f64.to_radians(), "edges {}", e.theta.to_degrees());
    assert!((p.theta - theta_low).abs() > 2f64.to_radians(), "parabola {}", p.theta.to_degrees());
    assert_eq!(p.a, e.a, "the parabola is fitted either way");
}

/// Column sums with coupling that saturates within 0.2 mm of penetration.
fn saturating_profile(theta_low: f64, delta: f64) -> Vec<f64> {
    let p = Params::paper().probe;
    (0..128)
        .map(|j| {
            let th = column_to_angle(j as f64, 128, p.span, 1.0);
            let pen = (p.radius * (th - theta_low).cos() - (p.radius - delta)).max(0.0);
            900.0 + 12_000.0 * (pen / 0.0002).min(1.0)
        })
        .collect()
}

#[test]
fn a_known_indentation_keeps_the_estimate_right_when_the_depth_changes_under_a_cut() {
    let mut params = Params::paper();
    params.image.localizer = Localizer::Edges;
    let learn = saturating_profile(0.0, 0.003);
    let theta_low = 15f64.to_radians();
    let deeper = saturating_profile(theta_low, 0.0036);
    let mut with_hint = FrameProcessor::new(&params);
    let mut without = FrameProcessor::new(&params);
    with_hint.set_indentation(Some(0.003));
    for fp in [&mut with_hint, &mut without] {
        fp.process_profile(&ColumnProfile::from_sums(&learn).unwrap(), 0.0).unwrap();
    }
    with_hint.set_indentation(Some(0.0036));
    let a = with_hint.process_profile(&ColumnProfile::from_sums(&deeper).unwrap(), 0.1).unwrap().loc.unwrap();
    let b = without.process_profile(&ColumnProfile::from_sums(&deeper).unwrap(), 0.1).unwrap().loc.unwrap();
    let err_hint = (a.theta - theta_low).abs().to_degrees();
    let err_plain = (b.theta - theta_low).abs().to_degrees();
    assert!(err_hint < 0.4, "with the indentation: {err_hint} deg");
    assert!(err_plain > 1.0, "a half-width learned at 3 mm is stale at 3.6 mm: {err_plain} deg");
}

#[test]
fn a_touch_down_does_not_teach_the_offset_a_lagging_indentation() {
    // GIVEN a rolled touch-down: frames at 0.2 and 0.4 mm with both edges visible, while the
    // loop's indentation hint is already at 1.0 and 2.0 mm (the frames are older than the hint)
    let mut params = Params::paper();
    params.image.localizer = Localizer::Edges;
    let theta_low = 15f64.to_radians();
    let mut fp = FrameProcessor::new(&params);
    for (k, (frame_mm, hint_mm)) in [(0.2, 1.0), (0.4, 2.0)].into_iter().enumerate() {
        fp.set_indentation(Some(hint_mm * 1e-3));
        let sums = saturating_profile(theta_low, frame_mm * 1e-3);
        fp.process_profile(&ColumnProfile::from_sums(&sums).unwrap(), k as f64 * 0.1).unwrap();
    }
    // WHEN the indentation settles at 3.5 mm, where the image edge cuts the region
    fp.set_indentation(Some(0.0035));
    let sums = saturating_profile(theta_low, 0.0035);
    let m = fp.process_profile(&ColumnProfile::from_sums(&sums).unwrap(), 0.3).unwrap();
    // THEN the centre comes from the visible edge and the geometric half-width alone
    let err = (m.loc.unwrap().theta - theta_low).abs().to_degrees();
    assert!(err < 0.4, "{err} deg off: an offset learned from the lagging hint");
}
