#!/usr/bin/env bash
# One bounded libFuzzer run, as the CTest label `fuzz` does it (docs/fuzzing.md):
#   run_fuzzer.sh HARNESS SEED_DIR WORK_DIR RUNS [extra libFuzzer flags...]
# Reads the seeds, then tries RUNS mutated inputs with a fixed seed (same inputs every time).
# New inputs go to WORK_DIR/corpus (emptied first, so the seed corpus in the repository is
# never written), a failing input to WORK_DIR/crash-* etc. Exit status non-zero on a finding:
# a crash, a sanitizer report, an exception other than InputError, a leak, an input slower
# than 10 s (hang) or a process above 2 GiB.
set -euo pipefail
if [ $# -lt 4 ]; then
  echo "usage: run_fuzzer.sh HARNESS SEED_DIR WORK_DIR RUNS [libFuzzer flags...]" >&2
  exit 2
fi
harness="$1" seeds="$2" work="$3" runs="$4"
shift 4
[ -d "$seeds" ] || { echo "run_fuzzer.sh: seed folder $seeds: no such folder" >&2; exit 2; }
rm -rf "$work/corpus" "$work"/crash-* "$work"/timeout-* "$work"/oom-* "$work"/leak-* \
  "$work"/slow-unit-*
mkdir -p "$work/corpus"
start=$(date +%s)
"$harness" -runs="$runs" -seed=1 -timeout=10 -rss_limit_mb=2048 -max_len=8192 \
  -print_final_stats=1 -artifact_prefix="$work/" "$@" "$work/corpus" "$seeds"
echo "run_fuzzer.sh: $(basename "$harness"): $runs runs in $(( $(date +%s) - start )) s"
