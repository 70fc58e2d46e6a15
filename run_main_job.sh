#!/usr/bin/env bash
# The main job: set up, build both FMUs, simulate the paper's two cases and its load-deflection
# figures through the FMUs, and write plots, CSV and a summary under results/.
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh
./build_fmu.sh
.venv/bin/python -m cosim.main_job "$@"
