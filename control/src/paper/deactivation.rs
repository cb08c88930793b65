//! Deactivation of the controller near the set point (section IV.A, reading I10):
//! w = 0 when the state is "close enough", against chattering of the on/off valves.
#![allow(non_snake_case)]

use crate::error::{narrow, non_negative, ConfigError};
use crate::model::x3_star;
use crate::params::Params;
use crate::real::Real;

/// Which deactivation rule applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i32)]
pub enum DeactivationMode {
    /// Never deactivate.
    None = 0,
    /// w = 0 if V1 ≤ c1 or V2 ≤ c2 (the paper's Lyapunov-based deactivation).
    Lyapunov = 1,
    /// w = 0 if |x1 − x1*| ≤ band (the paper's position-error deactivation).
    Position = 2,
    /// Deactivate once |x1 − x1*| ≤ band_enter; stay deactivated until
    /// |x1 − x1*| > band_leave (our addition against chattering at the band edge).
    PositionHysteresis = 3,
}

impl DeactivationMode {
    /// From the integer code (FMI Integer/Enumeration).
    pub fn from_i32(v: i32) -> Option<DeactivationMode> {
        match v {
            0 => Some(DeactivationMode::None),
            1 => Some(DeactivationMode::Lyapunov),
            2 => Some(DeactivationMode::Position),
            3 => Some(DeactivationMode::PositionHysteresis),
            _ => None,
        }
    }
}

/// The deactivation rule and its thresholds (section IV.A).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeactivationConfig {
    /// The rule. Default [`DeactivationMode::PositionHysteresis`]: the paper's
    /// position rule gives the accuracy, the hysteresis removes the chattering at the
    /// band edge that the paper reports (Fig. 7).
    pub mode: DeactivationMode,
    /// Lyapunov rule: deactivate if V1 ≤ c1 [-]. Default 1.76e-3: the smallest V1 of a rest
    /// state 0.1 mm from x1* over the stroke ([`deactivation::rest_offset_levels`], reached
    /// at x1* = 0). The paper's 300 is not an SI value: V1 ≤ 300 holds along the whole
    /// stroke at rest and would switch the controller off everywhere.
    pub c1: f64,
    /// Lyapunov rule: deactivate if V2 ≤ c2 [J]. Default 0.084: the smallest V2 of a rest
    /// state 0.1 mm from x1* over the stroke (reached at x1* = 25 mm); elsewhere the V2
    /// band is narrower, so the rule never deactivates further than 0.1 mm at rest. (The
    /// paper's 20 is a ±0.9 to 1.5 mm band.)
    pub c2: f64,
    /// Position rule band [m]: deactivate if |x1 − x1*| ≤ band. Default 0.04e-3, the
    /// paper's 0.4·10⁻⁴ (section IV.B).
    pub band: f64,
    /// Hysteresis rule: enter the deactivated hold once |x1 − x1*| ≤ band_enter [m].
    /// Default 0.1e-3: a few 1 ms pulses (0.01-0.06 mm each) inside the 0.2 mm spec.
    pub band_enter: f64,
    /// Hysteresis rule: leave the hold only once |x1 − x1*| > band_leave [m]. Default
    /// 0.18e-3: inside the 0.2 mm steady-error spec, and wide enough that the settling
    /// piston (about 140 rad/s air spring) does not re-trigger the valves.
    pub band_leave: f64,
}

impl Default for DeactivationConfig {
    fn default() -> Self {
        DeactivationConfig {
            mode: DeactivationMode::PositionHysteresis,
            c1: 1.76e-3,
            c2: 0.084,
            band: 0.04e-3,
            band_enter: 0.1e-3,
            band_leave: 0.18e-3,
        }
    }
}

impl DeactivationConfig {
    /// Check the thresholds.
    #[inline]
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("c1", self.c1)?;
        non_negative("c2", self.c2)?;
        non_negative("band", self.band)?;
        non_negative("band_enter", self.band_enter)?;
        non_negative("band_leave", self.band_leave)?;
        if self.band_leave < self.band_enter {
            return Err(ConfigError::new("band_leave", "must be >= band_enter"));
        }
        Ok(())
    }
}

/// Thresholds of the deactivation rules.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds<R = f64> {
    /// V1 level of the Lyapunov rule [-].
    pub c1: R,
    /// V2 level of the Lyapunov rule [J].
    pub c2: R,
    /// |x1 − x1*| band of the Position rule [m].
    pub band: R,
    /// Entry band of the hysteresis rule [m].
    pub band_enter: R,
    /// Leave band of the hysteresis rule [m] (≥ band_enter).
    pub band_leave: R,
}

/// Decide whether to deactivate this sample. `latched` is the hysteresis memory (in/out).
#[allow(clippy::too_many_arguments)]
pub fn deactivate<R: Real>(
    mode: DeactivationMode,
    t: &Thresholds<R>,
    x1: R,
    x1_ref: R,
    V1: R,
    V2: R,
    latched: &mut bool,
) -> bool {
    let e = (x1 - x1_ref).abs();
    match mode {
        DeactivationMode::None => {
            *latched = false;
            false
        }
        DeactivationMode::Lyapunov => {
            *latched = false;
            V1 <= t.c1 || V2 <= t.c2
        }
        DeactivationMode::Position => {
            *latched = false;
            e <= t.band
        }
        DeactivationMode::PositionHysteresis => {
            *latched = if *latched { e <= t.band_leave } else { e <= t.band_enter };
            *latched
        }
    }
}

/// The deactivation stage: the rule and its thresholds (from the active configuration),
/// (its state is the hysteresis latch, a `bool`).
#[derive(Clone, Copy, Debug)]
pub struct Deactivation<R = f64> {
    mode: DeactivationMode,
    thresholds: Thresholds<R>,
    /// Hysteresis bands factor while x1* moves ([`crate::Adaptive::ramp_band_scale`]).
    ramp_band_scale: R,
    /// The paper's laws are in charge (the PWM baseline has its own dead band).
    paper_law: bool,
}

impl<R: Real> Deactivation<R> {
    /// The stage for `cfg`, with the bands scaled by `ramp_band_scale` while x1* moves, for
    /// one of the paper's laws (`paper_law`) or the PWM baseline.
    pub fn new(cfg: &DeactivationConfig, ramp_band_scale: f64, paper_law: bool) -> Result<Deactivation<R>, ConfigError> {
        let thresholds = Thresholds {
            c1: narrow("c1", cfg.c1)?,
            c2: narrow("c2", cfg.c2)?,
            band: narrow("band", cfg.band)?,
            band_enter: narrow("band_enter", cfg.band_enter)?,
            band_leave: narrow("band_leave", cfg.band_leave)?,
        };
        Ok(Deactivation { mode: cfg.mode, thresholds, ramp_band_scale: R::of(ramp_band_scale), paper_law })
    }

    /// The rule reads V1 and V2.
    pub fn is_lyapunov(&self) -> bool {
        self.mode == DeactivationMode::Lyapunov
    }

    fn thresholds(&self, moving: bool) -> Thresholds<R> {
        if moving && self.ramp_band_scale < R::ONE {
            let k = self.ramp_band_scale;
            Thresholds { band_enter: self.thresholds.band_enter * k, band_leave: self.thresholds.band_leave * k, ..self.thresholds }
        } else {
            self.thresholds
        }
    }

    /// The rules that do not read V1/V2, decided before the laws (at `x1`: the position, or
    /// the predicted rest); None for the Lyapunov rule (and the PWM baseline).
    pub fn by_position(&self, latched: &mut bool, x1: R, x1_ref: R, moving: bool) -> Option<bool> {
        if !self.paper_law || self.is_lyapunov() {
            return None;
        }
        let th = self.thresholds(moving);
        Some(deactivate(self.mode, &th, x1, x1_ref, R::NAN, R::NAN, latched))
    }

    /// The decision: the one [`Deactivation::by_position`] took, else the Lyapunov rule's.
    #[allow(clippy::too_many_arguments)]
    pub fn decide(&self, latched: &mut bool, by_position: Option<bool>, x1: R, x1_ref: R, V1: R, V2: R, moving: bool) -> bool {
        match by_position {
            Some(off) => off,
            None => {
                let th = self.thresholds(moving);
                self.paper_law && deactivate(self.mode, &th, x1, x1_ref, V1, V2, latched)
            }
        }
    }
}

/// The (V1, V2) of the rest state offset by ±`d` from x1*, minimised over `n` evenly
/// spaced x1* on [0, stroke] and both signs. A rest state is x = (x1* + d, 0, x3*(x1* + d)).
/// This is how the default Lyapunov thresholds c1, c2 are derived: "deactivate when the
/// state is no further from x* than a piston at rest `d` away", the minimum over the
/// stroke making the rule no wider than `d` anywhere.
pub fn rest_offset_levels(p: &Params, d: f64, n: usize) -> (f64, f64) {
    let mut c1 = f64::INFINITY;
    let mut c2 = f64::INFINITY;
    let n = n.max(2);
    for i in 0..n {
        let xr = p.stroke * i as f64 / (n - 1) as f64;
        for x1 in [xr + d, xr - d] {
            let x3 = x3_star(p, x1);
            let z = crate::local::z(p, x1, 0.0, x3, xr);
            c1 = c1.min(crate::local::V1(p, &z));
            c2 = c2.min(crate::global::V2(p, x1, 0.0, x3, xr));
        }
    }
    (c1, c2)
}
