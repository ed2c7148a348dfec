//! B-mode synthesis: 512 x 128 u8 frames from the phantom's per-line contact state, and the
//! ~9 Hz stream that carries them (jitter, latency, loss).
//!
//! ## Pixels ([`BModeSynth`])
//!
//! A convex probe's element only sends sound into the phantom where its face is acoustically
//! coupled; elsewhere the pulse rings in the lens and the air gap returns nothing. Per scan
//! line `j`, with the face element's penetration `d_j` from the phantom:
//!
//! ```text
//! coupling   c_j     = clamp(d_j / d_c, 0, 1)                    (d_c = 0.2 mm)
//! speckle    I[m, j] = c_j A0 exp(-alpha m / M) R_mj             (R: unit-mean Rayleigh)
//! ringing            + (1 - c_j) A_r exp(-m / m_r) |cos(pi m / 2)|
//! noise              + |N(0, sigma_n)|
//! ```
//!
//! clipped to 0..=255. Choices and reasons:
//! - `d_c` = 0.2 mm: coupling grows over the first fraction of a millimetre as the compliant
//!   lens conforms to the surface (partial contact of the element's area; assumption). Gel
//!   bridging of an open gap is not modelled: no penetration, no image.
//! - Speckle: fully developed speckle has Rayleigh-distributed envelope (std / mean = 0.52).
//!   `A0` = 48 grey levels at the top of the image and `alpha` = 1.4 Np over the displayed
//!   depth: agar's attenuation of about 0.5 dB/cm/MHz largely compensated by the scanner's
//!   time-gain compensation, leaving a visible fall-off (assumption). A coupled column sums to
//!   about `M A0 (1 - e^-alpha) / alpha` = 13 000.
//! - Ringing: `A_r` = 25 grey levels decaying over `m_r` = 6 samples (lens reverberation in the
//!   first millimetres), plus half-normal electronic noise with `sigma_n` = 2 (mean 1.6): an
//!   uncoupled column sums to about 900.
//!
//! With the paper's threshold `mu_c` = 2000 on the column-sum peak, an uncoupled frame stays
//! at less than half of it and a coupled one is several times above it; a column enters the
//! paper's fit (above 20 % of the peak) only when it is at least partly coupled.
//!
//! Storage: scan-line-major (`Layout::ScanLineMajor`: 128 lines of 512 samples), line `j` at
//! arc angle `t_j` of [`crate::phantom::line_angle`] (the core's `direction = +1`).
//!
//! Speckle and noise are drawn by inverse-CDF table lookup (see [`BModeSynth`]).
//!
//! ## Stream ([`FrameStream`])
//!
//! Acquisitions at a nominal 9 Hz (paper: about 9 Hz over Wi-Fi), each period jittered
//! uniformly by +-15 ms; each frame is lost with probability 3 % and otherwise delivered after
//! a latency uniform in 40–80 ms, in order (a TCP stream does not reorder). The frame's
//! timestamp is its acquisition time on the loop clock. All values are assumptions of the
//! order of a Wi-Fi ultrasound link; the paper gives only the rate.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::raster::{LINES, normal_quantile};
pub use crate::raster::{PIXELS, ROWS};

/// Pixel-model parameters (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BModeParams {
    /// Penetration over which coupling ramps from 0 to 1, m.
    pub coupling_depth: f64,
    /// Mean speckle amplitude at the top of the image, grey levels.
    pub speckle_mean: f64,
    /// Attenuation over the displayed depth, Np.
    pub attenuation: f64,
    /// Ringing amplitude, grey levels.
    pub ringing_amp: f64,
    /// Ringing decay length, samples.
    pub ringing_decay: f64,
    /// Electronic noise standard deviation (half-normal), grey levels.
    pub noise_std: f64,
}

impl Default for BModeParams {
    fn default() -> Self {
        BModeParams {
            coupling_depth: 0.0002,
            speckle_mean: 48.0,
            attenuation: 1.4,
            ringing_amp: 25.0,
            ringing_decay: 6.0,
            noise_std: 2.0,
        }
    }
}

/// Which pixel model renders the frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BModeModel {
    /// [`BModeSynth`]: each line from its own element's coupling (the default; fixtures and
    /// tests depend on its bits).
    Simple,
    /// [`crate::bmode_physics::PhysicsSynth`]: transmit and receive apertures masked by the
    /// coupled elements, PSF speckle, TGC, log compression, ring-down.
    Physics(crate::bmode_physics::PhysicsParams),
}

/// A renderer of either model.
#[derive(Clone, Debug)]
pub enum Renderer {
    /// The simple model.
    Simple(Box<BModeSynth>),
    /// The physics model.
    Physics(Box<crate::bmode_physics::PhysicsSynth>),
}

impl Renderer {
    /// The renderer of `model` (`simple` holds the simple model's parameters), seeded by `seed`,
    /// for a probe of arc `radius` (m) and `span` (rad).
    #[must_use]
    pub fn new(model: BModeModel, simple: BModeParams, radius: f64, span: f64, seed: u64) -> Self {
        match model {
            BModeModel::Simple => Renderer::Simple(Box::new(BModeSynth::new(simple, seed))),
            BModeModel::Physics(p) => {
                Renderer::Physics(Box::new(crate::bmode_physics::PhysicsSynth::new(p, radius, span, seed)))
            }
        }
    }

    /// Renders one frame (scan-line-major, `PIXELS` long) from the per-line penetrations, m.
    ///
    /// # Panics
    /// If `out.len() != PIXELS`.
    pub fn render(&mut self, penetration: &[f64; LINES], out: &mut [u8]) {
        match self {
            Renderer::Simple(s) => s.render(penetration, out),
            Renderer::Physics(s) => s.render(penetration, out),
        }
    }
}

/// Entries of the inverse-CDF tables that draw speckle and noise (12-bit quantiles).
const QUANTILES: usize = 4096;

/// Renders frames.
///
/// Speckle and noise are drawn by inverse-CDF lookup: each 32-bit random word gives two
/// 12-bit indices into tables of the mid-quantiles of the unit-mean Rayleigh and the
/// half-normal distributions (a 4096-level discretisation, far finer than the 8-bit output).
#[derive(Clone, Debug)]
pub struct BModeSynth {
    params: BModeParams,
    rng: ChaCha8Rng,
    depth_gain: Vec<f32>,
    ringing: Vec<f32>,
    rayleigh: Vec<f32>,
    half_normal: Vec<f32>,
}

impl BModeSynth {
    /// A renderer with its own generator seeded by `seed`.
    #[must_use]
    pub fn new(params: BModeParams, seed: u64) -> Self {
        let depth_gain = (0..ROWS)
            .map(|m| (params.speckle_mean * (-params.attenuation * m as f64 / ROWS as f64).exp()) as f32)
            .collect();
        let ringing = (0..ROWS)
            .map(|m| {
                (params.ringing_amp
                    * (-(m as f64) / params.ringing_decay).exp()
                    * (std::f64::consts::FRAC_PI_2 * m as f64).cos().abs()) as f32
            })
            .collect();
        // Mid-quantiles p_i = (i + 1/2) / n. Rayleigh with unit mean: sqrt(4/pi) sqrt(-ln(1-p)).
        let k = (4.0 / std::f64::consts::PI).sqrt();
        let p = |i: usize| (i as f64 + 0.5) / QUANTILES as f64;
        let rayleigh = (0..QUANTILES).map(|i| (k * (-(1.0 - p(i)).ln()).sqrt()) as f32).collect();
        // Half-normal |N(0, sigma)|: sigma * Phi^-1((1 + p) / 2).
        let half_normal =
            (0..QUANTILES).map(|i| (params.noise_std * normal_quantile(0.5 * (1.0 + p(i)))) as f32).collect();
        BModeSynth {
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
            depth_gain,
            ringing,
            rayleigh,
            half_normal,
        }
    }

    /// Coupling of a line from its face element's penetration.
    #[must_use]
    pub fn coupling(&self, penetration: f64) -> f64 {
        (penetration / self.params.coupling_depth).clamp(0.0, 1.0)
    }

    /// Renders one frame into `out` (scan-line-major, `PIXELS` long).
    ///
    /// # Panics
    /// If `out.len() != PIXELS`.
    pub fn render(&mut self, penetration: &[f64; LINES], out: &mut [u8]) {
        assert_eq!(out.len(), PIXELS, "frame buffer size");
        const MASK: u32 = QUANTILES as u32 - 1;
        for (j, line) in out.chunks_exact_mut(ROWS).enumerate() {
            let c = self.coupling(penetration[j]) as f32;
            for (m, px) in line.iter_mut().enumerate() {
                let r: u32 = self.rng.random();
                let noise = self.half_normal[(r & MASK) as usize];
                let speckle = self.rayleigh[((r >> 16) & MASK) as usize];
                let v = (1.0 - c) * self.ringing[m] + c * self.depth_gain[m] * speckle + noise;
                // Round to the nearest grey level; `as` saturates at 0 and 255.
                *px = (v + 0.5) as u8;
            }
        }
    }
}

/// Stream timing parameters (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameTimingParams {
    /// Nominal frame rate, Hz.
    pub rate_hz: f64,
    /// Half-width of the uniform jitter on each period, s.
    pub jitter: f64,
    /// Latency bounds (uniform), s.
    pub latency: (f64, f64),
    /// Probability that a frame is lost.
    pub loss: f64,
}

impl Default for FrameTimingParams {
    fn default() -> Self {
        FrameTimingParams { rate_hz: 9.0, jitter: 0.015, latency: (0.040, 0.080), loss: 0.03 }
    }
}

/// A frame in flight.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Acquisition time, s.
    pub t_acq: f64,
    /// Delivery time, s.
    pub t_deliver: f64,
    /// Pixels, scan-line-major.
    pub pixels: Vec<u8>,
}

/// The frame stream: decides when frames are acquired, which are lost and when they arrive.
#[derive(Clone, Debug)]
pub struct FrameStream {
    params: FrameTimingParams,
    rng: ChaCha8Rng,
    next_acq: f64,
    last_delivery: f64,
    pending: VecDeque<Frame>,
    /// Frames lost so far.
    pub lost: u64,
}

impl FrameStream {
    /// A stream whose first acquisition is at `t0`.
    #[must_use]
    pub fn new(params: FrameTimingParams, seed: u64, t0: f64) -> Self {
        FrameStream {
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
            next_acq: t0,
            last_delivery: f64::NEG_INFINITY,
            pending: VecDeque::new(),
            lost: 0,
        }
    }

    /// Is an acquisition due at time `t`? (Then render and [`Self::acquired`].)
    #[must_use]
    pub fn acquisition_due(&self, t: f64) -> bool {
        t + 1e-9 >= self.next_acq
    }

    /// Hands over a frame acquired at `t_acq`; schedules the next acquisition. Returns false
    /// if the frame is lost.
    pub fn acquired(&mut self, t_acq: f64, pixels: Vec<u8>) -> bool {
        let p = self.params;
        let jitter = (self.rng.random::<f64>() * 2.0 - 1.0) * p.jitter;
        self.next_acq = t_acq + 1.0 / p.rate_hz + jitter;
        let lost = self.rng.random::<f64>() < p.loss;
        let latency = p.latency.0 + self.rng.random::<f64>() * (p.latency.1 - p.latency.0);
        if lost {
            self.lost += 1;
            return false;
        }
        let t_deliver = (t_acq + latency).max(self.last_delivery);
        self.last_delivery = t_deliver;
        self.pending.push_back(Frame { t_acq, t_deliver, pixels });
        true
    }

    /// The next frame delivered by time `t`, if any.
    pub fn deliver(&mut self, t: f64) -> Option<Frame> {
        if self.pending.front().is_some_and(|f| f.t_deliver <= t + 1e-9) {
            self.pending.pop_front()
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::{Kinematics, Mount};
    use crate::phantom::{Phantom, PhantomParams};
    use contactus_core::geometry::rot_x;
    use contactus_core::types::{Jac, Vec3, Vec6};
    use contactus_core::{FrameProcessor, FrameView, Layout, Params};

    fn penetration_at(depth: f64, roll: f64) -> [f64; LINES] {
        let mount = Mount::default();
        let ph = Phantom::new(PhantomParams::agar(0.5, &mount), mount);
        let o_r_e = rot_x(std::f64::consts::PI) * rot_x(roll);
        let low = crate::phantom::lowest_point_theta(&o_r_e);
        let tip_e = Vec3::from(mount.e_c_p) + Vec3::new(0.0, -low.sin(), low.cos()) * mount.radius;
        let o_p_e = Vec3::new(0.3, 0.0, 0.5 - depth) - o_r_e * tip_e;
        ph.sample(&Kinematics { o_p_e, o_r_e, j_e: Jac::zeros(), o_twist_e: Vec6::zeros() }).penetration
    }

    fn process(depth: f64, roll: f64, seed: u64) -> (contactus_core::Measurement, Vec<u8>) {
        let mut synth = BModeSynth::new(BModeParams::default(), seed);
        let mut px = vec![0u8; PIXELS];
        synth.render(&penetration_at(depth, roll), &mut px);
        let mut params = Params::paper();
        params.probe = Mount::default().probe_params();
        let mut fp = FrameProcessor::new(&params);
        let view = FrameView::new(&px, ROWS, LINES, Layout::ScanLineMajor).expect("frame shape");
        (fp.process(&view, 0.0).expect("u8 frames are finite"), px)
    }

    #[test]
    fn the_lookup_tables_have_the_right_moments() {
        // Analytic oracles: unit-mean Rayleigh has E[x^2] = 4 / pi; |N(0, s)| has mean
        // s sqrt(2 / pi); and Phi^-1(0.975) = 1.959964.
        assert!((normal_quantile(0.975) - 1.959_964).abs() < 1e-6);
        assert!((normal_quantile(0.01) + 2.326_348).abs() < 1e-6);
        let s = BModeSynth::new(BModeParams::default(), 0);
        let n = QUANTILES as f64;
        let mean = |t: &[f32]| t.iter().map(|v| f64::from(*v)).sum::<f64>() / n;
        let m2 = s.rayleigh.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / n;
        assert!((mean(&s.rayleigh) - 1.0).abs() < 1e-3, "{}", mean(&s.rayleigh));
        assert!((m2 - 4.0 / std::f64::consts::PI).abs() < 5e-3, "{m2}");
        let hn = 2.0 * (2.0 / std::f64::consts::PI).sqrt();
        assert!((mean(&s.half_normal) - hn).abs() < 1e-3, "{}", mean(&s.half_normal));
    }

    #[test]
    fn contact_is_detected_iff_the_probe_penetrates() {
        for (k, depth) in [-0.010, -0.002, -0.0002, 0.0].into_iter().enumerate() {
            let (m, _) = process(depth, 0.0, k as u64);
            assert!(!m.contact, "gap {depth}: peak {}", m.peak);
            // Out of contact the peak column sum stays well below the paper's 2000.
            assert!(m.peak < 1500.0, "gap {depth}: peak {}", m.peak);
        }
        for (k, depth) in [0.0002, 0.001, 0.003].into_iter().enumerate() {
            let (m, _) = process(depth, 0.0, 10 + k as u64);
            assert!(m.contact, "depth {depth}: peak {}", m.peak);
            assert!(m.peak > 5.0 * 2000.0, "depth {depth}: peak {}", m.peak);
        }
    }

    #[test]
    fn fitted_contact_angle_is_centred_at_zero_roll() {
        // The coupled lines form a flat top about +-20 deg wide; speckle (column sums vary by
        // a few per cent) moves the fixed-width parabola's vertex by up to about a degree
        // (0.9 mm of arc) from frame to frame, around the truth.
        let thetas: Vec<f64> = (0..20)
            .map(|seed| process(0.003, 0.0, seed).0.loc.expect("in contact, localised").theta.to_degrees())
            .collect();
        let mean = thetas.iter().sum::<f64>() / thetas.len() as f64;
        assert!(mean.abs() < 0.3, "mean {mean} deg of {thetas:?}");
        assert!(thetas.iter().all(|t| t.abs() < 1.5), "{thetas:?}");
    }

    #[test]
    fn the_image_is_centred_on_the_lowest_point_at_zero_roll() {
        // Image-level truth, independent of the core's fit: the intensity centroid of the
        // column sums above 20 % of the peak is the middle of the image.
        for seed in 0..5 {
            let (_, px) = process(0.003, 0.0, seed);
            let sums: Vec<f64> =
                px.chunks_exact(ROWS).map(|l| l.iter().map(|&p| f64::from(p)).sum()).collect();
            let peak = sums.iter().copied().fold(0.0, f64::max);
            let (mut w, mut wj) = (0.0, 0.0);
            for (j, s) in sums.iter().enumerate() {
                if *s > 0.2 * peak {
                    w += s;
                    wj += s * j as f64;
                }
            }
            assert!((wj / w - 63.5).abs() < 0.5, "seed {seed}: centroid {}", wj / w);
        }
    }

    #[test]
    fn only_coupled_lines_carry_speckle() {
        let (_, px) = process(0.003, 0.0, 4);
        let pen = penetration_at(0.003, 0.0);
        let sums: Vec<u32> = px.chunks_exact(ROWS).map(|l| l.iter().map(|&p| u32::from(p)).sum()).collect();
        for j in 0..LINES {
            if pen[j] > 0.0002 {
                assert!(sums[j] > 10_000, "line {j}: {}", sums[j]);
            } else if pen[j] <= 0.0 {
                assert!(sums[j] < 1300, "line {j}: {}", sums[j]);
            }
        }
    }

    #[test]
    fn the_stream_runs_at_about_9_hz_with_latency_and_loss() {
        let mut s = FrameStream::new(FrameTimingParams::default(), 11, 0.0);
        let (mut acquired, mut delivered, mut last_t) = (0u32, Vec::new(), -1.0);
        for k in 0..100_000 {
            let t = k as f64 * 0.001;
            if s.acquisition_due(t) {
                acquired += 1;
                s.acquired(t, Vec::new());
            }
            while let Some(f) = s.deliver(t) {
                assert!(f.t_deliver - f.t_acq >= 0.040 - 1e-9 && f.t_acq > last_t);
                last_t = f.t_acq;
                delivered.push(f);
            }
        }
        let rate = f64::from(acquired) / 100.0;
        assert!((rate - 9.0).abs() < 0.2, "{rate}");
        let loss = 1.0 - delivered.len() as f64 / f64::from(acquired);
        assert!(loss > 0.0 && loss < 0.08, "{loss}");
    }
}
