//! Generates this FMU's typed interface from its model description (see `fmi2_codegen`).

#[path = "../mechanism_group.rs"]
mod mechanism_group;

fn main() {
    mechanism_group::generator()
        .integer_twin("reference_int", "reference")
        .enumeration("InputHold", "::compliant_physics::control::law::Hold")
        .integer_twin("hold_int", "hold")
        .integer_twin("actuator_int", "actuator")
        .enumeration(
            "CommandDelay",
            "::compliant_physics::actuator::CommandDelay",
        )
        .integer_twin("command_delay_int", "command_delay")
        .build("../../modelDescription/FeedbackLinearizingController.xml");
}
