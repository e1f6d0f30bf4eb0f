"""Calibration, false-alarm events, fixed-threshold scoring, folds and the operating curve on hand-built
statistics tables whose answers are worked out by hand (or by a brute-force reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skysentry.errors import InvalidValueError
from skysentry.evaluate.calibrate import calibrate, calibrate_rule, check_far
from skysentry.evaluate.curve import operating_curve
from skysentry.evaluate.dataset import Truth
from skysentry.evaluate.events import count_events, event_bounds, gap_frames, off_target_statistics
from skysentry.evaluate.fixed import score_fixed
from skysentry.evaluate.folds import cross_validate, split_folds
from skysentry.evaluate.zfa import RuleTrack, zfa_threshold

N = math.nan
FPS = 10.0
GAP = 0.2  # 2 frames at 10 fps


def _truth(present, x=10.0, y=10.0, rng=None):
    p = np.array(present, bool)
    n = p.size
    f = lambda v: np.where(p, v, np.nan)  # noqa: E731
    r = np.full(n, np.nan) if rng is None else np.where(p, np.asarray(rng, float), np.nan)
    return Truth(present=p, x=f(x), y=f(y), w=f(2.0), h=f(2.0), range_m=r)


def _track(stat, on):
    """Peak at the target (10, 10) where ``on``, else at (30, 30)."""
    on = np.asarray(on, bool)
    return RuleTrack(stat=np.asarray(stat, float), row=np.where(on, 10.0, 30.0), col=np.where(on, 10.0, 30.0))


# P: no target, 20 frames; off-target peaks 0.9 (frame 3), 0.8 (5), 0.7 (10), 0.6 (15), 0.01 elsewhere.
P_STAT = np.full(20, 0.01)
P_STAT[[3, 5, 10, 15]] = [0.9, 0.8, 0.7, 0.6]
TP, P = _truth([0] * 20), _track(P_STAT, [False] * 20)
# Q: target from frame 5; off-target 0.75 at frame 2 (no target) and 0.85 at frame 8 (beside the target).
Q_STAT = np.full(20, 0.01)
Q_STAT[5:] = [0.2, 0.4, 0.5, 0.85, 0.65] + [0.95] * 10
Q_ON = np.zeros(20, bool)
Q_ON[5:] = True
Q_ON[8] = False
Q_STAT[2] = 0.75
TQ, Q = _truth([0] * 5 + [1] * 15, rng=1000.0 - 10.0 * np.arange(20)), _track(Q_STAT, Q_ON)
TRACKS, TRUTHS, FPSS = {"P": P, "Q": Q}, {"P": TP, "Q": TQ}, {"P": FPS, "Q": FPS}
HOURS = 40 / FPS / 3600.0  # 1/900 h


def up(v: float) -> float:
    return float(np.nextafter(v, np.inf))


# events(h) by hand, gap 2 frames: (0.85, 0.9] → 1 (P3); (0.8, 0.85] → 2 (+Q8); (0.75, 0.8] → 2 (P3 and P5
# are 1 frame apart: one event); (0.7, 0.75] → 3 (+Q2, 5 frames before Q8); (0.6, 0.7] → 4 (+P10);
# (0.01, 0.6] → 5 (+P15); ≤ 0.01: P is one run of 20 frames, Q frames 0-4 and 8 → 3.
BY_HAND = [(0.95, 0), (0.9, 1), (0.85, 2), (0.8, 2), (0.75, 3), (0.7, 4), (0.6, 5), (0.3, 5), (0.01, 3)]


def test_gap_frames():
    assert gap_frames(GAP, FPS) == 2 and gap_frames(0.0, 30.0) == 0 and gap_frames(1.0, 30.0) == 30
    assert gap_frames(0.1, 30.0) == 3  # 0.1 * 30 = 3.0000000000000004 in floating point
    with pytest.raises(InvalidValueError, match="gap_s"):
        gap_frames(-1.0, 10.0)


def test_event_counting_with_gaps_by_hand():
    for h, want in BY_HAND:
        got = sum(
            count_events(off_target_statistics(TRACKS[n], TRUTHS[n], 3.0), h, gap_frames(GAP, FPS))
            for n in TRACKS
        )
        assert got == want, h
    # without the gap tolerance P3 and P5 are two events
    f = off_target_statistics(P, TP, 3.0)
    assert count_events(f, 0.8, 0) == 2 and count_events(f, 0.8, 1) == 1
    # a run of consecutive frames is one event; NaN frames never declare (they are gaps)
    g = np.array([-np.inf, 1.0, 1.0, 1.0, -np.inf, -np.inf, 1.0])
    assert count_events(g, 0.5, 0) == 2 and count_events(g, 0.5, 1) == 2 and count_events(g, 0.5, 2) == 1
    tr = RuleTrack(stat=np.array([1.0, np.nan, 1.0]), row=np.zeros(3), col=np.zeros(3))
    assert count_events(off_target_statistics(tr, _truth([0, 0, 0]), 3.0), 0.5, 0) == 2


def test_vectorised_event_count_equals_direct_labelling():
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(0, 50))
        f = np.where(rng.random(n) < 0.6, rng.integers(0, 8, n).astype(float), -np.inf)
        g = int(rng.integers(0, 5))
        hs = np.array([-np.inf, -1.0, *np.arange(0, 9, 0.5), np.inf])
        assert np.array_equal(event_bounds(f, g).events(hs), [count_events(f, h, g) for h in hs])


def test_calibrated_thresholds_by_hand():
    def cal(far, gap=GAP):
        return calibrate_rule("g", TRACKS, TRUTHS, FPSS, far=far, margin=3.0, gap_s=gap)

    c0 = cal(0.0)
    assert c0.threshold == up(0.9) and c0.events == 0 and c0.hours == pytest.approx(HOURS)
    assert c0.set_by == "P frame 3 (30, 30), no target"
    assert cal(900.0).threshold == up(0.85)  # one event allowed
    c2 = cal(1800.0)  # two allowed: 0.8 still gives two (P3+P5 merged), 0.75 gives three
    assert c2.threshold == up(0.75) and c2.events == 2 and c2.false_frames == 3
    assert c2.set_by == "Q frame 2 (30, 30), no target"
    assert cal(1800.0, gap=0.0).threshold == up(0.8)  # without merging 0.8 gives three
    # four allowed: 0.7 → 4, 0.6 → 5 stops the sweep, although 0.01 gives only 3 (not upward-closed)
    assert cal(3600.0).threshold == up(0.6)
    assert cal(4500.0).threshold == -math.inf  # five allowed: no threshold exceeds
    # the number allowed is R · hours, not rounded up: 1799 events/h over 1/900 h allows 1.999 → 1
    assert cal(1799.0).threshold == up(0.85)


def test_r0_equals_the_continuous_zfa_threshold():
    assert calibrate_rule("g", TRACKS, TRUTHS, FPSS, far=0.0, margin=3.0).threshold == zfa_threshold(
        TRACKS, TRUTHS, 3.0, "continuous"
    )
    rng = np.random.default_rng(3)
    for _ in range(50):
        tracks, truths, fps = {}, {}, {}
        for i in range(int(rng.integers(1, 5))):
            n = int(rng.integers(3, 40))
            present = rng.random(n) < 0.5
            tracks[f"s{i}"] = _track(rng.random(n), rng.random(n) < 0.7)
            truths[f"s{i}"] = _truth(present)
            fps[f"s{i}"] = float(rng.choice([10.0, 30.0]))
        z = zfa_threshold(tracks, truths, 3.0, "continuous")
        for gap in (0.0, 1.0):
            assert calibrate_rule("g", tracks, truths, fps, far=0.0, margin=3.0, gap_s=gap).threshold == z


def _brute_threshold(tracks, truths, fps, far, margin, gap):
    """Reference: every candidate threshold, events counted directly, lowest upward-closed one."""
    hours = sum(truths[n].n_frames / fps[n] for n in tracks) / 3600.0
    vals = np.unique(np.concatenate([t.stat for t in tracks.values()]))
    cands = sorted({*vals.tolist(), *np.nextafter(vals, np.inf).tolist(), -math.inf}, reverse=True)
    best = math.inf
    for h in cands:
        ev = sum(
            count_events(off_target_statistics(tracks[n], truths[n], margin), h, gap_frames(gap, fps[n]))
            for n in tracks
        )
        if ev > far * hours:
            break
        best = h
    return best


def test_calibration_equals_a_brute_force_sweep():
    rng = np.random.default_rng(11)
    for _ in range(60):
        tracks, truths, fps = {}, {}, {}
        for i in range(int(rng.integers(1, 4))):
            n = int(rng.integers(5, 60))
            tracks[f"s{i}"] = _track(rng.integers(0, 12, n) / 4.0, rng.random(n) < 0.5)
            truths[f"s{i}"] = _truth(rng.random(n) < 0.6)
            fps[f"s{i}"] = 10.0
        hours = sum(t.n_frames for t in truths.values()) / 10.0 / 3600.0
        for k_allowed in (0, 1, 2, 4):
            far = (k_allowed + 0.5) / hours  # away from the boundary R·hours = integer
            got = calibrate_rule("g", tracks, truths, fps, far=far, margin=3.0, gap_s=0.2).threshold
            assert got == _brute_threshold(tracks, truths, fps, far, 3.0, 0.2)


def test_bad_rate():
    for bad in (-1.0, math.nan, math.inf, "1"):
        with pytest.raises(InvalidValueError, match="--far"):
            check_far(bad)
    with pytest.raises(InvalidValueError, match="--far"):
        calibrate({n: {"g": t} for n, t in TRACKS.items()}, TRUTHS, FPSS, ["g"], far=-0.5, margin=3.0)


@pytest.mark.parametrize(
    ("tracks", "rules", "needle"),
    [
        ({"P": {"g": P}, "Q": {"g": Q}}, ["zz"], "rules: unknown rule(s) zz (expected g)"),
        ({"P": {"g": P, "h": P}, "Q": {"g": Q}}, ["g", "h"], "rules: unknown rule(s) h (expected g)"),
        ({"P": {"g": P}, "Q": {"h": Q}}, ["g"], "expected none: no rule is in every sequence"),
        ({"P": {"g": P}, "Q": {"g": Q}}, [["g"]], "rules: unknown rule(s) ['g']"),
        ({"P": {"g": P}, "Q": {"g": Q}}, "g", "rules: expected a sequence of rule names, got str"),
        ({"P": {"g": P}, "Q": {"g": Q}}, None, "rules: expected a sequence of rule names, got NoneType"),
        ({"P": P, "Q": Q}, ["g"], "tracks: expected a mapping of sequence names to mappings of rule names"),
        ([P, Q], ["g"], "tracks: expected a mapping"),
    ],
)
def test_calibrate_names_an_unknown_rule(tracks, rules, needle):
    """A rule missing from the tracks was a KeyError ('zz'), a rule list given as a str was taken letter
    by letter, tracks without the per-rule level an AttributeError."""
    with pytest.raises(InvalidValueError) as info:
        calibrate(tracks, TRUTHS, FPSS, rules, far=1.0, margin=3.0)
    assert needle in str(info.value)
    assert set(calibrate({"P": {"g": P}, "Q": {"g": Q}}, TRUTHS, FPSS, (r for r in ["g"]), far=1.0, margin=3.0)) == {"g"}


def test_numpy_scalars_are_the_numbers_they_hold():
    """far=np.float32(1) was refused ("--far: ... got np.float32(1.0)"), and so was gap_s=np.float32(1)."""
    want = calibrate_rule("g", TRACKS, TRUTHS, FPSS, far=1.0, margin=3.0, gap_s=0.5)
    got = calibrate_rule(
        "g",
        TRACKS,
        TRUTHS,
        {n: np.float32(f) for n, f in FPSS.items()},
        far=np.float32(1),
        margin=np.int64(3),
        gap_s=np.float32(0.5),
    )
    assert got == want and type(got.far_per_hour) is float
    assert check_far(np.int64(2)) == 2.0 and type(check_far(np.float32(1))) is float
    with pytest.raises(InvalidValueError, match="--far"):
        check_far(np.bool_(True))


def test_absurd_gaps_do_not_ask_numpy_for_absurd_windows():
    """gap_s=1e300 was "Maximum allowed dimension exceeded", a frame rate of 1e9 a MemoryError (7 GiB
    for a window of 10⁹ frames), 1e300 × 1e300 an OverflowError from int(inf): a gap longer than a
    sequence joins all of it, as the sequence's own length does."""
    whole = calibrate_rule("g", TRACKS, TRUTHS, FPSS, far=1.0, margin=3.0, gap_s=1e6)
    assert calibrate_rule("g", TRACKS, TRUTHS, FPSS, far=1.0, margin=3.0, gap_s=1e300) == whole
    assert (
        calibrate_rule("g", TRACKS, TRUTHS, {n: 1e9 for n in FPSS}, far=1.0, margin=3.0).events
        == whole.events
    )
    assert gap_frames(1e300, 1e300) == 2**62


# S: target present from frame 0, on target, statistic 0.95 from frame 3 (0.1 before); no range.
S = _track([0.1, 0.1, 0.1] + [0.95] * 7, [True] * 10)
TS = _truth([1] * 10)
# M: target present throughout, the peak never on it (statistic 0.1): missed, and off-target frames.
M = _track([0.1] * 10, [False] * 10)
TM = _truth([1] * 10)


def test_fixed_threshold_scores_by_hand():
    tracks = {"P": P, "Q": Q, "S": S, "M": M}
    truths = {"P": TP, "Q": TQ, "S": TS, "M": TM}
    fps = dict.fromkeys(tracks, FPS)
    r = score_fixed("g", tracks, truths, fps, threshold=up(0.75), margin=3.0, gap_s=GAP)
    by = {s.sequence: s for s in r.sequences}
    # Q: first correct declaration ≥ h is frame 10 (0.65 at frame 9 is below): latency 5 frames, 900 m
    assert by["Q"].detected and by["Q"].frame == 10 and by["Q"].latency_frames == 5
    assert by["Q"].latency_s == pytest.approx(0.5) and by["Q"].range_m == 900.0
    assert by["Q"].fa_events == 1 and by["Q"].false_frames == 1  # frame 8 (0.85)
    assert by["S"].frame == 3 and by["S"].latency_s == pytest.approx(0.3) and by["S"].range_m is None
    assert not by["M"].detected and by["M"].fa_events == 0
    assert not by["P"].has_target and by["P"].fa_events == 1 and by["P"].false_frames == 2  # 3 and 5
    assert (r.n_detected, r.n_targets) == (2, 3) and r.detection_rate == pytest.approx(2 / 3)
    s = r.summary()
    assert s["latency_median_s"] == pytest.approx(0.4)
    assert s["latency_p90_s"] == pytest.approx(0.3 + 0.9 * 0.2)  # linear interpolation
    assert s["mean_range_m"] == 900.0 and s["n_ranges"] == 1
    assert s["fa_events"] == 2 and s["false_frames"] == 3
    assert s["hours"] == pytest.approx(60 / FPS / 3600.0)
    assert s["events_per_hour"] == pytest.approx(2 / (60 / FPS / 3600.0))
    # at a low threshold M's ten off-target frames are one event, and S is detected at frame 0
    low = score_fixed("g", tracks, truths, fps, threshold=0.05, margin=3.0, gap_s=GAP)
    by = {x.sequence: x for x in low.sequences}
    assert by["M"].fa_events == 1 and by["M"].false_frames == 10 and by["S"].frame == 0


def test_folds_split_by_sequence_and_reproducible():
    names = [f"seq{i:02d}" for i in range(23)]
    a = split_folds(names, 5, seed=4)
    assert sorted(x for f in a for x in f) == names  # every sequence in exactly one fold
    assert sorted(len(f) for f in a) == [4, 4, 5, 5, 5]  # 23 = 5 + 5 + 5 + 4 + 4
    assert split_folds(list(reversed(names)), 5, seed=4) == a  # independent of the input order
    assert split_folds(names, 5, seed=5) != a
    with pytest.raises(InvalidValueError, match="--folds"):
        split_folds(names, 1, seed=0)
    with pytest.raises(InvalidValueError, match="only 23"):
        split_folds(names, 24, seed=0)
    with pytest.raises(InvalidValueError, match="--seed"):
        split_folds(names, 2, seed=-1)


def test_cross_validation_by_hand():
    # four sequences, two folds; each fold's threshold is set by the other fold's largest false alarm
    def seq(fa, on_stat):
        stat = np.array([fa, 0.0, on_stat, on_stat])
        return _track(stat, [False, False, True, True]), _truth([0, 0, 1, 1])

    specs = {"a": (0.5, 0.6), "b": (0.7, 0.65), "c": (0.2, 0.3), "d": (0.4, 0.9)}
    tracks, truths = {}, {}
    for n, (fa, on) in specs.items():
        tracks[n], truths[n] = seq(fa, on)
    fps = dict.fromkeys(tracks, 10.0)
    cv = cross_validate(
        {n: {"g": t} for n, t in tracks.items()}, truths, fps, ["g"], far=0.0, folds=2, seed=1, margin=3.0
    )
    folds = cv["assignment"]
    assert folds == split_folds(list(tracks), 2, 1)
    det = ev = 0
    for test in folds:
        train = [n for n in tracks if n not in test]
        h = up(max(max(specs[n][0], 0.0) for n in train))  # ZFA on the training fold (0.0 frames count too)
        det += sum(specs[n][1] >= h for n in test)
        ev += sum(specs[n][0] >= h for n in test) + sum(0.0 >= h for _ in test)
    ho = cv["held_out"]["g"]
    assert (ho["detected"], ho["targets"], ho["fa_events"]) == (det, 4, ev)
    assert ho["hours"] == pytest.approx(16 / 10.0 / 3600.0)
    assert [r["fold"] for r in cv["per_fold"]["g"]] == [0, 1]


def test_operating_curve_left_end_is_the_zfa_point():
    tracks, truths = {**TRACKS, "M": M}, {**TRUTHS, "M": TM}  # M: a target never under the peak
    fps = dict.fromkeys(tracks, FPS)
    rows = operating_curve("g", tracks, truths, fps, margin=3.0, gap_s=GAP)
    zfa = zfa_threshold(tracks, truths, 3.0, "continuous")
    zero = [r for r in rows if r["fa_events"] == 0]
    left = min(zero, key=lambda r: r["threshold"])
    assert left["threshold"] == zfa and left["detected"] == 1 and left["targets"] == 2  # Q at 0.95
    assert rows[-1]["detected"] == 1  # M is never detected, not even at -inf
    # every row agrees with a direct score at its threshold
    for r in rows:
        s = score_fixed("g", tracks, truths, fps, threshold=r["threshold"], margin=3.0, gap_s=GAP)
        assert (r["detected"], r["fa_events"], r["false_frames"]) == (
            s.n_detected,
            s.fa_events,
            s.false_frames,
        )
        assert r["events_per_hour"] == pytest.approx(s.events_per_hour)
    # consecutive rows differ in detections or events; the row at -inf closes the curve
    assert rows[-1]["threshold"] == -math.inf
    assert all(
        (a["detected"], a["fa_events"]) != (b["detected"], b["fa_events"])
        for a, b in zip(rows, rows[1:], strict=False)
    )
    # the Pareto front: nothing with as few events detects more
    assert any(r["pareto"] for r in rows)
    for r in rows:
        if r["pareto"]:
            assert not any(o["fa_events"] <= r["fa_events"] and o["detected"] > r["detected"] for o in rows)
