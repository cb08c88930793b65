//! The plant for a host's own solver (FMI Model Exchange): the host owns the time and the
//! continuous state x = (x1, x2, x3) and integrates x' = f(t, x) itself; the plant gives f, the
//! event indicators and the next time event, and takes its discrete changes at events.
//!
//! Nothing here is new physics: the derivatives are the integrator's right-hand side
//! ([`Plant::deriv`](crate::Plant)), the contact events are its `crossed` and `transition`, the
//! valve dead time is its queue of pending commands, and the sensors read the same state. What
//! the integrator does inside [`Plant::advance`](crate::Plant::advance) (stop at a switching
//! instant, locate a state event, apply the transition) the host does here through events:
//! - time events: a pending valve command becoming effective (dead time), the end of a valve
//!   ramp (a kink of the opening), and, with sensor noise on, each sensor sample (the noise is
//!   drawn per sample, so the measured outputs jump there);
//! - state events: the [`EVENT_INDICATORS`] functions below change sign where `crossed` fires;
//! - at an event, [`Plant::update_discrete_states`] applies the valve commands due and the
//!   contact transitions (which reset x1 and x2 at an end stop or a velocity reversal).
//!
//! The mass integral ([`Plant::total_mass_in`]) is not one of the host's states; it is not
//! integrated here.

use crate::integrator::quantize;
use crate::{static_force, Contact, Event, Plant, PlantError};

/// Number of continuous states: x1 [m], x2 [m/s], x3 [J].
pub const CONTINUOUS_STATES: usize = 3;

/// Number of event indicators, in this order: lower stop, upper stop, velocity reversal under
/// Coulomb friction, release from a stop or from stiction. An indicator that cannot fire in the
/// current contact mode is 1.
pub const EVENT_INDICATORS: usize = 4;

/// A time event this close after the host's time counts as reached: hosts step to the time they
/// were given up to their own rounding (fmpy takes times within 1e-9 relative as equal).
fn reached(event: f64, t: f64) -> bool {
    event <= t + 1e-9 * (1.0 + t.abs())
}

/// Contact transitions at one event instant beyond this many mean chattering: an error.
const MAX_TRANSITIONS_PER_EVENT: usize = 8;

/// What an event update did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventUpdate {
    /// A contact transition reset the continuous state (the host must read it again).
    pub states_changed: bool,
    /// The next time event, if any is known.
    pub next_time_event: Option<f64>,
}

impl Plant {
    /// The continuous state (x1, x2, x3) at [`time`](Self::time).
    pub fn continuous_states(&self) -> [f64; CONTINUOUS_STATES] {
        [self.out[0], self.out[1], self.out[2]]
    }

    /// Nominal magnitudes of the states, for the host's error control: the scales of the
    /// integrator's own error norm (the stroke, the velocity that crosses it in 10 ms, the air of
    /// a chamber at supply pressure at the end of the stroke).
    pub fn state_nominals(&self) -> [f64; CONTINUOUS_STATES] {
        let p = &self.p;
        [p.stroke, p.stroke * 100.0, p.PS * crate::volume(p, p.stroke)]
    }

    /// Sets the time [s] at which the next derivatives, indicators and outputs are evaluated.
    /// The discrete state (valves, contact mode) changes only in [`update_discrete_states`](Self::update_discrete_states).
    pub fn set_time(&mut self, t: f64) -> Result<(), PlantError> {
        if !t.is_finite() {
            return Err(PlantError::InvalidState { field: "time", reason: "not finite" });
        }
        self.t = t;
        self.tq = quantize(t);
        self.ts = self.tq;
        self.forget_step();
        Ok(())
    }

    /// Sets the continuous state (x1, x2, x3). Any finite value is taken: a solver may step
    /// slightly past an end stop before the event indicator stops it.
    pub fn set_continuous_states(&mut self, x: [f64; CONTINUOUS_STATES]) -> Result<(), PlantError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(PlantError::InvalidState { field: "x", reason: "not finite" });
        }
        self.y[..CONTINUOUS_STATES].copy_from_slice(&x);
        self.out = self.y;
        self.forget_step();
        Ok(())
    }

    /// The derivatives (x1', x2', x3') at the current time and state: the integrator's
    /// right-hand side, in the current contact mode and valve state.
    pub fn derivatives(&self) -> [f64; CONTINUOUS_STATES] {
        let d = self.deriv(self.t, &self.out);
        [d[0], d[1], d[2]]
    }

    /// The event indicators (see [`EVENT_INDICATORS`]): each is negative exactly where the
    /// integrator's `crossed` reports its event in the current contact mode.
    pub fn event_indicators(&self) -> [f64; EVENT_INDICATORS] {
        let [x1, x2, x3, _] = self.out;
        let fs = self.p.static_friction;
        let off = 1.0;
        match self.contact {
            Contact::Free => [x1, self.p.stroke - x1, if self.dir != 0.0 { self.dir * x2 } else { off }, off],
            Contact::Lower => [off, off, off, fs - static_force(&self.p, x1, x3)],
            Contact::Upper => [off, off, off, fs + static_force(&self.p, x1, x3)],
            Contact::Stuck => [off, off, off, fs - static_force(&self.p, x1, x3).abs()],
        }
    }

    /// Event Mode: applies the valve commands whose dead time has passed and the contact
    /// transitions the state calls for, as the integrator does at a step's end. Valve commands
    /// are given before, with [`set_valves`](Self::set_valves) at the event's time.
    pub fn update_discrete_states(&mut self) -> Result<EventUpdate, PlantError> {
        if self.overflow {
            return Err(PlantError::TooManyPendingCommands);
        }
        let t = self.t;
        self.apply_due_events_until(|e| reached(e, t));
        let mut states_changed = false;
        let mut n = 0;
        while let Some(ev) = self.crossed_at_event() {
            n += 1;
            if n > MAX_TRANSITIONS_PER_EVENT {
                return Err(PlantError::TooManyEvents);
            }
            self.transition(ev);
            states_changed = true;
        }
        self.out = self.y;
        self.forget_step();
        Ok(EventUpdate { states_changed, next_time_event: self.next_time_event() })
    }

    /// The next time event after the current time (as of the last event update): a pending valve
    /// command, the end of a valve ramp, or (with sensor noise on) the next sensor sample. Only
    /// times the host has not reached yet count (see `reached`), so a host is never sent to now.
    pub fn next_time_event(&self) -> Option<f64> {
        let t = self.t;
        let p = &self.p;
        let ahead = |te: f64| !reached(te, t);
        let mut candidates = [f64::INFINITY; 4];
        if let Some(e) = self.pending.iter().find(|e| ahead(e.time)) {
            candidates[0] = e.time;
        }
        for (i, v) in [&self.supply, &self.exhaust].into_iter().enumerate() {
            let end = v.ramp_end(p.valve_open_time, p.valve_close_time);
            if ahead(end) {
                candidates[1 + i] = end;
            }
        }
        if (p.position_noise > 0.0 || p.pressure_noise > 0.0) && p.sensor_period > 0.0 {
            let k = self.sensor_index() as f64;
            let next = [k + 1.0, k + 2.0].map(|j| j * p.sensor_period).into_iter().find(|&s| ahead(s));
            candidates[3] = next.unwrap_or(f64::INFINITY);
        }
        let te = candidates.into_iter().fold(f64::INFINITY, f64::min);
        te.is_finite().then_some(te)
    }

    /// The contact event at the current state, if any: the integrator's `crossed`, and also an
    /// indicator exactly zero with the state moving on across it. A root finder such as CVode's
    /// ends on the root itself, often to the last bit (x1 = stroke exactly), where `crossed`,
    /// which sees the integrator's steps cross, sees nothing yet.
    fn crossed_at_event(&self) -> Option<Event> {
        if let Some(ev) = self.crossed(&self.y) {
            return Some(ev);
        }
        let [x1, x2, x3, _] = self.y;
        let d = self.deriv(self.t, &self.y);
        let f = static_force(&self.p, x1, x3);
        let fs = self.p.static_friction;
        // While held, x1 is fixed and the net force changes with the air alone: f' = A·x3'/V.
        match self.contact {
            Contact::Free if x1 == 0.0 && x2 < 0.0 => Some(Event::LowerStop),
            Contact::Free if x1 == self.p.stroke && x2 > 0.0 => Some(Event::UpperStop),
            Contact::Free => (self.dir != 0.0 && self.dir * x2 == 0.0 && self.dir * d[1] < 0.0).then_some(Event::Reversal),
            Contact::Lower => (f == fs && d[2] > 0.0).then_some(Event::Release),
            Contact::Upper => (-f == fs && d[2] < 0.0).then_some(Event::Release),
            Contact::Stuck => (f.abs() == fs && f * d[2] > 0.0).then_some(Event::Release),
        }
    }

    /// The integrator's step from the committed point no longer applies.
    fn forget_step(&mut self) {
        self.step = None;
        self.k1 = None;
    }
}

#[cfg(test)]
mod tests {
    use crate::sequence::{record_bang_bang, reference_with_stops};
    use crate::{Init, Params, Plant};

    /// A host's loop in miniature: classical RK4 at 10 us between the events the plant
    /// announces (valve commands every 1 ms as the CS run takes them, time events, state events
    /// located by bisection on the indicators), against the plant's own integrator on the same
    /// valve pattern. Full moves into both end stops, so every contact event is exercised.
    #[test]
    fn model_exchange_follows_the_integrator() {
        // The orifice law vents towards x1 = 0 only asymptotically; the ideal law hits the stop.
        // Measured: 9.5e-12 m and 1.1e-11 m, 2.1e-4 Pa (RK4 at 10 us against the 1e-9 tolerance).
        let (dx1, dp, contacts) = follow(Params::default());
        assert!(contacts.contains(&2), "upper stop reached: {contacts:?}");
        assert!(dx1 < 1e-10 && dp < 1e-2, "orifice: max |dx1| = {dx1:e} m, max |dp| = {dp:e} Pa");
        let (dx1, dp, contacts) = follow(Params::ideal());
        assert!(contacts.contains(&1) && contacts.contains(&2), "both end stops reached: {contacts:?}");
        assert!(dx1 < 1e-10 && dp < 1e-2, "ideal: max |dx1| = {dx1:e} m, max |dp| = {dp:e} Pa");
    }

    /// Max |x1 ME - x1 CS| [m], max |p ME - p CS| [Pa] over the sequence, and the contact modes met.
    fn follow(params: Params) -> (f64, f64, std::collections::BTreeSet<u8>) {
        let dt = 1e-3;
        let pat = record_bang_bang(&params, 0.006, dt, 3.0, 0.2e-3, reference_with_stops).unwrap();
        let mut cs = Plant::new(params.clone(), Init::AtRest { x1: 0.006 }, 0.0).unwrap();
        let mut me = Plant::new(params, Init::AtRest { x1: 0.006 }, 0.0).unwrap();
        let (mut max_dx1, mut max_dp) = (0.0f64, 0.0f64);
        let mut contacts = std::collections::BTreeSet::new();
        for (k, &(s, e)) in pat.iter().enumerate() {
            let t0 = k as f64 * dt;
            let t1 = (k + 1) as f64 * dt;
            cs.set_valves(s, e);
            cs.advance(dt).unwrap();
            me.set_time(t0).unwrap();
            me.set_valves(s, e);
            let mut next = me.update_discrete_states().unwrap().next_time_event;
            let mut t = t0;
            while t < t1 {
                let t_end = next.map_or(t1, |te| te.min(t1));
                let h = 1e-5f64.min(t_end - t);
                let x0 = me.continuous_states();
                let z0 = me.event_indicators();
                let x1 = rk4(&mut me, t, x0, h);
                me.set_time(t + h).unwrap();
                me.set_continuous_states(x1).unwrap();
                let crossed = me.event_indicators().iter().zip(&z0).any(|(z, z0)| *z < 0.0 && *z0 >= 0.0);
                if crossed {
                    // Bisection on the step for the first indicator crossing.
                    let (mut lo, mut hi) = (0.0, h);
                    while hi - lo > 1e-13 {
                        let mid = 0.5 * (lo + hi);
                        me.set_time(t).unwrap();
                        me.set_continuous_states(x0).unwrap();
                        let xm = rk4(&mut me, t, x0, mid);
                        me.set_time(t + mid).unwrap();
                        me.set_continuous_states(xm).unwrap();
                        if me.event_indicators().iter().zip(&z0).any(|(z, z0)| *z < 0.0 && *z0 >= 0.0) {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    me.set_time(t).unwrap();
                    me.set_continuous_states(x0).unwrap();
                    let xh = rk4(&mut me, t, x0, hi);
                    me.set_time(t + hi).unwrap();
                    me.set_continuous_states(xh).unwrap();
                    t += hi;
                } else {
                    t += h;
                }
                if crossed || next.is_some_and(|te| te <= t + 1e-12) {
                    next = me.update_discrete_states().unwrap().next_time_event;
                    contacts.insert(me.contact() as u8);
                }
            }
            me.set_time(t1).unwrap();
            max_dx1 = max_dx1.max((me.x1() - cs.x1()).abs());
            max_dp = max_dp.max((me.pressure() - cs.pressure()).abs());
        }
        eprintln!("max |dx1| = {max_dx1:e} m, max |dp| = {max_dp:e} Pa, contact modes {contacts:?}");
        (max_dx1, max_dp, contacts)
    }

    fn rk4(p: &mut Plant, t: f64, x: [f64; 3], h: f64) -> [f64; 3] {
        let mut f = |tt: f64, xx: [f64; 3]| {
            p.set_time(tt).unwrap();
            p.set_continuous_states(xx).unwrap();
            p.derivatives()
        };
        let add = |a: [f64; 3], b: [f64; 3], c: f64| [a[0] + c * b[0], a[1] + c * b[1], a[2] + c * b[2]];
        let k1 = f(t, x);
        let k2 = f(t + h / 2.0, add(x, k1, h / 2.0));
        let k3 = f(t + h / 2.0, add(x, k2, h / 2.0));
        let k4 = f(t + h, add(x, k3, h));
        [0, 1, 2].map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }
}
