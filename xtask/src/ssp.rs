//! `target/fmu/ClutchSystem.ssp`: the closed loop as an SSP 1.0 archive that fmpy
//! (`simulate_ssp`), libcosim (`from_ssp_file`) and Ecos load unchanged.
//!
//! - `SystemStructure.ssd`: system `ClutchSystem` with the components `controller`
//!   (resources/ClutchController.fmu) and `actuator` (resources/ClutchActuator.fmu), a connector
//!   for every output and every connected input, and the loop's connections
//!   (actuator.position/pressure -> controller, controller.valve_supply/valve_exhaust -> actuator).
//! - `resources/controller.ssv`, `resources/actuator.ssv`: each component's parameter set, bound
//!   at the component with bare variable names, both named `ClutchSystem`. Their values are the
//!   modelDescriptions' start values, read from the XML, so binding them changes nothing.
//! - `DefaultExperiment`: 0..3 s, with the OSP annotation that gives libcosim its 1 ms step.
//!
//! What makes it portable (measured with fmpy 0.3.32, libcosimpy 0.0.6, ecospy 0.7.2):
//! - No system connector: a connection from the system boundary (no startElement) stops libcosim
//!   ("Unable to create execution") and Ecos ("No element named"). The set point
//!   `controller.position_ref` is therefore an unconnected input that every master drives its own
//!   way (docs/ssp.md); its start value is in controller.ssv, the one place for a constant one.
//! - No connector for an unconnected input: fmpy writes every input connector's value (0 until a
//!   connection fills it) before each step, which would overwrite what the master set.
//! - Component-level bindings with bare names: libcosim applies only those; Ecos applies the sets
//!   named in its `init(parameter_set=...)`, hence one name for both; fmpy applies none and takes
//!   its `parameter_set` argument (hierarchical names) instead.
//!
//! Every connector, connection end and parameter is checked against the modelDescriptions, so an
//! interface change that breaks the system fails the packaging instead of the importer.

use std::path::Path;
use super::xml_escape;

/// (component name in the SSD, modelIdentifier, which modelDescription).
const CONTROLLER: (&str, &str) = ("controller", "ClutchController");
const ACTUATOR: (&str, &str) = ("actuator", "ClutchActuator");

/// Connections: (start element, start connector, end element, end connector).
const CONNECTIONS: &[(&str, &str, &str, &str)] = &[
    ("actuator", "position", "controller", "position"),
    ("actuator", "pressure", "controller", "pressure"),
    ("controller", "valve_supply", "actuator", "valve_supply"),
    ("controller", "valve_exhaust", "actuator", "valve_exhaust"),
];

/// The name of both components' parameter sets (Ecos applies the sets of the name it is given).
pub const PARAMETER_SET: &str = "ClutchSystem";

/// The variables the SSVs bind (component, variable); values are the XML start values. The set
/// point is an input, bound as its start value: the one place for a constant set point.
const BOUND: &[(&str, &str)] = &[
    ("controller", "position_ref"),
    ("controller", "law"),
    ("controller", "deactivation"),
    ("controller", "adaptive"),
    ("controller", "Ts"),
    ("actuator", "position_start"),
    ("actuator", "PS"),
    ("actuator", "valve_delay"),
    ("actuator", "Kl"),
    ("actuator", "Ll"),
    ("actuator", "Ml"),
    ("actuator", "flow_model"),
];

#[derive(Debug, Clone)]
struct Var {
    name: String,
    causality: String,
    ty: String,
    start: Option<String>,
}

struct Model {
    vars: Vec<Var>,
    start_time: String,
    stop_time: String,
    step_size: String,
}

impl Model {
    fn get(&self, name: &str) -> Option<&Var> {
        self.vars.iter().find(|v| v.name == name)
    }
}

fn parse(xml: &str) -> Result<Model, String> {
    let md = model_description::ModelDescription::parse(xml)?;
    let vars = md
        .variables
        .iter()
        .map(|v| Var { name: v.name.clone(), causality: v.causality.clone(), ty: v.ty.name().to_string(), start: v.start().map(str::to_string) })
        .collect();
    let experiment = |k: &str, default: &str| {
        md.default_experiment.as_ref().and_then(|e| e.attr(k)).unwrap_or(default).to_string()
    };
    Ok(Model { vars, start_time: experiment("startTime", "0"), stop_time: experiment("stopTime", "3"), step_size: experiment("stepSize", "0.001") })
}

/// ssc/ssv type element for a connector or a parameter value.
fn type_element(prefix: &str, ty: &str, value: Option<&str>) -> Result<String, String> {
    if !["Real", "Integer", "Boolean", "String"].contains(&ty) {
        return Err(format!("type {ty} is not supported in the SSP"));
    }
    Ok(match value {
        Some(v) => format!("<{prefix}:{ty} value=\"{}\"/>", xml_escape(v)),
        None => format!("<{prefix}:{ty}/>"),
    })
}

/// (component, SSV text) of each component's parameter set.
type ParameterSets = Vec<(&'static str, String)>;

/// The system structure and each component's parameter set, checked against both
/// modelDescriptions.
fn documents(controller_xml: &str, actuator_xml: &str) -> Result<(String, ParameterSets), String> {
    let models = [(CONTROLLER, parse(controller_xml)?), (ACTUATOR, parse(actuator_xml)?)];
    let model = |component: &str| {
        models.iter().find(|((c, _), _)| *c == component).map(|(_, m)| m).ok_or(format!("no component {component}"))
    };

    // Components with a connector for every output and every connected input, and their
    // parameter sets.
    let mut elements = String::new();
    let mut ssvs = vec![];
    for ((component, identifier), m) in &models {
        elements.push_str(&format!(
            "      <ssd:Component name=\"{component}\" type=\"application/x-fmu-sharedlibrary\" source=\"resources/{identifier}.fmu\">\n        <ssd:Connectors>\n"
        ));
        let connected = |name: &str| CONNECTIONS.iter().any(|&(_, _, e, c)| e == *component && c == name);
        for v in m.vars.iter().filter(|v| v.causality == "output" || (v.causality == "input" && connected(&v.name))) {
            elements.push_str(&format!(
                "          <ssd:Connector name=\"{}\" kind=\"{}\">{}</ssd:Connector>\n",
                xml_escape(&v.name),
                v.causality,
                type_element("ssc", &v.ty, None)?
            ));
        }
        elements.push_str(&format!(
            "        </ssd:Connectors>\n        <ssd:ParameterBindings>\n          <ssd:ParameterBinding source=\"resources/{component}.ssv\"/>\n        </ssd:ParameterBindings>\n      </ssd:Component>\n"
        ));
        let mut parameters = String::new();
        for &(_, name) in BOUND.iter().filter(|(c, _)| c == component) {
            let v = m.get(name).ok_or(format!("{component} has no variable {name}"))?;
            let bindable = v.causality == "parameter" || (v.causality == "input" && !connected(name));
            if !bindable {
                return Err(format!("{component}.{name} is neither a parameter nor an unconnected input"));
            }
            let start = v.start.as_deref().ok_or(format!("{component}.{name} has no start value"))?;
            parameters.push_str(&format!(
                "    <ssv:Parameter name=\"{name}\">{}</ssv:Parameter>\n",
                type_element("ssv", &v.ty, Some(start))?
            ));
        }
        ssvs.push((*component, format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" name=\"{PARAMETER_SET}\">\n  <ssv:Parameters>\n{parameters}  </ssv:Parameters>\n</ssv:ParameterSet>\n"
        )));
    }
    if BOUND.iter().any(|(c, _)| models.iter().all(|((m, _), _)| m != c)) {
        return Err("a bound variable names no component".into());
    }

    // Connections, each end checked (causality and type).
    let mut connections = String::new();
    for &(start_el, start_conn, end_el, end_conn) in CONNECTIONS {
        let end = model(end_el)?.get(end_conn).ok_or(format!("{end_el} has no variable {end_conn}"))?;
        if end.causality != "input" {
            return Err(format!("{end_el}.{end_conn} is not an input"));
        }
        let start = model(start_el)?.get(start_conn).ok_or(format!("{start_el} has no variable {start_conn}"))?;
        if start.causality != "output" {
            return Err(format!("{start_el}.{start_conn} is not an output"));
        }
        if start.ty != end.ty {
            return Err(format!("connection to {end_el}.{end_conn}: {} -> {}", start.ty, end.ty));
        }
        connections.push_str(&format!(
            "      <ssd:Connection startElement=\"{start_el}\" startConnector=\"{start_conn}\" endElement=\"{end_el}\" endConnector=\"{end_conn}\"/>\n"
        ));
    }

    let (_, controller) = &models[0];
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="ClutchSystem" generationTool="clutch-fmu xtask">
  <ssd:System name="ClutchSystem" description="Pneumatic clutch actuator (ClutchActuator) in closed loop with its on/off valve controller (ClutchController); the set point controller.position_ref [m] is set by the master (see the FMUs' documentation)">
    <ssd:Elements>
{elements}    </ssd:Elements>
    <ssd:Connections>
{connections}    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="{start}" stopTime="{stop}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm>
          <osp:FixedStepAlgorithm baseStepSize="{step}"/>
        </osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"#,
        start = xml_escape(&controller.start_time),
        stop = xml_escape(&controller.stop_time),
        step = xml_escape(&controller.step_size),
    );
    Ok((ssd, ssvs))
}

/// Writes `out` (ClutchSystem.ssp) from the packaged FMUs in `fmu_dir` and their modelDescriptions.
pub fn write_ssp(fmu_dir: &Path, out: &Path, controller_xml: &str, actuator_xml: &str) -> Result<(), String> {
    let (ssd, ssvs) = documents(controller_xml, actuator_xml)?;
    let mut entries = vec![("SystemStructure.ssd".to_string(), ssd.into_bytes(), 0o644)];
    for (component, ssv) in ssvs {
        entries.push((format!("resources/{component}.ssv"), ssv.into_bytes(), 0o644));
    }
    for (_, identifier) in [CONTROLLER, ACTUATOR] {
        let path = fmu_dir.join(format!("{identifier}.fmu"));
        let data = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        entries.push((format!("resources/{identifier}.fmu"), data, 0o644));
    }
    super::zip_fmu(out, &entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn system_is_checked_against_the_model_descriptions() {
        let c = clutch_fmu::generated::controller::MODEL_DESCRIPTION;
        let a = clutch_fmu::generated::actuator::MODEL_DESCRIPTION;
        let (ssd, ssvs) = documents(c, a).unwrap();
        assert!(ssd.contains(r#"<ssd:Connector name="valve_supply" kind="input"><ssc:Boolean/></ssd:Connector>"#));
        // no system boundary, and no connector for the unconnected set point
        assert!(!ssd.contains("<ssd:Connection startConnector"));
        assert!(!ssd.contains(r#"<ssd:Connector name="position_ref""#));
        let ssv = |name: &str| ssvs.iter().find(|(c, _)| *c == name).unwrap().1.clone();
        assert!(ssv("actuator").contains(r#"<ssv:Parameter name="position_start"><ssv:Real value="0.01"/></ssv:Parameter>"#));
        assert!(ssv("controller").contains(r#"<ssv:Parameter name="adaptive"><ssv:Boolean value="false"/></ssv:Parameter>"#));
        assert!(ssv("controller").contains(r#"<ssv:Parameter name="position_ref"><ssv:Real value="0.01"/></ssv:Parameter>"#));
        // the plant's connectors where the controller's belong: rejected
        assert!(documents(a, c).is_err());
    }
}
