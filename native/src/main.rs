//! `cosim-native`: runs the closed loop of a plant and a controller FMU with this product's
//! interface, from a case file or from defaults plus overrides, writes the CSV and prints a
//! summary with the figures of the Python reference master (`python -m cosim.master`).

use cosim_native::case::{Assignment, Case};
use cosim_native::{logging, master};
use serde_json::Value;
use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "\
usage: cosim-native [CASE.json] [options]

Runs the closed loop of the plant FMU (CompliantMechanism) and the controller FMU
(FeedbackLinearizingController) with the exchange of cosim/master.py and prints its summary.
Without a case file the FMUs' defaults are used, changed by --set / --profile.

options:
  --csv PATH             write every signal (SI units) to PATH, the Python master's columns
  --plant FMU            plant FMU (default: dist/CompliantMechanism.fmu of this workspace)
  --controller FMU       controller FMU (default: dist/FeedbackLinearizingController.fmu)
  --set FMU.NAME=VALUE   set a variable by name before initialization; FMU is plant,
                         controller or both; VALUE is JSON (2e-7, true, \"text\") or plain
                         text (repeatable), e.g. --set plant.r=1e-4 --set both.h=1e-6
  --profile TEXT         the controller's profile (a preset name or grammar text), the same
                         as --set controller.profile=TEXT
  --step-size H          communication step [s] (default: the case's, else the FMU's)
  --stop-time T          stop time [s] (default: the case's, else the profile's duration,
                         else the FMU's)
  --tolerance TOL        tolerance for fmi2SetupExperiment (default: the case's, else the
                         FMU's own)
  --log                  echo the FMUs' log lines to stderr
  -h, --help             this text

exit status: 0 run completed, 1 a call returned fmi2Discard/fmi2Error, 2 bad usage or input";

struct Options {
    case: Option<PathBuf>,
    csv: Option<PathBuf>,
    plant: PathBuf,
    controller: PathBuf,
    assignments: Vec<Assignment>,
    step_size: Option<f64>,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    log: bool,
}

fn number(flag: &str, value: Option<String>) -> Result<f64, String> {
    let v = value.ok_or_else(|| format!("{flag} needs a value"))?;
    v.parse()
        .map_err(|_| format!("{flag}: '{v}' is not a number"))
}

fn parse(args: impl Iterator<Item = String>) -> Result<Option<Options>, String> {
    let mut o = Options {
        case: None,
        csv: None,
        plant: cosim_native::default_plant_fmu(),
        controller: cosim_native::default_controller_fmu(),
        assignments: Vec::new(),
        step_size: None,
        stop_time: None,
        tolerance: None,
        log: false,
    };
    let mut args = args.peekable();
    while let Some(arg) = args.next() {
        // --flag=value is accepted as well as --flag value.
        let (flag, inline) = match arg.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => (arg.clone(), None),
        };
        let mut value = || inline.clone().or_else(|| args.next());
        match flag.as_str() {
            "-h" | "--help" => return Ok(None),
            "--csv" => o.csv = Some(value().ok_or("--csv needs a path")?.into()),
            "--plant" => o.plant = value().ok_or("--plant needs a path")?.into(),
            "--controller" => o.controller = value().ok_or("--controller needs a path")?.into(),
            "--set" => o.assignments.push(Assignment::parse(
                &value().ok_or("--set needs FMU.NAME=VALUE")?,
            )?),
            "--profile" => o.assignments.push(Assignment {
                target: cosim_native::case::Target::Controller,
                name: "profile".into(),
                value: Value::String(value().ok_or("--profile needs a text")?),
            }),
            "--step-size" => o.step_size = Some(number("--step-size", value())?),
            "--stop-time" => o.stop_time = Some(number("--stop-time", value())?),
            "--tolerance" => o.tolerance = Some(number("--tolerance", value())?),
            "--log" => o.log = true,
            f if f.starts_with('-') && f.len() > 1 => return Err(format!("unknown option {f}")),
            _ if o.case.is_none() => o.case = Some(arg.into()),
            _ => return Err(format!("unexpected argument '{arg}'")),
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
    if o.tolerance.is_some() {
        case.tolerance = o.tolerance;
    }
    let record = master::run(&case, &o.plant, &o.controller)?;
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

fn main() -> ExitCode {
    match parse(std::env::args().skip(1)) {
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
            eprintln!("cosim-native: {e}\n\n{USAGE}");
            ExitCode::from(2)
        }
    }
}
