"""Frame sources of ``skysentry watch SOURCE`` and the pacing that drops frames rather than lag.

SOURCE is one of

* ``sim:FILE.daa`` — the SIL simulator flies the DAIDALUS scenario (straight lines, no avoidance) and the
  scenes renderer plays the camera (:class:`SimSource`, the closed loop's :func:`skysentry.sim.vision.
  render_sample`); each frame carries the true attitude, range and truth box;
* ``tcp:HOST:PORT`` — the camera stream of ``skysentry sim-vehicle`` (:mod:`skysentry.onboard.stream`;
  frames stamped with the vehicle's clock);
* anything :class:`cv2.VideoCapture` opens — a camera index (``0``), a video file, an RTSP/HTTP URL or a
  GStreamer pipeline (a string containing ``!``) (:class:`OpenCVSource`).

**Pacing** (:class:`LatestFrame`). A live source (camera, stream, ``sim:``, a file with ``--realtime``)
is read by a thread that keeps only the newest frame: when the pipeline is slower than the source, the
frames it could not take are dropped and counted, so the processed frame is never more than one frame
period old plus the processing time. A file without ``--realtime`` is read frame by frame (no drops).
A live source that delivers nothing for ``frame_timeout`` seconds is reopened with backoff
(:class:`OpenCVSource`, the stream) and finally reported as an :class:`~skysentry.errors.InputError`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import socket
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError, InvalidValueError

__all__ = [
    "Frame",
    "FrameSource",
    "LatestFrame",
    "OpenCVSource",
    "RealtimeSource",
    "SimSetup",
    "SimSource",
    "StreamSource",
    "open_source",
    "sim_setup",
]

log = logging.getLogger("skysentry.onboard")


@dataclass
class Frame:
    """One camera frame.

    Attributes
    ----------
    index : int
        Frame number of the source (from 0); gaps are frames the source or the pacing dropped.
    t : float
        Capture time [s] on the source's clock (``clock``).
    image : array (H, W)
        Grey image (uint8 or float32).
    arrival : float
        ``time.monotonic()`` when the frame reached skysentry (latency is measured from here).
    clock : str
        ``"autopilot"`` when ``t`` is on the autopilot's clock (the sim-vehicle stream and ``sim:``; the
        attitude is then interpolated at ``t``), ``"local"`` otherwise (the newest attitude is used).
    attitude : (roll, pitch, yaw) or None
        The true attitude [rad] when the source knows it (``sim:``).
    truth : dict or None
        ``sim:`` only: ``range_m``, ``present``, ``x``, ``y``, ``w``, ``h`` (truth box, pixels).
    """

    index: int
    t: float
    image: NDArray[Any]
    arrival: float = field(default_factory=time.monotonic)
    clock: str = "local"
    attitude: tuple[float, float, float] | None = None
    truth: dict[str, Any] | None = None
    #: Called once the frame has been processed (the lock-step stream's acknowledgement).
    ack: Callable[[], None] | None = None


class FrameSource(ABC):
    """A source of :class:`Frame` objects; :meth:`read` blocks and returns None at the end."""

    #: Whether the source runs on its own clock (frames are dropped when the pipeline is slower).
    live: bool = True
    #: Nominal frame rate [Hz] when known.
    fps: float | None = None
    #: Recoveries (reopened camera, reconnected stream).
    reconnects: int = 0

    def __init__(self, name: str) -> None:
        self.name = name

    @abstractmethod
    def read(self) -> Frame | None: ...

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the device."""


def _grey(img: NDArray[Any]) -> NDArray[Any]:
    import cv2

    if img.ndim == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    return img


class OpenCVSource(FrameSource):
    """A camera index, video file, URL or GStreamer pipeline opened with :class:`cv2.VideoCapture`.

    A live device that fails to deliver is reopened with exponential backoff (0.25 s doubling to 4 s,
    ``reconnect_attempts`` times, each logged and counted in :attr:`reconnects`); a file ends at its last
    frame.
    """

    def __init__(self, spec: str, *, reconnect_attempts: int = 5) -> None:
        super().__init__(spec)
        import cv2

        self._cv2 = cv2
        self.spec = spec
        self.is_file = Path(spec).is_file()
        self.live = not self.is_file
        self.reconnect_attempts = reconnect_attempts
        self._index = 0
        self._t0 = time.monotonic()
        self._cap = self._open()
        fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if math.isfinite(fps) and fps > 0 else None

    def _open(self) -> Any:
        cv2 = self._cv2
        spec = self.spec
        if not spec.isdigit() and "!" not in spec and "://" not in spec and not Path(spec).exists():
            raise InputError(f"SOURCE {spec!r}: no such file (and not a camera index, URL or pipeline)")
        _check_reachable(spec)
        target: Any = int(spec) if spec.isdigit() else spec
        # OpenCV's and FFmpeg's own warnings would add lines to the one-line error contract
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
        logging_mod = getattr(getattr(cv2, "utils", None), "logging", None)
        level = logging_mod.getLogLevel() if logging_mod is not None else None
        if logging_mod is not None:
            logging_mod.setLogLevel(logging_mod.LOG_LEVEL_SILENT)
        try:
            cap = cv2.VideoCapture(spec, cv2.CAP_GSTREAMER) if "!" in spec else cv2.VideoCapture(target)
        finally:
            if logging_mod is not None and level is not None:
                logging_mod.setLogLevel(level)
        if not cap.isOpened():
            cap.release()
            raise InputError(
                f"SOURCE {self.spec!r}: OpenCV cannot open it (camera index, file, URL or pipeline)"
            )
        return cap

    def read(self) -> Frame | None:
        cv2 = self._cv2
        ok, img = self._cap.read()
        if not ok or img is None:
            if self.is_file:
                return None
            img = self._reopen()
        if self.is_file:
            t = float(self._cap.get(cv2.CAP_PROP_POS_MSEC)) / 1000.0
            if not math.isfinite(t) or (t <= 0 and self._index > 0):
                t = self._index / (self.fps or 30.0)
        else:
            t = time.monotonic() - self._t0
        f = Frame(index=self._index, t=t, image=_grey(img))
        self._index += 1
        return f

    def _reopen(self) -> NDArray[Any]:
        delay = 0.25
        for attempt in range(1, self.reconnect_attempts + 1):
            self.reconnects += 1
            log.warning("camera %s stopped delivering frames: reopening (attempt %d)", self.spec, attempt)
            self._cap.release()
            time.sleep(delay)
            delay = min(2 * delay, 4.0)
            with contextlib.suppress(InputError):
                self._cap = self._open()
                ok, img = self._cap.read()
                if ok and img is not None:
                    return img
        raise InputError(
            f"SOURCE {self.spec!r}: the camera stopped delivering frames "
            f"({self.reconnect_attempts} reopen attempts failed)"
        )

    def close(self) -> None:
        self._cap.release()


_DEFAULT_PORTS = {"rtsp": 554, "rtsps": 322, "http": 80, "https": 443, "rtmp": 1935}


def _check_reachable(spec: str) -> None:
    """A camera URL over TCP (rtsp, http, rtmp) whose server refuses or does not answer within 3 s is an
    :class:`InputError` here, before OpenCV and FFmpeg try (and print their own messages)."""
    if "://" not in spec:
        return
    from urllib.parse import urlsplit

    u = urlsplit(spec)
    port_default = _DEFAULT_PORTS.get(u.scheme.lower())
    if port_default is None or not u.hostname:
        return
    try:
        port = u.port or port_default
    except ValueError:
        raise InputError(f"SOURCE {spec!r}: bad port") from None
    try:
        socket.create_connection((u.hostname, port), timeout=3.0).close()
    except OSError as exc:
        raise InputError(
            f"SOURCE {spec!r}: cannot reach {u.hostname}:{port} ({exc.strerror or exc})"
        ) from None


class StreamSource(FrameSource):
    """The ``tcp:HOST:PORT`` camera stream of ``skysentry sim-vehicle`` (:mod:`skysentry.onboard.stream`).

    Connecting retries for ``connect_timeout`` seconds (the vehicle may start later); a stream that breaks
    without its end marker is reconnected with backoff (counted in :attr:`reconnects`).
    """

    def __init__(self, spec: str, *, connect_timeout: float = 10.0, reconnect_attempts: int = 5) -> None:
        from .stream import parse_hostport

        super().__init__(spec)
        self.host, self.port = parse_hostport(spec, option="SOURCE")
        self.connect_timeout = float(connect_timeout)
        self.reconnect_attempts = reconnect_attempts
        self._sock: socket.socket | None = None
        self._connect(self.connect_timeout)

    def _connect(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        delay = 0.05
        last: OSError | None = None
        while True:
            try:
                s = socket.create_connection((self.host, self.port), timeout=2.0)
                s.settimeout(None)
                self._sock = s
                return
            except OSError as exc:
                last = exc
            if time.monotonic() + delay > deadline:
                why = last.strerror if last is not None and last.strerror else last
                raise InputError(f"SOURCE {self.name}: cannot connect to the camera stream ({why})")
            time.sleep(delay)
            delay = min(2 * delay, 1.0)

    def read(self) -> Frame | None:
        from .stream import read_frame

        for attempt in range(self.reconnect_attempts + 1):
            assert self._sock is not None
            try:
                got = read_frame(self._sock)
            except (ConnectionError, OSError) as exc:
                if attempt == self.reconnect_attempts:
                    raise InputError(f"SOURCE {self.name}: camera stream lost ({exc})") from None
                self.reconnects += 1
                log.warning("camera stream %s lost (%s): reconnecting", self.name, exc)
                with contextlib.suppress(OSError):
                    self._sock.close()
                self._connect(min(2.0 * (attempt + 1), 8.0))
                continue
            if got is None:
                return None
            index, t, img, flags = got
            ack = None
            if flags & 1:
                sock = self._sock

                def ack(sock: socket.socket = sock, index: int = index) -> None:
                    from .stream import ACK

                    with contextlib.suppress(OSError):
                        sock.sendall(ACK.pack(index))

            return Frame(index=index, t=t, image=img, clock="autopilot", ack=ack)
        return None  # pragma: no cover

    def close(self) -> None:
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()


class SimSource(FrameSource):
    """``sim:FILE.daa``: the straight-line encounter of a DAIDALUS file rendered as the closed loop does.

    The own craft flies its path without avoidance (``watch`` only alerts); frames are produced on the
    simulator's clock, ``speed`` times faster than real time (0: as fast as they render, not live).

    Parameters
    ----------
    path : str
        The ``.daa`` file (own craft first).
    vision : VisionConfig, optional
        Camera size, focal length, scene and intruder model (default: the closed loop's).
    intruder_size : float
        R [m] (not in ``.daa`` files): 10 m, a Cessna-sized aircraft.
    speed : float
        Multiple of real time (0: unpaced).
    t_after : float
        Seconds simulated after the closest approach.
    """

    def __init__(
        self,
        path: str,
        *,
        vision: Any = None,
        intruder_size: float = 10.0,
        speed: float = 1.0,
        t_after: float = 4.0,
        seed: int = 1,
    ) -> None:
        super().__init__(f"sim:{path}")
        if not math.isfinite(speed) or speed < 0:
            raise InvalidValueError(f"--speed: must be >= 0, got {speed}")
        self.setup = sim_setup(
            path, vision=vision, intruder_size=intruder_size, t_after=t_after, seed=seed, avoidance=False
        )
        self.vision = self.setup.vision
        self.encounter = self.setup.encounter
        self.reference_yaw = self.setup.reference_yaw
        self._sim = self.setup.simulation
        self.speed = float(speed)
        self.live = self.speed > 0
        self.fps = 1.0 / self.encounter.camera.dt
        self._k = 0
        self._t0: float | None = None

    def read(self) -> Frame | None:
        s = self._sim.next_sample()
        if s is None:
            return None
        self._sim.feed(None)
        frame, truth, rng, _ = self.setup.render(self._k, s)
        t = float(s["t"])
        if self.live:
            if self._t0 is None:
                self._t0 = time.monotonic() - t / self.speed
            wait = self._t0 + t / self.speed - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        att = tuple(float(a) for a in s["attitude"])
        f = Frame(
            index=self._k,
            t=t,
            image=frame,
            clock="autopilot",
            attitude=(att[0], att[1], att[2]),
            truth={
                "range_m": rng,
                "present": bool(truth.present),
                "x": float(truth.x),
                "y": float(truth.y),
                "w": float(truth.w),
                "h": float(truth.h),
            },
        )
        self._k += 1
        return f


@dataclass
class SimSetup:
    """A DAIDALUS scenario set up as the closed loop flies it: encounter, step-wise simulation, renderer."""

    vision: Any
    encounter: Any
    simulation: Any
    renderer: Any
    reference_yaw: float
    r_bn_intruder: NDArray[np.float64]
    d_ref: NDArray[np.float64]

    def render(self, k: int, sample: Any) -> tuple[NDArray[Any], Any, float, tuple[float, float]]:
        """Frame ``k`` of ``sample`` (:func:`skysentry.sim.vision.render_sample`)."""
        from ..sim.vision import render_sample

        return render_sample(self.renderer, k, sample, self.r_bn_intruder, self.d_ref)


def sim_setup(
    path: str,
    *,
    vision: Any = None,
    intruder_size: float = 10.0,
    t_after: float = 4.0,
    seed: int = 1,
    avoidance: bool = False,
    decision: dict[str, Any] | None = None,
) -> SimSetup:
    """Read a ``.daa`` scenario and build the closed loop's simulation and renderer for it
    (:func:`skysentry.sim.vision.vision_encounter_config`: the camera's focal length and field of view,
    thresholds derived for f)."""
    from ..scenes import Renderer
    from ..sim import AvoidanceConfig, EncounterConfig, Simulation
    from ..sim.daa import read_daa
    from ..sim.vision import (
        VisionConfig,
        _probe_velocities,
        _velocity_attitude,
        scaled_aircraft,
        vision_encounter_config,
    )

    sc = read_daa(path)
    vis = VisionConfig() if vision is None else vision
    enc = EncounterConfig(
        intruder_size=float(intruder_size),
        states=sc.states,
        # the paper's turn: the vehicle starts it on watch's COLLISION through a synthetic cue whose
        # size rate is made up (vehicle.py), which `safe`'s size checks must not read
        avoidance=AvoidanceConfig(enabled=bool(avoidance), profile="paper"),
        t_after=float(t_after),
        seed=int(seed),
        decision=dict(decision or {}),
        record=True,
    )
    enc = vision_encounter_config(enc, vis, record=True)
    vi, psi_ref = _probe_velocities(enc)
    scene = vis.scene_for(enc.camera.dt, seed=(vis.scene.seed * 1_000_003 + int(seed)) % 2**32)
    renderer = Renderer(scene)
    renderer.aircraft = scaled_aircraft(vis.intruder_model, enc.intruder_size)
    return SimSetup(
        vision=vis,
        encounter=enc,
        simulation=Simulation(enc),
        renderer=renderer,
        reference_yaw=float(psi_ref),
        r_bn_intruder=_velocity_attitude(vi),
        d_ref=np.array([math.cos(psi_ref), math.sin(psi_ref), 0.0]),
    )


class RealtimeSource(FrameSource):
    """A file played at its own frame rate times ``speed`` (``--realtime``): it becomes a live source."""

    def __init__(self, inner: FrameSource, *, speed: float = 1.0) -> None:
        super().__init__(inner.name)
        self.inner = inner
        self.speed = float(speed) if speed > 0 else 1.0
        self.fps = inner.fps
        self.live = True
        self._t0: float | None = None

    def read(self) -> Frame | None:
        f = self.inner.read()
        if f is None:
            return None
        if self._t0 is None:
            self._t0 = time.monotonic() - f.t / self.speed
        wait = self._t0 + f.t / self.speed - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        f.arrival = time.monotonic()
        return f

    def close(self) -> None:
        self.inner.close()


class LatestFrame:
    """Read a live source in a thread and hand out only its newest frame (module docstring).

    :meth:`get` returns the newest frame not yet taken (waiting for one), None at the end of the
    stream, and raises the reader's error or an :class:`InputError` after ``frame_timeout`` seconds
    without a frame. :attr:`dropped` counts frames replaced before they were taken.
    """

    def __init__(self, source: FrameSource, *, frame_timeout: float = 5.0) -> None:
        self.source = source
        self.frame_timeout = float(frame_timeout)
        self.dropped = 0
        self.received = 0
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self._done = False
        self._error: BaseException | None = None
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="frame-reader", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop:
                f = self.source.read()
                with self._cond:
                    if f is None:
                        self._done = True
                        self._cond.notify_all()
                        return
                    f.arrival = time.monotonic()
                    self.received += 1
                    if self._frame is not None:
                        self.dropped += 1
                    self._frame = f
                    self._cond.notify_all()
        except BaseException as exc:  # handed to the consumer
            with self._cond:
                self._error = exc
                self._cond.notify_all()

    def get(self, stop: threading.Event | None = None) -> Frame | None:
        """The newest frame (waiting for one); None at the end of the stream or when ``stop`` is set."""
        deadline = time.monotonic() + self.frame_timeout
        with self._cond:
            while True:
                if self._frame is not None:
                    f, self._frame = self._frame, None
                    return f
                if self._error is not None:
                    raise self._error
                if self._done or (stop is not None and stop.is_set()):
                    return None
                left = deadline - time.monotonic()
                if left <= 0:
                    raise InputError(
                        f"SOURCE {self.source.name}: no frame for {self.frame_timeout:g} s (camera stopped delivering)"
                    )
                self._cond.wait(min(left, 0.1))

    def stop(self) -> None:
        self._stop = True


def open_source(
    spec: str,
    *,
    vision: Any = None,
    speed: float = 1.0,
    realtime: bool = False,
    connect_timeout: float = 10.0,
    sim_factory: Callable[..., FrameSource] | None = None,
) -> FrameSource:
    """Open SOURCE (module docstring); errors name it."""
    if not isinstance(spec, str) or not spec:
        raise InvalidValueError("SOURCE: empty")
    if spec.startswith("sim:"):
        path = spec[4:]
        if not Path(path).is_file():
            raise InputError(f"SOURCE {spec}: {path}: no such file")
        return (sim_factory or SimSource)(path, vision=vision, speed=speed)
    if spec.startswith("tcp:"):
        return StreamSource(spec, connect_timeout=connect_timeout)
    src: FrameSource = OpenCVSource(spec)
    if realtime and not src.live:
        src = RealtimeSource(src, speed=speed)
    return src
