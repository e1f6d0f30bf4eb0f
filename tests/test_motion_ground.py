"""Camera motion measured on the ground band of the search mask (``DetectorConfig(motion="ground")``):
the band found from a mask, the estimate following the ground where the sky drifts, and bad values."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysentry.detect import Detector, DetectorConfig
from skysentry.detect.motion import PhaseCorrelationMotion, ground_band
from skysentry.errors import InvalidValueError, ShapeError


def _texture(h: int, w: int, seed: int, blur: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), blur) * 255


def _mask(h: int, w: int, ground_from: int) -> np.ndarray:
    m = np.zeros((h, w), bool)
    m[2 : h - 2, 2 : w - 2] = True  # the evaluation's 2-px evidence border
    m[ground_from:] = False
    return m


def test_ground_band_of_a_mask() -> None:
    assert ground_band(_mask(256, 320, 160)) == 160
    # a horizon line tilted over the frame: the band starts where most of a row is ground
    m = _mask(256, 320, 256)
    rows, cols = np.mgrid[0:256, 0:320]
    m[rows > 150 + 0.2 * cols] = False  # the line at row 150 (left) … 214 (right)
    top = ground_band(m)
    assert top is not None and abs(top - (150 + 0.2 * 160)) <= 2  # half the columns at the middle
    # all sky (only the border), ground too thin, no mask: no band
    assert ground_band(_mask(256, 320, 256)) is None
    assert ground_band(_mask(256, 320, 256 - 20)) is None
    assert ground_band(None) is None
    # ground at the top only (an upside-down mask) is not a band at the bottom
    m = _mask(256, 320, 256)
    m[:100] = False
    assert ground_band(m) is None
    with pytest.raises(ShapeError):
        ground_band(np.ones((4, 4, 2), bool))


def _two_band_frames(n: int, ground: tuple[int, int], sky: tuple[int, int], h: int = 256, w: int = 320):
    """Frames whose rows below ``h // 2`` show a ground texture moving ``ground`` px/frame and whose rows
    above show a cloud texture (more contrast, so it dominates a whole-frame correlation) moving ``sky``."""
    big_g = _texture(h + 200, w + 200, 1, 2.0)
    big_s = _texture(h + 200, w + 200, 2, 3.0) * 3.0
    frames = []
    for k in range(n):
        gy, gx = 100 - ground[0] * k, 100 - ground[1] * k
        sy, sx = 100 - sky[0] * k, 100 - sky[1] * k
        f = np.empty((h, w), np.float32)
        f[: h // 2] = big_s[sy : sy + h // 2, sx : sx + w]
        f[h // 2 :] = big_g[gy + h // 2 : gy + h, gx : gx + w]
        frames.append(f)
    return frames


def test_ground_band_motion_follows_the_ground_where_the_whole_frame_follows_the_clouds() -> None:
    frames = _two_band_frames(4, ground=(1, -2), sky=(0, 4))
    whole, band = PhaseCorrelationMotion(), PhaseCorrelationMotion(first_row=128)
    for f in frames:
        wy, wx, _ = whole.update(f)
        by, bx, ok = band.update(f)
    assert ok and abs(by - 1.0) < 0.15 and abs(bx + 2.0) < 0.15, (by, bx)
    assert abs(wx + 2.0) > 1.0, (wy, wx)  # the whole frame does not measure the ground's motion


def test_detector_measures_the_ground_band_of_its_mask() -> None:
    frames = _two_band_frames(3, ground=(1, -2), sky=(0, 4))
    mask = _mask(256, 320, 128)
    motions = {}
    for mode in ("ground", "phase"):
        det = Detector((256, 320), DetectorConfig(motion=mode, mask=mask, polarity="bright"))
        for f in frames:
            r = det.step(f)
        motions[mode] = r.motion
    gy, gx = motions["ground"]
    assert abs(gy - 1.0) < 0.15 and abs(gx + 2.0) < 0.15, motions
    assert abs(motions["phase"][1] + 2.0) > 1.0, motions
    # without a ground band in the mask "ground" is the whole-frame estimate
    det_g = Detector((256, 320), DetectorConfig(motion="ground", mask=_mask(256, 320, 256)))
    det_p = Detector((256, 320), DetectorConfig(motion="phase", mask=_mask(256, 320, 256)))
    for f in frames:
        rg, rp = det_g.step(f), det_p.step(f)
    assert rg.motion == rp.motion


@pytest.mark.parametrize("bad", [-1, 1.5, True, "10"])
def test_bad_first_row(bad: object) -> None:
    with pytest.raises(InvalidValueError, match="first_row"):
        PhaseCorrelationMotion(first_row=bad)  # type: ignore[arg-type]


def test_bad_motion_name() -> None:
    with pytest.raises(InvalidValueError, match="motion: unknown value 'sky'.*'ground'"):
        DetectorConfig(motion="sky")
