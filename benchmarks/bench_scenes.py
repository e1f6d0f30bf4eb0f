"""Benchmark of the renderer, the sky mask and the evaluator scoring: ``python benchmarks/bench_scenes.py``.

Results are recorded in docs/performance.md, section "Issue 5 — scenes and evaluation". Measures, on
one thread: ``Renderer.frame`` (canvas warp + intruder + noise) at several sizes, frame rendering with
PNG output, ``estimate_sky_mask`` on one frame with ground, and ZFA scoring of a 20×300-frame table.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

cv2.setNumThreads(1)

from skysentry.detect.sky import estimate_sky_mask  # noqa: E402
from skysentry.evaluate.dataset import Truth  # noqa: E402
from skysentry.evaluate.zfa import RuleTrack, score_rule  # noqa: E402
from skysentry.scenes import (  # noqa: E402
    CameraConfig,
    GroundConfig,
    Renderer,
    SceneConfig,
    SequenceConfig,
    render_sequence,
)


def _rate(fn, n: int) -> float:
    fn(0)
    t = time.perf_counter()
    for k in range(1, n + 1):
        fn(k)
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=200)
    args = ap.parse_args()
    print("| what | size | rate |")
    print("|---|---|---|")
    for w, h in ((320, 240), (480, 360), (640, 480), (1280, 960)):
        r = Renderer(SceneConfig(camera=CameraConfig(width=w, height=h, focal_px=900.0)))
        fps = _rate(lambda k, r=r: r.frame(k, (5.0, -3.0, 2500.0 - 8.5 * k)), args.frames)
        print(f"| Renderer.frame (intruder in view) | {w}×{h} | {fps:.0f} frames/s |")
    with tempfile.TemporaryDirectory() as d:
        cfg = SequenceConfig(
            scene=SceneConfig(camera=CameraConfig(width=640, height=480)), n_frames=args.frames
        )
        t = time.perf_counter()
        render_sequence(cfg, os.path.join(d, "s"), show_progress=False)
        print(
            f"| render_sequence incl. PNG writing | 640×480 | {args.frames / (time.perf_counter() - t):.0f} frames/s |"
        )
    g = Renderer(
        SceneConfig(camera=CameraConfig(width=640, height=480), ground=GroundConfig(horizon_row=380.0))
    )
    img = g.frame(0)[0]
    t = time.perf_counter()
    for _ in range(10):
        estimate_sky_mask(img)
    print(
        f"| estimate_sky_mask (one frame with ground) | 640×480 | {(time.perf_counter() - t) / 10 * 1e3:.0f} ms |"
    )
    rng = np.random.default_rng(0)
    n = 300
    tracks, truths = {}, {}
    for i in range(20):
        pres = np.arange(n) >= 180
        truths[f"s{i}"] = Truth(
            pres,
            np.where(pres, 50.0, np.nan),
            np.where(pres, 40.0, np.nan),
            np.full(n, 2.0),
            np.full(n, 2.0),
            np.linspace(3000, 1900, n),
        )
        tracks[f"s{i}"] = RuleTrack(
            rng.random(n), rng.integers(0, 80, n).astype(float), rng.integers(0, 100, n).astype(float)
        )
    t = time.perf_counter()
    for view in ("paper", "continuous"):
        score_rule("x", tracks, truths, {k: 10.0 for k in tracks}, margin=3.0, view=view)
    print(
        f"| ZFA scoring, 20 sequences × 300 frames, both views | – | {(time.perf_counter() - t) * 1e3:.1f} ms |"
    )


if __name__ == "__main__":
    main()
