"""Independent reference implementation (test oracle) of the plant's physics, in SI units.

Nothing here is derived from the Rust sources: the formulas are those of docs/physics.md (§1–§3,
and §4.1–§4.2 for the equation of motion and the slider-crank).

* The exact inextensible elastica of a fixed-free cantilever under a vertical tip load, from the
  complete and incomplete elliptic integrals (scipy.special) and bracketed root finding (brentq).
* The suspension's restoring force k_NF(x), its inverse, the clamp stress (Eq. 34) and the potential
  energy for the three stiffness models (1 exact, 2 the paper's rational fit Eq. 12, 3 linear).
* A DOP853 (scipy solve_ivp, rtol 1e-12) reference of m x'' + c x' + k_NF(x) = F(t) for a force
  that is piecewise constant on given segments, exactly as a co-simulation master holds it.

Dimensionless symbols as in the paper: p = P L^2/(E I), u = dy/L, w = dx/L, phi0 = tip angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import chebyshev as cheb
from numpy.polynomial import legendre
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc

# ---------------------------------------------------------------------------------------------
# 1. The exact elastica
# ---------------------------------------------------------------------------------------------

#: Largest tip angle [rad] used: closer to pi/2 the parameter m = k^2 is no longer representable
#: well enough in double precision (u(PHI0_MAX) is about 0.966, beyond every model's range).
PHI0_MAX = math.pi / 2 - 1e-7

_XTOL = 1e-300  # brentq: stop on its relative tolerance (4 eps) only


def shape_of_tip_angle(phi0: float) -> tuple[float, float, float]:
    """(p, u, w) of the cantilever whose tip angle is phi0 [rad], 0 <= phi0 <= PHI0_MAX.

    k^2 = (1 + sin phi0)/2, sin theta1 = 1/(sqrt(2) k):
      sqrt(p) = K(k) - F(theta1, k);  u = 1 - (2/sqrt p) [E(k) - E(theta1, k)];
      w = 1 - sqrt(2 sin(phi0) / p).
    """
    if phi0 == 0.0:
        return 0.0, 0.0, 0.0
    s = math.sin(phi0)
    m = 0.5 * (1.0 + s)
    # sin theta1 = 1/sqrt(1+s)  <=>  tan theta1 = 1/sqrt(s): no arcsin near 1
    theta1 = math.atan2(1.0, math.sqrt(s))
    sqrt_p = float(ellipk(m) - ellipkinc(theta1, m))
    p = sqrt_p * sqrt_p
    u = 1.0 - 2.0 / sqrt_p * float(ellipe(m) - ellipeinc(theta1, m))
    w = 1.0 - math.sqrt(2.0 * s / p)
    return p, u, w


@dataclass(frozen=True)
class Elastica:
    """One solved cantilever shape."""

    p: float
    u: float
    w: float
    phi0: float  # [rad]


def solve_load(p: float) -> Elastica:
    """The shape under the normalized tip load p (sign gives the mirrored shape)."""
    if p == 0.0:
        return Elastica(0.0, 0.0, 0.0, 0.0)
    target = math.sqrt(abs(p))
    phi0 = brentq(
        lambda a: math.sqrt(shape_of_tip_angle(a)[0]) - target,
        0.0,
        PHI0_MAX,
        xtol=_XTOL,
        maxiter=500,
    )
    return _signed(phi0, p < 0)


def solve_deflection(u: float) -> Elastica:
    """The shape at the normalized tip deflection u, |u| < u(PHI0_MAX) ~ 0.966."""
    if u == 0.0:
        return Elastica(0.0, 0.0, 0.0, 0.0)
    target = abs(u)
    phi0 = brentq(
        lambda a: shape_of_tip_angle(a)[1] - target,
        0.0,
        PHI0_MAX,
        xtol=_XTOL,
        maxiter=500,
    )
    return _signed(phi0, u < 0)


def _signed(phi0: float, negative: bool) -> Elastica:
    p, u, w = shape_of_tip_angle(phi0)
    sign = -1.0 if negative else 1.0
    return Elastica(sign * p, sign * u, w, sign * phi0)


def p_exact(u: float) -> float:
    """Exact normalized load p(u), by root finding (slow, about a millisecond)."""
    return solve_deflection(u).p


def w_exact(u: float) -> float:
    """Exact normalized axial tip displacement w(u) (even in u)."""
    return solve_deflection(u).w


class FastExact:
    """p(u) of the exact elastica for fast, vectorized use in ODE right-hand sides.

    p is odd and analytic in u on |u| < 1, so p(u) = u g(u^2) with g smooth on [0, u_max^2];
    g is a Chebyshev interpolant through exact values (root finding).
    """

    def __init__(self, u_max: float = 0.6, degree: int = 48):
        self.t_max = u_max * u_max
        nodes = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))  # Chebyshev, open
        t = 0.5 * self.t_max * (nodes + 1.0)
        g = np.array([p_exact(math.sqrt(ti)) / math.sqrt(ti) for ti in t])
        self.g = cheb.Chebyshev.fit(t, g, degree, domain=[0.0, self.t_max])
        self.u_max = u_max

    def p(self, u):
        u = np.asarray(u, dtype=float)
        if np.any(np.abs(u) > self.u_max):
            raise ValueError(f"|u| beyond the interpolant's range {self.u_max}")
        return u * self.g(u * u)


# ---------------------------------------------------------------------------------------------
# 2. The paper's rational fit (Eq. 12)
# ---------------------------------------------------------------------------------------------


def p_fit(u):
    """27050 u / (u^3 - 13470 u^2 + 3321 u + 8347) for u >= 0, extended as an odd function."""
    u = np.asarray(u, dtype=float)
    a = np.abs(u)
    return np.sign(u) * 27050.0 * a / (a**3 - 13470.0 * a**2 + 3321.0 * a + 8347.0)


def fit_pole() -> float:
    """The positive root u ~ 0.92010 of the fit's denominator."""
    return brentq(lambda u: u**3 - 13470.0 * u**2 + 3321.0 * u + 8347.0, 0.5, 1.0, xtol=_XTOL)


# ---------------------------------------------------------------------------------------------
# 3. The folded-beam suspension (docs/physics.md §3) and the slider-crank (§4.2)
# ---------------------------------------------------------------------------------------------

EXACT, RATIONAL_FIT, LINEAR = 1, 2, 3

_GAUSS = legendre.leggauss(40)


@dataclass(frozen=True)
class Suspension:
    """n_series cantilevers of length L in series, n_parallel such chains in parallel."""

    model: int = EXACT
    E: float = 1.4e11
    I: float = 7.1458e-24
    L: float = 125e-6
    h: float = 3e-6
    n_series: int = 4
    n_parallel: int = 8
    fast: FastExact | None = field(default=None, compare=False, repr=False)

    @property
    def force_scale(self) -> float:
        """n_parallel E I / L^2 [N]."""
        return self.n_parallel * self.E * self.I / self.L**2

    @property
    def K(self) -> float:
        """Small-deflection stiffness of the linear theory 3 n_parallel E I/(n_series L^3) [N/m]."""
        return 3.0 * self.n_parallel * self.E * self.I / (self.n_series * self.L**3)

    @property
    def K0(self) -> float:
        """Slope dk_NF/dx at x = 0 of this model [N/m] (the fit is 27050/8347/3 stiffer)."""
        return self.K * (27050.0 / 8347.0 / 3.0 if self.model == RATIONAL_FIT else 1.0)

    def u(self, x):
        """Normalized deflection of one cantilever u = x/(n_series L)."""
        return np.asarray(x, dtype=float) / (self.n_series * self.L)

    # p(u) of the model: exact by root finding, or fast (interpolant) for the dynamics
    def p_direct(self, u: float) -> float:
        if self.model == EXACT:
            return p_exact(u)
        if self.model == RATIONAL_FIT:
            return float(p_fit(u))
        return 3.0 * u

    def p_fast(self, u):
        if self.model == EXACT:
            if self.fast is None:
                raise ValueError("give the exact Suspension a FastExact for dynamics")
            return self.fast.p(u)
        if self.model == RATIONAL_FIT:
            return p_fit(u)
        return 3.0 * np.asarray(u, dtype=float)

    def spring_force(self, x: float) -> float:
        """k_NF(x) [N], exact (no interpolation)."""
        return self.force_scale * self.p_direct(float(self.u(x)))

    def spring_force_fast(self, x):
        return self.force_scale * self.p_fast(self.u(x))

    def deflection_of_force(self, force: float) -> float:
        """The static deflection x [m] at which k_NF(x) = force: k_NF^-1."""
        p = force / self.force_scale
        if self.model == EXACT:
            u = solve_load(p).u
        elif self.model == RATIONAL_FIT:
            sign = math.copysign(1.0, p)
            u = sign * brentq(lambda a: float(p_fit(a)) - abs(p), 0.0, 0.9, xtol=_XTOL)
        else:
            u = p / 3.0
        return u * self.n_series * self.L

    def stress(self, x: float) -> float:
        """Peak bending stress at the clamp [Pa], Eq. 34: sigma = P (L - dx) (h/2) / I with
        P = (E I/L^2) p(u) per cantilever; dx = w(u) L from the exact elastica for the exact and
        fitted models, dx = 0 for the linear one (Eq. 36). Signed like x."""
        u = float(self.u(x))
        if self.model == EXACT:
            e = solve_deflection(u)
            p, w = e.p, e.w
        elif self.model == RATIONAL_FIT:
            p, w = float(p_fit(u)), w_exact(u)
        else:
            p, w = 3.0 * u, 0.0
        P = self.E * self.I / self.L**2 * p
        return P * self.L * (1.0 - w) * (self.h / 2.0) / self.I

    def work(self, a, b):
        """int_a^b k_NF(s) ds [J], elementwise (40-point Gauss-Legendre, exact for the
        polynomial p of the fast exact model; fast p for the exact model)."""
        a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        a, b = np.atleast_1d(a), np.atleast_1d(b)
        nodes, weights = _GAUSS
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        s = mid[:, None] + half[:, None] * nodes[None, :]
        f = self.spring_force_fast(s.ravel()).reshape(s.shape)
        return half * (f * weights[None, :]).sum(axis=1)

    def potential(self, x):
        """Strain energy V(x) = int_0^x k_NF(s) ds [J]."""
        return self.work(0.0, x)


@dataclass(frozen=True)
class SliderCrank:
    """X_c(theta) = r cos(theta) + sqrt(l^2 - r^2 sin^2 theta); x = X_c(theta0) - X_c(theta)."""

    r: float = 40e-6
    l: float = 160e-6
    theta0: float = math.pi / 6

    def X_c(self, theta: float) -> float:
        return self.r * math.cos(theta) + math.sqrt(self.l**2 - (self.r * math.sin(theta)) ** 2)

    def x_of_theta(self, theta: float) -> float:
        return self.X_c(self.theta0) - self.X_c(theta)

    def x_range(self) -> tuple[float, float]:
        return self.x_of_theta(0.0), self.x_of_theta(math.pi)

    def theta_of_x(self, x: float) -> float:
        """Crank angle in [0, pi] (x monotone in theta there); dead centres beyond the stroke."""
        lo, hi = self.x_range()
        if x <= lo:
            return 0.0
        if x >= hi:
            return math.pi
        return brentq(lambda th: self.x_of_theta(th) - x, 0.0, math.pi, xtol=_XTOL)


# ---------------------------------------------------------------------------------------------
# 4. Dynamics: m x'' + c x' + k_NF(x) = F, F piecewise constant
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Segment:
    """F [N] held on t0 <= t <= t1 [s]."""

    t0: float
    t1: float
    F: float


def reference_trajectory(
    suspension: Suspension,
    m: float,
    c: float,
    segments: list[Segment],
    y0: tuple[float, float],
    t_eval,
    x_scale: float = 1e-6,
    rtol: float = 1e-12,
) -> np.ndarray:
    """(x, v) at the times t_eval (sorted, within the segments), shape (len(t_eval), 2).

    Each segment is integrated separately (DOP853, rtol, atol = rtol * (x_scale, w0 x_scale)),
    so the force is exactly piecewise constant; t_eval points are read from the dense output of
    the segment that contains them.
    """
    t_eval = np.asarray(t_eval, dtype=float)
    out = np.full((len(t_eval), 2), np.nan)
    w0 = math.sqrt(suspension.K0 / m)
    atol = [rtol * x_scale, rtol * x_scale * w0]
    max_step = 0.1 * 2 * math.pi / w0  # keeps trial stages near the trajectory
    y = np.array(y0, dtype=float)

    for seg in segments:
        F = seg.F

        def rhs(_t, s, F=F):
            x, v = s
            spring = float(suspension.spring_force_fast(x))
            return [v, (F - c * v - spring) / m]

        sol = solve_ivp(
            rhs,
            (seg.t0, seg.t1),
            y,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            dense_output=True,
            max_step=max_step,
            first_step=min(max_step, seg.t1 - seg.t0) * 1e-3,
        )
        if sol.status != 0:
            raise RuntimeError(sol.message)
        span = seg.t1 - seg.t0
        inside = (t_eval >= seg.t0 - 1e-9 * span) & (t_eval <= seg.t1 + 1e-9 * span)
        if np.any(inside):
            out[inside] = sol.sol(np.clip(t_eval[inside], seg.t0, seg.t1)).T
        y = sol.y[:, -1]
    return out


def free_vibration_period(
    suspension: Suspension, m: float, x0: float, periods: int = 4, rtol: float = 1e-12
) -> float:
    """Period [s] of the undamped oscillation released from rest at x0, from the zero crossings
    located by DOP853's event finder."""
    w0 = math.sqrt(suspension.K0 / m)
    atol = [rtol * abs(x0), rtol * abs(x0) * w0]

    def rhs(_t, s):
        x, v = s
        return [v, -float(suspension.spring_force_fast(x)) / m]

    def crossing(_t, s):
        return s[0]

    sol = solve_ivp(
        rhs,
        (0.0, (periods + 0.5) * 2 * math.pi / w0),
        [x0, 0.0],
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=crossing,
    )
    t = sol.t_events[0]
    if len(t) < 3:
        raise RuntimeError("too few zero crossings")
    return 2.0 * (t[-1] - t[0]) / (len(t) - 1)


def period_by_quadrature(suspension: Suspension, m: float, amplitude: float) -> float:
    """Period [s] of the undamped oscillation of amplitude A (odd k_NF):
    T = 4 int_0^A dx / sqrt(2 (V(A) - V(x)) / m), with x = A sin(theta) to remove the
    endpoint singularity (Gauss-Legendre in theta)."""
    nodes, weights = legendre.leggauss(80)
    theta = 0.25 * math.pi * (nodes + 1.0)
    x = amplitude * np.sin(theta)
    drop = suspension.work(x, amplitude)  # V(A) - V(x), without cancellation
    integrand = amplitude * np.cos(theta) / np.sqrt(2.0 * drop / m)
    return 4.0 * 0.25 * math.pi * float(np.sum(weights * integrand))
