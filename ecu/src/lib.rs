//! # clutch-ecu
//!
//! Valve-driver ECU firmware for the clutch actuator: the hardware-independent part.
//!
//! One 1 kHz control task ([`task::ControlTask`]) per period:
//!
//! 1. reads the position and pressure sensors through [`hal::Sensors`] (raw ADC counts and
//!    their age) and converts them to SI with a [`calib::Calibration`] (gain, offset, valid
//!    raw range);
//! 2. runs [`clutch_control::Controller::step`] (the same crate, same `Config`, same f64 code
//!    as the ClutchController FMU);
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

#[cfg(all(target_arch = "arm", target_os = "none"))]
pub mod board;
