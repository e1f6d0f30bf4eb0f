"""Sky segmentation on frames with a known horizon (rendered and hand-made)."""

from __future__ import annotations

import numpy as np
import pytest

from skysentry.detect.sky import estimate_horizon, estimate_sky_mask
from skysentry.errors import InvalidValueError, ShapeError
from skysentry.scenes import CameraConfig, CloudConfig, GroundConfig, Renderer, SceneConfig


def rendered(horizon_row: float, *, seed: int = 0, coverage: float = 0.3, tree: float = 8.0, n: int = 3):
    sc = SceneConfig(
        camera=CameraConfig(width=160, height=120, focal_px=200.0),
        clouds=CloudConfig(coverage=coverage, scale_px=60.0),
        ground=GroundConfig(horizon_row=horizon_row, radiance=0.35, texture=0.06, tree_height_px=tree),
        seed=seed,
    )
    r = Renderer(sc)
    frames = [r.frame(k)[0] for k in range(n)]
    truth = np.logical_and.reduce([r.sky_mask(k) for k in range(n)])
    return frames, truth


@pytest.mark.parametrize(("row", "seed"), [(80.0, 0), (95.0, 1), (60.0, 2)])
def test_rendered_horizon_mask(row, seed):
    frames, truth = rendered(row, seed=seed)
    m = estimate_sky_mask(frames, margin=3)
    assert m is not None and m.shape == truth.shape
    # safety: (almost) no ground pixel is searched
    assert (m & ~truth).sum() <= 0.002 * m.size
    # usefulness: most of the sky well above the tree line is kept
    clear = np.zeros_like(truth)
    clear[: int(row) - 8 - 6] = True
    assert m[clear].mean() > 0.9


def test_tilted_horizon_line():
    h, w = 120, 200
    rng = np.random.default_rng(3)
    rows, cols = np.mgrid[0:h, 0:w]
    slope, row0 = 0.15, 70.0
    ground = rows > row0 + slope * (cols - (w - 1) / 2)
    img = np.where(
        ground, 80 + 25 * rng.standard_normal((h, w)), 190 + 2 * rng.standard_normal((h, w)) - 0.2 * rows
    )
    hor = estimate_horizon(img)
    assert hor.has_ground
    assert hor.slope == pytest.approx(slope, abs=0.05)
    # the 7×7 texture feature spreads the ground's texture a few rows up: the line errs on the sky side
    assert row0 - 5.0 <= hor.row0 <= row0 + 1.0
    m = estimate_sky_mask(img, margin=2)
    assert not (m & ground).any()
    assert m[~ground].mean() > 0.85


def test_sky_only_frames_return_none():
    sc = SceneConfig(
        camera=CameraConfig(width=160, height=120), clouds=CloudConfig(coverage=0.45, scale_px=50.0), seed=4
    )
    r = Renderer(sc)
    assert estimate_sky_mask([r.frame(k)[0] for k in range(3)]) is None
    flat = np.full((64, 64), 120.0) + np.random.default_rng(0).standard_normal((64, 64))
    assert estimate_sky_mask(flat) is None


def test_pole_above_horizon_is_masked():
    frames, truth = rendered(90.0, seed=5, coverage=0.0, tree=0.0, n=1)
    img = frames[0].astype(np.float64)
    img[30:90, 100:103] = 40.0  # a thin dark mast standing on the ground
    m = estimate_sky_mask(img, margin=2)
    assert m is not None and not m[30:90, 100:103].any()
    assert m[10:25, 20:80].all()


def test_bad_input():
    with pytest.raises(ShapeError, match="2-D"):
        estimate_sky_mask(np.zeros(10))
    with pytest.raises(ShapeError, match="at least 16"):
        estimate_sky_mask(np.zeros((8, 8)))
    with pytest.raises(InvalidValueError, match="NaN"):
        estimate_sky_mask(np.full((32, 32), np.nan))
    with pytest.raises(InvalidValueError, match="margin"):
        estimate_sky_mask(np.zeros((32, 32)), margin=-1)
    with pytest.raises(ShapeError, match="empty"):
        estimate_sky_mask([])
    with pytest.raises(ShapeError, match="expected"):
        estimate_sky_mask([np.zeros((32, 32)), np.zeros((32, 40)), np.zeros((32, 32))])


def test_sky_mask_for_source_reads_a_sample(tmp_path):
    from skysentry.detect.sky import sky_mask_for_source
    from skysentry.video import write_frames

    frames, truth = rendered(80.0, seed=6, n=4)
    write_frames(tmp_path / "f", frames)
    m = sky_mask_for_source(tmp_path / "f", margin=3, max_frames=2)
    assert m is not None and (m & ~truth).sum() <= 0.002 * m.size
    with pytest.raises(InvalidValueError, match="max_frames"):
        sky_mask_for_source(tmp_path / "f", max_frames=0)


def test_source_with_no_sky_is_a_clear_input_error(tmp_path, monkeypatch):
    """An automatic mask that selects no pixel is reported as an InputError naming the source
    (the detector would otherwise refuse the empty mask with a less helpful message)."""
    import skysentry.detect.sky as sky
    from skysentry.errors import InputError
    from skysentry.video import write_video

    frames = [np.full((40, 60), 120, np.uint8) for _ in range(3)]
    src = tmp_path / "ground.mkv"
    write_video(src, frames, fps=10)
    monkeypatch.setattr(sky, "estimate_sky_mask", lambda *a, **k: np.zeros((40, 60), bool))
    with pytest.raises(InputError, match=r"ground\.mkv: the automatic sky mask found no sky"):
        sky.sky_mask_for_source(src)
