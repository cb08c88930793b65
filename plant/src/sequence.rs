//! Deterministic clutch sequences for tests and benchmarks: a reference position profile and a
//! simple bang-bang position loop that records a valve pattern once, to be replayed.
//!
//! The loop is *not* the project's controller; it only produces a realistic, reproducible valve
//! pattern (1 ms switching, full moves, holds) to drive the plant.

use crate::{Init, Params, Plant, PlantError};

/// Reference position [m] of the 3 s clutch sequence (paper Fig. 2 shape): engaged at 6 mm,
/// disengage to 24 mm, hold, re-engage to 16 mm, ramp to 8 mm, back to 6 mm.
pub fn reference(t: f64) -> f64 {
    let mm = if t < 0.2 {
        6.0
    } else if t < 1.0 {
        24.0
    } else if t < 1.6 {
        16.0
    } else if t < 2.4 {
        16.0 - 8.0 * (t - 1.6) / 0.8
    } else if t < 2.6 {
        8.0
    } else {
        6.0
    };
    mm * 1e-3
}

/// Reference [m] of a 3 s sequence with full-stroke moves into both end stops: targets beyond the
/// stroke (26 mm, −1 mm) keep a valve open until the piston sits on the stop, then the
/// [`reference`] profile's moves.
pub fn reference_with_stops(t: f64) -> f64 {
    let mm = if t < 0.1 {
        6.0
    } else if t < 0.55 {
        26.0
    } else if t < 1.7 {
        -1.0
    } else if t < 2.1 {
        24.0
    } else if t < 2.4 {
        16.0
    } else if t < 2.7 {
        16.0 - 8.0 * (t - 2.4) / 0.3
    } else {
        6.0
    };
    mm * 1e-3
}

/// One valve command per sample: (supply, exhaust).
pub type Pattern = Vec<(bool, bool)>;

/// Records a valve pattern: every `dt` seconds for `duration` seconds, a bang-bang loop with a
/// dead band of `band` [m] on the measured position against `reference(t)` commands the valves
/// of a plant built from `params` starting at rest at `x1_start`.
pub fn record_bang_bang(
    params: &Params,
    x1_start: f64,
    dt: f64,
    duration: f64,
    band: f64,
    reference: fn(f64) -> f64,
) -> Result<Pattern, PlantError> {
    let mut plant = Plant::new(params.clone(), Init::AtRest { x1: x1_start }, 0.0)
        .map_err(|e| PlantError::InvalidState { field: e.field, reason: e.reason })?;
    let n = steps(duration, dt);
    let mut pat = Vec::with_capacity(n);
    for _ in 0..n {
        let e = reference(plant.time()) - plant.measured_position();
        let cmd = if e > band {
            (true, false)
        } else if e < -band {
            (false, true)
        } else {
            (false, false)
        };
        pat.push(cmd);
        plant.set_valves(cmd.0, cmd.1);
        plant.advance(dt)?;
    }
    Ok(pat)
}

/// Number of samples of length `dt` in `duration` (rounded to nearest).
pub fn steps(duration: f64, dt: f64) -> usize {
    let n = libm::round(duration / dt);
    if n.is_finite() && n > 0.0 {
        n as usize
    } else {
        0
    }
}

/// Replays `pattern` (one command per `dt`) on `plant`, calling `observe` after every step.
pub fn replay(
    plant: &mut Plant,
    pattern: &[(bool, bool)],
    dt: f64,
    mut observe: impl FnMut(&Plant),
) -> Result<(), PlantError> {
    for &(s, e) in pattern {
        plant.set_valves(s, e);
        plant.advance(dt)?;
        observe(plant);
    }
    Ok(())
}
