//! The echo-onset localiser on frames whose coupled columns are known by construction: a
//! coupled block lit from the face, a wedge beside it lit from a depth growing with the
//! distance from the edge (the beam-spread case), a lens ring-down over the uncoupled lines'
//! first rows, speckle everywhere (a fixed-seed generator). The oracle is the construction.
//! Every storage order and pixel type gives the same region.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use contactus_core::config::Localizer;
use contactus_core::onset::{OnsetParams, coupled_region};
use contactus_core::{FrameProcessor, FrameView, Layout, Params};

const M: usize = 512;
const N: usize = 128;
/// Lines a boundary beside a dark line may lose (the three-line structure tensor sees the step).
const EROSION: i64 = 2;

/// xorshift64*: a fixed, dependency-free speckle source.
struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Row-major u8 frame: coupled `first..=last`; beside it, line `j` at distance `k` columns
/// from the edge is lit from row `rows_per_col * k` down; ring-down on uncoupled lines.
fn frame(first: usize, last: usize, rows_per_col: usize, ring: bool, seed: u64) -> Vec<u8> {
    let mut rng = Rng(seed);
    let mut px = vec![0u8; M * N];
    for m in 0..M {
        for j in 0..N {
            let k = if j < first { first - j } else { j.saturating_sub(last) };
            let speckle = 120.0 + 110.0 * rng.unit(); // 120..230
            let lit = m >= rows_per_col * k;
            let wedge_level = if k == 0 { 1.0 } else { 0.75 };
            let mut v = if lit { speckle * wedge_level } else { 3.0 * rng.unit() };
            if ring && k > 0 && m < 40 {
                // bright bands every 9 rows, decaying over 40 rows
                v = v.max(220.0 * (-(m as f64) / 15.0).exp() * if (m / 4) % 2 == 0 { 1.0 } else { 0.4 });
            }
            px[m * N + j] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    px
}

fn region(px: &[u8]) -> (usize, usize) {
    let view = FrameView::new(px, M, N, Layout::RowMajor).unwrap();
    let peak = view.profile().unwrap().peak();
    let r = coupled_region(&view, peak, &OnsetParams::of(&Params::paper().image)).unwrap();
    (r.first, r.last)
}

#[test]
fn the_coupled_block_is_found_beside_a_wedge_and_a_ring_down() {
    for (first, last, rows_per_col, ring) in
        [(30, 90, 10, false), (30, 90, 10, true), (0, 40, 8, true), (70, 127, 12, false), (50, 60, 20, true)]
    {
        let (f, l) = region(&frame(first, last, rows_per_col, ring, 7));
        // top = 5 % of 64 bands = 4 bands = 32 rows: wedge lines lit above row 32 count; a
        // boundary line beside a dark one carries the boundary's own vertical step, an oriented
        // structure, and may be taken for a reverberation with its neighbour (EROSION lines);
        // where a ring-down line meets a lit wedge line, the mixed texture may pass for
        // speckle (EROSION lines outwards)
        let slack = 32usize.div_ceil(rows_per_col) as i64 + if ring { EROSION } else { 0 };
        let (f, l, first, last) = (f as i64, l as i64, first as i64, last as i64);
        assert!(
            (-slack..=EROSION).contains(&(f - first)),
            "first {f} for {first} ({rows_per_col} rows/col, ring {ring})"
        );
        assert!(
            (-EROSION..=slack).contains(&(l - last)),
            "last {l} for {last} ({rows_per_col} rows/col, ring {ring})"
        );
    }
}

#[test]
fn the_parabola_drifts_on_the_same_frame_and_the_onset_does_not() {
    // one edge cut by the image: the wedge on the free side pulls the paper's fit outwards
    let px = frame(0, 40, 8, false, 3);
    let view = FrameView::new(&px, M, N, Layout::RowMajor).unwrap();
    let mut p = Params::paper();
    let paper = FrameProcessor::new(&p).process(&view, 0.0).unwrap().loc.unwrap().b;
    p.image.localizer = Localizer::Onset;
    let onset = FrameProcessor::new(&p).process(&view, 0.0).unwrap().loc.unwrap().b;
    assert!((onset - 20.0).abs() <= 2.5, "onset {onset}");
    assert!((paper - 20.0).abs() > (onset - 20.0).abs() + 3.0, "paper {paper}, onset {onset}");
}

#[test]
fn with_the_onset_localizer_a_ring_down_in_air_is_not_contact() {
    // air with a ring-down on every line: its column sums pass the paper's mu_c = 2000
    let air: Vec<u8> = (0..M * N).map(|i| if i / N < 40 { 200 } else { 1 }).collect();
    let view = FrameView::new(&air, M, N, Layout::RowMajor).unwrap();
    let mut p = Params::paper();
    let paper = FrameProcessor::new(&p).process(&view, 0.0).unwrap();
    assert!(paper.contact && paper.peak > 2000.0);
    p.image.localizer = Localizer::Onset;
    let mut fp = FrameProcessor::new(&p);
    let m = fp.process(&view, 0.0).unwrap();
    assert!(!m.contact && m.loc.is_none() && m.peak == paper.peak);
    // tissue after it: contact, and a non-finite time is still refused
    let px = frame(30, 90, 10, true, 5);
    let v = FrameView::new(&px, M, N, Layout::RowMajor).unwrap();
    assert!(fp.process(&v, 0.1).unwrap().contact);
    assert!(fp.process(&v, f64::NAN).is_err());
}

#[test]
fn lowest_moves_the_visible_edge_in_by_the_geometric_half_width() {
    // coupled region cut by column 0; with the loop's indentation known, the centre is the
    // visible (right) boundary minus acos(1 - d / r) in columns
    let px = frame(0, 40, 8, true, 9);
    let view = FrameView::new(&px, M, N, Layout::RowMajor).unwrap();
    let mut p = Params::paper();
    p.image.localizer = Localizer::Lowest;
    let region = coupled_region(&view, view.profile().unwrap().peak(), &OnsetParams::of(&p.image)).unwrap();
    assert_eq!(region.first, 0);
    let d = 0.001;
    let cols_per_rad = (N as f64 - 1.0) / 2.0 / (p.probe.span / 2.0);
    let half = (1.0 - d / p.probe.radius).acos() * cols_per_rad;
    let mut fp = FrameProcessor::new(&p);
    fp.set_indentation(Some(d));
    let b = fp.process(&view, 0.0).unwrap().loc.unwrap().b;
    assert!((b - (region.last as f64 + 0.5 - half)).abs() < 1e-9, "b {b}, region {region:?}, half {half}");
    // both edges in the image: the midpoint of the boundaries, as `onset`
    let px = frame(30, 90, 10, false, 9);
    let view = FrameView::new(&px, M, N, Layout::RowMajor).unwrap();
    let region = coupled_region(&view, view.profile().unwrap().peak(), &OnsetParams::of(&p.image)).unwrap();
    let b = FrameProcessor::new(&p).process(&view, 0.0).unwrap().loc.unwrap().b;
    assert!((b - region.centre()).abs() < 1e-12);
}

#[test]
fn every_layout_and_pixel_type_gives_the_same_region() {
    let px = frame(20, 100, 10, true, 11);
    let expected = region(&px);
    let scan: Vec<u8> =
        (0..N).flat_map(|j| (0..M).map(move |m| (m, j))).map(|(m, j)| px[m * N + j]).collect();
    let wide: Vec<u16> = px.iter().map(|&v| u16::from(v) * 256).collect();
    let float: Vec<f32> = px.iter().map(|&v| f32::from(v) / 255.0).collect();
    let p = OnsetParams::of(&Params::paper().image);
    let of = |r: contactus_core::onset::Coupled| (r.first, r.last);
    let v = FrameView::new(&scan, M, N, Layout::ScanLineMajor).unwrap();
    assert_eq!(of(coupled_region(&v, v.profile().unwrap().peak(), &p).unwrap()), expected);
    let v = FrameView::new(&wide, M, N, Layout::RowMajor).unwrap();
    assert_eq!(of(coupled_region(&v, v.profile().unwrap().peak(), &p).unwrap()), expected);
    let v = FrameView::new(&float, M, N, Layout::RowMajor).unwrap();
    assert_eq!(of(coupled_region(&v, v.profile().unwrap().peak(), &p).unwrap()), expected);
}

#[test]
fn no_signal_is_an_error_and_a_ring_down_alone_is_not_contact() {
    let p = OnsetParams::of(&Params::paper().image);
    let black = vec![0u8; M * N];
    let v = FrameView::new(&black, M, N, Layout::RowMajor).unwrap();
    assert!(coupled_region(&v, 0.0, &p).is_err());
    assert!(coupled_region(&v, f64::NAN, &p).is_err());
    // air with a ring-down on every line: bright first rows, nothing after
    let air: Vec<u8> = (0..M * N).map(|i| if i / N < 40 { 200 } else { 1 }).collect();
    let v = FrameView::new(&air, M, N, Layout::RowMajor).unwrap();
    assert!(coupled_region(&v, v.profile().unwrap().peak(), &p).is_err());
    // a tiny frame (fewer rows than bands) still works
    let tiny: Vec<u8> = (0..8 * 16).map(|i| if (4..12).contains(&(i % 16)) { 200 } else { 0 }).collect();
    let v = FrameView::new(&tiny, 8, 16, Layout::RowMajor).unwrap();
    let r = coupled_region(&v, v.profile().unwrap().peak(), &p).unwrap();
    assert_eq!((r.first, r.last), (4, 11));
}

#[test]
fn a_region_one_dark_line_short_of_the_border_counts_as_cut() {
    // GIVEN a coupled region from line 1 (line 0 dark: the outermost element sees least), the
    // loop's indentation known and steady over two frames
    let mut p = Params::paper();
    p.image.localizer = Localizer::Lowest;
    let px = frame(1, 40, 60, false, 5);
    let view = FrameView::new(&px, M, N, Layout::RowMajor).unwrap();
    let region = coupled_region(&view, view.profile().unwrap().peak(), &OnsetParams::of(&p.image)).unwrap();
    assert!((1..=1 + EROSION as usize).contains(&region.first), "the construction: {region:?}");
    assert!(region.first <= contactus_core::measurement::CUT_MARGIN, "within the cut margin: {region:?}");
    let d = 0.001;
    let cols_per_rad = (N as f64 - 1.0) / 2.0 / (p.probe.span / 2.0);
    let half = (1.0 - d / p.probe.radius).acos() * cols_per_rad;
    let mut fp = FrameProcessor::new(&p);
    fp.set_indentation(Some(d));
    for t in [0.0, 0.1] {
        // THEN the centre is the visible boundary moved in by the geometric half-width, not the
        // midpoint of a region taken as whole (which would also teach the offset a width the
        // image never showed)
        let b = fp.process(&view, t).unwrap().loc.unwrap().b;
        assert!((b - (region.last as f64 + 0.5 - half)).abs() < 1e-9, "t {t}: b {b}, region {region:?}");
    }
}

/// A frame in dB relative to the display's reference: Rayleigh speckle (amplitude from two
/// Gaussian quadratures) at `tissue_db` on lines `first..=last`, at `noise_db` elsewhere.
fn db_frame(first: usize, last: usize, tissue_db: f64, noise_db: f64, seed: u64) -> Vec<f64> {
    let mut rng = Rng(seed);
    let mut gauss = || {
        // Box-Muller
        let (u, v) = (rng.unit().max(1e-12), rng.unit());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    };
    (0..M * N)
        .map(|i| {
            let j = i % N;
            let level = if (first..=last).contains(&j) { tissue_db } else { noise_db };
            let amp = (gauss().powi(2) + gauss().powi(2)).sqrt() / 2f64.sqrt();
            level + 20.0 * amp.max(1e-12).log10()
        })
        .collect()
}

/// A scanner's display: `grey = (dB + gain + DR) / DR * 255`, clipped to 0..=255.
fn display(db: &[f64], dr: f64, gain: f64) -> Vec<u8> {
    db.iter().map(|&x| ((x + gain + dr) / dr * 255.0).round().clamp(0.0, 255.0) as u8).collect()
}

#[test]
fn the_region_is_the_same_under_every_gain_and_dynamic_range() {
    // GIVEN one echo field (tissue 10 dB below the display's reference on lines 30..=90,
    // electronic noise 75 dB below elsewhere)
    let db = db_frame(30, 90, -10.0, -75.0, 21);
    // WHEN it is displayed at dynamic ranges of 40–80 dB and gains of -9..+9 dB
    for dr in [40.0, 50.0, 60.0, 70.0, 80.0] {
        for gain in [-9.0, -3.0, 0.0, 3.0, 9.0] {
            // THEN the coupled region is the construction's (the boundary lines may be lost
            // to the step's own texture)
            let (f, l) = region(&display(&db, dr, gain));
            assert!((30..=30 + EROSION as usize).contains(&f), "first {f} at {dr} dB, {gain:+} dB");
            assert!((90 - EROSION as usize..=90).contains(&l), "last {l} at {dr} dB, {gain:+} dB");
        }
    }
}

#[test]
fn noise_alone_is_not_contact_at_any_display() {
    // air: every line is electronic noise, 75 dB below the reference; at 80 dB dynamic range
    // and +9 dB gain it is displayed 14 dB above black, as grey speckle
    let db = db_frame(0, 0, -75.0, -75.0, 5);
    let p = OnsetParams::of(&Params::paper().image);
    for (dr, gain) in [(40.0, 0.0), (60.0, 9.0), (80.0, 0.0), (80.0, 6.0), (80.0, 9.0)] {
        let px = display(&db, dr, gain);
        let view = FrameView::new(&px, M, N, Layout::RowMajor).unwrap();
        let peak = view.profile().unwrap().peak();
        assert!(coupled_region(&view, peak, &p).is_err(), "noise read as contact at {dr} dB, {gain:+} dB");
    }
}
