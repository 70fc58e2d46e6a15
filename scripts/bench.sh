#!/usr/bin/env bash
# The co-simulation benchmarks in one command: builds both FMUs and the native master, runs the
# bench binary (native/benches/loop.rs: FMU instantiation, the plant's fmi2DoStep, the native
# master against the monolithic floor, the scipy baseline, the fmpy master, wall time against
# steps) and prints its table, then plots wall time against steps to
# results/walltime_vs_steps.png and docs/walltime_vs_steps.png.
#   scripts/bench.sh            the full set (about half a minute on 2 shared cores)
#   scripts/bench.sh --quick    fewer repetitions
#   scripts/bench.sh --only init,dostep,loop,scipy,fmpy,walltime   a subset
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
PY=.venv/bin/python
./build_fmu.sh
stamp=$(mktemp)
trap 'rm -f "$stamp"' EXIT
cargo bench -p cosim-native --bench loop --quiet -- "$@"
if [ results/bench/walltime_vs_steps.csv -nt "$stamp" ]; then
  mkdir -p docs
  "$PY" native/baseline/plot_walltime.py results/bench/walltime_vs_steps.csv results/walltime_vs_steps.png
  cp results/walltime_vs_steps.png docs/walltime_vs_steps.png
  echo "copied to docs/walltime_vs_steps.png"
fi
