"""The C entry points of both FMUs beyond the life cycle and the variables: the version and
platform strings, a NULL instance and NULL arrays (refused without a crash), and a log category
that the model description does not declare (refused with a line listing the declared ones).

The harness and its fixtures are tests/fmi2_harness.py.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_robustness_c_api.py -q
"""

from __future__ import annotations

from fmpy.fmi2 import fmi2Error, fmi2True

from fmi2_harness import H, refused


def test_unknown_log_category_is_refused_with_the_declared_ones(lib, make):
    inst = make(lib)
    n = inst.mark()
    message = refused(inst, inst.categories("logStatusError", "logEverything"), n,
                      "fmi2SetDebugLogging", "'logEverything'")
    declared = [c.name for c in lib.md.logCategories]
    assert len(declared) == 4 and all(c in message for c in declared), message
    assert inst.state() == "instantiated"
    # errors are still logged afterwards
    n = inst.mark()
    refused(inst, inst.step(0.0, H), n, "fmi2DoStep")


def test_platform_and_version(lib):
    assert lib.api.fmi2GetVersion() == b"2.0"
    assert lib.api.fmi2GetTypesPlatform() == b"default"


def test_null_component_and_null_arrays_are_refused_without_a_crash(lib, make):
    raw = lib.api._functions  # the bare C functions, without fmpy's status check
    assert raw["fmi2DoStep"](None, 0.0, H, fmi2True) == fmi2Error
    assert raw["fmi2EnterInitializationMode"](None) == fmi2Error
    assert raw["fmi2GetReal"](None, None, 0, None) == fmi2Error
    raw["fmi2FreeInstance"](None)  # must not crash
    # NULL arrays with n > 0 are refused with a line
    inst = make(lib)
    inst.initialize()
    for function in ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger",
                     "fmi2GetBoolean", "fmi2SetBoolean", "fmi2GetString", "fmi2SetString"):
        n = inst.mark()
        refused(inst, inst.call(function, None, 1, None), n, function, "NULL")
    n = inst.mark()
    refused(inst, inst.call("fmi2GetFMUstate", None), n, "fmi2GetFMUstate", "NULL")
    n = inst.mark()
    refused(inst, inst.call("fmi2SetFMUstate", None), n, "fmi2SetFMUstate", "NULL")
    assert inst.state() == "stepComplete"
