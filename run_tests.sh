#!/usr/bin/env bash
# The test job: set up, check formatting and lints, run the Rust tests, build both FMUs and
# drive them with fmpy (pytest).
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh
cargo fmt --all --check
cargo clippy --release --workspace --all-targets --quiet -- -D warnings
./build_fmu.sh
cargo test --release --workspace --quiet
.venv/bin/python -m pytest tests -q
