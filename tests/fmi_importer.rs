//! The packaged FMUs through an independent importer, the third-party `fmi` crate: it unzips the
//! archive, reads the shipped modelDescription.xml, checks the platform, loads the binary and
//! calls it the way any FMI 2.0 master would. If our layer only worked with our own helpers, this
//! is where it would show.
//!
//! - closed loop: set point steps 10 -> 13 mm and 10 -> 7 mm, settling and valve exclusivity;
//! - interface sanity: every variable of the shipped XML is get-able with its type, start values
//!   read back, ModelStructure consistent with the variables.

mod common;

use common::{ModelDescription, Ty, ACTUATOR, CONTROLLER};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::{FmiImport, FmiStatus};

fn import(id: &str) -> (Fmi2Import, ModelDescription) {
    let path = common::fmu_path(id);
    let imp = fmi::import::from_path::<Fmi2Import>(&path).unwrap_or_else(|e| panic!("fmi crate cannot import {}: {e}", path.display()));
    let md = common::read_description(imp.archive_path());
    (imp, md)
}

struct StepResult {
    settle_time: Option<f64>,
    final_error_mm: f64,
    max_dev_after_settle_mm: f64,
    overshoot_mm: f64,
    both_open_steps: usize,
    valve_changes: usize,
    hold_dev_mm: f64,
}

/// 1 s at 1 ms: the set point is 10 mm until 0.1 s, then `target`. Controller doStep first (it
/// reads the plant at t), then the plant with the valve commands, as python/clutchsim/master.py does.
fn closed_loop_step(target: f64) -> StepResult {
    let (ci, cmd) = import(CONTROLLER);
    let (pi, pmd) = import(ACTUATOR);
    let mut c = ci.instantiate_cs("controller", false, true).expect("instantiate controller");
    let mut p = pi.instantiate_cs("actuator", false, true).expect("instantiate actuator");
    let w = common::Wiring::new(&cmd, &pmd);
    let h = 1e-3;
    let n = 1000u32;
    let t_step = 0.1;
    let reference = |t: f64| if t < t_step - 1e-9 { 0.010 } else { target };

    c.setup_experiment(None, 0.0, Some(f64::from(n) * h)).unwrap();
    p.setup_experiment(None, 0.0, Some(f64::from(n) * h)).unwrap();
    p.set_real(&[w.p_start], &[0.010]).unwrap();
    p.enter_initialization_mode().unwrap();
    c.enter_initialization_mode().unwrap();
    let mut y = [0.0; 2];
    p.get_real(&[w.p_pos, w.p_pres], &mut y).unwrap();
    assert_eq!(y[0], 0.010, "the plant starts at position_start");
    c.set_real(&[w.c_pos, w.c_pres, w.c_ref], &[y[0], y[1], reference(0.0)]).unwrap();
    p.exit_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();

    let mut xs = Vec::with_capacity(n as usize);
    let mut both_open = 0;
    let mut changes = 0;
    let mut last = (0, 0);
    for i in 0..n {
        let t = f64::from(i) * h;
        p.get_real(&[w.p_pos, w.p_pres], &mut y).unwrap();
        c.set_real(&[w.c_pos, w.c_pres, w.c_ref], &[y[0], y[1], reference(t)]).unwrap();
        c.do_step(t, h, true).unwrap();
        let mut v = [0; 3];
        c.get_boolean(&[w.c_supply, w.c_exhaust, w.c_fault], &mut v).unwrap();
        assert_eq!(v[2], 0, "controller fault at t = {t}");
        if v[0] != 0 && v[1] != 0 {
            both_open += 1;
        }
        if (v[0], v[1]) != last {
            changes += 1;
            last = (v[0], v[1]);
        }
        p.set_boolean(&[w.p_supply, w.p_exhaust], &v[..2]).unwrap();
        p.do_step(t, h, true).unwrap();
        let mut x = [0.0];
        p.get_real(&[w.p_true], &mut x).unwrap();
        xs.push((t + h, x[0]));
    }
    c.terminate().unwrap();
    p.terminate().unwrap();

    let tol = 0.2e-3;
    let hold_dev = xs.iter().filter(|(t, _)| *t <= t_step).map(|(_, x)| (x - 0.010).abs()).fold(0.0, f64::max);
    // Settling time: the first instant after which the position stays within tol of the target.
    let last_out = xs.iter().rposition(|(t, x)| *t > t_step && (x - target).abs() > tol);
    let settle_time = match last_out {
        None => Some(0.0),
        Some(k) if k + 1 < xs.len() => Some(xs[k + 1].0 - t_step),
        _ => None,
    };
    let after: Vec<f64> = xs.iter().filter(|(t, _)| *t > t_step).map(|(_, x)| *x).collect();
    let overshoot = if target > 0.010 {
        after.iter().map(|x| x - target).fold(0.0, f64::max)
    } else {
        after.iter().map(|x| target - x).fold(0.0, f64::max)
    };
    let settle_at = settle_time.unwrap_or(1.0) + t_step;
    let max_dev_after = xs.iter().filter(|(t, _)| *t >= settle_at).map(|(_, x)| (x - target).abs()).fold(0.0, f64::max);
    StepResult {
        settle_time,
        final_error_mm: (xs.last().unwrap().1 - target) * 1e3,
        max_dev_after_settle_mm: max_dev_after * 1e3,
        overshoot_mm: overshoot * 1e3,
        both_open_steps: both_open,
        valve_changes: changes,
        hold_dev_mm: hold_dev * 1e3,
    }
}

fn check_step(target: f64) {
    let r = closed_loop_step(target);
    println!(
        "set point 10 -> {:.0} mm through the fmi crate: settling time (0.2 mm band) {}, overshoot {:.3} mm, \
         final error {:+.4} mm, max |error| after settling {:.4} mm, valve command changes {}, \
         both valves open in {} steps, drift while holding 10 mm {:.4} mm",
        target * 1e3,
        r.settle_time.map_or("never".into(), |s| format!("{:.3} s", s)),
        r.overshoot_mm,
        r.final_error_mm,
        r.max_dev_after_settle_mm,
        r.valve_changes,
        r.both_open_steps,
        r.hold_dev_mm
    );
    assert_eq!(r.both_open_steps, 0, "supply and exhaust valve must never be open together");
    assert!(r.hold_dev_mm <= 0.2, "the loop must hold 10 mm before the step (drift {} mm)", r.hold_dev_mm);
    let s = r.settle_time.expect("the position never settled within 0.2 mm of the set point");
    assert!(s <= 0.2, "settling time {s:.3} s exceeds 0.2 s");
    assert!(r.valve_changes > 0, "the valves never moved");
}

#[test]
fn closed_loop_step_up_10_to_13_mm() {
    check_step(0.013);
}

#[test]
fn closed_loop_step_down_10_to_7_mm() {
    check_step(0.007);
}

/// The shipped XML against the binary: every variable is get-able with its declared type after
/// initialisation (this guards the dispatch build.rs generates), parameters and inputs read back
/// their start values, and ModelStructure lists exactly the outputs.
#[test]
fn every_variable_of_the_shipped_xml_is_gettable() {
    for id in [CONTROLLER, ACTUATOR] {
        let (imp, md) = import(id);
        assert_eq!(md.fmi_version, "2.0");
        let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
        for flag in ["canGetAndSetFMUstate", "canSerializeFMUstate", "canHandleVariableCommunicationStepSize"] {
            assert!(cs.flag(flag), "{id}: {flag} should be true");
        }
        assert!(!cs.flag("canBeInstantiatedOnlyOncePerProcess"));
        for cat in ["logEvents", "logStatusWarning", "logStatusError", "logStatusFatal", "logAll"] {
            assert!(md.log_categories.iter().any(|c| c == cat), "{id}: log category {cat} missing");
        }

        // Unique value references per type; ModelStructure indices valid and complete.
        let mut seen = std::collections::HashSet::new();
        for v in &md.variables {
            assert!(seen.insert((v.ty, v.value_reference)), "{id}: value reference {} used twice for {:?}", v.value_reference, v.ty);
            assert!(matches!(v.ty, Ty::Real | Ty::Integer | Ty::Boolean), "{id}: unexpected type {:?}", v.ty);
        }
        let outputs: Vec<usize> = md.variables.iter().filter(|v| v.causality == "output").map(|v| v.index).collect();
        let listed: Vec<usize> = md.outputs.iter().map(|u| u.index).collect();
        assert_eq!(listed, outputs, "{id}: ModelStructure/Outputs must list every output, in order");
        // No direct feedthrough: no output depends on an input (in Model Exchange they depend
        // on states, which are outputs or locals).
        for u in &md.outputs {
            let i = u.index;
            let deps = u.dependencies.as_deref().unwrap_or_else(|| panic!("{id}: output {i} declares its dependencies"));
            for d in deps.split_whitespace() {
                let d: usize = d.parse().unwrap();
                assert_ne!(md.variables[d - 1].causality, "input", "{id}: output {i} depends on the input {d}");
            }
        }
        // InitialUnknowns = outputs with initial="calculated"/"approx" and (Model Exchange) the
        // calculated state derivatives, which are locals here (no calculated parameters).
        let expected_iu: Vec<usize> = md
            .variables
            .iter()
            .filter(|v| (v.causality == "output" || v.derivative.is_some()) && v.initial.as_deref() != Some("exact"))
            .map(|v| v.index)
            .collect();
        let iu: Vec<usize> = md.initial_unknowns.iter().map(|u| u.index).collect();
        assert_eq!(iu, expected_iu, "{id}: InitialUnknowns");
        let (states, me) = if id == ACTUATOR { (3, Some(ACTUATOR)) } else { (0, None) };
        let offered = md.model_exchange.as_ref().map(|i| i.model_identifier.as_str());
        assert_eq!((md.derivatives.len(), offered), (states, me), "{id}: Model Exchange");

        let mut inst = imp.instantiate_cs("sanity", false, true).expect("instantiate");
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        // In Initialization Mode: everything is get-able too (outputs reflect the start values).
        get_all(&mut inst, &md, "initialization mode");
        inst.exit_initialization_mode().unwrap();
        let values = get_all(&mut inst, &md, "after initialisation");
        let mut checked = 0;
        for (v, value) in md.variables.iter().zip(&values) {
            if let Some(start) = v.start() {
                let want: f64 = match v.ty {
                    Ty::Boolean => f64::from(u8::from(start == "true" || start == "1")),
                    _ => start.parse().unwrap_or_else(|_| panic!("{id}: start of {} is {start:?}", v.name)),
                };
                assert_eq!(*value, want, "{id}: {} reads {value}, its start value is {start}", v.name);
                checked += 1;
            }
        }
        // One step, then everything again.
        inst.do_step(0.0, 1e-3, true).unwrap();
        get_all(&mut inst, &md, "after one step");
        inst.terminate().unwrap();
        get_all(&mut inst, &md, "after terminate");
        println!("{id}: {} variables get-able with their types in 4 states, {checked} start values read back", md.variables.len());
    }
}

/// Gets every variable, one call per variable and one call per type with all of them.
fn get_all(inst: &mut fmi::fmi2::instance::InstanceCS, md: &ModelDescription, when: &str) -> Vec<f64> {
    let id = md.model_identifier();
    let mut out = Vec::new();
    for v in &md.variables {
        let x = match v.ty {
            Ty::Real => {
                let mut x = [0.0];
                inst.get_real(&[v.value_reference], &mut x).unwrap_or_else(|e| panic!("{id} {when}: fmi2GetReal({}) = {e:?}", v.name));
                assert!(x[0].is_finite(), "{id} {when}: {} = {}", v.name, x[0]);
                x[0]
            }
            Ty::Integer => {
                let mut x = [0];
                inst.get_integer(&[v.value_reference], &mut x).unwrap_or_else(|e| panic!("{id} {when}: fmi2GetInteger({}) = {e:?}", v.name));
                f64::from(x[0])
            }
            Ty::Boolean => {
                let mut x = [7];
                inst.get_boolean(&[v.value_reference], &mut x).unwrap_or_else(|e| panic!("{id} {when}: fmi2GetBoolean({}) = {e:?}", v.name));
                assert!(x[0] == 0 || x[0] == 1, "{id} {when}: {} = {} is not fmi2True/fmi2False", v.name, x[0]);
                f64::from(x[0])
            }
            t => panic!("{id}: type {t:?}"),
        };
        out.push(x);
    }
    // All of one type in a single call must give the same values as one by one.
    for ty in [Ty::Real, Ty::Integer, Ty::Boolean] {
        let (vrs, single): (Vec<u32>, Vec<f64>) =
            md.variables.iter().zip(&out).filter(|(v, _)| v.ty == ty).map(|(v, x)| (v.value_reference, *x)).unzip();
        let all: Vec<f64> = match ty {
            Ty::Real => {
                let mut x = vec![0.0; vrs.len()];
                inst.get_real(&vrs, &mut x).unwrap();
                x
            }
            Ty::Integer => {
                let mut x = vec![0; vrs.len()];
                inst.get_integer(&vrs, &mut x).unwrap();
                x.into_iter().map(f64::from).collect()
            }
            _ => {
                let mut x = vec![0; vrs.len()];
                inst.get_boolean(&vrs, &mut x).unwrap();
                x.into_iter().map(f64::from).collect()
            }
        };
        assert_eq!(all, single, "{id} {when}: a vector get of all {ty:?} variables differs from single gets");
    }
    out
}

/// FMU state through the fmi crate's own wrappers: serialise from one instance, deserialise into
/// a fresh one, and both continue identically.
#[test]
fn fmu_state_round_trip_through_the_fmi_crate() {
    let (imp, md) = import(ACTUATOR);
    let supply = md.vr("valve_supply");
    let x = md.vr("position_true");
    let mut a = imp.instantiate_cs("a", false, true).unwrap();
    a.setup_experiment(None, 0.0, None).unwrap();
    a.enter_initialization_mode().unwrap();
    a.exit_initialization_mode().unwrap();
    a.set_boolean(&[supply], &[1]).unwrap();
    for i in 0..20 {
        a.do_step(f64::from(i) * 1e-3, 1e-3, true).unwrap();
    }
    let s = a.get_fmu_state().unwrap();
    let bytes = a.serialize_fmu_state(&s).unwrap();
    let mut b = imp.instantiate_cs("b", false, true).unwrap();
    let sb = b.deserialize_fmu_state(&bytes).unwrap();
    b.set_fmu_state(&sb).ok().unwrap();
    let (mut xa, mut xb) = ([0.0], [0.0]);
    for i in 20..60 {
        a.do_step(f64::from(i) * 1e-3, 1e-3, true).unwrap();
        b.do_step(f64::from(i) * 1e-3, 1e-3, true).unwrap();
        a.get_real(&[x], &mut xa).unwrap();
        b.get_real(&[x], &mut xb).unwrap();
        assert_eq!(xa[0].to_bits(), xb[0].to_bits(), "step {i}");
    }
    println!("fmi crate: {} state bytes, 40 steps bit-identical after restoring into another instance", bytes.len());
}
