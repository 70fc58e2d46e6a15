"""The closed loop of a case in plain Python/scipy, without the FMUs: what a user would otherwise
write to simulate the sampled-data loop of this product. It is the baseline the native master is
timed against, so it computes the same thing:

- the plant m x'' + c x' + k_NF(x) = F (the paper's Eq. 18) with the exact elastica k_NF:
  p(u) from the elliptic-integral solution (scipy.special, Carlson forms), tabulated once on a fine grid of u
  as G(u) = p (1 - u)^2 / u (smooth up to u -> 1) and interpolated by a cubic spline, evaluated
  by a scalar Horner step inside the right-hand side;
- the force held over each communication step h: `scipy.integrate.solve_ivp` with RK45
  (Dormand-Prince 5(4), the FMU's integrator) from t_k to t_k + h, with the FMU's tolerances
  (relative rtol, absolute rtol x (x_scale, omega_n x_scale), x_scale = a tenth of the beams'
  length);
- the controller's law at every t_k: feedback linearization with PD(+I) tracking of the dwell
  profile through the exact slider-crank, with the sampled-data compensation (the law evaluated
  mid-step on the state predicted under the held force), force limits and conditional
  integration — the controller FMU's law (src/control/law.rs), written again here.

Parameters: the model descriptions' start values, then the case's `plant` / `controller` values.

    python native/baseline/scipy_loop.py cases/case2.json [--rtol 1e-9]
        [--fmu native.csv --reference tight.csv] [--json]

With --fmu and --reference (CSVs of the native master, the reference at a tight tolerance) it
also reports the error of this simulation and of the FMU result against the reference.
"""

from __future__ import annotations

import argparse
import bisect
import json
import math
import pathlib
import re
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.special import elliprd, elliprf

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from cosim.contract import away_from_dead_centres  # noqa: E402

DEG = math.pi / 180.0

# The controller FMU's presets (src/control/src/control/profile), for theta0 = 30 deg.
PRESETS = {
    "case1": "dwell 5us; "
    "rise 10us to 88.93284768475533deg linear; dwell 10us; return 10us linear; dwell 10us; "
    "rise 10us to 88.93284768475533deg harmonic; dwell 10us; return 10us harmonic; dwell 10us; "
    "rise 10us to 88.93284768475533deg cycloidal; dwell 10us; return 10us cycloidal; dwell 5us",
    "case2": "dwell 5us; "
    "rise 10us to 69.743439002384deg poly345; dwell 10us; return 10us poly345; dwell 10us; "
    "rise 15us to 104.24950269450339deg poly345; dwell 10us; return 15us poly345; dwell 10us; "
    "rise 20us to 161.36281906346528deg poly345; dwell 10us; return 20us poly345; dwell 5us",
}


# ------------------------------------------------------------------------------------------------
# Parameters


def start_values(model: str) -> dict:
    """name -> start value of every variable of modelDescription/<model>.xml."""
    root = ET.parse(ROOT / "modelDescription" / f"{model}.xml").getroot()
    out = {}
    for sv in root.iter("ScalarVariable"):
        for child in sv:
            start = child.get("start")
            if start is None:
                continue
            if child.tag == "Real":
                out[sv.get("name")] = float(start)
            elif child.tag in ("Integer", "Enumeration"):
                out[sv.get("name")] = int(start)
            elif child.tag == "Boolean":
                out[sv.get("name")] = start == "true"
            else:
                out[sv.get("name")] = start
    return out


# ------------------------------------------------------------------------------------------------
# The exact elastica, tabulated


def elastica_u_p(phi0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, p) of the cantilever with tip angle phi0 in (0, pi/2) (docs/physics.md §1.2).

    With s = sin phi0, c = cos phi0: m = k^2 = (1 + s)/2, k'^2 = c^2 / (2 (1 + s)), and the
    complementary amplitude psi of theta1 (tan theta1 tan psi = 1/k') has sin psi = sqrt(2s/(1+s)),
    cos psi = c/(1+s). Then K - F(theta1) = F(psi) and E - E(theta1) = E(psi) - m sin theta1 sin psi
    (Legendre's addition formulas), and F, E are Carlson's R_F, R_D with 1 - m sin^2 psi =
    c^2/(1+s): every argument is formed without cancellation, also as phi0 -> pi/2 (k' -> 0)."""
    s, c = np.sin(phi0), np.cos(phi0)
    m = (1.0 + s) / 2.0
    sin_psi = np.sqrt(2.0 * s / (1.0 + s))
    x = (c / (1.0 + s)) ** 2
    y = c * c / (1.0 + s)
    rf = elliprf(x, y, 1.0)
    sqrt_p = sin_psi * rf  # = K(m) - F(theta1 | m)
    e_psi = sin_psi * rf - m / 3.0 * sin_psi**3 * elliprd(x, y, 1.0)
    e_diff = e_psi - m * sin_psi / np.sqrt(1.0 + s)  # = E(m) - E(theta1 | m)
    return 1.0 - 2.0 / sqrt_p * e_diff, sqrt_p * sqrt_p


def elastica_p_of_u(u: np.ndarray) -> np.ndarray:
    """p(u) for 0 < u < 1 by bisection on the monotone u(phi0), vectorized."""
    lo = np.full_like(u, 1e-300)
    hi = np.full_like(u, math.pi / 2 - 1e-15)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        below = elastica_u_p(mid)[0] < u
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return elastica_u_p(0.5 * (lo + hi))[1]


class ElasticaTable:
    """p(u) of the exact elastica from a cubic spline of G(u) = p (1 - u)^2 / u on n nodes of
    [0, u_max], equally spaced in -log(1 - u) so that they crowd where G bends near u -> 1
    (G(0) = 3, G'(0) = -6: linear theory at small u)."""

    def __init__(self, n: int = 8001, u_max: float = 0.96):
        u = -np.expm1(-np.linspace(0.0, -math.log1p(-u_max), n))
        u[-1] = u_max
        p = np.empty_like(u)
        p[1:] = elastica_p_of_u(u[1:])
        g = np.empty_like(u)
        g[0] = 3.0
        g[1:] = p[1:] * (1.0 - u[1:]) ** 2 / u[1:]
        spline = CubicSpline(u, g, bc_type=((1, -6.0), "not-a-knot"))
        self.spline = spline
        self.knots = u.tolist()
        self.coef = [tuple(spline.c[:, i]) for i in range(n - 1)]
        self.u_max = u_max
        self.last = n - 2

    def p(self, u: float) -> float:
        a = -u if u < 0.0 else u
        if a > self.u_max:
            raise ValueError(f"u = {u} is beyond the table (|u| <= {self.u_max})")
        i = bisect.bisect_right(self.knots, a) - 1
        if i > self.last:
            i = self.last
        d = a - self.knots[i]
        c3, c2, c1, c0 = self.coef[i]
        g = ((c3 * d + c2) * d + c1) * d + c0
        p = g * a / ((1.0 - a) * (1.0 - a))
        return -p if u < 0.0 else p

    def p_scipy(self, u: float) -> float:
        """The same p(u), through the CubicSpline object's own (vectorized) call."""
        a = abs(u)
        if a > self.u_max:
            raise ValueError(f"u = {u} is beyond the table (|u| <= {self.u_max})")
        p = float(self.spline(a)) * a / ((1.0 - a) * (1.0 - a))
        return -p if u < 0.0 else p

    def max_relative_error(self, samples: int = 2000, top: float = 0.95) -> float:
        """Against the direct solution at random points of (0, top]."""
        rng = np.random.default_rng(7)
        u = rng.uniform(1e-4, top, samples)
        exact = elastica_p_of_u(u)
        fast = np.array([self.p(x) for x in u])
        return float(np.max(np.abs(fast / exact - 1.0)))


# ------------------------------------------------------------------------------------------------
# Slider-crank and dwell profile


class SliderCrank:
    def __init__(self, r: float, l: float, theta0: float):
        self.r, self.l, self.theta0 = r, l, theta0
        self.xc0 = self.x_c(theta0)

    def x_c(self, theta: float) -> float:
        s = math.sin(theta)
        return self.r * math.cos(theta) + math.sqrt((self.l - self.r * s) * (self.l + self.r * s))

    def x_of_theta(self, theta: float) -> tuple[float, float, float]:
        r = self.r
        s, c = math.sin(theta), math.cos(theta)
        root = math.sqrt((self.l - r * s) * (self.l + r * s))
        x = self.xc0 - (r * c + root)
        dx = r * s * (1.0 + r * c / root)
        ddx = r * c + r * r * (c * c - s * s) / root + r**4 * (s * c) ** 2 / root**3
        return x, dx, ddx

    def theta_of_x(self, x: float) -> float:
        """Crank angle in [0, pi] at shuttle displacement x (clamped to the stroke)."""
        r, l = self.r, self.l
        xc = min(max(self.xc0 - x, l - r), l + r)
        heron = (r + xc + l) * (xc + l - r) * max(r + l - xc, 0.0) * max(r + xc - l, 0.0)
        return math.atan2(math.sqrt(heron), (r - l) * (r + l) + xc * xc)


def shape_eval(shape: tuple, t: float) -> tuple[float, float, float]:
    """(s, s', s'') of a normalized move at tau in [0, 1]."""
    t = min(max(t, 0.0), 1.0)
    kind = shape[0]
    if kind == "linear":
        b = shape[1]
        v = 1.0 / (1.0 - b)
        a = v / b
        if t < b:
            return 0.5 * a * t * t, a * t, a
        if t <= 1.0 - b:
            return 0.5 * a * b * b + v * (t - b), v, 0.0
        u = 1.0 - t
        return 1.0 - 0.5 * a * u * u, a * u, -a
    if kind == "harmonic":
        return 0.5 * (1.0 - math.cos(math.pi * t)), 0.5 * math.pi * math.sin(math.pi * t), 0.5 * math.pi**2 * math.cos(math.pi * t)
    if kind == "cycloidal":
        w = 2.0 * math.pi * t
        return t - math.sin(w) / (2.0 * math.pi), 1.0 - math.cos(w), 2.0 * math.pi * math.sin(w)
    u = 1.0 - t  # poly345
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t), 30.0 * t * t * u * u, 60.0 * t * u * (1.0 - 2.0 * t)


_NUM = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
_DURATION = re.compile(_NUM + r"\s*(s|ms|us|µs|ns)$", re.I)
_ANGLE = re.compile(_NUM + r"\s*(deg|°|rad)$", re.I)
_SHAPE = re.compile(r"(linear|triangle)(?:\(\s*" + _NUM + r"\s*\))?$|harmonic$|sine$|cycloidal$|cycloid$|poly345$", re.I)
_UNIT = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}


class Profile:
    """The controller's dwell profile: a preset name or text in its grammar (see the README)."""

    def __init__(self, text: str, theta0: float):
        text = PRESETS.get(text.strip().lower(), text)
        self.theta0 = theta0
        self.segments = []  # (t_start, duration, theta_start, theta_end, shape or None)
        t, theta = 0.0, theta0
        for raw in re.split(r"[;\n]", text):
            stmt = raw.split("#", 1)[0].strip()
            if not stmt:
                continue
            head, _, rest = stmt.partition(" ")
            head = head.lower()
            if head in ("dwell", "hold"):
                d = self._duration(rest)
                self.segments.append((t, d, theta, theta, None))
            elif head == "return":
                m = re.match(_NUM + r"\s*(s|ms|us|µs|ns)\b(.*)$", rest.strip(), re.I)
                if not m:
                    raise ValueError(f"profile: bad duration in '{stmt}'")
                d = float(m.group(1)) * _UNIT[m.group(2).lower()]
                self.segments.append((t, d, theta, theta0, self._shape(m.group(3))))
                theta = theta0
            elif head in ("rise", "fall", "move"):
                m = re.match(r"(.+?)\s+(to|by)\s+" + _NUM + r"\s*(deg|°|rad)(.*)$", rest.strip(), re.I)
                if not m:
                    raise ValueError(f"profile: cannot read '{stmt}'")
                d = self._duration(m.group(1))
                a = float(m.group(3)) * (DEG if m.group(4).lower() in ("deg", "°") else 1.0)
                target = a if m.group(2).lower() == "to" else theta + a
                self.segments.append((t, d, theta, target, self._shape(m.group(5))))
                theta = target
            else:
                raise ValueError(f"profile: unknown statement '{stmt}'")
            t += self.segments[-1][1]
        self.duration = t
        self.theta_end = theta
        self.starts = [s[0] for s in self.segments]

    @staticmethod
    def _duration(text: str) -> float:
        m = _DURATION.match(text.strip())
        if not m:
            raise ValueError(f"profile: bad duration '{text}'")
        return float(m.group(1)) * _UNIT[m.group(2).lower()]

    @staticmethod
    def _shape(text: str) -> tuple:
        text = text.strip()
        if not text:
            return ("cycloidal",)
        m = _SHAPE.match(text)
        if not m:
            raise ValueError(f"profile: unknown shape '{text}'")
        word = text.split("(")[0].lower()
        if word in ("linear", "triangle"):
            return ("linear", float(m.group(2)) if m.group(2) else 0.1)
        return ({"sine": "harmonic", "cycloid": "cycloidal"}.get(word, word),)

    def theta(self, t: float) -> tuple[float, float, float]:
        if t <= 0.0:
            return self.theta0, 0.0, 0.0
        if t >= self.duration:
            return self.theta_end, 0.0, 0.0
        i = max(bisect.bisect_right(self.starts, t) - 1, 0)
        t_start, d, th0, th1, shape = self.segments[i]
        if shape is None:
            return th0, 0.0, 0.0
        s, ds, dds = shape_eval(shape, (t - t_start) / d)
        span = th1 - th0
        return th0 + span * s, span * ds / d, span * dds / (d * d)

    def reference(self, crank: SliderCrank, t: float) -> tuple[float, float, float, float]:
        """(x_ref, v_ref, a_ref, theta_ref) at t."""
        th, om, al = self.theta(t)
        x, dx, ddx = crank.x_of_theta(th)
        return x, dx * om, ddx * om * om + dx * al, th


# ------------------------------------------------------------------------------------------------
# The closed loop


def simulate(case: dict, rtol: float, table: ElasticaTable, spline_call: bool = False) -> dict:
    plant = start_values("CompliantMechanism")
    plant.update(case.get("plant", {}))
    ctrl = start_values("FeedbackLinearizingController")
    ctrl.update(case.get("controller", {}))
    h = float(case["step_size"])
    t0 = float(case.get("start_time", 0.0))
    n = int(round((float(case["stop_time"]) - t0) / h))

    def spring(params):
        scale = params["n_parallel"] * params["E"] * params["I"] / params["L"] ** 2
        x_per_u = params["n_series"] * params["L"]
        p_of_u = table.p_scipy if spline_call else table.p
        return lambda x: scale * p_of_u(x / x_per_u)

    if plant["stiffness_model"] != 1 or ctrl["stiffness_model"] != 1:
        raise SystemExit("this baseline models the exact elastica only (stiffness_model = 1)")
    k_plant, k_ctrl = spring(plant), spring(ctrl)
    m_p, c_p = plant["m"], plant["c"]
    crank = SliderCrank(ctrl["r"], ctrl["l"], ctrl["theta0"])
    plant_crank = SliderCrank(plant["r"], plant["l"], plant["theta0"])
    profile = Profile(str(ctrl["profile"]), ctrl["theta0"])
    ref = lambda t: profile.reference(crank, t)  # noqa: E731
    m_c, c_c = ctrl["m"], ctrl["c"]
    kp, kd, ki = ctrl["Kp"], ctrl["Kd"], ctrl["Ki"]
    f_min, f_max = ctrl["F_min"], ctrl["F_max"]
    compensate = bool(ctrl["sampled_data_compensation"])

    # The plant FMU's integrator tolerances.
    stiffness = 3.0 * plant["n_parallel"] * plant["E"] * plant["I"] / (plant["n_series"] * plant["L"] ** 3)
    x_scale = 0.1 * plant["n_series"] * plant["L"]
    atol = [rtol * x_scale, rtol * math.sqrt(stiffness / m_p) * x_scale]

    def rhs(_t, y, f):
        x, v = y
        return (v, (f - c_p * v - k_plant(x)) / m_p)

    def command(t, x, v, z):
        xr, vr, ar, thr = ref(t)
        e_x = xr - x
        if compensate:
            tau = 0.5 * h
            xm_r, vm_r, _, _ = ref(t + tau)
            vh_r = ref(t + h)[1]
            a_mean = (vh_r - vr) / h
            z_m = z + tau * e_x
            w = (a_mean + kd * (vm_r - v) + kp * (xm_r - x - v * tau) + ki * z_m) / (1.0 + kd * tau + 0.5 * kp * tau * tau)
            x_m = x + v * tau + 0.5 * w * tau * tau
            v_m = v + w * tau
            f = m_c * w + c_c * v_m + k_ctrl(x_m)
            integrand = xm_r - x_m
        else:
            w = ar + kd * (vr - v) + kp * e_x + ki * z
            f = m_c * w + c_c * v + k_ctrl(x)
            integrand = e_x
        f_sat = min(max(f, f_min), f_max)
        winds_up = f_sat != f and ((f > f_max and integrand > 0) or (f < f_min and integrand < 0))
        return f_sat, xr, thr, 0.0 if winds_up else integrand

    out = np.empty((n + 1, 5))  # x, v, F, theta_ref, e_theta
    y = [float(plant["x0"]), float(plant["v0"])]
    z = 0.0
    evaluations = 0
    start = time.perf_counter()
    for k in range(n + 1):
        t = t0 + k * h
        x, v = y
        f, xr, thr, integrand = command(t, x, v, z)
        out[k] = (x, v, f, thr, thr - plant_crank.theta_of_x(x))
        if k == n:
            break
        z += h * integrand
        sol = solve_ivp(rhs, (t, t + h), y, method="RK45", rtol=rtol, atol=atol, args=(f,))
        if sol.status != 0:
            raise SystemExit(f"solve_ivp failed at t = {t}: {sol.message}")
        evaluations += sol.nfev
        y = [float(sol.y[0, -1]), float(sol.y[1, -1])]
    loop = time.perf_counter() - start
    return {
        "time": t0 + np.arange(n + 1) * h,
        "x": out[:, 0], "v": out[:, 1], "F": out[:, 2], "theta_ref": out[:, 3], "e_theta": out[:, 4],
        "loop_time": loop, "rhs_evaluations": evaluations, "steps": n,
    }


def read_master_csv(path: str) -> dict:
    with open(path, encoding="utf-8") as f:
        header = [h.split(" [")[0] for h in f.readline().strip().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {name: data[:, i] for i, name in enumerate(header)}
    return {"x": cols["plant.x"], "F": cols["controller.F"], "theta_ref": cols["controller.theta_ref"],
            "e_theta": cols["controller.e_theta"]}


def errors(sim: dict, ref: dict) -> tuple[float, float, float]:
    """(max |dx| / peak |x|, max |d e_theta| [deg] where the reference is at least the master
    contract's margin from a dead centre, max |dF| / peak |F|) of `sim` against `ref`."""
    mask = away_from_dead_centres(ref["theta_ref"])
    ex = np.max(np.abs(sim["x"] - ref["x"])) / np.max(np.abs(ref["x"]))
    eth = math.degrees(np.max(np.abs(sim["e_theta"][mask] - ref["e_theta"][mask])))
    ef = np.max(np.abs(sim["F"] - ref["F"])) / np.max(np.abs(ref["F"]))
    return float(ex), float(eth), float(ef)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case")
    ap.add_argument("--rtol", type=float, default=1e-9, help="relative tolerance of RK45 (default: the FMU's 1e-9)")
    ap.add_argument("--fmu", help="the native master's CSV of the same case")
    ap.add_argument("--reference", help="the native master's CSV at a tight tolerance")
    ap.add_argument("--spline-call", action="store_true",
                    help="evaluate p(u) through the CubicSpline object instead of the scalar Horner step")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    args = ap.parse_args()
    with open(args.case, encoding="utf-8") as f:
        case = json.load(f)

    t = time.perf_counter()
    table = ElasticaTable()
    table_time = time.perf_counter() - t
    sim = simulate(case, args.rtol, table, args.spline_call)
    mask = away_from_dead_centres(sim["theta_ref"])
    res = {
        "steps": sim["steps"], "loop_time": sim["loop_time"], "rhs_evaluations": sim["rhs_evaluations"],
        "rtol": args.rtol, "spline_call": args.spline_call, "table_time": table_time, "table_max_rel_error": table.max_relative_error(),
        "peak_x_um": float(np.max(np.abs(sim["x"])) * 1e6),
        "max_e_theta_deg": float(math.degrees(np.max(np.abs(sim["e_theta"][mask])))),
    }
    if args.reference:
        ref = read_master_csv(args.reference)
        res["scipy_x_error"], res["scipy_e_theta_error_deg"], res["scipy_f_error"] = errors(sim, ref)
        if args.fmu:
            res["fmu_x_error"], res["fmu_e_theta_error_deg"], res["fmu_f_error"] = errors(read_master_csv(args.fmu), ref)
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:26} {v}")


if __name__ == "__main__":
    sys.exit(main())
