#!/usr/bin/env bash
# Coverage-guided fuzzing of the profile parser and the FMU-state decoder, on stable Rust.
#
#   fuzz/run.sh                the check (CI): every target from the committed seeds with a fixed
#                              seed and a fixed number of inputs: a build tries the same inputs
#                              every time it runs
#   fuzz/run.sh 3600           exploration: a random seed, one hour per target, learning a corpus
#   fuzz/run.sh 0              build only
#   FUZZ_TARGETS="state" fuzz/run.sh 600    only some targets
#
# cargo-fuzz needs a nightly toolchain; this script passes the same coverage instrumentation
# (SanitizerCoverage: 8-bit counters, PC table, compare tracing) through RUSTFLAGS to stable
# rustc and links libFuzzer from the libfuzzer-sys crate. No AddressSanitizer (nightly only): the
# code under test is safe Rust, and debug assertions and overflow checks are on instead.
#
# Seeds are read from fuzz/corpus/<target>/ (committed, never written). The check starts each
# target from those seeds alone (its finds go to a scratch directory and are dropped), with
# libFuzzer's -seed=1 and -runs from RUNS below (10 to 30 s per target here). Exploration
# keeps what it learns in fuzz/target/corpus/<target>/ between runs. libFuzzer's output goes to
# fuzz/target/logs/<target>.log. A failing input is written to fuzz/artifacts/<target>/, the
# script prints the end of the log and exits non-zero; replay the input with
#   fuzz/target/x86_64-unknown-linux-gnu/release/<target> fuzz/artifacts/<target>/<file>
# and, once fixed, commit it to fuzz/corpus/<target>/ so that every later check replays it.
set -euo pipefail
cd "$(dirname "$0")"

seconds=${1:-check}
if ! [[ $seconds =~ ^([0-9]+|check)$ ]]; then
  echo "usage: fuzz/run.sh [seconds per target]" >&2
  exit 2
fi
targets=${FUZZ_TARGETS:-profile_parse state}
# Inputs per target for the check (the state target steps both models, so it is slower).
declare -A RUNS=([profile_parse]=800000 [state]=20000)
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
if [[ $seconds == 0 ]]; then
  exit 0 # build only (libFuzzer would read -max_total_time=0 as "no limit")
fi

# The check runs each target with address-space randomization off and a fixed environment:
# libFuzzer's choices follow the coverage it sees, which (through the stack-depth counters and
# compared values) depends on where the stack and heap lie, so with ASLR two runs from the same
# seed part ways within seconds. (A build elsewhere lays its code out differently and may take
# other paths; a failing input, written to artifacts/, replays the same anywhere.)
runner=()
if [[ $seconds == check ]] && setarch "$(uname -m)" -R true 2>/dev/null; then
  runner=(env -i "PATH=$PATH" LC_ALL=C setarch "$(uname -m)" -R)
fi

failed=()
stamp=$(mktemp)
scratch=$(mktemp -d)
trap 'rm -rf "$stamp" "$scratch"' EXIT
for t in $targets; do
  mkdir -p "target/corpus/$t" "target/logs" "artifacts/$t" "$scratch/$t"
  log="target/logs/$t.log"
  if [[ $seconds == check ]]; then
    # The seeds as a sorted list, not a directory: libFuzzer would take them in readdir order,
    # which differs between file systems, and so would the inputs it goes on to try.
    seeds=$(find "corpus/$t" -type f | LC_ALL=C sort | paste -sd, -)
    how=(-seed=1 -runs="${RUNS[$t]}" -reload=0 -seed_inputs="$seeds" "$scratch/$t")
    echo "fuzz/run.sh: $t, ${RUNS[$t]} inputs from seed 1 (log: fuzz/$log)"
  else
    how=(-max_total_time="$seconds" "target/corpus/$t" "corpus/$t")
    echo "fuzz/run.sh: $t for ${seconds} s (log: fuzz/$log)"
  fi
  dict=()
  if [[ -f dict/$t.dict ]]; then
    dict=(-dict="dict/$t.dict")
  fi
  if "${runner[@]}" "target/$triple/release/$t" "${dict[@]}" \
    -timeout=10 \
    -rss_limit_mb=2048 \
    -print_final_stats=1 \
    -artifact_prefix="artifacts/$t/" \
    "${how[@]}" 2>"$log"; then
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
echo "fuzz/run.sh: no failure in ${targets}"
