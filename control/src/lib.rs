//! # clutch-control
//!
//! Dual-mode switched controller for an electropneumatic clutch actuator with on/off
//! valves, after Langjord, Johansen and Bratli, "Dual-mode switched control of an
//! electropneumatic clutch actuator with input restrictions" (ECC 2009), read as in the
//! team's design note `reading-the-paper.md` (readings I1..I11).
//!
//! `#![no_std]`, no allocation, f64 with `libm` for exp/ln/sqrt so that host and MCU
//! compute the same bits. The `std` feature only adds `std::error::Error` for
//! [`ConfigError`].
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

pub mod deactivation;
pub mod eps;
mod error;
pub mod filter;
pub mod global;
pub mod local;
pub mod model;
pub mod params;
pub mod valve;

pub use deactivation::DeactivationMode;
pub use error::ConfigError;
pub use params::Params;
pub use valve::Valve;

use deactivation::Thresholds;
use eps::EpsTable;
use error::{non_negative, positive};
use filter::VelocityFilter;
use valve::ValveDriver;

/// −Umax·sgn(v) with sgn(0) = 0 (reading I5); NaN gives 0.
pub(crate) fn sgn_flow(umax: f64, v: f64) -> f64 {
    if v > 0.0 {
        -umax
    } else if v < 0.0 {
        umax
    } else {
        0.0
    }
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
}

impl Law {
    /// From the integer code (FMI Integer/Enumeration).
    pub fn from_i32(v: i32) -> Option<Law> {
        match v {
            0 => Some(Law::Combined),
            1 => Some(Law::Local),
            2 => Some(Law::Global),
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
}

/// Why the controller is in its safe hold (valves closed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i32)]
pub enum FaultCode {
    /// Position is NaN or ±Inf.
    PositionInvalid = 1,
    /// Pressure is NaN or ±Inf.
    PressureInvalid = 2,
    /// Position outside [−pos_margin, stroke + pos_margin].
    PositionOutOfRange = 3,
    /// Pressure outside [p_min, p_max].
    PressureOutOfRange = 4,
    /// Measurement age above `max_age` samples.
    Stale = 5,
    /// Pressure bit-identical for `stuck_samples` samples while a valve was open.
    PressureStuck = 6,
    /// Reference x1* is NaN or ±Inf.
    ReferenceInvalid = 7,
    /// A restored [`ControllerState`] carried an unknown fault code.
    InvalidState = 8,
}

impl FaultCode {
    /// Integer code (never 0; 0 means "no fault" in [`ControllerState::fault`]).
    pub fn code(self) -> i32 {
        self as i32
    }
    /// Inverse of [`FaultCode::code`].
    pub fn from_i32(v: i32) -> Option<FaultCode> {
        match v {
            1 => Some(FaultCode::PositionInvalid),
            2 => Some(FaultCode::PressureInvalid),
            3 => Some(FaultCode::PositionOutOfRange),
            4 => Some(FaultCode::PressureOutOfRange),
            5 => Some(FaultCode::Stale),
            6 => Some(FaultCode::PressureStuck),
            7 => Some(FaultCode::ReferenceInvalid),
            8 => Some(FaultCode::InvalidState),
            _ => None,
        }
    }
    /// Short description.
    pub fn description(self) -> &'static str {
        match self {
            FaultCode::PositionInvalid => "position is NaN/Inf",
            FaultCode::PressureInvalid => "pressure is NaN/Inf",
            FaultCode::PositionOutOfRange => "position outside physical range",
            FaultCode::PressureOutOfRange => "pressure outside physical range",
            FaultCode::Stale => "measurement stale (age > max_age)",
            FaultCode::PressureStuck => "pressure stuck while a valve is open",
            FaultCode::ReferenceInvalid => "reference is NaN/Inf",
            FaultCode::InvalidState => "restored state had an unknown fault code",
        }
    }
}

/// Full controller configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Model and tuning parameters.
    pub params: Params,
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
    pub c1: f64,
    /// Lyapunov rule: deactivate if V2 ≤ c2 [J]. Default 0.084: the smallest V2 of a rest
    /// state 0.1 mm from x1* over the stroke (reached at x1* = 25 mm); elsewhere the V2
    /// band is narrower, so the rule never deactivates further than 0.1 mm at rest. (The
    /// paper's 20 is a ±0.9 to 1.5 mm band.)
    pub c2: f64,
    /// Position rule band [m]: deactivate if |x1 − x1*| ≤ band. Default 0.04e-3, the
    /// paper's 0.4·10⁻⁴ (section IV.B).
    pub band: f64,
    /// Hysteresis rule: enter the deactivated hold once |x1 − x1*| ≤ band_enter [m].
    /// Default 0.1e-3: a few 1 ms pulses (0.01-0.06 mm each) inside the 0.2 mm spec.
    pub band_enter: f64,
    /// Hysteresis rule: leave the hold only once |x1 − x1*| > band_leave [m]. Default
    /// 0.18e-3: inside the 0.2 mm steady-error spec, and wide enough that the settling
    /// piston (about 140 rad/s air spring) does not re-trigger the valves.
    pub band_leave: f64,
    /// Minimum dwell [s]: a new valve state is not taken before the current one has been
    /// held this long (rounded up to whole samples). Default 0 (off).
    pub min_dwell: f64,
    /// Velocity filter double pole [rad/s] (section IV.A: −40 rad/s). Default 40.
    pub velocity_pole: f64,
    /// Position plausibility margin [m]: position must lie in
    /// [−pos_margin, stroke + pos_margin]. Default 1e-3. Must be < V0/A (V stays > 0).
    pub pos_margin: f64,
    /// Lowest plausible absolute pressure [Pa]. Default 0.5e5 (half an atmosphere; the
    /// chamber vents to ambient 1.095e5, so anything below is a sensor fault).
    pub p_min: f64,
    /// Highest plausible absolute pressure [Pa]. Default 12e5 (supply 9.5e5 plus margin).
    pub p_max: f64,
    /// Stale limit (samples): fault if `Measurement::age > max_age`. Default 5.
    pub max_age: u32,
    /// Stuck-pressure detector (samples), 0 = off. Default 20. Fault if the pressure is
    /// bit-identical for this many consecutive samples while the same valve has been
    /// commanded open for longer than `valve_dead_time` and the pressure is between
    /// 1.05·P0 and 0.95·PS. An open valve moves the pressure by about 1 kPa per sample
    /// (a few ADC counts) in that window, so a real sensor changes; a noise-free
    /// simulation at rest has the valves closed and cannot trigger it, and near P0/PS
    /// (where the flow can vanish) it is not evaluated.
    pub stuck_samples: u32,
    /// Valve dead time assumed by the stuck detector [s]. Default 1e-3 (section IV.A).
    pub valve_dead_time: f64,
    /// Recovery: consecutive good samples before leaving the fault hold. Default 10.
    /// The velocity filter restarts at rest on the recovery sample.
    pub recovery_samples: u32,
}

impl Default for Config {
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
            min_dwell: 0.0,
            velocity_pole: 40.0,
            pos_margin: 1e-3,
            p_min: 0.5e5,
            p_max: 12e5,
            max_age: 5,
            stuck_samples: 20,
            valve_dead_time: 1e-3,
            recovery_samples: 10,
        }
    }
}

/// Largest duration, in samples, accepted for dwell and dead time.
const MAX_SAMPLES: f64 = 1.0e6;

impl Config {
    /// Check every field; the error names the first bad one.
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
        non_negative("min_dwell", self.min_dwell)?;
        if self.min_dwell / self.params.Ts > MAX_SAMPLES {
            return Err(ConfigError::new("min_dwell", "must be <= 1e6 samples"));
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
        non_negative("valve_dead_time", self.valve_dead_time)?;
        if self.valve_dead_time / self.params.Ts > MAX_SAMPLES {
            return Err(ConfigError::new("valve_dead_time", "must be <= 1e6 samples"));
        }
        if self.recovery_samples == 0 {
            return Err(ConfigError::new("recovery_samples", "must be >= 1"));
        }
        Ok(())
    }
}

/// One sample of the sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Piston position x1 [m].
    pub position: f64,
    /// Chamber pressure, absolute [Pa].
    pub pressure: f64,
    /// Samples since the sensor values were last refreshed (0 = fresh). The FMU passes
    /// 0; firmware passes the ADC's age.
    pub age: u32,
}

/// Result of one [`Controller::step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    /// Valve command to apply for the next period.
    pub valve: Valve,
    /// Flow demand of the law after deactivation [kg/s] ∈ {−Umax, 0, Umax}; 0 in a fault.
    /// `valve` differs from it only while a minimum dwell holds the previous state.
    pub w: f64,
    /// What decided w.
    pub mode: Mode,
    /// V1 (eq. 6) of the estimated state [-]; 0 in a fault.
    pub V1: f64,
    /// V2 (eq. 12) of the estimated state [J]; 0 in a fault.
    pub V2: f64,
    /// Filtered velocity estimate [m/s]; 0 in a fault.
    pub velocity_est: f64,
    /// x3 = p·V(x1) from the measurements [J]; 0 if not computable.
    pub x3_est: f64,
    /// Individual valve transitions so far (saturating).
    pub switch_count: u32,
    /// The fault holding the valves closed, if any.
    pub fault: Option<FaultCode>,
    /// The reference used, after clamping to [0, stroke] [m] (0 if it was invalid).
    pub x1_ref: f64,
    /// eps(x1*) used for the Ω1 test [-].
    pub eps: f64,
}

/// Every dynamic field of a [`Controller`], as plain scalars (for FMU-state save and
/// serialisation). `restore(state())` is the identity.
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
}

/// The controller. `Copy` on purpose: the FMU previews a sample on a copy.
#[derive(Clone, Copy, Debug)]
pub struct Controller {
    cfg: Config,
    eps: EpsTable,
    thresholds: Thresholds,
    dwell_samples: u32,
    dead_samples: u32,
    filter: VelocityFilter,
    driver: ValveDriver,
    deact_latched: bool,
    fault: Option<FaultCode>,
    good_count: u32,
    prev_pressure: f64,
    stuck_count: u32,
}

/// ceil(t/ts) as u32 (inputs validated: finite, ≥ 0, ≤ 1e6 samples).
fn samples(t: f64, ts: f64) -> u32 {
    // The tiny subtraction keeps exact multiples (e.g. 3 ms / 1 ms) from rounding up.
    libm::ceil(t / ts - 1e-9).max(0.0) as u32
}

impl Controller {
    /// Validate `cfg` and build the controller, tabulating eps over the stroke
    /// ([`eps::TABLE_LEN`] × [`eps::compute_eps`], bounded time).
    pub fn new(cfg: &Config) -> Result<Controller, ConfigError> {
        cfg.validate()?;
        let p = &cfg.params;
        Ok(Controller {
            cfg: *cfg,
            eps: EpsTable::new(p),
            thresholds: Thresholds {
                c1: cfg.c1,
                c2: cfg.c2,
                band: cfg.band,
                band_enter: cfg.band_enter,
                band_leave: cfg.band_leave,
            },
            dwell_samples: samples(cfg.min_dwell, p.Ts),
            dead_samples: samples(cfg.valve_dead_time, p.Ts),
            filter: VelocityFilter::new(cfg.velocity_pole, p.Ts),
            // Closed "since forever": the first command is not delayed by the dwell.
            driver: ValveDriver { held: u32::MAX, ..ValveDriver::default() },
            deact_latched: false,
            fault: None,
            good_count: 0,
            prev_pressure: f64::NAN,
            stuck_count: 0,
        })
    }

    /// The configuration this controller was built from.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// eps(x1*) from the table (linear interpolation, x1* clamped to the stroke).
    pub fn eps(&self, x1_ref: f64) -> f64 {
        self.eps.eval(x1_ref)
    }

    /// The eps table (x1* = stroke·i/(TABLE_LEN−1)).
    pub fn eps_table(&self) -> &[f64; eps::TABLE_LEN] {
        self.eps.values()
    }

    /// Snapshot of every dynamic field.
    pub fn state(&self) -> ControllerState {
        ControllerState {
            filter_x: self.filter.x,
            filter_v: self.filter.v,
            filter_ready: self.filter.ready,
            valve: self.driver.valve.code(),
            valve_held: self.driver.held,
            switch_count: self.driver.switch_count,
            deact_latched: self.deact_latched,
            fault: self.fault.map_or(0, FaultCode::code),
            good_count: self.good_count,
            prev_pressure: self.prev_pressure,
            stuck_count: self.stuck_count,
        }
    }

    /// Exact inverse of [`Controller::state`]. An unknown valve code restores as Closed,
    /// an unknown non-zero fault code as [`FaultCode::InvalidState`] (safe hold).
    pub fn restore(&mut self, s: &ControllerState) {
        self.filter.x = s.filter_x;
        self.filter.v = s.filter_v;
        self.filter.ready = s.filter_ready;
        self.driver.valve = Valve::from_i32(s.valve).unwrap_or(Valve::Closed);
        self.driver.held = s.valve_held;
        self.driver.switch_count = s.switch_count;
        self.deact_latched = s.deact_latched;
        self.fault = if s.fault == 0 {
            None
        } else {
            Some(FaultCode::from_i32(s.fault).unwrap_or(FaultCode::InvalidState))
        };
        self.good_count = s.good_count;
        self.prev_pressure = s.prev_pressure;
        self.stuck_count = s.stuck_count;
    }

    /// Sensor and reference checks for this sample; updates the stuck detector.
    fn check(&mut self, m: &Measurement, x1_ref: f64) -> Option<FaultCode> {
        let p = &self.cfg.params;
        // Stuck detector: same bits as last sample, with the same valve open for longer
        // than the dead time, inside the pressure window where an open valve must move it.
        let valve_open_long =
            self.driver.valve != Valve::Closed && self.driver.held > self.dead_samples;
        let in_window = m.pressure > 1.05 * p.P0 && m.pressure < 0.95 * p.PS;
        if valve_open_long && in_window && m.pressure.to_bits() == self.prev_pressure.to_bits() {
            self.stuck_count = self.stuck_count.saturating_add(1);
        } else {
            self.stuck_count = 0;
        }
        self.prev_pressure = m.pressure;

        if !x1_ref.is_finite() {
            Some(FaultCode::ReferenceInvalid)
        } else if !m.position.is_finite() {
            Some(FaultCode::PositionInvalid)
        } else if !m.pressure.is_finite() {
            Some(FaultCode::PressureInvalid)
        } else if m.age > self.cfg.max_age {
            Some(FaultCode::Stale)
        } else if m.position < -self.cfg.pos_margin || m.position > p.stroke + self.cfg.pos_margin {
            Some(FaultCode::PositionOutOfRange)
        } else if m.pressure < self.cfg.p_min || m.pressure > self.cfg.p_max {
            Some(FaultCode::PressureOutOfRange)
        } else if self.cfg.stuck_samples > 0 && self.stuck_count >= self.cfg.stuck_samples {
            Some(FaultCode::PressureStuck)
        } else {
            None
        }
    }

    /// One sample: measurement and reference x1* [m] in, valve command out.
    ///
    /// x1* outside [0, stroke] is clamped (a reference beyond the end stops is read as
    /// "go to the end stop"); a NaN/Inf x1* is a fault. Constant time, no allocation,
    /// no panic on any input.
    // max/min instead of f64::clamp: clamp carries an assert (panic path) for min > max.
    #[allow(clippy::manual_clamp)]
    pub fn step(&mut self, m: Measurement, x1_ref: f64) -> Output {
        let fault = self.check(&m, x1_ref);
        let p = self.cfg.params;
        let xr = if x1_ref.is_finite() { x1_ref.max(0.0).min(p.stroke) } else { 0.0 };
        let eps = self.eps.eval(xr);
        let x3_meas = filter::x3_from_measurement(&p, m.position, m.pressure);
        let x3_est = if x3_meas.is_finite() { x3_meas } else { 0.0 };

        if let Some(code) = fault {
            self.fault = Some(code);
            self.good_count = 0;
        } else if self.fault.is_some() {
            self.good_count = self.good_count.saturating_add(1);
            if self.good_count >= self.cfg.recovery_samples {
                self.fault = None;
                self.good_count = 0;
                self.filter.reset();
                self.deact_latched = false;
            }
        }
        if self.fault.is_some() {
            self.filter.reset();
            self.deact_latched = false;
            let valve = self.driver.apply(Valve::Closed, 0, true);
            return Output {
                valve,
                w: 0.0,
                mode: Mode::Fault,
                V1: 0.0,
                V2: 0.0,
                velocity_est: 0.0,
                x3_est,
                switch_count: self.driver.switch_count,
                fault: self.fault,
                x1_ref: xr,
                eps,
            };
        }

        let x1 = m.position;
        let x2 = self.filter.update(x1);
        let z = local::z(&p, x1, x2, x3_est, xr);
        let v1 = local::V1(&p, &z);
        let sv = global::s(&p, x1, x3_est, xr);
        let v2 = global::V2(&p, x1, x2, x3_est, xr);
        let (w_law, mode) = match self.cfg.law {
            Law::Local => (local::w1(&p, z.z3), Mode::Local),
            Law::Global => (global::w2(&p, sv), Mode::Global),
            Law::Combined => {
                // Eq. 14: w1 inside Omega1 = {V1 <= eps(x1*)}.
                if v1 <= eps {
                    (local::w1(&p, z.z3), Mode::Local)
                } else {
                    (global::w2(&p, sv), Mode::Global)
                }
            }
        };
        let off = deactivation::deactivate(
            self.cfg.deactivation,
            &self.thresholds,
            x1,
            xr,
            v1,
            v2,
            &mut self.deact_latched,
        );
        let (w, mode) = if off { (0.0, Mode::Deactivated) } else { (w_law, mode) };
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
        }
    }
}
