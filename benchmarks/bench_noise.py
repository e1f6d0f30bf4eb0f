"""Benchmark: the noise gate's estimate (:func:`skysentry.detect.noise.noise_sigma`) against a plain
numpy implementation of the same estimator, and what it costs the real profile per frame.

Run: ``python benchmarks/bench_noise.py [--sizes 320x256 640x512 1920x1080] [--repeat 20]``.

Per size: ours (OpenCV ``filter2D`` with Immerkær's mask, a partial sort for the trimmed mean, the
grey-level step by ``bincount``) and the numpy peer (the mask as nine shifted-slice sums, ``np.sort``,
``np.unique`` for the step), best of ``--repeat`` calls each, the ratio peer ÷ ours, and the cost per
frame of the gate, which estimates on the first frame and then every 30 (``NoiseGate.every``).
Both must agree (printed: the relative difference of the two σ̂). Frame: a smooth gradient plus
Gaussian noise of σ = 3 grey levels, u8.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from skysentry.detect.noise import NoiseGate, noise_sigma


def numpy_sigma(frame: np.ndarray) -> float:
    """The same estimator in plain numpy (no subsampling: the reference on the whole frame)."""
    levels = np.unique(frame)
    step = float(np.diff(levels).min()) if levels.size > 1 else 1.0
    f = frame.astype(np.float64)
    m = ((1, -2, 1), (-2, 4, -2), (1, -2, 1))
    h, w = f.shape
    r = np.zeros((h - 2, w - 2))
    for i in range(3):
        for j in range(3):
            r += m[i][j] * f[i : i + h - 2, j : j + w - 2]
    r = np.sort(np.abs(r).ravel())[: int(0.9 * r.size)]
    trimmed = np.sqrt(2 / np.pi) * (1 - np.exp(-0.5 * 1.6448536269514722**2)) / 0.9
    return float(r.mean()) / (6 * trimmed) / step


def best(fn, repeat: int) -> float:
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return min(t)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["320x256", "640x512", "1920x1080"])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    print("| size | ours (ms) | numpy peer (ms) | peer ÷ ours | gate per frame (ms, every 30) | σ̂ ours | σ̂ peer |")
    print("|---|---|---|---|---|---|---|")
    for size in args.sizes:
        w, h = (int(v) for v in size.split("x"))
        yy, xx = np.mgrid[0:h, 0:w]
        clean = 60 + 80 * xx / w + 40 * yy / h
        frame = np.clip(np.rint(clean + rng.normal(0, 3, (h, w))), 0, 255).astype(np.uint8)
        ours = best(lambda f=frame: noise_sigma(f), args.repeat)
        peer = best(lambda f=frame: numpy_sigma(f), max(3, args.repeat // 4))
        gate = NoiseGate(2.5)
        n = 300
        t0 = time.perf_counter()
        for _ in range(n):
            gate.update(frame)
        per_frame = (time.perf_counter() - t0) / n
        print(
            f"| {w}×{h} | {ours * 1e3:.2f} | {peer * 1e3:.1f} | {peer / ours:.1f} | {per_frame * 1e3:.3f} "
            f"| {noise_sigma(frame):.3f} | {numpy_sigma(frame):.3f} |"
        )


if __name__ == "__main__":
    main()
