//! One FMU instance: the model, its life-cycle state, its clock and its logger. Every FMI
//! function is a method here, in safe Rust, that checks the call against the state machine,
//! forwards to the model and turns its `Result` into a status and a log line.

use super::logger::{Level, Logger};
use super::state::{Call, State};
use super::variables::{self, Kind, SetPhase, ValueReference, Variable};
use super::{Experiment, Model, ModelError, StepError, Store, snapshot};
use super::{set_variable, stored_variable};

/// `fmi2Status`, as the layer returns it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// What `fmi2GetXxxStatus` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus,
    PendingStatus,
    LastSuccessfulTime,
    Terminated,
}

/// How far `currentCommunicationPoint` may be from the instance's own time, and a step's end
/// beyond `stopTime`, relative to the clock (not to the step): masters send points like
/// 0.30000000000000004, and masters that add h step after step drift by about 1e-13 relative
/// over 6,000 steps (Ecos, fmpy's SSP runner); 1e-10 leaves room for a million steps.
pub const TIME_TOLERANCE: f64 = 1e-10;

/// The smallest relative tolerance `fmi2SetupExperiment` takes: below it the error-controlled
/// integrator would ask for more digits than a double has (the unit roundoff is 1.1e-16) and
/// spend its whole step budget.
pub const MIN_TOLERANCE: f64 = 1e-14;

/// What an FMU state holds: the instance's life cycle and clock, and the model's snapshot.
#[derive(serde::Serialize, serde::Deserialize)]
struct Frame<S> {
    /// [`State::code`] of the life-cycle state.
    life_cycle: u32,
    time: f64,
    elapsed: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    model: S,
}

/// A decoded and checked FMU state.
struct Saved<M> {
    state: State,
    time: f64,
    elapsed: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    model: M,
}

pub struct Instance<M: Model> {
    pub logger: Logger,
    state: State,
    model: M,
    /// Time [s] of the last communication point, as the master counts it.
    time: f64,
    /// Time [s] since the start time: the sum of the steps taken, which keeps the precision of
    /// each step however large the start time is.
    elapsed: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    /// Keeps the texts handed out by `fmi2GetString` alive until the next call.
    strings: Vec<std::ffi::CString>,
    warnings: Vec<String>,
}

impl<M: Model> Instance<M> {
    pub fn new(logger: Logger) -> Self {
        Instance {
            logger,
            state: State::Instantiated,
            model: M::new(),
            time: 0.0,
            elapsed: 0.0,
            stop_time: None,
            tolerance: None,
            strings: Vec::new(),
            warnings: Vec::new(),
        }
    }

    pub fn state(&self) -> State {
        self.state
    }

    /// After a caught panic nothing but `fmi2FreeInstance` is allowed.
    pub fn set_fatal(&mut self, function: &str, why: &str) {
        self.state = State::Fatal;
        self.logger.log(
            Level::Fatal,
            &format!("{function}: internal failure: {why}"),
        );
    }

    /// Logs and returns `fmi2Error`.
    pub fn error(&self, message: &str) -> Status {
        self.logger.log(Level::Error, message);
        Status::Error
    }

    #[inline]
    fn check(&self, call: Call, function: &str) -> Result<(), Status> {
        if self.logger.wants(Level::Ok) {
            self.logger.log(Level::Ok, function);
        }
        if call.allowed_in(self.state) {
            Ok(())
        } else {
            Err(self.error(&format!("{function}: not allowed in state {}", self.state)))
        }
    }

    /// Answers for optional capabilities this FMU does not have.
    pub fn unsupported(&self, function: &str, call: Call) -> Status {
        if let Err(s) = self.check(call, function) {
            return s;
        }
        self.error(&format!(
            "{function}: not supported by {}",
            M::MODEL_IDENTIFIER
        ))
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        let f = "fmi2SetDebugLogging";
        if let Err(s) = self.check(Call::SetDebugLogging, f) {
            return s;
        }
        if categories.is_empty() {
            self.logger.set_all(on);
            return Status::Ok;
        }
        if let Some(bad) = categories.iter().find(|c| !M::LOG_CATEGORIES.contains(c)) {
            return self.error(&format!(
                "{f}: unknown log category '{bad}' (declared: {})",
                M::LOG_CATEGORIES.join(", ")
            ));
        }
        for c in categories {
            self.logger.set_category(c, on);
        }
        Status::Ok
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Status {
        let f = "fmi2SetupExperiment";
        if let Err(s) = self.check(Call::SetupExperiment, f) {
            return s;
        }
        if let Some(tol) = tolerance
            && !(tol.is_finite() && (MIN_TOLERANCE..1.0).contains(&tol))
        {
            return self.error(&format!(
                "{f}: tolerance = {tol:e} must be in [{MIN_TOLERANCE:e}, 1): a relative accuracy a double can give"
            ));
        }
        if !start_time.is_finite() {
            return self.error(&format!("{f}: startTime = {start_time} is not finite"));
        }
        if let Some(stop) = stop_time
            && !(stop.is_finite() && stop >= start_time)
        {
            return self.error(&format!(
                "{f}: stopTime = {stop} is before startTime = {start_time}"
            ));
        }
        self.tolerance = tolerance;
        self.time = start_time;
        self.elapsed = 0.0;
        self.stop_time = stop_time;
        Status::Ok
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        let f = "fmi2EnterInitializationMode";
        if let Err(s) = self.check(Call::EnterInitializationMode, f) {
            return s;
        }
        let experiment = Experiment {
            tolerance: self.tolerance.unwrap_or(M::DEFAULT_TOLERANCE),
            start_time: self.time,
        };
        match self.model.enter_initialization(experiment) {
            Ok(()) => {
                self.state = State::InitializationMode;
                Status::Ok
            }
            Err(e) => self.error(&format!("{f}: {e}")),
        }
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        let f = "fmi2ExitInitializationMode";
        if let Err(s) = self.check(Call::ExitInitializationMode, f) {
            return s;
        }
        match self.model.exit_initialization() {
            Ok(()) => {
                self.state = State::StepComplete;
                Status::Ok
            }
            // The instance stays in initialization mode so the master can correct the values.
            Err(e) => self.error(&format!("{f}: {e}")),
        }
    }

    pub fn terminate(&mut self) -> Status {
        if let Err(s) = self.check(Call::Terminate, "fmi2Terminate") {
            return s;
        }
        self.state = State::Terminated;
        Status::Ok
    }

    /// Back to the exact state after `fmi2Instantiate` (the logging set-up is kept).
    pub fn reset(&mut self) -> Status {
        if let Err(s) = self.check(Call::Reset, "fmi2Reset") {
            return s;
        }
        self.model = M::new();
        self.state = State::Instantiated;
        self.time = 0.0;
        self.elapsed = 0.0;
        self.stop_time = None;
        self.tolerance = None;
        self.strings.clear();
        Status::Ok
    }

    fn lookup(
        &self,
        function: &str,
        vr: ValueReference,
        family: Kind,
    ) -> Result<&'static Variable, Status> {
        match variables::find_indexed(M::VARIABLES, M::VR_INDEX, vr) {
            Some(v) if v.kind.family() == family => Ok(v),
            Some(v) => Err(self.error(&format!(
                "{function}: value reference {vr} is '{}', a {} variable",
                v.name,
                v.kind.family_name()
            ))),
            None => Err(self.error(&format!("{function}: unknown value reference {vr}"))),
        }
    }

    fn set_phase(&self) -> SetPhase {
        match self.state {
            State::StepComplete => SetPhase::Stepping,
            _ => SetPhase::BeforeInitialized,
        }
    }

    /// The common path of every `fmi2SetXxx`: values are applied in order; the first refused
    /// one stops the call with `fmi2Error` and keeps its previous value.
    fn set_each<T: Copy + std::fmt::Debug>(
        &mut self,
        function: &str,
        family: Kind,
        vrs: &[ValueReference],
        values: &[T],
        valid: impl Fn(&T) -> bool,
        apply: impl Fn(&mut dyn Store, ValueReference, T) -> Option<Result<(), ModelError>>,
    ) -> Status {
        if let Err(s) = self.check(Call::Set, function) {
            return s;
        }
        let phase = self.set_phase();
        for (&vr, &value) in vrs.iter().zip(values) {
            let var = match self.lookup(function, vr, family) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Some(why) = var.refuse_set(phase) {
                return self.error(&format!("{function}: cannot set '{}' now: {why}", var.name));
            }
            if !valid(&value) {
                return self.error(&format!(
                    "{function}: '{}' = {value:?} refused: not a finite number; it keeps its value",
                    var.name
                ));
            }
            if let Err(e) = set_variable(&mut self.model, vr, |store| apply(store, vr, value)) {
                return self.error(&format!(
                    "{function}: '{}' = {value:?} refused: {e}",
                    var.name
                ));
            }
        }
        Status::Ok
    }

    fn get_each<T: Copy>(
        &mut self,
        function: &str,
        family: Kind,
        vrs: &[ValueReference],
        values: &mut [T],
        read: impl Fn(&mut M, ValueReference) -> Result<T, ModelError>,
    ) -> Status {
        if let Err(s) = self.check(Call::Get, function) {
            return s;
        }
        for (&vr, value) in vrs.iter().zip(values.iter_mut()) {
            let var = match self.lookup(function, vr, family) {
                Ok(v) => v,
                Err(s) => return s,
            };
            match read(&mut self.model, vr) {
                Ok(x) => *value = x,
                Err(e) => return self.error(&format!("{function}: '{}': {e}", var.name)),
            }
        }
        Status::Ok
    }

    pub fn set_real(&mut self, vrs: &[ValueReference], values: &[f64]) -> Status {
        self.set_each(
            "fmi2SetReal",
            Kind::Real,
            vrs,
            values,
            |x| x.is_finite(),
            |s, vr, x| s.set_real(vr, x),
        )
    }
    pub fn get_real(&mut self, vrs: &[ValueReference], values: &mut [f64]) -> Status {
        self.get_each(
            "fmi2GetReal",
            Kind::Real,
            vrs,
            values,
            |m, vr| match stored_variable(m, |s| s.get_real(vr)) {
                Some(x) => Ok(x),
                None => m.get_real_output(vr),
            },
        )
    }
    pub fn set_integer(&mut self, vrs: &[ValueReference], values: &[i32]) -> Status {
        self.set_each(
            "fmi2SetInteger",
            Kind::Integer,
            vrs,
            values,
            |_| true,
            |s, vr, x| s.set_integer(vr, x),
        )
    }
    pub fn get_integer(&mut self, vrs: &[ValueReference], values: &mut [i32]) -> Status {
        self.get_each("fmi2GetInteger", Kind::Integer, vrs, values, |m, vr| {
            stored(stored_variable(m, |s| s.get_integer(vr)), vr)
        })
    }
    pub fn set_boolean(&mut self, vrs: &[ValueReference], values: &[bool]) -> Status {
        self.set_each(
            "fmi2SetBoolean",
            Kind::Boolean,
            vrs,
            values,
            |_| true,
            |s, vr, x| s.set_boolean(vr, x),
        )
    }
    pub fn get_boolean(&mut self, vrs: &[ValueReference], values: &mut [bool]) -> Status {
        self.get_each("fmi2GetBoolean", Kind::Boolean, vrs, values, |m, vr| {
            stored(stored_variable(m, |s| s.get_boolean(vr)), vr)
        })
    }
    pub fn set_string(&mut self, vrs: &[ValueReference], values: &[&str]) -> Status {
        self.set_each(
            "fmi2SetString",
            Kind::String,
            vrs,
            values,
            |_| true,
            |s, vr, x| s.set_string(vr, x),
        )
    }

    /// Reads Strings; the returned pointers stay valid until the next `fmi2GetString`.
    pub fn get_string(
        &mut self,
        vrs: &[ValueReference],
    ) -> Result<Vec<*const std::ffi::c_char>, Status> {
        let f = "fmi2GetString";
        self.check(Call::Get, f)?;
        let mut texts = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            let var = self.lookup(f, vr, Kind::String)?;
            match stored_variable(&self.model, |s| {
                s.get_string(vr).map(|t| t.replace('\0', ""))
            }) {
                Some(s) => texts.push(std::ffi::CString::new(s).unwrap_or_default()),
                None => {
                    return Err(self.error(&format!("{f}: '{}': not a stored String", var.name)));
                }
            }
        }
        self.strings = texts;
        Ok(self.strings.iter().map(|s| s.as_ptr()).collect())
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        let f = "fmi2DoStep";
        if let Err(s) = self.check(Call::DoStep, f) {
            return s;
        }
        if !(h.is_finite() && h > 0.0) {
            return self.error(&format!(
                "{f}: communicationStepSize = {h} must be positive and finite"
            ));
        }
        let slack = TIME_TOLERANCE * self.time.abs();
        if !t.is_finite() || (t - self.time).abs() > slack {
            return self.error(&format!(
                "{f}: currentCommunicationPoint = {t:e} s, but the FMU is at t = {:e} s",
                self.time
            ));
        }
        let end = t + h;
        if !end.is_finite() {
            return self.error(&format!(
                "{f}: a step of {h:e} s from {t:e} s ends at {end:e} s, which is not a time"
            ));
        }
        if let Some(stop) = self.stop_time
            && end > stop + TIME_TOLERANCE * stop.abs()
        {
            return self.error(&format!(
                "{f}: a step to {end:e} s passes stopTime = {stop:e} s"
            ));
        }
        self.warnings.clear();
        let result = self.model.do_step(self.elapsed, h, &mut self.warnings);
        let mut status = Status::Ok;
        for w in &self.warnings {
            self.logger.log(Level::Warning, &format!("{f}: {w}"));
            status = Status::Warning;
        }
        match result {
            Ok(()) => {
                // Take the master's clock: it counts its own steps, so no drift builds up here.
                self.time = end;
                self.elapsed += h;
                status
            }
            Err(StepError::Discard { reached, message }) => {
                self.time = t + reached;
                self.elapsed += reached;
                self.state = State::StepFailed;
                self.logger.log(
                    Level::Discard,
                    &format!("{f}: step from {t:e} s discarded {reached:e} s into it: {message}"),
                );
                Status::Discard
            }
            Err(StepError::Error(message)) => {
                self.state = State::Error;
                self.error(&format!("{f}: step from {t:e} s failed: {message}"))
            }
            Err(StepError::Refused(message)) => self.error(&format!(
                "{f}: step from {t:e} s refused: {message}; nothing changed"
            )),
        }
    }

    /// The instance's complete state as framed, versioned bytes.
    pub fn save_state(&mut self) -> Result<Vec<u8>, Status> {
        let f = "fmi2GetFMUstate";
        self.check(Call::FmuState, f)?;
        if self.state == State::Error {
            // A state is for going back to, and no call leads out of the error state: restore
            // a state saved before the error instead, or fmi2Reset.
            return Err(self.error(&format!(
                "{f}: the instance is in the error state, which no FMU state holds; set a state saved before the error, or call fmi2Reset"
            )));
        }
        Ok(self.state_bytes())
    }

    fn state_bytes(&self) -> Vec<u8> {
        let frame = Frame {
            life_cycle: self.state.code(),
            time: self.time,
            elapsed: self.elapsed,
            stop_time: self.stop_time,
            tolerance: self.tolerance,
            model: self.model.snapshot(),
        };
        snapshot::frame(M::MODEL_IDENTIFIER, M::GUID, &frame)
    }

    /// Decodes state bytes without touching the instance, and checks them as a whole: the
    /// experiment as `fmi2SetupExperiment` would, the model as its setters and initialization
    /// would, and the life-cycle state against the model's own.
    fn decode(bytes: &[u8]) -> Result<Saved<M>, ModelError> {
        let frame: Frame<M::Snapshot> = snapshot::unframe(M::MODEL_IDENTIFIER, M::GUID, bytes)?;
        let code = frame.life_cycle;
        let state = State::from_code(code).ok_or_else(|| {
            ModelError(format!(
                "FMU state holds an unknown life-cycle state {code}"
            ))
        })?;
        if !frame.time.is_finite() {
            return Err(ModelError(format!(
                "FMU state holds the time {}",
                frame.time
            )));
        }
        if !(frame.elapsed.is_finite() && frame.elapsed >= 0.0) {
            return Err(ModelError(format!(
                "FMU state holds the time since the start {}",
                frame.elapsed
            )));
        }
        if let Some(stop) = frame.stop_time
            && !stop.is_finite()
        {
            return Err(ModelError(format!("FMU state holds the stop time {stop}")));
        }
        if let Some(tol) = frame.tolerance
            && !(tol.is_finite() && (MIN_TOLERANCE..1.0).contains(&tol))
        {
            return Err(ModelError(format!("FMU state holds the tolerance {tol}")));
        }
        let model = M::restore(frame.model)?;
        if state == State::Error {
            return Err(ModelError(
                "FMU state holds the life-cycle state error, which no saved state can be in".into(),
            ));
        }
        let stepping = matches!(
            state,
            State::StepComplete | State::StepFailed | State::Terminated
        );
        if model.initialized() != stepping {
            return Err(ModelError(format!(
                "FMU state holds the life-cycle state {state}, but its model is {}",
                if model.initialized() {
                    "initialized"
                } else {
                    "not initialized"
                }
            )));
        }
        Ok(Saved {
            state,
            time: frame.time,
            elapsed: frame.elapsed,
            stop_time: frame.stop_time,
            tolerance: frame.tolerance,
            model,
        })
    }

    /// Restores the instance from state bytes; on any error it stays as it was.
    pub fn restore_state(&mut self, function: &str, bytes: &[u8]) -> Status {
        if let Err(s) = self.check(Call::FmuState, function) {
            return s;
        }
        match Self::decode(bytes) {
            Ok(saved) => {
                self.state = saved.state;
                self.time = saved.time;
                self.elapsed = saved.elapsed;
                self.stop_time = saved.stop_time;
                self.tolerance = saved.tolerance;
                self.model = saved.model;
                Status::Ok
            }
            Err(e) => self.error(&format!("{function}: {e}; the instance keeps its state")),
        }
    }

    /// Whether `bytes` are a complete, intact FMU state of model `M` (what
    /// `fmi2DeSerializeFMUstate` checks; also the entry point of the state fuzzer).
    pub fn validate_state(bytes: &[u8]) -> Result<(), ModelError> {
        Self::decode(bytes).map(|_| ())
    }

    /// Checks state bytes (for `fmi2DeSerializeFMUstate`) without applying them.
    pub fn check_state(&self, function: &str, bytes: &[u8]) -> Status {
        if let Err(s) = self.check(Call::FmuState, function) {
            return s;
        }
        match Self::decode(bytes) {
            Ok(_) => Status::Ok,
            Err(e) => self.error(&format!("{function}: {e}")),
        }
    }

    /// Checks that an FMU-state function may be called now.
    pub fn allow_state_call(&self, function: &str) -> Result<(), Status> {
        self.check(Call::FmuState, function)
    }

    pub fn real_status(&self, kind: StatusKind) -> Result<f64, Status> {
        let f = "fmi2GetRealStatus";
        self.check(Call::GetStatus, f)?;
        match kind {
            StatusKind::LastSuccessfulTime => Ok(self.time),
            other => Err(self.error(&format!("{f}: {other:?} is not a Real status"))),
        }
    }

    pub fn boolean_status(&self, kind: StatusKind) -> Result<bool, Status> {
        let f = "fmi2GetBooleanStatus";
        self.check(Call::GetStatus, f)?;
        match kind {
            // The slave never asks the master to end the simulation.
            StatusKind::Terminated => Ok(false),
            other => Err(self.error(&format!("{f}: {other:?} is not a Boolean status"))),
        }
    }

    /// `fmi2GetStatus`, `fmi2GetIntegerStatus`, `fmi2GetStringStatus`: nothing to report for a
    /// synchronous slave (there is never a pending step).
    pub fn no_status(&self, function: &str, kind: StatusKind) -> Status {
        if let Err(s) = self.check(Call::GetStatus, function) {
            return s;
        }
        self.error(&format!(
            "{function}: {kind:?} is not available: this slave steps synchronously and never returns fmi2Pending"
        ))
    }
}

/// A stored variable's value, or the error for a value reference that is none.
fn stored<T>(value: Option<T>, vr: ValueReference) -> Result<T, ModelError> {
    value.ok_or_else(|| ModelError(format!("value reference {vr} is not a stored variable")))
}
