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

use crate::error::{self, duration, narrow, non_negative, positive, ConfigError};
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

/// The PWM + PID baseline's tuning ([`crate::Law::PwmPid`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PwmConfig {
    /// PWM period of [`Law::PwmPid`] [s] (rounded up to whole samples). Default 0.01.
    pub pwm_period: f64,
    /// PID proportional gain [1/m] (duty per metre of error). Default 1000.
    pub pid_kp: f64,
    /// PID integral gain [1/(m·s)]. Default 0.
    pub pid_ki: f64,
    /// PID derivative gain on the velocity estimate [s/m]. Default 10.
    pub pid_kd: f64,
    /// PID dead band on |x1 − x1*| [m]. Default 0.05e-3.
    pub pid_deadband: f64,
    /// Gain factor on exhaust duties [-] (venting is slower than filling). Default 2.
    pub pid_exhaust_scale: f64,
    /// Integrator bound, in duty units [-]. Default 0.3.
    pub pid_i_max: f64,
}

impl Default for PwmConfig {
    fn default() -> Self {
        PwmConfig {
            pwm_period: 0.01,
            pid_kp: 1000.0,
            pid_ki: 0.0,
            pid_kd: 10.0,
            pid_deadband: 0.05e-3,
            pid_exhaust_scale: 2.0,
            pid_i_max: 0.3,
        }
    }
}

impl PwmConfig {
    /// Check the tuning (the period at most 1e6 samples of `ts`).
    #[inline]
    pub fn validate(&self, ts: f64) -> Result<(), ConfigError> {
        positive("pwm_period", self.pwm_period)?;
        duration("pwm_period", self.pwm_period, ts)?;
        error::finite("pid_kp", self.pid_kp)?;
        error::finite("pid_ki", self.pid_ki)?;
        error::finite("pid_kd", self.pid_kd)?;
        non_negative("pid_deadband", self.pid_deadband)?;
        non_negative("pid_exhaust_scale", self.pid_exhaust_scale)?;
        non_negative("pid_i_max", self.pid_i_max)
    }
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

impl<R: Real> PwmGains<R> {
    /// The gains of `cfg` in the controller's type, for the sample period `ts` [s].
    pub fn new(cfg: &PwmConfig, ts: f64) -> Result<PwmGains<R>, ConfigError> {
        Ok(PwmGains {
            period: crate::config::samples(cfg.pwm_period, ts).max(1),
            ts: R::of(ts),
            kp: narrow("pid_kp", cfg.pid_kp)?,
            ki: narrow("pid_ki", cfg.pid_ki)?,
            kd: narrow("pid_kd", cfg.pid_kd)?,
            deadband: narrow("pid_deadband", cfg.pid_deadband)?,
            exhaust_scale: narrow("pid_exhaust_scale", cfg.pid_exhaust_scale)?,
            i_max: narrow("pid_i_max", cfg.pid_i_max)?,
        })
    }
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
