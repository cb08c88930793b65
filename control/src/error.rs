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
pub(crate) fn finite<R: Real>(field: &'static str, v: R) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(field, "must be finite (not NaN/Inf)"))
    }
}
