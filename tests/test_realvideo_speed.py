"""The fast path of the real-video front end (session 5, docs/performance.md "Session 5 — real front
end speed") against the stage-by-stage reference it replaces: the same numbers bit for bit, on
random frames and on a synthetic panning sequence, for every option that changes the path (sky
mask, search mask, the two-hypothesis bank, clutter off, the relative clutter mode); the new
kernels against numpy; bad input to the new bindings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skysentry import _core
from skysentry.detect.bench import _pan_frames
from skysentry.detect.clutter import ClutterBackground
from skysentry.detect.config import DetectorConfig
from skysentry.detect.evidence import bounded_likelihood
from skysentry.detect.motion import PhaseCorrelationMotion
from skysentry.detect.realvideo import RealVideoFrontEnd
from skysentry.errors import DtypeError, InvalidValueError, ShapeError


def _masks(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """A sky mask with a ground band at the bottom (so motion='ground' correlates that band) and
    a search mask a few pixels inside it."""
    mask = np.ones((h, w), bool)
    mask[int(0.75 * h) :] = False
    mask[:, :5] = False
    search = mask.copy()
    search[: 3 * h // 4 - 4] &= True
    search[int(0.75 * h) - 4 :] = False
    search[:, :9] = False
    return mask, search


def _configs(h: int, w: int) -> dict[str, DetectorConfig]:
    mask, search = _masks(h, w)
    return {
        "default": DetectorConfig(),
        "mask": DetectorConfig(mask=mask, search_mask=search),
        "bank_both": DetectorConfig(bank="both", mask=mask),
        "clutter_off": DetectorConfig(clutter_alpha=None, mask=mask),
        "relative": DetectorConfig(clutter_mode="relative", mask=mask, search_mask=search),
        "motion_off": DetectorConfig(motion="off"),
    }


def _target_sequence(h: int, w: int, n: int, seed: int) -> list[np.ndarray]:
    """The panning textured scene of the benchmark with a small dark target crossing it."""
    frames = _pan_frames(h, w, n=n, seed=seed)
    out = []
    for k, f in enumerate(frames):
        g = f.copy()
        r, c = h // 3 + k // 2, w // 4 + k
        g[r : r + 3, c : c + 3] = 20
        out.append(g)
    return out


def _run_both(cfg: DetectorConfig, frames: list[np.ndarray], motions=None) -> int:
    h, w = frames[0].shape
    fast = RealVideoFrontEnd((h, w), cfg)
    ref = RealVideoFrontEnd((h, w), cfg, reference=True)
    moved = 0
    for k, f in enumerate(frames):
        m = None if motions is None else motions[k]
        a = fast.step(f, m)
        b = ref.step(f, m)
        assert a == b, f"frame {k}: {a} != {b}"
        np.testing.assert_array_equal(fast.evidence, ref.evidence)
        np.testing.assert_array_equal(fast.hat, ref.hat)
        for i in range(fast.n_filters):
            np.testing.assert_array_equal(fast.posterior(i), ref.posterior(i))
        assert fast.log_out_min() == ref.log_out_min()
        moved += a["motion"] != (0.0, 0.0)
    if fast.clutter is not None:
        assert fast.clutter.corrections == ref.clutter.corrections
    return moved


@pytest.mark.parametrize("name", ["default", "mask", "bank_both", "clutter_off", "relative", "motion_off"])
def test_fast_front_end_equals_reference_on_a_panning_sequence(name: str) -> None:
    h, w = 144, 176
    frames = _target_sequence(h, w, 16, seed=3)
    cfg = _configs(h, w)[name]
    moved = _run_both(cfg, frames)
    if name != "motion_off":
        assert moved >= 12  # the motion estimate is accepted: the shifts and moved clutter run
    if name in ("mask", "bank_both", "relative"):
        # the mask has a ground band: the clutter background is registered on it (and corrected)
        fe = RealVideoFrontEnd((h, w), cfg)
        for f in frames:
            fe.step(f)
        assert fe.clutter is not None and fe.clutter.register == 1 and fe.clutter.corrections > 0


@pytest.mark.parametrize("name", ["mask", "clutter_off", "relative"])
def test_fast_front_end_equals_reference_with_a_mast_on_the_ground(name: str) -> None:
    """A dark mast from the ground band up into the sky, a lamp head on it: the pole stage's zone is
    not empty, and the fast path (e and y zeroed after the fused pass, the single-frame peak searched
    again where it fell in the zone) equals the reference bit for bit."""
    h, w = 144, 176
    frames = []
    for f in _target_sequence(h, w, 12, seed=5):
        g = f.copy()
        g[40 : int(0.85 * h), 120] = 10  # the mast, its foot in the ground band (rows ≥ 108)
        g[37:41, 118:123] = 5  # its lamp head
        frames.append(g)
    cfg = _configs(h, w)[name]
    _run_both(cfg, frames)
    fe = RealVideoFrontEnd((h, w), cfg)
    active = 0
    for f in frames:
        fe.step(f)
        zone = fe.poles.last_zone
        if zone is not None:
            active += 1
            assert zone[37:41, 118:123].all()  # the lamp head is in the zone …
            assert fe.evidence[37:41, 118:123].max() == 0.0  # … and has no evidence
            assert not zone[:30, :].any()  # nothing above the mast's top
    assert active >= 10
    off = RealVideoFrontEnd((h, w), dataclasses.replace(cfg, pole_length=None))
    assert off.poles is None


@pytest.mark.parametrize("name", ["default", "mask", "relative"])
def test_fast_front_end_equals_reference_on_random_frames(name: str) -> None:
    h, w = 97, 131  # odd sizes: partial SIMD lanes and row bands
    rng = np.random.default_rng(11)
    frames = [rng.integers(0, 256, (h, w), dtype=np.uint8) for _ in range(10)]
    _run_both(_configs(h, w)[name], frames)


def test_fast_front_end_equals_reference_with_external_motion() -> None:
    h, w = 96, 128
    frames = _target_sequence(h, w, 8, seed=5)
    motions = [
        (0.0, 0.0),
        (1.5, -2.25),
        (0.4, 0.7),
        (-3.0, 0.0),
        (0.0, 0.0),
        (2.6, 1.1),
        (0.5, 0.5),
        (9.0, -9.0),
    ]
    _run_both(DetectorConfig(), frames, motions)


@pytest.mark.parametrize("dtype", [np.float32, np.uint16])
def test_fast_front_end_equals_reference_on_float_and_16_bit_frames(dtype: type) -> None:
    h, w = 80, 112
    seq = _target_sequence(h, w, 8, seed=9)
    if dtype is np.float32:
        frames = [f.astype(np.float32) / 255.0 for f in seq]
    else:
        frames = [f.astype(np.uint16) * 257 for f in seq]  # a 16-bit sensor: the Rust reduction
    _run_both(DetectorConfig(), frames)


def test_reused_spectrum_gives_the_same_motion_bit_for_bit() -> None:
    frames = _pan_frames(128, 160, n=8, seed=2)
    a = PhaseCorrelationMotion(first_row=40)
    b = PhaseCorrelationMotion(first_row=40, reuse_spectrum=False)
    flat = np.full((128, 160), 100, np.uint8)  # a rejected frame in the middle: the cache is dropped
    seq = frames[:4] + [flat] + frames[4:]
    for f in seq:
        assert a.update(f) == b.update(f)
    assert a.failures == b.failures == 2  # the featureless frame and the one after it


@pytest.mark.parametrize("mode", ["scene", "relative"])
@pytest.mark.parametrize("use_mask", [False, True])
def test_clutter_evidence_equals_the_separate_kernels(mode: str, use_mask: bool) -> None:
    h, w = 53, 79
    rng = np.random.default_rng(4)
    mask, search = _masks(h, w)
    m = mask if use_mask else None
    s = search if use_mask else None
    a = ClutterBackground((h, w), alpha=0.1, radius=1, mode=mode)
    b = ClutterBackground((h, w), alpha=0.1, radius=1, mode=mode)
    lik = dict(kappa=0.5, cap=16.0, floor=1.0)
    for dy, dx in [(0.0, 0.0), (1.4, -2.6), (0.3, 0.3), (-3.0, 5.2), (60.0, 0.0)]:
        z = rng.exponential(1.5, (h, w)).astype(np.float32)
        e1, y1, (v1, p1) = a.update_evidence(z, dy, dx, mask=m, search_mask=s, **lik)
        e2 = b.update(z, dy, dx)
        if m is not None:
            e2 = e2 * m.astype(np.float32)
        y2 = bounded_likelihood(e2, **lik)
        em = e2 if s is None else np.where(s, e2, -np.inf)
        i = int(np.argmax(em))
        np.testing.assert_array_equal(e1, e2)
        np.testing.assert_array_equal(y1, y2)
        np.testing.assert_array_equal(a.background, b.background)
        assert (v1, p1) == (float(em.flat[i]), divmod(i, w))
    assert (e1[~mask] == 0).all() if use_mask else True


@pytest.mark.parametrize(("h", "w"), [(1, 1), (7, 5), (64, 97), (200, 33)])
def test_argmax_masked_equals_numpy_first_maximum(h: int, w: int) -> None:
    rng = np.random.default_rng(h * w)
    x = rng.integers(0, 5, (h, w)).astype(np.float32)  # many ties: the first maximum must win
    v, p = _core.argmax_masked(x)
    i = int(np.argmax(x))
    assert (v, p) == (float(x.flat[i]), divmod(i, w))
    m = rng.random((h, w)) < 0.3
    m.flat[rng.integers(0, h * w)] = True
    v, p = _core.argmax_masked(x, m)
    xm = np.where(m, x, -np.inf)
    i = int(np.argmax(xm))
    assert (v, p) == (float(xm.flat[i]), divmod(i, w))


def test_new_bindings_reject_bad_input() -> None:
    z = np.ones((8, 9), np.float32)
    kw = dict(alpha=0.1, gain=1.0, radius=1, kappa=0.5, cap=16.0, floor=0.0)
    with pytest.raises(ShapeError, match="background"):
        _core.clutter_evidence(z, np.ones((8, 8), np.float32), None, 0, 0, **kw)
    with pytest.raises(ShapeError, match="mask"):
        _core.clutter_evidence(z, z, None, 0, 0, mask=np.ones((9, 8), bool), **kw)
    with pytest.raises(InvalidValueError, match="search_mask"):
        _core.clutter_evidence(z, z, None, 0, 0, search_mask=np.zeros((8, 9), bool), **kw)
    with pytest.raises(InvalidValueError, match="kappa"):
        _core.clutter_evidence(z, z, None, 0, 0, **{**kw, "kappa": float("nan")})
    with pytest.raises(InvalidValueError, match="cap"):
        _core.clutter_evidence(z, z, None, 0, 0, **{**kw, "cap": 1000.0})
    with pytest.raises(InvalidValueError, match="clutter_alpha"):
        _core.clutter_evidence(z, z, None, 0, 0, **{**kw, "alpha": 0.0})
    with pytest.raises(DtypeError, match="C-contiguous"):
        _core.clutter_evidence(np.ones((9, 8), np.float32).T, z, None, 0, 0, **kw)
    with pytest.raises(TypeError):
        _core.clutter_evidence(z.astype(np.float64), z, None, 0, 0, **kw)
    with pytest.raises(ShapeError, match="search_mask"):
        _core.argmax_masked(z, np.ones((8, 8), bool))
    with pytest.raises(InvalidValueError, match="search_mask"):
        _core.argmax_masked(z, np.zeros((8, 9), bool))
    with pytest.raises(ShapeError):
        _core.argmax_masked(np.ones((0, 4), np.float32))
    with pytest.raises(DtypeError, match="C-contiguous"):
        _core.argmax_masked(np.ones((9, 8), np.float32).T)


def test_posterior_shift_is_deterministic_across_threads() -> None:
    """The mass a shift sends out of the image is summed in row order: two banks shifted alike end
    with the same out-of-image probability, bit for bit (a parallel sum in the order the work was
    split would not)."""
    h, w = 300, 257
    rng = np.random.default_rng(8)
    kw = dict(
        patches=[([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], [1 / 9] * 9)], p_enter=0.01, p_exit=0.01
    )
    banks = [_core.HmmFilter(h, w, **kw) for _ in range(2)]
    for _ in range(6):
        y = np.expm1(np.clip(rng.random((h, w), dtype=np.float32) * 3 - 2, 0, None)).astype(np.float32)
        outs = []
        for f in banks:
            f.shift(-1.3, 7.6)
            f.step(y)
            outs.append(f.log_out(0))
        assert outs[0] == outs[1]
    np.testing.assert_array_equal(banks[0].posterior(0), banks[1].posterior(0))


def test_output_buffers_give_the_same_arrays_and_reject_bad_buffers() -> None:
    h, w = 33, 47
    rng = np.random.default_rng(21)
    hat = rng.exponential(3.0, (h, w)).astype(np.float32)
    kw = dict(box_size=9, floor_fraction=0.5, floor_min=1.0)
    buf = np.full((h, w), np.nan, np.float32)
    got = _core.normalised_evidence(hat, out=buf, **kw)
    assert got is buf
    np.testing.assert_array_equal(buf, _core.normalised_evidence(hat, **kw))
    z = rng.exponential(1.0, (h, w)).astype(np.float32)
    bg = rng.exponential(1.0, (h, w)).astype(np.float32)
    ckw = dict(alpha=0.1, gain=1.0, radius=1, kappa=0.5, cap=16.0, floor=0.5)
    y_buf, b_buf = np.full((h, w), np.nan, np.float32), np.full((h, w), np.nan, np.float32)
    a = _core.clutter_evidence(z, bg, None, 1, -2, y_out=y_buf, bg_out=b_buf, **ckw)
    b = _core.clutter_evidence(z, bg, None, 1, -2, **ckw)
    assert a[1] is y_buf and a[2] is b_buf
    for u, v in zip(a[:3], b[:3], strict=True):
        np.testing.assert_array_equal(u, v)
    assert a[4] == b[4]
    f = _core.HmmFilter(h, w, patches=[([(0, 0), (0, 1)], [0.5, 0.5])], p_enter=0.01, p_exit=0.01)
    f.step(z)
    p_buf = np.empty((h, w), np.float32)
    assert f.posterior(0, out=p_buf) is p_buf
    np.testing.assert_array_equal(p_buf, f.posterior(0))
    # bad buffers: shape, order, dtype, an input passed as the output, read-only
    with pytest.raises(ShapeError, match="out"):
        _core.normalised_evidence(hat, out=np.empty((h, w + 1), np.float32), **kw)
    with pytest.raises(DtypeError, match="C-contiguous"):
        _core.normalised_evidence(hat, out=np.empty((w, h), np.float32).T, **kw)
    with pytest.raises(TypeError):
        _core.normalised_evidence(hat, out=np.empty((h, w), np.float64), **kw)
    with pytest.raises(InvalidValueError, match="out"):
        _core.normalised_evidence(hat, out=hat, **kw)
    with pytest.raises(InvalidValueError, match="bg_out"):
        _core.clutter_evidence(z, bg, None, 0, 0, bg_out=bg, **ckw)
    ro = np.empty((h, w), np.float32)
    ro.flags.writeable = False
    with pytest.raises(InvalidValueError, match="y_out"):
        _core.clutter_evidence(z, bg, None, 0, 0, y_out=ro, **ckw)
    with pytest.raises(ShapeError, match="out"):
        f.posterior(0, out=np.empty((h - 1, w), np.float32))
    with pytest.raises(InvalidValueError, match="index"):
        f.posterior(3, out=p_buf)
    with pytest.raises(DtypeError, match="C-contiguous"):
        _core.pooled_rules(p_buf, 3, np.asfortranarray(np.ones((h, w), bool)))


def test_returned_evidence_is_not_overwritten_by_later_frames() -> None:
    """The fast path reuses its scratch buffers from frame to frame; what it hands out (the evidence,
    the morphology output) must stay as it was."""
    h, w = 64, 80
    frames = _target_sequence(h, w, 6, seed=1)
    fe = RealVideoFrontEnd((h, w), DetectorConfig())
    kept = []
    for f in frames:
        fe.step(f)
        kept.append((fe.evidence, fe.evidence.copy(), fe.hat, fe.hat.copy()))
    for e, e0, hat, hat0 in kept:
        np.testing.assert_array_equal(e, e0)
        np.testing.assert_array_equal(hat, hat0)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("reduce", [2, 4, 8, 16])
def test_area_reduce_equals_opencv_inter_area_bit_for_bit(dtype: type, reduce: int) -> None:
    import cv2

    rng = np.random.default_rng(reduce)
    for h, w in [(16, 32), (272, 480), (512, 640)]:
        f = rng.integers(0, np.iinfo(dtype).max + 1, (h, w), dtype=dtype)
        want = cv2.resize(f.astype(np.float32), (w // reduce, h // reduce), interpolation=cv2.INTER_AREA)
        np.testing.assert_array_equal(_core.area_reduce(f, reduce), want)


def test_area_reduce_rejects_bad_input() -> None:
    f = np.zeros((16, 24), np.uint8)
    with pytest.raises(InvalidValueError, match="reduce"):
        _core.area_reduce(f, 3)
    with pytest.raises(InvalidValueError, match="reduce"):
        _core.area_reduce(f, 0)
    with pytest.raises(ShapeError, match="multiple"):
        _core.area_reduce(np.zeros((18, 24), np.uint8), 4)
    with pytest.raises(DtypeError, match="uint8 or uint16"):
        _core.area_reduce(f.astype(np.float32), 4)
    with pytest.raises(DtypeError, match="C-contiguous"):
        _core.area_reduce(np.zeros((24, 16), np.uint8).T, 4)
    with pytest.raises(ShapeError, match="2-D"):
        _core.area_reduce(np.zeros((4, 4, 4), np.uint8), 2)


def test_fast_motion_equals_opencv_motion_on_a_ground_band() -> None:
    """Odd band heights fall back to OpenCV; multiples of the reduction take the Rust reduction;
    both give the reference's numbers."""
    for first_row in (None, 40, 37):
        frames = _pan_frames(160, 200, n=6, seed=4)
        a = PhaseCorrelationMotion(first_row=first_row)
        b = PhaseCorrelationMotion(first_row=first_row, reuse_spectrum=False)
        for f in frames:
            assert a.update(f) == b.update(f)


def test_reset_fast_front_end_equals_a_fresh_one() -> None:
    """The buffers and caches of the fast path (spectrum, spare background, scratch arrays) carry
    nothing over a reset."""
    h, w = 144, 176
    cfg = _configs(h, w)["mask"]
    frames = _target_sequence(h, w, 10, seed=6)
    used = RealVideoFrontEnd((h, w), cfg)
    for f in frames[::-1]:
        used.step(f)
    used.reset()
    fresh = RealVideoFrontEnd((h, w), cfg, reference=True)
    for f in frames:
        assert used.step(f) == fresh.step(f)
        np.testing.assert_array_equal(used.evidence, fresh.evidence)


@pytest.mark.parametrize("name", ["default", "mask", "bank_both"])
def test_real_front_end_equals_the_baseline_at_every_simd_level(name: str) -> None:
    # part 2 (docs/performance.md "Session 5, part 2"): the morphology now runs the dispatched
    # AVX-512/AVX2 code and the row maxima of the pooled rules four accumulators wide; every level
    # must give the baseline's results, frame after frame
    from skysentry.detect import Detector

    h, w = 96, 131
    frames = _target_sequence(h, w, 10, seed=4)
    cfg = _configs(h, w)[name]
    runs = {}
    try:
        for level in ["baseline", "avx2", "avx512"]:
            _core.set_simd_level(level)
            det = Detector((h, w), cfg)
            res = [det.step(f) for f in frames]
            runs[level] = (res, [det.posterior(i) for i in range(det.n_filters)], det.morphology_output())
    finally:
        _core.set_simd_level(None)
    base = runs["baseline"]
    assert any(r.motion is not None and r.motion != (0.0, 0.0) for r in base[0])  # the pan is seen
    for level in ["avx2", "avx512"]:
        res, post, hat = runs[level]
        assert res == base[0]
        for p, bp in zip(post, base[1], strict=True):
            np.testing.assert_array_equal(p.view(np.uint32), bp.view(np.uint32))
        np.testing.assert_array_equal(hat.view(np.uint32), base[2].view(np.uint32))
