//! The variables of an FMU by name: value reference, type, causality, unit and, for
//! Enumerations, the item names of the declared type. [`crate::model_description`] reads them
//! from the model description.

use std::collections::HashMap;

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
    CalculatedParameter,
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

impl Variables {
    /// The table of `list`, in model-description order.
    pub fn from_list(list: Vec<Variable>) -> Self {
        let mut vars = Variables::default();
        for v in list {
            vars.order.push(v.name.clone());
            vars.by_name.insert(v.name.clone(), v);
        }
        vars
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
