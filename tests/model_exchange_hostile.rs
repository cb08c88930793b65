//! The FMI 2.0 Model Exchange entry points under a hostile host, through the raw C symbols of
//! the packaged archives: no instance, NULL pointers, calls in the wrong state (states set before
//! Continuous-Time Mode, derivatives before initialisation), vectors of the wrong size, NaN and
//! Inf states and times, Model Exchange calls on a Co-Simulation instance, a Co-Simulation FMU
//! state restored into a Model Exchange instance. Every call returns fmi2Error with one message
//! naming the function, never fmi2Fatal; after a reset the instance runs normally. (The FMI 3.0
//! face of the same layer functions: tests/fmi3_hostile.rs.)

mod common;

use common::{instantiate_raw, Inst, Loaded, ACTUATOR, CONTROLLER, ERROR, EventInfo, FATAL, MODEL_EXCHANGE, OK};
use std::ffi::CString;

fn me_instance(l: &Loaded) -> Inst<'_> {
    let name = CString::new("me").unwrap();
    let guid = CString::new(l.guid()).unwrap();
    let r = unsafe { instantiate_raw(&l.api, name.as_ptr(), MODEL_EXCHANGE, guid.as_ptr(), std::ptr::null(), true, true) };
    Inst::from_raw(&l.api, r, "me")
}

/// The call failed with fmi2Error and its last log line is an error naming `func` with `what`.
fn refused(i: &Inst, st: i32, func: &str, what: &str) {
    assert_eq!(st, ERROR, "{func} ({what}) returned {st}");
    let last = i.last_log();
    assert_eq!(last.status, ERROR, "{last:?}");
    assert!(last.text.starts_with(func) && last.text.contains(what), "expected {func}: ...{what}..., got {:?}", last.text);
}

#[test]
fn model_exchange_entry_points_refuse_bad_calls() {
    let l = Loaded::new(ACTUATOR);
    let api = &l.api;
    let null = std::ptr::null_mut();
    let mut x = [0.0f64; 3];
    let mut z = [0.0f64; 4];
    let mut info = EventInfo::default();
    unsafe {
        // No instance: a status, nobody to tell.
        assert_eq!((api.fmi2SetContinuousStates)(null, x.as_ptr(), 3), ERROR);
        assert_eq!((api.fmi2GetDerivatives)(null, x.as_mut_ptr(), 3), ERROR);
        assert_eq!((api.fmi2NewDiscreteStates)(null, &mut info), ERROR);
        assert_eq!((api.fmi2SetTime)(null, 0.0), ERROR);
    }
    let i = me_instance(&l);
    let init = |i: &Inst| {
        i.must("setup", i.setup(0.0, None));
        i.must("enter", i.enter_init());
        i.must("exit", i.exit_init());
    };
    let reset = |i: &Inst| i.must("reset", i.reset());
    type Case<'x> = (&'static str, &'static str, &'static str, Box<dyn Fn(&Inst) -> i32 + 'x>);
    // (stage the call is made in, function, expected message, call)
    let cases: Vec<Case> = vec![
        ("instantiated", "fmi2GetDerivatives", "illegal call sequence", Box::new(|i| unsafe { (api.fmi2GetDerivatives)(i.c, [0.0; 3].as_mut_ptr(), 3) })),
        ("instantiated", "fmi2SetContinuousStates", "illegal call sequence", Box::new(|i| unsafe { (api.fmi2SetContinuousStates)(i.c, [0.01, 0.0, 50.0].as_ptr(), 3) })),
        ("event", "fmi2SetContinuousStates", "illegal call sequence", Box::new(|i| unsafe { (api.fmi2SetContinuousStates)(i.c, [0.01, 0.0, 50.0].as_ptr(), 3) })),
        ("event", "fmi2CompletedIntegratorStep", "illegal call sequence", Box::new(|i| unsafe { (api.fmi2CompletedIntegratorStep)(i.c, 1, &mut 0, &mut 0) })),
        ("event", "fmi2EnterEventMode", "illegal call sequence", Box::new(|i| unsafe { (api.fmi2EnterEventMode)(i.c) })),
        ("event", "fmi2DoStep", "illegal call sequence", Box::new(|i| i.do_step(0.0, 1e-3))),
        ("continuous", "fmi2NewDiscreteStates", "illegal call sequence", Box::new(|i| unsafe { (api.fmi2NewDiscreteStates)(i.c, &mut EventInfo::default()) })),
        ("event", "fmi2NewDiscreteStates", "NULL", Box::new(|i| unsafe { (api.fmi2NewDiscreteStates)(i.c, std::ptr::null_mut()) })),
        ("continuous", "fmi2SetContinuousStates", "has 2 elements, but the model has 3", Box::new(|i| unsafe { (api.fmi2SetContinuousStates)(i.c, [0.0; 2].as_ptr(), 2) })),
        ("continuous", "fmi2SetContinuousStates", "has 4 elements, but the model has 3", Box::new(|i| unsafe { (api.fmi2SetContinuousStates)(i.c, [0.0; 4].as_ptr(), 4) })),
        ("continuous", "fmi2SetContinuousStates", "NULL", Box::new(|i| unsafe { (api.fmi2SetContinuousStates)(i.c, std::ptr::null(), 3) })),
        ("continuous", "fmi2SetContinuousStates", "NaN", Box::new(|i| unsafe { (api.fmi2SetContinuousStates)(i.c, [0.01, f64::NAN, 50.0].as_ptr(), 3) })),
        ("continuous", "fmi2SetContinuousStates", "inf", Box::new(|i| unsafe { (api.fmi2SetContinuousStates)(i.c, [0.01, 0.0, f64::INFINITY].as_ptr(), 3) })),
        ("continuous", "fmi2GetDerivatives", "has 0 elements", Box::new(|i| unsafe { (api.fmi2GetDerivatives)(i.c, [0.0; 3].as_mut_ptr(), 0) })),
        ("continuous", "fmi2GetDerivatives", "NULL", Box::new(|i| unsafe { (api.fmi2GetDerivatives)(i.c, std::ptr::null_mut(), 3) })),
        ("continuous", "fmi2GetEventIndicators", "has 3 elements, but the model has 4", Box::new(|i| unsafe { (api.fmi2GetEventIndicators)(i.c, [0.0; 3].as_mut_ptr(), 3) })),
        ("continuous", "fmi2GetContinuousStates", "has 1 elements", Box::new(|i| unsafe { (api.fmi2GetContinuousStates)(i.c, [0.0; 3].as_mut_ptr(), 1) })),
        ("continuous", "fmi2GetNominalsOfContinuousStates", "NULL", Box::new(|i| unsafe { (api.fmi2GetNominalsOfContinuousStates)(i.c, std::ptr::null_mut(), 3) })),
        ("continuous", "fmi2SetTime", "not finite", Box::new(|i| unsafe { (api.fmi2SetTime)(i.c, f64::NAN) })),
        ("continuous", "fmi2CompletedIntegratorStep", "NULL", Box::new(|i| unsafe { (api.fmi2CompletedIntegratorStep)(i.c, 1, std::ptr::null_mut(), &mut 0) })),
        ("continuous", "fmi2SetReal", "fixed parameter", Box::new(|i| i.set_real(&[20], &[0.01]))),
    ];
    for (stage, func, what, call) in &cases {
        if *stage != "instantiated" {
            init(&i);
        }
        if *stage == "continuous" {
            unsafe {
                let mut info = EventInfo::default();
                assert_eq!((api.fmi2NewDiscreteStates)(i.c, &mut info), OK);
                assert_eq!((api.fmi2EnterContinuousTimeMode)(i.c), OK);
            }
        }
        refused(&i, call(&i), func, what);
        reset(&i);
    }
    // After all that: a normal start, and the vectors are what the XML says.
    init(&i);
    unsafe {
        assert_eq!((api.fmi2NewDiscreteStates)(i.c, &mut info), OK);
        assert_eq!(info.new_discrete_states_needed, 0);
        assert_eq!((api.fmi2EnterContinuousTimeMode)(i.c), OK);
        assert_eq!((api.fmi2GetContinuousStates)(i.c, x.as_mut_ptr(), 3), OK);
        assert_eq!(x[0], 0.01, "x1 starts at position_start");
        assert_eq!(x[1], 0.0);
        assert_eq!((api.fmi2GetEventIndicators)(i.c, z.as_mut_ptr(), 4), OK);
        assert!(z.iter().all(|v| *v > 0.0), "no event at the start: {z:?}");
        let mut dx = [f64::NAN; 3];
        assert_eq!((api.fmi2GetDerivatives)(i.c, dx.as_mut_ptr(), 3), OK);
        assert_eq!(dx, [0.0, 0.0, 0.0], "at rest with shut valves nothing moves");
        // A state slightly past the upper stop (a solver's overshoot) is taken; the event update
        // puts the piston on the stop and says the states changed.
        assert_eq!((api.fmi2SetTime)(i.c, 0.1), OK);
        assert_eq!((api.fmi2SetContinuousStates)(i.c, [0.025 + 1e-9, 0.05, 400.0].as_ptr(), 3), OK);
        assert_eq!((api.fmi2GetEventIndicators)(i.c, z.as_mut_ptr(), 4), OK);
        assert!(z[1] < 0.0, "the upper stop's indicator is negative: {z:?}");
        assert_eq!((api.fmi2EnterEventMode)(i.c), OK);
        assert_eq!((api.fmi2NewDiscreteStates)(i.c, &mut info), OK);
        assert_eq!(info.values_changed, 1);
        assert_eq!((api.fmi2GetContinuousStates)(i.c, x.as_mut_ptr(), 3), OK);
        assert_eq!((x[0], x[1]), (0.025, 0.0));
        assert_eq!((api.fmi2Terminate)(i.c), OK);
    }
    assert!(i.sink.all().iter().all(|l| l.status != FATAL));
}

#[test]
fn model_exchange_and_co_simulation_do_not_mix() {
    let l = Loaded::new(ACTUATOR);
    let api = &l.api;
    // A Co-Simulation instance refuses the Model Exchange functions.
    let cs = l.inst("cs");
    cs.must("setup", cs.setup(0.0, None));
    cs.must("enter", cs.enter_init());
    let mut x = [0.0; 3];
    refused(&cs, unsafe { (api.fmi2GetContinuousStates)(cs.c, x.as_mut_ptr(), 3) }, "fmi2GetContinuousStates", "created for Co-Simulation");
    cs.must("reset", cs.reset());
    cs.must("setup", cs.setup(0.0, None));
    cs.must("enter", cs.enter_init());
    cs.must("exit", cs.exit_init());
    cs.must("step", cs.do_step(0.0, 1e-3));
    // Its FMU state (Step Complete) cannot be restored into a Model Exchange instance.
    let bytes = cs.serialize(cs.get_state());
    let me = me_instance(&l);
    let (st, _) = me.deserialize(&bytes);
    refused(&me, st, "fmi2DeSerializeFMUstate", "cannot be in");
    // The controller offers Co-Simulation only.
    let c = Loaded::new(CONTROLLER);
    let name = CString::new("me").unwrap();
    let guid = CString::new(c.guid()).unwrap();
    let r = unsafe { instantiate_raw(&c.api, name.as_ptr(), MODEL_EXCHANGE, guid.as_ptr(), std::ptr::null(), true, true) };
    assert!(r.c.is_null());
    assert!(r.sink.all().iter().any(|m| m.status == ERROR && m.text.contains("Co-Simulation only")), "{}", r.sink.texts());
}

#[test]
fn model_exchange_state_save_and_restore() {
    let l = Loaded::new(ACTUATOR);
    let api = &l.api;
    let i = me_instance(&l);
    i.must("setup", i.setup(0.0, None));
    i.must("enter", i.enter_init());
    i.must("exit", i.exit_init());
    unsafe {
        let mut info = EventInfo::default();
        i.must("supply", i.set_boolean(&[200], &[true]));
        assert_eq!((api.fmi2NewDiscreteStates)(i.c, &mut info), OK);
        assert_eq!((info.next_event_time_defined, info.next_event_time), (1, 0.001), "the command acts after the dead time");
        // The saved state holds the pending command: restored into a fresh instance, the event
        // at 1 ms opens the valve there too.
        let bytes = i.serialize(i.get_state());
        let j = me_instance(&l);
        let (st, s) = j.deserialize(&bytes);
        assert_eq!(st, OK, "{}", j.sink.texts());
        assert_eq!(j.set_state(s), OK);
        for inst in [&i, &j] {
            assert_eq!((api.fmi2EnterContinuousTimeMode)(inst.c), OK);
            assert_eq!((api.fmi2SetTime)(inst.c, 0.001), OK);
            let mut dx = [0.0; 3];
            assert_eq!((api.fmi2GetDerivatives)(inst.c, dx.as_mut_ptr(), 3), OK);
            assert_eq!(dx[2], 0.0, "no flow before the event");
            assert_eq!((api.fmi2EnterEventMode)(inst.c), OK);
            assert_eq!((api.fmi2NewDiscreteStates)(inst.c, &mut info), OK);
            assert_eq!((api.fmi2GetDerivatives)(inst.c, dx.as_mut_ptr(), 3), OK);
            assert!(dx[2] > 0.0, "the supply valve is open after the event: {dx:?}");
        }
    }
}
