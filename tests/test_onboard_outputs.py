"""The output thread of ``skysentry watch`` (skysentry.onboard.outputs): order, bounded queue, drops counted,
errors raised in the loop, everything written before the run returns; and a slow annotated-video writer
costs recorded frames, not frame latency (issue 14's latency target)."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skysentry.onboard.camera import CameraMount
from skysentry.onboard.events import EventWriter
from skysentry.onboard.outputs import OutputWorker
from skysentry.onboard.source import Frame, FrameSource
from skysentry.onboard.watch import Chain, Watch, WatchOptions, decision_config_for
from skysentry.sim.vision import VisionConfig


def test_work_runs_in_order_and_close_drains_the_queue() -> None:
    out: list[int] = []
    w = OutputWorker(maxsize=4)
    for k in range(50):
        w.submit(out.append, k)  # blocks for room: never dropped
    w.close()
    assert out == list(range(50))
    assert w.counters()["done"] == 50 and w.dropped == 0


def test_droppable_work_is_dropped_and_counted_when_the_queue_is_full() -> None:
    gate = threading.Event()
    w = OutputWorker(maxsize=2)
    w.submit(gate.wait)  # the writer is stuck on this one
    time.sleep(0.05)
    kept = [w.submit(lambda: None, droppable=True) for _ in range(5)]
    assert kept == [True, True, False, False, False] and w.dropped == 3
    gate.set()
    w.close()
    assert w.done == 3


def test_an_output_error_is_raised_in_the_submitting_thread() -> None:
    w = OutputWorker(maxsize=4)

    def fail() -> None:
        raise OSError(28, "No space left on device")

    w.submit(fail)
    deadline = time.monotonic() + 5
    while w.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    out: list[int] = []
    with pytest.raises(OSError, match="No space left"):
        w.submit(out.append, 1)
    w.submit(out.append, 2)  # handed over once; later work is not written (the output is broken)
    w.close()
    assert out == [] and w.failed


class _Live(FrameSource):
    def __init__(self, n: int, period: float) -> None:
        super().__init__("live")
        self.live, self.n, self.period, self.k = True, n, period, 0
        self.rng = np.random.default_rng(3)
        self.t0: float | None = None

    def read(self) -> Frame | None:
        if self.k >= self.n:
            return None
        if self.t0 is None:
            self.t0 = time.monotonic()
        wait = self.t0 + self.k * self.period - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        img = (150 + self.rng.normal(0, 1.5, (48, 64))).clip(0, 255).astype(np.uint8)
        self.k += 1
        return Frame(index=self.k - 1, t=self.k * self.period, image=img)


class _SlowRecorder:
    """A video writer that takes 50 ms a frame (an FFV1 encoder at 1920 x 1080 on a loaded machine)."""

    def __init__(self) -> None:
        self.frames = 0

    def write(self, image: Any, **kw: Any) -> None:
        time.sleep(0.05)
        self.frames += 1


def test_a_slow_video_writer_costs_recorded_frames_not_latency(tmp_path: Path) -> None:
    period, n = 0.01, 80
    cam = CameraMount(width=64, height=48, focal_px=600.0)
    vis = VisionConfig()
    chain = Chain(cam, vis, decision_config_for(cam, vis, period))
    rec = _SlowRecorder()
    ev = EventWriter(tmp_path / "e.jsonl")
    w = Watch(
        _Live(n, period), lambda f: chain, recorder=rec, events=ev, options=WatchOptions(output_queue=4)
    )
    s = w.run()
    ev.close()
    # synchronous, the 50 ms writer would age every processed frame by >= 50 ms and drop ~4 of 5
    assert s["latency_frame_s"]["median"] < 0.04
    # every processed frame is either recorded or counted as dropped by the output thread
    assert rec.frames + s["record_frames_dropped"] == s["frames_processed"]
    assert s["record_frames_dropped"] > 0 and rec.frames >= 1
    # the events were never dropped and stay in frame order
    lines = [json.loads(x) for x in (tmp_path / "e.jsonl").read_text().splitlines()]
    frames = [x["frame"] for x in lines]
    assert frames == sorted(frames) and lines[0]["event"] == "camera"


def test_a_file_played_frame_by_frame_records_every_frame() -> None:
    """No deadline (a video file without --realtime): the loop waits for the encoder, nothing dropped."""
    cam = CameraMount(width=64, height=48, focal_px=600.0)
    vis = VisionConfig()
    chain = Chain(cam, vis, decision_config_for(cam, vis, 0.1))
    src = _Live(30, 0.001)
    src.live = False
    rec = _SlowRecorder()
    rec_sleep = 0.01

    def write(image: Any, **kw: Any) -> None:
        time.sleep(rec_sleep)
        rec.frames += 1

    rec.write = write  # type: ignore[method-assign]
    s = Watch(src, lambda f: chain, recorder=rec, options=WatchOptions(output_queue=2)).run()
    assert s["frames_processed"] == 30 and s["record_frames_dropped"] == 0 and rec.frames == 30
    assert s["outputs"]["waits"] > 0  # the loop did wait for the slow encoder
