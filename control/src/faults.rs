//! Faults: the plausibility of each sample's measurements and reference (NaN, range, stale,
//! stuck, spikes), and the recovery from the safe hold. The stage after the measurement and
//! before the observer: a sample that fails here reaches no law, and both valves close.

use crate::error::{self, narrow, non_negative, positive, ConfigError};
use crate::params::Params;
use crate::real::Real;
use crate::Measurement;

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
    /// A restored [`crate::ControllerState`] carried an unknown fault code.
    InvalidState = 8,
    /// Position moved more than `max_position_jump` in one sample (a spike).
    PositionJump = 9,
    /// Pressure moved more than `max_pressure_jump` in one sample (a spike).
    PressureJump = 10,
    /// Position bit-identical for `stuck_samples` samples while a valve was open, away
    /// from the end stops.
    PositionStuck = 11,
}

impl FaultCode {
    /// Integer code (never 0; 0 means "no fault" in [`crate::ControllerState::fault`]).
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
            9 => Some(FaultCode::PositionJump),
            10 => Some(FaultCode::PressureJump),
            11 => Some(FaultCode::PositionStuck),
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
            FaultCode::Stale => "measurement stale (the firmware's ADC sample older than its max_age; the FMU's samples are always fresh)",
            FaultCode::PressureStuck => "pressure stuck while a valve is open",
            FaultCode::ReferenceInvalid => "reference is NaN/Inf",
            FaultCode::InvalidState => "restored state had an unknown fault code",
            FaultCode::PositionJump => "position jumped more than max_position_jump in one sample",
            FaultCode::PressureJump => "pressure jumped more than max_pressure_jump in one sample",
            FaultCode::PositionStuck => "position stuck while a valve is open, away from the end stops",
        }
    }
}

/// The plausibility and fault checks, and the recovery from a fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultConfig {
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
    /// The same count also applies to the position: bit-identical for this many samples
    /// while a valve has been open longer than the dead time is a stuck sensor, unless the
    /// piston is within `stop_margin` of an end stop (where it rests legitimately).
    pub stuck_samples: u32,
    /// Spike detector [m]: fault if the position moves more than this in one sample;
    /// 0 = off. Default 1e-3 (1 m/s; the piston's fastest moves are about 0.3 mm per sample).
    pub max_position_jump: f64,
    /// Spike detector [Pa]: fault if the pressure moves more than this in one sample;
    /// 0 = off. Default 1e5 (filling changes it by about 1 kPa per sample, a fast stroke
    /// by a few kPa through the volume).
    pub max_pressure_jump: f64,
    /// End-stop margin of the stuck-position detector [m]. Default 0.5e-3.
    pub stop_margin: f64,
    /// Recovery: consecutive good samples before leaving the fault hold. Default 10.
    /// The velocity filter restarts at rest on the recovery sample.
    pub recovery_samples: u32,
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            pos_margin: 1e-3,
            p_min: 0.5e5,
            p_max: 12e5,
            max_age: 5,
            stuck_samples: 20,
            max_position_jump: 1e-3,
            max_pressure_jump: 1e5,
            stop_margin: 0.5e-3,
            recovery_samples: 10,
        }
    }
}

impl FaultConfig {
    /// Check the limits (against the stroke and volume of `p`).
    #[inline]
    pub fn validate(&self, p: &Params) -> Result<(), ConfigError> {
        non_negative("pos_margin", self.pos_margin)?;
        if self.pos_margin >= p.V0 / p.A {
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
        if self.recovery_samples == 0 {
            return Err(ConfigError::new("recovery_samples", "must be >= 1"));
        }
        Ok(())
    }
}

/// The limits of the checks, from the [`FaultConfig`] fields of the same names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<R> {
    /// Plausible position: [−pos_margin, stroke + pos_margin] [m].
    pos_lo: R,
    pos_hi: R,
    /// Plausible pressure: [p_min, p_max] [Pa].
    p_min: R,
    p_max: R,
    max_age: u32,
    /// 0 = the stuck detectors are off.
    stuck_samples: u32,
    /// The stuck-position detector acts only within (stop_margin, stroke − stop_margin) [m].
    stop_lo: R,
    stop_hi: R,
    /// The stuck-pressure detector acts only within (1.05·P0, 0.95·PS) [Pa], where an open
    /// valve must move the pressure.
    stuck_p_lo: R,
    stuck_p_hi: R,
    max_position_jump: R,
    max_pressure_jump: R,
    recovery_samples: u32,
}

impl<R: Real> Limits<R> {
    /// From a validated configuration, for the parameters `p` in the controller's type.
    pub fn new(cfg: &FaultConfig, p: &Params<R>) -> Result<Limits<R>, ConfigError> {
        let pos_margin: R = narrow("pos_margin", cfg.pos_margin)?;
        let stop_margin: R = narrow("stop_margin", cfg.stop_margin)?;
        Ok(Limits {
            pos_lo: -pos_margin,
            pos_hi: p.stroke + pos_margin,
            p_min: narrow("p_min", cfg.p_min)?,
            p_max: narrow("p_max", cfg.p_max)?,
            max_age: cfg.max_age,
            stuck_samples: cfg.stuck_samples,
            stop_lo: stop_margin,
            stop_hi: p.stroke - stop_margin,
            stuck_p_lo: R::of(1.05) * p.P0,
            stuck_p_hi: R::of(0.95) * p.PS,
            max_position_jump: narrow("max_position_jump", cfg.max_position_jump)?,
            max_pressure_jump: narrow("max_pressure_jump", cfg.max_pressure_jump)?,
            recovery_samples: cfg.recovery_samples,
        })
    }
}

/// The fault stage's state: the active fault, the recovery count, the previous sample
/// (for stuck sensors and spikes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultMonitor<R> {
    /// The active fault (`None`: the controller runs).
    pub fault: Option<FaultCode>,
    /// Consecutive good samples during recovery.
    pub good_count: u32,
    /// Last pressure sample [Pa] (NaN before the first and after a bad one).
    pub prev_pressure: R,
    /// Consecutive samples of bit-identical pressure with a valve open.
    pub stuck_count: u32,
    /// Last position sample [m] (NaN before the first and after a bad one).
    pub prev_position: R,
    /// Consecutive samples of bit-identical position with a valve open, off the stops.
    pub stuck_position_count: u32,
}

impl<R: Real> FaultMonitor<R> {
    /// No fault, no previous sample.
    pub fn new() -> FaultMonitor<R> {
        FaultMonitor {
            fault: None,
            good_count: 0,
            prev_pressure: R::NAN,
            stuck_count: 0,
            prev_position: R::NAN,
            stuck_position_count: 0,
        }
    }

    /// Sensor and reference checks for this sample; updates the stuck detector.
    pub fn check(&mut self, lim: &Limits<R>, m: &Measurement<R>, x1_ref: R, valve_open_long: bool) -> Option<FaultCode> {
        // Stuck detector: same bits as last sample, with the same valve open for longer
        // than the dead time (`valve_open_long`), inside the pressure window where an open
        // valve must move it.
        let in_window = m.pressure > lim.stuck_p_lo && m.pressure < lim.stuck_p_hi;
        if valve_open_long && in_window && m.pressure.bits() == self.prev_pressure.bits() {
            self.stuck_count = self.stuck_count.saturating_add(1);
        } else {
            self.stuck_count = 0;
        }
        // The same for the position, away from the end stops where the piston rests
        // against the stop whatever the pressure does.
        let off_stops = m.position > lim.stop_lo && m.position < lim.stop_hi;
        if valve_open_long && off_stops && m.position.bits() == self.prev_position.bits() {
            self.stuck_position_count = self.stuck_position_count.saturating_add(1);
        } else {
            self.stuck_position_count = 0;
        }
        // Spikes: a change between two samples that the physics cannot produce. NaN
        // differences (first sample, after a NaN) compare false and are not spikes.
        let jump = |limit: R, now: R, before: R| limit > R::ZERO && (now - before).abs() > limit;
        let position_jump = jump(lim.max_position_jump, m.position, self.prev_position);
        let pressure_jump = jump(lim.max_pressure_jump, m.pressure, self.prev_pressure);
        self.prev_pressure = m.pressure;
        self.prev_position = m.position;

        let fault = if !x1_ref.is_finite() {
            Some(FaultCode::ReferenceInvalid)
        } else if !m.position.is_finite() {
            Some(FaultCode::PositionInvalid)
        } else if !m.pressure.is_finite() {
            Some(FaultCode::PressureInvalid)
        } else if m.age > lim.max_age {
            Some(FaultCode::Stale)
        } else if m.position < lim.pos_lo || m.position > lim.pos_hi {
            Some(FaultCode::PositionOutOfRange)
        } else if m.pressure < lim.p_min || m.pressure > lim.p_max {
            Some(FaultCode::PressureOutOfRange)
        } else if lim.stuck_samples > 0 && self.stuck_count >= lim.stuck_samples {
            Some(FaultCode::PressureStuck)
        } else if position_jump {
            Some(FaultCode::PositionJump)
        } else if pressure_jump {
            Some(FaultCode::PressureJump)
        } else if lim.stuck_samples > 0 && self.stuck_position_count >= lim.stuck_samples {
            Some(FaultCode::PositionStuck)
        } else {
            None
        };
        if fault.is_some() {
            // A bad sample is no reference for the next one: the return from a spike or an
            // out-of-range value is not itself a spike.
            self.prev_position = R::NAN;
            self.prev_pressure = R::NAN;
        }
        fault
    }

    /// Takes this sample's verdict: a fault enters (or restarts) the safe hold; during the
    /// hold, `recovery_samples` good samples in a row end it. Returns true at the sample
    /// that ends it (the stages after this one restart then).
    pub fn update(&mut self, lim: &Limits<R>, fault: Option<FaultCode>) -> bool {
        if let Some(code) = fault {
            self.fault = Some(code);
            self.good_count = 0;
        } else if self.fault.is_some() {
            self.good_count = self.good_count.saturating_add(1);
            if self.good_count >= lim.recovery_samples {
                self.fault = None;
                self.good_count = 0;
                return true;
            }
        }
        false
    }
}

impl<R: Real> Default for FaultMonitor<R> {
    fn default() -> Self {
        FaultMonitor::new()
    }
}
