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

use crate::real::Real;

/// Discrete ZOH velocity filter: its transition matrix Φ (the configuration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityFilter<R = f64> {
    phi: [R; 4],
}

/// The filter's state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VelocityState<R = f64> {
    /// Filtered position q1 [m].
    pub x: R,
    /// Velocity estimate q2 [m/s].
    pub v: R,
    /// False until the first sample (which initialises the filter at rest).
    pub ready: bool,
}

impl<R: Real> VelocityState<R> {
    /// Reinitialise: the next sample starts the filter at rest at that position.
    pub fn reset(&mut self) {
        *self = VelocityState { x: R::ZERO, v: R::ZERO, ready: false };
    }
}

impl<R: Real> VelocityFilter<R> {
    /// Filter with double pole at −`w0` [rad/s], sample period `ts` [s].
    /// Φ is computed in f64 and rounded to `R` (the constructor is not the hot path).
    pub fn new(w0: f64, ts: f64) -> VelocityFilter<R> {
        let e = libm::exp(-w0 * ts);
        let phi = [e * (1.0 + w0 * ts), e * ts, -e * w0 * w0 * ts, e * (1.0 - w0 * ts)];
        VelocityFilter { phi: phi.map(R::of) }
    }

    /// Feed one position sample [m]; returns the velocity estimate [m/s]. The first sample
    /// after a reset sets the filter at rest at the measured position (no start-up
    /// transient) and returns 0.
    pub fn update(&self, s: &mut VelocityState<R>, x: R) -> R {
        if !s.ready {
            *s = VelocityState { x, v: R::ZERO, ready: true };
            return R::ZERO;
        }
        let [p11, p12, p21, p22] = self.phi;
        let e = s.x - x;
        let e_next = p11 * e + p12 * s.v;
        let v_next = p21 * e + p22 * s.v;
        s.x = x + e_next;
        s.v = v_next;
        s.v
    }
}
