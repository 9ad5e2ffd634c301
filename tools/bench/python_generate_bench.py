#!/usr/bin/env python3
"""Cost of generating a scene from Python against the C++ call, in the same run.

    python3 tools/bench/python_generate_bench.py [SPEC] [RUNS]

Each round times tangle.generate(SPEC) (wall clock around the Python call: spec lookup,
argument conversion, the C++ GenerateScene, wrapping the Scene) and, interleaved, the bare
C++ GenerateScene of the same spec timed inside C++ (tangle._core._bench_generate_cpp).
Prints the median of RUNS rounds of each and their ratio (goal: <= 1.10). Never fails on time.
"""
import statistics
import sys
import time

import tangle
from tangle import _core


def main():
    spec = sys.argv[1] if len(sys.argv) > 1 else "paper_bin_10"
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    tangle.generate(spec)  # warm-up: first touch of the libraries and assets
    python_s, cpp_s = [], []
    for _ in range(runs):
        start = time.perf_counter()
        scene = tangle.generate(spec)
        python_s.append(time.perf_counter() - start)
        del scene
        cpp_s.append(_core._bench_generate_cpp(spec))
    py_med, cpp_med = statistics.median(python_s), statistics.median(cpp_s)
    print("python_generate_bench: %s, %d rounds (interleaved)" % (spec, runs))
    print("  C++ GenerateScene   median %.4f s  (min %.4f, max %.4f)" % (cpp_med, min(cpp_s), max(cpp_s)))
    print("  tangle.generate     median %.4f s  (min %.4f, max %.4f)" % (py_med, min(python_s), max(python_s)))
    print("  ratio python / C++  %.3f  (goal <= 1.10)" % (py_med / cpp_med))


if __name__ == "__main__":
    main()
