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


def test_a_marked_pixel_is_released_only_after_its_frames_without_the_spike():
    # stuck from frame 0 to 19, absent 20–24 (over a bright cloud), stuck again 25–29, absent from 30
    def spikes(k):
        return [(10, 12, 50.0)] if k < 20 or 25 <= k < 30 else []

    d, out = _run(45, spikes, lambda k: (1.0, 0.0), frames=10, motion=2.0)
    assert all(o[10, 12] < 1.0 for o in out[25:30])  # still marked when it comes back
    assert d.marked[10, 12] is np.False_ or not d.marked[10, 12]  # released 10 frames after frame 29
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
