"""What the SSP's two runners' tests share (tests/test_ssp.py for fmpy, tests/test_ecos.py for
Ecos): the package and FMUs built by ./build_fmu.sh, the cases, the tolerances they are held to,
and the Python master's runs they are compared with."""

from __future__ import annotations

import json
import pathlib

import pytest

from cosim.master import run_case

ROOT = pathlib.Path(__file__).resolve().parent.parent
SSP = ROOT / "dist" / "ClosedLoop.ssp"
FMUS = {"plant": ROOT / "dist" / "CompliantMechanism.fmu",
        "controller": ROOT / "dist" / "FeedbackLinearizingController.fmu"}
CASES = ("case1", "case2")
CRANK_TOL_DEG = 0.01  # agreement asked of every runner with the Python master
PEAK_RTOL = 1e-6
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


def case_file(name: str) -> pathlib.Path:
    return ROOT / "cases" / f"{name}.json"


def load_case(name: str) -> dict:
    return json.loads(case_file(name).read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def ssp() -> str:
    if not SSP.exists():
        pytest.fail(f"{SSP} is missing: run ./build_fmu.sh first")
    return str(SSP)


@pytest.fixture(scope="module")
def masters() -> dict:
    """The Python master's run of each case, in FMI 2.0's order (what the SSP runners do)."""
    return {name: run_case(case_file(name), order="standard") for name in CASES}
