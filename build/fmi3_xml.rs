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
];

/// The value reference of `time`, the independent variable FMI 3.0 requires (the 2.0 source uses
/// no 0, and the layer knows no variable of that reference: time is not a Float64 to get or set).
const TIME_VR: &str = "0";

/// The elements copied as they are (their 3.0 schema is the 2.0 one).
const VERBATIM: &[&str] = &["UnitDefinitions", "Unit", "BaseUnit", "LogCategories", "Category", "DefaultExperiment"];

/// The FMI 3.0 text of the FMI 2.0 text `fmi2` (placeholders such as `@GUID@` carry over, the
/// GUID's becoming the instantiationToken's).
pub fn derive_fmi3(fmi2: &str) -> Result<String, String> {
    let mut reader = Reader::from_str(fmi2);
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    // value references by 1-based variable index, for the ModelStructure's Unknown elements
    let mut vrs: Vec<String> = vec![];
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
                    "ScalarVariable" | "Outputs" | "InitialUnknowns" => {}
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
            "ModelExchange" => return Err("ModelExchange in the source is not mapped to FMI 3.0 yet".into()),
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
                m.extend(mapped(&name, a, TYPE_ATTRIBUTES)?);
                let ty = match name.as_str() {
                    "Real" => "Float64",
                    "Integer" => "Int32",
                    _ => "Boolean",
                };
                out.push_str(&format!("{}{}\n", indent(depth), tag(ty, &m, true)));
                continue;
            }
            "Outputs" | "InitialUnknowns" => {
                section = name.clone();
                continue;
            }
            "Unknown" => {
                let vr_of = |index: &str| -> Result<String, String> {
                    let i: usize = index.parse().map_err(|_| format!("bad Unknown index {index}"))?;
                    vrs.get(i.wrapping_sub(1)).cloned().ok_or_else(|| format!("Unknown index {i} names no variable"))
                };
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
    if vrs.iter().any(|v| v == TIME_VR) {
        return Err(format!("value reference {TIME_VR} is reserved for the FMI 3.0 independent variable time"));
    }
    Ok(out)
}
