"""``skysentry evaluate`` (ZFA and fixed-threshold evaluation of a data set) and ``skysentry calibrate``
(thresholds at a false-alarm rate, with cross-validation)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _add_statistics_options(p: argparse.ArgumentParser) -> None:
    """Options that decide the per-frame statistics (shared by evaluate and calibrate)."""
    from .._args import finite_float, nonneg_int, probability
    from ..detect.cli import add_noise_options
    from ..detect.config import FLOAT32_MAX
    from ..detect.sky import GROUND_OPTIONS

    p.add_argument(
        "--rules",
        default="greedy1,greedy2,isd,baseline",
        help="comma-separated rules (greedy1, greedy2, isd, isd_log10, baseline); with greedy1 and "
        "baseline the tables add their fused alarm, 'Greedy 1 ∨ Single-frame' (each at its own threshold)",
    )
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
        "--sky-ground",
        choices=GROUND_OPTIONS,
        default=None,
        help="brightness prior of the automatic sky mask's ground: auto (the real profile's default) "
        "= from meta.json's sensor, darker for a visible camera, any for thermal imagery or no sensor; "
        "any (the paper profile's default) = none",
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
        "--profile",
        choices=("real", "paper"),
        default=None,
        help="detector profile: real (default; the real-video front end) or paper (seed 000 exactly)",
    )
    p.add_argument(
        "--se", default=None, help="detector: structuring element rect:K, rect:RxC or disk:R (default rect:5)"
    )
    p.add_argument(
        "--patch",
        default=None,
        help="detector: transition patch paper, full or a JSON FILE (default: full real, paper paper profile)",
    )
    p.add_argument(
        "--p-stay",
        default=None,
        help="detector: stay weight of the paper/full patch ('equal' = equal weights; default: equal real, "
        "0.5 paper profile)",
    )
    p.add_argument(
        "--motion",
        choices=("ground", "phase", "off"),
        default=None,
        help="real profile: camera-motion estimate (ground: the mask's ground band, the default; "
        "phase: the whole frame; off)",
    )
    p.add_argument(
        "--bank", choices=("both", "scene", "image"), default=None, help="real profile: motion hypotheses"
    )
    p.add_argument(
        "--clutter-alpha",
        default=None,
        metavar="A|off",
        help="real profile: clutter background learning rate",
    )
    p.add_argument(
        "--clutter-mode", choices=("scene", "relative"), default=None, help="real profile: clutter model"
    )
    p.add_argument(
        "--defect-frames",
        default=None,
        metavar="N|off",
        help="real profile: frames before a stuck sensor pixel is removed (default 10; off)",
    )
    p.add_argument(
        "--pole-length",
        default=None,
        metavar="N|off",
        help="real profile: ground-anchored vertical runs (masts, poles) this long lose their evidence "
        "(px; default 15; off)",
    )
    p.add_argument(
        "--clutter-register",
        type=nonneg_int(8),
        default=None,
        metavar="R",
        help="real profile: frame-to-background registration radius (px; 0 = off; default 1)",
    )
    p.add_argument(
        "--pool", type=nonneg_int(64), default=None, help="real profile: Greedy 1 pooling radius (px)"
    )
    p.add_argument(
        "--confirm",
        default=None,
        metavar="M/N",
        help="real profile: M-of-N confirmation, M/N for every rule or RULE=M/N,… (as detect --confirm)",
    )
    p.add_argument(
        "--scales",
        default=None,
        metavar="F,F,...",
        help="real profile: pyramid factors of the evidence, 1 first (e.g. 1,2,4; default 1 = off)",
    )
    add_noise_options(p)
    p.add_argument(
        "--p-enter", type=probability, default=None, help="detector: probability of entering the image"
    )
    p.add_argument(
        "--p-exit", type=probability, default=None, help="detector: probability of leaving the image"
    )
    p.add_argument(
        "--scale", type=finite_float(0.0, FLOAT32_MAX / 512), default=None, help="detector: measurement scale"
    )
    p.add_argument(
        "--gap",
        type=float,
        default=None,
        metavar="S",
        help="off-target declarations at most S seconds apart are one false-alarm event "
        "(default 1; evaluate --thresholds: the file's)",
    )
    p.add_argument(
        "--stats-cache",
        metavar="DIR",
        default=None,
        help="reuse per-frame statistics stored in DIR when the detector, options, frames and code are "
        "unchanged (e.g. calibrate, then evaluate at the calibrated thresholds without a second run)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from .._args import finite_float, int_range, seed
    from .folds import MAX_FOLDS

    p = subparsers.add_parser(
        "evaluate",
        help="score the detector's rules at their zero-false-alarm thresholds (or fixed ones) on a data set",
        description=(
            "Run the detector once per sequence of DATASET (layout: docs/datasets.md), find for each rule "
            "the lowest threshold with zero false alarms over the data set, and report detection rate and "
            "ranges in seed 000's view (first declaration per sequence) and in continuous operation. With "
            "--thresholds FILE (from `skysentry calibrate`) also score the rules at those fixed thresholds: "
            "detection rate, latency, false-alarm events per hour. --out DIR adds tables, figures, the "
            "operating curves (curve.csv/.png) and DIR/review.html (the failures as pictures)."
        ),
    )
    p.add_argument("dataset", metavar="DATASET", help="data set folder (or a single sequence folder)")
    _add_statistics_options(p)
    p.add_argument(
        "--out", default=None, help="output folder for tables, figures, statistics and review.html"
    )
    p.add_argument("--figure-sequence", default=None, help="sequence of the Fig. 5-like plot")
    p.add_argument(
        "--thresholds",
        metavar="FILE.json",
        default=None,
        help="also score at the thresholds of FILE (skysentry calibrate); refused if calibrated with "
        "another detector configuration",
    )
    p.add_argument(
        "--force-thresholds",
        action="store_true",
        help="use --thresholds even if the file was calibrated with another configuration (warns)",
    )
    p.add_argument(
        "--review-worst",
        type=int_range(0, 10_000),
        default=10,
        metavar="N",
        help="false alarms per rule on review.html (10)",
    )
    p.add_argument(
        "--late",
        type=finite_float(0.0, 1e6),
        default=2.0,
        metavar="S",
        help="review.html shows targets first declared more than S s after they appear (default 2)",
    )
    p.set_defaults(func=_run)

    c = subparsers.add_parser(
        "calibrate",
        help="thresholds with at most R false-alarm events per hour on one or more data sets",
        description=(
            "Run the detector over every sequence of the DATASETs (pooled), and for each rule find the "
            "lowest threshold whose false-alarm event rate is at most R events per hour of video (R = 0: "
            "the continuous-view ZFA threshold). A false-alarm event is a maximal run of frames with an "
            "off-target declaration, gaps of up to --gap seconds merged (docs/evaluation.md). Writes FILE.json "
            "with the thresholds, the data sets, hours, the detector configuration and skysentry's version; "
            "`detect`, `evaluate` and `watch` read it with --thresholds. --folds K adds K-fold "
            "cross-validation by sequence: the held-out detection and false-alarm rates."
        ),
    )
    c.add_argument("datasets", metavar="DATASET", nargs="+", help="data set folder(s), pooled")
    c.add_argument("--far", type=float, required=True, metavar="R", help="false-alarm events per hour (>= 0)")
    c.add_argument("--out", required=True, metavar="FILE.json", help="thresholds file to write")
    c.add_argument(
        "--folds",
        type=int_range(2, MAX_FOLDS),
        default=None,
        metavar="K",
        help=f"K-fold cross-validation by sequence (2 ≤ K ≤ {MAX_FOLDS:,}, at most the sequences)",
    )
    c.add_argument("--seed", type=seed, default=0, help="seed of the fold assignment (default 0)")
    _add_statistics_options(c)
    c.set_defaults(func=_run_calibrate)


def _config(args: argparse.Namespace, gap_s: float, **extra: Any) -> Any:
    from ..detect.cli import (
        check_real_only,
        load_patch_file,
        noise_overrides,
        parse_clutter_alpha,
        parse_confirm,
        parse_defect_frames,
        parse_p_stay,
        parse_pole_length,
        parse_scales,
    )
    from .runner import EvaluateConfig

    det: dict[str, Any] = {}
    if args.clutter_alpha is not None:
        det["clutter_alpha"] = parse_clutter_alpha(args.clutter_alpha)
    if args.defect_frames is not None:
        det["defect_frames"] = parse_defect_frames(args.defect_frames)
    if args.pole_length is not None:
        det["pole_length"] = parse_pole_length(args.pole_length)
    if args.confirm is not None:
        det["confirm"] = parse_confirm(args.confirm)
    if args.scales is not None:
        det["scales"] = parse_scales(args.scales)
    det.update(noise_overrides(args))
    keys = (
        "profile",
        "motion",
        "bank",
        "clutter_mode",
        "clutter_register",
        "pool",
        "se",
        "p_enter",
        "p_exit",
    )
    for key in (*keys, "scale"):
        v = getattr(args, key)
        if v is not None:
            det[key] = v
    if args.patch is not None:
        det["patch"] = args.patch if args.patch in ("paper", "full") else load_patch_file(args.patch)
    if args.p_stay is not None:
        det["p_stay"] = parse_p_stay(args.p_stay)
    if det.get("scale") is not None and det.get("profile", "real") != "paper":
        from ..errors import InvalidValueError

        raise InvalidValueError(
            "--scale: the measurement scale of the paper profile; the real profile's evidence is "
            "scale-free (add --profile paper)"
        )
    check_real_only(det.get("profile", "real"), det)
    if args.evidence_border is not None and args.border is not None and args.evidence_border > args.border:
        from ..errors import InvalidValueError

        raise InvalidValueError(
            f"--evidence-border: {args.evidence_border} must not exceed --border ({args.border}): the rows "
            "that lose their evidence are a band inside the searched-out border"
        )
    cfg = EvaluateConfig(
        rules=tuple(r.strip() for r in args.rules.split(",") if r.strip()),
        margin=args.margin,
        polarity=args.polarity,
        sky=args.sky,
        mask=args.mask,
        sky_margin=args.sky_margin,
        sky_ground=args.sky_ground,
        border=args.border,
        evidence_border=args.evidence_border,
        detector=det,
        keep_going=args.keep_going,
        gap_s=gap_s,
        **extra,
    )
    from ..detect import DetectorConfig
    from ..errors import InvalidValueError

    try:
        DetectorConfig(**det)  # detector options are checked before any sequence is read
    except (
        InvalidValueError
    ) as exc:  # name the option, not the field ("clutter_alpha: …" → "--clutter-alpha: …")
        head, sep, rest = str(exc).partition(":")
        field = head.split("[", 1)[0]
        if not sep or field not in det:
            raise
        raise InvalidValueError(f"--{field.replace('_', '-')}{head[len(field) :]}:{rest}") from None
    return cfg


def _check_gap(v: float | None) -> None:
    import math

    from ..errors import InvalidValueError

    if v is not None and not (math.isfinite(v) and v >= 0):
        raise InvalidValueError(f"--gap: must be a finite number of seconds >= 0, got {v!r}")


def _run(args: argparse.Namespace) -> int:
    from ..errors import InvalidValueError
    from .events import DEFAULT_GAP_S
    from .report import fixed_markdown, fixed_scores, summary_markdown
    from .runner import evaluate_dataset

    _check_gap(args.gap)
    th = None
    if args.thresholds is not None:
        from ..detect.thresholds_file import load_thresholds

        th = load_thresholds(args.thresholds)
    gap = (
        args.gap
        if args.gap is not None
        else float(th.record.get("gap_s", DEFAULT_GAP_S))
        if th
        else DEFAULT_GAP_S
    )
    cfg = _config(
        args,
        gap,
        figure_sequence=args.figure_sequence,
        review_worst=args.review_worst,
        late_s=args.late,
    )
    if th is not None:
        from ..detect import DetectorConfig

        missing = [r for r in cfg.rules if r not in th.thresholds]
        if missing:
            raise InvalidValueError(
                f"--thresholds: {th.path} has no threshold for rule(s) {', '.join(missing)} "
                f"(it has {', '.join(th.thresholds)}); choose --rules among those"
            )
        diff = th.check(DetectorConfig(**cfg.detector), evaluate=cfg.to_dict(), force=args.force_thresholds)
        if diff:
            print(
                f"skysentry: warning: --force-thresholds: {th.path} differs: {'; '.join(diff)}",
                file=sys.stderr,
            )
    if args.thresholds is None and args.force_thresholds:
        raise InvalidValueError("--force-thresholds needs --thresholds FILE")
    from contextlib import nullcontext

    from .._io import atomic_dir, commit_outputs

    # tables, figures and statistics appear together, or not at all
    with commit_outputs(), atomic_dir(args.out, what="--out") if args.out else nullcontext() as out_dir:
        ev = evaluate_dataset(args.dataset, cfg, out_dir=out_dir, thresholds=th, stats_cache=args.stats_cache)
    print(summary_markdown(ev))
    gate = ev.noise_line()
    if gate is not None:
        print(gate + "\n")
    if th is not None:
        for fps in sorted(set(ev.fps.values())):
            msg = th.frame_rate_mismatch(fps)
            if msg:
                n = sum(1 for v in ev.fps.values() if v == fps)
                print(f"skysentry: warning: {msg} ({n} sequence{'s' if n != 1 else ''})", file=sys.stderr)

        fixed = fixed_scores(ev, {r: th.thresholds[r] for r in cfg.rules}, margin=cfg.margin, gap_s=gap)
        print(fixed_markdown(fixed, str(th.path)))
    if args.out:
        print(f"results in {args.out} (review: {Path(args.out) / 'review.html'})")
    return 1 if ev.errors else 0


def _run_calibrate(args: argparse.Namespace) -> int:
    from ..detect.thresholds_file import write_thresholds
    from ..errors import InputError
    from .calibrate import calibrate, calibration_record, check_far
    from .dataset import load_dataset
    from .events import DEFAULT_GAP_S
    from .fixed import score_thresholds
    from .folds import cross_validate, split_folds
    from .fusion import with_unions
    from .report import fixed_markdown
    from .runner import StatisticsSet, collect_statistics

    far = check_far(args.far)
    _check_gap(args.gap)
    gap = args.gap if args.gap is not None else DEFAULT_GAP_S
    cfg = _config(args, gap)
    if args.folds is not None:
        split_folds([str(i) for i in range(max(args.folds, 2))], args.folds, args.seed)  # K and seed valid
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise InputError(f"--out: {out}: expected a .json file name")
    loaded = [load_dataset(d, keep_going=cfg.keep_going) for d in args.datasets]
    names: list[str] = []
    for ds in loaded:
        base = ds.root.resolve().name or "dataset"
        name, i = base, 2
        while name in names:
            name, i = f"{base}-{i}", i + 1
        names.append(name)
    st = StatisticsSet()
    info = []
    for name, ds in zip(names, loaded, strict=True):
        part = collect_statistics(
            ds, cfg, prefix=f"{name}/" if len(loaded) > 1 else "", cache=args.stats_cache
        )
        st.update(part)
        info.append(
            {
                "name": name,
                "path": str(ds.root),
                "sequences": len(part.truths),
                "hours": part.hours,
                "errors": len(part.errors),
            }
        )
    if not st.tracks:
        raise InputError(
            f"{', '.join(args.datasets)}: no sequence could be evaluated ({len(st.errors)} error(s))"
        )
    if args.folds is not None:
        split_folds(list(st.tracks), args.folds, args.seed)  # enough sequences for K folds
    cal = calibrate(st.tracks, st.truths, st.fps, cfg.rules, far=far, margin=cfg.margin, gap_s=gap)
    thresholds = {r: c.threshold for r, c in cal.items()}
    fixed = score_thresholds(st.tracks, st.truths, st.fps, thresholds, margin=cfg.margin, gap_s=gap)
    fixed = with_unions(fixed, st.tracks, st.truths, st.fps, thresholds, margin=cfg.margin, gap_s=gap)
    cv = None
    if args.folds is not None:
        cv = cross_validate(
            st.tracks, st.truths, st.fps, cfg.rules, far=far, folds=args.folds, seed=args.seed,
            margin=cfg.margin, gap_s=gap,
        )  # fmt: skip
    record = calibration_record(
        st, cfg, cal, datasets=info, far=far, gap_s=gap,
        in_sample={r: f.summary() for r, f in fixed.items()}, cross_validation=cv,
    )  # fmt: skip
    record["options"] = {k: v for k, v in vars(args).items() if k != "func"}
    write_thresholds(out, record)
    print(
        f"calibrated on {len(st.truths)} sequence(s), {st.hours:.4f} h of video, at R = {far:g} events/h "
        f"({far * st.hours:.3g} event(s) allowed)"
    )
    print(fixed_markdown(fixed, "in sample"))
    if cv is not None:
        print(f"### {args.folds}-fold cross-validation by sequence (seed {args.seed})\n")
        from .fusion import UNIONS, union_label
        from .rules import rule_label

        print(
            "| rule | in-sample detected | in-sample FA events / h | held-out detected | held-out FA events / h |"
        )
        print("|---|---|---|---|---|")
        for r in [*cfg.rules, *(u for u in UNIONS if u in cv["held_out"])]:
            ho, ins = cv["held_out"][r], fixed[r]
            print(
                f"| {union_label(r) if r in UNIONS else rule_label(r)} | {ins.n_detected}/{ins.n_targets} ({100 * ins.detection_rate:.0f} %) | "
                f"{ins.fa_events} / {ins.hours:.4f} h = {ins.events_per_hour:.2f} | "
                f"{ho['detected']}/{ho['targets']} ({100 * ho['detection_rate']:.0f} %) | "
                f"{ho['fa_events']} / {ho['hours']:.4f} h = {ho['events_per_hour']:.2f} |"
            )
        print()
    if st.errors:
        print("sequences not used: " + "; ".join(f"{k}: {v}" for k, v in st.errors.items()))
    print(f"thresholds in {out}")
    return 1 if st.errors else 0
