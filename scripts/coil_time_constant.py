"""The crank error against the coil's time constant L/R, 0.1 to 10 µs, for both controller
designs through the ElectromagneticActuator (three FMUs, the Python master, h = 20 ns, R_coil
10 Ω, L_coil = R_coil L/R on the actuator and on the controller's model alike):

- the coil design (controller actuator = coil, the voltage drive; cases/case*_coil.json: FMI
  2.0's order, command_delay = one_step), and
- the ideal-force design through the current amplifier (its default 1 MHz loop; cases/case*.json
  with an actuator section, FMI 2.0's order).

Prints the table and writes docs/coil_time_constant.png (docs/physics.md section 8.6):

    .venv/bin/python scripts/coil_time_constant.py [--out docs/coil_time_constant.png]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.master import run_case  # noqa: E402

TAUS = [0.1e-6, 0.2e-6, 0.5e-6, 1e-6, 2e-6, 5e-6, 10e-6]
R_COIL = 10.0


def spec(name: str, design: str, tau: float) -> dict:
    if design == "coil":
        s = json.loads((ROOT / "cases" / f"{name}_coil.json").read_text(encoding="utf-8"))
        s["controller"]["L_coil"] = R_COIL * tau
    else:
        s = json.loads((ROOT / "cases" / f"{name}.json").read_text(encoding="utf-8"))
        s["actuator"] = {}
    s.pop("expect")
    s["actuator"]["L_coil"] = R_COIL * tau
    return s


def crank_error_deg(name: str, design: str, tau: float) -> float:
    r = run_case(spec(name, design, tau), warn=None)
    if not r.ok:
        return float("nan")
    return float(np.degrees(r.figures()["max_e_theta"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "coil_time_constant.png"))
    args = ap.parse_args(argv)
    designs = {"coil": "coil design, voltage drive", "ideal_force": "ideal-force design, 1 MHz current amplifier"}
    table = {(n, d): [crank_error_deg(n, d, tau) for tau in TAUS] for n in ("case1", "case2") for d in designs}
    print("| L/R [us] | " + " | ".join(f"{n}, {d} [deg]" for n, d in table) + " |")
    print("|---" * (1 + len(table)) + "|")
    for j, tau in enumerate(TAUS):
        print(f"| {tau * 1e6:g} | " + " | ".join(f"{v[j]:.3g}" for v in table.values()) + " |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for (n, d), values in table.items():
        ax.loglog(np.array(TAUS) * 1e6, values, "o-" if d == "coil" else "s--", label=f"{n}: {designs[d]}")
    ax.axhline(0.01, color="gray", lw=0.8, ls=":", label="0.01° goal")
    ax.set_xlabel("coil time constant L/R [µs]")
    ax.set_ylabel("max crank error [deg]")
    ax.set_title("Three FMUs at h = 20 ns: crank error against L/R")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
