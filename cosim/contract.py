"""The master contract, read from ``cosim/contract.json``: the names a master reads and records,
the wiring between the two FMUs, the experiment's rules and the summary figures. The native
master (``native/src/contract.rs``) reads the same file; the rules themselves are spelled out in
its ``rules`` entry.

``CONTRACT`` is the file as read; the module-level names below are views of it.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass
from typing import Mapping

import numpy as np

PATH = pathlib.Path(__file__).resolve().parent / "contract.json"
ROLES = ("plant", "controller")


def load(path: str | pathlib.Path = PATH) -> dict:
    with open(path, encoding="utf-8") as f:
        return json.load(f)


CONTRACT = load()


def split(signal: str) -> tuple[str, str]:
    """'plant.x' -> ('plant', 'x'); the role must be plant or controller."""
    role, dot, name = signal.partition(".")
    if not dot or not name or role not in ROLES:
        raise ValueError(f"contract: '{signal}' is not plant.NAME or controller.NAME")
    return role, name


#: Outputs recorded every step, per role, in the contract's order.
OUTPUTS: dict[str, tuple[str, ...]] = {role: tuple(CONTRACT["outputs"][role]) for role in ROLES}
PLANT_OUTPUTS = OUTPUTS["plant"]
CONTROLLER_OUTPUTS = OUTPUTS["controller"]

#: How the two FMUs exchange values at a communication point (see the contract's rules).
ORDERS: tuple[str, ...] = tuple(CONTRACT["orders"]["choices"])
DEFAULT_ORDER: str = CONTRACT["orders"]["default"]

TIME_COLUMN: str = CONTRACT["time"]["column"]
TIME_UNIT: str = CONTRACT["time"]["unit"]
LOG_CATEGORIES: tuple[str, ...] = tuple(CONTRACT["log_categories"])

_EXPERIMENT = CONTRACT["experiment"]
DEFAULT_START_TIME = float(_EXPERIMENT["start_time"])
STEP_SIZE_PARAMETER = split(_EXPERIMENT["step_size_parameter"])
STOP_TIME_VARIABLE = split(_EXPERIMENT["stop_time_variable"])
WHOLE_STEPS_TOLERANCE = float(_EXPERIMENT["whole_steps_tolerance"])

DEAD_CENTRE_SIGNAL = CONTRACT["dead_centres"]["signal"]
DEAD_CENTRE_MARGIN_DEG = float(CONTRACT["dead_centres"]["margin_deg"])
DWELL_SIGNAL = CONTRACT["dwells"]["signal"]
DWELL_MIN_DURATION = float(CONTRACT["dwells"]["min_duration"])
DWELL_RELATIVE_SLACK = float(CONTRACT["dwells"]["relative_slack"])


def wiring(source: str, target: str) -> list[tuple[str, str]]:
    """(output of `source`, input of `target`) pairs of the contract's wiring, in its order; each
    output must be one the contract records."""
    pairs = []
    for link in CONTRACT["wiring"]:
        (src_role, out), (dst_role, inp) = split(link["from"]), split(link["to"])
        if src_role == dst_role:
            raise ValueError(f"contract: {link['from']} -> {link['to']} wires an FMU to itself")
        if (src_role, dst_role) != (source, target):
            continue
        if out not in OUTPUTS[src_role]:
            raise ValueError(f"contract: {link['from']} is wired but not among the {src_role}'s outputs")
        pairs.append((out, inp))
    return pairs


def column_names() -> list[str]:
    """CSV columns: time, then plant.<output>, then controller.<output>."""
    return [TIME_COLUMN] + [f"{role}.{name}" for role in ROLES for name in OUTPUTS[role]]


def steps(t0: float, stop: float, h: float) -> int:
    """Number of communication steps from t0 to stop: counted, never summed (t_k = t0 + k h)."""
    if not (h > 0 and math.isfinite(h)):
        raise ValueError(f"step_size = {h} must be positive and finite")
    n = int(round((stop - t0) / h))  # Python rounds half to even
    if n < 1 or abs(t0 + n * h - stop) > WHOLE_STEPS_TOLERANCE * h:
        raise ValueError(f"stop_time - start_time = {stop - t0:g} s is not a whole number of steps of {h:g} s")
    return n


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------


def away_from_dead_centres(theta_ref: np.ndarray, margin_deg: float | None = None) -> np.ndarray:
    """Mask of the samples whose crank reference is at least `margin_deg` (default: the
    contract's) from both dead centres (θ = 0 and π): near them x'(θ) → 0 and a shuttle error maps
    to a large angle error."""
    margin = math.radians(DEAD_CENTRE_MARGIN_DEG if margin_deg is None else margin_deg)
    return np.minimum(theta_ref, math.pi - theta_ref) >= margin


@dataclass(frozen=True)
class Figure:
    name: str
    label: str
    signal: str
    scale: float
    unit: str
    decimals: int
    where: str | None = None
    limit_label: str | None = None
    limit_variable: str | None = None  # ROLE.NAME

    def text(self, value: float) -> str:
        return f"{value * self.scale:.{self.decimals}f}" + (f" {self.unit}" if self.unit else "")


def _figure(spec: dict) -> Figure:
    where = spec.get("where")
    if where not in (None, "away_from_dead_centres"):
        raise ValueError(f"contract: figure {spec['name']}: unknown where = {where!r}")
    split(spec["signal"])
    limit = spec.get("limit") or {}
    if limit:
        split(limit["variable"])
    return Figure(
        name=spec["name"], label=spec["label"], signal=spec["signal"], scale=float(spec["scale"]),
        unit=spec["unit"], decimals=int(spec["decimals"]), where=where,
        limit_label=limit.get("label"), limit_variable=limit.get("variable"),
    )


FIGURES: tuple[Figure, ...] = tuple(_figure(f) for f in CONTRACT["figures"])


def figures(columns: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Every figure [SI] of the samples `columns` (signal name -> samples, e.g. 'plant.x')."""
    out = {}
    for f in FIGURES:
        values = np.abs(np.asarray(columns[f.signal], dtype=float))
        if f.where == "away_from_dead_centres":
            values = values[away_from_dead_centres(np.asarray(columns[DEAD_CENTRE_SIGNAL], dtype=float))]
        out[f.name] = float(np.max(values)) if len(values) else float("nan")
    return out


def figures_line(values: Mapping[str, float], limits: Mapping[str, float] | None = None) -> str:
    """'label = value unit, ...' of the figures; a figure with a limit the run read (`limits`:
    ROLE.NAME -> value [SI]) shows it in parentheses."""
    parts = []
    for f in FIGURES:
        text = f"{f.label} = {f.text(values[f.name])}"
        if f.limit_variable is not None and limits and f.limit_variable in limits:
            text += f" ({f.limit_label} = {f.text(limits[f.limit_variable])})"
        parts.append(text)
    return ", ".join(parts)


def dwell_ends(time_: np.ndarray, signal: np.ndarray, min_duration: float | None = None) -> list[tuple[int, float, float]]:
    """Dwells found as runs of exactly constant `signal` (the contract's: theta_ref) lasting
    ≥ `min_duration` [s] (default: the contract's): (index of the run's last sample, its time [s],
    the dwell value). A hold segment of a profile returns its angle exactly, a move never stays on
    one value for a microsecond."""
    min_duration = DWELL_MIN_DURATION if min_duration is None else min_duration
    same = np.concatenate(([False], signal[1:] == signal[:-1]))
    ends = []
    i, n = 0, len(signal)
    while i < n:
        j = i
        while j + 1 < n and same[j + 1]:
            j += 1
        if time_[j] - time_[i] >= min_duration * (1 - DWELL_RELATIVE_SLACK):
            ends.append((j, float(time_[j]), float(signal[j])))
        i = j + 1
    return ends


def figure(name: str) -> Figure:
    """The figure `name` of the contract."""
    for f in FIGURES:
        if f.name == name:
            return f
    raise KeyError(f"contract: no figure '{name}' (it has: {', '.join(f.name for f in FIGURES)})")
