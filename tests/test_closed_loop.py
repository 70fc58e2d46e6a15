"""Closed-loop figures a user can trust: both FMUs driven through the reference master
`cosim.master` (plant CompliantMechanism + FeedbackLinearizingController, 20 ns steps).

Oracles: docs/physics.md (peak deflections 37.72 µm / 179.5 µm, §4.6; suspension forces, §3.3), the profile presets
of src/control/src/control/profile (dwell end times), the law of src/control/law.rs (error dynamics
ë + K_D ė + K_P e (+ K_I ∫e) = 0, second order in h with the held-step compensation, first order
without) and analytic references generated here.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
from scipy.linalg import expm

from cosim.master import (
    crank_error,
    dwell_ends,
    load_case,
    max_abs_e_theta_deg,
    run_case,
    static_curve,
)

ROOT = pathlib.Path(__file__).resolve().parent.parent
CASES = {name: load_case(ROOT / "cases" / f"{name}.json") for name in ("case1", "case2")}
H = 2e-8

#: docs/physics.md §4.6: the paper's peak shuttle deflections [m].
PEAK = {"case1": 37.72e-6, "case2": 179.5e-6}

#: Ends of the dwells [s] of the presets (src/control/profile CASE1 / CASE2): the initial 5 µs rest, then
#: per rise-dwell-return-dwell block the peak dwell and the rest dwell; the last rest is 5 µs.
#: case1: 10 µs rises/returns and dwells; case2: rises/returns of 10, 15, 20 µs, 10 µs dwells.
DWELL_ENDS = {
    "case1": [5e-6, 25e-6, 45e-6, 65e-6, 85e-6, 105e-6, 120e-6],
    "case2": [5e-6, 25e-6, 45e-6, 70e-6, 95e-6, 125e-6, 150e-6],
}

#: Default controller gains (modelDescription start values): PD with the critically damped pair
#: at ω_c = 2π·60 kHz, K_P = ω_c², K_D = 2 ω_c, K_I = 0.
OMEGA_PD = 2 * math.pi * 60e3
KP_DEFAULT, KD_DEFAULT = OMEGA_PD**2, 2 * OMEGA_PD


def triple_pole(f_hz: float) -> dict:
    """Gains::from_spec(ω, ζ = 1): error poles at (s + ω)³: K_D = 3ω, K_P = 3ω², K_I = ω³."""
    w = 2 * math.pi * f_hz
    return {"Kp": 3 * w * w, "Kd": 3 * w, "Ki": w**3}


def mismatch(**controller) -> dict:
    """Overrides of the mismatch study: the plant follows the exact elastica (stiffness_model = 1),
    the controller uses the paper's rational fit (Eq. 12, stiffness_model = 2), 8 % too stiff at
    small deflection (5.2 % at the case-1 peak); `controller` adds controller parameters. The case
    declares the mismatch, so the master does not warn of it."""
    return {"plant": {"stiffness_model": 1}, "controller": {"stiffness_model": 2, **controller},
            "mismatch": ["stiffness_model"]}


#: The PID that removes the mismatch offset within every dwell: triple pole at ω = 2π·250 kHz,
#: K_P = 7.40e12 1/s², K_D = 4.71e6 1/s, K_I = 9.69e18 1/s³ (Routh-Hurwitz: K_I < K_P K_D = 9 ω³).
#: Why this bandwidth: the fit's error d(x) = (k_fit − k_exact)(x)/m changes during every rise and
#: return, so the error leaves each move with a transient that an integral loop removes as
#: (1 + ωt + (ωt)²/2) e^{−ωt}. The shortest dwell is the final 5 µs rest: at 2π·60 kHz (ωt = 1.9)
#: little has decayed (up to 0.9° at the peak-dwell ends, 5.4° at the end of case1), at 150 kHz
#: case1 still ends at 0.027°, at 200 kHz at 0.002°; 250 kHz (ωt = 7.9 over 5 µs, 15.7 over 10 µs)
#: leaves ≤ 2.1e-4° with a 50× margin on 0.01°. With the held-step compensation ω h = 0.031 at
#: h = 20 ns is harmless, and the force stays at what the motion needs (max |F| 116.7 µN in case1).
#: What remains at the peak dwells (≈ 1e-4° at 20 ns, 2.7e-5° at 10 ns) is O(h²): the integral
#: drives the error predicted at mid-step to zero, and under mismatch the controller's commanded
#: w ≠ 0 in a dwell shifts that prediction by w h²/8.
PID_MISMATCH = triple_pole(250e3)


def run(plant_fmu, controller_fmu, name: str, **kw):
    r = run_case(CASES[name], plant_fmu, controller_fmu, **kw)
    assert r.ok, r.summary()
    return r


@pytest.fixture(scope="module")
def matched(plant_fmu, controller_fmu):
    """The two cases as in their case files (matched models, compensated law, 20 ns)."""
    return {name: run(plant_fmu, controller_fmu, name) for name in CASES}


# ------------------------------------------------------------------------------------------------
# Matched models
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_peak_deflection(matched, name):
    """Both cases reach the paper's peak deflections (37.72 µm, 179.5 µm) within 1 %, on the
    counted time grid t_k = k h up to the profile's duration."""
    r = matched[name]
    n = int(round(CASES[name]["stop_time"] / H))
    assert r.steps == n and len(r.time) == n + 1
    assert np.array_equal(r.time, np.arange(n + 1) * H)
    peak = float(np.max(np.abs(r.plant["x"])))
    assert peak == pytest.approx(PEAK[name], rel=0.01), f"peak {peak * 1e6:.4f} µm"
    # and the controller saw the same x (its theta is computed from the x it was given)
    assert np.allclose(r.controller["theta"], r.plant["theta"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_crank_error_matched_models(matched, name):
    """With matched models the crank-angle error, where the reference is ≥ 15° from a dead
    centre, is ≤ 0.01° (measured: 0.0014° case1, 0.0034° case2; the paper reports 0.5° and 2°)."""
    err = max_abs_e_theta_deg(matched[name], 15.0)
    assert err <= 0.01, f"max |e_theta| = {err:.5f} deg"


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_held_force_compensation_order(plant_fmu, controller_fmu, matched, name):
    """Without the sampled-data compensation (the paper's law at each communication point) the
    error is first order in h and far larger; with it, second order. Measured at 20 ns / 10 ns:
    uncompensated 0.461° / 0.232° (case1), 1.440° / 0.734° (case2); compensated 0.00138° /
    0.000347° (case1), 0.00341° / 0.000858° (case2)."""
    comp = {H: max_abs_e_theta_deg(matched[name])}
    raw = {}
    for h in (H, H / 2):
        raw[h] = max_abs_e_theta_deg(run(plant_fmu, controller_fmu, name, step_size=h,
                                         overrides={"controller": {"sampled_data_compensation": False}}))
    comp[H / 2] = max_abs_e_theta_deg(run(plant_fmu, controller_fmu, name, step_size=H / 2))
    assert raw[H] > 50 * comp[H], (raw, comp)
    assert raw[H] > 0.1  # ≈ 0.4–1.4° (docs/physics.md §5.1)
    assert 1.8 < raw[H] / raw[H / 2] < 2.2, raw  # halving h halves it: first order
    assert 3.6 < comp[H] / comp[H / 2] < 4.4, comp  # quarters it: second order


# ------------------------------------------------------------------------------------------------
# Model mismatch: exact plant, fitted controller
# ------------------------------------------------------------------------------------------------


def dwell_end_errors(r, name):
    """The crank error theta_ref - plant.theta [deg] at the end of every dwell, with the dwell
    angle [deg]; the dwells are found where theta_ref stays exactly constant and checked against
    the preset's dwell end times."""
    ends = dwell_ends(r.time, r.controller["theta_ref"], min_duration=2e-6)
    assert [t for _, t, _ in ends] == pytest.approx(DWELL_ENDS[name], abs=1.5 * H)
    e = crank_error(r)
    return [(math.degrees(th), math.degrees(e[i])) for i, _, th in ends]


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_mismatch_pd_leaves_an_offset(plant_fmu, controller_fmu, name):
    """Plant exact, controller fit, the default PD (K_I = 0): the law's spring model is wrong
    and m K_P = 0.57 N/m is weak against it, so every peak dwell ends far off target (measured:
    −17.4° in all three case1 dwells, −7.1°, −5.2°, +1.1° in case2)."""
    r = run(plant_fmu, controller_fmu, name, overrides=mismatch(Ki=0.0))
    theta0 = math.degrees(CASES[name]["controller"]["theta0"])
    peaks = [(th, e) for th, e in dwell_end_errors(r, name) if abs(th - theta0) > 1.0]
    assert len(peaks) == 3
    for th, e in peaks:
        assert abs(e) > 0.05, f"dwell at {th:.2f} deg ends with e_theta = {e:.4f} deg"


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_mismatch_pid_removes_the_offset(plant_fmu, controller_fmu, name):
    """Same mismatch with PID_MISMATCH (triple pole at 2π·250 kHz, see its comment): the error at
    the end of every dwell is ≤ 0.01° (measured ≤ 2.1e-4° case1, ≤ 7.9e-5° case2)."""
    r = run(plant_fmu, controller_fmu, name,
            overrides=mismatch(**PID_MISMATCH))
    errors = dwell_end_errors(r, name)
    assert len(errors) == 7
    for th, e in errors:
        assert abs(e) <= 0.01, f"dwell at {th:.2f} deg ends with e_theta = {e:.5f} deg"


# ------------------------------------------------------------------------------------------------
# Error dynamics, limits, external reference
# ------------------------------------------------------------------------------------------------


def analytic_error(t: np.ndarray, e0: float, de0: float, kp: float, kd: float, ki: float) -> np.ndarray:
    """e(t) of e⃛ + K_D ë + K_P ė + K_I e = 0 (K_I = 0: ë + K_D ė + K_P e = 0) from e(0) = e0,
    ė(0) = de0 and a zero error integral: state (z = ∫e, e, ė), ż = e."""
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki, -kp, -kd]])
    y = np.array([0.0, e0, de0])
    dt = np.diff(t, prepend=t[0])
    assert np.allclose(dt[1:], dt[1], rtol=1e-6)  # a uniform grid: one exact transition matrix
    step = expm(a * dt[1]) if len(t) > 1 else np.eye(3)
    y = expm(a * t[0]) @ y
    out = np.empty(len(t))
    for k in range(len(t)):
        out[k] = y[1]
        y = step @ y
    return out


@pytest.mark.parametrize(
    "x0, v0, gains",
    [
        pytest.param(1e-6, 0.0, {}, id="x0=1um-default-PD"),
        pytest.param(1e-6, -3.0, {}, id="x0=1um-v0=-3m/s-default-PD"),
        pytest.param(1e-6, 0.0, triple_pole(60e3), id="x0=1um-PID-triple-pole"),
    ],
)
def test_error_decays_at_the_rate_the_gains_set(plant_fmu, controller_fmu, x0, v0, gains):
    """The plant starts off target (x0, v0) under a reference that rests at θ0 ('hold 40us'), so
    e(0) = −x0 and ė(0) = −v0 exactly (the master hands x0, v0 to the controller in
    initialization mode). With matched models the measured e_x(t_k) follows the continuous
    error dynamics; for the default PD (K_P = ω², K_D = 2ω) that is
    e(t) = (e0 + (ė0 + ω e0) t) e^{−ωt}, i.e. e0 (1 + ωt) e^{−ωt} from rest.
    Deviation measured: 1.2e-5–1.3e-5 of the error scale max(|e0|, |ė0|/ω) at 20 ns (the
    held-step compensation makes it O((ωh)²); 3.0e-6 at 10 ns); without the compensation it is
    3.8e-3 (first order), which the tolerance 3e-5 would catch."""
    stop = 40e-6
    over = {"plant": {"x0": x0, "v0": v0}, "controller": {"profile": "hold 40us", **gains}}
    r = run(plant_fmu, controller_fmu, "case1", overrides=over, stop_time=stop)
    kp, kd, ki = gains.get("Kp", KP_DEFAULT), gains.get("Kd", KD_DEFAULT), gains.get("Ki", 0.0)
    t, e = r.time, r.controller["e_x"]
    e0, de0 = -x0, -v0
    assert e[0] == pytest.approx(e0, rel=1e-12)
    assert r.controller["v_ref"][0] - r.plant["v"][0] == pytest.approx(de0, rel=1e-12)
    if not gains:
        w = math.sqrt(kp)
        assert kd == pytest.approx(2 * w)
        expected = (e0 + (de0 + w * e0) * t) * np.exp(-w * t)
        # the closed form and the matrix exponential agree
        assert np.allclose(analytic_error(t[::100], e0, de0, kp, kd, 0.0), expected[::100], rtol=0, atol=1e-15)
    else:
        expected = analytic_error(t, e0, de0, kp, kd, ki)
    scale = max(abs(e0), abs(de0) / math.sqrt(kp))
    dev = float(np.max(np.abs(e - expected)))
    assert dev <= 3e-5 * scale, f"max deviation {dev / scale:.2e} of the error scale"
    assert abs(e[-1]) < 1e-4 * scale  # it really decays (ωt = 15 at 40 µs)

    if not gains and v0 == 0.0:
        raw = run(plant_fmu, controller_fmu, "case1", stop_time=stop,
                  overrides={**over, "controller": {**over["controller"], "sampled_data_compensation": False}})
        dev_raw = float(np.max(np.abs(raw.controller["e_x"] - expected)))
        assert dev_raw > 30 * dev, (dev_raw, dev)


def test_force_limits_are_respected(plant_fmu, controller_fmu):
    """F_min = −60 µN, F_max = +60 µN in case1 (holding the 37.72 µm peak needs 116.6 µN): the
    force never leaves the limits and the upper one is reached (measured: 1584 of 6001 samples)."""
    limit = 60e-6
    r = run(plant_fmu, controller_fmu, "case1", overrides={"controller": {"F_min": -limit, "F_max": limit}})
    f = r.controller["F"]
    assert np.all(np.abs(f) <= limit * (1 + 1e-12))
    assert np.count_nonzero(f >= limit * (1 - 1e-12)) > 100
    # so the shuttle falls short of the peak (measured 28.5 µm, an overshoot above the 19.5 µm
    # that 60 µN holds statically: the loop is saturated, the lightly damped plant rings)
    assert np.max(r.plant["x"]) < 0.9 * PEAK["case1"]


@pytest.mark.parametrize("order", ["feedthrough", "standard"])
def test_external_reference_is_tracked(plant_fmu, controller_fmu, order):
    """reference = 2: the test's own x_ref(t) = A (1 − cos ωt)/2, A = 20 µm, ω = 2π·20 kHz, with
    its exact v_ref and a_ref, set as x_ref_in, v_ref_in, a_ref_in every step. After 5 µs the
    error is < 1e-4 A (measured 7.5e-6 A, 0.15 nm; without compensation 3.0e-3 A). In the
    feedthrough order the controller echoes the reference it was given at the same point; in
    FMI 2.0's order it reads out before the new sample arrives and extrapolates the last one."""
    amp, w = 20e-6, 2 * math.pi * 20e3

    def reference(t: float):
        return amp * (1 - math.cos(w * t)) / 2, amp * w * math.sin(w * t) / 2, amp * w * w * math.cos(w * t) / 2

    r = run(plant_fmu, controller_fmu, "case1", overrides={"controller": {"reference": "external"}},
            stop_time=100e-6, reference_fn=reference, order=order)
    c = r.controller
    xr = np.array([reference(t)[0] for t in r.time])
    if order == "feedthrough":
        assert np.array_equal(c["x_ref"], xr)
    else:
        np.testing.assert_allclose(c["x_ref"], xr, rtol=0, atol=1e-6 * amp)
    late = r.time >= 5e-6
    err = float(np.max(np.abs(c["e_x"][late])))
    assert err < 1e-4 * amp, f"max |e_x| = {err / amp:.2e} A"
    assert np.max(r.plant["x"]) == pytest.approx(amp, rel=1e-3)


def test_failed_step_stops_cleanly(plant_fmu, controller_fmu):
    """A reference that drives the linear-spring plant past its range (|u| ≤ 0.95: 475 µm) makes
    fmi2DoStep return fmi2Discard: the master stops, reports Discard and the plant's last
    successful time (inside the failed step), keeps the samples up to it and frees both FMUs."""
    amp, rise = 480e-6, 20e-6

    def reference(t: float):
        s = min(t / rise, 1.0)
        x = amp * s**3 * (10 - 15 * s + 6 * s * s)
        v = amp / rise * 30 * s * s * (1 - s) ** 2
        a = amp / rise**2 * 60 * s * (1 - s) * (1 - 2 * s)
        return x, v, a

    over = {"both": {"stiffness_model": 3}, "controller": {"reference": 2, "F_min": -1.0, "F_max": 1.0}}
    r = run_case(CASES["case2"], plant_fmu, controller_fmu, overrides=over, stop_time=30e-6, reference_fn=reference)
    assert r.status == "Discard", r.summary()
    assert 0 < r.steps < r.steps_planned
    t_k = r.steps * H
    assert t_k < r.t_end < t_k + H
    assert len(r.time) == r.steps + 1 and not np.isnan(r.plant["x"]).any()
    assert "outside the model's valid range" in r.message
    assert any(rec.label == "Discard" and rec.instance == "plant" for rec in r.log)


def test_static_load_deflection_matches_physics(plant_fmu):
    """The load-deflection curves the main job plots (Fig. 7, Fig. 11) come from the plant FMU in
    initialization mode (x0 swept, F_spring read): they match docs/physics.md §3.3 to 0.01 µN."""
    table = {  # X [m]: (exact, fit, linear) [µN]
        37.72e-6: (116.61, 122.67, 115.92),
        70e-6: (219.57, 226.93, 215.13),
        179.5e-6: (637.76, 637.43, 551.65),
        190e-6: (688.29, 686.98, 583.92),
    }
    xs = list(table)
    for j, model in enumerate((1, 2, 3)):
        curve = static_curve(plant_fmu, xs, model)
        for i, x in enumerate(xs):
            assert curve.F[i] * 1e6 == pytest.approx(table[x][j], abs=0.006), (model, x)
        assert np.allclose(curve.u, np.array(xs) / (4 * 125e-6))
    # normalized: p = 3u in the linear model
    lin = static_curve(plant_fmu, [10e-6, 100e-6], "linear")
    assert np.allclose(lin.p, 3 * lin.u, rtol=1e-9)


def test_case2_needs_the_thin_beam(plant_fmu, controller_fmu):
    """Why case2 sets h = 1 µm: with the 3 µm of Case I its peak stress (Eq. 34) is 1.92 GPa,
    above sigma_ult = 930 MPa, and the plant says so (fmi2Warning, one log line per excursion);
    with 1 µm it is 641 MPa and no warning."""
    thick = run(plant_fmu, controller_fmu, "case2", overrides={"both": {"h": 3e-6}})
    assert thick.status == "Warning" and thick.warnings >= 1
    assert np.max(thick.plant["sigma"]) == pytest.approx(1.922e9, rel=2e-3)
    assert any("exceeds sigma_ult" in rec.message for rec in thick.log)
    thin = run(plant_fmu, controller_fmu, "case2")
    assert thin.status == "OK" and thin.log == []
    assert np.max(thin.plant["sigma"]) == pytest.approx(np.max(thick.plant["sigma"]) / 3, rel=1e-6)


def test_command_line_writes_every_signal(tmp_path):
    """python -m cosim.master cases/case1.json --csv out.csv"""
    out = tmp_path / "out.csv"
    done = subprocess.run([sys.executable, "-m", "cosim.master", str(ROOT / "cases" / "case1.json"), "--csv", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "case1: OK" in done.stdout
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]" and len(header) == 1 + 6 + 11  # the contract's outputs
    assert "plant.x [m]" in header and "controller.e_theta [rad]" in header
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (6001, 18)
    assert np.max(data[:, 1]) == pytest.approx(PEAK["case1"], rel=0.01)


def test_main_job(tmp_path, plant_fmu, controller_fmu):
    """The main job writes per case signals.csv and five plots, the Fig. 7 / Fig. 11 PNG + CSV from
    the plant FMU and summary.md with one row per case."""
    from cosim import main_job

    assert main_job.main(["--out", str(tmp_path), "--plant", plant_fmu, "--controller", controller_fmu]) == 0
    for case in ("case1", "case2"):
        for f in ("signals.csv", "crank.png", "shuttle.png", "errors.png", "force.png", "stress.png"):
            assert (tmp_path / case / f).stat().st_size > 1000, (case, f)
    for f in ("fig7_cantilever.png", "fig7_cantilever.csv", "fig11_suspension.png", "fig11_suspension.csv"):
        assert (tmp_path / f).stat().st_size > 1000, f
    fig7 = np.loadtxt(tmp_path / "fig7_cantilever.csv", delimiter=",", skiprows=1)
    u, p_linear = fig7[:, 0], fig7[:, 7]
    assert np.allclose(p_linear, 3 * u, rtol=1e-9)
    summary = (tmp_path / "summary.md").read_text()
    for case in ("case1", "case2", "case1_1us", "case2_1us"):
        assert re.search(rf"\| {case} +\| OK", summary), case
    # the 1 us cases' summary gives their error between the points too, where a hold's error is:
    # above the points' (which land on the reference) and within the issue's 0.01 deg
    header = next(line for line in summary.splitlines() if line.startswith("| case "))
    names = [c.strip() for c in header.strip("|").split("|")]
    for case in ("case1_1us", "case2_1us"):
        row = next(line for line in summary.splitlines() if line.startswith(f"| {case} "))
        cells = dict(zip(names, (c.strip() for c in row.strip("|").split("|"))))
        points = float(cells[next(n for n in names if n.startswith("max abs theta_ref"))])
        between = float(cells[main_job.BETWEEN])
        assert points < between <= 0.01, (case, points, between)
    assert (tmp_path / "sample_rates.png").stat().st_size > 10_000


def test_an_instance_kept_after_runs_still_logs_to_its_own_sink(tmp_path):
    """fmpy's native logger proxy keeps one process-wide pointer to the last logger it was given.
    An instance a user keeps while run_case starts and frees its own must still log afterwards,
    to its own sink: before the masters' one process-wide logger this crashed the interpreter
    (SIGSEGV) at the kept instance's next line. In a subprocess, so a crash fails this test only."""
    script = tmp_path / "kept.py"
    script.write_text(
        "import gc\n"
        "from cosim.master import PLANT_FMU, Slave, run_case\n"
        "kept = Slave(PLANT_FMU, 'kept')\n"
        "for _ in range(3):\n"
        "    run_case('cases/case1.json', stop_time=1e-6, warn=None)\n"
        "gc.collect()\n"
        "junk = [bytearray(64) for _ in range(100000)]  # reuse what the runs freed\n"
        "try:\n"
        "    kept.set('m', float('nan'))\n"
        "except Exception:\n"
        "    pass\n"
        "print([(r.instance, r.message) for r in kept.log])\n", encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, (done.returncode, done.stderr[-2000:])
    assert done.stdout.strip() == ("[('kept', \"fmi2SetReal: 'm' = NaN refused: not a finite number; it keeps "
                                   "its value\")]"), done.stdout
