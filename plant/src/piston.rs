//! Piston and chamber: clutch load, chamber volume, rest equilibrium and the equations of
//! motion (eq. 2).

use crate::{Contact, Params, Plant, Y};

/// Clutch load fl(x1) = Kl·(1 − e^(−Ll·x1)) − Ml·x1 [N] (paper, below eq. 3; values eq. 17).
pub fn fl(p: &Params, x1: f64) -> f64 {
    p.Kl * (1.0 - libm::exp(-p.Ll * x1)) - p.Ml * x1
}

/// Chamber volume V(x1) = A·x1 + V0 [m³] (denominator of eq. 2).
pub fn volume(p: &Params, x1: f64) -> f64 {
    p.A * x1 + p.V0
}

/// x3 of the rest equilibrium at x1 (paper's x3*, reading I2): p·A = fl(x1) + P0·A, so
/// x3 = V(x1)·(fl(x1)/A + P0) [J].
pub fn x3_at_rest(p: &Params, x1: f64) -> f64 {
    volume(p, x1) * (fl(p, x1) / p.A + p.P0)
}

/// Net pneumatic + load force on a piston at rest [N]: −fl(x1) + A·(p − P0) (eq. 2 without D·x2).
pub fn static_force(p: &Params, x1: f64, x3: f64) -> f64 {
    -fl(p, x1) + p.A * x3 / volume(p, x1) - p.A * p.P0
}

impl Plant {
    #[inline]
    pub(crate) fn deriv(&self, t: f64, y: &Y) -> Y {
        let p = &self.p;
        let us = self.supply.fraction(t, p.valve_open_time, p.valve_close_time);
        let ue = self.exhaust.fraction(t, p.valve_open_time, p.valve_close_time);
        let v = volume(p, y[0]);
        let pr = y[2] / v;
        let md = self.flow(pr, us, ue);
        let rt = p.R * p.T0;
        match self.contact {
            Contact::Free => {
                // eq. 2: M·x2' = −fl(x1) + A·x3/(A·x1+V0) − A·P0 − D·x2 (− Coulomb friction).
                let f = -fl(p, y[0]) + p.A * pr - p.A * p.P0 - p.D * y[1] - p.coulomb_friction * self.dir;
                [y[1], f / p.M, rt * md, md]
            }
            _ => [0.0, 0.0, rt * md, md],
        }
    }
}
