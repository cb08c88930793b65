//! Online estimation of the clutch load characteristic, from position and
//! pressure at rest.
//!
//! At rest (x2 = 0, x2' = 0) eq. 2 gives fl(x1) = A·(p − P0) exactly, whatever the
//! load really is (the paper's eq. 16 identification, done online). The estimate is the
//! nominal curve plus a piecewise-linear correction over the stroke:
//!
//! fl_est(x) = fl_nominal(x) + Σ_i c_i·hat_i(x),
//!
//! with [`KNOTS`] knots evenly spaced on [0, stroke] (every 2.083 mm for 25 mm) and
//! hat-function weights (linear interpolation between the two knots around x; constant
//! beyond the ends). A clutch is learnt where it is used: one update touches only the two
//! knots around the rest position.
//!
//! Update (normalised LMS on the two active knots): residual r = A·(p − P0) − fl_nom(x),
//! prediction c(x) = h_i·c_i + h_j·c_j, error e = r − c(x), c_k += g·h_k·e/(h_i² + h_j²),
//! so that c(x) moves by g·e per sample (a first-order filter with time constant Ts/g on
//! the measured residual; with g = 0.05 the 1 kPa pressure noise leaves about 2 N of
//! estimate noise). Each c_k is clamped to ±`bound` after every update, so the
//! estimate stays within physical limits whatever the sensors say. The controller decides
//! *when* data are informative ([`RestDetector`]); this module only does the arithmetic.
//!
//! The derivative and the antiderivative of the estimate (needed by a(z) and V2) are
//! exact for the piecewise-linear correction: its slope is constant on a segment, its
//! integral is a sum of trapezoids.

use crate::model::{self, fl_integral};
use crate::params::Params;
use crate::real::Real;

/// Number of knots of the correction curve over [0, stroke].
pub const KNOTS: usize = 13;

/// Number of basis functions of the parametric correction.
pub const BASIS: usize = 3;

/// The two exponential basis functions' rates lie this far either side of the nominal Ll
/// (relative): the ±30 % load-model error the adaptive controller is built for.
const BASIS_SPREAD: f64 = 0.3;

/// Rates of the two exponential basis functions, relative to the nominal Ll.
const BASIS_RATES: [f64; 2] = [1.0 - BASIS_SPREAD, 1.0 + BASIS_SPREAD];

/// Ridge of the parametric fit [samples]: the prior weight toward θ = 0 (the nominal
/// curve) in every direction. Keeps the 3x3 system solvable from data at a single position
/// (the minimum-norm fit then). Small, because above 6 mm the two exponentials differ
/// little and a larger ridge biases the fit even at the data, and the spread over plant seeds
/// held fewer holds with a larger one (docs/experiments/adaptive-mechanisms.md).
const RIDGE: f64 = 0.03;

/// Piecewise-linear load correction c_i [N] at the knots x_i = stroke·i/(KNOTS−1).
/// Starts at (and [`LoadEstimate::reset`]s to) zero: the nominal curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadEstimate<R = f64> {
    /// Corrections at the knots [N].
    pub c: [R; KNOTS],
    /// Parametric correction weights θ [N] on [`basis`] (solved from `info` and `rhs` by
    /// [`LoadEstimate::fit`]).
    pub theta: [R; BASIS],
    /// Parametric fit: information matrix Σ w·φφ' (upper triangle 00 01 02 11 12 22).
    pub info: [R; 6],
    /// Parametric fit: right-hand side Σ w·φ·(force − fl_nom) [N].
    pub rhs: [R; BASIS],
}

impl<R: Real> Default for LoadEstimate<R> {
    fn default() -> Self {
        LoadEstimate { c: [R::ZERO; KNOTS], theta: [R::ZERO; BASIS], info: [R::ZERO; 6], rhs: [R::ZERO; BASIS] }
    }
}

/// Basis of the parametric correction at x (clamped to [0, stroke]): 1 − e^(−0.7·Ll·x),
/// 1 − e^(−1.3·Ll·x), x/stroke, with the nominal Ll. Why these: the error of the nominal
/// curve for Kl, Ll, Ml each within ±30 % is a smooth function of the whole stroke that
/// these three span to within 20 N (least squares over 4-25 mm, corners of the box), so
/// data at a few rest positions and sweeps determine it everywhere.
pub fn basis<R: Real>(p: &Params<R>, x: R) -> [R; BASIS] {
    At::new(x).basis(p)
}

/// x clamped to [0, stroke] (NaN to 0).
fn clamp_stroke<R: Real>(p: &Params<R>, x: R) -> R {
    if x > R::ZERO { if x < p.stroke { x } else { p.stroke } } else { R::ZERO }
}

/// A position and, computed on first use, what the estimate's functions need there: the two
/// basis exponentials e^(−0.7·Ll·xc), e^(−1.3·Ll·xc) (xc: x clamped to the stroke) and the
/// load curve's e^(−Ll·x). The functions at one position share them: the step evaluates each
/// once per position and sample instead of once per call (the M4F's step cost).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct At<R> {
    /// The position [m].
    pub x: R,
    basis_e: Option<[R; 2]>,
    load_e: Option<R>,
    segment: Option<(usize, R)>,
}

impl<R: Real> At<R> {
    /// Nothing computed yet.
    pub fn new(x: R) -> At<R> {
        At { x, basis_e: None, load_e: None, segment: None }
    }

    fn basis_e(&mut self, p: &Params<R>) -> [R; 2] {
        if let Some(e) = self.basis_e {
            return e;
        }
        // e^(−(1 ∓ spread)·Ll·xc) = e^(−Ll·xc)·e^(±spread·Ll·xc): one exponential more than
        // the load curve's (which the step needs at the same position anyway; one software
        // exp less per position on the M4F).
        let xc = clamp_stroke(p, self.x);
        let e = if xc == self.x { self.load_e(p) } else { model::exp_load(p, xc) };
        let q = (-(R::of(BASIS_SPREAD) * p.Ll) * xc).exp();
        let v = [e / q, e * q];
        self.basis_e = Some(v);
        v
    }

    /// [`basis`] at x.
    pub fn basis(&mut self, p: &Params<R>) -> [R; BASIS] {
        let [ea, eb] = self.basis_e(p);
        [R::ONE - ea, R::ONE - eb, clamp_stroke(p, self.x) / p.stroke]
    }

    /// The basis' derivative at x inside the stroke.
    fn basis_slope(&mut self, p: &Params<R>) -> [R; BASIS] {
        let [a, b] = BASIS_RATES.map(|k| R::of(k) * p.Ll);
        let [ea, eb] = self.basis_e(p);
        [a * ea, b * eb, R::ONE / p.stroke]
    }

    /// e^(−Ll·x) ([`model::exp_load`]).
    pub fn load_e(&mut self, p: &Params<R>) -> R {
        let x = self.x;
        *self.load_e.get_or_insert_with(|| model::exp_load(p, x))
    }

    /// The knot segment of x ([`segment`]).
    fn segment(&mut self, p: &Params<R>) -> (usize, R) {
        let x = self.x;
        *self.segment.get_or_insert_with(|| segment(p, x))
    }

    /// The nominal fl(x) ([`model::fl`]).
    pub fn fl_nominal(&mut self, p: &Params<R>) -> R {
        let e = self.load_e(p);
        model::fl_e(p, self.x, e)
    }

    /// The nominal fl'(x) ([`model::fl_prime`]).
    pub fn fl_prime_nominal(&mut self, p: &Params<R>) -> R {
        p.Kl * p.Ll * self.load_e(p) - p.Ml
    }
}

fn dot<R: Real>(a: &[R; BASIS], b: &[R; BASIS]) -> R {
    a.iter().zip(b.iter()).fold(R::ZERO, |s, (x, y)| s + *x * *y)
}

/// Solve (M + ridge·I)·θ = r for the symmetric 3x3 M (upper triangle 00 01 02 11 12 22) by
/// nalgebra's U·D·Uᵀ factorisation ([`Real::spd_solve3`]); None if it is not positive definite (or not finite).
fn solve3<R: Real>(m: &[R; 6], r: &[R; BASIS], ridge: R) -> Option<[R; BASIS]> {
    let [m00, m01, m02, m11, m12, m22] = *m;
    let a = [[m00 + ridge, m01, m02], [m01, m11 + ridge, m12], [m02, m12, m22 + ridge]];
    let t = R::spd_solve3(a, *r)?;
    if t.iter().all(|v| v.is_finite()) {
        Some(t)
    } else {
        None
    }
}

/// Segment index i (knots i, i+1) and fraction t ∈ [0, 1] of x, x clamped to [0, stroke].
/// NaN maps to (0, 0).
fn segment<R: Real>(p: &Params<R>, x: R) -> (usize, R) {
    let n = R::of_u32((KNOTS - 1) as u32);
    let u = x / p.stroke * n;
    // NaN fails both comparisons and ends at 0.
    let u = if u > R::ZERO { if u < n { u } else { n } } else { R::ZERO };
    let i = u.floor().to_usize();
    let i = if i >= KNOTS - 1 { KNOTS - 2 } else { i };
    (i, u - R::of_u32(i as u32))
}

impl<R: Real> LoadEstimate<R> {
    /// Knot spacing [m].
    pub fn spacing(p: &Params<R>) -> R {
        p.stroke / R::of_u32((KNOTS - 1) as u32)
    }

    fn knot(&self, i: usize) -> R {
        self.c.get(i).copied().unwrap_or(R::ZERO)
    }

    /// Back to the nominal curve (all corrections zero, fit forgotten).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Correction θ·φ(x) + Σ c_i·hat_i(x) [N] (constant beyond the ends of the stroke).
    pub fn correction(&self, p: &Params<R>, x: R) -> R {
        self.correction_at(p, &mut At::new(x))
    }

    /// [`LoadEstimate::correction`] at `at`.
    pub fn correction_at(&self, p: &Params<R>, at: &mut At<R>) -> R {
        let (i, t) = at.segment(p);
        let a = self.knot(i);
        let b = self.knot(i + 1);
        self.parametric_at(p, at) + (a + (b - a) * t)
    }

    /// Parametric part θ·φ(x) of the correction [N]. Zero without evaluating the basis while
    /// θ = 0 (fit off or not yet learnt): saves two exp, and an absurd Ll that overflows the
    /// basis cannot turn an unused fit into NaN. (Same bits: 0·φ summed is +0.)
    pub fn parametric_at(&self, p: &Params<R>, at: &mut At<R>) -> R {
        if self.theta.iter().all(|t| *t == R::ZERO) {
            return R::ZERO;
        }
        dot(&self.theta, &at.basis(p))
    }

    /// Slope of the correction [N/m] (0 beyond the ends of the stroke).
    pub fn correction_slope_at(&self, p: &Params<R>, at: &mut At<R>) -> R {
        let x = at.x;
        if !(x > R::ZERO && x < p.stroke) {
            return R::ZERO;
        }
        let (i, _) = at.segment(p);
        dot(&self.theta, &at.basis_slope(p)) + (self.knot(i + 1) - self.knot(i)) / Self::spacing(p)
    }

    /// ∫₀^x correction [J] (x < 0 and x > stroke extend the end values).
    pub fn correction_integral_at(&self, p: &Params<R>, at: &mut At<R>) -> R {
        let x = at.x;
        let h = Self::spacing(p);
        let below = if x < R::ZERO { self.knot(0) * x } else { R::ZERO };
        let beyond = if x > p.stroke { self.knot(KNOTS - 1) * (x - p.stroke) } else { R::ZERO };
        let (i, t) = at.segment(p);
        let mut sum = R::ZERO;
        for (j, pair) in self.c.windows(2).enumerate() {
            if j >= i {
                break;
            }
            if let [a, b] = pair {
                sum += R::of(0.5) * h * (*a + *b);
            }
        }
        let a = self.knot(i);
        let b = self.knot(i + 1);
        // Parametric part: ∫₀^xc φ exactly, extended linearly with φ(xc) beyond the stroke.
        let xc = clamp_stroke(p, x);
        let [ka, kb] = BASIS_RATES.map(|k| R::of(k) * p.Ll);
        let phi = at.basis(p);
        let [pa, pb, _] = phi;
        let iphi = [xc - pa / ka, xc - pb / kb, R::of(0.5) * xc * xc / p.stroke];
        let param = dot(&self.theta, &iphi) + dot(&self.theta, &phi) * (x - xc);
        sum + h * (a * t + R::of(0.5) * (b - a) * t * t) + below + beyond + param
    }

    /// One weighted least-squares update of the parametric correction with the load value
    /// `force` [N] at x [m]: info and rhs are multiplied by `forget` (in (0, 1]) and the
    /// sample added with `weight`; θ is re-solved (a ridge prior of 0.03 samples toward the
    /// nominal) and each θ_k clamped to ±bound. The fit is to force − fl_nom(x), the knots excluded (they
    /// take the residual by [`LoadEstimate::update`]). Non-finite inputs, x outside the
    /// stroke or a singular system leave θ unchanged.
    // max/min instead of f64::clamp (clamp asserts min <= max: a panic path).
    #[allow(clippy::manual_clamp)]
    pub fn fit_at(&mut self, p: &Params<R>, at: &mut At<R>, force: R, weight: R, forget: R, bound: R) {
        let x = at.x;
        let r = force - at.fl_nominal(p);
        if !(x >= R::ZERO && x <= p.stroke && r.is_finite() && weight.is_finite() && forget.is_finite()) {
            return;
        }
        let [f0, f1, f2] = at.basis(p);
        let outer = [f0 * f0, f0 * f1, f0 * f2, f1 * f1, f1 * f2, f2 * f2];
        for (m, o) in self.info.iter_mut().zip(outer.iter()) {
            *m = forget * *m + weight * *o;
        }
        for (b, f) in self.rhs.iter_mut().zip([f0, f1, f2].iter()) {
            *b = forget * *b + weight * *f * r;
        }
        let bound = if bound.is_finite() { bound.max(R::ZERO) } else { R::ZERO };
        if let Some(t) = solve3(&self.info, &self.rhs, R::of(RIDGE)) {
            self.theta = t.map(|v| v.max(-bound).min(bound));
        }
    }

    /// Estimated load fl_nom(x) + correction(x) [N].
    pub fn fl(&self, p: &Params<R>, x: R) -> R {
        self.fl_at(p, &mut At::new(x))
    }

    /// [`LoadEstimate::fl`] at `at`.
    pub fn fl_at(&self, p: &Params<R>, at: &mut At<R>) -> R {
        at.fl_nominal(p) + self.correction_at(p, at)
    }

    /// Derivative of the estimated load [N/m].
    pub fn fl_prime_at(&self, p: &Params<R>, at: &mut At<R>) -> R {
        at.fl_prime_nominal(p) + self.correction_slope_at(p, at)
    }

    /// Antiderivative of the estimated load [J] (nominal F plus ∫₀^x correction).
    pub fn fl_integral(&self, p: &Params<R>, x: R) -> R {
        fl_integral(p, x) + self.correction_integral_at(p, &mut At::new(x))
    }

    /// One NLMS update toward the load value `force` [N] at position x [m] (at rest: the
    /// measured static force A·(p − P0)). Only the two knots around x move; each knot is
    /// clamped to ±bound. Returns the error force − fl_est(x) before the update (0 if
    /// nothing was done). Non-finite inputs or x outside the stroke leave the estimate
    /// unchanged.
    // max/min instead of f64::clamp (clamp asserts min <= max: a panic path).
    #[allow(clippy::manual_clamp)]
    pub fn update_at(&mut self, p: &Params<R>, at: &mut At<R>, force: R, gain: R, bound: R) -> R {
        let x = at.x;
        if !(x >= R::ZERO && x <= p.stroke && force.is_finite() && gain.is_finite()) {
            return R::ZERO;
        }
        let (i, t) = at.segment(p);
        let (hi, hj) = (R::ONE - t, t);
        let e = force - at.fl_nominal(p) - self.correction_at(p, at);
        if !e.is_finite() {
            return R::ZERO;
        }
        let norm = hi * hi + hj * hj; // >= 0.5
        let step = gain * e / norm;
        let bound = if bound.is_finite() { bound.max(R::ZERO) } else { R::ZERO };
        if let Some(ci) = self.c.get_mut(i) {
            *ci = (*ci + step * hi).max(-bound).min(bound);
        }
        if let Some(cj) = self.c.get_mut(i + 1) {
            *cj = (*cj + step * hj).max(-bound).min(bound);
        }
        e
    }

    /// [`LoadEstimate::parametric_at`] at x.
    pub fn parametric(&self, p: &Params<R>, x: R) -> R {
        self.parametric_at(p, &mut At::new(x))
    }

    /// [`LoadEstimate::correction_slope_at`] at x.
    pub fn correction_slope(&self, p: &Params<R>, x: R) -> R {
        self.correction_slope_at(p, &mut At::new(x))
    }

    /// [`LoadEstimate::correction_integral_at`] at x.
    pub fn correction_integral(&self, p: &Params<R>, x: R) -> R {
        self.correction_integral_at(p, &mut At::new(x))
    }

    /// [`LoadEstimate::fit_at`] at x.
    pub fn fit(&mut self, p: &Params<R>, x: R, force: R, weight: R, forget: R, bound: R) {
        self.fit_at(p, &mut At::new(x), force, weight, forget, bound)
    }

    /// [`LoadEstimate::fl_prime_at`] at x.
    pub fn fl_prime(&self, p: &Params<R>, x: R) -> R {
        self.fl_prime_at(p, &mut At::new(x))
    }

    /// [`LoadEstimate::update_at`] at x.
    pub fn update(&mut self, p: &Params<R>, x: R, force: R, gain: R, bound: R) -> R {
        self.update_at(p, &mut At::new(x), force, gain, bound)
    }
}
