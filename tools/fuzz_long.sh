#!/usr/bin/env bash
# A long fuzzing run (docs/fuzzing.md): every libFuzzer harness of a TANGLE_FUZZ build for
# RUNS inputs (default 10^6), at most P harnesses at a time (default 1; the machine is shared),
# each through tests/fuzz/run_fuzzer.sh (fixed seed, 10 s per input = hang, 2 GiB = out of
# memory). Prints one line per harness: inputs, seconds, result, and where a failing input was
# saved; exit status non-zero if any harness found something.
#   usage: tools/fuzz_long.sh [--build-dir DIR] [--runs N] [--parallel P] [HARNESS...]
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="$here/build-asan"
runs=1000000
parallel=1
names=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) build_dir="$2"; shift ;;
    --runs) runs="$2"; shift ;;
    --parallel) parallel="$2"; shift ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    -*) echo "fuzz_long.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) names+=("$1") ;;
  esac
  shift
done
case "$runs$parallel" in
  *[!0-9]*) echo "fuzz_long.sh: --runs and --parallel take positive integers, got '$runs' '$parallel'" >&2; exit 2 ;;
esac
if [ ${#names[@]} -eq 0 ]; then
  for dir in "$here"/tests/fuzz/corpus/*/; do names+=("$(basename "$dir")"); done
fi
out="$build_dir/fuzz-long"
mkdir -p "$out"

run_one() {
  local name="$1" harness="$build_dir/tests/fuzz/fuzz_$1" start rc
  if [ ! -x "$harness" ]; then
    echo "fuzz_long.sh: $harness: not built (cmake --build $build_dir --target tangle_fuzzers)" >&2
    return 2
  fi
  start=$(date +%s)
  rc=0
  bash "$here/tests/fuzz/run_fuzzer.sh" "$harness" "$here/tests/fuzz/corpus/$name" \
    "$out/$name" "$runs" >"$out/$name.log" 2>&1 || rc=$?
  local found
  found=$(ls "$out/$name"/crash-* "$out/$name"/timeout-* "$out/$name"/oom-* \
             "$out/$name"/leak-* 2>/dev/null | tr '\n' ' ' || true)
  printf '%-17s %8s inputs %6d s  exit %d  %s\n' "$name" "$runs" "$(( $(date +%s) - start ))" \
    "$rc" "${found:-clean}"
  return "$rc"
}
export -f run_one
export here build_dir runs out
printf '%s\n' "${names[@]}" | xargs -P "$parallel" -I{} bash -c 'run_one "$1"' _ {}
