//! The mechanism's parameters — suspension, shuttle, slider–crank — under the names of the model
//! descriptions. Both FMUs carry them (the controller holds its own copy of the plant model), so
//! they are set by variable name and their defaults are read from the model description.

use crate::fmi2::bytes::{Reader, Writer};
use crate::fmi2::variables::{start_integer as integer, start_real as real};
use crate::fmi2::{ModelError, Variable};
use crate::physics::PhysicsError;
use crate::physics::slider_crank::SliderCrank;
use crate::physics::suspension::{StiffnessModel, Suspension};

/// The parameters as set, before they are checked as a whole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanismParameters {
    /// Shuttle mass [kg].
    pub m: f64,
    /// Viscous damping [N·s/m].
    pub c: f64,
    /// Young's modulus [Pa].
    pub e: f64,
    /// Second moment of area of one beam [m⁴].
    pub i: f64,
    /// Length of one cantilever [m].
    pub l_beam: f64,
    /// In-plane beam thickness [m].
    pub h: f64,
    pub n_series: i32,
    pub n_parallel: i32,
    /// 1 exact, 2 rational fit, 3 linear.
    pub stiffness_model: i32,
    /// Crank length [m].
    pub r: f64,
    /// Coupler length [m].
    pub l: f64,
    /// Crank angle at x = 0 [rad].
    pub theta0: f64,
}

/// The Real parameters, in the order an FMU state holds them.
const REALS: [&str; 9] = ["m", "c", "E", "I", "L", "h", "r", "l", "theta0"];
/// The Integer parameters, in the order an FMU state holds them.
const INTEGERS: [&str; 3] = ["n_series", "n_parallel", "stiffness_model"];

impl MechanismParameters {
    /// The start values of a model description that declares the mechanism's parameters.
    pub fn defaults(table: &'static [Variable]) -> Self {
        MechanismParameters {
            m: real(table, "m"),
            c: real(table, "c"),
            e: real(table, "E"),
            i: real(table, "I"),
            l_beam: real(table, "L"),
            h: real(table, "h"),
            n_series: integer(table, "n_series"),
            n_parallel: integer(table, "n_parallel"),
            stiffness_model: integer(table, "stiffness_model"),
            r: real(table, "r"),
            l: real(table, "l"),
            theta0: real(table, "theta0"),
        }
    }

    /// Sets the Real parameter `name`; `None` if it is not one of these. Values that cannot be
    /// right whatever the others are (a mass ≤ 0, say) are refused here, at once.
    pub fn set_real(&mut self, name: &str, value: f64) -> Option<Result<(), ModelError>> {
        let positive = |what: &str| -> Result<(), ModelError> {
            if value > 0.0 {
                Ok(())
            } else {
                Err(ModelError(format!("{what} must be > 0")))
            }
        };
        let (slot, check) = match name {
            "m" => (&mut self.m, positive("the mass m")),
            "c" => (
                &mut self.c,
                if value >= 0.0 {
                    Ok(())
                } else {
                    Err(ModelError("the damping c must be >= 0".into()))
                },
            ),
            "E" => (&mut self.e, positive("Young's modulus E")),
            "I" => (&mut self.i, positive("the second moment of area I")),
            "L" => (&mut self.l_beam, positive("the cantilever length L")),
            "h" => (&mut self.h, positive("the beam thickness h")),
            "r" => (&mut self.r, positive("the crank length r")),
            "l" => (&mut self.l, positive("the coupler length l")),
            "theta0" => (
                &mut self.theta0,
                if (0.0..=std::f64::consts::PI).contains(&value) {
                    Ok(())
                } else {
                    Err(ModelError("theta0 must lie in [0, pi]".into()))
                },
            ),
            _ => return None,
        };
        Some(check.map(|()| *slot = value))
    }

    /// Sets the Integer (or Enumeration) parameter `name`; `None` if it is not one of these.
    pub fn set_integer(&mut self, name: &str, value: i32) -> Option<Result<(), ModelError>> {
        let (slot, check) = match name {
            "n_series" | "n_parallel" => (
                if name == "n_series" {
                    &mut self.n_series
                } else {
                    &mut self.n_parallel
                },
                if value >= 1 {
                    Ok(())
                } else {
                    Err(ModelError(format!("{name} must be >= 1")))
                },
            ),
            "stiffness_model" => (
                &mut self.stiffness_model,
                match StiffnessModel::from_i32(value) {
                    Ok(_) => Ok(()),
                    Err(_) => Err(ModelError(
                        "stiffness_model must be 1 (exact), 2 (rational_fit) or 3 (linear)".into(),
                    )),
                },
            ),
            _ => return None,
        };
        Some(check.map(|()| *slot = value))
    }

    pub fn get_real(&self, name: &str) -> Option<f64> {
        Some(match name {
            "m" => self.m,
            "c" => self.c,
            "E" => self.e,
            "I" => self.i,
            "L" => self.l_beam,
            "h" => self.h,
            "r" => self.r,
            "l" => self.l,
            "theta0" => self.theta0,
            _ => return None,
        })
    }

    pub fn get_integer(&self, name: &str) -> Option<i32> {
        Some(match name {
            "n_series" => self.n_series,
            "n_parallel" => self.n_parallel,
            "stiffness_model" => self.stiffness_model,
            _ => return None,
        })
    }

    /// Appends the parameters to an FMU state.
    pub fn save(&self, w: &mut Writer) {
        for name in REALS {
            w.f64(self.get_real(name).unwrap_or(f64::NAN));
        }
        for name in INTEGERS {
            w.i32(self.get_integer(name).unwrap_or(0));
        }
    }

    /// Reads parameters saved by [`save`](Self::save) over `self`, each checked as when set.
    pub fn load(&mut self, r: &mut Reader) -> Result<(), ModelError> {
        for name in REALS {
            let x = r.finite(name)?;
            self.set_real(name, x).unwrap_or(Ok(()))?;
        }
        for name in INTEGERS {
            let n = r.i32(name)?;
            self.set_integer(name, n).unwrap_or(Ok(()))?;
        }
        Ok(())
    }

    /// The suspension these parameters describe, checked as a whole.
    pub fn suspension(&self) -> Result<Suspension, PhysicsError> {
        let model = StiffnessModel::from_i32(self.stiffness_model)?;
        Suspension::new(
            self.e,
            self.i,
            self.l_beam,
            self.h,
            self.n_series as u32,
            self.n_parallel as u32,
            model,
        )
    }

    /// The slider–crank these parameters describe (needs r < l).
    pub fn crank(&self) -> Result<SliderCrank, PhysicsError> {
        SliderCrank::new(self.r, self.l, self.theta0)
    }
}
