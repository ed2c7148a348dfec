//! `contactus bench`: a worst-case timing harness for the real-time paths of the core.
//!
//! Each call is timed on its own with [`Instant`] over randomised valid inputs, and the
//! distribution is summarised as median, p99, p99.9 and max (nearest rank). The items:
//! - `frame_u8_512x128`: [`FrameProcessor::process`] (P1–P2, L1–L5) on in-contact u8
//!   frames of 512 samples by 128 scan lines, row-major, cycling a few frames (in cache);
//! - `frame_u8_512x128_onset`: the same frames with the echo-onset localiser (`onset`, the
//!   frame-only estimator of our preset) instead of the paper's parabola;
//! - `frame_u8_512x128_cold`: the same over a pool of `--cold-mib` MiB of distinct frames, so
//!   each frame comes from memory, not from the cache;
//! - `fit`: [`fit_parabola`] (L4) alone on random profiles (one or two bumps, narrow, wide,
//!   noisy, truncated at an edge);
//! - `law`: [`impedance`] (C1–C8 and the null-space term) alone on random robot states;
//! - `step`: [`Controller::step_draining`] at 1 kHz with a ~9 Hz measurement stream through the
//!   queue, contact switching on and off (so the tare's onset cycle is among the samples) and
//!   occasional stream outages (stale), over a surface of `--surface` points (default 100).
//!
//! The inputs come from [`crate::bench_inputs`], as for the criterion benches: robot states
//! on the simulator's FR3 model along a smooth random joint trajectory (pose, Jacobian and
//! Coriolis of the model, joints within limits), with a probe-like wrench: all finite, in
//! plausible ranges and below the force watchdog. A run is seeded and repeatable in its
//! inputs (not in its timings).
//!
//! The harness is the edge that owns the clock; the core stays pure.

use std::hint::black_box;
use std::io::{self, Write};
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use contactus_core::config::Localizer;
use contactus_core::controller::MeasurementQueue;
use contactus_core::fit::{FitParams, fit_parabola};
use contactus_core::law::{Gains, impedance};
use contactus_core::types::Vec3;
use contactus_core::{Controller, FrameProcessor, FrameView, Layout, Params};
use rand::Rng as _;
use serde::Serialize;

use super::EXIT_FAILURE;
use crate::bench_inputs::{self, COLS, LawCase, ROWS, Rng, RobotSim, Stream};

/// Long help of `contactus bench`.
pub const LONG_ABOUT: &str = "\
Worst-case timing of the core's real-time paths: median, p99, p99.9 and max per item.

Build with --release for meaningful numbers (cargo run --release -p contactus -- bench); a
debug build prints a warning. Each call is timed on its own with the monotonic clock, so
every sample includes the clock's own overhead (printed in the human-readable output,
typically 20-40 ns). Items:
  frame_u8_512x128       frame pipeline (profile, contact, fit, angle), u8 512x128, in cache
  frame_u8_512x128_onset the same with the onset localiser (frame-only, our preset's region)
  frame_u8_512x128_cold  the same over --cold-mib MiB of distinct frames (from memory)
  fit                    the parabola fit alone, random profiles       (--frames calls)
  law                    the impedance law alone, random robot states  (--steps calls)
  law_c1_c8              the same without the null-space term (k_null = 0): C1-C8 only
  step                   the full 1 kHz controller step with a measurement stream (--steps),
                         and a --surface of N points for the potential contact point

Inputs are randomised but valid (FR3 kinematics, probe-like wrenches, in-contact frames).
The machine's load shows up in the tail: compare runs on a quiet machine.

With --law-cases FILE nothing is timed: --steps law cases (inputs and outputs, with and
without the null-space term) are written to FILE for the C++/Eigen reference
(tools/eigen_law/run.sh times both sides back to back).

With --json one object is printed:
  {\"frame_u8_512x128\": {\"median_ns\": _, \"p99_ns\": _, \"p999_ns\": _, \"max_ns\": _},
   \"frame_u8_512x128_onset\": {...}, \"frame_u8_512x128_cold\": {...}, \"fit\": {...}, \"law\": {...}, \"law_c1_c8\": {...},
   \"step\": {...}}

With --realtime nothing above is timed: the 1 kHz loop body (the FR3 model's robot input and
one cycle of the core's loop body) runs on absolute 1 ms deadlines (clock_nanosleep) for
--duration s, first under the default scheduler, then under SCHED_FIFO --priority with
mlockall; per run the wake-up lateness and the body's duration (p50, p99, p99.9, max, us) and
the overruns (a body ending after the next deadline). Without CAP_SYS_NICE or RLIMIT_RTPRIO
the FIFO run is reported as skipped, with the reason. With --json:
  {\"realtime\": {\"period_ns\": _, \"duration_s\": _, \"kernel\": {\"release\", \"preempt_rt\", \"cpu\"},
   \"default\": {\"name\", \"policy\", \"priority\", \"memory\", \"cycles\", \"overruns\",
   \"wakeup\": {stats}, \"body\": {stats}}, \"fifo\": {the same} or {\"name\", \"skipped\"}}}
A real robot's numbers need a PREEMPT_RT kernel (docs/performance.md).

Exit status: 0 done, 1 the generated inputs tripped the safety layer (a harness bug), 2
usage error.";

/// Arguments of `contactus bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Frames timed per frame item, and fits timed.
    #[arg(long, value_name = "N", default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub frames: u64,
    /// Controller steps timed, and law evaluations timed.
    #[arg(long, value_name = "N", default_value_t = 1_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Size of the pool of distinct frames for the cold item, MiB (64 KiB per frame).
    #[arg(long, value_name = "MIB", default_value_t = 64, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub cold_mib: u64,
    /// Surface points (a curved phantom) for the potential contact point in the `step` item;
    /// each step offers a ninth of them to the potential contact point's sweep (S1). 0 runs the
    /// step without a surface.
    #[arg(long, value_name = "N", default_value_t = 100, value_parser = clap::value_parser!(u64).range(0..=256))]
    pub surface: u64,
    /// Seed of the input generators.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Instead of timing, write `--steps` law cases (inputs and the law's outputs, with and
    /// without the null-space term) to FILE for the C++/Eigen reference in `tools/eigen_law/`.
    #[arg(long, value_name = "FILE")]
    pub law_cases: Option<std::path::PathBuf>,
    /// Instead of the items, run the 1 kHz loop body on absolute 1 ms deadlines for
    /// `--duration` s, under the default scheduler and then under SCHED_FIFO `--priority` with
    /// the memory locked (when permitted): wake-up lateness and body duration (p50, p99,
    /// p99.9, max) and overruns.
    #[arg(long, conflicts_with = "law_cases")]
    pub realtime: bool,
    /// Length of each `--realtime` run, s.
    #[arg(long, value_name = "S", default_value_t = 10.0, requires = "realtime", value_parser = parse_duration)]
    pub duration: f64,
    /// SCHED_FIFO priority of the second `--realtime` run (1-99; libfranka takes the highest, 99).
    #[arg(long, value_name = "N", default_value_t = 80, requires = "realtime", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub priority: u8,
}

/// A `--duration`: finite, above 0 and at most an hour.
fn parse_duration(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 3600.0 => Ok(v),
        _ => Err(format!("{s}: need a number of seconds above 0 and at most 3600")),
    }
}

/// Distinct frames cycled by the in-cache item (256 KiB, inside L2).
const HOT_FRAMES: usize = 4;
/// Loop cycles per image frame (~9 Hz at 1 kHz).
const CYCLES_PER_FRAME: u64 = 111;

/// Summary of one item, nanoseconds (the JSON keys, in this order).
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Stats {
    pub(crate) median_ns: u64,
    pub(crate) p99_ns: u64,
    pub(crate) p999_ns: u64,
    pub(crate) max_ns: u64,
}

impl Stats {
    /// Nearest-rank quantiles of the samples (sorted in place). `samples` is not empty.
    pub(crate) fn of(samples: &mut [u64]) -> Self {
        samples.sort_unstable();
        let q = |p: f64| {
            let rank = (p * samples.len() as f64).ceil() as usize;
            samples.get(rank.saturating_sub(1)).copied().unwrap_or(0)
        };
        Self {
            median_ns: q(0.5),
            p99_ns: q(0.99),
            p999_ns: q(0.999),
            max_ns: samples.last().copied().unwrap_or(0),
        }
    }
}

/// The `--json` object.
#[derive(Debug, Serialize)]
struct Report {
    frame_u8_512x128: Stats,
    frame_u8_512x128_onset: Stats,
    frame_u8_512x128_cold: Stats,
    fit: Stats,
    law: Stats,
    law_c1_c8: Stats,
    step: Stats,
}

/// Runs `contactus bench`.
pub fn run(args: &BenchArgs) -> ExitCode {
    if args.realtime {
        return super::realtime::run(args);
    }
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; the numbers mean little. Use --release.");
    }
    let mut rng = bench_inputs::rng(args.seed);
    let frames = usize::try_from(args.frames).unwrap_or(usize::MAX);
    let steps = usize::try_from(args.steps).unwrap_or(usize::MAX);
    let cold_frames = usize::try_from((args.cold_mib << 20) / (ROWS * COLS) as u64).unwrap_or(2).max(2);
    if let Some(path) = &args.law_cases {
        return match write_law_cases(&mut rng, steps, path) {
            Ok(()) => ExitCode::SUCCESS,
            Err(msg) => {
                eprintln!("error: {msg}");
                ExitCode::from(EXIT_FAILURE)
            }
        };
    }

    let overhead = timer_overhead();
    let hot_pool = bench_inputs::frame_pool_u8(&mut rng, HOT_FRAMES);
    let hot = time_frames(&hot_pool, frames, Localizer::Parabola);
    let onset = time_frames(&hot_pool, frames, Localizer::Onset);
    let cold = time_frames(&bench_inputs::frame_pool_u8(&mut rng, cold_frames), frames, Localizer::Parabola);
    let fit = time_fit(&mut rng, frames);
    let surface = usize::try_from(args.surface).unwrap_or(0);
    let timed = time_law(&mut rng, steps, true).and_then(|law| {
        let c1_c8 = time_law(&mut rng, steps, false)?;
        Ok((law, c1_c8, time_step(&mut rng, steps, surface)?))
    });
    let (law, law_c1_c8, step) = match timed {
        Ok(s) => s,
        Err(msg) => {
            eprintln!("error: {msg}");
            return ExitCode::from(EXIT_FAILURE);
        }
    };
    let report = Report {
        frame_u8_512x128: hot,
        frame_u8_512x128_onset: onset,
        frame_u8_512x128_cold: cold,
        fit,
        law,
        law_c1_c8,
        step,
    };

    let mut out = io::stdout().lock();
    let written = if args.json {
        serde_json::to_string(&report).map_err(io::Error::other).and_then(|s| writeln!(out, "{s}"))
    } else {
        print_table(&mut out, &report, args, cold_frames, overhead)
    };
    match written {
        Ok(()) => ExitCode::SUCCESS,
        // A closed pipe (`| head`) is not a failure of the benchmark.
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: writing the report: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

fn print_table(
    out: &mut impl Write,
    r: &Report,
    args: &BenchArgs,
    cold_frames: usize,
    overhead: u64,
) -> io::Result<()> {
    writeln!(
        out,
        "contactus bench: {} frames ({} in cache, {} cold = {} MiB), {} steps with {} surface points; seed {}",
        args.frames, HOT_FRAMES, cold_frames, args.cold_mib, args.steps, args.surface, args.seed
    )?;
    writeln!(out, "each sample includes the clock's overhead, median {overhead} ns")?;
    writeln!(out, "{:<24}{:>12}{:>12}{:>12}{:>12}", "item (ns)", "median", "p99", "p99.9", "max")?;
    let rows = [
        ("frame_u8_512x128", r.frame_u8_512x128),
        ("frame_u8_512x128_onset", r.frame_u8_512x128_onset),
        ("frame_u8_512x128_cold", r.frame_u8_512x128_cold),
        ("fit", r.fit),
        ("law", r.law),
        ("law_c1_c8", r.law_c1_c8),
        ("step", r.step),
    ];
    for (name, s) in rows {
        writeln!(out, "{name:<24}{:>12}{:>12}{:>12}{:>12}", s.median_ns, s.p99_ns, s.p999_ns, s.max_ns)?;
    }
    Ok(())
}

/// Median of the time between two consecutive clock reads, ns.
fn timer_overhead() -> u64 {
    let mut s: Vec<u64> = (0..10_001)
        .map(|_| {
            let t0 = Instant::now();
            nanos(t0)
        })
        .collect();
    Stats::of(&mut s).median_ns
}

fn nanos(t0: Instant) -> u64 {
    u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

/// Calls excluded from the statistics before each item (caches, branch predictors, the
/// tare's buffer).
fn warm_up(n: usize) -> usize {
    (n / 10).clamp(1, 10_000)
}

/// Times `calls` runs of `f(i)`; the result of each call goes through `black_box`.
fn time_calls<R>(calls: usize, mut f: impl FnMut(usize) -> R) -> Vec<u64> {
    let mut samples = vec![u64::MAX; calls];
    for i in 0..warm_up(calls) {
        black_box(f(i));
    }
    for (i, s) in samples.iter_mut().enumerate() {
        let t0 = Instant::now();
        black_box(f(i));
        *s = nanos(t0);
    }
    samples
}

fn time_frames(frames: &[Vec<u8>], calls: usize, localizer: Localizer) -> Stats {
    let views: Vec<FrameView<'_, u8>> =
        frames.iter().filter_map(|f| FrameView::new(f, ROWS, COLS, Layout::RowMajor).ok()).collect();
    let mut params = Params::paper();
    params.image.localizer = localizer;
    let mut fp = FrameProcessor::new(&params);
    let n = views.len().max(1);
    let mut samples = time_calls(calls, |i| views.get(i % n).map(|v| fp.process(v, i as f64 * 0.11)));
    Stats::of(&mut samples)
}

fn time_fit(rng: &mut Rng, calls: usize) -> Stats {
    let profiles: Vec<Vec<f64>> = (0..256).map(|_| bench_inputs::profile(rng)).collect();
    let image = Params::paper().image;
    let params = FitParams { valid_fraction: image.valid_fraction, width_divisor: image.width_divisor };
    let n = profiles.len();
    let mut samples =
        time_calls(calls, |i| profiles.get(i % n).map(|p| fit_parabola(black_box(p), black_box(params))));
    Stats::of(&mut samples)
}

/// A case's inputs in the `--law-cases` order (matrices column-major), 105 values.
fn case_values(c: &LawCase) -> Vec<f64> {
    let mut v = Vec::with_capacity(105);
    for s in [
        c.o_p_e.as_slice(),
        c.o_r_e.as_slice(),
        c.o_p_c.as_slice(),
        c.o_v_theta.as_slice(),
        c.j_e.as_slice(),
        c.q.as_slice(),
        c.dq.as_slice(),
        c.coriolis.as_slice(),
        c.o_p_d.as_slice(),
        c.o_r_d.as_slice(),
        c.o_twist_d.as_slice(),
        c.o_f_e.as_slice(),
    ] {
        v.extend_from_slice(s);
    }
    v
}

/// Paper gains, or with `k_null = 0` (C1–C8 only) unless `null`.
fn law_gains(null: bool) -> (Params, Gains) {
    let mut params = Params::paper();
    if !null {
        params.law.nullspace_stiffness = 0.0;
    }
    let gains = Gains::new(&params.law);
    (params, gains)
}

/// The law on random FR3 states; `null`: with the null-space term (the paper's gains), else
/// with `k_null = 0` (C1–C8 only, the scope of the C++/Eigen reference).
fn time_law(rng: &mut Rng, calls: usize, null: bool) -> Result<Stats, String> {
    let (params, gains) = law_gains(null);
    let sim = RobotSim::random(rng).map_err(|e| format!("FR3 model: {e}"))?;
    let mut samples = vec![u64::MAX; calls];
    let total = warm_up(calls) + calls;
    for i in 0..total {
        // Inputs are generated outside the timed region.
        let case = LawCase::random(rng, &sim, &params, i as f64 * 1e-3, i.is_multiple_of(2));
        let law_input = case.input();
        let t0 = Instant::now();
        black_box(impedance(black_box(&gains), black_box(&law_input)));
        let dt = nanos(t0);
        if let Some(s) = i.checked_sub(total - calls).and_then(|k| samples.get_mut(k)) {
            *s = dt;
        }
    }
    Ok(Stats::of(&mut samples))
}

/// Magic and version of the `--law-cases` file.
const LAW_CASES_MAGIC: &[u8; 8] = b"CLAWCAS1";

/// Writes `count` law cases for `tools/eigen_law` (format in `tools/eigen_law/README.md`):
/// the magic, the count (u64), the paper gains (k, d, k_null, d_null, q_null: 21 f64), then
/// per case the 105 inputs, the law's outputs with those gains and with `k_null = 0`
/// (tau, x_p, x_r, f_cmd, tau_null: 26 f64 each). Little-endian.
fn write_law_cases(rng: &mut Rng, count: usize, path: &std::path::Path) -> Result<(), String> {
    let (params, full) = law_gains(true);
    let (_, c1_c8) = law_gains(false);
    let sim = RobotSim::random(rng).map_err(|e| format!("FR3 model: {e}"))?;
    let mut buf: Vec<u8> = Vec::with_capacity(16 + 8 * (21 + count * 157));
    buf.extend_from_slice(LAW_CASES_MAGIC);
    buf.extend_from_slice(&(count as u64).to_le_bytes());
    let put = |buf: &mut Vec<u8>, v: f64| buf.extend_from_slice(&v.to_le_bytes());
    let g = full
        .k
        .iter()
        .chain(full.d.iter())
        .copied()
        .chain([full.k_null, full.d_null])
        .chain(full.q_null.iter().copied());
    for v in g {
        put(&mut buf, v);
    }
    for i in 0..count {
        let case = LawCase::random(rng, &sim, &params, i as f64 * 1e-3, i.is_multiple_of(2));
        for v in case_values(&case) {
            put(&mut buf, v);
        }
        for gains in [&full, &c1_c8] {
            let o = impedance(gains, &case.input());
            let outs = o
                .tau
                .iter()
                .chain(o.x_p.iter())
                .chain(o.x_r.iter())
                .chain(o.f_cmd.iter())
                .chain(o.tau_null.iter());
            for &v in outs {
                put(&mut buf, v);
            }
        }
    }
    std::fs::write(path, &buf).map_err(|e| format!("writing {}: {e}", path.display()))
}

fn time_step(rng: &mut Rng, calls: usize, surface: usize) -> Result<Stats, String> {
    let params = Params::paper();
    let mut ctrl: Box<Controller<256>> =
        Box::new(Controller::new(&params).map_err(|e| format!("paper parameters: {e}"))?);
    let sim = RobotSim::random(rng).map_err(|e| format!("FR3 model: {e}"))?;
    let (p0, r0) = sim.ready_pose();
    // A gently curved phantom a little below the probe at the ready posture.
    let below = p0 + r0 * Vec3::new(0.0, 0.0, params.probe.radius + 0.01);
    for p in bench_inputs::surface_points(rng, surface, &below) {
        ctrl.surface_mut().push(p).map_err(|_| "surface capacity".to_string())?;
    }
    let mut queue = MeasurementQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut stream = Stream::default();
    let mut samples = vec![u64::MAX; calls];
    let total = warm_up(calls) + calls;
    let mut t = 0.0;
    for i in 0..total {
        // Robot time: 1 ms with a little jitter, now and then a late cycle.
        t += if i.is_multiple_of(997) { 0.003 } else { rng.random_range(0.00095..0.00105) };
        if (i as u64).is_multiple_of(CYCLES_PER_FRAME)
            && let Some(m) = stream.next(rng, t - 0.03)
        {
            // A full queue means the loop is not draining it; it drains every cycle here.
            let _ = producer.enqueue(m);
        }
        let input = sim.input(rng, t, stream.contact());
        let reference = RobotSim::reference(rng, &input);
        let t0 = Instant::now();
        black_box(ctrl.step_draining(&mut consumer, black_box(&input), black_box(&reference)));
        let dt = nanos(t0);
        if let Some(s) = i.checked_sub(total - calls).and_then(|k| samples.get_mut(k)) {
            *s = dt;
        }
    }
    if let Some(f) = ctrl.fault() {
        return Err(format!(
            "the generated inputs tripped the safety layer ({}); the timings are void",
            f.name()
        ));
    }
    Ok(Stats::of(&mut samples))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_nearest_rank() {
        let mut s: Vec<u64> = (1..=1000).rev().collect();
        let st = Stats::of(&mut s);
        assert_eq!((st.median_ns, st.p99_ns, st.p999_ns, st.max_ns), (500, 990, 999, 1000));
    }
}
