//! Column profile (P1) against a naive double loop for every pixel type and layout, and the
//! contact state machine (P2) with and without hysteresis and debounce.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::config::Params;
use contactus_core::contact::ContactDetector;
use contactus_core::frame::{ColumnProfile, FrameView, Layout, MAX_COLUMNS};
use contactus_core::{Error, FrameProcessor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn naive(pixels: &[f64], rows: usize, cols: usize, layout: Layout) -> Vec<f64> {
    (0..cols)
        .map(|j| {
            (0..rows)
                .map(|m| match layout {
                    Layout::RowMajor => pixels[m * cols + j],
                    Layout::ScanLineMajor => pixels[j * rows + m],
                })
                .sum()
        })
        .collect()
}

#[test]
fn profile_equals_the_naive_sum_for_every_type_and_layout() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..60 {
        let rows = r.random_range(1..700);
        let cols = r.random_range(1..=MAX_COLUMNS);
        for layout in [Layout::RowMajor, Layout::ScanLineMajor] {
            let a: Vec<u8> = (0..rows * cols).map(|_| r.random()).collect();
            let b: Vec<u16> = (0..rows * cols).map(|_| r.random()).collect();
            let c: Vec<f32> = (0..rows * cols).map(|_| r.random_range(-10.0..1000.0)).collect();
            let pa = FrameView::new(&a, rows, cols, layout).unwrap().profile().unwrap();
            let pb = FrameView::new(&b, rows, cols, layout).unwrap().profile().unwrap();
            let pc = FrameView::new(&c, rows, cols, layout).unwrap().profile().unwrap();
            let fa: Vec<f64> = a.iter().map(|&v| v as f64).collect();
            let fb: Vec<f64> = b.iter().map(|&v| v as f64).collect();
            let fc: Vec<f64> = c.iter().map(|&v| v as f64).collect();
            assert_eq!(pa.sums(), naive(&fa, rows, cols, layout).as_slice(), "u8 exact");
            assert_eq!(pb.sums(), naive(&fb, rows, cols, layout).as_slice(), "u16 exact");
            for (x, y) in pc.sums().iter().zip(naive(&fc, rows, cols, layout)) {
                assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0));
            }
        }
    }
}

#[test]
fn u8_row_major_sums_are_exact_for_extreme_pixels_across_row_blocks() {
    // GIVEN frames of saturated and alternating pixels (the paired-word sums wrap modulo 2^16
    // many times) whose rows straddle the 257-row blocks, in widths that are whole strips,
    // strips plus a tail, and a tail alone;
    // THEN every column sum equals the naive one exactly.
    for rows in [1, 256, 257, 258, 514, 515, 1000] {
        for cols in [1, 63, 64, 65, 128, 130, 200, 256] {
            let patterns: [&dyn Fn(usize, usize) -> u8; 4] = [
                &|_, _| 255,
                &|m, j| if (m + j) % 2 == 0 { 255 } else { 0 },
                &|_, j| if j % 2 == 1 { 255 } else { 1 },
                &|m, j| ((m * 7 + j * 13) % 256) as u8,
            ];
            for pattern in patterns {
                let data: Vec<u8> = (0..rows * cols).map(|i| pattern(i / cols, i % cols)).collect();
                let p = FrameView::new(&data, rows, cols, Layout::RowMajor).unwrap().profile().unwrap();
                let f: Vec<f64> = data.iter().map(|&v| f64::from(v)).collect();
                assert_eq!(p.sums(), naive(&f, rows, cols, Layout::RowMajor).as_slice(), "{rows}x{cols}");
            }
        }
    }
}

#[test]
fn integer_sums_stay_exact_past_the_u32_block_size() {
    // 70,000 rows of 65535 exceed u32 (4.59e9 > 4.29e9): the u64 flush must keep it exact.
    let rows = 70_000;
    let data = vec![u16::MAX; rows * 2];
    for layout in [Layout::RowMajor, Layout::ScanLineMajor] {
        let p = FrameView::new(&data, rows, 2, layout).unwrap().profile().unwrap();
        assert_eq!(p.sums(), &[65535.0 * rows as f64; 2]);
    }
}

#[test]
fn bad_frames_are_errors() {
    let nan = [1.0f32, f32::NAN, 2.0, 3.0];
    assert_eq!(FrameView::new(&nan, 2, 2, Layout::RowMajor).unwrap().profile(), Err(Error::NonFinitePixel));
    let inf = [f32::INFINITY, f32::NEG_INFINITY, 2.0, 3.0];
    assert_eq!(
        FrameView::new(&inf, 1, 4, Layout::ScanLineMajor).unwrap().profile(),
        Err(Error::NonFinitePixel)
    );
    assert_eq!(FrameView::new(&[0u8; 5], 2, 2, Layout::RowMajor).err(), Some(Error::SizeMismatch));
    assert_eq!(FrameView::<u8>::new(&[], 0, 2, Layout::RowMajor).err(), Some(Error::EmptyFrame));
    let wide = vec![0u8; MAX_COLUMNS + 1];
    assert_eq!(
        FrameView::new(&wide, 1, MAX_COLUMNS + 1, Layout::RowMajor).err(),
        Some(Error::TooManyColumns)
    );
    assert_eq!(FrameView::new(&[0u8; 4], usize::MAX, 2, Layout::RowMajor).err(), Some(Error::SizeMismatch));
    assert_eq!(ColumnProfile::from_sums(&[1.0, f64::NAN]).err(), Some(Error::NonFinite));
}

#[test]
fn paper_contact_state_is_the_strict_single_threshold() {
    let p = Params::paper().image;
    let mut d = ContactDetector::new();
    assert!(!d.update(2000.0, &p), "A_c = mu_c is not contact");
    assert!(d.update(2000.0001, &p));
    assert!(!d.update(2000.0, &p));
    assert!(!d.update(f64::NAN, &p));
}

#[test]
fn hysteresis_and_debounce_delay_switching() {
    let mut p = Params::paper().image;
    p.mu_leave = 1000.0;
    p.debounce = 2;
    let mut d = ContactDetector::new();
    let seq = [3000.0, 3000.0, 3000.0, 1500.0, 900.0, 900.0, 3000.0, 900.0, 900.0];
    let states: Vec<bool> = seq.iter().map(|&a| d.update(a, &p)).collect();
    assert_eq!(states, [false, false, true, true, true, true, true, true, true]);
    // 1500 is between the thresholds: stays in contact; leaving needs 3 frames <= 1000; an
    // interrupted run restarts the count.
    let mut d = ContactDetector::new();
    let seq = [3000.0, 3000.0, 3000.0, 900.0, 900.0, 3000.0, 900.0, 900.0, 900.0];
    let states: Vec<bool> = seq.iter().map(|&a| d.update(a, &p)).collect();
    assert_eq!(states, [false, false, true, true, true, true, true, true, false]);
}

#[test]
fn a_rejected_frame_leaves_the_contact_state_unchanged() {
    let params = Params::paper();
    let mut fp = FrameProcessor::new(&params);
    let bright = vec![100.0f32; 64 * 32];
    let v = FrameView::new(&bright, 64, 32, Layout::RowMajor).unwrap();
    assert!(fp.process(&v, 0.0).unwrap().contact);
    let mut bad = bright.clone();
    bad[5] = f32::NAN;
    let v = FrameView::new(&bad, 64, 32, Layout::RowMajor).unwrap();
    assert_eq!(fp.process(&v, 0.1), Err(Error::NonFinitePixel));
    assert!(fp.in_contact());
}
