//! The plant: the shuttle on the folded-beam suspension, m ẍ + c ẋ + k_NF(x) = F (the paper's
//! Eq. 18), integrated with the force held over each communication step, and the slider–crank
//! that turns the shuttle's travel x into the crank angle θ.

use crate::fmi2::{Experiment, Model, ModelError, StepError, ValueReference, Variable, variables};
use crate::mechanism::MechanismParameters;
use crate::ode::{DormandPrince, StopReason, Tolerance, Work};
use crate::physics::slider_crank::SliderCrank;
use crate::physics::suspension::Suspension;
use crate::physics::{PhysicsError, SpringForce};
use nalgebra::Vector2;

/// The interface generated from `modelDescription/CompliantMechanism.xml`.
pub mod interface {
    use crate::fmi2::{Causality, Initial, Kind, Start, Variability, Variable};
    include!(concat!(env!("OUT_DIR"), "/CompliantMechanism.rs"));
}
use interface::vr;

/// The checked mechanism, fixed once initialization ends.
#[derive(Debug, Clone, Copy)]
struct Mechanism {
    suspension: Suspension,
    crank: SliderCrank,
    m: f64,
    c: f64,
}

impl Mechanism {
    fn build(p: &MechanismParameters) -> Result<Self, PhysicsError> {
        Ok(Mechanism {
            suspension: p.suspension()?,
            crank: p.crank()?,
            m: p.m,
            c: p.c,
        })
    }

    /// (ẋ, v̇) with the force `f` [N] held.
    fn rate(&self, f: f64, y: &Vector2<f64>) -> Result<Vector2<f64>, PhysicsError> {
        let spring = self.suspension.spring_force(y[0])?;
        Ok(Vector2::new(y[1], (f - self.c * y[1] - spring) / self.m))
    }

    fn outputs(&self, y: &Vector2<f64>) -> Result<Outputs, PhysicsError> {
        let x = y[0];
        let (x_min, x_max) = self.crank.x_range();
        Ok(Outputs {
            // Beyond its stroke the massless crank stays at the dead centre it reached.
            theta: self.crank.theta_of_x(x.clamp(x_min, x_max))?,
            f_spring: self.suspension.spring_force(x)?,
            u_beam: self.suspension.u_beam(x),
            sigma: self.suspension.stress(x)?,
            beyond_stroke: x < x_min || x > x_max,
        })
    }
}

/// Outputs derived from the state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Outputs {
    theta: f64,
    f_spring: f64,
    u_beam: f64,
    sigma: f64,
    beyond_stroke: bool,
}

/// The CompliantMechanism model.
#[derive(Debug, Clone)]
pub struct Plant {
    parameters: MechanismParameters,
    /// Initial displacement [m] and velocity [m/s].
    x0: f64,
    v0: f64,
    /// Ultimate tensile strength [Pa]: a warning beyond it.
    sigma_ult: f64,
    /// Actuator force [N], held over a step.
    f: f64,
    /// State (x [m], v [m/s]).
    y: Vector2<f64>,
    tolerance: f64,
    /// Set when initialization ends.
    mechanism: Option<Mechanism>,
    integrator: Option<DormandPrince<2>>,
    outputs: Outputs,
    /// Whether the stress is beyond sigma_ult (one warning per excursion).
    overstressed: bool,
    /// Work done by the integrator since instantiation.
    pub work: Work,
}

impl Plant {
    fn table_name(vr: ValueReference) -> &'static str {
        variables::find(interface::VARIABLES, vr).map_or("?", |v| v.name)
    }

    /// Integrator tolerances on the scale of the mechanism: |x| ~ a tenth of the beams' length.
    fn integrator(&self, mech: &Mechanism) -> DormandPrince<2> {
        let omega = (mech.suspension.linear_stiffness() / mech.m).sqrt();
        let x_scale = 0.1 * mech.suspension.n_series as f64 * mech.suspension.l;
        let v_scale = omega * x_scale;
        let tolerance = Tolerance {
            relative: self.tolerance,
            absolute: Vector2::new(self.tolerance * x_scale, self.tolerance * v_scale),
        };
        DormandPrince::new(tolerance, 0.02 * std::f64::consts::TAU / omega)
    }

    fn real_output(&self, vr: ValueReference, outputs: &Outputs) -> Option<f64> {
        Some(match vr {
            vr::x => self.y[0],
            vr::v => self.y[1],
            vr::theta => outputs.theta,
            vr::F_spring => outputs.f_spring,
            vr::u_beam => outputs.u_beam,
            vr::sigma => outputs.sigma,
            _ => return None,
        })
    }

    fn stress_check(&mut self, warnings: &mut Vec<String>, t: f64) {
        let over = self.outputs.sigma.abs() > self.sigma_ult;
        if over && !self.overstressed {
            warnings.push(format!(
                "sigma = {:.4e} Pa exceeds sigma_ult = {:.4e} Pa at t = {t:e} s (x = {:.4e} m)",
                self.outputs.sigma, self.sigma_ult, self.y[0]
            ));
        }
        self.overstressed = over;
    }
}

impl Model for Plant {
    const MODEL_IDENTIFIER: &'static str = interface::MODEL_IDENTIFIER;
    const GUID: &'static str = interface::GUID;
    const VARIABLES: &'static [Variable] = interface::VARIABLES;
    const LOG_CATEGORIES: &'static [&'static str] = interface::LOG_CATEGORIES;
    const DEFAULT_TOLERANCE: f64 = interface::DEFAULT_TOLERANCE;

    fn new() -> Self {
        let table = interface::VARIABLES;
        let start = |name| match variables::start_of(table, name) {
            crate::fmi2::Start::Real(x) => x,
            other => panic!("start of '{name}' is {other:?}"),
        };
        let (x0, v0) = (start("x0"), start("v0"));
        Plant {
            parameters: MechanismParameters::defaults(table),
            x0,
            v0,
            sigma_ult: start("sigma_ult"),
            f: start("F"),
            y: Vector2::new(x0, v0),
            tolerance: Self::DEFAULT_TOLERANCE,
            mechanism: None,
            integrator: None,
            outputs: Outputs::default(),
            overstressed: false,
            work: Work::default(),
        }
    }

    fn set_real(&mut self, vr: ValueReference, value: f64) -> Result<(), ModelError> {
        match vr {
            vr::F => self.f = value,
            vr::x0 => {
                self.x0 = value;
                self.y[0] = value;
            }
            vr::v0 => {
                self.v0 = value;
                self.y[1] = value;
            }
            vr::sigma_ult if value <= 0.0 => {
                return Err(ModelError("sigma_ult must be > 0".into()));
            }
            vr::sigma_ult => self.sigma_ult = value,
            _ => {
                return self
                    .parameters
                    .set_real(Self::table_name(vr), value)
                    .unwrap_or_else(|| {
                        Err(ModelError(format!("value reference {vr} is not settable")))
                    });
            }
        }
        Ok(())
    }

    fn get_real(&mut self, vr: ValueReference) -> Result<f64, ModelError> {
        match vr {
            vr::F => return Ok(self.f),
            vr::x0 => return Ok(self.x0),
            vr::v0 => return Ok(self.v0),
            vr::sigma_ult => return Ok(self.sigma_ult),
            _ => {}
        }
        if let Some(p) = self.parameters.get_real(Self::table_name(vr)) {
            return Ok(p);
        }
        let outputs = match &self.mechanism {
            Some(_) => self.outputs,
            // In initialization mode the outputs follow the parameters as they are set.
            None => Mechanism::build(&self.parameters)?.outputs(&self.y)?,
        };
        self.real_output(vr, &outputs)
            .ok_or_else(|| ModelError(format!("value reference {vr} is not a Real of this model")))
    }

    fn set_integer(&mut self, vr: ValueReference, value: i32) -> Result<(), ModelError> {
        self.parameters
            .set_integer(Self::table_name(vr), value)
            .unwrap_or_else(|| Err(ModelError(format!("value reference {vr} is not settable"))))
    }

    fn get_integer(&mut self, vr: ValueReference) -> Result<i32, ModelError> {
        self.parameters
            .get_integer(Self::table_name(vr))
            .ok_or_else(|| {
                ModelError(format!(
                    "value reference {vr} is not an Integer of this model"
                ))
            })
    }

    fn enter_initialization(&mut self, experiment: Experiment) -> Result<(), ModelError> {
        self.tolerance = experiment.tolerance;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        let mech = Mechanism::build(&self.parameters)?;
        let y = Vector2::new(self.x0, self.v0);
        let outputs = mech
            .outputs(&y)
            .map_err(|e| ModelError(format!("initial state: {e}")))?;
        self.integrator = Some(self.integrator(&mech));
        self.mechanism = Some(mech);
        self.y = y;
        self.outputs = outputs;
        self.overstressed = false;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, warnings: &mut Vec<String>) -> Result<(), StepError> {
        let (Some(mech), Some(integrator)) = (self.mechanism, self.integrator.as_mut()) else {
            return Err(StepError::Error("the model is not initialized".into()));
        };
        let f = self.f;
        let rate = |_t: f64, y: &Vector2<f64>| mech.rate(f, y);
        let result = integrator.integrate(rate, t, self.y, t + h, &mut self.work);
        let (y, failure) = match result {
            Ok(y) => (y, None),
            Err(stopped) => {
                let why = match stopped.reason {
                    StopReason::Refused(e) => e.to_string(),
                    StopReason::TooManySteps(n) => {
                        format!("{n} integration steps did not reach the end of the step")
                    }
                };
                (stopped.y, Some((stopped.t, why)))
            }
        };
        let outputs = mech
            .outputs(&y)
            .map_err(|e| StepError::Error(e.to_string()))?;
        let was_beyond = self.outputs.beyond_stroke;
        self.y = y;
        self.outputs = outputs;
        let t_end = failure.as_ref().map_or(t + h, |(t_stop, _)| *t_stop);
        if outputs.beyond_stroke && !was_beyond {
            warnings.push(format!(
                "x = {:.4e} m is beyond the crank's stroke at t = {t_end:e} s: theta stays at its dead centre",
                y[0]
            ));
        }
        self.stress_check(warnings, t_end);
        match failure {
            None => Ok(()),
            Some((reached, message)) => Err(StepError::Discard { reached, message }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn initialized() -> Plant {
        let mut p = Plant::new();
        p.enter_initialization(Experiment {
            tolerance: 1e-10,
            start_time: 0.0,
        })
        .unwrap();
        p.exit_initialization().unwrap();
        p
    }

    #[test]
    fn defaults_come_from_the_model_description() {
        let p = Plant::new();
        assert_eq!(p.parameters.m, 4.025e-12);
        assert_eq!(p.parameters.n_series, 4);
        assert_eq!(p.sigma_ult, 9.3e8);
    }

    #[test]
    fn constant_force_settles_at_the_static_deflection() {
        let mut p = Plant::new();
        p.set_real(vr::c, 2e-5).unwrap(); // heavily damped
        p.enter_initialization(Experiment {
            tolerance: 1e-10,
            start_time: 0.0,
        })
        .unwrap();
        p.exit_initialization().unwrap();
        let force = 116.61e-6; // physics.md §3: holds 37.72 µm on the exact elastica
        p.set_real(vr::F, force).unwrap();
        let mut w = Vec::new();
        for k in 0..2000 {
            p.do_step(k as f64 * 1e-6, 1e-6, &mut w).unwrap();
        }
        let x = p.get_real(vr::x).unwrap();
        assert!((x - 37.72e-6).abs() < 0.01e-6, "x = {x}");
    }

    #[test]
    fn running_past_the_range_is_discarded_with_a_finite_state() {
        let mut p = initialized();
        p.set_real(vr::F, 1.0).unwrap(); // far beyond any deflection the beams can take
        let mut w = Vec::new();
        let mut t = 0.0;
        let outcome = loop {
            match p.do_step(t, 1e-6, &mut w) {
                Ok(()) => t += 1e-6,
                Err(e) => break e,
            }
            assert!(t < 1e-3, "never left the range");
        };
        let StepError::Discard { reached, .. } = outcome else {
            panic!("{outcome:?}")
        };
        assert!(reached > t && reached < t + 1e-6);
        assert!(p.y.iter().all(|v| v.is_finite()));
    }
}
