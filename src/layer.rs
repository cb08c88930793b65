//! The FMI Co-Simulation layer, written once for both FMUs and both versions of the standard.
//!
//! Every exported function (see [`crate::export_fmi2!`], and [`crate::fmi3`] for the FMI 3.0
//! face, which maps its calls onto these) lands in one of the generic functions here. Each one checks its pointers, checks the standard's state machine (FMI 2.0, section 4.2.4),
//! runs the model under `catch_unwind` and turns every failure into a status and one log line:
//! - a model or argument error: fmi2Error, the instance enters the Error state (only getters, state
//!   functions, reset and free are allowed there, as the standard says);
//! - a panic (a bug of ours): fmi2Fatal, the instance enters the Fatal state (only free is allowed).
//!
//! Models know nothing of FMI: a binding (src/models/) implements [`Model`] for one model crate.
//!
//! # Safety
//! Each `pub unsafe fn` here is the body of the fmi2 function of the same name and has that
//! function's contract from the FMI 2.0 standard: the instance is one this library returned, and
//! non-NULL pointers point to as many elements as the counts say. NULL pointers are checked.
#![allow(clippy::missing_safety_doc)] // the contract is the standard's, stated once above

use crate::fmi2::*;
use crate::state_bytes::{Reader, StateError, Writer};
use crate::vars::{Causality, Split, Var, Variability};
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

/// A model bound to the FMI layer: one implementation per FMU, in src/models/.
pub trait Model: Clone + 'static {
    type Real: Var<Value = f64>;
    type Integer: Var<Value = i32>;
    type Boolean: Var<Value = bool>;
    const MODEL_IDENTIFIER: &'static str;
    const GUID: &'static str;
    const LOG_CATEGORIES: &'static [&'static str];
    /// Model Exchange: offered or not, and the sizes of the state and indicator vectors (all from
    /// the XML, through the generated tables).
    const MODEL_EXCHANGE: bool;
    const CONTINUOUS_STATES: usize;
    const EVENT_INDICATORS: usize;

    /// A model holding the XML's start values (fmi2Instantiate and fmi2Reset).
    fn new() -> Self;
    /// Settable variables read back (the bindings write these with [`crate::settable_fields!`],
    /// which also writes the setters from the same list).
    fn get_real_in(&self, v: <Self::Real as Var>::In) -> f64;
    fn get_integer_in(&self, v: <Self::Integer as Var>::In) -> i32;
    fn get_boolean_in(&self, v: <Self::Boolean as Var>::In) -> bool;
    /// The outputs.
    fn get_real_out(&self, v: <Self::Real as Var>::Out) -> f64;
    fn get_integer_out(&self, v: <Self::Integer as Var>::Out) -> i32;
    fn get_boolean_out(&self, v: <Self::Boolean as Var>::Out) -> bool;
    /// Values arrive checked: finite, inside [min, max], the variable settable in this state.
    fn set_real(&mut self, v: <Self::Real as Var>::In, x: f64);
    fn set_integer(&mut self, v: <Self::Integer as Var>::In, x: i32);
    fn set_boolean(&mut self, v: <Self::Boolean as Var>::In, x: bool);
    fn get_real(&self, v: Self::Real) -> f64 {
        match v.split() {
            Split::Settable(s) => self.get_real_in(s),
            Split::Output(o) => self.get_real_out(o),
        }
    }
    fn get_integer(&self, v: Self::Integer) -> i32 {
        match v.split() {
            Split::Settable(s) => self.get_integer_in(s),
            Split::Output(o) => self.get_integer_out(o),
        }
    }
    fn get_boolean(&self, v: Self::Boolean) -> bool {
        match v.split() {
            Split::Settable(s) => self.get_boolean_in(s),
            Split::Output(o) => self.get_boolean_out(o),
        }
    }
    /// NaN and Inf are refused with fmi2Error, except for an input the model handles itself as
    /// a sensor fault (fmi2Warning then): the controller's measurements, when it is asked to.
    fn non_finite_is_sensor_fault(&self, _v: <Self::Real as Var>::In) -> bool {
        false
    }
    /// Initialisation mode: make the outputs reflect the current parameters and inputs.
    fn update_initial(&mut self, start_time: f64) -> Result<(), String>;
    /// fmi2ExitInitializationMode: build the model from the parameters; outputs valid afterwards.
    fn exit_initialization(&mut self, start_time: f64, log: &Log) -> Result<(), String>;
    /// Advance from `t` to `t + h` (already checked: h > 0, t is the FMU's time).
    fn do_step(&mut self, t: f64, h: f64, log: &Log) -> Result<(), String>;
    /// Every dynamic field needed to continue bit for bit, in a fixed order (the layer saves the
    /// inputs and parameters itself, through the getters, and restores them before `load`).
    fn save(&self, w: &mut Writer);
    /// The exact inverse of `save`; must validate what it reads.
    fn load(&mut self, r: &mut Reader) -> Result<(), StateError>;

    // Model Exchange (called only if MODEL_EXCHANGE, after the layer checked the state machine
    // and that every slice has the length of its vector).
    fn set_time(&mut self, _t: f64) -> Result<(), String> {
        Err(NO_MODEL_EXCHANGE.into())
    }
    fn continuous_states(&self, _x: &mut [f64]) -> Result<(), String> {
        Err(NO_MODEL_EXCHANGE.into())
    }
    /// The values arrive checked finite.
    fn set_continuous_states(&mut self, _x: &[f64]) -> Result<(), String> {
        Err(NO_MODEL_EXCHANGE.into())
    }
    fn derivatives(&self, _dx: &mut [f64]) -> Result<(), String> {
        Err(NO_MODEL_EXCHANGE.into())
    }
    fn event_indicators(&self, _z: &mut [f64]) -> Result<(), String> {
        Err(NO_MODEL_EXCHANGE.into())
    }
    fn nominals(&self, _x: &mut [f64]) -> Result<(), String> {
        Err(NO_MODEL_EXCHANGE.into())
    }
    /// Event Mode: take the discrete inputs, apply what is due at the current time.
    fn update_discrete_states(&mut self, _log: &Log) -> Result<EventUpdate, String> {
        Err(NO_MODEL_EXCHANGE.into())
    }
}

const NO_MODEL_EXCHANGE: &str = "this model offers Co-Simulation only";

/// What an event update tells the host (fmi2EventInfo, the results of fmi3UpdateDiscreteStates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventUpdate {
    pub states_changed: bool,
    pub next_time_event: Option<f64>,
}

/// Writes a binding's getter and setter of its settable variables of one type from one list of
/// `variable => field path` pairs, so each variable's field is named once. The match is
/// exhaustive: a settable variable missing from the list, or one the XML lacks, fails to compile.
#[macro_export]
macro_rules! settable_fields {
    ($get:ident, $set:ident, $In:ident, $T:ty { $($name:ident => $($field:ident).+),* $(,)? }) => {
        fn $get(&self, v: $In) -> $T {
            match v {
                $($In::$name => self.$($field).+,)*
            }
        }
        fn $set(&mut self, v: $In, x: $T) {
            match v {
                $($In::$name => self.$($field).+ = x,)*
            }
        }
    };
}

/// Sets every input and parameter of `m` to its XML start value (the bindings' `new`).
pub fn with_start_values<M: Model>(mut m: M) -> M {
    for &v in <M::Real as Var>::SETTABLE {
        m.set_real(v, M::Real::start(v));
    }
    for &v in <M::Integer as Var>::SETTABLE {
        m.set_integer(v, M::Integer::start(v));
    }
    for &v in <M::Boolean as Var>::SETTABLE {
        m.set_boolean(v, M::Boolean::start(v));
    }
    m
}

/// The standard's instance states: the FMI 2.0 Co-Simulation and Model Exchange state machines
/// (FMI 2.0, sections 4.2.4 and 3.2.3; FMI 3.0 maps onto them, see crate::fmi3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum State {
    Instantiated = 1,
    InitializationMode = 2,
    StepComplete = 3,
    StepFailed = 4,
    StepCanceled = 5,
    Terminated = 6,
    Error = 7,
    Fatal = 8,
    /// Model Exchange: discrete changes (events) are handled.
    EventMode = 9,
    /// Model Exchange: the host's solver integrates the continuous states.
    ContinuousTimeMode = 10,
}

impl State {
    const fn bit(self) -> u16 {
        1 << (self as u8)
    }
    fn from_u8(b: u8) -> Option<State> {
        use State::*;
        [Instantiated, InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error, Fatal, EventMode, ContinuousTimeMode]
            .into_iter()
            .find(|s| *s as u8 == b)
    }
}

/// Which interface an instance was created for: it decides the state after initialisation and
/// which functions apply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    /// The states an instance of this interface can be in (a restored FMU state must be one).
    fn has(self, s: State) -> bool {
        use State::*;
        match s {
            StepComplete | StepFailed | StepCanceled => self == Interface::CoSimulation,
            EventMode | ContinuousTimeMode => self == Interface::ModelExchange,
            _ => true,
        }
    }
}

/// Sets of states in which a function may be called.
pub(crate) mod allowed {
    use super::State::*;
    pub const ALL_BUT_FATAL: u16 = Instantiated.bit()
        | InitializationMode.bit()
        | StepComplete.bit()
        | StepFailed.bit()
        | StepCanceled.bit()
        | Terminated.bit()
        | Error.bit()
        | EventMode.bit()
        | ContinuousTimeMode.bit();
    pub const INSTANTIATED: u16 = Instantiated.bit();
    pub const INIT: u16 = InitializationMode.bit();
    pub const STEP_COMPLETE: u16 = StepComplete.bit();
    pub const TERMINATE: u16 = StepComplete.bit() | StepFailed.bit() | EventMode.bit() | ContinuousTimeMode.bit();
    pub const GET: u16 = ALL_BUT_FATAL & !Instantiated.bit();
    pub const SET: u16 =
        Instantiated.bit() | InitializationMode.bit() | StepComplete.bit() | EventMode.bit() | ContinuousTimeMode.bit();
    pub const EVENT_MODE: u16 = EventMode.bit();
    pub const CONTINUOUS_TIME_MODE: u16 = ContinuousTimeMode.bit();
    pub const SET_TIME: u16 = EventMode.bit() | ContinuousTimeMode.bit();
    pub const STATUS: u16 = StepComplete.bit() | StepFailed.bit() | StepCanceled.bit() | Terminated.bit();
    pub const OUTPUT_DERIVATIVES: u16 = StepComplete.bit() | StepFailed.bit() | StepCanceled.bit() | Terminated.bit() | Error.bit();
    /// fmi2CancelStep is only legal while an asynchronous step is in progress, which never happens here.
    pub const NEVER: u16 = 0;
}

/// The host's log callback, in the signature of the standard the instance was created by.
#[derive(Clone, Copy)]
pub(crate) enum Sink {
    /// FMI 2.0: variadic, with a printf format and the instance name.
    Fmi2(fmi2CallbackLogger),
    /// FMI 3.0: the finished message, no instance name.
    Fmi3(crate::fmi3::fmi3LogMessageCallback),
}

/// Which standard's face created an instance: only the function names in messages differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Face {
    Fmi2,
    Fmi3,
}

/// The host's logger, the instance name and the categories switched on.
#[derive(Clone)]
pub struct Log {
    /// Never holds None for a real instance (instantiation refuses a NULL logger).
    logger: Sink,
    env: fmi2ComponentEnvironment,
    name: CString,
    on: bool,
    categories: &'static [&'static str],
    enabled: Vec<bool>,
}

fn cstring_lossy(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}

impl Log {
    fn is_enabled(&self, category: &str) -> bool {
        self.on
            && self
                .categories
                .iter()
                .zip(&self.enabled)
                .any(|(c, on)| *on && (*c == category || *c == "logAll"))
    }

    /// Errors and fatal errors always reach the host; everything else only when switched on.
    fn emit(&self, status: fmi2Status, category: &str, message: &str) {
        let always = matches!(status, fmi2Status::Error | fmi2Status::Fatal);
        if !always && !self.is_enabled(category) {
            return;
        }
        let category = cstring_lossy(category);
        let message = cstring_lossy(message);
        // The text goes in as the argument of "%s", never as the format: a message containing
        // "%s" or "%n" is printed, not interpreted.
        match self.logger {
            Sink::Fmi2(Some(logger)) => unsafe {
                (logger)(self.env, self.name.as_ptr(), status, category.as_ptr(), c"%s".as_ptr(), message.as_ptr());
            },
            Sink::Fmi3(Some(logger)) => unsafe {
                (logger)(self.env, status.into(), category.as_ptr(), message.as_ptr());
            },
            Sink::Fmi2(None) | Sink::Fmi3(None) => {}
        }
    }

    /// A logger that discards everything, for unit tests of the bindings.
    #[cfg(test)]
    pub(crate) fn for_tests() -> Log {
        Log {
            logger: Sink::Fmi2(None),
            env: std::ptr::null_mut(),
            name: c"test".into(),
            on: false,
            categories: &[],
            enabled: vec![],
        }
    }

    pub fn error(&self, message: &str) {
        self.emit(fmi2Status::Error, "logStatusError", message);
    }
    pub fn fatal(&self, message: &str) {
        self.emit(fmi2Status::Fatal, "logStatusFatal", message);
    }
    pub fn warning(&self, message: &str) {
        self.emit(fmi2Status::Warning, "logStatusWarning", message);
    }
    /// An event message (mode change, fault, recovery); formatted only when someone listens.
    pub fn event(&self, message: impl FnOnce() -> String) {
        if self.is_enabled("logEvents") {
            self.emit(fmi2Status::OK, "logEvents", &message());
        }
    }
    /// An event message said the first time `now` holds, and never again for this `said`.
    pub fn event_once(&self, said: &mut SaidOnce, now: bool, message: impl FnOnce() -> String) {
        if now && !said.0 {
            said.0 = true;
            self.event(message);
        }
    }
    fn trace(&self, func: &str) {
        if self.is_enabled("logAll") {
            self.emit(fmi2Status::OK, "logAll", func);
        }
    }
}

/// Whether a model has said a once-per-instance message (see [`Log::event_once`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SaidOnce(bool);

/// Everything an FMU state holds: the layer's part of the instance and its model. The instance
/// keeps its own as `core`, so saving is a clone and restoring an assignment.
#[derive(Clone)]
struct Snapshot<M> {
    state: State,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
    model: M,
}

const INSTANCE_MAGIC: u64 = 0x434c_5554_4348_464d; // "CLUTCHFM"

pub struct Instance<M: Model> {
    magic: u64,
    face: Face,
    interface: Interface,
    log: Log,
    core: Snapshot<M>,
    /// FMU states handed out by fmi2GetFMUstate/fmi2DeSerializeFMUstate and not yet freed: a
    /// pointer the host passes back is checked against this list before it is used.
    saved: Vec<*mut Snapshot<M>>,
    /// The resource folder as a path (not used by these models; kept for diagnostics).
    pub resource_dir: Option<PathBuf>,
}

impl<M: Model> Instance<M> {
    fn owns(&self, p: fmi2FMUstate) -> bool {
        !p.is_null() && self.saved.contains(&(p as *mut Snapshot<M>))
    }

    /// The FMU state `p` points to, if it is one this instance handed out.
    unsafe fn saved_state(&self, p: fmi2FMUstate) -> Result<&Snapshot<M>, String> {
        if !self.owns(p) {
            return Err("FMUstate is NULL or not a state of this instance".into());
        }
        Ok(&*(p as *const Snapshot<M>))
    }

    /// Hands `snap` to the host through `*state`: a new FMU state if `*state` is NULL, else
    /// written over the one of this instance it names.
    unsafe fn store(&mut self, state: *mut fmi2FMUstate, snap: Snapshot<M>) -> Result<fmi2Status, String> {
        if (*state).is_null() {
            let p = Box::into_raw(Box::new(snap));
            self.saved.push(p);
            *state = p as fmi2FMUstate;
        } else if self.owns(*state) {
            *(*state as *mut Snapshot<M>) = snap;
        } else {
            return Err("*FMUstate is neither NULL nor a state of this instance".into());
        }
        Ok(fmi2Status::OK)
    }
}

/// The one place that turns a call into a status: pointer check, state check, catch_unwind.
pub(crate) unsafe fn call<M: Model>(
    c: fmi2Component,
    func: &'static str,
    allowed: u16,
    body: impl FnOnce(&mut Instance<M>) -> Result<fmi2Status, String>,
) -> fmi2Status {
    let Some(inst) = (c as *mut Instance<M>).as_mut() else {
        return fmi2Status::Error; // no instance, so no logger to tell
    };
    if inst.magic != INSTANCE_MAGIC {
        return fmi2Status::Error;
    }
    let func = match inst.face {
        Face::Fmi2 => func,
        Face::Fmi3 => crate::fmi3::name_of(func),
    };
    if allowed & inst.core.state.bit() == 0 {
        inst.log.error(&format!("{func}: illegal call sequence (the instance is in state {:?})", inst.core.state));
        if inst.core.state != State::Fatal {
            inst.core.state = State::Error;
        }
        return fmi2Status::Error;
    }
    inst.log.trace(func);
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            let message = match inst.face {
                Face::Fmi2 => message,
                Face::Fmi3 => crate::fmi3::spell_types(message),
            };
            inst.log.error(&format!("{func}: {message}"));
            inst.core.state = State::Error;
            fmi2Status::Error
        }
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            inst.log.fatal(&format!("{func}: internal error, the instance cannot continue ({what})"));
            inst.core.state = State::Fatal;
            fmi2Status::Fatal
        }
    }
}

unsafe fn str_arg<'a>(p: fmi2String, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    CStr::from_ptr(p).to_str().map_err(|_| format!("{what} is not valid UTF-8"))
}

/// `file:///a/b%20c`, `file://localhost/a`, `file:/a` or a plain path -> a path.
pub fn resource_path(uri: &str) -> Result<PathBuf, String> {
    let rest = if let Some(r) = uri.strip_prefix("file://localhost/") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:///") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file://") {
        return Err(format!("resource location {uri:?} names a remote host ({})", r.split('/').next().unwrap_or("")));
    } else if let Some(r) = uri.strip_prefix("file:") {
        r.to_string()
    } else if uri.contains("://") {
        return Err(format!("resource location {uri:?} is not a file URI"));
    } else {
        uri.to_string()
    };
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                Some(b) => {
                    out.push(b);
                    i += 3;
                    continue;
                }
                None => return Err(format!("resource location {uri:?} has a bad percent escape")),
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8(out).map(PathBuf::from).map_err(|_| format!("resource location {uri:?} is not UTF-8"))
}

/// fmi2Instantiate.
///
/// # Safety
/// The pointers must be NULL or valid C strings / a valid callback struct, as FMI requires.
pub unsafe fn instantiate<M: Model>(
    name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let Some(functions) = functions.as_ref() else { return std::ptr::null_mut() };
    let logger @ Some(_) = functions.logger else { return std::ptr::null_mut() };
    let host = Host {
        face: Face::Fmi2,
        sink: Sink::Fmi2(logger),
        env: functions.componentEnvironment,
        logging_on: logging_on != FMI2_FALSE,
        token: (M::GUID, "fmuGUID", "GUID"),
    };
    let interface = match fmu_type {
        FMI2_CO_SIMULATION => Ok(Interface::CoSimulation),
        FMI2_MODEL_EXCHANGE if M::MODEL_EXCHANGE => Ok(Interface::ModelExchange),
        FMI2_MODEL_EXCHANGE => Err(format!("{} supports Co-Simulation only (fmuType fmi2ModelExchange)", M::MODEL_IDENTIFIER)),
        other => Err(format!("fmuType {other} is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)")),
    };
    instantiate_for::<M>(host, "fmi2Instantiate", name, guid, resource_location, interface)
}

/// What differs between the standards' instantiation calls.
pub(crate) struct Host {
    pub face: Face,
    /// Not holding None (the callers refuse a NULL logger before).
    pub sink: Sink,
    pub env: fmi2ComponentEnvironment,
    pub logging_on: bool,
    /// The identity the host must pass: (expected value, argument name, what it is called).
    pub token: (&'static str, &'static str, &'static str),
}

/// The instantiation both faces share: name and token checks, the logger, a fresh instance.
/// `interface` is the caller's own argument check (the interface asked for, or why it is refused),
/// reported through the new logger.
pub(crate) unsafe fn instantiate_for<M: Model>(
    host: Host,
    func: &str,
    name: fmi2String,
    token: fmi2String,
    resource_location: fmi2String,
    interface: Result<Interface, String>,
) -> fmi2Component {
    let instance_name = if name.is_null() { String::new() } else { CStr::from_ptr(name).to_string_lossy().into_owned() };
    let log = Log {
        logger: host.sink,
        env: host.env,
        name: cstring_lossy(&instance_name),
        on: host.logging_on,
        categories: M::LOG_CATEGORIES,
        enabled: vec![host.logging_on; M::LOG_CATEGORIES.len()],
    };
    let (expected, arg, what) = host.token;
    let result = catch_unwind(AssertUnwindSafe(|| -> Result<Box<Instance<M>>, String> {
        if name.is_null() || instance_name.trim().is_empty() {
            return Err("instanceName must be a non-empty string".into());
        }
        let interface = interface?;
        let given = str_arg(token, arg)?;
        if given != expected {
            return Err(format!(
                "{what} mismatch: the host passed {given}, this binary is {} {expected}; the modelDescription.xml and the binary do not belong together",
                M::MODEL_IDENTIFIER,
            ));
        }
        let resource_dir = if resource_location.is_null() {
            None
        } else {
            let uri = str_arg(resource_location, "fmuResourceLocation")?;
            match resource_path(uri) {
                Ok(p) => Some(p),
                Err(e) => {
                    // The models need no resources, so a location we cannot read is only a warning.
                    log.warning(&format!("{func}: {e}"));
                    None
                }
            }
        };
        Ok(Box::new(Instance {
            magic: INSTANCE_MAGIC,
            face: host.face,
            interface,
            log: log.clone(),
            core: Snapshot { state: State::Instantiated, start_time: 0.0, stop_time: None, time: 0.0, model: M::new() },
            saved: Vec::new(),
            resource_dir,
        }))
    }));
    match result {
        Ok(Ok(inst)) => {
            inst.log.event(|| format!("{func}: {} {expected} instantiated", M::MODEL_IDENTIFIER));
            Box::into_raw(inst) as fmi2Component
        }
        Ok(Err(msg)) => {
            log.error(&format!("{func}: {msg}"));
            std::ptr::null_mut()
        }
        Err(_) => {
            log.fatal(&format!("{func}: internal error"));
            std::ptr::null_mut()
        }
    }
}

/// fmi2FreeInstance: allowed in every state; frees the saved FMU states too.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    let p = c as *mut Instance<M>;
    let Some(inst) = p.as_mut() else { return };
    if inst.magic != INSTANCE_MAGIC {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        inst.magic = 0;
        for s in inst.saved.drain(..) {
            drop(Box::from_raw(s));
        }
        drop(Box::from_raw(p));
    }));
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    call::<M>(c, "fmi2SetDebugLogging", allowed::ALL_BUT_FATAL, |inst| {
        let on = logging_on != FMI2_FALSE;
        if n == 0 {
            inst.log.on = on;
            inst.log.enabled.iter_mut().for_each(|e| *e = on);
            return Ok(fmi2Status::OK);
        }
        if categories.is_null() {
            return Err(format!("categories is NULL with nCategories = {n}"));
        }
        let mut chosen = Vec::with_capacity(n);
        for i in 0..n {
            let name = str_arg(*categories.add(i), "a category")?;
            let Some(k) = M::LOG_CATEGORIES.iter().position(|c| *c == name) else {
                return Err(format!("unknown log category {name:?} (known: {})", M::LOG_CATEGORIES.join(", ")));
            };
            chosen.push(k);
        }
        for k in chosen {
            inst.log.enabled[k] = on;
        }
        inst.log.on = inst.log.enabled.iter().any(|e| *e);
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: fmi2Boolean,
    stop_time: f64,
) -> fmi2Status {
    call::<M>(c, "fmi2SetupExperiment", allowed::INSTANTIATED, |inst| {
        setup(inst, start_time, stop_time_defined != FMI2_FALSE, stop_time)
    })
}

/// The experiment's times (fmi2SetupExperiment; part of fmi3EnterInitializationMode).
pub(crate) fn setup<M: Model>(inst: &mut Instance<M>, start_time: f64, stop_time_defined: bool, stop_time: f64) -> Result<fmi2Status, String> {
    if !start_time.is_finite() {
        return Err(format!("startTime {start_time} is not finite"));
    }
    let stop = if stop_time_defined {
        if !stop_time.is_finite() || stop_time < start_time {
            return Err(format!("stopTime {stop_time} must be finite and not before startTime {start_time}"));
        }
        Some(stop_time)
    } else {
        None
    };
    inst.core.start_time = start_time;
    inst.core.stop_time = stop;
    inst.core.time = start_time;
    Ok(fmi2Status::OK)
}

/// A call whose whole work is the change of state.
fn enter<M: Model>(inst: &mut Instance<M>, state: State) -> Result<fmi2Status, String> {
    inst.core.state = state;
    Ok(fmi2Status::OK)
}

pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2EnterInitializationMode", allowed::INSTANTIATED, |inst| enter_initialization(inst))
}

pub(crate) fn enter_initialization<M: Model>(inst: &mut Instance<M>) -> Result<fmi2Status, String> {
    inst.core.state = State::InitializationMode;
    inst.core.time = inst.core.start_time;
    Ok(fmi2Status::OK)
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2ExitInitializationMode", allowed::INIT, |inst| {
        inst.core.model.exit_initialization(inst.core.start_time, &inst.log)?;
        inst.core.state = match inst.interface {
            Interface::CoSimulation => State::StepComplete,
            // The standard's initial event iteration follows (fmi2NewDiscreteStates).
            Interface::ModelExchange => State::EventMode,
        };
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2Terminate", allowed::TERMINATE, |inst| enter(inst, State::Terminated))
}

pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2Reset", allowed::ALL_BUT_FATAL, |inst| {
        inst.core.model = M::new();
        inst.core.state = State::Instantiated;
        inst.core.start_time = 0.0;
        inst.core.stop_time = None;
        inst.core.time = 0.0;
        Ok(fmi2Status::OK)
    })
}

/// Finite and inside the XML's [min, max].
fn in_range(meta: &crate::vars::VarMeta, value: f64) -> bool {
    value.is_finite() && !meta.min.is_some_and(|m| value < m) && !meta.max.is_some_and(|m| value > m)
}

/// Resolves every value reference before anything is read or written, so a bad call changes
/// nothing. Checked in a first pass and resolved again where used (a match on the number), so
/// that get and set allocate nothing.
fn check_vrs<M: Model, V: Var>(vrs: &[fmi2ValueReference]) -> Result<(), String> {
    match vrs.iter().find(|&&vr| V::from_vr(vr).is_none()) {
        Some(&vr) => Err(unknown_vr::<M>(V::KIND, vr)),
        None => Ok(()),
    }
}

/// A value reference that [`check_vrs`] accepted.
fn resolved<V: Var>(vr: fmi2ValueReference) -> Result<V, String> {
    V::from_vr(vr).ok_or_else(|| format!("value reference {vr} changed meaning during the call"))
}

/// The message for a value reference that is no `kind` variable; it names the variable of another
/// type the reference belongs to, if any (the usual mistake: the right name, the wrong function).
pub(crate) fn unknown_vr<M: Model>(kind: &str, vr: fmi2ValueReference) -> String {
    let other = [
        M::Real::from_vr(vr).map(|v| (M::Real::KIND, v.meta().name)),
        M::Integer::from_vr(vr).map(|v| (M::Integer::KIND, v.meta().name)),
        M::Boolean::from_vr(vr).map(|v| (M::Boolean::KIND, v.meta().name)),
    ];
    match other.into_iter().flatten().next() {
        Some((other_kind, name)) => {
            format!("unknown {kind} value reference {vr} (value reference {vr} is the {other_kind} variable {name})")
        }
        None => format!("unknown {kind} value reference {vr}"),
    }
}

pub(crate) unsafe fn slices<'a, T>(
    vr: *const fmi2ValueReference,
    n: usize,
    values: *const T,
) -> Result<(&'a [fmi2ValueReference], &'a [T]), String> {
    if n == 0 {
        return Ok((&[], &[]));
    }
    if vr.is_null() {
        return Err(format!("vr is NULL with nvr = {n}"));
    }
    if values.is_null() {
        return Err(format!("value is NULL with nvr = {n}"));
    }
    Ok((std::slice::from_raw_parts(vr, n), std::slice::from_raw_parts(values, n)))
}

fn prepare_get<M: Model>(inst: &mut Instance<M>) -> Result<(), String> {
    if inst.core.state == State::InitializationMode {
        inst.core.model.update_initial(inst.core.start_time)?;
    }
    Ok(())
}

/// Shared body of fmi2GetReal/Integer/Boolean.
pub(crate) unsafe fn get<M: Model, V: Var, T: Copy>(
    c: fmi2Component,
    func: &'static str,
    vr: *const fmi2ValueReference,
    n: usize,
    values: *mut T,
    read: impl Fn(&M, V) -> T,
) -> fmi2Status {
    call::<M>(c, func, allowed::GET, |inst| {
        let (vrs, _) = slices(vr, n, values as *const T)?;
        check_vrs::<M, V>(vrs)?;
        prepare_get(inst)?;
        for (i, &vr) in vrs.iter().enumerate() {
            *values.add(i) = read(&inst.core.model, resolved::<V>(vr)?);
        }
        Ok(fmi2Status::OK)
    })
}

/// Shared body of fmi2SetReal/Integer/Boolean: all values are checked before any is applied.
// The C call's own four arguments and its name, plus the three per-type behaviours (check,
// sensor-fault rule, write); bundling them in a struct would only rename them.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn set<M: Model, V: Var, T: Copy>(
    c: fmi2Component,
    func: &'static str,
    vr: *const fmi2ValueReference,
    n: usize,
    values: *const T,
    check: impl Fn(T) -> Result<f64, String>,
    sensor_fault: impl Fn(&M, V::In) -> bool,
    write: impl Fn(&mut M, V::In, T),
) -> fmi2Status {
    call::<M>(c, func, allowed::SET, |inst| {
        // Reported only once every value has passed: a refused call changes and reports nothing else.
        let mut warnings = Vec::new();
        let (vrs, vals) = slices(vr, n, values)?;
        check_vrs::<M, V>(vrs)?;
        // First pass: every check; the second pass below writes.
        for (&vr, &x) in vrs.iter().zip(vals) {
            let v = resolved::<V>(vr)?;
            let meta = v.meta();
            let Some(s) = v.settable() else {
                let what = if meta.causality == Causality::Local { "a local variable" } else { "an output" };
                return Err(format!("{} is {what} and cannot be set", meta.name));
            };
            let after_init = !matches!(inst.core.state, State::Instantiated | State::InitializationMode);
            // In Continuous-Time Mode FMI allows only continuous inputs to be set; both models'
            // inputs are discrete. fmpy's CVode root function sets every input at every call,
            // so a discrete input is accepted there but only taken at the next Event Mode
            // (fmi2NewDiscreteStates), where the standard says it changes.
            if after_init && meta.causality == Causality::Parameter && meta.variability == Variability::Fixed {
                return Err(format!("{} is a fixed parameter and cannot be set after initialisation", meta.name));
            }
            let value = match check(x) {
                Ok(value) => value,
                // A measurement the model itself treats as a sensor fault (only when asked to).
                Err(e) if sensor_fault(&inst.core.model, s) => {
                    warnings.push(format!("{func}: {}: {e}; accepted as a sensor fault", meta.name));
                    continue;
                }
                Err(e) => return Err(format!("{}: {e}", meta.name)),
            };
            if !in_range(meta, value) {
                return Err(format!(
                    "{} = {value} is outside its range [{}, {}] {}",
                    meta.name,
                    meta.min.map_or("-inf".into(), |m| m.to_string()),
                    meta.max.map_or("inf".into(), |m| m.to_string()),
                    meta.unit
                ));
            }
        }
        for (&vr, &x) in vrs.iter().zip(vals) {
            if let Some(s) = resolved::<V>(vr)?.settable() {
                write(&mut inst.core.model, s, x);
            }
        }
        for w in &warnings {
            inst.log.warning(w);
        }
        Ok(if warnings.is_empty() { fmi2Status::OK } else { fmi2Status::Warning })
    })
}

pub unsafe fn get_real<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut f64) -> fmi2Status {
    get::<M, M::Real, f64>(c, "fmi2GetReal", vr, n, v, |m, x| m.get_real(x))
}
pub unsafe fn get_integer<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Integer) -> fmi2Status {
    get::<M, M::Integer, fmi2Integer>(c, "fmi2GetInteger", vr, n, v, |m, x| m.get_integer(x))
}
pub unsafe fn get_boolean<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Boolean) -> fmi2Status {
    get::<M, M::Boolean, fmi2Boolean>(c, "fmi2GetBoolean", vr, n, v, |m, x| fmi2Boolean::from(m.get_boolean(x)))
}
pub unsafe fn set_real<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const f64) -> fmi2Status {
    let finite = |x: f64| if x.is_finite() { Ok(x) } else { Err(format!("{x} is not a valid value (NaN and Inf are refused)")) };
    set::<M, M::Real, f64>(c, "fmi2SetReal", vr, n, v, finite, |m, s| m.non_finite_is_sensor_fault(s), |m, s, x| m.set_real(s, x))
}
pub unsafe fn set_integer<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Integer) -> fmi2Status {
    set::<M, M::Integer, fmi2Integer>(c, "fmi2SetInteger", vr, n, v, |x| Ok(f64::from(x)), |_, _| false, |m, s, x| m.set_integer(s, x))
}
pub unsafe fn set_boolean<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Boolean) -> fmi2Status {
    set::<M, M::Boolean, fmi2Boolean>(c, "fmi2SetBoolean", vr, n, v, |x| Ok(f64::from(x)), |_, _| false, |m, s, x| m.set_boolean(s, x != FMI2_FALSE))
}

/// Neither FMU has String variables: any value reference is unknown.
pub unsafe fn get_string<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2String) -> fmi2Status {
    call::<M>(c, "fmi2GetString", allowed::GET, |_| {
        let (vrs, _) = slices(vr, n, v as *const fmi2String)?;
        match vrs.first() {
            None => Ok(fmi2Status::OK),
            Some(&vr) => Err(unknown_vr::<M>("String", vr)),
        }
    })
}
pub unsafe fn set_string<M: Model>(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2String) -> fmi2Status {
    call::<M>(c, "fmi2SetString", allowed::SET, |_| {
        let (vrs, vals) = slices(vr, n, v)?;
        if vals.iter().any(|s| s.is_null()) {
            return Err("a string value is NULL".into());
        }
        match vrs.first() {
            None => Ok(fmi2Status::OK),
            Some(&vr) => Err(unknown_vr::<M>("String", vr)),
        }
    })
}

pub unsafe fn do_step<M: Model>(c: fmi2Component, t: f64, h: f64, _no_set_prior: fmi2Boolean) -> fmi2Status {
    call::<M>(c, "fmi2DoStep", allowed::STEP_COMPLETE, |inst| step(inst, t, h))
}

/// One communication step from `t` (checked against the FMU's time) to `t + h`.
pub(crate) fn step<M: Model>(inst: &mut Instance<M>, t: f64, h: f64) -> Result<fmi2Status, String> {
    if !(h.is_finite() && h > 0.0) {
        return Err(format!("communicationStepSize {h} must be positive and finite"));
    }
    // The master's time may differ from ours by rounding of its own sums, not by more.
    let tol = 1e-9 * (1.0 + inst.core.time.abs()) + 1e-6 * h;
    if t + h == t {
        return Err(format!("communicationStepSize {h} does not advance the time {t} (below its resolution)"));
    }
    if !t.is_finite() || (t - inst.core.time).abs() > tol {
        return Err(format!("currentCommunicationPoint {t} is not the FMU's time {}", inst.core.time));
    }
    if let Some(stop) = inst.core.stop_time {
        if t + h > stop + tol {
            return Err(format!("the step to {} goes past the stop time {stop}", t + h));
        }
    }
    if let Err(e) = inst.core.model.do_step(t, h, &inst.log) {
        return Err(format!("step from t = {t} failed: {e}"));
    }
    inst.core.time = t + h;
    Ok(fmi2Status::OK)
}

pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2CancelStep", allowed::NEVER, |_| Ok(fmi2Status::OK))
}

pub unsafe fn set_real_input_derivatives<M: Model>(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _value: *const f64,
) -> fmi2Status {
    call::<M>(c, "fmi2SetRealInputDerivatives", allowed::SET, |_| {
        Err("input derivatives are not supported (canInterpolateInputs = false)".into())
    })
}

pub unsafe fn get_real_output_derivatives<M: Model>(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _value: *mut f64,
) -> fmi2Status {
    call::<M>(c, "fmi2GetRealOutputDerivatives", allowed::OUTPUT_DERIVATIVES, |_| {
        Err("output derivatives are not provided (maxOutputDerivativeOrder = 0)".into())
    })
}

pub unsafe fn get_directional_derivative<M: Model>(
    c: fmi2Component,
    _unknown: *const fmi2ValueReference,
    _n_unknown: usize,
    _known: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> fmi2Status {
    call::<M>(c, "fmi2GetDirectionalDerivative", allowed::GET, |_| {
        Err("directional derivatives are not provided (providesDirectionalDerivative = false)".into())
    })
}

pub fn out_ptr<T>(p: *mut T, what: &str) -> Result<*mut T, String> {
    if p.is_null() {
        Err(format!("{what} is NULL"))
    } else {
        Ok(p)
    }
}

/// Shared body of fmi2Get*Status: `answer` gives the value of the kinds this FMU knows; the
/// others are not available (steps are synchronous), which the standard answers with fmi2Discard.
unsafe fn status<M: Model, T>(
    c: fmi2Component,
    func: &'static str,
    kind: fmi2StatusKind,
    value: *mut T,
    answer: impl FnOnce(&Instance<M>, fmi2StatusKind) -> Option<T>,
) -> fmi2Status {
    call::<M>(c, func, allowed::STATUS, |inst| {
        let value = out_ptr(value, "value")?;
        match answer(inst, kind) {
            Some(v) => {
                *value = v;
                Ok(fmi2Status::OK)
            }
            None => {
                inst.log.warning(&format!("{func}: status kind {kind} is not available (steps are synchronous)"));
                Ok(fmi2Status::Discard)
            }
        }
    })
}

pub unsafe fn get_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    status::<M, _>(c, "fmi2GetStatus", kind, value, |_, _| None)
}
pub unsafe fn get_real_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut f64) -> fmi2Status {
    status::<M, _>(c, "fmi2GetRealStatus", kind, value, |inst, k| (k == FMI2_LAST_SUCCESSFUL_TIME).then_some(inst.core.time))
}
pub unsafe fn get_integer_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Integer) -> fmi2Status {
    status::<M, _>(c, "fmi2GetIntegerStatus", kind, value, |_, _| None)
}
pub unsafe fn get_boolean_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Boolean) -> fmi2Status {
    // The models never ask the master to stop.
    status::<M, _>(c, "fmi2GetBooleanStatus", kind, value, |_, k| (k == FMI2_TERMINATED).then_some(FMI2_FALSE))
}
pub unsafe fn get_string_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2String) -> fmi2Status {
    status::<M, _>(c, "fmi2GetStringStatus", kind, value, |_, _| None)
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    call::<M>(c, "fmi2GetFMUstate", allowed::ALL_BUT_FATAL, |inst| {
        let state = out_ptr(state, "FMUstate")?;
        let snap = inst.core.clone();
        inst.store(state, snap)
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    call::<M>(c, "fmi2SetFMUstate", allowed::ALL_BUT_FATAL, |inst| {
        inst.core = inst.saved_state(state)?.clone();
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    call::<M>(c, "fmi2FreeFMUstate", allowed::ALL_BUT_FATAL, |inst| {
        let state = out_ptr(state, "FMUstate")?;
        if (*state).is_null() {
            return Ok(fmi2Status::OK);
        }
        if !inst.owns(*state) {
            return Err("FMUstate is not a state of this instance".into());
        }
        let p = *state as *mut Snapshot<M>;
        inst.saved.retain(|s| *s != p);
        drop(Box::from_raw(p));
        *state = std::ptr::null_mut();
        Ok(fmi2Status::OK)
    })
}

fn serialize_snapshot<M: Model>(s: &Snapshot<M>) -> Vec<u8> {
    let mut w = Writer::default();
    w.u8(s.state as u8);
    w.f64(s.start_time);
    w.opt_f64(s.stop_time);
    w.f64(s.time);
    // Inputs and parameters first, generically from the variable tables; then the model's dynamics.
    for &v in <M::Integer as Var>::SETTABLE {
        w.i32(s.model.get_integer(M::Integer::of(v)));
    }
    for &v in <M::Boolean as Var>::SETTABLE {
        w.bool(s.model.get_boolean(M::Boolean::of(v)));
    }
    for &v in <M::Real as Var>::SETTABLE {
        w.f64(s.model.get_real(M::Real::of(v)));
    }
    s.model.save(&mut w);
    w.finish(M::GUID)
}

fn deserialize_snapshot<M: Model>(bytes: &[u8]) -> Result<Snapshot<M>, StateError> {
    let mut r = Reader::open(bytes, M::GUID)?;
    let state_byte = r.u8()?;
    let state = State::from_u8(state_byte)
        .filter(|s| *s != State::Fatal)
        .ok_or_else(|| StateError(format!("serialized FMU state has an invalid instance state {state_byte}")))?;
    let start_time = r.f64()?;
    let stop_time = r.opt_f64()?;
    let time = r.f64()?;
    if !start_time.is_finite() || !time.is_finite() || stop_time.is_some_and(|t| !t.is_finite()) {
        return Err(StateError("serialized FMU state has a non-finite time".into()));
    }
    let mut model = M::new();
    let out_of_range = |name: &str| StateError(format!("serialized FMU state has an invalid value for {name}"));
    for &v in <M::Integer as Var>::SETTABLE {
        let x = r.i32()?;
        if !in_range(M::Integer::of(v).meta(), f64::from(x)) {
            return Err(out_of_range(M::Integer::of(v).meta().name));
        }
        model.set_integer(v, x);
    }
    for &v in <M::Boolean as Var>::SETTABLE {
        model.set_boolean(v, r.bool()?);
    }
    // Reals last: whether a non-finite measurement is acceptable depends on the flags above.
    for &v in <M::Real as Var>::SETTABLE {
        let x = r.f64()?;
        let acceptable = in_range(M::Real::of(v).meta(), x) || (!x.is_finite() && model.non_finite_is_sensor_fault(v));
        if !acceptable {
            return Err(out_of_range(M::Real::of(v).meta().name));
        }
        model.set_real(v, x);
    }
    model.load(&mut r)?;
    r.finish()?;
    Ok(Snapshot { state, start_time, stop_time, time, model })
}

pub unsafe fn serialized_fmu_state_size<M: Model>(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    call::<M>(c, "fmi2SerializedFMUstateSize", allowed::ALL_BUT_FATAL, |inst| {
        let size = out_ptr(size, "size")?;
        *size = serialize_snapshot(inst.saved_state(state)?).len();
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn serialize_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate, bytes: *mut fmi2Byte, size: usize) -> fmi2Status {
    call::<M>(c, "fmi2SerializeFMUstate", allowed::ALL_BUT_FATAL, |inst| {
        let bytes = out_ptr(bytes, "serializedState")?;
        let data = serialize_snapshot(inst.saved_state(state)?);
        if size < data.len() {
            return Err(format!("buffer of {size} bytes is too small, {} needed", data.len()));
        }
        std::ptr::copy_nonoverlapping(data.as_ptr(), bytes as *mut u8, data.len());
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    call::<M>(c, "fmi2DeSerializeFMUstate", allowed::ALL_BUT_FATAL, |inst| {
        let state = out_ptr(state, "FMUstate")?;
        if bytes.is_null() {
            return Err("serializedState is NULL".into());
        }
        let data = std::slice::from_raw_parts(bytes as *const u8, size);
        let snap = deserialize_snapshot::<M>(data).map_err(|e| e.0)?;
        if !inst.interface.has(snap.state) {
            return Err(format!("the serialized state is in state {:?}, which a {:?} instance cannot be in", snap.state, inst.interface));
        }
        inst.store(state, snap)
    })
}

// ---------------------------------------------------------------------------------------------
// Model Exchange (FMI 2.0 section 3.2; the fmi3 face maps its calls onto these)
// ---------------------------------------------------------------------------------------------

/// The body of a Model Exchange call: the state check (in [`call`]), then the interface.
unsafe fn me_call<M: Model>(
    c: fmi2Component,
    func: &'static str,
    allowed: u16,
    body: impl FnOnce(&mut Instance<M>) -> Result<fmi2Status, String>,
) -> fmi2Status {
    call::<M>(c, func, allowed, |inst| {
        if inst.interface != Interface::ModelExchange {
            return Err("this is a Model Exchange function, and the instance was created for Co-Simulation".into());
        }
        body(inst)
    })
}

/// The vectors of a Model Exchange model a host reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Vector {
    States,
    Derivatives,
    EventIndicators,
    Nominals,
}

/// A vector of `n` values at `p` that must be the model's vector of `expected` values.
fn vector_len(what: &str, n: usize, expected: usize, null: bool) -> Result<(), String> {
    if n != expected {
        return Err(format!("{what} has {n} elements, but the model has {expected}"));
    }
    if null && n > 0 {
        return Err(format!("{what} is NULL with {n} elements"));
    }
    Ok(())
}

pub unsafe fn get_vector<M: Model>(c: fmi2Component, func: &'static str, which: Vector, v: *mut f64, n: usize) -> fmi2Status {
    // The nominals are known from the parameters alone, so already when instantiated.
    let allowed = if which == Vector::Nominals { allowed::ALL_BUT_FATAL } else { allowed::GET };
    me_call::<M>(c, func, allowed, |inst| {
        let (what, expected) = match which {
            Vector::EventIndicators => ("the event indicator vector", M::EVENT_INDICATORS),
            _ => ("the state vector", M::CONTINUOUS_STATES),
        };
        vector_len(what, n, expected, v.is_null())?;
        if n == 0 {
            return Ok(fmi2Status::OK);
        }
        prepare_get(inst)?;
        let out = std::slice::from_raw_parts_mut(v, n);
        let m = &inst.core.model;
        match which {
            Vector::States => m.continuous_states(out),
            Vector::Derivatives => m.derivatives(out),
            Vector::EventIndicators => m.event_indicators(out),
            Vector::Nominals => m.nominals(out),
        }?;
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn set_continuous_states<M: Model>(c: fmi2Component, x: *const f64, n: usize) -> fmi2Status {
    me_call::<M>(c, "fmi2SetContinuousStates", allowed::CONTINUOUS_TIME_MODE, |inst| {
        vector_len("the state vector", n, M::CONTINUOUS_STATES, x.is_null())?;
        let x = if n == 0 { &[][..] } else { std::slice::from_raw_parts(x, n) };
        if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(format!("x[{i}] = {v} is not a valid state (NaN and Inf are refused)"));
        }
        inst.core.model.set_continuous_states(x)?;
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn set_time<M: Model>(c: fmi2Component, t: f64) -> fmi2Status {
    me_call::<M>(c, "fmi2SetTime", allowed::SET_TIME, |inst| {
        if !t.is_finite() {
            return Err(format!("time {t} is not finite"));
        }
        inst.core.model.set_time(t)?;
        inst.core.time = t;
        Ok(fmi2Status::OK)
    })
}

pub unsafe fn enter_event_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    me_call::<M>(c, "fmi2EnterEventMode", allowed::CONTINUOUS_TIME_MODE, |inst| enter(inst, State::EventMode))
}

pub unsafe fn enter_continuous_time_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    me_call::<M>(c, "fmi2EnterContinuousTimeMode", allowed::EVENT_MODE, |inst| enter(inst, State::ContinuousTimeMode))
}

/// fmi2NewDiscreteStates / fmi3UpdateDiscreteStates: `outputs_ok` checks the face's result
/// pointers before anything changes, `write` hands the result over. One pass handles
/// everything due, so the host never needs to iterate.
pub unsafe fn update_discrete_states<M: Model>(
    c: fmi2Component,
    outputs_ok: impl FnOnce() -> Result<(), String>,
    write: impl FnOnce(EventUpdate),
) -> fmi2Status {
    me_call::<M>(c, "fmi2NewDiscreteStates", allowed::EVENT_MODE, |inst| {
        outputs_ok()?;
        let update = inst.core.model.update_discrete_states(&inst.log)?;
        write(update);
        Ok(fmi2Status::OK)
    })
}

/// fmi2CompletedIntegratorStep: nothing to do after a step (completedIntegratorStepNotNeeded);
/// `write` sets the face's "enter event mode" and "terminate" results to false.
pub unsafe fn completed_integrator_step<M: Model>(c: fmi2Component, write: impl FnOnce() -> Result<(), String>) -> fmi2Status {
    me_call::<M>(c, "fmi2CompletedIntegratorStep", allowed::CONTINUOUS_TIME_MODE, |_| {
        write()?;
        Ok(fmi2Status::OK)
    })
}

/// A C string that lives as long as the library.
pub fn static_cstr(s: &'static CStr) -> *const c_char {
    s.as_ptr()
}

#[cfg(test)]
mod tests {
    use super::resource_path;
    use std::path::PathBuf;

    #[test]
    fn resource_locations() {
        assert_eq!(resource_path("file:///tmp/a%20b/res").unwrap(), PathBuf::from("/tmp/a b/res"));
        assert_eq!(resource_path("file:/tmp/x").unwrap(), PathBuf::from("/tmp/x"));
        assert_eq!(resource_path("file://localhost/tmp/x").unwrap(), PathBuf::from("/tmp/x"));
        assert_eq!(resource_path("/tmp/with space").unwrap(), PathBuf::from("/tmp/with space"));
        assert!(resource_path("file://host/share").is_err());
        assert!(resource_path("http://example/x").is_err());
        assert!(resource_path("file:///bad%zz").is_err());
    }
}
