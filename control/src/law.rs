//! Law: w from the state. The paper's local law (eqs. 4-9), global law (eqs. 10-13) and
//! their combination (eq. 14), or the PWM + PID baseline ([`crate::pwm`]).
//!
//! Evaluated lazily: what this sample's decision does not need is not computed (NaN stands
//! for "not computed"), and e^(−Ll·x1), V(x1) and ln(V(x1)/V(x1*)) are computed once and
//! handed to the equations ([`local::z_with`], [`global::s_with`], [`global::V2_with`]),
//! the x1*-only terms coming from the set-point cache. That keeps the M4F step cheap with
//! the equations written once.
#![allow(non_snake_case)]

use crate::load::{LoadModel, LoadState, Points};
use crate::model::{self, Consts};
use crate::params::Params;
use crate::pwm::{PwmGains, PwmPid};
use crate::real::Real;
use crate::reference::SetPoint;
use crate::{global, local, Mode};

/// Which law computes w.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i32)]
pub enum Law {
    /// Eq. 14: w1 inside Ω1 = {V1 ≤ eps(x1*)}, w2 elsewhere.
    Combined = 0,
    /// Eq. 4 everywhere.
    Local = 1,
    /// Eq. 10 everywhere.
    Global = 2,
    /// PWM + PID baseline ([`crate::pwm`]): not the paper's; the common industrial approach,
    /// for comparison. Ignores the deactivation rule, the boundary layer and the load
    /// estimate (it has its own dead band and integrator).
    PwmPid = 3,
}

impl Law {
    /// From the integer code (FMI Integer/Enumeration).
    pub fn from_i32(v: i32) -> Option<Law> {
        match v {
            0 => Some(Law::Combined),
            1 => Some(Law::Local),
            2 => Some(Law::Global),
            3 => Some(Law::PwmPid),
            _ => None,
        }
    }
}

/// The state the laws see this sample.
#[derive(Clone, Copy, Debug)]
pub struct LawInput<R> {
    /// Position [m].
    pub x1: R,
    /// Velocity estimate [m/s].
    pub x2: R,
    /// Air [J].
    pub x3: R,
    /// Set point [m].
    pub xr: R,
    /// V(x1) [m³].
    pub v_x1: R,
}

/// What this sample's decision needs.
#[derive(Clone, Copy, Debug)]
pub struct Needs {
    /// The switching variable (for w, or for the boundary layer).
    pub sw: bool,
    /// V1 and V2 whatever the decision (full outputs, or the Lyapunov deactivation).
    pub lyapunov: bool,
    /// The exact s (the boundary layer reads its value, not only its sign).
    pub s_value: bool,
}

/// What the laws computed (NaN: not needed this sample).
#[derive(Clone, Copy, Debug)]
pub struct Evaluation<R> {
    /// z3 of eq. 5 [J].
    pub z3: R,
    /// V1 of eq. 6 [-].
    pub V1: R,
    /// s of eq. 11 [J], or only its sign.
    pub s: R,
    /// V2 of eq. 12 [J].
    pub V2: R,
    /// The load at x1* the global law used [N].
    pub fl_ref: R,
    /// Eq. 14 chose the local law (inside Ω1).
    pub local: bool,
}

impl<R: Real> Evaluation<R> {
    /// The switching variable of the law in charge: z3 (local) or s (global).
    pub fn switching(&self) -> R {
        if self.local {
            self.z3
        } else {
            self.s
        }
    }
}

/// The law stage: which law, and the PWM baseline's gains (its state is the baseline's,
/// [`PwmPid`]).
#[derive(Clone, Copy, Debug)]
pub struct Laws<R = f64> {
    /// The law.
    pub law: Law,
    pwm_gains: PwmGains<R>,
}

impl<R: Real> Laws<R> {
    /// The stage for `law` (and the PWM baseline's gains).
    pub fn new(law: Law, pwm_gains: PwmGains<R>) -> Laws<R> {
        Laws { law, pwm_gains }
    }

    /// One of the paper's laws is in charge (not the PWM baseline).
    pub fn is_paper(&self) -> bool {
        self.law != Law::PwmPid
    }

    /// z, V1, s, V2 as far as `needs` asks, with the load model's fl. `target` is the
    /// set-point load (fl(x1*), x3*(x1*)) if already computed this sample, else computed
    /// here and kept.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &self,
        p: &Params<R>,
        c: &Consts<R>,
        i: &LawInput<R>,
        needs: Needs,
        eps: R,
        load: &LoadModel<R>,
        st: &LoadState<R>,
        sp: &mut SetPoint<R>,
        target: &mut Option<(R, R)>,
        at: &mut Points<R>,
    ) -> Evaluation<R> {
        let LawInput { x1, x2, x3, xr, v_x1 } = *i;
        let law = self.law;
        let need_v1 = needs.lyapunov || (law == Law::Combined && needs.sw);
        let need_z = need_v1 || (law == Law::Local && needs.sw);
        let need_v2 = needs.lyapunov;
        let z3 = if need_z {
            let fl_nom = at.x1.fl_nominal(p);
            let fl_x1 = load.fl_at(st, p, &mut at.x1, fl_nom);
            local::z_with(p, c, x1, x2, x3, xr, v_x1, fl_x1)
        } else {
            local::Z { z1: R::NAN, z2: R::NAN, z3: R::NAN }
        };
        let V1 = if need_v1 { local::V1(p, &z3) } else { R::NAN };
        // Eq. 14: w1 inside Omega1 = {V1 <= eps(x1*)}.
        let use_local = match law {
            Law::Local => true,
            Law::Combined => V1 <= eps,
            _ => false,
        };
        let mut e = Evaluation { z3: z3.z3, V1, s: R::NAN, V2: R::NAN, fl_ref: R::NAN, local: use_local };
        if !(need_v2 || (needs.sw && !use_local)) {
            return e;
        }
        let (fl_ref, x3s) = *target.get_or_insert_with(|| load.setpoint_load(st, p, c, sp, &mut at.xr));
        // Without V2 and without the boundary layer only the sign of s is needed
        // (w2 = −Umax·sgn(s)): s_sign decides it without the log when it can.
        let sign_only = !need_v2 && !needs.s_value;
        let ln = if sign_only { R::NAN } else { model::ln_ratio(v_x1, sp.vr) };
        e.s = if sign_only { global::s_sign(p, c, x3, x3s, v_x1, sp.vr) } else { global::s_with(p, c, x3, x3s, ln) };
        if need_v2 {
            let F_x1 = model::fl_integral_e(p, c, x1, at.x1.load_e(p));
            let fl_int = load.fl_integral(st, p, &mut at.x1, &mut at.xr, F_x1, sp.F(p, c));
            e.V2 = global::V2_with(c, x1, x2, x3, xr, x3s, fl_int, ln);
        }
        e.fl_ref = fl_ref;
        e
    }

    /// w and the mode: the paper's law in charge (w = 0 while `hold`), or the PWM baseline
    /// on the position error.
    pub fn w(&self, pwm: &mut PwmPid<R>, p: &Params<R>, e: &Evaluation<R>, hold: bool, i: &LawInput<R>) -> (R, Mode) {
        let w1 = |z3: R| if hold { R::ZERO } else { local::w1(p, z3) };
        let w2 = |s: R| if hold { R::ZERO } else { global::w2(p, s) };
        match self.law {
            Law::PwmPid => {
                let d = pwm.step(&self.pwm_gains, i.xr - i.x1, i.x2);
                (R::of(f64::from(d)) * p.Umax, Mode::Pwm)
            }
            _ if e.local => (w1(e.z3), Mode::Local),
            _ => (w2(e.s), Mode::Global),
        }
    }
}
