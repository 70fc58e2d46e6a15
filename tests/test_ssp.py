"""dist/ClosedLoop.ssp (scripts/build_ssp.py, packaged by ./build_fmu.sh): what it holds, that its
SSD and SSVs are valid SSP 1.0, that its parameter sets are the case files, that its build is
reproducible, and that fmpy's SSP runner (fmpy.ssp, as the README's snippet drives it) runs the
loop as the Python master does, enumerations set from the sets' ssv:Integer included."""

from __future__ import annotations

import contextlib
import io
import json
import pathlib
import sys
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
import fmpy.ssp.simulation as ssp_sim
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd, read_ssv

from cosim import contract
from cosim.master import run_case

from ssp_harness import (  # noqa: F401  (fixtures are used by name)
    CASES,
    CRANK_TOL_DEG,
    FMUS,
    PEAK_RTOL,
    ROOT,
    SSP,
    SSV,
    case_file,
    load_case,
    masters,
    ssp,
)

sys.path.insert(0, str(ROOT / "scripts"))
import build_ssp  # noqa: E402






def crank_error(theta_ref: np.ndarray, theta: np.ndarray) -> np.ndarray:
    return np.asarray(theta_ref) - np.asarray(theta)


def python_block(marker: str) -> str:
    """The README's first ```python block that contains `marker`."""
    blocks, lines, inside = [], [], False
    for line in (ROOT / "README.md").read_text(encoding="utf-8").splitlines():
        if line.strip() == "```python":
            inside, lines = True, []
        elif inside and line.strip() == "```":
            inside = False
            blocks.append("\n".join(lines))
        elif inside:
            lines.append(line)
    return next(b for b in blocks if marker in b)


# --------------------------------------------------------------------------------------------
# The package
# --------------------------------------------------------------------------------------------


def test_the_package_holds_the_ssd_both_fmus_and_one_parameter_set_per_case(ssp):
    with zipfile.ZipFile(ssp) as z:
        names = z.namelist()
    assert names == [
        "SystemStructure.ssd",
        "resources/CompliantMechanism.fmu",
        "resources/FeedbackLinearizingController.fmu",
        "resources/case1/plant.ssv", "resources/case1/controller.ssv",
        "resources/case2/plant.ssv", "resources/case2/controller.ssv",
    ]


def test_the_fmus_inside_are_the_ones_built(ssp):
    with zipfile.ZipFile(ssp) as z:
        for path in FMUS.values():
            assert z.read(f"resources/{path.name}") == path.read_bytes(), f"{path.name} is stale: run ./build_fmu.sh"


def test_the_ssd_and_every_ssv_validate_against_the_ssp_1_0_schemas(ssp):
    read_ssd(ssp, validate=True)  # raises with the schema's messages
    with zipfile.ZipFile(ssp) as z:
        ssvs = [n for n in z.namelist() if n.endswith(".ssv")]
    for name in ssvs:
        read_ssv(ssp, resource=name, validate=True)


def test_the_ssd_wires_the_contract_and_binds_a_named_set_per_case_the_first_case_last(ssp):
    ssd = read_ssd(ssp)
    assert ssd.version == "1.0" and ssd.name == "ClosedLoop" and ssd.system.name == "root"
    components = {c.name: c for c in ssd.system.elements}
    assert list(components) == ["plant", "controller"]
    for role, component in components.items():
        assert component.source == f"resources/{FMUS[role].name}"
        md = read_model_description(str(FMUS[role]))
        variables = {v.name: v for v in md.modelVariables}
        kinds = {c.name: c.kind for c in component.connectors}
        wired_in = [contract.split(w["to"])[1] for w in contract.CONTRACT["wiring"]
                    if contract.split(w["to"])[0] == role]
        assert kinds == {**{n: "input" for n in wired_in}, **{n: "output" for n in contract.OUTPUTS[role]}}
        for name, kind in kinds.items():
            assert variables[name].causality == kind
        sets = [s.name for b in component.parameterBindings for s in b.parameterValues]
        assert sets == list(reversed(CASES)), "SSP applies bindings in order: the first case is bound last"
    connections = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
                   for c in ssd.system.connections}
    assert connections == {(*contract.split(w["from"]), *contract.split(w["to"]))
                           for w in contract.CONTRACT["wiring"]}
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    experiment = root.find("{http://ssp-standard.org/SSP1/SystemStructureDescription}DefaultExperiment")
    assert float(experiment.get("startTime")) == 0.0
    assert float(experiment.get("stopTime")) == load_case(CASES[0])["stop_time"]


def ssv_values(ssp: str, case: str, role: str) -> dict[str, tuple[str, str]]:
    """name -> (SSV type, value text) of one component's set."""
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read(f"resources/{case}/{role}.ssv"))
    assert root.get("name") == case
    out = {}
    for p in root.iter(f"{SSV}Parameter"):
        (typed,) = list(p)
        out[p.get("name")] = (typed.tag.removeprefix(SSV), typed.get("value"))
    return out


@pytest.mark.parametrize("case", CASES)
def test_each_set_is_the_whole_case_every_parameter_with_the_case_value_or_the_start(ssp, case):
    spec = load_case(case)
    for role, path in FMUS.items():
        md = read_model_description(str(path))
        parameters = [v for v in md.modelVariables if v.causality == "parameter"]
        names = {v.name for v in parameters}
        # an Enumeration with an Integer twin is in the set as its twin only (Ecos sets no
        # Enumeration; one entry per value, so an edit cannot make two disagree)
        twinned = {v.name for v in parameters if v.type == "Enumeration" and f"{v.name}_int" in names}
        assert twinned == ({"stiffness_model"} if role == "plant"
                           else {"stiffness_model", "reference", "hold", "actuator", "command_delay"})
        parameters = [v for v in parameters if v.name not in twinned]
        values = ssv_values(ssp, case, role)
        assert list(values) == [v.name for v in parameters]
        given = {f"{k}_int" if k in twinned else k: v for k, v in spec[role].items()}
        if role == "controller":
            given.setdefault("T_s", spec["step_size"])  # the contract's step_size_parameter rule
        for v in parameters:
            kind, text = values[v.name]
            want = given.get(v.name, v.start)
            if v.type == "Real":
                assert kind == "Real" and float(text) == float(want), v.name
            elif v.type in ("Integer", "Enumeration"):
                # an Enumeration as its item's Integer: what fmpy and Ecos read
                assert kind == "Integer" and int(text) == int(want), v.name
            elif v.type == "Boolean":
                assert kind == "Boolean" and text == str(want).lower(), v.name
            else:
                assert kind == "String" and text == want, v.name


def test_the_build_is_reproducible_and_dist_is_current(ssp, tmp_path):
    a, b = tmp_path / "a.ssp", tmp_path / "b.ssp"
    for out in (a, b):
        assert build_ssp.main(["--out", str(out)]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() == pathlib.Path(ssp).read_bytes(), "dist/ClosedLoop.ssp is stale: run ./build_fmu.sh"


@pytest.mark.parametrize("change, message", [
    ({"plant": {"no_such_parameter": 1.0}}, "has no variable 'no_such_parameter'"),
    ({"plant": {"x": 1.0}}, "plant.x is not a parameter"),
    ({"controller": {"stiffness_model": 1.5}}, "stiffness_model is an Enumeration"),
    ({"plant": {"stiffness_model": 3, "stiffness_model_int": 2}}, "but its twin plant.stiffness_model_int = 2"),
])
def test_the_build_refuses_a_case_that_does_not_fit_the_fmus(tmp_path, capsys, change, message):
    spec = load_case("case1")
    for role, values in change.items():
        spec[role].update(values)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(spec), encoding="utf-8")
    out = tmp_path / "bad.ssp"
    assert build_ssp.main(["--out", str(out), "--case", str(bad)]) == 1
    assert message in capsys.readouterr().err
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# fmpy's SSP runner
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def readme_fmpy(ssp):
    """Runs the README's fmpy snippet (case2) as written; returns its namespace and what it
    printed. Its set_value patch of fmpy.ssp.simulation stays for this module's tests and is
    undone after them."""
    original = ssp_sim.set_value
    namespace: dict = {}
    out = io.StringIO()
    with contextlib.chdir(ROOT), contextlib.redirect_stdout(out):
        exec(compile(python_block("fmpy.ssp"), "README.md (fmpy)", "exec"), namespace)
    yield namespace, out.getvalue()
    ssp_sim.set_value = original


def run_fmpy(namespace: dict, ssp: str, case: str, stop_time: float | None = None, change=None):
    """fmpy's runner on `case`'s parameter set (with `change`: {role.name: value text});
    returns the structured array."""
    spec = load_case(case)
    chosen = namespace["parameter_set"](ssp, case)
    for p in chosen.parameters:
        if change and p.name in change:
            p.value = change[p.name]
    assert chosen.parameters, f"no parameter set {case} in the SSD"
    if change:
        assert set(change) <= {p.name for p in chosen.parameters}
    return ssp_sim.simulate_ssp(ssp, stop_time=stop_time or spec["stop_time"], step_size=spec["step_size"],
                                parameter_set=chosen)


def assert_agrees(rows: dict, master, label: str) -> None:
    """rows: signal -> samples at t_1, t_2, ... (fmpy's rows); the master's from t_0."""
    n = len(master.time) - 1
    m = min(len(rows["plant.theta"]), n)
    assert m >= n, f"{label}: {m} steps, the master took {n}"
    mine = crank_error(rows["controller.theta_ref"][:m], rows["plant.theta"][:m])
    ref = crank_error(master.controller["theta_ref"], master.plant["theta"])[1:m + 1]
    assert np.degrees(np.max(np.abs(mine - ref))) <= CRANK_TOL_DEG, label
    e = np.degrees(np.max(np.abs(rows["controller.e_theta"][:m] - master.controller["e_theta"][1:m + 1])))
    assert e <= CRANK_TOL_DEG, label
    for signal in ("plant.x", "plant.u_beam", "plant.sigma", "controller.F"):
        role, name = contract.split(signal)
        want = np.max(np.abs(getattr(master, role)[name]))
        got = np.max(np.abs(rows[signal][:m]))
        assert abs(got - want) <= PEAK_RTOL * want, f"{label}: peak {signal} {got!r} vs {want!r}"


def test_the_readme_fmpy_snippet_runs_case2_and_prints_the_masters_crank_error(readme_fmpy, masters):
    _, printed = readme_fmpy
    value = float(printed.split("max |theta_ref - theta| = ")[1].split()[0])
    master = masters["case2"]
    want = np.degrees(np.max(np.abs(crank_error(master.controller["theta_ref"], master.plant["theta"]))))
    assert abs(value - want) <= max(CRANK_TOL_DEG, 1e-3 * want), printed


@pytest.mark.parametrize("case", CASES)
def test_fmpy_ssp_agrees_with_the_python_master(readme_fmpy, ssp, masters, case):
    namespace, _ = readme_fmpy
    result = run_fmpy(namespace, ssp, case)
    n = len(masters[case].time) - 1
    # fmpy sums the time while it is below the stop time: n steps, or one more.
    assert len(result) in (n, n + 1)
    assert_agrees({k: result[k] for k in result.dtype.names}, masters[case], f"fmpy {case}")


ENUMERATIONS = [("plant", "stiffness_model", 3), ("controller", "stiffness_model", 2),
                ("controller", "reference", 2)]


@pytest.mark.parametrize("role, name, value", ENUMERATIONS, ids=[f"{r}.{n}={v}" for r, n, v in ENUMERATIONS])
def test_fmpy_sets_an_enumeration_from_the_sets_integer(readme_fmpy, ssp, role, name, value):
    """The set's ssv:Integer for the Enumeration's Integer twin (<name>_int) reaches the FMU's
    Enumeration: the run equals the master's with the same value of the Enumeration, and
    differs from the run without it. 20 us of case1 (a rise)."""
    namespace, _ = readme_fmpy
    stop = 2e-5
    result = run_fmpy(namespace, ssp, "case1", stop, change={f"{role}.{name}_int": str(value)})
    master = run_case(case_file("case1"), order="standard", stop_time=stop, overrides={role: {name: value}})
    plain = run_case(case_file("case1"), order="standard", stop_time=stop)
    assert np.max(np.abs(master.plant["x"] - plain.plant["x"])) > 1e-7, "the value must change the run"
    rows = {k: result[k] for k in result.dtype.names}
    assert_agrees(rows, master, f"fmpy {role}.{name}={value}")
    n = len(master.time) - 1
    assert np.max(np.abs(rows["plant.x"][:n] - master.plant["x"][1:])) <= 1e-12 * np.max(np.abs(master.plant["x"]))
