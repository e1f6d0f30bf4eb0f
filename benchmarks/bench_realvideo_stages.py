"""Benchmark: where the real-video front end's time goes, stage by stage (session 5, docs/performance.md
"Session 5 — real front end speed").

Run: ``python benchmarks/bench_realvideo_stages.py [--sizes 640x512 1920x1080] [--frames 40] [--cpu]``
under the ``PYTHONPATH`` of the tree to measure (it uses only the public ``Detector`` and the names of
the stage functions, so it runs unchanged on older trees: A/B by running it under each tree).

The default ``Detector()`` (real profile) steps through the benchmark's panning textured scene
(``skysentry.detect.bench._pan_frames``: 1 × 2 px a frame, so the motion estimate is accepted and every
shift runs). The per-stage times come from ``cProfile`` (own time of each stage function, mean per
frame); ``--cpu`` uses the process's CPU time as the clock (with ``RAYON_NUM_THREADS=1`` and
``OPENBLAS_NUM_THREADS=1`` it is the single-core cost, less sensitive to other processes than the wall
clock on a shared machine). The whole step is timed separately without the profiler: best and median
of ``--frames`` frames, wall clock.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import re
import time

import numpy as np

#: stage label of each profiled function (name as cProfile reports it)
STAGES = {
    "morphology": "morphology",
    "normalised_evidence": "normalisation",
    "_raw_fft": "motion: FFTs",
    "resize": "motion: reduction",
    "area_reduce": "motion: reduction",
    "clutter_update": "clutter",
    "clutter_evidence": "clutter + mask + likelihood + baseline",
    "bounded_likelihood": "likelihood",
    "shift": "posterior shift",
    "step": "HMM step",
    "posterior": "posterior copy",
    "pooled_rules": "pooled rules",
    "argmax_masked": "argmax",
    "argmax": "argmax",
    "where": "np.where copies",
}


def _frames(h: int, w: int) -> list[np.ndarray]:
    from skysentry.detect.bench import _pan_frames

    return _pan_frames(h, w)


def run(size: str, n: int, cpu: bool) -> dict[str, float]:
    from skysentry import Detector

    w, h = (int(v) for v in size.split("x"))
    frames = _frames(h, w)
    det = Detector((h, w))
    for k in range(5):
        det.step(frames[k % len(frames)])
    ts = []
    for k in range(n):
        t0 = time.perf_counter()
        det.step(frames[k % len(frames)])
        ts.append(time.perf_counter() - t0)
    prof = cProfile.Profile(time.process_time) if cpu else cProfile.Profile()
    prof.enable()
    for k in range(n):
        det.step(frames[k % len(frames)])
    prof.disable()
    st = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    out: dict[str, float] = {}
    total = 0.0
    for (file, _line, name), (_cc, _nc, tt, _ct, _callers) in st.items():
        total += tt
        if file == "~":  # a built-in: "<built-in method skysentry._core.morphology>",
            # "<method 'step' of 'skysentry._core.HmmFilter' objects>", "<built-in function resize>"
            m = re.match(r"<(?:built-in method|built-in function|method) '?([\w.]+)'?( of '([\w.]+)')?", name)
            if m is None or m.group(3) not in (None, "skysentry._core.HmmFilter", "numpy.ndarray"):
                continue
            key = m.group(1).rsplit(".", 1)[-1]
            if m.group(3) is None and key in ("step", "shift", "posterior"):
                continue
        else:
            key = name if name == "_raw_fft" else ""
        label = STAGES.get(key)
        if label is not None:
            out[label] = out.get(label, 0.0) + tt * 1e3 / n
    out["everything else"] = total * 1e3 / n - sum(out.values())
    out["step best (wall)"] = min(ts) * 1e3
    out["step median (wall)"] = float(np.median(ts)) * 1e3
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["640x512", "1920x1080"])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--cpu", action="store_true", help="process CPU time as the profiler's clock")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    res = {s: run(s, args.frames, args.cpu) for s in args.sizes}
    clock = "CPU" if args.cpu else "wall"
    print(
        f"load average {load:.1f} → {os.getloadavg()[0]:.1f}; RAYON_NUM_THREADS="
        f"{os.environ.get('RAYON_NUM_THREADS', 'default')}; stage times: {clock} clock, ms per frame"
    )
    labels: list[str] = []
    for r in res.values():
        labels += [k for k in r if k not in labels]
    print("| stage | " + " | ".join(args.sizes) + " |")
    print("|---|" + "---|" * len(args.sizes))
    for lab in labels:
        print(f"| {lab} | " + " | ".join(f"{res[s].get(lab, 0.0):.2f}" for s in args.sizes) + " |")


if __name__ == "__main__":
    main()
