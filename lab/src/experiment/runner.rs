//! Executes a [`Protocol`] closed loop in the simulator (`contactus-sim`) and records every
//! cycle; runs jobs in parallel on a rayon pool, started in the order given, with the results
//! in job order (deterministic whatever the thread count).

use std::time::Instant;

use contactus_core::Plan;
use contactus_core::config::{Localizer, Mode};
use contactus_core::plan::{Phase, Protocol, SurfaceFrame};
use contactus_core::types::{Mat3, Vec3};
use contactus_sim::bmode::BModeModel;
use contactus_sim::closed_loop::{SimLoop, TappedFrame};
use contactus_sim::sim::{Sim, SimConfig};
use indicatif::ProgressBar;

/// Controller configuration of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunConfig {
    /// Seed of every random source of the simulator.
    pub seed: u64,
    /// Proposed or baseline law.
    pub mode: Mode,
    /// The controller's contact-centre estimator.
    pub localizer: Localizer,
    /// Keep every delivered frame (localisation analysis, fixtures).
    pub tap_frames: bool,
    /// Set the tare's initial offset to the mean raw wrench of the first protocol second
    /// (out of contact), measured in a pre-run with the same seed: a one-off static tare.
    pub static_tare: bool,
    /// The simulator's B-mode pixel model.
    pub bmode: BModeModel,
    /// The proposed law's core parameters (a [`Preset`]'s, maybe changed; the probe comes from
    /// the simulated mount, mode and estimator from the fields above). The baseline always runs
    /// the paper's.
    pub params: contactus_core::Params,
    /// Changes to the simulated world (robustness runs).
    pub world: World,
}

/// A named core parameter preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum Preset {
    /// The paper's values (`Params::paper`), the reference.
    Paper,
    /// Ours (`Params::contactus`): the paper's method with the options that measured better.
    Contactus,
}

impl Preset {
    /// The core parameters.
    #[must_use]
    pub fn params(self) -> contactus_core::Params {
        match self {
            Preset::Paper => contactus_core::Params::paper(),
            Preset::Contactus => contactus_core::Params::contactus(),
        }
    }

    /// The name as on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Contactus => "contactus",
        }
    }
}

/// Changes to the simulated world against its defaults (`SimConfig::paper`), for the
/// robustness runs. [`World::NOMINAL`] changes nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct World {
    /// Factor on the phantom's Winkler modulus (and so on its force at a depth).
    pub phantom_stiffness: f64,
    /// Factor on the arm's joint friction (Coulomb and viscous).
    pub friction: f64,
    /// Frame latency bounds (uniform), s; `None` keeps the default 40–80 ms.
    pub latency: Option<(f64, f64)>,
    /// Probability that a frame is lost; `None` keeps the default 3 %.
    pub loss: Option<f64>,
}

impl World {
    /// The default world.
    pub const NOMINAL: World = World { phantom_stiffness: 1.0, friction: 1.0, latency: None, loss: None };

    /// Applies the changes.
    pub fn apply(&self, cfg: &mut SimConfig) {
        cfg.phantom.k_w *= self.phantom_stiffness;
        for i in 0..7 {
            cfg.arm.friction.coulomb[i] *= self.friction;
            cfg.arm.friction.viscous[i] *= self.friction;
        }
        if let Some(l) = self.latency {
            cfg.frames.latency = l;
        }
        if let Some(l) = self.loss {
            cfg.frames.loss = l;
        }
    }
}

/// One 1 kHz cycle of a run. Positions in the surface frame S, m; angles rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cycle {
    /// Robot time since the protocol started, s.
    pub t: f64,
    /// Protocol phase.
    pub phase: Phase,
    /// Desired contact point, S.
    pub p_d: Vec3,
    /// The controller's contact point `p_C`, S.
    pub p_c: Vec3,
    /// True lowest arc point (geometric reference), S.
    pub p_low: Vec3,
    /// Controller position error `x_p` (controlled point vs desired), O, m.
    pub x_p: Vec3,
    /// Desired roll, rad.
    pub roll_d: f64,
    /// Measured roll of E about the zero-roll x axis, rad.
    pub roll: f64,
    /// The controller's `theta_C`, rad.
    pub theta: f64,
    /// Latest force-plate sample (compressive positive), N.
    pub plate: f64,
    /// True normal force, N.
    pub normal_force: f64,
    /// Image contact state seen by the estimator.
    pub image_contact: bool,
    /// Flange position, O, m.
    pub o_p_e: Vec3,
    /// Flange orientation, O.
    pub o_r_e: Mat3,
    /// The controller's indentation into its surface model, m (the `Edges` localizer's hint).
    pub indentation: Option<f64>,
}

/// A finished run.
#[derive(Debug)]
pub struct RunOutput {
    /// The surface frame of the run.
    pub frame: SurfaceFrame,
    /// Every cycle.
    pub cycles: Vec<Cycle>,
    /// Delivered frames (when tapped).
    pub frames: Vec<TappedFrame>,
    /// The simulator's configuration (core parameters included).
    pub sim: SimConfig,
    /// Simulated time, s.
    pub sim_seconds: f64,
    /// Wall time of the run, s.
    pub wall_seconds: f64,
    /// Frames processed by the core.
    pub frames_processed: u64,
    /// Frames lost by the stream.
    pub frames_lost: u64,
    /// A fault latched by the safety layer, if any.
    pub fault: Option<String>,
    /// Cycles with a joint's torque command at `tau_max`, outside a latched fault.
    pub limit_hits: u64,
    /// Cycles with a joint's torque change at the rate bound `dtau_max`, outside a latched
    /// fault.
    pub rate_hits: u64,
}

impl RunOutput {
    /// Index of the cycle at time `t` (clamped).
    #[must_use]
    pub fn cycle_at(&self, t: f64) -> &Cycle {
        let dt = self.sim.arm.dt;
        let k = ((t / dt).round().max(0.0) as usize).min(self.cycles.len().saturating_sub(1));
        &self.cycles[k]
    }
}

/// The simulator's configuration for a run: the paper's setup with the run's mode and
/// estimator.
#[must_use]
pub fn sim_config(run: &RunConfig) -> SimConfig {
    let mut cfg = SimConfig::paper(run.seed);
    let probe = cfg.core.probe;
    cfg.core = match run.mode {
        Mode::Proposed => run.params,
        Mode::Baseline => Preset::Paper.params(),
    };
    cfg.core.probe = probe;
    run.world.apply(&mut cfg);
    cfg.core.law.mode = run.mode;
    cfg.core.image.localizer = run.localizer;
    cfg.bmode_model = run.bmode;
    cfg.initial_gap = contactus_core::plan::HOVER_HEIGHT;
    cfg
}

/// Runs `protocol` from its start to its end, ticking `progress` by simulated milliseconds.
///
/// # Errors
/// When the simulator cannot be set up.
pub fn run(
    protocol: &Protocol,
    run: &RunConfig,
    progress: Option<&ProgressBar>,
) -> anyhow::Result<RunOutput> {
    let mut cfg = sim_config(run);
    if run.static_tare {
        cfg.core.tare.initial = hover_offset(protocol, cfg)?;
    }
    let mut sl = SimLoop::new(cfg, |sim| protocol_plan(protocol, sim), None)
        .map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
    sl.set_frame_tap(run.tap_frames);
    let frame = surface_frame(sl.sim());
    let dt = cfg.arm.dt;
    let n = (protocol.duration() / dt).round() as usize;
    let mut cycles = Vec::with_capacity(n);
    let start = Instant::now();
    let mut fault = None;
    let mut limit_hits = 0u64;
    let mut rate_hits = 0u64;
    let mut tau_prev = [0.0f64; 7];
    let safety = cfg.core.safety;
    for k in 0..n {
        let r = sl.step(false);
        let tau = r.out.tau;
        if r.diag().fault.is_none() {
            if (0..7).any(|i| tau[i].abs() >= 0.999 * safety.tau_max[i]) {
                limit_hits += 1;
            }
            if (0..7).any(|i| (tau[i] - tau_prev[i]).abs() >= 0.999 * safety.dtau_max) {
                rate_hits += 1;
            }
        }
        tau_prev = tau;
        let t = r.out.elapsed;
        let d = r.diag();
        if fault.is_none()
            && let Some(f) = d.fault
        {
            fault = Some(format!("{f:?} at t = {t:.3} s"));
        }
        let sp = protocol.setpoint(t);
        cycles.push(Cycle {
            t,
            phase: r.out.phase,
            p_d: sp.s_p_d,
            p_c: frame.s_from_o(&d.o_p_c),
            p_low: frame.s_from_o(&r.o_p_low),
            x_p: d.x_p,
            roll_d: sp.roll,
            roll: frame.roll_of(&r.input.o_r_e),
            theta: d.theta,
            plate: r.plate.force,
            normal_force: r.normal_force,
            image_contact: d.estimate.contact,
            o_p_e: r.input.o_p_e,
            o_r_e: r.input.o_r_e,
            indentation: d.indentation,
        });
        if k % 1000 == 999
            && let Some(pb) = progress
        {
            pb.inc(1000);
        }
    }
    if let Some(pb) = progress {
        pb.inc((n % 1000) as u64);
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let frames = sl.take_frames();
    Ok(RunOutput {
        frame,
        cycles,
        frames,
        sim: *sl.sim().config(),
        sim_seconds: n as f64 * dt,
        wall_seconds,
        frames_processed: sl.frames_processed(),
        frames_lost: sl.sim().frames_lost(),
        fault,
        limit_hits,
        rate_hits,
    })
}

/// The surface frame of a fresh simulation: on the phantom surface under the lowest arc
/// point, aligned with the start orientation.
#[must_use]
pub fn surface_frame(sim: &Sim) -> SurfaceFrame {
    let low = sim.lowest_point();
    SurfaceFrame::aligned(Vec3::new(low.x, low.y, sim.surface_z()), sim.orientation())
}

/// A protocol as the loop body's plan in the simulation's surface frame.
#[must_use]
pub fn protocol_plan(protocol: &Protocol, sim: &Sim) -> Plan {
    Plan::Protocol { protocol: protocol.clone(), frame: surface_frame(sim) }
}

/// Mean raw `O_F_ext_hat_K` over the second half of the protocol's first second (hover, out of
/// contact) in a run with `cfg`.
fn hover_offset(protocol: &Protocol, cfg: SimConfig) -> anyhow::Result<[f64; 6]> {
    let mut sl = SimLoop::new(cfg, |sim| protocol_plan(protocol, sim), None)
        .map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
    let mut sum = [0.0; 6];
    let n = (1.0 / cfg.arm.dt).round() as usize;
    for k in 0..n {
        let r = sl.step(false);
        if k >= n / 2 {
            for (s, v) in sum.iter_mut().zip(r.input.o_f_ext.iter()) {
                *s += v;
            }
        }
    }
    Ok(sum.map(|s| s / (n - n / 2) as f64))
}

/// A job of the pool.
pub type Job<'a, T> = Box<dyn FnOnce() -> T + Send + 'a>;

/// Runs `jobs` on a rayon pool of `threads` threads of its own (at most one per job), started
/// in job order (a FIFO scope: every thread takes the next job not yet started, so jobs given
/// longest first balance the threads); the results come back in job order, whatever the
/// thread count.
///
/// # Errors
/// When the pool's threads cannot be started.
pub fn run_parallel<'a, T: Send>(jobs: Vec<Job<'a, T>>, threads: usize) -> anyhow::Result<Vec<T>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.clamp(1, jobs.len().max(1))).build()?;
    let mut results: Vec<Option<T>> = std::iter::repeat_with(|| None).take(jobs.len()).collect();
    pool.scope_fifo(|s| {
        for (job, slot) in jobs.into_iter().zip(results.iter_mut()) {
            s.spawn_fifo(move |_| *slot = Some(job()));
        }
    });
    Ok(results.into_iter().flatten().collect())
}

/// Threads to use: the machine's parallelism, at most 2 by default (a shared machine).
#[must_use]
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).min(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn results_come_back_in_job_order_whatever_the_thread_count() {
        for threads in [1, 2, 3, 8] {
            // Earlier jobs take longer, so later ones finish first on more than one thread.
            let jobs: Vec<Job<'_, usize>> = (0..6usize)
                .map(|i| {
                    let job: Job<'_, usize> = Box::new(move || {
                        std::thread::sleep(std::time::Duration::from_millis(5 * (6 - i as u64)));
                        i * 10
                    });
                    job
                })
                .collect();
            assert_eq!(run_parallel(jobs, threads).unwrap(), [0, 10, 20, 30, 40, 50], "{threads} threads");
        }
    }

    #[test]
    fn jobs_start_in_the_order_given() {
        let started = Mutex::new(Vec::new());
        let jobs: Vec<Job<'_, ()>> = (0..5)
            .map(|i| {
                let started = &started;
                let job: Job<'_, ()> = Box::new(move || started.lock().unwrap().push(i));
                job
            })
            .collect();
        run_parallel(jobs, 1).unwrap();
        assert_eq!(started.into_inner().unwrap(), [0, 1, 2, 3, 4]);
    }

    #[test]
    fn no_jobs_is_no_results() {
        assert!(run_parallel::<u8>(Vec::new(), 2).unwrap().is_empty());
    }
}
