//! The master contract, `cosim/contract.json`, the file the Python master reads too: the
//! outputs a master records, the wiring between the two FMUs, the experiment's names and
//! thresholds and the summary figures. It is embedded at compile time (so the binary does not
//! depend on where it runs) and read once, on first use.

use serde_json::{Map, Value};
use std::sync::OnceLock;

/// The contract's text, as built into this binary.
pub const TEXT: &str = include_str!("../../cosim/contract.json");

/// Which FMU a name belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Plant,
    Controller,
}

impl Role {
    pub const ALL: [Role; 2] = [Role::Plant, Role::Controller];

    /// `plant` or `controller`: the prefix of the role's signals and its instance name.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }
}

/// `ROLE.NAME`: a variable of one of the two FMUs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signal {
    pub role: Role,
    pub name: String,
}

impl Signal {
    pub fn parse(text: &str) -> Result<Self, String> {
        let role = match text.split_once('.') {
            Some(("plant", n)) if !n.is_empty() => Role::Plant,
            Some(("controller", n)) if !n.is_empty() => Role::Controller,
            _ => return Err(format!("'{text}' is not plant.NAME or controller.NAME")),
        };
        let name = text.split_once('.').map_or("", |(_, n)| n).to_string();
        Ok(Signal { role, name })
    }
}

impl std::fmt::Display for Signal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.role.name(), self.name)
    }
}

/// One connection: an output of one FMU set as an input of the other at every exchange.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Link {
    pub from: Signal,
    pub to: Signal,
}

/// One summary figure: max |signal| over the recorded samples (only those away from the dead
/// centres if `away_from_dead_centres`), printed as `label = value unit` with value = figure ×
/// `scale` to `decimals` places.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub name: String,
    pub label: String,
    pub signal: Signal,
    pub scale: f64,
    pub unit: String,
    pub decimals: usize,
    pub away_from_dead_centres: bool,
    /// (label, variable): a limit read after initialization and printed beside the figure.
    pub limit: Option<(String, Signal)>,
}

impl Figure {
    /// `value × scale` to the figure's decimals, then its unit (NaN as `nan`).
    pub fn text(&self, value: f64) -> String {
        let v = value * self.scale;
        let number = if v.is_nan() {
            "nan".to_string()
        } else {
            format!("{v:.*}", self.decimals)
        };
        if self.unit.is_empty() {
            number
        } else {
            format!("{number} {}", self.unit)
        }
    }
}

/// The contract.
#[derive(Debug, Clone, PartialEq)]
pub struct Contract {
    /// The exchange orders a master offers, and the default.
    pub orders: Vec<String>,
    pub default_order: String,
    pub plant_outputs: Vec<String>,
    pub controller_outputs: Vec<String>,
    pub wiring: Vec<Link>,
    pub time_column: String,
    pub time_unit: String,
    /// Turned on with fmi2SetDebugLogging where the FMU declares them.
    pub log_categories: Vec<String>,
    pub default_start_time: f64,
    /// Set to the master's step unless the case sets it (the controller's `T_s`).
    pub step_size_parameter: Signal,
    /// Read after fmi2EnterInitializationMode when the case gives no stop time (the
    /// controller's `profile_duration`).
    pub stop_time_variable: Signal,
    /// A stop time must lie within this fraction of a step of t0 + n h.
    pub whole_steps_tolerance: f64,
    pub dead_centre_signal: Signal,
    pub dead_centre_margin_deg: f64,
    pub figures: Vec<Figure>,
}

fn field<'a>(obj: &'a Map<String, Value>, key: &str) -> Result<&'a Value, String> {
    obj.get(key).ok_or_else(|| format!("no '{key}'"))
}

fn object<'a>(obj: &'a Map<String, Value>, key: &str) -> Result<&'a Map<String, Value>, String> {
    field(obj, key)?
        .as_object()
        .ok_or_else(|| format!("'{key}' is not an object"))
}

fn text(obj: &Map<String, Value>, key: &str) -> Result<String, String> {
    field(obj, key)?
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| format!("'{key}' is not a text"))
}

fn number(obj: &Map<String, Value>, key: &str) -> Result<f64, String> {
    field(obj, key)?
        .as_f64()
        .ok_or_else(|| format!("'{key}' is not a number"))
}

fn texts(obj: &Map<String, Value>, key: &str) -> Result<Vec<String>, String> {
    field(obj, key)?
        .as_array()
        .ok_or_else(|| format!("'{key}' is not a list"))?
        .iter()
        .map(|v| {
            v.as_str()
                .map(str::to_string)
                .ok_or_else(|| format!("'{key}' holds {v}, not a text"))
        })
        .collect()
}

fn signal(obj: &Map<String, Value>, key: &str) -> Result<Signal, String> {
    Signal::parse(&text(obj, key)?).map_err(|e| format!("'{key}': {e}"))
}

fn figure(v: &Value) -> Result<Figure, String> {
    let f = v.as_object().ok_or("a figure is not an object")?;
    let name = text(f, "name")?;
    let away = match f.get("where").and_then(Value::as_str) {
        None => false,
        Some("away_from_dead_centres") => true,
        Some(w) => return Err(format!("figure {name}: unknown where = '{w}'")),
    };
    let limit = match f.get("limit") {
        None => None,
        Some(l) => {
            let l = l
                .as_object()
                .ok_or(format!("figure {name}: 'limit' is not an object"))?;
            Some((text(l, "label")?, signal(l, "variable")?))
        }
    };
    let decimals = number(f, "decimals")?;
    if !(0.0..=17.0).contains(&decimals) || decimals.fract() != 0.0 {
        return Err(format!("figure {name}: decimals = {decimals}"));
    }
    Ok(Figure {
        label: text(f, "label")?,
        signal: signal(f, "signal")?,
        scale: number(f, "scale")?,
        unit: text(f, "unit")?,
        decimals: decimals as usize,
        away_from_dead_centres: away,
        limit,
        name,
    })
}

impl Contract {
    /// Reads the contract from its JSON text.
    pub fn parse(json: &str) -> Result<Self, String> {
        let inner = || -> Result<Contract, String> {
            let root: Value = serde_json::from_str(json).map_err(|e| e.to_string())?;
            let root = root.as_object().ok_or("not a JSON object")?;
            let outputs = object(root, "outputs")?;
            let wiring = field(root, "wiring")?
                .as_array()
                .ok_or("'wiring' is not a list")?
                .iter()
                .map(|l| {
                    let l = l.as_object().ok_or("a link is not an object")?;
                    Ok(Link {
                        from: signal(l, "from")?,
                        to: signal(l, "to")?,
                    })
                })
                .collect::<Result<Vec<_>, String>>()?;
            let time = object(root, "time")?;
            let experiment = object(root, "experiment")?;
            let dead = object(root, "dead_centres")?;
            let figures = field(root, "figures")?
                .as_array()
                .ok_or("'figures' is not a list")?
                .iter()
                .map(figure)
                .collect::<Result<Vec<_>, String>>()?;
            let orders = object(root, "orders")?;
            let c = Contract {
                orders: texts(orders, "choices")?,
                default_order: text(orders, "default")?,
                plant_outputs: texts(outputs, "plant")?,
                controller_outputs: texts(outputs, "controller")?,
                wiring,
                time_column: text(time, "column")?,
                time_unit: text(time, "unit")?,
                log_categories: texts(root, "log_categories")?,
                default_start_time: number(experiment, "start_time")?,
                step_size_parameter: signal(experiment, "step_size_parameter")?,
                stop_time_variable: signal(experiment, "stop_time_variable")?,
                whole_steps_tolerance: number(experiment, "whole_steps_tolerance")?,
                dead_centre_signal: signal(dead, "signal")?,
                dead_centre_margin_deg: number(dead, "margin_deg")?,
                figures,
            };
            c.check()?;
            Ok(c)
        };
        inner().map_err(|e| format!("cosim/contract.json: {e}"))
    }

    /// Every wired output and every figure's signal must be a recorded output; the default
    /// order one of the orders.
    fn check(&self) -> Result<(), String> {
        if !self.orders.contains(&self.default_order) {
            return Err(format!(
                "the default order '{}' is not among {:?}",
                self.default_order, self.orders
            ));
        }
        for l in &self.wiring {
            if l.from.role == l.to.role {
                return Err(format!("{} -> {} wires an FMU to itself", l.from, l.to));
            }
            if self.column(&l.from).is_none() {
                return Err(format!("{} is wired but not recorded", l.from));
            }
        }
        for s in self
            .figures
            .iter()
            .map(|f| &f.signal)
            .chain([&self.dead_centre_signal])
        {
            if self.column(s).is_none() {
                return Err(format!("{s} is not recorded"));
            }
        }
        Ok(())
    }

    /// The outputs recorded from `role`, in the contract's order.
    pub fn outputs(&self, role: Role) -> &[String] {
        match role {
            Role::Plant => &self.plant_outputs,
            Role::Controller => &self.controller_outputs,
        }
    }

    /// Recorded signals per sample: the plant's outputs, then the controller's (time is not
    /// stored: t_k = t0 + k h).
    pub fn width(&self) -> usize {
        self.plant_outputs.len() + self.controller_outputs.len()
    }

    /// Index of a recorded signal in a sample.
    pub fn column(&self, s: &Signal) -> Option<usize> {
        let i = self.outputs(s.role).iter().position(|n| *n == s.name)?;
        Some(match s.role {
            Role::Plant => i,
            Role::Controller => self.plant_outputs.len() + i,
        })
    }

    /// CSV columns: the time, then `plant.<output>`, then `controller.<output>`.
    pub fn column_names(&self) -> Vec<String> {
        let mut names = vec![self.time_column.clone()];
        for role in Role::ALL {
            names.extend(
                self.outputs(role)
                    .iter()
                    .map(|n| format!("{}.{n}", role.name())),
            );
        }
        names
    }

    /// The links from `from` to `to`: (index among `from`'s outputs, input of `to`).
    pub fn links(&self, from: Role, to: Role) -> Vec<(usize, &str)> {
        self.wiring
            .iter()
            .filter(|l| l.from.role == from && l.to.role == to)
            .filter_map(|l| {
                let i = self.outputs(from).iter().position(|n| *n == l.from.name)?;
                Some((i, l.to.name.as_str()))
            })
            .collect()
    }

    /// Number of communication steps from `t0` to `stop` with step `h`: round((stop − t0)/h),
    /// half to even, which must land on `stop` within the contract's fraction of h (steps are
    /// counted, t_k = t0 + k h, never summed).
    pub fn steps(&self, t0: f64, stop: f64, h: f64) -> Result<usize, String> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(format!("step_size = {h} must be positive and finite"));
        }
        let n = ((stop - t0) / h).round_ties_even();
        if !(1.0..1e12).contains(&n) || (t0 + n * h - stop).abs() > self.whole_steps_tolerance * h {
            return Err(format!(
                "stop_time - start_time = {} s is not a whole number of steps of {h} s",
                stop - t0
            ));
        }
        Ok(n as usize)
    }
}

/// The contract built into this binary.
pub fn contract() -> &'static Contract {
    static CONTRACT: OnceLock<Contract> = OnceLock::new();
    CONTRACT.get_or_init(|| Contract::parse(TEXT).unwrap_or_else(|e| panic!("{e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_contract_reads() {
        let c = contract();
        assert_eq!(c.plant_outputs[..2], ["x", "v"]);
        assert_eq!(c.controller_outputs[0], "F");
        assert_eq!(c.links(Role::Plant, Role::Controller), [(0, "x"), (1, "v")]);
        assert_eq!(c.links(Role::Controller, Role::Plant), [(0, "F")]);
        assert_eq!(c.column_names()[0], "time");
        assert_eq!(c.column_names().len(), 1 + c.width());
        assert_eq!(c.step_size_parameter.to_string(), "controller.T_s");
        assert_eq!(
            c.stop_time_variable.to_string(),
            "controller.profile_duration"
        );
    }

    #[test]
    fn the_dead_centre_figure_names_its_margin() {
        let c = contract();
        for f in c.figures.iter().filter(|f| f.away_from_dead_centres) {
            let margin = format!(">= {} deg from dead centres", c.dead_centre_margin_deg);
            assert!(f.label.contains(&margin), "{}: {margin}", f.label);
        }
    }

    #[test]
    fn figures_print_to_their_decimals() {
        let f = &contract().figures[0];
        assert_eq!(
            (f.name.as_str(), f.text(37.72056e-6)),
            ("peak_x", "37.7206 um".into())
        );
        assert_eq!(f.text(f64::NAN), "nan um");
    }

    #[test]
    fn a_wired_output_must_be_recorded() {
        let bad = TEXT.replace(r#""from": "plant.v""#, r#""from": "plant.w""#);
        let e = Contract::parse(&bad).unwrap_err();
        assert!(e.contains("plant.w is wired but not recorded"), "{e}");
        assert!(Signal::parse("shuttle.x").is_err());
        assert!(Signal::parse("plant.").is_err());
    }

    #[test]
    fn steps_are_counted_like_the_python_master() {
        let c = contract();
        assert_eq!(c.steps(0.0, 1.2e-4, 2e-8), Ok(6000));
        assert_eq!(c.steps(0.0, 1.5e-4, 2e-8), Ok(7500));
        assert!(c.steps(0.0, 1.5e-4, 7e-9).is_err());
        assert!(c.steps(0.0, 0.0, 1e-8).is_err());
        assert!(c.steps(0.0, 1.0, 0.0).is_err());
    }
}
