//! The paper's experiment protocols (method.md §8, the paper's "Results"), as desired
//! trajectories over time in a surface frame — independent of what executes them (the
//! simulator here, an FR3 through `contactus run` later).
//!
//! A protocol is a list of [`Segment`]s. Each gives the desired contact point in the surface
//! frame S and the desired roll about the probe's x axis (E's x at the start pose), as
//! functions of the time since the protocol started. [`SurfaceFrame::reference`] turns a
//! [`Setpoint`] into the core's [`Reference`] in the base frame O.
//!
//! Surface frame S: origin on the phantom surface under the probe's lowest arc point at the
//! start pose, z along the outward surface normal, x along the probe's roll axis and y the
//! direction in which the contact moves along the arc when the probe rolls (the paper's
//! contact "Y"); see [`SurfaceFrame::aligned`]. On the FR3 at its ready pose the flange is
//! turned 45 deg about the vertical, so S is turned 45 deg from O.

use contactus_core::Reference;
use contactus_core::geometry::rot_x;
use contactus_core::types::{Mat3, Vec3, Vec6};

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
/// Roll amplitude of the rolling protocol and the scan's roll angles, rad (paper: 15 deg).
pub const ROLL_AMPLITUDE_DEG: f64 = 15.0;
/// Period of the sinusoidal roll, s (the paper gives none; 10 s is 9.4 deg/s at zero roll).
pub const ROLL_PERIOD: f64 = 10.0;
/// Default duration of the rolling phase, s (two periods).
pub const ROLL_DURATION: f64 = 20.0;
/// Scan: sweep length, m, and speed, m/s (paper: 50 mm at about 2.75 mm/s).
pub const SWEEP_LENGTH: f64 = 0.050;
/// Scan sweep speed, m/s.
pub const SWEEP_SPEED: f64 = 0.00275;
/// Scan: duration of each roll transition (15 deg), s (the paper gives none; 3 deg/s mean).
pub const ROLL_TRANSITION: f64 = 5.0;
/// Scan: translation paused before and after each roll transition, s.
pub const PAUSE: f64 = 0.5;

/// What part of a protocol a time belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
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
}

impl Phase {
    /// Short name for CSV files.
    #[must_use]
    pub fn name(self) -> String {
        match self {
            Phase::Hover => "hover".into(),
            Phase::Descent => "descent".into(),
            Phase::Settle => "settle".into(),
            Phase::Roll => "roll".into(),
            Phase::Sweep(i) => format!("sweep{i}"),
            Phase::Transition(i) => format!("transition{i}"),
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
    fn at(&self, tau: f64) -> Setpoint {
        let d = self.duration.max(1e-9);
        let s = (tau / d).clamp(0.0, 1.0);
        let (f, df) = match self.shape {
            Shape::Linear => (s, 1.0 / d),
            Shape::Smooth => {
                let pi = std::f64::consts::PI;
                (0.5 - 0.5 * (pi * s).cos(), 0.5 * pi / d * (pi * s).sin())
            }
            Shape::SineRoll { amplitude, period } => {
                let w = std::f64::consts::TAU / period;
                let tau = tau.clamp(0.0, d);
                return Setpoint {
                    phase: self.phase,
                    s_p_d: self.p[0],
                    s_v_d: Vec3::zeros(),
                    roll: amplitude * (w * tau).sin(),
                    roll_rate: amplitude * w * (w * tau).cos(),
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

/// A protocol: segments played one after the other.
#[derive(Clone, Debug, PartialEq)]
pub struct Protocol {
    /// Name (`localize`, `static`, `scan-x`, `scan-y`).
    pub name: String,
    /// Segments in order.
    pub segments: Vec<Segment>,
}

impl Protocol {
    /// Total duration, s.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s.duration).sum()
    }

    /// The setpoint `t` seconds after the start (held at the last segment's end afterwards).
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

    /// Start time and duration of every segment of `phase`.
    #[must_use]
    pub fn intervals(&self, phase: Phase) -> Vec<(f64, f64)> {
        let mut start = 0.0;
        let mut out = Vec::new();
        for seg in &self.segments {
            if seg.phase == phase {
                out.push((start, seg.duration));
            }
            start += seg.duration;
        }
        out
    }

    /// Rolling at a fixed desired position (the paper's contact-point and static
    /// experiments): hover 1 s at 5 mm, smooth descent to 3 mm indentation, settle 2 s, then
    /// `roll = 15 deg sin(2 pi t / 10 s)` for `roll_duration` seconds.
    #[must_use]
    pub fn rolling(name: &str, roll_duration: f64) -> Self {
        let up = Vec3::new(0.0, 0.0, HOVER_HEIGHT);
        let down = Vec3::new(0.0, 0.0, -INDENTATION);
        let amp = ROLL_AMPLITUDE_DEG.to_radians();
        Protocol {
            name: name.into(),
            segments: vec![
                Segment {
                    phase: Phase::Hover,
                    duration: HOVER,
                    p: [up, up],
                    roll: [0.0; 2],
                    shape: Shape::Linear,
                },
                Segment {
                    phase: Phase::Descent,
                    duration: DESCENT,
                    p: [up, down],
                    roll: [0.0; 2],
                    shape: Shape::Smooth,
                },
                Segment {
                    phase: Phase::Settle,
                    duration: SETTLE,
                    p: [down, down],
                    roll: [0.0; 2],
                    shape: Shape::Linear,
                },
                Segment {
                    phase: Phase::Roll,
                    duration: roll_duration,
                    p: [down, down],
                    roll: [0.0; 2],
                    shape: Shape::SineRoll { amplitude: amp, period: ROLL_PERIOD },
                },
            ],
        }
    }

    /// The paper's scan along the unit direction `axis` (S's x or y): roll to -15 deg while
    /// hovering, touch down, sweep 50 mm at 2.75 mm/s, pause and roll to 0 deg, sweep, pause
    /// and roll to +15 deg, sweep. `sweep_duration` shortens the sweeps (default 50 mm /
    /// 2.75 mm/s); the speed stays 2.75 mm/s.
    #[must_use]
    pub fn scan(name: &str, axis: Vec3, sweep_duration: f64) -> Self {
        let amp = ROLL_AMPLITUDE_DEG.to_radians();
        let up = Vec3::new(0.0, 0.0, HOVER_HEIGHT);
        let down = Vec3::new(0.0, 0.0, -INDENTATION);
        let step = axis * (SWEEP_SPEED * sweep_duration);
        let hold = |phase, duration, p: Vec3, roll: f64| Segment {
            phase,
            duration,
            p: [p, p],
            roll: [roll; 2],
            shape: Shape::Linear,
        };
        let mut segments = vec![
            hold(Phase::Hover, 0.5, up, 0.0),
            Segment {
                phase: Phase::Hover,
                duration: 2.0,
                p: [up, up],
                roll: [0.0, -amp],
                shape: Shape::Smooth,
            },
            hold(Phase::Hover, HOVER, up, -amp),
            Segment {
                phase: Phase::Descent,
                duration: DESCENT,
                p: [up, down],
                roll: [-amp; 2],
                shape: Shape::Smooth,
            },
            hold(Phase::Settle, SETTLE, down, -amp),
        ];
        let rolls = [-amp, 0.0, amp];
        let mut p = down;
        for (i, &roll) in rolls.iter().enumerate() {
            let i8 = i as u8;
            if i > 0 {
                let t = Phase::Transition(i8 - 1);
                segments.push(hold(t, PAUSE, p, rolls[i - 1]));
                segments.push(Segment {
                    phase: t,
                    duration: ROLL_TRANSITION,
                    p: [p, p],
                    roll: [rolls[i - 1], roll],
                    shape: Shape::Smooth,
                });
                segments.push(hold(t, PAUSE, p, roll));
            }
            segments.push(Segment {
                phase: Phase::Sweep(i8),
                duration: sweep_duration,
                p: [p, p + step],
                roll: [roll; 2],
                shape: Shape::Linear,
            });
            p += step;
        }
        Protocol { name: name.into(), segments }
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
        contactus_core::geometry::so3_log(&(self.o_r_e0.transpose() * o_r_e)).x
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scan_sweeps_50_mm_three_times_and_rolls_between_sweeps() {
        let p = Protocol::scan("scan-y", Vec3::y(), SWEEP_LENGTH / SWEEP_SPEED);
        let sweeps: Vec<_> = (0..3).flat_map(|i| p.intervals(Phase::Sweep(i))).collect();
        assert_eq!(sweeps.len(), 3);
        let (t0, d) = sweeps[1];
        let a = p.setpoint(t0 + 1e-9);
        let b = p.setpoint(t0 + d - 1e-9);
        assert!(((b.s_p_d - a.s_p_d).y - 0.05).abs() < 1e-6);
        assert!((a.s_v_d.y - SWEEP_SPEED).abs() < 1e-12);
        assert!(a.roll.abs() < 1e-12);
        let last = p.setpoint(p.duration() - 1e-6);
        assert!((last.roll - 15f64.to_radians()).abs() < 1e-9);
        assert!((last.s_p_d.z + INDENTATION).abs() < 1e-12);
        assert!((p.setpoint(0.0).roll).abs() < 1e-12);
    }

    #[test]
    fn rolling_moves_the_lowest_arc_point_along_the_surface_frames_y_only() {
        // GIVEN the FR3 ready pose's flange (turned -45 deg about the vertical, pointing down),
        // WHEN the probe rolls about its x axis, THEN the lowest arc point moves along S's y
        // (the contact "Y") and not along S's x, by about r_p sin(roll).
        let q = -std::f64::consts::FRAC_PI_4;
        let rz = Mat3::new(q.cos(), -q.sin(), 0.0, q.sin(), q.cos(), 0.0, 0.0, 0.0, 1.0);
        let r0 = rz * rot_x(std::f64::consts::PI);
        let frame = SurfaceFrame::aligned(Vec3::zeros(), r0);
        let probe = contactus_core::config::ProbeParams {
            radius: 0.05,
            span: 48f64.to_radians(),
            e_c_p: [0.0, 0.0, 0.05],
        };
        let arc = contactus_core::geometry::arc_point_e;
        let low0 = r0 * arc(&probe, 0.0);
        for deg in [-15.0f64, 15.0] {
            let r = r0 * rot_x(deg.to_radians());
            let low = r * arc(&probe, contactus_sim::phantom::lowest_point_theta(&r));
            let d = frame.o_r_s.transpose() * (low - low0);
            assert!(d.x.abs() < 1e-12, "{deg}: {d:?}");
            assert!((d.y.abs() - 0.05 * deg.to_radians().sin().abs()).abs() < 1e-3, "{deg}: {d:?}");
        }
        assert!((frame.roll_of(&(r0 * rot_x(0.2))) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn the_rolling_rate_is_the_derivative_of_the_roll() {
        let p = Protocol::rolling("static", 20.0);
        let t = HOVER + DESCENT + SETTLE + 3.3;
        let h = 1e-6;
        let fd = (p.setpoint(t + h).roll - p.setpoint(t - h).roll) / (2.0 * h);
        assert!((fd - p.setpoint(t).roll_rate).abs() < 1e-6);
        let fz = (p.setpoint(1.5 + h).s_p_d.z - p.setpoint(1.5 - h).s_p_d.z) / (2.0 * h);
        assert!((fz - p.setpoint(1.5).s_v_d.z).abs() < 1e-6);
    }
}
