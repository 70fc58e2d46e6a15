//! The controller: feedback linearization of the mechanism with PD(+I) tracking (the paper's
//! Eq. 27–33, [`crate::control::law`]) of a crank dwell profile ([`crate::control::profile`]) or
//! of an external shuttle reference. The force it outputs depends directly on the measured x and
//! v: a master sets them at t_k, reads F, hands it to the plant and steps both from t_k.

use crate::control::law::{Command, ExternalReference, Gains, Law, LawState, Limits};
use crate::control::profile::{Profile, Reference};
use crate::fmi2::bytes::{Reader, Writer};
use crate::fmi2::{Experiment, Model, ModelError, StepError, ValueReference, variables};
use crate::mechanism::MechanismParameters;
use crate::physics::slider_crank::SliderCrank;
use crate::physics::suspension::Suspension;

/// The interface generated from `modelDescription/FeedbackLinearizingController.xml`.
pub mod interface {
    use crate::fmi2::{Causality, Initial, Kind, Start, Variability, Variable};
    include!(concat!(
        env!("OUT_DIR"),
        "/FeedbackLinearizingController.rs"
    ));
}
use interface::vr;

/// Where the reference comes from (the `reference` Enumeration).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ReferenceSource {
    Profile = 1,
    External = 2,
}

/// Everything that is fixed once the parameters are: checked and built.
#[derive(Debug, Clone)]
struct Built {
    law: Law,
    spring: Suspension,
    crank: SliderCrank,
    profile: Option<Profile>,
}

/// The parameters as set.
#[derive(Debug, Clone)]
struct Parameters {
    mechanism: MechanismParameters,
    gains: Gains,
    limits: Limits,
    source: ReferenceSource,
    profile: String,
    compensation: bool,
    /// Step [s] the compensation assumes before the first `fmi2DoStep`.
    t_s: f64,
}

impl Parameters {
    fn build(&self) -> Result<Built, ModelError> {
        let mechanism = &self.mechanism;
        let law = Law::new(
            mechanism.m,
            mechanism.c,
            self.gains,
            self.limits,
            self.compensation,
        )?;
        let profile = match self.source {
            ReferenceSource::Profile => Some(
                Profile::parse(&self.profile, mechanism.theta0)
                    .map_err(|e| ModelError(format!("parameter 'profile': {e}")))?,
            ),
            ReferenceSource::External => None,
        };
        Ok(Built {
            law,
            spring: mechanism.suspension()?,
            crank: mechanism.crank()?,
            profile,
        })
    }
}

/// The inputs: measured state and the external reference.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Inputs {
    x: f64,
    v: f64,
    external: Reference,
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
    built: Option<Built>,
    inputs: Inputs,
    /// Time [s] of the current communication point.
    t: f64,
    /// Start time of the experiment [s]: the profile's t = 0.
    t_start: f64,
    /// Step [s] the next force is computed for.
    h_next: f64,
    /// Integral of the error, as of `t`.
    state: LawState,
    /// External-reference history up to the previous communication point.
    external: ExternalReference,
    /// Outputs for the current inputs (None: to be computed).
    outputs: Option<Outputs>,
    /// The last profile reference evaluated, (t [s], reference): a cache.
    reference_memo: (f64, Reference),
}

impl Controller {
    fn name(vr: ValueReference) -> &'static str {
        variables::find_indexed(interface::VARIABLES, interface::VR_INDEX, vr)
            .map_or("?", |v| v.name)
    }

    fn parameters_changed(&mut self) {
        self.built = None;
        self.outputs = None;
    }

    fn built(&mut self) -> Result<&Built, ModelError> {
        if self.built.is_none() {
            self.built = Some(self.parameters.build()?);
        }
        Ok(self.built.as_ref().expect("just built"))
    }

    /// Computes (or returns the cached) outputs for the current time and inputs.
    fn outputs(&mut self) -> Result<Outputs, ModelError> {
        if let Some(o) = self.outputs {
            return Ok(o);
        }
        let (t, h, inputs, state, t0) =
            (self.t, self.h_next, self.inputs, self.state, self.t_start);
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
                        let r = profile.reference(&built.crank, s - t0);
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
                let mut r = inputs.external;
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

    fn set_input(&mut self, vr: ValueReference, value: f64) -> bool {
        let slot = match vr {
            vr::x => &mut self.inputs.x,
            vr::v => &mut self.inputs.v,
            vr::x_ref_in => &mut self.inputs.external.x,
            vr::v_ref_in => &mut self.inputs.external.v,
            vr::a_ref_in => &mut self.inputs.external.a,
            _ => return false,
        };
        // Bitwise, so that -0.0 replaces 0.0 and a saved state restores exactly.
        if slot.to_bits() != value.to_bits() {
            *slot = value;
            self.outputs = None;
        }
        true
    }
}

impl Model for Controller {
    crate::model_interface!(interface);

    fn new() -> Self {
        use crate::fmi2::Start;
        let table = interface::VARIABLES;
        let real = |name| variables::start_real(table, name);
        let source = match variables::start_of(table, "reference") {
            Start::Integer(2) => ReferenceSource::External,
            _ => ReferenceSource::Profile,
        };
        let profile = match variables::start_of(table, "profile") {
            Start::String(s) => s.to_string(),
            other => panic!("start of 'profile' is {other:?}"),
        };
        let compensation = matches!(
            variables::start_of(table, "sampled_data_compensation"),
            Start::Boolean(true)
        );
        let t_s = real("T_s");
        let external = Reference {
            x: real("x_ref_in"),
            v: real("v_ref_in"),
            a: real("a_ref_in"),
            theta: 0.0,
        };
        Controller {
            parameters: Parameters {
                mechanism: MechanismParameters::defaults(table),
                gains: Gains {
                    kp: real("Kp"),
                    kd: real("Kd"),
                    ki: real("Ki"),
                },
                limits: Limits {
                    f_min: real("F_min"),
                    f_max: real("F_max"),
                },
                source,
                profile,
                compensation,
                t_s,
            },
            built: None,
            inputs: Inputs {
                x: real("x"),
                v: real("v"),
                external,
            },
            t: 0.0,
            t_start: 0.0,
            h_next: t_s,
            state: LawState::default(),
            external: ExternalReference::default(),
            outputs: None,
            reference_memo: (f64::NAN, Reference::default()),
        }
    }

    fn set_real(&mut self, vr: ValueReference, value: f64) -> Result<(), ModelError> {
        if self.set_input(vr, value) {
            return Ok(());
        }
        let p = &mut self.parameters;
        match vr {
            vr::Kp => p.gains.kp = value,
            vr::Kd => p.gains.kd = value,
            vr::Ki => p.gains.ki = value,
            vr::F_min => p.limits.f_min = value,
            vr::F_max => p.limits.f_max = value,
            vr::T_s if value <= 0.0 => return Err(ModelError("T_s must be > 0".into())),
            vr::T_s => {
                p.t_s = value;
                self.h_next = value;
            }
            _ => {
                p.mechanism
                    .set_real(Self::name(vr), value)
                    .unwrap_or_else(|| {
                        Err(ModelError(format!("value reference {vr} is not settable")))
                    })?;
            }
        }
        self.parameters_changed();
        Ok(())
    }

    fn get_real(&mut self, vr: ValueReference) -> Result<f64, ModelError> {
        if matches!(
            vr,
            vr::F
                | vr::x_ref
                | vr::v_ref
                | vr::a_ref
                | vr::theta_ref
                | vr::theta
                | vr::e_x
                | vr::e_theta
        ) {
            let o = self.outputs()?;
            let c = &o.command;
            return Ok(match vr {
                vr::F => c.f,
                vr::x_ref => c.reference.x,
                vr::v_ref => c.reference.v,
                vr::a_ref => c.reference.a,
                vr::theta_ref => c.reference.theta,
                vr::theta => o.theta,
                vr::e_x => c.e_x,
                _ => c.reference.theta - o.theta,
            });
        }
        let p = &self.parameters;
        let inputs = self.inputs;
        match vr {
            vr::x => Some(inputs.x),
            vr::v => Some(inputs.v),
            vr::x_ref_in => Some(inputs.external.x),
            vr::v_ref_in => Some(inputs.external.v),
            vr::a_ref_in => Some(inputs.external.a),
            vr::Kp => Some(p.gains.kp),
            vr::Kd => Some(p.gains.kd),
            vr::Ki => Some(p.gains.ki),
            vr::F_min => Some(p.limits.f_min),
            vr::F_max => Some(p.limits.f_max),
            vr::T_s => Some(p.t_s),
            _ => p.mechanism.get_real(Self::name(vr)),
        }
        .ok_or_else(|| ModelError(format!("value reference {vr} is not a Real of this model")))
    }

    fn set_integer(&mut self, vr: ValueReference, value: i32) -> Result<(), ModelError> {
        if vr == vr::reference {
            self.parameters.source = match value {
                1 => ReferenceSource::Profile,
                2 => ReferenceSource::External,
                _ => {
                    return Err(ModelError(
                        "reference must be 1 (profile) or 2 (external)".into(),
                    ));
                }
            };
        } else {
            self.parameters
                .mechanism
                .set_integer(Self::name(vr), value)
                .unwrap_or_else(|| {
                    Err(ModelError(format!("value reference {vr} is not settable")))
                })?;
        }
        self.parameters_changed();
        Ok(())
    }

    fn get_integer(&mut self, vr: ValueReference) -> Result<i32, ModelError> {
        if vr == vr::reference {
            return Ok(self.parameters.source as i32);
        }
        self.parameters
            .mechanism
            .get_integer(Self::name(vr))
            .ok_or_else(|| {
                ModelError(format!(
                    "value reference {vr} is not an Integer of this model"
                ))
            })
    }

    fn set_boolean(&mut self, vr: ValueReference, value: bool) -> Result<(), ModelError> {
        if vr != vr::sampled_data_compensation {
            return Err(ModelError(format!("value reference {vr} is not settable")));
        }
        self.parameters.compensation = value;
        self.parameters_changed();
        Ok(())
    }

    fn get_boolean(&mut self, vr: ValueReference) -> Result<bool, ModelError> {
        if vr != vr::sampled_data_compensation {
            return Err(ModelError(format!(
                "value reference {vr} is not a Boolean of this model"
            )));
        }
        Ok(self.parameters.compensation)
    }

    fn set_string(&mut self, vr: ValueReference, value: &str) -> Result<(), ModelError> {
        if vr != vr::profile {
            return Err(ModelError(format!("value reference {vr} is not settable")));
        }
        // Refuse a malformed profile at once (it keeps its previous text); whether its angles
        // fit the crank is checked again when initialization ends.
        Profile::parse(value, self.parameters.mechanism.theta0)
            .map_err(|e| ModelError(e.to_string()))?;
        self.parameters.profile = value.to_string();
        self.parameters_changed();
        Ok(())
    }

    fn get_string(&mut self, vr: ValueReference) -> Result<String, ModelError> {
        if vr != vr::profile {
            return Err(ModelError(format!(
                "value reference {vr} is not a String of this model"
            )));
        }
        Ok(self.parameters.profile.clone())
    }

    fn enter_initialization(&mut self, experiment: Experiment) -> Result<(), ModelError> {
        self.t = experiment.start_time;
        self.t_start = experiment.start_time;
        self.outputs = None;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        self.built = Some(self.parameters.build()?);
        self.outputs = None;
        self.outputs().map(|_| ())
    }

    fn save(&self, w: &mut Writer) {
        let p = &self.parameters;
        p.mechanism.save(w);
        for x in [
            p.gains.kp,
            p.gains.kd,
            p.gains.ki,
            p.limits.f_min,
            p.limits.f_max,
            p.t_s,
        ] {
            w.f64(x);
        }
        w.i32(p.source as i32);
        w.str(&p.profile);
        w.bool(p.compensation);
        let i = &self.inputs;
        for x in [
            i.x,
            i.v,
            i.external.x,
            i.external.v,
            i.external.a,
            self.t,
            self.t_start,
            self.h_next,
            self.state.integral,
        ] {
            w.f64(x);
        }
        let (t_ext, r, [d0, d1, d2], jerk) = self.external.parts();
        w.opt_f64(t_ext);
        for x in [r.x, r.v, r.a, r.theta, d0, d1, d2, jerk] {
            w.f64(x);
        }
        w.bool(self.built.is_some());
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), ModelError> {
        self.parameters.mechanism.load(r)?;
        // Through the setters, so every value is checked as when a master sets it.
        for vr in [vr::Kp, vr::Kd, vr::Ki, vr::F_min, vr::F_max, vr::T_s] {
            let x = r.finite(Self::name(vr))?;
            self.set_real(vr, x)?;
        }
        let source = r.i32("reference")?;
        self.set_integer(vr::reference, source)?;
        // As saved: a profile is checked against the crank as a whole when initialization ends
        // (below, for a state saved after it), not against the θ0 it was first set with.
        self.parameters.profile = r.str("profile")?.to_string();
        let compensation = r.bool("sampled_data_compensation")?;
        self.set_boolean(vr::sampled_data_compensation, compensation)?;
        for vr in [vr::x, vr::v, vr::x_ref_in, vr::v_ref_in, vr::a_ref_in] {
            let x = r.finite(Self::name(vr))?;
            self.set_real(vr, x)?;
        }
        self.t = r.finite("time")?;
        self.t_start = r.finite("start time")?;
        self.h_next = r.finite("next step")?;
        self.state.integral = r.finite("error integral")?;
        let t_ext = r.opt_f64("external reference time")?;
        let mut sample = [0.0; 8];
        let names = [
            "x_ref",
            "v_ref",
            "a_ref",
            "theta_ref",
            "jerk difference",
            "jerk difference",
            "jerk difference",
            "jerk",
        ];
        for (slot, what) in sample.iter_mut().zip(names) {
            *slot = r.finite(what)?;
        }
        let [x, v, a, theta, d0, d1, d2, jerk] = sample;
        let reference = Reference { x, v, a, theta };
        self.external = ExternalReference::from_parts(t_ext, reference, [d0, d1, d2], jerk);
        if r.bool("initialized")? {
            self.built = Some(self.parameters.build()?);
        }
        self.outputs = None;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _warnings: &mut Vec<String>) -> Result<(), StepError> {
        let outputs = self.outputs().map_err(|e| StepError::Refused(e.0))?;
        let built = self
            .built
            .as_ref()
            .ok_or_else(|| StepError::Error("not initialized".into()))?;
        let mut state = self.state;
        built
            .law
            .advance(&mut state, &outputs.command, h)
            .map_err(|e| StepError::Error(e.to_string()))?;
        self.state = state;
        self.external = outputs.external;
        self.t = t + h;
        self.h_next = h;
        self.outputs = None;
        Ok(())
    }
}
