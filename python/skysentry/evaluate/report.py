"""Tables (CSV + Markdown) and Fig. 5 / Fig. 6-like plots of an evaluation."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_open, atomic_path, csv_ready
from .fusion import UNIONS, union_label, with_unions
from .rules import rule_label

if TYPE_CHECKING:
    from ..detect.thresholds_file import ThresholdsFile
    from .fixed import FixedResult
    from .runner import EvaluateConfig, Evaluation
    from .zfa import ZfaResult

__all__ = [
    "PAIRS",
    "fixed_markdown",
    "fixed_scores",
    "gain_line",
    "paired_difference",
    "paired_lines",
    "save_config",
    "summary_markdown",
    "write_report",
]

PAPER = {"greedy1": (2295.0, 22.0), "greedy2": (2445.0, 61.0), "isd": (2227.0, 52.0)}


def _label(rule: str) -> str:
    return rule_label(rule)


def _f(v: Any, digits: int = 1) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if math.isinf(v):
            return "-inf" if v < 0 else "inf"
        return f"{v:.{digits}f}"
    return str(v)


def _thr(v: float) -> str:
    return "-inf" if math.isinf(v) else f"{v:.6g}"


def gain_line(ev: Evaluation, view: str = "paper") -> str | None:
    """'Greedy 2 vs ISD' mean-range gain in ``view`` (None when not computable)."""
    g2, isd = ev.results.get(("greedy2", view)), ev.results.get(("isd", view))
    if g2 is None or isd is None or not (math.isfinite(g2.mean_range_m) and math.isfinite(isd.mean_range_m)):
        return None
    d = g2.mean_range_m - isd.mean_range_m
    return f"Greedy 2 vs ISD ({view} view): {d:+.0f} m ({100 * d / isd.mean_range_m:+.1f} %); seed 000: +218 m (+9.8 %)"


#: Rule pairs compared sequence by sequence under each summary table (first minus second).
PAIRS = (("greedy2", "greedy1"), ("greedy2", "isd"), ("greedy1", "isd"), ("greedy1", "baseline"))


def paired_difference(ev: Evaluation, a: str, b: str, view: str = "paper") -> dict[str, float] | None:
    """Range of rule ``a`` minus rule ``b`` on the sequences both detect with a known range.

    Returns ``n``, ``mean_m``, ``se_m`` (std ddof = 1 / √n; NaN below two) and ``n_earlier`` (sequences
    where ``a`` declared at a longer range), or None when either rule is missing or no sequence pairs up.
    A paired difference removes the case-to-case spread of ranges that dominates the standard errors of
    the two means.
    """
    ra, rb = ev.results.get((a, view)), ev.results.get((b, view))
    if ra is None or rb is None:
        return None
    rng_b = {s.sequence: s.range_m for s in rb.sequences if s.detected and s.range_m is not None}
    d = np.array(
        [
            s.range_m - rng_b[s.sequence]
            for s in ra.sequences
            if s.detected and s.range_m is not None and s.sequence in rng_b
        ]
    )
    if not d.size:
        return None
    return {
        "n": float(d.size),
        "mean_m": float(d.mean()),
        "se_m": float(d.std(ddof=1) / math.sqrt(d.size)) if d.size >= 2 else math.nan,
        "n_earlier": float((d > 0).sum()),
    }


def paired_lines(ev: Evaluation, view: str = "paper") -> list[str]:
    """One line per pair of :data:`PAIRS` that can be compared."""
    out = []
    for a, b in PAIRS:
        p = paired_difference(ev, a, b, view)
        if p is None:
            continue
        out.append(
            f"{_label(a)} − {_label(b)} on the {int(p['n'])} sequence(s) both detect: "
            f"{p['mean_m']:+.0f} ± {_f(p['se_m'], 0)} m, earlier in {int(p['n_earlier'])}/{int(p['n'])}"
        )
    return out


def summary_markdown(ev: Evaluation) -> str:
    lines = []
    for view in ("paper", "continuous"):
        title = (
            "first declaration per sequence (seed 000's view)"
            if view == "paper"
            else "every frame counts (continuous operation)"
        )
        lines += [
            f"### {view} view: {title}",
            "",
            "| rule | ZFA threshold | detected | rate | mean range ± SE (m) | mean latency (s) | peak on target | threshold set by |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for (rule, v), r in (*ev.results.items(), *ev.unions.items()):
            if v != view:
                continue
            s = r.summary()
            rng = (
                f"{_f(s['mean_range_m'], 0)} ± {_f(s['se_range_m'], 0)} (n={s['n_ranges']})"
                if s["n_ranges"]
                else "–"
            )
            fused = rule in UNIONS  # its thresholds are its rules' own (set by the rows above)
            lines.append(
                f"| {_label_any(rule)} | {s['thresholds'] if fused else _thr(r.threshold)} | {r.n_detected}/{r.n_targets} | {_f(100 * r.detection_rate, 0)} % | {rng} | {_f(s['mean_latency_s'], 2)} | "
                + ("– | each rule's own |" if fused else f"{_f(100 * r.on_target, 0)} % | {s['zfa_set_by'] or '–'} |")
            )
        g = gain_line(ev, view)
        if g:
            lines += ["", g]
        pl = paired_lines(ev, view)
        if pl:
            lines += [""] + [f"- {x}" for x in pl]
        lines.append("")
    if ev.errors:
        lines += ["### sequences not scored", ""] + [f"- `{k}`: {v}" for k, v in ev.errors.items()] + [""]
    return "\n".join(lines)


def _view_results(ev: Evaluation, view: str) -> dict[str, ZfaResult]:
    """The rules' and the fused alarms' results of ``view``, by name."""
    return {r: res for (r, v), res in (*ev.results.items(), *ev.unions.items()) if v == view}


def _label_any(name: str) -> str:
    return union_label(name) if name in UNIONS else _label(name)


def _per_sequence_markdown(ev: Evaluation, view: str) -> str:
    results = _view_results(ev, view)
    rules = list(results)
    head = "| sequence | " + " | ".join(f"{_label_any(r)} frame / range (m)" for r in rules) + " |"
    lines = [f"### {view} view", "", head, "|---" * (len(rules) + 1) + "|"]
    for name in ev.truths:
        cells = []
        for r in rules:
            s = next(x for x in results[r].sequences if x.sequence == name)
            if not s.has_target:
                cells.append("no target" + ("" if not s.detected else " (?)"))
            elif s.detected:
                cells.append(f"{s.frame} / {_f(s.range_m, 0)}")
            else:
                cells.append("missed")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, rows: list[dict[str, object]]) -> None:
    with atomic_open(path, "w", newline="") as fh:
        if not rows:
            return
        # the union of the rows' keys, first seen first (a fused alarm's row adds its rules' thresholds)
        wr = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in rows for k in r)), restval="")
        wr.writeheader()
        wr.writerows(csv_ready(r) for r in rows)  # (NaN: an empty cell)


def fig5(ev: Evaluation, sequence: str, path: Path) -> None:
    """Statistics against frame for one sequence, ZFA thresholds drawn (like seed 000's Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rules = list(dict.fromkeys(r for r, _ in ev.results))
    fig, axes = plt.subplots(len(rules), 1, figsize=(8, 1.9 * len(rules) + 0.6), sharex=True, squeeze=False)
    truth = ev.truths[sequence]
    k = np.arange(truth.n_frames)
    for ax, rule in zip(axes[:, 0], rules, strict=True):
        tr = ev.tracks[sequence][rule]
        ax.plot(k, tr.stat, lw=1, color="k")
        for view, ls in (("paper", "-"), ("continuous", "--")):
            res = ev.results[(rule, view)]
            if math.isfinite(res.threshold):
                ax.axhline(res.threshold, color="tab:red", ls=ls, lw=1, label=f"ZFA h ({view})")
            s = next(x for x in res.sequences if x.sequence == sequence)
            if s.detected and s.frame is not None:
                ax.plot(
                    [s.frame],
                    [tr.stat[s.frame]],
                    "o",
                    color="tab:red" if view == "paper" else "tab:orange",
                    ms=4,
                )
        if truth.present.any():
            ax.fill_between(
                k,
                0,
                1,
                where=truth.present,
                transform=ax.get_xaxis_transform(),
                color="tab:blue",
                alpha=0.12,
                lw=0,
            )
        th = [abs(ev.results[(rule, v)].threshold) for v in ("paper", "continuous")]
        th = [t for t in th if math.isfinite(t) and t > 0]
        finite = tr.stat[np.isfinite(tr.stat)]
        if th and finite.size and min(th) < 1e-3 * float(np.abs(finite).max()):
            # a threshold far below the statistic's range (Greedy 2's ZFA threshold can be ~1e-6):
            # symmetric log axis, linear within ± the threshold, so the threshold stays visible
            # (floored at 1e-9 of the range: a threshold of one ulp above 0 would overflow the transform)
            ax.set_yscale("symlog", linthresh=max(min(th), 1e-9 * float(np.abs(finite).max())))
        ax.set_ylabel(_label(rule) + (" (−log10)" if rule == "isd" else ""), fontsize=8)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="upper left")
    axes[-1, 0].set_xlabel("frame k (blue: target present)")
    fig.suptitle(f"Test statistics, {sequence}", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def fig6(ev: Evaluation, path: Path, view: str = "paper") -> None:
    """Per-sequence ZFA detection ranges of every rule (like seed 000's Fig. 6); frames if no range."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = _view_results(ev, view)
    rules = list(results)
    names = [n for n, t in ev.truths.items() if t.has_target]
    use_range = any(s.range_m is not None for r in rules for s in results[r].sequences)
    fig, ax = plt.subplots(figsize=(max(6, 0.45 * len(names) + 2), 4))
    x = np.arange(len(names))
    for i, rule in enumerate(rules):
        res = results[rule]
        byname = {s.sequence: s for s in res.sequences}
        vals = [
            (byname[n].range_m if use_range else byname[n].frame) if byname[n].detected else np.nan
            for n in names
        ]
        vals_f = np.array([np.nan if v is None else v for v in vals], dtype=float)
        off = (i - (len(rules) - 1) / 2) * 0.15
        line = ax.plot(x + off, vals_f, "o", ms=5, label=_label_any(rule))[0]
        if use_range and math.isfinite(res.mean_range_m):
            ax.axhline(res.mean_range_m, color=line.get_color(), lw=0.8, ls=":")
        missed = np.isnan(vals_f)
        if missed.any():
            ax.plot(x[missed] + off, np.zeros(missed.sum()), "x", color=line.get_color(), ms=5)
    ax.set_xticks(x, names, rotation=60, fontsize=7)
    ax.set_ylabel("detection range (m)" if use_range else "detection frame")
    ax.set_title(f"ZFA detections per sequence ({view} view; x at 0 = missed; dotted = mean)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _figure_sequence(ev: Evaluation) -> str:
    """Default Fig. 5 sequence: the target sequence detected (paper view) by the most rules, first on ties."""
    names = [n for n, t in ev.truths.items() if t.has_target] or list(ev.truths)
    count = {
        n: sum(
            s.detected
            for (_, v), res in ev.results.items()
            if v == "paper"
            for s in res.sequences
            if s.sequence == n
        )
        for n in names
    }
    return max(names, key=lambda n: (count[n], -names.index(n)))


def fixed_markdown(fixed: Mapping[str, FixedResult], source: str) -> str:
    """Summary table of the scores at fixed thresholds."""
    lines = [
        f"### at fixed thresholds ({source})",
        "",
        "| rule | threshold | detected | rate | latency median / p90 (s) | range mean ± SE (m) | FA events | events / h | false frames |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for rule, r in fixed.items():
        s = r.summary()
        rng = (
            f"{_f(s['mean_range_m'], 0)} ± {_f(s['se_range_m'], 0)} (n={s['n_ranges']})"
            if s["n_ranges"]
            else "–"
        )
        lines.append(
            f"| {_label_any(rule)} | {s.get('thresholds') or _thr(r.threshold)} | {r.n_detected}/{r.n_targets} | {_f(100 * r.detection_rate, 0)} % "
            f"| {_f(s['latency_median_s'], 2)} / {_f(s['latency_p90_s'], 2)} | {rng} | {r.fa_events} "
            f"| {_f(r.events_per_hour, 2)} | {r.false_frames} |"
        )
    hours = next(iter(fixed.values())).hours if fixed else 0.0
    lines += [
        "",
        f"{hours:.4f} h of video; events: runs of off-target declarations, gaps ≤ {next(iter(fixed.values())).gap_s:g} s merged."
        if fixed
        else "",
        "",
    ]
    return "\n".join(lines)


def _shipped_marks(ev: Evaluation, cfg: EvaluateConfig) -> dict[str, tuple[float, float, str]] | None:
    """Curve marks of the shipped thresholds (package data) when they fit this configuration."""
    from ..detect import DetectorConfig
    from ..detect.thresholds_file import load_shipped_thresholds
    from ..errors import InputError
    from .fixed import score_thresholds

    try:
        shipped = load_shipped_thresholds()
    except InputError:
        return None
    if shipped is None or shipped.differences(DetectorConfig(**cfg.detector), evaluate=cfg.to_dict()):
        return None
    rules = [r for r in dict.fromkeys(r for r, _ in ev.results) if r in shipped.thresholds]
    sf = score_thresholds(
        ev.tracks,
        ev.truths,
        ev.fps,
        {r: shipped.thresholds[r] for r in rules},
        margin=cfg.margin,
        gap_s=cfg.gap_s,
    )
    return {
        r: (f.events_per_hour, f.detection_rate, f"shipped h = {_thr(f.threshold)}") for r, f in sf.items()
    }


def fixed_scores(
    ev: Evaluation, thresholds: Mapping[str, float], *, margin: float, gap_s: float
) -> dict[str, FixedResult]:
    """Every rule of ``thresholds`` at its fixed threshold, then every fused alarm
    (:mod:`skysentry.evaluate.fusion`) whose rules are all among them, at theirs."""
    from .fixed import score_thresholds

    fixed = score_thresholds(ev.tracks, ev.truths, ev.fps, thresholds, margin=margin, gap_s=gap_s)
    return with_unions(fixed, ev.tracks, ev.truths, ev.fps, thresholds, margin=margin, gap_s=gap_s)


def write_report(
    ev: Evaluation, cfg: EvaluateConfig, out: Path, *, thresholds: ThresholdsFile | None = None
) -> None:
    """Write ``summary.csv/.md``, ``per_sequence.csv/.md``, ``config.json``, ``fig5_SEQ.png``, ``fig6.png``,
    the operating curves ``curve.csv/.png``, ``review.html``, ``aot_edr.json`` (AOT-like encounter
    detection rate per rule, :mod:`skysentry.evaluate.aot`) and, with ``thresholds``,
    ``fixed_summary.csv``, ``fixed_per_sequence.csv`` (scores at those thresholds)."""
    from .curve import operating_curve, plot_curves, write_curves
    from .review import write_review

    fixed: dict[str, FixedResult] | None = None
    if thresholds is not None:
        rules = list(dict.fromkeys(r for r, _ in ev.results))
        fixed = fixed_scores(ev, {r: thresholds.thresholds[r] for r in rules}, margin=cfg.margin, gap_s=cfg.gap_s)
    out.mkdir(parents=True, exist_ok=True)
    _write_csv(out / "summary.csv", ev.summary_rows())
    _write_csv(out / "per_sequence.csv", ev.sequence_rows())
    md = [
        "# skysentry evaluation",
        "",
        f"margin {cfg.margin} px; masks: " + ", ".join(f"{k}={v}" for k, v in ev.masks.items()),
        "",
    ]
    gate = ev.noise_line()
    if gate is not None:
        md += [gate, ""]
    md.append(summary_markdown(ev))
    if fixed is not None and thresholds is not None:
        md.append(fixed_markdown(fixed, str(thresholds.path)))
        _write_csv(out / "fixed_summary.csv", [r.summary() for r in fixed.values()])
        _write_csv(out / "fixed_per_sequence.csv", [s.to_dict() for r in fixed.values() for s in r.sequences])
    with atomic_open(out / "summary.md") as fh:
        fh.write("\n".join(md))
    with atomic_open(out / "per_sequence.md") as fh:
        fh.write("# First correct declaration per sequence at the ZFA thresholds\n\n")
        for view in ("paper", "continuous"):
            fh.write(_per_sequence_markdown(ev, view) + "\n")
    extra: dict[str, Any] = {"sequences": list(ev.truths), "errors": ev.errors, "masks": ev.masks}
    if ev.noise:
        extra["noise"] = ev.noise
    if thresholds is not None:
        extra["thresholds_file"] = str(thresholds.path)
        extra["thresholds"] = {r: f.threshold for r, f in (fixed or {}).items() if r not in UNIONS}
    save_config(out / "config.json", cfg, extra)
    seq = cfg.figure_sequence or _figure_sequence(ev)
    if seq in ev.truths:
        fig5(ev, seq, out / f"fig5_{seq}.png")
    fig6(ev, out / "fig6.png")
    curves = {
        r: operating_curve(
            r, {n: t[r] for n, t in ev.tracks.items()}, ev.truths, ev.fps, margin=cfg.margin, gap_s=cfg.gap_s
        )
        for r in dict.fromkeys(r for r, _ in ev.results)
    }
    write_curves(out / "curve.csv", curves)
    marks = (
        {
            r: (f.events_per_hour, f.detection_rate, f"fixed h = {_thr(f.threshold)}")
            for r, f in fixed.items()
            if r not in UNIONS  # (no curve of its own: its thresholds are its rules')
        }
        if fixed
        else _shipped_marks(ev, cfg)
    )
    plot_curves(out / "curve.png", curves, marks=marks, title="Detection rate vs false-alarm events per hour")
    write_review(
        ev, cfg, out / "review.html", fixed=fixed, worst=cfg.review_worst, late_s=cfg.late_s, gap_s=cfg.gap_s
    )
    from .aot import evaluation_edr  # AOT-like encounter detection rate (issue 14)

    with atomic_open(out / "aot_edr.json") as fh:
        json.dump(evaluation_edr(ev, view="continuous"), fh, indent=2)
    if ev.errors:
        with atomic_open(out / "errors.txt") as fh:
            fh.write("\n".join(f"{k}: {v}" for k, v in ev.errors.items()) + "\n")


def save_config(path: Path, cfg: EvaluateConfig, extra: dict[str, Any]) -> None:
    """Write ``config.json``: the evaluation options and ``extra`` (sequences, errors, masks, ...)."""
    with atomic_open(path) as fh:
        json.dump({"evaluate": cfg.to_dict(), **extra}, fh, indent=2, default=str)
        fh.write("\n")
