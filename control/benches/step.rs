#![allow(clippy::field_reassign_with_default, clippy::type_complexity, clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
//! ns per `Controller::step` on a closed-loop-like measurement sequence (so laws, eps
//! interpolation, filter and valve driver all run). Plain Instant + black_box.
//! Run: `cargo bench -p clutch-control`.

use clutch_control::{model, Config, Controller, DeactivationMode, Law, Measurement, Real};
use core::hint::black_box;
use std::time::Instant;

/// Record a closed loop (eq. 2, RK4 at 50 µs, 1 ms dead time) of a 10 -> 13 mm -> 7 mm
/// sequence, so the benchmark replays realistic measurements.
fn record(cfg: &Config, n: usize) -> Vec<(Measurement, f64)> {
    let p = cfg.params;
    let mut ctl = Controller::<f64>::new(cfg).expect("config");
    let mut x = [0.010, 0.0, model::x3_star(&p, 0.010)];
    let mut pending = 0.0;
    let mut seq = Vec::with_capacity(n);
    for k in 0..n {
        let xr = if (k / 300) % 2 == 0 { 0.013 } else { 0.007 };
        let m = Measurement { position: x[0], pressure: model::pressure(&p, x[0], x[2]), age: 0 };
        seq.push((m, xr));
        let o = ctl.step(m, xr);
        let w = pending;
        pending = o.valve.flow(p.Umax);
        let h = 50e-6;
        for _ in 0..20 {
            let f = |x: [f64; 3]| model::dynamics(&p, x, w);
            let add = |a: [f64; 3], b: [f64; 3], s: f64| [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
            let k1 = f(x);
            let k2 = f(add(x, k1, h / 2.0));
            let k3 = f(add(x, k2, h / 2.0));
            let k4 = f(add(x, k3, h));
            for i in 0..3 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            x[0] = x[0].clamp(0.0, p.stroke);
        }
    }
    seq
}

/// Best ns per step over `reps` replays of `seq` with the controller in `R` (the measurements
/// rounded to R as the FMU does).
fn bench<R: Real>(cfg: &Config, seq: &[(Measurement, f64)], reps: usize) -> f64 {
    let seq: Vec<(Measurement<R>, R)> = seq
        .iter()
        .map(|(m, xr)| (Measurement { position: R::of(m.position), pressure: R::of(m.pressure), age: m.age }, R::of(*xr)))
        .collect();
    let ctl0 = Controller::<R>::new(cfg).expect("config");
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let mut ctl = ctl0;
        let t0 = Instant::now();
        for &(m, xr) in &seq {
            black_box(ctl.step(black_box(m), black_box(xr)));
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e9 / seq.len() as f64);
    }
    best
}

fn main() {
    let n = 3000;
    let reps = 50;
    for law in [Law::Local, Law::Global, Law::Combined] {
        for deact in [DeactivationMode::PositionHysteresis, DeactivationMode::None] {
            let mut cfg = Config::default();
            cfg.law = law;
            cfg.deactivation.mode = deact;
            let seq = record(&cfg, n);
            let f64_ns = bench::<f64>(&cfg, &seq, reps);
            let f32_ns = bench::<f32>(&cfg, &seq, reps);
            println!(
                "step {law:?} deactivation {deact:?}: f64 {f64_ns:.1} ns/step, f32 {f32_ns:.1} ns/step (f64/f32 {:.2}; best of {reps} x {n} steps)",
                f64_ns / f32_ns
            );
        }
    }
    let t0 = Instant::now();
    let c = black_box(Controller::<f64>::new(&Config::default()).expect("config"));
    println!("Controller::new (eps table, {} points): {:.1} ms", clutch_control::eps::TABLE_LEN, t0.elapsed().as_secs_f64() * 1e3);
    black_box(c.eps(0.01));
}
