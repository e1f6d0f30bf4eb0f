"""``skysentry evaluate``: zero-false-alarm evaluation of a data set."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from .._args import finite_float, nonneg_int, probability
    from ..detect.config import FLOAT32_MAX

    p = subparsers.add_parser(
        "evaluate",
        help="score the detector's rules at their zero-false-alarm thresholds on a data set",
        description=(
            "Run the detector once per sequence of DATASET (layout: docs/datasets.md), find for each rule "
            "the lowest threshold with zero false alarms over the data set, and report detection rate and "
            "ranges in seed 000's view (first declaration per sequence) and in continuous operation."
        ),
    )
    p.add_argument("dataset", metavar="DATASET", help="data set folder (or a single sequence folder)")
    p.add_argument(
        "--rules",
        default="greedy1,greedy2,isd,baseline",
        help="comma-separated rules (greedy1, greedy2, isd, isd_log10, baseline)",
    )
    p.add_argument("--out", default=None, help="output folder for tables, figures and statistics")
    p.add_argument(
        "--margin",
        type=finite_float(0.0, 1000.0),
        default=3.0,
        help="pixels the truth box is grown by (default 3)",
    )
    p.add_argument(
        "--keep-going", action="store_true", help="score the valid sequences when some are invalid"
    )
    p.add_argument(
        "--polarity",
        choices=("auto", "dark", "bright", "both"),
        default="auto",
        help="target polarity; auto = meta.json",
    )
    p.add_argument(
        "--sky",
        choices=("auto", "off"),
        default="auto",
        help="automatic sky masking where frames have ground",
    )
    p.add_argument("--mask", default=None, help="user mask image (non-zero = search), overrides --sky")
    p.add_argument(
        "--sky-margin", type=nonneg_int(1000), default=4, help="margin of the automatic sky mask (pixels)"
    )
    p.add_argument(
        "--border",
        type=nonneg_int(10_000),
        default=4,
        help="pixels along the image edge not searched (default 4)",
    )
    p.add_argument(
        "--evidence-border",
        type=nonneg_int(10_000),
        default=2,
        help="pixels along the image edge without evidence (b = 1), at most --border (default 2)",
    )
    p.add_argument(
        "--se", default=None, help="detector: structuring element rect:K, rect:RxC or disk:R (default rect:5)"
    )
    p.add_argument(
        "--patch", default=None, help="detector: transition patch paper (default), full or a JSON FILE"
    )
    p.add_argument(
        "--p-stay",
        default=None,
        help="detector: stay weight of the paper/full patch (default 0.5; 'equal' = equal weights)",
    )
    p.add_argument(
        "--p-enter", type=probability, default=None, help="detector: probability of entering the image"
    )
    p.add_argument(
        "--p-exit", type=probability, default=None, help="detector: probability of leaving the image"
    )
    p.add_argument(
        "--scale", type=finite_float(0.0, FLOAT32_MAX / 512), default=None, help="detector: measurement scale"
    )
    p.add_argument("--figure-sequence", default=None, help="sequence of the Fig. 5-like plot")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from ..detect.cli import load_patch_file, parse_p_stay
    from .report import summary_markdown
    from .runner import EvaluateConfig, evaluate_dataset

    det: dict[str, object] = {}
    for key in ("se", "p_enter", "p_exit", "scale"):
        v = getattr(args, key)
        if v is not None:
            det[key] = v
    if args.patch is not None:
        det["patch"] = args.patch if args.patch in ("paper", "full") else load_patch_file(args.patch)
    if args.p_stay is not None:
        det["p_stay"] = parse_p_stay(args.p_stay)
    cfg = EvaluateConfig(
        rules=tuple(r.strip() for r in args.rules.split(",") if r.strip()),
        margin=args.margin,
        polarity=args.polarity,
        sky=args.sky,
        mask=args.mask,
        sky_margin=args.sky_margin,
        border=args.border,
        evidence_border=args.evidence_border,
        detector=det,
        keep_going=args.keep_going,
        figure_sequence=args.figure_sequence,
    )
    from contextlib import nullcontext

    from .._io import atomic_dir, commit_outputs

    # tables, figures and statistics appear together, or not at all
    with commit_outputs(), atomic_dir(args.out, what="--out") if args.out else nullcontext() as out_dir:
        ev = evaluate_dataset(args.dataset, cfg, out_dir=out_dir)
    print(summary_markdown(ev))
    if args.out:
        print(f"results in {args.out}")
    return 1 if ev.errors else 0
