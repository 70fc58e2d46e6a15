"""The master contract, read from ``cosim/contract.json``: the names a master reads and records,
the wiring between the FMUs, the experiment's rules and the summary figures. The native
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
#: The FMUs every case runs; a case with an actuator section adds ACTUATOR.
ROLES = ("plant", "controller")
ACTUATOR = "actuator"
ALL_ROLES = ROLES + (ACTUATOR,)


def load(path: str | pathlib.Path = PATH) -> dict:
    with open(path, encoding="utf-8") as f:
        return json.load(f)


CONTRACT = load()


def split(signal: str) -> tuple[str, str]:
    """'plant.x' -> ('plant', 'x'); the role must be plant, controller or actuator."""
    role, dot, name = signal.partition(".")
    if not dot or not name or role not in ALL_ROLES:
        raise ValueError(f"contract: '{signal}' is not plant.NAME, controller.NAME or actuator.NAME")
    return role, name


#: Outputs recorded every step, per role, in the contract's order.
OUTPUTS: dict[str, tuple[str, ...]] = {role: tuple(CONTRACT["outputs"][role]) for role in ALL_ROLES}
PLANT_OUTPUTS = OUTPUTS["plant"]
CONTROLLER_OUTPUTS = OUTPUTS["controller"]
ACTUATOR_OUTPUTS = OUTPUTS[ACTUATOR]
#: The case key of the actuator section and the modelIdentifier of the FMU it runs.
ACTUATOR_CASE_KEY: str = CONTRACT["actuator"]["case_key"]
ACTUATOR_FMU: str = CONTRACT["actuator"]["fmu"]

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


def wiring(source: str, target: str, actuator: bool = False) -> list[tuple[str, str]]:
    """(output of `source`, input of `target`) pairs of the contract's wiring, in its order (the
    three-FMU wiring with `actuator`); each output must be one the contract records."""
    pairs = []
    for link in CONTRACT["actuator"]["wiring"] if actuator else CONTRACT["wiring"]:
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


def whole_steps(t0: float, stop: float, h: float) -> int | None:
    """n with t0 + n h = stop (within the contract's tolerance), else None."""
    if not (h > 0 and math.isfinite(h) and math.isfinite(stop - t0)):
        return None
    ratio = (stop - t0) / h
    if not ratio < 1e12:
        return None
    n = int(round(ratio))  # Python rounds half to even
    if n < 1 or abs(t0 + n * h - stop) > WHOLE_STEPS_TOLERANCE * h:
        return None
    return n


def round_step(t0: float, stop: float, n: int, digits: int = 4) -> float | None:
    """(stop - t0) / n written with at most `digits` significant digits, if that text is a step
    that still makes n whole steps; else None."""
    if n < 1:
        return None
    h = float(f"{(stop - t0) / n:.{digits}g}")
    return h if whole_steps(t0, stop, h) == n else None


#: How many step counts a search for a round step tries on either side.
SEARCH = 10000


def nearest_steps(t0: float, stop: float, h: float) -> tuple[float | None, float | None]:
    """The nearest steps below and above `h` that divide stop - t0 and read as at most four
    significant digits (None where there is none within a factor of 2 or SEARCH step counts)."""
    ratio = (stop - t0) / h
    below = above = None
    n = max(1, math.ceil(ratio))
    last = min(2 * ratio + 1, n + SEARCH)
    while below is None and n <= last:
        below = round_step(t0, stop, n)
        n += 1
    n = math.floor(ratio)
    last = max(1, ratio / 2, n - SEARCH)
    while above is None and n >= last:
        above = round_step(t0, stop, n)
        n -= 1
    return below, above


def steps(t0: float, stop: float, h: float) -> int:
    """Number of communication steps from t0 to stop: counted, never summed (t_k = t0 + k h). A
    ValueError names the nearest steps that divide the interval and the nearest stop times."""
    if not (h > 0 and math.isfinite(h)):
        raise ValueError(f"step_size = {h:g} s must be positive and finite")
    n = whole_steps(t0, stop, h)
    if n is not None:
        return n
    span = stop - t0
    if not (span > 0 and math.isfinite(span)):
        raise ValueError(f"stop_time = {stop:g} s must lie after start_time = {t0:g} s")
    ratio = span / h
    text = f"stop_time - start_time = {span:g} s is not a whole number of steps of {h:g} s ({ratio:.6g} steps)"
    below, above = nearest_steps(t0, stop, h)
    near = [f"{x:g} s ({whole_steps(t0, stop, x)} steps)" for x in (below, above) if x is not None]
    if near:
        text += "; steps that divide it: " + " or ".join(near)
    stops = sorted({t0 + k * h for k in (math.floor(ratio), math.ceil(ratio)) if k >= 1})
    if stops:
        digits = 6  # as many as tell the two apart
        while len({f"{t:.{digits}g}" for t in stops}) < len(stops) and digits < 17:
            digits += 1
        text += f"; or a stop time of {' or '.join(f'{t:.{digits}g}' for t in stops)} s"
    raise ValueError(text)


# --------------------------------------------------------------------------------------------
# Names for people: the nearest names to a mistyped one
# --------------------------------------------------------------------------------------------


def _matches(a: str, b: str) -> int:
    """Characters the Ratcliff-Obershelp pattern matching finds common to a and b: the longest
    common block (the first of them), then recursively the parts left and right of it."""
    if not a or not b:
        return 0
    best, i0, j0 = 0, 0, 0
    for i in range(len(a)):
        for j in range(len(b)):
            k = 0
            while i + k < len(a) and j + k < len(b) and a[i + k] == b[j + k]:
                k += 1
            if k > best:
                best, i0, j0 = k, i, j
    if best == 0:
        return 0
    return best + _matches(a[:i0], b[:j0]) + _matches(a[i0 + best:], b[j0 + best:])


def similarity(a: str, b: str) -> float:
    """2 M / (|a| + |b|) of the case-folded names (1: the same but for case)."""
    a, b = a.lower(), b.lower()
    return 2.0 * _matches(a, b) / (len(a) + len(b)) if a or b else 1.0


def close_names(name: str, names, n: int = 3, cutoff: float = 0.6) -> list[str]:
    """Up to n of `names` most like `name` (similarity >= cutoff), the most alike first (ties in
    the order given)."""
    scored = [(similarity(name, c), i, c) for i, c in enumerate(names)]
    scored = [s for s in scored if s[0] >= cutoff]
    scored.sort(key=lambda s: (-s[0], s[1]))
    return [c for _, _, c in scored[:n]]


def did_you_mean(name: str, names) -> str:
    """' (did you mean Kp?)' or '' when nothing is alike."""
    close = close_names(name, names)
    return f" (did you mean {' or '.join(close)}?)" if close else ""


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
    minus: str | None = None  # ROLE.NAME: the figure is over signal - minus (same unit)

    def text(self, value: float) -> str:
        return f"{value * self.scale:.{self.decimals}f}" + (f" {self.unit}" if self.unit else "")

    @property
    def signals(self) -> tuple[str, ...]:
        """The recorded signals the figure reads."""
        return (self.signal,) if self.minus is None else (self.signal, self.minus)

    def samples(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """The samples the figure is the max |.| of: the signal, or signal - minus."""
        values = np.asarray(columns[self.signal], dtype=float)
        if self.minus is not None:
            values = values - np.asarray(columns[self.minus], dtype=float)
        return values


def _figure(spec: dict) -> Figure:
    where = spec.get("where")
    if where not in (None, "away_from_dead_centres"):
        raise ValueError(f"contract: figure {spec['name']}: unknown where = {where!r}")
    split(spec["signal"])
    if spec.get("minus") is not None:
        split(spec["minus"])
    limit = spec.get("limit") or {}
    if limit:
        split(limit["variable"])
    return Figure(
        name=spec["name"], label=spec["label"], signal=spec["signal"], scale=float(spec["scale"]),
        unit=spec["unit"], decimals=int(spec["decimals"]), where=where,
        limit_label=limit.get("label"), limit_variable=limit.get("variable"), minus=spec.get("minus"),
    )


FIGURES: tuple[Figure, ...] = tuple(_figure(f) for f in CONTRACT["figures"])


def figures(columns: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Every figure [SI] of the samples `columns` (signal name -> samples, e.g. 'plant.x')."""
    out = {}
    for f in FIGURES:
        values = np.abs(f.samples(columns))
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


# --------------------------------------------------------------------------------------------
# Model mismatch: the mechanism parameters both FMUs carry
# --------------------------------------------------------------------------------------------

#: The keys a case may have.
CASE_KEYS: tuple[str, ...] = tuple(CONTRACT["case_keys"])


def check_case_keys(case: Mapping) -> None:
    """A ValueError for a key a case may not have, naming the nearest."""
    for key in case:
        if key not in CASE_KEYS:
            raise ValueError(f"case: unknown key '{key}'{did_you_mean(key, CASE_KEYS)}; a case has: "
                             f"{', '.join(CASE_KEYS)}")


_MISMATCH = CONTRACT["mismatch"]
#: The mechanism parameters both FMUs declare (the plant, and the controller's model of it).
SHARED_PARAMETERS: tuple[str, ...] = tuple(_MISMATCH["parameters"])
#: The coil parameters the actuator and the controller's coil design both declare.
ACTUATOR_SHARED_PARAMETERS: tuple[str, ...] = tuple(_MISMATCH["actuator_parameters"])
#: The controller variable, and its value, under which the coil parameters are compared.
ACTUATOR_DESIGN = split(_MISMATCH["actuator_design"]["variable"])
ACTUATOR_DESIGN_VALUE = int(_MISMATCH["actuator_design"]["value"])
MISMATCH_KEY: str = _MISMATCH["case_key"]
MISMATCH_RTOL = float(_MISMATCH["relative_tolerance"])


def declared_mismatch(case: Mapping) -> tuple[str, ...]:
    """The shared parameters the case says differ on purpose (its `mismatch` list); a ValueError
    for anything else, naming the entry."""
    value = case.get(MISMATCH_KEY)
    if value is None:
        return ()
    names = SHARED_PARAMETERS + ACTUATOR_SHARED_PARAMETERS
    known = ", ".join(names)
    if not isinstance(value, list):
        raise ValueError(f"case: '{MISMATCH_KEY}' must be a list of shared parameters ({known}), "
                         f"got {json.dumps(value)}")
    for item in value:
        if not isinstance(item, str) or item not in names:
            hint = did_you_mean(item, names) if isinstance(item, str) else ""
            raise ValueError(f"case: '{MISMATCH_KEY}': {json.dumps(item)} is not a parameter the controller "
                             f"shares with the plant or the actuator{hint}; they are: {known}")
    return tuple(value)


def both_roles(name: str) -> tuple[str, str]:
    """The FMUs an override both.NAME sets: the model NAME belongs to (the actuator for a coil
    parameter, else the plant), and the controller's model of it."""
    return (ACTUATOR if name in ACTUATOR_SHARED_PARAMETERS else "plant"), "controller"


def differs(a: float, b: float) -> bool:
    """Whether two values of a shared parameter differ beyond the contract's tolerance."""
    return abs(a - b) > MISMATCH_RTOL * max(abs(a), abs(b))


def mismatch_warning(differences: list[tuple[str, str, str]], model: str = "plant") -> str:
    """The one-line warning for (name, the value of `model` (plant or actuator), the controller's
    value) that differ."""
    parts = "; ".join(f"{model}.{n} = {p} but controller.{n} = {c}" for n, p, c in differences)
    names = ", ".join(json.dumps(n) for n, _, _ in differences)
    return (f"the controller's model differs from the {model}: {parts} (set both with --set both.NAME=VALUE, "
            f"or declare it in the case: \"{MISMATCH_KEY}\": [{names}])")


# --------------------------------------------------------------------------------------------
# Step-size guidance: the measured crank error against omega_c h
# --------------------------------------------------------------------------------------------

# --------------------------------------------------------------------------------------------
# Input derivatives and plant sub-steps
# --------------------------------------------------------------------------------------------

_DERIVATIVES = CONTRACT["input_derivatives"]
#: ROLE.NAME of the parameter whose value - 1 is the order of the derivatives the outputs carry.
HOLD_PARAMETER = split(_DERIVATIVES["hold"])
#: The plant's Co-Simulation capability flag that lets it take them.
INTERPOLATION_FLAG: str = _DERIVATIVES["plant_flag"]


def substeps(value) -> int:
    """The case's or the command line's substeps: an integer >= 1 (1 when not given)."""
    if value is None:
        return 1
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) or value < 1:
        raise ValueError(f"substeps must be a whole number >= 1, got {json.dumps(value)}")
    return int(value)


def taylor_at(value: float, derivatives: list[float], tau: float) -> tuple[float, list[float]]:
    """The polynomial value + d1 tau + d2 tau^2/2 (+ ...) and its derivatives re-expanded tau
    later: what a master sets on the plant before a sub-step."""
    coeffs = [value, *derivatives]
    out = []
    for k in range(len(coeffs)):
        x, f = 0.0, 1.0
        for j in range(k, len(coeffs)):
            x += coeffs[j] * tau ** (j - k) / f
            f *= j - k + 1
        out.append(x)
    return out[0], out[1:]


_GUIDANCE = CONTRACT["step_size_guidance"]
GAINS: tuple[str, str, str] = tuple(_GUIDANCE["gains"])  # ROLE.NAME of Kp, Kd, Ki
LAW_PARAMETER: str = _GUIDANCE["law"]
WARN_ABOVE_DEG = float(_GUIDANCE["warn_above_deg"])
TARGETS_DEG: tuple[float, ...] = tuple(float(t) for t in _GUIDANCE["targets_deg"])
#: law setting ("true"/"false") -> ((omega_c h, max crank error [deg]), ...), omega_c h increasing.
CURVES: dict[str, tuple[tuple[float, float], ...]] = {
    law: tuple((float(a), float(b)) for a, b in points) for law, points in _GUIDANCE["curves"].items()}


def _quadratic_radius(b: float, c: float) -> float:
    """The largest |root| of s^2 + b s + c."""
    d = b * b - 4.0 * c
    if d >= 0.0:
        r = math.sqrt(d)
        return max(abs((-b + r) / 2.0), abs((-b - r) / 2.0))
    return math.sqrt(c)


def omega_c(kp: float, kd: float, ki: float) -> float:
    """The bandwidth of the error dynamics e'' + Kd e' + Kp e (+ Ki int e) = 0: the largest |pole|
    (sqrt(Kp) for the default critically damped PD, omega for the triple pole (s + omega)^3); NaN
    for gains without a stable loop."""
    if not (kp > 0 and kd > 0 and ki >= 0 and ki < kp * kd):
        return math.nan
    if ki == 0:
        return _quadratic_radius(kd, kp)
    # s^3 + kd s^2 + kp s + ki has one real root in (-(1 + max coefficient), 0): bisection, then
    # the quadratic left after dividing it out.
    lo, hi = -(1.0 + max(kd, kp, ki)), 0.0
    for _ in range(2000):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if ((mid + kd) * mid + kp) * mid + ki > 0.0:
            hi = mid
        else:
            lo = mid
    r = 0.5 * (lo + hi)
    b = kd + r
    c = kp + r * b
    return max(abs(r), _quadratic_radius(b, c))


def predicted_error_deg(law: str, wh: float) -> float:
    """The crank error [deg] the measured curve of `law` gives at omega_c h = wh: log-log between
    the measured points, below them along the first two points' slope, above them the last
    point's value (the measured worst)."""
    curve = CURVES[law]
    (x0, y0), (x1, y1) = curve[0], curve[1]
    if wh <= x0:
        return y0 * (wh / x0) ** (math.log(y1 / y0) / math.log(x1 / x0))
    for (xa, ya), (xb, yb) in zip(curve, curve[1:]):
        if wh <= xb:
            return math.exp(math.log(ya) + (math.log(yb) - math.log(ya)) * (math.log(wh / xa) / math.log(xb / xa)))
    return curve[-1][1]


def largest_wh(law: str, target_deg: float) -> float:
    """The largest omega_c h at which the curve of `law` stays at or below `target_deg` (the curve
    is non-decreasing; below its first point along the first two points' slope)."""
    curve = CURVES[law]
    (x0, y0), (x1, y1) = curve[0], curve[1]
    if target_deg <= y0:
        return x0 * (target_deg / y0) ** (math.log(x1 / x0) / math.log(y1 / y0))
    for (xa, ya), (xb, yb) in zip(curve, curve[1:]):
        if target_deg <= yb:
            if yb == ya:
                return xa
            return math.exp(math.log(xa) + (math.log(xb) - math.log(xa)) * (math.log(target_deg / ya) / math.log(yb / ya)))
    return curve[-1][0]


def step_size_warning(law: str, h: float, w: float, t0: float, stop: float) -> str | None:
    """The one-line warning when the law's predicted crank error at omega_c h = w h exceeds the
    contract's warn_above_deg, else None."""
    if law not in CURVES or not (w > 0 and math.isfinite(w)):
        return None
    wh = w * h
    e = predicted_error_deg(law, wh)
    if not e > WARN_ABOVE_DEG:
        return None
    name = LAW_PARAMETER.split(".", 1)[1]
    advice = []
    for target in TARGETS_DEG:
        h_max = largest_wh(law, target) / w
        n = max(1, math.ceil((stop - t0) / h_max))
        nice = None
        for k in range(n, min(2 * n + 2, n + SEARCH)):
            nice = round_step(t0, stop, k, 3)
            if nice is not None and nice <= h_max:
                break
            nice = None
        advice.append(f"{target:g} deg: h <= {h_max:.3g} s" + (f" (e.g. {nice:g} s)" if nice is not None else ""))
    beyond = " (the worst measured)" if wh >= CURVES[law][-1][0] else ""
    return (f"step {h:g} s is omega_c h = {wh:.3g} for the controller's gains (omega_c = {w:.4g} rad/s), where "
            f"the law with {name} = {law} gives a crank error of about {e:.3g} deg{beyond} "
            f"(measured on the shipped cases, docs/step_size.md); for " + ", ".join(advice))
