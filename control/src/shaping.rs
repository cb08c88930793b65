//! Shaping: what the adaptive controller does to the laws' w before the valve driver.
//! - Boundary layer with hysteresis ([`crate::Config::boundary_layer`]): w = 0 while the
//!   switching variable is within ±boundary_layer, until it leaves ±boundary_layer_leave.
//! - Timed correction pulse ([`crate::Config::correction_pulse`]): an opening from a closed
//!   hold near x1* is held for the samples that move the averaged x3 to x3*(x1*).

use crate::observe::air::MIN_MEAN_SAMPLES;
use crate::params::Params;
use crate::real::Real;
use crate::valve::Valve;
use crate::{Config, Mode, PULSE_MAX, PULSE_RANGE};

/// The shaping stage: what it does (from the active configuration).
#[derive(Clone, Copy, Debug)]
pub struct Shaping<R = f64> {
    layer_in: R,
    layer_out: R,
    timed_pulse: bool,
}

/// The shaping stage's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct ShapingState {
    /// Boundary-layer hold active.
    pub layer_off: bool,
    /// Timed correction pulse: samples left.
    pub pulse_left: u32,
    /// Timed correction pulse: direction (1 supply, −1 exhaust, 0 none).
    pub pulse_dir: i32,
}

impl ShapingState {
    /// The laws are holding inside the boundary layer (their own equilibrium).
    pub fn holding(&self) -> bool {
        self.layer_off
    }

    /// The set-point load stepped: let the laws act on it at once (enter threshold).
    pub fn release(&mut self) {
        self.layer_off = false;
    }

    /// x1* moves: no pulse is timed for a set point that is not there any more.
    pub fn cancel_pulse(&mut self) {
        self.pulse_left = 0;
        self.pulse_dir = 0;
    }

    /// A fault: everything stops.
    pub fn on_fault(&mut self) {
        self.layer_off = false;
        self.cancel_pulse();
    }
}

impl<R: Real> Shaping<R> {
    /// The stage for the active configuration.
    pub fn new(cfg: &Config<R>) -> Shaping<R> {
        Shaping {
            layer_in: cfg.boundary_layer,
            // Leave levels below the enter level act as the enter level.
            layer_out: cfg.boundary_layer_leave.max(cfg.boundary_layer),
            timed_pulse: cfg.correction_pulse && cfg.adaptive,
        }
    }

    /// A boundary layer is configured (it reads the switching variable every sample).
    pub fn has_layer(&self) -> bool {
        self.layer_in > R::ZERO
    }

    /// The boundary layer on the switching variable `sw` (z3 or s) [J], with `air_n` samples
    /// in the closed-valve air mean; `learn_hold` (the load model's) holds too. True: w = 0.
    pub fn layer(&self, st: &mut ShapingState, sw: R, air_n: u32, learn_hold: bool) -> bool {
        let off = if self.layer_in > R::ZERO {
            let off = if st.layer_off {
                sw.abs() <= self.layer_out || air_n < MIN_MEAN_SAMPLES
            } else {
                sw.abs() <= self.layer_in
            };
            st.layer_off = off;
            off
        } else {
            st.layer_off = false;
            false
        };
        if learn_hold {
            // Stay at the equilibrium hold until the estimate has settled.
            st.layer_off = true;
        }
        off || learn_hold
    }

    /// Timed correction pulse: a valve opening (w ≠ 0 with `valve` closed) from a closed
    /// hold near x1* (`pred`: the predicted rest and x3*(x1*), within [`PULSE_RANGE`]) is held
    /// open for the number of samples that moves the averaged `x3` to x3*(x1*) at the valve's
    /// choked flow (supply R·T0·Umax·Ts, exhaust scaled by p/PS), then closed with the
    /// boundary-layer hold on.
    // `!(a <= b)` on purpose: a NaN distance must take the "not within" branch.
    #[allow(clippy::manual_clamp, clippy::too_many_arguments, clippy::neg_cmp_op_on_partial_ord)]
    pub fn pulse(&self, st: &mut ShapingState, p: &Params<R>, w: R, mode: Mode, pred: Option<(R, R)>, x3: R, pressure: R, xr: R, valve: Valve) -> (R, Mode) {
        let range = R::of(PULSE_RANGE);
        if !self.timed_pulse {
            return (w, mode);
        }
        if st.pulse_left > 0 && st.pulse_dir != 0 {
            st.pulse_left -= 1;
            if st.pulse_left == 0 {
                st.layer_off = true;
            }
            let mode = if mode == Mode::Deactivated { Mode::Global } else { mode };
            let w = if st.pulse_dir > 0 { p.Umax } else { -p.Umax };
            return (w, mode);
        }
        st.pulse_dir = 0;
        let Some((xp, x3s)) = pred else { return (w, mode) };
        let dx = x3s - x3;
        let supply = dx > R::ZERO;
        if w == R::ZERO || valve != Valve::Closed || !((xp - xr).abs() <= range) {
            return (w, mode);
        }
        if supply != (w > R::ZERO) {
            return (w, mode);
        }
        let q = p.R * p.T0 * p.Umax * p.Ts;
        let q = if supply { q } else { q * (pressure / p.PS).max(R::of(0.05)).min(R::ONE) };
        let n = (dx.abs() / q).to_f64() + 0.5;
        let n = if n.is_finite() { n.max(0.0).min(f64::from(PULSE_MAX)) as u32 } else { 0 };
        if n == 0 {
            st.layer_off = true;
            return (R::ZERO, mode);
        }
        st.pulse_dir = if supply { 1 } else { -1 };
        st.pulse_left = n - 1;
        if st.pulse_left == 0 {
            st.layer_off = true;
        }
        (w, mode)
    }
}
