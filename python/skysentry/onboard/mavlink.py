"""MAVLink adapter of the onboard unit (pymavlink, common dialect, MAVLink 2; docs/onboard.md §2).

**Out** (``skysentry watch --mavlink …``), from the unit's own component (default system 1, component
191 = ``MAV_COMP_ID_ONBOARD_COMPUTER``):

* ``HEARTBEAT`` (0) at 1 Hz: type ``MAV_TYPE_ONBOARD_CONTROLLER``, autopilot ``MAV_AUTOPILOT_INVALID``;
* ``COLLISION`` (247) while a track's decision is C: ``src`` = ``MAV_COLLISION_SRC_ADSB`` (the enum has
  no value for a camera; 0 is what ArduPilot's AP_Avoidance and ground stations act on), ``id`` = the
  track id (stable for the track), ``action`` = ``MAV_COLLISION_ACTION_REPORT``, ``threat_level`` =
  ``HIGH`` (2), ``time_to_minimum_delta`` = the decision's t_TC = S/(dS/dt) [s],
  ``altitude_minimum_delta`` and ``horizontal_minimum_delta`` [m] = the decision's CPA (eq. 3) × an assumed
  intruder size, split by the camera's geometry (:mod:`skysentry.onboard.miss`), NaN without an estimate;
  sent at once on the change to C and then at 1 Hz; when the decision returns to NC or the track is lost
  one ``COLLISION`` with ``threat_level`` = ``NONE`` (0) clears it;
* ``DEBUG_VECT`` (250) — the line of sight, since no common-dialect message carries a bearing-only track
  (``TARGET_RELATIVE`` is not in pymavlink's dialects): ``name`` = ``"SKYLOS"`` + track id (mod 10000),
  ``time_usec`` = the frame's capture time [µs] on the autopilot clock when known, ``x`` = azimuth in
  the body frame [rad] (+ right of the nose), ``y`` = elevation in the body frame [rad] (+ up), ``z`` =
  angular size max(S_x, S_y)/f [rad]; at most ``los_hz`` (default 15) per track;
* ``STATUSTEXT`` (253) on state changes (decision, attitude source, link), at most 2 per second.

**In**: ``ATTITUDE`` (30, time_boot_ms, roll/pitch/yaw rad) into a time-stamped history
(:class:`AttitudeHistory`), ``GLOBAL_POSITION_INT`` (33) kept as the latest position. Undecodable bytes
(``BAD_DATA``) are counted in :attr:`MavlinkLink.malformed` and skipped. A link whose receive or send
fails is reopened with exponential backoff (0.5 s doubling to 8 s), each reopen counted in
:attr:`MavlinkLink.reconnects`.
"""

from __future__ import annotations

import bisect
import contextlib
import logging
import math
import os
import re
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from ..errors import InputError, InvalidValueError

__all__ = [
    "COMPONENT_ONBOARD",
    "AttitudeHistory",
    "AttitudeSample",
    "MavlinkLink",
    "check_url",
    "los_name",
]

log = logging.getLogger("skysentry.onboard")

#: MAV_COMP_ID_ONBOARD_COMPUTER
COMPONENT_ONBOARD = 191

_URL = re.compile(r"^(udpin|udpout|udp|udpbcast|tcp|tcpin):([^:]+):(\d{1,5})$")


def _mavutil() -> Any:
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    mavutil.set_dialect("common")
    return mavutil


def check_url(url: str, *, option: str = "--mavlink") -> str:
    """Validate ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcp:HOST:PORT``, ``tcpin:…`` or a serial
    device (``/dev/ttyACM0``, ``/dev/ttyUSB0,57600``, ``COM3``); the message names ``option``."""
    if not isinstance(url, str) or not url:
        raise InvalidValueError(f"{option}: empty")
    m = _URL.match(url)
    if m is not None:
        if not 1 <= int(m.group(3)) <= 65535:
            raise InvalidValueError(f"{option}: port must be in [1, 65535], got {m.group(3)}")
        return url
    if ":" in url.split(",")[0] and not url.upper().startswith("COM"):
        raise InvalidValueError(
            f"{option}: {url!r} is not udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT or a serial device"
        )
    return url


def los_name(track_id: int) -> bytes:
    """``DEBUG_VECT.name`` of a track's line of sight (10 characters at most)."""
    return f"SKYLOS{int(track_id) % 10000}".encode()


@dataclass(frozen=True)
class AttitudeSample:
    """One ``ATTITUDE``: autopilot time [s], arrival (``time.monotonic()``), roll, pitch, yaw [rad]."""

    t: float
    arrival: float
    roll: float
    pitch: float
    yaw: float


class AttitudeHistory:
    """The last ``maxlen`` ``ATTITUDE`` samples; :meth:`at` interpolates at a capture time."""

    def __init__(self, maxlen: int = 512) -> None:
        self._buf: deque[AttitudeSample] = deque(maxlen=maxlen)
        self._lock = threading.Lock()
        self.count = 0

    def add(self, s: AttitudeSample) -> None:
        with self._lock:
            if self._buf and s.t < self._buf[-1].t:
                # the autopilot restarted (time_boot_ms went back): start a new history
                self._buf.clear()
            self._buf.append(s)
            self.count += 1

    def latest(self) -> AttitudeSample | None:
        with self._lock:
            return self._buf[-1] if self._buf else None

    def at(self, t: float, *, max_extrapolate: float = 0.25) -> AttitudeSample | None:
        """Attitude at autopilot time ``t``: linear interpolation between the samples around it (yaw
        unwrapped), the nearest sample within ``max_extrapolate`` seconds outside them, else None."""
        with self._lock:
            buf = list(self._buf)
        if not buf:
            return None
        ts = [s.t for s in buf]
        i = bisect.bisect_left(ts, t)
        if i < len(buf) and ts[i] == t:
            return buf[i]
        if i == 0 or i == len(buf):
            s = buf[0] if i == 0 else buf[-1]
            return s if abs(s.t - t) <= max_extrapolate else None
        a, b = buf[i - 1], buf[i]
        w = (t - a.t) / (b.t - a.t)
        dyaw = math.remainder(b.yaw - a.yaw, 2 * math.pi)
        return AttitudeSample(
            t=t,
            arrival=a.arrival + w * (b.arrival - a.arrival),
            roll=a.roll + w * (b.roll - a.roll),
            pitch=a.pitch + w * (b.pitch - a.pitch),
            yaw=math.remainder(a.yaw + w * dyaw, 2 * math.pi),
        )


class MavlinkLink:
    """One MAVLink endpoint with a receive thread, a heartbeat and reconnection (module docstring).

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcp:HOST:PORT``, ``tcpin:HOST:PORT`` or a serial
        device (``DEVICE[,BAUD]``).
    system, component : int
        Our ids.
    heartbeat : (type, autopilot) or None
        MAV_TYPE / MAV_AUTOPILOT of our ``HEARTBEAT`` (None: the onboard computer's), sent at
        ``heartbeat_hz`` (0: none).
    keep : iterable of str
        Message types queued for :meth:`drain` besides the attitude/position state.
    on_message : callable, optional
        Called (in the receive thread) with every decoded message.
    """

    def __init__(
        self,
        url: str,
        *,
        system: int = 1,
        component: int = COMPONENT_ONBOARD,
        heartbeat: tuple[int, int] | None = None,
        heartbeat_hz: float = 1.0,
        keep: Iterable[str] = (),
        on_message: Callable[[Any], None] | None = None,
        baud: int = 57600,
        option: str = "--mavlink",
    ) -> None:
        self.url = check_url(url, option=option)
        self.option = option
        self.mavutil = _mavutil()
        for what, v in (("system", system), ("component", component)):
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 255:
                raise InvalidValueError(f"{what}: a MAVLink {what} id is an integer in 1–255, got {v!r}")
        self.system, self.component = int(system), int(component)
        self.baud = baud
        if "," in url and _URL.match(url) is None:
            dev, _, b = url.partition(",")
            try:
                self.baud = int(b)
            except ValueError:
                raise InvalidValueError(f"{option}: baud rate {b!r} is not a number") from None
            self._device = dev
        else:
            self._device = url
        self.attitude = AttitudeHistory()
        self.position: Any = None
        self.heartbeats_in = 0
        self.received = 0
        self.malformed = 0
        self.reconnects = 0
        self.send_errors = 0
        self.sent: dict[str, int] = {}
        self._keep = set(keep)
        self._queue: deque[tuple[float, Any]] = deque(maxlen=4096)
        self._on_message = on_message
        self._heartbeat = heartbeat
        self._hb_period = 1.0 / heartbeat_hz if heartbeat_hz > 0 else math.inf
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._broken = threading.Event()
        self._status_times: deque[float] = deque(maxlen=2)
        self.conn = self._open()
        self._t0 = time.monotonic()
        self._rx = threading.Thread(target=self._rx_loop, name="mavlink-rx", daemon=True)
        self._rx.start()
        self._hb = threading.Thread(target=self._hb_loop, name="mavlink-heartbeat", daemon=True)
        if heartbeat_hz > 0:
            self.send_heartbeat()
            self._hb.start()

    # -- connection -------------------------------------------------------------------------------
    def _open(self) -> Any:
        mu = self.mavutil
        m = _URL.match(self.url)
        if m is not None:
            try:
                socket.getaddrinfo(m.group(2), int(m.group(3)))
            except OSError as exc:
                raise InputError(
                    f"{self.option} {self.url}: cannot open the link ({exc.strerror or exc})"
                ) from None
        try:
            conn = mu.mavlink_connection(
                self._device,
                baud=self.baud,
                source_system=self.system,
                source_component=self.component,
                robust_parsing=True,
                retries=0,
                dialect="common",
            )
        except Exception as exc:  # pymavlink raises OSError, SerialException, ValueError …
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            msg = getattr(exc, "strerror", None) or text
            raise InputError(f"{self.option} {self.url}: cannot open the link ({msg})") from None
        if conn is None:
            raise InputError(f"{self.option} {self.url}: cannot open the link")
        with contextlib.suppress(Exception):
            conn.WIRE_PROTOCOL_VERSION = "2.0"
        return conn

    def _reopen(self) -> None:
        delay = 0.5
        while not self._stop.is_set():
            self.reconnects += 1
            log.warning(
                "MAVLink %s broken: reopening in %.1f s (attempt %d)", self.url, delay, self.reconnects
            )
            if self._stop.wait(delay):
                return
            with contextlib.suppress(Exception):
                self.conn.close()
            try:
                self.conn = self._open()
                self._broken.clear()
                log.warning("MAVLink %s reopened", self.url)
                return
            except InputError:
                delay = min(2 * delay, 8.0)

    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            if self._broken.is_set():
                self._reopen()
                continue
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except Exception as exc:  # a vanished serial device, a reset socket …
                if self._stop.is_set():
                    return
                log.warning("MAVLink %s receive failed: %s", self.url, exc)
                self._broken.set()
                continue
            if msg is None:
                continue
            self._handle(msg)

    def _handle(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            self.malformed += 1
            if self.malformed in (1, 10, 100, 1000):
                log.warning("MAVLink %s: %d undecodable message(s) skipped", self.url, self.malformed)
            return
        self.received += 1
        now = time.monotonic()
        if mtype == "ATTITUDE":
            vals = (msg.roll, msg.pitch, msg.yaw)
            if all(math.isfinite(v) for v in vals):
                self.attitude.add(AttitudeSample(msg.time_boot_ms / 1000.0, now, *vals))
            else:
                self.malformed += 1
        elif mtype == "GLOBAL_POSITION_INT":
            self.position = msg
        elif mtype == "HEARTBEAT":
            self.heartbeats_in += 1
        if mtype in self._keep:
            self._queue.append((now, msg))
        if self._on_message is not None:
            self._on_message(msg)

    def _hb_loop(self) -> None:
        while not self._stop.wait(self._hb_period):
            self.send_heartbeat()

    # -- sending ----------------------------------------------------------------------------------
    def _send(self, name: str, fn: Callable[[Any], None]) -> bool:
        if self._broken.is_set():
            self.send_errors += 1
            return False
        with self._send_lock:
            try:
                fn(self.conn.mav)
            except OSError as exc:
                self.send_errors += 1
                if self.send_errors in (1, 10, 100, 1000):
                    log.warning("MAVLink %s: sending %s failed (%s)", self.url, name, exc.strerror or exc)
                self._broken.set()
                return False
        self.sent[name] = self.sent.get(name, 0) + 1
        return True

    def send_heartbeat(self) -> bool:
        mu = self.mavutil.mavlink
        typ, ap = self._heartbeat or (mu.MAV_TYPE_ONBOARD_CONTROLLER, mu.MAV_AUTOPILOT_INVALID)
        return self._send("HEARTBEAT", lambda m: m.heartbeat_send(typ, ap, 0, 0, mu.MAV_STATE_ACTIVE))

    def send_collision(
        self,
        track_id: int,
        *,
        threat_level: int,
        t_tc: float | None,
        horizontal: float | None = None,
        vertical: float | None = None,
    ) -> bool:
        """``COLLISION`` (247) for ``track_id`` (module docstring); a value that is None or not finite
        goes out as NaN, the common dialect's unknown float (:mod:`skysentry.onboard.miss`)."""
        mu = self.mavutil.mavlink
        ttm, hor, ver = (
            float(v) if v is not None and math.isfinite(v) else math.nan for v in (t_tc, horizontal, vertical)
        )
        return self._send(
            "COLLISION",
            lambda m: m.collision_send(
                mu.MAV_COLLISION_SRC_ADSB,
                int(track_id),
                mu.MAV_COLLISION_ACTION_REPORT,
                int(threat_level),
                ttm,
                ver,
                hor,
            ),
        )

    def send_los(self, track_id: int, *, t: float, azimuth: float, elevation: float, size_rad: float) -> bool:
        """``DEBUG_VECT`` (250) line of sight (module docstring); ``t`` [s] → ``time_usec``."""
        return self._send(
            "DEBUG_VECT",
            lambda m: m.debug_vect_send(
                los_name(track_id),
                max(int(round(t * 1e6)), 0),
                float(azimuth),
                float(elevation),
                float(size_rad),
            ),
        )

    def send_statustext(self, text: str, *, severity: int | None = None, force: bool = False) -> bool:
        """``STATUSTEXT`` (≤ 50 characters, ≤ 2 per second unless ``force``)."""
        mu = self.mavutil.mavlink
        now = time.monotonic()
        if not force and len(self._status_times) == 2 and now - self._status_times[0] < 1.0:
            return False
        self._status_times.append(now)
        sev = mu.MAV_SEVERITY_INFO if severity is None else severity
        data = text.encode("ascii", "replace")[:50]
        return self._send("STATUSTEXT", lambda m: m.statustext_send(sev, data))

    def send_attitude(
        self, t: float, roll: float, pitch: float, yaw: float, rates: tuple[float, float, float]
    ) -> bool:
        return self._send(
            "ATTITUDE", lambda m: m.attitude_send(int(round(t * 1000)), roll, pitch, yaw, *rates)
        )

    def send_global_position(
        self,
        t: float,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        rel_alt_m: float,
        vel_ned: tuple[float, float, float],
        hdg_deg: float,
    ) -> bool:
        vn, ve, vd = vel_ned
        return self._send(
            "GLOBAL_POSITION_INT",
            lambda m: m.global_position_int_send(
                int(round(t * 1000)),
                int(round(lat_deg * 1e7)),
                int(round(lon_deg * 1e7)),
                int(round(alt_m * 1000)),
                int(round(rel_alt_m * 1000)),
                int(round(vn * 100)),
                int(round(ve * 100)),
                int(round(vd * 100)),
                int(round(hdg_deg * 100)) % 36000,
            ),
        )

    # -- receiving ----------------------------------------------------------------------------------
    def drain(self) -> list[tuple[float, Any]]:
        """The queued messages of the ``keep`` types received since the last call, oldest first."""
        out = []
        while self._queue:
            out.append(self._queue.popleft())
        return out

    def counters(self) -> dict[str, Any]:
        return {
            "received": self.received,
            "malformed": self.malformed,
            "reconnects": self.reconnects,
            "send_errors": self.send_errors,
            "sent": dict(self.sent),
            "attitude_messages": self.attitude.count,
            "heartbeats_in": self.heartbeats_in,
        }

    def close(self) -> None:
        self._stop.set()
        self._rx.join(timeout=1.0)
        if self._hb.is_alive():
            self._hb.join(timeout=1.0)
        with contextlib.suppress(Exception):
            self.conn.close()
