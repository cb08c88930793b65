//! The controller's configuration, nested by stage: each stage's settings are in its own
//! module, with their tuned defaults and checks; here they come together, with the presets
//! and the checks that span stages.
//!
//! An optional mechanism is a [`Switch`]: what depends on it is part of its settings, so it
//! cannot act without it. The FMU's flat parameters map onto this tree in one table
//! (src/models/controller.rs), by the same names.

use crate::deactivation::DeactivationConfig;
use crate::error::{fraction, ConfigError};
use crate::faults::FaultConfig;
use crate::law::Law;
use crate::load::LoadConfig;
use crate::observe::air::AirConfig;
use crate::observe::ObserverConfig;
use crate::params::Params;
use crate::pwm::PwmConfig;
use crate::reference::ReferenceConfig;
use crate::shaping::ShapingConfig;
use crate::valve::ValveConfig;

/// An optional mechanism and its settings. The settings are kept while it is off (an FMU
/// sets each parameter on its own, and switching a mechanism off and on again loses
/// nothing); the stages reach them only through [`Switch::get`], so nothing that belongs to
/// a mechanism acts without it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switch<T> {
    /// The mechanism acts.
    pub on: bool,
    /// Its settings (validated whether on or not).
    pub cfg: T,
}

impl<T> Switch<T> {
    /// On, with `cfg`.
    pub const fn on(cfg: T) -> Switch<T> {
        Switch { on: true, cfg }
    }

    /// Off, keeping `cfg`.
    pub const fn off(cfg: T) -> Switch<T> {
        Switch { on: false, cfg }
    }

    /// The settings if it is on.
    pub fn get(&self) -> Option<&T> {
        if self.on {
            Some(&self.cfg)
        } else {
            None
        }
    }
}

/// A named preset: its name (as presets.json spells it) and its configuration.
pub type Preset = (&'static str, fn() -> Config);

/// Full controller configuration (always f64; the controller rounds it to its float type).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// The paper's model and tuning parameters (appendix).
    pub params: Params,
    /// Faults: plausibility, stuck sensors, spikes, recovery.
    pub faults: FaultConfig,
    /// Reference: the preview.
    pub reference: ReferenceConfig,
    /// Observer: the velocity filter.
    pub observer: ObserverConfig,
    /// Law. Default [`Law::Combined`] (the paper's proposal, eq. 14).
    pub law: Law,
    /// The PWM + PID baseline's tuning (with [`Law::PwmPid`]).
    pub pwm: PwmConfig,
    /// Deactivation rule and thresholds.
    pub deactivation: DeactivationConfig,
    /// Valve driver: dwell, and the valves' dead time the stages assume.
    pub valve: ValveConfig,
    /// The adaptive controller ([`Adaptive`]), off by default (the paper's laws exactly).
    /// With the paper's laws only: the PWM + PID baseline learns nothing.
    pub adaptive: Switch<Adaptive>,
}

/// The adaptive controller: learn the clutch load online and use the estimate in the
/// switched laws (Combined, Local, Global) wherever fl appears (x3*, z3, s, V2), with the
/// observer, deactivation and shaping mechanisms that make it hold 0.2 mm under a wrong load
/// model. Every field starts at its tuned value: switching it on is all a user does
/// ([`Config::adaptive`]).
///
/// What the stability arguments still give, honestly: the laws are the paper's laws
/// with a different fl. While the estimate is frozen (no rest sample, or learning
/// finished) the paper's arguments (V2 non-increasing for the global law; the local
/// construction, with the caveat noted in [`crate::local`]) apply unchanged to the
/// *estimated* model; they say nothing about the true plant beyond that. The estimate
/// changes only at rest, with the valves closed, by a bounded amount per sample and
/// within ±`adapt_bound`; no proof of convergence of the combined learning-and-control
/// loop is claimed. The closed-loop tests (tests/adaptive.rs) are the evidence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptive {
    /// Observer: closed-valve mean and open-valve track of the air.
    pub air: AirConfig,
    /// Load model: learning, set-point integral and memory.
    pub load: LoadConfig,
    /// Shaping: boundary layer, rest prediction, timed pulse.
    pub shaping: ShapingConfig,
    /// Hysteresis rule on a moving set point: while x1* moves (it changed by more than
    /// [`SP_TOL`] since the previous sample, e.g. on a ramp), band_enter and band_leave are
    /// scaled by this factor [-], in (0, 1]. Default 0.5 (`adaptive` only). Why: tracking a ramp
    /// inside the full bands leaves the piston anywhere up to band_leave behind when the ramp
    /// stops, so the hold that follows often starts with a correction pulse; with half the
    /// bands on the ramp the hold starts well inside band_leave.
    pub ramp_band_scale: f64,
}

impl Default for Adaptive {
    fn default() -> Self {
        Adaptive {
            air: AirConfig::default(),
            load: LoadConfig::default(),
            shaping: ShapingConfig::default(),
            ramp_band_scale: 0.5,
        }
    }
}

impl Default for Config {
    fn default() -> Self {
        Config {
            params: Params::default(),
            faults: FaultConfig::default(),
            reference: ReferenceConfig::default(),
            observer: ObserverConfig::default(),
            law: Law::Combined,
            pwm: PwmConfig::default(),
            deactivation: DeactivationConfig::default(),
            valve: ValveConfig::default(),
            adaptive: Switch::off(Adaptive::default()),
        }
    }
}

impl Config {
    /// The paper's combined law with its deactivation (the default).
    pub fn paper() -> Config {
        Config::default()
    }

    /// The adaptive controller: the defaults with `adaptive` on. Every mechanism of it
    /// starts at its tuned value in [`Adaptive::default`].
    pub fn adaptive() -> Config {
        Config { adaptive: Switch::on(Adaptive::default()), ..Config::default() }
    }

    /// The adaptive controller with a 30 ms reference preview: the master also feeds x1* 30 ms
    /// ahead (input `position_ref_preview`), so a ramp's end is seen coming.
    pub fn adaptive_preview() -> Config {
        Config { reference: ReferenceConfig { ref_preview: 0.03 }, ..Config::adaptive() }
    }

    /// The PWM + PID baseline with its default tuning.
    pub fn pwm_pid() -> Config {
        Config { law: Law::PwmPid, ..Config::default() }
    }

    /// The presets by name, the one list the firmware (its preset codes are the positions here),
    /// the examples and, exported by `cargo xtask export` to presets.json, the Python tools use.
    pub const PRESETS: [Preset; 4] = [
        ("paper", Config::paper),
        ("adaptive", Config::adaptive),
        ("pwm_pid", Config::pwm_pid),
        ("adaptive_preview", Config::adaptive_preview),
    ];

    /// The adaptive controller's settings if it acts (on, and with one of the paper's laws).
    pub fn active_adaptive(&self) -> Option<&Adaptive> {
        self.adaptive.get().filter(|_| self.law != Law::PwmPid)
    }

    /// Check every field (also the settings of mechanisms that are off), and the settings
    /// that contradict each other; the error names the first bad field (and the other one).
    #[inline]
    pub fn validate(&self) -> Result<(), ConfigError> {
        let p = &self.params;
        p.validate()?;
        self.faults.validate(p)?;
        self.reference.validate(p.Ts)?;
        self.observer.validate()?;
        self.pwm.validate(p.Ts)?;
        self.deactivation.validate()?;
        self.valve.validate(p.Ts)?;
        self.adaptive.cfg.validate(p.Ts)?;
        if self.adaptive.on {
            self.adaptive.cfg.consistent()?;
        }
        Ok(())
    }
}

impl Adaptive {
    #[inline]
    fn validate(&self, ts: f64) -> Result<(), ConfigError> {
        self.load.validate(ts)?;
        self.shaping.validate()?;
        fraction("ramp_band_scale", self.ramp_band_scale)
    }

    /// Settings that cannot act together.
    #[inline]
    fn consistent(&self) -> Result<(), ConfigError> {
        if !self.air.x3_average {
            if self.shaping.boundary_layer > 0.0 {
                return Err(ConfigError::new(
                    "boundary_layer",
                    "must be 0 while x3_average is false (the boundary-layer hold ends on the averaged air)",
                ));
            }
            if self.shaping.rest_predict.on {
                return Err(ConfigError::new(
                    "rest_predict",
                    "must be false while x3_average is false (the rest is predicted from the averaged air)",
                ));
            }
        }
        Ok(())
    }
}

/// The flat parameters (the FMU's, by the same names) and the field each one sets: one table
/// for the FMU binding, the experiment scripts and the tests. The enumerations (`law`,
/// `deactivation`) are set as [`Config::law`] and [`DeactivationConfig::mode`].
macro_rules! flat_parameters {
    ($(($T:ty, $names:ident, $get:ident, $value:ident) { $($name:ident => $($path:ident).+),* $(,)? })*) => {
        impl Config {
            $(
                /// Every flat parameter of this type, by name.
                pub const $names: &'static [&'static str] = &[$(stringify!($name)),*];

                /// The field a flat parameter of this type sets (None: no such parameter).
                pub fn $get(&mut self, name: &str) -> Option<&mut $T> {
                    match name {
                        $(stringify!($name) => Some(&mut self.$($path).+),)*
                        _ => None,
                    }
                }

                /// The value of a flat parameter of this type (None: no such parameter).
                pub fn $value(&self, name: &str) -> Option<$T> {
                    match name {
                        $(stringify!($name) => Some(self.$($path).+),)*
                        _ => None,
                    }
                }
            )*
        }
    };
}

flat_parameters! {
    (f64, REAL_PARAMETERS, real_mut, real) {
        A => params.A,
        P0 => params.P0,
        T0 => params.T0,
        R => params.R,
        M => params.M,
        PS => params.PS,
        D => params.D,
        Kl => params.Kl,
        Ll => params.Ll,
        Ml => params.Ml,
        V0 => params.V0,
        Umax => params.Umax,
        k => params.k,
        b => params.b,
        alpha1 => params.alpha1,
        beta1 => params.beta1,
        lambda1 => params.lambda1,
        alpha2 => params.alpha2,
        beta2 => params.beta2,
        lambda2 => params.lambda2,
        stroke => params.stroke,
        Ts => params.Ts,
        delta => params.delta,
        pos_margin => faults.pos_margin,
        p_min => faults.p_min,
        p_max => faults.p_max,
        max_position_jump => faults.max_position_jump,
        max_pressure_jump => faults.max_pressure_jump,
        stop_margin => faults.stop_margin,
        ref_preview => reference.ref_preview,
        velocity_pole => observer.velocity_pole,
        pwm_period => pwm.pwm_period,
        pid_kp => pwm.pid_kp,
        pid_ki => pwm.pid_ki,
        pid_kd => pwm.pid_kd,
        pid_deadband => pwm.pid_deadband,
        pid_exhaust_scale => pwm.pid_exhaust_scale,
        pid_i_max => pwm.pid_i_max,
        c1 => deactivation.c1,
        c2 => deactivation.c2,
        band => deactivation.band,
        band_enter => deactivation.band_enter,
        band_leave => deactivation.band_leave,
        min_dwell => valve.min_dwell,
        valve_dead_time => valve.valve_dead_time,
        ramp_band_scale => adaptive.cfg.ramp_band_scale,
        adapt_gain => adaptive.cfg.load.adapt_gain,
        adapt_settle => adaptive.cfg.load.adapt_settle,
        adapt_pos_tol => adaptive.cfg.load.adapt_pos_tol,
        adapt_bound => adaptive.cfg.load.adapt_bound,
        adapt_margin => adaptive.cfg.load.adapt_margin,
        adapt_stop_tol => adaptive.cfg.load.adapt_stop_tol,
        adapt_tol => adaptive.cfg.load.adapt_tol,
        adapt_stop_step => adaptive.cfg.load.adapt_stop_step,
        adapt_move_settle => adaptive.cfg.load.moving.cfg.adapt_move_settle,
        adapt_move_v_max => adaptive.cfg.load.moving.cfg.adapt_move_v_max,
        adapt_forget => adaptive.cfg.load.fit.cfg.adapt_forget,
        adapt_integral_period => adaptive.cfg.load.integral.cfg.adapt_integral_period,
        boundary_layer => adaptive.cfg.shaping.boundary_layer,
        boundary_layer_leave => adaptive.cfg.shaping.boundary_layer_leave,
    }
    (bool, BOOLEAN_PARAMETERS, bool_mut, boolean) {
        adaptive => adaptive.on,
        x3_average => adaptive.cfg.air.x3_average,
        x3_track => adaptive.cfg.air.x3_track,
        adapt_moving => adaptive.cfg.load.moving.on,
        adapt_param => adaptive.cfg.load.fit.on,
        adapt_integral => adaptive.cfg.load.integral.on,
        adapt_integral_force => adaptive.cfg.load.integral.cfg.adapt_integral_force,
        sp_memory => adaptive.cfg.load.integral.cfg.sp_memory,
        rest_predict => adaptive.cfg.shaping.rest_predict.on,
        correction_pulse => adaptive.cfg.shaping.rest_predict.cfg.correction_pulse,
    }
    (u32, COUNT_PARAMETERS, count_mut, count) {
        max_age => faults.max_age,
        stuck_samples => faults.stuck_samples,
        recovery_samples => faults.recovery_samples,
    }
}

/// A change of x1* by more than this is a step (a new move), not a ramp [m]
/// ([`crate::load::IntegralConfig::sp_memory`]).
pub const SP_STEP: f64 = 0.1e-3;

/// Set-point memory: a set point within this of a remembered one is the same [m].
pub const SP_MEMORY_TOL: f64 = 20e-6;

/// Set-point memory: a hold is remembered only if x1* was held this long [s].
pub const SP_MEMORY_HOLD: f64 = 0.05;


/// Timed correction pulse ([`crate::shaping::RestPredictConfig::correction_pulse`]): largest distance of the predicted
/// rest from x1* [m] for which an opening is timed (further off, the laws move the piston).
pub const PULSE_RANGE: f64 = 1e-3;

/// Timed correction pulse: most samples of one pulse (50 ms: 1.3 mm of exhaust at 16 mm).
pub const PULSE_MAX: u32 = 50;

/// Set-point tolerance of the integral action [m]: x1* moving further than this from the
/// set point the bias belongs to resets the bias (a new hold, or a ramp).
pub const SP_TOL: f64 = 1e-6;

/// ceil(t/ts) as u32 (inputs validated: finite, ≥ 0, ≤ 1e6 samples).
#[inline]
pub(crate) fn samples(t: f64, ts: f64) -> u32 {
    // The tiny subtraction keeps exact multiples (e.g. 3 ms / 1 ms) from rounding up.
    libm::ceil(t / ts - 1e-9).max(0.0) as u32
}
