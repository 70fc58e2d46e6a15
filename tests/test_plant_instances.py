"""What a plant instance holds and shares: after fmi2Reset a run is bit-identical to the first
(statuses and log lines too) and every parameter is back at its start value; a reset after a
discard repeats the discard exactly; two instances stepped interleaved run as each does alone.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_plant_instances.py -q
"""

from __future__ import annotations

import math

import numpy as np
from fmpy.fmi2 import fmi2Discard, fmi2LastSuccessfulTime, fmi2OK, fmi2Warning

from plant_harness import BIG_FORCE, run_to_discard


def test_reset_gives_bit_identical_runs(open_plant):
    rng = np.random.default_rng(3)
    steps = np.exp(rng.uniform(math.log(1e-8), math.log(1e-6), 300))
    forces = rng.uniform(-200e-6, 400e-6, 300)
    params = {"stiffness_model": 2, "c": 3e-7, "x0": 5e-6, "v0": -1.0, "sigma_ult": 500e6}

    plant = open_plant(logging_on=True)

    def session(**p):
        plant.start(tolerance=1e-8, **p)
        times, values = plant.run(steps, forces, t0=0.0)
        return values, plant.statuses.copy(), [line for line in plant.log if line.status]

    first = session(**params)
    plant.fmu.reset()
    plant.log.clear()
    second = session(**params)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert first[2] == second[2] and any(line.status == fmi2Warning for line in first[2])
    # after a reset every parameter is back at its start value
    plant.fmu.reset()
    after_reset = session()
    fresh = open_plant(logging_on=True, name="fresh")
    fresh.start(tolerance=1e-8)
    _, fresh_values = fresh.run(steps, forces)
    np.testing.assert_array_equal(after_reset[0], fresh_values)


def test_reset_after_discard_repeats_the_discard_exactly(open_plant):
    plant = open_plant()
    outcomes = []
    for _ in range(2):
        plant.start(stiffness_model=2)
        plant.set(F=BIG_FORCE)
        k, _, status = run_to_discard(plant, 0.25e-6)
        reached = plant.fmu.getRealStatus(fmi2LastSuccessfulTime)
        outcomes.append((k, status, reached, plant.outputs()))
        plant.fmu.reset()
    assert outcomes[0] == outcomes[1] and outcomes[0][1] == fmi2Discard


def test_two_instances_are_independent(open_plant):
    rng = np.random.default_rng(5)
    forces = rng.uniform(0, 300e-6, 200)
    a, b = open_plant(name="a"), open_plant(name="b")
    a.start(stiffness_model=1)
    b.start(stiffness_model=3, c=1e-6)
    va, vb = [], []
    for k in range(200):  # interleaved
        for plant, out in ((a, va), (b, vb)):
            plant.fmu.setReal([plant.vr("F")], [forces[k]])
            assert plant.do_step(k * 0.2e-6, 0.2e-6) in (fmi2OK, fmi2Warning)
            out.append(plant.fmu.getReal(plant.out_vrs))
    for params, interleaved in (
        ({"stiffness_model": 1}, va),
        ({"stiffness_model": 3, "c": 1e-6}, vb),
    ):
        alone = open_plant(name="alone")
        alone.start(**params)
        _, values = alone.run_grid(0.2e-6, 200, forces)
        np.testing.assert_array_equal(np.array(interleaved), values[1:])
