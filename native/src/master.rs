//! The closed loop of the plant and the controller FMU, and in a case with an actuator section
//! the actuator FMU between them, with exactly the exchange of the Python reference master
//! (`cosim/master.py`), so both give the same numbers. The names, the wiring and the
//! experiment's rules are the master contract's (`cosim/contract.json`, [`contract`]):
//!
//! ```text
//! each FMU:            set the case's parameters by name, fmi2SetupExperiment(tol, t0, stop)
//!                      (stop undefined when the case gives none); the controller's T_s = h
//!                      unless the case sets it
//! initialization mode: without a stop time, stop = t0 + the controller's profile_duration;
//!                      plant x, v -> controller x, v; controller F -> plant F
//! step k = 0 .. n-1:   t_k = t0 + k h (counted, never summed); read the plant's outputs, set the
//!                      controller's x, v, read its outputs, set the plant's F, record sample k,
//!                      fmi2DoStep(t_k, h) on the plant, then on the controller
//! after the last step: the same exchange at t_n records sample n; fmi2Terminate both
//! ```
//!
//! With an actuator (the contract's actuator rule) it is set up, initialized, stepped and
//! terminated after the controller, and the exchange runs through it: its outputs are read right
//! after the plant's (its F and i depend on no input, its i goes to the controller), its inputs
//! are set from the controller's F, V_cmd and the plant's v, its outputs read again, and its F
//! goes to the plant. The exchange is one function for both loops: each FMU's inputs are taken
//! from the sample being recorded, by column, so the third FMU is one more reader and writer.
//!
//! A call that returns fmi2Discard, fmi2Error or fmi2Fatal ends the run: the record keeps the
//! samples of the completed communication points. The loop allocates nothing: the record is
//! reserved for all n + 1 samples, and each exchange is four batched get/set calls (seven with
//! the actuator).

use crate::case::Case;
use crate::contract::{Contract, Link, Role, contract, g, omega_c};
use crate::logging;
use crate::record::{Record, Status};
use crate::slave::{CallFailure, Fmu, SetError, Slave};
use crate::variables::Kind;
use std::ops::Range;
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
    pub steps: usize,
    pub tolerance: Option<f64>,
}

/// The experiment a case resolves to before the FMUs run: the stop time may be left to the
/// controller FMU (the contract's `stop_time_variable`, read in initialization mode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    pub start_time: f64,
    pub step_size: f64,
    /// `None`: start_time + the FMU's `profile_duration`.
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
}

impl Plan {
    /// The experiment that ends at `stop` (an error unless it is a whole number of steps).
    pub fn experiment(&self, stop: f64) -> Result<Experiment, String> {
        Ok(Experiment {
            start_time: self.start_time,
            stop_time: stop,
            step_size: self.step_size,
            steps: contract().steps(self.start_time, stop, self.step_size)?,
            tolerance: self.tolerance,
        })
    }
}

/// The loaded FMUs of a run by role: the actuator's is needed by a case with an actuator
/// section only.
#[derive(Clone, Copy)]
pub struct Fmus<'a> {
    pub plant: &'a Fmu,
    pub controller: &'a Fmu,
    pub actuator: Option<&'a Fmu>,
}

impl<'a> Fmus<'a> {
    /// The FMU of `role`, if the run has it.
    pub fn of(&self, role: Role) -> Option<&'a Fmu> {
        match role {
            Role::Plant => Some(self.plant),
            Role::Controller => Some(self.controller),
            Role::Actuator => self.actuator,
        }
    }

    /// The run's FMUs with their roles: plant, controller, then the actuator if it has one.
    pub fn each(&self) -> impl Iterator<Item = (Role, &'a Fmu)> + '_ {
        Role::ALL
            .into_iter()
            .filter_map(|role| Some((role, self.of(role)?)))
    }
}

/// The contract's rule: the case's step, else the controller's DefaultExperiment (then the
/// plant's); the case's stop time, else the one the controller FMU will give (an error here
/// when it has no variable to give it).
pub fn plan(case: &Case, plant: &Fmu, controller: &Fmu) -> Result<Plan, String> {
    let de = [controller.default_experiment, plant.default_experiment];
    let h = case
        .step_size
        .or_else(|| de.iter().find_map(|d| d.step_size))
        .ok_or("no step size: give one (--step-size) or use FMUs with a DefaultExperiment")?;
    let plan = Plan {
        start_time: case.start_time,
        step_size: h,
        stop_time: case.stop_time,
        tolerance: case.tolerance,
    };
    match plan.stop_time {
        Some(stop) => {
            plan.experiment(stop)?;
        }
        None => {
            let var = &contract().stop_time_variable;
            let fmus = Fmus {
                plant,
                controller,
                actuator: None,
            };
            let fmu = fmus.of(var.role);
            fmu.and_then(|f| f.real_vrs(&[&var.name]).ok())
                .ok_or_else(|| {
                    format!(
                        "no stop time: the case gives none and the {} FMU {} has no Real '{}' to take it from (give --stop-time)",
                        var.role.name(),
                        fmu.map_or("", |f| f.model_name.as_str()),
                        var.name
                    )
                })?;
        }
    }
    Ok(plan)
}

/// The instances of a run by role, in the order they are set up, initialized, stepped and
/// terminated.
struct Slaves<'a> {
    plant: Slave<'a>,
    controller: Slave<'a>,
    actuator: Option<Slave<'a>>,
}

impl<'a> Slaves<'a> {
    fn get(&mut self, role: Role) -> Option<&mut Slave<'a>> {
        match role {
            Role::Plant => Some(&mut self.plant),
            Role::Controller => Some(&mut self.controller),
            Role::Actuator => self.actuator.as_mut(),
        }
    }

    /// The instance a contract variable belongs to.
    fn of(&mut self, s: &crate::contract::Signal) -> Result<&mut Slave<'a>, String> {
        self.get(s.role)
            .ok_or_else(|| format!("contract: {s}: the case has no {}", s.role.name()))
    }

    /// Every instance with its role: plant, controller, then the actuator.
    fn each(&mut self) -> impl Iterator<Item = (Role, &mut Slave<'a>)> {
        Role::ALL
            .into_iter()
            .zip([
                Some(&mut self.plant),
                Some(&mut self.controller),
                self.actuator.as_mut(),
            ])
            .filter_map(|(role, slave)| Some((role, slave?)))
    }

    /// Frees the instances, the actuator first and the plant last (as the Python master).
    fn free(self) {
        let Slaves {
            plant,
            controller,
            actuator,
        } = self;
        drop(actuator);
        drop(controller);
        drop(plant);
    }
}

/// One FMU's side of the exchange: its recorded outputs (value references and their columns in
/// the sample) and the inputs the master sets (value references, the column of the sample each
/// comes from, and the values being set).
struct Port {
    outputs: Vec<u32>,
    columns: Range<usize>,
    inputs: Vec<u32>,
    sources: Vec<usize>,
    values: Vec<f64>,
}

impl Port {
    /// The port of `role` in a loop with the `links` of the case's wiring.
    fn new(c: &Contract, fmu: &Fmu, role: Role, links: &[Link]) -> Result<Self, String> {
        let outputs: Vec<&str> = c.outputs(role).iter().map(String::as_str).collect();
        let mut inputs = Vec::new();
        let mut sources = Vec::new();
        for l in links.iter().filter(|l| l.to.role == role) {
            inputs.push(l.to.name.as_str());
            sources.push(
                c.column(&l.from)
                    .ok_or(format!("{} is not recorded", l.from))?,
            );
        }
        Ok(Port {
            outputs: fmu.real_vrs(&outputs)?,
            columns: c.columns(role),
            inputs: fmu.real_vrs(&inputs)?,
            values: vec![0.0; sources.len()],
            sources,
        })
    }

    /// Reads the outputs into their columns of `row`.
    #[inline]
    fn read(&self, slave: &mut Slave, row: &mut [f64]) -> Result<(), CallFailure> {
        slave.get_reals(&self.outputs, &mut row[self.columns.clone()])
    }

    /// Takes the inputs' values from their sources' columns of `row`.
    #[inline]
    fn gather(&mut self, row: &[f64]) {
        for (v, &i) in self.values.iter_mut().zip(&self.sources) {
            *v = row[i];
        }
    }

    /// Sets the inputs to the values gathered.
    #[inline]
    fn write(&self, slave: &mut Slave) -> Result<(), CallFailure> {
        slave.set_reals(&self.inputs, &self.values)
    }
}

/// What the loop exchanges: each FMU's port, and the force's derivatives passed to the plant.
struct Wiring {
    plant: Port,
    controller: Port,
    /// The actuator's, in a case with an actuator section.
    actuator: Option<Port>,
    /// The order of the force's derivatives passed (0: none, and before initialization ends),
    /// and per wired plant input and order: the output of the FMU the plant's inputs come from
    /// (the controller, or the actuator) and the plant's input value references, the orders,
    /// the values.
    derivative_order: usize,
    derivative_out: Vec<u32>,
    derivative_in: Vec<u32>,
    derivative_orders: Vec<i32>,
    derivative_values: Vec<f64>,
    /// Scratch for the sub-steps: the plant's inputs and their derivatives re-expanded.
    shifted_values: Vec<f64>,
    shifted_derivatives: Vec<f64>,
}

impl Wiring {
    fn new(c: &Contract, fmus: &Fmus) -> Result<Self, String> {
        let links = c.wiring_of(fmus.actuator.is_some());
        let plant = Port::new(c, fmus.plant, Role::Plant, links)?;
        let shifted_values = vec![0.0; plant.values.len()];
        Ok(Wiring {
            controller: Port::new(c, fmus.controller, Role::Controller, links)?,
            actuator: fmus
                .actuator
                .map(|a| Port::new(c, a, Role::Actuator, links))
                .transpose()?,
            plant,
            derivative_order: 0,
            derivative_out: Vec::new(),
            derivative_in: Vec::new(),
            derivative_orders: Vec::new(),
            derivative_values: Vec::new(),
            shifted_values,
            shifted_derivatives: Vec::new(),
        })
    }

    /// Passes the force's derivatives to `order` from now on: each wired output's
    /// (fmi2GetRealOutputDerivatives of the controller, or of the actuator in a three-FMU
    /// case) to its plant input (fmi2SetRealInputDerivatives).
    fn pass_derivatives(&mut self, c: &Contract, fmus: &Fmus, order: usize) -> Result<(), String> {
        let links = c.wiring_of(fmus.actuator.is_some());
        for l in links.iter().filter(|l| l.to.role == Role::Plant) {
            let source = fmus
                .of(l.from.role)
                .ok_or(format!("{} -> {}: no such FMU", l.from, l.to))?;
            let out = source.real_vrs(&[&l.from.name])?[0];
            let inp = fmus.plant.real_vrs(&[&l.to.name])?[0];
            for o in 1..=order {
                self.derivative_out.push(out);
                self.derivative_in.push(inp);
                self.derivative_orders.push(o as i32);
            }
        }
        self.derivative_values = vec![0.0; self.derivative_out.len()];
        self.shifted_derivatives = vec![0.0; self.derivative_out.len()];
        self.derivative_order = order;
        Ok(())
    }

    /// Sets the plant's inputs re-expanded `tau` [s] after the communication point: each value
    /// and derivative of the polynomial the exchange set (a held value stays as it is).
    fn shift_plant_inputs(&mut self, plant: &mut Slave, tau: f64) -> Result<(), CallFailure> {
        let d = self.derivative_order;
        for (i, &value) in self.plant.values.iter().enumerate() {
            let derivs = &self.derivative_values[i * d..(i + 1) * d];
            // coefficients c_0 = value, c_j = the j-th derivative; the k-th derivative at tau is
            // sum_j>=k c_j tau^(j-k)/(j-k)!
            let coefficient = |j: usize| if j == 0 { value } else { derivs[j - 1] };
            for k in 0..=d {
                let mut x = 0.0;
                let mut power = 1.0;
                for j in k..=d {
                    x += coefficient(j) * power;
                    power *= tau / (j - k + 1) as f64;
                }
                if k == 0 {
                    self.shifted_values[i] = x;
                } else {
                    self.shifted_derivatives[i * d + k - 1] = x;
                }
            }
        }
        plant.set_reals(&self.plant.inputs, &self.shifted_values)?;
        if d > 0 {
            plant.set_input_derivatives(
                &self.derivative_in,
                &self.derivative_orders,
                &self.shifted_derivatives,
            )?;
        }
        Ok(())
    }

    /// The exchange at a communication point, the sample into `row` (the plant's outputs, the
    /// controller's, then the actuator's), in `order` (see the contract's rules):
    /// "feedthrough" sets an FMU's inputs before it reads its outputs (as in initialization
    /// mode, where a get may follow a set); "standard", FMI 2.0's order (section 4.2.1), reads
    /// every FMU's outputs first, so no fmi2GetXXX follows an fmi2SetXXX before the next
    /// fmi2DoStep. The actuator's outputs are read right after the plant's (its i reaches the
    /// controller) and again after its inputs are set (the recorded ones).
    #[inline]
    fn exchange_in(
        &mut self,
        order: &str,
        s: &mut Slaves,
        row: &mut [f64],
    ) -> Result<(), CallFailure> {
        let feedthrough = order == "feedthrough";
        self.plant.read(&mut s.plant, row)?;
        if let (Some(port), Some(actuator)) = (&self.actuator, &mut s.actuator) {
            // its F and i depend on no input
            port.read(actuator, row)?;
        }
        self.controller.gather(row);
        if feedthrough {
            self.controller.write(&mut s.controller)?;
        }
        self.controller.read(&mut s.controller, row)?;
        // The FMU the plant's force comes from: its derivatives are read with its outputs,
        // before any input is set in FMI 2.0's order.
        let source = match (&mut self.actuator, &mut s.actuator) {
            (Some(port), Some(actuator)) => {
                port.gather(row);
                if feedthrough {
                    // its V and P depend on its inputs: set before they are read
                    port.write(actuator)?;
                }
                port.read(actuator, row)?;
                actuator
            }
            _ => &mut s.controller,
        };
        if self.derivative_order > 0 {
            source.get_output_derivatives(
                &self.derivative_out,
                &self.derivative_orders,
                &mut self.derivative_values,
            )?;
        }
        if !feedthrough {
            if let (Some(port), Some(actuator)) = (&self.actuator, &mut s.actuator) {
                port.write(actuator)?;
            }
            self.controller.write(&mut s.controller)?;
        }
        self.plant.gather(row);
        self.plant.write(&mut s.plant)?;
        if self.derivative_order > 0 {
            s.plant.set_input_derivatives(
                &self.derivative_in,
                &self.derivative_orders,
                &self.derivative_values,
            )?;
        }
        Ok(())
    }
}

/// A shared parameter's value as the warning names it: `%g`, an Enumeration's item too.
fn value_text(slave: &Slave, name: &str, value: f64) -> String {
    match slave.fmu.variables.get(&slave.fmu.model_name, name) {
        Ok(v) if v.kind == Kind::Enumeration => {
            let i = value as i32;
            match v.items.iter().find(|(_, x)| *x == i) {
                Some((item, _)) => format!("{i} ({item})"),
                None => i.to_string(),
            }
        }
        Ok(v) if matches!(v.kind, Kind::Integer | Kind::Boolean) => (value as i32).to_string(),
        _ => g(value, 6),
    }
}

/// The parameters of `names` that differ between `model` and the controller and that the case
/// does not declare: (name, model's value, controller's value). A name either FMU lacks is not
/// compared.
fn differences(
    case: &Case,
    model: &mut Slave,
    controller: &mut Slave,
    names: &[String],
) -> Vec<(String, String, String)> {
    let c = contract();
    let mut out = Vec::new();
    for name in names {
        if case.mismatch.contains(name) {
            continue;
        }
        let (Ok(a), Ok(b)) = (model.get_number(name), controller.get_number(name)) else {
            continue;
        };
        if c.differs(a, b) {
            out.push((
                name.clone(),
                value_text(model, name, a),
                value_text(controller, name, b),
            ));
        }
    }
    out
}

/// The master's warnings after initialization (the contract's mismatch and step-size rules):
/// the shared mechanism parameters that differ between the FMUs and that the case does not
/// declare (and, with the actuator and the controller's coil design, the coil parameters that
/// differ between the two), and a step too large for the controller's law.
fn master_warnings(
    case: &Case,
    slaves: &mut Slaves,
    h: f64,
    t0: f64,
    stop: f64,
    derivative_order: usize,
) -> Vec<String> {
    let c = contract();
    let mut out = Vec::new();
    let (plant, controller) = (&mut slaves.plant, &mut slaves.controller);
    let d = differences(case, plant, controller, &c.shared_parameters);
    if !d.is_empty() {
        out.push(c.mismatch_warning(Role::Plant, &d));
    }
    let coil_design = controller.get_number(&c.actuator_design.name) == Ok(c.actuator_design_value);
    if let (Some(actuator), true) = (slaves.actuator.as_mut(), coil_design) {
        let d = differences(case, actuator, controller, &c.actuator_shared_parameters);
        if !d.is_empty() {
            out.push(c.mismatch_warning(Role::Actuator, &d));
        }
    }
    let mut read = |s: &crate::contract::Signal| match s.role {
        Role::Plant => plant.get_number(&s.name).ok(),
        Role::Controller => controller.get_number(&s.name).ok(),
        Role::Actuator => None,
    };
    let gains: Vec<Option<f64>> = c.guidance.gains.iter().map(&mut read).collect();
    // The guidance was measured for a held force: not applied when its derivatives are passed.
    if let ([Some(kp), Some(kd), Some(ki)], Some(law), 0) =
        (gains.as_slice(), read(&c.guidance.law), derivative_order)
    {
        let law = if law != 0.0 { "true" } else { "false" };
        if let Some(w) = c.step_size_warning(law, h, omega_c(*kp, *kd, *ki), t0, stop) {
            out.push(w);
        }
    }
    out
}

/// Why the loop stopped early.
enum Stop {
    /// A name or value that does not fit the model description.
    Invalid(String),
    /// A call the FMU refused.
    Call(CallFailure),
    /// An fmi2DoStep that failed, and on which FMU.
    Step(CallFailure, Role),
}

impl From<CallFailure> for Stop {
    fn from(f: CallFailure) -> Self {
        Stop::Call(f)
    }
}

impl From<SetError> for Stop {
    fn from(e: SetError) -> Self {
        match e {
            SetError::Refused(f) => Stop::Call(f),
            SetError::Invalid(msg) => Stop::Invalid(msg),
        }
    }
}

/// Where the run was when a call failed.
#[derive(Clone, Copy)]
enum Phase {
    Initialization,
    Stepping,
}

/// Why a run gave no record.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// The case cannot be run as given (a name, a type, a step, a file): the user's mistake.
    Invalid(String),
    /// An FMU refused the case's parameters in initialization, in its own words: `fmu` is its
    /// instance name, `log` its last log lines (a study records the run as failed).
    Refused {
        fmu: String,
        log: Vec<String>,
        message: String,
    },
}

impl From<String> for RunError {
    fn from(message: String) -> Self {
        RunError::Invalid(message)
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Invalid(message) | RunError::Refused { message, .. } => f.write_str(message),
        }
    }
}

impl From<RunError> for String {
    fn from(e: RunError) -> Self {
        e.to_string()
    }
}

/// Runs a two-FMU `case` on loaded FMUs (a case with an actuator section needs
/// [`run_loaded_with`]). `Err` for a mistake in the case (unknown variable, wrong type, no step,
/// no stop time) or an FMU that cannot be instantiated; a call the FMU refuses ends the run with
/// that status in the record.
pub fn run_loaded(case: &Case, plant_fmu: &Fmu, controller_fmu: &Fmu) -> Result<Record, RunError> {
    run_loaded_with(case, plant_fmu, controller_fmu, None)
}

/// Runs `case` on loaded FMUs: `actuator_fmu` is the actuator a case with an actuator section
/// runs between the controller and the plant (unused by a case without one).
pub fn run_loaded_with(
    case: &Case,
    plant_fmu: &Fmu,
    controller_fmu: &Fmu,
    actuator_fmu: Option<&Fmu>,
) -> Result<Record, RunError> {
    run_timed(
        case,
        plant_fmu,
        controller_fmu,
        actuator_fmu,
        Instant::now(),
    )
}

/// Loads the FMUs and runs `case` (the wall time includes unpacking them); the actuator FMU
/// only for a case with an actuator section.
pub fn run(
    case: &Case,
    plant_path: &std::path::Path,
    controller_path: &std::path::Path,
    actuator_path: &std::path::Path,
) -> Result<Record, RunError> {
    let start = Instant::now();
    let plant = Fmu::load(plant_path)?;
    let controller = Fmu::load(controller_path)?;
    let actuator = match case.actuator {
        Some(_) => Some(Fmu::load(actuator_path)?),
        None => None,
    };
    run_timed(case, &plant, &controller, actuator.as_ref(), start)
}

/// The value of the actuator's `drive` parameter that applies its voltage input (the contract's
/// actuator rule: drive = 2, voltage).
const VOLTAGE_DRIVE: (&str, f64) = ("drive", 2.0);

fn run_timed(
    case: &Case,
    plant_fmu: &Fmu,
    controller_fmu: &Fmu,
    actuator_fmu: Option<&Fmu>,
    start: Instant,
) -> Result<Record, RunError> {
    let c = contract();
    let three = case.actuator.is_some();
    let fmus = Fmus {
        plant: plant_fmu,
        controller: controller_fmu,
        actuator: match actuator_fmu {
            Some(a) if three => Some(a),
            Some(_) => None,
            None if three => {
                return Err(RunError::Invalid(format!(
                    "case: '{}': no {} FMU to run it with",
                    c.actuator_case_key, c.actuator_fmu
                )));
            }
            None => None,
        },
    };
    let plan = plan(case, plant_fmu, controller_fmu)?;
    let mut wiring = Wiring::new(c, &fmus)?;
    let mut units = vec![c.time_unit.clone()];
    for (role, fmu) in fmus.each() {
        let names: Vec<&str> = c.outputs(role).iter().map(String::as_str).collect();
        units.extend(fmu.units(&names)?);
    }
    let unit = |s: &crate::contract::Signal| c.column(s).and_then(|i| units.get(i + 1));
    for f in &c.figures {
        if let Some(m) = &f.minus
            && unit(m) != unit(&f.signal)
        {
            return Err(RunError::Invalid(format!(
                "contract: figure {} subtracts {m} [{}] from {} [{}]: the FMUs give them different units",
                f.name,
                unit(m).map_or("", String::as_str),
                f.signal,
                unit(&f.signal).map_or("", String::as_str)
            )));
        }
    }
    let mut record = Record::new(
        case.name.clone(),
        plan.start_time,
        plan.step_size,
        case.roles(),
        units,
    );
    if let Some(stop) = plan.stop_time {
        record.plan(plan.experiment(stop)?.steps);
    }
    let mut scratch = vec![0.0; c.width_of(case.roles())];
    // Every name and value of the case fits its FMU, before anything is instantiated; the
    // inputs the master sets are not the case's.
    for (role, fmu) in fmus.each() {
        let wired: Vec<&str> = c
            .wiring_of(three)
            .iter()
            .filter(|l| l.to.role == role)
            .map(|l| l.to.name.as_str())
            .collect();
        for (name, value) in case.parameters(role) {
            fmu.variables
                .check_value(&fmu.model_name, role.name(), name, value, &wired)?;
        }
    }
    logging::take_failures();

    let mut slaves = Slaves {
        plant: plant_fmu.instantiate(Role::Plant.name())?,
        controller: controller_fmu.instantiate(Role::Controller.name())?,
        actuator: fmus
            .actuator
            .map(|a| a.instantiate(Role::Actuator.name()))
            .transpose()?,
    };
    let (h, t0) = (plan.step_size, plan.start_time);
    let mut done = 0usize;
    let mut phase = Phase::Initialization;
    let mut loop_start = Instant::now();
    let outcome: Result<(), Stop> = (|| {
        for (role, slave) in slaves.each() {
            slave.set_all(case.parameters(role))?;
            slave.setup_experiment(plan.tolerance, t0, plan.stop_time)?;
        }
        // The step the controller's held-force compensation assumes before its first
        // fmi2DoStep (later it uses the last step's size): this master's step, unless the case
        // sets it.
        let t_s = &c.step_size_parameter;
        if !case.parameters(t_s.role).contains_key(&t_s.name)
            && fmus
                .of(t_s.role)
                .is_some_and(|f| f.variables.contains(&t_s.name))
        {
            slaves
                .of(t_s)
                .map_err(Stop::Invalid)?
                .set(&t_s.name, &serde_json::Value::from(h))?;
        }
        for (_, slave) in slaves.each() {
            slave.enter_initialization_mode()?;
        }
        if plan.stop_time.is_none() {
            // The stop time the FMU gives (the controller's profile_duration): known only now.
            let var = &c.stop_time_variable;
            let slave = slaves.of(var).map_err(Stop::Invalid)?;
            let vr = slave.fmu.real_vrs(&[&var.name]).map_err(Stop::Invalid)?;
            let mut duration = [0.0];
            slave.get_reals(&vr, &mut duration)?;
            let d = duration[0];
            if !(d.is_finite() && d > 0.0) {
                return Err(Stop::Invalid(format!(
                    "no stop time: the case gives none and the {} FMU's {} is {d} s (give --stop-time)",
                    var.role.name(),
                    var.name
                )));
            }
            record.plan(plan.experiment(t0 + d).map_err(Stop::Invalid)?.steps);
        }
        let n = record.steps_planned;
        wiring.exchange_in("feedthrough", &mut slaves, &mut scratch)?;
        for (_, slave) in slaves.each() {
            slave.exit_initialization_mode()?;
        }
        record.limits = c
            .figures
            .iter()
            .map(|f| {
                let (_, var) = f.limit.as_ref()?;
                slaves.get(var.role)?.get_real(&var.name).ok()
            })
            .collect();
        record.init_time = loop_start.elapsed().as_secs_f64();
        // The order of the force's derivatives: the controller's hold - 1, passed when the plant
        // takes input derivatives (the contract's input_derivatives); through an actuator the
        // plant gets the actuator's force, not the controller's.
        let mut early = Vec::new();
        let hold = &c.hold;
        let hold_slave = slaves.of(hold).map_err(Stop::Invalid)?;
        if hold_slave.fmu.variables.contains(&hold.name) {
            let wanted = hold_slave.get_number(&hold.name).map_err(Stop::Invalid)? as i64 - 1;
            let gives = i64::from(controller_fmu.max_output_derivative_order);
            if wanted > 0 && three {
                early.push(format!(
                    "the controller's {} asks for the force's derivatives to order {wanted}, but the force reaches the plant through the actuator: the plant gets the actuator's force (with the actuator's own derivatives when it takes them), not the controller's",
                    hold.name
                ));
            } else if wanted > 0 && !(plant_fmu.can_interpolate_inputs && gives >= wanted) {
                let why = if plant_fmu.can_interpolate_inputs {
                    format!("the controller gives them to order {gives}")
                } else {
                    "the plant takes none".to_string()
                };
                early.push(format!(
                    "the controller's {} asks for the force's derivatives to order {wanted}, but {why}: the force is held over each step",
                    hold.name
                ));
            } else if wanted > 0 {
                wiring
                    .pass_derivatives(c, &fmus, wanted as usize)
                    .map_err(Stop::Invalid)?;
            }
        }
        // The step-size guidance is for the controller's held force.
        let guidance_order = wiring.derivative_order;
        if let (Some(actuator_fmu), Some(actuator)) = (fmus.actuator, slaves.actuator.as_mut()) {
            // The actuator's force reaches the plant with its derivatives (the contract's
            // actuator rule): in the standard order those of the step that ended at t_k,
            // continued over the next; in the feedthrough order only with the voltage drive,
            // those of the voltage just set (the Taylor polynomial of the coil's current).
            let (drive, voltage) = VOLTAGE_DRIVE;
            let voltage_drive = actuator_fmu.variables.contains(drive)
                && actuator.get_number(drive).map_err(Stop::Invalid)? == voltage;
            if plant_fmu.can_interpolate_inputs && (case.order == "standard" || voltage_drive) {
                let order = actuator_fmu.max_output_derivative_order.min(2) as usize;
                if order > 0 {
                    wiring
                        .pass_derivatives(c, &fmus, order)
                        .map_err(Stop::Invalid)?;
                }
            }
        }
        early.extend(master_warnings(
            case,
            &mut slaves,
            h,
            t0,
            t0 + n as f64 * h,
            guidance_order,
        ));
        record.master_warnings = early;
        record.derivative_order = wiring.derivative_order;
        record.substeps = case.substeps;
        for w in &record.master_warnings {
            eprintln!("warning: {w}");
        }

        phase = Phase::Stepping;
        loop_start = Instant::now();
        for k in 0..n {
            let t = t0 + k as f64 * h;
            record.push_with(|row| wiring.exchange_in(&case.order, &mut slaves, row))?;
            let plant = &mut slaves.plant;
            let warned_p = if case.substeps <= 1 {
                plant
                    .do_step(t, h)
                    .map_err(|f| Stop::Step(f, Role::Plant))?
            } else {
                // n sub-steps of h/n, the force re-expanded at each (the contract's
                // input_derivatives); the last ends on t + h exactly
                let m = case.substeps;
                let mut warned = false;
                for j in 0..m {
                    let tj = t + j as f64 * h / m as f64;
                    let t_next = if j + 1 == m {
                        t + h
                    } else {
                        t + (j + 1) as f64 * h / m as f64
                    };
                    if j > 0 {
                        wiring.shift_plant_inputs(plant, tj - t)?;
                    }
                    warned |= plant
                        .do_step(tj, t_next - tj)
                        .map_err(|f| Stop::Step(f, Role::Plant))?;
                }
                warned
            };
            let mut warned_c = slaves
                .controller
                .do_step(t, h)
                .map_err(|f| Stop::Step(f, Role::Controller))?;
            if let Some(actuator) = &mut slaves.actuator {
                warned_c |= actuator
                    .do_step(t, h)
                    .map_err(|f| Stop::Step(f, Role::Actuator))?;
            }
            record.warnings += usize::from(warned_p || warned_c);
            done = k + 1;
        }
        record.push_with(|row| wiring.exchange_in(&case.order, &mut slaves, row))?;
        for (_, slave) in slaves.each() {
            slave.terminate()?;
        }
        Ok(())
    })();
    record.loop_time = loop_start.elapsed().as_secs_f64();
    record.steps = done;
    let failure = match outcome {
        Ok(()) => None,
        Err(Stop::Invalid(msg)) => return Err(RunError::Invalid(msg)),
        // The FMU refused the case's parameters: the case's mistake, in the FMU's words.
        Err(Stop::Call(f)) if matches!(phase, Phase::Initialization) => {
            let lines = logging::take_failures();
            let who = lines.last().map(|l| l.instance.clone());
            let texts: Vec<String> = lines
                .iter()
                .filter(|l| Some(&l.instance) == who.as_ref())
                .map(|l| l.message.clone())
                .collect();
            let last = &texts[texts.len().saturating_sub(3)..];
            let message = format!(
                "{} refused the case in initialization: {}",
                who.as_ref()
                    .map_or("an FMU".to_string(), |w| format!("the {w} FMU")),
                if last.is_empty() {
                    format!("{} returned {}", f.function, f.status)
                } else {
                    last.join(" | ")
                }
            );
            return Err(RunError::Refused {
                fmu: who.unwrap_or_default(),
                log: last.to_vec(),
                message,
            });
        }
        Err(Stop::Call(f)) => Some((f, None)),
        Err(Stop::Step(f, who)) => Some((f, Some(who))),
    };
    match failure {
        None => {
            record.t_end = t0 + record.steps_planned as f64 * h;
            record.status = if record.warnings > 0 || !record.master_warnings.is_empty() {
                Status::Warning
            } else {
                Status::Ok
            };
        }
        Some((f, who)) => {
            let t_k = t0 + done as f64 * h;
            let reached = who
                .and_then(|w| slaves.get(w))
                .and_then(|s| s.last_successful_time());
            record.t_end = reached.unwrap_or(t_k);
            record.status = Status::Failed(f.status);
            let mut message = format!(
                "{}{} failed during {}",
                f.function,
                who.map_or(String::new(), |w| format!(" of the {}", w.name())),
                match phase {
                    Phase::Initialization => "initialization",
                    Phase::Stepping => "stepping",
                }
            );
            if let Phase::Stepping = phase {
                message += &format!(" in step {done} (from t_k = {t_k:e} s)");
            }
            message += &format!(" with {}", f.status);
            let lines = logging::take_failures();
            if !lines.is_empty() {
                let last: Vec<String> = lines
                    .iter()
                    .skip(lines.len().saturating_sub(3))
                    .map(|l| l.to_string())
                    .collect();
                message += &format!(": {}", last.join(" | "));
            }
            record.message = message;
        }
    }
    slaves.free();
    let mut message: Vec<String> = Vec::new();
    if !record.message.is_empty() {
        message.push(std::mem::take(&mut record.message));
    }
    message.extend(record.master_warnings.iter().cloned());
    record.message = message.join("; ");
    record.wall_time = start.elapsed().as_secs_f64();
    Ok(record)
}
