"""The one-encounter closed-loop report (issue 6, item 2), from plain arrays.

The loop (simulator + renderer + detector + image parameters + decision + avoidance) fills an
:class:`EncounterRecord`; :func:`write_encounter_report` turns it into the self-contained HTML report:
headline numbers (range at first detection, decision and its time, range at decision, miss distance
with and without avoidance, NMAC), top and side views, the camera frames at first declaration and at
decision, the detection statistics against time, the image parameters and their rates against the
thresholds, the overlay video and the run configuration.

Quantities the record leaves as ``None`` are computed from the trajectories where they can be:
ranges by linear interpolation at the event times, minimum separations over the samples, NMAC as
any sample inside the 500 ft / ±100 ft cylinder.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidValueError, ShapeError
from .figures import (
    NMAC_HORIZONTAL_M,
    NMAC_VERTICAL_M,
    plot_detection_statistics,
    plot_encounter_views,
    plot_frame_with_detection,
    plot_image_parameters,
)
from .html import Report

__all__ = [
    "EncounterRecord",
    "FrameSnapshot",
    "nmac",
    "range_at",
    "record_fields_from_timeline",
    "write_encounter_report",
]


@dataclass
class FrameSnapshot:
    """A camera frame to show, with the detection on it.

    Attributes
    ----------
    label : str
        E.g. ``"first declaration"`` or ``"decision"``.
    t : float
        Time of the frame (s).
    frame : array (H, W) or (H, W, 3)
        The camera frame (grey, or BGR).
    row, col : float
        The declared pixel.
    box : (x, y, S_x, S_y), optional
        The measured centroid and sizes (pixel frame).
    """

    label: str
    t: float
    frame: NDArray[Any]
    row: float
    col: float
    box: tuple[float, float, float, float] | None = None


@dataclass
class EncounterRecord:
    """Everything the report shows about one encounter. Arrays are plain numpy; times in seconds.

    Trajectories are NED positions (m), shape (n, 3), sampled at ``t``. ``own``/``intruder`` are the
    run that was flown (with avoidance, when the decision was C); ``own_no_avoid``/
    ``intruder_no_avoid`` the same encounter without avoidance (sampled at ``t_no_avoid``, default
    ``t``).
    """

    t: NDArray[np.float64]
    own: NDArray[np.float64]
    intruder: NDArray[np.float64]
    own_no_avoid: NDArray[np.float64] | None = None
    intruder_no_avoid: NDArray[np.float64] | None = None
    t_no_avoid: NDArray[np.float64] | None = None
    #: detector: sample times, statistics by rule name, thresholds, first declaration time per rule
    detection_t: NDArray[np.float64] | None = None
    statistics: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    thresholds: Mapping[str, float] = field(default_factory=dict)
    declarations: Mapping[str, float] = field(default_factory=dict)
    log_scale: Sequence[str] = ()
    #: image parameters (keys x, y, sx, sy) at params_t; rates (same keys) at rates_t; limits per key
    params_t: NDArray[np.float64] | None = None
    params: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    rates_t: NDArray[np.float64] | None = None
    rates: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    limits: Mapping[str, Any] = field(default_factory=dict)
    #: decision ("C", "NC" or None = undecided) and its time
    decision: str | None = None
    decision_time: float | None = None
    first_detection_time: float | None = None
    first_detection_rule: str | None = None
    #: headline numbers; None → computed from the trajectories
    range_at_detection_m: float | None = None
    range_at_decision_m: float | None = None
    min_separation_m: float | None = None
    min_separation_no_avoid_m: float | None = None
    nmac: bool | None = None
    nmac_no_avoid: bool | None = None
    #: extra headline numbers (name → value or (value, unit)), e.g. true t_TC at decision, true CPA
    extra: Mapping[str, Any] = field(default_factory=dict)
    snapshots: Sequence[FrameSnapshot] = ()
    video: str | os.PathLike[str] | None = None
    config: Mapping[str, Any] = field(default_factory=dict)
    notes: str = ""


def _traj(name: str, a: Any, n: int) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (n, 3):
        raise ShapeError(f"{name} must have shape ({n}, 3) like its time axis, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidValueError(f"{name} contains NaN or infinite values")
    return arr


def _times(name: str, a: Any) -> NDArray[np.float64]:
    t = np.asarray(a, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ShapeError(f"{name} must be a 1-D array of at least 2 times, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InvalidValueError(f"{name} must be finite and strictly increasing")
    return t


def range_at(
    t: NDArray[np.float64], own: NDArray[np.float64], intruder: NDArray[np.float64], when: float
) -> float:
    """Distance between the aircraft at time ``when`` (linear interpolation of both tracks)."""
    if not math.isfinite(when) or when < t[0] or when > t[-1]:
        raise InvalidValueError(f"time {when} is outside the trajectory ({t[0]} .. {t[-1]} s)")
    rel = np.array([np.interp(when, t, intruder[:, k] - own[:, k]) for k in range(3)])
    return float(np.linalg.norm(rel))


def nmac(own: NDArray[np.float64], intruder: NDArray[np.float64]) -> bool:
    """Whether any sample is inside the NMAC cylinder (500 ft horizontally and 100 ft vertically)."""
    rel = intruder - own
    horiz = np.hypot(rel[:, 0], rel[:, 1])
    return bool(np.any((horiz < NMAC_HORIZONTAL_M) & (np.abs(rel[:, 2]) < NMAC_VERTICAL_M)))


def write_encounter_report(
    record: EncounterRecord, path: str | os.PathLike[str], *, title: str | None = None
) -> Path:
    """Write the closed-loop report of one encounter (see the module docstring) and return its path."""
    if not isinstance(record, EncounterRecord):
        raise InvalidValueError(f"record must be an EncounterRecord, got {type(record).__name__}")
    t = _times("t", record.t)
    own = _traj("own", record.own, t.size)
    intr = _traj("intruder", record.intruder, t.size)
    own0 = intr0 = None
    t0 = t
    if record.own_no_avoid is not None or record.intruder_no_avoid is not None:
        if record.own_no_avoid is None or record.intruder_no_avoid is None:
            raise InvalidValueError("own_no_avoid and intruder_no_avoid must be given together")
        t0 = _times("t_no_avoid", record.t_no_avoid) if record.t_no_avoid is not None else t
        own0 = _traj("own_no_avoid", record.own_no_avoid, t0.size)
        intr0 = _traj("intruder_no_avoid", record.intruder_no_avoid, t0.size)
    if record.decision not in (None, "C", "NC"):
        raise InvalidValueError(f"decision must be 'C', 'NC' or None, got {record.decision!r}")

    sep = record.min_separation_m
    if sep is None:
        sep = float(np.min(np.linalg.norm(intr - own, axis=1)))
    sep0 = record.min_separation_no_avoid_m
    if sep0 is None and own0 is not None and intr0 is not None:
        sep0 = float(np.min(np.linalg.norm(intr0 - own0, axis=1)))
    flag = record.nmac if record.nmac is not None else nmac(own, intr)
    flag0 = record.nmac_no_avoid
    if flag0 is None and own0 is not None and intr0 is not None:
        flag0 = nmac(own0, intr0)
    r_det = record.range_at_detection_m
    if r_det is None and record.first_detection_time is not None:
        r_det = range_at(t, own, intr, float(record.first_detection_time))
    r_dec = record.range_at_decision_m
    if r_dec is None and record.decision_time is not None:
        r_dec = range_at(t, own, intr, float(record.decision_time))

    rep = Report(title or "skysentry: one encounter, vision in the loop", subtitle=None)
    rep.section("Outcome")
    kv: list[tuple[str, Any]] = [
        ("range at first detection", (r_det, "m") if r_det is not None else "not detected"),
        (
            "first detection",
            (
                record.first_detection_time,
                f"s ({record.first_detection_rule})" if record.first_detection_rule else "s",
            )
            if record.first_detection_time is not None
            else "–",
        ),
        ("decision", record.decision or "undecided"),
        ("decision time", (record.decision_time, "s") if record.decision_time is not None else "–"),
        ("range at decision", (r_dec, "m") if r_dec is not None else "–"),
        ("miss distance (flown)", (sep, "m")),
    ]
    if sep0 is not None:
        kv.append(("miss distance without avoidance", (sep0, "m")))
    kv.append(("NMAC (flown)", bool(flag)))
    if flag0 is not None:
        kv.append(("NMAC without avoidance", bool(flag0)))
    kv.extend(record.extra.items())
    rep.key_values(kv)
    summary = (
        f"The intruder was first declared at **{r_det:.0f} m**"
        if r_det is not None
        else "The intruder was **not detected**"
    )
    if record.decision is not None and record.decision_time is not None:
        summary += f"; the decision **{record.decision}** came at t = {record.decision_time:.2f} s"
        if r_dec is not None:
            summary += f" at {r_dec:.0f} m"
    summary += f"; the own craft missed the intruder by **{sep:.0f} m**"
    if sep0 is not None:
        summary += f" (without avoidance: {sep0:.0f} m)"
    rep.text(summary + ".")
    if record.notes:
        rep.text(record.notes)

    rep.section("Encounter geometry")
    dec_idx = None
    if record.decision_time is not None and t[0] <= record.decision_time <= t[-1]:
        dec_idx = int(np.argmin(np.abs(t - float(record.decision_time))))
    if own0 is not None and intr0 is not None:
        fig = plot_encounter_views(own0, intr0, own_avoid=own, intruder_avoid=intr, decision_index=dec_idx)
        caption = "Top and side views without avoidance (dashed grey) and as flown (blue); decision marked ★."
    else:
        fig = plot_encounter_views(own, intr, decision_index=dec_idx)
        caption = "Top and side views of the encounter as flown; decision marked ★."
    rep.figure(fig, caption)

    if record.snapshots:
        rep.section("Camera frames")
        for snap in record.snapshots:
            r_snap = range_at(t, own, intr, float(snap.t)) if t[0] <= snap.t <= t[-1] else None
            label = f"{snap.label}: t = {snap.t:.2f} s" + (
                f", range {r_snap:.0f} m" if r_snap is not None else ""
            )
            rep.figure(
                plot_frame_with_detection(snap.frame, row=snap.row, col=snap.col, box=snap.box, title=label),
                f"Camera frame at {label}; the declared pixel is boxed in red, the inset shows the measured "
                "centroid (+) and sizes (green box).",
            )

    if record.statistics:
        rep.section("Detection statistics")
        if record.detection_t is None:
            raise InvalidValueError("detection_t is required with statistics")
        rep.figure(
            plot_detection_statistics(
                record.detection_t,
                record.statistics,
                thresholds=record.thresholds,
                declarations=record.declarations,
                log_scale=record.log_scale,
            ),
            "The detection statistics of seed 000 against time, with their thresholds (dashed) and first "
            "declarations (green).",
        )

    if record.params:
        rep.section("Image parameters and decision")
        if record.params_t is None:
            raise InvalidValueError("params_t is required with params")
        rep.figure(
            plot_image_parameters(
                record.params_t,
                record.params,
                rate_t=record.rates_t,
                rates=record.rates or None,
                limits=record.limits,
                decision_time=record.decision_time,
                decision=record.decision,
            ),
            "Measured image parameters x, y, S_x, S_y (ego-motion compensated centroid) and their estimated "
            "rates against the decision limits (dashed); the decision is marked in green.",
        )

    if record.video is not None:
        rep.section("Camera video")
        rep.video(
            record.video, "Camera view with the detection (box), declared pixel (crosshair) and status."
        )

    if record.config:
        rep.section("Configuration")
        rep.text("The configuration of this run; re-running with it reproduces the report.")
        rep.json(dict(record.config), caption="run configuration (JSON)")
    return rep.write(path)


def record_fields_from_timeline(columns: Mapping[str, Any]) -> dict[str, Any]:
    """EncounterRecord fields (``params_t, params, rates_t, rates, limits``) from a decision timeline.

    ``columns`` maps the column names of ``skysentry.decide.DecisionTimeline`` (``t, x, y, sx, sy, dx,
    dy, dsx, dsy, x_lim, s_lim``; pass ``timeline.columns``) to arrays. The position rates are drawn
    against ±x_lim and the size rates against ±s_lim, both per sample (k_b varies with time).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(3) * 0.07
    >>> cols = {k: np.zeros(3) for k in ("x", "y", "sx", "sy", "dx", "dy", "dsx", "dsy", "x_lim", "s_lim")}
    >>> f = record_fields_from_timeline({"t": t, **cols})
    >>> sorted(f), sorted(f["rates"]), sorted(f["limits"])
    (['limits', 'params', 'params_t', 'rates', 'rates_t'], ['sx', 'sy', 'x', 'y'], ['sx', 'sy', 'x', 'y'])
    """
    need = ("t", "x", "y", "sx", "sy", "dx", "dy", "dsx", "dsy", "x_lim", "s_lim")
    missing = [k for k in need if k not in columns]
    if missing:
        raise InvalidValueError(f"timeline columns missing: {', '.join(missing)}")
    arr = {k: np.asarray(columns[k], dtype=np.float64) for k in need}
    n = arr["t"].size
    for k, v in arr.items():
        if v.shape != (n,):
            raise ShapeError(f"timeline column {k!r} must have {n} samples, got shape {v.shape}")
    return {
        "params_t": arr["t"],
        "params": {k: arr[k] for k in ("x", "y", "sx", "sy")},
        "rates_t": arr["t"],
        "rates": {"x": arr["dx"], "y": arr["dy"], "sx": arr["dsx"], "sy": arr["dsy"]},
        "limits": {"x": arr["x_lim"], "y": arr["x_lim"], "sx": arr["s_lim"], "sy": arr["s_lim"]},
    }
