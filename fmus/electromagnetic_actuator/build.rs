//! Generates this FMU's typed interface from its model description (see `fmi2_codegen`).

fn main() {
    fmi2_codegen::Generator::new()
        .integer_twin("drive_int", "drive")
        .enumeration(
            "CommandDelay",
            "::compliant_physics::actuator::CommandDelay",
        )
        .integer_twin("command_delay_int", "command_delay")
        .build("../../modelDescription/ElectromagneticActuator.xml");
}
