"""skysentry.onboard: camera file, sources and pacing, MAVLink adapter, attitude compensation, bad inputs,
AOT results and ``skysentry detect --record/--aot`` (issue 14). Everything on 127.0.0.1, bounded in time."""

from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from skysentry.cli import main  # noqa: E402
from skysentry.errors import InputError  # noqa: E402
from skysentry.onboard.camera import CameraMount, load_camera  # noqa: E402
from skysentry.onboard.mavlink import AttitudeHistory, AttitudeSample, MavlinkLink  # noqa: E402
from skysentry.onboard.source import Frame, FrameSource, StreamSource  # noqa: E402
from skysentry.onboard.stream import HEADER, MAGIC  # noqa: E402
from skysentry.onboard.watch import Chain, Watch, WatchOptions, decision_config_for  # noqa: E402
from skysentry.sim.vision import VisionConfig  # noqa: E402

CAM = {
    "width": 64,
    "height": 48,
    "focal_px": 600.0,
    "mount_roll_deg": 0.0,
    "mount_pitch_deg": 0.0,
    "mount_yaw_deg": 0.0,
}


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _one_error_line(capsys: pytest.CaptureFixture[str], *needles: str) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("skysentry: error:")]
    assert len(lines) == 1, err
    assert all(ln.startswith(("skysentry: error:", "watch: ")) for ln in err.splitlines() if ln.strip()), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


@pytest.fixture()
def camera_file(tmp_path: Path) -> Path:
    p = tmp_path / "cam.json"
    p.write_text(json.dumps(CAM))
    return p


def _blob_frame(
    rng: np.random.Generator, row: int, col: int, shape: tuple[int, int] = (48, 64)
) -> np.ndarray:
    img = 150.0 + rng.normal(0.0, 1.5, shape)
    img[row - 1 : row + 2, col - 1 : col + 2] -= 60.0
    return np.clip(img, 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------------------------
# camera file
# ---------------------------------------------------------------------------------------------------------
def test_camera_file_hfov_and_mount(tmp_path: Path) -> None:
    p = tmp_path / "c.json"
    p.write_text(
        json.dumps(
            {**{k: v for k, v in CAM.items() if k != "focal_px"}, "hfov_deg": 60.0, "mount_pitch_deg": 90.0}
        )
    )
    cam = load_camera(p)
    assert cam.focal_px == pytest.approx(32.0 / math.tan(math.radians(30.0)))
    assert cam.hfov_deg == pytest.approx(60.0)
    # pitched up 90°: the optical axis (camera z) points along body −z (up)
    np.testing.assert_allclose(cam.camera_to_body @ [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(CameraMount().camera_to_body @ [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ({k: v for k, v in CAM.items() if k != "mount_pitch_deg"}, "mount_pitch_deg"),
        ({k: v for k, v in CAM.items() if k != "focal_px"}, "focal_px (or hfov_deg)"),
        ({**CAM, "zoom": 2}, "zoom"),
        ({**CAM, "width": "wide"}, "width"),
        ({}, "missing key(s) width, height, mount_roll_deg"),
        ([640, 480], "expected a JSON object"),
    ],
)
def test_camera_file_bad_keys_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: dict[str, Any], needle: str
) -> None:
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(content))
    t0 = time.monotonic()
    assert main(["watch", "0", "--camera", str(p)]) == 2
    assert time.monotonic() - t0 < 5
    _one_error_line(capsys, "--camera", "bad.json", needle)


def test_line_of_sight_through_a_pitched_and_yawed_mount() -> None:
    cam = CameraMount(**{**CAM, "mount_pitch_deg": 10.0, "mount_yaw_deg": -30.0})  # type: ignore[arg-type]
    ch = Chain(cam, VisionConfig(), decision_config_for(cam, VisionConfig(), 0.1))
    cx, cy = cam.intrinsics.cx, cam.intrinsics.cy
    los = ch.line_of_sight(cx, cy, (0.0, 0.0, math.radians(100.0)))
    # the optical axis: camera angles zero, body angles the mount's, NED bearing = heading + mount yaw
    assert (los["bearing_cam_deg"], los["elevation_cam_deg"]) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert (los["bearing_body_deg"], los["elevation_body_deg"]) == pytest.approx((-30.0, 10.0), abs=1e-9)
    assert (los["bearing_ned_deg"], los["elevation_ned_deg"]) == pytest.approx((70.0, 10.0), abs=1e-9)
    # a pixel f·tan(5°) right of the centre on a level mount: 5° right
    ch0 = Chain(
        CameraMount(**CAM), VisionConfig(), decision_config_for(CameraMount(**CAM), VisionConfig(), 0.1)
    )  # type: ignore[arg-type]
    los0 = ch0.line_of_sight(cx + 600.0 * math.tan(math.radians(5.0)), cy, None)
    assert los0["bearing_body_deg"] == pytest.approx(5.0) and "bearing_ned_deg" not in los0


@pytest.mark.parametrize(
    ("source", "needle"),
    [
        ("no-such-video.mkv", "no such file"),
        ("rtsp://127.0.0.1:{port}/cam", "cannot reach 127.0.0.1"),
        ("sim:no-such.daa", "no such file"),
        ("tcp:127.0.0.1", "expected tcp:HOST:PORT"),
    ],
)
def test_bad_source_one_error_line(capfd: pytest.CaptureFixture[str], source: str, needle: str) -> None:
    t0 = time.monotonic()
    assert main(["watch", source.format(port=_free_port(socket.SOCK_STREAM))]) == 2
    assert time.monotonic() - t0 < 15
    # capfd: also what OpenCV/FFmpeg would write to the file descriptor directly
    err = _one_error_line(capfd, "SOURCE", needle)
    assert err


# ---------------------------------------------------------------------------------------------------------
# MAVLink: bad endpoints, malformed input, attitude history
# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("url", "needle"),
    [
        ("tcp:127.0.0.1:{port}", "cannot open the link"),
        ("udpout:127.0.0.1", "not udpout:HOST:PORT"),
        ("/dev/ttyskysentry-none", "cannot open the link"),
        ("udpout:no-such-host.invalid:14550", "cannot open the link"),
    ],
)
def test_unreachable_or_bad_mavlink_endpoint_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], camera_file: Path, url: str, needle: str
) -> None:
    video = tmp_path / "v.mkv"
    from skysentry.video import write_video

    rng = np.random.default_rng(0)
    write_video(video, [_blob_frame(rng, 20, 30) for _ in range(3)], fps=10.0)
    url = url.format(port=_free_port(socket.SOCK_STREAM))
    t0 = time.monotonic()
    assert (
        main(
            [
                "watch",
                str(video),
                "--camera",
                str(camera_file),
                "--mavlink",
                url,
                "--events",
                str(tmp_path / "e.jsonl"),
            ]
        )
        == 2
    )
    assert time.monotonic() - t0 < 15
    _one_error_line(capsys, "--mavlink", needle)
    assert not (tmp_path / "e.jsonl").exists()  # no partial output


@pytest.mark.parametrize("ids", [{"system": 0}, {"system": 256}, {"component": -5}, {"component": True}])
def test_mavlink_ids_outside_one_byte_are_refused_before_opening(ids: dict[str, Any]) -> None:
    """MAVLink packs both ids into one byte: 256 used to fail inside pymavlink's struct.pack at the
    first message (a traceback); 0 is the broadcast address, not a sender."""
    from skysentry.errors import InvalidValueError

    with pytest.raises(InvalidValueError, match=next(iter(ids))):
        MavlinkLink(f"udpin:127.0.0.1:{_free_port(socket.SOCK_DGRAM)}", heartbeat_hz=0, **ids)


def test_malformed_mavlink_is_counted_and_skipped() -> None:
    port = _free_port(socket.SOCK_DGRAM)
    link = MavlinkLink(f"udpin:127.0.0.1:{port}", system=1, component=191, heartbeat_hz=0)
    try:
        enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        good = enc.attitude_encode(1500, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0).pack(enc)
        bad = bytearray(enc.attitude_encode(1600, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0).pack(enc))
        bad[12] ^= 0xFF  # corrupt the payload: the CRC no longer matches
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(bytes(bad), ("127.0.0.1", port))
            s.sendto(b"\xfd\x09\x00\x00garbage-bytes", ("127.0.0.1", port))
            for _ in range(3):  # the parser resynchronises on the following packets
                s.sendto(good, ("127.0.0.1", port))
            deadline = time.monotonic() + 5
            while link.attitude.count < 1 and time.monotonic() < deadline:
                time.sleep(0.01)
        assert link.malformed >= 1
        assert link.attitude.count >= 1
        a = link.attitude.latest()
        assert a is not None and (a.t, a.roll, a.pitch, a.yaw) == pytest.approx(
            (1.5, 0.1, -0.2, 0.3), abs=1e-6
        )
    finally:
        link.close()


def test_serial_device_that_disappears_is_reopened_with_backoff() -> None:
    master, slave = os.openpty()
    path = os.ttyname(slave)
    link = MavlinkLink(path, heartbeat_hz=0)
    try:
        enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        os.write(master, enc.attitude_encode(250, 0.0, 0.1, 0.2, 0.0, 0.0, 0.0).pack(enc))
        deadline = time.monotonic() + 5
        while link.attitude.count < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert link.attitude.count == 1
        os.close(master)  # the device goes away
        os.close(slave)
        deadline = time.monotonic() + 8
        while link.reconnects < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert link.reconnects >= 2  # retried (0.5 s, then 1 s), never raised into the caller
    finally:
        t0 = time.monotonic()
        link.close()
        assert time.monotonic() - t0 < 3


def test_attitude_history_interpolates_across_the_yaw_wrap() -> None:
    h = AttitudeHistory()
    h.add(AttitudeSample(1.0, 0.0, 0.0, 0.0, math.pi - 0.1))
    h.add(AttitudeSample(2.0, 1.0, 0.2, 0.0, -math.pi + 0.1))
    s = h.at(1.5)
    assert s is not None
    assert s.roll == pytest.approx(0.1)
    assert abs(math.remainder(s.yaw - math.pi, 2 * math.pi)) < 1e-12  # through ±180°, not through 0
    assert h.at(2.1).yaw == pytest.approx(-math.pi + 0.1)  # type: ignore[union-attr]
    assert h.at(3.0) is None  # too far outside


# ---------------------------------------------------------------------------------------------------------
# ATTITUDE drives the ego-motion compensation
# ---------------------------------------------------------------------------------------------------------
class _BlobSource(FrameSource):
    """A fixed dark blob; before each frame an ATTITUDE for its capture time is sent over UDP."""

    def __init__(self, n: int, yaw_rate: float, send: Any = None) -> None:
        super().__init__("blob")
        self.live = False
        self.n, self.k, self.yaw_rate, self.send = n, 0, yaw_rate, send
        self.rng = np.random.default_rng(3)

    def yaw(self, t: float) -> float:
        return 0.4 + self.yaw_rate * t

    def read(self) -> Frame | None:
        if self.k >= self.n:
            return None
        t = 0.1 * (self.k + 1)
        if self.send is not None:
            self.send(t, self.yaw(t))
        f = Frame(index=self.k, t=t, image=_blob_frame(self.rng, 20, 41), clock="autopilot")
        self.k += 1
        return f


def _run_blob_watch(link: MavlinkLink | None, src: _BlobSource) -> list[tuple[Frame, Any]]:
    vis = VisionConfig()
    cam = CameraMount(**CAM)  # type: ignore[arg-type]
    steps: list[tuple[Frame, Any]] = []
    w = Watch(
        src,
        lambda f: Chain(cam, vis, decision_config_for(cam, vis, 0.1)),
        link=link,
        options=WatchOptions(attitude_wait=1.0),
        on_step=lambda f, st: steps.append((f, st)),
    )
    w.run()
    return steps


def test_attitude_messages_compensate_the_image_parameters() -> None:
    port = _free_port(socket.SOCK_DGRAM)
    link = MavlinkLink(f"udpin:127.0.0.1:{port}", heartbeat_hz=0)
    tx = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(t: float, yaw: float) -> None:
        sock.sendto(
            tx.attitude_encode(int(round(t * 1000)), 0.0, 0.0, yaw, 0.0, 0.0, 0.0).pack(tx),
            ("127.0.0.1", port),
        )

    try:
        src = _BlobSource(30, yaw_rate=0.2, send=send)
        # a frame that comes before the link's first ATTITUDE is not compensated (by design): wait
        # for one, so that a busy machine delaying the receiver thread cannot move the reference
        send(0.0, src.yaw(0.0))
        deadline = time.monotonic() + 5.0
        while link.attitude.count == 0 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert link.attitude.count > 0
        steps = _run_blob_watch(link, src)
    finally:
        link.close()
        sock.close()
    fed = [(f, st) for f, st in steps if st.fed is not None]
    assert len(fed) >= 10
    start = next(f for f, st in steps if st.track_started)
    # ATTITUDE carries float32 angles
    psi_ref = float(np.float32(src.yaw(start.t)))
    f_px, cx, cy = CAM["focal_px"], (CAM["width"] - 1) / 2, (CAM["height"] - 1) / 2
    for fr, st in fed:
        x = st.measurement.measured.x - cx
        y = st.measurement.measured.y - cy
        d = (
            float(np.float32(src.yaw(fr.t))) - psi_ref
        )  # pure yaw: x' = f tan(atan(x/f) + Δψ), y' = y f / (f cos Δψ − x sin Δψ)
        assert st.fed[0] == pytest.approx(f_px * math.tan(math.atan(x / f_px) + d), abs=1e-6)
        assert st.fed[1] == pytest.approx(y * f_px / (f_px * math.cos(d) - x * math.sin(d)), abs=1e-6)
    # the yaw moved the compensated x by tens of pixels while the blob stood still in the image
    assert abs(fed[-1][1].fed[0] - fed[0][1].fed[0]) > 20.0


def test_without_attitude_the_chain_runs_image_only() -> None:
    steps = _run_blob_watch(None, _BlobSource(20, yaw_rate=0.5))
    fed = [st for _, st in steps if st.fed is not None]
    assert fed
    cx = (CAM["width"] - 1) / 2
    for st in fed:
        assert st.fed[0] == pytest.approx(st.measurement.measured.x - cx, abs=1e-9)


# ---------------------------------------------------------------------------------------------------------
# pacing: frames are dropped, not queued, under a slow pipeline
# ---------------------------------------------------------------------------------------------------------
class _Ticker(FrameSource):
    def __init__(self, period: float, n: int, live: bool = True) -> None:
        super().__init__("ticker")
        self.live, self.period, self.n, self.k = live, period, n, 0
        self.t0: float | None = None
        self.rng = np.random.default_rng(1)

    def read(self) -> Frame | None:
        if self.k >= self.n:
            return None
        if self.t0 is None:
            self.t0 = time.monotonic()
        if self.live:
            wait = self.t0 + self.k * self.period - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        f = Frame(index=self.k, t=self.k * self.period, image=_blob_frame(self.rng, 20, 30))
        self.k += 1
        return f


@pytest.mark.parametrize("live", [True, False])
def test_slow_pipeline_drops_frames_instead_of_lagging(live: bool) -> None:
    period, delay, n = 0.01, 0.05, 60
    cam = CameraMount(**CAM)  # type: ignore[arg-type]
    vis = VisionConfig()
    seen: list[int] = []
    age: list[float] = []

    def slow(f: Frame, st: Any) -> None:
        seen.append(f.index)
        age.append(time.monotonic() - f.arrival)
        time.sleep(delay)

    chain = Chain(cam, vis, decision_config_for(cam, vis, period))  # built before the source starts
    src = _Ticker(period, n, live=live)
    w = Watch(src, lambda f: chain, on_step=slow)
    s = w.run()
    assert s["frames_processed"] == len(seen)
    if not live:
        assert seen == list(range(n)) and s["frames_dropped"] == 0
        return
    # every frame is either processed or counted as dropped
    assert s["frames_received"] == n
    assert s["frames_processed"] + s["frames_dropped"] == n
    assert s["frames_dropped"] >= n // 2
    gaps = np.diff(seen)
    assert gaps.min() >= 1 and np.median(gaps) >= 3  # ≈ delay / period frames skipped each time
    # no lag builds up: a processed frame waited at most one pipeline pass plus scheduling slack (queued
    # frames would age by ≈ delay − period per frame: 2.4 s by the last one)
    assert len(age) >= 5 and max(age) < delay + 0.25
    assert seen[-1] >= n - 1 - delay / period - 2


# ---------------------------------------------------------------------------------------------------------
# the camera stream: stops, changes size, breaks and comes back
# ---------------------------------------------------------------------------------------------------------
class _Server:
    """A one-connection-at-a-time frame server driven by a script of actions."""

    def __init__(self, script: list[tuple[str, Any]]) -> None:
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.script = script
        self.done = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        self.conn: socket.socket | None = None
        try:
            self._play()
        except (BrokenPipeError, ConnectionResetError):
            pass  # watch hung up first (e.g. after an error): the script ends here
        self.done.wait(10)
        if self.conn is not None:
            self.conn.close()
        self.sock.close()

    def _play(self) -> None:
        conn = None
        k = 0
        rng = np.random.default_rng(0)
        for action, arg in self.script:
            if action == "accept":
                if conn is not None:
                    conn.close()
                conn, _ = self.sock.accept()
                self.conn = conn
            elif action == "frames":
                n, shape = arg
                for _ in range(n):
                    img = _blob_frame(rng, 20, 30, shape)
                    assert conn is not None
                    conn.sendall(
                        HEADER.pack(MAGIC, k, 0.1 * (k + 1), shape[0], shape[1], 1, 0) + img.tobytes()
                    )
                    k += 1
            elif action == "drop":
                assert conn is not None
                conn.close()
            elif action == "end":
                assert conn is not None
                conn.sendall(HEADER.pack(MAGIC, 0, 0.0, 0, 0, 0, 0))
                conn.close()
            elif action == "stall":
                self.done.wait(arg)

    def close(self) -> None:
        self.done.set()
        self.thread.join(timeout=5)


def test_camera_that_stops_delivering_is_an_error_not_a_hang(
    camera_file: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    srv = _Server([("accept", None), ("frames", (3, (48, 64))), ("stall", 30)])
    try:
        t0 = time.monotonic()
        rc = main(["watch", f"tcp:127.0.0.1:{srv.port}", "--camera", str(camera_file), "--frame-timeout", "0.5",
                   "--events", str(tmp_path / "e.jsonl")])  # fmt: skip
        assert time.monotonic() - t0 < 10
    finally:
        srv.close()
    assert rc == 2
    _one_error_line(capsys, "no frame for 0.5 s", "camera stopped delivering")
    assert not (tmp_path / "e.jsonl").exists()


def test_camera_that_changes_size_is_an_error(
    camera_file: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    srv = _Server([("accept", None), ("frames", (3, (48, 64))), ("frames", (2, (60, 80))), ("end", None)])
    outs = [tmp_path / "e.jsonl", tmp_path / "a.json", tmp_path / "r.mkv", tmp_path / "s.json"]
    try:
        rc = main(["watch", f"tcp:127.0.0.1:{srv.port}", "--camera", str(camera_file), "--events", str(outs[0]),
                   "--aot", str(outs[1]), "--record", str(outs[2]), "--summary", str(outs[3])])  # fmt: skip
    finally:
        srv.close()
    assert rc == 2
    _one_error_line(capsys, "80x60", "64x48", "changed size")
    # no partial output: the frames before the change were written to temporary files, all removed
    assert not any(p.exists() for p in outs) and not list(tmp_path.glob(".*tmp*"))


def test_camera_that_changes_size_without_a_camera_file_is_an_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # without --camera the first frame fixes the size; a later frame of another size is the same error
    # (the pause lets watch take a first-size frame: the stream is live and drops what it cannot take)
    srv = _Server([("accept", None), ("frames", (3, (48, 64))), ("stall", 2.0), ("frames", (2, (60, 80))),
                   ("end", None)])  # fmt: skip
    try:
        rc = main(["watch", f"tcp:127.0.0.1:{srv.port}"])
    finally:
        srv.close()
    assert rc == 2
    _one_error_line(capsys, "80x60", "64x48", "changed size")


def test_watch_counts_and_skips_malformed_mavlink_and_keeps_the_attitude(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], camera_file: Path
) -> None:
    """Garbage and corrupted packets on the autopilot link during a run: counted, logged once, skipped;
    the valid ATTITUDE between them still drives the compensation; the run ends normally."""
    from skysentry.video import write_video

    video = tmp_path / "v.mkv"
    rng = np.random.default_rng(0)
    write_video(video, [_blob_frame(rng, 20, 30) for _ in range(15)], fps=10.0)
    port = _free_port(socket.SOCK_DGRAM)
    enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    stop = threading.Event()

    def autopilot() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            k = 0
            while not stop.wait(0.02):
                good = enc.attitude_encode(20 * k, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0).pack(enc)
                bad = bytearray(good)
                bad[12] ^= 0xFF  # the CRC no longer matches
                for pkt in (b"\xfd\x09\x00\x00garbage-bytes", bytes(bad), good):
                    s.sendto(pkt, ("127.0.0.1", port))
                k += 1

    th = threading.Thread(target=autopilot, daemon=True)
    th.start()
    try:
        rc = main(["watch", str(video), "--realtime", "--camera", str(camera_file), "--mavlink",
                   f"udpin:127.0.0.1:{port}", "--summary", str(tmp_path / "s.json")])  # fmt: skip
    finally:
        stop.set()
        th.join(timeout=5)
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "Traceback" not in err and "undecodable message(s) skipped" in err
    summ = json.loads((tmp_path / "s.json").read_text())
    assert summ["mavlink"]["malformed"] >= 1
    assert summ["mavlink"]["attitude_messages"] >= 1
    assert summ["frames_processed"] >= 1 and "attitude from the autopilot" in err


def test_stream_that_breaks_is_reconnected_and_counted() -> None:
    srv = _Server([("accept", None), ("frames", (2, (48, 64))), ("drop", None), ("accept", None),
                   ("frames", (3, (48, 64))), ("end", None)])  # fmt: skip
    try:
        src = StreamSource(f"tcp:127.0.0.1:{srv.port}", connect_timeout=5.0)
        got = []
        while (f := src.read()) is not None:
            got.append(f.index)
        src.close()
    finally:
        srv.close()
    assert got == [0, 1, 2, 3, 4]
    assert src.reconnects == 1


def test_lockstep_stream_waits_for_the_pipeline_and_drops_nothing() -> None:
    from skysentry.onboard.stream import FrameStreamServer

    n, delay = 12, 0.05
    srv = FrameStreamServer("127.0.0.1", 0, lockstep=True, ack_timeout=5.0)
    rng = np.random.default_rng(0)
    cam = CameraMount(**CAM)  # type: ignore[arg-type]
    vis = VisionConfig()
    result: dict[str, Any] = {}

    def watch() -> None:
        src = StreamSource(f"tcp:127.0.0.1:{srv.port}", connect_timeout=5.0)
        w = Watch(src, lambda f: Chain(cam, vis, decision_config_for(cam, vis, 0.1)),
                  on_step=lambda f, st: time.sleep(delay))  # fmt: skip
        result.update(w.run())
        src.close()

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    deadline = time.monotonic() + 5
    while not srv.connected and time.monotonic() < deadline:
        time.sleep(0.01)
    t0 = time.monotonic()
    for k in range(n):
        srv.send(k, 0.1 * (k + 1), _blob_frame(rng, 20, 30))
    elapsed = time.monotonic() - t0
    srv.close()
    th.join(timeout=10)
    assert result["frames_processed"] == n and result["frames_dropped"] == 0
    assert srv.ack_timeouts == 0 and srv.dropped == 0
    assert elapsed >= (n - 1) * delay  # the server waited for every frame


def test_camera_stream_server_never_waits_for_a_slow_client() -> None:
    from skysentry.onboard.source import LatestFrame
    from skysentry.onboard.stream import FrameStreamServer

    srv = FrameStreamServer("127.0.0.1", 0)
    src = StreamSource(f"tcp:127.0.0.1:{srv.port}", connect_timeout=5.0)
    pacer = LatestFrame(src, frame_timeout=5.0)
    deadline = time.monotonic() + 5
    while not srv.connected and time.monotonic() < deadline:
        time.sleep(0.01)
    rng = np.random.default_rng(0)
    n = 40
    t0 = time.monotonic()
    for k in range(n):
        srv.send(k, 0.01 * (k + 1), _blob_frame(rng, 20, 30))
        time.sleep(0.005)
    send_s = time.monotonic() - t0
    srv.close()
    got = []
    while (f := pacer.get()) is not None:
        got.append(f.index)
        time.sleep(0.05)  # a slow pipeline
    src.close()
    assert send_s < 2.0  # the camera did not wait for the 50 ms pipeline
    assert got == sorted(got) and got[-1] >= n - 2
    # every frame is accounted for: sent or dropped at the server, then taken or dropped by the pacing
    assert srv.sent + srv.dropped == n
    assert pacer.received == srv.sent and len(got) + pacer.dropped == pacer.received
    assert srv.dropped + pacer.dropped > 0


def test_stream_that_never_comes_up_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    port = _free_port(socket.SOCK_STREAM)
    with pytest.raises(InputError, match="cannot connect"):
        StreamSource(f"tcp:127.0.0.1:{port}", connect_timeout=0.3)


# ---------------------------------------------------------------------------------------------------------
# AOT results and detect --record
# ---------------------------------------------------------------------------------------------------------
#: The documented format (docs/onboard.md §6), checked here independently of skysentry.onboard.aot.
AOT_DOC = {"track_id": int, "x": float, "y": float, "w": float, "h": float, "n": str, "s": float}


def _check_aot_doc(data: Any) -> None:
    assert isinstance(data, list)
    for e in data:
        assert sorted(e) == ["detections", "img_name"]
        assert isinstance(e["img_name"], str) and e["img_name"]
        assert isinstance(e["detections"], list) and e["detections"]
        for d in e["detections"]:
            assert sorted(d) == sorted(AOT_DOC)
            for k, typ in AOT_DOC.items():
                assert isinstance(d[k], typ) and not isinstance(d[k], bool), (k, d[k])
            assert 0.0 < d["s"] < 1.0 and d["w"] > 0 and d["h"] > 0


@pytest.fixture(scope="module")
def synthetic_video(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, np.ndarray]:
    from skysentry.detect.synthetic import make_sequence
    from skysentry.video import write_video

    frames, truth = make_sequence((96, 128), 60, seed=3, appear=10)
    p = tmp_path_factory.mktemp("aot") / "seq.mkv"
    write_video(p, list(frames), fps=10.0)
    return p, frames, truth


def test_detect_aot_results_follow_the_documented_schema(
    synthetic_video: tuple[Path, np.ndarray, np.ndarray], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video, frames, truth = synthetic_video
    out = tmp_path / "aot.json"
    assert (
        main(
            [
                "detect",
                str(video),
                "--profile",  # the recorder/AOT mechanism on the paper profile: the real profile
                "paper",  # treats this hovering synthetic target as static clutter (docs/detection.md §7)
                "--threshold",
                "greedy1=0.5",
                "--aot",
                str(out),
                "--sky",
                "off",
                "--no-progress",
            ]
        )
        == 0
    )
    data = json.loads(out.read_text())
    _check_aot_doc(data)
    assert len(data) >= 10
    names = [e["img_name"] for e in data]
    assert names == sorted(set(names))
    hits = 0
    for e in data:
        k = int(e["img_name"][5:11])
        row, col = float(truth[k][0]), float(truth[k][1])
        d = e["detections"][0]
        # x, y is the top-left corner: the box must contain the true target centre (pixel edges at ±0.5)
        hits += d["x"] <= col + 0.5 <= d["x"] + d["w"] and d["y"] <= row + 0.5 <= d["y"] + d["h"]
    assert hits >= 0.9 * len(data)
    assert len({e["detections"][0]["track_id"] for e in data}) == 1  # one target, one track


def test_detect_record_draws_peak_box_and_caption(
    synthetic_video: tuple[Path, np.ndarray, np.ndarray], tmp_path: Path
) -> None:
    import csv

    import cv2

    video, frames, _ = synthetic_video
    rec, stats = tmp_path / "rec.mkv", tmp_path / "stats.csv"
    # the recorder on the paper profile: the real profile treats this hovering synthetic target as
    # static clutter (docs/detection.md §7)
    assert main(["detect", str(video), "--profile", "paper", "--record", str(rec), "--stats", str(stats),
                 "--threshold", "greedy1=0.5", "--sky", "off", "--no-progress"]) == 0  # fmt: skip
    cap = cv2.VideoCapture(str(rec))
    out = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        out.append(img)
    cap.release()
    assert len(out) == len(frames) and out[0].shape == (96, 128, 3)
    with stats.open() as fh:
        rows = list(csv.DictReader(fh))
    k = 40
    r, c = int(rows[k]["greedy1_row"]), int(rows[k]["greedy1_col"])
    img = out[k]
    # the crosshair (red, BGR (0, 0, 255)) has its arms 5..14 px from the peak; the frame itself is grey
    arm = [img[r, cc] for cc in range(c + 6, min(c + 13, 127))] + [
        img[r, cc] for cc in range(max(c - 12, 0), c - 5)
    ]
    assert arm and all(p[2] > 200 and p[0] < 60 and p[1] < 60 for p in arm)
    # a declaration box (green) and the caption (white text) are on the frame
    assert np.any((img[:, :, 1] > 200) & (img[:, :, 0] < 60) & (img[:, :, 2] < 60))
    assert np.any(np.all(img[:20] > 240, axis=2))


def test_sim_vehicle_without_watch_or_with_bad_inputs_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from skysentry.sim import ExplicitStates
    from skysentry.sim.daa import DaaScenario, write_daa

    daa = tmp_path / "e.daa"
    st = ExplicitStates(own_pos=(0.0, 0.0, -300.0), own_vel=(20.0, 0.0, 0.0),
                        intruder_pos=(2000.0, 0.0, -300.0), intruder_vel=(-64.0, 0.0, 0.0))  # fmt: skip
    write_daa(daa, DaaScenario("Ownship", "Intruder", st, 0.0))
    udp, tcp = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_STREAM)
    t0 = time.monotonic()
    args = ["sim-vehicle", str(daa), "--mavlink", f"udpin:127.0.0.1:{udp}", "--video", f"tcp:127.0.0.1:{tcp}"]
    assert main([*args, "--wait", "0.3", "--quiet", "--summary", str(tmp_path / "s.json")]) == 2
    assert time.monotonic() - t0 < 10
    _one_error_line(capsys, "--video", "no watch connected within 0.3 s")
    assert not (tmp_path / "s.json").exists()
    assert main(["sim-vehicle", str(tmp_path / "missing.daa"), "--mavlink", f"udpin:127.0.0.1:{udp}"]) == 2
    _one_error_line(capsys, "missing.daa")
    assert main([*args, "--speed", "-1"]) == 2
    _one_error_line(capsys, "--speed")


def test_watch_refuses_thresholds_calibrated_for_another_detector(capsys, tmp_path: Path) -> None:
    """watch --thresholds: the shipped real-profile file does not fit the closed loop's paper-profile
    detector, which sim: sources use."""
    from skysentry.cli import main
    from skysentry.detect.thresholds_file import shipped_thresholds_path

    daa = _write_daa(tmp_path / "e.daa")
    rc = main(["watch", f"sim:{daa}", "--thresholds", str(shipped_thresholds_path())])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert (
        len(err) == 1
        and err[0].startswith("skysentry: error:")
        and "another detector configuration" in err[0]
    )


def _write_daa(path: Path) -> Path:
    from skysentry.sim import ExplicitStates
    from skysentry.sim.daa import DaaScenario, write_daa

    st = ExplicitStates(own_pos=(0.0, 0.0, -300.0), own_vel=(20.0, 0.0, 0.0),
                        intruder_pos=(2000.0, 0.0, -300.0), intruder_vel=(-64.0, 0.0, 0.0))  # fmt: skip
    write_daa(path, DaaScenario("Ownship", "Intruder", st, 0.0))
    return path


def test_watch_on_a_video_uses_the_real_profile_with_the_shipped_thresholds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], camera_file: Path
) -> None:
    """A video file runs the detector's default real profile with the thresholds of the shipped file
    (read here from the JSON itself); sim: says it runs the closed loop's paper profile, and why."""
    from skysentry.detect.thresholds_file import shipped_thresholds_path
    from skysentry.video import write_video

    shipped = json.loads(shipped_thresholds_path().read_text())
    video = tmp_path / "v.mkv"
    rng = np.random.default_rng(0)
    write_video(video, [_blob_frame(rng, 20, 30) for _ in range(4)], fps=10.0)
    ev = tmp_path / "e.jsonl"
    assert main(["watch", str(video), "--camera", str(camera_file), "--events", str(ev)]) == 0
    err = capsys.readouterr().err
    assert "watch: detector: real profile" in err and "thresholds_real.json" in err
    # a 10 fps video against thresholds calibrated at 30 fps: one warning line (docs/evaluation.md)
    warn = [x for x in err.splitlines() if x.startswith("skysentry: warning:")]
    assert len(warn) == 1 and "calibrated on 30 fps footage, this source is 10 fps" in warn[0]
    start = json.loads(ev.read_text().splitlines()[0])
    det = start["vision"]["detector"]
    assert det["profile"] == "real" and det["polarity"] in shipped["polarities"]
    want = {"greedy1": shipped["thresholds"]["greedy1"], "greedy2": shipped["thresholds"]["greedy2"],
            "isd_log10": shipped["thresholds"]["isd"], "baseline": shipped["thresholds"]["baseline"]}  # fmt: skip
    assert det["thresholds"] == pytest.approx(want)
    for k, v in shipped["detector"].items():  # the configuration the file was calibrated for
        assert det[k] == v, k
    daa = _write_daa(tmp_path / "e.daa")
    ev2 = tmp_path / "e2.jsonl"
    assert main(["watch", f"sim:{daa}", "--speed", "0", "--max-frames", "2", "--events", str(ev2)]) == 0
    err = capsys.readouterr().err
    assert "watch: detector: paper profile" in err and "skysentry.sim.vision pins" in err
    assert json.loads(ev2.read_text().splitlines()[0])["vision"]["detector"]["profile"] == "paper"


def test_watch_tells_when_the_noise_gate_switches_the_evidence_scales(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], camera_file: Path
) -> None:
    """30 frames of σ = 4 grey levels of noise, then 100 of σ = 0.5: the gate opens at frame 0 and,
    its running estimate (weight 1/4 every 30 frames: 4 → 3.1 → 2.5 → 2.0) falling below 0.8 × 2.5,
    closes at frame 90 — one stderr line and one ``noise`` event each."""
    from skysentry.video import write_video

    rng = np.random.default_rng(4)
    frames = [
        np.clip(np.rint(150.0 + rng.normal(0.0, 4.0 if k < 30 else 0.5, (48, 64))), 0, 255).astype(np.uint8)
        for k in range(130)
    ]
    video = tmp_path / "n.mkv"
    write_video(video, frames, fps=30.0)
    ev = tmp_path / "e.jsonl"
    assert main(["watch", str(video), "--camera", str(camera_file), "--events", str(ev)]) == 0
    said = [x for x in capsys.readouterr().err.splitlines() if x.startswith("watch: noise ")]
    assert len(said) == 2 and said[0].endswith("steps: coarse scales on") and said[1].endswith("scales off")
    noise = [r for r in map(json.loads, ev.read_text().splitlines()) if r["event"] == "noise"]
    assert [(r["frame"], r["coarse"]) for r in noise] == [(0, True), (90, False)]
    assert noise[0]["sigma"] == pytest.approx(4.0, rel=0.2)
    assert noise[1]["sigma"] < 2.0
    assert float(said[0].split()[2]) == pytest.approx(noise[0]["sigma"], abs=0.05)


def test_watch_with_the_noise_gate_off_says_nothing_of_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], camera_file: Path
) -> None:
    """A real-profile ``--config`` with ``noise_gate: null`` on noisy frames: no ``noise`` line or
    event (the gate has no estimate to report), and the run completes."""
    from skysentry.detect import DetectorConfig
    from skysentry.video import write_video

    rng = np.random.default_rng(6)
    frames = [
        np.clip(np.rint(150.0 + rng.normal(0.0, 4.0, (48, 64))), 0, 255).astype(np.uint8) for _ in range(6)
    ]
    video = tmp_path / "n.mkv"
    write_video(video, frames, fps=30.0)
    cfg = tmp_path / "det.json"
    cfg.write_text(json.dumps(DetectorConfig(noise_gate=None, thresholds={"greedy1": 0.9999}).to_dict()))
    ev = tmp_path / "e.jsonl"
    assert main(["watch", str(video), "--camera", str(camera_file), "--config", str(cfg), "--events", str(ev)]) == 0
    assert "watch: noise " not in capsys.readouterr().err
    assert not [r for r in map(json.loads, ev.read_text().splitlines()) if r["event"] == "noise"]


def test_attitude_drives_the_real_profile_detectors_camera_motion() -> None:
    """With a real-profile detector, the chain hands the detector the scene shift the attitude change
    predicts (f·tan of the yaw step, to the left) instead of its image estimate; without attitude it
    leaves the detector to its own estimate."""
    import dataclasses

    from skysentry.detect import DetectorConfig

    cam = CameraMount(**CAM)  # type: ignore[arg-type]
    vis = dataclasses.replace(VisionConfig(), detector=DetectorConfig(thresholds={"greedy1": 0.999}))
    ch = Chain(cam, vis, decision_config_for(cam, vis, 0.1))
    img = np.full((cam.height, cam.width), 120, np.uint8)
    step = math.radians(0.5)
    for k in range(3):
        ch.step(Frame(index=k, t=0.1 * k, image=img), (0.0, 0.0, 0.3 + step * k))
        if k:
            dy, dx = ch.detector._real.last_motion  # type: ignore[union-attr]
            assert dy == pytest.approx(0.0, abs=1e-6)
            assert dx == pytest.approx(-cam.focal_px * math.tan(step), rel=1e-6)
    ch.step(
        Frame(index=3, t=0.3, image=img), None
    )  # image-only: the detector's own (flat: rejected) estimate
    assert ch.detector._real.last_motion == (0.0, 0.0)  # type: ignore[union-attr]


@pytest.mark.parametrize("option", ["--summary", "--aot", "--events"])
def test_an_unwritable_output_fails_at_start_up_and_leaves_no_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], camera_file: Path, option: str
) -> None:
    """Every output of ``watch`` opens its temporary file before the first frame and they all appear
    together at the end: an unwritable --summary used to fail after the whole run, with --events
    already renamed into place; an unwritable --aot named its hidden temporary file."""
    from skysentry.video import write_video

    video = tmp_path / "v.mkv"
    write_video(video, [_blob_frame(np.random.default_rng(0), 20, 30) for _ in range(4)], fps=10.0)
    blocker = tmp_path / "afile"
    blocker.write_text("a file where a folder should be\n")
    outs = {"--summary": tmp_path / "s.json", "--aot": tmp_path / "a.json", "--events": tmp_path / "e.jsonl"}
    outs[option] = blocker / "x.json"
    argv = ["watch", str(video), "--camera", str(camera_file)]
    for opt, path in outs.items():
        argv += [opt, str(path)]
    assert main(argv) == 2
    line = _one_error_line(capsys, option, str(blocker / "x.json"))
    assert ".tmp" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "cam.json", "v.mkv"]
    # and written, they appear together
    outs[option] = tmp_path / "ok.json"
    argv = ["watch", str(video), "--camera", str(camera_file)]
    for opt, path in outs.items():
        argv += [opt, str(path)]
    assert main(argv) == 0
    capsys.readouterr()
    assert all(p.is_file() for p in outs.values())
    assert json.loads(outs["--summary"].read_text())["frames_processed"] == 4


def test_a_camera_without_decision_thresholds_is_one_error_line_before_any_frame(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Seed 001's threshold derivation has no solution for a short focal length (eq. (10)): the error
    names the camera file and the way out, at start-up (it used to come from the first frame, naming
    only ``r_max``)."""
    from skysentry.video import write_video

    video = tmp_path / "v.mkv"
    write_video(video, [_blob_frame(np.random.default_rng(0), 20, 30) for _ in range(4)], fps=10.0)
    cam = tmp_path / "short.json"
    cam.write_text(json.dumps({**CAM, "focal_px": 60.0}))
    ev = tmp_path / "e.jsonl"
    assert main(["watch", str(video), "--camera", str(cam), "--events", str(ev)]) == 2
    _one_error_line(capsys, "--camera", "short.json", "eq. (10)", "--decision")
    assert not ev.exists()
