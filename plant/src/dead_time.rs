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

/// Most valve commands that can wait inside the dead time at once. A controller switching every
/// 1 ms sample through a 1 ms dead time has at most two in flight; 64 allow a master to change the
/// valves every step with steps down to 1/64 of the dead time. A fixed array, so that commanding a
/// valve never allocates.
pub const PENDING_CAPACITY: usize = 64;

/// The commands inside their dead time, oldest first, in a ring of fixed capacity. The
/// integrator only removes from the front, so a failed step is undone by restoring `head` and
/// `len` alone.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pending {
    buf: [ValveEvent; PENDING_CAPACITY],
    pub(crate) head: usize,
    pub(crate) len: usize,
}

impl Pending {
    pub(crate) fn new() -> Pending {
        Pending { buf: [ValveEvent { time: 0.0, supply: false, exhaust: false }; PENDING_CAPACITY], head: 0, len: 0 }
    }
    pub(crate) fn len(&self) -> usize {
        self.len
    }
    pub(crate) fn get(&self, i: usize) -> ValveEvent {
        self.buf[(self.head + i) % PENDING_CAPACITY]
    }
    pub(crate) fn first(&self) -> Option<ValveEvent> {
        (self.len > 0).then(|| self.get(0))
    }
    fn last_mut(&mut self) -> Option<&mut ValveEvent> {
        if self.len == 0 {
            return None;
        }
        Some(&mut self.buf[(self.head + self.len - 1) % PENDING_CAPACITY])
    }
    /// False when full (the command is not queued).
    pub(crate) fn push(&mut self, e: ValveEvent) -> bool {
        if self.len == PENDING_CAPACITY {
            return false;
        }
        self.buf[(self.head + self.len) % PENDING_CAPACITY] = e;
        self.len += 1;
        true
    }
    fn pop_back(&mut self) {
        self.len -= 1;
    }
    fn pop_front(&mut self) {
        self.head = (self.head + 1) % PENDING_CAPACITY;
        self.len -= 1;
    }
    pub(crate) fn iter(&self) -> impl Iterator<Item = ValveEvent> + '_ {
        (0..self.len).map(|i| self.get(i))
    }
    /// None if there are more than [`PENDING_CAPACITY`].
    pub(crate) fn from_slice(events: &[ValveEvent]) -> Option<Pending> {
        let mut q = Pending::new();
        events.iter().all(|&e| q.push(e)).then_some(q)
    }
}

impl Plant {
    /// Commands the valve pair at the current [`time`](Self::time); the command takes effect at
    /// time() + valve_delay (immediately if the delay is 0). A command equal to the last one is
    /// ignored, and a second command for the same effective time replaces the first, so the
    /// pending queue never grows from repeated identical commands. More than
    /// [`PENDING_CAPACITY`] commands in flight make the next [`advance`](Self::advance) fail
    /// with [`PlantError::TooManyPendingCommands`](crate::PlantError::TooManyPendingCommands).
    pub fn set_valves(&mut self, supply: bool, exhaust: bool) {
        if (supply, exhaust) == self.cmd {
            return;
        }
        // The integrator's own step from the committed point may reach past the new command's
        // effect: it is taken again, from the same point, knowing the command (see integrator.rs).
        self.step = None;
        self.k1 = None;
        // From the quantised time, so that masters whose sums of steps differ in the last bits
        // schedule the command at the same instant.
        let te = self.tq + self.p.valve_delay;
        let n = self.pending.len();
        if let Some(last) = self.pending.last_mut() {
            if last.time == te {
                last.supply = supply;
                last.exhaust = exhaust;
                self.cmd = (supply, exhaust);
                // If that restores the command before it, the event is void.
                let prev = if n >= 2 {
                    let e = self.pending.get(n - 2);
                    (e.supply, e.exhaust)
                } else {
                    (self.supply.target, self.exhaust.target)
                };
                if prev == (supply, exhaust) {
                    self.pending.pop_back();
                }
                return;
            }
        }
        if !self.pending.push(ValveEvent { time: te, supply, exhaust }) {
            // Not taken: the state stays that of the commands before (a saved state does not
            // carry the flag, and a restored one takes the command again).
            self.overflow = true;
            return;
        }
        self.cmd = (supply, exhaust);
        self.apply_due_events();
    }

    /// Applies all pending events with time <= the integrator's committed time (right-continuous
    /// valve state). True if any was applied.
    pub(crate) fn apply_due_events(&mut self) -> bool {
        let ts = self.ts;
        self.apply_due_events_until(|time| time <= ts)
    }

    /// Applies the pending events, oldest first, while `due(time)` holds. True if any was applied.
    pub(crate) fn apply_due_events_until(&mut self, due: impl Fn(f64) -> bool) -> bool {
        let mut any = false;
        while let Some(e) = self.pending.first().filter(|e| due(e.time)) {
            let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
            self.supply.command(e.time, e.supply, ot, ct);
            self.exhaust.command(e.time, e.exhaust, ot, ct);
            self.pending.pop_front();
            any = true;
        }
        any
    }

    /// Next known switching instant strictly after the committed time (or +inf).
    pub(crate) fn next_breakpoint(&self) -> f64 {
        let mut tb = f64::INFINITY;
        if let Some(e) = self.pending.first() {
            tb = e.time;
        }
        let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
        for v in [&self.supply, &self.exhaust] {
            let te = v.ramp_end(ot, ct);
            if te > self.ts && te < tb {
                tb = te;
            }
        }
        tb
    }

    /// Opening fractions (supply, exhaust) in [0, 1] at the current time, including a command
    /// that takes effect exactly now (with no dead time) before the integrator has passed it.
    pub fn valve_openings(&self) -> (f64, f64) {
        let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
        let (mut s, mut e) = (self.supply, self.exhaust);
        for ev in self.pending.iter().take_while(|ev| ev.time <= self.tq) {
            s.command(ev.time, ev.supply, ot, ct);
            e.command(ev.time, ev.exhaust, ot, ct);
        }
        (s.fraction(self.tq, ot, ct), e.fraction(self.tq, ot, ct))
    }
    /// Number of valve commands still inside their dead time.
    pub fn pending_commands(&self) -> usize {
        self.pending.iter().filter(|e| e.time > self.tq).count()
    }

    /// Both valves closed, and no ramp under way, from the committed time on until the next
    /// breakpoint: no air moves (x3 and the mass are constant, exactly).
    pub(crate) fn valves_shut(&self) -> bool {
        let (ot, ct) = (self.p.valve_open_time, self.p.valve_close_time);
        !self.supply.target
            && !self.exhaust.target
            && self.supply.fraction(self.ts, ot, ct) == 0.0
            && self.exhaust.fraction(self.ts, ot, ct) == 0.0
    }
}
