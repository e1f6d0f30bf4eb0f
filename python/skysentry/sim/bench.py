"""Campaign benchmark (issue 4, item 11): full Table I grid with 1 and N local workers."""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
from collections.abc import Sequence
from typing import Any

__all__ = ["add_arguments", "main", "register_bench", "run"]


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; ``args`` has ``workers`` (list of ints), ``variant``, ``repeat``, ``json``."""
    from .campaign import CampaignConfig, run_campaign

    cfg = CampaignConfig(variant=getattr(args, "variant", "paper"))
    rows: list[dict[str, Any]] = []
    base = None
    counts = list(getattr(args, "workers", [1, 2]))
    best: dict[int, dict[str, Any]] = {}
    # interleaved repeats (1, 2, 1, 2, ...), best of each: the build machine is shared and noisy
    for _ in range(max(1, getattr(args, "repeat", 1))):
        for w in counts:
            load = os.getloadavg()[0]
            ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            with tempfile.TemporaryDirectory() as d:
                info = run_campaign(cfg, d, workers=w, show_progress=False)
            ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            info["cpu_s"] = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
            info["load"] = load
            prev = best.get(w)
            walls = ([] if prev is None else prev["all_wall"]) + [info["wall_s"]]
            if prev is None or info["wall_s"] < prev["wall_s"]:
                best[w] = info
            best[w]["all_wall"] = walls
    for w in counts:
        b = best[w]
        if base is None:
            base = b["wall_s"] * w
        rows.append({"workers": w, "encounters": b["n_encounters"], "wall_s": b["wall_s"],
                     "all_wall_s": b["all_wall"], "enc_per_s": b["rate_per_s"],
                     "efficiency": base / (b["wall_s"] * w), "worker_cpu_s": b["cpu_s"],
                     "cpu_per_encounter_ms": 1000 * b["cpu_s"] / b["n_encounters"], "load_before": b["load"]})
    if getattr(args, "json", False):
        print(json.dumps(rows, indent=2))
    else:
        print("| workers | encounters | best wall [s] | all runs [s] | encounters/s | efficiency | worker CPU [s] | CPU/encounter [ms] | load avg |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            runs = ", ".join(f"{x:.1f}" for x in r["all_wall_s"])
            print(f"| {r['workers']} | {r['encounters']} | {r['wall_s']:.1f} | {runs} | {r['enc_per_s']:.0f} | "
                  f"{100 * r['efficiency']:.0f} % | {r['worker_cpu_s']:.1f} | {r['cpu_per_encounter_ms']:.2f} | {r['load_before']:.1f} |")
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The benchmark's options (shared by ``skysentry bench campaign`` and the script)."""
    from .._args import positive_int
    from .campaign import VARIANTS

    p.add_argument(
        "--workers", type=positive_int(1024), nargs="+", default=[1, 2], help="worker counts to time (default 1 2)"
    )
    p.add_argument("--variant", default="paper", choices=VARIANTS, help="campaign variant (default paper)")
    p.add_argument("--repeat", type=positive_int(100), default=1, help="best of this many runs per worker count")
    p.add_argument("--json", action="store_true", help="print JSON instead of a Markdown table")


def register_bench(sub: argparse._SubParsersAction) -> None:
    """Add ``campaign`` to the sub-commands of ``skysentry bench``."""
    p = sub.add_parser("campaign", help="wall time of the full Table I campaign with 1 and N workers")
    add_arguments(p)
    p.set_defaults(func=run)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    add_arguments(p)
    return run(p.parse_args(argv))
