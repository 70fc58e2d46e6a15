"""Bad values and illegal calls to the plant: non-finite forces, bad parameters, unknown or
wrongly typed value references, outputs and fixed parameters set, bad steps and communication
points, an illegal call sequence, an impossible initial state, a bad experiment set-up, and
fmi2Instantiate with a wrong GUID or for Model Exchange. Each gets fmi2Error and a log line
naming the function (and the variable or the state), and leaves the instance unharmed: it goes on
exactly as a twin that never saw the bad call.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_plant_refusals.py -q
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Error, fmi2OK

from plant_harness import OUTPUTS, SPEC_DEFAULTS, assert_logged, capturing_callbacks


NAN = float("nan")


def twin_run(open_plant, forces, **params) -> np.ndarray:
    """Outputs of a clean instance driven with `forces` on 0.5 us steps (the control run)."""
    plant = open_plant(name="twin")
    plant.start(**params)
    return plant.run_grid(0.5e-6, len(forces), forces)[1]


def test_non_finite_force_is_refused_and_state_kept(open_plant):
    plant = open_plant()  # debug logging off: errors must still be logged
    plant.start()
    force = 20e-6
    _, before = plant.run_grid(0.5e-6, 10, [force] * 10)
    with pytest.raises(FMICallException) as refused:  # how fmpy reports it
        plant.fmu.setReal([plant.vr("F")], [NAN])
    assert refused.value.status == fmi2Error and refused.value.function == "fmi2SetReal"
    for bad in (NAN, math.inf, -math.inf):
        assert plant.set_real_status(plant.vr("F"), bad) == fmi2Error
        assert_logged(plant, fmi2Error, "fmi2SetReal", "'F'")
        assert plant.get("F") == force  # kept its last good value
        assert plant.outputs() == dict(zip(OUTPUTS, before[-1]))
    # stepping continues exactly as if nothing had happened
    f_vr = [plant.vr("F")]
    after = []
    for k in range(10, 20):
        assert plant.do_step(k * 0.5e-6, 0.5e-6) == fmi2OK
        after.append(plant.fmu.getReal(plant.out_vrs))
    assert plant.fmu.getReal(f_vr) == [force]
    np.testing.assert_array_equal(np.array(after), twin_run(open_plant, [force] * 20)[11:])


@pytest.mark.parametrize(
    "name, bad",
    [
        ("m", -1.0),
        ("m", 0.0),
        ("m", NAN),
        ("c", -1e-7),
        ("E", 0.0),
        ("I", -1.0),
        ("L", -125e-6),
        ("h", 0.0),
        ("r", 0.0),
        ("theta0", 4.0),
        ("sigma_ult", -1.0),
        ("x0", math.inf),
    ],
)
def test_bad_parameter_is_refused_before_initialization(open_plant, name, bad):
    plant = open_plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.set(stiffness_model=2)  # a good value set before the bad one stays
    assert plant.set_real_status(plant.vr(name), bad) == fmi2Error
    message = assert_logged(plant, fmi2Error, f"'{name}'")
    assert "fmi2SetReal" in message
    plant.fmu.enterInitializationMode()
    assert plant.get(name) == SPEC_DEFAULTS[name]  # still the default
    # refused again in initialization mode, value kept
    assert plant.set_real_status(plant.vr(name), bad) == fmi2Error
    assert plant.get(name) == SPEC_DEFAULTS[name]
    plant.fmu.exitInitializationMode()
    assert plant.get("stiffness_model") == 2
    _, values = plant.run_grid(0.5e-6, 20, [20e-6] * 20)
    np.testing.assert_array_equal(values, twin_run(open_plant, [20e-6] * 20, stiffness_model=2))


@pytest.mark.parametrize("name, bad", [("n_series", 0), ("n_parallel", -3), ("stiffness_model", 4)])
def test_bad_integer_parameter_is_refused(open_plant, name, bad):
    plant = open_plant()
    status = plant.status_of(plant.fmu.setInteger, [plant.vr(name)], [bad])
    assert status == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2SetInteger", f"'{name}'")
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    assert plant.get(name) == SPEC_DEFAULTS[name]
    plant.fmu.exitInitializationMode()
    assert plant.do_step(0.0, 1e-6) == fmi2OK


def test_unknown_reference_wrong_type_and_outputs_are_refused(open_plant):
    plant = open_plant()
    plant.start()
    _, before = plant.run_grid(0.5e-6, 4, [30e-6] * 4)
    state = plant.outputs()
    # unknown value reference, set and get
    assert plant.set_real_status(999, 1.0) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2SetReal", "999")
    assert plant.status_of(plant.fmu.getReal, [999]) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2GetReal", "999")
    # an Integer through the Real functions and back
    assert plant.set_real_status(plant.vr("n_series"), 4.0) == fmi2Error
    assert_logged(plant, fmi2Error, "'n_series'")
    assert plant.status_of(plant.fmu.getInteger, [plant.vr("x")]) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2GetInteger", "'x'")
    # outputs cannot be set
    for name in OUTPUTS:
        assert plant.set_real_status(plant.vr(name), 1e-6) == fmi2Error, name
        assert_logged(plant, fmi2Error, "fmi2SetReal", f"'{name}'")
    # fixed parameters after initialization
    for name, value in (("c", 1e-6), ("m", 1e-12), ("x0", 1e-6), ("sigma_ult", 1e9)):
        assert plant.set_real_status(plant.vr(name), value) == fmi2Error, name
        assert_logged(plant, fmi2Error, f"'{name}'", "fixed")
        assert plant.get(name) == SPEC_DEFAULTS[name]
    status = plant.status_of(plant.fmu.setInteger, [plant.vr("stiffness_model")], [3])
    assert status == fmi2Error
    assert_logged(plant, fmi2Error, "'stiffness_model'", "fixed")
    assert plant.get("stiffness_model") == 1
    assert plant.outputs() == state
    _, values = plant.run_grid(0.5e-6, 4, [30e-6] * 4, k0=4)
    np.testing.assert_array_equal(values, twin_run(open_plant, [30e-6] * 8)[4:])


def test_bad_steps_are_refused_and_the_clock_kept(open_plant):
    plant = open_plant()
    plant.start()
    plant.run_grid(0.5e-6, 4, [30e-6] * 4)
    state, t = plant.outputs(), 2e-6
    for h in (0.0, -1e-6, NAN, math.inf):
        plant.log.clear()
        assert plant.do_step(t, h) == fmi2Error, h
        assert_logged(plant, fmi2Error, "fmi2DoStep", "communicationStepSize")
        assert plant.outputs() == state
    for wrong in (t + 1e-7, t - 1e-7, 0.0, NAN, 1.0):
        plant.log.clear()
        assert plant.do_step(wrong, 0.5e-6) == fmi2Error, wrong
        assert_logged(plant, fmi2Error, "fmi2DoStep", "currentCommunicationPoint")
        assert plant.outputs() == state
    _, values = plant.run_grid(0.5e-6, 4, [30e-6] * 4, k0=4)
    np.testing.assert_array_equal(values, twin_run(open_plant, [30e-6] * 8)[4:])
    # a master's clock, off by rounding, is accepted
    assert plant.do_step(4e-6 * (1 + 1e-15), 0.5e-6) == fmi2OK


def test_stop_time_tolerates_rounded_communication_points(open_plant):
    plant = open_plant()
    plant.start(stop_time=1e-6)
    t = 0.0
    for _ in range(50):  # the default 20 ns step, summed as many masters do
        assert plant.do_step(t, 2e-8) == fmi2OK
        t += 2e-8
    assert t == 1.0000000000000006e-06  # past stopTime by rounding only: accepted above
    assert plant.do_step(t, 2e-8) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "stopTime")


def test_illegal_call_sequence_is_refused_with_function_and_state(open_plant):
    plant = open_plant()
    assert plant.do_step(0.0, 1e-6) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "instantiated")
    assert plant.status_of(plant.fmu.exitInitializationMode) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2ExitInitializationMode", "instantiated")
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    assert plant.do_step(0.0, 1e-6) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "initializationMode")
    assert plant.status_of(plant.fmu.setupExperiment, None, 0.0, None) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2SetupExperiment", "initializationMode")
    plant.fmu.exitInitializationMode()
    assert plant.status_of(plant.fmu.enterInitializationMode) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2EnterInitializationMode", "stepComplete")
    # none of it harmed the instance
    _, values = plant.run_grid(0.5e-6, 6, [30e-6] * 6)
    np.testing.assert_array_equal(values, twin_run(open_plant, [30e-6] * 6))
    plant.fmu.terminate()
    assert plant.do_step(3e-6, 1e-6) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "terminated")
    assert plant.set_real_status(plant.vr("F"), 1e-6) == fmi2Error
    assert plant.outputs() == dict(zip(OUTPUTS, values[-1]))  # still readable


def test_impossible_initial_state_is_refused_at_exit_and_can_be_corrected(open_plant):
    plant = open_plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    plant.set(x0=480e-6)  # beyond the exact model's |u| <= 0.95 (475 um)
    assert plant.status_of(plant.fmu.exitInitializationMode) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2ExitInitializationMode", "x")
    plant.set(x0=20e-6, r=200e-6)  # now the crank is impossible: r > l
    assert plant.status_of(plant.fmu.exitInitializationMode) == fmi2Error
    assert len(plant.messages(fmi2Error)) == 2
    plant.set(r=40e-6)
    plant.fmu.exitInitializationMode()
    assert plant.outputs()["x"] == 20e-6
    assert plant.do_step(0.0, 1e-6) == fmi2OK


def test_bad_experiment_setup_is_refused(open_plant):
    plant = open_plant()
    for tolerance, start, stop, fragment in (
        (0.0, 0.0, None, "tolerance"),
        (-1e-6, 0.0, None, "tolerance"),
        (NAN, 0.0, None, "tolerance"),
        (None, NAN, None, "startTime"),
        (None, 1e-3, 1e-4, "stopTime"),
    ):
        status = plant.status_of(plant.fmu.setupExperiment, tolerance, start, stop)
        assert status == fmi2Error, (tolerance, start, stop)
        assert_logged(plant, fmi2Error, "fmi2SetupExperiment", fragment)
    plant.start()
    assert plant.do_step(0.0, 1e-6) == fmi2OK
    status = plant.status_of(plant.fmu.setDebugLogging, True, ["noSuchCategory"])
    assert status == fmi2Error
    assert_logged(plant, fmi2Error, "noSuchCategory")


def test_instantiate_refuses_wrong_guid_and_unknown_type(unzipdir, plant_md):
    """A foreign GUID and an fmuType that is neither interface are refused with a line (Model
    Exchange, type 0, is offered: tests/test_model_exchange.py)."""
    callbacks, log = capturing_callbacks()
    fmu = FMU2Slave(
        guid=plant_md.guid, unzipDirectory=unzipdir, modelIdentifier="CompliantMechanism"
    )
    try:
        resource = b"file:///nowhere"
        wrong_guid = b"{00000000-0000-0000-0000-000000000000}"
        cases = ((1, wrong_guid, "GUID"), (2, plant_md.guid.encode(), "neither fmi2ModelExchange"))
        for kind, guid, fragment in cases:
            log.clear()
            c = fmu.fmi2Instantiate(b"bad", kind, guid, resource, ctypes.byref(callbacks), 0, 0)
            assert c is None, kind
            assert [line.status for line in log] == [fmi2Error], kind
            assert fragment in log[0].message
        # a proper instance still works
        c = fmu.fmi2Instantiate(
            b"good", 1, plant_md.guid.encode(), resource, ctypes.byref(callbacks), 0, 0
        )
        assert c is not None
        fmu.fmi2FreeInstance(c)
    finally:
        fmu.freeLibrary()
