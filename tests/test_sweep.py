"""Design studies (`python -m cosim.sweep`, cosim/study.py, `cosim-native batch`): the study file's
checks (one line naming the key, exit 2), the plan (grid x Monte Carlo draws, `both.`, the width
through I), the small CI study on a local Dask cluster with 1 and 2 workers giving the same rows,
the batch rows against single `cosim-native` runs, failed runs as rows with the FMU's last log
line, and --resume. The cluster with a killed worker is tests/test_sweep_cluster.py."""

import json
import pathlib
import re
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from cosim import study as study_mod
from cosim import sweep

ROOT = pathlib.Path(__file__).resolve().parent.parent
NATIVE = ROOT / "target" / "release" / "cosim-native"
CI_GRID = ROOT / "studies" / "ci_grid.json"
#: Columns that differ between two runs of the same study: timing and where a batch ran.
VOLATILE = ["wall_time", "worker"]


@pytest.fixture(scope="session")
def native():
    if not NATIVE.exists():
        pytest.exit(f"{NATIVE} is missing: run ./build_fmu.sh (it builds the workspace) first", returncode=2)
    return str(NATIVE)


def write_study(tmp_path, **text):
    text.setdefault("case", str(ROOT / "cases" / "case1.json"))
    path = tmp_path / "study.json"
    path.write_text(json.dumps(text))
    return path


def load(path, plant_fmu, controller_fmu):
    return study_mod.load(path, plant_fmu, controller_fmu)


def sweep_cli(*args, timeout=300):
    done = subprocess.run([sys.executable, "-m", "cosim.sweep", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout, done.stderr


# --------------------------------------------------------------------------------------------
# A bad study: one line naming the key, exit 2
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("text, named", [
    ({"grid": {"plant.m": [1e-12]}, "sampels": 3}, "unknown key 'sampels' (did you mean 'samples'?"),
    ({"grid": {"plant.mass": [1e-12]}}, "'plant.mass': the plant FMU has no parameter 'mass'"),
    ({"grid": {"controller.kp": [1e11]}}, "did you mean 'controller.Kp'?"),
    ({"grid": {"shuttle.m": [1e-12]}}, "'shuttle.m': expected plant.NAME, controller.NAME, both.NAME or "
                                       "actuator.NAME"),
    ({"grid": {"actuator.L_coil": [1e-5]}}, "'actuator.L_coil': the case has no actuator section, so the study "
                                           "runs no actuator FMU"),
    ({"grid": {"both.L_coil": [1e-5]}}, "'both.L_coil': the case has no actuator section"),
    ({"grid": {"plant.m": []}}, "grid.plant.m: expected a non-empty list"),
    ({"grid": {"plant.m": ["heavy"]}}, "grid.plant.m: every value must be a finite number"),
    ({"grid": {"plant.m": [1e-12], "both.m": [2e-12]}}, "grid.both.m: plant.m is set by grid.plant.m too"),
    ({"monte_carlo": {"both.E": {"gauss": [1, 2]}}, "samples": 2, "seed": 1},
     "monte_carlo.both.E: unknown distribution 'gauss'"),
    ({"monte_carlo": {"both.E": {"uniform": [2e11, 1e11]}}, "samples": 2, "seed": 1},
     "monte_carlo.both.E.uniform: lo = 200000000000.0 must be < hi"),
    ({"monte_carlo": {"both.E": {"normal": [1.4e11, -1]}}, "samples": 2, "seed": 1}, "monte_carlo.both.E.normal: sd"),
    ({"monte_carlo": {"both.E": {"relative_normal": 0.03}}, "seed": 1}, "samples: missing"),
    ({"monte_carlo": {"both.E": {"relative_normal": 0.03}}, "samples": 5}, "seed: missing"),
    ({"monte_carlo": {"both.E": {"relative_normal": 0.03}}, "samples": 0, "seed": 1}, "samples: 0 must be"),
    ({"grid": {"plant.m": [1e-12]}, "samples": 4}, "samples: 4 without monte_carlo"),
    ({"monte_carlo": {"plant.stiffness_model": {"uniform": [1, 3]}}, "samples": 2, "seed": 1},
     "plant.stiffness_model is a Enumeration, a draw needs a Real"),
    ({"grid": {"both.width": [3e-6]}, "monte_carlo": {"plant.I": {"relative_normal": 0.1}}, "samples": 2, "seed": 1},
     "monte_carlo.plant.I: plant.I is derived from grid.both.width"),
    ({"grid": {"plant.m": [1e-12]}, "stop_time": -1}, "stop_time: -1 must be > 0"),
    ({}, "neither 'grid' nor 'monte_carlo'"),
    ({"grid": {"plant.m": [1e-12]}, "case": "nowhere.json"}, "case: cannot read nowhere.json"),
])
def test_a_bad_study_is_one_line_naming_the_key(tmp_path, capsys, plant_fmu, controller_fmu, text, named):
    path = write_study(tmp_path, **text)
    rc = sweep.main([str(path), "--out", str(tmp_path / "out"), "--plant", plant_fmu, "--controller", controller_fmu])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1, err
    assert named in err[0], err[0]
    assert not (tmp_path / "out").exists()


def test_no_traceback_without_debug_and_one_with_it(tmp_path):
    path = write_study(tmp_path, grid={"plant.mass": [1e-12]})
    rc, _, err = sweep_cli(path, "--out", tmp_path / "out")
    assert (rc, len(err.strip().splitlines())) == (2, 1), err
    assert "Traceback" not in err and "plant.mass" in err
    rc, _, err = sweep_cli(path, "--out", tmp_path / "out", "--debug")
    assert rc != 0 and "Traceback" in err and "StudyError" in err
    rc, _, err = sweep_cli(path, "--out", tmp_path / "out", "--workers", "0")
    assert (rc, err.strip()) == (2, "python -m cosim.sweep: --workers: 0 must be >= 1")
    rc, _, err = sweep_cli(path, "--out", tmp_path / "out", "--bogus")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--bogus" in err


# --------------------------------------------------------------------------------------------
# The plan
# --------------------------------------------------------------------------------------------


def test_the_plan_is_grid_points_times_draws_in_id_order(tmp_path, plant_fmu, controller_fmu):
    path = write_study(tmp_path, grid={"plant.m": [3e-12, 4e-12], "controller.Kp": [1e11, 2e11, 3e11]},
                       monte_carlo={"both.E": {"normal": [1.4e11, 4e9]}, "plant.c": {"uniform": [1e-7, 2e-7]}},
                       samples=4, seed=3)
    s = load(path, plant_fmu, controller_fmu)
    runs = study_mod.plan(s)
    assert len(runs) == s.runs == 24
    assert [r.id for r in runs] == list(range(24))
    assert [(r.grid_index, r.sample) for r in runs[:6]] == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0), (1, 1)]
    # the last grid key varies fastest
    assert [runs[4 * g].values["controller.Kp"] for g in range(6)] == [1e11, 2e11, 3e11] * 2
    assert runs[4].values["plant.m"] == 3e-12 and runs[12].values["plant.m"] == 4e-12
    # both. sets the same drawn value on both FMUs; a plant. key only on the plant
    for r in runs:
        assert r.assignments["plant.E"] == r.assignments["controller.E"] == r.values["both.E"]
        assert "controller.c" not in r.assignments and 1e-7 <= r.assignments["plant.c"] <= 2e-7
    # common random numbers: sample j draws the same at every grid point
    assert len({r.values["both.E"] for r in runs if r.sample == 2}) == 1
    assert len({r.values["both.E"] for r in runs}) == 4


def test_the_same_seed_draws_the_same_values_and_another_seed_others(tmp_path, plant_fmu, controller_fmu):
    def draws(seed):
        path = write_study(tmp_path, monte_carlo={"both.m": {"relative_normal": 0.1}}, samples=2000, seed=seed)
        return np.array([r.values["both.m"] for r in study_mod.plan(load(path, plant_fmu, controller_fmu))])

    a, b, c = draws(5), draws(5), draws(6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # relative_normal around the case's value (case1 keeps the FMU's start m = 4.025e-12), sd 10 %
    assert abs(a.mean() / 4.025e-12 - 1) < 4 * 0.1 / np.sqrt(len(a))
    assert abs(a.std() / 4.025e-12 - 0.1) < 0.01


def test_relative_draws_scatter_around_the_grid_value(tmp_path, plant_fmu, controller_fmu):
    path = write_study(tmp_path, grid={"plant.m": [2e-12, 8e-12]}, monte_carlo={"plant.m": {"relative_normal": 0.01}},
                       samples=50, seed=1)
    runs = study_mod.plan(load(path, plant_fmu, controller_fmu))
    for g, m in enumerate([2e-12, 8e-12]):
        values = np.array([r.assignments["plant.m"] for r in runs if r.grid_index == g])
        assert abs(values.mean() / m - 1) < 0.01 and 0.005 < values.std() / m < 0.015


def test_the_width_enters_through_the_second_moment(tmp_path, plant_fmu, controller_fmu):
    """I = b h^3 / 12 with the run's width and h; the nominal width (12 I / h^3 of the case) gives
    back the case's I, so a draw at z = 0 is the case itself."""
    case2 = ROOT / "cases" / "case2.json"
    path = write_study(tmp_path, case=str(case2), monte_carlo={"both.h": {"relative_normal": 0.05},
                                                               "both.width": {"relative_normal": 0.05}},
                       samples=20, seed=9)
    s = load(path, plant_fmu, controller_fmu)
    i0, h0 = 7.1458e-24, 1e-6  # case2: the FMU's I, the case's h
    assert study_mod.nominal_widths(s)["plant.width"] == pytest.approx(12 * i0 / h0**3, rel=1e-15)
    for r in study_mod.plan(s):
        b, h = r.values["both.width"], r.values["both.h"]
        for role in ("plant", "controller"):
            assert r.assignments[f"{role}.I"] == pytest.approx(b * h**3 / 12, rel=1e-15)
            assert r.assignments[f"{role}.h"] == h
            assert f"{role}.width" not in r.assignments  # not an FMU variable
    nominal = study_mod._run(s, 0, 0, 0, {"both.width": 12 * i0 / h0**3}, {})
    assert nominal.assignments["plant.I"] == pytest.approx(i0, rel=1e-14)


# --------------------------------------------------------------------------------------------
# The CI study on a local cluster
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ci_grid_runs(tmp_path_factory, native, plant_fmu, controller_fmu):
    """studies/ci_grid.json on a local cluster of 2 workers and of 1."""
    out = {}
    for workers in (2, 1):
        d = tmp_path_factory.mktemp(f"ci_grid_{workers}") / "out"
        rc, stdout, stderr = sweep_cli(CI_GRID, "--out", d, "--workers", workers)
        assert rc == 0, stderr
        out[workers] = (d, stdout, stderr)
    return out


def test_the_ci_study_writes_its_tables_summary_and_plots(ci_grid_runs):
    d, stdout, stderr = ci_grid_runs[2]
    for name in ("runs.parquet", "runs.csv", "runs.jsonl", "summary.md", "histograms.png", "sensitivity.png", "map.png"):
        assert (d / name).stat().st_size > 0, name
    table = pd.read_parquet(d / "runs.parquet")
    assert list(table["id"]) == list(range(18))
    for col in ("plant.m", "controller.Kp", "both.E", "status", "peak_x", "max_e_theta_deg", "max_sigma", "max_F",
                "max_dwell_end_error_deg", "dwell_2_end_error_deg", "wall_time", "last_log"):
        assert col in table.columns, col
    assert (table["status"] == "OK").all()
    assert (table["wall_time"] > 0).all()
    csv = pd.read_csv(d / "runs.csv")
    assert np.array_equal(csv["max_e_theta_deg"].to_numpy(), table["max_e_theta_deg"].to_numpy())
    # progress on stderr, the last line at 100 %
    assert re.search(r"18/18 runs \(100 %\)", stderr), stderr
    assert "18 rows (18 OK)" in stdout
    summary = (d / "summary.md").read_text()
    assert "| `max_e_theta_deg`" in summary and "Spearman" in summary and "![map.png](map.png)" in summary
    # the matched runs (controller's nominal Kp with the plant's nominal m) track within case1's bound
    matched = table[(table["plant.m"] == 4.025e-12) & (table["controller.Kp"] == 1.4212e11)]
    assert len(matched) == 3 and (matched["max_e_theta_deg"] < 0.01).all()
    # a plant 10 % lighter than the controller believes tracks far worse
    light = table[(table["plant.m"] == 3.6e-12) & (table["controller.Kp"] == 1.4212e11)]
    assert (light["max_e_theta_deg"] > 10 * matched["max_e_theta_deg"].max()).all()


def test_the_same_seed_gives_the_same_rows_on_1_and_2_workers(ci_grid_runs):
    two = pd.read_parquet(ci_grid_runs[2][0] / "runs.parquet").drop(columns=VOLATILE)
    one = pd.read_parquet(ci_grid_runs[1][0] / "runs.parquet").drop(columns=VOLATILE)
    pd.testing.assert_frame_equal(one, two, check_exact=True)


def test_a_row_has_the_figures_of_a_single_cosim_native_run(ci_grid_runs, native):
    """The batch computes the figures with the code that prints the summary: a row equals a
    `cosim-native` run with the same settings, to the printed decimals."""
    table = pd.read_parquet(ci_grid_runs[2][0] / "runs.parquet")
    r = table.iloc[7]
    study = json.loads(CI_GRID.read_text())
    args = [native, str(ROOT / "cases" / "case1.json"), "--stop-time", repr(study["stop_time"])]
    for key in ("plant.m", "controller.Kp", "both.E"):
        args += ["--set", f"{key}={float(r[key])!r}"]
    done = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    printed = dict(re.findall(r"(peak \|x\|) = ([-0-9.e]+) um", done.stdout))
    assert float(printed["peak |x|"]) == pytest.approx(round(r["peak_x"] * 1e6, 4), abs=1e-4)
    e = float(re.search(r"max \|e_theta\| \(>= 15 deg from dead centres\) = ([-0-9.e]+) deg", done.stdout)[1])
    assert e == pytest.approx(round(r["max_e_theta_deg"], 5), abs=1e-5)
    f = float(re.search(r"max \|F\| = ([-0-9.e]+) uN", done.stdout)[1])
    assert f == pytest.approx(round(r["max_F"] * 1e6, 2), abs=1e-2)


def test_a_study_over_a_three_fmu_case_has_the_python_masters_figures(tmp_path, native, plant_fmu, controller_fmu,
                                                                       actuator_fmu):
    """A study over a coil case (an actuator section) runs three FMUs in each batch and varies the
    actuator too: both.L_coil sets the actuator's coil and the controller's model of it alike,
    actuator.R_coil the actuator's alone (a one-sided coil parameter, declared as the case's
    mismatch). Its rows' figures are those of the Python master's run with the same settings, to
    the last bit (the masters exchange the same values in the same calls)."""
    from cosim.master import run_case

    path = write_study(tmp_path, case=str(ROOT / "cases" / "case1_coil.json"),
                       grid={"both.L_coil": [5e-6, 2e-5], "actuator.R_coil": [12.0]}, stop_time=2.5e-5)
    study = study_mod.load(path, plant_fmu, controller_fmu, actuator_fmu)
    assert study.case["mismatch"] == ["R_coil"]
    assert study_mod.plan(study)[1].assignments == {"controller.L_coil": 2e-5, "actuator.L_coil": 2e-5,
                                                    "actuator.R_coil": 12.0}
    rc, _, stderr = sweep_cli(path, "--out", tmp_path / "out", "--workers", 1, "--quiet", "--actuator", actuator_fmu)
    assert rc == 0, stderr
    table = pd.read_parquet(tmp_path / "out" / "runs.parquet").set_index("id")
    assert list(table["status"]) == ["OK", "OK"], table["message"].tolist()
    case = json.loads((ROOT / "cases" / "case1_coil.json").read_text())
    for _, row in table.iterrows():
        r = run_case(case, overrides={"both": {"L_coil": float(row["both.L_coil"])}, "actuator": {"R_coil": 12.0},
                                      "mismatch": ["R_coil"], "stop_time": 2.5e-5}, warn=None)
        figures = r.figures()
        for name in ("peak_x", "max_e_theta", "peak_F"):
            assert row[name] == figures[name], (name, row[name], figures[name])


def test_a_failed_run_is_a_row_with_its_status_and_the_fmus_last_log_line(tmp_path, native):
    path = write_study(tmp_path, grid={"plant.I": [7.1458e-24, 1e-25], "plant.m": [-1e-12, 4.025e-12]}, stop_time=2e-5)
    rc, stdout, stderr = sweep_cli(path, "--out", tmp_path / "out", "--workers", 1, "--quiet")
    assert rc == 0, stderr
    t = pd.read_parquet(tmp_path / "out" / "runs.parquet").set_index("id")
    assert list(t["status"]) == ["Error", "OK", "Error", "Discard"]
    assert t.loc[0, "last_log"].startswith("[plant] Error: fmi2SetReal: 'm' = -1e-12 refused")
    # a beam 70 times softer than the controller's model: the plant leaves the stiffness range
    assert t.loc[3, "last_log"].startswith("[plant] Discard: fmi2DoStep")
    assert "outside the model's valid range" in t.loc[3, "last_log"]
    assert t.loc[3, "t_end"] < 2e-5 and t.loc[3, "steps"] < t.loc[3, "steps_planned"]
    assert t.loc[1, "last_log"] == "" and np.isfinite(t.loc[1, "peak_x"])
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "## Runs that did not complete (3)" in summary and "outside the model" in summary


def test_resume_runs_only_the_missing_rows(tmp_path, ci_grid_runs):
    d = tmp_path / "out"
    shutil.copytree(ci_grid_runs[2][0], d)
    journal = d / "runs.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    kept = lines[:7]
    # the client died while writing the 8th line: it is cut short
    journal.write_text("".join(kept) + lines[7][: len(lines[7]) // 2])
    rc, stdout, stderr = sweep_cli(CI_GRID, "--out", d, "--resume", "--workers", 1)
    assert rc == 0, stderr
    assert "ran 11, kept 7" in stdout
    rows = [json.loads(x) for x in journal.read_text().splitlines()]
    ids = [r["id"] for r in rows]
    assert sorted(ids) == list(range(18)) and len(ids) == 18
    # the kept rows were not run again: their wall times are the first run's
    before = {json.loads(x)["id"]: json.loads(x)["wall_time"] for x in kept}
    assert all(r["wall_time"] == before[r["id"]] for r in rows if r["id"] in before)
    first = pd.read_parquet(ci_grid_runs[2][0] / "runs.parquet").drop(columns=VOLATILE)
    pd.testing.assert_frame_equal(pd.read_parquet(d / "runs.parquet").drop(columns=VOLATILE), first, check_exact=True)
    # all done: a second resume runs nothing
    rc, stdout, _ = sweep_cli(CI_GRID, "--out", d, "--resume", "--workers", 1)
    assert rc == 0 and "ran 0, kept 18" in stdout


def test_an_output_folder_holds_one_study(tmp_path, ci_grid_runs, plant_fmu, controller_fmu):
    d = tmp_path / "out"
    shutil.copytree(ci_grid_runs[1][0], d)
    rc, _, err = sweep_cli(CI_GRID, "--out", d, "--workers", 1)
    assert rc == 2 and "holds a study already" in err and "--resume" in err
    other = json.loads(CI_GRID.read_text())
    other["seed"] = 8
    other["case"] = str(ROOT / "cases" / "case1.json")
    path = tmp_path / "other.json"
    path.write_text(json.dumps(other))
    rc, _, err = sweep_cli(path, "--out", d, "--resume", "--workers", 1)
    assert rc == 2 and "--resume:" in err and "holds another study" in err
    assert len(err.strip().splitlines()) == 1


def test_the_batch_protocol_answers_every_line_in_order(native):
    case = json.loads((ROOT / "cases" / "case1.json").read_text())
    case.pop("expect")
    lines = [
        json.dumps({"id": "a", "case": case, "set": {"both.h": 3.1e-6}}),
        "not json",
        json.dumps({"id": 7, "case": case, "set": {"plant.nope": 1}}),
        json.dumps({"id": [1, 2], "case": case, "extra": 1}),
        json.dumps({"id": None, "case": dict(case, stop_time=2e-6)}),
    ]
    done = subprocess.run([native, "batch"], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    out = [json.loads(x) for x in done.stdout.splitlines()]
    assert [o["id"] for o in out] == ["a", None, 7, [1, 2], None]
    assert [o["status"] for o in out] == ["OK", "Invalid", "Invalid", "Invalid", "OK"]
    assert "has no parameter 'nope'" in out[2]["message"] and "unknown key 'extra'" in out[3]["message"]
    assert out[0]["figures"]["peak_x"] == pytest.approx(37.72e-6, rel=1e-3)
    assert [round(d["angle_deg"], 2) for d in out[0]["dwells"][:2]] == [30.0, 88.93]
    assert out[4]["steps"] == 100
    # a case with an actuator section runs three FMUs; an actuator's name it lacks is named
    coil = json.loads((ROOT / "cases" / "case1_coil.json").read_text())
    coil.pop("expect")
    lines = [json.dumps({"id": 1, "case": dict(coil, stop_time=1e-5)}),
             json.dumps({"id": 2, "case": coil, "set": {"actuator.R_col": 5}}),
             json.dumps({"id": 3, "case": dict(case, stop_time=1e-5), "set": {"actuator.drive": "voltage"}})]
    done = subprocess.run([native, "batch"], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=60)
    out = [json.loads(x) for x in done.stdout.splitlines()]
    assert [o["status"] for o in out] == ["OK", "Invalid", "OK"], out
    assert out[0]["steps"] == 500 and out[0]["figures"]["peak_F"] > 0 and out[0]["figures"]["max_e_theta_deg"] < 0.01
    assert out[1]["message"].startswith("actuator.R_col: ElectromagneticActuator has no parameter 'R_col'")
    # the voltage drive without the coil design gets no voltage: the shuttle does not move
    assert out[2]["figures"]["peak_x"] == 0.0 and out[2]["figures"]["max_e_theta_deg"] > 1.0
    done = subprocess.run([native, "batch", "--actuator", "missing.fmu"], input=lines[0] + "\n",
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and json.loads(done.stdout)["status"] == "Invalid", done.stdout
    assert "cannot load missing.fmu" in json.loads(done.stdout)["message"]
    done = subprocess.run([native, "batch", "--plant", "missing.fmu"], input="", capture_output=True, text=True)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1


def test_a_task_that_keeps_failing_leaves_rows_that_say_so(tmp_path):
    """The workers cannot find the binary (COSIM_NATIVE names a missing one): every batch is tried
    three times, then its runs are rows with status TaskFailed and the reason; exit status 1."""
    import os

    path = write_study(tmp_path, grid={"plant.m": [3.9e-12, 4.1e-12, 4.3e-12]}, stop_time=1e-6)
    env = dict(os.environ, COSIM_NATIVE=str(tmp_path / "no-such-binary"))
    done = subprocess.run([sys.executable, "-m", "cosim.sweep", str(path), "--out", str(tmp_path / "out"),
                           "--workers", "1", "--batch-size", "2", "--quiet"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr
    assert "3 TaskFailed" in done.stdout
    t = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert list(t["id"]) == [0, 1, 2] and (t["status"] == "TaskFailed").all()
    assert t["message"].str.startswith("task failed 3 times: FileNotFoundError: cosim-native not found on worker").all()


def test_a_case_the_native_master_cannot_set_up_is_refused_before_the_cluster(tmp_path, capsys, native,
                                                                                plant_fmu, controller_fmu):
    case = tmp_path / "case.json"
    case.write_text(json.dumps({"plant": {"mass": 4e-12}, "stop_time": 1e-6}))
    path = write_study(tmp_path, case=str(case), grid={"plant.m": [4e-12]})
    rc = sweep.main([str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "run 0 cannot be set up: plant.mass: CompliantMechanism has no parameter 'mass'" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_grid_over_h_with_the_width_named_makes_i_follow_h_cubed(tmp_path, plant_fmu, controller_fmu):
    path = write_study(tmp_path, grid={"both.h": [2e-6, 3e-6, 4e-6], "both.width": [3.1758e-6]})
    runs = study_mod.plan(load(path, plant_fmu, controller_fmu))
    i = [r.assignments["plant.I"] for r in runs]
    assert i == pytest.approx([3.1758e-6 * h**3 / 12 for h in (2e-6, 3e-6, 4e-6)], rel=1e-15)
    assert i[1] == pytest.approx(7.1458e-24, rel=1e-4)  # case1: h = 3 um, the paper's I
    # with the width drawn, its nominal is the case's section at every grid point
    path = write_study(tmp_path, grid={"both.h": [2e-6, 4e-6]}, monte_carlo={"both.width": {"relative_normal": 0.0}},
                       samples=1, seed=0)
    runs = study_mod.plan(load(path, plant_fmu, controller_fmu))
    b0 = 12 * 7.1458e-24 / 3e-6**3
    assert [r.values["both.width"] for r in runs] == pytest.approx([b0, b0], rel=1e-15)
    assert runs[1].assignments["plant.I"] / runs[0].assignments["plant.I"] == pytest.approx(8.0, rel=1e-12)


def test_a_parameter_varied_on_one_fmu_only_is_a_declared_mismatch(tmp_path, plant_fmu, controller_fmu, native):
    """plant.m drawn, the controller's m not: the model error the study asks for. The study
    declares it as the case's mismatch, so its runs complete as OK; the same run given to the
    batch without the declaration is a Warning whose message names both masses."""
    path = write_study(tmp_path, grid={"plant.m": [4.025e-12, 4.4e-12]}, stop_time=4e-6)
    study = load(path, plant_fmu, controller_fmu)
    assert study.case["mismatch"] == ["m"]
    both = tmp_path / "both"
    both.mkdir()
    assert "mismatch" not in load(write_study(both, grid={"both.m": [4.4e-12]}, stop_time=4e-6),
                                  plant_fmu, controller_fmu).case
    rc, _, stderr = sweep_cli(path, "--out", tmp_path / "out", "--workers", 1, "--quiet")
    assert rc == 0, stderr
    t = pd.read_parquet(tmp_path / "out" / "runs.parquet").set_index("id")
    assert list(t["status"]) == ["OK", "OK"], t["message"].tolist()
    case = {k: v for k, v in study.case.items() if k != "mismatch"}
    line = json.dumps({"id": 0, "case": case, "set": {"plant.m": 4.4e-12}})
    done = subprocess.run([native, "batch"], input=line + "\n", capture_output=True, text=True, timeout=60)
    answer = json.loads(done.stdout)
    assert answer["status"] == "Warning" and "plant.m = 4.4e-12 but controller.m = 4.025e-12" in answer["message"]
