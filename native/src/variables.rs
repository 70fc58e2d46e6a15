//! The variables of an FMU by name: value reference, type, unit and, for Enumerations, the item
//! names of the declared type.
//!
//! The `fmi` crate's schema gives names, value references, types and causality; it drops the
//! `unit` and `declaredType` attributes, so those are read from the raw `modelDescription.xml`.

use fmi::fmi2::schema::{
    Causality as SchemaCausality, Fmi2ModelDescription, ScalarVariableElement,
};
use std::collections::HashMap;
use xml::reader::{EventReader, XmlEvent};

/// The base type of a scalar variable, as its model description declares it (an Enumeration is
/// set through the Integer functions and here also accepts an item name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl Kind {
    /// The element name in the model description: `Real`, `Integer`, ...
    pub fn name(self) -> &'static str {
        match self {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
            Kind::Enumeration => "Enumeration",
        }
    }
}

/// The causality, reduced to what the master needs to know.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Other,
}

/// One scalar variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    /// The `unit` attribute of a Real (empty if none).
    pub unit: String,
    /// Enumeration items (name, value) of the declared type.
    pub items: Vec<(String, i32)>,
}

/// All variables of one model description, addressed by name.
#[derive(Debug, Clone, Default)]
pub struct Variables {
    by_name: HashMap<String, Variable>,
    /// Names in model-description order (for messages).
    order: Vec<String>,
}

/// What the raw XML adds to the schema: per variable its unit and declared type, and the items
/// of every Enumeration type.
#[derive(Debug, Default)]
struct Extras {
    unit: HashMap<String, String>,
    declared_type: HashMap<String, String>,
    items: HashMap<String, Vec<(String, i32)>>,
}

fn attribute<'a>(attributes: &'a [xml::attribute::OwnedAttribute], name: &str) -> Option<&'a str> {
    attributes
        .iter()
        .find(|a| a.name.local_name == name)
        .map(|a| a.value.as_str())
}

fn extras(xml_text: &str) -> Result<Extras, String> {
    let mut out = Extras::default();
    let mut simple_type: Option<String> = None;
    let mut variable: Option<String> = None;
    for event in EventReader::new(xml_text.as_bytes()) {
        let event = event.map_err(|e| format!("modelDescription.xml: {e}"))?;
        match event {
            XmlEvent::StartElement {
                name, attributes, ..
            } => match name.local_name.as_str() {
                "SimpleType" => simple_type = attribute(&attributes, "name").map(str::to_owned),
                "Item" => {
                    if let (Some(t), Some(item), Some(value)) = (
                        &simple_type,
                        attribute(&attributes, "name"),
                        attribute(&attributes, "value"),
                    ) {
                        let value = value
                            .trim()
                            .parse::<i32>()
                            .map_err(|_| format!("item '{item}' of type '{t}': bad value"))?;
                        out.items
                            .entry(t.clone())
                            .or_default()
                            .push((item.to_owned(), value));
                    }
                }
                "ScalarVariable" => variable = attribute(&attributes, "name").map(str::to_owned),
                "Real" | "Integer" | "Boolean" | "String" | "Enumeration" => {
                    if let Some(v) = &variable {
                        if let Some(unit) = attribute(&attributes, "unit") {
                            out.unit.insert(v.clone(), unit.to_owned());
                        }
                        if let Some(t) = attribute(&attributes, "declaredType") {
                            out.declared_type.insert(v.clone(), t.to_owned());
                        }
                    }
                }
                _ => {}
            },
            XmlEvent::EndElement { name } => match name.local_name.as_str() {
                "SimpleType" => simple_type = None,
                "ScalarVariable" => variable = None,
                _ => {}
            },
            _ => {}
        }
    }
    Ok(out)
}

impl Variables {
    /// The variables of `md`, completed from the raw XML text of the same model description.
    pub fn new(md: &Fmi2ModelDescription, xml_text: &str) -> Result<Self, String> {
        let extras = extras(xml_text)?;
        let mut vars = Variables::default();
        for sv in &md.model_variables.variables {
            let kind = match sv.elem {
                ScalarVariableElement::Real(_) => Kind::Real,
                ScalarVariableElement::Integer(_) => Kind::Integer,
                ScalarVariableElement::Boolean(_) => Kind::Boolean,
                ScalarVariableElement::String => Kind::String,
                ScalarVariableElement::Enumeration => Kind::Enumeration,
            };
            let causality = match sv.causality {
                SchemaCausality::Parameter => Causality::Parameter,
                SchemaCausality::Input => Causality::Input,
                SchemaCausality::Output => Causality::Output,
                _ => Causality::Other,
            };
            let items = extras
                .declared_type
                .get(&sv.name)
                .and_then(|t| extras.items.get(t))
                .cloned()
                .unwrap_or_default();
            let var = Variable {
                name: sv.name.clone(),
                vr: sv.value_reference,
                kind,
                causality,
                unit: extras.unit.get(&sv.name).cloned().unwrap_or_default(),
                items,
            };
            vars.order.push(sv.name.clone());
            vars.by_name.insert(sv.name.clone(), var);
        }
        Ok(vars)
    }

    /// Whether the model has a variable `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.by_name.contains_key(name)
    }

    /// The variable `name`, or an error that lists the known names.
    pub fn get(&self, model: &str, name: &str) -> Result<&Variable, String> {
        self.by_name.get(name).ok_or_else(|| {
            let mut known = self.order.clone();
            known.sort();
            format!(
                "{model} has no variable '{name}' (it has: {})",
                known.join(", ")
            )
        })
    }

    /// Value references of the Reals `names`, in that order; an error for a name that is not a
    /// Real of this model.
    pub fn real_vrs(&self, model: &str, names: &[&str]) -> Result<Vec<u32>, String> {
        names
            .iter()
            .map(|n| {
                let v = self.get(model, n)?;
                if v.kind == Kind::Real {
                    Ok(v.vr)
                } else {
                    Err(format!("{model}: '{n}' is a {}, not a Real", v.kind.name()))
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}">
  <TypeDefinitions>
    <SimpleType name="Law"><Enumeration>
      <Item name="exact" value="1"/><Item name="linear" value="3"/>
    </Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="2" causality="output"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="law" valueReference="18" causality="parameter" variability="fixed">
      <Enumeration declaredType="Law" start="1"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn units_and_enumeration_items_come_from_the_raw_xml() {
        let e = extras(XML).unwrap();
        assert_eq!(e.unit["x"], "m");
        assert_eq!(e.declared_type["law"], "Law");
        assert_eq!(
            e.items["Law"],
            vec![("exact".to_string(), 1), ("linear".to_string(), 3)]
        );
    }
}
