//! `cosim-native`: runs the closed loop of a plant and a controller FMU with this product's
//! interface (and the actuator FMU between them in a case with an actuator section), from a
//! case file or from defaults plus overrides, writes the CSV and prints a summary with the
//! figures of the Python reference master (`python -m cosim.master`).

use cosim_native::case::{Assignment, Case};
use cosim_native::{logging, master};
use serde_json::Value;
use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "\
usage: cosim-native [CASE.json] [options]
       cosim-native check CASE.json... [--junit FILE] [--markdown FILE] [--update-reference]
                                       (cosim-native check --help)

Runs the closed loop of the plant FMU (CompliantMechanism) and the controller FMU
(FeedbackLinearizingController), with the actuator FMU (ElectromagneticActuator) between them
in a case with an \"actuator\" section, with the exchange of cosim/master.py and prints its
summary. Without a case file the FMUs' defaults are used, changed by --set / --profile.

options:
  --csv PATH             write every signal (SI units) to PATH, the Python master's columns
  --plant FMU            plant FMU (default: dist/CompliantMechanism.fmu of this workspace)
  --controller FMU       controller FMU (default: dist/FeedbackLinearizingController.fmu)
  --actuator FMU         actuator FMU, run between controller and plant in a case with an
                         \"actuator\" section (default: dist/ElectromagneticActuator.fmu)
  --set FMU.NAME=VALUE   set a variable by name before initialization; FMU is plant,
                         controller, both or actuator (which adds the actuator); both sets
                         the controller and the model it models: the plant's mechanism
                         parameters, the actuator's coil parameters (R_coil, L_coil, K_f,
                         V_max, command_delay); VALUE is JSON (2e-7, true, \"text\") or
                         plain text (repeatable), e.g. --set plant.r=1e-4 --set both.h=1e-6
  --profile TEXT         the controller's profile (a preset name or grammar text), the same
                         as --set controller.profile=TEXT
  --step-size H          communication step [s] (default: the case's, else the FMU's)
  --stop-time T          stop time [s] (default: the case's, else the profile's duration:
                         the controller FMU's profile_duration)
  --tolerance TOL        tolerance for fmi2SetupExperiment (default: the case's, else the
                         FMU's own)
  --order ORDER          exchange at a communication point: standard (FMI 2.0: step, read
                         outputs, set inputs; the default) or feedthrough (set x, v, then
                         read F at the same point)
  --substeps N           the plant takes N steps per communication step, the force
                         re-expanded at each (with the controller's hold above zero_order,
                         its derivatives passed; default: the case's substeps, else 1)
  --log                  echo the FMUs' log lines to stderr
  -h, --help             this text

The summary's crank error is the plant's, max |theta_ref - plant.theta|, then the controller's
estimate (its e_theta). A warning (one line on stderr, status Warning) says when the FMUs'
mechanism parameters, or the actuator's and the controller's coil parameters, differ (set both
with both.NAME; a case lists deliberate differences under \"mismatch\") or when the step is too
large for the controller's law (docs/step_size.md).

exit status: 0 run completed, 1 a call returned fmi2Discard/fmi2Error, 2 bad usage or input
(one line on stderr)";

struct Options {
    case: Option<PathBuf>,
    csv: Option<PathBuf>,
    plant: PathBuf,
    controller: PathBuf,
    actuator: PathBuf,
    assignments: Vec<Assignment>,
    step_size: Option<f64>,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    order: Option<String>,
    substeps: Option<usize>,
    log: bool,
}

/// The value of `flag` as text; `missing` when there is none.
fn text(p: &mut lexopt::Parser, flag: &str, missing: &str) -> Result<String, String> {
    let value = p.value().map_err(|_| missing.to_string())?;
    value
        .into_string()
        .map_err(|v| format!("{flag}: '{}' is not UTF-8", v.to_string_lossy()))
}

fn number(p: &mut lexopt::Parser, flag: &str) -> Result<f64, String> {
    let v = text(p, flag, &format!("{flag} needs a value"))?;
    v.parse()
        .map_err(|_| format!("{flag}: '{v}' is not a number"))
}

/// The options, or `None` for --help. `--flag value` and `--flag=value` both work.
fn parse(mut p: lexopt::Parser) -> Result<Option<Options>, String> {
    use lexopt::Arg::{Long, Short, Value as Positional};
    let mut o = Options {
        case: None,
        csv: None,
        plant: cosim_native::default_plant_fmu(),
        controller: cosim_native::default_controller_fmu(),
        actuator: cosim_native::default_actuator_fmu(),
        assignments: Vec::new(),
        step_size: None,
        stop_time: None,
        tolerance: None,
        order: None,
        substeps: None,
        log: false,
    };
    while let Some(arg) = p.next().map_err(|e| e.to_string())? {
        match arg {
            Short('h') | Long("help") => return Ok(None),
            Long("csv") => o.csv = Some(text(&mut p, "--csv", "--csv needs a path")?.into()),
            Long("plant") => o.plant = text(&mut p, "--plant", "--plant needs a path")?.into(),
            Long("controller") => {
                o.controller = text(&mut p, "--controller", "--controller needs a path")?.into()
            }
            Long("actuator") => {
                o.actuator = text(&mut p, "--actuator", "--actuator needs a path")?.into()
            }
            Long("set") => o.assignments.push(Assignment::parse(&text(
                &mut p,
                "--set",
                "--set needs FMU.NAME=VALUE",
            )?)?),
            Long("profile") => o.assignments.push(Assignment {
                target: cosim_native::case::Target::Controller,
                name: "profile".into(),
                value: Value::String(text(&mut p, "--profile", "--profile needs a text")?),
            }),
            Long("step-size") => o.step_size = Some(number(&mut p, "--step-size")?),
            Long("stop-time") => o.stop_time = Some(number(&mut p, "--stop-time")?),
            Long("tolerance") => o.tolerance = Some(number(&mut p, "--tolerance")?),
            Long("order") => {
                let order = text(&mut p, "--order", "--order needs standard or feedthrough")?;
                o.order = Some(Case::check_order(&order).map_err(|e| format!("--order: {e}"))?);
            }
            Long("substeps") => {
                let n = number(&mut p, "--substeps")?;
                o.substeps = Some(Case::check_substeps(n).map_err(|e| format!("--substeps: {e}"))?);
            }
            Long("log") => o.log = true,
            Short(c) => return Err(format!("unknown option -{c}")),
            Long(f) => return Err(format!("unknown option --{f}")),
            Positional(v) if o.case.is_none() => o.case = Some(v.into()),
            Positional(v) => {
                return Err(format!("unexpected argument '{}'", v.to_string_lossy()));
            }
        }
    }
    Ok(Some(o))
}

fn run(o: &Options) -> Result<bool, String> {
    logging::install(o.log);
    let mut case = match &o.case {
        Some(path) => Case::load(path)?,
        None => Case {
            name: "native".into(),
            ..Case::default()
        },
    };
    for a in &o.assignments {
        case.apply(a);
    }
    if o.step_size.is_some() {
        case.step_size = o.step_size;
    }
    if o.stop_time.is_some() {
        case.stop_time = o.stop_time;
    }
    if let Some(n) = o.substeps {
        case.substeps = n;
    }
    if let Some(order) = &o.order {
        case.order = order.clone();
    }
    if o.tolerance.is_some() {
        case.tolerance = o.tolerance;
    }
    let record = master::run(&case, &o.plant, &o.controller, &o.actuator)?;
    println!("{}", record.summary());
    if let Some(path) = &o.csv {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
        let file = std::fs::File::create(path)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        record
            .write_csv(file)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        println!("  wrote {}", path.display());
    }
    Ok(record.ok())
}

/// The subcommands: a first argument that names one runs it on the arguments after it (a case
/// file of that name is `./NAME`); anything else is one run.
const SUBCOMMANDS: &[(&str, Subcommand)] = &[("check", cosim_native::check::command)];

/// A subcommand: the arguments after its name to an exit status.
type Subcommand = fn(lexopt::Parser) -> ExitCode;

fn main() -> ExitCode {
    let first = std::env::args_os().nth(1);
    if let Some((_, command)) = SUBCOMMANDS
        .iter()
        .find(|(name, _)| first.as_deref() == Some(std::ffi::OsStr::new(name)))
    {
        return command(lexopt::Parser::from_args(std::env::args_os().skip(2)));
    }
    if std::env::args_os().nth(1).is_some_and(|a| a == "batch") {
        let args = lexopt::Parser::from_args(std::env::args_os().skip(2));
        return cosim_native::batch::command(args);
    }
    match parse(lexopt::Parser::from_env()) {
        Ok(None) => {
            println!("{USAGE}");
            ExitCode::SUCCESS
        }
        Ok(Some(options)) => match run(&options) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::from(1),
            Err(e) => {
                eprintln!("cosim-native: {e}");
                ExitCode::from(2)
            }
        },
        Err(e) => {
            eprintln!("cosim-native: {e} (see --help)");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(args: &[&str]) -> Result<Option<Options>, String> {
        parse(lexopt::Parser::from_args(args))
    }

    #[test]
    fn flags_take_their_value_after_a_space_or_an_equals_sign() {
        let o = options(&[
            "case.json",
            "--csv=out.csv",
            "--step-size",
            "2e-8",
            "--stop-time=1e-5",
            "--set",
            "plant.r=1e-4",
            "--profile",
            "rise 1us to 60deg; dwell 1us",
            "--log",
            "--actuator=a.fmu",
        ])
        .unwrap()
        .unwrap();
        assert_eq!(o.case, Some(PathBuf::from("case.json")));
        assert_eq!(o.csv, Some(PathBuf::from("out.csv")));
        assert_eq!(
            (o.step_size, o.stop_time, o.tolerance),
            (Some(2e-8), Some(1e-5), None)
        );
        assert_eq!(o.assignments.len(), 2);
        assert_eq!(o.assignments[1].value, "rise 1us to 60deg; dwell 1us");
        assert!(o.log);
        assert_eq!(o.actuator, PathBuf::from("a.fmu"));
        assert!(options(&["--help"]).unwrap().is_none());
        assert!(options(&["-h", "--bogus"]).unwrap().is_none());
    }

    #[test]
    fn bad_usage_is_named() {
        let err = |args: &[&str]| options(args).err().unwrap();
        assert_eq!(err(&["--bogus"]), "unknown option --bogus");
        assert_eq!(err(&["-x"]), "unknown option -x");
        assert_eq!(err(&["--step-size"]), "--step-size needs a value");
        assert_eq!(
            err(&["--step-size", "abc"]),
            "--step-size: 'abc' is not a number"
        );
        assert_eq!(err(&["--csv"]), "--csv needs a path");
        assert_eq!(err(&["a.json", "b.json"]), "unexpected argument 'b.json'");
        assert!(err(&["--set", "plant=1"]).starts_with("expected plant.NAME=VALUE"));
        // a value that starts with a dash is still a value
        let o = options(&["--stop-time", "-1"]).unwrap().unwrap();
        assert_eq!(o.stop_time, Some(-1.0));
    }
}
