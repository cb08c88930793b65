//! The one reader of the FMI 2.0 `modelDescription.xml`, for everything in this repository that
//! reads one: the build script (which generates the FMUs' variable tables and the FMI 3.0 text from
//! `modelDescription/*.xml`), xtask (documentation pages, the SSP), the integration tests and the
//! cosim host.
//!
//! Why our own and not `fmi-schema` (which the `fmi` importer brings in): the build script
//! derives the FMI 3.0 description from the 2.0 one and must refuse any attribute it has no
//! mapping for, so it needs every attribute of every element as written, not a schema's typed
//! subset; `fmi-schema` 0.8 also rejects parts of our 3.0 text (a BaseUnit `K`, a Float64
//! `unit`), and as a build dependency it would pull a serde stack into every build. quick-xml is
//! on the project's list already.
//!
//! Two layers: [`Element`], the document as a tree (element names, attributes in document order,
//! children; text content is ignored: FMI 2.0 has none), and [`ModelDescription`], the typed view
//! (interfaces, units, variables with their 1-based index, the ModelStructure lists).

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

/// A reading error, with what was wrong.
pub type Error = String;

/// One XML element: its name, its attributes (unescaped, in document order) and its children.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
}

impl Element {
    /// The value of attribute `key`.
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// The first child named `name`.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    /// The children named `name`.
    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }

    fn open(e: &BytesStart) -> Result<Element, Error> {
        let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        let mut attrs = vec![];
        for a in e.attributes() {
            let a = a.map_err(|err| format!("<{name}>: malformed attribute: {err}"))?;
            let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
            let value = a.unescape_value().map_err(|err| format!("<{name} {key}>: bad value: {err}"))?;
            attrs.push((key, value.into_owned()));
        }
        Ok(Element { name, attrs, children: vec![] })
    }
}

/// Parse an XML document into its root element.
pub fn parse_tree(xml: &str) -> Result<Element, Error> {
    let mut reader = Reader::from_str(xml);
    let mut stack: Vec<Element> = vec![];
    let mut root = None;
    loop {
        let event = reader.read_event().map_err(|e| format!("XML error at byte {}: {e}", reader.buffer_position()))?;
        let done = match event {
            Event::Start(e) => {
                stack.push(Element::open(&e)?);
                None
            }
            Event::Empty(e) => Some(Element::open(&e)?),
            Event::End(_) => stack.pop(),
            Event::Eof => break,
            _ => None,
        };
        if let Some(el) = done {
            match stack.last_mut() {
                Some(parent) => parent.children.push(el),
                None if root.is_none() => root = Some(el),
                None => return Err("more than one root element".into()),
            }
        }
    }
    if !stack.is_empty() {
        return Err(format!("<{}> is not closed", stack[stack.len() - 1].name));
    }
    root.ok_or_else(|| "no root element".into())
}

/// The type element of a ScalarVariable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Type {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl Type {
    fn of(name: &str) -> Option<Type> {
        Some(match name {
            "Real" => Type::Real,
            "Integer" => Type::Integer,
            "Boolean" => Type::Boolean,
            "String" => Type::String,
            "Enumeration" => Type::Enumeration,
            _ => return None,
        })
    }

    /// The element name ("Real", ...).
    pub fn name(self) -> &'static str {
        match self {
            Type::Real => "Real",
            Type::Integer => "Integer",
            Type::Boolean => "Boolean",
            Type::String => "String",
            Type::Enumeration => "Enumeration",
        }
    }
}

/// A ScalarVariable with its type element.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// 1-based position in ModelVariables (what ModelStructure refers to).
    pub index: usize,
    pub name: String,
    pub value_reference: u32,
    /// "" when absent.
    pub description: String,
    /// Defaults applied: "local", "continuous".
    pub causality: String,
    pub variability: String,
    pub initial: Option<String>,
    pub ty: Type,
    /// The type element's `min` and `max`, as numbers.
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// The type element's `derivative`: the 1-based index of the state this variable is the
    /// derivative of.
    pub derivative: Option<usize>,
    /// The ScalarVariable element itself (every attribute as written, and its type element).
    pub element: Element,
}

impl Variable {
    /// The type element (Real, Integer, ...).
    pub fn type_element(&self) -> &Element {
        // `ModelDescription::parse` admits a variable only with one.
        &self.element.children[0]
    }

    /// An attribute of the type element (start, min, max, unit, derivative, ...).
    pub fn type_attr(&self, key: &str) -> Option<&str> {
        self.type_element().attr(key)
    }

    /// The start value as written.
    pub fn start(&self) -> Option<&str> {
        self.type_attr("start")
    }

    pub fn unit(&self) -> Option<&str> {
        self.type_attr("unit")
    }
}

/// An entry of a ModelStructure list.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Unknown {
    /// 1-based variable index.
    pub index: usize,
    /// The `dependencies` attribute as written (None: not given, i.e. dependent on all).
    pub dependencies: Option<String>,
    pub element: Element,
}

/// The CoSimulation or ModelExchange element.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Interface {
    pub model_identifier: String,
    pub element: Element,
}

impl Interface {
    /// A capability flag (`canHandleVariableCommunicationStepSize`, ...) is "true".
    pub fn flag(&self, key: &str) -> bool {
        self.element.attr(key) == Some("true")
    }
}

/// The typed view of an FMI 2.0 modelDescription.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelDescription {
    /// The root element (fmiModelDescription), for whatever the typed view does not name.
    pub root: Element,
    pub fmi_version: String,
    pub model_name: String,
    /// Absent in the sources under `modelDescription/` (the build derives it).
    pub guid: Option<String>,
    pub co_simulation: Option<Interface>,
    pub model_exchange: Option<Interface>,
    /// UnitDefinitions/Unit names.
    pub units: Vec<String>,
    /// LogCategories/Category names.
    pub log_categories: Vec<String>,
    /// The root's numberOfEventIndicators (0 when absent).
    pub number_of_event_indicators: usize,
    pub variables: Vec<Variable>,
    pub outputs: Vec<Unknown>,
    pub derivatives: Vec<Unknown>,
    pub initial_unknowns: Vec<Unknown>,
    /// DefaultExperiment, if present.
    pub default_experiment: Option<Element>,
}

impl ModelDescription {
    /// Read a modelDescription.xml (FMI 2.0).
    pub fn parse(xml: &str) -> Result<ModelDescription, Error> {
        let root = parse_tree(xml)?;
        if root.name != "fmiModelDescription" {
            return Err(format!("the root element is <{}>, not <fmiModelDescription>", root.name));
        }
        let interface = |name: &str| -> Result<Option<Interface>, Error> {
            root.child(name)
                .map(|e| {
                    let id = e.attr("modelIdentifier").ok_or(format!("<{name}> without modelIdentifier"))?;
                    Ok(Interface { model_identifier: id.to_string(), element: e.clone() })
                })
                .transpose()
        };
        let names = |section: &str, item: &str| -> Result<Vec<String>, Error> {
            root.child(section)
                .map_or(&[][..], |s| &s.children[..])
                .iter()
                .filter(|e| e.name == item)
                .map(|e| e.attr("name").map(str::to_string).ok_or(format!("<{item}> without name in <{section}>")))
                .collect()
        };
        let mut variables = vec![];
        for (i, e) in root.child("ModelVariables").map_or(&[][..], |s| &s.children[..]).iter().enumerate() {
            if e.name != "ScalarVariable" {
                return Err(format!("<{}> in ModelVariables", e.name));
            }
            let name = e.attr("name").ok_or("a ScalarVariable without name")?.to_string();
            let value_reference = e
                .attr("valueReference")
                .and_then(|v| v.parse().ok())
                .ok_or(format!("{name}: valueReference must be an unsigned integer"))?;
            let (ty, t) = match e.children.as_slice() {
                [t] => (Type::of(&t.name).ok_or(format!("{name}: unknown type element <{}>", t.name))?, t),
                _ => return Err(format!("{name}: a ScalarVariable needs exactly one type element")),
            };
            let number = |key: &str| -> Result<Option<f64>, Error> {
                t.attr(key).map(|x| x.parse().map_err(|_| format!("{name}: {key} {x:?} is not a number"))).transpose()
            };
            let (min, max) = (number("min")?, number("max")?);
            let derivative = t
                .attr("derivative")
                .map(|x| x.parse().map_err(|_| format!("{name}: derivative {x:?} is not a variable index")))
                .transpose()?;
            variables.push(Variable {
                index: i + 1,
                value_reference,
                description: e.attr("description").unwrap_or_default().to_string(),
                causality: e.attr("causality").unwrap_or("local").to_string(),
                variability: e.attr("variability").unwrap_or("continuous").to_string(),
                initial: e.attr("initial").map(str::to_string),
                ty,
                min,
                max,
                derivative,
                element: e.clone(),
                name,
            });
        }
        let structure = root.child("ModelStructure");
        let unknowns = |list: &str| -> Result<Vec<Unknown>, Error> {
            structure
                .and_then(|s| s.child(list))
                .map_or(&[][..], |l| &l.children[..])
                .iter()
                .map(|e| {
                    let index: usize = e
                        .attr("index")
                        .and_then(|v| v.parse().ok())
                        .filter(|i| (1..=variables.len()).contains(i))
                        .ok_or(format!("{list}: <{}> without a valid variable index", e.name))?;
                    Ok(Unknown { index, dependencies: e.attr("dependencies").map(str::to_string), element: e.clone() })
                })
                .collect()
        };
        Ok(ModelDescription {
            fmi_version: root.attr("fmiVersion").unwrap_or_default().to_string(),
            model_name: root.attr("modelName").unwrap_or_default().to_string(),
            guid: root.attr("guid").map(str::to_string),
            co_simulation: interface("CoSimulation")?,
            model_exchange: interface("ModelExchange")?,
            units: names("UnitDefinitions", "Unit")?,
            log_categories: names("LogCategories", "Category")?,
            number_of_event_indicators: root
                .attr("numberOfEventIndicators")
                .map_or(Ok(0), |n| n.parse())
                .map_err(|_| "numberOfEventIndicators must be an unsigned integer".to_string())?,
            outputs: unknowns("Outputs")?,
            derivatives: unknowns("Derivatives")?,
            initial_unknowns: unknowns("InitialUnknowns")?,
            default_experiment: root.child("DefaultExperiment").cloned(),
            variables,
            root,
        })
    }

    /// The modelIdentifier (of CoSimulation, else of ModelExchange; "" if neither).
    pub fn model_identifier(&self) -> &str {
        self.co_simulation.as_ref().or(self.model_exchange.as_ref()).map_or("", |i| i.model_identifier.as_str())
    }

    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The value reference of the variable called `name`, for a caller whose names are fixed in
    /// its own code (a host wiring a loop, a test): there a missing name is a bug, so this panics,
    /// naming the model.
    pub fn vr(&self, name: &str) -> u32 {
        self.variable(name).unwrap_or_else(|| panic!("{} has no variable {name}", self.model_identifier())).value_reference
    }

    /// The value references of the outputs of type `ty`, in description order.
    pub fn outputs_of(&self, ty: Type) -> Vec<u32> {
        self.variables.iter().filter(|v| v.ty == ty && v.causality == "output").map(|v| v.value_reference).collect()
    }

    /// The variable at a 1-based ModelStructure index.
    pub fn at(&self, index: usize) -> &Variable {
        &self.variables[index - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}">
  <CoSimulation modelIdentifier="M" canGetAndSetFMUstate="true"/>
  <UnitDefinitions><Unit name="m"/></UnitDefinitions>
  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment stopTime="3"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="1" causality="output" description="a &lt; b"><Real unit="m" max="0.5" derivative="2"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_the_typed_view() {
        let md = ModelDescription::parse(XML).unwrap();
        assert_eq!(md.guid.as_deref(), Some("{g}"));
        assert_eq!(md.model_identifier(), "M");
        assert!(md.co_simulation.as_ref().unwrap().flag("canGetAndSetFMUstate"));
        assert!(md.model_exchange.is_none());
        assert_eq!(md.units, ["m"]);
        assert_eq!(md.log_categories, ["logAll"]);
        let x = md.variable("x").unwrap();
        assert_eq!((x.index, x.value_reference, x.ty, x.variability.as_str()), (1, 1, Type::Real, "continuous"));
        assert_eq!(x.description, "a < b");
        assert_eq!(x.unit(), Some("m"));
        assert_eq!((x.min, x.max, x.derivative), (None, Some(0.5), Some(2)));
        assert_eq!(md.vr("k"), 2);
        assert_eq!(md.outputs_of(Type::Real), [1]);
        assert_eq!(md.number_of_event_indicators, 0);
        let k = md.variable("k").unwrap();
        assert_eq!((k.causality.as_str(), k.start()), ("parameter", Some("3")));
        assert_eq!(md.outputs[0].index, 1);
        assert_eq!(md.outputs[0].dependencies.as_deref(), Some(""));
        assert_eq!(md.default_experiment.as_ref().unwrap().attr("stopTime"), Some("3"));
    }

    #[test]
    fn refuses_what_it_cannot_read() {
        for (bad, why) in [
            (XML.replace("valueReference=\"2\"", "valueReference=\"-2\""), "valueReference"),
            (XML.replace("<Integer start=\"3\"/>", ""), "type element"),
            (XML.replace("index=\"1\"", "index=\"7\""), "index"),
            (XML.replace("max=\"0.5\"", "max=\"half\""), "max \"half\" is not a number"),
            (XML.replace("derivative=\"2\"", "derivative=\"x\""), "not a variable index"),
            (XML.replace("guid=", "numberOfEventIndicators=\"-1\" guid="), "numberOfEventIndicators"),
            (XML.replace("</ModelVariables>", ""), "expected `</ModelVariables>`"),
            (XML.replace("fmiModelDescription", "fmiModel"), "fmiModelDescription"),
        ] {
            let err = ModelDescription::parse(&bad).unwrap_err();
            assert!(err.contains(why), "{err:?} should mention {why}");
        }
    }
}
