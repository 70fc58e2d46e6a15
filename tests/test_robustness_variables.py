"""Both FMUs refuse reads and writes of variables that cannot be read or written that way:
unknown value references and value references of the wrong type, through all eight get/set
functions; setting an output, in every state; setting a fixed parameter after initialization.

Each refusal returns fmi2Error with a log line naming the function and the variable (or value
reference), the life-cycle state stays, the outputs keep their values and stepping goes on.
The harness and its fixtures are tests/fmi2_harness.py.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_robustness_variables.py -q
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2OK, fmi2Real, fmi2String, fmi2ValueReference

from fmi2_harness import Library, all_finite, drive, good_value, refused


UNKNOWN_VR = 999_999


def test_unknown_and_wrongly_typed_value_references_are_refused(lib, make):
    inst = make(lib)
    inst.initialize()
    drive(inst, 3)
    before = inst.outputs()
    vr = (fmi2ValueReference * 1)(UNKNOWN_VR)
    calls = {
        "fmi2SetReal": (fmi2Real * 1)(1.0),
        "fmi2GetReal": (fmi2Real * 1)(),
        "fmi2SetInteger": (fmi2Integer * 1)(1),
        "fmi2GetInteger": (fmi2Integer * 1)(),
        "fmi2SetBoolean": (fmi2Boolean * 1)(1),
        "fmi2GetBoolean": (fmi2Boolean * 1)(),
        "fmi2SetString": (fmi2String * 1)(b"case1"),
        "fmi2GetString": (fmi2String * 1)(),
    }
    for function, values in calls.items():
        n = inst.mark()
        refused(inst, inst.call(function, vr, 1, values), n, function, str(UNKNOWN_VR))
    # a Real's value reference through the other families, and an Integer's through Real
    real_output = lib.outputs[0]
    integer = next(name for name in lib.names("parameter") if lib.variables[name].type == "Integer")
    for function, values, name in (
        ("fmi2GetInteger", (fmi2Integer * 1)(), real_output),
        ("fmi2GetBoolean", (fmi2Boolean * 1)(), real_output),
        ("fmi2GetString", (fmi2String * 1)(), real_output),
        ("fmi2SetInteger", (fmi2Integer * 1)(1), real_output),
        ("fmi2SetBoolean", (fmi2Boolean * 1)(1), real_output),
        ("fmi2SetString", (fmi2String * 1)(b"1"), real_output),
        ("fmi2GetReal", (fmi2Real * 1)(), integer),
        ("fmi2SetReal", (fmi2Real * 1)(4.0), integer),
    ):
        n = inst.mark()
        vrs = (fmi2ValueReference * 1)(inst.vr(name))
        refused(inst, inst.call(function, vrs, 1, values), n, function, f"'{name}'")
    assert inst.state() == "stepComplete"
    after = inst.outputs()
    assert all_finite(after)
    np.testing.assert_array_equal(after, before)
    drive(inst, 2, k0=3)


@pytest.mark.parametrize("phase", ["instantiated", "initializationMode", "stepComplete"])
def test_outputs_cannot_be_set(lib, make, phase):
    inst = make(lib)
    assert inst.setup() == fmi2OK
    if phase != "instantiated":
        assert inst.call("fmi2EnterInitializationMode") == fmi2OK
    if phase == "stepComplete":
        assert inst.call("fmi2ExitInitializationMode") == fmi2OK
        drive(inst, 2)
    before = inst.outputs() if phase != "instantiated" else None
    for name in lib.outputs:
        n = inst.mark()
        refused(inst, inst.set(name, 1e-6), n, "fmi2SetReal", f"'{name}'")
    assert inst.state() == phase
    if before is not None:
        np.testing.assert_array_equal(inst.outputs(), before)


def a_different_valid_value(lib: Library, name: str):
    v = lib.variables[name]
    if v.type == "Real":
        return good_value(lib, name)
    if v.type == "Boolean":
        return not lib.start(name)
    if v.type == "String":
        return "case2"
    return {"n_series": 2, "n_parallel": 4, "stiffness_model": 3, "reference": 2,
            "stiffness_model_int": 3, "reference_int": 2, "hold": 2, "hold_int": 2, "drive": 2,
            "drive_int": 2, "actuator": 2, "actuator_int": 2, "command_delay": 2,
            "command_delay_int": 2}[name]


def test_fixed_parameters_cannot_be_set_after_initialization(lib, make):
    inst = make(lib)
    inst.initialize()
    drive(inst, 2)
    before = inst.outputs()
    parameters = lib.names("parameter")
    assert len(parameters) >= 8
    for name in parameters:
        assert lib.variables[name].variability == "fixed"
        start = lib.start(name)
        n = inst.mark()
        message = refused(inst, inst.set(name, a_different_valid_value(lib, name)), n, f"'{name}'")
        assert "fixed" in message, message
        assert inst.value(name) == start, name
    np.testing.assert_array_equal(inst.outputs(), before)
    assert inst.state() == "stepComplete"
    drive(inst, 2, k0=2)


def test_an_integer_twin_is_its_enumeration_and_refuses_what_is_no_item(lib, make):
    """stiffness_model_int (the controller's reference_int, hold_int, actuator_int and
    command_delay_int, the actuator's drive_int and command_delay_int) read and write the Enumeration itself: setting either changes both; a value that is
    no item is refused with fmi2Error, a log line naming the twin and the items, and both keep
    their value; the run then goes on as it would have, and the FMU state has no field of the
    twin's own."""
    twins = {name[:-4]: name for name in lib.names("parameter")
             if name.endswith("_int") and lib.variables[name[:-4]].type == "Enumeration"}
    assert set(twins) == {"CompliantMechanism": {"stiffness_model"},
                          "FeedbackLinearizingController": {"stiffness_model", "reference", "hold", "actuator",
                                                            "command_delay"},
                          "ElectromagneticActuator": {"drive", "command_delay"}}[lib.identifier]
    inst, plain = make(lib), make(lib)
    for i in (inst, plain):  # in initialization mode, where a fixed parameter may be set and read
        assert i.setup(None, 0.0, None) == fmi2OK
        assert i.call("fmi2EnterInitializationMode") == fmi2OK
    before = inst.snapshot_bytes()
    for enum, twin in twins.items():
        items = {"stiffness_model": (1, 2, 3), "reference": (1, 2), "hold": (1, 2, 3), "drive": (1, 2),
                 "actuator": (1, 2), "command_delay": (1, 2)}[enum]
        assert (inst.value(enum), inst.value(twin)) == (lib.start(enum), lib.start(enum))
        for bad in (0, max(items) + 1, -7, 2**31 - 1):
            n = inst.mark()
            message = refused(inst, inst.set(twin, bad), n, f"'{twin}' = {bad}", f"{twin} must be 1 (")
            assert "not " + str(bad) in message, message
            assert (inst.value(enum), inst.value(twin)) == (lib.start(enum), lib.start(enum))
        assert inst.snapshot_bytes() == before  # refused: nothing changed
        for value in items:
            assert inst.set(twin, value) == fmi2OK
            assert (inst.value(enum), inst.value(twin)) == (value, value)
            assert inst.set(enum, items[0]) == fmi2OK
            assert inst.value(twin) == items[0]
    assert inst.snapshot_bytes() == before  # back at the start values: the same state, bit for bit
    for i in (inst, plain):
        assert i.call("fmi2ExitInitializationMode") == fmi2OK
    drive(inst, 3)
    drive(plain, 3)
    np.testing.assert_array_equal(inst.outputs(), plain.outputs())
