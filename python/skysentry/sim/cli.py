"""Sub-commands ``skysentry campaign`` and ``skysentry simulate`` (registered by ``skysentry.cli``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add ``campaign`` and ``simulate`` to the ``skysentry`` parser."""
    p = subparsers.add_parser("campaign", help="run the Table I simulation campaign of seed 001 (Section VI)")
    p.add_argument("grid", choices=["table1"], help="which campaign (the paper's Table I grid)")
    p.add_argument("--out", required=True, help="output directory (Parquet parts, campaign.json, summary.csv/.md)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (sampling phases, gusts)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
    p.add_argument("--variant", default="paper", choices=["paper", "fixed-attitude", "rectangle", "size-compensated", "all"])
    p.add_argument("--turbulence", default="none", choices=["none", "light", "moderate"], help="Dryden gusts (default none)")
    p.add_argument("--pixelization", default="centroid", choices=["none", "centroid", "full"])
    p.add_argument("--batch-size", type=int, default=50)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=_campaign)

    s = subparsers.add_parser("simulate", help="simulate one encounter from a DAIDALUS .daa scenario file")
    s.add_argument("file", help="scenario file (.daa: NAME, sx, sy, sz, vx, vy, vz, time; own craft first)")
    s.add_argument("--intruder-size", type=float, default=10.0, help="intruder size R [m] (not in .daa files)")
    s.add_argument("--plot", default=None, help="write top/side views to this PNG")
    s.add_argument("--json", action="store_true", help="print the result as JSON")
    s.add_argument("--turbulence", default="none", choices=["none", "light", "moderate"])
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--no-avoidance", action="store_true")
    s.set_defaults(func=_simulate)


def _campaign(args: argparse.Namespace) -> int:
    from .campaign import VARIANTS, CampaignConfig, fa_rate, run_campaign, write_summary

    variants = list(VARIANTS) if args.variant == "all" else [args.variant]
    out = Path(args.out)
    report = {}
    for v in variants:
        cfg = CampaignConfig(
            variant=v, seed=args.seed, turbulence=args.turbulence, pixelization=args.pixelization, batch_size=args.batch_size
        )
        d = out / v if len(variants) > 1 else out
        info = run_campaign(
            cfg, d, workers=args.workers, scheduler=args.scheduler, show_progress=False if args.no_progress else None
        )
        summary = write_summary(d, title=f"variant {v}")
        info["max_fa_cpa120_pct"] = fa_rate(summary)
        report[v] = info
        print(
            f"{v}: {info['n_encounters']} encounters ({info['n_run']} run, {info['n_resumed']} resumed) in "
            f"{info['wall_s']:.1f} s; max C% at CPA 120 = {info['max_fa_cpa120_pct']:.1f}; summary in {d / 'summary.md'}"
        )
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from .core import AvoidanceConfig, EncounterConfig, simulate_encounter
    from .daa import read_daa
    from .plots import plot_encounter

    sc = read_daa(args.file)
    cfg = EncounterConfig(
        intruder_size=args.intruder_size,
        states=sc.states,
        turbulence=args.turbulence,
        seed=args.seed,
        record=args.plot is not None,
        avoidance=AvoidanceConfig(enabled=not args.no_avoidance),
    )
    r = simulate_encounter(cfg)
    if args.plot:
        plot_encounter(r, args.plot, title=f"{Path(args.file).name}: {sc.own_name} vs {sc.intruder_name}")
    if args.json:
        json.dump(r.scalars(), sys.stdout, indent=2)
        print()
    else:
        print(
            f"decision {r.decision} at t={r.decision_time}; CPA {r.cpa_true_m:.1f} m at {r.t_cpa:.1f} s; "
            f"min separation {r.min_sep_avoid_m:.1f} m with avoidance, {r.min_sep_no_avoid_m:.1f} m without; "
            f"NMAC {r.nmac_avoid}/{r.nmac_no_avoid}, LoWC {r.lowc_avoid}/{r.lowc_no_avoid} (with/without)"
        )
    return 0
