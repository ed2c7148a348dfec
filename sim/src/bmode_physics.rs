//! Physics-grade B-mode synthesis: a convex array's diverging-wave transmit and
//! delay-and-sum receive, masked by the coupled elements, rendered on the scanner's polar grid
//! (one column per element direction, `ROWS` samples from the face to `depth`).
//!
//! The second pixel model of the simulator ([`crate::bmode::BModeModel::Physics`]); the
//! first ([`crate::bmode::BModeSynth`]) draws each scan line from its own element's coupling
//! and stays the default (fixtures and tests depend on its bits).
//!
//! ## Geometry
//!
//! Element `k` of `N = 128` sits on the arc of radius `r` (50 mm) at angle `t_k` (the core's
//! L5, `direction = +1`); pixel `(m, j)` lies on element `j`'s normal at depth
//! `z_m = (m + 1/2) D / M` from the face (`D` = 50 mm, `M` = 512), radius `rho = r + z`
//! from the centre of curvature. The phantom gives each element's penetration `d_k`
//! ([`crate::phantom::ContactSample::penetration`]); penetration is an affine function of the
//! position in the probe plane, `d(y, z) = a0 + a1 y + a2 z` (E coordinates relative to `c_p`),
//! so a least-squares fit of `d_k` at the 128 face points recovers it exactly, and with it
//! the surface line. A pixel is in tissue when `d(rho, t_j) > 0`.
//!
//! ## Per-pixel echo energy (intensity, arbitrary units)
//!
//! ```text
//! coupling     c_k   = clamp((d_k + h_gel) / d_c, 0, 1)
//! receive      Rx    = sum_{k in A(P)} D_k(P)^2,   Rx_c = sum_{k in A(P)} c_k D_k(P)^2,
//!              A(P)  = { k : |angle(n_k, P - e_k)| <= atan(1 / (2 F)) } (at most n_max elements)
//!              D(a)  = cos(a) sinc(w sin(a) / lambda)       (element directivity, soft baffle)
//! transmit     T^2   = < |C(u2) - C(u1) + i (S(u2) - S(u1))|^2 / 2 >_f  (Fresnel, sector edges)
//!              u_i   = (t_edge_i - t_j) sqrt(2 r rho / (lambda_f z))
//! energy       G(P)  = tissue(P) (T^2 Rx_c / Rx + kappa (Rx_c / Rx)^q) / (1 + kappa)
//!                      * Rx * (r / rho) * exp(gamma^2 z^2 s_f^2)
//! ```
//!
//! - Receive: delay-and-sum over the elements whose directivity cone (f-number `F`) contains
//!   the pixel; an element behind air receives nothing (`c_k = 0`). With an unfocused
//!   (diverging) transmit the echoes of fully developed speckle on the channels are nearly
//!   uncorrelated, so the beamformed energy is the incoherent sum `Rx_c` (assumption; checked
//!   against the reference frames: the full-contact plateau follows `Rx r / rho` to
//!   +-1.5 dB from 2 to 48 mm).
//! - `F` from the element directivity (`F = 0` in the parameters): the angle where
//!   `cos(a) sinc(w sin(a) / lambda_min) = 0.71`, `lambda_min` at the upper -6 dB band edge,
//!   `F = 1 / (2 tan a)`; for the 0.30 mm elements at 3.5 MHz, `a` = 24 deg, `F` = 1.12.
//! - Transmit: the diverging wave (zero delays on the arc) is a cylindrical wave from the
//!   centre of curvature inside the angular sector of the coupled elements; outside it the
//!   field is the sector edges' Fresnel diffraction (a line source `r` behind the aperture,
//!   observed `z` beyond it), averaged over `0.75, 1, 1.25 fc` for the pulse's bandwidth.
//!   The sector ends half a pitch beyond the first and last coupled element, moved in by the
//!   element's partial coupling. `T^2 = 1/4` on the sector edge and ~`1 / (2 pi^2 u^2)` deep in
//!   the shadow.
//! - Clutter (`kappa`, `q`): a pixel beside the transmitting sector still receives, through
//!   the coupled elements at the edge of its aperture, echoes of insonified tissue on the same
//!   isochrone; the reference frames show this as a shelf about 20 dB under the plateau that
//!   ends where the aperture stops reaching coupled elements. `kappa` = -14 dB and `q` = 0.45
//!   are fitted (least squares on the free side's band profiles, 41 columns from the coupled
//!   edge, on a 1 dB x 0.05 grid: 1.48 dB RMS) to the 20 full-density `dev_*` frames of
//!   `fixtures/simus/`, not to the `check_*` ones (`sim/tests/bmode_simus.rs`,
//!   `fit_the_empirical_constants_on_the_dev_frames`; assumption: an empirical law, not
//!   derived).
//! - `r / rho`: cylindrical spreading of the diverging wave. `exp(gamma^2 z^2 s_f^2)`: the
//!   time-gain compensation restores the two-way attenuation at `fc`, but a Gaussian pulse
//!   spectrum (std `s_f`) loses less than that (`gamma` = two-way amplitude attenuation,
//!   Np/(m Hz)); +1.4 dB at 45 mm.
//! - Gel bridging (`h_gel`, off by default): a gel layer of thickness `h_gel` on the surface
//!   couples elements whose gap is below it; the gel is anechoic (water-like), so it adds no
//!   echo of its own and the tissue still begins at the surface.
//!
//! ## Speckle, noise, ring-down, display
//!
//! ```text
//! echo     e(P)  = sqrt(G(P)) s(P) + sqrt(N(P)) n(P) + (1 - c_j) a_ring(z)
//! noise    N(P)  = I_ref 10^(noise_db / 10) (|A(P)| / <|A|>) g_tgc(z)^2
//! ring     a_ring(z) = sqrt(I_ref) 10^(ring_db/20) sum_b 10^(-b decay/20) exp(-(z - z_b)^2 / (2 sigma_r^2))
//!          z_b  = z_ring + b c L / c_lens          (b = 0 .. bounces-1)
//! grey     I    = |e|^2,  v = 255 (10 log10(I / I_ref) + gain_db + DR) / DR, rounded, 0..=255
//! ```
//!
//! - `s`: unit-intensity complex speckle, a complex white scatterer field convolved with the
//!   point-spread function: axially the two-way pulse envelope (Gaussian, amplitude FWHM
//!   `0.88 c / (2 B_2)`, `B_2 = B / sqrt 2` the two-way bandwidth of a Gaussian element
//!   response of one-way bandwidth `B`: 0.37 mm), laterally the receive aperture's one-way
//!   pattern (amplitude FWHM `1.21 lambda z / L`, `L` the coupled receive aperture's length:
//!   about `1.21 lambda F` = 0.6 mm on full contact; capped at 8 columns of std), which widens
//!   where the aperture is cut by the array's end or by the air. Its envelope is Rayleigh
//!   (std / mean = 0.52). [`Speckle::Texture`] (fast) precomputes one full-aperture field four
//!   frames wide and takes a random column offset per frame; [`Speckle::Scatterers`]
//!   (faithful) draws a fresh field every frame, keeps the scatterers in tissue, convolves it
//!   with each pixel's own aperture PSF and scales it by `sqrt(G)` without the tissue mask (so
//!   the surface is blurred by the PSF, the flank's speckle is laterally coarser, and a pixel
//!   whose aperture reaches no coupled element stays exactly dark).
//! - Electronic noise: complex Gaussian in every channel, summed by the beamformer (energy
//!   proportional to the aperture's element count) and amplified by the TGC `g_tgc(z)`; it is
//!   what an air frame shows, at depth only.
//! - Ring-down (on/off): an uncoupled element's pulse reverberates in its lens behind the air
//!   gap (thickness `L` = 0.6 mm, `c_lens` = 1000 m/s: echoes every 0.92 mm of depth); drawn
//!   along the element's own line, as on a line-by-line scanner and in the reference air
//!   frame (assumption: the reference's diverging-wave beamformer maps the ring of elements
//!   next to a coupled aperture into arcs beside its edge instead; see the README). The first
//!   band's level `ring_db` = -5.5 dB and the drop per band `ring_decay_db` = 5 dB are fitted
//!   to the ring's depth extent and level on the reference air frame (`air_ring.png`: SIMUS
//!   puts the first echo at -6 dB and halves the amplitude per round trip, 6 dB; a band here
//!   is one Gaussian per bounce, SIMUS's the beamformed pulse, so the fitted numbers differ).
//! - Display: log compression over `DR` = 55 dB with one fixed gain: `I_ref` is the 99.9th
//!   percentile of the echo intensity of a full-contact frame (4 mm at zero roll), computed
//!   once from the model's own expected energy map (as the reference frames set theirs), so
//!   an air frame stays dark, raised by `reference_db` = +2.5 dB: the mean plateau difference
//!   to the `dev_*` frames (SIMUS takes its percentile on one finite frame of about three
//!   scatterers per resolution cell, whose tail is heavier than the Rayleigh law the model's
//!   map assumes; empirical). Noise and ring-down are set against this `I_ref`, as SIMUS sets
//!   them against its reference.
//!
//! All units SI unless a name says otherwise; see [`PhysicsParams`].

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::phantom::{LINES, line_angle};
use crate::raster::{PIXELS, ROWS, normal_quantile};

/// How the speckle is made (module docs): the fast and the faithful mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Speckle {
    /// A precomputed full-aperture speckle field, shifted at random per frame (fast).
    Texture,
    /// A fresh scatterer field per frame, weighted by the echo energy and convolved with each
    /// pixel's aperture PSF (faithful).
    Scatterers,
}

/// Parameters of the physics model (module docs for the equations).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsParams {
    /// Centre frequency `fc`, Hz.
    pub fc: f64,
    /// Fractional -6 dB bandwidth of the pulse, 1 (0.75 = 75 %).
    pub bandwidth: f64,
    /// Speed of sound in tissue, m/s.
    pub c: f64,
    /// Kerf between elements, m (element width = pitch - kerf).
    pub kerf: f64,
    /// Displayed depth `D` from the face, m.
    pub depth: f64,
    /// Receive f-number `F`; 0 = from the element directivity (module docs).
    pub f_number: f64,
    /// Largest receive aperture, elements.
    pub max_aperture: usize,
    /// Attenuation, dB/(cm MHz), one way (compensated by the TGC at `fc`).
    pub attenuation: f64,
    /// Penetration over which an element's coupling ramps from 0 to 1, `d_c`, m.
    pub coupling_depth: f64,
    /// Gel layer bridging small gaps, `h_gel`, m (0 = none).
    pub gel: f64,
    /// Clutter shelf `kappa`, dB.
    pub clutter_db: f64,
    /// Clutter exponent `q`, 1.
    pub clutter_exponent: f64,
    /// Display dynamic range `DR`, dB.
    pub dynamic_range: f64,
    /// Display gain added to the fixed reference, dB.
    pub gain_db: f64,
    /// Offset of the reference `I_ref` above the 99.9th percentile of the model's expected
    /// full-contact energy, dB (fitted on the SIMUS development frames, module docs).
    pub reference_db: f64,
    /// Electronic noise per channel-sum, dB of `I_ref` (before TGC).
    pub noise_db: f64,
    /// Ring-down of uncoupled elements on/off.
    pub ring: bool,
    /// Level of the first ring-down band, dB of `I_ref`.
    pub ring_db: f64,
    /// Level drop per ring-down band, dB.
    pub ring_decay_db: f64,
    /// Depth of the first ring-down band `z_ring`, m.
    pub ring_first: f64,
    /// Lens thickness `L`, m.
    pub lens_thickness: f64,
    /// Speed of sound in the lens `c_lens`, m/s.
    pub lens_c: f64,
    /// Axial std of one band `sigma_r`, m.
    pub ring_width: f64,
    /// Number of ring-down bands.
    pub ring_bounces: usize,
    /// Speckle mode.
    pub speckle: Speckle,
}

impl PhysicsParams {
    /// The fast mode (precomputed speckle texture).
    #[must_use]
    pub fn fast() -> Self {
        PhysicsParams {
            fc: 3.5e6,
            bandwidth: 0.75,
            c: 1540.0,
            kerf: 0.03e-3,
            depth: 0.050,
            f_number: 0.0,
            max_aperture: LINES,
            attenuation: 0.5,
            coupling_depth: 0.0001,
            gel: 0.0,
            clutter_db: -14.0,
            clutter_exponent: 0.45,
            dynamic_range: 55.0,
            gain_db: 0.0,
            reference_db: 2.5,
            noise_db: -75.0,
            ring: false,
            ring_db: -5.5,
            ring_decay_db: 5.0,
            ring_first: 0.0020,
            lens_thickness: 0.6e-3,
            lens_c: 1000.0,
            ring_width: 0.25e-3,
            ring_bounces: 10,
            speckle: Speckle::Texture,
        }
    }

    /// The faithful mode (fresh scatterers convolved with each pixel's PSF).
    #[must_use]
    pub fn faithful() -> Self {
        PhysicsParams { speckle: Speckle::Scatterers, ..Self::fast() }
    }

    /// The same with ring-down on or off.
    #[must_use]
    pub fn with_ring(self, ring: bool) -> Self {
        PhysicsParams { ring, ..self }
    }
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self::fast()
    }
}

/// Rows of the coarse grid on which the energy is evaluated (every `GRID_STEP` samples, and the
/// last row); linear in between.
const GRID_STEP: usize = 8;
const GRID_ROWS: usize = ROWS.div_ceil(GRID_STEP) + 1;
/// Frequencies (relative to `fc`) averaged in the transmit field.
const TX_FREQS: [f64; 3] = [0.75, 1.0, 1.25];
/// Columns of the speckle texture (four frames).
const TEX_COLS: usize = 4 * LINES;
/// Entries of the normal inverse-CDF table (12-bit).
const QUANTILES: usize = 4096;
/// Lateral PSF kernels: std in steps of `SIGMA_STEP` columns, up to `SIGMA_MAX`.
const SIGMA_STEP: f32 = 0.125;
const SIGMA_MAX: f32 = 8.0;

/// Fresnel integrals `(C(x), S(x))` (Abramowitz & Stegun 7.3.32–33 auxiliary functions,
/// absolute error below 2e-3).
fn fresnel(x: f64) -> (f64, f64) {
    let a = x.abs();
    let f = (1.0 + 0.926 * a) / (2.0 + 1.792 * a + 3.104 * a * a);
    let g = 1.0 / (2.0 + 4.142 * a + 3.492 * a * a + 6.670 * a * a * a);
    let (s, c) = (std::f64::consts::FRAC_PI_2 * a * a).sin_cos();
    let cc = 0.5 + f * s - g * c;
    let ss = 0.5 - f * c - g * s;
    if x < 0.0 { (-cc, -ss) } else { (cc, ss) }
}

/// Mean intensity of the field of an angular sector `[t_a, t_b]` at angle `t`, relative to
/// the unobstructed wave, over the transmit frequencies (`scale[i]` = `sqrt(2 r rho /
/// (lambda_i z))`).
fn sector_intensity(t: f64, t_a: f64, t_b: f64, scale: &[f64; 3]) -> f64 {
    let mut sum = 0.0;
    for s in scale {
        let (c1, s1) = fresnel((t_a - t) * s);
        let (c2, s2) = fresnel((t_b - t) * s);
        sum += ((c2 - c1).powi(2) + (s2 - s1).powi(2)) / 2.0;
    }
    sum / scale.len() as f64
}

/// One coarse-grid point's static geometry.
#[derive(Clone, Debug)]
struct GridPoint {
    /// First element of the receive aperture.
    lo: usize,
    /// Directivity weights `D_k^2` of the aperture's elements (offset into `weights`).
    off: usize,
    len: usize,
    /// `sum D_k^2` over the aperture.
    rx: f32,
    /// Spreading and bandwidth gain `r / rho exp(gamma^2 z^2 s_f^2)`.
    spread: f32,
    /// Noise energy relative to `I_ref` (TGC and aperture count included).
    noise: f32,
    /// Fresnel scales per transmit frequency.
    scale: [f64; 3],
    /// Lateral PSF std per coupled aperture length: `sigma_cols = lateral / L`, with `L` in
    /// elements.
    lateral: f32,
}

/// The physics renderer (module docs).
#[derive(Clone, Debug)]
pub struct PhysicsSynth {
    params: PhysicsParams,
    rng: ChaCha8Rng,
    radius: f64,
    angles: [f64; LINES],
    /// Angular pitch, rad.
    dtheta: f64,
    /// Least-squares map from the 128 penetrations to `(a0, a1, a2)` (3 x LINES).
    fit: Vec<[f64; 3]>,
    grid: Vec<GridPoint>,
    grid_rows: [usize; GRID_ROWS],
    weights: Vec<f32>,
    /// Reference intensity `I_ref`.
    i_ref: f64,
    ring_amp: Vec<f32>,
    normal: Vec<f32>,
    texture: Vec<[f32; 2]>,
    /// Lateral Gaussian kernels (unit energy), by std index.
    kernels: Vec<Vec<f32>>,
    axial: Vec<f32>,
    /// Scratch: energy per pixel (tissue mask included), the same without the mask, the mask,
    /// the lateral PSF std per grid point, fields.
    gain: Vec<f32>,
    beam: Vec<f32>,
    tissue: Vec<bool>,
    sigma: Vec<f32>,
    field: Vec<[f32; 2]>,
    field2: Vec<[f32; 2]>,
}

/// Gaussian kernel of std `sigma` samples with unit energy (`sum k^2 = 1`).
fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    let half = (3.0 * sigma).ceil().max(1.0) as i32;
    let mut k: Vec<f32> = (-half..=half).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let e = k.iter().map(|v| v * v).sum::<f32>().sqrt();
    k.iter_mut().for_each(|v| *v /= e);
    k
}

impl PhysicsSynth {
    /// A renderer for a probe of arc `radius` (m) and `span` (rad), with its own generator
    /// seeded by `seed`.
    #[must_use]
    pub fn new(params: PhysicsParams, radius: f64, span: f64, seed: u64) -> Self {
        let p = params;
        let angles: [f64; LINES] = std::array::from_fn(|j| line_angle(j, span));
        let dtheta = span / (LINES as f64 - 1.0);
        let pitch = 2.0 * radius * (dtheta / 2.0).sin();
        let width = (pitch - p.kerf).max(1e-6);
        let lambda = p.c / p.fc;
        // f-number from the directivity (module docs) unless given.
        let half_angle = if p.f_number > 0.0 {
            (1.0 / (2.0 * p.f_number)).atan()
        } else {
            let lambda_min = p.c / (p.fc * (1.0 + p.bandwidth / 2.0));
            let dir = |a: f64| a.cos() * sinc(width / lambda_min * a.sin());
            // dir decreases monotonically on (0, pi/2) for w < lambda: bisect for 0.71.
            let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if dir(mid) > 0.71 { lo = mid } else { hi = mid }
            }
            0.5 * (lo + hi)
        };
        // Least squares for d = a0 + a1 y + a2 z at the face points (y = -r sin t, z = r cos t).
        let rows: Vec<[f64; 3]> = angles.iter().map(|t| [1.0, -radius * t.sin(), radius * t.cos()]).collect();
        let mut ata = [[0.0; 3]; 3];
        for r in &rows {
            for a in 0..3 {
                for b in 0..3 {
                    ata[a][b] += r[a] * r[b];
                }
            }
        }
        let inv = invert3(&ata);
        let fit = rows
            .iter()
            .map(|r| std::array::from_fn(|a| (0..3).map(|b| inv[a][b] * r[b]).sum::<f64>()))
            .collect();
        // Two-way amplitude attenuation, Np/(m Hz), and the amplitude spectrum's std, Hz.
        let gamma = 2.0 * p.attenuation * 100.0 / 1e6 / (20.0 / std::f64::consts::LN_10);
        let s_f = p.bandwidth * p.fc / (2.0 * (2.0 * std::f64::consts::LN_2).sqrt());
        let z_of = |m: usize| (m as f64 + 0.5) * p.depth / ROWS as f64;
        let tgc2 = |z: f64| 10f64.powf(2.0 * p.attenuation * (p.fc / 1e6) * 2.0 * z * 100.0 / 20.0);
        let grid_rows: [usize; GRID_ROWS] = std::array::from_fn(|k| (k * GRID_STEP).min(ROWS - 1));
        let mut grid = Vec::with_capacity(GRID_ROWS * LINES);
        let mut weights = Vec::new();
        let mut counts = Vec::with_capacity(GRID_ROWS * LINES);
        for &m in &grid_rows {
            let z = z_of(m);
            let rho = radius + z;
            for &t in &angles {
                let (px, pz) = (rho * t.sin(), rho * t.cos());
                let off = weights.len();
                let mut lo = usize::MAX;
                for (k, &tk) in angles.iter().enumerate() {
                    let (ex, ez) = (radius * tk.sin(), radius * tk.cos());
                    let (vx, vz) = (px - ex, pz - ez);
                    // angle between the element normal (sin tk, cos tk) and v
                    let a = (tk.cos() * vx - tk.sin() * vz).atan2(tk.sin() * vx + tk.cos() * vz);
                    if a.abs() <= half_angle {
                        lo = lo.min(k);
                        let d = a.cos() * sinc(width / lambda * a.sin());
                        weights.push((d * d) as f32);
                    } else if lo != usize::MAX {
                        break;
                    }
                }
                // Largest aperture: keep the n_max elements centred on the pixel's line.
                let mut len = weights.len() - off;
                let lo = if lo == usize::MAX { 0 } else { lo };
                if len > p.max_aperture {
                    let j = ((t - angles[0]) / dtheta).round() as usize;
                    let start = j.saturating_sub(p.max_aperture / 2).max(lo).min(lo + len - p.max_aperture);
                    let kept: Vec<f32> =
                        weights[off + start - lo..off + start - lo + p.max_aperture].to_vec();
                    weights.truncate(off);
                    weights.extend(kept);
                    len = p.max_aperture;
                    grid.push((start, off, len));
                } else {
                    grid.push((lo, off, len));
                }
                counts.push(len as f64);
            }
        }
        let mean_count = counts.iter().sum::<f64>() / counts.len() as f64;
        let grid: Vec<GridPoint> = grid
            .into_iter()
            .enumerate()
            .map(|(i, (lo, off, len))| {
                let m = grid_rows[i / LINES];
                let z = z_of(m);
                let rho = radius + z;
                let rx: f32 = weights[off..off + len].iter().sum();
                let spread = radius / rho * (gamma * gamma * z * z * s_f * s_f).exp();
                let noise = 10f64.powf(p.noise_db / 10.0) * len as f64 / mean_count * tgc2(z);
                let scale = TX_FREQS.map(|f| (2.0 * radius * rho / (p.c / (p.fc * f) * z)).sqrt());
                // Amplitude FWHM 1.21 lambda z / L, L = n pitch; in columns of rho dtheta.
                let lateral = 1.21 * lambda * z / pitch / (rho * dtheta) / 2.355;
                GridPoint {
                    lo,
                    off,
                    len,
                    rx,
                    spread: spread as f32,
                    noise: noise as f32,
                    scale,
                    lateral: lateral as f32,
                }
            })
            .collect();
        let spacing = p.c * p.lens_thickness / p.lens_c;
        let ring_amp = (0..ROWS)
            .map(|m| {
                let z = z_of(m);
                (0..p.ring_bounces)
                    .map(|b| {
                        let zb = p.ring_first + b as f64 * spacing;
                        10f64.powf((p.ring_db - b as f64 * p.ring_decay_db) / 20.0)
                            * (-(z - zb).powi(2) / (2.0 * p.ring_width * p.ring_width)).exp()
                    })
                    .sum::<f64>() as f32
            })
            .collect();
        let q = |i: usize| (i as f64 + 0.5) / QUANTILES as f64;
        let normal =
            (0..QUANTILES).map(|i| (normal_quantile(q(i)) / std::f64::consts::SQRT_2) as f32).collect();
        // Axial PSF: two-way pulse envelope, amplitude FWHM 0.88 c / (2 B_2) with the two-way
        // bandwidth B_2 = B / sqrt 2 (Gaussian spectra multiply), in samples.
        let b2 = p.bandwidth * p.fc / std::f64::consts::SQRT_2;
        let axial_sigma = 0.88 * p.c / (2.0 * b2) / (p.depth / ROWS as f64) / 2.355;
        let axial = gaussian_kernel(axial_sigma as f32);
        let kernels = (0..=(SIGMA_MAX / SIGMA_STEP) as usize)
            .map(|i| gaussian_kernel((i as f32 * SIGMA_STEP).max(0.2)))
            .collect();
        let mut s = PhysicsSynth {
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
            radius,
            angles,
            dtheta,
            fit,
            grid,
            grid_rows,
            weights,
            i_ref: 1.0,
            ring_amp,
            normal,
            texture: Vec::new(),
            kernels,
            axial,
            gain: vec![0.0; PIXELS],
            beam: vec![0.0; PIXELS],
            tissue: vec![false; PIXELS],
            sigma: vec![0.0; GRID_ROWS * LINES],
            field: vec![[0.0; 2]; PIXELS],
            field2: vec![[0.0; 2]; PIXELS],
        };
        s.i_ref = s.reference_intensity() * 10f64.powf(p.reference_db / 10.0);
        s.texture = s.make_texture(seed ^ 0x5EED_7E47);
        s
    }

    /// Parameters.
    #[must_use]
    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }

    /// The reference intensity `I_ref`: the 99.9th percentile of the echo intensity of a
    /// full-contact frame (4 mm, zero roll) with noise, from the expected energy map (each
    /// pixel exponentially distributed about it).
    fn reference_intensity(&mut self) -> f64 {
        let pen: [f64; LINES] = std::array::from_fn(|k| 0.004 - self.radius * (1.0 - self.angles[k].cos()));
        let coupling = self.coupling(&pen);
        self.energy(&pen, &coupling);
        let mut mean = vec![0.0f64; PIXELS];
        for j in 0..LINES {
            for m in 0..ROWS {
                let (a, b, f) = self.grid_at(m);
                let n = lerp(self.grid[a * LINES + j].noise, self.grid[b * LINES + j].noise, f);
                mean[j * ROWS + m] = f64::from(self.gain[j * ROWS + m]) + f64::from(n);
            }
        }
        // P(I > x) = mean over pixels of exp(-x / <I>) = 0.001, by bisection. The noise term is
        // relative to I_ref = 1 here; at -75 dB it cannot move the percentile.
        let tail = |x: f64| mean.iter().map(|&g| (-x / g.max(1e-30)).exp()).sum::<f64>() / PIXELS as f64;
        let (mut lo, mut hi) = (0.0, mean.iter().copied().fold(0.0, f64::max) * 20.0);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if tail(mid) > 0.001 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The coarse-grid rows around sample `m` and the interpolation fraction.
    fn grid_at(&self, m: usize) -> (usize, usize, f32) {
        let a = (m / GRID_STEP).min(GRID_ROWS - 2);
        let (ra, rb) = (self.grid_rows[a], self.grid_rows[a + 1]);
        (a, a + 1, (m.saturating_sub(ra)) as f32 / (rb - ra).max(1) as f32)
    }

    /// Element couplings from the penetrations (gel included).
    #[must_use]
    pub fn coupling(&self, penetration: &[f64; LINES]) -> [f64; LINES] {
        let p = &self.params;
        penetration.map(|d| ((d + p.gel) / p.coupling_depth).clamp(0.0, 1.0))
    }

    /// The surface line: penetration `d = a0 + a1 y + a2 z` in the probe plane.
    fn surface(&self, penetration: &[f64; LINES]) -> [f64; 3] {
        let mut a = [0.0; 3];
        for (row, d) in self.fit.iter().zip(penetration) {
            for i in 0..3 {
                a[i] += row[i] * d;
            }
        }
        a
    }

    /// Fills `self.gain` (energy per pixel, tissue mask included) and `self.sigma` (lateral PSF
    /// std per grid point, columns) for the given state.
    fn energy(&mut self, penetration: &[f64; LINES], coupling: &[f64; LINES]) {
        let p = self.params;
        let kappa = 10f64.powf(p.clutter_db / 10.0);
        let first = coupling.iter().position(|c| *c > 0.0);
        let last = coupling.iter().rposition(|c| *c > 0.0);
        let surf = self.surface(penetration);
        let mut coarse = vec![0.0f32; GRID_ROWS * LINES];
        if let (Some(f), Some(l)) = (first, last) {
            let t_a = self.angles[f] + self.dtheta * (0.5 - coupling[f]);
            let t_b = self.angles[l] - self.dtheta * (0.5 - coupling[l]);
            for (i, gp) in self.grid.iter().enumerate() {
                let w = &self.weights[gp.off..gp.off + gp.len];
                let (mut rxc, mut n_c) = (0.0f64, 0.0f32);
                for (k, wk) in w.iter().enumerate() {
                    let c = coupling[gp.lo + k];
                    rxc += c * f64::from(*wk);
                    n_c += c as f32;
                }
                let rx = f64::from(gp.rx).max(1e-12);
                let frac = rxc / rx;
                self.sigma[i] = if n_c > 0.0 { (gp.lateral / n_c).min(SIGMA_MAX) } else { SIGMA_MAX };
                if frac <= 0.0 {
                    continue;
                }
                let t = self.angles[i % LINES];
                let t2 = sector_intensity(t, t_a, t_b, &gp.scale);
                let g = (t2 * frac + kappa * frac.powf(p.clutter_exponent)) / (1.0 + kappa);
                coarse[i] = (g * rx * f64::from(gp.spread)) as f32;
            }
        } else {
            self.sigma.iter_mut().for_each(|s| *s = SIGMA_MAX);
        }
        for j in 0..LINES {
            let t = self.angles[j];
            let k = -surf[1] * t.sin() + surf[2] * t.cos();
            for m in 0..ROWS {
                let rho = self.radius + (m as f64 + 0.5) * p.depth / ROWS as f64;
                let tissue = surf[0] + rho * k > 0.0;
                let (a, b, f) = self.grid_at(m);
                let g = lerp(coarse[a * LINES + j], coarse[b * LINES + j], f);
                self.beam[j * ROWS + m] = g;
                self.tissue[j * ROWS + m] = tissue;
                self.gain[j * ROWS + m] = if tissue { g } else { 0.0 };
            }
        }
    }

    /// Full-aperture speckle texture, `ROWS` x `TEX_COLS`, unit mean intensity per row.
    fn make_texture(&self, seed: u64) -> Vec<[f32; 2]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut white: Vec<[f32; 2]> = (0..ROWS * TEX_COLS).map(|_| self.draw_normal(&mut rng)).collect();
        // Axial, per column (column-major: col * ROWS + m).
        let mut tmp = vec![[0.0f32; 2]; ROWS * TEX_COLS];
        for col in 0..TEX_COLS {
            convolve_line(
                &white[col * ROWS..(col + 1) * ROWS],
                &self.axial,
                &mut tmp[col * ROWS..(col + 1) * ROWS],
                1,
            );
        }
        // Lateral, per row, full-aperture std at that depth (wrapping).
        for m in 0..ROWS {
            let (a, b, f) = self.grid_at(m);
            let i = a * LINES + LINES / 2;
            let n = self.grid[i].len as f32;
            let nb = self.grid[b * LINES + LINES / 2].len as f32;
            let sigma = lerp(self.grid[i].lateral / n, self.grid[b * LINES + LINES / 2].lateral / nb, f);
            let k = &self.kernels[kernel_index(sigma)];
            let h = (k.len() / 2) as isize;
            for col in 0..TEX_COLS {
                let mut acc = [0.0f32; 2];
                for (o, kv) in k.iter().enumerate() {
                    let c = (col as isize + o as isize - h).rem_euclid(TEX_COLS as isize) as usize;
                    let v = tmp[c * ROWS + m];
                    acc[0] += kv * v[0];
                    acc[1] += kv * v[1];
                }
                white[col * ROWS + m] = acc;
            }
            let e = (0..TEX_COLS).map(|c| norm2(white[c * ROWS + m])).sum::<f32>() / TEX_COLS as f32;
            let s = 1.0 / e.max(1e-12).sqrt();
            for c in 0..TEX_COLS {
                let v = &mut white[c * ROWS + m];
                v[0] *= s;
                v[1] *= s;
            }
        }
        white
    }

    /// A unit-intensity complex normal value (two 12-bit table lookups).
    fn draw_normal(&self, rng: &mut ChaCha8Rng) -> [f32; 2] {
        let r: u32 = rng.random();
        let mask = QUANTILES as u32 - 1;
        [self.normal[(r & mask) as usize], self.normal[((r >> 16) & mask) as usize]]
    }

    /// Renders one frame into `out` (scan-line-major, `PIXELS` long) from the elements'
    /// penetrations (m, negative = gap).
    ///
    /// # Panics
    /// If `out.len() != PIXELS`.
    pub fn render(&mut self, penetration: &[f64; LINES], out: &mut [u8]) {
        assert_eq!(out.len(), PIXELS, "frame buffer size");
        let p = self.params;
        let coupling = self.coupling(penetration);
        self.energy(penetration, &coupling);
        match p.speckle {
            Speckle::Texture => {
                let off = self.rng.random_range(0..TEX_COLS);
                for j in 0..LINES {
                    let col = (j + off) % TEX_COLS;
                    for m in 0..ROWS {
                        let g = self.gain[j * ROWS + m].sqrt();
                        let s = self.texture[col * ROWS + m];
                        self.field[j * ROWS + m] = [g * s[0], g * s[1]];
                    }
                }
            }
            Speckle::Scatterers => {
                let mut rng = self.rng.clone();
                for i in 0..PIXELS {
                    let w = self.draw_normal(&mut rng);
                    let t = if self.tissue[i] { 1.0 } else { 0.0 };
                    self.field2[i] = [t * w[0], t * w[1]];
                }
                self.rng = rng;
                for j in 0..LINES {
                    let r = j * ROWS..(j + 1) * ROWS;
                    convolve_line(&self.field2[r.clone()], &self.axial, &mut self.field[r], 1);
                }
                // Lateral: each pixel's own aperture PSF (clamped at the image's sides).
                for m in 0..ROWS {
                    let (a, b, f) = self.grid_at(m);
                    for j in 0..LINES {
                        let sigma = lerp(self.sigma[a * LINES + j], self.sigma[b * LINES + j], f);
                        let k = &self.kernels[kernel_index(sigma)];
                        let h = (k.len() / 2) as isize;
                        let mut acc = [0.0f32; 2];
                        for (o, kv) in k.iter().enumerate() {
                            let c = j as isize + o as isize - h;
                            if (0..LINES as isize).contains(&c) {
                                let v = self.field[c as usize * ROWS + m];
                                acc[0] += kv * v[0];
                                acc[1] += kv * v[1];
                            }
                        }
                        let g = self.beam[j * ROWS + m].sqrt();
                        self.field2[j * ROWS + m] = [g * acc[0], g * acc[1]];
                    }
                }
                std::mem::swap(&mut self.field, &mut self.field2);
            }
        }
        let i_ref = self.i_ref as f32;
        let amp_ref = i_ref.sqrt();
        let scale = 255.0 / p.dynamic_range as f32;
        let offset = (p.gain_db + p.dynamic_range) as f32;
        let db = 10.0 / std::f32::consts::LN_10;
        let mut rng = self.rng.clone();
        for j in 0..LINES {
            let ring = if p.ring { (1.0 - coupling[j]) as f32 * amp_ref } else { 0.0 };
            for m in 0..ROWS {
                let (a, b, f) = self.grid_at(m);
                let nz = lerp(self.grid[a * LINES + j].noise, self.grid[b * LINES + j].noise, f);
                let n = self.draw_normal(&mut rng);
                let ns = (nz * i_ref).sqrt();
                let e = self.field[j * ROWS + m];
                let re = e[0] + ns * n[0] + ring * self.ring_amp[m];
                let im = e[1] + ns * n[1];
                let i = (re * re + im * im).max(1e-30);
                let v = scale * (db * (i / i_ref).ln() + offset);
                out[j * ROWS + m] = (v + 0.5) as u8;
            }
        }
        self.rng = rng;
    }
}

fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        1.0
    } else {
        let y = std::f64::consts::PI * x;
        y.sin() / y
    }
}

fn lerp(a: f32, b: f32, f: f32) -> f32 {
    a + (b - a) * f
}

fn norm2(v: [f32; 2]) -> f32 {
    v[0] * v[0] + v[1] * v[1]
}

fn kernel_index(sigma: f32) -> usize {
    ((sigma / SIGMA_STEP).round() as usize).min((SIGMA_MAX / SIGMA_STEP) as usize)
}

/// `out = x * k` (same length, zero outside), complex samples with stride 1.
fn convolve_line(x: &[[f32; 2]], k: &[f32], out: &mut [[f32; 2]], _stride: usize) {
    let h = (k.len() / 2) as isize;
    let n = x.len() as isize;
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = [0.0f32; 2];
        for (t, kv) in k.iter().enumerate() {
            let s = i as isize + t as isize - h;
            if (0..n).contains(&s) {
                let v = x[s as usize];
                acc[0] += kv * v[0];
                acc[1] += kv * v[1];
            }
        }
        *o = acc;
    }
}

/// Inverse of a symmetric positive-definite 3x3 matrix (adjugate).
fn invert3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    std::array::from_fn(|i| std::array::from_fn(|j| c(j, i) / det))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPAN: f64 = 0.837_758_040_957_278_2; // 48 deg

    fn pressed(d: f64, roll: f64) -> [f64; LINES] {
        std::array::from_fn(|k| d - 0.050 * (1.0 - (line_angle(k, SPAN) - roll).cos()))
    }

    #[test]
    fn the_directivity_f_number_is_about_1_1_and_the_fresnel_integrals_are_right() {
        // Independent oracles: C(1) = 0.779893, S(1) = 0.438259 (tables); C, S -> 1/2.
        let (c, s) = fresnel(1.0);
        assert!((c - 0.779_893).abs() < 2e-3 && (s - 0.438_259).abs() < 2e-3, "{c} {s}");
        let (c, s) = fresnel(-40.0);
        assert!((c + 0.5).abs() < 1e-2 && (s + 0.5).abs() < 1e-2);
        // Well inside a sector the free wave, up to the edges' ripple (about 2 / (pi u) = 0.02
        // in amplitude at u = 30); on an edge a quarter of the intensity.
        let scale = [30.0; 3];
        let mid = sector_intensity(0.0, -1.0, 1.0, &scale);
        assert!((mid - 1.0).abs() < 0.045, "{mid}");
        let edge = sector_intensity(1.0, -1.0, 1.0, &scale);
        assert!((edge - 0.25).abs() < 0.01, "{edge}");
        // Full aperture at 44 mm: SIMUS's rule gives 61 elements (F = 1.12).
        let s = PhysicsSynth::new(PhysicsParams::fast(), 0.050, SPAN, 0);
        let gp = &s.grid[(450 / GRID_STEP) * LINES + 64];
        assert!((gp.len as i64 - 60).abs() <= 3, "{}", gp.len);
    }

    #[test]
    fn the_surface_line_is_recovered_from_the_penetrations() {
        // Oracle: the surface of a flat phantom at roll phi, pressed d, lies at
        // rho = (r - d) / cos(t - phi) along the ray t.
        let s = PhysicsSynth::new(PhysicsParams::fast(), 0.050, SPAN, 0);
        let (d, roll) = (0.002, 0.2);
        let a = s.surface(&pressed(d, roll));
        for t in [-0.4f64, 0.0, 0.3] {
            let rho = -a[0] / (-a[1] * t.sin() + a[2] * t.cos());
            assert!((rho - (0.050 - d) / (t - roll).cos()).abs() < 1e-9, "{rho}");
        }
    }

    #[test]
    fn an_air_frame_is_dark_but_for_noise_at_depth_and_contact_is_bright() {
        for mode in [PhysicsParams::fast(), PhysicsParams::faithful()] {
            let mut s = PhysicsSynth::new(mode, 0.050, SPAN, 3);
            let mut px = vec![0u8; PIXELS];
            s.render(&pressed(-0.001, 0.0), &mut px);
            let mean = |px: &[u8], r: std::ops::Range<usize>| {
                let n = (r.len() * LINES) as f64;
                (0..LINES)
                    .map(|j| {
                        px[j * ROWS + r.start..j * ROWS + r.end].iter().map(|&v| f64::from(v)).sum::<f64>()
                    })
                    .sum::<f64>()
                    / n
            };
            assert!(mean(&px, 0..300) < 0.5, "{}", mean(&px, 0..300));
            assert!(mean(&px, 450..512) > 0.3 && mean(&px, 450..512) < 8.0, "{}", mean(&px, 450..512));
            s.render(&pressed(0.003, 0.0), &mut px);
            assert!(mean(&px, 100..500) > 120.0, "{}", mean(&px, 100..500));
        }
    }

    #[test]
    fn the_speckle_texture_is_fully_developed() {
        // Envelope std / mean of fully developed speckle: sqrt(4 / pi - 1) = 0.523.
        let s = PhysicsSynth::new(PhysicsParams::fast(), 0.050, SPAN, 5);
        let env: Vec<f64> = s.texture.iter().map(|v| f64::from(norm2(*v)).sqrt()).collect();
        let mean = env.iter().sum::<f64>() / env.len() as f64;
        let std = (env.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / env.len() as f64).sqrt();
        assert!((std / mean - 0.523).abs() < 0.01, "{}", std / mean);
    }
}
