//! Physics of the compliant folded-beam mechanism: the exact elastica of one cantilever, the
//! paper's rational fit of it, the folded-beam suspension built from cantilevers, and the
//! slider-crank that maps the shuttle's displacement to a crank angle. SI units throughout.

pub mod elastica; // exact inextensible elastica: direct solution + fast p(u), w(u) evaluator
pub mod fit; // paper's rational fit, Eq. 12
pub mod slider_crank; // x(θ), dx/dθ, d²x/dθ² and the inverse θ(x)
pub mod suspension; // k_NF(x), slope, u_beam, stress, StiffnessModel

/// Why a physics evaluation could not be done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhysicsError {
    /// `what` = `value` lies outside the model's valid range, whose bound is `limit`.
    OutOfRange {
        what: &'static str,
        value: f64,
        limit: f64,
    },
    /// `what` = `value` is not a finite number or not physically possible.
    Invalid { what: &'static str, value: f64 },
    /// `what` = `value` breaks the rule `rule`, whose bound is `limit` (e.g. Ki < Kp·Kd).
    Breaks {
        what: &'static str,
        value: f64,
        rule: &'static str,
        limit: f64,
    },
}

impl std::fmt::Display for PhysicsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            PhysicsError::OutOfRange { what, value, limit } => write!(
                f,
                "{what} = {value:e} is outside the model's valid range (bound {limit:e})"
            ),
            PhysicsError::Invalid { what, value } => {
                write!(f, "{what} = {value:e} is not a valid value")
            }
            PhysicsError::Breaks {
                what,
                value,
                rule,
                limit,
            } => {
                write!(
                    f,
                    "{what} = {value:e} breaks the rule {rule} (bound {limit:e})"
                )
            }
        }
    }
}

impl std::error::Error for PhysicsError {}

/// Anything that gives the restoring spring force of the suspension, k_NF(x) [N] at shuttle
/// displacement x [m].
pub trait SpringForce {
    /// Restoring force k_NF(x) [N] at shuttle displacement `x` [m].
    fn spring_force(&self, x: f64) -> Result<f64, PhysicsError>;
}

/// k_NF and its first four derivatives at x: [k, dk/dx, d²k/dx², d³k/dx³, d⁴k/dx⁴] in N, N/m, N/m², N/m³, N/m⁴.
pub trait SpringJet: SpringForce {
    /// `[k, dk/dx, d²k/dx², d³k/dx³, d⁴k/dx⁴]` [N, N/m, N/m², N/m³, N/m⁴] at shuttle
    /// displacement `x` [m], for a Taylor-series integrator. Refused exactly where
    /// [`SpringForce::spring_force`] refuses; `jet[0]` is bit-identical to `spring_force(x)`.
    fn spring_jet(&self, x: f64) -> Result<[f64; 5], PhysicsError>;
}
