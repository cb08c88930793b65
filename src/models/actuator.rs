//! ClutchActuator: binds the `clutch-plant` crate to the FMI layer.
//!
//! Co-Simulation: the valve inputs are handed to the plant at the start of each step, as commands
//! given at the current communication point; the plant applies its dead time and integrates
//! across the step.
//!
//! Model Exchange: the host's solver integrates the plant's states (the plant's Model Exchange
//! facade: the same right-hand side, contact and dead-time code); the valve inputs are handed to
//! the plant in Event Mode, as commands given at the event's time.

use crate::generated::actuator::{BooleanIn, BooleanOut, IntegerIn, IntegerOut, RealIn, RealOut};
use crate::generated::actuator::{CONTINUOUS_STATES, EVENT_INDICATORS};
use crate::layer::{EventUpdate, Log, Model, SaidOnce};
use crate::persist_struct;
use crate::state_bytes::{Persist, Reader, StateError, Writer};
use clutch_plant as cp;

persist_struct!(cp::ValveEvent { time, supply, exhaust });
persist_struct!(cp::PlantState {
    t, t_step, h_next, x1, x2, x3, mass_in, contact, slide_dir, supply_target, supply_frac0, supply_t0, exhaust_target,
    exhaust_frac0, exhaust_t0, cmd_supply, cmd_exhaust, pending,
});

/// Longest communication step [s] (5.6 h): at rest the integrator's steps are
/// `clutch_plant::MAX_STEP` (2 ms), so one call takes at most 1e7 of them (a few seconds).
const MAX_COMMUNICATION_STEP: f64 = 2e4;

#[derive(Clone, Debug)]
pub struct Actuator {
    params: cp::Params,
    /// Integer parameters as set; converted when the plant is built.
    flow_model: i32,
    noise_seed: i32,
    position_start: f64,
    valve_supply: bool,
    valve_exhaust: bool,
    plant: Option<cp::Plant>,
    /// The host has been told that it commanded both valves open (said once per instance; not
    /// part of the serialized FMU state).
    both_open_said: SaidOnce,
}

impl Actuator {
    fn build(&self, start_time: f64) -> Result<cp::Plant, String> {
        let mut p = self.params.clone();
        p.flow_model = cp::FlowModel::from_i32(self.flow_model).ok_or_else(|| format!("flow_model {} is not 0 or 1", self.flow_model))?;
        p.seed = u64::try_from(self.noise_seed).map_err(|_| "noise_seed must not be negative".to_string())?;
        cp::Plant::new(p, cp::Init::AtRest { x1: self.position_start }, start_time)
            .map_err(|e| format!("invalid parameter {}: {}", e.field, e.reason))
    }
}

impl Model for Actuator {
    generated_model_items!(actuator);

    fn new() -> Self {
        crate::layer::with_start_values(Actuator {
            params: cp::Params::default(),
            flow_model: 0,
            noise_seed: 0,
            position_start: 0.0,
            valve_supply: false,
            valve_exhaust: false,
            plant: None,
            both_open_said: SaidOnce::default(),
        })
    }

    crate::settable_fields!(get_real_in, set_real, RealIn, f64 {
        A => params.A, P0 => params.P0, T0 => params.T0, R => params.R, M => params.M, D => params.D,
        Kl => params.Kl, Ll => params.Ll, Ml => params.Ml, V0 => params.V0, Umax => params.Umax,
        PS => params.PS, stroke => params.stroke, valve_delay => params.valve_delay,
        valve_open_time => params.valve_open_time, valve_close_time => params.valve_close_time,
        supply_capacity => params.supply_capacity, exhaust_capacity => params.exhaust_capacity,
        position_start => position_start, coulomb_friction => params.coulomb_friction,
        static_friction => params.static_friction, position_quantum => params.position_quantum,
        position_noise => params.position_noise, pressure_noise => params.pressure_noise,
        sensor_period => params.sensor_period, tolerance => params.tolerance,
    });
    crate::settable_fields!(get_integer_in, set_integer, IntegerIn, i32 {
        flow_model => flow_model, noise_seed => noise_seed,
    });
    crate::settable_fields!(get_boolean_in, set_boolean, BooleanIn, bool {
        valve_supply => valve_supply, valve_exhaust => valve_exhaust,
    });

    fn get_real_out(&self, v: RealOut) -> f64 {
        // Before the plant exists (a failed initialisation), report the start state at rest.
        let Some(pl) = &self.plant else {
            let x3 = cp::x3_at_rest(&self.params, self.position_start);
            let p = x3 / cp::volume(&self.params, self.position_start);
            return match v {
                RealOut::position | RealOut::position_true => self.position_start,
                RealOut::pressure | RealOut::pressure_true => p,
                RealOut::x3 => x3,
                RealOut::velocity | RealOut::mass_flow | RealOut::der_x2 | RealOut::der_x3 => 0.0,
                RealOut::z_lower_stop | RealOut::z_upper_stop | RealOut::z_reversal | RealOut::z_release => 1.0,
            };
        };
        match v {
            RealOut::der_x2 => pl.derivatives()[1],
            RealOut::der_x3 => pl.derivatives()[2],
            RealOut::z_lower_stop => pl.event_indicators()[0],
            RealOut::z_upper_stop => pl.event_indicators()[1],
            RealOut::z_reversal => pl.event_indicators()[2],
            RealOut::z_release => pl.event_indicators()[3],
            RealOut::position => pl.measured_position(),
            RealOut::velocity => pl.x2(),
            RealOut::pressure => pl.measured_pressure(),
            RealOut::x3 => pl.x3(),
            RealOut::mass_flow => pl.mass_flow(),
            RealOut::position_true => pl.x1(),
            RealOut::pressure_true => pl.pressure(),
        }
    }

    fn get_integer_out(&self, v: IntegerOut) -> i32 {
        match v {}
    }

    fn get_boolean_out(&self, v: BooleanOut) -> bool {
        match v {}
    }

    fn update_initial(&mut self, start_time: f64) -> Result<(), String> {
        self.plant = Some(self.build(start_time)?);
        Ok(())
    }

    fn exit_initialization(&mut self, start_time: f64, log: &Log) -> Result<(), String> {
        let plant = self.build(start_time)?;
        log.event(|| {
            format!(
                "plant at rest at x1 = {} m, p = {:.0} Pa, flow model {:?}",
                plant.x1(),
                plant.pressure(),
                plant.params().flow_model
            )
        });
        self.plant = Some(plant);
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, log: &Log) -> Result<(), String> {
        // Bounded work: refuse a step that could take hours.
        if h > MAX_COMMUNICATION_STEP {
            return Err(format!("a step of {h:e} s is longer than {MAX_COMMUNICATION_STEP:e} s, the most the plant integrates per step"));
        }
        self.apply_valves(log)?;
        self.plant_mut()?.advance(h).map_err(|e| e.to_string())
    }

    fn set_time(&mut self, t: f64) -> Result<(), String> {
        self.plant_mut()?.set_time(t).map_err(|e| e.to_string())
    }

    fn continuous_states(&self, x: &mut [f64]) -> Result<(), String> {
        x.copy_from_slice(&self.plant()?.continuous_states());
        Ok(())
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), String> {
        let x: [f64; cp::CONTINUOUS_STATES] = x.try_into().map_err(|_| "the state vector has the wrong length")?;
        self.plant_mut()?.set_continuous_states(x).map_err(|e| e.to_string())
    }

    fn derivatives(&self, dx: &mut [f64]) -> Result<(), String> {
        dx.copy_from_slice(&self.plant()?.derivatives());
        Ok(())
    }

    fn event_indicators(&self, z: &mut [f64]) -> Result<(), String> {
        z.copy_from_slice(&self.plant()?.event_indicators());
        Ok(())
    }

    fn nominals(&self, x: &mut [f64]) -> Result<(), String> {
        // Known from the parameters, before the plant is built.
        let plant = match &self.plant {
            Some(p) => p.clone(),
            None => self.build(0.0)?,
        };
        x.copy_from_slice(&plant.state_nominals());
        Ok(())
    }

    fn update_discrete_states(&mut self, log: &Log) -> Result<EventUpdate, String> {
        let before = self.plant()?.contact();
        self.apply_valves(log)?;
        let plant = self.plant_mut()?;
        let u = plant.update_discrete_states().map_err(|e| e.to_string())?;
        if plant.contact() != before {
            log.event(|| format!("t = {}: contact {:?} -> {:?} at x1 = {} m", plant.time(), before, plant.contact(), plant.x1()));
        }
        Ok(EventUpdate { states_changed: u.states_changed, next_time_event: u.next_time_event })
    }

    fn save(&self, w: &mut Writer) {
        self.plant.as_ref().map(cp::Plant::state).put(w);
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), StateError> {
        let Some(state) = Option::<cp::PlantState>::get(r)? else {
            self.plant = None;
            return Ok(());
        };
        let t = state.t;
        // Rebuild from the (already restored) parameters, then overwrite the dynamics.
        let mut plant = self.build(t).map_err(StateError)?;
        plant.restore(&state).map_err(|e| StateError(format!("serialized plant state rejected: {e}")))?;
        self.plant = Some(plant);
        Ok(())
    }
}

impl Actuator {
    /// The valve inputs to the plant. Both open at once is no command the controller gives
    /// (its valve driver never opens both); the plant takes it as it physically is, supply and
    /// exhaust flowing together, and says so once.
    fn apply_valves(&mut self, log: &Log) -> Result<(), String> {
        let (supply, exhaust) = (self.valve_supply, self.valve_exhaust);
        let t = self.plant()?.time();
        log.event_once(&mut self.both_open_said, supply && exhaust, || {
            format!(
                "t = {t} s: valve_supply and valve_exhaust are both commanded open; the plant takes both flows \
                 at once (a controller opens at most one; said once)"
            )
        });
        self.plant_mut()?.set_valves(supply, exhaust);
        Ok(())
    }

    fn plant(&self) -> Result<&cp::Plant, String> {
        self.plant.as_ref().ok_or_else(|| "the plant was not initialised".into())
    }
    fn plant_mut(&mut self) -> Result<&mut cp::Plant, String> {
        self.plant.as_mut().ok_or_else(|| "the plant was not initialised".into())
    }
}

// The XML's state and indicator vectors are the plant's (checked element by element below).
const _: () = assert!(CONTINUOUS_STATES.len() == cp::CONTINUOUS_STATES && EVENT_INDICATORS.len() == cp::EVENT_INDICATORS);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generated::actuator::Real;

    /// The XML orders the state vector x1, x2, x3 as the plant does, with x1' = x2, and the
    /// indicators as the plant's event_indicators.
    #[test]
    fn xml_vectors_are_the_plant_vectors() {
        assert_eq!(CONTINUOUS_STATES, &[Real::position_true, Real::velocity, Real::x3]);
        assert_eq!(crate::generated::actuator::STATE_DERIVATIVES, &[Real::velocity, Real::der_x2, Real::der_x3]);
        assert_eq!(EVENT_INDICATORS, &[Real::z_lower_stop, Real::z_upper_stop, Real::z_reversal, Real::z_release]);
    }

    /// The XML's start values are the plant crate's documented defaults.
    #[test]
    fn xml_start_values_are_the_plant_crate_defaults() {
        let m = Actuator::new();
        let plant = m.build(0.0).unwrap();
        assert_eq!(plant.params(), &cp::Params::default());
        assert_eq!(plant.x1(), 0.01);
    }
}
