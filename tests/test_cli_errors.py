"""Errors for people: every mistake on the command line of `python -m cosim.master`,
`python -m cosim.check`, `python -m cosim.main_job`, `cosim-native` and `cosim-native check`
gives exit status 2 and ONE line on stderr naming what was wrong and what would be right, never a
traceback (one only with --debug, for the Python commands).

Each command runs as a subprocess, as a user runs it. The examples are the issue's: a parameter
in the wrong case (`controller.kp`), a step that does not divide the stop time (4 us of 150 us),
a value with a decimal comma (`1,4e11`); and the others: a value an FMU refuses, a missing case
file, a case file that is not JSON, a misspelt case key, an unknown option, an output set as a
parameter, an unknown enumeration item, a `mismatch` list naming a parameter the FMUs do not
share.
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import pytest
from fmpy import read_model_description

ROOT = pathlib.Path(__file__).resolve().parent.parent
NATIVE = ROOT / "target" / "release" / "cosim-native"
CASE2 = ROOT / "cases" / "case2.json"

#: The commands that run one case with --set / --step-size.
RUNNERS = {
    "python -m cosim.master": [sys.executable, "-m", "cosim.master"],
    "cosim-native": [str(NATIVE)],
}
#: The commands that check case files.
CHECKERS = {
    "python -m cosim.check": [sys.executable, "-m", "cosim.check"],
    "cosim-native check": [str(NATIVE), "check"],
}


@pytest.fixture(scope="session", autouse=True)
def built():
    if not NATIVE.exists():
        pytest.exit(f"{NATIVE} is missing: run ./build_fmu.sh first", returncode=2)


def one_line_error(command: list[str], *args) -> str:
    """Runs the command; asserts exit status 2, one line on stderr, no traceback anywhere; the
    line."""
    done = subprocess.run([*command, *map(str, args)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2, (done.returncode, done.stdout, done.stderr)
    assert "Traceback" not in done.stdout + done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    return lines[0]


def case_file(tmp_path, name: str, **changes) -> pathlib.Path:
    """cases/case2.json with `changes` on top (plant / controller merged), without its expect
    block's reference (so the check does not need the file)."""
    spec = json.loads(CASE2.read_text(encoding="utf-8"))
    spec["expect"].pop("reference")
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(spec.get(key), dict):
            spec[key].update(value)
        else:
            spec[key] = value
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(spec), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def controller_parameters() -> list[str]:
    md = read_model_description(str(ROOT / "dist" / "FeedbackLinearizingController.fmu"))
    return sorted(v.name for v in md.modelVariables if v.causality == "parameter")


def listed(line: str, after: str) -> list[str]:
    return line.split(after, 1)[1].split(", ")


# --------------------------------------------------------------------------------------------
# Running one case
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("who", RUNNERS)
def test_a_name_in_the_wrong_case_gets_the_nearest_parameter_and_only_parameters(who, controller_parameters):
    line = one_line_error(RUNNERS[who], CASE2, "--set", "controller.kp=1e11")
    assert line.startswith(f"{who}: controller.kp: FeedbackLinearizingController has no parameter 'kp' "
                           f"(did you mean Kp?); its parameters: "), line
    names = listed(line, "its parameters: ")
    assert names == controller_parameters
    for output in ("F", "theta_ref", "e_theta", "profile_duration", "x"):
        assert output not in names


@pytest.mark.parametrize("who", RUNNERS)
def test_a_step_that_does_not_divide_the_stop_time_gets_the_nearest_ones(who):
    line = one_line_error(RUNNERS[who], CASE2, "--step-size", "4e-6")
    assert line == (f"{who}: stop_time - start_time = 0.00015 s is not a whole number of steps of 4e-06 s "
                    "(37.5 steps); steps that divide it: 3.75e-06 s (40 steps) or 5e-06 s (30 steps); or a stop "
                    "time of 0.000148 or 0.000152 s")


@pytest.mark.parametrize("who", RUNNERS)
def test_a_decimal_comma_is_named_with_the_number_meant(who):
    line = one_line_error(RUNNERS[who], CASE2, "--set", "controller.Kp=1,4e11")
    assert line == (f"{who}: controller.Kp = '1,4e11': not a number; Kp is a Real (did you mean 1.4e11? the "
                    "decimal point is '.')")


@pytest.mark.parametrize("who", RUNNERS)
@pytest.mark.parametrize("assignment, words", [
    ("controller.Ki=1e30", ["the controller FMU refused the case in initialization: ",
                            "Ki = 1e30 breaks the rule Ki < Kp*Kd"]),
    ("controller.profile=rise 10 to 60deg", ["the controller FMU refused the case in initialization: ",
                                             "expected a time unit"]),
    ("plant.c=1e9", ["the plant FMU refused the case in initialization: ", "c = 1e9 breaks the rule"]),
])
def test_a_value_the_fmu_refuses_is_passed_on_in_its_words(who, assignment, words):
    line = one_line_error(RUNNERS[who], CASE2, "--set", assignment)
    for w in words:
        assert w in line, line


@pytest.mark.parametrize("who", RUNNERS)
@pytest.mark.parametrize("assignment, expected", [
    ("controller.e_theta=1", "controller.e_theta is an output of FeedbackLinearizingController, not a parameter; "
                             "its parameters: E, F_max"),
    ("plant.F=1", "plant.F is an input the master sets at every step from another FMU; its parameters: E, I"),
    ("both.stiffness_model=exakt", "plant.stiffness_model = 'exakt': not an item of stiffness_model (did you mean "
                                   "exact?); its items: exact (1), rational_fit (2), linear (3)"),
    ("controller.sampled_data_compensation=yes", "controller.sampled_data_compensation = 'yes': "
                                                 "sampled_data_compensation is a Boolean, give true or false"),
    ("plant.n_series=2.5", "plant.n_series = 2.5: n_series is an Integer, give a whole number"),
])
def test_a_value_that_does_not_fit_its_variable_is_named(who, assignment, expected):
    line = one_line_error(RUNNERS[who], CASE2, "--set", assignment)
    assert line.startswith(f"{who}: {expected}"), line


@pytest.mark.parametrize("who", RUNNERS)
def test_a_missing_or_malformed_case_file_is_named(who, tmp_path):
    line = one_line_error(RUNNERS[who], tmp_path / "nope.json")
    assert line == f"{who}: cannot read the case file {tmp_path / 'nope.json'}: No such file or directory"
    bad = tmp_path / "bad.json"
    bad.write_text('{"plant": {"r": 1e-4,}}', encoding="utf-8")
    line = one_line_error(RUNNERS[who], bad)
    assert line.startswith(f"{who}: {bad}: not valid JSON: ") and "line 1 column 22" in line, line


@pytest.mark.parametrize("who", [*RUNNERS, *CHECKERS])
def test_a_misspelt_case_key_is_not_ignored(who, tmp_path):
    case = case_file(tmp_path, "key", stepsize=4e-8)
    line = one_line_error({**RUNNERS, **CHECKERS}[who], case)
    assert line.startswith(f"{who}: {case}: case: unknown key 'stepsize' (did you mean step_size or substeps?); a case has: "
                           "name, description, plant, controller, step_size,"), line


@pytest.mark.parametrize("who", RUNNERS)
def test_an_undeclarable_mismatch_gets_the_nearest_shared_parameter(who, tmp_path):
    case = case_file(tmp_path, "typo", mismatch=["stifness_model"])
    line = one_line_error(RUNNERS[who], case)
    assert line.startswith(f"{who}: {case}: case: 'mismatch': \"stifness_model\" is not a parameter the controller "
                           "shares with the plant or the actuator (did you mean stiffness_model?); they are: m, c, E, I, "
                           "L, h, n_series"), line


@pytest.mark.parametrize("who", RUNNERS)
@pytest.mark.parametrize("args, words", [
    (["--bogus"], ["--bogus", "(see --help)"]),
    (["--step-size", "abc"], ["--step-size", "abc", "(see --help)"]),
    # (the Python master also takes actuator.NAME=VALUE, which the native one does not run)
    (["--set", "Kp=1"], ["expected plant.NAME=VALUE, controller.NAME=VALUE", "both.NAME=VALUE", "got 'Kp=1'"]),
    (["--plant", "nowhere.fmu"], ["nowhere.fmu"]),
    (["--plant", "README.md"], ["cannot load README.md"]),
])
def test_bad_usage_is_one_line(who, args, words):
    line = one_line_error(RUNNERS[who], CASE2, *args)
    for w in words:
        assert w in line, line


def test_debug_shows_the_traceback():
    done = subprocess.run([sys.executable, "-m", "cosim.master", str(CASE2), "--set", "controller.kp=1", "--debug"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2
    assert "Traceback" in done.stderr and "CaseError" in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("python -m cosim.master: controller.kp:")


# --------------------------------------------------------------------------------------------
# Checking case files
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("who", CHECKERS)
@pytest.mark.parametrize("changes, expected", [
    ({"controller": {"kp": 1e11}}, "controller.kp: FeedbackLinearizingController has no parameter 'kp' (did you mean "
                                   "Kp?); its parameters: "),
    ({"step_size": 4e-6}, "stop_time - start_time = 0.00015 s is not a whole number of steps of 4e-06 s (37.5 "
                          "steps); steps that divide it: 3.75e-06 s (40 steps) or 5e-06 s (30 steps)"),
    ({"controller": {"Kp": "1,4e11"}}, "controller.Kp = '1,4e11': not a number; Kp is a Real (did you mean 1.4e11?"),
    ({"controller": {"Ki": 1e30}}, "the controller FMU refused the case in initialization: "),
    ({"mismatch": ["stifness_model"]}, "case: 'mismatch': \"stifness_model\" is not a parameter the controller "
                                       "shares with the plant or the actuator (did you mean stiffness_model?)"),
])
def test_the_check_names_what_is_wrong_in_a_case(who, tmp_path, changes, expected):
    case = case_file(tmp_path, "wrong", **changes)
    line = one_line_error(CHECKERS[who], case)
    assert line.startswith(f"{who}: {case}: {expected}"), line


@pytest.mark.parametrize("who", CHECKERS)
def test_the_check_names_a_missing_or_malformed_case_file(who, tmp_path):
    line = one_line_error(CHECKERS[who], tmp_path / "nope.json")
    assert line == f"{who}: cannot read {tmp_path / 'nope.json'}: No such file or directory"
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    line = one_line_error(CHECKERS[who], bad)
    assert line.startswith(f"{who}: {bad}: "), line
    line = one_line_error(CHECKERS[who], CASE2, "--bogus")
    assert "--bogus" in line and "(see --help)" in line


# --------------------------------------------------------------------------------------------
# The main job
# --------------------------------------------------------------------------------------------


MAIN_JOB = [sys.executable, "-m", "cosim.main_job"]


def test_the_main_job_names_a_bad_case_and_bad_usage(tmp_path):
    out = tmp_path / "results"
    line = one_line_error(MAIN_JOB, "--out", out, "--cases", tmp_path / "nope.json")
    assert line == f"python -m cosim.main_job: cannot read the case file {tmp_path / 'nope.json'}: No such file or " \
                   "directory"
    wrong = case_file(tmp_path, "wrong", controller={"kp": 1e11})
    line = one_line_error(MAIN_JOB, "--out", out, "--cases", wrong)
    assert "controller.kp: FeedbackLinearizingController has no parameter 'kp' (did you mean Kp?)" in line
    line = one_line_error(MAIN_JOB, "--bogus")
    assert line == "python -m cosim.main_job: unrecognized arguments: --bogus (see --help)"
    line = one_line_error(MAIN_JOB, "--out", out, "--plant", tmp_path / "none.fmu")
    assert line == f"python -m cosim.main_job: --plant: no FMU at {tmp_path / 'none.fmu'} (build it with ./build_fmu.sh)"
