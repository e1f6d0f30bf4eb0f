"""Benchmark: latency of ``skysentry watch`` from frame arrival to the MAVLink send (issue 14).

Run: ``python benchmarks/bench_onboard.py [--sizes 640x512 1920x1080] [--frames 240] [--fps 30]
[--profiles paper real]``.

For each size the head-on CPA 0 encounter (R = 10 m at 64 m/s, own craft 20 m/s) is rendered by the
closed loop's renderer (f = 600 px per 640 px of width, the same field of view), the last ``--frames``
samples before the crossing are kept in memory, and the frames are then played to the onboard loop as a
live source at ``--fps`` (a thread stamps each frame's arrival, the pacing drops frames when the
pipeline is slower). The loop runs the whole chain — detector, image parameters, decision — and sends
COLLISION / DEBUG_VECT over MAVLink 2 to a listener on 127.0.0.1 (UDP); ``--outputs`` also writes the
JSON Lines events, the AOT results and the annotated FFV1 video (on the output threads,
:mod:`skysentry.onboard.outputs`). Reported:

* per frame: arrival → end of the MAVLink stage (where COLLISION is sent on an alert), median / p99 /
  max over all frames and over the frames with an active track (the frames on which COLLISION can be
  sent: the chain does its full work there);
* the frame → COLLISION send latency of the run's alert (one per run, ``--runs`` runs);
* frames dropped (and, with ``--outputs``, the annotated video's frames the writer thread dropped);
* where the time goes: per-frame ``time.perf_counter`` spans of the detector step, the copy of its
  morphology output, the image-parameter tracker, the decision and the MAVLink stage (median / p99).

``--profiles``: the detector of the closed loop (``paper``, what ``watch sim:``/``tcp:`` runs) and the
default real-video profile with the shipped thresholds (``real``, what ``watch`` runs on a camera or a
video: :func:`skysentry.onboard.cli.default_vision`); the tracker and decision are the same.
Target (issue 14): ≤ 1 frame period (33.3 ms at 30 fps).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MAVLINK20", "1")


def _frames(width: int, height: int, n: int, seed: int) -> tuple[list[Any], float]:
    from skysentry.onboard.source import Frame, sim_setup
    from skysentry.sim import EncounterConfig, ExplicitStates, Simulation
    from skysentry.sim.daa import DaaScenario, write_daa
    from skysentry.sim.vision import VisionConfig, vision_encounter_config

    vis = VisionConfig(width=width, height=height, focal_px=600.0 * width / 640.0)
    enc = vision_encounter_config(EncounterConfig(intruder_size=10.0, intruder_speed=64.0, cpa=0.0), vis)
    sim = Simulation(enc)
    a = sim.next_sample()
    sim.feed(None)
    b = sim.next_sample()
    assert a is not None and b is not None
    vi = (np.asarray(b["intruder_pos"]) - np.asarray(a["intruder_pos"])) / (b["t"] - a["t"])
    st = ExplicitStates(
        own_pos=tuple(float(v) for v in a["own_pos"]),
        own_vel=(20.0, 0.0, 0.0),
        intruder_pos=tuple(float(v) for v in a["intruder_pos"]),
        intruder_vel=tuple(float(v) for v in vi),
    )
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "cpa0.daa"
        write_daa(p, DaaScenario("Ownship", "Intruder", st, 0.0))
        setup = sim_setup(str(p), vision=vis, avoidance=False, seed=seed)
    samples = []
    while (s := setup.simulation.next_sample()) is not None:
        setup.simulation.feed(None)
        samples.append(s)
    rng = [float(np.linalg.norm(np.asarray(s["intruder_pos"]) - np.asarray(s["own_pos"]))) for s in samples]
    end = int(np.argmin(rng))  # the crossing
    keep = range(max(end - n, 0), end)
    out = []
    t0 = time.perf_counter()
    for k in keep:
        img, _, _, _ = setup.render(k, samples[k])
        out.append(Frame(index=k, t=float(samples[k]["t"]), image=img, clock="autopilot"))
    return out, time.perf_counter() - t0


class _Replay:
    """In-memory frames as a live source at ``fps`` (frame arrival stamped by the pacing thread)."""

    def __init__(self, frames: list[Any], fps: float) -> None:
        from skysentry.onboard.source import FrameSource

        class R(FrameSource):
            live = True

            def __init__(self) -> None:
                super().__init__("replay")
                self.k = 0
                self.t0: float | None = None

            def read(self) -> Any:
                if self.k >= len(frames):
                    return None
                if self.t0 is None:
                    self.t0 = time.monotonic()
                wait = self.t0 + self.k / fps - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                f = frames[self.k]
                self.k += 1
                return f

        self.source = R()


def _stats(v: list[float]) -> dict[str, float | int]:
    a = np.asarray(v) * 1e3
    if a.size == 0:
        return {"n": 0}
    return {"n": int(a.size), "median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(a.max())}  # fmt: skip


class _Spans:
    """perf_counter spans of named methods of the chain's stages."""

    def __init__(self) -> None:
        self.t: dict[str, list[float]] = {}

    def wrap(self, obj: Any, name: str, key: str) -> None:
        fn = getattr(obj, name)

        def timed(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.t.setdefault(key, []).append(time.perf_counter() - t0)

        setattr(obj, name, timed)

    def stats(self) -> dict[str, Any]:
        return {k: _stats(v) for k, v in self.t.items()}


def run_size(
    width: int,
    height: int,
    n: int,
    fps: float,
    runs: int,
    profile: str = "paper",
    frames: Any = None,
    outputs: bool = False,
) -> dict[str, Any]:
    import dataclasses

    from skysentry.onboard.camera import CameraMount
    from skysentry.onboard.cli import default_vision
    from skysentry.onboard.mavlink import MavlinkLink
    from skysentry.onboard.watch import Chain, Watch, decision_config_for
    from skysentry.sim.vision import VisionConfig

    if frames is None:
        frames, render_s = _frames(width, height, n, seed=1)
    else:
        frames, render_s = frames
    cam = CameraMount(width=width, height=height, focal_px=600.0 * width / 640.0)
    vis = VisionConfig(width=width, height=height, focal_px=cam.focal_px)
    if profile == "real":
        vis = dataclasses.replace(vis, detector=default_vision("camera")[0].detector)
    spans = _Spans()

    def chain_factory(f: Any) -> Any:
        ch = Chain(cam, vis, decision_config_for(cam, vis, 1.0 / 14.2857))
        spans.wrap(ch.detector, "step", "detector_step")
        spans.wrap(ch.detector, "morphology_output", "morphology_copy")
        spans.wrap(ch.tracker, "update", "tracker_update")
        make = ch._decider_cls

        def decider(cfg: Any) -> Any:
            d = make(cfg)
            spans.wrap(d, "step", "decision_step")
            return d

        ch._decider_cls = decider
        return ch

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sink = MavlinkLink(f"udpin:127.0.0.1:{port}", heartbeat_hz=0, keep=("COLLISION",))
    all_lat: list[float] = []
    tracked: list[float] = []
    collision: list[float] = []
    dropped = processed = record_dropped = 0
    tmp = tempfile.TemporaryDirectory()
    try:
        for _ in range(runs):
            link = MavlinkLink(f"udpout:127.0.0.1:{port}")
            steps: list[tuple[float, bool]] = []

            def on_step(f: Any, st: Any, steps: list[tuple[float, bool]] = steps) -> None:
                steps.append(
                    (time.monotonic() - f.arrival, st.track_id is not None and st.measurement is not None)
                )

            outs: dict[str, Any] = {}
            if outputs:
                from skysentry.onboard.aot import AotWriter
                from skysentry.onboard.events import EventWriter
                from skysentry.report.video import OverlayVideoWriter

                outs = {
                    "events": EventWriter(Path(tmp.name) / "events.jsonl"),
                    "aot": AotWriter(Path(tmp.name) / "aot.json"),
                    "recorder": OverlayVideoWriter(Path(tmp.name) / "watch.mkv", fps=fps),
                }
            w = Watch(_Replay(frames, fps).source, chain_factory, link=link, on_step=on_step, **outs)
            spans.wrap(w, "_mavlink", "mavlink_stage")
            summary = w.run()
            link.close()
            for o in outs.values():
                o.close()
            record_dropped += int(summary.get("record_frames_dropped") or 0)
            all_lat += [a for a, _ in steps[1:]]
            tracked += [a for a, t in steps[1:] if t]
            collision += w.latency_collision
            dropped += summary["frames_dropped"]
            processed += summary["frames_processed"]
    finally:
        n_rx = len(sink.drain())
        sink.close()
        tmp.cleanup()
    return {
        "size": f"{width}x{height}",
        "profile": profile,
        "outputs": "events + AOT + FFV1 video" if outputs else "MAVLink only",
        "record_frames_dropped": record_dropped,
        "spans": spans.stats(),
        "frames_per_run": len(frames),
        "runs": runs,
        "replay_fps": fps,
        "frame_period_ms": 1e3 / fps,
        "render_s": render_s,
        "processed": processed,
        "dropped": dropped,
        "arrival_to_send_all": _stats(all_lat),
        "arrival_to_send_tracked": _stats(tracked),
        "arrival_to_collision_ms": [1e3 * v for v in collision],
        "collision_messages_received_by_listener": n_rx,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["640x512", "1920x1080"])
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--profiles", nargs="+", choices=("paper", "real"), default=["paper", "real"])
    ap.add_argument("--json", default=None)
    ap.add_argument(
        "--outputs", action="store_true", help="also write events, AOT results and the annotated FFV1 video"
    )
    a = ap.parse_args(argv)
    res = []
    for s in a.sizes:
        w, h = (int(v) for v in s.lower().split("x"))
        frames = _frames(w, h, a.frames, seed=1)
        for prof in a.profiles:
            r = run_size(w, h, a.frames, a.fps, a.runs, prof, frames, a.outputs)
            res.append(r)
            print(json.dumps(r, indent=2), flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0 if all(math.isfinite(r["frame_period_ms"]) for r in res) else 1


if __name__ == "__main__":
    sys.exit(main())
