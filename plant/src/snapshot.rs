//! The complete dynamic state as plain data, and its restore with consistency checks.

use crate::{volume, Contact, Pending, Plant, PlantError, Valve, ValveEvent};

/// Everything needed to continue a simulation bit-identically (plain pub fields; the FMI layer
/// serialises them field by field). `pending` is the queue of valve commands still inside their
/// dead time, sorted by time. The state (x1 ... mass_in, contact, slide_dir, valves) is the
/// integrator's committed point at `t_step`, not the public state at `t`: the public state is
/// the integrator's step from there, taken again on restore (a pure function of this data).
#[derive(Clone, Debug, PartialEq)]
pub struct PlantState {
    /// Public time [s].
    pub t: f64,
    /// The integrator's committed time [s], at most `t` on the integrator's clock.
    pub t_step: f64,
    /// The error control's proposal for the next step [s].
    pub h_next: f64,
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

impl Plant {
    /// Snapshot of the complete dynamic state.
    pub fn state(&self) -> PlantState {
        PlantState {
            t: self.t,
            t_step: self.ts,
            h_next: self.h_next,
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
            pending: self.pending.iter().collect(),
        }
    }

    /// Restores a snapshot taken by [`state`](Self::state) (possibly from another instance with the
    /// same parameters); the continuation is bit-identical. Inconsistent snapshots are rejected
    /// and leave the plant unchanged.
    pub fn restore(&mut self, s: &PlantState) -> Result<(), PlantError> {
        let bad = |field, reason| Err(PlantError::InvalidState { field, reason });
        let finite = [s.t, s.t_step, s.h_next, s.x1, s.x2, s.x3, s.mass_in, s.supply_frac0, s.supply_t0, s.exhaust_frac0, s.exhaust_t0];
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
        let tq = crate::integrator::quantize(s.t);
        if s.t_step > tq {
            return bad("t_step", "after t");
        }
        if s.h_next <= 0.0 {
            return bad("h_next", "must be > 0");
        }
        // The committed point is the start of the integrator's step that covers t, so at most
        // one step before it, unless the piston is held with shut valves (a hold lasts until
        // the next command). This keeps a restore's own integration to one step.
        let valves_shut = |target: bool, frac0: f64, t0: f64, close_time: f64| {
            !target && (close_time <= 0.0 || frac0 - (s.t_step - t0) / close_time <= 0.0)
        };
        let held = contact != Contact::Free
            && valves_shut(s.supply_target, s.supply_frac0, s.supply_t0, self.p.valve_close_time)
            && valves_shut(s.exhaust_target, s.exhaust_frac0, s.exhaust_t0, self.p.valve_close_time);
        if tq - s.t_step > crate::integrator::longest_step(s.t_step) && !held {
            return bad("t_step", "more than one integrator step before t");
        }
        let mut last = s.t_step;
        for e in &s.pending {
            if !e.time.is_finite() || e.time <= s.t_step || e.time < last {
                return bad("pending", "event times must be finite, after t_step and sorted");
            }
            last = e.time;
        }
        let Some(pending) = Pending::from_slice(&s.pending) else {
            return bad("pending", "more commands than the queue holds");
        };
        let before = self.clone();
        self.t = s.t;
        self.tq = tq;
        self.ts = s.t_step;
        self.h_next = s.h_next;
        self.step = None;
        self.k1 = None;
        self.overflow = false;
        self.y = [s.x1, s.x2, s.x3, s.mass_in];
        self.contact = contact;
        self.dir = s.slide_dir as f64;
        self.supply = Valve { target: s.supply_target, frac0: s.supply_frac0, t0: s.supply_t0 };
        self.exhaust = Valve { target: s.exhaust_target, frac0: s.exhaust_frac0, t0: s.exhaust_t0 };
        self.cmd = (s.cmd_supply, s.cmd_exhaust);
        self.pending = pending;
        // The public state: the committed point's step, taken again.
        if let Err(e) = self.integrate_to(tq).and_then(|()| {
            if self.out.iter().all(|v| v.is_finite()) {
                Ok(())
            } else {
                Err(PlantError::NonFinite)
            }
        }) {
            *self = before;
            return Err(e);
        }
        Ok(())
    }
}
