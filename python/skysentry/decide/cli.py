"""Sub-commands of the decide stage: ``skysentry thresholds`` and ``skysentry decide``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

__all__ = ["register"]


from .._args import check_grid, check_pair, finite_float, int_range, output_path, plot_path, positive_float

_POS = positive_float()
_NONNEG = finite_float(0.0)
_FINITE = finite_float()
# physical ranges of the threshold inputs: beyond them the derivation of Section V overflows or
# divides by a vanishing step somewhere inside, and the error could no longer name the option
_FOCAL = positive_float(1e6)  # px
_DT = finite_float(1e-4, 60.0)  # s: a camera's sampling interval
_SPEED = positive_float(1000.0)  # m/s
_SIZE = positive_float(1000.0)  # m
_SEPARATION = finite_float(0.0, 1e5)  # m
_SECONDS = positive_float(3600.0)
_ROUND = finite_float(0.0, 1000.0)
_LARGE = positive_float(1e6)
_EXPONENT = finite_float(0.0, 10.0)
_HORIZON = int_range(3, 100_000)  # a quadratic fit needs three samples


def _speed(text: str) -> float | None:
    if text.lower() in ("curve", "none"):
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a speed in m/s or 'curve', got {text!r}") from None
    return _SPEED(str(v))


def _add_threshold_args(p: argparse.ArgumentParser) -> None:
    from .thresholds import ThresholdInputs

    d = ThresholdInputs()
    g = p.add_argument_group("threshold inputs (defaults: the paper's)")
    g.add_argument("--focal-px", type=_FOCAL, default=d.focal_px, help="focal length f [px] (%(default)s)")
    g.add_argument("--dt", type=_DT, default=d.dt, help="sampling interval Δt [s] (%(default)s)")
    g.add_argument("--own-speed", type=_SPEED, nargs=2, metavar=("MIN", "MAX"), default=list(d.own_speed),
                   help="own-craft speed range [m/s] (17 23)")
    g.add_argument("--size-sweep", type=_FINITE, nargs=3, metavar=("START", "STEP", "STOP"),
                   default=list(d.size_sweep), help="intruder size sweep R [m] (0.5 0.5 80)")
    g.add_argument("--uav-size", type=_SIZE, default=d.uav.size_min, help="UAV design size R [m] (%(default)s)")
    g.add_argument("--uav-speed", type=_speed, default=d.uav.speed_max,
                   help="UAV max speed [m/s] or 'curve' (default: curve = 40)")
    g.add_argument("--uav-separation", type=_SEPARATION, default=d.uav.separation, help="UAV separation [m] (%(default)s)")
    g.add_argument("--ga-size", type=_SIZE, default=d.ga.size_min, help="GA design size R [m] (%(default)s)")
    g.add_argument("--ga-speed", type=_speed, default=d.ga.speed_max, help="GA max speed [m/s] or 'curve' (%(default)s)")
    g.add_argument("--ga-separation", type=_SEPARATION, default=d.ga.separation, help="GA separation [m] (%(default)s)")
    g.add_argument("--turn-time", type=_SECONDS, default=d.turn_time, help="90° turn time [s] (%(default)s)")
    g.add_argument("--t-cdec-round", type=_ROUND, default=d.t_cdec_round,
                   help="rounding step of the t_Cdec increments [s], 0 = none (%(default)s)")
    g.add_argument("--s-lim0-round", type=_ROUND, default=d.s_lim0_round,
                   help="S_LIM0 rounded down to this step, 0 = none (%(default)s)")
    g.add_argument("--cpa-c", type=_LARGE, default=d.cpa_c, help="CPA_C of eq. (10) (%(default)s)")
    g.add_argument("--cpa-c-modified", type=_LARGE, default=d.cpa_c_modified,
                   help="CPA_C of the modified rule (%(default)s)")
    g.add_argument("--horizon", type=_HORIZON, default=d.horizon, help="fit horizon N (%(default)s)")
    g.add_argument("--t-xdel-t0", type=_SECONDS, default=d.t_xdel_t0, help="t_TC of the t_xdel computation [s] (%(default)s)")
    for name, val in (("alpha-grid", d.alpha_grid), ("beta-grid", d.beta_grid),
                      ("kb-alpha-grid", d.kb_alpha_grid), ("kb-beta-grid", d.kb_beta_grid)):
        g.add_argument(f"--{name}", type=_FINITE, nargs=3, metavar=("START", "STEP", "STOP"), default=list(val),
                       help=f"angle grid [deg] ({' '.join(str(x) for x in val)})")
    g.add_argument("--kb-own-speeds", type=_SPEED, nargs="*", default=list(d.kb_own_speeds),
                   help="own speeds of the k_b range sweep [m/s] (20; none = --own-speed)")
    g.add_argument("--kb-exponent", type=_EXPONENT, default=d.kb_exponent, help="exponent of eq. (7) (%(default)s)")
    g.add_argument("--r-max", type=_LARGE, default=None, help="override max(r) of eq. (9) (paper: 0.766)")
    g.add_argument("--kb-max", type=_LARGE, default=None, help="override the upper end of the k_b range")


#: ThresholdInputs fields whose option is not ``--`` + the field name with dashes
_FIELD_OPTIONS = {
    "uav.size_min": "--uav-size",
    "uav.speed_max": "--uav-speed",
    "uav.separation": "--uav-separation",
    "ga.size_min": "--ga-size",
    "ga.speed_max": "--ga-speed",
    "ga.separation": "--ga-separation",
}


def _option_error(exc: Exception, *, derived: bool) -> Exception:
    """An error of the threshold inputs, worded for the command line: a check of one input that names
    its field (``kb_exponent: …``) names its option instead (``--kb-exponent: …``); an error of the
    derivation itself (``derived``: eq. (10) without a solution, S_LIM0 rounded to 0 — inputs valid
    one by one, their combination not) says so before the derivation's own message."""
    import dataclasses

    from ..errors import InvalidValueError
    from .thresholds import ThresholdInputs

    name, sep, rest = str(exc).partition(": ")
    fields = {f.name for f in dataclasses.fields(ThresholdInputs)}
    option = _FIELD_OPTIONS.get(name) or (f"--{name.replace('_', '-')}" if name in fields else None)
    if sep and option is not None and not derived:
        return InvalidValueError(f"{option}: {rest}")
    return InvalidValueError(f"the threshold inputs have no solution: {exc}")


def _inputs_from_args(a: argparse.Namespace) -> Any:
    from .thresholds import IntruderClass, ThresholdInputs

    check_pair("--own-speed", a.own_speed)
    check_grid("--size-sweep", a.size_sweep, positive=True)
    for name in ("alpha-grid", "beta-grid", "kb-alpha-grid", "kb-beta-grid"):
        check_grid(f"--{name}", getattr(a, name.replace("-", "_")))
    return ThresholdInputs(
        focal_px=a.focal_px,
        dt=a.dt,
        own_speed=(a.own_speed[0], a.own_speed[1]),
        size_sweep=tuple(a.size_sweep),
        uav=IntruderClass(a.uav_size, a.uav_speed, a.uav_separation),
        ga=IntruderClass(a.ga_size, a.ga_speed, a.ga_separation),
        turn_time=a.turn_time,
        t_cdec_round=a.t_cdec_round,
        s_lim0_round=a.s_lim0_round,
        cpa_c=a.cpa_c,
        cpa_c_modified=a.cpa_c_modified,
        horizon=a.horizon,
        t_xdel_t0=a.t_xdel_t0,
        alpha_grid=tuple(a.alpha_grid),
        beta_grid=tuple(a.beta_grid),
        kb_alpha_grid=tuple(a.kb_alpha_grid),
        kb_beta_grid=tuple(a.kb_beta_grid),
        kb_own_speeds=tuple(a.kb_own_speeds),
        kb_exponent=a.kb_exponent,
        r_max=a.r_max,
        kb_max=a.kb_max,
    )


def _cmd_thresholds(a: argparse.Namespace) -> int:
    from .._io import atomic_open
    from ..errors import InvalidValueError
    from .thresholds import derive_thresholds

    inputs = _inputs_from_args(a)
    try:
        inputs.validate()
    except InvalidValueError as exc:
        raise _option_error(exc, derived=False) from None
    try:
        th = derive_thresholds(inputs)
    except InvalidValueError as exc:
        # the inputs are each valid (above): what fails is their combination, or a derived quantity
        raise _option_error(exc, derived=True) from None
    text = th.to_json(indent=2) if a.json else th.table()
    if a.out:
        with atomic_open(a.out, "w") as fh:
            fh.write(text + "\n")
    else:
        print(text)
    return 0


def _add_decision_args(p: argparse.ArgumentParser) -> None:
    from .decider import SIZE_RATES, SIZE_RULES, X_LIM_RULES, DecisionConfig

    d = DecisionConfig()
    g = p.add_argument_group(
        "decision configuration (defaults: the paper's Section VI campaign)"
    )
    g.add_argument("--focal-px", type=_POS, default=d.focal_px, help="focal length [px] (%(default)s)")
    g.add_argument("--horizon", type=_HORIZON, default=d.horizon, help="fit horizon N (%(default)s)")
    g.add_argument("--s-lim0", type=_POS, default=d.s_lim0, help="S_LIM0 [px/s] (%(default)s)")
    g.add_argument("--sqrt-kfrv0-min", type=_POS, default=None, help="min √(k f R_V0) (default √(f·0.5/63))")
    g.add_argument("--rule", choices=X_LIM_RULES, default=d.x_lim_rule, help="x_LIM rule (%(default)s)")
    g.add_argument("--cpa-c", type=_POS, default=d.cpa_c, help="CPA_C (%(default)s)")
    g.add_argument("--r-max", type=_POS, default=None, help="max(r) for --rule original (paper: 0.766)")
    g.add_argument("--x-lim", type=_POS, default=None, help="fixed x_LIM [px/s] for --rule fixed")
    g.add_argument("--kb-exponent", type=_EXPONENT, default=d.kb_exponent, help="exponent of eq. (7) (%(default)s)")
    g.add_argument("--no-kb", action="store_true", help="use k_b = 1 (no scaling of the limits)")
    g.add_argument("--fixed-s-lim", type=_POS, default=None, help="fixed S_LIM [px/s]")
    g.add_argument("--size-rule", choices=SIZE_RULES, default=d.size_rule, help="size rates needed for C (%(default)s)")
    g.add_argument("--max-gap", type=_POS, default=None, help="reset the fit after a gap longer than this [s]")
    g.add_argument(
        "--size-rates",
        choices=SIZE_RATES,
        default=d.size_rates,
        help="size rates compared with S_LIM: the image rates as the paper, corrected for perspective, or the "
        "smaller of the two (%(default)s)",
    )


def _config_from_args(a: argparse.Namespace) -> Any:
    from .decider import DecisionConfig

    return DecisionConfig(
        focal_px=a.focal_px,
        horizon=a.horizon,
        s_lim0=a.s_lim0,
        sqrt_kfrv0_min=a.sqrt_kfrv0_min,
        x_lim_rule=a.rule,
        cpa_c=a.cpa_c,
        r_max=a.r_max,
        x_lim=a.x_lim,
        kb_exponent=a.kb_exponent,
        use_kb=not a.no_kb,
        fixed_s_lim=a.fixed_s_lim,
        size_rule=a.size_rule,
        max_gap=a.max_gap,
        size_rates=a.size_rates,
    )


def _fmt(v: float) -> str:
    return "–" if not math.isfinite(v) else f"{v:.4g}"  # (no value yet: the fit needs N samples)


def _cmd_decide(a: argparse.Namespace) -> int:
    from .._io import commit_outputs
    from ..errors import InvalidValueError
    from .decider import decide_track
    from .io import read_track_csv

    cfg = _config_from_args(a)
    cfg.validate()
    tr = read_track_csv(a.track)
    try:
        tl = decide_track(tr["t"], tr["x"], tr["y"], tr["sx"], tr["sy"], config=cfg)
    except InvalidValueError as exc:  # a bad value in the file: name the file
        raise InvalidValueError(f"{a.track}: {exc}") from None
    with commit_outputs():  # --out, its .config.json and --plot together, or none
        if a.out:
            tl.to_csv(a.out)
        if a.plot:
            from .plot import plot_timeline

            plot_timeline(tl, a.plot, title=str(a.track))
    if a.json:
        from .._io import json_ready

        # strict JSON: a rate not yet fitted (the first N − 1 samples) is null, never a bare NaN token
        doc = {"first_decision": tl.first_decision, "config": cfg.to_dict(), "rows": tl.rows()}
        json.dump(json_ready(doc), sys.stdout, allow_nan=False)
        print()
        return 0
    if not a.quiet:
        cols = ("t", "dx", "dy", "dsx", "dsy", "x_lim", "s_lim", "t_tc", "cpa_x", "cpa_y")
        print(" ".join(f"{c:>9}" for c in cols) + "  state")
        names = tl.state_names
        for i in range(len(tl)):
            print(" ".join(f"{_fmt(float(tl[c][i])):>9}" for c in cols) + f"  {names[i]}")
    fd = tl.first_decision
    print(f"first decision: {fd[1]} at t = {fd[0]:.4f} s" if fd else "first decision: undecided")
    return 0


def register(subparsers: Any) -> None:
    """Add ``thresholds`` and ``decide`` to the ``skysentry`` command line."""
    p = subparsers.add_parser(
        "thresholds",
        help="derive the decision thresholds of Bauer et al. Section V",
        description="Threshold selection of Section V (steps 1-6): every intermediate with its equation.",
    )
    _add_threshold_args(p)
    p.add_argument("--json", action="store_true", help="print JSON (keys named after the paper's symbols)")
    p.add_argument("--out", type=output_path, help="write to this file (atomically) instead of stdout")
    p.set_defaults(func=_cmd_thresholds)

    q = subparsers.add_parser(
        "decide",
        help="collision / non-collision decision over a track CSV (t,x,y,sx,sy)",
        description="Run the image-parameter decision over TRACK.csv and print the decision timeline.",
    )
    q.add_argument("track", help="CSV with columns t,x,y,sx,sy (s, px relative to the principal point, px)")
    _add_decision_args(q)
    q.add_argument("--out", type=output_path, help="write the timeline CSV here (atomically; config saved beside it)")
    q.add_argument("--plot", type=plot_path, help="draw the rates and limits (like Figs. 10-11) to this image file")
    q.add_argument("--json", action="store_true", help="print the timeline as JSON")
    q.add_argument("--quiet", action="store_true", help="print only the first decision")
    q.set_defaults(func=_cmd_decide)


