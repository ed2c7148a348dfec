//! The parabola fit (method.md §3, L1–L4) against a brute-force oracle, plus its defined
//! results on degenerate profiles.
//!
//! The oracle shares nothing with `core/src/fit.rs`: it works in column units, evaluates the
//! objective of (L4) from its definition (with the closed-form `a(b) = max(0, P/Q)` computed by
//! direct sums), scans `b` on a dense grid (step at most 1e-3 columns), and refines every
//! promising grid minimum by bisection on the sign of the envelope derivative `dF/db` (exact to
//! the last bit where the minimum is interior), by the bound itself where the slope points out
//! of the box, and by golden section as a cross-check. Two optima in different basins whose
//! objectives agree to [`TIE`] make the case a tie: the objective is still compared, `b` is not.
//!
//! Each oracle test prints the worst `|b - b_oracle|` it saw (`cargo test -- --nocapture`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::Error;
use contactus_core::config::ParamId;
use contactus_core::fit::{FitParams, ParabolaFit, fit_parabola};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ---------------------------------------------------------------------------------------------
// The oracle.

/// The valid set of (L2) in column units, built from the definition.
struct Data {
    cols: Vec<f64>,
    ys: Vec<f64>,
    w: f64,
    nm1: f64,
    syy: f64,
}

impl Data {
    fn new(profile: &[f64], params: FitParams) -> Self {
        let peak = profile.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (mut cols, mut ys) = (Vec::new(), Vec::new());
        for (j, &v) in profile.iter().enumerate() {
            let y = v / peak;
            if y > params.valid_fraction {
                cols.push(j as f64);
                ys.push(y);
            }
        }
        let syy = ys.iter().map(|y| y * y).sum();
        let n = profile.len() as f64;
        Data { cols, ys, w: n / params.width_divisor, nm1: n - 1.0, syy }
    }

    fn g(&self, j: f64, b: f64) -> f64 {
        let t = (j - b) / self.w;
        1.0 - t * t
    }

    /// `sum_V (y - a g)^2`, straight from (L4).
    fn objective_at(&self, a: f64, b: f64) -> f64 {
        self.cols.iter().zip(&self.ys).map(|(&j, &y)| (y - a * self.g(j, b)).powi(2)).sum()
    }

    /// The best `a >= 0` for this `b`, and the objective there.
    fn profile_objective(&self, b: f64) -> (f64, f64) {
        let (mut p, mut q) = (0.0, 0.0);
        for (&j, &y) in self.cols.iter().zip(&self.ys) {
            let g = self.g(j, b);
            p += y * g;
            q += g * g;
        }
        let a = if p > 0.0 && q > 0.0 { p / q } else { 0.0 };
        (a, self.objective_at(a, b))
    }

    /// `d/db min_a F(a, b)` = `dF/db` at the optimal `a` (envelope theorem).
    fn slope(&self, b: f64) -> f64 {
        let (a, _) = self.profile_objective(b);
        let w2 = self.w * self.w;
        self.cols
            .iter()
            .zip(&self.ys)
            .map(|(&j, &y)| -2.0 * (y - a * self.g(j, b)) * a * 2.0 * (j - b) / w2)
            .sum()
    }
}

#[derive(Debug)]
enum Oracle {
    /// One valid column: the documented result is `b = j0`, `a = 1`, residual 0.
    Single(f64),
    /// No `b` gives a positive amplitude: documented `a = 0`, `b = (N-1)/2`.
    AmplitudeZero { objective: f64 },
    /// The global minimum; `unique` is false when another basin comes within `TIE` of it.
    Minimum { b: f64, a: f64, objective: f64, unique: bool, precise: bool },
}

/// Two optima whose objectives differ by less than this (times `sum y^2`) and which lie in
/// different basins are treated as a tie: `b` is then not compared, the objective still is.
/// (No profile here has triggered it: with the unclipped parabola every valid column pulls on
/// the fit, and `P^2 / Q` never showed two interior maxima with `P > 0`.)
const TIE: f64 = 1e-11;

fn oracle(profile: &[f64], params: FitParams) -> Oracle {
    let d = Data::new(profile, params);
    if d.cols.len() == 1 {
        return Oracle::Single(d.cols[0]);
    }
    let steps = ((d.nm1 / 1e-3).ceil() as usize).max(1);
    let at = |i: usize| d.nm1 * i as f64 / steps as f64;
    let grid: Vec<(f64, f64)> = (0..=steps).map(|i| d.profile_objective(at(i))).collect();
    if grid.iter().all(|&(a, _)| a == 0.0) {
        return Oracle::AmplitudeZero { objective: d.syy };
    }
    // Grid local minima with a positive amplitude, best first.
    let mut minima: Vec<usize> = (0..=steps)
        .filter(|&i| {
            let f = grid[i].1;
            grid[i].0 > 0.0 && (i == 0 || f <= grid[i - 1].1) && (i == steps || f <= grid[i + 1].1)
        })
        .collect();
    minima.sort_by(|&i, &k| grid[i].1.total_cmp(&grid[k].1));
    minima.truncate(24);

    // (b, objective, precise) per basin.
    let mut basins: Vec<(f64, f64, bool)> = Vec::new();
    for &i in &minima {
        let (l, r) = (at(i.saturating_sub(1)), at((i + 1).min(steps)));
        let golden = golden_section(&d, l, r);
        let mut precise: Vec<f64> = Vec::new();
        let (sl, sr) = (d.slope(l), d.slope(r));
        if sl < 0.0 && sr > 0.0 {
            precise.push(bisect_slope(&d, l, r));
        }
        if i == 0 && sl >= 0.0 {
            precise.push(0.0);
        }
        if i == steps && sr <= 0.0 {
            precise.push(d.nm1);
        }
        let fg = d.profile_objective(golden).1;
        let best_precise =
            precise.iter().map(|&b| (b, d.profile_objective(b).1)).min_by(|x, y| x.1.total_cmp(&y.1));
        match best_precise {
            // Golden section pins b down to only ~sqrt(eps) (the objective is flat there), so
            // the exact root of the slope wins unless golden section is better beyond rounding.
            Some((b, f)) if f <= fg + 1e-12 * d.syy => basins.push((b, f, true)),
            _ => basins.push((golden, fg, false)),
        }
    }
    let (bi, &(b, objective, precise)) =
        basins.iter().enumerate().min_by(|x, y| x.1.1.total_cmp(&y.1.1)).expect("a grid minimum");
    let unique = basins
        .iter()
        .enumerate()
        .all(|(k, &(bk, fk, _))| k == bi || (bk - b).abs() < 1e-2 || fk > objective + TIE * d.syy);
    let (a, _) = d.profile_objective(b);
    Oracle::Minimum { b, a, objective, unique, precise }
}

fn bisect_slope(d: &Data, mut l: f64, mut r: f64) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (l + r);
        if m <= l || m >= r {
            break;
        }
        if d.slope(m) < 0.0 {
            l = m;
        } else {
            r = m;
        }
    }
    0.5 * (l + r)
}

fn golden_section(d: &Data, mut l: f64, mut r: f64) -> f64 {
    let k = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (r - k * (r - l), l + k * (r - l));
    let (mut f1, mut f2) = (d.profile_objective(x1).1, d.profile_objective(x2).1);
    for _ in 0..120 {
        if f1 <= f2 {
            r = x2;
            x2 = x1;
            f2 = f1;
            x1 = r - k * (r - l);
            f1 = d.profile_objective(x1).1;
        } else {
            l = x1;
            x1 = x2;
            f1 = f2;
            x2 = l + k * (r - l);
            f2 = d.profile_objective(x2).1;
        }
    }
    [l, r, x1, x2]
        .into_iter()
        .min_by(|&u, &v| d.profile_objective(u).1.total_cmp(&d.profile_objective(v).1))
        .unwrap()
}

// ---------------------------------------------------------------------------------------------
// Random profiles.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Family {
    /// A smooth bump whose centre may lie far outside the image (boundary-active).
    Bump,
    /// Pressure proportional to penetration of the rolled probe arc, cut by the image edge.
    RolledArc,
    /// Two lobes of random size and spacing.
    TwoLobes,
    /// All-equal columns, on all or part of the image, possibly with dropped columns.
    Flat,
    /// One column above the valid fraction.
    Single,
    /// i.i.d. speckle under a random envelope.
    Speckle,
    /// Peaks one to three columns wide.
    Narrow,
    /// A bump with dropped (zero) and negative columns.
    Zeros,
    /// A noise-free parabola (L3) with its vertex anywhere, also outside the box.
    Exact,
    /// Two equal lobes placed mirror-symmetrically: the optimum is the centre, or, for narrow
    /// parabolas, no vertex gives a positive amplitude.
    MirroredLobes,
    /// Exactly two valid columns: the parabola can usually pass through both in two ways, so
    /// two optima with a zero objective (ties).
    TwoColumns,
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    // Irwin–Hall approximation; the tails do not matter here.
    (0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0
}

fn random_case(rng: &mut ChaCha8Rng, family: Family) -> (Vec<f64>, FitParams) {
    let n: usize = if rng.random_bool(0.6) { 128 } else { rng.random_range(2..=256) };
    let mut params = match rng.random_range(0..20) {
        0..16 => FitParams::PAPER,
        16..19 => FitParams {
            valid_fraction: rng.random_range(0.0..0.9),
            width_divisor: rng.random_range(0.5..5.0),
        },
        // The whole configuration range of the divisor, W from 10 N down to N / 100.
        _ => FitParams {
            valid_fraction: rng.random_range(0.0..0.9),
            width_divisor: 10f64.powf(rng.random_range(-1.0..2.0)),
        },
    };
    let nf = n as f64;
    let scale = rng.random_range(1.0..130_560.0); // up to 512 x 255, a u8 column sum
    let cols = 0..n;
    let mut v: Vec<f64> = match family {
        Family::Bump => {
            let c = rng.random_range(-0.5 * nf..1.5 * nf);
            let hw = rng.random_range(0.1 * nf..1.2 * nf).max(0.6);
            let p = rng.random_range(0.5..3.0);
            let noise = rng.random_range(0.0..0.05);
            cols.map(|j| {
                let t = (j as f64 - c) / hw;
                let s = (1.0 - t * t).max(0.0).powf(p);
                (s + noise * gauss(rng)).max(0.0) * scale + 1.0
            })
            .collect()
        }
        Family::RolledArc => {
            let half_span = 24f64.to_radians();
            let roll = rng.random_range(-22.0f64..22.0).to_radians();
            let depth = rng.random_range(0.3..6.0);
            let radius = 50.0;
            let noise = rng.random_range(0.0..0.03);
            cols.map(|j| {
                let th = if n > 1 { (j as f64 / (nf - 1.0) * 2.0 - 1.0) * half_span } else { 0.0 };
                let pen = (depth - radius * (1.0 - (th - roll).cos())).max(0.0) / depth;
                ((pen + noise * gauss(rng)).max(0.0) * scale).round()
            })
            .collect()
        }
        Family::TwoLobes => {
            let lobes: Vec<(f64, f64, f64)> = (0..2)
                .map(|_| {
                    (
                        rng.random_range(-0.2 * nf..1.2 * nf),
                        rng.random_range(0.5..0.3 * nf + 1.0),
                        rng.random_range(0.3..1.0),
                    )
                })
                .collect();
            cols.map(|j| {
                lobes.iter().map(|&(c, s, h)| h * (-0.5 * ((j as f64 - c) / s).powi(2)).exp()).sum::<f64>()
                    * scale
            })
            .collect()
        }
        Family::Flat => {
            let level = scale.round().max(1.0);
            let (from, to) = if rng.random_bool(0.5) {
                (0, n)
            } else {
                let a = rng.random_range(0..n);
                (a, rng.random_range(a + 1..=n))
            };
            let drop = if rng.random_bool(0.3) { rng.random_range(0.0..0.3) } else { 0.0 };
            cols.map(|j| if j >= from && j < to && !rng.random_bool(drop) { level } else { 0.0 }).collect()
        }
        Family::Single => {
            let j0 = rng.random_range(0..n);
            let below = params.valid_fraction;
            cols.map(|j| {
                if j == j0 {
                    scale
                } else {
                    match rng.random_range(0..3) {
                        0 => 0.0,
                        1 => -scale * rng.random::<f64>(),
                        _ => scale * below * rng.random::<f64>(),
                    }
                }
            })
            .collect()
        }
        Family::Speckle => {
            let c = rng.random_range(-0.2 * nf..1.2 * nf);
            let hw = rng.random_range(0.2 * nf..2.0 * nf).max(1.0);
            cols.map(|j| {
                let t = (j as f64 - c) / hw;
                let env = (-t * t).exp();
                let u: f64 = rng.random_range(1e-12..1.0);
                env * (-2.0 * u.ln()).sqrt() * scale
            })
            .collect()
        }
        Family::Narrow => {
            let c = rng.random_range(-1.0..nf);
            let s = rng.random_range(0.3..3.0);
            cols.map(|j| ((-0.5 * ((j as f64 - c) / s).powi(2)).exp() + 1e-3 * rng.random::<f64>()) * scale)
                .collect()
        }
        Family::Zeros => {
            let c = rng.random_range(-0.3 * nf..1.3 * nf);
            let hw = rng.random_range(0.1 * nf..nf).max(1.0);
            let drop = rng.random_range(0.05..0.5);
            cols.map(|j| {
                let t = (j as f64 - c) / hw;
                let s = (1.0 - t * t).max(0.0) * scale;
                if rng.random_bool(drop) {
                    if rng.random_bool(0.5) { 0.0 } else { -0.1 * scale * rng.random::<f64>() }
                } else {
                    s
                }
            })
            .collect()
        }
        Family::MirroredLobes => {
            // Narrow parabolas so that each lobe is an optimum of its own half of the time.
            let wide = rng.random_bool(0.5);
            params.width_divisor = if wide { 1.25 } else { rng.random_range(3.0..12.0) };
            let d = rng.random_range(if wide { 0.05 } else { 0.2 } * nf..0.5 * nf);
            let s = rng.random_range(0.5..0.1 * nf + 1.0);
            let centre = (nf - 1.0) / 2.0;
            cols.map(|j| {
                let (l, r) = ((j as f64 - centre + d) / s, (j as f64 - centre - d) / s);
                ((-0.5 * l * l).exp() + (-0.5 * r * r).exp()) * scale
            })
            .collect()
        }
        Family::TwoColumns => {
            let j1 = rng.random_range(0..n);
            let j2 = (j1 + rng.random_range(1..=4)).min(n - 1);
            let second = rng.random_range(0.3..1.0);
            cols.map(|j| {
                if j == j1 {
                    scale
                } else if j == j2 {
                    second * scale
                } else {
                    0.0
                }
            })
            .collect()
        }
        Family::Exact => {
            let w = nf / params.width_divisor;
            let b = rng.random_range(-0.5 * nf..1.5 * nf);
            cols.map(|j| {
                let t = (j as f64 - b) / w;
                scale * (1.0 - t * t)
            })
            .collect()
        }
    };
    // Keep a signal: a profile that is zero everywhere is a NoSignal case, tested separately.
    if !v.iter().any(|&x| x > 0.0) {
        v[rng.random_range(0..n)] = scale;
    }
    (v, params)
}

// ---------------------------------------------------------------------------------------------
// Comparison.

#[derive(Default)]
struct Tally {
    profiles: usize,
    compared_b: usize,
    ties: usize,
    worst_db: f64,
    worst_case: String,
    /// The same, over the profiles fitted with the paper's parameters only.
    worst_db_paper: f64,
    worst_objective_gap: f64,
    at_bound: usize,
}

fn check(profile: &[f64], params: FitParams, label: &str, tally: &mut Tally) {
    let fit = fit_parabola(profile, params).unwrap_or_else(|e| panic!("{label}: fit failed: {e}"));
    let d = Data::new(profile, params);
    let n = profile.len();
    assert!(fit.a >= 0.0 && fit.a.is_finite(), "{label}: a = {}", fit.a);
    assert!(fit.b >= 0.0 && fit.b <= (n - 1) as f64, "{label}: b = {}", fit.b);
    assert_eq!(fit.valid, d.cols.len(), "{label}: |V|");
    // The reported residual is the actual objective at (a, b).
    let direct = d.objective_at(fit.a, fit.b);
    assert!(
        (fit.residual - direct).abs() <= 1e-13 * d.syy,
        "{label}: residual {} but the objective at (a, b) is {direct}",
        fit.residual
    );
    tally.profiles += 1;
    match oracle(profile, params) {
        Oracle::Single(j0) => {
            assert_eq!((fit.b, fit.a, fit.residual), (j0, 1.0, 0.0), "{label}: single column");
        }
        Oracle::AmplitudeZero { objective } => {
            assert_eq!(fit.a, 0.0, "{label}: amplitude");
            assert_eq!(fit.b, (n - 1) as f64 / 2.0, "{label}: b by the tie rule");
            assert!((fit.residual - objective).abs() <= 1e-13 * d.syy, "{label}: residual");
        }
        Oracle::Minimum { b, a, objective, unique, precise } => {
            let gap = (fit.residual - objective) / d.syy;
            tally.worst_objective_gap = tally.worst_objective_gap.max(gap.abs());
            assert!(
                gap <= 1e-13,
                "{label}: fit objective {} is worse than the oracle's {objective} (b {} vs {b})",
                fit.residual,
                fit.b
            );
            assert!(
                gap >= -1e-12,
                "{label}: fit objective {} beats the oracle's {objective}: oracle missed",
                fit.residual
            );
            if unique {
                assert!(precise, "{label}: oracle could not pin b down");
                let db = (fit.b - b).abs();
                tally.compared_b += 1;
                tally.at_bound += usize::from(b == 0.0 || b == (n - 1) as f64);
                if db > tally.worst_db {
                    tally.worst_db = db;
                    tally.worst_case = label.to_string();
                }
                if params == FitParams::PAPER {
                    tally.worst_db_paper = tally.worst_db_paper.max(db);
                }
                assert!(db <= 1e-6, "{label}: b {} vs oracle {b} (|db| = {db:e}); a {} vs {a}", fit.b, fit.a);
                assert!((fit.a - a).abs() <= 1e-6, "{label}: a {} vs oracle {a}", fit.a);
            } else {
                tally.ties += 1;
            }
        }
    }
}

fn run_families(seed: u64, per_family: usize, families: &[Family]) -> Tally {
    let mut tally = Tally::default();
    for &family in families {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((family as u64) << 32));
        for k in 0..per_family {
            let (profile, params) = random_case(&mut rng, family);
            let label = format!("{family:?} #{k} (N = {}, {params:?})", profile.len());
            check(&profile, params, &label, &mut tally);
        }
    }
    println!(
        "oracle: {} profiles, b compared on {} ({} at a bound), {} ties skipped; worst |b - b_oracle| = {:e} \
         columns ({}), {:e} with the paper's parameters; worst |objective gap| {:e} of sum y^2",
        tally.profiles,
        tally.compared_b,
        tally.at_bound,
        tally.ties,
        tally.worst_db,
        tally.worst_case,
        tally.worst_db_paper,
        tally.worst_objective_gap
    );
    tally
}

#[test]
fn fit_matches_the_brute_force_oracle_on_paper_like_profiles() {
    let t = run_families(0x5eed_0001, 150, &[Family::Bump, Family::RolledArc, Family::Exact, Family::Flat]);
    assert_eq!(t.profiles, 600);
}

#[test]
fn fit_matches_the_brute_force_oracle_on_adversarial_profiles() {
    let t = run_families(
        0x5eed_0002,
        100,
        &[
            Family::TwoLobes,
            Family::MirroredLobes,
            Family::TwoColumns,
            Family::Single,
            Family::Speckle,
            Family::Narrow,
            Family::Zeros,
        ],
    );
    assert_eq!(t.profiles, 700);
}

// ---------------------------------------------------------------------------------------------
// Defined results and exact cases.

fn fit(profile: &[f64]) -> ParabolaFit {
    fit_parabola(profile, FitParams::PAPER).unwrap()
}

#[test]
fn an_empty_profile_is_an_empty_frame() {
    assert_eq!(fit_parabola(&[], FitParams::PAPER), Err(Error::EmptyFrame));
}

#[test]
fn a_profile_without_a_positive_finite_peak_has_no_signal() {
    for profile in [
        vec![0.0; 128],
        vec![-3.0; 7],
        vec![1.0, f64::NAN, 2.0],
        vec![1.0, f64::INFINITY, 2.0],
        vec![1.0, f64::NEG_INFINITY, 2.0],
        vec![f64::NAN],
    ] {
        assert_eq!(fit_parabola(&profile, FitParams::PAPER), Err(Error::NoSignal), "{profile:?}");
    }
}

#[test]
fn out_of_range_parameters_are_rejected() {
    let p = [1.0, 2.0, 1.0];
    for frac in [-0.1, 1.0, 2.0, f64::NAN] {
        let params = FitParams { valid_fraction: frac, ..FitParams::PAPER };
        assert_eq!(fit_parabola(&p, params), Err(Error::InvalidParameter(ParamId::ImageValidFraction)));
    }
    for div in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-320] {
        let params = FitParams { width_divisor: div, ..FitParams::PAPER };
        assert_eq!(
            fit_parabola(&p, params),
            Err(Error::InvalidParameter(ParamId::ImageWidthDivisor)),
            "{div}"
        );
    }
}

#[test]
fn a_single_valid_column_is_its_own_vertex() {
    // GIVEN one column above 0.2 of the peak, the rest below (zeros, negatives, 0.2 exactly)
    let mut profile = vec![0.0; 128];
    profile[37] = 500.0;
    profile[38] = 100.0; // exactly 0.2 of the peak: not valid (strict)
    profile[36] = -40.0;
    profile[90] = 99.0;
    // THEN b = j0, a = 1, residual 0
    let f = fit(&profile);
    assert_eq!(f, ParabolaFit { a: 1.0, b: 37.0, residual: 0.0, valid: 1 });
    // AND a one-column image is the same case
    assert_eq!(fit(&[4.0]), ParabolaFit { a: 1.0, b: 0.0, residual: 0.0, valid: 1 });
}

#[test]
fn a_flat_profile_is_fitted_at_the_centre_of_its_valid_columns() {
    for (n, from, to) in [(128usize, 0usize, 128usize), (128, 10, 50), (64, 40, 64), (2, 0, 2), (5, 1, 4)] {
        let profile: Vec<f64> = (0..n).map(|j| if j >= from && j < to { 7.0 } else { 0.0 }).collect();
        let f = fit(&profile);
        let centre = (from + to - 1) as f64 / 2.0;
        assert!((f.b - centre).abs() < 1e-9, "n {n} [{from}, {to}): b = {}", f.b);
        assert_eq!(f.valid, to - from);
    }
}

#[test]
fn the_amplitude_is_zero_and_b_central_when_no_vertex_gives_a_positive_projection() {
    // GIVEN a very narrow parabola (W = 128 / 50 = 2.56 columns) and valid columns at both
    // image edges only: every b leaves one of them far outside the parabola, so P(b) < 0
    let mut profile = vec![0.0; 128];
    profile[0] = 1.0;
    profile[127] = 1.0;
    let params = FitParams { valid_fraction: 0.2, width_divisor: 50.0 };
    let f = fit_parabola(&profile, params).unwrap();
    assert_eq!(f.a, 0.0);
    assert_eq!(f.b, 63.5);
    assert_eq!(f.residual, 2.0);
    assert_eq!(f.valid, 2);
}

#[test]
fn a_noise_free_parabola_is_recovered_to_1e_9() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..300 {
        let n: usize = rng.random_range(8..=256);
        let nf = n as f64;
        let params = if rng.random_bool(0.5) {
            FitParams::PAPER
        } else {
            FitParams {
                valid_fraction: rng.random_range(0.0..0.8),
                width_divisor: rng.random_range(0.8..4.0),
            }
        };
        let w = nf / params.width_divisor;
        let b = rng.random_range(0.0..nf - 1.0);
        let scale = rng.random_range(1.0..1e5);
        let profile: Vec<f64> = (0..n).map(|j| scale * (1.0 - ((j as f64 - b) / w).powi(2))).collect();
        let peak = profile.iter().copied().fold(f64::MIN, f64::max);
        let f = fit_parabola(&profile, params).unwrap();
        if f.valid < 3 {
            continue;
        }
        assert!((f.b - b).abs() < 1e-9, "n {n}, {params:?}: b {} vs {b}", f.b);
        assert!((f.a - scale / peak).abs() < 1e-9, "a {} vs {}", f.a, scale / peak);
        assert!(f.residual < 1e-20, "residual {}", f.residual);
    }
}

#[test]
fn a_mirrored_profile_gives_the_mirrored_vertex() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for k in 0..300 {
        let family = [Family::Bump, Family::RolledArc, Family::Zeros, Family::Narrow][k % 4];
        let (profile, params) = random_case(&mut rng, family);
        let mirrored: Vec<f64> = profile.iter().rev().copied().collect();
        let (f, g) = (fit_parabola(&profile, params).unwrap(), fit_parabola(&mirrored, params).unwrap());
        let nm1 = (profile.len() - 1) as f64;
        // A mirror-symmetric pair of optima is a tie, broken towards lower b on both sides.
        let tied = (f.residual - g.residual).abs() <= 1e-12 * f.residual.max(1e-300)
            && (f.b - (nm1 - g.b)).abs() > 1e-3
            && matches!(oracle(&profile, params), Oracle::Minimum { unique: false, .. });
        if !tied {
            assert!((f.b - (nm1 - g.b)).abs() < 1e-9, "#{k} {family:?}: b {} vs mirrored {}", f.b, nm1 - g.b);
            assert!((f.a - g.a).abs() < 1e-9);
        }
    }
}

#[test]
fn the_valid_set_is_exactly_the_strict_definition_at_its_threshold() {
    // GIVEN column sums placed on and around frac * peak, to the last bit, for many peaks and
    // fractions (the fit decides membership without dividing per column)
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for k in 0..2000 {
        let peak: f64 = match k % 4 {
            0 => rng.random_range(1.0..130_560.0f64).round(),
            1 => 10f64.powf(rng.random_range(-300.0..300.0)),
            2 => rng.random_range(1.0..1e6),
            _ => 10f64.powf(rng.random_range(-320.0..-300.0)), // subnormal territory
        };
        let frac = match k % 3 {
            0 => 0.2,
            1 => rng.random_range(0.0..0.99),
            _ => [0.0, 0.5, 0.25, 0.1, 0.3, 0.9][k % 6],
        };
        let base = frac * peak;
        let mut profile = vec![peak];
        for d in -4i64..=4 {
            let bits = base.to_bits() as i64 + d;
            if bits > 0 {
                profile.push(f64::from_bits(bits as u64));
            }
        }
        profile.push(peak * frac.next_up());
        profile.push(0.0);
        profile.push(-base);
        let params = FitParams { valid_fraction: frac, width_divisor: 1.25 };
        let Ok(f) = fit_parabola(&profile, params) else { panic!("peak {peak:e}") };
        // THEN |V| is the count of the definition, fl(I / A) > frac
        let expected = profile.iter().filter(|&&v| v / peak > frac).count();
        assert_eq!(f.valid, expected, "peak {peak:e}, frac {frac}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Whatever finite profile with a positive peak: a finite result inside the box whose
    /// residual is the objective at (a, b).
    #[test]
    fn every_result_is_finite_and_inside_the_box(
        profile in prop::collection::vec(
            prop_oneof![
                Just(0.0),
                -1e300..1e300f64,
                -10.0..10.0f64,
                (0.0..1.0f64).prop_map(|x| x * 1e-300),
            ],
            1..300,
        ),
        frac in 0.0..0.999f64,
        div in 0.1..100.0f64,
    ) {
        let params = FitParams { valid_fraction: frac, width_divisor: div };
        let peak = profile.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        match fit_parabola(&profile, params) {
            Err(e) => prop_assert!(e == Error::NoSignal && peak <= 0.0, "{e:?} with peak {peak}"),
            Ok(f) => {
                prop_assert!(f.a.is_finite() && f.a >= 0.0);
                prop_assert!(f.b >= 0.0 && f.b <= (profile.len() - 1) as f64);
                prop_assert!(f.residual.is_finite() && f.residual >= 0.0);
                let d = Data::new(&profile, params);
                prop_assert_eq!(f.valid, d.cols.len());
                prop_assert!((f.residual - d.objective_at(f.a, f.b)).abs() <= 1e-12 * d.syy.max(1e-300));
            }
        }
    }
}
