#![allow(clippy::field_reassign_with_default, clippy::type_complexity, clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
//! Law math against independently written formulas, finite-difference identities and
//! eps against brute force.
#![allow(non_snake_case)]

use clutch_control::{deactivation, eps, global, local, model, Config, Controller, Params};

mod rng;
use rng::Rng;


fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= abs + rel * a.abs().max(b.abs())
}

// ---- independent formulas, written straight from the paper's printed expressions ----

/// Eq. 3 as printed: x3* = (A x1* + V0)/A (Kl(1 − e^(−Ll x1*)) − Ml x1* + A P0).
fn x3_star_paper(p: &Params, x: f64) -> f64 {
    (p.A * x + p.V0) / p.A * (p.Kl * (1.0 - (-p.Ll * x).exp()) - p.Ml * x + p.A * p.P0)
}

/// Eq. 13 as printed: f(x1, x3) = (1/M)(−Kl(1 − e^(−Ll x1)) + Ml x1 + A x3/(A x1 + V0) − A P0).
fn f_paper(p: &Params, x1: f64, x3: f64) -> f64 {
    (-p.Kl * (1.0 - (-p.Ll * x1).exp()) + p.Ml * x1 + p.A * x3 / (p.A * x1 + p.V0) - p.A * p.P0) / p.M
}

/// Eq. 12 with the integral done numerically (composite Simpson, 2000 intervals):
/// V2 = α2 ∫_0^{x1−x1*} −f(x1* + y, x3) dy + β2/2 x2² + λ2/2 (x3 − x3*)².
fn V2_quadrature(p: &Params, x1: f64, x2: f64, x3: f64, xr: f64) -> f64 {
    let n = 2000;
    let e = x1 - xr;
    let h = e / n as f64;
    let mut acc = 0.0;
    for i in 0..=n {
        let wgt = if i == 0 || i == n { 1.0 } else if i % 2 == 1 { 4.0 } else { 2.0 };
        acc += wgt * -f_paper(p, xr + i as f64 * h, x3);
    }
    let integral = acc * h / 3.0;
    let x3e = x3 - x3_star_paper(p, xr);
    p.alpha2 * integral + 0.5 * p.beta2 * x2 * x2 + 0.5 * p.lambda2 * x3e * x3e
}

/// Eq. 9 as printed, term by term with (z2 − k z1) for x2.
fn a_paper(p: &Params, xr: f64, z1: f64, z2: f64, z3: f64) -> f64 {
    let x1 = xr + z1;
    let (k, A, M, D) = (p.k, p.A, p.M, p.D);
    let V = A * x1 + p.V0;
    let t1 = -p.b * z3 - p.beta1 * A * z2 / (p.lambda1 * M * V);
    let t2 = (z2 - k * z1) * (p.Kl * (1.0 - (-p.Ll * x1).exp()) - p.Ml * x1 - D * k * z1 + A * p.P0 - M * k * z2);
    let t3 = V / A * (z2 - k * z1) * (p.Kl * p.Ll * (-p.Ll * x1).exp() - p.Ml - D * k);
    let t4 = -M * k * V / A * (A * z3 / (M * V) - k * k * z1 - D / M * z2);
    t1 + t2 + t3 + t4
}

#[test]
fn fixed_values_against_paper_formulas() {
    let p = Params::default();
    // Hand-computed anchors: x3*(0) = V0·P0, fl(0) = 0, V(0) = V0.
    assert!(close(model::x3_star(&p, 0.0), 0.148e-3 * 1.095e5, 1e-12, 0.0));
    assert_eq!(model::fl(&p, 0.0), 0.0);
    assert_eq!(model::volume(&p, 0.0), p.V0);
    // x3*(25 mm) ≈ 179.5 J (design note: rest equilibria span about 16 to 180 J).
    assert!((model::x3_star(&p, 0.025) - 179.49).abs() < 0.05);
    // fl(10 mm) = 4000(1 − e^−5) − 200 = 3773.05 N.
    assert!((model::fl(&p, 0.010) - (4000.0 * (1.0 - (-5.0f64).exp()) - 200.0)).abs() < 1e-9);
    for &(x1, x2, x3, xr) in &[
        (0.010, 0.05, 120.0, 0.013),
        (0.002, -0.1, 30.0, 0.007),
        (0.024, 0.0, 150.0, 0.020),
        (0.0, 0.2, 16.0, 0.0),
    ] {
        assert!(close(model::x3_star(&p, xr), x3_star_paper(&p, xr), 1e-13, 0.0));
        assert!(close(model::pressure(&p, x1, x3), x3 / (p.A * x1 + p.V0), 1e-14, 0.0));
        // z of eq. 5 written out.
        let z1 = x1 - xr;
        let z2 = x2 + p.k * z1;
        let z3 = x3
            - (p.A * x1 + p.V0) / p.A
                * (p.Kl * (1.0 - (-p.Ll * x1).exp()) - p.Ml * x1 - p.D * p.k * z1 + p.A * p.P0 - p.M * p.k * z2);
        let z = local::z(&p, x1, x2, x3, xr);
        assert!(close(z.z1, z1, 1e-14, 0.0) && close(z.z2, z2, 1e-14, 0.0) && close(z.z3, z3, 1e-12, 1e-9));
        let v1 = p.alpha1 / 2.0 * z1 * z1 + p.beta1 / 2.0 * z2 * z2 + p.lambda1 / 2.0 * z3 * z3;
        assert!(close(local::V1(&p, &z), v1, 1e-12, 0.0));
        assert!(close(local::a(&p, xr, &z), a_paper(&p, xr, z1, z2, z3), 1e-10, 1e-9));
        // s (eq. 11) and V2 (eq. 12 by quadrature).
        let s = p.lambda2 * (x3 - x3_star_paper(&p, xr))
            - p.alpha2 / p.M * ((p.A * x1 + p.V0) / (p.A * xr + p.V0)).ln();
        assert!(close(global::s(&p, x1, x3, xr), s, 1e-12, 1e-12));
        assert!(close(global::V2(&p, x1, x2, x3, xr), V2_quadrature(&p, x1, x2, x3, xr), 1e-9, 1e-9));
        // Laws: w = −Umax sgn(.), sgn(0) = 0.
        assert_eq!(local::w1(&p, z3), -p.Umax * z3.signum());
        assert_eq!(global::w2(&p, s), -p.Umax * s.signum());
    }
    assert_eq!(local::w1(&p, 0.0), 0.0);
    assert_eq!(global::w2(&p, 0.0), 0.0);
    assert_eq!(global::s(&p, 0.01, model::x3_star(&p, 0.01), 0.01), 0.0);
    assert_eq!(global::V2(&p, 0.01, 0.0, model::x3_star(&p, 0.01), 0.01), 0.0);
}

/// Random state in the operating region: x1, x1* in [0, 25 mm], x2 in ±0.2 m/s,
/// x3 = x3*(x1) ± 60 J (kept positive).
fn random_state(r: &mut Rng, p: &Params) -> (f64, f64, f64, f64) {
    let x1 = r.unif(0.0, 0.025);
    let xr = r.unif(0.0, 0.025);
    let x2 = r.unif(-0.2, 0.2);
    let x3 = (model::x3_star(p, x1) + r.unif(-60.0, 60.0)).max(1.0);
    (x1, x2, x3, xr)
}

#[test]
fn dV2_dx3_is_s() {
    let p = Params::default();
    let mut r = Rng(0x1234_5678_9abc_def1);
    for _ in 0..2000 {
        let (x1, x2, x3, xr) = random_state(&mut r, &p);
        let h = 1e-3;
        let fd = (global::V2(&p, x1, x2, x3 + h, xr) - global::V2(&p, x1, x2, x3 - h, xr)) / (2.0 * h);
        let s = global::s(&p, x1, x3, xr);
        assert!(close(fd, s, 1e-6, 1e-6), "fd {fd} s {s} at {x1} {x2} {x3} {xr}");
    }
}

/// Time derivative of g along eq. 2 by central differences of the gradient.
fn d_dt(p: &Params, g: &dyn Fn([f64; 3]) -> f64, x: [f64; 3], w: f64) -> (f64, f64) {
    let f = model::dynamics(p, x, w);
    // Five-point central stencil (truncation O(h^4): e^(-Ll x1) has steep derivatives).
    let h = [2e-6, 1e-4, 1e-2];
    let mut sum = 0.0;
    let mut mag = 0.0;
    for i in 0..3 {
        let at = |d: f64| {
            let mut xs = x;
            xs[i] += d;
            g(xs)
        };
        let d1 = (8.0 * (at(h[i]) - at(-h[i])) - (at(2.0 * h[i]) - at(-2.0 * h[i]))) / (12.0 * h[i]);
        let term = d1 * f[i];
        sum += term;
        mag += term.abs();
    }
    (sum, mag)
}

#[test]
fn dV2_dt_along_eq2() {
    let p = Params::default();
    let mut r = Rng(0xdead_beef_cafe_f00d);
    for i in 0..2000 {
        let (x1, x2, x3, xr) = random_state(&mut r, &p);
        let w = [-p.Umax, 0.0, p.Umax][i % 3];
        let (fd, mag) = d_dt(&p, &|x| global::V2(&p, x[0], x[1], x[2], xr), [x1, x2, x3], w);
        let expect = -p.beta2 * (p.D / p.M) * x2 * x2 + global::s(&p, x1, x3, xr) * p.R * p.T0 * w;
        assert!(close(fd, expect, 0.0, 1e-5 * (1.0 + mag)), "fd {fd} expect {expect} mag {mag}");
    }
}

#[test]
fn z3_dot_matches_eq9() {
    let p = Params::default();
    let mut r = Rng(0x0bad_5eed_0000_0001);
    for i in 0..2000 {
        let (x1, x2, x3, xr) = random_state(&mut r, &p);
        let w = [-p.Umax, 0.0, p.Umax][i % 3];
        let (fd, mag) = d_dt(&p, &|x| local::z(&p, x[0], x[1], x[2], xr).z3, [x1, x2, x3], w);
        let z = local::z(&p, x1, x2, x3, xr);
        let v = model::volume(&p, x1);
        let expect = p.R * p.T0 * w - local::a(&p, xr, &z) - p.b * z.z3 - p.beta1 * p.A * z.z2 / (p.lambda1 * p.M * v);
        assert!(close(fd, expect, 0.0, 1e-5 * (1.0 + mag)), "fd {fd} expect {expect} mag {mag}");
        // and z2' = A z3/(M V) − k² z1 − (D/M) z2 (reading I8).
        let (fd2, mag2) = d_dt(&p, &|x| local::z(&p, x[0], x[1], x[2], xr).z2, [x1, x2, x3], w);
        let e2 = p.A * z.z3 / (p.M * v) - p.k * p.k * z.z1 - p.D / p.M * z.z2;
        assert!(close(fd2, e2, 0.0, 1e-5 * (1.0 + mag2)));
    }
}

/// Brute force: grid search in the scaled coordinates y (V1 = |y|²) for the violator of
/// |a| ≤ bound with the smallest |y|². A coarse 41³ grid over a cube, then the 12 best
/// well-separated coarse violators are each zoomed in three times on 21³ grids.
fn eps_brute(p: &Params, xr: f64, scale: f64) -> f64 {
    let bound = p.R * p.T0 * p.Umax * p.delta;
    let sc = [(0.5 * p.alpha1).sqrt(), (0.5 * p.beta1).sqrt(), (0.5 * p.lambda1).sqrt()];
    let viol = |y: [f64; 3]| {
        let z = local::Z { z1: y[0] / sc[0], z2: y[1] / sc[1], z3: y[2] / sc[2] };
        !(local::a(p, xr, &z).abs() <= bound)
    };
    let r2 = |y: [f64; 3]| y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
    let grid = |center: [f64; 3], half: f64, n: usize, out: &mut Vec<([f64; 3], f64)>| {
        let step = 2.0 * half / n as f64;
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    let y = [
                        center[0] - half + i as f64 * step,
                        center[1] - half + j as f64 * step,
                        center[2] - half + k as f64 * step,
                    ];
                    if viol(y) {
                        out.push((y, r2(y)));
                    }
                }
            }
        }
        step
    };
    let mut coarse = Vec::new();
    let step0 = grid([0.0; 3], 1.5 * scale, 40, &mut coarse);
    assert!(!coarse.is_empty());
    coarse.sort_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
    let mut seeds: Vec<[f64; 3]> = Vec::new();
    for (y, _) in &coarse {
        if seeds.len() >= 12 {
            break;
        }
        if seeds.iter().all(|s| r2([s[0] - y[0], s[1] - y[1], s[2] - y[2]]).sqrt() > 3.0 * step0) {
            seeds.push(*y);
        }
    }
    let mut best = coarse[0].1;
    for seed in seeds {
        let mut center = seed;
        let mut half = 2.0 * step0;
        for _ in 0..3 {
            let mut found = Vec::new();
            let step = grid(center, half, 20, &mut found);
            if let Some((y, v)) = found.into_iter().min_by(|a, b| a.1.partial_cmp(&b.1).unwrap()) {
                best = best.min(v);
                center = y;
            }
            half = 2.0 * step;
        }
    }
    best
}

#[test]
fn eps_matches_brute_force() {
    for delta in [1.0, 30.0, 300.0] {
        let mut p = Params::default();
        p.delta = delta;
        for xr in [0.0, 0.005, 0.013, 0.025] {
            let e = eps::compute_eps(&p, xr);
            let bf = eps_brute(&p, xr, e.sqrt());
            println!("delta {delta} x1* {xr}: eps {e:.5e} brute {bf:.5e} rel {:+.2e}", (e - bf) / bf);
            assert!((e - bf).abs() <= 0.01 * bf, "delta {delta} x1* {xr}: eps {e} brute {bf}");
            // Soundness: no violator strictly inside {V1 <= 0.99 eps} (random points).
            let mut r = Rng(0x5151_0000 + (xr * 1e4) as u64);
            let sc = [(0.5 * p.alpha1).sqrt(), (0.5 * p.beta1).sqrt(), (0.5 * p.lambda1).sqrt()];
            let bound = eps::a_bound(&p);
            for _ in 0..5000 {
                let mut y = [r.unif(-1.0, 1.0), r.unif(-1.0, 1.0), r.unif(-1.0, 1.0)];
                let n = (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]).sqrt();
                if n == 0.0 || n > 1.0 {
                    continue;
                }
                let rad = (0.99 * e).sqrt() * n.cbrt() / n;
                y = [y[0] * rad, y[1] * rad, y[2] * rad];
                let z = local::Z { z1: y[0] / sc[0], z2: y[1] / sc[1], z3: y[2] / sc[2] };
                assert!(local::a(&p, xr, &z).abs() <= bound);
            }
        }
    }
}

#[test]
fn eps_table_interpolates() {
    let ctl = Controller::new(&Config::default()).unwrap();
    let p = ctl.config().params;
    let t = ctl.eps_table();
    let n = eps::TABLE_LEN;
    for (i, &v) in t.iter().enumerate() {
        let x = p.stroke * i as f64 / (n - 1) as f64;
        assert!(close(ctl.eps(x), v, 1e-12, 0.0));
        assert!(v > 0.0 && v.is_finite());
    }
    assert!(close(t[3], eps::compute_eps(&p, 0.003), 1e-12, 0.0));
    let mid = 0.5 * (t[4] + t[5]);
    assert!(close(ctl.eps(0.0045), mid, 1e-9, 0.0));
    assert_eq!(ctl.eps(-1.0), t[0]);
    assert_eq!(ctl.eps(1.0), t[n - 1]);
    assert_eq!(ctl.eps(f64::NAN), t[0]);
    // eps with the default delta = 300 is around 1e-2 at mid-stroke.
    assert!(ctl.eps(0.013) > 5e-3 && ctl.eps(0.013) < 2e-2, "{}", ctl.eps(0.013));
}

#[test]
fn default_lyapunov_thresholds_follow_their_derivation() {
    let cfg = Config::default();
    let (c1, c2) = deactivation::rest_offset_levels(&cfg.params, 0.1e-3, 251);
    assert!(close(cfg.deactivation.c1, c1, 0.01, 0.0), "c1 {c1}");
    assert!(close(cfg.deactivation.c2, c2, 0.01, 0.0), "c2 {c2}");
    // The paper's V1 <= 300 (with k = 38.2, as the design note computed it) holds for
    // every rest state on the stroke: it would deactivate everywhere (meaningless in SI).
    let mut p38 = cfg.params;
    p38.k = 38.2;
    for i in 0..=25 {
        let x = i as f64 * 1e-3;
        let z = local::z(&p38, x, 0.0, model::x3_star(&p38, x), 0.0);
        assert!(local::V1(&p38, &z) <= 300.0);
    }
}

#[test]
fn velocity_filter() {
    use clutch_control::observe::velocity::{VelocityFilter, VelocityState};
    let ts = 1e-3;
    let f = VelocityFilter::new(40.0, ts);
    let mut s = VelocityState::default();
    // First sample: rest at the measured position, no transient.
    assert_eq!(f.update(&mut s, 0.01), 0.0);
    for _ in 0..100 {
        assert_eq!(f.update(&mut s, 0.01), 0.0);
    }
    // Ramp of 0.05 m/s: estimate converges to the slope (type-1 tracking of a ramp's
    // derivative; the double pole at 40 rad/s settles in ~0.3 s).
    let mut v = 0.0;
    for k in 1..=1000 {
        v = f.update(&mut s, 0.01 + 0.05 * k as f64 * ts);
    }
    assert!((v - 0.05).abs() < 1e-5, "{v}");
    // Exact ZOH: compare with a fine-step RK4 integration of the continuous filter.
    let w0 = 40.0;
    let f = VelocityFilter::new(w0, ts);
    let mut s = VelocityState::default();
    f.update(&mut s, 0.0);
    let (mut q1, mut q2) = (0.0f64, 0.0f64);
    for k in 1..=200 {
        let x = (k as f64 * 0.01).sin() * 1e-3;
        let v = f.update(&mut s, x);
        let h = ts / 1000.0;
        for _ in 0..1000 {
            let d = |q1: f64, q2: f64| (q2, w0 * w0 * (x - q1) - 2.0 * w0 * q2);
            let (a1, b1) = d(q1, q2);
            let (a2, b2) = d(q1 + h / 2.0 * a1, q2 + h / 2.0 * b1);
            let (a3, b3) = d(q1 + h / 2.0 * a2, q2 + h / 2.0 * b2);
            let (a4, b4) = d(q1 + h * a3, q2 + h * b3);
            q1 += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            q2 += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        }
        assert!((v - q2).abs() < 1e-12, "k {k}: {v} vs {q2}");
    }
}
