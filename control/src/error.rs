//! Typed configuration error.

use core::fmt;

use crate::real::Real;

/// A rejected configuration: which field, and why.
///
/// `field` is the Rust field name (for nested parameters `params.<name>`), so an
/// FMU or firmware can map it back to the variable the user set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// Name of the offending field, e.g. `"params.M"` or `"band_leave"`.
    pub field: &'static str,
    /// Short human-readable reason, e.g. `"must be > 0"`.
    pub reason: &'static str,
}

impl ConfigError {
    pub(crate) const fn new(field: &'static str, reason: &'static str) -> Self {
        ConfigError { field, reason }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("invalid configuration: ")?;
        f.write_str(self.field)?;
        f.write_str(" ")?;
        f.write_str(self.reason)
    }
}

#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "std")]
impl std::error::Error for ConfigError {}

/// `Ok` if `v` is finite and `> 0`.
#[inline]
pub(crate) fn positive<R: Real>(field: &'static str, v: R) -> Result<(), ConfigError> {
    if !v.is_finite() {
        Err(ConfigError::new(field, "must be finite (not NaN/Inf)"))
    } else if v <= R::ZERO {
        Err(ConfigError::new(field, "must be > 0"))
    } else {
        Ok(())
    }
}

/// `Ok` if `v` is finite and `>= 0`.
#[inline]
pub(crate) fn non_negative<R: Real>(field: &'static str, v: R) -> Result<(), ConfigError> {
    if !v.is_finite() {
        Err(ConfigError::new(field, "must be finite (not NaN/Inf)"))
    } else if v < R::ZERO {
        Err(ConfigError::new(field, "must be >= 0"))
    } else {
        Ok(())
    }
}

/// `Ok` if `v` is finite.
#[inline]
pub(crate) fn finite<R: Real>(field: &'static str, v: R) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(field, "must be finite (not NaN/Inf)"))
    }
}

/// Largest duration, in samples, accepted for a time parameter (dwell, dead time, periods).
const MAX_SAMPLES: f64 = 1.0e6;

/// `Ok` if the duration `v` [s] is finite, `>= 0` and at most 1e6 samples of `ts`.
#[inline]
pub(crate) fn duration(field: &'static str, v: f64, ts: f64) -> Result<(), ConfigError> {
    non_negative(field, v)?;
    if v / ts > MAX_SAMPLES {
        return Err(ConfigError::new(field, "must be <= 1e6 samples"));
    }
    Ok(())
}

/// `Ok` if `v` is in (0, 1].
#[inline]
pub(crate) fn fraction(field: &'static str, v: f64) -> Result<(), ConfigError> {
    positive(field, v)?;
    if v > 1.0 {
        return Err(ConfigError::new(field, "must be <= 1"));
    }
    Ok(())
}

/// `v` in the controller's float type; an error if a finite `v` overflows it (an f64 value
/// beyond the f32 range is refused rather than computed with as ±∞).
#[inline]
pub(crate) fn narrow<R: Real>(field: &'static str, v: f64) -> Result<R, ConfigError> {
    let r = R::of(v);
    if v.is_finite() && !r.is_finite() {
        return Err(ConfigError::new(field, "overflows the controller's float type"));
    }
    Ok(r)
}
