"""``skysentry detect INPUT``: run the detection front end over a video or a folder of images.

Writes per-frame statistics (``--stats``), declarations (``--detections``), a Fig. 5-style plot
(``--plot``) and the configuration used (``--save-config``), all atomically; prints a short summary.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path
from typing import Any

__all__ = ["STATS_COLUMNS", "DETECTION_COLUMNS", "load_patch_file", "parse_p_stay", "register", "run_detect"]

#: Columns of ``--stats``.
STATS_COLUMNS = (
    "frame",
    "greedy1",
    "greedy1_row",
    "greedy1_col",
    "greedy2",
    "greedy2_row",
    "greedy2_col",
    "isd",
    "isd_log10",
)
#: Columns of ``--detections``.
DETECTION_COLUMNS = ("frame", "rule", "row", "col", "statistic")


def _threshold(text: str) -> tuple[str, float]:
    from ..errors import InvalidValueError
    from .config import RULES

    if "=" not in text:
        raise InvalidValueError(f"--threshold: expected RULE=H, got '{text}'")
    rule, _, value = text.partition("=")
    rule = rule.strip()
    if rule not in RULES:
        raise InvalidValueError(f"--threshold: unknown rule '{rule}' (expected {', '.join(RULES)})")
    try:
        h = float(value)
    except ValueError:
        raise InvalidValueError(f"--threshold: threshold of {rule} is not a number: '{value}'") from None
    if not math.isfinite(h):
        raise InvalidValueError(f"--threshold: threshold of {rule} must be finite")
    return rule, h


def load_patch_file(path: str | Path) -> Any:
    """Read ``--patch FILE``: a JSON object ``{"offsets": [[dr, dc], ...], "weights": [...]}``, a list
    of ``[dr, dc, weight]`` triples (one patch), or a list of either (a filter bank)."""
    from .._io import read_json
    from ..errors import InputError, InvalidValueError

    p = Path(path)
    try:
        data = read_json(p)
    except FileNotFoundError:
        raise InputError(f"--patch: {p}: no such file (expected 'paper', 'full' or a JSON file)") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"--patch: {p}: not readable JSON ({exc})") from None

    def is_triples(x: Any) -> bool:
        return isinstance(x, list) and len(x) > 0 and all(isinstance(t, list) and len(t) == 3 for t in x)

    def one(x: Any) -> Any:
        if is_triples(x):
            return {"offsets": [[t[0], t[1]] for t in x], "weights": [t[2] for t in x]}
        return x

    if isinstance(data, dict) or is_triples(data):
        return one(data)
    if isinstance(data, list) and data:
        return [one(x) for x in data]
    raise InvalidValueError(
        f"--patch: {p}: expected a patch object, a list of [dr, dc, w] or a list of patches"
    )


def _load_mask(path: str) -> Any:
    import cv2
    import numpy as np

    from ..errors import InputError

    p = Path(path)
    if not p.is_file():
        raise InputError(f"--mask: {p}: no such file")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"--mask: {p}: image cannot be decoded")
    return np.asarray(img) != 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from .._args import finite_float, output_path, plot_path, probability
    from .config import FLOAT32_MAX
    from .sky import GROUND_OPTIONS

    p = subparsers.add_parser(
        "detect",
        help="detect dim aircraft in a video or a folder of images (morphology + HMM + Greedy/ISD rules)",
        description="Run the detection front end of James, Ford & Molloy over INPUT and report every declaration.",
    )
    p.add_argument(
        "input", metavar="INPUT", help="video file OpenCV can read, or a folder of images (sorted by name)"
    )
    p.add_argument(
        "--config", metavar="FILE.json", help="load a DetectorConfig; the options below override it"
    )
    p.add_argument(
        "--profile",
        choices=("real", "paper"),
        help="real (default): the real-video front end (noise-normalised evidence, camera-motion "
        "compensation, clutter suppression, confirmation); paper: seed 000 exactly",
    )
    p.add_argument(
        "--polarity",
        help="dark (bottom-hat), bright (top-hat) or both; default: the polarity of the meta.json in or beside "
        "INPUT (docs/datasets.md), else dark",
    )
    p.add_argument("--se", help="structuring element: rect:K, rect:RxC or disk:R (default rect:5)")
    p.add_argument(
        "--patch",
        help="transition patch: paper, full, or a JSON FILE (offsets+weights, or a list for a bank); "
        "default: full (real profile), paper (paper profile)",
    )
    p.add_argument(
        "--p-stay",
        help="weight of the stay transition in the paper/full patch ('equal' = equal weights); "
        "default: equal (real profile), 0.5 (paper profile)",
    )
    p.add_argument("--p-enter", type=probability, help="P(out-of-image → image) per frame (default 0.01)")
    p.add_argument("--p-exit", type=probability, help="P(pixel → out-of-image) per frame (default 0.01)")
    p.add_argument(
        "--scale",
        type=finite_float(0.0, FLOAT32_MAX / 512),
        help="paper profile: s in b = s·y + 1 (default 1, the paper; s·y must stay within float32)",
    )
    p.add_argument(
        "--motion",
        choices=("ground", "phase", "off"),
        help="real profile: camera-motion estimate: phase correlation on the ground band of the mask "
        "where there is one (ground, the default), on the whole frame (phase), or none (off)",
    )
    p.add_argument(
        "--bank", choices=("both", "scene", "image"), help="real profile: motion hypotheses (default scene)"
    )
    p.add_argument(
        "--clutter-alpha",
        metavar="A|off",
        help="real profile: learning rate of the clutter background (default 0.05; off = no clutter model)",
    )
    p.add_argument(
        "--defect-frames",
        metavar="N|off",
        help="real profile: frames a one-pixel spike must stay put while the scene moves to be taken for a "
        "stuck sensor pixel and removed (default 10; off = no defect removal)",
    )
    p.add_argument(
        "--pole-length",
        metavar="N|off",
        help="real profile: vertical evidence runs at least N px long that reach the ground (masts, poles, "
        "lamp posts) lose their evidence, and 3 px around them (default 15; off = no pole stage)",
    )
    p.add_argument(
        "--confirm",
        metavar="M/N",
        help="real profile: M-of-N confirmation, M/N for every rule or RULE=M/N,… "
        "(rules greedy1, greedy2, isd, baseline; default greedy1=1/1,greedy2=1/1,isd=2/3,baseline=2/3; 1/1 = off)",
    )
    p.add_argument(
        "--scales",
        metavar="F,F,...",
        help="real profile: pyramid factors of the evidence, 1 first (e.g. 1,2,4: also aircraft 2-4 times "
        "the hat's size; default 1 = off; docs/evaluation.md)",
    )
    add_noise_options(p)
    p.add_argument(
        "--threshold",
        action="append",
        metavar="RULE=H",
        help="threshold of greedy1, greedy2, isd (on 1−X^{N+1}) or isd_log10 (on −log10 X^{N+1}); repeatable",
    )
    p.add_argument(
        "--thresholds",
        metavar="FILE.json",
        help="thresholds from `skysentry calibrate` (refused if calibrated with another detector "
        "configuration or polarity); --threshold overrides single rules",
    )
    p.add_argument(
        "--force-thresholds", action="store_true", help="use --thresholds from another configuration (warns)"
    )
    p.add_argument("--mask", metavar="FILE", help="sky mask image: nonzero = sky (no evidence elsewhere)")
    p.add_argument(
        "--sky",
        choices=("auto", "off"),
        default="auto",
        help="auto (default): estimate a sky mask when the frames show ground (skysentry.detect.sky); "
        "off: search the whole frame. Ignored when --mask (or a mask in --config) is given",
    )
    p.add_argument(
        "--sky-ground",
        choices=GROUND_OPTIONS,
        default=None,
        help="brightness prior of the automatic sky mask's ground: auto (the real profile's default) = "
        "from the sensor of a meta.json in or beside INPUT, darker for a visible camera, any for "
        "thermal imagery or none; any (the paper profile's default) = no prior",
    )
    p.add_argument("--stats", metavar="FILE.csv", type=output_path, help="write per-frame statistics")
    p.add_argument("--detections", metavar="FILE.csv", type=output_path, help="write the declarations")
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        type=plot_path,
        help="plot the three statistics vs frame with thresholds (Fig. 5)",
    )
    p.add_argument(
        "--save-config", metavar="FILE.json", type=output_path, help="write the configuration used"
    )
    p.add_argument(
        "--record",
        metavar="FILE",
        help="annotated video: Greedy 1 peak crosshair, declaration boxes, statistics caption "
        "(.mkv lossless FFV1, .avi MJPG, .webm VP8)",
    )
    p.add_argument("--record-fourcc", metavar="CODE", help="with --record: another OpenCV codec (e.g. XVID)")
    p.add_argument(
        "--aot", metavar="FILE.json", help="declarations in the Airborne Object Tracking result format"
    )
    p.add_argument(
        "--aot-rule",
        help="with --aot: the rule whose declarations are written (default: the first of greedy1, greedy2, "
        "isd, isd_log10, baseline with a threshold)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_detect)


def parse_p_stay(text: str) -> float | None:
    """``--p-stay`` value: a probability, or ``equal`` for equal patch weights (None)."""
    from ..errors import InvalidValueError

    if text.strip().lower() in ("equal", "none"):
        return None
    try:
        v = float(text)
    except ValueError:
        raise InvalidValueError(f"--p-stay: expected a probability or 'equal', got '{text}'") from None
    if not 0.0 <= v <= 1.0:
        raise InvalidValueError(f"--p-stay: must be a probability in [0, 1] or 'equal', got '{text}'")
    return v


def _value_or_off(text: str, option: str, convert: Any, ok: Any, expected: str) -> Any:
    """An option's value converted by ``convert`` and accepted by ``ok``, or ``off`` / ``none`` (None);
    anything else is one error naming the option and what it expects."""
    from ..errors import InvalidValueError

    if text.strip().lower() in ("off", "none"):
        return None
    try:
        v = convert(text)
    except ValueError:
        v = None
    if v is None or not ok(v):  # (NaN fails every range test)
        raise InvalidValueError(f"{option}: expected {expected} or 'off', got '{text}'")
    return v


def parse_defect_frames(text: str) -> int | None:
    """``--defect-frames`` value: a number of frames in [2, 255], or ``off`` (None)."""
    from .defects import MAX_FRAMES

    return _value_or_off(
        text, "--defect-frames", int, lambda v: 2 <= v <= MAX_FRAMES, f"an integer in [2, {MAX_FRAMES}]"
    )


def parse_pole_length(text: str) -> int | None:
    """``--pole-length`` value: a number of pixels in [3, 1001], or ``off`` (None)."""
    from .poles import MAX_LENGTH

    return _value_or_off(
        text, "--pole-length", int, lambda v: 3 <= v <= MAX_LENGTH, f"an integer in [3, {MAX_LENGTH}] pixels"
    )


def parse_noise_gate(text: str) -> float | None:
    """``--noise-gate`` value: a noise level in grey-level steps, in (0, 1e6], or ``off`` (None)."""
    return _value_or_off(
        text, "--noise-gate", float, lambda v: 0 < v <= 1e6, "a noise level in (0, 1e6] grey-level steps"
    )


def add_noise_options(p: argparse.ArgumentParser) -> None:
    """``--noise-gate`` and ``--noise-scales`` (detect, evaluate, calibrate)."""
    p.add_argument(
        "--noise-gate",
        default=None,
        metavar="STEPS|off",
        help="real profile: white noise of the frames (grey-level steps) from which the evidence uses "
        "--noise-scales instead of --scales (default 2.5; off = never; docs/evaluation.md)",
    )
    p.add_argument(
        "--noise-scales",
        default=None,
        metavar="F,F,...",
        help="real profile: pyramid factors of the evidence while the noise gate is open (default 1,4)",
    )


def noise_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The detector fields set by ``--noise-gate`` / ``--noise-scales``."""
    out: dict[str, Any] = {}
    if args.noise_gate is not None:
        out["noise_gate"] = parse_noise_gate(args.noise_gate)
    if args.noise_scales is not None:
        out["noise_scales"] = parse_scales(args.noise_scales, "--noise-scales")
    return out


def parse_clutter_alpha(text: str) -> float | None:
    """``--clutter-alpha`` value: a learning rate, or ``off`` (None)."""
    from .clutter import MIN_ALPHA

    return _value_or_off(
        text, "--clutter-alpha", float, lambda v: MIN_ALPHA <= v <= 1, f"a number in [{MIN_ALPHA:g}, 1]"
    )


def parse_confirm(text: str) -> tuple[int, int] | dict[str, tuple[int, int]]:
    """``--confirm`` value: ``M/N`` for every rule, or ``RULE=M/N[,RULE=M/N…]`` (the rules left out keep
    their defaults; checked by :class:`~skysentry.detect.DetectorConfig`)."""
    from ..errors import InvalidValueError

    def pair(part: str) -> tuple[int, int]:
        try:
            m, n = (int(x) for x in part.split("/"))
        except ValueError:
            raise InvalidValueError(
                f"--confirm: expected M/N (e.g. 2/3) or RULE=M/N,… (e.g. isd=2/3,greedy1=1/1), got '{text}'"
            ) from None
        return m, n

    if "=" not in text:
        return pair(text)
    out: dict[str, tuple[int, int]] = {}
    for part in text.split(","):
        rule, sep, value = part.partition("=")
        if not sep or not rule.strip():
            pair("")  # the error above
        out[rule.strip()] = pair(value)
    return out


def parse_scales(text: str, option: str = "--scales") -> tuple[int, ...]:
    """``--scales`` (or ``--noise-scales``) value ``1,2,4`` (checked by
    :class:`~skysentry.detect.DetectorConfig`)."""
    from ..errors import InvalidValueError

    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise InvalidValueError(f"{option}: expected integer factors like 1,2,4, got '{text}'") from None


#: detector options of the real profile only (field → option): given with ``--profile paper``
#: (or a paper-profile ``--config``) they are refused rather than silently ignored
REAL_ONLY_OPTIONS = {
    "motion": "--motion",
    "bank": "--bank",
    "clutter_alpha": "--clutter-alpha",
    "clutter_mode": "--clutter-mode",
    "clutter_register": "--clutter-register",
    "pool": "--pool",
    "defect_frames": "--defect-frames",
    "pole_length": "--pole-length",
    "confirm": "--confirm",
    "scales": "--scales",
    "noise_gate": "--noise-gate",
    "noise_scales": "--noise-scales",
}


def check_real_only(profile: str, given: Any) -> None:
    """InvalidValueError naming the first real-profile option among the fields ``given`` when the
    configuration's ``profile`` is ``'paper'`` (whose front end is seed 000's exactly)."""
    from ..errors import InvalidValueError

    if profile != "paper":
        return
    for field in given:
        if field in REAL_ONLY_OPTIONS:
            raise InvalidValueError(
                f"{REAL_ONLY_OPTIONS[field]}: an option of the real profile; the paper profile "
                "(seed 000 exactly) has no such stage (drop --profile paper)"
            )


def _build_config(args: argparse.Namespace) -> Any:
    import dataclasses

    from ..errors import InvalidValueError
    from .config import DetectorConfig

    cfg = DetectorConfig.load(args.config) if args.config else None
    over: dict[str, Any] = {}
    if args.profile is not None:
        over["profile"] = args.profile
    if args.motion is not None:
        over["motion"] = args.motion
    if args.bank is not None:
        over["bank"] = args.bank
    if args.clutter_alpha is not None:
        over["clutter_alpha"] = parse_clutter_alpha(args.clutter_alpha)
    if args.defect_frames is not None:
        over["defect_frames"] = parse_defect_frames(args.defect_frames)
    if args.pole_length is not None:
        over["pole_length"] = parse_pole_length(args.pole_length)
    if args.confirm is not None:
        over["confirm"] = parse_confirm(args.confirm)
    if args.scales is not None:
        over["scales"] = parse_scales(args.scales)
    over.update(noise_overrides(args))
    if args.polarity is not None:
        over["polarity"] = args.polarity
    if args.se is not None:
        over["se"] = args.se
    if args.patch is not None:
        over["patch"] = args.patch if args.patch in ("paper", "full") else load_patch_file(args.patch)
    for name in ("p_enter", "p_exit", "scale"):  # range-checked by argparse (skysentry._args)
        if getattr(args, name) is not None:
            over[name] = float(getattr(args, name))
    if args.p_stay is not None:
        over["p_stay"] = parse_p_stay(args.p_stay)
    th_file = None
    if getattr(args, "thresholds", None):
        from .thresholds_file import load_thresholds

        th_file = load_thresholds(args.thresholds)
        over["thresholds"] = th_file.detector_thresholds()
        args._thresholds_file = th_file
    if args.mask is not None:
        over["mask"] = _load_mask(args.mask)
    try:
        if args.threshold:
            # --threshold overrides single rules of --thresholds, --config or the profile's defaults
            base = over.get("thresholds")
            if base is None:
                base = (cfg if cfg is not None else DetectorConfig(**over)).thresholds
            over["thresholds"] = {**base, **dict(_threshold(t) for t in args.threshold)}
        if cfg is None:
            # a new configuration from the options, so that --profile resolves its own defaults
            cfg = DetectorConfig(**over)
        elif over:
            cfg = dataclasses.replace(cfg, **over)
    except InvalidValueError as exc:  # name the option, not the field
        opt = {
            "thresholds": "--threshold",
            "p_stay": "--p-stay",
            "scale": "--scale",
            "se": "--se",
            "polarity": "--polarity",
            "patch": "--patch",
            "clutter_alpha": "--clutter-alpha",
            "defect_frames": "--defect-frames",
            "pole_length": "--pole-length",
            "confirm": "--confirm",
            "profile": "--profile",
            "motion": "--motion",
            "bank": "--bank",
            "scales": "--scales",
            "noise_gate": "--noise-gate",
            "noise_scales": "--noise-scales",
        }
        msg = str(exc)
        head, _, rest = msg.partition(":")
        field = head.split("[", 1)[0]
        if field not in opt:
            raise
        # "se: …" → "--se: …"; "thresholds[isd]: …" → "--threshold isd: …"
        where = opt[field] + (f" {head[len(field) + 1 : -1]}" if head != field else "")
        if field == "patch" and args.patch not in (None, "paper", "full"):
            where = f"--patch {args.patch}"
        raise InvalidValueError(f"{where}:{rest}") from None
    if args.scale is not None and cfg.profile != "paper":
        raise InvalidValueError(
            "--scale: the measurement scale of the paper profile; the real profile's evidence is "
            "scale-free (add --profile paper)"
        )
    check_real_only(cfg.profile, over)
    if th_file is not None:
        import sys

        diff = th_file.check(cfg, polarity=cfg.polarity, force=getattr(args, "force_thresholds", False))
        if diff:
            print(
                f"skysentry: warning: --force-thresholds: {th_file.path} differs: {'; '.join(diff)}",
                file=sys.stderr,
            )
    return cfg


def source_fps(src: Path) -> float | None:
    """The frame rate of a source: its ``meta.json``'s ``fps`` (docs/datasets.md), else a video file's
    own (OpenCV), else None (a frames folder without meta.json)."""
    from ..video import source_meta

    v = source_meta(src).get("fps") if src.exists() else None
    if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
        return float(v)
    if src.is_file():
        import cv2

        cap = cv2.VideoCapture(str(src))
        f = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        cap.release()
        if math.isfinite(f) and f > 0:
            return f
    return None


def _warn_frame_rate(args: argparse.Namespace, cfg: Any, src: Path) -> None:
    """Warn (stderr) when the thresholds in use — a ``--thresholds`` file, or the shipped ones of the
    default real profile — were calibrated at frame rates far from the source's
    (:meth:`~skysentry.detect.thresholds_file.ThresholdsFile.frame_rate_mismatch`)."""
    import sys

    from .thresholds_file import thresholds_in_use

    th_file = thresholds_in_use(getattr(args, "_thresholds_file", None), cfg)
    msg = th_file.frame_rate_mismatch(source_fps(src)) if th_file is not None else None
    if msg:
        print(f"skysentry: warning: {msg}", file=sys.stderr)


def run_detect(args: argparse.Namespace) -> int:
    from .._io import atomic_open, atomic_path, commit_outputs, progress
    from ..errors import DtypeError, InputError, InvalidValueError, ShapeError
    from ..video import frame_count, read_frames
    from .detector import Detector

    src = Path(args.input)
    if args.polarity is None and not args.config:
        # a sequence's meta.json says whether its targets are dark or bright (a white-hot thermal
        # camera: bright), as `evaluate` reads it per sequence
        from ..video import source_meta

        pol = source_meta(src).get("polarity") if src.exists() else None
        if pol is not None:
            if pol not in ("dark", "bright", "both"):
                raise InputError(
                    f"{src}: its meta.json's polarity must be 'dark', 'bright' or 'both', got {pol!r}"
                )
            args.polarity = pol
            print(f"polarity: {pol} (meta.json)")
    cfg = _build_config(args)
    if not src.exists():
        raise InputError(f"{src}: no such file or folder")
    if args.sky == "auto" and cfg.mask is None:
        import dataclasses

        from .sky import (
            floors_for_profile,
            ground_option_for_profile,
            resolve_ground_prior,
            sensor_of_source,
            sky_mask_for_source,
        )

        option = ground_option_for_profile(args.sky_ground, cfg.profile)
        ground = resolve_ground_prior(option, sensor_of_source(src) if option == "auto" else None)
        # None when no sampled frame has ground
        sky = sky_mask_for_source(src, margin=4, ground=ground, **floors_for_profile(cfg.profile))
        if sky is not None:
            cfg = dataclasses.replace(cfg, mask=sky)
            print(f"sky mask: automatic, {100.0 * float(sky.mean()):.1f} % of the frame searched")
    total = frame_count(src)
    frames = read_frames(src)
    extras = _Extras(args, src, cfg)
    det: Detector | None = None
    rows: list[tuple[Any, ...]] = []
    decls: list[tuple[Any, ...]] = []
    first: dict[str, Any] = {}
    coarse_frames = 0  # frames whose evidence used the noise scales (real profile, noise gate)
    noise: float | None = None  # the noise gate's last running estimate
    with commit_outputs():  # all of --stats, --detections, --plot, --save-config, --record, --aot, or none
        try:
            for frame in progress(
                frames, total=total, desc="detect", unit="frame", enable=False if args.no_progress else None
            ):
                try:
                    if det is None:
                        det = Detector(frame.shape, cfg)
                    r = det.step(frame)
                except (InvalidValueError, ShapeError, DtypeError) as exc:  # name the input and the frame
                    raise type(exc)(f"{src}: frame {len(rows)}: {exc}") from None
                rows.append(
                    (r.frame, r.greedy1, *r.greedy1_peak, r.greedy2, *r.greedy2_peak, r.isd, r.isd_log10)
                )
                for d in r.declarations:
                    decls.append((d.frame, d.rule, d.row, d.col, d.statistic))
                    first.setdefault(d.rule, d)
                coarse_frames += bool(r.coarse)
                noise = r.noise_sigma
                extras.add(frame, r)
            if det is None:
                raise InputError(f"{src}: no frames")
            extras.close()
            # after the run (an input that fails mid-stream keeps its one error line)
            _warn_frame_rate(args, cfg, src)
        except BaseException:
            extras.abort()
            raise
        if args.stats:
            with atomic_open(args.stats, newline="", what="--stats") as fh:
                w = csv.writer(fh)
                w.writerow(STATS_COLUMNS)
                for row in rows:
                    w.writerow([f"{v:.17g}" if isinstance(v, float) else v for v in row])
        if args.detections:
            with atomic_open(args.detections, newline="", what="--detections") as fh:
                w = csv.writer(fh)
                w.writerow(DETECTION_COLUMNS)
                for d in decls:
                    w.writerow([f"{v:.17g}" if isinstance(v, float) else v for v in d])
        if args.plot:
            with atomic_path(args.plot, what="--plot") as tmp:
                plot_statistics(rows, cfg.thresholds, tmp)
        if args.save_config:
            with atomic_open(args.save_config, what="--save-config") as fh:
                fh.write(cfg.to_json() + "\n")
    print(f"frames: {len(rows)} ({det.shape[0]}x{det.shape[1]})")
    if noise is not None:
        scales = ",".join(map(str, cfg.noise_scales))
        print(
            f"noise: {noise:.2f} grey-level steps (gate {cfg.noise_gate:g}); evidence scales {scales} in "
            f"{coarse_frames} of {len(rows)} frames"
        )
    from .config import RULES

    if not any(rule in cfg.thresholds for rule in RULES):
        # the shipped thresholds hold only for the configuration they were calibrated for
        print(
            "no thresholds: no rule declares (the shipped thresholds are for the default real-video "
            "configuration; make a file with `skysentry calibrate DATASET --far R --out FILE` and the same "
            "options, then pass --thresholds FILE, or give --threshold RULE=H); the statistics are in --stats"
        )
    for rule in RULES:
        if rule not in cfg.thresholds:
            continue
        d = first.get(rule)
        if d is None:
            print(f"{rule}: no declaration (threshold {cfg.thresholds[rule]:g})")
        else:
            print(
                f"{rule}: first declaration at frame {d.frame}, pixel ({d.row}, {d.col}), statistic {d.statistic:.6g}"
            )
    return 0


class _Extras:
    """``--record`` and ``--aot`` (skysentry.onboard.record, skysentry.onboard.aot), written atomically."""

    def __init__(self, args: argparse.Namespace, src: Path, cfg: Any) -> None:
        self.recorder: Any = None
        self.aot: Any = None
        self.names: list[str] | None = None
        self.k = 0
        if args.record:
            from ..onboard.record import DetectionRecorder

            fps = source_fps(src) or 10.0
            self.recorder = DetectionRecorder(
                args.record, fps=fps, se=cfg.se, thresholds=cfg.thresholds, fourcc=args.record_fourcc
            )
        if args.aot:
            from ..errors import InvalidValueError
            from ..onboard.aot import AotWriter
            from ..onboard.record import DeclarationTracks, se_size
            from .config import RULES

            rule = args.aot_rule or next((r for r in RULES if r in cfg.thresholds), None)
            if rule is None or rule not in cfg.thresholds:
                raise InvalidValueError(f"--aot-rule: no threshold is set for {rule!r}, so it never declares")
            self.rule = rule
            self.aot = AotWriter(args.aot)
            self.tracks = DeclarationTracks()
            self.box = se_size(cfg.se)
            if src.is_dir():
                from ..video import image_files

                self.names = [p.name for p in image_files(src)]

    def add(self, frame: Any, r: Any) -> None:
        if self.recorder is not None:
            self.recorder.write(frame, r)
        if self.aot is not None:
            from ..onboard.aot import aot_score, detection_entry

            dets = []
            for d in r.declarations:
                if d.rule == self.rule:
                    tid = self.tracks.assign(d.frame, d.row, d.col)
                    score = aot_score(d.rule, d.statistic)
                    dets.append(detection_entry(tid, d.col, d.row, self.box[1], self.box[0], score))
            name = self.names[self.k] if self.names is not None else f"frame{self.k:06d}.png"
            self.aot.add(name, dets)
        self.k += 1

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        if self.aot is not None:
            self.aot.close()

    def abort(self) -> None:
        if self.recorder is not None:
            self.recorder.abort()
        if self.aot is not None:
            self.aot.abort()


def plot_statistics(rows: list[tuple[Any, ...]], thresholds: dict[str, float], path: Path) -> None:
    """Fig. 5-style plot: Greedy 1 and Greedy 2 statistics (top), ISD as −log10 X̂^{N+1} (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    a = np.array([[r[0], r[1], r[4], r[8]] for r in rows], dtype=float)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
    ax1.plot(a[:, 0], a[:, 1], label="Greedy rule 1: max X̂ⁱ", color="tab:blue")
    ax1.plot(a[:, 0], a[:, 2], label="Greedy rule 2: max ζⁱ", color="tab:orange")
    for rule, color in (("greedy1", "tab:blue"), ("greedy2", "tab:orange")):
        if rule in thresholds:
            ax1.axhline(
                thresholds[rule], color=color, ls="--", lw=1, label=f"h ({rule}) = {thresholds[rule]:g}"
            )
    ax1.set_ylabel("test statistic")
    ax1.legend(loc="upper left", fontsize=8)
    ax2.plot(a[:, 0], a[:, 3], label="ISD: −log10 X̂ᴺ⁺¹", color="tab:green")
    if "isd_log10" in thresholds:
        ax2.axhline(
            thresholds["isd_log10"],
            color="tab:green",
            ls="--",
            lw=1,
            label=f"h = {thresholds['isd_log10']:g}",
        )
    if "isd" in thresholds and thresholds["isd"] < 1:
        h = -math.log10(1 - thresholds["isd"])
        ax2.axhline(h, color="tab:red", ls=":", lw=1, label=f"h (isd) = {thresholds['isd']:g}")
    ax2.set_ylabel("−log10 X̂ᴺ⁺¹")
    ax2.set_xlabel("frame k")
    ax2.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
