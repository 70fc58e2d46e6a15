//! The one place the benchmarks name the model code: the plant and controller models and the
//! FMI layer's model interface, from the crate(s) that implement the FMUs (a dev-dependency of
//! this crate; the master itself links none of them). When the models move to crates of their
//! own, only these lines and `native/Cargo.toml`'s `[dev-dependencies]` change.

pub use compliant_fmu::controller::Controller;
pub use compliant_fmu::fmi2::variables::named;
pub use compliant_fmu::fmi2::{Experiment, Kind, Model, ModelError, StepError, Variable};
pub use compliant_fmu::plant::Plant;
/// The plant's value references by name (`plant_vr::F`, `plant_vr::stiffness_model`).
pub use compliant_fmu::plant::interface::vr as plant_vr;
