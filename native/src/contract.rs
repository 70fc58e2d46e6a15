//! The master contract, `cosim/contract.json`, the file the Python master reads too: the
//! outputs a master records, the wiring between the plant and the controller (and the one with
//! the actuator between them, for a case with an actuator section), the experiment's names and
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
    /// The actuator between the controller and the plant, in a case with an actuator section.
    Actuator,
}

impl Role {
    /// The FMUs every case runs.
    pub const PAIR: [Role; 2] = [Role::Plant, Role::Controller];
    /// The FMUs of a case with an actuator section, in the order they are set up, initialized,
    /// stepped and terminated.
    pub const ALL: [Role; 3] = [Role::Plant, Role::Controller, Role::Actuator];

    /// The FMUs a case runs: [`Role::ALL`] with an actuator, else [`Role::PAIR`].
    pub fn of(actuator: bool) -> &'static [Role] {
        if actuator { &Role::ALL } else { &Role::PAIR }
    }

    /// `plant`, `controller` or `actuator`: the prefix of the role's signals and its instance
    /// name.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Actuator => "actuator",
        }
    }
}

/// `ROLE.NAME`: a variable of one of the FMUs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signal {
    pub role: Role,
    pub name: String,
}

impl Signal {
    pub fn parse(text: &str) -> Result<Self, String> {
        let role = match text.split_once('.') {
            Some((role, n)) if !n.is_empty() => Role::ALL.into_iter().find(|r| r.name() == role),
            _ => None,
        }
        .ok_or_else(|| format!("'{text}' is not plant.NAME, controller.NAME or actuator.NAME"))?;
        let name = text.split_once('.').map_or("", |(_, n)| n).to_string();
        Ok(Signal { role, name })
    }
}

impl std::fmt::Display for Signal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.role.name(), self.name)
    }
}

/// One connection: an output of one FMU set as an input of another at every exchange.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Link {
    pub from: Signal,
    pub to: Signal,
}

/// One summary figure: max |signal| (max |signal − minus| when it names `minus`) over the
/// recorded samples (only those away from the dead centres if `away_from_dead_centres`), printed
/// as `label = value unit` with value = figure × `scale` to `decimals` places.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub name: String,
    pub label: String,
    pub signal: Signal,
    /// The signal subtracted from `signal` (the same unit), if any.
    pub minus: Option<Signal>,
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
    pub actuator_outputs: Vec<String>,
    /// The two-FMU wiring.
    pub wiring: Vec<Link>,
    /// The contract's `actuator`: the case key that adds the actuator, its modelIdentifier and
    /// the three-FMU wiring that replaces [`Contract::wiring`] then.
    pub actuator_case_key: String,
    pub actuator_fmu: String,
    pub actuator_wiring: Vec<Link>,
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
    /// The keys a case may have.
    pub case_keys: Vec<String>,
    /// The mechanism parameters both FMUs declare, compared after initialization.
    pub shared_parameters: Vec<String>,
    /// The coil parameters the actuator and the controller's coil design both declare, compared
    /// when the controller's `actuator_design` variable holds `actuator_design_value`.
    pub actuator_shared_parameters: Vec<String>,
    pub actuator_design: Signal,
    pub actuator_design_value: f64,
    /// The case key that lists the ones that differ on purpose.
    pub mismatch_key: String,
    pub mismatch_relative_tolerance: f64,
    pub guidance: Guidance,
    /// The contract's `input_derivatives`: the parameter whose value - 1 is the order of the
    /// derivatives the outputs carry over a step.
    pub hold: Signal,
}

/// The contract's `step_size_guidance`: the measured crank error against ω_c h per setting of
/// the controller's law, and what a master warns of.
#[derive(Debug, Clone, PartialEq)]
pub struct Guidance {
    /// Kp, Kd, Ki.
    pub gains: Vec<Signal>,
    pub law: Signal,
    pub warn_above_deg: f64,
    pub targets_deg: Vec<f64>,
    /// (setting of the law: "true" / "false", [(ω_c h, max crank error [deg])]).
    pub curves: Vec<(String, Vec<(f64, f64)>)>,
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
        minus: match f.get("minus") {
            None | Some(Value::Null) => None,
            Some(_) => Some(signal(f, "minus")?),
        },
        scale: number(f, "scale")?,
        unit: text(f, "unit")?,
        decimals: decimals as usize,
        away_from_dead_centres: away,
        limit,
        name,
    })
}

fn guidance(g: &Map<String, Value>) -> Result<Guidance, String> {
    let gains = texts(g, "gains")?
        .iter()
        .map(|t| Signal::parse(t))
        .collect::<Result<Vec<_>, _>>()?;
    if gains.len() != 3 {
        return Err("step_size_guidance.gains must name Kp, Kd, Ki".into());
    }
    let targets_deg = field(g, "targets_deg")?
        .as_array()
        .ok_or("'targets_deg' is not a list")?
        .iter()
        .map(|v| v.as_f64().ok_or(format!("targets_deg holds {v}")))
        .collect::<Result<Vec<_>, _>>()?;
    let mut curves = Vec::new();
    for (law, points) in object(g, "curves")? {
        let points = points
            .as_array()
            .ok_or(format!("curve {law} is not a list"))?
            .iter()
            .map(|p| match p.as_array().map(|a| a.as_slice()) {
                Some([a, b]) => match (a.as_f64(), b.as_f64()) {
                    (Some(a), Some(b)) if a > 0.0 && b > 0.0 => Ok((a, b)),
                    _ => Err(format!("curve {law}: {p} is not two positive numbers")),
                },
                _ => Err(format!("curve {law}: {p} is not a pair")),
            })
            .collect::<Result<Vec<_>, _>>()?;
        if points.len() < 2
            || points
                .windows(2)
                .any(|w| w[1].0 <= w[0].0 || w[1].1 < w[0].1)
        {
            return Err(format!(
                "curve {law}: at least two points, omega_c h increasing, the error non-decreasing"
            ));
        }
        curves.push((law.clone(), points));
    }
    Ok(Guidance {
        gains,
        law: signal(g, "law")?,
        warn_above_deg: number(g, "warn_above_deg")?,
        targets_deg,
        curves,
    })
}

impl Contract {
    /// Reads the contract from its JSON text.
    pub fn parse(json: &str) -> Result<Self, String> {
        let inner = || -> Result<Contract, String> {
            let root: Value = serde_json::from_str(json).map_err(|e| e.to_string())?;
            let root = root.as_object().ok_or("not a JSON object")?;
            let outputs = object(root, "outputs")?;
            let links = |obj: &Map<String, Value>| {
                field(obj, "wiring")?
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
                    .collect::<Result<Vec<_>, String>>()
            };
            let wiring = links(root)?;
            let actuator = object(root, "actuator")?;
            let actuator_wiring = links(actuator).map_err(|e| format!("actuator: {e}"))?;
            let time = object(root, "time")?;
            let experiment = object(root, "experiment")?;
            let dead = object(root, "dead_centres")?;
            let mismatch = object(root, "mismatch")?;
            let design = object(mismatch, "actuator_design")?;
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
                actuator_outputs: texts(outputs, "actuator")?,
                wiring,
                actuator_case_key: text(actuator, "case_key")?,
                actuator_fmu: text(actuator, "fmu")?,
                actuator_wiring,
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
                case_keys: texts(root, "case_keys")?,
                shared_parameters: texts(mismatch, "parameters")?,
                actuator_shared_parameters: texts(mismatch, "actuator_parameters")?,
                actuator_design: signal(design, "variable")?,
                actuator_design_value: number(design, "value")?,
                mismatch_key: text(mismatch, "case_key")?,
                mismatch_relative_tolerance: number(mismatch, "relative_tolerance")?,
                guidance: guidance(object(root, "step_size_guidance")?)?,
                hold: signal(object(root, "input_derivatives")?, "hold")?,
            };
            c.check()?;
            Ok(c)
        };
        inner().map_err(|e| format!("cosim/contract.json: {e}"))
    }

    /// Every wired output and every figure's signal must be a recorded output; the default
    /// order one of the orders; the coil design a controller variable.
    fn check(&self) -> Result<(), String> {
        if !self.orders.contains(&self.default_order) {
            return Err(format!(
                "the default order '{}' is not among {:?}",
                self.default_order, self.orders
            ));
        }
        if self.actuator_design.role != Role::Controller {
            return Err(format!(
                "mismatch.actuator_design: {} is not a controller variable",
                self.actuator_design
            ));
        }
        for l in self.wiring.iter().chain(&self.actuator_wiring) {
            if l.from.role == l.to.role {
                return Err(format!("{} -> {} wires an FMU to itself", l.from, l.to));
            }
            if self.column(&l.from).is_none() {
                return Err(format!("{} is wired but not recorded", l.from));
            }
        }
        if let Some(l) = self
            .wiring
            .iter()
            .find(|l| l.from.role == Role::Actuator || l.to.role == Role::Actuator)
        {
            return Err(format!(
                "{} -> {}: the two-FMU wiring has no actuator",
                l.from, l.to
            ));
        }
        for s in self
            .figures
            .iter()
            .flat_map(|f| std::iter::once(&f.signal).chain(f.minus.as_ref()))
            .chain([&self.dead_centre_signal])
        {
            if self.column(s).is_none() {
                return Err(format!("{s} is not recorded"));
            }
        }
        // Every case has these, with or without an actuator.
        let figure_limits = self.figures.iter().filter_map(|f| f.limit.as_ref());
        for s in self
            .figures
            .iter()
            .flat_map(|f| std::iter::once(&f.signal).chain(f.minus.as_ref()))
            .chain(figure_limits.map(|(_, v)| v))
            .chain([
                &self.dead_centre_signal,
                &self.step_size_parameter,
                &self.stop_time_variable,
                &self.hold,
                &self.guidance.law,
            ])
            .chain(&self.guidance.gains)
        {
            if s.role == Role::Actuator {
                return Err(format!(
                    "{s}: every case has it, but not every case an actuator"
                ));
            }
        }
        Ok(())
    }

    /// The outputs recorded from `role`, in the contract's order.
    pub fn outputs(&self, role: Role) -> &[String] {
        match role {
            Role::Plant => &self.plant_outputs,
            Role::Controller => &self.controller_outputs,
            Role::Actuator => &self.actuator_outputs,
        }
    }

    /// Recorded signals per sample of a two-FMU case: the plant's outputs, then the
    /// controller's (time is not stored: t_k = t0 + k h).
    pub fn width(&self) -> usize {
        self.width_of(&Role::PAIR)
    }

    /// Recorded signals per sample of a case that runs `roles`.
    pub fn width_of(&self, roles: &[Role]) -> usize {
        roles.iter().map(|&r| self.outputs(r).len()).sum()
    }

    /// The columns of `role`'s outputs in a sample: the plant's first, then the controller's,
    /// then (in a three-FMU case) the actuator's.
    pub fn columns(&self, role: Role) -> std::ops::Range<usize> {
        let start = match role {
            Role::Plant => 0,
            Role::Controller => self.plant_outputs.len(),
            Role::Actuator => self.width(),
        };
        start..start + self.outputs(role).len()
    }

    /// Index of a recorded signal in a sample.
    pub fn column(&self, s: &Signal) -> Option<usize> {
        let i = self.outputs(s.role).iter().position(|n| *n == s.name)?;
        Some(self.columns(s.role).start + i)
    }

    /// CSV columns of a two-FMU case: the time, then `plant.<output>`, then
    /// `controller.<output>`.
    pub fn column_names(&self) -> Vec<String> {
        self.column_names_of(&Role::PAIR)
    }

    /// CSV columns of a case that runs `roles`: the time, then `ROLE.<output>` role by role.
    pub fn column_names_of(&self, roles: &[Role]) -> Vec<String> {
        let mut names = vec![self.time_column.clone()];
        for &role in roles {
            names.extend(
                self.outputs(role)
                    .iter()
                    .map(|n| format!("{}.{n}", role.name())),
            );
        }
        names
    }

    /// The wiring of a case with (`actuator`) or without an actuator section.
    pub fn wiring_of(&self, actuator: bool) -> &[Link] {
        if actuator {
            &self.actuator_wiring
        } else {
            &self.wiring
        }
    }

    /// The links from `from` to `to` of the two-FMU wiring: (index among `from`'s outputs,
    /// input of `to`).
    pub fn links(&self, from: Role, to: Role) -> Vec<(usize, &str)> {
        self.links_of(false, from, to)
    }

    /// The links from `from` to `to` of the wiring of a case with (`actuator`) or without an
    /// actuator section.
    pub fn links_of(&self, actuator: bool, from: Role, to: Role) -> Vec<(usize, &str)> {
        self.wiring_of(actuator)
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
            return Err(format!(
                "step_size = {} s must be positive and finite",
                g(h, 6)
            ));
        }
        if let Some(n) = self.whole_steps(t0, stop, h) {
            return Ok(n);
        }
        let span = stop - t0;
        if !(span > 0.0 && span.is_finite()) {
            return Err(format!(
                "stop_time = {} s must lie after start_time = {} s",
                g(stop, 6),
                g(t0, 6)
            ));
        }
        let ratio = span / h;
        let mut text = format!(
            "stop_time - start_time = {} s is not a whole number of steps of {} s ({} steps)",
            g(span, 6),
            g(h, 6),
            g(ratio, 6)
        );
        let (below, above) = self.nearest_steps(t0, stop, h);
        let near: Vec<String> = [below, above]
            .into_iter()
            .flatten()
            .map(|x| {
                format!(
                    "{} s ({} steps)",
                    g(x, 6),
                    self.whole_steps(t0, stop, x).unwrap_or(0)
                )
            })
            .collect();
        if !near.is_empty() {
            text += &format!("; steps that divide it: {}", near.join(" or "));
        }
        let mut stops: Vec<f64> = [ratio.floor(), ratio.ceil()]
            .into_iter()
            .filter(|&k| k >= 1.0)
            .map(|k| t0 + k * h)
            .collect();
        stops.dedup();
        if !stops.is_empty() {
            // as many digits as tell the two apart
            let mut digits = 6;
            while stops.len() == 2 && g(stops[0], digits) == g(stops[1], digits) && digits < 17 {
                digits += 1;
            }
            let stops: Vec<String> = stops.iter().map(|&t| g(t, digits)).collect();
            text += &format!("; or a stop time of {} s", stops.join(" or "));
        }
        Err(text)
    }

    /// n with t0 + n h = stop (within the contract's tolerance), else `None`.
    pub fn whole_steps(&self, t0: f64, stop: f64, h: f64) -> Option<usize> {
        if !(h > 0.0 && h.is_finite() && (stop - t0).is_finite()) {
            return None;
        }
        let ratio = (stop - t0) / h;
        if ratio.is_nan() || ratio >= 1e12 {
            return None;
        }
        let n = ratio.round_ties_even();
        if n < 1.0 || (t0 + n * h - stop).abs() > self.whole_steps_tolerance * h {
            return None;
        }
        Some(n as usize)
    }

    /// (stop − t0) / n written with at most `digits` significant digits, if that text is a step
    /// that still makes n whole steps.
    pub fn round_step(&self, t0: f64, stop: f64, n: usize, digits: usize) -> Option<f64> {
        if n < 1 {
            return None;
        }
        let h: f64 = g((stop - t0) / n as f64, digits).parse().ok()?;
        (self.whole_steps(t0, stop, h) == Some(n)).then_some(h)
    }

    /// The nearest steps below and above `h` that divide stop − t0 and read as at most four
    /// significant digits (`None` where there is none within a factor of 2 or [`SEARCH`] step
    /// counts).
    pub fn nearest_steps(&self, t0: f64, stop: f64, h: f64) -> (Option<f64>, Option<f64>) {
        let ratio = (stop - t0) / h;
        let (mut below, mut above) = (None, None);
        let mut n = ratio.ceil().max(1.0);
        let last = (2.0 * ratio + 1.0).min(n + SEARCH);
        while below.is_none() && n <= last {
            below = self.round_step(t0, stop, n as usize, 4);
            n += 1.0;
        }
        let mut n = ratio.floor();
        let last = (ratio / 2.0).max(1.0).max(n - SEARCH);
        while above.is_none() && n >= last {
            above = self.round_step(t0, stop, n as usize, 4);
            n -= 1.0;
        }
        (below, above)
    }

    /// Whether two values of a shared parameter differ beyond the contract's tolerance.
    pub fn differs(&self, a: f64, b: f64) -> bool {
        (a - b).abs() > self.mismatch_relative_tolerance * a.abs().max(b.abs())
    }

    /// The one-line warning for (name, the value of `model` (plant or actuator), the
    /// controller's value) that differ.
    pub fn mismatch_warning(
        &self,
        model: Role,
        differences: &[(String, String, String)],
    ) -> String {
        let model = model.name();
        let parts: Vec<String> = differences
            .iter()
            .map(|(n, p, c)| format!("{model}.{n} = {p} but controller.{n} = {c}"))
            .collect();
        let names: Vec<String> = differences
            .iter()
            .map(|(n, _, _)| format!("\"{n}\""))
            .collect();
        format!(
            "the controller's model differs from the {model}: {} (set both with --set both.NAME=VALUE, or declare it in the case: \"{}\": [{}])",
            parts.join("; "),
            self.mismatch_key,
            names.join(", ")
        )
    }

    /// The one-line warning when the law's predicted crank error at ω_c h exceeds the
    /// contract's `warn_above_deg` (`law`: "true" or "false"), else `None`.
    pub fn step_size_warning(
        &self,
        law: &str,
        h: f64,
        w: f64,
        t0: f64,
        stop: f64,
    ) -> Option<String> {
        let g_ = &self.guidance;
        let curve = &g_.curves.iter().find(|(l, _)| l == law)?.1;
        if !(w > 0.0 && w.is_finite()) {
            return None;
        }
        let wh = w * h;
        let e = predicted_error_deg(curve, wh);
        if e.is_nan() || e <= g_.warn_above_deg {
            return None;
        }
        let advice: Vec<String> = g_
            .targets_deg
            .iter()
            .map(|&target| {
                let h_max = largest_wh(curve, target) / w;
                let n = ((stop - t0) / h_max).ceil().max(1.0) as usize;
                let nice = (n..(2 * n + 2).min(n + SEARCH as usize))
                    .filter_map(|k| self.round_step(t0, stop, k, 3))
                    .find(|&x| x <= h_max);
                format!("{} deg: h <= {} s", g(target, 6), g(h_max, 3))
                    + &nice.map_or(String::new(), |x| format!(" (e.g. {} s)", g(x, 6)))
            })
            .collect();
        let beyond = if wh >= curve[curve.len() - 1].0 {
            " (the worst measured)"
        } else {
            ""
        };
        Some(format!(
            "step {} s is omega_c h = {} for the controller's gains (omega_c = {} rad/s), where the law with {} = {law} gives a crank error of about {} deg{beyond} (measured on the shipped cases, docs/step_size.md); for {}",
            g(h, 6),
            g(wh, 3),
            g(w, 4),
            g_.law.name,
            g(e, 3),
            advice.join(", ")
        ))
    }
}

/// `value` in C's `%g` style with `digits` significant digits (Python's `f"{value:.6g}"`).
pub fn g(value: f64, digits: usize) -> String {
    crate::check::g(value, digits)
}

/// The largest |root| of s² + b s + c.
fn quadratic_radius(b: f64, c: f64) -> f64 {
    let d = b * b - 4.0 * c;
    if d >= 0.0 {
        let r = d.sqrt();
        ((-b + r) / 2.0).abs().max(((-b - r) / 2.0).abs())
    } else {
        c.sqrt()
    }
}

/// The bandwidth of the error dynamics e'' + Kd e' + Kp e (+ Ki ∫e) = 0: the largest |pole|
/// (√Kp for the default critically damped PD, ω for the triple pole (s + ω)³); NaN for gains
/// without a stable loop.
pub fn omega_c(kp: f64, kd: f64, ki: f64) -> f64 {
    if !(kp > 0.0 && kd > 0.0 && ki >= 0.0 && ki < kp * kd) {
        return f64::NAN;
    }
    if ki == 0.0 {
        return quadratic_radius(kd, kp);
    }
    // s³ + kd s² + kp s + ki has one real root in (−(1 + max coefficient), 0): bisection, then
    // the quadratic left after dividing it out.
    let (mut lo, mut hi) = (-(1.0 + kd.max(kp).max(ki)), 0.0_f64);
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if ((mid + kd) * mid + kp) * mid + ki > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let r = 0.5 * (lo + hi);
    let b = kd + r;
    let c = kp + r * b;
    r.abs().max(quadratic_radius(b, c))
}

/// The crank error [deg] of a measured curve at ω_c h = `wh`: log-log between its points,
/// below them along the first two points' slope, above them the last point's value.
pub fn predicted_error_deg(curve: &[(f64, f64)], wh: f64) -> f64 {
    let ((x0, y0), (x1, y1)) = (curve[0], curve[1]);
    if wh <= x0 {
        return y0 * (wh / x0).powf((y1 / y0).ln() / (x1 / x0).ln());
    }
    for w in curve.windows(2) {
        let ((xa, ya), (xb, yb)) = (w[0], w[1]);
        if wh <= xb {
            return (ya.ln() + (yb.ln() - ya.ln()) * ((wh / xa).ln() / (xb / xa).ln())).exp();
        }
    }
    curve[curve.len() - 1].1
}

/// The largest ω_c h at which a (non-decreasing) curve stays at or below `target_deg`.
pub fn largest_wh(curve: &[(f64, f64)], target_deg: f64) -> f64 {
    let ((x0, y0), (x1, y1)) = (curve[0], curve[1]);
    if target_deg <= y0 {
        return x0 * (target_deg / y0).powf((x1 / x0).ln() / (y1 / y0).ln());
    }
    for w in curve.windows(2) {
        let ((xa, ya), (xb, yb)) = (w[0], w[1]);
        if target_deg <= yb {
            if yb == ya {
                return xa;
            }
            return (xa.ln() + (xb.ln() - xa.ln()) * ((target_deg / ya).ln() / (yb / ya).ln()))
                .exp();
        }
    }
    curve[curve.len() - 1].0
}

/// 2 M / (|a| + |b|) of the case-folded names, M the characters the Ratcliff–Obershelp pattern
/// matching finds in common (1: the same but for case).
pub fn similarity(a: &str, b: &str) -> f64 {
    fn matches(a: &[char], b: &[char]) -> usize {
        let (mut best, mut i0, mut j0) = (0, 0, 0);
        for i in 0..a.len() {
            for j in 0..b.len() {
                let mut k = 0;
                while i + k < a.len() && j + k < b.len() && a[i + k] == b[j + k] {
                    k += 1;
                }
                if k > best {
                    (best, i0, j0) = (k, i, j);
                }
            }
        }
        if best == 0 {
            return 0;
        }
        best + matches(&a[..i0], &b[..j0]) + matches(&a[i0 + best..], &b[j0 + best..])
    }
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    if a.is_empty() && b.is_empty() {
        return 1.0;
    }
    2.0 * matches(&a, &b) as f64 / (a.len() + b.len()) as f64
}

/// Up to three of `names` most like `name` (similarity ≥ 0.6), the most alike first.
pub fn close_names<'a>(name: &str, names: &[&'a str]) -> Vec<&'a str> {
    let mut scored: Vec<(f64, usize, &str)> = names
        .iter()
        .enumerate()
        .map(|(i, c)| (similarity(name, c), i, *c))
        .filter(|s| s.0 >= 0.6)
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    scored.into_iter().take(3).map(|s| s.2).collect()
}

/// ` (did you mean Kp?)`, or empty when nothing is alike.
pub fn did_you_mean(name: &str, names: &[&str]) -> String {
    let close = close_names(name, names);
    if close.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", close.join(" or "))
    }
}

/// How many step counts a search for a round step tries on either side.
pub const SEARCH: f64 = 10000.0;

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
        assert_eq!(c.actuator_case_key, "actuator");
        assert_eq!(c.actuator_fmu, "ElectromagneticActuator");
        let three = Role::of(true);
        assert_eq!(
            c.links_of(true, Role::Plant, Role::Controller),
            [(0, "x"), (1, "v")]
        );
        assert_eq!(
            c.links_of(true, Role::Actuator, Role::Controller),
            [(1, "i")]
        );
        assert_eq!(
            c.links_of(true, Role::Controller, Role::Actuator),
            [(0, "F_cmd"), (10, "V_cmd")]
        );
        assert_eq!(c.links_of(true, Role::Plant, Role::Actuator), [(1, "v")]);
        assert_eq!(c.links_of(true, Role::Actuator, Role::Plant), [(0, "F")]);
        assert!(c.links_of(true, Role::Controller, Role::Plant).is_empty());
        // the actuator's outputs come after the two-FMU columns, which keep their places
        let names = c.column_names_of(three);
        assert_eq!(names[..1 + c.width()], c.column_names()[..]);
        assert_eq!(
            names[1 + c.width()..],
            ["actuator.F", "actuator.i", "actuator.V", "actuator.P"]
        );
        let i = Signal::parse("actuator.i").unwrap();
        assert_eq!(c.column(&i), Some(c.width() + 1));
        assert_eq!(c.width_of(three), names.len() - 1);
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
        let bad = TEXT.replace(r#""from": "actuator.i""#, r#""from": "actuator.j""#);
        let e = Contract::parse(&bad).unwrap_err();
        assert!(e.contains("actuator.j is wired but not recorded"), "{e}");
        assert!(Signal::parse("plant.").is_err());
    }

    #[test]
    fn a_step_that_does_not_divide_names_the_nearest_ones() {
        let e = contract().steps(0.0, 1.5e-4, 4e-6).unwrap_err();
        assert_eq!(
            e,
            "stop_time - start_time = 0.00015 s is not a whole number of steps of 4e-06 s (37.5 steps); \
             steps that divide it: 3.75e-06 s (40 steps) or 5e-06 s (30 steps); or a stop time of \
             0.000148 or 0.000152 s"
        );
        assert_eq!(
            contract().nearest_steps(0.0, 1.2e-4, 7e-9),
            (Some(6.4e-9), Some(7.5e-9))
        );
    }

    #[test]
    fn omega_c_is_the_fastest_pole_of_the_error_dynamics() {
        let w = 2.0 * std::f64::consts::PI * 60e3;
        // the default PD (s + w)^2, and the triple pole (s + w)^3 of Gains::from_spec
        assert!((omega_c(w * w, 2.0 * w, 0.0) / w - 1.0).abs() < 1e-12);
        // (a triple root is found to about the cube root of the round-off)
        assert!((omega_c(3.0 * w * w, 3.0 * w, w * w * w) / w - 1.0).abs() < 1e-5);
        // an overdamped PD: poles at -w and -4 w
        assert!((omega_c(4.0 * w * w, 5.0 * w, 0.0) / (4.0 * w) - 1.0).abs() < 1e-12);
        assert!(omega_c(-1.0, 1.0, 0.0).is_nan());
        assert!(omega_c(1.0, 1.0, 2.0).is_nan()); // Ki >= Kp Kd: no stable loop
    }

    #[test]
    fn the_measured_curve_is_read_and_inverted() {
        let c = contract();
        for (_, curve) in &c.guidance.curves {
            for &(wh, e) in curve.iter() {
                assert!((predicted_error_deg(curve, wh) / e - 1.0).abs() < 1e-12);
            }
            for &t in &c.guidance.targets_deg {
                let wh = largest_wh(curve, t);
                assert!(
                    (predicted_error_deg(curve, wh) / t - 1.0).abs() < 1e-9,
                    "{t}"
                );
            }
        }
        let w = 2.0 * std::f64::consts::PI * 60e3;
        assert!(c.step_size_warning("true", 2e-8, w, 0.0, 1.5e-4).is_none());
        let text = c.step_size_warning("true", 5e-6, w, 0.0, 1.5e-4).unwrap();
        assert!(
            text.starts_with("step 5e-06 s is omega_c h = 1.88"),
            "{text}"
        );
        assert!(
            text.contains("0.5 deg: h <= 2.62e-07 s (e.g. 2.5e-07 s)"),
            "{text}"
        );
        // the paper's law is off by more than 0.5 deg already at 20 ns
        assert!(c.step_size_warning("false", 2e-8, w, 0.0, 1.5e-4).is_some());
    }

    #[test]
    fn names_alike_are_found_whatever_their_case() {
        let names = ["E", "Kd", "Ki", "Kp", "r", "stiffness_model", "sigma_ult"];
        assert_eq!(close_names("kp", &names), ["Kp"]);
        assert_eq!(close_names("stifness_model", &names), ["stiffness_model"]);
        assert_eq!(did_you_mean("zzz", &names), "");
        assert_eq!(did_you_mean("KP", &names), " (did you mean Kp?)");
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
