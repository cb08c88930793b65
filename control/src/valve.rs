//! Valve driver: flow demand w → on/off valve command, with interlock, minimum dwell
//! and a switch counter.

use crate::error::{duration, ConfigError};

/// The valve command. Both valves open is unrepresentable by construction (eq. 1:
/// w ∈ {−Umax, 0, Umax}; opening both would waste supply air and cancel out).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[repr(i32)]
pub enum Valve {
    /// Both valves closed (w = 0).
    #[default]
    Closed = 0,
    /// Supply valve open, exhaust closed (w = +Umax: air in, engage direction).
    Supply = 1,
    /// Exhaust valve open, supply closed (w = −Umax: air out).
    Exhaust = 2,
}

impl Valve {
    /// Is the supply (fill) valve open?
    pub fn supply_open(self) -> bool {
        matches!(self, Valve::Supply)
    }
    /// Is the exhaust (vent) valve open?
    pub fn exhaust_open(self) -> bool {
        matches!(self, Valve::Exhaust)
    }
    /// Valve for a flow demand: w > 0 → Supply, w < 0 → Exhaust, 0 or NaN → Closed.
    pub fn from_w<R: crate::real::Real>(w: R) -> Valve {
        if w > R::ZERO {
            Valve::Supply
        } else if w < R::ZERO {
            Valve::Exhaust
        } else {
            Valve::Closed
        }
    }
    /// Ideal flow of this command [kg/s] (eq. 1).
    pub fn flow<R: crate::real::Real>(self, umax: R) -> R {
        match self {
            Valve::Closed => R::ZERO,
            Valve::Supply => umax,
            Valve::Exhaust => -umax,
        }
    }
    /// Integer code (0 Closed, 1 Supply, 2 Exhaust).
    pub fn code(self) -> i32 {
        self as i32
    }
    /// Inverse of [`Valve::code`].
    pub fn from_i32(v: i32) -> Option<Valve> {
        match v {
            0 => Some(Valve::Closed),
            1 => Some(Valve::Supply),
            2 => Some(Valve::Exhaust),
            _ => None,
        }
    }
    /// Number of individual valve transitions from `self` to `to`: one valve changing
    /// state counts 1, Supply ↔ Exhaust counts 2 (one closes, the other opens).
    pub fn transitions(self, to: Valve) -> u32 {
        u32::from(self.supply_open() != to.supply_open()) + u32::from(self.exhaust_open() != to.exhaust_open())
    }
}

/// The valves as the driver assumes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValveConfig {
    /// Minimum dwell [s]: a new valve state is not taken before the current one has been
    /// held this long (rounded up to whole samples). Default 0 (off).
    pub min_dwell: f64,
    /// Valve dead time assumed by the stuck detector [s]. Default 1e-3 (section IV.A).
    pub valve_dead_time: f64,
}

impl Default for ValveConfig {
    fn default() -> Self {
        ValveConfig {
            min_dwell: 0.0,
            valve_dead_time: 1e-3,
        }
    }
}

impl ValveConfig {
    /// Check the durations (at most 1e6 samples of `ts`).
    #[inline]
    pub fn validate(&self, ts: f64) -> Result<(), ConfigError> {
        duration("min_dwell", self.min_dwell, ts)?;
        duration("valve_dead_time", self.valve_dead_time, ts)
    }
}

/// Valve driver state: the command being applied, how long it has been held, and the
/// number of individual valve transitions so far.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ValveDriver {
    /// Command applied in the last sample.
    pub valve: Valve,
    /// Number of samples `valve` has been applied (saturating).
    pub held: u32,
    /// Individual valve transitions so far (saturating).
    pub switch_count: u32,
}

impl ValveDriver {
    /// Apply the demand for this sample. A new state is taken only once the current one
    /// has been held `dwell_samples` samples (0 = no dwell), unless `force` (the fault
    /// hold closes at once: safety before dwell).
    pub fn apply(&mut self, want: Valve, dwell_samples: u32, force: bool) -> Valve {
        if want != self.valve && (force || self.held >= dwell_samples) {
            self.switch_count = self.switch_count.saturating_add(self.valve.transitions(want));
            self.valve = want;
            self.held = 0;
        }
        self.held = self.held.saturating_add(1);
        self.valve
    }
}
