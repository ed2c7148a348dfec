//! Criterion benches of the real-time paths: the frame pipeline (P1–P2, L1–L5) per pixel type
//! and layout, the fit (L4) alone, the impedance law (C1–C8) alone and the full 1 kHz
//! `Controller::step`. Everything goes through the core's public API; the inputs come from
//! `contactus_lab::bench_inputs`, as for `contactus bench` (robot states on the simulator's
//! FR3 model).
//!
//! Inputs vary from call to call (pre-generated sets cycled, `black_box`), so no work can be
//! hoisted out of the loop. Run (short, on a shared machine):
//!
//! ```text
//! cargo bench -p contactus-lab --bench pipeline -- --warm-up-time 1 --measurement-time 3
//! ```
//!
//! See `docs/performance.md` for the numbers and what they mean.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use std::hint::black_box;

use contactus_core::controller::{MeasurementQueue, Reference, RobotInput};
use contactus_core::fit::{FitParams, fit_parabola};
use contactus_core::law::{Gains, impedance};
use contactus_core::tare::Tare;
use contactus_core::types::{Vec3, Vec6};
use contactus_core::{Controller, FrameProcessor, FrameView, Layout, Params};
use contactus_lab::bench_inputs::{self, COLS, GenPixel, LawCase, ROWS, RobotSim};
use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::Rng as _;

/// Distinct frames cycled by the in-cache benches (at most 1 MiB in all, inside L2).
const HOT_FRAMES: usize = 4;
/// MiB of distinct u8 frames cycled by the cold bench: each frame is touched once per pass
/// over this many bytes, far past L2 (2 MiB per core here). The VM reports a 480 MiB L3, but a
/// 1 GiB pool measures the same as 64 MiB on this machine, so 64 MiB is the default. Override
/// with `CONTACTUS_COLD_MIB`.
const COLD_MIB_DEFAULT: usize = 64;

fn layout_name(l: Layout) -> &'static str {
    match l {
        Layout::RowMajor => "row",
        Layout::ScanLineMajor => "scanline",
    }
}

fn bench_frames_of<P: GenPixel>(c: &mut Criterion, type_name: &str) {
    let params = Params::paper();
    let mut group = c.benchmark_group("frame_512x128");
    group.throughput(Throughput::Bytes((ROWS * COLS * size_of::<P>()) as u64));
    for layout in [Layout::RowMajor, Layout::ScanLineMajor] {
        let mut r = bench_inputs::rng(1);
        let frames: Vec<Vec<P>> = (0..HOT_FRAMES).map(|_| bench_inputs::frame::<P>(&mut r, layout)).collect();
        let views: Vec<FrameView<'_, P>> =
            frames.iter().map(|f| FrameView::new(f, ROWS, COLS, layout).expect("frame")).collect();
        let mut fp = FrameProcessor::new(&params);
        // Every frame is in contact, so each timed call runs the fit and the angle mapping.
        for v in &views {
            assert!(fp.process(v, 0.0).expect("process").loc.is_some(), "a bench frame is not in contact");
        }
        let mut k = 0usize;
        group.bench_function(BenchmarkId::new(type_name, layout_name(layout)), |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let view = &views[k % views.len()];
                fp.process(black_box(view), black_box(k as f64 * 0.11)).expect("process")
            });
        });
    }
    group.finish();
}

/// The column sum (P1) alone, the read floor of the pipeline.
fn bench_profile(c: &mut Criterion) {
    let mut group = c.benchmark_group("profile_512x128");
    group.throughput(Throughput::Bytes((ROWS * COLS) as u64));
    for layout in [Layout::RowMajor, Layout::ScanLineMajor] {
        let mut r = bench_inputs::rng(1);
        let frames: Vec<Vec<u8>> =
            (0..HOT_FRAMES).map(|_| bench_inputs::frame::<u8>(&mut r, layout)).collect();
        let views: Vec<FrameView<'_, u8>> =
            frames.iter().map(|f| FrameView::new(f, ROWS, COLS, layout).expect("frame")).collect();
        let mut k = 0usize;
        group.bench_function(BenchmarkId::new("u8", layout_name(layout)), |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                black_box(&views[k % views.len()]).profile().expect("profile")
            });
        });
    }
    group.finish();
}

fn bench_frames(c: &mut Criterion) {
    bench_frames_of::<u8>(c, "u8");
    bench_frames_of::<u16>(c, "u16");
    bench_frames_of::<f32>(c, "f32");
}

fn bench_frame_cold(c: &mut Criterion) {
    let mib =
        std::env::var("CONTACTUS_COLD_MIB").ok().and_then(|v| v.parse().ok()).unwrap_or(COLD_MIB_DEFAULT);
    let count = ((mib << 20) / (ROWS * COLS)).max(2);
    let params = Params::paper();
    let mut fp = FrameProcessor::new(&params);
    // Built on first use, so a filtered-out run does not allocate the pool.
    let mut pool: Option<Vec<Vec<u8>>> = None;
    let mut k = 0usize;
    let mut group = c.benchmark_group("frame_512x128_cold");
    group.throughput(Throughput::Bytes((ROWS * COLS) as u64));
    group.bench_function(BenchmarkId::new("u8", format!("row_{mib}MiB")), |b| {
        let frames = pool.get_or_insert_with(|| {
            let frames = bench_inputs::frame_pool_u8(&mut bench_inputs::rng(2), count);
            for f in frames.iter().take(8) {
                let v = FrameView::new(f, ROWS, COLS, Layout::RowMajor).expect("frame");
                assert!(
                    fp.process(&v, 0.0).expect("process").loc.is_some(),
                    "a bench frame is not in contact"
                );
            }
            frames
        });
        b.iter(|| {
            k = k.wrapping_add(1);
            let view = FrameView::new(&frames[k % count], ROWS, COLS, Layout::RowMajor).expect("frame");
            fp.process(black_box(&view), black_box(k as f64 * 0.11)).expect("process")
        });
    });
    group.finish();
}

fn bench_fit(c: &mut Criterion) {
    let mut r = bench_inputs::rng(3);
    let profiles: Vec<Vec<f64>> = (0..64)
        .map(|_| {
            let f = bench_inputs::frame::<u8>(&mut r, Layout::RowMajor);
            let view = FrameView::new(&f, ROWS, COLS, Layout::RowMajor).expect("frame");
            view.profile().expect("profile").sums().to_vec()
        })
        .collect();
    let image = Params::paper().image;
    let fit_params = FitParams { valid_fraction: image.valid_fraction, width_divisor: image.width_divisor };
    let mut k = 0usize;
    c.bench_function("fit/128", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            fit_parabola(black_box(&profiles[k % profiles.len()]), black_box(fit_params)).expect("fit")
        });
    });
}

fn bench_law(c: &mut Criterion) {
    let params = Params::paper();
    let gains = Gains::new(&params.law);
    let mut r = bench_inputs::rng(4);
    let sim = RobotSim::random(&mut r).expect("FR3 model");
    let cases: Vec<LawCase> =
        (0..1024).map(|i| LawCase::random(&mut r, &sim, &params, i as f64 * 0.0137, i % 2 == 0)).collect();
    // "full" is what `step` runs (C1–C8 and the null-space posture term); "c1_c8" drops
    // the null-space term (k_null = 0), the scope of the C++/Eigen reference.
    let no_null = Gains { k_null: 0.0, ..gains };
    for (name, gains) in [("law/full", gains), ("law/c1_c8", no_null)] {
        let mut k = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let x = &cases[k % cases.len()];
                impedance(black_box(&gains), black_box(&x.input()))
            });
        });
    }
}

/// `step_draining` at 1 kHz with a ~9 Hz measurement stream through the queue, over a
/// pre-generated set of robot states; `surface` points for the potential contact point.
fn bench_step_with(c: &mut Criterion, name: &str, surface: usize) {
    let params = Params::paper();
    let mut ctrl: Box<Controller<1024>> = Box::new(Controller::new(&params).expect("params"));
    let mut r = bench_inputs::rng(5);
    let sim = RobotSim::random(&mut r).expect("FR3 model");
    // A gently curved phantom a little below the probe at the ready posture.
    let (p0, r0) = sim.ready_pose();
    let below = p0 + r0 * Vec3::new(0.0, 0.0, params.probe.radius + 0.01);
    for p in bench_inputs::surface_points(&mut r, surface, &below) {
        ctrl.surface_mut().push(p).expect("surface capacity");
    }
    // Pressing and hovering wrenches alternate; the tare sees both.
    let mut inputs: Vec<(RobotInput, Reference)> = (0..1024)
        .map(|i| {
            let t = i as f64 * 1e-3;
            let input = sim.input(&mut r, t, i % 2 == 0);
            let reference = RobotSim::reference(&mut r, &input);
            (input, reference)
        })
        .collect();
    let measurements: Vec<_> = (0..4096u32).map(|k| bench_inputs::measurement(&mut r, k, 0.0)).collect();
    let mut queue = MeasurementQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut cycle = 0u64;
    c.bench_function(name, |b| {
        b.iter(|| {
            cycle += 1;
            let t = cycle as f64 * 1e-3;
            if cycle.is_multiple_of(111) {
                let k = (cycle / 111) as usize;
                let mut m = measurements[k % measurements.len()];
                m.t = t;
                let _ = producer.enqueue(m);
            }
            let slot = &mut inputs[(cycle % 1024) as usize];
            slot.0.t = t;
            let (input, reference) = &*slot;
            ctrl.step_draining(&mut consumer, black_box(input), black_box(reference))
        });
    });
    assert!(ctrl.fault().is_none(), "the generated inputs tripped the safety layer: {:?}", ctrl.fault());
}

/// The tare's contact-onset cycle, the one heavier cycle of `step`: a pass over the buffered
/// samples (window 1000, discard 400: 600 samples averaged). Every other cycle is O(1).
fn bench_tare_onset(c: &mut Criterion) {
    let params = Params::paper().tare;
    let mut r = bench_inputs::rng(6);
    let mut full = Tare::new(&params);
    for i in 0..params.window {
        let w = Vec6::from_fn(|_, _| r.random_range(-1.0..1.0));
        full.update(&params, &w, false, i as f64 * 1e-3);
    }
    let touch = Vec6::new(0.0, 0.0, -5.0, 0.0, 0.0, 0.0);
    c.bench_function("tare/onset_600_of_1000", |b| {
        b.iter_batched_ref(
            || full.clone(),
            |tare| tare.update(black_box(&params), black_box(&touch), true, 1.0),
            BatchSize::SmallInput,
        );
    });
}

fn bench_step(c: &mut Criterion) {
    bench_step_with(c, "step/no_surface", 0);
    bench_step_with(c, "step/surface_100", 100);
    bench_step_with(c, "step/surface_1000", 1000);
}

/// Criterion's defaults, with the lab's font registered for its plots (plotters is built with
/// `ab_glyph` and no system font lookup in this workspace).
fn config() -> Criterion {
    contactus_lab::experiment::plot::register_font();
    Criterion::default()
}

criterion_group! {
    name = frames;
    config = config();
    targets = bench_profile, bench_frames, bench_frame_cold
}
criterion_group! {
    name = parts;
    config = config();
    targets = bench_fit, bench_law, bench_tare_onset, bench_step
}
criterion_main!(frames, parts);
