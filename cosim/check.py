"""Co-simulation checks for CI: run cases and hold each run to the `expect` block of its case file.

    python -m cosim.check CASE.json... [--junit FILE] [--markdown FILE] [--update-reference]
                                       [--plant FMU] [--controller FMU]

The native master has the same command (``cosim-native check``, native/src/check.rs); both take
what an expectation may name from the master contract's ``expect`` entry (cosim/contract.json)
and give the same verdicts, messages and reference files.

An expect block (every key optional):

    "expect": {
      "status": "ok",                                    ok | warning | discard | error, any case,
                                                         or a list of them (default: ok or warning)
      "peak_x": {"min": 37.5e-6, "max": 38.0e-6},        a contract figure, SI
      "max_e_theta_deg": {"max": 0.01},                  an alias: the figure scaled (here to deg)
      "max_sigma": {"max_of": "plant.sigma_ult"},        a bound read from the FMU (a figure's limit)
      "reference": {"file": "expected/case1.csv", "signals": ["plant.x", "controller.F"],
                    "rel_tol": 1e-6, "abs_tol": 1e-12, "every": 50},
      "about": "why these bounds"                        ignored
    }

Exit status: 0 every expectation holds, 1 one does not, 2 bad usage or input (one line on stderr).
A run that ends early (fmi2Discard, fmi2Error) fails its status expectation; its other expectations
are evaluated on the samples it recorded, and their messages say so. See docs/ci.md.
"""

from __future__ import annotations

import argparse
import csv
import decimal
import json
import math
import pathlib
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from . import contract

PROG = "python -m cosim.check"
EXPECT = contract.CONTRACT["expect"]
STATUSES: tuple[str, ...] = tuple(EXPECT["statuses"])
DEFAULT_STATUS: tuple[str, ...] = tuple(EXPECT["default_status"])
BOUNDS: tuple[str, ...] = tuple(EXPECT["bounds"])
DEFAULT_EVERY = int(EXPECT["reference"]["every"])
RESERVED = ("status", "reference", "about")
REFERENCE_KEYS = ("file", "signals", "rel_tol", "abs_tol", "every")
#: The variables a bound may name (min_of, max_of): the figures' limits, which both masters read
#: after initialization.
LIMITS: tuple[str, ...] = tuple(dict.fromkeys(f.limit_variable for f in contract.FIGURES if f.limit_variable))
#: The recorded signals a reference may name (the actuator's in a case with an actuator section).
SIGNALS: tuple[str, ...] = tuple(f"{role}.{name}" for role in contract.ALL_ROLES for name in contract.OUTPUTS[role])


class InputError(Exception):
    """Bad usage or input: reported as one line, exit status 2."""


# --------------------------------------------------------------------------------------------
# Numbers as text, the same in both masters
# --------------------------------------------------------------------------------------------


def g(value: float, digits: int = 6) -> str:
    """`value` in C's %g style with `digits` significant digits (the native master writes the same)."""
    return f"{value:.{digits}g}"


def shortest(value: float) -> str:
    """The shortest text that reads back to `value`, in the native master's form (`3.77e-5`,
    `0e0`): the digits of Python's repr, as mantissa and exponent."""
    value = float(value)  # a numpy scalar's repr is not its digits
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0:
        return "-0e0" if math.copysign(1.0, value) < 0 else "0e0"
    sign, digits, exponent = decimal.Decimal(repr(value)).as_tuple()
    text = "".join(map(str, digits)).rstrip("0")
    exponent += len(digits) - 1
    mantissa = text[0] + ("." + text[1:] if len(text) > 1 else "")
    return f"{'-' if sign else ''}{mantissa}e{exponent}"


def _json(value) -> str:
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False)


def _unit(text: str, unit: str) -> str:
    """`text` and its unit (none for a dimensionless `1`)."""
    return f"{text} {unit}" if unit and unit != "1" else text


# --------------------------------------------------------------------------------------------
# Expectations
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Target:
    """What a figure key names: a contract figure times `scale`, in `unit` (None: its signal's)."""

    key: str
    figure: contract.Figure
    scale: float
    unit: str | None


def _targets() -> dict[str, Target]:
    out = {f.name: Target(f.name, f, 1.0, None) for f in contract.FIGURES}
    for alias in EXPECT["aliases"]:
        out[alias["name"]] = Target(alias["name"], contract.figure(alias["figure"]), float(alias["scale"]),
                                    alias.get("unit"))
    return out


TARGETS = _targets()


@dataclass(frozen=True)
class StatusExpectation:
    allowed: tuple[str, ...]  # the contract's labels (OK, Warning, ...)
    default: bool = False
    key: str = "status"


@dataclass(frozen=True)
class FigureExpectation:
    key: str
    target: Target
    lower: float | str | None = None  # a number, or ROLE.NAME of a limit
    upper: float | str | None = None


@dataclass(frozen=True)
class ReferenceExpectation:
    file: str
    signals: tuple[str, ...]
    rel_tol: float
    abs_tol: float
    every: int
    key: str = "reference"


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where} must be a finite number, got {_json(value)}")
    return float(value)


def _status(value) -> StatusExpectation:
    names = ", ".join(s.lower() for s in STATUSES)
    items = value if isinstance(value, list) else [value]
    if not items:
        raise InputError(f"expect.status is an empty list (give one or more of {names})")
    allowed = []
    for item in items:
        if not isinstance(item, str):
            raise InputError(f"expect.status must be a text or a list of texts ({names}), got {_json(value)}")
        match = [s for s in STATUSES if s.lower() == item.lower()]
        if not match:
            raise InputError(f"expect.status: '{item}' is none of {names}")
        if match[0] not in allowed:
            allowed.append(match[0])
    return StatusExpectation(tuple(allowed))


def _limit(value, where: str) -> str:
    if not isinstance(value, str) or value not in LIMITS:
        raise InputError(f"{where} = {_json(value)} is not a variable the masters read "
                         f"(a figure's limit in the contract: {', '.join(LIMITS)})")
    return value


def _figure(key: str, spec, target: Target) -> FigureExpectation:
    where = f"expect.{key}"
    names = ", ".join(BOUNDS)
    if not isinstance(spec, dict):
        raise InputError(f"{where} must be an object of bounds ({names}), got {_json(spec)}")
    for bound in spec:
        if bound not in BOUNDS:
            raise InputError(f"{where}: unknown bound '{bound}' (use {names})")
    if not spec:
        raise InputError(f"{where} has no bound (use {names})")
    sides = []
    for plain, of in (("min", "min_of"), ("max", "max_of")):
        if plain in spec and of in spec:
            raise InputError(f"{where}: {plain} and {of} both given")
        if plain in spec:
            sides.append(_number(spec[plain], f"{where}.{plain}"))
        elif of in spec:
            sides.append(_limit(spec[of], f"{where}.{of}"))
        else:
            sides.append(None)
    lower, upper = sides
    if isinstance(lower, float) and isinstance(upper, float) and lower > upper:
        raise InputError(f"{where}: min = {g(lower)} is above max = {g(upper)}")
    return FigureExpectation(key, target, lower, upper)


def _tolerance(spec: dict, key: str) -> float:
    where = f"expect.reference.{key}"
    if key not in spec:
        return 0.0
    value = _number(spec[key], where)
    if value < 0:
        raise InputError(f"{where} = {g(value)} is negative")
    return value


def _reference(spec) -> ReferenceExpectation:
    where = "expect.reference"
    if not isinstance(spec, dict):
        raise InputError(f"{where} must be an object ({', '.join(REFERENCE_KEYS)}), got {_json(spec)}")
    for key in spec:
        if key not in REFERENCE_KEYS:
            raise InputError(f"{where}: unknown key '{key}' (use {', '.join(REFERENCE_KEYS)})")
    file = spec.get("file")
    if not isinstance(file, str) or not file:
        raise InputError(f"{where}.file must be a path (a non-empty text), got {_json(file)}")
    signals = spec.get("signals")
    if not isinstance(signals, list) or not signals:
        raise InputError(f"{where}.signals must be a non-empty list of recorded signals, got {_json(signals)}")
    for i, s in enumerate(signals):
        if not isinstance(s, str) or s not in SIGNALS:
            raise InputError(f"{where}.signals[{i}] = {_json(s)} is not a recorded signal ({', '.join(SIGNALS)})")
        if s in signals[:i]:
            raise InputError(f"{where}.signals[{i}]: {s} is listed twice")
    if "rel_tol" not in spec and "abs_tol" not in spec:
        raise InputError(f"{where} needs rel_tol and/or abs_tol (the band abs_tol + rel_tol |reference|)")
    every = spec.get("every", DEFAULT_EVERY)
    if (isinstance(every, bool) or not isinstance(every, (int, float)) or not math.isfinite(every)
            or every != int(every) or every < 1):
        raise InputError(f"{where}.every must be a whole number >= 1, got {_json(every)}")
    return ReferenceExpectation(file, tuple(signals), _tolerance(spec, "rel_tol"), _tolerance(spec, "abs_tol"),
                                int(every))


def parse_expect(expect) -> list:
    """The expectations of an expect block (None: only the default status), status first, then
    the others in the block's order. Raises InputError naming the key at fault."""
    status = StatusExpectation(DEFAULT_STATUS, default=True)
    others: list = []
    if expect is None:
        return [status]
    if not isinstance(expect, dict):
        raise InputError(f"expect must be an object, got {_json(expect)}")
    for key, value in expect.items():
        if key == "about":
            if not isinstance(value, str):
                raise InputError(f"expect.about must be a text, got {_json(value)}")
        elif key == "status":
            status = _status(value)
        elif key == "reference":
            others.append(_reference(value))
        elif key in TARGETS:
            others.append(_figure(key, value, TARGETS[key]))
        else:
            raise InputError(f"expect.{key}: no such figure (known: {', '.join(TARGETS)}; "
                             f"and {', '.join(RESERVED)})")
    return [status] + others


# --------------------------------------------------------------------------------------------
# Case files and reference files
# --------------------------------------------------------------------------------------------


@dataclass
class CaseFile:
    path: pathlib.Path
    spec: dict  # the case as the master reads it, its name set
    expectations: list

    @property
    def name(self) -> str:
        return str(self.spec["name"])


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def read_case(path: str | pathlib.Path) -> CaseFile:
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read {path}: {getattr(e, 'strerror', None) or e}") from None
    try:
        spec = json.loads(text, parse_constant=_no_constant)
    except ValueError as e:
        raise InputError(f"{path}: {e}") from None
    if not isinstance(spec, dict):
        raise InputError(f"{path}: a case must be a JSON object")
    if not isinstance(spec.get("name"), str):
        spec["name"] = path.stem
    try:
        expectations = parse_expect(spec.get("expect"))
        _roles_recorded(spec, expectations)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    return CaseFile(path, spec, expectations)


def _roles_recorded(spec: dict, expectations: list) -> None:
    """An InputError for a reference signal of an FMU the case does not run (an actuator signal
    in a case without an actuator section)."""
    runs = contract.ALL_ROLES if contract.ACTUATOR_CASE_KEY in spec else contract.ROLES
    for e in expectations:
        for i, s in enumerate(e.signals if isinstance(e, ReferenceExpectation) else ()):
            if contract.split(s)[0] not in runs:
                raise InputError(f"expect.reference.signals[{i}] = {_json(s)}: the case has no "
                                 f"{contract.ACTUATOR_CASE_KEY} section, so it records no {contract.split(s)[0]} signal")


@dataclass
class Reference:
    path: pathlib.Path
    time: np.ndarray
    columns: dict[str, np.ndarray]


def _cell_number(text: str, where: str) -> float:
    try:
        if "_" in text:
            raise ValueError
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: '{text}' is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {text} is not a finite number")
    return value


def read_reference(path: str | pathlib.Path, signals: tuple[str, ...]) -> Reference:
    """The time column and `signals` of a reference CSV (`name [unit]` header cells, the first
    the contract's time column, times strictly increasing). Raises InputError naming the file."""
    path = pathlib.Path(path)
    try:
        with open(path, encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise InputError(f"cannot read {path}: {getattr(e, 'strerror', None) or e}") from None
    if not rows:
        raise InputError(f"{path}: empty (no header)")
    header = [cell.split(" [")[0].strip() for cell in rows[0]]
    if not header or header[0] != contract.TIME_COLUMN:
        raise InputError(f"{path}: the first column is '{header[0] if header else ''}', not "
                         f"'{contract.TIME_COLUMN}'")
    index = {}
    for s in signals:
        if s not in header:
            raise InputError(f"{path}: no column {s} (it has: {', '.join(header)})")
        index[s] = header.index(s)
    data = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{path} line {line}: {len(row)} cells, the header has {len(header)}")
        values = [_cell_number(row[0].strip(), f"{path} line {line}")]
        values += [_cell_number(row[index[s]].strip(), f"{path} line {line}") for s in signals]
        if data and not values[0] > data[-1][0]:
            raise InputError(f"{path} line {line}: time {g(values[0])} s does not increase")
        data.append(values)
    if not data:
        raise InputError(f"{path}: no samples")
    array = np.array(data, dtype=float)
    return Reference(path, array[:, 0], {s: array[:, i + 1] for i, s in enumerate(signals)})


def reference_rows(n: int, every: int) -> list[int]:
    """The samples a reference keeps: every `every`-th from the first, and the last."""
    rows = list(range(0, n, every))
    if n and rows[-1] != n - 1:
        rows.append(n - 1)
    return rows


def write_reference(path: str | pathlib.Path, result, signals: tuple[str, ...], every: int) -> int:
    """Writes the reference CSV of `signals` from the run; returns the number of samples."""
    path = pathlib.Path(path)
    cols = result.columns()
    rows = reference_rows(len(result.time), every)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([f"{contract.TIME_COLUMN} [{contract.TIME_UNIT}]"] +
                   [f"{s} [{result.units.get(s, '')}]" for s in signals])
        for k in rows:
            w.writerow([shortest(float(result.time[k]))] + [shortest(float(cols[s][k])) for s in signals])
    return len(rows)


# --------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------


@dataclass
class Outcome:
    """The verdict on one expectation: its test case `case/key` in the reports."""

    case: str
    key: str
    passed: bool
    measured: str
    bound: str
    margin: str
    note: str = ""
    details: str = ""

    @property
    def name(self) -> str:
        return f"{self.case}/{self.key}"

    @property
    def message(self) -> str:
        text = f"measured {self.measured}, bound {self.bound}, margin {self.margin}"
        return text + (f"; {self.note}" if self.note else "")


def interpolate(t: np.ndarray, y: np.ndarray, tq: np.ndarray) -> np.ndarray:
    """y(tq) linear on the grid t (tq inside [t0, tn]); a grid point gives its sample exactly."""
    if len(t) == 1:
        return np.full(len(tq), y[0])
    j = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    w = (tq - t[j]) / (t[j + 1] - t[j])
    out = y[j] + (y[j + 1] - y[j]) * w
    out = np.where(tq == t[j + 1], y[j + 1], out)
    return np.where(tq == t[j], y[j], out)


def _early(result) -> str:
    """The note of an expectation evaluated on a run that did not complete ('' if it did)."""
    if result.ok and result.steps == result.steps_planned:
        return ""
    n = len(result.time)
    if n == 0:
        return f"no samples recorded (the run ended with {result.status})"
    return (f"evaluated on the {n} samples recorded to t = {g(float(result.time[-1]))} s "
            f"(the run ended with {result.status})")


def _status_outcome(case: str, e: StatusExpectation, result) -> Outcome:
    passed = result.status in e.allowed
    bound = " or ".join(e.allowed) + (" (the default)" if e.default else "")
    note = "" if passed else (f"the run ended at t = {g(result.t_end)} s after {result.steps}/"
                              f"{result.steps_planned} steps")
    return Outcome(case, e.key, passed, result.status, bound, "n/a", note, result.message)


def _figure_outcome(case: str, e: FigureExpectation, result, figures: dict[str, float]) -> Outcome:
    t = e.target
    unit = t.unit if t.unit is not None else result.units.get(t.figure.signal, "")
    value = figures[t.figure.name] * t.scale
    sides = []  # (bound value, its text, margin)
    for side, bound in (("min", e.lower), ("max", e.upper)):
        if bound is None:
            continue
        if isinstance(bound, str):
            limit = result.limits.get(bound)
            b = math.nan if limit is None else limit * t.scale
            text = f"{bound} (not read)" if limit is None else f"{bound} = {g(b)}"
        else:
            b, text = bound, g(bound)
        sides.append((b, text, value - b if side == "min" else b - value))
    if len(sides) == 2 and e.lower is not None and e.upper is not None:
        bound_text = f"in [{sides[0][1]}, {sides[1][1]}]"
    else:
        bound_text = (">= " if e.lower is not None else "<= ") + sides[0][1]
    margins = [m for _, _, m in sides]
    passed = all(m >= 0 for m in margins)  # NaN never holds
    if any(math.isnan(m) for m in margins):
        margin_text = "nan"
    else:
        b, _, m = min(sides, key=lambda s: s[2])
        margin_text = _unit(g(m), unit) + (f" ({g(100 * m / abs(b), 3)} %)" if b != 0 else "")
    return Outcome(case, e.key, passed, _unit(g(value), unit), _unit(bound_text, unit), margin_text, _early(result))


def _reference_outcome(case: str, e: ReferenceExpectation, result, ref: Reference | None) -> Outcome:
    if ref is None:
        return Outcome(case, e.key, False, "no reference", f"{e.file} (not written)", "n/a",
                       f"{e.file} does not exist and this run did not write it")
    t_run = np.asarray(result.time, dtype=float)
    band_text = f"rel_tol {g(e.rel_tol)}, abs_tol {g(e.abs_tol)}; {len(ref.time)} samples of {e.file}"
    if len(t_run) == 0:
        return Outcome(case, e.key, False, "no samples", f"abs_tol + rel_tol |reference| ({band_text})", "n/a",
                       _early(result))
    slack = contract.WHOLE_STEPS_TOLERANCE * result.step_size
    inside = (ref.time >= t_run[0] - slack) & (ref.time <= t_run[-1] + slack)
    tq = np.clip(ref.time, t_run[0], t_run[-1])
    cols = result.columns()
    worst = None  # (deviation / band, signal, index, value, reference, band)
    for s in e.signals:
        y = interpolate(t_run, np.asarray(cols[s], dtype=float), tq)
        r = ref.columns[s]
        dev = np.abs(y - r)
        band = e.abs_tol + e.rel_tol * np.abs(r)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(dev == 0, 0.0, dev / band)
        ratio = np.where(np.isnan(ratio) | ~inside, np.inf, ratio)
        i = int(np.argmax(ratio))
        if worst is None or ratio[i] > worst[0]:
            worst = (float(ratio[i]), s, i, float(y[i]), float(r[i]), float(band[i]))
    ratio, s, i, y, r, band = worst
    unit = result.units.get(s, "")
    t = float(ref.time[i])
    notes = [_early(result)] if _early(result) else []
    if not inside.all():
        k = int(np.argmin(inside))
        notes.append(f"{int((~inside).sum())} of the {len(ref.time)} reference samples lie outside the run's "
                     f"samples (t = {g(float(t_run[0]))} .. {g(float(t_run[-1]))} s), the first at "
                     f"t = {g(float(ref.time[k]))} s")
    if ratio == 0:
        measured = f"{', '.join(e.signals)} equal to the reference at every sample"
        bound = f"abs_tol + rel_tol |reference| ({band_text})"
        margin = "the whole band"
    elif not inside[i]:
        measured = f"no sample of the run at t = {g(t)} s"
        bound = f"abs_tol + rel_tol |reference| ({band_text})"
        margin = "n/a"
    else:
        measured = f"{s} = {_unit(g(y), unit)} at t = {g(t)} s, reference {_unit(g(r), unit)}"
        bound = f"{_unit(g(band), unit)} there ({band_text})"
        margin = _unit(g(band - abs(y - r)), unit)
        if math.isfinite(ratio):
            margin += f" (deviation {g(ratio, 3)} times the band)"
    return Outcome(case, e.key, ratio <= 1.0, measured, bound, margin, "; ".join(notes))


def evaluate(case: CaseFile, result, references: dict[int, Reference | None]) -> list[Outcome]:
    """The outcome of every expectation of `case` on `result` (a cosim.master Result);
    `references`: position of a reference expectation -> its data."""
    figures = result.figures()
    out = []
    for i, e in enumerate(case.expectations):
        if isinstance(e, StatusExpectation):
            out.append(_status_outcome(case.name, e, result))
        elif isinstance(e, FigureExpectation):
            out.append(_figure_outcome(case.name, e, result, figures))
        else:
            out.append(_reference_outcome(case.name, e, result, references.get(i)))
    return out


# --------------------------------------------------------------------------------------------
# Reports
# --------------------------------------------------------------------------------------------


@dataclass
class CaseReport:
    case: CaseFile
    summary: str  # the master's run line
    wall_time: float
    status: str
    outcomes: list[Outcome] = field(default_factory=list)


def _xml(text: str) -> str:
    """`text` without the characters XML 1.0 cannot hold (control characters but tab, newline, CR)."""
    return "".join(c if c in "\t\n\r" or " " <= c <= "\ud7ff" or "\ue000" <= c <= "\ufffd" or c >= "\U00010000"
                   else "\ufffd" for c in text)


def junit(reports: list[CaseReport], master: str) -> ET.ElementTree:
    """JUnit XML: a testsuite per case, a testcase `case/key` per expectation, a failure with the
    message (measured, bound, margin) where it does not hold."""
    total = sum(len(r.outcomes) for r in reports)
    failed = sum(not o.passed for r in reports for o in r.outcomes)
    root = ET.Element("testsuites", name=master, tests=str(total), failures=str(failed), errors="0",
                      time=f"{sum(r.wall_time for r in reports):.3f}")
    for r in reports:
        suite = ET.SubElement(root, "testsuite", name=r.case.name, tests=str(len(r.outcomes)),
                              failures=str(sum(not o.passed for o in r.outcomes)), errors="0", skipped="0",
                              time=f"{r.wall_time:.3f}")
        props = ET.SubElement(suite, "properties")
        for name, value in (("case", str(r.case.path)), ("master", master), ("status", r.status)):
            ET.SubElement(props, "property", name=name, value=value)
        for o in r.outcomes:
            tc = ET.SubElement(suite, "testcase", name=o.name, classname=r.case.name, time="0")
            if not o.passed:
                failure = ET.SubElement(tc, "failure", message=_xml(o.message), type="expectation")
                failure.text = _xml(o.details or o.message)
            ET.SubElement(tc, "system-out").text = _xml(o.message)
    ET.indent(root)
    return ET.ElementTree(root)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown(reports: list[CaseReport], master: str) -> str:
    outcomes = [o for r in reports for o in r.outcomes]
    failed = sum(not o.passed for o in outcomes)
    lines = [f"## Co-simulation check ({master})", "",
             f"{len(outcomes)} expectations: {len(outcomes) - failed} passed, {failed} failed.", ""]
    lines += [f"- {_cell(r.summary)}" for r in reports]
    lines += ["", "| result | expectation | measured | bound | margin |", "|---|---|---|---|---|"]
    for o in outcomes:
        result = "pass" if o.passed else "**FAIL**"
        margin = o.margin + (f"; {o.note}" if o.note else "")
        lines.append(f"| {result} | {_cell(o.name)} | {_cell(o.measured)} | {_cell(o.bound)} | {_cell(margin)} |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not argparse's usage block
        raise InputError(f"{message} (see --help)")


def _parser() -> argparse.ArgumentParser:
    from .master import CONTROLLER_FMU, PLANT_FMU

    ap = _Parser(prog=PROG, description=__doc__.split("\n\n")[0],
                 epilog="exit status: 0 every expectation holds, 1 one does not, 2 bad usage or input")
    ap.add_argument("cases", nargs="+", metavar="CASE.json", help="case files with expect blocks")
    ap.add_argument("--junit", metavar="FILE", help="write a JUnit XML report (one test case per expectation)")
    ap.add_argument("--markdown", metavar="FILE", help="write a markdown summary (a table with the margins)")
    ap.add_argument("--update-reference", action="store_true",
                    help="rewrite each case's reference file from this run (when its status is the expected one)")
    ap.add_argument("--plant", default=str(PLANT_FMU), help="plant FMU (default: dist/CompliantMechanism.fmu)")
    ap.add_argument("--controller", default=str(CONTROLLER_FMU), help="controller FMU")
    ap.add_argument("--debug", action="store_true", help="show the traceback of an error")
    return ap


def _write(path: str, text: str | None = None, tree: ET.ElementTree | None = None) -> None:
    p = pathlib.Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        if tree is not None:
            tree.write(p, encoding="utf-8", xml_declaration=True)
        else:
            p.write_text(text, encoding="utf-8")
    except OSError as e:
        raise InputError(f"cannot write {path}: {e.strerror or e}") from None


def _run(case: CaseFile, plant: str, controller: str):
    from fmpy.fmi1 import FMICallException

    from .master import run_case

    try:
        return run_case(case.spec, plant, controller)
    except (ValueError, KeyError, TypeError) as e:  # the case does not fit the FMUs or the contract
        raise InputError(f"{case.path}: {e.args[0] if e.args else e}") from None
    except (OSError, FMICallException) as e:
        raise InputError(f"{case.path}: {e}") from None


def _reference_of(case: CaseFile, e: ReferenceExpectation) -> Reference:
    try:
        return read_reference(e.file, e.signals)
    except InputError as err:
        raise InputError(f"{case.path}: expect.reference: {err}") from None


def check(args: argparse.Namespace, out=None) -> int:
    out = sys.stdout if out is None else out
    cases = [read_case(p) for p in args.cases]
    for flag in ("plant", "controller"):
        if not pathlib.Path(getattr(args, flag)).is_file():
            raise InputError(f"--{flag}: no FMU at {getattr(args, flag)} (build it with ./build_fmu.sh)")
    # Every reference is read before any case runs, so bad input stops the check at once; with
    # --update-reference only after the run, if it is kept (a new signal is not in the old file).
    references: list[dict[int, Reference | None]] = []
    for case in cases:
        refs: dict[int, Reference | None] = {}
        for i, e in enumerate(case.expectations):
            if isinstance(e, ReferenceExpectation) and not args.update_reference:
                if not pathlib.Path(e.file).exists():
                    raise InputError(f"{case.path}: expect.reference: no file {e.file} (write it from a run "
                                     f"with --update-reference)")
                refs[i] = _reference_of(case, e)
        references.append(refs)

    reports = []
    for case, refs in zip(cases, references):
        result = _run(case, args.plant, args.controller)
        status = case.expectations[0]
        for i, e in enumerate(case.expectations):
            if not (args.update_reference and isinstance(e, ReferenceExpectation)):
                continue
            if result.status in status.allowed and len(result.time):
                n = write_reference(e.file, result, e.signals, e.every)
                print(f"{case.name}: wrote {e.file} ({n} samples of {', '.join(e.signals)})", file=out)
                refs[i] = read_reference(e.file, e.signals)
            else:
                print(f"{case.name}: kept {e.file}: the run ended with {result.status}, not "
                      f"{' or '.join(status.allowed)}", file=out)
                refs[i] = _reference_of(case, e) if pathlib.Path(e.file).exists() else None
        report = CaseReport(case, result.summary(), result.wall_time, result.status, evaluate(case, result, refs))
        print(report.summary, file=out)
        for o in report.outcomes:
            print(f"  {'pass' if o.passed else 'FAIL'} {o.name}: {o.message}", file=out)
        reports.append(report)

    outcomes = [o for r in reports for o in r.outcomes]
    failed = sum(not o.passed for o in outcomes)
    print(f"{PROG}: {len(outcomes)} expectations, {len(outcomes) - failed} passed, {failed} failed", file=out)
    if args.junit:
        _write(args.junit, tree=junit(reports, PROG))
        print(f"  wrote {args.junit}", file=out)
    if args.markdown:
        _write(args.markdown, text=markdown(reports, PROG))
        print(f"  wrote {args.markdown}", file=out)
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        return check(_parser().parse_args(argv))
    except Exception as e:  # noqa: BLE001 - one line, never a traceback (but with --debug)
        if debug:
            import traceback

            traceback.print_exception(e)
        text = str(e) if isinstance(e, InputError) else f"{type(e).__name__}: {e} (--debug shows where)"
        print(f"{PROG}: {' '.join(text.split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
