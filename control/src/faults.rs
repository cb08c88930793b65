//! Faults: the plausibility of each sample's measurements and reference (NaN, range, stale,
//! stuck, spikes), and the recovery from the safe hold. The stage after the measurement and
//! before the observer: a sample that fails here reaches no law, and both valves close.

use crate::real::Real;
use crate::{Config, Measurement};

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
            FaultCode::Stale => "measurement stale (age > max_age)",
            FaultCode::PressureStuck => "pressure stuck while a valve is open",
            FaultCode::ReferenceInvalid => "reference is NaN/Inf",
            FaultCode::InvalidState => "restored state had an unknown fault code",
            FaultCode::PositionJump => "position jumped more than max_position_jump in one sample",
            FaultCode::PressureJump => "pressure jumped more than max_pressure_jump in one sample",
            FaultCode::PositionStuck => "position stuck while a valve is open, away from the end stops",
        }
    }
}

/// The limits of the checks, from the [`Config`] fields of the same names.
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
    /// From a validated configuration.
    pub fn new(cfg: &Config<R>) -> Limits<R> {
        let p = &cfg.params;
        Limits {
            pos_lo: -cfg.pos_margin,
            pos_hi: p.stroke + cfg.pos_margin,
            p_min: cfg.p_min,
            p_max: cfg.p_max,
            max_age: cfg.max_age,
            stuck_samples: cfg.stuck_samples,
            stop_lo: cfg.stop_margin,
            stop_hi: p.stroke - cfg.stop_margin,
            stuck_p_lo: R::of(1.05) * p.P0,
            stuck_p_hi: R::of(0.95) * p.PS,
            max_position_jump: cfg.max_position_jump,
            max_pressure_jump: cfg.max_pressure_jump,
            recovery_samples: cfg.recovery_samples,
        }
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
