//! The FeedbackLinearizingController FMU: the controller model ([`Controller`]) on the shared
//! FMI 2.0 layer. Its interface is generated from
//! `modelDescription/FeedbackLinearizingController.xml`; `build_fmu.sh` builds the FMU binary,
//! with the `fmi2*` entry points, from this crate.

/// The interface generated from `modelDescription/FeedbackLinearizingController.xml`.
pub mod interface {
    include!(concat!(env!("OUT_DIR"), "/interface.rs"));
}

mod controller;

pub use controller::{Controller, ControllerState};

#[cfg(fmi2_exports)]
fmi2_slave::export_fmi2!(Controller);
