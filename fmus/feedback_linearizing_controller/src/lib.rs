//! The FeedbackLinearizingController FMU: the controller model behind the shared FMI 2.0 layer.

compliant_fmu::export_fmi2!(compliant_fmu::controller::Controller);
