//! The model descriptions as another FMI implementation reads them, and FMU states that outlive
//! the instance (and the process) that saved them.
//!
//! - rust-fmi's own reader (`fmi::fmi2::schema::Fmi2ModelDescription`) parses the three XMLs and sees
//!   the variables (names, value references, types, causality, variability, initial, start
//!   values), the GUID, the model identifier, the log categories and the default experiment that
//!   `build.rs` generated into `compliant_mechanism::interface`, `feedback_linearizing_controller::interface`
//!   and `electromagnetic_actuator::interface`; every
//!   output is listed in ModelStructure/Outputs.
//! - Through the C ABI of the shared libraries (`target/release/*.so`): a state serialized by one
//!   instance, which is then freed, restores into an instance created later, and into one in
//!   another process, and both continue bit for bit as the original did.
//! - The seed corpus of the state fuzzer (`fuzz/corpus/state/`) still decodes; regenerate it with
//!   `REGENERATE_FUZZ_SEEDS=1 cargo test --release -p fmu_tests --test schema fuzz_seed`.

mod common;

use compliant_mechanism::{self as plant, Plant};
use electromagnetic_actuator::{self as actuator, Actuator};
use feedback_linearizing_controller::{self as controller, Controller};
use fmi2_slave::fmi::fmi2::binding::{
    self as fmi2, Fmi2Binding, fmi2Byte, fmi2Component, fmi2FMUstate, fmi2Status,
    fmi2ValueReference,
};
use fmi2_slave::fmi::fmi2::schema::{
    Causality as XmlCausality, Fmi2ModelDescription, Initial as XmlInitial, ScalarVariableElement,
    Variability as XmlVariability,
};
use fmi2_slave::instance::{Instance, Status, StatusKind};
use fmi2_slave::logger::Logger;
use fmi2_slave::snapshot;
use fmi2_slave::state::{self, State};
use fmi2_slave::{Causality, Initial, Kind, Model, Start, Variability, Variable, variables};
use std::ffi::CString;
use std::path::Path;
use std::ptr::{null, null_mut};
use std::str::FromStr;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

// ---------------------------------------------------------------------------------------------
// The model descriptions through rust-fmi's reader.

struct Interface {
    xml: &'static str,
    model_identifier: &'static str,
    guid: &'static str,
    variables: &'static [Variable],
    categories: &'static [&'static str],
    tolerance: f64,
    step_size: f64,
    model_exchange: bool,
    states: &'static [u32],
    derivatives: &'static [u32],
}

const INTERFACES: [Interface; 3] = [
    Interface {
        xml: "modelDescription/CompliantMechanism.xml",
        model_identifier: plant::interface::MODEL_IDENTIFIER,
        guid: plant::interface::GUID,
        variables: plant::interface::VARIABLES,
        categories: plant::interface::LOG_CATEGORIES,
        tolerance: plant::interface::DEFAULT_TOLERANCE,
        step_size: plant::interface::DEFAULT_STEP_SIZE,
        model_exchange: plant::interface::MODEL_EXCHANGE,
        states: plant::interface::STATES,
        derivatives: plant::interface::DERIVATIVES,
    },
    Interface {
        xml: "modelDescription/FeedbackLinearizingController.xml",
        model_identifier: controller::interface::MODEL_IDENTIFIER,
        guid: controller::interface::GUID,
        variables: controller::interface::VARIABLES,
        categories: controller::interface::LOG_CATEGORIES,
        tolerance: controller::interface::DEFAULT_TOLERANCE,
        step_size: controller::interface::DEFAULT_STEP_SIZE,
        model_exchange: controller::interface::MODEL_EXCHANGE,
        states: controller::interface::STATES,
        derivatives: controller::interface::DERIVATIVES,
    },
    Interface {
        xml: "modelDescription/ElectromagneticActuator.xml",
        model_identifier: actuator::interface::MODEL_IDENTIFIER,
        guid: actuator::interface::GUID,
        variables: actuator::interface::VARIABLES,
        categories: actuator::interface::LOG_CATEGORIES,
        tolerance: actuator::interface::DEFAULT_TOLERANCE,
        step_size: actuator::interface::DEFAULT_STEP_SIZE,
        model_exchange: actuator::interface::MODEL_EXCHANGE,
        states: actuator::interface::STATES,
        derivatives: actuator::interface::DERIVATIVES,
    },
];

fn causality(c: &XmlCausality) -> Causality {
    match c {
        XmlCausality::Parameter => Causality::Parameter,
        XmlCausality::CalculatedParameter => Causality::CalculatedParameter,
        XmlCausality::Input => Causality::Input,
        XmlCausality::Output => Causality::Output,
        XmlCausality::Local => Causality::Local,
        XmlCausality::Independent => Causality::Independent,
    }
}

fn variability(v: XmlVariability) -> Variability {
    match v {
        XmlVariability::Constant => Variability::Constant,
        XmlVariability::Fixed => Variability::Fixed,
        XmlVariability::Tunable => Variability::Tunable,
        XmlVariability::Discrete => Variability::Discrete,
        XmlVariability::Continuous => Variability::Continuous,
    }
}

fn initial(i: &XmlInitial) -> Initial {
    match i {
        XmlInitial::Exact => Initial::Exact,
        XmlInitial::Approx => Initial::Approx,
        XmlInitial::Calculated => Initial::Calculated,
    }
}

#[test]
fn rust_fmi_reads_every_model_description_as_the_generated_tables() {
    for it in &INTERFACES {
        let text = std::fs::read_to_string(root().join(it.xml)).expect("read the XML");
        let md = Fmi2ModelDescription::from_str(&text)
            .unwrap_or_else(|e| panic!("rust-fmi cannot read {}: {e}", it.xml));
        let f = it.xml;
        assert_eq!(md.fmi_version, "2.0", "{f}");
        assert_eq!(md.guid, it.guid, "{f}: GUID");
        assert_eq!(md.model_name, it.model_identifier, "{f}: modelName");
        let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
        assert_eq!(cs.model_identifier, it.model_identifier, "{f}");
        // Model Exchange (the plant) under the same identifier, one binary for both
        assert_eq!(
            md.model_exchange.is_some(),
            it.model_exchange,
            "{f}: ModelExchange"
        );
        if let Some(me) = &md.model_exchange {
            assert_eq!(me.model_identifier, it.model_identifier, "{f}");
            assert_eq!(me.can_get_and_set_fmu_state, Some(true), "{f}");
            assert_eq!(me.can_serialize_fmu_state, Some(true), "{f}");
        }
        assert_eq!(cs.can_get_and_set_fmu_state, Some(true), "{f}");
        assert_eq!(cs.can_serialize_fmu_state, Some(true), "{f}");
        assert_eq!(
            cs.can_be_instantiated_only_once_per_process,
            Some(false),
            "{f}"
        );
        let categories: Vec<&str> = md
            .log_categories
            .as_ref()
            .map(|c| c.categories.iter().map(|c| c.name.as_str()).collect())
            .unwrap_or_default();
        assert_eq!(categories, it.categories, "{f}: LogCategories");
        let de = md.default_experiment.as_ref().expect("a DefaultExperiment");
        assert_eq!(de.tolerance, Some(it.tolerance), "{f}: tolerance");
        assert_eq!(de.step_size, Some(it.step_size), "{f}: stepSize");

        let read = &md.model_variables.variables;
        assert_eq!(read.len(), it.variables.len(), "{f}: number of variables");
        for (sv, v) in read.iter().zip(it.variables) {
            let what = format!("{f}: variable '{}'", v.name);
            assert_eq!(sv.name, v.name, "{what}: name (same order)");
            assert_eq!(sv.value_reference, v.vr, "{what}: valueReference");
            assert_eq!(causality(&sv.causality), v.causality, "{what}: causality");
            assert_eq!(
                variability(sv.variability.unwrap_or_default()),
                v.variability,
                "{what}: variability"
            );
            assert_eq!(
                sv.initial.as_ref().map(initial),
                v.initial,
                "{what}: initial"
            );
            let (kind, start) = match &sv.elem {
                ScalarVariableElement::Real(r) => (Kind::Real, r.start.map(Start::Real)),
                ScalarVariableElement::Integer(i) => (Kind::Integer, i.start.map(Start::Integer)),
                ScalarVariableElement::Boolean(b) => (Kind::Boolean, b.start.map(Start::Boolean)),
                // rust-fmi keeps no attributes of these two.
                ScalarVariableElement::Enumeration => (Kind::Enumeration, v.start),
                ScalarVariableElement::String => (Kind::String, v.start),
            };
            assert_eq!(kind, v.kind, "{what}: type");
            assert_eq!(start, v.start, "{what}: start");
        }
        // Value references are unique within a type family.
        for (i, a) in it.variables.iter().enumerate() {
            for b in &it.variables[i + 1..] {
                assert!(
                    a.vr != b.vr || a.kind.family() != b.kind.family(),
                    "{f}: '{}' and '{}' share value reference {}",
                    a.name,
                    b.name,
                    a.vr
                );
            }
        }
        // ModelStructure/Outputs lists exactly the outputs (1-based indices).
        let mut listed: Vec<&str> = md
            .model_structure
            .outputs
            .unknowns
            .iter()
            .map(|u| {
                read.get(u.index as usize - 1)
                    .unwrap_or_else(|| panic!("{f}: Outputs index {} out of range", u.index))
                    .name
                    .as_str()
            })
            .collect();
        let mut outputs: Vec<&str> = it
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| v.name)
            .collect();
        listed.sort_unstable();
        outputs.sort_unstable();
        assert_eq!(listed, outputs, "{f}: ModelStructure/Outputs");
        // ModelStructure/Derivatives lists the generated derivatives, in order
        let derivatives: Vec<u32> = md
            .model_structure
            .derivatives
            .unknowns
            .iter()
            .map(|u| read[u.index as usize - 1].value_reference)
            .collect();
        assert_eq!(
            derivatives, it.derivatives,
            "{f}: ModelStructure/Derivatives"
        );
        assert_eq!(it.states.len(), it.derivatives.len(), "{f}");
    }
}

// ---------------------------------------------------------------------------------------------
// FMU states through the C ABI.

fn ok(status: fmi2Status, what: &str) {
    assert!(
        status == fmi2::fmi2Status_fmi2OK || status == fmi2::fmi2Status_fmi2Warning,
        "{what} returned status {status}"
    );
}

fn vr(table: &'static [Variable], name: &str) -> fmi2ValueReference {
    variables::named(table, name)
        .unwrap_or_else(|| panic!("no variable '{name}'"))
        .vr
}

/// What a scenario needs to know about its FMU.
struct Subject {
    crate_name: &'static str,
    guid: &'static str,
    variables: &'static [Variable],
}

const PLANT: Subject = Subject {
    crate_name: "compliant_mechanism",
    guid: Plant::GUID,
    variables: Plant::VARIABLES,
};
const CONTROLLER: Subject = Subject {
    crate_name: "feedback_linearizing_controller",
    guid: Controller::GUID,
    variables: Controller::VARIABLES,
};
const ACTUATOR: Subject = Subject {
    crate_name: "electromagnetic_actuator",
    guid: Actuator::GUID,
    variables: Actuator::VARIABLES,
};
/// Every subject, by the code a state file names it with.
const SUBJECTS: [&Subject; 3] = [&PLANT, &CONTROLLER, &ACTUATOR];

/// One instance driven through the C ABI.
struct Fmu<'a> {
    lib: &'a Fmi2Binding,
    subject: &'a Subject,
    c: fmi2Component,
}

impl<'a> Fmu<'a> {
    fn new(lib: &'a Fmi2Binding, subject: &'a Subject, name: &str) -> Fmu<'a> {
        let guid = CString::new(subject.guid).expect("GUID");
        let name = CString::new(name).expect("name");
        // SAFETY: valid strings; NULL callbacks are allowed.
        let c = unsafe {
            lib.fmi2Instantiate(
                name.as_ptr(),
                fmi2::fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                null(),
                null(),
                0,
                0,
            )
        };
        assert!(!c.is_null(), "fmi2Instantiate");
        Fmu { lib, subject, c }
    }

    fn set(&self, name: &str, x: f64) {
        let r = vr(self.subject.variables, name);
        // SAFETY: one value reference, one value.
        ok(unsafe { self.lib.fmi2SetReal(self.c, &r, 1, &x) }, name);
    }

    fn outputs(&self) -> Vec<u64> {
        let vrs: Vec<fmi2ValueReference> = self
            .subject
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Output && v.kind == Kind::Real)
            .map(|v| v.vr)
            .collect();
        let mut x = vec![0.0; vrs.len()];
        // SAFETY: equally long arrays.
        ok(
            unsafe {
                self.lib
                    .fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), x.as_mut_ptr())
            },
            "fmi2GetReal",
        );
        x.iter().map(|v| v.to_bits()).collect()
    }

    fn initialize(&self) {
        // SAFETY: a live instance.
        unsafe {
            ok(
                self.lib.fmi2SetupExperiment(self.c, 1, 1e-10, 0.0, 0, 0.0),
                "fmi2SetupExperiment",
            );
            ok(self.lib.fmi2EnterInitializationMode(self.c), "enter");
            ok(self.lib.fmi2ExitInitializationMode(self.c), "exit");
        }
    }

    fn time(&self) -> f64 {
        let mut t = f64::NAN;
        // SAFETY: a live instance, a writable Real.
        ok(
            unsafe {
                self.lib.fmi2GetRealStatus(
                    self.c,
                    fmi2::fmi2StatusKind_fmi2LastSuccessfulTime,
                    &mut t,
                )
            },
            "fmi2GetRealStatus",
        );
        t
    }

    /// Step k of a scenario: inputs that depend on k only, then one step of 20 ns; the outputs.
    fn step(&self, k: usize) -> Vec<u64> {
        let t = k as f64 * 2e-8;
        let s = (k as f64 * 0.01).sin();
        if self.subject.guid == Plant::GUID {
            self.set("F", 120e-6 * (1.0 + 0.5 * s));
        } else if self.subject.guid == Actuator::GUID {
            self.set("F_cmd", 300e-6 * (1.0 + s));
            self.set("v", 5.0 * s);
        } else {
            self.set("x", 20e-6 * (1.0 + s));
            self.set("v", 0.3 * s);
        }
        let out = self.outputs();
        // SAFETY: a live instance.
        ok(
            unsafe { self.lib.fmi2DoStep(self.c, t, 2e-8, 1) },
            "fmi2DoStep",
        );
        out
    }

    /// The instance's state as bytes (the FMU state is freed again).
    fn serialize(&self) -> Vec<u8> {
        let mut s: fmi2FMUstate = null_mut();
        let mut size = 0;
        // SAFETY: a live instance; the slot holds NULL; the buffer has `size` bytes.
        unsafe {
            ok(self.lib.fmi2GetFMUstate(self.c, &mut s), "fmi2GetFMUstate");
            ok(
                self.lib.fmi2SerializedFMUstateSize(self.c, s, &mut size),
                "fmi2SerializedFMUstateSize",
            );
            let mut buffer = vec![0 as fmi2Byte; size];
            ok(
                self.lib
                    .fmi2SerializeFMUstate(self.c, s, buffer.as_mut_ptr(), size),
                "fmi2SerializeFMUstate",
            );
            ok(
                self.lib.fmi2FreeFMUstate(self.c, &mut s),
                "fmi2FreeFMUstate",
            );
            assert!(s.is_null());
            buffer.into_iter().map(|b| b as u8).collect()
        }
    }

    /// Restores the instance from bytes (through a fresh FMU state, freed afterwards).
    fn restore(&self, bytes: &[u8]) {
        let data: Vec<fmi2Byte> = bytes.iter().map(|b| *b as fmi2Byte).collect();
        let mut s: fmi2FMUstate = null_mut();
        // SAFETY: a live instance; `data` has its length; the slot holds NULL.
        unsafe {
            ok(
                self.lib
                    .fmi2DeSerializeFMUstate(self.c, data.as_ptr(), data.len(), &mut s),
                "fmi2DeSerializeFMUstate",
            );
            ok(self.lib.fmi2SetFMUstate(self.c, s), "fmi2SetFMUstate");
            ok(
                self.lib.fmi2FreeFMUstate(self.c, &mut s),
                "fmi2FreeFMUstate",
            );
        }
    }
}

impl Drop for Fmu<'_> {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once.
        unsafe { self.lib.fmi2FreeInstance(self.c) }
    }
}

const BEFORE: usize = 400;
const AFTER: usize = 400;

/// Runs the scenario on a first instance: `BEFORE` steps, serialize, `AFTER` more steps.
/// Returns the bytes, the time they were taken at, and the outputs after them.
fn original(lib: &Fmi2Binding, subject: &Subject) -> (Vec<u8>, f64, Vec<Vec<u64>>) {
    let a = Fmu::new(lib, subject, "original");
    if subject.guid == Controller::GUID {
        // A profile of its own, so that restoring the default would show.
        let r = vr(subject.variables, "profile");
        let text = c"dwell 1us; rise 4us to 70deg poly345; dwell 2us; return 4us harmonic".as_ptr();
        // SAFETY: one value reference, one string.
        ok(
            unsafe { lib.fmi2SetString(a.c, &r, 1, &text) },
            "fmi2SetString",
        );
    } else if subject.guid == Actuator::GUID {
        a.set("R_coil", 12.0);
    } else {
        a.set("c", 2e-7);
    }
    a.initialize();
    for k in 0..BEFORE {
        a.step(k);
    }
    let bytes = a.serialize();
    let time = a.time();
    let after = (BEFORE..BEFORE + AFTER).map(|k| a.step(k)).collect();
    (bytes, time, after)
}

fn continued(fmu: &Fmu, bytes: &[u8], time: f64) -> Vec<Vec<u64>> {
    fmu.restore(bytes);
    assert_eq!(fmu.time().to_bits(), time.to_bits(), "restored time");
    (BEFORE..BEFORE + AFTER).map(|k| fmu.step(k)).collect()
}

fn assert_same(subject: &Subject, want: &[Vec<u64>], got: &[Vec<u64>], how: &str) {
    assert_eq!(want.len(), got.len());
    for (k, (a, b)) in want.iter().zip(got).enumerate() {
        assert!(
            a == b,
            "{}: restored {how}, step {} differs: {a:x?} vs {b:x?}",
            subject.crate_name,
            BEFORE + k
        );
    }
}

#[test]
fn a_serialized_state_restores_in_an_instance_created_later() {
    for subject in SUBJECTS {
        let lib = common::load(subject.crate_name);
        let (bytes, time, want) = original(&lib, subject);
        // The original instance is gone; the heap has moved on.
        let clutter: Vec<Vec<u8>> = (0..64).map(|n| vec![n as u8; 100 + 37 * n]).collect();
        let others: Vec<Fmu> = (0..3)
            .map(|n| Fmu::new(&lib, subject, &format!("other{n}")))
            .collect();
        let later = Fmu::new(&lib, subject, "later");
        drop(clutter);
        let got = continued(&later, &bytes, time);
        drop(others);
        assert_same(subject, &want, &got, "in a later instance");
    }
}

const CHILD_ENV: &str = "SCHEMA_TEST_RESTORE_FROM";

/// The parent half of `a_serialized_state_restores_in_another_process`: restores the state from
/// the file named in the environment and checks the continuation (a no-op in a normal run).
#[test]
fn child_process_continues_from_a_state_file() {
    let Some(path) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let data = std::fs::read(&path).expect("the state file");
    let subject = SUBJECTS[usize::from(data[0])];
    let time = f64::from_le_bytes(data[1..9].try_into().expect("8 bytes"));
    let n = u32::from_le_bytes(data[9..13].try_into().expect("4 bytes")) as usize;
    let bytes = &data[13..13 + n];
    let want: Vec<Vec<u64>> = data[13 + n..]
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect::<Vec<u64>>()
        .chunks_exact((data.len() - 13 - n) / 8 / AFTER)
        .map(|c| c.to_vec())
        .collect();
    let lib = common::load(subject.crate_name);
    let fmu = Fmu::new(&lib, subject, "child");
    let got = continued(&fmu, bytes, time);
    assert_same(subject, &want, &got, "in another process");
}

#[test]
fn a_serialized_state_restores_in_another_process() {
    let exe = std::env::current_exe().expect("the test binary");
    for (code, subject) in (0u8..).zip(SUBJECTS) {
        let lib = common::load(subject.crate_name);
        let (bytes, time, want) = original(&lib, subject);
        let mut data = vec![code];
        data.extend_from_slice(&time.to_le_bytes());
        data.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
        data.extend_from_slice(&bytes);
        for x in want.iter().flatten() {
            data.extend_from_slice(&x.to_le_bytes());
        }
        let path = std::env::temp_dir().join(format!(
            "compliant_fmu_state_{}_{}.bin",
            std::process::id(),
            subject.crate_name
        ));
        std::fs::write(&path, &data).expect("write the state file");
        let out = std::process::Command::new(&exe)
            .args([
                "--exact",
                "child_process_continues_from_a_state_file",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, &path)
            .output()
            .expect("run the test binary again");
        let _ = std::fs::remove_file(&path);
        assert!(
            out.status.success(),
            "{}: the child process failed:\n{}\n{}",
            subject.crate_name,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("1 passed"),
            "the child ran no test"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The state fuzzer's seed corpus (fuzz/corpus/state/): a mode byte (bit 0: controller, bit 1:
// payload only, bit 2: actuator) and a state.

fn logger<M: Model>() -> Logger {
    // SAFETY: a NULL callback table is allowed.
    unsafe { Logger::new(null(), "seed", M::LOG_CATEGORIES, false) }
}

fn expect_ok(status: Status, what: &str) {
    assert!(
        matches!(status, Status::Ok | Status::Warning),
        "{what}: {status:?}"
    );
}

fn plant_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let v = Plant::VARIABLES;
    let mut out = Vec::new();
    let mut i = Instance::<Plant>::new(logger::<Plant>());
    out.push(("instantiated", i.save_state().expect("save")));
    expect_ok(i.setup_experiment(Some(1e-10), 0.0, Some(1e-3)), "setup");
    expect_ok(
        i.set_real(&[vr(v, "F"), vr(v, "c")], &[100e-6, 2e-7]),
        "set",
    );
    expect_ok(i.enter_initialization_mode(), "enter");
    out.push(("initialization", i.save_state().expect("save")));
    expect_ok(i.exit_initialization_mode(), "exit");
    for k in 0..50 {
        expect_ok(i.do_step(k as f64 * 2e-8, 2e-8), "step");
    }
    out.push(("stepping", i.save_state().expect("save")));
    expect_ok(i.terminate(), "terminate");
    out.push(("terminated", i.save_state().expect("save")));
    for (name, model) in [("rational-fit", 2), ("linear", 3)] {
        let mut i = Instance::<Plant>::new(logger::<Plant>());
        expect_ok(
            i.set_integer(&[vr(v, "stiffness_model")], &[model]),
            "model",
        );
        expect_ok(i.set_real(&[vr(v, "x0"), vr(v, "v0")], &[10e-6, 0.1]), "x0");
        expect_ok(i.enter_initialization_mode(), "enter");
        expect_ok(i.exit_initialization_mode(), "exit");
        expect_ok(i.do_step(0.0, 1e-6), "step");
        out.push((name, i.save_state().expect("save")));
    }
    // Model Exchange: event mode, then continuous-time mode with states, time and input set
    let mut i =
        Instance::<Plant>::with_interface(logger::<Plant>(), state::Interface::ModelExchange);
    expect_ok(i.setup_experiment(None, 0.0, None), "setup");
    expect_ok(i.enter_initialization_mode(), "enter");
    expect_ok(i.exit_initialization_mode(), "exit");
    out.push(("me-event-mode", i.save_state().expect("save")));
    expect_ok(i.enter_continuous_time_mode(), "continuous");
    expect_ok(i.set_time(2e-6), "time");
    expect_ok(i.set_continuous_states(&[20e-6, -0.4]), "states");
    expect_ok(i.set_real(&[vr(v, "F")], &[80e-6]), "F");
    out.push(("me-continuous-time", i.save_state().expect("save")));
    let mut i = Instance::<Plant>::new(logger::<Plant>());
    expect_ok(i.set_real(&[vr(v, "F")], &[1.0]), "F");
    expect_ok(i.enter_initialization_mode(), "enter");
    expect_ok(i.exit_initialization_mode(), "exit");
    let mut t = 0.0;
    while i.do_step(t, 1e-6) != Status::Discard {
        t += 1e-6;
        assert!(t < 1e-3, "never discarded");
    }
    assert_eq!(i.state(), State::StepFailed);
    out.push(("step-failed", i.save_state().expect("save")));
    out
}

fn controller_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let v = Controller::VARIABLES;
    let mut out = Vec::new();
    let mut i = Instance::<Controller>::new(logger::<Controller>());
    out.push(("instantiated", i.save_state().expect("save")));
    expect_ok(i.setup_experiment(None, 0.0, Some(2e-4)), "setup");
    expect_ok(i.enter_initialization_mode(), "enter");
    expect_ok(i.set_string(&[vr(v, "profile")], &["case2"]), "profile");
    expect_ok(
        i.set_real(&[vr(v, "r"), vr(v, "l")], &[100e-6, 400e-6]),
        "case2 crank",
    );
    out.push(("initialization", i.save_state().expect("save")));
    expect_ok(i.exit_initialization_mode(), "exit");
    for k in 0..200 {
        let x = 1e-7 * k as f64;
        expect_ok(i.set_real(&[vr(v, "x"), vr(v, "v")], &[x, 5.0]), "inputs");
        expect_ok(i.do_step(k as f64 * 2e-8, 2e-8), "step");
    }
    out.push(("stepping", i.save_state().expect("save")));
    expect_ok(i.terminate(), "terminate");
    out.push(("terminated", i.save_state().expect("save")));

    let mut i = Instance::<Controller>::new(logger::<Controller>());
    expect_ok(i.set_integer(&[vr(v, "reference")], &[2]), "external");
    expect_ok(i.set_real(&[vr(v, "Ki")], &[1e15]), "Ki");
    expect_ok(
        i.set_boolean(&[vr(v, "sampled_data_compensation")], &[false]),
        "sdc",
    );
    expect_ok(i.enter_initialization_mode(), "enter");
    expect_ok(i.exit_initialization_mode(), "exit");
    for k in 0..20 {
        let s = k as f64 * 0.1;
        let refs = [vr(v, "x_ref_in"), vr(v, "v_ref_in"), vr(v, "a_ref_in")];
        expect_ok(i.set_real(&refs, &[10e-6 * s, 1.0, 1e3]), "references");
        expect_ok(i.do_step(k as f64 * 2e-8, 2e-8), "step");
    }
    out.push(("external-reference", i.save_state().expect("save")));

    let mut i = Instance::<Controller>::new(logger::<Controller>());
    let text = "# a grammar profile\nrise 10us to 60deg linear(0.2); dwell 5us\n\
                rise 5us by 10deg poly345; return 15us triangle; hold 1us";
    expect_ok(i.set_string(&[vr(v, "profile")], &[text]), "profile");
    expect_ok(i.enter_initialization_mode(), "enter");
    expect_ok(i.exit_initialization_mode(), "exit");
    expect_ok(i.do_step(0.0, 1e-7), "step");
    out.push(("grammar-profile", i.save_state().expect("save")));
    out
}

fn actuator_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let v = Actuator::VARIABLES;
    let mut out = Vec::new();
    let mut i = Instance::<Actuator>::new(logger::<Actuator>());
    out.push(("instantiated", i.save_state().expect("save")));
    expect_ok(i.setup_experiment(None, 0.0, Some(1e-4)), "setup");
    expect_ok(i.set_integer(&[vr(v, "drive")], &[2]), "voltage drive");
    expect_ok(i.enter_initialization_mode(), "enter");
    out.push(("initialization", i.save_state().expect("save")));
    expect_ok(i.exit_initialization_mode(), "exit");
    for k in 0..100 {
        let s = (k as f64 * 0.05).sin();
        expect_ok(
            i.set_real(&[vr(v, "V_cmd"), vr(v, "v")], &[2.0 * s, 10.0]),
            "inputs",
        );
        expect_ok(i.do_step(k as f64 * 2e-8, 2e-8), "step");
    }
    out.push(("voltage", i.save_state().expect("save")));
    expect_ok(i.terminate(), "terminate");
    out.push(("terminated", i.save_state().expect("save")));
    // a latched command and a velocity history (command_delay = one_step)
    let mut i = Instance::<Actuator>::new(logger::<Actuator>());
    expect_ok(
        i.set_integer(&[vr(v, "drive"), vr(v, "command_delay")], &[2, 2]),
        "voltage drive, one step",
    );
    expect_ok(i.enter_initialization_mode(), "enter");
    expect_ok(i.exit_initialization_mode(), "exit");
    for k in 0..5 {
        let s = k as f64;
        expect_ok(
            i.set_real(&[vr(v, "V_cmd"), vr(v, "v")], &[0.1 * s, s]),
            "inputs",
        );
        expect_ok(i.do_step(s * 2e-8, 2e-8), "step");
    }
    out.push(("one-step", i.save_state().expect("save")));
    // the current amplifier against its supply limit
    let mut i = Instance::<Actuator>::new(logger::<Actuator>());
    expect_ok(
        i.set_real(&[vr(v, "V_max"), vr(v, "i0")], &[2.0, 0.05]),
        "limits",
    );
    expect_ok(i.enter_initialization_mode(), "enter");
    expect_ok(i.exit_initialization_mode(), "exit");
    expect_ok(i.set_real(&[vr(v, "F_cmd")], &[-1e-3]), "F_cmd");
    expect_ok(i.do_step(0.0, 1e-7), "step");
    out.push(("amplifier-saturated", i.save_state().expect("save")));
    out
}

/// The payload of framed state bytes of any model (between the header and the checksum).
fn payload(bytes: &[u8]) -> &[u8] {
    snapshot::payload(Plant::MODEL_IDENTIFIER, Plant::GUID, bytes)
        .or_else(|_| snapshot::payload(Controller::MODEL_IDENTIFIER, Controller::GUID, bytes))
        .or_else(|_| snapshot::payload(Actuator::MODEL_IDENTIFIER, Actuator::GUID, bytes))
        .expect("framed state bytes")
}

#[test]
fn fuzz_seed_states_decode() {
    let dir = root().join("fuzz/corpus/state");
    if std::env::var_os("REGENERATE_FUZZ_SEEDS").is_some() {
        std::fs::create_dir_all(&dir).expect("corpus folder");
        for (model, seeds) in [
            (0u8, plant_seeds()),
            (1, controller_seeds()),
            (4, actuator_seeds()),
        ] {
            let who = match model {
                0 => "plant",
                1 => "controller",
                _ => "actuator",
            };
            for (name, bytes) in seeds {
                let mut whole = vec![model];
                whole.extend_from_slice(&bytes);
                std::fs::write(dir.join(format!("{who}-{name}.bin")), whole).expect("write");
                let mut part = vec![model | 2];
                part.extend_from_slice(payload(&bytes));
                std::fs::write(dir.join(format!("{who}-{name}.payload")), part).expect("write");
            }
        }
    }
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("fuzz/corpus/state") {
        let path = entry.expect("entry").path();
        let data = std::fs::read(&path).expect("read a seed");
        let (mode, body) = data.split_first().expect("not empty");
        let model = if mode & 4 != 0 { 2 } else { mode & 1 };
        let (identifier, guid) = match model {
            0 => (Plant::MODEL_IDENTIFIER, Plant::GUID),
            1 => (Controller::MODEL_IDENTIFIER, Controller::GUID),
            _ => (Actuator::MODEL_IDENTIFIER, Actuator::GUID),
        };
        let bytes = if mode & 2 != 0 {
            snapshot::frame_payload(identifier, guid, body)
        } else {
            body.to_vec()
        };
        let decoded = match model {
            0 => Instance::<Plant>::validate_state(&bytes),
            1 => Instance::<Controller>::validate_state(&bytes),
            _ => Instance::<Actuator>::validate_state(&bytes),
        };
        assert!(
            decoded.is_ok(),
            "{} no longer decodes ({decoded:?}): regenerate the seeds with \
             REGENERATE_FUZZ_SEEDS=1 cargo test --release -p fmu_tests --test schema fuzz_seed",
            path.display()
        );
        n += 1;
    }
    assert!(n >= 20, "only {n} seeds in {}", dir.display());
}

/// The seeds generated here cover every life-cycle state an FMU state can hold but `error`.
#[test]
fn fuzz_seeds_cover_the_life_cycle() {
    let mut seen = Vec::new();
    for (_, bytes) in plant_seeds()
        .into_iter()
        .chain(controller_seeds())
        .chain(actuator_seeds())
    {
        // The life-cycle code opens the payload, a one-byte varint.
        let code = u32::from(payload(&bytes)[0]);
        seen.push(State::from_code(code).expect("a savable state"));
    }
    for s in [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepFailed,
        State::Terminated,
        State::EventMode,
        State::ContinuousTimeMode,
    ] {
        assert!(seen.contains(&s), "no seed in {s}");
    }
    // And a restored seed reports its time.
    let (_, bytes) = &plant_seeds()[2];
    let mut i = Instance::<Plant>::new(logger::<Plant>());
    assert_eq!(i.restore_state("test", bytes), Status::Ok);
    let t = i
        .real_status(StatusKind::LastSuccessfulTime)
        .expect("a time");
    assert!((t - 50.0 * 2e-8).abs() < 1e-20, "{t}");
}

// ---------------------------------------------------------------------------------------------
// Regression cases for the state decoder: validated bytes round-trip, an impossible experiment
// is refused, -0.0 inputs round-trip.

/// Offset in the payload of an instance's state of the stop time's option tag: after the
/// life-cycle code (a one-byte varint), the time and the time since the start (f64 each); the
/// tolerance's tag follows the stop time.
const STOP_FLAG: usize = 17;

fn tolerance_flag(payload: &[u8]) -> usize {
    if payload[STOP_FLAG] == 1 {
        STOP_FLAG + 9
    } else {
        STOP_FLAG + 1
    }
}

fn with_payload(bytes: &[u8], edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut p = payload(bytes).to_vec();
    edit(&mut p);
    snapshot::frame_payload(Plant::MODEL_IDENTIFIER, Plant::GUID, &p)
}

/// Makes the option at `flag` present with `value`, or overwrites the value it holds.
fn present(p: &mut Vec<u8>, flag: usize, value: f64) {
    if p[flag] == 0 {
        p[flag] = 1;
        p.splice(flag + 1..flag + 1, value.to_le_bytes());
    } else {
        p[flag + 1..flag + 9].copy_from_slice(&value.to_le_bytes());
    }
}

/// fuzz/run.sh, target `state`: bytes that validate must save back to the same bytes. Here an
/// option marked absent with a value's bits left after it, and a present one marked absent.
#[test]
fn fuzz_found_validated_state_bytes_round_trip() {
    let seed = &plant_seeds()[2].1;
    let flags = [STOP_FLAG, tolerance_flag(payload(seed))];
    for flag in flags {
        let bytes = with_payload(seed, |p| {
            present(p, flag, 1.5);
            p[flag] = 0;
        });
        if Instance::<Plant>::validate_state(&bytes).is_err() {
            continue; // refused: fine
        }
        let mut i = Instance::<Plant>::new(logger::<Plant>());
        assert_eq!(i.restore_state("test", &bytes), Status::Ok);
        let again = i.save_state().expect("save");
        assert!(
            again == bytes,
            "an absent value with payload bits at payload offset {flag} validates but does not round-trip"
        );
    }
}

/// The same field, present: a NaN or negative tolerance, or a NaN stop time, is accepted from
/// state bytes although fmi2SetupExperiment refuses each.
#[test]
fn fuzz_found_state_bytes_with_an_impossible_experiment_are_refused() {
    let seed = &plant_seeds()[0].1; // instantiated
    let tolerance = tolerance_flag(payload(seed));
    for (flag, value) in [
        (tolerance, f64::NAN),
        (tolerance, -1.0),
        (tolerance, 0.0),
        (STOP_FLAG, f64::NAN),
        (STOP_FLAG, f64::NEG_INFINITY),
    ] {
        let bytes = with_payload(seed, |p| present(p, flag, value));
        let what = if flag == STOP_FLAG {
            "stop time"
        } else {
            "tolerance"
        };
        assert!(
            Instance::<Plant>::validate_state(&bytes).is_err(),
            "an FMU state with the {what} {value} is accepted"
        );
    }
}

/// fuzz/run.sh, target `state`, in CI: a controller state holding -0.0 for an input validates
/// but saves back with 0.0 there, because setting an input compared the new value with `!=`,
/// for which -0.0 and 0.0 are the same number. Checked for the inputs of both models.
#[test]
fn fuzz_found_negative_zero_inputs_round_trip() {
    fn check<M: Model>() {
        let inputs: Vec<_> = M::VARIABLES
            .iter()
            .filter(|v| v.kind == Kind::Real && v.causality == Causality::Input)
            .map(|v| v.vr)
            .collect();
        assert!(!inputs.is_empty());
        let n = inputs.len();
        let mut i = Instance::<M>::new(logger::<M>());
        expect_ok(i.enter_initialization_mode(), "enter");
        expect_ok(i.set_real(&inputs, &vec![0.0; n]), "zeros");
        expect_ok(i.set_real(&inputs, &vec![-0.0; n]), "negative zeros");
        let mut read = vec![1.0; n];
        expect_ok(i.get_real(&inputs, &mut read), "read back");
        assert!(
            read.iter().all(|x| x.to_bits() == (-0.0f64).to_bits()),
            "{read:?}"
        );
        let bytes = i.save_state().expect("save");
        let mut twin = Instance::<M>::new(logger::<M>());
        assert_eq!(twin.restore_state("test", &bytes), Status::Ok);
        assert!(
            twin.save_state().expect("save") == bytes,
            "-0.0 does not round-trip"
        );
    }
    check::<Plant>();
    check::<Controller>();
}

/// Inputs the state fuzzer found that decode no more (`tests/state_regressions/`, each a mode
/// byte and the bytes, as in `fuzz/corpus/state/`): a controller state whose F_max is NaN,
/// which the controller's own checks let through, is refused by the layer's check that every
/// stored Real is finite.
#[test]
fn states_the_fuzzer_found_are_refused() {
    let data = std::fs::read(root().join("tests/state_regressions/controller-nan-f-max.bin"))
        .expect("the regression input");
    let (mode, body) = data.split_first().expect("not empty");
    assert_eq!(mode & 1, 1, "a controller input");
    let bytes = if mode & 2 != 0 {
        snapshot::frame_payload(Controller::MODEL_IDENTIFIER, Controller::GUID, body)
    } else {
        body.to_vec()
    };
    let e = Instance::<Controller>::validate_state(&bytes).unwrap_err();
    assert!(e.0.contains("not a finite number"), "{e:?}");
}
