"""COLLISION miss distances from a bearing-only track (issue 14): the decision's CPA (seed 001, eq. (3)) × an
assumed intruder size, split into horizontal/vertical by the camera geometry (skysentry.onboard.miss).

The references are hand-computed offsets of straight-line synthetic tracks, independent of the code: the
image parameters follow the pinhole model of eq. (1)/(2) exactly, the real Decider estimates the rates, and
the miss distance must come out as the offset of the intruder's path where it crosses the plane Z = 0."""

from __future__ import annotations

import math
import os
import socket
import time
from typing import Any

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from skysentry.cli import main  # noqa: E402
from skysentry.decide import Decider  # noqa: E402
from skysentry.errors import InvalidValueError  # noqa: E402
from skysentry.imageparams import CAMERA_TO_BODY, euler_to_rotation  # noqa: E402
from skysentry.onboard.camera import CameraMount  # noqa: E402
from skysentry.onboard.mavlink import MavlinkLink  # noqa: E402
from skysentry.onboard.miss import DEFAULT_INTRUDER_SIZE_M, miss_distance  # noqa: E402
from skysentry.onboard.source import Frame, FrameSource  # noqa: E402
from skysentry.onboard.watch import ChainStep, Watch, decision_config_for  # noqa: E402
from skysentry.sim.vision import VisionConfig  # noqa: E402

F = 600.0
DT = 1.0 / 30.0
R_X, R_Y = 1.0, 0.4  # the intruder's true horizontal / vertical extent [m]


def _track(
    offset_right: float, offset_up: float, r_cam_to_ned: np.ndarray, heading: tuple[float, float]
) -> list[tuple[float, float, float, float, float]]:
    """Image parameters (t, x, y, S_x, S_y) of an intruder flying straight at the own craft along the
    heading (north, east unit vector), offset right/up of it, seen through the camera rotation R_NC."""
    hn, he = heading
    right = np.array([-he, hn, 0.0])
    fwd = np.array([hn, he, 0.0])
    v_close = 20.0 + 64.0  # own 20 m/s, intruder 64 m/s head-on
    out = []
    for k in range(240):
        t = k * DT
        ahead = 800.0 - v_close * t  # along-track distance
        p = ahead * fwd + offset_right * right + np.array([0.0, 0.0, -offset_up])
        d = r_cam_to_ned.T @ p
        assert d[2] > 0
        out.append((t, F * d[0] / d[2], F * d[1] / d[2], F * R_X / d[2], F * R_Y / d[2]))
    return out


def _decide(track: list[tuple[float, float, float, float, float]]) -> tuple[Any, tuple[float, float]]:
    cam = CameraMount(width=640, height=480, focal_px=F)
    dec = Decider(decision_config_for(cam, VisionConfig(), DT))
    ds = None
    for t, x, y, sx, sy in track:
        ds = dec.step(t, x, y, sx, sy)
    assert ds is not None and ds.cpa is not None
    return ds, (track[-1][3], track[-1][4])


def test_level_camera_head_on_offset_is_the_miss_distance() -> None:
    # a level camera looking along the path (heading north): 30 m right, 10 m above → 30 m / 10 m
    ds, sizes = _decide(_track(30.0, 10.0, CAMERA_TO_BODY, (1.0, 0.0)))
    # eq. (3): CPA_x = X_a/R_x = 30, CPA_y = Y_a/R_y = -10/0.4 (Y down)
    assert ds.cpa == pytest.approx((30.0, -25.0), rel=1e-6)
    m = miss_distance(ds.cpa, sizes, intruder_size=R_X, rotation=CAMERA_TO_BODY)
    assert m is not None
    assert (m.horizontal, m.vertical) == pytest.approx((30.0, 10.0), rel=1e-6)
    assert m.ned == pytest.approx((0.0, 30.0, -10.0), abs=1e-4)
    # the distances scale with the assumed size: a 2x larger assumption reports 2x the miss
    m2 = miss_distance(ds.cpa, sizes, intruder_size=2 * R_X, rotation=CAMERA_TO_BODY)
    assert m2 is not None and (m2.horizontal, m2.vertical) == pytest.approx((60.0, 20.0), rel=1e-6)


def test_pitched_camera_tilts_the_plane_of_closest_approach() -> None:
    # camera pitched 10° up: the plane Z = 0 is perpendicular to the tilted axis a = (cos10°, 0, -sin10°);
    # the path p(s) = (s, 30, -10) (NED) crosses it where s cos10° + 10 sin10° = 0, s = -10 tan10°:
    # horizontal hypot(10 tan10°, 30), vertical 10 (hand-computed)
    r_bc = CameraMount(width=640, height=480, focal_px=F, mount_pitch_deg=10.0).camera_to_body
    ds, sizes = _decide(_track(30.0, 10.0, r_bc, (1.0, 0.0)))
    m = miss_distance(ds.cpa, sizes, intruder_size=R_X, rotation=r_bc)
    assert m is not None
    s = -10.0 * math.tan(math.radians(10.0))
    assert (m.horizontal, m.vertical) == pytest.approx((math.hypot(s, 30.0), 10.0), rel=1e-6)
    assert m.ned == pytest.approx((s, 30.0, -10.0), abs=1e-4)


def test_reference_camera_heading_east_puts_the_miss_south() -> None:
    # with attitude the decision works in the reference camera (level, heading ψ_ref = 90°): right of
    # an eastbound path is south, so 30 m right / 10 m up is N = -30, E = 0, D = -10
    r_nd = euler_to_rotation(0.0, 0.0, math.radians(90.0)) @ CAMERA_TO_BODY
    ds, sizes = _decide(_track(30.0, 10.0, r_nd, (0.0, 1.0)))
    m = miss_distance(ds.cpa, sizes, intruder_size=R_X, rotation=r_nd)
    assert m is not None
    assert m.ned == pytest.approx((-30.0, 0.0, -10.0), abs=1e-4)
    assert (m.horizontal, m.vertical) == pytest.approx((30.0, 10.0), rel=1e-6)


def test_no_estimate_is_none_and_bad_sizes_are_refused() -> None:
    assert miss_distance(None, (3.0, 2.0), intruder_size=1.0, rotation=CAMERA_TO_BODY) is None
    assert miss_distance((1.0, math.nan), (3.0, 2.0), intruder_size=1.0, rotation=CAMERA_TO_BODY) is None
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(InvalidValueError, match="intruder_size"):
            miss_distance((1.0, 1.0), (3.0, 2.0), intruder_size=bad, rotation=CAMERA_TO_BODY)
    assert DEFAULT_INTRUDER_SIZE_M == 1.0  # seed 001's small-UAV intruder, documented in docs/onboard.md


def test_watch_rejects_a_bad_intruder_size(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["watch", "0", "--intruder-size", "-3"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("skysentry: error:")]
    assert len(lines) == 1 and "--intruder-size" in lines[0] and "Traceback" not in err


# ---------------------------------------------------------------------------------------------------------
# on the wire: the COLLISION decoded by pymavlink carries the miss distances, NaN without an estimate
# ---------------------------------------------------------------------------------------------------------
class _Frames(FrameSource):
    def __init__(self, n: int) -> None:
        super().__init__("frames")
        self.live, self.k, self.n = False, 0, n

    def read(self) -> Frame | None:
        if self.k >= self.n:
            return None
        self.k += 1
        return Frame(index=self.k - 1, t=0.1 * self.k, image=np.zeros((48, 64), np.uint8))


class _ScriptedChain:
    """Replays decision steps: C with the synthetic track's estimate, C without one, then NC."""

    def __init__(self, ds: Any, miss: Any) -> None:
        self.n_tracks, self.track_id, self._alert = 1, 1, False
        self.script = [(True, ds, miss), (True, None, None), (False, ds, miss)]
        self.k = 0

    def step(self, frame: Frame, attitude: Any) -> ChainStep:
        alert, ds, miss = self.script[self.k]
        was, self._alert = self._alert, alert
        self.k += 1
        return ChainStep(
            frame=frame.index, t=frame.t, result=None, declared=None, measurement=None, fed=None,
            decision=ds, track_id=1, alert=alert, alert_changed=alert != was, state=None,
            state_changed=False, track_started=self.k == 1, track_lost=None, los=None, miss=miss,
        )  # fmt: skip


def _watch_on_loopback(n: int, *, stop_after_first: bool = False) -> tuple[list[Any], dict[str, Any]]:
    """Run a Watch over three frames of the scripted chain (a decided C track at 30 m / 10 m), its MAVLink
    out to a loopback port (``stop_after_first``: Watch.stop() after the first step, as Ctrl-C does), and
    return the first ``n`` COLLISION messages received there and the run's summary (plus the t_TC)."""
    ds, sizes = _decide(_track(30.0, 10.0, CAMERA_TO_BODY, (1.0, 0.0)))
    miss = miss_distance(ds.cpa, sizes, intruder_size=R_X, rotation=CAMERA_TO_BODY)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rx = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common")
    link = MavlinkLink(f"udpout:127.0.0.1:{port}", heartbeat_hz=0)
    try:
        chain = _ScriptedChain(ds, miss)
        w = Watch(_Frames(3), lambda f: chain, link=link)
        if stop_after_first:
            w.on_step = lambda f, st: w.stop()
        # every step of the script sends one COLLISION: 1 Hz repeat limit → make the repeats due at once
        w.opt.collision_hz = 1e6
        summary = w.run()
        got: list[Any] = []
        deadline = time.monotonic() + 5
        while len(got) < n and time.monotonic() < deadline:
            msg = rx.recv_match(type="COLLISION", blocking=True, timeout=0.2)
            if msg is not None:
                got.append(msg)
    finally:
        link.close()
        rx.close()
    return got, {**summary, "t_tc": ds.t_tc}


def test_collision_on_the_wire_carries_the_miss_distances() -> None:
    got, summary = _watch_on_loopback(3)
    assert [m.threat_level for m in got] == [2, 2, 0]
    first, blind, clear = got
    assert first.id == 1 and first.action == mavutil.mavlink.MAV_COLLISION_ACTION_REPORT
    # float32 on the wire: 30 m horizontal, 10 m vertical, t_TC of the decision step
    assert first.horizontal_minimum_delta == pytest.approx(30.0, rel=1e-5)
    assert first.altitude_minimum_delta == pytest.approx(10.0, rel=1e-5)
    assert first.time_to_minimum_delta == pytest.approx(summary["t_tc"], rel=1e-5)
    # a step without an estimate: the common dialect's unknown float, NaN
    assert math.isnan(blind.horizontal_minimum_delta) and math.isnan(blind.altitude_minimum_delta)
    assert math.isnan(blind.time_to_minimum_delta)
    assert clear.horizontal_minimum_delta == pytest.approx(30.0, rel=1e-5)


def test_stopping_with_a_standing_alert_clears_it_over_mavlink() -> None:
    """Ctrl-C (Watch.stop) while a track is in C: one COLLISION with threat level NONE before the run ends."""
    got, summary = _watch_on_loopback(2, stop_after_first=True)
    assert summary["frames_processed"] == 1
    assert [m.threat_level for m in got] == [2, 0] and got[1].id == 1
    assert summary["collision_messages"] == 1 and summary["clear_messages"] == 1
