//! The CompliantMechanism FMU: the plant model ([`Plant`]) on the shared FMI 2.0 layer. Its
//! interface is generated from `modelDescription/CompliantMechanism.xml`; `build_fmu.sh` builds
//! the FMU binary, with the `fmi2*` entry points, from this crate.

/// The interface generated from `modelDescription/CompliantMechanism.xml`.
pub mod interface {
    include!(concat!(env!("OUT_DIR"), "/interface.rs"));
}

mod plant;

pub use plant::{Plant, PlantState};

#[cfg(fmi2_exports)]
fmi2_slave::export_fmi2!(Plant);
