"""The automatic sky mask's small-ground and border-object steps (``skysentry.detect.sky``, steps 2 and 5):
a small corner of dark ground is ground, a wire entering a sky-only frame from the border is removed on
the side of the brightness prior, and a cloud edge or the block edges of a compressed sky are not."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from skysentry.detect.sky import estimate_horizon, estimate_sky_mask, sensor_of_source
from skysentry.errors import InputError, InvalidValueError


def _sky(h: int = 256, w: int = 320, seed: int = 0) -> np.ndarray:
    """A smooth sky: a vertical gradient with a little noise."""
    rng = np.random.default_rng(seed)
    return np.linspace(150.0, 170.0, h)[:, None] + np.zeros((1, w)) + 0.8 * rng.standard_normal((h, w))


def _wire(img: np.ndarray, grey: float = 60.0) -> np.ndarray:
    """A dark 2-px barbed wire from the left border (row 200) down to the bottom border (col 120)."""
    out = img.copy()
    cv2.line(out, (0, 200), (120, img.shape[0] - 1), grey, 2)
    for t in np.linspace(0.05, 0.95, 12):  # barbs
        x, y = int(120 * t), int(200 + (img.shape[0] - 1 - 200) * t)
        cv2.circle(out, (x, y), 2, grey, -1)
    return out


def test_a_small_dark_ground_corner_is_ground() -> None:
    """A textured dark mountain in a corner, ≈ 2.5 % of the frame: ground with the default minimum
    fraction (2 %), sky with the former 3 %."""
    rng = np.random.default_rng(1)
    img = _sky()
    rows, cols = np.mgrid[0:256, 0:320]
    corner = rows > 256 - 0.25 * (cols - 200)  # a triangle in the bottom-right corner
    img[corner] = 70.0 + 15.0 * rng.standard_normal(int(corner.sum()))
    frac = float(corner.mean())
    assert 0.02 < frac < 0.025
    hor = estimate_horizon(img, ground="darker")
    assert hor.has_ground and 0.02 <= hor.stats["ground_fraction"] < 0.03
    assert not estimate_horizon(img, ground="darker", min_ground_fraction=0.03).has_ground
    m = estimate_sky_mask(img, ground="darker")
    assert m is not None
    assert not m[corner].any()  # the mountain is not searched
    assert m[:150].all()  # the sky above it is


def test_a_wire_entering_a_sky_only_frame_is_removed() -> None:
    img = _wire(_sky())
    assert not estimate_horizon(img, ground="darker").has_ground  # no horizon: step 3 cannot help
    on_wire = np.zeros(img.shape, dtype=bool)
    cv2.line(on_wire.view(np.uint8), (0, 200), (120, 255), 1, 2)
    m = estimate_sky_mask(img, ground="darker")
    assert m is not None
    assert not m[on_wire].any()  # every wire pixel is out of the search region
    assert m.mean() > 0.9  # and little else
    assert m[:150].all()
    # without a prior a cloud edge cannot be told from an object: no step 5
    assert estimate_sky_mask(img) is None
    # switched off
    assert estimate_sky_mask(img, ground="darker", border_objects=False) is None
    # under the opposite prior a dark object is not one
    assert estimate_sky_mask(img, ground="brighter") is None


def test_a_pole_rising_from_the_border_beside_the_ground_is_removed() -> None:
    """In a frame with ground, a thin dark pole that stands on the image's bottom edge where the
    horizon line has left the frame is not connected to the ground (step 3 keeps it); step 5 removes
    it, judging its polarity against the sky beside it although the sky brightens towards the bottom."""
    rng = np.random.default_rng(3)
    img = np.linspace(120.0, 200.0, 256)[:, None] + np.zeros((1, 320)) + 0.8 * rng.standard_normal((256, 320))
    rows, cols = np.mgrid[0:256, 0:320]
    ground = rows > 200 + 0.3 * cols  # a dark textured wedge at the bottom left; the line leaves at col ≈ 187
    img[ground] = 60.0 + 15.0 * rng.standard_normal(int(ground.sum()))
    # the pole: 40 grey levels darker than the sky beside it, and brighter than the sky at the top of
    # the frame below row ≈ 140 (so a comparison with the whole sky's median would call it bright)
    img[60:, 279:282] -= 40.0
    hor = estimate_horizon(img, ground="darker")
    assert hor.has_ground
    pole = np.zeros(img.shape, dtype=bool)
    pole[64:, 279:282] = True
    kept = estimate_sky_mask(img, ground="darker", border_objects=False)
    assert kept is not None and kept[pole].mean() > 0.9  # steps 1–4 leave the pole in the search region
    m = estimate_sky_mask(img, ground="darker")
    assert m is not None
    assert not m[pole].any()
    assert not m[ground].any()
    assert m[:50].all() and m[100:180, :200].all()  # the sky away from pole and ground is searched


def test_a_bright_cloud_edge_at_the_border_is_sky() -> None:
    """A sharp bright cloud reaching in from the right border is not an object under ``darker``."""
    img = _sky()
    cv2.circle(img, (330, 128), 50, 240.0, -1)
    assert estimate_sky_mask(img, ground="darker") is None


def test_the_step_to_a_bright_bank_is_not_an_object() -> None:
    """The sharp edge between a clear sky and a bright (smooth) cloud bank across the whole frame is a
    thin textured line touching both sides; it reaches no darker than the sky beside it, so it stays."""
    img = _sky()
    img[180:] = 230.0 + 0.8 * np.random.default_rng(4).standard_normal((76, 320))
    assert not estimate_horizon(img, ground="darker").has_ground  # brighter below: not ground
    assert estimate_sky_mask(img, ground="darker") is None
    # the same step with the bank *darker* is ground (steps 1–4), not a border object
    dark = _sky()
    dark[180:] = 90.0 + 15.0 * np.random.default_rng(4).standard_normal((76, 320))
    m = estimate_sky_mask(dark, ground="darker")
    assert m is not None and not m[180:].any() and m[:160].all()


def test_compression_block_edges_are_not_objects() -> None:
    """A flat sky whose 8×8 blocks differ by one grey level (a codec's work): the robust texture test
    passes at every block edge, the contrast test does not."""
    rng = np.random.default_rng(2)
    blocks = rng.integers(0, 2, size=(32, 40)).astype(np.float64)
    img = 150.0 + np.kron(blocks, np.ones((8, 8)))
    img[180:220, 100:110] = 90.0  # something that does have contrast (so the range is not the blocks')
    assert estimate_sky_mask(img, ground="darker") is None


def test_a_large_textured_border_region_is_not_an_object() -> None:
    """Border-connected structure over more than ``border_max_fraction`` of the frame is texture: the
    frame is left unmasked (a smaller cap removes a wire, too)."""
    img = _wire(_sky())
    assert estimate_sky_mask(img, ground="darker", border_max_fraction=0.001) is None
    assert estimate_sky_mask(img, ground="darker", border_min_pixels=10_000) is None


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"border_min_pixels": 0}, "border_min_pixels"),
        ({"border_min_pixels": 2.5}, "border_min_pixels"),
        ({"border_contrast": -0.1}, "border_contrast"),
        ({"border_contrast": float("nan")}, "border_contrast"),
        ({"border_max_fraction": 1.5}, "border_max_fraction"),
        ({"border_max_fraction": True}, "border_max_fraction"),
    ],
)
def test_bad_border_values(kw, match) -> None:
    with pytest.raises(InvalidValueError, match=match):
        estimate_sky_mask(_sky(), ground="darker", **kw)


def test_sensor_of_source(tmp_path) -> None:
    seq = tmp_path / "SEQ"
    (seq / "frames").mkdir(parents=True)
    video = seq / "video.mp4"
    video.write_bytes(b"")
    assert sensor_of_source(video) is None  # no meta.json
    (seq / "meta.json").write_text(json.dumps({"fps": 30, "sensor": "visible"}))
    assert sensor_of_source(video) == "visible"  # beside a video
    assert sensor_of_source(seq / "frames") == "visible"  # beside a frames folder
    (seq / "frames" / "meta.json").write_text(json.dumps({"sensor": "thermal infrared"}))
    assert sensor_of_source(seq / "frames") == "thermal infrared"  # in the folder itself
    (seq / "meta.json").write_text(json.dumps({"fps": 30}))
    assert sensor_of_source(video) is None  # no sensor key
    (seq / "meta.json").write_text("{not json")
    with pytest.raises(InputError, match=r"meta\.json: not a readable JSON file"):
        sensor_of_source(video)
