//! Global law, eqs. 10-13 of the paper.
//!
//! s(x1, x3) = λ2·(x3 − x3*) − (α2/M)·ln(V(x1)/V(x1*)) (eq. 11, reading I6) is ∂V2/∂x3,
//! so w2 = −Umax·sgn(s) makes dV2/dt = −β2·(D/M)·x2² + s·R·T0·w ≤ 0 (reading I7).
#![allow(non_snake_case)]

use crate::model::{fl, fl_integral, ln_ratio, ln_volume_ratio, x3_star_fl, Consts};
use crate::params::Params;
use crate::real::Real;

/// Switching function s(x1, x3) of eq. 11 [J].
pub fn s<R: Real>(p: &Params<R>, x1: R, x3: R, x1_ref: R) -> R {
    s_fl(p, x1, x3, x1_ref, fl(p, x1_ref))
}

/// s of eq. 11 with a given load value fl(x1*) [N] (the adaptive law passes the
/// estimate; [`s`] passes the nominal one, same arithmetic).
pub fn s_fl<R: Real>(p: &Params<R>, x1: R, x3: R, x1_ref: R, fl_ref: R) -> R {
    s_with(p, &Consts::new(p), x3, x3_star_fl(p, x1_ref, fl_ref), ln_volume_ratio(p, x1, x1_ref))
}

/// Eq. 11 itself, with the parameter products `c`, x3*(x1*) = `x3s` and
/// ln(V(x1)/V(x1*)) = `ln` given (the controller's step computes each once per sample).
pub fn s_with<R: Real>(p: &Params<R>, c: &Consts<R>, x3: R, x3s: R, ln: R) -> R {
    p.lambda2 * (x3 - x3s) - c.a2m * ln
}

/// Lyapunov function V2 of eq. 12 in closed form (reading I7), the current x3 held
/// inside the integral:
/// V2 = (α2/M)·[F(x1) − F(x1*) + A·P0·(x1 − x1*) − x3·ln(V(x1)/V(x1*))]
///      + β2/2·x2² + λ2/2·(x3 − x3*)², with F the antiderivative of fl.
pub fn V2<R: Real>(p: &Params<R>, x1: R, x2: R, x3: R, x1_ref: R) -> R {
    V2_fl(p, x1, x2, x3, x1_ref, fl(p, x1_ref), fl_integral(p, x1) - fl_integral(p, x1_ref))
}

/// V2 of eq. 12 with a given load value fl(x1*) [N] and load integral
/// ∫_{x1*}^{x1} fl [J] (the adaptive law passes the estimate; [`V2`] the nominal one).
pub fn V2_fl<R: Real>(p: &Params<R>, x1: R, x2: R, x3: R, x1_ref: R, fl_ref: R, fl_int: R) -> R {
    let (x3s, ln) = (x3_star_fl(p, x1_ref, fl_ref), ln_volume_ratio(p, x1, x1_ref));
    V2_with(&Consts::new(p), x1, x2, x3, x1_ref, x3s, fl_int, ln)
}

/// Eq. 12 itself, with x3*(x1*) = `x3s`, the load integral and ln(V(x1)/V(x1*)) = `ln` given.
#[allow(clippy::too_many_arguments)]
pub fn V2_with<R: Real>(c: &Consts<R>, x1: R, x2: R, x3: R, x1_ref: R, x3s: R, fl_int: R, ln: R) -> R {
    let x3e = x3 - x3s;
    let integral = fl_int + c.ap0 * (x1 - x1_ref) - x3 * ln;
    c.a2m * integral + c.half_b2 * x2 * x2 + c.half_l2 * x3e * x3e
}

/// Global law w2 = −Umax·sgn(s), sgn(0) = 0 (eq. 10, reading I5) [kg/s].
pub fn w2<R: Real>(p: &Params<R>, s: R) -> R {
    crate::sgn_flow(p.Umax, s)
}

/// The sign class of s (eq. 11) for the valve decision, without the logarithm when that is
/// possible: returns a value with the same sign as [`s_with`]`(x3, x3s, ln_ratio(v, vr))` (> 0,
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
pub fn s_sign<R: Real>(p: &Params<R>, c: &Consts<R>, x3: R, x3s: R, v: R, vr: R) -> R {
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
    s_with(p, c, x3, x3s, ln_ratio(v, vr))
}

#[cfg(test)]
mod tests {
    use super::{s_with, s_sign};
    use crate::model::{ln_ratio, Consts};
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
            let exact = s_with(&p, &c, x3, x3s, ln);
            if exact.abs() < tiny {
                near_zero += 1;
            }
            assert_eq!(class(s_sign(&p, &c, x3, x3s, v, vr)), class(exact), "{} x1 {x1:?} xr {xr:?} x3 {x3:?}", R::NAME);
        }
        assert!(near_zero > 1000);
    }
}
