//! The k-nearest selection of the potential contact point (S1) against a brute-force oracle:
//! every point's (squared distance, index) sorted, the first k taken. Same points, same
//! order, same bits, on random clouds, on exact grids (many equal distances), with duplicate
//! and non-finite points, with the previous answer offered first (the controller's hint), and
//! offered in slices by a sweep spread over calls (the controller's schedule).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use contactus_core::surface::{MAX_K, NearestHint, Surface, Sweep};
use contactus_core::types::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const CAP: usize = 1024;

/// The oracle: all finite distances sorted by (distance, index), the first `k`.
fn brute_force(points: &[[f64; 3]], c: &Vec3, k: usize) -> Vec<[f64; 3]> {
    let mut all: Vec<(f64, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| ((Vec3::from(*p) - c).norm_squared(), i))
        .filter(|(d, _)| d.is_finite())
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.iter().take(k.clamp(3, MAX_K)).map(|&(_, i)| points[i]).collect()
}

fn bits(ps: &[[f64; 3]]) -> Vec<[u64; 3]> {
    ps.iter().map(|p| p.map(f64::to_bits)).collect()
}

fn surface(points: &[[f64; 3]]) -> Surface<CAP> {
    let mut s = Surface::new();
    for p in points {
        s.push(*p).unwrap();
    }
    s
}

fn check(points: &[[f64; 3]], c: &Vec3, k: usize, what: &str) {
    let s = surface(points);
    let mut out = [[0.0; 3]; MAX_K];
    let n = s.nearest(c, k, &mut out);
    let expected = brute_force(points, c, k);
    assert_eq!(bits(&out[..n]), bits(&expected), "{what}: k = {k}, centre {c:?}");

    // The potential contact point is a function of the selected points in their order: the
    // same answer, bit for bit, from a surface holding only the oracle's points.
    let small = surface(&expected);
    let down = nalgebra::Rotation3::from_euler_angles(3.0, 0.1, 0.2).into_inner();
    let a = s.potential_contact(c, &down, k, 0.8);
    let b = small.potential_contact(c, &down, k, 0.8);
    let key = |p: Option<contactus_core::surface::PotentialContact>| {
        p.map(|p| {
            (p.theta.to_bits(), p.distance.to_bits(), p.o_p_pi.map(f64::to_bits), p.o_n_s.map(f64::to_bits))
        })
    };
    assert_eq!(key(a), key(b), "{what}: potential contact, k = {k}");
}

#[test]
fn the_nearest_points_are_the_brute_force_ones_in_the_same_order_on_random_clouds() {
    let mut r = ChaCha8Rng::seed_from_u64(13);
    for trial in 0..300 {
        let n = r.random_range(0..400);
        let points: Vec<[f64; 3]> = (0..n)
            .map(|_| [r.random_range(-0.1..0.1), r.random_range(-0.1..0.1), r.random_range(-0.01..0.01)])
            .collect();
        let c = Vec3::new(r.random_range(-0.15..0.15), r.random_range(-0.15..0.15), r.random_range(0.0..0.1));
        check(&points, &c, r.random_range(0..40), &format!("random cloud {trial}"));
    }
}

#[test]
fn equal_distances_keep_the_order_of_the_set_on_an_exact_grid() {
    // GIVEN a grid of exactly representable points and centres on grid nodes, cell centres and
    // edge midpoints: many neighbours at exactly the same distance, also at the k-th place.
    let points: Vec<[f64; 3]> =
        (0..31 * 31).map(|i| [f64::from(i % 31) * 0.25 - 4.0, f64::from(i / 31) * 0.25 - 4.0, 0.0]).collect();
    for (cx, cy) in [(0.0, 0.0), (0.125, 0.125), (0.125, 0.0), (-4.0, -4.0), (4.0, 0.5), (9.0, 9.0)] {
        for k in [3, 4, 5, 8, 9, 10, 12, 13, 20, 21, 25, 32] {
            check(&points, &Vec3::new(cx, cy, 0.5), k, "grid");
        }
    }
}

#[test]
fn duplicates_and_non_finite_points_are_handled_like_the_oracle() {
    let mut r = ChaCha8Rng::seed_from_u64(5);
    for trial in 0..100 {
        let mut points: Vec<[f64; 3]> = Vec::new();
        for _ in 0..r.random_range(0..120) {
            let p = match r.random_range(0..10) {
                0 => [f64::NAN, 0.0, 0.0],
                1 => [0.0, f64::INFINITY, 0.0],
                2 => [1e200, 1e200, 1e200], // finite, but its squared distance overflows
                3 if !points.is_empty() => points[r.random_range(0..points.len())],
                _ => [r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), 0.0],
            };
            points.push(p);
        }
        check(&points, &Vec3::new(0.1, -0.2, 0.3), r.random_range(3..=MAX_K), &format!("mixed {trial}"));
    }
}

#[test]
fn the_hint_changes_the_work_not_the_answer_along_a_moving_probe() {
    // GIVEN one hint carried along a path (as the controller does), and hints from another,
    // larger surface (indices past this set, other points)
    let mut r = ChaCha8Rng::seed_from_u64(21);
    let grid: Vec<[f64; 3]> =
        (0..31 * 31).map(|i| [f64::from(i % 31) * 0.25 - 4.0, f64::from(i / 31) * 0.25 - 4.0, 0.0]).collect();
    let cloud: Vec<[f64; 3]> = (0..300)
        .map(|_| [r.random_range(-4.0..4.0), r.random_range(-4.0..4.0), r.random_range(-0.1..0.1)])
        .collect();
    let (grid_s, cloud_s) = (surface(&grid), surface(&cloud));
    let mut out = [[0.0; 3]; MAX_K];
    for (points, s) in [(&grid, &grid_s), (&cloud, &cloud_s)] {
        let mut hint = NearestHint::default();
        let mut foreign = NearestHint::default();
        for step in 0..400 {
            let t = f64::from(step) * 0.02;
            // Steps on grid nodes and midpoints too (exact ties), jumps now and then.
            let c = if step % 50 == 0 {
                Vec3::new(r.random_range(-5.0..5.0), r.random_range(-5.0..5.0), 0.5)
            } else {
                Vec3::new(3.0 * (0.5 * t).sin(), (0.125 * f64::from(step % 16)) - 1.0, 0.25 + 0.1 * t.cos())
            };
            let k = 3 + step as usize % (MAX_K - 2);
            let expected = bits(&brute_force(points, &c, k));
            let n = s.nearest_hinted(&c, k, &mut out, &mut hint);
            assert_eq!(bits(&out[..n]), expected, "carried hint, step {step}");
            let _ = grid_s.nearest_hinted(&c, MAX_K, &mut [[0.0; 3]; MAX_K], &mut foreign);
            let n = s.nearest_hinted(&c, k, &mut out, &mut foreign.clone());
            assert_eq!(bits(&out[..n]), expected, "foreign hint, step {step}");
        }
    }
}

/// The potential contact point as the bits of its fields, to compare answers exactly.
type Key = Option<(u64, u64, [u64; 3], [u64; 3])>;

fn key(p: Option<contactus_core::surface::PotentialContact>) -> Key {
    p.map(|p| {
        (
            p.theta.to_bits(),
            p.distance.to_bits(),
            p.o_p_pi.map(f64::to_bits).into(),
            p.o_n_s.map(f64::to_bits).into(),
        )
    })
}

#[test]
fn a_sweep_in_slices_answers_the_brute_force_search_once_every_point_is_offered() {
    // GIVEN random clouds, a query fixed when the sweep begins, slices of random sizes and the
    // answer of another query carried as the hint
    let mut r = ChaCha8Rng::seed_from_u64(29);
    let down = nalgebra::Rotation3::from_euler_angles(3.0, 0.1, 0.2).into_inner();
    let mut hint = NearestHint::default();
    for trial in 0..300 {
        let n = r.random_range(3..500);
        let points: Vec<[f64; 3]> = (0..n)
            .map(|_| [r.random_range(-0.1..0.1), r.random_range(-0.1..0.1), r.random_range(-0.01..0.01)])
            .collect();
        let c =
            Vec3::new(r.random_range(-0.15..0.15), r.random_range(-0.15..0.15), r.random_range(0.01..0.1));
        let k = r.random_range(0..40);
        let s = surface(&points);
        let mut sweep = Sweep::default();
        // WHEN the sweep offers the set slice by slice
        s.sweep_begin(&mut sweep, &c, &down, k, 0.8, &hint);
        let slice = r.random_range(1..=n);
        let mut calls = 0;
        while !s.sweep_step(&mut sweep, slice) {
            calls += 1;
            assert!(calls <= n, "{trial}: the sweep did not end");
        }
        // THEN it took ceil(n / slice) slices, and its answer is the one from the oracle's
        // k points alone, bit for bit
        assert_eq!(calls + 1, n.div_ceil(slice), "{trial}: slices");
        let answer = s.sweep_finish(&mut sweep, &mut hint);
        let oracle = surface(&brute_force(&points, &c, k)).potential_contact(&c, &down, k, 0.8);
        assert_eq!(key(answer), key(oracle), "{trial}: n = {n}, k = {k}, slice = {slice}");
        assert!(answer.is_some(), "{trial}: a random cloud has a plane");
        assert!(!sweep.is_active());
    }
}

#[test]
fn a_sweep_over_points_farthest_first_stops_each_slice_at_its_insertion_budget_and_still_answers_the_brute_force_search()
 {
    // GIVEN random clouds sorted farthest first from the query, so that every point offered to
    // an unhinted sweep is inserted (the worst order), and random slice sizes and budgets
    let mut r = ChaCha8Rng::seed_from_u64(31);
    let down = nalgebra::Rotation3::from_euler_angles(3.0, 0.1, 0.2).into_inner();
    for trial in 0..200 {
        let n = r.random_range(3..600);
        let c = Vec3::new(r.random_range(-0.05..0.05), r.random_range(-0.05..0.05), 0.05);
        let mut points: Vec<[f64; 3]> = (0..n)
            .map(|_| [r.random_range(-0.1..0.1), r.random_range(-0.1..0.1), r.random_range(-0.01..0.01)])
            .collect();
        let d = |p: &[f64; 3]| (Vec3::from(*p) - c).norm_squared();
        points.sort_by(|a, b| d(b).total_cmp(&d(a)));
        let k = r.random_range(3..=MAX_K);
        let s = surface(&points);
        let mut sweep = Sweep::default();
        s.sweep_begin(&mut sweep, &c, &down, k, 0.8, &NearestHint::default());
        let slice = r.random_range(1..=n);
        let budget = r.random_range(1..=40);
        // WHEN the sweep offers the set slice by slice, each slice stopped after `budget`
        // insertions
        let mut calls = 1;
        while !s.sweep_step_bounded(&mut sweep, slice, budget) {
            calls += 1;
            assert!(calls <= n, "{trial}: the sweep did not end");
        }
        // THEN every slice but the last offered min(slice, budget) points exactly (each was
        // inserted), and the answer is the oracle's k points', bit for bit
        assert_eq!(calls, n.div_ceil(slice.min(budget)), "{trial}: slices");
        let answer = s.sweep_finish(&mut sweep, &mut NearestHint::default());
        let oracle = surface(&brute_force(&points, &c, k)).potential_contact(&c, &down, k, 0.8);
        assert_eq!(key(answer), key(oracle), "{trial}: n = {n}, k = {k}, slice = {slice}, budget = {budget}");
    }
}

#[test]
fn an_unfinished_or_unbegun_sweep_answers_nothing() {
    let points: Vec<[f64; 3]> =
        (0..100).map(|i| [f64::from(i % 10) * 0.01, f64::from(i / 10) * 0.01, 0.0]).collect();
    let s = surface(&points);
    let c = Vec3::new(0.05, 0.05, 0.05);
    let down = nalgebra::Rotation3::from_euler_angles(3.1, 0.0, 0.0).into_inner();
    let mut hint = NearestHint::default();
    // A sweep never begun answers nothing, and stepping it offers nothing.
    let mut sweep = Sweep::default();
    assert!(!s.sweep_step(&mut sweep, 1000));
    assert_eq!(s.sweep_finish(&mut sweep, &mut hint), None);
    // A sweep that has offered 99 of the 100 points answers nothing and is over.
    s.sweep_begin(&mut sweep, &c, &down, 10, 0.8, &hint);
    assert!(!s.sweep_step(&mut sweep, 99));
    assert_eq!(s.sweep_finish(&mut sweep, &mut hint), None);
    assert!(!sweep.is_active());
    // The same sweep with the last point offered answers the full search's point.
    s.sweep_begin(&mut sweep, &c, &down, 10, 0.8, &hint);
    assert!(!s.sweep_step(&mut sweep, 99));
    assert!(s.sweep_step(&mut sweep, 99));
    assert_eq!(key(s.sweep_finish(&mut sweep, &mut hint)), key(s.potential_contact(&c, &down, 10, 0.8)));
}
