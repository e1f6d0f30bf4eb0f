"""Frame-to-background registration of the clutter background (``DetectorConfig.clutter_register``):
the Rust kernel against its numpy formula, the offset it finds against a constructed shift, the drift
it removes from a background moved by a biased motion estimate, and bad values."""

from __future__ import annotations

import numpy as np
import pytest

from skysentry import _core
from skysentry.detect import DetectorConfig
from skysentry.detect.clutter import ClutterBackground, shift_integer
from skysentry.detect.registration import align_costs_reference, align_offset, choose_offset
from skysentry.errors import InvalidValueError, ShapeError


def _structure(h: int, w: int, seed: int) -> np.ndarray:
    """Sparse sharp structure on weak noise: point features and thin lines (what clutter is)."""
    rng = np.random.default_rng(seed)
    s = rng.random((h, w)).astype(np.float32) * 0.5
    idx = rng.integers(0, h * w, size=h * w // 40)
    s.flat[idx] += rng.uniform(5, 30, size=idx.size).astype(np.float32)
    s[:, w // 3] += 20.0
    s[h // 2, :] += 15.0
    return s


@pytest.mark.parametrize("seed", range(6))
def test_rust_kernel_equals_the_numpy_formula(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    h, w = int(rng.integers(20, 90)), int(rng.integers(20, 130))
    z = rng.random((h, w)).astype(np.float32) * 10
    bg = rng.random((h, w)).astype(np.float32) * 10
    dy, dx = int(rng.integers(-5, 6)), int(rng.integers(-5, 6))
    radius = int(rng.integers(1, 4))
    first_row, border = int(rng.integers(0, h // 3)), int(rng.integers(0, 5))
    oy, ox, costs = _core.align_search(z, bg, dy, dx, radius=radius, first_row=first_row, border=border)
    ref = align_costs_reference(z, bg, dy, dx, radius=radius, first_row=first_row, border=border)
    assert ref is not None
    np.testing.assert_allclose(np.array(costs).reshape(ref.shape), ref, rtol=1e-6)
    assert (oy, ox) == choose_offset(ref)
    assert align_offset(
        z, bg, dy, dx, radius=radius, first_row=first_row, border=border, backend="numpy"
    ) == (
        oy,
        ox,
    )


@pytest.mark.parametrize(("true", "predicted"), [((3, -2), (2, -1)), ((-4, 5), (-4, 4)), ((0, 0), (1, 1))])
def test_finds_the_residual_of_a_known_shift(true, predicted) -> None:
    h, w = 96, 128
    bg = _structure(h, w, 1)
    z = shift_integer(bg, *true)  # the frame: the background moved by the true shift
    want = (true[0] - predicted[0], true[1] - predicted[1])
    assert align_offset(z, bg, *predicted, radius=1) == want
    assert align_offset(z, bg, *predicted, radius=1, backend="numpy") == want
    # the right prediction is kept (ties and all)
    assert align_offset(z, bg, *true, radius=2) == (0, 0)


def test_no_region_or_no_radius_means_no_correction() -> None:
    z = _structure(32, 32, 2)
    assert align_offset(z, z, 40, 0, radius=1) == (0, 0)  # the shift leaves no common region
    assert align_offset(z, z, 1, 1, radius=0) == (0, 0)
    assert align_costs_reference(z, z, 40, 0, radius=1) is None
    assert _core.align_search(z, z, 40, 0)[2] == []
    for big in (2**40, -(2**70)):  # beyond the frame, or beyond int64: still no correction
        assert align_offset(z, z, big, 0) == (0, 0) and align_offset(z, z, 0, big, backend="numpy") == (0, 0)


def _mast_sequence(n: int, h: int, w: int, step: float):
    """A scene of sparse structure panning ``step`` px/frame to the left, and a 1-px mast."""
    base = _structure(h, w + int(n * step) + 8, 3) * 0.2
    base[20:60, 40] = 30.0  # the mast, static in the scene
    frames = []
    for k in range(n):
        off = int(round(k * step))
        frames.append(np.ascontiguousarray(base[:, off : off + w]))
    return frames


@pytest.mark.parametrize("backend", ["rust", "numpy"])
def test_registration_cancels_a_mast_under_a_biased_motion_estimate(backend: str) -> None:
    # the camera pans 1 px/frame; the motion estimate says 0.8 px/frame: the background drifts 0.2 px
    # a frame and, after 15 frames, 3 px off, the mast is back in the evidence — unless registered
    frames = _mast_sequence(30, 80, 120, 1.0)
    peak = {}
    for reg in (0, 1):
        cb = ClutterBackground((80, 120), alpha=0.05, radius=1, register=reg, backend=backend)
        e = None
        for z in frames:
            e = cb.update(z, 0.0, -0.8)
        assert e is not None
        peak[reg] = float(e[20:60, 10:40].max())  # where the mast is by now (col 40 − 29)
        if reg:
            assert cb.corrections > 0
    assert peak[0] > 15.0  # the unregistered background has lost the mast
    assert peak[1] < 3.0  # the registered one still cancels it


def test_registration_keeps_a_moving_target() -> None:
    frames = _mast_sequence(30, 80, 120, 1.0)
    cb = ClutterBackground((80, 120), alpha=0.05, radius=1, register=1)
    e = None
    for k, z in enumerate(frames):
        z = z.copy()
        z[50, 60 + k] += 25.0  # a target moving against the scene (2 px/frame relative to it)
        e = cb.update(z, 0.0, -1.0)
    assert e is not None and e[50, 60 + 29] > 20.0


def test_bad_values() -> None:
    z = np.zeros((16, 16), np.float32)
    with pytest.raises(InvalidValueError, match="clutter_register"):
        align_offset(z, z, 0, 0, radius=9)
    with pytest.raises(InvalidValueError, match="clutter_register"):
        align_offset(z, z, 0, 0, radius=True)
    with pytest.raises(ShapeError, match="background"):
        align_offset(z, np.zeros((16, 15), np.float32), 0, 0)
    with pytest.raises(ShapeError, match="evidence"):
        align_offset(np.zeros(16, np.float32), np.zeros(16, np.float32), 0, 0)
    with pytest.raises(InvalidValueError, match="backend"):
        align_offset(z, z, 0, 0, backend="gpu")
    with pytest.raises(ShapeError, match="background"):
        _core.align_search(z, np.zeros((15, 16), np.float32), 0, 0)
    with pytest.raises(InvalidValueError, match="clutter_register"):
        _core.align_search(z, z, 0, 0, radius=9)
    with pytest.raises(InvalidValueError, match="clutter_register"):
        ClutterBackground((16, 16), register=-1)
    with pytest.raises(InvalidValueError, match="first_row"):
        ClutterBackground((16, 16), register=1, first_row=-3)
    for bad in (-1, 9, 1.5, True):
        with pytest.raises(InvalidValueError, match="clutter_register"):
            DetectorConfig(clutter_register=bad)


def _results(cfg: DetectorConfig, frames) -> list[tuple[float, float, float]]:
    from skysentry.detect import Detector

    det = Detector(frames[0].shape, cfg)
    return [(r.greedy1, r.greedy2, r.isd_log10) for r in (det.step(f) for f in frames)]


def test_detector_registers_only_on_a_ground_band() -> None:
    from skysentry.detect.synthetic import make_sequence

    # a clean sky and a slow target, no ground: the target is the most prominent structure there, so
    # registering would follow it into the background — the detector must not register at all
    frames, _ = make_sequence((96, 128), 40, seed=4)
    on = _results(DetectorConfig(clutter_register=1), list(frames))
    off = _results(DetectorConfig(clutter_register=0), list(frames))
    assert on == off
    # with a ground band in the mask the background is registered (a panning scene with structure)
    scene = _mast_sequence(25, 96, 128, 1.0)
    frames8 = [np.clip(s * 8 + 100, 0, 255).astype(np.uint8) for s in scene]
    mask = np.ones((96, 128), bool)
    mask[56:] = False
    from skysentry.detect import Detector

    det = Detector((96, 128), DetectorConfig(mask=mask, polarity="bright", clutter_register=1))
    for f in frames8:
        det.step(f)
    fe = det._real  # the real-video front end
    assert fe.clutter.register == 1 and fe.clutter.first_row == 56
