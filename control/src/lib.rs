//! # clutch-control
//!
//! Dual-mode switched controller for an electropneumatic clutch actuator with on/off
//! valves, after Langjord, Johansen and Bratli, "Dual-mode switched control of an
//! electropneumatic clutch actuator with input restrictions" (ECC 2009), read as in the
//! team's design note `reading-the-paper.md` (readings I1..I11).
//!
//! `#![no_std]`, no allocation, generic over the float type ([`Real`]: f64, the default, or
//! f32, the Cortex-M4F's hardware float), with `libm` for exp/ln/sqrt so that host and MCU
//! compute the same bits in either type. The configuration ([`Config`]) is always given in
//! f64 and rounded to the controller's type when it is built. The `std` feature only adds
//! `std::error::Error` for [`ConfigError`].
//!
//! One sample ([`Controller::step`], in [`controller`]) runs the stages top to bottom:
//!
//! | stage | module |
//! |---|---|
//! | measurement plausibility, stuck sensors, spikes → safe hold | [`faults`] |
//! | set point: preview, clamping, the values at x1* | [`reference`] |
//! | observer: velocity filter; air x3 raw, closed-valve mean or open-valve track | [`observe`] |
//! | load model: nominal, or learnt (estimator, rest detection, set-point integral and memory) | [`load`] |
//! | law: local (eqs. 4-9), global (10-13), combined (14), or PWM + PID | [`law`], [`paper`], [`pwm`] |
//! | deactivation near the set point (section IV.A) | [`deactivation`] |
//! | shaping: boundary layer, timed correction pulse | [`shaping`] |
//! | valve driver: interlock by type, dwell, switch count | [`valve`] |
//!
//! The paper itself, equation by equation, is in [`paper`] ([`model`], [`local`], [`global`],
//! [`eps`], [`deactivation`], [`params`]); the configuration and its presets in [`config`].
#![no_std]
#![allow(non_snake_case)]
// Units are written in brackets ("[m]", "[J]"), not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]

pub mod config;
pub mod controller;
mod error;
pub mod faults;
pub mod law;
pub mod load;
pub mod observe;
pub mod paper;
pub mod pwm;
pub mod real;
pub mod reference;
pub mod shaping;
pub mod valve;

pub use config::{Adaptive, Config, Switch, PULSE_MAX, PULSE_RANGE, SP_MEMORY_HOLD, SP_MEMORY_TOL, SP_STEP, SP_TOL};
pub use controller::Controller;
pub use error::ConfigError;
pub use faults::FaultCode;
pub use law::Law;
pub use load::estimator::LoadEstimate;
pub use load::memory::SetPointMemory;
pub use paper::deactivation::{DeactivationConfig, DeactivationMode};
pub use paper::{deactivation, eps, global, local, model, params};
pub use params::Params;
pub use real::{Precision, Real};
pub use reference::ReferenceConfig;
pub use valve::Valve;

/// −Umax·sgn(v) with sgn(0) = 0 (reading I5); NaN gives 0.
pub(crate) fn sgn_flow<R: Real>(umax: R, v: R) -> R {
    if v > R::ZERO {
        -umax
    } else if v < R::ZERO {
        umax
    } else {
        R::ZERO
    }
}

/// Non-generic entry points of both float types. Generic code is compiled only where it is
/// used, so without these the crate's own rlib would hold no `Controller<f32>`/`Controller<f64>`
/// machine code; `check-panic-free.sh` disassembles exactly these (and what they reach) for
/// the MCU target. Usable as ordinary functions, too.
pub mod instances {
    use crate::{Config, ConfigError, Controller, Measurement, Output};

    macro_rules! instances {
        ($t:ty, $new:ident, $with:ident, $step:ident) => {
            #[doc = concat!("[`Controller::new`] in ", stringify!($t), ".")]
            #[inline(never)]
            pub fn $new(cfg: &Config) -> Result<Controller<$t>, ConfigError> {
                Controller::new(cfg)
            }
            #[doc = concat!("[`Controller::with_eps_table`] in ", stringify!($t), ".")]
            #[inline(never)]
            pub fn $with(cfg: &Config, table: &[f64; crate::eps::TABLE_LEN]) -> Result<Controller<$t>, ConfigError> {
                Controller::with_eps_table(cfg, table)
            }
            #[doc = concat!("[`Controller::step`] in ", stringify!($t), ".")]
            #[inline(never)]
            pub fn $step(c: &mut Controller<$t>, m: Measurement<$t>, x1_ref: $t) -> Output<$t> {
                c.step(m, x1_ref)
            }
        };
    }
    instances!(f64, new_f64, with_eps_table_f64, step_f64);
    instances!(f32, new_f32, with_eps_table_f32, step_f32);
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
    /// w from the PWM + PID baseline ([`Law::PwmPid`]).
    Pwm = 4,
}

/// One sample of the sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<R = f64> {
    /// Piston position x1 [m].
    pub position: R,
    /// Chamber pressure, absolute [Pa].
    pub pressure: R,
    /// Samples since the sensor values were last refreshed (0 = fresh). The FMU passes
    /// 0; firmware passes the ADC's age.
    pub age: u32,
}

/// Result of one [`Controller::step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<R = f64> {
    /// Valve command to apply for the next period.
    pub valve: Valve,
    /// Flow demand of the law after deactivation [kg/s] ∈ {−Umax, 0, Umax}; 0 in a fault.
    /// `valve` differs from it only while a minimum dwell holds the previous state.
    pub w: R,
    /// What decided w.
    pub mode: Mode,
    /// V1 (eq. 6) of the estimated state [-]; 0 in a fault.
    pub V1: R,
    /// V2 (eq. 12) of the estimated state [J]; 0 in a fault.
    pub V2: R,
    /// Filtered velocity estimate [m/s]; 0 in a fault.
    pub velocity_est: R,
    /// x3 = p·V(x1) from the measurements [J]; 0 if not computable.
    pub x3_est: R,
    /// Individual valve transitions so far (saturating).
    pub switch_count: u32,
    /// The fault holding the valves closed, if any.
    pub fault: Option<FaultCode>,
    /// The reference used, after clamping to [0, stroke] [m] (0 if it was invalid).
    pub x1_ref: R,
    /// eps(x1*) used for the Ω1 test [-].
    pub eps: R,
    /// Load used by the law at x1* [N]: the estimate if `adaptive`, else the nominal fl.
    pub fl_ref: R,
    /// True if this sample updated the load estimate (a rest sample, `adaptive` only).
    pub learning: bool,
}

impl<R: Real> Output<R> {
    /// The same output with every value widened to f64 (exact).
    pub fn to_f64(&self) -> Output<f64> {
        Output {
            valve: self.valve,
            w: self.w.to_f64(),
            mode: self.mode,
            V1: self.V1.to_f64(),
            V2: self.V2.to_f64(),
            velocity_est: self.velocity_est.to_f64(),
            x3_est: self.x3_est.to_f64(),
            switch_count: self.switch_count,
            fault: self.fault,
            x1_ref: self.x1_ref.to_f64(),
            eps: self.eps.to_f64(),
            fl_ref: self.fl_ref.to_f64(),
            learning: self.learning,
        }
    }
}

/// Every dynamic field of a [`Controller`]: the stages' states, in the order of the sample.
/// Saving is a copy, and `restore(state())` is the identity. Configuration and the values
/// derived from it are not in it (they come from the [`Config`] the controller is built from).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerState<R = f64> {
    /// Faults: the active fault, the recovery count, the previous sample.
    pub faults: faults::FaultMonitor<R>,
    /// Reference: the preview, and x1* of the previous sample.
    pub reference: reference::Reference<R>,
    /// Observer: the velocity filter.
    pub velocity: observe::velocity::VelocityState<R>,
    /// Observer: the air (closed-valve mean, open-valve line).
    pub air: observe::air::AirObserver<R>,
    /// Load model: estimate, rest detector, set-point integral and memory.
    pub load: load::LoadState<R>,
    /// Law: the PWM + PID baseline.
    pub pwm: pwm::PwmPid<R>,
    /// Deactivation: the hysteresis latch.
    pub latched: bool,
    /// Shaping: boundary-layer hold, timed pulse.
    pub shaping: shaping::ShapingState,
    /// Valve driver: the applied valve, how long, switch count.
    pub driver: valve::ValveDriver,
}

impl<R: Real> Default for ControllerState<R> {
    /// A controller that has not sampled yet.
    fn default() -> Self {
        ControllerState {
            faults: faults::FaultMonitor::new(),
            reference: reference::Reference::default(),
            velocity: observe::velocity::VelocityState::default(),
            air: observe::air::AirObserver::default(),
            load: load::LoadState::default(),
            pwm: pwm::PwmPid::default(),
            latched: false,
            shaping: shaping::ShapingState::default(),
            // Closed "since forever": the first command is not delayed by the dwell.
            driver: valve::ValveDriver { held: u32::MAX, ..valve::ValveDriver::default() },
        }
    }
}
