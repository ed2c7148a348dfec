//! Seeded random inputs of the core's real-time paths, for the criterion benches
//! (`lab/benches/pipeline.rs`) and `contactus bench`: in-contact B-mode frames, column
//! profiles, FR3 robot states with references, the image measurement stream and a curved
//! surface.
//!
//! Robot states follow a smooth random joint trajectory around the ready posture, with the
//! pose, zero Jacobian and Coriolis vector of E from the FR3 model the simulator uses
//! ([`contactus_sim::arm::SimArm`]: franka-rs `Model::from_urdf` over `robot/fr3.urdf`, E at
//! the flange, the simulator's probe payload), so pose and Jacobian agree; the wrench is a
//! probe's pressing or hovering one with sensor noise and bias, below the force watchdog.
//!
//! Everything is drawn from one seeded [`Rng`]: a run is repeatable in its inputs, and the
//! inputs vary from call to call so no work can be hoisted out of a timed loop.

use contactus_core::Layout;
use contactus_core::Params;
use contactus_core::config::FR3_Q_READY;
use contactus_core::controller::{Reference, RobotInput};
use contactus_core::frame::Pixel;
use contactus_core::geometry::{arc_velocity, contact_pose};
use contactus_core::law::LawInput;
use contactus_core::record::{Localization, Measurement};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_sim::arm::{ArmError, ArmParams, SimArm};
use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;

/// The generators' random source.
pub type Rng = ChaCha8Rng;

/// A generator seeded with `seed`.
#[must_use]
pub fn rng(seed: u64) -> Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Axial samples (rows) of a bench frame.
pub const ROWS: usize = 512;
/// Scan lines (columns) of a bench frame.
pub const COLS: usize = 128;

/// FR3 joint position limits, rad (datasheet).
pub const Q_MIN: [f64; 7] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
/// FR3 joint position limits, rad (datasheet).
pub const Q_MAX: [f64; 7] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];

/// A coupled band of an in-contact frame: parabolic across the scan lines, attenuated with
/// depth, over a dim background.
#[derive(Clone, Copy, Debug)]
pub struct Band {
    centre: f64,
    half_width: f64,
    amplitude: f64,
    background: f64,
    attenuation: f64,
}

impl Band {
    /// A random band: centre anywhere on the image but the outer 10 lines, 15–45 lines
    /// half-width, peak 60–160 over a background of 0–8.
    pub fn random(r: &mut Rng) -> Self {
        Self {
            centre: r.random_range(10.0..(COLS as f64 - 10.0)),
            half_width: r.random_range(15.0..45.0),
            amplitude: r.random_range(60.0..160.0),
            background: r.random_range(0.0..8.0),
            attenuation: r.random_range(0.5..2.5),
        }
    }

    /// Intensity of pixel `(m, j)` in `0..=255` with multiplicative speckle `speckle`.
    #[must_use]
    pub fn at(&self, m: usize, j: usize, speckle: f64) -> f64 {
        let x = (j as f64 - self.centre) / self.half_width;
        let across = (1.0 - x * x).max(0.0);
        let depth = (-self.attenuation * m as f64 / ROWS as f64).exp();
        (self.background + self.amplitude * across * depth * speckle).min(255.0)
    }
}

/// Pixel types the generators write.
pub trait GenPixel: Copy + Pixel {
    /// From a `0..=255` intensity.
    fn from_intensity(v: f64) -> Self;
}

impl GenPixel for u8 {
    fn from_intensity(v: f64) -> Self {
        v as u8
    }
}

impl GenPixel for u16 {
    fn from_intensity(v: f64) -> Self {
        (v * 256.0) as u16
    }
}

impl GenPixel for f32 {
    fn from_intensity(v: f64) -> Self {
        v as f32
    }
}

/// One random in-contact frame of `ROWS x COLS`, stored in `layout` order: a random
/// [`Band`] with speckle in `[0.5, 1.5)`. Its column-sum peak is far above the paper's
/// `mu_c = 2000`.
pub fn frame<P: GenPixel>(r: &mut Rng, layout: Layout) -> Vec<P> {
    let band = Band::random(r);
    let mut px = vec![P::from_intensity(0.0); ROWS * COLS];
    for m in 0..ROWS {
        for j in 0..COLS {
            let i = match layout {
                Layout::RowMajor => m * COLS + j,
                Layout::ScanLineMajor => j * ROWS + m,
            };
            px[i] = P::from_intensity(band.at(m, j, r.random_range(0.5..1.5)));
        }
    }
    px
}

/// `count` distinct in-contact u8 frames, row-major, without a per-pixel draw for each (pools
/// larger than the cache): up to 8 random base frames, then copies of them brightened by a
/// random offset per row, so every copy differs in most of its bytes and comes from memory.
pub fn frame_pool_u8(r: &mut Rng, count: usize) -> Vec<Vec<u8>> {
    let bases: Vec<Vec<u8>> = (0..count.min(8)).map(|_| frame::<u8>(r, Layout::RowMajor)).collect();
    (0..count)
        .map(|k| {
            let mut f = bases.get(k % bases.len().max(1)).cloned().unwrap_or_default();
            if k >= bases.len() {
                for row in f.chunks_exact_mut(COLS) {
                    let off: u8 = r.random_range(0..8);
                    for p in row {
                        *p = p.saturating_add(off);
                    }
                }
            }
            f
        })
        .collect()
}

/// A random column profile of `COLS` columns, scaled like a u8 column sum of `ROWS` samples:
/// one or two bumps of random width and height (possibly cut by an image edge), a floor and
/// noise. Always has a positive peak.
pub fn profile(r: &mut Rng) -> Vec<f64> {
    let bumps = if r.random_range(0.0..1.0) < 0.3 { 2 } else { 1 };
    let params: Vec<(f64, f64, f64)> = (0..bumps)
        .map(|_| {
            (r.random_range(-20.0..COLS as f64 + 20.0), r.random_range(3.0..80.0), r.random_range(0.2..1.0))
        })
        .collect();
    let floor = r.random_range(0.0..0.3);
    let noise = r.random_range(0.0..0.1);
    (0..COLS)
        .map(|j| {
            let bump: f64 = params
                .iter()
                .map(|&(c, w, h)| {
                    let x = (j as f64 - c) / w;
                    h * (1.0 - x * x).max(0.0)
                })
                .sum();
            (floor + bump + noise * r.random_range(0.0..1.0) + 1e-3) * ROWS as f64 * 255.0
        })
        .collect()
}

fn rot_x(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// FR3 robot states along a smooth random joint trajectory around the ready posture
/// ([`FR3_Q_READY`]): amplitudes up to 0.4 rad, frequencies 0.05–0.5 Hz, random phases.
pub struct RobotSim {
    arm: SimArm,
    amp: [f64; 7],
    freq: [f64; 7],
    phase: [f64; 7],
}

impl std::fmt::Debug for RobotSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotSim")
            .field("amp", &self.amp)
            .field("freq", &self.freq)
            .field("phase", &self.phase)
            .finish()
    }
}

impl RobotSim {
    /// A random trajectory on the simulator's FR3 model.
    ///
    /// # Errors
    /// When the FR3 model cannot be built from the URDF.
    pub fn random(r: &mut Rng) -> Result<Self, ArmError> {
        let arm = SimArm::new(ArmParams::default(), FR3_Q_READY)?;
        let mut s = Self { arm, amp: [0.0; 7], freq: [0.0; 7], phase: [0.0; 7] };
        for i in 0..7 {
            s.amp[i] = r.random_range(0.0..0.4);
            s.freq[i] = r.random_range(0.05..0.5);
            s.phase[i] = r.random_range(0.0..std::f64::consts::TAU);
        }
        Ok(s)
    }

    /// Pose of E `(o_p_e, o_r_e)` at the ready posture.
    #[must_use]
    pub fn ready_pose(&self) -> (Vec3, Mat3) {
        self.arm.pose_at(&FR3_Q_READY)
    }

    /// The state at `t`: joints on the trajectory (clamped to the limits), velocities with
    /// noise, the model's pose, Jacobian and Coriolis vector, and a pressing (2–20 N along
    /// -z) or hovering wrench with sensor noise and a bias; `contact` picks which.
    pub fn input(&self, r: &mut Rng, t: f64, contact: bool) -> RobotInput {
        let mut q = [0.0; 7];
        let mut dq = [0.0; 7];
        for i in 0..7 {
            let w = std::f64::consts::TAU * self.freq[i];
            let arg = w * t + self.phase[i];
            q[i] = (FR3_Q_READY[i] + self.amp[i] * arg.sin()).clamp(Q_MIN[i], Q_MAX[i]);
            dq[i] = self.amp[i] * w * arg.cos() + r.random_range(-0.005..0.005);
        }
        let (o_p_e, o_r_e) = self.arm.pose_at(&q);
        let j_e = self.arm.jacobian_at(&q);
        let coriolis = self.arm.coriolis_at(&q, &dq);
        let fz = if contact { -r.random_range(2.0..20.0) } else { r.random_range(-0.5..0.5) };
        let mut noise = |s: f64| r.random_range(-s..s);
        let o_f_ext =
            Vec6::new(noise(1.0) + 0.3, noise(1.0) - 0.2, fz + 0.8, noise(0.2), noise(0.2), noise(0.05));
        RobotInput { t, q: Vec7::from(q), dq: Vec7::from(dq), o_p_e, o_r_e, j_e, o_f_ext, coriolis }
    }

    /// A reference near the arc tip: a point a few mm off the flange's 0.05 m point along
    /// z_E, the flange orientation tilted by up to ~3 deg about x, a small twist.
    pub fn reference(r: &mut Rng, input: &RobotInput) -> Reference {
        let off = Vec3::new(r.random_range(-0.005..0.005), r.random_range(-0.005..0.005), -0.003);
        let tilt = rot_x(r.random_range(-0.05..0.05));
        let tip = input.o_p_e + input.o_r_e * Vec3::new(0.0, 0.0, 0.05);
        let mut re = Reference::hold(tip + off, input.o_r_e * tilt);
        re.o_twist_d = Vec6::from_fn(|_, _| r.random_range(-0.01..0.01));
        re
    }
}

/// The `k`-th image measurement of a periodic stream at time `t`: in contact for 20 frames,
/// then out of contact for 20 (at ~9 Hz a tare onset every ~4.4 s), the fit random.
pub fn measurement(r: &mut Rng, k: u32, t: f64) -> Measurement {
    let contact = (k / 20) % 2 == 1;
    let loc = contact.then(|| localization(r));
    Measurement { t, seq: k, peak: r.random_range(1000.0..40_000.0), contact, loc }
}

fn localization(r: &mut Rng) -> Localization {
    Localization {
        a: r.random_range(0.6..1.0),
        b: r.random_range(10.0..118.0),
        residual: r.random_range(0.0..2.0),
        valid: r.random_range(30..128),
        theta: r.random_range(-0.4..0.4),
    }
}

/// An irregular image stream: contact on and off for random stretches of 5–44 frames, and
/// now and then (5 % of the switches) an outage of 0.6–1.5 s, longer than the stale timeout.
#[derive(Clone, Debug)]
pub struct Stream {
    seq: u32,
    contact: bool,
    frames_left: u32,
    outage_until: f64,
}

impl Default for Stream {
    /// Out of contact for the first 30 frames.
    fn default() -> Self {
        Stream { seq: 0, contact: false, frames_left: 30, outage_until: 0.0 }
    }
}

impl Stream {
    /// Whether the frames are in contact now.
    #[must_use]
    pub fn contact(&self) -> bool {
        self.contact
    }

    /// The measurement of a frame acquired at `t` (None during an outage).
    pub fn next(&mut self, r: &mut Rng, t: f64) -> Option<Measurement> {
        if t < self.outage_until {
            return None;
        }
        if self.frames_left == 0 {
            self.contact = !self.contact;
            self.frames_left = r.random_range(5..45);
            if r.random_range(0.0..1.0) < 0.05 {
                self.outage_until = t + r.random_range(0.6..1.5);
            }
        }
        self.frames_left -= 1;
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let loc = self.contact.then(|| localization(r));
        Some(Measurement { t, seq, peak: r.random_range(1000.0..40_000.0), contact: self.contact, loc })
    }
}

/// A gently curved surface of `n` points (O, m) on a 0.2 m square grid whose centre is
/// `below` (e.g. a little under the arc at the ready pose), sagging 2 (x^2 + y^2) with
/// 0.1 mm of noise.
pub fn surface_points(r: &mut Rng, n: usize, below: &Vec3) -> Vec<[f64; 3]> {
    let side = ((n as f64).sqrt().ceil() as usize).max(1);
    let pitch = 0.2 / side as f64;
    (0..n)
        .map(|i| {
            let (x, y) = ((i % side) as f64 * pitch - 0.1, (i / side) as f64 * pitch - 0.1);
            [below.x + x, below.y + y, below.z - 2.0 * (x * x + y * y) + r.random_range(-1e-4..1e-4)]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use contactus_core::{FrameProcessor, FrameView, Params};

    #[test]
    fn the_jacobian_is_the_derivative_of_the_flange_position() {
        // An oracle independent of the model's Jacobian: finite differences of its pose.
        let mut r = rng(2);
        let sim = RobotSim::random(&mut r).unwrap();
        let input = sim.input(&mut r, 1.3, true);
        let q: [f64; 7] = input.q.into();
        for k in 0..7 {
            let mut q2 = q;
            q2[k] += 1e-7;
            let (p2, _) = sim.arm.pose_at(&q2);
            let fd = (p2 - input.o_p_e) / 1e-7;
            for row in 0..3 {
                assert!((fd[row] - input.j_e[(row, k)]).abs() < 1e-5, "joint {k} row {row}");
            }
        }
    }

    #[test]
    fn robot_states_stay_within_the_joint_limits_and_are_finite() {
        let mut r = rng(4);
        let sim = RobotSim::random(&mut r).unwrap();
        for i in 0..200 {
            let input = sim.input(&mut r, f64::from(i) * 0.05, i % 2 == 0);
            for j in 0..7 {
                assert!((Q_MIN[j]..=Q_MAX[j]).contains(&input.q[j]), "q{j} = {}", input.q[j]);
            }
            assert!(input.coriolis.iter().chain(input.o_f_ext.iter()).all(|v| v.is_finite()));
        }
    }

    #[test]
    fn generated_frames_are_in_contact() {
        let mut r = rng(3);
        let mut fp = FrameProcessor::new(&Params::paper());
        for f in frame_pool_u8(&mut r, 12) {
            let view = FrameView::new(&f, ROWS, COLS, Layout::RowMajor).unwrap();
            let m = fp.process(&view, 0.0).unwrap();
            assert!(m.contact && m.peak > 2000.0 && m.loc.is_some());
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_inputs() {
        let draw = |seed| {
            let mut r = rng(seed);
            let sim = RobotSim::random(&mut r).unwrap();
            sim.input(&mut r, 0.5, true)
        };
        assert_eq!(draw(9), draw(9));
    }
}

/// Owned inputs of one law evaluation (`law::impedance`), for the law's benches.
#[derive(Clone, Copy, Debug)]
pub struct LawCase {
    /// Flange position, O, m.
    pub o_p_e: Vec3,
    /// Flange orientation.
    pub o_r_e: Mat3,
    /// Contact point on the arc, O, m.
    pub o_p_c: Vec3,
    /// Arc velocity of the contact point, m/s.
    pub o_v_theta: Vec3,
    /// Zero Jacobian of E.
    pub j_e: Jac,
    /// Joint positions, rad.
    pub q: Vec7,
    /// Joint velocities, rad/s.
    pub dq: Vec7,
    /// Coriolis torques, N m.
    pub coriolis: Vec7,
    /// Desired contact point, O, m.
    pub o_p_d: Vec3,
    /// Desired orientation.
    pub o_r_d: Mat3,
    /// Desired twist.
    pub o_twist_d: Vec6,
    /// Wrench fed forward, N and N m.
    pub o_f_e: Vec6,
}

impl LawCase {
    /// The state of `sim` at robot time `t` (pressing when `contact`), a reference near the
    /// arc tip, and a random contact point and arc velocity on `params`' probe.
    pub fn random(rng: &mut Rng, sim: &RobotSim, params: &Params, t: f64, contact: bool) -> Self {
        let input = sim.input(rng, t, contact);
        let reference = RobotSim::reference(rng, &input);
        let theta = rng.random_range(-0.4..0.4);
        let (o_p_c, _) = contact_pose(&params.probe, &input.o_p_e, &input.o_r_e, theta);
        let o_v_theta = arc_velocity(&params.probe, &input.o_r_e, theta, rng.random_range(-1.0..1.0));
        Self {
            o_p_e: input.o_p_e,
            o_r_e: input.o_r_e,
            o_p_c,
            o_v_theta,
            j_e: input.j_e,
            q: input.q,
            dq: input.dq,
            coriolis: input.coriolis,
            o_p_d: reference.o_p_d,
            o_r_d: reference.o_r_d,
            o_twist_d: reference.o_twist_d,
            o_f_e: input.o_f_ext,
        }
    }

    /// The law's borrowed input.
    #[must_use]
    pub fn input(&self) -> LawInput<'_> {
        LawInput {
            o_p_e: &self.o_p_e,
            o_r_e: &self.o_r_e,
            o_p_c: &self.o_p_c,
            o_v_theta: &self.o_v_theta,
            j_e: &self.j_e,
            q: &self.q,
            dq: &self.dq,
            coriolis: &self.coriolis,
            o_p_d: &self.o_p_d,
            o_r_d: &self.o_r_d,
            o_twist_d: &self.o_twist_d,
            o_f_e: &self.o_f_e,
        }
    }
}
