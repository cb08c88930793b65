//! Bad-input harness: every way a host can call the FMUs wrongly, through the raw C
//! symbols. Each case runs on a fresh instance, and its status, the expected status and the
//! logged message are tabulated (run with `--nocapture` to see the table). A case passes when the
//! status is the one expected (fmi2Error for every misuse), the message names the problem, every
//! message went through the "%s" format, and the process survives.

mod common;

use common::*;
use std::ffi::{c_char, c_int, c_void, CString};
use std::time::Duration;

#[derive(Clone, Copy, PartialEq, Debug)]
enum Stage {
    Instantiated,
    Init,
    /// Initialised and stepped once: the FMU's time is 1 ms.
    Stepping,
}

struct Row {
    fmu: String,
    case: String,
    expected: Status,
    got: Status,
    log: String,
    pass: bool,
}

struct Harness<'a> {
    l: &'a Loaded,
    rows: Vec<Row>,
}

const T1: f64 = 1e-3;

impl<'a> Harness<'a> {
    fn fresh(&self, stage: Stage, stop: Option<f64>) -> Inst<'a> {
        let i = self.l.inst("harness");
        if stage != Stage::Instantiated {
            i.must("setup", i.setup(0.0, stop));
            i.must("enter", i.enter_init());
        }
        if stage == Stage::Stepping {
            i.must("exit", i.exit_init());
            i.must("step", i.do_step(0.0, T1));
        }
        i
    }

    /// Runs `f` on a fresh instance; `want_log` must appear in a message logged by the call
    /// (for fmi2Error) — None for calls that need not log (OK).
    fn case(&mut self, name: &str, stage: Stage, expected: Status, want_log: Option<&str>, f: impl FnOnce(&Inst<'a>) -> Status) {
        self.case_stop(name, stage, None, expected, want_log, f)
    }

    fn case_stop(
        &mut self,
        name: &str,
        stage: Stage,
        stop: Option<f64>,
        expected: Status,
        want_log: Option<&str>,
        f: impl FnOnce(&Inst<'a>) -> Status,
    ) {
        let i = self.fresh(stage, stop);
        let n = i.sink.len();
        let got = f(&i);
        let new = i.sink.since(n);
        let log = new.iter().map(|l| l.text.clone()).collect::<Vec<_>>().join(" | ");
        let formats_ok = i.sink.all().iter().all(|l| l.format == "%s");
        let log_ok = match want_log {
            Some(w) => new.iter().any(|l| l.status == got && l.text.contains(w)),
            None => true,
        };
        // After an error the instance must still answer a getter and be freed (Drop).
        if got == ERROR {
            let vr = self.l.md().variables.iter().find(|v| v.ty == Ty::Real).unwrap().value_reference;
            let (s, _) = i.get_real(&[vr]);
            assert!(s == OK || s == ERROR, "getter after an error returned {}", status_name(s));
        }
        self.rows.push(Row {
            fmu: self.l.fmu.id.clone(),
            case: name.into(),
            expected,
            got,
            log: if log.is_empty() { "-".into() } else { log },
            pass: got == expected && log_ok && formats_ok,
        });
    }

    /// A case with no instance to log to.
    fn row(&mut self, name: &str, expected: Status, got: Status, note: &str) {
        self.rows.push(Row {
            fmu: self.l.fmu.id.clone(),
            case: name.into(),
            expected,
            got,
            log: note.into(),
            pass: got == expected,
        });
    }
}

fn print_table(rows: &[Row]) {
    println!("{:<16} {:<62} {:<8} {:<8} {:<4} logged message", "FMU", "case", "expected", "got", "ok");
    for r in rows {
        let mut log = r.log.clone();
        if log.len() > 150 {
            let mut cut = 150;
            while !log.is_char_boundary(cut) {
                cut -= 1;
            }
            log.truncate(cut);
            log.push('…');
        }
        println!(
            "{:<16} {:<62} {:<8} {:<8} {:<4} {}",
            r.fmu,
            r.case,
            status_name(r.expected),
            status_name(r.got),
            if r.pass { "ok" } else { "FAIL" },
            log
        );
    }
    let failed = rows.iter().filter(|r| !r.pass).count();
    println!("{} cases, {} passed, {failed} failed", rows.len(), rows.len() - failed);
}

/// A value reference that is not used by any variable of the FMU.
const UNKNOWN_VR: u32 = 987_654;

#[test]
fn bad_inputs_harness() {
    let mut all = Vec::new();
    for id in [CONTROLLER, ACTUATOR] {
        let l = Loaded::new(id);
        let md = l.md().clone();
        let api = &l.api;
        let mut h = Harness { l: &l, rows: Vec::new() };
        let null_c: Comp = std::ptr::null_mut();

        // ---- NULL instance for every function that takes one: fmi2Error (nothing to log to).
        unsafe {
            let vr = [0u32];
            let mut r = [0.0];
            let mut iv = [0];
            let mut sv = [std::ptr::null::<c_char>()];
            let mut st: *mut c_void = std::ptr::null_mut();
            let mut size = 0usize;
            let mut buf = [0 as c_char; 16];
            let mut status = 0;
            let calls: Vec<(&str, Status)> = vec![
                ("fmi2SetDebugLogging", (api.fmi2SetDebugLogging)(null_c, 1, 0, std::ptr::null())),
                ("fmi2SetupExperiment", (api.fmi2SetupExperiment)(null_c, 0, 0.0, 0.0, 0, 0.0)),
                ("fmi2EnterInitializationMode", (api.fmi2EnterInitializationMode)(null_c)),
                ("fmi2ExitInitializationMode", (api.fmi2ExitInitializationMode)(null_c)),
                ("fmi2Terminate", (api.fmi2Terminate)(null_c)),
                ("fmi2Reset", (api.fmi2Reset)(null_c)),
                ("fmi2GetReal", (api.fmi2GetReal)(null_c, vr.as_ptr(), 1, r.as_mut_ptr())),
                ("fmi2GetInteger", (api.fmi2GetInteger)(null_c, vr.as_ptr(), 1, iv.as_mut_ptr())),
                ("fmi2GetBoolean", (api.fmi2GetBoolean)(null_c, vr.as_ptr(), 1, iv.as_mut_ptr())),
                ("fmi2GetString", (api.fmi2GetString)(null_c, vr.as_ptr(), 1, sv.as_mut_ptr())),
                ("fmi2SetReal", (api.fmi2SetReal)(null_c, vr.as_ptr(), 1, r.as_ptr())),
                ("fmi2SetInteger", (api.fmi2SetInteger)(null_c, vr.as_ptr(), 1, iv.as_ptr())),
                ("fmi2SetBoolean", (api.fmi2SetBoolean)(null_c, vr.as_ptr(), 1, iv.as_ptr())),
                ("fmi2SetString", (api.fmi2SetString)(null_c, vr.as_ptr(), 1, sv.as_ptr())),
                ("fmi2GetFMUstate", (api.fmi2GetFMUstate)(null_c, &mut st)),
                ("fmi2SetFMUstate", (api.fmi2SetFMUstate)(null_c, st)),
                ("fmi2FreeFMUstate", (api.fmi2FreeFMUstate)(null_c, &mut st)),
                ("fmi2SerializedFMUstateSize", (api.fmi2SerializedFMUstateSize)(null_c, st, &mut size)),
                ("fmi2SerializeFMUstate", (api.fmi2SerializeFMUstate)(null_c, st, buf.as_mut_ptr(), buf.len())),
                ("fmi2DeSerializeFMUstate", (api.fmi2DeSerializeFMUstate)(null_c, buf.as_ptr(), buf.len(), &mut st)),
                (
                    "fmi2GetDirectionalDerivative",
                    (api.fmi2GetDirectionalDerivative)(null_c, vr.as_ptr(), 1, vr.as_ptr(), 1, r.as_ptr(), r.as_mut_ptr()),
                ),
                ("fmi2SetRealInputDerivatives", (api.fmi2SetRealInputDerivatives)(null_c, vr.as_ptr(), 1, iv.as_ptr(), r.as_ptr())),
                ("fmi2GetRealOutputDerivatives", (api.fmi2GetRealOutputDerivatives)(null_c, vr.as_ptr(), 1, iv.as_ptr(), r.as_mut_ptr())),
                ("fmi2DoStep", (api.fmi2DoStep)(null_c, 0.0, 1e-3, 1)),
                ("fmi2CancelStep", (api.fmi2CancelStep)(null_c)),
                ("fmi2GetStatus", (api.fmi2GetStatus)(null_c, 0, &mut status)),
                ("fmi2GetRealStatus", (api.fmi2GetRealStatus)(null_c, 2, r.as_mut_ptr())),
                ("fmi2GetIntegerStatus", (api.fmi2GetIntegerStatus)(null_c, 0, iv.as_mut_ptr())),
                ("fmi2GetBooleanStatus", (api.fmi2GetBooleanStatus)(null_c, 3, iv.as_mut_ptr())),
                ("fmi2GetStringStatus", (api.fmi2GetStringStatus)(null_c, 1, sv.as_mut_ptr())),
            ];
            for (f, s) in calls {
                h.row(&format!("NULL instance: {f}"), ERROR, s, "(no instance, so no logger)");
            }
            (api.fmi2FreeInstance)(null_c);
            h.row("NULL instance: fmi2FreeInstance (void)", OK, OK, "returned, no crash");
            // A pointer that is not an instance (zeroed memory): refused, not trusted.
            let mut zeros = vec![0u64; 1024];
            let fake = zeros.as_mut_ptr() as Comp;
            h.row("zeroed memory as instance: fmi2DoStep", ERROR, (api.fmi2DoStep)(fake, 0.0, 1e-3, 1), "(magic check)");
            h.row("zeroed memory as instance: fmi2GetReal", ERROR, (api.fmi2GetReal)(fake, vr.as_ptr(), 1, r.as_mut_ptr()), "(magic check)");
            (api.fmi2FreeInstance)(fake);
            h.row("zeroed memory as instance: fmi2FreeInstance (void)", OK, OK, "returned, no crash");
        }

        // ---- NULL arrays with nvr > 0, and nvr = 0 with NULL arrays (legal).
        let any_real = md.variables.iter().find(|v| v.ty == Ty::Real).unwrap().value_reference;
        let any_int = md.variables.iter().find(|v| v.ty == Ty::Integer).unwrap().value_reference;
        let any_bool = md.variables.iter().find(|v| v.ty == Ty::Boolean).unwrap().value_reference;
        let nul = std::ptr::null_mut::<c_void>();
        macro_rules! null_case {
            ($func:ident, $vr:expr, $ty:ty) => {{
                let vr = [$vr];
                let mut v: [$ty; 1] = unsafe { std::mem::zeroed() };
                h.case(concat!(stringify!($func), ": vr NULL, nvr 1"), Stage::Stepping, ERROR, Some("vr is NULL"), |i| unsafe {
                    (api.$func)(i.c, std::ptr::null(), 1, v.as_mut_ptr() as _)
                });
                h.case(concat!(stringify!($func), ": value NULL, nvr 1"), Stage::Stepping, ERROR, Some("value is NULL"), |i| unsafe {
                    (api.$func)(i.c, vr.as_ptr(), 1, nul as _)
                });
                h.case(concat!(stringify!($func), ": both NULL, nvr 0 (legal)"), Stage::Stepping, OK, None, |i| unsafe {
                    (api.$func)(i.c, std::ptr::null(), 0, nul as _)
                });
            }};
        }
        null_case!(fmi2GetReal, any_real, f64);
        null_case!(fmi2GetInteger, any_int, c_int);
        null_case!(fmi2GetBoolean, any_bool, c_int);
        null_case!(fmi2GetString, 0, *const c_char);
        null_case!(fmi2SetReal, any_real, f64);
        null_case!(fmi2SetInteger, any_int, c_int);
        null_case!(fmi2SetBoolean, any_bool, c_int);
        null_case!(fmi2SetString, 0, *const c_char);

        // ---- Unknown and wrongly typed value references.
        h.case("fmi2GetReal: unknown vr", Stage::Stepping, ERROR, Some(&format!("unknown Real value reference {UNKNOWN_VR}")), |i| {
            i.get_real(&[UNKNOWN_VR]).0
        });
        h.case("fmi2GetInteger: unknown vr", Stage::Stepping, ERROR, Some("unknown Integer value reference"), |i| {
            i.get_integer(&[UNKNOWN_VR]).0
        });
        h.case("fmi2GetBoolean: unknown vr", Stage::Stepping, ERROR, Some("unknown Boolean value reference"), |i| {
            i.get_boolean(&[UNKNOWN_VR]).0
        });
        h.case("fmi2SetReal: unknown vr", Stage::Instantiated, ERROR, Some("unknown Real value reference"), |i| {
            i.set_real(&[UNKNOWN_VR], &[1.0])
        });
        h.case("fmi2GetString: any vr (no String variables)", Stage::Stepping, ERROR, Some("unknown String value reference"), |i| unsafe {
            let mut s = [std::ptr::null::<c_char>()];
            (api.fmi2GetString)(i.c, [0u32].as_ptr(), 1, s.as_mut_ptr())
        });
        // A vr of one type used with another type's function (if that vr is free in the other type).
        for (from, to) in [(Ty::Real, Ty::Integer), (Ty::Real, Ty::Boolean), (Ty::Integer, Ty::Real), (Ty::Integer, Ty::Boolean), (Ty::Boolean, Ty::Real), (Ty::Boolean, Ty::Integer)] {
            let Some(v) = md.variables.iter().find(|v| v.ty == from && !md.variables.iter().any(|w| w.ty == to && w.value_reference == v.value_reference)) else { continue };
            let (vr, name) = (v.value_reference, v.name.clone());
            h.case(&format!("get{to:?}(vr {vr} = {from:?} {name})"), Stage::Stepping, ERROR, Some(&name), |i| match to {
                Ty::Real => i.get_real(&[vr]).0,
                Ty::Integer => i.get_integer(&[vr]).0,
                _ => i.get_boolean(&[vr]).0,
            });
        }
        // A vector with one bad vr: refused as a whole, nothing written.
        h.case("fmi2GetReal([good, unknown]): nothing written", Stage::Stepping, ERROR, Some("unknown Real"), |i| {
            let (s, v) = i.get_real(&[any_real, UNKNOWN_VR]);
            assert!(v.iter().all(|x| x.to_bits() == 0x7ff8_dead_beef_0000), "a refused get wrote values: {v:?}");
            s
        });
        let param = md.variables.iter().find(|v| v.ty == Ty::Real && v.causality == "parameter").unwrap().clone();
        h.case(&format!("fmi2SetReal([{}, unknown]): nothing applied", param.name), Stage::Init, ERROR, Some("unknown Real"), |i| {
            let before = i.real(param.value_reference);
            let s = i.set_real(&[param.value_reference, UNKNOWN_VR], &[before * 2.0 + 1.0, 1.0]);
            assert_eq!(i.real(param.value_reference), before, "a refused set changed {}", param.name);
            s
        });
        // Setting an output.
        let out = md.variables.iter().find(|v| v.ty == Ty::Real && v.causality == "output").unwrap().clone();
        h.case(&format!("fmi2SetReal(output {})", out.name), Stage::Stepping, ERROR, Some("is an output"), |i| i.set_real(&[out.value_reference], &[0.0]));

        // ---- NULL strings.
        h.case("fmi2SetString: value [NULL]", Stage::Stepping, ERROR, Some("NULL"), |i| unsafe {
            (api.fmi2SetString)(i.c, [0u32].as_ptr(), 1, [std::ptr::null::<c_char>()].as_ptr())
        });
        h.case("fmi2SetDebugLogging: categories [NULL]", Stage::Instantiated, ERROR, Some("is NULL"), |i| unsafe {
            (api.fmi2SetDebugLogging)(i.c, 1, 1, [std::ptr::null::<c_char>()].as_ptr())
        });
        h.case("fmi2SetDebugLogging: categories NULL, n = 2", Stage::Instantiated, ERROR, Some("categories is NULL"), |i| unsafe {
            (api.fmi2SetDebugLogging)(i.c, 1, 2, std::ptr::null())
        });

        // ---- NaN and Inf, inputs and parameters; bad experiment times.
        let real_param = md.variables.iter().find(|v| v.ty == Ty::Real && v.causality == "parameter").unwrap().clone();
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            h.case(&format!("fmi2SetReal(parameter {} = {x})", real_param.name), Stage::Instantiated, ERROR, Some("NaN and Inf are refused"), |i| {
                i.set_real(&[real_param.value_reference], &[x])
            });
            if let Some(inp) = md.variables.iter().find(|v| v.ty == Ty::Real && v.causality == "input") {
                let (vr, name) = (inp.value_reference, inp.name.clone());
                h.case(&format!("fmi2SetReal(input {name} = {x}) while stepping"), Stage::Stepping, ERROR, Some("NaN and Inf are refused"), |i| {
                    let before = i.real(vr);
                    let s = i.set_real(&[vr], &[x]);
                    assert_eq!(i.real(vr).to_bits(), before.to_bits(), "a refused input changed the value");
                    s
                });
            }
        }
        h.case("fmi2SetupExperiment(startTime NaN)", Stage::Instantiated, ERROR, Some("not finite"), |i| i.setup(f64::NAN, None));
        h.case("fmi2SetupExperiment(stopTime < startTime)", Stage::Instantiated, ERROR, Some("stopTime"), |i| i.setup(1.0, Some(0.5)));
        h.case("fmi2SetupExperiment(stopTime Inf)", Stage::Instantiated, ERROR, Some("stopTime"), |i| i.setup(0.0, Some(f64::INFINITY)));

        // ---- Step sizes and communication points.
        for step in [-1e-3, 0.0, -0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            h.case(&format!("fmi2DoStep(h = {step})"), Stage::Stepping, ERROR, Some("communicationStepSize"), |i| i.do_step(T1, step));
        }
        h.case_stop("fmi2DoStep past stopTime (stop 1 s, h = 10 s)", Stage::Stepping, Some(1.0), ERROR, Some("stop time"), |i| i.do_step(T1, 10.0));
        h.case_stop("fmi2DoStep ending exactly at stopTime", Stage::Stepping, Some(2e-3), OK, None, |i| i.do_step(T1, T1));
        h.case("fmi2DoStep(t skips ahead: 2 ms, FMU at 1 ms)", Stage::Stepping, ERROR, Some("is not the FMU's time"), |i| i.do_step(2e-3, T1));
        h.case("fmi2DoStep(t goes back: 0, FMU at 1 ms)", Stage::Stepping, ERROR, Some("is not the FMU's time"), |i| i.do_step(0.0, T1));
        h.case("fmi2DoStep(t = NaN)", Stage::Stepping, ERROR, Some("currentCommunicationPoint"), |i| i.do_step(f64::NAN, T1));
        h.case("fmi2DoStep(t = 1 ms + 1 ulp: master rounding, accepted)", Stage::Stepping, OK, None, |i| {
            i.do_step(f64::from_bits(T1.to_bits() + 1), T1)
        });

        // ---- Parameters: fixed after initialisation, out of range, model-invalid.
        let fixed = md.variables.iter().find(|v| v.ty == Ty::Real && v.causality == "parameter" && v.variability == "fixed").unwrap().clone();
        h.case(&format!("fmi2SetReal(fixed {}) in Initialization Mode (legal)", fixed.name), Stage::Init, OK, None, |i| {
            let x = i.real(fixed.value_reference);
            i.set_real(&[fixed.value_reference], &[x])
        });
        h.case(&format!("fmi2SetReal(fixed {}) after initialisation", fixed.name), Stage::Stepping, ERROR, Some("fixed parameter"), |i| {
            i.set_real(&[fixed.value_reference], &[1.0])
        });
        let fixed_int = md.variables.iter().find(|v| v.ty == Ty::Integer && v.causality == "parameter").unwrap().clone();
        h.case(&format!("fmi2SetInteger(fixed {}) after initialisation", fixed_int.name), Stage::Stepping, ERROR, Some("fixed parameter"), |i| {
            i.set_integer(&[fixed_int.value_reference], &[0])
        });
        let range_cases: Vec<(&str, f64)> = if id == CONTROLLER {
            vec![("law", 5.0), ("law", -1.0), ("deactivation", 4.0), ("recovery_samples", 0.0), ("precision", 2.0), ("Ts", 0.0), ("Ts", 2.0), ("k", -1.0)]
        } else {
            vec![("flow_model", 2.0), ("flow_model", -1.0), ("noise_seed", -1.0), ("A", -0.01), ("tolerance", 0.1), ("tolerance", 1e-13)]
        };
        for (name, x) in range_cases {
            let v = md.variable(name).unwrap().clone();
            h.case(&format!("set {name} = {x} (XML range [{:?}, {:?}])", v.min, v.max), Stage::Instantiated, ERROR, Some("outside its range"), |i| {
                match v.ty {
                    Ty::Integer => i.set_integer(&[v.value_reference], &[x as i32]),
                    _ => i.set_real(&[v.value_reference], &[x]),
                }
            });
        }
        // Inside the XML range but refused by the model when it is built (fmi2ExitInitializationMode).
        let (name, x) = if id == CONTROLLER { ("stroke", 0.0) } else { ("PS", 1e5) };
        let vr = md.vr(name);
        h.case(&format!("{name} = {x}, then fmi2ExitInitializationMode"), Stage::Init, ERROR, Some("invalid parameter"), |i| {
            i.must("set", i.set_real(&[vr], &[x]));
            i.exit_init()
        });

        // ---- Logging categories, and log text that looks like a format.
        h.case("fmi2SetDebugLogging(unknown category \"nope\")", Stage::Instantiated, ERROR, Some("unknown log category \"nope\""), |i| unsafe {
            let c = CString::new("nope").unwrap();
            (api.fmi2SetDebugLogging)(i.c, 1, 1, [c.as_ptr()].as_ptr())
        });
        h.case("fmi2SetDebugLogging(category \"%s%n%n\"): logged literally", Stage::Instantiated, ERROR, Some("%s%n%n"), |i| unsafe {
            let c = CString::new("%s%n%n").unwrap();
            (api.fmi2SetDebugLogging)(i.c, 1, 1, [c.as_ptr()].as_ptr())
        });
        h.case("fmi2SetDebugLogging(known categories)", Stage::Stepping, OK, None, |i| unsafe {
            let cats: Vec<CString> = md.log_categories.iter().map(|c| CString::new(c.as_str()).unwrap()).collect();
            let ptrs: Vec<*const c_char> = cats.iter().map(|c| c.as_ptr()).collect();
            (api.fmi2SetDebugLogging)(i.c, 0, ptrs.len(), ptrs.as_ptr())
        });
        h.case("fmi2SetDebugLogging(off, n = 0) then an error is still reported", Stage::Stepping, ERROR, Some("is not the FMU's time"), |i| unsafe {
            i.must("off", (api.fmi2SetDebugLogging)(i.c, 0, 0, std::ptr::null()));
            i.do_step(0.5, T1)
        });

        // ---- Status functions, unsupported functions, FMU-state NULL pointers.
        h.case("fmi2GetStatus(fmi2DoStepStatus): not available", Stage::Stepping, DISCARD, None, |i| unsafe {
            let mut s = 0;
            (api.fmi2GetStatus)(i.c, 0, &mut s)
        });
        h.case("fmi2GetRealStatus(fmi2LastSuccessfulTime)", Stage::Stepping, OK, None, |i| unsafe {
            let mut t = 0.0;
            let s = (api.fmi2GetRealStatus)(i.c, 2, &mut t);
            assert_eq!(t, T1);
            s
        });
        h.case("fmi2GetBooleanStatus(fmi2Terminated)", Stage::Stepping, OK, None, |i| unsafe {
            let mut b = 7;
            let s = (api.fmi2GetBooleanStatus)(i.c, 3, &mut b);
            assert_eq!(b, FALSE);
            s
        });
        h.case("fmi2GetRealStatus(value NULL)", Stage::Stepping, ERROR, Some("value is NULL"), |i| unsafe {
            (api.fmi2GetRealStatus)(i.c, 2, std::ptr::null_mut())
        });
        h.case("fmi2GetStatus in Initialization Mode", Stage::Init, ERROR, Some("illegal call sequence"), |i| unsafe {
            let mut s = 0;
            (api.fmi2GetStatus)(i.c, 0, &mut s)
        });
        h.case("fmi2SetRealInputDerivatives (canInterpolateInputs=false)", Stage::Stepping, ERROR, Some("not supported"), |i| unsafe {
            (api.fmi2SetRealInputDerivatives)(i.c, [any_real].as_ptr(), 1, [1].as_ptr(), [0.0].as_ptr())
        });
        h.case("fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder=0)", Stage::Stepping, ERROR, Some("not provided"), |i| unsafe {
            let mut v = [0.0];
            (api.fmi2GetRealOutputDerivatives)(i.c, [any_real].as_ptr(), 1, [1].as_ptr(), v.as_mut_ptr())
        });
        h.case("fmi2GetDirectionalDerivative (not provided)", Stage::Stepping, ERROR, Some("not provided"), |i| unsafe {
            let mut v = [0.0];
            (api.fmi2GetDirectionalDerivative)(i.c, [any_real].as_ptr(), 1, [any_real].as_ptr(), 1, [1.0].as_ptr(), v.as_mut_ptr())
        });
        h.case("fmi2GetFMUstate(NULL)", Stage::Stepping, ERROR, Some("FMUstate is NULL"), |i| unsafe {
            (api.fmi2GetFMUstate)(i.c, std::ptr::null_mut())
        });
        h.case("fmi2SerializedFMUstateSize(size NULL)", Stage::Stepping, ERROR, Some("size is NULL"), |i| unsafe {
            let s = i.get_state();
            (api.fmi2SerializedFMUstateSize)(i.c, s, std::ptr::null_mut())
        });
        h.case("fmi2SerializeFMUstate(bytes NULL)", Stage::Stepping, ERROR, Some("serializedState is NULL"), |i| unsafe {
            let s = i.get_state();
            (api.fmi2SerializeFMUstate)(i.c, s, std::ptr::null_mut(), 1000)
        });
        h.case("fmi2FreeFMUstate(NULL pointer to pointer)", Stage::Stepping, ERROR, Some("FMUstate is NULL"), |i| unsafe {
            (api.fmi2FreeFMUstate)(i.c, std::ptr::null_mut())
        });

        all.extend(h.rows);
    }
    print_table(&all);
    let failed: Vec<String> = all.iter().filter(|r| !r.pass).map(|r| format!("{}: {}", r.fmu, r.case)).collect();
    assert!(failed.is_empty(), "bad-input cases failed:\n{}", failed.join("\n"));
}

/// A huge communication step. With no stop time the standard gives no limit, but a call must
/// return: each case runs in a child process (this binary, `huge_step_worker`) with a time limit.
/// The FMUs bound the work of one step and refuse longer ones with fmi2Error and a message; a
/// hang or a crash fails the test.
#[test]
fn huge_step_sizes_return() {
    let limit = Duration::from_secs(2);
    let dir = tempfile::tempdir().unwrap();
    // All cases at once (each in its own process), so hanging ones cost the limit only once.
    let mut running = Vec::new();
    for id in [CONTROLLER, ACTUATOR] {
        for step in ["1e300", "1.7976931348623157e308"] {
            let out = dir.path().join(format!("{id}.{step}"));
            let child = std::process::Command::new(std::env::current_exe().unwrap())
                .args(["--exact", "huge_step_worker", "--nocapture", "--test-threads=1"])
                .env("CLUTCH_HUGE_STEP", format!("{id} {step}"))
                .env("CLUTCH_HUGE_STEP_OUT", &out)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            running.push((id, step, out, child));
        }
    }
    let t0 = std::time::Instant::now();
    let mut rows = Vec::new();
    let mut findings = Vec::new();
    for (id, step, out, mut child) in running {
        let exit = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break Some(s);
            }
            if t0.elapsed() > limit {
                child.kill().ok();
                child.wait().ok();
                break None;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        match exit {
            Some(s) if s.success() => {
                rows.push(format!("{id}: fmi2DoStep(t = 1e-3, h = {step}), no stop time: returned {}", text.trim()));
                assert!(text.starts_with("Error") && text.contains("per step"), "{id}, h = {step}: {text}");
            }
            Some(s) => panic!("{id}: fmi2DoStep(h = {step}) crashed the host ({s}): {text}"),
            None => {
                rows.push(format!("{id}: fmi2DoStep(t = 1e-3, h = {step}), no stop time: did not return within {} s (HANG)", limit.as_secs()));
                findings.push(format!(
                    "{id}: fmi2DoStep(t = 1e-3, h = {step}) with no stop time does not return (killed after {} s); \
                     expected fmi2Error (or fmi2Discard) for a step the FMU cannot compute in bounded time",
                    limit.as_secs()
                ));
            }
        }
    }
    println!("{}", rows.join("\n"));
    assert!(findings.is_empty(), "{}", findings.join("\n"));
}

/// The worker of the test above; does nothing unless started by it.
#[test]
fn huge_step_worker() {
    let Ok(spec) = std::env::var("CLUTCH_HUGE_STEP") else { return };
    let (id, step) = spec.split_once(' ').unwrap();
    let step: f64 = step.parse().unwrap();
    let l = Loaded::new(id);
    let i = l.inst("huge");
    i.must("setup", i.setup(0.0, None));
    i.must("enter", i.enter_init());
    i.must("exit", i.exit_init());
    i.must("step", i.do_step(0.0, T1));
    let s = i.do_step(T1, step);
    let msg = i.sink.all().last().map(|l| l.text.clone()).unwrap_or_default();
    std::fs::write(std::env::var("CLUTCH_HUGE_STEP_OUT").unwrap(), format!("{} ({msg})", status_name(s))).unwrap();
}
