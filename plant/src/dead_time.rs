//! Valve dead time and opening ramps: the queue of commands not yet effective, and each valve's
//! opening fraction over time.

use crate::Plant;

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
pub(crate) struct Valve {
    pub(crate) target: bool,
    pub(crate) frac0: f64,
    pub(crate) t0: f64,
}

impl Valve {
    #[inline]
    pub(crate) fn fraction(&self, t: f64, open_time: f64, close_time: f64) -> f64 {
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
    pub(crate) fn ramp_end(&self, open_time: f64, close_time: f64) -> f64 {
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

impl Plant {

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
    pub(crate) fn apply_due_events(&mut self) {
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
    pub(crate) fn next_breakpoint(&self) -> f64 {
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


    /// Opening fractions (supply, exhaust) in [0, 1] at the current time.
    pub fn valve_openings(&self) -> (f64, f64) {
        let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
        (self.supply.fraction(self.t, ot, ct), self.exhaust.fraction(self.t, ot, ct))
    }
    /// Number of valve commands still inside their dead time.
    pub fn pending_commands(&self) -> usize {
        self.pending.len()
    }
}
