//! `cosim-native batch [--plant FMU] [--controller FMU] [--actuator FMU]`: many closed loops in
//! one process, for design studies (`python -m cosim.sweep`, see docs/studies.md). The FMUs are
//! unpacked once (the actuator's when the first case with an actuator section comes); each run
//! instantiates them anew, as a single run of `cosim-native` does.
//!
//! The protocol is JSON lines, one run per line in each direction, in the same order:
//!
//! ```text
//! stdin:  {"id": 17, "case": {CASE OBJECT}, "set": {"both.h": 1.05e-6, "plant.m": 4.1e-12}}
//! stdout: {"id": 17, "status": "OK", "message": "", "last_log": "", "t_end": 1.5e-4,
//!          "steps": 7500, "steps_planned": 7500, "warnings": 0, "wall_time": 0.0081,
//!          "figures": {"peak_x": ..., "max_e_theta_deg": ..., "max_sigma": ..., "max_F": ...},
//!          "limits": {"plant.sigma_ult": 9.3e8},
//!          "dwells": [{"time": 5e-6, "angle_deg": 30.0, "error_deg": 1.2e-9}, ...],
//!          "max_dwell_end_error_deg": ...}
//! ```
//!
//! - `case` is a case file's object (`cases/case2.json`), `set` assignments as `--set` takes
//!   them (`plant.`, `controller.`, `both.` or `actuator.` then a variable name; `both.` sets the
//!   value on the controller and the plant, or the actuator for a coil parameter; `actuator.`
//!   adds the actuator to a case without one). A case with an
//!   actuator section runs three FMUs. `id` is any JSON value and comes back unchanged.
//! - `figures` are the master contract's (`cosim/contract.json`): every figure by its name
//!   [SI] and every `expect` alias (`max_e_theta_deg`, `max_sigma`), computed by the code that
//!   prints the summary ([`crate::record::Record::figures`]); `max_F` is the `peak_F` figure
//!   under the name the studies use. NaN (no sample away from the dead centres) is `null`.
//! - `dwells`: the contract's dwells (runs of exactly equal `dwells.signal` lasting at least
//!   `dwells.min_duration`), each with the crank-error figure (`max_e_theta_deg`) of its last
//!   sample; `max_dwell_end_error_deg` is the largest of them.
//! - `status` is the run's (`OK`, `Warning`, `Discard`, `Error`, `Fatal`), or `Invalid` for a
//!   line or case that cannot run (not JSON, an unknown variable, a wrong type): `message` says
//!   why. A run that ended early keeps the figures of the samples it recorded, and `last_log` is
//!   the last failure line the FMUs logged (`[plant] Discard: ...`).
//!
//! Exit status: 0 every line was answered, 2 bad usage or an FMU that cannot be loaded.

use crate::case::{Assignment, Case};
use crate::check::vocabulary;
use crate::contract::{Contract, Signal, contract};
use crate::master::RunError;
use crate::record::{Record, figures_of};
use crate::slave::Fmu;
use crate::{logging, master};
use serde_json::{Map, Value, json};
use std::cell::OnceCell;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::OnceLock;

const USAGE: &str = "\
usage: cosim-native batch [--plant FMU] [--controller FMU] [--actuator FMU]

Runs one closed loop per line of standard input and writes one result line per run to
standard output, in the same order (JSON lines; see docs/studies.md):
  in:  {\"id\": ANY, \"case\": {CASE OBJECT}, \"set\": {\"both.h\": 1.05e-6, ...}}
  out: {\"id\": ANY, \"status\": ..., \"figures\": {...}, \"dwells\": [...], ...}

options:
  --plant FMU            plant FMU (default: dist/CompliantMechanism.fmu of this workspace)
  --controller FMU       controller FMU (default: dist/FeedbackLinearizingController.fmu)
  --actuator FMU         actuator FMU, for cases with an \"actuator\" section (default:
                         dist/ElectromagneticActuator.fmu)
  -h, --help             this text

exit status: 0 every line answered (whatever the runs' statuses), 2 bad usage or FMUs";

/// The figure whose value at a dwell's last sample is the dwell-end error.
pub const CRANK_ERROR: &str = "max_e_theta_deg";

/// Study names of contract figures that the contract's own aliases do not give.
const STUDY_NAMES: [(&str, &str); 1] = [("max_F", "peak_F")];

/// The contract's `dwells` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct DwellRule {
    pub signal: Signal,
    pub min_duration: f64,
    pub relative_slack: f64,
}

fn dwell_rule() -> &'static DwellRule {
    static RULE: OnceLock<DwellRule> = OnceLock::new();
    RULE.get_or_init(|| {
        let parse = || -> Result<DwellRule, String> {
            let root: Value =
                serde_json::from_str(crate::contract::TEXT).map_err(|e| e.to_string())?;
            let d = root.get("dwells").ok_or("no 'dwells'")?;
            let number = |k: &str| {
                d.get(k)
                    .and_then(Value::as_f64)
                    .ok_or(format!("dwells.{k} is not a number"))
            };
            Ok(DwellRule {
                signal: Signal::parse(
                    d.get("signal")
                        .and_then(Value::as_str)
                        .ok_or("dwells.signal is not a text")?,
                )?,
                min_duration: number("min_duration")?,
                relative_slack: number("relative_slack")?,
            })
        };
        parse().unwrap_or_else(|e| panic!("cosim/contract.json: {e}"))
    })
}

/// The last sample of every dwell of `signal` (samples t_k = t0 + k h): runs of exactly equal
/// consecutive values lasting at least `min_duration (1 - relative_slack)`.
pub fn dwell_ends(rule: &DwellRule, signal: &[f64], t0: f64, h: f64) -> Vec<usize> {
    let time = |k: usize| t0 + k as f64 * h;
    let mut ends = Vec::new();
    let mut i = 0;
    while i < signal.len() {
        let mut j = i;
        while j + 1 < signal.len() && signal[j + 1] == signal[i] {
            j += 1;
        }
        if time(j) - time(i) >= rule.min_duration * (1.0 - rule.relative_slack) {
            ends.push(j);
        }
        i = j + 1;
    }
    ends
}

/// A study figure: its name, the contract figure's index and the scale on it.
struct Column {
    name: String,
    figure: usize,
    scale: f64,
}

fn columns(c: &Contract) -> &'static [Column] {
    static COLUMNS: OnceLock<Vec<Column>> = OnceLock::new();
    COLUMNS.get_or_init(|| {
        let mut out: Vec<Column> = vocabulary()
            .targets
            .iter()
            .map(|t| Column {
                name: t.key.clone(),
                figure: t.figure,
                scale: t.scale,
            })
            .collect();
        for (name, figure) in STUDY_NAMES {
            if out.iter().any(|col| col.name == name) {
                continue;
            }
            if let Some(i) = c.figures.iter().position(|f| f.name == figure) {
                out.push(Column {
                    name: name.to_string(),
                    figure: i,
                    scale: 1.0,
                });
            }
        }
        out
    })
}

fn number(v: f64) -> Value {
    // serde_json writes a non-finite number as null.
    json!(v)
}

/// The last FMU log line of a failed run's message (the master appends up to three of them
/// after `with STATUS: `, separated by ` | `, each `[instance] Status: text`).
pub fn last_log(message: &str) -> String {
    let Some(start) = message.find(": [") else {
        return String::new();
    };
    let lines = &message[start + 2..];
    match lines.rfind(" | [") {
        Some(i) => lines[i + 3..].to_string(),
        None => lines.to_string(),
    }
}

/// The result line of one run.
pub fn result(id: &Value, record: &Record) -> Value {
    let c = contract();
    let figures = if record.is_empty() {
        vec![f64::NAN; c.figures.len()]
    } else {
        record.figures()
    };
    let mut fig = Map::new();
    for col in columns(c) {
        fig.insert(col.name.clone(), number(figures[col.figure] * col.scale));
    }
    let mut limits = Map::new();
    for (f, limit) in c.figures.iter().zip(&record.limits) {
        if let (Some((_, var)), Some(v)) = (&f.limit, limit) {
            limits.insert(var.to_string(), number(*v));
        }
    }
    let rule = dwell_rule();
    let error = columns(c).iter().find(|col| col.name == CRANK_ERROR);
    let mut dwells = Vec::new();
    let mut worst = f64::NAN;
    if let (Some(error), Some(col)) = (error, c.column(&rule.signal)) {
        let signal: Vec<f64> = record.rows().map(|r| r[col]).collect();
        for k in dwell_ends(rule, &signal, record.start_time, record.step_size) {
            let row = record.rows().nth(k).expect("a recorded sample");
            let e = figures_of(c, std::iter::once(row))[error.figure] * error.scale;
            if !e.is_nan() {
                worst = if worst.is_nan() { e } else { worst.max(e) };
            }
            dwells.push(json!({
                "time": record.time(k),
                "angle_deg": signal[k].to_degrees(),
                "error_deg": number(e),
            }));
        }
    }
    // The master's own warnings (a model mismatch, a step too large) say why a run that
    // completed is a Warning.
    let message: Vec<&str> = std::iter::once(record.message.as_str())
        .chain(record.master_warnings.iter().map(String::as_str))
        .filter(|m| !m.is_empty())
        .collect();
    json!({
        "id": id,
        "status": record.status.label(),
        "message": message.join("; "),
        "last_log": last_log(&record.message),
        "t_end": record.t_end,
        "steps": record.steps,
        "steps_planned": record.steps_planned,
        "warnings": record.warnings,
        "wall_time": record.wall_time,
        "figures": fig,
        "limits": limits,
        "dwells": dwells,
        "max_dwell_end_error_deg": number(worst),
    })
}

fn invalid(id: &Value, message: String) -> Value {
    json!({"id": id, "status": "Invalid", "message": message, "last_log": ""})
}

/// The row of a run whose parameters an FMU refused in initialization: a failed run of the
/// study (a drawn mass below zero, gains the controller rejects), not a broken study.
fn refused(id: &Value, fmu: &str, log: &[String], message: String) -> Value {
    let c = contract();
    let figures: Map<String, Value> = columns(c)
        .iter()
        .map(|col| (col.name.clone(), number(f64::NAN)))
        .collect();
    json!({
        "id": id,
        "status": "Error",
        "message": message,
        "last_log": log.last().map_or(String::new(), |l| format!("[{fmu}] Error: {l}")),
        "steps": 0,
        "warnings": 0,
        "figures": figures,
        "max_dwell_end_error_deg": number(f64::NAN),
    })
}

/// The FMUs a batch runs: the plant and the controller, loaded at the start, and the actuator,
/// loaded for the first case that has an actuator section (a study without one never needs the
/// file).
pub struct Fmus {
    pub plant: Fmu,
    pub controller: Fmu,
    pub actuator_path: PathBuf,
    actuator: OnceCell<Result<Fmu, String>>,
}

impl Fmus {
    pub fn load(plant: &Path, controller: &Path, actuator: &Path) -> Result<Self, String> {
        Ok(Fmus {
            plant: Fmu::load(plant)?,
            controller: Fmu::load(controller)?,
            actuator_path: actuator.to_path_buf(),
            actuator: OnceCell::new(),
        })
    }

    /// The actuator FMU, loaded on first use.
    pub fn actuator(&self) -> Result<&Fmu, String> {
        self.actuator
            .get_or_init(|| Fmu::load(&self.actuator_path))
            .as_ref()
            .map_err(String::clone)
    }
}

/// Answers one input line.
pub fn run_line(line: &str, fmus: &Fmus) -> Value {
    let spec: Value = match serde_json::from_str(line) {
        Ok(v) => v,
        Err(e) => return invalid(&Value::Null, format!("not a JSON line: {e}")),
    };
    let id = spec.get("id").cloned().unwrap_or(Value::Null);
    let build = || -> Result<Case, String> {
        let obj = spec.as_object().ok_or("a run must be a JSON object")?;
        for key in obj.keys() {
            if !["id", "case", "set"].contains(&key.as_str()) {
                return Err(format!("unknown key '{key}' (a run has id, case, set)"));
            }
        }
        let case = obj
            .get("case")
            .filter(|c| c.is_object())
            .ok_or("'case' must be a case object")?;
        let name = match &id {
            Value::String(s) => s.clone(),
            Value::Null => "run".into(),
            other => other.to_string(),
        };
        let mut case = Case::from_json(&case.to_string(), &name)?;
        case.name = name;
        match obj.get("set") {
            None => {}
            Some(Value::Object(set)) => {
                for (key, value) in set {
                    case.apply(&Assignment::parse(&format!("{key}={value}"))?);
                }
            }
            Some(_) => return Err("'set' must be an object of FMU.NAME: value".into()),
        }
        Ok(case)
    };
    let case = match build() {
        Ok(c) => c,
        Err(e) => return invalid(&id, e),
    };
    let actuator = match case.actuator {
        Some(_) => match fmus.actuator() {
            Ok(a) => Some(a),
            Err(e) => return invalid(&id, e),
        },
        None => None,
    };
    match master::run_loaded_with(&case, &fmus.plant, &fmus.controller, actuator) {
        Ok(record) => result(&id, &record),
        Err(RunError::Refused { fmu, log, message }) => refused(&id, &fmu, &log, message),
        Err(RunError::Invalid(message)) => invalid(&id, message),
    }
}

/// The plant, controller and actuator FMUs' paths, or `None` for --help.
type Paths = (PathBuf, PathBuf, PathBuf);

fn parse(mut p: lexopt::Parser) -> Result<Option<Paths>, String> {
    use lexopt::Arg::{Long, Short, Value as Positional};
    let mut plant = crate::default_plant_fmu();
    let mut controller = crate::default_controller_fmu();
    let mut actuator = crate::default_actuator_fmu();
    let path = |p: &mut lexopt::Parser, flag: &str| -> Result<PathBuf, String> {
        p.value()
            .map(PathBuf::from)
            .map_err(|_| format!("{flag} needs a path"))
    };
    while let Some(arg) = p.next().map_err(|e| e.to_string())? {
        match arg {
            Short('h') | Long("help") => return Ok(None),
            Long("plant") => plant = path(&mut p, "--plant")?,
            Long("controller") => controller = path(&mut p, "--controller")?,
            Long("actuator") => actuator = path(&mut p, "--actuator")?,
            Short(c) => return Err(format!("unknown option -{c}")),
            Long(f) => return Err(format!("unknown option --{f}")),
            Positional(v) => {
                return Err(format!(
                    "unexpected argument '{}' (runs come on standard input)",
                    v.to_string_lossy()
                ));
            }
        }
    }
    Ok(Some((plant, controller, actuator)))
}

/// `cosim-native batch ...` (the arguments after `batch`).
pub fn command(args: lexopt::Parser) -> ExitCode {
    let (plant, controller, actuator) = match parse(args) {
        Ok(Some(paths)) => paths,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("cosim-native batch: {e}");
            return ExitCode::from(2);
        }
    };
    logging::install(false);
    let fmus = match Fmus::load(&plant, &controller, &actuator) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("cosim-native batch: {e}");
            return ExitCode::from(2);
        }
    };
    let stdin = std::io::stdin();
    let mut out = std::io::stdout().lock();
    for line in stdin.lock().lines() {
        let line = match line {
            Ok(l) => l,
            Err(e) => {
                eprintln!("cosim-native batch: cannot read standard input: {e}");
                return ExitCode::from(2);
            }
        };
        if line.trim().is_empty() {
            continue;
        }
        let answer = run_line(&line, &fmus);
        if writeln!(out, "{answer}").and_then(|_| out.flush()).is_err() {
            // The reader went away: nothing more to answer.
            return ExitCode::from(2);
        }
    }
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dwells_are_runs_of_equal_values_lasting_long_enough() {
        let rule = DwellRule {
            signal: Signal::parse("controller.theta_ref").unwrap(),
            min_duration: 3.0,
            relative_slack: 1e-9,
        };
        // t_k = k: a run of 4 samples lasts 3 s, one of 3 samples 2 s.
        let s = [
            1.0, 1.0, 1.0, 1.0, 2.0, 2.5, 3.0, 3.0, 3.0, 4.0, 4.0, 4.0, 4.0,
        ];
        assert_eq!(dwell_ends(&rule, &s, 0.0, 1.0), [3, 12]);
        assert_eq!(dwell_ends(&rule, &s, 0.0, 2.0), [3, 8, 12]);
        assert!(dwell_ends(&rule, &[], 0.0, 1.0).is_empty());
    }

    #[test]
    fn the_contract_rule_reads() {
        let r = dwell_rule();
        assert_eq!(r.signal.to_string(), "controller.theta_ref");
        assert!(r.min_duration > 0.0);
    }

    #[test]
    fn the_last_log_line_is_taken_from_a_failure_message() {
        let m = "fmi2DoStep of the plant failed during stepping in step 3 (from t_k = 6e-8 s) with \
                 Discard: [plant] Discard: u = 0.96 beyond 0.95 | [plant] Discard: stopped at t = 1e-7";
        assert_eq!(last_log(m), "[plant] Discard: stopped at t = 1e-7");
        let one = "fmi2SetReal failed during initialization with Error: [controller] Error: m = -1";
        assert_eq!(last_log(one), "[controller] Error: m = -1");
        assert_eq!(last_log(""), "");
        assert_eq!(last_log("fmi2DoStep failed with Error"), "");
    }

    #[test]
    fn every_study_column_is_a_contract_figure() {
        let names: Vec<&str> = columns(contract())
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        for n in ["peak_x", CRANK_ERROR, "max_sigma", "max_F"] {
            assert!(names.contains(&n), "{n} in {names:?}");
        }
    }

    #[test]
    fn bad_usage_is_named() {
        let err = |args: &[&str]| parse(lexopt::Parser::from_args(args)).err().unwrap();
        assert_eq!(err(&["--bogus"]), "unknown option --bogus");
        assert_eq!(err(&["--plant"]), "--plant needs a path");
        assert_eq!(err(&["--actuator"]), "--actuator needs a path");
        let (_, _, actuator) = parse(lexopt::Parser::from_args(["--actuator", "a.fmu"]))
            .unwrap()
            .unwrap();
        assert_eq!(actuator, PathBuf::from("a.fmu"));
        assert!(err(&["runs.jsonl"]).starts_with("unexpected argument 'runs.jsonl'"));
    }
}
