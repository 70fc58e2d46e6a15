"""The plant's directional derivatives (providesDirectionalDerivative="true" in Model Exchange
and Co-Simulation), through fmpy's getDirectionalDerivative: the partials of the state
derivatives der(x), der(v) and of the outputs x, v, theta, F_spring, u_beam, sigma with respect
to the states x, v and the input F agree with central finite differences of the same FMU at
states spread over the range of each stiffness model (exact, rational_fit, linear); a
Co-Simulation instance gives the same partials at its current state; a value reference that is
no output, derivative, state or input is refused with a line naming it.

Build first: ./build_fmu.sh.
Run: .venv/bin/python -m pytest tests/test_directional_derivatives.py -q
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2ModelExchange, fmi2Real, fmi2ValueReference

from fmi2_harness import both, refused, register_live_logger

UNKNOWNS = ("der(x)", "der(v)", "x", "v", "theta", "F_spring", "u_beam", "sigma")
KNOWNS = ("x", "v", "F")
# The paper's suspension: 4 cantilevers of 125 um in series; u_limit 0.95 (exact, linear) and
# 0.90 (the fit, below its pole).
SPAN = 4 * 125e-6
U_LIMIT = {1: 0.95, 2: 0.90, 3: 0.95}
MODELS = [1, 2, 3]
IDS = ["exact", "rational_fit", "linear"]
# Relative agreement asked of the exact partials against the finite differences: measured
# below 1e-10 of each partial's scale, except where the differences straddle a kink of the
# second derivative (2.4e-7 for the rational fit at x = 0, where its odd extension has one in
# d2k/dx2; the ends of the elastica table's pieces, whose slopes differ by ~1e-7).
AGREE = 1e-6


@pytest.fixture(autouse=True)
def fmpy_logs_through_a_live_logger():
    """See fmi2_harness.register_live_logger: fmpy's instances log through its one proxy."""
    register_live_logger()
    yield
    register_live_logger()


@pytest.fixture(scope="module")
def md(plant_fmu):
    return read_model_description(plant_fmu)


@pytest.fixture(scope="module")
def unzipdir(plant_fmu, tmp_path_factory):
    return extract(plant_fmu, str(tmp_path_factory.mktemp("dd_plant")))


class ME:
    """A Model Exchange instance in continuous-time mode, with the helpers the checks need."""

    def __init__(self, md, unzipdir, model: int):
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.modelExchange.modelIdentifier,
                             instanceName=f"dd{model}")
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.setInteger([self.vr["stiffness_model"]], [model])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def at(self, x: float, v: float, F: float) -> None:
        self.fmu.fmi2SetContinuousStates(self.fmu.component, (fmi2Real * 2)(x, v), 2)
        self.fmu.setReal([self.vr["F"]], [F])

    def values(self) -> np.ndarray:
        """Every unknown at the current state: the derivatives, then the outputs."""
        dx = (fmi2Real * 2)()
        self.fmu.fmi2GetDerivatives(self.fmu.component, dx, 2)
        outs = self.fmu.getReal([self.vr[n] for n in UNKNOWNS[2:]])
        return np.array(list(dx) + list(outs))

    def jacobian(self) -> np.ndarray:
        """J[i, j] = d unknown_i / d known_j, one getDirectionalDerivative per known."""
        u = [self.vr[n] for n in UNKNOWNS]
        cols = [self.fmu.getDirectionalDerivative(u, [self.vr[k]], [1.0]) for k in KNOWNS]
        return np.array(cols).T

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def finite_differences(me: ME, x: float, v: float, F: float, steps) -> np.ndarray:
    """Central differences (4th order) of every unknown in x, v and F."""
    base = np.array([x, v, F])
    cols = []
    for j, h in enumerate(steps):
        def f(d):
            p = base.copy()
            p[j] += d * h
            me.at(*p)
            return me.values()
        cols.append((8 * (f(1) - f(-1)) - (f(2) - f(-2))) / (12 * h))
    me.at(x, v, F)
    return np.array(cols).T


def states(model: int):
    """States spread over the model's range (both signs, up to 97 % of it), with velocities
    and forces of the size the motion has."""
    x_limit = U_LIMIT[model] * SPAN
    xs = np.concatenate([np.linspace(-0.97, 0.97, 15), [0.013, -0.21]]) * x_limit
    rng = np.random.default_rng(model)
    return [(x, rng.uniform(-40, 40), rng.uniform(-1e-3, 1e-3)) for x in xs]


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_partials_agree_with_central_differences_over_the_range(md, unzipdir, model):
    me = ME(md, unzipdir, model)
    x_limit = U_LIMIT[model] * SPAN
    # the crank's stroke (r = 40 um, l = 160 um, theta0 = 30 deg): theta has a kink at its ends
    r, l, th0 = 40e-6, 160e-6, np.pi / 6
    xc0 = r * np.cos(th0) + np.sqrt(l**2 - (r * np.sin(th0)) ** 2)
    stroke = (xc0 - (l + r), xc0 - (l - r))
    steps = (1e-6 * x_limit, 1e-6 * 40.0, 1e-6 * 1e-3)
    worst = {}
    try:
        for x, v, F in states(model):
            me.at(x, v, F)
            J = me.jacobian()
            D = finite_differences(me, x, v, F, steps)
            assert np.all(np.isfinite(J)), (x, J)
            for i, name in enumerate(UNKNOWNS):
                if name == "theta" and min(abs(x - stroke[0]), abs(x - stroke[1])) < 3 * steps[0]:
                    continue  # the differences straddle the dead centre
                # scale of the row: the largest partial, floored by the value over the range
                scale = max(np.max(np.abs(J[i])), np.max(np.abs(D[i])), 1e-300)
                err = np.max(np.abs(J[i] - D[i])) / scale
                worst[name] = max(worst.get(name, 0.0), err)
                assert err < AGREE, f"{name} at x = {x:.4e}: exact {J[i]}, differences {D[i]}"
        # the structure: der(x) = v, x and v are states, F enters der(v) alone, as 1/m
        me.at(1e-5, 0.3, 1e-4)
        J = me.jacobian()
        assert J[0].tolist() == [0.0, 1.0, 0.0]
        assert J[2].tolist() == [1.0, 0.0, 0.0] and J[3].tolist() == [0.0, 1.0, 0.0]
        assert J[1, 2] == 1.0 / 4.025e-12 and J[1, 1] == -1e-7 / 4.025e-12
        assert np.all(J[4:, 1:] == 0.0)
    finally:
        me.free()
    print(f"stiffness model {model}: worst relative error {max(worst.values()):.1e}", worst)


def test_a_seed_vector_combines_the_partials_linearly(md, unzipdir):
    me = ME(md, unzipdir, 1)
    try:
        me.at(-120e-6, 3.0, 2e-4)
        J = me.jacobian()
        u = [me.vr[n] for n in UNKNOWNS]
        seed = [0.5, -2.0, 7.0]
        got = np.array(me.fmu.getDirectionalDerivative(u, [me.vr[k] for k in KNOWNS], seed))
        assert np.allclose(got, J @ np.array(seed), rtol=1e-15, atol=0)
    finally:
        me.free()


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_co_simulation_gives_the_partials_of_its_current_state(md, unzipdir, model):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    cs = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                   modelIdentifier=md.coSimulation.modelIdentifier, instanceName="cs")
    cs.instantiate()
    cs.setupExperiment(startTime=0.0)
    cs.setInteger([vr["stiffness_model"]], [model])
    cs.enterInitializationMode()
    cs.exitInitializationMode()
    cs.setReal([vr["F"]], [250e-6])
    for k in range(150):
        cs.doStep(k * 2e-8, 2e-8)
    x, v = cs.getReal([vr["x"], vr["v"]])
    outputs = [vr[n] for n in UNKNOWNS[2:]]
    J_cs = np.array([cs.getDirectionalDerivative(outputs, [vr[k]], [1.0]) for k in KNOWNS]).T
    me = ME(md, unzipdir, model)
    try:
        me.at(x, v, 250e-6)
        J_me = me.jacobian()
    finally:
        me.free()
    assert np.array_equal(J_cs, J_me[2:]), (J_cs, J_me[2:])
    assert abs(x) > 10e-6
    cs.terminate()
    cs.freeInstance()


@pytest.fixture(scope="module")
def plant_both(plant_fmu, tmp_path_factory):
    return both(plant_fmu, tmp_path_factory, "dd_both")


def test_what_is_no_unknown_or_known_is_refused_with_a_line(plant_both, make):
    inst = make(plant_both, "dd", fmu_type=fmi2ModelExchange)
    inst.initialize()
    vr = inst.vr

    def dd(unknowns, knowns, seeds=None):
        u = (fmi2ValueReference * len(unknowns))(*unknowns)
        k = (fmi2ValueReference * len(knowns))(*knowns)
        s = (fmi2Real * len(knowns))(*(seeds or [1.0] * len(knowns)))
        return inst.call("fmi2GetDirectionalDerivative", u, len(unknowns), k, len(knowns), s,
                         (fmi2Real * len(unknowns))())

    for unknowns, knowns, seeds, fragments in [
        ([vr("m")], [vr("x")], None, ("unknown 'm'", "neither an output nor a state derivative")),
        ([vr("F")], [vr("x")], None, ("unknown 'F'",)),
        ([vr("theta")], [vr("c")], None, ("known 'c'", "neither a continuous state nor an input")),
        ([vr("theta")], [vr("sigma")], None, ("known 'sigma'",)),
        ([999], [vr("x")], None, ("unknown value reference 999",)),
        ([vr("x")], [1000], None, ("unknown value reference 1000",)),
        ([vr("x")], [vr("n_series")], None, ("'n_series', a Integer variable",)),
        ([vr("der(v)")], [vr("x")], [float("nan")], ("seed of 'x'", "not a finite number")),
    ]:
        n = inst.mark()
        refused(inst, dd(unknowns, knowns, seeds), n, "fmi2GetDirectionalDerivative", *fragments)
    assert inst.state() == "eventMode"


def test_the_controller_provides_no_directional_derivatives(controller_fmu, tmp_path):
    md = read_model_description(controller_fmu)
    assert not md.coSimulation.providesDirectionalDerivative and md.modelExchange is None
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(controller_fmu, str(tmp_path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with pytest.raises(FMICallException):
        s.getDirectionalDerivative([vr["F"]], [vr["x"]], [1.0])
    s.terminate()
    s.freeInstance()
