//! The controller: feedback linearization of the mechanism with PD(+I) tracking (the paper's
//! Eq. 27–33, [`compliant_physics::control::law`]) of a crank dwell profile
//! ([`compliant_physics::control::profile`]) or
//! of an external shuttle reference. The force it outputs depends directly on the measured x and
//! v: a master sets them at t_k, reads F, hands it to the plant and steps both from t_k.

use crate::interface::{self, ActuatorModel, Inputs, Output, Parameters, ReferenceSource, vr};
use compliant_physics::actuator::{Coil, CommandDelay};
use compliant_physics::control::coil::{CoilLaw, VoltageCommand};
use compliant_physics::control::law::{
    Command, ExternalReference, Gains, Hold, Law, LawState, Limits,
};
use compliant_physics::control::profile::{Profile, Reference};
use compliant_physics::control::sampled;
use compliant_physics::ode::{TaylorOscillator, Work};
use compliant_physics::physics::SpringForce;
use compliant_physics::physics::slider_crank::SliderCrank;
use compliant_physics::shuttle::Shuttle;
use fmi2_slave::{Experiment, Model, ModelError, StepError, ValueReference};
use nalgebra::Vector2;

/// Everything that is fixed once the parameters are: checked and built.
#[derive(Debug, Clone)]
struct Built {
    law: Law,
    /// With `actuator = coil`: the coil law, which commands the voltage.
    coil: Option<CoilLaw>,
    /// The controller's model of the plant.
    shuttle: Shuttle,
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
    )?
    .with_hold(p.hold);
    if p.command_delay == CommandDelay::OneStep && p.actuator != ActuatorModel::Coil {
        return Err(ModelError(
            "parameter 'command_delay' = one_step is the coil design's: it needs actuator = coil"
                .into(),
        ));
    }
    let coil = match p.actuator {
        ActuatorModel::IdealForce => None,
        ActuatorModel::Coil => {
            if p.hold != Hold::ZeroOrder {
                return Err(ModelError(format!(
                    "parameter 'actuator' = coil holds the voltage over a step: it needs hold = zero_order (got {:?})",
                    p.hold
                )));
            }
            let coil = Coil::new(p.R_coil, p.L_coil, p.K_f, p.V_max)
                .map_err(|e| ModelError(format!("parameter {e} (actuator = coil)")))?;
            Some(
                CoilLaw::new(
                    mechanism.m,
                    mechanism.c,
                    gains,
                    coil,
                    p.sampled_data_compensation,
                )?
                // the ElectromagneticActuator holds its input v over a step
                .with_held_back_emf(true),
            )
        }
    };
    let profile = match p.reference {
        ReferenceSource::Profile => Some(parse_profile(p)?),
        ReferenceSource::External => None,
    };
    Ok(Built {
        law,
        coil,
        shuttle: Shuttle {
            suspension: mechanism.suspension()?,
            m: mechanism.m,
            c: mechanism.c,
        },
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
    /// With `actuator = coil`: the voltage to hold (`command` then carries the force the coil
    /// law wants, the reference and the errors).
    voltage: Option<VoltageCommand>,
    /// The (x [m], v [m/s], i [A]) the command was computed from: the measured inputs, or the
    /// controller's prediction of them (see [`Controller::estimate`]).
    state: [f64; 3],
    theta: f64,
    /// The external-reference history including the sample of this time point.
    external: ExternalReference,
}

/// The FeedbackLinearizingController model: its state, and what is derived from it.
#[derive(Debug, Clone)]
pub struct Controller {
    state: ControllerState,
    /// Built from the parameters when first needed (in initialization mode, the outputs follow
    /// the parameters as they are set).
    built: Option<Built>,
    /// Outputs for the current inputs (None: to be computed).
    outputs: Option<Outputs>,
    /// The last profile reference evaluated, (t [s], reference): a cache.
    reference_memo: (f64, Reference),
    /// The predictor's integrator (it keeps its step-size memory from step to step; its next
    /// step is saved in the state).
    predictor: Option<TaylorOscillator>,
}

/// Everything the controller carries from one call to the next: what an FMU state holds.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ControllerState {
    parameters: Parameters,
    inputs: Inputs,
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
    /// The experiment's relative tolerance: the predictor's.
    tolerance: f64,
    /// Whether an input was set at the current communication point (since the last step).
    measured: bool,
    /// The step just taken, to predict from; taken up when a prediction is first needed
    /// (a master that sets x and v before it reads never pays for one).
    pending: Option<Pending>,
    /// (x [m], v [m/s], i [A]) at the current point as predicted by the controller's own plant
    /// model from the previous point's state and the force (with `actuator = coil`: the
    /// voltage) held over the step; None before the first step, or where the model could not
    /// follow the step. With `ideal_force` the current is the last measured one, unused.
    predicted: Option<[f64; 3]>,
    /// The step [s] that prediction spans (0: none).
    predicted_step: f64,
    /// The force [N] the controller's model is believed to lack, estimated from the measured
    /// states against the predicted ones (a sampled-time hold only; 0 with zero_order):
    /// the prediction and the design integrate F + this.
    disturbance: f64,
    /// The command of the last F read at the current point: what the plant holds over the
    /// next step.
    held: Option<Command>,
    /// With `actuator = coil`: the voltage command read with that F (or V_cmd).
    held_voltage: Option<VoltageCommand>,
    /// With `command_delay = one_step`: the voltage command the actuator applies over the step
    /// from the current point, the one held at the point before; None at the first point (whose
    /// command drives the first two steps).
    committed: Option<VoltageCommand>,
    /// The predictor's next integration step [s], once it has one.
    predictor_step: Option<f64>,
}

/// What a prediction over the last step starts from.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
struct Pending {
    /// (x [m], v [m/s], i [A]) the law acted on at the previous point.
    state: [f64; 3],
    /// With `actuator = coil`: the voltage held over the step [V].
    voltage: Option<f64>,
    /// The force at the step's start [N], and its derivatives [N/s, N/s²] (0 with a held force).
    f: f64,
    df: f64,
    ddf: f64,
    /// The step [s].
    h: f64,
}

/// A step longer than this many periods of the shuttle's small vibrations is not predicted:
/// the loop's own time constants are far shorter, so the command after it starts from the last
/// measurement instead of integrating the model for nothing.
const MAX_PREDICTED_PERIODS: f64 = 1e3;

impl Controller {
    /// A controller in `state`, with nothing derived from it yet.
    fn from_state(state: ControllerState) -> Self {
        Controller {
            state,
            built: None,
            outputs: None,
            reference_memo: (f64::NAN, Reference::default()),
            predictor: None,
        }
    }

    /// The state the law acts on at the current point: the measured x and v when they were
    /// set at this point (a master that sets inputs before it reads F, or the initialization),
    /// else the prediction from the previous point (a master that follows FMI 2.0's order:
    /// step, read outputs, then set inputs). A prediction beyond the controller's stiffness
    /// model falls back to the measurement.
    fn estimate(&mut self, limit: f64) -> [f64; 3] {
        if !self.state.measured {
            if let Some(p) = self.state.pending.take() {
                self.state.predicted = self.predict(p);
                // kept for the model-error estimate, which only a sampled-time hold makes
                if self
                    .built
                    .as_ref()
                    .is_some_and(|b| b.law.hold != Hold::ZeroOrder)
                {
                    self.state.predicted_step = p.h;
                }
            }
            if let Some([x, v, i]) = self.state.predicted
                && x.abs() <= limit
            {
                return [x, v, i];
            }
        }
        [
            self.state.inputs.x,
            self.state.inputs.v,
            self.state.inputs.i,
        ]
    }

    /// With a sampled-time hold, in FMI 2.0's order: the measurement of this point has arrived
    /// after the prediction the command was designed from; what separates them, per newton of
    /// a constant force over that step, corrects the force the model is believed to lack
    /// (least squares on x and v/ω_n; see `compliant_physics::control::sampled`).
    fn learn_disturbance(&mut self) {
        let Some(built) = self.built.as_ref() else {
            return;
        };
        let h = self.state.predicted_step;
        if built.law.hold == Hold::ZeroOrder || !self.state.measured || h <= 0.0 {
            return;
        }
        let Some([xp, vp, _]) = self.state.predicted else {
            return;
        };
        let (xm, vm) = (self.state.inputs.x, self.state.inputs.v);
        let Some((sx, sv)) = sampled::force_sensitivity(&built.shuttle, xm, h) else {
            return;
        };
        let w = built.shuttle.omega_n();
        let (dx, dv, sv) = (xm - xp, (vm - vp) / w, sv / w);
        let d = (sx * dx + sv * dv) / (sx * sx + sv * sv);
        if d.is_finite() {
            self.state.disturbance += d;
        }
    }

    /// (x, v, i) after the step `p`, by the controller's plant model and the plant's integrator
    /// (with `actuator = coil`: the shuttle and its coil under the held voltage, see
    /// [`predict_through_coil`]).
    fn predict(&mut self, p: Pending) -> Option<[f64; 3]> {
        let built = self.built.as_ref()?;
        if let (Some(law), Some(volts)) = (built.coil.as_ref(), p.voltage) {
            return predict_through_coil(&built.shuttle, &law.coil, volts, p.state, p.h);
        }
        let shuttle = built.shuttle;
        let tolerance = self.state.tolerance;
        let predictor = self
            .predictor
            .get_or_insert_with(|| shuttle.integrator(tolerance));
        let [x, v, i] = p.state;
        let y = shuttle
            .advance_ramped(
                predictor,
                Vector2::new(x, v),
                [p.f + self.state.disturbance, p.df, p.ddf],
                p.h,
                &mut Work::default(),
            )
            .ok()?;
        Some([y[0], y[1], i])
    }

    fn built(&mut self) -> Result<&Built, ModelError> {
        if self.built.is_none() {
            self.built = Some(build(&self.state.parameters)?);
        }
        Ok(self.built.as_ref().expect("just built"))
    }

    /// Computes (or returns the cached) outputs for the current time and inputs.
    fn outputs(&mut self) -> Result<Outputs, ModelError> {
        if let Some(o) = self.outputs {
            return Ok(o);
        }
        let (t, h, inputs, state, measured) = (
            self.state.t,
            self.state.h_next,
            self.state.inputs,
            self.state.law,
            self.state.measured,
        );
        let mut external = self.state.external;
        let memo = self.reference_memo;
        let mut new_memo = memo;
        let limit = self.built()?.shuttle.suspension.x_limit();
        let [x, v, i] = self.estimate(limit);
        if x.abs() > limit {
            return Err(ModelError(format!(
                "input x = {:e} m is beyond the controller's stiffness model (|x| <= {limit:e} m)",
                inputs.x
            )));
        }
        let tolerance = self.state.tolerance;
        let disturbance = self.state.disturbance;
        let committed = self.state.committed;
        let built = self.built()?;
        // The sampled-time design integrates the model over the step with an integrator of its
        // own, fresh at every point: its result depends on (x, v) and the reference only, so
        // both calling orders give the same command for the same state.
        let design = built.shuttle.integrator(tolerance);
        let (x_min, x_max) = built.crank.x_range();
        // The law of the controller's actuator model for a reference.
        let act = |reference: &dyn Fn(f64) -> Reference| match &built.coil {
            Some(coil) => coil_command(
                coil,
                built,
                reference,
                &state,
                t,
                h,
                [x, v, i],
                committed.as_ref(),
            ),
            None => Ok((
                sampled::command(
                    &built.law,
                    &built.shuttle,
                    &design,
                    reference,
                    &state,
                    t,
                    h,
                    x,
                    v,
                    disturbance,
                )?,
                None,
            )),
        };
        let (command, voltage) = match &built.profile {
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
                let command = act(&reference)?;
                new_memo = memo.get();
                command
            }
            None => {
                // A sample set at this point joins the history; one from the previous point
                // (read out before the master sets the new one, FMI 2.0's order) is already in
                // it, and the history's extrapolation stands for this point.
                if measured {
                    let r = Reference {
                        x: inputs.x_ref_in,
                        v: inputs.v_ref_in,
                        a: inputs.a_ref_in,
                        theta: 0.0,
                    };
                    external.update(t, r);
                }
                let theta = built
                    .crank
                    .theta_of_x(external.at(t).x.clamp(x_min, x_max))?;
                let reference = |s: f64| {
                    let mut at = external.at(s);
                    at.theta = theta;
                    at
                };
                act(&reference)?
            }
        };
        let theta = built.crank.theta_of_x(x.clamp(x_min, x_max))?;
        let outputs = Outputs {
            command,
            voltage,
            state: [x, v, i],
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
    type Snapshot = ControllerState;

    fn new() -> Self {
        let parameters = Parameters::default();
        Controller::from_state(ControllerState {
            h_next: parameters.T_s,
            parameters,
            inputs: Inputs::default(),
            initialized: false,
            t: 0.0,
            law: LawState::default(),
            external: ExternalReference::default(),
            tolerance: Self::DEFAULT_TOLERANCE,
            measured: true,
            pending: None,
            predicted: None,
            predicted_step: 0.0,
            disturbance: 0.0,
            held: None,
            held_voltage: None,
            committed: None,
            predictor_step: None,
        })
    }

    fn parameters(&self) -> &Parameters {
        &self.state.parameters
    }
    fn inputs(&self) -> &Inputs {
        &self.state.inputs
    }
    fn inputs_mut(&mut self) -> &mut Inputs {
        &mut self.state.inputs
    }
    fn inputs_changed(&mut self) {
        self.state.measured = true;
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
        self.state.h_next = parameters.T_s;
        self.state.parameters = parameters;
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
        // The first F read at a point is the one a master passes on: in FMI 2.0's order it
        // reads every output before it sets any input, and a later read after x and v were
        // set (Ecos reads outputs again for its listeners) goes to no one. Its derivatives
        // belong to it: reading them first counts as reading F.
        if matches!(output, Output::F | Output::dF | Output::ddF | Output::V_cmd)
            && self.state.held.is_none()
        {
            self.state.held = Some(o.command);
            self.state.held_voltage = o.voltage;
        }
        Ok(match output {
            Output::F => c.f,
            Output::dF => c.df,
            Output::ddF => c.ddf,
            Output::x_ref => c.reference.x,
            Output::v_ref => c.reference.v,
            Output::a_ref => c.reference.a,
            Output::theta_ref => c.reference.theta,
            Output::theta => o.theta,
            Output::e_x => c.e_x,
            Output::e_theta => c.reference.theta - o.theta,
            Output::V_cmd => o.voltage.map_or(0.0, |v| v.v),
            Output::profile_duration => unreachable!("answered above"),
        })
    }

    /// dF/dt (order 1) and d²F/dt² (order 2) of the output F: the polynomial the command holds
    /// over the next step, the same numbers as the outputs dF and ddF.
    fn output_derivative(&mut self, vr: ValueReference, order: i32) -> Result<f64, ModelError> {
        if vr != vr::F {
            return Err(ModelError(
                "the controller gives the derivatives of its output F only (F + dF tau + ddF tau^2/2 over a step)"
                    .into(),
            ));
        }
        let derivative = if order == 1 { vr::dF } else { vr::ddF };
        self.get_real_output(derivative)
    }

    fn enter_initialization(&mut self, experiment: Experiment) -> Result<(), ModelError> {
        self.state.t = 0.0;
        self.state.tolerance = experiment.tolerance;
        self.outputs = None;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        self.built = Some(build(&self.state.parameters)?);
        self.outputs = None;
        self.outputs()?;
        self.state.initialized = true;
        Ok(())
    }

    fn initialized(&self) -> bool {
        self.state.initialized
    }

    fn snapshot(&self) -> ControllerState {
        let mut state = self.state.clone();
        state.predictor_step = self.predictor.map(|p| p.h_next);
        state
    }

    fn restore(s: ControllerState) -> Result<Self, ModelError> {
        Self::check_fields(&s.parameters)?;
        let i = &s.inputs;
        let numbers = [
            ("x", i.x),
            ("v", i.v),
            ("i", i.i),
            ("x_ref_in", i.x_ref_in),
            ("v_ref_in", i.v_ref_in),
            ("a_ref_in", i.a_ref_in),
            ("time", s.t),
            ("next step", s.h_next),
            ("error integral", s.law.integral),
            ("error integral's pending half step", s.law.half_step),
            ("model's missing force", s.disturbance),
            ("predicted step", s.predicted_step),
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
        if !(s.tolerance.is_finite() && s.tolerance > 0.0 && s.tolerance < 1.0) {
            return Err(ModelError(format!(
                "FMU state holds the tolerance {}",
                s.tolerance
            )));
        }
        if s.law.half_step < 0.0 {
            return Err(ModelError(format!(
                "FMU state holds the error integral's pending half step {} s: it is >= 0",
                s.law.half_step
            )));
        }
        let pending_finite = |p: &Pending| {
            p.state.iter().all(|x| x.is_finite())
                && p.voltage.is_none_or(f64::is_finite)
                && [p.f, p.df, p.ddf].iter().all(|x| x.is_finite())
                && p.h.is_finite()
                && p.h > 0.0
        };
        if s.predicted
            .is_some_and(|p| !p.iter().all(|x| x.is_finite()))
            || s.pending.is_some_and(|p| !pending_finite(&p))
            || s.held.is_some_and(|c| !c.is_finite())
            || s.held_voltage.is_some_and(|c| !c.is_finite())
            || s.committed.is_some_and(|c| !c.is_finite())
            || s.predictor_step
                .is_some_and(|h| !(h.is_finite() && h >= 0.0))
        {
            return Err(ModelError(
                "FMU state holds a non-finite prediction, step to predict, held force or predictor step".into(),
            ));
        }
        if !s.initialized && s.predictor_step.is_some() {
            return Err(ModelError(
                "FMU state holds a predictor for a controller not initialized".into(),
            ));
        }
        let mut c = Controller::from_state(s);
        if c.state.initialized {
            // As when initialization ended: the parameters as a whole, the profile for the crank.
            let built = build(&c.state.parameters)?;
            if let Some(h_next) = c.state.predictor_step {
                let mut predictor = built.shuttle.integrator(c.state.tolerance);
                predictor.h_next = h_next;
                c.predictor = Some(predictor);
            }
            c.built = Some(built);
        }
        Ok(c)
    }

    fn do_step(
        &mut self,
        since_start: f64,
        h: f64,
        _warnings: &mut Vec<String>,
    ) -> Result<(), StepError> {
        self.learn_disturbance();
        let outputs = self.outputs().map_err(|e| StepError::Refused(e.0))?;
        let Some(built) = self.built.as_ref() else {
            return Err(StepError::Error("not initialized".into()));
        };
        // The force held over this step: the F a master first read at this point, else the F
        // it would read now.
        let (command, voltage) = match self.state.held {
            Some(held) => (held, self.state.held_voltage),
            None => (outputs.command, outputs.voltage),
        };
        // With command_delay = one_step the actuator applies over this step the voltage held at
        // the point before (from the second step on), and this point's over the next one.
        let applied = self.state.committed.or(voltage);
        let mut state = self.state.law;
        match (&built.coil, &applied) {
            (Some(coil), Some(voltage)) => coil.advance(&mut state, voltage, h),
            _ => built.law.advance(&mut state, &command, h),
        }
        .map_err(|e| StepError::Error(e.to_string()))?;
        // Where the shuttle will be at the next point, for a master that reads F there before
        // it sets the new x and v: predicted when first needed.
        let periods = h * built.shuttle.omega_n() / std::f64::consts::TAU;
        self.state.pending = (periods <= MAX_PREDICTED_PERIODS).then_some(Pending {
            state: outputs.state,
            f: command.f,
            df: command.df,
            ddf: command.ddf,
            voltage: applied.map(|v| v.v),
            h,
        });
        if self.state.parameters.command_delay == CommandDelay::OneStep {
            self.state.committed = voltage;
        }
        self.state.predicted = None;
        self.state.predicted_step = 0.0;
        self.state.law = state;
        self.state.external = outputs.external;
        self.state.t = since_start + h;
        self.state.h_next = h;
        self.state.measured = false;
        self.state.held = None;
        self.state.held_voltage = None;
        self.outputs = None;
        Ok(())
    }
}

/// The coil law's voltage for (x, v, i) at t, with the command the outputs report: the force the
/// law wants, the reference at t (the profile's, not the window the law tracks) and its errors.
/// With a `committed` voltage (command_delay = one_step) the actuator applies that one over the
/// coming step, and the law designs the voltage of the step after it: at t + h, from the state
/// and error integral predicted through the committed voltage (docs/physics.md §8.8).
#[allow(clippy::too_many_arguments)]
fn coil_command(
    law: &CoilLaw,
    built: &Built,
    reference: &dyn Fn(f64) -> Reference,
    state: &LawState,
    t: f64,
    h: f64,
    [x, v, i]: [f64; 3],
    committed: Option<&VoltageCommand>,
) -> Result<(Command, Option<VoltageCommand>), ModelError> {
    let (at, integral, [xd, vd, id]) = match committed {
        None => (t, *state, [x, v, i]),
        Some(c) => {
            let ahead = predict_through_coil(&built.shuttle, &law.coil, c.v, [x, v, i], h)
                .ok_or_else(|| {
                    ModelError(format!(
                        "the controller's model cannot follow the step from x = {x:e} m under the committed V_cmd = {:e} V (command_delay = one_step): it leaves the stiffness model",
                        c.v
                    ))
                })?;
            let mut integral = *state;
            law.advance(&mut integral, c, h)?;
            (t + h, integral, ahead)
        }
    };
    let voltage = law.command(
        &built.shuttle.suspension,
        reference,
        &integral,
        at,
        h,
        xd,
        vd,
        id,
    )?;
    let r = reference(t);
    let command = Command {
        f: voltage.force,
        df: 0.0,
        ddf: 0.0,
        f_unsaturated: voltage.force,
        saturated: voltage.saturated,
        w: voltage.u,
        reference: r,
        e_x: r.x - x,
        e_v: r.v - v,
        integrand: voltage.integrand,
    };
    Ok((command, Some(voltage)))
}

/// (x, v, i) after a step `h` [s] from `y` with the voltage `volts` [V] held, by the
/// controller's models of the shuttle and of its coil (docs/physics.md §8.6):
/// m ẍ + c ẋ + k(x) = K_f i, L di/dt = V − R i − K_f v₀ with the back-EMF of the velocity v₀
/// at the step's start held (as the ElectromagneticActuator holds its input v), by the classical fourth-order
/// Runge–Kutta method on sub-steps of at most a twentieth of the shorter of L/R and 1/ω_n
/// (local error about (1/20)⁵/120 = 3e-9 of the state's scale per sub-step). None where the
/// model cannot follow the step (x beyond its stiffness model).
fn predict_through_coil(
    shuttle: &Shuttle,
    coil: &Coil,
    volts: f64,
    y: [f64; 3],
    h: f64,
) -> Option<[f64; 3]> {
    let spring = &shuttle.suspension;
    let (m, c) = (shuttle.m, shuttle.c);
    let v0 = y[1];
    let rate = |y: [f64; 3]| -> Option<[f64; 3]> {
        let [x, v, i] = y;
        let k = spring.spring_force(x).ok()?;
        Some([
            v,
            (coil.k_f * i - c * v - k) / m,
            (volts - coil.r * i - coil.k_f * v0) / coil.l,
        ])
    };
    let scale = coil.tau().min(1.0 / shuttle.omega_n());
    let n = (h / (0.05 * scale)).ceil().max(1.0);
    if !(n.is_finite() && n <= 1e7) {
        return None;
    }
    let dt = h / n;
    let add =
        |y: [f64; 3], k: [f64; 3], s: f64| [y[0] + s * k[0], y[1] + s * k[1], y[2] + s * k[2]];
    let mut y = y;
    for _ in 0..n as usize {
        let k1 = rate(y)?;
        let k2 = rate(add(y, k1, 0.5 * dt))?;
        let k3 = rate(add(y, k2, 0.5 * dt))?;
        let k4 = rate(add(y, k3, dt))?;
        for j in 0..3 {
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    y.iter().all(|q| q.is_finite()).then_some(y)
}
