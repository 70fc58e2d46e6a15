#!/usr/bin/env bash
# The test job: set up, check formatting and lints, build the FMUs, run the Rust tests (physics,
# FMI layer, C-ABI fuzzing of every FMU, threads, rust-fmi's schema reader), drive the FMUs with
# fmpy (pytest), check memory under valgrind, and fuzz the profile parser and the FMU-state
# decoder over a fixed set of inputs (fuzz/run.sh 3600 explores for an hour per target).
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh
cargo fmt --all --check
cargo clippy --release --workspace --all-targets --quiet -- -D warnings
./build_fmu.sh
cargo test --release --workspace --quiet
.venv/bin/python -m pytest tests -q
target/release/cosim-native check cases/*.json --junit results/check-native.xml
.venv/bin/python -m cosim.check cases/*.json --junit results/check-python.xml
scripts/memcheck.sh
fuzz/run.sh
