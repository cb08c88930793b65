//! Reads `modelDescription/*.xml` (the single source of truth for each FMU's variables), checks it
//! against the FMI 2.0 rules we rely on, derives the GUID from its content and generates:
//! - `$OUT_DIR/<modelIdentifier>.xml`: the shipped modelDescription.xml (GUID and version filled in);
//! - `$OUT_DIR/<modelIdentifier>.fmi3.xml`: the FMI 3.0 one, derived from the same text
//!   (build/fmi3_xml.rs), its instantiationToken derived from its own text as the GUID is;
//! - `$OUT_DIR/variables.rs`: per FMU, one enum per type (`Real`, `Integer`, `Boolean`) naming every
//!   variable, one enum of the settable ones (`RealIn`, ...), value-reference lookup, metadata and
//!   start values. The bindings in `src/models/` match exhaustively on these enums, so a variable in
//!   the XML without a binding, or a binding for a variable the XML lacks, fails to compile.

#[path = "build/fmi3_xml.rs"]
mod fmi3_xml;

use model_description::{ModelDescription, Type, Unknown, Variable};
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Fixed namespace for the name-based (v5) GUIDs: the GUID is a pure function of the XML text.
const GUID_NAMESPACE: uuid::Uuid = uuid::Uuid::from_u128(0x6c1f_2b9e_8f3a_4c57_9d0e_5a4b_3c2d_1e0f);
const MODELS: &[(&str, &str)] = &[("controller", "ClutchController"), ("actuator", "ClutchActuator")];

/// The build reads the one reader's typed view (tools/model-description) directly; the event
/// indicators, which FMI 2.0 has no element for, come from the source's own annotation (read as
/// the FMI 3.0 derivation reads it).
fn event_indicators(path: &Path, md: &ModelDescription) -> Vec<String> {
    fmi3_xml::event_indicators(&md.root).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The checks that keep the description honest (fmpy's validator runs on the archive as well).
fn check(path: &Path, d: &ModelDescription, event_indicators: &[String], identifier: &str) {
    let fail = |msg: String| -> ! { panic!("{}: {msg}", path.display()) };
    let cs_identifier = d.co_simulation.as_ref().map_or("", |i| i.model_identifier.as_str());
    if cs_identifier != identifier {
        fail(format!("modelIdentifier {cs_identifier} != {identifier}"));
    }
    if d.default_experiment.is_none() {
        fail("DefaultExperiment missing".into());
    }
    let mut names = BTreeSet::new();
    let mut vrs = BTreeSet::new();
    for v in &d.variables {
        if !names.insert(v.name.clone()) {
            fail(format!("duplicate variable name {}", v.name));
        }
        if !vrs.insert((v.ty.name(), v.value_reference)) {
            fail(format!("duplicate {} value reference {} ({})", v.ty.name(), v.value_reference, v.name));
        }
        if !matches!(v.ty, Type::Real | Type::Integer | Type::Boolean) {
            fail(format!("{}: type {} is not supported by the FMI layer", v.name, v.ty.name()));
        }
        if v.description.trim().is_empty() {
            fail(format!("{} has no description", v.name));
        }
        if v.ty == Type::Real {
            match v.unit() {
                None => fail(format!("Real variable {} has no unit", v.name)),
                Some(u) if !d.units.iter().any(|known| known == u) => {
                    fail(format!("{}: unit {u} is not in UnitDefinitions", v.name))
                }
                _ => {}
            }
        }
        if v.ty != Type::Real && v.variability == "continuous" {
            fail(format!("{}: only Real variables may be continuous", v.name));
        }
        match v.causality.as_str() {
            "input" | "parameter" => {
                if v.start().is_none() {
                    fail(format!("{} ({}) needs a start value", v.name, v.causality));
                }
                if v.causality == "parameter" && v.initial.as_deref().unwrap_or("exact") != "exact" {
                    fail(format!("parameter {} must have initial=\"exact\"", v.name));
                }
            }
            "output" | "local" => {
                if v.start().is_some() && v.initial.as_deref() == Some("calculated") {
                    fail(format!("calculated {} {} must not have a start value", v.causality, v.name));
                }
            }
            other => fail(format!("{}: causality {other} is not supported by the FMI layer", v.name)),
        }
    }
    // Model Exchange: the same binary; Derivatives lists exactly the variables with a derivative
    // attribute, each the derivative of a continuous Real; the event indicators are local
    // continuous Reals, as many as numberOfEventIndicators says.
    if let Some(me) = &d.model_exchange {
        if me.model_identifier != identifier {
            fail(format!("ModelExchange modelIdentifier {} != {identifier}", me.model_identifier));
        }
    } else if !d.derivatives.is_empty() || d.number_of_event_indicators > 0 {
        fail("Derivatives or event indicators without a ModelExchange element".into());
    }
    let with_derivative: Vec<usize> = d.variables.iter().filter(|v| v.derivative.is_some()).map(|v| v.index).collect();
    let mut listed: Vec<usize> = d.derivatives.iter().map(|u| u.index).collect();
    listed.sort_unstable();
    if listed != with_derivative {
        fail(format!("ModelStructure/Derivatives {listed:?} must list the variables with a derivative attribute {with_derivative:?}"));
    }
    let states: BTreeSet<usize> = d.variables.iter().filter_map(|v| v.derivative).collect();
    for &s in &states {
        match d.variables.get(s.wrapping_sub(1)) {
            Some(v) if v.ty == Type::Real && v.variability == "continuous" => {}
            _ => fail(format!("derivative of variable {s}, which is no continuous Real")),
        }
    }
    if event_indicators.len() != d.number_of_event_indicators {
        fail(format!(
            "numberOfEventIndicators = {} but {} EventIndicator names are listed",
            d.number_of_event_indicators,
            event_indicators.len()
        ));
    }
    for name in event_indicators {
        match d.variable(name) {
            Some(v) if v.ty == Type::Real && v.causality == "local" && v.variability == "continuous" => {}
            _ => fail(format!("event indicator {name} must be a local continuous Real variable")),
        }
    }
    // ModelStructure: Outputs lists exactly the outputs, in index order; InitialUnknowns the outputs
    // whose initial is approx or calculated, and the states and derivatives that are calculated
    // (FMI 2.0, section 2.2.8; no calculated parameters here).
    let indices = |l: &[Unknown]| l.iter().map(|u| u.index).collect::<Vec<usize>>();
    let output_indices: Vec<usize> = d.variables.iter().filter(|v| v.causality == "output").map(|v| v.index).collect();
    let listed = indices(&d.outputs);
    if listed != output_indices {
        fail(format!("ModelStructure/Outputs {listed:?} must list the outputs {output_indices:?} in order"));
    }
    let initial_expected: Vec<usize> = d
        .variables
        .iter()
        .filter(|v| {
            let calculated = v.initial.as_deref().unwrap_or("calculated") != "exact";
            let state_or_derivative = v.derivative.is_some() || states.contains(&v.index);
            calculated && (v.causality == "output" || state_or_derivative)
        })
        .map(|v| v.index)
        .collect();
    let initial_unknowns = indices(&d.initial_unknowns);
    if initial_unknowns != initial_expected {
        fail(format!("ModelStructure/InitialUnknowns {initial_unknowns:?} must be {initial_expected:?}"));
    }
    let inputs: BTreeSet<usize> = d.variables.iter().filter(|v| v.causality == "input").map(|v| v.index).collect();
    // The knowns an output or a derivative may depend on: inputs, and in Model Exchange states.
    for u in d.outputs.iter().chain(&d.derivatives) {
        for dep in u.dependencies.as_deref().unwrap_or("").split_whitespace() {
            let index = u.index;
            let dep: usize = dep.parse().unwrap_or_else(|_| fail(format!("unknown {index}: bad dependency {dep}")));
            if !inputs.contains(&dep) && !states.contains(&dep) {
                fail(format!("unknown {index} depends on {dep}, which is neither an input nor a state"));
            }
        }
    }
    for required in ["logStatusError", "logStatusFatal"] {
        if !d.log_categories.iter().any(|c| c == required) {
            fail(format!("LogCategories must declare {required}"));
        }
    }
}

fn rust_f64(v: f64) -> String {
    format!("{v:?}_f64")
}

fn opt_f64(v: Option<f64>) -> String {
    match v {
        Some(v) => format!("Some({})", rust_f64(v)),
        None => "None".into(),
    }
}

fn generate(module: &str, guid: &str, token: &str, d: &ModelDescription, event_indicators: &[String], out: &mut String) {
    let ident = d.model_identifier();
    writeln!(out, "/// Generated from modelDescription/{ident}.xml by build.rs.").unwrap();
    writeln!(out, "pub mod {module} {{").unwrap();
    writeln!(out, "    #![allow(non_camel_case_types, clippy::all)]").unwrap();
    writeln!(out, "    use crate::vars::{{Causality, Var, VarMeta, Variability}};").unwrap();
    writeln!(out, "    pub const MODEL_IDENTIFIER: &str = {ident:?};").unwrap();
    writeln!(out, "    pub const GUID: &str = {guid:?};").unwrap();
    writeln!(
        out,
        "    pub const MODEL_DESCRIPTION: &str = include_str!(concat!(env!(\"OUT_DIR\"), \"/{ident}.xml\"));"
    )
    .unwrap();
    writeln!(out, "    pub const INSTANTIATION_TOKEN: &str = {token:?};").unwrap();
    writeln!(
        out,
        "    pub const MODEL_DESCRIPTION_FMI3: &str = include_str!(concat!(env!(\"OUT_DIR\"), \"/{ident}.fmi3.xml\"));"
    )
    .unwrap();
    writeln!(out, "    pub const LOG_CATEGORIES: &[&str] = &{:?};", d.log_categories).unwrap();
    for (t, rust_ty) in [(Type::Real, "f64"), (Type::Integer, "i32"), (Type::Boolean, "bool")] {
        let ty = t.name();
        let in_name = format!("{ty}In");
        let vars: Vec<&Variable> = d.variables.iter().filter(|v| v.ty == t).collect();
        let settable: Vec<&Variable> =
            vars.iter().copied().filter(|v| v.causality == "input" || v.causality == "parameter").collect();
        writeln!(out, "    /// Every {ty} variable of {ident}, named as in the XML.").unwrap();
        writeln!(out, "    #[derive(Clone, Copy, Debug, PartialEq, Eq)]").unwrap();
        writeln!(out, "    pub enum {ty} {{").unwrap();
        for v in &vars {
            writeln!(out, "        /// {}", v.description).unwrap();
            writeln!(out, "        {},", v.name).unwrap();
        }
        writeln!(out, "    }}").unwrap();
        writeln!(out, "    /// The {ty} variables a caller may set (inputs and parameters).").unwrap();
        writeln!(out, "    #[derive(Clone, Copy, Debug, PartialEq, Eq)]").unwrap();
        writeln!(out, "    pub enum {in_name} {{").unwrap();
        for v in &settable {
            writeln!(out, "        {},", v.name).unwrap();
        }
        writeln!(out, "    }}").unwrap();
        let out_name = format!("{ty}Out");
        writeln!(out, "    /// The {ty} outputs and local variables (computed, not settable).").unwrap();
        writeln!(out, "    #[derive(Clone, Copy, Debug, PartialEq, Eq)]").unwrap();
        writeln!(out, "    pub enum {out_name} {{").unwrap();
        for v in vars.iter().filter(|v| v.causality == "output" || v.causality == "local") {
            writeln!(out, "        {},", v.name).unwrap();
        }
        writeln!(out, "    }}").unwrap();
        writeln!(out, "    static {}_META: [VarMeta; {}] = [", ty.to_uppercase(), vars.len()).unwrap();
        for v in &vars {
            let causality = match v.causality.as_str() {
                "input" => "Input",
                "output" => "Output",
                "local" => "Local",
                _ => "Parameter",
            };
            let variability = match v.variability.as_str() {
                "fixed" => "Fixed",
                "tunable" => "Tunable",
                "discrete" => "Discrete",
                _ => "Continuous",
            };
            let (min, max) = if t == Type::Boolean { (None, None) } else { (v.min, v.max) };
            writeln!(
                out,
                "        VarMeta {{ name: {:?}, vr: {}, causality: Causality::{causality}, variability: Variability::{variability}, min: {}, max: {}, unit: {:?} }},",
                v.name,
                v.value_reference,
                opt_f64(min),
                opt_f64(max),
                v.unit().unwrap_or_default()
            )
            .unwrap();
        }
        writeln!(out, "    ];").unwrap();
        writeln!(out, "    impl Var for {ty} {{").unwrap();
        writeln!(out, "        type In = {in_name};").unwrap();
        writeln!(out, "        type Out = {ty}Out;").unwrap();
        writeln!(out, "        fn split(self) -> crate::vars::Split<{in_name}, {ty}Out> {{").unwrap();
        writeln!(out, "            match self {{").unwrap();
        for v in &vars {
            if v.causality == "output" || v.causality == "local" {
                writeln!(out, "                Self::{0} => crate::vars::Split::Output({ty}Out::{0}),", v.name).unwrap();
            } else {
                writeln!(out, "                Self::{0} => crate::vars::Split::Settable({in_name}::{0}),", v.name).unwrap();
            }
        }
        writeln!(out, "            }}").unwrap();
        writeln!(out, "        }}").unwrap();
        writeln!(out, "        type Value = {rust_ty};").unwrap();
        writeln!(out, "        fn start(v: {in_name}) -> {rust_ty} {{").unwrap();
        writeln!(out, "            v.start()").unwrap();
        writeln!(out, "        }}").unwrap();
        writeln!(out, "        const KIND: &'static str = {ty:?};").unwrap();
        write!(out, "        const ALL: &'static [Self] = &[").unwrap();
        for v in &vars {
            write!(out, "Self::{}, ", v.name).unwrap();
        }
        writeln!(out, "];").unwrap();
        write!(out, "        const SETTABLE: &'static [{in_name}] = &[").unwrap();
        for v in &settable {
            write!(out, "{in_name}::{}, ", v.name).unwrap();
        }
        writeln!(out, "];").unwrap();
        writeln!(out, "        fn of(v: {in_name}) -> Self {{").unwrap();
        writeln!(out, "            match v {{").unwrap();
        for v in &settable {
            writeln!(out, "                {in_name}::{0} => Self::{0},", v.name).unwrap();
        }
        writeln!(out, "            }}").unwrap();
        writeln!(out, "        }}").unwrap();
        writeln!(out, "        fn from_vr(vr: u32) -> Option<Self> {{").unwrap();
        writeln!(out, "            match vr {{").unwrap();
        for v in &vars {
            writeln!(out, "                {} => Some(Self::{}),", v.value_reference, v.name).unwrap();
        }
        writeln!(out, "                _ => None,").unwrap();
        writeln!(out, "            }}").unwrap();
        writeln!(out, "        }}").unwrap();
        writeln!(out, "        fn meta(self) -> &'static VarMeta {{").unwrap();
        writeln!(out, "            match self {{").unwrap();
        for (i, v) in vars.iter().enumerate() {
            writeln!(out, "                Self::{} => &{}_META[{i}],", v.name, ty.to_uppercase()).unwrap();
        }
        writeln!(out, "            }}").unwrap();
        writeln!(out, "        }}").unwrap();
        writeln!(out, "    }}").unwrap();
        writeln!(out, "    impl {in_name} {{").unwrap();
        writeln!(out, "        /// The start value from the XML.").unwrap();
        writeln!(out, "        pub fn start(self) -> {rust_ty} {{").unwrap();
        writeln!(out, "            match self {{").unwrap();
        for v in &settable {
            let s = v.start().unwrap_or_default();
            let lit = match t {
                Type::Real => rust_f64(s.parse().unwrap_or_else(|_| panic!("{}: start {s} is not a number", v.name))),
                Type::Integer => format!("{}_i32", s.parse::<i32>().expect("Integer start")),
                _ => match s {
                    "true" | "1" => "true".into(),
                    "false" | "0" => "false".into(),
                    other => panic!("{}: bad Boolean start {other}", v.name),
                },
            };
            writeln!(out, "                Self::{} => {lit},", v.name).unwrap();
        }
        writeln!(out, "            }}").unwrap();
        writeln!(out, "        }}").unwrap();
        writeln!(out, "    }}").unwrap();
    }
    // Model Exchange: the state vector's variables (ordered as ModelStructure/Derivatives), their
    // derivatives, and the event indicators (ordered as listed).
    let real_name = |index: usize| d.at(index).name.clone();
    let list = |names: Vec<String>| names.iter().map(|n| format!("Real::{n}")).collect::<Vec<_>>().join(", ");
    let derivatives: Vec<String> = d.derivatives.iter().map(|u| real_name(u.index)).collect();
    let states: Vec<String> = d.derivatives.iter().map(|u| real_name(d.at(u.index).derivative.expect("checked"))).collect();
    writeln!(out, "    /// The FMU offers Model Exchange (the XML has a ModelExchange element).").unwrap();
    writeln!(out, "    pub const MODEL_EXCHANGE: bool = {};", d.model_exchange.is_some()).unwrap();
    writeln!(out, "    /// The continuous states, in the order of the state vector.").unwrap();
    writeln!(out, "    pub const CONTINUOUS_STATES: &[Real] = &[{}];", list(states)).unwrap();
    writeln!(out, "    /// Their derivatives, in the same order.").unwrap();
    writeln!(out, "    pub const STATE_DERIVATIVES: &[Real] = &[{}];", list(derivatives)).unwrap();
    writeln!(out, "    /// The event indicators, in the order of the indicator vector.").unwrap();
    writeln!(out, "    pub const EVENT_INDICATORS: &[Real] = &[{}];", list(event_indicators.to_vec())).unwrap();
    writeln!(out, "}}").unwrap();
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    let version = std::env::var("CARGO_PKG_VERSION").unwrap();
    println!("cargo:rerun-if-changed=modelDescription");
    println!("cargo:rerun-if-changed=build/fmi3_xml.rs");
    let mut code = String::new();
    for (module, identifier) in MODELS {
        let path = root.join("modelDescription").join(format!("{identifier}.xml"));
        println!("cargo:rerun-if-changed={}", path.display());
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(text.contains("guid=\"@GUID@\""), "{}: guid must be the placeholder @GUID@", path.display());
        let text = text.replace("@VERSION@", &version);
        let d = ModelDescription::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let indicators = event_indicators(&path, &d);
        check(&path, &d, &indicators, identifier);
        // The GUID is a function of the whole interface text, so any change gives a new GUID.
        let guid = format!("{{{}}}", uuid::Uuid::new_v5(&GUID_NAMESPACE, text.as_bytes()));
        let shipped = text.replace("@GUID@", &guid);
        std::fs::write(out_dir.join(format!("{identifier}.xml")), shipped).unwrap();
        // FMI 3.0: the same description in 3.0 spelling; its token is derived as the GUID is.
        let text3 = fmi3_xml::derive_fmi3(&text).unwrap_or_else(|e| panic!("{}: FMI 3.0 derivation: {e}", path.display()));
        let token = format!("{{{}}}", uuid::Uuid::new_v5(&GUID_NAMESPACE, text3.as_bytes()));
        std::fs::write(out_dir.join(format!("{identifier}.fmi3.xml")), text3.replace("@GUID@", &token)).unwrap();
        generate(module, &guid, &token, &d, &indicators, &mut code);
    }
    std::fs::write(out_dir.join("variables.rs"), code).unwrap();
}
