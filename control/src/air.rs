//! Observer, air: the x3 the laws use. x3 = p·V(x1) of the sample (eq. 15) is noisy by the
//! pressure sensor's noise times V (0.15-0.45 J at 1 kPa); two facts of the plant give better
//! estimates while a valve state is held:
//! - both valves closed for longer than the dead time: the chamber's air mass is constant, so
//!   x3 = m·R·T0 is too (eq. 2, isothermal), and the mean since then is its best estimate;
//! - one valve open for longer than the dead time: the choked flow fills or vents at a nearly
//!   constant rate, and a line fitted to this opening's samples ([`X3Track`]) follows it.

use crate::filter::X3Track;
use crate::real::Real;
use crate::valve::Valve;

/// Samples after which the closed-valve mean becomes an exponential average (4 s).
const AVERAGE_CAP: u32 = 4096;

/// Which estimates the observer may use (the adaptive controller's `x3_average`, `x3_track`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirConfig {
    /// Closed valves: the mean since they closed.
    pub average: bool,
    /// One valve open: the line fitted to the opening.
    pub track: bool,
}

/// The observer's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AirObserver<R = f64> {
    /// Closed-valve mean of x3 [J] (0 while not averaging).
    pub mean: R,
    /// Samples in the mean (0 while not averaging).
    pub n: u32,
    /// The open-valve line fit.
    pub track: X3Track<R>,
}

impl<R: Real> AirObserver<R> {
    /// Forget both estimates (after a fault).
    pub fn reset(&mut self) {
        self.mean = R::ZERO;
        self.n = 0;
        self.track.reset();
    }

    /// One sample: the measured x3 (`x3_meas`, maybe NaN), the same made finite (`x3_est`),
    /// and the valve state applied for `held` samples; before the valves' dead time
    /// (`dead_samples`) has passed, a change of valve state has not yet reached the chamber.
    /// Returns the x3 the laws use.
    pub fn update(&mut self, cfg: &AirConfig, dead_samples: u32, x3_meas: R, x3_est: R, valve: Valve, held: u32) -> R {
        let closed = if valve == Valve::Closed { held } else { 0 };
        // A running mean, not a sum divided at the end: a sum of an hour-long hold (3.6e6
        // samples of about 100 J) loses its last digits in f32 and drifts by joules. After
        // AVERAGE_CAP samples it becomes an exponential average of that length.
        if cfg.average && closed > dead_samples && x3_meas.is_finite() {
            if self.n < AVERAGE_CAP {
                self.n += 1;
            }
            self.mean += (x3_meas - self.mean) / R::of_u32(self.n);
        } else {
            self.mean = R::ZERO;
            self.n = 0;
        }
        let open = if valve != Valve::Closed { held } else { 0 };
        let x3_open = if cfg.track && open > dead_samples && x3_meas.is_finite() {
            self.track.update(x3_meas)
        } else {
            self.track.reset();
            x3_est
        };
        if self.n > 0 {
            self.mean
        } else {
            x3_open
        }
    }
}
