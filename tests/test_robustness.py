"""Robustness of both FMUs against a careless or hostile master (issue 4, item 3).

Every refused request must return fmi2Error with a log line that names what was refused, and
leave the instance as it was: the getters return the previous values, no output becomes NaN, and
the instance goes on. Covered, for both FMUs and table-driven:

- NaN and +-inf for every Real that may be set, in every state where it may be set;
- physically impossible parameters (refused when set, or at fmi2ExitInitializationMode at the
  latest, which then stays in initialization mode until the value is corrected);
- unknown value references and value references of the wrong type, through all eight get/set
  functions; setting outputs; setting fixed parameters after initialization;
- bad step sizes, fmi2DoStep at a wrong communication point, past stopTime;
- the FMI 2.0 Co-Simulation state machine: every function in every reachable state, against the
  standard's table (FMI 2.0.x section 4.2.4, written out below independently of src/fmi2/state.rs);
- deflection beyond a stiffness model's range (fmi2Discard, then stepFailed) and stress beyond
  sigma_ult (one warning per excursion), in the directions tests/test_plant_fmu.py does not drive.

The harness here (Library, Instance) talks to the FMUs through fmpy's FMU2Slave function table
with the raw fmi2Xxx functions, so every status comes back as returned; each instance captures
its own log lines. tests/test_fmu_state.py imports it.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_robustness.py -q
"""

from __future__ import annotations

import ctypes
import math
import pathlib
import re
from dataclasses import dataclass

import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2Discard,
    fmi2DoStepStatus,
    fmi2Error,
    fmi2False,
    fmi2FMUstate,
    fmi2Integer,
    fmi2LastSuccessfulTime,
    fmi2OK,
    fmi2PendingStatus,
    fmi2Real,
    fmi2Status,
    fmi2String,
    fmi2Terminated,
    fmi2True,
    fmi2ValueReference,
    fmi2Warning,
)

NAN = math.nan
INF = math.inf

# =============================================================================================
# Harness
# =============================================================================================


# The logger as these FMUs call it: logger(env, instanceName, status, category, "%s", text).
# fmpy's native proxy (fmpy.logging.addLoggerProxy) would format any variadic message, but it
# keeps a single logger for the whole process (the last one registered receives every line of
# every instance), so each instance here has its own callback that takes the first variadic
# argument as a sixth parameter (passed in the same register either way on x86-64 and
# aarch64 Linux).
LOGGER_WITH_ONE_ARGUMENT = ctypes.CFUNCTYPE(
    None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
    ctypes.c_char_p,
)


@dataclass(frozen=True)
class LogLine:
    status: int
    category: str
    message: str


class Library:
    """One FMU: its model description and its loaded shared library, shared by any number of
    instances (fmpy's FMU2Slave is used only for its table of fmi2Xxx functions)."""

    def __init__(self, fmu: str, unzipdir: str):
        self.path = fmu
        self.md = read_model_description(fmu)
        self.identifier = self.md.coSimulation.modelIdentifier
        self.unzipdir = unzipdir
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.api = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=self.identifier,
            instanceName="library",
        )
        self.resources = pathlib.Path(unzipdir, "resources").resolve().as_uri().encode()

    def names(self, causality: str, type_: str | None = None) -> list[str]:
        return [
            v.name
            for v in self.md.modelVariables
            if v.causality == causality and (type_ is None or v.type == type_)
        ]

    @property
    def outputs(self) -> list[str]:
        return self.names("output")

    def start(self, name: str):
        """The start value of `name` as the model description writes it, typed."""
        v = self.variables[name]
        if v.type == "Real":
            return float(v.start)
        if v.type in ("Integer", "Enumeration"):
            return int(v.start)
        if v.type == "Boolean":
            return v.start in (True, "true", "1", 1)
        return v.start


class Instance:
    """One fmi2Component of a Library, with its own logger callback capturing every line."""

    def __init__(self, lib: Library, name: str = "instance", logging_on: bool = False):
        self.lib = lib
        self.name = name
        self.log: list[LogLine] = []
        self.freed = False

        def logger(_env, _instance, status, category, fmt, first):
            fmt = fmt or b""
            # These FMUs call the logger with the format "%s" and the text (README: FMI
            # behaviour); any other format is recorded as it is, unformatted, and flagged.
            text = (first or b"") if fmt == b"%s" else fmt
            if fmt != b"%s":
                self.formats.append(fmt)
            self.log.append(
                LogLine(
                    int(status),
                    (category or b"").decode("utf-8", "replace"),
                    text.decode("utf-8", "replace"),
                )
            )

        self.formats: list[bytes] = []
        self._logger = LOGGER_WITH_ONE_ARGUMENT(logger)  # must outlive the instance
        cb = fmi2CallbackFunctions()
        cb.logger = ctypes.cast(self._logger, fmi2CallbackLoggerTYPE)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb  # must outlive the instance
        self.c = lib.api.fmi2Instantiate(
            name.encode(),
            fmi2CoSimulation,
            lib.md.guid.encode(),
            lib.resources,
            ctypes.byref(cb),
            fmi2False,
            fmi2True if logging_on else fmi2False,
        )
        assert self.c, f"fmi2Instantiate of {lib.identifier} failed: {self.log}"

    # -- raw calls ---------------------------------------------------------------------------
    def call(self, function: str, *args) -> int:
        """Calls fmi2<function>(c, *args) and returns its fmi2Status, whatever it is."""
        f = getattr(self.lib.api, function)
        try:
            result = f(self.c, *args)
        except FMICallException as e:
            return e.status
        return fmi2OK if result is None else int(result)

    def vr(self, name: str) -> int:
        return self.lib.variables[name].valueReference

    # -- values ------------------------------------------------------------------------------
    def set(self, name: str, value, vr: int | None = None) -> int:
        """Sets one variable by name through the function of its type; returns the status."""
        type_ = self.lib.variables[name].type
        vrs = (fmi2ValueReference * 1)(self.vr(name) if vr is None else vr)
        if type_ == "Real":
            return self.call("fmi2SetReal", vrs, 1, (fmi2Real * 1)(value))
        if type_ in ("Integer", "Enumeration"):
            return self.call("fmi2SetInteger", vrs, 1, (fmi2Integer * 1)(value))
        if type_ == "Boolean":
            return self.call("fmi2SetBoolean", vrs, 1, (fmi2Boolean * 1)(int(bool(value))))
        return self.call("fmi2SetString", vrs, 1, (fmi2String * 1)(str(value).encode()))

    def get(self, name: str):
        """(status, value) of one variable by name."""
        type_ = self.lib.variables[name].type
        vrs = (fmi2ValueReference * 1)(self.vr(name))
        if type_ == "Real":
            out = (fmi2Real * 1)()
            return self.call("fmi2GetReal", vrs, 1, out), out[0]
        if type_ in ("Integer", "Enumeration"):
            out = (fmi2Integer * 1)()
            return self.call("fmi2GetInteger", vrs, 1, out), out[0]
        if type_ == "Boolean":
            out = (fmi2Boolean * 1)()
            return self.call("fmi2GetBoolean", vrs, 1, out), bool(out[0])
        out = (fmi2String * 1)()
        status = self.call("fmi2GetString", vrs, 1, out)
        return status, (out[0] or b"").decode()

    def value(self, name: str):
        status, v = self.get(name)
        assert status == fmi2OK, f"get {name}: status {status}; {self.log[-3:]}"
        return v

    def reals(self, names) -> np.ndarray:
        names = list(names)
        vrs = (fmi2ValueReference * len(names))(*[self.vr(n) for n in names])
        out = (fmi2Real * len(names))()
        status = self.call("fmi2GetReal", vrs, len(names), out)
        assert status == fmi2OK, f"getReal {names}: status {status}; {self.log[-3:]}"
        return np.array(out[:], dtype=float)

    def outputs(self) -> np.ndarray:
        return self.reals(self.lib.outputs)

    # -- life cycle --------------------------------------------------------------------------
    def setup(self, tolerance=None, start=0.0, stop=None) -> int:
        return self.call(
            "fmi2SetupExperiment",
            fmi2False if tolerance is None else fmi2True,
            0.0 if tolerance is None else tolerance,
            start,
            fmi2False if stop is None else fmi2True,
            0.0 if stop is None else stop,
        )

    def categories(self, *names: str) -> int:
        arr = (fmi2String * len(names))(*[n.encode() for n in names])
        return self.call("fmi2SetDebugLogging", fmi2True, len(names), arr)

    def initialize(self, params=None, tolerance=None, start=0.0, stop=None) -> None:
        """setupExperiment, parameters, enter and exit initialization mode; all must succeed."""
        assert self.setup(tolerance, start, stop) == fmi2OK, self.log
        for name, value in (params or {}).items():
            assert self.set(name, value) == fmi2OK, (name, value, self.log[-1:])
        assert self.call("fmi2EnterInitializationMode") == fmi2OK, self.log
        assert self.call("fmi2ExitInitializationMode") == fmi2OK, self.log

    def step(self, t: float, h: float) -> int:
        return self.call("fmi2DoStep", t, h, fmi2True)

    def last_successful_time(self) -> float:
        out = fmi2Real()
        assert self.call("fmi2GetRealStatus", fmi2LastSuccessfulTime, ctypes.byref(out)) == fmi2OK
        return out.value

    # -- FMU state ---------------------------------------------------------------------------
    def get_state(self, into: fmi2FMUstate | None = None) -> fmi2FMUstate:
        s = fmi2FMUstate() if into is None else into
        assert self.call("fmi2GetFMUstate", ctypes.byref(s)) == fmi2OK, self.log[-1:]
        return s

    def set_state(self, s: fmi2FMUstate) -> int:
        return self.call("fmi2SetFMUstate", s)

    def free_state(self, s: fmi2FMUstate) -> int:
        return self.call("fmi2FreeFMUstate", ctypes.byref(s))

    def serialize(self, s: fmi2FMUstate) -> bytes:
        size = ctypes.c_size_t()
        assert self.call("fmi2SerializedFMUstateSize", s, ctypes.byref(size)) == fmi2OK
        buf = ctypes.create_string_buffer(size.value)
        assert self.call("fmi2SerializeFMUstate", s, buf, size) == fmi2OK
        return buf.raw

    def deserialize(self, data: bytes, into: fmi2FMUstate | None = None):
        """(status, state) of fmi2DeSerializeFMUstate; `into` is reused when given."""
        s = fmi2FMUstate() if into is None else into
        buf = ctypes.create_string_buffer(data, len(data)) if data else None
        status = self.call("fmi2DeSerializeFMUstate", buf, len(data), ctypes.byref(s))
        return status, s

    def snapshot_bytes(self) -> bytes:
        """The instance's complete current state as bytes (get, serialize, free)."""
        s = self.get_state()
        try:
            return self.serialize(s)
        finally:
            assert self.free_state(s) == fmi2OK

    # -- the life-cycle state, as the FMU reports it -----------------------------------------
    def state(self) -> str:
        """The FMU's own life-cycle state: fmi2CancelStep is legal in no state these slaves
        reach (only in stepInProgress), so it is refused with a line naming the state."""
        n = len(self.log)
        assert self.call("fmi2CancelStep") == fmi2Error
        for line in self.log[n:]:
            m = re.search(r"fmi2CancelStep: not allowed in state (\w+)", line.message)
            if m:
                return m.group(1)
        raise AssertionError(f"fmi2CancelStep logged no state: {self.log[n:]}")

    # -- log ---------------------------------------------------------------------------------
    def mark(self) -> int:
        return len(self.log)

    def lines(self, since: int = 0, status: int | None = None) -> list[LogLine]:
        return [l for l in self.log[since:] if status is None or l.status == status]

    def free(self) -> None:
        if not self.freed:
            self.freed = True
            self.lib.api.fmi2FreeInstance(self.c)


def refused(inst: Instance, status: int, since: int, *fragments: str) -> str:
    """Asserts fmi2Error and an error line since `since` containing every fragment; returns it."""
    new = inst.lines(since)
    assert status == fmi2Error, f"expected fmi2Error, got {status}; log {new}"
    for line in new:
        if line.status == fmi2Error and all(f in line.message for f in fragments):
            return line.message
    raise AssertionError(f"no error line with {fragments}; lines: {[l.message for l in new]}")


def names_value(message: str, value: float) -> bool:
    """Whether a log line shows the non-finite value (Rust writes NaN, inf, -inf)."""
    text = message.lower()
    if math.isnan(value):
        return "nan" in text
    return ("-inf" in text) if value < 0 else ("inf" in text and "-inf" not in text)


def all_finite(values) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


# =============================================================================================
# Fixtures
# =============================================================================================


@pytest.fixture(scope="session")
def plant_lib(plant_fmu, tmp_path_factory) -> Library:
    return Library(plant_fmu, extract(plant_fmu, str(tmp_path_factory.mktemp("robust_plant"))))


@pytest.fixture(scope="session")
def controller_lib(controller_fmu, tmp_path_factory) -> Library:
    d = extract(controller_fmu, str(tmp_path_factory.mktemp("robust_controller")))
    return Library(controller_fmu, d)


@pytest.fixture(params=["plant", "controller"])
def lib(request) -> Library:
    return request.getfixturevalue(f"{request.param}_lib")


@pytest.fixture
def make():
    """A factory of instances, each freed after the test."""
    made: list[Instance] = []

    def factory(lib: Library, name: str = "instance", logging_on: bool = False) -> Instance:
        inst = Instance(lib, name, logging_on)
        made.append(inst)
        return inst

    yield factory
    for inst in made:
        inst.free()
    formats = {f for inst in made for f in inst.formats}
    assert not formats, f"the logger was called with formats other than %s: {formats}"


H = 2e-8  # the default communication step
BIG_FORCE = 1e-2  # 10 mN: from rest every stiffness model's range is left within ~1 us


def drive(inst: Instance, n: int, k0: int = 0, h: float = H) -> float:
    """n successful steps, from step k0 on (t_k = k h: time counted, not summed); returns the
    time reached. The controller is fed a small measured motion so that its outputs change."""
    is_controller = "x_ref_in" in inst.lib.variables
    for k in range(k0, k0 + n):
        t = k * h
        if is_controller:
            assert inst.set("x", 1e-7 * math.sin(1e6 * t)) == fmi2OK
            assert inst.set("v", 0.1 * math.cos(1e6 * t)) == fmi2OK
        else:
            assert inst.set("F", 50e-6) == fmi2OK
        status = inst.step(t, h)
        assert status in (fmi2OK, fmi2Warning), (t, status, inst.log[-2:])
    return (k0 + n) * h


# =============================================================================================
# 1. NaN and +-inf for every Real that may be set
# =============================================================================================


def good_value(lib: Library, name: str) -> float:
    """A valid value different from the start value."""
    start = lib.start(name)
    if start != 0.0:
        return start * 1.01
    return {"F": 20e-6, "x0": 1e-7, "v0": 1e-3, "x": 1e-7, "v": 1e-3, "x_ref_in": 1e-7,
            "v_ref_in": 1e-3, "a_ref_in": 1.0, "Ki": 1e9}[name]


XML = pathlib.Path(__file__).resolve().parent.parent / "modelDescription"


def settable_reals(xml: str) -> list[str]:
    """Every Real input and parameter of a model description (parametrization needs them at
    collection time, so they come from the XML sources, which the FMUs ship unchanged)."""
    md = read_model_description(str(XML / xml))
    return [v.name for v in md.modelVariables
            if v.type == "Real" and v.causality in ("input", "parameter")]


SETTABLE = [("plant", n) for n in settable_reals("CompliantMechanism.xml")] + [
    ("controller", n) for n in settable_reals("FeedbackLinearizingController.xml")
]


@pytest.mark.parametrize("bad", [NAN, INF, -INF], ids=["nan", "+inf", "-inf"])
@pytest.mark.parametrize("fmu, name", SETTABLE, ids=[f"{f}-{n}" for f, n in SETTABLE])
def test_non_finite_real_is_refused_and_the_last_good_value_kept(request, make, fmu, name, bad):
    lib = request.getfixturevalue(f"{fmu}_lib")
    inst = make(lib)
    is_input = lib.variables[name].causality == "input"
    good = good_value(lib, name)

    def refuse_here() -> None:
        n = inst.mark()
        message = refused(inst, inst.set(name, bad), n, "fmi2SetReal", f"'{name}'")
        assert names_value(message, bad), message

    # instantiated: a good value, then the bad one
    assert inst.setup() == fmi2OK
    assert inst.set(name, good) == fmi2OK
    refuse_here()
    # initialization mode: the good value was kept, and the bad one is refused again
    assert inst.call("fmi2EnterInitializationMode") == fmi2OK
    assert inst.value(name) == good
    refuse_here()
    assert inst.value(name) == good
    assert inst.call("fmi2ExitInitializationMode") == fmi2OK, inst.log[-1:]
    assert inst.value(name) == good
    assert all_finite(inst.outputs())
    if not is_input:
        return
    # stepping: an input refused between steps keeps its value and no output changes
    t = 0.0
    for k in range(3):
        assert inst.step(t, H) in (fmi2OK, fmi2Warning)
        t += H
        assert inst.set(name, good) == fmi2OK
    before = inst.outputs()
    refuse_here()
    assert inst.value(name) == good
    after = inst.outputs()
    assert all_finite(after)
    np.testing.assert_array_equal(after, before)
    assert inst.state() == "stepComplete"
    assert inst.step(t, H) in (fmi2OK, fmi2Warning)
    assert all_finite(inst.outputs())


def test_a_refused_value_stops_the_call_and_keeps_later_values(controller_lib, make):
    """A multi-value fmi2SetReal applies values in order up to the refused one: that one and
    the ones after it keep their values (README: FMI behaviour)."""
    inst = make(controller_lib)
    inst.initialize()
    assert inst.set("v", 0.25) == fmi2OK and inst.set("x_ref_in", 3e-6) == fmi2OK
    vrs = (fmi2ValueReference * 3)(inst.vr("x"), inst.vr("v"), inst.vr("x_ref_in"))
    n = inst.mark()
    status = inst.call("fmi2SetReal", vrs, 3, (fmi2Real * 3)(1e-7, NAN, 5e-6))
    refused(inst, status, n, "'v'")
    assert inst.value("v") == 0.25
    assert inst.value("x_ref_in") == 3e-6
    assert all_finite(inst.outputs())


# =============================================================================================
# 2. Physically impossible parameters
# =============================================================================================

KP = 1.4212230337568676e11
KD = 7.539822368615503e5

# (fmu or "both", name, impossible value, names the line must contain)
IMPOSSIBLE = [
    ("both", "m", 0.0, ["m"]),
    ("both", "m", -4e-12, ["m"]),
    ("both", "c", -1e-9, ["c"]),
    ("plant", "c", 1e8, ["c"]),  # a damping ratio of 1.4e13: beyond the 1e4 the plant takes
    ("both", "E", 0.0, ["E"]),
    ("both", "E", -1.4e11, ["E"]),
    ("both", "I", 0.0, ["I"]),
    ("both", "I", -7e-24, ["I"]),
    ("both", "L", 0.0, ["L"]),
    ("both", "L", -1.25e-4, ["L"]),
    ("both", "h", 0.0, ["h"]),
    ("both", "h", -3e-6, ["h"]),
    ("both", "r", 1.6e-4, ["r"]),  # r = l: the crank cannot turn
    ("both", "l", 2e-5, ["l"]),  # l < r
    ("both", "n_series", 0, ["n_series"]),
    ("both", "n_series", -2, ["n_series"]),
    ("both", "n_parallel", 0, ["n_parallel"]),
    ("both", "n_parallel", -8, ["n_parallel"]),
    ("both", "stiffness_model", 0, ["stiffness_model"]),
    ("both", "stiffness_model", 4, ["stiffness_model"]),
    ("both", "theta0", -0.1, ["theta0"]),
    ("both", "theta0", 3.2, ["theta0"]),
    ("plant", "sigma_ult", 0.0, ["sigma_ult"]),
    ("plant", "sigma_ult", -9.3e8, ["sigma_ult"]),
    ("plant", "x0", 1e-3, ["x"]),  # beyond every model's range (4.75e-4 m)
    ("controller", "F_min", 2e-3, ["F_min", "F_max"]),  # F_min > F_max
    ("controller", "F_max", -2e-3, ["F_min", "F_max"]),  # F_max < F_min
    ("controller", "Kp", 0.0, ["Kp"]),
    ("controller", "Kp", -1.0, ["Kp"]),
    ("controller", "Kd", 0.0, ["Kd"]),
    ("controller", "Kd", -1.0, ["Kd"]),
    ("controller", "Ki", -1.0, ["Ki"]),
    ("controller", "Ki", KP * KD, ["Ki"]),  # Ki = Kp Kd: marginally stable
    ("controller", "Ki", 2 * KP * KD, ["Ki"]),
    ("controller", "T_s", 0.0, ["T_s"]),
    ("controller", "T_s", -2e-8, ["T_s"]),
    ("controller", "reference", 3, ["reference"]),
    ("controller", "profile", "rise 10xs to 60deg", ["profile"]),
]
CASES = [
    (f, name, bad, words)
    for fmu, name, bad, words in IMPOSSIBLE
    for f in (("plant", "controller") if fmu == "both" else (fmu,))
]


def names_all(message: str, words) -> bool:
    """Whether every word appears in the message as a name (not inside another word)."""
    return all(re.search(rf"(?<![A-Za-z0-9_]){re.escape(w)}(?![A-Za-z0-9_])", message) for w in words)


@pytest.mark.parametrize("phase", ["instantiated", "initializationMode"])
@pytest.mark.parametrize(
    "fmu, name, bad, words", CASES, ids=[f"{f}-{n}={b}" for f, n, b, _ in CASES]
)
def test_impossible_parameter_is_refused_by_exit_initialization_at_the_latest(
    request, make, fmu, name, bad, words, phase
):
    lib = request.getfixturevalue(f"{fmu}_lib")
    inst = make(lib)
    start = lib.start(name)
    assert inst.setup() == fmi2OK
    if phase == "initializationMode":
        assert inst.call("fmi2EnterInitializationMode") == fmi2OK
    n = inst.mark()
    status = inst.set(name, bad)
    if status != fmi2OK:
        # refused at once: the line names the parameter, the value is kept, initialization ends
        message = refused(inst, status, n, f"'{name}'")
        assert names_all(message, words), message
        if phase == "instantiated":
            assert inst.call("fmi2EnterInitializationMode") == fmi2OK
        assert inst.value(name) == start
        assert inst.call("fmi2ExitInitializationMode") == fmi2OK, inst.log[-1:]
        assert inst.state() == "stepComplete"
        return
    # accepted alone: the combination must be refused when initialization ends ...
    if phase == "instantiated":
        assert inst.call("fmi2EnterInitializationMode") == fmi2OK
    n = inst.mark()
    message = refused(inst, inst.call("fmi2ExitInitializationMode"), n, "fmi2ExitInitializationMode")
    assert names_all(message, words), f"the line should name {words}: {message}"
    # ... and the instance stays in initialization mode, where the value can be corrected
    assert inst.state() == "initializationMode"
    assert inst.step(0.0, H) == fmi2Error
    assert inst.set(name, start) == fmi2OK
    assert inst.call("fmi2ExitInitializationMode") == fmi2OK, inst.log[-1:]
    assert inst.state() == "stepComplete"
    assert all_finite(inst.outputs())
    assert inst.step(0.0, H) in (fmi2OK, fmi2Warning)


def test_the_largest_stable_integral_gain_is_accepted(controller_lib, make):
    inst = make(controller_lib)
    inst.initialize({"Ki": KP * KD * (1 - 1e-9)})
    assert all_finite(inst.outputs())


# =============================================================================================
# 3. Unknown value references, wrong types, outputs, fixed parameters
# =============================================================================================

UNKNOWN_VR = 999_999


def test_unknown_and_wrongly_typed_value_references_are_refused(lib, make):
    inst = make(lib)
    inst.initialize()
    drive(inst, 3)
    before = inst.outputs()
    vr = (fmi2ValueReference * 1)(UNKNOWN_VR)
    calls = {
        "fmi2SetReal": (fmi2Real * 1)(1.0),
        "fmi2GetReal": (fmi2Real * 1)(),
        "fmi2SetInteger": (fmi2Integer * 1)(1),
        "fmi2GetInteger": (fmi2Integer * 1)(),
        "fmi2SetBoolean": (fmi2Boolean * 1)(1),
        "fmi2GetBoolean": (fmi2Boolean * 1)(),
        "fmi2SetString": (fmi2String * 1)(b"case1"),
        "fmi2GetString": (fmi2String * 1)(),
    }
    for function, values in calls.items():
        n = inst.mark()
        refused(inst, inst.call(function, vr, 1, values), n, function, str(UNKNOWN_VR))
    # a Real's value reference through the other families, and an Integer's through Real
    real_output = lib.outputs[0]
    integer = "n_series"
    for function, values, name in (
        ("fmi2GetInteger", (fmi2Integer * 1)(), real_output),
        ("fmi2GetBoolean", (fmi2Boolean * 1)(), real_output),
        ("fmi2GetString", (fmi2String * 1)(), real_output),
        ("fmi2SetInteger", (fmi2Integer * 1)(1), real_output),
        ("fmi2SetBoolean", (fmi2Boolean * 1)(1), real_output),
        ("fmi2SetString", (fmi2String * 1)(b"1"), real_output),
        ("fmi2GetReal", (fmi2Real * 1)(), integer),
        ("fmi2SetReal", (fmi2Real * 1)(4.0), integer),
    ):
        n = inst.mark()
        vrs = (fmi2ValueReference * 1)(inst.vr(name))
        refused(inst, inst.call(function, vrs, 1, values), n, function, f"'{name}'")
    assert inst.state() == "stepComplete"
    after = inst.outputs()
    assert all_finite(after)
    np.testing.assert_array_equal(after, before)
    drive(inst, 2, k0=3)


@pytest.mark.parametrize("phase", ["instantiated", "initializationMode", "stepComplete"])
def test_outputs_cannot_be_set(lib, make, phase):
    inst = make(lib)
    assert inst.setup() == fmi2OK
    if phase != "instantiated":
        assert inst.call("fmi2EnterInitializationMode") == fmi2OK
    if phase == "stepComplete":
        assert inst.call("fmi2ExitInitializationMode") == fmi2OK
        drive(inst, 2)
    before = inst.outputs() if phase != "instantiated" else None
    for name in lib.outputs:
        n = inst.mark()
        refused(inst, inst.set(name, 1e-6), n, "fmi2SetReal", f"'{name}'")
    assert inst.state() == phase
    if before is not None:
        np.testing.assert_array_equal(inst.outputs(), before)


def a_different_valid_value(lib: Library, name: str):
    v = lib.variables[name]
    if v.type == "Real":
        return good_value(lib, name)
    if v.type == "Boolean":
        return not lib.start(name)
    if v.type == "String":
        return "case2"
    return {"n_series": 2, "n_parallel": 4, "stiffness_model": 3, "reference": 2}[name]


def test_fixed_parameters_cannot_be_set_after_initialization(lib, make):
    inst = make(lib)
    inst.initialize()
    drive(inst, 2)
    before = inst.outputs()
    parameters = lib.names("parameter")
    assert len(parameters) >= 14
    for name in parameters:
        assert lib.variables[name].variability == "fixed"
        start = lib.start(name)
        n = inst.mark()
        message = refused(inst, inst.set(name, a_different_valid_value(lib, name)), n, f"'{name}'")
        assert "fixed" in message, message
        assert inst.value(name) == start, name
    np.testing.assert_array_equal(inst.outputs(), before)
    assert inst.state() == "stepComplete"
    drive(inst, 2, k0=2)


# =============================================================================================
# 4. Step sizes, communication points, stop time
# =============================================================================================


@pytest.mark.parametrize(
    "h", [0.0, -0.0, -H, -INF, NAN, INF], ids=["zero", "-zero", "negative", "-inf", "nan", "+inf"]
)
def test_bad_step_size_is_refused_and_the_clock_kept(lib, make, h):
    inst = make(lib)
    inst.initialize()
    t = drive(inst, 5)
    before = inst.outputs()
    n = inst.mark()
    refused(inst, inst.step(t, h), n, "fmi2DoStep", "communicationStepSize")
    assert inst.state() == "stepComplete"
    np.testing.assert_array_equal(inst.outputs(), before)
    # the clock did not move: the next step starts where the last good one ended
    twin = make(lib, "twin")
    twin.initialize()
    drive(twin, 7)
    drive(inst, 2, k0=5)
    np.testing.assert_array_equal(inst.outputs(), twin.outputs())


@pytest.mark.parametrize(
    "where", ["ahead", "behind", "start", "far", "nan", "-inf", "relative 1e-6"]
)
def test_do_step_at_a_wrong_communication_point_is_refused(lib, make, where):
    inst = make(lib)
    inst.initialize()
    t = drive(inst, 5)
    wrong = {
        "ahead": t + H,
        "behind": t - H,
        "start": 0.0,
        "far": 1.0,
        "nan": NAN,
        "-inf": -INF,
        "relative 1e-6": t * (1 + 1e-6),
    }[where]
    before = inst.outputs()
    n = inst.mark()
    refused(inst, inst.step(wrong, H), n, "fmi2DoStep", "currentCommunicationPoint")
    assert inst.state() == "stepComplete"
    np.testing.assert_array_equal(inst.outputs(), before)
    drive(inst, 1, k0=5)


def test_a_master_clock_off_by_rounding_is_accepted(lib, make):
    inst = make(lib)
    inst.initialize()
    t = drive(inst, 5)
    assert inst.step(t * (1 + 1e-11), H) in (fmi2OK, fmi2Warning), inst.log[-1:]
    # steps summed by the master (0.1 + 0.2 style rounding) are accepted too
    t2 = 0.0
    for _ in range(6):
        t2 += H
    assert inst.step(t2, H) in (fmi2OK, fmi2Warning), inst.log[-1:]


def test_stepping_past_stop_time_is_refused(lib, make):
    inst = make(lib)
    inst.initialize(stop=10 * H)
    t = drive(inst, 10)
    n = inst.mark()
    refused(inst, inst.step(t, H), n, "fmi2DoStep", "stopTime")
    assert inst.state() == "stepComplete"
    assert all_finite(inst.outputs())


def test_setup_experiment_refuses_bad_arguments(lib, make):
    inst = make(lib)
    for args, fragment in (
        ((fmi2True, 0.0, 0.0, fmi2False, 0.0), "tolerance"),
        ((fmi2True, -1e-6, 0.0, fmi2False, 0.0), "tolerance"),
        ((fmi2True, NAN, 0.0, fmi2False, 0.0), "tolerance"),
        ((fmi2False, 0.0, NAN, fmi2False, 0.0), "startTime"),
        ((fmi2False, 0.0, INF, fmi2False, 0.0), "startTime"),
        ((fmi2False, 0.0, 1e-6, fmi2True, 0.0), "stopTime"),
        ((fmi2False, 0.0, 0.0, fmi2True, NAN), "stopTime"),
    ):
        n = inst.mark()
        refused(inst, inst.call("fmi2SetupExperiment", *args), n, "fmi2SetupExperiment", fragment)
        assert inst.state() == "instantiated"
    inst.initialize()
    drive(inst, 2)


# =============================================================================================
# 5. The FMI 2.0 Co-Simulation state machine
# =============================================================================================

# The standard's table (FMI 2.0.x section 4.2.4, "Co-Simulation: calling sequence"; the same
# masks as the Modelica Association's Reference FMUs, fmi2Functions.c), restricted to the states
# a synchronous slave reaches. stepInProgress and stepCanceled never occur; fatal is not
# reachable from outside (a caught panic). Written here independently of src/fmi2/state.rs.
I, INIT, DONE, FAILED, TERM, ERR = (
    "instantiated",
    "initializationMode",
    "stepComplete",
    "stepFailed",
    "terminated",
    "error",
)
EVERY = {I, INIT, DONE, FAILED, TERM, ERR}
READ = {INIT, DONE, FAILED, TERM, ERR}
WRITE = {I, INIT, DONE}
STATUS = {DONE, FAILED, TERM}
STANDARD = {
    "fmi2SetDebugLogging": EVERY,
    "fmi2SetupExperiment": {I},
    "fmi2EnterInitializationMode": {I},
    "fmi2ExitInitializationMode": {INIT},
    "fmi2Terminate": {DONE, FAILED},
    "fmi2Reset": EVERY,
    "fmi2GetReal": READ,
    "fmi2GetInteger": READ,
    "fmi2GetBoolean": READ,
    "fmi2GetString": READ,
    "fmi2SetReal": WRITE,
    "fmi2SetInteger": WRITE,
    "fmi2SetBoolean": WRITE,
    "fmi2SetString": WRITE,
    "fmi2GetFMUstate": EVERY,
    "fmi2SetFMUstate": EVERY,
    "fmi2FreeFMUstate": EVERY,
    "fmi2SerializedFMUstateSize": EVERY,
    "fmi2SerializeFMUstate": EVERY,
    "fmi2DeSerializeFMUstate": EVERY,
    "fmi2GetDirectionalDerivative": READ,
    "fmi2SetRealInputDerivatives": WRITE,
    "fmi2GetRealOutputDerivatives": {DONE, FAILED, TERM, ERR},
    "fmi2DoStep": {DONE},
    "fmi2CancelStep": set(),  # stepInProgress only
    "fmi2GetStatus": STATUS,
    "fmi2GetRealStatus": STATUS,
    "fmi2GetIntegerStatus": STATUS,
    "fmi2GetBooleanStatus": STATUS,
    "fmi2GetStringStatus": STATUS,
}
# Capabilities these FMUs do not offer (the XML says so): legal calls still return fmi2Error,
# with a line that is not about the state.
UNSUPPORTED = {
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2CancelStep",
    "fmi2GetStatus",  # there is never a pending step to report on
    "fmi2GetIntegerStatus",
    "fmi2GetStringStatus",
}


class StateMachineCase:
    """Builds an instance in a given state and calls any function there with valid arguments."""

    def __init__(self, lib: Library, make, state: str):
        self.lib, self.make, self.target = lib, make, state
        self.is_plant = "sigma_ult" in lib.variables
        # A snapshot from another instance of the same FMU (an FMU state belongs to the FMU,
        # not to one instance) for the functions that take one.
        self.donor = make(lib, "donor")
        self.donor.initialize()
        drive(self.donor, 2)
        self.snapshot = self.donor.get_state()
        self.snapshot_bytes = self.donor.serialize(self.snapshot)

    def build(self) -> tuple[Instance, float]:
        inst = self.make(self.lib, f"in-{self.target}")
        t = 0.0
        if self.target != I:
            assert inst.setup() == fmi2OK
            assert inst.call("fmi2EnterInitializationMode") == fmi2OK
        if self.target in (DONE, FAILED, TERM, ERR):
            assert inst.call("fmi2ExitInitializationMode") == fmi2OK
            t = drive(inst, 1)
        if self.target == TERM:
            assert inst.call("fmi2Terminate") == fmi2OK
        if self.target == FAILED:  # only the plant can: beyond its range
            assert inst.set("F", BIG_FORCE) == fmi2OK
            h = 1e-7
            for _ in range(100):
                status = inst.step(t, h)
                if status == fmi2Discard:
                    break
                assert status in (fmi2OK, fmi2Warning)
                t += h
            assert status == fmi2Discard
            t = inst.last_successful_time()
        assert inst.state() == self.target
        return inst, t

    def invoke(self, inst: Instance, function: str, t: float) -> int:
        vr = lambda name: (fmi2ValueReference * 1)(inst.vr(name))  # noqa: E731
        has = self.lib.variables.__contains__
        if function == "fmi2SetDebugLogging":
            return inst.categories("logStatusError")
        if function == "fmi2SetupExperiment":
            return inst.setup()
        if function in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                        "fmi2Terminate", "fmi2Reset", "fmi2CancelStep"):
            return inst.call(function)
        if function == "fmi2GetReal":
            return inst.call(function, vr("m"), 1, (fmi2Real * 1)())
        if function == "fmi2GetInteger":
            return inst.call(function, vr("n_series"), 1, (fmi2Integer * 1)())
        if function == "fmi2GetBoolean":
            if has("sampled_data_compensation"):
                return inst.call(function, vr("sampled_data_compensation"), 1, (fmi2Boolean * 1)())
            return inst.call(function, None, 0, None)
        if function == "fmi2GetString":
            if has("profile"):
                return inst.call(function, vr("profile"), 1, (fmi2String * 1)())
            return inst.call(function, None, 0, None)
        if function == "fmi2SetReal":  # an input: settable in every state the table allows
            name = "F" if self.is_plant else "v"
            return inst.call(function, vr(name), 1, (fmi2Real * 1)(0.0))
        if function in ("fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"):
            return inst.call(function, None, 0, None)  # no fixed parameter is settable everywhere
        if function == "fmi2GetFMUstate":
            s = fmi2FMUstate()
            status = inst.call(function, ctypes.byref(s))
            if s.value:
                self.donor.free_state(s)
            return status
        if function == "fmi2SetFMUstate":
            return inst.call(function, self.snapshot)
        if function == "fmi2FreeFMUstate":
            return inst.call(function, ctypes.byref(fmi2FMUstate()))  # *FMUstate = NULL
        if function == "fmi2SerializedFMUstateSize":
            return inst.call(function, self.snapshot, ctypes.byref(ctypes.c_size_t()))
        if function == "fmi2SerializeFMUstate":
            n = len(self.snapshot_bytes)
            return inst.call(function, self.snapshot, ctypes.create_string_buffer(n), n)
        if function == "fmi2DeSerializeFMUstate":
            s = fmi2FMUstate()
            data = self.snapshot_bytes
            status = inst.call(function, ctypes.create_string_buffer(data, len(data)),
                               len(data), ctypes.byref(s))
            if s.value:
                self.donor.free_state(s)
            return status
        if function == "fmi2GetDirectionalDerivative":
            return inst.call(function, None, 0, None, 0, None, None)
        if function == "fmi2SetRealInputDerivatives":
            return inst.call(function, None, 0, None, None)
        if function == "fmi2GetRealOutputDerivatives":
            out = inst.lib.outputs[0]
            return inst.call(function, vr(out), 1, (fmi2Integer * 1)(1), (fmi2Real * 1)())
        if function == "fmi2DoStep":
            return inst.step(t, H)
        if function == "fmi2GetStatus":
            return inst.call(function, fmi2DoStepStatus, ctypes.byref(fmi2Status()))
        if function == "fmi2GetRealStatus":
            return inst.call(function, fmi2LastSuccessfulTime, ctypes.byref(fmi2Real()))
        if function == "fmi2GetIntegerStatus":
            return inst.call(function, fmi2DoStepStatus, ctypes.byref(fmi2Integer()))
        if function == "fmi2GetBooleanStatus":
            return inst.call(function, fmi2Terminated, ctypes.byref(fmi2Boolean()))
        if function == "fmi2GetStringStatus":
            return inst.call(function, fmi2PendingStatus, ctypes.byref(fmi2String()))
        raise KeyError(function)


STATE_CASES = [
    ("plant", s) for s in (I, INIT, DONE, FAILED, TERM)
] + [("controller", s) for s in (I, INIT, DONE, TERM)]
# The error state is never entered from outside: a step these models cannot take is refused
# (fmi2Error, nothing changed) or discarded (fmi2Discard, stepFailed).


@pytest.mark.parametrize("fmu, state", STATE_CASES, ids=[f"{f}-{s}" for f, s in STATE_CASES])
def test_every_function_is_accepted_exactly_where_the_standard_allows_it(request, make, fmu, state):
    lib = request.getfixturevalue(f"{fmu}_lib")
    case = StateMachineCase(lib, make, state)
    problems = []
    for function, legal_in in STANDARD.items():
        inst, t = case.build()
        n = inst.mark()
        status = case.invoke(inst, function, t)
        lines = [l.message for l in inst.lines(n)]
        refusal = f"{function}: not allowed in state {state}"
        state_refused = any(refusal in m for m in lines)
        if state in legal_in:
            if state_refused:
                problems.append(f"{function} refused in {state}, which the standard allows")
            elif function in UNSUPPORTED:
                if status != fmi2Error or not lines:
                    problems.append(f"{function} (unsupported) returned {status} with {lines}")
            elif status not in (fmi2OK, fmi2Warning):
                problems.append(f"{function} in {state} returned {status}: {lines}")
        else:
            if status != fmi2Error or not state_refused:
                problems.append(
                    f"{function} in {state}: status {status}, log {lines}; the standard forbids it"
                )
            elif inst.state() != state:
                problems.append(f"{function} refused in {state} but moved it to {inst.state()}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("fmu, state", STATE_CASES, ids=[f"{f}-{s}" for f, s in STATE_CASES])
def test_free_instance_is_accepted_in_every_state(request, make, fmu, state):
    lib = request.getfixturevalue(f"{fmu}_lib")
    inst, _ = StateMachineCase(lib, make, state).build()
    n = inst.mark()
    inst.free()
    assert not [l for l in inst.lines(n) if "not allowed" in l.message]


def test_unknown_log_category_is_refused_with_the_declared_ones(lib, make):
    inst = make(lib)
    n = inst.mark()
    message = refused(inst, inst.categories("logStatusError", "logEverything"), n,
                      "fmi2SetDebugLogging", "'logEverything'")
    declared = [c.name for c in lib.md.logCategories]
    assert len(declared) == 4 and all(c in message for c in declared), message
    assert inst.state() == "instantiated"
    # errors are still logged afterwards
    n = inst.mark()
    refused(inst, inst.step(0.0, H), n, "fmi2DoStep")


def test_platform_and_version(lib):
    assert lib.api.fmi2GetVersion() == b"2.0"
    assert lib.api.fmi2GetTypesPlatform() == b"default"


def test_null_component_and_null_arrays_are_refused_without_a_crash(lib, make):
    raw = lib.api._functions  # the bare C functions, without fmpy's status check
    assert raw["fmi2DoStep"](None, 0.0, H, fmi2True) == fmi2Error
    assert raw["fmi2EnterInitializationMode"](None) == fmi2Error
    assert raw["fmi2GetReal"](None, None, 0, None) == fmi2Error
    raw["fmi2FreeInstance"](None)  # must not crash
    # NULL arrays with n > 0 are refused with a line
    inst = make(lib)
    inst.initialize()
    for function in ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger",
                     "fmi2GetBoolean", "fmi2SetBoolean", "fmi2GetString", "fmi2SetString"):
        n = inst.mark()
        refused(inst, inst.call(function, None, 1, None), n, function, "NULL")
    n = inst.mark()
    refused(inst, inst.call("fmi2GetFMUstate", None), n, "fmi2GetFMUstate", "NULL")
    n = inst.mark()
    refused(inst, inst.call("fmi2SetFMUstate", None), n, "fmi2SetFMUstate", "NULL")
    assert inst.state() == "stepComplete"


# =============================================================================================
# 6. Beyond a stiffness model's range; stress beyond sigma_ult
# =============================================================================================

U_LIMIT = {1: 0.95, 2: 0.90, 3: 0.95}  # exact, rational fit (below its pole at 0.9201), linear


@pytest.mark.parametrize("model", [1, 2, 3], ids=["exact", "fit", "linear"])
def test_pushing_back_beyond_the_range_is_discarded_and_the_state_stays_finite(
    plant_lib, make, model
):
    """The compression side (x < 0), and a few good steps near the limit before it: fmi2Discard,
    lastSuccessfulTime inside the step, the state on the limit and finite, state stepFailed."""
    inst = make(plant_lib)
    inst.initialize({"stiffness_model": model})
    assert inst.categories("logStatusDiscard") == fmi2OK
    assert inst.set("F", -BIG_FORCE) == fmi2OK
    h, t = 1e-7, 0.0
    for k in range(200):
        status = inst.step(t, h)
        if status == fmi2Discard:
            break
        assert status in (fmi2OK, fmi2Warning), inst.log[-1:]
        t += h
    assert status == fmi2Discard and k >= 2
    reached = inst.last_successful_time()
    assert t < reached < t + h
    assert inst.state() == "stepFailed"
    lines = [l.message for l in inst.lines(status=fmi2Discard)]
    assert len(lines) == 1 and "discarded" in lines[0], lines
    out = dict(zip(plant_lib.outputs, inst.outputs()))
    assert all_finite(list(out.values())), out
    assert -U_LIMIT[model] <= out["u_beam"] < 0 and out["x"] < 0
    assert out["u_beam"] == pytest.approx(-U_LIMIT[model], rel=1e-6)
    # nothing steps over the failed step; terminate is allowed
    assert inst.step(reached, h) == fmi2Error
    assert inst.call("fmi2Terminate") == fmi2OK


def test_stress_warnings_come_once_per_excursion_on_both_sides(plant_lib, make):
    """Overdamped shuttle pushed out, released, pulled the other way, released, pushed again:
    three excursions beyond sigma_ult (two positive, one negative), three warnings, each with
    the sign of the stress, each on the step that crossed, which returned fmi2Warning."""
    inst = make(plant_lib)
    inst.initialize({"c": 2e-5, "sigma_ult": 2e8})
    assert inst.categories("logStatusWarning") == fmi2OK
    h, t = 1e-7, 0.0
    statuses, sigmas = [], []
    for force, n in ((116.61e-6, 400), (0.0, 400), (-116.61e-6, 400), (0.0, 400), (116.61e-6, 400)):
        assert inst.set("F", force) == fmi2OK
        for _ in range(n):
            statuses.append(inst.step(t, h))
            t += h
            sigmas.append(inst.value("sigma"))
    over = np.abs(np.array(sigmas)) >= 2e8
    starts = np.nonzero(over & ~np.concatenate(([False], over[:-1])))[0]
    assert len(starts) == 3 and over.sum() > 300
    every = [l.message for l in inst.lines(status=fmi2Warning)]
    warnings = [m for m in every if "sigma_ult" in m]
    assert len(warnings) == 3, warnings
    # doStep said Warning on each crossing step, and only on steps that logged one (the crank
    # also leaves its stroke on the negative side: x < X_c(theta0) - (r + l))
    warned = np.nonzero(np.array(statuses) == fmi2Warning)[0]
    assert set(starts.tolist()) <= set(warned.tolist())
    assert len(warned) == len(every), every
    signs = [float(re.search(r"sigma = (\S+) Pa", w).group(1)) > 0 for w in warnings]
    assert signs == [True, False, True], warnings
