//! The 1 kHz control task: conversion stage → controller → valve stage, with fault handling.
//!
//! Fault handling. Each period the task collects [`EcuFaults`]:
//! - `SENSOR_RANGE`: a raw reading outside its calibration's valid range. The channel is passed
//!   to the controller as NaN, so the controller enters its own fault hold (PositionInvalid /
//!   PressureInvalid) and, once the sensor is back, its recovery (`recovery_samples` good
//!   samples, velocity filter restarted).
//! - `SENSOR_STALE`: a channel's age above `Config::max_age`. The age goes to the controller,
//!   which faults with `Stale` in the same period.
//! - `OVERRUN`: the board reports that the previous period overran the 1 ms budget. The
//!   sample is then late: it goes to the controller as stale (age `max_age + 1`), so the
//!   controller holds and recovers exactly as for a stale sensor.
//! - `CONTROLLER`: the controller's output carries a fault (including its recovery phase).
//!
//! Any flag forces the safe hold in the valve stage (both coils off, independently of the
//! controller's decision), raises [`Report::fault`] and sets the sticky
//! [`ControlTask::fault_history`]. The watchdog is fed only by a period with no flag.
//!
//! PIL. [`ControlTask::step_si`] is the part after the conversion stage. The PIL run feeds it
//! the f64 position/pressure the FMU master handed the controller FMU (bit for bit, age 0,
//! rounded to [`Float`] as the FMU rounds them with `precision = single`),
//! because ADC counts cannot carry those exact values; the conversion stage
//! ([`ControlTask::convert`], [`crate::calib`]) is tested on its own. [`ControlTask::run`] is
//! the production path: `convert` then `step_si`.

use crate::calib::Calibration;
use crate::hal::{Sensors, ValveOutputs, Watchdog};
use crate::valves::{ValveStage, ValveTiming};
use crate::{EcuController, Float};
use clutch_control::{Measurement, Mode, Output, Valve};

/// Fault flags of one period (bit set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct EcuFaults(pub u8);

impl EcuFaults {
    /// A raw sensor reading outside its valid range.
    pub const SENSOR_RANGE: u8 = 1;
    /// A sensor reading older than `max_age` periods.
    pub const SENSOR_STALE: u8 = 2;
    /// The 1 ms budget was overrun.
    pub const OVERRUN: u8 = 4;
    /// The controller reports a fault (or is recovering from one).
    pub const CONTROLLER: u8 = 8;

    /// No flag set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// Is `flag` set?
    pub fn has(self, flag: u8) -> bool {
        self.0 & flag != 0
    }
}

/// Board-independent settings of the task.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskConfig {
    /// Position channel calibration (counts → m).
    pub position: Calibration,
    /// Pressure channel calibration (counts → Pa absolute).
    pub pressure: Calibration,
    /// Valve dead times for the output stage.
    pub valve_timing: ValveTiming,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            position: Calibration::POSITION_12BIT,
            pressure: Calibration::PRESSURE_12BIT,
            valve_timing: ValveTiming::default(),
        }
    }
}

/// One period's converted sensor sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SiSample {
    /// Position [m] (NaN if the raw reading was out of range).
    pub position: Float,
    /// Pressure [Pa] (NaN if the raw reading was out of range).
    pub pressure: Float,
    /// Age of the older of the two readings [periods].
    pub age: u32,
    /// A raw reading was outside its valid range.
    pub range_fault: bool,
}

/// What one period did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// The controller's output (its decision, mode, fault code, diagnostics).
    pub decision: Output<Float>,
    /// What the valve coils now do (Closed in the safe hold).
    pub coils: Valve,
    /// This period's fault flags.
    pub faults: EcuFaults,
    /// The fault flag: safe hold forced this period.
    pub fault: bool,
    /// The watchdog was fed.
    pub fed: bool,
}

/// The control task.
#[derive(Clone, Copy, Debug)]
pub struct ControlTask {
    ctrl: EcuController,
    cfg: TaskConfig,
    stage: ValveStage,
    history: EcuFaults,
    periods: u32,
}

impl ControlTask {
    /// A task around a built controller (build it with `Config::default()` to match the FMU).
    pub fn new(ctrl: EcuController, cfg: TaskConfig) -> ControlTask {
        ControlTask { ctrl, cfg, stage: ValveStage::new(cfg.valve_timing), history: EcuFaults(0), periods: 0 }
    }

    /// The controller.
    pub fn controller(&self) -> &EcuController {
        &self.ctrl
    }

    /// Every flag raised since start (sticky, for diagnostics).
    pub fn fault_history(&self) -> EcuFaults {
        self.history
    }

    /// Periods run.
    pub fn periods(&self) -> u32 {
        self.periods
    }

    /// Conversion stage: read both channels and convert them to SI.
    pub fn convert<S: Sensors>(&self, sensors: &mut S) -> SiSample {
        let pos = sensors.position();
        let pres = sensors.pressure();
        let position = self.cfg.position.convert(pos.counts);
        let pressure = self.cfg.pressure.convert(pres.counts);
        SiSample {
            position: position.unwrap_or(Float::NAN),
            pressure: pressure.unwrap_or(Float::NAN),
            age: pos.age.max(pres.age),
            range_fault: position.is_err() || pressure.is_err(),
        }
    }

    /// Production path: [`ControlTask::convert`], then [`ControlTask::step_si`].
    pub fn run<S: Sensors, O: ValveOutputs, W: Watchdog>(
        &mut self,
        sensors: &mut S,
        x1_ref: Float,
        x1_ref_ahead: Float,
        overrun: bool,
        out: &mut O,
        wd: &mut W,
    ) -> Report {
        let s = self.convert(sensors);
        self.step_si(s, x1_ref, x1_ref_ahead, overrun, out, wd)
    }

    /// Everything after the conversion stage: fault collection, controller step, valve
    /// stage, watchdog.
    pub fn step_si<O: ValveOutputs, W: Watchdog>(
        &mut self,
        s: SiSample,
        x1_ref: Float,
        x1_ref_ahead: Float,
        overrun: bool,
        out: &mut O,
        wd: &mut W,
    ) -> Report {
        let max_age = self.ctrl.config().faults.max_age;
        let mut f = 0u8;
        if s.range_fault {
            f |= EcuFaults::SENSOR_RANGE;
        }
        if s.age > max_age {
            f |= EcuFaults::SENSOR_STALE;
        }
        let age = if overrun {
            f |= EcuFaults::OVERRUN;
            s.age.max(max_age.saturating_add(1))
        } else {
            s.age
        };
        // x1_ref_ahead: x1* at the preset's ref_preview ahead (ignored when that is 0).
        let decision = self.ctrl.step_with_preview(Measurement { position: s.position, pressure: s.pressure, age }, x1_ref, x1_ref_ahead);
        if decision.fault.is_some() || decision.mode == Mode::Fault {
            f |= EcuFaults::CONTROLLER;
        }
        let faults = EcuFaults(f);
        let fault = !faults.is_empty();
        let coils = if fault {
            self.stage.close_all(out);
            Valve::Closed
        } else {
            self.stage.apply(decision.valve, out)
        };
        if !fault {
            wd.feed();
        }
        self.history.0 |= f;
        self.periods = self.periods.wrapping_add(1);
        Report { decision, coils, faults, fault, fed: !fault }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hal::RawSample;
    use clutch_control::{Config, FaultCode};

    struct Adc {
        pos: RawSample,
        pres: RawSample,
    }
    impl Sensors for Adc {
        fn position(&mut self) -> RawSample {
            self.pos
        }
        fn pressure(&mut self) -> RawSample {
            self.pres
        }
    }
    #[derive(Default)]
    struct Coils {
        s: bool,
        e: bool,
    }
    impl ValveOutputs for Coils {
        fn set_supply(&mut self, o: bool) {
            self.s = o;
            assert!(!(self.s && self.e));
        }
        fn set_exhaust(&mut self, o: bool) {
            self.e = o;
            assert!(!(self.s && self.e));
        }
    }
    #[derive(Default)]
    struct Wd(u32);
    impl Watchdog for Wd {
        fn feed(&mut self) {
            self.0 += 1;
        }
    }

    fn task() -> ControlTask {
        ControlTask::new(EcuController::new(&Config::default()).unwrap(), TaskConfig::default())
    }

    /// Raw counts for a rest state at x1 = 10 mm (x3 = x3*(x1) → pressure).
    fn adc_at(x1: f64) -> Adc {
        let p = clutch_control::Params::default();
        let fl = p.Kl * (1.0 - (-p.Ll * x1).exp()) - p.Ml * x1;
        let pressure = fl / p.A + p.P0;
        let c = TaskConfig::default();
        Adc {
            pos: RawSample { counts: c.position.counts_of(x1), age: 0 },
            pres: RawSample { counts: c.pressure.counts_of(pressure), age: 0 },
        }
    }

    #[test]
    fn healthy_period_feeds_the_watchdog_and_moves_towards_the_reference() {
        let mut t = task();
        let (mut c, mut w) = (Coils::default(), Wd::default());
        let mut adc = adc_at(0.010);
        let r = t.run(&mut adc, 0.020, 0.020, false, &mut c, &mut w);
        assert!(!r.fault && r.fed && w.0 == 1, "{r:?}");
        assert_eq!(r.decision.mode, Mode::Global);
        assert_eq!(r.coils, Valve::Supply);
        assert!(c.s && !c.e);
    }

    #[test]
    fn raw_out_of_range_forces_the_hold_and_stops_the_watchdog() {
        let mut t = task();
        let (mut c, mut w) = (Coils::default(), Wd::default());
        let mut adc = adc_at(0.010);
        t.run(&mut adc, 0.020, 0.020, false, &mut c, &mut w);
        adc.pres.counts = 4095; // shorted to the rail
        let r = t.run(&mut adc, 0.020, 0.020, false, &mut c, &mut w);
        assert!(r.fault && !r.fed && w.0 == 1);
        assert!(r.faults.has(EcuFaults::SENSOR_RANGE) && r.faults.has(EcuFaults::CONTROLLER));
        assert_eq!(r.decision.fault, Some(FaultCode::PressureInvalid));
        assert_eq!(r.coils, Valve::Closed);
        assert!(!c.s && !c.e);
        // Back in range: the controller's recovery holds for recovery_samples periods.
        adc = adc_at(0.010);
        let n = Config::default().faults.recovery_samples;
        for i in 1..n {
            let r = t.run(&mut adc, 0.020, 0.020, false, &mut c, &mut w);
            assert!(r.fault && r.coils == Valve::Closed, "period {i}");
        }
        let r = t.run(&mut adc, 0.020, 0.020, false, &mut c, &mut w);
        assert!(!r.fault && r.fed && r.coils == Valve::Supply, "{r:?}");
        assert!(t.fault_history().has(EcuFaults::SENSOR_RANGE));
    }

    #[test]
    fn stale_and_overrun_force_the_hold() {
        let mut t = task();
        let (mut c, mut w) = (Coils::default(), Wd::default());
        let mut adc = adc_at(0.010);
        adc.pos.age = Config::default().faults.max_age + 1;
        let r = t.run(&mut adc, 0.020, 0.020, false, &mut c, &mut w);
        assert!(r.faults.has(EcuFaults::SENSOR_STALE) && r.fault && w.0 == 0);
        assert_eq!(r.decision.fault, Some(FaultCode::Stale));

        let mut t = task();
        let mut adc = adc_at(0.010);
        let r = t.run(&mut adc, 0.020, 0.020, true, &mut c, &mut w);
        assert!(r.faults.has(EcuFaults::OVERRUN) && r.fault && r.coils == Valve::Closed && w.0 == 0);
        assert_eq!(r.decision.fault, Some(FaultCode::Stale));
    }

    #[test]
    fn step_si_is_the_controller_bit_for_bit() {
        let cfg = Config::default();
        let mut reference = EcuController::new(&cfg).unwrap();
        let mut t = ControlTask::new(reference, TaskConfig::default());
        let (mut c, mut w) = (Coils::default(), Wd::default());
        for i in 0..300 {
            let x = (0.010 + 1e-5 * i as f64) as Float;
            let p = (2.0e5 + 37.0 * i as f64) as Float;
            let s = SiSample { position: x, pressure: p, age: 0, range_fault: false };
            let r = t.step_si(s, 0.012, 0.012, false, &mut c, &mut w);
            let o = reference.step(Measurement { position: x, pressure: p, age: 0 }, 0.012);
            assert_eq!(r.decision.valve, o.valve);
            assert_eq!(r.decision.mode, o.mode);
            assert_eq!(r.decision.V1.to_bits(), o.V1.to_bits());
            assert_eq!(r.coils, o.valve);
        }
    }
}
