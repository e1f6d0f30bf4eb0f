"""Benchmark of the decide stage (issue 3): per-sample cost of the rate estimator and the decider.

Run on demand: ``python benchmarks/bench_decide.py``. Never part of the test suite.
"""

from __future__ import annotations

import time

import numpy as np

from skysentry.decide import Decider, RateEstimator, decide_track, derive_thresholds


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    n = 1_000_000
    t = np.cumsum(np.full(n, 0.07))
    v = np.sin(t)
    for horizon in (5, 20, 100):
        dt = best_of(lambda h=horizon: RateEstimator(h).push_many(t, v))
        print(f"RateEstimator.push_many N={horizon:3d}: {dt / n * 1e9:7.1f} ns/sample")
    m = 200_000
    s = np.arange(m) * 0.07
    x = 10 * np.sin(s)
    sx = 2 + np.abs(np.cos(s))
    dt = best_of(lambda: decide_track(s, x, x, sx, sx))
    print(f"decide_track (4 channels, N=20):  {dt / m * 1e9:7.1f} ns/sample")
    k = 20_000
    d = Decider()
    t0 = time.perf_counter()
    for i in range(k):
        d.step(s[i], x[i], x[i], sx[i], sx[i])
    print(f"Decider.step from Python:         {(time.perf_counter() - t0) / k * 1e6:7.2f} us/sample")
    dt = best_of(derive_thresholds, repeat=3)
    print(f"derive_thresholds (paper sweeps): {dt * 1e3:7.1f} ms")


if __name__ == "__main__":
    main()
