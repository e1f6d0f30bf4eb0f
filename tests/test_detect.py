"""The streaming detector: rules against independent references, a synthetic target, bad inputs."""

from __future__ import annotations

import json
import math
from functools import partial

import numpy as np
import pytest
from scipy.signal import convolve2d

from skysentry.detect import (
    FULL_PATCH,
    PAPER_PATCH,
    FrameResult,
    make_sequence,
    morphology,
)
from skysentry.detect import Detector as _Detector
from skysentry.detect import DetectorConfig as _DetectorConfig
from skysentry.errors import DtypeError, InvalidValueError, ShapeError

# These tests check seed 000's equations: the paper profile (the real-video profile is tested in
# tests/test_realvideo.py).
Detector = partial(_Detector, profile="paper")
DetectorConfig = partial(_DetectorConfig, profile="paper")

OMEGA = np.array([[-1, -1, -1], [-1, 1, -1], [-1, -1, -1]], dtype=np.float64)


def _frames(n=30, shape=(40, 50), seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(80, 120, shape).astype(np.uint8) for _ in range(n)]


@pytest.mark.parametrize("patch", ["paper", ["paper", "full"]], ids=["single", "bank"])
def test_rules_match_references(patch) -> None:
    det = Detector((40, 50), patch=patch, polarity="both", thresholds={})
    for f in _frames():
        r = det.step(f)
    best1 = best2 = -math.inf
    for i in range(det.n_filters):
        x = det.posterior(i).astype(np.float64)
        # eq. (8)
        if x.max() > best1:
            best1, peak1 = x.max(), np.unravel_index(int(x.argmax()), x.shape)
        # eq. (9): ζ = M(X) * ω with zero padding (ω is symmetric: convolution = correlation)
        z = convolve2d(x, OMEGA, mode="same", boundary="fill", fillvalue=0)
        if z.max() > best2:
            best2, peak2 = z.max(), np.unravel_index(int(z.argmax()), z.shape)
    assert math.isclose(r.greedy1, best1, rel_tol=1e-6)
    assert r.greedy1_peak == tuple(int(v) for v in peak1)
    assert math.isclose(r.greedy2, best2, rel_tol=0, abs_tol=1e-6 * best1)
    assert r.greedy2_peak == tuple(int(v) for v in peak2)
    out = det.out_of_image_probability
    assert math.isclose(r.isd, 1 - out, rel_tol=1e-12)
    assert math.isclose(r.isd_log10, -math.log10(out), rel_tol=1e-12)
    assert math.isclose(det.out_of_image_log10, -r.isd_log10, rel_tol=1e-12)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_morphology_output_is_the_last_frames_hat(dtype) -> None:
    frames = [f.astype(dtype) * 3 for f in _frames(3)]
    det = Detector((40, 50), se="disk:2", polarity="both")
    assert not det.morphology_output().any()
    for f in frames:
        det.step(f)
    np.testing.assert_array_equal(
        det.morphology_output(), morphology(frames[-1], se="disk:2", polarity="both")
    )


@pytest.mark.parametrize("polarity", ["dark", "bright"])
def test_target_moving_inside_patch_is_declared_at_its_pixel(polarity) -> None:
    """A one-pixel target moving up/left/right (inside Fig. 3's patch) on a noisy sky."""
    h, w = 40, 48
    rng = np.random.default_rng(7)
    moves = [(0, 1), (-1, 0), (0, -1), (-1, 1), (0, 0), (-1, -1)]
    r, c = 30, 20
    det = Detector((h, w), polarity=polarity, thresholds={"greedy1": 0.5, "greedy2": 0.1, "isd_log10": 2.8})
    declared = {}
    for k in range(60):
        frame = np.clip(150 + rng.normal(0, 2, (h, w)), 0, 255)
        frame[r, c] += -40 if polarity == "dark" else 40
        res = det.step(frame.astype(np.uint8))
        for d in res.declarations:
            declared.setdefault(d.rule, (d.row, d.col, (r, c)))
        dr, dc = moves[k % len(moves)]
        r, c = r + dr, c + dc
    assert set(declared) == {"greedy1", "greedy2", "isd_log10"}
    for rule, (row, col, truth) in declared.items():
        assert (row, col) == truth, rule


def test_synthetic_sequence_is_detected_after_it_appears() -> None:
    frames, truth = make_sequence((120, 160), 200, seed=2)
    det = Detector(frames.shape[1:])
    first = None
    for res in det.run(frames):
        if res.declarations and first is None:
            first = res.declarations[0]
    assert first is not None
    k = first.frame - 1
    assert truth[k]["present"]
    assert abs(first.row - truth[k]["row"]) <= 1.5 and abs(first.col - truth[k]["col"]) <= 1.5


def test_declarations_continue_after_first_and_reset() -> None:
    frame = np.full((20, 20), 100, np.uint8)
    frame[10, 10] = 20
    det = Detector((20, 20), thresholds={"greedy1": 0.2})
    hits = [len(det.step(frame).declarations) for _ in range(30)]
    assert sum(hits) > 1 and hits[-1] == 1
    det.reset()
    assert det.frame_index == 0
    np.testing.assert_allclose(det.posterior(), 1 / 401)
    assert det.step(frame).frame == 1


def test_run_is_lazy_iterator_of_frame_results() -> None:
    det = Detector((40, 50))
    it = det.run(iter(_frames(3)))
    first = next(it)
    assert isinstance(first, FrameResult) and first.frame == 1 and det.frame_index == 1
    assert [r.frame for r in it] == [2, 3]


def test_uint16_and_float32_frames() -> None:
    f8 = _frames(1)[0]
    a = Detector((40, 50), thresholds={}).step(f8)
    b = Detector((40, 50), thresholds={}).step(f8.astype(np.uint16))
    c = Detector((40, 50), thresholds={}).step(f8.astype(np.float32))
    assert a.greedy1 == b.greedy1 == c.greedy1


def test_mask_removes_evidence() -> None:
    frame = np.full((20, 20), 100, np.uint8)
    frame[5, 5] = 20
    mask = np.ones((20, 20), bool)
    mask[3:8, 3:8] = False
    det = Detector((20, 20), mask=mask, thresholds={})
    plain = Detector((20, 20), thresholds={})  # the same sky without the target
    unmasked = Detector((20, 20), thresholds={})
    for _ in range(20):
        det.step(frame)
        plain.step(np.full((20, 20), 100, np.uint8))
        unmasked.step(frame)
    np.testing.assert_array_equal(det.posterior(), plain.posterior())
    assert unmasked.posterior()[5, 5] > 10 * det.posterior()[5, 5]


def test_config_json_round_trip(tmp_path) -> None:
    cfg = DetectorConfig(
        polarity="both",
        se="rect:3x5",
        patch=["paper", {"offsets": [[0, 0], [-1, 0]], "weights": [0.25, 0.75]}],
        p_stay=0.8,
        p_enter=0.2,
        p_exit=0.001,
        scale=0.5,
        thresholds={"isd": 0.9, "greedy2": 0.1},
        mask=np.eye(4, dtype=bool),
    )
    d = json.loads(json.dumps(cfg.to_dict()))
    assert _DetectorConfig.from_dict(d) == cfg
    cfg.save(tmp_path / "c.json")
    assert _DetectorConfig.load(tmp_path / "c.json") == cfg
    with pytest.raises(InvalidValueError, match="unknown field"):
        _DetectorConfig.from_dict({**d, "bogus": 1})


@pytest.mark.parametrize(("name", "offsets"), [("paper", PAPER_PATCH), ("full", FULL_PATCH)])
def test_p_stay_sets_the_named_patch_weights(name, offsets) -> None:
    n = len(offsets)
    stay = offsets.index((0, 0))
    for p_stay in (0.0, 0.5, 0.9, 1.0):
        ((offs, w),) = DetectorConfig(patch=name, p_stay=p_stay).patches()
        assert offs == list(offsets) and math.isclose(sum(w), 1.0)
        assert w[stay] == p_stay
        assert all(math.isclose(x, (1 - p_stay) / (n - 1)) for i, x in enumerate(w) if i != stay)
    ((_, w),) = DetectorConfig(patch=name, p_stay=None).patches()
    assert w == [1 / n] * n
    # an explicit patch keeps its own weights
    explicit = {"offsets": [[0, 0], [-1, 0]], "weights": [0.25, 0.75]}
    assert DetectorConfig(patch=explicit, p_stay=0.9).patches() == [([(0, 0), (-1, 0)], [0.25, 0.75])]


# ---- bad inputs: one test each -------------------------------------------------------------------


def test_bad_frame_not_2d() -> None:
    with pytest.raises(ShapeError, match="2-D"):
        Detector((4, 4), se="rect:3").step(np.zeros((4, 4, 3), np.uint8))


def test_bad_frame_empty() -> None:
    with pytest.raises(ShapeError, match="empty"):
        Detector((4, 4), se="rect:3").step(np.zeros((0, 4), np.uint8))


def test_bad_frame_dtype() -> None:
    with pytest.raises(DtypeError, match="uint8, uint16 or float32"):
        Detector((4, 4), se="rect:3").step(np.zeros((4, 4), np.float64))


def test_bad_frame_not_contiguous() -> None:
    with pytest.raises(DtypeError, match="C-contiguous"):
        Detector((4, 4), se="rect:3").step(np.zeros((4, 8), np.uint8)[:, ::2])


def test_dtype_change_mid_stream() -> None:
    det = Detector((4, 4), se="rect:3")
    det.step(np.zeros((4, 4), np.uint8))
    with pytest.raises(DtypeError, match="changed mid-stream"):
        det.step(np.zeros((4, 4), np.uint16))


def test_shape_change_mid_stream() -> None:
    det = Detector((4, 4), se="rect:3")
    det.step(np.zeros((4, 4), np.uint8))
    with pytest.raises(ShapeError, match="mid-stream"):
        det.step(np.zeros((5, 4), np.uint8))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_pixels_leave_state_unchanged(bad) -> None:
    det = Detector((6, 6), se="rect:3")
    det.step(np.ones((6, 6), np.float32))
    before = det.posterior()
    f = np.ones((6, 6), np.float32)
    f[2, 3] = bad
    with pytest.raises(InvalidValueError, match="NaN or infinite"):
        det.step(f)
    assert det.frame_index == 1
    np.testing.assert_array_equal(det.posterior(), before)


def test_frame_smaller_than_structuring_element() -> None:
    with pytest.raises(ShapeError, match="smaller than the structuring element"):
        Detector((3, 30), se="rect:5")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"p_enter": 1.01}, "p_enter"),
        ({"p_exit": -0.5}, "p_exit"),
        ({"patch": {"offsets": [[0, 0], [0, 1]], "weights": [0.3, 0.3]}}, "sum to 1"),
        ({"polarity": "grey"}, "polarity"),
        ({"se": "hexagon:3"}, "se"),
        ({"thresholds": {"greedy3": 0.5}}, "unknown rule"),
        ({"thresholds": {"greedy1": math.nan}}, "finite"),
        ({"scale": math.inf}, "scale"),
        ({"p_stay": 1.2}, "p_stay"),
        ({"p_stay": "high"}, "p_stay"),
        ({"p_stay": True}, "p_stay"),
        ({"bogus": 1}, "unknown detector option"),
    ],
)
def test_bad_options(kwargs, match) -> None:
    with pytest.raises(InvalidValueError, match=match):
        Detector((10, 10), **kwargs)


def test_bad_mask_shape() -> None:
    with pytest.raises(ShapeError, match="mask"):
        Detector((10, 10), mask=np.ones((10, 11), bool))


def test_bad_shape() -> None:
    with pytest.raises(ShapeError, match="shape"):
        Detector((0, 10))
    with pytest.raises(ShapeError, match="exceeds"):
        Detector((1 << 20, 1 << 12))  # 2^32 states: refused before allocating
