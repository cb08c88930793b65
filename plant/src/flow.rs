//! Valve flow: the ideal law (eq. 2) and the isentropic orifice law, per valve and net.

use crate::{FlowModel, Params, Plant};

/// Ratio of specific heats of air used by the orifice law.
pub const GAMMA: f64 = 1.4;
/// Pressure ratio (downstream/upstream) above which the orifice law is linearised in the
/// pressure difference (laminar region, as in Simscape's pneumatic orifices), so that the flow law
/// is Lipschitz at zero pressure difference: no infinite derivative for the integrator, and the
/// chamber pressure approaches P0 or PS exponentially instead of overshooting.
pub const LAMINAR_RATIO: f64 = 0.999;

pub(crate) fn psi(r: f64) -> f64 {
    // sqrt(r^(2/γ) − r^((γ+1)/γ)) = sqrt(a·(a − r)) with a = r^(1/γ).
    let a = libm::pow(r, 1.0 / GAMMA);
    let v = a * (a - r);
    if v > 0.0 {
        libm::sqrt(v)
    } else {
        0.0
    }
}

/// Critical pressure ratio (2/(γ+1))^(γ/(γ−1)) ≈ 0.5283 of the isentropic orifice law.
pub fn critical_ratio() -> f64 {
    libm::pow(2.0 / (GAMMA + 1.0), GAMMA / (GAMMA - 1.0))
}

/// Normalised isentropic orifice flow factor φ(r) ∈ [0, 1], r = p_down/p_up.
///
/// Standard isentropic (Saint-Venant–Wantzel) nozzle equation with γ = 1.4:
/// mdot = Cd·Ao·p_up·sqrt(2γ/((γ−1)·R·T))·sqrt(r^(2/γ) − r^((γ+1)/γ)) for r > r_c (unchoked),
/// and its value at r_c for r <= r_c (choked). φ is that flow divided by the choked flow, so the
/// valve mass flow is `capacity · (p_up/PS) · φ(r)` where `capacity` is the choked flow at p_up = PS
/// (isothermal: T_up = T0 on both sides). For r > [`LAMINAR_RATIO`] φ is linear in (1 − r),
/// matching the value at LAMINAR_RATIO (laminar region, keeps the law Lipschitz).
pub fn orifice_flow_factor(r: f64) -> f64 {
    let rc = critical_ratio();
    phi(r, rc, psi(rc), psi(LAMINAR_RATIO) / psi(rc))
}

#[inline]
pub(crate) fn phi(r: f64, rc: f64, psi_c: f64, phi_lam: f64) -> f64 {
    if r <= rc {
        1.0
    } else if r >= 1.0 {
        0.0
    } else if r >= LAMINAR_RATIO {
        phi_lam * (1.0 - r) / (1.0 - LAMINAR_RATIO)
    } else {
        psi(r) / psi_c
    }
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct Consts {
    pub(crate) rc: f64,
    pub(crate) psi_c: f64,
    pub(crate) phi_lam: f64,
}

impl Plant {
    #[inline]
    pub(crate) fn flow(&self, pr: f64, us: f64, ue: f64) -> f64 {
        let p = &self.p;
        match p.flow_model {
            FlowModel::Ideal => p.Umax * (us - ue),
            FlowModel::Orifice => {
                let mut m = 0.0;
                if us > 0.0 {
                    m += us * self.orifice(p.supply_capacity, p.PS, pr);
                }
                if ue > 0.0 {
                    m += ue * self.orifice(p.exhaust_capacity, p0_of(p), pr);
                }
                m
            }
        }
    }

    /// Signed orifice flow from a reservoir at `pres` into the chamber at `pr` [kg/s].
    #[inline]
    fn orifice(&self, cap: f64, pres: f64, pr: f64) -> f64 {
        let ps = self.p.PS;
        if pres >= pr {
            if pres <= 0.0 {
                return 0.0;
            }
            let r = if pr > 0.0 { pr / pres } else { 0.0 };
            cap * (pres / ps) * phi(r, self.k.rc, self.k.psi_c, self.k.phi_lam)
        } else {
            let r = if pres > 0.0 { pres / pr } else { 0.0 };
            -cap * (pr / ps) * phi(r, self.k.rc, self.k.psi_c, self.k.phi_lam)
        }
    }

    /// takes effect exactly now).
    pub fn mass_flow(&self) -> f64 {
        let (us, ue) = self.valve_openings();
        self.flow(self.pressure(), us, ue)
    }
}

#[inline]
fn p0_of(p: &Params) -> f64 {
    p.P0
}
