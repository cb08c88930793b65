//! The FMI 3.0 modelDescription.xml, derived from the FMI 2.0 one in modelDescription/ (the single
//! source of truth): same variables, value references, units, descriptions, start values and
//! ranges; only the spelling of the standard changes (Real -> Float64, Integer -> Int32,
//! Unknown/index -> Output/valueReference, capability flags renamed). build.rs calls this, and
//! tests/description.rs calls it on an edited source to show that an edit reaches both versions.
//!
//! Anything in the 2.0 text this function does not know how to carry over is an error, not
//! dropped: a new attribute in the source must be mapped here before it can ship.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

fn attrs(e: &BytesStart) -> Result<Vec<(String, String)>, String> {
    e.attributes()
        .map(|a| {
            let a = a.map_err(|e| format!("malformed attribute: {e}"))?;
            let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
            let value = a.unescape_value().map_err(|e| format!("bad attribute value: {e}"))?.into_owned();
            Ok((key, value))
        })
        .collect()
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn tag(name: &str, attrs: &[(String, String)], empty: bool) -> String {
    let mut s = format!("<{name}");
    for (k, v) in attrs {
        s.push_str(&format!(" {k}=\"{}\"", escape(v)));
    }
    s.push_str(if empty { "/>" } else { ">" });
    s
}

/// Renames the attributes of `element` by `map` (2.0 name -> Some(3.0 name), or None to drop);
/// an attribute the map does not list is an error.
fn mapped(
    element: &str,
    given: Vec<(String, String)>,
    map: &[(&str, Option<&str>)],
) -> Result<Vec<(String, String)>, String> {
    let mut out = vec![];
    for (k, v) in given {
        match map.iter().find(|(from, _)| *from == k) {
            Some((_, Some(to))) => out.push((to.to_string(), v)),
            Some((_, None)) => {}
            None => return Err(format!("{element}: attribute {k} has no FMI 3.0 mapping")),
        }
    }
    Ok(out)
}

const ROOT: &[(&str, Option<&str>)] = &[
    ("fmiVersion", None),
    ("modelName", Some("modelName")),
    ("guid", Some("instantiationToken")),
    ("description", Some("description")),
    ("author", Some("author")),
    ("version", Some("version")),
    ("copyright", Some("copyright")),
    ("license", Some("license")),
    ("generationTool", Some("generationTool")),
    ("generationDateAndTime", Some("generationDateAndTime")),
    ("variableNamingConvention", Some("variableNamingConvention")),
    // FMI 3.0 asks the instance (fmi3GetNumberOfEventIndicators) instead.
    ("numberOfEventIndicators", None),
];

/// FMI 3.0, section 4.3.1 (Co-Simulation capability flags). Flags 3.0 no longer has are dropped:
/// inputs are never interpolated, steps are synchronous, memory is the FMU's own.
const CO_SIMULATION: &[(&str, Option<&str>)] = &[
    ("modelIdentifier", Some("modelIdentifier")),
    ("needsExecutionTool", Some("needsExecutionTool")),
    ("canHandleVariableCommunicationStepSize", Some("canHandleVariableCommunicationStepSize")),
    ("canInterpolateInputs", None),
    ("maxOutputDerivativeOrder", Some("maxOutputDerivativeOrder")),
    ("canRunAsynchronuously", None),
    ("canBeInstantiatedOnlyOncePerProcess", Some("canBeInstantiatedOnlyOncePerProcess")),
    ("canNotUseMemoryManagementFunctions", None),
    ("canGetAndSetFMUstate", Some("canGetAndSetFMUState")),
    ("canSerializeFMUstate", Some("canSerializeFMUState")),
    ("providesDirectionalDerivative", Some("providesDirectionalDerivatives")),
];

/// FMI 3.0, section 3.3.1 (Model Exchange capability flags). `completedIntegratorStepNotNeeded`
/// turns around into `needsCompletedIntegratorStep` (its value is negated, see [`NEGATED`]).
const MODEL_EXCHANGE: &[(&str, Option<&str>)] = &[
    ("modelIdentifier", Some("modelIdentifier")),
    ("needsExecutionTool", Some("needsExecutionTool")),
    ("completedIntegratorStepNotNeeded", Some(NEGATED)),
    ("canBeInstantiatedOnlyOncePerProcess", Some("canBeInstantiatedOnlyOncePerProcess")),
    ("canNotUseMemoryManagementFunctions", None),
    ("canGetAndSetFMUstate", Some("canGetAndSetFMUState")),
    ("canSerializeFMUstate", Some("canSerializeFMUState")),
    ("providesDirectionalDerivative", Some("providesDirectionalDerivatives")),
];

/// The 3.0 flag whose value is the negation of its 2.0 counterpart's.
const NEGATED: &str = "needsCompletedIntegratorStep";

const SCALAR_VARIABLE: &[(&str, Option<&str>)] = &[
    ("name", Some("name")),
    ("valueReference", Some("valueReference")),
    ("description", Some("description")),
    ("causality", Some("causality")),
    ("variability", Some("variability")),
    ("initial", Some("initial")),
];

const TYPE_ATTRIBUTES: &[(&str, Option<&str>)] = &[
    ("start", Some("start")),
    ("min", Some("min")),
    ("max", Some("max")),
    ("unit", Some("unit")),
    ("nominal", Some("nominal")),
    ("quantity", Some("quantity")),
    ("displayUnit", Some("displayUnit")),
    ("reinit", Some("reinit")),
    // A variable index in 2.0, a value reference in 3.0: translated where it is mapped.
    ("derivative", Some("derivative")),
];

/// The value reference of `time`, the independent variable FMI 3.0 requires (the 2.0 source uses
/// no 0, and the layer knows no variable of that reference: time is not a Float64 to get or set).
const TIME_VR: &str = "0";

/// The elements copied as they are (their 3.0 schema is the 2.0 one).
const VERBATIM: &[&str] = &["UnitDefinitions", "Unit", "BaseUnit", "LogCategories", "Category", "DefaultExperiment"];

/// The FMI 3.0 text of the FMI 2.0 text `fmi2` (placeholders such as `@GUID@` carry over, the
/// GUID's becoming the instantiationToken's).
pub fn derive_fmi3(fmi2: &str) -> Result<String, String> {
    // The variables' (name, value reference) by 1-based index, first: ModelStructure, derivative
    // attributes and the event indicators refer to them by index or name.
    let names_vrs = variables(fmi2)?;
    let vr_of = |index: &str| -> Result<String, String> {
        let i: usize = index.parse().map_err(|_| format!("bad variable index {index}"))?;
        names_vrs.get(i.wrapping_sub(1)).map(|(_, vr)| vr.clone()).ok_or_else(|| format!("index {i} names no variable"))
    };
    let mut reader = Reader::from_str(fmi2);
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let mut vrs: Vec<String> = vec![];
    // ModelStructure/EventIndicator lines, written at the end of the ModelStructure.
    let mut event_indicators: Vec<String> = vec![];
    let mut variable: Option<Vec<(String, String)>> = None;
    let mut section = String::new();
    let mut depth = 0usize;
    let indent = |depth: usize| "  ".repeat(depth);
    loop {
        let ev = reader.read_event().map_err(|e| format!("XML error: {e}"))?;
        let (e, empty) = match &ev {
            Event::Start(e) => (e.clone(), false),
            Event::Empty(e) => (e.clone(), true),
            Event::End(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                match name.as_str() {
                    "ScalarVariable" | "Outputs" | "Derivatives" | "InitialUnknowns" | "VendorAnnotations" | "Tool"
                    | "EventIndicators" => {}
                    "ModelStructure" => {
                        for line in event_indicators.drain(..) {
                            out.push_str(&format!("{}{line}\n", indent(depth)));
                        }
                        depth -= 1;
                        out.push_str(&format!("{}</{name}>\n", indent(depth)));
                    }
                    _ => {
                        depth -= 1;
                        out.push_str(&format!("{}</{name}>\n", indent(depth)));
                    }
                }
                section.clear();
                continue;
            }
            Event::Eof => break,
            Event::Comment(_) if depth == 0 => {
                out.push_str("<!-- Generated by build.rs from the FMI 2.0 description in modelDescription/ (the single\n     source of truth for both versions); edit that file, never this one. -->\n");
                continue;
            }
            _ => continue,
        };
        let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        let a = attrs(&e)?;
        let line = match name.as_str() {
            "fmiModelDescription" => {
                if !a.iter().any(|(k, v)| k == "fmiVersion" && v == "2.0") {
                    return Err("the source must be an FMI 2.0 description".into());
                }
                let mut m = vec![("fmiVersion".to_string(), "3.0".to_string())];
                m.extend(mapped(&name, a, ROOT)?);
                Some(tag(&name, &m, empty))
            }
            "CoSimulation" if empty => Some(tag(&name, &mapped(&name, a, CO_SIMULATION)?, true)),
            "CoSimulation" => return Err("CoSimulation with child elements is not mapped to FMI 3.0".into()),
            "ModelExchange" if empty => {
                let m = mapped(&name, a, MODEL_EXCHANGE)?
                    .into_iter()
                    .map(|(k, v)| {
                        if k != NEGATED {
                            return Ok((k, v));
                        }
                        match v.as_str() {
                            "true" => Ok((k, "false".to_string())),
                            "false" => Ok((k, "true".to_string())),
                            other => Err(format!("completedIntegratorStepNotNeeded = {other:?} is no Boolean")),
                        }
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                Some(tag(&name, &m, true))
            }
            "ModelExchange" => return Err("ModelExchange with child elements is not mapped to FMI 3.0".into()),
            // Our own annotation: the event indicators by name, which FMI 3.0 lists by value
            // reference in the ModelStructure. Any other tool's annotation has no mapping.
            "VendorAnnotations" | "EventIndicators" if !empty => continue,
            "Tool" if !empty && a.iter().any(|(k, v)| k == "name" && v == "clutch-fmu") && a.len() == 1 => continue,
            "EventIndicator" if empty => {
                let wanted = a.iter().find(|(k, _)| k == "name").map(|(_, v)| v.clone()).ok_or("EventIndicator without name")?;
                if a.len() != 1 {
                    return Err("EventIndicator: only the attribute name has an FMI 3.0 mapping".into());
                }
                let (_, vr) = names_vrs.iter().find(|(n, _)| *n == wanted).ok_or_else(|| format!("event indicator {wanted} names no variable"))?;
                event_indicators.push(tag("EventIndicator", &[("valueReference".to_string(), vr.clone())], true));
                continue;
            }
            n if VERBATIM.contains(&n) => Some(tag(n, &a, empty)),
            "ModelVariables" if !empty => {
                // FMI 3.0 requires exactly one independent variable; 2.0 has it implicitly.
                out.push_str(&format!("{}{}\n", indent(depth), tag(&name, &a, false)));
                let time = [
                    ("name", "time"),
                    ("valueReference", TIME_VR),
                    ("description", "Simulation time"),
                    ("causality", "independent"),
                    ("variability", "continuous"),
                    ("unit", "s"),
                ]
                .map(|(k, v)| (k.to_string(), v.to_string()));
                out.push_str(&format!("{}{}\n", indent(depth + 1), tag("Float64", &time, true)));
                depth += 1;
                continue;
            }
            "ModelStructure" => Some(tag(&name, &a, empty)),
            "ScalarVariable" => {
                let m = mapped(&name, a, SCALAR_VARIABLE)?;
                let vr = m.iter().find(|(k, _)| k == "valueReference").map(|(_, v)| v.clone());
                vrs.push(vr.ok_or("ScalarVariable without valueReference")?);
                variable = Some(m);
                None
            }
            "Real" | "Integer" | "Boolean" => {
                let mut m = variable.take().ok_or_else(|| format!("{name} outside a ScalarVariable"))?;
                for (k, v) in mapped(&name, a, TYPE_ATTRIBUTES)? {
                    let v = if k == "derivative" { vr_of(&v)? } else { v };
                    m.push((k, v));
                }
                let ty = match name.as_str() {
                    "Real" => "Float64",
                    "Integer" => "Int32",
                    _ => "Boolean",
                };
                out.push_str(&format!("{}{}\n", indent(depth), tag(ty, &m, true)));
                continue;
            }
            "Outputs" | "Derivatives" | "InitialUnknowns" => {
                section = name.clone();
                continue;
            }
            "Unknown" => {
                let mut m = vec![];
                for (k, v) in a {
                    match k.as_str() {
                        "index" => m.insert(0, ("valueReference".to_string(), vr_of(&v)?)),
                        "dependencies" => {
                            let deps: Result<Vec<String>, String> = v.split_whitespace().map(vr_of).collect();
                            m.push(("dependencies".to_string(), deps?.join(" ")));
                        }
                        other => return Err(format!("Unknown: attribute {other} has no FMI 3.0 mapping")),
                    }
                }
                let element = match section.as_str() {
                    "Outputs" => "Output",
                    "Derivatives" => "ContinuousStateDerivative",
                    "InitialUnknowns" => "InitialUnknown",
                    other => return Err(format!("Unknown in section {other:?} has no FMI 3.0 mapping")),
                };
                out.push_str(&format!("{}{}\n", indent(depth), tag(element, &m, true)));
                continue;
            }
            other => return Err(format!("element {other} has no FMI 3.0 mapping")),
        };
        if let Some(line) = line {
            out.push_str(&format!("{}{line}\n", indent(depth)));
            if !empty {
                depth += 1;
            }
        }
    }
    if !event_indicators.is_empty() {
        return Err("event indicators listed, but no ModelStructure to put them in".into());
    }
    if vrs.iter().any(|v| v == TIME_VR) {
        return Err(format!("value reference {TIME_VR} is reserved for the FMI 3.0 independent variable time"));
    }
    Ok(out)
}

/// (name, valueReference) of every ScalarVariable, in order.
fn variables(fmi2: &str) -> Result<Vec<(String, String)>, String> {
    let mut reader = Reader::from_str(fmi2);
    let mut out = vec![];
    loop {
        match reader.read_event().map_err(|e| format!("XML error: {e}"))? {
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"ScalarVariable" => {
                let a = attrs(&e)?;
                let get = |k: &str| a.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
                out.push((get("name").ok_or("ScalarVariable without name")?, get("valueReference").ok_or("ScalarVariable without valueReference")?));
            }
            Event::Eof => return Ok(out),
            _ => {}
        }
    }
}
