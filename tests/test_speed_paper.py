"""The paper profile's speed work (session 5, part 2) keeps its results bit for bit.

* the morphology band now runs the dispatched AVX-512/AVX2 code (it kept the SSE2 baseline before):
  every level must give the baseline's morphology, statistics, declarations and posterior;
* the row maxima of eqs. (8)–(9) use four independent accumulators: Greedy 1 and its peak must be
  numpy's first maximum of the posterior, including rows where the maximum is tied;
* ``Detector.step`` builds its result without the context manager: the threading contract holds.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from skysentry import _core
from skysentry.detect import Detector
from skysentry.detect.synthetic import make_sequence
from skysentry.errors import StateError

LEVELS = ["baseline", "avx2", "avx512"]


@pytest.fixture
def restore_simd():
    yield
    _core.set_simd_level(None)


def _run(shape: tuple[int, int], frames: list[np.ndarray], **kw: object) -> tuple[list, list[np.ndarray]]:
    det = Detector(shape, profile="paper", thresholds={"greedy1": 0.2, "greedy2": 0.05}, **kw)
    res = [det.step(f) for f in frames]
    post = [det.posterior(i) for i in range(det.n_filters)]
    return res, post


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
@pytest.mark.parametrize("patch", ["paper", "full"])
def test_paper_detector_equals_the_baseline_at_every_simd_level(
    dtype: type, patch: str, restore_simd: None
) -> None:
    h, w = 67, 149  # widths that leave remainders after the 64-wide and 8-wide chunks
    seq, _truth = make_sequence((h, w), 12, seed=5)
    frames = [np.ascontiguousarray(f).astype(dtype) for f in seq]
    rng = np.random.default_rng(3)
    search = rng.random((h, w)) > 0.3
    results = {}
    for level in LEVELS:
        _core.set_simd_level(level)
        results[level] = (
            _run((h, w), frames, patch=patch),
            _run((h, w), frames, patch=patch, search_mask=search),
        )
    base = results["baseline"]
    assert any(r.declarations for r in base[0][0])  # the target is declared: the rules really ran
    for level in LEVELS[1:]:
        for (res, post), (bres, bpost) in zip(results[level], base, strict=True):
            assert res == bres
            for p, bp in zip(post, bpost, strict=True):
                np.testing.assert_array_equal(p.view(np.uint32), bp.view(np.uint32))


def test_greedy1_is_numpys_first_maximum_with_ties() -> None:
    # a flat frame: the posterior has long runs of equal values, so the maxima are tied in every
    # row and the first one (row-major) must win, as numpy's argmax picks it
    h, w = 40, 203
    det = Detector((h, w), profile="paper")
    flat = np.full((h, w), 100, np.uint8)
    flat[17, 150] = 40  # one dark pixel: a unique maximum after a few frames
    for k in range(6):
        frame = flat if k >= 3 else np.full((h, w), 100, np.uint8)
        r = det.step(frame)
        post = det.posterior(0)
        i = int(np.argmax(post))
        assert r.greedy1_peak == divmod(i, w), k
        assert r.greedy1 == pytest.approx(float(post.flat[i]), rel=1e-6)
    assert r.greedy1_peak == (17, 150)


def test_step_still_refuses_a_concurrent_call() -> None:
    det = Detector((32, 32), profile="paper")
    frame = np.zeros((32, 32), np.uint8)
    det.step(frame)
    held = threading.Event()
    release = threading.Event()

    def hold() -> None:
        with det._exclusive("posterior"):
            held.set()
            release.wait(5)

    t = threading.Thread(target=hold)
    t.start()
    try:
        assert held.wait(5)
        with pytest.raises(StateError, match="step: another thread"):
            det.step(frame)
    finally:
        release.set()
        t.join()
    assert det.step(frame).frame == 2  # the lock was released after the refused call's peer
