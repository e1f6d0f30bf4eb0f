"""DAA safety metrics of a campaign: NMAC, loss of well clear, risk ratio, induced NMACs, alerts.

Every encounter of a campaign is flown twice from the same start: with the avoidance, and without it.
The run *without* avoidance is a second simulation, not closed-form geometry: at the C decision the
simulator forks a "shadow" copy of the own aircraft (6-DoF, autopilot, path, the same gusts) that keeps
following its path, so both separations include the same trim, gust response and path-following errors
(``crates/skysentry-core/src/sim/run.rs``; an encounter without a C decision has one trajectory and
equal separations). The closed-form CPA of the nominal straight lines is the ``cpa_true_m`` column.

Per encounter (columns added to every campaign's Parquet parts, :func:`encounter_flags`):

* ``nmac_avoid`` / ``nmac_no_avoid``: near mid-air collision, horizontal < 500 ft (152.4 m) **and**
  vertical < 100 ft (30.48 m) at the same time, with / without avoidance;
* ``lowc_avoid`` / ``lowc_no_avoid``: loss of well clear, the small-UAS well-clear cylinder of ASTM F3442
  (and PX4's DAA levels): horizontal < 2000 ft (609.6 m) and vertical < 250 ft (76.2 m);
* ``induced_nmac`` (NMAC with avoidance, none without), ``resolved_nmac`` (the opposite),
  ``induced_lowc``, ``sep_change_m`` = min separation with − without avoidance;
* ``alert``: the decision was C; ``late_alert``: C decided with a true time to collision below the
  paper's required decision time t_Cdec (4.3 s for a UAV intruder, R < 7 m; 5.6 s for a GA intruder —
  Section V, step 1; :data:`T_CDEC_UAV`, :data:`T_CDEC_GA`).

Per group of encounters (:func:`safety_metrics`): the proportions with Wilson 95 % score intervals
(:func:`wilson_interval`) and the **risk ratio** P(NMAC | avoidance) / P(NMAC | no avoidance) (ACAS X
practice; the LoWC ratio likewise) with the interval of :func:`paired_ratio_interval` — the two
proportions come from the *same* encounters (paired), so the interval uses the paired delta-method
variance of log RR.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .._io import atomic_open, atomic_path, csv_ready
from ..errors import InvalidValueError

__all__ = [
    "FT",
    "LOWC_H_M",
    "LOWC_V_M",
    "NMAC_H_M",
    "NMAC_V_M",
    "SAFETY_COLUMNS",
    "T_CDEC_GA",
    "T_CDEC_UAV",
    "encounter_flags",
    "paired_ratio_interval",
    "plot_separation",
    "safety_by_cell",
    "safety_markdown",
    "safety_metrics",
    "t_cdec_for",
    "wilson_interval",
    "write_safety",
]

FT = 0.3048
NMAC_H_M = 500.0 * FT
NMAC_V_M = 100.0 * FT
LOWC_H_M = 2000.0 * FT
LOWC_V_M = 250.0 * FT
#: The paper's required decision times [s] (Section V, step 1: t_Cdec of the UAV and GA design intruders).
T_CDEC_UAV = 4.3
T_CDEC_GA = 5.6
#: Below this size an intruder is a UAV (Section III).
UAV_SIZE_LIMIT_M = 7.0
Z95 = 1.959963984540054

#: Per-encounter safety columns added to the campaign rows (name, Arrow type name).
SAFETY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("induced_nmac", "bool"),
    ("resolved_nmac", "bool"),
    ("induced_lowc", "bool"),
    ("sep_change_m", "f64"),
    ("alert", "bool"),
    ("late_alert", "bool"),
)


def t_cdec_for(r_m: float) -> float:
    """The required decision time t_Cdec [s] for an intruder of size ``r_m`` (UAV below 7 m, else GA)."""
    return T_CDEC_UAV if r_m < UAV_SIZE_LIMIT_M else T_CDEC_GA


def wilson_interval(k: int, n: int, *, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (95 % by default); ``(nan, nan)`` for ``n = 0``.

    ``(p + z²/2n ± z √(p(1−p)/n + z²/4n²)) / (1 + z²/n)`` (Wilson 1927). Unlike the Wald interval it
    stays inside [0, 1] and is not degenerate at 0 or n events (0 of 35 gives [0, 9.9 %]).
    """
    if not (isinstance(k, int) and isinstance(n, int)) or n < 0 or not 0 <= k <= n:
        raise InvalidValueError(f"k, n: need integers 0 <= k <= n, got k={k!r}, n={n!r}")
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    z2 = z * z
    den = 1.0 + z2 / n
    mid = (p + z2 / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, mid - half)
    hi = 1.0 if k == n else min(1.0, mid + half)
    return (lo, hi)


def paired_ratio_interval(both: int, only_a: int, only_b: int, *, z: float = Z95) -> tuple[float, float, float]:
    """Ratio of two *paired* proportions P(A) / P(B) with a 95 % interval: ``(ratio, low, high)``.

    Each encounter is a pair (event with avoidance A, event without B): ``both`` pairs have both,
    ``only_a`` only A (induced), ``only_b`` only B (resolved). ratio = (both + only_a) / (both + only_b).
    The interval is Wald on the log scale with the delta-method variance of the log ratio of two
    dependent multinomial margins, Var(ln RR) = (only_a + only_b) / ((both + only_a)(both + only_b))
    (the pairs' concordant "neither" count drops out). When a margin or the discordant count is zero,
    0.5 is added to each of the three counts first (Haldane–Anscombe correction) so an interval exists:
    a ratio of 0 then gets a finite upper bound (and the lower bound 0). No event without avoidance (B never happens): ratio
    undefined, ``(nan, nan, nan)``.
    """
    for name, v in (("both", both), ("only_a", only_a), ("only_b", only_b)):
        if not isinstance(v, int) or v < 0:
            raise InvalidValueError(f"{name}: must be a non-negative integer, got {v!r}")
    if both + only_b == 0:
        return (math.nan, math.nan, math.nan)
    ratio = (both + only_a) / (both + only_b)
    a, b, c = float(both), float(only_a), float(only_b)
    if a + b == 0 or b + c == 0:
        a, b, c = a + 0.5, b + 0.5, c + 0.5
    rr = (a + b) / (a + c)
    se = math.sqrt((b + c) / ((a + b) * (a + c)))
    lo = 0.0 if both + only_a == 0 else rr * math.exp(-z * se)
    return (ratio, lo, rr * math.exp(z * se))


def _b(v: Any) -> bool:
    return bool(v) if v is not None else False


def encounter_flags(row: Mapping[str, Any]) -> dict[str, Any]:
    """The derived per-encounter safety columns of one campaign row (see the module docstring).

    Needs ``nmac_avoid``, ``nmac_no_avoid``, ``min_sep_avoid_m``, ``min_sep_no_avoid_m``, ``decision``,
    ``R_m``; uses ``lowc_*`` and ``t_tc_true_at_decision`` where present. A failed row gets ``None``s.
    """
    if row.get("status", "ok") != "ok":
        return {n: None for n, _ in SAFETY_COLUMNS}
    na, nn = _b(row.get("nmac_avoid")), _b(row.get("nmac_no_avoid"))
    la, ln = _b(row.get("lowc_avoid")), _b(row.get("lowc_no_avoid"))
    sa, sn = row.get("min_sep_avoid_m"), row.get("min_sep_no_avoid_m")
    alert = row.get("decision") == "C"
    ttc = row.get("t_tc_true_at_decision")
    late = bool(alert and ttc is not None and ttc < t_cdec_for(float(row["R_m"])))
    return {
        "induced_nmac": na and not nn,
        "resolved_nmac": nn and not na,
        "induced_lowc": (la and not ln) if row.get("lowc_avoid") is not None else None,
        "sep_change_m": (sa - sn) if sa is not None and sn is not None else None,
        "alert": alert,
        "late_alert": late,
    }


def safety_metrics(rows: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Safety metrics of a group of encounters (failed rows are counted and left out).

    Returns counts, proportions with Wilson 95 % intervals (``*_ci`` as ``(low, high)``), the risk ratio
    and the LoWC ratio with paired intervals, induced NMACs, alert rate, late alerts, the number of
    avoidances that reduced the separation, and the smallest separation with avoidance.
    """
    rows = list(rows)
    ok = [r for r in rows if r.get("status", "ok") == "ok"]
    n = len(ok)
    fl = [{**encounter_flags(r)} for r in ok]
    na = [_b(r.get("nmac_avoid")) for r in ok]
    nn = [_b(r.get("nmac_no_avoid")) for r in ok]
    both = sum(a and b for a, b in zip(na, nn, strict=True))
    induced = sum(a and not b for a, b in zip(na, nn, strict=True))
    resolved = sum(b and not a for a, b in zip(na, nn, strict=True))
    has_lowc = all("lowc_avoid" in r and r.get("lowc_avoid") is not None for r in ok)
    la = [_b(r.get("lowc_avoid")) for r in ok]
    ln = [_b(r.get("lowc_no_avoid")) for r in ok]
    l_both = sum(a and b for a, b in zip(la, ln, strict=True))
    l_ind = sum(a and not b for a, b in zip(la, ln, strict=True))
    l_res = sum(b and not a for a, b in zip(la, ln, strict=True))
    alerts = sum(f["alert"] for f in fl)
    late = sum(f["late_alert"] for f in fl)
    avoided = [r for r in ok if _b(r.get("avoidance_started"))]
    reduced = sum(
        1
        for r in avoided
        if r.get("min_sep_avoid_m") is not None and r["min_sep_avoid_m"] < r["min_sep_no_avoid_m"] - 1e-9
    )
    seps = [r["min_sep_avoid_m"] for r in ok if r.get("min_sep_avoid_m") is not None]
    rr, rr_lo, rr_hi = paired_ratio_interval(both, induced, resolved)
    out: dict[str, Any] = {
        "n": n,
        "failed": len(rows) - n,
        "nmac_avoid": both + induced,
        "nmac_no_avoid": both + resolved,
        "p_nmac_avoid": (both + induced) / n if n else math.nan,
        "p_nmac_avoid_ci": wilson_interval(both + induced, n),
        "p_nmac_no_avoid": (both + resolved) / n if n else math.nan,
        "p_nmac_no_avoid_ci": wilson_interval(both + resolved, n),
        "risk_ratio": rr,
        "risk_ratio_ci": (rr_lo, rr_hi),
        "induced_nmac": induced,
        "induced_nmac_rate": induced / n if n else math.nan,
        "induced_nmac_rate_ci": wilson_interval(induced, n),
        "resolved_nmac": resolved,
        "alerts": alerts,
        "alert_rate": alerts / n if n else math.nan,
        "alert_rate_ci": wilson_interval(alerts, n),
        "late_alerts": late,
        "avoidances": len(avoided),
        "sep_reduced": reduced,
        "min_sep_avoid_m": min(seps) if seps else math.nan,
    }
    if has_lowc:
        lr, lr_lo, lr_hi = paired_ratio_interval(l_both, l_ind, l_res)
        out.update(
            lowc_avoid=l_both + l_ind,
            lowc_no_avoid=l_both + l_res,
            lowc_ratio=lr,
            lowc_ratio_ci=(lr_lo, lr_hi),
            induced_lowc=l_ind,
        )
    else:
        out.update(lowc_avoid=None, lowc_no_avoid=None, lowc_ratio=math.nan, lowc_ratio_ci=(math.nan, math.nan),
                   induced_lowc=None)  # fmt: skip
    return out


def safety_by_cell(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """:func:`safety_metrics` per Table I cell (R, V_i, CPA), flattened (intervals as ``_lo``/``_hi``)."""
    cells: dict[tuple[float, float, float], list[Mapping[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["R_m"], r["V_i_mps"], r["cpa"]), []).append(r)
    return [{"R_m": k[0], "V_i_mps": k[1], "cpa": k[2], **_flat(safety_metrics(v))} for k, v in sorted(cells.items())]


def _flat(m: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in m.items():
        if isinstance(v, tuple):
            out[f"{k[:-3]}_lo"], out[f"{k[:-3]}_hi"] = v
        else:
            out[k] = v
    return out


def _pct_ci(p: float, ci: tuple[float, float]) -> str:
    if not math.isfinite(p):
        return "—"
    return f"{100 * p:.1f} % [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def _ratio(v: float, ci: tuple[float, float]) -> str:
    if not math.isfinite(v):
        return "—"
    return f"{v:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def safety_markdown(rows: Sequence[Mapping[str, Any]], *, cpa_max: float = 20.0) -> str:
    """Markdown safety tables: per (R, V_i) over CPA ≤ ``cpa_max``, then overall (CPA ≤ ``cpa_max`` and all)."""
    rows = list(rows)
    groups: dict[tuple[float, float], list[Mapping[str, Any]]] = {}
    for r in rows:
        if r["cpa"] <= cpa_max:
            groups.setdefault((r["R_m"], r["V_i_mps"]), []).append(r)
    head = (
        "| group | n | NMAC with / without | risk ratio [95 %] | induced NMAC | LoWC with / without "
        "| LoWC ratio [95 %] | alert rate [95 %] | late alerts | avoidances reducing sep. | min sep. with [m] |"
    )
    lines = [
        "### Safety (NMAC 500 ft / 100 ft, LoWC 2000 ft / 250 ft; no-avoidance = shadow simulation)",
        "",
        head,
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def line(name: str, m: Mapping[str, Any]) -> str:
        lw = "—" if m["lowc_avoid"] is None else f"{m['lowc_avoid']} / {m['lowc_no_avoid']}"
        return (
            f"| {name} | {m['n']}" + (f" ({m['failed']} failed)" if m["failed"] else "")
            + f" | {m['nmac_avoid']} / {m['nmac_no_avoid']} | {_ratio(m['risk_ratio'], m['risk_ratio_ci'])} "
            f"| {m['induced_nmac']} | {lw} | {_ratio(m['lowc_ratio'], m['lowc_ratio_ci'])} "
            f"| {_pct_ci(m['alert_rate'], m['alert_rate_ci'])} | {m['late_alerts']} "
            f"| {m['sep_reduced']} of {m['avoidances']} | {m['min_sep_avoid_m']:.0f} |"
        )

    for (rr, vi), g in sorted(groups.items()):
        lines.append(line(f"R {rr:g} m, V_i {vi:g} m/s, CPA ≤ {cpa_max:g}", safety_metrics(g)))
    lines.append(line(f"**all, CPA ≤ {cpa_max:g}**", safety_metrics(r for r in rows if r["cpa"] <= cpa_max)))
    lines.append(line("**all encounters**", safety_metrics(rows)))
    return "\n".join(lines) + "\n"


def plot_separation(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], *, title: str = "") -> None:
    """Scatter of the minimum separation with avoidance against without (log axes, one point per encounter,
    coloured by outcome), with the y = x line and the NMAC / well-clear radii; written atomically as PNG.
    Separations below 0.1 m (exact collision courses without avoidance) are drawn at 0.1 m."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ok = [r for r in rows if r.get("status", "ok") == "ok" and r.get("min_sep_avoid_m") is not None]
    x = np.array([max(r["min_sep_no_avoid_m"], 0.1) for r in ok], float)
    y = np.array([max(r["min_sep_avoid_m"], 0.1) for r in ok], float)
    fl = [encounter_flags(r) for r in ok]
    cat = np.array(
        [
            "induced NMAC" if f["induced_nmac"] else
            "resolved NMAC" if f["resolved_nmac"] else
            "avoided, separation reduced" if _b(r.get("avoidance_started")) and (f["sep_change_m"] or 0) < 0 else
            "avoided, separation kept or increased" if _b(r.get("avoidance_started")) else
            "no avoidance"
            for r, f in zip(ok, fl, strict=True)
        ]
    )  # fmt: skip
    fig, ax = plt.subplots(figsize=(7, 6))
    colors = {
        "no avoidance": "0.7",
        "avoided, separation kept or increased": "tab:blue",
        "avoided, separation reduced": "tab:orange",
        "resolved NMAC": "tab:green",
        "induced NMAC": "tab:red",
    }
    for c, col in colors.items():
        m = cat == c
        if m.any():
            ax.scatter(x[m], y[m], s=8 if c == "no avoidance" else 12, c=col, label=f"{c} ({int(m.sum())})")
    lim = (min(1.0, float(np.min(x)) if x.size else 1.0, float(np.min(y)) if y.size else 1.0), 1e4)
    ax.plot(lim, lim, "k-", lw=0.8, label="y = x")
    for v, ls, lab in ((NMAC_H_M, "--", "NMAC 500 ft"), (LOWC_H_M, ":", "well clear 2000 ft")):
        ax.axhline(v, color="k", ls=ls, lw=0.8, label=lab)
        ax.axvline(v, color="k", ls=ls, lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(*lim)
    ax.set_ylim(*lim)
    ax.set_xlabel("minimum separation without avoidance [m]")
    ax.set_ylabel("minimum separation with avoidance [m]")
    ax.set_title(title or "separation with vs without avoidance")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


def write_safety(out: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]], *, title: str = "") -> str:
    """Write ``safety.csv`` (per cell), ``safety.png`` (separation with vs without) into ``out``; return the
    Markdown of :func:`safety_markdown` (the campaign appends it to ``summary.md``)."""
    out = Path(out)
    cells = safety_by_cell(rows)
    keys = list(cells[0]) if cells else []
    with atomic_open(out / "safety.csv", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(csv_ready(c) for c in cells)  # (an undefined ratio, 0 / 0: an empty cell)
    plot_separation(rows, out / "safety.png", title=title)
    return safety_markdown(rows)
