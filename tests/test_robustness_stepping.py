"""Both FMUs refuse steps and experiments a master should not ask for: a zero, negative or
non-finite step size, fmi2DoStep at a wrong communication point, a step past stopTime, and
fmi2SetupExperiment with a bad tolerance, start or stop time; a master's clock that is off by
rounding only is accepted.

A refused step returns fmi2Error with a log line naming the argument, and the clock and the
outputs stay where the last good step left them. The harness and its fixtures are
tests/fmi2_harness.py.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_robustness_stepping.py -q
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi2 import fmi2False, fmi2OK, fmi2True, fmi2Warning

from fmi2_harness import H, INF, NAN, all_finite, drive, refused


@pytest.mark.parametrize(
    "h", [0.0, -0.0, -H, -INF, NAN, INF], ids=["zero", "-zero", "negative", "-inf", "nan", "+inf"]
)
def test_bad_step_size_is_refused_and_the_clock_kept(lib, make, h):
    inst = make(lib)
    inst.initialize()
    t = drive(inst, 5)
    before = inst.outputs()
    n = inst.mark()
    refused(inst, inst.step(t, h), n, "fmi2DoStep", "communicationStepSize")
    assert inst.state() == "stepComplete"
    np.testing.assert_array_equal(inst.outputs(), before)
    # the clock did not move: the next step starts where the last good one ended
    twin = make(lib, "twin")
    twin.initialize()
    drive(twin, 7)
    drive(inst, 2, k0=5)
    np.testing.assert_array_equal(inst.outputs(), twin.outputs())


@pytest.mark.parametrize(
    "where", ["ahead", "behind", "start", "far", "nan", "-inf", "relative 1e-6"]
)
def test_do_step_at_a_wrong_communication_point_is_refused(lib, make, where):
    inst = make(lib)
    inst.initialize()
    t = drive(inst, 5)
    wrong = {
        "ahead": t + H,
        "behind": t - H,
        "start": 0.0,
        "far": 1.0,
        "nan": NAN,
        "-inf": -INF,
        "relative 1e-6": t * (1 + 1e-6),
    }[where]
    before = inst.outputs()
    n = inst.mark()
    refused(inst, inst.step(wrong, H), n, "fmi2DoStep", "currentCommunicationPoint")
    assert inst.state() == "stepComplete"
    np.testing.assert_array_equal(inst.outputs(), before)
    drive(inst, 1, k0=5)


def test_a_master_clock_off_by_rounding_is_accepted(lib, make):
    inst = make(lib)
    inst.initialize()
    t = drive(inst, 5)
    assert inst.step(t * (1 + 1e-11), H) in (fmi2OK, fmi2Warning), inst.log[-1:]
    # steps summed by the master (0.1 + 0.2 style rounding) are accepted too
    t2 = 0.0
    for _ in range(6):
        t2 += H
    assert inst.step(t2, H) in (fmi2OK, fmi2Warning), inst.log[-1:]


def test_stepping_past_stop_time_is_refused(lib, make):
    inst = make(lib)
    inst.initialize(stop=10 * H)
    t = drive(inst, 10)
    n = inst.mark()
    refused(inst, inst.step(t, H), n, "fmi2DoStep", "stopTime")
    assert inst.state() == "stepComplete"
    assert all_finite(inst.outputs())


def test_setup_experiment_refuses_bad_arguments(lib, make):
    inst = make(lib)
    for args, fragment in (
        ((fmi2True, 0.0, 0.0, fmi2False, 0.0), "tolerance"),
        ((fmi2True, -1e-6, 0.0, fmi2False, 0.0), "tolerance"),
        ((fmi2True, NAN, 0.0, fmi2False, 0.0), "tolerance"),
        ((fmi2False, 0.0, NAN, fmi2False, 0.0), "startTime"),
        ((fmi2False, 0.0, INF, fmi2False, 0.0), "startTime"),
        ((fmi2False, 0.0, 1e-6, fmi2True, 0.0), "stopTime"),
        ((fmi2False, 0.0, 0.0, fmi2True, NAN), "stopTime"),
    ):
        n = inst.mark()
        refused(inst, inst.call("fmi2SetupExperiment", *args), n, "fmi2SetupExperiment", fragment)
        assert inst.state() == "instantiated"
    inst.initialize()
    drive(inst, 2)
