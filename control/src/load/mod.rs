//! Load model: the fl the laws use. Nominal (the paper's curve), or learnt online
//! ([`crate::Config::adaptive`]): the estimator ([`estimator`]) fed at rest ([`rest`]) and in
//! steady motion, the set-point integral that corrects the load at x1* from where the piston
//! rests, and the set-point memory ([`memory`]) that recalls it when a set point comes back.

mod config;
pub mod estimator;
pub mod memory;
pub mod rest;

pub use config::{FitConfig, IntegralConfig, LoadConfig, MovingConfig};

use crate::model;
use crate::params::Params;
use crate::real::Real;
use crate::reference::SetPoint;
use crate::valve::Valve;
use crate::config::samples;
use crate::error::{narrow, ConfigError};
use crate::{SP_MEMORY_TOL, SP_STEP, SP_TOL};
use estimator::{At, LoadEstimate};
use memory::SetPointMemory;
use model::Consts;
use rest::RestDetector;

/// Rest samples before the first integral step of a rest phase (the data update at the
/// rest position has settled).
const SP_FIRST: u32 = 5;

/// Samples with the position still (±`adapt_pos_tol`) before the upper-stop load bound is
/// used (the piston has stopped against the stop, its velocity is zero).
const STOP_STILL: u32 = 5;

/// Margin of the upper-stop load bound [N]: 3σ of 1 kPa of pressure noise on A (37 N), so
/// that noise alone does not walk the estimate down while the piston sits at the stop.
const STOP_FORCE_MARGIN: f64 = 40.0;

/// What the load model sees of one sample.
#[derive(Clone, Copy, Debug)]
pub struct LoadInput<R> {
    /// Position [m].
    pub x1: R,
    /// Velocity estimate [m/s].
    pub x2: R,
    /// The observer's air [J].
    pub x3: R,
    /// Clamped set point [m].
    pub xr: R,
    /// Pressure [Pa].
    pub pressure: R,
    /// The valve state applied, and for how many samples.
    pub valve: Valve,
    /// Samples `valve` has been held.
    pub held: u32,
    /// The laws are at their own equilibrium: the boundary-layer hold was on.
    pub at_eq: bool,
    /// The position deactivation is latched.
    pub latched: bool,
}

/// This sample's two positions, x1 and x1*, with what the load estimate's functions have
/// computed there ([`At`]): shared by the load model and the laws.
#[derive(Clone, Copy, Debug)]
pub struct Points<R> {
    /// The position.
    pub x1: At<R>,
    /// The set point.
    pub xr: At<R>,
    /// The previous sample's set point (where a hold that ends is remembered).
    pub prev_xr: At<R>,
}

/// What the load model did this sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadStep {
    /// The estimate was updated.
    pub learning: bool,
    /// The estimate still moves at the laws' equilibrium: hold the valves so the laws act on
    /// a settled estimate.
    pub hold: bool,
    /// The set-point load stepped: the laws should act on it at once.
    pub stepped: bool,
}

/// The load model stage's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadState<R = f64> {
    /// The estimate.
    pub est: LoadEstimate<R>,
    /// Rest detector.
    pub rest: RestDetector<R>,
    /// Set-point memory ([`crate::load::IntegralConfig::sp_memory`]).
    pub memory: SetPointMemory<R>,
    /// Set-point integral: load offset at x1* [N].
    pub sp_bias: R,
    /// Set-point integral: the x1* the offset belongs to [m] (−1: none).
    pub sp_ref: R,
    /// Set-point integral: the piston has rested in this hold.
    pub sp_engaged: bool,
    /// The piston rested within band_leave of x1* in this hold (its last rest).
    pub hold_rested: bool,
    /// Samples x1* has been held (saturating).
    pub sp_held: u32,
    /// The current rest phase has had its force step ([`IntegralConfig::adapt_integral_force`]).
    pub rest_forced: bool,
}

impl<R: Real> Default for LoadState<R> {
    fn default() -> Self {
        LoadState {
            est: LoadEstimate::default(),
            rest: RestDetector::default(),
            memory: SetPointMemory::default(),
            sp_bias: R::ZERO,
            sp_ref: -R::ONE,
            sp_engaged: false,
            hold_rested: false,
            sp_held: 0,
            rest_forced: false,
        }
    }
}

impl<R: Real> LoadState<R> {
    /// A fault interrupted the sample stream: restart rest detection; the hold is not
    /// remembered.
    pub fn on_fault(&mut self) {
        self.rest = RestDetector::default();
        self.hold_rested = false;
    }

    /// Forget what was learnt (the set-point memory too).
    pub fn reset(&mut self) {
        self.est.reset();
        self.memory = SetPointMemory::default();
        // The current hold's rests were learnt into the estimate just forgotten: not to be
        // remembered when it ends.
        self.hold_rested = false;
    }
}

/// The load model stage: what it does, its tuning in the controller's type and its sample
/// counts (from [`LoadConfig`]).
#[derive(Clone, Copy, Debug)]
pub struct LoadModel<R = f64> {
    /// Learn (the adaptive controller acts), with the set-point integral, set-point memory,
    /// force step, steady-motion learning, parametric fit; predict the rest.
    learnt: bool,
    integral: bool,
    memory: bool,
    force: bool,
    moving: bool,
    fit: bool,
    rest_predict: bool,
    /// Samples with valves closed and the position still before a rest sample.
    need: u32,
    move_samples: u32,
    memory_hold_samples: u32,
    integral_samples: u32,
    gain: R,
    pos_tol: R,
    bound: R,
    margin: R,
    stop_tol: R,
    tol: R,
    stop_step: R,
    move_v_max: R,
    forget: R,
    /// The hysteresis bands and the lowest plausible pressure (of the deactivation and
    /// fault stages) [m, m, Pa].
    band_enter: R,
    band_leave: R,
    p_min: R,
}

/// What the load model needs of other stages.
#[derive(Clone, Copy, Debug)]
pub struct LoadContext {
    /// The adaptive controller acts.
    pub on: bool,
    /// The rest prediction acts.
    pub rest_predict: bool,
    /// Sample period [s].
    pub ts: f64,
    /// The valves' dead time, in samples.
    pub dead_samples: u32,
    /// The hysteresis bands [m]: a rest within band_leave is at the set point; the integral
    /// steps only further than band_enter.
    pub band_enter: f64,
    pub band_leave: f64,
    /// Lowest plausible pressure [Pa].
    pub p_min: f64,
}

impl<R: Real> LoadModel<R> {
    /// The stage for `cfg`.
    pub fn new(cfg: &LoadConfig, x: &LoadContext) -> Result<LoadModel<R>, ConfigError> {
        let ts = x.ts;
        let integral = cfg.integral.get().filter(|_| x.on);
        Ok(LoadModel {
            learnt: x.on,
            integral: integral.is_some(),
            memory: integral.is_some_and(|i| i.sp_memory),
            force: integral.is_some_and(|i| i.adapt_integral_force),
            moving: x.on && cfg.moving.on,
            fit: x.on && cfg.fit.on,
            rest_predict: x.on && x.rest_predict,
            need: x.dead_samples.saturating_add(samples(cfg.adapt_settle, ts)),
            move_samples: samples(cfg.moving.cfg.adapt_move_settle, ts),
            memory_hold_samples: samples(crate::SP_MEMORY_HOLD, ts),
            integral_samples: samples(cfg.integral.cfg.adapt_integral_period, ts).max(1),
            gain: narrow("adapt_gain", cfg.adapt_gain)?,
            pos_tol: narrow("adapt_pos_tol", cfg.adapt_pos_tol)?,
            bound: narrow("adapt_bound", cfg.adapt_bound)?,
            margin: narrow("adapt_margin", cfg.adapt_margin)?,
            stop_tol: narrow("adapt_stop_tol", cfg.adapt_stop_tol)?,
            tol: narrow("adapt_tol", cfg.adapt_tol)?,
            stop_step: narrow("adapt_stop_step", cfg.adapt_stop_step)?,
            move_v_max: narrow("adapt_move_v_max", cfg.moving.cfg.adapt_move_v_max)?,
            forget: narrow("adapt_forget", cfg.fit.cfg.adapt_forget)?,
            band_enter: narrow("band_enter", x.band_enter)?,
            band_leave: narrow("band_leave", x.band_leave)?,
            p_min: narrow("p_min", x.p_min)?,
        })
    }

    /// Bound on each knot correction [N] (`adapt_bound`).
    pub fn bound(&self) -> R {
        self.bound
    }

    /// The piston has been still long enough to be at rest (the rest detector's test,
    /// valves or not).
    pub fn settled(&self, st: &LoadState<R>) -> bool {
        st.rest.still >= self.need
    }

    /// fl(x1) as the laws use it, from the nominal value `fl_nom`: plus the learnt correction
    /// and the set-point offset.
    pub fn fl_at(&self, st: &LoadState<R>, p: &Params<R>, x1: &mut At<R>, fl_nom: R) -> R {
        if !self.learnt {
            return fl_nom;
        }
        let bias = if self.integral { st.sp_bias } else { R::ZERO };
        fl_nom + st.est.correction_at(p, x1) + bias
    }

    /// The load the laws use at x1* and x3*(x1*) from it: the nominal fl(x1*) from the
    /// set-point cache (loaded here), plus the learnt correction and the integral offset.
    pub fn setpoint_load(&self, st: &LoadState<R>, p: &Params<R>, c: &Consts<R>, sp: &mut SetPoint<R>, ar: &mut At<R>) -> (R, R) {
        sp.load(p, c, || ar.load_e(p));
        if self.learnt {
            let bias = if self.integral { st.sp_bias } else { R::ZERO };
            let fl_ref = sp.fl + st.est.correction_at(p, ar) + bias;
            (fl_ref, sp.vr_a * (fl_ref + c.ap0))
        } else {
            (sp.fl, sp.x3s)
        }
    }

    /// Closed-valve rest prediction ([`crate::shaping::ShapingConfig::rest_predict`]): with both valves closed past
    /// the dead time the air mass is constant (eq. 2), and with `air_n` samples in its mean
    /// the piston, a damped air spring, comes to rest where x3 = x3*(x_rest):
    /// x_rest − x1* ≈ (x3 − x3*(x1*)) / (dx3*/dx1)(x1*), with the laws' set-point load
    /// (`target`, computed here if not yet this sample). Returns (x_rest, x3*(x1*)).
    #[allow(clippy::too_many_arguments)]
    pub fn predicted_rest(
        &self,
        st: &LoadState<R>,
        p: &Params<R>,
        c: &Consts<R>,
        sp: &mut SetPoint<R>,
        target: &mut Option<(R, R)>,
        ar: &mut At<R>,
        x3: R,
        air_n: u32,
    ) -> Option<(R, R)> {
        let xr = ar.x;
        if !(self.rest_predict && air_n >= crate::observe::air::MIN_MEAN_SAMPLES) {
            return None;
        }
        let (fl_ref, x3s) = *target.get_or_insert_with(|| self.setpoint_load(st, p, c, sp, ar));
        // dx3*/dx1 at x1* (V/A times the rest stiffness, at least the air's).
        let k = (fl_ref + c.ap0) + sp.vr_a * ar.fl_prime_nominal(p);
        let k = if k > c.ap0 { k } else { c.ap0 };
        let xp = xr + (x3 - x3s) / k;
        if xp.is_finite() && x3s.is_finite() {
            Some((xp, x3s))
        } else {
            None
        }
    }

    /// ∫ fl from x1* to x1 (for V2) from the nominal antiderivatives F(x1) and F(x1*).
    #[allow(non_snake_case)]
    pub fn fl_integral(&self, st: &LoadState<R>, p: &Params<R>, x1: &mut At<R>, xr: &mut At<R>, F_x1: R, F_xr: R) -> R {
        if self.learnt {
            (F_x1 + st.est.correction_integral_at(p, x1)) - (F_xr + st.est.correction_integral_at(p, xr))
        } else {
            F_x1 - F_xr
        }
    }

    /// One sample: rest detection, then (adaptive) learning at rest or in steady motion, the
    /// upper-stop bound and the set-point integral.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn sample(&self, st: &mut LoadState<R>, p: &Params<R>, s: &LoadInput<R>, at: &mut Points<R>) -> LoadStep {
        let Points { x1: a1, xr: ar, .. } = at;
                let LoadInput { x1, x2, x3, xr, pressure, valve, held, at_eq, latched } = *s;
        let closed = if valve == Valve::Closed { held } else { 0 };
        let rest = st.rest.informative(p, x1, pressure, closed, self.need, self.pos_tol, self.margin);
        let mut learning = self.learnt && rest;
        let mut hold = false;
        let integral = self.integral;
        if integral && !((xr - st.sp_ref).abs() <= R::of(SP_TOL)) {
            self.new_set_point(st, p, ar, &mut at.prev_xr);
        }
        st.sp_held = st.sp_held.saturating_add(1);
        if integral && rest {
            st.hold_rested = (x1 - xr).abs() <= self.band_leave;
            // The set-point load that brought the piston to this rest is what the integral
            // steps correct: from now on in this hold, data updates do not move it.
            st.sp_engaged = true;
        }
        let corr_before = if integral { st.est.correction_at(p, ar) } else { R::ZERO };
        if learning {
            hold = self.learn(st, p, a1, ar, x3, at_eq) && at_eq;
        } else if self.learnt
            && self.moving
            && held >= self.move_samples
            && x2.abs() <= self.move_v_max
            && x1 >= self.margin
            && x1 <= p.stroke - self.margin
            && pressure >= self.p_min
            && pressure <= p.PS
        {
            // Steady motion: one valve state held long enough for the velocity filter to
            // have converged; x2' ≈ 0, so fl(x1) = A·(p − P0) − D·x2 (eq. 2).
            let force = p.A * (pressure - p.P0) - p.D * x2;
            if self.fit {
                let b2 = R::of(2.0) * self.bound;
                st.est.fit_at(p, a1, force, R::of(0.5), self.forget, b2);
            }
            st.est.update_at(p, a1, force, R::of(0.5) * self.gain, self.bound);
            learning = true;
        }
        if self.learnt && self.upper_stop_bound(st, p, x1, pressure) {
            learning = true;
        }
        let stepped = integral && self.integral_step(st, p, x1, ar, x3, corr_before, rest && !hold, latched);
        LoadStep { learning, hold, stepped }
    }

    /// At (or resting next to) the upper end stop, whatever the valves: x2 = 0 and the stop
    /// can only push back, so fl(x1) = A·(p − P0) − contact ≤ A·(p − P0) (eq. 2). Only this
    /// bound is known; an estimate above it (+ 3σ of the pressure noise) is lowered. Without
    /// it a load overestimated near the stop (nothing else is learnt there) keeps the law
    /// pumping into the stop (Kl −30 %, 24 mm hold). True if it lowered the estimate.
    fn upper_stop_bound(&self, st: &mut LoadState<R>, p: &Params<R>, x1: R, pressure: R) -> bool {
                if st.rest.still >= STOP_STILL
            && x1 > p.stroke - self.stop_tol
            && pressure >= self.p_min
            && pressure <= p.PS
        {
            let xs = x1.min(p.stroke);
            let bound_f = p.A * (pressure - p.P0) + R::of(STOP_FORCE_MARGIN);
            let mut at = At::new(xs);
            if st.est.fl_at(p, &mut at) > bound_f {
                st.est.update_at(p, &mut at, bound_f, self.gain, self.bound);
                return true;
            }
        }
        false
    }

    /// A new set point (or a moving one): the hold that ends is remembered, and the offset
    /// starts at 0 or at the remembered one.
    #[allow(clippy::manual_clamp, clippy::neg_cmp_op_on_partial_ord)]
    fn new_set_point(&self, st: &mut LoadState<R>, p: &Params<R>, ar: &mut At<R>, prev: &mut At<R>) {
        let xr = ar.x;
                let step_in = !((xr - st.sp_ref).abs() <= R::of(SP_STEP));
        let tol = R::of(SP_MEMORY_TOL);
        if self.memory && st.hold_rested && st.sp_held >= self.memory_hold_samples {
            // The hold that ends: its set point and the estimate there (learnt at rest).
            let xo = st.sp_ref;
            let mut fresh = At::new(xo);
            let ao = if prev.x.bits() == xo.bits() { prev } else { &mut fresh };
            st.memory.store(xo, ao.fl_nominal(p) + st.est.correction_at(p, ao), tol);
        }
        st.sp_bias = R::ZERO;
        st.sp_ref = xr;
        st.sp_engaged = false;
        st.hold_rested = false;
        st.sp_held = 0;
        if self.memory && step_in {
            if let Some((xm, fm)) = st.memory.recall(xr, tol) {
                let f = fm + ar.fl_prime_nominal(p) * (xr - xm);
                let b = f - (ar.fl_nominal(p) + st.est.correction_at(p, ar));
                let bound = self.bound;
                st.sp_bias = if b.is_finite() { b.max(-bound).min(bound) } else { R::ZERO };
            }
        }
    }

    /// Set-point integral action ([`LoadConfig::integral`]): keep fl_est(x1*) + bias
    /// unchanged by this sample's data updates (`corr_before`: the correction at x1* before
    /// them) and, at rest far from x1*, step the bias toward the set point. True if it
    /// stepped.
    // max/min instead of f64::clamp (clamp asserts min <= max: a panic path).
    #[allow(clippy::manual_clamp, clippy::too_many_arguments)]
    fn integral_step(&self, st: &mut LoadState<R>, p: &Params<R>, x1: R, ar: &mut At<R>, x3: R, corr_before: R, rest: bool, latched: bool) -> bool {
        let xr = ar.x;
                let bound = if self.bound.is_finite() { self.bound } else { R::ZERO };
        let moved = if st.sp_engaged { st.est.correction_at(p, ar) - corr_before } else { R::ZERO };
        let mut b = st.sp_bias - moved;
        let n = st.rest.n;
        if n == 0 {
            // A new rest phase (the piston moved, or the rest detector restarted).
            st.rest_forced = false;
        }
        let due = rest && n >= SP_FIRST && n.saturating_sub(SP_FIRST).checked_rem(self.integral_samples) == Some(0);
        let margin = self.margin;
        let d = x1 - xr;
        let stepped = due && !latched && d.abs() > self.band_enter && xr >= margin && xr <= p.stroke - margin;
        if stepped {
            let vr = model::volume(p, xr);
            let f_ref = st.est.fl_at(p, ar) + b;
            let k = (f_ref + p.A * p.P0) * p.A / vr + ar.fl_prime_nominal(p);
            // A stiffness below the air's alone is not physical (NaN fails too).
            let k_air = p.A * p.P0 * p.A / vr;
            let k = if k > k_air { k } else { k_air };
            let mut step = -k * d;
            let stop = self.stop_tol;
            let at_stop = x1 > p.stroke - stop || x1 < stop;
            // Only the rest's first step: the force step is idempotent (it sets the load to
            // the measured one), so where the estimate already agrees with the data it is
            // zero, and a rest held off x1* by the boundary layer alone would stay there for
            // good (0.21-0.24 mm at 24 mm, Kl -30 %). The later steps of the same rest (the
            // piston has not moved since) integrate -K·(x1 - x1*).
            let first = !st.rest_forced;
            st.rest_forced = true;
            if self.force && !at_stop && first {
                // The load at x1 is measured (eq. 2 at rest); carried to x1* along the
                // estimated slope, it is the set-point load the law needs.
                let v = model::volume(p, x1);
                let force = p.A * (x3 / v - p.P0);
                let slope = st.est.fl_prime_at(p, ar);
                let target = force - slope * d;
                let s2 = target - f_ref;
                if s2.is_finite() {
                    step = s2;
                }
            }
            if x1 > p.stroke - stop && d > R::ZERO {
                step -= self.stop_step;
            } else if x1 < stop && d < R::ZERO {
                step += self.stop_step;
            }
            b += step;
        }
        st.sp_bias = if b.is_finite() { b.max(-bound).min(bound) } else { R::ZERO };
        stepped
    }

    /// One rest sample of learning (position x1, reference xr, air x3 [J]). Returns true
    /// while the estimate still moves by more than `adapt_tol` (the caller then holds the
    /// valves if `at_eq`, so the law acts on a settled estimate).
    ///
    /// 1. Away from the end stops: fl(x1) = A·(x3/V(x1) − P0) is measured; NLMS update of
    ///    the two knots around x1.
    /// 2. Without the set-point integral, if the law is at its own equilibrium (`at_eq`:
    ///    its boundary-layer hold was on) but the piston rests further than `band_leave`
    ///    from x1*, the knots around x1* are also moved toward the extrapolation
    ///    fl(x1) + [fl_nom(x1*) − fl_nom(x1)] (the law's rest is off the set point, so the
    ///    estimate at x1* is what is wrong; the measured point is the best information about
    ///    it). Later rests closer to x1* replace this guess with data.
    /// 3. At an end stop the contact force hides fl; only its sign is known (at the upper
    ///    stop with x1* below it, the estimate at x1* is too high). The tangent
    ///    extrapolation is then used only in that direction, plus one step of
    ///    `adapt_stop_step` per rest phase.
    fn learn(&self, st: &mut LoadState<R>, p: &Params<R>, a1: &mut At<R>, ar: &mut At<R>, x3: R, at_eq: bool) -> bool {
        let (x1, xr) = (a1.x, ar.x);
                let g = self.gain;
        // With the integral action the rest force is averaged over the rest phase (gain
        // 1/n, at least adapt_gain): x3 is already the closed-valve mean, so the first
        // rest samples carry nearly all the information.
        let g = if self.integral && st.rest.n > 0 {
            let inv = R::ONE / R::of_u32(st.rest.n);
            if inv > g { inv } else { g }
        } else {
            g
        };
        let bound = self.bound;
        let margin = self.margin;
        let v = model::volume(p, x1);
        if v.is_nan() || v <= R::ZERO {
            return false;
        }
        let force = p.A * (x3 / v - p.P0);
        let stop = self.stop_tol;
        let upper = x1 > p.stroke - stop;
        let lower = x1 < stop;
        let mut moving = false;
        if !upper && !lower {
            if self.fit {
                st.est.fit_at(p, a1, force, R::ONE, self.forget, R::of(2.0) * bound);
            }
            let e = st.est.update_at(p, a1, force, g, bound);
            moving |= e.abs() > self.tol;
        }
        let far = (x1 - xr).abs() > self.band_leave;
        let xr_inside = xr >= margin && xr <= p.stroke - margin;
        if far && xr_inside && at_eq && !self.integral {
            // The nominal slope between x1 and x1* (secant of the nominal curve): the
            // slope of the learnt correction is not reliable (a knot learnt from data next
            // to one moved by this very extrapolation), and feeding it back diverges.
            let xa = x1.max(margin).min(p.stroke - margin);
            let slope = if (xr - xa).abs() > R::of(1e-9) {
                (model::fl(p, xr) - model::fl(p, xa)) / (xr - xa)
            } else {
                model::fl_prime(p, xa)
            };
            let x1 = xa;
            let mut target = force + slope * (xr - x1);
            let cur = st.est.fl_at(p, ar);
            let first = st.rest.n == 1;
            let step = if first { self.stop_step } else { R::ZERO };
            if upper && xr < x1 {
                target = target.min(cur - step);
            } else if lower && xr > x1 {
                target = target.max(cur + step);
            }
            // The stop step is taken at once (gain 1), everything else by NLMS.
            let gain = if (upper || lower) && first { R::ONE } else { g };
            let e = st.est.update_at(p, ar, target, gain, bound);
            moving |= e.abs() > self.tol;
        }
        moving
    }
}
