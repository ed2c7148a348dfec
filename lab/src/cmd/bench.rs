//! `contactus bench`: a worst-case timing harness for the real-time paths of the core.
//!
//! Each call is timed on its own with [`Instant`] over randomised valid inputs, and the
//! distribution is summarised as median, p99, p99.9 and max (nearest rank). The items:
//! - `frame_u8_512x128`: [`FrameProcessor::process`] (P1–P2, L1–L5) on in-contact u8
//!   frames of 512 samples by 128 scan lines, row-major, cycling a few frames (in cache);
//! - `frame_u8_512x128_cold`: the same over a pool of `--cold-mib` MiB of distinct frames, so
//!   each frame comes from memory, not from the cache;
//! - `fit`: [`fit_parabola`] (L4) alone on random profiles (one or two bumps, narrow, wide,
//!   noisy, truncated at an edge);
//! - `law`: [`impedance`] (C1–C8 and the null-space term) alone on random robot states;
//! - `step`: [`Controller::step_draining`] at 1 kHz with a ~9 Hz measurement stream through the
//!   queue, contact switching on and off (so the tare's onset cycle is among the samples) and
//!   occasional stream outages (stale), over a surface of `--surface` points (default 100).
//!
//! Robot states come from the FR3's forward kinematics along a smooth random joint
//! trajectory (pose and Jacobian agree, joints within limits), with a probe-like wrench: all
//! finite, in plausible ranges and below the force watchdog. A run is seeded and repeatable
//! in its inputs (not in its timings).
//!
//! The harness is the edge that owns the clock; the core stays pure.

use std::hint::black_box;
use std::io::{self, Write};
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use contactus_core::config::FR3_Q_READY;
use contactus_core::controller::{MeasurementQueue, Reference, RobotInput};
use contactus_core::fit::{FitParams, fit_parabola};
use contactus_core::geometry::{arc_velocity, contact_pose};
use contactus_core::law::{Gains, LawInput, impedance};
use contactus_core::record::{Localization, Measurement};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_core::{Controller, FrameProcessor, FrameView, Layout, Params};
use serde::Serialize;

use super::EXIT_FAILURE;

/// Long help of `contactus bench`.
pub const LONG_ABOUT: &str = "\
Worst-case timing of the core's real-time paths: median, p99, p99.9 and max per item.

Build with --release for meaningful numbers (cargo run --release -p contactus -- bench); a
debug build prints a warning. Each call is timed on its own with the monotonic clock, so
every sample includes the clock's own overhead (printed in the human-readable output,
typically 20-40 ns). Items:
  frame_u8_512x128       frame pipeline (profile, contact, fit, angle), u8 512x128, in cache
  frame_u8_512x128_cold  the same over --cold-mib MiB of distinct frames (from memory)
  fit                    the parabola fit alone, random profiles       (--frames calls)
  law                    the impedance law alone, random robot states  (--steps calls)
  step                   the full 1 kHz controller step with a measurement stream (--steps),
                         and a --surface of N points for the potential contact point

Inputs are randomised but valid (FR3 kinematics, probe-like wrenches, in-contact frames).
The machine's load shows up in the tail: compare runs on a quiet machine.

With --json one object is printed:
  {\"frame_u8_512x128\": {\"median_ns\": _, \"p99_ns\": _, \"p999_ns\": _, \"max_ns\": _},
   \"frame_u8_512x128_cold\": {...}, \"fit\": {...}, \"law\": {...}, \"step\": {...}}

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
    /// each step scans all of them (S1). 0 runs the step without a surface.
    #[arg(long, value_name = "N", default_value_t = 100, value_parser = clap::value_parser!(u64).range(0..=256))]
    pub surface: u64,
    /// Seed of the input generators.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
}

/// Frame size: 512 axial samples by 128 scan lines.
const ROWS: usize = 512;
const COLS: usize = 128;
/// Distinct frames cycled by the in-cache item (256 KiB, inside L2).
const HOT_FRAMES: usize = 4;
/// Loop cycles per image frame (~9 Hz at 1 kHz).
const CYCLES_PER_FRAME: u64 = 111;

/// Summary of one item, nanoseconds (the JSON keys, in this order).
#[derive(Debug, Clone, Copy, Serialize)]
struct Stats {
    median_ns: u64,
    p99_ns: u64,
    p999_ns: u64,
    max_ns: u64,
}

impl Stats {
    /// Nearest-rank quantiles of the samples (sorted in place). `samples` is not empty.
    fn of(samples: &mut [u64]) -> Self {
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
    frame_u8_512x128_cold: Stats,
    fit: Stats,
    law: Stats,
    step: Stats,
}

/// Runs `contactus bench`.
pub fn run(args: &BenchArgs) -> ExitCode {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; the numbers mean little. Use --release.");
    }
    let mut rng = Rng::new(args.seed);
    let frames = usize::try_from(args.frames).unwrap_or(usize::MAX);
    let steps = usize::try_from(args.steps).unwrap_or(usize::MAX);
    let cold_frames = usize::try_from((args.cold_mib << 20) / (ROWS * COLS) as u64).unwrap_or(2).max(2);

    let overhead = timer_overhead();
    let hot = time_frames(&pool(&mut rng, HOT_FRAMES), frames);
    let cold = time_frames(&pool(&mut rng, cold_frames), frames);
    let fit = time_fit(&mut rng, frames);
    let law = time_law(&mut rng, steps);
    let surface = usize::try_from(args.surface).unwrap_or(0);
    let step = match time_step(&mut rng, steps, surface) {
        Ok(s) => s,
        Err(msg) => {
            eprintln!("error: {msg}");
            return ExitCode::from(EXIT_FAILURE);
        }
    };
    let report = Report { frame_u8_512x128: hot, frame_u8_512x128_cold: cold, fit, law, step };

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
        ("frame_u8_512x128_cold", r.frame_u8_512x128_cold),
        ("fit", r.fit),
        ("law", r.law),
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

/// `count` distinct in-contact u8 frames, row-major: a few random base frames, each copy
/// brightened by a random offset per row (so every copy differs in most of its bytes).
fn pool(rng: &mut Rng, count: usize) -> Vec<Vec<u8>> {
    let bases: Vec<Vec<u8>> = (0..count.min(8)).map(|_| frame(rng)).collect();
    (0..count)
        .map(|k| {
            let mut f = bases.get(k % bases.len()).cloned().unwrap_or_default();
            if k >= bases.len() {
                for row in f.chunks_exact_mut(COLS) {
                    let off = (rng.next_u64() % 8) as u8;
                    for p in row {
                        *p = p.saturating_add(off);
                    }
                }
            }
            f
        })
        .collect()
}

/// A random in-contact frame: a coupled band (parabolic across the scan lines, attenuated
/// with depth, random centre, width and brightness) with multiplicative speckle on a dim
/// background. Its column-sum peak is far above the paper's `mu_c = 2000`.
fn frame(rng: &mut Rng) -> Vec<u8> {
    let centre = rng.range(10.0, COLS as f64 - 10.0);
    let half_width = rng.range(15.0, 45.0);
    let amplitude = rng.range(60.0, 160.0);
    let background = rng.range(0.0, 8.0);
    let attenuation = rng.range(0.5, 2.5);
    let mut px = Vec::with_capacity(ROWS * COLS);
    for m in 0..ROWS {
        let depth = (-attenuation * m as f64 / ROWS as f64).exp();
        for j in 0..COLS {
            let x = (j as f64 - centre) / half_width;
            let across = (1.0 - x * x).max(0.0);
            let v = background + amplitude * across * depth * rng.range(0.5, 1.5);
            px.push(v.min(255.0) as u8);
        }
    }
    px
}

fn time_frames(frames: &[Vec<u8>], calls: usize) -> Stats {
    let views: Vec<FrameView<'_, u8>> =
        frames.iter().filter_map(|f| FrameView::new(f, ROWS, COLS, Layout::RowMajor).ok()).collect();
    let mut fp = FrameProcessor::new(&Params::paper());
    let n = views.len().max(1);
    let mut samples = time_calls(calls, |i| views.get(i % n).map(|v| fp.process(v, i as f64 * 0.11)));
    Stats::of(&mut samples)
}

/// A random column profile of 128 columns: one or two bumps of random width and height
/// (possibly cut by an image edge), a floor and noise. Always has a positive peak.
fn profile(rng: &mut Rng) -> Vec<f64> {
    let bumps = if rng.range(0.0, 1.0) < 0.3 { 2 } else { 1 };
    let params: Vec<(f64, f64, f64)> = (0..bumps)
        .map(|_| (rng.range(-20.0, COLS as f64 + 20.0), rng.range(3.0, 80.0), rng.range(0.2, 1.0)))
        .collect();
    let floor = rng.range(0.0, 0.3);
    let noise = rng.range(0.0, 0.1);
    (0..COLS)
        .map(|j| {
            let bump: f64 = params
                .iter()
                .map(|&(c, w, h)| {
                    let x = (j as f64 - c) / w;
                    h * (1.0 - x * x).max(0.0)
                })
                .sum();
            // Scaled like a u8 column sum of 512 samples.
            (floor + bump + noise * rng.range(0.0, 1.0) + 1e-3) * 512.0 * 255.0
        })
        .collect()
}

fn time_fit(rng: &mut Rng, calls: usize) -> Stats {
    let profiles: Vec<Vec<f64>> = (0..256).map(|_| profile(rng)).collect();
    let image = Params::paper().image;
    let params = FitParams { valid_fraction: image.valid_fraction, width_divisor: image.width_divisor };
    let n = profiles.len();
    let mut samples =
        time_calls(calls, |i| profiles.get(i % n).map(|p| fit_parabola(black_box(p), black_box(params))));
    Stats::of(&mut samples)
}

fn time_law(rng: &mut Rng, calls: usize) -> Stats {
    let params = Params::paper();
    let gains = Gains::new(&params.law);
    let sim = RobotSim::random(rng);
    let mut samples = vec![u64::MAX; calls];
    let total = warm_up(calls) + calls;
    for i in 0..total {
        // Inputs are generated outside the timed region.
        let input = sim.input(rng, i as f64 * 1e-3, i % 2 == 0);
        let reference = sim.reference(rng, &input);
        let theta = rng.range(-0.4, 0.4);
        let (o_p_c, _) = contact_pose(&params.probe, &input.o_p_e, &input.o_r_e, theta);
        let o_v_theta = arc_velocity(&params.probe, &input.o_r_e, theta, rng.range(-1.0, 1.0));
        let law_input = LawInput {
            o_p_e: &input.o_p_e,
            o_r_e: &input.o_r_e,
            o_p_c: &o_p_c,
            o_v_theta: &o_v_theta,
            j_e: &input.j_e,
            q: &input.q,
            dq: &input.dq,
            coriolis: &input.coriolis,
            o_p_d: &reference.o_p_d,
            o_r_d: &reference.o_r_d,
            o_twist_d: &reference.o_twist_d,
            o_f_e: &input.o_f_ext,
        };
        let t0 = Instant::now();
        black_box(impedance(black_box(&gains), black_box(&law_input)));
        let dt = nanos(t0);
        if let Some(s) = i.checked_sub(total - calls).and_then(|k| samples.get_mut(k)) {
            *s = dt;
        }
    }
    Stats::of(&mut samples)
}

/// The image stream seen by the loop: contact on and off for random stretches of frames, and
/// now and then an outage longer than the stale timeout.
struct Stream {
    seq: u32,
    contact: bool,
    frames_left: u32,
    outage_until: f64,
}

impl Stream {
    fn next(&mut self, rng: &mut Rng, t: f64) -> Option<Measurement> {
        if t < self.outage_until {
            return None;
        }
        if self.frames_left == 0 {
            self.contact = !self.contact;
            self.frames_left = 5 + (rng.next_u64() % 40) as u32;
            if rng.range(0.0, 1.0) < 0.05 {
                self.outage_until = t + rng.range(0.6, 1.5);
            }
        }
        self.frames_left -= 1;
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let loc = self.contact.then(|| Localization {
            a: rng.range(0.6, 1.0),
            b: rng.range(10.0, 118.0),
            residual: rng.range(0.0, 2.0),
            valid: 30 + (rng.next_u64() % 98) as u16,
            theta: rng.range(-0.4, 0.4),
        });
        Some(Measurement { t, seq, peak: rng.range(1000.0, 40_000.0), contact: self.contact, loc })
    }
}

fn time_step(rng: &mut Rng, calls: usize, surface: usize) -> Result<Stats, String> {
    let params = Params::paper();
    let mut ctrl: Box<Controller<256>> =
        Box::new(Controller::new(&params).map_err(|e| format!("paper parameters: {e}"))?);
    let sim = RobotSim::random(rng);
    let (p0, r0, _) = forward_kinematics(&Vec7::from(FR3_Q_READY));
    // A gently curved phantom a little below the probe at the ready posture.
    let below = p0 + r0 * Vec3::new(0.0, 0.0, params.probe.radius + 0.01);
    // A 0.2 m square grid of `surface` points.
    let side = ((surface as f64).sqrt().ceil() as usize).max(1);
    let pitch = 0.2 / side as f64;
    for i in 0..surface {
        let (x, y) = ((i % side) as f64 * pitch - 0.1, (i / side) as f64 * pitch - 0.1);
        let p = [below.x + x, below.y + y, below.z - 2.0 * (x * x + y * y) + rng.range(-1e-4, 1e-4)];
        ctrl.surface_mut().push(p).map_err(|_| "surface capacity".to_string())?;
    }
    let mut queue = MeasurementQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut stream = Stream { seq: 0, contact: false, frames_left: 30, outage_until: 0.0 };
    let mut samples = vec![u64::MAX; calls];
    let total = warm_up(calls) + calls;
    let mut t = 0.0;
    for i in 0..total {
        // Robot time: 1 ms with a little jitter, now and then a late cycle.
        t += if i.is_multiple_of(997) { 0.003 } else { rng.range(0.00095, 0.00105) };
        if (i as u64).is_multiple_of(CYCLES_PER_FRAME)
            && let Some(m) = stream.next(rng, t - 0.03)
        {
            // A full queue means the loop is not draining it; it drains every cycle here.
            let _ = producer.enqueue(m);
        }
        let input = sim.input(rng, t, stream.contact);
        let reference = sim.reference(rng, &input);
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

/// A small seeded generator (SplitMix64): fast, and enough for test inputs.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        lo + (hi - lo) * unit
    }
}

/// FR3 kinematics, modified Denavit–Hartenberg (Craig) as in the Franka documentation:
/// `(a, d, alpha)` per joint, m and rad; then the flange offset along z.
const DH: [(f64, f64, f64); 7] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -std::f64::consts::FRAC_PI_2),
    (0.0, 0.316, std::f64::consts::FRAC_PI_2),
    (0.0825, 0.0, std::f64::consts::FRAC_PI_2),
    (-0.0825, 0.384, -std::f64::consts::FRAC_PI_2),
    (0.0, 0.0, std::f64::consts::FRAC_PI_2),
    (0.088, 0.0, std::f64::consts::FRAC_PI_2),
];
const FLANGE_D: f64 = 0.107;
/// FR3 joint limits, rad.
const Q_MIN: [f64; 7] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
const Q_MAX: [f64; 7] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];

fn rot_x(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn rot_z(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Flange pose `(p_E, R_E)` in O and the zero Jacobian of E (linear rows first) at `q`.
fn forward_kinematics(q: &Vec7) -> (Vec3, Mat3, Jac) {
    let mut r = Mat3::identity();
    let mut p = Vec3::zeros();
    let mut axes = [Vec3::zeros(); 7];
    let mut origins = [Vec3::zeros(); 7];
    for (i, (&(a, d, alpha), &qi)) in DH.iter().zip(q.iter()).enumerate() {
        // T_i = RotX(alpha) TransX(a) RotZ(q_i) TransZ(d)
        r *= rot_x(alpha);
        p += r * Vec3::new(a, 0.0, 0.0);
        r *= rot_z(qi);
        p += r * Vec3::new(0.0, 0.0, d);
        axes[i] = r.column(2).into_owned();
        origins[i] = p;
    }
    p += r * Vec3::new(0.0, 0.0, FLANGE_D);
    let j = Jac::from_fn(|row, col| {
        let lin = axes[col].cross(&(p - origins[col]));
        if row < 3 { lin[row] } else { axes[col][row - 3] }
    });
    (p, r, j)
}

/// A smooth random joint trajectory around the ready posture.
struct RobotSim {
    amp: [f64; 7],
    freq: [f64; 7],
    phase: [f64; 7],
}

impl RobotSim {
    /// Amplitudes up to 0.4 rad, frequencies 0.05–0.5 Hz, random phases.
    fn random(rng: &mut Rng) -> Self {
        let mut s = Self { amp: [0.0; 7], freq: [0.0; 7], phase: [0.0; 7] };
        for i in 0..7 {
            s.amp[i] = rng.range(0.0, 0.4);
            s.freq[i] = rng.range(0.05, 0.5);
            s.phase[i] = rng.range(0.0, std::f64::consts::TAU);
        }
        s
    }

    /// The robot state at `t`: joints (within limits) with velocity noise, the FK pose and
    /// Jacobian, a pressing (2–20 N) or hovering wrench with sensor noise and bias, Coriolis.
    fn input(&self, rng: &mut Rng, t: f64, contact: bool) -> RobotInput {
        let mut q = Vec7::zeros();
        let mut dq = Vec7::zeros();
        for i in 0..7 {
            let w = std::f64::consts::TAU * self.freq[i];
            let arg = w * t + self.phase[i];
            q[i] = (FR3_Q_READY[i] + self.amp[i] * arg.sin()).clamp(Q_MIN[i], Q_MAX[i]);
            dq[i] = self.amp[i] * w * arg.cos() + rng.range(-0.005, 0.005);
        }
        let (o_p_e, o_r_e, j_e) = forward_kinematics(&q);
        let fz = if contact { -rng.range(2.0, 20.0) } else { rng.range(-0.5, 0.5) };
        let o_f_ext = Vec6::new(
            rng.range(-1.0, 1.0) + 0.3,
            rng.range(-1.0, 1.0) - 0.2,
            fz + 0.8,
            rng.range(-0.2, 0.2),
            rng.range(-0.2, 0.2),
            rng.range(-0.05, 0.05),
        );
        let coriolis = Vec7::from_fn(|_, _| rng.range(-0.5, 0.5));
        RobotInput { t, q, dq, o_p_e, o_r_e, j_e, o_f_ext, coriolis }
    }

    /// Hold a point a few mm from the arc tip, orientation within ~3 deg, a small twist.
    fn reference(&self, rng: &mut Rng, input: &RobotInput) -> Reference {
        let tip = input.o_p_e + input.o_r_e * Vec3::new(0.0, 0.0, 0.05);
        let off = Vec3::new(rng.range(-0.005, 0.005), rng.range(-0.005, 0.005), -0.003);
        let mut re = Reference::hold(tip + off, input.o_r_e * rot_x(rng.range(-0.05, 0.05)));
        re.o_twist_d = Vec6::from_fn(|_, _| rng.range(-0.01, 0.01));
        re
    }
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

    #[test]
    fn the_jacobian_is_the_derivative_of_the_flange_position() {
        let q = Vec7::from(FR3_Q_READY) + Vec7::from_fn(|i, _| 0.1 * i as f64);
        let (p, _, j) = forward_kinematics(&q);
        for k in 0..7 {
            let mut dq = q;
            dq[k] += 1e-7;
            let (p2, _, _) = forward_kinematics(&dq);
            let fd = (p2 - p) / 1e-7;
            for row in 0..3 {
                assert!((fd[row] - j[(row, k)]).abs() < 1e-5, "joint {k} row {row}");
            }
        }
    }

    #[test]
    fn generated_frames_are_in_contact() {
        let mut rng = Rng::new(3);
        let mut fp = FrameProcessor::new(&Params::paper());
        for f in pool(&mut rng, 12) {
            let view = FrameView::new(&f, ROWS, COLS, Layout::RowMajor).unwrap();
            let m = fp.process(&view, 0.0).unwrap();
            assert!(m.contact && m.peak > 2000.0);
        }
    }
}
