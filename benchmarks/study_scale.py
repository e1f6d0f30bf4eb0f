"""Study (not a test): a data set re-sampled to another image scale or frame rate, for the robustness
tables of docs/evaluation.md §"Robustness to image scale" and §"Robustness to frame rate".

Run: ``python benchmarks/study_scale.py DATASET OUT [--factor F] [--every K] [--prefix IR_]`` then
``skysentry evaluate OUT --out EVAL``. Every sequence of DATASET (the layout of docs/datasets.md; video
or frames) whose name starts with ``--prefix`` is written to ``OUT/<name>/``: its frames resized by F
(``cv2.INTER_AREA`` below 1, ``INTER_LINEAR`` above) and stored losslessly (FFV1, ``video.mkv``), its
truth boxes scaled with them (pixel centres: ``x' = (x + ½)·F − ½``, sizes ``w' = w·F``; the range
column unchanged), its ``meta.json`` copied with a note. Half size stands for a target at twice the
distance (or a sensor of half the resolution), twice the size for one at half the distance. Existing
outputs are kept (delete OUT to redo them).

``--every K`` keeps frames 0, K, 2K, … of every sequence (a camera at 1/K of the frame rate: the same
flight, a K times larger image motion between frames): the truth rows of the kept frames, numbered
again from 0, and ``fps`` ÷ K in ``meta.json``. Both options together do both.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import cv2

from skysentry.evaluate.dataset import load_dataset
from skysentry.video import read_frames, write_video


def rescale_sequence(src: Path, source: Path, dst: Path, factor: float, every: int = 1) -> None:
    """Write ``src`` (a sequence folder whose frames are ``source``) re-sampled by ``factor`` in space
    and keeping every ``every``-th frame to ``dst``."""
    dst.mkdir(parents=True, exist_ok=True)
    interp = cv2.INTER_AREA if factor < 1 else cv2.INTER_LINEAR

    def frames():
        for k, f in enumerate(read_frames(source)):
            if k % every:
                continue
            g = f if f.ndim == 2 else cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
            yield g if factor == 1 else cv2.resize(g, None, fx=factor, fy=factor, interpolation=interp)

    with open(src / "truth.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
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
                for c in ("x", "y"):
                    r[c] = f"{(float(r[c]) + 0.5) * factor - 0.5:.2f}"
                for c in ("w", "h"):
                    if r.get(c):
                        r[c] = f"{float(r[c]) * factor:.2f}"
            w.writerow(r)
    meta = json.loads((src / "meta.json").read_text())
    what = [f"re-sampled x{factor}"] if factor != 1 else []
    if every != 1:
        what.append(f"one frame in {every}")
        meta["fps"] = float(meta["fps"]) / every
    meta["note"] = (meta.get("note", "") + f"; {', '.join(what)} (benchmarks/study_scale.py)").lstrip("; ")
    (dst / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    write_video(dst / "video.mkv", frames(), fps=float(meta["fps"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--factor", type=float, default=1.0, help="scale factor (e.g. 0.5 or 2; default 1)")
    ap.add_argument("--every", type=int, default=1, help="keep every K-th frame (default 1: all)")
    ap.add_argument("--prefix", default="", help="only sequences whose name starts with this")
    args = ap.parse_args(argv)
    if not 0.05 <= args.factor <= 8:
        ap.error("--factor: must be in [0.05, 8]")
    if args.every < 1:
        ap.error("--every: must be ≥ 1")
    ds = load_dataset(args.dataset)
    seqs = [s for s in sorted(ds.sequences, key=lambda s: s.name) if s.name.startswith(args.prefix)]
    for k, seq in enumerate(seqs):
        dst = args.out / seq.name
        if (dst / "video.mkv").exists():
            continue
        rescale_sequence(seq.path, Path(seq.source), dst, args.factor, args.every)
        print(f"[{k + 1}/{len(seqs)}] {seq.name}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
