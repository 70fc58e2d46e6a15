//! The plant: the shuttle on the folded-beam suspension, m ẍ + c ẋ + k_NF(x) = F (the paper's
//! Eq. 18), integrated with the force held over each communication step (by the Taylor-series
//! method of [`crate::ode::taylor`]: one evaluation of k_NF and its derivatives per step), and the slider–crank
//! that turns the shuttle's travel x into the crank angle θ.

use crate::fmi2::bytes::{Reader, Writer};
use crate::fmi2::{Experiment, Model, ModelError, StepError, ValueReference, variables};
use crate::mechanism::MechanismParameters;
use crate::ode::taylor::Oscillator;
use crate::ode::{StopReason, TaylorOscillator, Tolerance, Work};
use crate::physics::slider_crank::SliderCrank;
use crate::physics::suspension::Suspension;
use crate::physics::{PhysicsError, SpringForce, SpringJet};
use nalgebra::Vector2;

/// The interface generated from `modelDescription/CompliantMechanism.xml`.
pub mod interface {
    use crate::fmi2::{Causality, Initial, Kind, Start, Variability, Variable};
    include!(concat!(env!("OUT_DIR"), "/CompliantMechanism.rs"));
}
use interface::vr;

/// The largest damping ratio ζ = c / (2 √(K m)) the plant takes (K the small-deflection
/// stiffness). The explicit Taylor steps cannot be much longer than the damping time m/c, so a
/// communication step costs a fraction of h c / m of them: at ζ = 1e4, about 100 for a 20 ns step. Far
/// beyond it (a unit slip: c in µN·s/m read as N·s/m, say) a step would spend its whole budget
/// of 10⁶ integration steps and still be discarded.
const MAX_DAMPING_RATIO: f64 = 1e4;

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
        let mechanism = Mechanism {
            suspension: p.suspension()?,
            crank: p.crank()?,
            m: p.m,
            c: p.c,
        };
        // Forces, stresses and their derivatives must stay finite over the model's whole range
        // (each parameter may be fine alone and their product still overflow).
        let edge = mechanism.suspension.x_limit();
        let finite = mechanism.suspension.stress(edge).is_ok_and(f64::is_finite)
            && mechanism
                .suspension
                .spring_jet(edge)
                .is_ok_and(|j| j.iter().all(|v| v.is_finite()))
            && (mechanism.suspension.linear_stiffness() / p.m).is_finite();
        if !finite {
            return Err(PhysicsError::Breaks {
                what: "E",
                value: p.e,
                rule: "k_NF, sigma and their derivatives finite over the model's range (E, I, L, h, m together)",
                limit: f64::MAX,
            });
        }
        let c_max =
            MAX_DAMPING_RATIO * 2.0 * (mechanism.suspension.linear_stiffness() * p.m).sqrt();
        if p.c > c_max {
            return Err(PhysicsError::Breaks {
                what: "c",
                value: p.c,
                rule: "damping ratio c / (2 sqrt(K m)) at most 1e4 (the integrator's steps shrink like m/c)",
                limit: c_max,
            });
        }
        Ok(mechanism)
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
        })
    }

    fn beyond_stroke(&self, x: f64) -> bool {
        let (x_min, x_max) = self.crank.x_range();
        x < x_min || x > x_max
    }

    /// The smallest |x| [m] at which |σ| reaches `sigma_ult` (∞ if it never does within the
    /// model's range): σ grows with |x|, so one comparison per step watches the stress.
    fn x_at_stress(&self, sigma_ult: f64) -> f64 {
        let stress = |x: f64| self.suspension.stress(x).map_or(f64::INFINITY, f64::abs);
        let (mut lo, mut hi) = (0.0, self.suspension.x_limit());
        if stress(hi) < sigma_ult {
            return f64::INFINITY;
        }
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if stress(mid) < sigma_ult {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }
}

/// Outputs derived from the state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Outputs {
    theta: f64,
    f_spring: f64,
    u_beam: f64,
    sigma: f64,
}

/// What initialization fixes.
#[derive(Debug, Clone, Copy)]
struct Running {
    mechanism: Mechanism,
    integrator: TaylorOscillator,
    /// |x| [m] beyond which σ exceeds sigma_ult.
    x_sigma: f64,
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
    running: Option<Running>,
    /// Outputs of the current state (None: to be computed when read).
    outputs: Option<Outputs>,
    /// Whether the stress is beyond sigma_ult / x beyond the stroke (one warning per excursion).
    overstressed: bool,
    beyond_stroke: bool,
    /// Work done by the integrator since instantiation.
    pub work: Work,
}

impl Plant {
    fn table_name(vr: ValueReference) -> &'static str {
        variables::find_indexed(interface::VARIABLES, interface::VR_INDEX, vr)
            .map_or("?", |v| v.name)
    }

    /// Integrator tolerances: relative, with an absolute floor far below any motion of
    /// interest (a cantilever deflection u = 1e-5, and the velocity of that motion at ω_n), so
    /// small vibrations get the requested accuracy too.
    fn integrator(tolerance: f64, mech: &Mechanism) -> TaylorOscillator {
        let omega = (mech.suspension.linear_stiffness() / mech.m).sqrt();
        let x_scale = 1e-5 * mech.suspension.n_series as f64 * mech.suspension.l;
        let v_scale = omega * x_scale;
        let tolerance = Tolerance {
            relative: tolerance,
            absolute: Vector2::new(tolerance * x_scale, tolerance * v_scale),
        };
        TaylorOscillator::new(tolerance, 0.02 * std::f64::consts::TAU / omega)
    }

    /// Fixes the mechanism from the parameters (initialization ends, or a state is loaded).
    fn start(&mut self) -> Result<Running, ModelError> {
        let mechanism = Mechanism::build(&self.parameters)?;
        Ok(Running {
            mechanism,
            integrator: Self::integrator(self.tolerance, &mechanism),
            x_sigma: mechanism.x_at_stress(self.sigma_ult),
        })
    }

    fn current_outputs(&mut self) -> Result<Outputs, ModelError> {
        if let Some(o) = self.outputs {
            return Ok(o);
        }
        let outputs = match &self.running {
            Some(run) => run.mechanism.outputs(&self.y)?,
            // In initialization mode the outputs follow the parameters as they are set.
            None => return Ok(Mechanism::build(&self.parameters)?.outputs(&self.y)?),
        };
        self.outputs = Some(outputs);
        Ok(outputs)
    }

    /// Watches the excursions that deserve a warning, once each (the stress beyond sigma_ult,
    /// x beyond the crank's stroke).
    fn watch(&mut self, t: f64, warnings: &mut Vec<String>) {
        let Some(run) = self.running.as_ref() else {
            return;
        };
        let x = self.y[0];
        let over = x.abs() >= run.x_sigma;
        if over && !self.overstressed {
            let sigma = run.mechanism.suspension.stress(x).unwrap_or(f64::NAN);
            warnings.push(format!(
                "sigma = {sigma:.4e} Pa exceeds sigma_ult = {:.4e} Pa at t = {t:e} s (x = {x:.4e} m)",
                self.sigma_ult
            ));
        }
        self.overstressed = over;
        let beyond = run.mechanism.beyond_stroke(x);
        if beyond && !self.beyond_stroke {
            warnings.push(format!(
                "x = {x:.4e} m is beyond the crank's stroke at t = {t:e} s: theta stays at its dead centre"
            ));
        }
        self.beyond_stroke = beyond;
    }
}

impl Model for Plant {
    crate::model_interface!(interface);

    fn new() -> Self {
        let table = interface::VARIABLES;
        let start = |name| variables::start_real(table, name);
        let (x0, v0) = (start("x0"), start("v0"));
        Plant {
            parameters: MechanismParameters::defaults(table),
            x0,
            v0,
            sigma_ult: start("sigma_ult"),
            f: start("F"),
            y: Vector2::new(x0, v0),
            tolerance: Self::DEFAULT_TOLERANCE,
            running: None,
            outputs: None,
            overstressed: false,
            beyond_stroke: false,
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
            vr::x => return Ok(self.y[0]),
            vr::v => return Ok(self.y[1]),
            vr::theta | vr::F_spring | vr::u_beam | vr::sigma => {
                let o = self.current_outputs()?;
                return Ok(match vr {
                    vr::theta => o.theta,
                    vr::F_spring => o.f_spring,
                    vr::u_beam => o.u_beam,
                    _ => o.sigma,
                });
            }
            vr::F => return Ok(self.f),
            vr::x0 => return Ok(self.x0),
            vr::v0 => return Ok(self.v0),
            vr::sigma_ult => return Ok(self.sigma_ult),
            _ => {}
        }
        self.parameters
            .get_real(Self::table_name(vr))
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
        let run = self.start()?;
        let y = Vector2::new(self.x0, self.v0);
        let outputs = run
            .mechanism
            .outputs(&y)
            .map_err(|e| ModelError(format!("initial state: {e}")))?;
        self.y = y;
        self.outputs = Some(outputs);
        self.running = Some(run);
        self.overstressed = y[0].abs() >= run.x_sigma;
        self.beyond_stroke = run.mechanism.beyond_stroke(y[0]);
        Ok(())
    }

    fn save(&self, w: &mut Writer) {
        self.parameters.save(w);
        for x in [
            self.x0,
            self.v0,
            self.sigma_ult,
            self.f,
            self.y[0],
            self.y[1],
            self.tolerance,
        ] {
            w.f64(x);
        }
        w.bool(self.overstressed);
        w.bool(self.beyond_stroke);
        w.opt_f64(self.running.map(|run| run.integrator.h_next));
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), ModelError> {
        self.parameters.load(r)?;
        for vr in [vr::x0, vr::v0, vr::sigma_ult, vr::F] {
            let x = r.finite(Self::table_name(vr))?;
            self.set_real(vr, x)?;
        }
        self.y = Vector2::new(r.finite("x")?, r.finite("v")?);
        let tolerance = r.finite("tolerance")?;
        if !(tolerance > 0.0 && tolerance < 1.0) {
            return Err(ModelError(format!(
                "FMU state holds the tolerance {tolerance}"
            )));
        }
        self.tolerance = tolerance;
        self.overstressed = r.bool("overstressed")?;
        self.beyond_stroke = r.bool("beyond_stroke")?;
        if let Some(h_next) = r.opt_f64("integrator step")? {
            if !(h_next.is_finite() && h_next >= 0.0) {
                return Err(ModelError(format!(
                    "FMU state holds the integrator step {h_next}"
                )));
            }
            let mut run = self.start()?;
            run.integrator.h_next = h_next;
            run.mechanism.outputs(&self.y)?;
            self.running = Some(run);
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, warnings: &mut Vec<String>) -> Result<(), StepError> {
        let Some(run) = self.running.as_mut() else {
            return Err(StepError::Error("the model is not initialized".into()));
        };
        let mech = &run.mechanism;
        let oscillator = Oscillator {
            m: mech.m,
            c: mech.c,
            f: self.f,
        };
        let jet = |x: f64| mech.suspension.spring_jet(x);
        let result = run
            .integrator
            .integrate(jet, &oscillator, t, self.y, t + h, &mut self.work);
        self.outputs = None;
        match result {
            Ok(y) => {
                self.y = y;
                self.watch(t + h, warnings);
                Ok(())
            }
            Err(stopped) => {
                self.y = stopped.y;
                self.watch(stopped.t, warnings);
                let message = match stopped.reason {
                    StopReason::Refused(e) => e.to_string(),
                    StopReason::TooManySteps(n) => {
                        format!("{n} integration steps did not reach the end of the step")
                    }
                };
                Err(StepError::Discard {
                    reached: stopped.t,
                    message,
                })
            }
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
    fn damping_is_taken_up_to_a_damping_ratio_of_1e4() {
        let start = |c: f64| {
            let mut p = Plant::new();
            p.set_real(vr::c, c).unwrap();
            p.enter_initialization(Experiment {
                tolerance: 1e-10,
                start_time: 0.0,
            })
            .unwrap();
            p.exit_initialization().map(|()| p)
        };
        let defaults = Plant::new().parameters;
        let k = defaults.suspension().unwrap().linear_stiffness();
        let c_max = 1e4 * 2.0 * (k * defaults.m).sqrt();
        // just below: a 20 ns step goes through, at the damped motion's pace
        let mut p = start(0.99 * c_max).expect("accepted");
        p.set_real(vr::F, 100e-6).unwrap();
        let mut w = Vec::new();
        for k in 0..50 {
            p.do_step(k as f64 * 2e-8, 2e-8, &mut w).unwrap();
        }
        assert!(p.work.accepted < 50 * 200, "{:?}", p.work); // about 100 per step
        // the creep under F: x ≈ F t / c
        let x = p.get_real(vr::x).unwrap();
        assert!(
            (x - 100e-6 * 1e-6 / (0.99 * c_max)).abs() < 1e-3 * x,
            "x = {x}"
        );
        // beyond: refused when initialization ends, naming c
        let e = start(1.01 * c_max).map(|_| ()).unwrap_err();
        assert!(
            e.0.starts_with("c = ") && e.0.contains("damping ratio"),
            "{e:?}"
        );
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

    #[test]
    fn a_saved_state_continues_bit_for_bit() {
        let mut p = initialized();
        p.set_real(vr::F, 300e-6).unwrap();
        let mut w = Vec::new();
        for k in 0..50 {
            p.do_step(k as f64 * 2e-8, 2e-8, &mut w).unwrap();
        }
        let bytes = crate::fmi2::bytes::frame(Plant::GUID, |out| p.save(out));
        let mut copy = Plant::new();
        let mut reader = crate::fmi2::bytes::unframe(Plant::GUID, &bytes).unwrap();
        copy.load(&mut reader).unwrap();
        reader.finished().unwrap();
        for k in 50..150 {
            let t = k as f64 * 2e-8;
            p.do_step(t, 2e-8, &mut w).unwrap();
            copy.do_step(t, 2e-8, &mut w).unwrap();
        }
        assert_eq!(p.y[0].to_bits(), copy.y[0].to_bits());
        assert_eq!(p.y[1].to_bits(), copy.y[1].to_bits());
        assert_eq!(
            p.get_real(vr::sigma).unwrap().to_bits(),
            copy.get_real(vr::sigma).unwrap().to_bits()
        );
    }

    #[test]
    fn the_stress_warning_comes_once_per_excursion() {
        let mut p = Plant::new();
        p.set_real(vr::c, 2e-5).unwrap(); // overdamped: one excursion
        p.enter_initialization(Experiment {
            tolerance: 1e-10,
            start_time: 0.0,
        })
        .unwrap();
        p.exit_initialization().unwrap();
        let x_sigma = p.running.unwrap().x_sigma;
        let sigma = |x: f64| p.running.unwrap().mechanism.suspension.stress(x).unwrap();
        assert!((sigma(x_sigma) - p.sigma_ult).abs() < 1e-6 * p.sigma_ult);
        let mut w = Vec::new();
        let beyond = 1.2
            * p.running
                .unwrap()
                .mechanism
                .suspension
                .spring_force(x_sigma)
                .unwrap();
        p.set_real(vr::F, beyond).unwrap();
        for k in 0..400 {
            p.do_step(k as f64 * 1e-7, 1e-7, &mut w).unwrap();
        }
        assert_eq!(
            w.iter().filter(|m| m.contains("sigma_ult")).count(),
            1,
            "{w:?}"
        );
    }
}
