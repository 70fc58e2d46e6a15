"""The native master (`target/release/cosim-native`, crate native/) gives the Python reference
master's results: the same CSV columns, the same samples to 1e-12 relative, no NaN, and the same
summary figures.

"Relative" is per sample, |native - python| <= 1e-12 (|python| + peak of the column): a signal
that crosses zero is compared on its own scale, not on a value that happens to be near 0.
"""

import math
import pathlib
import re
import subprocess

import numpy as np
import pytest

from cosim.master import max_abs_e_theta_deg, run_case

ROOT = pathlib.Path(__file__).resolve().parent.parent
BINARY = ROOT / "target" / "release" / "cosim-native"
RTOL = 1e-12


@pytest.fixture(scope="session")
def native():
    if not BINARY.exists():
        pytest.exit(f"{BINARY} is missing: run ./build_fmu.sh (it builds the workspace) first", returncode=2)
    return str(BINARY)


def run_native(native, plant_fmu, controller_fmu, csv, *args):
    cmd = [native, *args, "--plant", plant_fmu, "--controller", controller_fmu, "--csv", str(csv)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"{cmd} exited {done.returncode}: {done.stderr}"
    return done.stdout


def read_csv(path):
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data


def python_header(result):
    return result.header()


def assert_same_columns(csv, result):
    header, data = read_csv(csv)
    assert header == python_header(result)
    cols = result.columns()
    assert data.shape == (len(result.time), len(cols))
    assert not np.isnan(data).any(), "native CSV has NaN"
    for i, (name, ref) in enumerate(cols.items()):
        assert not np.isnan(ref).any(), f"python {name} has NaN"
        got = data[:, i]
        scale = np.max(np.abs(ref))
        worst = np.max(np.abs(got - ref) - RTOL * (np.abs(ref) + scale))
        assert worst <= 0.0, f"{name}: native differs from python by up to {np.max(np.abs(got - ref)):.3e}"


def figures(stdout):
    """The summary figures the native master prints (second line)."""
    pattern = (
        r"peak \|x\| = ([\d.]+) um, peak u_beam = ([\d.]+), max \|e_theta\| .*? = ([\d.]+) deg, "
        r"max sigma = ([\d.]+) MPa \(sigma_ult = ([\d.]+) MPa\), max \|F\| = ([\d.]+) uN"
    )
    m = re.search(pattern, stdout)
    assert m, stdout
    return [float(g) for g in m.groups()]


def test_case1_equals_the_python_master(native, plant_fmu, controller_fmu, tmp_path):
    csv = tmp_path / "case1.csv"
    stdout = run_native(native, plant_fmu, controller_fmu, csv, str(ROOT / "cases" / "case1.json"))
    result = run_case(ROOT / "cases" / "case1.json", plant_fmu, controller_fmu)
    assert result.status == "OK" and result.steps == 6000
    assert stdout.startswith("case1: OK at t = 0.00012 s after 6000/6000 steps of 2e-08 s")
    assert_same_columns(csv, result)

    peak_x, peak_u, e_theta, sigma, sigma_ult, peak_f = figures(stdout)
    p, c = result.plant, result.controller
    assert peak_x == round(np.max(np.abs(p["x"])) * 1e6, 4)
    assert peak_u == round(np.max(np.abs(p["u_beam"])), 4)
    assert e_theta == round(max_abs_e_theta_deg(result), 5)
    assert sigma == round(np.max(np.abs(p["sigma"])) / 1e6, 1)
    assert sigma_ult == 930.0
    assert peak_f == round(np.max(np.abs(c["F"])) * 1e6, 2)


def test_a_profile_and_overrides_by_name_equal_the_python_master(native, plant_fmu, controller_fmu, tmp_path):
    profile = "rise 3us to 80deg harmonic; dwell 1us; return 2us poly345"
    csv = tmp_path / "profile.csv"
    run_native(
        native, plant_fmu, controller_fmu, csv,
        "--profile", profile,
        "--set", "both.r=1e-4", "--set", "both.l=4e-4", "--set", "plant.stiffness_model=rational_fit",
        "--set", "controller.Ki=1e15", "--step-size", "5e-8",
    )
    case = {"plant": {}, "controller": {}, "step_size": 5e-8, "stop_time": 6e-6}
    overrides = {
        "both": {"r": 1e-4, "l": 4e-4},
        "plant": {"stiffness_model": "rational_fit"},
        "controller": {"profile": profile, "Ki": 1e15},
    }
    result = run_case(case, plant_fmu, controller_fmu, overrides=overrides)
    assert result.ok and result.steps == 120  # the stop time is the profile's duration, 6 us
    assert_same_columns(csv, result)
    assert math.isclose(result.time[-1], 6e-6, rel_tol=1e-12)


def test_a_name_the_fmu_does_not_have_is_refused(native, plant_fmu, controller_fmu, tmp_path):
    done = subprocess.run(
        [native, str(ROOT / "cases" / "case1.json"), "--set", "plant.no_such=1",
         "--plant", plant_fmu, "--controller", controller_fmu],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert "has no variable 'no_such'" in done.stderr


def test_a_run_that_fails_ends_like_the_python_master(native, plant_fmu, controller_fmu, tmp_path):
    """A plant 7x softer than the controller's model overshoots until the controller's spring
    model refuses x: fmi2GetReal returns fmi2Error. Both masters keep the samples up to the last
    completed communication point and report the same status, time and step."""
    csv = tmp_path / "fail.csv"
    case = str(ROOT / "cases" / "case2.json")
    cmd = [native, case, "--set", "plant.E=2e10", "--stop-time", "4e-5",
           "--plant", plant_fmu, "--controller", controller_fmu, "--csv", str(csv)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    result = run_case(case, plant_fmu, controller_fmu, overrides={"plant": {"E": 2e10}}, stop_time=4e-5)
    assert result.status == "Error" and 0 < result.steps < 2000
    head = f"case2: Error at t = {result.t_end:.6g} s after {result.steps}/2000 steps of 2e-08 s"
    assert done.stdout.startswith(head), done.stdout
    assert f"fmi2GetReal failed during stepping in step {result.steps}" in done.stdout
    assert_same_columns(csv, result)
