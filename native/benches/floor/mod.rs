//! The closed loop without FMI: the plant and controller models called directly through their
//! [`Model`] trait methods (`set_real`, `get_real`, `do_step`), with the exchange of
//! `cosim_native::master` and the same record. It is the floor the native master is measured
//! against: what is left when the FMI layer, the shared libraries and the master's bookkeeping
//! cost nothing. The model code comes in through [`models`] alone.

pub mod models;

use cosim_native::case::Case;
use cosim_native::contract::{Role, contract};
use cosim_native::master::Experiment;
use cosim_native::record::{Record, Status};
use models::{ByReference, Controller, Kind, Model, ModelError, Plant, StepError, Variable, named};
use serde_json::{Map, Value};
use std::time::Instant;

fn vr_of<M: Model>(name: &str) -> Result<Variable, String> {
    named(M::VARIABLES, name)
        .copied()
        .ok_or_else(|| format!("{} has no variable '{name}'", M::MODEL_IDENTIFIER))
}

fn vrs_of<M: Model, S: AsRef<str>>(names: &[S]) -> Result<Vec<u32>, String> {
    names
        .iter()
        .map(|n| Ok(vr_of::<M>(n.as_ref())?.vr))
        .collect()
}

/// Sets `name` = `value` on the model by its type (Enumerations by number only: the item names
/// are in the XML, not in the model's table).
fn set<M: Model>(model: &mut M, name: &str, value: &Value) -> Result<(), String> {
    let var = vr_of::<M>(name)?;
    let bad = || format!("{name}: {value} does not fit a {:?}", var.kind);
    let whole = || {
        value
            .as_f64()
            .filter(|x| x.fract() == 0.0 && !value.is_boolean())
            .map(|x| x as i32)
            .ok_or_else(bad)
    };
    let result = match var.kind {
        Kind::Real => model.set_real(var.vr, value.as_f64().ok_or_else(bad)?),
        Kind::Integer | Kind::Enumeration => model.set_integer(var.vr, whole()?),
        Kind::Boolean => model.set_boolean(
            var.vr,
            match value {
                Value::Bool(b) => *b,
                _ => whole()? != 0,
            },
        ),
        Kind::String => model.set_string(var.vr, value.as_str().ok_or_else(bad)?),
    };
    result.map_err(|e| format!("{name}: {e}"))
}

fn set_all<M: Model>(model: &mut M, values: &Map<String, Value>) -> Result<(), String> {
    values.iter().try_for_each(|(n, v)| set(model, n, v))
}

/// Runs `case` over `ex` on the models themselves. Any refusal is an `Err` (this is a benchmark
/// floor, not a master).
pub fn run(case: &Case, ex: &Experiment) -> Result<Record, String> {
    let start = Instant::now();
    if case.actuator.is_some() {
        return Err("the floor runs the plant and the controller only".into());
    }
    let mut plant = Plant::new();
    let mut controller = Controller::new();
    set_all(&mut plant, &case.plant)?;
    set_all(&mut controller, &case.controller)?;
    let c = contract();
    let t_s = &c.step_size_parameter;
    if !case.parameters(t_s.role).contains_key(&t_s.name) {
        let step = Value::from(ex.step_size);
        match t_s.role {
            Role::Plant => set(&mut plant, &t_s.name, &step)?,
            Role::Controller => set(&mut controller, &t_s.name, &step)?,
            Role::Actuator => return Err(format!("{t_s}: the floor has no actuator")),
        }
    }
    let plant_out = vrs_of::<Plant, _>(c.outputs(Role::Plant))?;
    let controller_out = vrs_of::<Controller, _>(c.outputs(Role::Controller))?;
    let links = |from, to| {
        let l = c.links(from, to);
        let names: Vec<&str> = l.iter().map(|(_, n)| *n).collect();
        (l.iter().map(|(i, _)| *i).collect::<Vec<_>>(), names)
    };
    let (controller_from, names) = links(Role::Plant, Role::Controller);
    let controller_in = vrs_of::<Controller, _>(&names)?;
    let (plant_from, names) = links(Role::Controller, Role::Plant);
    let plant_in = vrs_of::<Plant, _>(&names)?;

    let fail = |e: ModelError| e.0;
    let (t0, h, n) = (ex.start_time, ex.step_size, ex.steps);
    let experiment = |m_tol: f64| models::Experiment {
        tolerance: ex.tolerance.unwrap_or(m_tol),
        start_time: t0,
    };
    plant
        .enter_initialization(experiment(Plant::DEFAULT_TOLERANCE))
        .map_err(fail)?;
    controller
        .enter_initialization(experiment(Controller::DEFAULT_TOLERANCE))
        .map_err(fail)?;
    let exchange = |plant: &mut Plant, controller: &mut Controller, row: &mut [f64]| {
        let (p, c) = row.split_at_mut(plant_out.len());
        for (value, &vr) in p.iter_mut().zip(&plant_out) {
            *value = plant.get_real(vr)?;
        }
        for (&vr, &i) in controller_in.iter().zip(&controller_from) {
            controller.set_real(vr, p[i])?;
        }
        for (value, &vr) in c.iter_mut().zip(&controller_out) {
            *value = controller.get_real(vr)?;
        }
        for (&vr, &i) in plant_in.iter().zip(&plant_from) {
            plant.set_real(vr, c[i])?;
        }
        Ok::<_, ModelError>(())
    };
    // FMI 2.0's order after initialization, as the native master's default: both models'
    // outputs, then the inputs wired from them.
    let standard = |plant: &mut Plant, controller: &mut Controller, row: &mut [f64]| {
        let (p, c) = row.split_at_mut(plant_out.len());
        for (value, &vr) in p.iter_mut().zip(&plant_out) {
            *value = plant.get_real(vr)?;
        }
        for (value, &vr) in c.iter_mut().zip(&controller_out) {
            *value = controller.get_real(vr)?;
        }
        for (&vr, &i) in controller_in.iter().zip(&controller_from) {
            controller.set_real(vr, p[i])?;
        }
        for (&vr, &i) in plant_in.iter().zip(&plant_from) {
            plant.set_real(vr, c[i])?;
        }
        Ok::<_, ModelError>(())
    };
    let exchange_in = |plant: &mut Plant, controller: &mut Controller, row: &mut [f64]| {
        if case.order == "feedthrough" {
            exchange(plant, controller, row)
        } else {
            standard(plant, controller, row)
        }
    };
    let mut scratch = vec![0.0; c.width()];
    exchange(&mut plant, &mut controller, &mut scratch).map_err(fail)?;
    plant.exit_initialization().map_err(fail)?;
    controller.exit_initialization().map_err(fail)?;

    let mut record = Record::new(case.name.clone(), t0, h, &Role::PAIR, Vec::new());
    record.plan(n);
    record.init_time = start.elapsed().as_secs_f64();
    let mut warnings = Vec::new();
    let step_failed = |e: StepError| format!("{e:?}");
    let loop_start = Instant::now();
    // The models step by the time since the start, which the FMI layer counts as the sum of
    // the steps taken.
    let mut since_start = 0.0;
    for _ in 0..n {
        record
            .push_with(|row| exchange_in(&mut plant, &mut controller, row))
            .map_err(fail)?;
        warnings.clear();
        plant
            .do_step(since_start, h, &mut warnings)
            .map_err(step_failed)?;
        controller
            .do_step(since_start, h, &mut warnings)
            .map_err(step_failed)?;
        since_start += h;
        record.warnings += usize::from(!warnings.is_empty());
    }
    record
        .push_with(|row| exchange_in(&mut plant, &mut controller, row))
        .map_err(fail)?;
    record.loop_time = loop_start.elapsed().as_secs_f64();
    record.steps = n;
    record.t_end = t0 + n as f64 * h;
    record.status = if record.warnings > 0 {
        Status::Warning
    } else {
        Status::Ok
    };
    record.wall_time = start.elapsed().as_secs_f64();
    Ok(record)
}
