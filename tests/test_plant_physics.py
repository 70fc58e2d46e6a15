"""The plant's physics against the independent oracle (tests/elastica_reference.py): a force
signal through fmpy.simulate_fmu, the static deflection under a constant force for the three
stiffness models and another geometry, the outputs in initialization mode as functions of the
parameters, and free vibration (period at small and large amplitude, energy kept when undamped).

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_plant_physics.py -q
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

import elastica_reference as ref
from plant_harness import C_DEFAULT, COL, M_DEFAULT, OUTPUTS
from plant_oracle import MODELS, suspension


# =============================================================================================
# Standalone fmpy.simulate_fmu with an input signal
# =============================================================================================


def test_simulate_fmu_with_force_signal(plant_fmu):
    t_step, f_step, stop = 5e-6, 50e-6, 20e-6
    signal = np.array(
        [(0.0, 0.0), (t_step, 0.0), (t_step, f_step), (stop, f_step)],
        dtype=[("time", np.float64), ("F", np.float64)],
    )
    result = simulate_fmu(plant_fmu, stop_time=stop, input=signal, output_interval=2e-8)
    assert result.dtype.names == ("time",) + OUTPUTS
    assert len(result) == 1001 and result["time"][-1] == pytest.approx(stop, rel=1e-12)
    for name in OUTPUTS:
        assert np.all(np.isfinite(result[name])), name
    # fmpy holds F(t_k) over each step; the FMU integrates with it held: same as the oracle
    s = suspension(ref.EXACT)
    segments = [ref.Segment(0.0, t_step, 0.0), ref.Segment(t_step, stop, f_step)]
    y = ref.reference_trajectory(s, M_DEFAULT, C_DEFAULT, segments, (0.0, 0.0), result["time"])
    peak = np.max(np.abs(y[:, 0]))
    assert peak > 20e-6
    assert np.max(np.abs(result["x"] - y[:, 0])) <= 1e-6 * peak
    assert np.all(result["x"][result["time"] <= t_step] == 0.0)
    np.testing.assert_allclose(result["u_beam"], result["x"] / (4 * 125e-6), rtol=1e-14)
    crank = ref.SliderCrank()
    theta = [crank.theta_of_x(x) for x in result["x"][::10]]
    np.testing.assert_allclose(result["theta"][::10], theta, rtol=0, atol=1e-9)
    assert result["theta"][0] == pytest.approx(math.pi / 6, abs=1e-12)


# =============================================================================================
# Static deflection under a constant force
# =============================================================================================

C_OVERDAMPED = 2e-5  # damping ratio ~2.8: settles without ringing
CASE_II_CRANK = {"r": 100e-6, "l": 400e-6}  # a crank whose stroke covers the Case II peak


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
@pytest.mark.parametrize(
    "force", [116.61e-6, -116.61e-6, 637.76e-6], ids=["case_I", "case_I_neg", "case_II"]
)
def test_static_deflection_matches_oracle(open_plant, model, force):
    s = suspension(model)
    crank_params = CASE_II_CRANK if abs(force) > 300e-6 else {}
    crank = ref.SliderCrank(**crank_params)
    plant = open_plant()
    plant.start(c=C_OVERDAMPED, stiffness_model=model, **crank_params)
    _, values = plant.run(np.full(250, 1e-6), np.full(250, force))  # 250 us >> 20 c/K
    out = dict(zip(OUTPUTS, values[-1]))

    x_oracle = s.deflection_of_force(force)
    if model == ref.EXACT:  # docs/physics.md §3.3
        table_x = 37.72e-6 if abs(force) < 300e-6 else 179.5e-6
        assert abs(x_oracle) == pytest.approx(table_x, abs=5e-9)
    assert out["x"] == pytest.approx(x_oracle, rel=1e-6)
    assert abs(out["v"]) < 1e-6 * abs(x_oracle) * math.sqrt(s.K / M_DEFAULT)
    assert out["F_spring"] == pytest.approx(force, rel=1e-6)
    assert out["F_spring"] == pytest.approx(s.spring_force(out["x"]), rel=1e-9)
    assert out["u_beam"] == pytest.approx(out["x"] / (s.n_series * s.L), rel=1e-14)
    sigma = s.stress(out["x"])
    assert out["sigma"] == pytest.approx(sigma, rel=1e-8)
    assert np.sign(out["sigma"]) == np.sign(out["x"]) == np.sign(force)
    assert out["theta"] == pytest.approx(crank.theta_of_x(out["x"]), abs=1e-9)


OTHER_GEOMETRY = {"E": 160e9, "I": 5e-24, "L": 100e-6, "h": 2e-6, "n_series": 2, "n_parallel": 4}


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
def test_static_deflection_with_other_geometry(open_plant, model):
    """Every geometry parameter reaches the physics (u ~ 0.29 here)."""
    s = ref.Suspension(model=model, **OTHER_GEOMETRY)
    force = 300e-6
    plant = open_plant()
    plant.start(c=C_OVERDAMPED, stiffness_model=model, **OTHER_GEOMETRY)
    _, values = plant.run(np.full(250, 1e-6), np.full(250, force))
    out = dict(zip(OUTPUTS, values[-1]))
    assert out["x"] == pytest.approx(s.deflection_of_force(force), rel=1e-6)
    assert out["u_beam"] == pytest.approx(out["x"] / (2 * 100e-6), rel=1e-14)
    assert out["sigma"] == pytest.approx(s.stress(out["x"]), rel=1e-8)

# =============================================================================================
# The outputs in initialization mode
# =============================================================================================


def test_outputs_in_initialization_mode_follow_the_parameters(open_plant):
    plant = open_plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    for model, x0 in ((2, 30e-6), (1, -60e-6), (3, 120e-6)):
        plant.set(stiffness_model=model, x0=x0, v0=0.5, **CASE_II_CRANK)
        s, crank = suspension(model), ref.SliderCrank(**CASE_II_CRANK)
        out = plant.outputs()
        assert out["x"] == x0 and out["v"] == 0.5
        assert out["F_spring"] == pytest.approx(s.spring_force(x0), rel=1e-9)
        assert out["sigma"] == pytest.approx(s.stress(x0), rel=1e-8)
        assert out["u_beam"] == pytest.approx(x0 / (s.n_series * s.L), rel=1e-14)
        assert out["theta"] == pytest.approx(crank.theta_of_x(x0), abs=1e-9)
    plant.fmu.exitInitializationMode()
    assert plant.outputs() == out


# =============================================================================================
# Free vibration: period and energy
# =============================================================================================

PERIOD_0 = 2 * math.pi / math.sqrt(suspension(ref.EXACT).K / M_DEFAULT)  # ~7.19 us


def hermite_zero(t0, t1, x0, v0, x1, v1) -> float:
    """Zero of the cubic Hermite interpolant of x between two samples (x0, x1 of opposite sign)."""
    dt = t1 - t0

    def x(s):
        s2, s3 = s * s, s * s * s
        return (
            (2 * s3 - 3 * s2 + 1) * x0
            + (s3 - 2 * s2 + s) * dt * v0
            + (-2 * s3 + 3 * s2) * x1
            + (s3 - s2) * dt * v1
        )

    return t0 + dt * ref.brentq(x, 0.0, 1.0, xtol=1e-15)


def period_from_samples(times, values) -> tuple[float, int]:
    """Period from the zero crossings of x (Hermite interpolation with v), and their count."""
    x, v = values[:, COL["x"]], values[:, COL["v"]]
    crossings = [
        hermite_zero(times[k], times[k + 1], x[k], v[k], x[k + 1], v[k + 1])
        for k in np.nonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)[0]
    ]
    return 2.0 * (crossings[-1] - crossings[0]) / (len(crossings) - 1), len(crossings)


def free_vibration(open_plant, model, x0, periods, h=0.1e-6, tolerance=1e-10):
    plant = open_plant()
    plant.start(tolerance=tolerance, c=0.0, x0=x0, stiffness_model=model)
    n = int(round(periods * PERIOD_0 / h))
    return plant.run_grid(h, n)


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
def test_small_amplitude_period(open_plant, model):
    s = suspension(model)
    times, values = free_vibration(open_plant, model, 0.1e-6, periods=20)
    period, crossings = period_from_samples(times, values)
    assert crossings >= 39
    linear_period = 2 * math.pi / math.sqrt(s.K0 / M_DEFAULT)
    assert period == pytest.approx(linear_period, rel=1e-3)
    # at u = 2e-4 the exact elastica and the linear law differ by ~1e-8 in the period
    if model != ref.RATIONAL_FIT:
        assert period == pytest.approx(linear_period, rel=1e-6)
    # the fit's p(|u|) sign(u) softens at first order in |u|: compare with the oracle
    assert period == pytest.approx(ref.period_by_quadrature(s, M_DEFAULT, 0.1e-6), rel=1e-6)


def test_large_amplitude_period_exact(open_plant):
    s = suspension(ref.EXACT)
    times, values = free_vibration(open_plant, ref.EXACT, 150e-6, periods=10)
    period, _ = period_from_samples(times, values)
    oracle = ref.free_vibration_period(s, M_DEFAULT, 150e-6, periods=4)
    assert period < 0.97 * PERIOD_0  # the elastica stiffens: visibly shorter than linear
    assert period == pytest.approx(oracle, rel=1e-6)
    # amplitude kept: undamped
    assert np.max(values[:, COL["x"]]) == pytest.approx(150e-6, rel=1e-6)


@pytest.mark.parametrize("x0", [0.1e-6, 150e-6], ids=["small", "large"])
def test_undamped_energy_is_conserved(open_plant, x0):
    """c = 0, tolerance 1e-10: 1/2 m v^2 + int k_NF dx drifts < 1e-7 over 20 periods."""
    s = suspension(ref.EXACT)
    times, values = free_vibration(open_plant, ref.EXACT, x0, periods=20)
    x, v = values[:, COL["x"]], values[:, COL["v"]]
    energy = 0.5 * M_DEFAULT * v**2 + s.potential(x)
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-7, f"relative energy drift {drift:.2e} at x0 = {x0:.1e} m"
