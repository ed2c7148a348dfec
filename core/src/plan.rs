//! Task plans: what the loop is asked to do at each robot time (the reference of C1, C5), and
//! the workspace and speed limits a plan is checked against before any motion.
//!
//! A plan is fixed-size data, evaluated inside the 1 kHz cycle without allocation:
//!
//! ```text
//! Plan::Hold(r)                    the reference r at every time
//! Plan::Protocol { protocol, S }   protocol.setpoint(t) in the surface frame S -> Reference
//! ```
//!
//! The paper's experiment protocols (method.md §8: localisation and static rolling, the scan)
//! are lists of [`Segment`]s. Each gives the desired contact point in the surface frame S and
//! the desired roll about the probe's x axis (E's x at the start pose) as functions of the
//! time since the protocol started; [`SurfaceFrame::reference`] turns a [`Setpoint`] into the
//! core's [`Reference`] in the base frame O. The same plans run on the FR3 (`contactus run
//! --task`) and in the simulator (`contactus experiment`).
//!
//! Surface frame S: origin on the surface under the probe's lowest arc point at the start
//! pose, z along the outward surface normal, x along the probe's roll axis and y the
//! direction in which the contact moves along the arc when the probe rolls (the paper's
//! contact "Y"); see [`SurfaceFrame::aligned`]. On the FR3 at its ready pose the flange is
//! turned 45 deg about the vertical, so S is turned 45 deg from O.

use crate::config::ProbeParams;
use crate::controller::{Reference, RobotInput};
use crate::geometry::{contact_pose, rot_x, so3_log};
use crate::types::{Mat3, Vec3, Vec6, all_finite};

/// Nominal indentation of every experiment, m (paper: 3 mm, about 15 N).
pub const INDENTATION: f64 = 0.003;
/// Height of the hover before touch-down, m (the probe starts this far above the surface).
pub const HOVER_HEIGHT: f64 = 0.005;
/// Hover before touch-down, s: the tare needs more than `discard` = 400 samples out of
/// contact (method.md §6); 1 s gives 1000.
pub const HOVER: f64 = 1.0;
/// Smooth descent to the nominal indentation, s.
pub const DESCENT: f64 = 1.0;
/// Settling in contact before the measured phase, s.
pub const SETTLE: f64 = 2.0;
/// Roll amplitude of the rolling protocol and the scan's roll angles, deg (paper: 15 deg).
pub const ROLL_AMPLITUDE_DEG: f64 = 15.0;
/// Period of the sinusoidal roll, s (the paper gives none; 10 s is 9.4 deg/s at zero roll).
pub const ROLL_PERIOD: f64 = 10.0;
/// Default duration of the rolling phase, s (two periods).
pub const ROLL_DURATION: f64 = 20.0;
/// Scan: sweep length, m (paper: 50 mm).
pub const SWEEP_LENGTH: f64 = 0.050;
/// Scan sweep speed, m/s (paper: about 2.75 mm/s).
pub const SWEEP_SPEED: f64 = 0.00275;
/// Scan: duration of each roll transition (15 deg), s (the paper gives none; 3 deg/s mean).
pub const ROLL_TRANSITION: f64 = 5.0;
/// Scan: translation paused before and after each roll transition, s.
pub const PAUSE: f64 = 0.5;
/// Most segments a protocol holds.
pub const MAX_SEGMENTS: usize = 16;

/// What part of a protocol a time belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Phase {
    /// Above the surface, out of contact (the tare collects).
    Hover,
    /// Moving down to the nominal indentation.
    Descent,
    /// In contact, settling.
    Settle,
    /// Sinusoidal roll at a fixed desired position (localize, static).
    Roll,
    /// Scan sweep `i` (0, 1, 2).
    Sweep(u8),
    /// Scan roll transition `i` (0: -15 to 0 deg, 1: 0 to +15 deg), with its pauses.
    Transition(u8),
    /// Holding a fixed reference (the hold task).
    Hold,
}

impl Phase {
    /// Short name (CSV files, logs).
    #[must_use]
    pub fn name(self) -> &'static str {
        const SWEEP: [&str; 4] = ["sweep0", "sweep1", "sweep2", "sweep"];
        const TRANSITION: [&str; 3] = ["transition0", "transition1", "transition"];
        match self {
            Phase::Hover => "hover",
            Phase::Descent => "descent",
            Phase::Settle => "settle",
            Phase::Roll => "roll",
            Phase::Hold => "hold",
            Phase::Sweep(i) => SWEEP.get(usize::from(i)).copied().unwrap_or("sweep"),
            Phase::Transition(i) => TRANSITION.get(usize::from(i)).copied().unwrap_or("transition"),
        }
    }
}

/// Desired state at one time, in the surface frame S.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// Phase.
    pub phase: Phase,
    /// Desired contact point in S, m.
    pub s_p_d: Vec3,
    /// Its rate in S, m/s.
    pub s_v_d: Vec3,
    /// Desired roll about the start pose's x axis, rad.
    pub roll: f64,
    /// Its rate, rad/s.
    pub roll_rate: f64,
}

/// How a segment moves from its start to its end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Constant rate.
    Linear,
    /// Cosine ease-in/ease-out (zero rate at both ends).
    Smooth,
    /// Position fixed at the start; roll `amplitude sin(2 pi t / period)` (t from the
    /// segment's start).
    SineRoll {
        /// Amplitude, rad.
        amplitude: f64,
        /// Period, s.
        period: f64,
    },
}

/// One segment of a protocol.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Phase it belongs to.
    pub phase: Phase,
    /// Duration, s.
    pub duration: f64,
    /// Contact point in S at the start and the end, m.
    pub p: [Vec3; 2],
    /// Roll at the start and the end, rad.
    pub roll: [f64; 2],
    /// Profile.
    pub shape: Shape,
}

impl Segment {
    /// A segment holding `p` and `roll` for `duration` s.
    #[must_use]
    pub fn hold(phase: Phase, duration: f64, p: Vec3, roll: f64) -> Self {
        Segment { phase, duration, p: [p, p], roll: [roll; 2], shape: Shape::Linear }
    }

    /// The setpoint `tau` s after the segment's start.
    #[must_use]
    pub fn at(&self, tau: f64) -> Setpoint {
        use core::f64::consts::{PI, TAU};
        let d = self.duration.max(1e-9);
        let s = crate::types::clampf(tau / d, 0.0, 1.0);
        let (f, df) = match self.shape {
            Shape::Linear => (s, 1.0 / d),
            Shape::Smooth => (0.5 - 0.5 * libm::cos(PI * s), 0.5 * PI / d * libm::sin(PI * s)),
            Shape::SineRoll { amplitude, period } => {
                let w = TAU / period;
                let tau = crate::types::clampf(tau, 0.0, d);
                return Setpoint {
                    phase: self.phase,
                    s_p_d: self.p[0],
                    s_v_d: Vec3::zeros(),
                    roll: amplitude * libm::sin(w * tau),
                    roll_rate: amplitude * w * libm::cos(w * tau),
                };
            }
        };
        let inside = tau > 0.0 && tau < d;
        let df = if inside { df } else { 0.0 };
        Setpoint {
            phase: self.phase,
            s_p_d: self.p[0] + (self.p[1] - self.p[0]) * f,
            s_v_d: (self.p[1] - self.p[0]) * df,
            roll: self.roll[0] + (self.roll[1] - self.roll[0]) * f,
            roll_rate: (self.roll[1] - self.roll[0]) * df,
        }
    }
}

/// A protocol: segments played one after the other (at most [`MAX_SEGMENTS`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Protocol {
    /// Name (`approach`, `localize`, `static`, `scan-x`, `scan-y`, ...).
    pub name: &'static str,
    /// Segments in order.
    pub segments: heapless::Vec<Segment, MAX_SEGMENTS>,
}

impl Protocol {
    /// A protocol of the given segments; `None` if there are more than [`MAX_SEGMENTS`].
    #[must_use]
    pub fn new(name: &'static str, segments: &[Segment]) -> Option<Self> {
        heapless::Vec::from_slice(segments).ok().map(|segments| Protocol { name, segments })
    }

    /// Total duration, s.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s.duration).sum()
    }

    /// The setpoint `t` seconds after the start (held at the last segment's end afterwards).
    /// Walks at most [`MAX_SEGMENTS`] segments.
    #[must_use]
    pub fn setpoint(&self, t: f64) -> Setpoint {
        let mut start = 0.0;
        for seg in &self.segments {
            if t < start + seg.duration {
                return seg.at(t - start);
            }
            start += seg.duration;
        }
        match self.segments.last() {
            Some(seg) => seg.at(seg.duration),
            None => Setpoint {
                phase: Phase::Hover,
                s_p_d: Vec3::new(0.0, 0.0, HOVER_HEIGHT),
                s_v_d: Vec3::zeros(),
                roll: 0.0,
                roll_rate: 0.0,
            },
        }
    }

    /// Start time and duration of every segment of `phase`, in order.
    pub fn intervals(&self, phase: Phase) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.segments
            .iter()
            .scan(0.0, |start, seg| {
                let s = *start;
                *start += seg.duration;
                Some((s, seg))
            })
            .filter(move |(_, seg)| seg.phase == phase)
            .map(|(s, seg)| (s, seg.duration))
    }

    /// Rolling at a fixed desired position (the paper's contact-point and static
    /// experiments): hover 1 s at 5 mm, smooth descent to 3 mm indentation, settle 2 s, then
    /// `roll = 15 deg sin(2 pi t / 10 s)` for `roll_duration` seconds. A zero `roll_duration`
    /// is the approach alone (touch down and hold).
    #[must_use]
    pub fn rolling(name: &'static str, roll_duration: f64) -> Self {
        let up = Vec3::new(0.0, 0.0, HOVER_HEIGHT);
        let down = Vec3::new(0.0, 0.0, -INDENTATION);
        let amp = ROLL_AMPLITUDE_DEG.to_radians();
        let mut segments = heapless::Vec::new();
        for seg in [
            Segment::hold(Phase::Hover, HOVER, up, 0.0),
            Segment {
                phase: Phase::Descent,
                duration: DESCENT,
                p: [up, down],
                roll: [0.0; 2],
                shape: Shape::Smooth,
            },
            Segment::hold(Phase::Settle, SETTLE, down, 0.0),
            Segment {
                phase: Phase::Roll,
                duration: roll_duration,
                p: [down, down],
                roll: [0.0; 2],
                shape: Shape::SineRoll { amplitude: amp, period: ROLL_PERIOD },
            },
        ] {
            // Four segments fit MAX_SEGMENTS.
            let _ = segments.push(seg);
        }
        Protocol { name, segments }
    }

    /// The paper's scan along the unit direction `axis` (S's x or y): roll to -15 deg while
    /// hovering, touch down, sweep 50 mm at 2.75 mm/s, pause and roll to 0 deg, sweep, pause
    /// and roll to +15 deg, sweep. `sweep_duration` shortens the sweeps (default 50 mm /
    /// 2.75 mm/s); the speed stays 2.75 mm/s.
    #[must_use]
    pub fn scan(name: &'static str, axis: Vec3, sweep_duration: f64) -> Self {
        let amp = ROLL_AMPLITUDE_DEG.to_radians();
        let up = Vec3::new(0.0, 0.0, HOVER_HEIGHT);
        let down = Vec3::new(0.0, 0.0, -INDENTATION);
        let step = axis * (SWEEP_SPEED * sweep_duration);
        let mut segments: heapless::Vec<Segment, MAX_SEGMENTS> = heapless::Vec::new();
        // 5 + 3 sweeps + 2 transitions of 3 segments = 14 segments: within MAX_SEGMENTS, so
        // no push below can fail.
        let mut push = |s: Segment| {
            let _ = segments.push(s);
        };
        push(Segment::hold(Phase::Hover, 0.5, up, 0.0));
        push(Segment {
            phase: Phase::Hover,
            duration: 2.0,
            p: [up, up],
            roll: [0.0, -amp],
            shape: Shape::Smooth,
        });
        push(Segment::hold(Phase::Hover, HOVER, up, -amp));
        push(Segment {
            phase: Phase::Descent,
            duration: DESCENT,
            p: [up, down],
            roll: [-amp; 2],
            shape: Shape::Smooth,
        });
        push(Segment::hold(Phase::Settle, SETTLE, down, -amp));
        let rolls = [-amp, 0.0, amp];
        let mut p = down;
        let mut prev = -amp;
        for (i, roll) in (0u8..).zip(rolls) {
            if i > 0 {
                let t = Phase::Transition(i - 1);
                push(Segment::hold(t, PAUSE, p, prev));
                push(Segment {
                    phase: t,
                    duration: ROLL_TRANSITION,
                    p: [p, p],
                    roll: [prev, roll],
                    shape: Shape::Smooth,
                });
                push(Segment::hold(t, PAUSE, p, roll));
            }
            push(Segment {
                phase: Phase::Sweep(i),
                duration: sweep_duration,
                p: [p, p + step],
                roll: [roll; 2],
                shape: Shape::Linear,
            });
            p += step;
            prev = roll;
        }
        Protocol { name, segments }
    }
}

/// The surface frame S in the base frame O, and the orientation of E at zero roll.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceFrame {
    /// Origin of S in O, m.
    pub o_origin: Vec3,
    /// Rotation from S to O.
    pub o_r_s: Mat3,
    /// Orientation of E at zero roll, O (the roll is about its x axis).
    pub o_r_e0: Mat3,
}

impl SurfaceFrame {
    /// The frame of a flat, horizontal surface aligned with the probe: origin `o_origin`, x
    /// along the roll axis (E's x at zero roll, made horizontal), y = z x x (the direction the
    /// contact moves along the arc when the probe rolls: the paper's contact "Y"), z up.
    #[must_use]
    pub fn aligned(o_origin: Vec3, o_r_e0: Mat3) -> Self {
        let z = Vec3::z();
        let ex = o_r_e0.column(0).into_owned();
        let h = ex - z * ex.dot(&z);
        let x = if h.norm() > 1e-9 { h.normalize() } else { Vec3::x() };
        let y = z.cross(&x);
        SurfaceFrame { o_origin, o_r_s: Mat3::from_columns(&[x, y, z]), o_r_e0 }
    }

    /// A point of S in O.
    #[must_use]
    pub fn o_from_s(&self, s_p: &Vec3) -> Vec3 {
        self.o_origin + self.o_r_s * s_p
    }

    /// A point of O in S.
    #[must_use]
    pub fn s_from_o(&self, o_p: &Vec3) -> Vec3 {
        self.o_r_s.transpose() * (o_p - self.o_origin)
    }

    /// The roll of an E orientation about the zero-roll x axis, rad.
    #[must_use]
    pub fn roll_of(&self, o_r_e: &Mat3) -> f64 {
        so3_log(&(self.o_r_e0.transpose() * o_r_e)).x
    }

    /// The core's reference for a setpoint: `p_d` and `v_d` in O, `R_d = R_E0 R_x(roll)`,
    /// `w_d = roll_rate x_E0`.
    #[must_use]
    pub fn reference(&self, sp: &Setpoint) -> Reference {
        let v = self.o_r_s * sp.s_v_d;
        let axis = self.o_r_e0.column(0).into_owned() * sp.roll_rate;
        Reference {
            o_p_d: self.o_from_s(&sp.s_p_d),
            o_r_d: self.o_r_e0 * rot_x(sp.roll),
            o_twist_d: Vec6::new(v.x, v.y, v.z, axis.x, axis.y, axis.z),
        }
    }
}

/// What the loop is asked to do.
#[derive(Clone, Debug, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "core does not allocate: the protocol is held inline, the plan is built once before the loop"
)]
pub enum Plan {
    /// A fixed reference at every time.
    Hold(Reference),
    /// A protocol in a surface frame.
    Protocol {
        /// The protocol.
        protocol: Protocol,
        /// Its surface frame.
        frame: SurfaceFrame,
    },
}

impl Plan {
    /// The reference and phase `elapsed` s after the first cycle. Bounded work, no allocation.
    #[must_use]
    pub fn at(&self, elapsed: f64) -> (Reference, Phase) {
        match self {
            Plan::Hold(r) => (*r, Phase::Hold),
            Plan::Protocol { protocol, frame } => {
                let sp = protocol.setpoint(elapsed);
                (frame.reference(&sp), sp.phase)
            }
        }
    }

    /// The plan's own duration, s (`None` for a hold: until stopped).
    #[must_use]
    pub fn duration(&self) -> Option<f64> {
        match self {
            Plan::Hold(_) => None,
            Plan::Protocol { protocol, .. } => Some(protocol.duration()),
        }
    }
}

/// The tasks a run can be given (`contactus run --task`), each a [`Plan`] through
/// [`Plan::for_task`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Keep the start pose, contact-aware.
    Hold,
    /// Hover [`HOVER_HEIGHT`] above the surface, touch down to [`INDENTATION`], settle, hold.
    Approach,
    /// The localisation experiment: approach, then roll [`ROLL_AMPLITUDE_DEG`] over
    /// [`ROLL_DURATION`].
    Localize,
    /// The static experiment (the same rolling protocol).
    Static,
    /// The scan: roll to -15 deg, touch down, sweep [`SWEEP_LENGTH`] at [`SWEEP_SPEED`] along
    /// S's y, roll to 0 and +15 deg with a sweep after each.
    Scan,
}

impl Task {
    /// Every task, in the order above.
    pub const ALL: [Task; 5] = [Task::Hold, Task::Approach, Task::Localize, Task::Static, Task::Scan];

    /// The task's name, as the command line and the records spell it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Task::Hold => "hold",
            Task::Approach => "approach",
            Task::Localize => "localize",
            Task::Static => "static",
            Task::Scan => "scan",
        }
    }
}

impl Plan {
    /// The plan of `task` from the start state `start`: a hold keeps the probe's arc point at
    /// `theta_C = 0` and the start orientation; the protocols run in the surface frame with
    /// origin `o_origin` (O, m) aligned with the start orientation ([`SurfaceFrame::aligned`]).
    #[must_use]
    pub fn for_task(task: Task, probe: &ProbeParams, start: &RobotInput, o_origin: Vec3) -> Self {
        let protocol = match task {
            Task::Hold => {
                let (o_p_c, _) = contact_pose(probe, &start.o_p_e, &start.o_r_e, 0.0);
                return Plan::Hold(Reference::hold(o_p_c, start.o_r_e));
            }
            Task::Approach => Protocol::rolling("approach", 0.0),
            Task::Localize => Protocol::rolling("localize", ROLL_DURATION),
            Task::Static => Protocol::rolling("static", ROLL_DURATION),
            Task::Scan => Protocol::scan("scan-y", Vec3::y(), SWEEP_LENGTH / SWEEP_SPEED),
        };
        Plan::Protocol { protocol, frame: SurfaceFrame::aligned(o_origin, start.o_r_e) }
    }
}

/// Workspace and speed limits checked before any motion.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Lower corner of the workspace box in O, m.
    pub workspace_min: [f64; 3],
    /// Upper corner of the workspace box in O, m.
    pub workspace_max: [f64; 3],
    /// Largest Cartesian speed a task may command, m/s.
    pub max_speed: f64,
    /// Largest deviation of the force at rest from the expected bias (the tare's initial
    /// offset) at start, N (`contactus_core::preflight`).
    pub rest_force_max: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            workspace_min: [0.15, -0.6, 0.02],
            workspace_max: [0.85, 0.6, 1.0],
            max_speed: 0.05,
            rest_force_max: 20.0,
        }
    }
}

impl Limits {
    /// True when `p` (O, m) lies inside the workspace box.
    #[must_use]
    pub fn contains(&self, p: &[f64; 3]) -> bool {
        p.iter()
            .zip(self.workspace_min.iter().zip(&self.workspace_max))
            .all(|(v, (lo, hi))| v >= lo && v <= hi)
    }
}

/// Longest stretch of a plan checked before the motion, s.
pub const PLAN_CHECK_HORIZON: f64 = 3600.0;

/// Why a plan may not start.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PlanError {
    /// The start pose of E (O, m) is outside the workspace box.
    StartOutside {
        /// Position of E, O, m.
        o_p_e: [f64; 3],
    },
    /// A target of the plan (O, m) is outside the workspace box or not finite.
    TargetOutside {
        /// Time since the start, s.
        t: f64,
        /// The target, O, m.
        o_p_d: [f64; 3],
    },
    /// A target speed exceeds the limit.
    TooFast {
        /// Time since the start, s.
        t: f64,
        /// The speed (the larger of the commanded `v_d` and the finite difference of `p_d`), m/s.
        speed: f64,
    },
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let v = |p: &[f64; 3]| (p[0], p[1], p[2]);
        match self {
            PlanError::StartOutside { o_p_e } => {
                let (x, y, z) = v(o_p_e);
                write!(f, "the start pose of E [{x:.3}, {y:.3}, {z:.3}] m is outside the workspace box")
            }
            PlanError::TargetOutside { t, o_p_d } => {
                let (x, y, z) = v(o_p_d);
                write!(
                    f,
                    "the task target [{x:.3}, {y:.3}, {z:.3}] m at t = {t:.3} s is outside the workspace box"
                )
            }
            PlanError::TooFast { t, speed } => {
                write!(f, "the task speed {speed:.4} m/s at t = {t:.3} s exceeds limits.max_speed")
            }
        }
    }
}

/// Workspace and speed limits, before any motion: the start pose of E and every target of
/// the plan (sampled every 1 ms over `horizon` s, at most [`PLAN_CHECK_HORIZON`]) inside the
/// box, every target speed (the commanded `v_d` and the finite difference of `p_d`) within
/// `limits.max_speed`. Not for the 1 kHz cycle: it walks up to 3.6 million samples.
///
/// # Errors
/// The first violation, as [`PlanError`].
pub fn check_plan(limits: &Limits, start: &RobotInput, plan: &Plan, horizon: f64) -> Result<(), PlanError> {
    let e: [f64; 3] = start.o_p_e.into();
    if !all_finite(&start.o_p_e) || !limits.contains(&e) {
        return Err(PlanError::StartOutside { o_p_e: e });
    }
    let dt = 1e-3;
    let steps = libm::ceil(crate::types::clampf(horizon, 0.0, PLAN_CHECK_HORIZON) / dt) as u64;
    let mut prev: Option<Vec3> = None;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let (r, _) = plan.at(t);
        let d: [f64; 3] = r.o_p_d.into();
        if !all_finite(&r.o_p_d) || !limits.contains(&d) {
            return Err(PlanError::TargetOutside { t, o_p_d: d });
        }
        let v_cmd = r.o_twist_d.fixed_rows::<3>(0).norm();
        let v_fd = prev.map_or(0.0, |p| (r.o_p_d - p).norm() / dt);
        let speed = v_cmd.max(v_fd);
        if speed.is_nan() || speed > limits.max_speed * (1.0 + 1e-9) {
            return Err(PlanError::TooFast { t, speed });
        }
        prev = Some(r.o_p_d);
    }
    Ok(())
}
