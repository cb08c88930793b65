#![allow(clippy::field_reassign_with_default, clippy::needless_range_loop)]
//! Bit-identity guard for `Controller::step` (the step cost work): closed loops for every law,
//! every deactivation rule, the adaptive configuration and the PWM baseline, with a reference
//! that holds, jumps and ramps (a new x1* every sample), pressure noise, injected sensor faults
//! and a state()/restore() round trip in the middle. Every field of every Output is hashed
//! bit for bit (FNV-1a over the f64 bit patterns).
//!
//! The expected hashes were recorded with the straightforward step of commit 0cbc1cb (before the
//! per-step sharing of exp/ln and the set-point cache), so the optimised step must give the
//! same bits in every sample; the f64 controller still gives them after the step became generic
//! over the float type. The f32 hashes were recorded at that change (e9434c1).

mod sim;
use clutch_control::{model, Config, Controller, DeactivationMode, Law, Measurement, Output, Real};

struct Fnv(u64);
impl Fnv {
    fn u64(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x100_0000_01b3);
        }
    }
    fn f(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn out(&mut self, o: &Output) {
        self.u64(o.valve.code() as u64);
        self.f(o.w);
        self.u64(o.mode as i32 as u64);
        self.f(o.V1);
        self.f(o.V2);
        self.f(o.velocity_est);
        self.f(o.x3_est);
        self.u64(u64::from(o.switch_count));
        self.u64(o.fault.map_or(0, |f| f.code()) as u64);
        self.f(o.x1_ref);
        self.f(o.eps);
        self.f(o.fl_ref);
        self.u64(u64::from(o.learning));
    }
}

fn reference(t: f64) -> f64 {
    if t < 0.1 {
        0.006
    } else if t < 0.5 {
        0.024
    } else if t < 0.8 {
        0.016
    } else if t < 1.3 {
        0.016 - (t - 0.8) * 0.016 // ramp 16 -> 8 mm
    } else if t < 1.5 {
        0.030 // beyond the stroke: clamped
    } else {
        0.006
    }
}

/// `lean` (full_outputs false) decides exactly as `full`; V1, V2 and fl_ref are either NaN
/// (not needed) or the same bits.
fn same_decisions<R: Real>(full: &Output<R>, lean: &Output<R>, k: usize) {
    let (full, lean) = (&full.to_f64(), &lean.to_f64());
    let b = |v: f64| v.to_bits();
    assert_eq!(full.valve, lean.valve, "sample {k}");
    assert_eq!(b(full.w), b(lean.w), "sample {k}");
    assert_eq!(full.mode, lean.mode, "sample {k}");
    assert_eq!(full.fault, lean.fault, "sample {k}");
    assert_eq!(b(full.velocity_est), b(lean.velocity_est), "sample {k}");
    assert_eq!(b(full.x3_est), b(lean.x3_est), "sample {k}");
    assert_eq!(full.switch_count, lean.switch_count, "sample {k}");
    assert_eq!(b(full.x1_ref), b(lean.x1_ref), "sample {k}");
    assert_eq!(b(full.eps), b(lean.eps), "sample {k}");
    assert_eq!(full.learning, lean.learning, "sample {k}");
    for (f, l) in [(full.V1, lean.V1), (full.V2, lean.V2), (full.fl_ref, lean.fl_ref)] {
        assert!(l.is_nan() || b(f) == b(l), "sample {k}: {f} vs {l}");
    }
}

/// Closed loop of `n` samples; returns the hash of all outputs. With `check_lean`, a second
/// controller with full_outputs false is stepped with the same inputs and must decide the same.
/// The controller computes in `R`; the plant and the sensor values are f64, rounded to `R` as
/// the FMU does.
fn run_with<R: Real>(cfg: &Config, n: usize, check_lean: bool) -> u64 {
    let p = cfg.params;
    let mut ctl = Controller::<R>::new(cfg).expect("valid config");
    let mut lean = check_lean.then(|| {
        let mut l = Controller::<R>::with_eps_table(cfg, &ctl.eps_table()).expect("valid table");
        l.set_full_outputs(false);
        l
    });
    let mut x = [0.006, 0.0, model::x3_star(&p, 0.006)];
    let sub = 20;
    let h = p.Ts / sub as f64;
    let mut pending = 0.0;
    let mut seed: u64 = 0x1234_5678;
    let mut hash = Fnv(0xcbf2_9ce4_8422_2325);
    for k in 0..n {
        let t = k as f64 * p.Ts;
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let noise = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e3; // ±1 kPa
        let mut m = Measurement { position: x[0], pressure: model::pressure(&p, x[0], x[2]) + noise, age: 0 };
        let mut xr = reference(t);
        match k {
            700 => m.position = f64::NAN,
            701..=703 => m.age = 9,
            1100 => xr = f64::NAN,
            1200 => m.pressure = 1e3,
            _ => {}
        }
        if k == 900 {
            let s = ctl.state();
            let mut other = Controller::<R>::new(cfg).expect("valid config");
            other.restore(&s);
            ctl = other;
            if let Some(l) = lean.as_mut() {
                let s = l.state();
                l.restore(&s);
            }
        }
        let m = Measurement { position: R::of(m.position), pressure: R::of(m.pressure), age: m.age };
        let o = ctl.step(m, R::of(xr));
        hash.out(&o.to_f64());
        if let Some(l) = lean.as_mut() {
            let ol = l.step(m, R::of(xr));
            same_decisions(&o, &ol, k);
            // Debug is exact for f64 and equal for NaN (faulty samples leave prev_* NaN).
            assert_eq!(format!("{:?}", ctl.state()), format!("{:?}", l.state()), "sample {k}: state differs with full_outputs false");
        }
        let w = pending;
        pending = o.valve.flow(p.Umax);
        for _ in 0..sub {
            x = sim::rk4(cfg, x, w, h);
        }
    }
    hash.0
}

fn run<R: Real>(cfg: &Config, n: usize) -> u64 {
    run_with::<R>(cfg, n, false)
}

fn configs() -> Vec<(&'static str, Config)> {
    // "adaptive": Config::adaptive() as recorded before the set-point integral action
    // (adapt_integral = false keeps it bit-identical); "adaptive_integral" at the end.
    let mut pre_integral = Config::adaptive();
    pre_integral.adaptive.cfg.load.integral.on = false;
    let mut v = vec![("default", Config::default()), ("adaptive", pre_integral), ("pwm_pid", Config::pwm_pid())];
    for law in [Law::Local, Law::Global, Law::Combined] {
        for d in [
            DeactivationMode::None,
            DeactivationMode::Lyapunov,
            DeactivationMode::Position,
            DeactivationMode::PositionHysteresis,
        ] {
            let mut c = Config::default();
            c.law = law;
            c.deactivation.mode = d;
            v.push((if law == Law::Combined && d == DeactivationMode::PositionHysteresis { "combined_hyst" } else { "law_deact" }, c));
        }
    }
    let mut c = Config::adaptive();
    c.law = Law::Global;
    c.deactivation.mode = DeactivationMode::Lyapunov;
    // As recorded before the set-point integral action existed (bit-identical).
    c.adaptive.cfg.load.integral.on = false;
    v.push(("adaptive_global_lyapunov", c));
    // The minimum dwell under the adaptive controller (its boundary layer acts only with
    // `adaptive`; re-recorded when the boundary layer became part of it).
    let mut c = Config::adaptive();
    c.valve.min_dwell = 3e-3;
    v.push(("dwell_adaptive", c));
    // Config::adaptive() with the set-point integral action (hash recorded when it was added).
    v.push(("adaptive_integral", Config::adaptive()));
    v
}

/// Recorded with the step of commit 0cbc1cb (see the module docs); the three Config::adaptive()
/// runs (adaptive, adaptive_global_lyapunov, adaptive_integral) re-recorded when adaptive() took
/// adapt_stop_tol, adapt_param and ramp_band_scale 0.5; adaptive and
/// adaptive_integral again when adaptive() took rest_predict (the Lyapunov rule of
/// adaptive_global_lyapunov does not use it); the three again when the closed-valve x3 average
/// became a running mean (a long f32 sum drifted; the non-averaging runs are unchanged); the
/// three again with adapt_integral_force and correction_pulse (the pulse acts under any law);
/// the three again with x3_track and the set-point integral's later stiffness steps;
/// dwell_layer became dwell_adaptive when the boundary layer became part of the adaptive
/// controller (it no longer acts with `adaptive` off); the four adaptive runs when
/// reverse_via_closed and landing_pulse were pruned (docs/experiments/adaptive-mechanisms.md);
/// `adaptive` when the parametric fit's 3x3 solve became nalgebra's Cholesky (its rounding
/// differs; the other runs keep their bits), and the four adaptive runs again when it became
/// nalgebra's U·D·Uᵀ (no square roots on the M4F).
const EXPECTED: &[u64] = &[
    0xaedcd061c8e23fb9, 0x21959b7a4e736f13, 0xa6401043220fa227, 0x974b0c8cf90cd238, 0x270ac671871d197e,
    0xda21129233556c40, 0xd4315195a510a8c3, 0xc7c95f24becbbc42, 0x1b8b15b9175661e0, 0x9abf357531c09b45,
    0x991de162b9573bf8, 0x76cf63fea0f2310e, 0x78b3dba56556fd5a, 0xe3138515ec930f40, 0xaedcd061c8e23fb9,
    0xade698afd78aa990, 0xc840b3f7d988d717, 0x63d1d9fdfce15474,
];

/// The f32 controller (the firmware's arithmetic), recorded when the controller became
/// generic over the float type: later changes to the step must keep these bits too (or say why).
/// The three Config::adaptive() runs re-recorded with the f64 ones (see above); the four
/// adaptive runs with nalgebra's Cholesky, and again with its U·D·Uᵀ; `adaptive` and
/// one more when the basis exponentials came from the load curve's (f64 kept its bits).
const EXPECTED_F32: &[u64] = &[
    0x8b9a2817d750672d, 0x43de8a0c0affb59c, 0xa53addbf81c3e823, 0xbbe7c30069143482, 0xf00e0a126b03480d,
    0xffd245c979ca05a5, 0xa55ab96d026ff8cf, 0x4aa763061b8e1d22, 0x1a79d2ad6868f10c, 0xf36296650f6422b4,
    0x471583f5b9cda099, 0xab8f8215cd577cb9, 0x3541f748d8e2fc20, 0x7f2df5b82c9f4b0e, 0x8b9a2817d750672d,
    0x930854e1527f2a91, 0xc63e9a2931ca07f6, 0x60ff6c806c29f557,
];

#[test]
fn step_outputs_bit_identical_to_reference_f32() {
    let got: Vec<u64> = configs().iter().map(|(_, c)| run::<f32>(c, 1800)).collect();
    println!("const EXPECTED_F32: &[u64] = &[{}];", got.iter().map(|h| format!("0x{h:016x}")).collect::<Vec<_>>().join(", "));
    assert_eq!(got.len(), EXPECTED_F32.len(), "EXPECTED_F32 not recorded");
    for (i, (g, e)) in got.iter().zip(EXPECTED_F32).enumerate() {
        assert_eq!(g, e, "config {} ({}) differs from the f32 reference", i, configs()[i].0);
    }
}

#[test]
fn step_outputs_bit_identical_to_reference() {
    let got: Vec<u64> = configs().iter().map(|(_, c)| run::<f64>(c, 1800)).collect();
    for ((name, _), h) in configs().iter().zip(&got) {
        println!("{name}: 0x{h:016x}");
    }
    println!("const EXPECTED: &[u64] = &[{}];", got.iter().map(|h| format!("0x{h:016x}")).collect::<Vec<_>>().join(", "));
    assert_eq!(got.len(), EXPECTED.len(), "EXPECTED not recorded");
    for (i, (g, e)) in got.iter().zip(EXPECTED).enumerate() {
        assert_eq!(g, e, "config {} ({}) differs from the reference", i, configs()[i].0);
    }
}

#[test]
fn lean_outputs_decide_bit_identically() {
    for (name, c) in configs() {
        println!("{name}");
        run_with::<f64>(&c, 1800, true);
        run_with::<f32>(&c, 1800, true);
    }
}

#[test]
fn with_eps_table_equals_new_and_checks_the_table() {
    let cfg = Config::default();
    let a = Controller::<f64>::new(&cfg).unwrap();
    let t = a.eps_table();
    let b = Controller::<f64>::with_eps_table(&cfg, &t).unwrap();
    assert_eq!(a.eps_table(), b.eps_table());
    assert!(b.full_outputs());
    for bad in [f64::NAN, f64::INFINITY, -1e-9] {
        let mut t2 = t;
        t2[7] = bad;
        let e = Controller::<f64>::with_eps_table(&cfg, &t2).unwrap_err();
        assert_eq!(e.field, "eps_table");
    }
    let mut bad_cfg = cfg;
    bad_cfg.params.A = -1.0;
    assert_eq!(Controller::<f64>::with_eps_table(&bad_cfg, &t).unwrap_err().field, "params.A");
    // Zero is a valid level (an empty Omega1: the global law everywhere).
    assert!(Controller::<f64>::with_eps_table(&cfg, &[0.0; clutch_control::eps::TABLE_LEN]).is_ok());
}
