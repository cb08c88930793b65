//! Reference: the x1* the laws take. Without a preview, x1* as given. With one
//! ([`crate::Config::ref_preview`]), on ramps x1* plus a lead from what the preview shows ahead,
//! so the ramp's end is reached early and the hold after it starts settled.

use crate::real::Real;
use crate::{SP_STEP, SP_TOL};

/// The preview's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preview<R = f64> {
    /// x1* as given at the previous sample [m] (NaN before the first).
    pub prev_ref_in: R,
    /// The lead of the laws' reference over x1* [m] (signed).
    pub lead: R,
}

impl<R: Real> Default for Preview<R> {
    fn default() -> Self {
        Preview { prev_ref_in: R::NAN, lead: R::ZERO }
    }
}

impl<R: Real> Preview<R> {
    /// The reference the laws take ([`crate::Config::ref_preview`], its horizon `n` samples): x1* plus a lead, zero off
    /// ramps. On a ramp sample the lead is what the preview shows ahead of x1* in the ramp's
    /// direction, as long as that is within the ramp's own reach over the horizon (n ramp
    /// steps, one step of slack for rounding); otherwise (a step or a faster move inside the
    /// horizon, a reversal, NaN) the laws' reference stays where it was. The lead changes by
    /// at most one ramp step per sample, so the laws' reference moves forward by 0 to 2
    /// ramp steps per sample: it never moves back, and (ramps of at most half of
    /// [`SP_STEP`] per sample) stays a ramp for the rest of the controller.
    // `!(a <= b)` on purpose: a NaN lead must take the "not as the ramp promises" branch.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn reference(&mut self, n: u32, x1_ref: R, ahead: R) -> R {
        let d = x1_ref - self.prev_ref_in;
        self.prev_ref_in = x1_ref;
        if n == 0 {
            return x1_ref;
        }
        // NaN (first sample, non-finite x1*) compares false: not a ramp sample.
        let a = d.abs();
        let ramp = a > R::of(SP_TOL) && a <= R::of(0.5 * SP_STEP);
        if !ramp {
            self.lead = R::ZERO;
            return x1_ref;
        }
        let dir = if d > R::ZERO { R::ONE } else { -R::ONE };
        // The previous lead in this ramp's direction (none after a reversal; NaN: none).
        let prev = self.lead * dir;
        let prev = if prev > R::ZERO { prev } else { R::ZERO };
        let reach = a * R::of_u32(n);
        let shown = (ahead - x1_ref) * dir;
        let target = if shown >= R::ZERO && shown <= reach + a { shown } else { prev - a };
        let lead = target.max(prev - a).min(prev + a).min(reach).max(R::ZERO);
        self.lead = dir * lead;
        x1_ref + self.lead
    }

}
