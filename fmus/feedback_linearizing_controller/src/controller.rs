//! The controller: feedback linearization of the mechanism with PD(+I) tracking (the paper's
//! Eq. 27–33, [`compliant_physics::control::law`]) of a crank dwell profile
//! ([`compliant_physics::control::profile`]) or
//! of an external shuttle reference. The force it outputs depends directly on the measured x and
//! v: a master sets them at t_k, reads F, hands it to the plant and steps both from t_k.

use crate::interface::{self, Inputs, Output, Parameters, ReferenceSource, vr};
use compliant_physics::control::law::{Command, ExternalReference, Gains, Law, LawState, Limits};
use compliant_physics::control::profile::{Profile, Reference};
use compliant_physics::physics::slider_crank::SliderCrank;
use compliant_physics::physics::suspension::Suspension;
use fmi2_slave::{Experiment, Model, ModelError, StepError, ValueReference};

/// Everything that is fixed once the parameters are: checked and built.
#[derive(Debug, Clone)]
struct Built {
    law: Law,
    spring: Suspension,
    crank: SliderCrank,
    profile: Option<Profile>,
}

/// Checks the parameters as a whole and builds the law, the controller's plant model and the
/// profile from them.
fn build(p: &Parameters) -> Result<Built, ModelError> {
    let mechanism = &p.mechanism;
    let gains = Gains {
        kp: p.Kp,
        kd: p.Kd,
        ki: p.Ki,
    };
    let limits = Limits {
        f_min: p.F_min,
        f_max: p.F_max,
    };
    let law = Law::new(
        mechanism.m,
        mechanism.c,
        gains,
        limits,
        p.sampled_data_compensation,
    )?;
    let profile = match p.reference {
        ReferenceSource::Profile => Some(parse_profile(p)?),
        ReferenceSource::External => None,
    };
    Ok(Built {
        law,
        spring: mechanism.suspension()?,
        crank: mechanism.crank()?,
        profile,
    })
}

/// The profile text parsed for the crank's θ0.
fn parse_profile(p: &Parameters) -> Result<Profile, ModelError> {
    Profile::parse(&p.profile, p.mechanism.theta0)
        .map_err(|e| ModelError(format!("parameter 'profile': {e}")))
}

/// The outputs at the current time for the current inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Outputs {
    command: Command,
    theta: f64,
    /// The external-reference history including the sample of this time point.
    external: ExternalReference,
}

/// The FeedbackLinearizingController model.
#[derive(Debug, Clone)]
pub struct Controller {
    parameters: Parameters,
    inputs: Inputs,
    /// Built from the parameters when first needed (in initialization mode, the outputs follow
    /// the parameters as they are set).
    built: Option<Built>,
    /// Whether initialization has ended.
    initialized: bool,
    /// Time [s] of the current communication point since the experiment's start time (the
    /// profile's t = 0).
    t: f64,
    /// Step [s] the next force is computed for.
    h_next: f64,
    /// Integral of the error, as of `t`.
    law: LawState,
    /// External-reference history up to the previous communication point.
    external: ExternalReference,
    /// Outputs for the current inputs (None: to be computed).
    outputs: Option<Outputs>,
    /// The last profile reference evaluated, (t [s], reference): a cache.
    reference_memo: (f64, Reference),
}

/// What an FMU state holds of the controller.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ControllerSnapshot {
    parameters: Parameters,
    inputs: Inputs,
    initialized: bool,
    t: f64,
    h_next: f64,
    law: LawState,
    external: ExternalReference,
}

impl Controller {
    fn built(&mut self) -> Result<&Built, ModelError> {
        if self.built.is_none() {
            self.built = Some(build(&self.parameters)?);
        }
        Ok(self.built.as_ref().expect("just built"))
    }

    /// Computes (or returns the cached) outputs for the current time and inputs.
    fn outputs(&mut self) -> Result<Outputs, ModelError> {
        if let Some(o) = self.outputs {
            return Ok(o);
        }
        let (t, h, inputs, state) = (self.t, self.h_next, self.inputs, self.law);
        let mut external = self.external;
        let memo = self.reference_memo;
        let mut new_memo = memo;
        let built = self.built()?;
        let limit = built.spring.x_limit();
        if inputs.x.abs() > limit {
            return Err(ModelError(format!(
                "input x = {:e} m is beyond the controller's stiffness model (|x| <= {limit:e} m)",
                inputs.x
            )));
        }
        let (x_min, x_max) = built.crank.x_range();
        let command = match &built.profile {
            Some(profile) => {
                // The law looks at t, t + h/2 and t + h; the next step starts at this t + h.
                let memo = std::cell::Cell::new(memo);
                let reference = |s: f64| match memo.get() {
                    (at, r) if at == s => r,
                    _ => {
                        let r = profile.reference(&built.crank, s);
                        memo.set((s, r));
                        r
                    }
                };
                let command = built.law.command(
                    &built.spring,
                    &reference,
                    &state,
                    t,
                    h,
                    inputs.x,
                    inputs.v,
                )?;
                new_memo = memo.get();
                command
            }
            None => {
                let mut r = Reference {
                    x: inputs.x_ref_in,
                    v: inputs.v_ref_in,
                    a: inputs.a_ref_in,
                    theta: 0.0,
                };
                r.theta = built.crank.theta_of_x(r.x.clamp(x_min, x_max))?;
                external.update(t, r);
                let reference = |s: f64| {
                    let mut at = external.at(s);
                    at.theta = r.theta;
                    at
                };
                built
                    .law
                    .command(&built.spring, &reference, &state, t, h, inputs.x, inputs.v)?
            }
        };
        let theta = built.crank.theta_of_x(inputs.x.clamp(x_min, x_max))?;
        let outputs = Outputs {
            command,
            theta,
            external,
        };
        self.outputs = Some(outputs);
        self.reference_memo = new_memo;
        Ok(outputs)
    }

    /// The rules each parameter obeys whatever the others are.
    fn check_fields(p: &Parameters) -> Result<(), ModelError> {
        p.mechanism.check()?;
        if p.T_s.is_nan() || p.T_s <= 0.0 {
            return Err(ModelError(format!("T_s = {:e} must be > 0", p.T_s)));
        }
        Ok(())
    }
}

impl Model for Controller {
    fmi2_slave::model_interface!(interface);
    type Parameters = Parameters;
    type Inputs = Inputs;
    type Snapshot = ControllerSnapshot;

    fn new() -> Self {
        let parameters = Parameters::default();
        Controller {
            h_next: parameters.T_s,
            parameters,
            inputs: Inputs::default(),
            built: None,
            initialized: false,
            t: 0.0,
            law: LawState::default(),
            external: ExternalReference::default(),
            outputs: None,
            reference_memo: (f64::NAN, Reference::default()),
        }
    }

    fn parameters(&self) -> &Parameters {
        &self.parameters
    }
    fn inputs(&self) -> &Inputs {
        &self.inputs
    }
    fn inputs_mut(&mut self) -> &mut Inputs {
        &mut self.inputs
    }
    fn inputs_changed(&mut self) {
        self.outputs = None;
    }

    fn check_parameter(p: &Parameters, vr: ValueReference) -> Result<(), ModelError> {
        Self::check_fields(p)?;
        // A malformed profile is refused at once (it keeps its previous text); whether its
        // angles fit the crank as a whole is checked again when initialization ends.
        if vr == vr::profile {
            Profile::parse(&p.profile, p.mechanism.theta0)
                .map_err(|e| ModelError(e.to_string()))?;
        }
        Ok(())
    }

    fn set_parameters(&mut self, parameters: Parameters) {
        // Until the first step the compensation assumes a step of T_s.
        self.h_next = parameters.T_s;
        self.parameters = parameters;
        self.built = None;
        self.outputs = None;
    }

    fn get_real_output(&mut self, vr: ValueReference) -> Result<f64, ModelError> {
        let Some(output) = Output::of(vr) else {
            return Err(ModelError(format!(
                "value reference {vr} is not a Real of this model"
            )));
        };
        if output == Output::profile_duration {
            return Ok(match &self.built()?.profile {
                Some(profile) => profile.duration(),
                None => 0.0,
            });
        }
        let o = self.outputs()?;
        let c = &o.command;
        Ok(match output {
            Output::F => c.f,
            Output::x_ref => c.reference.x,
            Output::v_ref => c.reference.v,
            Output::a_ref => c.reference.a,
            Output::theta_ref => c.reference.theta,
            Output::theta => o.theta,
            Output::e_x => c.e_x,
            Output::e_theta => c.reference.theta - o.theta,
            Output::profile_duration => unreachable!("answered above"),
        })
    }

    fn enter_initialization(&mut self, _experiment: Experiment) -> Result<(), ModelError> {
        self.t = 0.0;
        self.outputs = None;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        self.built = Some(build(&self.parameters)?);
        self.outputs = None;
        self.outputs()?;
        self.initialized = true;
        Ok(())
    }

    fn initialized(&self) -> bool {
        self.initialized
    }

    fn snapshot(&self) -> ControllerSnapshot {
        ControllerSnapshot {
            parameters: self.parameters.clone(),
            inputs: self.inputs,
            initialized: self.initialized,
            t: self.t,
            h_next: self.h_next,
            law: self.law,
            external: self.external,
        }
    }

    fn restore(s: ControllerSnapshot) -> Result<Self, ModelError> {
        Self::check_fields(&s.parameters)?;
        let i = &s.inputs;
        let numbers = [
            ("x", i.x),
            ("v", i.v),
            ("x_ref_in", i.x_ref_in),
            ("v_ref_in", i.v_ref_in),
            ("a_ref_in", i.a_ref_in),
            ("time", s.t),
            ("next step", s.h_next),
            ("error integral", s.law.integral),
        ];
        if let Some((what, x)) = numbers.iter().find(|(_, x)| !x.is_finite()) {
            return Err(ModelError(format!("FMU state holds the {what} {x}")));
        }
        if !(s.h_next > 0.0 && s.t >= 0.0) {
            return Err(ModelError(format!(
                "FMU state holds the next step {} s at {} s after the start: a step is > 0 and time runs from 0",
                s.h_next, s.t
            )));
        }
        if !s.external.is_finite() {
            return Err(ModelError(
                "FMU state holds a non-finite external reference".into(),
            ));
        }
        let mut c = Controller::new();
        c.parameters = s.parameters;
        c.inputs = s.inputs;
        c.initialized = s.initialized;
        c.t = s.t;
        c.h_next = s.h_next;
        c.law = s.law;
        c.external = s.external;
        if s.initialized {
            // As when initialization ended: the parameters as a whole, the profile for the crank.
            c.built = Some(build(&c.parameters)?);
        }
        Ok(c)
    }

    fn do_step(
        &mut self,
        since_start: f64,
        h: f64,
        _warnings: &mut Vec<String>,
    ) -> Result<(), StepError> {
        let outputs = self.outputs().map_err(|e| StepError::Refused(e.0))?;
        let built = self
            .built
            .as_ref()
            .ok_or_else(|| StepError::Error("not initialized".into()))?;
        let mut state = self.law;
        built
            .law
            .advance(&mut state, &outputs.command, h)
            .map_err(|e| StepError::Error(e.to_string()))?;
        self.law = state;
        self.external = outputs.external;
        self.t = since_start + h;
        self.h_next = h;
        self.outputs = None;
        Ok(())
    }
}
