//! `cosim-native check CASE.json... [--junit FILE] [--markdown FILE] [--update-reference]`:
//! runs cases and holds each run to the `expect` block of its case file, the command
//! `python -m cosim.check` offers on the Python master (`cosim/check.py`). What an expectation
//! may name comes from the master contract's `expect` entry (`cosim/contract.json`), so both
//! give the same verdicts, messages (numbers in C's `%g` style) and reference files.
//!
//! ```text
//! "expect": {
//!   "status": "ok",                                  ok | warning | discard | error, any case, or
//!                                                    a list of them (default: ok or warning)
//!   "peak_x": {"min": 37.5e-6, "max": 38.0e-6},      a contract figure, SI
//!   "max_e_theta_deg": {"max": 0.01},                an alias: the figure scaled (here to deg)
//!   "max_sigma": {"max_of": "plant.sigma_ult"},      a bound read from the FMU (a figure's limit)
//!   "reference": {"file": "expected/case1.csv", "signals": ["plant.x", "controller.F"],
//!                 "rel_tol": 1e-6, "abs_tol": 1e-12, "every": 50},
//!   "about": "why these bounds"                      ignored
//! }
//! ```
//!
//! Exit status: 0 every expectation holds, 1 one does not, 2 bad usage or input (one line on
//! stderr). A run that ends early fails its status expectation; its other expectations are
//! evaluated on the samples it recorded, and their messages say so.

use crate::case::Case;
use crate::contract::{Role, Signal, contract};
use crate::logging;
use crate::master;
use crate::record::Record;
use crate::slave::Fmu;
use serde_json::{Map, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::OnceLock;

/// The name the reports give this master.
pub const MASTER: &str = "cosim-native check";

const USAGE: &str = "\
usage: cosim-native check CASE.json... [--junit FILE] [--markdown FILE] [--update-reference]
                          [--plant FMU] [--controller FMU] [--actuator FMU]

Runs each case and checks the run against the expect block of its case file (status, summary
figures, reference signals); see docs/ci.md.

options:
  --junit FILE           write a JUnit XML report (one test case per expectation)
  --markdown FILE        write a markdown summary (a table with the margins)
  --update-reference     rewrite each case's reference file from this run (when its status is
                         the expected one)
  --plant FMU            plant FMU (default: dist/CompliantMechanism.fmu of this workspace)
  --controller FMU       controller FMU (default: dist/FeedbackLinearizingController.fmu)
  --actuator FMU         actuator FMU, for cases with an \"actuator\" section (default:
                         dist/ElectromagneticActuator.fmu)
  -h, --help             this text

exit status: 0 every expectation holds, 1 one does not, 2 bad usage or input";

const RESERVED: [&str; 3] = ["status", "reference", "about"];
const REFERENCE_KEYS: [&str; 5] = ["file", "signals", "rel_tol", "abs_tol", "every"];

// ---------------------------------------------------------------------------------------------
// Numbers as text, the same in both masters
// ---------------------------------------------------------------------------------------------

fn trim_fraction(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// `value` in C's `%g` style with `digits` significant digits (Python's `f"{value:.6g}"`).
pub fn g(value: f64, digits: usize) -> String {
    if value.is_nan() {
        return "nan".into();
    }
    if value.is_infinite() {
        return if value > 0.0 { "inf" } else { "-inf" }.into();
    }
    if value == 0.0 {
        return if value.is_sign_negative() { "-0" } else { "0" }.into();
    }
    let p = digits.max(1);
    let sci = format!("{:.*e}", p - 1, value);
    let (mantissa, exponent) = sci.split_once('e').unwrap_or((&sci, "0"));
    let x: i32 = exponent.parse().unwrap_or(0);
    if x < -4 || x >= p as i32 {
        let sign = if x < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", trim_fraction(mantissa), x.abs())
    } else {
        let decimals = (p as i32 - 1 - x) as usize;
        trim_fraction(&format!("{value:.decimals$}")).to_string()
    }
}

fn g6(value: f64) -> String {
    g(value, 6)
}

/// `text` and its unit (none for a dimensionless `1`).
fn with_unit(text: &str, unit: &str) -> String {
    if unit.is_empty() || unit == "1" {
        text.to_string()
    } else {
        format!("{text} {unit}")
    }
}

fn json(v: &Value) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

/// An I/O error's reason without Rust's `(os error N)`.
fn reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

// ---------------------------------------------------------------------------------------------
// What an expectation may name: the contract's `expect` entry
// ---------------------------------------------------------------------------------------------

/// A figure key: a contract figure (by index) times `scale`, in `unit` (`None`: its signal's).
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub key: String,
    pub figure: usize,
    pub scale: f64,
    pub unit: Option<String>,
}

/// The contract's `expect` entry, with the names it derives from the rest of the contract.
#[derive(Debug, Clone, PartialEq)]
pub struct Vocabulary {
    /// The statuses a run ends with (`OK`, `Warning`, `Discard`, `Error`).
    pub statuses: Vec<String>,
    pub default_status: Vec<String>,
    pub bounds: Vec<String>,
    /// The contract's figures, then its aliases.
    pub targets: Vec<Target>,
    /// The variables `min_of` / `max_of` may name: the figures' limits.
    pub limits: Vec<String>,
    /// The recorded signals (`plant.x`, ...).
    pub signals: Vec<String>,
    pub default_every: usize,
}

fn texts(v: &Value, key: &str) -> Result<Vec<String>, String> {
    v.get(key)
        .and_then(Value::as_array)
        .ok_or(format!("expect.{key} is not a list"))?
        .iter()
        .map(|s| {
            s.as_str()
                .map(str::to_string)
                .ok_or(format!("expect.{key} holds {s}"))
        })
        .collect()
}

impl Vocabulary {
    fn parse(text: &str) -> Result<Self, String> {
        let c = contract();
        let root: Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let expect = root.get("expect").ok_or("no 'expect'")?;
        let mut targets: Vec<Target> = c
            .figures
            .iter()
            .enumerate()
            .map(|(i, f)| Target {
                key: f.name.clone(),
                figure: i,
                scale: 1.0,
                unit: None,
            })
            .collect();
        for a in expect
            .get("aliases")
            .and_then(Value::as_array)
            .ok_or("expect.aliases is not a list")?
        {
            let name = a
                .get("name")
                .and_then(Value::as_str)
                .ok_or("an alias has no name")?;
            let figure = a.get("figure").and_then(Value::as_str).unwrap_or("");
            let index = c
                .figures
                .iter()
                .position(|f| f.name == figure)
                .ok_or(format!("alias {name}: no figure '{figure}'"))?;
            targets.push(Target {
                key: name.to_string(),
                figure: index,
                scale: a
                    .get("scale")
                    .and_then(Value::as_f64)
                    .ok_or(format!("alias {name}: no scale"))?,
                unit: a.get("unit").and_then(Value::as_str).map(str::to_string),
            });
        }
        let mut limits: Vec<String> = Vec::new();
        for (_, variable) in c.figures.iter().filter_map(|f| f.limit.as_ref()) {
            let name = variable.to_string();
            if !limits.contains(&name) {
                limits.push(name);
            }
        }
        let every = expect
            .get("reference")
            .and_then(|r| r.get("every"))
            .and_then(Value::as_u64)
            .filter(|&n| n >= 1)
            .ok_or("expect.reference.every is not a whole number >= 1")?;
        Ok(Vocabulary {
            statuses: texts(expect, "statuses")?,
            default_status: texts(expect, "default_status")?,
            bounds: texts(expect, "bounds")?,
            targets,
            limits,
            signals: c.column_names_of(&Role::ALL)[1..].to_vec(),
            default_every: every as usize,
        })
    }

    fn target(&self, key: &str) -> Option<&Target> {
        self.targets.iter().find(|t| t.key == key)
    }
}

/// The vocabulary of the contract built into this binary.
pub fn vocabulary() -> &'static Vocabulary {
    static VOCABULARY: OnceLock<Vocabulary> = OnceLock::new();
    VOCABULARY.get_or_init(|| {
        Vocabulary::parse(crate::contract::TEXT)
            .unwrap_or_else(|e| panic!("cosim/contract.json: {e}"))
    })
}

// ---------------------------------------------------------------------------------------------
// Expectations
// ---------------------------------------------------------------------------------------------

/// One side of a figure's bound.
#[derive(Debug, Clone, PartialEq)]
pub enum Bound {
    Value(f64),
    /// A figure's limit variable (`plant.sigma_ult`), read after initialization.
    Limit(String),
}

#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSpec {
    pub file: String,
    pub signals: Vec<String>,
    pub rel_tol: f64,
    pub abs_tol: f64,
    pub every: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Expectation {
    Status {
        /// The contract's labels (`OK`, `Warning`, ...).
        allowed: Vec<String>,
        default: bool,
    },
    Figure {
        key: String,
        target: Target,
        lower: Option<Bound>,
        upper: Option<Bound>,
    },
    Reference(ReferenceSpec),
}

impl Expectation {
    pub fn key(&self) -> &str {
        match self {
            Expectation::Status { .. } => "status",
            Expectation::Figure { key, .. } => key,
            Expectation::Reference(_) => "reference",
        }
    }
}

fn finite(v: &Value, at: &str) -> Result<f64, String> {
    match v {
        Value::Number(n) => n.as_f64().filter(|x| x.is_finite()),
        _ => None,
    }
    .ok_or(format!("{at} must be a finite number, got {}", json(v)))
}

fn status(v: &Value) -> Result<Expectation, String> {
    let voc = vocabulary();
    let names = voc
        .statuses
        .iter()
        .map(|s| s.to_lowercase())
        .collect::<Vec<_>>()
        .join(", ");
    let items = match v {
        Value::Array(items) => items.clone(),
        other => vec![other.clone()],
    };
    if items.is_empty() {
        return Err(format!(
            "expect.status is an empty list (give one or more of {names})"
        ));
    }
    let mut allowed: Vec<String> = Vec::new();
    for item in &items {
        let text = item.as_str().ok_or(format!(
            "expect.status must be a text or a list of texts ({names}), got {}",
            json(v)
        ))?;
        let label = voc
            .statuses
            .iter()
            .find(|s| s.to_lowercase() == text.to_lowercase())
            .ok_or(format!("expect.status: '{text}' is none of {names}"))?;
        if !allowed.contains(label) {
            allowed.push(label.clone());
        }
    }
    Ok(Expectation::Status {
        allowed,
        default: false,
    })
}

fn limit(v: &Value, at: &str) -> Result<Bound, String> {
    let voc = vocabulary();
    match v.as_str() {
        Some(name) if voc.limits.iter().any(|l| l == name) => Ok(Bound::Limit(name.to_string())),
        _ => Err(format!(
            "{at} = {} is not a variable the masters read (a figure's limit in the contract: {})",
            json(v),
            voc.limits.join(", ")
        )),
    }
}

fn figure(key: &str, v: &Value, target: &Target) -> Result<Expectation, String> {
    let at = format!("expect.{key}");
    let names = vocabulary().bounds.join(", ");
    let spec = v.as_object().ok_or(format!(
        "{at} must be an object of bounds ({names}), got {}",
        json(v)
    ))?;
    if let Some(bad) = spec.keys().find(|b| !vocabulary().bounds.contains(b)) {
        return Err(format!("{at}: unknown bound '{bad}' (use {names})"));
    }
    if spec.is_empty() {
        return Err(format!("{at} has no bound (use {names})"));
    }
    let mut sides = Vec::new();
    for (plain, of) in [("min", "min_of"), ("max", "max_of")] {
        sides.push(match (spec.get(plain), spec.get(of)) {
            (Some(_), Some(_)) => return Err(format!("{at}: {plain} and {of} both given")),
            (Some(x), None) => Some(Bound::Value(finite(x, &format!("{at}.{plain}"))?)),
            (None, Some(l)) => Some(limit(l, &format!("{at}.{of}"))?),
            (None, None) => None,
        });
    }
    let upper = sides.pop().flatten();
    let lower = sides.pop().flatten();
    if let (Some(Bound::Value(lo)), Some(Bound::Value(hi))) = (&lower, &upper)
        && lo > hi
    {
        return Err(format!(
            "{at}: min = {} is above max = {}",
            g6(*lo),
            g6(*hi)
        ));
    }
    Ok(Expectation::Figure {
        key: key.to_string(),
        target: target.clone(),
        lower,
        upper,
    })
}

fn tolerance(spec: &Map<String, Value>, key: &str) -> Result<f64, String> {
    let at = format!("expect.reference.{key}");
    match spec.get(key) {
        None => Ok(0.0),
        Some(v) => {
            let x = finite(v, &at)?;
            if x < 0.0 {
                Err(format!("{at} = {} is negative", g6(x)))
            } else {
                Ok(x)
            }
        }
    }
}

fn reference(v: &Value) -> Result<Expectation, String> {
    let at = "expect.reference";
    let voc = vocabulary();
    let spec = v.as_object().ok_or(format!(
        "{at} must be an object ({}), got {}",
        REFERENCE_KEYS.join(", "),
        json(v)
    ))?;
    if let Some(bad) = spec.keys().find(|k| !REFERENCE_KEYS.contains(&k.as_str())) {
        return Err(format!(
            "{at}: unknown key '{bad}' (use {})",
            REFERENCE_KEYS.join(", ")
        ));
    }
    let file = match spec.get("file") {
        Some(Value::String(f)) if !f.is_empty() => f.clone(),
        other => {
            return Err(format!(
                "{at}.file must be a path (a non-empty text), got {}",
                json(other.unwrap_or(&Value::Null))
            ));
        }
    };
    let signals = match spec.get("signals") {
        Some(Value::Array(s)) if !s.is_empty() => s,
        other => {
            return Err(format!(
                "{at}.signals must be a non-empty list of recorded signals, got {}",
                json(other.unwrap_or(&Value::Null))
            ));
        }
    };
    let mut names: Vec<String> = Vec::new();
    for (i, s) in signals.iter().enumerate() {
        let name = s
            .as_str()
            .filter(|n| voc.signals.iter().any(|r| r == n))
            .ok_or(format!(
                "{at}.signals[{i}] = {} is not a recorded signal ({})",
                json(s),
                voc.signals.join(", ")
            ))?;
        if names.iter().any(|n| n == name) {
            return Err(format!("{at}.signals[{i}]: {name} is listed twice"));
        }
        names.push(name.to_string());
    }
    if !spec.contains_key("rel_tol") && !spec.contains_key("abs_tol") {
        return Err(format!(
            "{at} needs rel_tol and/or abs_tol (the band abs_tol + rel_tol |reference|)"
        ));
    }
    let every = match spec.get("every") {
        None => voc.default_every,
        Some(v) => match v.as_f64() {
            Some(n) if n.is_finite() && n >= 1.0 && n.fract() == 0.0 => n as usize,
            _ => {
                return Err(format!(
                    "{at}.every must be a whole number >= 1, got {}",
                    json(v)
                ));
            }
        },
    };
    Ok(Expectation::Reference(ReferenceSpec {
        file,
        signals: names,
        rel_tol: tolerance(spec, "rel_tol")?,
        abs_tol: tolerance(spec, "abs_tol")?,
        every,
    }))
}

/// The expectations of an expect block (`None`: only the default status), the status first,
/// then the others in the block's order; an error names the key at fault.
pub fn parse_expect(expect: Option<&Value>) -> Result<Vec<Expectation>, String> {
    let voc = vocabulary();
    let mut status_expectation = Expectation::Status {
        allowed: voc.default_status.clone(),
        default: true,
    };
    let mut others = Vec::new();
    let Some(expect) = expect else {
        return Ok(vec![status_expectation]);
    };
    let block = expect
        .as_object()
        .ok_or(format!("expect must be an object, got {}", json(expect)))?;
    for (key, value) in block {
        match key.as_str() {
            "about" => {
                if !value.is_string() {
                    return Err(format!("expect.about must be a text, got {}", json(value)));
                }
            }
            "status" => status_expectation = status(value)?,
            "reference" => others.push(reference(value)?),
            _ => match voc.target(key) {
                Some(t) => others.push(figure(key, value, t)?),
                None => {
                    let known: Vec<&str> = voc.targets.iter().map(|t| t.key.as_str()).collect();
                    return Err(format!(
                        "expect.{key}: no such figure (known: {}; and {})",
                        known.join(", "),
                        RESERVED.join(", ")
                    ));
                }
            },
        }
    }
    let mut all = vec![status_expectation];
    all.extend(others);
    Ok(all)
}

// ---------------------------------------------------------------------------------------------
// Case files and reference files
// ---------------------------------------------------------------------------------------------

/// A case file: the case the master runs and its expectations.
pub struct CaseFile {
    pub path: PathBuf,
    pub case: Case,
    pub expectations: Vec<Expectation>,
}

/// Reads a case file and its expect block.
pub fn read_case(path: &Path) -> Result<CaseFile, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {}", path.display(), reason(&e)))?;
    let at = |e: String| format!("{}: {e}", path.display());
    let value: Value = serde_json::from_str(&text).map_err(|e| at(e.to_string()))?;
    let stem = path
        .file_stem()
        .map_or("case".into(), |s| s.to_string_lossy().into_owned());
    let case = Case::from_json(&text, &stem).map_err(at)?;
    let expectations = parse_expect(value.get("expect")).map_err(at)?;
    roles_recorded(&case, &expectations).map_err(at)?;
    Ok(CaseFile {
        path: path.to_path_buf(),
        case,
        expectations,
    })
}

/// An error for a reference signal of an FMU the case does not run (an actuator signal in a
/// case without an actuator section).
fn roles_recorded(case: &Case, expectations: &[Expectation]) -> Result<(), String> {
    let c = contract();
    for e in expectations {
        let Expectation::Reference(spec) = e else {
            continue;
        };
        for (i, s) in spec.signals.iter().enumerate() {
            let role = Signal::parse(s)?.role;
            if !case.roles().contains(&role) {
                return Err(format!(
                    "expect.reference.signals[{i}] = \"{s}\": the case has no {} section, so it records no {} signal",
                    c.actuator_case_key,
                    role.name()
                ));
            }
        }
    }
    Ok(())
}

/// A reference: its time column and one column per signal of the expectation.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub time: Vec<f64>,
    pub columns: Vec<Vec<f64>>,
}

fn cell_number(text: &str, at: &str) -> Result<f64, String> {
    let x: f64 = text
        .parse()
        .map_err(|_| format!("{at}: '{text}' is not a number"))?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("{at}: {text} is not a finite number"))
    }
}

/// The time column and `signals` of a reference CSV (`name [unit]` header cells, the first the
/// contract's time column, times strictly increasing); an error names the file.
pub fn read_reference(path: &Path, signals: &[String]) -> Result<Reference, String> {
    let p = path.display();
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_path(path)
        .map_err(|e| match e.kind() {
            csv::ErrorKind::Io(io) => format!("cannot read {p}: {}", reason(io)),
            _ => format!("cannot read {p}: {e}"),
        })?;
    let mut rows = reader.records();
    let header: Vec<String> = match rows.next() {
        None => return Err(format!("{p}: empty (no header)")),
        Some(r) => r
            .map_err(|e| format!("cannot read {p}: {e}"))?
            .iter()
            .map(|c| c.split(" [").next().unwrap_or("").trim().to_string())
            .collect(),
    };
    let time_column = &contract().time_column;
    if header.first() != Some(time_column) {
        return Err(format!(
            "{p}: the first column is '{}', not '{time_column}'",
            header.first().map_or("", String::as_str)
        ));
    }
    let mut index = Vec::new();
    for s in signals {
        index.push(header.iter().position(|h| h == s).ok_or(format!(
            "{p}: no column {s} (it has: {})",
            header.join(", ")
        ))?);
    }
    let mut reference = Reference {
        time: Vec::new(),
        columns: vec![Vec::new(); signals.len()],
    };
    for (n, row) in rows.enumerate() {
        let line = n + 2;
        let row = row.map_err(|e| format!("cannot read {p}: {e}"))?;
        if row.len() != header.len() {
            return Err(format!(
                "{p} line {line}: {} cells, the header has {}",
                row.len(),
                header.len()
            ));
        }
        let at = format!("{p} line {line}");
        let t = cell_number(row[0].trim(), &at)?;
        let mut values = Vec::with_capacity(signals.len());
        for &i in &index {
            values.push(cell_number(row[i].trim(), &at)?);
        }
        if let Some(&last) = reference.time.last()
            && t <= last
        {
            return Err(format!("{at}: time {} s does not increase", g6(t)));
        }
        reference.time.push(t);
        for (column, v) in reference.columns.iter_mut().zip(values) {
            column.push(v);
        }
    }
    if reference.time.is_empty() {
        return Err(format!("{p}: no samples"));
    }
    Ok(reference)
}

/// The samples a reference keeps: every `every`-th from the first, and the last.
pub fn reference_rows(n: usize, every: usize) -> Vec<usize> {
    let mut rows: Vec<usize> = (0..n).step_by(every.max(1)).collect();
    if n > 0 && rows.last() != Some(&(n - 1)) {
        rows.push(n - 1);
    }
    rows
}

fn unit_of(r: &Record, signal: &str) -> String {
    r.column_names()
        .iter()
        .position(|n| n == signal)
        .and_then(|i| r.units.get(i))
        .cloned()
        .unwrap_or_default()
}

/// Writes the reference CSV of `signals` from the run (every value in the shortest text that
/// reads back to it); the number of samples written.
pub fn write_reference(
    path: &Path,
    r: &Record,
    signals: &[String],
    every: usize,
) -> Result<usize, String> {
    let failed = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| failed(&reason(&e)))?;
    }
    let file = std::fs::File::create(path).map_err(|e| failed(&reason(&e)))?;
    let mut w = csv::Writer::from_writer(file);
    let c = contract();
    let mut header = vec![format!("{} [{}]", c.time_column, c.time_unit)];
    header.extend(signals.iter().map(|s| format!("{s} [{}]", unit_of(r, s))));
    w.write_record(&header).map_err(|e| failed(&e))?;
    let columns: Vec<Vec<f64>> = signals
        .iter()
        .map(|s| r.column(s).unwrap_or_default())
        .collect();
    let rows = reference_rows(r.len(), every);
    for &k in &rows {
        let mut cells = vec![format!("{:e}", r.time(k))];
        cells.extend(columns.iter().map(|c| format!("{:e}", c[k])));
        w.write_record(&cells).map_err(|e| failed(&e))?;
    }
    w.flush().map_err(|e| failed(&e))?;
    Ok(rows.len())
}

// ---------------------------------------------------------------------------------------------
// Evaluation
// ---------------------------------------------------------------------------------------------

/// The verdict on one expectation: its test case `case/key` in the reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub case: String,
    pub key: String,
    pub passed: bool,
    pub measured: String,
    pub bound: String,
    pub margin: String,
    pub note: String,
    pub details: String,
}

impl Outcome {
    pub fn name(&self) -> String {
        format!("{}/{}", self.case, self.key)
    }

    pub fn message(&self) -> String {
        let mut m = format!(
            "measured {}, bound {}, margin {}",
            self.measured, self.bound, self.margin
        );
        if !self.note.is_empty() {
            m += &format!("; {}", self.note);
        }
        m
    }
}

/// y(tq) linear on the grid `t` (tq inside [t0, tn]); a grid point gives its sample exactly.
pub fn interpolate(t: &[f64], y: &[f64], tq: f64) -> f64 {
    if t.len() == 1 {
        return y[0];
    }
    let j = t
        .partition_point(|&x| x <= tq)
        .saturating_sub(1)
        .min(t.len() - 2);
    if tq == t[j] {
        y[j]
    } else if tq == t[j + 1] {
        y[j + 1]
    } else {
        y[j] + (y[j + 1] - y[j]) * ((tq - t[j]) / (t[j + 1] - t[j]))
    }
}

/// The note of an expectation evaluated on a run that did not complete (empty if it did).
fn early(r: &Record) -> String {
    if r.ok() && r.steps == r.steps_planned {
        return String::new();
    }
    let status = r.status.label();
    match r.len() {
        0 => format!("no samples recorded (the run ended with {status})"),
        n => format!(
            "evaluated on the {n} samples recorded to t = {} s (the run ended with {status})",
            g6(r.time(n - 1))
        ),
    }
}

fn outcome(case: &str, key: &str, passed: bool) -> Outcome {
    Outcome {
        case: case.to_string(),
        key: key.to_string(),
        passed,
        measured: String::new(),
        bound: String::new(),
        margin: "n/a".into(),
        note: String::new(),
        details: String::new(),
    }
}

fn status_outcome(case: &str, allowed: &[String], default: bool, r: &Record) -> Outcome {
    let label = r.status.label();
    let passed = allowed.iter().any(|a| a == label);
    let mut o = outcome(case, "status", passed);
    o.measured = label.to_string();
    o.bound = allowed.join(" or ") + if default { " (the default)" } else { "" };
    if !passed {
        o.note = format!(
            "the run ended at t = {} s after {}/{} steps",
            g6(r.t_end),
            r.steps,
            r.steps_planned
        );
    }
    o.details = r.message.clone();
    o
}

/// The value of a figure's limit variable the run read.
fn limit_of(r: &Record, name: &str) -> Option<f64> {
    let i = contract()
        .figures
        .iter()
        .position(|f| f.limit.as_ref().is_some_and(|(_, v)| v.to_string() == name))?;
    r.limits.get(i).copied().flatten()
}

fn figure_outcome(
    case: &str,
    key: &str,
    (t, lower, upper): (&Target, &Option<Bound>, &Option<Bound>),
    r: &Record,
    figures: &[f64],
) -> Outcome {
    let f = &contract().figures[t.figure];
    let unit = t
        .unit
        .clone()
        .unwrap_or_else(|| unit_of(r, &f.signal.to_string()));
    let value = figures[t.figure] * t.scale;
    // (bound, its text, margin)
    let mut sides: Vec<(f64, String, f64)> = Vec::new();
    for (is_min, bound) in [(true, lower), (false, upper)] {
        let (b, text) = match bound {
            None => continue,
            Some(Bound::Value(b)) => (*b, g6(*b)),
            Some(Bound::Limit(name)) => match limit_of(r, name) {
                Some(l) => (l * t.scale, format!("{name} = {}", g6(l * t.scale))),
                None => (f64::NAN, format!("{name} (not read)")),
            },
        };
        sides.push((b, text, if is_min { value - b } else { b - value }));
    }
    let bound = match (lower, sides.as_slice()) {
        (_, [lo, hi]) => format!("in [{}, {}]", lo.1, hi.1),
        (Some(_), [lo]) => format!(">= {}", lo.1),
        (_, [hi]) => format!("<= {}", hi.1),
        _ => String::new(),
    };
    let passed = sides.iter().all(|s| s.2 >= 0.0);
    let margin = if sides.iter().any(|s| s.2.is_nan()) {
        "nan".to_string()
    } else {
        let mut nearest = &sides[0];
        for s in &sides[1..] {
            if s.2 < nearest.2 {
                nearest = s;
            }
        }
        let (b, _, m) = nearest;
        let mut text = with_unit(&g6(*m), &unit);
        if *b != 0.0 {
            text += &format!(" ({} %)", g(100.0 * m / b.abs(), 3));
        }
        text
    };
    let mut o = outcome(case, key, passed);
    o.measured = with_unit(&g6(value), &unit);
    o.bound = with_unit(&bound, &unit);
    o.margin = margin;
    o.note = early(r);
    o
}

/// The worst point of a reference comparison.
struct Worst {
    ratio: f64,
    signal: usize,
    index: usize,
    value: f64,
    reference: f64,
    band: f64,
}

fn reference_outcome(
    case: &str,
    e: &ReferenceSpec,
    r: &Record,
    reference: Option<&Reference>,
) -> Outcome {
    let mut o = outcome(case, "reference", false);
    let Some(reference) = reference else {
        o.measured = "no reference".into();
        o.bound = format!("{} (not written)", e.file);
        o.note = format!("{} does not exist and this run did not write it", e.file);
        return o;
    };
    let n_ref = reference.time.len();
    let band_text = format!(
        "rel_tol {}, abs_tol {}; {n_ref} samples of {}",
        g6(e.rel_tol),
        g6(e.abs_tol),
        e.file
    );
    let formula = format!("abs_tol + rel_tol |reference| ({band_text})");
    let t_run: Vec<f64> = (0..r.len()).map(|k| r.time(k)).collect();
    let (Some(&first), Some(&last)) = (t_run.first(), t_run.last()) else {
        o.measured = "no samples".into();
        o.bound = formula;
        o.note = early(r);
        return o;
    };
    let slack = contract().whole_steps_tolerance * r.step_size;
    let inside: Vec<bool> = reference
        .time
        .iter()
        .map(|&t| t >= first - slack && t <= last + slack)
        .collect();
    let mut worst: Option<Worst> = None;
    for (s, name) in e.signals.iter().enumerate() {
        let y = r.column(name).unwrap_or_default();
        let mut best: Option<Worst> = None;
        for (i, (&t, &rv)) in reference.time.iter().zip(&reference.columns[s]).enumerate() {
            let value = interpolate(&t_run, &y, t.max(first).min(last));
            let dev = (value - rv).abs();
            let band = e.abs_tol + e.rel_tol * rv.abs();
            let mut ratio = if dev == 0.0 { 0.0 } else { dev / band };
            if ratio.is_nan() || !inside[i] {
                ratio = f64::INFINITY;
            }
            if best.as_ref().is_none_or(|b| ratio > b.ratio) {
                best = Some(Worst {
                    ratio,
                    signal: s,
                    index: i,
                    value,
                    reference: rv,
                    band,
                });
            }
        }
        if let Some(b) = best
            && worst.as_ref().is_none_or(|w| b.ratio > w.ratio)
        {
            worst = Some(b);
        }
    }
    let Some(w) = worst else {
        return o;
    };
    let name = &e.signals[w.signal];
    let unit = unit_of(r, name);
    let t = reference.time[w.index];
    let mut notes = Vec::new();
    let note = early(r);
    if !note.is_empty() {
        notes.push(note);
    }
    if let Some(k) = inside.iter().position(|&i| !i) {
        notes.push(format!(
            "{} of the {n_ref} reference samples lie outside the run's samples (t = {} .. {} s), the first at t = {} s",
            inside.iter().filter(|&&i| !i).count(),
            g6(first),
            g6(last),
            g6(reference.time[k])
        ));
    }
    if w.ratio == 0.0 {
        o.measured = format!(
            "{} equal to the reference at every sample",
            e.signals.join(", ")
        );
        o.bound = formula;
        o.margin = "the whole band".into();
    } else if !inside[w.index] {
        o.measured = format!("no sample of the run at t = {} s", g6(t));
        o.bound = formula;
    } else {
        o.measured = format!(
            "{name} = {} at t = {} s, reference {}",
            with_unit(&g6(w.value), &unit),
            g6(t),
            with_unit(&g6(w.reference), &unit)
        );
        o.bound = format!("{} there ({band_text})", with_unit(&g6(w.band), &unit));
        o.margin = with_unit(&g6(w.band - (w.value - w.reference).abs()), &unit);
        if w.ratio.is_finite() {
            o.margin += &format!(" (deviation {} times the band)", g(w.ratio, 3));
        }
    }
    o.passed = w.ratio <= 1.0;
    o.note = notes.join("; ");
    o
}

/// The outcome of every expectation of `case` on the run `r`; `references[i]` is the data of
/// expectation i when it is a reference.
pub fn evaluate(case: &CaseFile, r: &Record, references: &[Option<Reference>]) -> Vec<Outcome> {
    let figures = r.figures();
    let name = &case.case.name;
    case.expectations
        .iter()
        .enumerate()
        .map(|(i, e)| match e {
            Expectation::Status { allowed, default } => status_outcome(name, allowed, *default, r),
            Expectation::Figure {
                key,
                target,
                lower,
                upper,
            } => figure_outcome(name, key, (target, lower, upper), r, &figures),
            Expectation::Reference(spec) => {
                reference_outcome(name, spec, r, references.get(i).and_then(Option::as_ref))
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Reports
// ---------------------------------------------------------------------------------------------

/// One case's run and verdicts.
pub struct CaseReport {
    pub name: String,
    pub path: PathBuf,
    /// The master's run line.
    pub summary: String,
    pub wall_time: f64,
    pub status: String,
    pub outcomes: Vec<Outcome>,
}

/// `text` for an XML attribute or element: the five entities, line breaks and tabs as character
/// references, and the characters XML 1.0 cannot hold as U+FFFD.
pub fn xml(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c if c < ' ' || c == '\u{fffe}' || c == '\u{ffff}' => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

/// JUnit XML: a testsuite per case, a testcase `case/key` per expectation, a failure with the
/// message (measured, bound, margin) where it does not hold.
pub fn junit(reports: &[CaseReport], master: &str) -> String {
    let total: usize = reports.iter().map(|r| r.outcomes.len()).sum();
    let failed = |os: &[Outcome]| os.iter().filter(|o| !o.passed).count();
    let all_failed: usize = reports.iter().map(|r| failed(&r.outcomes)).sum();
    let time: f64 = reports.iter().map(|r| r.wall_time).sum();
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        s,
        "<testsuites name=\"{}\" tests=\"{total}\" failures=\"{all_failed}\" errors=\"0\" time=\"{time:.3}\">",
        xml(master)
    );
    for r in reports {
        let _ = writeln!(
            s,
            "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\" time=\"{:.3}\">",
            xml(&r.name),
            r.outcomes.len(),
            failed(&r.outcomes),
            r.wall_time
        );
        s.push_str("    <properties>\n");
        for (name, value) in [
            ("case", r.path.display().to_string()),
            ("master", master.to_string()),
            ("status", r.status.clone()),
        ] {
            let _ = writeln!(
                s,
                "      <property name=\"{name}\" value=\"{}\" />",
                xml(&value)
            );
        }
        s.push_str("    </properties>\n");
        for o in &r.outcomes {
            let _ = writeln!(
                s,
                "    <testcase name=\"{}\" classname=\"{}\" time=\"0\">",
                xml(&o.name()),
                xml(&r.name)
            );
            let message = o.message();
            if !o.passed {
                let details = if o.details.is_empty() {
                    &message
                } else {
                    &o.details
                };
                let _ = writeln!(
                    s,
                    "      <failure message=\"{}\" type=\"expectation\">{}</failure>",
                    xml(&message),
                    xml(details)
                );
            }
            let _ = writeln!(s, "      <system-out>{}</system-out>", xml(&message));
            s.push_str("    </testcase>\n");
        }
        s.push_str("  </testsuite>\n");
    }
    s.push_str("</testsuites>\n");
    s
}

fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace('\n', " ")
}

/// The markdown summary: the counts, the run lines, a table of every expectation.
pub fn markdown(reports: &[CaseReport], master: &str) -> String {
    let outcomes: Vec<&Outcome> = reports.iter().flat_map(|r| &r.outcomes).collect();
    let failed = outcomes.iter().filter(|o| !o.passed).count();
    let mut s = format!(
        "## Co-simulation check ({master})\n\n{} expectations: {} passed, {failed} failed.\n\n",
        outcomes.len(),
        outcomes.len() - failed
    );
    for r in reports {
        let _ = writeln!(s, "- {}", cell(&r.summary));
    }
    s.push_str("\n| result | expectation | measured | bound | margin |\n|---|---|---|---|---|\n");
    for o in outcomes {
        let mut margin = o.margin.clone();
        if !o.note.is_empty() {
            margin += &format!("; {}", o.note);
        }
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            if o.passed { "pass" } else { "**FAIL**" },
            cell(&o.name()),
            cell(&o.measured),
            cell(&o.bound),
            cell(&margin)
        );
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Command line
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub cases: Vec<PathBuf>,
    pub junit: Option<PathBuf>,
    pub markdown: Option<PathBuf>,
    pub update_reference: bool,
    pub plant: PathBuf,
    pub controller: PathBuf,
    pub actuator: PathBuf,
}

fn path_value(p: &mut lexopt::Parser, flag: &str) -> Result<PathBuf, String> {
    p.value()
        .map(PathBuf::from)
        .map_err(|_| format!("{flag} needs a path (see --help)"))
}

/// The options after `check`, or `None` for --help.
pub fn parse(mut p: lexopt::Parser) -> Result<Option<Options>, String> {
    use lexopt::Arg::{Long, Short, Value as Positional};
    let mut o = Options {
        cases: Vec::new(),
        junit: None,
        markdown: None,
        update_reference: false,
        plant: crate::default_plant_fmu(),
        controller: crate::default_controller_fmu(),
        actuator: crate::default_actuator_fmu(),
    };
    while let Some(arg) = p.next().map_err(|e| format!("{e} (see --help)"))? {
        match arg {
            Short('h') | Long("help") => return Ok(None),
            Long("junit") => o.junit = Some(path_value(&mut p, "--junit")?),
            Long("markdown") => o.markdown = Some(path_value(&mut p, "--markdown")?),
            Long("update-reference") => o.update_reference = true,
            Long("plant") => o.plant = path_value(&mut p, "--plant")?,
            Long("controller") => o.controller = path_value(&mut p, "--controller")?,
            Long("actuator") => o.actuator = path_value(&mut p, "--actuator")?,
            Short(c) => return Err(format!("unknown option -{c} (see --help)")),
            Long(f) => return Err(format!("unknown option --{f} (see --help)")),
            Positional(v) => o.cases.push(v.into()),
        }
    }
    if o.cases.is_empty() {
        return Err("the following arguments are required: CASE.json (see --help)".into());
    }
    Ok(Some(o))
}

fn write_file(path: &Path, text: &str) -> Result<(), String> {
    let failed = |e: std::io::Error| format!("cannot write {}: {}", path.display(), reason(&e));
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(failed)?;
    }
    std::fs::write(path, text).map_err(failed)
}

fn reference_of(case: &CaseFile, spec: &ReferenceSpec) -> Result<Reference, String> {
    read_reference(Path::new(&spec.file), &spec.signals)
        .map_err(|e| format!("{}: expect.reference: {e}", case.path.display()))
}

/// Runs the check; `Ok(true)` when every expectation holds, `Err` for bad input.
pub fn run(o: &Options) -> Result<bool, String> {
    logging::install(false);
    let cases = o
        .cases
        .iter()
        .map(|p| read_case(p))
        .collect::<Result<Vec<_>, _>>()?;
    // The actuator FMU only when a case runs it.
    let three = cases.iter().any(|c| c.case.actuator.is_some());
    let actuator = three.then_some(("actuator", &o.actuator));
    for (flag, path) in [("plant", &o.plant), ("controller", &o.controller)]
        .into_iter()
        .chain(actuator)
    {
        if !path.is_file() {
            return Err(format!(
                "--{flag}: no FMU at {} (build it with ./build_fmu.sh)",
                path.display()
            ));
        }
    }
    // Every reference is read before any case runs, so bad input stops the check at once; with
    // --update-reference only after the run, if it is kept (a new signal is not in the old file).
    let mut references: Vec<Vec<Option<Reference>>> = Vec::new();
    for case in &cases {
        let mut refs = Vec::new();
        for e in &case.expectations {
            refs.push(match e {
                Expectation::Reference(spec) if !o.update_reference => {
                    if !Path::new(&spec.file).exists() {
                        return Err(format!(
                            "{}: expect.reference: no file {} (write it from a run with --update-reference)",
                            case.path.display(),
                            spec.file
                        ));
                    }
                    Some(reference_of(case, spec)?)
                }
                _ => None,
            });
        }
        references.push(refs);
    }
    let plant = Fmu::load(&o.plant)?;
    let controller = Fmu::load(&o.controller)?;
    let actuator = actuator.map(|(_, path)| Fmu::load(path)).transpose()?;

    let mut reports = Vec::new();
    for (case, mut refs) in cases.iter().zip(references) {
        let record = master::run_loaded_with(&case.case, &plant, &controller, actuator.as_ref())
            .map_err(|e| format!("{}: {e}", case.path.display()))?;
        let allowed = match &case.expectations[0] {
            Expectation::Status { allowed, .. } => allowed.clone(),
            _ => Vec::new(),
        };
        let name = &case.case.name;
        for (i, e) in case.expectations.iter().enumerate() {
            let Expectation::Reference(spec) = e else {
                continue;
            };
            if !o.update_reference {
                continue;
            }
            let status = record.status.label();
            if allowed.iter().any(|a| a == status) && !record.is_empty() {
                let path = Path::new(&spec.file);
                let n = write_reference(path, &record, &spec.signals, spec.every)?;
                println!(
                    "{name}: wrote {} ({n} samples of {})",
                    spec.file,
                    spec.signals.join(", ")
                );
                refs[i] = Some(reference_of(case, spec)?);
            } else {
                println!(
                    "{name}: kept {}: the run ended with {status}, not {}",
                    spec.file,
                    allowed.join(" or ")
                );
                refs[i] = if Path::new(&spec.file).exists() {
                    Some(reference_of(case, spec)?)
                } else {
                    None
                };
            }
        }
        let outcomes = evaluate(case, &record, &refs);
        let summary = record.summary();
        let report = CaseReport {
            name: name.clone(),
            path: case.path.clone(),
            summary: summary.lines().next().unwrap_or("").to_string(),
            wall_time: record.wall_time,
            status: record.status.label().to_string(),
            outcomes,
        };
        println!("{}", report.summary);
        for o in &report.outcomes {
            println!(
                "  {} {}: {}",
                if o.passed { "pass" } else { "FAIL" },
                o.name(),
                o.message()
            );
        }
        reports.push(report);
    }
    let total: usize = reports.iter().map(|r| r.outcomes.len()).sum();
    let failed = reports
        .iter()
        .flat_map(|r| &r.outcomes)
        .filter(|o| !o.passed)
        .count();
    println!(
        "{MASTER}: {total} expectations, {} passed, {failed} failed",
        total - failed
    );
    if let Some(path) = &o.junit {
        write_file(path, &junit(&reports, MASTER))?;
        println!("  wrote {}", path.display());
    }
    if let Some(path) = &o.markdown {
        write_file(path, &markdown(&reports, MASTER))?;
        println!("  wrote {}", path.display());
    }
    Ok(failed == 0)
}

/// `cosim-native check ...`: `args` are the arguments after `check`.
pub fn command(args: lexopt::Parser) -> ExitCode {
    match parse(args) {
        Ok(None) => {
            println!("{USAGE}");
            ExitCode::SUCCESS
        }
        Ok(Some(options)) => match run(&options) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::from(1),
            Err(e) => {
                eprintln!("{MASTER}: {e}");
                ExitCode::from(2)
            }
        },
        Err(e) => {
            eprintln!("{MASTER}: {e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_like_c_percent_g() {
        let cases = [
            (3.7720561e-5, "3.77206e-05"),
            (0.0013817, "0.0013817"),
            (0.000179501, "0.000179501"),
            (9.3e8, "9.3e+08"),
            (123456.0, "123456"),
            (1234567.0, "1.23457e+06"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (-2.5, "-2.5"),
            (0.0, "0"),
            (-0.0, "-0"),
            (f64::NAN, "nan"),
            (f64::NEG_INFINITY, "-inf"),
        ];
        for (v, text) in cases {
            assert_eq!(g6(v), text, "{v:e}");
        }
        // Ties round to even, as C and Python do.
        assert_eq!(g(0.125, 2), "0.12");
        assert_eq!(g(0.375, 2), "0.38");
        assert_eq!(g(58.8, 3), "58.8");
    }

    #[test]
    fn the_contract_names_the_figures_and_their_aliases() {
        let v = vocabulary();
        let keys: Vec<&str> = v.targets.iter().map(|t| t.key.as_str()).collect();
        for k in [
            "peak_x",
            "max_e_theta",
            "peak_sigma",
            "max_e_theta_deg",
            "max_e_theta_controller",
            "max_e_theta_controller_deg",
            "max_sigma",
        ] {
            assert!(keys.contains(&k), "{k} in {keys:?}");
        }
        let deg = v.target("max_e_theta_deg").unwrap();
        let true_error = &contract().figures[deg.figure];
        assert_eq!(true_error.name, "max_e_theta");
        assert_eq!(true_error.signal.to_string(), "controller.theta_ref");
        assert_eq!(
            true_error
                .minus
                .as_ref()
                .map(ToString::to_string)
                .as_deref(),
            Some("plant.theta")
        );
        assert_eq!(deg.unit.as_deref(), Some("deg"));
        assert_eq!(v.limits, ["plant.sigma_ult"]);
        assert_eq!(v.statuses, ["OK", "Warning", "Discard", "Error"]);
    }

    fn parsed(json: &str) -> Result<Vec<Expectation>, String> {
        parse_expect(Some(&serde_json::from_str::<Value>(json).unwrap()))
    }

    #[test]
    fn an_expect_block_reads_in_order_with_the_status_first() {
        let e = parsed(
            r#"{"peak_x": {"min": 1e-6, "max": 2e-6}, "status": "DISCARD",
                "max_sigma": {"max_of": "plant.sigma_ult"}, "about": "why",
                "reference": {"file": "r.csv", "signals": ["plant.x"], "rel_tol": 1e-6}}"#,
        )
        .unwrap();
        let keys: Vec<&str> = e.iter().map(Expectation::key).collect();
        assert_eq!(keys, ["status", "peak_x", "max_sigma", "reference"]);
        assert_eq!(
            e[0],
            Expectation::Status {
                allowed: vec!["Discard".into()],
                default: false
            }
        );
        let Expectation::Reference(r) = &e[3] else {
            panic!()
        };
        assert_eq!((r.rel_tol, r.abs_tol, r.every), (1e-6, 0.0, 1));
        let none = parse_expect(None).unwrap();
        assert_eq!(
            none,
            [Expectation::Status {
                allowed: vec!["OK".into(), "Warning".into()],
                default: true
            }]
        );
    }

    #[test]
    fn a_malformed_expectation_is_refused_naming_its_key() {
        let cases = [
            (r#"{"peak_y": {"max": 1}}"#, "expect.peak_y: no such figure"),
            (
                r#"{"peak_x": {"maximum": 1}}"#,
                "expect.peak_x: unknown bound 'maximum'",
            ),
            (
                r#"{"peak_x": {"max": "38"}}"#,
                "expect.peak_x.max must be a finite number, got \"38\"",
            ),
            (
                r#"{"peak_x": {"max": true}}"#,
                "expect.peak_x.max must be a finite number",
            ),
            (r#"{"peak_x": {}}"#, "expect.peak_x has no bound"),
            (
                r#"{"peak_x": 3}"#,
                "expect.peak_x must be an object of bounds",
            ),
            (
                r#"{"peak_x": {"min": 2, "max": 1}}"#,
                "expect.peak_x: min = 2 is above max = 1",
            ),
            (
                r#"{"peak_x": {"max": 1, "max_of": "plant.sigma_ult"}}"#,
                "expect.peak_x: max and max_of both given",
            ),
            (
                r#"{"max_sigma": {"max_of": "plant.E"}}"#,
                "expect.max_sigma.max_of = \"plant.E\" is not a variable",
            ),
            (
                r#"{"status": "okay"}"#,
                "expect.status: 'okay' is none of ok, warning, discard, error",
            ),
            (r#"{"status": []}"#, "expect.status is an empty list"),
            (r#"{"status": 0}"#, "expect.status must be a text"),
            (r#"{"about": 1}"#, "expect.about must be a text"),
            (
                r#"{"reference": {"signals": ["plant.x"], "rel_tol": 0}}"#,
                "expect.reference.file must be a path",
            ),
            (
                r#"{"reference": {"file": "r.csv", "signals": [], "rel_tol": 0}}"#,
                "expect.reference.signals must be",
            ),
            (
                r#"{"reference": {"file": "r.csv", "signals": ["plant.y"], "rel_tol": 0}}"#,
                "expect.reference.signals[0] = \"plant.y\" is not a recorded signal",
            ),
            (
                r#"{"reference": {"file": "r.csv", "signals": ["plant.x", "plant.x"], "abs_tol": 0}}"#,
                "expect.reference.signals[1]: plant.x is listed twice",
            ),
            (
                r#"{"reference": {"file": "r.csv", "signals": ["plant.x"]}}"#,
                "expect.reference needs rel_tol and/or abs_tol",
            ),
            (
                r#"{"reference": {"file": "r.csv", "signals": ["plant.x"], "rel_tol": -1}}"#,
                "expect.reference.rel_tol = -1 is negative",
            ),
            (
                r#"{"reference": {"file": "r.csv", "signals": ["plant.x"], "rel_tol": 0, "every": 0}}"#,
                "expect.reference.every must be a whole number >= 1",
            ),
            (
                r#"{"reference": {"file": "r.csv", "signals": ["plant.x"], "tol": 0}}"#,
                "expect.reference: unknown key 'tol'",
            ),
            (r#"[1]"#, "expect must be an object"),
        ];
        for (json, message) in cases {
            let e = parsed(json).unwrap_err();
            assert!(e.starts_with(message), "{json}: {e}");
        }
    }

    #[test]
    fn interpolation_is_exact_on_the_grid_and_linear_between() {
        let t = [0.0, 1.0, 2.0];
        let y = [0.1, 0.7, -0.3];
        assert_eq!(interpolate(&t, &y, 0.0), 0.1);
        assert_eq!(interpolate(&t, &y, 1.0), 0.7);
        assert_eq!(interpolate(&t, &y, 2.0), -0.3);
        assert!((interpolate(&t, &y, 1.5) - 0.2).abs() < 1e-15);
        assert_eq!(interpolate(&[3.0], &[4.0], 3.0), 4.0);
    }

    #[test]
    fn a_reference_keeps_every_nth_sample_and_the_last() {
        assert_eq!(reference_rows(7, 3), [0, 3, 6]);
        assert_eq!(reference_rows(8, 3), [0, 3, 6, 7]);
        assert_eq!(reference_rows(1, 50), [0]);
        assert!(reference_rows(0, 5).is_empty());
    }

    #[test]
    fn xml_text_is_escaped_and_kept_valid() {
        assert_eq!(
            xml("a<b & \"c\" 'd'>\n\u{1}"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;&#10;\u{fffd}"
        );
    }

    fn temp(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("cosim-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn a_bad_reference_file_is_refused_naming_the_line() {
        let signals = ["plant.x".to_string()];
        let ok = temp("ok.csv", "time [s],plant.x [m]\n0e0,1e-6\n1e-6,2e-6\n");
        let r = read_reference(&ok, &signals).unwrap();
        assert_eq!(
            (r.time, r.columns),
            (vec![0.0, 1e-6], vec![vec![1e-6, 2e-6]])
        );
        let cases = [
            ("a.csv", "", "empty (no header)"),
            (
                "b.csv",
                "t,plant.x\n0,1\n",
                "the first column is 't', not 'time'",
            ),
            (
                "c.csv",
                "time [s],plant.v\n0,1\n",
                "no column plant.x (it has: time, plant.v)",
            ),
            (
                "d.csv",
                "time,plant.x\n0,1\n0,2\n",
                "line 3: time 0 s does not increase",
            ),
            (
                "e.csv",
                "time,plant.x\n0,abc\n",
                "line 2: 'abc' is not a number",
            ),
            (
                "f.csv",
                "time,plant.x\n0,NaN\n",
                "line 2: NaN is not a finite number",
            ),
            (
                "g.csv",
                "time,plant.x\n0\n",
                "line 2: 1 cells, the header has 2",
            ),
            ("h.csv", "time,plant.x\n", "no samples"),
        ];
        for (name, text, message) in cases {
            let e = read_reference(&temp(name, text), &signals).unwrap_err();
            assert!(e.contains(message), "{name}: {e}");
        }
        let missing = read_reference(Path::new("/nonexistent/r.csv"), &signals).unwrap_err();
        assert_eq!(
            missing,
            "cannot read /nonexistent/r.csv: No such file or directory"
        );
    }

    /// A complete run of `x` samples (the rest 0) on the grid 0, 1e-6, ...
    fn record(x: &[f64]) -> Record {
        let c = contract();
        let mut units = vec!["s".to_string()];
        units.extend(c.column_names()[1..].iter().map(|_| "m".to_string()));
        let mut r = Record::new("t".into(), 0.0, 1e-6, &crate::contract::Role::PAIR, units);
        r.plan(x.len() - 1);
        let i = c
            .column(&crate::contract::Signal::parse("plant.x").unwrap())
            .unwrap();
        for &v in x {
            let mut row = vec![0.0; c.width()];
            row[i] = v;
            r.push(&row);
        }
        r.steps = x.len() - 1;
        r
    }

    fn case(expect: &str) -> CaseFile {
        CaseFile {
            path: "c.json".into(),
            case: Case {
                name: "c".into(),
                ..Case::default()
            },
            expectations: parsed(expect).unwrap(),
        }
    }

    #[test]
    fn a_figure_reports_its_value_bound_and_margin() {
        let r = record(&[0.0, 2e-6, -3e-6]);
        let c = case(r#"{"peak_x": {"min": 1e-6, "max": 2.5e-6}}"#);
        let o = &evaluate(&c, &r, &[])[1];
        assert!(!o.passed);
        assert_eq!(
            o.message(),
            "measured 3e-06 m, bound in [1e-06, 2.5e-06] m, margin -5e-07 m (-20 %)"
        );
        let c = case(r#"{"peak_x": {"min": 1e-6}}"#);
        let o = &evaluate(&c, &r, &[])[1];
        assert!(o.passed);
        assert_eq!(o.margin, "2e-06 m (200 %)");
        // A limit the run did not read never holds.
        let c = case(r#"{"max_sigma": {"max_of": "plant.sigma_ult"}}"#);
        let o = &evaluate(&c, &r, &[])[1];
        assert!(!o.passed);
        assert_eq!(o.bound, "<= plant.sigma_ult (not read) m");
    }

    #[test]
    fn a_reference_reports_its_worst_point() {
        let r = record(&[0.0, 2e-6, 4e-6]);
        let c = case(
            r#"{"reference": {"file": "r.csv", "signals": ["plant.x"], "rel_tol": 1e-3, "abs_tol": 1e-12}}"#,
        );
        // On another grid: at 0.5 us the run interpolates to 1e-6.
        let good = Reference {
            time: vec![0.5e-6, 1e-6, 2e-6],
            columns: vec![vec![1e-6, 2e-6, 4e-6]],
        };
        let o = &evaluate(&c, &r, &[None, Some(good.clone())])[1];
        assert!(o.passed, "{}", o.message());
        assert_eq!(o.margin, "the whole band");
        let mut bad = good.clone();
        bad.columns[0][1] = 2.01e-6;
        let o = &evaluate(&c, &r, &[None, Some(bad)])[1];
        assert!(!o.passed);
        assert!(
            o.measured == "plant.x = 2e-06 m at t = 1e-06 s, reference 2.01e-06 m",
            "{}",
            o.measured
        );
        assert!(
            o.bound.starts_with(
                "2.011e-09 m there (rel_tol 0.001, abs_tol 1e-12; 3 samples of r.csv)"
            )
        );
        let mut late = good;
        late.time.push(3e-6);
        late.columns[0].push(6e-6);
        let o = &evaluate(&c, &r, &[None, Some(late)])[1];
        assert!(!o.passed);
        assert_eq!(o.measured, "no sample of the run at t = 3e-06 s");
        assert!(
            o.note
                .contains("1 of the 4 reference samples lie outside the run's samples")
        );
    }

    #[test]
    fn the_options_name_what_is_wrong() {
        let opts = |a: &[&str]| parse(lexopt::Parser::from_args(a));
        let o = opts(&[
            "a.json",
            "b.json",
            "--junit=r/j.xml",
            "--markdown",
            "m.md",
            "--update-reference",
            "--actuator",
            "a.fmu",
        ])
        .unwrap()
        .unwrap();
        assert_eq!(o.cases, [PathBuf::from("a.json"), PathBuf::from("b.json")]);
        assert_eq!(o.actuator, PathBuf::from("a.fmu"));
        assert_eq!(o.junit, Some(PathBuf::from("r/j.xml")));
        assert!(o.update_reference);
        assert!(opts(&["--help"]).unwrap().is_none());
        let err = |a: &[&str]| opts(a).unwrap_err();
        assert_eq!(
            err(&[]),
            "the following arguments are required: CASE.json (see --help)"
        );
        assert_eq!(
            err(&["a.json", "--bogus"]),
            "unknown option --bogus (see --help)"
        );
        assert_eq!(
            err(&["a.json", "--junit"]),
            "--junit needs a path (see --help)"
        );
    }
}
