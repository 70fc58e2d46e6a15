"""The plant FMU (dist/CompliantMechanism.fmu) driven with fmpy as a demanding user would, against
an independent oracle (tests/elastica_reference.py: elliptic-integral elastica, k_NF of the three
stiffness models, DOP853 references at rtol 1e-12).

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_plant_fmu.py -q
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import re
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass

import numpy as np
import pytest
from fmpy import extract, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
    fmi2Error,
    fmi2LastSuccessfulTime,
    fmi2OK,
    fmi2Terminated,
    fmi2True,
    fmi2Warning,
)
from fmpy import calloc, free
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

import elastica_reference as ref

# ---------------------------------------------------------------------------------------------
# Interface facts and defaults (SPEC.md) used as the user's expectations
# ---------------------------------------------------------------------------------------------

OUTPUTS = ("x", "v", "theta", "F_spring", "u_beam", "sigma")
M_DEFAULT = 4.025e-12
C_DEFAULT = 1.0e-7
C_OVERDAMPED = 2e-5  # damping ratio ~2.8: settles without ringing
SPEC_DEFAULTS = {
    "F": 0.0,
    "m": 4.025e-12,
    "c": 1.0e-7,
    "E": 1.4e11,
    "I": 7.1458e-24,
    "L": 125e-6,
    "h": 3e-6,
    "n_series": 4,
    "n_parallel": 8,
    "stiffness_model": 1,
    "r": 40e-6,
    "l": 160e-6,
    "theta0": math.pi / 6,
    "x0": 0.0,
    "v0": 0.0,
    "sigma_ult": 930e6,
}
MODELS = (ref.EXACT, ref.RATIONAL_FIT, ref.LINEAR)
FAST_EXACT = ref.FastExact(u_max=0.6)


def suspension(model: int) -> ref.Suspension:
    """The oracle's suspension with the paper's (default) parameters."""
    return ref.Suspension(model=model, fast=FAST_EXACT)


# ---------------------------------------------------------------------------------------------
# Driving the FMU
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LogLine:
    status: int
    category: str
    message: str


class Plant:
    """One FMU2Slave instance whose log lines are captured in `self.log`."""

    def __init__(self, unzipdir: str, md, logging_on: bool, name: str):
        self.md = md
        self.variables = {v.name: v for v in md.modelVariables}
        self.log: list[LogLine] = []

        def logger(_env, _instance, status, category, message):
            self.log.append(
                LogLine(status, (category or b"").decode(), (message or b"").decode())
            )

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(callbacks))  # formats the variadic message
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=callbacks, loggingOn=logging_on)
        self.out_vrs = [self.vr(n) for n in OUTPUTS]
        self.t = 0.0

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    # raw calls that return the fmi2Status instead of raising
    def status_of(self, call, *args) -> int:
        try:
            result = call(*args)
        except FMICallException as e:
            return e.status
        return fmi2OK if result is None else result

    def set(self, **values) -> None:
        """Sets variables by name (Real or Integer/Enumeration); raises on refusal."""
        for name, value in values.items():
            kind = self.variables[name].type
            if kind == "Real":
                self.fmu.setReal([self.vr(name)], [float(value)])
            else:
                self.fmu.setInteger([self.vr(name)], [int(value)])

    def set_real_status(self, vr: int, value: float) -> int:
        return self.status_of(self.fmu.setReal, [vr], [value])

    def get(self, name: str) -> float:
        v = self.variables[name]
        if v.type == "Real":
            return self.fmu.getReal([v.valueReference])[0]
        return self.fmu.getInteger([v.valueReference])[0]

    def outputs(self) -> dict[str, float]:
        return dict(zip(OUTPUTS, self.fmu.getReal(self.out_vrs)))

    def start(
        self, tolerance=None, start_time=0.0, stop_time=None, categories=(), **params
    ) -> None:
        """setupExperiment, parameters, initialization; `categories` switches log categories on."""
        if categories:
            self.fmu.setDebugLogging(True, list(categories))
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time, stopTime=stop_time)
        self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = start_time

    def do_step(self, t: float, h: float) -> int:
        """fmi2DoStep's status (fmpy's doStep drops it and raises beyond Warning)."""
        return self.status_of(self.fmu.fmi2DoStep, self.fmu.component, t, h, fmi2True)

    def run(self, steps, forces=None, t0: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Steps of the given sizes, F[k] held over step k; time counted as a master does
        (t_{k+1} = t_k + h_k); every step must succeed (OK or Warning).
        Returns (times, outputs) including the start point, outputs as rows of OUTPUTS."""
        t = self.t if t0 is None else t0
        steps = np.asarray(steps, dtype=float)
        times = np.empty(len(steps) + 1)
        values = np.empty((len(steps) + 1, len(OUTPUTS)))
        times[0] = t
        values[0] = self.fmu.getReal(self.out_vrs)
        f_vr = [self.vr("F")]
        for k, h in enumerate(steps):
            if forces is not None:
                self.fmu.setReal(f_vr, [float(forces[k])])
            status = self.do_step(t, h)
            assert status in (fmi2OK, fmi2Warning), f"doStep({t:e}, {h:e}) -> {status}"
            t = t + h
            times[k + 1] = t
            values[k + 1] = self.fmu.getReal(self.out_vrs)
        self.t = t
        return times, values

    def run_grid(self, h: float, n: int, forces=None) -> tuple[np.ndarray, np.ndarray]:
        """n equal steps h from t = 0, with time counted (t_k = k h), not summed."""
        f_vr = [self.vr("F")]
        times = np.arange(n + 1) * h
        values = np.empty((n + 1, len(OUTPUTS)))
        values[0] = self.fmu.getReal(self.out_vrs)
        for k in range(n):
            if forces is not None:
                self.fmu.setReal(f_vr, [float(forces[k])])
            status = self.do_step(times[k], h)
            assert status in (fmi2OK, fmi2Warning), f"doStep({times[k]:e}, {h:e}) -> {status}"
            values[k + 1] = self.fmu.getReal(self.out_vrs)
        self.t = times[-1]
        return times, values

    def messages(self, status: int | None = None) -> list[str]:
        return [line.message for line in self.log if status is None or line.status == status]


@pytest.fixture(scope="session")
def unzipdir(plant_fmu, tmp_path_factory) -> str:
    return extract(plant_fmu, unzipdir=str(tmp_path_factory.mktemp("plant")))


@pytest.fixture
def open_plant(unzipdir, plant_md):
    """A factory of Plant instances, each freed after the test."""
    opened: list[Plant] = []

    def make(logging_on: bool = False, name: str = "plant") -> Plant:
        p = Plant(unzipdir, plant_md, logging_on, name)
        opened.append(p)
        return p

    yield make
    for p in opened:
        p.fmu.freeInstance()


COL = {name: i for i, name in enumerate(OUTPUTS)}
