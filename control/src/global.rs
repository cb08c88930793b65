//! Global law, eqs. 10-13 of the paper.
//!
//! s(x1, x3) = λ2·(x3 − x3*) − (α2/M)·ln(V(x1)/V(x1*)) (eq. 11, reading I6) is ∂V2/∂x3,
//! so w2 = −Umax·sgn(s) makes dV2/dt = −β2·(D/M)·x2² + s·R·T0·w ≤ 0 (reading I7).
#![allow(non_snake_case)]

use crate::model::{fl, fl_integral, ln_volume_ratio, x3_star_fl};
use crate::params::Params;
use crate::real::Real;

/// Switching function s(x1, x3) of eq. 11 [J].
pub fn s<R: Real>(p: &Params<R>, x1: R, x3: R, x1_ref: R) -> R {
    s_fl(p, x1, x3, x1_ref, fl(p, x1_ref))
}

/// s of eq. 11 with a given load value fl(x1*) [N] (the adaptive law passes the
/// estimate; [`s`] passes the nominal one, same arithmetic).
pub fn s_fl<R: Real>(p: &Params<R>, x1: R, x3: R, x1_ref: R, fl_ref: R) -> R {
    p.lambda2 * (x3 - x3_star_fl(p, x1_ref, fl_ref)) - p.alpha2 / p.M * ln_volume_ratio(p, x1, x1_ref)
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
    let x3e = x3 - x3_star_fl(p, x1_ref, fl_ref);
    let integral = fl_int + p.A * p.P0 * (x1 - x1_ref)
        - x3 * ln_volume_ratio(p, x1, x1_ref);
    p.alpha2 / p.M * integral + R::of(0.5) * p.beta2 * x2 * x2 + R::of(0.5) * p.lambda2 * x3e * x3e
}

/// Global law w2 = −Umax·sgn(s), sgn(0) = 0 (eq. 10, reading I5) [kg/s].
pub fn w2<R: Real>(p: &Params<R>, s: R) -> R {
    crate::sgn_flow(p.Umax, s)
}
