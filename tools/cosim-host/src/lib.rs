//! The one FMI host in Rust: the FMU binaries' raw FMI 2.0 C API through libloading, a recording
//! logger, instances, and the closed-loop master of a ClutchController + ClutchActuator pair (the
//! wiring and Gauss-Seidel order of `python/clutchsim/master.py`). The integration tests drive the
//! packaged FMUs through it (tests/common re-exports it), and the `cosim-host` binary runs the
//! pair with it on Linux and, built for `x86_64-pc-windows-gnu`, under Wine, so that the two
//! platforms' binaries are compared bit for bit (`cargo xtask win64`).
//!
//! A host for tests: an FMI call that does not return fmi2OK where one is required panics with
//! the instance's log (`Inst::must`); loading reports errors as values.

// The function table keeps the C names (fmi2DoStep, ...), as the standard spells them. FMU-state
// handles are the FMU's opaque pointers, passed through to it unread (the hostile tests pass
// forged ones on purpose).
#![allow(non_snake_case, clippy::not_unsafe_ptr_arg_deref)]

use model_description::{ModelDescription, Type};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The `binaries/` folder and library extension of the platform this host was built for.
#[cfg(all(target_os = "windows", target_pointer_width = "64"))]
pub const PLATFORM: (&str, &str) = ("win64", "dll");
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
pub const PLATFORM: (&str, &str) = ("linux64", "so");
#[cfg(all(target_os = "macos", target_pointer_width = "64"))]
pub const PLATFORM: (&str, &str) = ("darwin64", "dylib");

/// An extracted FMU (a folder with `modelDescription.xml` and `binaries/`): its description and
/// its library for this platform, loaded.
pub struct Fmu {
    pub dir: PathBuf,
    pub md: ModelDescription,
    pub api: Api,
}

impl Fmu {
    pub fn load(dir: &Path) -> Result<Fmu, String> {
        let path = dir.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let md = ModelDescription::parse(&xml).map_err(|e| format!("{}: {e}", path.display()))?;
        let (platform, ext) = PLATFORM;
        let lib = dir.join("binaries").join(platform).join(format!("{}.{ext}", md.model_identifier()));
        let api = Api::load(&lib)?;
        Ok(Fmu { dir: dir.to_path_buf(), md, api })
    }

    /// The GUID (the shipped description always has one).
    pub fn guid(&self) -> &str {
        self.md.guid.as_deref().unwrap_or_default()
    }

    /// The value reference of `name` (panics naming the FMU if it has no such variable).
    pub fn vr(&self, name: &str) -> u32 {
        self.md.vr(name)
    }

    /// A new Co-Simulation instance with the right GUID, logging on (all categories).
    pub fn inst(&self, name: &str) -> Inst<'_> {
        Inst::new(&self.api, self.guid(), name)
    }
}

// ---------------------------------------------------------------------------------------------
// The raw C API

pub type Comp = *mut c_void;
pub type Status = c_int;
pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;
pub const PENDING: Status = 5;
pub const TRUE: c_int = 1;
pub const FALSE: c_int = 0;
pub const MODEL_EXCHANGE: c_int = 0;
pub const CO_SIMULATION: c_int = 1;

pub fn status_name(s: Status) -> &'static str {
    match s {
        OK => "OK",
        WARNING => "Warning",
        DISCARD => "Discard",
        ERROR => "Error",
        FATAL => "Fatal",
        PENDING => "Pending",
        _ => "INVALID",
    }
}

/// The logger as our host implements it. The C type is variadic
/// (`logger(env, name, status, category, message, ...)`); stable Rust cannot define a variadic
/// function, so this one takes the five fixed arguments plus the first variadic one: on x86_64
/// SysV the fixed and variadic arguments travel in the same registers, and the layer always calls
/// `logger(env, name, status, category, "%s", text)`. The 6th argument is read only when the
/// format is exactly "%s" (otherwise only the format is recorded, and the test notices).
pub type LoggerFn = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, *const c_char);

#[repr(C)]
pub struct Callbacks {
    pub logger: Option<LoggerFn>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    pub env: *mut c_void,
}

#[derive(Clone, Debug)]
pub struct LogLine {
    pub instance: String,
    pub status: Status,
    pub category: String,
    /// The format argument: always "%s" for our layer (a message is never used as a format).
    pub format: String,
    pub text: String,
}

/// Where one instance's log lines go (reached through componentEnvironment).
#[derive(Default)]
pub struct Sink {
    pub lines: Mutex<Vec<LogLine>>,
}

impl Sink {
    pub fn all(&self) -> Vec<LogLine> {
        self.lines.lock().unwrap().clone()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn len(&self) -> usize {
        self.lines.lock().unwrap().len()
    }
    pub fn since(&self, n: usize) -> Vec<LogLine> {
        self.lines.lock().unwrap()[n..].to_vec()
    }
    pub fn clear(&self) {
        self.lines.lock().unwrap().clear()
    }
    pub fn texts(&self) -> String {
        self.all().iter().map(|l| format!("[{}] {}", status_name(l.status), l.text)).collect::<Vec<_>>().join("\n")
    }
}

unsafe fn cstr_lossy(p: *const c_char) -> String {
    if p.is_null() {
        "<NULL>".into()
    } else {
        CStr::from_ptr(p).to_string_lossy().into_owned()
    }
}

/// # Safety
/// Called by the FMU as its fmi2CallbackLogger: `env` is the instance's [`Sink`] (or NULL), the
/// strings NUL-terminated or NULL.
pub unsafe extern "C" fn record_logger(
    env: *mut c_void,
    name: *const c_char,
    status: Status,
    category: *const c_char,
    format: *const c_char,
    arg: *const c_char,
) {
    let format = cstr_lossy(format);
    let text = if format == "%s" { cstr_lossy(arg) } else { format.clone() };
    let line = LogLine { instance: cstr_lossy(name), status, category: cstr_lossy(category), format, text };
    if env.is_null() {
        eprintln!("log line without componentEnvironment: {line:?}");
        return;
    }
    let sink = &*(env as *const Sink);
    sink.lines.lock().unwrap_or_else(|e| e.into_inner()).push(line);
}

/// `Api`: the functions listed, of one loaded library, copied out as plain function pointers
/// (the FMI 2.0 table below, the FMI 3.0 one in [`fmi3`]).
macro_rules! api {
    ($($name:ident : fn($($arg:ty),*) $(-> $ret:ty)?;)*) => {
        /// Every function of the table, of one loaded library.
        pub struct Api {
            pub lib: Option<libloading::Library>,
            pub path: std::path::PathBuf,
            $(pub $name: unsafe extern "C" fn($($arg),*) $(-> $ret)?,)*
        }
        impl Api {
            /// Load the library at `path` and resolve every function (an error names the missing one).
            pub fn load(path: &std::path::Path) -> Result<Api, String> {
                unsafe {
                    let lib = libloading::Library::new(path).map_err(|e| format!("cannot load {}: {e}", path.display()))?;
                    $(
                        let $name = *lib
                            .get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>(concat!(stringify!($name), "\0").as_bytes())
                            .map_err(|e| format!("{} does not export {}: {e}", path.display(), stringify!($name)))?;
                    )*
                    Ok(Api { lib: Some(lib), path: path.to_path_buf(), $($name,)* })
                }
            }
        }
    };
}

pub mod fmi3;

type VR = c_uint;
api! {
    fmi2GetTypesPlatform: fn() -> *const c_char;
    fmi2GetVersion: fn() -> *const c_char;
    fmi2SetDebugLogging: fn(Comp, c_int, usize, *const *const c_char) -> Status;
    fmi2Instantiate: fn(*const c_char, c_int, *const c_char, *const c_char, *const Callbacks, c_int, c_int) -> Comp;
    fmi2FreeInstance: fn(Comp);
    fmi2SetupExperiment: fn(Comp, c_int, f64, f64, c_int, f64) -> Status;
    fmi2EnterInitializationMode: fn(Comp) -> Status;
    fmi2ExitInitializationMode: fn(Comp) -> Status;
    fmi2Terminate: fn(Comp) -> Status;
    fmi2Reset: fn(Comp) -> Status;
    fmi2GetReal: fn(Comp, *const VR, usize, *mut f64) -> Status;
    fmi2GetInteger: fn(Comp, *const VR, usize, *mut c_int) -> Status;
    fmi2GetBoolean: fn(Comp, *const VR, usize, *mut c_int) -> Status;
    fmi2GetString: fn(Comp, *const VR, usize, *mut *const c_char) -> Status;
    fmi2SetReal: fn(Comp, *const VR, usize, *const f64) -> Status;
    fmi2SetInteger: fn(Comp, *const VR, usize, *const c_int) -> Status;
    fmi2SetBoolean: fn(Comp, *const VR, usize, *const c_int) -> Status;
    fmi2SetString: fn(Comp, *const VR, usize, *const *const c_char) -> Status;
    fmi2GetFMUstate: fn(Comp, *mut *mut c_void) -> Status;
    fmi2SetFMUstate: fn(Comp, *mut c_void) -> Status;
    fmi2FreeFMUstate: fn(Comp, *mut *mut c_void) -> Status;
    fmi2SerializedFMUstateSize: fn(Comp, *mut c_void, *mut usize) -> Status;
    fmi2SerializeFMUstate: fn(Comp, *mut c_void, *mut c_char, usize) -> Status;
    fmi2DeSerializeFMUstate: fn(Comp, *const c_char, usize, *mut *mut c_void) -> Status;
    fmi2GetDirectionalDerivative: fn(Comp, *const VR, usize, *const VR, usize, *const f64, *mut f64) -> Status;
    fmi2SetRealInputDerivatives: fn(Comp, *const VR, usize, *const c_int, *const f64) -> Status;
    fmi2GetRealOutputDerivatives: fn(Comp, *const VR, usize, *const c_int, *mut f64) -> Status;
    fmi2DoStep: fn(Comp, f64, f64, c_int) -> Status;
    fmi2CancelStep: fn(Comp) -> Status;
    fmi2GetStatus: fn(Comp, c_int, *mut c_int) -> Status;
    fmi2GetRealStatus: fn(Comp, c_int, *mut f64) -> Status;
    fmi2GetIntegerStatus: fn(Comp, c_int, *mut c_int) -> Status;
    fmi2GetBooleanStatus: fn(Comp, c_int, *mut c_int) -> Status;
    fmi2GetStringStatus: fn(Comp, c_int, *mut *const c_char) -> Status;
    fmi2EnterEventMode: fn(Comp) -> Status;
    fmi2NewDiscreteStates: fn(Comp, *mut EventInfo) -> Status;
    fmi2EnterContinuousTimeMode: fn(Comp) -> Status;
    fmi2CompletedIntegratorStep: fn(Comp, c_int, *mut c_int, *mut c_int) -> Status;
    fmi2SetTime: fn(Comp, f64) -> Status;
    fmi2SetContinuousStates: fn(Comp, *const f64, usize) -> Status;
    fmi2GetDerivatives: fn(Comp, *mut f64, usize) -> Status;
    fmi2GetEventIndicators: fn(Comp, *mut f64, usize) -> Status;
    fmi2GetContinuousStates: fn(Comp, *mut f64, usize) -> Status;
    fmi2GetNominalsOfContinuousStates: fn(Comp, *mut f64, usize) -> Status;
}

/// fmi2EventInfo.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct EventInfo {
    pub new_discrete_states_needed: c_int,
    pub terminate_simulation: c_int,
    pub nominals_changed: c_int,
    pub values_changed: c_int,
    pub next_event_time_defined: c_int,
    pub next_event_time: f64,
}

/// The result of one raw fmi2Instantiate call, with the callback struct and sink kept alive.
pub struct RawInstantiate {
    pub c: Comp,
    pub sink: Box<Sink>,
    pub callbacks: Box<Callbacks>,
}

/// # Safety
/// The pointers are passed to fmi2Instantiate as they are: NULL or NUL-terminated strings.
pub unsafe fn instantiate_raw(
    api: &Api,
    name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resources: *const c_char,
    with_logger: bool,
    logging_on: bool,
) -> RawInstantiate {
    let sink = Box::new(Sink::default());
    let callbacks = Box::new(Callbacks {
        logger: if with_logger { Some(record_logger) } else { None },
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        env: &*sink as *const Sink as *mut c_void,
    });
    let c = (api.fmi2Instantiate)(name, fmu_type, guid, resources, &*callbacks, FALSE, c_int::from(logging_on));
    RawInstantiate { c, sink, callbacks }
}

/// One live instance; fmi2FreeInstance on drop.
pub struct Inst<'a> {
    pub api: &'a Api,
    pub c: Comp,
    pub name: String,
    pub sink: Box<Sink>,
    _callbacks: Box<Callbacks>,
}

// The layer keeps no thread affinity; each Inst is used by one thread at a time (FMI 2.0 allows
// different instances on different threads).
unsafe impl Send for Inst<'_> {}

impl<'a> Inst<'a> {
    /// A new Co-Simulation instance of the FMU with `guid`, logging on (all categories).
    pub fn new(api: &'a Api, guid: &str, name: &str) -> Inst<'a> {
        let cname = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        let res = CString::new("file:///tmp/").unwrap();
        let r = unsafe { instantiate_raw(api, cname.as_ptr(), CO_SIMULATION, guid.as_ptr(), res.as_ptr(), true, true) };
        assert!(!r.c.is_null(), "fmi2Instantiate({name}) returned NULL; log:\n{}", r.sink.texts());
        Inst { api, c: r.c, name: name.into(), sink: r.sink, _callbacks: r.callbacks }
    }

    /// Takes over a raw instance (freed on drop).
    pub fn from_raw(api: &'a Api, r: RawInstantiate, name: &str) -> Inst<'a> {
        assert!(!r.c.is_null());
        Inst { api, c: r.c, name: name.into(), sink: r.sink, _callbacks: r.callbacks }
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> Status {
        unsafe { (self.api.fmi2SetupExperiment)(self.c, FALSE, 0.0, start, c_int::from(stop.is_some()), stop.unwrap_or(0.0)) }
    }
    pub fn enter_init(&self) -> Status {
        unsafe { (self.api.fmi2EnterInitializationMode)(self.c) }
    }
    pub fn exit_init(&self) -> Status {
        unsafe { (self.api.fmi2ExitInitializationMode)(self.c) }
    }
    pub fn do_step(&self, t: f64, h: f64) -> Status {
        unsafe { (self.api.fmi2DoStep)(self.c, t, h, TRUE) }
    }
    pub fn terminate(&self) -> Status {
        unsafe { (self.api.fmi2Terminate)(self.c) }
    }
    pub fn reset(&self) -> Status {
        unsafe { (self.api.fmi2Reset)(self.c) }
    }
    pub fn set_real(&self, vr: &[u32], v: &[f64]) -> Status {
        assert_eq!(vr.len(), v.len());
        unsafe { (self.api.fmi2SetReal)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn set_integer(&self, vr: &[u32], v: &[i32]) -> Status {
        assert_eq!(vr.len(), v.len());
        unsafe { (self.api.fmi2SetInteger)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn set_boolean(&self, vr: &[u32], v: &[bool]) -> Status {
        assert_eq!(vr.len(), v.len());
        let v: Vec<c_int> = v.iter().map(|&b| c_int::from(b)).collect();
        unsafe { (self.api.fmi2SetBoolean)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn get_real(&self, vr: &[u32]) -> (Status, Vec<f64>) {
        let mut v = vec![f64::from_bits(0x7ff8_dead_beef_0000); vr.len()];
        let s = unsafe { (self.api.fmi2GetReal)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }
    pub fn get_integer(&self, vr: &[u32]) -> (Status, Vec<i32>) {
        let mut v = vec![i32::MIN; vr.len()];
        let s = unsafe { (self.api.fmi2GetInteger)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }
    pub fn get_boolean(&self, vr: &[u32]) -> (Status, Vec<c_int>) {
        let mut v = vec![-7; vr.len()];
        let s = unsafe { (self.api.fmi2GetBoolean)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }
    /// Getters that must succeed.
    pub fn reals(&self, vr: &[u32]) -> Vec<f64> {
        let (s, v) = self.get_real(vr);
        assert_eq!(s, OK, "{}: fmi2GetReal({vr:?}) failed; log:\n{}", self.name, self.sink.texts());
        v
    }
    pub fn real(&self, vr: u32) -> f64 {
        self.reals(&[vr])[0]
    }
    pub fn integers(&self, vr: &[u32]) -> Vec<i32> {
        let (s, v) = self.get_integer(vr);
        assert_eq!(s, OK, "{}: fmi2GetInteger({vr:?}) failed; log:\n{}", self.name, self.sink.texts());
        v
    }
    pub fn booleans(&self, vr: &[u32]) -> Vec<bool> {
        let (s, v) = self.get_boolean(vr);
        assert_eq!(s, OK, "{}: fmi2GetBoolean({vr:?}) failed; log:\n{}", self.name, self.sink.texts());
        for &b in &v {
            assert!(b == TRUE || b == FALSE, "{}: fmi2GetBoolean gave {b}, not fmi2True/fmi2False", self.name);
        }
        v.into_iter().map(|b| b == TRUE).collect()
    }
    pub fn must(&self, what: &str, s: Status) {
        assert_eq!(s, OK, "{}: {what} returned {}; log:\n{}", self.name, status_name(s), self.sink.texts());
    }

    // FMU state
    pub fn get_state(&self) -> *mut c_void {
        let mut s = std::ptr::null_mut();
        self.must("fmi2GetFMUstate", unsafe { (self.api.fmi2GetFMUstate)(self.c, &mut s) });
        assert!(!s.is_null());
        s
    }
    pub fn set_state(&self, s: *mut c_void) -> Status {
        unsafe { (self.api.fmi2SetFMUstate)(self.c, s) }
    }
    pub fn free_state(&self, s: &mut *mut c_void) -> Status {
        unsafe { (self.api.fmi2FreeFMUstate)(self.c, s) }
    }
    pub fn serialize(&self, s: *mut c_void) -> Vec<u8> {
        let mut size = 0usize;
        self.must("fmi2SerializedFMUstateSize", unsafe { (self.api.fmi2SerializedFMUstateSize)(self.c, s, &mut size) });
        let mut buf = vec![0u8; size];
        self.must("fmi2SerializeFMUstate", unsafe {
            (self.api.fmi2SerializeFMUstate)(self.c, s, buf.as_mut_ptr() as *mut c_char, size)
        });
        buf
    }
    pub fn deserialize(&self, bytes: &[u8]) -> (Status, *mut c_void) {
        let mut s = std::ptr::null_mut();
        let st = unsafe { (self.api.fmi2DeSerializeFMUstate)(self.c, bytes.as_ptr() as *const c_char, bytes.len(), &mut s) };
        (st, s)
    }

    /// The last logged line (panics if none).
    pub fn last_log(&self) -> LogLine {
        self.sink.all().last().cloned().unwrap_or_else(|| panic!("{}: nothing was logged", self.name))
    }
}

impl Drop for Inst<'_> {
    fn drop(&mut self) {
        if !self.c.is_null() {
            unsafe { (self.api.fmi2FreeInstance)(self.c) };
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The closed loop (same wiring and Gauss-Seidel order as python/clutchsim/master.py)

/// Value references of the wiring, looked up by name in the shipped XML.
#[derive(Clone, Copy, Debug)]
pub struct Wiring {
    pub c_ref: u32,
    pub c_pos: u32,
    pub c_pres: u32,
    pub c_supply: u32,
    pub c_exhaust: u32,
    pub c_fault: u32,
    pub p_supply: u32,
    pub p_exhaust: u32,
    pub p_pos: u32,
    pub p_pres: u32,
    pub p_true: u32,
    pub p_start: u32,
}

impl Wiring {
    pub fn new(c: &ModelDescription, p: &ModelDescription) -> Wiring {
        Wiring {
            c_ref: c.vr("position_ref"),
            c_pos: c.vr("position"),
            c_pres: c.vr("pressure"),
            c_supply: c.vr("valve_supply"),
            c_exhaust: c.vr("valve_exhaust"),
            c_fault: c.vr("fault"),
            p_supply: p.vr("valve_supply"),
            p_exhaust: p.vr("valve_exhaust"),
            p_pos: p.vr("position"),
            p_pres: p.vr("pressure"),
            p_true: p.vr("position_true"),
            p_start: p.vr("position_start"),
        }
    }
}

/// One controller + actuator pair, co-simulated with a fixed step.
pub struct Pair<'a> {
    pub ctrl: Inst<'a>,
    pub plant: Inst<'a>,
    pub w: Wiring,
    /// Every output value reference of each FMU, by type (for bit-identical comparisons).
    c_out: (Vec<u32>, Vec<u32>, Vec<u32>),
    p_out: (Vec<u32>, Vec<u32>, Vec<u32>),
    pub steps: u64,
    pub both_open: u64,
}

/// One step's record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub position_true: f64,
    pub supply: bool,
    pub exhaust: bool,
}

impl<'a> Pair<'a> {
    /// Instantiates both FMUs and initialises them at rest at `x_start` with the set point `ref0`.
    pub fn new(c: &'a Fmu, p: &'a Fmu, name: &str, x_start: f64, ref0: f64) -> Pair<'a> {
        let pair = Pair::instantiate(c, p, name);
        pair.init(x_start, ref0);
        pair
    }

    /// Instantiated only (state Instantiated).
    pub fn instantiate(c: &'a Fmu, p: &'a Fmu, name: &str) -> Pair<'a> {
        let w = Wiring::new(&c.md, &p.md);
        let outs = |md: &ModelDescription| (md.outputs_of(Type::Real), md.outputs_of(Type::Integer), md.outputs_of(Type::Boolean));
        Pair {
            ctrl: c.inst(&format!("{name}.controller")),
            plant: p.inst(&format!("{name}.actuator")),
            w,
            c_out: outs(&c.md),
            p_out: outs(&p.md),
            steps: 0,
            both_open: 0,
        }
    }

    pub fn init(&self, x_start: f64, ref0: f64) {
        let (c, p, w) = (&self.ctrl, &self.plant, &self.w);
        c.must("setup", c.setup(0.0, None));
        p.must("setup", p.setup(0.0, None));
        p.must("set position_start", p.set_real(&[w.p_start], &[x_start]));
        p.must("enter init", p.enter_init());
        c.must("enter init", c.enter_init());
        let y = p.reals(&[w.p_pos, w.p_pres]);
        c.must("set inputs", c.set_real(&[w.c_pos, w.c_pres, w.c_ref], &[y[0], y[1], ref0]));
        p.must("exit init", p.exit_init());
        c.must("exit init", c.exit_init());
    }

    /// Step i covers [i*h, (i+1)*h]: controller first (reads the plant at t), then the plant.
    pub fn step(&mut self, i: u64, h: f64, pos_ref: f64) -> Sample {
        self.step_controller(i, h, pos_ref);
        self.step_plant(i, h)
    }

    /// The first half of step i: the controller reads the plant at t = i*h and steps.
    pub fn step_controller(&mut self, i: u64, h: f64, pos_ref: f64) {
        let (c, p, w) = (&self.ctrl, &self.plant, &self.w);
        let y = p.reals(&[w.p_pos, w.p_pres]);
        c.must("set inputs", c.set_real(&[w.c_pos, w.c_pres, w.c_ref], &[y[0], y[1], pos_ref]));
        c.must("controller doStep", c.do_step(i as f64 * h, h));
    }

    /// The second half of step i: the plant takes the controller's valve commands and steps.
    pub fn step_plant(&mut self, i: u64, h: f64) -> Sample {
        let (c, p, w) = (&self.ctrl, &self.plant, &self.w);
        let t = i as f64 * h;
        let v = c.booleans(&[w.c_supply, w.c_exhaust]);
        if v[0] && v[1] {
            self.both_open += 1;
        }
        p.must("set valves", p.set_boolean(&[w.p_supply, w.p_exhaust], &v));
        p.must("plant doStep", p.do_step(t, h));
        self.steps += 1;
        Sample { t: t + h, position_true: p.real(w.p_true), supply: v[0], exhaust: v[1] }
    }

    /// Every output of both FMUs as bits: equal vectors mean bit-identical behaviour.
    pub fn output_bits(&self) -> Vec<u64> {
        let mut out = Vec::new();
        for (inst, (r, i, b)) in [(&self.ctrl, &self.c_out), (&self.plant, &self.p_out)] {
            out.extend(inst.reals(r).into_iter().map(f64::to_bits));
            out.extend(inst.integers(i).into_iter().map(|x| x as u32 as u64));
            out.extend(inst.booleans(b).into_iter().map(u64::from));
        }
        out
    }
}

/// Runs steps `from..to` and returns the output bits after each step (a full trace).
pub fn run_trace(pair: &mut Pair, from: u64, to: u64, h: f64, reference: impl Fn(f64) -> f64) -> Vec<Vec<u64>> {
    (from..to)
        .map(|i| {
            pair.step(i, h, reference(i as f64 * h));
            pair.output_bits()
        })
        .collect()
}

