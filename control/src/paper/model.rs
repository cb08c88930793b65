//! The control model of eq. 2: clutch load, chamber volume, pressure and the rest
//! equilibrium. (The plant crate has its own, separate model on purpose.)

use crate::params::Params;
use crate::real::Real;

/// Clutch load fl(x1) = Kl·(1 − e^(−Ll·x1)) − Ml·x1 [N] (section II, eq. 17).
/// Actuator spring plus clutch springs, evaluated at the absolute position x1 (reading I1).
pub fn fl<R: Real>(p: &Params<R>, x1: R) -> R {
    fl_e(p, x1, exp_load(p, x1))
}

/// e^(−Ll·x), the one exponential of the load curve: the step computes it once per position
/// and hands it to [`fl_e`] and [`fl_integral_e`].
pub fn exp_load<R: Real>(p: &Params<R>, x: R) -> R {
    (-p.Ll * x).exp()
}

/// fl(x) with e = [`exp_load`]`(x)` given.
pub fn fl_e<R: Real>(p: &Params<R>, x: R, e: R) -> R {
    p.Kl * (R::ONE - e) - p.Ml * x
}

/// Derivative dfl/dx1 = Kl·Ll·e^(−Ll·x1) − Ml [N/m] (appears in eq. 9).
pub fn fl_prime<R: Real>(p: &Params<R>, x1: R) -> R {
    p.Kl * p.Ll * exp_load(p, x1) - p.Ml
}

/// Antiderivative F(x) = Kl·x + (Kl/Ll)·e^(−Ll·x) − Ml·x²/2 of fl [J] (reading I7, V2 closed form).
pub fn fl_integral<R: Real>(p: &Params<R>, x1: R) -> R {
    fl_integral_e(p, &Consts::new(p), x1, exp_load(p, x1))
}

/// F(x) with e = [`exp_load`]`(x)` and the parameter quotients given.
pub fn fl_integral_e<R: Real>(p: &Params<R>, c: &Consts<R>, x: R, e: R) -> R {
    p.Kl * x + c.kl_ll * e - c.half_ml * x * x
}

/// Chamber volume V(x1) = A·x1 + V0 [m³] (eq. 2).
pub fn volume<R: Real>(p: &Params<R>, x1: R) -> R {
    p.A * x1 + p.V0
}

/// Chamber pressure p = x3 / V(x1) [Pa] from the accumulated air x3 [J] (eq. 15 inverted).
/// Returns 0 when the volume is not positive (outside any physical state) instead of
/// dividing by zero.
pub fn pressure<R: Real>(p: &Params<R>, x1: R, x3: R) -> R {
    let v = volume(p, x1);
    if v > R::ZERO {
        x3 / v
    } else {
        R::ZERO
    }
}

/// Rest equilibrium x3*(x1*) = (A·x1* + V0)/A · (fl(x1*) + A·P0) [J] (eq. 3, reading I2):
/// the air that holds the piston still at x1* against load and ambient pressure.
pub fn x3_star<R: Real>(p: &Params<R>, x1_ref: R) -> R {
    x3_star_fl(p, x1_ref, fl(p, x1_ref))
}

/// x3*(x1*) for a given load value fl(x1*) [N] (the adaptive laws pass the estimate).
pub fn x3_star_fl<R: Real>(p: &Params<R>, x1_ref: R, fl_ref: R) -> R {
    volume(p, x1_ref) / p.A * (fl_ref + p.A * p.P0)
}

/// Right-hand side of eq. 2 in absolute coordinates (reading I1):
/// returns (x1', x2', x3') for the flow w [kg/s].
pub fn dynamics<R: Real>(p: &Params<R>, x: [R; 3], w: R) -> [R; 3] {
    let [x1, x2, x3] = x;
    let v = volume(p, x1);
    let x2dot = (-fl(p, x1) + p.A * x3 / v - p.A * p.P0 - p.D * x2) / p.M;
    [x2, x2dot, p.R * p.T0 * w]
}

/// ln(V(x1)/V(x1*)) guarded against non-positive volumes (returns 0 there).
pub(crate) fn ln_volume_ratio<R: Real>(p: &Params<R>, x1: R, x1_ref: R) -> R {
    ln_ratio(volume(p, x1), volume(p, x1_ref))
}

/// ln(v/vr) of two volumes, 0 if one is not positive.
pub fn ln_ratio<R: Real>(v: R, vr: R) -> R {
    if v > R::ZERO && vr > R::ZERO {
        (v / vr).ln()
    } else {
        R::ZERO
    }
}

/// Products and quotients of parameters that the laws use every sample (D·k, A·P0, α2/M, …),
/// computed once when the controller is built. Each is the same rounded operation the
/// equation writes, so using it gives the equation's bits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Consts<R = f64> {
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
    /// The products and quotients of `p`.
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
