"""End to end on loopback: ``skysentry sim-vehicle`` + ``skysentry watch`` as two processes (issue 14).

The vehicle (SIL 6-DoF + renderer) streams its camera on 127.0.0.1 TCP and talks MAVLink 2 on 127.0.0.1
UDP; watch detects, decides and sends COLLISION, which the vehicle decodes with pymavlink and answers with
the paper's avoidance turn. Runs at 5× real time; every process has a hard timeout.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from skysentry.sim import EncounterConfig, ExplicitStates, Simulation
from skysentry.sim.daa import DaaScenario, write_daa
from skysentry.sim.vision import vision_encounter_config

#: seed 001, Section V: the collision decision must come t_Cdec = 4.3 s before the collision (UAV case;
#: 4 s + 20 m / (23 + 40) m/s, docs/reproduction-seed001.md)
T_CDEC_PAPER = 4.3
#: NMAC: 500 ft horizontal
NMAC_H_M = 500 * 0.3048
SPEED = "5"


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _daa_from_encounter(enc: EncounterConfig, path: Path) -> None:
    """The straight lines the closed loop flies for a Section IV encounter, as a .daa file."""
    sim = Simulation(vision_encounter_config(enc))
    a = sim.next_sample()
    sim.feed(None)
    b = sim.next_sample()
    assert a is not None and b is not None
    vi = (np.asarray(b["intruder_pos"]) - np.asarray(a["intruder_pos"])) / (b["t"] - a["t"])
    st = ExplicitStates(
        own_pos=tuple(float(v) for v in a["own_pos"]),
        own_vel=(float(enc.own_speed), 0.0, 0.0),
        intruder_pos=tuple(float(v) for v in a["intruder_pos"]),
        intruder_vel=tuple(float(v) for v in vi),
    )
    write_daa(path, DaaScenario("Ownship", "Intruder", st, 0.0))


@pytest.fixture(scope="module")
def scenarios(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("onboard")
    head_on = d / "cpa0.daa"
    _daa_from_encounter(EncounterConfig(intruder_size=10.0, intruder_speed=64.0, cpa=0.0), head_on)
    crossing = d / "cpa120.daa"
    _daa_from_encounter(
        EncounterConfig(intruder_size=10.0, intruder_speed=64.0, cpa=120.0, beta_h_deg=25.0, tau_deg=180.0),
        crossing,
    )
    cam = d / "camera.json"
    cam.write_text(
        json.dumps(
            {
                "width": 640,
                "height": 480,
                "focal_px": 600.0,
                "mount_roll_deg": 0.0,
                "mount_pitch_deg": 0.0,
                "mount_yaw_deg": 0.0,
            }  # fmt: skip
        )
    )
    return {"cpa0": head_on, "cpa120": crossing, "camera": cam, "dir": d}


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "skysentry.cli", *args]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return env


def _fly(
    daa: Path,
    camera: Path,
    out: Path,
    speed: str = SPEED,
    extra: tuple[str, ...] = (),
    watch_extra: tuple[str, ...] = (),
) -> tuple[dict, dict, list[dict], str]:
    udp = _free_port(socket.SOCK_DGRAM)
    tcp = _free_port(socket.SOCK_STREAM)
    veh = subprocess.Popen(
        _cmd("sim-vehicle", str(daa), "--mavlink", f"udpin:127.0.0.1:{udp}", "--video", f"tcp:127.0.0.1:{tcp}",
             "--camera", str(camera), "--speed", speed, "--wait", "20", "--summary", str(out / "vehicle.json"), *extra),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(), text=True,
    )  # fmt: skip
    try:
        w = subprocess.run(
            _cmd("watch", f"tcp:127.0.0.1:{tcp}", "--mavlink", f"udpout:127.0.0.1:{udp}", "--camera", str(camera),
                 "--events", str(out / "events.jsonl"), "--summary", str(out / "watch.json"), *watch_extra),
            capture_output=True, env=_env(), text=True, timeout=90,
        )  # fmt: skip
        _, verr = veh.communicate(timeout=60)
    finally:
        if veh.poll() is None:
            veh.kill()
            veh.wait()
    assert w.returncode == 0, w.stderr
    assert veh.returncode == 0, verr
    vehicle = json.loads((out / "vehicle.json").read_text())
    watch = json.loads((out / "watch.json").read_text())
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    return vehicle, watch, events, w.stderr


def test_head_on_collision_arrives_in_time_vehicle_turns_nmac_cleared(
    scenarios: dict[str, Path], tmp_path: Path
) -> None:
    # lock-step (no frame dropped) keeps the outcome independent of the load on a shared test machine;
    # the pacing that drops frames is tested on its own (test_onboard.py) and by the Ctrl-C test below
    vehicle, watch, events, err = _fly(
        scenarios["cpa0"],
        scenarios["camera"],
        tmp_path,
        extra=("--lockstep",),
        watch_extra=("--intruder-size", "10"),
    )
    # the straight lines collide: the no-avoidance shadow has an NMAC (independent of the chain)
    assert vehicle["nmac_no_avoid"] is True
    assert vehicle["min_sep_no_avoid_m"] < 1.0
    # a COLLISION (decoded by the vehicle's pymavlink) with threat level HIGH, before t_c − t_Cdec
    assert vehicle["collision_received"] is True
    assert vehicle["collision_threat_level"] == 2
    assert vehicle["t_cdec"] == pytest.approx(T_CDEC_PAPER)
    assert vehicle["collision_rx_t"] < vehicle["t_c"] - T_CDEC_PAPER
    # the id is watch's track id, and watch reported the same alert
    assert vehicle["collision_track_id"] == next(
        e["track_id"] for e in events if e["event"] == "decision" and e["alert"]
    )
    assert watch["alerts"] >= 1 and watch["collision_messages"] >= 1
    # the miss distance of the COLLISION (CPA x the intruder's size, given as the simulated R = 10 m): on
    # this collision course (true miss 0 m) it lies inside the NMAC cylinder, 500 ft / 100 ft
    h, v = vehicle["collision_horizontal_minimum_delta"], vehicle["collision_altitude_minimum_delta"]
    assert h is not None and v is not None and 0.0 <= h < NMAC_H_M and 0.0 <= v < 100 * 0.3048
    alert = next(e for e in events if e["event"] == "decision" and e["alert"])
    # the same estimate (the alert's step) in the event log; float32 on the wire
    assert alert["miss"]["horizontal_m"] == pytest.approx(h, rel=1e-5, abs=1e-4)
    assert alert["miss"]["vertical_m"] == pytest.approx(v, rel=1e-5, abs=1e-4)
    # the vehicle turned (Section V: until the intruder is at 80°) and the NMAC is cleared
    assert vehicle["avoidance_started"] is True
    assert vehicle["avoidance_time"] >= vehicle["collision_rx_t"]
    assert vehicle["max_course_change_deg"] > 45.0
    assert vehicle["nmac_avoid"] is False
    assert vehicle["min_sep_avoid_m"] > NMAC_H_M
    # the camera and decision configuration are in the event log
    cam = next(e for e in events if e["event"] == "camera")
    assert (cam["camera"]["width"], cam["camera"]["height"], cam["camera"]["focal_px"]) == (640, 480, 600.0)
    assert cam["decision"]["s_lim0"] == pytest.approx(
        0.51, abs=0.006
    )  # seed 001: S_LIM0 = 0.51 px/s at f = 600
    # the autopilot's attitude was used
    assert any(e["event"] == "attitude" and e["source"] == "autopilot" for e in events)
    assert "COLLISION" in err


def test_crossing_cpa120_sends_no_collision(scenarios: dict[str, Path], tmp_path: Path) -> None:
    # lock-step: the crossing intruder moves ≈ 1 px per frame, the most the HMM's transition patch
    # follows, so a burst of frames dropped under CPU contention (two processes on a shared machine)
    # would lose it; the vehicle waits for watch on every frame instead (no frame dropped)
    vehicle, watch, events, _ = _fly(
        scenarios["cpa120"], scenarios["camera"], tmp_path, extra=("--lockstep",)
    )
    assert vehicle["lockstep"] is True and vehicle["frames_dropped_at_sender"] == 0
    assert watch["frames_dropped"] == 0 and watch["frames_processed"] == vehicle["samples"]
    # the intruder was seen and tracked (the test is not vacuous) ...
    tracks = [e for e in events if e["event"] == "track"]
    assert watch["tracks"] >= 1 and len(tracks) >= 30
    # ... at the elevation of a co-altitude intruder once the autopilot's attitude is applied (the
    # camera pitches up with the trim angle of attack, ≈ 10°, so the raw image elevation is ≈ −9°)
    el = np.array([e["elevation_ned_deg"] for e in tracks])
    el_body = np.array([e["elevation_body_deg"] for e in tracks])
    assert np.median(np.abs(el)) < 0.5 < np.median(np.abs(el_body))
    # ... and no COLLISION was sent or received, no turn flown
    assert watch["collision_messages"] == 0
    assert vehicle["collision_received"] is False and vehicle["collision_messages"] == 0
    assert vehicle["avoidance_started"] is False
    assert vehicle["min_sep_avoid_m"] > 1000.0


def test_ctrl_c_ends_cleanly_and_flushes_outputs(scenarios: dict[str, Path], tmp_path: Path) -> None:
    ev, aot, rec = tmp_path / "events.jsonl", tmp_path / "aot.json", tmp_path / "watch.mkv"
    p = subprocess.Popen(
        _cmd("watch", f"sim:{scenarios['cpa0']}", "--speed", "1", "--camera", str(scenarios["camera"]),
             "--events", str(ev), "--aot", str(aot), "--record", str(rec), "--summary", str(tmp_path / "s.json")),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(), text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        # wait until the loop runs (the temporary events file grows), then Ctrl-C
        while time.monotonic() < deadline and not any(
            f.stat().st_size > 2000 for f in tmp_path.glob(".events.*")
        ):
            time.sleep(0.1)
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=15)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, err
    assert "Traceback" not in err and "stopped by Ctrl-C" in err
    lines = [json.loads(line) for line in ev.read_text().splitlines()]
    assert lines[0]["event"] == "start" and lines[-1]["event"] == "stop"
    assert lines[-1]["interrupted"] is True and lines[-1]["frames_processed"] > 5
    from skysentry.onboard.aot import check_aot

    check_aot(json.loads(aot.read_text()))
    # the annotated video holds every processed frame the output thread did not have to drop (lossless
    # FFV1, closed cleanly): the queued frames are written before the run returns
    import cv2

    cap = cv2.VideoCapture(str(rec))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    stop = lines[-1]
    assert stop["outputs"]["dropped"] == stop["record_frames_dropped"]
    assert n == stop["frames_processed"] - stop["record_frames_dropped"] and n > 5
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary files left
