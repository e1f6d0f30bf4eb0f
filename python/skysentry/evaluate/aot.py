"""An AOT-like encounter detection rate (EDR) on sequences whose truth has range.

The Amazon Prime Air Airborne Object Tracking challenge (AOT, ``airborne_metrics``) scores a detector by
the fraction of *valid encounters* it *detects*. Adapted here to one intruder per sequence
(:func:`encounter_outcome`):

* the **encounter** is the sequence's frames where the intruder is present with a known range ≤
  ``max_range_m`` (700 m); it is **valid** when its range comes within ``min_range_m`` (330 m);
* the target is **tracked** at frame k when, in the window of the last ``window_s`` seconds (3 s; 30
  frames at AOT's 10 Hz) ending at k, at least ``min_fraction`` (½) of the frames carry a declaration on
  the target — with one and the same track id when ids are given (AOT's "a track holds when ≥ half the
  frames of a 30-frame window match the same id");
* the encounter is **detected** when the target is tracked at a frame before the intruder first
  comes within ``detect_range_m`` (300 m): "detected and tracked for ≥ 3 s before the intruder is within
  300 m". The range at that first tracked frame is the detection range.

A declaration is on the target when it lies in the truth box grown by ``margin_px`` (as
:func:`skysentry.sim.vision.declaration_on_target`). :func:`encounter_detection_rate` pools outcomes with
a Wilson 95 % interval. Published AOT figures for scale: SiamMOT baseline EDR 0.669, best entry 0.96.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InvalidValueError, ShapeError

__all__ = ["AotCriteria", "EncounterOutcome", "encounter_detection_rate", "encounter_outcome", "on_target"]


@dataclass(frozen=True)
class AotCriteria:
    """The AOT thresholds (module docstring): metres, seconds, fraction of the window."""

    max_range_m: float = 700.0
    min_range_m: float = 330.0
    detect_range_m: float = 300.0
    window_s: float = 3.0
    min_fraction: float = 0.5
    margin_px: float = 3.0

    def __post_init__(self) -> None:
        for k in ("max_range_m", "min_range_m", "detect_range_m", "window_s"):
            v = getattr(self, k)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidValueError(f"{k}: must be a positive number, got {v!r}")
        if not 0 < self.min_fraction <= 1:
            raise InvalidValueError(f"min_fraction: must be in (0, 1], got {self.min_fraction!r}")


@dataclass(frozen=True)
class EncounterOutcome:
    """One sequence: whether it holds a valid encounter, whether it was detected, and where."""

    valid: bool
    detected: bool
    frame: int | None
    range_m: float | None
    closest_m: float | None


def _arr(name: str, a: Any, n: int | None = None) -> np.ndarray:
    v = np.asarray(a)
    if v.ndim != 1:
        raise ShapeError(f"{name}: expected a 1-D array, got {v.ndim}-D")
    if n is not None and v.shape[0] != n:
        raise ShapeError(f"{name}: length {v.shape[0]} differs from the truth's {n}")
    return v


def on_target(truth: Any, rows: Any, cols: Any, margin_px: float = 3.0) -> np.ndarray:
    """Per frame: a declaration at (row, col) (NaN: none) inside the truth box grown by ``margin_px``."""
    n = int(np.asarray(truth.present).shape[0])
    r = _arr("rows", rows, n).astype(float)
    c = _arr("cols", cols, n).astype(float)
    w = np.nan_to_num(np.asarray(truth.w, float), nan=0.0)
    h = np.nan_to_num(np.asarray(truth.h, float), nan=0.0)
    with np.errstate(invalid="ignore"):
        ok = (np.abs(c - np.asarray(truth.x, float)) <= 0.5 * w + margin_px) & (
            np.abs(r - np.asarray(truth.y, float)) <= 0.5 * h + margin_px
        )
    return np.asarray(truth.present, bool) & np.isfinite(r) & np.isfinite(c) & ok


def encounter_outcome(
    truth: Any,
    matched: Sequence[bool] | np.ndarray,
    fps: float,
    *,
    track_ids: Sequence[int] | np.ndarray | None = None,
    criteria: AotCriteria | None = None,
) -> EncounterOutcome:
    """AOT outcome of one sequence (module docstring).

    Parameters
    ----------
    truth
        Per-frame ``present`` and ``range_m`` (NaN: unknown), e.g. :class:`skysentry.evaluate.dataset.Truth`.
    matched : bool array
        Per frame: a declaration on the target (:func:`on_target`).
    fps : float
        Frame rate [Hz] (the window is ``round(window_s · fps)`` frames).
    track_ids : int array, optional
        Per frame: the matched declaration's track id (ignored where not matched).
    """
    cr = AotCriteria() if criteria is None else criteria
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise InvalidValueError(f"fps: must be a positive number, got {fps!r}")
    present = _arr("present", truth.present).astype(bool)
    n = present.shape[0]
    rng = _arr("range_m", truth.range_m, n).astype(float)
    m = _arr("matched", matched, n).astype(bool)
    ids = None if track_ids is None else _arr("track_ids", track_ids, n).astype(np.int64)
    known = present & np.isfinite(rng)
    enc = known & (rng <= cr.max_range_m)
    if not enc.any():
        return EncounterOutcome(False, False, None, None, None)
    closest = float(np.min(rng[enc]))
    if closest > cr.min_range_m:
        return EncounterOutcome(False, False, None, None, closest)
    inside = np.flatnonzero(known & (rng < cr.detect_range_m))
    # the last frame still outside detect_range_m (or the end of an encounter that never gets inside)
    last = int(inside[0]) - 1 if inside.size else int(np.flatnonzero(enc)[-1])
    win = max(int(round(cr.window_s * fps)), 1)
    need = cr.min_fraction * win
    for k in range(win - 1, last + 1):
        sl = slice(k - win + 1, k + 1)
        mw = m[sl]
        if ids is None:
            held = mw.sum() >= need
        else:
            sel = ids[sl][mw]
            held = sel.size >= need and np.bincount(sel - sel.min()).max() >= need
        if held:
            return EncounterOutcome(True, True, k, float(rng[k]) if np.isfinite(rng[k]) else None, closest)
    return EncounterOutcome(True, False, None, None, closest)


def encounter_detection_rate(outcomes: Iterable[EncounterOutcome]) -> dict[str, Any]:
    """EDR = detected / valid encounters, with its Wilson 95 % interval (None without valid encounters)."""
    out = list(outcomes)
    valid = [o for o in out if o.valid]
    n, k = len(valid), sum(o.detected for o in valid)
    res: dict[str, Any] = {"sequences": len(out), "valid_encounters": n, "detected": k}
    if n == 0:
        res.update(edr=None, ci95=None, mean_detection_range_m=None)
        return res
    p, z = k / n, 1.959963984540054
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    ranges = [o.range_m for o in valid if o.detected and o.range_m is not None]
    res.update(
        edr=p,
        ci95=(max(mid - half, 0.0), min(mid + half, 1.0)),
        mean_detection_range_m=float(np.mean(ranges)) if ranges else None,
    )
    return res


def evaluation_edr(
    evaluation: Any, *, view: str | None = None, criteria: AotCriteria | None = None
) -> dict[str, Any]:
    """AOT-like EDR of every rule of a :class:`skysentry.evaluate.runner.Evaluation` at its ZFA threshold.

    A frame is matched when the rule's statistic reaches the threshold and its peak pixel is on the
    target (:func:`on_target`); sequences without a known range are not valid encounters. Returns
    ``{rule: encounter_detection_rate(...)}`` for the results of ``view`` (default: the first view of
    each rule). The hook for the evaluate summary (``summary.json``/report) is one call of this.
    """
    cr = AotCriteria() if criteria is None else criteria
    out: dict[str, Any] = {}
    for (rule, v), res in evaluation.results.items():
        if rule in out or (view is not None and v != view):
            continue
        h = float(res.threshold)
        outcomes = []
        for name, tracks in evaluation.tracks.items():
            tr = tracks.get(rule)
            truth = evaluation.truths.get(name)
            if tr is None or truth is None:
                continue
            with np.errstate(invalid="ignore"):
                fired = np.asarray(tr.stat, float) >= h
            matched = fired & on_target(truth, tr.row, tr.col, cr.margin_px)
            outcomes.append(encounter_outcome(truth, matched, float(evaluation.fps[name]), criteria=cr))
        out[rule] = {"view": v, "threshold": h, **encounter_detection_rate(outcomes)}
    return out
