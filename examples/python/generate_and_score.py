#!/usr/bin/env python3
"""Generate a scene in memory, perceive it with both built-in pipelines, score them.

    python3 examples/python/generate_and_score.py [SPEC] [SEED]

No files are written: the cloud is a numpy view on the C++ frame, and the metrics are the
content of the metrics.json that `tangle evaluate` would write.
"""
import sys

import numpy as np

import tangle


def main():
    spec = sys.argv[1] if len(sys.argv) > 1 else "paper_bin_5"
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    scene = tangle.generate(spec, seed=seed)
    measured = np.isfinite(scene.cloud[..., 2])
    print("%s seed %d: %d tubes, cloud %s, %d measured points, median depth %.3f m"
          % (spec, seed, len(scene.truth.tubes), scene.cloud.shape, measured.sum(),
             np.median(scene.depth[measured])))
    print("%-10s %8s %8s %8s %13s %9s" % ("pipeline", "correct", "partial", "missed",
                                            "micro-recall", "time [s]"))
    for pipeline in ("organized", "paper"):
        tubes = tangle.perceive(scene, pipeline=pipeline)
        m = tangle.evaluate(scene, tubes)
        print("%-10s %8d %8d %8d %13.3f %9.3f" % (pipeline, m.correct_count, m.partial_count,
                                                  m.missed_count, m.micro_recall,
                                                  m.timing.total_s))


if __name__ == "__main__":
    main()
