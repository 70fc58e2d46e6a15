"""The plant beyond its limits: a deflection beyond a stiffness model's range is discarded
inside the step (fmi2Discard, fmi2LastSuccessfulTime inside the step, the state on the limit and
finite, then stepFailed); stress beyond sigma_ult and the crank beyond its stroke are warned once
per excursion, also with debug logging off.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_plant_limits.py -q
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from fmpy.fmi2 import fmi2Discard, fmi2Error, fmi2LastSuccessfulTime, fmi2Terminated, fmi2Warning

import elastica_reference as ref
from plant_harness import (
    BIG_FORCE,
    C_DEFAULT,
    COL,
    M_DEFAULT,
    SPEC_DEFAULTS,
    Plant,
    assert_logged,
    run_to_discard,
)
from plant_oracle import MODELS, suspension


# =============================================================================================
# Beyond a model's range: fmi2Discard
# =============================================================================================


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
def test_beyond_range_is_discarded_inside_the_step(open_plant, model):
    s = suspension(model)
    u_limit = 0.90 if model == ref.RATIONAL_FIT else 0.95  # docs/physics.md §3.5
    x_limit = u_limit * s.n_series * s.L
    h = 0.25e-6
    plant = open_plant()
    plant.start(stiffness_model=model, categories=("logStatusDiscard",))
    plant.set(F=BIG_FORCE)
    k, t, status = run_to_discard(plant, h)
    assert status == fmi2Discard
    assert k >= 2  # a few good steps first: the discard is not an initialization artefact
    message = assert_logged(plant, fmi2Discard, "fmi2DoStep", "discarded")
    assert "range" in message
    reached = plant.fmu.getRealStatus(fmi2LastSuccessfulTime)
    assert t < reached < t + h
    out = plant.outputs()
    assert all(math.isfinite(v) for v in out.values()), out
    # stopped on the range limit, not somewhere before it
    assert abs(out["x"]) <= x_limit and out["x"] == pytest.approx(x_limit, rel=1e-8)
    assert out["u_beam"] == pytest.approx(u_limit, rel=1e-8)
    if model != ref.EXACT:  # (the fast exact oracle stops at u = 0.6)
        y = ref.reference_trajectory(
            s, M_DEFAULT, C_DEFAULT, [ref.Segment(0.0, reached, BIG_FORCE)], (0.0, 0.0),
            [reached], x_scale=1e-4,
        )[0]
        assert out["x"] == pytest.approx(y[0], rel=1e-6)
        assert out["v"] == pytest.approx(y[1], rel=1e-6)
        assert out["F_spring"] == pytest.approx(s.spring_force(out["x"]), rel=1e-9)
    assert plant.fmu.getBooleanStatus(fmi2Terminated) is False
    # the failed step cannot be stepped over
    assert plant.do_step(reached, h) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "stepFailed")
    assert plant.outputs() == out
    plant.fmu.terminate()

# =============================================================================================
# Overstress and crank-stroke warnings: one per excursion
# =============================================================================================


def excursions(flags) -> int:
    """Number of runs of True in a sequence of booleans (False before the first)."""
    flags = np.asarray(flags, dtype=bool)
    return int(np.sum(flags[1:] & ~flags[:-1]) + flags[0])


def overstress_run(plant: Plant):
    """250 uN step from rest, default damping: the stress swings across sigma_ult each period
    and x across the default crank's stroke end (73.4 um)."""
    n = 1100  # 0.1 us steps, ~15 periods
    return plant.run_grid(0.1e-6, n, [250e-6] * n)


def test_overstress_warned_once_per_excursion(open_plant):
    plant = open_plant()
    plant.start(categories=("logStatusWarning",))
    times, values = overstress_run(plant)
    over = np.abs(values[1:, COL["sigma"]]) > SPEC_DEFAULTS["sigma_ult"]
    expected = excursions(over)
    assert expected >= 10 and over.sum() > 10 * expected  # many overstressed steps per excursion
    warnings = [m for m in plant.messages(fmi2Warning) if "sigma_ult" in m]
    assert len(warnings) == expected
    # each warning names the stress and the time at the end of the step where it began
    begins = np.nonzero(over & ~np.concatenate(([False], over[:-1])))[0]
    for message, k in zip(warnings, begins):
        sigma = float(re.search(r"sigma = ([-0-9.e+]+) Pa", message).group(1))
        t = float(re.search(r"at t = ([-0-9.e+]+) s", message).group(1))
        assert sigma == pytest.approx(values[k + 1, COL["sigma"]], rel=1e-4)
        assert t == pytest.approx(times[k + 1], rel=1e-9)
    # the crank leaves its stroke as often, each time warned once
    lo, hi = ref.SliderCrank().x_range()
    x = values[1:, COL["x"]]
    stroke = [m for m in plant.messages(fmi2Warning) if "stroke" in m]
    assert len(stroke) == excursions((x < lo) | (x > hi)) >= 10
    assert np.all(values[1:, COL["theta"]][x > hi] == math.pi)
    # doStep says Warning exactly on the steps that logged one
    assert (plant.statuses == fmi2Warning).sum() == len(warnings) + len(stroke)


def test_a_raised_sigma_ult_is_never_exceeded_and_never_warned(open_plant):
    plant = open_plant()
    plant.start(categories=("logStatusWarning",), sigma_ult=2e9)
    _, values = overstress_run(plant)
    assert np.max(np.abs(values[:, COL["sigma"]])) < 2e9
    assert not [m for m in plant.messages() if "sigma_ult" in m]


def test_warnings_reach_the_logger_without_debug_logging(open_plant):
    """FMI 2.0.2 section 2.1.3: with fmi2Warning, 'logger' was called and the message is
    expected to have been shown to the user; only fmi2Discard's message is tied to debug mode.
    A user of fmpy.simulate_fmu(logger=...) has logging off and fmpy ignores doStep's Warning."""
    plant = open_plant(logging_on=False)
    plant.start()
    overstress_run(plant)
    assert (plant.statuses == fmi2Warning).any()
    assert any("sigma_ult" in m for m in plant.messages(fmi2Warning)), (
        "doStep returned fmi2Warning but no warning reached the logger"
    )
