"""Study (not a test): a data set re-sampled to another image scale, field of view, frame rate or
sample format, or degraded by sensor noise or lossy compression, for the robustness tables of
docs/evaluation.md (§"Robustness to image scale", §"… to a narrower field of view", §"… to frame
rate", §"… to the sample format", §"… to sensor noise and lossy compression").

Run: ``python benchmarks/study_scale.py DATASET OUT [--factor F] [--every K] [--prefix IR_]`` then
``skysentry evaluate OUT --out EVAL``. Every sequence of DATASET (the layout of docs/datasets.md; video
or frames) whose name starts with ``--prefix`` is written to ``OUT/<name>/``: its frames resized by F
(``cv2.INTER_AREA`` below 1, ``INTER_LINEAR`` above) and stored losslessly (FFV1, ``video.mkv``), its
truth boxes scaled with them (pixel centres: ``x' = (x + ½)·F − ½``, sizes ``w' = w·F``; the range
column unchanged), its ``meta.json`` copied with a note. Half size stands for a target at twice the
distance (or a sensor of half the resolution), twice the size for one at half the distance. Existing
outputs are kept (delete OUT to redo them).

``--zoom Z`` (Z > 1) enlarges every frame Z times (``INTER_LINEAR``) and crops it back to its original
size around one fixed point per sequence, the median of its truth centres (clamped so that the crop
lies inside the enlarged frame): a lens of Z times the focal length on the same sensor, so a target Z
times larger (a nearer one, or a narrower field of view) with the same image size and frame rate.
Truth centres move with the crop; a frame whose centre falls outside the crop is written
``present = 0``. ``--zoom`` and ``--factor`` are not combined.

``--word16 A,B`` writes the frames as 16-bit PNG files (``frames/*.png``) holding ``A·v + B``
instead of the 8-bit video: a radiometric camera's samples (e.g. ``64,4000``: a 10-bit signal with an
offset in a 16-bit word). It combines with the other options.

``--noise SIGMA`` adds zero-mean Gaussian noise of standard deviation SIGMA grey levels to every
pixel of every kept frame (after the re-sampling, rounded and clipped to 0…255): a noisier sensor
watching the same scene. The draws are seeded per sequence (``--seed`` and the sequence's name), so
a study is repeatable. ``--jpeg Q`` then passes every frame through JPEG at quality Q (OpenCV's
encoder, 4:2:0 is moot on grey frames): the 8×8 block artefacts and the lost fine detail of a lossy
link, written back losslessly so that only the JPEG step is lossy. Both combine with the other
options (noise first, as a sensor's noise is in the signal a codec sees).

``--every K`` keeps frames 0, K, 2K, … of every sequence (a camera at 1/K of the frame rate: the same
flight, a K times larger image motion between frames): the truth rows of the kept frames, numbered
again from 0, and ``fps`` ÷ K in ``meta.json``. Both options together do both.

``--remove-target G`` paints the target out of every frame where the truth has it: its box grown by
G pixels on each side (a box of size 0, or blank sizes, is its centre pixel grown by G) is filled by
OpenCV's inpainting (Telea, radius 3) from the pixels around it, after the re-sampling and before
noise or compression. The truth is written unchanged, so ``skysentry evaluate`` still excludes the
box (and its margin) from the false alarms, while the rest of the frame is as recorded: the clutter
statistics of the same scenes without a target, which the single-target filter of seed 000 lets
compete for its posterior (docs/evaluation.md §"Clutter without the target"). Detections on such a
set mean nothing; its false alarms and zero-false-alarm thresholds are what it is for.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
import sys
import zlib
from pathlib import Path

import cv2
import numpy as np

from skysentry.evaluate.dataset import load_dataset
from skysentry.video import read_frames, write_video


def _zoom_origin(rows: list[dict[str, str]], shape: tuple[int, int], zoom: float) -> tuple[int, int]:
    """Top-left corner (row, column) in the enlarged frame of the crop centred on the median truth
    centre, clamped to the frame."""
    h, w = shape
    xs = [float(r["x"]) for r in rows if r.get("present") == "1"]
    ys = [float(r["y"]) for r in rows if r.get("present") == "1"]
    cx = ((statistics.median(xs) if xs else (w - 1) / 2) + 0.5) * zoom - 0.5
    cy = ((statistics.median(ys) if ys else (h - 1) / 2) + 0.5) * zoom - 0.5
    big_h, big_w = round(h * zoom), round(w * zoom)
    r0 = min(max(round(cy - h / 2), 0), big_h - h)
    c0 = min(max(round(cx - w / 2), 0), big_w - w)
    return r0, c0


def paint_out(g: np.ndarray, row: dict[str, str], grow: int) -> np.ndarray:
    """``g`` with the target of truth ``row`` (if present) painted out: its box grown by ``grow`` px,
    filled by ``cv2.inpaint`` (Telea, radius 3). Other frames are returned unchanged."""
    if row.get("present") != "1":
        return g
    x, y = float(row["x"]), float(row["y"])
    w, h = float(row.get("w") or 0), float(row.get("h") or 0)

    def span(c: float, size: float, n: int) -> tuple[int, int]:
        # the pixels whose centres lie in the box (pixel centres at integers), at least the centre's
        lo, hi = math.ceil(c - size / 2), math.floor(c + size / 2)
        if lo > hi:
            lo = hi = round(c)
        return max(lo - grow, 0), min(hi + grow, n - 1)

    c0, c1 = span(x, w, g.shape[1])
    r0, r1 = span(y, h, g.shape[0])
    if c0 > c1 or r0 > r1:  # the box lies outside the frame
        return g
    mask = np.zeros(g.shape, np.uint8)
    mask[r0 : r1 + 1, c0 : c1 + 1] = 255
    return cv2.inpaint(g, mask, 3, cv2.INPAINT_TELEA)


def rescale_sequence(
    src: Path,
    source: Path,
    dst: Path,
    factor: float,
    every: int = 1,
    zoom: float = 1.0,
    word16: tuple[int, int] | None = None,
    noise: float = 0.0,
    jpeg: int | None = None,
    seed: int = 0,
    remove_target: int | None = None,
) -> None:
    """Write ``src`` (a sequence folder whose frames are ``source``) re-sampled by ``factor`` in space
    (or enlarged by ``zoom`` and cropped back to its size) and keeping every ``every``-th frame to
    ``dst``."""
    if zoom != 1:
        factor = zoom
    interp = cv2.INTER_AREA if factor < 1 else cv2.INTER_LINEAR
    first = next(iter(read_frames(source)))
    shape = first.shape[:2]
    if (noise > 0 or jpeg is not None) and first.dtype != np.uint8:
        # checked before anything is written: a 16-bit source would be clipped to 0…255
        print(
            f"study_scale: error: {src.name}: --noise and --jpeg take 8-bit frames, got {first.dtype}",
            file=sys.stderr,
        )
        raise SystemExit(2)
    dst.mkdir(parents=True, exist_ok=True)

    rng = np.random.default_rng([seed, zlib.crc32(src.name.encode())])

    def degrade(g: np.ndarray) -> np.ndarray:
        if noise > 0:
            g = np.clip(np.rint(g + rng.normal(0.0, noise, g.shape)), 0, 255).astype(np.uint8)
        if jpeg is not None:
            ok, buf = cv2.imencode(".jpg", g, [cv2.IMWRITE_JPEG_QUALITY, jpeg])
            if not ok:
                raise RuntimeError(f"{src.name}: JPEG encoding failed")
            g = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
        return g

    def frames():
        # run after the truth below is written: ``rows[k]`` is then frame k's row in the new
        # coordinates (rows are consecutive from frame 0, docs/datasets.md)
        for k, f in enumerate(read_frames(source)):
            if k % every:
                continue
            g = f if f.ndim == 2 else cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
            g = g if factor == 1 else cv2.resize(g, None, fx=factor, fy=factor, interpolation=interp)
            g = g[r0 : r0 + shape[0], c0 : c0 + shape[1]] if zoom != 1 else g
            if remove_target is not None:
                g = paint_out(g, rows[k] if k < len(rows) else {}, remove_target)
            yield degrade(g)

    with open(src / "truth.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    r0, c0 = _zoom_origin(rows, shape, zoom) if zoom != 1 else (0, 0)
    with open(dst / "truth.csv", "w", newline="") as fh:
        w = csv.DictWriter(
            fh, fieldnames=list(rows[0].keys()) if rows else ["frame", "present", "x", "y", "w", "h"]
        )
        w.writeheader()
        for r in rows:
            k = int(r["frame"])
            if k % every:
                continue
            r["frame"] = str(k // every)
            if r.get("present") == "1":
                for c, off in (("x", c0), ("y", r0)):
                    r[c] = f"{(float(r[c]) + 0.5) * factor - 0.5 - off:.2f}"
                if zoom != 1 and not (
                    -0.5 <= float(r["x"]) < shape[1] - 0.5 and -0.5 <= float(r["y"]) < shape[0] - 0.5
                ):
                    r.update(present="0", x="", y="", w="", h="")
                for c in ("w", "h"):
                    if r.get(c):
                        r[c] = f"{float(r[c]) * factor:.2f}"
            w.writerow(r)
    meta = json.loads((src / "meta.json").read_text())
    if zoom != 1:
        what = [f"enlarged x{zoom} and cropped to {shape[1]}x{shape[0]} at ({c0}, {r0})"]
    else:
        what = [f"re-sampled x{factor}"] if factor != 1 else []
    if noise > 0:
        what.append(f"Gaussian noise sigma {noise:g} (seed {seed})")
    if jpeg is not None:
        what.append(f"JPEG quality {jpeg}")
    if remove_target is not None:
        what.append(f"target painted out (box grown by {remove_target} px)")
    if every != 1:
        what.append(f"one frame in {every}")
        meta["fps"] = float(meta["fps"]) / every
    meta["note"] = (meta.get("note", "") + f"; {', '.join(what)} (benchmarks/study_scale.py)").lstrip("; ")
    (dst / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    if word16 is None:
        write_video(dst / "video.mkv", frames(), fps=float(meta["fps"]))
        return
    a, b = word16
    meta["note"] += f"; 16-bit samples {a}*v+{b}"
    (dst / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    tmp = dst / ".frames.partial"
    tmp.mkdir(exist_ok=True)
    for k, g in enumerate(frames()):
        cv2.imwrite(str(tmp / f"{k:06d}.png"), g.astype(np.uint16) * np.uint16(a) + np.uint16(b))
    tmp.rename(dst / "frames")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--factor", type=float, default=1.0, help="scale factor (e.g. 0.5 or 2; default 1)")
    ap.add_argument("--zoom", type=float, default=1.0, help="enlarge and crop back (e.g. 3; default 1)")
    ap.add_argument("--word16", default=None, help="16-bit PNG frames holding A*v+B, as A,B (e.g. 64,4000)")
    ap.add_argument("--every", type=int, default=1, help="keep every K-th frame (default 1: all)")
    ap.add_argument("--noise", type=float, default=0.0, help="add Gaussian noise of this sigma (grey levels)")
    ap.add_argument("--jpeg", type=int, default=None, help="pass every frame through JPEG at this quality")
    ap.add_argument("--seed", type=int, default=0, help="seed of the noise draws (default 0)")
    ap.add_argument("--prefix", default="", help="only sequences whose name starts with this")
    ap.add_argument(
        "--remove-target", type=int, default=None, metavar="G", help="paint the target out (box grown by G px)"
    )
    args = ap.parse_args(argv)
    if not 0 <= args.noise <= 64:
        ap.error("--noise: must be in [0, 64] grey levels")
    if args.jpeg is not None and not 1 <= args.jpeg <= 100:
        ap.error("--jpeg: must be in [1, 100]")
    if args.seed < 0:
        ap.error("--seed: must be >= 0")
    if not 0.05 <= args.factor <= 8:
        ap.error("--factor: must be in [0.05, 8]")
    if not 1 <= args.zoom <= 8 or (args.zoom != 1 and args.factor != 1):
        ap.error("--zoom: must be in [1, 8], and not with --factor")
    word16 = None
    if args.word16 is not None:
        try:
            a, b = (int(v) for v in args.word16.split(","))
        except ValueError:
            ap.error("--word16: must be two integers A,B")
        if a < 1 or b < 0 or 255 * a + b > 65535:
            ap.error("--word16: needs A >= 1, B >= 0 and 255*A + B <= 65535")
        word16 = (a, b)
    if args.every < 1:
        ap.error("--every: must be ≥ 1")
    if args.remove_target is not None and not 0 <= args.remove_target <= 64:
        ap.error("--remove-target: must be in [0, 64] pixels")
    ds = load_dataset(args.dataset)
    seqs = [s for s in sorted(ds.sequences, key=lambda s: s.name) if s.name.startswith(args.prefix)]
    for k, seq in enumerate(seqs):
        dst = args.out / seq.name
        if (dst / "video.mkv").exists() or (dst / "frames").exists():
            continue
        rescale_sequence(
            seq.path,
            Path(seq.source),
            dst,
            args.factor,
            args.every,
            args.zoom,
            word16,
            noise=args.noise,
            jpeg=args.jpeg,
            seed=args.seed,
            remove_target=args.remove_target,
        )
        print(f"[{k + 1}/{len(seqs)}] {seq.name}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
