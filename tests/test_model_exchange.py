"""The plant as a Model Exchange FMU (the same binary and model description as Co-Simulation):
its model description (states x, v, their derivatives, ModelStructure) passes fmpy's validator;
fmpy's ModelExchange simulation with CVode agrees with Co-Simulation on a step response (every
stiffness model) and on case1's force history replayed as an input, to 1e-8 of the peak; the
Model Exchange state machine is the standard's (FMI 2.0.x section 3.2.3, written out below
independently of fmi2/slave/src/state.rs); the derivatives are refused with fmi2Discard beyond
the stiffness model's range; FMU states round-trip through the Model Exchange life cycle; the
controller, Co-Simulation only, refuses to be instantiated for Model Exchange. The actuator is a
Model Exchange FMU too (the coil current its state): CVode agrees with its exact Co-Simulation
step to 1e-9 in every drive, and its state derivative and FMU states are checked.

The harness and its fixtures are tests/fmi2_harness.py.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_model_exchange.py -q
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi2 import (
    fmi2Boolean,
    fmi2CoSimulation,
    fmi2Discard,
    fmi2DoStepStatus,
    fmi2Error,
    fmi2EventInfo,
    fmi2FMUstate,
    fmi2Integer,
    fmi2LastSuccessfulTime,
    fmi2ModelExchange,
    fmi2OK,
    fmi2Real,
    fmi2Status,
    fmi2ValueReference,
    fmi2Warning,
)
from fmpy.validation import validate_fmu

from fmi2_harness import Instance, Library, both, refused, register_live_logger

# CVode's relative tolerance for the comparisons: on a 100 uN step its error is 1.8e-8 of the
# peak at 1e-10, 2.8e-9 at 1e-11 and 4.5e-10 at 1e-12 (the Co-Simulation plant, Taylor steps
# of 20 ns, is exact to 1e-15 there, its tolerance 1e-12 or 1e-9 alike).
ME_TOLERANCE = 1e-12
AGREEMENT = 1e-8  # of the peak


def states(inst: Instance, n: int = 2) -> tuple[int, np.ndarray]:
    x = (fmi2Real * n)()
    return inst.call("fmi2GetContinuousStates", x, n), np.array(x[:])


def derivatives(inst: Instance, n: int = 2) -> tuple[int, np.ndarray]:
    dx = (fmi2Real * n)()
    return inst.call("fmi2GetDerivatives", dx, n), np.array(dx[:])


def set_states(inst: Instance, x) -> int:
    return inst.call("fmi2SetContinuousStates", (fmi2Real * len(x))(*x), len(x))


def to_continuous_time(inst: Instance, params=None) -> None:
    """Set up, initialize, pass through event mode into continuous-time mode."""
    inst.initialize(params)
    info = fmi2EventInfo()
    assert inst.call("fmi2NewDiscreteStates", ctypes.byref(info)) == fmi2OK
    assert not info.newDiscreteStatesNeeded and not info.terminateSimulation
    assert not info.nextEventTimeDefined
    assert inst.call("fmi2EnterContinuousTimeMode") == fmi2OK


@pytest.fixture(autouse=True)
def fmpy_logs_through_a_live_logger():
    register_live_logger()
    yield
    register_live_logger()


@pytest.fixture(scope="module")
def plant_both(plant_fmu, tmp_path_factory) -> Library:
    return both(plant_fmu, tmp_path_factory, "me_plant")


@pytest.fixture
def me(plant_both, make):
    """A factory of Model Exchange instances of the plant."""
    return lambda name="me": make(plant_both, name, fmu_type=fmi2ModelExchange)


# ------------------------------------------------------------------------------------------------
# 1. The model description
# ------------------------------------------------------------------------------------------------


def test_one_model_description_offers_both_interfaces_and_validates(plant_fmu, plant_md):
    assert validate_fmu(plant_fmu) == []
    assert plant_md.modelExchange.modelIdentifier == plant_md.coSimulation.modelIdentifier
    assert plant_md.modelExchange.providesDirectionalDerivative
    assert plant_md.coSimulation.providesDirectionalDerivative
    assert plant_md.numberOfEventIndicators == 0
    ders = [(u.variable.name, u.variable.derivative.name) for u in plant_md.derivatives]
    assert ders == [("der(x)", "x"), ("der(v)", "v")]
    # what each derivative depends on (states and the input) and, at initialization, on
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in plant_md.derivatives}
    assert deps == {"der(x)": ["v"], "der(v)": ["F", "v", "x"]}
    initial = {u.variable.name: {d.name for d in u.dependencies} for u in plant_md.initialUnknowns}
    assert initial["der(x)"] == {"v0"}
    assert initial["der(v)"] == {"F", "m", "c", "E", "I", "L", "n_series", "n_parallel",
                                 "stiffness_model", "stiffness_model_int", "x0", "v0"}
    # outputs depend on the states only: no direct feedthrough from F
    for u in plant_md.outputs:
        assert {d.name for d in u.dependencies} <= {"x", "v"}, u.variable.name


# ------------------------------------------------------------------------------------------------
# 2. Model Exchange agrees with Co-Simulation
# ------------------------------------------------------------------------------------------------


def _peak_error(a, b, name):
    return np.max(np.abs(a[name] - b[name])) / np.max(np.abs(b[name]))


@pytest.mark.parametrize("model", [1, 2, 3], ids=["exact", "rational_fit", "linear"])
@pytest.mark.parametrize("force", [60e-6, 300e-6], ids=["in-stroke", "large"])
def test_a_step_response_agrees_with_co_simulation(plant_fmu, model, force):
    """60 uN swings the shuttle to 40 um and back, the crank away from its dead centres; 300 uN
    to 92 um, past the crank's stroke (where theta rests at a dead centre, and near which
    dtheta/dx grows without bound: theta is compared on the first only)."""
    F = np.array([(0.0, force), (3e-5, force)], dtype=[("time", float), ("F", float)])
    kw = dict(stop_time=3e-5, output_interval=2e-8, input=F,
              start_values={"stiffness_model": model})
    cs = simulate_fmu(plant_fmu, fmi_type="CoSimulation", relative_tolerance=1e-12, **kw)
    me = simulate_fmu(plant_fmu, fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=ME_TOLERANCE, **kw)
    assert np.array_equal(me["time"], cs["time"])
    names = ("x", "v", "theta", "F_spring", "u_beam", "sigma")
    for name in names if force < 100e-6 else names[:2] + names[3:]:
        err = _peak_error(me, cs, name)
        assert err < AGREEMENT, f"{name}: {err:.2e} of the peak"
    assert np.max(cs["x"]) > (35e-6 if force < 100e-6 else 90e-6)


def test_case1_force_history_replayed_agrees_with_co_simulation(plant_fmu, controller_fmu):
    from cosim.master import run_case

    closed = run_case("cases/case1.json", plant_fmu, controller_fmu)  # 120 us, 6000 steps
    register_live_logger()  # run_case registered its logger with fmpy's proxy
    assert closed.ok, closed.summary()
    t, x_cs, v_cs = closed.time, closed.plant["x"], closed.plant["v"]
    F = closed.controller["F"]  # read at t_k, held over [t_k, t_k+1]
    n = len(t) - 1
    # The force as fmpy replays an input: linear between samples, a jump where a time repeats,
    # so each held value is a flat segment [t_k, t_k+1] with events at the ends.
    rows = [(t[0], F[0])]
    for k in range(n):
        rows += [(t[k], F[k]), (t[k + 1], F[k])]
    signal = np.array(rows[1:], dtype=[("time", float), ("F", float)])
    plant_params = {k: v for k, v in closed.case["plant"].items()}
    me = simulate_fmu(plant_fmu, fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=ME_TOLERANCE, stop_time=t[-1],
                      output_interval=t[1] - t[0], input=signal, start_values=plant_params)
    # the samples at the communication points (events add samples at the same times)
    _, last = np.unique(me["time"], return_index=True)
    x_me = np.interp(t, me["time"][last], me["x"][last])
    v_me = np.interp(t, me["time"][last], me["v"][last])
    ex = np.max(np.abs(x_me - x_cs)) / np.max(np.abs(x_cs))
    ev = np.max(np.abs(v_me - v_cs)) / np.max(np.abs(v_cs))
    assert ex < AGREEMENT and ev < AGREEMENT, (ex, ev)
    assert np.max(np.abs(x_cs)) > 30e-6


# ------------------------------------------------------------------------------------------------
# 3. The Model Exchange state machine
# ------------------------------------------------------------------------------------------------

# FMI 2.0.x section 3.2.3, "Model Exchange: calling sequence" (the same masks as the Modelica
# Association's Reference FMUs), written here independently of fmi2/slave/src/state.rs. The
# states a Model Exchange instance of these models reaches from outside; fmi2Fatal only after
# a caught panic, and the error state never.
I, INIT, EVENT, CONT, TERM = (
    "instantiated", "initializationMode", "eventMode", "continuousTimeMode", "terminated",
)
ME_STATES = (I, INIT, EVENT, CONT, TERM)
EVERY = set(ME_STATES)
READ = {INIT, EVENT, CONT, TERM}
ME_STANDARD = {
    "fmi2SetDebugLogging": EVERY,
    "fmi2SetupExperiment": {I},
    "fmi2EnterInitializationMode": {I},
    "fmi2ExitInitializationMode": {INIT},
    "fmi2Terminate": {EVENT, CONT},
    "fmi2Reset": EVERY,
    "fmi2GetReal": READ,
    "fmi2GetInteger": READ,
    "fmi2SetReal": {I, INIT, EVENT, CONT},  # F, a continuous input
    "fmi2SetInteger": {I, INIT, EVENT},
    "fmi2GetFMUstate": EVERY,
    "fmi2SetFMUstate": EVERY,
    "fmi2GetDirectionalDerivative": READ,
    "fmi2EnterEventMode": {EVENT, CONT},
    "fmi2NewDiscreteStates": {EVENT},
    "fmi2EnterContinuousTimeMode": {EVENT},
    "fmi2CompletedIntegratorStep": {CONT},
    "fmi2SetTime": {EVENT, CONT},
    "fmi2SetContinuousStates": {CONT},
    "fmi2GetEventIndicators": {INIT, EVENT, CONT, TERM},
    "fmi2GetContinuousStates": {INIT, EVENT, CONT, TERM},
    "fmi2GetDerivatives": {EVENT, CONT, TERM},
    "fmi2GetNominalsOfContinuousStates": {I, EVENT, CONT, TERM},
    # Co-Simulation's own functions belong to no Model Exchange state
    "fmi2DoStep": set(),
    "fmi2GetRealStatus": set(),
    "fmi2SetRealInputDerivatives": set(),
}


def build(me, target: str) -> Instance:
    inst = me(f"in-{target}")
    if target != I:
        assert inst.setup() == fmi2OK
        assert inst.call("fmi2EnterInitializationMode") == fmi2OK
    if target in (EVENT, CONT, TERM):
        assert inst.call("fmi2ExitInitializationMode") == fmi2OK
    if target == CONT:
        assert inst.call("fmi2EnterContinuousTimeMode") == fmi2OK
    if target == TERM:
        assert inst.call("fmi2Terminate") == fmi2OK
    assert inst.state() == target
    return inst


def invoke(inst: Instance, function: str, snapshot) -> int:
    vr = lambda name: (fmi2ValueReference * 1)(inst.vr(name))  # noqa: E731
    two = (fmi2Real * 2)()
    if function == "fmi2SetDebugLogging":
        return inst.categories("logStatusError")
    if function == "fmi2SetupExperiment":
        return inst.setup()
    if function in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                    "fmi2Terminate", "fmi2Reset", "fmi2EnterEventMode",
                    "fmi2EnterContinuousTimeMode"):
        return inst.call(function)
    if function == "fmi2GetReal":
        return inst.call(function, vr("x"), 1, (fmi2Real * 1)())
    if function == "fmi2GetInteger":
        return inst.call(function, vr("n_series"), 1, (fmi2Integer * 1)())
    if function == "fmi2SetReal":
        return inst.call(function, vr("F"), 1, (fmi2Real * 1)(1e-6))
    if function == "fmi2SetInteger":
        return inst.call(function, None, 0, None)
    if function == "fmi2GetFMUstate":
        s = fmi2FMUstate()
        status = inst.call(function, ctypes.byref(s))
        if s.value:
            inst.free_state(s)
        return status
    if function == "fmi2SetFMUstate":
        return inst.call(function, snapshot)
    if function == "fmi2GetDirectionalDerivative":
        out = (fmi2Real * 1)()
        return inst.call(function, vr("der(v)"), 1, vr("x"), 1, (fmi2Real * 1)(1.0), out)
    if function == "fmi2NewDiscreteStates":
        return inst.call(function, ctypes.byref(fmi2EventInfo()))
    if function == "fmi2CompletedIntegratorStep":
        e, t = fmi2Boolean(), fmi2Boolean()
        return inst.call(function, 1, ctypes.byref(e), ctypes.byref(t))
    if function == "fmi2SetTime":
        return inst.call(function, 1e-9)
    if function == "fmi2SetContinuousStates":
        return inst.call(function, (fmi2Real * 2)(1e-6, 0.0), 2)
    if function == "fmi2GetEventIndicators":
        return inst.call(function, None, 0)
    if function in ("fmi2GetContinuousStates", "fmi2GetDerivatives",
                    "fmi2GetNominalsOfContinuousStates"):
        return inst.call(function, two, 2)
    if function == "fmi2DoStep":
        return inst.step(0.0, 2e-8)
    if function == "fmi2GetRealStatus":
        return inst.call(function, fmi2LastSuccessfulTime, ctypes.byref(fmi2Real()))
    if function == "fmi2SetRealInputDerivatives":
        return inst.call(function, vr("F"), 1, (fmi2Integer * 1)(1), (fmi2Real * 1)(0.0))
    raise KeyError(function)


@pytest.mark.parametrize("state", ME_STATES)
def test_every_function_is_accepted_exactly_where_the_standard_allows_it(me, state):
    donor = build(me, CONT)
    snapshot = donor.get_state()  # an FMU state of another Model Exchange instance
    problems = []
    for function, legal_in in ME_STANDARD.items():
        inst = build(me, state)
        n = inst.mark()
        status = invoke(inst, function, snapshot)
        lines = [l.message for l in inst.lines(n)]
        refusal = f"{function}: not allowed in state {state}"
        state_refused = any(refusal in m for m in lines)
        if state in legal_in:
            if state_refused or status not in (fmi2OK, fmi2Warning):
                problems.append(f"{function} in {state}: {status}, {lines}")
        elif status != fmi2Error or not state_refused:
            problems.append(f"{function} in {state}: status {status}, log {lines}; forbidden")
        elif inst.state() != state:
            problems.append(f"{function} refused in {state} but moved it to {inst.state()}")
        inst.free()
    assert not problems, "\n".join(problems)


def test_a_co_simulation_instance_refuses_the_model_exchange_functions(plant_both, make):
    cs = make(plant_both)
    cs.initialize()
    n = cs.mark()
    refused(cs, cs.call("fmi2SetTime", 1e-9), n, "fmi2SetTime: not allowed in state stepComplete",
            "Co-Simulation instance")
    n = cs.mark()
    refused(cs, cs.call("fmi2GetDerivatives", (fmi2Real * 2)(), 2), n,
            "fmi2GetDerivatives: not allowed in state stepComplete")
    assert cs.state() == "stepComplete"


def test_the_event_iteration_ends_at_once_and_the_integrator_step_asks_for_nothing(me):
    inst = me()
    inst.initialize()
    info = fmi2EventInfo(1, 1, 1, 1, 1, 5.0)
    assert inst.call("fmi2NewDiscreteStates", ctypes.byref(info)) == fmi2OK
    assert (info.newDiscreteStatesNeeded, info.terminateSimulation,
            info.nominalsOfContinuousStatesChanged, info.valuesOfContinuousStatesChanged,
            info.nextEventTimeDefined) == (0, 0, 0, 0, 0)
    assert inst.call("fmi2EnterContinuousTimeMode") == fmi2OK
    event, terminate = fmi2Boolean(1), fmi2Boolean(1)
    assert inst.call("fmi2CompletedIntegratorStep", 1, ctypes.byref(event),
                     ctypes.byref(terminate)) == fmi2OK
    assert (event.value, terminate.value) == (0, 0)
    # nominals: the scale of the motion, not 1
    nominal = (fmi2Real * 2)()
    assert inst.call("fmi2GetNominalsOfContinuousStates", nominal, 2) == fmi2OK
    assert 1e-6 < nominal[0] < 1e-3 and 1.0 < nominal[1] < 1e3, nominal[:]


def test_wrong_sizes_times_and_values_are_refused_with_a_line(me):
    inst = me()
    to_continuous_time(inst)
    for function, args, fragment in [
        ("fmi2SetContinuousStates", ((fmi2Real * 3)(0, 0, 0), 3), "nx = 3"),
        ("fmi2GetDerivatives", ((fmi2Real * 1)(), 1), "nx = 1"),
        ("fmi2GetEventIndicators", ((fmi2Real * 1)(), 1), "numberOfEventIndicators = 0"),
        ("fmi2SetContinuousStates", ((fmi2Real * 2)(float("nan"), 0), 2), "'x' = NaN"),
        ("fmi2SetContinuousStates", ((fmi2Real * 2)(0, float("inf")), 2), "'v' = inf"),
        ("fmi2SetTime", (float("nan"),), "not a time"),
        ("fmi2SetTime", (-1.0,), "before startTime"),
        ("fmi2GetContinuousStates", (None, 2), "NULL"),
    ]:
        n = inst.mark()
        refused(inst, inst.call(function, *args), n, function, fragment)
    assert inst.state() == CONT
    assert states(inst)[1].tolist() == [0.0, 0.0]
    # a discrete change of a parameter is refused in continuous-time mode
    n = inst.mark()
    refused(inst, inst.set("c", 2e-7), n, "fmi2SetReal", "'c'")


# ------------------------------------------------------------------------------------------------
# 4. The stiffness range, as in Co-Simulation
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model, u_limit", [(1, 0.95), (2, 0.90), (3, 0.95)],
                         ids=["exact", "rational_fit", "linear"])
def test_derivatives_beyond_the_stiffness_range_are_discarded_with_a_line(me, model, u_limit):
    inst = me()
    to_continuous_time(inst, {"stiffness_model": model})
    x_limit = u_limit * 4 * 125e-6
    assert set_states(inst, [0.999 * x_limit, 0.5]) == fmi2OK
    status, dx = derivatives(inst)
    assert status == fmi2OK and np.all(np.isfinite(dx)) and dx[1] < 0
    assert set_states(inst, [1.001 * x_limit, 0.5]) == fmi2OK
    n = inst.mark()
    status, _ = derivatives(inst)
    assert status == fmi2Discard
    lines = [l.message for l in inst.lines(n)]
    assert any("fmi2GetDerivatives" in m and "x = " in m and "bound" in m for m in lines), lines
    assert inst.state() == CONT  # the integrator retries with a smaller step
    assert set_states(inst, [-0.5 * x_limit, 0.0]) == fmi2OK
    assert derivatives(inst)[0] == fmi2OK


# fmpy's CVode right-hand side raises inside a ctypes callback when fmi2GetDerivatives discards;
# Python reports that as an unraisable exception before CVode gives up, which is fmpy's way.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_fmpy_stops_cleanly_where_the_force_drives_the_shuttle_out_of_range(plant_fmu):
    """10 mN drives the shuttle past the stiffness range: the derivative call discards with a
    log line naming x and the bound, and CVode stops there instead of integrating on."""
    F = np.array([(0.0, 1e-2), (1e-5, 1e-2)], dtype=[("time", float), ("F", float)])
    lines = []
    with pytest.raises(RuntimeError, match="CVode"):
        simulate_fmu(plant_fmu, fmi_type="ModelExchange", solver="CVode", stop_time=1e-5,
                     output_interval=1e-8, input=F, relative_tolerance=1e-8, debug_logging=True,
                     logger=lambda env, name, status, category, message: lines.append((category, message)))
    discards = [m.decode() for c, m in lines if c == b"logStatusDiscard"]
    assert discards and all("fmi2GetDerivatives" in m and "x = " in m and "bound" in m for m in discards), discards


# ------------------------------------------------------------------------------------------------
# 5. FMU states in the Model Exchange life cycle
# ------------------------------------------------------------------------------------------------


def test_fmu_states_round_trip_in_model_exchange(me, plant_both, make):
    inst = me()
    to_continuous_time(inst)
    assert inst.set("F", 200e-6) == fmi2OK
    assert inst.call("fmi2SetTime", 3e-6) == fmi2OK
    assert set_states(inst, [12e-6, -0.7]) == fmi2OK
    saved = inst.get_state()
    data = inst.serialize(saved)
    _, dx_saved = derivatives(inst)
    # move on, then back
    assert inst.call("fmi2SetTime", 5e-6) == fmi2OK
    assert set_states(inst, [30e-6, 1.5]) == fmi2OK
    assert inst.call("fmi2EnterEventMode") == fmi2OK
    assert inst.set("F", 0.0) == fmi2OK
    assert inst.set_state(saved) == fmi2OK
    assert inst.state() == CONT
    assert states(inst)[1].tolist() == [12e-6, -0.7]
    assert derivatives(inst)[1].tolist() == dx_saved.tolist()
    # in another Model Exchange instance, from the bytes
    other = me("other")
    status, s = other.deserialize(data)
    assert status == fmi2OK and other.set_state(s) == fmi2OK
    assert other.state() == CONT and states(other)[1].tolist() == [12e-6, -0.7]
    assert other.serialize(other.get_state()) == data
    # a state of a Co-Simulation instance is no state of a Model Exchange one, and back
    cs = make(plant_both, "cs")
    cs.initialize()
    cs_state = cs.get_state()
    n = inst.mark()
    refused(inst, inst.set_state(cs_state), n, "fmi2SetFMUstate", "Co-Simulation instance")
    n = cs.mark()
    status, s = cs.deserialize(data)
    assert status == fmi2OK
    refused(cs, cs.set_state(s), n, "fmi2SetFMUstate", "Model Exchange instance")
    assert cs.state() == "stepComplete" and inst.state() == CONT


def test_a_state_saved_beyond_the_range_restores_as_it_was(me):
    """An integrator may leave the range on a trial step and a master save the FMU state
    there: it restores, and the derivatives are refused there again."""
    inst = me()
    to_continuous_time(inst)
    beyond = [1.01 * 0.95 * 4 * 125e-6, 0.2]
    assert set_states(inst, beyond) == fmi2OK
    saved = inst.get_state()
    assert set_states(inst, [0.0, 0.0]) == fmi2OK
    assert inst.set_state(saved) == fmi2OK
    assert states(inst)[1].tolist() == beyond
    assert derivatives(inst)[0] == fmi2Discard


def test_reset_returns_a_model_exchange_instance_to_instantiated(me):
    inst = me()
    to_continuous_time(inst)
    assert set_states(inst, [5e-6, 0.1]) == fmi2OK
    assert inst.call("fmi2Reset") == fmi2OK
    assert inst.state() == I
    to_continuous_time(inst)
    assert states(inst)[1].tolist() == [0.0, 0.0]


# ------------------------------------------------------------------------------------------------
# 6. Instantiation
# ------------------------------------------------------------------------------------------------


def test_model_exchange_is_refused_for_the_controller_which_does_not_export_its_functions(
        controller_lib, make):
    """The controller offers Co-Simulation only: fmi2Instantiate refuses fmi2ModelExchange with a
    line saying so, and its binary does not carry the Model Exchange functions (a master that
    wanted them would not load it as an ME FMU)."""
    with pytest.raises(AssertionError, match="offers Co-Simulation only"):
        Instance(controller_lib, "me", fmu_type=fmi2ModelExchange)
    with pytest.raises(AssertionError, match="neither fmi2ModelExchange"):
        Instance(controller_lib, "bad", fmu_type=7)
    dll = controller_lib.api.dll
    for function in ("fmi2SetTime", "fmi2EnterEventMode", "fmi2GetDerivatives"):
        assert not hasattr(dll, function), function
    c = make(controller_lib)
    c.initialize()
    assert c.state() == "stepComplete"


def test_model_exchange_instances_and_co_simulation_instances_coexist(plant_both, make):
    a = make(plant_both, "a", fmu_type=fmi2ModelExchange)
    b = make(plant_both, "b", fmu_type=fmi2CoSimulation)
    to_continuous_time(a)
    b.initialize()
    assert b.step(0.0, 2e-8) == fmi2OK
    assert a.state() == CONT and b.state() == "stepComplete"
    n = a.mark()
    refused(a, a.call("fmi2GetStatus", fmi2DoStepStatus, ctypes.byref(fmi2Status())), n,
            "fmi2GetStatus: not allowed in state continuousTimeMode")


# ------------------------------------------------------------------------------------------------
# 7. The actuator as a Model Exchange FMU
# ------------------------------------------------------------------------------------------------

R_COIL, TAU, K_F = 10.0, 1e-6, 0.01  # the actuator's defaults (L/R = 1 us)


def test_the_actuator_offers_model_exchange_with_the_current_as_its_state(actuator_fmu, actuator_md):
    assert validate_fmu(actuator_fmu) == []
    assert actuator_md.modelExchange.modelIdentifier == actuator_md.coSimulation.modelIdentifier
    assert actuator_md.numberOfEventIndicators == 0
    ders = [(u.variable.name, u.variable.derivative.name) for u in actuator_md.derivatives]
    assert ders == [("der(i)", "i")]
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in actuator_md.derivatives}
    assert deps == {"der(i)": ["F_cmd", "V_cmd", "i", "v"]}
    # the force and the current still depend on no input: no algebraic loop in Model Exchange either
    outputs = {u.variable.name: [d.name for d in u.dependencies] for u in actuator_md.outputs}
    assert outputs["F"] == outputs["i"] == []


def _actuator_inputs(v_cmd=0.0, f_cmd=0.0, v=0.0):
    return np.array([(0.0, v_cmd, f_cmd, v), (1e-5, v_cmd, f_cmd, v)],
                    dtype=[("time", float), ("V_cmd", float), ("F_cmd", float), ("v", float)])


@pytest.mark.parametrize("start, inputs, i_end", [
    ({"drive": 2}, _actuator_inputs(v_cmd=1.0), 1.0 / R_COIL),
    ({"drive": 2}, _actuator_inputs(v_cmd=1.0, v=20.0), (1.0 - K_F * 20.0) / R_COIL),  # back-EMF
    ({"drive": 2, "V_max": 0.5}, _actuator_inputs(v_cmd=1.0), 0.5 / R_COIL),  # the supply's limit
    ({"drive": 1}, _actuator_inputs(f_cmd=1e-3), 1e-3 / K_F),  # the current amplifier
    ({"drive": 1, "V_max": 2.0}, _actuator_inputs(f_cmd=1e-3, v=5.0), 1e-3 / K_F),  # amplifier, saturated
], ids=["voltage", "back-emf", "clamped", "amplifier", "amplifier-saturated"])
def test_the_actuators_model_exchange_agrees_with_its_exact_co_simulation(actuator_fmu, start, inputs, i_end):
    """CVode on the coil's equation against the Co-Simulation step, which is exact (piecewise
    exponentials, the switch at the supply limit in closed form): 1e-9 of the final current at
    rtol 1e-12, whatever the drive. A voltage step's current is the first-order response
    (V - K_f v)/R (1 - exp(-t/tau)); command_delay counts communication points, of which Model
    Exchange has none: one_step gives the same motion there."""
    kw = dict(stop_time=8e-6, output_interval=2e-8, input=inputs, output=["i", "F", "V"])
    cs = simulate_fmu(actuator_fmu, fmi_type="CoSimulation", start_values=start, **kw)
    me = simulate_fmu(actuator_fmu, fmi_type="ModelExchange", solver="CVode", relative_tolerance=ME_TOLERANCE,
                      start_values=start, **kw)
    assert np.array_equal(me["time"], cs["time"])
    for name in ("i", "F", "V"):
        assert np.max(np.abs(me[name] - cs[name])) <= 1e-9 * np.max(np.abs(cs[name])), name
    assert cs["i"][-1] == pytest.approx(i_end, rel=1e-3)
    if start == {"drive": 2}:
        v = inputs["v"][0]
        exact = (1.0 - K_F * v) / R_COIL * (1.0 - np.exp(-cs["time"] / TAU))
        assert np.max(np.abs(cs["i"] - exact)) <= 1e-13
    delayed = simulate_fmu(actuator_fmu, fmi_type="ModelExchange", solver="CVode",
                           relative_tolerance=ME_TOLERANCE, start_values={**start, "command_delay": 2}, **kw)
    assert np.array_equal(delayed["i"], me["i"])


@pytest.fixture(scope="module")
def actuator_both(actuator_fmu, tmp_path_factory) -> Library:
    return both(actuator_fmu, tmp_path_factory, "me_actuator")


def test_the_actuators_state_derivative_and_fmu_state_in_model_exchange(actuator_both, make):
    inst = make(actuator_both, "coil", fmu_type=fmi2ModelExchange)
    to_continuous_time(inst, {"drive": 2, "i0": 0.02})
    assert states(inst, 1)[1].tolist() == [0.02]
    assert inst.set("V_cmd", 1.0) == fmi2OK and inst.set("v", 3.0) == fmi2OK
    assert set_states(inst, [0.05]) == fmi2OK
    status, dx = derivatives(inst, 1)
    assert status == fmi2OK and dx[0] == pytest.approx((1.0 - R_COIL * 0.05 - K_F * 3.0) / 1e-5, rel=1e-14)
    nominal = (fmi2Real * 1)()
    assert inst.call("fmi2GetNominalsOfContinuousStates", nominal, 1) == fmi2OK and nominal[0] == 1.0  # V_max / R
    saved = inst.get_state()
    assert set_states(inst, [-0.3]) == fmi2OK and inst.set("V_cmd", -2.0) == fmi2OK
    assert inst.set_state(saved) == fmi2OK
    assert states(inst, 1)[1].tolist() == [0.05] and derivatives(inst, 1)[1].tolist() == dx.tolist()
    # a Co-Simulation instance of the same binary refuses the Model Exchange functions
    cs = make(actuator_both, "cs")
    cs.initialize()
    n = cs.mark()
    refused(cs, derivatives(cs, 1)[0], n, "fmi2GetDerivatives")
