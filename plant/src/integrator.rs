//! The integrator: the Dormand-Prince 5(4) pair with error control and Shampine's dense output,
//! on its own time grid, with known switching instants as exact step ends, state events located
//! on the dense output, and exact holds where nothing moves. Why this design:
//! docs/design/plant-integrator.md.
//!
//! The integrator keeps a committed point (`ts`, `y`) and at most one step taken from it that
//! covers the public time `tq`. A communication point inside that step is served from the
//! step's dense output; the step is passed (committed) only once a communication point reaches
//! its end. So the integrator's steps do not depend on where the communication points fall: a
//! valve command given at a communication point can only take effect at or after that point,
//! and when it lands inside the step already taken, that step is taken again from the same
//! committed point, exactly as if the command had been known before.

use crate::{Contact, Event, Plant, PlantError, Y};

/// Tolerance of state-event location [s].
pub const EVENT_TOLERANCE: f64 = 1e-12;

/// Safety bound on the state events located within one `advance` call, whatever its length
/// (Zeno guard): physical steps have a few per millisecond, so a master that takes very long
/// communication steps with stick-slip friction may meet it and should take shorter ones.
pub(crate) const MAX_EVENTS_PER_ADVANCE: usize = 10_000;

/// Longest step [s]. Well inside the method's stability region for the piston's fastest mode
/// (|λ| ≈ 150 1/s with the appendix values: h·|λ| = 0.3), and short against the time a piston
/// needs to touch an end stop and leave it again, which a longer step could step over unseen.
pub const MAX_STEP: f64 = 2e-3;

/// Steps shorter than this at the integrator's own time resolution (`4·ε·|t|`) would not move
/// the time: the longest of the two is the shortest step (at start times beyond 2e12 s).
pub(crate) fn longest_step(t: f64) -> f64 {
    MAX_STEP.max(4.0 * f64::EPSILON * t.abs())
}

/// First step's length [s]; the error control corrects it within a few steps.
pub(crate) const FIRST_STEP: f64 = 1e-5;

/// The error control's step factor per step, bounded both ways, with a safety factor 0.9 on
/// the optimal factor err^(−1/5) (Hairer, Nørsett, Wanner, *Solving ODEs I*, II.4).
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 5.0;
const SAFETY: f64 = 0.9;

/// Steps at most this long are accepted whatever their error estimate [s], so the integrator
/// always progresses (the flow law is continuous, so the estimate falls with the step; this is
/// a net, not a working point).
const MIN_STEP: f64 = 1e-11;

/// Work bound of one advance: at most `WORK_BASE` Runge-Kutta steps plus one per `WORK_STEP`
/// seconds advanced. Normal steps are 0.1-2 ms; parameters whose dynamics need steps below 1 us
/// on average (a temperature of 1e15 K, a piston of a microgram) get an error in bounded time
/// instead of a call that does not return. (The fixed-step RK4 of before blew up to NaN there.)
const WORK_BASE: f64 = 1000.0;
const WORK_STEP: f64 = 1e-6;

/// Clock resolution of the integrator [1/s]: communication times are rounded to the nanosecond.
const CLOCK: f64 = 1e9;

/// The integrator's reading of a communication time: rounded to [`CLOCK`], so that a master's
/// sum of 0.1 ms steps and its sum of 1 ms steps, which differ in the last bits, name the same
/// instant (and the same state). Beyond 9e6 s a nanosecond is below the resolution of an f64
/// time and the time is taken as it is.
pub(crate) fn quantize(t: f64) -> f64 {
    if t.abs() < 9.0e6 {
        libm::round(t * CLOCK) / CLOCK
    } else {
        t
    }
}

/// Dormand-Prince 5(4) coefficients (Dormand and Prince 1980; dense output of Shampine 1986, as
/// in Hairer's DOPRI5).
mod dp {
    pub const C2: f64 = 1.0 / 5.0;
    pub const C3: f64 = 3.0 / 10.0;
    pub const C4: f64 = 4.0 / 5.0;
    pub const C5: f64 = 8.0 / 9.0;
    pub const A21: f64 = 1.0 / 5.0;
    pub const A31: f64 = 3.0 / 40.0;
    pub const A32: f64 = 9.0 / 40.0;
    pub const A41: f64 = 44.0 / 45.0;
    pub const A42: f64 = -56.0 / 15.0;
    pub const A43: f64 = 32.0 / 9.0;
    pub const A51: f64 = 19372.0 / 6561.0;
    pub const A52: f64 = -25360.0 / 2187.0;
    pub const A53: f64 = 64448.0 / 6561.0;
    pub const A54: f64 = -212.0 / 729.0;
    pub const A61: f64 = 9017.0 / 3168.0;
    pub const A62: f64 = -355.0 / 33.0;
    pub const A63: f64 = 46732.0 / 5247.0;
    pub const A64: f64 = 49.0 / 176.0;
    pub const A65: f64 = -5103.0 / 18656.0;
    pub const A71: f64 = 35.0 / 384.0;
    pub const A73: f64 = 500.0 / 1113.0;
    pub const A74: f64 = 125.0 / 192.0;
    pub const A75: f64 = -2187.0 / 6784.0;
    pub const A76: f64 = 11.0 / 84.0;
    pub const E1: f64 = 71.0 / 57600.0;
    pub const E3: f64 = -71.0 / 16695.0;
    pub const E4: f64 = 71.0 / 1920.0;
    pub const E5: f64 = -17253.0 / 339200.0;
    pub const E6: f64 = 22.0 / 525.0;
    pub const E7: f64 = -1.0 / 40.0;
    pub const D1: f64 = -12715105075.0 / 11282082432.0;
    pub const D3: f64 = 87487479700.0 / 32700410799.0;
    pub const D4: f64 = -10690763975.0 / 1880347072.0;
    pub const D5: f64 = 701980252875.0 / 199316789632.0;
    pub const D6: f64 = -1453857185.0 / 822651844.0;
    pub const D7: f64 = 69997945.0 / 29380423.0;
}

/// One step taken from the committed point: where it ends, the state there (before the
/// transition of a state event that ends it), and its dense output.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Step {
    t0: f64,
    h: f64,
    t1: f64,
    y1: Y,
    /// Shampine's dense output: y(t0 + θh) = r0 + θ(r1 + (1−θ)(r2 + θ(r3 + (1−θ)r4))).
    r: [Y; 5],
    /// The right-hand side at the end (the next step's first stage), unless an event ends it.
    k7: Y,
    event: Option<Event>,
    h_next: f64,
}

impl Step {
    /// Nothing moves (a held piston with both valves shut): the state is constant until `t1`.
    fn hold(t0: f64, t1: f64, y: Y, h_next: f64) -> Step {
        let z = [0.0; 4];
        Step { t0, h: t1 - t0, t1, y1: y, r: [y, z, z, z, z], k7: z, event: None, h_next }
    }

    fn at(&self, t: f64) -> Y {
        if t >= self.t1 {
            return self.y1;
        }
        let th = ((t - self.t0) / self.h).clamp(0.0, 1.0);
        dense(&self.r, th)
    }
}

#[inline]
fn dense(r: &[Y; 5], th: f64) -> Y {
    let th1 = 1.0 - th;
    let mut y = [0.0; 4];
    for i in 0..4 {
        y[i] = r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])));
    }
    y
}

/// One Dormand-Prince step's results.
struct Dp5 {
    y1: Y,
    err: Y,
    r: [Y; 5],
    k7: Y,
}

#[inline]
fn comb(y: &Y, h: f64, terms: &[(f64, &Y)]) -> Y {
    let mut out = *y;
    for i in 0..4 {
        let mut s = 0.0;
        for (c, k) in terms {
            s += c * k[i];
        }
        out[i] += h * s;
    }
    out
}

impl Plant {
    /// Integrates to time() + h: the public state becomes the solution at the new time (see
    /// the module documentation for how the integrator's own steps relate to it). Valve
    /// switching instants and state events are handled exactly. `h` must be finite and > 0.
    pub fn advance(&mut self, h: f64) -> Result<(), PlantError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(PlantError::InvalidStep { h });
        }
        let t_end = self.t + h;
        if t_end <= self.t || !t_end.is_finite() {
            return Err(PlantError::InvalidStep { h });
        }
        if self.overflow {
            return Err(PlantError::TooManyPendingCommands);
        }
        // Everything a failed advance may have changed; the queue only loses its front, so its
        // head and length restore it.
        let backup = (
            self.tq,
            self.out,
            self.ts,
            self.y,
            self.contact,
            self.dir,
            self.supply,
            self.exhaust,
            (self.pending.head, self.pending.len),
            self.h_next,
            self.step,
            self.k1,
        );
        let tq = quantize(t_end).max(self.tq);
        let r = self.integrate_to(tq);
        if r.is_err() || !self.out.iter().chain(&self.y).all(|v| v.is_finite()) {
            (self.tq, self.out, self.ts, self.y, self.contact, self.dir, self.supply, self.exhaust, _, self.h_next, self.step, self.k1) =
                backup;
            (self.pending.head, self.pending.len) = backup.8;
            return Err(r.err().unwrap_or(PlantError::NonFinite));
        }
        self.t = t_end;
        Ok(())
    }

    /// Takes and passes the integrator's steps until one covers `tq`, and evaluates the state
    /// there.
    pub(crate) fn integrate_to(&mut self, tq: f64) -> Result<(), PlantError> {
        let mut events = 0usize;
        let mut work = WORK_BASE + (tq - self.ts) / WORK_STEP;
        if self.apply_due_events() {
            self.k1 = None;
        }
        loop {
            if self.ts >= tq {
                self.out = self.y;
                break;
            }
            let step = match self.step {
                Some(s) => s,
                None => {
                    let s = self.take_step(&mut events, &mut work)?;
                    self.step = Some(s);
                    s
                }
            };
            if step.t1 <= tq {
                self.pass(&step);
            } else {
                self.out = step.at(tq);
                break;
            }
        }
        self.tq = tq;
        Ok(())
    }

    /// Commits a step: its end becomes the committed point, with the event's transition and the
    /// valve commands due there.
    fn pass(&mut self, s: &Step) {
        self.ts = s.t1;
        self.y = s.y1;
        self.h_next = s.h_next;
        self.step = None;
        self.k1 = Some(s.k7);
        if let Some(ev) = s.event {
            self.transition(ev);
            self.k1 = None;
        }
        if self.apply_due_events() {
            self.k1 = None;
        }
    }

    /// The step from the committed point: a pure function of the committed point, the step
    /// proposal and the known switching instants, so taking it again gives the same bits.
    fn take_step(&mut self, events: &mut usize, work: &mut f64) -> Result<Step, PlantError> {
        let tb = self.next_breakpoint();
        // A held piston with both valves shut: nothing moves until the next switching instant.
        if self.contact != Contact::Free && self.valves_shut() {
            return Ok(Step::hold(self.ts, tb, self.y, self.h_next));
        }
        let (t0, y0) = (self.ts, self.y);
        let k1 = match self.k1 {
            Some(k) => k,
            None => {
                let k = self.deriv(t0, &y0);
                self.k1 = Some(k);
                k
            }
        };
        // Below this a step would not move the time (huge start times).
        let h_res = 4.0 * f64::EPSILON * t0.abs();
        debug_assert!(longest_step(t0) >= h_res);
        let mut h = self.h_next.min(MAX_STEP).max(h_res);
        loop {
            *work -= 1.0;
            if *work < 0.0 {
                return Err(PlantError::TooManySteps);
            }
            let truncated = t0 + h >= tb;
            let (hs, t1) = if truncated { (tb - t0, tb) } else { (h, t0 + h) };
            let s = self.dp5(t0, &y0, &k1, hs, t1);
            let err = self.error_norm(&s.err);
            if err <= 1.0 || hs <= MIN_STEP.max(h_res) {
                let fac = if err > 0.0 { (SAFETY * libm::pow(err, -0.2)).clamp(FAC_MIN, FAC_MAX) } else { FAC_MAX };
                let mut h_next = hs * fac;
                if truncated {
                    // A step cut short at a switching instant says nothing against the longer one.
                    h_next = h_next.max(h);
                }
                let step = Step { t0, h: hs, t1, y1: s.y1, r: s.r, k7: s.k7, event: None, h_next };
                return match self.crossed(&s.y1) {
                    None => Ok(step),
                    Some(ev) => self.locate(step, ev, &k1, events),
                };
            }
            h = hs * (SAFETY * libm::pow(err, -0.2)).max(FAC_MIN);
        }
    }

    /// A state event inside an accepted step: bisection on its dense output to
    /// [`EVENT_TOLERANCE`], then the step taken again to the event's time, so the state at the
    /// event is a Runge-Kutta step's end and not an interpolated one.
    fn locate(&self, step: Step, ev_end: Event, k1: &Y, events: &mut usize) -> Result<Step, PlantError> {
        *events += 1;
        if *events > MAX_EVENTS_PER_ADVANCE {
            return Err(PlantError::TooManyEvents);
        }
        // lo never crossed, hi crossed.
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let mut it = 0;
        while (hi - lo) * step.h > EVENT_TOLERANCE && it < 100 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.crossed(&dense(&step.r, mid)).is_some() {
                hi = mid;
            } else {
                lo = mid;
            }
            it += 1;
        }
        let ev = self.crossed(&dense(&step.r, hi)).unwrap_or(ev_end);
        if hi >= 1.0 {
            return Ok(Step { event: Some(ev), ..step });
        }
        let hs = hi * step.h;
        let t1 = step.t0 + hs;
        if t1 <= step.t0 {
            // At the committed point itself: no time passes before the transition.
            return Ok(Step { h: 0.0, t1: step.t0, y1: self.y, r: [self.y, [0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]], event: Some(ev), ..step });
        }
        let s = self.dp5(step.t0, &step.r[0], k1, hs, t1);
        Ok(Step { t0: step.t0, h: hs, t1, y1: s.y1, r: s.r, k7: s.k7, event: Some(ev), h_next: step.h_next })
    }

    /// One Dormand-Prince 5(4) step of length h from (t, y) with first stage k1, ending at t1
    /// (= t + h but for rounding: the last stages take t1 itself, so the final stage is the
    /// right-hand side at the committed point that follows, bit for bit).
    fn dp5(&self, t: f64, y: &Y, k1: &Y, h: f64, t1: f64) -> Dp5 {
        use dp::*;
        let k2 = self.deriv(t + C2 * h, &comb(y, h, &[(A21, k1)]));
        let k3 = self.deriv(t + C3 * h, &comb(y, h, &[(A31, k1), (A32, &k2)]));
        let k4 = self.deriv(t + C4 * h, &comb(y, h, &[(A41, k1), (A42, &k2), (A43, &k3)]));
        let k5 = self.deriv(t + C5 * h, &comb(y, h, &[(A51, k1), (A52, &k2), (A53, &k3), (A54, &k4)]));
        let k6 = self.deriv(t1, &comb(y, h, &[(A61, k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)]));
        let y1 = comb(y, h, &[(A71, k1), (A73, &k3), (A74, &k4), (A75, &k5), (A76, &k6)]);
        let k7 = self.deriv(t1, &y1);
        let err = comb(&[0.0; 4], h, &[(E1, k1), (E3, &k3), (E4, &k4), (E5, &k5), (E6, &k6), (E7, &k7)]);
        let d = comb(&[0.0; 4], h, &[(D1, k1), (D3, &k3), (D4, &k4), (D5, &k5), (D6, &k6), (D7, &k7)]);
        let mut r = [*y, [0.0; 4], [0.0; 4], [0.0; 4], d];
        for i in 0..4 {
            let dy = y1[i] - y[i];
            let bspl = h * k1[i] - dy;
            r[1][i] = dy;
            r[2][i] = bspl;
            r[3][i] = dy - h * k7[i] - bspl;
        }
        Dp5 { y1, err, r, k7 }
    }

    /// The error estimate against the tolerance, largest over x1, x2 and x3 (the mass integral
    /// is a by-product and not controlled): the tolerance is relative to the stroke, to the
    /// velocity that crosses it in 10 ms, and to the air of a chamber at supply pressure at the
    /// end of the stroke.
    fn error_norm(&self, e: &Y) -> f64 {
        let p = &self.p;
        let scale = [p.stroke, p.stroke * 100.0, p.PS * crate::volume(p, p.stroke)];
        let mut m = 0.0f64;
        for i in 0..3 {
            m = m.max(e[i].abs() / (p.tolerance * scale[i]));
        }
        m
    }
}
