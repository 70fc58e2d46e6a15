//! The mechanism's parameters — suspension, shuttle, slider–crank — as one value. Both FMUs carry
//! them (the controller holds its own copy of the plant model); their model descriptions name
//! the fields (`E` is [`e`](MechanismParameters::e), `L` is
//! [`l_beam`](MechanismParameters::l_beam)) and give the defaults.

use crate::physics::PhysicsError;
use crate::physics::slider_crank::SliderCrank;
use crate::physics::suspension::{StiffnessModel, Suspension};

/// The parameters as set, before they are checked as a whole.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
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
    /// Cantilevers in series between frame and shuttle.
    pub n_series: i32,
    /// Cantilever chains in parallel.
    pub n_parallel: i32,
    /// The load–deflection law of one cantilever.
    pub stiffness_model: StiffnessModel,
    /// Crank length [m].
    pub r: f64,
    /// Coupler length [m].
    pub l: f64,
    /// Crank angle at x = 0 [rad].
    pub theta0: f64,
}

impl MechanismParameters {
    /// The rules each parameter obeys whatever the others are: lengths, mass, modulus and
    /// moment positive, damping not negative, at least one cantilever each way, θ0 in [0, π].
    /// The error names the parameter as the model descriptions do.
    pub fn check(&self) -> Result<(), PhysicsError> {
        let positive = [
            ("m", self.m),
            ("E", self.e),
            ("I", self.i),
            ("L", self.l_beam),
            ("h", self.h),
            ("r", self.r),
            ("l", self.l),
        ];
        for (what, value) in positive {
            if value.is_nan() || value <= 0.0 {
                return Err(PhysicsError::Breaks {
                    what,
                    value,
                    rule: "> 0",
                    limit: 0.0,
                });
            }
        }
        if self.c.is_nan() || self.c < 0.0 {
            return Err(PhysicsError::Breaks {
                what: "c",
                value: self.c,
                rule: ">= 0",
                limit: 0.0,
            });
        }
        for (what, n) in [("n_series", self.n_series), ("n_parallel", self.n_parallel)] {
            if n < 1 {
                return Err(PhysicsError::Breaks {
                    what,
                    value: n as f64,
                    rule: ">= 1",
                    limit: 1.0,
                });
            }
        }
        if !(0.0..=std::f64::consts::PI).contains(&self.theta0) {
            return Err(PhysicsError::Breaks {
                what: "theta0",
                value: self.theta0,
                rule: "in [0, pi]",
                limit: std::f64::consts::PI,
            });
        }
        Ok(())
    }

    /// The suspension these parameters describe, checked as a whole.
    pub fn suspension(&self) -> Result<Suspension, PhysicsError> {
        Suspension::new(
            self.e,
            self.i,
            self.l_beam,
            self.h,
            self.n_series as u32,
            self.n_parallel as u32,
            self.stiffness_model,
        )
    }

    /// The slider–crank these parameters describe (needs r < l).
    pub fn crank(&self) -> Result<SliderCrank, PhysicsError> {
        SliderCrank::new(self.r, self.l, self.theta0)
    }
}
