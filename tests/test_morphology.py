"""Morphological pre-processing against OpenCV (the independent reference) and bad inputs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysentry.detect import morphology, structuring_element
from skysentry.errors import DtypeError, InvalidValueError, ShapeError

SES = ["rect:1", "rect:3", "rect:5", "rect:3x7", "rect:9x3", "disk:1", "disk:2", "disk:3"]
DTYPES = [np.uint8, np.uint16, np.float32]


def _image(dtype: type, shape: tuple[int, int] = (37, 53), seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if dtype is np.float32:
        return (rng.normal(100, 30, shape)).astype(np.float32)
    top = 255 if dtype is np.uint8 else 65535
    return rng.integers(0, top + 1, shape).astype(dtype)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("se", SES)
def test_hats_equal_opencv(se: str, dtype: type) -> None:
    img = _image(dtype, seed=len(se))
    kernel = structuring_element(se).astype(np.uint8)
    black = cv2.morphologyEx(img, cv2.MORPH_BLACKHAT, kernel)
    top = cv2.morphologyEx(img, cv2.MORPH_TOPHAT, kernel)
    # cv2 returns the input dtype: compare in that domain (exact)
    np.testing.assert_array_equal(morphology(img, se=se, polarity="dark").astype(dtype), black)
    np.testing.assert_array_equal(morphology(img, se=se, polarity="bright").astype(dtype), top)
    np.testing.assert_array_equal(morphology(img, se=se, polarity="both").astype(dtype), np.maximum(black, top))


def test_output_is_float32_grey_levels() -> None:
    img = np.full((20, 20), 200, np.uint8)
    img[10, 10] = 50  # a dark one-pixel target
    out = morphology(img)
    assert out.dtype == np.float32 and out.shape == img.shape
    assert out[10, 10] == 150.0 and out.sum() == 150.0


def test_tall_and_wide_frames_cross_bands() -> None:
    for shape in [(700, 9), (6, 900)]:
        img = _image(np.uint8, shape, seed=3)
        k = structuring_element("rect:5").astype(np.uint8)
        np.testing.assert_array_equal(morphology(img).astype(np.uint8), cv2.morphologyEx(img, cv2.MORPH_BLACKHAT, k))


def test_disk_is_euclidean() -> None:
    for r in range(0, 5):
        m = structuring_element(f"disk:{r}")
        dr, dc = np.mgrid[-r : r + 1, -r : r + 1]
        np.testing.assert_array_equal(m, dr**2 + dc**2 <= r * r)


@pytest.mark.parametrize("se", ["rect", "rect:4", "rect:2x3", "box:3", "disk:-1", "rect:0", "rect:301", ""])
def test_bad_structuring_element(se: str) -> None:
    with pytest.raises(InvalidValueError, match="se"):
        morphology(np.zeros((9, 9), np.uint8), se=se)


def test_bad_polarity() -> None:
    with pytest.raises(InvalidValueError, match="polarity"):
        morphology(np.zeros((9, 9), np.uint8), polarity="grey")


def test_frame_smaller_than_element() -> None:
    with pytest.raises(ShapeError, match="smaller than the structuring element"):
        morphology(np.zeros((4, 40), np.uint8), se="rect:5")


def test_bad_dtype_and_dims() -> None:
    with pytest.raises(DtypeError, match="dtype"):
        morphology(np.zeros((9, 9), np.int32))
    with pytest.raises(ShapeError, match="2-D"):
        morphology(np.zeros((9, 9, 3), np.uint8))
    with pytest.raises(ShapeError, match="empty"):
        morphology(np.zeros((0, 9), np.uint8))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_pixels(bad: float) -> None:
    img = np.zeros((9, 9), np.float32)
    img[4, 4] = bad
    with pytest.raises(InvalidValueError, match="NaN or infinite"):
        morphology(img)
