//! Shared evaluation for [`crate::Controller::step`] (issue 6: step cost on the MCU, where
//! f64 and libm run in software).
//!
//! The formulas of [`crate::model`], [`crate::local`] and [`crate::global`] evaluate
//! e^(−Ll·x1) twice, e^(−Ll·x1*) four times and ln(V(x1)/V(x1*)) twice per sample, and
//! recompute quotients of parameters every time. Here each is computed once, **with the same
//! f64 operations in the same order**, so the results are bit for bit those of the formulas
//! (tests/golden.rs checks every output bit of closed loops against the straightforward
//! evaluation):
//!
//! - [`Consts`]: products and quotients of parameters only (D·k, A·P0, α2/M, …), computed
//!   once by the constructor;
//! - [`SetPoint`]: everything that depends only on the clamped set point x1* (eps(x1*),
//!   V(x1*), V(x1*)/A, fl(x1*), e^(−Ll·x1*), x3*(x1*); F(x1*) from that e where V2 needs it), recomputed only when the bits of x1*
//!   change. It is derived state: not part of [`crate::ControllerState`];
//!   [`crate::Controller::restore`] invalidates it and the next step recomputes it;
//! - e^(−Ll·x1), V(x1) and ln(V(x1)/V(x1*)) of the sample are each computed once and used
//!   by fl(x1), F(x1), z3, s and V2 (and, with [`crate::Controller::set_full_outputs`]
//!   `false`, only if the decision needs them).
#![allow(non_snake_case)]

use crate::eps::EpsTable;
use crate::params::Params;
use crate::real::Real;

/// Products and quotients of parameters that the formulas recompute every sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Consts<R = f64> {
    /// D·k (bracket of eq. 5).
    pub dk: R,
    /// A·P0.
    pub ap0: R,
    /// M·k (bracket of eq. 5).
    pub mk: R,
    /// α2/M (eqs. 11-12).
    pub a2m: R,
    /// Kl/Ll (antiderivative F).
    pub kl_ll: R,
    /// 0.5·Ml (antiderivative F).
    pub half_ml: R,
    /// 0.5·β2 (eq. 12).
    pub half_b2: R,
    /// 0.5·λ2 (eq. 12).
    pub half_l2: R,
}

impl<R: Real> Consts<R> {
    pub fn new(p: &Params<R>) -> Consts<R> {
        Consts {
            dk: p.D * p.k,
            ap0: p.A * p.P0,
            mk: p.M * p.k,
            a2m: p.alpha2 / p.M,
            kl_ll: p.Kl / p.Ll,
            half_ml: R::of(0.5) * p.Ml,
            half_b2: R::of(0.5) * p.beta2,
            half_l2: R::of(0.5) * p.lambda2,
        }
    }
}

/// Everything that depends only on the clamped set point x1* (and the configuration).
/// Two parts: eps and V(x1*) (cheap, always), and the load terms fl, e^(−Ll·x1*), x3* at x1*
/// (one exp), computed on first use after x1* changed ([`SetPoint::load`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SetPoint<R = f64> {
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
    /// [`fl_integral_e`]`(x1*, e)` is computed from it only where V2 needs it.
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
        let vr = p.A * xr + p.V0;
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
    pub fn load(&mut self, p: &Params<R>, c: &Consts<R>) {
        if self.load_valid {
            return;
        }
        let xr = self.xr;
        let e = (-p.Ll * xr).exp();
        let fl = fl_e(p, xr, e);
        self.fl = fl;
        self.e = e;
        self.x3s = self.vr_a * (fl + c.ap0);
        self.load_valid = true;
    }
}

/// fl(x) = Kl·(1 − e) − Ml·x with e = e^(−Ll·x) (same operations as [`crate::model::fl`]).
pub(crate) fn fl_e<R: Real>(p: &Params<R>, x: R, e: R) -> R {
    p.Kl * (R::ONE - e) - p.Ml * x
}

/// F(x) = Kl·x + (Kl/Ll)·e − Ml·x²/2 with e = e^(−Ll·x) (as [`crate::model::fl_integral`]).
pub(crate) fn fl_integral_e<R: Real>(p: &Params<R>, c: &Consts<R>, x: R, e: R) -> R {
    p.Kl * x + c.kl_ll * e - c.half_ml * x * x
}

/// e^(−Ll·x1) (shared by fl(x1) and F(x1)).
pub(crate) fn exp_x1<R: Real>(p: &Params<R>, x1: R) -> R {
    (-p.Ll * x1).exp()
}

/// ln(V(x1)/V(x1*)), 0 if a volume is not positive (as `model::ln_volume_ratio`), with the
/// volumes given.
pub(crate) fn ln_ratio<R: Real>(v: R, vr: R) -> R {
    if v > R::ZERO && vr > R::ZERO {
        (v / vr).ln()
    } else {
        R::ZERO
    }
}

/// Nominal antiderivative F(x1*) from the cache (same operations as before: [`fl_integral_e`]
/// with the cached e^(−Ll·x1*)); only after [`SetPoint::load`].
pub(crate) fn setpoint_F<R: Real>(p: &Params<R>, c: &Consts<R>, sp: &SetPoint<R>) -> R {
    fl_integral_e(p, c, sp.xr, sp.e)
}

/// z of eq. 5 ([`crate::local::z_fl`], same operations) with V(x1) given.
#[allow(clippy::too_many_arguments)]
pub(crate) fn z<R: Real>(p: &Params<R>, c: &Consts<R>, x1: R, x2: R, x3: R, xr: R, v: R, fl_x1: R) -> crate::local::Z<R> {
    let z1 = x1 - xr;
    let z2 = x2 + p.k * z1;
    let bracket = fl_x1 - c.dk * z1 + c.ap0 - c.mk * z2;
    let z3 = x3 - v / p.A * bracket;
    crate::local::Z { z1, z2, z3 }
}

/// s of eq. 11 ([`crate::global::s_fl`], same operations) with x3*(x1*) and the log given.
pub(crate) fn s<R: Real>(p: &Params<R>, c: &Consts<R>, x3: R, x3s: R, ln: R) -> R {
    p.lambda2 * (x3 - x3s) - c.a2m * ln
}

/// V2 of eq. 12 ([`crate::global::V2_fl`], same operations) with x3*(x1*), the load
/// integral and the log given.
#[allow(clippy::too_many_arguments)]
pub(crate) fn V2<R: Real>(c: &Consts<R>, x1: R, x2: R, x3: R, xr: R, x3s: R, fl_int: R, ln: R) -> R {
    let x3e = x3 - x3s;
    let integral = fl_int + c.ap0 * (x1 - xr) - x3 * ln;
    c.a2m * integral + c.half_b2 * x2 * x2 + c.half_l2 * x3e * x3e
}

/// The sign class of s (eq. 11) for the valve decision, without the logarithm when that is
/// possible: returns a value with the same sign as [`s`]`(x3, x3s, ln_ratio(v, vr))` (> 0,
/// < 0, == 0 or NaN exactly when s is), and computes s itself (same bits) when the bounds
/// below do not decide.
///
/// Why the sign is exact: s = fl(t − fl(a2m·L)) with t = fl(λ2·fl(x3 − x3s)) and
/// L = log(q), q = fl(v/vr). Every rounded operation is monotone, so for floats
/// L_lo ≤ L ≤ L_hi the computed s lies between fl(t − fl(a2m·L_hi)) and
/// fl(t − fl(a2m·L_lo)); if both are > 0 (or both < 0), so is s. For q > 0,
/// 1 − 1/q ≤ ln q ≤ q − 1 (reals); with q in [0.5, 2] u = q − 1 is exact (Sterbenz), u/q is
/// within 2⁻⁵³ relative, and libm's log is within 1 ulp (≤ 2⁻⁵² relative) of ln q, so
/// widening both ends by 1e-12·(|u/q| + |u|) (≥ 1e-12·|ln q|, far above those errors)
/// encloses the computed L. In f32 the same holds with 2⁻²⁴ for u/q and libm's logf, and the
/// margin [`Real::SIGN_MARGIN`] is 1e-5.
pub(crate) fn s_sign<R: Real>(p: &Params<R>, c: &Consts<R>, x3: R, x3s: R, v: R, vr: R) -> R {
    if v > R::ZERO && vr > R::ZERO {
        let q = v / vr;
        if q >= R::of(0.5) && q <= R::of(2.0) {
            let t = p.lambda2 * (x3 - x3s);
            let u = q - R::ONE;
            let lo = u / q;
            let m = R::of(R::SIGN_MARGIN) * (lo.abs() + u.abs());
            let sa = t - c.a2m * (u + m);
            let sb = t - c.a2m * (lo - m);
            if sa > R::ZERO && sb > R::ZERO {
                return R::ONE;
            }
            if sa < R::ZERO && sb < R::ZERO {
                return -R::ONE;
            }
        }
    }
    s(p, c, x3, x3s, ln_ratio(v, vr))
}

#[cfg(test)]
mod tests {
    use super::{ln_ratio, s, s_sign, Consts};
    use crate::params::Params;
    use crate::real::Real;

    fn class<R: Real>(v: R) -> i8 {
        if v > R::ZERO {
            1
        } else if v < R::ZERO {
            -1
        } else if v == R::ZERO {
            0
        } else {
            2
        }
    }

    /// s_sign has the sign class of s, including states right at s = 0 (where the log
    /// decides) and the exact fallback.
    #[test]
    fn s_sign_has_the_sign_of_s() {
        sign_of_s::<f64>();
        sign_of_s::<f32>();
    }

    fn sign_of_s<R: Real>() {
        let p: Params<R> = Params::default().cast();
        let c = Consts::new(&p);
        let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            R::of((seed >> 11) as f64 / (1u64 << 53) as f64)
        };
        // "Near zero": within a few rounding errors of x3 (about 100 J).
        let tiny = R::of(if R::NAME == "single" { 1e-3 } else { 1e-6 });
        let mut near_zero = 0;
        for i in 0..400_000 {
            let x1 = next() * p.stroke;
            let xr = next() * p.stroke;
            let v = p.A * x1 + p.V0;
            let vr = p.A * xr + p.V0;
            let x3s = next() * R::of(200.0);
            let ln = ln_ratio(v, vr);
            // Every other state sits where λ2·(x3 − x3s) nearly cancels α2/M·ln.
            let x3 = if i % 2 == 0 {
                x3s + c.a2m * ln / p.lambda2 * (R::ONE + (next() - R::of(0.5)) * R::of(1e-9))
            } else {
                x3s + (next() - R::of(0.5)) * R::of(50.0)
            };
            let exact = s(&p, &c, x3, x3s, ln);
            if exact.abs() < tiny {
                near_zero += 1;
            }
            assert_eq!(class(s_sign(&p, &c, x3, x3s, v, vr)), class(exact), "{} x1 {x1:?} xr {xr:?} x3 {x3:?}", R::NAME);
        }
        assert!(near_zero > 1000);
    }
}
