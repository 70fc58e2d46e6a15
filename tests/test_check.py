"""The check command of both masters (`python -m cosim.check`, `cosim-native check`): a case's
expect block, the exit status (0 holds, 1 fails, 2 bad usage or input, one line on stderr), the
JUnit XML and markdown reports, the reference files, and the same verdict from both masters.

The cases are made in tmp_path from the shipped case files, with absolute reference paths, so
the tests run from any directory. The JUnit files are checked for the structure CI systems read
(testsuites / testsuite / testcase / failure, with consistent tests/failures/errors counts).
"""

import contextlib
import csv
import io
import json
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from cosim import check

ROOT = pathlib.Path(__file__).resolve().parent.parent
BINARY = ROOT / "target" / "release" / "cosim-native"
CASES = ROOT / "cases"
EXPECTED = ROOT / "expected"


@pytest.fixture(scope="session")
def native():
    if not BINARY.exists():
        pytest.exit(f"{BINARY} is missing: run ./build_fmu.sh (it builds the workspace) first", returncode=2)
    return str(BINARY)


def run_native(native, *args, cwd=ROOT):
    done = subprocess.run([native, "check", *map(str, args)], capture_output=True, text=True, timeout=120, cwd=cwd)
    return done.returncode, done.stdout, done.stderr


def run_python(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = check.main([str(a) for a in args])
    return rc, out.getvalue(), err.getvalue()


def both(native, plant_fmu, controller_fmu, tmp_path, *args, tag=""):
    """Runs both masters' check with the same arguments and a JUnit report each:
    {master: (rc, stdout, stderr, junit path)}."""
    runs = {}
    for who, run in (("native", lambda *a: run_native(native, *a)), ("python", run_python)):
        junit = tmp_path / f"{who}{tag}.xml"
        rc, out, err = run(*args, "--plant", plant_fmu, "--controller", controller_fmu, "--junit", junit)
        runs[who] = (rc, out, err, junit)
    return runs


def read_junit(path):
    """{test case name: (passed, failure message or None, system-out)} of a JUnit report, after
    checking the structure and the counts a CI system reads."""
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites"
    cases = {}
    total = failed = 0
    for suite in root:
        assert suite.tag == "testsuite"
        tcs = suite.findall("testcase")
        fails = [tc for tc in tcs if tc.find("failure") is not None]
        assert int(suite.get("tests")) == len(tcs)
        assert int(suite.get("failures")) == len(fails)
        assert int(suite.get("errors")) == 0
        float(suite.get("time"))
        for tc in tcs:
            name = tc.get("name")
            assert name.startswith(suite.get("name") + "/") and tc.get("classname") == suite.get("name")
            assert name not in cases
            f = tc.find("failure")
            if f is not None:
                assert f.get("message") and f.get("type") == "expectation"
            cases[name] = (f is None, None if f is None else f.get("message"), tc.findtext("system-out"))
        total += len(tcs)
        failed += len(fails)
    assert (int(root.get("tests")), int(root.get("failures")), int(root.get("errors"))) == (total, failed, 0)
    return cases


def same_verdicts(runs):
    """Both masters exited alike and gave every expectation the same verdict and message."""
    (n_rc, _, n_err, n_junit), (p_rc, _, p_err, p_junit) = runs["native"], runs["python"]
    assert n_rc == p_rc, (n_rc, n_err, p_rc, p_err)
    n, p = read_junit(n_junit), read_junit(p_junit)
    assert n == p
    return n


def make_case(tmp_path, name, base="case1", expect=None, reference=True, **changes):
    """A case file in tmp_path: the shipped `base` with `changes` on top, its expect block
    updated by `expect` (a key set to None is removed), its reference copied into tmp_path."""
    spec = json.loads((CASES / f"{base}.json").read_text(encoding="utf-8"))
    spec["name"] = name
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(spec.get(key), dict):
            spec[key].update(value)
        else:
            spec[key] = value
    block = spec["expect"]
    if reference:
        ref = tmp_path / f"{name}.csv"
        ref.write_bytes((EXPECTED / f"{base}.csv").read_bytes())
        block["reference"]["file"] = str(ref)
    for key, value in (expect or {}).items():
        if value is None:
            block.pop(key, None)
        else:
            block[key] = value
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(spec, indent=2), encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------
# The shipped cases
# --------------------------------------------------------------------------------------------


def test_the_shipped_cases_hold_their_expectations(native, plant_fmu, controller_fmu, tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)  # their reference paths are relative to the project root
    md = tmp_path / "check.md"
    runs = both(native, plant_fmu, controller_fmu, tmp_path, CASES / "case1.json", CASES / "case2.json",
                "--markdown", md)
    verdicts = same_verdicts(runs)
    assert runs["native"][0] == 0, runs["native"][1:3]
    keys = ["status", "peak_x", "max_e_theta_deg", "max_sigma", "reference"]
    assert sorted(verdicts) == sorted(f"{c}/{k}" for c in ("case1", "case2") for k in keys)
    assert all(passed for passed, _, _ in verdicts.values())
    assert "measured 3.77206e-05 m, bound in [3.75e-05, 3.8e-05] m" in verdicts["case1/peak_x"][2]
    assert "measured 0.00341291 deg, bound <= 0.01 deg" in verdicts["case2/max_e_theta_deg"][2]
    table = [line for line in md.read_text(encoding="utf-8").splitlines() if line.startswith("| ")]
    assert table[0] == "| result | expectation | measured | bound | margin |"
    assert len(table) == 1 + 10 and all(row.startswith("| pass | case") for row in table[1:])


def test_the_three_fmu_cases_hold_their_expectations_in_both(native, plant_fmu, controller_fmu, tmp_path,
                                                             monkeypatch):
    """The coil cases (an actuator section: three FMUs) are checked by both masters, with the same
    verdicts and messages; a bound their run misses fails alike in both."""
    monkeypatch.chdir(ROOT)
    runs = both(native, plant_fmu, controller_fmu, tmp_path, CASES / "case1_coil.json", CASES / "case2_coil.json")
    verdicts = same_verdicts(runs)
    assert runs["native"][0] == 0, runs["native"][1:3]
    keys = ["status", "peak_x", "max_e_theta_deg", "max_sigma"]
    assert sorted(verdicts) == sorted(f"{c}_coil/{k}" for c in ("case1", "case2") for k in keys)
    assert all(passed for passed, _, _ in verdicts.values())
    tight = make_case(tmp_path, "tight_coil", base="case1_coil", reference=False,
                      expect={"max_e_theta_deg": {"max": 1e-5}})
    runs = both(native, plant_fmu, controller_fmu, tmp_path, tight, tag="_tight")
    verdicts = same_verdicts(runs)
    assert runs["native"][0] == 1
    assert [k for k, (passed, _, _) in verdicts.items() if not passed] == ["tight_coil/max_e_theta_deg"]


def test_the_shipped_references_are_the_current_run(native, plant_fmu, controller_fmu, tmp_path):
    """--update-reference from either master rewrites a reference to the same bytes as the
    committed file (the values are the run's samples, in the shortest text that reads back)."""
    for who in ("native", "python"):
        case = make_case(tmp_path, f"again_{who}")
        ref = pathlib.Path(json.loads(case.read_text())["expect"]["reference"]["file"])
        ref.unlink()
        run = (lambda *a: run_native(native, *a)) if who == "native" else run_python
        rc, out, err = run(case, "--update-reference", "--plant", plant_fmu, "--controller", controller_fmu)
        assert rc == 0, (who, out, err)
        assert f"again_{who}: wrote {ref} (121 samples of plant.x, plant.theta, controller.F)" in out
        assert ref.read_bytes() == (EXPECTED / "case1.csv").read_bytes(), who


def test_update_reference_writes_a_signal_the_old_file_lacks(native, plant_fmu, controller_fmu, tmp_path):
    """A signal added to an expectation is not in its old reference: the check refuses the file
    (exit 2, naming the column), and --update-reference rewrites it without reading it first."""
    case = make_case(tmp_path, "more")
    spec = json.loads(case.read_text())
    spec["expect"]["reference"]["signals"].append("controller.e_theta")
    case.write_text(json.dumps(spec))
    for who, run in (("native", lambda *a: run_native(native, *a)), ("python", run_python)):
        fmus = ("--plant", plant_fmu, "--controller", controller_fmu)
        rc, out, err = run(case, *fmus)
        assert rc == 2 and "no column controller.e_theta" in err, (who, err)
        rc, out, err = run(case, "--update-reference", *fmus)
        assert rc == 0 and "wrote" in out and "controller.e_theta" in out, (who, out, err)
        rc, out, err = run(case, *fmus)
        assert rc == 0, (who, out, err)
        ref = tmp_path / "more.csv"
        ref.write_bytes((EXPECTED / "case1.csv").read_bytes())


def test_a_reference_of_the_actuators_signals_is_written_and_held_alike(native, plant_fmu, controller_fmu,
                                                                        tmp_path):
    """A three-FMU case's reference may name the actuator's signals (its coil current and
    voltage): --update-reference from either master writes the same bytes, and both then hold
    it; the current scaled by 1 + 1e-6 at one sample fails there in both."""
    spec = json.loads((CASES / "case1_coil.json").read_text(encoding="utf-8"))
    spec["stop_time"] = 2e-5
    spec["expect"] = {"status": "ok", "reference": {"file": "", "signals": ["plant.x", "actuator.i", "actuator.V"],
                                                    "rel_tol": 1e-9, "abs_tol": 1e-15, "every": 50}}
    written = {}
    for who, run in (("native", lambda *a: run_native(native, *a)), ("python", run_python)):
        spec["name"] = f"coil_{who}"
        spec["expect"]["reference"]["file"] = str(tmp_path / f"coil_{who}.csv")
        case = tmp_path / f"coil_{who}.json"
        case.write_text(json.dumps(spec), encoding="utf-8")
        fmus = ("--plant", plant_fmu, "--controller", controller_fmu)
        rc, out, err = run(case, "--update-reference", *fmus)
        assert rc == 0 and "(21 samples of plant.x, actuator.i, actuator.V)" in out, (who, out, err)
        written[who] = (tmp_path / f"coil_{who}.csv").read_bytes()
        rc, out, err = run(case, *fmus)
        assert rc == 0, (who, out, err)
    assert written["native"] == written["python"]
    assert written["native"].splitlines()[0] == b"time [s],plant.x [m],actuator.i [A],actuator.V [V]"
    corrupt(tmp_path / "coil_native.csv", 10, "actuator.i", 1 + 1e-6)
    (tmp_path / "coil_python.csv").write_bytes((tmp_path / "coil_native.csv").read_bytes())
    for who, run in (("native", lambda *a: run_native(native, *a)), ("python", run_python)):
        rc, out, err = run(tmp_path / f"coil_{who}.json", "--plant", plant_fmu, "--controller", controller_fmu)
        assert rc == 1 and "actuator.i" in out, (who, out, err)


# --------------------------------------------------------------------------------------------
# Pass, just over a bound, a corrupted reference: both masters, the same verdicts
# --------------------------------------------------------------------------------------------


def test_a_case_meant_to_pass_passes_in_both(native, plant_fmu, controller_fmu, tmp_path):
    case = make_case(tmp_path, "good", expect={"status": ["OK", "warning"], "peak_u_beam": {"min": 0.07, "max": 0.08},
                                              "peak_F": {"max": 120e-6}, "max_e_theta": {"max": 1e-4}})
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case)
    verdicts = same_verdicts(runs)
    assert runs["python"][0] == 0, runs["python"][1:3]
    assert len(verdicts) == 8 and all(v[0] for v in verdicts.values())
    assert verdicts["good/status"][2] == "measured OK, bound OK or Warning, margin n/a"
    assert verdicts["good/peak_u_beam"][2].startswith("measured 0.0754")  # dimensionless: no unit
    assert "pass good/peak_F: measured 0.000116609 N, bound <= 0.00012 N" in runs["native"][1]


def test_a_figure_just_over_its_bound_fails_with_value_bound_and_margin(native, plant_fmu, controller_fmu, tmp_path):
    """peak |x| is 37.7206 um: a bound of 37.72 um fails by half a nanometre."""
    case = make_case(tmp_path, "over", expect={"peak_x": {"min": 37.5e-6, "max": 37.72e-6}})
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case)
    verdicts = same_verdicts(runs)
    assert runs["native"][0] == 1
    failed = {name: v for name, v in verdicts.items() if not v[0]}
    assert list(failed) == ["over/peak_x"]
    message = failed["over/peak_x"][1]
    assert message.startswith("measured 3.77206e-05 m, bound in [3.75e-05, 3.772e-05] m, margin -5.6")
    assert message.endswith(" m (-0.00149 %)"), message
    for who in ("native", "python"):
        assert "  FAIL over/peak_x: measured 3.77206e-05 m" in runs[who][1]
        assert runs[who][1].rstrip().splitlines()[-2].endswith(": 5 expectations, 4 passed, 1 failed")


def corrupt(path, row, column, factor):
    """Multiplies one value of a reference CSV; returns (time, the old value, the new value)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    i = [h.split(" [")[0] for h in rows[0]].index(column)
    old = float(rows[row][i])
    rows[row][i] = repr(old * factor)
    with open(path, "w", newline="", encoding="utf-8") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)
    return float(rows[row][0]), old, float(rows[row][i])


def test_a_corrupted_reference_fails_at_its_worst_point(native, plant_fmu, controller_fmu, tmp_path):
    case = make_case(tmp_path, "corrupt")
    ref = tmp_path / "corrupt.csv"
    t_bad, x_old, x_bad = corrupt(ref, 47, "plant.x", 1 + 1e-5)  # beyond 1e-6 |x| + 1e-12 m
    corrupt(ref, 90, "controller.F", 1 + 5e-7)  # inside 1e-6 |F| + 1e-12 N
    md = tmp_path / "corrupt.md"
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case, "--markdown", md)
    verdicts = same_verdicts(runs)
    assert runs["native"][0] == 1
    assert [name for name, v in verdicts.items() if not v[0]] == ["corrupt/reference"]
    message = verdicts["corrupt/reference"][1]
    assert x_old != 0
    assert message.startswith(f"measured plant.x = {check.g(x_old)} m at t = {check.g(t_bad)} s, "
                              f"reference {check.g(x_bad)} m, bound "), message
    assert f"there (rel_tol 1e-06, abs_tol 1e-12; 121 samples of {ref}), margin -" in message
    ratio = abs(x_bad - x_old) / (1e-12 + 1e-6 * abs(x_bad))
    assert ratio > 1 and message.endswith(f" (deviation {check.g(ratio, 3)} times the band)"), message
    fail_rows = [r for r in md.read_text(encoding="utf-8").splitlines() if r.startswith("| **FAIL** |")]
    assert len(fail_rows) == 1 and fail_rows[0].startswith("| **FAIL** | corrupt/reference | plant.x = ")


def test_a_reference_on_another_time_grid_is_compared_by_interpolation(native, plant_fmu, controller_fmu, tmp_path):
    """A reference sampled between the run's communication points: the run is interpolated
    linearly onto its times. The reference below is that interpolation of the committed one at
    mid-step times (every 500th step); both masters pass it with a band of round-off (1e-15 m
    on a 4e-5 m signal), and a reference 0.1 % off fails at the point of the largest |x|."""
    case = make_case(tmp_path, "grid", reference=False)
    spec = json.loads(case.read_text())
    from cosim.master import run_case  # the run (both masters record the same samples)

    r = run_case(spec, plant_fmu, controller_fmu)
    t_mid = r.time[:-1:500] + r.step_size * 0.5
    x_mid = check.interpolate(r.time, r.plant["x"], t_mid)
    ref = tmp_path / "grid.csv"
    with open(ref, "w", encoding="utf-8") as f:
        f.write("time [s],plant.x [m]\n")
        f.writelines(f"{check.shortest(t)},{check.shortest(x)}\n" for t, x in zip(t_mid, x_mid))
    spec["expect"]["reference"] = {"file": str(ref), "signals": ["plant.x"], "abs_tol": 1e-15}
    case.write_text(json.dumps(spec))
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case)
    verdicts = same_verdicts(runs)
    assert runs["native"][0] == 0, verdicts
    assert verdicts["grid/reference"][0]
    x_far = x_mid * 1.001
    with open(ref, "w", encoding="utf-8") as f:
        f.write("time [s],plant.x [m]\n")
        f.writelines(f"{check.shortest(t)},{check.shortest(x)}\n" for t, x in zip(t_mid, x_far))
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case, tag="_far")
    verdicts = same_verdicts(runs)
    assert runs["native"][0] == 1
    worst = int(np.argmax(np.abs(x_far - x_mid)))
    assert verdicts["grid/reference"][1].startswith(f"measured plant.x = {check.g(x_mid[worst])} m at "
                                                    f"t = {check.g(t_mid[worst])} s, reference {check.g(x_far[worst])} m")


# --------------------------------------------------------------------------------------------
# A run past a Discard
# --------------------------------------------------------------------------------------------


def soft_plant(tmp_path, name, status="ok"):
    """Case II with a plant seven times softer than the controller's model (E = 2e10 Pa in the
    plant only, declared as a mismatch): it overshoots until x leaves the elastica's range and fmi2DoStep returns
    fmi2Discard at about 14 us."""
    return make_case(tmp_path, name, base="case2", plant={"E": 2e10}, stop_time=4e-5, mismatch=["E"],
                     expect={"status": status, "max_e_theta_deg": None})


def test_a_run_past_a_discard_fails_its_status_not_the_check(native, plant_fmu, controller_fmu, tmp_path):
    case = soft_plant(tmp_path, "soft")
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case)
    verdicts = same_verdicts(runs)
    for who in ("native", "python"):
        rc, out, err, _ = runs[who]
        assert rc == 1 and err == "", (who, err)
        assert "Traceback" not in out + err
    passed, message, _ = verdicts["soft/status"]
    assert not passed
    assert message.startswith("measured Discard, bound OK, margin n/a; the run ended at t = 1.40686e-05 s after "
                              "703/2000 steps"), message
    # The other expectations are evaluated on the samples recorded, and say so.
    early = "evaluated on the 704 samples recorded to t = 1.406e-05 s (the run ended with Discard)"
    for key in ("peak_x", "max_sigma", "reference"):
        assert early in verdicts[f"soft/{key}"][2], key
    assert not verdicts["soft/peak_x"][0] and "measured 0.000474388 m" in verdicts["soft/peak_x"][1]
    assert not verdicts["soft/max_sigma"][0]  # 1.29 GPa > sigma_ult before the discard
    ref = verdicts["soft/reference"]
    assert not ref[0] and "136 of the 151 reference samples lie outside the run's samples" in ref[1]
    # The JUnit failure of the status carries the master's message, the FMU's line among it.
    text = ET.parse(runs["native"][3]).getroot().find(".//testcase[@name='soft/status']/failure").text
    assert "fmi2DoStep of the plant failed during stepping in step 703" in text
    assert "outside the model's valid range" in text


def test_an_expected_discard_holds_case_insensitively_and_keeps_its_reference(native, plant_fmu, controller_fmu,
                                                                              tmp_path):
    case = soft_plant(tmp_path, "meant", status="DISCARD")
    ref = tmp_path / "meant.csv"
    before = ref.read_bytes()
    # --update-reference writes only when the status is the expected one: here it is, so the
    # partial run becomes the reference, and then its reference holds.
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case, "--update-reference")
    verdicts = same_verdicts(runs)
    assert verdicts["meant/status"][0] and verdicts["meant/reference"][0]
    assert ref.read_bytes() != before
    assert f"meant: wrote {ref} (16 samples of plant.x, plant.theta, controller.F)" in runs["python"][1]
    # A run that does not end as expected never overwrites its reference.
    ok = soft_plant(tmp_path, "kept", status="ok")
    ref = tmp_path / "kept.csv"
    before = ref.read_bytes()
    rc, out, err = run_native(native, ok, "--update-reference", "--plant", plant_fmu, "--controller", controller_fmu)
    assert rc == 1 and f"kept: kept {ref}: the run ended with Discard, not OK" in out, (out, err)
    assert ref.read_bytes() == before


# --------------------------------------------------------------------------------------------
# Bad usage and input: exit status 2, one line on stderr naming what is wrong
# --------------------------------------------------------------------------------------------

MALFORMED = [
    ({"peak_y": {"max": 1.0}}, "expect.peak_y: no such figure"),
    ({"peak_x": {"maximum": 1.0}}, "expect.peak_x: unknown bound 'maximum' (use min, max, min_of, max_of)"),
    ({"peak_x": {"max": "38e-6"}}, 'expect.peak_x.max must be a finite number, got "38e-6"'),
    ({"peak_x": {"min": 2e-5, "max": 1e-5}}, "expect.peak_x: min = 2e-05 is above max = 1e-05"),
    ({"peak_x": {}}, "expect.peak_x has no bound"),
    ({"max_sigma": {"max_of": "plant.E"}}, 'expect.max_sigma.max_of = "plant.E" is not a variable the masters read'),
    ({"status": "fine"}, "expect.status: 'fine' is none of ok, warning, discard, error"),
    ({"reference": {"file": "r.csv", "signals": ["plant.y"], "rel_tol": 1e-6}},
     'expect.reference.signals[0] = "plant.y" is not a recorded signal'),
    ({"reference": {"file": "r.csv", "signals": ["plant.x", "actuator.i"], "rel_tol": 1e-6}},
     'expect.reference.signals[1] = "actuator.i": the case has no actuator section, so it records no actuator signal'),
    ({"reference": {"file": "r.csv", "signals": ["plant.x"]}}, "expect.reference needs rel_tol and/or abs_tol"),
    ({"reference": {"file": "r.csv", "signals": ["plant.x"], "abs_tol": -1e-12}},
     "expect.reference.abs_tol = -1e-12 is negative"),
]


@pytest.mark.parametrize("expect,message", MALFORMED, ids=[m[1].split(" ")[0].rstrip(":") for m in MALFORMED])
def test_a_malformed_expectation_exits_2_naming_the_key(native, plant_fmu, controller_fmu, tmp_path, expect,
                                                        message):
    case = make_case(tmp_path, "bad", expect=expect)
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case)
    for who, (rc, out, err, junit) in runs.items():
        assert rc == 2 and out == "", (who, out, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1, (who, err)
        assert f": {case}: {message}" in lines[0], (who, lines[0])
        assert not junit.exists()


def test_bad_usage_and_unreadable_input_exit_2_with_one_line(native, plant_fmu, controller_fmu, tmp_path):
    good = make_case(tmp_path, "good")
    missing_ref = make_case(tmp_path, "noref")
    (tmp_path / "noref.csv").unlink()
    broken_ref = make_case(tmp_path, "broken")
    text = (tmp_path / "broken.csv").read_text().splitlines()
    text[5] = text[5].replace(",", ",x", 1)
    (tmp_path / "broken.csv").write_text("\n".join(text) + "\n")
    not_json = tmp_path / "notjson.json"
    not_json.write_text("{")
    cases = [
        ([], "the following arguments are required: CASE.json"),
        ([good, "--frobnicate"], "--frobnicate"),
        ([tmp_path / "absent.json"], f"cannot read {tmp_path / 'absent.json'}"),
        ([not_json], f"{not_json}: "),
        ([missing_ref], f"{missing_ref}: expect.reference: no file {tmp_path / 'noref.csv'} "
                        "(write it from a run with --update-reference)"),
        ([broken_ref], f"{broken_ref}: expect.reference: {tmp_path / 'broken.csv'} line 6: 'x"),
        ([good, "--plant", tmp_path / "none.fmu"], f"--plant: no FMU at {tmp_path / 'none.fmu'}"),
    ]
    for args, message in cases:
        for who in ("native", "python"):
            fmus = [] if "--plant" in args else ["--plant", plant_fmu]
            if who == "native":
                rc, out, err = run_native(native, *args, *fmus, "--controller", controller_fmu)
            else:  # as CI runs it: a process, so a traceback would show
                done = subprocess.run([sys.executable, "-m", "cosim.check", *map(str, args), *fmus,
                                       "--controller", controller_fmu],
                                      capture_output=True, text=True, timeout=120, cwd=ROOT)
                rc, out, err = done.returncode, done.stdout, done.stderr
            lines = err.strip().splitlines()
            assert rc == 2 and len(lines) == 1 and message in lines[0], (who, args, err)
            assert "Traceback" not in err


def test_a_case_the_master_refuses_exits_2(native, plant_fmu, controller_fmu, tmp_path):
    case = make_case(tmp_path, "novar", plant={"no_such": 1})
    runs = both(native, plant_fmu, controller_fmu, tmp_path, case)
    for who, (rc, out, err, _) in runs.items():
        assert rc == 2, (who, out, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and f"{case}: " in lines[0] and "has no parameter 'no_such'" in lines[0], (who, err)


# --------------------------------------------------------------------------------------------
# Pieces
# --------------------------------------------------------------------------------------------


def test_numbers_print_like_the_native_master():
    assert [check.shortest(v) for v in (0.0, -0.0, 1.0, 1.5e2, 3.7720561e-5, 0.1 + 0.2, 1.5000000000000001e-4)] == \
        ["0e0", "-0e0", "1e0", "1.5e2", "3.7720561e-5", "3.0000000000000004e-1", "1.5000000000000001e-4"]
    for v in np.random.default_rng(1).standard_normal(1000) * 1e-5:
        assert float(check.shortest(float(v))) == v


def test_interpolation_is_exact_on_the_grid():
    t = np.array([0.0, 1.0, 2.0])
    y = np.array([0.1, 0.7, -0.3])
    got = check.interpolate(t, y, np.array([0.0, 1.0, 2.0, 1.5]))
    assert list(got[:3]) == [0.1, 0.7, -0.3] and got[3] == pytest.approx(0.2, abs=1e-15)


def test_a_case_without_expect_checks_only_that_the_run_completes():
    (status,) = check.parse_expect(None)
    assert status.allowed == ("OK", "Warning") and status.default


def test_an_alias_is_its_figure_scaled():
    deg = check.TARGETS["max_e_theta_deg"]
    assert (deg.figure.name, deg.unit) == ("max_e_theta", "deg") and deg.scale == pytest.approx(180 / np.pi)
    assert check.TARGETS["max_sigma"].figure.name == "peak_sigma"
