#!/usr/bin/env bash
# Coverage-guided fuzzing of the profile parser and the FMU-state decoder, on stable Rust.
#
#   fuzz/run.sh [seconds]      build, then run every target for `seconds` each (default 20: CI)
#   fuzz/run.sh 3600           a long run: one hour per target
#   fuzz/run.sh 0              build only
#   FUZZ_TARGETS="state" fuzz/run.sh 600    only some targets
#
# cargo-fuzz needs a nightly toolchain; this script passes the same coverage instrumentation
# (SanitizerCoverage: 8-bit counters, PC table, compare tracing) through RUSTFLAGS to stable
# rustc and links libFuzzer from the libfuzzer-sys crate. No AddressSanitizer (nightly only): the
# code under test is safe Rust, and debug assertions and overflow checks are on instead.
#
# Seeds are read from fuzz/corpus/<target>/ (committed, never written); what the fuzzer learns
# goes to fuzz/target/corpus/<target>/ and is kept between runs; libFuzzer's output goes to
# fuzz/target/logs/<target>.log. A failing input is written to fuzz/artifacts/<target>/, the
# script prints the end of the log and exits non-zero; replay the input with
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
cargo build --release --target "$triple" --target-dir target --bins
echo "fuzz/run.sh: build took $(($(date +%s) - start)) s"
if ((seconds == 0)); then
  exit 0 # build only (libFuzzer would read -max_total_time=0 as "no limit")
fi

failed=()
stamp=$(mktemp)
trap 'rm -f "$stamp"' EXIT
for t in $targets; do
  mkdir -p "target/corpus/$t" "target/logs" "artifacts/$t"
  log="target/logs/$t.log"
  echo "fuzz/run.sh: $t for ${seconds} s (log: fuzz/$log)"
  dict=()
  if [[ -f dict/$t.dict ]]; then
    dict=(-dict="dict/$t.dict")
  fi
  if "target/$triple/release/$t" "${dict[@]}" \
    -max_total_time="$seconds" \
    -timeout=10 \
    -rss_limit_mb=2048 \
    -print_final_stats=1 \
    -artifact_prefix="artifacts/$t/" \
    "target/corpus/$t" "corpus/$t" 2>"$log"; then
    grep -E '^#[0-9]+[[:space:]]+DONE|^stat::(number_of_executed_units|new_units_added|slowest_unit_time_sec)' "$log" || true
  else
    failed+=("$t")
    tail -n 60 "$log" >&2
  fi
done

if ((${#failed[@]})); then
  echo "fuzz/run.sh: FAILED: ${failed[*]}; the failing inputs:" >&2
  for t in "${failed[@]}"; do
    find "artifacts/$t" -type f -newer "$stamp" | while read -r f; do
      echo "  fuzz/target/$triple/release/$t fuzz/$f" >&2
    done
  done
  exit 1
fi
echo "fuzz/run.sh: no failure in ${targets} (${seconds} s each)"
