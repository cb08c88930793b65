//! Observer, air: the x3 the laws use. x3 = p·V(x1) of the sample (eq. 15) is noisy by the
//! pressure sensor's noise times V (0.15-0.45 J at 1 kPa); two facts of the plant give better
//! estimates while a valve state is held:
//! - both valves closed for longer than the dead time: the chamber's air mass is constant, so
//!   x3 = m·R·T0 is too (eq. 2, isothermal), and the mean since then is its best estimate;
//! - one valve open for longer than the dead time: the choked flow fills or vents at a nearly
//!   constant rate, and a line fitted to this opening's samples ([`X3Track`]) follows it.

use crate::real::Real;
use crate::valve::Valve;

/// Samples of the closed-valve mean before it is trusted (the noise of a mean of fewer):
/// by the boundary layer to end a hold, by the rest prediction.
pub const MIN_MEAN_SAMPLES: u32 = 4;

/// Samples after which the closed-valve mean becomes an exponential average (4 s).
const AVERAGE_CAP: u32 = 4096;

/// Which estimates the observer may use besides the sample (adaptive controller only).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirConfig {
    /// Closed-valve air averaging: while both valves have been closed for longer than
    /// `valve_dead_time`, the laws (and the load estimator) use the mean of x3 = p·V since
    /// then instead of the single sample (x3 is constant with closed valves, eq. 2).
    /// Default true (`adaptive` only).
    pub x3_average: bool,
    /// Open-valve x3 tracking (`adaptive` only): while one valve has been open
    /// for longer than the dead time, the laws take x3 from a line fitted to this
    /// opening's measured x3 ([`filter::X3Track`], about 16 samples of memory) instead of
    /// the newest sample. Why: the closing decision at the end of a move is the switching
    /// function entering the 0.3 J boundary layer, and one x3 sample carries 0.35 J of
    /// pressure noise (1 kPa): the exhaust closed on a noise dip up to 0.15 mm early, a
    /// rest inside the band the hysteresis then held, and the integral step corrected it
    /// with a pulse while holding (the 16 mm hold's misses). Default true (`adaptive` only).
    pub x3_track: bool,
}

impl Default for AirConfig {
    fn default() -> Self {
        AirConfig {
            x3_average: true,
            x3_track: true,
        }
    }
}

impl AirConfig {
    /// Neither estimate: x3 of the sample (the paper's laws).
    pub const RAW: AirConfig = AirConfig { x3_average: false, x3_track: false };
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
        if cfg.x3_average && closed > dead_samples && x3_meas.is_finite() {
            if self.n < AVERAGE_CAP {
                self.n += 1;
            }
            self.mean += (x3_meas - self.mean) / R::of_u32(self.n);
        } else {
            self.mean = R::ZERO;
            self.n = 0;
        }
        let open = if valve != Valve::Closed { held } else { 0 };
        let x3_open = if cfg.x3_track && open > dead_samples && x3_meas.is_finite() {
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

/// Forgetting of [`X3Track`]: each older sample weighs 15/16 of the next (a memory of
/// about 16 samples, 16 ms at 1 kHz).
pub const X3_TRACK_FORGET: f64 = 0.9375;
/// Samples [`X3Track`] needs before its fit replaces the raw sample (a line through 2
/// points is no better than the newest point).
pub const X3_TRACK_MIN: u32 = 3;

/// Open-valve x3 tracker ([`AirConfig::x3_track`]): the value at the newest sample of
/// a straight line fitted by exponentially weighted least squares to the measured x3 of
/// the current valve opening. Why a line: with one valve open the air flows at a nearly
/// constant rate (choked, or slowly varying with p) so x3 is nearly linear over 16 ms,
/// while one sample carries 1 kPa of pressure noise, 0.35 J of x3 at 16 mm, as much as
/// the 0.3 J boundary layer the closing decision is taken on. The fit's value at the
/// newest sample has about a quarter of that variance after 16 samples and about 1/12 in
/// the steady state of the forgetting; its bias is the curvature of x3 over that memory
/// (the flow changes with p over hundreds of ms).
///
/// Weighted sums over the samples k = 0 (newest), 1, 2, ... with weights λ^k and time
/// t = −k: S0 = Σw, S1 = Σw·t, S2 = Σw·t², Sy = Σw·y, Sty = Σw·t·y, with y = x3 − y0
/// relative to the opening's first sample y0 (f32: with the 16-sample memory S0 ≤ 16,
/// S1 ≥ −240, S2 ≤ 7440, det = S0·S2 − S1² ≈ 61 000 without cancellation; y stays within
/// the opening's change of x3). Each sample moves the old ones one period back, from the
/// old sums: S1' = S1 − S0, S2' = S2 − 2·S1 + S0, Sty' = Sty − Sy (S0, Sy unchanged),
/// weighs them by λ and adds the new sample at t = 0; the fitted value at t = 0 is
/// (S2·Sy − S1·Sty)/(S0·S2 − S1²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct X3Track<R = f64> {
    /// S0, S1, S2, Sy, Sty (see the type's doc).
    pub s: [R; 5],
    /// First sample of the opening [J] (the origin of y).
    pub y0: R,
    /// Samples in the fit (saturating).
    pub n: u32,
}

impl<R: Real> X3Track<R> {
    /// Forget the opening (the next sample starts a new fit).
    pub fn reset(&mut self) {
        *self = X3Track { s: [R::ZERO; 5], y0: R::ZERO, n: 0 };
    }

    /// Add a measured x3 [J] (finite); returns the fitted x3 at this sample, or the sample
    /// itself until [`X3_TRACK_MIN`] samples are in (or if the fit is degenerate).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn update(&mut self, x3: R) -> R {
        if self.n == 0 {
            self.y0 = x3;
        }
        let lam = R::of(X3_TRACK_FORGET);
        let [s0, s1, s2, sy, sty] = self.s;
        let y = x3 - self.y0;
        // Shift the old samples one period back (t -> t - 1), forget, add the new at t = 0.
        let n1 = s1 - s0;
        let n2 = s2 - (s1 + s1) + s0;
        let nty = sty - sy;
        self.s = [lam * s0 + R::ONE, lam * n1, lam * n2, lam * sy + y, lam * nty];
        self.n = self.n.saturating_add(1);
        let [s0, s1, s2, sy, sty] = self.s;
        let det = s0 * s2 - s1 * s1;
        let fit = (s2 * sy - s1 * sty) / det + self.y0;
        // det > 0 from 2 distinct samples on; `!(det > 0)` also catches NaN.
        if self.n < X3_TRACK_MIN || !(det > R::ZERO) || !fit.is_finite() {
            x3
        } else {
            fit
        }
    }
}
