//! Plant parameters: the paper's appendix values and the realistic-model extras, with their
//! validation.

use std::fmt;
use clutch_control::Params as Paper;

/// Flow law of the valves.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlowModel {
    /// Paper eq. 2: w = ±Umax, independent of the pressures.
    Ideal = 0,
    /// Compressible isentropic orifice flow (gamma = 1.4), choked and unchoked regimes.
    Orifice = 1,
}

impl FlowModel {
    /// `0` → Ideal, `1` → Orifice, anything else → `None`.
    pub fn from_i32(v: i32) -> Option<FlowModel> {
        match v {
            0 => Some(FlowModel::Ideal),
            1 => Some(FlowModel::Orifice),
            _ => None,
        }
    }
}

/// Plant parameters. Names and units as in the paper's appendix (and the control crate), plus the
/// realistic-model extras. This is the plant's *true* parameter set; the controller has its own.
#[allow(non_snake_case)]
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Actuator (piston) area [m²]. Paper: 12.3e-3.
    pub A: f64,
    /// Ambient pressure [Pa]. Paper: 1.095e5.
    pub P0: f64,
    /// Temperature [K]. Paper: 293.
    pub T0: f64,
    /// Gas constant of air [J/(kg K)]. Paper: 288.
    pub R: f64,
    /// Piston mass [kg]. Paper: 10.
    pub M: f64,
    /// Supply pressure [Pa]. Paper: 9.5e5.
    pub PS: f64,
    /// Viscous damping [N s/m]. Paper: 2000.
    pub D: f64,
    /// Load characteristic term [N]. Paper eq. 17: 4000.
    pub Kl: f64,
    /// Load characteristic term [1/m]. Paper eq. 17: 500.
    pub Ll: f64,
    /// Load characteristic term [N/m]. Paper eq. 17: 20000.
    pub Ml: f64,
    /// Chamber volume at x1 = 0 [m³]. Paper: 0.148e-3.
    pub V0: f64,
    /// Maximum valve mass flow [kg/s] (ideal model's |w|). Paper: 0.003.
    pub Umax: f64,
    /// Piston stroke [m]; end stops at 0 and at `stroke`. Paper's operating region: 0.025.
    pub stroke: f64,
    /// Flow law. Default [`FlowModel::Orifice`].
    pub flow_model: FlowModel,
    /// Supply valve capacity: choked mass flow with upstream pressure PS [kg/s]. Default Umax.
    pub supply_capacity: f64,
    /// Exhaust valve capacity: choked mass flow it would pass with upstream pressure PS [kg/s]
    /// (its actual choked flow is `exhaust_capacity · p/PS`). Default Umax.
    pub exhaust_capacity: f64,
    /// Valve dead time [s]: a command at t takes effect at t + valve_delay. Default 1e-3
    /// (paper section IV: "a time delay of approximately 1 ms").
    pub valve_delay: f64,
    /// Opening time [s]: linear ramp of the opening fraction 0 → 1. Default 0 (instantaneous).
    pub valve_open_time: f64,
    /// Closing time [s]: linear ramp 1 → 0. Default 0 (instantaneous).
    pub valve_close_time: f64,
    /// Coulomb (sliding) friction force [N], on top of D. Default 0.
    pub coulomb_friction: f64,
    /// Static friction (stiction) force [N], must be >= coulomb_friction. Default 0.
    pub static_friction: f64,
    /// Position sensor quantum [m]; 0 = no quantisation. Default 0.
    pub position_quantum: f64,
    /// Position sensor noise standard deviation [m]. Default 0.
    pub position_noise: f64,
    /// Pressure sensor noise standard deviation [Pa]. Default 0.
    pub pressure_noise: f64,
    /// Sensor sample grid period [s]; noise sample k = floor(t/period + 1e-9). Default 1e-3.
    pub sensor_period: f64,
    /// Seed of the sensor noise. Default 0.
    pub seed: u64,
    /// Error tolerance of the integrator per step, relative to the stroke (x1), to the stroke
    /// per 10 ms (x2) and to PS·V(stroke) (x3). Default 1e-9. Allowed range 1e-12 ..= 1e-3.
    pub tolerance: f64,
}

impl Default for Params {
    /// The paper's appendix values, stroke 25 mm, orifice flow, 1 ms valve dead time, integrator
    /// tolerance 1e-9.
    fn default() -> Self {
        // The paper's appendix, written once in the controller crate's Params::default.
        let Paper { A, P0, T0, R, M, PS, D, Kl, Ll, Ml, V0, Umax, stroke, .. } = Paper::default();
        Params {
            A,
            P0,
            T0,
            R,
            M,
            PS,
            D,
            Kl,
            Ll,
            Ml,
            V0,
            Umax,
            stroke,
            flow_model: FlowModel::Orifice,
            supply_capacity: Umax,
            exhaust_capacity: Umax,
            valve_delay: 1e-3,
            valve_open_time: 0.0,
            valve_close_time: 0.0,
            coulomb_friction: 0.0,
            static_friction: 0.0,
            position_quantum: 0.0,
            position_noise: 0.0,
            pressure_noise: 0.0,
            sensor_period: 1e-3,
            seed: 0,
            tolerance: 1e-9,
        }
    }
}

/// A rejected parameter (or initial state): which field and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamError {
    pub field: &'static str,
    pub reason: &'static str,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid plant parameter `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for ParamError {}

pub(crate) fn perr(field: &'static str, reason: &'static str) -> ParamError {
    ParamError { field, reason }
}

/// What a parameter must be besides finite (see [`Params::validate`]).
#[derive(Clone, Copy)]
enum Rule {
    Any,
    Positive,
    NonNegative,
}

impl Params {
    /// The paper's model: ideal flow (eq. 2), no dead time, no ramps, no friction, no sensor
    /// effects. End stops stay (the stroke is a physical limit).
    pub fn ideal() -> Params {
        Params { flow_model: FlowModel::Ideal, valve_delay: 0.0, ..Params::default() }
    }

    /// Checks every field: finite, positive where a zero/negative value is unphysical, ordering
    /// constraints (PS > P0, static_friction >= coulomb_friction).
    pub fn validate(&self) -> Result<(), ParamError> {
        // Every numeric field once, with what it must be besides finite.
        use Rule::{Any, NonNegative, Positive};
        let fields: &[(&'static str, f64, Rule)] = &[
            ("A", self.A, Positive),
            ("P0", self.P0, Positive),
            ("T0", self.T0, Positive),
            ("R", self.R, Positive),
            ("M", self.M, Positive),
            ("PS", self.PS, Positive),
            ("D", self.D, NonNegative),
            ("Kl", self.Kl, Any),
            ("Ll", self.Ll, NonNegative),
            ("Ml", self.Ml, Any),
            ("V0", self.V0, Positive),
            ("Umax", self.Umax, Positive),
            ("stroke", self.stroke, Positive),
            ("supply_capacity", self.supply_capacity, Positive),
            ("exhaust_capacity", self.exhaust_capacity, Positive),
            ("valve_delay", self.valve_delay, NonNegative),
            ("valve_open_time", self.valve_open_time, NonNegative),
            ("valve_close_time", self.valve_close_time, NonNegative),
            ("coulomb_friction", self.coulomb_friction, NonNegative),
            ("static_friction", self.static_friction, NonNegative),
            ("position_quantum", self.position_quantum, NonNegative),
            ("position_noise", self.position_noise, NonNegative),
            ("pressure_noise", self.pressure_noise, NonNegative),
            ("sensor_period", self.sensor_period, Positive),
            ("tolerance", self.tolerance, Positive),
        ];
        for &(name, v, rule) in fields {
            if !v.is_finite() {
                return Err(perr(name, "must be finite (not NaN or infinite)"));
            }
            match rule {
                Positive if v <= 0.0 => return Err(perr(name, "must be > 0")),
                NonNegative if v < 0.0 => return Err(perr(name, "must be >= 0")),
                _ => {}
            }
        }
        if self.PS <= self.P0 {
            return Err(perr("PS", "supply pressure must exceed the ambient pressure P0"));
        }
        if self.static_friction < self.coulomb_friction {
            return Err(perr("static_friction", "must be >= coulomb_friction"));
        }
        if !(1e-12..=1e-3).contains(&self.tolerance) {
            return Err(perr("tolerance", "must lie in 1e-12 ..= 1e-3"));
        }
        if self.Ll * self.stroke > 700.0 {
            return Err(perr("Ll", "Ll*stroke too large (exp underflow range)"));
        }
        Ok(())
    }

    pub(crate) fn friction_enabled(&self) -> bool {
        self.coulomb_friction > 0.0 || self.static_friction > 0.0
    }
}
