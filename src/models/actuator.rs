//! ClutchActuator: binds the `clutch-plant` crate to the FMI layer.
//!
//! The valve inputs are handed to the plant at the start of each step, as commands given at the
//! current communication point; the plant applies its dead time and integrates across the step.

use crate::generated::actuator::{Boolean, BooleanIn, Integer, IntegerIn, Real, RealIn, GUID, LOG_CATEGORIES, MODEL_IDENTIFIER};
use crate::layer::{Log, Model};
use crate::persist_struct;
use crate::state_bytes::{Persist, Reader, StateError, Writer};
use clutch_plant as cp;

persist_struct!(cp::ValveEvent { time, supply, exhaust });
persist_struct!(cp::PlantState {
    t, x1, x2, x3, mass_in, contact, slide_dir, supply_target, supply_frac0, supply_t0, exhaust_target,
    exhaust_frac0, exhaust_t0, cmd_supply, cmd_exhaust, pending,
});

/// Most integrator sub-steps one communication step may take (1e9: ~6 h of plant time at 20 us).
const MAX_SUBSTEPS_PER_STEP: f64 = 1e9;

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
    type Real = Real;
    type Integer = Integer;
    type Boolean = Boolean;
    const MODEL_IDENTIFIER: &'static str = MODEL_IDENTIFIER;
    const GUID: &'static str = GUID;
    const LOG_CATEGORIES: &'static [&'static str] = LOG_CATEGORIES;

    fn new() -> Self {
        crate::layer::with_start_values(Actuator {
            params: cp::Params::default(),
            flow_model: 0,
            noise_seed: 0,
            position_start: 0.0,
            valve_supply: false,
            valve_exhaust: false,
            plant: None,
        })
    }

    fn get_real(&self, v: Real) -> f64 {
        let p = &self.params;
        // Before the plant exists (a failed initialisation), report the start state at rest.
        let rest = || {
            let x3 = cp::x3_at_rest(p, self.position_start);
            (self.position_start, x3, x3 / cp::volume(p, self.position_start))
        };
        match v {
            Real::position => self.plant.as_ref().map_or(rest().0, |pl| pl.measured_position()),
            Real::velocity => self.plant.as_ref().map_or(0.0, |pl| pl.x2()),
            Real::pressure => self.plant.as_ref().map_or(rest().2, |pl| pl.measured_pressure()),
            Real::x3 => self.plant.as_ref().map_or(rest().1, |pl| pl.x3()),
            Real::mass_flow => self.plant.as_ref().map_or(0.0, |pl| pl.mass_flow()),
            Real::position_true => self.plant.as_ref().map_or(rest().0, |pl| pl.x1()),
            Real::pressure_true => self.plant.as_ref().map_or(rest().2, |pl| pl.pressure()),
            Real::A => p.A,
            Real::P0 => p.P0,
            Real::T0 => p.T0,
            Real::R => p.R,
            Real::M => p.M,
            Real::D => p.D,
            Real::Kl => p.Kl,
            Real::Ll => p.Ll,
            Real::Ml => p.Ml,
            Real::V0 => p.V0,
            Real::Umax => p.Umax,
            Real::PS => p.PS,
            Real::stroke => p.stroke,
            Real::valve_delay => p.valve_delay,
            Real::valve_open_time => p.valve_open_time,
            Real::valve_close_time => p.valve_close_time,
            Real::supply_capacity => p.supply_capacity,
            Real::exhaust_capacity => p.exhaust_capacity,
            Real::position_start => self.position_start,
            Real::coulomb_friction => p.coulomb_friction,
            Real::static_friction => p.static_friction,
            Real::position_quantum => p.position_quantum,
            Real::position_noise => p.position_noise,
            Real::pressure_noise => p.pressure_noise,
            Real::sensor_period => p.sensor_period,
            Real::substep => p.substep,
        }
    }

    fn set_real(&mut self, v: RealIn, x: f64) {
        let p = &mut self.params;
        let field = match v {
            RealIn::A => &mut p.A,
            RealIn::P0 => &mut p.P0,
            RealIn::T0 => &mut p.T0,
            RealIn::R => &mut p.R,
            RealIn::M => &mut p.M,
            RealIn::D => &mut p.D,
            RealIn::Kl => &mut p.Kl,
            RealIn::Ll => &mut p.Ll,
            RealIn::Ml => &mut p.Ml,
            RealIn::V0 => &mut p.V0,
            RealIn::Umax => &mut p.Umax,
            RealIn::PS => &mut p.PS,
            RealIn::stroke => &mut p.stroke,
            RealIn::valve_delay => &mut p.valve_delay,
            RealIn::valve_open_time => &mut p.valve_open_time,
            RealIn::valve_close_time => &mut p.valve_close_time,
            RealIn::supply_capacity => &mut p.supply_capacity,
            RealIn::exhaust_capacity => &mut p.exhaust_capacity,
            RealIn::position_start => &mut self.position_start,
            RealIn::coulomb_friction => &mut p.coulomb_friction,
            RealIn::static_friction => &mut p.static_friction,
            RealIn::position_quantum => &mut p.position_quantum,
            RealIn::position_noise => &mut p.position_noise,
            RealIn::pressure_noise => &mut p.pressure_noise,
            RealIn::sensor_period => &mut p.sensor_period,
            RealIn::substep => &mut p.substep,
        };
        *field = x;
    }

    fn get_integer(&self, v: Integer) -> i32 {
        match v {
            Integer::flow_model => self.flow_model,
            Integer::noise_seed => self.noise_seed,
        }
    }

    fn set_integer(&mut self, v: IntegerIn, x: i32) {
        match v {
            IntegerIn::flow_model => self.flow_model = x,
            IntegerIn::noise_seed => self.noise_seed = x,
        }
    }

    fn get_boolean(&self, v: Boolean) -> bool {
        match v {
            Boolean::valve_supply => self.valve_supply,
            Boolean::valve_exhaust => self.valve_exhaust,
        }
    }

    fn set_boolean(&mut self, v: BooleanIn, x: bool) {
        match v {
            BooleanIn::valve_supply => self.valve_supply = x,
            BooleanIn::valve_exhaust => self.valve_exhaust = x,
        }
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

    fn do_step(&mut self, _t: f64, h: f64, _log: &Log) -> Result<(), String> {
        let plant = self.plant.as_mut().ok_or("the plant was not initialised")?;
        // Bounded work: the integrator takes h/substep RK4 steps; refuse a step that would take hours.
        let substep = plant.params().substep;
        let substeps = h / substep;
        if substeps > MAX_SUBSTEPS_PER_STEP {
            return Err(format!("a step of {h} s is {substeps:e} integrator sub-steps; at most {MAX_SUBSTEPS_PER_STEP:e} per step"));
        }
        let end = plant.time() + h;
        if end + substep == end {
            return Err(format!("at t = {end:e} s the time resolution is coarser than the {substep} s integrator sub-step"));
        }
        plant.set_valves(self.valve_supply, self.valve_exhaust);
        plant.advance(h).map_err(|e| e.to_string())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The XML's start values are the plant crate's documented defaults.
    #[test]
    fn xml_start_values_are_the_plant_crate_defaults() {
        let m = Actuator::new();
        let plant = m.build(0.0).unwrap();
        assert_eq!(plant.params(), &cp::Params::default());
        assert_eq!(plant.x1(), 0.01);
    }
}
