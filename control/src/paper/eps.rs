//! The level eps(x1*) of Ω1 = {V1 ≤ eps} (eqs. 7-8, reading I8).
//!
//! eps is the largest level with {V1 ≤ eps} ⊆ Ω̄1 = {|a(z)| ≤ R·T0·Umax·δ}, i.e. the
//! smallest V1 on the boundary of Ω̄1. Method (deterministic, allocation-free, a fixed
//! number of evaluations of a(z)):
//!
//! 1. Scale z so that V1 = |y|²: y_i = sqrt(c_i/2)·z_i with c = (α1, β1, λ1). A level set
//!    of V1 is then a sphere of radius r = sqrt(level).
//! 2. Along a ray y = r·u from 0 (where a = 0), find the first radius where |a| exceeds
//!    the bound: a geometric march of [`MARCH_STEPS`] points on (r_cap·1e-3, r_cap],
//!    then [`BISECTION_STEPS`] bisections. Only crossings below the best radius found so
//!    far matter, so r_cap is the current best (this keeps the march fine where it counts).
//! 3. Rays: ±the gradient direction of a at 0 (the answer if a were linear), then a
//!    Fibonacci grid of [`DIRECTIONS`] unit vectors over the whole sphere (a is not odd).
//! 4. A bounded pattern search ([`REFINE_STEPS`] halvings) in the tangent plane of the
//!    best direction.
//!
//! eps = r_best². Cost: about 50 000 evaluations of a(z) per x1*.
#![allow(non_snake_case)]

use crate::local::{a, Z};
use crate::params::Params;
use crate::real::Real;
use libm::{cos, sin, sqrt};

/// Number of Fibonacci-sphere directions.
pub const DIRECTIONS: usize = 192;
/// Points of the geometric march per ray.
pub const MARCH_STEPS: usize = 64;
/// Bisection steps after a bracketed crossing.
pub const BISECTION_STEPS: usize = 48;
/// Pattern-search iterations of the local refinement.
pub const REFINE_STEPS: usize = 24;
/// Largest level reported [-]: if no crossing exists below it, eps = EPS_MAX.
/// (V1 of any state in the operating region with |z3| < 400 J is far below this.)
pub const EPS_MAX: f64 = 1.0e3;
/// Number of table points over [0, stroke] (every 1 mm for the default 25 mm stroke).
pub const TABLE_LEN: usize = 26;

/// The bound R·T0·Umax·δ on |a(z)| defining Ω̄1 (eq. 8 with the enlargement δ).
pub fn a_bound(p: &Params) -> f64 {
    p.R * p.T0 * p.Umax * p.delta
}

/// Map a scaled point y (V1 = |y|²) back to z.
fn z_of_y(p: &Params, y: [f64; 3]) -> Z {
    Z {
        z1: y[0] / sqrt(0.5 * p.alpha1),
        z2: y[1] / sqrt(0.5 * p.beta1),
        z3: y[2] / sqrt(0.5 * p.lambda1),
    }
}

/// True if r·u is outside Ω̄1 (or a is not finite there).
fn outside(p: &Params, x1_ref: f64, bound: f64, u: [f64; 3], r: f64) -> bool {
    let av = a(p, x1_ref, &z_of_y(p, [r * u[0], r * u[1], r * u[2]]));
    // A NaN a (no physical state) counts as outside.
    av.is_nan() || libm::fabs(av) > bound
}

/// First radius along the unit direction u where |a| exceeds `bound`, searched on
/// (0, r_cap]; `None` if the march finds no crossing up to r_cap.
pub fn first_crossing(p: &Params, x1_ref: f64, bound: f64, u: [f64; 3], r_cap: f64) -> Option<f64> {
    // Geometric grid r_cap·q^(i−N), i = 0..=N, from r_cap·1e-3 to r_cap.
    let q = libm::pow(1.0e3, 1.0 / MARCH_STEPS as f64);
    let mut lo = 0.0;
    let mut r = r_cap * 1.0e-3;
    let mut hi = None;
    for _ in 0..=MARCH_STEPS {
        if outside(p, x1_ref, bound, u, r) {
            hi = Some(r);
            break;
        }
        lo = r;
        r = (r * q).min(r_cap);
    }
    let mut hi = hi?;
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if outside(p, x1_ref, bound, u, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

fn normalize(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if n > 0.0 && n.is_finite() {
        Some([v[0] / n, v[1] / n, v[2] / n])
    } else {
        None
    }
}

/// Gradient of a with respect to y at 0, by central differences.
fn gradient_at_zero(p: &Params, x1_ref: f64) -> [f64; 3] {
    let h = 1.0e-7;
    let mut g = [0.0; 3];
    for (i, gi) in g.iter_mut().enumerate() {
        let mut e = [0.0; 3];
        if let Some(ei) = e.get_mut(i) {
            *ei = h;
        }
        let ap = a(p, x1_ref, &z_of_y(p, e));
        let am = a(p, x1_ref, &z_of_y(p, [-e[0], -e[1], -e[2]]));
        *gi = (ap - am) / (2.0 * h);
    }
    g
}

/// eps(x1*) for one reference position: the largest V1 level inside Ω̄1.
pub fn compute_eps(p: &Params, x1_ref: f64) -> f64 {
    let bound = a_bound(p);
    let mut r_best = sqrt(EPS_MAX);
    let mut u_best = [1.0, 0.0, 0.0];
    let try_dir = |u: [f64; 3], r_best: &mut f64, u_best: &mut [f64; 3]| {
        if let Some(r) = first_crossing(p, x1_ref, bound, u, *r_best) {
            if r < *r_best {
                *r_best = r;
                *u_best = u;
            }
        }
    };
    if let Some(g) = normalize(gradient_at_zero(p, x1_ref)) {
        try_dir(g, &mut r_best, &mut u_best);
        try_dir([-g[0], -g[1], -g[2]], &mut r_best, &mut u_best);
    }
    // Fibonacci sphere.
    let golden = core::f64::consts::PI * (3.0 - sqrt(5.0));
    for i in 0..DIRECTIONS {
        let yz = 1.0 - 2.0 * (i as f64 + 0.5) / DIRECTIONS as f64;
        let rad = sqrt((1.0 - yz * yz).max(0.0));
        let th = golden * i as f64;
        try_dir([rad * cos(th), rad * sin(th), yz], &mut r_best, &mut u_best);
    }
    // Pattern search in the tangent plane of the best direction.
    let mut h = 0.3;
    for _ in 0..REFINE_STEPS {
        let u = u_best;
        // Orthonormal basis (e1, e2) of the plane normal to u.
        let helper = if libm::fabs(u[0]) < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        let d = helper[0] * u[0] + helper[1] * u[1] + helper[2] * u[2];
        let Some(e1) = normalize([helper[0] - d * u[0], helper[1] - d * u[1], helper[2] - d * u[2]]) else {
            break;
        };
        let e2 = [
            u[1] * e1[2] - u[2] * e1[1],
            u[2] * e1[0] - u[0] * e1[2],
            u[0] * e1[1] - u[1] * e1[0],
        ];
        let before = r_best;
        for (s, t) in [(h, 0.0), (-h, 0.0), (0.0, h), (0.0, -h)] {
            if let Some(v) = normalize([
                u[0] + s * e1[0] + t * e2[0],
                u[1] + s * e1[1] + t * e2[1],
                u[2] + s * e1[2] + t * e2[2],
            ]) {
                try_dir(v, &mut r_best, &mut u_best);
            }
        }
        if r_best >= before {
            h *= 0.5;
        }
    }
    r_best * r_best
}

/// eps tabulated at [`TABLE_LEN`] evenly spaced x1* over [0, stroke], linearly interpolated.
/// Computed in f64 (construction, not the hot path) and stored in the controller's `R`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpsTable<R = f64> {
    values: [R; TABLE_LEN],
    stroke: R,
}

impl<R: Real> EpsTable<R> {
    /// Tabulate eps over the stroke (bounded time: TABLE_LEN × [`compute_eps`]).
    pub fn new(p: &Params) -> EpsTable<R> {
        let mut values = [0.0; TABLE_LEN];
        for (i, v) in values.iter_mut().enumerate() {
            let x = p.stroke * i as f64 / (TABLE_LEN - 1) as f64;
            *v = compute_eps(p, x);
        }
        EpsTable::from_values(values, p.stroke)
    }

    /// A table from precomputed values (those of [`EpsTable::new`] for the same `Params`,
    /// e.g. computed at build time) and the stroke they span.
    pub fn from_values(values: [f64; TABLE_LEN], stroke: f64) -> EpsTable<R> {
        EpsTable { values: values.map(R::of), stroke: R::of(stroke) }
    }

    /// The tabulated values (x1* = stroke·i/(TABLE_LEN−1)), widened to f64 (exact).
    pub fn values(&self) -> [f64; TABLE_LEN] {
        self.values.map(R::to_f64)
    }

    /// eps at x1* by linear interpolation; x1* is clamped to [0, stroke]; NaN gives the
    /// value at 0.
    // max/min instead of f64::clamp: clamp carries an assert (panic path) for min > max.
    #[allow(clippy::manual_clamp)]
    pub fn eval(&self, x1_ref: R) -> R {
        let t = if x1_ref.is_finite() && self.stroke > R::ZERO {
            (x1_ref / self.stroke).max(R::ZERO).min(R::ONE) * R::of_u32((TABLE_LEN - 1) as u32)
        } else {
            R::ZERO
        };
        // `as usize` saturates; min keeps i + 1 inside the table.
        let i = t.floor().to_usize().min(TABLE_LEN - 2);
        let f = t - R::of_u32(i as u32);
        match (self.values.get(i), self.values.get(i + 1)) {
            (Some(&v0), Some(&v1)) => v0 + f * (v1 - v0),
            _ => R::ZERO,
        }
    }
}
