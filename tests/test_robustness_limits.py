"""The plant beyond its limits, in the directions tests/test_plant_limits.py does not drive:
pushed back beyond a stiffness model's range (the compression side) it returns fmi2Discard,
stops on the limit with a finite state and enters stepFailed; an overdamped shuttle driven
beyond sigma_ult on both sides gets one warning per excursion, with the sign of the stress.

The harness and its fixtures are tests/fmi2_harness.py.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_robustness_limits.py -q
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from fmpy.fmi2 import fmi2Discard, fmi2Error, fmi2OK, fmi2Warning

from fmi2_harness import BIG_FORCE, all_finite


U_LIMIT = {1: 0.95, 2: 0.90, 3: 0.95}  # exact, rational fit (below its pole at 0.9201), linear


@pytest.mark.parametrize("model", [1, 2, 3], ids=["exact", "fit", "linear"])
def test_pushing_back_beyond_the_range_is_discarded_and_the_state_stays_finite(
    plant_lib, make, model
):
    """The compression side (x < 0), and a few good steps near the limit before it: fmi2Discard,
    lastSuccessfulTime inside the step, the state on the limit and finite, state stepFailed."""
    inst = make(plant_lib)
    inst.initialize({"stiffness_model": model})
    assert inst.categories("logStatusDiscard") == fmi2OK
    assert inst.set("F", -BIG_FORCE) == fmi2OK
    h, t = 1e-7, 0.0
    for k in range(200):
        status = inst.step(t, h)
        if status == fmi2Discard:
            break
        assert status in (fmi2OK, fmi2Warning), inst.log[-1:]
        t += h
    assert status == fmi2Discard and k >= 2
    reached = inst.last_successful_time()
    assert t < reached < t + h
    assert inst.state() == "stepFailed"
    lines = [l.message for l in inst.lines(status=fmi2Discard)]
    assert len(lines) == 1 and "discarded" in lines[0], lines
    out = dict(zip(plant_lib.outputs, inst.outputs()))
    assert all_finite(list(out.values())), out
    assert -U_LIMIT[model] <= out["u_beam"] < 0 and out["x"] < 0
    assert out["u_beam"] == pytest.approx(-U_LIMIT[model], rel=1e-6)
    # nothing steps over the failed step; terminate is allowed
    assert inst.step(reached, h) == fmi2Error
    assert inst.call("fmi2Terminate") == fmi2OK


def test_stress_warnings_come_once_per_excursion_on_both_sides(plant_lib, make):
    """Overdamped shuttle pushed out, released, pulled the other way, released, pushed again:
    three excursions beyond sigma_ult (two positive, one negative), three warnings, each with
    the sign of the stress, each on the step that crossed, which returned fmi2Warning."""
    inst = make(plant_lib)
    inst.initialize({"c": 2e-5, "sigma_ult": 2e8})
    assert inst.categories("logStatusWarning") == fmi2OK
    h, t = 1e-7, 0.0
    statuses, sigmas = [], []
    for force, n in ((116.61e-6, 400), (0.0, 400), (-116.61e-6, 400), (0.0, 400), (116.61e-6, 400)):
        assert inst.set("F", force) == fmi2OK
        for _ in range(n):
            statuses.append(inst.step(t, h))
            t += h
            sigmas.append(inst.value("sigma"))
    over = np.abs(np.array(sigmas)) >= 2e8
    starts = np.nonzero(over & ~np.concatenate(([False], over[:-1])))[0]
    assert len(starts) == 3 and over.sum() > 300
    every = [l.message for l in inst.lines(status=fmi2Warning)]
    warnings = [m for m in every if "sigma_ult" in m]
    assert len(warnings) == 3, warnings
    # doStep said Warning on each crossing step, and only on steps that logged one (the crank
    # also leaves its stroke on the negative side: x < X_c(theta0) - (r + l))
    warned = np.nonzero(np.array(statuses) == fmi2Warning)[0]
    assert set(starts.tolist()) <= set(warned.tolist())
    assert len(warned) == len(every), every
    signs = [float(re.search(r"sigma = (\S+) Pa", w).group(1)) > 0 for w in warnings]
    assert signs == [True, False, True], warnings
