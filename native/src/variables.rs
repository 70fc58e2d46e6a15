//! The variables of an FMU by name: value reference, type, causality, unit and, for
//! Enumerations, the item names of the declared type. [`crate::model_description`] reads them
//! from the model description.

use serde_json::Value;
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

    /// The variable `name`, or an error that names the nearest parameters.
    pub fn get(&self, model: &str, name: &str) -> Result<&Variable, String> {
        self.by_name
            .get(name)
            .ok_or_else(|| format!("{model} has no variable '{name}'"))
    }

    /// The parameters a case may set, sorted.
    pub fn parameters(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .by_name
            .values()
            .filter(|v| v.causality == Causality::Parameter)
            .map(|v| v.name.as_str())
            .collect();
        names.sort();
        names
    }

    /// The one-line message for a name `role` (plant, controller) has not as a parameter: the
    /// nearest parameter names, then all of them (never its outputs).
    pub fn unknown_parameter(&self, model: &str, role: &str, name: &str) -> String {
        let names = self.parameters();
        if let Some(var) = self.by_name.get(name) {
            let what = match var.causality {
                Causality::Output => "an output",
                Causality::CalculatedParameter => "a calculated parameter",
                Causality::Input => "an input",
                _ => "a local variable",
            };
            return format!(
                "{role}.{name} is {what} of {model}, not a parameter; its parameters: {}",
                names.join(", ")
            );
        }
        format!(
            "{role}.{name}: {model} has no parameter '{name}'{}; its parameters: {}",
            crate::contract::did_you_mean(name, &names),
            names.join(", ")
        )
    }

    /// An error unless `value` fits the variable `name` by its type, as [`crate::slave::Slave::set`]
    /// will call it: a case's and the command line's values, before instantiation. `wired`: the
    /// inputs the master sets itself.
    pub fn check_value(
        &self,
        model: &str,
        role: &str,
        name: &str,
        value: &Value,
        wired: &[&str],
    ) -> Result<(), String> {
        let settable =
            |v: &Variable| matches!(v.causality, Causality::Parameter | Causality::Input);
        let var = match self.by_name.get(name) {
            Some(v) if wired.contains(&name) => {
                let _ = v;
                return Err(format!(
                    "{role}.{name} is an input the master sets at every step from another FMU; its parameters: {}",
                    self.parameters().join(", ")
                ));
            }
            Some(v) if settable(v) => v,
            _ => return Err(self.unknown_parameter(model, role, name)),
        };
        let shown = match value {
            Value::String(s) => format!("'{s}'"),
            other => other.to_string(),
        };
        let at = format!("{role}.{name} = {shown}");
        let whole = |v: &Value| {
            !v.is_boolean()
                && v.as_f64()
                    .is_some_and(|x| x.fract() == 0.0 && x.is_finite())
        };
        let number = |t: &str| t.trim().parse::<f64>().ok();
        match var.kind {
            Kind::Real => match value {
                Value::Number(_) | Value::Bool(_) => Ok(()),
                Value::String(t) if number(t).is_some() => Ok(()),
                Value::String(t) => {
                    let fixed = t.trim().replace(',', ".");
                    let hint = if t.contains(',') && number(&fixed).is_some() {
                        format!(" (did you mean {fixed}? the decimal point is '.')")
                    } else {
                        String::new()
                    };
                    Err(format!("{at}: not a number; {name} is a Real{hint}"))
                }
                _ => Err(format!("{at}: not a number; {name} is a Real")),
            },
            Kind::Integer if !whole(value) => {
                Err(format!("{at}: {name} is an Integer, give a whole number"))
            }
            Kind::Enumeration => {
                let listed: Vec<String> = var
                    .items
                    .iter()
                    .map(|(n, v)| format!("{n} ({v})"))
                    .collect();
                match value {
                    Value::String(item) if !var.items.iter().any(|(n, _)| n == item) => {
                        let items: Vec<&str> = var.items.iter().map(|(n, _)| n.as_str()).collect();
                        Err(format!(
                            "{at}: not an item of {name}{}; its items: {}",
                            crate::contract::did_you_mean(item, &items),
                            listed.join(", ")
                        ))
                    }
                    Value::String(_) => Ok(()),
                    v if whole(v) => Ok(()),
                    _ => Err(format!(
                        "{at}: {name} is an Enumeration, give one of its items: {}",
                        listed.join(", ")
                    )),
                }
            }
            Kind::Boolean => match value {
                Value::Bool(_) => Ok(()),
                Value::Number(n) if n.as_f64() == Some(0.0) || n.as_f64() == Some(1.0) => Ok(()),
                _ => Err(format!("{at}: {name} is a Boolean, give true or false")),
            },
            _ => Ok(()),
        }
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
