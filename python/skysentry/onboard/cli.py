"""Sub-commands ``skysentry watch`` (the onboard unit) and ``skysentry sim-vehicle`` (a vehicle to test it).

The whole onboard loop on one machine (docs/onboard.md)::

    skysentry sim-vehicle encounter.daa --mavlink udpin:127.0.0.1:14550 --video tcp:127.0.0.1:5600
    skysentry watch tcp:127.0.0.1:5600 --mavlink udpout:127.0.0.1:14550 --events -
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["default_vision", "load_vision", "load_vision_config", "register", "simulated_source"]


class _StderrHandler(logging.Handler):
    """Writes to whatever ``sys.stderr`` is at the time of the record."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            print(self.format(record), file=sys.stderr, flush=True)
        except Exception:  # noqa: BLE001 - logging must never raise
            pass


def _logging(prefix: str) -> None:
    lg = logging.getLogger("skysentry.onboard")
    for h in list(lg.handlers):
        if isinstance(h, _StderrHandler):
            lg.removeHandler(h)
    h = _StderrHandler()
    h.setFormatter(logging.Formatter(f"{prefix}: %(message)s"))
    lg.addHandler(h)
    lg.setLevel(logging.WARNING)
    lg.propagate = False


def _float(text: str, option: str, *, minimum: float | None = None) -> float:
    from ..errors import InvalidValueError

    try:
        v = float(text)
    except ValueError:
        raise InvalidValueError(f"{option}: expected a number, got {text!r}") from None
    if not math.isfinite(v) or (minimum is not None and v < minimum):
        bound = "" if minimum is None else f" >= {minimum:g}"
        raise InvalidValueError(f"{option}: must be a finite number{bound}, got {text!r}")
    return v


def simulated_source(source: str | None) -> bool:
    """Whether SOURCE plays the simulator's renders: ``sim:FILE.daa`` or ``tcp:HOST:PORT`` (the camera
    stream of ``skysentry sim-vehicle``); None (``sim-vehicle`` itself) counts as simulated."""
    return source is None or source.startswith(("sim:", "tcp:"))


def default_vision(source: str | None) -> tuple[Any, str]:
    """The chain's default :class:`~skysentry.sim.vision.VisionConfig` for SOURCE and the reason, for
    the startup log (docs/onboard.md §5).

    * the simulator's renders (``sim:``, ``tcp:``): the closed loop's configuration, whose detector is
      the **paper** profile (:mod:`skysentry.sim.vision` pins it: the loop renders a clear sky from a
      still camera model and was measured with seed 000's measurement model, docs/closed-loop.md §5);
    * anything else (a camera, a video file, a URL): the closed loop's tracker and decision with the
      detector's default **real** profile (:class:`~skysentry.detect.DetectorConfig`) and the shipped
      thresholds (:func:`skysentry.detect.thresholds_file.load_shipped_thresholds`), checked against the
      configuration they were calibrated for, at the file's first calibrated polarity (``both``: a
      target darker or brighter than the sky).
    """
    import dataclasses

    from ..detect import DetectorConfig
    from ..detect.thresholds_file import load_shipped_thresholds, shipped_thresholds_path
    from ..errors import InputError
    from ..sim.vision import VisionConfig

    vis = VisionConfig()
    if simulated_source(source):
        return vis, (
            "detector: paper profile, the closed loop's (the simulator renders a clear sky from a still "
            "camera model, which skysentry.sim.vision pins to the paper profile: docs/closed-loop.md §5)"
        )
    shipped = load_shipped_thresholds()
    if shipped is None or not shipped.polarities:
        raise InputError(
            f"SOURCE: the shipped real-video thresholds ({shipped_thresholds_path()}) are missing: "
            "pass --thresholds FILE.json or --config FILE.json"
        )
    polarity = shipped.polarities[0]
    det = DetectorConfig(polarity=polarity)
    shipped.check(det, polarity=polarity)
    det = dataclasses.replace(det, thresholds=shipped.detector_thresholds())
    return dataclasses.replace(vis, detector=det), (
        f"detector: real profile, polarity {polarity}, shipped thresholds {shipped.path.name} "
        "(a camera or video, not the simulator's renders)"
    )


def load_vision_config(
    path: str | None, camera: Any = None, rule: str | None = None, *, source: str | None = None
) -> Any:
    """The chain's :class:`~skysentry.sim.vision.VisionConfig`: the default for SOURCE
    (:func:`default_vision`), with ``--config FILE`` — a DetectorConfig file (``skysentry detect
    --save-config``), a VisionConfig, or a run's ``config.json`` holding one under ``"vision"`` — and
    the camera file's size and focal length."""
    return load_vision(path, camera, rule, source=source)[0]


def load_vision(
    path: str | None, camera: Any = None, rule: str | None = None, *, source: str | None = None
) -> tuple[Any, str]:
    """:func:`load_vision_config` and the startup log line that says which detector profile and why."""
    import dataclasses

    from .._io import read_json
    from ..detect import DetectorConfig
    from ..errors import InputError, InvalidValueError
    from ..sim.vision import VisionConfig

    if path is None:
        vis, why = default_vision(source)
    else:
        vis, why = VisionConfig(), ""
    if path is not None:
        p = Path(path)
        try:
            data = read_json(p)
        except FileNotFoundError:
            raise InputError(f"--config: {p}: no such file") from None
        except (OSError, ValueError) as exc:
            raise InputError(f"--config: {p}: not readable JSON ({exc})") from None
        try:
            if isinstance(data, dict) and isinstance(data.get("vision"), dict):
                vis = VisionConfig.from_dict(data["vision"])
            elif isinstance(data, dict) and "detector" in data:
                vis = VisionConfig.from_dict(data)
            else:
                vis = dataclasses.replace(vis, detector=DetectorConfig.from_dict(data))
        except (InvalidValueError, TypeError) as exc:
            raise InputError(f"--config: {p}: {exc}") from None
        why = f"detector: {vis.detector.profile} profile (--config {p.name})"
    kw: dict[str, Any] = {}
    if camera is not None:
        kw.update(width=camera.width, height=camera.height, focal_px=float(camera.focal_px))
    if rule is not None:
        kw["rule"] = rule
    return (dataclasses.replace(vis, **kw) if kw else vis), why


def register(subparsers: argparse._SubParsersAction) -> None:
    from .._args import int_range
    from .._args import seed as seed_type

    w = subparsers.add_parser(
        "watch",
        help="onboard: run detection → image parameters → decision on a live camera, alert over MAVLink",
        description=(
            "Run the whole chain on every frame of SOURCE, paced by the source's clock (a live source that "
            "outruns the pipeline drops frames, counted), and report detections, tracks and decisions as "
            "JSON Lines, MAVLink (COLLISION, DEBUG_VECT line of sight, STATUSTEXT), an annotated video or "
            "AOT results. With --mavlink the autopilot's ATTITUDE drives the ego-motion compensation. "
            "See docs/onboard.md."
        ),
    )
    w.add_argument(
        "source",
        metavar="SOURCE",
        help="camera index, video file, RTSP/HTTP URL or GStreamer pipeline (OpenCV); sim:FILE.daa (the "
        "simulator renders the encounter); tcp:HOST:PORT (the camera stream of skysentry sim-vehicle)",
    )
    w.add_argument("--camera", metavar="FILE.json", help="camera file: width, height, focal_px or hfov_deg, "
                   "mount_roll_deg, mount_pitch_deg, mount_yaw_deg (docs/onboard.md §4)")  # fmt: skip
    w.add_argument("--config", metavar="FILE.json", help="a DetectorConfig (skysentry detect --save-config) or a "
                   "vision configuration (the closed loop's; default: the closed loop's tracker and decision with "
                   "the real-profile detector for a camera or video, the paper profile for sim: and tcp:)")  # fmt: skip
    w.add_argument("--decision", metavar="FILE.json", help="a DecisionConfig JSON (default: the closed loop's, "
                   "thresholds derived for the camera's focal length)")  # fmt: skip
    w.add_argument(
        "--rule",
        choices=("greedy1", "greedy2", "isd", "isd_log10", "baseline"),
        help="seeding rule (default greedy1; baseline: the real profile's single-frame rule)",
    )
    w.add_argument("--intruder-size", metavar="M", default=None, help="assumed intruder size R [m] for the "
                   "COLLISION miss distances, CPA x R (default 1, seed 001's small-UAV intruder: a lower bound "
                   "for any larger intruder; docs/onboard.md §2)")  # fmt: skip
    w.add_argument("--mavlink", metavar="URL", help="udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT or a serial "
                   "device[,BAUD]; MAVLink 2, common dialect")  # fmt: skip
    # MAVLink ids are one byte; 0 addresses every system / component (a broadcast), not a sender
    w.add_argument(
        "--system-id", type=int_range(1, 255), default=1,
        help="our MAVLink system id, 1–255 (default 1, the vehicle's)",
    )  # fmt: skip
    w.add_argument(
        "--component-id", type=int_range(1, 255), default=191,
        help="our component id, 1–255 (default 191, onboard computer)",
    )  # fmt: skip
    w.add_argument("--events", metavar="FILE|-", help="JSON Lines events (detection, track, decision, …)")
    w.add_argument(
        "--record", metavar="FILE", help="annotated video (.mkv FFV1 lossless, .avi MJPG, .webm VP8)"
    )
    w.add_argument(
        "--aot", metavar="FILE.json", help="detections in the Airborne Object Tracking result format"
    )
    w.add_argument("--summary", metavar="FILE.json", help="write the run summary (counters, latencies)")
    w.add_argument("--realtime", action="store_true", help="play a video file at its own frame rate (drops frames "
                   "when the pipeline is slower)")  # fmt: skip
    w.add_argument(
        "--speed", default="1", help="sim: and --realtime: multiple of real time (default 1; 0: unpaced)"
    )
    w.add_argument(
        "--frame-timeout", default="5", help="seconds without a frame before the source counts as stopped"
    )
    w.add_argument(
        "--los-rate", default="15", help="DEBUG_VECT line-of-sight messages per second per track (max)"
    )
    w.add_argument("--max-frames", type=int, default=None, help="stop after this many processed frames")
    w.add_argument("--thresholds", metavar="FILE.json", help="calibrated detector thresholds (skysentry "
                   "calibrate), refused when calibrated for another detector configuration (default: a camera "
                   "or video uses the real profile with the shipped thresholds_real.json; sim: and tcp: the "
                   "closed loop's paper profile)")  # fmt: skip
    w.set_defaults(func=_watch)

    v = subparsers.add_parser(
        "sim-vehicle",
        help="a simulated MAVLink vehicle: flies a .daa encounter, streams its camera, avoids on COLLISION",
        description=(
            "Fly the SIL simulator's own craft through FILE.daa in real time (or --speed K faster), send "
            "HEARTBEAT/ATTITUDE/GLOBAL_POSITION_INT, serve the rendered camera on --video for skysentry watch, "
            "and fly the paper's avoidance turn when watch sends COLLISION. See docs/onboard.md."
        ),
    )
    v.add_argument("daa", metavar="FILE.daa", help="DAIDALUS scenario (own craft first)")
    v.add_argument(
        "--mavlink", metavar="URL", required=True, help="e.g. udpin:127.0.0.1:14550 (watch sends to it)"
    )
    v.add_argument(
        "--video", default="tcp:127.0.0.1:5600", help="camera stream address (default tcp:127.0.0.1:5600)"
    )
    v.add_argument(
        "--camera", metavar="FILE.json", help="camera file (size, focal length; default 640x480, f = 600 px)"
    )
    v.add_argument("--speed", default="1", help="multiple of real time (default 1; 0: as fast as it renders)")
    v.add_argument("--intruder-size", default="10", help="intruder size R [m] (default 10)")
    v.add_argument("--t-after", default="4", help="seconds flown after the closest approach (default 4)")
    v.add_argument("--seed", type=seed_type, default=1, help="seed of the renderer and the sampling phase")
    v.add_argument(
        "--wait", default="30", help="seconds to wait for watch to connect to --video (default 30)"
    )
    v.add_argument("--summary", metavar="FILE.json", help="write the outcome (COLLISION time, turn, NMAC)")
    v.add_argument("--lockstep", action="store_true", help="wait for watch to process each frame before the next "
                   "(SIL lock-step: no frame dropped, the simulation slows to watch's pace)")  # fmt: skip
    v.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    v.set_defaults(func=_sim_vehicle)


def _need_pymavlink() -> None:
    import importlib.util

    from ..errors import InputError

    if importlib.util.find_spec("pymavlink") is None:
        raise InputError("--mavlink: needs pymavlink (pip install 'skysentry[onboard]')")


def _watch(args: argparse.Namespace) -> int:
    from ..errors import InputError, InvalidValueError
    from .camera import CameraMount, load_camera
    from .source import open_source
    from .watch import Chain, Watch, WatchOptions, check_speed, decision_config_for

    _logging("watch")
    speed = check_speed(_float(args.speed, "--speed", minimum=0.0))
    frame_timeout = _float(args.frame_timeout, "--frame-timeout", minimum=0.01)
    los_hz = _float(args.los_rate, "--los-rate", minimum=0.01)
    from .miss import DEFAULT_INTRUDER_SIZE_M, check_intruder_size

    intruder_size = (
        DEFAULT_INTRUDER_SIZE_M
        if args.intruder_size is None
        else check_intruder_size(_float(args.intruder_size, "--intruder-size"))
    )
    if args.max_frames is not None and args.max_frames < 1:
        raise InvalidValueError(f"--max-frames: must be >= 1, got {args.max_frames}")
    camera = load_camera(args.camera) if args.camera else None
    vision, why = load_vision(args.config, camera, args.rule, source=args.source)
    th = None
    if args.thresholds is not None:
        import dataclasses

        from ..detect.thresholds_file import load_thresholds

        th = load_thresholds(args.thresholds)
        # refused when calibrated for another detector configuration (docs/evaluation.md)
        th.check(vision.detector, polarity=vision.detector.polarity, force=False)
        det = dataclasses.replace(vision.detector, thresholds=th.detector_thresholds())
        vision = dataclasses.replace(vision, detector=det)
        why = f"detector: {det.profile} profile, thresholds {Path(args.thresholds).name} (--thresholds)"
    decision = None
    if args.decision:
        from .._io import read_json
        from ..decide import DecisionConfig

        p = Path(args.decision)
        try:
            decision = DecisionConfig.from_dict(read_json(p))
            decision.validate()
        except FileNotFoundError:
            raise InputError(f"--decision: {p}: no such file") from None
        except (OSError, ValueError, TypeError, InvalidValueError) as exc:
            raise InputError(f"--decision: {p}: {exc}") from None
    if args.mavlink:
        _need_pymavlink()
        from .mavlink import check_url

        check_url(args.mavlink)
    if args.record and Path(args.record).suffix.lower() not in (".mkv", ".avi", ".webm"):
        raise InvalidValueError(
            f"--record: unsupported suffix {Path(args.record).suffix!r} (.mkv, .avi or .webm)"
        )
    from .._io import commit_outputs
    from .events import AtomicStream, clean

    source = open_source(args.source, vision=vision, speed=speed, realtime=args.realtime)
    print(f"watch: {why}", file=sys.stderr, flush=True)
    outputs: list[Any] = []
    link = None
    # --events, --aot, --record and --summary appear together at the end of the run, or none of them;
    # each opens its temporary file here, so an unwritable place fails before the first frame
    with commit_outputs():
        try:
            if args.mavlink:
                from .mavlink import MavlinkLink

                link = MavlinkLink(args.mavlink, system=args.system_id, component=args.component_id)
            events = recorder = aot = summary_out = None
            if args.summary:
                summary_out = AtomicStream(args.summary, option="--summary")
                outputs.append(summary_out)
            if args.events:
                from .events import EventWriter

                events = EventWriter(args.events)
                outputs.append(events)
            if args.aot:
                from .aot import AotWriter

                aot = AotWriter(args.aot)
                outputs.append(aot)
            fps = source.fps or 1.0 / 0.07
            if args.record:
                from ..report.video import OverlayVideoWriter

                recorder = OverlayVideoWriter(args.record, fps=fps)
                outputs.append(recorder)

            if camera is not None:
                # the decision thresholds of the camera's optics, before the first frame
                try:
                    decision_config_for(camera, vision, 1.0 / fps, decision)
                except InvalidValueError as exc:
                    raise InvalidValueError(f"--camera: {args.camera}: {exc}") from None

            def chain_factory(frame: Any) -> Chain:
                cam = camera
                if cam is None:
                    h, w = frame.image.shape
                    cam = CameraMount(width=int(w), height=int(h), focal_px=float(vision.focal_px))
                    if not args.source.startswith("sim:"):
                        print(f"watch: no --camera: assuming {w}x{h}, f = {cam.focal_px:g} px, looking along the nose",
                              file=sys.stderr)  # fmt: skip
                return Chain(
                    cam,
                    vision,
                    decision_config_for(cam, vision, 1.0 / fps, decision),
                    intruder_size=intruder_size,
                )

            watch = Watch(
                source,
                chain_factory,
                link=link,
                events=events,
                recorder=recorder,
                aot=aot,
                options=WatchOptions(frame_timeout=frame_timeout, los_hz=los_hz, max_frames=args.max_frames),
            )
            if events is not None:
                events.write(
                    "start",
                    source=args.source,
                    speed=speed,
                    mavlink=args.mavlink,
                    intruder_size_m=intruder_size,
                    detector_profile=why,
                    vision=vision.to_dict(),
                )
            # after every start-up check (a failure there stays the run's one error line): the detector
            # counts frames, so thresholds from another frame rate mean another false-alarm rate
            from ..detect.thresholds_file import thresholds_in_use

            th_file = thresholds_in_use(th, vision.detector)
            if th_file is not None and not simulated_source(args.source):
                msg = th_file.frame_rate_mismatch((camera.fps if camera is not None else None) or source.fps)
                if msg:
                    print(f"skysentry: warning: {msg}", file=sys.stderr, flush=True)
            summary = watch.run()
            if events is not None:
                events.write("stop", **summary)
            if summary_out is not None:
                json.dump(clean(summary), summary_out.fh, indent=2)
                summary_out.fh.write("\n")
            for o in outputs:
                if o is recorder and recorder.frames == 0:
                    recorder.abort()
                    continue
                o.close()
            outputs.clear()
        except BaseException:
            for o in outputs:
                o.abort()
            raise
        finally:
            if link is not None:
                link.close()
            source.close()
    lat = summary["latency_collision_s"]
    print(
        f"watch: {summary['frames_processed']} frames processed, {summary['frames_dropped']} dropped, "
        f"{summary['tracks']} track(s), {summary['alerts']} alert(s)"
        + (f", frame → COLLISION median {1e3 * lat['median']:.1f} ms" if lat["n"] else "")
        + (" (stopped by Ctrl-C)" if summary["interrupted"] else ""),
        file=sys.stderr,
    )
    return 0


def _sim_vehicle(args: argparse.Namespace) -> int:
    from .camera import load_camera
    from .vehicle import run_vehicle

    _logging("sim-vehicle")
    _need_pymavlink()
    from .mavlink import check_url

    check_url(args.mavlink)
    camera = load_camera(args.camera) if args.camera else None
    vision = load_vision_config(None, camera)
    out = run_vehicle(
        args.daa,
        mavlink=args.mavlink,
        video=args.video,
        speed=_float(args.speed, "--speed", minimum=0.0),
        vision=vision,
        intruder_size=_float(args.intruder_size, "--intruder-size", minimum=1e-3),
        t_after=_float(args.t_after, "--t-after", minimum=0.1),
        seed=args.seed,
        wait_s=_float(args.wait, "--wait", minimum=0.0),
        summary=args.summary,
        quiet=args.quiet,
        lockstep=args.lockstep,
    )
    return 130 if out["interrupted"] else 0
