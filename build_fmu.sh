#!/usr/bin/env bash
# Builds the workspace and both FMUs in release mode and packages the FMUs as
# dist/<modelIdentifier>.fmu (modelDescription.xml at the root, binaries/linux64/<modelIdentifier>.so).
set -euo pipefail
cd "$(dirname "$0")"

if ! command -v cargo >/dev/null; then
  echo "build_fmu.sh: cargo not found (install Rust with rustup)" >&2
  exit 1
fi
# The workspace (the native master cosim-native among it), then each FMU's binary.
cargo build --release --workspace --quiet

declare -A CRATE=(
  [CompliantMechanism]=compliant_mechanism
  [FeedbackLinearizingController]=feedback_linearizing_controller
)
mkdir -p dist
for model in CompliantMechanism FeedbackLinearizingController; do
  # The FMU crate is an rlib (so the tests can link both models); its binary is the same crate
  # as a cdylib with the fmi2* entry points switched on.
  cargo rustc --release --quiet -p "${CRATE[$model]}" --crate-type cdylib -- --cfg fmi2_exports
  stage=$(mktemp -d)
  mkdir -p "$stage/binaries/linux64"
  cp "modelDescription/$model.xml" "$stage/modelDescription.xml"
  # Debug info stays in target/ for profiling; the FMU carries the stripped binary.
  strip --strip-debug -o "$stage/binaries/linux64/$model.so" "target/release/lib${CRATE[$model]}.so"
  rm -f "dist/$model.fmu"
  python3 - "$stage" "dist/$model.fmu" <<'PY'
import os, sys, zipfile
stage, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
    for root, _, files in os.walk(stage):
        for f in sorted(files):
            path = os.path.join(root, f)
            z.write(path, os.path.relpath(path, stage))
PY
  rm -rf "$stage"
  echo "built $(pwd)/dist/$model.fmu"
done

# The closed loop as an SSP 1.0 package: dist/ClosedLoop.ssp (both FMUs, one parameter set per case).
python3 scripts/build_ssp.py
