//! Measurement processing (section IV.A): velocity from the sampled position through
//! v = s·ω0²/(s + ω0)² · x (a double pole at −ω0, ω0 = 40 rad/s in the paper), and
//! x3 = p·V(x1) (eq. 15).
//!
//! Discretisation: exact zero-order hold (matrix exponential of the 2×2 state space,
//! closed form for the double pole). States q1 (filtered position) and q2 = q1'
//! (velocity estimate): q1' = q2, q2' = ω0²·(x − q1) − 2ω0·q2. With e = q1 − x and x
//! held over the sample, e(t+Ts) = Φ11·e + Φ12·q2, q2(t+Ts) = Φ21·e + Φ22·q2 where
//! Φ = e^(−ω0·Ts)·[[1 + ω0·Ts, Ts], [−ω0²·Ts, 1 − ω0·Ts]].
//! Each step propagates the filter over one period with the newest sample as the held
//! input and returns the new q2, so the estimate uses x_k without an extra sample delay.

use crate::model::volume;
use crate::params::Params;
use crate::real::Real;

/// Discrete ZOH velocity filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityFilter<R = f64> {
    phi: [R; 4],
    /// Filtered position q1 [m].
    pub x: R,
    /// Velocity estimate q2 [m/s].
    pub v: R,
    /// False until the first sample (which initialises the filter at rest).
    pub ready: bool,
}

impl<R: Real> VelocityFilter<R> {
    /// Filter with double pole at −`w0` [rad/s], sample period `ts` [s].
    /// Φ is computed in f64 and rounded to `R` (the constructor is not the hot path).
    pub fn new(w0: f64, ts: f64) -> VelocityFilter<R> {
        let e = libm::exp(-w0 * ts);
        let phi = [e * (1.0 + w0 * ts), e * ts, -e * w0 * w0 * ts, e * (1.0 - w0 * ts)];
        VelocityFilter {
            phi: phi.map(R::of),
            x: R::ZERO,
            v: R::ZERO,
            ready: false,
        }
    }

    /// Reinitialise: the next sample starts the filter at rest at that position.
    pub fn reset(&mut self) {
        self.ready = false;
        self.x = R::ZERO;
        self.v = R::ZERO;
    }

    /// Feed one position sample [m]; returns the velocity estimate [m/s]. The first sample
    /// after `new`/`reset` sets the filter at rest at the measured position (no start-up
    /// transient) and returns 0.
    pub fn update(&mut self, x: R) -> R {
        if !self.ready {
            self.x = x;
            self.v = R::ZERO;
            self.ready = true;
            return R::ZERO;
        }
        let [p11, p12, p21, p22] = self.phi;
        let e = self.x - x;
        let e_next = p11 * e + p12 * self.v;
        let v_next = p21 * e + p22 * self.v;
        self.x = x + e_next;
        self.v = v_next;
        self.v
    }
}

/// Accumulated air x3 = p·V(x1) [J] from measured pressure [Pa] and position [m] (eq. 15).
pub fn x3_from_measurement<R: Real>(p: &Params<R>, position: R, pressure: R) -> R {
    pressure * volume(p, position)
}

/// Forgetting of [`X3Track`]: each older sample weighs 15/16 of the next (a memory of
/// about 16 samples, 16 ms at 1 kHz).
pub const X3_TRACK_FORGET: f64 = 0.9375;
/// Samples [`X3Track`] needs before its fit replaces the raw sample (a line through 2
/// points is no better than the newest point).
pub const X3_TRACK_MIN: u32 = 3;

/// Open-valve x3 tracker (issue 8, `Config::x3_track`): the value at the newest sample of
/// a straight line fitted by exponentially weighted least squares to the measured x3 of
/// the current valve opening. Why a line: with one valve open the air flows at a nearly
/// constant rate (choked, or slowly varying with p) so x3 is nearly linear over 16 ms,
/// while one sample carries 1 kPa of pressure noise, 0.35 J of x3 at 16 mm, as much as
/// the 0.3 J boundary layer the closing decision is taken on. The fit's value at the
/// newest sample has about a quarter of that variance after 16 samples and about 1/12 in
/// the steady state of the forgetting; its bias is the curvature of x3 over that memory
/// (the flow changes with p over hundreds of ms).
///
/// Weighted sums over the samples k = 0 (newest), 1, 2, ... with weights λ^k and time
/// t = −k: S0 = Σw, S1 = Σw·t, S2 = Σw·t², Sy = Σw·y, Sty = Σw·t·y, with y = x3 − y0
/// relative to the opening's first sample y0 (f32: with the 16-sample memory S0 ≤ 16,
/// S1 ≥ −240, S2 ≤ 7440, det = S0·S2 − S1² ≈ 61 000 without cancellation; y stays within
/// the opening's change of x3). Each sample moves the old ones one period back, from the
/// old sums: S1' = S1 − S0, S2' = S2 − 2·S1 + S0, Sty' = Sty − Sy (S0, Sy unchanged),
/// weighs them by λ and adds the new sample at t = 0; the fitted value at t = 0 is
/// (S2·Sy − S1·Sty)/(S0·S2 − S1²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct X3Track<R = f64> {
    /// S0, S1, S2, Sy, Sty (see the type's doc).
    pub s: [R; 5],
    /// First sample of the opening [J] (the origin of y).
    pub y0: R,
    /// Samples in the fit (saturating).
    pub n: u32,
}

impl<R: Real> X3Track<R> {
    /// Forget the opening (the next sample starts a new fit).
    pub fn reset(&mut self) {
        *self = X3Track { s: [R::ZERO; 5], y0: R::ZERO, n: 0 };
    }

    /// Add a measured x3 [J] (finite); returns the fitted x3 at this sample, or the sample
    /// itself until [`X3_TRACK_MIN`] samples are in (or if the fit is degenerate).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn update(&mut self, x3: R) -> R {
        if self.n == 0 {
            self.y0 = x3;
        }
        let lam = R::of(X3_TRACK_FORGET);
        let [s0, s1, s2, sy, sty] = self.s;
        let y = x3 - self.y0;
        // Shift the old samples one period back (t -> t - 1), forget, add the new at t = 0.
        let n1 = s1 - s0;
        let n2 = s2 - (s1 + s1) + s0;
        let nty = sty - sy;
        self.s = [lam * s0 + R::ONE, lam * n1, lam * n2, lam * sy + y, lam * nty];
        self.n = self.n.saturating_add(1);
        let [s0, s1, s2, sy, sty] = self.s;
        let det = s0 * s2 - s1 * s1;
        let fit = (s2 * sy - s1 * sty) / det + self.y0;
        // det > 0 from 2 distinct samples on; `!(det > 0)` also catches NaN.
        if self.n < X3_TRACK_MIN || !(det > R::ZERO) || !fit.is_finite() {
            x3
        } else {
            fit
        }
    }
}
