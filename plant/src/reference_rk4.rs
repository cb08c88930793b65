//! The reference integrator: classic RK4 with a fixed maximal sub-step, the plant's integrator
//! until the adaptive one replaced it. Kept for the tests and the bench only (accuracy reference
//! and cost comparison); the FMU never uses it. Known switching instants split the sub-steps
//! exactly, and state events are located by bisection on re-integrated RK4 steps to
//! [`EVENT_TOLERANCE`]. It integrates the same model (right-hand side, events, transitions) as
//! the adaptive integrator, and a plant should be advanced by one of the two only.

use crate::integrator::MAX_EVENTS_PER_ADVANCE;
use crate::{Event, Plant, PlantError, EVENT_TOLERANCE, Y};

impl Plant {
    /// Integrates to time() + h exactly with RK4 sub-steps of at most `substep` [s] (the plant's
    /// integrator before the adaptive one, default then 2e-5 s). For tests and benchmarks.
    pub fn advance_reference_rk4(&mut self, h: f64, substep: f64) -> Result<(), PlantError> {
        let t_end = self.t + h;
        if !(h.is_finite() && h > 0.0) || t_end <= self.t || !t_end.is_finite() {
            return Err(PlantError::InvalidStep { h });
        }
        if !(substep.is_finite() && substep > 0.0) {
            return Err(PlantError::InvalidStep { h: substep });
        }
        if self.overflow {
            return Err(PlantError::TooManyPendingCommands);
        }
        // This integrator keeps the committed point at the public time.
        self.step = None;
        self.k1 = None;
        let backup = (self.ts, self.y, self.contact, self.dir, self.supply, self.exhaust, self.pending);
        let mut events = 0usize;
        let r = self.advance_inner_rk4(t_end, substep, &mut events);
        if r.is_err() || !self.y.iter().all(|v| v.is_finite()) {
            // Leave the plant unchanged on failure.
            (self.ts, self.y, self.contact, self.dir, self.supply, self.exhaust, self.pending) = backup;
            return Err(r.err().unwrap_or(PlantError::NonFinite));
        }
        self.t = t_end;
        self.tq = t_end;
        self.out = self.y;
        Ok(())
    }

    fn advance_inner_rk4(&mut self, t_end: f64, substep: f64, events: &mut usize) -> Result<(), PlantError> {
        self.apply_due_events();
        while self.ts < t_end {
            let tb = self.next_breakpoint().min(t_end);
            self.integrate_segment_rk4(tb, substep, events)?;
            self.ts = tb;
            self.apply_due_events();
        }
        Ok(())
    }

    /// Integrates the smooth segment [t, tb] (no known switching inside), locating state events.
    fn integrate_segment_rk4(&mut self, tb: f64, substep: f64, events: &mut usize) -> Result<(), PlantError> {
        let hmax = substep;
        while self.ts < tb {
            let rem = tb - self.ts;
            let n = libm::ceil(rem / hmax - 1e-9);
            // At a time so large that a sub-step is below its resolution, t + rem/n rounds back
            // to t: take the rest of the segment in one step, so the loop always progresses.
            let tn = self.ts + rem / n;
            let (t_next, hs) = if n <= 1.0 || tn <= self.ts { (tb, rem) } else { (tn, tn - self.ts) };
            let y0 = self.y;
            let y1 = self.rk4(self.ts, &y0, hs);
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
                    let ym = self.rk4(self.ts, &y0, mid);
                    if self.crossed(&ym).is_some() {
                        hi = mid;
                        yhi = ym;
                    } else {
                        lo = mid;
                    }
                    it += 1;
                }
                let ev = self.crossed(&yhi).unwrap_or(Event::Release);
                let t_ev = if hi >= hs { t_next } else { self.ts + hi };
                self.ts = if t_ev > tb { tb } else { t_ev };
                self.y = yhi;
                self.transition(ev);
            } else {
                self.ts = t_next;
                self.y = y1;
            }
        }
        Ok(())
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
}
