//! `contactus bench --realtime`: the 1 kHz loop body in a periodic loop on absolute deadlines,
//! measuring how late each cycle wakes and how long its body takes, once under the default
//! scheduler and once under `SCHED_FIFO` with the process's memory locked.
//!
//! ```text
//! deadline_k = t_0 + k * 1 ms                       (CLOCK_MONOTONIC, t_0: 1 ms after the start)
//! sleep      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, deadline_k)
//! lateness_k = woke_k - deadline_k                  (wake-up latency; >= 0)
//! body_k     = done_k - woke_k                      (callback duration)
//! overrun    done_k > deadline_(k+1)                (the next deadline is missed)
//! ```
//!
//! The body is what the FR3's 1 kHz callback does: the robot input from the FR3 model at the
//! state (`bench_inputs::RobotSim::input`: pose, zero Jacobian and Coriolis vector through
//! franka-rs, as the bridge evaluates them each cycle) and one cycle of the core's loop body
//! (`contactus_core::cycle::LoopBody::cycle`, holding a reference near the probe's tip, with a
//! ~9 Hz measurement stream through the queue). It allocates nothing.
//!
//! The second run raises its thread to `SCHED_FIFO` at `--priority` through franka-rs's port
//! of libfranka's `setCurrentThreadToHighestSchedulerPriority` (`pthread_setschedparam`; what
//! the robot's own loop gets with `--realtime enforce`) and locks the process's pages
//! (`mlockall(MCL_CURRENT | MCL_FUTURE)`). Without `CAP_SYS_NICE` or an `RLIMIT_RTPRIO` of at
//! least the priority, the scheduler refuses: the run is then reported as skipped, with the
//! reason and the limit, and the default run stands alone. A failed `mlockall` (`RLIMIT_MEMLOCK`)
//! is reported and the run goes on unlocked.
//!
//! What the numbers mean depends on the kernel: on a PREEMPT_RT kernel with an isolated core the
//! FIFO run's tail is the machine's real-time latency; on a general-purpose kernel, and in a
//! virtual machine, it is not (docs/performance.md, "The 1 kHz loop on a real-time kernel").

use std::io::{self, Write};
use std::process::ExitCode;

use contactus_core::controller::{MeasurementQueue, Reference};
use contactus_core::cycle::{ArmState, LoopBody};
use contactus_core::plan::Plan;
use contactus_core::types::Vec3;
use contactus_core::{Controller, Params};
use rustix::mm::{MlockAllFlags, mlockall, munlockall};
use rustix::process::{Resource, getrlimit};
use rustix::thread::{ClockId, clock_nanosleep_absolute};
use rustix::time::{Timespec, clock_gettime};
use serde::Serialize;

use super::EXIT_FAILURE;
use super::bench::{BenchArgs, Stats};
use crate::bench_inputs::{self, RobotSim, Stream};

/// The loop's period, ns (the FCI's 1 kHz).
const PERIOD_NS: u64 = 1_000_000;
/// Loop cycles per image frame (~9 Hz at 1 kHz).
const CYCLES_PER_FRAME: u64 = 111;

/// One run of the periodic loop.
#[derive(Debug, Serialize)]
struct Run {
    /// `default` or `fifo`.
    name: &'static str,
    /// The scheduling policy the loop ran under (`SCHED_OTHER`, `SCHED_FIFO`).
    policy: &'static str,
    /// The `SCHED_FIFO` priority (0 under the default scheduler).
    priority: i32,
    /// `mlockall`: `locked`, `not asked` or the error.
    memory: String,
    /// Cycles run.
    cycles: u64,
    /// Cycles whose body ended after the next deadline.
    overruns: u64,
    /// Wake-up lateness after each deadline.
    wakeup: Stats,
    /// Duration of each cycle's body.
    body: Stats,
}

/// Why the `SCHED_FIFO` run did not run.
#[derive(Debug, Serialize)]
struct Skipped {
    name: &'static str,
    skipped: String,
}

/// The `SCHED_FIFO` run, or why it did not run (JSON: the run's object, or `{"name", "skipped"}`).
#[derive(Debug, Serialize)]
#[serde(untagged)]
enum Fifo {
    Ran(Run),
    Skipped(Skipped),
}

/// The `--json` object's `realtime` value.
#[derive(Debug, Serialize)]
struct Report {
    period_ns: u64,
    duration_s: f64,
    kernel: Kernel,
    default: Run,
    fifo: Fifo,
}

/// What the kernel says of itself.
#[derive(Debug, Serialize)]
struct Kernel {
    /// `/proc/sys/kernel/osrelease`.
    release: String,
    /// `/sys/kernel/realtime` is 1 (a PREEMPT_RT kernel; libfranka's test).
    preempt_rt: bool,
    /// The CPU model (`/proc/cpuinfo`).
    cpu: String,
}

impl Kernel {
    fn read() -> Self {
        let read = |p: &str| std::fs::read_to_string(p).unwrap_or_default();
        let cpu = read("/proc/cpuinfo")
            .lines()
            .find_map(|l| {
                l.strip_prefix("model name")
                    .and_then(|r| r.split_once(':'))
                    .map(|(_, m)| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Self {
            release: read("/proc/sys/kernel/osrelease").trim().to_string(),
            preempt_rt: franka::realtime::has_realtime_kernel(),
            cpu,
        }
    }
}

fn now_ns() -> u64 {
    let t = clock_gettime(ClockId::Monotonic);
    u64::try_from(t.tv_sec).unwrap_or(0) * 1_000_000_000 + u64::try_from(t.tv_nsec).unwrap_or(0)
}

/// Sleeps until the monotonic clock reads `deadline` (ns), through interruptions.
fn sleep_until(deadline: u64) {
    let ts = Timespec {
        tv_sec: i64::try_from(deadline / 1_000_000_000).unwrap_or(i64::MAX),
        tv_nsec: i64::try_from(deadline % 1_000_000_000).unwrap_or(0),
    };
    while let Err(e) = clock_nanosleep_absolute(ClockId::Monotonic, &ts) {
        if e != rustix::io::Errno::INTR {
            break;
        }
    }
}

/// The FR3 callback's work (module docs), one call per cycle.
struct Body {
    rng: bench_inputs::Rng,
    sim: RobotSim,
    body: Box<LoopBody<256>>,
    stream: Stream,
}

impl Body {
    fn new(seed: u64) -> Result<Self, String> {
        let mut rng = bench_inputs::rng(seed);
        let params = Params::paper();
        let ctrl: Controller<256> = Controller::new(&params).map_err(|e| format!("paper parameters: {e}"))?;
        let sim = RobotSim::random(&mut rng).map_err(|e| format!("FR3 model: {e}"))?;
        let (p0, r0) = sim.ready_pose();
        let reference = Reference::hold(p0 + r0 * Vec3::new(0.0, 0.0, params.probe.radius), r0);
        let body = Box::new(LoopBody::new(ctrl, Plan::Hold(reference), None, 10));
        Ok(Self { rng, sim, body, stream: Stream::default() })
    }

    /// Cycle `k` at robot time `k` ms.
    fn cycle(&mut self, k: u64, queue: &mut MeasurementQueue) {
        let t = k as f64 * 1e-3;
        let (mut producer, mut consumer) = queue.split();
        if k.is_multiple_of(CYCLES_PER_FRAME)
            && let Some(m) = self.stream.next(&mut self.rng, t - 0.03)
        {
            // Drained every cycle below: never full.
            let _ = producer.enqueue(m);
        }
        let input = self.sim.input(&mut self.rng, t, self.stream.contact());
        let out = self.body.cycle(&ArmState { input, success_rate: 1.0 }, &mut consumer, false);
        std::hint::black_box(out);
    }
}

/// The periodic loop over `cycles` deadlines: (lateness, body) samples, overruns.
fn periodic(body: &mut Body, cycles: usize) -> (Vec<u64>, Vec<u64>, u64) {
    let mut late = vec![0u64; cycles];
    let mut took = vec![0u64; cycles];
    let mut queue = MeasurementQueue::new();
    let mut overruns = 0;
    // A few cycles outside the statistics: caches, branch predictors, the tare's buffer.
    for k in 0..100 {
        body.cycle(k, &mut queue);
    }
    let start = now_ns() + PERIOD_NS;
    for (k, (l, b)) in late.iter_mut().zip(took.iter_mut()).enumerate() {
        let deadline = start + k as u64 * PERIOD_NS;
        sleep_until(deadline);
        let woke = now_ns();
        body.cycle(100 + k as u64, &mut queue);
        let done = now_ns();
        *l = woke.saturating_sub(deadline);
        *b = done.saturating_sub(woke);
        if done > deadline + PERIOD_NS {
            overruns += 1;
        }
    }
    (late, took, overruns)
}

fn run_once(
    name: &'static str,
    seed: u64,
    cycles: usize,
    fifo: Option<i32>,
) -> Result<Result<Run, Skipped>, String> {
    // Each run in a thread of its own, so that the scheduler change stays with it.
    let handle = std::thread::Builder::new()
        .name(format!("bench-{name}"))
        .spawn(move || -> Result<Result<Run, Skipped>, String> {
            let mut body = Body::new(seed)?;
            let (policy, priority, memory) = match fifo {
                None => ("SCHED_OTHER", 0, "not asked".to_string()),
                Some(p) => {
                    if let Err(e) = franka::realtime::set_current_thread_scheduler_priority(p) {
                        let limit = getrlimit(Resource::Rtprio).current.map_or("unlimited".into(), |v| v.to_string());
                        return Ok(Err(Skipped {
                            name,
                            skipped: format!(
                                "SCHED_FIFO {p} refused ({e}): needs CAP_SYS_NICE or RLIMIT_RTPRIO >= {p} (ulimit -r: {limit})"
                            ),
                        }));
                    }
                    let memory = match mlockall(MlockAllFlags::CURRENT | MlockAllFlags::FUTURE) {
                        Ok(()) => "locked".to_string(),
                        Err(e) => format!("mlockall failed: {e} (RLIMIT_MEMLOCK, ulimit -l)"),
                    };
                    ("SCHED_FIFO", p, memory)
                }
            };
            let (mut late, mut took, overruns) = periodic(&mut body, cycles);
            if memory == "locked" {
                // Leave the process as it was for what runs after.
                let _ = munlockall();
            }
            if let Some(f) = body.body.fault() {
                return Err(format!("the generated inputs tripped the safety layer ({}); the timings are void", f.name()));
            }
            Ok(Ok(Run {
                name,
                policy,
                priority,
                memory,
                cycles: cycles as u64,
                overruns,
                wakeup: Stats::of(&mut late),
                body: Stats::of(&mut took),
            }))
        })
        .map_err(|e| format!("starting the loop's thread: {e}"))?;
    handle.join().map_err(|_| "the loop's thread panicked".to_string())?
}

/// Runs `contactus bench --realtime`.
pub fn run(args: &BenchArgs) -> ExitCode {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; the body's durations mean little. Use --release.");
    }
    let cycles = ((args.duration * 1e9) / PERIOD_NS as f64).round().max(1.0) as usize;
    let priority = i32::from(args.priority);
    let kernel = Kernel::read();
    let report = run_once("default", args.seed, cycles, None).and_then(|default| {
        let default = default.map_err(|s| s.skipped)?;
        let fifo = match run_once("fifo", args.seed, cycles, Some(priority))? {
            Ok(run) => Fifo::Ran(run),
            Err(s) => Fifo::Skipped(s),
        };
        Ok(Report { period_ns: PERIOD_NS, duration_s: args.duration, kernel, default, fifo })
    });
    let report = match report {
        Ok(r) => r,
        Err(msg) => {
            eprintln!("error: {msg}");
            return ExitCode::from(EXIT_FAILURE);
        }
    };
    let mut out = io::stdout().lock();
    let written = if args.json {
        #[derive(Serialize)]
        struct Wrapped<'a> {
            realtime: &'a Report,
        }
        serde_json::to_string(&Wrapped { realtime: &report })
            .map_err(io::Error::other)
            .and_then(|s| writeln!(out, "{s}"))
    } else {
        print_table(&mut out, &report)
    };
    match written {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: writing the report: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

fn print_table(out: &mut impl Write, r: &Report) -> io::Result<()> {
    let k = &r.kernel;
    writeln!(
        out,
        "contactus bench --realtime: a {} ms period for {} s per run ({} cycles); kernel {} ({}), CPU {}",
        r.period_ns / 1_000_000,
        r.duration_s,
        r.default.cycles,
        k.release,
        if k.preempt_rt { "PREEMPT_RT" } else { "not a real-time kernel" },
        k.cpu
    )?;
    writeln!(
        out,
        "{:<8}{:<16}{:<11}{:>8}   {:<36}body (us)",
        "run", "policy", "memory", "overruns", "wake-up lateness (us)"
    )?;
    writeln!(
        out,
        "{:46}{:>8}{:>9}{:>9}{:>9}  {:>8}{:>9}{:>9}{:>9}",
        "", "p50", "p99", "p99.9", "max", "p50", "p99", "p99.9", "max"
    )?;
    let us = |s: &Stats| {
        let f = |ns: u64| ns as f64 / 1e3;
        format!("{:>8.1} {:>8.1} {:>8.1} {:>8.1}", f(s.median_ns), f(s.p99_ns), f(s.p999_ns), f(s.max_ns))
    };
    let row = |out: &mut dyn Write, run: &Run| {
        let policy = if run.priority > 0 {
            format!("{} {}", run.policy, run.priority)
        } else {
            run.policy.to_string()
        };
        let memory = if run.memory == "locked" || run.memory == "not asked" {
            run.memory.as_str()
        } else {
            "not locked"
        };
        writeln!(
            out,
            "{:<8}{:<16}{:<11}{:>8}   {}  {}",
            run.name,
            policy,
            memory,
            run.overruns,
            us(&run.wakeup),
            us(&run.body)
        )
    };
    row(out, &r.default)?;
    match &r.fifo {
        Fifo::Ran(run) => {
            row(out, run)?;
            if run.memory != "locked" {
                writeln!(out, "fifo: {}", run.memory)?;
            }
        }
        Fifo::Skipped(s) => writeln!(out, "fifo    skipped: {}", s.skipped)?,
    }
    if !k.preempt_rt {
        writeln!(
            out,
            "not a PREEMPT_RT kernel: the tails show this machine's scheduler, not a real-time one"
        )?;
    }
    Ok(())
}
