"""Plots the wall time of the native and the fmpy master against the number of communication
steps (the CSV the benchmark writes: master,steps,wall_s,loop_s): one panel per master on
linear axes with its least-squares line (linear growth shows as points on a straight line), and
the wall time per step of both in a last panel.

    python native/baseline/plot_walltime.py results/bench/walltime_vs_steps.csv results/walltime_vs_steps.png
"""

import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LABELS = {
    "native": "native master (cosim-native): instantiate .. free",
    "fmpy": "Python master (cosim.master on fmpy): run_case",
}
COLOURS = {"native": "tab:blue", "fmpy": "tab:orange"}


def main(src: str, dst: str) -> None:
    series: dict[str, list[tuple[int, float]]] = {}
    with open(src, encoding="utf-8") as f:
        for row in csv.DictReader(f):
            series.setdefault(row["master"], []).append((int(row["steps"]), float(row["wall_s"])))
    names = [n for n in ("native", "fmpy") if n in series] + [n for n in series if n not in ("native", "fmpy")]
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(5.0 * (len(names) + 1), 4.2))
    ax_step = axes[-1]
    for ax, name in zip(axes, names):
        pts = sorted(series[name])
        n = np.array([p[0] for p in pts], float)
        w = np.array([p[1] for p in pts])
        slope, intercept = np.polyfit(n, w, 1)
        colour = COLOURS.get(name)
        grid = np.linspace(0, n.max() * 1.05, 50)
        ax.plot(grid, (intercept + slope * grid) * 1e3, "-", color=colour, lw=1,
                label=f"fit: {intercept * 1e3:.2f} ms + {slope * 1e6:.3f} us/step")
        ax.plot(n, w * 1e3, "o", color=colour, label="measured")
        ax.set_xlabel("communication steps (case2, h = 20 ns)")
        ax.set_ylabel("wall time [ms]")
        ax.set_xlim(0, None)
        ax.set_ylim(0, None)
        ax.set_title(LABELS.get(name, name), fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax_step.plot(n, w / n * 1e6, "o-", color=colour, label=LABELS.get(name, name))
    ax_step.set_xlabel("communication steps")
    ax_step.set_ylabel("wall time per step [us]")
    ax_step.set_yscale("log")
    ax_step.set_title("cost per step (flat: linear growth)", fontsize=10)
    ax_step.grid(True, which="both", alpha=0.3)
    ax_step.legend(fontsize=8)
    fig.suptitle("Wall time against the number of steps, both masters, same FMUs", fontsize=11)
    fig.tight_layout()
    fig.savefig(dst, dpi=120)
    print(f"wrote {dst}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
