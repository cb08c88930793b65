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
//! The Dormand-Prince 5(4) pair with error control ([`Params::tolerance`], default 1e-9) and
//! Shampine's dense output, on its own step grid: communication points are served from the dense
//! output, so the plant state at a given time does not depend on the communication steps that led
//! there, to the last bit (inputs changing only at common points). Known switching instants
//! (valve commands becoming effective after the dead time, ends of opening/closing ramps) end
//! steps exactly. State events (reaching an end stop, velocity reversal under Coulomb friction,
//! the net force reversing at a stop or exceeding stiction) are located by bisection on the dense
//! output to [`EVENT_TOLERANCE`] and the step is taken again to the event; the integration
//! restarts in the new contact mode. A held piston with shut valves costs nothing until the next
//! switching instant. Measured (test `convergence_against_tight_references`, sequence
//! `sequence::reference_with_stops`): max |Δx1| 9.5e-12 m (orifice) and 1.1e-11 m (ideal)
//! against tolerance 1e-12 and against the fixed-step RK4 at 10 µs; the requirement is 1e-7 m.
//! The former integrator, fixed-step RK4, is kept as [`Plant::advance_reference_rk4`] for tests
//! and benchmarks. Design and reasons: docs/design/plant-integrator.md.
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

mod contact;
mod dead_time;
mod flow;
mod integrator;
mod model_exchange;
mod params;
mod piston;
mod reference_rk4;
mod sensors;
pub mod sequence;
mod snapshot;

pub use contact::Contact;
use contact::Event;
pub use dead_time::ValveEvent;
use dead_time::{Pending, Valve};
pub use dead_time::PENDING_CAPACITY;
use flow::{psi, Consts};
pub use flow::{critical_ratio, orifice_flow_factor, GAMMA, LAMINAR_RATIO};
pub use integrator::{EVENT_TOLERANCE, MAX_STEP};
pub use model_exchange::{EventUpdate, CONTINUOUS_STATES, EVENT_INDICATORS};
use params::perr;
pub use params::{FlowModel, ParamError, Params};
pub use piston::{fl, static_force, volume, x3_at_rest};
pub use sensors::{gaussian, splitmix64_at, splitmix64_mix};
pub use snapshot::PlantState;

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
    /// More valve commands were given within one dead time than the queue holds.
    TooManyPendingCommands,
    /// The dynamics needed integrator steps below 1 us on average (extreme parameters).
    TooManySteps,
}

impl fmt::Display for PlantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlantError::InvalidStep { h } => write!(f, "invalid step length {h:e} s (must be finite and > 0)"),
            PlantError::InvalidState { field, reason } => write!(f, "invalid plant state `{field}`: {reason}"),
            PlantError::NonFinite => write!(f, "plant state became non-finite"),
            PlantError::TooManyEvents => write!(f, "too many events in one step"),
            PlantError::TooManySteps => write!(
                f,
                "the integrator needed steps shorter than 1 us on average: the dynamics are too fast for these parameters"
            ),
            PlantError::TooManyPendingCommands => write!(
                f,
                "more than {PENDING_CAPACITY} valve command changes within one valve_delay (take longer communication steps or change the valves less often)"
            ),
        }
    }
}

impl std::error::Error for PlantError {}

/// The clutch actuator plant. See the crate documentation for the model.
#[derive(Clone, Debug)]
pub struct Plant {
    p: Params,
    k: Consts,
    /// Public time: the start time plus the sum of the steps asked for [s].
    t: f64,
    /// The public time on the integrator's clock (see [`integrator::quantize`]): outputs are
    /// evaluated, and commands given, here.
    tq: f64,
    /// The state at `tq`, [x1, x2, x3, mass_in].
    out: Y,
    /// The integrator's committed point: its own steps start from here (`ts <= tq`).
    ts: f64,
    /// The state at `ts`, [x1, x2, x3, mass_in].
    y: Y,
    /// Contact mode and sliding direction from `ts` on (also at `tq`: a mode changes only at
    /// the end of a step).
    contact: Contact,
    dir: f64,
    /// Valve states at `ts` (also at `tq`, except a command that takes effect exactly at `tq`).
    supply: Valve,
    exhaust: Valve,
    cmd: (bool, bool),
    pending: Pending,
    /// A command did not fit in `pending`: the next advance fails.
    overflow: bool,
    /// The error control's proposal for the next step's length [s].
    h_next: f64,
    /// The step from `ts` that the integrator has taken but not passed yet (it covers `tq`).
    step: Option<integrator::Step>,
    /// The right-hand side at (`ts`, `y`), when known from the last step's final stage.
    k1: Option<Y>,
}

type Y = [f64; 4];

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
        let tq = integrator::quantize(t0);
        let y = [x1, x2, x3, 0.0];
        let mut plant = Plant {
            p: params,
            k,
            t: t0,
            tq,
            out: y,
            ts: tq,
            y,
            contact: Contact::Free,
            dir: 0.0,
            supply: closed,
            exhaust: closed,
            cmd: (false, false),
            pending: Pending::new(),
            overflow: false,
            h_next: integrator::FIRST_STEP,
            step: None,
            k1: None,
        };
        plant.classify_initial();
        Ok(plant)
    }

    /// The plant's (true) parameters.
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// Current time [s] (advanced by exactly `h` per [`advance`](Self::advance)).
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Piston position [m].
    pub fn x1(&self) -> f64 {
        self.out[0]
    }
    /// Piston velocity [m/s].
    pub fn x2(&self) -> f64 {
        self.out[1]
    }
    /// Accumulated air x3 = p·V [J].
    pub fn x3(&self) -> f64 {
        self.out[2]
    }
    /// True chamber pressure p = x3/V(x1) [Pa].
    pub fn pressure(&self) -> f64 {
        self.out[2] / volume(&self.p, self.out[0])
    }
    /// Integral of the net mass flow into the chamber since construction [kg] (integrated by the
    /// same Runge-Kutta stages as the state; equals Δx3/(R·T0) up to rounding).
    pub fn total_mass_in(&self) -> f64 {
        self.out[3]
    }
    /// Current contact mode.
    pub fn contact(&self) -> Contact {
        self.contact
    }
}
