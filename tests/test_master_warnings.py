"""True figures and the masters' own warnings.

- The crank error every summary reports is theta_ref - plant.theta, the plant's crank against the
  reference; the controller's e_theta is printed beside it as its estimate. The issue's example:
  the crank changed on the plant only (`--set plant.r=50e-6` on case1) leaves the controller's
  estimate at 0.00138 deg while the plant is 11.9 deg off (measured 11.8957 deg).
- A master warns, in one line on stderr naming both values, when the FMUs' shared mechanism
  parameters differ, unless the case declares the mismatch (`"mismatch": [...]`); `both.` sets
  both and gives no warning. The status is then Warning.
- With an actuator in the loop and the controller's coil design, the coil parameters the two
  both declare (R_coil, L_coil, K_f, V_max, command_delay) are compared the same way: an
  actuator whose command_delay is immediate under a controller that designs for one_step is
  3.33 deg off on case1_coil, and the controller's estimate says the same, so only the warning
  tells the user why. An ideal_force controller uses none of them and is not compared.
- A master warns when omega_c h lies where the law's measured crank error exceeds 0.5 deg, with
  the largest steps for 0.01 / 0.1 / 0.5 deg; the contract's curves are re-measured here at a
  few steps.
Both masters say the same (the native one is compared with the Python one).
"""

from __future__ import annotations

import json
import math
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

from cosim import contract
from cosim.master import crank_error, max_abs_e_theta_deg, run_case

ROOT = pathlib.Path(__file__).resolve().parent.parent
NATIVE = ROOT / "target" / "release" / "cosim-native"
CASES = ROOT / "cases"
TRUE = contract.figure("max_e_theta")
ESTIMATE = contract.figure("max_e_theta_controller")
W_DEFAULT = 2 * math.pi * 60e3  # the controller's default PD: Kp = w^2, Kd = 2 w

MASTERS = {
    "python": [sys.executable, "-m", "cosim.master"],
    "native": [str(NATIVE)],
}


@pytest.fixture(scope="session", autouse=True)
def built():
    if not NATIVE.exists():
        pytest.exit(f"{NATIVE} is missing: run ./build_fmu.sh first", returncode=2)


def run(who: str, *args) -> tuple[int, str, list[str]]:
    """(exit status, stdout, the warning lines of stderr) of one master's run."""
    done = subprocess.run([*MASTERS[who], *map(str, args)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert "Traceback" not in done.stderr, done.stderr
    warnings = [line for line in done.stderr.splitlines() if line.startswith("warning: ")]
    return done.returncode, done.stdout, warnings


def figure(stdout: str, f: contract.Figure) -> float:
    m = re.search(re.escape(f.label) + r" = (\S+) deg", stdout)
    assert m, stdout
    return float(m.group(1))


def status(stdout: str) -> str:
    return stdout.split(": ", 1)[1].split(" ", 1)[0]


# --------------------------------------------------------------------------------------------
# True figures
# --------------------------------------------------------------------------------------------


def test_the_contract_figure_is_the_plants_crank_against_the_reference():
    assert (TRUE.signal, TRUE.minus) == ("controller.theta_ref", "plant.theta")
    assert (ESTIMATE.signal, ESTIMATE.minus) == ("controller.e_theta", None)
    assert check_alias("max_e_theta_deg") == "max_e_theta"
    # A figure over a difference: max |a - b| where the reference is away from the dead centres.
    cols = {name: np.zeros(3) for name in contract.column_names()}
    cols["controller.theta_ref"] = np.radians([10.0, 90.0, 100.0])
    cols["plant.theta"] = np.radians([0.0, 89.0, 100.5])
    cols["controller.e_theta"] = np.array([0.5, 1e-5, -2e-5])
    got = contract.figures(cols)
    assert got["max_e_theta"] == pytest.approx(math.radians(1.0), rel=1e-12)
    assert got["max_e_theta_controller"] == 2e-5


def check_alias(name: str) -> str:
    from cosim import check

    return check.TARGETS[name].figure.name


@pytest.mark.parametrize("who", MASTERS)
def test_the_crank_changed_on_the_plant_only_shows_the_real_error_and_warns(who):
    rc, out, warnings = run(who, CASES / "case1.json", "--set", "plant.r=50e-6")
    assert rc == 0
    assert figure(out, TRUE) == pytest.approx(11.8957, abs=5e-4)  # the plant is 11.9 deg off
    assert figure(out, ESTIMATE) == pytest.approx(0.00138, abs=1e-5)  # the controller believes it is on track
    assert status(out) == "Warning"
    assert warnings == ["warning: the controller's model differs from the plant: plant.r = 5e-05 but "
                        "controller.r = 4e-05 (set both with --set both.NAME=VALUE, or declare it in the case: "
                        "\"mismatch\": [\"r\"])"]


@pytest.mark.parametrize("who", MASTERS)
def test_both_changes_both_and_the_error_stays_small(who):
    rc, out, warnings = run(who, CASES / "case1.json", "--set", "both.r=50e-6")
    assert (rc, status(out), warnings) == (0, "OK", [])
    assert figure(out, TRUE) == figure(out, ESTIMATE) <= 0.01


@pytest.mark.parametrize("who", MASTERS)
def test_a_coil_parameter_changed_on_the_actuator_only_warns(who, tmp_path):
    rc, out, warnings = run(who, CASES / "case1_coil.json", "--set", "actuator.command_delay=immediate",
                            "--set", "actuator.L_coil=2e-5")
    assert (rc, status(out)) == (0, "Warning")
    assert figure(out, TRUE) > 1.0  # the controller designs each voltage for a delay the coil does not have
    assert warnings == ["warning: the controller's model differs from the actuator: actuator.L_coil = 2e-05 but "
                        "controller.L_coil = 1e-05; actuator.command_delay = 1 (immediate) but "
                        "controller.command_delay = 2 (one_step) (set both with --set both.NAME=VALUE, or declare it in "
                        "the case: \"mismatch\": [\"L_coil\", \"command_delay\"])"]
    # declared: measured, not warned of
    spec = json.loads((CASES / "case1_coil.json").read_text(encoding="utf-8"))
    spec["actuator"]["L_coil"] = 2e-5
    spec["mismatch"] = ["L_coil"]
    spec.pop("expect")
    case = tmp_path / "declared_coil.json"
    case.write_text(json.dumps(spec), encoding="utf-8")
    rc, out, warnings = run(who, case)
    assert (rc, status(out), warnings) == (0, "OK", [])
    # both. sets the actuator and the controller's model of it: the same figures as the two set alike
    pair = run(who, CASES / "case1_coil.json", "--set", "actuator.L_coil=2e-5", "--set", "controller.L_coil=2e-5")
    rc, out, warnings = run(who, CASES / "case1_coil.json", "--set", "both.L_coil=2e-5")
    assert (rc, status(out), warnings) == (0, "OK", [])
    assert out.splitlines()[1:] == pair[1].splitlines()[1:]  # the figures (the first line has the wall time)
    assert figure(out, TRUE) <= 0.01
    # the ideal_force controller ignores the coil parameters: nothing to compare
    rc, out, warnings = run(who, CASES / "case1.json", "--set", "actuator.L_coil=2e-5")
    assert (rc, status(out), warnings) == (0, "OK", [])


@pytest.mark.parametrize("who", MASTERS)
def test_a_declared_mismatch_is_not_warned_of_but_still_measured(who, tmp_path):
    spec = json.loads((CASES / "case1.json").read_text(encoding="utf-8"))
    spec["plant"]["r"] = 50e-6
    spec["plant"]["stiffness_model"] = "linear"
    spec["mismatch"] = ["r"]
    case = tmp_path / "declared.json"
    case.write_text(json.dumps(spec), encoding="utf-8")
    rc, out, warnings = run(who, case)
    assert rc == 0
    # r is declared, the stiffness model is not: one warning, naming the enumeration's items
    assert warnings == ["warning: the controller's model differs from the plant: plant.stiffness_model = 3 (linear) "
                        "but controller.stiffness_model = 1 (exact) (set both with --set both.NAME=VALUE, or "
                        "declare it in the case: \"mismatch\": [\"stiffness_model\"])"]
    spec["mismatch"] = ["r", "stiffness_model"]
    case.write_text(json.dumps(spec), encoding="utf-8")
    rc, out, warnings = run(who, case)
    assert (rc, status(out), warnings) == (0, "OK", [])
    assert figure(out, TRUE) > 5.0


def test_the_python_api_hands_the_warnings_to_the_caller(plant_fmu, controller_fmu, capsys):
    said: list[str] = []
    r = run_case(CASES / "case1.json", plant_fmu, controller_fmu, overrides={"plant": {"r": 50e-6}},
                 warn=said.append)
    assert capsys.readouterr().err == ""
    assert said == r.master_warnings and len(said) == 1 and said[0] in r.message
    assert r.status == "Warning"
    e = crank_error(r)
    assert np.array_equal(e, r.controller["theta_ref"] - r.plant["theta"])
    assert max_abs_e_theta_deg(r) == pytest.approx(11.8957, abs=5e-4)
    assert max_abs_e_theta_deg(r, estimate=True) == pytest.approx(0.00138, abs=1e-5)


# --------------------------------------------------------------------------------------------
# Step-size guidance
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("who", MASTERS)
def test_a_step_far_too_large_no_longer_says_ok(who):
    rc, out, warnings = run(who, CASES / "case2.json", "--step-size", "5e-6")
    assert rc == 0 and status(out) == "Warning"
    assert figure(out, TRUE) == pytest.approx(81.065, abs=1e-3)
    assert warnings == [
        "warning: step 5e-06 s is omega_c h = 1.88 for the controller's gains (omega_c = 3.77e+05 rad/s), where the "
        "law with sampled_data_compensation = true gives a crank error of about 81.1 deg (measured on the shipped "
        "cases, docs/step_size.md); for 0.01 deg: h <= 3.44e-08 s (e.g. 3e-08 s), 0.1 deg: h <= 1.11e-07 s "
        "(e.g. 1e-07 s), 0.5 deg: h <= 2.62e-07 s (e.g. 2.5e-07 s)"]


@pytest.mark.parametrize("who", MASTERS)
def test_the_step_it_suggests_for_half_a_degree_holds_it_without_a_warning(who):
    rc, out, warnings = run(who, CASES / "case2.json", "--step-size", "2.5e-7")
    assert (rc, status(out), warnings) == (0, "OK", [])
    assert figure(out, TRUE) <= 0.5


@pytest.mark.parametrize("who", MASTERS)
def test_the_papers_law_is_warned_of_at_the_default_step(who):
    rc, out, warnings = run(who, CASES / "case2.json", "--set", "controller.sampled_data_compensation=false")
    assert rc == 0 and status(out) == "Warning" and len(warnings) == 1
    assert "sampled_data_compensation = false gives a crank error of about 1.44 deg" in warnings[0]
    assert figure(out, TRUE) == pytest.approx(1.44, abs=0.005)


def test_faster_gains_move_the_warning_to_smaller_steps():
    """omega_c comes from the gains read from the controller: doubling the bandwidth (Kp = 4 w^2,
    Kd = 4 w) halves the steps it suggests."""
    w = 2 * W_DEFAULT
    rc, out, warnings = run("native", CASES / "case2.json", "--step-size", "5e-6", "--set", f"controller.Kp={w * w!r}",
                            "--set", f"controller.Kd={2 * w!r}")
    assert len(warnings) == 1 and f"omega_c = {w:.4g} rad/s" in warnings[0]
    assert "0.5 deg: h <= 1.31e-07 s" in warnings[0]


@pytest.mark.parametrize("h", [2e-8, 2e-7, 1e-6])
@pytest.mark.parametrize("law", ["true", "false"])
def test_the_contracts_curves_are_the_measured_ones(h, law):
    """The curve a master interpolates, at a measured step, is the worse of the two cases there as
    the native master measures it now (to the printed digits; scripts/step_size_table.py
    measures all of them)."""
    measured = []
    for case in ("case1", "case2"):
        rc, out, _ = run("native", CASES / f"{case}.json", "--step-size", repr(h), "--set",
                         f"controller.sampled_data_compensation={law}")
        measured.append(figure(out, TRUE))
    curve = contract.CURVES[law]
    worst_so_far = max(e for wh, e in curve if wh <= W_DEFAULT * h * (1 + 1e-3))
    assert contract.predicted_error_deg(law, W_DEFAULT * h) == pytest.approx(max(measured), rel=2e-3)
    assert worst_so_far == pytest.approx(max(measured), rel=2e-3)


def test_omega_c_of_the_gains():
    assert contract.omega_c(W_DEFAULT**2, 2 * W_DEFAULT, 0.0) == pytest.approx(W_DEFAULT, rel=1e-12)
    w = 2 * math.pi * 250e3  # the triple pole (s + w)^3 of a PID
    assert contract.omega_c(3 * w * w, 3 * w, w**3) == pytest.approx(w, rel=1e-5)
    assert math.isnan(contract.omega_c(0.0, 1.0, 0.0))
