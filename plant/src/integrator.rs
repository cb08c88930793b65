//! The integrator: classic RK4 with a fixed maximal sub-step, known switching instants as exact
//! step boundaries, and state events located by bisection (see the crate documentation).

use crate::{Event, Plant, PlantError, Y};

/// Tolerance of state-event location [s].
pub const EVENT_TOLERANCE: f64 = 1e-12;

/// Safety bound on the state events located within one `advance` call, whatever its length
/// (Zeno guard): physical steps have a few per millisecond, so a master that takes very long
/// communication steps with stick-slip friction may meet it and should take shorter ones.
const MAX_EVENTS_PER_ADVANCE: usize = 10_000;

impl Plant {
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
