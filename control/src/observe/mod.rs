//! Observer: what the laws take for the state besides the position. The velocity through
//! the paper's filter ([`velocity`]), and the air x3 ([`air`]).

pub mod air;
pub mod velocity;

use crate::error::{positive, ConfigError};

/// The observer's velocity filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverConfig {
    /// Velocity filter double pole [rad/s] (section IV.A: −40 rad/s). Default 40.
    pub velocity_pole: f64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        ObserverConfig {
            velocity_pole: 40.0,
        }
    }
}

impl ObserverConfig {
    /// Check the filter's pole.
    #[inline]
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("velocity_pole", self.velocity_pole)
    }
}
