//! The control model of eq. 2: clutch load, chamber volume, pressure and the rest
//! equilibrium. (The plant crate has its own, separate model on purpose.)

use crate::params::Params;
use crate::real::Real;

/// Clutch load fl(x1) = Kl·(1 − e^(−Ll·x1)) − Ml·x1 [N] (section II, eq. 17).
/// Actuator spring plus clutch springs, evaluated at the absolute position x1 (reading I1).
pub fn fl<R: Real>(p: &Params<R>, x1: R) -> R {
    p.Kl * (R::ONE - (-p.Ll * x1).exp()) - p.Ml * x1
}

/// Derivative dfl/dx1 = Kl·Ll·e^(−Ll·x1) − Ml [N/m] (appears in eq. 9).
pub fn fl_prime<R: Real>(p: &Params<R>, x1: R) -> R {
    p.Kl * p.Ll * (-p.Ll * x1).exp() - p.Ml
}

/// Antiderivative F(x) = Kl·x + (Kl/Ll)·e^(−Ll·x) − Ml·x²/2 of fl [J] (reading I7, V2 closed form).
pub fn fl_integral<R: Real>(p: &Params<R>, x1: R) -> R {
    p.Kl * x1 + (p.Kl / p.Ll) * (-p.Ll * x1).exp() - R::of(0.5) * p.Ml * x1 * x1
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
    let v = volume(p, x1);
    let vr = volume(p, x1_ref);
    if v > R::ZERO && vr > R::ZERO {
        (v / vr).ln()
    } else {
        R::ZERO
    }
}
