//! Deterministic clutch sequences for tests and benchmarks: a reference position profile and a
//! simple bang-bang position loop that records a valve pattern once, to be replayed.
//!
//! The loop is *not* the project's controller; it only produces a realistic, reproducible valve
//! pattern (1 ms switching, full moves, holds) to drive the plant.

use crate::{Init, Params, Plant, PlantError};

/// One piece of a set-point profile: from the previous piece's end (0 s for the first) until
/// `until` [s], x1* = `x0` + (t − start)·`rate` [m, m/s]; a hold has rate 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    /// End of the piece [s].
    pub until: f64,
    /// x1* at the piece's start [m].
    pub x0: f64,
    /// dx1*/dt over the piece [m/s].
    pub rate: f64,
}

/// A named set-point profile, the one definition the Rust tests, the cosim host and (exported by
/// `cargo xtask export` to scenarios.json) the Python tools use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scenario {
    /// Name in scenarios.json.
    pub name: &'static str,
    /// What it is, for a user.
    pub description: &'static str,
    /// The pieces in time order; past the last one's end the last piece goes on.
    pub pieces: &'static [Piece],
}

impl Scenario {
    /// Its length [s]: the end of the last piece.
    pub const fn duration(&self) -> f64 {
        match self.pieces {
            [.., last] => last.until,
            [] => 0.0,
        }
    }

    /// x1* at `t` [m].
    pub fn reference(&self, t: f64) -> f64 {
        let mut start = 0.0;
        for (i, p) in self.pieces.iter().enumerate() {
            if t < p.until || i + 1 == self.pieces.len() {
                return p.x0 + (t - start) * p.rate;
            }
            start = p.until;
        }
        0.0
    }

    /// x1* at `t` [m] with the profile repeated every [`Scenario::duration`] (learning runs: the
    /// first pass learns, the next are measured).
    pub fn repeated(&self, t: f64) -> f64 {
        self.reference(t % self.duration())
    }
}

const fn hold(until: f64, x: f64) -> Piece {
    Piece { until, x0: x, rate: 0.0 }
}

/// The clutch sequence of the paper's Fig. 2, in our numbers: engaged at 6 mm, disengage to
/// 24 mm, hold, approach the touch point at 16 mm, slip ramp to 8 mm over 1 s, 8 mm, fully
/// engaged at 6 mm; 3 s.
pub const CLUTCH_SEQUENCE: Scenario = Scenario {
    name: "clutch_sequence",
    description: "the paper's Fig. 2 in our numbers: 6 mm, 24 mm from 0.1 s, 16 mm from 0.8 s, ramp 16 -> 8 mm over 1.3-2.3 s, 8 mm, 6 mm from 2.5 s to 3 s",
    pieces: &[
        hold(0.1, 0.006),
        hold(0.8, 0.024),
        hold(1.3, 0.016),
        Piece { until: 2.3, x0: 0.016, rate: -0.008 },
        hold(2.5, 0.008),
        hold(3.0, 0.006),
    ],
};

/// Every scenario, as `cargo xtask export` writes them.
pub const SCENARIOS: &[Scenario] = &[CLUTCH_SEQUENCE];

/// x1* [m] of [`CLUTCH_SEQUENCE`] at `t`.
pub fn reference(t: f64) -> f64 {
    CLUTCH_SEQUENCE.reference(t)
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
