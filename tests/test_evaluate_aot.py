"""AOT-like encounter detection rate (skysentry.evaluate.aot): hand-computed boundaries and scipy's Wilson."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import binomtest

from skysentry.errors import InvalidValueError, ShapeError
from skysentry.evaluate.aot import (
    AotCriteria,
    EncounterOutcome,
    encounter_detection_rate,
    encounter_outcome,
    on_target,
)

FPS = 10.0


def _truth(rng: np.ndarray) -> SimpleNamespace:
    n = rng.size
    return SimpleNamespace(
        present=np.ones(n, bool), x=np.full(n, 50.0), y=np.full(n, 40.0), w=np.full(n, 4.0), h=np.full(n, 2.0),
        range_m=rng,
    )  # fmt: skip


# range 1000 − 10 t m at 10 Hz: first frame under 300 m is frame 701 (t = 70.1 s), 300 m exactly at frame 700
RANGE = 1000.0 - 10.0 * np.arange(900) / FPS


@pytest.mark.parametrize(("k0", "detected"), [(0, True), (686, True), (687, False), (800, False)])
def test_tracked_for_3_s_before_300_m(k0: int, detected: bool) -> None:
    # matched from frame k0 on: the 30-frame window first holds 15 matches at frame k0 + 14, which must
    # come before frame 701 (the first frame inside 300 m) → detected iff k0 + 14 ≤ 700
    m = np.arange(900) >= k0
    o = encounter_outcome(_truth(RANGE), m, FPS)
    assert o.valid and o.detected is detected
    assert o.closest_m == pytest.approx(RANGE[-1])
    if detected:
        k = max(k0 + 14, 29)  # the window needs 30 frames of history
        assert o.frame == k and o.range_m == pytest.approx(1000.0 - k)


def test_half_the_window_is_enough_and_track_ids_must_agree() -> None:
    n = 900
    every_other = np.arange(n) % 2 == 0
    assert encounter_outcome(_truth(RANGE), every_other, FPS).detected
    every_third = np.arange(n) % 3 == 0  # 10 of 30
    assert not encounter_outcome(_truth(RANGE), every_third, FPS).detected
    allm = np.ones(n, bool)
    two_ids = 1 + np.arange(n) % 2  # 15 and 15: each id holds half the window
    assert encounter_outcome(_truth(RANGE), allm, FPS, track_ids=two_ids).detected
    three_ids = 1 + np.arange(n) % 3  # 10, 10, 10: no id holds
    assert not encounter_outcome(_truth(RANGE), allm, FPS, track_ids=three_ids).detected


def test_valid_encounters_need_700_m_and_330_m() -> None:
    far = np.linspace(2000.0, 701.0, 100)
    o = encounter_outcome(_truth(far), np.ones(100, bool), FPS)
    assert not o.valid and o.closest_m is None
    near_miss = np.linspace(700.0, 340.0, 100)
    o = encounter_outcome(_truth(near_miss), np.ones(100, bool), FPS)
    assert not o.valid and o.closest_m == pytest.approx(340.0)
    # valid (reaches 320 m) but never inside 300 m: the whole encounter counts
    shallow = np.linspace(700.0, 320.0, 100)
    assert encounter_outcome(_truth(shallow), np.ones(100, bool), FPS).detected
    unknown = _truth(np.full(50, np.nan))
    assert not encounter_outcome(unknown, np.ones(50, bool), FPS).valid


def test_edr_and_wilson_interval_match_scipy() -> None:
    outs = [
        EncounterOutcome(True, True, 10, 600.0, 100.0),
        EncounterOutcome(True, True, 20, 400.0, 100.0),
        EncounterOutcome(True, False, None, None, 100.0),
        EncounterOutcome(False, False, None, None, 500.0),
    ]
    r = encounter_detection_rate(outs)
    assert (r["sequences"], r["valid_encounters"], r["detected"]) == (4, 3, 2)
    assert r["edr"] == pytest.approx(2 / 3)
    ci = binomtest(2, 3).proportion_ci(confidence_level=0.95, method="wilson")
    assert r["ci95"] == pytest.approx((ci.low, ci.high), abs=1e-9)
    assert r["mean_detection_range_m"] == pytest.approx(500.0)
    assert encounter_detection_rate([])["edr"] is None


def test_on_target_box_and_bad_inputs() -> None:
    t = _truth(np.full(4, 500.0))
    rows = np.array([40.0, 40.0, 44.1, np.nan])
    cols = np.array([50.0, 55.0, 50.0, 50.0])
    # box half sizes 2 + 3 (x), 1 + 3 (y)
    np.testing.assert_array_equal(on_target(t, rows, cols, 3.0), [True, True, False, False])
    with pytest.raises(ShapeError):
        encounter_outcome(t, np.ones(3, bool), FPS)
    with pytest.raises(InvalidValueError):
        encounter_outcome(t, np.ones(4, bool), 0.0)
    with pytest.raises(InvalidValueError):
        AotCriteria(min_fraction=0.0)


def test_evaluation_edr_applies_the_zfa_threshold_and_the_box() -> None:
    from skysentry.evaluate.aot import evaluation_edr

    n = 900
    t = _truth(RANGE)
    stat = np.where(np.arange(n) >= 600, 0.9, 0.1)  # above the threshold from frame 600 (range 400 m)
    on = SimpleNamespace(stat=stat, row=np.full(n, 40.0), col=np.full(n, 50.0))
    off = SimpleNamespace(stat=stat, row=np.full(n, 40.0), col=np.full(n, 80.0))  # peak off the box
    ev = SimpleNamespace(
        results={("greedy1", "seed000"): SimpleNamespace(threshold=0.5), ("greedy2", "seed000"): SimpleNamespace(threshold=0.95)},
        tracks={"a": {"greedy1": on, "greedy2": on}, "b": {"greedy1": off, "greedy2": on}},
        truths={"a": t, "b": t},
        fps={"a": FPS, "b": FPS},
    )  # fmt: skip
    r = evaluation_edr(ev)
    assert (r["greedy1"]["valid_encounters"], r["greedy1"]["detected"]) == (2, 1)
    assert r["greedy1"]["mean_detection_range_m"] == pytest.approx(1000.0 - 614)
    assert r["greedy2"]["detected"] == 0  # 0.9 < 0.95 never fires
