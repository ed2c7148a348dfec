//! Constrained parabola fit to the column profile, solved exactly (method.md §3, L1–L4).
//!
//! ```text
//! Ibar(j)    = I_c(j) / A_c,  A_c = max_j I_c(j)                                    (L1)
//! V          = { j : Ibar(j) > valid_fraction }   (strict)                          (L2)
//! f(u; a, b) = a (1 - ((u - b) / W)^2),  W = N / width_divisor                      (L3)
//! (a*, b*)   = argmin_{a >= 0, 0 <= b <= N-1} sum_{j in V} (Ibar(j) - f(j; a, b))^2 (L4)
//! ```
//!
//! # How (L4) is solved
//!
//! In centred, `W`-scaled coordinates `x_j = (j - (N-1)/2) / W` and `beta = (b - (N-1)/2) / W`
//! the box is `|beta| <= (N-1) / (2W)` (0.62 for the paper's values), and with
//! `g_j(beta) = 1 - (x_j - beta)^2`:
//!
//! - one pass over the profile accumulates eight moments over `V` (`sum 1, x, x^2, x^3, x^4`
//!   and `sum y, y x, y x^2`, with `y = Ibar`). They give the quadratic
//!   `P(beta) = sum y g` and the quartic `Q(beta) = sum g^2`;
//! - for fixed `beta` the best amplitude is `a = max(0, P / Q)`, and where `P > 0` the residual
//!   is `sum y^2 - P^2 / Q`. So `b*` maximises `phi = P^2 / Q`, taken as 0 where `P <= 0`
//!   (which keeps `phi` continuously differentiable);
//! - `phi' = P R / Q^2` with `R = 2 P' Q - P Q'`, a quartic (the `beta^5` terms cancel), so
//!   the interior maxima of `phi` are roots where `R` crosses from + to −;
//! - the real roots in the box are isolated by the derivative cascade: the root of `R'''`
//!   (linear) and the roots of `R''` (quadratic, cancellation-free closed form) cut the box
//!   into pieces on which the cubic `R'` is monotone and of one convexity, so a sign change
//!   on a piece holds exactly one root of `R'`; the roots of `R'` and `R''` then cut the box
//!   into pieces on which `R` is monotone and of one convexity;
//! - each bracketed root is refined by a fixed number of bisection steps (5, plus one per
//!   halving that brings the box down to unit width in `beta`, the scale on which `g` and
//!   hence `R` vary: 6 for the paper's values, at most 12 for `width_divisor <= 100`), then
//!   5 Newton steps from the Fourier end of the remaining bracket (where `R R'' > 0`: from
//!   there Newton converges monotonically, without leaving the bracket, and quadratically once
//!   the bracket is small against the curvature). A Newton step that would leave the bracket
//!   (rounding) or meets a zero derivative is replaced by a bisection step. On 66,000 random
//!   profiles of the oracle test's families, half of them with `width_divisor` log-uniform in
//!   0.1–100, 4 + 4 steps already reach the root of a reference run with 80 + 40 steps (to
//!   its rounding noise), while 3 + 4 and 4 + 3 do not; one more step of each is the margin;
//! - the candidates are both bounds, the roots of `R'` (insurance: a flat maximum at a
//!   near-double root of `R`, where Newton is slow and `b*` ill-conditioned anyway, keeps its
//!   objective to third order) and the down-crossings of `R`. The largest `P^2 / Q` wins;
//!   `a* = P / Q` there, and the residual is re-evaluated directly over `V` in a last pass
//!   rather than as `sum y^2 - P^2 / Q`, which cancels for good fits.
//!
//! The work is bounded, and its bound depends on `N` and the parameters only: three passes
//! over the profile (peak, moments, residual), at most 3 + 2 bracketed refinements of fixed
//! length, at most 7 candidate evaluations. No loop has a tolerance.
//!
//! # Defined results
//!
//! - empty profile: [`Error::EmptyFrame`];
//! - `valid_fraction` outside `[0, 1)`, or `width_divisor` such that `W` is not finite and
//!   positive: [`Error::InvalidParameter`];
//! - a non-finite entry, or a peak that is not positive: [`Error::NoSignal`];
//! - exactly one valid column `j0` (necessarily the peak column): `b = j0`, `a = 1`,
//!   `residual = 0`. Every `b` within `W` of `j0` fits exactly; the column itself is reported;
//! - no `b` in the box gives `P > 0` (only possible for parabolas narrower than the spread of
//!   the valid columns, large `width_divisor`): `a = 0` and every `b` is optimal; the tie rule
//!   then gives `b = (N-1)/2`, and `residual = sum_V Ibar^2`;
//! - tie rule: among candidates with exactly equal `P^2 / Q`, the one nearest the image centre
//!   wins, then the one with the lower `b`;
//! - every division is guarded (`Q > 0` before `P / Q`); everything returned is finite. Should
//!   an absurd `width_divisor` (far outside the configuration range `[0.1, 100]`) overflow the
//!   moments, the result is [`Error::NonFinite`].

use crate::config::ParamId;
use crate::error::{Error, Result};

/// Fit configuration (L2, L3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitParams {
    /// A column enters the fit when `I_c(j) / A_c > valid_fraction` (paper 0.2). In `[0, 1)`.
    pub valid_fraction: f64,
    /// `W = N / width_divisor` (paper 1.25). Positive.
    pub width_divisor: f64,
}

impl FitParams {
    /// The paper's values: `valid_fraction = 0.2`, `width_divisor = 1.25`.
    pub const PAPER: Self = Self { valid_fraction: 0.2, width_divisor: 1.25 };
}

/// Result of (L4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParabolaFit {
    /// Amplitude `a* >= 0` (normalised intensity units).
    pub a: f64,
    /// Vertex column `b*` in `[0, N-1]`.
    pub b: f64,
    /// Residual sum of squares at the optimum.
    pub residual: f64,
    /// Number of valid columns `|V|`.
    pub valid: usize,
}

/// Bisection steps per bracketed root, on top of those that bring the box to unit width.
const BISECTION_STEPS: usize = 5;

/// Newton steps per bracketed root, after the bisection steps.
const NEWTON_STEPS: usize = 5;

/// Fits (L4) to the column sums `profile` (`I_c(j)` at index `j`, not normalised).
///
/// The global minimum on the box, in bounded work; see the module documentation for the
/// method and for the result on every degenerate input.
///
/// # Errors
/// [`Error::EmptyFrame`] if `profile` is empty; [`Error::InvalidParameter`] if `params` is out
/// of range; [`Error::NoSignal`] if an entry is not finite or the peak is not positive;
/// [`Error::NonFinite`] if an absurd `width_divisor` overflows the arithmetic.
pub fn fit_parabola(profile: &[f64], params: FitParams) -> Result<ParabolaFit> {
    let last = profile.len().checked_sub(1).ok_or(Error::EmptyFrame)?;
    let frac = params.valid_fraction;
    if !(0.0..1.0).contains(&frac) {
        return Err(Error::InvalidParameter(ParamId::ImageValidFraction));
    }
    let w = profile.len() as f64 / params.width_divisor;
    let inv_w = 1.0 / w;
    if !(w > 0.0 && w.is_finite() && inv_w.is_finite()) {
        return Err(Error::InvalidParameter(ParamId::ImageWidthDivisor));
    }

    // (L1): the peak; one pass, also proving every entry finite.
    let (peak, finite) = peak_and_finiteness(profile);
    if !(finite && peak > 0.0) {
        return Err(Error::NoSignal);
    }

    let geometry = Geometry { last, w, inv_w };
    match Threshold::new(peak, frac) {
        Some(t) => fit_normalised(profile, t, geometry),
        None => fit_normalised(profile, Divide { peak, frac }, geometry),
    }
}

/// The image's columns in the scaled coordinates.
#[derive(Clone, Copy)]
struct Geometry {
    /// `N - 1`.
    last: usize,
    /// `W`, columns.
    w: f64,
    /// `1 / W`.
    inv_w: f64,
}

/// (L1)–(L4) once the peak is known; `norm` says which columns are valid and what their
/// `Ibar` is.
fn fit_normalised(profile: &[f64], norm: impl Normalise, g: Geometry) -> Result<ParabolaFit> {
    let nm1 = g.last as f64;
    let centre = 0.5 * nm1;
    let m = Moments::accumulate(profile, norm, centre, g.inv_w);
    if m.count == 1 {
        // The only valid column is the (first) peak column, where Ibar = 1.
        let j0 = profile.iter().position(|&v| v == norm.peak()).unwrap_or(0);
        return Ok(ParabolaFit { a: 1.0, b: j0 as f64, residual: 0.0, valid: 1 });
    }

    let search = Search::new(centre * g.inv_w);
    let (p, q) = (m.p(), m.q());
    let (beta, phi) = search.best_vertex(&p, &q);
    let (a, b) = if phi > 0.0 {
        let b = if beta <= search.lo {
            0.0
        } else if beta >= search.hi {
            nm1
        } else {
            (centre + g.w * beta).max(0.0).min(nm1)
        };
        let (pv, qv) = (horner(&p, beta), horner(&q, beta));
        (if pv > 0.0 && qv > 0.0 { pv / qv } else { 0.0 }, b)
    } else {
        (0.0, centre)
    };
    let residual = residual(profile, norm, a, b, g.inv_w);
    if !(a.is_finite() && b.is_finite() && residual.is_finite()) {
        return Err(Error::NonFinite);
    }
    Ok(ParabolaFit { a, b, residual, valid: m.count })
}

/// Membership in `V` (L2) and the normalised value `Ibar` (L1) of a column sum `v`.
trait Normalise: Copy {
    /// `v` is valid: `fl(v / A_c) > valid_fraction`, exactly.
    fn valid(self, v: f64) -> bool;
    /// `Ibar = v / A_c`, to within an ulp or two.
    fn ibar(self, v: f64) -> f64;
    /// `A_c`.
    fn peak(self) -> f64;
}

/// The fast path, free of divisions per column: `v` is valid exactly when `v >= t`, `t` being
/// the smallest double that passes the division test (the test is monotone in `v`, since
/// IEEE division rounds monotonically), and `Ibar = v * (1 / A_c)`.
#[derive(Clone, Copy)]
struct Threshold {
    t: f64,
    peak: f64,
    inv_peak: f64,
}

impl Threshold {
    /// `None` (and the exact division path instead) unless `valid_fraction * A_c` and
    /// `1 / A_c` are normal numbers: then the smallest passing double lies within
    /// [-1, +3] ulps of `fl(valid_fraction * A_c)`, which the six candidates cover, and the
    /// candidates themselves prove it (the first fails, the last passes).
    fn new(peak: f64, frac: f64) -> Option<Self> {
        let base = frac * peak;
        let inv_peak = 1.0 / peak;
        if !(base.is_normal() && inv_peak.is_normal()) {
            return None;
        }
        let passes = |v: f64| v / peak > frac;
        // Positive normal doubles are ordered like their bit patterns; `base` is below the
        // largest double by at least a factor 1 / 0.99... so the candidates stay finite.
        let candidates: [f64; 6] = core::array::from_fn(|i| f64::from_bits(base.to_bits() + i as u64 - 2));
        let [first, .., last] = candidates;
        if passes(first) || !passes(last) {
            return None;
        }
        let t = candidates.into_iter().find(|&v| passes(v))?;
        Some(Self { t, peak, inv_peak })
    }
}

impl Normalise for Threshold {
    #[inline(always)]
    fn valid(self, v: f64) -> bool {
        v >= self.t
    }
    #[inline(always)]
    fn ibar(self, v: f64) -> f64 {
        v * self.inv_peak
    }
    fn peak(self) -> f64 {
        self.peak
    }
}

/// The exact path for extreme magnitudes: one division per column.
#[derive(Clone, Copy)]
struct Divide {
    peak: f64,
    frac: f64,
}

impl Normalise for Divide {
    #[inline(always)]
    fn valid(self, v: f64) -> bool {
        v / self.peak > self.frac
    }
    #[inline(always)]
    fn ibar(self, v: f64) -> f64 {
        v / self.peak
    }
    fn peak(self) -> f64 {
        self.peak
    }
}

/// Moments of the valid set in the scaled coordinates (see the module documentation).
struct Moments {
    count: usize,
    n: f64,
    s1: f64,
    s2: f64,
    su2: f64,
    sux: f64,
    y0: f64,
    y1: f64,
    yu: f64,
}

/// The moments per lane, summed over the lanes at the end.
#[derive(Clone, Copy, Default)]
struct MomentLanes {
    n: L,
    s1: L,
    s2: L,
    s3: L,
    s4: L,
    y0: L,
    y1: L,
    y2: L,
}

impl MomentLanes {
    /// Adds the columns `j` with sums `v`: invalid ones contribute exact zeros, through a
    /// select, not a multiplication, so an infinite `Ibar` (tiny peak) cannot leak.
    #[inline(always)]
    fn add(&mut self, v: L, j: L, norm: impl Normalise, centre: f64, inv_w: f64) {
        let valid = v.map(|v| if norm.valid(v) { 1.0 } else { 0.0 });
        let y = v.zip(valid, |v, m| if m > 0.0 { norm.ibar(v) } else { 0.0 });
        let x = j.map(|j| (j - centre) * inv_w);
        let xm = x.zip(valid, |x, m| if m > 0.0 { x } else { 0.0 });
        let x2 = xm * x;
        let yx = y * x;
        self.n = self.n + valid;
        self.s1 = self.s1 + xm;
        self.s2 = self.s2 + x2;
        self.s3 = self.s3 + x2 * x;
        self.s4 = self.s4 + x2 * x2;
        self.y0 = self.y0 + y;
        self.y1 = self.y1 + yx;
        self.y2 = self.y2 + yx * x;
    }
}

impl Moments {
    /// One branch-free pass, [`LANES`] columns at a time (column `j` in lane `j % LANES`; the
    /// lanes are summed at the end).
    fn accumulate(profile: &[f64], norm: impl Normalise, centre: f64, inv_w: f64) -> Self {
        let mut acc = MomentLanes::default();
        let mut j = L::first_columns();
        let (chunks, rest) = profile.as_chunks::<LANES>();
        for &v in chunks {
            acc.add(L(v), j, norm, centre, inv_w);
            j = j + L::splat(LANES as f64);
        }
        if !rest.is_empty() {
            acc.add(padded(rest), j, norm, centre, inv_w);
        }
        let n = acc.n.sum();
        let [s1, s2, s3, s4, y0, y1, y2] =
            [acc.s1, acc.s2, acc.s3, acc.s4, acc.y0, acc.y1, acc.y2].map(L::sum);
        Self {
            // Exact: a sum of fewer than 2^53 ones.
            count: n as usize,
            n,
            s1,
            s2,
            // sum u^2 and sum u x with u = 1 - x^2.
            su2: n - 2.0 * s2 + s4,
            sux: s1 - s3,
            y0,
            y1,
            yu: y0 - y2,
        }
    }

    /// `P(beta) = sum y g`, coefficients from `beta^0` up (`g = u + 2 x beta - beta^2`).
    fn p(&self) -> [f64; 3] {
        [self.yu, 2.0 * self.y1, -self.y0]
    }

    /// `Q(beta) = sum g^2`, coefficients from `beta^0` up.
    fn q(&self) -> [f64; 5] {
        [self.su2, 4.0 * self.sux, 6.0 * self.s2 - 2.0 * self.n, -4.0 * self.s1, self.n]
    }
}

/// The search box `[lo, hi]` in `beta` and the bisection budget of every refinement in it.
#[derive(Clone, Copy)]
struct Search {
    lo: f64,
    hi: f64,
    /// [`BISECTION_STEPS`] plus the halvings that bring the box down to unit width. Depends on
    /// `N` and `width_divisor` only; never above 5 + 64.
    bisections: usize,
}

impl Search {
    fn new(hi: f64) -> Self {
        // ceil(log2(2 hi)) for 2 hi > 1, from the binary exponent: 2 hi = m 2^e, m in [1, 2).
        let span = 2.0 * hi;
        let halvings = if span > 1.0 {
            let bits = span.to_bits();
            let e = ((bits >> 52) & 0x7ff) as usize - 1023;
            e + usize::from(bits & ((1 << 52) - 1) != 0)
        } else {
            0
        };
        Self { lo: -hi, hi, bisections: BISECTION_STEPS + halvings.min(64) }
    }

    /// The `beta` in the box maximising `phi = P^2 / Q` (0 where `P <= 0`), and that `phi`.
    fn best_vertex(self, p: &[f64; 3], q: &[f64; 5]) -> (f64, f64) {
        let [p0, p1, p2] = *p;
        let [q0, q1, q2, q3, q4] = *q;
        // R = 2 P' Q - P Q'; its beta^5 coefficient, 4 p2 q4 - 4 p2 q4, is identically zero.
        let r = [
            2.0 * p1 * q0 - p0 * q1,
            p1 * q1 + 4.0 * p2 * q0 - 2.0 * p0 * q2,
            3.0 * (p2 * q1 - p0 * q3),
            2.0 * p2 * q2 - p1 * q3 - 4.0 * p0 * q4,
            p2 * q3 - 2.0 * p1 * q4,
        ];
        let [_, r1, r2, r3, r4] = r;
        let d1 = [r1, 2.0 * r2, 3.0 * r3, 4.0 * r4];

        // The roots of R''' and R'' cut the box where R' is monotone and of one convexity ...
        let mut d2_roots = Points::new();
        quadratic_roots([2.0 * r2, 6.0 * r3, 12.0 * r4], self, &mut d2_roots);
        let mut splits = Points::new();
        if r4 != 0.0 {
            splits.push_inside(-r3 / (4.0 * r4), self);
        }
        splits.extend(&d2_roots);
        splits.sort();
        let mut crit = Points::new();
        self.isolate(&d1, &splits, Crossing::Any, &mut crit);
        // ... and the roots of R' and R'' cut it where R is; its down-crossings are the maxima.
        let mut splits = Points::new();
        splits.extend(&crit);
        splits.extend(&d2_roots);
        splits.sort();
        let mut maxima = Points::new();
        self.isolate(&r, &splits, Crossing::Down, &mut maxima);

        let phi = |beta: f64| {
            let (pv, qv) = (horner(p, beta), horner(q, beta));
            if pv > 0.0 && qv > 0.0 { pv * pv / qv } else { 0.0 }
        };
        let mut best = (self.lo, phi(self.lo));
        for beta in core::iter::once(self.hi).chain(crit.iter()).chain(maxima.iter()) {
            let v = phi(beta);
            let (bb, bv) = best;
            // Tie rule: nearest the image centre (beta = 0), then the lower b.
            let nearer = beta.abs() < bb.abs() || (beta.abs() == bb.abs() && beta < bb);
            if v > bv || (v == bv && nearer) {
                best = (beta, v);
            }
        }
        best
    }

    /// The roots of `c` in the open box, given sorted `splits` in it between which `c` is
    /// monotone and of one convexity. An exact zero at a split point is reported as it is.
    fn isolate<const D: usize>(self, c: &[f64; D], splits: &Points, which: Crossing, out: &mut Points) {
        let mut l = self.lo;
        let mut fl = horner(c, l);
        for r in splits.iter().chain(core::iter::once(self.hi)) {
            let fr = horner(c, r);
            let down = fl > 0.0 && fr < 0.0;
            let up = fl < 0.0 && fr > 0.0;
            if down || (up && which == Crossing::Any) {
                out.push_inside(self.refine(c, (l, fl), (r, fr)), self);
            } else if fr == 0.0 && (which == Crossing::Any || fl > 0.0) {
                out.push_inside(r, self);
            }
            l = r;
            fl = fr;
        }
    }

    /// The root of `c` in `[l, r]`, where `fl = c(l)` and `fr = c(r)` have strictly opposite
    /// signs and `c` is monotone and of one convexity on `[l, r]`.
    fn refine<const D: usize>(self, c: &[f64; D], (l, fl): (f64, f64), (r, fr): (f64, f64)) -> f64 {
        // Invariant: the root lies in [lo, hi]; c(lo) has the sign of fl, c(hi) that of fr.
        let mut bracket = (l, r);
        let keep = |(lo, hi): (f64, f64), x: f64, f: f64| {
            if f == 0.0 {
                (x, x)
            } else if (f > 0.0) == (fl > 0.0) {
                (x, hi)
            } else {
                (lo, x)
            }
        };
        for _ in 0..self.bisections {
            let m = 0.5 * (bracket.0 + bracket.1);
            bracket = keep(bracket, m, horner(c, m));
        }
        // The Fourier end, where c and c'' have the same sign.
        let (_, _, curvature) = horner_dd(c, 0.5 * (bracket.0 + bracket.1));
        let mut x = if (curvature > 0.0) == (fr > 0.0) { bracket.1 } else { bracket.0 };
        for _ in 0..NEWTON_STEPS {
            let (f, d) = horner_d(c, x);
            bracket = keep(bracket, x, f);
            let newton = if d != 0.0 { x - f / d } else { f64::NAN };
            x = if newton >= bracket.0 && newton <= bracket.1 {
                newton
            } else {
                0.5 * (bracket.0 + bracket.1)
            };
        }
        x
    }
}

/// Which sign changes [`Search::isolate`] refines.
#[derive(Clone, Copy, PartialEq)]
enum Crossing {
    /// Both directions.
    Any,
    /// Only + to − (the maxima of `phi` when the polynomial is `R`).
    Down,
}

/// The real roots of `c0 + c1 t + c2 t^2` in the open box, in the cancellation-free form.
fn quadratic_roots([c0, c1, c2]: [f64; 3], search: Search, out: &mut Points) {
    if c2 == 0.0 {
        if c1 != 0.0 {
            out.push_inside(-c0 / c1, search);
        }
        return;
    }
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc.is_nan() || disc < 0.0 {
        return;
    }
    let s = libm::sqrt(disc);
    let q = -0.5 * (c1 + if c1 < 0.0 { -s } else { s });
    out.push_inside(q / c2, search);
    if q != 0.0 {
        out.push_inside(c0 / q, search);
    }
}

/// `c(x)`, coefficients from `x^0` up.
fn horner<const D: usize>(c: &[f64; D], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * x + k)
}

/// `(c(x), c'(x))`.
fn horner_d<const D: usize>(c: &[f64; D], x: f64) -> (f64, f64) {
    let (mut p, mut d) = (0.0, 0.0);
    for &k in c.iter().rev() {
        d = d * x + p;
        p = p * x + k;
    }
    (p, d)
}

/// `(c(x), c'(x), c''(x) / 2)`.
fn horner_dd<const D: usize>(c: &[f64; D], x: f64) -> (f64, f64, f64) {
    let (mut p, mut d, mut dd) = (0.0, 0.0, 0.0);
    for &k in c.iter().rev() {
        dd = dd * x + d;
        d = d * x + p;
        p = p * x + k;
    }
    (p, d, dd)
}

/// The objective of (L4) at `(a, b)`, summed directly over the valid columns.
fn residual(profile: &[f64], norm: impl Normalise, a: f64, b: f64, inv_w: f64) -> f64 {
    #[inline(always)]
    fn squares(v: L, j: L, norm: impl Normalise, a: f64, b: f64, inv_w: f64) -> L {
        v.zip(j, |v, j| {
            let t = (j - b) * inv_w;
            let e = norm.ibar(v) - a * (1.0 - t * t);
            if norm.valid(v) { e * e } else { 0.0 }
        })
    }
    let mut j = L::first_columns();
    let mut acc = L::splat(0.0);
    let (chunks, rest) = profile.as_chunks::<LANES>();
    for &v in chunks {
        acc = acc + squares(L(v), j, norm, a, b, inv_w);
        j = j + L::splat(LANES as f64);
    }
    if !rest.is_empty() {
        acc = acc + squares(padded(rest), j, norm, a, b, inv_w);
    }
    acc.sum()
}

/// The peak of `profile` and whether every entry is finite (`v * 0` is 0 exactly when `v` is
/// finite, and NaN otherwise), [`LANES`] columns at a time.
fn peak_and_finiteness(profile: &[f64]) -> (f64, bool) {
    let mut peak = L::splat(f64::NEG_INFINITY);
    let mut check = L::splat(0.0);
    let (chunks, rest) = profile.as_chunks::<LANES>();
    for &v in chunks {
        let v = L(v);
        peak = peak.zip(v, |p, v| if v > p { v } else { p });
        check = check + v.map(|v| v * 0.0);
    }
    let max = |p: f64, &v: &f64| if v > p { v } else { p };
    let peak = rest.iter().fold(peak.0.iter().fold(f64::NEG_INFINITY, max), max);
    let check = rest.iter().fold(check.sum(), |c, &v| c + v * 0.0);
    (peak, check == 0.0)
}

/// Columns per step of a pass over the profile, in independent lanes that the compiler
/// vectorises (four was fastest on x86-64 with SSE2: 2.0x over one lane for the moments).
const LANES: usize = 4;

/// The tail of the profile (fewer than [`LANES`] columns) padded with `-inf`, which is never
/// a valid column: its `Ibar` is `-inf` and fails `Ibar > valid_fraction`.
fn padded(rest: &[f64]) -> L {
    L(core::array::from_fn(|i| rest.get(i).copied().unwrap_or(f64::NEG_INFINITY)))
}

/// [`LANES`] `f64` lanes, for passes over the profile that the compiler can vectorise.
#[derive(Clone, Copy, Default)]
struct L([f64; LANES]);

impl L {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; LANES])
    }

    /// Column indices `0, 1, ..` of the first chunk.
    #[inline(always)]
    fn first_columns() -> Self {
        Self(core::array::from_fn(|i| i as f64))
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self(self.0.map(f))
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = self.0;
        for (a, b) in r.iter_mut().zip(o.0) {
            *a = f(*a, b);
        }
        Self(r)
    }

    /// The lanes summed in order.
    #[inline(always)]
    fn sum(self) -> f64 {
        self.0.iter().fold(0.0, |s, &x| s + x)
    }
}

impl core::ops::Add for L {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.zip(o, |a, b| a + b)
    }
}

impl core::ops::Sub for L {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.zip(o, |a, b| a - b)
    }
}

impl core::ops::Mul for L {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.zip(o, |a, b| a * b)
    }
}

/// At most 8 points (one per piece of the box: the cascade never needs more than 6), without
/// allocation.
struct Points(heapless::Vec<f64, 8>);

impl Points {
    fn new() -> Self {
        Self(heapless::Vec::new())
    }

    /// Keeps `t` if it lies strictly inside the box (a NaN never does).
    fn push_inside(&mut self, t: f64, search: Search) {
        if t > search.lo && t < search.hi {
            let _ = self.0.push(t);
        }
    }

    fn extend(&mut self, other: &Self) {
        for t in other.iter() {
            let _ = self.0.push(t);
        }
    }

    fn sort(&mut self) {
        self.0.sort_unstable_by(f64::total_cmp);
    }

    fn iter(&self) -> impl Iterator<Item = f64> + '_ {
        self.0.iter().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A root refined with the fixed budget equals the root bisected to the last bit.
    #[test]
    fn the_fixed_budget_refinement_reaches_the_bisected_root() {
        // Quartics with all derivatives of one sign on the piece: Newton's slowest case.
        for (c, l, r, hi) in [
            ([-1.0, 0.0, 0.0, 0.0, 1.0], 0.3, 1.2, 1.2),
            ([-0.5, 1.0, 3.0, 3.0, 1.0], -0.2, 0.6, 0.62),
            ([-5.14, -11.7, -9.41, -3.39, -0.453], -1.65, 2.47, 2.475),
        ] {
            let search = Search::new(hi);
            let (fl, fr) = (horner(&c, l), horner(&c, r));
            assert!(fl * fr < 0.0);
            let x = search.refine(&c, (l, fl), (r, fr));
            let (mut a, mut b) = (l, r);
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if (horner(&c, m) > 0.0) == (fl > 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            assert!((x - a).abs() <= 4.0 * f64::EPSILON * a.abs().max(1.0), "{x} vs {a}");
        }
    }
}
