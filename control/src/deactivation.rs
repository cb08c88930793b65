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
