//! The FMI 3.0 modelDescription.xml, derived from the FMI 2.0 one in modelDescription/ (the single
//! source of truth): same variables, value references, units, descriptions, start values and
//! ranges; only the spelling of the standard changes (Real -> Float64, Integer -> Int32,
//! Unknown/index -> Output/valueReference, capability flags renamed). build.rs calls this, and
//! tests/description.rs calls it on an edited source to show that an edit reaches both versions.
//!
//! Anything in the 2.0 text this function does not know how to carry over is an error, not
//! dropped: a new attribute in the source must be mapped here before it can ship.

use model_description::{parse_tree, Element};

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
    given: &[(String, String)],
    map: &[(&str, Option<&str>)],
) -> Result<Vec<(String, String)>, String> {
    let mut out = vec![];
    for (k, v) in given {
        match map.iter().find(|(from, _)| from == k) {
            Some((_, Some(to))) => out.push((to.to_string(), v.clone())),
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
    let root = parse_tree(fmi2)?;
    if root.name != "fmiModelDescription" || root.attr("fmiVersion") != Some("2.0") {
        return Err("the source must be an FMI 2.0 description".into());
    }
    // The variables' (name, value reference) by 1-based index: ModelStructure, derivative
    // attributes and the event indicators refer to them by index or name.
    let names_vrs: Vec<(String, String)> = root
        .children_named("ModelVariables")
        .flat_map(|m| m.children.iter())
        .map(|v| {
            let get = |k: &str| v.attr(k).map(str::to_string).ok_or(format!("ScalarVariable without {k}"));
            Ok((get("name")?, get("valueReference")?))
        })
        .collect::<Result<_, String>>()?;
    if names_vrs.iter().any(|(_, vr)| vr == TIME_VR) {
        return Err(format!("value reference {TIME_VR} is reserved for the FMI 3.0 independent variable time"));
    }
    let d = Derivation { names_vrs, event_indicators: event_indicators(&root)? };
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out.push_str("<!-- Generated by build.rs from the FMI 2.0 description in modelDescription/ (the single\n     source of truth for both versions); edit that file, never this one. -->\n");
    let mut attrs = vec![("fmiVersion".to_string(), "3.0".to_string())];
    attrs.extend(mapped(&root.name, &root.attrs, ROOT)?);
    d.element(&root.name, &attrs, &root.children, 0, &mut out)?;
    if !d.event_indicators.is_empty() && root.child("ModelStructure").is_none_or(|m| m.children.is_empty()) {
        return Err("event indicators listed, but no ModelStructure to put them in".into());
    }
    Ok(out)
}

/// Our own annotation, the event indicators by name (FMI 2.0 has no element for them), as FMI 3.0
/// lists them: ModelStructure/EventIndicator elements by value reference, in order. Any other
/// tool's annotation has no mapping.
pub fn event_indicators(root: &Element) -> Result<Vec<String>, String> {
    let mut names = vec![];
    for va in root.children_named("VendorAnnotations") {
        for tool in &va.children {
            if !(tool.name == "Tool" && tool.attrs.len() == 1 && tool.attr("name") == Some("clutch-fmu")) {
                return Err(format!("element {} has no FMI 3.0 mapping", tool.name));
            }
            for list in &tool.children {
                if list.name != "EventIndicators" {
                    return Err(format!("element {} has no FMI 3.0 mapping", list.name));
                }
                for e in &list.children {
                    match (e.name.as_str(), e.attrs.as_slice(), e.children.is_empty()) {
                        ("EventIndicator", [(k, v)], true) if k == "name" => names.push(v.clone()),
                        ("EventIndicator", _, _) => return Err("EventIndicator: only the attribute name has an FMI 3.0 mapping".into()),
                        (other, _, _) => return Err(format!("element {other} has no FMI 3.0 mapping")),
                    }
                }
            }
        }
    }
    Ok(names)
}

struct Derivation {
    names_vrs: Vec<(String, String)>,
    event_indicators: Vec<String>,
}

impl Derivation {
    /// The value reference of the variable at 1-based `index`.
    fn vr_of(&self, index: &str) -> Result<String, String> {
        let i: usize = index.parse().map_err(|_| format!("bad variable index {index}"))?;
        self.names_vrs.get(i.wrapping_sub(1)).map(|(_, vr)| vr.clone()).ok_or_else(|| format!("index {i} names no variable"))
    }

    /// One element with the attributes it has in 3.0 and its children, at `depth`.
    fn element(&self, name: &str, attrs: &[(String, String)], children: &[Element], depth: usize, out: &mut String) -> Result<(), String> {
        let indent = |depth: usize| "  ".repeat(depth);
        out.push_str(&format!("{}{}\n", indent(depth), tag(name, attrs, children.is_empty())));
        if children.is_empty() {
            return Ok(());
        }
        for c in children {
            self.child(name, c, depth + 1, out)?;
        }
        out.push_str(&format!("{}</{name}>\n", indent(depth)));
        Ok(())
    }

    /// A child of `parent`, at `depth`.
    fn child(&self, parent: &str, e: &Element, depth: usize, out: &mut String) -> Result<(), String> {
        let indent = "  ".repeat(depth);
        let leaf = e.children.is_empty();
        match e.name.as_str() {
            "CoSimulation" if leaf => out.push_str(&format!("{indent}{}\n", tag(&e.name, &mapped(&e.name, &e.attrs, CO_SIMULATION)?, true))),
            "ModelExchange" if leaf => {
                let m = mapped(&e.name, &e.attrs, MODEL_EXCHANGE)?
                    .into_iter()
                    .map(|(k, v)| match (k.as_str(), v.as_str()) {
                        (NEGATED, "true") => Ok((k, "false".to_string())),
                        (NEGATED, "false") => Ok((k, "true".to_string())),
                        (NEGATED, other) => Err(format!("completedIntegratorStepNotNeeded = {other:?} is no Boolean")),
                        _ => Ok((k, v)),
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                out.push_str(&format!("{indent}{}\n", tag(&e.name, &m, true)));
            }
            "CoSimulation" | "ModelExchange" => return Err(format!("{} with child elements is not mapped to FMI 3.0", e.name)),
            // Read by `event_indicators`; written into the ModelStructure.
            "VendorAnnotations" => {}
            n if VERBATIM.contains(&n) => self.element(n, &e.attrs, &e.children, depth, out)?,
            "ModelVariables" if !leaf => {
                // FMI 3.0 requires exactly one independent variable; 2.0 has it implicitly.
                out.push_str(&format!("{indent}{}\n", tag(&e.name, &e.attrs, false)));
                let time = [
                    ("name", "time"),
                    ("valueReference", TIME_VR),
                    ("description", "Simulation time"),
                    ("causality", "independent"),
                    ("variability", "continuous"),
                    ("unit", "s"),
                ]
                .map(|(k, v)| (k.to_string(), v.to_string()));
                out.push_str(&format!("{indent}  {}\n", tag("Float64", &time, true)));
                for v in &e.children {
                    self.variable(v, depth + 1, out)?;
                }
                out.push_str(&format!("{indent}</{}>\n", e.name));
            }
            "ModelStructure" if !leaf => {
                out.push_str(&format!("{indent}{}\n", tag(&e.name, &e.attrs, false)));
                for list in &e.children {
                    let element = match list.name.as_str() {
                        "Outputs" => "Output",
                        "Derivatives" => "ContinuousStateDerivative",
                        "InitialUnknowns" => "InitialUnknown",
                        other => return Err(format!("element {other} has no FMI 3.0 mapping")),
                    };
                    for u in &list.children {
                        self.unknown(element, u, depth + 1, out)?;
                    }
                }
                for name in &self.event_indicators {
                    let (_, vr) = self.names_vrs.iter().find(|(n, _)| n == name).ok_or_else(|| format!("event indicator {name} names no variable"))?;
                    out.push_str(&format!("{indent}  {}\n", tag("EventIndicator", &[("valueReference".to_string(), vr.clone())], true)));
                }
                out.push_str(&format!("{indent}</{}>\n", e.name));
            }
            "ModelStructure" => out.push_str(&format!("{indent}{}\n", tag(&e.name, &e.attrs, true))),
            other => return Err(format!("element {other} has no FMI 3.0 mapping (in {parent})")),
        }
        Ok(())
    }

    /// A ScalarVariable as its 3.0 type element.
    fn variable(&self, v: &Element, depth: usize, out: &mut String) -> Result<(), String> {
        if v.name != "ScalarVariable" {
            return Err(format!("element {} has no FMI 3.0 mapping", v.name));
        }
        let mut m = mapped(&v.name, &v.attrs, SCALAR_VARIABLE)?;
        let [t] = v.children.as_slice() else { return Err("a ScalarVariable needs exactly one type element".into()) };
        let ty = match t.name.as_str() {
            "Real" => "Float64",
            "Integer" => "Int32",
            "Boolean" => "Boolean",
            other => return Err(format!("element {other} has no FMI 3.0 mapping")),
        };
        for (k, val) in mapped(&t.name, &t.attrs, TYPE_ATTRIBUTES)? {
            let val = if k == "derivative" { self.vr_of(&val)? } else { val };
            m.push((k, val));
        }
        out.push_str(&format!("{}{}\n", "  ".repeat(depth), tag(ty, &m, true)));
        Ok(())
    }

    /// A ModelStructure Unknown as the 3.0 `element`, by value reference.
    fn unknown(&self, element: &str, u: &Element, depth: usize, out: &mut String) -> Result<(), String> {
        if u.name != "Unknown" {
            return Err(format!("element {} has no FMI 3.0 mapping", u.name));
        }
        let mut m = vec![];
        for (k, v) in &u.attrs {
            match k.as_str() {
                "index" => m.insert(0, ("valueReference".to_string(), self.vr_of(v)?)),
                "dependencies" => {
                    let deps: Result<Vec<String>, String> = v.split_whitespace().map(|i| self.vr_of(i)).collect();
                    m.push(("dependencies".to_string(), deps?.join(" ")));
                }
                other => return Err(format!("Unknown: attribute {other} has no FMI 3.0 mapping")),
            }
        }
        out.push_str(&format!("{}{}\n", "  ".repeat(depth), tag(element, &m, true)));
        Ok(())
    }
}
