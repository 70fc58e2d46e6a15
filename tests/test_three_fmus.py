"""The three-FMU loop of the Python master (the contract's actuator rule): a case with an
`actuator` section puts the ElectromagneticActuator between the controller and the plant
(controller F -> actuator F_cmd, controller V_cmd -> actuator V_cmd, plant v -> actuator v,
actuator i -> controller i, actuator F -> plant F) and records its outputs; without one the loop
is the two-FMU loop, bit for bit. The coil design through the voltage drive: see below.

The ideal-force controller through the actuator's current amplifier (its defaults: 1 MHz, L/R =
1 us): the measured cost of ignoring the actuator, at 20 ns in the standard order (the actuator's
force passed to the plant with its derivatives), 6.41 deg on case1 and 16.5 deg on case2 (against
0.0014 and 0.0034 deg with an ideal force). Most of it is the amplifier's lag (what remains as
h -> 0: 6.27 deg at 2.5 ns); the rest is the co-simulation's own one-step delay, since the
actuator's F depends on no input of the same point (with a 1 GHz amplifier, no lag to speak of:
0.93 / 2.84 deg at 20 ns, halving with h, the Jacobi figures of docs/physics.md section 6.3).
The native master runs such a case with the same exchange, bit for bit (tests/test_native_master.py).
"""

from __future__ import annotations

import json
import pathlib
import subprocess

import numpy as np
import pytest

from cosim import contract
from cosim.master import CaseError, main as python_main, run_case

ROOT = pathlib.Path(__file__).resolve().parent.parent
DEG = 180 / np.pi


def case(name: str, **actuator) -> dict:
    spec = json.loads((ROOT / "cases" / f"{name}.json").read_text(encoding="utf-8"))
    spec["actuator"] = actuator
    return spec


def crank_error_deg(r) -> float:
    return r.figures()["max_e_theta"] * DEG


@pytest.fixture(scope="module")
def amplified(plant_fmu, controller_fmu, actuator_fmu):
    """case1 and case2 through the default current amplifier, in the standard order."""
    return {name: run_case(case(name), warn=None) for name in ("case1", "case2")}


def test_the_actuator_is_recorded_and_wired(amplified):
    r = amplified["case1"]
    assert r.status == "OK" and r.steps == r.steps_planned
    cols = r.columns()
    assert [c for c in cols if c.startswith("actuator.")] == [f"actuator.{n}" for n in contract.ACTUATOR_OUTPUTS]
    assert r.units["actuator.i"] == "A" and r.units["actuator.V"] == "V"
    # F = K_f i, the amplifier tracks the controller's force: at each point the actuator's F
    # is what the amplifier made of the controller's earlier commands, within a few % in the dwell
    a, c = r.actuator, r.controller
    assert np.array_equal(a["F"], 0.01 * a["i"])
    dwell = (r.time > 16e-6) & (r.time < 24e-6)
    assert np.max(np.abs(a["F"][dwell] - c["F"][dwell])) < 0.05 * np.max(np.abs(c["F"][dwell]))
    assert np.max(np.abs(a["V"])) <= 10.0


@pytest.mark.parametrize("name, low, high", [("case1", 5.0, 8.0), ("case2", 14.0, 20.0)])
def test_the_ideal_force_controller_through_the_amplifier_pays_for_the_lag(amplified, name, low, high):
    e = crank_error_deg(amplified[name])
    print(f"{name}: ideal-force controller through the 1 MHz amplifier: max crank error {e:.3f} deg")
    assert low < e < high


def test_a_lagless_amplifier_leaves_the_one_step_delay_of_the_chain():
    """With a 1 GHz amplifier the force arrives one communication step late (the actuator's F
    depends on no input of the same point): first order in h."""
    errors = [crank_error_deg(run_case(case("case1", amplifier_bandwidth=1e9), step_size=h, warn=None))
              for h in (20e-9, 10e-9)]
    assert 0.85 < errors[0] < 1.0 and 1.8 < errors[0] / errors[1] < 2.2, errors


def test_both_orders_run_three_fmus_and_agree_closely():
    """The standard order passes the actuator's force derivatives to the plant, the feedthrough
    order holds its force: at the default 1 MHz both are near the amplifier's own cost."""
    a = run_case(case("case1"), warn=None, order="standard")
    b = run_case(case("case1"), warn=None, order="feedthrough")
    assert a.ok and b.ok and a.derivative_order == 2 and b.derivative_order == 0
    assert abs(crank_error_deg(a) - crank_error_deg(b)) < 0.05 * crank_error_deg(a)


def test_the_actuators_force_derivatives_bring_the_loop_close_to_the_amplifiers_own_cost():
    """Continued over each step with its derivatives, the actuator's force at 20 ns gives nearly
    the crank error of a four times shorter step: what remains is the amplifier's own lag."""
    at_20 = crank_error_deg(run_case(case("case1"), warn=None))
    at_5 = crank_error_deg(run_case(case("case1"), step_size=5e-9, warn=None))
    assert 6.2 < at_20 < 6.6 and abs(at_20 - at_5) < 0.2, (at_20, at_5)


# ------------------------------------------------------------------------------------------------
# The coil design through the voltage drive (cases/case1_coil.json, case2_coil.json)
# ------------------------------------------------------------------------------------------------


def coil_case(name: str) -> dict:
    return json.loads((ROOT / "cases" / f"{name}_coil.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def coil_runs(plant_fmu, controller_fmu, actuator_fmu):
    """Each coil case as shipped (FMI 2.0's standard order, command_delay = one_step on the
    actuator and the controller), the same in the feedthrough order, and the ideal-force case it
    follows."""
    return {name: (run_case(coil_case(name), warn=None),
                   run_case(coil_case(name), warn=None, order="feedthrough"),
                   run_case(name_case(name), warn=None))
            for name in ("case1", "case2")}


def name_case(name: str) -> dict:
    return json.loads((ROOT / "cases" / f"{name}.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_the_coil_design_tracks_through_the_voltage_drive(coil_runs, name):
    """Three FMUs, actuator = coil, voltage drive, L/R = 1 us, h = 20 ns, the standard order:
    the plant's crank error within 0.01 deg (measured 7.6e-4 / 6.5e-4 deg, below the
    ideal-force cases' 1.4e-3 / 3.4e-3), every peak within 1 % of the ideal-force case's
    (measured within 1e-5)."""
    coil, _, ideal = coil_runs[name]
    assert coil.status == "OK" and coil.steps == coil.steps_planned and coil.derivative_order == 2
    e = crank_error_deg(coil)
    print(f"{name}_coil: max crank error {e:.3e} deg (ideal force {crank_error_deg(ideal):.3e} deg)")
    assert e <= 0.01
    f, g = coil.figures(), ideal.figures()
    for figure in ("peak_x", "peak_u_beam", "peak_sigma", "peak_F"):
        assert abs(f[figure] / g[figure] - 1) < 0.01, (figure, f[figure], g[figure])
    # the loop is the coil's: the actuator applies the controller's voltage one point late (the
    # first one over the first two steps; within its supply, unclipped here), its force is K_f i,
    # and the controller's F, the force its law wants a step ahead, is the coil's force a point
    # later to within a few % of the peak
    a, c = coil.actuator, coil.controller
    applied = np.clip(np.concatenate([c["V_cmd"][:1], c["V_cmd"][:-1]]), -10.0, 10.0)
    assert np.array_equal(a["V"], applied) and np.max(np.abs(a["V"])) < 10.0
    assert np.array_equal(a["F"], 0.01 * a["i"])
    assert np.max(np.abs(a["F"][1:] - c["F"][:-1])) < 0.05 * np.max(np.abs(c["F"]))


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_with_the_one_step_delay_both_orders_agree(coil_runs, name):
    """With command_delay = one_step the actuator's force derivatives at a point need no input
    of that point (the voltage is the one latched a point before; the velocity, before it is
    set, is extrapolated from the two points before, O(h^2)), so FMI 2.0's order passes the
    plant the force the coil applies, as the feedthrough order does: both within 0.01 deg
    (feedthrough 7.0e-4 / 7.8e-4 deg), their crank angles within 1.3e-4 deg of each other."""
    standard, feedthrough, _ = coil_runs[name]
    assert feedthrough.status == "OK" and feedthrough.derivative_order == 2
    e = crank_error_deg(feedthrough)
    print(f"{name}_coil, feedthrough order: max crank error {e:.3e} deg")
    assert e <= 0.01
    apart = np.max(np.abs(standard.plant["theta"] - feedthrough.plant["theta"])) * DEG
    assert apart < 5e-4, apart
    assert np.max(np.abs(standard.plant["x"] - feedthrough.plant["x"])) < 1e-5 * np.max(np.abs(standard.plant["x"]))


@pytest.mark.parametrize("name, low, high", [("case1", 0.015, 0.035), ("case2", 0.05, 0.12)])
def test_without_the_delay_the_standard_order_continues_the_last_steps_voltage(name, low, high):
    """command_delay = immediate: in FMI 2.0's order the actuator's force derivatives are read
    before the point's voltage and velocity are set, so the plant continues the force with the
    trend of the previous step's, and the crank error is larger (measured 0.023 / 0.081 deg at
    20 ns), though second order in h (case1: 5.9e-3 deg at 10 ns); the feedthrough order,
    which sets them first, keeps 7.0e-4 / 7.8e-4 deg."""
    spec = coil_case(name)
    spec["controller"]["command_delay"] = spec["actuator"]["command_delay"] = "immediate"
    r = run_case(spec, warn=None)
    assert r.status == "OK" and r.derivative_order == 2
    e = crank_error_deg(r)
    print(f"{name}_coil without the delay, standard order: max crank error {e:.3e} deg at 20 ns")
    assert low < e < high
    assert crank_error_deg(run_case(spec, warn=None, order="feedthrough")) <= 0.01
    if name == "case1":
        finer = crank_error_deg(run_case(spec, warn=None, step_size=10e-9))
        assert 3.0 < e / finer < 5.0, (e, finer)


def test_the_delay_is_the_coil_designs():
    """A controller told to compensate the one-step delay with the ideal-force design is refused
    in one line naming the parameter."""
    spec = case("case1", drive="current_amplifier", command_delay="one_step")
    spec["controller"]["command_delay"] = "one_step"
    with pytest.raises(CaseError, match="command_delay"):
        run_case(spec, warn=None)


def test_the_voltage_drive_without_the_coil_design_gets_no_voltage():
    """An ideal_force controller outputs V_cmd = 0: through the voltage drive the coil only
    brakes the shuttle (back-EMF), and the crank does not follow (the drive must match the
    design)."""
    spec = case("case1", drive="voltage")
    r = run_case(spec, warn=None)
    assert np.all(r.controller["V_cmd"] == 0.0) and np.all(r.actuator["V"] == 0.0)
    assert crank_error_deg(r) > 30.0


def test_a_saturated_supply_recovers_through_the_fmus():
    """V_max = 0.4 V on both the actuator and the controller's model, against the 0.57 V a linear
    rise asks for at its blend corners: the applied voltage clips there, the loop stays stable
    (the crank falls 4.6 deg behind), and the last 10 us of a 50 us dwell are back within
    0.01 deg (measured 5.4e-4 deg, as the law's own test in src/control/coil.rs)."""
    spec = coil_case("case1")
    spec.pop("expect")
    spec.pop("stop_time")
    spec["controller"]["profile"] = "dwell 5us; rise 10us to 88.93284768475533deg linear; dwell 50us"
    errors = {}
    for v_max in (10.0, 0.4):
        spec["controller"]["V_max"] = spec["actuator"]["V_max"] = v_max
        r = run_case(spec, warn=None)
        assert r.status == "OK" and r.steps == r.steps_planned
        e = np.abs(r.controller["theta_ref"] - r.plant["theta"]) * DEG
        settled = e[r.time > r.time[-1] - 10e-6].max()
        clipped = int(np.sum(np.abs(r.actuator["V"]) >= v_max))
        errors[v_max] = (e.max(), settled, clipped)
        assert np.max(np.abs(r.actuator["V"])) <= v_max
    print("V_max 10 V / 0.4 V: worst, last 10 us, clipped steps:", errors)
    assert errors[10.0][2] == 0 and errors[10.0][0] < 0.01
    worst, settled, clipped = errors[0.4]
    assert clipped > 0 and 0.1 < worst < 30.0 and settled < 0.01
