"""ZFA thresholds and ranges on hand-built statistic tables with answers worked out by hand."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from skysentry.errors import InvalidValueError, ShapeError
from skysentry.evaluate.dataset import Truth
from skysentry.evaluate.runner import evaluate_tracks
from skysentry.evaluate.zfa import (
    RuleTrack,
    correct_frames,
    limiting_false_alarm,
    score_rule,
    zfa_threshold,
)


def _truth(present, x, y, w, h, rng):
    f = lambda v: np.array(v, dtype=float)  # noqa: E731
    return Truth(present=np.array(present, dtype=bool), x=f(x), y=f(y), w=f(w), h=f(h), range_m=f(rng))


def _track(stat, rows, cols):
    return RuleTrack(stat=np.array(stat, float), row=np.array(rows, float), col=np.array(cols, float))


N = math.nan
# Sequence A: target enters at frame 3 at (x=10, y=20), box 2x2, ranges 3000/2900/2800.
TA = _truth(
    [0, 0, 0, 1, 1, 1],
    [N, N, N, 10, 10, 10],
    [N, N, N, 20, 20, 20],
    [N, N, N, 2, 2, 2],
    [N, N, N, 2, 2, 2],
    [N, N, N, 3000, 2900, 2800],
)
A = _track([0.1, 0.5, 0.2, 0.3, 0.6, 0.9], [5, 7, 9, 20, 21, 20], [5, 7, 9, 10, 11, 10])
# Sequence C: target present throughout at (5, 5), w/h blank; frame 2's peak is elsewhere (a false
# alarm in continuous operation, but never a *first* declaration because 0.75 < 0.8 came before it).
TC = _truth([1, 1, 1, 1], [5, 5, 5, 5], [5, 5, 5, 5], [N] * 4, [N] * 4, [1000, 900, 800, 700])
C = _track([0.3, 0.8, 0.75, 0.95], [5, 5, 40, 5], [5, 5, 40, 5])
TRUTHS = {"A": TA, "C": TC}
TRACKS = {"A": A, "C": C}
FPS = {"A": 10.0, "C": 10.0}


def test_correct_frames_uses_box_and_margin():
    c = correct_frames(A, TA, margin=0.0)
    # frame 4 peak (21, 11) is 1 px off-centre: inside the 2x2 box grown by 0 (|d| <= 1)
    assert c.tolist() == [False, False, False, True, True, True]
    far = _track([1.0] * 6, [20] * 6, [14] * 6)  # 4 px right of centre
    assert correct_frames(far, TA, margin=3.0)[3:].all()  # 4 <= 1 + 3
    assert not correct_frames(far, TA, margin=2.9)[3:].any()


def test_continuous_threshold_is_just_above_largest_false_alarm():
    h = zfa_threshold(TRACKS, TRUTHS, 0.0, "continuous")
    assert h > 0.75 and h == np.nextafter(0.75, np.inf)


def test_paper_threshold_counts_only_possible_first_declarations():
    h = zfa_threshold(TRACKS, TRUTHS, 0.0, "paper")
    assert h == np.nextafter(0.5, np.inf)


def test_limiting_false_alarm_names_where_the_threshold_comes_from():
    # continuous: the worst incorrect frame is C frame 2 (0.75 at (40, 40), target present)
    lim = limiting_false_alarm(TRACKS, TRUTHS, 0.0, "continuous")
    assert (lim.sequence, lim.frame, lim.statistic, lim.row, lim.col) == ("C", 2, 0.75, 40, 40)
    assert lim.target_present and "beside target" in lim.label()
    # paper: A frame 1 (0.5, no target yet) — C frame 2 is not a possible first declaration
    lim = limiting_false_alarm(TRACKS, TRUTHS, 0.0, "paper")
    assert (lim.sequence, lim.frame, lim.statistic, lim.target_present) == ("A", 1, 0.5, False)
    r = score_rule("greedy1", TRACKS, TRUTHS, FPS, margin=0.0, view="paper")
    assert r.limiting == lim and r.summary()["zfa_set_by"] == "A frame 1 (7, 7), no target"
    assert r.threshold == np.nextafter(lim.statistic, np.inf)
    # a given threshold is not set by a false alarm
    assert score_rule("g", TRACKS, TRUTHS, FPS, margin=0.0, view="paper", threshold=0.9).limiting is None
    t = _truth([1, 1], [5, 5], [5, 5], [N, N], [N, N], [N, N])
    assert limiting_false_alarm({"s": _track([0.1, 0.2], [5, 5], [5, 5])}, {"s": t}, 1.0, "paper") is None


def test_paper_view_ranges_and_summary():
    r = score_rule("greedy1", TRACKS, TRUTHS, FPS, margin=0.0, view="paper")
    by = {s.sequence: s for s in r.sequences}
    assert (by["A"].frame, by["A"].range_m, by["A"].latency_frames) == (4, 2900.0, 1)
    assert (by["C"].frame, by["C"].range_m, by["C"].latency_frames) == (1, 900.0, 1)
    assert by["A"].latency_s == pytest.approx(0.1)
    assert r.detection_rate == 1.0
    assert r.mean_range_m == pytest.approx(1900.0)
    assert r.se_range_m == pytest.approx(1000.0)  # std([2900, 900], ddof=1) / sqrt(2)


def test_continuous_view_detects_later():
    r = score_rule("greedy1", TRACKS, TRUTHS, FPS, margin=0.0, view="continuous")
    by = {s.sequence: s for s in r.sequences}
    assert (by["A"].frame, by["A"].range_m) == (5, 2800.0)
    assert (by["C"].frame, by["C"].range_m) == (1, 900.0)


def test_threshold_just_below_zfa_gives_a_false_alarm():
    # property of the definition: at the previous float the worst false alarm declares
    h = zfa_threshold(TRACKS, TRUTHS, 0.0, "paper")
    r = score_rule(
        "greedy1", TRACKS, TRUTHS, FPS, margin=0.0, view="paper", threshold=np.nextafter(h, -np.inf)
    )
    assert not {s.sequence: s for s in r.sequences}[
        "A"
    ].detected  # its first declaration is the FA at frame 1


def test_no_false_alarm_candidates_gives_minus_inf():
    t = _truth([1, 1], [5, 5], [5, 5], [N, N], [N, N], [N, N])
    tr = _track([0.1, 0.2], [5, 5], [5, 5])
    assert zfa_threshold({"s": tr}, {"s": t}, 1.0, "continuous") == -math.inf
    r = score_rule("x", {"s": tr}, {"s": t}, {"s": 1.0}, margin=1.0, view="paper")
    assert r.sequences[0].frame == 0 and r.sequences[0].range_m is None
    assert math.isnan(r.mean_range_m)


def test_missed_when_target_never_beats_clutter():
    t = _truth([0, 1, 1], [N, 5, 5], [N, 5, 5], [N, 1, 1], [N, 1, 1], [N, 500, 400])
    tr = _track([0.9, 0.5, 0.6], [0, 5, 5], [0, 5, 5])
    r = score_rule("x", {"s": tr}, {"s": t}, {"s": 1.0}, margin=0.0, view="paper")
    assert r.threshold > 0.9 and not r.sequences[0].detected and r.detection_rate == 0.0


def test_nan_statistics_never_declare():
    t = _truth([0, 1], [N, 5], [N, 5], [N, N], [N, N], [N, 10])
    tr = _track([N, 0.4], [-1, 5], [-1, 5])
    assert zfa_threshold({"s": tr}, {"s": t}, 0.0, "paper") == -math.inf


def test_evaluate_tracks_scores_every_rule_in_both_views():
    tracks = {n: {"greedy1": TRACKS[n], "greedy2": TRACKS[n]} for n in TRACKS}
    res = evaluate_tracks(tracks, TRUTHS, FPS, rules=("greedy1", "greedy2"), margin=0.0)
    assert set(res) == {(r, v) for r in ("greedy1", "greedy2") for v in ("paper", "continuous")}


def test_bad_inputs():
    with pytest.raises(InvalidValueError, match="margin"):
        correct_frames(A, TA, margin=-1.0)
    with pytest.raises(ShapeError):
        correct_frames(A, TC, margin=0.0)
    with pytest.raises(InvalidValueError, match="view"):
        zfa_threshold(TRACKS, TRUTHS, 0.0, "sometimes")
    with pytest.raises(ShapeError):
        RuleTrack(stat=np.zeros(3), row=np.zeros(2), col=np.zeros(3))


def test_scoring_inputs_checked_before_any_work():
    """A frame rate of 0 ended in ZeroDivisionError, a missing truth in KeyError, a NaN threshold gave
    a summary with `zfa_threshold: nan`: each is now an InvalidValueError naming the argument. So in
    zfa_threshold, where a margin of None or '2' was a TypeError, a missing truth a KeyError and a
    list of tracks an AttributeError."""
    from skysentry.evaluate.calibrate import calibrate_rule

    name = next(iter(TRACKS))
    cases = [
        (dict(fps={**FPS, name: 0.0}), "fps"),
        (dict(fps={k: v for k, v in FPS.items() if k != name}), "fps: no frame rate"),
        (dict(truths={k: v for k, v in TRUTHS.items() if k != name}), "truths: no truth"),
        (dict(truths={**TRUTHS, name: None}), f"truths[{name!r}]: expected a Truth, got NoneType"),
        (dict(tracks=list(TRACKS.values())), "tracks: expected a mapping of sequence names, got list"),
        (dict(tracks={**TRACKS, name: [0.1, 0.2]}), f"tracks[{name!r}]: expected a RuleTrack, got list"),
        (dict(margin=float("nan")), "margin"),
        (dict(margin="2"), "margin"),
        (dict(margin=None), "margin"),
        (dict(threshold=float("nan")), "threshold"),
    ]
    for over, needle in cases:
        kw = {"tracks": TRACKS, "truths": TRUTHS, "fps": FPS, "margin": 0.0, **over}
        with pytest.raises(InvalidValueError, match=re.escape(needle)):
            score_rule("greedy1", kw.pop("tracks"), kw.pop("truths"), kw.pop("fps"), view="paper", **kw)
        if "threshold" not in over:
            kw = {"tracks": TRACKS, "truths": TRUTHS, "fps": FPS, "margin": 0.0, **over}
            with pytest.raises(InvalidValueError, match=re.escape(needle)):
                calibrate_rule("greedy1", kw.pop("tracks"), kw.pop("truths"), kw.pop("fps"), far=1.0, **kw)
        if "threshold" not in over and "fps" not in over:
            kw = {"tracks": TRACKS, "truths": TRUTHS, "margin": 0.0, **over}
            with pytest.raises(InvalidValueError, match=re.escape(needle)):
                zfa_threshold(kw["tracks"], kw["truths"], kw["margin"], "paper")
    with pytest.raises(InvalidValueError, match="margin"):
        correct_frames(A, TA, margin=None)  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="expected a RuleTrack and a Truth, got RuleTrack, NoneType"):
        correct_frames(A, None, margin=0.0)  # type: ignore[arg-type]


def test_a_frame_that_can_declare_needs_its_peak_pixel():
    """A NaN row where the statistic is a number was a ValueError (int(nan)) from zfa_threshold; a NaN
    row where the statistic is NaN (no declaration possible) stays allowed."""
    with pytest.raises(InvalidValueError, match="RuleTrack: row must be finite where stat is not NaN"):
        _track([0.1, 0.5], [N, N], [N, N])
    with pytest.raises(InvalidValueError, match="RuleTrack: col must be finite where stat is not NaN, got inf at frame 1"):
        _track([N, math.inf], [1, 1], [N, math.inf])
    t = _track([N, 0.5], [N, 3], [N, 4])
    assert correct_frames(t, _truth([1, 1], [4, 4], [3, 3], [N, N], [N, N], [1, 1]), 0.0).tolist() == [False, True]


def test_numpy_scalars_are_the_numbers_they_hold():
    """An np.float32 frame rate made np.float32 latencies (json could not write them); np.complex128
    passed the check (np.number) with a ComplexWarning; np.bool_ was a margin."""
    import json

    want = score_rule("greedy1", TRACKS, TRUTHS, FPS, margin=0.0, view="paper")
    got = score_rule(
        "greedy1",
        TRACKS,
        TRUTHS,
        {k: np.float32(v) for k, v in FPS.items()},
        margin=np.float32(0.0),
        view="paper",
    )
    assert got == want
    assert all(type(s.latency_s) is float for s in got.sequences if s.latency_s is not None)
    json.dumps([s.to_dict() for s in got.sequences])
    at = score_rule(
        "greedy1", TRACKS, TRUTHS, FPS, margin=np.int64(0), view="paper", threshold=np.float32(0.5)
    )
    assert at.threshold == 0.5 and type(at.threshold) is float
    for over, needle in (
        (dict(fps={**FPS, "A": np.complex128(10.0)}), "fps"),
        (dict(margin=np.bool_(True)), "margin"),
    ):
        kw = {"fps": FPS, "margin": 0.0, **over}
        with pytest.raises(InvalidValueError, match=needle):
            score_rule("greedy1", TRACKS, TRUTHS, kw.pop("fps"), view="paper", **kw)


def test_on_target_fraction():
    r = score_rule("greedy1", TRACKS, TRUTHS, FPS, margin=0.0, view="paper")
    # A: frames 3, 4, 5 correct (3 of 3 present); C: frames 0, 1, 3 correct (3 of 4)
    assert r.on_target == pytest.approx(6 / 7)


# -- property: the ZFA threshold against a brute-force simulation of the rule --------------------------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _brute_false_alarms(tracks, truths, h, margin, view):
    """Count false alarms by running the rule frame by frame at threshold h (independent of zfa.py)."""
    n_fa = 0
    for name, tr in tracks.items():
        t = truths[name]
        for k in range(len(tr.stat)):
            s = tr.stat[k]
            if not (s >= h):
                continue
            ok = (
                bool(t.present[k])
                and abs(tr.col[k] - t.x[k]) <= (0 if math.isnan(t.w[k]) else t.w[k] / 2) + margin
            )
            ok = ok and abs(tr.row[k] - t.y[k]) <= (0 if math.isnan(t.h[k]) else t.h[k] / 2) + margin
            n_fa += not ok
            if view == "paper":
                break  # only the first declaration counts
    return n_fa


@st.composite
def datasets(draw):
    tracks, truths = {}, {}
    for i in range(draw(st.integers(1, 3))):
        n = draw(st.integers(1, 12))
        stat = draw(st.lists(st.sampled_from([0.1, 0.2, 0.3, 0.5, 0.7, 0.9]), min_size=n, max_size=n))
        pres = draw(st.lists(st.booleans(), min_size=n, max_size=n))
        on = draw(st.lists(st.booleans(), min_size=n, max_size=n))  # peak on the target?
        x = [5.0 if p else N for p in pres]
        tracks[f"s{i}"] = _track(stat, [5 if o else 30 for o in on], [5 if o else 30 for o in on])
        truths[f"s{i}"] = _truth(pres, x, x, [N] * n, [N] * n, [100.0 * (n - k) for k in range(n)])
    return tracks, truths


@settings(max_examples=200, deadline=None)
@given(datasets(), st.sampled_from(["paper", "continuous"]))
def test_zfa_threshold_is_the_lowest_upward_closed_zero_false_alarm_threshold(ds, view):
    tracks, truths = ds
    h = zfa_threshold(tracks, truths, 1.0, view)
    levels = sorted({float(s) for tr in tracks.values() for s in tr.stat})
    for g in [h, *[v for v in levels if v >= h]]:
        assert _brute_false_alarms(tracks, truths, g, 1.0, view) == 0
    if math.isfinite(h):
        assert _brute_false_alarms(tracks, truths, float(np.nextafter(h, -np.inf)), 1.0, view) > 0


def test_paired_difference_between_rules():
    from skysentry.evaluate.report import paired_difference, paired_lines
    from skysentry.evaluate.runner import Evaluation

    # 'greedy2' declares A at frame 3 (3000 m) and C at frame 0 (1000 m); 'greedy1' (= the A/C tracks)
    # declares A at frame 4 (2900 m) and C at frame 1 (900 m): +100 m on both, paired SE 0
    g2 = {
        "A": _track([0.1, 0.2, 0.1, 0.95, 0.96, 0.97], [5, 7, 9, 20, 21, 20], [5, 7, 9, 10, 11, 10]),
        "C": _track([0.9, 0.8, 0.1, 0.95], [5, 5, 40, 5], [5, 5, 40, 5]),
    }
    tracks = {n: {"greedy1": TRACKS[n], "greedy2": g2[n]} for n in TRACKS}
    res = evaluate_tracks(tracks, TRUTHS, FPS, rules=("greedy1", "greedy2"), margin=0.0)
    ev = Evaluation(results=res, truths=TRUTHS, tracks=tracks, fps=FPS)
    p = paired_difference(ev, "greedy2", "greedy1", "paper")
    assert p == {"n": 2.0, "mean_m": 100.0, "se_m": 0.0, "n_earlier": 2.0}
    assert paired_difference(ev, "greedy2", "isd", "paper") is None  # isd not scored
    (line,) = paired_lines(ev, "paper")
    assert line.startswith("Greedy 2 − Greedy 1 on the 2 sequence(s) both detect: +100 ± 0 m")


def test_fig5_uses_a_symlog_axis_for_a_threshold_far_below_the_statistic(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from skysentry.evaluate.report import fig5
    from skysentry.evaluate.runner import Evaluation

    # 'greedy2' with a false alarm of 1e-6 before a target statistic of 0.5: ZFA h ≈ 1e-6
    tiny = {
        "A": _track([1e-6, 1e-7, 1e-7, 0.5, 0.6, 0.7], [5, 7, 9, 20, 21, 20], [5, 7, 9, 10, 11, 10]),
        "C": _track([0.3, 0.8, 0.75, 0.95], [5, 5, 40, 5], [5, 5, 40, 5]),
    }
    tracks = {n: {"greedy1": TRACKS[n], "greedy2": tiny[n]} for n in TRACKS}
    res = evaluate_tracks(tracks, TRUTHS, FPS, rules=("greedy1", "greedy2"), margin=0.0)
    assert res[("greedy2", "paper")].threshold == np.nextafter(1e-6, np.inf)
    seen = {}
    real_savefig = Figure.savefig

    def spy(self, *args, **kwargs):
        seen["scales"] = [ax.get_yscale() for ax in self.axes]
        return real_savefig(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    fig5(Evaluation(results=res, truths=TRUTHS, tracks=tracks, fps=FPS), "A", tmp_path / "f5.png")
    assert seen["scales"] == ["linear", "symlog"]
    assert (tmp_path / "f5.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
