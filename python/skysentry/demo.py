"""``skysentry demo``: one head-on encounter with vision in the loop, end to end, into one HTML report.

The README's main job (issue 6, item 2). A Cessna-sized intruder (R = 10 m, a Table I class, 64 m/s)
flies head-on at the Aerosonde (20 m/s). Every camera sample (Δt = 0.07 s) is rendered, the detector
(seed 000) runs on it, the image parameters (x, y, S_x, S_y) are measured from the frame after the first
declaration and ego-motion compensated, the decision (seed 001) decides and the simulator flies the
avoidance. The report (self-contained HTML, images and video embedded) shows the encounter from above
and the side with and without avoidance, the camera frames at first declaration and at decision, the
three detection statistics, the image parameters and their rates against the thresholds, the
headline numbers and an overlay video; ``stats.csv`` (one row per frame) and ``config.json`` (the whole
configuration: re-running with it reproduces the run) are written beside it.

Usage::

    skysentry demo [--out DIR] [--seed S] [--clouds COVERAGE] [--size WxH] [--focal-px F] [--frame-dt S]
                   [--intruder-size R] [--intruder-speed V] [--cpa CPA] [--t-before T] [--no-video]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ._io import atomic_open

__all__ = ["DemoConfig", "register", "run_demo"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class DemoConfig:
    """The demo encounter (defaults: head-on, R = 10 m at 64 m/s, own craft 20 m/s, clear sky).

    Parameters
    ----------
    intruder_size, intruder_speed : float
        R [m] and V_i [m/s] (Table I: R = 10 m at 37, 64 or 127 m/s).
    own_speed : float
        V_o [m/s].
    cpa, beta_h_deg, alpha_v_deg, tau_deg : float
        Section IV geometry (0 = exactly head-on).
    t_before, t_after : float
        Seconds simulated before the nominal crossing and after the closest approach (38 s: the
        intruder starts 3.2 km away, beyond the range at which it becomes visible).
    seed : int
        Seed of the sampling phase and of every random draw of the renderer.
    width, height, focal_px : int, int, float
        Camera (640 × 480 px, f = 600 px: 56° × 44°).
    frame_dt : float
        Camera sampling interval Δt [s] (seed 001: 0.07 s); the fit horizon stays N = 60 samples, so
        scale ``VisionConfig.horizon`` with it to keep a ≈ 4 s window.
    clouds : float
        Cloud coverage of the sky in [0, 1] (0: clear sky; clouds bring clutter that the detector's
        thresholds were not set for).
    video : bool
        Write and embed the overlay video.
    """

    intruder_size: float = 10.0
    intruder_speed: float = 64.0
    own_speed: float = 20.0
    cpa: float = 0.0
    beta_h_deg: float = 0.0
    alpha_v_deg: float = 0.0
    tau_deg: float = 0.0
    t_before: float = 38.0
    t_after: float = 4.0
    seed: int = 1
    width: int = 640
    height: int = 480
    focal_px: float = 600.0
    clouds: float = 0.0
    frame_dt: float = 0.07
    video: bool = True

    def __post_init__(self) -> None:
        from .errors import InvalidValueError

        if not (isinstance(self.clouds, int | float) and 0.0 <= float(self.clouds) <= 1.0):
            raise InvalidValueError(f"clouds: must be a coverage in [0, 1], got {self.clouds!r}")
        if not (isinstance(self.frame_dt, int | float) and 0.01 <= float(self.frame_dt) <= 1.0):
            raise InvalidValueError(f"frame_dt: must be in [0.01, 1] s, got {self.frame_dt!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidValueError(f"seed: must be a non-negative integer, got {self.seed!r}")

    def encounter(self) -> Any:
        """The simulator's :class:`~skysentry.sim.EncounterConfig` (recorded)."""
        from .sim import CameraConfig, EncounterConfig

        return EncounterConfig(
            camera=CameraConfig(dt=self.frame_dt),
            own_speed=self.own_speed,
            intruder_size=self.intruder_size,
            intruder_speed=self.intruder_speed,
            cpa=self.cpa,
            beta_h_deg=self.beta_h_deg,
            alpha_v_deg=self.alpha_v_deg,
            tau_deg=self.tau_deg,
            t_before=self.t_before,
            t_after=self.t_after,
            seed=self.seed,
            record=True,
        )

    def vision(self) -> Any:
        """The :class:`~skysentry.sim.vision.VisionConfig`."""
        from .sim.vision import VisionConfig, default_scene

        base = default_scene()
        scene = dataclasses.replace(
            base, clouds=dataclasses.replace(base.clouds, coverage=float(self.clouds)), seed=self.seed
        )
        return VisionConfig(width=self.width, height=self.height, focal_px=self.focal_px, scene=scene)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _fmt(v: float | None, unit: str = "", nd: int = 0) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.{nd}f}{unit}"


def run_demo(
    config: DemoConfig | None = None, out: str | os.PathLike[str] = "skysentry-demo"
) -> dict[str, Any]:
    """Run the demo into ``out`` and return the headline numbers (also written to ``summary.json``).

    Files: ``report.html`` (self-contained), ``camera.webm`` (overlay video, also embedded),
    ``stats.csv`` (one row per camera frame: truth, detection statistics, declaration, measured and
    compensated image parameters, decision state), ``timeline.csv`` (the decision's samples: fed
    parameters, rates, limits, state), ``config.json`` (demo, encounter and vision configurations) and
    ``summary.json``. The folder is written under a temporary name beside ``out`` and renamed at the
    end, so a failure or Ctrl-C leaves nothing (an existing ``out`` is updated only when the run
    succeeds).
    """
    from ._io import atomic_dir

    with atomic_dir(out, what="--out") as tmp:
        return _run_demo(config, tmp, Path(out))


def _run_demo(config: DemoConfig | None, out_dir: Path, final_dir: Path) -> dict[str, Any]:
    from .report import EncounterRecord, FrameSnapshot, OverlayVideoWriter, write_encounter_report
    from .report.encounter import record_fields_from_timeline
    from .sim import simulate_encounter
    from .sim.vision import FrameInfo, declaration_on_target, run_vision_encounter, vision_encounter_config

    cfg = DemoConfig() if config is None else config
    t_wall = time.perf_counter()
    enc = cfg.encounter()
    vis = cfg.vision()
    fps = 1.0 / enc.camera.dt
    snaps: dict[str, FrameSnapshot] = {}
    latched: list[str] = []
    video_path = out_dir / "camera.webm"
    writer = OverlayVideoWriter(video_path, fps=fps) if cfg.video else None

    def on_frame(info: FrameInfo) -> None:
        assert info.frame is not None
        m = info.measurement
        box = (m.measured.x, m.measured.y, m.measured.sx, m.measured.sy) if m is not None else None
        if info.declared is not None:
            on = bool(info.truth.present) and declaration_on_target(info.truth, info.declared, vis.margin_px)
            if "first declaration" not in snaps:
                label = "first declaration" + ("" if on else " (off target)")
                snaps["first declaration"] = FrameSnapshot(
                    label, info.t, info.frame.copy(), info.declared[0], info.declared[1], box
                )
            if (
                on
                and "first on-target declaration" not in snaps
                and "off target" in snaps["first declaration"].label
            ):
                snaps["first on-target declaration"] = FrameSnapshot(
                    "first on-target declaration",
                    info.t,
                    info.frame.copy(),
                    info.declared[0],
                    info.declared[1],
                    box,
                )
        if info.state in ("collision", "non-collision") and not latched:
            latched.append("C" if info.state == "collision" else "NC")
            rc = (m.measured.y, m.measured.x) if m is not None else (float("nan"), float("nan"))
            snaps["decision"] = FrameSnapshot(
                f"decision {latched[0]}", info.t, info.frame.copy(), rc[0], rc[1], box
            )
        if writer is not None:
            text = [
                f"t = {info.t:5.2f} s   range {info.range_m:5.0f} m",
                f"greedy1 {info.result.greedy1:.3f}   ISD -log10 {info.result.isd_log10:.2f}",
                "decision: " + (latched[0] if latched else "undecided"),
            ]
            cross = None if info.declared is None else (float(info.declared[1]), float(info.declared[0]))
            writer.write(_caption(info.frame, text), box=box, crosshair=cross)

    try:
        run = run_vision_encounter(enc, vis, on_frame=on_frame, keep_frames=True, show_progress=None)
        if writer is not None:
            writer.close()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    t_loop = time.perf_counter() - t_wall
    ideal = simulate_encounter(vision_encounter_config(enc, vis, record=False))
    res = run.result
    tr = res.trajectory
    sm = res.samples
    assert tr is not None and sm is not None
    fr = run.frames

    # files: stats.csv, timeline.csv, config.json
    with atomic_open(out_dir / "stats.csv", newline="") as fh:
        w = csv.writer(fh)
        cols = list(fr)
        w.writerow(cols)
        for i in range(fr["t"].size):
            w.writerow([_csv(fr[c][i]) for c in cols])
    rates = np.asarray(sm["rates"], dtype=float).reshape(-1, 4)
    timeline = {
        "t": sm["t"], "x": sm["x"], "y": sm["y"], "sx": sm["sx"], "sy": sm["sy"],
        "dx": rates[:, 0], "dy": rates[:, 1], "dsx": rates[:, 2], "dsy": rates[:, 3],
        "x_lim": sm["x_lim"], "s_lim": sm["s_lim"], "state": sm["state"],
    }  # fmt: skip
    with atomic_open(out_dir / "timeline.csv", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(timeline))
        for i in range(len(timeline["t"])):
            w.writerow([_csv(timeline[c][i]) for c in timeline])
    run_config = {"demo": cfg.to_dict(), **run.config}
    with atomic_open(out_dir / "config.json") as fh:
        json.dump(run_config, fh, indent=2, default=_json_default)

    t_arr = np.asarray(tr["t"], dtype=float)
    own = np.asarray(tr["own"], dtype=float)
    intr = np.asarray(tr["intruder"], dtype=float)
    own0 = np.asarray(tr["own_no_avoid"], dtype=float)
    dec_t = res.decision_time
    th = vis.detector.thresholds
    extra: dict[str, Any] = {
        "true t_TC at decision": (res.t_tc_true_at_decision, "s") if dec_t is not None else "–",
        "ideal perception (same camera)": f"{ideal.decision} at t_TC {_fmt(ideal.t_tc_true_at_decision, ' s', 1)}, "
        f"miss {ideal.min_sep_avoid_m:.0f} m",
        "false declarations": run.false_declarations,
        "frames": int(fr["t"].size),
        "loop wall time": (t_loop, "s"),
    }
    fields = record_fields_from_timeline(timeline)
    notes = (
        f"Head-on encounter: intruder R = {cfg.intruder_size:g} m (Cessna-172 vertex set scaled to (b + L)/2 = R) at "
        f"{cfg.intruder_speed:g} m/s, own craft {cfg.own_speed:g} m/s; camera {cfg.width} × {cfg.height} px, "
        f"f = {cfg.focal_px:g} px, Δt = {enc.camera.dt:g} s; detector: bottom-hat {vis.detector.se}, "
        f"transition patch {vis.detector.patch!r}, seeding rule {vis.rule} ≥ {th[vis.rule]:g}; decision: quadratic fit over N = {vis.horizon} "
        f"samples, sizes median-filtered over {vis.size_median} frames, S_LIM0 and min √(k f R_V0) derived for "
        f"f = {cfg.focal_px:g} px. See docs/closed-loop.md."
    )
    record = EncounterRecord(
        t=t_arr,
        own=own,
        intruder=intr,
        own_no_avoid=own0,
        intruder_no_avoid=intr,
        detection_t=fr["t"],
        statistics={"greedy1": fr["greedy1"], "greedy2": fr["greedy2"], "isd_log10": fr["isd_log10"]},
        thresholds={k: v for k, v in th.items() if k in ("greedy1", "greedy2", "isd_log10")},
        declarations=dict(run.first_declaration),
        log_scale=("greedy1",),
        decision=res.decision if res.decision in ("C", "NC") else None,
        decision_time=dec_t,
        first_detection_time=run.first_detection_time,
        first_detection_rule=vis.rule,
        range_at_detection_m=run.first_detection_range_m,
        range_at_decision_m=run.range_at_decision_m,
        min_separation_m=res.min_sep_avoid_m,
        min_separation_no_avoid_m=res.min_sep_no_avoid_m,
        nmac=res.nmac_avoid,
        nmac_no_avoid=res.nmac_no_avoid,
        extra=extra,
        snapshots=[
            snaps[k] for k in ("first declaration", "first on-target declaration", "decision") if k in snaps
        ],
        video=video_path if cfg.video else None,
        config=run_config,
        notes=notes,
        **fields,
    )
    report = write_encounter_report(
        record, out_dir / "report.html", title="skysentry demo: head-on encounter, vision in the loop"
    )
    wall = time.perf_counter() - t_wall
    summary = {
        "report": str(final_dir / report.name),
        "range_at_detection_m": run.first_detection_range_m,
        "first_detection_time_s": run.first_detection_time,
        "decision": res.decision,
        "decision_time_s": dec_t,
        "range_at_decision_m": run.range_at_decision_m,
        "t_tc_true_at_decision_s": res.t_tc_true_at_decision,
        "miss_distance_m": res.min_sep_avoid_m,
        "miss_distance_no_avoid_m": res.min_sep_no_avoid_m,
        "nmac": res.nmac_avoid,
        "nmac_no_avoid": res.nmac_no_avoid,
        "ideal_decision": ideal.decision,
        "ideal_t_tc_at_decision_s": ideal.t_tc_true_at_decision,
        "ideal_miss_distance_m": ideal.min_sep_avoid_m,
        "frames": int(fr["t"].size),
        "loop_wall_s": t_loop,
        "wall_s": wall,
        "timing_s": run.timing,
    }
    with atomic_open(out_dir / "summary.json") as fh:
        json.dump(summary, fh, indent=2, default=_json_default)
    return summary


def _caption(frame: Any, lines: list[str]) -> Any:
    """The frame as 8-bit BGR with ``lines`` written top-left, white on a one-pixel dark outline.

    (The outline is the same thin glyphs drawn at the eight neighbouring offsets: a thicker stroke would
    advance each Hershey glyph further and drift away from the white text.)
    """
    import cv2

    from .report.video import to_display

    img = to_display(frame).copy()
    scale = max(0.35, min(img.shape[1] / 900.0, 1.0))
    step = int(round(22 * scale)) + 4
    for k, line in enumerate(lines):
        x, y = 6, 6 + step * (k + 1) - 4
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                if dx or dy:
                    cv2.putText(
                        img,
                        line,
                        (x + dx, y + dy),
                        cv2.FONT_HERSHEY_SIMPLEX,
                        scale,
                        (0, 0, 0),
                        1,
                        cv2.LINE_AA,
                    )
        cv2.putText(img, line, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def _csv(v: Any) -> Any:
    if isinstance(v, np.bool_ | bool):
        return int(v)
    if isinstance(v, float | np.floating):
        return "" if not math.isfinite(float(v)) else f"{float(v):.9g}"
    return v


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def register(subparsers: Any) -> None:
    """Add ``demo`` to the ``skysentry`` parser."""
    from ._args import finite_float, positive_float, seed, size_wxh

    p = subparsers.add_parser(
        "demo",
        help="one head-on encounter with vision in the loop, end to end, into one HTML report",
        description="Render every camera frame of a head-on encounter, detect the intruder, measure its image "
        "parameters, decide and avoid; write report.html (self-contained), camera.webm, stats.csv, timeline.csv, "
        "config.json and summary.json into --out.",
    )
    p.add_argument("--out", default="skysentry-demo", help="output directory (default: ./skysentry-demo)")
    p.add_argument(
        "--seed", type=seed, default=1, help="seed of the sampling phase and the renderer (default 1)"
    )
    p.add_argument(
        "--clouds",
        type=finite_float(0.0, 1.0),
        default=0.0,
        help="cloud coverage in [0, 1] (default 0: clear sky)",
    )
    p.add_argument(
        "--size",
        type=size_wxh(minimum=32, maximum=4096, max_pixels=4096 * 3072),
        default=(640, 480),
        metavar="WxH",
        help="frame size (default 640x480)",
    )
    p.add_argument(
        "--focal-px", type=finite_float(1.0, 1e5), default=600.0, help="focal length in pixels (default 600)"
    )
    p.add_argument(
        "--intruder-size", type=positive_float(1000.0), default=10.0, help="intruder size R [m] (default 10)"
    )
    p.add_argument(
        "--intruder-speed",
        type=positive_float(1000.0),
        default=64.0,
        help="intruder speed [m/s] (default 64)",
    )
    p.add_argument(
        "--cpa",
        type=finite_float(0.0, 1e4),
        default=0.0,
        help="miss distance in intruder sizes (default 0: collision)",
    )
    p.add_argument(
        "--t-before",
        type=positive_float(600.0),
        default=38.0,
        help="seconds simulated before the crossing (default 38)",
    )
    p.add_argument(
        "--frame-dt",
        type=finite_float(0.01, 1.0),
        default=0.07,
        help="camera sampling interval [s] (default 0.07, seed 001)",
    )
    p.add_argument("--no-video", action="store_true", help="skip the overlay video")
    p.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    from .errors import InvalidValueError

    w, h = args.size
    for name in ("intruder_size", "intruder_speed", "focal_px", "t_before"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise InvalidValueError(f"--{name.replace('_', '-')}: must be a positive number, got {v}")
    cfg = DemoConfig(
        seed=args.seed,
        clouds=args.clouds,
        width=w,
        height=h,
        focal_px=args.focal_px,
        intruder_size=args.intruder_size,
        intruder_speed=args.intruder_speed,
        cpa=args.cpa,
        t_before=args.t_before,
        frame_dt=args.frame_dt,
        video=not args.no_video,
    )
    from .sim.vision import decision_thresholds

    try:  # before any work: seed 001's thresholds exist for this optics
        decision_thresholds(cfg.focal_px, cfg.frame_dt)
    except InvalidValueError as exc:
        raise InvalidValueError(str(exc).replace("focal_px:", "--focal-px:", 1)) from None
    s = run_demo(cfg, args.out)
    cleared = "cleared" if not s["nmac"] else "NOT cleared"
    print(f"report: {s['report']}")
    print(f"range at first detection: {_fmt(s['range_at_detection_m'], ' m')}")
    dec = s["decision"]
    if s["decision_time_s"] is not None:
        print(
            f"decision: {dec} at t = {s['decision_time_s']:.2f} s, range {_fmt(s['range_at_decision_m'], ' m')}, "
            f"true time to collision {_fmt(s['t_tc_true_at_decision_s'], ' s', 1)}"
        )
    else:
        print(f"decision: {dec}")
    print(
        f"miss distance: {s['miss_distance_m']:.0f} m (without avoidance {s['miss_distance_no_avoid_m']:.0f} m); "
        f"NMAC {cleared}"
    )
    print(f"wall time: {s['wall_s']:.1f} s for {s['frames']} frames", file=sys.stdout)
    return 0
