//! Shaping: what the adaptive controller does to the laws' w before the valve driver.
//! - Boundary layer with hysteresis ([`ShapingConfig::boundary_layer`]): w = 0 while the
//!   switching variable is within ±boundary_layer, until it leaves ±boundary_layer_leave.
//! - Timed correction pulse ([`RestPredictConfig::correction_pulse`]): an opening from a closed
//!   hold near x1* is held for the samples that move the averaged x3 to x3*(x1*).

use crate::observe::air::MIN_MEAN_SAMPLES;
use crate::params::Params;
use crate::real::Real;
use crate::valve::Valve;
use crate::config::Switch;
use crate::error::{narrow, non_negative, ConfigError};
use crate::{Mode, PULSE_MAX, PULSE_RANGE};

/// Shaping (adaptive controller only): the boundary layer and the rest prediction with its
/// timed pulse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapingConfig {
    /// Boundary layer on the switching variable [J]: w = 0 while |z3| (local law) or |s|
    /// (global law) ≤ boundary_layer, against limit cycles. Default 0.3 (`adaptive` only;
    /// the paper's laws have none). One sample of full valve flow moves x3 by R·T0·Umax·Ts = 0.253 J, and the
    /// 1 ms valve dead time makes the shortest correction two samples (0.5 J), so 0.3 J
    /// (a band of 0.6 J, wider than that correction) stops the holds from chattering;
    /// it is 0.05-0.07 mm of rest position on the global law.
    pub boundary_layer: f64,
    /// Boundary layer leave level [J] (hysteresis): once inside ±boundary_layer, the valves
    /// stay closed until |z3| or |s| > boundary_layer_leave (values below boundary_layer
    /// act as boundary_layer). Default 0.6 (`adaptive` only). Why: with 1 kPa of pressure
    /// noise x3 = p·V is noisy by 0.15-0.45 J per sample, and a plain layer of 0.3 J chattered
    /// on it before the air was averaged and tracked; measured since, alone it makes no
    /// difference, but removing it with the pruned mechanisms pushed a hold past 0.2 mm
    /// (docs/experiments/adaptive-mechanisms.md).
    pub boundary_layer_leave: f64,
    /// Closed-valve rest prediction: while both valves have been closed for longer
    /// than `valve_dead_time` (so the chamber air mass, hence x3 = p·V, is constant, eq. 2;
    /// averaged by `x3_average`, at least 4 samples) and the piston has not yet come to rest
    /// (its position still, within ±`adapt_pos_tol`, for `valve_dead_time` + `adapt_settle`:
    /// the rest detector's test, valves or not), the position rules (hysteresis, position) judge
    /// the piston's predicted closed-valve rest position instead of its position: the
    /// position x_rest where x3 = x3*(x_rest), x_rest − x1* ≈ (x3 − x3*(x1*)) / (dx3*/dx1)(x1*)
    /// with the law's set-point load. Once at rest, the measured position decides again.
    /// Why: with closed valves the piston is a damped air spring that comes to rest at
    /// x_rest; judged by its position, a piston still coasting into the band (and the laws,
    /// judging it by the lagging −40 rad/s velocity estimate) gets a correction pulse it does
    /// not need (the pulse after the 24 -> 16 mm move), and one coasting through the
    /// band to a rest outside it is deactivated until it has left band_leave. Default true (`adaptive` only).
    pub rest_predict: Switch<RestPredictConfig>,
}

impl Default for ShapingConfig {
    fn default() -> Self {
        ShapingConfig {
            boundary_layer: 0.3,
            boundary_layer_leave: 0.6,
            rest_predict: Switch::on(RestPredictConfig::default()),
        }
    }
}

/// What acts on the predicted rest ([`ShapingConfig::rest_predict`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestPredictConfig {
    /// Timed correction pulse (`adaptive` and `rest_predict` only): when a law
    /// opens a valve from a closed-valve hold (averaged x3, at least 4 samples) with the
    /// predicted rest within [`PULSE_RANGE`] of x1* and the valve pushing x3 toward
    /// x3*(x1*), the valve is held open for n = round(|x3*(x1*) − x3| / q) samples (at most
    /// [`PULSE_MAX`]; none: no opening), q the choked flow per sample (supply R·T0·Umax·Ts,
    /// exhaust the same times p/PS), whatever the laws and the position rules say meanwhile,
    /// then closed with the boundary-layer hold on. Why: with the laws the pulse ends when
    /// the single-sample x3 (noisy by 0.35 J, 0.1 mm of rest position at 16 mm) first
    /// enters the 0.3 J layer, i.e. on its edge (0.09 mm) or earlier, and the rest lands
    /// 0.1-0.2 mm off: a second correction, counted as chattering while holding. The
    /// averaged x3 before the opening is accurate (about 0.05 J), so a pulse of the
    /// computed length lands near x1* at once. Default true (`adaptive` only).
    pub correction_pulse: bool,
}

impl Default for RestPredictConfig {
    fn default() -> Self {
        RestPredictConfig {
            correction_pulse: true,
        }
    }
}

impl ShapingConfig {
    /// Check the layer's levels.
    #[inline]
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("boundary_layer", self.boundary_layer)?;
        non_negative("boundary_layer_leave", self.boundary_layer_leave)
    }
}

/// The shaping stage: what it does (nothing unless the adaptive controller acts).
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
    /// The stage for `cfg`, acting only if `on` (the adaptive controller acts).
    pub fn new(cfg: &ShapingConfig, on: bool) -> Result<Shaping<R>, ConfigError> {
        if !on {
            return Ok(Shaping { layer_in: R::ZERO, layer_out: R::ZERO, timed_pulse: false });
        }
        let layer_in: R = narrow("boundary_layer", cfg.boundary_layer)?;
        let leave: R = narrow("boundary_layer_leave", cfg.boundary_layer_leave)?;
        Ok(Shaping {
            layer_in,
            // Leave levels below the enter level act as the enter level.
            layer_out: leave.max(layer_in),
            timed_pulse: cfg.rest_predict.get().is_some_and(|r| r.correction_pulse),
        })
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
