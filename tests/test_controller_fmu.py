"""The FeedbackLinearizingController FMU on its own: its model description (fmpy's validation,
value references, ModelStructure), its profile parameter (grammar, presets, errors with the
offending token and position in the log) and the parameter checks at the end of initialization
(gains, force limits). Log lines are captured through the fmi2CallbackLogger that
`cosim.master.Slave` passes to fmpy's FMU2Slave.instantiate."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
import zipfile
from collections import Counter

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.master import Slave

FMI2_ERROR = 3
KP, KD = (2 * math.pi * 60e3) ** 2, 2 * (2 * math.pi * 60e3)  # the start values
CASE1_CRANK = {"r": 40e-6, "l": 160e-6}
CASE2_CRANK = {"r": 100e-6, "l": 400e-6}


@pytest.fixture
def make(controller_fmu):
    """make(**parameters) -> (Slave, log): an instance with the parameters set (before
    fmi2SetupExperiment); freed after the test."""
    made = []

    def factory(**parameters):
        log = []
        s = Slave(controller_fmu, "controller", log)
        made.append(s)
        s.set_all(parameters)
        return s, log

    yield factory
    for s in made:
        s.free()


def errors(log):
    return [r.message for r in log if r.status >= FMI2_ERROR]


# ------------------------------------------------------------------------------------------------
# Model description
# ------------------------------------------------------------------------------------------------


def test_validate_fmu(controller_fmu):
    assert validate_fmu(controller_fmu) == []


def test_value_references_are_unique(controller_md):
    """One variable per (base type, value reference) - Enumeration shares Integer's - and unique names."""
    base = {"Enumeration": "Integer"}
    keys = Counter((base.get(v.type, v.type), v.valueReference) for v in controller_md.modelVariables)
    assert [k for k, n in keys.items() if n > 1] == []
    names = Counter(v.name for v in controller_md.modelVariables)
    assert [k for k, n in names.items() if n > 1] == []


def _model_description_xml(fmu: str) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _deps(unknown: ET.Element) -> list[int]:
    text = unknown.get("dependencies")
    assert text is not None, f"Unknown {unknown.get('index')} declares no dependencies (= all knowns)"
    return [int(d) for d in text.split()]


def test_model_structure(controller_fmu):
    """Outputs lists exactly the outputs, in order; every dependency is a valid index of a known
    (Outputs: inputs; InitialUnknowns: inputs and exact parameters), ascending without repeats;
    InitialUnknowns lists every calculated output; F depends directly on x and v."""
    root = _model_description_xml(controller_fmu)
    svs = root.find("ModelVariables").findall("ScalarVariable")
    n = len(svs)
    name = {i + 1: sv.get("name") for i, sv in enumerate(svs)}
    index = {v: k for k, v in name.items()}
    causality = {i + 1: sv.get("causality", "local") for i, sv in enumerate(svs)}
    initial = {i + 1: sv.get("initial") for i, sv in enumerate(svs)}
    ms = root.find("ModelStructure")

    outputs = [int(u.get("index")) for u in ms.find("Outputs").findall("Unknown")]
    assert outputs == [i for i in range(1, n + 1) if causality[i] == "output"]
    for u in ms.find("Outputs").findall("Unknown"):
        deps = _deps(u)
        assert deps == sorted(set(deps)), f"{name[int(u.get('index'))]}: {deps}"
        for d in deps:
            assert 1 <= d <= n and causality[d] == "input", f"{name[int(u.get('index'))]} depends on {d}"

    init = [int(u.get("index")) for u in ms.find("InitialUnknowns").findall("Unknown")]
    assert init == sorted(set(init))
    required = [i for i in range(1, n + 1) if causality[i] == "output" and initial[i] in ("calculated", "approx", None)]
    assert set(required) <= set(init)
    for u in ms.find("InitialUnknowns").findall("Unknown"):
        deps = _deps(u)
        assert deps == sorted(set(deps))
        for d in deps:
            assert 1 <= d <= n, d
            known = causality[d] == "input" or (causality[d] == "parameter" and initial[d] in ("exact", "approx", None))
            assert known, f"initial unknown {name[int(u.get('index'))]} depends on {name[d]}"

    f_out = {int(u.get("index")): _deps(u) for u in ms.find("Outputs").findall("Unknown")}[index["F"]]
    assert index["x"] in f_out and index["v"] in f_out
    f_init = {int(u.get("index")): _deps(u) for u in ms.find("InitialUnknowns").findall("Unknown")}[index["F"]]
    assert index["x"] in f_init and index["v"] in f_init


# ------------------------------------------------------------------------------------------------
# Profiles
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "rise 10xs to 60deg",  # bad time unit
        "rise 10us to 60dg",  # bad angle unit
        "rise 10us to 60deg wobble",  # unknown shape
        "foo 10us",  # unknown statement
        "rise 10us 60deg",  # missing 'to'/'by'
        "rise 10us to 60deg linear(0.7)",  # blend outside (0, 0.5]
        "hold 5 µs; rise 10us to 60deg; dwell 1Ous",  # letter O for zero, after a 2-byte µ
        "rise 10us to 200deg",  # beyond bottom dead centre
    ],
)
def test_malformed_profile_is_refused_with_token_and_position(make, text):
    """fmi2SetString returns fmi2Error and logs "profile: unexpected token '<t>' at position <p>"
    where <t> really is the text at byte offset <p>; the parameter keeps its previous value."""
    s, log = make()
    with pytest.raises(FMICallException) as e:
        s.set("profile", text)
    assert e.value.function == "fmi2SetString" and e.value.status == FMI2_ERROR
    lines = errors(log)
    assert len(lines) == 1, lines
    m = re.search(r"profile: unexpected token '([^']+)' at position (\d+)", lines[0])
    assert m, lines[0]
    token, position = m.group(1), int(m.group(2))
    assert text.encode("utf-8")[position:].startswith(token.encode("utf-8")), (token, position, text)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()  # fmi2GetString is not allowed before
    assert s.get("profile") == "case1"
    s.fmu.exitInitializationMode()


def test_malformed_profile_example_from_the_brief(make):
    """The example "rise 10xs to 60deg": the log names the bad unit 'xs' at byte 7."""
    s, log = make()
    with pytest.raises(FMICallException):
        s.set("profile", "rise 10xs to 60deg")
    assert "'xs' at position 7" in errors(log)[0]


def references(slave: Slave, times_us: list[float], h: float = 2.5e-7) -> dict[float, tuple[float, float]]:
    """Steps an initialized controller alone (x = v = 0) and returns {t [µs]: (θ_ref [deg], x_ref [m])}."""
    slave.set("T_s", h)
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()
    wanted = {round(t * 1e-6 / h): t for t in times_us}
    out = {}
    for k in range(max(wanted) + 1):
        if k in wanted:
            th, x = slave.fmu.getReal([slave.variable("theta_ref").valueReference, slave.variable("x_ref").valueReference])
            out[wanted[k]] = (math.degrees(th), x)
        slave.do_step(k * h, h)
    return out


@pytest.mark.parametrize(
    "text, expected",
    [
        ("rise 10us to 60deg cycloidal; dwell 10us; return 10us harmonic",
         {0: 30, 5: 45, 10: 60, 15: 60, 20: 60, 25: 45, 30: 30, 40: 30}),
        ("dwell 10us;; hold 5 µs\n# a comment\nrise 1e-5 s by 10 deg poly345\nfall 10us by -5° sine",
         {10: 30, 15: 30, 20: 35, 25: 40, 30: 37.5, 35: 35, 45: 35}),
        ("move 20us to 1.5 rad linear(0.2); return 5us triangle", {10: (30 + math.degrees(1.5)) / 2, 20: math.degrees(1.5), 25: 30}),
    ],
)
def test_custom_profile_parses_and_runs(make, text, expected):
    """Grammar profiles (shapes, 'by' moves, comments, µs and °, spaces between a number and its
    unit, empty statements) give the crank angles their shapes imply (every shape has s(0.5) = 0.5)."""
    s, log = make(**CASE1_CRANK)
    s.set("profile", text)
    got = references(s, list(expected))
    for t, deg in expected.items():
        assert got[t][0] == pytest.approx(deg, abs=1e-9), (t, got[t])
    assert errors(log) == []


@pytest.mark.parametrize(
    "preset, crank, dwells",
    [
        # mid-dwell times [µs] -> (θ [deg], x [m]) from src/control/profile / docs/physics.md §4.6
        ("case1", CASE1_CRANK, {20: (88.93284768475533, 37.72e-6), 60: (88.93284768475533, 37.72e-6),
                                100: (88.93284768475533, 37.72e-6), 40: (30.0, 0.0)}),
        ("case2", CASE2_CRANK, {20: (69.743439002384, 60e-6), 65: (104.24950269450339, 120e-6),
                                120: (161.36281906346528, 179.5e-6), 147: (30.0, 0.0)}),
    ],
)
def test_presets(make, preset, crank, dwells):
    """The presets dwell where src/control/profile says, and through the case's slider-crank
    these angles are the paper's shuttle positions."""
    s, log = make(**crank)
    s.set("profile", preset)
    got = references(s, list(dwells))
    for t, (deg, x) in dwells.items():
        assert got[t][0] == pytest.approx(deg, abs=1e-9)
        assert got[t][1] == pytest.approx(x, rel=1e-9, abs=1e-15)
    assert errors(log) == []


@pytest.mark.parametrize(
    "text, message",
    [
        ("RISE 10us to 60deg", "unknown keyword 'RISE' at position 0: keywords are lowercase (did you mean 'rise'?)"),
        ("dwell 1Ms", "unknown unit 'Ms' at position 7: units are lowercase (did you mean 'ms'?)"),
        ("CASE1", "unknown preset 'CASE1' at position 0: preset names are lowercase (did you mean 'case1'?)"),
    ],
)
def test_profile_words_are_lowercase_and_a_wrong_case_gets_a_hint(make, text, message):
    """Keywords, units and presets are lowercase only (SI units are case-sensitive: ms is not
    Ms); a word in another case is refused with a hint naming the right spelling, and the
    profile keeps its value."""
    s, log = make()
    with pytest.raises(FMICallException):
        s.set("profile", text)
    assert any(message in r for r in errors(log)), errors(log)
    s.fmu.setupExperiment()
    s.fmu.enterInitializationMode()
    assert s.get("profile") == "case1"


# ------------------------------------------------------------------------------------------------
# Parameter checks at the end of initialization
# ------------------------------------------------------------------------------------------------


def exit_initialization(slave: Slave):
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()


@pytest.mark.parametrize(
    "name, value",
    [
        ("Kp", 0.0),
        ("Kp", -KP),
        ("Kd", 0.0),
        ("Ki", KP * KD),  # Routh-Hurwitz needs K_I < K_P K_D
        ("Ki", 3 * KP * KD),
    ],
)
def test_bad_gains_are_refused(make, name, value):
    """exitInitializationMode returns fmi2Error and logs a line naming the gain; the instance stays
    in initialization mode, so a corrected value lets it finish."""
    s, log = make(**{name: value})
    with pytest.raises(FMICallException) as e:
        exit_initialization(s)
    assert e.value.function == "fmi2ExitInitializationMode" and e.value.status == FMI2_ERROR
    lines = errors(log)
    assert len(lines) == 1 and re.search(rf"\b{name}\b", lines[0]), lines
    s.set(name, {"Kp": KP, "Kd": KD, "Ki": 0.0}[name])
    s.fmu.exitInitializationMode()


def test_good_pid_gains_are_accepted(make):
    w = 2 * math.pi * 250e3
    s, log = make(Kp=3 * w * w, Kd=3 * w, Ki=w**3)
    exit_initialization(s)
    assert errors(log) == []


@pytest.mark.parametrize("f_min, f_max", [(1e-4, -1e-4), (2e-4, 1e-4)])
def test_force_limits_out_of_order_are_refused(make, f_min, f_max):
    s, log = make(F_min=f_min, F_max=f_max)
    with pytest.raises(FMICallException) as e:
        exit_initialization(s)
    assert e.value.function == "fmi2ExitInitializationMode" and e.value.status == FMI2_ERROR
    lines = errors(log)
    assert len(lines) == 1 and re.search(r"\bF_(min|max)\b", lines[0]), lines


def test_equal_force_limits_are_accepted(make):
    """F_min = F_max is a (degenerate) valid actuator: the force is that constant."""
    s, log = make(F_min=5e-5, F_max=5e-5)
    exit_initialization(s)
    assert s.get("F") == 5e-5
    assert errors(log) == []
    assert np.isfinite(s.get("theta_ref"))
