//! Valve output stage: [`Valve`] → two coil outputs, break-before-make, dead-time aware.
//!
//! Timing. The controller decides at t_k from the sample at t_k and assumes the valve acts
//! one dead time later (Config::valve_dead_time, 1 ms; the plant FMU models the same). So the
//! task writes the outputs in the same period, right after the step, never a period later:
//! the latency command → coil is the step time (a few hundred µs at most), well inside the
//! dead time the law already accounts for.
//!
//! Interlock. [`Valve`] has three states, so "both open" cannot be commanded. Physically a
//! valve keeps flowing for its *closing* dead time after its coil is switched off and starts
//! flowing only after its *opening* dead time. On a reversal (Supply ↔ Exhaust) the stage
//! switches the closing coil off first, then the opening coil on. If the closing dead time
//! exceeds the opening one, both valves would flow together for the difference; the stage then
//! holds the opening coil back by `ceil((close − open) / Ts)` periods ([`ValveTiming`]). With
//! equal dead times (the default: 1 ms both ways, as in the plant model) the hold is 0 and the
//! coils follow the controller's decisions exactly.

use crate::hal::ValveOutputs;
use clutch_control::Valve;

/// Valve dead times [s] and the control period [s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValveTiming {
    /// Coil on → flow starts [s].
    pub open_dead_time: f64,
    /// Coil off → flow stops [s].
    pub close_dead_time: f64,
    /// Control period [s].
    pub ts: f64,
}

impl Default for ValveTiming {
    fn default() -> Self {
        ValveTiming { open_dead_time: 1e-3, close_dead_time: 1e-3, ts: 1e-3 }
    }
}

impl ValveTiming {
    /// Periods the opening coil of a reversal is held back (0 if close ≤ open dead time).
    pub fn make_hold_periods(&self) -> u32 {
        let d = (self.close_dead_time - self.open_dead_time) / self.ts;
        if d.is_nan() || d <= 1e-9 {
            0
        } else if d >= 1000.0 {
            1000
        } else {
            let n = d as u32;
            if (n as f64) < d - 1e-9 {
                n + 1
            } else {
                n
            }
        }
    }
}

/// The stage: what the coils are doing and how long each has been off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValveStage {
    coils: Valve,
    hold_periods: u32,
    /// Periods since the supply coil was last switched off (saturating).
    supply_off: u32,
    /// Periods since the exhaust coil was last switched off (saturating).
    exhaust_off: u32,
}

impl ValveStage {
    /// Coils closed (and closed "since forever").
    pub fn new(timing: ValveTiming) -> ValveStage {
        ValveStage {
            coils: Valve::Closed,
            hold_periods: timing.make_hold_periods(),
            supply_off: u32::MAX,
            exhaust_off: u32::MAX,
        }
    }

    /// What the coils are commanded to now.
    pub fn coils(&self) -> Valve {
        self.coils
    }

    /// Apply this period's demand; returns what the coils now do. A valve opens only once the
    /// other one has been off for `hold_periods` periods (0 with equal dead times).
    pub fn apply<O: ValveOutputs>(&mut self, want: Valve, out: &mut O) -> Valve {
        // Age the "off" counters by one period, then close what must close.
        self.supply_off = self.supply_off.saturating_add(1);
        self.exhaust_off = self.exhaust_off.saturating_add(1);
        let target = match want {
            Valve::Supply if self.coils == Valve::Exhaust || self.exhaust_off_periods() < self.hold_periods => {
                Valve::Closed
            }
            Valve::Exhaust if self.coils == Valve::Supply || self.supply_off_periods() < self.hold_periods => {
                Valve::Closed
            }
            w => w,
        };
        // A reversal with hold 0: the closing coil goes off in this same write, first.
        let target = match (self.coils, want, target) {
            (Valve::Exhaust, Valve::Supply, Valve::Closed) | (Valve::Supply, Valve::Exhaust, Valve::Closed)
                if self.hold_periods == 0 =>
            {
                want
            }
            _ => target,
        };
        self.write(target, out);
        target
    }

    fn supply_off_periods(&self) -> u32 {
        if self.coils.supply_open() {
            0
        } else {
            self.supply_off
        }
    }

    fn exhaust_off_periods(&self) -> u32 {
        if self.coils.exhaust_open() {
            0
        } else {
            self.exhaust_off
        }
    }

    /// Close both coils at once (the safe hold).
    pub fn close_all<O: ValveOutputs>(&mut self, out: &mut O) {
        self.write(Valve::Closed, out);
    }

    fn write<O: ValveOutputs>(&mut self, target: Valve, out: &mut O) {
        // Break before make: first every coil that must be off, then the one that must be on.
        if self.coils.supply_open() && !target.supply_open() {
            self.supply_off = 0;
        }
        if self.coils.exhaust_open() && !target.exhaust_open() {
            self.exhaust_off = 0;
        }
        if !target.supply_open() {
            out.set_supply(false);
        }
        if !target.exhaust_open() {
            out.set_exhaust(false);
        }
        if target.supply_open() {
            out.set_supply(true);
        }
        if target.exhaust_open() {
            out.set_exhaust(true);
        }
        self.coils = target;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records coil writes and checks that both are never on together.
    #[derive(Default)]
    struct Coils {
        supply: bool,
        exhaust: bool,
        writes: Vec<(char, bool)>,
    }
    impl ValveOutputs for Coils {
        fn set_supply(&mut self, open: bool) {
            self.supply = open;
            self.writes.push(('s', open));
            assert!(!(self.supply && self.exhaust), "both coils on");
        }
        fn set_exhaust(&mut self, open: bool) {
            self.exhaust = open;
            self.writes.push(('e', open));
            assert!(!(self.supply && self.exhaust), "both coils on");
        }
    }

    #[test]
    fn equal_dead_times_follow_the_demand_break_before_make() {
        let mut st = ValveStage::new(ValveTiming::default());
        let mut c = Coils::default();
        assert_eq!(st.apply(Valve::Supply, &mut c), Valve::Supply);
        c.writes.clear();
        assert_eq!(st.apply(Valve::Exhaust, &mut c), Valve::Exhaust);
        assert_eq!(c.writes, vec![('s', false), ('e', true)]);
        assert_eq!(st.apply(Valve::Closed, &mut c), Valve::Closed);
        assert!(!c.supply && !c.exhaust);
    }

    #[test]
    fn slower_closing_holds_the_other_valve_back() {
        let t = ValveTiming { open_dead_time: 1e-3, close_dead_time: 2.5e-3, ts: 1e-3 };
        assert_eq!(t.make_hold_periods(), 2);
        let mut st = ValveStage::new(t);
        let mut c = Coils::default();
        assert_eq!(st.apply(Valve::Supply, &mut c), Valve::Supply);
        assert_eq!(st.apply(Valve::Exhaust, &mut c), Valve::Closed);
        assert_eq!(st.apply(Valve::Exhaust, &mut c), Valve::Closed);
        assert_eq!(st.apply(Valve::Exhaust, &mut c), Valve::Exhaust);
        // Through Closed the hold still counts from the moment the other coil went off.
        assert_eq!(st.apply(Valve::Closed, &mut c), Valve::Closed);
        assert_eq!(st.apply(Valve::Supply, &mut c), Valve::Closed);
        assert_eq!(st.apply(Valve::Supply, &mut c), Valve::Supply);
        // Long closed: no hold.
        for _ in 0..3 {
            st.apply(Valve::Closed, &mut c);
        }
        assert_eq!(st.apply(Valve::Exhaust, &mut c), Valve::Exhaust);
    }
}
