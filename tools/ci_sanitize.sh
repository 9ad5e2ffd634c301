#!/usr/bin/env bash
# The sanitizer step of CI (docs/fuzzing.md): a second build, in build-asan, with clang,
# AddressSanitizer + UndefinedBehaviorSanitizer (TANGLE_SANITIZE) and the libFuzzer harnesses
# (TANGLE_FUZZ); then the unit tests (labels scenes, sim, perception; not the cli suite, whose
# every test starts the whole program, nor the accuracy suite: CI's time) and the bounded fuzz
# runs (label fuzz) under it; the physics sweeps at their quick size (TANGLE_QUICK_PHYSICS). Stops at the first sanitizer report.
# Needs clang-15 and libfuzzer-15-dev (tools/setup.sh installs them). A compiler launcher such
# as ccache is taken from the CMAKE_CXX_COMPILER_LAUNCHER environment variable, if set.
#   usage: tools/ci_sanitize.sh [--build-dir DIR] [--no-fuzz]
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="$here/build-asan"
fuzz=1
while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) build_dir="$2"; shift ;;
    --no-fuzz) fuzz=0 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "ci_sanitize.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done

start=$(date +%s)
targets=(tangle_scenes_tests tangle_sim_tests tangle_perception_tests)
labels='scenes|sim|perception'
fuzz_flag=OFF
if [ "$fuzz" -eq 1 ]; then
  targets+=(tangle_fuzzers)
  labels+='|fuzz'
  fuzz_flag=ON
fi
echo "sanitize: configuring in $build_dir (clang-15, ASan + UBSan, -O1, fuzz $fuzz_flag)"
cmake -S "$here" -B "$build_dir" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_C_COMPILER=clang-15 -DCMAKE_CXX_COMPILER=clang++-15 \
  -DTANGLE_SANITIZE=ON -DTANGLE_FUZZ="$fuzz_flag" -DTANGLE_BUILD_BENCHMARKS=OFF >/dev/null
echo "sanitize: building ${targets[*]} with -j2"
cmake --build "$build_dir" -j2 --target "${targets[@]}"
built=$(date +%s)
echo "sanitize: build took $(( built - start )) s"

export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:abort_on_error=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
export TANGLE_QUICK_PHYSICS=1
# TubesIo.PerceiveCommand runs the tangle CLI, which this step does not build (only the
# three test binaries and the fuzzers); it runs in the main suite.
ctest --test-dir "$build_dir" --output-on-failure -j2 -L "^($labels)\$" \
  -E '^TubesIo\.PerceiveCommand$'
echo "sanitize: tests took $(( $(date +%s) - built )) s; step total $(( $(date +%s) - start )) s"
