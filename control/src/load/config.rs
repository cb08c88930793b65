//! The load model's settings: learning at rest, and the optional mechanisms on top of it.

use crate::config::Switch;
use crate::error::{duration, fraction, non_negative, ConfigError};

/// The learnt load model (adaptive controller only): learning at rest, and the optional
/// mechanisms on top of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadConfig {
    /// Load estimate gain per rest sample [-], in (0, 1]. Default 0.1 (time constant
    /// 10 samples).
    pub adapt_gain: f64,
    /// Rest detection: valves closed for longer than `valve_dead_time` + `adapt_settle`,
    /// and the position within ±`adapt_pos_tol` for as many samples [s]. Default 0.02
    /// (the closed-valve air spring, about 140 rad/s with damping about 0.7, has settled).
    pub adapt_settle: f64,
    /// Rest detection position tolerance [m]: the position must stay within ±adapt_pos_tol
    /// of where the still window began. Default 50e-6 (3.5σ of the difference of two
    /// samples with 10 µm noise; 2.5 mm/s at most over 20 ms, D·v = 5 N).
    pub adapt_pos_tol: f64,
    /// Bound on each knot correction [N]. Default 2000 (50 % of the nominal Kl = 4000 N,
    /// the load's plateau). The parametric weights are bounded by 2·adapt_bound.
    pub adapt_bound: f64,
    /// No learning within this distance of the end stops [m] (the stop force is not the
    /// load there). Default 0.5e-3.
    pub adapt_margin: f64,
    /// A rest (or a still piston) counts as at an end stop only within this distance of it
    /// [m]; rests between this and `adapt_margin` learn as free rests. Default 50e-6. Why: the stops are hard (the piston touches at exactly 0 or
    /// stroke, read within the position noise), and the 24 mm hold's overshoot stops at
    /// 24.5-24.9 mm: with the margin as the test its accurate rest force was discarded, the
    /// set-point integral stepped by `adapt_stop_step` as if at the stop, and the upper-stop
    /// bound was applied to a piston still decelerating (5 samples within ±adapt_pos_tol
    /// pass at up to 10 mm/s), lowering the load at 24 mm by 100-350 N.
    pub adapt_stop_tol: f64,
    /// Learning tolerance [N]: while at rest and the estimate still moves by more than
    /// this (|error| of an update), the valves are held closed so the law acts on a
    /// settled estimate. Default 10.
    pub adapt_tol: f64,
    /// Extra step [N] applied once per rest phase at an end stop, to the estimate at x1*
    /// (away from the stop): the stop force hides the load, only its sign is known.
    /// Default 300.
    pub adapt_stop_step: f64,
    /// Also learn in steady motion (holds after a fast move may be too short to
    /// rest, but the move crosses the set point at a nearly constant velocity): while one
    /// valve state has been held `adapt_move_settle` and |velocity estimate| ≤
    /// `adapt_move_v_max`, fl(x1) = A·(p − P0) − D·x2 is used with half the gain.
    /// Default true (`adaptive` only).
    pub moving: Switch<MovingConfig>,
    /// Parametric load correction ([`super::estimator::basis`]): every learning sample (rest
    /// and steady motion) also updates a weighted least-squares fit of three smooth basis
    /// functions over the whole stroke, and the knots learn only what that fit leaves.
    /// Why: the knots see data at a few rest positions only; a single rest point fixes one
    /// combination of its two knots and leaves the other free, so a knot not yet learnt
    /// (still at the nominal, 1000 N off for a 30 % plant) mirrors its error into the
    /// learnt one (up to ±650 N). Default true (`adaptive` only).
    pub fit: Switch<FitConfig>,
    /// Set-point integral action (`adaptive` only): a bounded load offset
    /// `sp_bias` [N] added to the estimate at x1* in x3*(x1*) (global law, V2, `fl_ref`).
    /// While x1* is held (within [`SP_TOL`]), the set-point load fl_est(x1*) + bias is
    /// frozen against the data updates (what they move at x1* is subtracted from the bias:
    /// the data go to the curve, for the next time), and once per `adapt_integral_period`
    /// of rest with the piston further than `band_enter` from x1* (and the position rule
    /// not latched) the bias steps by −K·(x1 − x1*), K = (fl + A·P0)·A/V(x1*) + fl_nom'(x1*)
    /// the rest stiffness of x3*(x1*), plus `adapt_stop_step` toward x1* at an end stop.
    /// Bounded by ±`adapt_bound`, reset when x1* moves. Replaces the extrapolation of the
    /// rest force to x1* in the curve (which fights the data on the shared knots). Why it
    /// is needed: the curve is piecewise linear (2.08 mm knots) and learnt only where the
    /// piston rests, so at a set point it has not rested at, or between data points, its
    /// value is off by its slope error times the distance (tens of N, 0.1-0.4 mm of rest
    /// position), and the law rests there inside its boundary layer. Default true (`adaptive` only).
    pub integral: Switch<IntegralConfig>,
}

impl Default for LoadConfig {
    fn default() -> Self {
        LoadConfig {
            adapt_gain: 0.1,
            adapt_settle: 0.02,
            adapt_pos_tol: 50e-6,
            adapt_bound: 2000.0,
            adapt_margin: 0.5e-3,
            adapt_stop_tol: 50e-6,
            adapt_tol: 10.0,
            adapt_stop_step: 300.0,
            moving: Switch::on(MovingConfig::default()),
            fit: Switch::on(FitConfig::default()),
            integral: Switch::on(IntegralConfig::default()),
        }
    }
}

/// Learning in steady motion ([`LoadConfig::moving`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingConfig {
    /// Steady-motion learning: valve state held at least this long [s]. Default 0.15
    /// (the −40 rad/s velocity filter has converged to a constant velocity).
    pub adapt_move_settle: f64,
    /// Steady-motion learning: |velocity estimate| bound [m/s]. Default 0.1 (above the fastest
    /// full-valve move, so the whole steady part of each move is learnt).
    pub adapt_move_v_max: f64,
}

impl Default for MovingConfig {
    fn default() -> Self {
        MovingConfig {
            adapt_move_settle: 0.15,
            adapt_move_v_max: 0.1,
        }
    }
}

/// The parametric fit of the load correction ([`LoadConfig::fit`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Forgetting factor of the parametric fit per learning sample [-], in (0, 1].
    /// Default 0.9995 (a memory of about 2000 samples: two clutch sequences).
    pub adapt_forget: f64,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            adapt_forget: 0.9995,
        }
    }
}

/// The set-point integral ([`LoadConfig::integral`]) and what builds on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegralConfig {
    /// Rest samples between two integral steps [s] (the first comes 5 samples into a rest
    /// phase). Default 0.025.
    pub adapt_integral_period: f64,
    /// Set-point integral step from the measured rest force (with
    /// `adapt_integral`): away from the end stops the step sets the set-point load to the
    /// force measured at the rest position, A·(x3/V(x1) − P0) with the closed-valve mean
    /// x3, carried to x1* along the estimated curve's slope: bias = A·(x3/V(x1) − P0) +
    /// fl_est'(x1*)·(x1* − x1) − fl_est(x1*), instead of the step −K·(x1 − x1*). Why: K
    /// attributes all of the rest offset to load error, but part of it is where the
    /// boundary layer closed (|s| up to 0.3 J, 0.09 mm at 16 mm); at 16 mm a 0.24 mm rest
    /// stepped 29 N where 15 N were off, and the correction took several pulses. Only the
    /// first step taken in a rest phase is the force step; the later ones of the same rest
    /// (the piston has not moved: the first did not make the law act) are −K·(x1 − x1*), so
    /// a rest held off x1* by the boundary layer alone is still corrected.
    /// Default true (`adaptive` only).
    pub adapt_integral_force: bool,
    /// Set-point memory (`adaptive` with `adapt_integral` only): when a hold at
    /// which the piston rested within band_leave of x1* ends (x1* held at least
    /// [`SP_MEMORY_HOLD`]), the load estimate at that x1* is remembered
    /// ([`super::memory::SetPointMemory`], the last [`super::memory::SP_MEMORY`] set points); when a later
    /// step of x1* (by more than [`SP_STEP`]) lands within [`SP_MEMORY_TOL`] of one, the
    /// set-point integral offset starts at the remembered value instead of 0, so the laws
    /// aim with the load measured there rather than with the curve the moves in between
    /// have learnt. Not after ramps (a ramp's end continues the curve the ramp was tracked
    /// with; switching the set-point load there would kick the hold's first samples).
    /// Default true (`adaptive` only).
    pub sp_memory: bool,
}

impl Default for IntegralConfig {
    fn default() -> Self {
        IntegralConfig {
            adapt_integral_period: 0.025,
            adapt_integral_force: true,
            sp_memory: true,
        }
    }
}

impl LoadConfig {
    /// Check the tuning (durations at most 1e6 samples of `ts`).
    #[inline]
    pub fn validate(&self, ts: f64) -> Result<(), ConfigError> {
        fraction("adapt_gain", self.adapt_gain)?;
        duration("adapt_settle", self.adapt_settle, ts)?;
        non_negative("adapt_pos_tol", self.adapt_pos_tol)?;
        duration("adapt_move_settle", self.moving.cfg.adapt_move_settle, ts)?;
        non_negative("adapt_move_v_max", self.moving.cfg.adapt_move_v_max)?;
        non_negative("adapt_bound", self.adapt_bound)?;
        fraction("adapt_forget", self.fit.cfg.adapt_forget)?;
        non_negative("adapt_margin", self.adapt_margin)?;
        non_negative("adapt_stop_tol", self.adapt_stop_tol)?;
        non_negative("adapt_tol", self.adapt_tol)?;
        non_negative("adapt_stop_step", self.adapt_stop_step)?;
        duration("adapt_integral_period", self.integral.cfg.adapt_integral_period, ts)
    }
}
