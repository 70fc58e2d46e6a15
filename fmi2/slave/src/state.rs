//! The FMI 2.0 life cycles, Co-Simulation (standard §4.2.4) and Model Exchange (§3.2.3): the
//! states an instance passes through and, in one table, which function may be called in which
//! state.
//!
//! One table serves both interfaces: their own states are disjoint (stepComplete and stepFailed
//! are Co-Simulation's, eventMode and continuousTimeMode Model Exchange's) and the shared ones
//! (instantiated, initializationMode, terminated, error, fatal) allow the common functions
//! alike. A function of one interface only is, besides, refused in an instance of the other
//! ([`Call::interface`]).

use std::fmt;

/// Which interface an instance was instantiated for (`fmi2Type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
}

impl fmt::Display for Interface {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Interface::ModelExchange => "Model Exchange",
            Interface::CoSimulation => "Co-Simulation",
        })
    }
}

/// The state of an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    /// Co-Simulation: between steps.
    StepComplete,
    /// Co-Simulation: reached when `fmi2DoStep` returned `fmi2Discard`.
    StepFailed,
    Terminated,
    /// Reached when a computation failed (not when a request was merely refused).
    Error,
    /// Reached when the FMU itself broke (a caught panic). Only `fmi2FreeInstance` is allowed.
    Fatal,
    /// Model Exchange: after initialization and `fmi2EnterEventMode`.
    EventMode,
    /// Model Exchange: while an integrator advances the continuous states.
    ContinuousTimeMode,
}

impl State {
    const fn bit(self) -> u16 {
        1 << self as u16
    }

    /// The states an FMU state can be saved in (codes in the bytes: [`State::code`]).
    const SAVABLE: [State; 8] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepFailed,
        State::Terminated,
        State::Error,
        State::EventMode,
        State::ContinuousTimeMode,
    ];

    /// Code of a state in a saved FMU state.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The state with this code, if an FMU state can hold it.
    pub fn from_code(code: u32) -> Option<State> {
        State::SAVABLE.into_iter().find(|s| s.code() == code)
    }

    /// The interface the state belongs to (None: shared by both).
    pub fn interface(self) -> Option<Interface> {
        match self {
            State::StepComplete | State::StepFailed => Some(Interface::CoSimulation),
            State::EventMode | State::ContinuousTimeMode => Some(Interface::ModelExchange),
            _ => None,
        }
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
            State::EventMode => "eventMode",
            State::ContinuousTimeMode => "continuousTimeMode",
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
    /// `fmi2SetReal`.
    SetReal,
    /// `fmi2SetInteger`, `fmi2SetBoolean`, `fmi2SetString` (not in continuous-time mode).
    Set,
    FmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    /// `fmi2GetEventIndicators`, `fmi2GetContinuousStates`.
    GetEventIndicators,
    GetDerivatives,
    GetNominalsOfContinuousStates,
}

const I: u16 = State::Instantiated.bit();
const INIT: u16 = State::InitializationMode.bit();
const DONE: u16 = State::StepComplete.bit();
const FAILED: u16 = State::StepFailed.bit();
const TERM: u16 = State::Terminated.bit();
const ERR: u16 = State::Error.bit();
const FATAL: u16 = State::Fatal.bit();
const EVENT: u16 = State::EventMode.bit();
const CONT: u16 = State::ContinuousTimeMode.bit();

impl Call {
    /// The states in which the function may be called: the standard's tables (§4.2.4 for
    /// Co-Simulation, §3.2.3 for Model Exchange; the same masks as the Modelica Association's
    /// Reference FMUs). `stepInProgress` and `stepCanceled` never occur: these slaves step
    /// synchronously.
    const fn legal(self) -> u16 {
        match self {
            Call::SetDebugLogging => I | INIT | DONE | FAILED | TERM | ERR | EVENT | CONT,
            Call::FreeInstance => I | INIT | DONE | FAILED | TERM | ERR | FATAL | EVENT | CONT,
            Call::SetupExperiment | Call::EnterInitializationMode => I,
            Call::ExitInitializationMode => INIT,
            Call::Terminate => DONE | FAILED | EVENT | CONT,
            Call::Reset | Call::FmuState => I | INIT | DONE | FAILED | TERM | ERR | EVENT | CONT,
            Call::Get | Call::GetDirectionalDerivative => {
                INIT | DONE | FAILED | TERM | ERR | EVENT | CONT
            }
            Call::SetReal => I | INIT | DONE | EVENT | CONT,
            Call::Set => I | INIT | DONE | EVENT,
            Call::SetRealInputDerivatives => I | INIT | DONE,
            Call::GetRealOutputDerivatives => DONE | FAILED | TERM | ERR,
            Call::DoStep => DONE,
            Call::CancelStep => 0,
            Call::GetStatus => DONE | FAILED | TERM,
            Call::EnterEventMode => EVENT | CONT,
            Call::NewDiscreteStates | Call::EnterContinuousTimeMode => EVENT,
            Call::CompletedIntegratorStep | Call::SetContinuousStates => CONT,
            Call::SetTime => EVENT | CONT,
            Call::GetEventIndicators => INIT | EVENT | CONT | TERM | ERR,
            Call::GetDerivatives => EVENT | CONT | TERM | ERR,
            Call::GetNominalsOfContinuousStates => I | EVENT | CONT | TERM | ERR,
        }
    }

    /// The interface the function belongs to (None: common to both).
    pub const fn interface(self) -> Option<Interface> {
        match self {
            Call::SetRealInputDerivatives
            | Call::GetRealOutputDerivatives
            | Call::DoStep
            | Call::CancelStep
            | Call::GetStatus => Some(Interface::CoSimulation),
            Call::EnterEventMode
            | Call::NewDiscreteStates
            | Call::EnterContinuousTimeMode
            | Call::CompletedIntegratorStep
            | Call::SetTime
            | Call::SetContinuousStates
            | Call::GetEventIndicators
            | Call::GetDerivatives
            | Call::GetNominalsOfContinuousStates => Some(Interface::ModelExchange),
            _ => None,
        }
    }

    /// Whether the function may be called in `state` of an instance of `interface`.
    pub const fn allowed_in(self, interface: Interface, state: State) -> bool {
        let ours = match self.interface() {
            None => true,
            Some(Interface::ModelExchange) => matches!(interface, Interface::ModelExchange),
            Some(Interface::CoSimulation) => matches!(interface, Interface::CoSimulation),
        };
        ours && self.legal() & state.bit() != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CS: Interface = Interface::CoSimulation;
    const ME: Interface = Interface::ModelExchange;

    #[test]
    fn only_free_instance_survives_fatal() {
        for interface in [CS, ME] {
            for call in [Call::Reset, Call::Get, Call::DoStep, Call::SetDebugLogging] {
                assert!(!call.allowed_in(interface, State::Fatal), "{call:?}");
            }
            assert!(Call::FreeInstance.allowed_in(interface, State::Fatal));
        }
    }

    #[test]
    fn stepping_needs_initialization_first() {
        assert!(!Call::DoStep.allowed_in(CS, State::Instantiated));
        assert!(!Call::DoStep.allowed_in(CS, State::InitializationMode));
        assert!(Call::DoStep.allowed_in(CS, State::StepComplete));
        assert!(!Call::DoStep.allowed_in(CS, State::StepFailed));
        assert!(!Call::Get.allowed_in(CS, State::Instantiated));
        assert!(Call::SetReal.allowed_in(CS, State::Instantiated));
        assert!(!Call::SetReal.allowed_in(CS, State::Terminated));
    }

    #[test]
    fn model_exchange_integrates_in_continuous_time_mode_only() {
        assert!(Call::SetContinuousStates.allowed_in(ME, State::ContinuousTimeMode));
        assert!(!Call::SetContinuousStates.allowed_in(ME, State::EventMode));
        assert!(Call::GetDerivatives.allowed_in(ME, State::EventMode));
        assert!(!Call::GetDerivatives.allowed_in(ME, State::InitializationMode));
        assert!(Call::GetEventIndicators.allowed_in(ME, State::InitializationMode));
        assert!(Call::SetReal.allowed_in(ME, State::ContinuousTimeMode));
        assert!(!Call::Set.allowed_in(ME, State::ContinuousTimeMode));
        assert!(Call::GetNominalsOfContinuousStates.allowed_in(ME, State::Instantiated));
        assert!(!Call::GetNominalsOfContinuousStates.allowed_in(ME, State::InitializationMode));
        assert!(Call::Terminate.allowed_in(ME, State::EventMode));
    }

    #[test]
    fn a_function_of_one_interface_is_refused_by_the_other() {
        // shared states allow the common functions in both, and each interface's own only in it
        assert!(!Call::GetNominalsOfContinuousStates.allowed_in(CS, State::Instantiated));
        assert!(!Call::GetEventIndicators.allowed_in(CS, State::InitializationMode));
        assert!(!Call::SetRealInputDerivatives.allowed_in(ME, State::Instantiated));
        assert!(!Call::GetStatus.allowed_in(ME, State::Terminated));
        for state in State::SAVABLE {
            assert!(!Call::DoStep.allowed_in(ME, state));
            assert!(!Call::SetTime.allowed_in(CS, state));
        }
        for state in State::SAVABLE {
            assert_eq!(State::from_code(state.code()), Some(state));
        }
        assert_eq!(State::from_code(State::Fatal.code()), None);
    }
}
