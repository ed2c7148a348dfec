//! Input generators shared by the benches: synthetic B-mode frames with a coupled band, and
//! robot-like FR3 states (forward kinematics, so pose and Jacobian agree).
//!
//! Everything is seeded: a run is repeatable, and the inputs vary from call to call so the
//! compiler cannot hoist work out of the timed loop.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics
#![allow(dead_code)] // each bench binary uses a subset

use contactus_core::controller::{Reference, RobotInput};
use contactus_core::record::{Localization, Measurement};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Frame size used throughout: 512 axial samples by 128 scan lines.
pub const ROWS: usize = 512;
/// Scan lines.
pub const COLS: usize = 128;

/// A seeded generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Intensity of pixel `(m, j)` of an in-contact frame, as f64 in `0..=255`: a coupled band
/// (parabolic across, attenuated with depth) plus background, with speckle `s` in `[0.5, 1.5)`.
#[derive(Clone, Copy, Debug)]
pub struct Band {
    centre: f64,
    half_width: f64,
    amplitude: f64,
    background: f64,
    attenuation: f64,
}

impl Band {
    /// A random band: centre anywhere on the image, 15–45 columns half-width.
    pub fn random(r: &mut ChaCha8Rng) -> Self {
        Self {
            centre: r.random_range(10.0..(COLS as f64 - 10.0)),
            half_width: r.random_range(15.0..45.0),
            amplitude: r.random_range(60.0..160.0),
            background: r.random_range(0.0..8.0),
            attenuation: r.random_range(0.5..2.5),
        }
    }

    /// Pixel value in `0..=255` before scaling to the pixel type.
    pub fn at(&self, m: usize, j: usize, speckle: f64) -> f64 {
        let x = (j as f64 - self.centre) / self.half_width;
        let across = (1.0 - x * x).max(0.0);
        let depth = (-self.attenuation * m as f64 / ROWS as f64).exp();
        (self.background + self.amplitude * across * depth * speckle).min(255.0)
    }
}

/// Pixel types the benches generate.
pub trait GenPixel: Copy + contactus_core::frame::Pixel {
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

/// One random in-contact frame, stored in `layout` order.
pub fn frame<P: GenPixel>(r: &mut ChaCha8Rng, layout: contactus_core::Layout) -> Vec<P> {
    let band = Band::random(r);
    let mut px = vec![P::from_intensity(0.0); ROWS * COLS];
    for m in 0..ROWS {
        for j in 0..COLS {
            let v = P::from_intensity(band.at(m, j, r.random_range(0.5..1.5)));
            let i = match layout {
                contactus_core::Layout::RowMajor => m * COLS + j,
                contactus_core::Layout::ScanLineMajor => j * ROWS + m,
            };
            px[i] = v;
        }
    }
    px
}

/// Many distinct u8 frames without a per-pixel random draw (for pools larger than the cache):
/// a few base frames, each copy with a random brightness offset per row, so every byte
/// differs between copies and must be read from memory.
pub fn frame_pool_u8(r: &mut ChaCha8Rng, count: usize) -> Vec<Vec<u8>> {
    let bases: Vec<Vec<u8>> = (0..8).map(|_| frame::<u8>(r, contactus_core::Layout::RowMajor)).collect();
    (0..count)
        .map(|k| {
            let mut f = bases[k % bases.len()].clone();
            for row in f.chunks_exact_mut(COLS) {
                let off: u8 = r.random_range(0..8);
                for p in row {
                    *p = p.saturating_add(off);
                }
            }
            f
        })
        .collect()
}

/// FR3 kinematics (modified Denavit–Hartenberg, Craig convention, as in the Franka
/// documentation): `(a, d, alpha)` per joint, then the flange offset along z.
const DH: [(f64, f64, f64); 7] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -core::f64::consts::FRAC_PI_2),
    (0.0, 0.316, core::f64::consts::FRAC_PI_2),
    (0.0825, 0.0, core::f64::consts::FRAC_PI_2),
    (-0.0825, 0.384, -core::f64::consts::FRAC_PI_2),
    (0.0, 0.0, core::f64::consts::FRAC_PI_2),
    (0.088, 0.0, core::f64::consts::FRAC_PI_2),
];
const FLANGE_D: f64 = 0.107;

/// FR3 joint limits, rad.
pub const Q_MIN: [f64; 7] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
/// FR3 joint limits, rad.
pub const Q_MAX: [f64; 7] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];

fn rot_x(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn rot_z(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Flange pose `(p_E, R_E)` and zero Jacobian of E (linear rows first) at `q`, in O.
pub fn forward_kinematics(q: &Vec7) -> (Vec3, Mat3, Jac) {
    let mut r = Mat3::identity();
    let mut p = Vec3::zeros();
    let mut axes = [Vec3::zeros(); 7];
    let mut origins = [Vec3::zeros(); 7];
    for (i, &(a, d, alpha)) in DH.iter().enumerate() {
        // T_i = RotX(alpha) TransX(a) RotZ(q_i) TransZ(d)
        r *= rot_x(alpha);
        p += r * Vec3::new(a, 0.0, 0.0);
        r *= rot_z(q[i]);
        p += r * Vec3::new(0.0, 0.0, d);
        axes[i] = r.column(2).into_owned();
        origins[i] = p;
    }
    p += r * Vec3::new(0.0, 0.0, FLANGE_D);
    let mut j = Jac::zeros();
    for i in 0..7 {
        let lin = axes[i].cross(&(p - origins[i]));
        for k in 0..3 {
            j[(k, i)] = lin[k];
            j[(k + 3, i)] = axes[i][k];
        }
    }
    (p, r, j)
}

/// A robot-like state: a smooth random joint trajectory around the ready posture, with
/// consistent pose and Jacobian, a wrench of a probe pressing a phantom (or hovering), and
/// small Coriolis torques. All finite, within joint limits and the force watchdog.
#[derive(Clone, Copy, Debug)]
pub struct RobotSim {
    amp: [f64; 7],
    freq: [f64; 7],
    phase: [f64; 7],
}

impl RobotSim {
    /// Random amplitudes (up to 0.4 rad), frequencies (0.05–0.5 Hz) and phases.
    pub fn random(r: &mut ChaCha8Rng) -> Self {
        let mut s = Self { amp: [0.0; 7], freq: [0.0; 7], phase: [0.0; 7] };
        for i in 0..7 {
            s.amp[i] = r.random_range(0.0..0.4);
            s.freq[i] = r.random_range(0.05..0.5);
            s.phase[i] = r.random_range(0.0..core::f64::consts::TAU);
        }
        s
    }

    /// The state at time `t`; `contact` selects a pressing or a hovering wrench.
    pub fn input(&self, r: &mut ChaCha8Rng, t: f64, contact: bool) -> RobotInput {
        let ready = contactus_core::config::FR3_Q_READY;
        let mut q = Vec7::zeros();
        let mut dq = Vec7::zeros();
        for i in 0..7 {
            let w = core::f64::consts::TAU * self.freq[i];
            let arg = w * t + self.phase[i];
            q[i] = (ready[i] + self.amp[i] * arg.sin()).clamp(Q_MIN[i], Q_MAX[i]);
            dq[i] = self.amp[i] * w * arg.cos() + r.random_range(-0.005..0.005);
        }
        let (o_p_e, o_r_e, j_e) = forward_kinematics(&q);
        let noise = |r: &mut ChaCha8Rng, s: f64| r.random_range(-s..s);
        let fz = if contact { -r.random_range(2.0..20.0) } else { noise(r, 0.5) };
        let o_f_ext = Vec6::new(
            noise(r, 1.0) + 0.3,
            noise(r, 1.0) - 0.2,
            fz + 0.8,
            noise(r, 0.2),
            noise(r, 0.2),
            noise(r, 0.05),
        );
        let coriolis = Vec7::from_fn(|_, _| noise(r, 0.5));
        RobotInput { t, q, dq, o_p_e, o_r_e, j_e, o_f_ext, coriolis }
    }

    /// A reference near the current contact point: hold the flange orientation, a few mm off.
    pub fn reference(r: &mut ChaCha8Rng, input: &RobotInput) -> Reference {
        let off = Vec3::new(r.random_range(-0.005..0.005), r.random_range(-0.005..0.005), -0.003);
        let tilt = rot_x(r.random_range(-0.05..0.05));
        let mut re =
            Reference::hold(input.o_p_e + input.o_r_e * Vec3::new(0.0, 0.0, 0.05) + off, input.o_r_e * tilt);
        re.o_twist_d = Vec6::from_fn(|_, _| r.random_range(-0.01..0.01));
        re
    }
}

/// The `k`-th image measurement of a ~9 Hz stream at time `t`: contact for 20 frames, then
/// out of contact for 20 (so the tare takes a new offset every ~4.4 s), angle random.
pub fn measurement(r: &mut ChaCha8Rng, k: u32, t: f64) -> Measurement {
    let contact = (k / 20) % 2 == 1;
    let loc = contact.then(|| Localization {
        a: r.random_range(0.6..1.0),
        b: r.random_range(10.0..118.0),
        residual: r.random_range(0.0..2.0),
        valid: r.random_range(30..128),
        theta: r.random_range(-0.4..0.4),
    });
    Measurement { t, seq: k, peak: r.random_range(1000.0..40000.0), contact, loc }
}

/// A surface: a gently curved phantom of `n` points under the ready pose (O, m).
pub fn phantom_points(r: &mut ChaCha8Rng, n: usize) -> Vec<[f64; 3]> {
    let side = (n as f64).sqrt().ceil() as usize;
    (0..n)
        .map(|i| {
            let (x, y) = ((i % side) as f64 / side as f64 - 0.5, (i / side) as f64 / side as f64 - 0.5);
            let (x, y) = (0.5 + 0.2 * x, 0.2 * y);
            [x, y, 0.05 - 0.3 * (x - 0.5) * (x - 0.5) + r.random_range(-1e-4..1e-4)]
        })
        .collect()
}
