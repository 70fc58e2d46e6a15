//! The one FMI 2.0 Co-Simulation layer, shared by every FMU of this product.
//!
//! A model implements the safe [`Model`] trait: it sees value references (already checked
//! against its model description), plain Rust values and `Result`s with a message. This layer
//! owns everything FMI: the C entry points ([`export_fmi2!`](crate::export_fmi2)), the instance
//! life cycle and its state machine ([`state`]), the rules for setting variables
//! ([`variables`]), time keeping, logging through the master's callback ([`logger`]) and the
//! panic firewall ([`abi`]).

pub mod abi;
pub mod bytes;
pub mod instance;
pub mod logger;
pub mod state;
pub mod variables;

pub use variables::{Causality, Initial, Kind, Start, ValueReference, Variability, Variable};

use std::fmt;

/// The [`Model`] constants a model takes from its generated interface module (the model
/// description's identifier, GUID, variables, value-reference index, log categories and
/// default tolerance): `crate::model_interface!(interface);` inside `impl Model for …`.
#[macro_export]
macro_rules! model_interface {
    ($interface:ident) => {
        const MODEL_IDENTIFIER: &'static str = $interface::MODEL_IDENTIFIER;
        const GUID: &'static str = $interface::GUID;
        const VARIABLES: &'static [$crate::fmi2::Variable] = $interface::VARIABLES;
        const VR_INDEX: &'static [u16] = $interface::VR_INDEX;
        const LOG_CATEGORIES: &'static [&'static str] = $interface::LOG_CATEGORIES;
        const DEFAULT_TOLERANCE: f64 = $interface::DEFAULT_TOLERANCE;
    };
}

/// A refused request or a failed computation, with the message that the log line carries.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError(pub String);

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl<E: std::error::Error> From<E> for ModelError {
    fn from(e: E) -> Self {
        ModelError(e.to_string())
    }
}

/// Why a communication step did not complete.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// Only part of the step could be computed (`fmi2Discard`): the model stopped at time
    /// `reached` [s] with a finite, consistent state.
    Discard { reached: f64, message: String },
    /// The step failed (`fmi2Error`); the model's state is what it was before the step, but
    /// the instance goes to the error state.
    Error(String),
    /// The step cannot be taken with the inputs as they are (`fmi2Error`); nothing changed and
    /// the master may correct the inputs and try again.
    Refused(String),
}

/// What the experiment set-up tells a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experiment {
    /// Relative tolerance for error-controlled integration.
    pub tolerance: f64,
    /// Start time [s].
    pub start_time: f64,
}

/// The model behind an FMU. Everything is by value reference; the FMI layer has already refused
/// unknown references, wrong types, non-finite Reals and variables that may not be set now.
pub trait Model: Sized + Send + 'static {
    /// The model description's `modelIdentifier`.
    const MODEL_IDENTIFIER: &'static str;
    /// The model description's `guid`.
    const GUID: &'static str;
    /// The model description's variables.
    const VARIABLES: &'static [Variable];
    /// Position + 1 in `VARIABLES` of each value reference (0: none).
    const VR_INDEX: &'static [u16];
    /// The model description's `LogCategories`.
    const LOG_CATEGORIES: &'static [&'static str];
    /// The tolerance used when `fmi2SetupExperiment` defines none.
    const DEFAULT_TOLERANCE: f64;

    /// A fresh model with every start value of the model description.
    fn new() -> Self;

    fn set_real(&mut self, vr: ValueReference, value: f64) -> Result<(), ModelError>;
    fn get_real(&mut self, vr: ValueReference) -> Result<f64, ModelError>;
    fn set_integer(&mut self, vr: ValueReference, _value: i32) -> Result<(), ModelError> {
        Err(ModelError(format!(
            "no Integer variable with value reference {vr}"
        )))
    }
    fn get_integer(&mut self, vr: ValueReference) -> Result<i32, ModelError> {
        Err(ModelError(format!(
            "no Integer variable with value reference {vr}"
        )))
    }
    fn set_boolean(&mut self, vr: ValueReference, _value: bool) -> Result<(), ModelError> {
        Err(ModelError(format!(
            "no Boolean variable with value reference {vr}"
        )))
    }
    fn get_boolean(&mut self, vr: ValueReference) -> Result<bool, ModelError> {
        Err(ModelError(format!(
            "no Boolean variable with value reference {vr}"
        )))
    }
    fn set_string(&mut self, vr: ValueReference, _value: &str) -> Result<(), ModelError> {
        Err(ModelError(format!(
            "no String variable with value reference {vr}"
        )))
    }
    fn get_string(&mut self, vr: ValueReference) -> Result<String, ModelError> {
        Err(ModelError(format!(
            "no String variable with value reference {vr}"
        )))
    }

    /// `fmi2EnterInitializationMode`: the experiment is known; parameters may still change.
    fn enter_initialization(&mut self, experiment: Experiment) -> Result<(), ModelError>;

    /// `fmi2ExitInitializationMode`: check the parameters as a whole and make every output
    /// valid. On error the model must be unchanged.
    fn exit_initialization(&mut self) -> Result<(), ModelError>;

    /// Writes the model's complete state: everything [`load`](Model::load) needs for the model
    /// to continue bit for bit as this one would (pointer-free; see [`bytes`]).
    fn save(&self, out: &mut bytes::Writer);

    /// Restores a state written by [`save`](Model::save) into a model fresh from
    /// [`new`](Model::new). The caller discards the model if this fails.
    fn load(&mut self, input: &mut bytes::Reader) -> Result<(), ModelError>;

    /// Advance from `t` [s] by `h` [s] (> 0) with the inputs held. Warnings that do not stop
    /// the step (a stress limit, say) go to `warnings`.
    fn do_step(&mut self, t: f64, h: f64, warnings: &mut Vec<String>) -> Result<(), StepError>;
}
