//! Deactivation of the controller near the set point (section IV.A, reading I10):
//! w = 0 when the state is "close enough", against chattering of the on/off valves.
#![allow(non_snake_case)]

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
    /// Hysteresis bands factor while x1* moves ([`crate::Config::ramp_band_scale`]).
    ramp_band_scale: R,
    /// The paper's laws are in charge (the PWM baseline has its own dead band).
    paper_law: bool,
}

impl<R: Real> Deactivation<R> {
    /// The stage for `mode` with `thresholds`.
    pub fn new(mode: DeactivationMode, thresholds: Thresholds<R>, ramp_band_scale: R, paper_law: bool) -> Deactivation<R> {
        Deactivation { mode, thresholds, ramp_band_scale, paper_law }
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
