//! `target/fmu/ClutchSystem.ssp`: the closed loop as an SSP 1.0 archive.
//!
//! - `SystemStructure.ssd`: system `ClutchSystem` with the input connector `position_ref`, the
//!   components `controller` (resources/ClutchController.fmu) and `actuator`
//!   (resources/ClutchActuator.fmu) with a connector for every input and output of their
//!   modelDescriptions, and the loop's connections (position_ref -> controller.position_ref,
//!   actuator.position/pressure -> controller, controller.valve_supply/valve_exhaust -> actuator).
//! - `resources/ClutchSystem.ssv`: one parameter set with hierarchical names
//!   (`controller.law`, `actuator.position_start`, ...), bound at the system level (SSP's way for a
//!   set that spans several components). Its values are the modelDescriptions' start values, read
//!   from the XML, so binding it changes nothing; it exercises the binding mechanism.
//! - `DefaultExperiment`: 0..3 s, with the OSP annotation that gives libcosim its 1 ms step.
//!
//! Every connector, connection end and parameter is checked against the modelDescriptions, so an
//! interface change that breaks the system fails the packaging instead of the importer.

use std::path::Path;
use super::{xml_attrs, xml_escape};

/// (component name in the SSD, modelIdentifier, which modelDescription).
const CONTROLLER: (&str, &str) = ("controller", "ClutchController");
const ACTUATOR: (&str, &str) = ("actuator", "ClutchActuator");

/// Connections: (start element or None for the system connector, start connector, end element, end connector).
const CONNECTIONS: &[(Option<&str>, &str, &str, &str)] = &[
    (None, "position_ref", "controller", "position_ref"),
    (Some("actuator"), "position", "controller", "position"),
    (Some("actuator"), "pressure", "controller", "pressure"),
    (Some("controller"), "valve_supply", "actuator", "valve_supply"),
    (Some("controller"), "valve_exhaust", "actuator", "valve_exhaust"),
];

/// The parameters the SSV binds (component, variable); values are the XML start values.
const BOUND: &[(&str, &str)] = &[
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

const SYSTEM_INPUT: (&str, &str) = ("position_ref", "Real");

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

fn get(list: &[(String, String)], k: &str) -> Option<String> {
    list.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone())
}

fn parse(xml: &str) -> Result<Model, String> {
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut model = Model { vars: vec![], start_time: "0".into(), stop_time: "3".into(), step_size: "0.001".into() };
    let mut current: Option<Vec<(String, String)>> = None;
    loop {
        match reader.read_event().map_err(|e| e.to_string())? {
            quick_xml::events::Event::Start(e) | quick_xml::events::Event::Empty(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                let a = xml_attrs(&e);
                match name.as_str() {
                    "ScalarVariable" => current = Some(a),
                    "Real" | "Integer" | "Boolean" | "String" | "Enumeration" => {
                        if let Some(sv) = current.take() {
                            model.vars.push(Var {
                                name: get(&sv, "name").ok_or("ScalarVariable without name")?,
                                causality: get(&sv, "causality").unwrap_or_else(|| "local".into()),
                                ty: name,
                                start: get(&a, "start"),
                            });
                        }
                    }
                    "DefaultExperiment" => {
                        if let Some(v) = get(&a, "startTime") {
                            model.start_time = v;
                        }
                        if let Some(v) = get(&a, "stopTime") {
                            model.stop_time = v;
                        }
                        if let Some(v) = get(&a, "stepSize") {
                            model.step_size = v;
                        }
                    }
                    _ => {}
                }
            }
            quick_xml::events::Event::Eof => break,
            _ => {}
        }
    }
    Ok(model)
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

/// The system structure and the parameter set, checked against both modelDescriptions.
fn documents(controller_xml: &str, actuator_xml: &str) -> Result<(String, String), String> {
    let models = [(CONTROLLER, parse(controller_xml)?), (ACTUATOR, parse(actuator_xml)?)];
    let model = |component: &str| {
        models.iter().find(|((c, _), _)| *c == component).map(|(_, m)| m).ok_or(format!("no component {component}"))
    };

    // Components with a connector for every input and output.
    let mut elements = String::new();
    for ((component, identifier), m) in &models {
        elements.push_str(&format!(
            "      <ssd:Component name=\"{component}\" type=\"application/x-fmu-sharedlibrary\" source=\"resources/{identifier}.fmu\">\n        <ssd:Connectors>\n"
        ));
        for v in m.vars.iter().filter(|v| v.causality == "input" || v.causality == "output") {
            elements.push_str(&format!(
                "          <ssd:Connector name=\"{}\" kind=\"{}\">{}</ssd:Connector>\n",
                xml_escape(&v.name),
                v.causality,
                type_element("ssc", &v.ty, None)?
            ));
        }
        elements.push_str("        </ssd:Connectors>\n      </ssd:Component>\n");
    }

    // Connections, each end checked (causality and type).
    let mut connections = String::new();
    for &(start_el, start_conn, end_el, end_conn) in CONNECTIONS {
        let end = model(end_el)?.get(end_conn).ok_or(format!("{end_el} has no variable {end_conn}"))?;
        if end.causality != "input" {
            return Err(format!("{end_el}.{end_conn} is not an input"));
        }
        let start_ty = match start_el {
            None => {
                if start_conn != SYSTEM_INPUT.0 {
                    return Err(format!("no system connector {start_conn}"));
                }
                SYSTEM_INPUT.1.to_string()
            }
            Some(el) => {
                let v = model(el)?.get(start_conn).ok_or(format!("{el} has no variable {start_conn}"))?;
                if v.causality != "output" {
                    return Err(format!("{el}.{start_conn} is not an output"));
                }
                v.ty.clone()
            }
        };
        if start_ty != end.ty {
            return Err(format!("connection to {end_el}.{end_conn}: {start_ty} -> {}", end.ty));
        }
        let start_attr = start_el.map(|e| format!("startElement=\"{e}\" ")).unwrap_or_default();
        connections.push_str(&format!(
            "      <ssd:Connection {start_attr}startConnector=\"{start_conn}\" endElement=\"{end_el}\" endConnector=\"{end_conn}\"/>\n"
        ));
    }

    // The parameter set: start values of the modelDescriptions.
    let mut parameters = String::new();
    for &(component, name) in BOUND {
        let v = model(component)?.get(name).ok_or(format!("{component} has no variable {name}"))?;
        if v.causality != "parameter" {
            return Err(format!("{component}.{name} is not a parameter"));
        }
        let start = v.start.as_deref().ok_or(format!("{component}.{name} has no start value"))?;
        parameters.push_str(&format!(
            "    <ssv:Parameter name=\"{component}.{name}\">{}</ssv:Parameter>\n",
            type_element("ssv", &v.ty, Some(start))?
        ));
    }
    let ssv = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" name=\"ClutchSystem\">\n  <ssv:Parameters>\n{parameters}  </ssv:Parameters>\n</ssv:ParameterSet>\n"
    );

    let (_, controller) = &models[0];
    let (in_name, in_ty) = SYSTEM_INPUT;
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="ClutchSystem" generationTool="clutch-fmu xtask">
  <ssd:System name="ClutchSystem" description="Pneumatic clutch actuator (ClutchActuator) in closed loop with its on/off valve controller (ClutchController); input: the piston position set point [m]">
    <ssd:Connectors>
      <ssd:Connector name="{in_name}" kind="input">{in_type}</ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/ClutchSystem.ssv"/>
    </ssd:ParameterBindings>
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
        in_type = type_element("ssc", in_ty, None)?,
        start = xml_escape(&controller.start_time),
        stop = xml_escape(&controller.stop_time),
        step = xml_escape(&controller.step_size),
    );
    Ok((ssd, ssv))
}

/// Writes `out` (ClutchSystem.ssp) from the packaged FMUs in `fmu_dir` and their modelDescriptions.
pub fn write_ssp(fmu_dir: &Path, out: &Path, controller_xml: &str, actuator_xml: &str) -> Result<(), String> {
    let (ssd, ssv) = documents(controller_xml, actuator_xml)?;
    let mut entries = vec![
        ("SystemStructure.ssd".to_string(), ssd.into_bytes(), 0o644),
        ("resources/ClutchSystem.ssv".to_string(), ssv.into_bytes(), 0o644),
    ];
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
        let (ssd, ssv) = documents(c, a).unwrap();
        assert!(ssd.contains(r#"<ssd:Connection startConnector="position_ref" endElement="controller" endConnector="position_ref"/>"#));
        assert!(ssd.contains(r#"<ssd:Connector name="valve_supply" kind="input"><ssc:Boolean/></ssd:Connector>"#));
        assert!(ssv.contains(r#"<ssv:Parameter name="actuator.position_start"><ssv:Real value="0.01"/></ssv:Parameter>"#));
        assert!(ssv.contains(r#"<ssv:Parameter name="controller.adaptive"><ssv:Boolean value="false"/></ssv:Parameter>"#));
        // the plant's connectors where the controller's belong: rejected
        assert!(documents(a, c).is_err());
    }
}
