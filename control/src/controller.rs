//! The controller: the stages, and one sample through them top to bottom
//! (measurement → faults → reference → observer → load model → law → deactivation →
//! shaping → valve driver).

use crate::config::samples;
use crate::deactivation::Deactivation;
use crate::eps::{self, EpsTable};
use crate::faults::Limits;
use crate::law::{LawInput, Laws, Needs};
use crate::load::estimator::{self, LoadEstimate};
use crate::load::estimator::At;
use crate::load::{LoadContext, LoadInput, LoadModel, Points};
use crate::model::{self, Consts};
use crate::observe::air::AirConfig;
use crate::observe::velocity::VelocityFilter;
use crate::params::Params;
use crate::pwm::{PwmGains, PwmPid};
use crate::real::Real;
use crate::reference::SetPoint;
use crate::shaping::Shaping;
use crate::valve::Valve;
use crate::{Config, ConfigError, ControllerState, Law, Measurement, Mode, Output};

/// The controller. `Copy` on purpose: the FMU previews a sample on a copy.
#[derive(Clone, Copy, Debug)]
pub struct Controller<R = f64> {
    /// The configuration as given (f64), for [`Controller::config`] and the constructor.
    cfg64: Config,
    /// The paper's parameters in the controller's float type.
    params: Params<R>,
    /// Parameter products and quotients used every sample.
    consts: Consts<R>,
    eps: EpsTable<R>,
    dwell_samples: u32,
    dead_samples: u32,
    preview_samples: u32,
    limits: Limits<R>,
    filter: VelocityFilter<R>,
    air: AirConfig,
    load: LoadModel<R>,
    laws: Laws<R>,
    deact: Deactivation<R>,
    shaping: Shaping<R>,
    /// The stages' states.
    st: ControllerState<R>,
    /// Values that depend only on x1* (derived state: not in [`ControllerState`];
    /// `restore` invalidates it).
    setpoint: SetPoint<R>,
    /// The load functions' evaluations at x1* (derived: a function of x1* alone).
    xr_at: At<R>,
    /// Compute V1, V2 and fl_ref every sample (default) or only when the decision needs
    /// them ([`Controller::set_full_outputs`]).
    full_outputs: bool,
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

    /// The controller for a validated `cfg64` and its eps table: each stage from its part
    /// of the configuration, in the controller's float type.
    fn build(cfg64: &Config, eps: EpsTable<R>) -> Result<Controller<R>, ConfigError> {
        // A parameter finite in f64 may overflow R (and the paper's checks must hold in R).
        let p: Params<R> = cfg64.params.cast();
        p.validate()?;
        if !eps.values().iter().all(|v| v.is_finite()) {
            return Err(ConfigError::new("eps_table", "eps(x1*) overflows the controller's float type"));
        }
        // The adaptive controller's settings act only while it is on; they are kept (and
        // were checked) either way.
        let on = cfg64.active_adaptive().is_some();
        let a = &cfg64.adaptive.cfg;
        // Sample counts from the f64 values (the same integers whatever R is).
        let ts = cfg64.params.Ts;
        let dead_samples = samples(cfg64.valve.valve_dead_time, ts);
        let d = &cfg64.deactivation;
        let rest_predict = a.shaping.rest_predict.on;
        let context =
            LoadContext { on, rest_predict, ts, dead_samples, band_enter: d.band_enter, band_leave: d.band_leave, p_min: cfg64.faults.p_min };
        let paper_law = cfg64.law != Law::PwmPid;
        Ok(Controller {
            cfg64: *cfg64,
            params: p,
            consts: Consts::new(&p),
            eps,
            dwell_samples: samples(cfg64.valve.min_dwell, ts),
            dead_samples,
            preview_samples: samples(cfg64.reference.ref_preview, ts),
            limits: Limits::new(&cfg64.faults, &p)?,
            filter: VelocityFilter::new(cfg64.observer.velocity_pole, ts),
            air: if on { a.air } else { AirConfig::RAW },
            load: LoadModel::new(&a.load, &context)?,
            laws: Laws::new(cfg64.law, PwmGains::new(&cfg64.pwm, ts)?),
            deact: Deactivation::new(d, if on { a.ramp_band_scale } else { 1.0 }, paper_law)?,
            shaping: Shaping::new(&a.shaping, on)?,
            st: ControllerState::default(),
            setpoint: SetPoint::INVALID,
            xr_at: At::new(R::NAN),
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
        &self.st.load.est
    }

    /// Back to the nominal load curve (forget what was learnt, the set-point memory too).
    pub fn reset_load_estimate(&mut self) {
        self.st.load.reset();
    }

    /// Set the load estimate (e.g. one learnt earlier), each knot clamped to ±adapt_bound;
    /// non-finite knots become 0.
    #[allow(clippy::manual_clamp)]
    pub fn set_load_estimate(&mut self, est: &LoadEstimate<R>) {
        let b = self.load.bound();
        for (d, s) in self.st.load.est.c.iter_mut().zip(est.c.iter()) {
            *d = if s.is_finite() { s.max(-b).min(b) } else { R::ZERO };
        }
        let b2 = R::of(2.0) * b;
        for (d, s) in self.st.load.est.theta.iter_mut().zip(est.theta.iter()) {
            *d = if s.is_finite() { s.max(-b2).min(b2) } else { R::ZERO };
        }
        // The fit's sums travel as they are (non-finite ones restart the fit).
        let finite = est.info.iter().chain(est.rhs.iter()).all(|v| v.is_finite());
        self.st.load.est.info = if finite { est.info } else { [R::ZERO; 6] };
        self.st.load.est.rhs = if finite { est.rhs } else { [R::ZERO; estimator::BASIS] };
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

    /// The stages' states (a copy).
    pub fn state(&self) -> ControllerState<R> {
        self.st
    }

    /// Back to a saved state: the exact inverse of [`Controller::state`] for a state it gave.
    /// A forged one is made consistent where a stage relies on it (the pulse direction is a
    /// sign; the memory's clock is not behind its entries' stamps, or the next store would
    /// look older than they are).
    pub fn restore(&mut self, s: &ControllerState<R>) {
        self.st = *s;
        let shaping = &mut self.st.shaping;
        shaping.pulse_dir = shaping.pulse_dir.signum();
        let memory = &mut self.st.load.memory;
        memory.clock = memory.age.iter().fold(memory.clock, |c, a| c.max(*a));
        // Derived state: recomputed from cfg and x1* by the next step.
        self.setpoint = SetPoint::INVALID;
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
    /// [`crate::ReferenceConfig::ref_preview`] ahead of this sample (ignored when that is 0). The laws take
    /// the reference [`crate::ReferenceConfig::ref_preview`] describes; [`Output::x1_ref`] is that
    /// reference. A non-finite `x1_ref_ahead` is not used (x1* itself is).
    pub fn step_with_preview(&mut self, m: Measurement<R>, x1_ref: R, x1_ref_ahead: R) -> Output<R> {
        let xr = self.st.reference.preview.reference(self.preview_samples, x1_ref, x1_ref_ahead);
        self.sample(m, xr)
    }

    /// One sample with the reference the laws take, through the stages in order.
    fn sample(&mut self, m: Measurement<R>, x1_ref: R) -> Output<R> {
        let (p, c) = (self.params, self.consts);
        // Faults: stuck sensors are judged with the same valve open for longer than the dead time.
        let st = &mut self.st;
        let open_long = st.driver.valve != Valve::Closed && st.driver.held > self.dead_samples;
        let fault = st.faults.check(&self.limits, &m, x1_ref, open_long);
        // Reference: x1* clamped, held or moving, and the values at x1* alone.
        let r = st.reference.sample(&p, &self.eps, &mut self.setpoint, x1_ref);
        let (xr, eps) = (r.x, self.setpoint.eps);
        // V(x1), shared by x3 = p·V (eq. 15), z3 and ln(V/V*).
        let v_x1 = model::volume(&p, m.position);
        let x3_meas = m.pressure * v_x1;
        let x3_est = if x3_meas.is_finite() { x3_meas } else { R::ZERO };
        if st.faults.update(&self.limits, fault) {
            // Recovered: the filter restarts at rest, no deactivation is latched.
            st.velocity.reset();
            st.latched = false;
        }
        if st.faults.fault.is_some() {
            return self.safe_hold(xr, eps, x3_est);
        }
        // Observer: velocity and the air.
        let x1 = m.position;
        let x2 = self.filter.update(&mut st.velocity, x1);
        let (valve, held) = (st.driver.valve, st.driver.held);
        let x3 = st.air.update(&self.air, self.dead_samples, x3_meas, x3_est, valve, held);
        // Load model: learns from this sample before the laws use it.
        let (at_eq, latched) = (st.shaping.holding(), st.latched);
        let input = LoadInput { x1, x2, x3, xr, pressure: m.pressure, valve, held, at_eq, latched };
        // x1 and x1* with the load functions' shared evaluations (at x1*: kept while it is held).
        let xr_at = if self.xr_at.x.bits() == xr.bits() { self.xr_at } else { At::new(xr) };
        let mut at = Points { x1: At::new(x1), xr: xr_at, prev_xr: self.xr_at };
        let learnt = self.load.sample(&mut st.load, &p, &input, &mut at);
        if learnt.stepped {
            st.shaping.release();
        }
        // The laws' set-point load, computed at most once per sample, after the learning.
        let mut target = None;
        let pred = self.load.predicted_rest(&st.load, &p, &c, &mut self.setpoint, &mut target, &mut at.xr, x3, st.air.n);
        if r.moving {
            st.shaping.cancel_pulse();
        }
        // Deactivation by position first: it judges the predicted rest while the piston moves.
        let x1_rule = match pred {
            Some((xp, _)) if !self.load.settled(&st.load) => xp,
            _ => x1,
        };
        let by_position = self.deact.by_position(&mut st.latched, x1_rule, xr, r.moving);
        // Law: only what the decision needs.
        let layer = self.shaping.has_layer();
        let sw = layer || (self.laws.is_paper() && by_position != Some(true));
        let needs = Needs { sw, lyapunov: self.full_outputs || self.deact.is_lyapunov(), s_value: layer };
        let input = LawInput { x1, x2, x3, xr, v_x1 };
        let e = self.laws.evaluate(&p, &c, &input, needs, eps, &self.load, &st.load, &mut self.setpoint, &mut target, &mut at);
        self.xr_at = at.xr;
        let hold = self.shaping.layer(&mut st.shaping, e.switching(), st.air.n, learnt.hold);
        let (w, mode) = self.laws.w(&mut st.pwm, &p, &e, hold, &input);
        // Deactivation, then the timed pulse, then the valve driver.
        let off = self.deact.decide(&mut st.latched, by_position, x1, xr, e.V1, e.V2, r.moving);
        let (w, mode) = if off { (R::ZERO, Mode::Deactivated) } else { (w, mode) };
        let (w, mode) = self.shaping.pulse(&mut st.shaping, &p, w, mode, pred, x3, m.pressure, xr, valve);
        let valve = st.driver.apply(Valve::from_w(w), self.dwell_samples, false);
        Output {
            valve,
            w,
            mode,
            V1: e.V1,
            V2: e.V2,
            velocity_est: x2,
            x3_est,
            switch_count: st.driver.switch_count,
            fault: None,
            x1_ref: xr,
            eps,
            fl_ref: e.fl_ref,
            learning: learnt.learning,
        }
    }

    /// A fault (or a recovery not yet complete): the valves are held closed and every stage
    /// restarts.
    fn safe_hold(&mut self, xr: R, eps: R, x3_est: R) -> Output<R> {
        let st = &mut self.st;
        st.velocity.reset();
        st.latched = false;
        st.load.on_fault();
        st.air.reset();
        st.shaping.on_fault();
        st.pwm = PwmPid { integral: R::ZERO, ..PwmPid::default() };
        let valve = st.driver.apply(Valve::Closed, 0, true);
        Output {
            valve,
            w: R::ZERO,
            mode: Mode::Fault,
            V1: R::ZERO,
            V2: R::ZERO,
            velocity_est: R::ZERO,
            x3_est,
            switch_count: st.driver.switch_count,
            fault: st.faults.fault,
            x1_ref: xr,
            eps,
            fl_ref: R::ZERO,
            learning: false,
        }
    }
}
