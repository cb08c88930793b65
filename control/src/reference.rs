//! Reference: the x1* the laws take. Without a preview, x1* as given. With one
//! ([`ReferenceConfig::ref_preview`]), on ramps x1* plus a lead from what the preview shows ahead,
//! so the ramp's end is reached early and the hold after it starts settled. Then clamped to
//! the stroke, judged held or moving, and the values that depend on x1* alone ([`SetPoint`]),
//! computed only when x1* changes.

use crate::eps::EpsTable;
use crate::error::{duration, ConfigError};
use crate::model::{self, Consts};
use crate::params::Params;
use crate::real::Real;
use crate::{SP_STEP, SP_TOL};

/// The reference stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceConfig {
    /// Reference preview horizon [s] (rounded up to whole samples), for
    /// [`Controller::step_with_preview`], whose third argument is x1* this far ahead.
    /// Default 0 (off: the preview is ignored). While x1* moves by ramp steps (more than
    /// [`SP_TOL`], at most half of [`SP_STEP`] per sample: 50 mm/s at 1 kHz) the laws
    /// track the previewed x1*, at most this many ramp steps ahead and in the ramp's
    /// direction, the lead built up over the ramp's first samples; on a hold or at a step
    /// x1* itself. A step inside the horizon is not anticipated: the laws' reference then
    /// stays at the last point the preview showed on the ramp until x1* reaches it. x1* must
    /// arrive every sample (held over longer communication steps it is a staircase, not a
    /// ramp, and the preview is not used). Why: on/off valves track a ramp by pulses, and
    /// without a preview the ramp's last sample is one more ramp sample, so its pulse (or
    /// the correction of the piston's lag behind the ramp) falls into the hold that
    /// follows. With the preview the laws reach the ramp's end this much earlier and the
    /// hold starts settled. The transmission controller that plans a slip ramp knows it.
    pub ref_preview: f64,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        ReferenceConfig {
            ref_preview: 0.0,
        }
    }
}

impl ReferenceConfig {
    /// Check the horizon (at most 1e6 samples of `ts`).
    #[inline]
    pub fn validate(&self, ts: f64) -> Result<(), ConfigError> {
        duration("ref_preview", self.ref_preview, ts)
    }
}

/// The reference stage's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<R = f64> {
    /// The preview's state.
    pub preview: Preview<R>,
    /// The clamped x1* of the previous sample [m] (NaN before the first): a moving set point.
    pub prev: R,
}

impl<R: Real> Default for Reference<R> {
    fn default() -> Self {
        Reference { preview: Preview::default(), prev: R::NAN }
    }
}

/// This sample's set point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetPointSample<R> {
    /// x1* clamped to [0, stroke] [m] (0 if it was not finite).
    pub x: R,
    /// x1* moved by more than [`SP_TOL`] since the previous sample (a ramp or a step).
    pub moving: bool,
}

impl<R: Real> Reference<R> {
    /// Clamp x1* to the stroke (a reference beyond the end stops reads "go to the end stop")
    /// and say whether it moves; `cache` then holds the values at this x1*.
    #[allow(clippy::manual_clamp)]
    pub fn sample(&mut self, p: &Params<R>, eps: &EpsTable<R>, cache: &mut SetPoint<R>, x1_ref: R) -> SetPointSample<R> {
        let x = if x1_ref.is_finite() { x1_ref.max(R::ZERO).min(p.stroke) } else { R::ZERO };
        // NaN before the first sample compares false: not moving.
        let moving = (x - self.prev).abs() > R::of(SP_TOL);
        self.prev = x;
        cache.update(p, eps, x);
        SetPointSample { x, moving }
    }
}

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
    /// The reference the laws take ([`ReferenceConfig::ref_preview`], its horizon `n` samples): x1* plus a lead, zero off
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

/// Everything that depends only on the clamped set point x1* (and the configuration).
/// Two parts: eps and V(x1*) (cheap, always), and the load terms fl, e^(−Ll·x1*), x3* at x1*
/// (one exp), computed on first use after x1* changed ([`SetPoint::load`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetPoint<R = f64> {
    /// x1* the values belong to (meaningful only if `valid`; compared by its bits).
    xr: R,
    valid: bool,
    load_valid: bool,
    /// eps(x1*) from the table.
    pub eps: R,
    /// V(x1*).
    pub vr: R,
    /// V(x1*)/A.
    pub vr_a: R,
    /// Nominal fl(x1*) (valid after [`SetPoint::load`]).
    pub fl: R,
    /// e^(−Ll·x1*) (valid after [`SetPoint::load`]); F(x1*) =
    /// [`model::fl_integral_e`]`(x1*, e)` is computed from it only where V2 needs it.
    pub e: R,
    /// Nominal x3*(x1*) (valid after [`SetPoint::load`]).
    pub x3s: R,
}

impl<R: Real> SetPoint<R> {
    /// An empty cache (the next [`SetPoint::update`] computes).
    pub const INVALID: SetPoint<R> = SetPoint {
        xr: R::ZERO,
        valid: false,
        load_valid: false,
        eps: R::ZERO,
        vr: R::ZERO,
        vr_a: R::ZERO,
        fl: R::ZERO,
        e: R::ZERO,
        x3s: R::ZERO,
    };

    /// Make the cache hold eps and V for `xr` (recomputed only if its bits changed; the
    /// load part is then invalid until [`SetPoint::load`]).
    pub fn update(&mut self, p: &Params<R>, table: &EpsTable<R>, xr: R) {
        if self.valid && self.xr.bits() == xr.bits() {
            return;
        }
        let vr = model::volume(p, xr);
        *self = SetPoint {
            xr,
            valid: true,
            load_valid: false,
            eps: table.eval(xr),
            vr,
            vr_a: vr / p.A,
            fl: R::ZERO,
            e: R::ZERO,
            x3s: R::ZERO,
        };
    }

    /// Make fl, e^(−Ll·x1*) and x3* at the cached x1* valid (one exp if not yet computed).
    /// `exp_load` gives e^(−Ll·x1*) (the caller may have it already).
    pub fn load(&mut self, p: &Params<R>, c: &Consts<R>, exp_load: impl FnOnce() -> R) {
        if self.load_valid {
            return;
        }
        let xr = self.xr;
        let e = exp_load();
        let fl = model::fl_e(p, xr, e);
        self.fl = fl;
        self.e = e;
        self.x3s = self.vr_a * (fl + c.ap0);
        self.load_valid = true;
    }

    /// Nominal F(x1*) ([`model::fl_integral_e`] with the cached e^(−Ll·x1*)); only after
    /// [`SetPoint::load`].
    #[allow(non_snake_case)]
    pub fn F(&self, p: &Params<R>, c: &Consts<R>) -> R {
        model::fl_integral_e(p, c, self.xr, self.e)
    }
}
