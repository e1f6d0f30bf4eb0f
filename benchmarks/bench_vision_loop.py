"""Benchmark of vision in the loop: ``python benchmarks/bench_vision_loop.py [--sizes 640x480 384x288]``.

Results are recorded in docs/performance.md, section "Issue 6 — vision in the loop". For each frame size
one head-on encounter (R = 10 m at 64 m/s, 30 s before the crossing) is flown with every frame rendered,
detected and measured, on one thread, and the time per frame of each stage is printed together with
the ideal run of the same encounter (the simulator's projection) for comparison. Speed is never asserted.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("RAYON_NUM_THREADS", "1")

import cv2  # noqa: E402

cv2.setNumThreads(1)

from skysentry.sim import EncounterConfig  # noqa: E402
from skysentry.sim.vision import VisionConfig, run_encounter, run_vision_encounter  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", nargs="+", default=["640x480", "384x288"], help="frame sizes WxH")
    args = ap.parse_args()
    enc = EncounterConfig(intruder_size=10.0, intruder_speed=64.0, t_before=30.0, t_after=3.0, seed=1)
    print(f"load average {os.getloadavg()[0]:.2f}")
    print("| frame | frames | render ms | detect ms | extract ms | simulate ms | total ms/frame | encounter s |")
    print("|---|---|---|---|---|---|---|---|")
    for size in args.sizes:
        w, h = (int(x) for x in size.split("x"))
        run = run_vision_encounter(enc, VisionConfig(width=w, height=h), record=False)
        n = run.frames["t"].size
        t = run.timing
        ms = {k: 1000.0 * v / n for k, v in t.items()}
        print(
            f"| {w}×{h} | {n} | {ms['render']:.2f} | {ms['detect']:.2f} | {ms['extract']:.2f} | "
            f"{ms['simulate']:.3f} | {ms['total']:.2f} | {t['total']:.2f} |"
        )
    t0 = time.perf_counter()
    run_encounter(enc, perception="ideal", record=False)
    print(f"ideal perception, same encounter: {1000.0 * (time.perf_counter() - t0):.1f} ms")


if __name__ == "__main__":
    main()
