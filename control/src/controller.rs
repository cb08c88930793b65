//! The controller: the stages, and one sample through them top to bottom
//! (measurement → faults → reference → observer → load model → law → deactivation →
//! shaping → valve driver).

use crate::config::samples;
use crate::deactivation::{Deactivation, Thresholds};
use crate::eps::{self, EpsTable};
use crate::faults::{FaultMonitor, Limits};
use crate::law::{LawInput, Laws, Needs};
use crate::load::estimator::{self, LoadEstimate};
use crate::load::{LoadInput, LoadModel};
use crate::model::{self, Consts};
use crate::observe::air::{AirConfig, AirObserver, X3Track};
use crate::observe::velocity::VelocityFilter;
use crate::pwm::{PwmGains, PwmPid};
use crate::real::Real;
use crate::reference::{Reference, SetPoint};
use crate::shaping::Shaping;
use crate::valve::{Valve, ValveDriver};
use crate::{Config, ConfigError, ControllerState, FaultCode, Measurement, Mode, Output};

/// The controller. `Copy` on purpose: the FMU previews a sample on a copy.
#[derive(Clone, Copy, Debug)]
pub struct Controller<R = f64> {
    /// The configuration as given (f64), for [`Controller::config`] and the constructor.
    cfg64: Config,
    /// The active configuration ([`Config::active`]) in the controller's float type.
    cfg: Config<R>,
    /// Parameter products and quotients used every sample.
    consts: Consts<R>,
    eps: EpsTable<R>,
    dwell_samples: u32,
    dead_samples: u32,
    preview_samples: u32,
    limits: Limits<R>,
    faults: FaultMonitor<R>,
    reference: Reference<R>,
    /// Values that depend only on x1* (derived state: not in [`ControllerState`];
    /// `restore` invalidates it).
    setpoint: SetPoint<R>,
    filter: VelocityFilter<R>,
    air_cfg: AirConfig,
    air: AirObserver<R>,
    load: LoadModel<R>,
    laws: Laws<R>,
    deact: Deactivation<R>,
    shaping: Shaping<R>,
    driver: ValveDriver,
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
        let ts = cfg64.params.Ts;
        let dead_samples = samples(cfg64.valve_dead_time, ts);
        let p = &cfg.params;
        let thresholds =
            Thresholds { c1: cfg.c1, c2: cfg.c2, band: cfg.band, band_enter: cfg.band_enter, band_leave: cfg.band_leave };
        let pwm_gains = PwmGains {
            period: samples(cfg64.pwm_period, ts).max(1),
            ts: p.Ts,
            kp: cfg.pid_kp,
            ki: cfg.pid_ki,
            kd: cfg.pid_kd,
            deadband: cfg.pid_deadband,
            exhaust_scale: cfg.pid_exhaust_scale,
            i_max: cfg.pid_i_max,
        };
        Ok(Controller {
            cfg64: *cfg64,
            cfg,
            consts: Consts::new(p),
            eps,
            dwell_samples: samples(cfg64.min_dwell, ts),
            dead_samples,
            preview_samples: samples(cfg64.ref_preview, ts),
            limits: Limits::new(&cfg),
            faults: FaultMonitor::new(),
            reference: Reference::default(),
            setpoint: SetPoint::INVALID,
            filter: VelocityFilter::new(cfg64.velocity_pole, ts),
            air_cfg: AirConfig { average: cfg.x3_average, track: cfg.x3_track },
            air: AirObserver::default(),
            load: LoadModel::new(&cfg, cfg64, dead_samples),
            laws: Laws::new(cfg.law, pwm_gains),
            deact: Deactivation::new(cfg.deactivation, thresholds, cfg.ramp_band_scale, cfg.law != crate::Law::PwmPid),
            shaping: Shaping::new(&cfg),
            // Closed "since forever": the first command is not delayed by the dwell.
            driver: ValveDriver { held: u32::MAX, ..ValveDriver::default() },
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
        &self.load.est
    }

    /// Back to the nominal load curve (forget what was learnt, the set-point memory too).
    pub fn reset_load_estimate(&mut self) {
        self.load.reset();
    }

    /// Set the load estimate (e.g. one learnt earlier), each knot clamped to ±adapt_bound;
    /// non-finite knots become 0.
    #[allow(clippy::manual_clamp)]
    pub fn set_load_estimate(&mut self, est: &LoadEstimate<R>) {
        let b = self.cfg.adapt_bound;
        for (d, s) in self.load.est.c.iter_mut().zip(est.c.iter()) {
            *d = if s.is_finite() { s.max(-b).min(b) } else { R::ZERO };
        }
        let b2 = R::of(2.0) * b;
        for (d, s) in self.load.est.theta.iter_mut().zip(est.theta.iter()) {
            *d = if s.is_finite() { s.max(-b2).min(b2) } else { R::ZERO };
        }
        // The fit's sums travel as they are (non-finite ones restart the fit).
        let finite = est.info.iter().chain(est.rhs.iter()).all(|v| v.is_finite());
        self.load.est.info = if finite { est.info } else { [R::ZERO; 6] };
        self.load.est.rhs = if finite { est.rhs } else { [R::ZERO; estimator::BASIS] };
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
        let (load, air) = (&self.load, &self.air);
        ControllerState {
            filter_x: self.filter.x.to_f64(),
            filter_v: self.filter.v.to_f64(),
            filter_ready: self.filter.ready,
            valve: self.driver.valve.code(),
            valve_held: self.driver.held,
            switch_count: self.driver.switch_count,
            deact_latched: self.deact.latched,
            fault: self.faults.fault.map_or(0, FaultCode::code),
            good_count: self.faults.good_count,
            prev_pressure: self.faults.prev_pressure.to_f64(),
            stuck_count: self.faults.stuck_count,
            prev_position: self.faults.prev_position.to_f64(),
            prev_ref: self.reference.prev.to_f64(),
            stuck_position_count: self.faults.stuck_position_count,
            load_c: load.est.c.map(R::to_f64),
            load_theta: load.est.theta.map(R::to_f64),
            load_info: load.est.info.map(R::to_f64),
            load_rhs: load.est.rhs.map(R::to_f64),
            rest_still: load.rest.still,
            rest_n: load.rest.n,
            rest_anchor: load.rest.anchor.to_f64(),
            x3_mean: air.mean.to_f64(),
            x3_n: air.n,
            x3_track_s: air.track.s.map(|v| v.to_f64()),
            x3_track_y0: air.track.y0.to_f64(),
            x3_track_n: air.track.n,
            layer_off: self.shaping.layer_off,
            pwm_phase: self.laws.pwm.phase,
            pwm_on: self.laws.pwm.on,
            pwm_dir: self.laws.pwm.dir,
            pid_integral: self.laws.pwm.integral.to_f64(),
            sp_bias: load.sp_bias.to_f64(),
            sp_ref: load.sp_ref.to_f64(),
            sp_engaged: load.sp_engaged,
            mem_x: load.memory.x.map(R::to_f64),
            mem_f: load.memory.f.map(R::to_f64),
            mem_age: load.memory.age,
            mem_clock: load.memory.clock,
            hold_rested: load.hold_rested,
            sp_held: load.sp_held,
            pulse_left: self.shaping.pulse_left,
            pulse_dir: self.shaping.pulse_dir,
            rest_forced: load.rest_forced,
            prev_ref_in: self.reference.preview.prev_ref_in.to_f64(),
            preview_lead: self.reference.preview.lead.to_f64(),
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
        self.deact.latched = s.deact_latched;
        self.faults.fault = if s.fault == 0 {
            None
        } else {
            Some(FaultCode::from_i32(s.fault).unwrap_or(FaultCode::InvalidState))
        };
        self.faults.good_count = s.good_count;
        self.faults.prev_pressure = R::of(s.prev_pressure);
        self.faults.stuck_count = s.stuck_count;
        self.faults.prev_position = R::of(s.prev_position);
        self.reference.prev = R::of(s.prev_ref);
        self.faults.stuck_position_count = s.stuck_position_count;
        let load = &mut self.load;
        // Exact copy: restore(state()) is the identity (also for non-finite knots, which
        // a later update or the law tolerates; use set_load_estimate to sanitise).
        load.est = LoadEstimate {
            c: s.load_c.map(R::of),
            theta: s.load_theta.map(R::of),
            info: s.load_info.map(R::of),
            rhs: s.load_rhs.map(R::of),
        };
        load.rest.still = s.rest_still;
        load.rest.n = s.rest_n;
        load.rest.anchor = R::of(s.rest_anchor);
        self.air = AirObserver {
            mean: R::of(s.x3_mean),
            n: s.x3_n,
            track: X3Track { s: s.x3_track_s.map(R::of), y0: R::of(s.x3_track_y0), n: s.x3_track_n },
        };
        self.shaping.layer_off = s.layer_off;
        self.laws.pwm.phase = s.pwm_phase;
        self.laws.pwm.on = s.pwm_on;
        self.laws.pwm.dir = s.pwm_dir;
        self.laws.pwm.integral = R::of(s.pid_integral);
        load.sp_bias = R::of(s.sp_bias);
        load.sp_ref = R::of(s.sp_ref);
        load.sp_engaged = s.sp_engaged;
        load.memory.x = s.mem_x.map(R::of);
        load.memory.f = s.mem_f.map(R::of);
        load.memory.age = s.mem_age;
        // A clock behind its entries' stamps (a forged or corrupted state) would make the
        // next store look older than they are.
        load.memory.clock = s.mem_age.iter().fold(s.mem_clock, |c, a| c.max(*a));
        load.hold_rested = s.hold_rested;
        load.sp_held = s.sp_held;
        self.shaping.pulse_left = s.pulse_left;
        self.shaping.pulse_dir = s.pulse_dir.signum();
        load.rest_forced = s.rest_forced;
        self.reference.preview.prev_ref_in = R::of(s.prev_ref_in);
        self.reference.preview.lead = R::of(s.preview_lead);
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
    /// [`Config::ref_preview`] ahead of this sample (ignored when that is 0). The laws take
    /// the reference [`Config::ref_preview`] describes; [`Output::x1_ref`] is that
    /// reference. A non-finite `x1_ref_ahead` is not used (x1* itself is).
    pub fn step_with_preview(&mut self, m: Measurement<R>, x1_ref: R, x1_ref_ahead: R) -> Output<R> {
        let xr = self.reference.preview.reference(self.preview_samples, x1_ref, x1_ref_ahead);
        self.sample(m, xr)
    }

    /// One sample with the reference the laws take, through the stages in order.
    fn sample(&mut self, m: Measurement<R>, x1_ref: R) -> Output<R> {
        let (p, c) = (self.cfg.params, self.consts);
        // Faults: stuck sensors are judged with the same valve open for longer than the dead time.
        let open_long = self.driver.valve != Valve::Closed && self.driver.held > self.dead_samples;
        let fault = self.faults.check(&self.limits, &m, x1_ref, open_long);
        // Reference: x1* clamped, held or moving, and the values at x1* alone.
        let r = self.reference.sample(&p, &self.eps, &mut self.setpoint, x1_ref);
        let (xr, eps) = (r.x, self.setpoint.eps);
        // V(x1), shared by x3 = p·V (eq. 15), z3 and ln(V/V*).
        let v_x1 = model::volume(&p, m.position);
        let x3_meas = m.pressure * v_x1;
        let x3_est = if x3_meas.is_finite() { x3_meas } else { R::ZERO };
        if self.faults.update(&self.limits, fault) {
            // Recovered: the filter restarts at rest, no deactivation is latched.
            self.filter.reset();
            self.deact.latched = false;
        }
        if self.faults.fault.is_some() {
            return self.safe_hold(xr, eps, x3_est);
        }
        // Observer: velocity and the air.
        let x1 = m.position;
        let x2 = self.filter.update(x1);
        let (valve, held) = (self.driver.valve, self.driver.held);
        let x3 = self.air.update(&self.air_cfg, self.dead_samples, x3_meas, x3_est, valve, held);
        // Load model: learns from this sample before the laws use it.
        let (at_eq, latched) = (self.shaping.holding(), self.deact.latched);
        let input = LoadInput { x1, x2, x3, xr, pressure: m.pressure, valve, held, at_eq, latched };
        let learnt = self.load.sample(&self.cfg, &input);
        if learnt.stepped {
            self.shaping.release();
        }
        // The laws' set-point load, computed at most once per sample, after the learning.
        let mut target = None;
        let pred = self.load.predicted_rest(&p, &c, &mut self.setpoint, &mut target, xr, x3, self.air.n);
        if r.moving {
            self.shaping.cancel_pulse();
        }
        // Deactivation by position first: it judges the predicted rest while the piston moves.
        let x1_rule = match pred {
            Some((xp, _)) if !self.load.settled() => xp,
            _ => x1,
        };
        let by_position = self.deact.by_position(x1_rule, xr, r.moving);
        // Law: only what the decision needs.
        let layer = self.shaping.has_layer();
        let sw = layer || (self.laws.is_paper() && by_position != Some(true));
        let needs = Needs { sw, lyapunov: self.full_outputs || self.deact.is_lyapunov(), s_value: layer };
        let input = LawInput { x1, x2, x3, xr, v_x1 };
        let e = self.laws.evaluate(&p, &c, &input, needs, eps, &self.load, &mut self.setpoint, &mut target);
        let hold = self.shaping.layer(e.switching(), self.air.n, learnt.hold);
        let (w, mode) = self.laws.w(&p, &e, hold, x1, x2, xr);
        // Deactivation, then the timed pulse, then the valve driver.
        let off = self.deact.decide(by_position, x1, xr, e.V1, e.V2, r.moving);
        let (w, mode) = if off { (R::ZERO, Mode::Deactivated) } else { (w, mode) };
        let (w, mode) = self.shaping.pulse(&p, w, mode, pred, x3, m.pressure, xr, valve);
        let valve = self.driver.apply(Valve::from_w(w), self.dwell_samples, false);
        Output {
            valve,
            w,
            mode,
            V1: e.V1,
            V2: e.V2,
            velocity_est: x2,
            x3_est,
            switch_count: self.driver.switch_count,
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
        self.filter.reset();
        self.deact.latched = false;
        self.load.on_fault();
        self.air.reset();
        self.shaping.on_fault();
        self.laws.pwm = PwmPid { integral: R::ZERO, ..PwmPid::default() };
        let valve = self.driver.apply(Valve::Closed, 0, true);
        Output {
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
        }
    }
}
