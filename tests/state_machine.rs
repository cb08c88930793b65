//! The FMI 2.0 Co-Simulation state machine (standard, section 4.2.4) and fmi2Instantiate's checks,
//! through the raw C symbols of the packaged binaries (libloading), with a recording logger.
//!
//! A call in a state where the standard does not allow it must return fmi2Error and log
//! "<function>: illegal call sequence"; after fmi2Error only getters, the FMU-state functions,
//! fmi2Reset and fmi2FreeInstance are allowed; fmi2Reset goes back to Instantiated with the start
//! values, and a rerun after reset is bit-identical to the first run.

mod common;

use common::*;
use std::ffi::{c_char, CString};

fn both() -> [Loaded; 2] {
    [Loaded::new(CONTROLLER), Loaded::new(ACTUATOR)]
}

/// Asserts the call returned fmi2Error and the instance logged "<func>: illegal call sequence".
fn assert_illegal(inst: &Inst, before: usize, status: Status, func: &str) {
    assert_eq!(status, ERROR, "{}: {func} in the wrong state returned {}", inst.name, status_name(status));
    let new = inst.sink.since(before);
    assert!(
        new.iter().any(|l| l.status == ERROR && l.text.contains(func) && l.text.contains("illegal call sequence")),
        "{}: {func} should log an 'illegal call sequence' error naming the function; got {new:?}",
        inst.name
    );
}

fn initialised<'a>(l: &'a Loaded, name: &str) -> Inst<'a> {
    let i = l.inst(name);
    i.must("setup", i.setup(0.0, None));
    i.must("enter", i.enter_init());
    i.must("exit", i.exit_init());
    i
}

#[test]
fn calls_in_the_wrong_state_are_illegal_call_sequences() {
    let mut rows = Vec::new();
    for l in &both() {
        let id = &l.fmu.id;
        // doStep before initialisation (Instantiated, and in Initialization Mode).
        let i = l.inst("dostep-before-init");
        let n = i.sink.len();
        assert_illegal(&i, n, i.do_step(0.0, 1e-3), "fmi2DoStep");
        rows.push(format!("{id}: fmi2DoStep in Instantiated -> Error"));
        let i = l.inst("dostep-in-init");
        i.must("setup", i.setup(0.0, None));
        i.must("enter", i.enter_init());
        let n = i.sink.len();
        assert_illegal(&i, n, i.do_step(0.0, 1e-3), "fmi2DoStep");
        rows.push(format!("{id}: fmi2DoStep in InitializationMode -> Error"));

        // exitInitializationMode twice; enterInitializationMode twice.
        let i = initialised(l, "exit-twice");
        let n = i.sink.len();
        assert_illegal(&i, n, i.exit_init(), "fmi2ExitInitializationMode");
        rows.push(format!("{id}: fmi2ExitInitializationMode twice -> Error"));
        let i = l.inst("enter-twice");
        i.must("enter", i.enter_init());
        let n = i.sink.len();
        assert_illegal(&i, n, i.enter_init(), "fmi2EnterInitializationMode");
        rows.push(format!("{id}: fmi2EnterInitializationMode twice -> Error"));
        // exit without enter
        let i = l.inst("exit-without-enter");
        let n = i.sink.len();
        assert_illegal(&i, n, i.exit_init(), "fmi2ExitInitializationMode");
        rows.push(format!("{id}: fmi2ExitInitializationMode in Instantiated -> Error"));

        // setupExperiment after init (in Initialization Mode and in StepComplete).
        let i = l.inst("setup-in-init");
        i.must("enter", i.enter_init());
        let n = i.sink.len();
        assert_illegal(&i, n, i.setup(0.0, None), "fmi2SetupExperiment");
        let i = initialised(l, "setup-after-init");
        let n = i.sink.len();
        assert_illegal(&i, n, i.setup(0.0, None), "fmi2SetupExperiment");
        rows.push(format!("{id}: fmi2SetupExperiment in InitializationMode / StepComplete -> Error"));

        // terminate before initialisation; doStep and terminate after terminate.
        let i = l.inst("terminate-early");
        let n = i.sink.len();
        assert_illegal(&i, n, i.terminate(), "fmi2Terminate");
        let i = initialised(l, "after-terminate");
        i.must("step", i.do_step(0.0, 1e-3));
        i.must("terminate", i.terminate());
        // Getters are allowed in Terminated (final values).
        let any_out = l.md().variables.iter().find(|v| v.causality == "output" && v.ty == Ty::Real).unwrap().value_reference;
        i.real(any_out);
        let n = i.sink.len();
        assert_illegal(&i, n, i.do_step(1e-3, 1e-3), "fmi2DoStep");
        rows.push(format!("{id}: fmi2DoStep after fmi2Terminate -> Error"));
        let i = initialised(l, "terminate-twice");
        i.must("terminate", i.terminate());
        let n = i.sink.len();
        assert_illegal(&i, n, i.terminate(), "fmi2Terminate");
        rows.push(format!("{id}: fmi2Terminate twice -> Error"));

        // Getters are not allowed in Instantiated (FMI 2.0 table: only after EnterInitializationMode).
        let i = l.inst("get-in-instantiated");
        let n = i.sink.len();
        assert_illegal(&i, n, i.get_real(&[any_out]).0, "fmi2GetReal");
        rows.push(format!("{id}: fmi2GetReal in Instantiated -> Error"));

        // fmi2CancelStep outside an asynchronous step.
        let i = initialised(l, "cancel");
        let n = i.sink.len();
        assert_illegal(&i, n, unsafe { (l.api.fmi2CancelStep)(i.c) }, "fmi2CancelStep");
        rows.push(format!("{id}: fmi2CancelStep without a pending step -> Error"));
    }
    println!("{}", rows.join("\n"));
}

/// After fmi2Error only getters, the FMU-state functions, reset and free work.
#[test]
fn after_an_error_only_getters_state_functions_reset_and_free_work() {
    for l in &both() {
        let md = l.md();
        let id = &l.fmu.id;
        let real_in = md.variables.iter().find(|v| v.causality == "input" && v.ty == Ty::Real);
        let out = md.variables.iter().find(|v| v.causality == "output" && v.ty == Ty::Real).unwrap().value_reference;
        let i = initialised(l, "error-state");
        i.must("step", i.do_step(0.0, 1e-3));
        let before = i.real(out);
        // Provoke fmi2Error: a step from the wrong time.
        assert_eq!(i.do_step(5.0, 1e-3), ERROR);
        // Getters: OK, and the values are those before the failed call.
        assert_eq!(i.real(out).to_bits(), before.to_bits(), "{id}: a refused step must change nothing");
        // State functions work in Error.
        let mut s = i.get_state();
        let bytes = i.serialize(s);
        assert!(!bytes.is_empty());
        // Everything else is refused.
        let calls: [(&str, &dyn Fn() -> Status); 5] = [
            ("fmi2DoStep", &|| i.do_step(1e-3, 1e-3)),
            ("fmi2Terminate", &|| i.terminate()),
            ("fmi2EnterInitializationMode", &|| i.enter_init()),
            ("fmi2ExitInitializationMode", &|| i.exit_init()),
            ("fmi2SetupExperiment", &|| i.setup(0.0, None)),
        ];
        for (func, call) in calls {
            let n = i.sink.len();
            assert_illegal(&i, n, call(), func);
        }
        if let Some(v) = real_in {
            let n = i.sink.len();
            let st = i.set_real(&[v.value_reference], &[0.01]);
            assert_illegal(&i, n, st, "fmi2SetReal");
        }
        // fmi2SetFMUstate with a state taken before the error: allowed in Error (the standard: a
        // simulation may be restarted from a formerly stored state), and stepping works again.
        i.must("free state", i.free_state(&mut s));
        assert!(s.is_null(), "fmi2FreeFMUstate must set *FMUstate to NULL");
        // Reset: back to Instantiated; a full run works.
        i.must("reset", i.reset());
        i.must("setup", i.setup(0.0, None));
        i.must("enter", i.enter_init());
        i.must("exit", i.exit_init());
        i.must("step after reset", i.do_step(0.0, 1e-3));
        println!("{id}: after fmi2Error getters and FMU-state functions work, doStep/terminate/enter/exit/setup/setReal refused, reset recovers");
    }
}

#[test]
fn set_fmu_state_recovers_from_the_error_state() {
    let l = Loaded::new(ACTUATOR);
    let md = l.md();
    let (supply, x) = (md.vr("valve_supply"), md.vr("position_true"));
    let i = initialised(&l, "recover");
    i.must("open", i.set_boolean(&[supply], &[true]));
    for k in 0..10 {
        i.must("step", i.do_step(k as f64 * 1e-3, 1e-3));
    }
    let s = i.get_state();
    let mut reference = Vec::new();
    for k in 10..30 {
        i.must("step", i.do_step(k as f64 * 1e-3, 1e-3));
        reference.push(i.real(x).to_bits());
    }
    assert_eq!(i.do_step(-1.0, 1e-3), ERROR);
    i.must("fmi2SetFMUstate in Error", i.set_state(s));
    let mut again = Vec::new();
    for k in 10..30 {
        i.must("step after recovery", i.do_step(k as f64 * 1e-3, 1e-3));
        again.push(i.real(x).to_bits());
    }
    assert_eq!(again, reference, "restarting from a stored state after fmi2Error continues bit for bit");
}

/// fmi2Reset: back to Instantiated with the XML's start values; the rerun is bit-identical.
#[test]
fn reset_restores_start_values_and_the_rerun_is_bit_identical() {
    let [c, p] = both();
    let h = 1e-3;
    let reference = |t: f64| if t < 0.05 { 0.010 } else { 0.016 };
    let mut pair = Pair::new(&c, &p, "reset", 0.010, reference(0.0));
    let first = run_trace(&mut pair, 0, 300, h, reference);

    // Change parameters away from their start values, so reset has something to undo.
    let c_delta = c.md().vr("delta");
    let p_d = p.md().vr("D");
    for inst in [&pair.ctrl, &pair.plant] {
        inst.must("reset", inst.reset());
    }
    pair.ctrl.must("set delta", pair.ctrl.set_real(&[c_delta], &[5.0]));
    pair.plant.must("set D", pair.plant.set_real(&[p_d], &[1234.0]));
    for inst in [&pair.ctrl, &pair.plant] {
        inst.must("reset again", inst.reset());
        // Reset is Instantiated: a getter is an illegal call there, a setter of a parameter is fine.
        let n = inst.sink.len();
        let any = inst_first_real(&c, &p, inst);
        assert_illegal(inst, n, inst.get_real(&[any]).0, "fmi2GetReal");
        inst.must("reset after probing", inst.reset());
    }
    // Start values after reset (read in Initialization Mode).
    for (inst, l) in [(&pair.ctrl, &c), (&pair.plant, &p)] {
        inst.must("setup", inst.setup(0.0, None));
        inst.must("enter", inst.enter_init());
        let mut n = 0;
        for v in l.md().variables.iter().filter(|v| v.start().is_some()) {
            let start = v.start().unwrap();
            let got = match v.ty {
                Ty::Real => inst.real(v.value_reference),
                Ty::Integer => f64::from(inst.integers(&[v.value_reference])[0]),
                _ => f64::from(u8::from(inst.booleans(&[v.value_reference])[0])),
            };
            let want = if v.ty == Ty::Boolean { f64::from(u8::from(start == "true")) } else { start.parse().unwrap() };
            assert_eq!(got, want, "{}: {} after fmi2Reset", l.fmu.id, v.name);
            n += 1;
        }
        println!("{}: {n} start values back after fmi2Reset", l.fmu.id);
        inst.must("reset", inst.reset());
    }
    pair.init(0.010, reference(0.0));
    let second = run_trace(&mut pair, 0, 300, h, reference);
    assert_eq!(first.len(), second.len());
    let diff = first.iter().zip(&second).position(|(a, b)| a != b);
    assert_eq!(diff, None, "the run after fmi2Reset differs from the first run at step {diff:?}");
    println!("rerun after fmi2Reset: 300 steps, {} output values each, bit-identical", first[0].len());
}

fn inst_first_real(c: &Loaded, p: &Loaded, inst: &Inst) -> u32 {
    let md = if inst.name.ends_with("controller") { c.md() } else { p.md() };
    md.variables.iter().find(|v| v.ty == Ty::Real).unwrap().value_reference
}

// ---------------------------------------------------------------------------------------------
// fmi2Instantiate

fn cs(s: &str) -> CString {
    CString::new(s).unwrap()
}

#[test]
fn instantiate_checks_guid_logger_name_and_type() {
    for l in &both() {
        let id = &l.fmu.id;
        let guid = cs(l.guid());
        let name = cs("inst");
        let res = cs("file:///tmp/");
        let null = std::ptr::null::<c_char>();
        unsafe {
            // Wrong GUID: NULL and a message naming the mismatch.
            let bad = cs("{00000000-0000-0000-0000-000000000000}");
            let r = instantiate_raw(&l.api, name.as_ptr(), CO_SIMULATION, bad.as_ptr(), res.as_ptr(), true, true);
            assert!(r.c.is_null(), "{id}: a wrong GUID must give NULL");
            let log = r.sink.all();
            assert!(
                log.iter().any(|m| m.status == ERROR && m.text.contains("GUID") && m.text.contains(l.guid())),
                "{id}: a wrong GUID must be logged with both GUIDs; got {log:?}"
            );
            println!("{id}: wrong GUID -> NULL, logged: {}", log[0].text);
            // The other FMU's GUID.
            let other = if id == CONTROLLER { Loaded::new(ACTUATOR) } else { Loaded::new(CONTROLLER) };
            let og = cs(other.guid());
            let r = instantiate_raw(&l.api, name.as_ptr(), CO_SIMULATION, og.as_ptr(), res.as_ptr(), true, true);
            assert!(r.c.is_null(), "{id}: the other FMU's GUID must give NULL");
            // NULL GUID.
            let r = instantiate_raw(&l.api, name.as_ptr(), CO_SIMULATION, null, res.as_ptr(), true, true);
            assert!(r.c.is_null() && r.sink.len() == 1, "{id}: a NULL GUID must give NULL and one message");
            // NULL logger (the callback struct has no logger): NULL, and nothing to crash on.
            let r = instantiate_raw(&l.api, name.as_ptr(), CO_SIMULATION, guid.as_ptr(), res.as_ptr(), false, true);
            assert!(r.c.is_null(), "{id}: a NULL logger must give NULL");
            // NULL callback struct.
            let c = (l.api.fmi2Instantiate)(name.as_ptr(), CO_SIMULATION, guid.as_ptr(), res.as_ptr(), std::ptr::null(), 0, 1);
            assert!(c.is_null(), "{id}: NULL functions must give NULL");
            // Empty, blank and NULL instance names.
            for n in [cs(""), cs("   ")] {
                let r = instantiate_raw(&l.api, n.as_ptr(), CO_SIMULATION, guid.as_ptr(), res.as_ptr(), true, true);
                assert!(r.c.is_null(), "{id}: instance name {n:?} must give NULL");
                assert!(r.sink.all().iter().any(|m| m.status == ERROR && m.text.contains("instanceName")), "{id}: {:?}", r.sink.all());
            }
            let r = instantiate_raw(&l.api, null, CO_SIMULATION, guid.as_ptr(), res.as_ptr(), true, true);
            assert!(r.c.is_null(), "{id}: a NULL instance name must give NULL");
            // Model Exchange: the actuator offers it, the controller does not.
            let r = instantiate_raw(&l.api, name.as_ptr(), MODEL_EXCHANGE, guid.as_ptr(), res.as_ptr(), true, true);
            if id == CONTROLLER {
                assert!(r.c.is_null(), "{id}: fmi2ModelExchange must give NULL (Co-Simulation only)");
                assert!(r.sink.all().iter().any(|m| m.text.contains("Co-Simulation only")));
            } else {
                assert!(!r.c.is_null(), "{id}: fmi2ModelExchange must be accepted: {}", r.sink.texts());
                drop(Inst::from_raw(&l.api, r, "me"));
            }
            // Unknown fmuType value.
            let r = instantiate_raw(&l.api, name.as_ptr(), 7, guid.as_ptr(), res.as_ptr(), true, true);
            assert!(r.c.is_null(), "{id}: fmuType 7 must give NULL");

            // Resource locations that must be accepted.
            let dir_uri = l.fmu.resource_uri();
            for uri in ["file:///tmp/a%20b/", "file:/tmp/x", "/tmp/with space/res", "file://localhost/tmp/x", dir_uri.as_str()] {
                let u = cs(uri);
                let r = instantiate_raw(&l.api, name.as_ptr(), CO_SIMULATION, guid.as_ptr(), u.as_ptr(), true, true);
                assert!(!r.c.is_null(), "{id}: resource location {uri:?} must be accepted; log: {}", r.sink.texts());
                let i = Inst::from_raw(&l.api, r, "res");
                // And the instance works.
                i.must("setup", i.setup(0.0, None));
                i.must("enter", i.enter_init());
                i.must("exit", i.exit_init());
                i.must("step", i.do_step(0.0, 1e-3));
            }
            // NULL resource location: these FMUs need no resources.
            let r = instantiate_raw(&l.api, name.as_ptr(), CO_SIMULATION, guid.as_ptr(), null, true, true);
            assert!(!r.c.is_null(), "{id}: NULL fmuResourceLocation");
            drop(Inst::from_raw(&l.api, r, "nullres"));
            // An instance name that looks like a format string is passed as data, not as a format.
            let fmt_name = cs("%s%n%n%x");
            let r = instantiate_raw(&l.api, fmt_name.as_ptr(), CO_SIMULATION, guid.as_ptr(), res.as_ptr(), true, true);
            assert!(!r.c.is_null());
            let i = Inst::from_raw(&l.api, r, "%s%n%n%x");
            assert_eq!(i.do_step(0.0, 1e-3), ERROR);
            let last = i.last_log();
            assert_eq!(last.instance, "%s%n%n%x", "{id}: instanceName reaches the logger unchanged");
            assert_eq!(last.format, "%s");
        }
        println!("{id}: wrong/foreign/NULL GUID, NULL logger, NULL functions, empty/blank/NULL name, ME and bad fmuType -> NULL; 5 resource URIs and NULL accepted");
    }
}

#[test]
fn version_and_types_platform() {
    for l in &both() {
        unsafe {
            assert_eq!(std::ffi::CStr::from_ptr((l.api.fmi2GetVersion)()).to_str().unwrap(), "2.0");
            assert_eq!(std::ffi::CStr::from_ptr((l.api.fmi2GetTypesPlatform)()).to_str().unwrap(), "default");
        }
    }
}

/// A communication step longer than Ts is legal (fmi2OK), but the controller holds its inputs over
/// the step's samples: it says so once per instance, with the number of samples, and not for steps
/// of at most Ts.
#[test]
fn a_step_over_several_samples_is_said_once() {
    let l = Loaded::new(CONTROLLER);
    let said = |i: &Inst| i.sink.all().into_iter().filter(|l| l.text.contains("holds its inputs")).collect::<Vec<_>>();
    let i = initialised(&l, "ts-steps");
    for k in 0..20 {
        i.must("doStep 1 ms", i.do_step(k as f64 * 1e-3, 1e-3));
    }
    assert!(said(&i).is_empty(), "a 1 ms step is one sample: {:?}", said(&i));
    let i = initialised(&l, "10ms-steps");
    for k in 0..5 {
        i.must("doStep 10 ms", i.do_step(k as f64 * 1e-2, 1e-2));
    }
    let lines = said(&i);
    assert_eq!(lines.len(), 1, "said once: {lines:?}");
    assert_eq!(lines[0].status, OK);
    assert!(lines[0].text.contains("for 10 samples"), "{:?}", lines[0].text);
}

/// Both valves commanded open together is legal input (the plant takes both flows), but no
/// controller gives it: the plant says so once per instance, and not for one valve at a time.
#[test]
fn both_valves_open_is_said_once() {
    let l = Loaded::new(ACTUATOR);
    let (supply, exhaust) = (l.vr("valve_supply"), l.vr("valve_exhaust"));
    let said = |i: &Inst| i.sink.all().into_iter().filter(|l| l.text.contains("both commanded open")).collect::<Vec<_>>();
    let i = initialised(&l, "one-valve");
    for (k, v) in [[true, false], [false, true], [false, false]].iter().enumerate() {
        i.must("set valves", i.set_boolean(&[supply, exhaust], v));
        i.must("doStep", i.do_step(k as f64 * 1e-3, 1e-3));
    }
    assert!(said(&i).is_empty(), "one valve at a time: {:?}", said(&i));
    let i = initialised(&l, "both-valves");
    for (k, v) in [[true, true], [false, false], [true, true]].iter().enumerate() {
        i.must("set valves", i.set_boolean(&[supply, exhaust], v));
        i.must("doStep", i.do_step(k as f64 * 1e-3, 1e-3));
    }
    let lines = said(&i);
    assert_eq!(lines.len(), 1, "said once: {lines:?}");
    assert_eq!(lines[0].status, OK);
}
