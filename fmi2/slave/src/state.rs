//! The FMI 2.0 Co-Simulation life cycle (standard §4.2.4): the states an instance passes through
//! and, in one table, which function may be called in which state.

use std::fmt;

/// The state of a Co-Simulation slave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    /// Reached when `fmi2DoStep` returned `fmi2Discard`.
    StepFailed,
    Terminated,
    /// Reached when a computation failed (not when a request was merely refused).
    Error,
    /// Reached when the FMU itself broke (a caught panic). Only `fmi2FreeInstance` is allowed.
    Fatal,
}

impl State {
    const fn bit(self) -> u8 {
        1 << self as u8
    }

    /// The states an FMU state can be saved in, in the order of their code in the bytes.
    const SAVABLE: [State; 6] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepFailed,
        State::Terminated,
        State::Error,
    ];

    /// Code of a state in a saved FMU state.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The state with this code, if an FMU state can hold it.
    pub fn from_code(code: u32) -> Option<State> {
        State::SAVABLE.into_iter().find(|s| s.code() == code)
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initializationMode",
            State::StepComplete => "stepComplete",
            State::StepFailed => "stepFailed",
            State::Terminated => "terminated",
            State::Error => "error",
            State::Fatal => "fatal",
        };
        f.write_str(name)
    }
}

/// The functions whose legality depends on the state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    Get,
    Set,
    FmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
}

const I: u8 = State::Instantiated.bit();
const INIT: u8 = State::InitializationMode.bit();
const DONE: u8 = State::StepComplete.bit();
const FAILED: u8 = State::StepFailed.bit();
const TERM: u8 = State::Terminated.bit();
const ERR: u8 = State::Error.bit();
const FATAL: u8 = State::Fatal.bit();

impl Call {
    /// The states in which the function may be called (the standard's table; `stepInProgress`
    /// and `stepCanceled` never occur: these slaves step synchronously).
    const fn legal(self) -> u8 {
        match self {
            Call::SetDebugLogging => I | INIT | DONE | FAILED | TERM | ERR,
            Call::FreeInstance => I | INIT | DONE | FAILED | TERM | ERR | FATAL,
            Call::SetupExperiment | Call::EnterInitializationMode => I,
            Call::ExitInitializationMode => INIT,
            Call::Terminate => DONE | FAILED,
            Call::Reset | Call::FmuState => I | INIT | DONE | FAILED | TERM | ERR,
            Call::Get | Call::GetDirectionalDerivative => INIT | DONE | FAILED | TERM | ERR,
            Call::Set | Call::SetRealInputDerivatives => I | INIT | DONE,
            Call::GetRealOutputDerivatives => DONE | FAILED | TERM | ERR,
            Call::DoStep => DONE,
            Call::CancelStep => 0,
            Call::GetStatus => DONE | FAILED | TERM,
        }
    }

    /// Whether the function may be called in `state`.
    pub const fn allowed_in(self, state: State) -> bool {
        self.legal() & state.bit() != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_free_instance_survives_fatal() {
        for call in [Call::Reset, Call::Get, Call::DoStep, Call::SetDebugLogging] {
            assert!(!call.allowed_in(State::Fatal), "{call:?}");
        }
        assert!(Call::FreeInstance.allowed_in(State::Fatal));
    }

    #[test]
    fn stepping_needs_initialization_first() {
        assert!(!Call::DoStep.allowed_in(State::Instantiated));
        assert!(!Call::DoStep.allowed_in(State::InitializationMode));
        assert!(Call::DoStep.allowed_in(State::StepComplete));
        assert!(!Call::DoStep.allowed_in(State::StepFailed));
        assert!(!Call::Get.allowed_in(State::Instantiated));
        assert!(Call::Set.allowed_in(State::Instantiated));
        assert!(!Call::Set.allowed_in(State::Terminated));
    }
}
