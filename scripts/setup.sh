#!/usr/bin/env bash
# Everything a fresh machine needs before the FMUs can be built and driven:
# Debian packages (below), a Python venv in .venv with
# requirements.txt (among them zig and cargo-zigbuild, which link the glibc 2.17 baseline
# binaries), and the Rust toolchain (expected to be installed by rustup already).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null; then
  echo "setup: cargo not found; install Rust with rustup first" >&2
  exit 1
fi

# libclang-dev: bindgen in the fmi crate; valgrind: the memory check; g++: libFuzzer (fuzz/);
# binutils: strip for the FMU binaries, readelf/nm for the portability tests.
DEBIAN_PACKAGES=(libclang-dev valgrind g++ binutils)
# libtbb12: the Ecos co-simulation engine (PyPI ecospy) links it; tests/test_ecos.py runs the SSP in Ecos.
DEBIAN_PACKAGES+=(libtbb12)
missing=()
for pkg in "${DEBIAN_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
if ! .venv/bin/python -c "import fmpy, numpy, scipy, matplotlib, pytest, ziglang" 2>/dev/null \
   || ! cmp -s requirements.txt .venv/.requirements.installed; then
  echo "setup: installing Python packages"
  .venv/bin/pip install -q --disable-pip-version-check -r requirements.txt
  cp requirements.txt .venv/.requirements.installed
fi
