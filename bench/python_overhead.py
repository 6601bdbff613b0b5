#!/usr/bin/env python3
"""The overhead of a Python call over the C++ call it makes (issue 19): the statistical filter
(k 50, h 1.0) on 1 M points, called from Python with a slampost.Cloud (no conversion) and with a
float64 numpy array (copied into float32), against the library's own time of the same stage
(StageResult.seconds, measured inside the C++ call). The difference is what Python adds:
argument conversion, the stage lookup and validation, the kept cloud's select, the result
object. Medians of 5 runs each.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_overhead.py [--points 1000000] [--threads 0]
"""

import argparse
import statistics
import time

import numpy as np

import slampost


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args()
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(a.points, 3))
    cloud = slampost.Cloud(pts)
    for label, arg in (("slampost.Cloud", cloud), ("numpy float64 array", pts)):
        walls, inner = [], []
        for _ in range(a.runs):
            t0 = time.perf_counter()
            r = slampost.filter("statistical", arg, k=50, std=1.0, threads=a.threads)
            walls.append(time.perf_counter() - t0)
            inner.append(r.seconds)
        w, c = statistics.median(walls), statistics.median(inner)
        print(f"{label:20s}: Python call {w:.4f} s, C++ stage {c:.4f} s, overhead {w - c:.4f} s "
              f"= {100 * (w - c) / c:.2f} % ({a.points} points, kept {len(r.kept)})")


if __name__ == "__main__":
    main()
