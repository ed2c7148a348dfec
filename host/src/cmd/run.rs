//! `contactus run`: the contact-aware controller on a real FR3 (or franka-sim, or the built-in
//! simulator with `--robot sim`) with a live probe stream, logging to MCAP.
//!
//! Threads (all scoped; the torque loop runs on the calling thread, which franka-rs raises to
//! realtime priority when `--realtime enforce`):
//!
//! ```text
//! probe thread   OpenIGTLink client or file replay -> FrameProcessor -> Measurement
//!                  --(core MeasurementQueue, lock-free spsc)--> torque loop
//!                  --(mpsc)--> log writer (measurements, stream events)
//! torque loop    ArmState -> contactus_core::LoopBody::cycle -> Command (1 kHz callback);
//!                  CycleRecord --(lock-free spsc)--> log writer; status atomics
//! log writer     MCAP file (see telemetry.rs); finishes the file on every exit path
//! status thread  reads the atomics twice a second and prints one line to stderr
//! ```
//!
//! The callback never allocates, locks, blocks, logs or does I/O: it reads two clocks, steps
//! the core, stores atomics and pushes `Copy` records into bounded lock-free queues (a full
//! queue drops the record and counts it).
//!
//! Ending the motion: Ctrl-C, the end of `--duration`, or a latched core fault. On Ctrl-C or
//! at the end of the duration the loop body ramps the last command to zero at
//! `safety.dtau_max` per cycle (`contactus_core::cycle::StopRamp`) and then finishes the motion;
//! a core fault ramps inside the core's safety layer and then finishes, and the run reports
//! the fault. Robot errors (reflexes, lost communication) end the run with their FCI names.
//!
//! `--robot sim[:SEED]`: the built-in simulator (`contactus-sim`) behind the same `TorqueArm`
//! trait, paced at `--speed` times real time. Its B-mode frames reach the probe thread over a
//! channel, stamped with their acquisition time on the simulator's clock (the robot clock),
//! unless `--probe` names another source.
//!
//! Frame times: by default a frame is stamped with its arrival time, mapped onto the robot
//! clock through the offset the loop publishes every cycle (robot time does not run at wall
//! speed in franka-sim); `stream.timestamps = "message"` uses the sender's timestamp instead
//! (for senders whose clock is synchronised with this host).

use std::collections::BTreeMap;
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::time::{Duration, Instant, SystemTime};

use clap::{Args, ValueEnum};
use contactus_core::config::Mode;
use contactus_core::controller::{MeasurementQueue, RobotInput};
use contactus_core::geometry::contact_pose;
use contactus_core::plan::{self, PLAN_CHECK_HORIZON, Plan};
use contactus_core::shape::{FrameShape, ShapeCheck, ShapeGuard};
use contactus_core::types::Vec3;
use contactus_core::{Controller, FrameProcessor, FrameView, Layout, LoopBody, Measurement};
use contactus_fr3::{ArmState, Command, Fr3, Fr3Config, Realtime, RunSummary, TorqueArm};
use contactus_igtl::{ClientConfig, ClientEvent, IgtlClient, Pixels};
use contactus_sim::sim::SimConfig;
use contactus_sim::torque_arm::SimTorqueArm;

use crate::config::{self, FanSection, RunConfig, SURFACE_CAPACITY, Timestamps};
use crate::fan::FanTable;
use crate::image_io;
use crate::telemetry::{
    CycleQueue, CycleRecord, Event, FRAMES_PENDING_MAX, FrameImage, InputQueue, InputRecord, LogWriter, Note,
    WallClock, WriterShared, run_writer,
};

/// Long help of `contactus run`.
pub const LONG_ABOUT: &str = "Run the contact-aware controller on a Franka Research 3 (or franka-sim).\n\n\
`--robot sim[:SEED]` runs the whole session against the built-in simulator (its own B-mode \
stream unless `--probe` is given), paced at `--speed` times real time: rehearse a lab session \
with it before the FR3.\n\n\
The robot keeps the pose it has at start (`--task hold`, the default), regulating the probe's \
contact point from the B-mode stream; `--task approach|localize|static|scan` runs the paper's \
experiment protocols (the code `contactus experiment` runs in simulation) in a surface frame: \
`task.surface_origin` in the configuration, or 5 mm below the probe at start. Frames come over OpenIGTLink (`--probe igtl://HOST:PORT`, e.g. PLUS or \
3D Slicer) or from PGM/PNG files replayed in name order (`--probe replay:DIR`, `--replay-hz`). \
Scan-converted fan images (what PLUS and 3D Slicer usually stream) need `[image.fan]` in the \
configuration (the geometry keys, or `plus = \"PLUS.xml\"`, a PLUS device-set configuration): \
they are resampled to scan lines before the core sees them (`contactus frame --detect-fan \
IMAGE...` proposes the section; without `spacing_mm` the IMAGE header's spacing is used when \
physical); a frame of another size is refused with an event. \
Parameters come from `--config FILE` (TOML; the paper preset by default; `--print-config` \
prints every key with its unit and range). Ctrl-C ramps the \
torques to zero and ends the motion. Every run writes an MCAP log (`--log`, default \
contactus-run-<unix time>.mcap) that `contactus log export` turns into CSV.\n\n\
A real robot needs a PREEMPT_RT kernel (`--realtime enforce`, the default); `--realtime ignore` \
is for franka-sim and tests.\n\n\
Example: contactus run --robot 172.16.0.2 --probe igtl://192.168.0.10:18944 --config lab.toml \
--duration 60 --log hold.mcap";

/// The task to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Keep the start pose, contact-aware.
    Hold,
    /// Hover 5 mm above the surface, touch down to 3 mm indentation, settle, hold.
    Approach,
    /// The localisation experiment: approach, then roll 15 deg sin(2 pi t / 10 s).
    Localize,
    /// The static experiment (the same rolling protocol).
    Static,
    /// The scan: roll to -15 deg, touch down, sweep 50 mm at 2.75 mm/s along S's y, roll to 0
    /// and +15 deg with a sweep after each.
    Scan,
}

impl From<Task> for plan::Task {
    fn from(t: Task) -> Self {
        match t {
            Task::Hold => plan::Task::Hold,
            Task::Approach => plan::Task::Approach,
            Task::Localize => plan::Task::Localize,
            Task::Static => plan::Task::Static,
            Task::Scan => plan::Task::Scan,
        }
    }
}

/// `--realtime`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RealtimeArg {
    /// Require a PREEMPT_RT kernel (real robots).
    Enforce,
    /// Run on any kernel (franka-sim, tests).
    Ignore,
}

/// `--mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Contact-aware.
    Proposed,
    /// Fixed tip point, no adaptive tare.
    Baseline,
}

/// `contactus run` arguments.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Robot: an FCI address (e.g. 172.16.0.2, or 127.0.0.1:PORT for franka-sim), or
    /// `sim[:SEED]` for the built-in simulator.
    #[arg(long, value_name = "HOST|sim[:SEED]", value_parser = parse_robot, required_unless_present = "print_config")]
    pub robot: Option<RobotSpec>,
    /// Probe frames: `igtl://HOST[:PORT]` or `replay:DIR` (with `--robot sim`: default the
    /// simulator's own B-mode stream).
    #[arg(long, value_name = "igtl://HOST:PORT|replay:DIR", value_parser = parse_probe)]
    pub probe: Option<ProbeSpec>,
    /// With `--robot sim`: a scripted robot fault at T s into the motion (repeatable):
    /// reflex, communication_violation, network_timeout, jacobian_zero, jacobian_nan,
    /// wrench_spike:N, bias_drift:N_PER_S, clock_jump:S, clock_stall:S, success_rate:X (e.g. `reflex@3`,
    /// `wrench_spike@2.5:100`); or a probe-stream fault (without `--probe`): probe_stall:S,
    /// probe_burst:S, probe_duplicate:S, probe_reorder:S, probe_resize:S, probe_late:S. For
    /// rehearsing the reactions to faults; see docs/robot.md.
    #[arg(long = "sim-fault", value_name = "KIND@T[:VALUE]")]
    pub sim_faults: Vec<contactus_sim::torque_arm::ScriptedFault>,
    /// With `--robot sim`: robot time per wall-clock time (1 = real time), or `max`.
    #[arg(long, value_name = "X|max", value_parser = parse_speed, default_value = "1")]
    pub speed: Speed,
    /// Configuration file (TOML).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Task.
    #[arg(long, value_enum, default_value = "hold")]
    pub task: Task,
    /// Seconds of motion (default: until Ctrl-C).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// MCAP log file.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Realtime requirement.
    #[arg(long, value_enum, default_value = "enforce")]
    pub realtime: RealtimeArg,
    /// Control mode (overrides `law.mode` of the configuration).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Print the configuration (every key, unit and range, as TOML) and exit: the defaults, or
    /// with `--config FILE` the values that file gives.
    #[arg(long)]
    pub print_config: bool,
    /// Health check without motion: connect, read the state for `--duration` s (default 3),
    /// report loop rate, robot-clock jitter and gaps, command success rate, the wrench at rest
    /// (bias and noise) and the start checks, then exit (0 when every check passes).
    #[arg(long)]
    pub check: bool,
    /// Frame rate of `--probe replay:DIR`, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 9.0)]
    pub replay_hz: f64,
}

/// Which robot.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RobotSpec {
    /// A Franka Research 3 (or franka-sim) at this FCI address.
    Fr3(String),
    /// The built-in simulator with this seed.
    Sim(u64),
}

impl std::fmt::Display for RobotSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotSpec::Fr3(a) => f.write_str(a),
            RobotSpec::Sim(seed) => write!(f, "sim:{seed}"),
        }
    }
}

fn parse_robot(s: &str) -> Result<RobotSpec, String> {
    match s.strip_prefix("sim") {
        Some("") => Ok(RobotSpec::Sim(1)),
        Some(rest) if rest.starts_with(':') => rest[1..]
            .parse::<u64>()
            .map(RobotSpec::Sim)
            .map_err(|_| format!("`{s}`: expected sim or sim:SEED with an unsigned integer seed")),
        _ if s.is_empty() => Err("empty robot address".into()),
        _ => Ok(RobotSpec::Fr3(s.to_string())),
    }
}

/// `--speed`: pacing of the simulator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Speed {
    /// Robot seconds per wall-clock second.
    Times(f64),
    /// As fast as the machine allows (and the log writer keeps up with: at this speed the
    /// simulated motion waits for room in the log queues rather than drop records).
    Max,
}

fn parse_speed(s: &str) -> Result<Speed, String> {
    if s.eq_ignore_ascii_case("max") {
        return Ok(Speed::Max);
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1000.0 => Ok(Speed::Times(v)),
        _ => Err(format!("`{s}`: expected a speed in (0, 1000] or `max`")),
    }
}

/// Where frames come from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ProbeSpec {
    /// An OpenIGTLink sender.
    Igtl {
        /// Host.
        host: String,
        /// Port.
        port: u16,
    },
    /// Frame files in a directory, replayed in name order.
    Replay(PathBuf),
}

fn parse_probe(s: &str) -> Result<ProbeSpec, String> {
    if let Some(rest) = s.strip_prefix("igtl://") {
        let rest = rest.trim_end_matches('/');
        let (host, port) = match rest.rsplit_once(':') {
            Some((h, p)) => (h, p.parse::<u16>().map_err(|_| format!("bad port in `{s}`"))?),
            None => (rest, contactus_igtl::DEFAULT_PORT),
        };
        if host.is_empty() {
            return Err(format!("no host in `{s}`"));
        }
        Ok(ProbeSpec::Igtl { host: host.to_string(), port })
    } else if let Some(dir) = s.strip_prefix("replay:") {
        if dir.is_empty() {
            return Err("replay: needs a directory".into());
        }
        Ok(ProbeSpec::Replay(PathBuf::from(dir)))
    } else {
        Err(format!("`{s}`: expected igtl://HOST:PORT or replay:DIR"))
    }
}

/// Raised by Ctrl-C.
static STOP: AtomicBool = AtomicBool::new(false);

/// What the loop and the probe thread publish for the status line (and the summary).
#[derive(Debug, Default)]
struct Status {
    cycles: AtomicU64,
    theta: AtomicU64,
    force: AtomicU64,
    success: AtomicU64,
    contact: AtomicBool,
    stale: AtomicBool,
    frames: AtomicU64,
    rejected: AtomicU64,
    lost: AtomicU64,
    handoff_full: AtomicU64,
    /// Measurements the loop's estimator dropped (out of order, duplicate or non-finite).
    dropped: AtomicU64,
    /// Rotation of E since the tare offset was taken, rad, f64 bits.
    tare_turned: AtomicU64,
    /// The tare offset is trusted (the core's hysteresis on `tare.max_turn`).
    tare_valid: AtomicBool,
    /// A core fault is latched.
    faulted: AtomicBool,
    /// Robot time of the last cycle, s, f64 bits.
    robot_t: AtomicU64,
    /// Robot time minus monotonic seconds since `WallClock` pairing, f64 bits; NaN before the loop.
    clock_offset: AtomicU64,
    /// The loop's indentation into the surface model, m, f64 bits; NaN when unknown. The probe
    /// thread hands it to the frame processor (the `Edges` localizer's hint).
    indentation: AtomicU64,
    over: AtomicBool,
}

fn store_f64(a: &AtomicU64, v: f64) {
    a.store(v.to_bits(), Ordering::Relaxed);
}

fn load_f64(a: &AtomicU64) -> f64 {
    f64::from_bits(a.load(Ordering::Relaxed))
}

/// Tells every thread of a run that it is over, on drop.
struct EndOfRun<'a> {
    status: &'a Status,
    shared: &'a WriterShared,
}

impl Drop for EndOfRun<'_> {
    fn drop(&mut self) {
        self.status.over.store(true, Ordering::SeqCst);
        self.shared.done.store(true, Ordering::Release);
    }
}

/// Robot and probe of a run (`probe: None`: the simulator's own stream).
#[derive(Clone, Copy)]
struct Target<'a> {
    robot: &'a RobotSpec,
    probe: Option<&'a ProbeSpec>,
}

/// The lock-free hand-offs of a run.
struct Queues<'q> {
    cycle_tx: heapless::spsc::Producer<'q, CycleRecord>,
    input_tx: heapless::spsc::Producer<'q, InputRecord>,
    m_tx: heapless::spsc::Producer<'q, Measurement>,
    m_rx: heapless::spsc::Consumer<'q, Measurement>,
}

/// Why a run failed.
#[derive(Debug)]
enum RunError {
    Usage(String),
    Failed(String),
}

/// Runs `contactus run`.
pub fn run(args: &RunArgs) -> ExitCode {
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    match run_inner(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(RunError::Usage(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(super::EXIT_USAGE)
        }
        Err(RunError::Failed(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(super::EXIT_FAILURE)
        }
    }
}

fn run_inner(args: &RunArgs) -> Result<(), RunError> {
    if args.print_config {
        // With --config, the values that file gives (merged onto its preset); else the defaults.
        let text = match &args.config {
            Some(path) => config::config_toml(
                &config::load(Some(path)).map_err(|e| RunError::Usage(format!("config: {e}")))?,
            ),
            None => config::defaults_toml(),
        };
        print!("{text}");
        return Ok(());
    }
    let Some(robot) = &args.robot else {
        return Err(RunError::Usage("--robot is required".into()));
    };
    let probe = args.probe.as_ref();
    if !args.sim_faults.is_empty() && !matches!(robot, RobotSpec::Sim(_)) {
        return Err(RunError::Usage("--sim-fault needs --robot sim".into()));
    }
    if probe.is_some() && args.sim_faults.iter().any(|f| f.fault.is_probe_side()) {
        return Err(RunError::Usage(
            "--sim-fault probe_*: the probe faults act on the simulator's own frame stream; drop --probe"
                .into(),
        ));
    }
    if probe.is_none() && !matches!(robot, RobotSpec::Sim(_)) && !args.check {
        return Err(RunError::Usage(
            "--probe is required with a real robot (igtl://HOST:PORT or replay:DIR)".into(),
        ));
    }
    // Everything that can be checked without the robot, before anything else.
    let mut cfg =
        config::load(args.config.as_deref()).map_err(|e| RunError::Usage(format!("config: {e}")))?;
    if let Some(m) = args.mode {
        config::set_mode(&mut cfg, if m == ModeArg::Baseline { Mode::Baseline } else { Mode::Proposed });
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(RunError::Usage("--duration must be a positive number of seconds".into()));
    }
    if !(args.replay_hz.is_finite() && args.replay_hz > 0.0 && args.replay_hz <= 1000.0) {
        return Err(RunError::Usage("--replay-hz must be in (0, 1000]".into()));
    }
    let replay = match probe {
        Some(ProbeSpec::Replay(dir)) => {
            Some(load_replay(dir, cfg.stream.max_rows, cfg.fan.is_some()).map_err(RunError::Usage)?)
        }
        _ => None,
    };

    let log_path = args.log.clone().unwrap_or_else(|| {
        let secs = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        PathBuf::from(format!("contactus-run-{secs}.mcap"))
    });
    let mut md = BTreeMap::new();
    md.insert("command".to_string(), std::env::args().collect::<Vec<_>>().join(" "));
    md.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
    md.insert("params".to_string(), serde_json::to_string(&cfg.params).unwrap_or_default());
    md.insert("mount_f_t_ee".to_string(), format!("{:?}", cfg.mount.f_t_ee()));
    md.insert("decimation".to_string(), cfg.telemetry.decimation.to_string());
    if let Some(fan) = &cfg.fan {
        md.insert("fan".to_string(), serde_json::to_string(fan).unwrap_or_default());
    }
    let log = LogWriter::create(&log_path, md).map_err(RunError::Failed)?;

    let mut cycle_q: Box<CycleQueue> = Box::new(heapless::spsc::Queue::new());
    let (cycle_tx, cycle_rx) = cycle_q.split();
    let mut input_q: Box<InputQueue> = Box::new(heapless::spsc::Queue::new());
    let (input_tx, input_rx) = input_q.split();
    let mut mq: Box<MeasurementQueue> = Box::new(heapless::spsc::Queue::new());
    let (m_tx, m_rx) = mq.split();
    let (notes_tx, notes_rx) = channel::<Note>();
    let shared = WriterShared::default();
    let status = Status::default();
    store_f64(&status.clock_offset, f64::NAN);
    store_f64(&status.indentation, f64::NAN);
    status.stale.store(true, Ordering::Relaxed);
    status.tare_valid.store(true, Ordering::Relaxed);
    let wall = WallClock::new();

    let result = std::thread::scope(|s| {
        let shared_ref = &shared;
        let probe_geometry = cfg.params.probe;
        let writer =
            s.spawn(move || run_writer(log, cycle_rx, input_rx, &notes_rx, shared_ref, Some(probe_geometry)));
        // Ends the other threads also if the session unwinds, so the scope can join them and
        // the log is finished on that path too.
        let _end = EndOfRun { status: &status, shared: &shared };
        let queues = Queues { cycle_tx, input_tx, m_tx, m_rx };
        let target = Target { robot, probe };
        let r = session(s, args, target, &cfg, replay, &wall, &status, queues, &notes_tx, &shared);
        let level = if r.is_ok() { "info" } else { "error" };
        let message = match &r {
            Ok(line) => format!("run ended: {line}"),
            Err(RunError::Usage(m) | RunError::Failed(m)) => format!("run failed: {m}"),
        };
        let _ = notes_tx.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
        status.over.store(true, Ordering::SeqCst);
        shared.done.store(true, Ordering::Release);
        let w = writer.join().unwrap_or_else(|_| Err("log writer panicked".into()));
        (r, w)
    });
    let (r, w) = result;
    let written = shared.written.load(Ordering::Relaxed);
    if w.is_ok() {
        eprintln!("log: {} ({written} cycle records)", log_path.display());
    }
    let log_failed = |e: &str| {
        let reaction = match cfg.telemetry.on_write_error {
            crate::config::OnWriteError::Stop => "the motion was stopped (torques ramped to zero)",
            crate::config::OnWriteError::Continue => "the motion went on unrecorded",
        };
        format!(
            "log {}: write failed: {e}; {reaction}; the file keeps what was written before (at most {written} cycle records, readable up to its last complete chunk)",
            log_path.display()
        )
    };
    match (r, w) {
        (Ok(line), Ok(())) => {
            println!("{line}");
            Ok(())
        }
        (Ok(line), Err(e)) => {
            println!("{line}");
            Err(RunError::Failed(log_failed(&e)))
        }
        (Err(e), Ok(())) => Err(e),
        (Err(e), Err(le)) => {
            eprintln!("error: {}", log_failed(&le));
            Err(e)
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn session<'s, 'e>(
    s: &'s std::thread::Scope<'s, 'e>,
    args: &'e RunArgs,
    target: Target<'e>,
    cfg: &'e RunConfig,
    replay: Option<Replay>,
    wall: &'e WallClock,
    status: &'e Status,
    queues: Queues<'e>,
    notes: &'e Sender<Note>,
    shared: &'e WriterShared,
) -> Result<String, RunError> {
    let event = |level: &'static str, message: String| {
        let _ = notes.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
    };
    let params = cfg.params;
    let mut ctrl = Controller::<SURFACE_CAPACITY>::new(&params)
        .map_err(|e| RunError::Usage(format!("parameters: {e:?}")))?;
    for p in &cfg.surface {
        ctrl.surface_mut().push(*p).map_err(|_| RunError::Usage("surface: too many points".into()))?;
    }

    // The arm. The simulator's frames go to the probe thread when it is the probe.
    let (frame_tx, frame_rx) = std::sync::mpsc::channel::<contactus_sim::bmode::Frame>();
    let mut sim_surface = None;
    let mut arm: Box<dyn TorqueArm + 'e> = match target.robot {
        RobotSpec::Fr3(_) => Box::new(NotConnected),
        RobotSpec::Sim(seed) => {
            // The simulated FR3 carries the configured mount and probe, so a rehearsal runs the
            // lab's geometry; the phantom is calibrated for that probe.
            let mut sc = SimConfig::paper(*seed);
            sc.arm.mount = contactus_sim::arm::Mount {
                f_t_ee: cfg.mount.f_t_ee(),
                e_c_p: params.probe.e_c_p,
                radius: params.probe.radius,
                span: params.probe.span,
            };
            sc.phantom = contactus_sim::phantom::PhantomParams::agar(0.0, &sc.arm.mount);
            sc.core = params;
            let own_stream = target.probe.is_none();
            let sink = move |f: contactus_sim::bmode::Frame| {
                if own_stream {
                    let _ = frame_tx.send(f);
                }
            };
            let budget = args.duration.map_or(u64::MAX, |d| (d * 2000.0) as u64 + 600_000);
            let mut sim = SimTorqueArm::new(sc, sink, budget)
                .map_err(|e| RunError::Usage(format!("simulator: {e}")))?;
            sim.set_faults(args.sim_faults.clone());
            sim.set_speed(match args.speed {
                Speed::Times(x) => Some(x),
                Speed::Max => None,
            });
            if cfg.surface.is_empty() {
                // The simulated phantom is the registered surface unless the configuration has one.
                for p in sim.sim().surface_points() {
                    ctrl.surface_mut()
                        .push(*p)
                        .map_err(|_| RunError::Usage("surface: too many points".into()))?;
                }
            }
            let low = sim.sim().lowest_point();
            sim_surface = Some(Vec3::new(low.x, low.y, sim.sim().surface_z()));
            Box::new(sim)
        }
    };

    // Probe and status threads start now, before `Fr3::connect`: the stream is connected by the
    // time the motion starts, and they do not inherit the realtime priority franka-rs gives
    // the connecting thread (the log writer was started before too).
    let Queues { mut cycle_tx, mut input_tx, m_tx, mut m_rx } = queues;
    let processor = ctrl.frame_processor();
    let probe = target.probe.cloned();
    let (replay_hz, stamps, hello) = (args.replay_hz, cfg.stream.timestamps, cfg.stream.igtl_hello);
    let frames_every = cfg.telemetry.frames_every;
    let fan = cfg.fan;
    // Virtual time (the simulator at `--speed max`): the frame images wait for the writer too.
    let images_wait = matches!(target.robot, RobotSpec::Sim(_)) && args.speed == Speed::Max;
    let probe_thread = s.spawn(move || {
        let src = match (replay, probe) {
            (Some(r), _) => Source::Replay(r, replay_hz),
            (None, Some(p)) => Source::Igtl(p),
            (None, None) => Source::Sim(frame_rx),
        };
        let images = Images { every: frames_every, wait_for_writer: images_wait };
        probe_loop(src, stamps, hello, fan, processor, m_tx, wall, status, notes, images, shared);
    });
    let watch = StreamWatch {
        max_turn: params.tare.max_turn,
        ff: params.law.wrench_feedforward,
        baseline: params.law.mode == Mode::Baseline,
        ..StreamWatch::default()
    };
    let status_thread = s.spawn(move || status_loop(status, wall, notes, watch));

    let outcome = (|| {
        if let RobotSpec::Fr3(address) = target.robot {
            event("info", format!("connecting to {address}"));
            let fr3 = Fr3Config {
                address: address.clone(),
                realtime: if args.realtime == RealtimeArg::Ignore {
                    Realtime::Ignore
                } else {
                    Realtime::Enforce
                },
                f_t_ee: cfg.mount.f_t_ee(),
                collision: cfg.robot.collision(),
                auto_recover: cfg.robot.auto_recover,
                limit_rate: cfg.robot.limit_rate,
                cutoff_hz: cfg.robot.cutoff_hz,
                load: cfg.robot.load.map(|l| l.load()),
            };
            arm = Box::new(Fr3::connect(fr3).map_err(|e| RunError::Failed(e.to_string()))?);
            let c = cfg.robot.collision();
            event(
                "info",
                format!(
                    "collision thresholds set: torque lower {:?} upper {:?} N m, force lower {:?} upper {:?} N, N m",
                    c.lower_torque, c.upper_torque, c.lower_force, c.upper_force
                ),
            );
            if let Some(l) = &cfg.robot.load {
                event(
                    "info",
                    format!(
                        "load set: {:.3} kg, centre of mass {:?} m (flange), inertia {:?} kg m^2",
                        l.mass, l.com, l.inertia
                    ),
                );
            }
        }
        let start = arm.read_state().map_err(|e| RunError::Failed(e.to_string()))?;
        let bias = contactus_core::types::Vec6::from(params.tare.initial);
        let preflight = contactus_core::preflight::preflight(&start.input, &bias, cfg.limits.rest_force_max);
        if args.check {
            let seconds = args.duration.unwrap_or(3.0);
            event("info", format!("{}: health check for {seconds:.1} s, no motion", arm.name()));
            return Ok(Outcome::Check(health_check(arm.as_mut(), preflight, seconds)));
        }
        preflight.map_err(|e| RunError::Failed(format!("refusing to start: {e}")))?;
        let origin = plan_origin(&params, cfg, &start.input, sim_surface);
        let plan = Plan::for_task(args.task.into(), &params.probe, &start.input, origin);
        let duration = args.duration.or_else(|| plan.duration());
        let horizon = duration.unwrap_or(PLAN_CHECK_HORIZON);
        check_plan(cfg, &start.input, &plan, horizon).map_err(RunError::Failed)?;
        let (reference, _) = plan.at(0.0);
        event(
            "info",
            format!(
                "{}: task {:?} for {}, first p_d = [{:.4}, {:.4}, {:.4}] m, mode {:?}",
                arm.name(),
                args.task,
                duration.map_or("until Ctrl-C".to_string(), |d| format!("{d:.1} s")),
                reference.o_p_d.x,
                reference.o_p_d.y,
                reference.o_p_d.z,
                params.law.mode
            ),
        );
        if STOP.load(Ordering::SeqCst) {
            return Err(RunError::Failed("interrupted before the motion started".into()));
        }
        // What `contactus replay` needs besides the per-cycle records.
        let replay = ReplaySetup {
            params,
            surface: ctrl.surface().points().to_vec(),
            task: args.task,
            start: start.input.to_array().to_vec(),
            origin: origin.into(),
            duration,
            decimation: cfg.telemetry.decimation,
        };
        let _ = notes.send(Note::Metadata("contactus.replay".into(), replay.to_metadata()));
        let t0 = Instant::now();
        let mut lp = HostLoop {
            body: Box::new(LoopBody::new(ctrl, plan, duration, cfg.telemetry.decimation)),
            status,
            wall,
            shared,
            stop_on_log_error: cfg.telemetry.on_write_error == crate::config::OnWriteError::Stop,
            taken: 0,
            // Robot time is virtual only on the simulator at `--speed max`: there the callback
            // may wait for the log writer instead of dropping records it cannot keep up with.
            wait_for_writer: matches!(target.robot, RobotSpec::Sim(_)) && args.speed == Speed::Max,
        };
        let r = arm.run(&mut |a: &ArmState| lp.cycle(a, &mut m_rx, &mut cycle_tx, &mut input_tx));
        let wall_s = t0.elapsed().as_secs_f64();
        Ok(Outcome::Motion(r, lp.body.fault(), wall_s))
    })();

    status.over.store(true, Ordering::SeqCst);
    drop(arm);
    let _ = probe_thread.join();
    let _ = status_thread.join();
    let (r, fault, wall_s) = match outcome? {
        Outcome::Check(Ok(report)) => return Ok(report),
        Outcome::Check(Err(report)) => return Err(RunError::Failed(report)),
        Outcome::Motion(r, fault, wall_s) => (r, fault, wall_s),
    };
    let counts = format!(
        "frames {}, rejected {}, lost {}, dropped by the loop {}",
        status.frames.load(Ordering::Relaxed),
        status.rejected.load(Ordering::Relaxed),
        status.lost.load(Ordering::Relaxed) + status.handoff_full.load(Ordering::Relaxed),
        status.dropped.load(Ordering::Relaxed)
    );
    match r {
        Ok(sum) => {
            let line = summary_line(&sum, wall_s, &counts);
            if sum.min_success_rate < SUCCESS_WARN {
                let _ = notes.send(Note::Event(Event {
                    wall_ns: wall.now_ns(),
                    level: "warn",
                    message: format!(
                        "command success rate fell to {:.2} during the motion (below {SUCCESS_WARN})",
                        sum.min_success_rate
                    ),
                }));
            }
            if let Some(f) = fault {
                Err(RunError::Failed(format!("core safety fault {f:?}; torques ramped to zero; {line}")))
            } else {
                Ok(line)
            }
        }
        Err(e) => {
            let cycles = status.cycles.load(Ordering::Relaxed);
            Err(RunError::Failed(format!("{e} (after {cycles} cycles, {wall_s:.2} s; {counts})")))
        }
    }
}

/// What `contactus replay` needs besides the per-cycle input records: the controller's
/// parameters and surface, and the plan (task, start state, surface-frame origin), as the
/// `contactus.replay` metadata record (JSON values; f64 round-trip exactly).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReplaySetup {
    /// Core parameters.
    pub params: contactus_core::Params,
    /// Surface points given to the controller, O, m.
    pub surface: Vec<[f64; 3]>,
    /// The task.
    pub task: Task,
    /// `RobotInput::to_array` of the start state the plan was made from.
    pub start: Vec<f64>,
    /// Origin of the plan's surface frame, O, m.
    pub origin: [f64; 3],
    /// The motion's duration, s (`None`: until stopped).
    pub duration: Option<f64>,
    /// Telemetry decimation.
    pub decimation: u32,
}

impl ReplaySetup {
    /// As metadata entries (one JSON value per key).
    #[must_use]
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut md = BTreeMap::new();
        if let Ok(serde_json::Value::Object(m)) = serde_json::to_value(self) {
            for (k, v) in m {
                md.insert(k, v.to_string());
            }
        }
        md
    }

    /// From [`ReplaySetup::to_metadata`]'s entries.
    ///
    /// # Errors
    /// A missing key or a value that does not parse, named.
    pub fn from_metadata(md: &BTreeMap<String, String>) -> Result<Self, String> {
        let mut m = serde_json::Map::new();
        for (k, v) in md {
            let value = serde_json::from_str(v).map_err(|e| format!("replay metadata `{k}`: {e}"))?;
            m.insert(k.clone(), value);
        }
        serde_json::from_value(serde_json::Value::Object(m)).map_err(|e| format!("replay metadata: {e}"))
    }
}

/// How a session ended before its summary.
enum Outcome {
    /// A motion ran (or the robot refused it): its result, the core's fault, wall seconds.
    Motion(Result<RunSummary, contactus_fr3::ArmError>, Option<contactus_core::safety::Fault>, f64),
    /// `--check`: the report, `Err` when a check failed.
    Check(Result<String, String>),
}

/// `--check`: reads the state for `seconds` without motion and judges what a motion needs.
/// Checks (each printed with its measurement): the start checks (`contactus_core::preflight`);
/// the robot clock advances on every read (no stall, no step back) with fewer than 1 % of
/// periods longer than 1.5 ms and none over 20 ms; the force noise at rest below 2 N (std).
/// The command success rate is reported, not judged (no command is sent).
fn health_check(
    arm: &mut dyn TorqueArm,
    preflight: Result<(), contactus_core::preflight::PreflightError>,
    seconds: f64,
) -> Result<String, String> {
    let cap = (seconds * 1000.0).ceil() as usize + 100;
    let mut states: Vec<(f64, f64, [f64; 3])> = Vec::with_capacity(cap);
    let t0 = Instant::now();
    let read = arm.monitor(&mut |a: &ArmState| {
        let f = [a.input.o_f_ext[0], a.input.o_f_ext[1], a.input.o_f_ext[2]];
        if states.len() < states.capacity() {
            states.push((a.input.t, a.success_rate, f));
        }
        states.first().is_none_or(|s| a.input.t - s.0 < seconds) && !STOP.load(Ordering::Relaxed)
    });
    let wall = t0.elapsed().as_secs_f64();
    let n = read.map_err(|e| format!("health check: reading the state failed: {e}"))?;
    let mut lines = Vec::new();
    let mut ok = true;
    // `Some(pass)` judges, `None` only informs.
    let mut note = |pass: Option<bool>, what: String| {
        ok &= pass.unwrap_or(true);
        let tag = match pass {
            Some(true) => "ok  ",
            Some(false) => "FAIL",
            None => "info",
        };
        lines.push(format!("{tag} {what}"));
    };
    note(
        Some(preflight.is_ok()),
        match preflight {
            Ok(()) => "start checks: state finite, Jacobian of full rank, rest force near the bias".into(),
            Err(e) => format!("start checks: {e}"),
        },
    );
    let dts: Vec<f64> = states.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let stalls = dts.iter().filter(|d| d.is_nan() || **d <= 0.0).count();
    let long = dts.iter().filter(|d| **d > 1.5e-3).count();
    let max_dt = dts.iter().copied().fold(0.0, f64::max);
    let mut jitter: Vec<f64> = dts.iter().map(|d| (d - 1e-3).abs()).collect();
    jitter.sort_by(f64::total_cmp);
    let p99 = jitter.get(jitter.len().saturating_mul(99) / 100).copied().unwrap_or(0.0);
    let robot_s = states.last().zip(states.first()).map_or(0.0, |(l, f)| l.0 - f.0);
    note(
        None,
        format!(
            "read {n} states in {wall:.2} s wall, {robot_s:.2} s robot time ({:.0} states/s wall)",
            n as f64 / wall.max(1e-9)
        ),
    );
    note(Some(stalls == 0), format!("robot clock: {stalls} reads without progress"));
    note(
        Some((long as f64) < 0.01 * dts.len().max(1) as f64 && max_dt < 0.02),
        format!(
            "periods: {long} of {} longer than 1.5 ms, longest {:.1} ms, p99 jitter {:.3} ms",
            dts.len(),
            max_dt * 1e3,
            p99 * 1e3
        ),
    );
    let mut sr: Vec<f64> = states.iter().map(|s| s.1).collect();
    sr.sort_by(f64::total_cmp);
    note(
        None,
        format!(
            "command success rate min {:.3} median {:.3} (no command is sent during the check)",
            sr.first().copied().unwrap_or(f64::NAN),
            sr.get(sr.len() / 2).copied().unwrap_or(f64::NAN)
        ),
    );
    let m = states.len().max(1) as f64;
    let mean: [f64; 3] = std::array::from_fn(|i| states.iter().map(|s| s.2[i]).sum::<f64>() / m);
    let var = states.iter().map(|s| (0..3).map(|i| (s.2[i] - mean[i]).powi(2)).sum::<f64>()).sum::<f64>() / m;
    note(
        Some(var.sqrt() < 2.0),
        format!(
            "wrench at rest: bias [{:.2}, {:.2}, {:.2}] N, noise {:.3} N (std of the force)",
            mean[0],
            mean[1],
            mean[2],
            var.sqrt()
        ),
    );
    let report = format!(
        "health check {}:
  {}",
        if ok { "passed" } else { "FAILED" },
        lines.join(
            "
  "
        )
    );
    if ok { Ok(report) } else { Err(report) }
}

/// The arm slot before `Fr3::connect`: every call fails.
struct NotConnected;

impl TorqueArm for NotConnected {
    fn name(&self) -> String {
        "not connected".into()
    }
    fn read_state(&mut self) -> Result<ArmState, contactus_fr3::ArmError> {
        Err(contactus_fr3::ArmError::NotReady("not connected".into()))
    }
    fn run(
        &mut self,
        _: &mut dyn FnMut(&ArmState) -> Command,
    ) -> Result<RunSummary, contactus_fr3::ArmError> {
        Err(contactus_fr3::ArmError::NotReady("not connected".into()))
    }
    fn monitor(&mut self, _: &mut dyn FnMut(&ArmState) -> bool) -> Result<u64, contactus_fr3::ArmError> {
        Err(contactus_fr3::ArmError::NotReady("not connected".into()))
    }
}

fn summary_line(sum: &RunSummary, wall_s: f64, counts: &str) -> String {
    let rate = if wall_s > 0.0 { sum.cycles as f64 / wall_s } else { 0.0 };
    format!(
        "run: cycles {}, robot time {:.3} s, wall {:.3} s, loop rate {:.0} Hz, \
         control_command_success_rate min {:.3} last {:.3}, {counts}",
        sum.cycles, sum.robot_time, wall_s, rate, sum.min_success_rate, sum.last_success_rate
    )
}

/// The plan of a task. The surface frame is `task.surface_origin`; unset, the simulator's
/// phantom surface under the start's lowest point (`--robot sim`), or the surface 5 mm (the
/// protocols' hover height) below the probe's arc point at `theta_C = 0` on a robot; aligned
/// with the start pose.
fn plan_origin(
    p: &contactus_core::Params,
    cfg: &RunConfig,
    start: &RobotInput,
    sim_surface: Option<Vec3>,
) -> Vec3 {
    let (o_p_c, _) = contact_pose(&p.probe, &start.o_p_e, &start.o_r_e, 0.0);
    cfg.task
        .surface_origin
        .map(Vec3::from)
        .or(sim_surface)
        .unwrap_or_else(|| o_p_c - Vec3::z() * plan::HOVER_HEIGHT)
}

/// The core's limit check before motion ([`contactus_core::plan::check_plan`]), with the box
/// and the speed limit in the message.
fn check_plan(cfg: &RunConfig, start: &RobotInput, plan: &Plan, horizon: f64) -> Result<(), String> {
    let l = &cfg.limits;
    plan::check_plan(l, start, plan, horizon).map_err(|e| {
        let fmt = |p: &[f64; 3]| format!("[{:.3}, {:.3}, {:.3}]", p[0], p[1], p[2]);
        match e {
            plan::PlanError::TooFast { .. } => format!("limits: {e} ({} m/s)", l.max_speed),
            _ => format!("limits: {e} {} .. {} m", fmt(&l.workspace_min), fmt(&l.workspace_max)),
        }
    })
}

/// The host's torque callback: the core's loop body plus what only the host has (clocks,
/// status atomics, the log queue). No allocation, no lock, no I/O.
struct HostLoop<'a> {
    body: Box<LoopBody<SURFACE_CAPACITY>>,
    status: &'a Status,
    wall: &'a WallClock,
    shared: &'a WriterShared,
    /// `telemetry.on_write_error = "stop"`: a failed log write stops the motion like Ctrl-C.
    stop_on_log_error: bool,
    /// Measurements the controller has taken from its queue so far (accepted + dropped).
    taken: u32,
    /// The simulator at `--speed max`: a full log queue pauses the (virtual-time) motion until
    /// the writer has room, for at most [`WRITER_WAIT`]; never on a real robot.
    wait_for_writer: bool,
}

/// Longest a simulated cycle waits for room in the log queues before it drops a record.
const WRITER_WAIT: Duration = Duration::from_secs(2);

impl HostLoop<'_> {
    /// One 1 kHz cycle.
    fn cycle(
        &mut self,
        a: &ArmState,
        m_rx: &mut heapless::spsc::Consumer<'_, Measurement>,
        cycle_tx: &mut heapless::spsc::Producer<'_, CycleRecord>,
        input_tx: &mut heapless::spsc::Producer<'_, InputRecord>,
    ) -> Command {
        let now = Instant::now();
        let status = self.status;
        store_f64(&status.clock_offset, a.input.t - self.wall.secs(now));
        let stop = STOP.load(Ordering::Relaxed)
            || (self.stop_on_log_error && self.shared.failed.load(Ordering::Relaxed));
        let c = self.body.cycle(a, m_rx, stop);
        let taken = c.output.diag.measurements.wrapping_add(self.body.controller().dropped_measurements());
        let drained = u8::try_from(taken.wrapping_sub(self.taken)).unwrap_or(u8::MAX);
        self.taken = taken;
        let (finish, tau) = match c.command {
            Command::Finish => (true, c.tau),
            Command::Torques(t) => (false, t),
        };
        let input = InputRecord {
            wall_ns: self.wall.at_ns(now),
            cycle: c.cycle,
            input: a.input,
            success_rate: a.success_rate,
            stop,
            drained,
            finish,
            tau,
        };
        if self.wait_for_writer && !self.shared.failed.load(Ordering::Relaxed) {
            let t0 = Instant::now();
            while !(input_tx.ready() && cycle_tx.ready()) && t0.elapsed() < WRITER_WAIT {
                std::thread::yield_now();
            }
        }
        if input_tx.enqueue(input).is_err() {
            self.shared.inputs_dropped.fetch_add(1, Ordering::Relaxed);
        }
        if let Some(rec) = c.record
            && CycleRecord::encode(self.wall.at_ns(now), &rec).is_none_or(|r| cycle_tx.enqueue(r).is_err())
        {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
        let d = &c.output.diag;
        // The loop's state first, the cycle count last: a reader that sees a cycle count sees
        // that cycle's state.
        status.stale.store(d.estimate.stale, Ordering::Relaxed);
        status.faulted.store(d.fault.is_some(), Ordering::Relaxed);
        status.tare_valid.store(d.tare_valid, Ordering::Relaxed);
        store_f64(&status.robot_t, a.input.t);
        store_f64(&status.theta, d.theta);
        store_f64(&status.force, d.o_f_tared.fixed_rows::<3>(0).norm());
        store_f64(&status.success, a.success_rate);
        status.contact.store(d.estimate.contact, Ordering::Relaxed);
        status.dropped.store(u64::from(self.body.controller().dropped_measurements()), Ordering::Relaxed);
        store_f64(&status.tare_turned, d.tare_turned);
        store_f64(&status.indentation, d.indentation.unwrap_or(f64::NAN));
        status.cycles.store(c.cycle, Ordering::Release);
        c.command
    }
}

/// Below this `control_command_success_rate` the status thread logs a warning (once, until it
/// is back above [`SUCCESS_OK`]): the FCI stops the robot after 20 lost commands in a row.
const SUCCESS_WARN: f64 = 0.9;
/// The success rate at which a warning is cleared.
const SUCCESS_OK: f64 = 0.95;

fn status_loop(status: &Status, wall: &WallClock, notes: &Sender<Note>, mut stream: StreamWatch) {
    let tty = std::io::stderr().is_terminal();
    let mut warned = false;
    let period = Duration::from_millis(if tty { 250 } else { 1000 });
    let mut last = (Instant::now(), 0u64);
    let mut next = Instant::now() + period;
    while !status.over.load(Ordering::Relaxed) {
        // Short sleeps, so the end of the run is never waiting for this thread.
        std::thread::sleep(Duration::from_millis(20));
        for (level, message) in stream.watch(status, false) {
            let _ = notes.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
        }
        let success = load_f64(&status.success);
        if status.cycles.load(Ordering::Relaxed) > 100 && (success < SUCCESS_WARN) != warned {
            warned = !warned;
            let (level, message) = if warned {
                (
                    "warn",
                    format!(
                        "command success rate {success:.2} below {SUCCESS_WARN}: commands are lost on the way to the robot, which stops after 20 lost in a row (communication_constraints_violation); check the network link and the realtime kernel"
                    ),
                )
            } else if success >= SUCCESS_OK {
                ("info", format!("command success rate back at {success:.2}"))
            } else {
                warned = true;
                continue;
            };
            let _ = notes.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
        }
        if Instant::now() < next {
            continue;
        }
        next += period;
        let cycles = status.cycles.load(Ordering::Relaxed);
        if cycles == 0 {
            continue;
        }
        let now = Instant::now();
        let rate = (cycles - last.1) as f64 / now.duration_since(last.0).as_secs_f64().max(1e-9);
        last = (now, cycles);
        let line = format!(
            "contact {:<3} theta_C {:+.3} rad  |F| {:5.1} N  loop {:4.0} Hz  success {:.2}  frames {} lost {} rejected {}{}",
            if status.contact.load(Ordering::Relaxed) { "yes" } else { "no" },
            load_f64(&status.theta),
            load_f64(&status.force),
            rate,
            load_f64(&status.success),
            status.frames.load(Ordering::Relaxed),
            status.lost.load(Ordering::Relaxed),
            status.rejected.load(Ordering::Relaxed),
            if status.stale.load(Ordering::Relaxed) { "  STALE" } else { "" },
        );
        if tty {
            eprint!("\r{line}   ");
        } else {
            eprintln!("{line}");
        }
    }
    for (level, message) in stream.watch(status, true) {
        let _ = notes.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
    }
    if tty {
        eprintln!();
    }
}

/// What the status thread says about the probe stream as the loop sees it (the stale and
/// fresh transitions, the measurements and hand-offs lost) and about the tare's validity.
/// Each kind is logged at most once per [`WATCH_EVERY`] of robot time (a sender that
/// duplicates every frame, or a frame interval at the stale limit, gives one event per second
/// with counts, not one per frame); a change held past that is reported then, and what is
/// pending at the end of the run is reported at the end.
#[derive(Debug, Default)]
struct StreamWatch {
    /// The loop has seen a fresh stream since the start.
    seen: bool,
    /// Stale state last reported.
    stale: bool,
    dropped: u64,
    full: u64,
    tare_invalid: bool,
    /// Robot time each kind was last reported at, s: stale, losses, tare.
    last: [Option<f64>; 3],
    /// `tare.max_turn`, rad.
    max_turn: f64,
    /// Feed-forward on; the baseline mode (fixed offset).
    ff: bool,
    baseline: bool,
}

/// Shortest interval between two events of one kind from the status thread, robot s.
const WATCH_EVERY_S: f64 = 1.0;

/// Shortest interval between two frame-size refusal events, wall time.
const WATCH_EVERY: Duration = Duration::from_secs(1);

impl StreamWatch {
    /// `final_`: the end of the run, report whatever differs.
    fn due(&mut self, kind: usize, now: f64, final_: bool) -> bool {
        let Some(slot) = self.last.get_mut(kind) else { return false };
        if !final_
            && slot.is_some_and(|t| {
                matches!((now - t).partial_cmp(&WATCH_EVERY_S), Some(std::cmp::Ordering::Less) | None)
            })
        {
            return false;
        }
        *slot = Some(now);
        true
    }

    fn watch(&mut self, status: &Status, final_: bool) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        // Before the first cycle there is no loop state; in a latched fault the estimator
        // reports "stale" without the stream being so.
        if status.cycles.load(Ordering::Acquire) == 0 || status.faulted.load(Ordering::Relaxed) {
            return out;
        }
        let now = load_f64(&status.robot_t);
        let stale = status.stale.load(Ordering::Relaxed);
        if !stale && !self.seen {
            self.seen = true;
            self.stale = false;
            out.push(("info", "probe stream fresh: the loop has its first measurement".to_string()));
        } else if self.seen && stale != self.stale && self.due(0, now, final_) {
            self.stale = stale;
            out.push(if stale {
                (
                    "warn",
                    "probe stream stale: no new measurement within estimator.stale_after; the image is ignored (geometric contact point) and the tare is frozen".to_string(),
                )
            } else {
                ("info", "probe stream fresh again".to_string())
            });
        }
        let dropped = status.dropped.load(Ordering::Relaxed);
        let full = status.handoff_full.load(Ordering::Relaxed);
        if (dropped > self.dropped || full > self.full) && self.due(1, now, final_) {
            if dropped > self.dropped {
                out.push((
                    "warn",
                    format!(
                        "probe stream: {} measurement(s) dropped by the loop as out of order, duplicate or non-finite ({dropped} in all)",
                        dropped - self.dropped
                    ),
                ));
            }
            if full > self.full {
                out.push((
                    "warn",
                    format!(
                        "probe stream: {} measurement(s) not handed to the loop, its queue was full ({full} in all)",
                        full - self.full
                    ),
                ));
            }
            self.dropped = dropped;
            self.full = full;
        }
        let invalid = !status.tare_valid.load(Ordering::Relaxed);
        if invalid != self.tare_invalid && self.due(2, now, final_) {
            self.tare_invalid = invalid;
            let turned = load_f64(&status.tare_turned).to_degrees();
            let reaction = match (self.ff, self.baseline) {
                (true, false) => {
                    "wrench feed-forward faded out until the next tare (lift off, then touch down again)"
                }
                (true, true) => {
                    "wrench feed-forward faded out (the baseline keeps its fixed offset: re-zero the sensor at rest)"
                }
                (false, false) => {
                    "the next tare is at the next contact onset (lift off, then touch down again)"
                }
                (false, true) => "the baseline keeps its fixed offset: re-zero the sensor at rest",
            };
            out.push(if invalid {
                ("warn", format!("tare invalid: E has turned {turned:.0} deg since the offset was taken (tare.max_turn {:.0} deg); {reaction}", self.max_turn_deg()))
            } else {
                ("info", format!("tare valid again ({turned:.0} deg from its posture)"))
            });
        }
        out
    }

    fn max_turn_deg(&self) -> f64 {
        self.max_turn.to_degrees()
    }
}

/// Frame files of a replay directory, read once before the run.
#[derive(Debug)]
struct Replay {
    files: Vec<(PathBuf, Vec<u8>)>,
    max_rows: usize,
    /// The files are fan images (wider than scan-line frames may be).
    fan: bool,
}

fn load_replay(dir: &Path, max_rows: usize, fan: bool) -> Result<Replay, String> {
    let rd = std::fs::read_dir(dir).map_err(|e| format!("replay: cannot read {}: {e}", dir.display()))?;
    let mut paths: Vec<PathBuf> = rd
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.extension()
                .and_then(|x| x.to_str())
                .is_some_and(|x| x.eq_ignore_ascii_case("pgm") || x.eq_ignore_ascii_case("png"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(format!("replay: no .pgm or .png files in {}", dir.display()));
    }
    let mut files = Vec::new();
    for p in paths {
        let bytes = image_io::read_image_file(&p).map_err(|e| format!("replay: {}: {e}", p.display()))?;
        image_io::decode_image_limited(&bytes, max_rows, replay_max_cols(fan))
            .map_err(|e| format!("replay: {}: {e}", p.display()))?;
        files.push((p, bytes));
    }
    Ok(Replay { files, max_rows, fan })
}

/// Widest replayed file: a scan-line frame's `MAX_COLUMNS`, or a fan image's.
fn replay_max_cols(fan: bool) -> usize {
    if fan { crate::fan::MAX_FAN_SIDE } else { contactus_core::frame::MAX_COLUMNS }
}

/// The probe thread's fan stage (`[image.fan]`): fan images in, scan-line frames out. The
/// table and the output buffers are made once, for the configured size or else the first
/// frame's; after that a frame costs the resampling and no allocation. A frame of another
/// size, or one for which no table can be built, is refused with an event.
struct FanStage {
    section: FanSection,
    table: Option<FanTable>,
    /// The frame size for which building the table failed, and why (not retried).
    unusable: Option<((usize, usize), String)>,
    out_u8: Vec<u8>,
    out_u16: Vec<u16>,
    out_f32: Vec<f32>,
    /// The stream's physical spacing (OpenIGTLink IMAGE header or metadata), mm per pixel:
    /// fills `spacing_mm` when the configuration leaves it unset.
    stream_spacing: Option<[f64; 2]>,
}

impl FanStage {
    fn new(section: FanSection) -> Self {
        let mut stage = Self {
            section,
            table: None,
            unusable: None,
            out_u8: Vec::new(),
            out_u16: Vec::new(),
            out_f32: Vec::new(),
            stream_spacing: None,
        };
        if let (Some(w), Some(h)) = (section.width, section.height) {
            // Checked when the configuration was loaded; an error here is reported per frame.
            let _ = stage.build(w, h);
        }
        stage
    }

    fn build(&mut self, width: usize, height: usize) -> Result<(), String> {
        let s = &self.section;
        let geometry = match (s.spacing_mm, self.stream_spacing) {
            (Some(v), _) => s.geometry_with_spacing(v.xz()),
            (None, Some(v)) => s.geometry_with_spacing(v),
            // Not remembered as unusable: a later frame may carry the spacing.
            (None, None) => {
                return Err("image.fan.spacing_mm is not set and the frames carry no physical spacing (OpenIGTLink IMAGE header or metadata): set spacing_mm".into());
            }
        };
        match FanTable::new(&geometry, width, height, s.lines, s.samples) {
            Ok(t) => {
                let n = s.lines * s.samples;
                (self.out_u8, self.out_u16, self.out_f32) = (vec![0; n], vec![0; n], vec![0.0; n]);
                self.table = Some(t);
                Ok(())
            }
            Err(e) => {
                let why = format!("image.fan does not fit the {width}x{height} frames: {e}");
                self.unusable = Some(((width, height), why.clone()));
                Err(why)
            }
        }
    }

    /// What the stage makes of the stream's spacing (`Ok`: physical, mm per pixel; `Err`: why
    /// not), as an event line `(level, message)`; `from` says where it was read. Before the
    /// table is built, a physical spacing fills an unset `spacing_mm`.
    fn stream_spacing(
        &mut self,
        spacing: Result<[f64; 2], String>,
        from: &str,
        origin: [f64; 3],
    ) -> (&'static str, String) {
        let configured = self.section.spacing_mm.map(crate::config::SpacingValue::xz);
        let origin = format!("first pixel at ({:.3}, {:.3}, {:.3}) mm", origin[0], origin[1], origin[2]);
        match (configured, spacing) {
            (None, Ok(v)) if self.table.is_none() => {
                self.stream_spacing = Some(v);
                (
                    "info",
                    format!("image.fan: spacing {v:?} mm from {from} used (spacing_mm not set); {origin}"),
                )
            }
            (None, Ok(v)) => (
                "warn",
                format!(
                    "image.fan: spacing {v:?} mm from {from} ignored: the table was built with {:?} mm",
                    self.stream_spacing
                ),
            ),
            (None, Err(why)) => (
                "warn",
                format!(
                    "image.fan: the spacing from {from} is ignored: {why}; frames are refused until image.fan.spacing_mm is set"
                ),
            ),
            (Some(c), Ok(v)) if v.iter().zip(&c).all(|(a, b)| (a - b).abs() <= 0.01 * b) => (
                "info",
                format!(
                    "image.fan: spacing {v:?} mm from {from} agrees with spacing_mm {c:?} (used); {origin}"
                ),
            ),
            (Some(c), Ok(v)) => (
                "warn",
                format!(
                    "image.fan: spacing {v:?} mm from {from} differs from spacing_mm {c:?}; the configuration's is used"
                ),
            ),
            (Some(c), Err(why)) => (
                "info",
                format!("image.fan: the spacing from {from} is ignored: {why}; spacing_mm {c:?} used"),
            ),
        }
    }

    /// Resamples a fan frame of `cols x rows` (row-major) into the stage's buffers.
    fn convert(&mut self, pixels: PixelsRef<'_>, rows: usize, cols: usize) -> Result<FrameData<'_>, String> {
        if self.table.is_none() {
            match &self.unusable {
                Some((size, why)) if *size == (cols, rows) => return Err(why.clone()),
                _ => self.build(cols, rows)?,
            }
        }
        let Some(table) = &self.table else { return Err("image.fan: no table".into()) };
        table.check_size(cols, rows).map_err(|e| format!("frame refused: {e}"))?;
        let r = match pixels {
            PixelsRef::U8(p) => table.convert(p, &mut self.out_u8).map(|()| PixelsRef::U8(&self.out_u8)),
            PixelsRef::U16(p) => table.convert(p, &mut self.out_u16).map(|()| PixelsRef::U16(&self.out_u16)),
            PixelsRef::F32(p) => table.convert(p, &mut self.out_f32).map(|()| PixelsRef::F32(&self.out_f32)),
        };
        let pixels = r.map_err(|e| format!("frame refused: {e}"))?;
        Ok(FrameData { pixels, rows: table.samples(), cols: table.lines(), layout: Layout::ScanLineMajor })
    }
}

enum Source {
    Igtl(ProbeSpec),
    Replay(Replay, f64),
    /// The simulator's own stream: frames stamped with their acquisition time (robot clock).
    Sim(std::sync::mpsc::Receiver<contactus_sim::bmode::Frame>),
}

/// Which frames the probe thread sends to the log as images.
struct Images {
    /// Every `every`-th frame of the accepted size (0: none).
    every: u32,
    /// Robot time is virtual (the simulator at `--speed max`): when the writer is behind on
    /// images, wait for it (at most [`WRITER_WAIT`]) instead of skipping the image, as the
    /// loop does for its records.
    wait_for_writer: bool,
}

/// The probe thread: frames -> measurements, until the run is over.
#[allow(clippy::too_many_arguments)]
fn probe_loop(
    src: Source,
    stamps: Timestamps,
    hello: bool,
    fan: Option<FanSection>,
    mut processor: FrameProcessor,
    mut tx: heapless::spsc::Producer<'_, Measurement>,
    wall: &WallClock,
    status: &Status,
    notes: &Sender<Note>,
    images: Images,
    shared: &WriterShared,
) {
    let frames_every = images.every;
    // Frames logged as images: every `frames_every`-th of the accepted size.
    let mut shown = 0u32;
    // `t_robot`: the acquisition time on the robot clock when the source knows it (the
    // simulator); otherwise the arrival instant is mapped onto the robot clock.
    // The first frame's size is the stream's: the contact threshold (a column sum) and the
    // column-to-angle map hold for it only, so frames of another size are refused and counted,
    // with one event per change (a depth or line-density change on the scanner mid-run).
    let mut shape = ShapeGuard::new();
    // The refused size last logged (one event per change).
    let mut refused_shape: Option<FrameShape> = None;
    // At most one refusal event per second (frames alternating between sizes).
    let mut refusal_logged: Option<Instant> = None;
    let mut hand_off = |processor: &mut FrameProcessor,
                        frame: FrameData<'_>,
                        at: Instant,
                        t_robot: Option<f64>| {
        match shape.check(frame.rows, frame.cols) {
            Err(refused) => {
                status.rejected.fetch_add(1, Ordering::Relaxed);
                if refused_shape != Some(refused.found)
                    && refusal_logged.is_none_or(|t| at.duration_since(t) >= WATCH_EVERY)
                {
                    refused_shape = Some(refused.found);
                    refusal_logged = Some(at);
                    let _ = notes.send(Note::Event(Event {
                        wall_ns: wall.at_ns(at),
                        level: "warn",
                        message: format!(
                            "{refused}: frames of the new size are refused (the contact threshold and the column-to-angle map hold for the first size); restart the run after changing the scanner's depth or line density"
                        ),
                    }));
                }
                return;
            }
            Ok(ShapeCheck::Recovered) => {
                refused_shape = None;
                let _ = notes.send(Note::Event(Event {
                    wall_ns: wall.at_ns(at),
                    level: "info",
                    message: format!(
                        "frame size back at {}x{}: frames accepted again",
                        frame.rows, frame.cols
                    ),
                }));
            }
            Ok(ShapeCheck::Locked | ShapeCheck::Accepted) => {}
        }
        let offset = load_f64(&status.clock_offset);
        let t = t_robot.unwrap_or_else(|| wall.secs(at) + if offset.is_nan() { 0.0 } else { offset });
        let hint = Some(load_f64(&status.indentation)).filter(|d| d.is_finite());
        // Before the loop runs there is no robot clock to put the frame on: process, do not queue.
        let queue = if offset.is_nan() { None } else { Some(&mut tx) };
        let r = match frame.pixels {
            PixelsRef::U8(p) => FrameView::new(p, frame.rows, frame.cols, frame.layout)
                .and_then(|v| processor.hand_off(&v, t, hint, queue)),
            PixelsRef::U16(p) => FrameView::new(p, frame.rows, frame.cols, frame.layout)
                .and_then(|v| processor.hand_off(&v, t, hint, queue)),
            PixelsRef::F32(p) => FrameView::new(p, frame.rows, frame.cols, frame.layout)
                .and_then(|v| processor.hand_off(&v, t, hint, queue)),
        };
        status.frames.fetch_add(1, Ordering::Relaxed);
        // The image for the log, after the hand-off (the loop has its measurement first); not
        // when the writer is behind on images.
        if frames_every > 0 {
            if shown.is_multiple_of(frames_every) {
                if images.wait_for_writer {
                    let t0 = Instant::now();
                    while shared.frames_pending.load(Ordering::Relaxed) >= FRAMES_PENDING_MAX
                        && !shared.failed.load(Ordering::Relaxed)
                        && t0.elapsed() < WRITER_WAIT
                    {
                        std::thread::yield_now();
                    }
                }
                if shared.frames_pending.load(Ordering::Relaxed) < FRAMES_PENDING_MAX {
                    shared.frames_pending.fetch_add(1, Ordering::Relaxed);
                    let _ = notes.send(Note::Frame(wall.at_ns(at), frame_image(&frame)));
                } else {
                    shared.frames_skipped.fetch_add(1, Ordering::Relaxed);
                }
            }
            shown = shown.wrapping_add(1);
        }
        match r {
            Ok((m, queued)) => {
                if !queued && !offset.is_nan() {
                    status.handoff_full.fetch_add(1, Ordering::Relaxed);
                }
                let _ = notes.send(Note::Measurement(wall.at_ns(at), m, queued && !offset.is_nan()));
            }
            Err(e) => {
                status.rejected.fetch_add(1, Ordering::Relaxed);
                let _ = notes.send(Note::Event(Event {
                    wall_ns: wall.at_ns(at),
                    level: "warn",
                    message: format!("frame rejected by the core: {e:?}"),
                }));
            }
        }
    };
    // Fan images are resampled to scan lines before the hand-off; refusals are counted, with an
    // event when the reason changes and at most one a second otherwise.
    let mut fan = fan.map(FanStage::new);
    let mut fan_refusal: Option<(Instant, String)> = None;
    let mut fan_refused = |at: Instant, why: String| {
        status.rejected.fetch_add(1, Ordering::Relaxed);
        let due = fan_refusal.as_ref().is_none_or(|(t, w)| *w != why || at.duration_since(*t) >= WATCH_EVERY);
        if due {
            let _ = notes.send(Note::Event(Event {
                wall_ns: wall.at_ns(at),
                level: "warn",
                message: why.clone(),
            }));
            fan_refusal = Some((at, why));
        }
    };
    if fan.is_some() && matches!(src, Source::Sim(_)) {
        fan = None;
        let _ = notes.send(Note::Event(Event {
            wall_ns: wall.now_ns(),
            level: "info",
            message:
                "image.fan is ignored: the simulator streams scan-line frames (give --probe for a fan stream)"
                    .into(),
        }));
    }
    match src {
        Source::Sim(rx) => {
            while !status.over.load(Ordering::Relaxed) {
                if let Ok(f) = rx.recv_timeout(Duration::from_millis(20)) {
                    // Scan-line-major lines of ROWS samples (a `probe_resize` fault drops lines).
                    let rows = contactus_sim::bmode::ROWS;
                    let cols = f.pixels.len() / rows;
                    let frame = FrameData {
                        pixels: PixelsRef::U8(&f.pixels),
                        rows,
                        cols,
                        layout: Layout::ScanLineMajor,
                    };
                    hand_off(&mut processor, frame, Instant::now(), Some(f.t_acq));
                }
            }
        }
        Source::Replay(r, hz) => {
            let period = Duration::from_secs_f64(1.0 / hz);
            let mut next = Instant::now();
            'outer: loop {
                for (path, bytes) in &r.files {
                    while Instant::now() < next {
                        if status.over.load(Ordering::Relaxed) {
                            break 'outer;
                        }
                        std::thread::sleep((next - Instant::now()).min(Duration::from_millis(20)));
                    }
                    next += period;
                    match image_io::decode_image_limited(bytes, r.max_rows, replay_max_cols(r.fan)) {
                        Ok(f) => {
                            let pixels = match &f.pixels {
                                image_io::Pixels::U8(p) => PixelsRef::U8(p),
                                image_io::Pixels::U16(p) => PixelsRef::U16(p),
                                image_io::Pixels::F32(p) => PixelsRef::F32(p),
                            };
                            let at = Instant::now();
                            match fan.as_mut() {
                                Some(stage) => match stage.convert(pixels, f.rows, f.cols) {
                                    Ok(frame) => hand_off(&mut processor, frame, at, None),
                                    Err(why) => fan_refused(at, format!("replay: {}: {why}", path.display())),
                                },
                                None => hand_off(
                                    &mut processor,
                                    FrameData { pixels, rows: f.rows, cols: f.cols, layout: f.layout },
                                    at,
                                    None,
                                ),
                            }
                        }
                        Err(e) => {
                            status.rejected.fetch_add(1, Ordering::Relaxed);
                            let _ = notes.send(Note::Event(Event {
                                wall_ns: wall.now_ns(),
                                level: "warn",
                                message: format!("replay: {}: {e}", path.display()),
                            }));
                        }
                    }
                }
            }
        }
        Source::Igtl(spec) => {
            let ProbeSpec::Igtl { host, port } = spec else { return };
            let mut cc = ClientConfig::new(host, port);
            cc.hello = hello;
            cc.connect_timeout = Duration::from_millis(300);
            cc.idle_timeout = Some(Duration::from_secs(2));
            let hook_tx = std::sync::Mutex::new(notes.clone());
            cc.on_event = Some(std::sync::Arc::new(move |e: &ClientEvent| {
                let (level, message) = match e {
                    ClientEvent::Connected(a) => ("info", format!("probe stream connected to {a}")),
                    ClientEvent::ConnectFailed { error, retry_in } => {
                        ("warn", format!("probe stream: connect failed ({error:?}), retry in {retry_in:?}"))
                    }
                    ClientEvent::Rejected(r) => {
                        ("warn", format!("probe stream: message rejected: {}", r.name()))
                    }
                    ClientEvent::Disconnected(why) => ("warn", format!("probe stream disconnected: {why}")),
                    other => ("info", format!("probe stream: {other:?}")),
                };
                if let Ok(tx) = hook_tx.lock() {
                    let _ =
                        tx.send(Note::Event(Event { wall_ns: crate::telemetry::wall_ns(), level, message }));
                }
            }));
            let client = match IgtlClient::spawn(cc) {
                Ok(c) => c,
                Err(e) => {
                    let _ = notes.send(Note::Event(Event {
                        wall_ns: wall.now_ns(),
                        level: "error",
                        message: format!("probe stream: cannot start the client: {e}"),
                    }));
                    return;
                }
            };
            // The stream's geometry, logged at the first frame and whenever it changes: size,
            // header version and the spacing's source exactly, the spacing to 1e-4 relative
            // (a tracked probe's matrix jitters in its last bits; NaN equals NaN here).
            let mut geometry: Option<(usize, usize, u16, bool, [f64; 3])> = None;
            let same_spacing = |a: &[f64; 3], b: &[f64; 3]| {
                a.iter()
                    .zip(b)
                    .all(|(x, y)| (x.is_nan() && y.is_nan()) || (x - y).abs() <= 1e-4 * x.abs().max(y.abs()))
            };
            while !status.over.load(Ordering::Relaxed) {
                if let Some(rx) = client.recv_timeout(Duration::from_millis(50)) {
                    let (spacing, source) = rx.frame.spacing();
                    let from_md = matches!(source, contactus_igtl::image::SpacingSource::Metadata(_));
                    let this = (rx.frame.rows, rx.frame.cols, rx.frame.header_version, from_md, spacing);
                    let changed = geometry.is_none_or(|g| {
                        (g.0, g.1, g.2, g.3) != (this.0, this.1, this.2, this.3)
                            || !same_spacing(&g.4, &this.4)
                    });
                    if changed {
                        let from = match &source {
                            contactus_igtl::image::SpacingSource::Metadata(k) => format!("metadata `{k}`"),
                            contactus_igtl::image::SpacingSource::ImageHeader => "the image header".into(),
                        };
                        if let Some(stage) = fan.as_mut() {
                            let physical = match &source {
                                contactus_igtl::image::SpacingSource::Metadata(_) => {
                                    Ok([spacing[0], spacing[1]])
                                }
                                contactus_igtl::image::SpacingSource::ImageHeader => {
                                    rx.frame.image.physical_spacing().map_err(|e| e.to_string())
                                }
                            };
                            let from =
                                if from_md { format!("the IGTL {from}") } else { "the IMAGE header".into() };
                            let (level, message) =
                                stage.stream_spacing(physical, &from, rx.frame.image.origin());
                            let _ = notes.send(Note::Event(Event {
                                wall_ns: wall.at_ns(rx.arrival_instant),
                                level,
                                message,
                            }));
                        }
                        let _ = notes.send(Note::Event(Event {
                            wall_ns: wall.at_ns(rx.arrival_instant),
                            level: "info",
                            message: format!(
                                "probe stream frames: {}x{} (rows x columns), OpenIGTLink header v{}, spacing {:?} mm (from {from})",
                                this.0, this.1, this.2, spacing
                            ),
                        }));
                        geometry = Some(this);
                    }
                    let at = match (stamps, rx.message_time) {
                        (Timestamps::Message, Some(mt)) => {
                            let age = rx.arrival_time.duration_since(mt).unwrap_or_default();
                            rx.arrival_instant.checked_sub(age).unwrap_or(rx.arrival_instant)
                        }
                        _ => rx.arrival_instant,
                    };
                    let pixels = match &rx.frame.pixels {
                        Pixels::U8(p) => PixelsRef::U8(p),
                        Pixels::U16(p) => PixelsRef::U16(p),
                        Pixels::F32(p) => PixelsRef::F32(p),
                    };
                    let (rows, cols) = (rx.frame.rows, rx.frame.cols);
                    match fan.as_mut() {
                        Some(stage) => match stage.convert(pixels, rows, cols) {
                            Ok(frame) => hand_off(&mut processor, frame, at, None),
                            Err(why) => fan_refused(at, format!("probe stream: {why}")),
                        },
                        None => hand_off(
                            &mut processor,
                            FrameData { pixels, rows, cols, layout: Layout::RowMajor },
                            at,
                            None,
                        ),
                    }
                }
                let st = client.stats();
                status.rejected.store(st.rejected_total(), Ordering::Relaxed);
                status.lost.store(st.dropped_frames, Ordering::Relaxed);
            }
            let st = client.stats();
            status.rejected.store(st.rejected_total(), Ordering::Relaxed);
            status.lost.store(st.dropped_frames, Ordering::Relaxed);
            let _ = notes.send(Note::Event(Event {
                wall_ns: wall.now_ns(),
                level: "info",
                message: format!("probe stream stats: {st:?}"),
            }));
            client.stop();
        }
    }
}

/// A frame as a row-major little-endian image (rows = depth samples), for the log.
fn frame_image(f: &FrameData<'_>) -> FrameImage {
    let (rows, cols) = (f.rows, f.cols);
    // Pixel (row r, column c) in the frame's layout.
    let at = |r: usize, c: usize| match f.layout {
        Layout::RowMajor => r * cols + c,
        Layout::ScanLineMajor => c * rows + r,
    };
    let order = (0..rows).flat_map(|r| (0..cols).map(move |c| (r, c)));
    let (encoding, bytes_per_pixel, data): (&'static str, u32, Vec<u8>) = match f.pixels {
        PixelsRef::U8(p) => ("mono8", 1, order.map(|(r, c)| p.get(at(r, c)).copied().unwrap_or(0)).collect()),
        PixelsRef::U16(p) => (
            "16UC1",
            2,
            order.flat_map(|(r, c)| p.get(at(r, c)).copied().unwrap_or(0).to_le_bytes()).collect(),
        ),
        PixelsRef::F32(p) => (
            "32FC1",
            4,
            order.flat_map(|(r, c)| p.get(at(r, c)).copied().unwrap_or(0.0).to_le_bytes()).collect(),
        ),
    };
    FrameImage {
        width: u32::try_from(cols).unwrap_or(u32::MAX),
        height: u32::try_from(rows).unwrap_or(u32::MAX),
        encoding,
        bytes_per_pixel,
        data,
    }
}

#[derive(Clone, Copy)]
enum PixelsRef<'a> {
    U8(&'a [u8]),
    U16(&'a [u16]),
    F32(&'a [f32]),
}

struct FrameData<'a> {
    pixels: PixelsRef<'a>,
    rows: usize,
    cols: usize,
    layout: Layout,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fan_stage_takes_a_physical_stream_spacing_only_when_spacing_mm_is_unset() {
        let text = "[image.fan]\napex = [319.5, -150.0]\nradius_start_mm = 50\nradius_stop_mm = 150\n\
                    theta_start_deg = -24\ntheta_stop_deg = 24\n";
        let section = config::parse(text, Path::new(".")).unwrap().fan.unwrap();
        assert_eq!(section.spacing_mm, None);
        let pixels = vec![0u8; 640 * 480];
        // No spacing yet: frames are refused, saying what to set.
        let mut stage = FanStage::new(section);
        let e = stage.convert(PixelsRef::U8(&pixels), 480, 640).err().unwrap();
        assert!(e.contains("image.fan.spacing_mm is not set"), "{e}");
        // A placeholder is ignored (a warning), a physical spacing is used.
        let (level, m) = stage.stream_spacing(Err("a placeholder".into()), "the IMAGE header", [0.0; 3]);
        assert_eq!(level, "warn");
        assert!(m.contains("ignored: a placeholder"), "{m}");
        let (level, m) = stage.stream_spacing(Ok([0.3, 0.3]), "the IMAGE header", [1.0, 2.0, 3.0]);
        assert_eq!(level, "info");
        assert!(
            m.contains("spacing [0.3, 0.3] mm from the IMAGE header used")
                && m.contains("(1.000, 2.000, 3.000)"),
            "{m}"
        );
        assert!(stage.convert(PixelsRef::U8(&pixels), 480, 640).is_ok());
        // With spacing_mm given, the configuration's wins and a disagreeing header is a warning.
        let given = config::parse(&format!("{text}spacing_mm = 0.3\n"), Path::new(".")).unwrap().fan.unwrap();
        let mut stage = FanStage::new(given);
        let (level, m) = stage.stream_spacing(Ok([0.25, 0.25]), "the IMAGE header", [0.0; 3]);
        assert_eq!(level, "warn");
        assert!(m.contains("differs from spacing_mm [0.3, 0.3]"), "{m}");
        assert_eq!(stage.stream_spacing(Ok([0.3, 0.3]), "the IMAGE header", [0.0; 3]).0, "info");
    }

    #[test]
    fn probe_specs_parse_with_default_port_and_reject_other_schemes() {
        assert_eq!(
            parse_probe("igtl://10.0.0.5:18945"),
            Ok(ProbeSpec::Igtl { host: "10.0.0.5".into(), port: 18945 })
        );
        assert_eq!(parse_probe("igtl://probe"), Ok(ProbeSpec::Igtl { host: "probe".into(), port: 18944 }));
        assert_eq!(parse_probe("replay:frames"), Ok(ProbeSpec::Replay("frames".into())));
        assert!(parse_probe("http://x").is_err());
        assert!(parse_probe("igtl://:5").is_err());
        assert!(parse_probe("igtl://h:99999").is_err());
    }

    #[test]
    fn robot_specs_parse_sim_with_an_optional_seed_and_anything_else_as_an_address() {
        assert_eq!(parse_robot("sim"), Ok(RobotSpec::Sim(1)));
        assert_eq!(parse_robot("sim:42"), Ok(RobotSpec::Sim(42)));
        assert!(parse_robot("sim:x").is_err());
        assert_eq!(parse_robot("172.16.0.2"), Ok(RobotSpec::Fr3("172.16.0.2".into())));
        assert_eq!(parse_robot("simulator.lab"), Ok(RobotSpec::Fr3("simulator.lab".into())));
        assert!(parse_robot("").is_err());
    }

    #[test]
    fn speeds_are_positive_factors_or_max() {
        assert_eq!(parse_speed("10"), Ok(Speed::Times(10.0)));
        assert_eq!(parse_speed("MAX"), Ok(Speed::Max));
        for bad in ["0", "-1", "nan", "inf", "fast", "1e9"] {
            assert!(parse_speed(bad).is_err(), "{bad}");
        }
    }
}
