"""The Rust kernels of the real-video front end and the run-time SIMD dispatch against their
references: the numpy/OpenCV versions of the same stages, and the baseline (x86-64) kernels."""

from __future__ import annotations

import numpy as np
import pytest

from skysentry import _core
from skysentry.detect.clutter import ClutterBackground
from skysentry.detect.evidence import (
    bounded_likelihood,
    bounded_likelihood_reference,
    normalised_evidence,
    normalised_evidence_reference,
)
from skysentry.errors import InvalidValueError

SIZES = [(37, 53), (64, 97), (11, 7), (128, 161)]


def _hat(h: int, w: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y = rng.exponential(3.0, (h, w)).astype(np.float32).round()
    y[rng.integers(0, h), rng.integers(0, w)] = 200.0  # a bright point
    return y


@pytest.mark.parametrize(("h", "w"), SIZES)
@pytest.mark.parametrize("box", [3, 9, 47])
def test_normalised_evidence_matches_opencv(h: int, w: int, box: int) -> None:
    y = _hat(h, w, h * w + box)
    got = normalised_evidence(y, box=box, floor_fraction=0.5)
    want = normalised_evidence_reference(y, box=box, floor_fraction=0.5)
    assert got.dtype == np.float32 and got.shape == (h, w)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)


def test_normalised_evidence_floor_and_bad_values() -> None:
    y = np.zeros((20, 30), np.float32)
    y[10, 10] = 5.0
    z = normalised_evidence(y, box=5, floor_fraction=0.0, floor_min=2.0)
    assert z[10, 10] == pytest.approx(5.0 / 2.0)  # the box mean 0.2 is below the floor 2
    for bad in ({"box": 4}, {"box": 1}, {"floor_fraction": -1.0}, {"floor_min": 0.0}):
        with pytest.raises(InvalidValueError):
            normalised_evidence(y, **bad)  # type: ignore[arg-type]


def test_bounded_likelihood_matches_numpy() -> None:
    rng = np.random.default_rng(3)
    e = rng.normal(2.0, 4.0, (71, 43)).astype(np.float32)
    for floor in (0.0, 1.5):
        got = bounded_likelihood(e, kappa=0.5, cap=8.0, floor=floor)
        want = bounded_likelihood_reference(e, kappa=0.5, cap=8.0, floor=floor)
        np.testing.assert_allclose(got, want, rtol=4e-7, atol=0)
        # at most e^{κ·cap} − 1 (to float32 rounding); evidence up to the floor gives b − 1 = 0
        assert got.max() <= np.expm1(4.0) * (1 + 1e-6) and got.min() == 0.0
        assert (got[e <= floor] == 0).all()
    with pytest.raises(InvalidValueError):
        bounded_likelihood(e, kappa=0.0)
    with pytest.raises(InvalidValueError, match="evidence_floor"):
        bounded_likelihood(e, floor=-1.0)


@pytest.mark.parametrize("mode", ["scene", "relative"])
@pytest.mark.parametrize("radius", [0, 1, 2])
def test_clutter_rust_equals_numpy_bit_for_bit(mode: str, radius: int) -> None:
    h, w = 45, 67
    rng = np.random.default_rng(radius + 7)
    rust = ClutterBackground((h, w), alpha=0.1, radius=radius, mode=mode)
    ref = ClutterBackground((h, w), alpha=0.1, radius=radius, mode=mode, backend="numpy")
    motions = [(0.0, 0.0), (1.4, -2.6), (0.3, 0.3), (-3.0, 5.2), (0.0, 0.0), (60.0, 0.0), (0.2, -80.0)]
    for dy, dx in motions * 2:
        z = rng.exponential(1.0, (h, w)).astype(np.float32)
        e1 = rust.update(z, dy, dx)
        e2 = ref.update(z, dy, dx)
        np.testing.assert_array_equal(e1, e2)
        np.testing.assert_array_equal(rust.background, ref.background)
    assert (e1 >= 0).all()


def test_clutter_backend_is_checked() -> None:
    with pytest.raises(InvalidValueError, match="backend"):
        ClutterBackground((8, 8), backend="fortran")


LEVELS = ["baseline", "avx2", "avx512"]


@pytest.fixture
def restore_simd():
    yield
    _core.set_simd_level(None)


def test_simd_level_names(restore_simd: None) -> None:
    assert _core.simd_level() in LEVELS
    _core.set_simd_level("baseline")
    assert _core.simd_level() == "baseline"
    with pytest.raises(InvalidValueError, match="level"):
        _core.set_simd_level("sse9")


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_simd_morphology_and_hmm_equal_the_baseline(dtype: type, restore_simd: None) -> None:
    rng = np.random.default_rng(11)
    h, w = 61, 113
    frames = [(rng.random((h, w)) * 200).astype(dtype) for _ in range(6)]
    patch = ([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)], [1 / 9] * 9)
    results = {}
    for level in LEVELS:
        _core.set_simd_level(level)
        f = _core.HmmFilter(h, w, patches=[patch], p_enter=0.01, p_exit=0.01, scale=0.5)
        hats, stats = [], []
        for fr in frames:
            hat = _core.morphology(fr, se="rect:5", polarity="both")
            hats.append(hat)
            stats.append(f.step(hat))
        results[level] = (np.stack(hats), stats, f.posterior(0))
    base = results["baseline"]
    for level in LEVELS[1:]:
        got = results[level]
        np.testing.assert_array_equal(got[0].view(np.uint32), base[0].view(np.uint32))
        assert got[1] == base[1]
        np.testing.assert_array_equal(got[2].view(np.uint32), base[2].view(np.uint32))


def _pooled_max_cv2(post: np.ndarray, k: int, searched: np.ndarray | None) -> tuple[float, tuple[int, int]]:
    """The lead's ``RealVideoFrontEnd._pooled_max`` (cv2.boxFilter + np.where + argmax)."""
    import cv2

    pooled = cv2.boxFilter(post, -1, (k, k), normalize=False, borderType=cv2.BORDER_CONSTANT)
    if searched is not None:
        pooled = np.where(searched, pooled, -1.0)
    i = int(np.argmax(pooled))
    return float(pooled.flat[i]), divmod(i, post.shape[1])


@pytest.mark.parametrize(("h", "w"), [(37, 53), (128, 161), (9, 6)])
@pytest.mark.parametrize("pool", [0, 1, 3])
def test_pooled_max_matches_opencv(h: int, w: int, pool: int) -> None:
    rng = np.random.default_rng(h + pool)
    post = rng.exponential(1.0, (h, w)).astype(np.float32)
    post /= post.sum() * 1.01
    post[h // 2, w // 3] += 0.2  # a peak
    searched = rng.random((h, w)) > 0.3
    for mask in (None, searched):
        got_v, got_p = _core.pooled_max(post, pool, mask)
        want_v, want_p = _pooled_max_cv2(post, 2 * pool + 1, mask)
        assert got_v == pytest.approx(want_v, rel=1e-5)
        assert got_p == want_p


def _pooled_rules_cv2(post: np.ndarray, k: int, searched: np.ndarray | None):
    """The lead's ``RealVideoFrontEnd._pooled_rules`` (main at 16:28 UTC): cv2.boxFilter, the 3×3 ring
    of windows by cv2.filter2D, masked argmaxes."""
    import cv2

    ring_k = np.zeros((2 * k + 1, 2 * k + 1), np.float32)
    ring_k[::k, ::k] = 1.0
    pooled = cv2.boxFilter(post, -1, (k, k), normalize=False, borderType=cv2.BORDER_CONSTANT)
    ring = cv2.filter2D(pooled, -1, ring_k, borderType=cv2.BORDER_CONSTANT)
    zeta = 2.0 * pooled - ring
    if searched is not None:
        pooled = np.where(searched, pooled, -np.inf)
        zeta = np.where(searched, zeta, -np.inf)
    i1, i2 = int(np.argmax(pooled)), int(np.argmax(zeta))
    w = post.shape[1]
    return (float(pooled.flat[i1]), divmod(i1, w)), (float(zeta.flat[i2]), divmod(i2, w)), zeta


@pytest.mark.parametrize(("h", "w"), [(37, 53), (128, 161), (9, 6)])
@pytest.mark.parametrize("pool", [0, 1, 3])
def test_pooled_rules_match_opencv(h: int, w: int, pool: int) -> None:
    rng = np.random.default_rng(h * 3 + pool)
    post = rng.exponential(1.0, (h, w)).astype(np.float32)
    post /= post.sum() * 1.01
    post[h // 2, w // 3] += 0.2
    searched = rng.random((h, w)) > 0.3
    for mask in (None, searched):
        (g1, p1), (g2, p2) = _core.pooled_rules(post, pool, mask)
        (w1, q1), (w2, q2), zeta = _pooled_rules_cv2(post, 2 * pool + 1, mask)
        assert g1 == pytest.approx(w1, rel=1e-5) and p1 == q1
        # filter2D may use a DFT for the large ring kernel: ζ agrees to float32 rounding of the sums
        assert g2 == pytest.approx(w2, abs=1e-6)
        assert zeta[p2] == pytest.approx(w2, abs=1e-6)  # the peak is a maximum of the reference too
