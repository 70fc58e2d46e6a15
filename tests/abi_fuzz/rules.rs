//! What FMI 2.0 allows, as the fuzzer checks it: the functions, the life-cycle states, in which
//! states each function may be called (the table of `fmi2_slave::state::Call`), the statuses,
//! and which variables may be set in which state. The fuzzer drives Co-Simulation instances:
//! the Model Exchange functions are among the functions it calls, and each must be refused in
//! every state of such an instance.

use fmi2_slave::fmi::fmi2::binding::{self as fmi2, fmi2Status};
use fmi2_slave::state::{Call, Interface, State};
use fmi2_slave::{Causality, Kind, Variability, Variable};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    GetTypesPlatform,
    GetVersion,
    Instantiate,
    FreeInstance,
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    SetReal,
    GetInteger,
    SetInteger,
    GetBoolean,
    SetBoolean,
    GetString,
    SetString,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeSerializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominalsOfContinuousStates,
}

use Func as F;

pub const FUNCS: [Func; 44] = [
    F::GetTypesPlatform,
    F::GetVersion,
    F::Instantiate,
    F::FreeInstance,
    F::SetDebugLogging,
    F::SetupExperiment,
    F::EnterInitializationMode,
    F::ExitInitializationMode,
    F::Terminate,
    F::Reset,
    F::GetReal,
    F::SetReal,
    F::GetInteger,
    F::SetInteger,
    F::GetBoolean,
    F::SetBoolean,
    F::GetString,
    F::SetString,
    F::GetFmuState,
    F::SetFmuState,
    F::FreeFmuState,
    F::SerializedFmuStateSize,
    F::SerializeFmuState,
    F::DeSerializeFmuState,
    F::GetDirectionalDerivative,
    F::SetRealInputDerivatives,
    F::GetRealOutputDerivatives,
    F::DoStep,
    F::CancelStep,
    F::GetStatus,
    F::GetRealStatus,
    F::GetIntegerStatus,
    F::GetBooleanStatus,
    F::GetStringStatus,
    F::EnterEventMode,
    F::NewDiscreteStates,
    F::EnterContinuousTimeMode,
    F::CompletedIntegratorStep,
    F::SetTime,
    F::SetContinuousStates,
    F::GetDerivatives,
    F::GetEventIndicators,
    F::GetContinuousStates,
    F::GetNominalsOfContinuousStates,
];

impl Func {
    /// Whether it is one of the Model Exchange functions.
    pub fn model_exchange(self) -> bool {
        matches!(
            self,
            F::EnterEventMode
                | F::NewDiscreteStates
                | F::EnterContinuousTimeMode
                | F::CompletedIntegratorStep
                | F::SetTime
                | F::SetContinuousStates
                | F::GetDerivatives
                | F::GetEventIndicators
                | F::GetContinuousStates
                | F::GetNominalsOfContinuousStates
        )
    }

    pub fn index(self) -> usize {
        FUNCS.iter().position(|f| *f == self).expect("listed")
    }
    pub fn name(self) -> String {
        let debug = format!("{self:?}").replace("FmuState", "FMUstate");
        format!("fmi2{debug}")
    }
    /// The row of the state table that governs the function (None: allowed everywhere).
    pub fn call(self) -> Option<Call> {
        Some(match self {
            F::GetTypesPlatform | F::GetVersion | F::Instantiate => return None,
            F::FreeInstance => Call::FreeInstance,
            F::SetDebugLogging => Call::SetDebugLogging,
            F::SetupExperiment => Call::SetupExperiment,
            F::EnterInitializationMode => Call::EnterInitializationMode,
            F::ExitInitializationMode => Call::ExitInitializationMode,
            F::Terminate => Call::Terminate,
            F::Reset => Call::Reset,
            F::GetReal | F::GetInteger | F::GetBoolean | F::GetString => Call::Get,
            F::SetReal => Call::SetReal,
            F::SetInteger | F::SetBoolean | F::SetString => Call::Set,
            F::GetFmuState
            | F::SetFmuState
            | F::FreeFmuState
            | F::SerializedFmuStateSize
            | F::SerializeFmuState
            | F::DeSerializeFmuState => Call::FmuState,
            F::GetDirectionalDerivative => Call::GetDirectionalDerivative,
            F::SetRealInputDerivatives => Call::SetRealInputDerivatives,
            F::GetRealOutputDerivatives => Call::GetRealOutputDerivatives,
            F::DoStep => Call::DoStep,
            F::CancelStep => Call::CancelStep,
            F::GetStatus
            | F::GetRealStatus
            | F::GetIntegerStatus
            | F::GetBooleanStatus
            | F::GetStringStatus => Call::GetStatus,
            F::EnterEventMode => Call::EnterEventMode,
            F::NewDiscreteStates => Call::NewDiscreteStates,
            F::EnterContinuousTimeMode => Call::EnterContinuousTimeMode,
            F::CompletedIntegratorStep => Call::CompletedIntegratorStep,
            F::SetTime => Call::SetTime,
            F::SetContinuousStates => Call::SetContinuousStates,
            F::GetDerivatives => Call::GetDerivatives,
            F::GetEventIndicators | F::GetContinuousStates => Call::GetEventIndicators,
            F::GetNominalsOfContinuousStates => Call::GetNominalsOfContinuousStates,
        })
    }
}

const STATES: [State; 7] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::StepFailed,
    State::Terminated,
    State::Error,
    State::Fatal,
];

pub fn bit(s: State) -> u8 {
    1 << STATES.iter().position(|x| *x == s).expect("listed")
}

/// Every state an FMU state can hold.
pub const SAVABLE: u8 = 0b0011_1111;

pub fn exact(states: u8) -> Option<State> {
    (states.count_ones() == 1).then(|| STATES[states.trailing_zeros() as usize])
}

pub fn allowed_somewhere(f: Func, states: u8) -> bool {
    match f.call() {
        None => true,
        Some(call) => STATES
            .iter()
            .any(|s| states & bit(*s) != 0 && call.allowed_in(Interface::CoSimulation, *s)),
    }
}

pub fn allowed_everywhere(f: Func, states: u8) -> bool {
    match f.call() {
        None => true,
        Some(call) => STATES
            .iter()
            .all(|s| states & bit(*s) == 0 || call.allowed_in(Interface::CoSimulation, *s)),
    }
}

pub fn show_states(states: u8) -> String {
    let names: Vec<String> = STATES
        .iter()
        .filter(|s| states & bit(**s) != 0)
        .map(|s| s.to_string())
        .collect();
    names.join("|")
}

pub const OK: fmi2Status = fmi2::fmi2Status_fmi2OK;
pub const WARNING: fmi2Status = fmi2::fmi2Status_fmi2Warning;
pub const DISCARD: fmi2Status = fmi2::fmi2Status_fmi2Discard;
pub const ERROR: fmi2Status = fmi2::fmi2Status_fmi2Error;
pub const FATAL: fmi2Status = fmi2::fmi2Status_fmi2Fatal;
pub const STATUS_NAMES: [&str; 7] = [
    "OK", "Warning", "Discard", "Error", "Fatal", "Pending", "other",
];

pub fn family(kind: Kind) -> Kind {
    match kind {
        Kind::Enumeration => Kind::Integer,
        k => k,
    }
}

/// May this variable be set in this (exactly known) state, by the FMI rules?
pub fn settable(v: &Variable, state: State) -> bool {
    let writable = matches!(v.causality, Causality::Input | Causality::Parameter)
        && v.variability != Variability::Constant;
    let after_init = state == State::StepComplete;
    writable
        && !(after_init
            && v.causality == Causality::Parameter
            && v.variability != Variability::Tunable)
}
