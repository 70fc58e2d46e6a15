//! A MEMS compliant folded-beam mechanism driving a slider–crank, and the feedback-linearizing
//! controller that makes the crank follow rotational dwell motions (Tekeş, Sönmez, Güvenç,
//! Mechanism and Machine Theory 45 (2010) 1924–1941), as FMI 2.0 Co-Simulation FMUs.
//!
//! - [`physics`]: the elastica, the suspension, the slider–crank — plain Rust, SI units.
//! - [`control`]: the dwell-profile generator and the control law.
//! - [`plant`], [`controller`]: the two models behind the FMUs.
//! - [`fmi2`]: the one FMI layer; each FMU crate under `fmus/` is a single `export_fmi2!` call.

pub use fmi;

pub mod control;
pub mod controller;
pub mod fmi2;
pub mod mechanism;
pub mod ode;
pub mod physics;
pub mod plant;
