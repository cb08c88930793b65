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
use libm::{exp, log};

/// Products and quotients of parameters that the formulas recompute every sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Consts {
    /// D·k (bracket of eq. 5).
    pub dk: f64,
    /// A·P0.
    pub ap0: f64,
    /// M·k (bracket of eq. 5).
    pub mk: f64,
    /// α2/M (eqs. 11-12).
    pub a2m: f64,
    /// Kl/Ll (antiderivative F).
    pub kl_ll: f64,
    /// 0.5·Ml (antiderivative F).
    pub half_ml: f64,
    /// 0.5·β2 (eq. 12).
    pub half_b2: f64,
    /// 0.5·λ2 (eq. 12).
    pub half_l2: f64,
    /// 1.05·P0 and 0.95·PS (stuck-pressure window).
    pub stuck_lo: f64,
    pub stuck_hi: f64,
}

impl Consts {
    pub fn new(p: &Params) -> Consts {
        Consts {
            dk: p.D * p.k,
            ap0: p.A * p.P0,
            mk: p.M * p.k,
            a2m: p.alpha2 / p.M,
            kl_ll: p.Kl / p.Ll,
            half_ml: 0.5 * p.Ml,
            half_b2: 0.5 * p.beta2,
            half_l2: 0.5 * p.lambda2,
            stuck_lo: 1.05 * p.P0,
            stuck_hi: 0.95 * p.PS,
        }
    }
}

/// Everything that depends only on the clamped set point x1* (and the configuration).
/// Two parts: eps and V(x1*) (cheap, always), and the load terms fl, e^(−Ll·x1*), x3* at x1*
/// (one exp), computed on first use after x1* changed ([`SetPoint::load`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SetPoint {
    /// x1*.to_bits() the values belong to (meaningful only if `valid`).
    key: u64,
    valid: bool,
    load_valid: bool,
    /// eps(x1*) from the table.
    pub eps: f64,
    /// V(x1*).
    pub vr: f64,
    /// V(x1*)/A.
    pub vr_a: f64,
    /// Nominal fl(x1*) (valid after [`SetPoint::load`]).
    pub fl: f64,
    /// e^(−Ll·x1*) (valid after [`SetPoint::load`]); F(x1*) =
    /// [`fl_integral_e`]`(x1*, e)` is computed from it only where V2 needs it.
    pub e: f64,
    /// Nominal x3*(x1*) (valid after [`SetPoint::load`]).
    pub x3s: f64,
}

impl SetPoint {
    /// An empty cache (the next [`SetPoint::update`] computes).
    pub const INVALID: SetPoint = SetPoint {
        key: 0,
        valid: false,
        load_valid: false,
        eps: 0.0,
        vr: 0.0,
        vr_a: 0.0,
        fl: 0.0,
        e: 0.0,
        x3s: 0.0,
    };

    /// Make the cache hold eps and V for `xr` (recomputed only if its bits changed; the
    /// load part is then invalid until [`SetPoint::load`]).
    pub fn update(&mut self, p: &Params, table: &EpsTable, xr: f64) {
        if self.valid && self.key == xr.to_bits() {
            return;
        }
        let vr = p.A * xr + p.V0;
        *self = SetPoint {
            key: xr.to_bits(),
            valid: true,
            load_valid: false,
            eps: table.eval(xr),
            vr,
            vr_a: vr / p.A,
            fl: 0.0,
            e: 0.0,
            x3s: 0.0,
        };
    }

    /// Make fl, e^(−Ll·x1*) and x3* at the cached x1* valid (one exp if not yet computed).
    pub fn load(&mut self, p: &Params, c: &Consts) {
        if self.load_valid {
            return;
        }
        let xr = f64::from_bits(self.key);
        let e = exp(-p.Ll * xr);
        let fl = fl_e(p, xr, e);
        self.fl = fl;
        self.e = e;
        self.x3s = self.vr_a * (fl + c.ap0);
        self.load_valid = true;
    }
}

/// fl(x) = Kl·(1 − e) − Ml·x with e = e^(−Ll·x) (same operations as [`crate::model::fl`]).
pub(crate) fn fl_e(p: &Params, x: f64, e: f64) -> f64 {
    p.Kl * (1.0 - e) - p.Ml * x
}

/// F(x) = Kl·x + (Kl/Ll)·e − Ml·x²/2 with e = e^(−Ll·x) (as [`crate::model::fl_integral`]).
pub(crate) fn fl_integral_e(p: &Params, c: &Consts, x: f64, e: f64) -> f64 {
    p.Kl * x + c.kl_ll * e - c.half_ml * x * x
}

/// e^(−Ll·x1) (shared by fl(x1) and F(x1)).
pub(crate) fn exp_x1(p: &Params, x1: f64) -> f64 {
    exp(-p.Ll * x1)
}

/// ln(V(x1)/V(x1*)), 0 if a volume is not positive (as `model::ln_volume_ratio`), with the
/// volumes given.
pub(crate) fn ln_ratio(v: f64, vr: f64) -> f64 {
    if v > 0.0 && vr > 0.0 {
        log(v / vr)
    } else {
        0.0
    }
}

/// Nominal antiderivative F(x1*) from the cache (same operations as before: [`fl_integral_e`]
/// with the cached e^(−Ll·x1*)); only after [`SetPoint::load`].
pub(crate) fn setpoint_F(p: &Params, c: &Consts, sp: &SetPoint) -> f64 {
    fl_integral_e(p, c, f64::from_bits(sp.key), sp.e)
}

/// z of eq. 5 ([`crate::local::z_fl`], same operations) with V(x1) given.
#[allow(clippy::too_many_arguments)]
pub(crate) fn z(p: &Params, c: &Consts, x1: f64, x2: f64, x3: f64, xr: f64, v: f64, fl_x1: f64) -> crate::local::Z {
    let z1 = x1 - xr;
    let z2 = x2 + p.k * z1;
    let bracket = fl_x1 - c.dk * z1 + c.ap0 - c.mk * z2;
    let z3 = x3 - v / p.A * bracket;
    crate::local::Z { z1, z2, z3 }
}

/// s of eq. 11 ([`crate::global::s_fl`], same operations) with x3*(x1*) and the log given.
pub(crate) fn s(p: &Params, c: &Consts, x3: f64, x3s: f64, ln: f64) -> f64 {
    p.lambda2 * (x3 - x3s) - c.a2m * ln
}

/// V2 of eq. 12 ([`crate::global::V2_fl`], same operations) with x3*(x1*), the load
/// integral and the log given.
#[allow(clippy::too_many_arguments)]
pub(crate) fn V2(c: &Consts, x1: f64, x2: f64, x3: f64, xr: f64, x3s: f64, fl_int: f64, ln: f64) -> f64 {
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
/// encloses the computed L.
pub(crate) fn s_sign(p: &Params, c: &Consts, x3: f64, x3s: f64, v: f64, vr: f64) -> f64 {
    if v > 0.0 && vr > 0.0 {
        let q = v / vr;
        if (0.5..=2.0).contains(&q) {
            let t = p.lambda2 * (x3 - x3s);
            let u = q - 1.0;
            let lo = u / q;
            let m = 1e-12 * (libm::fabs(lo) + libm::fabs(u));
            let sa = t - c.a2m * (u + m);
            let sb = t - c.a2m * (lo - m);
            if sa > 0.0 && sb > 0.0 {
                return 1.0;
            }
            if sa < 0.0 && sb < 0.0 {
                return -1.0;
            }
        }
    }
    s(p, c, x3, x3s, ln_ratio(v, vr))
}

#[cfg(test)]
mod tests {
    use super::{ln_ratio, s, s_sign, Consts};
    use crate::params::Params;

    fn class(v: f64) -> i8 {
        if v > 0.0 {
            1
        } else if v < 0.0 {
            -1
        } else if v == 0.0 {
            0
        } else {
            2
        }
    }

    /// s_sign has the sign class of s, including states right at s = 0 (where the log
    /// decides) and the exact fallback.
    #[test]
    fn s_sign_has_the_sign_of_s() {
        let p = Params::default();
        let c = Consts::new(&p);
        let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut near_zero = 0;
        for i in 0..400_000 {
            let x1 = next() * p.stroke;
            let xr = next() * p.stroke;
            let v = p.A * x1 + p.V0;
            let vr = p.A * xr + p.V0;
            let x3s = next() * 200.0;
            let ln = ln_ratio(v, vr);
            // Every other state sits where λ2·(x3 − x3s) nearly cancels α2/M·ln.
            let x3 = if i % 2 == 0 {
                x3s + c.a2m * ln / p.lambda2 * (1.0 + (next() - 0.5) * 1e-9)
            } else {
                x3s + (next() - 0.5) * 50.0
            };
            let exact = s(&p, &c, x3, x3s, ln);
            if libm::fabs(exact) < 1e-6 {
                near_zero += 1;
            }
            assert_eq!(class(s_sign(&p, &c, x3, x3s, v, vr)), class(exact), "x1 {x1} xr {xr} x3 {x3}");
        }
        assert!(near_zero > 1000);
    }
}
