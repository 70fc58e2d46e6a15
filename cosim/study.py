"""Design-study files (docs/studies.md): reading and checking one, and its plan, the list of runs
with every parameter value drawn.

A study names FMU parameters as ``FMU.NAME`` with FMU ``plant``, ``controller``, ``both`` or,
over a case with an actuator section, ``actuator`` (``both.h``: the same value on the plant and
the controller, the controller's model of the part being the part; ``both.L_coil``: on the
actuator and the controller, for the coil parameters).
Besides the FMUs' own parameters there is one geometric name, ``width``: the beam's width b in
its rectangular section, I = b h³ / 12. Naming ``X.width`` makes that FMU's second moment I a
function of the run's b and h (the FMUs take I and h as separate parameters, h entering only
the stress); the nominal width is 12 I / h³ of the case's values.

Every mistake raises :class:`StudyError` with one line that names the key.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from . import contract

ROLES = ("plant", "controller")
PREFIXES = ROLES + ("both", contract.ACTUATOR)
#: Keys a study file may have.
KEYS = ("about", "name", "case", "grid", "monte_carlo", "samples", "seed", "step_size", "stop_time")
DISTRIBUTIONS = ("normal", "uniform", "relative_normal")
#: The geometric parameter a study may draw besides the FMUs' (see the module's doc).
WIDTH = "width"


class StudyError(ValueError):
    """A study that cannot run; the message is one line naming the key."""


@dataclass(frozen=True)
class Parameter:
    """A parameter of one FMU: its type, start value and bounds from the model description."""

    name: str
    type: str
    start: object
    min: float | None = None
    max: float | None = None


def read_parameters(fmu: str | pathlib.Path) -> dict[str, Parameter]:
    """The parameters (causality parameter) of an FMU, by name."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    out = {}
    for v in md.modelVariables:
        if v.causality != "parameter":
            continue
        start = v.start
        if v.type == "Real" and start is not None:
            start = float(start)
        out[v.name] = Parameter(
            v.name, v.type, start,
            None if v.min is None else float(v.min), None if v.max is None else float(v.max),
        )
    return out


@dataclass(frozen=True)
class Distribution:
    kind: str  # normal | uniform | relative_normal
    a: float  # mean, lo, or the relative sd
    b: float = 0.0  # sd, hi

    def spec(self) -> dict:
        return {self.kind: self.a if self.kind == "relative_normal" else [self.a, self.b]}


@dataclass
class Run:
    id: int
    grid_index: int
    sample: int
    #: study key -> value (the drawn or grid values, and derived ones such as plant.I)
    values: dict[str, object]
    #: plant.NAME / controller.NAME -> value, what the native master sets
    assignments: dict[str, object]


@dataclass
class Study:
    path: pathlib.Path
    name: str
    case_path: pathlib.Path
    case: dict
    grid: dict[str, list]
    monte_carlo: dict[str, Distribution]
    samples: int
    seed: int | None
    parameters: dict[str, dict[str, Parameter]] = field(repr=False)
    text: dict = field(repr=False, default_factory=dict)
    #: The case file's expect block (the summary counts the runs that meet it).
    expect: dict | None = field(repr=False, default=None)

    @property
    def grid_points(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) if self.grid else 1

    @property
    def runs(self) -> int:
        return self.grid_points * self.samples

    def fingerprint(self) -> str:
        """What makes two studies the same: the study, the case object, the FMUs' parameters."""
        blob = json.dumps(
            {"study": self.text, "case": self.case,
             "parameters": {r: sorted((p.name, p.type, repr(p.start)) for p in ps.values())
                            for r, ps in self.parameters.items()}},
            sort_keys=True, default=str,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def suggest(name: str, names) -> str | None:
    """The name of `names` closest to `name` (the same but for case first), or None."""
    names = list(names)
    same = [n for n in names if n.lower() == name.lower()]
    if same:
        return same[0]
    lower = {n.lower(): n for n in names}
    close = difflib.get_close_matches(name.lower(), list(lower), n=1)
    return lower[close[0]] if close else None


def _number(key: str, v, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise StudyError(f"{key}: {json.dumps(v)} is not a finite number")
    if positive and v <= 0:
        raise StudyError(f"{key}: {v!r} must be > 0")
    return float(v)


def slots(key: str, parameters: dict[str, dict[str, Parameter]]) -> list[tuple[str, str]]:
    """The (role, name) pairs a study key sets, checked against the FMUs' parameters."""
    prefix, dot, name = key.partition(".")
    if not dot or not name or prefix not in PREFIXES:
        raise StudyError(f"'{key}': expected plant.NAME, controller.NAME, both.NAME or actuator.NAME")
    roles = contract.both_roles(name) if prefix == "both" else (prefix,)
    for role in roles:
        if role not in parameters:
            raise StudyError(f"'{key}': the case has no {role} section, so the study runs no {role} FMU "
                             f"(a three-FMU case such as cases/case1_coil.json has one)")
        ps = parameters[role]
        if name == WIDTH:
            if "I" not in ps or "h" not in ps:
                raise StudyError(f"'{key}': the {role} FMU has no I and h to derive from a width")
            continue
        if name not in ps:
            names = sorted(ps) + ([WIDTH] if "I" in ps and "h" in ps else [])
            close = suggest(name, names)
            hint = f"did you mean '{prefix}.{close}'? " if close else ""
            raise StudyError(f"'{key}': the {role} FMU has no parameter '{name}' ({hint}its parameters: {', '.join(names)})")
    return [(role, name) for role in roles]


def _distribution(key: str, spec) -> Distribution:
    where = f"monte_carlo.{key}"
    if not isinstance(spec, dict) or len(spec) != 1:
        raise StudyError(f"{where}: expected one of {{\"normal\": [mean, sd]}}, {{\"uniform\": [lo, hi]}}, {{\"relative_normal\": sd}}")
    (kind, args), = spec.items()
    if kind not in DISTRIBUTIONS:
        close = suggest(kind, DISTRIBUTIONS)
        hint = f" (did you mean '{close}'?)" if close else ""
        raise StudyError(f"{where}: unknown distribution '{kind}'{hint}; one of {', '.join(DISTRIBUTIONS)}")
    if kind == "relative_normal":
        sd = _number(f"{where}.relative_normal", args)
        if sd < 0:
            raise StudyError(f"{where}.relative_normal: {sd!r} must be >= 0")
        return Distribution(kind, sd)
    if not isinstance(args, list) or len(args) != 2:
        raise StudyError(f"{where}.{kind}: expected a list of two numbers [{'mean, sd' if kind == 'normal' else 'lo, hi'}]")
    a, b = (_number(f"{where}.{kind}", x) for x in args)
    if kind == "normal" and b < 0:
        raise StudyError(f"{where}.normal: sd = {b!r} must be >= 0")
    if kind == "uniform" and not a < b:
        raise StudyError(f"{where}.uniform: lo = {a!r} must be < hi = {b!r}")
    return Distribution(kind, a, b)


def load(path: str | pathlib.Path, plant_fmu: str | pathlib.Path, controller_fmu: str | pathlib.Path,
         actuator_fmu: str | pathlib.Path | None = None) -> Study:
    """Reads and checks a study file (the case path is relative to the study file's folder); the
    actuator FMU (default dist/ElectromagneticActuator.fmu) is read when the case has an actuator
    section."""
    path = pathlib.Path(path)
    try:
        text = json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise StudyError(f"{path}: cannot read: {e.strerror or e}") from None
    except json.JSONDecodeError as e:
        raise StudyError(f"{path}: not JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
    if not isinstance(text, dict):
        raise StudyError(f"{path}: a study must be a JSON object")
    for key in text:
        if key not in KEYS:
            close = suggest(key, KEYS)
            hint = f"did you mean '{close}'? " if close else ""
            raise StudyError(f"{path}: unknown key '{key}' ({hint}a study has: {', '.join(KEYS)})")
    try:
        return _load(path, text, plant_fmu, controller_fmu, actuator_fmu)
    except StudyError as e:
        raise StudyError(f"{path}: {e}") from None


def _load(path: pathlib.Path, text: dict, plant_fmu, controller_fmu, actuator_fmu) -> Study:
    if "case" not in text:
        raise StudyError("'case' is missing: the case file the study varies (relative to the study file)")
    if not isinstance(text["case"], str):
        raise StudyError(f"case: expected a path, got {json.dumps(text['case'])}")
    case_path = (path.parent / text["case"]).resolve()
    try:
        case = json.loads(case_path.read_text(encoding="utf-8"))
    except OSError as e:
        raise StudyError(f"case: cannot read {text['case']} ({case_path}): {e.strerror or e}") from None
    except json.JSONDecodeError as e:
        raise StudyError(f"case: {text['case']} is not JSON: {e.msg} at line {e.lineno}") from None
    if not isinstance(case, dict):
        raise StudyError(f"case: {text['case']} is not a case object")
    for role in contract.ALL_ROLES:
        if not isinstance(case.get(role, {}), dict):
            raise StudyError(f"case: {text['case']}: '{role}' must be an object of name: value")
    expect = case.get("expect")
    # What the native master needs of the case; the study's step_size / stop_time override it.
    case = {k: v for k, v in case.items() if k not in ("description", "expect")}
    for key in ("step_size", "stop_time"):
        if key in text:
            case[key] = _number(key, text[key], positive=True)

    parameters = {role: read_parameters(fmu) for role, fmu in zip(ROLES, (plant_fmu, controller_fmu))}
    if contract.ACTUATOR_CASE_KEY in case:
        if actuator_fmu is None:
            from .master import ACTUATOR_FMU

            actuator_fmu = ACTUATOR_FMU
        if not pathlib.Path(actuator_fmu).exists():
            raise StudyError(f"case: {text['case']} has an actuator section, but the actuator FMU {actuator_fmu} "
                             f"is missing (./build_fmu.sh builds it into dist/, or give --actuator)")
        parameters[contract.ACTUATOR] = read_parameters(actuator_fmu)

    grid_text = text.get("grid", {})
    if not isinstance(grid_text, dict):
        raise StudyError("grid: expected an object of \"FMU.NAME\": [values]")
    mc_text = text.get("monte_carlo", {})
    if not isinstance(mc_text, dict):
        raise StudyError("monte_carlo: expected an object of \"FMU.NAME\": {distribution}")
    if not grid_text and not mc_text:
        raise StudyError("neither 'grid' nor 'monte_carlo': a study varies at least one parameter")

    grid: dict[str, list] = {}
    taken: dict[tuple[str, str], str] = {}
    for key, values in grid_text.items():
        where = f"grid.{key}"
        for slot in slots(key, parameters):
            if slot in taken:
                raise StudyError(f"{where}: {slot[0]}.{slot[1]} is set by {taken[slot]} too")
            taken[slot] = where
        if not isinstance(values, list) or not values:
            raise StudyError(f"{where}: expected a non-empty list of values")
        name = key.partition(".")[2]
        for role, _ in slots(key, parameters):
            p = parameters[role].get(name)
            if (p is None or p.type == "Real") and any(
                    isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in values):
                raise StudyError(f"{where}: every value must be a finite number (it is a Real)")
        if len(set(map(json.dumps, values))) != len(values):
            raise StudyError(f"{where}: a value is listed twice")
        grid[key] = values

    monte_carlo: dict[str, Distribution] = {}
    for key, spec in mc_text.items():
        where = f"monte_carlo.{key}"
        dist = _distribution(key, spec)
        for role, name in slots(key, parameters):
            p = parameters[role].get(name)
            if p is not None and p.type != "Real":
                raise StudyError(f"{where}: {role}.{name} is a {p.type}, a draw needs a Real")
            slot = (role, name)
            if slot in taken:
                # A relative draw around a grid value of the same key is the one overlap allowed.
                if not (taken[slot] == f"grid.{key}" and dist.kind == "relative_normal"):
                    raise StudyError(f"{where}: {role}.{name} is set by {taken[slot]} too")
            else:
                taken[slot] = where
        monte_carlo[key] = dist

    for role in ROLES:
        if (role, WIDTH) in taken and (role, "I") in taken:
            raise StudyError(f"{taken[(role, 'I')]}: {role}.I is derived from {taken[(role, WIDTH)]} (I = width h^3 / 12); name one of them")

    # A shared parameter (the plant's mechanism, the actuator's coil) varied on one side only is
    # the model error the study asks for: it is declared as the case's mismatch, so the master
    # does not flag every run for it.
    varied = {(role, "I" if name == WIDTH else name) for role, name in taken}
    one_sided = sorted({name for role, name in varied
                        if name in contract.SHARED_PARAMETERS + contract.ACTUATOR_SHARED_PARAMETERS
                        and {(r, name) for r in contract.both_roles(name)} - varied})
    if one_sided:
        try:
            declared = contract.declared_mismatch(case)
        except ValueError as e:
            raise StudyError(f"case: {text['case']}: {e}") from None
        case[contract.MISMATCH_KEY] = sorted(set(declared) | set(one_sided))

    if "samples" in text:
        samples = text["samples"]
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise StudyError(f"samples: {json.dumps(samples)} must be a whole number >= 1")
    else:
        samples = 1 if not monte_carlo else None
    if monte_carlo and samples is None:
        raise StudyError("samples: missing; a Monte Carlo study draws 'samples' runs per grid point")
    if not monte_carlo and samples != 1:
        raise StudyError(f"samples: {samples} without monte_carlo (a grid alone runs once per point)")
    seed = text.get("seed")
    if monte_carlo and seed is None:
        raise StudyError("seed: missing; a Monte Carlo study needs one so that its rows can be drawn again")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise StudyError(f"seed: {json.dumps(seed)} must be a whole number >= 0")
    name = text.get("name", path.stem)
    if not isinstance(name, str):
        raise StudyError("name: expected a text")
    study = Study(path, name, case_path, case, grid, monte_carlo, samples, seed, parameters, text, expect)
    nominal(study)  # every relative draw and every width needs a nominal value: check them now
    return study


def _case_value(study: Study, role: str, name: str):
    """The value the case gives an FMU's parameter, else its start value."""
    case_role = study.case.get(role, {})
    if name in case_role:
        return case_role[name]
    return study.parameters[role][name].start


def nominal(study: Study, point: dict[str, object] | None = None) -> dict[tuple[str, str], float]:
    """Nominal values of the slots that need one at a grid point: each relative draw's (the grid
    point's value, else the case's) and each width's (12 I / h^3 of the case's I and h, whatever
    the grid point's h: a grid over h with the width named makes I follow h^3)."""
    point = point or {}
    out: dict[tuple[str, str], float] = {}

    def value(role: str, name: str, where: str, grid: bool = True) -> float:
        for key, v in point.items() if grid else ():
            if (role, name) in slots(key, study.parameters):
                return float(v)
        v = _case_value(study, role, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise StudyError(f"{where}: {role}.{name} has no numeric nominal value (case or start: {v!r})")
        return float(v)

    keys = list(study.monte_carlo) + list(study.grid)
    for key in keys:
        for role, name in slots(key, study.parameters):
            if name == WIDTH:
                i, h = value(role, "I", key, grid=False), value(role, "h", key, grid=False)
                if not (i > 0 and h > 0):
                    raise StudyError(f"{key}: the width needs I > 0 and h > 0 (the {role}'s are {i!r}, {h!r})")
                out[(role, WIDTH)] = 12.0 * i / h**3
            elif key in study.monte_carlo and study.monte_carlo[key].kind == "relative_normal":
                out[(role, name)] = value(role, name, f"monte_carlo.{key}")
    return out


class Plan(Sequence):
    """Every run of a study in id order, each made when asked for (a study of millions of runs
    holds only its standard variates and grid points): grid points in the file's order (the last
    key varies fastest), each with `samples` Monte Carlo draws. The draws are common to the grid
    points (sample j draws the same standard variates at every point) and depend only on the
    seed: run id = grid point x samples + sample."""

    def __init__(self, study: Study):
        self.study = study
        rng = np.random.default_rng(study.seed if study.seed is not None else 0)
        self.standard = {}
        for key, dist in study.monte_carlo.items():  # one array per key, in the file's order
            self.standard[key] = rng.random(study.samples) if dist.kind == "uniform" else rng.standard_normal(study.samples)
        self.keys = list(study.grid)
        self.sizes = [len(study.grid[k]) for k in self.keys]
        self._nominal: dict[int, dict] = {}

    def __len__(self) -> int:
        return self.study.runs

    def point(self, g: int) -> dict[str, object]:
        """The grid values of grid point g."""
        values, rest = {}, g
        for key, size in reversed(list(zip(self.keys, self.sizes))):
            rest, i = divmod(rest, size)
            values[key] = self.study.grid[key][i]
        return {k: values[k] for k in self.keys}

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if not -len(self) <= i < len(self):
            raise IndexError(f"run {i} of {len(self)}")
        i %= len(self)
        study = self.study
        g, j = divmod(i, study.samples)
        point = self.point(g)
        if g not in self._nominal:
            self._nominal = {g: nominal(study, point)}  # runs are asked for in order: keep one
        nom = self._nominal[g]
        values: dict[str, object] = dict(point)
        for key, dist in study.monte_carlo.items():
            z = float(self.standard[key][j])
            if dist.kind == "normal":
                values[key] = dist.a + dist.b * z
            elif dist.kind == "uniform":
                values[key] = dist.a + (dist.b - dist.a) * z
            else:
                values[key] = nom[slots(key, study.parameters)[0]] * (1.0 + dist.a * z)
        return _run(study, i, g, j, values, nom)


def plan(study: Study) -> Plan:
    """The study's runs (see :class:`Plan`)."""
    return Plan(study)


def _run(study: Study, run_id: int, g: int, j: int, values: dict[str, object], nom) -> Run:
    per_role: dict[str, dict[str, object]] = {role: {} for role in study.parameters}
    for key, v in values.items():
        for role, name in slots(key, study.parameters):
            per_role[role][name] = v
    values = dict(values)
    for role in ROLES:
        if WIDTH in per_role[role]:
            b = float(per_role[role].pop(WIDTH))
            h = float(per_role[role].get("h", _case_value(study, role, "h")))
            per_role[role]["I"] = b * h**3 / 12.0
            values[f"{role}.I"] = per_role[role]["I"]
    assignments = {f"{role}.{name}": v for role, names in per_role.items() for name, v in names.items()}
    return Run(run_id, g, j, values, assignments)


def nominal_widths(study: Study) -> dict[str, float]:
    """The nominal width of each FMU whose width the study names (for the docs and summary)."""
    return {f"{role}.{WIDTH}": b for (role, name), b in nominal(study).items() if name == WIDTH}
