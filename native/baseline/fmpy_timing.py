"""Wall time of the Python reference master (`cosim.master.run_case`, on fmpy) for a case cut to
given numbers of steps, as one JSON list on the last line of stdout:
[{"steps": n, "wall": s, "loop": s, "fmu": s}, ...] with the master's own timers (wall: the whole
run_case; loop: the stepping loop; fmu: inside FMI calls, ctypes marshalling included).
A short warm-up run first, so the FMUs are unpacked and the imports done before any timing.

    python native/baseline/fmpy_timing.py cases/case2.json --steps 1250,7500 --repeat 3
"""

import argparse
import json
import statistics

from cosim.master import load_case, run_case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case")
    ap.add_argument("--steps", required=True, help="comma-separated step counts")
    ap.add_argument("--repeat", type=int, default=1, help="runs per count (the median is kept)")
    args = ap.parse_args()
    case = load_case(args.case)
    h = float(case["step_size"])
    t0 = float(case.get("start_time", 0.0))
    run_case(case, stop_time=t0 + 100 * h)  # warm-up
    out = []
    for n in (int(s) for s in args.steps.split(",")):
        runs = []
        for _ in range(max(1, args.repeat)):
            r = run_case(case, stop_time=t0 + n * h)
            if not r.ok:
                raise SystemExit(r.summary())
            runs.append(r)
        runs.sort(key=lambda r: r.wall_time)
        mid = runs[len(runs) // 2]
        out.append({
            "steps": n,
            "wall": mid.wall_time,
            "loop": mid.loop_time,
            "fmu": mid.fmu_time,
            "wall_spread": [min(r.wall_time for r in runs), max(r.wall_time for r in runs)],
            "loop_median": statistics.median(r.loop_time for r in runs),
        })
    print(json.dumps(out))


if __name__ == "__main__":
    main()
