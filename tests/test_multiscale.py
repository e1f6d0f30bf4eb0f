"""Evidence at coarser scales (``DetectorConfig.scales``, :func:`skysentry.detect.evidence.add_coarse_evidence`):
against an OpenCV reference, its properties, and the extended target it exists for."""

from __future__ import annotations

import numpy as np
import pytest

from skysentry import _core
from skysentry.detect import Detector, DetectorConfig
from skysentry.detect.evidence import add_coarse_evidence, add_coarse_evidence_reference, normalised_evidence
from skysentry.errors import DtypeError, InvalidValueError, ShapeError


def _frame(dtype, shape=(101, 131), seed=0):
    rng = np.random.default_rng(seed)
    f = rng.normal(100.0, 5.0, shape)
    f[40:60, 50:75] += 90.0  # a bright 20×25 px body
    f[80, 20] += 60.0  # and a point
    return np.clip(f, 0, 255).astype(dtype)


def _fine(frame, polarity="bright"):
    return normalised_evidence(_core.morphology(frame, se="rect:5", polarity=polarity), box=47)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
@pytest.mark.parametrize("polarity", ["bright", "dark", "both"])
@pytest.mark.parametrize("scales", [(1, 2), (1, 2, 4), (1, 3)])
def test_equals_the_opencv_reference(dtype, polarity, scales) -> None:
    f = _frame(dtype, seed=len(scales))
    z = _fine(f, polarity)
    ref = add_coarse_evidence_reference(z, f, scales=scales, se="rect:5", polarity=polarity)
    out = add_coarse_evidence(z.copy(), f, scales=scales, se="rect:5", polarity=polarity)
    np.testing.assert_allclose(out, ref, rtol=1e-5, atol=1e-6)


def test_raises_only_and_scale_one_is_the_identity() -> None:
    f = _frame(np.uint8)
    z = _fine(f)
    same = add_coarse_evidence(z.copy(), f, scales=(1,), se="rect:5", polarity="bright")
    np.testing.assert_array_equal(same, z)
    up = add_coarse_evidence(z.copy(), f, scales=(1, 2, 4), se="rect:5", polarity="bright")
    assert np.all(up >= z)
    # the point target keeps its fine-scale evidence
    assert up[80, 20] == z[80, 20]


def test_a_body_wider_than_the_element_gets_evidence_inside() -> None:
    """A 20×25 px body: the 5×5 hat of the frame is 0 on its plateau; at factor 4 (5×6 px) the hat
    sees it whole, so its centre gets evidence well above the noise level."""
    f = _frame(np.uint8)
    z = _fine(f)
    assert z[50, 62] < 0.5
    up = add_coarse_evidence(z.copy(), f, scales=(1, 2, 4), se="rect:5", polarity="bright")
    assert up[50, 62] > 3.0
    # every pixel of a coarse block gets the block's value: the plateau is covered, not a point
    assert np.count_nonzero(up[40:60, 50:75] > 3.0) > 0.5 * 20 * 25


@pytest.mark.parametrize("fn", [add_coarse_evidence, add_coarse_evidence_reference])
@pytest.mark.parametrize("shape, scales", [((6, 40), (1, 8)), ((17, 17), (1, 4)), ((40, 31), (1, 2, 8))])
def test_a_factor_that_shrinks_the_frame_below_the_element_is_an_error(fn, shape, scales) -> None:
    f = np.zeros(shape, np.uint8)
    with pytest.raises(
        InvalidValueError, match="scales: factor .* smaller than the structuring element rect:5"
    ):
        fn(np.zeros(shape, np.float32), f, scales=scales, se="rect:5", polarity="dark")
    # one step less is fine
    fn(
        np.zeros((20, 40), np.float32),
        np.zeros((20, 40), np.uint8),
        scales=(1, 4),
        se="rect:5",
        polarity="dark",
    )


@pytest.mark.parametrize("se", ["rect:x", "disk:-1", 5, None])
def test_a_bad_structuring_element_is_an_error_every_time(se) -> None:
    """The element's size is validated once per spelling (a cache): a bad one is still an error
    naming ``se`` on every call, and a good one used before and after gives the same evidence."""
    f = np.random.default_rng(3).integers(0, 255, (40, 48), dtype=np.uint8)
    z = _fine(f, "dark")
    before = add_coarse_evidence(z.copy(), f, scales=(1, 4), se="rect:5", polarity="dark")
    for _ in range(2):
        with pytest.raises(InvalidValueError, match="se"):
            add_coarse_evidence(z.copy(), f, scales=(1, 4), se=se, polarity="dark")
    after = add_coarse_evidence(z.copy(), f, scales=(1, 4), se="rect:5", polarity="dark")
    np.testing.assert_array_equal(before, after)


@pytest.mark.parametrize("fn", [add_coarse_evidence, add_coarse_evidence_reference])
def test_mismatched_or_malformed_inputs_are_errors(fn) -> None:
    f = _frame(np.uint8)
    z = _fine(f)
    kw = dict(scales=(1, 2), se="rect:5", polarity="bright")
    with pytest.raises(ShapeError, match="frame"):
        fn(z, f[:-1], **kw)
    with pytest.raises(ShapeError, match="frame"):
        fn(z, np.stack([f, f], -1), **kw)
    with pytest.raises(DtypeError, match="z"):
        fn(z.astype(np.float64), f, **kw)


@pytest.mark.parametrize("bad", [(2, 4), (1, 1), (1, 4, 2), (1, 32), (1, 2.0), "12", 3, (), (1, True)])
def test_config_rejects_bad_scales(bad) -> None:
    with pytest.raises(InvalidValueError, match="scales"):
        DetectorConfig(scales=bad)


def test_config_round_trip() -> None:
    cfg = DetectorConfig(scales=[1, 2, 4])
    assert cfg.scales == (1, 2, 4)
    assert DetectorConfig.from_dict(cfg.to_dict()).scales == (1, 2, 4)


def _moving_body(n=40, h=96, w=128, seed=3):
    """A bright 18×18 px body crossing a noisy sky at 1 px/frame, and a static point of clutter."""
    rng = np.random.default_rng(seed)
    frames, centres = [], []
    for k in range(n):
        f = rng.normal(80.0, 3.0, (h, w))
        r, c = 40, 20 + k
        f[r - 9 : r + 9, c - 9 : c + 9] += 60.0
        frames.append(np.clip(f, 0, 255).astype(np.uint8))
        centres.append((r, c))
    return frames, centres


def test_the_detector_finds_an_extended_body_only_with_coarse_scales() -> None:
    frames, centres = _moving_body()
    on = {}
    for scales in ((1,), (1, 2, 4)):
        cfg = DetectorConfig(polarity="bright", scales=scales, confirm=(1, 1), noise_gate=None)
        det = Detector(frames[0].shape, cfg)
        hits = 0
        for k, f in enumerate(frames):
            r = det.step(f)
            (pr, pc), (tr, tc) = r.greedy1_peak, centres[k]
            if k >= 10 and abs(pr - tr) <= 9 and abs(pc - tc) <= 9:
                hits += 1
        on[scales] = hits
    assert on[(1, 2, 4)] >= 25, on  # on the body in most of the last 30 frames
    assert on[(1,)] < on[(1, 2, 4)], on


def test_without_the_clutter_model_the_body_builds_a_track() -> None:
    """The clutter background (20 frames of memory) learns a body that moves less than its own size
    in that time, so the statistic stays low with it; without it the coarse evidence builds a track
    that the fine evidence alone never does (docs/evaluation.md, "Extended targets")."""
    frames, _ = _moving_body()
    stat = {}
    for scales in ((1,), (1, 2, 4)):
        det = Detector(
            frames[0].shape,
            DetectorConfig(polarity="bright", scales=scales, confirm=(1, 1), clutter_alpha=None, noise_gate=None),
        )
        for f in frames:
            r = det.step(f)
        stat[scales] = r.raw["greedy1"]
    assert stat[(1, 2, 4)] > 0.2 > 0.01 > stat[(1,)], stat


def test_fast_path_equals_the_reference_path_with_scales() -> None:
    from skysentry.detect.realvideo import RealVideoFrontEnd

    frames, _ = _moving_body(n=12)
    cfg = DetectorConfig(polarity="bright", scales=(1, 2, 4))
    a = RealVideoFrontEnd(frames[0].shape, cfg)
    b = RealVideoFrontEnd(frames[0].shape, cfg, reference=True)
    for f in frames:
        assert a.step(f)["raw"] == b.step(f)["raw"]
