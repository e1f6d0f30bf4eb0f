"""Calibration: the lowest threshold of each rule whose false-alarm event rate is at most R per hour.

``skysentry calibrate DATASET [DATASET ...] --far R --out FILE.json``. On the per-frame statistics of the
pooled data sets (:class:`~skysentry.evaluate.runner.StatisticsSet`), for each rule:

* ``hours`` = Σ frames / fps / 3600 over every sequence (with and without a target);
* ``events(h)`` = false-alarm events at threshold ``h`` (:mod:`skysentry.evaluate.events`: maximal
  runs of off-target declarations, gaps of up to ``gap_s`` seconds merged), summed over the sequences;
* the **calibrated threshold** is the lowest ``h`` such that every threshold ≥ ``h`` has
  ``events ≤ R · hours``: sweeping the distinct off-target statistics ``v_1 > v_2 > …`` from the top, the
  first ``v_j`` with ``events(v_j) > R · hours`` is the one that may not declare, and ``h`` is the next
  float above it (``−inf`` if none exceeds). ``events(h)`` is not monotone (a lower threshold can join
  two events), so a lower isolated threshold with few enough events may exist; as for the ZFA thresholds
  of :mod:`skysentry.evaluate.zfa`, the upward-closed one is taken — the threshold a sweep from above
  stops at.

With ``R = 0`` this is exactly the continuous-view ZFA threshold of :func:`~skysentry.evaluate.zfa.zfa_threshold`
(the next float above the largest off-target statistic). A data set of ``T`` hours allows ``⌊R·T⌋``
events: on under ``1/R`` hours of video a calibration at ``R`` is a ZFA calibration.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._numbers import real_number
from ..errors import InvalidValueError
from .dataset import Truth
from .events import DEFAULT_GAP_S, EventBounds, event_bounds, gap_frames, off_target_statistics
from .zfa import RuleTrack, check_scoring_inputs

if TYPE_CHECKING:
    from .runner import EvaluateConfig, StatisticsSet

__all__ = [
    "RuleCalibration",
    "calibrate",
    "calibrate_rule",
    "calibration_record",
    "check_far",
    "pooled_bounds",
]


def check_far(far: Any) -> float:
    """R must be a finite number ≥ 0 (events per hour); numpy's too (``np.float32(1)`` was refused)."""
    r = real_number(far)
    if r is None or not math.isfinite(r) or r < 0:
        raise InvalidValueError(
            f"--far: false-alarm rate must be a finite number >= 0 events/hour, got {far!r}"
        )
    return r


@dataclass(frozen=True)
class RuleCalibration:
    """The calibrated threshold of one rule and the facts it rests on."""

    rule: str
    threshold: float
    far_per_hour: float
    hours: float
    allowed_events: float  # R · hours
    events: int  # false-alarm events at the threshold
    false_frames: int  # frames with an off-target declaration at the threshold
    set_by: str  # the off-target declaration just below the threshold ('' when -inf)

    def to_dict(self) -> dict[str, object]:
        return {
            "rule": self.rule,
            "threshold": self.threshold,
            "far_per_hour": self.far_per_hour,
            "hours": self.hours,
            "allowed_events": self.allowed_events,
            "events": self.events,
            "false_frames": self.false_frames,
            "set_by": self.set_by,
        }


def pooled_bounds(
    tracks: Mapping[str, RuleTrack],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    *,
    margin: float,
    gap_s: float,
) -> tuple[EventBounds, dict[str, np.ndarray]]:
    """Event bounds of all sequences pooled, and each sequence's off-target statistics ``f_k``."""
    f = {n: off_target_statistics(tr, truths[n], margin) for n, tr in tracks.items()}
    parts = [event_bounds(f[n], gap_frames(gap_s, fps[n])) for n in tracks]
    return EventBounds.concat(parts), f


def calibrate_rule(
    rule: str,
    tracks: Mapping[str, RuleTrack],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    *,
    far: float,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
) -> RuleCalibration:
    """Calibrate one rule (``tracks[seq]``) at ``far`` events per hour (see the module docstring)."""
    far = check_far(far)
    fps, margin = check_scoring_inputs(tracks, truths, fps, margin=margin)
    if not tracks:
        raise InvalidValueError("calibrate: no sequence")
    hours = sum(truths[n].n_frames / fps[n] for n in tracks) / 3600.0
    allowed = far * hours
    eb, f = pooled_bounds(tracks, truths, fps, margin=margin, gap_s=gap_s)
    v = np.unique(eb.f)[::-1]  # distinct off-target statistics, descending
    over = np.flatnonzero(eb.events(v) > allowed * (1.0 + 1e-12)) if v.size else np.empty(0, int)
    if over.size:
        vj = float(v[over[0]])
        h = float(np.nextafter(vj, np.inf))
        name, k = next((n, int(np.flatnonzero(fk == vj)[0])) for n, fk in f.items() if np.any(fk == vj))
        tr = tracks[name]
        where = "beside target" if truths[name].present[k] else "no target"
        set_by = f"{name} frame {k} ({int(tr.row[k])}, {int(tr.col[k])}), {where}"
    else:
        h, set_by = -math.inf, ""
    return RuleCalibration(
        rule=rule,
        threshold=h,
        far_per_hour=far,
        hours=hours,
        allowed_events=allowed,
        events=int(eb.events(h)),
        false_frames=int(eb.frames(h)),
        set_by=set_by,
    )


def calibrate(
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    rules: Sequence[str],
    *,
    far: float,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
) -> dict[str, RuleCalibration]:
    """:func:`calibrate_rule` for every rule (``tracks[seq][rule]``)."""
    if isinstance(rules, str) or not isinstance(rules, Iterable):  # a str was taken letter by letter
        raise InvalidValueError(f"rules: expected a sequence of rule names, got {type(rules).__name__}")
    if not isinstance(tracks, Mapping) or not all(isinstance(t, Mapping) for t in tracks.values()):
        raise InvalidValueError("tracks: expected a mapping of sequence names to mappings of rule names")
    rules = list(rules)
    known = set.intersection(*(set(t) for t in tracks.values())) if tracks else set(rules)
    if bad := [r for r in rules if not isinstance(r, str) or r not in known]:  # a KeyError (a list: TypeError)
        raise InvalidValueError(
            f"rules: unknown rule(s) {', '.join(map(str, bad))} "
            f"(expected {', '.join(sorted(map(str, known))) or 'none: no rule is in every sequence'})"
        )
    return {
        r: calibrate_rule(
            r, {n: t[r] for n, t in tracks.items()}, truths, fps, far=far, margin=margin, gap_s=gap_s
        )
        for r in rules
    }


def calibration_record(
    st: StatisticsSet,
    cfg: EvaluateConfig,
    cal: Mapping[str, RuleCalibration],
    *,
    datasets: Sequence[Mapping[str, Any]],
    far: float,
    gap_s: float,
    in_sample: Mapping[str, Any],
    cross_validation: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """The JSON record of a calibration (see :mod:`skysentry.detect.thresholds_file`)."""
    from .. import __version__
    from ..detect import DetectorConfig
    from ..detect.thresholds_file import FORMAT, FORMAT_VERSION, detector_fingerprint

    n_frames = sum(t.n_frames for t in st.truths.values())
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "skysentry_version": __version__,
        "datasets": list(datasets),
        "sequences": len(st.truths),
        "sequences_with_target": sum(t.has_target for t in st.truths.values()),
        "frames": n_frames,
        "hours": st.hours,
        "far_per_hour": far,
        "gap_s": gap_s,
        "margin": cfg.margin,
        "detector": detector_fingerprint(DetectorConfig(**cfg.detector)),
        "evaluate": {
            "polarity": cfg.polarity,
            "sky": cfg.sky,
            "sky_margin": cfg.sky_margin,
            "sky_ground": cfg.sky_ground,
            "border": cfg.border,
            "evidence_border": cfg.evidence_border,
            "mask": cfg.mask,
        },
        "polarities": sorted(set(st.polarities.values())),
        "frame_rates": sorted({float(st.fps[n]) for n in st.truths}),
        "thresholds": {r: c.threshold for r, c in cal.items()},
        "threshold_scale": {"isd": "-log10 X^{N+1} (the detector's isd_log10)"},
        "calibration": {r: c.to_dict() for r, c in cal.items()},
        "in_sample": dict(in_sample),
        "cross_validation": dict(cross_validation) if cross_validation is not None else None,
        "errors": dict(st.errors),
    }
