"""``DIR/review.html``: the failures of an evaluation as pictures (written by ``skysentry evaluate --out DIR``).

One self-contained page (images embedded as base64 PNG, inline style, no script, nothing fetched) with
the summary tables on top and then, grouped by sequence, one card per failure:

* the **N worst false alarms** of each rule (``--review-worst N``): the off-target frames (see
  :mod:`skysentry.evaluate.events`) with the largest statistics, at most one per ``window`` frames of a
  sequence (a run of one false alarm is shown once) — whether or not they reach the threshold, since at
  the ZFA threshold none does and the largest ones are what holds it up;
* **every missed target** (no correct declaration at the review threshold): shown at its best chance,
  the correct frame with the largest statistic, or the first frame with the target when the peak is
  never on it;
* **every late target** (first correct declaration more than ``late_s`` after the target appears): shown
  at that declaration.

The review threshold of a rule is the fixed one (``--thresholds``) when given, else the continuous-view
ZFA threshold. Each card: a crop of the frame around the peak (false alarm) or the target (missed,
late), contrast-stretched (1st–99th percentile of the crop), upscaled with nearest-neighbour pixels, the
rule's peak marked (red cross) and the truth box drawn (green; dashed = grown by the margin); the
sequence, frame, rule, statistic, threshold; and a strip of the statistic over the frames around it
(threshold dashed red, the frame marked, target frames shaded).
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_open
from .events import DEFAULT_GAP_S, gap_frames, off_target_statistics
from .rules import rule_label
from .zfa import correct_frames

if TYPE_CHECKING:
    from .fixed import FixedResult
    from .runner import EvaluateConfig, Evaluation

__all__ = ["ReviewItem", "review_items", "write_review"]

CROP = 48  # pixels of the frame around the centre of a card
UPSCALE = 4
STRIP = 75  # frames either side in the strip plot


@dataclass(frozen=True)
class ReviewItem:
    """One card of the review page."""

    sequence: str
    rule: str
    kind: str  # 'false alarm', 'missed', 'late'
    frame: int
    statistic: float
    threshold: float
    peak: tuple[int, int]  # (row, col) of the rule's peak at that frame
    latency_s: float | None = None

    @property
    def above(self) -> bool:
        return bool(self.statistic >= self.threshold)


def review_items(
    ev: Evaluation,
    thresholds: Mapping[str, float],
    *,
    margin: float,
    worst: int = 10,
    late_s: float = 2.0,
    gap_s: float = DEFAULT_GAP_S,
) -> list[ReviewItem]:
    """The cards: per rule the ``worst`` false alarms, every missed and every late target."""
    items: list[ReviewItem] = []
    k: int
    for rule, h in thresholds.items():
        cands: list[tuple[float, str, int]] = []
        for name, per_rule in ev.tracks.items():
            tr, truth = per_rule[rule], ev.truths[name]
            f = off_target_statistics(tr, truth, margin)
            cands += [(float(f[j]), name, int(j)) for j in np.flatnonzero(f > -np.inf)]
        cands.sort(key=lambda c: (-c[0], c[1], c[2]))
        chosen: list[tuple[float, str, int]] = []
        for s, name, k in cands:
            if len(chosen) >= worst:
                break
            win = max(gap_frames(gap_s, ev.fps[name]), 15)
            if any(n == name and abs(k - kk) <= win for _, n, kk in chosen):
                continue
            chosen.append((s, name, k))
        for s, name, k in chosen:
            tr = ev.tracks[name][rule]
            items.append(ReviewItem(name, rule, "false alarm", k, s, h, (int(tr.row[k]), int(tr.col[k]))))
        for name, per_rule in ev.tracks.items():
            truth = ev.truths[name]
            if not truth.has_target:
                continue
            tr = per_rule[rule]
            ok = correct_frames(tr, truth, margin) & ~np.isnan(tr.stat)
            with np.errstate(invalid="ignore"):
                good = np.flatnonzero(ok & (tr.stat >= h))
            onset = truth.onset if truth.onset is not None else 0
            if good.size:
                k = int(good[0])
                lat = (k - onset) / ev.fps[name]
                if lat > late_s:
                    items.append(
                        ReviewItem(
                            name, rule, "late", k, float(tr.stat[k]), h, (int(tr.row[k]), int(tr.col[k])), lat
                        )  # fmt: skip
                    )
                continue
            if ok.any():
                cand = np.flatnonzero(ok)
                k = int(cand[np.argmax(tr.stat[cand])])
            else:
                k = onset
            s = float(tr.stat[k])
            items.append(ReviewItem(name, rule, "missed", k, s, h, (int(tr.row[k]), int(tr.col[k]))))
    return items


def _png(img: np.ndarray) -> str:
    import cv2

    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - cv2 encodes any uint8 image
        raise RuntimeError("PNG encoding failed")
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _crop(frame: np.ndarray, item: ReviewItem, truth: Any, margin: float) -> str:
    """Upscaled, contrast-stretched crop with the peak and the truth box drawn (PNG data URI)."""
    import cv2

    hgt, wid = frame.shape[:2]
    k = item.frame
    present = bool(truth.present[k])
    if item.kind == "false alarm" or not present:
        cy, cx = item.peak
    else:
        cy, cx = int(round(truth.y[k])), int(round(truth.x[k]))
    r0 = int(min(max(cy - CROP // 2, 0), max(hgt - CROP, 0)))
    c0 = int(min(max(cx - CROP // 2, 0), max(wid - CROP, 0)))
    sub = frame[r0 : r0 + CROP, c0 : c0 + CROP].astype(np.float64)
    lo, hi = np.percentile(sub, [1, 99]) if sub.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    g = np.clip((sub - lo) / (hi - lo) * 255.0, 0, 255).astype(np.uint8)
    big = cv2.resize(g, (g.shape[1] * UPSCALE, g.shape[0] * UPSCALE), interpolation=cv2.INTER_NEAREST)
    rgb = cv2.cvtColor(big, cv2.COLOR_GRAY2BGR)

    def px(r: float, c: float) -> tuple[int, int]:
        return int(round((c - c0 + 0.5) * UPSCALE)), int(round((r - r0 + 0.5) * UPSCALE))

    if present:
        w = truth.w[k] if math.isfinite(truth.w[k]) else 0.0
        h = truth.h[k] if math.isfinite(truth.h[k]) else 0.0
        x, y = truth.x[k], truth.y[k]
        cv2.rectangle(rgb, px(y - h / 2, x - w / 2), px(y + h / 2, x + w / 2), (60, 200, 60), 1)
        gx0, gy0 = px(y - h / 2 - margin, x - w / 2 - margin)
        gx1, gy1 = px(y + h / 2 + margin, x + w / 2 + margin)
        for t in range(0, 2 * (gx1 - gx0 + gy1 - gy0), 8):  # dashed grown box
            for a, b in (((gx0 + t, gy0), (gx0 + t + 3, gy0)), ((gx0 + t, gy1), (gx0 + t + 3, gy1)),
                         ((gx0, gy0 + t), (gx0, gy0 + t + 3)), ((gx1, gy0 + t), (gx1, gy0 + t + 3))):  # fmt: skip
                if a[0] <= gx1 and a[1] <= gy1:
                    cv2.line(rgb, a, (min(b[0], gx1), min(b[1], gy1)), (60, 200, 60), 1)
    if item.peak[0] >= 0:
        pc = px(item.peak[0], item.peak[1])
        cv2.drawMarker(rgb, pc, (40, 40, 230), cv2.MARKER_CROSS, 3 * UPSCALE, 1)
    return _png(rgb)


def _strip(ax_fig: Any, stat: np.ndarray, present: np.ndarray, item: ReviewItem) -> str:
    fig, ax = ax_fig
    ax.clear()
    n = stat.size
    a, b = max(0, item.frame - STRIP), min(n, item.frame + STRIP + 1)
    k = np.arange(a, b)
    ax.plot(k, stat[a:b], lw=0.8, color="k")
    seg = stat[a:b][np.isfinite(stat[a:b])]
    span = max(float(np.abs(seg).max()) if seg.size else 1.0, 1.0)
    if math.isfinite(item.threshold) and abs(item.threshold) <= 1e6 * span:
        # (a threshold far beyond the data, e.g. 1e308 from a hand-edited file, is not drawn: its axis
        # range would overflow matplotlib's tick formatter)
        ax.axhline(item.threshold, color="tab:red", ls="--", lw=0.8)
    ax.axvline(item.frame, color="tab:blue", lw=0.8)
    if present[a:b].any():
        ax.fill_between(k, 0, 1, where=present[a:b], transform=ax.get_xaxis_transform(),
                        color="tab:green", alpha=0.12, lw=0)  # fmt: skip
    t = abs(item.threshold)
    if math.isfinite(t) and t > 0 and seg.size and t < 1e-3 * float(np.abs(seg).max()):
        # keep a tiny threshold visible (Greedy 2); floored so a one-ulp threshold cannot overflow it
        ax.set_yscale("symlog", linthresh=max(t, 1e-9 * float(np.abs(seg).max())))
    else:
        ax.set_yscale("linear")
    ax.tick_params(labelsize=6)
    ax.set_xlim(a, max(b - 1, a + 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if math.isinf(v):
            return "-inf" if v < 0 else "inf"
        return f"{v:.{digits}g}"
    return str(v)


def _table(rows: Sequence[Mapping[str, Any]], caption: str) -> str:
    if not rows:
        return ""
    cols = list(rows[0])
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(r.get(c)))}</td>" for c in cols) + "</tr>" for r in rows
    )
    return f"<table><caption>{html.escape(caption)}</caption><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 0 auto; max-width: 1200px; padding: 1em; color: #1b1f24; }
h1 { border-bottom: 2px solid #2b6cb0; } h2 { margin-top: 1.6em; border-bottom: 1px solid #ccd; }
table { border-collapse: collapse; margin: .8em 0; font-size: .85em; }
th, td { border: 1px solid #ccd; padding: .2em .5em; text-align: right; } th { background: #eef2f8; }
caption { text-align: left; font-weight: 600; padding-bottom: .2em; }
.cards { display: flex; flex-wrap: wrap; gap: .8em; }
.card { border: 1px solid #ccd; border-radius: 6px; padding: .5em; width: 250px; font-size: .8em; background: #f7f9fc; }
.card img { display: block; margin: .3em auto; image-rendering: pixelated; }
.fa { border-left: 4px solid #d33; } .missed { border-left: 4px solid #888; } .late { border-left: 4px solid #e90; }
"""


def write_review(
    ev: Evaluation,
    cfg: EvaluateConfig,
    path: Path,
    *,
    fixed: Mapping[str, FixedResult] | None = None,
    worst: int = 10,
    late_s: float = 2.0,
    gap_s: float = DEFAULT_GAP_S,
) -> Path:
    """Write the review page (see the module docstring); returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..video import read_frames

    rules = list(dict.fromkeys(r for r, _ in ev.results))
    if fixed:
        thresholds = {r: fixed[r].threshold for r in rules if r in fixed}
        basis = "fixed thresholds (--thresholds)"
    else:
        thresholds = {r: ev.results[(r, "continuous")].threshold for r in rules}
        basis = "continuous-view ZFA thresholds"
    items = review_items(ev, thresholds, margin=cfg.margin, worst=worst, late_s=late_s, gap_s=gap_s)
    by_seq: dict[str, list[ReviewItem]] = {}
    for it in items:
        by_seq.setdefault(it.sequence, []).append(it)
    parts = [
        f"<h1>skysentry review</h1><p>{len(items)} card(s) at the {html.escape(basis)}: per rule the "
        f"{worst} worst false alarms (largest off-target statistics, one per run), every missed target and "
        f"every target first declared more than {late_s:g} s after it appears. Crops: contrast-stretched, "
        f"×{UPSCALE} pixels; red cross = the rule's peak, green box = truth (dashed: grown by the "
        f"{cfg.margin:g} px margin). Strips: statistic over ±{STRIP} frames, threshold dashed red, the "
        "frame in blue, target frames shaded.</p>"
    ]
    gate = ev.noise_line()
    if gate is not None:
        parts.append(f"<p>{html.escape(gate)}</p>")
    zfa_rows = []
    for res in (*ev.results.values(), *ev.unions.values()):
        s = res.summary()
        s["zfa_threshold"] = s.get("thresholds") or s["zfa_threshold"]  # a fused alarm: its rules' thresholds
        zfa_rows.append({k: s[k] for k in ("rule", "view", "zfa_threshold", "detected",
                                           "sequences_with_target", "mean_range_m", "zfa_set_by")})  # fmt: skip
    parts.append(_table(zfa_rows, "Zero-false-alarm thresholds (chosen on this data set)"))
    if fixed:
        keys = ("rule", "threshold", "detected", "sequences_with_target", "latency_median_s",
                "latency_p90_s", "fa_events", "events_per_hour", "false_frames")  # fmt: skip
        parts.append(
            _table(
                [{k: sm.get("thresholds") or sm[k] if k == "threshold" else sm[k] for k in keys}
                 for sm in (r.summary() for r in fixed.values())],
                "At the fixed thresholds",
            )  # fmt: skip
        )
    counts = [{"rule": r, **{kind: sum(1 for i in items if i.rule == r and i.kind == kind)
                             for kind in ("false alarm", "missed", "late")}} for r in thresholds]  # fmt: skip
    parts.append(_table(counts, "Cards per rule"))
    fig, ax = plt.subplots(figsize=(3.0, 1.1))
    fig.subplots_adjust(left=0.16, right=0.98, top=0.95, bottom=0.2)
    try:
        for name in ev.truths:
            seq_items = by_seq.get(name)
            if not seq_items:
                continue
            truth = ev.truths[name]
            need = {it.frame for it in seq_items}
            frames: dict[int, np.ndarray] = {}
            info = ev.sequences.get(name)
            if info is not None:
                for k, fr in enumerate(read_frames(info.source)):
                    if k in need:
                        frames[k] = fr
                    if k >= max(need):
                        break
            parts.append(
                f'<h2 id="seq-{html.escape(name, quote=True)}">{html.escape(name)}</h2><div class="cards">'
            )
            order = {"missed": 0, "late": 1, "false alarm": 2}
            for it in sorted(seq_items, key=lambda i: (order[i.kind], i.rule, i.frame)):
                tr = ev.tracks[name][it.rule]
                crop = (
                    f'<img alt="crop {html.escape(name)} frame {it.frame}" src="{_crop(frames[it.frame], it, truth, cfg.margin)}">'
                    if it.frame in frames
                    else "<p>(frames not available)</p>"
                )
                strip = _strip((fig, ax), tr.stat, truth.present, it)
                cls = {"false alarm": "fa", "missed": "missed", "late": "late"}[it.kind]
                lat = f", latency {it.latency_s:.2f} s" if it.latency_s is not None else ""
                rel = "≥" if it.above else "<"
                parts.append(
                    f'<div class="card {cls}"><b>{html.escape(it.kind)}</b> · {html.escape(rule_label(it.rule))}<br>'
                    f"{html.escape(name)} frame {it.frame}{lat}<br>statistic {_fmt(it.statistic, 7)} {rel} "
                    f"threshold {_fmt(it.threshold, 7)}; peak (row {it.peak[0]}, col {it.peak[1]})"
                    f'{crop}<img alt="statistic around frame {it.frame}" src="{strip}"></div>'
                )
            parts.append("</div>")
    finally:
        plt.close(fig)
    from .. import __version__

    doc = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><link rel="icon" href="data:,">'
        f"<title>skysentry review</title><style>{_STYLE}</style></head><body>\n"
        + "\n".join(parts)
        + f"\n<footer><p>skysentry {html.escape(__version__)}</p></footer></body></html>\n"
    )
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(doc)
    return path
