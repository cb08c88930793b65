//! The FMI 3.0 C API of the FMU binaries, as the 2.0 one in the crate root: the function table
//! resolved by name, and a logger recording into a [`Sink`] (fmi3's logger is not variadic).

use std::ffi::{c_char, c_void, CStr};
use std::sync::Mutex;

/// An fmi3Instance.
pub type Inst = *mut c_void;
/// An fmi3Status.
pub type St = i32;
pub const OK: St = 0;
pub const ERROR: St = 3;
pub const FATAL: St = 4;
/// fmi3LogMessageCallback.
pub type Logger = unsafe extern "C" fn(*mut c_void, St, *const c_char, *const c_char);

/// The log lines of one instance: (status, category, message).
#[derive(Default)]
pub struct Sink(pub Mutex<Vec<(St, String, String)>>);

/// # Safety
/// Called by the FMU as its logger: `env` is the instance's [`Sink`], the strings NUL-terminated or NULL.
pub unsafe extern "C" fn record(env: *mut c_void, status: St, category: *const c_char, message: *const c_char) {
    let s = |p: *const c_char| if p.is_null() { "<NULL>".into() } else { CStr::from_ptr(p).to_string_lossy().into_owned() };
    (*(env as *const Sink)).0.lock().unwrap().push((status, s(category), s(message)));
}

api! {
    fmi3InstantiateCoSimulation: fn(*const c_char, *const c_char, *const c_char, u8, u8, u8, u8, *const u32, usize, *mut c_void, Option<Logger>, *const c_void) -> Inst;
    fmi3InstantiateModelExchange: fn(*const c_char, *const c_char, *const c_char, u8, u8, *mut c_void, Option<Logger>) -> Inst;
    fmi3FreeInstance: fn(Inst);
    fmi3EnterInitializationMode: fn(Inst, u8, f64, f64, u8, f64) -> St;
    fmi3ExitInitializationMode: fn(Inst) -> St;
    fmi3EnterEventMode: fn(Inst) -> St;
    fmi3Reset: fn(Inst) -> St;
    fmi3GetFloat64: fn(Inst, *const u32, usize, *mut f64, usize) -> St;
    fmi3SetFloat64: fn(Inst, *const u32, usize, *const f64, usize) -> St;
    fmi3SetBoolean: fn(Inst, *const u32, usize, *const u8, usize) -> St;
    fmi3GetBoolean: fn(Inst, *const u32, usize, *mut u8, usize) -> St;
    fmi3GetInt8: fn(Inst, *const u32, usize, *mut i8, usize) -> St;
    fmi3GetInt32: fn(Inst, *const u32, usize, *mut i32, usize) -> St;
    fmi3SetInt32: fn(Inst, *const u32, usize, *const i32, usize) -> St;
    fmi3Terminate: fn(Inst) -> St;
    fmi3UpdateDiscreteStates: fn(Inst, *mut u8, *mut u8, *mut u8, *mut u8, *mut u8, *mut f64) -> St;
    fmi3DoStep: fn(Inst, f64, f64, u8, *mut u8, *mut u8, *mut u8, *mut f64) -> St;
    fmi3GetFMUState: fn(Inst, *mut *mut c_void) -> St;
    fmi3SetFMUState: fn(Inst, *mut c_void) -> St;
    fmi3FreeFMUState: fn(Inst, *mut *mut c_void) -> St;
    fmi3SerializedFMUStateSize: fn(Inst, *mut c_void, *mut usize) -> St;
    fmi3SerializeFMUState: fn(Inst, *mut c_void, *mut u8, usize) -> St;
    fmi3DeserializeFMUState: fn(Inst, *const u8, usize, *mut *mut c_void) -> St;
    fmi3SetDebugLogging: fn(Inst, u8, usize, *const *const c_char) -> St;
    fmi3EnterContinuousTimeMode: fn(Inst) -> St;
    fmi3CompletedIntegratorStep: fn(Inst, u8, *mut u8, *mut u8) -> St;
    fmi3SetTime: fn(Inst, f64) -> St;
    fmi3SetContinuousStates: fn(Inst, *const f64, usize) -> St;
    fmi3GetContinuousStateDerivatives: fn(Inst, *mut f64, usize) -> St;
    fmi3GetEventIndicators: fn(Inst, *mut f64, usize) -> St;
    fmi3GetContinuousStates: fn(Inst, *mut f64, usize) -> St;
    fmi3GetNominalsOfContinuousStates: fn(Inst, *mut f64, usize) -> St;
    fmi3GetNumberOfContinuousStates: fn(Inst, *mut usize) -> St;
    fmi3GetNumberOfEventIndicators: fn(Inst, *mut usize) -> St;
}

