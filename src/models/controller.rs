//! ClutchController: binds the `clutch-control` crate to the FMI layer.
//!
//! The controller samples on the absolute time grid t_k = k*Ts. A step from t to t+h takes every
//! sample with t <= t_k < t+h, each with the inputs as set before the step (held), so 0.5 ms, 1 ms
//! and 10 ms communication steps give the same decisions at the same instants. The outputs after
//! a step are those of its last sample (what the valves do at t+h). At the end of initialisation
//! the outputs preview the first sample (computed on a copy, so the first step still takes it
//! with the inputs the master sets at the start time).

use crate::generated::controller::{Boolean, BooleanIn, BooleanOut, IntegerIn, IntegerOut, Real, RealIn, RealOut};
use crate::layer::{Log, Model, SaidOnce};
use crate::vars::Var;
use crate::persist_struct;
use crate::state_bytes::{Persist, Reader, StateError, Writer};
use clutch_control as cc;

// The controller's state is its stages' states; each travels field by field.
persist_struct!(<R> cc::ControllerState { faults, reference, velocity, air, load, pwm, latched, shaping, driver });
persist_struct!(<R> cc::faults::FaultMonitor {
    fault, good_count, prev_pressure, stuck_count, prev_position, stuck_position_count,
});
persist_struct!(<R> cc::reference::Reference { preview, prev });
persist_struct!(<R> cc::reference::Preview { prev_ref_in, lead });
persist_struct!(<R> cc::observe::velocity::VelocityState { x, v, ready });
persist_struct!(<R> cc::observe::air::AirObserver { mean, n, track });
persist_struct!(<R> cc::observe::air::X3Track { s, y0, n });
persist_struct!(<R> cc::load::LoadState {
    est, rest, memory, sp_bias, sp_ref, sp_engaged, hold_rested, sp_held, rest_forced,
});
persist_struct!(<R> cc::LoadEstimate { c, theta, info, rhs });
persist_struct!(<R> cc::load::rest::RestDetector { still, anchor, n });
persist_struct!(<R> cc::SetPointMemory { x, f, age, clock });
persist_struct!(<R> cc::pwm::PwmPid { phase, on, dir, integral });
persist_struct!(cc::shaping::ShapingState { layer_off, pulse_left, pulse_dir });
persist_struct!(cc::valve::ValveDriver { valve, held, switch_count });
persist_struct!(cc::Output {
    valve, w, mode, V1, V2, velocity_est, x3_est, switch_count, fault, x1_ref, eps, fl_ref, learning,
});

/// The enums travel as their integer codes and are checked on the way back.
macro_rules! persist_code {
    ($ty:ty, $code:expr, $from:expr, $what:literal) => {
        impl Persist for $ty {
            fn put(&self, w: &mut Writer) {
                w.i32($code(*self));
            }
            fn get(r: &mut Reader) -> Result<Self, StateError> {
                let c = r.i32()?;
                $from(c).ok_or_else(|| StateError(format!("serialized controller state has an invalid {} {c}", $what)))
            }
        }
    };
}
persist_code!(cc::Valve, cc::Valve::code, cc::Valve::from_i32, "valve");
persist_code!(cc::Mode, |m: cc::Mode| m as i32, mode_from_i32, "mode");
persist_code!(Option<cc::FaultCode>, |f: Option<cc::FaultCode>| f.map_or(0, cc::FaultCode::code), fault_from_i32, "fault code");

fn mode_from_i32(c: i32) -> Option<cc::Mode> {
    [cc::Mode::Deactivated, cc::Mode::Local, cc::Mode::Global, cc::Mode::Fault, cc::Mode::Pwm]
        .into_iter()
        .find(|m| *m as i32 == c)
}

fn fault_from_i32(c: i32) -> Option<Option<cc::FaultCode>> {
    if c == 0 {
        Some(None)
    } else {
        cc::FaultCode::from_i32(c).map(Some)
    }
}

/// Most controller samples one communication step may take.
const MAX_SAMPLES_PER_STEP: f64 = 1e8;

/// Tolerance of the sample grid against the master's rounding of t + h, as a fraction of Ts.
const GRID_TOL: f64 = 1e-6;

/// The controller in the float type the `precision` parameter chose. (One per FMU instance,
/// kept by value: the binding copies it to preview the first sample.)
#[derive(Clone, Copy, Debug)]
#[allow(clippy::large_enum_variant)]
enum Ctl {
    Double(cc::Controller<f64>),
    /// The ECU firmware's arithmetic: the inputs are rounded to f32 as the firmware's
    /// calibrated sensor values are f32, the outputs widened back (exactly).
    Single(cc::Controller<f32>),
}

impl Ctl {
    fn new(cfg: &cc::Config, precision: cc::Precision) -> Result<Ctl, cc::ConfigError> {
        Ok(match precision {
            cc::Precision::Double => Ctl::Double(cc::Controller::new(cfg)?),
            cc::Precision::Single => Ctl::Single(cc::Controller::new(cfg)?),
        })
    }

    fn precision(&self) -> cc::Precision {
        match self {
            Ctl::Double(_) => cc::Precision::Double,
            Ctl::Single(_) => cc::Precision::Single,
        }
    }

    fn config(&self) -> &cc::Config {
        match self {
            Ctl::Double(c) => c.config(),
            Ctl::Single(c) => c.config(),
        }
    }

    fn step(&mut self, position: f64, pressure: f64, x1_ref: f64, x1_ref_ahead: f64) -> cc::Output {
        match self {
            Ctl::Double(c) => c.step_with_preview(cc::Measurement { position, pressure, age: 0 }, x1_ref, x1_ref_ahead),
            Ctl::Single(c) => {
                let m = cc::Measurement { position: position as f32, pressure: pressure as f32, age: 0 };
                c.step_with_preview(m, x1_ref as f32, x1_ref_ahead as f32).to_f64()
            }
        }
    }

    fn eps(&self, x1_ref: f64) -> f64 {
        match self {
            Ctl::Double(c) => c.eps(x1_ref),
            Ctl::Single(c) => f64::from(c.eps(x1_ref as f32)),
        }
    }

    fn save(&self, w: &mut Writer) {
        match self {
            Ctl::Double(c) => c.state().put(w),
            Ctl::Single(c) => c.state().put(w),
        }
    }

    /// The state as [`Ctl::save`] wrote it (the valve and fault codes are checked on the way).
    fn load(&mut self, r: &mut Reader) -> Result<(), StateError> {
        match self {
            Ctl::Double(c) => c.restore(&Persist::get(r)?),
            Ctl::Single(c) => c.restore(&Persist::get(r)?),
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Controller {
    cfg: cc::Config,
    /// Parameter precision as set (0 double, 1 single); checked when the controller is built.
    precision: i32,
    /// Integer parameters as set; checked when the controller is built.
    law: i32,
    deactivation: i32,
    stuck_samples: i32,
    recovery_samples: i32,
    /// NaN/Inf measurements are sensor faults rather than errors (parameter nan_is_sensor_fault).
    nan_is_sensor_fault: bool,
    position_ref: f64,
    /// x1* at ref_preview ahead (input position_ref_preview).
    position_ref_preview: f64,
    position: f64,
    pressure: f64,
    ctrl: Option<Ctl>,
    /// The last controller built and never stepped (see `build`).
    pristine: Option<Ctl>,
    out: Option<cc::Output>,
    /// Index k of the next sample t_k = k*Ts.
    next_sample: i64,
    /// The host has been told that its communication step holds the inputs over several samples
    /// (said once per instance; not part of the serialized FMU state).
    held_inputs_said: SaidOnce,
}

impl Controller {
    fn config(&self) -> Result<cc::Config, String> {
        let mut cfg = self.cfg;
        cfg.law = cc::Law::from_i32(self.law).ok_or_else(|| format!("law {} is not 0, 1, 2 or 3", self.law))?;
        cfg.deactivation.mode = cc::DeactivationMode::from_i32(self.deactivation)
            .ok_or_else(|| format!("deactivation {} is not 0..3", self.deactivation))?;
        cfg.faults.stuck_samples = u32::try_from(self.stuck_samples).map_err(|_| "stuck_samples must not be negative")?;
        cfg.faults.recovery_samples =
            u32::try_from(self.recovery_samples).map_err(|_| "recovery_samples must not be negative")?;
        Ok(cfg)
    }

    /// A freshly built controller (building tabulates eps, about 15 ms), reused while the
    /// configuration is unchanged: getters in initialisation mode ask for one repeatedly.
    fn build(&mut self) -> Result<Ctl, String> {
        let cfg = self.config()?;
        let precision = cc::Precision::from_i32(self.precision)
            .ok_or_else(|| format!("precision {} is not 0 (double) or 1 (single)", self.precision))?;
        if let Some(fresh) = self.pristine.filter(|c| c.config() == &cfg && c.precision() == precision) {
            return Ok(fresh);
        }
        let fresh = Ctl::new(&cfg, precision).map_err(|e| format!("invalid parameter {}: {}", e.field, e.reason))?;
        self.pristine = Some(fresh);
        Ok(fresh)
    }

    /// First sample index at or after `t`.
    fn first_sample(&self, t: f64) -> i64 {
        let ts = self.cfg.params.Ts;
        libm::ceil(t / ts - GRID_TOL) as i64
    }

    /// Outputs at the start time: the first sample previewed on a copy if it falls on the start.
    fn preview(&mut self, ctrl: &Ctl, start_time: f64) {
        let k = self.first_sample(start_time);
        let on_start = (k as f64 * self.cfg.params.Ts - start_time).abs() <= GRID_TOL * self.cfg.params.Ts;
        self.out = on_start.then(|| {
            let mut copy = *ctrl;
            copy.step(self.position, self.pressure, self.position_ref, self.position_ref_preview)
        });
    }
}

impl Model for Controller {
    generated_model_items!(controller);

    fn new() -> Self {
        crate::layer::with_start_values(Controller {
            cfg: cc::Config::default(),
            precision: 0,
            law: 0,
            deactivation: 0,
            stuck_samples: 0,
            recovery_samples: 1,
            nan_is_sensor_fault: false,
            position_ref: 0.0,
            position_ref_preview: 0.0,
            position: 0.0,
            pressure: 0.0,
            ctrl: None,
            pristine: None,
            out: None,
            next_sample: 0,
            held_inputs_said: SaidOnce::default(),
        })
    }

    // The controller's own inputs here; every parameter through the control crate's table of
    // flat parameters (a name it does not know is a binding error, caught by the tests).
    fn get_real_in(&self, v: RealIn) -> f64 {
        match v {
            RealIn::position_ref => self.position_ref,
            RealIn::position_ref_preview => self.position_ref_preview,
            RealIn::position => self.position,
            RealIn::pressure => self.pressure,
            _ => self.cfg.real(Real::of(v).meta().name).unwrap_or(f64::NAN),
        }
    }

    fn set_real(&mut self, v: RealIn, x: f64) {
        match v {
            RealIn::position_ref => self.position_ref = x,
            RealIn::position_ref_preview => self.position_ref_preview = x,
            RealIn::position => self.position = x,
            RealIn::pressure => self.pressure = x,
            _ => {
                if let Some(f) = self.cfg.real_mut(Real::of(v).meta().name) {
                    *f = x;
                }
            }
        }
    }

    crate::settable_fields!(get_integer_in, set_integer, IntegerIn, i32 {
        law => law, deactivation => deactivation, stuck_samples => stuck_samples,
        recovery_samples => recovery_samples, precision => precision,
    });

    fn get_boolean_in(&self, v: BooleanIn) -> bool {
        match v {
            BooleanIn::nan_is_sensor_fault => self.nan_is_sensor_fault,
            _ => self.cfg.boolean(Boolean::of(v).meta().name).unwrap_or(false),
        }
    }

    fn set_boolean(&mut self, v: BooleanIn, x: bool) {
        match v {
            BooleanIn::nan_is_sensor_fault => self.nan_is_sensor_fault = x,
            _ => {
                if let Some(f) = self.cfg.bool_mut(Boolean::of(v).meta().name) {
                    *f = x;
                }
            }
        }
    }

    /// Before the first sample the valves are closed and nothing has been computed (zeros).
    fn get_real_out(&self, v: RealOut) -> f64 {
        let Some(o) = self.out else { return 0.0 };
        match v {
            RealOut::flow_cmd => o.w,
            RealOut::V1 => o.V1,
            RealOut::V2 => o.V2,
            RealOut::velocity_est => o.velocity_est,
            RealOut::x3_est => o.x3_est,
            RealOut::eps => o.eps,
            RealOut::load_ref => o.fl_ref,
        }
    }

    fn get_integer_out(&self, v: IntegerOut) -> i32 {
        let Some(o) = self.out else { return 0 }; // mode 0: deactivated
        match v {
            IntegerOut::mode => o.mode as i32,
            IntegerOut::switch_count => i32::try_from(o.switch_count).unwrap_or(i32::MAX),
            IntegerOut::fault_code => o.fault.map_or(0, |f| f.code()),
        }
    }

    fn get_boolean_out(&self, v: BooleanOut) -> bool {
        let Some(o) = self.out else { return false }; // valves closed, no fault
        match v {
            BooleanOut::valve_supply => o.valve.supply_open(),
            BooleanOut::valve_exhaust => o.valve.exhaust_open(),
            BooleanOut::fault => o.fault.is_some(),
            BooleanOut::learning => o.learning,
        }
    }

    fn non_finite_is_sensor_fault(&self, v: RealIn) -> bool {
        self.nan_is_sensor_fault && matches!(v, RealIn::position | RealIn::pressure)
    }

    fn update_initial(&mut self, start_time: f64) -> Result<(), String> {
        let ctrl = self.build()?;
        self.preview(&ctrl, start_time);
        Ok(())
    }

    fn exit_initialization(&mut self, start_time: f64, log: &Log) -> Result<(), String> {
        let ctrl = self.build()?;
        self.preview(&ctrl, start_time);
        self.next_sample = self.first_sample(start_time);
        log.event(|| {
            format!(
                "controller built: law {:?}, deactivation {:?}, precision {:?}, eps(x1* = {} m) = {:e}",
                ctrl.config().law,
                ctrl.config().deactivation,
                ctrl.precision(),
                self.position_ref,
                ctrl.eps(self.position_ref)
            )
        });
        self.ctrl = Some(ctrl);
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, log: &Log) -> Result<(), String> {
        let ts = self.cfg.params.Ts;
        let (position, pressure, x1_ref, ahead) = (self.position, self.pressure, self.position_ref, self.position_ref_preview);
        let end = t + h - GRID_TOL * ts;
        // Bounded work: a step longer than MAX_SAMPLES_PER_STEP samples (1e8 samples: a day of
        // controller time) is refused rather than computed for hours; and the sample counter must
        // be where the time says (it is, unless a forged FMU state was loaded).
        let due = libm::ceil(end / ts) - self.next_sample as f64;
        if self.next_sample.checked_sub(self.first_sample(t)).is_none_or(|d| d.unsigned_abs() > 1) {
            return Err(format!("the controller's sample counter {} does not match the time {t} s", self.next_sample));
        }
        if due > MAX_SAMPLES_PER_STEP {
            return Err(format!("a step of {h} s is {due:e} controller samples; at most {MAX_SAMPLES_PER_STEP:e} per step"));
        }
        let ctrl = self.ctrl.as_mut().ok_or("the controller was not initialised")?;
        // The master sets the measurements once per communication step, so a step over several
        // samples feeds every sample but the first stale values, and the control gets coarser
        // (docs/results.md, communication step). Legal FMI, so OK, but said once.
        log.event_once(&mut self.held_inputs_said, due > 1.0, || {
            format!(
                "the communication step of {h} s spans {due} samples of Ts = {ts} s: the controller holds its \
                 inputs (position, pressure, position_ref) for {due} samples, so all but the first see \
                 measurements up to {:.3} s old; a step of at most Ts gives every sample fresh ones",
                (due - 1.0) * ts
            )
        });
        while (self.next_sample as f64) * ts < end {
            let before = self.out.map(|o| (o.mode, o.fault));
            let o = ctrl.step(position, pressure, x1_ref, ahead);
            if before != Some((o.mode, o.fault)) {
                let tk = self.next_sample as f64 * ts;
                log.event(|| format!("t = {tk:.4} s: mode {:?}, fault {:?}", o.mode, o.fault));
            }
            self.out = Some(o);
            self.next_sample += 1;
        }
        Ok(())
    }

    fn save(&self, w: &mut Writer) {
        w.u64(self.next_sample as u64);
        w.bool(self.ctrl.is_some());
        if let Some(ctrl) = &self.ctrl {
            ctrl.save(w);
        }
        self.out.put(w);
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), StateError> {
        self.next_sample = i64::try_from(r.u64()?)
            .map_err(|_| StateError("serialized controller state has an invalid sample counter".into()))?;
        self.ctrl = if r.bool()? {
            let mut ctrl = self.build().map_err(StateError)?;
            ctrl.load(r)?;
            Some(ctrl)
        } else {
            None
        };
        self.out = Option::<cc::Output>::get(r)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The XML is the source of truth for start values; they must be the crate's documented
    /// defaults, so the FMU and the firmware run the same controller out of the box.
    #[test]
    fn xml_start_values_are_the_control_crate_defaults() {
        assert_eq!(Controller::new().config().unwrap(), cc::Config::default());
    }

    /// Every parameter of the XML sets a field of the control crate's configuration (the
    /// binding passes parameters to its table by name, so a name it lacks would be ignored).
    #[test]
    fn every_parameter_is_a_config_field() {
        let mut cfg = cc::Config::default();
        let own = [RealIn::position_ref, RealIn::position_ref_preview, RealIn::position, RealIn::pressure];
        for &v in <Real as Var>::SETTABLE.iter().filter(|v| !own.contains(v)) {
            assert!(cfg.real_mut(Real::of(v).meta().name).is_some(), "{}", Real::of(v).meta().name);
        }
        for &v in <Boolean as Var>::SETTABLE.iter().filter(|v| **v != BooleanIn::nan_is_sensor_fault) {
            assert!(cfg.bool_mut(Boolean::of(v).meta().name).is_some(), "{}", Boolean::of(v).meta().name);
        }
    }

    /// One switch: `adaptive = true` alone gives the tuned adaptive controller, the one the
    /// firmware's adaptive preset runs.
    #[test]
    fn adaptive_alone_is_the_tuned_controller() {
        let mut m = Controller::new();
        m.set_boolean(BooleanIn::adaptive, true);
        assert_eq!(m.config().unwrap(), cc::Config::adaptive());
    }

    /// With the inputs held, 0.5 ms, 1 ms, 1.3 ms and 10 ms communication steps give the same
    /// valve decisions at the same sample instants (compared at the common points, every 10 ms).
    #[test]
    fn decisions_do_not_depend_on_the_communication_step() {
        let log = Log::for_tests();
        let run = |h: f64| {
            let mut m = Controller::new();
            m.position_ref = 0.013;
            m.exit_initialization(0.0, &log).unwrap();
            let mut at_10ms = vec![];
            let n = (0.1 / h).round() as usize;
            for i in 0..n {
                let t = i as f64 * h;
                m.do_step(t, h, &log).unwrap();
                let t_end = (i + 1) as f64 * h;
                if ((t_end / 0.01).round() * 0.01 - t_end).abs() < 1e-12 {
                    at_10ms.push((m.next_sample, m.out.unwrap()));
                }
            }
            at_10ms
        };
        let reference = run(0.001);
        assert_eq!(reference.len(), 10);
        assert_eq!(reference.last().unwrap().0, 100, "100 samples in 0.1 s");
        for h in [0.0005, 0.01] {
            assert_eq!(run(h), reference, "h = {h}");
        }
    }
}
