"""The plant's integration does not depend on how a master steps it: with step forces and with
a held sine, on grids of 1 us, 13 ns and random log-uniform steps, the trajectory matches the
DOP853 reference within 1e-6 of its peak; the same holds started at t = 1 s; and the error
shrinks with the tolerance given to fmi2SetupExperiment.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_plant_numerics.py -q
"""

from __future__ import annotations

import math

import numpy as np
from fmpy.fmi2 import fmi2Error, fmi2OK, fmi2Warning

import elastica_reference as ref
from plant_harness import C_DEFAULT, COL, M_DEFAULT
from plant_oracle import suspension


BREAK = 13e-6  # force breakpoints: on the 1 us grid, the 13 ns grid and the random grid
STEP_FORCES = (40e-6, -30e-6, 70e-6, 0.0)


def step_force_segments():
    return [
        ref.Segment(i * BREAK, (i + 1) * BREAK, f) for i, f in enumerate(STEP_FORCES)
    ]


def random_steps(rng, breakpoints, h_min=5e-9, h_max=2e-6):
    """Log-uniform random step sizes that land on every breakpoint, as a master handling
    input events would; returns (steps, index of the segment of each step)."""
    steps, segment = [], []
    t = 0.0
    for i, end in enumerate(breakpoints):
        while end - t > 1e-12 * end:
            h = math.exp(rng.uniform(math.log(h_min), math.log(h_max)))
            if t + h >= end - h_min:
                h = end - t
            steps.append(h)
            segment.append(i)
            t = t + h
    return np.array(steps), np.array(segment)


def assert_matches_reference(times, values, segments, label, peaks=None):
    """x and v within 1e-6 of their peaks (default: the peaks at these samples)."""
    y = ref.reference_trajectory(
        suspension(ref.EXACT), M_DEFAULT, C_DEFAULT, segments, (0.0, 0.0), times
    )
    x_peak, v_peak = peaks or (np.max(np.abs(y[:, 0])), np.max(np.abs(y[:, 1])))
    err_x = np.max(np.abs(values[:, COL["x"]] - y[:, 0])) / x_peak
    err_v = np.max(np.abs(values[:, COL["v"]] - y[:, 1])) / v_peak
    assert err_x <= 1e-6 and err_v <= 1e-6, f"{label}: x error {err_x:.2e}, v error {err_v:.2e}"
    return y


def test_step_size_independence_with_force_steps(open_plant):
    segments = step_force_segments()
    n_seg = len(segments)
    runs = {}
    for label, h, per_segment in (("1us", 1e-6, 13), ("13ns", 13e-9, 1000), ("13us", BREAK, 1)):
        plant = open_plant()
        plant.start()
        forces = [STEP_FORCES[k // per_segment] for k in range(n_seg * per_segment)]
        runs[label] = plant.run_grid(h, n_seg * per_segment, forces)
    steps, seg = random_steps(np.random.default_rng(7), [s.t1 for s in segments])
    assert steps.min() < 20e-9 and steps.max() > 1e-6 and len(steps) > 50
    plant = open_plant()
    plant.start()
    runs["random"] = plant.run(steps, [STEP_FORCES[i] for i in seg])

    y = assert_matches_reference(*runs["13ns"], segments, "13ns")
    peaks = np.max(np.abs(y[:, 0])), np.max(np.abs(y[:, 1]))
    assert peaks[0] > 30e-6  # tens of micrometres: a real test
    for label, (times, values) in runs.items():
        assert_matches_reference(times, values, segments, label, peaks)
    # and with each other at the common times (the breakpoints)
    common = {}
    for label, (times, values) in runs.items():
        idx = [int(np.argmin(np.abs(times - s.t1))) for s in segments]
        assert np.allclose(times[idx], [s.t1 for s in segments], rtol=1e-12, atol=0)
        common[label] = values[idx][:, :2]
    peak = np.max(np.abs(runs["1us"][1][:, COL["x"]]))
    for label in ("13ns", "random", "13us"):
        assert np.max(np.abs(common[label][:, 0] - common["1us"][:, 0])) <= 2e-6 * peak


def test_start_time_far_from_zero(open_plant):
    """The same 1 us run started at t = 1 s (communication points counted from there)."""
    t0, h, per = 1.0, 1e-6, 13
    plant = open_plant()
    plant.start(start_time=t0)
    n = len(STEP_FORCES) * per
    times = t0 + np.arange(n + 1) * h
    values = [plant.fmu.getReal(plant.out_vrs)]
    for k in range(n):
        plant.fmu.setReal([plant.vr("F")], [STEP_FORCES[k // per]])
        assert plant.do_step(times[k], h) in (fmi2OK, fmi2Warning)
        values.append(plant.fmu.getReal(plant.out_vrs))
    assert plant.do_step(0.0, h) == fmi2Error  # the clock really is at 1 s
    assert_matches_reference(times - t0, np.array(values), step_force_segments(), "t0 = 1 s")


def test_tolerance_is_honoured(open_plant):
    """Error against the oracle shrinks with the tolerance given to fmi2SetupExperiment; without
    one the DefaultExperiment's 1e-9 applies."""
    per = 13
    n = len(STEP_FORCES) * per
    forces = [STEP_FORCES[k // per] for k in range(n)]
    errors, runs = {}, {}
    for tol in (1e-6, 1e-9, 1e-12, None):
        plant = open_plant()
        plant.start(tolerance=tol)
        times, values = plant.run_grid(1e-6, n, forces)
        runs[tol] = values
        y = ref.reference_trajectory(
            suspension(ref.EXACT), M_DEFAULT, C_DEFAULT, step_force_segments(), (0.0, 0.0), times
        )
        errors[tol] = np.max(np.abs(values[:, COL["x"]] - y[:, 0])) / np.max(np.abs(y[:, 0]))
    np.testing.assert_array_equal(runs[None], runs[1e-9])
    assert errors[1e-6] > 100 * errors[1e-9] > 1e4 * errors[1e-12]
    for tol in (1e-6, 1e-9, 1e-12):
        assert errors[tol] < 100 * tol, (tol, errors[tol])


def test_step_size_independence_with_held_sine(open_plant):
    """100 kHz sine of 60 uN held per step: each grid has its own piecewise-constant force."""
    amplitude, freq = 60e-6, 100e3

    def force(t):
        return amplitude * math.sin(2 * math.pi * freq * t)

    rng = np.random.default_rng(11)
    grids = {
        "1us": np.full(30, 1e-6),
        "13ns": np.full(770, 13e-9),
        "random": np.exp(rng.uniform(math.log(5e-9), math.log(1.5e-6), 60)),
    }
    for label, steps in grids.items():
        plant = open_plant()
        plant.start()
        starts = np.concatenate(([0.0], np.cumsum(steps)[:-1]))
        # the force a master computes at each step start, from its own clock
        t, held = 0.0, []
        for h in steps:
            held.append(force(t))
            t = t + h
        times, values = plant.run(steps, held)
        segments = [ref.Segment(a, b, f) for a, b, f in zip(times[:-1], times[1:], held)]
        assert np.allclose(times[:-1], starts, rtol=1e-12, atol=1e-21)
        assert_matches_reference(times, values, segments, label)
