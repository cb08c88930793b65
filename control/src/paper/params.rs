//! Physical and tuning parameters of the paper's appendix, plus sampling settings.
//!
//! Units are SI throughout. `x3 = p·V` is in J (Pa·m³); the paper's "kg m²/s" is a
//! typo (design note, "Units").

use crate::error::{finite, positive, ConfigError};
use crate::real::Real;

/// Every constant of the paper's appendix plus stroke, sample period and the
/// Ω̄1 enlargement factor δ.
///
/// Defaults: the paper's appendix values, except `k` (reading I4) and `delta`
/// (section IV.B suggestion, see the field docs).
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params<R = f64> {
    /// Actuator (piston) area [m²]. Appendix: 12.3e-3.
    pub A: R,
    /// Ambient pressure [Pa] (absolute). Appendix: 1.095e5.
    pub P0: R,
    /// Air temperature [K]. Appendix: 293.
    pub T0: R,
    /// Gas constant of air [J/(kg·K)]. Appendix: 288.
    pub R: R,
    /// Piston mass [kg]. Appendix: 10.
    pub M: R,
    /// Supply pressure [Pa] (absolute). Appendix: 9.5e5. Used by validation and
    /// the stuck-sensor window only; the paper's flow model is ideal ±Umax.
    pub PS: R,
    /// Viscous damping [N·s/m]. Appendix: 2000.
    pub D: R,
    /// Clutch-load term Kl [N] in fl = Kl(1 − e^(−Ll·x1)) − Ml·x1. Appendix and eq. 17: 4000.
    pub Kl: R,
    /// Clutch-load term Ll [1/m]. Appendix and eq. 17: 500.
    pub Ll: R,
    /// Clutch-load term Ml [N/m]. Appendix and eq. 17: 20000.
    pub Ml: R,
    /// Chamber volume at x1 = 0 [m³]. Appendix: 0.148e-3.
    pub V0: R,
    /// Maximum valve mass flow [kg/s]; w ∈ {−Umax, 0, Umax} (eq. 1). Appendix: 0.003.
    pub Umax: R,
    /// Backstepping gain k [1/s] (eq. 5). The appendix prints "382/10"; reading I4 takes
    /// it as 38²/10 = 144.4 (a lost superscript): only that value reproduces the paper's
    /// claim that the local law is the more robust one (stiffness D·k + M·k² of 497 kN/m
    /// against 91 kN/m for 38.2). Default 144.4.
    pub k: R,
    /// Backstepping parameter b [1/s] (eq. 9). Appendix: 10.
    pub b: R,
    /// V1 weight on z1² (eq. 6). Appendix: 400.
    pub alpha1: R,
    /// V1 weight on z2² (eq. 6). Appendix: 0.0027/4 = 6.75e-4.
    pub beta1: R,
    /// V1 weight on z3² (eq. 6). Appendix: 0.01.
    pub lambda1: R,
    /// V2 weight on the load integral (eq. 12) and on ln(V/V*) in s (eq. 11). Appendix: 3.839.
    pub alpha2: R,
    /// V2 weight on x2² (eq. 12). Appendix: 3.839 (the V2 derivative identity needs α2 = β2).
    pub beta2: R,
    /// V2 weight on x̃3² and on x̃3 in s (eqs. 11-12). Appendix: 1.
    pub lambda2: R,
    /// Piston stroke [m]: the operating region O has x1 ∈ [0, stroke] (section II). Default 0.025.
    pub stroke: R,
    /// Sample (and switching) period [s] (section IV.A). Default 1e-3.
    pub Ts: R,
    /// Enlargement δ of Ω̄1 = {|a(z)| ≤ R·T0·Umax·δ} (eqs. 7-8 and section IV.B).
    ///
    /// The paper's δ = 1 gives eps ≈ 1e-6 (3.9e-7 at x1* = 5 mm with k = 144.4) and an Ω1
    /// of only a few µm of position at rest, less than one sample of valve flow, so the
    /// literal combined law is the global law. The paper suggests δ > 1 (section IV.B);
    /// eps grows about as δ². With k = 144.4 (stiffer z3 than k = 38.2, so a given
    /// position offset gives a 5× larger z3) δ = 100 still gives only a ±0.06 mm rest
    /// band at x1* = 13 mm. Default **300**: eps ≈ 1.4e-3 at x1* = 0, 7e-3 at 5 mm,
    /// 1.1e-2 at 10-25 mm, i.e. Ω1 contains rest states up to about ±0.12 mm from x1* at
    /// mid-stroke, slightly wider than the 0.1 mm entry band of the default hysteresis
    /// deactivation, so the last approach into the hold is made by w1 (the closed-loop
    /// tests check that the combined law runs in Local mode near the set point) while w2
    /// still makes the large moves. Inside this enlarged Ω1 the valves can no longer
    /// out-run φ' everywhere, so the paper's local argument is not claimed for it.
    pub delta: R,
}

/// The paper's appendix: the actuator the controller is designed for, and (`clutch-plant` takes
/// them from here) the plant model's nominal values, written once for both.
impl Default for Params<f64> {
    fn default() -> Self {
        Params {
            A: 12.3e-3,
            P0: 1.095e5,
            T0: 293.0,
            R: 288.0,
            M: 10.0,
            PS: 9.5e5,
            D: 2000.0,
            Kl: 4000.0,
            Ll: 500.0,
            Ml: 20000.0,
            V0: 0.148e-3,
            Umax: 0.003,
            k: 144.4,
            b: 10.0,
            alpha1: 400.0,
            beta1: 0.0027 / 4.0,
            lambda1: 0.01,
            alpha2: 3.839,
            beta2: 3.839,
            lambda2: 1.0,
            stroke: 0.025,
            Ts: 1e-3,
            delta: 300.0,
        }
    }
}

impl<R: Real> Params<R> {
    /// The same parameters in another float type (each rounded to the nearest value).
    pub fn cast<S: Real>(&self) -> Params<S> {
        Params {
            A: S::of(self.A.to_f64()),
            P0: S::of(self.P0.to_f64()),
            T0: S::of(self.T0.to_f64()),
            R: S::of(self.R.to_f64()),
            M: S::of(self.M.to_f64()),
            PS: S::of(self.PS.to_f64()),
            D: S::of(self.D.to_f64()),
            Kl: S::of(self.Kl.to_f64()),
            Ll: S::of(self.Ll.to_f64()),
            Ml: S::of(self.Ml.to_f64()),
            V0: S::of(self.V0.to_f64()),
            Umax: S::of(self.Umax.to_f64()),
            k: S::of(self.k.to_f64()),
            b: S::of(self.b.to_f64()),
            alpha1: S::of(self.alpha1.to_f64()),
            beta1: S::of(self.beta1.to_f64()),
            lambda1: S::of(self.lambda1.to_f64()),
            alpha2: S::of(self.alpha2.to_f64()),
            beta2: S::of(self.beta2.to_f64()),
            lambda2: S::of(self.lambda2.to_f64()),
            stroke: S::of(self.stroke.to_f64()),
            Ts: S::of(self.Ts.to_f64()),
            delta: S::of(self.delta.to_f64()),
        }
    }

    /// Reject NaN/Inf anywhere, non-positive masses, areas, volumes, flows, periods,
    /// pressures, temperatures, gains and weights, a zero stroke and a supply pressure
    /// not above ambient. The error names the field (`params.<name>`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("params.A", self.A)?;
        positive("params.P0", self.P0)?;
        positive("params.T0", self.T0)?;
        positive("params.R", self.R)?;
        positive("params.M", self.M)?;
        positive("params.PS", self.PS)?;
        if self.PS <= self.P0 {
            return Err(ConfigError::new("params.PS", "must be > P0 (supply above ambient)"));
        }
        crate::error::non_negative("params.D", self.D)?;
        finite("params.Kl", self.Kl)?;
        positive("params.Ll", self.Ll)?;
        finite("params.Ml", self.Ml)?;
        positive("params.V0", self.V0)?;
        positive("params.Umax", self.Umax)?;
        positive("params.k", self.k)?;
        crate::error::non_negative("params.b", self.b)?;
        // V1 and V2 must be positive definite (eps scales z by sqrt(weight/2)).
        positive("params.alpha1", self.alpha1)?;
        positive("params.beta1", self.beta1)?;
        positive("params.lambda1", self.lambda1)?;
        positive("params.alpha2", self.alpha2)?;
        positive("params.beta2", self.beta2)?;
        positive("params.lambda2", self.lambda2)?;
        positive("params.stroke", self.stroke)?;
        positive("params.Ts", self.Ts)?;
        positive("params.delta", self.delta)?;
        // Derived quantities used in divisions must be finite too (huge but finite inputs).
        if !(self.R * self.T0 * self.Umax * self.delta).is_finite() {
            return Err(ConfigError::new("params.delta", "R*T0*Umax*delta overflows"));
        }
        if !(self.A * self.stroke + self.V0).is_finite() {
            return Err(ConfigError::new("params.stroke", "A*stroke+V0 overflows"));
        }
        Ok(())
    }
}
