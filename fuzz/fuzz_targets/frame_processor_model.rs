//! The model of the `frame_processor` fuzz target (`frame_processor.rs`), shared with the
//! regression test that replays the committed inputs of `fuzz/corpus/frame_processor/` through
//! it on a normal `cargo test` (`tests/tests/suite/fuzz_corpus.rs`): a stale model fails there, not only
//! under libFuzzer.
//!
//! The parameters are `Params::paper()` or a variant the input picks; the contact-state model
//! follows the localiser of those parameters (`image.localizer`), whichever the default is: the
//! onset-based localisers (`onset`, `lowest`) gate P2 by the frame's coupled region
//! (`contactus_core::onset::coupled_region`), the others do not.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

use arbitrary::{Result, Unstructured};
use contactus_core::config::{Localizer, ParamId};
use contactus_core::error::Error;
use contactus_core::frame::{MAX_COLUMNS, Pixel};
use contactus_core::onset::{OnsetParams, coupled_region};
use contactus_core::{FrameProcessor, FrameView, Layout, Params};

fn params(u: &mut Unstructured<'_>) -> Result<Params> {
    let mut p = Params::paper();
    if !u.arbitrary::<bool>()? {
        return Ok(p);
    }
    let i = &mut p.image;
    i.localizer = *u.choose(&[Localizer::Parabola, Localizer::Edges, Localizer::Onset, Localizer::Lowest])?;
    i.direction = if u.arbitrary()? { -1.0 } else { 1.0 };
    i.debounce = u.int_in_range(0..=3)?;
    let any_mu = f64::from(u.arbitrary::<u32>()?);
    i.mu_c = *u.choose(&[2000.0, 0.0, 10.0, 1e5, any_mu])?;
    i.mu_leave = i.mu_c * f64::from(u.int_in_range(0..=255u8)?) / 255.0;
    i.valid_fraction = f64::from(u.int_in_range(0..=99u8)?) / 100.0;
    i.width_divisor = *u.choose(&[1.25, 0.1, 1.0, 2.0, 100.0])?;
    i.edge_fraction = f64::from(u.int_in_range(1..=99u8)?) / 100.0;
    i.edge_half_width = f64::from(u.int_in_range(0..=320u16)?) / 100.0;
    i.edge_learn_rate = *u.choose(&[0.3, 0.001, 1.0])?;
    i.onset_contrast_db = f64::from(u.int_in_range(1..=120u8)?);
    i.onset_coherence = f64::from(u.int_in_range(1..=100u8)?) / 100.0;
    i.onset_top = f64::from(u.int_in_range(0..=100u8)?) / 100.0;
    i.onset_run = f64::from(u.int_in_range(0..=100u8)?) / 100.0;
    // The declared bounds' edges.
    let (span, radius) = (ParamId::ProbeSpan.spec().bounds(0), ParamId::ProbeRadius.spec().bounds(0));
    p.probe.span = *u.choose(&[p.probe.span, span.0, span.1])?;
    p.probe.radius = *u.choose(&[p.probe.radius, radius.0, radius.1])?;
    Ok(if p.validate().is_ok() { p } else { Params::paper() })
}

/// `n` pixels from the input, repeating what is left when it runs short.
fn pixels<T: Copy + Default>(
    u: &mut Unstructured<'_>,
    n: usize,
    size: usize,
    f: impl Fn(&[u8]) -> T,
) -> Vec<T> {
    let take = u.len().min(n * size) / size * size;
    let bytes = u.bytes(take).unwrap_or(&[]);
    let have: Vec<T> = bytes.chunks_exact(size).map(&f).collect();
    if have.is_empty() {
        return vec![T::default(); n];
    }
    have.iter().copied().cycle().take(n).collect()
}

/// Brute-force column sums in f64 and the sums of |pixel| (for the f32 tolerance).
fn oracle(data: &[f64], rows: usize, cols: usize, layout: Layout) -> (Vec<f64>, Vec<f64>) {
    let mut sums = vec![0.0; cols];
    let mut abs = vec![0.0; cols];
    for r in 0..rows {
        for c in 0..cols {
            let v = match layout {
                Layout::RowMajor => data[r * cols + c],
                Layout::ScanLineMajor => data[c * rows + r],
            };
            sums[c] += v;
            abs[c] += v.abs();
        }
    }
    (sums, abs)
}

struct Model {
    state: bool,
    disagree: u32,
    seq: u32,
    synced: bool,
}

#[allow(clippy::too_many_arguments)]
fn run<P: Pixel>(
    fp: &mut FrameProcessor,
    model: &mut Model,
    p: &Params,
    data: &[P],
    as_f64: &[f64],
    exact: bool,
    rows: usize,
    cols: usize,
    layout: Layout,
    t: f64,
) {
    let view = match FrameView::new(data, rows, cols, layout) {
        Ok(v) => v,
        Err(e) => {
            let bad = rows == 0 || cols == 0 || cols > MAX_COLUMNS || data.len() != rows * cols;
            assert!(bad, "{cols}x{rows} of {} pixels refused: {e:?}", data.len());
            return;
        }
    };
    assert!(rows >= 1 && (1..=MAX_COLUMNS).contains(&cols) && data.len() == rows * cols);
    let finite_pixels = as_f64.iter().all(|v| v.is_finite());
    let before = fp.in_contact();
    match fp.process(&view, t) {
        Err(e) => {
            if !finite_pixels {
                assert_eq!(e, Error::NonFinitePixel);
            } else {
                assert!(!t.is_finite(), "finite frame at finite t refused: {e:?}");
                assert_eq!(e, Error::NonFinite);
            }
            assert_eq!(fp.in_contact(), before, "a rejected frame changed the contact state");
        }
        Ok(m) => {
            assert!(finite_pixels && t.is_finite(), "accepted a non-finite frame or time");
            assert_eq!(m.t.to_bits(), t.to_bits());
            assert_eq!(m.seq, model.seq);
            model.seq = model.seq.wrapping_add(1);
            assert!(m.peak.is_finite(), "peak {}", m.peak);
            let (sums, abs) = oracle(as_f64, rows, cols, layout);
            let peak = sums.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if exact {
                assert_eq!(m.peak, peak);
            } else {
                let scale = abs.iter().copied().fold(0.0, f64::max);
                assert!((m.peak - peak).abs() <= 1e-12 * scale + 1e-300, "peak {} vs {peak}", m.peak);
            }
            // P2 with hysteresis and debounce, as documented in `contact`, on the peak as the
            // configured localiser gates it (`FrameProcessor::process`): with `onset` or
            // `lowest` a frame without a coupled region counts as a peak of 0.
            let i = &p.image;
            let gated = matches!(i.localizer, Localizer::Onset | Localizer::Lowest);
            let a_c = if !gated || coupled_region(&view, m.peak, &OnsetParams::of(i)).is_ok() {
                m.peak
            } else {
                0.0
            };
            let raw = if model.state { a_c > i.mu_leave } else { a_c > i.mu_c };
            if raw == model.state {
                model.disagree = 0;
            } else {
                model.disagree += 1;
                if model.disagree > i.debounce {
                    model.state = raw;
                    model.disagree = 0;
                }
            }
            // After an f32 frame (peak known within a tolerance only) the model may drift.
            model.synced &= exact;
            if model.synced {
                assert_eq!(m.contact, model.state, "contact state");
            }
            assert_eq!(fp.in_contact(), m.contact);
            if let Some(loc) = m.loc {
                assert!(m.contact, "a localisation out of contact");
                assert!(loc.a.is_finite() && loc.b.is_finite() && loc.residual.is_finite(), "{loc:?}");
                let half = 0.5 * p.probe.span;
                assert!(
                    loc.theta.is_finite() && loc.theta.abs() <= half * (1.0 + 1e-12),
                    "theta {} span {}",
                    loc.theta,
                    p.probe.span
                );
                assert!(usize::from(loc.valid) <= cols);
            }
        }
    }
}

/// One input: the parameters, then up to 12 frames with their times and hints.
///
/// # Errors
/// Only when the input runs out (`arbitrary`).
pub fn body(u: &mut Unstructured<'_>) -> Result<()> {
    let p = params(u)?;
    let mut fp = FrameProcessor::new(&p);
    let mut model = Model { state: false, disagree: 0, seq: 0, synced: true };
    let mut t = 0.0f64;
    for _ in 0..12 {
        if u.is_empty() {
            break;
        }
        let kind: u8 = u.int_in_range(0..=2)?;
        let rows = usize::from(u.int_in_range(0..=512u16)?);
        let cols = usize::from(u.int_in_range(0..=(MAX_COLUMNS as u16 + 4))?);
        let layout = if u.arbitrary()? { Layout::ScanLineMajor } else { Layout::RowMajor };
        t = match u.int_in_range(0..=3u8)? {
            0 | 1 => t + 0.11,
            2 => t - f64::from(u.arbitrary::<u8>()?) * 0.01,
            _ => u.arbitrary()?,
        };
        if u.arbitrary()? {
            fp.set_indentation(Some(u.arbitrary()?));
        }
        // Sometimes one pixel too few or too many.
        let n = match u.int_in_range(0..=7u8)? {
            0 => (rows * cols).saturating_sub(1),
            1 => rows * cols + 1,
            _ => rows * cols,
        };
        match kind {
            0 => {
                let d = pixels(u, n, 1, |b| b[0]);
                let f: Vec<f64> = d.iter().map(|&v| f64::from(v)).collect();
                run(&mut fp, &mut model, &p, &d, &f, true, rows, cols, layout, t);
            }
            1 => {
                let d = pixels(u, n, 2, |b| u16::from_le_bytes([b[0], b[1]]));
                let f: Vec<f64> = d.iter().map(|&v| f64::from(v)).collect();
                run(&mut fp, &mut model, &p, &d, &f, true, rows, cols, layout, t);
            }
            _ => {
                let d = pixels(u, n, 4, |b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
                let f: Vec<f64> = d.iter().map(|&v| f64::from(v)).collect();
                run(&mut fp, &mut model, &p, &d, &f, false, rows, cols, layout, t);
            }
        }
    }
    Ok(())
}

/// Runs one fuzz input through [`body`]; a broken rule panics.
pub fn check(data: &[u8]) {
    let _ = body(&mut Unstructured::new(data));
}
