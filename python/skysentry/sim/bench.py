"""Campaign benchmark (issue 4, item 11): full Table I grid with 1 and N local workers."""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
from collections.abc import Sequence
from typing import Any

__all__ = ["main", "run"]


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; ``args`` has ``workers`` (list of ints), ``variant``, ``repeat``, ``json``."""
    from .campaign import CampaignConfig, run_campaign

    cfg = CampaignConfig(variant=getattr(args, "variant", "paper"))
    rows: list[dict[str, Any]] = []
    base = None
    for w in getattr(args, "workers", [1, 2]):
        best: dict[str, Any] | None = None
        for _ in range(max(1, getattr(args, "repeat", 1))):
            ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            with tempfile.TemporaryDirectory() as d:
                info = run_campaign(cfg, d, workers=w, show_progress=False)
            ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            info["cpu_s"] = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
            if best is None or info["wall_s"] < best["wall_s"]:
                best = info
        assert best is not None
        if base is None:
            base = best["wall_s"] * w
        eff = base / (best["wall_s"] * w)
        rows.append({"workers": w, "encounters": best["n_encounters"], "wall_s": best["wall_s"],
                     "enc_per_s": best["rate_per_s"], "efficiency": eff, "worker_cpu_s": best["cpu_s"],
                     "cpu_per_encounter_ms": 1000 * best["cpu_s"] / best["n_encounters"],
                     "load_before": os.getloadavg()[0]})
    if getattr(args, "json", False):
        print(json.dumps(rows, indent=2))
    else:
        print("| workers | encounters | wall [s] | encounters/s | efficiency | worker CPU [s] | CPU/encounter [ms] | load avg |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['workers']} | {r['encounters']} | {r['wall_s']:.1f} | {r['enc_per_s']:.0f} | "
                  f"{100 * r['efficiency']:.0f} % | {r['worker_cpu_s']:.1f} | {r['cpu_per_encounter_ms']:.2f} | {r['load_before']:.1f} |")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--variant", default="paper")
    p.add_argument("--repeat", type=int, default=1, help="best of this many runs per worker count")
    p.add_argument("--json", action="store_true")
    return run(p.parse_args(argv))
