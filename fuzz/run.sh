#!/usr/bin/env bash
# Coverage-guided fuzzing of the profile parser and the FMU-state decoder, on stable Rust.
#
#   fuzz/run.sh [seconds]      build, then run every target for `seconds` each (default 20: CI)
#   fuzz/run.sh 3600           a long run: one hour per target
#   FUZZ_TARGETS="state" fuzz/run.sh 600    only some targets
#
# cargo-fuzz needs a nightly toolchain; this script passes the same coverage instrumentation
# (SanitizerCoverage: 8-bit counters, PC table, compare tracing) through RUSTFLAGS to stable
# rustc and links libFuzzer from the libfuzzer-sys crate. No AddressSanitizer (nightly only): the
# code under test is safe Rust, and debug assertions and overflow checks are on instead.
#
# Seeds are read from fuzz/corpus/<target>/ (committed, never written); what the fuzzer learns
# goes to fuzz/target/corpus/<target>/ and is kept between runs. A failing input is written to
# fuzz/artifacts/<target>/ and the script exits non-zero; replay it with
#   fuzz/target/x86_64-unknown-linux-gnu/release/<target> fuzz/artifacts/<target>/<file>
set -euo pipefail
cd "$(dirname "$0")"

seconds=${1:-20}
if ! [[ $seconds =~ ^[0-9]+$ ]]; then
  echo "usage: fuzz/run.sh [seconds per target]" >&2
  exit 2
fi
targets=${FUZZ_TARGETS:-profile_parse state}
triple=x86_64-unknown-linux-gnu

# With an explicit --target, RUSTFLAGS reach only the code built for the target (the fuzzed
# crates), not build scripts or proc macros, exactly as cargo-fuzz does it.
export RUSTFLAGS="--cfg fuzzing -Cpasses=sancov-module \
-Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters \
-Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares \
-Cllvm-args=-sanitizer-coverage-stack-depth \
-Cdebug-assertions -Coverflow-checks"
start=$(date +%s)
cargo build --release --locked --target "$triple" --target-dir target --bins
echo "fuzz/run.sh: build took $(($(date +%s) - start)) s"

failed=()
for t in $targets; do
  mkdir -p "target/corpus/$t" "artifacts/$t"
  echo "fuzz/run.sh: $t for ${seconds} s"
  if ! "target/$triple/release/$t" \
    -max_total_time="$seconds" \
    -timeout=10 \
    -rss_limit_mb=2048 \
    -print_final_stats=1 \
    -artifact_prefix="artifacts/$t/" \
    "target/corpus/$t" "corpus/$t"; then
    failed+=("$t")
  fi
done

if ((${#failed[@]})); then
  echo "fuzz/run.sh: FAILED: ${failed[*]} (inputs in fuzz/artifacts/)" >&2
  exit 1
fi
echo "fuzz/run.sh: no failure in ${targets} (${seconds} s each)"
