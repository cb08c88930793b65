//! Local (backstepping) law, eqs. 4-9 of the paper.
//!
//! Coordinates: z1 = x1 − x1*, z2 = x2 + k·z1, z3 = x3 − φ(x1, x2) where
//! φ = V(x1)/A · (fl(x1) − D·k·z1 + A·P0 − M·k·z2) is the air that would make the
//! (z1, z2) subsystem z2' = −k²·z1 − (D/M)·z2 (reading I8). The law drives z3 to zero
//! with the only inputs the valves allow, w = −Umax·sgn(z3).
//!
//! Note (design note, "Numbers that follow"): with the appendix numbers the (z1, z2)
//! part of dV1/dt is not negative definite (α1 − β1·k² is far from zero), so the paper's
//! local exponential stability proof does not follow exactly. The law converges in
//! simulation (see the closed-loop tests); nothing more is claimed here.
#![allow(non_snake_case)]

use crate::model::{fl, fl_prime, volume, Consts};
use crate::params::Params;
use crate::real::Real;

/// Backstepping coordinates (z1 [m], z2 [m/s], z3 [J]) of eq. 5.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Z<R = f64> {
    /// Position error z1 = x1 − x1* [m].
    pub z1: R,
    /// z2 = x2 + k·z1 [m/s].
    pub z2: R,
    /// z3 = x3 − φ(x1, x2) [J].
    pub z3: R,
}

/// The bracket g = fl(x1) − D·k·z1 + A·P0 − M·k·z2 [N] of eqs. 5 and 9, with the products
/// D·k, A·P0 and M·k given.
fn bracket<R: Real>(dk: R, ap0: R, mk: R, fl_x1: R, z1: R, z2: R) -> R {
    fl_x1 - dk * z1 + ap0 - mk * z2
}

/// z(x) of eq. 5 for the absolute state (x1, x2, x3) and reference x1*.
pub fn z<R: Real>(p: &Params<R>, x1: R, x2: R, x3: R, x1_ref: R) -> Z<R> {
    z_fl(p, x1, x2, x3, x1_ref, fl(p, x1))
}

/// z(x) of eq. 5 with a given load value fl(x1) [N] (the adaptive law passes the
/// estimated load; [`z`] passes the nominal one, same arithmetic).
pub fn z_fl<R: Real>(p: &Params<R>, x1: R, x2: R, x3: R, x1_ref: R, fl_x1: R) -> Z<R> {
    z_with(p, &Consts::new(p), x1, x2, x3, x1_ref, volume(p, x1), fl_x1)
}

/// Eq. 5 itself, with the parameter products `c`, V(x1) = `v` and fl(x1) = `fl_x1` given
/// (the controller's step computes each once per sample).
#[allow(clippy::too_many_arguments)]
pub fn z_with<R: Real>(p: &Params<R>, c: &Consts<R>, x1: R, x2: R, x3: R, x1_ref: R, v: R, fl_x1: R) -> Z<R> {
    let z1 = x1 - x1_ref;
    let z2 = x2 + p.k * z1;
    let z3 = x3 - v / p.A * bracket(c.dk, c.ap0, c.mk, fl_x1, z1, z2);
    Z { z1, z2, z3 }
}

/// Lyapunov function V1(z) = α1/2·z1² + β1/2·z2² + λ1/2·z3² (eq. 6).
pub fn V1<R: Real>(p: &Params<R>, z: &Z<R>) -> R {
    R::of(0.5) * (p.alpha1 * z.z1 * z.z1 + p.beta1 * z.z2 * z.z2 + p.lambda1 * z.z3 * z.z3)
}

/// a(z) of eq. 9 [J/s], with x1 = x1* + z1 and x2 = z2 − k·z1.
///
/// a = −b·z3 − β1·A·z2/(λ1·M·V) + φ', where φ' is the time derivative of the
/// stabilising air φ along eq. 2; hence z3' = R·T0·w − a(z) − b·z3 − β1·A·z2/(λ1·M·V)
/// (reading I8). Ω̄1 = {|a| ≤ R·T0·Umax·δ} is where the valves can out-run φ'.
/// Returns +Inf if V(x1) ≤ 0 (no physical state), so such points count as outside Ω̄1.
pub fn a<R: Real>(p: &Params<R>, x1_ref: R, z: &Z<R>) -> R {
    let Z { z1, z2, z3 } = *z;
    let x1 = x1_ref + z1;
    let v = volume(p, x1);
    if v <= R::ZERO {
        return R::INFINITY;
    }
    let x2 = z2 - p.k * z1;
    // The three products only: building the eps table evaluates a() some 3·10⁵ times.
    let g = bracket(p.D * p.k, p.A * p.P0, p.M * p.k, fl(p, x1), z1, z2);
    // z2' = A·z3/(M·V) − k²·z1 − (D/M)·z2 (reading I8).
    let z2dot = p.A * z3 / (p.M * v) - p.k * p.k * z1 - p.D / p.M * z2;
    -p.b * z3 - p.beta1 * p.A * z2 / (p.lambda1 * p.M * v)
        + x2 * g
        + v / p.A * x2 * (fl_prime(p, x1) - p.D * p.k)
        - p.M * p.k * v / p.A * z2dot
}

/// Local law w1 = −Umax·sgn(z3), with sgn(0) = 0 (eq. 4, reading I5) [kg/s].
pub fn w1<R: Real>(p: &Params<R>, z3: R) -> R {
    crate::sgn_flow(p.Umax, z3)
}
