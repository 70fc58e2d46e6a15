"""The oracle the plant tests compare with (tests/elastica_reference.py: elliptic-integral
elastica, k_NF of the three stiffness models, DOP853 references at rtol 1e-12), against the
tables of docs/physics.md (§1.5, §2, §3.3) and its own identities: no FMU is involved.

Run: .venv/bin/python -m pytest tests/test_elastica_reference.py -q
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import elastica_reference as ref
from plant_harness import M_DEFAULT
from plant_oracle import FAST_EXACT, MODELS, suspension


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
