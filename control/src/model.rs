//! The control model of eq. 2: clutch load, chamber volume, pressure and the rest
//! equilibrium. (The plant crate has its own, separate model on purpose.)

use crate::params::Params;
use libm::{exp, log};

/// Clutch load fl(x1) = Kl·(1 − e^(−Ll·x1)) − Ml·x1 [N] (section II, eq. 17).
/// Actuator spring plus clutch springs, evaluated at the absolute position x1 (reading I1).
pub fn fl(p: &Params, x1: f64) -> f64 {
    p.Kl * (1.0 - exp(-p.Ll * x1)) - p.Ml * x1
}

/// Derivative dfl/dx1 = Kl·Ll·e^(−Ll·x1) − Ml [N/m] (appears in eq. 9).
pub fn fl_prime(p: &Params, x1: f64) -> f64 {
    p.Kl * p.Ll * exp(-p.Ll * x1) - p.Ml
}

/// Antiderivative F(x) = Kl·x + (Kl/Ll)·e^(−Ll·x) − Ml·x²/2 of fl [J] (reading I7, V2 closed form).
pub fn fl_integral(p: &Params, x1: f64) -> f64 {
    p.Kl * x1 + (p.Kl / p.Ll) * exp(-p.Ll * x1) - 0.5 * p.Ml * x1 * x1
}

/// Chamber volume V(x1) = A·x1 + V0 [m³] (eq. 2).
pub fn volume(p: &Params, x1: f64) -> f64 {
    p.A * x1 + p.V0
}

/// Chamber pressure p = x3 / V(x1) [Pa] from the accumulated air x3 [J] (eq. 15 inverted).
/// Returns 0 when the volume is not positive (outside any physical state) instead of
/// dividing by zero.
pub fn pressure(p: &Params, x1: f64, x3: f64) -> f64 {
    let v = volume(p, x1);
    if v > 0.0 {
        x3 / v
    } else {
        0.0
    }
}

/// Rest equilibrium x3*(x1*) = (A·x1* + V0)/A · (fl(x1*) + A·P0) [J] (eq. 3, reading I2):
/// the air that holds the piston still at x1* against load and ambient pressure.
pub fn x3_star(p: &Params, x1_ref: f64) -> f64 {
    x3_star_fl(p, x1_ref, fl(p, x1_ref))
}

/// x3*(x1*) for a given load value fl(x1*) [N] (the adaptive laws pass the estimate).
pub fn x3_star_fl(p: &Params, x1_ref: f64, fl_ref: f64) -> f64 {
    volume(p, x1_ref) / p.A * (fl_ref + p.A * p.P0)
}

/// Right-hand side of eq. 2 in absolute coordinates (reading I1):
/// returns (x1', x2', x3') for the flow w [kg/s].
pub fn dynamics(p: &Params, x: [f64; 3], w: f64) -> [f64; 3] {
    let [x1, x2, x3] = x;
    let v = volume(p, x1);
    let x2dot = (-fl(p, x1) + p.A * x3 / v - p.A * p.P0 - p.D * x2) / p.M;
    [x2, x2dot, p.R * p.T0 * w]
}

/// ln(V(x1)/V(x1*)) guarded against non-positive volumes (returns 0 there).
pub(crate) fn ln_volume_ratio(p: &Params, x1: f64, x1_ref: f64) -> f64 {
    let v = volume(p, x1);
    let vr = volume(p, x1_ref);
    if v > 0.0 && vr > 0.0 {
        log(v / vr)
    } else {
        0.0
    }
}
