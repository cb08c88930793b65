//! PWM + PID baseline ([`crate::Law::PwmPid`]): the common industrial approach for
//! on/off valves, with the same valves and sampling as the switched laws, for comparison.
//!
//! Every PWM period (`pwm_period`, a whole number of samples N) the duty
//! u = kp·e + ki·∫e − kd·v̂ ∈ [−1, 1] is computed from the position error e = x1* − x1 and
//! the filtered velocity v̂ (derivative on the measurement, no derivative kick). Positive u
//! opens the supply valve, negative u the exhaust valve (scaled by `pid_exhaust_scale`:
//! venting through the exhaust orifice is about 2 to 3 times slower than filling), for
//! round(|u|·N) samples at the start of the period; the valves are closed for the rest
//! of it. Inside the dead band |e| ≤ `pid_deadband` the duty is zero and the integrator
//! holds. Anti-windup: the integrator only integrates while the duty is not saturated,
//! and is clamped to ±`pid_i_max` (in duty units). No feed-forward: the chamber is an
//! integrator (closed valves hold any position), so a zero duty holds the piston.

use crate::real::Real;

/// PWM/PID state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PwmPid<R = f64> {
    /// Sample index inside the current PWM period.
    pub phase: u32,
    /// Samples of the current period with a valve open.
    pub on: u32,
    /// Direction of the current period: 1 supply, −1 exhaust, 0 none.
    pub dir: i32,
    /// Integrator state ki·∫e, in duty units [-].
    pub integral: R,
}

/// Gains and timing of the baseline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PwmGains<R = f64> {
    /// Samples per PWM period (≥ 1).
    pub period: u32,
    /// Sample period [s].
    pub ts: R,
    /// Proportional gain [1/m] (duty per metre of error).
    pub kp: R,
    /// Integral gain [1/(m·s)].
    pub ki: R,
    /// Derivative gain [s/m] (duty per m/s of velocity).
    pub kd: R,
    /// Dead band on |e| [m].
    pub deadband: R,
    /// Extra gain on exhaust duties [-].
    pub exhaust_scale: R,
    /// Integrator bound [-] (duty units).
    pub i_max: R,
}

impl<R: Real> PwmPid<R> {
    /// Flow demand for this sample: +1 supply, −1 exhaust, 0 closed.
    // max/min instead of f64::clamp (clamp asserts min <= max: a panic path).
    #[allow(clippy::manual_clamp)]
    pub fn step(&mut self, g: &PwmGains<R>, e: R, v: R) -> i32 {
        let n = g.period.max(1);
        if self.phase >= n {
            self.phase = 0;
        }
        if self.phase == 0 {
            let (u, dir) = if e.abs() <= g.deadband || !e.is_finite() {
                (R::ZERO, 0)
            } else {
                let raw = g.kp * e + self.integral - g.kd * v;
                let raw = if raw < R::ZERO { raw * g.exhaust_scale } else { raw };
                let u = raw.max(-R::ONE).min(R::ONE);
                // Conditional integration (anti-windup): only while not saturated.
                if u == raw {
                    let period_s = R::of_u32(n) * g.ts;
                    self.integral =
                        (self.integral + g.ki * e * period_s).max(-g.i_max).min(g.i_max);
                }
                (u, if u > R::ZERO { 1 } else if u < R::ZERO { -1 } else { 0 })
            };
            let on = (u.abs() * R::of_u32(n)).round();
            self.on = if on >= R::of_u32(n) { n } else if on > R::ZERO { on.to_u32() } else { 0 };
            self.dir = dir;
            if !self.integral.is_finite() {
                self.integral = R::ZERO;
            }
        }
        let out = if self.phase < self.on { self.dir } else { 0 };
        self.phase = self.phase.saturating_add(1);
        out
    }
}
