//! The one place the benchmarks name the model code: the plant and controller models and the
//! FMI layer's model interface, from the FMU crates (dev-dependencies of this crate; the master
//! itself links none of them).

pub use compliant_mechanism::Plant;
/// The plant's value references by name (`plant_vr::F`, `plant_vr::stiffness_model`).
pub use compliant_mechanism::interface::vr as plant_vr;
pub use feedback_linearizing_controller::Controller;
pub use fmi2_slave::variables::named;
pub use fmi2_slave::{Experiment, Kind, Model, ModelError, StepError, Variable};
use fmi2_slave::{ValueReference, set_variable, stored_variable};

/// A model's variables by value reference, as the FMI layer sets and reads them, without the
/// layer around it.
pub trait ByReference: Model {
    fn set_real(&mut self, vr: ValueReference, x: f64) -> Result<(), ModelError> {
        set_variable(self, vr, |s| s.set_real(vr, x))
    }
    fn set_integer(&mut self, vr: ValueReference, x: i32) -> Result<(), ModelError> {
        set_variable(self, vr, |s| s.set_integer(vr, x))
    }
    fn set_boolean(&mut self, vr: ValueReference, x: bool) -> Result<(), ModelError> {
        set_variable(self, vr, |s| s.set_boolean(vr, x))
    }
    fn set_string(&mut self, vr: ValueReference, x: &str) -> Result<(), ModelError> {
        set_variable(self, vr, |s| s.set_string(vr, x))
    }
    fn get_real(&mut self, vr: ValueReference) -> Result<f64, ModelError> {
        match stored_variable(self, |s| s.get_real(vr)) {
            Some(x) => Ok(x),
            None => self.get_real_output(vr),
        }
    }
}

impl<M: Model> ByReference for M {}
