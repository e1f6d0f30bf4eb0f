"""Benchmark: the pole stage's zone (:class:`skysentry.detect.poles.GroundPoles`) against a scipy
implementation of the same operations, and what it adds to the real front end per frame.

Run: ``python benchmarks/bench_poles.py [--sizes 320x256 640x512 1920x1080] [--repeat 20]``.

Per size, on the evidence ``z`` of the bench's panning scene (``skysentry bench detect``'s frames) with
ten masts standing on a ground band (the bottom quarter, outside the mask): ours (OpenCV dilate, a
vertical-line opening and connected components) and the peer (``scipy.ndimage`` binary dilation,
opening and ``label``), best of ``--repeat`` calls each, the ratio, and the two zones' agreement
(printed: the number of pixels inside the mask in which they differ, which must be 0). Then the real front end per
frame with the stage on and off (best of ``--repeat`` passes over 30 frames).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from bench_noise import best  # (the benchmarks folder is on sys.path when run as a script)
from skysentry.detect.bench import _pan_frames
from skysentry.detect.config import DetectorConfig
from skysentry.detect.poles import GroundPoles, zone_reference
from skysentry.detect.realvideo import RealVideoFrontEnd


def scipy_zone(z: np.ndarray, ground: np.ndarray, length: int, level: float, radius: int) -> np.ndarray:
    """The peer: the zone by its definition with scipy.ndimage (:func:`skysentry.detect.poles.zone_reference`)."""
    return zone_reference(z, ground, length=length, level=level, radius=radius)


def measure(w: int, h: int, repeat: int) -> str:
    """One table row for frames of ``w × h``."""
    from skysentry import _core
    from skysentry.detect.evidence import normalised_evidence

    frames = _pan_frames(h, w, n=30, seed=1)
    g0 = int(0.75 * h)
    for f in frames:
        for c in np.linspace(w * 0.1, w * 0.9, 10).astype(int):
            f[h // 3 : g0 + 10, c] = 10  # a mast from the ground band up
    mask = np.ones((h, w), bool)
    mask[g0:] = False
    cfg = DetectorConfig(mask=mask)
    z = normalised_evidence(_core.morphology(frames[4], se=cfg.se, polarity=cfg.polarity))
    poles = GroundPoles((h, w), ~mask)
    ours = best(lambda: poles.zone(z), repeat)
    peer = best(lambda: scipy_zone(z, ~mask, 15, 2.0, 3), repeat)
    za = poles.zone(z)
    za = np.zeros((h, w), bool) if za is None else za
    # compared inside the mask: outside it the evidence is 0, and ours does not compute the zone there
    diff = int(np.count_nonzero((za != scipy_zone(z, ~mask, 15, 2.0, 3)) & mask))

    def run(c: DetectorConfig) -> float:
        def once() -> None:
            fe = RealVideoFrontEnd((h, w), c)
            for f in frames:
                fe.step(f)

        return best(once, max(repeat // 4, 3)) / len(frames)

    on = run(cfg)
    off = run(dataclasses.replace(cfg, pole_length=None))
    return (
        f"| {w}x{h} | {ours * 1e3:.3f} | {peer * 1e3:.3f} | {peer / ours:.1f}× | {diff} | "
        f"{on * 1e3:.2f} | {off * 1e3:.2f} | {(on - off) * 1e3:+.2f} |"
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["320x256", "640x512", "1920x1080"])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
    print(
        "| size | zone, ours (ms) | scipy peer (ms) | peer ÷ ours | pixels differing | "
        "front end, stage on (ms/frame) | stage off | difference |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for size in args.sizes:
        w, h = (int(v) for v in size.split("x"))
        print(measure(w, h, args.repeat), flush=True)


if __name__ == "__main__":
    main()
