#!/usr/bin/env python3
"""Throughput of design studies (docs/studies.md), every figure from this one invocation:

1. the native master's single-process rate: all runs through one `cosim-native batch` process;
2. a plain loop: the same batches one after the other through `cosim.sweep_task.run_batch` in
   this process (its `cosim-native batch` process kept from batch to batch, as a worker keeps it),
   no Dask;
3. the Dask path (`cosim.sweep.run_pending`, as `python -m cosim.sweep` runs it) on a local
   cluster of 1 worker and of 2 (the cluster's start-up is timed apart).

It prints runs/s, the parallel efficiency (runs/s on n workers / (n x the native rate)) and the
per-run overhead of Dask against the plain loop. Figures are printed, not asserted: the machine
is shared, so they vary from run to run.

    .venv/bin/python scripts/bench_sweep.py [--samples 400] [--batch-size 50] [--repeat 3] [--study studies/tolerance_case2.json]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim import study as study_mod  # noqa: E402
from cosim import sweep, sweep_task  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default=str(ROOT / "studies" / "tolerance_case2.json"))
    ap.add_argument("--samples", type=int, default=400, help="runs (Monte Carlo samples) per measurement")
    ap.add_argument("--batch-size", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=3, help="rounds; each figure is the fastest round's")
    args = ap.parse_args()

    native, plant, controller = (str(p) for p in (sweep.DEFAULT_NATIVE, sweep.DEFAULT_PLANT, sweep.DEFAULT_CONTROLLER))
    study = study_mod.load(args.study, plant, controller)
    fmus = sweep.fmus_of(study, plant, controller, sweep.DEFAULT_ACTUATOR)
    study.samples = args.samples
    runs = study_mod.plan(study)
    n = len(runs)
    lines = [sweep.json.dumps({"id": r.id, "case": study.case, "set": r.assignments}) for r in runs]
    batches = [lines[i:i + args.batch_size] for i in range(0, n, args.batch_size)]
    print(f"study {study.name}: {n} runs of {study.case_path.name}, batches of {args.batch_size} "
          f"({len(batches)} batches), {os.cpu_count()} cores")

    def one_process() -> float:
        t = time.perf_counter()
        done = subprocess.run([native, "batch", "--plant", plant, "--controller", controller],
                              input="\n".join(lines) + "\n", capture_output=True, text=True, check=True)
        elapsed = time.perf_counter() - t
        rows = [sweep.json.loads(x) for x in done.stdout.splitlines()]
        assert len(rows) == n and all(r["status"] in ("OK", "Warning") for r in rows)
        medians.append(sorted(r["wall_time"] for r in rows)[n // 2])
        return elapsed

    def plain_loop() -> float:
        t = time.perf_counter()
        for b in batches:
            sweep_task.run_batch(b, native, fmus)
        return time.perf_counter() - t

    def on_dask(client) -> float:
        with tempfile.TemporaryDirectory() as d:
            journal = sweep.Journal(pathlib.Path(d) / "runs.jsonl")
            info = sweep.run_pending(client, study, runs, journal, None, args.batch_size, native, fmus)
            assert len(journal.read()) == n
        return info["seconds"]

    medians: list[float] = []
    load = os.getloadavg()[0]
    times: dict = {"native": [], "plain": [], 1: [], 2: []}
    for _ in range(args.repeat):  # interleaved, so that a burst of load hits both alike
        times["native"].append(one_process())
        times["plain"].append(plain_loop())
    startup = {}
    for workers in (1, 2):  # one cluster at a time: an idle one would share the cores
        t = time.perf_counter()
        client, cluster = sweep.connect(None, workers)
        startup[workers] = time.perf_counter() - t
        try:
            for _ in range(args.repeat):
                times[workers].append(on_dask(client))
        finally:
            client.close()
            cluster.close()
    t_native, t_plain = min(times["native"]), min(times["plain"])
    dask_times = {w: min(times[w]) for w in (1, 2)}
    per_run = min(medians)
    print(f"fastest of {args.repeat} rounds each; load average at the start {load:.2f}")

    rate_native = n / t_native
    print(f"native master, one process:      {rate_native:8.1f} runs/s  ({t_native:.2f} s; median run {per_run * 1e3:.2f} ms)")
    print(f"plain loop of batches (no Dask): {n / t_plain:8.1f} runs/s  ({t_plain:.2f} s)")
    for workers, t in dask_times.items():
        rate = n / t
        print(f"Dask, {workers} worker{'s' if workers > 1 else ' '}:                 {rate:8.1f} runs/s  ({t:.2f} s; "
              f"cluster start-up {startup[workers]:.1f} s, not counted)   parallel efficiency "
              f"{rate / (workers * rate_native):.2f}")
    print(f"per-run overhead, Dask (1 worker) against the plain loop: {(dask_times[1] - t_plain) / n * 1e3:+.3f} ms "
          f"({(dask_times[1] - t_plain) / t_plain * 100:+.1f} %)")
    print(f"per-run overhead, the task's batch (a pipe exchange per run) against one process: "
          f"{(t_plain - t_native) / n * 1e3:+.3f} ms")
    print(f"speed-up of 2 workers over 1: {dask_times[1] / dask_times[2]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
