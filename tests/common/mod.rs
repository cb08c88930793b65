//! Shared helpers of the integration tests: locating and unpacking the packaged FMUs, reading the
//! shipped modelDescription.xml, loading the raw C symbols with libloading, a recording logger and
//! a closed-loop (controller + actuator) co-simulation master.
//!
//! The tests exercise the *packaged* `.fmu` archives (what a user gets), not the rlib: they find
//! them in `<workspace>/target/fmu/` (or `$CLUTCH_FMU_DIR`), written by `cargo xtask package`.
#![allow(dead_code, non_snake_case, clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub const CONTROLLER: &str = "ClutchController";
pub const ACTUATOR: &str = "ClutchActuator";

// ---------------------------------------------------------------------------------------------
// Locating and unpacking

/// Candidate folders for the packaged FMUs: `$CLUTCH_FMU_DIR` alone if set; otherwise
/// `$CARGO_TARGET_DIR/fmu` (xtask writes there when that variable is set) and `<workspace>/target/fmu`.
fn fmu_dirs() -> Vec<PathBuf> {
    if let Some(d) = std::env::var_os("CLUTCH_FMU_DIR") {
        return vec![PathBuf::from(d)];
    }
    let mut v = Vec::new();
    if let Some(t) = std::env::var_os("CARGO_TARGET_DIR") {
        v.push(PathBuf::from(t).join("fmu"));
    }
    v.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join("fmu"));
    v
}

/// The path of `<id>.fmu`; panics (never skips) with what to do when it is missing.
pub fn fmu_path(id: &str) -> PathBuf {
    let dirs = fmu_dirs();
    for d in &dirs {
        let p = d.join(format!("{id}.fmu"));
        if p.is_file() {
            warn_if_stale(&p);
            return p;
        }
    }
    panic!(
        "{id}.fmu not found in {:?}: run `cargo xtask package` (or `cargo xtask package --no-validate`) \
         in the workspace first, or point CLUTCH_FMU_DIR at the folder holding the packaged FMUs",
        dirs
    );
}

/// The tests run against the packaged binaries: say so loudly if they are older than the sources.
fn warn_if_stale(fmu: &Path) {
    static WARNED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
    {
        let mut w = WARNED.lock().unwrap_or_else(|e| e.into_inner());
        if w.iter().any(|p| p == fmu) {
            return;
        }
        w.push(fmu.to_path_buf());
    }
    fn newest(dir: &Path, best: &mut Option<std::time::SystemTime>) {
        let Ok(rd) = std::fs::read_dir(dir) else { return };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                newest(&p, best);
            } else if let Ok(m) = e.metadata().and_then(|m| m.modified()) {
                if best.is_none_or(|b| m > b) {
                    *best = Some(m);
                }
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut best = None;
    for d in ["src", "control/src", "plant/src", "modelDescription", "fmus"] {
        newest(&root.join(d), &mut best);
    }
    let fmu_time = std::fs::metadata(fmu).and_then(|m| m.modified()).ok();
    if let (Some(src), Some(f)) = (best, fmu_time) {
        if src > f {
            eprintln!(
                "WARNING: {} is older than the sources; these tests check the packaged binary: \
                 run `cargo xtask package` to test the current code",
                fmu.display()
            );
        }
    }
}

/// An FMU unzipped into its own temporary folder, with its parsed modelDescription.xml.
pub struct Unpacked {
    pub id: String,
    pub dir: tempfile::TempDir,
    pub md: ModelDescription,
}

impl Unpacked {
    pub fn so_path(&self) -> PathBuf {
        self.dir.path().join("binaries").join("linux64").join(format!("{}.so", self.id))
    }
    /// The FMU's resources folder as a file URI (the folder need not exist; these FMUs have none).
    pub fn resource_uri(&self) -> String {
        format!("file://{}/resources", self.dir.path().display())
    }
}

pub fn unpack(id: &str) -> Unpacked {
    let path = fmu_path(id);
    let dir = tempfile::Builder::new().prefix(&format!("clutch-{id}-")).tempdir().expect("temp dir");
    let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut zip = zip::ZipArchive::new(file).unwrap_or_else(|e| panic!("{} is not a zip archive: {e}", path.display()));
    zip.extract(dir.path()).unwrap_or_else(|e| panic!("cannot unzip {}: {e}", path.display()));
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).expect("modelDescription.xml in the FMU");
    let md = ModelDescription::parse(&xml);
    assert_eq!(md.model_identifier, id, "modelIdentifier of {}", path.display());
    let u = Unpacked { id: id.to_string(), dir, md };
    assert!(u.so_path().is_file(), "{} has no binaries/linux64/{id}.so", path.display());
    u
}

// ---------------------------------------------------------------------------------------------
// modelDescription.xml

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Ty {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

#[derive(Clone, Debug)]
pub struct VarInfo {
    /// 1-based index in ModelVariables (what ModelStructure refers to).
    pub index: usize,
    pub name: String,
    pub vr: u32,
    pub ty: Ty,
    pub causality: String,
    pub variability: String,
    pub initial: Option<String>,
    pub start: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// The index of the state this variable is the derivative of.
    pub derivative: Option<usize>,
}

#[derive(Clone, Debug, Default)]
pub struct ModelDescription {
    pub guid: String,
    pub model_identifier: String,
    pub fmi_version: String,
    pub cs_attrs: Vec<(String, String)>,
    pub log_categories: Vec<String>,
    pub vars: Vec<VarInfo>,
    /// ModelStructure/Outputs and InitialUnknowns: (index, dependencies attribute if present)
    pub outputs: Vec<(usize, Option<String>)>,
    pub initial_unknowns: Vec<(usize, Option<String>)>,
    pub derivatives: usize,
    /// The ModelExchange element's modelIdentifier (the actuator offers Model Exchange).
    pub model_exchange: Option<String>,
}

impl ModelDescription {
    pub fn parse(xml: &str) -> ModelDescription {
        use quick_xml::events::Event;
        let mut md = ModelDescription::default();
        let mut r = quick_xml::Reader::from_str(xml);
        let mut section = String::new();
        let mut pending: Option<Vec<(String, String)>> = None;
        loop {
            let ev = r.read_event().expect("modelDescription.xml is well-formed XML");
            let (e, empty) = match &ev {
                Event::Start(e) => (e.clone(), false),
                Event::Empty(e) => (e.clone(), true),
                Event::End(e) => {
                    let n = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                    if n == "ScalarVariable" {
                        assert!(pending.is_none(), "ScalarVariable without a type element");
                    }
                    if ["Outputs", "InitialUnknowns", "Derivatives", "ModelVariables", "LogCategories"].contains(&n.as_str()) {
                        section.clear();
                    }
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
            let attrs: Vec<(String, String)> = e
                .attributes()
                .map(|a| {
                    let a = a.expect("attribute");
                    (
                        String::from_utf8_lossy(a.key.as_ref()).into_owned(),
                        a.unescape_value().expect("attribute value").into_owned(),
                    )
                })
                .collect();
            let get = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
            match name.as_str() {
                "fmiModelDescription" => {
                    md.guid = get("guid").expect("guid");
                    md.fmi_version = get("fmiVersion").unwrap_or_default();
                }
                "CoSimulation" => {
                    md.model_identifier = get("modelIdentifier").expect("modelIdentifier");
                    md.cs_attrs = attrs.clone();
                }
                "ModelExchange" => md.model_exchange = Some(get("modelIdentifier").expect("modelIdentifier")),
                "LogCategories" | "Outputs" | "InitialUnknowns" | "Derivatives" | "ModelVariables" if !empty => {
                    section = name.clone()
                }
                "Category" if section == "LogCategories" => md.log_categories.push(get("name").expect("name")),
                "ScalarVariable" => pending = Some(attrs.clone()),
                "Real" | "Integer" | "Boolean" | "String" | "Enumeration" if pending.is_some() => {
                    let sv = pending.take().unwrap();
                    let sget = |k: &str| sv.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
                    let ty = match name.as_str() {
                        "Real" => Ty::Real,
                        "Integer" => Ty::Integer,
                        "Boolean" => Ty::Boolean,
                        "String" => Ty::String,
                        _ => Ty::Enumeration,
                    };
                    md.vars.push(VarInfo {
                        index: md.vars.len() + 1,
                        name: sget("name").expect("name"),
                        vr: sget("valueReference").expect("valueReference").parse().expect("vr is an integer"),
                        ty,
                        causality: sget("causality").unwrap_or_else(|| "local".into()),
                        variability: sget("variability").unwrap_or_else(|| "continuous".into()),
                        initial: sget("initial"),
                        start: get("start"),
                        min: get("min").map(|v| v.parse().expect("min")),
                        max: get("max").map(|v| v.parse().expect("max")),
                        derivative: get("derivative").map(|v| v.parse().expect("derivative")),
                    });
                }
                "Unknown" => {
                    let idx: usize = get("index").expect("index").parse().expect("index");
                    let deps = get("dependencies");
                    match section.as_str() {
                        "Outputs" => md.outputs.push((idx, deps)),
                        "InitialUnknowns" => md.initial_unknowns.push((idx, deps)),
                        "Derivatives" => md.derivatives += 1,
                        s => panic!("Unknown element outside a ModelStructure list ({s:?})"),
                    }
                }
                _ => {}
            }
        }
        md
    }

    pub fn var(&self, name: &str) -> &VarInfo {
        self.vars.iter().find(|v| v.name == name).unwrap_or_else(|| panic!("{} has no variable {name}", self.model_identifier))
    }
    pub fn vr(&self, name: &str) -> u32 {
        self.var(name).vr
    }
    pub fn outputs_of(&self, ty: Ty) -> Vec<u32> {
        self.vars.iter().filter(|v| v.ty == ty && v.causality == "output").map(|v| v.vr).collect()
    }
    pub fn cs_flag(&self, k: &str) -> bool {
        self.cs_attrs.iter().any(|(a, v)| a == k && v == "true")
    }
}

// ---------------------------------------------------------------------------------------------
// The FMI 3.0 archives through the `fmi` crate's importer: fmi-schema 0.8 refuses two things of
// the FMI 3.0 schema our descriptions use (see tests/fmi3_importer.rs).

/// The 3.0 archive of `id` as the importer reads it: as packaged if it can, else a copy with
/// the BaseUnit exponent attribute K lowered (and nothing else changed).
pub fn import3(id: &str, dir: &std::path::Path) -> fmi::fmi3::import::Fmi3Import {
    use std::io::{Read, Write};
    let path = fmu_path(&format!("fmi3/{id}"));
    let err = match fmi::import::from_path::<fmi::fmi3::import::Fmi3Import>(&path) {
        Ok(imp) => return imp,
        Err(e) => format!("{e:?}"),
    };
    let known = [("BaseUnit", "K"), ("FmiFloat64", "unit")];
    assert!(known.iter().any(|(e, a)| err.contains(&format!("UnknownField {{ name: \"{e}\", field: \"{a}\" }}"))), "{id}: {err}");
    let mut zin = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
    let copy = dir.join(format!("{id}.fmu"));
    let mut zout = zip::ZipWriter::new(std::fs::File::create(&copy).unwrap());
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let name = f.name().to_string();
        let mut data = vec![];
        f.read_to_end(&mut data).unwrap();
        if name == "modelDescription.xml" {
            let xml = String::from_utf8(data).unwrap().replace(" K=\"", " k=\"");
            data = drop_float64_units(&xml).into_bytes();
        }
        zout.start_file(name, zip::write::SimpleFileOptions::default()).unwrap();
        zout.write_all(&data).unwrap();
    }
    zout.finish().unwrap();
    fmi::import::from_path::<fmi::fmi3::import::Fmi3Import>(&copy).unwrap_or_else(|e| panic!("{id}: {e:?}"))
}

/// `xml` without the unit attributes of its Float64 elements.
pub fn drop_float64_units(xml: &str) -> String {
    xml.lines()
        .map(|l| {
            if !l.trim_start().starts_with("<Float64 ") {
                return l.to_string();
            }
            let Some(at) = l.find(" unit=\"") else { return l.to_string() };
            let end = at + 7 + l[at + 7..].find('"').unwrap() + 1;
            format!("{}{}", &l[..at], &l[end..])
        })
        .collect::<Vec<_>>()
        .join("\n")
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

macro_rules! api {
    ($($name:ident : fn($($arg:ty),*) $(-> $ret:ty)?;)*) => {
        /// Every fmi2* function of one loaded library, copied out as plain function pointers.
        pub struct Api {
            pub lib: Option<libloading::Library>,
            pub path: PathBuf,
            $(pub $name: unsafe extern "C" fn($($arg),*) $(-> $ret)?,)*
        }
        impl Api {
            pub fn load(path: &Path) -> Api {
                unsafe {
                    let lib = libloading::Library::new(path).unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
                    $(
                        let $name = *lib
                            .get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>(concat!(stringify!($name), "\0").as_bytes())
                            .unwrap_or_else(|e| panic!("{} does not export {}: {e}", path.display(), stringify!($name)));
                    )*
                    Api { lib: Some(lib), path: path.to_path_buf(), $($name,)* }
                }
            }
        }
    };
}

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

/// An unpacked FMU with its library loaded.
pub struct Loaded {
    pub fmu: Unpacked,
    pub api: Api,
}

impl Loaded {
    pub fn new(id: &str) -> Loaded {
        let fmu = unpack(id);
        let api = Api::load(&fmu.so_path());
        Loaded { fmu, api }
    }
    pub fn md(&self) -> &ModelDescription {
        &self.fmu.md
    }
    /// A new instance with the right GUID, logging on (all categories).
    pub fn inst(&self, name: &str) -> Inst<'_> {
        Inst::new(&self.api, &self.fmu.md, name)
    }
}

/// The result of one raw fmi2Instantiate call, with the callback struct and sink kept alive.
pub struct RawInstantiate {
    pub c: Comp,
    pub sink: Box<Sink>,
    pub callbacks: Box<Callbacks>,
}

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
    pub fn new(api: &'a Api, md: &ModelDescription, name: &str) -> Inst<'a> {
        let cname = CString::new(name).unwrap();
        let guid = CString::new(md.guid.as_str()).unwrap();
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
// The closed loop (same wiring and Gauss-Seidel order as tests/python/cosim.py)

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
    pub fn new(c: &'a Loaded, p: &'a Loaded, name: &str, x_start: f64, ref0: f64) -> Pair<'a> {
        let pair = Pair::instantiate(c, p, name);
        pair.init(x_start, ref0);
        pair
    }

    /// Instantiated only (state Instantiated).
    pub fn instantiate(c: &'a Loaded, p: &'a Loaded, name: &str) -> Pair<'a> {
        let w = Wiring::new(c.md(), p.md());
        let outs = |md: &ModelDescription| (md.outputs_of(Ty::Real), md.outputs_of(Ty::Integer), md.outputs_of(Ty::Boolean));
        Pair {
            ctrl: c.inst(&format!("{name}.controller")),
            plant: p.inst(&format!("{name}.actuator")),
            w,
            c_out: outs(c.md()),
            p_out: outs(p.md()),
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
        let (c, p, w) = (&self.ctrl, &self.plant, &self.w);
        let t = i as f64 * h;
        let y = p.reals(&[w.p_pos, w.p_pres]);
        c.must("set inputs", c.set_real(&[w.c_pos, w.c_pres, w.c_ref], &[y[0], y[1], pos_ref]));
        c.must("controller doStep", c.do_step(t, h));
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

/// A small deterministic PRNG (xorshift64*), so the garbage tests are reproducible.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// CRC-32 (IEEE, as crc32fast computes it): to forge envelopes with a valid checksum around a
/// corrupted payload, so the tests reach the payload's own validation.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// Recomputes the trailing CRC of a serialized state after a test changed its bytes.
pub fn fix_crc(bytes: &mut [u8]) {
    let n = bytes.len();
    let crc = crc32(&bytes[..n - 4]);
    bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

/// Position (in bytes) of the payload inside a serialized state: magic 8, version 2, GUID length 2,
/// GUID, payload length 4 (see src/state_bytes.rs).
pub fn payload_offset(bytes: &[u8]) -> usize {
    let guid_len = u16::from_le_bytes([bytes[10], bytes[11]]) as usize;
    12 + guid_len + 4
}
