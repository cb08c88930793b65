//! The FMI 3.0 entry points of the packaged 3.0 archives under a hostile host, through the raw C
//! symbols: NULL pointers, calls in the wrong state, unknown and mistyped value references,
//! mismatched counts, functions of the parts of the standard these FMUs do not offer, and
//! corrupted or forged FMU states. Every call must return a status (Error where the standard says
//! the call failed) with a message through the 3.0 logger, never fmi3Fatal, never a crash; and a
//! state serialised by the 2.0 face must restore through the 3.0 face (one byte format).
//! Last, a seeded fuzzer of random fmi3 call sequences with the same oracles (tests/fuzz.rs is
//! the deeper one, on the 2.0 face of the same layer; `CLUTCH_FUZZ_SEED` and `CLUTCH_FUZZ_ITERS`
//! apply to both).

#![allow(non_snake_case)] // the fields and locals are the C symbols' names

mod common;

use common::{fix_crc, fmu_path, payload_offset, Loaded, ACTUATOR, CONTROLLER};
use common::fmi3::{record, Api, Inst, Logger, Sink, St, ERROR, FATAL, OK};
use std::ffi::{c_char, c_void, CString};
use std::path::PathBuf;

struct Fmu {
    api: Api,
    token: String,
    _dir: tempfile::TempDir,
}

fn load(id: &str) -> Fmu {
    let path: PathBuf = fmu_path(&format!("fmi3/{id}"));
    let dir = tempfile::tempdir().unwrap();
    zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap().extract(dir.path()).unwrap();
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
    let root = model_description::parse_tree(&xml).unwrap();
    let token = root.attr("instantiationToken").expect("an instantiationToken").to_string();
    let api = Api::load(&dir.path().join("binaries/x86_64-linux").join(format!("{id}.so"))).unwrap();
    Fmu { api, token, _dir: dir }
}

/// One instance with its log; freed on drop.
struct I<'a> {
    f: &'a Fmu,
    c: Inst,
    log: Box<Sink>,
}

impl Drop for I<'_> {
    fn drop(&mut self) {
        unsafe { (self.f.api.fmi3FreeInstance)(self.c) }
    }
}

impl<'a> I<'a> {
    fn new(f: &'a Fmu) -> I<'a> {
        let log = Box::new(Sink::default());
        let (name, token) = (CString::new("hostile").unwrap(), CString::new(f.token.as_str()).unwrap());
        let env = &*log as *const Sink as *mut c_void;
        let c = unsafe {
            (f.api.fmi3InstantiateCoSimulation)(name.as_ptr(), token.as_ptr(), std::ptr::null(), 0, 1, 0, 0, std::ptr::null(), 0, env, Some(record), std::ptr::null())
        };
        assert!(!c.is_null());
        I { f, c, log }
    }
    /// A Model Exchange instance (the actuator offers it).
    fn model_exchange(f: &'a Fmu) -> I<'a> {
        let log = Box::new(Sink::default());
        let (name, token) = (CString::new("hostile-me").unwrap(), CString::new(f.token.as_str()).unwrap());
        let env = &*log as *const Sink as *mut c_void;
        let c = unsafe { (f.api.fmi3InstantiateModelExchange)(name.as_ptr(), token.as_ptr(), std::ptr::null(), 0, 1, env, Some(record)) };
        assert!(!c.is_null(), "{:?}", log.0.lock().unwrap());
        I { f, c, log }
    }
    fn init(&self) {
        unsafe {
            assert_eq!((self.f.api.fmi3EnterInitializationMode)(self.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!((self.f.api.fmi3ExitInitializationMode)(self.c), OK);
        }
    }
    fn step(&self, t: f64, h: f64) -> St {
        let (mut a, mut b, mut c, mut last) = (7u8, 7u8, 7u8, -1.0);
        let st = unsafe { (self.f.api.fmi3DoStep)(self.c, t, h, 1, &mut a, &mut b, &mut c, &mut last) };
        if st == OK {
            assert_eq!((a, b, c, last), (0, 0, 0, t + h));
        }
        st
    }
    fn get(&self, vrs: &[u32]) -> (St, Vec<f64>) {
        let mut v = vec![f64::NAN; vrs.len()];
        let st = unsafe { (self.f.api.fmi3GetFloat64)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr(), v.len()) };
        (st, v)
    }
    /// The last message, which must be an error naming `func` and containing `what`.
    fn refused(&self, st: St, func: &str, what: &str) {
        assert_eq!(st, ERROR, "{func}: {what}");
        let log = self.log.0.lock().unwrap();
        let (s, cat, msg) = log.last().cloned().unwrap_or_default();
        assert_eq!((s, cat.as_str()), (ERROR, "logStatusError"), "{msg}");
        assert!(msg.starts_with(func) && msg.contains(what), "expected {func}: ...{what}..., got {msg}");
    }
    fn state_bytes(&self) -> Vec<u8> {
        let api = &self.f.api;
        let mut s = std::ptr::null_mut();
        let mut n = 0;
        unsafe {
            assert_eq!((api.fmi3GetFMUState)(self.c, &mut s), OK);
            assert_eq!((api.fmi3SerializedFMUStateSize)(self.c, s, &mut n), OK);
            let mut b = vec![0u8; n];
            assert_eq!((api.fmi3SerializeFMUState)(self.c, s, b.as_mut_ptr(), n), OK);
            assert_eq!((api.fmi3FreeFMUState)(self.c, &mut s), OK);
            b
        }
    }
}

#[test]
fn instantiation_refuses_what_it_cannot_serve() {
    let f = load(ACTUATOR);
    let log = Box::new(Sink::default());
    let env = &*log as *const Sink as *mut c_void;
    let name = CString::new("x").unwrap();
    let good = CString::new(f.token.as_str()).unwrap();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    let empty = CString::new("  ").unwrap();
    let api = &f.api;
    let controller = load(CONTROLLER);
    let controller_token = CString::new(controller.token.as_str()).unwrap();
    let cs = |name: *const c_char, token: *const c_char, event_mode: u8, logger: Option<Logger>| unsafe {
        (api.fmi3InstantiateCoSimulation)(name, token, std::ptr::null(), 0, 0, event_mode, 0, std::ptr::null(), 0, env, logger, std::ptr::null())
    };
    for (what, c) in [
        ("NULL name", cs(std::ptr::null(), good.as_ptr(), 0, Some(record))),
        ("blank name", cs(empty.as_ptr(), good.as_ptr(), 0, Some(record))),
        ("NULL token", cs(name.as_ptr(), std::ptr::null(), 0, Some(record))),
        ("wrong token", cs(name.as_ptr(), wrong.as_ptr(), 0, Some(record))),
        ("event mode", cs(name.as_ptr(), good.as_ptr(), 1, Some(record))),
        ("NULL logger", cs(name.as_ptr(), good.as_ptr(), 0, None)),
        ("Model Exchange of the controller", unsafe {
            (controller.api.fmi3InstantiateModelExchange)(name.as_ptr(), controller_token.as_ptr(), std::ptr::null(), 0, 0, env, Some(record))
        }),
        ("Model Exchange, wrong token", unsafe { (api.fmi3InstantiateModelExchange)(name.as_ptr(), wrong.as_ptr(), std::ptr::null(), 0, 0, env, Some(record)) }),
    ] {
        assert!(c.is_null(), "{what}: instantiated");
    }
    let log = log.0.lock().unwrap();
    let msgs: Vec<&str> = log.iter().map(|(_, _, m)| m.as_str()).collect();
    assert_eq!(log.len(), 7, "one error line per refusal with a logger: {msgs:?}");
    assert!(log.iter().all(|(s, _, _)| *s == ERROR));
    for part in ["instanceName", "instantiationToken", "instantiationToken mismatch", "hasEventMode", "Co-Simulation only"] {
        assert!(msgs.iter().any(|m| m.contains(part)), "no message about {part}: {msgs:?}");
    }
    assert!(msgs.iter().all(|m| m.starts_with("fmi3Instantiate")), "{msgs:?}");
}

#[test]
fn wrong_states_null_pointers_and_bad_references_are_errors() {
    let f = load(CONTROLLER);
    let api = &f.api;
    unsafe {
        // No instance at all: a status, nothing to log to.
        assert_eq!((api.fmi3DoStep)(std::ptr::null_mut(), 0.0, 1e-3, 0, std::ptr::null_mut(), std::ptr::null_mut(), std::ptr::null_mut(), std::ptr::null_mut()), ERROR);
        (api.fmi3FreeInstance)(std::ptr::null_mut());
    }
    let i = I::new(&f);
    // Wrong state: a getter and a step before initialisation.
    i.refused(i.get(&[1]).0, "fmi3GetFloat64", "illegal call sequence");
    unsafe { assert_eq!((api.fmi3Reset)(i.c), OK) };
    i.refused(i.step(0.0, 1e-3), "fmi3DoStep", "illegal call sequence");
    unsafe { assert_eq!((api.fmi3Reset)(i.c), OK) };
    i.init();
    let (vr_ref, vr_valve) = (1u32, 200u32); // position_ref (Float64), valve_supply (Boolean)
    let v = std::cell::RefCell::new([0.0f64; 2]);
    let b = std::cell::RefCell::new([9u8; 1]);
    type Call<'x> = Box<dyn Fn() -> St + 'x>;
    let cases: Vec<(&str, Call, &str)> = vec![
        ("fmi3GetFloat64", Box::new(|| unsafe { (api.fmi3GetFloat64)(i.c, std::ptr::null(), 1, v.borrow_mut().as_mut_ptr(), 1) }), "NULL"),
        ("fmi3GetFloat64", Box::new(|| unsafe { (api.fmi3GetFloat64)(i.c, &vr_ref, 1, std::ptr::null_mut(), 1) }), "NULL"),
        ("fmi3GetFloat64", Box::new(|| unsafe { (api.fmi3GetFloat64)(i.c, &vr_ref, 1, v.borrow_mut().as_mut_ptr(), 2) }), "nValues = 2"),
        ("fmi3GetFloat64", Box::new(|| unsafe { (api.fmi3GetFloat64)(i.c, &9999, 1, v.borrow_mut().as_mut_ptr(), 1) }), "unknown Float64 value reference 9999"),
        ("fmi3GetFloat64", Box::new(|| unsafe { (api.fmi3GetFloat64)(i.c, &vr_valve, 1, v.borrow_mut().as_mut_ptr(), 1) }), "Boolean variable valve_supply"),
        ("fmi3SetBoolean", Box::new(|| unsafe { (api.fmi3SetBoolean)(i.c, &vr_valve, 1, b.borrow().as_ptr(), 1) }), "output"),
        ("fmi3SetFloat64", Box::new(|| unsafe { (api.fmi3SetFloat64)(i.c, &vr_ref, 1, &f64::NAN, 1) }), "NaN"),
        ("fmi3GetInt8", Box::new(|| unsafe { (api.fmi3GetInt8)(i.c, &vr_ref, 1, b.borrow_mut().as_mut_ptr().cast(), 1) }), "unknown Int8 value reference 1"),
        ("fmi3DoStep", Box::new(|| unsafe { (api.fmi3DoStep)(i.c, 0.0, 1e-3, 0, std::ptr::null_mut(), std::ptr::null_mut(), std::ptr::null_mut(), std::ptr::null_mut()) }), "NULL"),
        ("fmi3GetFMUState", Box::new(|| unsafe { (api.fmi3GetFMUState)(i.c, std::ptr::null_mut()) }), "NULL"),
        ("fmi3SetFMUState", Box::new(|| unsafe { (api.fmi3SetFMUState)(i.c, std::ptr::null_mut()) }), "not a state of this instance"),
        ("fmi3SetDebugLogging", Box::new(|| unsafe { (api.fmi3SetDebugLogging)(i.c, 1, 2, std::ptr::null()) }), "NULL"),
        ("fmi3EnterEventMode", Box::new(|| unsafe { (api.fmi3EnterEventMode)(i.c) }), "illegal call sequence"),
        ("fmi3GetContinuousStates", Box::new(|| unsafe { (api.fmi3GetContinuousStates)(i.c, v.borrow_mut().as_mut_ptr(), 0) }), "created for Co-Simulation"),
    ];
    for (func, call, what) in cases {
        i.refused(call(), func, what);
        // An error leaves the instance in the Error state: reset, initialise again, continue.
        unsafe { assert_eq!((api.fmi3Reset)(i.c), OK) };
        i.init();
    }
    // Zero values of an absent type is a valid empty call; a Boolean byte other than 0/1 is true.
    unsafe {
        assert_eq!((api.fmi3GetInt8)(i.c, std::ptr::null(), 0, std::ptr::null_mut(), 0), OK);
        let mut out = [7u8];
        assert_eq!((api.fmi3GetBoolean)(i.c, &vr_valve, 1, out.as_mut_ptr(), 1), OK);
        assert!(out[0] <= 1);
    }
    assert_eq!(i.step(0.0, 1e-3), OK);
    assert!(i.log.0.lock().unwrap().iter().all(|(s, _, _)| *s != FATAL));
}

#[test]
fn model_exchange_entry_points_refuse_bad_calls() {
    let f = load(ACTUATOR);
    let api = &f.api;
    let (mut a, mut b, mut c, mut d, mut e, mut t_next) = (9u8, 9u8, 9u8, 9u8, 9u8, -1.0);
    unsafe {
        assert_eq!((api.fmi3SetContinuousStates)(std::ptr::null_mut(), [0.0; 3].as_ptr(), 3), ERROR);
        assert_eq!((api.fmi3GetContinuousStateDerivatives)(std::ptr::null_mut(), [0.0; 3].as_mut_ptr(), 3), ERROR);
    }
    let i = I::model_exchange(&f);
    let mut update = |i: &I| unsafe { (api.fmi3UpdateDiscreteStates)(i.c, &mut a, &mut b, &mut c, &mut d, &mut e, &mut t_next) };
    // Counts are facts of the model, in every state.
    let (mut nx, mut nz) = (0usize, 0usize);
    unsafe {
        assert_eq!((api.fmi3GetNumberOfContinuousStates)(i.c, &mut nx), OK);
        assert_eq!((api.fmi3GetNumberOfEventIndicators)(i.c, &mut nz), OK);
    }
    assert_eq!((nx, nz), (3, 4));
    let reset = |i: &I| unsafe { assert_eq!((api.fmi3Reset)(i.c), OK) };
    // Wrong states.
    i.refused(unsafe { (api.fmi3GetContinuousStateDerivatives)(i.c, [0.0; 3].as_mut_ptr(), 3) }, "fmi3GetContinuousStateDerivatives", "illegal call sequence");
    reset(&i);
    i.init(); // Event Mode
    i.refused(unsafe { (api.fmi3SetContinuousStates)(i.c, [0.01, 0.0, 50.0].as_ptr(), 3) }, "fmi3SetContinuousStates", "illegal call sequence");
    reset(&i);
    i.init();
    i.refused(i.step(0.0, 1e-3), "fmi3DoStep", "illegal call sequence");
    reset(&i);
    i.init();
    i.refused(unsafe { (api.fmi3UpdateDiscreteStates)(i.c, &mut 0, std::ptr::null_mut(), &mut 0, &mut 0, &mut 0, &mut 0.0) }, "fmi3UpdateDiscreteStates", "NULL");
    reset(&i);
    // In Continuous-Time Mode: sizes, NULL, NaN.
    type Call<'x> = Box<dyn Fn(&I) -> St + 'x>;
    let cases: Vec<(&str, Call, &str)> = vec![
        ("fmi3SetContinuousStates", Box::new(|i| unsafe { (api.fmi3SetContinuousStates)(i.c, [0.0; 2].as_ptr(), 2) }), "has 2 elements, but the model has 3"),
        ("fmi3SetContinuousStates", Box::new(|i| unsafe { (api.fmi3SetContinuousStates)(i.c, std::ptr::null(), 3) }), "NULL"),
        ("fmi3SetContinuousStates", Box::new(|i| unsafe { (api.fmi3SetContinuousStates)(i.c, [f64::NAN, 0.0, 50.0].as_ptr(), 3) }), "NaN"),
        ("fmi3GetContinuousStateDerivatives", Box::new(|i| unsafe { (api.fmi3GetContinuousStateDerivatives)(i.c, [0.0; 4].as_mut_ptr(), 4) }), "has 4 elements"),
        ("fmi3GetEventIndicators", Box::new(|i| unsafe { (api.fmi3GetEventIndicators)(i.c, [0.0; 3].as_mut_ptr(), 3) }), "has 3 elements, but the model has 4"),
        ("fmi3GetNominalsOfContinuousStates", Box::new(|i| unsafe { (api.fmi3GetNominalsOfContinuousStates)(i.c, std::ptr::null_mut(), 3) }), "NULL"),
        ("fmi3SetTime", Box::new(|i| unsafe { (api.fmi3SetTime)(i.c, f64::INFINITY) }), "not finite"),
        ("fmi3CompletedIntegratorStep", Box::new(|i| unsafe { (api.fmi3CompletedIntegratorStep)(i.c, 1, std::ptr::null_mut(), std::ptr::null_mut()) }), "NULL"),
        ("fmi3GetNumberOfEventIndicators", Box::new(|i| unsafe { (api.fmi3GetNumberOfEventIndicators)(i.c, std::ptr::null_mut()) }), "NULL"),
    ];
    for (func, call, what) in &cases {
        i.init();
        assert_eq!(update(&i), OK);
        unsafe { assert_eq!((api.fmi3EnterContinuousTimeMode)(i.c), OK) };
        i.refused(call(&i), func, what);
        reset(&i);
    }
    // A normal start afterwards: the initial event update, then the states and indicators.
    i.init();
    assert_eq!(update(&i), OK);
    unsafe {
        assert_eq!((api.fmi3EnterContinuousTimeMode)(i.c), OK);
        let mut x = [0.0; 3];
        assert_eq!((api.fmi3GetContinuousStates)(i.c, x.as_mut_ptr(), 3), OK);
        assert_eq!((x[0], x[1]), (0.01, 0.0));
        let (mut enter, mut terminate) = (9u8, 9u8);
        assert_eq!((api.fmi3CompletedIntegratorStep)(i.c, 1, &mut enter, &mut terminate), OK);
        assert_eq!((enter, terminate), (0, 0));
        assert_eq!((api.fmi3EnterEventMode)(i.c), OK);
        assert_eq!((api.fmi3Terminate)(i.c), OK);
    }
    assert!(i.log.0.lock().unwrap().iter().all(|(s, _, _)| *s != FATAL));
}

#[test]
fn corrupted_and_foreign_states_never_fatal_and_2_0_states_restore() {
    // outputs to compare: controller flow_cmd, velocity_est; actuator position, velocity, pressure
    for (id, outputs) in [(CONTROLLER, &[10u32, 13][..]), (ACTUATOR, &[1, 2, 3][..])] {
        let f = load(id);
        let api = &f.api;
        let i = I::new(&f);
        i.init();
        let set_point = 0.02f64;
        if id == CONTROLLER {
            unsafe { assert_eq!((api.fmi3SetFloat64)(i.c, &1, 1, &set_point, 1), OK) };
        }
        for k in 0..20 {
            assert_eq!(i.step(k as f64 * 1e-3, 1e-3), OK);
        }
        let good = i.state_bytes();
        let after = |inst: &I| {
            assert_eq!(inst.step(0.02, 1e-3), OK);
            inst.get(outputs).1.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        };
        // The reference continuation.
        let expected = after(&i);
        // Every deserialisation below is into a fresh instance and must end with a status.
        let try_bytes = |b: &[u8]| -> St {
            let fresh = I::new(&f);
            let mut s = std::ptr::null_mut();
            let st = unsafe { (api.fmi3DeserializeFMUState)(fresh.c, b.as_ptr(), b.len(), &mut s) };
            assert_ne!(st, FATAL, "{id}: deserialise returned fatal: {:?}", fresh.log.0.lock().unwrap().last());
            if st == OK {
                unsafe { assert_eq!((api.fmi3SetFMUState)(fresh.c, s), OK) };
                let st2 = fresh.step(0.02, 1e-3);
                assert_ne!(st2, FATAL, "{id}: a step after a forged state returned fatal");
            }
            st
        };
        // Truncated, envelope bytes flipped (CRC catches them), garbage.
        assert_eq!(try_bytes(&good[..good.len() - 1]), ERROR);
        assert_eq!(try_bytes(&[0u8; 64]), ERROR);
        for pos in (0..good.len()).step_by(good.len() / 16 + 1) {
            let mut b = good.clone();
            b[pos] ^= 0x5a;
            assert_eq!(try_bytes(&b), ERROR, "{id}: byte {pos} flipped");
        }
        // Payload bytes changed behind a recomputed CRC: refused or accepted, never fatal.
        let off = payload_offset(&good);
        for pos in (off..good.len() - 4).step_by((good.len() - off) / 24 + 1) {
            let mut b = good.clone();
            b[pos] = 0xff;
            fix_crc(&mut b);
            try_bytes(&b);
        }
        // The same run through the FMI 2.0 face (the 2.0 archive): its state bytes are the 3.0
        // face's, byte for byte, and continue identically here.
        let l2 = Loaded::new(id);
        let i2 = l2.inst("fmi2");
        i2.must("setup", i2.setup(0.0, None));
        i2.must("enter", i2.enter_init());
        i2.must("exit", i2.exit_init());
        if id == CONTROLLER {
            i2.must("set", i2.set_real(&[1], &[set_point]));
        }
        for k in 0..20 {
            i2.must("step", i2.do_step(k as f64 * 1e-3, 1e-3));
        }
        let bytes2 = i2.serialize(i2.get_state());
        assert_eq!(bytes2, good, "{id}: the 2.0 and 3.0 faces serialise the same state differently");
        let fresh = I::new(&f);
        let mut s = std::ptr::null_mut();
        assert_eq!(unsafe { (api.fmi3DeserializeFMUState)(fresh.c, bytes2.as_ptr(), bytes2.len(), &mut s) }, OK);
        unsafe { assert_eq!((api.fmi3SetFMUState)(fresh.c, s), OK) };
        assert_eq!(after(&fresh), expected, "{id}: a 2.0 state continued differently in 3.0");
    }
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len() as u64) as usize]
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| match v.strip_prefix("0x") {
        Some(h) => u64::from_str_radix(h, 16).ok(),
        None => v.parse().ok(),
    }).unwrap_or(default)
}

/// The value references of one type in the shipped 3.0 description.
fn vrs_of(f: &Fmu, ty: &str) -> Vec<u32> {
    let xml = std::fs::read_to_string(f._dir.path().join("modelDescription.xml")).unwrap();
    xml.lines()
        .filter(|l| l.trim_start().starts_with(&format!("<{ty} ")) && !l.contains("causality=\"independent\""))
        .map(|l| {
            let at = l.find("valueReference=\"").unwrap() + 16;
            l[at..at + l[at..].find('"').unwrap()].parse().unwrap()
        })
        .collect()
}

/// Random call sequences over the fmi3 API. Oracles: every status is OK, Warning, Discard or
/// Error (never Fatal, never anything else); every Error comes with an error line in the log; a
/// getter that returns OK wrote every value (Booleans 0 or 1); the process survives.
#[test]
fn fuzz_fmi3_call_sequences() {
    let seed = env_u64("CLUTCH_FUZZ_SEED", 0x0f3f_3c17);
    let sequences = env_u64("CLUTCH_FUZZ_ITERS", 40);
    let mut calls = 0u64;
    let mut errors = 0u64;
    let mut steps = 0u64;
    for (k, id) in [CONTROLLER, ACTUATOR].into_iter().enumerate() {
        let f = load(id);
        let api = &f.api;
        let (fl, int, bo) = (vrs_of(&f, "Float64"), vrs_of(&f, "Int32"), vrs_of(&f, "Boolean"));
        let all: Vec<u32> = fl.iter().chain(&int).chain(&bo).copied().chain([0, 9999, u32::MAX]).collect();
        for seq in 0..sequences * if id == ACTUATOR { 4 } else { 1 } {
            let mut r = Rng(seed ^ ((k as u64) << 56) ^ seq.wrapping_mul(0x1000_0001));
            let i = I::new(&f);
            let mut t = 0.0f64;
            let mut states: Vec<*mut c_void> = vec![];
            let mut blobs: Vec<Vec<u8>> = vec![];
            let n_calls = 20 + r.below(100);
            // The life cycle the choice leans towards, so that Step Mode is reached: 0
            // instantiated, 1 initialisation, 2 step mode, 3 error or terminated (reset next).
            let mut phase = 0;
            for call in 0..n_calls {
                let logged = i.log.0.lock().unwrap().len();
                let vr = [r.pick(&all), r.pick(&all)];
                let n = r.pick(&[0usize, 1, 1, 1, 2]);
                let nv = if r.below(10) == 0 { n + 1 } else { n };
                let null = r.below(12) == 0;
                let vp = |p: *const u32| if null { std::ptr::null() } else { p };
                let choice = if r.below(2) == 0 { [0, 1, 2, 14][phase] } else { r.below(16) };
                let valid = choice == [0, 1, 2, 14][phase] && r.below(4) != 0;
                let (what, st): (&str, St) = unsafe {
                    match choice {
                        0 if valid => ("EnterInitializationMode", (api.fmi3EnterInitializationMode)(i.c, 0, 0.0, 0.0, 0, 0.0)),
                        2 if valid => ("DoStep", i.step(t, 1e-3)),
                        14 if valid => ("Reset", (api.fmi3Reset)(i.c)),
                        0 => {
                            let start = r.pick(&[0.0, 0.0, 1e-3, -1.0, f64::NAN, 1e9]);
                            let st = (api.fmi3EnterInitializationMode)(i.c, r.pick(&[0, 1]), 1e-6, start, r.pick(&[0, 1]), start + r.pick(&[1.0, 0.0, -1.0]));
                            if st == OK {
                                t = start;
                            }
                            ("EnterInitializationMode", st)
                        }
                        1 => ("ExitInitializationMode", (api.fmi3ExitInitializationMode)(i.c)),
                        2..=4 => {
                            let h = r.pick(&[1e-3, 1e-3, 5e-4, 2e-3, 0.01, 0.0, -1e-3, f64::NAN, f64::INFINITY, 1e-300]);
                            let at = if r.below(8) == 0 { r.pick(&[t + 1.0, -t, f64::NAN]) } else { t };
                            let (mut a, mut b, mut c, mut last) = (0u8, 0u8, 0u8, 0.0);
                            let st = if null {
                                (api.fmi3DoStep)(i.c, at, h, 1, std::ptr::null_mut(), &mut b, &mut c, &mut last)
                            } else {
                                (api.fmi3DoStep)(i.c, at, h, 1, &mut a, &mut b, &mut c, &mut last)
                            };
                            if st == OK {
                                t = at + h;
                                steps += 1;
                            }
                            ("DoStep", st)
                        }
                        5 => {
                            const UNWRITTEN: u64 = 0x7ff8_dead_beef_0000;
                            let mut v = [f64::from_bits(UNWRITTEN); 3];
                            let st = (api.fmi3GetFloat64)(i.c, vp(vr.as_ptr()), n, v.as_mut_ptr(), nv);
                            if st == OK {
                                assert!(v[..n].iter().all(|x| x.to_bits() != UNWRITTEN), "{id}: GetFloat64 OK left a value unwritten");
                            }
                            ("GetFloat64", st)
                        }
                        6 => {
                            let x = r.pick(&[0.01, 0.02, 1e5, 0.0, -1.0, f64::NAN, f64::INFINITY, 1e300, 1e-300]);
                            ("SetFloat64", (api.fmi3SetFloat64)(i.c, vp(vr.as_ptr()), n, [x, x].as_ptr(), nv))
                        }
                        7 => {
                            let mut v = [7u8; 3];
                            let st = (api.fmi3GetBoolean)(i.c, vp(vr.as_ptr()), n, v.as_mut_ptr(), nv);
                            if st == OK {
                                assert!(v[..n].iter().all(|b| *b <= 1), "{id}: GetBoolean gave {v:?}");
                            }
                            ("GetBoolean", st)
                        }
                        8 => {
                            let b = [r.pick(&[0u8, 1, 2, 255]); 2];
                            ("SetBoolean", (api.fmi3SetBoolean)(i.c, vp(vr.as_ptr()), n, b.as_ptr(), nv))
                        }
                        9 => {
                            let x = r.pick(&[0, 1, 3, -1, i32::MAX, i32::MIN]);
                            if r.below(2) == 0 {
                                ("SetInt32", (api.fmi3SetInt32)(i.c, vp(vr.as_ptr()), n, [x, x].as_ptr(), nv))
                            } else {
                                let mut v = [0i32; 3];
                                ("GetInt32", (api.fmi3GetInt32)(i.c, vp(vr.as_ptr()), n, v.as_mut_ptr(), nv))
                            }
                        }
                        10 => {
                            let mut s = if !states.is_empty() && r.below(3) == 0 { r.pick(&states) } else { std::ptr::null_mut() };
                            let fresh = s.is_null();
                            let st = (api.fmi3GetFMUState)(i.c, &mut s);
                            if st == OK && fresh {
                                states.push(s);
                            }
                            ("GetFMUState", st)
                        }
                        11 => {
                            let mut junk = [0u64; 8];
                            let s = match r.below(4) {
                                0 => std::ptr::null_mut(),
                                1 => junk.as_mut_ptr().cast(),
                                _ if !states.is_empty() => r.pick(&states),
                                _ => std::ptr::null_mut(),
                            };
                            ("SetFMUState", (api.fmi3SetFMUState)(i.c, s))
                        }
                        12 if !states.is_empty() => {
                            let s = r.pick(&states);
                            let mut size = 0;
                            let st = (api.fmi3SerializedFMUStateSize)(i.c, s, &mut size);
                            assert_eq!(st, OK, "{id}: size of a live state");
                            let mut b = vec![0u8; size];
                            let st = (api.fmi3SerializeFMUState)(i.c, s, b.as_mut_ptr(), size);
                            if st == OK {
                                blobs.push(b);
                            }
                            ("SerializeFMUState", st)
                        }
                        12 | 13 => {
                            let mut b = if blobs.is_empty() { vec![0u8; 40] } else { blobs[r.below(blobs.len() as u64) as usize].clone() };
                            if !b.is_empty() && r.below(3) != 0 {
                                let pos = r.below(b.len() as u64) as usize;
                                b[pos] = r.next() as u8;
                                if r.below(2) == 0 && b.len() > 4 {
                                    fix_crc(&mut b);
                                }
                            }
                            let mut s = std::ptr::null_mut();
                            let st = (api.fmi3DeserializeFMUState)(i.c, b.as_ptr(), b.len(), &mut s);
                            if st == OK {
                                states.push(s);
                            }
                            ("DeserializeFMUState", st)
                        }
                        14 => match r.below(4) {
                            0 => ("Reset", (api.fmi3Reset)(i.c)),
                            1 => ("Terminate", (api.fmi3Terminate)(i.c)),
                            2 => {
                                let cats = [CString::new(r.pick(&["logEvents", "logAll", "nonsense"])).unwrap()];
                                let ptrs = [cats[0].as_ptr()];
                                ("SetDebugLogging", (api.fmi3SetDebugLogging)(i.c, r.pick(&[0, 1]), n.min(1), if null { std::ptr::null() } else { ptrs.as_ptr() }))
                            }
                            _ => ("EnterEventMode", (api.fmi3EnterEventMode)(i.c)),
                        },
                        _ => {
                            let mut flags = [0u8; 5];
                            let mut next = 0.0;
                            let [a, b, c, d, e] = &mut flags;
                            ("UpdateDiscreteStates", (api.fmi3UpdateDiscreteStates)(i.c, a, b, c, d, e, &mut next))
                        }
                    }
                };
                calls += 1;
                phase = match (what, st) {
                    (_, ERROR) | ("Terminate", OK) => 3,
                    ("EnterInitializationMode", OK) => 1,
                    ("ExitInitializationMode", OK) => 2,
                    ("Reset", OK) => 0,
                    ("DoStep", OK) => {
                        if valid {
                            t += 1e-3;
                            steps += 1;
                        }
                        2
                    }
                    _ => phase,
                };
                if what == "EnterInitializationMode" && st == OK && valid {
                    t = 0.0;
                }
                assert!((OK..=ERROR).contains(&st), "{id}: sequence {seq} call {call} ({what}): status {st}");
                if st == ERROR {
                    errors += 1;
                    let log = i.log.0.lock().unwrap();
                    assert!(log[logged..].iter().any(|(s, _, _)| *s == ERROR), "{id}: sequence {seq} call {call} ({what}): fmi3Error without an error message");
                }
            }
            for mut s in states {
                unsafe { assert_eq!((api.fmi3FreeFMUState)(i.c, &mut s), OK) };
            }
        }
    }
    println!("fmi3 fuzz (seed {seed:#x}): {calls} calls ({steps} successful steps), {errors} refused with a message, none fatal");
    assert!(steps > calls / 50, "the sequences hardly reach Step Mode: {steps} steps in {calls} calls");
}
