"""Detections in the result format of the Amazon Prime Air Airborne Object Tracking (AOT) challenge.

The challenge's starter kit (``evaluator/airborne_detection.py``, ``register_object_and_location``) and
its metric kit (``airborne_metrics``, ``run_airborne_metrics.py --results-folder``) take a JSON list with
one entry per image::

    [{"img_name": "frame000123.png",
      "detections": [{"track_id": 1, "x": 310.5, "y": 240.0, "w": 6.0, "h": 3.0, "n": "airborne",
                      "s": 0.93}]}]

``x, y`` is the **top-left corner** of the box and ``w, h`` its size in pixels (the AOT ground truth's
``bbox`` is ``[left, top, width, height]`` and the starter kit passes ``bbox[0], bbox[1]`` as ``x, y``);
``s`` is a confidence in (0, 1), ``n`` a class name, ``track_id`` an integer stable along a track. Only
images with at least one detection are listed (as the starter kit writes them). See docs/onboard.md §6.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

from .events import AtomicStream

__all__ = ["AOT_FIELDS", "AotWriter", "aot_score", "check_aot", "detection_entry"]

#: Field names and JSON types of one detection.
AOT_FIELDS: dict[str, tuple[type, ...]] = {
    "track_id": (int,),
    "x": (float, int),
    "y": (float, int),
    "w": (float, int),
    "h": (float, int),
    "n": (str,),
    "s": (float,),
}

_EPS = 1e-6


def aot_score(rule: str, statistic: float) -> float:
    """A confidence in (0, 1) from a detection statistic: Greedy 1 (max posterior) and ISD (1 − X̂^{N+1})
    are probabilities already; ``isd_log10`` v → 1 − 10^(−v); the real profile's single-frame
    ``baseline`` (evidence in noise levels, ≥ 0) v → v / (1 + v); Greedy 2's ζ is clipped. Clipped to
    [1e-6, 1 − 1e-6] (the starter kit asserts 0 < s < 1)."""
    v = float(statistic)
    if rule == "isd_log10":
        v = 1.0 - 10.0 ** (-v) if math.isfinite(v) else 1.0
    elif rule == "baseline":
        v = v / (1.0 + v) if math.isfinite(v) and v >= 0 else (1.0 if v > 0 else 0.0)
    if not math.isfinite(v):
        v = 0.0
    return min(max(v, _EPS), 1.0 - _EPS)


def detection_entry(
    track_id: int, cx: float, cy: float, w: float, h: float, score: float, *, name: str = "airborne"
) -> dict[str, Any]:
    """One AOT detection from a box centre (cx, cy) and size (w, h) [px] (pixel centres at integers)."""
    w = max(float(w), 1.0)
    h = max(float(h), 1.0)
    return {
        "track_id": int(track_id),
        "x": float(cx) + 0.5 - w / 2.0,
        "y": float(cy) + 0.5 - h / 2.0,
        "w": w,
        "h": h,
        "n": name,
        "s": float(min(max(score, _EPS), 1.0 - _EPS)),
    }


def check_aot(data: Any) -> int:
    """Check ``data`` against the format (field names and types); returns the number of detections.

    Raises :class:`~skysentry.errors.InputError` naming the first offending entry.
    """
    from ..errors import InputError

    if not isinstance(data, list):
        raise InputError(f"AOT results: expected a JSON list, got {type(data).__name__}")
    n = 0
    for i, e in enumerate(data):
        if not isinstance(e, dict) or set(e) != {"img_name", "detections"}:
            raise InputError(f"AOT results: entry {i} must have exactly img_name and detections")
        if not isinstance(e["img_name"], str) or not isinstance(e["detections"], list):
            raise InputError(f"AOT results: entry {i}: img_name must be a string, detections a list")
        for j, d in enumerate(e["detections"]):
            if not isinstance(d, dict) or set(d) != set(AOT_FIELDS):
                raise InputError(f"AOT results: entry {i} detection {j}: fields must be {sorted(AOT_FIELDS)}")
            for k, types in AOT_FIELDS.items():
                if isinstance(d[k], bool) or not isinstance(d[k], types):
                    raise InputError(
                        f"AOT results: entry {i} detection {j}: {k} has type {type(d[k]).__name__}"
                    )
            if not 0.0 < d["s"] < 1.0 or d["w"] <= 0 or d["h"] <= 0:
                raise InputError(f"AOT results: entry {i} detection {j}: s must be in (0, 1), w and h > 0")
            n += 1
    return n


class AotWriter:
    """Collect detections per image and write the AOT JSON list on :meth:`close` (atomically)."""

    def __init__(self, path: str | os.PathLike[str], *, option: str | None = "--aot") -> None:
        self.path = str(path)
        self.entries: list[dict[str, Any]] = []
        # opened now (its temporary file beside the target): an unwritable place fails at start-up
        self._out = AtomicStream(self.path, option=option)

    def add(self, img_name: str, detections: list[dict[str, Any]]) -> None:
        if detections:
            self.entries.append({"img_name": str(img_name), "detections": list(detections)})

    def close(self) -> None:
        try:
            json.dump(self.entries, self._out.fh)
            self._out.fh.write("\n")
        except BaseException:
            self._out.abort()
            raise
        self._out.close()

    def abort(self) -> None:
        self.entries.clear()
        self._out.abort()
