#![allow(clippy::field_reassign_with_default, clippy::type_complexity, clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
//! Valve interlock, dwell, switch counting, sensor faults and recovery, state
//! save/restore, configuration validation.

use clutch_control::{ControllerState, model, Config, Controller, FaultCode, Law, DeactivationMode, Measurement, Mode, Valve};

mod rng;
use rng::Rng;


fn at_rest(cfg: &Config, x: f64) -> Measurement {
    let p = &cfg.params;
    Measurement { position: x, pressure: model::pressure(p, x, model::x3_star(p, x)), age: 0 }
}

#[test]
fn interlock_and_counter_under_random_inputs() {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    for law in [Law::Combined, Law::Local, Law::Global] {
        for dwell in [0.0, 3e-3] {
            let mut cfg = Config::default();
            cfg.law = law;
            cfg.valve.min_dwell = dwell;
            cfg.deactivation.mode = DeactivationMode::None;
            let mut ctl = Controller::new(&cfg).unwrap();
            let mut prev = Valve::Closed;
            let mut count = 0u32;
            let mut held = u32::MAX; // closed since before start
            for _ in 0..20000 {
                let m = Measurement {
                    position: r.wild(-0.002, 0.027),
                    pressure: r.wild(0.4e5, 12.5e5),
                    age: (r.next() % 8) as u32,
                };
                let o = ctl.step(m, r.wild(-0.005, 0.03));
                // Both open is unrepresentable; the accessors agree with the variant.
                assert!(!(o.valve.supply_open() && o.valve.exhaust_open()));
                assert_eq!(o.valve.supply_open(), o.valve == Valve::Supply);
                assert_eq!(o.valve.exhaust_open(), o.valve == Valve::Exhaust);
                // Individual transitions, counted independently.
                let n = match (prev, o.valve) {
                    (a, b) if a == b => 0,
                    (Valve::Supply, Valve::Exhaust) | (Valve::Exhaust, Valve::Supply) => 2,
                    _ => 1,
                };
                count += n;
                assert_eq!(o.switch_count, count);
                if o.fault.is_some() {
                    assert_eq!(o.valve, Valve::Closed);
                    assert_eq!(o.mode, Mode::Fault);
                    assert_eq!(o.w, 0.0);
                } else if dwell == 0.0 {
                    assert_eq!(o.valve, Valve::from_w(o.w));
                }
                // Dwell: a normal (non-fault) change happens only after 3 samples held.
                if n > 0 {
                    if o.fault.is_none() {
                        assert!(dwell == 0.0 || held >= 3, "switched after {held} samples");
                    }
                    held = 1;
                } else {
                    held = held.saturating_add(1);
                }
                assert!(o.V1.is_finite() && o.V2.is_finite() && o.velocity_est.is_finite() && o.x3_est.is_finite());
                prev = o.valve;
            }
        }
    }
}

#[test]
fn transitions_count() {
    assert_eq!(Valve::Closed.transitions(Valve::Supply), 1);
    assert_eq!(Valve::Supply.transitions(Valve::Exhaust), 2);
    assert_eq!(Valve::Exhaust.transitions(Valve::Closed), 1);
    assert_eq!(Valve::Supply.transitions(Valve::Supply), 0);
}

#[test]
fn dwell_holds_state() {
    let mut cfg = Config::default();
    cfg.valve.min_dwell = 3e-3;
    cfg.deactivation.mode = DeactivationMode::None;
    cfg.law = Law::Global;
    let mut ctl = Controller::new(&cfg).unwrap();
    let m = at_rest(&cfg, 0.010);
    // Reference above: supply; then immediately below: exhaust wanted but held.
    assert_eq!(ctl.step(m, 0.015).valve, Valve::Supply);
    let o = ctl.step(m, 0.005);
    assert!(o.w < 0.0);
    assert_eq!(o.valve, Valve::Supply);
    assert_eq!(ctl.step(m, 0.005).valve, Valve::Supply);
    assert_eq!(ctl.step(m, 0.005).valve, Valve::Exhaust);
    assert_eq!(ctl.step(m, 0.005).switch_count, 3);
}

fn settle(ctl: &mut Controller, cfg: &Config) {
    for _ in 0..5 {
        ctl.step(at_rest(cfg, 0.012), 0.012);
    }
}

#[test]
fn sensor_faults_and_recovery() {
    let cfg = Config::default();
    let p = cfg.params;
    let good = at_rest(&cfg, 0.012);
    let cases: [(Measurement, f64, FaultCode); 9] = [
        (Measurement { position: f64::NAN, ..good }, 0.012, FaultCode::PositionInvalid),
        (Measurement { position: f64::INFINITY, ..good }, 0.012, FaultCode::PositionInvalid),
        (Measurement { pressure: f64::NAN, ..good }, 0.012, FaultCode::PressureInvalid),
        (Measurement { position: 0.03, ..good }, 0.012, FaultCode::PositionOutOfRange),
        (Measurement { position: -0.002, ..good }, 0.012, FaultCode::PositionOutOfRange),
        (Measurement { pressure: 13e5, ..good }, 0.012, FaultCode::PressureOutOfRange),
        (Measurement { pressure: 0.2e5, ..good }, 0.012, FaultCode::PressureOutOfRange),
        (Measurement { age: cfg.faults.max_age + 1, ..good }, 0.012, FaultCode::Stale),
        (good, f64::NAN, FaultCode::ReferenceInvalid),
    ];
    for (bad, xr, code) in cases {
        let mut ctl = Controller::new(&cfg).unwrap();
        settle(&mut ctl, &cfg);
        let o = ctl.step(bad, xr);
        assert_eq!(o.fault, Some(code), "{bad:?}");
        assert_eq!((o.valve, o.mode), (Valve::Closed, Mode::Fault));
        assert!(!code.description().is_empty() && code.code() != 0);
        assert_eq!(FaultCode::from_i32(code.code()), Some(code));
        // Recovery after recovery_samples good samples; the filter restarts at rest.
        for i in 1..cfg.faults.recovery_samples {
            let o = ctl.step(good, 0.012);
            assert_eq!(o.mode, Mode::Fault, "sample {i}");
        }
        let o = ctl.step(good, 0.012);
        assert_eq!(o.fault, None);
        assert_ne!(o.mode, Mode::Fault);
        assert_eq!(o.velocity_est, 0.0);
    }
    // Age exactly max_age is still fresh enough.
    let mut ctl = Controller::new(&cfg).unwrap();
    assert_eq!(ctl.step(Measurement { age: cfg.faults.max_age, ..good }, 0.012).fault, None);
    // A reference outside the stroke is clamped, not a fault.
    let o = ctl.step(good, 0.1);
    assert_eq!((o.fault, o.x1_ref), (None, p.stroke));
    let o = ctl.step(good, -0.1);
    assert_eq!((o.fault, o.x1_ref), (None, 0.0));
    // A fault during recovery restarts the count.
    let mut ctl = Controller::new(&cfg).unwrap();
    ctl.step(Measurement { position: f64::NAN, ..good }, 0.012);
    for _ in 0..cfg.faults.recovery_samples - 1 {
        ctl.step(good, 0.012);
    }
    assert_eq!(ctl.step(Measurement { age: 99, ..good }, 0.012).fault, Some(FaultCode::Stale));
    for _ in 0..cfg.faults.recovery_samples - 1 {
        assert_eq!(ctl.step(good, 0.012).mode, Mode::Fault);
    }
    assert_eq!(ctl.step(good, 0.012).fault, None);
}

#[test]
fn stuck_pressure_detected_only_with_valve_open() {
    let cfg = Config::default();
    // Piston at 10 mm, reference 20 mm: the law keeps the supply open, but the pressure
    // reading never changes -> stuck after dead time + stuck_samples.
    let m = at_rest(&cfg, 0.010);
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut first_fault = None;
    for k in 0..100 {
        let o = ctl.step(m, 0.020);
        if o.fault.is_some() {
            first_fault = Some((k, o.fault));
            break;
        }
        assert_eq!(o.valve, Valve::Supply);
    }
    let (k, f) = first_fault.expect("stuck not detected");
    assert_eq!(f, Some(FaultCode::PressureStuck));
    assert!(k >= cfg.faults.stuck_samples as usize && k <= cfg.faults.stuck_samples as usize + 3, "k {k}");
    // Same bit-identical pressure at rest with the valves closed: never a fault.
    let mut ctl = Controller::new(&cfg).unwrap();
    for _ in 0..1000 {
        assert_eq!(ctl.step(m, 0.010).fault, None);
    }
    // Detector off with stuck_samples = 0.
    let mut c0 = cfg;
    c0.faults.stuck_samples = 0;
    let mut ctl = Controller::new(&c0).unwrap();
    for _ in 0..200 {
        assert_eq!(ctl.step(m, 0.020).fault, None);
    }
}

#[test]
fn state_restore_is_exact() {
    let cfg = Config::default();
    let mut r = Rng(42);
    let mut ctl = Controller::new(&cfg).unwrap();
    for _ in 0..300 {
        let x = r.unif(0.005, 0.015);
        let mut m = at_rest(&cfg, x);
        m.pressure *= r.unif(0.9, 1.1);
        ctl.step(m, 0.01);
    }
    let saved = ctl.state();
    let mut copy = ctl; // Copy: preview on a copy
    let mut outs = Vec::new();
    let mut inputs = Vec::new();
    for i in 0..300 {
        let m = Measurement { position: r.unif(0.0, 0.02), pressure: r.unif(1e5, 9e5), age: (i % 7) as u32 };
        inputs.push(m);
        outs.push(copy.step(m, 0.012));
    }
    let mut fresh = Controller::new(&cfg).unwrap();
    fresh.restore(&saved);
    // Compared through Debug, which is exact for every f64 and equal for NaN (a faulty sample
    // leaves prev_position/prev_pressure NaN, and NaN != NaN under PartialEq).
    let same = |a: &ControllerState, b: &ControllerState| format!("{a:?}") == format!("{b:?}");
    assert!(same(&fresh.state(), &saved));
    for (m, o) in inputs.iter().zip(&outs) {
        assert_eq!(fresh.step(*m, 0.012), *o);
    }
    assert!(same(&fresh.state(), &copy.state()));
}

#[test]
fn enum_codes() {
    use clutch_control::DeactivationMode as D;
    for l in [Law::Combined, Law::Local, Law::Global, Law::PwmPid] {
        assert_eq!(Law::from_i32(l as i32), Some(l));
    }
    for d in [D::None, D::Lyapunov, D::Position, D::PositionHysteresis] {
        assert_eq!(D::from_i32(d as i32), Some(d));
    }
    assert_eq!(Law::from_i32(4), None);
    assert_eq!(D::from_i32(-1), None);
    assert_eq!(Valve::from_i32(Valve::Exhaust.code()), Some(Valve::Exhaust));
}

#[test]
fn validate_names_the_field() {
    let ok = Config::default();
    assert_eq!(ok.validate(), Ok(()));
    let cases: Vec<(&str, Box<dyn Fn(&mut Config)>)> = vec![
        ("params.A", Box::new(|c| c.params.A = 0.0)),
        ("params.A", Box::new(|c| c.params.A = f64::NAN)),
        ("params.P0", Box::new(|c| c.params.P0 = -1.0)),
        ("params.T0", Box::new(|c| c.params.T0 = f64::INFINITY)),
        ("params.M", Box::new(|c| c.params.M = 0.0)),
        ("params.M", Box::new(|c| c.params.M = -10.0)),
        ("params.PS", Box::new(|c| c.params.PS = 1.0e5)),
        ("params.D", Box::new(|c| c.params.D = -1.0)),
        ("params.Kl", Box::new(|c| c.params.Kl = f64::NAN)),
        ("params.V0", Box::new(|c| c.params.V0 = 0.0)),
        ("params.Umax", Box::new(|c| c.params.Umax = 0.0)),
        ("params.k", Box::new(|c| c.params.k = 0.0)),
        ("params.beta1", Box::new(|c| c.params.beta1 = 0.0)),
        ("params.lambda2", Box::new(|c| c.params.lambda2 = f64::NEG_INFINITY)),
        ("params.stroke", Box::new(|c| c.params.stroke = 0.0)),
        ("params.Ts", Box::new(|c| c.params.Ts = 0.0)),
        ("params.delta", Box::new(|c| c.params.delta = f64::NAN)),
        ("params.delta", Box::new(|c| c.params.delta = 1e306)),
        ("c1", Box::new(|c| *c.real_mut("c1").unwrap() = f64::NAN)),
        ("c2", Box::new(|c| *c.real_mut("c2").unwrap() = -1.0)),
        ("band", Box::new(|c| *c.real_mut("band").unwrap() = -1e-3)),
        ("band_leave", Box::new(|c| *c.real_mut("band_leave").unwrap() = 0.05e-3)),
        ("min_dwell", Box::new(|c| *c.real_mut("min_dwell").unwrap() = f64::NAN)),
        ("min_dwell", Box::new(|c| *c.real_mut("min_dwell").unwrap() = 1e4)),
        ("velocity_pole", Box::new(|c| *c.real_mut("velocity_pole").unwrap() = 0.0)),
        ("pos_margin", Box::new(|c| *c.real_mut("pos_margin").unwrap() = 0.02)),
        ("p_max", Box::new(|c| *c.real_mut("p_max").unwrap() = 0.4e5)),
        ("p_min", Box::new(|c| *c.real_mut("p_min").unwrap() = f64::NAN)),
        ("valve_dead_time", Box::new(|c| *c.real_mut("valve_dead_time").unwrap() = -1e-3)),
        ("recovery_samples", Box::new(|c| *c.count_mut("recovery_samples").unwrap() = 0)),
    ];
    for (field, f) in cases {
        let mut c = ok;
        f(&mut c);
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, field, "{e:?}");
        assert!(Controller::<f64>::new(&c).is_err());
        assert!(format!("{e}").contains(field));
    }
    // Settings that contradict each other, only while the adaptive controller is on: the
    // boundary-layer hold and the rest prediction need the averaged air.
    let mut c = Config::adaptive();
    *c.bool_mut("x3_average").unwrap() = false;
    let e = c.validate().unwrap_err();
    assert_eq!(e.field, "boundary_layer", "{e:?}");
    assert!(format!("{e}").contains("x3_average"), "{e}");
    *c.real_mut("boundary_layer").unwrap() = 0.0;
    let e = c.validate().unwrap_err();
    assert_eq!(e.field, "rest_predict", "{e:?}");
    assert!(format!("{e}").contains("x3_average"), "{e}");
    *c.bool_mut("rest_predict").unwrap() = false;
    assert_eq!(c.validate(), Ok(()));
    *c.bool_mut("adaptive").unwrap() = false;
    *c.bool_mut("rest_predict").unwrap() = true;
    *c.real_mut("boundary_layer").unwrap() = 0.3;
    assert_eq!(c.validate(), Ok(()), "nothing contradicts while the adaptive controller is off");
}

/// The flat parameters' table covers the nested configuration exactly: each name sets a leaf
/// of its own, and no numeric or boolean leaf is without a name (set every parameter through
/// the table, and every such leaf of the Debug rendering differs from the default).
#[test]
fn every_config_field_is_a_flat_parameter() {
    let d = Config::default();
    let mut c = d;
    for (i, n) in Config::REAL_PARAMETERS.iter().enumerate() {
        let f = c.real_mut(n).unwrap();
        *f = *f * 1.5 + 1.0 + i as f64;
    }
    for n in Config::BOOLEAN_PARAMETERS {
        let f = c.bool_mut(n).unwrap();
        *f = !*f;
    }
    for n in Config::COUNT_PARAMETERS {
        *c.count_mut(n).unwrap() += 7;
    }
    // "key: value" pieces of the Debug rendering; struct and enum names start upper case.
    let leaves = |c: &Config| -> Vec<(String, String)> {
        format!("{c:?}")
            .replace(['{', '}'], ",")
            .split(',')
            .filter_map(|p| p.trim().split_once(": ").map(|(k, v)| (k.to_string(), v.trim().to_string())))
            .filter(|(_, v)| !v.starts_with(|ch: char| ch.is_ascii_uppercase()))
            .collect()
    };
    let (a, b) = (leaves(&d), leaves(&c));
    assert_eq!(a.len(), b.len());
    let unnamed: Vec<&String> = a.iter().zip(&b).filter(|(x, y)| x == y).map(|(x, _)| &x.0).collect();
    assert!(unnamed.is_empty(), "leaves no flat parameter sets: {unnamed:?}");
    let n = Config::REAL_PARAMETERS.len() + Config::BOOLEAN_PARAMETERS.len() + Config::COUNT_PARAMETERS.len();
    assert_eq!(a.len(), n, "each flat parameter sets a leaf of its own");
}
