"""Operating curve: detection rate against false-alarm events per hour over all thresholds.

For one rule on a data set, both quantities are step functions of the threshold ``h`` that change only
at statistics of the data: the detection rate (:mod:`skysentry.evaluate.fixed`: a sequence is detected at
``h`` iff its largest *correct* statistic ``M ≥ h``) at the ``M`` of each target sequence, and the
false-alarm events (:mod:`skysentry.evaluate.events`) at the ``f_k`` and ``m_k``. Between consecutive
breakpoints ``v_{i+1} < v_i`` both are constant, so the curve is evaluated exactly once per interval
``(v_{i+1}, v_i]``, at its lowest threshold ``nextafter(v_{i+1}, +inf)`` (and at ``−inf`` for the last).
The row with zero events and the highest detection rate is then the continuous-view ZFA threshold —
the curve's left end. Of a run of rows with the same detections and events only the lowest threshold
is kept (its ``false_frames`` are those of that threshold); beyond
``max_rows`` only the Pareto front (no other row has as few events and a higher detection rate), the
rows where the detection count changes, and an even subsample are kept.

``curve.csv`` columns: ``rule, threshold, detected, targets, detection_rate, fa_events,
events_per_hour, false_frames, pareto``; ``curve.png``: one panel per rule, the ZFA point and the
shipped (fixed) thresholds marked.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_open, atomic_path, csv_ready
from .calibrate import pooled_bounds
from .dataset import Truth
from .events import DEFAULT_GAP_S
from .rules import rule_label
from .zfa import RuleTrack, correct_frames

__all__ = ["CURVE_COLUMNS", "operating_curve", "plot_curves", "write_curves"]

CURVE_COLUMNS = (
    "rule", "threshold", "detected", "targets", "detection_rate",
    "fa_events", "events_per_hour", "false_frames", "pareto",
)  # fmt: skip


def operating_curve(
    rule: str,
    tracks: Mapping[str, RuleTrack],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    *,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
    max_rows: int = 4000,
) -> list[dict[str, Any]]:
    """Rows of the operating curve of one rule, by decreasing threshold (see the module docstring)."""
    hours = sum(truths[n].n_frames / fps[n] for n in tracks) / 3600.0
    best = []  # largest correct statistic of each target sequence (-inf: never on target)
    for n, tr in tracks.items():
        if not truths[n].has_target:
            continue
        ok = correct_frames(tr, truths[n], margin) & ~np.isnan(tr.stat)
        best.append(float(tr.stat[ok].max()) if ok.any() else -math.inf)
    n_t = len(best)
    allb = np.array(best, dtype=np.float64)
    m_best = np.sort(allb[allb > -np.inf])  # a target never under the peak is detected at no threshold
    eb, _ = pooled_bounds(tracks, truths, fps, margin=margin, gap_s=gap_s)
    v = np.unique(np.concatenate([m_best, eb.f, eb.m]))
    v = v[np.isfinite(v)][::-1]
    h = np.concatenate([np.nextafter(v, np.inf), [-np.inf]])
    det = m_best.size - np.searchsorted(m_best, h, side="left")
    ev = eb.events(h)
    ff = eb.frames(h)
    # drop a row equal to the next one (keep the lowest threshold of a run of equal rows)
    same_next = np.zeros(h.size, bool)
    same_next[:-1] = (det[:-1] == det[1:]) & (ev[:-1] == ev[1:])
    keep = ~same_next
    idx = np.flatnonzero(keep)
    # Pareto front: by events ascending, detection strictly above every row with as few events
    order = idx[np.lexsort((-det[idx], ev[idx]))]
    pareto = np.zeros(h.size, bool)
    top = -1
    for i in order:
        if det[i] > top:
            pareto[i], top = True, det[i]
    if idx.size > max_rows:
        changes = np.zeros(h.size, bool)
        changes[1:] = det[1:] != det[:-1]
        sub = np.zeros(h.size, bool)
        sub[idx[np.linspace(0, idx.size - 1, max_rows).astype(int)]] = True
        idx = np.flatnonzero(keep & (pareto | changes | sub))
    return [
        {
            "rule": rule,
            "threshold": float(h[i]),
            "detected": int(det[i]),
            "targets": n_t,
            "detection_rate": float(det[i]) / n_t if n_t else math.nan,
            "fa_events": int(ev[i]),
            "events_per_hour": float(ev[i]) / hours if hours > 0 else math.nan,
            "false_frames": int(ff[i]),
            "pareto": bool(pareto[i]),
        }
        for i in idx
    ]


def write_curves(path: Path, curves: Mapping[str, Sequence[Mapping[str, Any]]]) -> None:
    """All rules' curves in one CSV (atomically)."""
    with atomic_open(path, "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(CURVE_COLUMNS))
        wr.writeheader()
        for rows in curves.values():
            for r in rows:
                wr.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in csv_ready(r).items()})


def _zfa_row(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    zero = [r for r in rows if r["fa_events"] == 0]
    return min(zero, key=lambda r: r["threshold"]) if zero else None


def plot_curves(
    path: Path,
    curves: Mapping[str, Sequence[Mapping[str, Any]]],
    *,
    marks: Mapping[str, tuple[float, float, str]] | None = None,
    title: str = "Operating curves",
) -> None:
    """Detection rate vs false-alarm events per hour, one panel per rule; the ZFA point (left end) and
    ``marks[rule] = (events_per_hour, detection_rate, label)`` (the shipped thresholds) marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rules = list(curves)
    ncol = min(2, len(rules))
    nrow = math.ceil(len(rules) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.6 * nrow), squeeze=False)
    for ax, rule in zip(axes.flat, rules, strict=False):
        rows = curves[rule]
        x = np.array([r["events_per_hour"] for r in rows], dtype=float)
        y = np.array([100.0 * r["detection_rate"] for r in rows], dtype=float)
        par = np.array([r["pareto"] for r in rows], dtype=bool)
        ax.plot(x, y, ".", ms=2, color="0.7", label="every threshold")
        if par.any():
            o = np.argsort(x[par])
            ax.step(x[par][o], y[par][o], where="post", color="tab:blue", lw=1.2, label="Pareto front")
        z = _zfa_row(rows)
        if z is not None:
            ax.plot([0.0], [100.0 * z["detection_rate"]], "o", color="tab:red", ms=6,
                    label=f"ZFA h = {z['threshold']:.4g}")  # fmt: skip
        if marks and rule in marks:
            mx, my, lab = marks[rule]
            ax.plot([mx], [100.0 * my], "*", color="tab:green", ms=11, label=lab)
        finite = x[np.isfinite(x)]
        if finite.size and finite.max() > 0:
            ax.set_xscale("symlog", linthresh=1.0)
        ax.set_ylim(-3, 103)
        ax.set_xlabel("false-alarm events per hour")
        ax.set_ylabel("detected (%)")
        ax.set_title(rule_label(rule), fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    for ax in list(axes.flat)[len(rules) :]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
