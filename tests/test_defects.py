"""Defective sensor pixels (skysentry.detect.defects): stuck pixels are marked only when isolated, fixed
in the image for the required frames while the scene moved; their evidence is removed; bad parameters
are typed errors."""

from __future__ import annotations

import numpy as np
import pytest

from skysentry.detect import Detector
from skysentry.detect.config import DetectorConfig
from skysentry.detect.defects import DefectivePixels
from skysentry.errors import InvalidValueError

SHAPE = (40, 50)


def _noise(rng):
    return rng.uniform(0.0, 1.0, SHAPE).astype(np.float32)


def _run(n, spikes, shift, **kw):
    """Feed ``n`` noise frames; ``spikes(k)`` → list of (r, c, value) set in frame k; ``shift(k)`` →
    (dy, dx). Returns the detector and the cleaned frames."""
    rng = np.random.default_rng(0)
    d = DefectivePixels(SHAPE, **kw)
    out = []
    for k in range(n):
        z = _noise(rng)
        for r, c, v in spikes(k):
            z[r, c] = v
        out.append(d.update(z, *shift(k)).copy())
    return d, out


def test_a_stuck_pixel_is_marked_after_its_frames_while_the_scene_moves():
    d, out = _run(25, lambda k: [(10, 12, 50.0)], lambda k: (1.0, 0.0), frames=10, motion=2.0)
    # the evidence is untouched until the pixel has been a spike for 10 frames, then it is its
    # neighbours' maximum (below 1: the noise)
    assert all(o[10, 12] == 50.0 for o in out[:9])
    assert all(o[10, 12] < 1.0 for o in out[9:])
    assert d.marked[10, 12] and d.marked.sum() == 1
    # nothing else was changed: the other pixels are the noise as drawn
    rng = np.random.default_rng(0)
    for o in out:
        z = _noise(rng)
        z[10, 12] = o[10, 12]
        np.testing.assert_array_equal(o, z)


def test_still_camera_moving_spike_or_extended_blob_is_never_marked():
    # a still scene: the clutter background removes a stuck pixel; a still point target is kept
    d, out = _run(40, lambda k: [(10, 12, 50.0)], lambda k: (0.0, 0.0), frames=10, motion=2.0)
    assert not d.marked.any() and all(o[10, 12] == 50.0 for o in out)
    # a spike that moves one pixel a frame (a target) while the scene moves
    d, out = _run(40, lambda k: [(10, 5 + k, 50.0)], lambda k: (1.0, 0.0), frames=10, motion=2.0)
    assert not d.marked.any()
    # a target over two pixels (optics spread a real target): not isolated
    d, out = _run(40, lambda k: [(10, 12, 50.0), (10, 13, 40.0)], lambda k: (1.0, 0.0), frames=10, motion=2.0)
    assert not d.marked.any()
    # a camera that moved less than the required displacement over the frames
    d, out = _run(40, lambda k: [(10, 12, 50.0)], lambda k: (0.05, 0.0), frames=10, motion=2.0)
    assert not d.marked.any()


class _DenseReference:
    """The stage as first written, dense over the image (independent of defects.py): per-pixel counters
    of consecutive spike frames and of quiet frames, the 8-neighbour maximum by an explicit loop."""

    def __init__(self, shape, frames, motion, contrast):
        self.frames, self.motion, self.contrast = frames, motion, np.float32(contrast)
        self.count = np.zeros(shape, int)
        self.quiet = np.zeros(shape, int)
        self.marked = np.zeros(shape, bool)
        self.pos = [(0.0, 0.0)]

    def update(self, z, dy, dx):
        h, w = z.shape
        self.pos = (self.pos + [(self.pos[-1][0] + dy, self.pos[-1][1] + dx)])[-self.frames :]
        ring = np.full((h, w), np.inf, np.float32)  # the outer pixels can never be spikes
        inner = np.full((h - 2, w - 2), -np.inf, np.float32)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr or dc:
                    inner = np.maximum(inner, z[1 + dr : h - 1 + dr, 1 + dc : w - 1 + dc])
        ring[1:-1, 1:-1] = inner
        spike = z > np.maximum(ring + self.contrast, ring * np.float32(2.0))
        self.count = np.where(spike, self.count + 1, 0)
        self.quiet = np.where(spike, 0, self.quiet + 1)
        (y0, x0), (y1, x1) = self.pos[0], self.pos[-1]
        if len(self.pos) >= self.frames and np.hypot(y1 - y0, x1 - x0) >= self.motion:
            self.marked |= self.count >= self.frames
        self.marked &= self.quiet < self.frames
        z[self.marked] = ring[self.marked]
        return z


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_equals_a_dense_reference_on_random_sequences(seed):
    # random spikes that stay, move, vanish and come back, over a camera that moves in bursts
    rng = np.random.default_rng(seed)
    stuck = [(int(rng.integers(1, SHAPE[0] - 1)), int(rng.integers(1, SHAPE[1] - 1))) for _ in range(6)]
    d = DefectivePixels(SHAPE, frames=6, motion=2.0, contrast=3.0)
    ref = _DenseReference(SHAPE, 6, 2.0, 3.0)
    marked_ever = 0
    for k in range(80):
        z = rng.uniform(0.0, 2.0, SHAPE).astype(np.float32)
        for i, (r, c) in enumerate(stuck):
            if (k // (7 + i)) % 3 != 2:  # each present two thirds of the time, in runs
                z[r, c] = 40.0 + i
        for _ in range(5):  # transient spikes
            z[rng.integers(0, SHAPE[0]), rng.integers(0, SHAPE[1])] = 30.0
        dy, dx = (1.0, 0.5) if (k // 10) % 2 == 0 else (0.0, 0.0)
        got = d.update(z.copy(), dy, dx)
        want = ref.update(z.copy(), dy, dx)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(d.marked, ref.marked)
        marked_ever += int(ref.marked.any())
    assert marked_ever > 10  # the sequences do mark pixels (the comparison is not of two empty sets)


def test_a_marked_pixel_is_released_only_after_its_frames_without_the_spike():
    # stuck from frame 0 to 19, absent 20–24 (over a bright cloud), stuck again 25–29, absent from 30
    def spikes(k):
        return [(10, 12, 50.0)] if k < 20 or 25 <= k < 30 else []

    d, out = _run(45, spikes, lambda k: (1.0, 0.0), frames=10, motion=2.0)
    assert all(o[10, 12] < 1.0 for o in out[25:30])  # still marked when it comes back
    assert not d.marked[10, 12]  # released 10 frames after frame 29
    d2, _ = _run(38, spikes, lambda k: (1.0, 0.0), frames=10, motion=2.0)
    assert d2.marked[10, 12]  # 8 quiet frames: still marked
    d.reset()
    assert not d.marked.any()


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"defect_frames": 1}, "defect_frames: must be an integer in"),
        ({"defect_frames": 256}, "defect_frames: must be an integer in"),
        ({"defect_frames": True}, "defect_frames"),
        ({"defect_frames": 2.5}, "defect_frames"),
        ({"defect_motion": -1.0}, "defect_motion: must be a finite number"),
        ({"defect_motion": float("nan")}, "defect_motion"),
        ({"defect_contrast": "3"}, "defect_contrast: must be a finite number"),
        ({"defect_contrast": float("inf")}, "defect_contrast"),
    ],
)
def test_bad_parameters_are_typed_errors(kw, match):
    with pytest.raises(InvalidValueError, match=match):
        DetectorConfig(**kw)


def test_bad_update_input_is_a_typed_error():
    d = DefectivePixels(SHAPE)
    with pytest.raises(InvalidValueError, match="z: shape"):
        d.update(np.zeros((3, 3), np.float32), 0.0, 0.0)
    with pytest.raises(InvalidValueError, match="defect_frames"):
        DefectivePixels(SHAPE, frames=None)
    # numpy scalars are the numbers they hold
    c = DetectorConfig(defect_frames=np.int64(12), defect_motion=np.float32(3.0))
    assert c.defect_frames == 12 and c.defect_motion == 3.0
    assert DetectorConfig.from_dict(c.to_dict()) == c
    assert DetectorConfig(defect_frames=None).defect_frames is None


def _panning(n, stuck):
    """A textured sky panned one pixel a frame (a camera that moves), with a stuck pixel fixed in the
    image when ``stuck``."""
    rng = np.random.default_rng(3)
    base = (rng.normal(120.0, 3.0, (80, 160)) + np.linspace(0, 20, 160)[None, :]).clip(0, 255)
    frames = []
    for k in range(n):
        f = np.ascontiguousarray(base[10:70, k : k + 100]).astype(np.uint8)
        if stuck:
            f[30, 50] = 255
        frames.append(f)
    return frames


def test_the_detector_loses_a_stuck_pixel_of_a_panning_camera_and_not_without_the_stage():
    frames = _panning(40, stuck=True)
    peaks = {}
    for name, cfg in (("on", DetectorConfig(polarity="bright", motion="phase")), ("off", DetectorConfig(polarity="bright", motion="phase", defect_frames=None))):
        d = Detector(frames[0].shape, config=cfg)
        peaks[name] = [d.step(f).evidence_peak for f in frames]
    late = slice(20, None)
    assert sum(p == (30, 50) for p in peaks["off"][late]) >= 15  # the stuck pixel holds the single-frame peak
    assert not any(p == (30, 50) for p in peaks["on"][late])


def test_without_a_defect_the_stage_changes_nothing():
    frames = _panning(30, stuck=False)
    res = {}
    for name, cfg in (("on", DetectorConfig(polarity="bright", motion="phase")), ("off", DetectorConfig(polarity="bright", motion="phase", defect_frames=None))):
        d = Detector(frames[0].shape, config=cfg)
        res[name] = [d.step(f) for f in frames]
    for a, b in zip(res["on"], res["off"], strict=True):
        assert (a.greedy1, a.greedy2, a.isd_log10, a.evidence_max) == (b.greedy1, b.greedy2, b.isd_log10, b.evidence_max)
