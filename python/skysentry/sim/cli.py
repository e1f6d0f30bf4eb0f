"""Sub-commands ``skysentry campaign`` and ``skysentry simulate`` (registered by ``skysentry.cli``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["register"]


#: Fastest intruder or own craft accepted [m/s] (Table I's fastest intruder: 265 m/s).
MAX_SPEED_MPS = 1000.0


def register(subparsers: Any) -> None:
    """Add ``campaign`` and ``simulate`` to the ``skysentry`` parser."""
    from .._args import (
        finite_float,
        output_path,
        plot_path,
        positive_float,
        positive_int,
        scheduler_address,
        seed,
    )
    p = subparsers.add_parser(
        "campaign", help="run the Table I simulation campaign of seed 001 (Section VI), or statistical encounters"
    )
    p.add_argument(
        "grid", choices=["table1", "sample"],
        help="table1: the paper's Table I grid; sample: --n encounters drawn from the distributions of "
        "skysentry.sim.sample (docs/campaign-table1.md)",
    )  # fmt: skip
    p.add_argument(
        "--n", type=positive_int(10_000_000), default=1000, help="sample: number of encounters (default 1000)"
    )
    p.add_argument(
        "--both-equipped", action="store_true",
        help="the intruder runs the same decision and avoidance; both turn right on C (right-of-way rule, "
        "docs/simulator.md)",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="output directory (Parquet parts, campaign.json, summary.csv/.md)")
    p.add_argument("--seed", type=seed, default=0, help="campaign seed (sampling phases, gusts)")
    p.add_argument("--workers", type=positive_int(1024), default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", type=scheduler_address, default=None, help="Dask scheduler address tcp://HOST:PORT")
    p.add_argument(
        "--variant", default=None, choices=["paper", "fixed-attitude", "rectangle", "size-compensated", "perspective", "all"],
        help="table1 and sample: perspective (default: attitude-compensated sizes; the size rule on image and "
        "perspective-corrected size rates), paper (Section VI as printed) or one of its diagnostics; all = every "
        "variant (table1 only)",
    )  # fmt: skip
    p.add_argument("--turbulence", default="none", choices=["none", "light", "moderate"], help="Dryden gusts (default none)")
    p.add_argument("--pixelization", default="centroid", choices=["none", "centroid", "full"])
    p.add_argument(
        "--size-measure", default="bounding_box", choices=["bounding_box", "feret"],
        help="table1: image size of the intruder: bounding_box (the paper's S_x, S_y, default) or feret (the "
        "projected vertex set's largest extent, as both sizes; docs/simulator.md)",
    )  # fmt: skip
    p.add_argument(
        "--batch-size",
        type=positive_int(100_000),
        default=None,
        help="encounters per batch (table1 50, sample 200)",
    )
    p.add_argument(
        "--avoidance", default=None, choices=["paper", "checked", "bearing_rate", "safe"],
        help="avoidance profile: safe (default: the turn checked chooses, reversed once when a check 2 s / "
        "3 s into it, with the range from the turn's parallax, predicts the reversal safer), paper (Section V "
        "as printed), checked (direction, or no turn, chosen by the predicted miss of each option) or "
        "bearing_rate (turn away from the side the bearing drifts to); docs/simulator.md",
    )  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument(
        "--perception", default="ideal", choices=["ideal", "vision"],
        help="ideal: the paper's geometric projection (default); vision: every camera frame rendered, detected "
        "and measured (skysentry.sim.vision_campaign: its own smaller grid, docs/closed-loop.md)",
    )  # fmt: skip
    p.add_argument(
        "--vision-config", default=None,
        help="with --perception vision: a vision campaign configuration JSON (or a campaign.json) to run",
    )  # fmt: skip
    p.set_defaults(func=_campaign)

    s = subparsers.add_parser(
        "simulate", help="simulate one encounter: a DAIDALUS .daa scenario file, or a Section IV encounter"
    )
    s.add_argument("file", nargs="?", default=None,
                   help="scenario file (.daa: NAME, sx, sy, sz, vx, vy, vz, time; own craft first); "
                        "without it the Section IV encounter of --cpa/--beta/--alpha/--tau/--speed is run")
    s.add_argument("--intruder-size", type=positive_float(1000.0), default=None,
                   help="intruder size R [m] (not in .daa files; default 10 for a file, 1.2 otherwise)")
    # (from 0.1 m/s: a speed that rounds to 0 in the simulator, 1e-320, failed there as intruder_speed)
    s.add_argument("--speed", type=finite_float(0.1, MAX_SPEED_MPS), default=20.0,
                   help="Section IV: intruder speed V_i [m/s], 0.1–1000")  # fmt: skip
    s.add_argument("--cpa", type=finite_float(0.0), default=0.0, help="Section IV: relative miss distance CPA")
    s.add_argument("--beta", type=finite_float(-180.0, 180.0), default=0.0, help="Section IV: horizontal direction angle [deg]")
    s.add_argument("--alpha", type=finite_float(-90.0, 90.0), default=0.0, help="Section IV: vertical direction angle [deg]")
    s.add_argument("--tau", type=finite_float(-360.0, 360.0), default=0.0, help="Section IV: miss direction [deg]")
    s.add_argument("--save-daa", type=output_path, default=None, help="also write the encounter's straight lines as a .daa file")
    s.add_argument("--plot", type=plot_path, default=None, help="write top/side views to this PNG")
    s.add_argument("--json", action="store_true", help="print the result as JSON")
    s.add_argument("--turbulence", default="none", choices=["none", "light", "moderate"])
    s.add_argument("--seed", type=seed, default=0)
    s.add_argument(
        "--variant",
        default="perspective",
        choices=["perspective", "paper", "fixed-attitude", "rectangle", "size-compensated"],
        help="camera, intruder shape and size rule as the campaign variant of that name (default perspective, "
        "the campaigns' default; paper = Section VI as printed)",
    )
    s.add_argument("--no-avoidance", action="store_true")
    s.add_argument("--avoidance", default="safe", choices=["paper", "checked", "bearing_rate", "safe"], help="avoidance profile: safe (default), paper (Section V as printed), checked or bearing_rate (docs/simulator.md)")
    s.add_argument("--both-equipped", action="store_true", help="the intruder decides and avoids too (both turn right)")
    s.set_defaults(func=_simulate)


def _campaign(args: argparse.Namespace) -> int:
    from .._io import discard_new_dir_on_error
    from ..errors import InvalidValueError

    if args.vision_config is not None and args.perception != "vision":
        raise InvalidValueError("--vision-config: only used with --perception vision (add it, or drop the file)")
    if args.scheduler is not None:
        from .._net import probe_scheduler

        probe_scheduler(args.scheduler)  # a few seconds at most, before anything is written
    # a new --out that fails before its first finished batch leaves nothing; finished parts are kept (resume)
    with discard_new_dir_on_error(args.out, keep_if=lambda d: any((d / "parts").glob("*.parquet"))):
        return _campaign_run(args)


def _campaign_run(args: argparse.Namespace) -> int:
    if args.grid == "sample":
        from .sample import sample_command

        return sample_command(args)
    if args.perception == "vision":
        from .vision_campaign import campaign_command

        return campaign_command(args)
    from .campaign import VARIANTS, CampaignConfig, fa_rate, run_campaign, write_summary

    variants = list(VARIANTS) if args.variant == "all" else [args.variant or CampaignConfig().variant]
    out = Path(args.out)
    report = {}
    for v in variants:
        cfg = CampaignConfig(
            variant=v, seed=args.seed, turbulence=args.turbulence, pixelization=args.pixelization,
            batch_size=50 if args.batch_size is None else args.batch_size, avoidance=args.avoidance or "safe",
            both_equipped=args.both_equipped, size_measure=args.size_measure,
        )  # fmt: skip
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
    from ..errors import InvalidValueError
    from .campaign import variant_settings
    from .core import AvoidanceConfig, CameraConfig, EncounterConfig, simulate_encounter
    from .daa import encounter_scenario, read_daa, write_daa
    from .plots import plot_encounter

    camera, shape, decision = variant_settings(args.variant)
    common = dict(
        camera=CameraConfig(**camera),
        intruder_shape=shape,
        decision=decision,
        turbulence=args.turbulence,
        seed=args.seed,
        record=args.plot is not None,
        both_equipped=args.both_equipped,
        avoidance=AvoidanceConfig(enabled=not args.no_avoidance, profile=args.avoidance),
    )
    if args.file is not None:
        sc = read_daa(args.file)
        _check_daa_speeds(args.file, sc)
        size = 10.0 if args.intruder_size is None else args.intruder_size
        cfg = EncounterConfig(intruder_size=size, states=sc.states, **common)
        title = f"{Path(args.file).name}: {sc.own_name} vs {sc.intruder_name}"
    else:
        size = 1.2 if args.intruder_size is None else args.intruder_size
        cfg = EncounterConfig(intruder_size=size, intruder_speed=args.speed, cpa=args.cpa, beta_h_deg=args.beta,
                              alpha_v_deg=args.alpha, tau_deg=args.tau, **common)
        title = f"R={size:g} m, V_i={args.speed:g} m/s, CPA={args.cpa:g}, beta={args.beta:g}, alpha={args.alpha:g}, tau={args.tau:g}"
    try:
        r = simulate_encounter(cfg)
    except InvalidValueError as exc:  # the file's aircraft states (a still own craft, …): name the file
        if args.file is not None and str(exc).startswith("states"):
            raise InvalidValueError(f"{args.file}: {exc}") from None
        raise
    from .._io import commit_outputs

    with commit_outputs():  # --save-daa and --plot together, or none
        if args.save_daa:
            write_daa(args.save_daa, encounter_scenario(cfg))
        if args.plot:
            plot_encounter(r, args.plot, title=title)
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


def _check_daa_speeds(path: str, sc: Any) -> None:
    import math

    from ..errors import InvalidValueError

    for who, vel in (("own craft", sc.states.own_vel), ("intruder", sc.states.intruder_vel)):
        v = math.sqrt(sum(float(c) ** 2 for c in vel))
        if not v <= MAX_SPEED_MPS:
            raise InvalidValueError(f"{path}: {who} speed {v:.3g} m/s is beyond {MAX_SPEED_MPS:g} m/s")
