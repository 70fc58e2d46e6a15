//! A case: the plant's and the controller's parameters (variable name → JSON value), and the
//! actuator's when the case runs one (its `actuator` section: three FMUs), the communication
//! step, start and stop time and an optional tolerance — the JSON file every master of this
//! product reads (`cases/case1.json`, `cases/case1_coil.json`) — and overrides given on the
//! command line.

use crate::contract::Role;
use serde_json::{Map, Value};
use std::path::Path;

/// Which FMU an override is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    Plant,
    Controller,
    /// The controller and the model it models: the plant for a mechanism parameter, the
    /// actuator for a coil parameter (the contract's `mismatch.actuator_parameters`).
    Both,
    /// The actuator (an assignment adds it to a case without one).
    Actuator,
}

/// One `FMU.NAME=VALUE` assignment.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    pub target: Target,
    pub name: String,
    pub value: Value,
}

impl Assignment {
    /// Parses `plant.c=2e-7`, `controller.profile=rise 10us to 60deg`, `both.h=1e-6`,
    /// `actuator.drive=voltage`. The value is JSON when it parses as JSON (numbers, true/false,
    /// quoted text), else the text itself.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "expected plant.NAME=VALUE, controller.NAME=VALUE, both.NAME=VALUE or actuator.NAME=VALUE, got '{text}'"
            )
        };
        let (target, value) = text.split_once('=').ok_or_else(bad)?;
        let (fmu, name) = target.split_once('.').ok_or_else(bad)?;
        let target = match fmu {
            "plant" => Target::Plant,
            "controller" => Target::Controller,
            "both" => Target::Both,
            "actuator" => Target::Actuator,
            _ => return Err(bad()),
        };
        if name.is_empty() {
            return Err(bad());
        }
        let value =
            serde_json::from_str(value).unwrap_or_else(|_| Value::String(value.to_string()));
        Ok(Assignment {
            target,
            name: name.to_string(),
            value,
        })
    }
}

/// A case, as read from its file (or built from defaults and overrides).
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The file's `name`, else its stem.
    pub name: String,
    /// Plant parameters, in the file's order.
    pub plant: Map<String, Value>,
    /// Controller parameters, in the file's order.
    pub controller: Map<String, Value>,
    /// The actuator's parameters when the case has an actuator section (the contract's
    /// `actuator`: three FMUs, the actuator between the controller and the plant).
    pub actuator: Option<Map<String, Value>>,
    /// Communication step [s]; `None`: the controller's DefaultExperiment.
    pub step_size: Option<f64>,
    /// Start time [s] (default: the contract's, 0).
    pub start_time: f64,
    /// Stop time [s]; `None`: start time + the controller FMU's `profile_duration`.
    pub stop_time: Option<f64>,
    /// Tolerance passed to `fmi2SetupExperiment`; `None`: the FMU's own default.
    pub tolerance: Option<f64>,
    /// The exchange order at a communication point (the contract's `orders`).
    pub order: String,
    /// The shared mechanism parameters the case says differ on purpose (its `mismatch` list).
    pub mismatch: Vec<String>,
    /// The plant's steps per communication step (the contract's input_derivatives), >= 1.
    pub substeps: usize,
}

impl Default for Case {
    fn default() -> Self {
        Case {
            name: "case".to_string(),
            plant: Map::new(),
            controller: Map::new(),
            actuator: None,
            step_size: None,
            start_time: crate::contract::contract().default_start_time,
            stop_time: None,
            tolerance: None,
            order: crate::contract::contract().default_order.clone(),
            mismatch: Vec::new(),
            substeps: 1,
        }
    }
}

/// The case's `mismatch` list: names of the contract's shared parameters, else an error naming
/// the entry.
fn mismatch(obj: &Map<String, Value>) -> Result<Vec<String>, String> {
    let c = crate::contract::contract();
    let key = &c.mismatch_key;
    let known: Vec<&str> = (c.shared_parameters.iter())
        .chain(&c.actuator_shared_parameters)
        .map(String::as_str)
        .collect();
    let value = match obj.get(key) {
        None | Some(Value::Null) => return Ok(Vec::new()),
        Some(v) => v,
    };
    let json = |v: &Value| serde_json::to_string(v).unwrap_or_default();
    let Value::Array(items) = value else {
        return Err(format!(
            "case: '{key}' must be a list of shared parameters ({}), got {}",
            known.join(", "),
            json(value)
        ));
    };
    items
        .iter()
        .map(|item| match item.as_str() {
            Some(n) if known.contains(&n) => Ok(n.to_string()),
            other => Err(format!(
                "case: '{key}': {} is not a parameter the controller shares with the plant or the actuator{}; they are: {}",
                json(item),
                other.map_or(String::new(), |n| crate::contract::did_you_mean(n, &known)),
                known.join(", ")
            )),
        })
        .collect()
}

fn number(obj: &Map<String, Value>, key: &str) -> Result<Option<f64>, String> {
    match obj.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(v) => v
            .as_f64()
            .map(Some)
            .ok_or_else(|| format!("case: '{key}' must be a number, got {v}")),
    }
}

fn parameters(obj: &Map<String, Value>, key: &str) -> Result<Map<String, Value>, String> {
    match obj.get(key) {
        None => Ok(Map::new()),
        Some(Value::Object(m)) => Ok(m.clone()),
        Some(v) => Err(format!(
            "case: '{key}' must be an object of name: value, got {v}"
        )),
    }
}

impl Case {
    /// Reads a case file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            let reason = e.to_string();
            let reason = reason
                .split(" (os error")
                .next()
                .unwrap_or(&reason)
                .to_string();
            format!("cannot read the case file {}: {reason}", path.display())
        })?;
        let stem = path
            .file_stem()
            .map_or("case".into(), |s| s.to_string_lossy().into_owned());
        Self::from_json(&text, &stem).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses the text of a case file; `default_name` when it has no `name`.
    pub fn from_json(text: &str, default_name: &str) -> Result<Self, String> {
        let value: Value =
            serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
        let Value::Object(obj) = value else {
            return Err("a case must be a JSON object".into());
        };
        let keys: Vec<&str> = crate::contract::contract()
            .case_keys
            .iter()
            .map(String::as_str)
            .collect();
        if let Some(key) = obj.keys().find(|k| !keys.contains(&k.as_str())) {
            return Err(format!(
                "case: unknown key '{key}'{}; a case has: {}",
                crate::contract::did_you_mean(key, &keys),
                keys.join(", ")
            ));
        }
        Ok(Case {
            name: obj
                .get("name")
                .and_then(Value::as_str)
                .unwrap_or(default_name)
                .to_string(),
            plant: parameters(&obj, "plant")?,
            controller: parameters(&obj, "controller")?,
            actuator: match obj.get(&crate::contract::contract().actuator_case_key) {
                None => None,
                Some(_) => Some(parameters(
                    &obj,
                    &crate::contract::contract().actuator_case_key,
                )?),
            },
            step_size: number(&obj, "step_size")?,
            start_time: number(&obj, "start_time")?
                .unwrap_or(crate::contract::contract().default_start_time),
            stop_time: number(&obj, "stop_time")?,
            tolerance: number(&obj, "tolerance")?,
            order: match obj.get("order") {
                None | Some(Value::Null) => crate::contract::contract().default_order.clone(),
                Some(Value::String(o)) => Self::check_order(o)?,
                Some(v) => return Err(format!("case: 'order' must be a text, got {v}")),
            },
            mismatch: mismatch(&obj)?,
            substeps: match obj.get("substeps") {
                None | Some(Value::Null) => 1,
                Some(v) => Self::check_substeps(v.as_f64().unwrap_or(f64::NAN))
                    .map_err(|e| format!("case: {e}, got {v}"))?,
            },
        })
    }

    /// `n` as a number of plant sub-steps: a whole number >= 1.
    pub fn check_substeps(n: f64) -> Result<usize, String> {
        if n.fract() == 0.0 && (1.0..=1e6).contains(&n) {
            Ok(n as usize)
        } else {
            Err("substeps must be a whole number >= 1".to_string())
        }
    }

    /// `order` if the contract offers it.
    pub fn check_order(order: &str) -> Result<String, String> {
        let orders = &crate::contract::contract().orders;
        if orders.iter().any(|o| o == order) {
            Ok(order.to_string())
        } else {
            Err(format!("order '{order}' is none of {}", orders.join(", ")))
        }
    }

    /// Applies one override (a name already set keeps its place, a new one goes last); an
    /// actuator's adds the actuator section to a case without one.
    pub fn apply(&mut self, a: &Assignment) {
        let maps = match a.target {
            Target::Plant => vec![&mut self.plant],
            Target::Controller => vec![&mut self.controller],
            // The controller and the model the name belongs to (the contract's both.NAME).
            Target::Both
                if crate::contract::contract()
                    .actuator_shared_parameters
                    .contains(&a.name) =>
            {
                vec![
                    &mut self.controller,
                    self.actuator.get_or_insert_with(Map::new),
                ]
            }
            Target::Both => vec![&mut self.plant, &mut self.controller],
            Target::Actuator => vec![self.actuator.get_or_insert_with(Map::new)],
        };
        for map in maps {
            map.insert(a.name.clone(), a.value.clone());
        }
    }

    /// The FMUs the case runs: plant and controller, and the actuator with an actuator section.
    pub fn roles(&self) -> &'static [Role] {
        Role::of(self.actuator.is_some())
    }

    /// The parameters the case sets on the FMU of `role` (none on an actuator it does not run).
    pub fn parameters(&self, role: Role) -> &Map<String, Value> {
        static NONE: std::sync::LazyLock<Map<String, Value>> = std::sync::LazyLock::new(Map::new);
        match role {
            Role::Plant => &self.plant,
            Role::Controller => &self.controller,
            Role::Actuator => self.actuator.as_ref().unwrap_or(&NONE),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_actuator_section_makes_a_three_fmu_case() {
        let c = Case::from_json(r#"{"plant": {}, "actuator": {"drive": "voltage"}}"#, "c").unwrap();
        assert_eq!(c.roles(), Role::ALL);
        assert_eq!(c.parameters(Role::Actuator)["drive"], "voltage");
        // an empty section runs the actuator with its defaults
        let c = Case::from_json(r#"{"actuator": {}}"#, "c").unwrap();
        assert_eq!(c.roles(), Role::ALL);
        let mut two = Case::from_json(r#"{"plant": {}}"#, "c").unwrap();
        assert_eq!(two.roles(), Role::PAIR);
        assert!(two.parameters(Role::Actuator).is_empty());
        // an actuator's assignment adds it
        two.apply(&Assignment::parse("actuator.R_coil=20").unwrap());
        assert_eq!(two.roles(), Role::ALL);
        assert_eq!(two.parameters(Role::Actuator)["R_coil"], 20);
        let e = Case::from_json(r#"{"actuator": [1]}"#, "c").unwrap_err();
        assert_eq!(
            e,
            "case: 'actuator' must be an object of name: value, got [1]"
        );
    }

    #[test]
    fn assignments_take_json_values_else_text() {
        let a = Assignment::parse("plant.r=1e-4").unwrap();
        assert_eq!((a.target, a.name.as_str()), (Target::Plant, "r"));
        assert_eq!(a.value, Value::from(1e-4));
        let p = Assignment::parse("controller.profile=rise 10us to 60deg; dwell 1us").unwrap();
        assert_eq!(p.value, Value::from("rise 10us to 60deg; dwell 1us"));
        let b = Assignment::parse("both.sampled_data_compensation=false").unwrap();
        assert_eq!((b.target, b.value), (Target::Both, Value::Bool(false)));
        assert!(Assignment::parse("plant=3").is_err());
        assert!(Assignment::parse("other.x=3").is_err());
        let a = Assignment::parse("actuator.drive=voltage").unwrap();
        assert_eq!(
            (a.target, a.value),
            (Target::Actuator, Value::from("voltage"))
        );
        assert!(Assignment::parse("plant.=3").is_err());
    }

    #[test]
    fn a_misspelt_key_is_refused_with_the_nearest() {
        let e = Case::from_json(r#"{"stepsize": 2e-8}"#, "k").unwrap_err();
        assert!(
            e.starts_with(
                "case: unknown key 'stepsize' (did you mean step_size or substeps?); a case has: name, description,"
            ),
            "{e}"
        );
    }

    #[test]
    fn a_declared_mismatch_names_shared_parameters_only() {
        let c =
            Case::from_json(r#"{"mismatch": ["r", "stiffness_model", "L_coil"]}"#, "m").unwrap();
        assert_eq!(c.mismatch, ["r", "stiffness_model", "L_coil"]);
        let e = Case::from_json(r#"{"mismatch": ["stifness_model"]}"#, "m").unwrap_err();
        assert!(
            e.starts_with("case: 'mismatch': \"stifness_model\" is not a parameter the controller shares with the plant or the actuator (did you mean stiffness_model?); they are: m, c, E"),
            "{e}"
        );
        let e = Case::from_json(r#"{"mismatch": "r"}"#, "m").unwrap_err();
        assert!(e.starts_with("case: 'mismatch' must be a list"), "{e}");
        let e = Case::from_json(r#"{"mismatch": ["Kp"]}"#, "m").unwrap_err();
        assert!(
            e.contains("\"Kp\" is not a parameter the controller shares with the plant or the actuator; they are"),
            "{e}"
        );
    }

    #[test]
    fn a_case_keeps_the_file_order_and_overrides_replace_in_place() {
        let mut c = Case::from_json(
            r#"{"plant": {"r": 1e-4, "l": 4e-4}, "controller": {"profile": "case2"},
                "step_size": 2e-8, "stop_time": 1.5e-4}"#,
            "x",
        )
        .unwrap();
        assert_eq!(c.name, "x");
        c.apply(&Assignment::parse("both.r=5e-5").unwrap());
        let keys: Vec<_> = c.plant.keys().cloned().collect();
        assert_eq!(keys, ["r", "l"]);
        assert_eq!(c.controller.keys().collect::<Vec<_>>(), ["profile", "r"]);
        assert_eq!(c.controller["profile"], "case2");
        assert!(c.actuator.is_none());
        // a coil parameter: the actuator (added) and the controller, not the plant
        c.apply(&Assignment::parse("both.L_coil=2e-5").unwrap());
        assert_eq!(c.actuator.as_ref().unwrap()["L_coil"], 2e-5);
        assert_eq!(c.controller["L_coil"], 2e-5);
        assert!(!c.plant.contains_key("L_coil"));
    }
}
