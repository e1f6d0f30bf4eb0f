"""Benchmark: one call of the stand-alone morphology (``skysentry._core.morphology``, what
``skysentry.detect.morphology`` and the real profile's every frame call), against OpenCV's bottom-hat.

Run: ``python benchmarks/bench_morphology_call.py [--sizes 640x512 1920x1080] [--calls 300]``.

Two settings per size, each in a fresh interpreter (``subprocess``), so that the first one sees a
process whose heap has not grown yet — where each call's scratch used to be mapped anew (page faults)
until session 13 (docs/performance.md §"Session 13"):

* **fresh**: ``--calls`` calls straight after import, mean per call;
* **warm**: the same after 50 warm-up calls, best of 5 rounds.

Printed beside each: ``cv2.morphologyEx(MORPH_BLACKHAT, 5×5)`` on the same u8 frame (warm, best of 5)
and the ratio ours ÷ OpenCV, plus the minor page faults per call of ours. Frame: uniform random grey
levels 100–139 (u8).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time
import numpy as np
from skysentry import _core
h, w, calls, warm = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "warm"
# drawn as u8 directly: no frame-sized float temporary is freed before the first call (a freed large
# block raises glibc's mmap threshold and would make the "fresh" process warm already)
frame = np.random.default_rng(0).integers(100, 140, (h, w), dtype=np.uint8)
def run(n):
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t = time.perf_counter()
    for _ in range(n):
        _core.morphology(frame)
    return (time.perf_counter() - t) / n, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / n
if warm:
    run(50)
    t, faults = min(run(calls) for _ in range(5))
else:
    t, faults = run(calls)
import cv2
k = np.ones((5, 5), np.uint8)
cv = []
for _ in range(5):
    t0 = time.perf_counter()
    for _ in range(calls):
        cv2.morphologyEx(frame, cv2.MORPH_BLACKHAT, k)
    cv.append((time.perf_counter() - t0) / calls)
print(json.dumps({"ours_s": t, "faults": faults, "cv2_s": min(cv)}))
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["640x512", "1920x1080"], metavar="WxH")
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args(argv)
    print("| size | setting | ours (µs a call) | page faults a call | OpenCV bottom-hat (µs) | ours ÷ OpenCV |")
    print("|---|---|---|---|---|---|")
    for size in args.sizes:
        w, h = (int(v) for v in size.split("x"))
        for setting in ("fresh", "warm"):
            out = subprocess.run(
                [sys.executable, "-c", CHILD, str(h), str(w), str(args.calls), setting],
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            r = json.loads(out.strip().splitlines()[-1])
            print(
                f"| {size} | {setting} | {r['ours_s'] * 1e6:.0f} | {r['faults']:.0f} | "
                f"{r['cv2_s'] * 1e6:.0f} | {r['ours_s'] / r['cv2_s']:.2f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
