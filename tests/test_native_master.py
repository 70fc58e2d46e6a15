"""The native master (`target/release/cosim-native`, crate native/) and the Python reference master
(`python -m cosim.master`) give the same results, compared as numbers, not as text: the same CSV
columns with the same samples, the same run line (status, time reached, steps, step size) and the
same summary figures, all of them named by the master contract (`cosim/contract.json`).

Tolerances, and why:

- Samples: |native - python| <= RTOL (|python| + peak of the column), per sample, RTOL = 1e-12.
  A signal that crosses zero is compared on its own scale, not on a value that happens to be near
  0. Both masters hand the same FMU binaries the same arguments in the same order, and both write
  text that reads back to the same double (Python %.17g, native the shortest round trip), so the
  samples are expected to agree exactly (they do today); the masters' own arithmetic is only
  t_k = t0 + k h. 1e-12 leaves room for last-bit differences (another libm, a reordered sum in a
  master) grown a thousandfold in a closed loop, and stays far below the smallest effect the
  closed-loop tests rely on (1e-5 of the error scale, 1e-9 deg).
- Figures computed from each master's CSV: the same RTOL, relative to the figure.
- Printed figures are rounded to the contract's decimals d: each must lie within half a unit of
  the d-th decimal (and RTOL) of the figure computed from its own CSV, and the two masters' printed
  values within one unit of it (two numbers 1e-12 apart can round to neighbours).
- Times and step sizes in the run line: RTOL relative.
- Three FMUs (a case with an `actuator` section, cases/*_coil.json): the exchange is the contract's
  actuator rule in both masters, call for call, and the masters' own arithmetic is still only
  t_k = t0 + k h (and, with --substeps, the same Taylor re-expansion of the force), so every
  recorded signal, the actuator's included, must be the same double: compared bit for bit.
"""

import contextlib
import io
import json
import math
import pathlib
import re
import subprocess

import numpy as np
import pytest

from cosim import contract
from cosim.master import main as python_main

ROOT = pathlib.Path(__file__).resolve().parent.parent
BINARY = ROOT / "target" / "release" / "cosim-native"
RTOL = 1e-12


@pytest.fixture(scope="session")
def native():
    if not BINARY.exists():
        pytest.exit(f"{BINARY} is missing: run ./build_fmu.sh (it builds the workspace) first", returncode=2)
    return str(BINARY)


def run_native(native, *args):
    done = subprocess.run([native, *args], capture_output=True, text=True, timeout=120)
    return done.returncode, done.stdout, done.stderr


def run_python(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = python_main(list(args))
    return rc, out.getvalue(), err.getvalue()


def both(native, plant_fmu, controller_fmu, tmp_path, *args, csv=True, actuator_fmu=None):
    """Runs both masters with the same arguments (and --actuator when given); (native, python) as
    (rc, stdout, stderr, csv)."""
    runs = []
    fmus = ["--plant", plant_fmu, "--controller", controller_fmu]
    fmus += ["--actuator", actuator_fmu] if actuator_fmu else []
    for who, run in (("native", lambda *a: run_native(native, *a)), ("python", run_python)):
        path = tmp_path / f"{who}.csv"
        extra = ["--csv", str(path)] if csv else []
        rc, out, err = run(*args, *fmus, *extra)
        runs.append((rc, out, err, path))
    return runs


# --------------------------------------------------------------------------------------------
# Reading what a master printed and wrote
# --------------------------------------------------------------------------------------------

HEAD = re.compile(
    r"^(?P<name>\S+): (?P<status>\w+) at t = (?P<t_end>\S+) s after (?P<steps>\d+)/(?P<planned>\d+) "
    r"steps of (?P<h>\S+) s[;,]"
)


def head(stdout):
    """The run line: name, status, time reached, steps done and planned, step size."""
    m = HEAD.search(stdout)
    assert m, stdout
    g = m.groupdict()
    return {"name": g["name"], "status": g["status"], "t_end": float(g["t_end"]), "steps": int(g["steps"]),
            "planned": int(g["planned"]), "h": float(g["h"])}


NUMBER = r"(nan|-?\d+(?:\.\d+)?)"


def printed_figures(stdout):
    """name -> (printed value, printed limit or None), in display units, for every figure of the
    contract, found by its label and unit."""
    out = {}
    for f in contract.FIGURES:
        unit = re.escape(" " + f.unit) if f.unit else ""
        limit = ""
        if f.limit_label:
            limit = rf"(?: \({re.escape(f.limit_label)} = {NUMBER}{unit}\))?"
        m = re.search(rf"{re.escape(f.label)} = {NUMBER}{unit}{limit}(?:,|$)", stdout, re.M)
        assert m, f"{f.name} not in {stdout!r}"
        out[f.name] = (float(m.group(1)), float(m.group(2)) if f.limit_label and m.group(2) else None)
    return out


def read_csv(path):
    """(header cells, name -> samples) of a master's CSV ('plant.x [m]' -> 'plant.x')."""
    with open(path, encoding="utf-8") as f:
        header = f.readline().rstrip("\n").split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    assert data.shape[1] == len(header)
    return header, {h.split(" [")[0]: data[:, i] for i, h in enumerate(header)}


def assert_close(got, ref, what, rtol=RTOL):
    assert abs(got - ref) <= rtol * abs(ref) or (math.isnan(got) and math.isnan(ref)), \
        f"{what}: native {got!r}, python {ref!r}"


# --------------------------------------------------------------------------------------------
# Comparisons
# --------------------------------------------------------------------------------------------


def assert_same_csv(native_csv, python_csv):
    """Same header (the contract's columns with the FMUs' units, the actuator's last in a
    three-FMU run), same number of samples, every column within RTOL; returns the columns
    (native, python)."""
    n_header, n = read_csv(native_csv)
    p_header, p = read_csv(python_csv)
    assert n_header == p_header
    names = [h.split(" [")[0] for h in n_header]
    actuator = [f"{contract.ACTUATOR}.{name}" for name in contract.ACTUATOR_OUTPUTS]
    assert names in (contract.column_names(), contract.column_names() + actuator)
    for name, ref in p.items():
        got = n[name]
        assert got.shape == ref.shape, name
        assert not np.isnan(got).any() and not np.isnan(ref).any(), f"{name} has NaN"
        bound = RTOL * (np.abs(ref) + np.max(np.abs(ref)))
        worst = np.max(np.abs(got - ref) - bound)
        assert worst <= 0.0, f"{name}: the masters differ by up to {np.max(np.abs(got - ref)):.3e}"
    return n, p


def assert_same_figures(native_out, python_out, native_cols, python_cols):
    """The figures of both CSVs agree within RTOL; each master printed its own CSV's figures to
    the contract's decimals; the printed figures and limits of both agree within one unit of the
    last decimal."""
    n_fig, p_fig = contract.figures(native_cols), contract.figures(python_cols)
    n_print, p_print = printed_figures(native_out), printed_figures(python_out)
    for f in contract.FIGURES:
        assert_close(n_fig[f.name], p_fig[f.name], f.name)
        unit = 10.0 ** -f.decimals
        for printed, computed in ((n_print[f.name][0], n_fig[f.name]), (p_print[f.name][0], p_fig[f.name])):
            if math.isnan(computed):
                assert math.isnan(printed), f.name
            else:
                assert abs(printed - computed * f.scale) <= 0.5 * unit + RTOL * abs(computed * f.scale), \
                    f"{f.name}: printed {printed}, computed {computed * f.scale}"
        (n_value, n_limit), (p_value, p_limit) = n_print[f.name], p_print[f.name]
        if not math.isnan(p_value):
            assert abs(n_value - p_value) <= unit * (1 + 1e-9), f"{f.name}: {n_value} vs {p_value}"
        assert (n_limit is None) == (p_limit is None), f"{f.name}: limit {n_limit} vs {p_limit}"
        if p_limit is not None:
            assert abs(n_limit - p_limit) <= unit * (1 + 1e-9), f"{f.name}: limit {n_limit} vs {p_limit}"
    return n_fig


def assert_same_head(native_out, python_out):
    n, p = head(native_out), head(python_out)
    for key in ("name", "status", "steps", "planned"):
        assert n[key] == p[key], (key, n[key], p[key])
    # The Python master prints times with 6 significant digits (%.6g), the native one in full.
    assert_close(n["t_end"], p["t_end"], "t_end", rtol=5e-6)
    assert_close(n["h"], p["h"], "step size", rtol=5e-6)
    return n


def assert_agree(runs):
    """Both runs ended alike and wrote the same data and figures; the native run's line."""
    (n_rc, n_out, n_err, n_csv), (p_rc, p_out, p_err, p_csv) = runs
    assert n_rc == p_rc, (n_rc, n_err, p_rc, p_err)
    line = assert_same_head(n_out, p_out)
    n_cols, p_cols = assert_same_csv(n_csv, p_csv)
    assert_same_figures(n_out, p_out, n_cols, p_cols)
    if line["status"] in ("OK", "Warning"):
        assert len(n_cols["time"]) == line["steps"] + 1  # t_0 .. t_n
    return line


# --------------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------------


def test_case1_agrees_with_the_python_master(native, plant_fmu, controller_fmu, tmp_path):
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(ROOT / "cases" / "case1.json"))
    assert runs[0][0] == 0, runs[0][2]
    line = assert_agree(runs)
    assert line == {"name": "case1", "status": "OK", "t_end": pytest.approx(1.2e-4, rel=RTOL), "steps": 6000,
                    "planned": 6000, "h": 2e-8}
    assert printed_figures(runs[0][1])["peak_sigma"][1] == 930.0  # sigma_ult, read from the plant


def test_a_profile_and_overrides_by_name_agree_with_the_python_master(native, plant_fmu, controller_fmu, tmp_path):
    profile = "rise 3us to 80deg harmonic; dwell 1us; return 2us poly345"
    case = tmp_path / "profile.json"
    case.write_text(json.dumps({"name": "profile"}))
    runs = both(
        native, plant_fmu, controller_fmu, tmp_path, str(case),
        "--set", f"controller.profile={profile}",
        "--set", "both.r=1e-4", "--set", "both.l=4e-4", "--set", "plant.stiffness_model=rational_fit",
        "--set", "controller.Ki=1e15", "--step-size", "5e-8", "--stop-time", "6e-6",
    )
    assert runs[0][0] == 0, runs[0][2]
    line = assert_agree(runs)
    assert line["steps"] == 120 and line["t_end"] == pytest.approx(6e-6, rel=RTOL)


def test_a_name_the_fmu_does_not_have_is_refused_by_both(native, plant_fmu, controller_fmu, tmp_path):
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(ROOT / "cases" / "case1.json"),
                "--set", "plant.no_such=1", csv=False)
    messages = []
    for rc, out, err, _ in runs:
        assert rc == 2, (out, err)
        assert "CompliantMechanism has no parameter 'no_such'; its parameters: E, I, L," in err
        assert len(err.splitlines()) == 1, err
        messages.append(err.split(": ", 1)[1])
    assert messages[0] == messages[1]  # the same words from both masters


def test_a_run_that_fails_ends_alike_in_both(native, plant_fmu, controller_fmu, tmp_path):
    """A plant 7x softer than the controller's model overshoots until it leaves its own stiffness
    model's range: fmi2DoStep returns fmi2Discard. Both masters keep the samples up to the last
    completed communication point and report the same status, time and step."""
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(ROOT / "cases" / "case2.json"),
                "--set", "plant.E=2e10", "--stop-time", "4e-5")
    assert runs[0][0] == 1, runs[0][2]
    line = assert_agree(runs)
    assert line["status"] == "Discard" and 0 < line["steps"] < line["planned"] == 2000
    for _, out, _, _ in runs:
        assert f"fmi2DoStep of the plant failed during stepping in step {line['steps']}" in out


def test_the_stop_time_comes_from_the_controllers_profile_duration(native, plant_fmu, controller_fmu, controller_md,
                                                                    tmp_path):
    """Without a stop time both masters run to start_time + the controller's profile_duration
    (read after fmi2EnterInitializationMode); a controller FMU without that variable is refused
    by both with one line naming it."""
    case = tmp_path / "nostop.json"
    case.write_text(json.dumps({"name": "nostop", "controller": {"profile": "rise 2us to 60deg; dwell 1us"},
                                "step_size": 5e-8}))
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(case))
    has_duration = any(v.name == "profile_duration" for v in controller_md.modelVariables)
    if has_duration:
        assert runs[0][0] == 0, runs[0][2]
        line = assert_agree(runs)
        assert line["planned"] == 60 and line["t_end"] == pytest.approx(3e-6, rel=RTOL)
    else:
        for rc, out, err, _ in runs:
            assert rc == 2 and out == "", (rc, out, err)
            lines = err.strip().splitlines()
            assert len(lines) == 1 and "profile_duration" in lines[0] and "no stop time" in lines[0], err



# --------------------------------------------------------------------------------------------
# Three FMUs: the actuator between the controller and the plant (the contract's actuator rule)
# --------------------------------------------------------------------------------------------


def assert_bit_for_bit(runs):
    """Both masters agree (assert_agree) and every recorded signal is the same double; the native
    run's line and columns."""
    line = assert_agree(runs)
    (_, n), (_, p) = read_csv(runs[0][3]), read_csv(runs[1][3])
    for name, ref in p.items():
        differs = np.flatnonzero(n[name] != ref)
        assert differs.size == 0, (f"{name}: {differs.size} samples differ, the first at t = "
                                   f"{n['time'][differs[0]]:.6g} s: native {n[name][differs[0]]!r}, "
                                   f"python {ref[differs[0]]!r}")
    return line, n


@pytest.mark.parametrize("order", ["standard", "feedthrough"])
@pytest.mark.parametrize("name", ["case1_coil", "case2_coil"])
def test_a_three_fmu_case_runs_bit_for_bit_as_in_the_python_master(native, plant_fmu, controller_fmu, actuator_fmu,
                                                                    tmp_path, name, order):
    """The coil cases (coil design, voltage drive) in both orders: the same samples of every
    signal, the actuator's recorded under its role; the force reaches the plant with the
    actuator's derivatives in both orders (the voltage drive), the summary says so alike."""
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(ROOT / "cases" / f"{name}.json"),
                "--order", order, actuator_fmu=actuator_fmu)
    assert runs[0][0] == 0, runs[0][2]
    line, cols = assert_bit_for_bit(runs)
    assert line["status"] == "OK" and line["steps"] == line["planned"] == {"case1_coil": 6000, "case2_coil": 7500}[name]
    for _, out, err, _ in runs:
        assert ", force derivatives to order 2;" in out.splitlines()[0] and "warning" not in err, (out, err)
    # the wiring is the three-FMU one: the plant's force is the actuator's, F = K_f i
    assert np.array_equal(cols["actuator.F"], 0.01 * cols["actuator.i"])
    assert np.max(np.abs(cols["actuator.i"])) > 1e-3 and np.max(np.abs(cols["controller.V_cmd"])) > 0.1


def amplified_case(tmp_path, **actuator) -> str:
    """case1 through the actuator's current amplifier (its defaults, or `actuator`), 20 us."""
    spec = json.loads((ROOT / "cases" / "case1.json").read_text(encoding="utf-8"))
    spec.pop("expect")
    spec.update(name="amplified", stop_time=2e-5, actuator=actuator)
    path = tmp_path / "amplified.json"
    path.write_text(json.dumps(spec))
    return str(path)


@pytest.mark.parametrize("order", ["standard", "feedthrough"])
def test_sub_steps_through_the_actuator_agree_bit_for_bit(native, plant_fmu, controller_fmu, actuator_fmu, tmp_path,
                                                          order):
    """The ideal-force controller through the current amplifier with 4 plant sub-steps: in the
    standard order the actuator's force is re-expanded with its derivatives at each sub-step, in
    the feedthrough order (current drive) it is held."""
    runs = both(native, plant_fmu, controller_fmu, tmp_path, amplified_case(tmp_path), "--order", order,
                "--substeps", "4", actuator_fmu=actuator_fmu)
    assert runs[0][0] == 0, runs[0][2]
    assert_bit_for_bit(runs)
    derivatives = order == "standard"
    for _, out, _, _ in runs:
        assert (", force derivatives to order 2, 4 plant sub-steps each;" in out) == derivatives, out
        assert ", 4 plant sub-steps each;" in out


def test_the_master_warnings_of_a_three_fmu_case_are_the_same(native, plant_fmu, controller_fmu, actuator_fmu,
                                                               tmp_path):
    """A controller hold that asks for derivatives (the plant gets the actuator's force instead),
    a mismatched mechanism and a step too large for the controller's law: the same warning lines
    from both masters, status Warning, and the same samples."""
    runs = both(native, plant_fmu, controller_fmu, tmp_path, amplified_case(tmp_path), "--set",
                "controller.hold=first_order", "--set", "plant.r=4.1e-5", "--step-size", "4e-7",
                actuator_fmu=actuator_fmu)
    assert runs[0][0] == 0, runs[0][2]
    line, _ = assert_bit_for_bit(runs)
    assert line["status"] == "Warning"
    warnings = [[w for w in err.splitlines() if w.startswith("warning: ")] for _, _, err, _ in runs]
    assert warnings[0] == warnings[1] and len(warnings[0]) == 3, warnings
    assert "reaches the plant through the actuator" in warnings[0][0]
    assert "plant.r = 4.1e-05 but controller.r = 4e-05" in warnings[0][1]
    assert warnings[0][2].startswith("warning: step 4e-07 s is omega_c h")


def test_a_three_fmu_run_that_fails_ends_alike_in_both(native, plant_fmu, controller_fmu, actuator_fmu, tmp_path):
    """Through a fast current amplifier a plant 7x softer than the controller's model leaves its
    stiffness model's range as it does with two FMUs: the same status, step and samples."""
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(ROOT / "cases" / "case2.json"),
                "--set", "plant.E=2e10", "--set", "actuator.amplifier_bandwidth=1e9", "--stop-time", "4e-5",
                actuator_fmu=actuator_fmu)
    assert runs[0][0] == 1, runs[0][2]
    line, _ = assert_bit_for_bit(runs)
    assert line["status"] == "Discard" and 0 < line["steps"] < line["planned"] == 2000
    for _, out, _, _ in runs:
        assert f"fmi2DoStep of the plant failed during stepping in step {line['steps']}" in out


@pytest.mark.parametrize("assignment, words", [
    ("actuator.R_col=5", "actuator.R_col: ElectromagneticActuator has no parameter 'R_col' (did you mean R_coil or "
                         "L_coil?); its parameters: K_f, L_coil, R_coil,"),
    ("actuator.drive=bogus", "actuator.drive = 'bogus': not an item of drive; its items: current_amplifier (1), "
                             "voltage (2)"),
])
def test_a_name_or_value_the_actuator_does_not_take_is_refused_by_both(native, plant_fmu, controller_fmu,
                                                                      actuator_fmu, tmp_path, assignment, words):
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(ROOT / "cases" / "case1_coil.json"),
                "--set", assignment, csv=False, actuator_fmu=actuator_fmu)
    messages = []
    for rc, out, err, _ in runs:
        assert rc == 2 and out == "", (out, err)
        assert words in err and len(err.splitlines()) == 1, err
        messages.append(err.split(": ", 1)[1])
    assert messages[0] == messages[1]


@pytest.mark.parametrize("assignment", ["controller.i=0.1", "actuator.v=1", "actuator.F_cmd=1e-4"])
def test_an_input_the_three_fmu_wiring_sets_is_not_the_cases(native, plant_fmu, controller_fmu, actuator_fmu,
                                                             tmp_path, assignment):
    """Both masters refuse a case value for an input their three-FMU wiring sets at every step
    (as they do for the two-FMU wiring's controller.x), in the same line."""
    runs = both(native, plant_fmu, controller_fmu, tmp_path, str(ROOT / "cases" / "case1_coil.json"),
                "--set", assignment, csv=False, actuator_fmu=actuator_fmu)
    name = assignment.split("=")[0]
    messages = []
    for rc, out, err, _ in runs:
        assert rc == 2 and out == "" and len(err.splitlines()) == 1, (out, err)
        messages.append(err.split(": ", 1)[1])
    assert messages[0] == messages[1]
    assert messages[0].startswith(f"{name} is an input the master sets at every step from another FMU"), messages
