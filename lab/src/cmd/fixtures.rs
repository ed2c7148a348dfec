//! `contactus fixtures [--out fixtures/]`: regenerates `fixtures/sim-rolling/` from the
//! simulator — 20 B-mode frames of a rolling probe (PGM), the robot state at each frame, the
//! core's frame-processing outputs for every estimator, and a 200-cycle window of 1 kHz robot
//! inputs with the core's step outputs. `fixtures/sim-rolling/README.md` (written here too)
//! documents every column. Floats are written with Rust's shortest round-trip formatting
//! (`{:?}`), so parsing them back gives the same bits; the CSV files go through the csv crate.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use contactus_core::config::{Localizer, Mode};
use contactus_core::plan::{HOVER_HEIGHT, INDENTATION, Phase, Protocol, Segment, Shape};
use contactus_core::types::Vec3;
use contactus_core::{Controller, FrameProcessor, FrameView, Layout, Measurement};
use contactus_sim::bmode::ROWS;
use contactus_sim::closed_loop::SimLoop;
use contactus_sim::phantom::{LINES, lowest_point_theta};
use contactus_sim::sim::SURFACE_CAPACITY;

use crate::experiment::analysis::{LOCALIZERS, localizer_name};
use crate::experiment::runner::{RunConfig, protocol_plan, sim_config, surface_frame};

/// Long help of `contactus fixtures`.
pub const LONG_ABOUT: &str = "Regenerates DIR/sim-rolling/ (default DIR: fixtures/) from the \
simulator, seed 7: 20 PGM frames of a probe rolling +-15 deg 3 mm deep on the agar phantom, \
frames.csv (robot state at each frame and the core's outputs for every estimator), steps.csv \
(200 cycles of 1 kHz robot inputs, references and the core's step outputs), params.json, \
surface.csv and README.md. Deterministic: running it again changes nothing.";

/// Seed of the fixture run.
pub const SEED: u64 = 7;
/// Frames kept.
pub const FRAMES: usize = 20;
/// Cycles in the step window.
pub const STEP_CYCLES: usize = 200;
/// Frame (index in frames.csv) whose delivery cycle starts the step window.
pub const STEP_START_FRAME: usize = 2;

/// `contactus fixtures`.
#[derive(Debug, Args)]
pub struct FixturesArgs {
    /// Fixture directory; `sim-rolling/` is written inside it.
    #[arg(long, default_value = "fixtures")]
    pub out: PathBuf,
}

/// Runs `contactus fixtures`.
pub fn run(args: &FixturesArgs) -> ExitCode {
    match generate(&args.out.join("sim-rolling")) {
        Ok(n) => {
            println!("wrote {} files to {}", n, args.out.join("sim-rolling").display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(super::EXIT_FAILURE)
        }
    }
}

/// The fixture protocol: hover 1 s at 5 mm (the tare's samples), descend in 0.5 s to 3 mm,
/// settle 0.5 s, then roll `15 deg sin(2 pi t / 2.2 s)` for 2.6 s.
#[must_use]
pub fn protocol() -> Protocol {
    let up = Vec3::new(0.0, 0.0, HOVER_HEIGHT);
    let down = Vec3::new(0.0, 0.0, -INDENTATION);
    let seg = |phase, duration, p: [Vec3; 2], shape| Segment { phase, duration, p, roll: [0.0; 2], shape };
    let segments = [
        seg(Phase::Hover, 1.0, [up, up], Shape::Linear),
        seg(Phase::Descent, 0.5, [up, down], Shape::Smooth),
        seg(Phase::Settle, 0.5, [down, down], Shape::Linear),
        seg(Phase::Roll, 2.6, [down, down], Shape::SineRoll { amplitude: 15f64.to_radians(), period: 2.2 }),
    ];
    let p = Protocol::new("fixture-rolling", &segments);
    // Four segments fit the protocol's capacity.
    p.unwrap_or_else(|| Protocol::rolling("fixture-rolling", 2.6))
}

fn f(v: f64) -> String {
    format!("{v:?}")
}

/// The seven columns of a `Measurement` (empty when absent).
fn measurement_cols(m: Option<&Measurement>) -> [String; 7] {
    let Some(m) = m else { return Default::default() };
    let (peak, contact) = (f(m.peak), u8::from(m.contact).to_string());
    match m.loc {
        Some(l) => [peak, contact, f(l.a), f(l.b), f(l.residual), l.valid.to_string(), f(l.theta)],
        None => [peak, contact, String::new(), String::new(), String::new(), String::new(), String::new()],
    }
}

/// A CSV writer into memory. The csv crate's defaults (`\n` terminator, quotes only around
/// fields with a comma, quote or line break, none of which the fixture's fields contain) keep
/// the files byte for byte what they were when written by hand.
fn csv_writer() -> csv::Writer<Vec<u8>> {
    csv::Writer::from_writer(Vec::new())
}

fn csv_bytes(w: csv::Writer<Vec<u8>>) -> anyhow::Result<Vec<u8>> {
    w.into_inner().map_err(|e| anyhow::anyhow!("csv: {}", e.error()))
}

/// A PGM (P5, 8 bit) of a scan-line-major frame as an image of `LINES` columns and `ROWS`
/// rows (row = depth sample, column = scan line).
#[must_use]
pub fn pgm(scan_line_major: &[u8]) -> Vec<u8> {
    let mut out = format!("P5\n{LINES} {ROWS}\n255\n").into_bytes();
    for i in 0..ROWS {
        for j in 0..LINES {
            out.push(scan_line_major[j * ROWS + i]);
        }
    }
    out
}

fn write(dir: &Path, name: &str, bytes: &[u8], n: &mut usize) -> anyhow::Result<()> {
    let p = dir.join(name);
    std::fs::write(&p, bytes).with_context(|| format!("writing {}", p.display()))?;
    *n += 1;
    Ok(())
}

/// Generates the fixture into `dir`; returns the number of files written.
///
/// # Errors
/// When the simulator cannot be set up or a file cannot be written.
pub fn generate(dir: &Path) -> anyhow::Result<usize> {
    std::fs::create_dir_all(dir.join("frames"))?;
    let proto = protocol();
    let run = RunConfig {
        seed: SEED,
        mode: Mode::Proposed,
        localizer: Localizer::Parabola,
        tap_frames: true,
        static_tare: false,
        bmode: contactus_sim::bmode::BModeModel::Simple,
        params: crate::experiment::Preset::Paper.params(),
        world: crate::experiment::World::NOMINAL,
    };
    let cfg = sim_config(&run);
    let params = cfg.core;
    let mut sl = SimLoop::new(cfg, |sim| protocol_plan(&proto, sim), None)
        .map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
    sl.set_frame_tap(true);
    let frame = surface_frame(sl.sim());
    let roll_start = proto.intervals(Phase::Roll).next().map_or(0.0, |iv| iv.0);
    let dt = cfg.arm.dt;
    let n = (proto.duration() / dt).round() as usize;
    // Per cycle: the robot input, the reference and the frames delivered.
    let mut cycles = Vec::with_capacity(n);
    let mut frames = Vec::new();
    let mut window_start = None;
    for k in 0..n {
        let rec = sl.step(false);
        let reference = rec.out.reference;
        let mut delivered = Vec::new();
        for fr in sl.take_frames() {
            if fr.t_acq >= roll_start && frames.len() < FRAMES {
                delivered.push(frames.len());
                frames.push(fr);
            }
        }
        if window_start.is_none() && delivered.contains(&STEP_START_FRAME) {
            window_start = Some(k);
        }
        cycles.push((rec, reference, delivered));
        // Stop once every frame is in and the step window is covered.
        if frames.len() >= FRAMES && window_start.is_some_and(|s| k + 1 >= s + STEP_CYCLES) {
            break;
        }
    }
    anyhow::ensure!(frames.len() == FRAMES, "only {} frames delivered during the roll", frames.len());
    let mut files = 0;
    // Frames and the core's outputs for each estimator (a fresh processor per estimator,
    // frames in order).
    let mut procs: Vec<FrameProcessor> = LOCALIZERS
        .iter()
        .map(|&l| {
            let mut p = params;
            p.image.localizer = l;
            FrameProcessor::new(&p)
        })
        .collect();
    let mut csv = csv_writer();
    let mut header: Vec<String> = [
        "index",
        "file",
        "t_acq_s",
        "t_deliver_s",
        "o_p_e_x_m",
        "o_p_e_y_m",
        "o_p_e_z_m",
        "roll_rad",
        "theta_low_rad",
    ]
    .map(String::from)
    .into();
    for &l in &LOCALIZERS {
        let n = localizer_name(l);
        header.extend(
            ["peak", "contact", "a", "b", "residual", "valid", "theta_rad"].map(|c| format!("{n}_{c}")),
        );
    }
    csv.write_record(&header)?;
    let mut parabola = Vec::new();
    for (i, fr) in frames.iter().enumerate() {
        let name = format!("frame_{i:03}.pgm");
        write(&dir.join("frames"), &name, &pgm(&fr.pixels), &mut files)?;
        let k = (fr.t_acq / dt).round() as usize;
        let acq = &cycles[k.min(cycles.len() - 1)].0;
        let mut row = vec![
            i.to_string(),
            format!("frames/{name}"),
            f(fr.t_acq),
            f(fr.t_deliver),
            f(acq.input.o_p_e.x),
            f(acq.input.o_p_e.y),
            f(acq.input.o_p_e.z),
            f(frame.roll_of(&acq.input.o_r_e)),
            f(lowest_point_theta(&acq.input.o_r_e)),
        ];
        let view = FrameView::new(&fr.pixels, ROWS, LINES, Layout::ScanLineMajor)?;
        for (j, p) in procs.iter_mut().enumerate() {
            let m = p.process(&view, fr.t_acq).ok();
            if j == 0 {
                parabola.push(m);
            }
            row.extend(measurement_cols(m.as_ref()));
        }
        csv.write_record(&row)?;
    }
    write(dir, "frames.csv", &csv_bytes(csv)?, &mut files)?;
    // The step window: a fresh controller (the paper's parabola estimator) fed from the
    // delivery cycle of frame STEP_START_FRAME.
    let start = window_start.context("step window start")?;
    let mut ctl = Controller::<SURFACE_CAPACITY>::new(&params).map_err(|e| anyhow::anyhow!("core: {e:?}"))?;
    let mut surface = csv_writer();
    surface.write_record(["x_m", "y_m", "z_m"])?;
    for p in sl.sim().surface_points() {
        let _ = ctl.surface_mut().push(*p);
        surface.write_record(p.map(f))?;
    }
    write(dir, "surface.csv", &csv_bytes(surface)?, &mut files)?;
    let mut steps = csv_writer();
    let mut header: Vec<String> = ["k", "frames", "t"].map(String::from).into();
    for (name, n) in [
        ("q", 7),
        ("dq", 7),
        ("o_p_e", 3),
        ("o_r_e", 9),
        ("j_e", 42),
        ("o_f_ext", 6),
        ("coriolis", 7),
        ("o_p_d", 3),
        ("o_r_d", 9),
        ("o_twist_d", 6),
        ("tau", 7),
        ("o_p_c", 3),
    ] {
        header.extend((0..n).map(|i| format!("{name}{i}")));
    }
    header.extend(["theta", "theta_dot", "weight", "contact", "fault"].map(String::from));
    steps.write_record(&header)?;
    for (k, (rec, reference, delivered)) in cycles.iter().enumerate().skip(start).take(STEP_CYCLES) {
        for &i in delivered {
            if let Some(m) = parabola[i] {
                ctl.accept(&m);
            }
        }
        let out = ctl.step(&rec.input, reference);
        let inp = &rec.input;
        let mut row = vec![
            k.to_string(),
            delivered.iter().map(usize::to_string).collect::<Vec<_>>().join(" "),
            f(inp.t),
        ];
        for v in [
            inp.q.as_slice(),
            inp.dq.as_slice(),
            inp.o_p_e.as_slice(),
            inp.o_r_e.as_slice(),
            inp.j_e.as_slice(),
            inp.o_f_ext.as_slice(),
            inp.coriolis.as_slice(),
            reference.o_p_d.as_slice(),
            reference.o_r_d.as_slice(),
            reference.o_twist_d.as_slice(),
            out.tau.as_slice(),
            out.diag.o_p_c.as_slice(),
        ] {
            row.extend(v.iter().copied().map(f));
        }
        row.extend([
            f(out.diag.theta),
            f(out.diag.theta_dot),
            f(out.diag.estimate.weight),
            u8::from(out.diag.estimate.contact).to_string(),
            out.diag.fault.map(|x| format!("{x:?}")).unwrap_or_default(),
        ]);
        steps.write_record(&row)?;
    }
    write(dir, "steps.csv", &csv_bytes(steps)?, &mut files)?;
    let json = serde_json::to_string_pretty(&params)? + "\n";
    write(dir, "params.json", json.as_bytes(), &mut files)?;
    write(dir, "README.md", readme(start).as_bytes(), &mut files)?;
    Ok(files)
}

fn readme(start: usize) -> String {
    format!(
        "# sim-rolling: frames and core outputs from the simulator\n\n\
Generated by `contactus fixtures` (`lab/src/cmd/fixtures.rs`) from `contactus-sim` with seed {SEED}: \
the paper's setup (FR3 at the ready pose, 4 % agar calibrated to 15 N at 3 mm, FR3-like wrench \
sensing, B-mode synthesis, 9 Hz stream) closed loop under the core's proposed law with the \
paper's parabola estimator. Protocol: hover 1 s at 5 mm, descend in 0.5 s to 3 mm below the \
surface, settle 0.5 s, then roll `15 deg sin(2 pi t / 2.2 s)` about the flange x axis. Do not \
edit by hand: `cargo run --release -- fixtures` regenerates it and \
`tests/tests/suite/fixtures_regenerate.rs` checks that regenerating changes nothing; \
`tests/tests/suite/fixtures_replay.rs` replays it through `contactus-core` and requires bit-identical \
outputs.\n\n\
Floats are written with Rust's shortest round-trip formatting (`{{:?}}`): parsing gives the \
same bits. Frames: base frame O of the FR3, E = flange/end-effector (K = E); units SI \
(m, rad, N, N m, s); matrices column-major (nalgebra storage order).\n\n\
## Files\n\n\
- `frames/frame_NNN.pgm`: {FRAMES} binary PGM (P5, maxval 255) frames, {LINES} columns (scan \
lines, column 0 at negative theta_C with `image.direction = +1`) x {ROWS} rows (depth \
samples, row 0 at the face), as delivered during the roll. Process them row-major.\n\
- `frames.csv`: one row per frame: `index`, `file`, `t_acq_s` (acquisition time on the loop \
clock = the timestamp given to `FrameProcessor::process`), `t_deliver_s` (cycle at which it \
reached the loop), the robot state at acquisition (`o_p_e_*_m` flange position in O, \
`roll_rad` roll about the start pose's x axis, `theta_low_rad` the true lowest arc point's \
theta), then for each estimator (`parabola`, `edges`: a fresh `FrameProcessor` with \
`params.json` and that `image.localizer`, fed the frames in order) the `Measurement`: `peak` \
(A_c, pixel sum), `contact` (0/1), and in contact the `Localization`: `a`, `b` (centre column), \
`residual`, `valid` (|V|), `theta_rad` (theta_C). Empty = absent.\n\
- `steps.csv`: {STEP_CYCLES} consecutive 1 kHz cycles from cycle {start} (the delivery cycle \
of frame {STEP_START_FRAME}): `k` (cycle), `frames` (indices into frames.csv delivered this \
cycle, space-separated; their parabola measurements are passed to `Controller::accept` before \
`step`), the `RobotInput` (`t` s, `q0..6` rad, `dq0..6` rad/s, `o_p_e0..2` m, `o_r_e0..8`, \
`j_e0..41` (6x7 zero Jacobian of E, linear rows first), `o_f_ext0..5` (O_F_ext_hat_K: N, N m, \
about the E origin, in O), `coriolis0..6` N m), the `Reference` (`o_p_d0..2` m, `o_r_d0..8`, \
`o_twist_d0..5` m/s, rad/s), and the core's `StepOutput`: `tau0..6` N m, `o_p_c0..2` m, \
`theta`, `theta_dot`, `weight`, `contact`, `fault`. The outputs are those of a **fresh** \
`Controller` (with `params.json` and the points of `surface.csv`) fed these rows from the \
window's first cycle; the simulated arm itself was driven by the run's own controller, running \
since t = 0, so these torques were not applied (the fixture pins the core's arithmetic, not the \
physics).\n\
- `surface.csv`: the phantom surface points registered with the controller (O, m), in order.\n\
- `params.json`: the core `Params` of the run (serde JSON).\n"
    )
}
