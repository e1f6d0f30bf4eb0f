"""Scoring at thresholds fixed in advance (``skysentry evaluate --thresholds FILE``).

Where :mod:`skysentry.evaluate.zfa` chooses each rule's threshold on the data it scores (seed 000's
protocol, an oracle no pilot has), this scores a rule at a threshold ``h`` set beforehand — what a user
of the shipped thresholds sees. Per sequence, at ``h`` (every frame counts):

* **detected**: the target is declared correctly at least once (a declaration ``s_k ≥ h`` at a peak
  inside the grown truth box); the *first correct declaration* gives the frame, the **latency** from the
  first frame with the target present (frames and seconds) and the truth **range** there (when known);
* **false-alarm events** (:mod:`skysentry.evaluate.events`: runs of off-target declarations, gaps up to
  ``gap_s`` merged) and **false frames** (frames with an off-target declaration).

Over a data set: detection rate over the sequences with a target, median and 90th percentile of the
latency (``numpy.percentile``, linear interpolation) over the detected ones, mean ± standard error and
median of the range, events, events per hour of video (all frames of all sequences) and false frames.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from .dataset import Truth
from .events import DEFAULT_GAP_S, count_events, gap_frames, off_target_statistics
from .zfa import DetectionCounts, RuleTrack, correct_frames

__all__ = ["FixedResult", "FixedSequenceScore", "detection_timing", "score_fixed", "score_thresholds"]


@dataclass(frozen=True)
class FixedSequenceScore:
    """One rule on one sequence at a fixed threshold."""

    sequence: str
    rule: str
    threshold: float
    has_target: bool
    detected: bool
    frame: int | None
    latency_frames: int | None
    latency_s: float | None
    range_m: float | None
    statistic: float | None
    fa_events: int
    false_frames: int
    hours: float

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def _nan_if_empty(a: np.ndarray, fn: str) -> float:
    if not a.size:
        return math.nan
    if fn == "median":
        return float(np.median(a))
    if fn == "p90":
        return float(np.percentile(a, 90))
    return float(a.mean())


@dataclass(frozen=True)
class FixedResult(DetectionCounts):
    """One rule over a data set at a fixed threshold."""

    rule: str
    threshold: float
    sequences: tuple[FixedSequenceScore, ...]
    gap_s: float = DEFAULT_GAP_S

    def latencies(self) -> np.ndarray:
        return np.array([s.latency_s for s in self.sequences if s.detected and s.latency_s is not None])

    def ranges(self) -> np.ndarray:
        return np.array([s.range_m for s in self.sequences if s.detected and s.range_m is not None])

    @property
    def fa_events(self) -> int:
        return sum(s.fa_events for s in self.sequences)

    @property
    def false_frames(self) -> int:
        return sum(s.false_frames for s in self.sequences)

    @property
    def hours(self) -> float:
        return sum(s.hours for s in self.sequences)

    @property
    def events_per_hour(self) -> float:
        return self.fa_events / self.hours if self.hours > 0 else math.nan

    def summary(self) -> dict[str, object]:
        lat, rng = self.latencies(), self.ranges()
        return {
            "rule": self.rule,
            "threshold": self.threshold,
            "sequences_with_target": self.n_targets,
            "detected": self.n_detected,
            "detection_rate": self.detection_rate,
            "latency_median_s": _nan_if_empty(lat, "median"),
            "latency_p90_s": _nan_if_empty(lat, "p90"),
            "mean_range_m": _nan_if_empty(rng, "mean"),
            "se_range_m": float(rng.std(ddof=1) / math.sqrt(rng.size)) if rng.size >= 2 else math.nan,
            "median_range_m": _nan_if_empty(rng, "median"),
            "n_ranges": int(rng.size),
            "fa_events": self.fa_events,
            "events_per_hour": self.events_per_hour,
            "false_frames": self.false_frames,
            "hours": self.hours,
            "gap_s": self.gap_s,
        }


def detection_timing(truth: Truth, fps: float, k: int) -> tuple[int | None, float | None, float | None]:
    """Latency of a declaration at frame ``k`` from the target's first frame (frames, seconds; None
    without a target onset) and the truth range there (None where it is not known)."""
    onset = truth.onset
    lat = k - onset if onset is not None else None
    rng = float(truth.range_m[k])
    return lat, (lat / fps if lat is not None else None), (rng if math.isfinite(rng) else None)


def score_fixed(
    rule: str,
    tracks: Mapping[str, RuleTrack],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    *,
    threshold: float,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
) -> FixedResult:
    """Score one rule at ``threshold`` on every sequence of ``tracks``."""
    h = float(threshold)
    out = []
    for name, tr in tracks.items():
        truth = truths[name]
        correct = correct_frames(tr, truth, margin)
        with np.errstate(invalid="ignore"):
            decl = tr.stat >= h
        good = np.flatnonzero(decl & correct)
        f = off_target_statistics(tr, truth, margin)
        events = count_events(f, h, gap_frames(gap_s, fps[name]))
        false = int(np.count_nonzero((f >= h) & (f > -np.inf)))
        hours = truth.n_frames / fps[name] / 3600.0
        if good.size:
            k = int(good[0])
            lat, lat_s, rng = detection_timing(truth, fps[name], k)
            out.append(
                FixedSequenceScore(
                    name, rule, h, truth.has_target, True, k, lat, lat_s, rng, float(tr.stat[k]), events, false, hours
                )
            )
        else:
            out.append(
                FixedSequenceScore(
                    name, rule, h, truth.has_target, False, None, None, None, None, None, events, false, hours
                )
            )
    return FixedResult(rule=rule, threshold=h, sequences=tuple(out), gap_s=gap_s)


def score_thresholds(
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    thresholds: Mapping[str, float],
    *,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
) -> dict[str, FixedResult]:
    """:func:`score_fixed` for every rule of ``thresholds`` (``tracks[seq][rule]``)."""
    return {
        rule: score_fixed(
            rule,
            {n: t[rule] for n, t in tracks.items()},
            truths,
            fps,
            threshold=h,
            margin=margin,
            gap_s=gap_s,
        )
        for rule, h in thresholds.items()
    }
