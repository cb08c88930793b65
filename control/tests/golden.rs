#![allow(clippy::field_reassign_with_default, clippy::needless_range_loop)]
//! Bit-identity guard for `Controller::step` (issue 6, step cost): closed loops for every law,
//! every deactivation rule, the adaptive configuration and the PWM baseline, with a reference
//! that holds, jumps and ramps (a new x1* every sample), pressure noise, injected sensor faults
//! and a state()/restore() round trip in the middle. Every field of every Output is hashed
//! bit for bit (FNV-1a over the f64 bit patterns).
//!
//! The expected hashes were recorded with the straightforward step of commit 0cbc1cb (before the
//! per-step sharing of exp/ln and the set-point cache), so the optimised step must give the
//! same bits in every sample.

mod sim;
use clutch_control::{model, Config, Controller, DeactivationMode, Law, Measurement, Output};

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

/// Closed loop of `n` samples; returns the hash of all outputs.
fn run(cfg: &Config, n: usize) -> u64 {
    let p = cfg.params;
    let mut ctl = Controller::new(cfg).expect("valid config");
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
            let mut other = Controller::new(cfg).expect("valid config");
            other.restore(&s);
            ctl = other;
        }
        let o = ctl.step(m, xr);
        hash.out(&o);
        let w = pending;
        pending = o.valve.flow(p.Umax);
        for _ in 0..sub {
            x = sim::rk4(cfg, x, w, h);
        }
    }
    hash.0
}

fn configs() -> Vec<(&'static str, Config)> {
    let mut v = vec![("default", Config::default()), ("adaptive", Config::adaptive()), ("pwm_pid", Config::pwm_pid())];
    for law in [Law::Local, Law::Global, Law::Combined] {
        for d in [
            DeactivationMode::None,
            DeactivationMode::Lyapunov,
            DeactivationMode::Position,
            DeactivationMode::PositionHysteresis,
        ] {
            let mut c = Config::default();
            c.law = law;
            c.deactivation = d;
            v.push((if law == Law::Combined && d == DeactivationMode::PositionHysteresis { "combined_hyst" } else { "law_deact" }, c));
        }
    }
    let mut c = Config::adaptive();
    c.law = Law::Global;
    c.deactivation = DeactivationMode::Lyapunov;
    v.push(("adaptive_global_lyapunov", c));
    let mut c = Config::default();
    c.min_dwell = 3e-3;
    c.boundary_layer = 0.3;
    v.push(("dwell_layer", c));
    v
}

/// Recorded with the step of commit 0cbc1cb (see the module docs).
const EXPECTED: &[u64] = &[
    0xaedcd061c8e23fb9, 0xc9573a349face9f0, 0xa6401043220fa227, 0x974b0c8cf90cd238, 0x270ac671871d197e,
    0xda21129233556c40, 0xd4315195a510a8c3, 0xc7c95f24becbbc42, 0x1b8b15b9175661e0, 0x9abf357531c09b45,
    0x991de162b9573bf8, 0x76cf63fea0f2310e, 0x78b3dba56556fd5a, 0xe3138515ec930f40, 0xaedcd061c8e23fb9,
    0x482b88225ff2f708, 0x1acf9509a184a5d7,
];

#[test]
fn step_outputs_bit_identical_to_reference() {
    let got: Vec<u64> = configs().iter().map(|(_, c)| run(c, 1800)).collect();
    for ((name, _), h) in configs().iter().zip(&got) {
        println!("{name}: 0x{h:016x}");
    }
    println!("const EXPECTED: &[u64] = &[{}];", got.iter().map(|h| format!("0x{h:016x}")).collect::<Vec<_>>().join(", "));
    assert_eq!(got.len(), EXPECTED.len(), "EXPECTED not recorded");
    for (i, (g, e)) in got.iter().zip(EXPECTED).enumerate() {
        assert_eq!(g, e, "config {} ({}) differs from the reference", i, configs()[i].0);
    }
}
