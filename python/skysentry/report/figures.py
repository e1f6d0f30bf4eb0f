"""Figures for the closed-loop report; each takes plain numpy arrays and returns a matplotlib Figure.

The figures are built with :class:`matplotlib.figure.Figure` directly (no ``pyplot``), so they hold no
global state, need no display and can be made from worker processes. Embed them with
:meth:`skysentry.report.Report.figure` or save them with ``fig.savefig``.

Positions are in the earth frame NED (north, east, down) in metres, as the simulator uses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from numpy.typing import ArrayLike, NDArray

from .._numbers import real_number
from ..errors import InvalidValueError, ShapeError

__all__ = [
    "NMAC_HORIZONTAL_M",
    "NMAC_VERTICAL_M",
    "plot_decision_vs_cpa",
    "plot_detection_ranges",
    "plot_detection_statistics",
    "plot_encounter_views",
    "plot_frame_with_detection",
    "plot_image_parameters",
]

#: NMAC cylinder: 500 ft horizontal radius, ±100 ft vertical (issue 4, item 5).
NMAC_HORIZONTAL_M = 500 * 0.3048
NMAC_VERTICAL_M = 100 * 0.3048

_PARAM_KEYS = ("x", "y", "sx", "sy")
_PARAM_LABELS = {"x": "x", "y": "y", "sx": "S_x", "sy": "S_y"}


def _track(name: str, a: ArrayLike | None, n: int | None = None) -> NDArray[np.float64] | None:
    if a is None:
        return None
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise ShapeError(f"{name} must have shape (n, 3) (north, east, down), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ShapeError(f"{name} must have {n} rows like its partner track, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InvalidValueError(f"{name} contains NaN or infinite values")
    return arr


def _series(name: str, a: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise ShapeError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if n is not None and arr.size != n:
        raise ShapeError(f"{name} must have {n} samples like the time axis, got {arr.size}")
    return arr


def _closest(own: NDArray[np.float64], intr: NDArray[np.float64]) -> tuple[int, float]:
    d = np.linalg.norm(own - intr, axis=1)
    i = int(np.argmin(d))
    return i, float(d[i])


def plot_encounter_views(
    own: ArrayLike,
    intruder: ArrayLike,
    *,
    own_avoid: ArrayLike | None = None,
    intruder_avoid: ArrayLike | None = None,
    decision_index: int | None = None,
    title: str | None = None,
) -> Figure:
    """Top and side views of the encounter, without and (optionally) with avoidance.

    Parameters
    ----------
    own, intruder : array (n, 3)
        NED positions (m) of the own craft and the intruder at common sample times, without avoidance.
    own_avoid, intruder_avoid : array (m, 3), optional
        The same with avoidance flown (``intruder_avoid`` defaults to ``intruder`` when lengths match).
    decision_index : int, optional
        Sample index (of the avoidance run) at which the decision was made; marked on the own track.
    title : str, optional
        Figure title.

    Returns
    -------
    Figure
        Left: top view (east → right, north ↑, equal scale). Right: side view, altitude against the
        distance along the own craft's initial horizontal track. The closest approach of each run is
        joined by a dotted line and labelled with its separation.
    """
    own_a = _track("own", own)
    assert own_a is not None
    intr_a = _track("intruder", intruder, own_a.shape[0])
    assert intr_a is not None
    own_b = _track("own_avoid", own_avoid)
    intr_b: NDArray[np.float64] | None = None
    if own_b is not None:
        if intruder_avoid is None:
            if own_b.shape[0] != intr_a.shape[0]:
                raise ShapeError(
                    "intruder_avoid is required when own_avoid has a different length from intruder"
                )
            intr_b = intr_a
        else:
            intr_b = _track("intruder_avoid", intruder_avoid, own_b.shape[0])
    elif intruder_avoid is not None:
        raise InvalidValueError("intruder_avoid given without own_avoid")
    if decision_index is not None:
        ref_len = own_b.shape[0] if own_b is not None else own_a.shape[0]
        if isinstance(decision_index, bool) or not isinstance(decision_index, int | np.integer):
            raise InvalidValueError(f"decision_index must be an integer, got {decision_index!r}")
        if not 0 <= decision_index < ref_len:
            raise InvalidValueError(
                f"decision_index = {decision_index} is outside the track (0..{ref_len - 1})"
            )

    # along-track axis: the own craft's initial horizontal direction
    d = own_a[min(1, own_a.shape[0] - 1), :2] - own_a[0, :2]
    if np.linalg.norm(d) < 1e-9:
        d = own_a[-1, :2] - own_a[0, :2]
    u = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])

    def along(p: NDArray[np.float64]) -> NDArray[np.float64]:
        return (p[:, :2] - own_a[0, :2]) @ u

    fig = Figure(figsize=(11.0, 4.6), layout="constrained")
    top, side = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.2]})
    runs = [("no avoidance", own_a, intr_a, "tab:gray", "--")]
    if own_b is not None and intr_b is not None:
        runs.append(("with avoidance", own_b, intr_b, "tab:blue", "-"))
    top.plot(intr_a[:, 1], intr_a[:, 0], color="tab:red", lw=1.6, label="intruder")
    side.plot(along(intr_a), -intr_a[:, 2], color="tab:red", lw=1.6, label="intruder")
    same_intruder = intr_b is None or (intr_b.shape == intr_a.shape and np.allclose(intr_b, intr_a))
    if intr_b is not None and not same_intruder:
        top.plot(intr_b[:, 1], intr_b[:, 0], color="tab:red", lw=1.0, ls=":")
        side.plot(along(intr_b), -intr_b[:, 2], color="tab:red", lw=1.0, ls=":")
    for label, o, i, colour, ls in runs:
        k, sep = _closest(o, i)
        top.plot(o[:, 1], o[:, 0], color=colour, ls=ls, lw=1.6, label=f"own, {label}")
        side.plot(along(o), -o[:, 2], color=colour, ls=ls, lw=1.6, label=f"own, {label}")
        east, north = (o[k, 1], i[k, 1]), (o[k, 0], i[k, 0])
        top.plot(east, north, color=colour, ls=":", lw=1.0)
        top.annotate(
            f"min sep {sep:.0f} m",
            (float(np.mean(east)), float(np.mean(north))),
            textcoords="offset points",
            xytext=(6, -12 if colour == "tab:blue" else 6),
            fontsize=8,
            color=colour,
        )
        side.plot(
            [float(along(o[k : k + 1])[0]), float(along(i[k : k + 1])[0])],
            [-o[k, 2], -i[k, 2]],
            color=colour,
            ls=":",
        )
    for ax, xs, ys in ((top, own_a[0, 1], own_a[0, 0]), (side, 0.0, -own_a[0, 2])):
        ax.plot([xs], [ys], "o", color="k", ms=4)
    top.plot([intr_a[0, 1]], [intr_a[0, 0]], "o", color="tab:red", ms=4)
    side.plot(along(intr_a[:1]), [-intr_a[0, 2]], "o", color="tab:red", ms=4)
    if decision_index is not None:
        o = own_b if own_b is not None else own_a
        top.plot(
            [o[decision_index, 1]], [o[decision_index, 0]], "*", color="tab:orange", ms=12, label="decision"
        )
        side.plot(
            along(o[decision_index : decision_index + 1]),
            [-o[decision_index, 2]],
            "*",
            color="tab:orange",
            ms=12,
        )
    top.set_xlabel("east [m]")
    top.set_ylabel("north [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.set_title("top view")
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8, loc="best")
    side.set_xlabel("distance along own initial track [m]")
    side.set_ylabel("altitude [m]")
    side.set_title("side view")
    side.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def _display(
    frame: NDArray[Any], display_range: tuple[float, float] | None
) -> tuple[NDArray[Any], float, float]:
    img = np.asarray(frame)
    if img.ndim == 3 and img.shape[2] == 3:
        img = img[..., ::-1]  # BGR (OpenCV) → RGB
    elif img.ndim != 2:
        raise ShapeError(f"frame must be 2-D (grey) or (H, W, 3) (BGR), got shape {img.shape}")
    if img.size == 0:
        raise ShapeError("frame must not be empty")
    if display_range is None:
        if img.dtype == np.uint8:
            lo, hi = 0.0, 255.0
        else:
            lo, hi = float(np.nanmin(img)), float(np.nanmax(img))
            if hi <= lo:
                hi = lo + 1.0
    else:
        lo, hi = (float(v) for v in display_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise InvalidValueError(f"display_range must be (lo, hi) with lo < hi, got {display_range!r}")
    return img, lo, hi


def plot_frame_with_detection(
    frame: ArrayLike,
    *,
    row: float,
    col: float,
    box: Sequence[float] | None = None,
    zoom: int = 20,
    display_range: tuple[float, float] | None = None,
    title: str | None = None,
) -> Figure:
    """A camera frame with the detection marked and a zoomed inset around it.

    Parameters
    ----------
    frame : array (H, W) grey or (H, W, 3) BGR
        The camera frame.
    row, col : float
        The detection (declared pixel), marked by a circle on the frame.
    box : (x, y, S_x, S_y), optional
        Measured centroid and sizes (pixel frame: x = column, y = row) drawn as a rectangle and a cross
        in the inset.
    zoom : int
        Half-size in pixels of the inset's region (≥ 2).
    display_range : (lo, hi), optional
        Grey levels mapped to black and white; default the dtype range for uint8, else the frame's
        min/max.
    title : str, optional
        Axes title.
    """
    img, lo, hi = _display(np.asarray(frame), display_range)
    h, w = img.shape[:2]
    for name, v, n in (("row", row, h), ("col", col, w)):
        if (x := real_number(v)) is None or not math.isfinite(x):
            raise InvalidValueError(f"{name} must be a finite number, got {v!r}")
        if not -0.5 <= float(v) < n - 0.5:
            raise InvalidValueError(f"{name} = {v} is outside the frame (size {n})")
    if isinstance(zoom, bool) or not isinstance(zoom, int | np.integer) or zoom < 2:
        raise InvalidValueError(f"zoom must be an integer >= 2, got {zoom!r}")
    if box is not None:
        if len(box) != 4 or not all(math.isfinite(float(v)) for v in box):
            raise InvalidValueError(f"box must be (x, y, S_x, S_y) with finite values, got {box!r}")
    aspect = h / w
    fig = Figure(figsize=(9.0, max(3.0, 9.0 * aspect * 0.9)), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    kw: dict[str, Any] = {"vmin": lo, "vmax": hi, "interpolation": "nearest"}
    if img.ndim == 2:
        kw["cmap"] = "gray"
    else:
        img = np.clip((img.astype(np.float64) - lo) / (hi - lo), 0.0, 1.0)
        kw = {"interpolation": "nearest"}
    ax.imshow(img, **kw)
    r_mark = max(6.0, 0.02 * max(h, w))
    ax.add_patch(
        Rectangle((col - r_mark, row - r_mark), 2 * r_mark, 2 * r_mark, fill=False, ec="tab:red", lw=1.2)
    )
    ax.set_xlabel("column [px]")
    ax.set_ylabel("row [px]")
    if title:
        ax.set_title(title)
    # inset zoom, placed in the quadrant away from the detection
    left = col > w / 2
    low = row < h / 2
    ins = ax.inset_axes((0.02 if left else 0.6, 0.6 if not low else 0.02, 0.38, 0.38))
    r0, r1 = int(max(math.floor(row) - zoom, 0)), int(min(math.floor(row) + zoom + 1, h))
    c0, c1 = int(max(math.floor(col) - zoom, 0)), int(min(math.floor(col) + zoom + 1, w))
    crop = img[r0:r1, c0:c1]
    ins.imshow(crop, extent=(c0 - 0.5, c1 - 0.5, r1 - 0.5, r0 - 0.5), **kw)
    ins.plot([col], [row], "o", mfc="none", mec="tab:red", ms=10)
    if box is not None:
        bx, by, bsx, bsy = (float(v) for v in box)
        ins.add_patch(Rectangle((bx - bsx / 2, by - bsy / 2), bsx, bsy, fill=False, ec="tab:green", lw=1.2))
        ins.plot([bx], [by], "+", color="tab:green", ms=10)
    ins.set_xticks([])
    ins.set_yticks([])
    for spine in ins.spines.values():
        spine.set_edgecolor("tab:red")
    ax.indicate_inset_zoom(ins, edgecolor="tab:red")
    return fig


def plot_detection_statistics(
    t: ArrayLike,
    statistics: Mapping[str, ArrayLike],
    *,
    thresholds: Mapping[str, float] | None = None,
    declarations: Mapping[str, float] | None = None,
    log_scale: Sequence[str] = (),
    xlabel: str = "time [s]",
    title: str | None = None,
) -> Figure:
    """The detection statistics against time (one panel each), with thresholds and first declarations.

    Parameters
    ----------
    t : array (n,)
        Time (or frame) of each sample.
    statistics : mapping name → array (n,)
        E.g. ``{"greedy1": ..., "greedy2": ..., "isd_log10": ...}`` (seed 000, eqs. (8), (9) and ISD).
    thresholds : mapping name → float, optional
        Threshold of each statistic, drawn as a dashed line.
    declarations : mapping name → float, optional
        Time of the first declaration by each rule, drawn as a vertical line.
    log_scale : sequence of str
        Statistics drawn on a log y-axis.
    """
    tt = _series("t", t)
    if not statistics:
        raise InvalidValueError("statistics must contain at least one series")
    thresholds = dict(thresholds or {})
    declarations = dict(declarations or {})
    for name in list(thresholds) + list(declarations) + list(log_scale):
        if name not in statistics:
            raise InvalidValueError(f"{name!r} is not one of the statistics ({', '.join(statistics)})")
    n = len(statistics)
    fig = Figure(figsize=(9.0, 1.0 + 2.0 * n), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, values) in zip(axes, statistics.items(), strict=True):
        v = _series(f"statistics[{name!r}]", values, tt.size)
        ax.plot(tt, v, lw=1.2, color="tab:blue", label=name)
        if name in thresholds:
            h = float(thresholds[name])
            ax.axhline(h, color="tab:red", ls="--", lw=1.0, label=f"threshold {h:.4g}")
        if (
            name in declarations
            and declarations[name] is not None
            and math.isfinite(float(declarations[name]))
        ):
            td = float(declarations[name])
            ax.axvline(td, color="tab:green", lw=1.0, label=f"first declaration {td:.2f}")
        if name in log_scale:
            ax.set_yscale("log")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    axes[-1].set_xlabel(xlabel)
    if title:
        fig.suptitle(title)
    return fig


def _limits(name: str, lim: Any, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(lower, upper) arrays from a scalar (±), a (lo, hi) pair of scalars/arrays, or a per-sample array (±)."""
    if isinstance(lim, tuple) and len(lim) == 2:
        lo = np.broadcast_to(np.asarray(lim[0], dtype=np.float64), (n,))
        hi = np.broadcast_to(np.asarray(lim[1], dtype=np.float64), (n,))
    else:
        a = np.asarray(lim, dtype=np.float64)
        if a.ndim == 0 or a.shape == (n,):
            hi = np.broadcast_to(np.abs(a), (n,))
            lo = -hi
        else:
            raise ShapeError(f"limits[{name!r}] must be a scalar, a (lo, hi) pair or an array of {n} samples")
    return np.array(lo), np.array(hi)


def plot_image_parameters(
    t: ArrayLike,
    params: Mapping[str, ArrayLike],
    *,
    rate_t: ArrayLike | None = None,
    rates: Mapping[str, ArrayLike] | None = None,
    limits: Mapping[str, Any] | None = None,
    decision_time: float | None = None,
    decision: str | None = None,
    title: str | None = None,
) -> Figure:
    """x, y, S_x, S_y and their rates against time, with the rate limits and the decision marked.

    Parameters
    ----------
    t : array (n,)
        Time of each measurement (s). NaN entries in ``params`` (frames without a measurement) are gaps.
    params : mapping with keys ``"x"``, ``"y"``, ``"sx"``, ``"sy"`` → array (n,)
        Image parameters (pixels; ego-motion compensated if that is what the decision used).
    rate_t : array (m,), optional
        Time of each rate estimate (default ``t``).
    rates : mapping with a subset of the same keys → array (m,), optional
        Estimated rates (px/s), e.g. the moving-horizon quadratic fit of seed 001.
    limits : mapping key → limit, optional
        Decision thresholds for the rates: a scalar L (drawn ±L), a ``(lo, hi)`` pair of scalars or
        arrays, or an array of m samples (±, time-varying like S_LIM = k_b · S_LIM0).
    decision_time : float, optional
        Time of the decision, drawn as a vertical line in every panel.
    decision : str, optional
        Its label (e.g. ``"C"`` or ``"NC"``).
    """
    tt = _series("t", t)
    missing = [k for k in _PARAM_KEYS if k not in params]
    if missing:
        raise InvalidValueError(f"params is missing key(s) {', '.join(missing)} (need x, y, sx, sy)")
    rates = dict(rates or {})
    limits = dict(limits or {})
    for name in list(rates) + list(limits):
        if name not in _PARAM_KEYS:
            raise InvalidValueError(f"unknown parameter {name!r} (expected one of x, y, sx, sy)")
    rt = _series("rate_t", rate_t) if rate_t is not None else tt
    if decision_time is not None and not math.isfinite(float(decision_time)):
        raise InvalidValueError(f"decision_time must be finite, got {decision_time!r}")
    nrows = 2 if rates else 1
    fig = Figure(figsize=(13.0, 3.0 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, 4, sharex=True, squeeze=False)
    for j, key in enumerate(_PARAM_KEYS):
        v = _series(f"params[{key!r}]", params[key], tt.size)
        ax = axes[0, j]
        ax.plot(tt, v, ".-", ms=2.5, lw=0.8, color="tab:blue")
        ax.set_title(_PARAM_LABELS[key] + " [px]")
        ax.grid(True, alpha=0.3)
        if nrows == 2:
            ax2 = axes[1, j]
            if key in rates:
                r = _series(f"rates[{key!r}]", rates[key], rt.size)
                ax2.plot(rt, r, lw=1.0, color="tab:blue", label="rate")
                if key in limits:
                    lo, hi = _limits(key, limits[key], rt.size)
                    ax2.plot(rt, hi, color="tab:red", ls="--", lw=1.0, label="limit")
                    ax2.plot(rt, lo, color="tab:red", ls="--", lw=1.0)
                    out = (r > hi) | (r < lo)
                    if np.any(out):
                        k = int(np.argmax(out))
                        ax2.plot(
                            [rt[k]], [r[k]], "o", mfc="none", mec="tab:red", ms=8, label="first exceedance"
                        )
                ax2.legend(fontsize=7, loc="upper left")
            else:
                ax2.text(0.5, 0.5, "no rate", ha="center", va="center", transform=ax2.transAxes, color="0.5")
            ax2.set_title("d" + _PARAM_LABELS[key] + "/dt [px/s]")
            ax2.grid(True, alpha=0.3)
            ax2.set_xlabel("time [s]")
        else:
            ax.set_xlabel("time [s]")
    if decision_time is not None:
        label = (
            f"decision {decision} at {float(decision_time):.2f} s"
            if decision
            else f"decision {float(decision_time):.2f} s"
        )
        for ax in axes.ravel():
            ax.axvline(float(decision_time), color="tab:green", lw=1.2)
        axes[0, 0].annotate(
            label,
            (float(decision_time), 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(3, -12),
            textcoords="offset points",
            fontsize=8,
            color="tab:green",
        )
    if title:
        fig.suptitle(title)
    return fig


def _groups(name: str, groups: ArrayLike | None, n: int) -> tuple[NDArray[Any], list[Any]]:
    if groups is None:
        g = np.zeros(n, dtype=np.int64)
        return g, [0]
    g = np.asarray(groups)
    if g.shape != (n,):
        raise ShapeError(f"{name} must have {n} entries like the data, got shape {g.shape}")
    return g, sorted(set(g.tolist()))


def plot_detection_ranges(
    ranges_m: ArrayLike,
    *,
    groups: ArrayLike | None = None,
    group_label: str = "group",
    bins: int = 20,
    title: str | None = None,
) -> Figure:
    """Distribution of the range at first detection over a campaign (issue 6, item 3).

    Parameters
    ----------
    ranges_m : array (n,)
        Range at first detection of each encounter (m); NaN = never detected.
    groups : array (n,), optional
        A label per encounter (e.g. the intruder size R); one histogram per group.
    group_label : str
        Name of the grouping for the legend.
    bins : int
        Number of histogram bins over the detected ranges, ≥ 1.

    Returns
    -------
    Figure
        Step histograms; the legend gives each group's detection rate and median detection range.
    """
    r = _series("ranges_m", ranges_m)
    if np.any(np.isinf(r)) or np.any(r[np.isfinite(r)] < 0):
        raise InvalidValueError("ranges_m must be >= 0 (NaN for not detected)")
    if isinstance(bins, bool) or not isinstance(bins, int | np.integer) or bins < 1:
        raise InvalidValueError(f"bins must be an integer >= 1, got {bins!r}")
    g, labels = _groups("groups", groups, r.size)
    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.subplots()
    det = np.isfinite(r)
    edges = (
        np.histogram_bin_edges(r[det], bins=int(bins)) if det.any() else np.linspace(0.0, 1.0, int(bins) + 1)
    )
    for lab in labels:
        sel = g == lab
        rr = r[sel & det]
        rate = 100.0 * rr.size / max(int(sel.sum()), 1)
        med = f", median {np.median(rr):.0f} m" if rr.size else ""
        name = f"{group_label} {lab}: " if groups is not None else ""
        ax.hist(rr, bins=edges.tolist(), histtype="step", lw=1.5, label=f"{name}{rate:.0f} % detected{med}")
    ax.set_xlabel("range at first detection [m]")
    ax.set_ylabel("encounters")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return fig


def plot_decision_vs_cpa(
    cpa: ArrayLike,
    decision: Sequence[str | None] | NDArray[Any],
    *,
    groups: ArrayLike | None = None,
    group_label: str = "group",
    title: str | None = None,
) -> Figure:
    """Percentage of collision (C) decisions against the relative miss distance CPA (seed 001, Table I).

    Parameters
    ----------
    cpa : array (n,)
        CPA of each encounter (miss distance / intruder size, seed 001 eq. (3)).
    decision : sequence (n,) of ``"C"``, ``"NC"`` or None/``""`` (undecided)
    groups : array (n,), optional
        A label per encounter (e.g. the intruder size R): one line per group.

    Returns
    -------
    Figure
        Top: percent C decisions per CPA value (a miss for small CPA, a false alarm for large).
        Bottom: percent undecided.
    """
    c = _series("cpa", cpa)
    if not np.all(np.isfinite(c)):
        raise InvalidValueError("cpa must be finite")
    d = ["" if v is None else str(v) for v in decision]
    if len(d) != c.size:
        raise ShapeError(f"decision must have {c.size} entries like cpa, got {len(d)}")
    bad = sorted({v for v in d if v not in ("C", "NC", "")})
    if bad:
        raise InvalidValueError(f"decision values must be 'C', 'NC' or empty, got {bad}")
    dec = np.asarray(d)
    g, labels = _groups("groups", groups, c.size)
    fig = Figure(figsize=(8.0, 5.2), layout="constrained")
    ax, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2.0, 1.0]})
    for lab in labels:
        sel = g == lab
        xs = np.unique(c[sel])
        pc = [100.0 * float(np.mean(dec[sel & (c == x)] == "C")) for x in xs]
        pu = [100.0 * float(np.mean(dec[sel & (c == x)] == "")) for x in xs]
        name = f"{group_label} {lab}" if groups is not None else "all"
        ax.plot(xs, pc, "o-", ms=4, label=name)
        ax2.plot(xs, pu, "o-", ms=3, label=name)
    ax.set_ylabel("C decisions [%]")
    ax.set_ylim(-3, 103)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax2.set_ylabel("undecided [%]")
    ax2.set_xlabel("CPA (miss distance / intruder size)")
    ax2.set_ylim(-3, 103)
    ax2.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    return fig
