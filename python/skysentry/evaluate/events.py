"""False-alarm events: runs of off-target declarations, counted exactly as a function of the threshold.

A rule *declares* at frame ``k`` when its statistic ``s_k ≥ h``, at the rule's peak pixel; a declaration
is **off target** (a false alarm) when it is not correct in the sense of
:func:`skysentry.evaluate.zfa.correct_frames` — no target in the frame, or the peak outside the truth box
grown by the margin. Every frame counts (the continuous view of :mod:`skysentry.evaluate.zfa`).

A **false-alarm event** is a maximal run of consecutive frames with an off-target declaration, where a
run broken by at most ``max_gap`` frames without one is still one event: two off-target frames
``k < k'`` with none between them belong to one event when ``k' − k − 1 ≤ max_gap``. The tolerance is
given in seconds (``gap_s``, default :data:`DEFAULT_GAP_S` = 1 s) and turned into frames per sequence by
:func:`gap_frames` (``⌊gap_s · fps⌋``): an alarm that flickers off for less than a second and comes back
is one alert to the pilot, as one track is one false positive in the Airborne Object Tracking
benchmark's HFAR. No spatial condition: two false alarms at different pixels in one run are one event.

Counting as a function of ``h`` (exact, no sweep). Let ``f_k = s_k`` on off-target frames and ``−∞``
elsewhere. At threshold ``h`` frame ``k`` *starts* an event when ``f_k ≥ h`` and no frame of the
``max_gap + 1`` before it has ``f_j ≥ h``, i.e. when ``w_k < h ≤ f_k`` with
``w_k = max_{k−max_gap−1 ≤ j < k} f_j``. So with ``m_k = min(w_k, f_k)``::

    events(h) = #{k : f_k ≥ h} − #{k : m_k ≥ h}

summed over the sequences. ``events(h)`` is not monotone in ``h``: lowering the threshold can join two
events into one.
"""

from __future__ import annotations

import math

import numpy as np

from .._numbers import real_number
from ..errors import InvalidValueError
from .dataset import Truth
from .zfa import RuleTrack, correct_frames

__all__ = [
    "DEFAULT_GAP_S",
    "EventBounds",
    "count_events",
    "event_bounds",
    "events_at",
    "gap_frames",
    "off_target_statistics",
]

#: Default tolerance (seconds) of a gap inside one false-alarm event.
DEFAULT_GAP_S = 1.0
#: Largest gap :func:`gap_frames` returns (frames): longer than any sequence.
MAX_GAP_FRAMES = 2**62


def gap_frames(gap_s: float, fps: float) -> int:
    """Frames of tolerated gap inside one event: ``⌊gap_s · fps⌋`` (0: only consecutive frames join);
    at most :data:`MAX_GAP_FRAMES` (a gap longer than a sequence joins all of it alike)."""
    g = real_number(gap_s)
    if g is None or not (math.isfinite(g) and g >= 0):
        raise InvalidValueError(f"gap_s must be a finite number >= 0, got {gap_s!r}")
    frames = g * float(fps) + 1e-9  # finite × finite may overflow: int(inf) was an OverflowError
    return int(math.floor(frames)) if frames < MAX_GAP_FRAMES else MAX_GAP_FRAMES


def off_target_statistics(track: RuleTrack, truth: Truth, margin: float) -> np.ndarray:
    """``f_k``: the statistic where a declaration would be off target, ``−inf`` elsewhere (and at NaN)."""
    wrong = ~correct_frames(track, truth, margin) & ~np.isnan(track.stat)
    return np.where(wrong, track.stat, -np.inf)


def count_events(f: np.ndarray, h: float, max_gap: int) -> int:
    """Events at threshold ``h`` by labelling runs directly (the reference for :func:`events_at`)."""
    idx = np.flatnonzero((f >= h) & (f > -np.inf))
    if not idx.size:
        return 0
    return 1 + int(np.count_nonzero(np.diff(idx) > max_gap + 1))


class EventBounds:
    """``f_k`` and ``m_k`` of every off-target frame of a set of sequences, sorted for fast counting."""

    def __init__(self, f: np.ndarray, m: np.ndarray) -> None:
        self.f = np.sort(f)
        self.m = np.sort(m[np.isfinite(m)])

    @classmethod
    def concat(cls, parts: list[EventBounds]) -> EventBounds:
        if not parts:
            return cls(np.empty(0), np.empty(0))
        return cls(np.concatenate([p.f for p in parts]), np.concatenate([p.m for p in parts]))

    def events(self, h: float | np.ndarray) -> np.ndarray:
        """``events(h)`` for a scalar or an array of thresholds."""
        h = np.asarray(h, dtype=np.float64)
        a = self.f.size - np.searchsorted(self.f, h, side="left")
        b = self.m.size - np.searchsorted(self.m, h, side="left")
        return np.asarray(a - b)

    def frames(self, h: float | np.ndarray) -> np.ndarray:
        """Off-target frames (false declarations) at threshold ``h``."""
        h = np.asarray(h, dtype=np.float64)
        return np.asarray(self.f.size - np.searchsorted(self.f, h, side="left"))


def event_bounds(f: np.ndarray, max_gap: int) -> EventBounds:
    """:class:`EventBounds` of one sequence from its ``f_k`` (:func:`off_target_statistics`)."""
    f = np.asarray(f, dtype=np.float64)
    if max_gap < 0:
        raise InvalidValueError(f"max_gap must be >= 0, got {max_gap}")
    # a gap longer than the sequence joins all of it alike: the window never needs more than n + 1
    # frames (gap_s = 1e12 asked numpy for a window of 3·10¹³ frames)
    n = f.size
    win = min(max_gap, n) + 1
    keep = np.isfinite(f) | (f == np.inf)
    if not n or not keep.any():
        return EventBounds(np.empty(0), np.empty(0))
    padded = np.concatenate([np.full(win, -np.inf), f])
    w = np.lib.stride_tricks.sliding_window_view(padded, win)[:n].max(axis=1)  # max of f[k-win : k]
    m = np.minimum(w, f)
    return EventBounds(f[keep], m[keep])


def events_at(h: float | np.ndarray, f: np.ndarray, max_gap: int) -> np.ndarray:
    """``events(h)`` of one sequence through :func:`event_bounds` (vectorised over ``h``)."""
    return event_bounds(f, max_gap).events(h)
