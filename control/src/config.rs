//! The controller's configuration: every parameter with its tuned default, the presets,
//! and the checks.

use crate::deactivation::DeactivationMode;
use crate::error::{self, non_negative, positive};
use crate::law::Law;
use crate::params::Params;
use crate::real::Real;
use crate::ConfigError;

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


/// Timed correction pulse ([`Config::correction_pulse`]): largest distance of the predicted
/// rest from x1* [m] for which an opening is timed (further off, the laws move the piston).
pub const PULSE_RANGE: f64 = 1e-3;

/// Timed correction pulse: most samples of one pulse (50 ms: 1.3 mm of exhaust at 16 mm).
pub const PULSE_MAX: u32 = 50;

/// Set-point tolerance of the integral action [m]: x1* moving further than this from the
/// set point the bias belongs to resets the bias (a new hold, or a ramp).
pub const SP_TOL: f64 = 1e-6;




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

/// ceil(t/ts) as u32 (inputs validated: finite, ≥ 0, ≤ 1e6 samples).
pub(crate) fn samples(t: f64, ts: f64) -> u32 {
    // The tiny subtraction keeps exact multiples (e.g. 3 ms / 1 ms) from rounding up.
    libm::ceil(t / ts - 1e-9).max(0.0) as u32
}
