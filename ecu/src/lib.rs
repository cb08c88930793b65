//! # clutch-ecu
//!
//! Valve-driver ECU firmware for the clutch actuator: the hardware-independent part.
//!
//! One 1 kHz control task ([`task::ControlTask`]) per period:
//!
//! 1. reads the position and pressure sensors through [`hal::Sensors`] (raw ADC counts and
//!    their age) and converts them to SI with a [`calib::Calibration`] (gain, offset, valid
//!    raw range);
//! 2. runs [`clutch_control::Controller::step`] (the same crate and `Config` as the
//!    ClutchController FMU) in [`Float`]: f32 by default, the M4F's hardware float, which the FMU
//!    computes too with `precision = 1` (single); f64 with the cargo feature `f64`;
//! 3. drives the two valves through [`hal::ValveOutputs`] from a [`clutch_control::Valve`]
//!    (three states, so "both open" cannot be commanded), break-before-make, with the valve
//!    dead times accounted for in [`valves::ValveStage`];
//! 4. handles faults ([`task::EcuFaults`]): a sensor out of its raw range or stale, an overrun
//!    of the 1 ms budget, or a controller fault force the safe hold (both valves closed) and
//!    raise the fault flag; the watchdog ([`hal::Watchdog`]) is fed only by a healthy cycle.
//!
//! The board binaries (`src/bin/ecu.rs`, `src/bin/pil.rs`, with `src/board/`) bind these
//! traits to QEMU's `mps2-an386` Cortex-M4 machine; a real board implements the same traits.
//!
//! `no_std`, no allocation. Host unit tests: `cargo test --lib --target x86_64-unknown-linux-gnu`.
#![cfg_attr(not(test), no_std)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod calib;
pub mod hal;
pub mod task;
pub mod trace;
pub mod valves;

pub use clutch_control;

use clutch_control::{Config, ConfigError, Controller};

/// The float type the controller computes in on the ECU: f32 (default) or f64 (feature `f64`).
#[cfg(not(feature = "f64"))]
pub type Float = f32;
/// The float type the controller computes in on the ECU: f32 (default) or f64 (feature `f64`).
#[cfg(feature = "f64")]
pub type Float = f64;

/// The controller the ECU runs.
pub type EcuController = Controller<Float>;

/// The eps table of `Config::default()`, computed at build time on the host (`build.rs`).
pub mod eps_table {
    include!(concat!(env!("OUT_DIR"), "/eps_table.rs"));
}

/// The controller both images run: `Config::default()` (the FMU's defaults) with the
/// build-time eps table, i.e. `Controller::new(&Config::default())` without tabulating eps at
/// boot (the table holds the host's f64 bits, which the FMU's `Controller::new` computes and
/// rounds to [`Float`] the same way), and with
/// `set_full_outputs(false)`: the step evaluates only what the decision needs, so
/// `Output::V1`/`V2`/`fl_ref` are NaN in samples that did not need them (the firmware does
/// not use them); valve, mode, fault and all controller state are bit for bit the FMU's.
pub fn default_controller() -> Result<EcuController, ConfigError> {
    controller(Preset::Default)
}

/// The controller configurations the firmware carries (a real ECU selects one by calibration
/// data; the PIL selects it per trace): [`Config::PRESETS`], whose positions are the codes. All
/// share `Params::default()`, hence the one build-time eps table (checked by a host test).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Preset {
    /// `paper`: the paper's combined law, position deactivation with hysteresis (the FMU's
    /// start values).
    Default = 0,
    /// `adaptive`: the adaptive controller (the FMU with `adaptive = true`).
    Adaptive = 1,
    /// `pwm_pid`: the PWM + PID baseline (FMU `law` = 3).
    PwmPid = 2,
    /// `adaptive_preview`: the adaptive controller with a 30 ms reference preview (the task's
    /// `x1_ref_ahead` is then x1* 30 ms ahead).
    AdaptivePreview = 3,
}

impl Preset {
    /// From the code (the position in [`Config::PRESETS`]).
    pub fn from_u32(v: u32) -> Option<Preset> {
        match v {
            0 => Some(Preset::Default),
            1 => Some(Preset::Adaptive),
            2 => Some(Preset::PwmPid),
            3 => Some(Preset::AdaptivePreview),
            _ => None,
        }
    }

    /// The configuration: the constructor at this code's position in [`Config::PRESETS`]
    /// (a host test checks that), called directly rather than through the list's function
    /// pointers, so the compiler folds the preset's checks at build time (through the pointers
    /// the default controller's boot took 2.4x the instructions and the image 15 KB more flash).
    pub fn config(self) -> Config {
        match self {
            Preset::Default => Config::paper(),
            Preset::Adaptive => Config::adaptive(),
            Preset::PwmPid => Config::pwm_pid(),
            Preset::AdaptivePreview => Config::adaptive_preview(),
        }
    }
}

/// The controller of `preset` around the build-time eps table, lean outputs (see
/// [`default_controller`]).
pub fn controller(preset: Preset) -> Result<EcuController, ConfigError> {
    let mut c = Controller::with_eps_table(&preset.config(), &eps_table::EPS_TABLE)?;
    c.set_full_outputs(false);
    Ok(c)
}

#[cfg(all(target_arch = "arm", target_os = "none"))]
pub mod board;

#[cfg(test)]
mod tests {
    use super::*;
    use clutch_control::Measurement;

    #[test]
    fn build_time_eps_table_is_the_one_new_computes() {
        let cfg = Config::default();
        let fresh = EcuController::new(&cfg).unwrap();
        let built = default_controller().unwrap();
        for (a, b) in fresh.eps_table().iter().zip(built.eps_table()) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert!(!built.full_outputs());
        // The same decisions and state; V1/V2/fl_ref either not computed (NaN) or the same.
        let (mut a, mut b) = (fresh, built);
        let mut skipped = 0;
        for i in 0..500 {
            let m = Measurement { position: (0.004 + 3e-5 * i as f64) as Float, pressure: (1.6e5 + 211.0 * i as f64) as Float, age: 0 };
            let xr = (if i < 250 { 0.012 } else { 0.003 + 1e-5 * i as f64 }) as Float;
            let (oa, ob) = (a.step(m, xr), b.step(m, xr));
            assert_eq!((oa.valve, oa.w.to_bits(), oa.mode, oa.fault), (ob.valve, ob.w.to_bits(), ob.mode, ob.fault));
            assert_eq!((oa.eps.to_bits(), oa.x3_est.to_bits(), oa.velocity_est.to_bits()), (ob.eps.to_bits(), ob.x3_est.to_bits(), ob.velocity_est.to_bits()));
            for (x, y) in [(oa.V1, ob.V1), (oa.V2, ob.V2), (oa.fl_ref, ob.fl_ref)] {
                assert!(y.is_nan() || x.to_bits() == y.to_bits());
            }
            skipped += usize::from(ob.V2.is_nan());
            assert_eq!(a.state(), b.state());
        }
        assert!(skipped > 0);
    }

    /// Every preset has the parameters the build-time table was computed for.
    #[test]
    fn presets_share_the_build_time_eps_table() {
        for p in [Preset::Default, Preset::Adaptive, Preset::PwmPid, Preset::AdaptivePreview] {
            assert_eq!(p.config().params, Config::default().params, "{p:?}");
            assert_eq!(p.config(), (Config::PRESETS[p as usize].1)(), "{p:?} is not {}", Config::PRESETS[p as usize].0);
            assert_eq!(Preset::from_u32(p as u32), Some(p));
            assert!(controller(p).is_ok());
        }
        assert_eq!(Preset::from_u32(Config::PRESETS.len() as u32), None);
    }
}
