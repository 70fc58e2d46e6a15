"""Reference co-simulation master for the FMUs of the product (FMI 2.0 Co-Simulation, fmpy's
``FMU2Slave``): the plant ``CompliantMechanism`` and the ``FeedbackLinearizingController``, and,
in a case with an ``actuator`` section, the ``ElectromagneticActuator`` between them (controller F
-> actuator F_cmd, controller V_cmd -> actuator V_cmd, plant v -> actuator v, actuator i ->
controller i, actuator F -> plant F; the contract's actuator rule).

The names it reads, the wiring, the experiment's rules and the summary figures are those of the
master contract, ``cosim/contract.json`` (read by ``cosim.contract``), which the native master
reads too. Coupling (the controller's F depends directly on its inputs x and v when they are
set at the same point, the plant's outputs do not depend on F):

    initialization mode:  plant x, v -> controller x, v;  controller F -> plant F
    each step k:          t_k = t0 + k h (steps are counted, never summed)
      order "standard"    (the default; FMI 2.0 section 4.2.1, as Ecos and fmpy's SSP runner do)
                          read the plant's and the controller's outputs at t_k, set controller
                          x, v and plant F from them, fmi2DoStep(t_k, h) on the plant, then on
                          the controller. The controller's F at t_k then comes from its own
                          prediction of x, v (see the README's closed loop in about twenty lines of fmpy).
      order "feedthrough" read plant outputs at t_k, set controller x, v (and x_ref_in, v_ref_in,
                          a_ref_in in the external-reference mode), read controller outputs,
                          set plant F, then the two fmi2DoStep calls.

Every output the contract names is recorded at every communication point t_0 .. t_N (N + 1 samples)
in SI units. A step that returns fmi2Discard or fmi2Error ends the run cleanly: the result keeps the
samples up to the last completed communication point, the status, the time reached and the
FMU's log lines.

Library use:  ``run_case(case, plant_fmu, controller_fmu, overrides=None, ...) -> Result``.
Command line: ``python -m cosim.master cases/case1.json --csv out.csv``.
"""

from __future__ import annotations

import argparse
import atexit
import copy
import ctypes
import itertools
import json
import math
import pathlib
import shutil
import sys
import tempfile
import time
import weakref
from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2LastSuccessfulTime,
    fmi2Real,
    fmi2ValueReference,
)
import fmpy

from . import contract
from .contract import CONTROLLER_OUTPUTS, PLANT_OUTPUTS, away_from_dead_centres  # noqa: F401 (re-exported)

ROOT = pathlib.Path(__file__).resolve().parent.parent
PLANT_FMU = ROOT / "dist" / "CompliantMechanism.fmu"
CONTROLLER_FMU = ROOT / "dist" / "FeedbackLinearizingController.fmu"
ACTUATOR_FMU = ROOT / "dist" / f"{contract.ACTUATOR_FMU}.fmu"

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

ReferenceFn = Callable[[float], "tuple[float, float, float]"]
Warn = Callable[[str], None]


class CaseError(ValueError):
    """A case, an override or a command-line value that does not fit the FMUs or the contract
    (an unknown name, a value of the wrong type, one an FMU refuses, a step that does not divide
    the experiment, a missing or malformed case file): the command line reports it as one line
    and exit status 2."""


def warn_on_stderr(text: str) -> None:
    """The master's default warning: one line on stderr."""
    print(f"warning: {text}", file=sys.stderr, flush=True)
Progress = Callable[[int, int, float], None]


# --------------------------------------------------------------------------------------------
# FMU handling
# --------------------------------------------------------------------------------------------

_UNPACKED: dict[tuple[str, int, int], str] = {}
_TEMP_DIRS: list[str] = []


def _cleanup() -> None:
    for d in _TEMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


def unpacked(fmu: str | pathlib.Path) -> str:
    """The directory the FMU is extracted to (once per process and FMU file version)."""
    path = pathlib.Path(fmu).resolve()
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _UNPACKED:
        d = tempfile.mkdtemp(prefix=f"cosim_{path.stem}_")
        _TEMP_DIRS.append(d)
        extract(str(path), d)
        _UNPACKED[key] = d
    return _UNPACKED[key]


@dataclass
class LogRecord:
    """One line an FMU sent to the logger callback."""

    instance: str
    status: int
    category: str
    message: str

    @property
    def label(self) -> str:
        return STATUS[self.status] if 0 <= self.status < len(STATUS) else str(self.status)

    def __str__(self) -> str:
        return f"[{self.instance}] {self.label} ({self.category}): {self.message}"


#: Where each instance's log lines go: (sink, echo) by the componentEnvironment its callbacks
#: carry, for as long as those callbacks live.
_SINKS: dict[int, tuple[list[LogRecord], bool]] = {}
_ENVIRONMENTS = itertools.count(1)


def _dispatch(env, instance, status, category, message):  # the C signature, formatted by the proxy
    entry = _SINKS.get(env or 0)
    if entry is None:
        return  # an instance whose callbacks are gone, or one this module did not make
    sink, echo = entry
    rec = LogRecord(
        instance=(instance or b"").decode("utf-8", "replace"),
        status=int(status),
        category=(category or b"").decode("utf-8", "replace"),
        message=(message or b"").decode("utf-8", "replace"),
    )
    sink.append(rec)
    if echo:
        print(rec, file=sys.stderr)


#: The one logger every instance's callbacks name, alive as long as the process. fmpy's native
#: proxy keeps the last logger it was given in one process-wide pointer and calls it for every
#: instance that logs; a logger per instance would leave that pointer on a freed one once its
#: run is over, and the next line any other instance logs would crash the process.
_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)


def make_callbacks(sink: list[LogRecord], echo: bool = False) -> fmi2CallbackFunctions:
    """fmi2CallbackFunctions whose logger appends every message to `sink` (and prints it when
    `echo`). fmpy's native proxy formats the variadic message before it reaches Python. Keep the
    returned structure as long as the instance: its lines reach `sink` while it lives."""
    env = next(_ENVIRONMENTS)
    _SINKS[env] = (sink, echo)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _LOGGER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    callbacks.componentEnvironment = ctypes.c_void_p(env)
    weakref.finalize(callbacks, _SINKS.pop, env, None)
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(callbacks))
    except Exception:  # pragma: no cover - the proxy ships with fmpy's wheels
        pass
    return callbacks


class Slave:
    """One instantiated Co-Simulation FMU, with variables addressed by name.

    ``set(name, value)`` resolves the name to its value reference and type in the model description
    and calls setReal / setInteger (Integer and Enumeration; an Enumeration also accepts an item
    name) / setBoolean / setString. ``reader(names)`` and ``writer(names)`` give fast accessors
    for the stepping loop on preallocated ctypes arrays."""

    def __init__(
        self,
        fmu: str | pathlib.Path,
        instance_name: str,
        log: list[LogRecord] | None = None,
        logging_on: bool = False,
        echo: bool = False,
    ):
        self.path = str(fmu)
        try:
            self.md = read_model_description(self.path)
        except Exception as e:  # noqa: BLE001 - not an FMU fmpy can read: say which file
            raise CaseError(f"cannot load {self.path}: {e}") from e
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.log = log if log is not None else []
        self.instance_name = instance_name
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unpacked(self.path),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.callbacks = make_callbacks(self.log, echo)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        self.freed = False
        if not logging_on:
            # Errors are always logged; a master also wants to hear of warnings and discards.
            declared = {c.name for c in self.md.logCategories}
            wanted = [c for c in contract.LOG_CATEGORIES if c in declared]
            if wanted:
                self.fmu.setDebugLogging(True, wanted)

    # -- variables ---------------------------------------------------------------------------
    def variable(self, name: str):
        try:
            return self.variables[name]
        except KeyError:
            raise CaseError(unknown_parameter(self.md, self.instance_name, name)) from None

    def _enum_value(self, var, value) -> int:
        if isinstance(value, str):
            items = var.declaredType.items if var.declaredType is not None else []
            for item in items:
                if item.name == value:
                    return int(item.value)
            names = ", ".join(f"{i.name}={i.value}" for i in items)
            raise ValueError(f"'{value}' is not an item of {var.name} ({names})")
        return int(value)

    def set(self, name: str, value) -> None:
        """Sets one variable by name, by its type in the model description."""
        var = self.variable(name)
        vr = [var.valueReference]
        if var.type == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif var.type == "Integer":
            if isinstance(value, bool) or int(value) != value:
                raise ValueError(f"{name} is an Integer, got {value!r}")
            self.fmu.setInteger(vr, [int(value)])
        elif var.type == "Enumeration":
            self.fmu.setInteger(vr, [self._enum_value(var, value)])
        elif var.type == "Boolean":
            if not isinstance(value, (bool, int)) or value not in (0, 1):
                raise ValueError(f"{name} is a Boolean, got {value!r}")
            self.fmu.setBoolean(vr, [bool(value)])
        elif var.type == "String":
            self.fmu.setString(vr, [str(value)])
        else:  # pragma: no cover - FMI 2.0 has no other types
            raise TypeError(f"{name}: unsupported type {var.type}")

    def set_all(self, values: Mapping[str, object]) -> None:
        for name, value in values.items():
            self.set(name, value)

    def get(self, name: str):
        """Reads one variable by name (Enumeration as int, Boolean as bool, String as str)."""
        var = self.variable(name)
        vr = [var.valueReference]
        if var.type == "Real":
            return self.fmu.getReal(vr)[0]
        if var.type in ("Integer", "Enumeration"):
            return self.fmu.getInteger(vr)[0]
        if var.type == "Boolean":
            return bool(self.fmu.getBoolean(vr)[0])
        return self.fmu.getString(vr)[0].decode("utf-8")

    def real_vrs(self, names: Iterable[str]):
        names = list(names)
        for n in names:
            if self.variable(n).type != "Real":
                raise TypeError(f"{n} is not a Real")
        return (fmi2ValueReference * len(names))(*[self.variables[n].valueReference for n in names])

    def reader(self, names: Iterable[str]) -> tuple[Callable[[], None], np.ndarray]:
        """A function that reads the Reals `names` into the returned numpy view (no allocation)."""
        vrs = self.real_vrs(names)
        n = len(vrs)
        buf = (fmi2Real * n)()
        get, comp = self.fmu.fmi2GetReal, self.fmu.component

        def read() -> None:
            get(comp, vrs, n, buf)

        return read, np.ctypeslib.as_array(buf)

    def writer(self, names: Iterable[str]) -> tuple[Callable[[], None], ctypes.Array]:
        """A function that writes the Reals `names` from the returned ctypes array."""
        vrs = self.real_vrs(names)
        n = len(vrs)
        buf = (fmi2Real * n)()
        set_, comp = self.fmu.fmi2SetReal, self.fmu.component

        def write() -> None:
            set_(comp, vrs, n, buf)

        return write, buf

    # -- life cycle --------------------------------------------------------------------------
    def do_step(self, t: float, h: float) -> int:
        """fmi2DoStep; returns the status (OK or Warning); raises FMICallException beyond."""
        return self.fmu.fmi2DoStep(self.fmu.component, t, h, 1)

    def last_successful_time(self) -> float | None:
        value = fmi2Real()
        try:
            self.fmu.fmi2GetRealStatus(self.fmu.component, fmi2LastSuccessfulTime, ctypes.byref(value))
        except FMICallException:
            return None
        return value.value

    def free(self) -> None:
        if not self.freed:
            self.freed = True
            self.fmu.freeInstance()

    def errors(self, min_status: int = 2) -> list[LogRecord]:
        return [r for r in self.log if r.status >= min_status]


# --------------------------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------------------------


def load_case(case: dict | str | pathlib.Path) -> dict:
    """A case as a dict: either given, or read from a JSON file (its `name` defaults to the stem).
    A file that cannot be read or is no JSON object raises CaseError naming it."""
    if isinstance(case, dict):
        out = copy.deepcopy(case)
        out.setdefault("name", "case")
        return out
    path = pathlib.Path(case)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise CaseError(f"cannot read the case file {path}: {getattr(e, 'strerror', None) or e}") from None
    try:
        out = json.loads(text)
    except json.JSONDecodeError as e:
        raise CaseError(f"{path}: not valid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
    if not isinstance(out, dict):
        raise CaseError(f"{path}: a case must be a JSON object")
    try:
        contract.check_case_keys(out)
        contract.declared_mismatch(out)
    except ValueError as e:
        raise CaseError(f"{path}: {e}") from None
    for role in contract.ALL_ROLES:
        if not isinstance(out.get(role, {}), dict):
            raise CaseError(f"{path}: case: '{role}' must be an object of name: value, got {json.dumps(out[role])}")
    out.setdefault("name", path.stem)
    return out


# --------------------------------------------------------------------------------------------
# Names and values for people
# --------------------------------------------------------------------------------------------


def settable(md) -> list[str]:
    """The parameters of a model description a case may set, sorted."""
    return sorted(v.name for v in md.modelVariables if v.causality == "parameter")


def unknown_parameter(md, role: str, name: str) -> str:
    """The one-line message for a name the FMU has not as a parameter: the nearest parameter
    names, then all of them (never its outputs)."""
    names = settable(md)
    var = next((v for v in md.modelVariables if v.name == name), None)
    if var is not None:
        what = {"output": "an output", "calculatedParameter": "a calculated parameter",
                "input": "an input"}.get(var.causality, "a local variable")
        return f"{role}.{name} is {what} of {md.modelName}, not a parameter; its parameters: {', '.join(names)}"
    return (f"{role}.{name}: {md.modelName} has no parameter '{name}'{contract.did_you_mean(name, names)}; "
            f"its parameters: {', '.join(names)}")


def _number(text: str) -> float | None:
    """The number a text reads as (as Rust's f64 parser takes it: no '_'), else None."""
    try:
        return None if "_" in text else float(text.strip())
    except ValueError:
        return None


def _value_text(value) -> str:
    return json.dumps(value, ensure_ascii=False) if not isinstance(value, str) else f"'{value}'"


def check_value(md, role: str, name: str, value, actuator: bool = False) -> None:
    """CaseError unless `value` fits the variable `name` of the model description by its type (as
    Slave.set will call it): the case's and the command line's values, before instantiation. The
    inputs the master sets (by the three-FMU wiring with `actuator`) are not the case's."""
    var = next((v for v in md.modelVariables if v.name == name), None)
    wired = {inp for source in contract.ALL_ROLES if source != role
             for _, inp in contract.wiring(source, role, actuator)}
    if var is None or var.causality not in ("parameter", "input") or name in wired:
        if var is not None and name in wired:
            raise CaseError(f"{role}.{name} is an input the master sets at every step from another FMU; "
                            f"its parameters: {', '.join(settable(md))}")
        raise CaseError(unknown_parameter(md, role, name))
    at = f"{role}.{name} = {_value_text(value)}"
    if var.type == "Real":
        if isinstance(value, str) and _number(value) is None:
            fixed = value.strip().replace(",", ".")
            hint = f" (did you mean {fixed}? the decimal point is '.')" if "," in value and _number(fixed) is not None \
                else ""
            raise CaseError(f"{at}: not a number; {name} is a Real{hint}")
        if not isinstance(value, (int, float, str)):
            raise CaseError(f"{at}: not a number; {name} is a Real")
    elif var.type == "Integer":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
            raise CaseError(f"{at}: {name} is an Integer, give a whole number")
    elif var.type == "Enumeration":
        items = var.declaredType.items if var.declaredType is not None else []
        listed = ", ".join(f"{i.name} ({i.value})" for i in items)
        if isinstance(value, str):
            if value not in [i.name for i in items]:
                hint = contract.did_you_mean(value, [i.name for i in items])
                raise CaseError(f"{at}: not an item of {name}{hint}; its items: {listed}")
        elif isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
            raise CaseError(f"{at}: {name} is an Enumeration, give one of its items: {listed}")
    elif var.type == "Boolean":
        if not (isinstance(value, bool) or (isinstance(value, (int, float)) and value in (0, 1))):
            raise CaseError(f"{at}: {name} is a Boolean, give true or false")


def merge(case: dict, overrides: Mapping | None) -> dict:
    """`case` with `overrides` applied: keys `plant` and `controller` (name -> value) update the
    FMU's parameters (`actuator` too, which adds the actuator to a case without one), `both`
    updates the controller and the model each name belongs to (contract.both_roles: the plant's
    mechanism parameters, the actuator's coil parameters), any other key replaces the case's own
    (e.g. `step_size`)."""
    out = copy.deepcopy(case)
    out.setdefault("plant", {})
    out.setdefault("controller", {})
    for key, value in (overrides or {}).items():
        if key in ("plant", "controller"):
            out[key].update(value)
        elif key == contract.ACTUATOR:
            out.setdefault(key, {}).update(value)
        elif key == "both":
            for name, v in value.items():
                for role in contract.both_roles(name):
                    out.setdefault(role, {})[name] = v
        else:
            out[key] = copy.deepcopy(value)
    return out


# --------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------


@dataclass
class Result:
    """Signals of one closed-loop run, sampled at the communication points t_0 .. t_n."""

    name: str
    case: dict
    time: np.ndarray
    plant: dict[str, np.ndarray]
    controller: dict[str, np.ndarray]
    step_size: float
    steps: int  # completed communication steps
    steps_planned: int
    status: str  # "OK" or the worst fmi2Status that ended the run ("Discard", "Error", ...)
    t_end: float  # time the FMUs reached (the last successful time after a failed step)
    message: str
    wall_time: float  # whole run_case, instantiation to free [s]
    loop_time: float  # the stepping loop [s]
    fmu_time: float  # inside FMI calls (including ctypes marshalling) during the loop [s]
    warnings: int  # steps that returned fmi2Warning
    log: list[LogRecord] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)  # column name -> unit (the FMUs' own)
    limits: dict[str, float] = field(default_factory=dict)  # the figures' limits read, ROLE.NAME -> value
    master_warnings: list[str] = field(default_factory=list)  # the master's own (mismatch, step size)
    substeps: int = 1  # plant steps per communication step
    derivative_order: int = 0  # the order of the force's derivatives passed (the controller's hold - 1)
    #: the plant's outputs at every sub-step point t_0 + j h/substeps (the communication points among them)
    sub_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sub_plant: dict[str, np.ndarray] = field(default_factory=dict)
    actuator: dict[str, np.ndarray] = field(default_factory=dict)  # empty without an actuator section

    @property
    def ok(self) -> bool:
        return self.status in ("OK", "Warning")

    @property
    def python_time(self) -> float:
        """Time in the loop spent in Python (bookkeeping, recording) rather than in the FMUs [s]."""
        return self.loop_time - self.fmu_time

    def columns(self) -> dict[str, np.ndarray]:
        """All signals under the names `time`, `plant.<name>`, `controller.<name>` (and
        `actuator.<name>` with an actuator)."""
        cols = {contract.TIME_COLUMN: self.time}
        cols.update({f"plant.{k}": v for k, v in self.plant.items()})
        cols.update({f"controller.{k}": v for k, v in self.controller.items()})
        cols.update({f"actuator.{k}": v for k, v in self.actuator.items()})
        return cols

    def header(self) -> list[str]:
        """CSV header cells: `name [unit]`, the unit as the FMU declares it."""
        return [f"{k} [{self.units.get(k, '')}]" for k in self.columns()]

    def to_csv(self, path: str | pathlib.Path) -> None:
        """Writes every signal, SI units, one row per communication point."""
        cols = self.columns()
        header = ",".join(self.header())
        data = np.column_stack(list(cols.values()))
        path = pathlib.Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.17g")

    def summary(self) -> str:
        extra = "".join([f", force derivatives to order {self.derivative_order}"] * bool(self.derivative_order)
                        + [f", {self.substeps} plant sub-steps each"] * (self.substeps > 1))
        return (
            f"{self.name}: {self.status} at t = {self.t_end:.6g} s after {self.steps}/{self.steps_planned} "
            f"steps of {self.step_size:g} s{extra}; wall {self.wall_time:.3f} s (loop {self.loop_time:.3f} s: "
            f"FMU calls {self.fmu_time:.3f} s, Python {self.python_time:.3f} s)"
            + (f"; {self.message}" if self.message else "")
        )

    def figures(self) -> dict[str, float]:
        """The contract's summary figures [SI] (name -> value)."""
        return contract.figures(self.columns())

    def figures_line(self) -> str:
        """The contract's summary figures as printed: 'peak |x| = 37.7206 um, ...'."""
        return contract.figures_line(self.figures(), self.limits)


# --------------------------------------------------------------------------------------------
# The master
# --------------------------------------------------------------------------------------------


def _step_size(given: float | None, slaves: Mapping[str, Slave]) -> float:
    """The step: the one given (argument or case), else the DefaultExperiment stepSize of the
    controller FMU, then of the plant (the contract's rule)."""
    if given is not None:
        return float(given)
    for role in ("controller", "plant"):
        de = slaves[role].md.defaultExperiment
        if de is not None and de.stepSize is not None:
            return float(de.stepSize)
    raise ValueError("no step size: give one (step_size) or use FMUs with a DefaultExperiment")


def _stop_time_variable(slaves: Mapping[str, Slave]) -> tuple[Slave, str]:
    """The FMU and variable the stop time comes from when the case gives none; a ValueError
    when that FMU lacks it."""
    role, name = contract.STOP_TIME_VARIABLE
    slave = slaves[role]
    if name not in slave.variables:
        raise ValueError(f"no stop time: the case gives none and the {role} FMU {slave.md.modelName} "
                         f"has no variable '{name}' to take it from (set stop_time)")
    return slave, name


def _value_text_of(slave: Slave, name: str, value) -> str:
    """A shared parameter's value as the warning names it: %g, an Enumeration's item too."""
    var = slave.variable(name)
    if var.type == "Enumeration":
        items = {int(i.value): i.name for i in (var.declaredType.items if var.declaredType is not None else [])}
        return f"{int(value)} ({items[int(value)]})" if int(value) in items else str(int(value))
    if var.type in ("Integer", "Boolean"):
        return str(int(value))
    return f"{value:g}"


def _master_warnings(slaves: Mapping[str, Slave], declared: Iterable[str], h: float, t0: float,
                     stop: float, derivative_order: int = 0) -> list[str]:
    """The master's warnings after initialization (the contract's mismatch and step-size rules):
    the shared mechanism parameters that differ between the FMUs and are not declared (and, with
    the actuator and the controller's coil design, the coil parameters that differ between the
    two), and a step too large for the controller's law (not applied when the force's derivatives
    are passed: the guidance was measured for a held force)."""
    controller = slaves["controller"]
    out = []
    design_role, design = contract.ACTUATOR_DESIGN
    compared = [("plant", contract.SHARED_PARAMETERS)]
    if contract.ACTUATOR in slaves and design in slaves[design_role].variables \
            and int(slaves[design_role].get(design)) == contract.ACTUATOR_DESIGN_VALUE:
        compared.append((contract.ACTUATOR, contract.ACTUATOR_SHARED_PARAMETERS))
    for model, names in compared:
        other = slaves[model]
        differences = []
        for name in names:
            if name in declared or name not in other.variables or name not in controller.variables:
                continue
            a, b = other.get(name), controller.get(name)
            if contract.differs(float(a), float(b)):
                differences.append((name, _value_text_of(other, name, a), _value_text_of(controller, name, b)))
        if differences:
            out.append(contract.mismatch_warning(differences, model))
    gains = []
    for signal in contract.GAINS + (contract.LAW_PARAMETER,):
        role, name = contract.split(signal)
        gains.append(slaves[role].get(name) if name in slaves[role].variables else None)
    if None not in gains and derivative_order == 0:
        kp, kd, ki, law = gains
        text = contract.step_size_warning("true" if law else "false", h, contract.omega_c(kp, kd, ki), t0, stop)
        if text is not None:
            out.append(text)
    return out


def run_case(
    case: dict | str | pathlib.Path,
    plant_fmu: str | pathlib.Path = PLANT_FMU,
    controller_fmu: str | pathlib.Path = CONTROLLER_FMU,
    overrides: Mapping | None = None,
    step_size: float | None = None,
    stop_time: float | None = None,
    progress: Progress | None = None,
    reference_fn: ReferenceFn | None = None,
    echo_log: bool = False,
    order: str | None = None,
    warn: Warn | None = warn_on_stderr,
    substeps: int | None = None,
    actuator_fmu: str | pathlib.Path = ACTUATOR_FMU,
) -> Result:
    """Runs the closed loop of one case and returns every signal.

    case: dict or JSON path with `plant`, `controller` (variable name -> value), `step_size`,
        `stop_time`, optionally `start_time` (default 0), `tolerance` (for the plant's integrator,
        passed to fmi2SetupExperiment; default: the FMU's own) and `name`.
    overrides: applied on top of the case (see `merge`).
    step_size, stop_time: override the case's. Without a step size the FMUs' DefaultExperiment
        gives it; without a stop time it is start_time + the controller's `profile_duration`,
        read after fmi2EnterInitializationMode (a ValueError if the FMU has none). Unless the case
        sets the controller's T_s, it is set to the step size (the step its compensation assumes
        before the first fmi2DoStep). All of this is the contract's (`cosim/contract.json`).
    progress(k, n, t): called about every 1 % of the steps and at the end.
    reference_fn(t) -> (x_ref, v_ref, a_ref): the external reference, set as x_ref_in, v_ref_in,
        a_ref_in at every communication point (use it with the controller's `reference` = 2).
    order: "standard" (FMI 2.0 section 4.2.1: outputs read, then inputs set, then fmi2DoStep) or
        "feedthrough" (x, v set on the controller and F read at the same point); default: the
        case's `order`, else the contract's default; see the contract's rules.
    substeps: the plant's steps per communication step (default: the case's `substeps`, else 1);
        with the controller's `hold` above zero_order the force's derivatives are passed and
        re-expanded at each sub-step (the contract's input_derivatives); the plant's outputs at
        every sub-step are in the result's sub_time, sub_plant.
    actuator_fmu: the actuator FMU a case with an `actuator` section (its parameters, name ->
        value) runs between the controller and the plant (the contract's actuator wiring); in
        the standard order its force reaches the plant with its derivatives when the plant takes
        them (those at t_k, continued over the step).
    warn(text): called with each of the master's own warnings (the controller's model differs
        from the plant's, the step is too large for the controller's law; see the contract's
        mismatch and step_size_guidance), which the result also keeps (`master_warnings`) and
        which make its status at least Warning; default: one line on stderr; None: silent.

    A case, override or value that does not fit the FMUs or the contract raises CaseError (a
    ValueError), as does a parameter an FMU refuses (when set or in initialization), with the
    FMU's own log line.
    """
    t_wall = time.perf_counter()
    spec = merge(load_case(case), overrides)
    if order is None:
        order = spec.get("order", contract.DEFAULT_ORDER)
    if order not in contract.ORDERS:
        raise CaseError(f"order '{order}' is none of {', '.join(contract.ORDERS)}")
    with_actuator = contract.ACTUATOR_CASE_KEY in spec
    roles = contract.ALL_ROLES if with_actuator else contract.ROLES
    for role in roles:
        if not isinstance(spec.get(role), dict):
            raise CaseError(f"case: '{role}' must be an object of name: value, got {json.dumps(spec.get(role))}")
    try:
        contract.check_case_keys(spec)
        declared = contract.declared_mismatch(spec)
    except ValueError as e:
        raise CaseError(str(e)) from None
    t0 = float(spec.get("start_time", contract.DEFAULT_START_TIME))
    if stop_time is None and spec.get("stop_time") is not None:
        stop_time = spec["stop_time"]
    stop = float(stop_time) if stop_time is not None else None
    h_given = step_size if step_size is not None else spec.get("step_size")
    h = float(h_given) if h_given is not None else math.nan
    # With both given, a case that is not a whole number of steps is refused before instantiation.
    try:
        n = contract.steps(t0, stop, h) if stop is not None and h_given is not None else None
    except ValueError as e:
        raise CaseError(str(e)) from None
    tolerance = spec.get("tolerance")
    try:
        n_sub = contract.substeps(substeps if substeps is not None else spec.get("substeps"))
    except ValueError as e:
        raise CaseError(str(e)) from None
    d_order = 0  # the order of the derivatives passed, known after initialization
    sub_rows: list = []

    log: list[LogRecord] = []
    plant = controller = actuator = None
    n_p, n_c, n_a = len(PLANT_OUTPUTS), len(CONTROLLER_OUTPUTS), len(contract.ACTUATOR_OUTPUTS)
    rec_p = np.full((0, n_p), np.nan)
    rec_c = np.full((0, n_c), np.nan)
    rec_a = np.full((0, n_a), np.nan)
    status, message, t_end, done, warnings = "OK", "", t0, 0, 0
    fmu_time = 0.0
    loop_time = 0.0
    perf = time.perf_counter
    recorded = 0  # valid rows of rec_p / rec_c
    stepping = None  # the slave whose fmi2DoStep is running
    limits: dict[str, float] = {}
    master_warnings: list[str] = []
    phase = "instantiation"
    try:
        plant = Slave(plant_fmu, "plant", log, echo=echo_log)
        controller = Slave(controller_fmu, "controller", log, echo=echo_log)
        slaves = {"plant": plant, "controller": controller}
        if with_actuator:
            actuator = Slave(actuator_fmu, contract.ACTUATOR, log, echo=echo_log)
            slaves[contract.ACTUATOR] = actuator
        for role, slave in slaves.items():
            for name, value in spec[role].items():
                check_value(slave.md, role, name, value, with_actuator)
        h = _step_size(h_given, slaves)
        if n is None and stop is not None:
            try:
                n = contract.steps(t0, stop, h)
            except ValueError as e:
                raise CaseError(str(e)) from None
        duration_from = _stop_time_variable(slaves) if stop is None else None
        units = {contract.TIME_COLUMN: contract.TIME_UNIT}
        for role, slave in slaves.items():
            units.update({f"{role}.{name}": slave.variable(name).unit or "" for name in contract.OUTPUTS[role]})
        for f in contract.FIGURES:
            if f.minus is not None and units[f.signal] != units[f.minus]:
                raise CaseError(f"contract: figure {f.name} subtracts {f.minus} [{units[f.minus]}] from {f.signal} "
                                f"[{units[f.signal]}]: the FMUs give them different units")
        t_loop = perf()
        try:
            phase = "initialization"
            for role, slave in slaves.items():
                stepping = slave
                slave.set_all(spec[role])
                slave.fmu.setupExperiment(tolerance=tolerance, startTime=t0, stopTime=stop)
            stepping = None
            role, name = contract.STEP_SIZE_PARAMETER
            if name in slaves[role].variables and name not in spec[role]:
                # The step the controller's held-force compensation assumes before its first
                # fmi2DoStep (later it uses the last step's size): this master's step.
                slaves[role].set(name, h)
            for slave in slaves.values():
                slave.fmu.enterInitializationMode()
            if duration_from is not None:
                slave, name = duration_from
                duration = slave.get(name)
                if not (math.isfinite(duration) and duration > 0):
                    raise CaseError(f"no stop time: the case gives none and the {name} of "
                                    f"{slave.md.modelName} is {duration} s")
                stop = t0 + duration
                try:
                    n = contract.steps(t0, stop, h)
                except ValueError as e:
                    raise CaseError(str(e)) from None
            rec_p = np.full((n + 1, n_p), np.nan)
            rec_c = np.full((n + 1, n_c), np.nan)
            rec_a = np.full((n + 1, n_a), np.nan)

            read_p, out_p = plant.reader(PLANT_OUTPUTS)
            read_c, out_c = controller.reader(CONTROLLER_OUTPUTS)
            to_c = contract.wiring("plant", "controller", with_actuator)
            # the actuator's coil current to the controller (its coil mode), after the plant's
            a_to_c = contract.wiring(contract.ACTUATOR, "controller", True) if with_actuator else []
            write_cx, in_cx = controller.writer([inp for _, inp in to_c + a_to_c])
            from_p = list(enumerate(PLANT_OUTPUTS.index(out) for out, _ in to_c))
            c_from_a = [(len(to_c) + j, contract.ACTUATOR_OUTPUTS.index(out)) for j, (out, _) in enumerate(a_to_c)]
            if with_actuator:
                # controller F -> actuator F_cmd, plant v -> actuator v, actuator F -> plant F
                read_a, out_a = actuator.reader(contract.ACTUATOR_OUTPUTS)
                c_to_a = contract.wiring("controller", contract.ACTUATOR, True)
                p_to_a = contract.wiring("plant", contract.ACTUATOR, True)
                to_p = contract.wiring(contract.ACTUATOR, "plant", True)
                write_a, in_a = actuator.writer([inp for _, inp in c_to_a + p_to_a])
                a_from_c = [(j, CONTROLLER_OUTPUTS.index(out)) for j, (out, _) in enumerate(c_to_a)]
                a_from_p = [(len(c_to_a) + j, PLANT_OUTPUTS.index(out)) for j, (out, _) in enumerate(p_to_a)]
                write_pf, in_pf = plant.writer([inp for _, inp in to_p])
                from_c = list(enumerate(contract.ACTUATOR_OUTPUTS.index(out) for out, _ in to_p))
            else:
                to_p = contract.wiring("controller", "plant")
                write_pf, in_pf = plant.writer([inp for _, inp in to_p])
                from_c = list(enumerate(CONTROLLER_OUTPUTS.index(out) for out, _ in to_p))
            # Derivative passing (set up once d_order is known): the wired outputs' and inputs'
            # value references, each repeated per order, and the polynomial held over a step.
            d_out_vrs: list[int] = []
            d_in_vrs: list[int] = []
            d_orders: list[int] = []
            held: list[tuple[float, list[float]]] = []
            master_warnings_pre: list[str] = []
            write_ref = in_ref = None
            if reference_fn is not None:
                write_ref, in_ref = controller.writer(("x_ref_in", "v_ref_in", "a_ref_in"))

            def exchange_in(k: int, t: float, feedthrough: bool) -> float:
                """The exchange at t, recorded as sample k; returns the time spent in FMI calls.
                feedthrough: set the controller's x, v (and the external reference) before its
                outputs are read (initialization mode, the feedthrough order); else FMI 2.0's
                order: both FMUs' outputs first, then the inputs wired from them."""
                a = perf()
                read_p()
                for j, i in from_p:
                    in_cx[j] = out_p[i]
                if c_from_a:
                    read_a()  # its F and i depend on no input: read before the controller's
                    for j, i in c_from_a:
                        in_cx[j] = out_a[i]
                if feedthrough:
                    write_cx()
                b = perf()
                if write_ref is not None:
                    in_ref[0], in_ref[1], in_ref[2] = reference_fn(t)
                c = perf()
                if write_ref is not None and feedthrough:
                    write_ref()
                read_c()
                if d_order and not with_actuator:
                    # every output is read before any input is set (FMI 2.0 section 4.2.1)
                    derivs = controller.fmu.getRealOutputDerivatives(d_out_vrs, d_orders)
                if with_actuator:
                    for j, i in a_from_c:
                        in_a[j] = out_c[i]
                    for j, i in a_from_p:
                        in_a[j] = out_p[i]
                    if feedthrough:
                        write_a()  # its V and P depend on its inputs: set before they are read
                    read_a()
                    if d_order:
                        # the actuator's force derivatives at the inputs of the step that ended
                        # here (read before any input is set: the standard order only)
                        derivs = actuator.fmu.getRealOutputDerivatives(d_out_vrs, d_orders)
                    if not feedthrough:
                        write_a()
                    for j, i in from_c:
                        in_pf[j] = out_a[i]
                    rec_a[k] = out_a
                else:
                    for j, i in from_c:
                        in_pf[j] = out_c[i]
                if not feedthrough:
                    write_cx()
                    if write_ref is not None:
                        write_ref()
                write_pf()
                if d_order:
                    plant.fmu.setRealInputDerivatives(d_in_vrs, d_orders, derivs)
                    held[:] = [(in_pf[j], list(derivs[j * d_order:(j + 1) * d_order]))
                               for j in range(len(in_pf))]
                d = perf()
                rec_p[k] = out_p
                rec_c[k] = out_c
                return (b - a) + (d - c)

            def feedthrough(k: int, t: float) -> float:
                return exchange_in(k, t, True)

            def standard(k: int, t: float) -> float:
                return exchange_in(k, t, False)

            exchange = standard if order == "standard" else feedthrough
            # Initialization mode (where a get may follow a set): the plant's x, v (from x0, v0)
            # go to the controller, its F back.
            feedthrough(0, t0)
            for slave in slaves.values():
                slave.fmu.exitInitializationMode()
            for f in contract.FIGURES:
                if f.limit_variable is not None:
                    role, name = contract.split(f.limit_variable)
                    if name in slaves[role].variables and slaves[role].variable(name).type == "Real":
                        limits[f.limit_variable] = slaves[role].get(name)
            # The order of the force's derivatives: the controller's hold - 1, passed when the
            # plant takes input derivatives (the contract's input_derivatives).
            hold_role, hold_name = contract.HOLD_PARAMETER
            hold_slave = slaves[hold_role]
            takes = bool(getattr(plant.md.coSimulation, contract.INTERPOLATION_FLAG, False))
            if hold_name in hold_slave.variables:
                wanted = int(hold_slave.get(hold_name)) - 1
                gives = int(controller.md.coSimulation.maxOutputDerivativeOrder or 0)
                if wanted > 0 and with_actuator:
                    master_warnings_pre.append(
                        f"the controller's {hold_name} asks for the force's derivatives to order {wanted}, but "
                        f"the force reaches the plant through the actuator: the plant gets the actuator's "
                        f"force (with the actuator's own derivatives when it takes them), not the controller's")
                elif wanted > 0 and not (takes and gives >= wanted):
                    why = "the plant takes none" if not takes else f"the controller gives them to order {gives}"
                    master_warnings_pre.append(
                        f"the controller's {hold_name} asks for the force's derivatives to order {wanted}, but "
                        f"{why}: the force is held over each step")
                elif wanted > 0:
                    d_order = wanted
            guidance_order = d_order  # the controller's hold, for the step-size guidance
            voltage_drive = with_actuator and "drive" in actuator.variables and int(actuator.get("drive")) == 2
            if with_actuator and takes and (order == "standard" or voltage_drive):
                # the actuator's force reaches the plant with its derivatives at t_k (the contract's
                # actuator rule: in the standard order those of the step that ended there, continued
                # over the next; in the feedthrough order with the voltage drive those of the
                # voltage just set, the Taylor polynomial of the coil's current over the step)
                d_order = min(2, int(actuator.md.coSimulation.maxOutputDerivativeOrder or 0))
            master_warnings = master_warnings_pre + _master_warnings(slaves, declared, h, t0, stop, guidance_order)
            source = actuator if with_actuator else controller
            for out, inp in to_p:
                for o in range(1, d_order + 1):
                    d_out_vrs.append(source.variable(out).valueReference)
                    d_in_vrs.append(plant.variable(inp).valueReference)
                    d_orders.append(o)
            for text in master_warnings:
                if warn is not None:
                    warn(text)

            phase = "stepping"
            every = max(1, n // 100)
            step_p, step_c = plant.do_step, controller.do_step
            step_a = actuator.do_step if actuator is not None else None
            if n_sub > 1:
                read_sub, out_sub = plant.reader(PLANT_OUTPUTS)
                read_sub()
                sub_rows.append(out_sub.copy())

            def plant_substeps(t: float) -> int:
                """The plant over [t, t + h] in n_sub steps, the force re-expanded at each."""
                worst = 0
                for j in range(n_sub):
                    tj = t + j * h / n_sub
                    t_next = t + h if j == n_sub - 1 else t + (j + 1) * h / n_sub
                    if j > 0:
                        tau = tj - t
                        values, derivatives = [], []
                        for value, ds in held:
                            v, dv = contract.taylor_at(value, ds, tau)
                            values.append(v)
                            derivatives.extend(dv)
                        for jj, v in enumerate(values):
                            in_pf[jj] = v
                        write_pf()
                        if d_order:
                            plant.fmu.setRealInputDerivatives(d_in_vrs, d_orders, derivatives)
                    worst = max(worst, step_p(tj, t_next - tj))
                    read_sub()
                    sub_rows.append(out_sub.copy())
                return worst

            t_loop = perf()
            for k in range(n):
                t = t0 + k * h
                fmu_time += exchange(k, t)
                recorded = k + 1
                if n_sub > 1 and not d_order:
                    held[:] = [(in_pf[j], []) for j in range(len(in_pf))]
                a = perf()
                stepping = plant
                s1 = step_p(t, h) if n_sub == 1 else plant_substeps(t)
                stepping = controller
                s2 = step_c(t, h)
                if step_a is not None:
                    stepping = actuator
                    s2 |= step_a(t, h)
                fmu_time += perf() - a
                if s1 or s2:
                    warnings += 1
                done = k + 1
                if progress is not None and done % every == 0:
                    progress(done, n, t + h)
            t_end = t0 + n * h
            fmu_time += exchange(n, t_end)
            recorded = n + 1
            for slave in slaves.values():
                slave.fmu.terminate()
        except FMICallException as e:
            status = STATUS[e.status] if 0 <= e.status < len(STATUS) else str(e.status)
            if phase == "initialization":
                # The FMU refused the case's parameters: the case's mistake, told in its words.
                failed = [r for r in log if r.status >= 2]
                who = failed[-1].instance if failed else (stepping.instance_name if stepping else None)
                lines = [r.message for r in failed if r.instance == who]
                whom = f"the {who} FMU" if who else "an FMU"
                raise CaseError(f"{whom} refused the case in initialization: "
                                + (" | ".join(lines[-3:]) if lines else f"{e.function} returned {status}")) from None
            t_k = t0 + done * h
            reached = None
            who = ""
            if e.function == "fmi2DoStep":
                reached = stepping.last_successful_time()
                who = f" of the {stepping.instance_name}"
            t_end = reached if reached is not None else t_k
            lines = [str(r) for r in log if r.status >= 2]
            message = f"{e.function}{who} failed during {phase}"
            if phase == "stepping":
                message += f" in step {done} (from t_k = {t_k:.6g} s)"
            message += f" with {status}"
            if lines:
                message += ": " + " | ".join(lines[-3:])
        loop_time = perf() - t_loop
    finally:
        for s in (actuator, controller, plant):
            if s is not None:
                s.free()

    # Keep the recorded samples: t_0 .. t_done (and t_n when the run completed).
    m = recorded
    if status == "OK" and (warnings or master_warnings):
        status = "Warning"
    message = "; ".join([message] * bool(message) + master_warnings)
    times = t0 + np.arange(m) * h
    result = Result(
        name=str(spec.get("name", "case")),
        case=spec,
        time=times,
        plant={name: rec_p[:m, i].copy() for i, name in enumerate(PLANT_OUTPUTS)},
        controller={name: rec_c[:m, i].copy() for i, name in enumerate(CONTROLLER_OUTPUTS)},
        step_size=h,
        steps=done,
        steps_planned=n or 0,
        status=status,
        t_end=t_end,
        message=message,
        wall_time=time.perf_counter() - t_wall,
        loop_time=loop_time,
        fmu_time=fmu_time,
        warnings=warnings,
        log=log,
        units=units,
        limits=limits,
        master_warnings=master_warnings,
        substeps=n_sub,
        derivative_order=d_order,
        actuator={name: rec_a[:m, i].copy() for i, name in enumerate(contract.ACTUATOR_OUTPUTS)}
        if with_actuator else {},
    )
    if sub_rows:
        sub = np.array(sub_rows)
        result.sub_time = t0 + np.arange(len(sub)) * (h / n_sub)
        result.sub_time[::n_sub] = times[: (len(sub) - 1) // n_sub + 1]
        result.sub_plant = {name: sub[:, i].copy() for i, name in enumerate(PLANT_OUTPUTS)}
    if progress is not None and result.ok:
        progress(n, n, t_end)
    return result


# --------------------------------------------------------------------------------------------
# Static load-deflection, from the plant FMU
# --------------------------------------------------------------------------------------------


@dataclass
class StaticCurve:
    """The suspension's static load-deflection law as the plant FMU evaluates it: F_spring, u_beam
    and sigma are outputs valid in initialization mode that follow the parameter x0, so sweeping x0
    there reads k_NF(X) exactly (no dynamics, no settling)."""

    stiffness_model: int
    X: np.ndarray  # shuttle displacement [m]
    F: np.ndarray  # suspension restoring force k_NF(X) [N]
    u: np.ndarray  # normalized deflection of one cantilever δy/L [1]
    sigma: np.ndarray  # clamp bending stress [Pa]
    E: float
    I: float
    L: float
    n_series: int
    n_parallel: int

    @property
    def P(self) -> np.ndarray:
        """Tip load of one cantilever [N] (the force is shared by n_parallel chains)."""
        return self.F / self.n_parallel

    @property
    def p(self) -> np.ndarray:
        """Normalized load of one cantilever P L² / (E I) [1]."""
        return self.P * self.L**2 / (self.E * self.I)

    @property
    def delta_y(self) -> np.ndarray:
        """Tip deflection of one cantilever [m]."""
        return self.u * self.L


def static_curve(
    plant_fmu: str | pathlib.Path,
    X: Iterable[float],
    stiffness_model: int | str = 1,
    parameters: Mapping[str, object] | None = None,
) -> StaticCurve:
    """Reads k_NF(X), u_beam(X), sigma(X) from the plant FMU in initialization mode by setting x0
    to each X [m]. `parameters` are further plant parameters (e.g. a case's). Raises
    FMICallException (with the FMU's log in the message) for an X the model refuses."""
    log: list[LogRecord] = []
    plant = Slave(plant_fmu, "plant_static", log)
    X = np.asarray(list(X), dtype=float)
    out = np.empty((len(X), 3))
    try:
        plant.set_all(dict(parameters or {}))
        plant.set("stiffness_model", stiffness_model)
        plant.fmu.setupExperiment(startTime=0.0)
        plant.fmu.enterInitializationMode()
        read, buf = plant.reader(("F_spring", "u_beam", "sigma"))
        write, x0 = plant.writer(("x0",))
        for i, x in enumerate(X):
            x0[0] = x
            try:
                write()
                read()
            except FMICallException as e:
                lines = " | ".join(str(r) for r in log if r.status >= 2)
                raise FMICallException(e.function, e.status) from RuntimeError(lines)
            out[i] = buf
        consts = {n: plant.get(n) for n in ("E", "I", "L", "n_series", "n_parallel")}
        model = plant.get("stiffness_model")
    finally:
        plant.free()
    return StaticCurve(
        stiffness_model=int(model), X=X, F=out[:, 0], u=out[:, 1], sigma=out[:, 2],
        E=consts["E"], I=consts["I"], L=consts["L"],
        n_series=int(consts["n_series"]), n_parallel=int(consts["n_parallel"]),
    )


# --------------------------------------------------------------------------------------------
# Figures of merit
# --------------------------------------------------------------------------------------------


def crank_error(result: Result) -> np.ndarray:
    """The crank error [rad] at every sample, theta_ref - plant.theta: the plant's crank against
    the reference (the contract's figure `max_e_theta` is its max |.|). The controller's own
    output `e_theta` is its estimate, from its model of the mechanism."""
    return contract.figure("max_e_theta").samples(result.columns())


def max_abs_e_theta_deg(result: Result, margin_deg: float | None = None, t_from: float | None = None,
                        estimate: bool = False) -> float:
    """max |theta_ref - plant.theta| [deg] over the samples whose reference is ≥ margin (default:
    the contract's) from a dead centre: the contract's figure `max_e_theta`, optionally from
    `t_from` on; with `estimate` the controller's own e_theta (`max_e_theta_controller`)."""
    cols = result.columns()
    mask = away_from_dead_centres(cols[contract.DEAD_CENTRE_SIGNAL], margin_deg)
    if t_from is not None:
        mask &= result.time >= t_from
    e = contract.figure("max_e_theta_controller" if estimate else "max_e_theta").samples(cols)
    return float(np.degrees(np.max(np.abs(e[mask])))) if mask.any() else float("nan")


def dwell_ends(time_: np.ndarray, theta_ref: np.ndarray, min_duration: float | None = None) -> list[tuple[int, float, float]]:
    """The contract's dwells of `theta_ref` (see `cosim.contract.dwell_ends`): (index of the run's
    last sample, its time [s], the dwell angle [rad])."""
    return contract.dwell_ends(time_, theta_ref, min_duration)


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


def _parse_assignment(text: str) -> tuple[str, str, object]:
    """'plant.c=2e-7' -> ('plant', 'c', 2e-7); values are JSON, else kept as text."""
    target, eq, value = text.partition("=")
    fmu, dot, name = target.partition(".")
    if not eq or not dot or not name or fmu not in ("plant", "controller", "both", contract.ACTUATOR):
        raise argparse.ArgumentTypeError(
            f"expected plant.NAME=VALUE, controller.NAME=VALUE, both.NAME=VALUE or actuator.NAME=VALUE, got '{text}'")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    return fmu, name, parsed


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line on stderr and exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see --help)\n")


def report(prog: str, e: BaseException, debug: bool) -> int:
    """One line on stderr for an error that ends a command (the traceback too with --debug);
    exit status 2."""
    if debug:
        import traceback

        traceback.print_exception(e)
    if isinstance(e, (CaseError, ValueError, KeyError, TypeError, OSError)):
        text = e.args[0] if e.args and isinstance(e.args[0], str) else str(e)
    else:
        text = f"{type(e).__name__}: {e} (--debug shows where)"
    print(f"{prog}: {' '.join(str(text).split())}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(
        prog="python -m cosim.master", description=__doc__.split("\n\n")[0],
        epilog="The summary's crank error is the plant's, max |theta_ref - plant.theta|, then the controller's "
               "estimate (its e_theta). A warning (one line on stderr, status Warning) says when the FMUs' mechanism "
               "parameters, or the actuator's and the controller's coil parameters, differ (set both with both.NAME; "
               "a case lists deliberate differences under \"mismatch\") "
               "or when the step is too large for the controller's law (docs/step_size.md). Exit status: 0 run "
               "completed, 1 a call returned fmi2Discard/fmi2Error, 2 bad usage or input (one line on stderr; "
               "--debug adds the traceback).")
    ap.add_argument("case", help="case JSON file (e.g. cases/case1.json)")
    ap.add_argument("--csv", help="write every signal to this CSV file")
    ap.add_argument("--plant", default=str(PLANT_FMU), help="plant FMU (default: dist/CompliantMechanism.fmu)")
    ap.add_argument("--controller", default=str(CONTROLLER_FMU), help="controller FMU")
    ap.add_argument("--actuator", default=str(ACTUATOR_FMU),
                    help="actuator FMU, run between controller and plant in a case with an \"actuator\" section "
                         "(default: dist/ElectromagneticActuator.fmu)")
    ap.add_argument("--step-size", type=float, help="communication step [s] (default: the case's, else the FMUs')")
    ap.add_argument("--stop-time", type=float,
                    help="stop time [s] (default: the case's, else the controller FMU's profile_duration)")
    ap.add_argument("--set", action="append", default=[], type=_parse_assignment, metavar="FMU.NAME=VALUE",
                    help="override a parameter, e.g. --set controller.Ki=0 (repeatable); both.NAME sets it "
                         "on the controller and on the model it models (the plant's mechanism parameters, the "
                         "actuator's coil parameters R_coil, L_coil, K_f, V_max, command_delay); actuator.NAME "
                         "adds the actuator")
    ap.add_argument("--order", choices=contract.ORDERS, default=None,
                    help="exchange at a communication point: standard (FMI 2.0: step, read outputs, set "
                         "inputs; the default) or feedthrough (set x, v, then read F at the same point)")
    ap.add_argument("--substeps", type=int, default=None, metavar="N",
                    help="the plant takes N steps per communication step, the force re-expanded at each "
                         "(with the controller's hold above zero_order, its derivatives passed; default: "
                         "the case's substeps, else 1)")
    ap.add_argument("--log", action="store_true", help="echo the FMUs' log lines")
    ap.add_argument("--debug", action="store_true", help="show the traceback of an error")
    args = ap.parse_args(argv)

    overrides: dict = {}
    for fmu, name, value in args.set:
        overrides.setdefault(fmu, {})[name] = value

    last = [0]

    def progress(k: int, n: int, t: float) -> None:
        pct = 100 * k // n
        if pct // 10 > last[0]:
            last[0] = pct // 10
            print(f"  {pct:3d} %  t = {t * 1e6:8.2f} us", file=sys.stderr, flush=True)

    for flag in ("plant", "controller"):
        if not pathlib.Path(getattr(args, flag)).is_file():
            print(f"{ap.prog}: --{flag}: no FMU at {getattr(args, flag)} (build it with ./build_fmu.sh)",
                  file=sys.stderr)
            return 2
    try:
        r = run_case(args.case, args.plant, args.controller, overrides=overrides or None,
                     step_size=args.step_size, stop_time=args.stop_time, progress=progress, echo_log=args.log,
                     order=args.order, substeps=args.substeps, actuator_fmu=args.actuator)
        print(r.summary())
        if len(r.time):
            print("  " + r.figures_line())
        if args.csv:
            r.to_csv(args.csv)
            print(f"  wrote {args.csv}")
    except Exception as e:  # noqa: BLE001 - a user's mistake is one line, never a traceback
        return report(ap.prog, e, args.debug)
    return 0 if r.ok else 1


if __name__ == "__main__":
    sys.exit(main())
