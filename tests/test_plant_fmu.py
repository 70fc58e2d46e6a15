"""The plant FMU (dist/CompliantMechanism.fmu) driven with fmpy as a demanding user would, against
an independent oracle (tests/elastica_reference.py: elliptic-integral elastica, k_NF of the three
stiffness models, DOP853 references at rtol 1e-12).

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_plant_fmu.py -q
"""

from __future__ import annotations

import ctypes
import math
import pathlib
import re
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass

import numpy as np
import pytest
from fmpy import extract, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
    fmi2Error,
    fmi2LastSuccessfulTime,
    fmi2OK,
    fmi2Terminated,
    fmi2True,
    fmi2Warning,
)
from fmpy import calloc, free
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import elastica_reference as ref  # noqa: E402  (the oracle beside this file)

# ---------------------------------------------------------------------------------------------
# Interface facts and defaults a user relies on (docs/physics.md §3.2, the README's interface
# table), written out here independently of the model description
# ---------------------------------------------------------------------------------------------

OUTPUTS = ("x", "v", "theta", "F_spring", "u_beam", "sigma")
M_DEFAULT = 4.025e-12
C_DEFAULT = 1.0e-7
C_OVERDAMPED = 2e-5  # damping ratio ~2.8: settles without ringing
SPEC_DEFAULTS = {
    "F": 0.0,
    "m": 4.025e-12,
    "c": 1.0e-7,
    "E": 1.4e11,
    "I": 7.1458e-24,
    "L": 125e-6,
    "h": 3e-6,
    "n_series": 4,
    "n_parallel": 8,
    "stiffness_model": 1,
    "r": 40e-6,
    "l": 160e-6,
    "theta0": math.pi / 6,
    "x0": 0.0,
    "v0": 0.0,
    "sigma_ult": 930e6,
}
MODELS = (ref.EXACT, ref.RATIONAL_FIT, ref.LINEAR)
FAST_EXACT = ref.FastExact(u_max=0.6)


def suspension(model: int) -> ref.Suspension:
    """The oracle's suspension with the paper's (default) parameters."""
    return ref.Suspension(model=model, fast=FAST_EXACT)


# ---------------------------------------------------------------------------------------------
# Driving the FMU
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LogLine:
    status: int
    category: str
    message: str


# fmpy's native logger proxy (it formats the variadic message) keeps ONE Python logger for the
# whole process: the last one installed. So every instance gets the same dispatcher, and its
# componentEnvironment (a key) tells whose log a line belongs to.
_LOGS: dict[int, list[LogLine]] = {}


def _dispatch(env, _instance, status, category, message):
    lines = _LOGS.get(env or 0)
    if lines is not None:
        lines.append(LogLine(status, (category or b"").decode(), (message or b"").decode()))


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


def capturing_callbacks() -> tuple[fmi2CallbackFunctions, list[LogLine]]:
    """Callbacks whose log lines land in the returned list."""
    key = max(_LOGS, default=0) + 1
    _LOGS[key] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _DISPATCH
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = key
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks, _LOGS[key]


class Plant:
    """One FMU2Slave instance whose log lines are captured in `self.log`."""

    def __init__(self, unzipdir: str, md, logging_on: bool, name: str):
        self.md = md
        self.variables = {v.name: v for v in md.modelVariables}
        callbacks, self.log = capturing_callbacks()
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=callbacks, loggingOn=logging_on)
        self.out_vrs = [self.vr(n) for n in OUTPUTS]
        self.t = 0.0

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    # raw calls that return the fmi2Status instead of raising
    def status_of(self, call, *args) -> int:
        try:
            result = call(*args)
        except FMICallException as e:
            return e.status
        return fmi2OK if result is None else result

    def set(self, **values) -> None:
        """Sets variables by name (Real or Integer/Enumeration); raises on refusal."""
        for name, value in values.items():
            kind = self.variables[name].type
            if kind == "Real":
                self.fmu.setReal([self.vr(name)], [float(value)])
            else:
                self.fmu.setInteger([self.vr(name)], [int(value)])

    def set_real_status(self, vr: int, value: float) -> int:
        return self.status_of(self.fmu.setReal, [vr], [value])

    def get(self, name: str) -> float:
        v = self.variables[name]
        if v.type == "Real":
            return self.fmu.getReal([v.valueReference])[0]
        return self.fmu.getInteger([v.valueReference])[0]

    def outputs(self) -> dict[str, float]:
        return dict(zip(OUTPUTS, self.fmu.getReal(self.out_vrs)))

    def start(
        self, tolerance=None, start_time=0.0, stop_time=None, categories=(), **params
    ) -> None:
        """setupExperiment, parameters, initialization; `categories` switches log categories on."""
        if categories:
            self.fmu.setDebugLogging(True, list(categories))
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time, stopTime=stop_time)
        self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = start_time

    def do_step(self, t: float, h: float) -> int:
        """fmi2DoStep's status (fmpy's doStep drops it and raises beyond Warning)."""
        return self.status_of(self.fmu.fmi2DoStep, self.fmu.component, t, h, fmi2True)

    def run(self, steps, forces=None, t0: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Steps of the given sizes, F[k] held over step k; time counted as a master does
        (t_{k+1} = t_k + h_k); every step must succeed (OK or Warning).
        Returns (times, outputs) including the start point, outputs as rows of OUTPUTS."""
        t = self.t if t0 is None else t0
        steps = np.asarray(steps, dtype=float)
        times = np.empty(len(steps) + 1)
        values = np.empty((len(steps) + 1, len(OUTPUTS)))
        times[0] = t
        values[0] = self.fmu.getReal(self.out_vrs)
        f_vr = [self.vr("F")]
        self.statuses = np.empty(len(steps), dtype=int)
        for k, h in enumerate(steps):
            if forces is not None:
                self.fmu.setReal(f_vr, [float(forces[k])])
            status = self.do_step(t, h)
            assert status in (fmi2OK, fmi2Warning), f"doStep({t:e}, {h:e}) -> {status}"
            self.statuses[k] = status
            t = t + h
            times[k + 1] = t
            values[k + 1] = self.fmu.getReal(self.out_vrs)
        self.t = t
        return times, values

    def run_grid(self, h: float, n: int, forces=None, k0: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """n equal steps h from t = k0 h, with time counted (t_k = k h), not summed."""
        f_vr = [self.vr("F")]
        times = (k0 + np.arange(n + 1)) * h
        values = np.empty((n + 1, len(OUTPUTS)))
        values[0] = self.fmu.getReal(self.out_vrs)
        self.statuses = np.empty(n, dtype=int)
        for k in range(n):
            if forces is not None:
                self.fmu.setReal(f_vr, [float(forces[k])])
            status = self.do_step(times[k], h)
            assert status in (fmi2OK, fmi2Warning), f"doStep({times[k]:e}, {h:e}) -> {status}"
            self.statuses[k] = status
            values[k + 1] = self.fmu.getReal(self.out_vrs)
        self.t = times[-1]
        return times, values

    def messages(self, status: int | None = None) -> list[str]:
        return [line.message for line in self.log if status is None or line.status == status]


@pytest.fixture(scope="session")
def unzipdir(plant_fmu, tmp_path_factory) -> str:
    return extract(plant_fmu, unzipdir=str(tmp_path_factory.mktemp("plant")))


@pytest.fixture
def open_plant(unzipdir, plant_md):
    """A factory of Plant instances, each freed after the test."""
    opened: list[Plant] = []

    def make(logging_on: bool = False, name: str = "plant") -> Plant:
        p = Plant(unzipdir, plant_md, logging_on, name)
        opened.append(p)
        return p

    yield make
    for p in opened:
        p.fmu.freeInstance()


COL = {name: i for i, name in enumerate(OUTPUTS)}


def hermite_zero(t0, t1, x0, v0, x1, v1) -> float:
    """Zero of the cubic Hermite interpolant of x between two samples (x0, x1 of opposite sign)."""
    dt = t1 - t0

    def x(s):
        s2, s3 = s * s, s * s * s
        return (
            (2 * s3 - 3 * s2 + 1) * x0
            + (s3 - 2 * s2 + s) * dt * v0
            + (-2 * s3 + 3 * s2) * x1
            + (s3 - s2) * dt * v1
        )

    return t0 + dt * ref.brentq(x, 0.0, 1.0, xtol=1e-15)


def period_from_samples(times, values) -> tuple[float, int]:
    """Period from the zero crossings of x (Hermite interpolation with v), and their count."""
    x, v = values[:, COL["x"]], values[:, COL["v"]]
    crossings = [
        hermite_zero(times[k], times[k + 1], x[k], v[k], x[k + 1], v[k + 1])
        for k in np.nonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)[0]
    ]
    return 2.0 * (crossings[-1] - crossings[0]) / (len(crossings) - 1), len(crossings)


def excursions(flags) -> int:
    """Number of runs of True in a sequence of booleans (False before the first)."""
    flags = np.asarray(flags, dtype=bool)
    return int(np.sum(flags[1:] & ~flags[:-1]) + flags[0])


def assert_logged(plant: Plant, status: int, *fragments: str) -> str:
    """Some log line of `status` contains every fragment; returns it."""
    for line in plant.log:
        if line.status == status and all(f in line.message for f in fragments):
            return line.message
    raise AssertionError(f"no log line with status {status} containing {fragments}: {plant.log}")


# =============================================================================================
# 1. The model description
# =============================================================================================


def test_model_description_is_valid_complete_and_consistent(plant_fmu, plant_md):
    assert validate_fmu(plant_fmu) == []

    variables = plant_md.modelVariables
    vrs = [v.valueReference for v in variables]
    assert len(set(vrs)) == len(vrs), "value references must be unique"
    by_name = {v.name: v for v in variables}

    # names, causalities and start values of the contract (the README's interface table)
    assert by_name["F"].causality == "input" and by_name["F"].variability == "continuous"
    for name in OUTPUTS:
        assert by_name[name].causality == "output", name
        assert by_name[name].variability == "continuous", name
    for name, value in SPEC_DEFAULTS.items():
        assert float(by_name[name].start) == pytest.approx(value, rel=1e-15), name
        if name != "F":
            assert by_name[name].causality == "parameter", name
    assert set(by_name) == set(SPEC_DEFAULTS) | set(OUTPUTS)
    assert plant_md.coSimulation.canHandleVariableCommunicationStepSize

    # ModelStructure, read from the raw XML (fmpy's simulate_fmu does not use it)
    with zipfile.ZipFile(plant_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    svs = root.find("ModelVariables").findall("ScalarVariable")
    name_of = {i + 1: sv.get("name") for i, sv in enumerate(svs)}
    causality = {i + 1: sv.get("causality") for i, sv in enumerate(svs)}
    outputs = {i for i, c in causality.items() if c == "output"}

    def unknowns(section):
        return [
            (int(u.get("index")), [int(d) for d in (u.get("dependencies") or "").split()])
            for u in root.find(f"ModelStructure/{section}").findall("Unknown")
        ]

    listed = [i for i, _ in unknowns("Outputs")]
    assert sorted(listed) == sorted(outputs) and len(set(listed)) == len(listed)
    for index, deps in unknowns("Outputs"):
        # no direct feedthrough: x, v are states, the rest functions of x
        assert all(causality[d] == "input" for d in deps), name_of[index]
        assert deps == [], f"{name_of[index]} has no direct feedthrough from F"
    initial = unknowns("InitialUnknowns")
    assert [i for i, _ in initial] == sorted(outputs)
    # what each output depends on at initialization, derived from the physics
    expected = {
        "x": {"x0"},
        "v": {"v0"},
        "theta": {"r", "l", "theta0", "x0"},
        "F_spring": {"E", "I", "L", "n_series", "n_parallel", "stiffness_model", "x0"},
        "u_beam": {"L", "n_series", "x0"},
        "sigma": {"E", "L", "h", "n_series", "stiffness_model", "x0"},  # I cancels in Eq. 34
    }
    for index, deps in initial:
        assert all(causality[d] in ("input", "parameter") for d in deps), name_of[index]
        assert {name_of[d] for d in deps} == expected[name_of[index]], name_of[index]
    # fmpy reads the same structure
    assert [u.variable.name for u in plant_md.outputs] == [name_of[i] for i in listed]

    # units and display units a user plots with
    units = {u.name: u for u in plant_md.unitDefinitions}

    def display(name):
        v = by_name[name]
        unit = units[v.unit]
        factors = {d.name: d.factor for d in unit.displayUnits}
        return v.unit, v.displayUnit, factors.get(v.displayUnit)

    micro = ("um", "µm", "μm")
    for name in ("x", "L", "h", "r", "l", "x0"):
        unit, du, factor = display(name)
        assert unit == "m" and du in micro and factor == pytest.approx(1e6, rel=1e-15), name
    for name in ("F", "F_spring"):
        unit, du, factor = display(name)
        assert unit == "N" and du in ("uN", "µN", "μN") and factor == pytest.approx(1e6), name
    for name in ("sigma", "E"):
        unit, du, factor = display(name)
        assert unit == "Pa" and du == "MPa" and factor == pytest.approx(1e-6), name
    for name in ("theta", "theta0"):
        unit, du, factor = display(name)
        assert unit == "rad" and du == "deg" and factor == pytest.approx(180 / math.pi), name
    assert by_name["v"].unit == "m/s" and by_name["u_beam"].unit == "1"
    assert by_name["m"].unit == "kg" and by_name["c"].unit == "N.s/m"
    base = {u.name: u.baseUnit for u in plant_md.unitDefinitions}
    assert (base["N"].kg, base["N"].m, base["N"].s) == (1, 1, -2)
    assert (base["Pa"].kg, base["Pa"].m, base["Pa"].s) == (1, -1, -2)
    assert (base["N.s/m"].kg, base["N.s/m"].s) == (1, -1) and base["m4"].m == 4
    for v in variables:
        if v.type == "Real":
            assert v.unit in units, f"{v.name} declares no unit"


# =============================================================================================
# 2. The oracle itself, against docs/physics.md
# =============================================================================================

# docs/physics.md §1.5: p, u, w, phi0 [deg], as printed (compared to the digits given; trailing
# zeros are padding: the p = 0.01 row is u = p/3 - O(p^3) = 0.0033332952, w = 6.6665e-6)
ELASTICA_TABLE = """
0.01 0.0033333000 0.0000066700 0.2865
0.1 0.0332953 0.0006654 2.8622
0.3 0.0989907513 0.0058993801 8.524680
0.5 0.16214358 0.01591896 14.0107
1 0.3017207738 0.0564332363 26.433520
2 0.4934574804 0.1606417208 44.790966
3 0.6032534411 0.2544201846 56.494610
5 0.71379152 0.38762836 69.6355
10 0.8106090249 0.5549955978 81.949325
50 0.9171554473 0.8000003960 89.838745
"""
# docs/physics.md §2: u, p exact, p fit
FIT_TABLE = """
0.001 0.0030000 0.0032390
0.07 0.211064 0.222412
0.18 0.558702 0.572261
0.30 0.993098 0.998029
0.356 1.231451 1.231088
0.50 2.046504 2.036859
0.70 4.642659 4.650343
0.80 9.075038 9.079040
"""
# docs/physics.md §3.3: X [um], exact, fit, linear [uN]
FORCE_TABLE = """
37.72 116.61 122.67 115.92
70 219.57 226.93 215.13
179.5 637.76 637.43 551.65
190 688.29 686.98 583.92
"""


def half_ulp_of_text(text: str) -> float:
    """Half a unit of the last significant decimal printed (trailing zeros are not significant)."""
    decimals = text.split(".")[1].rstrip("0") if "." in text else ""
    return 0.5 * 10.0 ** (-len(decimals)) * (1 + 1e-9)


def rows(table):
    return [line.split() for line in table.strip().splitlines()]


def test_oracle_reproduces_physics_md():
    """The oracle reproduces the tables of docs/physics.md §1.5, §2 and §3.3."""
    for p, u, w, phi0 in rows(ELASTICA_TABLE):
        e = ref.solve_load(float(p))
        for got, text in ((e.u, u), (e.w, w), (math.degrees(e.phi0), phi0)):
            assert abs(got - float(text)) <= half_ulp_of_text(text), (p, got, text)
        # the inverse and the direct solution agree
        back = ref.solve_deflection(e.u)
        assert back.p == pytest.approx(float(p), rel=1e-11)
    for u, p_ex, p_fi in rows(FIT_TABLE):
        assert abs(ref.p_exact(float(u)) - float(p_ex)) <= half_ulp_of_text(p_ex), u
        assert abs(float(ref.p_fit(float(u))) - float(p_fi)) <= half_ulp_of_text(p_fi), u
    assert round(ref.fit_pole(), 5) == 0.92010
    for x, *forces in rows(FORCE_TABLE):
        for model, text in zip(MODELS, forces):
            got = suspension(model).spring_force(float(x) * 1e-6) * 1e6
            assert abs(got - float(text)) <= half_ulp_of_text(text), (model, x, got)
            # and the inverse k_NF^-1
            back = suspension(model).deflection_of_force(got * 1e-6)
            assert back == pytest.approx(float(x) * 1e-6, rel=1e-11)
    s = suspension(ref.EXACT)
    assert round(s.E * s.I, 18) == 1.000412e-12
    assert round(s.K, 4) == 3.0733
    assert round(math.sqrt(s.K / M_DEFAULT), -2) == 8.738e5
    assert round(math.sqrt(s.K / M_DEFAULT) / (2 * math.pi), -1) == 139070
    # linear theory at small load, the fit's small-deflection slope
    assert ref.solve_load(1e-4).u == pytest.approx(1e-4 / 3, rel=1e-8)
    assert float(ref.p_fit(1e-9)) / 1e-9 == pytest.approx(27050 / 8347, rel=1e-9)
    # the fast interpolant used in the dynamics matches the direct solution
    for u in np.linspace(-0.6, 0.6, 25):
        if abs(u) > 1e-3:
            assert float(FAST_EXACT.p(u)) == pytest.approx(ref.p_exact(u), rel=1e-12)
    # Eq. 34 reduces to Eq. 36 at small deflection; slider-crank inverse
    dy = 1e-9
    assert s.stress(s.n_series * dy) == pytest.approx(3 * s.E * s.h * dy / (2 * s.L**2), rel=1e-7)
    crank = ref.SliderCrank()
    assert crank.x_of_theta(crank.theta_of_x(30e-6)) == pytest.approx(30e-6, rel=1e-12)
    # two independent period oracles agree (DOP853 events / energy quadrature)
    for model in MODELS:
        sm = suspension(model)
        a = ref.free_vibration_period(sm, M_DEFAULT, 150e-6, periods=3)
        b = ref.period_by_quadrature(sm, M_DEFAULT, 150e-6)
        assert a == pytest.approx(b, rel=1e-9), model


# =============================================================================================
# 3. Standalone fmpy.simulate_fmu with an input signal
# =============================================================================================


def test_simulate_fmu_with_force_signal(plant_fmu):
    t_step, f_step, stop = 5e-6, 50e-6, 20e-6
    signal = np.array(
        [(0.0, 0.0), (t_step, 0.0), (t_step, f_step), (stop, f_step)],
        dtype=[("time", np.float64), ("F", np.float64)],
    )
    result = simulate_fmu(plant_fmu, stop_time=stop, input=signal, output_interval=2e-8)
    assert result.dtype.names == ("time",) + OUTPUTS
    assert len(result) == 1001 and result["time"][-1] == pytest.approx(stop, rel=1e-12)
    for name in OUTPUTS:
        assert np.all(np.isfinite(result[name])), name
    # fmpy holds F(t_k) over each step; the FMU integrates with it held: same as the oracle
    s = suspension(ref.EXACT)
    segments = [ref.Segment(0.0, t_step, 0.0), ref.Segment(t_step, stop, f_step)]
    y = ref.reference_trajectory(s, M_DEFAULT, C_DEFAULT, segments, (0.0, 0.0), result["time"])
    peak = np.max(np.abs(y[:, 0]))
    assert peak > 20e-6
    assert np.max(np.abs(result["x"] - y[:, 0])) <= 1e-6 * peak
    assert np.all(result["x"][result["time"] <= t_step] == 0.0)
    np.testing.assert_allclose(result["u_beam"], result["x"] / (4 * 125e-6), rtol=1e-14)
    crank = ref.SliderCrank()
    theta = [crank.theta_of_x(x) for x in result["x"][::10]]
    np.testing.assert_allclose(result["theta"][::10], theta, rtol=0, atol=1e-9)
    assert result["theta"][0] == pytest.approx(math.pi / 6, abs=1e-12)


# =============================================================================================
# 4. Static deflection under a constant force
# =============================================================================================

CASE_II_CRANK = {"r": 100e-6, "l": 400e-6}  # a crank whose stroke covers the Case II peak


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
@pytest.mark.parametrize(
    "force", [116.61e-6, -116.61e-6, 637.76e-6], ids=["case_I", "case_I_neg", "case_II"]
)
def test_static_deflection_matches_oracle(open_plant, model, force):
    s = suspension(model)
    crank_params = CASE_II_CRANK if abs(force) > 300e-6 else {}
    crank = ref.SliderCrank(**crank_params)
    plant = open_plant()
    plant.start(c=C_OVERDAMPED, stiffness_model=model, **crank_params)
    _, values = plant.run(np.full(250, 1e-6), np.full(250, force))  # 250 us >> 20 c/K
    out = dict(zip(OUTPUTS, values[-1]))

    x_oracle = s.deflection_of_force(force)
    if model == ref.EXACT:  # docs/physics.md §3.3
        table_x = 37.72e-6 if abs(force) < 300e-6 else 179.5e-6
        assert abs(x_oracle) == pytest.approx(table_x, abs=5e-9)
    assert out["x"] == pytest.approx(x_oracle, rel=1e-6)
    assert abs(out["v"]) < 1e-6 * abs(x_oracle) * math.sqrt(s.K / M_DEFAULT)
    assert out["F_spring"] == pytest.approx(force, rel=1e-6)
    assert out["F_spring"] == pytest.approx(s.spring_force(out["x"]), rel=1e-9)
    assert out["u_beam"] == pytest.approx(out["x"] / (s.n_series * s.L), rel=1e-14)
    sigma = s.stress(out["x"])
    assert out["sigma"] == pytest.approx(sigma, rel=1e-8)
    assert np.sign(out["sigma"]) == np.sign(out["x"]) == np.sign(force)
    assert out["theta"] == pytest.approx(crank.theta_of_x(out["x"]), abs=1e-9)


OTHER_GEOMETRY = {"E": 160e9, "I": 5e-24, "L": 100e-6, "h": 2e-6, "n_series": 2, "n_parallel": 4}


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
def test_static_deflection_with_other_geometry(open_plant, model):
    """Every geometry parameter reaches the physics (u ~ 0.29 here)."""
    s = ref.Suspension(model=model, **OTHER_GEOMETRY)
    force = 300e-6
    plant = open_plant()
    plant.start(c=C_OVERDAMPED, stiffness_model=model, **OTHER_GEOMETRY)
    _, values = plant.run(np.full(250, 1e-6), np.full(250, force))
    out = dict(zip(OUTPUTS, values[-1]))
    assert out["x"] == pytest.approx(s.deflection_of_force(force), rel=1e-6)
    assert out["u_beam"] == pytest.approx(out["x"] / (2 * 100e-6), rel=1e-14)
    assert out["sigma"] == pytest.approx(s.stress(out["x"]), rel=1e-8)


# =============================================================================================
# 5. Free vibration: period and energy
# =============================================================================================

PERIOD_0 = 2 * math.pi / math.sqrt(suspension(ref.EXACT).K / M_DEFAULT)  # ~7.19 us


def free_vibration(open_plant, model, x0, periods, h=0.1e-6, tolerance=1e-10):
    plant = open_plant()
    plant.start(tolerance=tolerance, c=0.0, x0=x0, stiffness_model=model)
    n = int(round(periods * PERIOD_0 / h))
    return plant.run_grid(h, n)


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
def test_small_amplitude_period(open_plant, model):
    s = suspension(model)
    times, values = free_vibration(open_plant, model, 0.1e-6, periods=20)
    period, crossings = period_from_samples(times, values)
    assert crossings >= 39
    linear_period = 2 * math.pi / math.sqrt(s.K0 / M_DEFAULT)
    assert period == pytest.approx(linear_period, rel=1e-3)
    # at u = 2e-4 the exact elastica and the linear law differ by ~1e-8 in the period
    if model != ref.RATIONAL_FIT:
        assert period == pytest.approx(linear_period, rel=1e-6)
    # the fit's p(|u|) sign(u) softens at first order in |u|: compare with the oracle
    assert period == pytest.approx(ref.period_by_quadrature(s, M_DEFAULT, 0.1e-6), rel=1e-6)


def test_large_amplitude_period_exact(open_plant):
    s = suspension(ref.EXACT)
    times, values = free_vibration(open_plant, ref.EXACT, 150e-6, periods=10)
    period, _ = period_from_samples(times, values)
    oracle = ref.free_vibration_period(s, M_DEFAULT, 150e-6, periods=4)
    assert period < 0.97 * PERIOD_0  # the elastica stiffens: visibly shorter than linear
    assert period == pytest.approx(oracle, rel=1e-6)
    # amplitude kept: undamped
    assert np.max(values[:, COL["x"]]) == pytest.approx(150e-6, rel=1e-6)


@pytest.mark.parametrize("x0", [0.1e-6, 150e-6], ids=["small", "large"])
def test_undamped_energy_is_conserved(open_plant, x0):
    """c = 0, tolerance 1e-10: 1/2 m v^2 + int k_NF dx drifts < 1e-7 over 20 periods."""
    s = suspension(ref.EXACT)
    times, values = free_vibration(open_plant, ref.EXACT, x0, periods=20)
    x, v = values[:, COL["x"]], values[:, COL["v"]]
    energy = 0.5 * M_DEFAULT * v**2 + s.potential(x)
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-7, f"relative energy drift {drift:.2e} at x0 = {x0:.1e} m"


# =============================================================================================
# 6. Step-size independence
# =============================================================================================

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


# =============================================================================================
# 7. Bad values and illegal calls: fmi2Error, a log line, and the instance unharmed
# =============================================================================================

NAN = float("nan")


def twin_run(open_plant, forces, **params) -> np.ndarray:
    """Outputs of a clean instance driven with `forces` on 0.5 us steps (the control run)."""
    plant = open_plant(name="twin")
    plant.start(**params)
    return plant.run_grid(0.5e-6, len(forces), forces)[1]


def test_non_finite_force_is_refused_and_state_kept(open_plant):
    plant = open_plant()  # debug logging off: errors must still be logged
    plant.start()
    force = 20e-6
    _, before = plant.run_grid(0.5e-6, 10, [force] * 10)
    with pytest.raises(FMICallException) as refused:  # how fmpy reports it
        plant.fmu.setReal([plant.vr("F")], [NAN])
    assert refused.value.status == fmi2Error and refused.value.function == "fmi2SetReal"
    for bad in (NAN, math.inf, -math.inf):
        assert plant.set_real_status(plant.vr("F"), bad) == fmi2Error
        assert_logged(plant, fmi2Error, "fmi2SetReal", "'F'")
        assert plant.get("F") == force  # kept its last good value
        assert plant.outputs() == dict(zip(OUTPUTS, before[-1]))
    # stepping continues exactly as if nothing had happened
    f_vr = [plant.vr("F")]
    after = []
    for k in range(10, 20):
        assert plant.do_step(k * 0.5e-6, 0.5e-6) == fmi2OK
        after.append(plant.fmu.getReal(plant.out_vrs))
    assert plant.fmu.getReal(f_vr) == [force]
    np.testing.assert_array_equal(np.array(after), twin_run(open_plant, [force] * 20)[11:])


@pytest.mark.parametrize(
    "name, bad",
    [
        ("m", -1.0),
        ("m", 0.0),
        ("m", NAN),
        ("c", -1e-7),
        ("E", 0.0),
        ("I", -1.0),
        ("L", -125e-6),
        ("h", 0.0),
        ("r", 0.0),
        ("theta0", 4.0),
        ("sigma_ult", -1.0),
        ("x0", math.inf),
    ],
)
def test_bad_parameter_is_refused_before_initialization(open_plant, name, bad):
    plant = open_plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.set(stiffness_model=2)  # a good value set before the bad one stays
    assert plant.set_real_status(plant.vr(name), bad) == fmi2Error
    message = assert_logged(plant, fmi2Error, f"'{name}'")
    assert "fmi2SetReal" in message
    plant.fmu.enterInitializationMode()
    assert plant.get(name) == SPEC_DEFAULTS[name]  # still the default
    # refused again in initialization mode, value kept
    assert plant.set_real_status(plant.vr(name), bad) == fmi2Error
    assert plant.get(name) == SPEC_DEFAULTS[name]
    plant.fmu.exitInitializationMode()
    assert plant.get("stiffness_model") == 2
    _, values = plant.run_grid(0.5e-6, 20, [20e-6] * 20)
    np.testing.assert_array_equal(values, twin_run(open_plant, [20e-6] * 20, stiffness_model=2))


@pytest.mark.parametrize("name, bad", [("n_series", 0), ("n_parallel", -3), ("stiffness_model", 4)])
def test_bad_integer_parameter_is_refused(open_plant, name, bad):
    plant = open_plant()
    status = plant.status_of(plant.fmu.setInteger, [plant.vr(name)], [bad])
    assert status == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2SetInteger", f"'{name}'")
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    assert plant.get(name) == SPEC_DEFAULTS[name]
    plant.fmu.exitInitializationMode()
    assert plant.do_step(0.0, 1e-6) == fmi2OK


def test_unknown_reference_wrong_type_and_outputs_are_refused(open_plant):
    plant = open_plant()
    plant.start()
    _, before = plant.run_grid(0.5e-6, 4, [30e-6] * 4)
    state = plant.outputs()
    # unknown value reference, set and get
    assert plant.set_real_status(999, 1.0) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2SetReal", "999")
    assert plant.status_of(plant.fmu.getReal, [999]) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2GetReal", "999")
    # an Integer through the Real functions and back
    assert plant.set_real_status(plant.vr("n_series"), 4.0) == fmi2Error
    assert_logged(plant, fmi2Error, "'n_series'")
    assert plant.status_of(plant.fmu.getInteger, [plant.vr("x")]) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2GetInteger", "'x'")
    # outputs cannot be set
    for name in OUTPUTS:
        assert plant.set_real_status(plant.vr(name), 1e-6) == fmi2Error, name
        assert_logged(plant, fmi2Error, "fmi2SetReal", f"'{name}'")
    # fixed parameters after initialization
    for name, value in (("c", 1e-6), ("m", 1e-12), ("x0", 1e-6), ("sigma_ult", 1e9)):
        assert plant.set_real_status(plant.vr(name), value) == fmi2Error, name
        assert_logged(plant, fmi2Error, f"'{name}'", "fixed")
        assert plant.get(name) == SPEC_DEFAULTS[name]
    status = plant.status_of(plant.fmu.setInteger, [plant.vr("stiffness_model")], [3])
    assert status == fmi2Error
    assert_logged(plant, fmi2Error, "'stiffness_model'", "fixed")
    assert plant.get("stiffness_model") == 1
    assert plant.outputs() == state
    _, values = plant.run_grid(0.5e-6, 4, [30e-6] * 4, k0=4)
    np.testing.assert_array_equal(values, twin_run(open_plant, [30e-6] * 8)[4:])


def test_bad_steps_are_refused_and_the_clock_kept(open_plant):
    plant = open_plant()
    plant.start()
    plant.run_grid(0.5e-6, 4, [30e-6] * 4)
    state, t = plant.outputs(), 2e-6
    for h in (0.0, -1e-6, NAN, math.inf):
        plant.log.clear()
        assert plant.do_step(t, h) == fmi2Error, h
        assert_logged(plant, fmi2Error, "fmi2DoStep", "communicationStepSize")
        assert plant.outputs() == state
    for wrong in (t + 1e-7, t - 1e-7, 0.0, NAN, 1.0):
        plant.log.clear()
        assert plant.do_step(wrong, 0.5e-6) == fmi2Error, wrong
        assert_logged(plant, fmi2Error, "fmi2DoStep", "currentCommunicationPoint")
        assert plant.outputs() == state
    _, values = plant.run_grid(0.5e-6, 4, [30e-6] * 4, k0=4)
    np.testing.assert_array_equal(values, twin_run(open_plant, [30e-6] * 8)[4:])
    # a master's clock, off by rounding, is accepted
    assert plant.do_step(4e-6 * (1 + 1e-15), 0.5e-6) == fmi2OK


def test_stop_time_tolerates_rounded_communication_points(open_plant):
    plant = open_plant()
    plant.start(stop_time=1e-6)
    t = 0.0
    for _ in range(50):  # the default 20 ns step, summed as many masters do
        assert plant.do_step(t, 2e-8) == fmi2OK
        t += 2e-8
    assert t == 1.0000000000000006e-06  # past stopTime by rounding only: accepted above
    assert plant.do_step(t, 2e-8) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "stopTime")


def test_illegal_call_sequence_is_refused_with_function_and_state(open_plant):
    plant = open_plant()
    assert plant.do_step(0.0, 1e-6) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "instantiated")
    assert plant.status_of(plant.fmu.exitInitializationMode) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2ExitInitializationMode", "instantiated")
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    assert plant.do_step(0.0, 1e-6) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "initializationMode")
    assert plant.status_of(plant.fmu.setupExperiment, None, 0.0, None) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2SetupExperiment", "initializationMode")
    plant.fmu.exitInitializationMode()
    assert plant.status_of(plant.fmu.enterInitializationMode) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2EnterInitializationMode", "stepComplete")
    # none of it harmed the instance
    _, values = plant.run_grid(0.5e-6, 6, [30e-6] * 6)
    np.testing.assert_array_equal(values, twin_run(open_plant, [30e-6] * 6))
    plant.fmu.terminate()
    assert plant.do_step(3e-6, 1e-6) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "terminated")
    assert plant.set_real_status(plant.vr("F"), 1e-6) == fmi2Error
    assert plant.outputs() == dict(zip(OUTPUTS, values[-1]))  # still readable


def test_outputs_in_initialization_mode_follow_the_parameters(open_plant):
    plant = open_plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    for model, x0 in ((2, 30e-6), (1, -60e-6), (3, 120e-6)):
        plant.set(stiffness_model=model, x0=x0, v0=0.5, **CASE_II_CRANK)
        s, crank = suspension(model), ref.SliderCrank(**CASE_II_CRANK)
        out = plant.outputs()
        assert out["x"] == x0 and out["v"] == 0.5
        assert out["F_spring"] == pytest.approx(s.spring_force(x0), rel=1e-9)
        assert out["sigma"] == pytest.approx(s.stress(x0), rel=1e-8)
        assert out["u_beam"] == pytest.approx(x0 / (s.n_series * s.L), rel=1e-14)
        assert out["theta"] == pytest.approx(crank.theta_of_x(x0), abs=1e-9)
    plant.fmu.exitInitializationMode()
    assert plant.outputs() == out


def test_impossible_initial_state_is_refused_at_exit_and_can_be_corrected(open_plant):
    plant = open_plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    plant.set(x0=480e-6)  # beyond the exact model's |u| <= 0.95 (475 um)
    assert plant.status_of(plant.fmu.exitInitializationMode) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2ExitInitializationMode", "x")
    plant.set(x0=20e-6, r=200e-6)  # now the crank is impossible: r > l
    assert plant.status_of(plant.fmu.exitInitializationMode) == fmi2Error
    assert len(plant.messages(fmi2Error)) == 2
    plant.set(r=40e-6)
    plant.fmu.exitInitializationMode()
    assert plant.outputs()["x"] == 20e-6
    assert plant.do_step(0.0, 1e-6) == fmi2OK


def test_bad_experiment_setup_is_refused(open_plant):
    plant = open_plant()
    for tolerance, start, stop, fragment in (
        (0.0, 0.0, None, "tolerance"),
        (-1e-6, 0.0, None, "tolerance"),
        (NAN, 0.0, None, "tolerance"),
        (None, NAN, None, "startTime"),
        (None, 1e-3, 1e-4, "stopTime"),
    ):
        status = plant.status_of(plant.fmu.setupExperiment, tolerance, start, stop)
        assert status == fmi2Error, (tolerance, start, stop)
        assert_logged(plant, fmi2Error, "fmi2SetupExperiment", fragment)
    plant.start()
    assert plant.do_step(0.0, 1e-6) == fmi2OK
    status = plant.status_of(plant.fmu.setDebugLogging, True, ["noSuchCategory"])
    assert status == fmi2Error
    assert_logged(plant, fmi2Error, "noSuchCategory")


def test_instantiate_refuses_wrong_guid_and_model_exchange(unzipdir, plant_md):
    callbacks, log = capturing_callbacks()
    fmu = FMU2Slave(
        guid=plant_md.guid, unzipDirectory=unzipdir, modelIdentifier="CompliantMechanism"
    )
    try:
        resource = b"file:///nowhere"
        wrong_guid = b"{00000000-0000-0000-0000-000000000000}"
        cases = ((1, wrong_guid, "GUID"), (0, plant_md.guid.encode(), "Co-Simulation"))
        for kind, guid, fragment in cases:
            log.clear()
            c = fmu.fmi2Instantiate(b"bad", kind, guid, resource, ctypes.byref(callbacks), 0, 0)
            assert c is None, kind
            assert [line.status for line in log] == [fmi2Error], kind
            assert fragment in log[0].message
        # a proper instance still works
        c = fmu.fmi2Instantiate(
            b"good", 1, plant_md.guid.encode(), resource, ctypes.byref(callbacks), 0, 0
        )
        assert c is not None
        fmu.fmi2FreeInstance(c)
    finally:
        fmu.freeLibrary()


# =============================================================================================
# 8. Beyond a model's range: fmi2Discard; and fmi2Reset
# =============================================================================================

BIG_FORCE = 5e-3  # 5 mN: from rest the shuttle overshoots every model's range within 1 us


def run_to_discard(plant: Plant, h: float, max_steps: int = 100):
    """Steps with F held until doStep stops returning OK/Warning; (k, t, status) of that step."""
    for k in range(max_steps):
        status = plant.do_step(k * h, h)
        if status not in (fmi2OK, fmi2Warning):
            return k, k * h, status
    raise AssertionError("never left the model's range")


@pytest.mark.parametrize("model", MODELS, ids=["exact", "fit", "linear"])
def test_beyond_range_is_discarded_inside_the_step(open_plant, model):
    s = suspension(model)
    u_limit = 0.90 if model == ref.RATIONAL_FIT else 0.95  # docs/physics.md §3.5
    x_limit = u_limit * s.n_series * s.L
    h = 0.25e-6
    plant = open_plant()
    plant.start(stiffness_model=model, categories=("logStatusDiscard",))
    plant.set(F=BIG_FORCE)
    k, t, status = run_to_discard(plant, h)
    assert status == fmi2Discard
    assert k >= 2  # a few good steps first: the discard is not an initialization artefact
    message = assert_logged(plant, fmi2Discard, "fmi2DoStep", "discarded")
    assert "range" in message
    reached = plant.fmu.getRealStatus(fmi2LastSuccessfulTime)
    assert t < reached < t + h
    out = plant.outputs()
    assert all(math.isfinite(v) for v in out.values()), out
    # stopped on the range limit, not somewhere before it
    assert abs(out["x"]) <= x_limit and out["x"] == pytest.approx(x_limit, rel=1e-8)
    assert out["u_beam"] == pytest.approx(u_limit, rel=1e-8)
    if model != ref.EXACT:  # (the fast exact oracle stops at u = 0.6)
        y = ref.reference_trajectory(
            s, M_DEFAULT, C_DEFAULT, [ref.Segment(0.0, reached, BIG_FORCE)], (0.0, 0.0),
            [reached], x_scale=1e-4,
        )[0]
        assert out["x"] == pytest.approx(y[0], rel=1e-6)
        assert out["v"] == pytest.approx(y[1], rel=1e-6)
        assert out["F_spring"] == pytest.approx(s.spring_force(out["x"]), rel=1e-9)
    assert plant.fmu.getBooleanStatus(fmi2Terminated) is False
    # the failed step cannot be stepped over
    assert plant.do_step(reached, h) == fmi2Error
    assert_logged(plant, fmi2Error, "fmi2DoStep", "stepFailed")
    assert plant.outputs() == out
    plant.fmu.terminate()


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


# =============================================================================================
# 9. Overstress and crank-stroke warnings: one per excursion
# =============================================================================================


def overstress_run(plant: Plant):
    """250 uN step from rest, default damping: the stress swings across sigma_ult each period
    and x across the default crank's stroke end (73.4 um)."""
    n = 1100  # 0.1 us steps, ~15 periods
    return plant.run_grid(0.1e-6, n, [250e-6] * n)


def test_overstress_warned_once_per_excursion(open_plant):
    plant = open_plant()
    plant.start(categories=("logStatusWarning",))
    times, values = overstress_run(plant)
    over = np.abs(values[1:, COL["sigma"]]) > SPEC_DEFAULTS["sigma_ult"]
    expected = excursions(over)
    assert expected >= 10 and over.sum() > 10 * expected  # many overstressed steps per excursion
    warnings = [m for m in plant.messages(fmi2Warning) if "sigma_ult" in m]
    assert len(warnings) == expected
    # each warning names the stress and the time at the end of the step where it began
    begins = np.nonzero(over & ~np.concatenate(([False], over[:-1])))[0]
    for message, k in zip(warnings, begins):
        sigma = float(re.search(r"sigma = ([-0-9.e+]+) Pa", message).group(1))
        t = float(re.search(r"at t = ([-0-9.e+]+) s", message).group(1))
        assert sigma == pytest.approx(values[k + 1, COL["sigma"]], rel=1e-4)
        assert t == pytest.approx(times[k + 1], rel=1e-9)
    # the crank leaves its stroke as often, each time warned once
    lo, hi = ref.SliderCrank().x_range()
    x = values[1:, COL["x"]]
    stroke = [m for m in plant.messages(fmi2Warning) if "stroke" in m]
    assert len(stroke) == excursions((x < lo) | (x > hi)) >= 10
    assert np.all(values[1:, COL["theta"]][x > hi] == math.pi)
    # doStep says Warning exactly on the steps that logged one
    assert (plant.statuses == fmi2Warning).sum() == len(warnings) + len(stroke)


def test_a_raised_sigma_ult_is_never_exceeded_and_never_warned(open_plant):
    plant = open_plant()
    plant.start(categories=("logStatusWarning",), sigma_ult=2e9)
    _, values = overstress_run(plant)
    assert np.max(np.abs(values[:, COL["sigma"]])) < 2e9
    assert not [m for m in plant.messages() if "sigma_ult" in m]


def test_warnings_reach_the_logger_without_debug_logging(open_plant):
    """FMI 2.0.2 section 2.1.3: with fmi2Warning, 'logger' was called and the message is
    expected to have been shown to the user; only fmi2Discard's message is tied to debug mode.
    A user of fmpy.simulate_fmu(logger=...) has logging off and fmpy ignores doStep's Warning."""
    plant = open_plant(logging_on=False)
    plant.start()
    overstress_run(plant)
    assert (plant.statuses == fmi2Warning).any()
    assert any("sigma_ult" in m for m in plant.messages(fmi2Warning)), (
        "doStep returned fmi2Warning but no warning reached the logger"
    )
