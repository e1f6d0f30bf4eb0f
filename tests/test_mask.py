"""Sky masks: the maxima of eq. (8) and eq. (9), their peaks and the declarations range over the sky only.

References: the dense (N+1)×(N+1) float64 filter of ``test_hmm`` (the HMM itself is unchanged by a mask:
masked pixels keep their states, only ``b = 1``), ``scipy.signal.convolve2d`` for ζ of eq. (9), then the
maximum over ``mask == True``.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pytest
from scipy.signal import convolve2d

from skysentry.detect import Detector as _Detector
from skysentry.detect import DetectorConfig as _DetectorConfig
from skysentry.detect import HmmFilter
from skysentry.errors import InvalidValueError, ShapeError
from test_hmm import ASYM, _patch, dense_transition

# These tests check seed 000's equations: the paper profile (the real-video profile is tested in
# tests/test_realvideo.py).
Detector = partial(_Detector, profile="paper")
DetectorConfig = partial(_DetectorConfig, profile="paper")

OMEGA = np.array([[-1, -1, -1], [-1, 1, -1], [-1, -1, -1]], dtype=np.float64)
# a strong upward move: the mass of an evidence pixel flows into the (masked) pixel above it
UP = {"offsets": [[0, 0], [-1, 0], [0, 1]], "weights": [0.2, 0.7, 0.1]}


def zeta(x: np.ndarray) -> np.ndarray:
    """eq. (9): ζ = M(X̂) * ω with zero padding (ω is symmetric: convolution = correlation)."""
    return convolve2d(x, OMEGA, mode="same", boundary="fill", fillvalue=0)


def sky_argmax(v: np.ndarray, mask: np.ndarray) -> tuple[float, tuple[int, int]]:
    """First maximum of ``v`` over ``mask == True`` in row-major order."""
    vv = np.where(mask, v, -np.inf)
    i = int(np.argmax(vv))
    return float(vv.flat[i]), (i // v.shape[1], i % v.shape[1])


def assert_peak(v: np.ndarray, mask: np.ndarray, peak: tuple[int, int], tol: float) -> None:
    """``peak`` is the sky reference peak; where the two best sky values are within ``tol`` (float32
    rounding may order them either way) it must be one of them."""
    best, want = sky_argmax(v, mask)
    assert mask[peak], f"peak {peak} is a masked pixel"
    runner_up = np.sort(np.where(mask, v, -np.inf), axis=None)[-2] if mask.sum() > 1 else -np.inf
    if best - runner_up > tol:
        assert peak == want
    else:
        assert v[peak] >= best - tol


def random_mask(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Random mask with one fully masked row and one fully sky row (both row paths of the pass)."""
    mask = rng.random(shape) > 0.35
    mask[1, :] = False
    mask[3, :] = True
    return mask


class DenseBank:
    """The dense float64 reference filters of ``test_hmm``, stepped frame by frame."""

    def __init__(self, shape, patches, p_enter, p_exit, scale, mask) -> None:
        h, w = shape
        self.a = [dense_transition(h, w, *_patch(p), p_enter, p_exit) for p in patches]
        n = h * w
        self.x = [np.full(n + 1, 1.0 / (n + 1)) for _ in patches]
        self.scale, self.mask, self.shape = scale, mask.ravel(), shape

    def step(self, y: np.ndarray) -> list[np.ndarray]:
        b = np.ones(self.x[0].size)
        b[:-1] = self.scale * y.ravel().astype(np.float64) * self.mask + 1.0
        for i, a in enumerate(self.a):
            u = b * (a @ self.x[i])
            self.x[i] = u / u.sum()
        return [x[:-1].reshape(self.shape) for x in self.x]


@pytest.mark.parametrize("shape", [(7, 9), (12, 5)])
@pytest.mark.parametrize("separate_search", [False, True], ids=["search=mask", "search_mask"])
def test_masked_statistics_match_dense_reference(shape, separate_search) -> None:
    rng = np.random.default_rng(shape[0] * 10 + shape[1])
    mask = random_mask(shape, rng)
    # a search region of its own (overlapping the evidence mask only in part): the maxima range
    # over it, the evidence (b) stays the mask's
    search = random_mask(shape, rng) if separate_search else None
    bank = ["paper", "full", ASYM, UP]
    pe, px, s = 0.05, 0.02, 0.8
    hf = HmmFilter(
        shape, patch=bank, p_stay=None, p_enter=pe, p_exit=px, scale=s, mask=mask, search_mask=search
    )
    ref = DenseBank(shape, bank, pe, px, s, mask)
    if search is not None:
        assert (search != mask).any()
        mask = search  # where the maxima below are taken
    masked_wins = [0, 0]
    for k in range(30):
        # every fourth frame without evidence: then the maxima often lie on masked pixels
        y = np.zeros(shape, np.float32) if k % 4 == 3 else (rng.random(shape) * 20).astype(np.float32)
        stats = hf.step(y)
        for (g1, p1, g2, p2, _), x in zip(stats, ref.step(y), strict=True):
            z = zeta(x)
            b1, _ = sky_argmax(x, mask)
            b2, _ = sky_argmax(z, mask)
            masked_wins[0] += x.max() > b1
            masked_wins[1] += z.max() > b2
            assert math.isclose(g1, b1, rel_tol=1e-6)
            assert math.isclose(g2, b2, rel_tol=0, abs_tol=1e-6 * b1)
            assert_peak(x, mask, p1, 1e-6 * b1)
            assert_peak(z, mask, p2, 1e-6 * b1)
    # the comparison is meaningful: without the restriction the peaks were often on masked pixels
    assert masked_wins[0] >= 5 and masked_wins[1] >= 5, masked_wins


def test_detector_masked_rules_match_references() -> None:
    shape = (40, 50)
    rng = np.random.default_rng(3)
    mask = rng.random(shape) > 0.2
    mask[:6, :] = False  # a masked band of whole rows (e.g. the ground), the rest speckled
    # a small scale keeps the posterior diffuse, so the unrestricted maxima fall on masked pixels too
    det = Detector(
        shape, patch=["paper", "full"], polarity="both", scale=0.05, mask=mask, thresholds={"greedy1": 0.0}
    )
    masked_wins = 0
    for _ in range(20):
        r = det.step(rng.integers(80, 120, shape).astype(np.uint8))
        best1 = best2 = -math.inf
        for i in range(det.n_filters):
            x = det.posterior(i).astype(np.float64)
            v1, q1 = sky_argmax(x, mask)
            v2, q2 = sky_argmax(zeta(x), mask)
            masked_wins += (x.max() > v1) + (zeta(x).max() > v2)
            if v1 > best1:
                best1, peak1 = v1, q1
            if v2 > best2:
                best2, peak2 = v2, q2
        assert math.isclose(r.greedy1, best1, rel_tol=1e-6)
        assert r.greedy1_peak == peak1
        assert math.isclose(r.greedy2, best2, rel_tol=0, abs_tol=1e-6 * best1)
        assert r.greedy2_peak == peak2
        # the ISD peak is the MAP sky pixel of the filter with the smallest X̂^{N+1}; declarations use it
        i_isd = int(np.argmin([det._core.log_out(i) for i in range(det.n_filters)]))
        assert r.isd_peak == sky_argmax(det.posterior(i_isd).astype(np.float64), mask)[1]
        (d,) = r.declarations
        assert (d.rule, d.row, d.col) == ("greedy1", *peak1)
    assert masked_wins >= 10, masked_wins


def test_global_maximum_on_masked_pixel_reports_best_sky_pixel() -> None:
    """Greedy 1: evidence below a masked pixel, then a frame without evidence moves the mass up into it."""
    shape = (8, 8)
    mask = np.ones(shape, bool)
    mask[3, 4] = False
    y = np.zeros(shape, np.float32)
    y[4, 4] = 30.0
    hf = HmmFilter(shape, patch=UP, p_enter=0.01, p_exit=0.01, mask=mask)
    plain = HmmFilter(shape, patch=UP, p_enter=0.01, p_exit=0.01, mask=mask)  # same HMM, to show the max
    for _ in range(10):
        hf.step(y)
        plain.step(y)
    ((g1, p1, _, _, _),) = hf.step(np.zeros(shape, np.float32))
    plain.step(np.zeros(shape, np.float32))
    x = plain.posterior().astype(np.float64)
    assert np.unravel_index(int(x.argmax()), shape) == (3, 4)  # the global maximum is masked
    best, want = sky_argmax(x, mask)
    assert want == (4, 4) and p1 == want
    assert math.isclose(g1, best, rel_tol=1e-6) and best < x.max()


def test_greedy2_does_not_peak_on_masked_corners() -> None:
    """Near-uniform posterior (tiny scale): zero padding makes ζ largest at the image corners, as seen on
    real data; with the corners masked the peak and the declaration must be the best sky pixel."""
    shape = (30, 40)
    rng = np.random.default_rng(8)
    mask = np.ones(shape, bool)
    mask[:3, :3] = mask[:3, -3:] = mask[-3:, :3] = mask[-3:, -3:] = False
    frames = [rng.integers(90, 110, shape).astype(np.uint8) for _ in range(20)]
    kw = {"scale": 0.002, "thresholds": {"greedy2": -1.0}}
    det = Detector(shape, mask=mask, **kw)
    free = Detector(shape, **kw)
    for f in frames:
        r = det.step(f)
        rf = free.step(f)
    assert not mask[rf.greedy2_peak]  # without the mask: a corner
    x = det.posterior().astype(np.float64)
    best, want = sky_argmax(zeta(x), mask)
    assert r.greedy2_peak == want
    assert math.isclose(r.greedy2, best, rel_tol=0, abs_tol=1e-6 * x.max())
    (d,) = r.declarations
    assert (d.rule, d.row, d.col) == ("greedy2", *want)


def test_full_mask_changes_nothing() -> None:
    """A mask selecting every pixel is the same as no mask (bit for bit)."""
    shape = (20, 30)
    rng = np.random.default_rng(4)
    a = Detector(shape, patch=["paper", "full"], mask=np.ones(shape, bool), thresholds={})
    b = Detector(shape, patch=["paper", "full"], thresholds={})
    for _ in range(10):
        f = rng.integers(50, 200, shape).astype(np.uint8)
        assert a.step(f) == b.step(f)
    np.testing.assert_array_equal(a.posterior(1), b.posterior(1))


def test_mask_selecting_no_pixel_is_rejected() -> None:
    with pytest.raises(InvalidValueError, match="mask: selects no pixel"):
        Detector((10, 10), mask=np.zeros((10, 10), bool))
    with pytest.raises(InvalidValueError, match="mask: selects no pixel"):
        HmmFilter((4, 5), mask=np.zeros((4, 5), bool))
    with pytest.raises(InvalidValueError, match="mask: selects no pixel"):
        DetectorConfig(mask=np.zeros((3, 3), np.uint8))


def test_native_layer_rejects_empty_mask_too() -> None:
    from skysentry import _core

    with pytest.raises(InvalidValueError, match="mask: selects no pixel"):
        _core.HmmFilter(
            3, 3, patches=[([(0, 0)], [1.0])], p_enter=0.1, p_exit=0.1, mask=np.zeros((3, 3), bool)
        )
    with pytest.raises(InvalidValueError, match="search_mask: selects no pixel"):
        _core.HmmFilter(
            3, 3, patches=[([(0, 0)], [1.0])], p_enter=0.1, p_exit=0.1, search_mask=np.zeros((3, 3), bool)
        )
    with pytest.raises(ShapeError, match="search_mask"):
        _core.Detector(
            8, 8, polarity="dark", se="rect:3", patches=[([(0, 0)], [1.0])], p_enter=0.1, p_exit=0.1,
            search_mask=np.ones((8, 7), bool),
        )  # fmt: skip


def test_bad_search_masks_are_rejected() -> None:
    with pytest.raises(InvalidValueError, match="search_mask: selects no pixel"):
        DetectorConfig(search_mask=np.zeros((3, 3), bool))
    with pytest.raises(ShapeError, match="search_mask: shape"):
        DetectorConfig(mask=np.ones((3, 3), bool), search_mask=np.ones((3, 4), bool))
    with pytest.raises(ShapeError, match="search_mask: shape"):
        Detector((10, 10), search_mask=np.ones((9, 10), bool))


def test_detector_search_mask_restricts_peaks_but_keeps_the_evidence() -> None:
    """Evidence everywhere, search only the lower half: the posterior equals the unrestricted
    detector's, the peaks and declarations are the best lower-half pixels."""
    shape = (20, 24)
    rng = np.random.default_rng(9)
    search = np.zeros(shape, bool)
    search[10:, :] = True
    kw = dict(polarity="dark", p_stay=0.5, thresholds={"greedy1": 0.0, "greedy2": -1.0})
    det = Detector(shape, search_mask=search, **kw)
    plain = Detector(shape, **kw)
    frames = [rng.integers(90, 110, shape).astype(np.uint8) for _ in range(15)]
    for f in frames:
        f[4, 6] = 40  # the strongest feature, outside the searched region
    for f in frames:
        r, p = det.step(f), plain.step(f)
        x = det.posterior().astype(np.float64)
        np.testing.assert_array_equal(det.posterior(), plain.posterior())
        v1, q1 = sky_argmax(x, search)
        v2, q2 = sky_argmax(zeta(x), search)
        assert math.isclose(r.greedy1, v1, rel_tol=1e-6) and r.greedy1_peak == q1
        assert math.isclose(r.greedy2, v2, rel_tol=0, abs_tol=1e-6 * v1) and r.greedy2_peak == q2
        assert {(d.row, d.col) for d in r.declarations if d.rule != "isd"} <= {q1, q2}
    assert p.greedy1_peak == (4, 6) and r.greedy1 < p.greedy1  # the restriction mattered
    cfg = det.config
    assert _DetectorConfig.from_dict(cfg.to_dict()) == cfg and cfg.search_mask is not None


def test_cli_rejects_mask_image_selecting_no_pixel(tmp_path, capsys) -> None:
    import cv2

    from skysentry.cli import main

    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(0)
    for k in range(3):
        cv2.imwrite(str(frames / f"{k:03d}.png"), rng.integers(80, 120, (24, 32)).astype(np.uint8))
    cv2.imwrite(str(tmp_path / "mask.png"), np.zeros((24, 32), np.uint8))
    stats = tmp_path / "out" / "stats.csv"
    rc = main(
        ["detect", str(frames), "--mask", str(tmp_path / "mask.png"), "--stats", str(stats), "--no-progress"]
    )
    assert rc == 2
    assert "skysentry: error: mask: selects no pixel" in capsys.readouterr().err
    assert not stats.exists()
