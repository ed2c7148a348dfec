//! Fuzz target `controller`: the 1 kHz loop body `contactus_core::LoopBody` (controller, a
//! `Plan::Hold`, stop ramp, fault latch) over a sequence of robot inputs built from the fuzz
//! bytes with `arbitrary` (a nominal FR3-like state edited field by field with NaN, infinite,
//! huge and arbitrary values, time steps that stall, jump or go backwards), arbitrary
//! measurements pushed through the measurement queue, stop requests and an optional duration,
//! with `Params::paper()` or a variant the input picks (mode baseline/proposed, localizer,
//! feed-forward, rate and torque limits, gains, tare window, watchdogs, surface points).
//!
//! Checks on EVERY cycle, for the torques sent (`CycleOut::tau`) and for the controller's own
//! (`StepOutput::tau`): every torque finite; `|tau_i| <= safety.tau_max[i]`;
//! `|tau_i - tau_prev_i| <= safety.dtau_max + 1e-9`. While no fault is latched the
//! diagnostics `theta`, `theta_dot`, `o_p_c`, `x_p`, `x_r`, `o_f_tared` are finite. Once a fault
//! is latched the torques sent ramp monotonically to zero (no joint grows or changes sign, every
//! non-zero joint shrinks) and `Finish` comes exactly when they are all zero; `Finish` always
//! carries zero torques (the sequence ends there, as the arm's callback does).
#![no_main]

use arbitrary::{Arbitrary, Unstructured};
use contactus_core::config::{FR3_Q_READY, Localizer, Mode};
use contactus_core::controller::{MeasurementQueue, Reference, RobotInput};
use contactus_core::record::{Localization, Measurement};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_core::{ArmState, Command, Controller, LoopBody, Params, Plan};
use libfuzzer_sys::fuzz_target;

/// A value for one input field.
#[derive(Arbitrary, Debug, Clone, Copy)]
enum Val {
    /// Nudge the current value by `k` * 1e-3.
    Nudge(i8),
    /// Back to the nominal value.
    Nominal,
    /// Any f64 bit pattern.
    Bits(f64),
    /// +-1e300.
    Huge(bool),
    Nan,
    Inf(bool),
    /// A moderate value, `k` * 0.1.
    Moderate(i16),
}

/// How the robot time moves this cycle.
#[derive(Arbitrary, Debug, Clone, Copy)]
enum Dt {
    Nominal,
    Zero,
    /// Backwards by `k` ms.
    Back(u8),
    /// Forwards by `k` ms (beyond 10 periods the controller uses the nominal period).
    Jump(u16),
    /// Any f64.
    Bits(f64),
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum MTime {
    /// The robot time minus `k` ms (a frame acquired a little earlier).
    Recent(u8),
    /// In the future by `k` * 10 ms.
    Future(u8),
    Bits(f64),
}

#[derive(Arbitrary, Debug, Clone, Copy)]
struct FuzzMeasurement {
    t: MTime,
    peak: f64,
    contact: bool,
    loc: Option<(f64, f64, f64, u16, FuzzTheta)>,
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum FuzzTheta {
    /// `k / 127` of the half span.
    InSpan(i8),
    Bits(f64),
}

#[derive(Arbitrary, Debug)]
struct CycleSpec {
    /// (field index modulo 84, value) edits applied before this cycle and kept after it.
    edits: Vec<(u8, Val)>,
    dt: Dt,
    measurements: Vec<FuzzMeasurement>,
    stop: bool,
    /// Run this cycle 1 + repeat times (nominal time steps after the first).
    repeat: u8,
}

#[derive(Arbitrary, Debug)]
struct Variant {
    mode_baseline: bool,
    localizer_edges: bool,
    no_feedforward: bool,
    dtau: u8,
    tau: u8,
    gains: u8,
    tare_small: bool,
    watchdog: u8,
    estimator: u8,
    period: u8,
}

#[derive(Arbitrary, Debug)]
enum SurfaceSpec {
    None,
    /// A 4x4 grid in a horizontal plane under the probe, spacing `k` mm.
    Grid(u8),
    /// Given points (non-finite coordinates replaced by 0).
    Points(Vec<[f64; 3]>),
}

#[derive(Arbitrary, Debug)]
enum RefSpec {
    /// Hold the nominal contact point, offset by `k` mm per axis.
    Offset([i8; 3]),
    /// Arbitrary desired point, orientation entries and twist.
    Bits([f64; 3], [f64; 9], [f64; 6]),
}

#[derive(Arbitrary, Debug)]
struct Scenario {
    variant: Option<Variant>,
    surface: SurfaceSpec,
    reference: RefSpec,
    duration: Option<u16>,
    cycles: Vec<CycleSpec>,
}

fn params(v: &Option<Variant>) -> Params {
    let mut p = Params::paper();
    let Some(v) = v else { return p };
    p.law.mode = if v.mode_baseline { Mode::Baseline } else { Mode::Proposed };
    p.image.localizer = if v.localizer_edges { Localizer::Edges } else { Localizer::Parabola };
    p.law.wrench_feedforward = !v.no_feedforward;
    p.safety.dtau_max = [1.0, 0.001, 0.1, 0.5][usize::from(v.dtau % 4)];
    match v.tau % 4 {
        1 => p.safety.tau_max = [0.0; 7],
        2 => p.safety.tau_max = [1.0, 0.0, 87.0, 5.0, 0.5, 12.0, 0.0],
        3 => p.safety.tau_max = contactus_core::config::FR3_TAU_MAX,
        _ => {}
    }
    match v.gains % 4 {
        1 => {
            p.law.stiffness = [0.0; 6];
            p.law.damping_ratio = 0.0;
            p.law.nullspace_stiffness = 0.0;
        }
        2 => {
            p.law.stiffness = [1e5, 1e5, 1e5, 1e4, 1e4, 1e4];
            p.law.inertia = [1e-6; 6];
            p.law.damping_ratio = 10.0;
            p.law.nullspace_stiffness = 1e3;
        }
        3 => {
            p.law.inertia = [1e3; 6];
            p.law.feedforward_force_max = 1e3;
            p.law.feedforward_moment_max = 1e3;
            p.law.wrench_cutoff_hz = 1e4;
        }
        _ => {}
    }
    if v.tare_small {
        p.tare.window = 4;
        p.tare.discard = 1;
        p.tare.settle = 0.0;
        p.tare.initial = [1e3, -1e3, 5.0, 0.0, 1.0, -1.0];
    }
    match v.watchdog % 3 {
        1 => {
            p.safety.force_max = 1.0;
            p.safety.raw_force_max = 1.0;
        }
        2 => {
            p.safety.force_max = 1e3;
            p.safety.raw_force_max = 1e3;
        }
        _ => {}
    }
    match v.estimator % 3 {
        1 => {
            p.estimator.blend = 0.0;
            p.estimator.stale_after = 1e-3;
            p.estimator.max_rate = 100.0;
            p.estimator.max_accel = 1e4;
            p.estimator.surface_k = 3;
        }
        2 => {
            p.estimator.blend = 10.0;
            p.estimator.stale_after = 60.0;
            p.estimator.omega = 0.1;
            p.estimator.surface_k = 32;
        }
        _ => {}
    }
    p.safety.period = [1e-3, 1e-4, 2e-3][usize::from(v.period % 3)];
    if p.validate().is_ok() { p } else { Params::paper() }
}

/// The nominal state: the FR3 ready posture, the probe 0.45 m above the base pointing down, a
/// fixed full-rank Jacobian, a light contact force.
fn nominal() -> [f64; 84] {
    let mut v = [0.0; 84];
    v[0..7].copy_from_slice(&FR3_Q_READY);
    // dq 7..14: zero. o_p_e 14..17:
    v[14..17].copy_from_slice(&[0.45, 0.0, 0.45]);
    // o_r_e 17..26, column-major: diag(1, -1, -1).
    v[17] = 1.0;
    v[21] = -1.0;
    v[25] = -1.0;
    // j_e 26..68, column-major 6x7.
    for c in 0..7 {
        for r in 0..6 {
            v[26 + c * 6 + r] = if r == c % 6 { 0.5 } else { 0.05 * (((r + 2 * c) % 5) as f64 - 2.0) };
        }
    }
    // o_f_ext 68..74: -5 N along z. coriolis 74..81: small. 81..84 unused padding (no-ops).
    v[70] = -5.0;
    for i in 0..7 {
        v[74 + i] = 0.01 * i as f64;
    }
    v
}

fn input(t: f64, v: &[f64; 84]) -> RobotInput {
    RobotInput {
        t,
        q: Vec7::from_column_slice(&v[0..7]),
        dq: Vec7::from_column_slice(&v[7..14]),
        o_p_e: Vec3::from_column_slice(&v[14..17]),
        o_r_e: Mat3::from_column_slice(&v[17..26]),
        j_e: Jac::from_column_slice(&v[26..68]),
        o_f_ext: Vec6::from_column_slice(&v[68..74]),
        coriolis: Vec7::from_column_slice(&v[74..81]),
    }
}

fn finite<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> bool {
    m.iter().all(|x| x.is_finite())
}

const MAX_CYCLES: usize = 4000;

fn run(s: &Scenario) {
    let p = params(&s.variant);
    let mut ctrl: Controller<32> = Controller::new(&p).expect("valid parameters");
    match &s.surface {
        SurfaceSpec::None => {}
        SurfaceSpec::Grid(k) => {
            let d = 1e-3 * f64::from(*k);
            for i in 0..16 {
                let (x, y) = (f64::from(i % 4) - 1.5, f64::from(i / 4) - 1.5);
                ctrl.surface_mut().push([0.45 + d * x, d * y, 0.40]).unwrap();
            }
        }
        SurfaceSpec::Points(pts) => {
            for pt in pts.iter().take(32) {
                let _ = ctrl.surface_mut().push(pt.map(|c| if c.is_finite() { c } else { 0.0 }));
            }
        }
    }
    let nominal = nominal();
    let reference = match &s.reference {
        RefSpec::Offset(k) => {
            let o_p_c = Vec3::new(0.45, 0.0, 0.45 - p.probe.radius);
            let d = Vec3::new(f64::from(k[0]), f64::from(k[1]), f64::from(k[2])) * 1e-3;
            Reference::hold(o_p_c + d, input(0.0, &nominal).o_r_e)
        }
        RefSpec::Bits(pd, rd, tw) => Reference {
            o_p_d: Vec3::from_column_slice(pd),
            o_r_d: Mat3::from_column_slice(rd),
            o_twist_d: Vec6::from_column_slice(tw),
        },
    };
    let duration = s.duration.map(|ms| f64::from(ms) * 1e-3);
    let mut body: LoopBody<32> = LoopBody::new(ctrl, Plan::Hold(reference), duration, 10);
    let mut queue: MeasurementQueue = MeasurementQueue::new();
    let (mut tx, mut rx) = queue.split();

    let s_max = p.safety;
    let mut state = nominal;
    let mut t = 1.0f64;
    let mut sent_prev = [0.0f64; 7];
    let mut core_prev = [0.0f64; 7];
    let mut n = 0usize;
    // Known finding F1 (fuzz/README.md): a fault latched during a stop ramp hands over the
    // controller's own fault ramp, which starts from its last output, not from the torque sent.
    // CONTACTUS_FUZZ_SKIP_KNOWN=1 ends such a scenario before the check, to look for others.
    let skip_known = std::env::var_os("CONTACTUS_FUZZ_SKIP_KNOWN").is_some();
    let mut ramping = false;
    for spec in &s.cycles {
        for &(field, val) in &spec.edits {
            let i = usize::from(field) % 84;
            state[i] = match val {
                Val::Nudge(k) => state[i] + 1e-3 * f64::from(k),
                Val::Nominal => nominal[i],
                Val::Bits(x) => x,
                Val::Huge(neg) => {
                    if neg {
                        -1e300
                    } else {
                        1e300
                    }
                }
                Val::Nan => f64::NAN,
                Val::Inf(neg) => {
                    if neg {
                        f64::NEG_INFINITY
                    } else {
                        f64::INFINITY
                    }
                }
                Val::Moderate(k) => 0.1 * f64::from(k),
            };
        }
        for rep in 0..=usize::from(spec.repeat) {
            t = match (rep, spec.dt) {
                (0, Dt::Zero) => t,
                (0, Dt::Back(k)) => t - 1e-3 * f64::from(k),
                (0, Dt::Jump(k)) => t + 1e-3 * f64::from(k),
                (0, Dt::Bits(x)) => x,
                _ => t + p.safety.period,
            };
            if rep == 0 {
                for m in &spec.measurements {
                    let mt = match m.t {
                        MTime::Recent(k) => t - 1e-3 * f64::from(k),
                        MTime::Future(k) => t + 1e-2 * f64::from(k),
                        MTime::Bits(x) => x,
                    };
                    let loc = m.loc.map(|(a, b, residual, valid, th)| Localization {
                        a,
                        b,
                        residual,
                        valid,
                        theta: match th {
                            FuzzTheta::InSpan(k) => 0.5 * p.probe.span * f64::from(k) / 127.0,
                            FuzzTheta::Bits(x) => x,
                        },
                    });
                    let _ = tx.enqueue(Measurement {
                        t: mt,
                        seq: n as u32,
                        peak: m.peak,
                        contact: m.contact,
                        loc,
                    });
                }
            }
            let arm = ArmState { input: input(t, &state), success_rate: 1.0 };
            let stop = spec.stop && rep == 0;
            let c = body.cycle(&arm, &mut rx, stop);
            n += 1;
            ramping |= stop || duration.is_some_and(|d| c.elapsed >= d);
            if skip_known && ramping && c.output.diag.fault.is_some() {
                return;
            }
            let core_tau: [f64; 7] = c.output.tau.into();
            for (name, tau, prev) in [("sent", &c.tau, &sent_prev), ("core", &core_tau, &core_prev)] {
                for j in 0..7 {
                    assert!(tau[j].is_finite(), "cycle {n}: {name} tau[{j}] = {}", tau[j]);
                    assert!(
                        tau[j].abs() <= s_max.tau_max[j],
                        "cycle {n}: {name} |tau[{j}]| = {} > {}",
                        tau[j].abs(),
                        s_max.tau_max[j]
                    );
                    assert!(
                        (tau[j] - prev[j]).abs() <= s_max.dtau_max + 1e-9,
                        "cycle {n}: {name} tau[{j}] stepped {} -> {} (dtau_max {})",
                        prev[j],
                        tau[j],
                        s_max.dtau_max
                    );
                }
            }
            let d = &c.output.diag;
            if d.fault.is_none() {
                assert!(
                    d.theta.is_finite() && d.theta_dot.is_finite(),
                    "cycle {n}: theta {} {}",
                    d.theta,
                    d.theta_dot
                );
                assert!(
                    finite(&d.o_p_c) && finite(&d.x_p) && finite(&d.x_r) && finite(&d.o_f_tared),
                    "cycle {n}: {d:?}"
                );
            }
            if body.fault().is_some() {
                for j in 0..7 {
                    let (now, before) = (c.tau[j], sent_prev[j]);
                    assert!(
                        now.abs() <= before.abs()
                            && now * before >= 0.0
                            && (before == 0.0 || now.abs() < before.abs()),
                        "cycle {n}: in a fault ({:?}) tau[{j}] went {before} -> {now}",
                        body.fault()
                    );
                }
                assert_eq!(c.command == Command::Finish, c.tau.iter().all(|x| *x == 0.0), "cycle {n}");
            }
            if c.command == Command::Finish {
                assert!(c.tau.iter().all(|x| *x == 0.0), "cycle {n}: Finish with torques {:?}", c.tau);
                return;
            }
            sent_prev = c.tau;
            core_prev = core_tau;
            if n >= MAX_CYCLES {
                return;
            }
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(s) = Scenario::arbitrary_take_rest(Unstructured::new(data)) else { return };
    // `CONTACTUS_FUZZ_DEBUG=1 cargo +nightly fuzz run controller <input>` shows the scenario.
    if std::env::var_os("CONTACTUS_FUZZ_DEBUG").is_some() {
        eprintln!("{s:#?}");
    }
    run(&s);
});
