//! Electropneumatic clutch actuator plant: piston, chamber air, two on/off valves, clutch load.
//!
//! Source: Langjord, Johansen, Bratli, "Dual-mode switched control of an electropneumatic clutch
//! actuator with input restrictions", ECC 2009 (the "paper"), eq. 2 and the appendix values; the
//! team's reading is in `shared/design/reading-the-paper.md` (reading I1: eq. 2 in absolute
//! coordinates, x3 = p·V in J, x3' = R·T0·w).
//!
//! # State and units (SI throughout)
//! * `x1` piston position [m], 0 ..= `stroke`
//! * `x2` piston velocity [m/s]
//! * `x3` = p·V = m·R·T0, "accumulated air" [J] (the paper's unit "kg m²/s" is a typo)
//!
//! # Two flow laws ([`FlowModel`])
//! * [`FlowModel::Ideal`]: the paper's eq. 2 exactly, w = Umax·(u_s − u_e) with u the valve opening
//!   fractions (so +Umax supply open, −Umax exhaust open, 0 both closed or both open).
//! * [`FlowModel::Orifice`] (default): isentropic compressible orifice flow per valve (see
//!   [`orifice_flow_factor`]), isothermal chamber at T0.
//!
//! The flow law is the only thing [`FlowModel`] selects. Valve dead time and ramps, end stops,
//! friction and sensor models are independent parameters; [`Params::ideal`] switches all of the
//! extras off (except the end stops, which are a physical limit of the stroke: between the stops
//! the ideal model is eq. 2 exactly).
//!
//! # Integration
//! Classic RK4 with a fixed maximal sub-step ([`Params::substep`], default 10 µs). Known switching
//! instants (valve commands becoming effective after the dead time, ends of opening/closing ramps,
//! communication points) split the sub-steps exactly. State events (reaching an end stop,
//! velocity reversal under Coulomb friction, the net force reversing at a stop or exceeding
//! stiction) are located by bisection on re-integrated RK4 steps to 1e-12 s and the integration
//! restarts in the new contact mode. Tolerance: |Δx1| < 1e-7 m when the sub-step is halved over a
//! 3 s clutch sequence with end-stop contact. Measured (test `convergence_substep_halving`,
//! sequence `sequence::reference_with_stops`): 20 µs vs 10 µs max |Δx1| = 4.6e-14 m (orifice),
//! 5.2e-14 m (ideal); even 100 µs vs 10 µs gives 3.4e-13 m / 1.3e-12 m. Chopping the same 3 s
//! into 7 ms, 1 ms or 0.1 ms communication steps changes x1 by < 3e-14 m.
//!
//! # End stops
//! Inelastic: on reaching 0 or `stroke` the position is set to the stop, x2 = 0, and the piston is
//! held (x1' = x2' = 0, x3 still evolves) until the net force −fl(x1) + A·(p − P0) points away from
//! the stop by more than `static_friction`. Note that fl(0) = 0, so the rest pressure at x1 = 0 is
//! exactly P0: with the orifice law the venting flow vanishes there and a venting piston approaches
//! x1 = 0 asymptotically (it touches the lower stop only with momentum, or with the ideal law,
//! whose −Umax drives p below P0).
//!
//! # Determinism
//! All transcendental functions come from `libm` (exp, sqrt, pow, ln, cos, floor, ceil, round) so
//! the results are bit-identical on every platform. No hash maps, no clocks, no global state;
//! sensor noise is counter based (splitmix64 of (seed, sample index)), so it needs no RNG state.

#![forbid(unsafe_code)]
// Units are written in brackets, e.g. [m], [J]; they are not links.
#![allow(rustdoc::broken_intra_doc_links)]

use std::fmt;

pub mod sequence;

/// Ratio of specific heats of air used by the orifice law.
pub const GAMMA: f64 = 1.4;
/// Pressure ratio (downstream/upstream) above which the orifice law is linearised in the
/// pressure difference (laminar region, as in Simscape's pneumatic orifices), so that the flow law
/// is Lipschitz at zero pressure difference: no infinite derivative for the integrator, and the
/// chamber pressure approaches P0 or PS exponentially instead of overshooting.
pub const LAMINAR_RATIO: f64 = 0.999;
/// Tolerance of state-event location [s].
pub const EVENT_TOLERANCE: f64 = 1e-12;

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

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
    /// Maximal RK4 sub-step [s]. Default 2e-5. Allowed range 1e-8 ..= 1e-3.
    pub substep: f64,
}

impl Default for Params {
    /// The paper's appendix values, stroke 25 mm, orifice flow, 1 ms valve dead time, 20 µs RK4.
    fn default() -> Self {
        Params {
            A: 12.3e-3,
            P0: 1.095e5,
            T0: 293.0,
            R: 288.0,
            M: 10.0,
            PS: 9.5e5,
            D: 2000.0,
            Kl: 4000.0,
            Ll: 500.0,
            Ml: 20000.0,
            V0: 0.148e-3,
            Umax: 0.003,
            stroke: 0.025,
            flow_model: FlowModel::Orifice,
            supply_capacity: 0.003,
            exhaust_capacity: 0.003,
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
            substep: 2e-5,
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

fn perr(field: &'static str, reason: &'static str) -> ParamError {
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
            ("substep", self.substep, Positive),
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
        if !(1e-8..=1e-3).contains(&self.substep) {
            return Err(perr("substep", "must lie in 1e-8 ..= 1e-3 s"));
        }
        if self.Ll * self.stroke > 700.0 {
            return Err(perr("Ll", "Ll*stroke too large (exp underflow range)"));
        }
        Ok(())
    }

    fn friction_enabled(&self) -> bool {
        self.coulomb_friction > 0.0 || self.static_friction > 0.0
    }
}

// ---------------------------------------------------------------------------------------------
// Model functions
// ---------------------------------------------------------------------------------------------

/// Clutch load fl(x1) = Kl·(1 − e^(−Ll·x1)) − Ml·x1 [N] (paper, below eq. 3; values eq. 17).
pub fn fl(p: &Params, x1: f64) -> f64 {
    p.Kl * (1.0 - libm::exp(-p.Ll * x1)) - p.Ml * x1
}

/// Chamber volume V(x1) = A·x1 + V0 [m³] (denominator of eq. 2).
pub fn volume(p: &Params, x1: f64) -> f64 {
    p.A * x1 + p.V0
}

/// x3 of the rest equilibrium at x1 (paper's x3*, reading I2): p·A = fl(x1) + P0·A, so
/// x3 = V(x1)·(fl(x1)/A + P0) [J].
pub fn x3_at_rest(p: &Params, x1: f64) -> f64 {
    volume(p, x1) * (fl(p, x1) / p.A + p.P0)
}

/// Net pneumatic + load force on a piston at rest [N]: −fl(x1) + A·(p − P0) (eq. 2 without D·x2).
pub fn static_force(p: &Params, x1: f64, x3: f64) -> f64 {
    -fl(p, x1) + p.A * x3 / volume(p, x1) - p.A * p.P0
}

fn psi(r: f64) -> f64 {
    // sqrt(r^(2/γ) − r^((γ+1)/γ)) = sqrt(a·(a − r)) with a = r^(1/γ).
    let a = libm::pow(r, 1.0 / GAMMA);
    let v = a * (a - r);
    if v > 0.0 {
        libm::sqrt(v)
    } else {
        0.0
    }
}

/// Critical pressure ratio (2/(γ+1))^(γ/(γ−1)) ≈ 0.5283 of the isentropic orifice law.
pub fn critical_ratio() -> f64 {
    libm::pow(2.0 / (GAMMA + 1.0), GAMMA / (GAMMA - 1.0))
}

/// Normalised isentropic orifice flow factor φ(r) ∈ [0, 1], r = p_down/p_up.
///
/// Standard isentropic (Saint-Venant–Wantzel) nozzle equation with γ = 1.4:
/// mdot = Cd·Ao·p_up·sqrt(2γ/((γ−1)·R·T))·sqrt(r^(2/γ) − r^((γ+1)/γ)) for r > r_c (unchoked),
/// and its value at r_c for r <= r_c (choked). φ is that flow divided by the choked flow, so the
/// valve mass flow is `capacity · (p_up/PS) · φ(r)` where `capacity` is the choked flow at p_up = PS
/// (isothermal: T_up = T0 on both sides). For r > [`LAMINAR_RATIO`] φ is linear in (1 − r),
/// matching the value at LAMINAR_RATIO (laminar region, keeps the law Lipschitz).
pub fn orifice_flow_factor(r: f64) -> f64 {
    let rc = critical_ratio();
    phi(r, rc, psi(rc), psi(LAMINAR_RATIO) / psi(rc))
}

#[inline]
fn phi(r: f64, rc: f64, psi_c: f64, phi_lam: f64) -> f64 {
    if r <= rc {
        1.0
    } else if r >= 1.0 {
        0.0
    } else if r >= LAMINAR_RATIO {
        phi_lam * (1.0 - r) / (1.0 - LAMINAR_RATIO)
    } else {
        psi(r) / psi_c
    }
}

// ---------------------------------------------------------------------------------------------
// Plant
// ---------------------------------------------------------------------------------------------

/// Initial state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// Piston at rest at x1 [m]; x2 = 0, x3 = [`x3_at_rest`] (the pressure balancing the load).
    AtRest { x1: f64 },
    /// Explicit state (x1 [m], x2 [m/s], x3 [J]).
    Explicit { x1: f64, x2: f64, x3: f64 },
}

/// Errors of [`Plant::advance`] and [`Plant::restore`].
#[derive(Clone, Debug, PartialEq)]
pub enum PlantError {
    /// The step length is not finite and > 0 (or too small to change the time).
    InvalidStep { h: f64 },
    /// A restored state is inconsistent: which field and why.
    InvalidState { field: &'static str, reason: &'static str },
    /// The state became non-finite (only possible with extreme parameters).
    NonFinite,
    /// Event handling did not terminate (Zeno-like chattering); the step was aborted.
    TooManyEvents,
}

impl fmt::Display for PlantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlantError::InvalidStep { h } => write!(f, "invalid step length {h:e} s (must be finite and > 0)"),
            PlantError::InvalidState { field, reason } => write!(f, "invalid plant state `{field}`: {reason}"),
            PlantError::NonFinite => write!(f, "plant state became non-finite"),
            PlantError::TooManyEvents => write!(f, "too many events in one step"),
        }
    }
}

impl std::error::Error for PlantError {}

/// Contact mode of the piston.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contact {
    /// Moving freely (eq. 2 dynamics, plus Coulomb friction if enabled).
    Free = 0,
    /// Held at the lower stop x1 = 0 (x2 = 0) by a net force pointing into it.
    Lower = 1,
    /// Held at the upper stop x1 = stroke (x2 = 0).
    Upper = 2,
    /// Stuck by stiction somewhere (x2 = 0, |net force| <= static_friction).
    Stuck = 3,
}

impl Contact {
    fn from_u8(v: u8) -> Option<Contact> {
        match v {
            0 => Some(Contact::Free),
            1 => Some(Contact::Lower),
            2 => Some(Contact::Upper),
            3 => Some(Contact::Stuck),
            _ => None,
        }
    }
}

/// A valve command waiting for its dead time to pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValveEvent {
    /// Time at which the command takes effect [s].
    pub time: f64,
    pub supply: bool,
    pub exhaust: bool,
}

/// Opening fraction of one valve: piecewise linear ramp from `frac0` at `t0` towards `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Valve {
    target: bool,
    frac0: f64,
    t0: f64,
}

impl Valve {
    #[inline]
    fn fraction(&self, t: f64, open_time: f64, close_time: f64) -> f64 {
        if self.target {
            if open_time <= 0.0 {
                1.0
            } else {
                (self.frac0 + (t - self.t0) / open_time).clamp(0.0, 1.0)
            }
        } else if close_time <= 0.0 {
            0.0
        } else {
            (self.frac0 - (t - self.t0) / close_time).clamp(0.0, 1.0)
        }
    }

    /// End of the current ramp (a kink of the opening fraction), or t0 if instantaneous.
    fn ramp_end(&self, open_time: f64, close_time: f64) -> f64 {
        if self.target {
            self.t0 + (1.0 - self.frac0) * open_time
        } else {
            self.t0 + self.frac0 * close_time
        }
    }

    fn command(&mut self, t: f64, target: bool, open_time: f64, close_time: f64) {
        if target != self.target {
            self.frac0 = self.fraction(t, open_time, close_time);
            self.t0 = t;
            self.target = target;
        }
    }
}

/// Everything needed to continue a simulation bit-identically (plain pub fields; the FMI layer
/// serialises them field by field). `pending` is the queue of valve commands still inside their
/// dead time, sorted by time.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantState {
    /// Time [s].
    pub t: f64,
    pub x1: f64,
    pub x2: f64,
    pub x3: f64,
    /// Integrated net mass flow into the chamber since construction [kg].
    pub mass_in: f64,
    /// [`Contact`] as u8 (0 free, 1 lower stop, 2 upper stop, 3 stuck).
    pub contact: u8,
    /// Direction of sliding in free mode with friction: −1, 0 or +1.
    pub slide_dir: i32,
    pub supply_target: bool,
    pub supply_frac0: f64,
    pub supply_t0: f64,
    pub exhaust_target: bool,
    pub exhaust_frac0: f64,
    pub exhaust_t0: f64,
    /// Last commanded valve pair (to drop repeated identical commands).
    pub cmd_supply: bool,
    pub cmd_exhaust: bool,
    pub pending: Vec<ValveEvent>,
}

#[derive(Clone, Copy, Debug)]
struct Consts {
    rc: f64,
    psi_c: f64,
    phi_lam: f64,
}

/// The clutch actuator plant. See the crate documentation for the model.
#[derive(Clone, Debug)]
pub struct Plant {
    p: Params,
    k: Consts,
    t: f64,
    /// [x1, x2, x3, mass_in]
    y: [f64; 4],
    contact: Contact,
    dir: f64,
    supply: Valve,
    exhaust: Valve,
    cmd: (bool, bool),
    pending: Vec<ValveEvent>,
}

type Y = [f64; 4];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Event {
    LowerStop,
    UpperStop,
    Reversal,
    Release,
}

/// Safety bound on the state events located within one `advance` call, whatever its length
/// (Zeno guard): physical steps have a few per millisecond, so a master that takes very long
/// communication steps with stick-slip friction may meet it and should take shorter ones.
const MAX_EVENTS_PER_ADVANCE: usize = 10_000;

impl Plant {
    /// Creates a plant at time `t0` [s]. Rejects invalid parameters, a non-finite t0, a position
    /// outside [0, stroke], a non-positive pressure, a velocity into a stop at the stop, and (for
    /// the orifice model) a pressure outside [P0, PS].
    pub fn new(params: Params, init: Init, t0: f64) -> Result<Plant, ParamError> {
        params.validate()?;
        if !t0.is_finite() {
            return Err(perr("t0", "must be finite"));
        }
        let (x1, x2, x3) = match init {
            Init::AtRest { x1 } => (x1, 0.0, x3_at_rest(&params, x1)),
            Init::Explicit { x1, x2, x3 } => (x1, x2, x3),
        };
        if !(x1.is_finite() && x2.is_finite() && x3.is_finite()) {
            return Err(perr("init", "state must be finite"));
        }
        if !(0.0..=params.stroke).contains(&x1) {
            return Err(perr("init.x1", "position outside [0, stroke]"));
        }
        if x3 <= 0.0 {
            return Err(perr("init.x3", "pressure must be > 0"));
        }
        if params.flow_model == FlowModel::Orifice {
            let pr = x3 / volume(&params, x1);
            if pr < params.P0 || pr > params.PS {
                return Err(perr("init.x3", "orifice model: pressure outside [P0, PS]"));
            }
        }
        if (x1 == 0.0 && x2 < 0.0) || (x1 == params.stroke && x2 > 0.0) {
            return Err(perr("init.x2", "velocity into the end stop at the stop"));
        }
        let rc = critical_ratio();
        let psi_c = psi(rc);
        let k = Consts { rc, psi_c, phi_lam: psi(LAMINAR_RATIO) / psi_c };
        let closed = Valve { target: false, frac0: 0.0, t0 };
        let mut plant = Plant {
            p: params,
            k,
            t: t0,
            y: [x1, x2, x3, 0.0],
            contact: Contact::Free,
            dir: 0.0,
            supply: closed,
            exhaust: closed,
            cmd: (false, false),
            pending: Vec::new(),
        };
        plant.classify_initial();
        Ok(plant)
    }

    fn classify_initial(&mut self) {
        let [x1, x2, x3, _] = self.y;
        let fs = self.p.static_friction;
        let f = static_force(&self.p, x1, x3);
        self.dir = 0.0;
        if x2 == 0.0 {
            if x1 <= 0.0 && f <= fs {
                self.contact = Contact::Lower;
                return;
            }
            if x1 >= self.p.stroke && f >= -fs {
                self.contact = Contact::Upper;
                return;
            }
            if self.p.friction_enabled() {
                if f.abs() <= fs {
                    self.contact = Contact::Stuck;
                } else {
                    self.contact = Contact::Free;
                    self.dir = if f > 0.0 { 1.0 } else { -1.0 };
                }
                return;
            }
            self.contact = Contact::Free;
        } else {
            self.contact = Contact::Free;
            if self.p.friction_enabled() {
                self.dir = if x2 > 0.0 { 1.0 } else { -1.0 };
            }
        }
    }

    /// The plant's (true) parameters.
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// Commands the valve pair at the current [`time`](Self::time); the command takes effect at
    /// time() + valve_delay (immediately if the delay is 0). A command equal to the last one is
    /// ignored, and a second command for the same effective time replaces the first, so the
    /// pending queue never grows from repeated identical commands.
    pub fn set_valves(&mut self, supply: bool, exhaust: bool) {
        if (supply, exhaust) == self.cmd {
            return;
        }
        let te = self.t + self.p.valve_delay;
        if let Some(last) = self.pending.last_mut() {
            if last.time == te {
                last.supply = supply;
                last.exhaust = exhaust;
                self.cmd = (supply, exhaust);
                // If that restores the command before it, the event is void.
                let prev = if self.pending.len() >= 2 {
                    let e = self.pending[self.pending.len() - 2];
                    (e.supply, e.exhaust)
                } else {
                    (self.supply.target, self.exhaust.target)
                };
                if prev == (supply, exhaust) {
                    self.pending.pop();
                }
                return;
            }
        }
        self.pending.push(ValveEvent { time: te, supply, exhaust });
        self.cmd = (supply, exhaust);
        self.apply_due_events();
    }

    /// Applies all pending events with time <= current time (right-continuous valve state).
    fn apply_due_events(&mut self) {
        let mut n = 0;
        while n < self.pending.len() && self.pending[n].time <= self.t {
            let e = self.pending[n];
            let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
            self.supply.command(e.time, e.supply, ot, ct);
            self.exhaust.command(e.time, e.exhaust, ot, ct);
            n += 1;
        }
        if n > 0 {
            self.pending.drain(..n);
        }
    }

    /// Next known switching instant strictly after the current time (or +inf).
    fn next_breakpoint(&self) -> f64 {
        let mut tb = f64::INFINITY;
        if let Some(e) = self.pending.first() {
            tb = e.time;
        }
        let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
        for v in [&self.supply, &self.exhaust] {
            let te = v.ramp_end(ot, ct);
            if te > self.t && te < tb {
                tb = te;
            }
        }
        tb
    }

    /// Integrates to time() + h exactly. Valve switching instants and state events inside the
    /// interval are handled exactly (see crate docs). `h` must be finite and > 0.
    pub fn advance(&mut self, h: f64) -> Result<(), PlantError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(PlantError::InvalidStep { h });
        }
        let t_end = self.t + h;
        if t_end <= self.t || !t_end.is_finite() {
            return Err(PlantError::InvalidStep { h });
        }
        let backup = (self.t, self.y, self.contact, self.dir, self.supply, self.exhaust, self.pending.clone());
        let mut events = 0usize;
        let r = self.advance_inner(t_end, &mut events);
        if r.is_err() || !self.y.iter().all(|v| v.is_finite()) {
            // Leave the plant unchanged on failure.
            self.t = backup.0;
            self.y = backup.1;
            self.contact = backup.2;
            self.dir = backup.3;
            self.supply = backup.4;
            self.exhaust = backup.5;
            self.pending = backup.6;
            return Err(r.err().unwrap_or(PlantError::NonFinite));
        }
        Ok(())
    }

    fn advance_inner(&mut self, t_end: f64, events: &mut usize) -> Result<(), PlantError> {
        self.apply_due_events();
        while self.t < t_end {
            let tb = self.next_breakpoint().min(t_end);
            self.integrate_segment(tb, events)?;
            self.t = tb;
            self.apply_due_events();
        }
        Ok(())
    }

    /// Integrates the smooth segment [t, tb] (no known switching inside), locating state events.
    fn integrate_segment(&mut self, tb: f64, events: &mut usize) -> Result<(), PlantError> {
        let hmax = self.p.substep;
        while self.t < tb {
            let rem = tb - self.t;
            let n = libm::ceil(rem / hmax - 1e-9);
            // At a time so large that a sub-step is below its resolution, t + rem/n rounds back
            // to t: take the rest of the segment in one step, so the loop always progresses.
            let tn = self.t + rem / n;
            let (t_next, hs) = if n <= 1.0 || tn <= self.t { (tb, rem) } else { (tn, tn - self.t) };
            let y0 = self.y;
            let y1 = self.rk4(self.t, &y0, hs);
            if self.crossed(&y1).is_some() {
                *events += 1;
                if *events > MAX_EVENTS_PER_ADVANCE {
                    return Err(PlantError::TooManyEvents);
                }
                // Bisection on the step length: lo never crossed, hi crossed.
                let (mut lo, mut hi) = (0.0f64, hs);
                let mut yhi = y1;
                let mut it = 0;
                while hi - lo > EVENT_TOLERANCE && it < 100 {
                    let mid = 0.5 * (lo + hi);
                    if mid <= lo || mid >= hi {
                        break;
                    }
                    let ym = self.rk4(self.t, &y0, mid);
                    if self.crossed(&ym).is_some() {
                        hi = mid;
                        yhi = ym;
                    } else {
                        lo = mid;
                    }
                    it += 1;
                }
                let ev = self.crossed(&yhi).unwrap_or(Event::Release);
                let t_ev = if hi >= hs { t_next } else { self.t + hi };
                self.t = if t_ev > tb { tb } else { t_ev };
                self.y = yhi;
                self.transition(ev);
            } else {
                self.t = t_next;
                self.y = y1;
            }
        }
        Ok(())
    }

    /// Which state event (if any) has occurred at state y, given the current contact mode.
    #[inline]
    fn crossed(&self, y: &Y) -> Option<Event> {
        match self.contact {
            Contact::Free => {
                if y[0] < 0.0 {
                    Some(Event::LowerStop)
                } else if y[0] > self.p.stroke {
                    Some(Event::UpperStop)
                } else if self.dir != 0.0 && self.dir * y[1] < 0.0 {
                    Some(Event::Reversal)
                } else {
                    None
                }
            }
            Contact::Lower => {
                (static_force(&self.p, y[0], y[2]) > self.p.static_friction).then_some(Event::Release)
            }
            Contact::Upper => {
                (-static_force(&self.p, y[0], y[2]) > self.p.static_friction).then_some(Event::Release)
            }
            Contact::Stuck => {
                (static_force(&self.p, y[0], y[2]).abs() > self.p.static_friction).then_some(Event::Release)
            }
        }
    }

    fn transition(&mut self, ev: Event) {
        let fs = self.p.static_friction;
        let fric = self.p.friction_enabled();
        match ev {
            Event::LowerStop | Event::UpperStop => {
                let lower = ev == Event::LowerStop;
                self.y[0] = if lower { 0.0 } else { self.p.stroke };
                self.y[1] = 0.0;
                let f = static_force(&self.p, self.y[0], self.y[2]);
                // Inelastic contact; if the force already points away, leave at once.
                if lower && f > fs {
                    self.contact = Contact::Free;
                    self.dir = if fric { 1.0 } else { 0.0 };
                } else if !lower && -f > fs {
                    self.contact = Contact::Free;
                    self.dir = if fric { -1.0 } else { 0.0 };
                } else {
                    self.contact = if lower { Contact::Lower } else { Contact::Upper };
                    self.dir = 0.0;
                }
            }
            Event::Reversal => {
                self.y[1] = 0.0;
                let f = static_force(&self.p, self.y[0], self.y[2]);
                if f.abs() <= fs {
                    self.contact = Contact::Stuck;
                    self.dir = 0.0;
                } else {
                    self.dir = if f > 0.0 { 1.0 } else { -1.0 };
                }
            }
            Event::Release => {
                let f = static_force(&self.p, self.y[0], self.y[2]);
                self.contact = Contact::Free;
                self.y[1] = 0.0;
                self.dir = if fric { if f > 0.0 { 1.0 } else { -1.0 } } else { 0.0 };
            }
        }
    }

    #[inline]
    fn rk4(&self, t: f64, y: &Y, h: f64) -> Y {
        let k1 = self.deriv(t, y);
        let h2 = 0.5 * h;
        let ya = [y[0] + h2 * k1[0], y[1] + h2 * k1[1], y[2] + h2 * k1[2], y[3] + h2 * k1[3]];
        let k2 = self.deriv(t + h2, &ya);
        let yb = [y[0] + h2 * k2[0], y[1] + h2 * k2[1], y[2] + h2 * k2[2], y[3] + h2 * k2[3]];
        let k3 = self.deriv(t + h2, &yb);
        let yc = [y[0] + h * k3[0], y[1] + h * k3[1], y[2] + h * k3[2], y[3] + h * k3[3]];
        let k4 = self.deriv(t + h, &yc);
        let h6 = h / 6.0;
        let mut out = [0.0; 4];
        for i in 0..4 {
            out[i] = y[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out
    }

    /// Net mass flow into the chamber [kg/s] at chamber pressure `pr` and opening fractions.
    #[inline]
    fn flow(&self, pr: f64, us: f64, ue: f64) -> f64 {
        let p = &self.p;
        match p.flow_model {
            FlowModel::Ideal => p.Umax * (us - ue),
            FlowModel::Orifice => {
                let mut m = 0.0;
                if us > 0.0 {
                    m += us * self.orifice(p.supply_capacity, p.PS, pr);
                }
                if ue > 0.0 {
                    m += ue * self.orifice(p.exhaust_capacity, p0_of(p), pr);
                }
                m
            }
        }
    }

    /// Signed orifice flow from a reservoir at `pres` into the chamber at `pr` [kg/s].
    #[inline]
    fn orifice(&self, cap: f64, pres: f64, pr: f64) -> f64 {
        let ps = self.p.PS;
        if pres >= pr {
            if pres <= 0.0 {
                return 0.0;
            }
            let r = if pr > 0.0 { pr / pres } else { 0.0 };
            cap * (pres / ps) * phi(r, self.k.rc, self.k.psi_c, self.k.phi_lam)
        } else {
            let r = if pres > 0.0 { pres / pr } else { 0.0 };
            -cap * (pr / ps) * phi(r, self.k.rc, self.k.psi_c, self.k.phi_lam)
        }
    }

    #[inline]
    fn deriv(&self, t: f64, y: &Y) -> Y {
        let p = &self.p;
        let us = self.supply.fraction(t, p.valve_open_time, p.valve_close_time);
        let ue = self.exhaust.fraction(t, p.valve_open_time, p.valve_close_time);
        let v = volume(p, y[0]);
        let pr = y[2] / v;
        let md = self.flow(pr, us, ue);
        let rt = p.R * p.T0;
        match self.contact {
            Contact::Free => {
                // eq. 2: M·x2' = −fl(x1) + A·x3/(A·x1+V0) − A·P0 − D·x2 (− Coulomb friction).
                let f = -fl(p, y[0]) + p.A * pr - p.A * p.P0 - p.D * y[1] - p.coulomb_friction * self.dir;
                [y[1], f / p.M, rt * md, md]
            }
            _ => [0.0, 0.0, rt * md, md],
        }
    }

    /// Current time [s] (advanced by exactly `h` per [`advance`](Self::advance)).
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Piston position [m].
    pub fn x1(&self) -> f64 {
        self.y[0]
    }
    /// Piston velocity [m/s].
    pub fn x2(&self) -> f64 {
        self.y[1]
    }
    /// Accumulated air x3 = p·V [J].
    pub fn x3(&self) -> f64 {
        self.y[2]
    }
    /// True chamber pressure p = x3/V(x1) [Pa].
    pub fn pressure(&self) -> f64 {
        self.y[2] / volume(&self.p, self.y[0])
    }
    /// Integral of the net mass flow into the chamber since construction [kg] (integrated by the
    /// same RK4 stages as the state; equals Δx3/(R·T0) up to rounding).
    pub fn total_mass_in(&self) -> f64 {
        self.y[3]
    }
    /// Current contact mode.
    pub fn contact(&self) -> Contact {
        self.contact
    }
    /// Opening fractions (supply, exhaust) in [0, 1] at the current time.
    pub fn valve_openings(&self) -> (f64, f64) {
        let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
        (self.supply.fraction(self.t, ot, ct), self.exhaust.fraction(self.t, ot, ct))
    }
    /// Number of valve commands still inside their dead time.
    pub fn pending_commands(&self) -> usize {
        self.pending.len()
    }
    /// Net mass flow into the chamber at the current time [kg/s] (after any valve switch that
    /// takes effect exactly now).
    pub fn mass_flow(&self) -> f64 {
        let (us, ue) = self.valve_openings();
        self.flow(self.pressure(), us, ue)
    }

    fn sensor_index(&self) -> u64 {
        let k = libm::floor(self.t / self.p.sensor_period + 1e-9);
        (k as i64) as u64
    }

    /// Position sensor at time(): x1 + N(0, position_noise²) noise of sample k, then quantised
    /// to a multiple of position_quantum (round to nearest) [m].
    pub fn measured_position(&self) -> f64 {
        let mut x = self.y[0];
        if self.p.position_noise > 0.0 {
            x += self.p.position_noise * gaussian(self.p.seed, self.sensor_index(), 0);
        }
        if self.p.position_quantum > 0.0 {
            x = self.p.position_quantum * libm::round(x / self.p.position_quantum);
        }
        x
    }

    /// Pressure sensor at time(): p + N(0, pressure_noise²) noise of sample k [Pa].
    pub fn measured_pressure(&self) -> f64 {
        let mut pr = self.pressure();
        if self.p.pressure_noise > 0.0 {
            pr += self.p.pressure_noise * gaussian(self.p.seed, self.sensor_index(), 1);
        }
        pr
    }

    /// Snapshot of the complete dynamic state.
    pub fn state(&self) -> PlantState {
        PlantState {
            t: self.t,
            x1: self.y[0],
            x2: self.y[1],
            x3: self.y[2],
            mass_in: self.y[3],
            contact: self.contact as u8,
            slide_dir: self.dir as i32,
            supply_target: self.supply.target,
            supply_frac0: self.supply.frac0,
            supply_t0: self.supply.t0,
            exhaust_target: self.exhaust.target,
            exhaust_frac0: self.exhaust.frac0,
            exhaust_t0: self.exhaust.t0,
            cmd_supply: self.cmd.0,
            cmd_exhaust: self.cmd.1,
            pending: self.pending.clone(),
        }
    }

    /// Restores a snapshot taken by [`state`](Self::state) (possibly from another instance with the
    /// same parameters); the continuation is bit-identical. Inconsistent snapshots are rejected
    /// and leave the plant unchanged.
    pub fn restore(&mut self, s: &PlantState) -> Result<(), PlantError> {
        let bad = |field, reason| Err(PlantError::InvalidState { field, reason });
        let finite = [s.t, s.x1, s.x2, s.x3, s.mass_in, s.supply_frac0, s.supply_t0, s.exhaust_frac0, s.exhaust_t0];
        if !finite.iter().all(|v| v.is_finite()) {
            return bad("state", "non-finite value");
        }
        let contact = match Contact::from_u8(s.contact) {
            Some(c) => c,
            None => return bad("contact", "must be 0..=3"),
        };
        if !(-1..=1).contains(&s.slide_dir) {
            return bad("slide_dir", "must be -1, 0 or 1");
        }
        if !(0.0..=self.p.stroke).contains(&s.x1) {
            return bad("x1", "outside [0, stroke]");
        }
        if volume(&self.p, s.x1) <= 0.0 {
            return bad("x1", "non-positive volume");
        }
        match contact {
            Contact::Lower if s.x1 != 0.0 || s.x2 != 0.0 => return bad("contact", "lower stop needs x1 = 0, x2 = 0"),
            Contact::Upper if s.x1 != self.p.stroke || s.x2 != 0.0 => {
                return bad("contact", "upper stop needs x1 = stroke, x2 = 0")
            }
            Contact::Stuck if s.x2 != 0.0 => return bad("contact", "stuck needs x2 = 0"),
            _ => {}
        }
        if !(0.0..=1.0).contains(&s.supply_frac0) || !(0.0..=1.0).contains(&s.exhaust_frac0) {
            return bad("frac0", "opening fraction outside [0, 1]");
        }
        let mut last = s.t;
        for e in &s.pending {
            if !e.time.is_finite() || e.time <= s.t || e.time < last {
                return bad("pending", "event times must be finite, after t and sorted");
            }
            last = e.time;
        }
        self.t = s.t;
        self.y = [s.x1, s.x2, s.x3, s.mass_in];
        self.contact = contact;
        self.dir = s.slide_dir as f64;
        self.supply = Valve { target: s.supply_target, frac0: s.supply_frac0, t0: s.supply_t0 };
        self.exhaust = Valve { target: s.exhaust_target, frac0: s.exhaust_frac0, t0: s.exhaust_t0 };
        self.cmd = (s.cmd_supply, s.cmd_exhaust);
        self.pending = s.pending.clone();
        Ok(())
    }
}

#[inline]
fn p0_of(p: &Params) -> f64 {
    p.P0
}

// ---------------------------------------------------------------------------------------------
// Counter-based sensor noise
// ---------------------------------------------------------------------------------------------

/// splitmix64 finaliser (Steele, Lea, Flood 2014; the mixing function of `java.util.SplittableRandom`).
#[inline]
pub fn splitmix64_mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The `i`-th output (i = 0, 1, ...) of splitmix64 seeded with `seed`:
/// mix(seed + (i+1)·0x9E3779B97F4A7C15). Random access, so no generator state is needed.
#[inline]
pub fn splitmix64_at(seed: u64, i: u64) -> u64 {
    splitmix64_mix(seed.wrapping_add(i.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
}

/// Standard normal sample for sensor sample `k`, channel `ch` (0 position, 1 pressure): Box-Muller
/// on outputs 4k+2ch and 4k+2ch+1 of splitmix64(seed), with libm's sqrt/log/cos. Depends only on
/// (seed, k, ch).
pub fn gaussian(seed: u64, k: u64, ch: u64) -> f64 {
    let base = k.wrapping_mul(4).wrapping_add(2 * (ch & 1));
    let a = splitmix64_at(seed, base);
    let b = splitmix64_at(seed, base.wrapping_add(1));
    let u1 = ((a >> 11) as f64 + 1.0) * (1.0 / 9_007_199_254_740_992.0); // (0, 1]
    let u2 = (b >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0); // [0, 1)
    libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
}
