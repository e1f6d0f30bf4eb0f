"""K-fold cross-validation of the calibration, split by sequence (``skysentry calibrate --folds K``).

The sequences (sorted by name) are shuffled by ``numpy.random.default_rng(seed)`` and cut into ``K``
folds of sizes differing by at most one (``numpy.array_split``); a sequence's frames never appear on
both sides. For each fold the thresholds are calibrated (:func:`~skysentry.evaluate.calibrate.calibrate`)
on the other ``K − 1`` folds and scored (:func:`~skysentry.evaluate.fixed.score_thresholds`) on the held-out
one; the held-out detections, targets, false-alarm events and hours are summed over the folds. Held-out
detection rate = Σ detected / Σ targets and held-out false-alarm rate = Σ events / Σ hours: what a user
will see on new footage, beside the in-sample numbers (calibrated and scored on everything), whose gap
to the held-out ones is the overfitting of the threshold choice.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import InvalidValueError
from .calibrate import calibrate
from .dataset import Truth
from .events import DEFAULT_GAP_S
from .fixed import score_thresholds
from .fusion import UNIONS, with_unions
from .zfa import RuleTrack

__all__ = ["cross_validate", "split_folds"]


#: the most folds ``calibrate --folds`` takes (more than any data set's sequences in practice; the check
#: of K against the sequences needs the data, this one is made before anything runs)
MAX_FOLDS = 10_000


def split_folds(names: Sequence[str], k: int, seed: int) -> list[list[str]]:
    """``k`` folds of the sequence names, shuffled by ``seed`` (reproducible; independent of input order)."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 2:
        raise InvalidValueError(f"--folds: need an integer K >= 2, got {k!r}")
    uniq = sorted(set(names))
    if k > len(uniq):
        raise InvalidValueError(f"--folds: {k} folds but only {len(uniq)} sequence(s)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidValueError(f"--seed: need an integer >= 0, got {seed!r}")
    perm = np.random.default_rng(seed).permutation(len(uniq))
    return [sorted(uniq[i] for i in part) for part in np.array_split(perm, k)]


def _totals(res: Mapping[str, Any]) -> dict[str, float]:
    return {
        "detected": res["detected"],
        "targets": res["targets"],
        "detection_rate": res["detected"] / res["targets"] if res["targets"] else math.nan,
        "fa_events": res["fa_events"],
        "hours": res["hours"],
        "events_per_hour": res["fa_events"] / res["hours"] if res["hours"] > 0 else math.nan,
    }


def cross_validate(
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    rules: Sequence[str],
    *,
    far: float,
    folds: int,
    seed: int,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
) -> dict[str, Any]:
    """Held-out detection and false-alarm rates at thresholds calibrated on the other folds.

    Returns ``{"folds": K, "seed": S, "far_per_hour": R, "assignment": [[seq, ...], ...],
    "per_fold": {rule: [{fold, threshold, detected, targets, fa_events, hours}, ...]},
    "held_out": {rule: {detected, targets, detection_rate, fa_events, hours, events_per_hour}}}``;
    a fused alarm (:mod:`skysentry.evaluate.fusion`) whose rules are all calibrated adds its rows, each
    rule at its fold's threshold (``thresholds`` in place of ``threshold``).
    """
    parts = split_folds(list(tracks), folds, seed)
    per_fold: dict[str, list[dict[str, Any]]] = {r: [] for r in rules}
    sums = {r: {"detected": 0, "targets": 0, "fa_events": 0, "hours": 0.0} for r in rules}
    for i, test in enumerate(parts):
        held = set(test)
        train = [n for n in tracks if n not in held]
        cal = calibrate(
            {n: tracks[n] for n in train}, truths, fps, rules, far=far, margin=margin, gap_s=gap_s
        )
        th = {r: c.threshold for r, c in cal.items()}
        test_tracks = {n: tracks[n] for n in test}
        scores = score_thresholds(test_tracks, truths, fps, th, margin=margin, gap_s=gap_s)
        scores = with_unions(scores, test_tracks, truths, fps, th, margin=margin, gap_s=gap_s)
        for r, sc in scores.items():
            fused = UNIONS.get(r)
            row = {
                "fold": i,
                **({"thresholds": {p: th[p] for p in fused}} if fused else {"threshold": th[r]}),
                "detected": sc.n_detected,
                "targets": sc.n_targets,
                "fa_events": sc.fa_events,
                "hours": sc.hours,
            }
            per_fold.setdefault(r, []).append(row)
            acc = sums.setdefault(r, {"detected": 0, "targets": 0, "fa_events": 0, "hours": 0.0})
            for key in ("detected", "targets", "fa_events", "hours"):
                acc[key] += row[key]
    return {
        "folds": folds,
        "seed": seed,
        "far_per_hour": far,
        "gap_s": gap_s,
        "assignment": parts,
        "per_fold": per_fold,
        "held_out": {r: _totals(v) for r, v in sums.items()},
    }
