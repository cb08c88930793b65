//! A minimal FMI 2.0 Co-Simulation host for the ClutchController + ClutchActuator pair.
//!
//! `cosim-host <controller-dir> <actuator-dir> [--load-error E] [--t-end T] [--step H]`
//!
//! Each directory is an extracted FMU (`modelDescription.xml`, `binaries/<platform>/<id>.<ext>`);
//! the binary of the platform this host was built for is loaded (`linux64/*.so` or `win64/*.dll`),
//! so the same source, built natively and for `x86_64-pc-windows-gnu` (run under Wine), drives
//! either binary. The GUID, the modelIdentifier and every value reference come from the XML, by
//! variable name; nothing is hard-coded but the names.
//!
//! The closed loop is the one of `python/clutchsim/master.py` (Gauss-Seidel: the controller reads the
//! plant outputs at t and `position_ref(t)` of the clutch sequence (`clutch_plant::sequence`) and steps first, then the plant
//! receives the valve commands and steps). Every communication point prints one line on stdout:
//! the step index, every Real as the hex bit pattern of the f64, the Integers and the Booleans, so
//! two traces are equal exactly when the runs are equal to the last bit. FMU log messages go to
//! stderr.

use clutch_plant::sequence::reference;
use libloading::Library;
use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[cfg(all(target_os = "windows", target_pointer_width = "64"))]
const PLATFORM: (&str, &str) = ("win64", "dll");
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
const PLATFORM: (&str, &str) = ("linux64", "so");
#[cfg(all(target_os = "macos", target_pointer_width = "64"))]
const PLATFORM: (&str, &str) = ("darwin64", "dylib");

/// The plant outputs recorded, as in clutchsim.master.PLANT_SIGNALS.
const PLANT_REALS: &[&str] = &["position", "velocity", "pressure", "x3", "mass_flow", "position_true", "pressure_true"];
/// The controller outputs recorded, as in clutchsim.master.
const CONTROLLER_REALS: &[&str] = &["flow_cmd", "V1", "V2", "velocity_est", "x3_est", "eps"];
const CONTROLLER_INTS: &[&str] = &["mode", "switch_count", "fault_code"];
const CONTROLLER_BOOLS: &[&str] = &["valve_supply", "valve_exhaust", "fault"];
/// The paper's appendix clutch load (eq. 17), scaled by 1 + load error in the plant only.
const NOMINAL_LOAD: &[(&str, f64)] = &[("Kl", 4000.0), ("Ll", 500.0), ("Ml", 20000.0)];

type Component = *mut c_void;
type Status = c_int;
type Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

#[repr(C)]
struct CallbackFunctions {
    logger: Option<Logger>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    component_environment: *mut c_void,
}

extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

/// The host's logger. A C-variadic function cannot be defined in stable Rust, so this one takes
/// the first variadic argument as a sixth fixed parameter and is transmuted to the variadic type:
/// our FMUs always call `logger(env, name, status, category, "%s", text)`, and on x86_64 SysV and
/// Win64 alike a variadic caller passes that pointer where a fixed sixth parameter is read.
unsafe extern "C" fn logger(
    _env: *mut c_void,
    name: *const c_char,
    status: Status,
    category: *const c_char,
    fmt: *const c_char,
    arg: *const c_char,
) {
    let s = |p: *const c_char| if p.is_null() { String::new() } else { CStr::from_ptr(p).to_string_lossy().into_owned() };
    let fmt = s(fmt);
    let text = if fmt == "%s" { s(arg) } else { fmt };
    eprintln!("[{}] {} ({}): {}", s(name), status_name(status), s(category), text);
}

fn status_name(s: Status) -> &'static str {
    ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"].get(s as usize).copied().unwrap_or("?")
}

type Res<T = ()> = Result<T, String>;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Ty {
    Real,
    Integer,
    Boolean,
    Other,
}

/// What the host needs from a modelDescription.xml.
struct Description {
    guid: String,
    model_identifier: String,
    vars: HashMap<String, (c_uint, Ty)>,
}

fn read_description(dir: &Path) -> Res<Description> {
    use model_description::Type;
    let path = dir.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let md = model_description::ModelDescription::parse(&xml).map_err(|e| format!("{}: {e}", path.display()))?;
    let guid = md.guid.clone().ok_or(format!("{}: no guid", path.display()))?;
    let cs = md.co_simulation.as_ref().ok_or(format!("{}: not a Co-Simulation FMU", path.display()))?;
    let vars = md
        .variables
        .iter()
        .map(|v| {
            let ty = match v.ty {
                Type::Real => Ty::Real,
                Type::Integer | Type::Enumeration => Ty::Integer,
                Type::Boolean => Ty::Boolean,
                Type::String => Ty::Other,
            };
            (v.name.clone(), (v.value_reference, ty))
        })
        .collect();
    Ok(Description { guid, model_identifier: cs.model_identifier.clone(), vars })
}

/// The FMI 2.0 functions the host calls, resolved by name.
struct Api {
    instantiate: unsafe extern "C" fn(*const c_char, c_int, *const c_char, *const c_char, *const CallbackFunctions, c_int, c_int) -> Component,
    free_instance: unsafe extern "C" fn(Component),
    setup_experiment: unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status,
    enter_initialization_mode: unsafe extern "C" fn(Component) -> Status,
    exit_initialization_mode: unsafe extern "C" fn(Component) -> Status,
    terminate: unsafe extern "C" fn(Component) -> Status,
    get_real: unsafe extern "C" fn(Component, *const c_uint, usize, *mut f64) -> Status,
    get_integer: unsafe extern "C" fn(Component, *const c_uint, usize, *mut c_int) -> Status,
    get_boolean: unsafe extern "C" fn(Component, *const c_uint, usize, *mut c_int) -> Status,
    set_real: unsafe extern "C" fn(Component, *const c_uint, usize, *const f64) -> Status,
    set_boolean: unsafe extern "C" fn(Component, *const c_uint, usize, *const c_int) -> Status,
    do_step: unsafe extern "C" fn(Component, f64, f64, c_int) -> Status,
}

/// One loaded and instantiated FMU.
struct Fmu {
    md: Description,
    api: Api,
    c: Component,
    _callbacks: Box<CallbackFunctions>,
    _lib: Library, // last: dropped after the instance is freed
}

fn file_uri(dir: &Path) -> String {
    let s = dir.to_string_lossy().replace('\\', "/");
    if s.starts_with('/') {
        format!("file://{s}")
    } else {
        format!("file:///{s}") // C:/...
    }
}

impl Fmu {
    fn load(dir: &Path, instance_name: &str) -> Res<Fmu> {
        let md = read_description(dir)?;
        let (platform, ext) = PLATFORM;
        let lib_path: PathBuf = dir.join("binaries").join(platform).join(format!("{}.{ext}", md.model_identifier));
        let lib = unsafe { Library::new(&lib_path) }.map_err(|e| format!("cannot load {}: {e}", lib_path.display()))?;
        macro_rules! sym {
            ($name:literal) => {
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }.map_err(|e| format!("{}: {}: {e}", lib_path.display(), $name))?
            };
        }
        let api = Api {
            instantiate: sym!("fmi2Instantiate"),
            free_instance: sym!("fmi2FreeInstance"),
            setup_experiment: sym!("fmi2SetupExperiment"),
            enter_initialization_mode: sym!("fmi2EnterInitializationMode"),
            exit_initialization_mode: sym!("fmi2ExitInitializationMode"),
            terminate: sym!("fmi2Terminate"),
            get_real: sym!("fmi2GetReal"),
            get_integer: sym!("fmi2GetInteger"),
            get_boolean: sym!("fmi2GetBoolean"),
            set_real: sym!("fmi2SetReal"),
            set_boolean: sym!("fmi2SetBoolean"),
            do_step: sym!("fmi2DoStep"),
        };
        let callbacks = Box::new(CallbackFunctions {
            // SAFETY: see `logger`; same argument registers/slots for the calls our FMUs make.
            logger: Some(unsafe { std::mem::transmute::<unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, *const c_char), Logger>(logger) }),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        });
        let name = CString::new(instance_name).unwrap();
        let guid = CString::new(md.guid.as_str()).map_err(|e| e.to_string())?;
        let resources = CString::new(file_uri(&dir.join("resources"))).map_err(|e| e.to_string())?;
        const CO_SIMULATION: c_int = 1;
        let c = unsafe { (api.instantiate)(name.as_ptr(), CO_SIMULATION, guid.as_ptr(), resources.as_ptr(), &*callbacks, 0, 0) };
        if c.is_null() {
            return Err(format!("fmi2Instantiate of {} returned NULL", lib_path.display()));
        }
        Ok(Fmu { md, api, c, _callbacks: callbacks, _lib: lib })
    }

    fn vr(&self, name: &str, ty: Ty) -> Res<c_uint> {
        match self.md.vars.get(name) {
            Some(&(vr, t)) if t == ty => Ok(vr),
            Some(&(_, t)) => Err(format!("{}: {name} is {t:?}, not {ty:?}", self.md.model_identifier)),
            None => Err(format!("{}: no variable {name}", self.md.model_identifier)),
        }
    }

    fn check(&self, what: &str, s: Status) -> Res {
        match s {
            0 => Ok(()),
            1 => {
                eprintln!("{}: {what} returned Warning", self.md.model_identifier);
                Ok(())
            }
            _ => Err(format!("{}: {what} returned {}", self.md.model_identifier, status_name(s))),
        }
    }

    fn vrs(&self, names: &[&str], ty: Ty) -> Res<Vec<c_uint>> {
        names.iter().map(|n| self.vr(n, ty)).collect()
    }

    fn real(&self, vrs: &[c_uint]) -> Res<Vec<f64>> {
        let mut v = vec![0.0; vrs.len()];
        self.check("fmi2GetReal", unsafe { (self.api.get_real)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) })?;
        Ok(v)
    }

    fn integer(&self, vrs: &[c_uint]) -> Res<Vec<c_int>> {
        let mut v = vec![0; vrs.len()];
        self.check("fmi2GetInteger", unsafe { (self.api.get_integer)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) })?;
        Ok(v)
    }

    fn boolean(&self, vrs: &[c_uint]) -> Res<Vec<c_int>> {
        let mut v = vec![0; vrs.len()];
        self.check("fmi2GetBoolean", unsafe { (self.api.get_boolean)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) })?;
        Ok(v)
    }

    fn set_real(&self, vrs: &[c_uint], v: &[f64]) -> Res {
        self.check("fmi2SetReal", unsafe { (self.api.set_real)(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) })
    }

    fn set_boolean(&self, vrs: &[c_uint], v: &[c_int]) -> Res {
        self.check("fmi2SetBoolean", unsafe { (self.api.set_boolean)(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) })
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe {
            (self.api.terminate)(self.c);
            (self.api.free_instance)(self.c);
        }
    }
}

struct Options {
    controller: PathBuf,
    actuator: PathBuf,
    load_error: f64,
    t_end: f64,
    h: f64,
}

fn parse_args() -> Res<Options> {
    let usage = "usage: cosim-host <controller-fmu-dir> <actuator-fmu-dir> [--load-error E] [--t-end T] [--step H]";
    let mut dirs = vec![];
    let (mut load_error, mut t_end, mut h) = (0.0, 3.0, 1e-3);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut num = |what: &str| -> Res<f64> {
            args.next().and_then(|v| v.parse().ok()).ok_or(format!("{what} needs a number\n{usage}"))
        };
        match a.as_str() {
            "--load-error" => load_error = num("--load-error")?,
            "--t-end" => t_end = num("--t-end")?,
            "--step" => h = num("--step")?,
            "-h" | "--help" => return Err(usage.into()),
            s if s.starts_with("--") => return Err(format!("unknown option {s}\n{usage}")),
            _ => dirs.push(PathBuf::from(a)),
        }
    }
    let [controller, actuator]: [PathBuf; 2] = dirs.try_into().map_err(|_| usage.to_string())?;
    Ok(Options { controller, actuator, load_error, t_end, h })
}

fn run(o: &Options) -> Res {
    let ctrl = Fmu::load(&o.controller, "controller")?;
    let act = Fmu::load(&o.actuator, "actuator")?;
    let n = (o.t_end / o.h).round() as usize;
    let h = o.h;

    let plant_out = act.vrs(PLANT_REALS, Ty::Real)?;
    let pos_pres = act.vrs(&["position", "pressure"], Ty::Real)?;
    let valves_in = act.vrs(&["valve_supply", "valve_exhaust"], Ty::Boolean)?;
    let ctrl_in = ctrl.vrs(&["position", "pressure", "position_ref"], Ty::Real)?;
    let ctrl_reals = ctrl.vrs(CONTROLLER_REALS, Ty::Real)?;
    let ctrl_ints = ctrl.vrs(CONTROLLER_INTS, Ty::Integer)?;
    let ctrl_bools = ctrl.vrs(CONTROLLER_BOOLS, Ty::Boolean)?;
    let valves_out = ctrl.vrs(&["valve_supply", "valve_exhaust"], Ty::Boolean)?;

    for f in [&ctrl, &act] {
        f.check("fmi2SetupExperiment", unsafe { (f.api.setup_experiment)(f.c, 0, 0.0, 0.0, 1, n as f64 * h) })?;
    }
    // plant parameters: the start position is the reference at t = 0, the load scaled by 1 + e
    let mut names = vec!["position_start"];
    let mut values = vec![reference(0.0)];
    if o.load_error != 0.0 {
        for &(k, v) in NOMINAL_LOAD {
            names.push(k);
            values.push(v * (1.0 + o.load_error));
        }
    }
    act.set_real(&act.vrs(&names, Ty::Real)?, &values)?;
    for f in [&act, &ctrl] {
        f.check("fmi2EnterInitializationMode", unsafe { (f.api.enter_initialization_mode)(f.c) })?;
    }
    let pp = act.real(&pos_pres)?;
    ctrl.set_real(&ctrl_in, &[pp[0], pp[1], reference(0.0)])?;
    for f in [&act, &ctrl] {
        f.check("fmi2ExitInitializationMode", unsafe { (f.api.exit_initialization_mode)(f.c) })?;
    }

    // the header names the columns, nothing else (the Reals are hex bit patterns of the f64)
    println!(
        "# step {} | {} | {} | {}",
        PLANT_REALS.join(" "),
        CONTROLLER_REALS.join(" "),
        CONTROLLER_INTS.join(" "),
        CONTROLLER_BOOLS.join(" ")
    );
    let mut out = String::new();
    let mut last_ctrl = String::new();
    let mut record = |i: usize, ctrl_part: Option<String>| -> Res {
        out.clear();
        write!(out, "{i:5}").unwrap();
        for v in act.real(&plant_out)? {
            write!(out, " {:016x}", v.to_bits()).unwrap();
        }
        // the last row repeats the previous command, as clutchsim.master does
        let c = match ctrl_part {
            Some(c) => c,
            None => last_ctrl.clone(),
        };
        println!("{out} |{c}");
        last_ctrl = c;
        Ok(())
    };
    let ctrl_part = || -> Res<String> {
        let mut s = String::new();
        for v in ctrl.real(&ctrl_reals)? {
            write!(s, " {:016x}", v.to_bits()).unwrap();
        }
        s.push_str(" |");
        for v in ctrl.integer(&ctrl_ints)? {
            write!(s, " {v}").unwrap();
        }
        s.push_str(" |");
        for v in ctrl.boolean(&ctrl_bools)? {
            write!(s, " {}", v != 0).unwrap();
        }
        Ok(s)
    };

    let mut t = 0.0;
    for i in 0..n {
        let pp = act.real(&pos_pres)?;
        ctrl.set_real(&ctrl_in, &[pp[0], pp[1], reference(i as f64 * h)])?;
        ctrl.check("fmi2DoStep", unsafe { (ctrl.api.do_step)(ctrl.c, t, h, 1) })?;
        record(i, Some(ctrl_part()?))?;
        let valves = ctrl.boolean(&valves_out)?;
        act.set_boolean(&valves_in, &valves)?;
        act.check("fmi2DoStep", unsafe { (act.api.do_step)(act.c, t, h, 1) })?;
        t = (i + 1) as f64 * h;
    }
    record(n, None)?;
    Ok(())
}

fn main() {
    let result = parse_args().and_then(|o| run(&o));
    if let Err(e) = result {
        eprintln!("cosim-host: {e}");
        std::process::exit(1);
    }
}
