//! # clutch-control
//!
//! Dual-mode switched controller for an electropneumatic clutch actuator with on/off
//! valves, after Langjord, Johansen and Bratli, "Dual-mode switched control of an
//! electropneumatic clutch actuator with input restrictions" (ECC 2009), read as in the
//! team's design note `reading-the-paper.md` (readings I1..I11).
//!
//! `#![no_std]`, no allocation, generic over the float type ([`Real`]: f64, the default, or
//! f32, the Cortex-M4F's hardware float), with `libm` for exp/ln/sqrt so that host and MCU
//! compute the same bits in either type. The configuration ([`Config`]) is always given in
//! f64 and rounded to the controller's type when it is built. The `std` feature only adds
//! `std::error::Error` for [`ConfigError`].
//!
//! Data flow per sample ([`Controller::step`]): measurement (position, pressure) →
//! fault checks → velocity filter and x3 = p·V → law (local z-coordinates or global s,
//! Ω1 test) → deactivation → valve driver (interlock by type, dwell, switch count).
//!
//! Module map (names from the paper): [`model`] (fl, V, p, x3*), [`local`] (eqs. 4-9),
//! [`global`] (eqs. 10-13), [`eps`] (Ω1 level, eqs. 7-8), [`deactivation`] (section
//! IV.A), [`filter`] (measurement processing), [`valve`] (valve driver).
#![no_std]
#![allow(non_snake_case)]
// Units are written in brackets ("[m]", "[J]"), not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]

pub mod adapt;
pub mod air;
mod cache;
pub mod deactivation;
pub mod eps;
mod error;
pub mod faults;
pub mod filter;
pub mod global;
pub mod local;
pub mod model;
pub mod params;
pub mod pwm;
pub mod real;
pub mod reference;
pub mod valve;

pub use deactivation::DeactivationMode;
pub use error::ConfigError;
pub use faults::FaultCode;
pub use params::Params;
pub use adapt::{LoadEstimate, SetPointMemory};
pub use valve::Valve;
pub use real::{Precision, Real};

use deactivation::Thresholds;
use eps::EpsTable;
use faults::{FaultMonitor, Limits};
use error::{non_negative, positive};
use adapt::RestDetector;
use cache::{Consts, SetPoint};
use air::{AirConfig, AirObserver};
use filter::{VelocityFilter, X3Track};
use pwm::{PwmGains, PwmPid};
use reference::Preview;
use valve::ValveDriver;

/// −Umax·sgn(v) with sgn(0) = 0 (reading I5); NaN gives 0.
pub(crate) fn sgn_flow<R: Real>(umax: R, v: R) -> R {
    if v > R::ZERO {
        -umax
    } else if v < R::ZERO {
        umax
    } else {
        R::ZERO
    }
}

/// Non-generic entry points of both float types. Generic code is compiled only where it is
/// used, so without these the crate's own rlib would hold no `Controller<f32>`/`Controller<f64>`
/// machine code; `check-panic-free.sh` disassembles exactly these (and what they reach) for
/// the MCU target. Usable as ordinary functions, too.
pub mod instances {
    use crate::{Config, ConfigError, Controller, Measurement, Output};

    macro_rules! instances {
        ($t:ty, $new:ident, $with:ident, $step:ident) => {
            #[doc = concat!("[`Controller::new`] in ", stringify!($t), ".")]
            #[inline(never)]
            pub fn $new(cfg: &Config) -> Result<Controller<$t>, ConfigError> {
                Controller::new(cfg)
            }
            #[doc = concat!("[`Controller::with_eps_table`] in ", stringify!($t), ".")]
            #[inline(never)]
            pub fn $with(cfg: &Config, table: &[f64; crate::eps::TABLE_LEN]) -> Result<Controller<$t>, ConfigError> {
                Controller::with_eps_table(cfg, table)
            }
            #[doc = concat!("[`Controller::step`] in ", stringify!($t), ".")]
            #[inline(never)]
            pub fn $step(c: &mut Controller<$t>, m: Measurement<$t>, x1_ref: $t) -> Output<$t> {
                c.step(m, x1_ref)
            }
        };
    }
    instances!(f64, new_f64, with_eps_table_f64, step_f64);
    instances!(f32, new_f32, with_eps_table_f32, step_f32);
}

/// Which law computes w.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i32)]
pub enum Law {
    /// Eq. 14: w1 inside Ω1 = {V1 ≤ eps(x1*)}, w2 elsewhere.
    Combined = 0,
    /// Eq. 4 everywhere.
    Local = 1,
    /// Eq. 10 everywhere.
    Global = 2,
    /// PWM + PID baseline ([`pwm`]): not the paper's; the common industrial approach,
    /// for comparison. Ignores the deactivation rule, the boundary layer and the load
    /// estimate (it has its own dead band and integrator).
    PwmPid = 3,
}

impl Law {
    /// From the integer code (FMI Integer/Enumeration).
    pub fn from_i32(v: i32) -> Option<Law> {
        match v {
            0 => Some(Law::Combined),
            1 => Some(Law::Local),
            2 => Some(Law::Global),
            3 => Some(Law::PwmPid),
            _ => None,
        }
    }
}

/// What the controller did this sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i32)]
pub enum Mode {
    /// A deactivation rule holds: w = 0.
    Deactivated = 0,
    /// w = w1 (local law).
    Local = 1,
    /// w = w2 (global law).
    Global = 2,
    /// Sensor/reference fault (or recovery not yet complete): valves held closed.
    Fault = 3,
    /// w from the PWM + PID baseline ([`Law::PwmPid`]).
    Pwm = 4,
}

/// Full controller configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config<R = f64> {
    /// Model and tuning parameters.
    pub params: Params<R>,
    /// Law. Default [`Law::Combined`] (the paper's proposal, eq. 14).
    pub law: Law,
    /// Deactivation rule. Default [`DeactivationMode::PositionHysteresis`]: the paper's
    /// position rule gives the accuracy, the hysteresis removes the chattering at the
    /// band edge that the paper reports (Fig. 7).
    pub deactivation: DeactivationMode,
    /// Lyapunov rule: deactivate if V1 ≤ c1 [-]. Default 1.76e-3: the smallest V1 of a rest
    /// state 0.1 mm from x1* over the stroke ([`deactivation::rest_offset_levels`], reached
    /// at x1* = 0). The paper's 300 is not an SI value: V1 ≤ 300 holds along the whole
    /// stroke at rest and would switch the controller off everywhere.
    pub c1: R,
    /// Lyapunov rule: deactivate if V2 ≤ c2 [J]. Default 0.084: the smallest V2 of a rest
    /// state 0.1 mm from x1* over the stroke (reached at x1* = 25 mm); elsewhere the V2
    /// band is narrower, so the rule never deactivates further than 0.1 mm at rest. (The
    /// paper's 20 is a ±0.9 to 1.5 mm band.)
    pub c2: R,
    /// Position rule band [m]: deactivate if |x1 − x1*| ≤ band. Default 0.04e-3, the
    /// paper's 0.4·10⁻⁴ (section IV.B).
    pub band: R,
    /// Hysteresis rule: enter the deactivated hold once |x1 − x1*| ≤ band_enter [m].
    /// Default 0.1e-3: a few 1 ms pulses (0.01-0.06 mm each) inside the 0.2 mm spec.
    pub band_enter: R,
    /// Hysteresis rule: leave the hold only once |x1 − x1*| > band_leave [m]. Default
    /// 0.18e-3: inside the 0.2 mm steady-error spec, and wide enough that the settling
    /// piston (about 140 rad/s air spring) does not re-trigger the valves.
    pub band_leave: R,
    /// Hysteresis rule on a moving set point: while x1* moves (it changed by more than
    /// [`SP_TOL`] since the previous sample, e.g. on a ramp), band_enter and band_leave are
    /// scaled by this factor [-], in (0, 1]. Default 0.5 (`adaptive` only). Why (issue 8): tracking a ramp
    /// inside the full bands leaves the piston anywhere up to band_leave behind when the ramp
    /// stops, so the hold that follows often starts with a correction pulse; with half the
    /// bands on the ramp the hold starts well inside band_leave.
    pub ramp_band_scale: R,
    /// Minimum dwell [s]: a new valve state is not taken before the current one has been
    /// held this long (rounded up to whole samples). Default 0 (off).
    pub min_dwell: R,
    /// Velocity filter double pole [rad/s] (section IV.A: −40 rad/s). Default 40.
    pub velocity_pole: R,
    /// Position plausibility margin [m]: position must lie in
    /// [−pos_margin, stroke + pos_margin]. Default 1e-3. Must be < V0/A (V stays > 0).
    pub pos_margin: R,
    /// Lowest plausible absolute pressure [Pa]. Default 0.5e5 (half an atmosphere; the
    /// chamber vents to ambient 1.095e5, so anything below is a sensor fault).
    pub p_min: R,
    /// Highest plausible absolute pressure [Pa]. Default 12e5 (supply 9.5e5 plus margin).
    pub p_max: R,
    /// Stale limit (samples): fault if `Measurement::age > max_age`. Default 5.
    pub max_age: u32,
    /// Stuck-pressure detector (samples), 0 = off. Default 20. Fault if the pressure is
    /// bit-identical for this many consecutive samples while the same valve has been
    /// commanded open for longer than `valve_dead_time` and the pressure is between
    /// 1.05·P0 and 0.95·PS. An open valve moves the pressure by about 1 kPa per sample
    /// (a few ADC counts) in that window, so a real sensor changes; a noise-free
    /// simulation at rest has the valves closed and cannot trigger it, and near P0/PS
    /// (where the flow can vanish) it is not evaluated.
    /// The same count also applies to the position: bit-identical for this many samples
    /// while a valve has been open longer than the dead time is a stuck sensor, unless the
    /// piston is within `stop_margin` of an end stop (where it rests legitimately).
    pub stuck_samples: u32,
    /// Spike detector [m]: fault if the position moves more than this in one sample;
    /// 0 = off. Default 1e-3 (1 m/s; the piston's fastest moves are about 0.3 mm per sample).
    pub max_position_jump: R,
    /// Spike detector [Pa]: fault if the pressure moves more than this in one sample;
    /// 0 = off. Default 1e5 (filling changes it by about 1 kPa per sample, a fast stroke
    /// by a few kPa through the volume).
    pub max_pressure_jump: R,
    /// End-stop margin of the stuck-position detector [m]. Default 0.5e-3.
    pub stop_margin: R,
    /// Valve dead time assumed by the stuck detector [s]. Default 1e-3 (section IV.A).
    pub valve_dead_time: R,
    /// Recovery: consecutive good samples before leaving the fault hold. Default 10.
    /// The velocity filter restarts at rest on the recovery sample.
    pub recovery_samples: u32,
    /// Adaptive load model ([`adapt`], issue 8): learn the clutch load online at rest and
    /// use the estimate in the switched laws (Combined, Local, Global) wherever fl
    /// appears (x3*, z3, s, V2). Default false (the paper's laws with the nominal fl).
    /// The one switch of the adaptive controller: the fields below that it names start at
    /// their tuned values and act only while it is on ([`Config::active`]).
    ///
    /// What the stability arguments still give, honestly: the laws are the paper's laws
    /// with a different fl. While the estimate is frozen (no rest sample, or learning
    /// finished) the paper's arguments (V2 non-increasing for the global law; the local
    /// construction, with the caveat noted in [`local`]) apply unchanged to the
    /// *estimated* model; they say nothing about the true plant beyond that. The estimate
    /// changes only at rest, with the valves closed, by a bounded amount per sample and
    /// within ±`adapt_bound`; no proof of convergence of the combined learning-and-control
    /// loop is claimed. The closed-loop tests (tests/adaptive.rs) are the evidence.
    pub adaptive: bool,
    /// Load estimate gain per rest sample [-], in (0, 1]. Default 0.1 (time constant
    /// 10 samples).
    pub adapt_gain: R,
    /// Rest detection: valves closed for longer than `valve_dead_time` + `adapt_settle`,
    /// and the position within ±`adapt_pos_tol` for as many samples [s]. Default 0.02
    /// (the closed-valve air spring, about 140 rad/s with damping about 0.7, has settled).
    pub adapt_settle: R,
    /// Rest detection position tolerance [m]: the position must stay within ±adapt_pos_tol
    /// of where the still window began. Default 50e-6 (3.5σ of the difference of two
    /// samples with 10 µm noise; 2.5 mm/s at most over 20 ms, D·v = 5 N).
    pub adapt_pos_tol: R,
    /// Also learn in steady motion (issue 8: holds after a fast move may be too short to
    /// rest, but the move crosses the set point at a nearly constant velocity): while one
    /// valve state has been held `adapt_move_settle` and |velocity estimate| ≤
    /// `adapt_move_v_max`, fl(x1) = A·(p − P0) − D·x2 is used with half the gain.
    /// Default true (`adaptive` only).
    pub adapt_moving: bool,
    /// Steady-motion learning: valve state held at least this long [s]. Default 0.15
    /// (the −40 rad/s velocity filter has converged to a constant velocity).
    pub adapt_move_settle: R,
    /// Steady-motion learning: |velocity estimate| bound [m/s]. Default 0.1 (above the fastest
    /// full-valve move, so the whole steady part of each move is learnt).
    pub adapt_move_v_max: R,
    /// Bound on each knot correction [N]. Default 2000 (50 % of the nominal Kl = 4000 N,
    /// the load's plateau). The parametric weights are bounded by 2·adapt_bound.
    pub adapt_bound: R,
    /// Parametric load correction ([`adapt::basis`], issue 8): every learning sample (rest
    /// and steady motion) also updates a weighted least-squares fit of three smooth basis
    /// functions over the whole stroke, and the knots learn only what that fit leaves.
    /// Why: the knots see data at a few rest positions only; a single rest point fixes one
    /// combination of its two knots and leaves the other free, so a knot not yet learnt
    /// (still at the nominal, 1000 N off for a 30 % plant) mirrors its error into the
    /// learnt one (up to ±650 N). Default true (`adaptive` only).
    pub adapt_param: bool,
    /// Forgetting factor of the parametric fit per learning sample [-], in (0, 1].
    /// Default 0.9995 (a memory of about 2000 samples: two clutch sequences).
    pub adapt_forget: R,
    /// No learning within this distance of the end stops [m] (the stop force is not the
    /// load there). Default 0.5e-3.
    pub adapt_margin: R,
    /// A rest (or a still piston) counts as at an end stop only within this distance of it
    /// [m]; rests between this and `adapt_margin` learn as free rests. Default 50e-6. Why (issue 8): the stops are hard (the piston touches at exactly 0 or
    /// stroke, read within the position noise), and the 24 mm hold's overshoot stops at
    /// 24.5-24.9 mm: with the margin as the test its accurate rest force was discarded, the
    /// set-point integral stepped by `adapt_stop_step` as if at the stop, and the upper-stop
    /// bound was applied to a piston still decelerating (5 samples within ±adapt_pos_tol
    /// pass at up to 10 mm/s), lowering the load at 24 mm by 100-350 N.
    pub adapt_stop_tol: R,
    /// Boundary layer on the switching variable [J]: w = 0 while |z3| (local law) or |s|
    /// (global law) ≤ boundary_layer, against limit cycles. Default 0.3 (`adaptive` only;
    /// the paper's laws have none). One sample of full valve flow moves x3 by R·T0·Umax·Ts = 0.253 J, and the
    /// 1 ms valve dead time makes the shortest correction two samples (0.5 J), so 0.3 J
    /// (a band of 0.6 J, wider than that correction) stops the holds from chattering;
    /// it is 0.05-0.07 mm of rest position on the global law.
    pub boundary_layer: R,
    /// Boundary layer leave level [J] (hysteresis): once inside ±boundary_layer, the valves
    /// stay closed until |z3| or |s| > boundary_layer_leave (values below boundary_layer
    /// act as boundary_layer). Default 0.6 (`adaptive` only). Why: with 1 kPa of pressure
    /// noise x3 = p·V is noisy by 0.15-0.45 J per sample, and a plain layer of 0.3 J chattered
    /// on it before the air was averaged and tracked; measured since, alone it makes no
    /// difference, but removing it with the pruned mechanisms pushed a hold past 0.2 mm
    /// (docs/experiments/adaptive-mechanisms.md).
    pub boundary_layer_leave: R,
    /// Closed-valve air averaging: while both valves have been closed for longer than
    /// `valve_dead_time`, the laws (and the load estimator) use the mean of x3 = p·V since
    /// then instead of the single sample (x3 is constant with closed valves, eq. 2).
    /// Default true (`adaptive` only).
    pub x3_average: bool,
    /// Closed-valve rest prediction (issue 8): while both valves have been closed for longer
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
    /// not need (issue 8: the pulse after the 24 -> 16 mm move), and one coasting through the
    /// band to a rest outside it is deactivated until it has left band_leave. Default true (`adaptive` only).
    pub rest_predict: bool,
    /// Learning tolerance [N]: while at rest and the estimate still moves by more than
    /// this (|error| of an update), the valves are held closed so the law acts on a
    /// settled estimate. Default 10.
    pub adapt_tol: R,
    /// Extra step [N] applied once per rest phase at an end stop, to the estimate at x1*
    /// (away from the stop): the stop force hides the load, only its sign is known.
    /// Default 300.
    pub adapt_stop_step: R,
    /// Set-point integral action (issue 8, `adaptive` only): a bounded load offset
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
    pub adapt_integral: bool,
    /// Rest samples between two integral steps [s] (the first comes 5 samples into a rest
    /// phase). Default 0.025.
    pub adapt_integral_period: R,
    /// Set-point integral step from the measured rest force (issue 8, with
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
    /// Timed correction pulse (issue 8, `adaptive` and `rest_predict` only): when a law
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
    /// Set-point memory (issue 8, `adaptive` with `adapt_integral` only): when a hold at
    /// which the piston rested within band_leave of x1* ends (x1* held at least
    /// [`SP_MEMORY_HOLD`]), the load estimate at that x1* is remembered
    /// ([`adapt::SetPointMemory`], the last [`adapt::SP_MEMORY`] set points); when a later
    /// step of x1* (by more than [`SP_STEP`]) lands within [`SP_MEMORY_TOL`] of one, the
    /// set-point integral offset starts at the remembered value instead of 0, so the laws
    /// aim with the load measured there rather than with the curve the moves in between
    /// have learnt. Not after ramps (a ramp's end continues the curve the ramp was tracked
    /// with; switching the set-point load there would kick the hold's first samples).
    /// Default true (`adaptive` only).
    pub sp_memory: bool,
    /// Open-valve x3 tracking (issue 8, `adaptive` only): while one valve has been open
    /// for longer than the dead time, the laws take x3 from a line fitted to this
    /// opening's measured x3 ([`filter::X3Track`], about 16 samples of memory) instead of
    /// the newest sample. Why: the closing decision at the end of a move is the switching
    /// function entering the 0.3 J boundary layer, and one x3 sample carries 0.35 J of
    /// pressure noise (1 kPa): the exhaust closed on a noise dip up to 0.15 mm early, a
    /// rest inside the band the hysteresis then held, and the integral step corrected it
    /// with a pulse while holding (the 16 mm hold's misses). Default true (`adaptive` only).
    pub x3_track: bool,
    /// Reference preview horizon [s] (rounded up to whole samples), for
    /// [`Controller::step_with_preview`], whose third argument is x1* this far ahead.
    /// Default 0 (off: the preview is ignored). While x1* moves by ramp steps (more than
    /// [`SP_TOL`], at most half of [`SP_STEP`] per sample: 50 mm/s at 1 kHz) the laws
    /// track the previewed x1*, at most this many ramp steps ahead and in the ramp's
    /// direction, the lead built up over the ramp's first samples; on a hold or at a step
    /// x1* itself. A step inside the horizon is not anticipated: the laws' reference then
    /// stays at the last point the preview showed on the ramp until x1* reaches it. x1* must
    /// arrive every sample (held over longer communication steps it is a staircase, not a
    /// ramp, and the preview is not used). Why (issue 8): on/off valves track a ramp by pulses, and
    /// without a preview the ramp's last sample is one more ramp sample, so its pulse (or
    /// the correction of the piston's lag behind the ramp) falls into the hold that
    /// follows. With the preview the laws reach the ramp's end this much earlier and the
    /// hold starts settled. The transmission controller that plans a slip ramp knows it.
    pub ref_preview: R,
    /// PWM period of [`Law::PwmPid`] [s] (rounded up to whole samples). Default 0.01.
    pub pwm_period: R,
    /// PID proportional gain [1/m] (duty per metre of error). Default 1000.
    pub pid_kp: R,
    /// PID integral gain [1/(m·s)]. Default 0.
    pub pid_ki: R,
    /// PID derivative gain on the velocity estimate [s/m]. Default 10.
    pub pid_kd: R,
    /// PID dead band on |x1 − x1*| [m]. Default 0.05e-3.
    pub pid_deadband: R,
    /// Gain factor on exhaust duties [-] (venting is slower than filling). Default 2.
    pub pid_exhaust_scale: R,
    /// Integrator bound, in duty units [-]. Default 0.3.
    pub pid_i_max: R,
}

impl Default for Config<f64> {
    fn default() -> Self {
        Config {
            params: Params::default(),
            law: Law::Combined,
            deactivation: DeactivationMode::PositionHysteresis,
            c1: 1.76e-3,
            c2: 0.084,
            band: 0.04e-3,
            band_enter: 0.1e-3,
            band_leave: 0.18e-3,
            ramp_band_scale: 0.5,
            min_dwell: 0.0,
            velocity_pole: 40.0,
            pos_margin: 1e-3,
            p_min: 0.5e5,
            p_max: 12e5,
            max_age: 5,
            stuck_samples: 20,
            max_position_jump: 1e-3,
            max_pressure_jump: 1e5,
            stop_margin: 0.5e-3,
            valve_dead_time: 1e-3,
            recovery_samples: 10,
            adaptive: false,
            adapt_gain: 0.1,
            adapt_settle: 0.02,
            adapt_pos_tol: 50e-6,
            adapt_moving: true,
            adapt_move_settle: 0.15,
            adapt_move_v_max: 0.1,
            adapt_bound: 2000.0,
            adapt_param: true,
            adapt_forget: 0.9995,
            adapt_margin: 0.5e-3,
            adapt_stop_tol: 50e-6,
            boundary_layer: 0.3,
            boundary_layer_leave: 0.6,
            x3_average: true,
            rest_predict: true,
            adapt_tol: 10.0,
            adapt_stop_step: 300.0,
            adapt_integral: true,
            adapt_integral_period: 0.025,
            adapt_integral_force: true,
            correction_pulse: true,
            sp_memory: true,
            x3_track: true,
            ref_preview: 0.0,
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

impl Config<f64> {
    /// The adaptive controller: the defaults with `adaptive = true`. Every mechanism of it
    /// (load learning, set-point integral and memory, boundary layer, air averaging and
    /// tracking, rest prediction, correction pulse, ramp bands) starts at its tuned value in
    /// [`Config::default`] and acts only while `adaptive` is on ([`Config::active`]).
    pub fn adaptive() -> Config {
        Config { adaptive: true, ..Config::default() }
    }

    /// The PWM + PID baseline with its default tuning.
    pub fn pwm_pid() -> Config {
        Config { law: Law::PwmPid, ..Config::default() }
    }
}

/// A change of x1* by more than this is a step (a new move), not a ramp [m]
/// ([`Config::sp_memory`]).
pub const SP_STEP: f64 = 0.1e-3;

/// Set-point memory: a set point within this of a remembered one is the same [m].
pub const SP_MEMORY_TOL: f64 = 20e-6;

/// Set-point memory: a hold is remembered only if x1* was held this long [s].
pub const SP_MEMORY_HOLD: f64 = 0.05;

/// Averaged air samples before a boundary-layer hold may end (noise of the mean).
const MIN_LAYER_SAMPLES: u32 = 4;

/// Timed correction pulse ([`Config::correction_pulse`]): largest distance of the predicted
/// rest from x1* [m] for which an opening is timed (further off, the laws move the piston).
pub const PULSE_RANGE: f64 = 1e-3;

/// Timed correction pulse: most samples of one pulse (50 ms: 1.3 mm of exhaust at 16 mm).
pub const PULSE_MAX: u32 = 50;

/// Set-point tolerance of the integral action [m]: x1* moving further than this from the
/// set point the bias belongs to resets the bias (a new hold, or a ramp).
pub const SP_TOL: f64 = 1e-6;

/// Rest samples before the first integral step of a rest phase (the data update at the
/// rest position has settled).
const SP_FIRST: u32 = 5;

/// Samples with the position still (±`adapt_pos_tol`) before the upper-stop load bound is
/// used (the piston has stopped against the stop, its velocity is zero).
const STOP_STILL: u32 = 5;

/// Margin of the upper-stop load bound [N]: 3σ of 1 kPa of pressure noise on A (37 N), so
/// that noise alone does not walk the estimate down while the piston sits at the stop.
const STOP_FORCE_MARGIN: f64 = 40.0;

/// Largest duration, in samples, accepted for dwell and dead time.
const MAX_SAMPLES: f64 = 1.0e6;

impl<R: Real> Config<R> {
    /// The same configuration in another float type (each value rounded to the nearest;
    /// [`Controller::new`] validates the result too, so an f64 value beyond the f32 range
    /// is refused rather than computed with as ±∞).
    pub fn cast<S: Real>(&self) -> Config<S> {
        Config {
            params: self.params.cast(),
            law: self.law,
            deactivation: self.deactivation,
            c1: S::of(self.c1.to_f64()),
            c2: S::of(self.c2.to_f64()),
            band: S::of(self.band.to_f64()),
            band_enter: S::of(self.band_enter.to_f64()),
            band_leave: S::of(self.band_leave.to_f64()),
            ramp_band_scale: S::of(self.ramp_band_scale.to_f64()),
            min_dwell: S::of(self.min_dwell.to_f64()),
            velocity_pole: S::of(self.velocity_pole.to_f64()),
            pos_margin: S::of(self.pos_margin.to_f64()),
            p_min: S::of(self.p_min.to_f64()),
            p_max: S::of(self.p_max.to_f64()),
            max_age: self.max_age,
            stuck_samples: self.stuck_samples,
            max_position_jump: S::of(self.max_position_jump.to_f64()),
            max_pressure_jump: S::of(self.max_pressure_jump.to_f64()),
            stop_margin: S::of(self.stop_margin.to_f64()),
            valve_dead_time: S::of(self.valve_dead_time.to_f64()),
            recovery_samples: self.recovery_samples,
            adaptive: self.adaptive,
            adapt_gain: S::of(self.adapt_gain.to_f64()),
            adapt_settle: S::of(self.adapt_settle.to_f64()),
            adapt_pos_tol: S::of(self.adapt_pos_tol.to_f64()),
            adapt_moving: self.adapt_moving,
            adapt_move_settle: S::of(self.adapt_move_settle.to_f64()),
            adapt_move_v_max: S::of(self.adapt_move_v_max.to_f64()),
            adapt_bound: S::of(self.adapt_bound.to_f64()),
            adapt_param: self.adapt_param,
            adapt_forget: S::of(self.adapt_forget.to_f64()),
            adapt_margin: S::of(self.adapt_margin.to_f64()),
            adapt_stop_tol: S::of(self.adapt_stop_tol.to_f64()),
            boundary_layer: S::of(self.boundary_layer.to_f64()),
            boundary_layer_leave: S::of(self.boundary_layer_leave.to_f64()),
            x3_average: self.x3_average,
            rest_predict: self.rest_predict,
            adapt_tol: S::of(self.adapt_tol.to_f64()),
            adapt_stop_step: S::of(self.adapt_stop_step.to_f64()),
            adapt_integral: self.adapt_integral,
            adapt_integral_period: S::of(self.adapt_integral_period.to_f64()),
            adapt_integral_force: self.adapt_integral_force,
            correction_pulse: self.correction_pulse,
            sp_memory: self.sp_memory,
            x3_track: self.x3_track,
            ref_preview: S::of(self.ref_preview.to_f64()),
            pwm_period: S::of(self.pwm_period.to_f64()),
            pid_kp: S::of(self.pid_kp.to_f64()),
            pid_ki: S::of(self.pid_ki.to_f64()),
            pid_kd: S::of(self.pid_kd.to_f64()),
            pid_deadband: S::of(self.pid_deadband.to_f64()),
            pid_exhaust_scale: S::of(self.pid_exhaust_scale.to_f64()),
            pid_i_max: S::of(self.pid_i_max.to_f64()),
        }
    }

    /// Check every field; the error names the first bad one.
    /// The configuration the controller runs. With `adaptive` off (or the PWM + PID law,
    /// which learns nothing) none of the adaptive controller's mechanisms acts, whatever
    /// their values: the paper's laws exactly. With `adaptive` on, the configuration itself.
    pub fn active(&self) -> Config<R> {
        if self.adaptive && self.law != Law::PwmPid {
            return *self;
        }
        Config {
            adaptive: false,
            adapt_moving: false,
            adapt_param: false,
            adapt_integral: false,
            adapt_integral_force: false,
            boundary_layer: R::ZERO,
            boundary_layer_leave: R::ZERO,
            x3_average: false,
            x3_track: false,
            rest_predict: false,
            ramp_band_scale: R::ONE,
            correction_pulse: false,
            sp_memory: false,
            ..*self
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params.validate()?;
        non_negative("c1", self.c1)?;
        non_negative("c2", self.c2)?;
        non_negative("band", self.band)?;
        non_negative("band_enter", self.band_enter)?;
        non_negative("band_leave", self.band_leave)?;
        if self.band_leave < self.band_enter {
            return Err(ConfigError::new("band_leave", "must be >= band_enter"));
        }
        positive("ramp_band_scale", self.ramp_band_scale)?;
        if self.ramp_band_scale > R::ONE {
            return Err(ConfigError::new("ramp_band_scale", "must be <= 1"));
        }
        non_negative("min_dwell", self.min_dwell)?;
        if self.min_dwell / self.params.Ts > R::of(MAX_SAMPLES) {
            return Err(ConfigError::new("min_dwell", "must be <= 1e6 samples"));
        }
        non_negative("ref_preview", self.ref_preview)?;
        if self.ref_preview / self.params.Ts > R::of(MAX_SAMPLES) {
            return Err(ConfigError::new("ref_preview", "must be <= 1e6 samples"));
        }
        positive("velocity_pole", self.velocity_pole)?;
        non_negative("pos_margin", self.pos_margin)?;
        if self.pos_margin >= self.params.V0 / self.params.A {
            return Err(ConfigError::new("pos_margin", "must be < V0/A (volume must stay > 0)"));
        }
        error::finite("p_min", self.p_min)?;
        positive("p_max", self.p_max)?;
        if self.p_max <= self.p_min {
            return Err(ConfigError::new("p_max", "must be > p_min"));
        }
        non_negative("max_position_jump", self.max_position_jump)?;
        non_negative("max_pressure_jump", self.max_pressure_jump)?;
        non_negative("stop_margin", self.stop_margin)?;
        non_negative("valve_dead_time", self.valve_dead_time)?;
        if self.valve_dead_time / self.params.Ts > R::of(MAX_SAMPLES) {
            return Err(ConfigError::new("valve_dead_time", "must be <= 1e6 samples"));
        }
        if self.recovery_samples == 0 {
            return Err(ConfigError::new("recovery_samples", "must be >= 1"));
        }
        positive("adapt_gain", self.adapt_gain)?;
        if self.adapt_gain > R::ONE {
            return Err(ConfigError::new("adapt_gain", "must be <= 1"));
        }
        non_negative("adapt_settle", self.adapt_settle)?;
        if self.adapt_settle / self.params.Ts > R::of(MAX_SAMPLES) {
            return Err(ConfigError::new("adapt_settle", "must be <= 1e6 samples"));
        }
        non_negative("adapt_pos_tol", self.adapt_pos_tol)?;
        non_negative("adapt_move_settle", self.adapt_move_settle)?;
        if self.adapt_move_settle / self.params.Ts > R::of(MAX_SAMPLES) {
            return Err(ConfigError::new("adapt_move_settle", "must be <= 1e6 samples"));
        }
        non_negative("adapt_move_v_max", self.adapt_move_v_max)?;
        non_negative("adapt_bound", self.adapt_bound)?;
        positive("adapt_forget", self.adapt_forget)?;
        if self.adapt_forget > R::ONE {
            return Err(ConfigError::new("adapt_forget", "must be <= 1"));
        }
        non_negative("adapt_margin", self.adapt_margin)?;
        non_negative("adapt_stop_tol", self.adapt_stop_tol)?;
        non_negative("boundary_layer", self.boundary_layer)?;
        non_negative("boundary_layer_leave", self.boundary_layer_leave)?;
        non_negative("adapt_tol", self.adapt_tol)?;
        non_negative("adapt_stop_step", self.adapt_stop_step)?;
        non_negative("adapt_integral_period", self.adapt_integral_period)?;
        if self.adapt_integral_period / self.params.Ts > R::of(MAX_SAMPLES) {
            return Err(ConfigError::new("adapt_integral_period", "must be <= 1e6 samples"));
        }
        positive("pwm_period", self.pwm_period)?;
        if self.pwm_period / self.params.Ts > R::of(MAX_SAMPLES) {
            return Err(ConfigError::new("pwm_period", "must be <= 1e6 samples"));
        }
        error::finite("pid_kp", self.pid_kp)?;
        error::finite("pid_ki", self.pid_ki)?;
        error::finite("pid_kd", self.pid_kd)?;
        non_negative("pid_deadband", self.pid_deadband)?;
        non_negative("pid_exhaust_scale", self.pid_exhaust_scale)?;
        non_negative("pid_i_max", self.pid_i_max)?;
        Ok(())
    }
}

/// One sample of the sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<R = f64> {
    /// Piston position x1 [m].
    pub position: R,
    /// Chamber pressure, absolute [Pa].
    pub pressure: R,
    /// Samples since the sensor values were last refreshed (0 = fresh). The FMU passes
    /// 0; firmware passes the ADC's age.
    pub age: u32,
}

/// Result of one [`Controller::step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<R = f64> {
    /// Valve command to apply for the next period.
    pub valve: Valve,
    /// Flow demand of the law after deactivation [kg/s] ∈ {−Umax, 0, Umax}; 0 in a fault.
    /// `valve` differs from it only while a minimum dwell holds the previous state.
    pub w: R,
    /// What decided w.
    pub mode: Mode,
    /// V1 (eq. 6) of the estimated state [-]; 0 in a fault.
    pub V1: R,
    /// V2 (eq. 12) of the estimated state [J]; 0 in a fault.
    pub V2: R,
    /// Filtered velocity estimate [m/s]; 0 in a fault.
    pub velocity_est: R,
    /// x3 = p·V(x1) from the measurements [J]; 0 if not computable.
    pub x3_est: R,
    /// Individual valve transitions so far (saturating).
    pub switch_count: u32,
    /// The fault holding the valves closed, if any.
    pub fault: Option<FaultCode>,
    /// The reference used, after clamping to [0, stroke] [m] (0 if it was invalid).
    pub x1_ref: R,
    /// eps(x1*) used for the Ω1 test [-].
    pub eps: R,
    /// Load used by the law at x1* [N]: the estimate if `adaptive`, else the nominal fl.
    pub fl_ref: R,
    /// True if this sample updated the load estimate (a rest sample, `adaptive` only).
    pub learning: bool,
}

impl<R: Real> Output<R> {
    /// The same output with every value widened to f64 (exact).
    pub fn to_f64(&self) -> Output<f64> {
        Output {
            valve: self.valve,
            w: self.w.to_f64(),
            mode: self.mode,
            V1: self.V1.to_f64(),
            V2: self.V2.to_f64(),
            velocity_est: self.velocity_est.to_f64(),
            x3_est: self.x3_est.to_f64(),
            switch_count: self.switch_count,
            fault: self.fault,
            x1_ref: self.x1_ref.to_f64(),
            eps: self.eps.to_f64(),
            fl_ref: self.fl_ref.to_f64(),
            learning: self.learning,
        }
    }
}

/// Every dynamic field of a [`Controller`], as plain scalars (for FMU-state save and
/// serialisation). `restore(state())` is the identity. Always f64: an f32 controller's values
/// widen exactly and narrow back to the same bits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerState {
    /// Velocity filter: filtered position [m].
    pub filter_x: f64,
    /// Velocity filter: velocity estimate [m/s].
    pub filter_v: f64,
    /// Velocity filter initialised.
    pub filter_ready: bool,
    /// Applied valve ([`Valve::code`]).
    pub valve: i32,
    /// Samples the applied valve has been held.
    pub valve_held: u32,
    /// Individual valve transitions so far.
    pub switch_count: u32,
    /// Hysteresis deactivation latched.
    pub deact_latched: bool,
    /// Active fault code (0 = none).
    pub fault: i32,
    /// Consecutive good samples during recovery.
    pub good_count: u32,
    /// Last pressure sample [Pa] (NaN before the first).
    pub prev_pressure: f64,
    /// Consecutive samples of bit-identical pressure with a valve open.
    pub stuck_count: u32,
    /// Last position sample [m] (NaN before the first).
    pub prev_position: f64,
    /// The clamped x1* of the previous sample [m] (NaN before the first): a moving set point.
    pub prev_ref: f64,
    /// Consecutive samples of bit-identical position with a valve open, off the stops.
    pub stuck_position_count: u32,
    /// Load estimate: corrections at the knots [N] ([`LoadEstimate::c`]).
    pub load_c: [f64; adapt::KNOTS],
    /// Load estimate: parametric weights [N] ([`LoadEstimate::theta`]).
    pub load_theta: [f64; adapt::BASIS],
    /// Load estimate: information matrix of the parametric fit ([`LoadEstimate::info`]).
    pub load_info: [f64; 6],
    /// Load estimate: right-hand side of the parametric fit [N] ([`LoadEstimate::rhs`]).
    pub load_rhs: [f64; adapt::BASIS],
    /// Rest detector: consecutive samples within the position tolerance.
    pub rest_still: u32,
    /// Rest detector: consecutive informative samples.
    pub rest_n: u32,
    /// Rest detector: position at the start of the still window [m].
    pub rest_anchor: f64,
    /// Closed-valve air averaging: mean of x3 [J].
    pub x3_mean: f64,
    /// Closed-valve air averaging: number of samples.
    pub x3_n: u32,
    /// Open-valve x3 tracking ([`filter::X3Track`]): the weighted sums S0, S1, S2, Sy, Sty.
    pub x3_track_s: [f64; 5],
    /// Open-valve x3 tracking: the opening's first sample [J].
    pub x3_track_y0: f64,
    /// Open-valve x3 tracking: samples in the fit.
    pub x3_track_n: u32,
    /// Boundary-layer hold active.
    pub layer_off: bool,
    /// PWM baseline: sample index in the period.
    pub pwm_phase: u32,
    /// PWM baseline: open samples of the current period.
    pub pwm_on: u32,
    /// PWM baseline: direction of the current period (1, −1, 0).
    pub pwm_dir: i32,
    /// PWM baseline: integrator [-].
    pub pid_integral: f64,
    /// Set-point integral action: load offset at x1* [N] (`adapt_integral`).
    pub sp_bias: f64,
    /// Set-point integral action: the x1* the offset belongs to [m] (−1: none).
    pub sp_ref: f64,
    /// Set-point integral action: the piston has rested in this hold (the set-point load
    /// is frozen against data updates from then on).
    pub sp_engaged: bool,
    /// Set-point memory: remembered set points [m] ([`SetPointMemory::x`]).
    pub mem_x: [f64; adapt::SP_MEMORY],
    /// Set-point memory: remembered loads [N] ([`SetPointMemory::f`]).
    pub mem_f: [f64; adapt::SP_MEMORY],
    /// Set-point memory: entry time stamps (0 empty).
    pub mem_age: [u32; adapt::SP_MEMORY],
    /// Set-point memory: stores so far.
    pub mem_clock: u32,
    /// Set-point memory: the piston's last rest in this hold was within band_leave.
    pub hold_rested: bool,
    /// Samples x1* has been held.
    pub sp_held: u32,
    /// Timed correction pulse: samples left (`correction_pulse`).
    pub pulse_left: u32,
    /// Timed correction pulse: direction (1 supply, −1 exhaust, 0 none).
    pub pulse_dir: i32,
    /// Set-point integral: the current rest phase has had its force step.
    pub rest_forced: bool,
    /// Reference preview: x1* as given at the previous sample [m] (NaN before the first).
    pub prev_ref_in: f64,
    /// Reference preview: the lead of the laws' reference over x1* [m] (signed).
    pub preview_lead: f64,
}

/// The controller. `Copy` on purpose: the FMU previews a sample on a copy.
#[derive(Clone, Copy, Debug)]
pub struct Controller<R = f64> {
    /// The configuration as given (f64), for [`Controller::config`] and the constructor.
    cfg64: Config,
    /// The same in the controller's float type, used by every sample.
    cfg: Config<R>,
    eps: EpsTable<R>,
    thresholds: Thresholds<R>,
    dwell_samples: u32,
    dead_samples: u32,
    filter: VelocityFilter<R>,
    driver: ValveDriver,
    deact_latched: bool,
    /// Faults stage: the limits (from `cfg`) and the monitor's state.
    limits: Limits<R>,
    faults: FaultMonitor<R>,
    prev_ref: R,
    settle_samples: u32,
    move_samples: u32,
    /// Observer stage, air: what it does (from `cfg`) and its state.
    air_cfg: AirConfig,
    air: AirObserver<R>,
    layer_off: bool,
    load: LoadEstimate<R>,
    rest: RestDetector<R>,
    pwm_gains: PwmGains<R>,
    pwm: PwmPid<R>,
    sp_bias: R,
    sp_ref: R,
    sp_engaged: bool,
    /// Set-point memory ([`Config::sp_memory`]).
    memory: SetPointMemory<R>,
    /// The piston rested within band_leave of x1* in this hold (its last rest).
    hold_rested: bool,
    /// Samples x1* has been held (saturating).
    sp_held: u32,
    memory_hold_samples: u32,
    pulse_left: u32,
    pulse_dir: i32,
    /// The current rest phase has had its force step (Config::adapt_integral_force).
    rest_forced: bool,
    /// Reference preview ([`Config::ref_preview`]): horizon [samples], x1* as given at
    /// the previous sample, the lead of the laws' reference over x1* (signed).
    preview_samples: u32,
    preview: Preview<R>,
    integral_samples: u32,
    /// Parameter products and quotients used every sample (from `cfg`).
    consts: Consts<R>,
    /// Values that depend only on x1* (derived state, see [`cache`]): not in
    /// [`ControllerState`]; `restore` invalidates it.
    setpoint: SetPoint<R>,
    /// Compute V1, V2 and fl_ref every sample (default) or only when the decision needs
    /// them ([`Controller::set_full_outputs`]).
    full_outputs: bool,
}

/// ceil(t/ts) as u32 (inputs validated: finite, ≥ 0, ≤ 1e6 samples).
fn samples(t: f64, ts: f64) -> u32 {
    // The tiny subtraction keeps exact multiples (e.g. 3 ms / 1 ms) from rounding up.
    libm::ceil(t / ts - 1e-9).max(0.0) as u32
}

impl<R: Real> Controller<R> {
    /// Validate `cfg` and build the controller, tabulating eps over the stroke
    /// ([`eps::TABLE_LEN`] × [`eps::compute_eps`], bounded time).
    /// `cfg` is f64 (the FMU's parameters); the controller computes in `R` with every value
    /// rounded to `R` (which must validate as well).
    pub fn new(cfg: &Config) -> Result<Controller<R>, ConfigError> {
        cfg.validate()?;
        Controller::build(cfg, EpsTable::new(&cfg.params))
    }

    /// Validate `cfg` and build the controller around a precomputed eps table (the values
    /// [`Controller::eps_table`] of `Controller::new(cfg)` returns, e.g. computed at build
    /// time for firmware, where `new` costs about 6·10⁹ soft-float instructions). The table
    /// must belong to `cfg` (x1* = stroke·i/(TABLE_LEN−1)); that is not checked (it would
    /// cost what `new` costs), only that every value is finite and non-negative (error
    /// field `eps_table`). With the table of `new` the controller is identical to `new`'s.
    pub fn with_eps_table(cfg: &Config, table: &[f64; eps::TABLE_LEN]) -> Result<Controller<R>, ConfigError> {
        cfg.validate()?;
        if !table.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(ConfigError::new("eps_table", "values must be finite and >= 0"));
        }
        Controller::build(cfg, EpsTable::from_values(*table, cfg.params.stroke))
    }

    /// The controller for a validated `cfg64` and its eps table.
    fn build(cfg64: &Config, eps: EpsTable<R>) -> Result<Controller<R>, ConfigError> {
        let cfg: Config<R> = cfg64.cast();
        cfg.validate()?;
        // What runs: the advanced values are checked above even while they do not act.
        let cfg: Config<R> = cfg64.active().cast();
        // The same check for `new` and `with_eps_table`: a level finite in f64 may overflow R.
        if !eps.values().iter().all(|v| v.is_finite()) {
            return Err(ConfigError::new("eps_table", "eps(x1*) overflows the controller's float type"));
        }
        // Sample counts from the f64 values (the same integers whatever R is).
        let p64 = &cfg64.params;
        let cfg = &cfg;
        let p = &cfg.params;
        Ok(Controller {
            cfg64: *cfg64,
            cfg: *cfg,
            eps,
            thresholds: Thresholds {
                c1: cfg.c1,
                c2: cfg.c2,
                band: cfg.band,
                band_enter: cfg.band_enter,
                band_leave: cfg.band_leave,
            },
            dwell_samples: samples(cfg64.min_dwell, p64.Ts),
            dead_samples: samples(cfg64.valve_dead_time, p64.Ts),
            filter: VelocityFilter::new(cfg64.velocity_pole, p64.Ts),
            // Closed "since forever": the first command is not delayed by the dwell.
            driver: ValveDriver { held: u32::MAX, ..ValveDriver::default() },
            deact_latched: false,
            limits: Limits::new(cfg),
            faults: FaultMonitor::new(),
            prev_ref: R::NAN,
            settle_samples: samples(cfg64.adapt_settle, p64.Ts),
            move_samples: samples(cfg64.adapt_move_settle, p64.Ts),
            air_cfg: AirConfig { average: cfg.x3_average, track: cfg.x3_track },
            air: AirObserver::default(),
            layer_off: false,
            load: LoadEstimate::default(),
            rest: RestDetector::default(),
            pwm_gains: PwmGains {
                period: samples(cfg64.pwm_period, p64.Ts).max(1),
                ts: p.Ts,
                kp: cfg.pid_kp,
                ki: cfg.pid_ki,
                kd: cfg.pid_kd,
                deadband: cfg.pid_deadband,
                exhaust_scale: cfg.pid_exhaust_scale,
                i_max: cfg.pid_i_max,
            },
            pwm: PwmPid::default(),
            sp_bias: R::ZERO,
            sp_ref: -R::ONE,
            sp_engaged: false,
            memory: SetPointMemory::default(),
            hold_rested: false,
            sp_held: 0,
            memory_hold_samples: samples(SP_MEMORY_HOLD, p64.Ts),
            pulse_left: 0,
            pulse_dir: 0,
            rest_forced: false,
            preview_samples: samples(cfg64.ref_preview, p64.Ts),
            preview: Preview::default(),
            integral_samples: samples(cfg64.adapt_integral_period, p64.Ts).max(1),
            consts: Consts::new(p),
            setpoint: SetPoint::INVALID,
            full_outputs: true,
        })
    }

    /// `true` (the default): every [`Output`] field is computed every sample. `false`:
    /// [`Controller::step`] evaluates only what this sample's decision needs, i.e. the
    /// law's switching variable (z3 with V1 for the local and combined laws, s for the
    /// global one) and V1/V2 only for the Lyapunov deactivation, nothing of the laws while
    /// a position deactivation holds (without a boundary layer); then `Output::V1`,
    /// `Output::V2` and `Output::fl_ref` are NaN in the samples where they were not needed.
    /// Everything else (valve, w, mode, fault, eps, every state field) is bit for bit the
    /// same as with `true` (tests/golden.rs). Meant for firmware, where f64 and exp/ln are
    /// software: it saves up to one exp, one ln and their arithmetic per sample. Not part of
    /// [`ControllerState`] (a property of the instance, like its configuration).
    pub fn set_full_outputs(&mut self, full: bool) {
        self.full_outputs = full;
    }

    /// See [`Controller::set_full_outputs`].
    pub fn full_outputs(&self) -> bool {
        self.full_outputs
    }

    /// The current load estimate (all zero corrections = the nominal curve).
    pub fn load_estimate(&self) -> &LoadEstimate<R> {
        &self.load
    }

    /// Back to the nominal load curve (forget what was learnt, the set-point memory too).
    pub fn reset_load_estimate(&mut self) {
        self.load.reset();
        self.memory = SetPointMemory::default();
        // The current hold's rests were learnt into the estimate just forgotten: not to be
        // remembered when it ends.
        self.hold_rested = false;
    }

    /// Set the load estimate (e.g. one learnt earlier), each knot clamped to ±adapt_bound;
    /// non-finite knots become 0.
    #[allow(clippy::manual_clamp)]
    pub fn set_load_estimate(&mut self, est: &LoadEstimate<R>) {
        let b = self.cfg.adapt_bound;
        for (d, s) in self.load.c.iter_mut().zip(est.c.iter()) {
            *d = if s.is_finite() { s.max(-b).min(b) } else { R::ZERO };
        }
        let b2 = R::of(2.0) * b;
        for (d, s) in self.load.theta.iter_mut().zip(est.theta.iter()) {
            *d = if s.is_finite() { s.max(-b2).min(b2) } else { R::ZERO };
        }
        // The fit's sums travel as they are (non-finite ones restart the fit).
        let finite = est.info.iter().chain(est.rhs.iter()).all(|v| v.is_finite());
        self.load.info = if finite { est.info } else { [R::ZERO; 6] };
        self.load.rhs = if finite { est.rhs } else { [R::ZERO; adapt::BASIS] };
    }

    /// The configuration this controller was built from.
    pub fn config(&self) -> &Config {
        &self.cfg64
    }

    /// eps(x1*) from the table (linear interpolation, x1* clamped to the stroke).
    pub fn eps(&self, x1_ref: R) -> R {
        self.eps.eval(x1_ref)
    }

    /// The eps table (x1* = stroke·i/(TABLE_LEN−1)), in `R` widened to f64 (exact): what
    /// [`Controller::with_eps_table`] takes.
    pub fn eps_table(&self) -> [f64; eps::TABLE_LEN] {
        self.eps.values()
    }

    /// Snapshot of every dynamic field.
    pub fn state(&self) -> ControllerState {
        ControllerState {
            filter_x: self.filter.x.to_f64(),
            filter_v: self.filter.v.to_f64(),
            filter_ready: self.filter.ready,
            valve: self.driver.valve.code(),
            valve_held: self.driver.held,
            switch_count: self.driver.switch_count,
            deact_latched: self.deact_latched,
            fault: self.faults.fault.map_or(0, FaultCode::code),
            good_count: self.faults.good_count,
            prev_pressure: self.faults.prev_pressure.to_f64(),
            stuck_count: self.faults.stuck_count,
            prev_position: self.faults.prev_position.to_f64(),
            prev_ref: self.prev_ref.to_f64(),
            stuck_position_count: self.faults.stuck_position_count,
            load_c: self.load.c.map(R::to_f64),
            load_theta: self.load.theta.map(R::to_f64),
            load_info: self.load.info.map(R::to_f64),
            load_rhs: self.load.rhs.map(R::to_f64),
            rest_still: self.rest.still,
            rest_n: self.rest.n,
            rest_anchor: self.rest.anchor.to_f64(),
            x3_mean: self.air.mean.to_f64(),
            x3_n: self.air.n,
            x3_track_s: self.air.track.s.map(|v| v.to_f64()),
            x3_track_y0: self.air.track.y0.to_f64(),
            x3_track_n: self.air.track.n,
            layer_off: self.layer_off,
            pwm_phase: self.pwm.phase,
            pwm_on: self.pwm.on,
            pwm_dir: self.pwm.dir,
            pid_integral: self.pwm.integral.to_f64(),
            sp_bias: self.sp_bias.to_f64(),
            sp_ref: self.sp_ref.to_f64(),
            sp_engaged: self.sp_engaged,
            mem_x: self.memory.x.map(R::to_f64),
            mem_f: self.memory.f.map(R::to_f64),
            mem_age: self.memory.age,
            mem_clock: self.memory.clock,
            hold_rested: self.hold_rested,
            sp_held: self.sp_held,
            pulse_left: self.pulse_left,
            pulse_dir: self.pulse_dir,
            rest_forced: self.rest_forced,
            prev_ref_in: self.preview.prev_ref_in.to_f64(),
            preview_lead: self.preview.lead.to_f64(),
        }
    }

    /// Exact inverse of [`Controller::state`]. An unknown valve code restores as Closed,
    /// an unknown non-zero fault code as [`FaultCode::InvalidState`] (safe hold).
    pub fn restore(&mut self, s: &ControllerState) {
        self.filter.x = R::of(s.filter_x);
        self.filter.v = R::of(s.filter_v);
        self.filter.ready = s.filter_ready;
        self.driver.valve = Valve::from_i32(s.valve).unwrap_or(Valve::Closed);
        self.driver.held = s.valve_held;
        self.driver.switch_count = s.switch_count;
        self.deact_latched = s.deact_latched;
        self.faults.fault = if s.fault == 0 {
            None
        } else {
            Some(FaultCode::from_i32(s.fault).unwrap_or(FaultCode::InvalidState))
        };
        self.faults.good_count = s.good_count;
        self.faults.prev_pressure = R::of(s.prev_pressure);
        self.faults.stuck_count = s.stuck_count;
        self.faults.prev_position = R::of(s.prev_position);
        self.prev_ref = R::of(s.prev_ref);
        self.faults.stuck_position_count = s.stuck_position_count;
        // Exact copy: restore(state()) is the identity (also for non-finite knots, which
        // a later update or the law tolerates; use set_load_estimate to sanitise).
        self.load.c = s.load_c.map(R::of);
        self.load.theta = s.load_theta.map(R::of);
        self.load.info = s.load_info.map(R::of);
        self.load.rhs = s.load_rhs.map(R::of);
        self.rest.still = s.rest_still;
        self.rest.n = s.rest_n;
        self.rest.anchor = R::of(s.rest_anchor);
        self.air = AirObserver {
            mean: R::of(s.x3_mean),
            n: s.x3_n,
            track: X3Track { s: s.x3_track_s.map(R::of), y0: R::of(s.x3_track_y0), n: s.x3_track_n },
        };
        self.layer_off = s.layer_off;
        self.pwm.phase = s.pwm_phase;
        self.pwm.on = s.pwm_on;
        self.pwm.dir = s.pwm_dir;
        self.pwm.integral = R::of(s.pid_integral);
        self.sp_bias = R::of(s.sp_bias);
        self.sp_ref = R::of(s.sp_ref);
        self.sp_engaged = s.sp_engaged;
        self.memory.x = s.mem_x.map(R::of);
        self.memory.f = s.mem_f.map(R::of);
        self.memory.age = s.mem_age;
        // A clock behind its entries' stamps (a forged or corrupted state) would make the
        // next store look older than they are.
        self.memory.clock = s.mem_age.iter().fold(s.mem_clock, |c, a| c.max(*a));
        self.hold_rested = s.hold_rested;
        self.sp_held = s.sp_held;
        self.pulse_left = s.pulse_left;
        self.pulse_dir = s.pulse_dir.signum();
        self.rest_forced = s.rest_forced;
        self.preview = Preview { prev_ref_in: R::of(s.prev_ref_in), lead: R::of(s.preview_lead) };
        // Derived state: recomputed from cfg and x1* by the next step.
        self.setpoint = SetPoint::INVALID;
    }

    /// Set-point integral action ([`Config::adapt_integral`]): keep fl_est(x1*) + bias
    /// unchanged by this sample's data updates (`corr_before`: the correction at x1* before
    /// them) and, at rest far from x1*, step the bias toward the set point.
    // max/min instead of f64::clamp (clamp asserts min <= max: a panic path).
    #[allow(clippy::manual_clamp)]
    fn integral_step(&mut self, x1: R, xr: R, x3: R, corr_before: R, rest: bool) {
        let p = self.cfg.params;
        let bound = if self.cfg.adapt_bound.is_finite() { self.cfg.adapt_bound } else { R::ZERO };
        let moved = if self.sp_engaged { self.load.correction(&p, xr) - corr_before } else { R::ZERO };
        let mut b = self.sp_bias - moved;
        let n = self.rest.n;
        if n == 0 {
            // A new rest phase (the piston moved, or the rest detector restarted).
            self.rest_forced = false;
        }
        let due = rest && n >= SP_FIRST && n.saturating_sub(SP_FIRST).checked_rem(self.integral_samples) == Some(0);
        let margin = self.cfg.adapt_margin;
        let d = x1 - xr;
        if due
            && !self.deact_latched
            && d.abs() > self.cfg.band_enter
            && xr >= margin
            && xr <= p.stroke - margin
        {
            let vr = model::volume(&p, xr);
            let f_ref = self.load.fl(&p, xr) + b;
            let k = (f_ref + p.A * p.P0) * p.A / vr + model::fl_prime(&p, xr);
            // A stiffness below the air's alone is not physical (NaN fails too).
            let k_air = p.A * p.P0 * p.A / vr;
            let k = if k > k_air { k } else { k_air };
            let mut step = -k * d;
            let stop = self.cfg.adapt_stop_tol;
            let at_stop = x1 > p.stroke - stop || x1 < stop;
            // Only the rest's first step: the force step is idempotent (it sets the load to
            // the measured one), so where the estimate already agrees with the data it is
            // zero, and a rest held off x1* by the boundary layer alone would stay there for
            // good (0.21-0.24 mm at 24 mm, Kl -30 %). The later steps of the same rest (the
            // piston has not moved since) integrate -K·(x1 - x1*).
            let first = !self.rest_forced;
            self.rest_forced = true;
            if self.cfg.adapt_integral_force && !at_stop && first {
                // The load at x1 is measured (eq. 2 at rest); carried to x1* along the
                // estimated slope, it is the set-point load the law needs.
                let v = model::volume(&p, x1);
                let force = p.A * (x3 / v - p.P0);
                let slope = self.load.fl_prime(&p, xr);
                let target = force - slope * d;
                let s2 = target - f_ref;
                if s2.is_finite() {
                    step = s2;
                }
            }
            if x1 > p.stroke - stop && d > R::ZERO {
                step -= self.cfg.adapt_stop_step;
            } else if x1 < stop && d < R::ZERO {
                step += self.cfg.adapt_stop_step;
            }
            b += step;
            // Let the law act on the new set-point load at once (enter threshold).
            self.layer_off = false;
        }
        self.sp_bias = if b.is_finite() { b.max(-bound).min(bound) } else { R::ZERO };
    }

    /// The load the laws use at x1* and x3*(x1*) from it: the nominal fl(x1*) from the
    /// set-point cache, plus (adaptive) the estimate's correction and the integral bias.
    /// Loads the set-point cache.
    fn setpoint_load(&mut self, xr: R, adaptive: bool, integral: bool) -> (R, R) {
        let p = self.cfg.params;
        let c = self.consts;
        self.setpoint.load(&p, &c);
        let sp = self.setpoint;
        if adaptive {
            let bias = if integral { self.sp_bias } else { R::ZERO };
            let fl_ref = sp.fl + self.load.correction(&p, xr) + bias;
            (fl_ref, sp.vr_a * (fl_ref + c.ap0))
        } else {
            (sp.fl, sp.x3s)
        }
    }

    /// Timed correction pulse ([`Config::correction_pulse`]): a valve opening from a closed
    /// hold near x1* is held open for the number of samples that moves the (averaged) x3 to
    /// x3*(x1*) at the valve's choked flow (supply R·T0·Umax·Ts, exhaust scaled by p/PS), then
    /// closed with the boundary-layer hold on.
    // `!(a <= b)` on purpose: a NaN distance must take the "not within" branch.
    #[allow(clippy::manual_clamp, clippy::too_many_arguments, clippy::neg_cmp_op_on_partial_ord)]
    fn pulse(&mut self, w: R, mode: Mode, pred: Option<(R, R)>, x3: R, pressure: R, xr: R, adaptive: bool) -> (R, Mode) {
        let p = self.cfg.params;
        let range = R::of(PULSE_RANGE);
        if !self.cfg.correction_pulse || !adaptive {
            return (w, mode);
        }
        if self.pulse_left > 0 && self.pulse_dir != 0 {
            self.pulse_left -= 1;
            if self.pulse_left == 0 {
                self.layer_off = true;
            }
            let mode = if mode == Mode::Deactivated { Mode::Global } else { mode };
            let w = if self.pulse_dir > 0 { p.Umax } else { -p.Umax };
            return (w, mode);
        }
        self.pulse_dir = 0;
        let Some((xp, x3s)) = pred else { return (w, mode) };
        let dx = x3s - x3;
        let supply = dx > R::ZERO;
        if w == R::ZERO || self.driver.valve != Valve::Closed || !((xp - xr).abs() <= range) {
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
            self.layer_off = true;
            return (R::ZERO, mode);
        }
        self.pulse_dir = if supply { 1 } else { -1 };
        self.pulse_left = n - 1;
        if self.pulse_left == 0 {
            self.layer_off = true;
        }
        (w, mode)
    }

    /// One rest sample of learning (position x1, reference xr, air x3 [J]). Returns true
    /// while the estimate still moves by more than `adapt_tol` (the caller then holds the
    /// valves if `at_eq`, so the law acts on a settled estimate).
    ///
    /// 1. Away from the end stops: fl(x1) = A·(x3/V(x1) − P0) is measured; NLMS update of
    ///    the two knots around x1.
    /// 2. If the law is at its own equilibrium (`at_eq`: its boundary-layer hold was on)
    ///    but the piston rests further than `band_leave` from x1*, the knots around x1* are
    ///    also moved toward the extrapolation fl(x1) + [fl_nom(x1*) − fl_nom(x1)]
    ///    (the law's rest is off the set point, so the estimate at x1* is what is wrong; the
    ///    measured point is the best information about it). Later rests closer to x1*
    ///    replace this guess with data.
    /// 3. At an end stop the contact force hides fl; only its sign is known (at the upper
    ///    stop with x1* below it, the estimate at x1* is too high). The tangent
    ///    extrapolation is then used only in that direction, plus one step of
    ///    `adapt_stop_step` per rest phase.
    fn learn(&mut self, x1: R, xr: R, x3: R, at_eq: bool) -> bool {
        let p = self.cfg.params;
        let g = self.cfg.adapt_gain;
        // With the integral action the rest force is averaged over the rest phase (gain
        // 1/n, at least adapt_gain): x3 is already the closed-valve mean, so the first
        // rest samples carry nearly all the information.
        let g = if self.cfg.adapt_integral && self.rest.n > 0 {
            let inv = R::ONE / R::of_u32(self.rest.n);
            if inv > g { inv } else { g }
        } else {
            g
        };
        let bound = self.cfg.adapt_bound;
        let margin = self.cfg.adapt_margin;
        let v = model::volume(&p, x1);
        if v.is_nan() || v <= R::ZERO {
            return false;
        }
        let force = p.A * (x3 / v - p.P0);
        let stop = self.cfg.adapt_stop_tol;
        let upper = x1 > p.stroke - stop;
        let lower = x1 < stop;
        let mut moving = false;
        if !upper && !lower {
            if self.cfg.adapt_param {
                self.load.fit(&p, x1, force, R::ONE, self.cfg.adapt_forget, R::of(2.0) * bound);
            }
            let e = self.load.update(&p, x1, force, g, bound);
            moving |= e.abs() > self.cfg.adapt_tol;
        }
        let far = (x1 - xr).abs() > self.cfg.band_leave;
        let xr_inside = xr >= margin && xr <= p.stroke - margin;
        if far && xr_inside && at_eq && !self.cfg.adapt_integral {
            // The nominal slope between x1 and x1* (secant of the nominal curve): the
            // slope of the learnt correction is not reliable (a knot learnt from data next
            // to one moved by this very extrapolation), and feeding it back diverges.
            let xa = x1.max(margin).min(p.stroke - margin);
            let slope = if (xr - xa).abs() > R::of(1e-9) {
                (model::fl(&p, xr) - model::fl(&p, xa)) / (xr - xa)
            } else {
                model::fl_prime(&p, xa)
            };
            let x1 = xa;
            let mut target = force + slope * (xr - x1);
            let cur = self.load.fl(&p, xr);
            let first = self.rest.n == 1;
            let step = if first { self.cfg.adapt_stop_step } else { R::ZERO };
            if upper && xr < x1 {
                target = target.min(cur - step);
            } else if lower && xr > x1 {
                target = target.max(cur + step);
            }
            // The stop step is taken at once (gain 1), everything else by NLMS.
            let gain = if (upper || lower) && first { R::ONE } else { g };
            let e = self.load.update(&p, xr, target, gain, bound);
            moving |= e.abs() > self.cfg.adapt_tol;
        }
        moving
    }

    /// One sample: measurement and reference x1* [m] in, valve command out.
    ///
    /// x1* outside [0, stroke] is clamped (a reference beyond the end stops is read as
    /// "go to the end stop"); a NaN/Inf x1* is a fault. Constant time, no allocation,
    /// no panic on any input.
    pub fn step(&mut self, m: Measurement<R>, x1_ref: R) -> Output<R> {
        self.step_with_preview(m, x1_ref, x1_ref)
    }

    /// [`Controller::step`] with a reference preview: `x1_ref_ahead` is x1* at
    /// [`Config::ref_preview`] ahead of this sample (ignored when that is 0). The laws take
    /// the reference [`Config::ref_preview`] describes; [`Output::x1_ref`] is that
    /// reference. A non-finite `x1_ref_ahead` is not used (x1* itself is).
    pub fn step_with_preview(&mut self, m: Measurement<R>, x1_ref: R, x1_ref_ahead: R) -> Output<R> {
        let xr = self.preview.reference(self.preview_samples, x1_ref, x1_ref_ahead);
        self.sample(m, xr)
    }

    /// One sample with the reference the laws take.
    // max/min instead of f64::clamp: clamp carries an assert (panic path) for min > max.
    // `!(a <= b)` on purpose where it stands: a NaN must take the "not within" branch.
    #[allow(clippy::manual_clamp, clippy::neg_cmp_op_on_partial_ord)]
    fn sample(&mut self, m: Measurement<R>, x1_ref: R) -> Output<R> {
        // Stuck sensors are judged with the same valve open for longer than the dead time.
        let valve_open_long = self.driver.valve != Valve::Closed && self.driver.held > self.dead_samples;
        let fault = self.faults.check(&self.limits, &m, x1_ref, valve_open_long);
        let p = self.cfg.params;
        let xr = if x1_ref.is_finite() { x1_ref.max(R::ZERO).min(p.stroke) } else { R::ZERO };
        // A moving set point (NaN before the first sample compares false: not moving).
        let ramping = (xr - self.prev_ref).abs() > R::of(SP_TOL);
        self.prev_ref = xr;
        self.setpoint.update(&p, &self.eps, xr);
        let c = self.consts;
        let eps = self.setpoint.eps;
        // V(x1), shared by x3 = p·V (filter::x3_from_measurement), z3 and ln(V/V*).
        let v_x1 = model::volume(&p, m.position);
        let x3_meas = m.pressure * v_x1;
        let x3_est = if x3_meas.is_finite() { x3_meas } else { R::ZERO };

        if self.faults.update(&self.limits, fault) {
            // Recovered: the filter restarts at rest, no deactivation is latched.
            self.filter.reset();
            self.deact_latched = false;
        }
        if self.faults.fault.is_some() {
            self.filter.reset();
            self.deact_latched = false;
            self.rest = RestDetector::default();
            // A hold interrupted by a fault is not remembered.
            self.hold_rested = false;
            self.air.reset();
            self.layer_off = false;
            self.pwm = PwmPid { integral: R::ZERO, ..PwmPid::default() };
            self.pulse_left = 0;
            self.pulse_dir = 0;
            let valve = self.driver.apply(Valve::Closed, 0, true);
            return Output {
                valve,
                w: R::ZERO,
                mode: Mode::Fault,
                V1: R::ZERO,
                V2: R::ZERO,
                velocity_est: R::ZERO,
                x3_est,
                switch_count: self.driver.switch_count,
                fault: self.faults.fault,
                x1_ref: xr,
                eps,
                fl_ref: R::ZERO,
                learning: false,
            };
        }

        let x1 = m.position;
        let x2 = self.filter.update(x1);
        // `cfg` is the active configuration: adaptive only where it may act (not under PWM + PID).
        let adaptive = self.cfg.adaptive;
        let closed = if self.driver.valve == Valve::Closed { self.driver.held } else { 0 };
        let x3_law = self.air.update(&self.air_cfg, self.dead_samples, x3_meas, x3_est, self.driver.valve, self.driver.held);
        // Rest detection and learning (before the law, so it uses this sample).
        let need = self.dead_samples.saturating_add(self.settle_samples);
        let rest = self.rest.informative(
            &p,
            x1,
            m.pressure,
            closed,
            need,
            self.cfg.adapt_pos_tol,
            self.cfg.adapt_margin,
        );
        let mut learning = adaptive && rest;
        let mut learn_hold = false;
        let integral = adaptive && self.cfg.adapt_integral;
        if integral && !((xr - self.sp_ref).abs() <= R::of(SP_TOL)) {
            // A new set point (or a moving one): no offset, or the remembered one.
            let step_in = !((xr - self.sp_ref).abs() <= R::of(SP_STEP));
            let tol = R::of(SP_MEMORY_TOL);
            if self.cfg.sp_memory && self.hold_rested && self.sp_held >= self.memory_hold_samples {
                // The hold that ends: its set point and the estimate there (learnt at rest).
                let xo = self.sp_ref;
                self.memory.store(xo, model::fl(&p, xo) + self.load.correction(&p, xo), tol);
            }
            self.sp_bias = R::ZERO;
            self.sp_ref = xr;
            self.sp_engaged = false;
            self.hold_rested = false;
            self.sp_held = 0;
            if self.cfg.sp_memory && step_in {
                if let Some((xm, fm)) = self.memory.recall(xr, tol) {
                    let f = fm + model::fl_prime(&p, xr) * (xr - xm);
                    let b = f - (model::fl(&p, xr) + self.load.correction(&p, xr));
                    let bound = self.cfg.adapt_bound;
                    self.sp_bias = if b.is_finite() { b.max(-bound).min(bound) } else { R::ZERO };
                }
            }
        }
        self.sp_held = self.sp_held.saturating_add(1);
        if integral && rest {
            self.hold_rested = (x1 - xr).abs() <= self.cfg.band_leave;
            // The set-point load that brought the piston to this rest is what the integral
            // steps correct: from now on in this hold, data updates do not move it.
            self.sp_engaged = true;
        }
        let corr_before = if integral { self.load.correction(&p, xr) } else { R::ZERO };
        if learning {
            // The law is at its own equilibrium if its boundary-layer hold was on.
            let at_eq = self.layer_off;
            learn_hold = self.learn(x1, xr, x3_law, at_eq) && at_eq;
        } else if adaptive
            && self.cfg.adapt_moving
            && self.driver.held >= self.move_samples
            && x2.abs() <= self.cfg.adapt_move_v_max
            && x1 >= self.cfg.adapt_margin
            && x1 <= p.stroke - self.cfg.adapt_margin
            && m.pressure >= self.cfg.p_min
            && m.pressure <= p.PS
        {
            // Steady motion: one valve state held long enough for the velocity filter to
            // have converged; x2' ≈ 0, so fl(x1) = A·(p − P0) − D·x2 (eq. 2).
            let force = p.A * (m.pressure - p.P0) - p.D * x2;
            if self.cfg.adapt_param {
                let b2 = R::of(2.0) * self.cfg.adapt_bound;
                self.load.fit(&p, x1, force, R::of(0.5), self.cfg.adapt_forget, b2);
            }
            self.load.update(&p, x1, force, R::of(0.5) * self.cfg.adapt_gain, self.cfg.adapt_bound);
            learning = true;
        }
        if adaptive
            && self.rest.still >= STOP_STILL
            && x1 > p.stroke - self.cfg.adapt_stop_tol
            && m.pressure >= self.cfg.p_min
            && m.pressure <= p.PS
        {
            // At (or resting next to) the upper end stop, whatever the valves: x2 = 0 and the
            // stop can only push back, so fl(x1) = A·(p − P0) − contact ≤ A·(p − P0) (eq. 2).
            // Only this bound is known; an estimate above it (+ 3σ of the pressure noise) is
            // lowered. Without it a load overestimated near the stop (nothing else is learnt
            // there) keeps the law pumping into the stop (issue 8, Kl −30 %, 24 mm hold).
            let xs = x1.min(p.stroke);
            let bound_f = p.A * (m.pressure - p.P0) + R::of(STOP_FORCE_MARGIN);
            if self.load.fl(&p, xs) > bound_f {
                self.load.update(&p, xs, bound_f, self.cfg.adapt_gain, self.cfg.adapt_bound);
                learning = true;
            }
        }
        if integral {
            self.integral_step(x1, xr, x3_law, corr_before, rest && !learn_hold);
        }
        // z (eq. 5), s (eq. 11) and V2 (eq. 12) as local::z_fl, global::s_fl and
        // global::V2_fl compute them (same operations, same bits), with e^(−Ll·x1) and
        // ln(V(x1)/V(x1*)) evaluated once and the x1*-only terms from the cache. Without
        // full outputs only what the decision needs (NaN stands for "not computed").
        let law = self.cfg.law;
        let lyap = self.cfg.deactivation == DeactivationMode::Lyapunov;
        let layer_in = self.cfg.boundary_layer;
        let full = self.full_outputs;
        // The rules that do not read V1/V2 are decided first (deactivate only touches
        // deact_latched, which nothing below reads); the Lyapunov rule after V1/V2.
        let th = if ramping && self.cfg.ramp_band_scale < R::ONE {
            let k = self.cfg.ramp_band_scale;
            Thresholds { band_enter: self.thresholds.band_enter * k, band_leave: self.thresholds.band_leave * k, ..self.thresholds }
        } else {
            self.thresholds
        };
        // Closed-valve rest prediction (Config::rest_predict): the position the hysteresis
        // rule judges is the predicted rest position while it is known and the piston moves.
        // The law's set-point load and x3*(x1*): computed at most once per sample (after the
        // learning and the integral step above, which are all that change them).
        let mut sp_load: Option<(R, R)> = None;
        let pred = if self.cfg.rest_predict && self.air.n >= MIN_LAYER_SAMPLES {
            let (fl_ref, x3s) = *sp_load.get_or_insert_with(|| self.setpoint_load(xr, adaptive, integral));
            let sp = self.setpoint;
            // dx3*/dx1 at x1* (V/A times the rest stiffness, at least the air's).
            let k = (fl_ref + c.ap0) + sp.vr_a * model::fl_prime(&p, xr);
            let k = if k > c.ap0 { k } else { c.ap0 };
            let xp = xr + (x3_law - x3s) / k;
            if xp.is_finite() && x3s.is_finite() { Some((xp, x3s)) } else { None }
        } else {
            None
        };
        let x1_rule = match pred {
            Some((xp, _)) if self.rest.still < need => xp,
            _ => x1,
        };
        if ramping {
            self.pulse_left = 0;
            self.pulse_dir = 0;
        }

        let off_pre = if law != Law::PwmPid && !lyap {
            Some(deactivation::deactivate(
                self.cfg.deactivation,
                &th,
                x1_rule,
                xr,
                R::NAN,
                R::NAN,
                &mut self.deact_latched,
            ))
        } else {
            None
        };
        // Is this sample's switching variable used (for w, or by the boundary layer, whose
        // hold state is updated whatever the law or deactivation)?
        let need_sw = layer_in > R::ZERO || (law != Law::PwmPid && off_pre != Some(true));
        let need_v1 = full || lyap || (law == Law::Combined && need_sw);
        let need_z = need_v1 || (law == Law::Local && need_sw);
        let need_v2 = full || lyap;
        let e1 = if need_z || need_v2 { cache::exp_x1(&p, x1) } else { R::NAN };
        let z = if need_z {
            let fl_nom = cache::fl_e(&p, x1, e1);
            let fl_x1 = if adaptive {
                let bias = if integral { self.sp_bias } else { R::ZERO };
                fl_nom + self.load.correction(&p, x1) + bias
            } else {
                fl_nom
            };
            cache::z(&p, &c, x1, x2, x3_law, xr, v_x1, fl_x1)
        } else {
            local::Z { z1: R::NAN, z2: R::NAN, z3: R::NAN }
        };
        let v1 = if need_v1 { local::V1(&p, &z) } else { R::NAN };
        let use_local = match law {
            Law::Local => true,
            Law::Combined => v1 <= eps,
            _ => false,
        };
        let need_s = need_v2 || (need_sw && !use_local);
        let (sv, v2, fl_ref) = if need_s {
            let (fl_ref, x3s) = *sp_load.get_or_insert_with(|| self.setpoint_load(xr, adaptive, integral));
            let sp = self.setpoint;
            // Lean mode without V2 and without the boundary layer needs only the sign of s
            // (w2 = −Umax·sgn(s)): cache::s_sign decides it without the log when it can.
            let sign_only = !need_v2 && !(layer_in > R::ZERO);
            let ln = if sign_only { R::NAN } else { cache::ln_ratio(v_x1, sp.vr) };
            let sv = if sign_only {
                cache::s_sign(&p, &c, x3_law, x3s, v_x1, sp.vr)
            } else {
                cache::s(&p, &c, x3_law, x3s, ln)
            };
            let v2 = if need_v2 {
                let F_x1 = cache::fl_integral_e(&p, &c, x1, e1);
                let fl_int = if adaptive {
                    (F_x1 + self.load.correction_integral(&p, x1))
                        - (cache::setpoint_F(&p, &c, &sp) + self.load.correction_integral(&p, xr))
                } else {
                    F_x1 - cache::setpoint_F(&p, &c, &sp)
                };
                cache::V2(&c, x1, x2, x3_law, xr, x3s, fl_int, ln)
            } else {
                R::NAN
            };
            (sv, v2, fl_ref)
        } else {
            (R::NAN, R::NAN, R::NAN)
        };
        // Boundary layer with hysteresis: w = 0 once the switching variable is within
        // ±boundary_layer; the valves stay closed until it leaves ±boundary_layer_leave,
        // and not before the averaged air has MIN_LAYER_SAMPLES samples.
        let layer_in = self.cfg.boundary_layer;
        let layer_out = self.cfg.boundary_layer_leave.max(layer_in);
        let sw = if use_local { z.z3 } else { sv };
        let layer_off = if layer_in > R::ZERO {
            let off = if self.layer_off {
                sw.abs() <= layer_out || self.air.n < MIN_LAYER_SAMPLES
            } else {
                sw.abs() <= layer_in
            };
            self.layer_off = off;
            off
        } else {
            self.layer_off = false;
            false
        };
        if learn_hold {
            // Stay at the equilibrium hold until the estimate has settled.
            self.layer_off = true;
        }
        let hold = layer_off || learn_hold;
        let w1 = |zz3: R| if hold { R::ZERO } else { local::w1(&p, zz3) };
        let w2 = |ss: R| if hold { R::ZERO } else { global::w2(&p, ss) };
        let (w_law, mode) = match self.cfg.law {
            Law::Local => (w1(z.z3), Mode::Local),
            Law::Global => (w2(sv), Mode::Global),
            Law::Combined => {
                // Eq. 14: w1 inside Omega1 = {V1 <= eps(x1*)}.
                if use_local {
                    (w1(z.z3), Mode::Local)
                } else {
                    (w2(sv), Mode::Global)
                }
            }
            Law::PwmPid => {
                let d = self.pwm.step(&self.pwm_gains, xr - x1, x2);
                (R::of(f64::from(d)) * p.Umax, Mode::Pwm)
            }
        };
        let off = match off_pre {
            Some(off) => off,
            None => {
                law != Law::PwmPid
                    && deactivation::deactivate(
                        self.cfg.deactivation,
                        &th,
                        x1,
                        xr,
                        v1,
                        v2,
                        &mut self.deact_latched,
                    )
            }
        };
        let (w, mode) = if off { (R::ZERO, Mode::Deactivated) } else { (w_law, mode) };
        let (w, mode) = self.pulse(w, mode, pred, x3_law, m.pressure, xr, adaptive);
        let valve = self.driver.apply(Valve::from_w(w), self.dwell_samples, false);
        Output {
            valve,
            w,
            mode,
            V1: v1,
            V2: v2,
            velocity_est: x2,
            x3_est,
            switch_count: self.driver.switch_count,
            fault: None,
            x1_ref: xr,
            eps,
            fl_ref,
            learning,
        }
    }
}
