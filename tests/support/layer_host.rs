//! A host for the layer's own functions (the bodies of the C symbols) linked as a Rust library,
//! shared by tests/no_allocation.rs and benches/cost.rs.

use clutch_fmu::fmi2::*;
use clutch_fmu::layer;
use std::ffi::{c_char, c_void};

/// The C logger with the six arguments the layer passes: it always calls it as (env, name,
/// status, category, "%s", text), which on x86_64 SysV travels like six fixed arguments (as in
/// tests/common).
type FixedLogger = unsafe extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char, *const c_char);
type VariadicLogger = unsafe extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char, ...);

unsafe extern "C" fn quiet_logger(_: *mut c_void, _: *const c_char, _: fmi2Status, _: *const c_char, _: *const c_char, _: *const c_char) {}

/// An instance of `M`, set up at t = 0 and initialised (fmi2ExitInitializationMode done).
///
/// # Safety
/// Free it with `layer::free_instance::<M>`.
pub unsafe fn initialised<M: layer::Model>(guid: &str) -> fmi2Component {
    let functions = fmi2CallbackFunctions {
        logger: Some(std::mem::transmute::<FixedLogger, VariadicLogger>(quiet_logger)),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let guid = std::ffi::CString::new(guid).unwrap();
    let c = layer::instantiate::<M>(c"host".as_ptr(), FMI2_CO_SIMULATION, guid.as_ptr(), std::ptr::null(), &functions, 0, 0);
    assert!(!c.is_null());
    assert_eq!(layer::setup_experiment::<M>(c, 0, 0.0, 0.0, 0, 0.0), fmi2Status::OK);
    assert_eq!(layer::enter_initialization_mode::<M>(c), fmi2Status::OK);
    assert_eq!(layer::exit_initialization_mode::<M>(c), fmi2Status::OK);
    c
}
