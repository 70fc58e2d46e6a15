//! The actuator: a moving coil, V = R_coil i + L_coil di/dt + K_f v with F = K_f i and the
//! supply limits ±V_max ([`compliant_physics::actuator`]), its current the one state. Over a
//! communication step the commands and the velocity v are held (canInterpolateInputs="false"),
//! and the coil's current is advanced by the exact piecewise-exponential solution. F and i are
//! functions of the state alone, so a master may read them before it sets the inputs of the
//! point: in a loop with the plant and the controller there is no algebraic loop.
//!
//! With `command_delay = one_step` a command set at a point is latched and drives the step after
//! the next (the first step is driven by the first command): the derivatives of F at a point are
//! then those of a command set one point earlier, whatever a master sets there. Their back-EMF
//! is that of the v set at the point; read before it is set (FMI 2.0's order), of the v
//! extrapolated from the two points before, which differs from it by O(h²).

use crate::interface::{self, Drive as DriveParameter, Inputs, Output, Parameters};
use compliant_physics::actuator::{Coil, CommandDelay, Drive};
use fmi2_slave::{Experiment, Model, ModelError, StepError, ValueReference};

/// The ElectromagneticActuator model: its state, and the coil fixed when initialization ends.
#[derive(Debug, Clone)]
pub struct Actuator {
    state: ActuatorState,
    /// Set when initialization ends.
    coil: Option<Coil>,
}

/// Everything the actuator carries from one call to the next: what an FMU state holds.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ActuatorState {
    parameters: Parameters,
    inputs: Inputs,
    /// The coil current [A].
    i: f64,
    /// Whether initialization has ended.
    initialized: bool,
    /// With `command_delay = one_step`: the commands (V_cmd [V], F_cmd [N]) set at the previous
    /// point, which drive the step from this one; None before the first step.
    latched: Option<[f64; 2]>,
    /// Whether an input was set at the current point (since the last step).
    inputs_set: bool,
    /// The velocities v [m/s] held over the two steps before this point, each with the time
    /// [s since the start] its step began, older first: what v at this point is extrapolated
    /// from before it is set.
    velocities: [Option<(f64, f64)>; 2],
    /// The current point [s since the start].
    t: f64,
}

impl Actuator {
    /// The rules each parameter obeys whatever the others are.
    fn check_fields(p: &Parameters) -> Result<(), ModelError> {
        Self::coil_of(p)?;
        if !(p.amplifier_bandwidth.is_finite() && p.amplifier_bandwidth > 0.0) {
            return Err(ModelError(format!(
                "amplifier_bandwidth = {:e} Hz must be > 0",
                p.amplifier_bandwidth
            )));
        }
        Ok(())
    }

    fn coil_of(p: &Parameters) -> Result<Coil, ModelError> {
        Coil::new(p.R_coil, p.L_coil, p.K_f, p.V_max)
            .map_err(|e| ModelError(format!("{e}: must be > 0")))
    }

    /// The coil: fixed once initialization has ended, else as the parameters are now.
    fn coil(&self) -> Result<Coil, ModelError> {
        match self.coil {
            Some(c) => Ok(c),
            None => Self::coil_of(&self.state.parameters),
        }
    }

    /// The commands (V_cmd, F_cmd) that drive the step from the current point: those set here,
    /// or with `command_delay = one_step` those latched at the previous point (from the second
    /// step on).
    fn commands(&self) -> [f64; 2] {
        let inputs = &self.state.inputs;
        match (self.state.parameters.command_delay, self.state.latched) {
            (CommandDelay::OneStep, Some(latched)) => latched,
            _ => [inputs.V_cmd, inputs.F_cmd],
        }
    }

    /// The velocity [m/s] over the step from the current point: v as set; with
    /// `command_delay = one_step`, before v is set at this point, the straight line through the
    /// velocities of the two points before, at this point (the outputs' derivatives are then
    /// those of the coming step to O(h²), whenever a master reads them).
    fn velocity_ahead(&self) -> f64 {
        let s = &self.state;
        if s.parameters.command_delay != CommandDelay::OneStep || s.inputs_set {
            return s.inputs.v;
        }
        match s.velocities {
            [Some((t0, v0)), Some((t1, v1))] if t1 > t0 => v1 + (v1 - v0) * (s.t - t1) / (t1 - t0),
            _ => s.inputs.v,
        }
    }

    /// The drive over the step from the current point, as the inputs and parameters hold it now.
    fn drive(&self) -> Drive {
        self.drive_by(self.commands())
    }

    /// The drive of the commands (V_cmd, F_cmd) under the parameters.
    fn drive_by(&self, [v_cmd, f_cmd]: [f64; 2]) -> Drive {
        let p = &self.state.parameters;
        match p.drive {
            DriveParameter::Voltage => Drive::Voltage { v_cmd },
            DriveParameter::CurrentAmplifier => Drive::CurrentAmplifier {
                f_cmd,
                omega: std::f64::consts::TAU * p.amplifier_bandwidth,
            },
        }
    }
}

impl Model for Actuator {
    fmi2_slave::model_interface!(interface);
    type Parameters = Parameters;
    type Inputs = Inputs;
    type Snapshot = ActuatorState;

    fn new() -> Self {
        let parameters = Parameters::default();
        Actuator {
            state: ActuatorState {
                i: parameters.i0,
                parameters,
                inputs: Inputs::default(),
                initialized: false,
                latched: None,
                inputs_set: false,
                velocities: [None; 2],
                t: 0.0,
            },
            coil: None,
        }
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
        self.state.inputs_set = true;
    }

    fn check_parameter(p: &Parameters, _vr: ValueReference) -> Result<(), ModelError> {
        Self::check_fields(p)
    }

    fn set_parameters(&mut self, parameters: Parameters) {
        // Until initialization ends the current follows its initial value as it is set.
        if !self.state.initialized {
            self.state.i = parameters.i0;
        }
        self.state.parameters = parameters;
    }

    fn get_real_output(&mut self, vr: ValueReference) -> Result<f64, ModelError> {
        let Some(output) = Output::of(vr) else {
            return Err(ModelError(format!(
                "value reference {vr} is not a Real of this model"
            )));
        };
        let coil = self.coil()?;
        let i = self.state.i;
        let voltage = || coil.voltage(self.drive(), i, self.state.inputs.v);
        let (value, name, formula) = match output {
            Output::F => (coil.k_f * i, "F", "K_f i"),
            Output::i => (i, "i", "the current"),
            Output::V => (voltage(), "V", "the applied voltage"),
            Output::P => (voltage() * i, "P", "V i"),
        };
        if !value.is_finite() {
            // i0 and K_f (or V_max) each finite, their product not
            return Err(ModelError(format!(
                "{name} = {formula} overflows at i = {i:e} A (i0 = {:e} A, K_f = {:e} N/A, V_max = {:e} V)",
                self.state.parameters.i0, coil.k_f, coil.v_max
            )));
        }
        Ok(value)
    }

    /// The first (order 1) or second (order 2) time derivative of an output at the current
    /// state, under the drive of the next step (see [`Actuator::commands`]) and its velocity
    /// ([`Actuator::velocity_ahead`]): exact, from the coil's equation.
    fn output_derivative(&mut self, vr: ValueReference, order: i32) -> Result<f64, ModelError> {
        let Some(output) = Output::of(vr) else {
            return Err(ModelError(format!(
                "value reference {vr} is not a Real output of this model"
            )));
        };
        let coil = self.coil()?;
        let (drive, i, v) = (self.drive(), self.state.i, self.velocity_ahead());
        let (di, d2i) = coil.current_derivatives(drive, i, v);
        let voltage = coil.voltage(drive, i, v);
        let dv = coil.voltage_slope(drive, i, v);
        let (first, second) = match output {
            Output::F => (coil.k_f * di, coil.k_f * d2i),
            Output::i => (di, d2i),
            Output::V => (dv * di, dv * d2i),
            Output::P => (
                dv * di * i + voltage * di,
                dv * d2i * i + 2.0 * dv * di * di + voltage * d2i,
            ),
        };
        let value = if order == 1 { first } else { second };
        if !value.is_finite() {
            return Err(ModelError(format!(
                "derivative {order} of an output overflows at i = {i:e} A, v = {v:e} m/s"
            )));
        }
        Ok(value)
    }

    fn enter_initialization(&mut self, _experiment: Experiment) -> Result<(), ModelError> {
        // The solution is exact: the experiment's tolerance has nothing to control.
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        let coil = Self::coil_of(&self.state.parameters)?;
        self.state.i = self.state.parameters.i0;
        self.coil = Some(coil);
        self.state.initialized = true;
        Ok(())
    }

    fn initialized(&self) -> bool {
        self.state.initialized
    }

    fn snapshot(&self) -> ActuatorState {
        self.state.clone()
    }

    fn restore(s: ActuatorState) -> Result<Self, ModelError> {
        Self::check_fields(&s.parameters)?;
        let numbers = [
            ("input V_cmd", s.inputs.V_cmd),
            ("input F_cmd", s.inputs.F_cmd),
            ("input v", s.inputs.v),
            ("i0", s.parameters.i0),
            ("current i", s.i),
            ("latched V_cmd", s.latched.map_or(0.0, |[v, _]| v)),
            ("latched F_cmd", s.latched.map_or(0.0, |[_, f]| f)),
            ("time", s.t),
        ];
        let velocities_finite = s
            .velocities
            .iter()
            .flatten()
            .all(|(t, v)| t.is_finite() && v.is_finite());
        if !velocities_finite || s.t < 0.0 {
            return Err(ModelError(
                "FMU state holds a non-finite velocity history or a negative time".into(),
            ));
        }
        if let Some((what, x)) = numbers.iter().find(|(_, x)| !x.is_finite()) {
            return Err(ModelError(format!("FMU state holds the {what} {x}")));
        }
        let coil = if s.initialized {
            Some(Self::coil_of(&s.parameters)?)
        } else {
            None
        };
        Ok(Actuator { state: s, coil })
    }

    // Model Exchange: the current is the one continuous state; the commands act at once (there
    // are no communication points for command_delay to count) and V_cmd, F_cmd and v are the
    // values the master set last.

    fn continuous_states(&self, x: &mut [f64]) {
        x[0] = self.state.i;
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), ModelError> {
        self.state.i = x[0];
        Ok(())
    }

    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), ModelError> {
        let coil = self.coil()?;
        let inputs = &self.state.inputs;
        let drive = self.drive_by([inputs.V_cmd, inputs.F_cmd]);
        let (i, v) = (self.state.i, inputs.v);
        let di = coil.slope(drive, i, v);
        if !di.is_finite() {
            return Err(ModelError(format!(
                "der(i) = (V - R_coil i - K_f v) / L_coil overflows at i = {i:e} A, v = {v:e} m/s"
            )));
        }
        dx[0] = di;
        Ok(())
    }

    /// The largest steady current the supply can drive, V_max / R_coil (1 A by default): the
    /// scale of i.
    fn nominals(&self, nominals: &mut [f64]) {
        let p = &self.state.parameters;
        let n = p.V_max / p.R_coil;
        nominals[0] = if n.is_finite() && n > 0.0 { n } else { 1.0 };
    }

    fn do_step(
        &mut self,
        since_start: f64,
        h: f64,
        _warnings: &mut Vec<String>,
    ) -> Result<(), StepError> {
        let Some(coil) = self.coil else {
            return Err(StepError::Error("the model is not initialized".into()));
        };
        let drive = self.drive();
        let v = self.state.inputs.v;
        let i = coil.advance(drive, self.state.i, v, h).map_err(|e| {
            StepError::Refused(format!("{e}: the coil's equation overflows with it"))
        })?;
        self.state.i = i;
        if self.state.parameters.command_delay == CommandDelay::OneStep {
            self.state.latched = Some([self.state.inputs.V_cmd, self.state.inputs.F_cmd]);
        }
        self.state.velocities = [self.state.velocities[1], Some((since_start, v))];
        self.state.t = since_start + h;
        self.state.inputs_set = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interface::vr;

    fn set_real(a: &mut Actuator, vr: ValueReference, x: f64) -> Result<(), ModelError> {
        fmi2_slave::set_variable(a, vr, |s| s.set_real(vr, x))
    }

    fn initialized(voltage: bool) -> Actuator {
        let mut a = Actuator::new();
        if voltage {
            fmi2_slave::set_variable(&mut a, vr::drive, |s| s.set_integer(vr::drive, 2)).unwrap();
        }
        a.enter_initialization(Experiment {
            tolerance: 1e-9,
            start_time: 0.0,
        })
        .unwrap();
        a.exit_initialization().unwrap();
        a
    }

    fn one_step(a: &mut Actuator) {
        fmi2_slave::set_variable(a, vr::command_delay, |s| {
            s.set_integer(vr::command_delay, 2)
        })
        .unwrap();
    }

    fn derivatives(a: &mut Actuator) -> [f64; 2] {
        [1, 2].map(|order| a.output_derivative(vr::F, order).unwrap())
    }

    #[test]
    fn with_one_step_a_command_drives_the_step_after_the_next() {
        let commands = [0.3, -0.7, 1.1, 0.2, 0.0, 0.9];
        let h = 2e-8;
        let mut delayed = initialized(true);
        one_step(&mut delayed);
        let mut direct = initialized(true);
        let mut w = Vec::new();
        for (k, &c) in commands.iter().enumerate() {
            set_real(&mut delayed, vr::V_cmd, c).unwrap();
            // the first command drives the first two steps, then each the one after its own
            set_real(&mut direct, vr::V_cmd, commands[k.saturating_sub(1)]).unwrap();
            let t = k as f64 * h;
            delayed.do_step(t, h, &mut w).unwrap();
            direct.do_step(t, h, &mut w).unwrap();
            assert_eq!(
                delayed.state.i.to_bits(),
                direct.state.i.to_bits(),
                "step {k}"
            );
        }
    }

    #[test]
    fn with_one_step_the_derivatives_at_a_point_are_those_of_the_coming_step() {
        // v rises on a straight line, so the extrapolation before it is set is exact
        let h = 2e-8;
        let mut a = initialized(true);
        one_step(&mut a);
        let mut w = Vec::new();
        for k in 0..6 {
            let t = k as f64 * h;
            let before = derivatives(&mut a);
            set_real(&mut a, vr::V_cmd, 0.5 + 0.1 * k as f64).unwrap();
            set_real(&mut a, vr::v, 2.0 + 3.0 * k as f64).unwrap();
            let after = derivatives(&mut a);
            if k >= 2 {
                for (b, x) in before.iter().zip(after) {
                    assert!(
                        (b - x).abs() <= 1e-12 * x.abs(),
                        "point {k}: {b:e} != {x:e}"
                    );
                }
            }
            a.do_step(t, h, &mut w).unwrap();
        }
        // immediate: the derivatives follow the command as it is set
        let mut b = initialized(true);
        let before = derivatives(&mut b);
        set_real(&mut b, vr::V_cmd, 1.0).unwrap();
        assert_ne!(before, derivatives(&mut b));
    }

    #[test]
    fn defaults_have_a_time_constant_of_1_us() {
        let a = Actuator::new();
        let p = &a.state.parameters;
        assert!((p.L_coil / p.R_coil - 1e-6).abs() < 1e-20);
        assert_eq!(p.drive, DriveParameter::CurrentAmplifier);
    }

    #[test]
    fn a_saved_state_continues_bit_for_bit() {
        let mut a = initialized(true);
        set_real(&mut a, vr::V_cmd, 1.0).unwrap();
        set_real(&mut a, vr::v, 3.0).unwrap();
        let mut w = Vec::new();
        for k in 0..10 {
            a.do_step(k as f64 * 2e-8, 2e-8, &mut w).unwrap();
        }
        let bytes =
            fmi2_slave::snapshot::frame(Actuator::MODEL_IDENTIFIER, Actuator::GUID, &a.snapshot());
        let saved =
            fmi2_slave::snapshot::unframe(Actuator::MODEL_IDENTIFIER, Actuator::GUID, &bytes);
        let mut copy = Actuator::restore(saved.unwrap()).unwrap();
        for k in 10..30 {
            a.do_step(k as f64 * 2e-8, 2e-8, &mut w).unwrap();
            copy.do_step(k as f64 * 2e-8, 2e-8, &mut w).unwrap();
        }
        assert_eq!(a.state.i.to_bits(), copy.state.i.to_bits());
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let mut a = Actuator::new();
        let e = set_real(&mut a, vr::R_coil, 0.0).unwrap_err();
        assert!(e.0.starts_with("R_coil = "), "{e:?}");
        let e = set_real(&mut a, vr::amplifier_bandwidth, -1.0).unwrap_err();
        assert!(e.0.starts_with("amplifier_bandwidth = "), "{e:?}");
        assert_eq!(a.state.parameters.R_coil, 10.0);
    }

    #[test]
    fn an_overflowing_command_is_refused_by_name() {
        let mut a = initialized(false);
        set_real(&mut a, vr::F_cmd, 1e308).unwrap();
        let e = a.do_step(0.0, 2e-8, &mut Vec::new()).unwrap_err();
        let StepError::Refused(m) = e else {
            panic!("{e:?}")
        };
        assert!(m.starts_with("F_cmd = "), "{m}");
        assert_eq!(a.state.i, 0.0);
    }
}
