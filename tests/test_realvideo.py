"""The real-video profile's stages: motion estimate, posterior shift, evidence, clutter, confirmation."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from skysentry.detect import Detector, DetectorConfig, HmmFilter
from skysentry.detect.clutter import ClutterBackground, shift_integer
from skysentry.detect.confirm import Confirmation
from skysentry.detect.evidence import bounded_likelihood, normalised_evidence
from skysentry.detect.motion import PhaseCorrelationMotion, phase_correlate, shift_from_attitude
from skysentry.errors import InvalidValueError, ShapeError
from test_hmm import dense_filter, dense_transition


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 2.0) * 255).astype(np.float32)


# -- motion estimate --------------------------------------------------------------------------------
@pytest.mark.parametrize(("dy", "dx"), [(3.0, -5.0), (0.0, 1.0), (-7.0, 2.0), (0.5, -0.25), (1.3, 2.7)])
def test_phase_correlation_measures_known_shifts(dy: float, dx: float) -> None:
    base = _texture(600, 800)
    f0 = base[40:552, 40:680]
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    f1 = cv2.warpAffine(base, m, (800, 600), flags=cv2.INTER_LINEAR)[40:552, 40:680]
    est = PhaseCorrelationMotion()
    assert est.update(f0) == (0.0, 0.0, False)  # first frame: no reference
    gy, gx, ok = est.update(f1)
    assert ok
    assert abs(gy - dy) < 0.1 and abs(gx - dx) < 0.1, (gy, gx)


def test_phase_correlate_sign_convention_matches_numpy_roll() -> None:
    a = _texture(128, 160)
    b = np.roll(a, (4, -6), axis=(0, 1))
    dy, dx, peak = phase_correlate(a, b)
    assert (round(dy), round(dx)) == (4, -6)
    assert peak > 0.9  # a cyclic shift is a pure translation


def test_motion_rejects_featureless_frames() -> None:
    rng = np.random.default_rng(1)
    est = PhaseCorrelationMotion(min_response=0.2)
    est.update(rng.normal(100, 1, (256, 320)).astype(np.float32))
    dy, dx, ok = est.update(rng.normal(100, 1, (256, 320)).astype(np.float32))
    assert (dy, dx, ok) == (0.0, 0.0, False)
    assert est.failures == 1


def test_shift_from_attitude() -> None:
    dy, dx = shift_from_attitude(math.radians(1.0), 0.0, 500.0)
    assert dy == 0.0 and dx == pytest.approx(-500 * math.tan(math.radians(1.0)))
    with pytest.raises(InvalidValueError):
        shift_from_attitude(0.0, 0.0, -1.0)


# -- posterior shift --------------------------------------------------------------------------------
def test_filter_shift_conserves_mass_and_sends_the_rest_out() -> None:
    rng = np.random.default_rng(3)
    f = HmmFilter((20, 24), patch="full", p_stay=None)
    for _ in range(4):
        f.step(rng.random((20, 24)).astype(np.float32) * 5)
    before = f.posterior().astype(np.float64)
    out0 = math.exp(f.log_out())
    f._core.shift(2.5, -3.25)
    after = f.posterior().astype(np.float64)
    out1 = math.exp(f.log_out())
    assert after.sum() + out1 == pytest.approx(1.0, abs=1e-6)
    assert out1 - out0 == pytest.approx(before.sum() - after.sum(), abs=1e-6)
    # bilinear splat written out here: integer part (2, -4), fractions (0.5, 0.75)
    ref = np.zeros((40, 48))
    for (ry, rx), wt in (
        ((2, -4), 0.5 * 0.25),
        ((2, -3), 0.5 * 0.75),
        ((3, -4), 0.5 * 0.25),
        ((3, -3), 0.5 * 0.75),
    ):
        ref[10 + ry : 30 + ry, 12 + rx : 36 + rx] += wt * before
    np.testing.assert_allclose(after, ref[10:30, 12:36], rtol=1e-5, atol=1e-9)


def test_filter_shift_rejects_non_finite() -> None:
    f = HmmFilter((5, 5))
    with pytest.raises(InvalidValueError):
        f._core.shift(float("nan"), 0.0)


def _panning_sequence(n: int, speed: tuple[float, float], seed: int = 0):
    """A textured scene panning at ``speed`` px/frame, with a faint target fixed in the scene."""
    h, w = 96, 128
    big = _texture(h + 200, w + 200, seed) * 0.2 + 60
    tr, tc = 100 + 48, 100 + 40  # target in scene coordinates
    big[tr - 1 : tr + 2, tc - 1 : tc + 2] -= 25.0  # a dark 3×3 aircraft
    frames, truth = [], []
    rng = np.random.default_rng(seed + 1)
    for k in range(n):
        oy, ox = 100 - speed[0] * k, 100 - speed[1] * k  # the view's top-left corner in the scene
        iy, ix = int(round(oy)), int(round(ox))
        f = big[iy : iy + h, ix : ix + w] + rng.normal(0, 1.0, (h, w))
        frames.append(np.clip(f, 0, 255).astype(np.uint8))
        truth.append((tr - iy, tc - ix))
    return frames, truth


def test_compensated_filter_locks_on_a_panning_scene_and_uncompensated_does_not() -> None:
    frames, truth = _panning_sequence(30, (0.0, 3.0))
    hits = {}
    for bank in ("scene", "image"):
        # the likelihood's cap pinned at 8 (e^4 per frame): with a higher cap both filters approach the
        # ceiling of the posterior and the contrast this test measures shrinks (16: 0.23 vs 0.09)
        cfg = DetectorConfig(bank=bank, clutter_alpha=None, confirm=(1, 1), pool=0, evidence_cap=8.0)
        det = Detector(frames[0].shape, cfg)
        on = 0
        for k, f in enumerate(frames):
            r = det.step(f)
            if (
                k >= 10
                and max(abs(r.greedy1_peak[0] - truth[k][0]), abs(r.greedy1_peak[1] - truth[k][1])) <= 1
            ):
                on += 1
        hits[bank] = (on, r.raw["greedy1"])
    # the scene filter follows the target the whole way; the image filter smears it along the pan
    assert hits["scene"][0] == 20
    assert hits["scene"][1] > 3 * hits["image"][1], hits


def test_zero_motion_equals_dense_reference_exactly() -> None:
    """Real profile with motion off, no clutter model and no confirmation is eqs. (1)–(2) on b − 1."""
    h, w = 7, 9
    rng = np.random.default_rng(5)
    cfg = DetectorConfig(
        motion="off", clutter_alpha=None, confirm=(1, 1), polarity="bright", p_enter=0.03, p_exit=0.02
    )
    det = Detector((h, w), cfg)
    frames = [rng.integers(0, 60, (h, w)).astype(np.uint8) for _ in range(12)]
    ys = []
    for f in frames:
        det.step(f)
        z = normalised_evidence(det.morphology_output(), box=cfg.norm_box, floor_fraction=cfg.norm_floor)
        ys.append(
            bounded_likelihood(z, kappa=cfg.kappa, cap=cfg.evidence_cap, floor=cfg.evidence_floor).astype(
                np.float64
            )
        )
    offs, wts = zip(*[((dr, dc), 1 / 9) for dr in (-1, 0, 1) for dc in (-1, 0, 1)], strict=True)
    x = dense_filter(ys, dense_transition(h, w, offs, wts, 0.03, 0.02), 1.0)
    np.testing.assert_allclose(det.posterior(0).ravel(), x[:-1], rtol=2e-5, atol=1e-12)
    assert det.out_of_image_probability == pytest.approx(x[-1], rel=2e-5)


# -- evidence -------------------------------------------------------------------------------------
def test_normalised_evidence_is_scene_independent() -> None:
    """The same target contrast relative to the noise gives the same z whatever the noise level."""
    rng = np.random.default_rng(7)
    zs = []
    for sigma in (1.0, 4.0, 16.0):
        frame = rng.normal(0, sigma, (128, 128)).astype(np.float32) + 1000
        frame[64, 64] += 12 * sigma
        hat = cv2.morphologyEx(frame, cv2.MORPH_TOPHAT, np.ones((5, 5), np.uint8))
        z = normalised_evidence(hat, floor_min=1e-3)
        zs.append((float(z[64, 64]), float(np.median(z))))
    for peak, med in zs:
        assert peak == pytest.approx(zs[0][0], rel=0.25)
        assert med == pytest.approx(zs[0][1], rel=0.1)
    assert zs[0][0] > 5 * zs[0][1]


def test_normalised_evidence_matches_box_filter_reference() -> None:
    rng = np.random.default_rng(8)
    y = rng.gamma(2.0, 3.0, (40, 50)).astype(np.float32)
    z = normalised_evidence(y, box=7, floor_fraction=0.5, floor_min=1.0)
    pad = np.pad(y.astype(np.float64), 3, mode="symmetric")
    level = np.array([[pad[r : r + 7, c : c + 7].mean() for c in range(50)] for r in range(40)])
    level = np.maximum(level, max(0.5 * y.mean(), 1.0))
    np.testing.assert_allclose(z, y / level, rtol=1e-5)


def test_bounded_likelihood_caps_every_pixel() -> None:
    e = np.array([[-3.0, 0.0, 2.0, 8.0, 1e30]], dtype=np.float32)
    b1 = bounded_likelihood(e, kappa=0.5, cap=8.0)
    np.testing.assert_allclose(b1, np.expm1(0.5 * np.array([[0, 0, 2, 8, 8]])), rtol=1e-6)
    assert np.isfinite(b1).all()
    # the dead zone: evidence up to the floor counts as none, the cap applies above it
    b2 = bounded_likelihood(e, kappa=0.5, cap=4.0, floor=2.0)
    np.testing.assert_allclose(b2, np.expm1(0.5 * np.array([[0, 0, 0, 4, 4]])), rtol=1e-6)
    for bad in (
        {"kappa": 0.0},
        {"kappa": float("nan")},
        {"cap": -1.0},
        {"kappa": 10.0, "cap": 9.0},
        {"floor": -1.0},
    ):
        with pytest.raises(InvalidValueError):
            bounded_likelihood(e, **bad)


# -- clutter --------------------------------------------------------------------------------------
def test_clutter_suppresses_a_static_blob_and_keeps_a_moving_one() -> None:
    h, w = 40, 60
    bg = ClutterBackground((h, w), alpha=0.1)
    e_static, e_moving = [], []
    for k in range(40):
        z = np.ones((h, w), np.float32)
        z[10, 10] = 8.0  # static clutter
        c = 5 + k  # a target crossing at 1 px/frame
        z[30, c] = 8.0
        e = bg.update(z)
        e_static.append(e[10, 10])
        e_moving.append(e[30, c])
    assert max(e_static) == 0.0  # cancelled from the first frame on
    # frame 1 sits next to the first frame's position, which initialised the background (B = z) and
    # the dilation reaches it; after that the trail is only α-weighted: e = 8 − (0.9 + 0.8) = 6.3
    assert e_moving[1] == 0.0
    assert min(e_moving[2:]) == pytest.approx(6.3, abs=1e-5)


def test_clutter_follows_the_camera_in_whole_pixels() -> None:
    h, w = 40, 60
    bg = ClutterBackground((h, w), alpha=0.2, radius=0)
    scene = np.ones((h + 40, w + 40), np.float32)
    scene[30, 30] = 9.0  # a static mast top in the scene
    es = []
    for k in range(20):
        ox = 10 + 0.5 * k  # the camera pans 0.5 px per frame
        view = scene[10 : 10 + h, int(round(ox)) : int(round(ox)) + w]
        dx = -(int(round(ox)) - int(round(10 + 0.5 * (k - 1)))) if k else 0.0
        es.append(float(bg.update(view, 0.0, float(dx)).max()))
    assert max(es) == 0.0


def test_shift_integer() -> None:
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    np.testing.assert_array_equal(
        shift_integer(a, 1, -1, fill=-1.0), [[-1, -1, -1, -1], [1, 2, 3, -1], [5, 6, 7, -1]]
    )
    np.testing.assert_array_equal(shift_integer(a, 0, 0), a)
    np.testing.assert_array_equal(shift_integer(a, 5, 0), np.zeros((3, 4)))


def test_clutter_bad_input() -> None:
    with pytest.raises(InvalidValueError):
        ClutterBackground((4, 4), alpha=0.0)
    with pytest.raises(InvalidValueError):
        ClutterBackground((4, 4), radius=-1)
    bg = ClutterBackground((4, 4))
    with pytest.raises(ShapeError):
        bg.update(np.zeros((5, 4), np.float32))
    with pytest.raises(InvalidValueError):
        bg.update(np.zeros((4, 4), np.float32), float("nan"), 0.0)


# -- confirmation ---------------------------------------------------------------------------------
def _confirm(seq, m=3, n=5, radius=2.0, motion=None):
    c = Confirmation(m, n, radius=radius)
    motion = motion or [(0.0, 0.0)] * len(seq)
    return [c.update(s, p, *mv) for (s, p), mv in zip(seq, motion, strict=True)]


def test_confirmation_needs_m_consistent_frames() -> None:
    seq = [(0.9, (10, 10)), (0.8, (10, 11)), (0.7, (11, 10)), (0.95, (10, 10)), (0.1, (40, 40))]
    out = _confirm(seq)
    assert out[:2] == [-math.inf, -math.inf]  # the default floor
    assert out[2] == 0.7  # 3rd largest of {0.9, 0.8, 0.7}
    assert out[3] == 0.8  # {0.9, 0.8, 0.7, 0.95}
    assert out[4] == -math.inf  # a jump: only itself is consistent


def test_confirmation_never_exceeds_the_current_frame() -> None:
    # the re-pointing camera of V_AIRPLANE_037: two strong frames, then the peak stays where the
    # target was with a weak statistic of its own — it must not declare on the frames before it
    seq = [(0.99, (10, 10)), (0.98, (10, 10)), (0.30, (10, 11))]
    out = _confirm(seq, m=2, n=3)
    assert out[1] == 0.98  # min(0.98, 2nd largest of {0.99, 0.98})
    assert out[2] == 0.30  # the 2nd largest is 0.98, but the frame itself is 0.30


def test_confirmation_equals_m_of_n_rule_at_every_threshold() -> None:
    rng = np.random.default_rng(11)
    seq = [(float(rng.random()), (int(rng.integers(0, 3)), int(rng.integers(0, 3)))) for _ in range(200)]
    conf = _confirm(seq, m=3, n=6, radius=1.0)
    for h in (0.2, 0.5, 0.8):
        for k in range(len(seq)):
            sk, pk = seq[k]
            window = seq[max(0, k - 5) : k + 1]
            count = sum(1 for s, p in window if s >= h and max(abs(p[0] - pk[0]), abs(p[1] - pk[1])) <= 1.0)
            assert (conf[k] >= h) == (sk >= h and count >= 3), (h, k)


def test_confirmation_accepts_a_peak_still_in_the_scene() -> None:
    # image position moves by +2 px/frame because the camera pans by −2 px/frame: still in the scene
    seq = [(0.9, (10, 10 + 2 * k)) for k in range(4)]
    motion = [(0.0, 0.0)] + [(0.0, 2.0)] * 3
    out = _confirm(seq, m=3, n=4, radius=1.0, motion=motion)
    assert out[2] == 0.9


def test_confirmation_bad_parameters() -> None:
    for kw in ({"m": 0, "n": 3}, {"m": 4, "n": 3}, {"m": 1.5, "n": 3}):
        with pytest.raises(InvalidValueError):
            Confirmation(**kw)
    with pytest.raises(InvalidValueError):
        Confirmation(1, 2, radius=-1)


# -- configuration --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad",
    [
        {"profile": "fast"},
        {"motion": "ecc"},
        {"bank": "all"},
        {"norm_box": 4},
        {"norm_box": True},
        {"norm_floor": float("nan")},
        {"clutter_alpha": 0.0},
        {"clutter_alpha": 2.0},
        {"clutter_radius": -1},
        {"kappa": 0.0},
        {"evidence_cap": float("inf")},
        {"kappa": 20.0, "evidence_cap": 8.0},
        {"confirm": (4, 3)},
        {"confirm": (0, 3)},
        {"confirm": "3of5"},
        {"confirm": "35"},
        {"confirm": {"greedy3": (1, 1)}},
        {"confirm": {"isd": (3, 2)}},
        {"confirm": {"baseline": (True, 2)}},
        {"confirm_radius": -1.0},
        {"p_stay": "sometimes"},
    ],
)
def test_real_profile_rejects_bad_options(bad) -> None:
    with pytest.raises(InvalidValueError):
        DetectorConfig(**bad)


def test_profiles_resolve_their_own_defaults_and_round_trip() -> None:
    paper, real = DetectorConfig(profile="paper"), DetectorConfig()
    assert (paper.patch, paper.p_stay, dict(paper.thresholds)) == (
        "paper",
        0.5,
        {"greedy1": 0.3, "greedy2": 0.05, "isd_log10": 2.5},
    )
    assert (real.profile, real.patch, real.p_stay) == ("real", "full", None)
    for cfg in (paper, real, DetectorConfig(confirm=(2, 4), bank="scene", clutter_alpha=None)):
        assert DetectorConfig.from_dict(cfg.to_dict()) == cfg


def test_confirmation_is_set_per_rule() -> None:
    from skysentry.detect.config import CONFIRM_RULES, DEFAULT_CONFIRM

    assert DetectorConfig().confirm == dict(DEFAULT_CONFIRM)
    assert DEFAULT_CONFIRM["greedy1"] == DEFAULT_CONFIRM["greedy2"] == (1, 1)
    assert DEFAULT_CONFIRM["isd_log10"] == DEFAULT_CONFIRM["baseline"] == (2, 3)
    assert DetectorConfig(confirm=(3, 5)).confirm == dict.fromkeys(CONFIRM_RULES, (3, 5))
    # a mapping overrides the rules it names ("isd" is the ISD's short name), the rest keep the defaults
    c = DetectorConfig(confirm={"isd": (3, 5), "greedy1": [2, 2]})
    assert c.confirm == {**DEFAULT_CONFIRM, "isd_log10": (3, 5), "greedy1": (2, 2)}
    # a configuration saved before session 9 ("confirm": [2, 3]) loads as 2 of 3 for every rule
    old = DetectorConfig().to_dict()
    old["confirm"] = [2, 3]
    assert DetectorConfig.from_dict(old).confirm == dict.fromkeys(CONFIRM_RULES, (2, 3))
    # the front end confirms each rule with its own M and N: a single strong frame declares for
    # Greedy 1 (unconfirmed) and not for the baseline (2 of 3), on the same frames
    frames, _truth = _panning_sequence(6, (0.0, 0.0))
    det = Detector(frames[0].shape, DetectorConfig(clutter_alpha=None))
    r = det.step(frames[0])
    assert r.greedy1 == r.raw["greedy1"]
    assert r.evidence_max == 0.0 and r.raw["baseline"] > 0.0  # the baseline's floor: not confirmed yet


def test_real_profile_declares_on_the_confirmed_statistic() -> None:
    frames, truth = _panning_sequence(25, (0.0, 0.0))
    # a target still in the scene is clutter to the background model: switch it off here
    det = Detector(
        frames[0].shape, DetectorConfig(thresholds={"greedy1": 0.05}, confirm=(3, 5), clutter_alpha=None)
    )
    first = None
    for f in frames:
        r = det.step(f)
        assert all(d.statistic >= 0.05 for d in r.declarations)
        if r.declarations and first is None:
            first = r
    assert first is not None and first.frame >= 3  # confirmation needs three frames
    assert first.raw["greedy1"] >= first.greedy1
    det.reset()
    assert det.frame_index == 0


def test_real_profile_declares_its_single_frame_rule_on_the_confirmed_evidence() -> None:
    frames, _truth = _panning_sequence(25, (0.0, 0.0))
    cfg = DetectorConfig(thresholds={"baseline": 4.0}, clutter_alpha=None)
    det = Detector(frames[0].shape, cfg)
    seen = 0
    for f in frames:
        r = det.step(f)
        want = r.evidence_max >= 4.0  # the confirmed single-frame statistic (2 of 3 by default)
        got = [d for d in r.declarations if d.rule == "baseline"]
        assert bool(got) == want and len(r.declarations) == len(got)
        if got:
            seen += 1
            assert (got[0].row, got[0].col) == tuple(r.evidence_peak) and got[0].statistic == r.evidence_max
    assert seen > 0
    # the shipped thresholds hold every rule, the single-frame one included (the fused alarm)
    assert set(DetectorConfig().thresholds) == {"greedy1", "greedy2", "isd_log10", "baseline"}
    with pytest.raises(InvalidValueError, match=r"thresholds\[baseline\]: the single-frame rule"):
        DetectorConfig(profile="paper", thresholds={"baseline": 4.0})
    with pytest.raises(InvalidValueError, match=r"thresholds\[baseline\]: -1 is outside"):
        DetectorConfig(thresholds={"baseline": -1.0})


def test_pooled_greedy1_is_the_window_mass_of_the_posterior() -> None:
    """pool = p: Greedy 1 is max_i of the posterior summed over the (2p+1)² window around i (zero
    outside the image); pool = 0: eq. (8) per pixel."""
    frames, _ = _panning_sequence(8, (0.0, 0.0))
    for pool in (0, 2):
        det = Detector(
            frames[0].shape, DetectorConfig(bank="image", clutter_alpha=None, confirm=(1, 1), pool=pool)
        )
        for f in frames:
            r = det.step(f)
        post = det.posterior(0).astype(np.float64)
        k = 2 * pool + 1
        pad = np.pad(post, pool)
        win = np.array(
            [[pad[i : i + k, j : j + k].sum() for j in range(post.shape[1])] for i in range(post.shape[0])]
        )
        assert r.greedy1 == pytest.approx(win.max(), rel=1e-5)
        # the peak: the largest posterior pixel inside the winning window (its first maximum)
        wr, wc = np.unravel_index(int(np.argmax(win)), win.shape)
        r0, c0 = max(wr - pool, 0), max(wc - pool, 0)
        inner = post[r0 : wr + pool + 1, c0 : wc + pool + 1]
        ir, ic = np.unravel_index(int(np.argmax(inner)), inner.shape)
        assert r.greedy1_peak == (r0 + ir, c0 + ic)


def test_pooled_greedy2_is_eq9_on_window_blocks() -> None:
    """pool = p: Greedy 2 is max_i [P(i) − Σ_{8 neighbouring windows} P], P the window mass of the posterior."""
    frames, _ = _panning_sequence(8, (0.0, 0.0))
    det = Detector(frames[0].shape, DetectorConfig(bank="image", clutter_alpha=None, confirm=(1, 1), pool=1))
    for f in frames:
        r = det.step(f)
    post = det.posterior(0).astype(np.float64)
    h, w = post.shape
    pad = np.pad(post, 1)
    p = np.array([[pad[i : i + 3, j : j + 3].sum() for j in range(w)] for i in range(h)])
    pp = np.pad(p, 3)
    zeta = np.array(
        [
            [
                p[i, j]
                - sum(pp[i + 3 + a, j + 3 + b] for a in (-3, 0, 3) for b in (-3, 0, 3) if (a, b) != (0, 0))
                for j in range(w)
            ]
            for i in range(h)
        ]
    )
    assert r.greedy2 == pytest.approx(zeta.max(), rel=1e-4, abs=1e-9)
    zr, zc = np.unravel_index(int(np.argmax(zeta)), zeta.shape)
    assert max(abs(r.greedy2_peak[0] - zr), abs(r.greedy2_peak[1] - zc)) <= 1  # inside the winning window


def test_pooled_rules_kernel_equals_the_opencv_reference() -> None:
    """The Rust kernel of the pooled rules (``_core.pooled_rules``) against the OpenCV version, with
    and without a search region."""
    from skysentry.detect.realvideo import RealVideoFrontEnd

    rng = np.random.default_rng(21)
    post = (rng.random((37, 53)) ** 8).astype(np.float32)
    post /= post.sum()
    search = np.zeros((37, 53), bool)
    search[4:33, 4:49] = True
    for mask in (None, search):
        fe = RealVideoFrontEnd((37, 53), DetectorConfig(pool=2, search_mask=mask))
        (g1, p1), (g2, p2) = fe._pooled_rules(post)
        (r1, q1), (r2, q2) = fe._pooled_rules_reference(post)
        assert g1 == pytest.approx(r1, rel=1e-5) and p1 == q1
        assert g2 == pytest.approx(r2, rel=1e-4, abs=1e-7) and p2 == q2


def test_shift_from_rotation_matches_the_small_turn_formula() -> None:
    from skysentry.detect.motion import shift_from_rotation

    a = math.radians(2.0)
    ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])  # turn right
    dy, dx = shift_from_rotation(np.eye(3), ry, 500.0)
    assert (dy, dx) == pytest.approx(shift_from_attitude(a, 0.0, 500.0), abs=1e-9)
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])  # pitch
    dy, dx = shift_from_rotation(np.eye(3), rx, 500.0)
    assert dx == pytest.approx(0.0, abs=1e-9) and abs(dy) == pytest.approx(500 * math.tan(a), rel=1e-9)
    assert shift_from_rotation(np.eye(3), np.diag([1.0, -1.0, -1.0]), 500.0) is None  # turned around
    with pytest.raises(InvalidValueError):
        shift_from_rotation(np.eye(3), np.full((3, 3), np.nan), 500.0)
