"""Benchmark of the detection front end (``skysentry bench detect``; also ``benchmarks/bench_detect.py``).

Measures, at each frame size, the frames per second of each stage (morphology, HMM step + rules,
whole front end) of the **paper profile** and of a plain numpy + OpenCV implementation of the same
pipeline written here the way a researcher would; the paper profile's front end again with the
kernels forced to the baseline x86-64 code (``skysentry._core.set_simd_level('baseline')``: what the
run-time AVX2/AVX-512 dispatch gains), and once more in a fresh process whose main thread stays out
of the worker pool (``SKYSENTRY_JOIN_POOL=0``: what running the caller's share in place gains,
:mod:`skysentry._parallel`); the **real-video profile's** whole front end (the default
``Detector``: morphology, noise normalisation, phase-correlation motion, clutter background, bounded
likelihood, the scene/image filter bank with the posterior shift, rules, M-of-N confirmation) on a
panning textured scene, so that the motion estimate and the shifts run every frame; the
memory-bandwidth bound of the HMM step (bytes it must move per frame ÷ this machine's measured copy
bandwidth); and the peak memory of a detector process at the largest size. The speed-up's two
sides, the paper front end and the numpy whole, are timed in alternating rounds
(:func:`_time_interleaved`), and the range of the rounds' ratios is printed beside it. Speed is never
asserted: this prints (and optionally saves) a table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["DEFAULT_SIZES", "NumpyFrontEnd", "register_bench", "run_bench"]

#: (width, height) of the benchmark.
DEFAULT_SIZES = ((640, 512), (1024, 768), (1920, 1080), (3840, 2160))

_PAPER = [(0, 0), (0, -1), (0, 1), (-1, -1), (-1, 0), (-1, 1)]


class NumpyFrontEnd:
    """The same pipeline in numpy + OpenCV: bottom-hat (cv2), eq. (1)–(2) with shifted slices in
    float32, Greedy 1 (argmax), Greedy 2 (cv2.filter2D with ω, zero border), ISD (linear)."""

    def __init__(self, shape: tuple[int, int], p_enter: float = 0.01, p_exit: float = 0.01) -> None:
        import cv2

        self.cv2 = cv2
        h, w = shape
        self.n = h * w
        self.x = np.full(shape, 1.0 / (self.n + 1), np.float32)
        self.out = 1.0 / (self.n + 1)
        self.pe, self.px = p_enter, p_exit
        self.k = np.ones((5, 5), np.uint8)
        self.omega = np.array([[-1, -1, -1], [-1, 1, -1], [-1, -1, -1]], np.float32)

    def morphology(self, frame: np.ndarray) -> np.ndarray:
        return self.cv2.morphologyEx(frame, self.cv2.MORPH_BLACKHAT, self.k).astype(np.float32)

    def hmm(self, y: np.ndarray) -> None:
        x = self.x
        pred = np.zeros_like(x)
        wgt = (1 - self.px) / len(_PAPER)
        for dr, dc in _PAPER:
            # prediction at (r, c) gathers from (r - dr, c - dc)
            src = x[max(-dr, 0) : x.shape[0] - max(dr, 0), max(-dc, 0) : x.shape[1] - max(dc, 0)]
            pred[max(dr, 0) : x.shape[0] + min(dr, 0), max(dc, 0) : x.shape[1] + min(dc, 0)] += wgt * src
        pred += self.pe / self.n * self.out
        pred_out = max(1.0 - float(pred.sum(dtype=np.float64)), 0.0)  # mass conservation
        u = pred * (y + 1.0)
        s = u.sum(dtype=np.float64) + pred_out
        self.x = u / np.float32(s)
        self.out = pred_out / s

    def rules(self) -> tuple[float, float, float]:
        x = self.x
        g1 = float(x.max())
        _ = np.unravel_index(int(x.argmax()), x.shape)
        z = self.cv2.filter2D(x, -1, self.omega, borderType=self.cv2.BORDER_CONSTANT)
        g2 = float(z.max())
        _ = np.unravel_index(int(z.argmax()), z.shape)
        return g1, g2, 1.0 - self.out

    def step(self, frame: np.ndarray) -> tuple[float, float, float]:
        self.hmm(self.morphology(frame))
        return self.rules()


def _frames(h: int, w: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    base = 120 + 30 * np.linspace(-1, 1, h, dtype=np.float32)[:, None] + np.zeros((1, w), np.float32)
    return [np.clip(base + rng.normal(0, 3, (h, w)), 0, 255).astype(np.uint8) for _ in range(2)]


def _pan_frames(h: int, w: int, n: int = 8, seed: int = 0) -> list[np.ndarray]:
    """A textured scene (smoothed noise, grey 60–180, plus sensor noise) panning by (1, 2) px per
    frame: the real profile's motion estimate is accepted and its shifts run every frame."""
    import cv2

    rng = np.random.default_rng(seed)
    big = rng.normal(0, 1, (h + 2 * n, w + 2 * n)).astype(np.float32)
    big = cv2.GaussianBlur(big, (0, 0), 4.0)
    big = 120 + 60 * big / max(float(np.abs(big).max()), 1e-6)
    return [
        np.clip(big[k : k + h, 2 * k : 2 * k + w] + rng.normal(0, 2, (h, w)), 0, 255).astype(np.uint8)
        for k in range(n)
    ]


def _time(
    fn: Callable[[int], Any], budget: float, min_reps: int = 3, max_reps: int = 200
) -> tuple[float, float]:
    """(best, median) seconds per call of ``fn(i)`` over repetitions filling ``budget`` seconds. The
    machine is shared, so the best repetition is the least disturbed one (as ``timeit`` reports)."""
    fn(0)  # warm-up
    times: list[float] = []
    start = time.perf_counter()
    i = 0
    while i < max_reps and (i < min_reps or time.perf_counter() - start < budget):
        t = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t)
        i += 1
    return min(times), statistics.median(times)


def _time_interleaved(
    fns: dict[str, Callable[[int], Any]], budget: float, rounds: int = 5, max_reps: int = 200
) -> dict[str, dict[str, Any]]:
    """Time several ``fn(i)`` in ``rounds`` alternating rounds (a, b, a, b, …), each round giving
    every function ``budget / rounds / len(fns)`` seconds and at most ``max_reps / rounds``
    repetitions (at least one). Returns per name the best and median seconds per call over all
    rounds and the best of each round (``round_best``).

    The speed-up of ``skysentry bench detect`` is a ratio of two such timings. Timed one after the
    other, the two sides sampled different seconds of a shared machine whose speed drifts within
    minutes, and the faster side's repetitions filled only a few tens of milliseconds; alternated,
    both sample the same stretch of time, and the per-round ratios show how much the machine moved.
    The ratio of two overall bests lies within the range of the rounds' ratios (min n / min o is at
    least n_a / o_a for numpy's best round a and at most n_b / o_b for ours, b).
    """
    if rounds < 1 or not fns:
        raise ValueError("_time_interleaved: needs at least one round and one function")
    per = budget / rounds / len(fns)
    reps = max(1, max_reps // rounds)
    out: dict[str, dict[str, Any]] = {k: {"times": [], "round_best": []} for k in fns}
    for fn in fns.values():
        fn(0)  # warm-up
    i = 0
    for _ in range(rounds):
        for name, fn in fns.items():
            times: list[float] = []
            start = time.perf_counter()
            while len(times) < reps and (not times or time.perf_counter() - start < per):
                t = time.perf_counter()
                fn(i)
                times.append(time.perf_counter() - t)
                i += 1
            out[name]["times"] += times
            out[name]["round_best"].append(min(times))
    for v in out.values():
        v["best"] = min(v["times"])
        v["median"] = statistics.median(v["times"])
        del v["times"]
    return out


def copy_bandwidth(nbytes: int = 256 * 2**20, reps: int = 5) -> float:
    """Measured copy bandwidth (bytes read + written per second) of ``numpy.copyto`` on a large array."""
    a = np.ones(nbytes // 4, np.float32)
    b = np.empty_like(a)
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t)
    return 2 * nbytes / best


_MEM_SCRIPT = r"""
import sys, numpy as np
from skysentry.detect import Detector
h, w = int(sys.argv[1]), int(sys.argv[2])
frame = np.random.default_rng(0).integers(90, 110, (h, w), dtype=np.uint8)
def _status(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key):
                return int(line.split()[1]) * 1024
    return 0
def rss():
    return _status("VmRSS:")
def hwm():
    return _status("VmHWM:")  # peak RSS of this process (ru_maxrss would inherit the parent's)
before = rss()
det = Detector((h, w))
for _ in range(5):
    det.step(frame)
after = rss()
peak = hwm()
print(before, after, peak)
"""


_OUTSIDE_SCRIPT = r"""
import sys
from skysentry.detect import Detector
from skysentry.detect.bench import _frames, _time
h, w, budget = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
frames = _frames(h, w)
det = Detector((h, w), profile="paper")
best, med = _time(lambda i: det.step(frames[i % 2]), budget)
print(best, med)
"""


def paper_outside_pool(h: int, w: int, budget: float) -> tuple[float, float]:
    """(best, median) seconds per paper-profile frame in a fresh process whose main thread stays out
    of the worker pool (``SKYSENTRY_JOIN_POOL=0``: every kernel call handed over to the workers)."""
    from .._parallel import ENV

    out = subprocess.run(
        [sys.executable, "-c", _OUTSIDE_SCRIPT, str(h), str(w), repr(budget)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, ENV: "0"},
    )
    best, med = (float(x) for x in out.stdout.split())
    return best, med


def peak_memory(h: int, w: int) -> dict[str, float]:
    """Peak RSS of a fresh process that builds a detector at ``h × w`` and steps 5 frames."""
    out = subprocess.run(
        [sys.executable, "-c", _MEM_SCRIPT, str(h), str(w)], capture_output=True, text=True, check=True
    )
    before, after, peak = (int(x) for x in out.stdout.split())
    return {
        "rss_before_mb": before / 1e6,
        "rss_after_mb": after / 1e6,
        "peak_rss_mb": peak / 1e6,
        "detector_mb": (after - before) / 1e6,
    }


def run_bench(
    sizes: tuple[tuple[int, int], ...] = DEFAULT_SIZES, budget: float = 1.0, numpy_budget: float = 1.0
) -> dict[str, Any]:
    """Run the benchmark; returns the table as a dict (also printed by the CLI)."""
    from .. import _core
    from .._parallel import ensure_pool, pool_info
    from ..detect import Detector, HmmFilter

    ensure_pool()  # (the first detector would; before any kernel, so that the choice is ours)
    load_start = os.getloadavg()[0]
    bw = copy_bandwidth()
    simd = _core.simd_level()
    rows = []
    for w, h in sizes:
        frames = _frames(h, w)
        det = Detector((h, w), profile="paper")
        hf = HmmFilter((h, w))
        y = _core.morphology(frames[0])
        t_morph, _ = _time(lambda i: _core.morphology(frames[i % 2]), budget)  # noqa: B023
        t_hmm, _ = _time(lambda i: hf.step(y), budget)  # noqa: B023
        ref = NumpyFrontEnd((h, w))
        # the two sides of the speed-up in alternating rounds (see _time_interleaved)
        pair = _time_interleaved(
            {
                "ours": lambda i: det.step(frames[i % 2]),  # noqa: B023
                "numpy": lambda i: ref.step(frames[i % 2]),  # noqa: B023
            },
            budget + numpy_budget,
        )
        t_full, t_full_med = pair["ours"]["best"], pair["ours"]["median"]
        t_np_full = pair["numpy"]["best"]
        round_ratios = [
            n / o for o, n in zip(pair["ours"]["round_best"], pair["numpy"]["round_best"], strict=True)
        ]
        _core.set_simd_level("baseline")
        try:
            t_base, _ = _time(lambda i: det.step(frames[i % 2]), budget)  # noqa: B023
        finally:
            _core.set_simd_level(None)
        t_out, t_out_med = paper_outside_pool(h, w, budget)
        pan = _pan_frames(h, w)
        real = Detector((h, w))
        t_real, t_real_med = _time(lambda i: real.step(pan[i % len(pan)]), budget)  # noqa: B023
        t_np_morph, _ = _time(lambda i: ref.morphology(frames[i % 2]), numpy_budget)  # noqa: B023
        t_np_hmm, _ = _time(lambda i: ref.hmm(y), numpy_budget)  # noqa: B023
        t_np_rules, _ = _time(lambda i: ref.rules(), numpy_budget)  # noqa: B023
        hmm_bytes = 12 * h * w  # read previous state + read y + write next state, f32
        bound_fps = bw / hmm_bytes
        rows.append(
            {
                "size": f"{w}x{h}",
                "morph_fps": 1 / t_morph,
                "hmm_fps": 1 / t_hmm,
                "full_fps": 1 / t_full,
                "full_fps_median": 1 / t_full_med,
                "full_baseline_simd_fps": 1 / t_base,
                "full_outside_pool_fps": 1 / t_out,
                "full_outside_pool_fps_median": 1 / t_out_med,
                "real_fps": 1 / t_real,
                "real_fps_median": 1 / t_real_med,
                "np_morph_fps": 1 / t_np_morph,
                "np_hmm_fps": 1 / t_np_hmm,
                "np_rules_fps": 1 / t_np_rules,
                "np_full_fps": 1 / t_np_full,
                "speedup": t_np_full / t_full,
                "speedup_rounds": [min(round_ratios), max(round_ratios)],
                "hmm_bytes_per_frame": hmm_bytes,
                "hmm_bound_fps": bound_fps,
                "hmm_vs_bound": bound_fps * t_hmm,
            }
        )
    w, h = sizes[-1]
    mem = peak_memory(h, w)
    return {
        "load_average_1min": [load_start, os.getloadavg()[0]],
        "copy_bandwidth_gbs": bw / 1e9,
        "simd_level": simd,
        "rayon_threads": os.environ.get("RAYON_NUM_THREADS", f"default ({os.cpu_count()} CPUs)"),
        "pool": pool_info(),
        "rows": rows,
        "memory": {"size": f"{w}x{h}", **mem},
    }


def _rounds(row: dict[str, Any]) -> str:
    """`` (a–b×)``: the range of the speed-up over the alternating rounds (absent in older JSON)."""
    r = row.get("speedup_rounds")
    return f" ({r[0]:.1f}–{r[1]:.1f}×)" if r else ""


def format_table(res: dict[str, Any]) -> str:
    lines = [
        f"copy bandwidth (numpy.copyto, read+write): {res['copy_bandwidth_gbs']:.1f} GB/s; RAYON_NUM_THREADS={res['rayon_threads']}; "
        f"1-min load average at start/end: {res['load_average_1min'][0]:.1f} / {res['load_average_1min'][1]:.1f}",
        "",
        f"kernels: {res.get('simd_level', '?')} (run-time dispatch; 'paper, baseline' = forced to x86-64 SSE2)",
        f"worker pool: {res.get('pool', {}).get('threads', '?')} threads, the calling thread "
        f"{'one of them' if res.get('pool', {}).get('caller_in_pool') else 'outside'}"
        " ('paper, outside pool' = a fresh process with SKYSENTRY_JOIN_POOL=0)",
        "fps = best repetition (median of the whole front ends in brackets); speed-up = paper front end ÷ numpy whole, "
        "the two timed in 5 alternating rounds (the range of the rounds' ratios in brackets)",
        "",
        "| size | morphology | HMM+rules | paper front end | paper, baseline | paper, outside pool | numpy morph | numpy HMM | numpy rules | numpy whole | speed-up | real front end | HMM bound | HMM / bound |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in res["rows"]:
        lines.append(
            f"| {r['size']} | {r['morph_fps']:.0f} | {r['hmm_fps']:.0f} | {r['full_fps']:.0f} ({r['full_fps_median']:.0f}) | "
            f"{r['full_baseline_simd_fps']:.0f} | {r.get('full_outside_pool_fps', float('nan')):.0f} "
            f"({r.get('full_outside_pool_fps_median', float('nan')):.0f}) | "
            f"{r['np_morph_fps']:.0f} | "
            f"{r['np_hmm_fps']:.1f} | {r['np_rules_fps']:.1f} | {r['np_full_fps']:.1f} | {r['speedup']:.1f}×{_rounds(r)} | "
            f"{r['real_fps']:.0f} ({r['real_fps_median']:.0f}) | {r['hmm_bound_fps']:.0f} | {r['hmm_vs_bound']:.2f}× |"
        )
    m = res["memory"]
    lines += [
        "",
        f"memory at {m['size']}: detector +{m['detector_mb']:.0f} MB RSS (process before {m['rss_before_mb']:.0f} MB, "
        f"after {m['rss_after_mb']:.0f} MB, peak {m['peak_rss_mb']:.0f} MB incl. interpreter, numpy, OpenCV)",
    ]
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from .._io import atomic_open

    sizes = tuple(args.sizes) if args.sizes else DEFAULT_SIZES  # range-checked by argparse (_args.size_wxh)
    res = run_bench(sizes, budget=args.budget, numpy_budget=args.budget)
    print(format_table(res))
    if args.json:
        with atomic_open(args.json, what="--json") as fh:
            json.dump(res, fh, indent=2)
    return 0


def register_bench(sub: argparse._SubParsersAction) -> None:
    """Add ``detect`` to the sub-commands of ``skysentry bench``."""
    from .._args import output_path, positive_float, size_wxh

    p = sub.add_parser("detect", help="frames per second of the detection front end vs numpy+OpenCV")
    p.add_argument(
        "--sizes",
        nargs="+",
        metavar="WxH",
        type=size_wxh(minimum=5, maximum=16384, max_pixels=2**26),
        help="frame sizes (default 640x512 1024x768 1920x1080 3840x2160; at most 2^26 pixels each)",
    )
    p.add_argument(
        "--budget", type=positive_float(600.0), default=1.0, help="seconds per measurement (default 1)"
    )
    p.add_argument("--json", metavar="FILE", type=output_path, help="also write the results as JSON")
    p.set_defaults(func=_run)
