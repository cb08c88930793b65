//! The FMI 3.0 face of the layer (Co-Simulation and Model Exchange): the C types of fmi3PlatformTypes.h and
//! fmi3FunctionTypes.h it needs, and one generic body per fmi3 function, mapped onto the shared
//! functions of [`crate::layer`] (state machine, checks, logging, FMU-state bytes), so both
//! versions behave the same by construction. [`crate::export_fmi3!`] emits the C symbols.
//!
//! The 3.0 instance states map onto the layer's: Step Mode is `StepComplete`; Event Mode and
//! Continuous-Time Mode are the layer's Model Exchange states (a Co-Simulation instance never
//! enters Event Mode: eventModeUsed is refused); Configuration Mode and Intermediate Update Mode
//! are never entered (no structural parameters, no intermediate update), so their functions
//! return fmi3Error with a message. Types map one to one: Float64 = Real, Int32 = Integer, Boolean = Boolean; the FMUs
//! have no variable of any other type, so those getters and setters know no value reference.
//!
//! # Safety
//! Each `pub unsafe fn` here is the body of the fmi3 function of the same name and has that
//! function's contract from the FMI 3.0 standard; NULL pointers are checked.
#![allow(non_camel_case_types, clippy::missing_safety_doc)]

use crate::fmi2::fmi2Status;
use crate::layer::{self as l, allowed, Face, Host, Model, Sink};
use std::ffi::{c_char, c_int, c_void};

pub type fmi3Instance = *mut c_void;
pub type fmi3InstanceEnvironment = *mut c_void;
pub type fmi3FMUState = *mut c_void;
pub type fmi3ValueReference = u32;
pub type fmi3Float64 = f64;
pub type fmi3Int32 = i32;
/// C `bool`; read as a byte, so that a host passing 2 is "true" rather than undefined behaviour.
pub type fmi3Boolean = u8;
pub type fmi3Char = c_char;
pub type fmi3String = *const fmi3Char;
pub type fmi3Byte = u8;
pub type fmi3Binary = *const fmi3Byte;
pub type fmi3Clock = u8;
pub type fmi3IntervalQualifier = c_int;
pub type fmi3DependencyKind = c_int;

pub const FMI3_TRUE: fmi3Boolean = 1;
pub const FMI3_FALSE: fmi3Boolean = 0;

#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum fmi3Status {
    OK = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
}

impl From<fmi2Status> for fmi3Status {
    fn from(s: fmi2Status) -> fmi3Status {
        match s {
            fmi2Status::OK => fmi3Status::OK,
            fmi2Status::Warning => fmi3Status::Warning,
            fmi2Status::Discard => fmi3Status::Discard,
            fmi2Status::Error => fmi3Status::Error,
            // The layer never returns Pending (steps are synchronous); were it to, 3.0 has no
            // such status and the step's result would be unknown.
            fmi2Status::Fatal | fmi2Status::Pending => fmi3Status::Fatal,
        }
    }
}

pub type fmi3LogMessageCallback =
    Option<unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String)>;
pub type fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(
        fmi3InstanceEnvironment,
        fmi3Float64,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ),
>;
pub type fmi3ClockUpdateCallback = Option<unsafe extern "C" fn(fmi3InstanceEnvironment)>;
pub type fmi3LockPreemptionCallback = Option<unsafe extern "C" fn()>;
pub type fmi3UnlockPreemptionCallback = Option<unsafe extern "C" fn()>;

/// The FMI 3.0 instantiation token of a model (build.rs derives it from the 3.0 text).
pub trait Fmi3Model: Model {
    const INSTANTIATION_TOKEN: &'static str;
}

impl Fmi3Model for crate::models::controller::Controller {
    const INSTANTIATION_TOKEN: &'static str = crate::generated::controller::INSTANTIATION_TOKEN;
}
impl Fmi3Model for crate::models::actuator::Actuator {
    const INSTANTIATION_TOKEN: &'static str = crate::generated::actuator::INSTANTIATION_TOKEN;
}

/// The FMI 3.0 name of a shared layer function, for the messages of a 3.0 instance.
pub(crate) fn name_of(fmi2_name: &'static str) -> &'static str {
    match fmi2_name {
        "fmi2SetDebugLogging" => "fmi3SetDebugLogging",
        "fmi2SetupExperiment" | "fmi2EnterInitializationMode" => "fmi3EnterInitializationMode",
        "fmi2ExitInitializationMode" => "fmi3ExitInitializationMode",
        "fmi2Terminate" => "fmi3Terminate",
        "fmi2Reset" => "fmi3Reset",
        "fmi2DoStep" => "fmi3DoStep",
        "fmi2GetFMUstate" => "fmi3GetFMUState",
        "fmi2SetFMUstate" => "fmi3SetFMUState",
        "fmi2FreeFMUstate" => "fmi3FreeFMUState",
        "fmi2SerializedFMUstateSize" => "fmi3SerializedFMUStateSize",
        "fmi2SerializeFMUstate" => "fmi3SerializeFMUState",
        "fmi2DeSerializeFMUstate" => "fmi3DeserializeFMUState",
        "fmi2EnterEventMode" => "fmi3EnterEventMode",
        "fmi2NewDiscreteStates" => "fmi3UpdateDiscreteStates",
        "fmi2EnterContinuousTimeMode" => "fmi3EnterContinuousTimeMode",
        "fmi2CompletedIntegratorStep" => "fmi3CompletedIntegratorStep",
        "fmi2SetTime" => "fmi3SetTime",
        "fmi2SetContinuousStates" => "fmi3SetContinuousStates",
        "fmi2GetDerivatives" => "fmi3GetContinuousStateDerivatives",
        "fmi2GetEventIndicators" => "fmi3GetEventIndicators",
        "fmi2GetContinuousStates" => "fmi3GetContinuousStates",
        "fmi2GetNominalsOfContinuousStates" => "fmi3GetNominalsOfContinuousStates",
        other => other,
    }
}

/// A layer message in FMI 3.0 type names: the value-reference messages name the variable types
/// (crate::layer::unknown_vr), and a 3.0 host knows them as Float64 and Int32.
pub(crate) fn spell_types(message: String) -> String {
    if !message.contains(" value reference ") {
        return message;
    }
    message
        .replace("unknown Real ", "unknown Float64 ")
        .replace("unknown Integer ", "unknown Int32 ")
        .replace("is the Real variable", "is the Float64 variable")
        .replace("is the Integer variable", "is the Int32 variable")
}

fn st(s: fmi2Status) -> fmi3Status {
    s.into()
}

/// What the layer needs of a 3.0 host to instantiate; None without a logger (no error could be
/// reported; the standard makes it mandatory).
fn host<M: Fmi3Model>(logging_on: fmi3Boolean, env: fmi3InstanceEnvironment, log_message: fmi3LogMessageCallback) -> Option<Host> {
    log_message?;
    Some(Host {
        face: Face::Fmi3,
        sink: Sink::Fmi3(log_message),
        env,
        logging_on: logging_on != FMI3_FALSE,
        token: (M::INSTANTIATION_TOKEN, "instantiationToken", "instantiationToken"),
    })
}

// The C call's own twelve arguments; bundling them would only rename them.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Fmi3Model>(
    name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required_intermediate: *const fmi3ValueReference,
    _n_required_intermediate: usize,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let Some(host) = host::<M>(logging_on, env, log_message) else { return std::ptr::null_mut() };
    // Intermediate variables are never offered (providesIntermediateUpdate = false), so a
    // requested list is simply never served; event mode would change the state machine.
    let interface = if event_mode_used != FMI3_FALSE {
        Err("eventModeUsed = true, but this FMU has no event mode in Co-Simulation (hasEventMode = false)".to_string())
    } else {
        Ok(l::Interface::CoSimulation)
    };
    l::instantiate_for::<M>(host, "fmi3InstantiateCoSimulation", name, token, resource_path, interface)
}

/// fmi3InstantiateModelExchange: the instance of a model that offers it, else NULL with the
/// reason in the log.
pub unsafe fn instantiate_model_exchange<M: Fmi3Model>(
    name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    logging_on: fmi3Boolean,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let Some(host) = host::<M>(logging_on, env, log_message) else { return std::ptr::null_mut() };
    let interface = if M::MODEL_EXCHANGE {
        Ok(l::Interface::ModelExchange)
    } else {
        Err(format!("{} supports Co-Simulation only", M::MODEL_IDENTIFIER))
    };
    l::instantiate_for::<M>(host, "fmi3InstantiateModelExchange", name, token, resource_path, interface)
}

/// Scheduled Execution is not offered: NULL, with the reason in the log.
pub unsafe fn instantiate_other<M: Fmi3Model>(
    func: &str,
    name: fmi3String,
    token: fmi3String,
    logging_on: fmi3Boolean,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let Some(host) = host::<M>(logging_on, env, log_message) else { return std::ptr::null_mut() };
    let refused = Err(format!("{} does not offer Scheduled Execution", M::MODEL_IDENTIFIER));
    l::instantiate_for::<M>(host, func, name, token, std::ptr::null(), refused)
}

pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: fmi3Boolean,
    stop_time: f64,
) -> fmi3Status {
    st(l::call::<M>(c, "fmi3EnterInitializationMode", allowed::INSTANTIATED, |inst| {
        l::setup(inst, start_time, stop_time_defined != FMI3_FALSE, stop_time)?;
        l::enter_initialization(inst)
    }))
}

// The C call's own arguments; bundling them would only rename them.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: f64,
    h: f64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut f64,
) -> fmi3Status {
    st(l::call::<M>(c, "fmi3DoStep", allowed::STEP_COMPLETE, |inst| {
        for (p, what) in [
            (event_handling_needed, "eventHandlingNeeded"),
            (terminate_simulation, "terminateSimulation"),
            (early_return, "earlyReturn"),
        ] {
            l::out_ptr(p, what)?;
        }
        l::out_ptr(last_successful_time, "lastSuccessfulTime")?;
        // No events, never a request to stop, never early: the step runs to t + h or fails.
        *event_handling_needed = FMI3_FALSE;
        *terminate_simulation = FMI3_FALSE;
        *early_return = FMI3_FALSE;
        *last_successful_time = t;
        let status = l::step(inst, t, h)?;
        *last_successful_time = t + h;
        Ok(status)
    }))
}

/// fmi3UpdateDiscreteStates: one pass handles everything due (discreteStatesNeedUpdate false).
pub unsafe fn update_discrete_states<M: Model>(
    c: fmi3Instance,
    need_update: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    nominals_changed: *mut fmi3Boolean,
    values_changed: *mut fmi3Boolean,
    next_time_defined: *mut fmi3Boolean,
    next_time: *mut f64,
) -> fmi3Status {
    let outputs_ok = || {
        for (p, what) in [
            (need_update, "discreteStatesNeedUpdate"),
            (terminate, "terminateSimulation"),
            (nominals_changed, "nominalsOfContinuousStatesChanged"),
            (values_changed, "valuesOfContinuousStatesChanged"),
            (next_time_defined, "nextEventTimeDefined"),
        ] {
            l::out_ptr(p, what)?;
        }
        l::out_ptr(next_time, "nextEventTime").map(|_| ())
    };
    st(l::update_discrete_states::<M>(c, outputs_ok, |u| {
        *need_update = FMI3_FALSE;
        *terminate = FMI3_FALSE;
        *nominals_changed = FMI3_FALSE;
        *values_changed = u.states_changed.into();
        *next_time_defined = u.next_time_event.is_some().into();
        *next_time = u.next_time_event.unwrap_or(0.0);
    }))
}

pub unsafe fn completed_integrator_step<M: Model>(c: fmi3Instance, enter_event_mode: *mut fmi3Boolean, terminate: *mut fmi3Boolean) -> fmi3Status {
    st(l::completed_integrator_step::<M>(c, || {
        let e = l::out_ptr(enter_event_mode, "enterEventMode")?;
        let t = l::out_ptr(terminate, "terminateSimulation")?;
        *e = FMI3_FALSE;
        *t = FMI3_FALSE;
        Ok(())
    }))
}

/// fmi3GetNumberOfContinuousStates / fmi3GetNumberOfEventIndicators: facts of the model, known
/// in every state.
pub unsafe fn number_of<M: Model>(c: fmi3Instance, func: &'static str, n: *mut usize, value: usize) -> fmi3Status {
    st(l::call::<M>(c, func, allowed::ALL_BUT_FATAL, |_| {
        *l::out_ptr(n, "the count")? = value;
        Ok(fmi2Status::OK)
    }))
}

/// fmi3 getters and setters carry the number of values apart from the number of value
/// references (arrays); for scalars they must agree.
unsafe fn counts_agree<M: Model>(c: fmi3Instance, func: &'static str, mask: u16, nvr: usize, n_values: usize) -> Option<fmi3Status> {
    (nvr != n_values).then(|| {
        st(l::call::<M>(c, func, mask, |_| {
            Err(format!("nValues = {n_values} but nValueReferences = {nvr} (every variable is a scalar)"))
        }))
    })
}

pub unsafe fn get_float64<M: Model>(c: fmi3Instance, vr: *const u32, nvr: usize, v: *mut f64, n_values: usize) -> fmi3Status {
    let func = "fmi3GetFloat64";
    if let Some(s) = counts_agree::<M>(c, func, allowed::GET, nvr, n_values) {
        return s;
    }
    st(l::get::<M, M::Real, f64>(c, func, vr, nvr, v, |m, x| m.get_real(x)))
}
pub unsafe fn get_int32<M: Model>(c: fmi3Instance, vr: *const u32, nvr: usize, v: *mut i32, n_values: usize) -> fmi3Status {
    let func = "fmi3GetInt32";
    if let Some(s) = counts_agree::<M>(c, func, allowed::GET, nvr, n_values) {
        return s;
    }
    st(l::get::<M, M::Integer, i32>(c, func, vr, nvr, v, |m, x| m.get_integer(x)))
}
pub unsafe fn get_boolean<M: Model>(c: fmi3Instance, vr: *const u32, nvr: usize, v: *mut fmi3Boolean, n_values: usize) -> fmi3Status {
    let func = "fmi3GetBoolean";
    if let Some(s) = counts_agree::<M>(c, func, allowed::GET, nvr, n_values) {
        return s;
    }
    st(l::get::<M, M::Boolean, fmi3Boolean>(c, func, vr, nvr, v, |m, x| fmi3Boolean::from(m.get_boolean(x))))
}
pub unsafe fn set_float64<M: Model>(c: fmi3Instance, vr: *const u32, nvr: usize, v: *const f64, n_values: usize) -> fmi3Status {
    let func = "fmi3SetFloat64";
    if let Some(s) = counts_agree::<M>(c, func, allowed::SET, nvr, n_values) {
        return s;
    }
    let finite = |x: f64| if x.is_finite() { Ok(x) } else { Err(format!("{x} is not a valid value (NaN and Inf are refused)")) };
    st(l::set::<M, M::Real, f64>(c, func, vr, nvr, v, finite, |m, s| m.non_finite_is_sensor_fault(s), |m, s, x| m.set_real(s, x)))
}
pub unsafe fn set_int32<M: Model>(c: fmi3Instance, vr: *const u32, nvr: usize, v: *const i32, n_values: usize) -> fmi3Status {
    let func = "fmi3SetInt32";
    if let Some(s) = counts_agree::<M>(c, func, allowed::SET, nvr, n_values) {
        return s;
    }
    st(l::set::<M, M::Integer, i32>(c, func, vr, nvr, v, |x| Ok(f64::from(x)), |_, _| false, |m, s, x| m.set_integer(s, x)))
}
pub unsafe fn set_boolean<M: Model>(c: fmi3Instance, vr: *const u32, nvr: usize, v: *const fmi3Boolean, n_values: usize) -> fmi3Status {
    let func = "fmi3SetBoolean";
    if let Some(s) = counts_agree::<M>(c, func, allowed::SET, nvr, n_values) {
        return s;
    }
    st(l::set::<M, M::Boolean, fmi3Boolean>(c, func, vr, nvr, v, |x| Ok(f64::from(x)), |_, _| false, |m, s, x| m.set_boolean(s, x != FMI3_FALSE)))
}

/// Getters and setters of the types neither FMU has: no value reference is known, zero of them
/// is a valid (empty) call. `kind` names the type in the message.
pub unsafe fn absent<M: Model>(c: fmi3Instance, func: &'static str, kind: &'static str, mask: u16, vr: *const u32, nvr: usize) -> fmi3Status {
    st(l::call::<M>(c, func, mask, |_| {
        if nvr == 0 {
            return Ok(fmi2Status::OK);
        }
        if vr.is_null() {
            return Err(format!("valueReferences is NULL with nValueReferences = {nvr}"));
        }
        Err(l::unknown_vr::<M>(kind, *vr))
    }))
}

/// A function of a part of the standard these FMUs do not offer: fmi3Error with the reason.
pub unsafe fn unsupported<M: Model>(c: fmi3Instance, func: &'static str, why: &'static str) -> fmi3Status {
    st(l::call::<M>(c, func, allowed::ALL_BUT_FATAL, |_| Err(why.to_string())))
}

pub unsafe fn set_debug_logging<M: Model>(c: fmi3Instance, on: fmi3Boolean, n: usize, cats: *const fmi3String) -> fmi3Status {
    st(l::set_debug_logging::<M>(c, c_int::from(on != FMI3_FALSE), n, cats))
}
pub unsafe fn free_instance<M: Model>(c: fmi3Instance) {
    l::free_instance::<M>(c)
}
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    st(l::exit_initialization_mode::<M>(c))
}
pub unsafe fn terminate<M: Model>(c: fmi3Instance) -> fmi3Status {
    st(l::terminate::<M>(c))
}
pub unsafe fn reset<M: Model>(c: fmi3Instance) -> fmi3Status {
    st(l::reset::<M>(c))
}
pub unsafe fn get_fmu_state<M: Model>(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
    st(l::get_fmu_state::<M>(c, s))
}
pub unsafe fn set_fmu_state<M: Model>(c: fmi3Instance, s: fmi3FMUState) -> fmi3Status {
    st(l::set_fmu_state::<M>(c, s))
}
pub unsafe fn free_fmu_state<M: Model>(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
    st(l::free_fmu_state::<M>(c, s))
}
pub unsafe fn serialized_fmu_state_size<M: Model>(c: fmi3Instance, s: fmi3FMUState, size: *mut usize) -> fmi3Status {
    st(l::serialized_fmu_state_size::<M>(c, s, size))
}
/// The same portable bytes as FMI 2.0 (crate::state_bytes), keyed on the model's GUID: a state
/// saved through one face restores through the other.
pub unsafe fn serialize_fmu_state<M: Model>(c: fmi3Instance, s: fmi3FMUState, bytes: *mut fmi3Byte, size: usize) -> fmi3Status {
    st(l::serialize_fmu_state::<M>(c, s, bytes as *mut c_char, size))
}
pub unsafe fn deserialize_fmu_state<M: Model>(c: fmi3Instance, bytes: *const fmi3Byte, size: usize, s: *mut fmi3FMUState) -> fmi3Status {
    st(l::deserialize_fmu_state::<M>(c, bytes as *const c_char, size, s))
}

/// Exports the complete FMI 3.0 C API for one [`Fmi3Model`]: Co-Simulation, and Model Exchange
/// for a model that offers it; every other function answers fmi3Error with the reason (importers
/// such as fmpy bind every symbol).
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        const _: () = {
            use $crate::fmi3 as f;
            use $crate::fmi3::*;
            use std::ffi::c_char;
            type M = $model;
            type I = fmi3Instance;
            type S = fmi3Status;
            type VR = fmi3ValueReference;
            const GET: u16 = f::GET_MASK;
            const SET: u16 = f::SET_MASK;
            fn st3(s: $crate::fmi2::fmi2Status) -> S {
                s.into()
            }
            const NO_EVENTS: &str = "this FMU has no event mode (hasEventMode = false)";
            const NO_CLOCKS: &str = "this FMU has no clocks";
            const NO_CONFIG: &str = "this FMU has no structural parameters (no configuration mode)";

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                c"3.0".as_ptr()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(c: I, on: fmi3Boolean, n: usize, cats: *const fmi3String) -> S {
                f::set_debug_logging::<M>(c, on, n, cats)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                resources: fmi3String,
                visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                event_mode_used: fmi3Boolean,
                early_return_allowed: fmi3Boolean,
                required: *const VR,
                n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                update: fmi3IntermediateUpdateCallback,
            ) -> I {
                f::instantiate_co_simulation::<M>(name, token, resources, visible, logging_on, event_mode_used, early_return_allowed, required, n_required, env, log, update)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: fmi3String,
                token: fmi3String,
                resources: fmi3String,
                _visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> I {
                f::instantiate_model_exchange::<M>(name, token, resources, logging_on, env, log)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                name: fmi3String,
                token: fmi3String,
                _resources: fmi3String,
                _visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _clock_update: fmi3ClockUpdateCallback,
                _lock: fmi3LockPreemptionCallback,
                _unlock: fmi3UnlockPreemptionCallback,
            ) -> I {
                f::instantiate_other::<M>("fmi3InstantiateScheduledExecution", name, token, logging_on, env, log)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: I) {
                f::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(c: I, tol_defined: fmi3Boolean, tol: f64, start: f64, stop_defined: fmi3Boolean, stop: f64) -> S {
                f::enter_initialization_mode::<M>(c, tol_defined, tol, start, stop_defined, stop)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: I) -> S {
                f::exit_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: I) -> S {
                // Model Exchange only: a Co-Simulation instance has no event mode.
                st3($crate::layer::enter_event_mode::<M>(c))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: I) -> S {
                f::terminate::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: I) -> S {
                f::reset::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(c: I, vr: *const VR, nvr: usize, v: *mut f64, nv: usize) -> S {
                f::get_float64::<M>(c, vr, nvr, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(c: I, vr: *const VR, nvr: usize, v: *mut i32, nv: usize) -> S {
                f::get_int32::<M>(c, vr, nvr, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(c: I, vr: *const VR, nvr: usize, v: *mut fmi3Boolean, nv: usize) -> S {
                f::get_boolean::<M>(c, vr, nvr, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(c: I, vr: *const VR, nvr: usize, v: *const f64, nv: usize) -> S {
                f::set_float64::<M>(c, vr, nvr, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(c: I, vr: *const VR, nvr: usize, v: *const i32, nv: usize) -> S {
                f::set_int32::<M>(c, vr, nvr, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(c: I, vr: *const VR, nvr: usize, v: *const fmi3Boolean, nv: usize) -> S {
                f::set_boolean::<M>(c, vr, nvr, v, nv)
            }
            $crate::fmi3_absent_types! { M, I, S, VR, GET, SET;
                fmi3GetFloat32 fmi3SetFloat32 "Float32" f32,
                fmi3GetInt8 fmi3SetInt8 "Int8" i8,
                fmi3GetUInt8 fmi3SetUInt8 "UInt8" u8,
                fmi3GetInt16 fmi3SetInt16 "Int16" i16,
                fmi3GetUInt16 fmi3SetUInt16 "UInt16" u16,
                fmi3GetUInt32 fmi3SetUInt32 "UInt32" u32,
                fmi3GetInt64 fmi3SetInt64 "Int64" i64,
                fmi3GetUInt64 fmi3SetUInt64 "UInt64" u64,
                fmi3GetString fmi3SetString "String" fmi3String,
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(c: I, vr: *const VR, nvr: usize, _sizes: *mut usize, _v: *mut fmi3Binary, _nv: usize) -> S {
                f::absent::<M>(c, "fmi3GetBinary", "Binary", GET, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(c: I, vr: *const VR, nvr: usize, _sizes: *const usize, _v: *const fmi3Binary, _nv: usize) -> S {
                f::absent::<M>(c, "fmi3SetBinary", "Binary", SET, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(c: I, vr: *const VR, nvr: usize, _v: *mut fmi3Clock) -> S {
                f::absent::<M>(c, "fmi3GetClock", "Clock", GET, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(c: I, vr: *const VR, nvr: usize, _v: *const fmi3Clock) -> S {
                f::absent::<M>(c, "fmi3SetClock", "Clock", SET, vr, nvr)
            }
            $crate::fmi3_unsupported! { M, I, S;
                fmi3GetNumberOfVariableDependencies(_vr: VR, _n: *mut usize) => "the dependencies are in the modelDescription.xml (providesPerElementDependencies = false)";
                fmi3GetVariableDependencies(_dependent: VR, _element_dependent: *mut usize, _independents: *mut VR, _element_independents: *mut usize, _kinds: *mut fmi3DependencyKind, _n: usize) => "the dependencies are in the modelDescription.xml (providesPerElementDependencies = false)";
                fmi3GetDirectionalDerivative(_unknowns: *const VR, _n_unknowns: usize, _knowns: *const VR, _n_knowns: usize, _seed: *const f64, _n_seed: usize, _sensitivity: *mut f64, _n_sensitivity: usize) => "directional derivatives are not provided (providesDirectionalDerivatives = false)";
                fmi3GetAdjointDerivative(_unknowns: *const VR, _n_unknowns: usize, _knowns: *const VR, _n_knowns: usize, _seed: *const f64, _n_seed: usize, _sensitivity: *mut f64, _n_sensitivity: usize) => "adjoint derivatives are not provided (providesAdjointDerivatives = false)";
                fmi3EnterConfigurationMode() => NO_CONFIG;
                fmi3ExitConfigurationMode() => NO_CONFIG;
                fmi3GetIntervalDecimal(_vr: *const VR, _n: usize, _i: *mut f64, _q: *mut fmi3IntervalQualifier) => NO_CLOCKS;
                fmi3GetIntervalFraction(_vr: *const VR, _n: usize, _counter: *mut u64, _r: *mut u64, _q: *mut fmi3IntervalQualifier) => NO_CLOCKS;
                fmi3GetShiftDecimal(_vr: *const VR, _n: usize, _s: *mut f64) => NO_CLOCKS;
                fmi3GetShiftFraction(_vr: *const VR, _n: usize, _counter: *mut u64, _r: *mut u64) => NO_CLOCKS;
                fmi3SetIntervalDecimal(_vr: *const VR, _n: usize, _i: *const f64) => NO_CLOCKS;
                fmi3SetIntervalFraction(_vr: *const VR, _n: usize, _counter: *const u64, _r: *const u64) => NO_CLOCKS;
                fmi3SetShiftDecimal(_vr: *const VR, _n: usize, _s: *const f64) => NO_CLOCKS;
                fmi3SetShiftFraction(_vr: *const VR, _n: usize, _counter: *const u64, _r: *const u64) => NO_CLOCKS;
                fmi3EvaluateDiscreteStates() => NO_EVENTS;
                fmi3EnterStepMode() => NO_EVENTS;
                fmi3GetOutputDerivatives(_vr: *const VR, _n: usize, _order: *const i32, _v: *mut f64, _nv: usize) => "output derivatives are not provided (maxOutputDerivativeOrder = 0)";
                fmi3ActivateModelPartition(_clock: VR, _t: f64) => "this FMU offers Co-Simulation only (no Scheduled Execution)";
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: I, s: *mut fmi3FMUState) -> S {
                f::get_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: I, s: fmi3FMUState) -> S {
                f::set_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: I, s: *mut fmi3FMUState) -> S {
                f::free_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(c: I, s: fmi3FMUState, size: *mut usize) -> S {
                f::serialized_fmu_state_size::<M>(c, s, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(c: I, s: fmi3FMUState, bytes: *mut fmi3Byte, size: usize) -> S {
                f::serialize_fmu_state::<M>(c, s, bytes, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(c: I, bytes: *const fmi3Byte, size: usize, s: *mut fmi3FMUState) -> S {
                f::deserialize_fmu_state::<M>(c, bytes, size, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: I,
                a: *mut fmi3Boolean,
                b: *mut fmi3Boolean,
                cc: *mut fmi3Boolean,
                d: *mut fmi3Boolean,
                e: *mut fmi3Boolean,
                ff: *mut f64,
            ) -> S {
                f::update_discrete_states::<M>(c, a, b, cc, d, e, ff)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: I) -> S {
                st3($crate::layer::enter_continuous_time_mode::<M>(c))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(c: I, _no_set: fmi3Boolean, enter_event: *mut fmi3Boolean, terminate: *mut fmi3Boolean) -> S {
                f::completed_integrator_step::<M>(c, enter_event, terminate)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: I, t: f64) -> S {
                st3($crate::layer::set_time::<M>(c, t))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(c: I, x: *const f64, n: usize) -> S {
                st3($crate::layer::set_continuous_states::<M>(c, x, n))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(c: I, dx: *mut f64, n: usize) -> S {
                st3($crate::layer::get_vector::<M>(c, "fmi2GetDerivatives", $crate::layer::Vector::Derivatives, dx, n))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(c: I, z: *mut f64, n: usize) -> S {
                st3($crate::layer::get_vector::<M>(c, "fmi2GetEventIndicators", $crate::layer::Vector::EventIndicators, z, n))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(c: I, x: *mut f64, n: usize) -> S {
                st3($crate::layer::get_vector::<M>(c, "fmi2GetContinuousStates", $crate::layer::Vector::States, x, n))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(c: I, x: *mut f64, n: usize) -> S {
                st3($crate::layer::get_vector::<M>(c, "fmi2GetNominalsOfContinuousStates", $crate::layer::Vector::Nominals, x, n))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: I, n: *mut usize) -> S {
                f::number_of::<M>(c, "fmi3GetNumberOfEventIndicators", n, <M as $crate::layer::Model>::EVENT_INDICATORS)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: I, n: *mut usize) -> S {
                f::number_of::<M>(c, "fmi3GetNumberOfContinuousStates", n, <M as $crate::layer::Model>::CONTINUOUS_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: I,
                t: f64,
                h: f64,
                no_set_prior: fmi3Boolean,
                event_handling_needed: *mut fmi3Boolean,
                terminate_simulation: *mut fmi3Boolean,
                early_return: *mut fmi3Boolean,
                last_successful_time: *mut f64,
            ) -> S {
                f::do_step::<M>(c, t, h, no_set_prior, event_handling_needed, terminate_simulation, early_return, last_successful_time)
            }
        };
    };
}

/// Functions of the parts of the standard these FMUs do not offer, each answering fmi3Error with
/// the reason (see [`unsupported`]): `name(the arguments after the instance) => why`.
#[macro_export]
#[doc(hidden)]
macro_rules! fmi3_unsupported {
    ($M:ty, $I:ty, $S:ty; $($name:ident($($arg:ident: $t:ty),*) => $why:expr;)*) => {
        $(
            #[no_mangle]
            pub unsafe extern "C" fn $name(c: $I, $($arg: $t),*) -> $S {
                $crate::fmi3::unsupported::<$M>(c, stringify!($name), $why)
            }
        )*
    };
}

/// The state masks the exported getters and setters of absent types use.
pub const GET_MASK: u16 = allowed::GET;
pub const SET_MASK: u16 = allowed::SET;

/// Getter and setter pairs of the types the FMUs have no variable of (see [`absent`]).
#[macro_export]
#[doc(hidden)]
macro_rules! fmi3_absent_types {
    ($M:ty, $I:ty, $S:ty, $VR:ty, $GET:ident, $SET:ident; $($get:ident $set:ident $kind:literal $t:ty,)*) => {
        $(
            #[no_mangle]
            pub unsafe extern "C" fn $get(c: $I, vr: *const $VR, nvr: usize, _v: *mut $t, _nv: usize) -> $S {
                $crate::fmi3::absent::<$M>(c, stringify!($get), $kind, $GET, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn $set(c: $I, vr: *const $VR, nvr: usize, _v: *const $t, _nv: usize) -> $S {
                $crate::fmi3::absent::<$M>(c, stringify!($set), $kind, $SET, vr, nvr)
            }
        )*
    };
}
