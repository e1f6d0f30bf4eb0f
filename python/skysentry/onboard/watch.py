"""``skysentry watch``: camera frames → detector → image parameters → decision → alerts, per frame.

The chain (:class:`Chain`) is the closed loop's (:mod:`skysentry.sim.vision`) with the simulator replaced
by a live source and the autopilot: the detector (:class:`skysentry.detect.Detector`, seed 000 eq. (1)–(2),
(8)–(9)) on every frame; after a declaration of the seeding rule the loop's
:class:`~skysentry.imageparams.ImageParamsTracker` (:func:`skysentry.sim.vision.image_params_tracker`)
segments the target and ego-motion compensates its centroid with the attitude (seed 001, Section IV); the
sizes pass the loop's running median; the rate estimator and decision of seed 001, Section V
(:class:`skysentry.decide.Decider`, thresholds S_LIM0 = f R_V0 / t_Cdec² (eq. 8) and min √(k f R_V0)
(eq. 6) derived for the camera's focal length by :func:`skysentry.sim.vision.decision_thresholds`) decide C
or NC. Each track (from the tracker's first measurement to its loss) has its own id and decider.

**Attitude.** With ``--mavlink`` the autopilot's ``ATTITUDE`` messages give R_EB; frames stamped on the
autopilot's clock (the sim-vehicle stream) take the attitude interpolated at their capture time, other
frames the newest one. The reference camera is level with the heading the craft had when the track
started (:func:`skysentry.imageparams.camera_to_reference_rotation` with the camera file's mounting).
Without attitude the chain runs image-only (rotation = identity) and says so; when attitude starts (or
stops) arriving the track is restarted, since its coordinates change meaning.

**Alerts.** A track's alert is raised on the first decision step in state C and cleared by a step in
state NC or by the loss of the track (an undecided step keeps it). Each step with a CPA estimate (eq. 3)
also gives the miss distances ``COLLISION`` carries: CPA × an assumed intruder size, split into
horizontal and vertical by the decision frame's geometry (:mod:`skysentry.onboard.miss`).

**Frame path.** Only the chain and the MAVLink send run per frame on the loop's thread; the events, AOT
entries and the annotated video are written by output threads behind bounded queues
(:mod:`skysentry.onboard.outputs`), all of it written out before :meth:`Watch.run` returns.
"""

from __future__ import annotations

import logging
import math
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidValueError, ShapeError
from .camera import CameraMount
from .miss import DEFAULT_INTRUDER_SIZE_M, check_intruder_size, miss_distance
from .outputs import OutputWorker
from .source import Frame, FrameSource, LatestFrame

__all__ = ["Chain", "ChainStep", "Watch", "WatchOptions", "decision_config_for"]

log = logging.getLogger("skysentry.onboard")


def decision_config_for(camera: CameraMount, vision: Any, dt: float, base: Any = None) -> Any:
    """The decision of the chain: ``base`` (a :class:`~skysentry.decide.DecisionConfig`) or the loop's —
    horizon ``vision.horizon``, S_LIM0 and min √(k f R_V0) derived for the camera's focal length
    (eq. 8, eq. 6; :func:`skysentry.sim.vision.decision_thresholds`)."""
    from ..decide import DecisionConfig
    from ..errors import InvalidValueError
    from ..sim.vision import decision_thresholds

    if base is not None:
        return base
    try:
        th = decision_thresholds(float(camera.focal_px), float(dt))
    except InvalidValueError as exc:
        # Section V's derivation has no solution for this optics (e.g. a short focal length whose
        # largest line-of-sight rate exceeds eq. (10)'s bound): say which camera, and the way out
        raise InvalidValueError(f"camera {exc}; give the decision with --decision FILE.json") from None
    return DecisionConfig(
        focal_px=float(camera.focal_px),
        horizon=int(vision.horizon),
        s_lim0=th["s_lim0"],
        sqrt_kfrv0_min=th["sqrt_kfrv0_min"],
    )


def _angles(d: NDArray[np.float64]) -> tuple[float, float]:
    """Azimuth (+ right / east of north) and elevation (+ up) [rad] of a direction in a z-down frame."""
    return math.atan2(d[1], d[0]), math.atan2(-d[2], math.hypot(d[0], d[1]))


@dataclass
class ChainStep:
    """What the chain did with one frame."""

    frame: int
    t: float
    result: Any
    declared: tuple[int, int] | None
    measurement: Any
    fed: tuple[float, float, float, float] | None
    decision: Any
    track_id: int | None
    alert: bool
    alert_changed: bool
    state: str | None
    state_changed: bool
    track_started: bool
    track_lost: int | None
    los: dict[str, float] | None
    #: miss distance of this step's CPA (:mod:`skysentry.onboard.miss`), None without an estimate
    miss: Any = None


class Chain:
    """Detector → image parameters → decision for one camera (module docstring).

    Parameters
    ----------
    camera : CameraMount
        Size, focal length and mounting.
    vision : VisionConfig
        Detector, seeding rule, tracker, fit horizon and size median (the closed loop's defaults).
    decision : DecisionConfig
        Decision parameters (:func:`decision_config_for`).
    intruder_size : float
        Assumed intruder size R [m] that turns the decision's CPA into miss distances
        (:mod:`skysentry.onboard.miss`; default :data:`~skysentry.onboard.miss.DEFAULT_INTRUDER_SIZE_M`).
    """

    def __init__(
        self,
        camera: CameraMount,
        vision: Any,
        decision: Any,
        *,
        intruder_size: float = DEFAULT_INTRUDER_SIZE_M,
    ) -> None:
        from ..decide import Decider
        from ..detect import Detector
        from ..sim.vision import image_params_tracker

        self.camera = camera
        self.vision = vision
        self.intruder_size = check_intruder_size(intruder_size)
        self.decision_config = decision
        self._decider_cls = Decider
        self.detector = Detector((camera.height, camera.width), vision.detector)
        self.tracker = image_params_tracker(vision, camera.intrinsics)
        self._r_bc = camera.camera_to_body
        self._f = float(camera.focal_px)
        self._cx, self._cy = camera.intrinsics.cx, camera.intrinsics.cy
        self.track_id: int | None = None
        self.n_tracks = 0
        self._decider: Any = None
        self._sizes: deque[tuple[float, float]] = deque(maxlen=max(int(vision.size_median), 1))
        self._ref_yaw = 0.0
        self._prev_r: np.ndarray | None = None
        self._alert = False
        self._state: str | None = None
        self._mode: str | None = None
        self.frames = 0

    # -- geometry ---------------------------------------------------------------------------------
    def line_of_sight(
        self, px: float, py: float, attitude: tuple[float, float, float] | None
    ) -> dict[str, float]:
        """Bearing/elevation [deg] of pixel (px, py) in the camera frame, the body frame and, with an
        attitude (roll, pitch, yaw), the NED frame."""
        from ..imageparams import euler_to_rotation

        d_c = np.array([px - self._cx, py - self._cy, self._f])
        # camera frame: x right, y down, z forward → azimuth atan(x/f), elevation atan(−y/√(x²+f²))
        out = {
            "bearing_cam_deg": math.degrees(math.atan2(d_c[0], d_c[2])),
            "elevation_cam_deg": math.degrees(math.atan2(-d_c[1], math.hypot(d_c[0], d_c[2]))),
        }
        d_b = self._r_bc @ d_c
        az, el = _angles(d_b)
        out["bearing_body_deg"], out["elevation_body_deg"] = math.degrees(az), math.degrees(el)
        if attitude is not None:
            d_n = euler_to_rotation(*attitude) @ d_b
            az_n, el_n = _angles(d_n)
            out["bearing_ned_deg"], out["elevation_ned_deg"] = math.degrees(az_n) % 360.0, math.degrees(el_n)
        return out

    def _attitude_motion(self, attitude: tuple[float, float, float] | None) -> tuple[float, float] | None:
        """The scene's image shift since the previous frame from the autopilot's attitude, for a
        detector that compensates camera motion (the real profile); None (the detector's own image
        estimate, or none) without attitude or for the paper profile."""
        if attitude is None or self.detector.config.profile != "real":
            self._prev_r = None
            return None
        from ..detect.motion import shift_from_rotation
        from ..imageparams import euler_to_rotation

        r_now = euler_to_rotation(*attitude) @ self._r_bc
        r_prev, self._prev_r = self._prev_r, r_now
        return None if r_prev is None else shift_from_rotation(r_prev, r_now, self._f)

    def level_rotation(self, attitude: tuple[float, float, float] | None) -> NDArray[np.float64]:
        """R_ND: the decision's camera frame → local level NED (:mod:`skysentry.onboard.miss`): the
        reference camera Rz(ψ_ref)·R_BC with attitude, the camera R_BC (craft assumed level) without."""
        if attitude is None:
            return self._r_bc
        from ..imageparams import euler_to_rotation

        return euler_to_rotation(0.0, 0.0, self._ref_yaw) @ self._r_bc

    def _end_track(self) -> int | None:
        lost = self.track_id
        self.track_id = None
        self._state = None
        self._decider = None
        self._sizes.clear()
        return lost

    def step(self, frame: Frame, attitude: tuple[float, float, float] | None) -> ChainStep:
        """Run one frame (``attitude``: (roll, pitch, yaw) [rad] at its capture time, or None)."""
        from ..imageparams import camera_to_reference_rotation

        img = frame.image
        if img.shape != (self.camera.height, self.camera.width):
            raise ShapeError(
                f"SOURCE: frame {frame.index} is {img.shape[1]}x{img.shape[0]} but the camera is "
                f"{self.camera.width}x{self.camera.height} (the camera changed size)"
            )
        self.frames += 1
        mode = "attitude" if attitude is not None else "image-only"
        lost: int | None = None
        was_state = self._state
        if self._mode is not None and mode != self._mode:
            self.tracker.reset()
            lost = self._end_track()
            was_alert, self._alert = self._alert, False
        else:
            was_alert = self._alert
        self._mode = mode
        res = self.detector.step(img, motion=self._attitude_motion(attitude))
        declared = None
        for d in res.declarations:
            if d.rule == self.vision.rule:
                declared = (int(d.row), int(d.col))
                break
        rotation = None
        if attitude is not None:
            if not self.tracker.active:
                self._ref_yaw = float(attitude[2])
            rotation = camera_to_reference_rotation(
                *attitude, reference_yaw=self._ref_yaw, camera_to_body=self._r_bc
            )
        if declared is None and not self.tracker.active:
            # nothing to seed from: the tracker only advances its clock and does not read the images,
            # so skip the copy of the morphology output (8 MB at 1920 x 1080)
            m = self.tracker.update(img, t=float(frame.t), rotation=rotation, declared=None)
        else:
            # the raw frame as it is: the segmentation converts only its analysis window
            m = self.tracker.update(
                self.detector.morphology_output(),
                t=float(frame.t),
                rotation=rotation,
                declared=declared,
                raw=img,
            )
        started = False
        if self.tracker.active and self.track_id is None:
            self.n_tracks += 1
            self.track_id = self.n_tracks
            self._decider = self._decider_cls(self.decision_config)
            started = True
        fed = None
        ds = None
        los = None
        miss = None
        if m is not None and self.track_id is not None:
            c = m.compensated
            vals = (c.x, c.y, c.sx, c.sy)
            if all(math.isfinite(v) for v in vals) and c.sx > 0 and c.sy > 0:
                meas = [float(v) for v in vals]
                self._sizes.append((meas[2], meas[3]))
                n = int(self.vision.size_median)
                if n > 1:
                    recent = np.asarray(self._sizes)
                    meas[2], meas[3] = (float(v) for v in np.median(recent, axis=0))
                fed = (meas[0], meas[1], meas[2], meas[3])
                ds = self._decider.step(float(frame.t), *fed)
                self._state = ds.state
                if ds.state == "collision":
                    self._alert = True
                elif ds.state == "non-collision":
                    self._alert = False
                if ds.cpa is not None:
                    miss = miss_distance(
                        ds.cpa,
                        (fed[2], fed[3]),
                        intruder_size=self.intruder_size,
                        rotation=self.level_rotation(attitude),
                    )
            los = self.line_of_sight(m.measured.x, m.measured.y, attitude)
            los["size_rad"] = max(m.measured.sx, m.measured.sy) / self._f
        if not self.tracker.active and self.track_id is not None:
            lost = self._end_track()
            self._alert = False
        return ChainStep(
            frame=frame.index,
            t=float(frame.t),
            result=res,
            declared=declared,
            measurement=m,
            fed=fed,
            decision=ds,
            track_id=self.track_id if self.track_id is not None else lost,
            alert=self._alert,
            alert_changed=self._alert != was_alert,
            state=self._state,
            state_changed=self._state != was_state and self._state is not None,
            track_started=started,
            track_lost=lost,
            los=los,
            miss=miss,
        )


@dataclass
class WatchOptions:
    """Run options of :class:`Watch` (rates in Hz, times in s)."""

    collision_hz: float = 1.0
    los_hz: float = 15.0
    frame_timeout: float = 5.0
    attitude_wait: float = 0.05
    img_pattern: str = "frame{index:06d}.png"
    max_frames: int | None = None
    #: bound of the output thread's queue (items; :mod:`skysentry.onboard.outputs`)
    output_queue: int = 32
    extra: dict[str, Any] = field(default_factory=dict)


class Watch:
    """The onboard loop: a source, the chain and the outputs (events, MAVLink, video, AOT).

    :meth:`run` returns the run summary (frames received, processed, dropped, alerts, latencies, link
    counters). Ctrl-C or SIGTERM (when run in the main thread) ends the run after the current frame, a
    second one at once; either way every output is flushed and the summary says ``"interrupted": true``.
    """

    def __init__(
        self,
        source: FrameSource,
        chain_factory: Callable[[Frame], Chain],
        *,
        link: Any = None,
        events: Any = None,
        recorder: Any = None,
        aot: Any = None,
        options: WatchOptions | None = None,
        on_step: Callable[[Frame, ChainStep], None] | None = None,
    ) -> None:
        self.source = source
        self.chain_factory = chain_factory
        self.chain: Chain | None = None
        self.link = link
        self.events = events
        self.recorder = recorder
        self.aot = aot
        self.opt = options or WatchOptions()
        self.on_step = on_step
        self.latency_collision: list[float] = []
        self.latency_frame: list[float] = []
        self.alerts = 0
        self.collision_sent = 0
        self.clear_sent = 0
        self.stale_attitude = 0
        self.attitude_mode: str | None = None
        #: the real profile's noise gate as last reported (None: not yet, or no gate)
        self.noise_coarse: bool | None = None
        self._last_collision: dict[int, float] = {}
        self._last_los: dict[int, float] = {}
        self._stop = threading.Event()
        self._worker: OutputWorker | None = None
        self._video_worker: OutputWorker | None = None
        self._worker_counters: dict[str, Any] | None = None

    # -- attitude -----------------------------------------------------------------------------------
    def _attitude_for(self, frame: Frame) -> tuple[tuple[float, float, float] | None, str]:
        link = self.link
        if link is not None and link.attitude.count > 0:
            if frame.clock == "autopilot":
                deadline = time.monotonic() + self.opt.attitude_wait
                while True:
                    latest = link.attitude.latest()
                    if latest is not None and latest.t >= frame.t - 1e-6:
                        break
                    if time.monotonic() >= deadline:
                        break
                    time.sleep(0.001)
                s = link.attitude.at(frame.t)
                if s is None:
                    self.stale_attitude += 1
                    s = link.attitude.latest()
            else:
                s = link.attitude.latest()
                if s is not None and time.monotonic() - s.arrival > 1.0:
                    self.stale_attitude += 1
                    s = None
            if s is not None:
                return (s.roll, s.pitch, s.yaw), "autopilot"
        if link is None and frame.attitude is not None:
            return frame.attitude, "source"
        return None, "none"

    def _noise_gate(self, frame: Frame, st: ChainStep) -> None:
        """Tell the operator when the real profile's noise gate switches the evidence to the coarse
        scales and back (stderr, STATUSTEXT; a ``noise`` event on every change, the first included)."""
        coarse = getattr(st.result, "coarse", None)
        sigma = getattr(st.result, "noise_sigma", None)
        if coarse is None or sigma is None or coarse == self.noise_coarse:
            return  # the paper profile, the gate off, or no change
        sigma = float(sigma)
        if coarse or self.noise_coarse is not None:
            state = "on" if coarse else "off"
            self._say(f"noise {sigma:.1f} steps: coarse scales {state}")
        self._emit("noise", frame=frame.index, t=frame.t, sigma=sigma, coarse=bool(coarse))
        self.noise_coarse = bool(coarse)

    def _say(self, text: str, *, severity: int | None = None) -> None:
        print(f"watch: {text}", file=sys.stderr, flush=True)
        if self.link is not None:
            self.link.send_statustext(f"skysentry: {text}"[:50], severity=severity)

    # -- outputs ------------------------------------------------------------------------------------
    def _mavlink(self, frame: Frame, st: ChainStep) -> None:
        link = self.link
        if link is None:
            return
        mu = link.mavutil.mavlink
        now = time.monotonic()
        tid = st.track_id
        t_tc = st.decision.t_tc if st.decision is not None else None
        if tid is not None and st.alert:
            last = self._last_collision.get(tid)
            if st.alert_changed or last is None or now - last >= 1.0 / self.opt.collision_hz:
                if link.send_collision(
                    tid, threat_level=mu.MAV_COLLISION_THREAT_LEVEL_HIGH, t_tc=t_tc, **_miss_fields(st.miss)
                ):
                    self.collision_sent += 1
                    if st.alert_changed:
                        self.latency_collision.append(time.monotonic() - frame.arrival)
                self._last_collision[tid] = now
        elif tid is not None and st.alert_changed:
            if link.send_collision(
                tid, threat_level=mu.MAV_COLLISION_THREAT_LEVEL_NONE, t_tc=t_tc, **_miss_fields(st.miss)
            ):
                self.clear_sent += 1
            self._last_collision.pop(tid, None)
        if st.los is not None and st.track_id is not None and st.track_lost is None:
            last = self._last_los.get(st.track_id)
            if last is None or now - last >= 1.0 / self.opt.los_hz - 1e-4:
                link.send_los(
                    st.track_id,
                    t=frame.t,
                    azimuth=math.radians(st.los["bearing_body_deg"]),
                    elevation=math.radians(st.los["elevation_body_deg"]),
                    size_rad=st.los["size_rad"],
                )
                self._last_los[st.track_id] = now
        if st.alert_changed and tid is not None:
            if st.alert:
                ttc = f" t_TC {t_tc:.1f} s" if t_tc is not None else ""
                self._say(f"track {tid} COLLISION{ttc}", severity=mu.MAV_SEVERITY_WARNING)
            else:
                self._say(f"track {tid} cleared", severity=mu.MAV_SEVERITY_NOTICE)

    def _events(self, frame: Frame, st: ChainStep, attitude: Any, own_position: Any = None) -> None:
        """Write the frame's events (runs on the output thread: :mod:`skysentry.onboard.outputs`)."""
        ev = self.events
        if ev is None:
            return
        base = {"frame": frame.index, "t": frame.t}
        if st.declared is not None:
            row, col = st.declared
            stat = next(
                (d.statistic for d in st.result.declarations if d.rule == self.chain.vision.rule), None
            )  # type: ignore[union-attr]
            ev.write(
                "detection",
                **base,
                rule=self.chain.vision.rule,  # type: ignore[union-attr]
                pixel=[col, row],
                statistic=stat,
                **self.chain.line_of_sight(float(col), float(row), attitude),  # type: ignore[union-attr]
            )
        m = st.measurement
        if m is not None and st.track_id is not None and st.track_lost is None:
            d = st.decision
            ev.write(
                "track",
                **base,
                track_id=st.track_id,
                pixel=[m.measured.x, m.measured.y],
                size_px=[m.measured.sx, m.measured.sy],
                image_params=list(st.fed) if st.fed is not None else None,
                compensated=attitude is not None,
                rates=list(d.rates) if d is not None and d.rates is not None else None,
                cpa=list(d.cpa) if d is not None and d.cpa is not None else None,
                t_tc=d.t_tc if d is not None else None,
                state=d.state if d is not None else "undecided",
                miss=st.miss.to_dict() if st.miss is not None else None,
                own_position=own_position,
                **(st.los or {}),
            )
        if (st.alert_changed or st.state_changed) and st.track_id is not None:
            d = st.decision
            ev.write(
                "decision",
                **base,
                track_id=st.track_id,
                state=st.state,
                alert=st.alert,
                alert_changed=st.alert_changed,
                reason=("decision" if st.track_lost is None else "track lost"),
                t_tc=d.t_tc if d is not None else None,
                cpa=list(d.cpa) if d is not None and d.cpa is not None else None,
                miss=st.miss.to_dict() if st.miss is not None else None,
                rates=list(d.rates) if d is not None and d.rates is not None else None,
            )
        if st.track_lost is not None:
            ev.write("track_lost", **base, track_id=st.track_lost)

    def _own_position(self) -> list[float] | None:
        """[lat, lon [deg], altitude AMSL [m]] from the latest GLOBAL_POSITION_INT, if any."""
        p = getattr(self.link, "position", None) if self.link is not None else None
        if p is None:
            return None
        return [p.lat / 1e7, p.lon / 1e7, p.alt / 1000.0]

    def _record(self, frame: Frame, st: ChainStep, *, video: bool = True, aot: bool = True) -> None:
        """Annotated video frame and AOT entry (runs on the output thread)."""
        m = st.measurement
        box = None
        if m is not None and all(
            math.isfinite(v) for v in (m.measured.x, m.measured.y, m.measured.sx, m.measured.sy)
        ):
            box = (m.measured.x, m.measured.y, m.measured.sx, m.measured.sy)
        r = st.result
        peak = (float(r.greedy1_peak[1]), float(r.greedy1_peak[0]))
        d = st.decision
        lines = [
            f"frame {frame.index}  t {frame.t:7.2f} s",
            f"greedy1 {r.greedy1:.3f}  greedy2 {r.greedy2:.3f}  ISD -log10 {r.isd_log10:.2f}",
            ("ALERT C" if st.alert else (d.state if d is not None else "no track"))
            + (f"  t_TC {d.t_tc:.1f} s" if d is not None and d.t_tc is not None else ""),
        ]
        if video and self.recorder is not None:
            self.recorder.write(frame.image, box=box, crosshair=peak, text=lines)
        if aot and self.aot is not None:
            from .aot import aot_score, detection_entry

            dets = []
            if box is not None and st.track_id is not None and st.track_lost is None:
                stat = getattr(r, self.chain.vision.rule, r.greedy1)  # type: ignore[union-attr]
                dets.append(
                    detection_entry(
                        st.track_id, box[0], box[1], box[2], box[3], aot_score(self.chain.vision.rule, stat)
                    )
                )  # type: ignore[union-attr]
            self.aot.add(self.opt.img_pattern.format(index=frame.index), dets)

    def _emit(self, event: str, **fields: Any) -> None:
        """An event, in order with the frames' events (on the output thread when there is one)."""
        if self.events is None:
            return
        if self._worker is not None:
            self._worker.submit(partial(self.events.write, event, **fields))
        else:
            self.events.write(event, **fields)

    def _outputs(self, frame: Frame, st: ChainStep, attitude: Any) -> None:
        """Hand the frame's outputs to the output threads (events and AOT in order; from a live source
        a video frame is dropped, counted, when the writer is behind by the queue's length)."""
        w = self._worker
        if w is None:
            return
        if self.events is not None:
            w.submit(self._events, frame, st, attitude, self._own_position())
        if self.aot is not None:
            w.submit(partial(self._record, frame, st, video=False))
        if self.recorder is not None and self._video_worker is not None:
            # a live source has a deadline: drop a video frame rather than wait; a file played frame
            # by frame has none, and its recording keeps every frame
            self._video_worker.submit(
                partial(self._record, frame, st, aot=False), droppable=bool(self.source.live)
            )

    # -- the loop -------------------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask the loop to end after the current frame."""
        self._stop.set()

    def run(self) -> dict[str, Any]:
        pacer = LatestFrame(self.source, frame_timeout=self.opt.frame_timeout) if self.source.live else None
        processed = 0
        interrupted = False
        t_start = time.monotonic()
        last_frame_t: float | None = None
        skipped_time = 0
        old: dict[int, Any] = {}
        stopped_by_signal = []

        def on_signal(signum: int, _frame: Any) -> None:
            # the first Ctrl-C (or SIGTERM) ends the run after the current frame; a second one at once
            if stopped_by_signal:
                raise KeyboardInterrupt
            stopped_by_signal.append(signum)
            self._stop.set()

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, on_signal)
        if self.events is not None or self.recorder is not None or self.aot is not None:
            # events and AOT entries (small, never dropped) on one thread; the video (slow, its frames
            # dropped when the writer is behind) on another, so that it never holds up the events
            self._worker = OutputWorker(self.opt.output_queue)
            if self.recorder is not None:
                self._video_worker = OutputWorker(self.opt.output_queue)
        completed = False
        try:
            while not self._stop.is_set():
                frame = pacer.get(self._stop) if pacer is not None else self.source.read()
                if frame is None:
                    break
                if last_frame_t is not None and frame.t <= last_frame_t:
                    skipped_time += 1
                    if frame.ack is not None:
                        frame.ack()
                    continue
                last_frame_t = frame.t
                if self.chain is None:
                    self.chain = self.chain_factory(frame)
                    if self.events is not None:
                        cam = self.chain.camera
                        self._emit(
                            "camera",
                            frame=frame.index,
                            t=frame.t,
                            camera=cam.to_dict(),
                            hfov_deg=cam.hfov_deg,
                            decision=self.chain.decision_config.to_dict(),
                        )
                attitude, mode = self._attitude_for(frame)
                if mode != self.attitude_mode:
                    if mode == "none":
                        self._say("no attitude: image-only (ego motion not compensated)")
                    else:
                        self._say(f"attitude from the {mode}: ego motion compensated")
                    self._emit("attitude", frame=frame.index, t=frame.t, source=mode)
                    self.attitude_mode = mode
                st = self.chain.step(frame, attitude)
                self._noise_gate(frame, st)
                if st.alert_changed and st.alert:
                    self.alerts += 1
                self._mavlink(frame, st)
                self._outputs(frame, st, attitude)
                self.latency_frame.append(time.monotonic() - frame.arrival)
                processed += 1
                if self.on_step is not None:
                    self.on_step(frame, st)
                if frame.ack is not None:
                    frame.ack()
                if self.opt.max_frames is not None and processed >= self.opt.max_frames:
                    break
            completed = True
        except KeyboardInterrupt:
            interrupted = completed = True
        finally:
            if pacer is not None:
                pacer.stop()
            for sig, handler in old.items():
                signal.signal(sig, handler)
            workers = [w for w in (self._worker, self._video_worker) if w is not None]
            self._worker = self._video_worker = None
            output_error: BaseException | None = None
            for worker in workers:
                # every queued output is written before the run returns (also after Ctrl-C)
                try:
                    worker.close()
                except BaseException as exc:  # noqa: BLE001 - raised below, once all are closed
                    output_error = output_error or exc
            if workers:
                c = [w.counters() for w in workers]
                self._worker_counters = {k: sum(x[k] for x in c) for k in c[0]}
            # after an error of the loop its own exception is the one that propagates
            if output_error is not None and completed:
                raise output_error
        interrupted = interrupted or bool(stopped_by_signal)
        if (
            self.chain is not None
            and self.chain._alert
            and self.link is not None
            and self.chain.track_id is not None
        ):
            # leave no alert standing
            self.link.send_collision(self.chain.track_id, threat_level=0, t_tc=None)
            self.clear_sent += 1
        wall = time.monotonic() - t_start
        received = pacer.received if pacer is not None else processed + skipped_time
        dropped = pacer.dropped if pacer is not None else 0
        summary: dict[str, Any] = {
            "source": self.source.name,
            "frames_received": received,
            "frames_processed": processed,
            "frames_dropped": dropped,
            "frames_out_of_order": skipped_time,
            "source_reconnects": self.source.reconnects,
            "tracks": self.chain.n_tracks if self.chain is not None else 0,
            "alerts": self.alerts,
            "collision_messages": self.collision_sent,
            "clear_messages": self.clear_sent,
            "stale_attitude": self.stale_attitude,
            "wall_s": wall,
            "interrupted": interrupted,
            "latency_frame_s": _stats(self.latency_frame),
            "latency_collision_s": _stats(self.latency_collision),
        }
        if self._worker_counters is not None:
            summary["outputs"] = self._worker_counters
            summary["record_frames_dropped"] = self._worker_counters["dropped"]
        if self.link is not None:
            summary["mavlink"] = self.link.counters()
        return summary


def _miss_fields(miss: Any) -> dict[str, float | None]:
    """``horizontal``/``vertical`` keyword arguments of :meth:`MavlinkLink.send_collision` (None: NaN)."""
    if miss is None:
        return {"horizontal": None, "vertical": None}
    return {"horizontal": miss.horizontal, "vertical": miss.vertical}


def _stats(v: list[float]) -> dict[str, float | int | None]:
    if not v:
        return {"n": 0, "median": None, "p99": None, "max": None}
    a = np.asarray(v)
    return {
        "n": int(a.size),
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def check_speed(speed: float, option: str = "--speed") -> float:
    if not math.isfinite(speed) or speed < 0:
        raise InvalidValueError(f"{option}: must be a number >= 0, got {speed}")
    return float(speed)
