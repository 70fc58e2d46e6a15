//! A native co-simulation master for this product's FMI 2.0 Co-Simulation FMUs (the plant
//! `CompliantMechanism` and the `FeedbackLinearizingController`, and the
//! `ElectromagneticActuator` between them in a case with an actuator section), built on the
//! `fmi` crate's import side. It runs the same exchange as the Python reference master (`cosim/master.py`) and
//! gives the same numbers, at the cost of the FMUs' own arithmetic.
//!
//! - [`contract`]: the master contract (`cosim/contract.json`): names, wiring, rules, figures.
//! - [`case`]: case files and `FMU.NAME=VALUE` overrides.
//! - [`model_description`]: the one reader of a `modelDescription.xml`, into the variable table.
//! - [`variables`]: an FMU's variables by name (type, value reference, unit, enumeration items).
//! - [`slave`]: one FMU, unpacked ([`slave::Fmu`]) and instantiated ([`slave::Slave`]).
//! - [`master`]: the closed loop of two FMUs, or three.
//! - [`record`]: the sampled signals, their CSV and summary.
//! - [`logging`]: the FMUs' log lines.
//! - [`check`]: `cosim-native check`: runs cases against the expect blocks of their files
//!   (JUnit and markdown reports, reference files), as `python -m cosim.check` does.
//! - [`batch`]: `cosim-native batch`: many runs in one process, JSON lines in and out (studies).

pub mod batch;
pub mod case;
pub mod check;
pub mod contract;
pub mod logging;
pub mod master;
pub mod model_description;
pub mod record;
pub mod slave;
pub mod variables;

/// The workspace root this crate was built in (the FMUs' default location is its `dist/`).
pub fn workspace_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| ".".into(), |p| p.to_path_buf())
}

/// `dist/CompliantMechanism.fmu` of the workspace.
pub fn default_plant_fmu() -> std::path::PathBuf {
    workspace_root().join("dist").join("CompliantMechanism.fmu")
}

/// `dist/FeedbackLinearizingController.fmu` of the workspace.
pub fn default_controller_fmu() -> std::path::PathBuf {
    workspace_root()
        .join("dist")
        .join("FeedbackLinearizingController.fmu")
}

/// `dist/ElectromagneticActuator.fmu` of the workspace (the contract's actuator FMU), which a case
/// with an actuator section runs.
pub fn default_actuator_fmu() -> std::path::PathBuf {
    workspace_root()
        .join("dist")
        .join(format!("{}.fmu", contract::contract().actuator_fmu))
}
