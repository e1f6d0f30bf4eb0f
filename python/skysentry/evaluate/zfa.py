"""Zero-false-alarm (ZFA) thresholds and detection ranges from per-frame statistic tables (seed 000, §III-B).

A rule declares at frame ``k`` when its test statistic ``s_k ≥ h`` (eqs. (8), (9); the ISD rule likewise),
at the *peak pixel* of that rule in that frame. A declaration is **correct** when the target is present and
the peak lies inside the target's box grown by ``margin`` pixels on every side (a blank ``w``/``h`` is a box
of size 0, i.e. the centre grown by the margin); any other declaration is a **false alarm**.

Two views:

``paper``
    only the first declaration of each sequence counts (seed 000 reports the range of the first
    declaration of each encounter). The first declaration at threshold ``h`` is at the first frame with
    ``s_k ≥ h``; frame ``k`` can be a first declaration only if ``s_k`` exceeds the running maximum
    ``M_k = max_{j<k} s_j`` ("record" frames). The ZFA threshold is the lowest ``h`` such that every
    threshold ≥ ``h`` gives zero false alarms: the next float above the largest statistic of an incorrect
    record frame, over the whole data set.
``continuous``
    every frame counts (a detector running on every frame): the ZFA threshold is the next float above
    the largest statistic of any incorrect frame.

If no frame could ever be a false alarm the threshold is ``-inf``. Detections are then scored at that
threshold: the first frame with ``s_k ≥ h`` (correct by construction), its latency from the first frame
with the target present, and the truth range at that frame.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .._numbers import real_number
from ..errors import DtypeError, InvalidValueError, ShapeError
from .dataset import Truth

__all__ = [
    "RuleTrack",
    "check_scoring_inputs",
    "SequenceScore",
    "VIEWS",
    "ZfaResult",
    "correct_frames",
    "false_alarm_statistics",
    "limiting_false_alarm",
    "LimitingFalseAlarm",
    "score_rule",
    "zfa_threshold",
]

VIEWS = ("paper", "continuous")


def _describe(v: Any) -> str:
    return f"an array of dtype {v.dtype}" if isinstance(v, np.ndarray) else type(v).__name__


@dataclass(frozen=True)
class RuleTrack:
    """Per-frame statistic of one rule on one sequence and its peak pixel (row, column)."""

    stat: np.ndarray
    row: np.ndarray
    col: np.ndarray

    def __post_init__(self) -> None:
        for name in ("stat", "row", "col"):
            # numeric arrays (array-likes taken as such): None or a list was an AttributeError ('shape')
            v = getattr(self, name)
            try:
                a: np.ndarray | None = np.asarray(v)
            except (TypeError, ValueError):  # ragged
                a = None
            if a is None or a.dtype.kind not in "iuf":
                raise DtypeError(f"RuleTrack: {name} must be a numeric array, got {_describe(v)}")
            object.__setattr__(self, name, a)
        n = self.stat.shape
        if self.stat.ndim != 1 or self.row.shape != n or self.col.shape != n:
            raise ShapeError(
                f"RuleTrack: stat, row, col must be 1-D of one length, got {self.stat.shape}, {self.row.shape}, {self.col.shape}"
            )
        for name in ("row", "col"):
            # a frame that can declare needs its peak pixel (a NaN row was a ValueError from int())
            bad = np.flatnonzero(~np.isfinite(getattr(self, name)) & ~np.isnan(self.stat))
            if bad.size:
                raise InvalidValueError(
                    f"RuleTrack: {name} must be finite where stat is not NaN, got {getattr(self, name)[bad[0]]} at frame {bad[0]}"
                )


@dataclass(frozen=True)
class SequenceScore:
    """First correct declaration of one rule on one sequence at the ZFA threshold."""

    sequence: str
    rule: str
    view: str
    has_target: bool
    detected: bool
    frame: int | None
    latency_frames: int | None
    latency_s: float | None
    range_m: float | None
    statistic: float | None

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


class DetectionCounts:
    """Detection counts of a result over its ``sequences`` (each with ``has_target`` and ``detected``);
    shared by :class:`ZfaResult` and the fixed-threshold ``FixedResult``."""

    sequences: tuple[Any, ...]

    @property
    def n_targets(self) -> int:
        return sum(s.has_target for s in self.sequences)

    @property
    def n_detected(self) -> int:
        return sum(s.detected for s in self.sequences)

    @property
    def detection_rate(self) -> float:
        return self.n_detected / self.n_targets if self.n_targets else math.nan


@dataclass(frozen=True)
class ZfaResult(DetectionCounts):
    """One rule in one view over a data set.

    ``on_target`` is threshold-free: the fraction of the frames with the target present in which the
    rule's peak pixel is on the target (inside the grown box).
    """

    rule: str
    view: str
    threshold: float
    sequences: tuple[SequenceScore, ...]
    on_target: float = math.nan
    limiting: LimitingFalseAlarm | None = None

    def ranges(self) -> np.ndarray:
        return np.array(
            [
                s.range_m
                for s in self.sequences
                if s.detected and s.range_m is not None and math.isfinite(s.range_m)
            ]
        )

    @property
    def mean_range_m(self) -> float:
        r = self.ranges()
        return float(r.mean()) if r.size else math.nan

    @property
    def se_range_m(self) -> float:
        """Standard error of the mean range, ``std(ddof=1) / sqrt(n)`` (NaN below two ranges)."""
        r = self.ranges()
        return float(r.std(ddof=1) / math.sqrt(r.size)) if r.size >= 2 else math.nan

    @property
    def mean_latency_s(self) -> float:
        lat = [s.latency_s for s in self.sequences if s.detected and s.latency_s is not None]
        return float(np.mean(lat)) if lat else math.nan

    def summary(self) -> dict[str, object]:
        return {
            "rule": self.rule,
            "view": self.view,
            "zfa_threshold": self.threshold,
            "sequences_with_target": self.n_targets,
            "detected": self.n_detected,
            "detection_rate": self.detection_rate,
            "mean_range_m": self.mean_range_m,
            "se_range_m": self.se_range_m,
            "n_ranges": int(self.ranges().size),
            "mean_latency_s": self.mean_latency_s,
            "peak_on_target": self.on_target,
            "zfa_set_by": self.limiting.label() if self.limiting is not None else "",
        }


def correct_frames(track: RuleTrack, truth: Truth, margin: float) -> np.ndarray:
    """Boolean per frame: would a declaration at the rule's peak pixel be correct?"""
    m = real_number(margin)
    if m is None or not m >= 0:  # None or a string was a TypeError from '>='
        raise InvalidValueError(f"margin must be >= 0, got {margin!r}")
    if not isinstance(track, RuleTrack) or not isinstance(truth, Truth):  # None was an AttributeError
        raise InvalidValueError(
            f"correct_frames: expected a RuleTrack and a Truth, got {type(track).__name__}, {type(truth).__name__}"
        )
    if track.stat.shape[0] != truth.n_frames:
        raise ShapeError(f"statistics have {track.stat.shape[0]} frames, truth has {truth.n_frames}")
    hw = np.where(np.isfinite(truth.w), truth.w / 2.0, 0.0) + m
    hh = np.where(np.isfinite(truth.h), truth.h / 2.0, 0.0) + m
    with np.errstate(invalid="ignore"):
        inside = (np.abs(track.col - truth.x) <= hw) & (np.abs(track.row - truth.y) <= hh)
    return truth.present & inside


def _record_frames(stat: np.ndarray) -> np.ndarray:
    """Frames that are the first declaration for some threshold: s_k > max_{j<k} s_j (NaN never declares)."""
    s = np.where(np.isnan(stat), -np.inf, stat)
    prev = np.concatenate([[-np.inf], np.maximum.accumulate(s)[:-1]]) if s.size else s
    return (s > prev) & np.isfinite(stat)


def _false_alarm_mask(track: RuleTrack, truth: Truth, margin: float, view: str) -> np.ndarray:
    """Frames whose declaration would be a false alarm (for ``view``)."""
    if view not in VIEWS:
        raise InvalidValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    wrong = ~correct_frames(track, truth, margin) & ~np.isnan(track.stat)
    if view == "paper":
        wrong &= _record_frames(track.stat)
    return wrong


def false_alarm_statistics(track: RuleTrack, truth: Truth, margin: float, view: str) -> np.ndarray:
    """Statistics of the frames whose declaration would be a false alarm (for ``view``)."""
    return track.stat[_false_alarm_mask(track, truth, margin, view)]


@dataclass(frozen=True)
class LimitingFalseAlarm:
    """The false alarm that sets a ZFA threshold: where the largest incorrect declaration statistic is.

    ``target_present`` tells a declaration beside a visible target (peak outside the grown box) from one
    on an empty frame.
    """

    sequence: str
    frame: int
    statistic: float
    row: int
    col: int
    target_present: bool

    def label(self) -> str:
        """``SEQ frame K (row, col)``, with ``beside target`` when the target was in the frame."""
        where = "beside target" if self.target_present else "no target"
        return f"{self.sequence} frame {self.frame} ({self.row}, {self.col}), {where}"


def limiting_false_alarm(
    tracks: dict[str, RuleTrack], truths: dict[str, Truth], margin: float, view: str
) -> LimitingFalseAlarm | None:
    """The incorrect declaration with the largest statistic over the data set (None when there is none)."""
    best: LimitingFalseAlarm | None = None
    for name, tr in tracks.items():
        truth = truths[name]
        idx = np.flatnonzero(_false_alarm_mask(tr, truth, margin, view))
        if not idx.size:
            continue
        k = int(idx[np.argmax(tr.stat[idx])])
        s = float(tr.stat[k])
        if best is None or s > best.statistic:
            best = LimitingFalseAlarm(
                sequence=name,
                frame=k,
                statistic=s,
                row=int(tr.row[k]),
                col=int(tr.col[k]),
                target_present=bool(truth.present[k]),
            )
    return best


def zfa_threshold(tracks: dict[str, RuleTrack], truths: dict[str, Truth], margin: float, view: str) -> float:
    """Lowest threshold ``h`` such that every threshold ≥ ``h`` gives zero false alarms over the data set."""
    _, margin = check_scoring_inputs(tracks, truths, None, margin=margin, view=view)
    lim = limiting_false_alarm(tracks, truths, margin, view)
    return float(np.nextafter(lim.statistic, np.inf)) if lim is not None else -math.inf


def check_scoring_inputs(
    tracks: Any, truths: Any, fps: Any, *, margin: Any, view: str | None = None
) -> tuple[dict[Any, float], float]:
    """InvalidValueError naming the argument unless every sequence of ``tracks`` is a
    :class:`RuleTrack` with a :class:`Truth` and a frame rate (finite, > 0; not checked when ``fps``
    is None, for :func:`zfa_threshold`, which takes none), ``margin`` is a finite number ≥ 0 and
    ``view`` (if given) is one of the two views — the checks the scoring functions make before any
    work (a frame rate of 0 used to end in a ZeroDivisionError, a missing truth in a KeyError, a list
    of tracks in an AttributeError). Returns the frame rates of ``tracks``' sequences and ``margin``
    as Python floats (numpy scalars are the numbers they hold: an ``np.float32`` frame rate made
    ``np.float32`` latencies, which JSON cannot write)."""
    for name, what in ((tracks, "tracks"), (truths, "truths"), (fps, "fps")):
        if not hasattr(name, "keys") and not (name is None and what == "fps"):
            raise InvalidValueError(f"{what}: expected a mapping of sequence names, got {type(name).__name__}")
    rates: dict[Any, float] = {}
    for seq in tracks:
        if not isinstance(tracks[seq], RuleTrack):
            raise InvalidValueError(f"tracks[{seq!r}]: expected a RuleTrack, got {type(tracks[seq]).__name__}")
        if seq not in truths:
            raise InvalidValueError(f"truths: no truth for sequence {seq!r}")
        if not isinstance(truths[seq], Truth):
            raise InvalidValueError(f"truths[{seq!r}]: expected a Truth, got {type(truths[seq]).__name__}")
        if fps is None:
            continue
        if seq not in fps:
            raise InvalidValueError(f"fps: no frame rate for sequence {seq!r}")
        f = real_number(fps[seq])
        if f is None or not (math.isfinite(f) and f > 0):
            raise InvalidValueError(f"fps[{seq!r}]: must be a finite number > 0, got {fps[seq]!r}")
        rates[seq] = f
    m = real_number(margin)
    if m is None or not (math.isfinite(m) and m >= 0):
        raise InvalidValueError(f"margin: must be a finite number >= 0, got {margin!r}")
    if view is not None and view not in ("paper", "continuous"):
        raise InvalidValueError(f"view: expected 'paper' or 'continuous', got {view!r}")
    return rates, m


def score_rule(
    rule: str,
    tracks: dict[str, RuleTrack],
    truths: dict[str, Truth],
    fps: dict[str, float],
    *,
    margin: float,
    view: str,
    threshold: float | None = None,
) -> ZfaResult:
    """Score one rule on a data set at its ZFA threshold (or at ``threshold`` if given)."""
    fps, margin = check_scoring_inputs(tracks, truths, fps, margin=margin, view=view)
    if threshold is not None and ((th := real_number(threshold)) is None or math.isnan(th)):
        raise InvalidValueError(f"threshold: must be a number (±inf allowed), got {threshold!r}")
    lim = limiting_false_alarm(tracks, truths, margin, view)
    if threshold is None:
        h = float(np.nextafter(lim.statistic, np.inf)) if lim is not None else -math.inf
    else:
        h = float(threshold)
    scores = []
    for name, tr in tracks.items():
        truth = truths[name]
        correct = correct_frames(tr, truth, margin)
        with np.errstate(invalid="ignore"):
            decl = np.flatnonzero(tr.stat >= h)
        onset = truth.onset
        k, ok = -1, False
        if decl.size:
            if view == "paper":  # the first declaration decides (a false alarm there is a miss)
                k, ok = int(decl[0]), bool(correct[decl[0]])
            else:  # at the ZFA threshold every declaration is correct; at a lower one take the first correct
                good = decl[correct[decl]]
                if good.size:
                    k, ok = int(good[0]), True
        if ok:
            rng = float(truth.range_m[k])
            lat = k - onset if onset is not None else None
            scores.append(
                SequenceScore(
                    sequence=name,
                    rule=rule,
                    view=view,
                    has_target=truth.has_target,
                    detected=True,
                    frame=k,
                    latency_frames=lat,
                    latency_s=(lat / fps[name]) if lat is not None else None,
                    range_m=rng if math.isfinite(rng) else None,
                    statistic=float(tr.stat[k]),
                )
            )
        else:
            scores.append(
                SequenceScore(name, rule, view, truth.has_target, False, None, None, None, None, None)
            )
    hits = sum(int(correct_frames(tr, truths[n], margin).sum()) for n, tr in tracks.items())
    present = sum(int(truths[n].present.sum()) for n in tracks)
    return ZfaResult(
        rule=rule,
        view=view,
        threshold=h,
        sequences=tuple(scores),
        on_target=hits / present if present else math.nan,
        limiting=lim if threshold is None else None,
    )
