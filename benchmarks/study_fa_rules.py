"""Study (not a test): replay alternative C/NC rules on the recorded image-parameter timelines of the
Table I grid, to measure what each candidate cause of the false alarms at CPA = 120 contributes.

Run: ``python benchmarks/study_fa_rules.py [--variant paper|size-compensated] [--out study.json]`` (≈ 2 min on
one core). For every grid point with CPA ∈ {0, 10, 20, 120} (the variant's camera, seed 0, avoidance off so the
timeline runs to the end)
the simulator's per-sample rates, sizes and limits are recorded once; each rule then re-decides from the
same timeline (first C or NC, as the paper latches). Printed per rule: missed C at CPA ≤ 10, missed C at
CPA 20, late alerts (C with true t_TC < t_Cdec) and the worst Table I cell's percent C at CPA 120.

Rules: ``paper`` (either size rate > S_LIM, both position rates within ±x_LIM); ``size x only``,
``size y only``, ``size both``, ``size geometric mean`` (the rate of √(S_x S_y)), ``size rule x 1.5``
(S_LIM scaled 1.5); ``perspective`` (the size rates corrected for perspective, as
``DecisionConfig(size_rates='perspective')``: Ṡ + S c, c = d/dt of the log of the pixel-to-angle factor at the
fitted centroid); ``min`` (the smaller of the image and the perspective-corrected rate per axis, as
``size_rates='min'``); ``CPA gate c, t`` (C also needs max |CPA estimate| ≤ c unless t̂_TC ≤ t s);
``persist K`` (C only after K consecutive C samples); ``aspect k`` (the size rate less the largest growth
an aspect change could give, k · S · ω, with ω = |(ẋ, ẏ)| / f the line of sight's inertial rotation rate:
a body flying straight turns its aspect at the rate its line of sight turns, and a collision course has
ω ≈ 0) and ``aspect+ttc k T`` (the same, or the paper's rule once t̂_TC = S / Ṡ ≤ T s).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

import numpy as np

from skysentry.sim.campaign import CampaignConfig, build_grid
from skysentry.sim.core import EncounterConfig, simulate_encounter
from skysentry.sim.safety import t_cdec_for


def record(cpas: tuple[float, ...] = (0.0, 10.0, 20.0, 120.0), variant: str = "paper") -> list[dict[str, Any]]:
    """The per-sample timelines of the grid points at ``cpas``."""
    out = []
    for p in build_grid(CampaignConfig(variant=variant)):
        if p["cpa"] not in cpas:
            continue
        cfg = EncounterConfig.from_dict(json.loads(p["config_json"]))
        cfg = dataclasses.replace(
            cfg, record=True, avoidance=dataclasses.replace(cfg.avoidance, enabled=False)
        )
        r = simulate_encounter(cfg)
        s = r.data["samples"]
        f = {k: np.array(s[k], dtype=float) for k in ("t", "x", "y", "sx", "sy", "s_lim", "x_lim")}
        f["rates"] = np.array(s["rates"], dtype=float)
        f["f"] = float(cfg.camera.focal_px)
        out.append({"R": p["R_m"], "V": p["V_i_mps"], "cpa": p["cpa"], "t_c": r.t_c, **f})
    return out


def decide(d: dict[str, Any], rule: tuple[Any, ...]) -> tuple[str, float | None]:
    """First decision of timeline ``d`` under ``rule``: ("C" | "NC" | "U", true t_TC at a C)."""
    dx, dy, dsx, dsy = d["rates"].T
    sl, xl = d["s_lim"], d["x_lim"]
    with np.errstate(all="ignore"):
        ok = np.isfinite(dx)
        pos_out = (np.abs(dx) > xl) | (np.abs(dy) > xl)
        kind = rule[0]
        if kind == "size x only":
            hit = dsx > sl
        elif kind == "size y only":
            hit = dsy > sl
        elif kind == "size both":
            hit = (dsx > sl) & (dsy > sl)
        elif kind == "size geometric mean":
            g = np.sqrt(d["sx"] * d["sy"])
            hit = (d["sy"] * dsx + d["sx"] * dsy) / (2 * g) > sl
        elif kind in ("perspective", "min"):
            x, y, f = d["x"], d["y"], d["f"]
            n2 = x * x + y * y + f * f
            common = 2 * (x * dx + y * dy) / n2
            cx = y * dy / (y * y + f * f) - common
            cy = x * dx / (x * x + f * f) - common
            px, py = dsx + d["sx"] * cx, dsy + d["sy"] * cy
            if kind == "min":
                px, py = np.minimum(px, dsx), np.minimum(py, dsy)
            hit = (px > sl) | (py > sl)
        elif kind == "size rule x":
            hit = (dsx > rule[1] * sl) | (dsy > rule[1] * sl)
        elif kind in ("aspect", "aspect+ttc"):
            om = np.hypot(dx, dy) / d["f"]  # inertial line-of-sight rate [rad/s] (compensated centroid)
            hit = ((dsx - rule[1] * d["sx"] * om) > sl) | ((dsy - rule[1] * d["sy"] * om) > sl)
            if kind == "aspect+ttc":
                ttc = np.minimum(
                    np.where(dsx > 0, d["sx"] / dsx, np.inf), np.where(dsy > 0, d["sy"] / dsy, np.inf)
                )
                hit |= ((dsx > sl) | (dsy > sl)) & (ttc <= rule[2])
        else:
            hit = (dsx > sl) | (dsy > sl)
        c = ok & ~pos_out & hit
        if kind == "CPA gate":
            cx = np.where(dsx > 0, np.abs(dx / dsx), np.inf)
            cy = np.where(dsy > 0, np.abs(dy / dsy), np.inf)
            ttc = np.where(dsx > 0, d["sx"] / dsx, np.inf)
            c &= (np.maximum(cx, cy) <= rule[1]) | (ttc <= rule[2])
        if kind == "persist":
            run = np.zeros(c.size, int)
            n = 0
            for i, v in enumerate(c):
                n = n + 1 if v else 0
                run[i] = n
            c = run >= rule[1]
    nc = ok & pos_out
    ic = int(np.argmax(c)) if c.any() else None
    inc = int(np.argmax(nc)) if nc.any() else None
    if ic is None and inc is None:
        return "U", None
    if inc is None or (ic is not None and ic < inc):
        return "C", d["t_c"] - d["t"][ic]
    return "NC", None


RULES: tuple[tuple[Any, ...], ...] = (
    ("paper",), ("perspective",), ("min",), ("size x only",), ("size y only",), ("size both",), ("size geometric mean",),
    ("size rule x", 1.5), ("CPA gate", 25.0, 10.0), ("CPA gate", 20.0, 12.0), ("persist", 10), ("persist", 20),
    ("aspect", 0.5), ("aspect", 1.0), ("aspect", 2.0), ("aspect", 3.0), ("aspect", 12.0),
    ("aspect+ttc", 1.0, 12.0), ("aspect+ttc", 2.0, 7.0), ("aspect+ttc", 2.0, 12.0),
)  # fmt: skip


def evaluate(data: list[dict[str, Any]], rule: tuple[Any, ...]) -> dict[str, Any]:
    miss10 = miss20 = late = 0
    fa: dict[tuple[float, float], list[int]] = {}
    for d in data:
        dec, ttc = decide(d, rule)
        if d["cpa"] <= 10 and dec != "C":
            miss10 += 1
        if d["cpa"] == 20 and dec != "C":
            miss20 += 1
        if d["cpa"] <= 20 and dec == "C" and ttc is not None and ttc < t_cdec_for(d["R"]):
            late += 1
        if d["cpa"] == 120:
            fa.setdefault((d["R"], d["V"]), []).append(dec == "C")
    worst = max(100.0 * sum(v) / len(v) for v in fa.values())
    name = " ".join(str(x) for x in rule)
    return {"rule": name, "missed_C_cpa_le_10": miss10, "missed_C_cpa_20": miss20, "late_alerts": late,
            "worst_cell_pct_C_cpa_120": worst}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="also write the results as JSON")
    ap.add_argument("--variant", default="paper", choices=["paper", "size-compensated"], help="the camera's sizes")
    args = ap.parse_args(argv)
    data = record(variant=args.variant)
    res = [evaluate(data, r) for r in RULES]
    print("| rule | missed C, CPA ≤ 10 | missed C, CPA 20 | late alerts | worst cell % C at CPA 120 |")
    print("|---|---|---|---|---|")
    for r in res:
        print(f"| {r['rule']} | {r['missed_C_cpa_le_10']} | {r['missed_C_cpa_20']} | {r['late_alerts']} "
              f"| {r['worst_cell_pct_C_cpa_120']:.1f} |")  # fmt: skip
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(res, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
