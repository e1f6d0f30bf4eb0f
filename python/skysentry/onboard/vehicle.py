"""``skysentry sim-vehicle FILE.daa``: the SIL simulator's own craft as a MAVLink vehicle (docs/onboard.md §3).

The Aerosonde 6-DoF, autopilot and Section V avoidance of the simulator (:class:`skysentry.sim.Simulation`,
Rust core) fly the scenario's own craft on the simulator clock, ``speed`` times faster than real time. At
every camera sample (Δt = 0.07 s) the vehicle

1. sends ``ATTITUDE`` (time_boot_ms = simulator time) and ``GLOBAL_POSITION_INT`` (NED → lat/lon about
   a home point, flat earth) as system 1, component 1 (autopilot), and ``HEARTBEAT`` at 1 Hz
   (MAV_TYPE_FIXED_WING);
2. renders the camera frame as the closed loop does (:func:`skysentry.sim.vision.render_sample`) and
   offers it on the ``--video tcp:HOST:PORT`` stream (:mod:`skysentry.onboard.stream`);
3. reads what ``watch`` sent: ``COLLISION`` (threat level ≥ 1: a threat, 0: cleared) and the
   ``DEBUG_VECT`` line of sight ``SKYLOS<id>`` (body azimuth/elevation at the frame's capture time).

**Reacting to COLLISION.** The core starts its Section V avoidance — turn towards the intruder until it is
at ±80°, hold it there, return to the path — on its own decision logic's first decision, and steers the
hold with the line of sight of the measurements it is fed; it has no other entry point. So until a
``COLLISION`` arrives the vehicle feeds it nothing (its own decision stays silent), and on the first
``COLLISION`` it feeds a three-sample *collision cue* at the intruder's line of sight (the reference-camera
projection of the latest ``DEBUG_VECT`` direction, rotated to NED with the attitude at its capture time,
with a growing size): with the vehicle's fit horizon N = 3 the core decides C on the third cue sample,
0.14 s later, and starts the turn towards that line of sight. Afterwards each new line of sight is fed
(the hold tracks it); without one the core holds its last course command. The turn is the simulator's;
the trigger is watch's ``COLLISION``.

The run ends at the simulator's end time (closest approach + ``t_after``); the summary (``--summary``)
gives the true crossing time t_c, the simulator time at which the first ``COLLISION`` arrived, the true
time to collision then, whether and when the avoidance started, and the separations and NMAC flags with
and without the avoidance (the core's shadow aircraft flies the path without it).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections import deque
from typing import Any

import numpy as np

from ..errors import InputError
from .events import AtomicStream, clean

__all__ = ["HOME", "ned_to_geodetic", "run_vehicle"]

#: Home point of the flat-earth conversion (lat, lon [deg], altitude AMSL [m]).
HOME = (47.397742, 8.545594, 488.0)
_R_EARTH = 6_378_137.0


def ned_to_geodetic(
    n: float, e: float, d: float, home: tuple[float, float, float] = HOME
) -> tuple[float, float, float]:
    """Flat-earth NED [m] → (lat, lon [deg], altitude AMSL [m]) about ``home`` (small distances)."""
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(n / _R_EARTH)
    lon = lon0 + math.degrees(e / (_R_EARTH * math.cos(math.radians(lat0))))
    return lat, lon, alt0 - d


def los_to_reference(
    azimuth: float,
    elevation: float,
    attitude: tuple[float, float, float],
    reference_yaw: float,
    focal_px: float,
) -> tuple[float, float] | None:
    """A body-frame line of sight (azimuth + right, elevation + up [rad]) at ``attitude`` as the
    reference-camera pixel (x, y) the core's avoidance reads its line of sight from (None behind it)."""
    from ..imageparams import euler_to_rotation
    from ..sim.vision import ned_to_camera

    d_b = np.array(
        [
            math.cos(elevation) * math.cos(azimuth),
            math.cos(elevation) * math.sin(azimuth),
            -math.sin(elevation),
        ]
    )
    d_n = euler_to_rotation(*attitude) @ d_b
    q = ned_to_camera(0.0, 0.0, reference_yaw) @ d_n
    if q[2] <= 1e-6:
        return None
    return float(focal_px * q[0] / q[2]), float(focal_px * q[1] / q[2])


def run_vehicle(
    daa: str,
    *,
    mavlink: str,
    video: str = "tcp:127.0.0.1:5600",
    speed: float = 1.0,
    vision: Any = None,
    intruder_size: float = 10.0,
    t_after: float = 4.0,
    seed: int = 1,
    wait_s: float = 30.0,
    summary: str | None = None,
    quiet: bool = False,
    lockstep: bool = False,
) -> dict[str, Any]:
    """Fly the vehicle (module docstring) and return its summary.

    ``lockstep``: wait for watch to finish each frame before the next (the camera stream's lock-step,
    :mod:`skysentry.onboard.stream`): no frame is dropped, the simulation runs at most ``speed`` times
    real time and slower when watch is slower — as PX4 SITL runs in lock-step with its simulator.
    """
    from ..decide import ThresholdInputs, derive_thresholds
    from .mavlink import MavlinkLink
    from .source import sim_setup
    from .stream import FrameStreamServer, parse_hostport
    from .watch import check_speed

    speed = check_speed(speed)
    if speed == 0:
        speed = math.inf
    host, port = parse_hostport(video, option="--video")
    if summary:
        # an unwritable --summary fails now, not after the flight (its file is written at the end)
        AtomicStream(summary, option="--summary").abort()
    setup = sim_setup(
        daa, vision=vision, intruder_size=intruder_size, t_after=t_after, seed=seed, avoidance=True,
        decision={"horizon": 3},
    )  # fmt: skip
    sim = setup.simulation
    f = float(setup.vision.focal_px)
    dt = float(setup.encounter.camera.dt)
    t_cdec = float(derive_thresholds(ThresholdInputs(focal_px=f, dt=dt))["t_Cdec_UAV"])
    from pymavlink.dialects.v20 import common as mav

    server = FrameStreamServer(host, port, lockstep=lockstep)
    link = None
    try:
        link = MavlinkLink(
            mavlink,
            system=1,
            component=1,
            heartbeat=(mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_GENERIC),
            keep=("COLLISION", "DEBUG_VECT", "STATUSTEXT"),
        )
        return _fly(setup, sim, server, link, speed=speed, f=f, t_cdec=t_cdec, wait_s=wait_s, summary=summary,
                    quiet=quiet, daa=daa, video=f"tcp:{host}:{server.port}")  # fmt: skip
    finally:
        server.close()
        if link is not None:
            link.close()


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        print(f"sim-vehicle: {text}", file=sys.stderr, flush=True)


def _fly(setup: Any, sim: Any, server: Any, link: Any, *, speed: float, f: float, t_cdec: float, wait_s: float,
         summary: str | None, quiet: bool, daa: str, video: str) -> dict[str, Any]:  # fmt: skip
    _say(quiet, f"camera stream on {video}; waiting up to {wait_s:g} s for watch to connect")
    deadline = time.monotonic() + wait_s
    while not server.connected:
        if time.monotonic() > deadline:
            raise InputError(f"--video {video}: no watch connected within {wait_s:g} s (--wait)")
        time.sleep(0.02)
    _say(quiet, f"watch connected; flying {daa} at {speed:g}x real time")
    psi_ref = setup.reference_yaw
    atts: deque[tuple[float, tuple[float, float, float]]] = deque(maxlen=400)
    prev: dict[str, Any] | None = None
    t0_wall: float | None = None
    k = 0
    collision_rx: list[dict[str, Any]] = []
    clears: list[float] = []
    n_los = 0
    los: tuple[float, float, float] | None = None  # (t_frame, az, el)
    los_fed_t = -math.inf
    cue = 0
    cue_xy: tuple[float, float] | None = None
    size = 1.0
    interrupted = False
    late = 0
    try:
        while True:
            s = sim.next_sample()
            if s is None:
                break
            t = float(s["t"])
            if t0_wall is None:
                t0_wall = time.monotonic() - t / speed
            wait = t0_wall + t / speed - time.monotonic() if math.isfinite(speed) else 0.0
            if wait > 0:
                time.sleep(wait)
            elif wait < -0.5 * setup.encounter.camera.dt:
                late += 1
            att = tuple(float(a) for a in s["attitude"])
            own = np.asarray(s["own_pos"], dtype=float)
            if prev is not None:
                h = t - prev["t"]
                rates = tuple(
                    math.remainder(a - b, 2 * math.pi) / h for a, b in zip(att, prev["att"], strict=True)
                )
                vel = tuple((own - prev["own"]) / h)
            else:
                rates, vel = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
            prev = {"t": t, "att": att, "own": own}
            atts.append((t, att))  # type: ignore[arg-type]
            link.send_attitude(t, *att, rates)  # type: ignore[arg-type]
            lat, lon, alt = ned_to_geodetic(*own)
            hdg = (
                math.degrees(math.atan2(vel[1], vel[0])) % 360.0 if math.hypot(vel[0], vel[1]) > 0.1 else 0.0
            )
            link.send_global_position(t, lat, lon, alt, -own[2], vel, hdg)  # type: ignore[arg-type]
            frame, _, _, _ = setup.render(k, s)
            server.send(k, t, frame)
            k += 1
            for _, msg in link.drain():
                mtype = msg.get_type()
                if mtype == "COLLISION":
                    if msg.threat_level >= 1:
                        if not collision_rx:
                            res_tc = sim.result().t_c
                            _say(quiet, f"COLLISION from watch at t = {t:.2f} s (track {msg.id}, threat "
                                        f"{msg.threat_level}, t_TC est {msg.time_to_minimum_delta:.1f} s, "
                                        f"true {res_tc - t:.1f} s)")  # fmt: skip
                        collision_rx.append({"t": t, "id": int(msg.id), "threat_level": int(msg.threat_level),
                                             "time_to_minimum_delta": float(msg.time_to_minimum_delta),
                                             "horizontal_minimum_delta": float(msg.horizontal_minimum_delta),
                                             "altitude_minimum_delta": float(msg.altitude_minimum_delta)})  # fmt: skip
                    else:
                        clears.append(t)
                elif mtype == "DEBUG_VECT" and msg.name.startswith("SKYLOS"):
                    n_los += 1
                    los = (msg.time_usec / 1e6, float(msg.x), float(msg.y))
            meas = None
            if collision_rx and los is not None:
                att_los = _attitude_at(atts, los[0])
                xy = los_to_reference(los[1], los[2], att_los, psi_ref, f) if att_los is not None else None
                if cue < 3:
                    if cue_xy is None:
                        cue_xy = xy
                    if cue_xy is not None:
                        meas = [cue_xy[0], cue_xy[1], size, size]
                        cue += 1
                elif xy is not None and los[0] > los_fed_t:
                    meas = [xy[0], xy[1], size, size]
                    los_fed_t = los[0]
                if meas is not None:
                    size += 1.0
            sim.feed(meas)
    except KeyboardInterrupt:
        interrupted = True
    r = sim.result()
    tr = r.trajectory
    course_change = None
    if tr is not None and len(tr["course"]):
        c = np.unwrap(np.asarray(tr["course"], dtype=float))
        course_change = float(np.degrees(np.max(np.abs(c - c[0]))))
    first = collision_rx[0] if collision_rx else None
    out = {
        "scenario": daa,
        "speed": speed if math.isfinite(speed) else 0.0,
        "frames_sent": server.sent,
        "frames_dropped_at_sender": server.dropped,
        "lockstep": server.lockstep,
        "ack_timeouts": server.ack_timeouts,
        "samples": k,
        "late_samples": late,
        "t_c": r.t_c,
        "t_cpa": r.t_cpa,
        "t_cdec": t_cdec,
        "collision_received": bool(collision_rx),
        "collision_rx_t": first["t"] if first else None,
        "collision_track_id": first["id"] if first else None,
        "collision_threat_level": first["threat_level"] if first else None,
        "collision_time_to_minimum_delta": first["time_to_minimum_delta"] if first else None,
        "collision_horizontal_minimum_delta": first["horizontal_minimum_delta"] if first else None,
        "collision_altitude_minimum_delta": first["altitude_minimum_delta"] if first else None,
        "t_tc_true_at_rx": (r.t_c - first["t"]) if first else None,
        "collision_messages": len(collision_rx),
        "clear_messages": len(clears),
        "los_messages": n_los,
        "avoidance_started": r.avoidance_started,
        "avoidance_time": r.avoidance_time,
        "turn_direction": r.turn_direction,
        "max_course_change_deg": course_change,
        "min_sep_avoid_m": r.min_sep_avoid_m,
        "min_sep_no_avoid_m": r.min_sep_no_avoid_m,
        "nmac_avoid": r.nmac_avoid,
        "nmac_no_avoid": r.nmac_no_avoid,
        "mavlink": link.counters(),
        "interrupted": interrupted,
    }
    if summary:
        from .._io import atomic_open

        with atomic_open(summary, "w") as fh:
            json.dump(clean(out), fh, indent=2)
            fh.write("\n")
    rx = f"at t = {first['t']:.2f} s (true t_TC {r.t_c - first['t']:.1f} s)" if first else "never received"
    avoid = f"started at {r.avoidance_time:.2f} s" if r.avoidance_started else "not flown"
    _say(
        quiet,
        f"done: COLLISION {rx}; avoidance {avoid}; min separation {r.min_sep_avoid_m:.0f} m (without "
        f"avoidance {r.min_sep_no_avoid_m:.0f} m); NMAC {r.nmac_avoid} (without avoidance {r.nmac_no_avoid})",
    )
    return out


def _attitude_at(
    atts: deque[tuple[float, tuple[float, float, float]]], t: float
) -> tuple[float, float, float] | None:
    """The sample attitude with capture time nearest to ``t`` (the frames are the samples)."""
    best = None
    for ts, a in reversed(atts):
        if best is None or abs(ts - t) < abs(best[0] - t):
            best = (ts, a)
        if ts < t - 1.0:
            break
    if best is None or abs(best[0] - t) > 0.5:
        return None
    return best[1]


os.environ.setdefault("MAVLINK20", "1")
