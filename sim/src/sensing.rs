//! Force sensing: an emulated FR3 `O_F_ext_hat_K` and an independent force plate.
//!
//! ## `O_F_ext_hat_K` ([`WrenchSensor`])
//!
//! The FR3 estimates the external wrench from joint torque sensing and its model, and reports
//! it as the wrench the robot applies to the environment (libfranka issue #26: pressing down
//! reads `f_z < 0`), referred to the stiffness frame K = E, in O. The emulation is
//!
//! ```text
//! raw(t) = -F_contact(t) + b(q) + d(t) + n(t)
//! y(t)   = first-order low-pass of raw, cutoff f_lp
//! ```
//!
//! - `-F_contact`: minus the wrench the phantom applies to the probe (action = -reaction).
//! - `b(q)`: a posture-dependent bias, the stand-in for the model error of the estimate
//!   (payload, friction and torque-sensor offsets mapped through `J^-T`): users report a few N
//!   at standstill, changing with posture (integration notes). Here, a smooth function of q:
//!   `b_f = B_f (sin(q2 + q4), cos(q1 - q6) - 0.5, sin(q4) + 0.5 cos(q6))` N with
//!   `B_f` = (1.5, 1.0, 2.5) N and `b_m = B_m (sin q5, cos(q3 + q7), sin(q6 - q2))` with
//!   `B_m` = 0.15 N m. The amplitudes are assumptions of the reported order; the shape is
//!   arbitrary but smooth, so the bias changes when the arm moves — which is what taring has
//!   to cope with.
//! - `d(t)`: slow drift, a first-order Gauss–Markov process per axis with time constant 60 s and
//!   stationary standard deviation 0.3 N (0.02 N m): the slow thermal drift of torque sensors
//!   (assumption of that order).
//! - `n(t)`: white Gaussian noise per 1 kHz sample, 0.3 N and 0.02 N m standard deviation
//!   (assumption, the order of the FR3's external-force estimate noise).
//! - `f_lp` = 50 Hz: the robot reports a filtered estimate; its filter is not documented, so a
//!   first-order 50 Hz filter stands in (assumption).
//!
//! ## Force plate ([`ForcePlate`])
//!
//! As in the paper, an independent force plate under the phantom reads the true normal
//! (compressive positive) force at 100 Hz, with 0.02 N of white noise (assumption of a
//! laboratory load cell) and sample-and-hold between samples.
//!
//! Both draw from their own seeded ChaCha8 generators, so the same seed gives the same signal.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use contactus_core::types::{Vec6, Vec7};

/// A standard normal sample (Box–Muller, one of the pair).
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Parameters of the emulated `O_F_ext_hat_K` (module docs give the sources).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchSensorParams {
    /// Bias amplitudes `B_f` (N, three) and `B_m` (N m, three).
    pub bias: [f64; 6],
    /// Drift standard deviation per axis (N, N m).
    pub drift_std: [f64; 6],
    /// Drift time constant, s.
    pub drift_tau: f64,
    /// Noise standard deviation per axis and sample (N, N m).
    pub noise_std: [f64; 6],
    /// Low-pass cutoff, Hz (0 disables the filter).
    pub cutoff_hz: f64,
    /// Sample period, s.
    pub dt: f64,
}

impl Default for WrenchSensorParams {
    fn default() -> Self {
        WrenchSensorParams {
            bias: [1.5, 1.0, 2.5, 0.15, 0.15, 0.15],
            drift_std: [0.3, 0.3, 0.3, 0.02, 0.02, 0.02],
            drift_tau: 60.0,
            noise_std: [0.3, 0.3, 0.3, 0.02, 0.02, 0.02],
            cutoff_hz: 50.0,
            dt: 0.001,
        }
    }
}

impl WrenchSensorParams {
    /// A perfect sensor: no bias, drift, noise or filter.
    #[must_use]
    pub fn ideal() -> Self {
        WrenchSensorParams {
            bias: [0.0; 6],
            drift_std: [0.0; 6],
            drift_tau: 60.0,
            noise_std: [0.0; 6],
            cutoff_hz: 0.0,
            dt: 0.001,
        }
    }
}

/// The posture-dependent bias `b(q)` (module docs).
#[must_use]
pub fn posture_bias(amp: &[f64; 6], q: &Vec7) -> Vec6 {
    Vec6::new(
        amp[0] * (q[1] + q[3]).sin(),
        amp[1] * ((q[0] - q[5]).cos() - 0.5),
        amp[2] * (q[3].sin() + 0.5 * q[5].cos()),
        amp[3] * q[4].sin(),
        amp[4] * (q[2] + q[6]).cos(),
        amp[5] * (q[5] - q[1]).sin(),
    )
}

/// The emulated FR3 external wrench estimate.
#[derive(Clone, Debug)]
pub struct WrenchSensor {
    params: WrenchSensorParams,
    rng: ChaCha8Rng,
    drift: Vec6,
    filtered: Option<Vec6>,
}

impl WrenchSensor {
    /// A sensor with its own generator seeded by `seed`; the drift starts from its stationary
    /// distribution.
    #[must_use]
    pub fn new(params: WrenchSensorParams, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let drift = Vec6::from_fn(|i, _| params.drift_std[i] * gaussian(&mut rng));
        WrenchSensor { params, rng, drift, filtered: None }
    }

    /// The reading without this sample's noise and without advancing the generator: the
    /// posture bias plus the current drift (and the contact), as a state read outside the
    /// motion reports it.
    #[must_use]
    pub fn peek(&self, q: &Vec7, contact_on_probe: &Vec6) -> Vec6 {
        self.filtered.unwrap_or_else(|| -contact_on_probe + posture_bias(&self.params.bias, q) + self.drift)
    }

    /// One 1 kHz sample: `contact_on_probe` is the wrench the environment applies to the probe
    /// (O, moment about E); returns `O_F_ext_hat_K` (what the robot applies to the environment,
    /// biased, drifting, noisy, filtered).
    pub fn sample(&mut self, q: &Vec7, contact_on_probe: &Vec6) -> Vec6 {
        let p = self.params;
        // Gauss–Markov drift, exact discretisation.
        let a = (-p.dt / p.drift_tau).exp();
        let s = (1.0 - a * a).sqrt();
        for i in 0..6 {
            self.drift[i] = a * self.drift[i] + s * p.drift_std[i] * gaussian(&mut self.rng);
        }
        let noise = Vec6::from_fn(|i, _| p.noise_std[i] * gaussian(&mut self.rng));
        let raw = -contact_on_probe + posture_bias(&p.bias, q) + self.drift + noise;
        let y = match (self.filtered, p.cutoff_hz > 0.0) {
            (Some(prev), true) => {
                let alpha = 1.0 - (-std::f64::consts::TAU * p.cutoff_hz * p.dt).exp();
                prev + (raw - prev) * alpha
            }
            _ => raw,
        };
        self.filtered = Some(y);
        y
    }
}

/// Parameters of the force plate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForcePlateParams {
    /// Sample rate, Hz (paper: 100).
    pub rate_hz: f64,
    /// White noise standard deviation, N.
    pub noise_std: f64,
}

impl Default for ForcePlateParams {
    fn default() -> Self {
        ForcePlateParams { rate_hz: 100.0, noise_std: 0.02 }
    }
}

/// One force-plate sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateSample {
    /// Sample time, s.
    pub t: f64,
    /// Normal force, compressive positive, N.
    pub force: f64,
}

/// The independent force plate under the phantom.
#[derive(Clone, Debug)]
pub struct ForcePlate {
    params: ForcePlateParams,
    rng: ChaCha8Rng,
    next: u64,
    last: PlateSample,
}

impl ForcePlate {
    /// A plate with its own seeded generator; the first sample is at t = 0.
    #[must_use]
    pub fn new(params: ForcePlateParams, seed: u64) -> Self {
        ForcePlate {
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
            next: 0,
            last: PlateSample { t: 0.0, force: 0.0 },
        }
    }

    /// Offers the true normal force at time `t`; returns a sample when one falls due (at
    /// `k / rate` for k = 0, 1, ...; the true force at the first offer at or after that time).
    pub fn offer(&mut self, t: f64, true_force: f64) -> Option<PlateSample> {
        let due = self.next as f64 / self.params.rate_hz;
        if t + 1e-9 < due {
            return None;
        }
        self.next += 1;
        self.last =
            PlateSample { t: due, force: true_force + self.params.noise_std * gaussian(&mut self.rng) };
        Some(self.last)
    }

    /// The latest sample (sample-and-hold).
    #[must_use]
    pub fn last(&self) -> PlateSample {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_variance() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|_| gaussian(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.04, "{mean} {var}");
    }

    #[test]
    fn pressing_down_reads_negative_z_like_an_fr3() {
        // The phantom pushes the probe up with 15 N; the robot reports -15 N along z.
        let mut s = WrenchSensor::new(WrenchSensorParams::ideal(), 0);
        let y = s.sample(&Vec7::zeros(), &Vec6::new(0.0, 0.0, 15.0, 0.0, 0.0, 0.0));
        assert_eq!(y, Vec6::new(0.0, 0.0, -15.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn the_bias_changes_with_posture_and_is_a_few_newtons() {
        let mut s = WrenchSensor::new(WrenchSensorParams { noise_std: [0.0; 6], ..Default::default() }, 3);
        let q1 = Vec7::from(contactus_core::config::FR3_Q_READY);
        let mut q2 = q1;
        q2[1] += 0.3;
        q2[3] += 0.3;
        let mut a = Vec6::zeros();
        let mut b = Vec6::zeros();
        for _ in 0..300 {
            a = s.sample(&q1, &Vec6::zeros());
        }
        for _ in 0..300 {
            b = s.sample(&q2, &Vec6::zeros());
        }
        let fa = a.fixed_rows::<3>(0).norm();
        assert!(fa > 0.5 && fa < 6.0, "{fa}");
        assert!((a - b).fixed_rows::<3>(0).norm() > 0.3, "{a} {b}");
    }

    #[test]
    fn same_seed_same_signal_other_seed_other_signal() {
        let run = |seed| {
            let mut s = WrenchSensor::new(WrenchSensorParams::default(), seed);
            (0..100).map(|_| s.sample(&Vec7::zeros(), &Vec6::zeros())).collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn the_filter_smooths_the_noise() {
        let p = WrenchSensorParams { bias: [0.0; 6], drift_std: [0.0; 6], ..Default::default() };
        let mut s = WrenchSensor::new(p, 5);
        let ys: Vec<f64> = (0..5000).map(|_| s.sample(&Vec7::zeros(), &Vec6::zeros())[2]).collect();
        let sd = (ys.iter().map(|y| y * y).sum::<f64>() / ys.len() as f64).sqrt();
        // First-order filter on white noise: sd_out = sd_in sqrt(alpha / (2 - alpha)).
        let alpha = 1.0 - (-std::f64::consts::TAU * 50.0 * 0.001f64).exp();
        let expected = 0.3 * (alpha / (2.0 - alpha)).sqrt();
        assert!((sd - expected).abs() < 0.1 * expected, "{sd} vs {expected}");
    }

    #[test]
    fn the_force_plate_samples_at_100_hz() {
        let mut p = ForcePlate::new(ForcePlateParams { noise_std: 0.0, ..Default::default() }, 0);
        let samples: Vec<PlateSample> = (0..1000).filter_map(|k| p.offer(k as f64 * 0.001, 15.0)).collect();
        assert_eq!(samples.len(), 100);
        assert!(samples.iter().all(|s| s.force == 15.0));
        assert!((samples[1].t - 0.01).abs() < 1e-12);
    }
}
