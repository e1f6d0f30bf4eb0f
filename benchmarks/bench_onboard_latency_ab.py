"""A/B benchmark of the onboard loop's frame path: the same frames, with and without the outputs, under
whichever ``skysentry`` is first on ``PYTHONPATH`` (issue 14; docs/performance.md).

Two steps, so that two source trees (e.g. a branch and the commit before it) play byte-identical frames::

    python benchmarks/bench_onboard_latency_ab.py render --size 1920x1080 --frames 240 --out f1080.npz
    PYTHONPATH=OLD/python python benchmarks/bench_onboard_latency_ab.py run f1080.npz --label old
    PYTHONPATH=NEW/python python benchmarks/bench_onboard_latency_ab.py run f1080.npz --label new

``render``: the head-on CPA 0 encounter of ``bench_onboard.py`` (closed-loop renderer, the last
``--frames`` samples before the crossing), saved as an ``.npz``. ``run``: plays them as a live 30 fps
source to :class:`skysentry.onboard.watch.Watch` (closed-loop chain, paper profile) with MAVLink to a
127.0.0.1 listener, first with MAVLink only, then also writing the JSON Lines events, the AOT results
and the annotated FFV1 video; prints one JSON line: per pass frames processed / dropped, arrival → end of
the frame's processing median / p99 / max [ms], the arrival → COLLISION send of the alert, the video
frames the writer dropped (None where the tree has no output threads) and the wall time. Only the
``Watch`` API common to both trees is used.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MAVLINK20", "1")


def render(size: str, n: int, out: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_onboard

    w, h = (int(v) for v in size.lower().split("x"))
    frames, render_s = bench_onboard._frames(w, h, n, seed=1)
    np.savez(
        out,
        idx=np.array([f.index for f in frames]),
        t=np.array([f.t for f in frames]),
        img=np.stack([f.image for f in frames]),
    )
    print(json.dumps({"size": size, "frames": len(frames), "render_s": render_s, "out": out}))


def run(path: str, label: str, fps: float = 30.0) -> dict[str, Any]:
    import skysentry
    from skysentry.onboard.aot import AotWriter
    from skysentry.onboard.camera import CameraMount
    from skysentry.onboard.events import EventWriter
    from skysentry.onboard.mavlink import MavlinkLink
    from skysentry.onboard.source import Frame, FrameSource
    from skysentry.onboard.watch import Chain, Watch, decision_config_for
    from skysentry.report.video import OverlayVideoWriter
    from skysentry.sim.vision import VisionConfig

    data = np.load(path)
    imgs, ts, idx = data["img"], data["t"], data["idx"]
    h, w = imgs.shape[1:]
    cam = CameraMount(width=int(w), height=int(h), focal_px=600.0 * int(w) / 640.0)
    vis = VisionConfig(width=int(w), height=int(h), focal_px=cam.focal_px)

    class Replay(FrameSource):
        live = True

        def __init__(self) -> None:
            super().__init__("replay")
            self.k = 0
            self.t0: float | None = None

        def read(self) -> Any:
            if self.k >= len(imgs):
                return None
            if self.t0 is None:
                self.t0 = time.monotonic()
            wait = self.t0 + self.k / fps - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            k, self.k = self.k, self.k + 1
            return Frame(index=int(idx[k]), t=float(ts[k]), image=imgs[k], clock="autopilot")

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sink = MavlinkLink(f"udpin:127.0.0.1:{port}", heartbeat_hz=0)
    res: dict[str, Any] = {"label": label, "skysentry": skysentry.__file__, "size": f"{w}x{h}"}
    with tempfile.TemporaryDirectory() as d:
        for outputs in (False, True):
            link = MavlinkLink(f"udpout:127.0.0.1:{port}")
            outs: dict[str, Any] = {}
            if outputs:
                outs = {
                    "events": EventWriter(Path(d) / "e.jsonl"),
                    "aot": AotWriter(Path(d) / "a.json"),
                    "recorder": OverlayVideoWriter(Path(d) / "r.mkv", fps=fps),
                }
            lat: list[float] = []
            watch = Watch(
                Replay(),
                lambda f: Chain(cam, vis, decision_config_for(cam, vis, 1.0 / 14.2857)),
                link=link,
                on_step=lambda f, st, lat=lat: lat.append(time.monotonic() - f.arrival),
                **outs,
            )
            t0 = time.monotonic()
            summ = watch.run()
            wall = time.monotonic() - t0
            for o in outs.values():
                o.close()
            link.close()
            a = np.asarray(lat[1:]) * 1e3  # the first frame builds the chain
            res["outputs" if outputs else "mavlink_only"] = {
                "processed": summ["frames_processed"],
                "dropped": summ["frames_dropped"],
                "median_ms": float(np.median(a)),
                "p99_ms": float(np.percentile(a, 99)),
                "max_ms": float(a.max()),
                "collision_ms": [1e3 * v for v in watch.latency_collision],
                "record_frames_dropped": summ.get("record_frames_dropped"),
                "wall_s": wall,
            }
    sink.close()
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render")
    r.add_argument("--size", default="640x512")
    r.add_argument("--frames", type=int, default=240)
    r.add_argument("--out", required=True)
    p = sub.add_parser("run")
    p.add_argument("frames")
    p.add_argument("--label", default="")
    a = ap.parse_args(argv)
    if a.cmd == "render":
        render(a.size, a.frames, a.out)
    else:
        print(json.dumps(run(a.frames, a.label)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
