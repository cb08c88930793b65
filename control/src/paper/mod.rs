//! The paper, equation by equation: the control model (eq. 2), the local law (eqs. 4-9), the
//! global law (eqs. 10-13), the Ω1 level eps (eqs. 7-8), the deactivation rules (section
//! IV.A) and the parameters (appendix).

pub mod deactivation;
pub mod eps;
pub mod global;
pub mod local;
pub mod model;
pub mod params;
