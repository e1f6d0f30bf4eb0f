"""The fused alarms Greedy 1 ∨ single-frame and Greedy 1 ∨ Greedy 2 ∨ ISD ∨ single-frame (the detector's own
alarm; skysentry.evaluate.fusion) against a frame-by-frame simulation of their rules, hand-built cases, and the
report / CLI rows."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skysentry.errors import InvalidValueError
from skysentry.evaluate.dataset import Truth
from skysentry.evaluate.fixed import score_fixed
from skysentry.evaluate.fusion import (
    UNIONS,
    score_union,
    score_union_fixed,
    score_union_zfa,
    union_label,
    unions_for,
)
from skysentry.evaluate.report import fixed_scores, summary_markdown
from skysentry.evaluate.runner import (
    EvaluateConfig,
    Evaluation,
    StatisticsSet,
    evaluate_tracks,
    evaluation_from_statistics,
)
from skysentry.evaluate.zfa import RuleTrack

N = math.nan
FUSED = "greedy1|baseline"
PARTS = ("greedy1", "baseline")
ANY = "greedy1|greedy2|isd|baseline"
ANY_PARTS = ("greedy1", "greedy2", "isd", "baseline")
#: every rule's levels in the random data sets (a window mass, ζ, −log10 of the out-of-image mass, evidence)
LEVELS = {
    "greedy1": [0.1, 0.3, 0.5, 0.7, 0.9],
    "greedy2": [-0.2, 0.0, 0.2, 0.4],
    "isd": [0.5, 1.0, 2.0, 4.0],
    "baseline": [1.0, 2.0, 4.0, 8.0],
}


def _truth(present, x, rng=None):
    n = len(present)
    f = lambda v: np.array(v, dtype=float)  # noqa: E731
    xs = [x if p else N for p in present]
    return Truth(
        present=np.array(present, dtype=bool),
        x=f(xs),
        y=f(xs),
        w=f([N] * n),
        h=f([N] * n),
        range_m=f(rng if rng is not None else [N] * n),
    )


def _track(stat, on):
    """Peak at (5, 5) (the target's place in these truths) where ``on``, else at (30, 30)."""
    p = np.array([5.0 if o else 30.0 for o in on])
    return RuleTrack(stat=np.array(stat, float), row=p, col=p)


# Sequence A: the filter (Greedy 1) is slow but clean; the single-frame rule sees the target at frame 2
# and has an off-target peak of 4.0 at frame 0 (so its ZFA threshold is just above 4.0).
# Sequence B: only Greedy 1 sees the target (frame 4); its off-target peak of 0.6 at frame 1 sets its
# threshold. Sequence C: only the single-frame rule sees the target (frame 1, 9.0).
TRUTHS = {
    "A": _truth([1, 1, 1, 1, 1], 5.0, [3000, 2900, 2800, 2700, 2600]),
    "B": _truth([0, 0, 1, 1, 1], 5.0, [N, N, 2000, 1900, 1800]),
    "C": _truth([1, 1, 1], 5.0, [1000, 900, 800]),
}
TRACKS = {
    "A": {
        "greedy1": _track([0.1, 0.2, 0.3, 0.5, 0.9], [1, 1, 1, 1, 1]),
        "baseline": _track([4.0, 3.0, 6.0, 7.0, 8.0], [0, 1, 1, 1, 1]),
    },
    "B": {
        "greedy1": _track([0.1, 0.6, 0.2, 0.5, 0.8], [0, 0, 1, 1, 1]),
        "baseline": _track([1.0, 2.0, 3.0, 3.5, 3.9], [0, 0, 1, 1, 1]),
    },
    "C": {
        "greedy1": _track([0.3, 0.4, 0.5], [0, 0, 0]),
        "baseline": _track([2.0, 9.0, 1.0], [1, 1, 1]),
    },
}
FPS = {"A": 10.0, "B": 10.0, "C": 10.0}


def _frames(res):
    return {s.sequence: s.frame for s in res.sequences}


def test_fusion_by_hand_at_the_rules_zfa_thresholds():
    # Greedy 1's continuous ZFA threshold: just above 0.6 (B frame 1) — C's 0.5 off-target peaks are below
    # it; A crosses at frame 4 (0.9), B at frame 4 (0.8), C never. Single-frame's: just above 4.0 (A frame
    # 0); A crosses at frame 2 (6.0), B never (3.9), C at frame 1 (9.0).
    results = evaluate_tracks(TRACKS, TRUTHS, FPS, rules=PARTS, margin=1.0)
    u = score_union_zfa(FUSED, PARTS, results, TRACKS, TRUTHS, FPS, margin=1.0, view="continuous")
    assert _frames(results[("greedy1", "continuous")]) == {"A": 4, "B": 4, "C": None}
    assert _frames(results[("baseline", "continuous")]) == {"A": 2, "B": None, "C": 1}
    assert _frames(u) == {"A": 2, "B": 4, "C": 1}
    assert u.n_detected == 3 and u.fa_frames == 0
    assert [s.range_m for s in u.sequences] == [2800.0, 1800.0, 900.0]
    assert [s.latency_s for s in u.sequences] == [pytest.approx(0.2), pytest.approx(0.2), pytest.approx(0.1)]
    # the statistic reported is the declaring rule's (A: the single-frame rule's 6.0 at frame 2)
    assert [s.statistic for s in u.sequences] == [6.0, 0.8, 9.0]
    s = u.summary()
    assert math.isnan(s["zfa_threshold"]) and "Greedy 1 ≥ 0.6" in s["thresholds"]
    assert "Single-frame ≥ 4" in s["thresholds"] and "B frame 1" in s["zfa_set_by"]


def test_two_declarations_in_one_frame_one_wrong_are_a_detection_and_a_false_alarm():
    # at thresholds below the rules' ZFA thresholds: A frame 0 has Greedy 1 on target (0.1 ≥ 0.05) and the
    # single-frame off target (4.0 ≥ 3.5): one frame, two alarms, one on the target and one beside it
    th = {"greedy1": 0.05, "baseline": 3.5}
    tr = {"A": TRACKS["A"]}
    u = score_union(FUSED, PARTS, tr, {"A": TRUTHS["A"]}, FPS, th, margin=1.0, view="continuous")
    assert _frames(u) == {"A": 0} and u.fa_frames == 1
    assert u.sequences[0].statistic == 0.1  # the statistic of the rule declaring on the target
    f = score_union_fixed(FUSED, PARTS, tr, {"A": TRUTHS["A"]}, FPS, th, margin=1.0)
    assert f.sequences[0].frame == 0 and f.false_frames == 1 and f.fa_events == 1
    p = score_union(FUSED, PARTS, tr, {"A": TRUTHS["A"]}, FPS, th, margin=1.0, view="paper")
    assert _frames(p) == {"A": None}  # the first fused declaration (frame 0) has one beside: a miss


def _simulate(tracks, truths, th, margin, view, parts=PARTS):
    """The fused alarm of ``parts`` frame by frame (independent of fusion.py): per sequence the detection
    frame and the number of false-alarm frames."""
    det, fa = {}, 0
    for name, t in truths.items():
        det[name] = None
        for k in range(t.n_frames):
            decl = [tracks[name][p] for p in parts if tracks[name][p].stat[k] >= th[p]]
            if not decl:
                continue
            on = [
                bool(t.present[k]) and abs(tr.col[k] - t.x[k]) <= margin and abs(tr.row[k] - t.y[k]) <= margin
                for tr in decl
            ]
            if view == "paper":
                det[name] = k if all(on) else None
                fa += not all(on)
                break
            fa += not all(on)
            if any(on) and det[name] is None:
                det[name] = k
    return det, fa


@st.composite
def datasets(draw):
    tracks, truths, fps = {}, {}, {}
    for i in range(draw(st.integers(1, 4))):
        n = draw(st.integers(1, 10))
        pres = draw(st.lists(st.booleans(), min_size=n, max_size=n))
        seq = {}
        for p, levels in LEVELS.items():
            stat = draw(st.lists(st.sampled_from(levels), min_size=n, max_size=n))
            on = draw(st.lists(st.booleans(), min_size=n, max_size=n))
            seq[p] = _track(stat, on)
        tracks[f"s{i}"], truths[f"s{i}"], fps[f"s{i}"] = seq, _truth(pres, 5.0), 10.0
    return tracks, truths, fps


@settings(max_examples=200, deadline=None)
@given(datasets(), st.sampled_from(["paper", "continuous"]), st.sampled_from([FUSED, ANY]))
def test_fusion_at_zfa_has_no_false_alarm_and_detects_the_earlier_of_its_rules(ds, view, name):
    tracks, truths, fps = ds
    parts = UNIONS[name]
    results = evaluate_tracks(tracks, truths, fps, rules=ANY_PARTS, margin=1.0)
    u = score_union_zfa(name, parts, results, tracks, truths, fps, margin=1.0, view=view)
    th = {p: results[(p, view)].threshold for p in parts}
    det, fa = _simulate(tracks, truths, th, 1.0, view, parts)
    assert fa == 0 and u.fa_frames == 0
    assert _frames(u) == det
    # never fewer sequences, never later, than any of its rules
    for p in parts:
        for a, b in zip(u.sequences, results[(p, view)].sequences, strict=True):
            assert a.detected >= b.detected
            if b.detected:
                assert a.frame <= b.frame
    # continuous view: the tuple is the least zero-false-alarm point — lowering any threshold to a false
    # alarm's statistic (where there is one) brings a false alarm (in the paper view a rule's false alarm
    # after another's first declaration does not count, so the set can reach below the tuple)
    for p in parts if view == "continuous" else ():
        lim = results[(p, view)].limiting
        if lim is not None:
            lower = {**th, p: lim.statistic}
            assert _simulate(tracks, truths, lower, 1.0, view, parts)[1] > 0
    # the detector's alarm is never later than Greedy 1 ∨ single-frame at their zero-false-alarm points, in
    # either view (in the paper view each rule's first declaration is correct at its own threshold)
    if name == ANY:
        two = score_union_zfa(FUSED, PARTS, results, tracks, truths, fps, margin=1.0, view=view)
        for a, b in zip(u.sequences, two.sequences, strict=True):
            assert a.detected >= b.detected and (not b.detected or a.frame <= b.frame)


@settings(max_examples=100, deadline=None)
@given(
    datasets(),
    st.sampled_from([0.3, 0.5, 0.9]),
    st.sampled_from([2.0, 4.0, 8.0]),
    st.sampled_from([0.0, 0.3]),
    st.sampled_from([1.0, 3.0]),
    st.sampled_from([FUSED, ANY]),
)
def test_fixed_thresholds_against_the_simulation(ds, h1, h2, h3, h4, name):
    tracks, truths, fps = ds
    parts = UNIONS[name]
    th = {"greedy1": h1, "baseline": h2, "greedy2": h3, "isd": h4}
    f = score_union_fixed(name, parts, tracks, truths, fps, th, margin=1.0, gap_s=0.0)
    det, fa = _simulate(tracks, truths, th, 1.0, "continuous", parts)
    assert {s.sequence: s.frame for s in f.sequences} == det
    assert f.false_frames == fa
    # with no gap merged an event is a run of consecutive false-alarm frames; at most the rules' events summed
    per_rule = sum(
        score_fixed(p, {n: t[p] for n, t in tracks.items()}, truths, fps, threshold=th[p], margin=1.0, gap_s=0.0).fa_events
        for p in parts
    )
    assert f.fa_events <= per_rule
    # at any thresholds: every sequence one of its rules detects, no later
    for p in parts:
        one = score_fixed(p, {n: t[p] for n, t in tracks.items()}, truths, fps, threshold=th[p], margin=1.0)
        for a, b in zip(f.sequences, one.sequences, strict=True):
            assert a.detected >= b.detected and (not b.detected or a.frame <= b.frame)
    want = {"greedy1": f"Greedy 1 ≥ {h1:g}", "greedy2": f"Greedy 2 ≥ {h3:g}", "isd": f"ISD ≥ {h4:g}", "baseline": f"Single-frame ≥ {h2:g}"}
    assert f.summary()["thresholds"] == " ∨ ".join(want[p] for p in parts)


def test_bad_inputs_are_typed_errors():
    with pytest.raises(InvalidValueError, match="no threshold for its rule 'baseline'"):
        score_union(FUSED, PARTS, TRACKS, TRUTHS, FPS, {"greedy1": 0.5}, margin=1.0, view="continuous")
    with pytest.raises(InvalidValueError, match="threshold of 'greedy1' must be a number"):
        score_union(FUSED, PARTS, TRACKS, TRUTHS, FPS, {"greedy1": N, "baseline": 1.0}, margin=1.0, view="paper")
    with pytest.raises(InvalidValueError, match="view must be one of"):
        score_union(FUSED, PARTS, TRACKS, TRUTHS, FPS, {"greedy1": 1, "baseline": 1}, margin=1.0, view="x")
    with pytest.raises(InvalidValueError, match="needs at least one rule"):
        score_union(FUSED, (), TRACKS, TRUTHS, FPS, {}, margin=1.0, view="paper")
    ok = {"greedy1": 0.5, "baseline": 1.0}
    with pytest.raises(InvalidValueError, match=r"tracks\['A'\]: no track of the rule 'baseline'"):
        score_union(FUSED, PARTS, {"A": {"greedy1": TRACKS["A"]["greedy1"]}}, TRUTHS, FPS, ok, margin=1.0, view="paper")
    with pytest.raises(InvalidValueError, match="truths: no truth for sequence 'A'"):
        score_union_fixed(FUSED, PARTS, TRACKS, {}, FPS, ok, margin=1.0)
    with pytest.raises(InvalidValueError, match=r"fps\['A'\]: must be a finite number > 0"):
        score_union_fixed(FUSED, PARTS, TRACKS, TRUTHS, {**FPS, "A": 0.0}, ok, margin=1.0)
    with pytest.raises(InvalidValueError, match="margin: must be a finite number >= 0"):
        score_union(FUSED, PARTS, TRACKS, TRUTHS, FPS, ok, margin=-1.0, view="paper")
    with pytest.raises(InvalidValueError, match="tracks: expected a mapping"):
        score_union_fixed(FUSED, PARTS, [TRACKS], TRUTHS, FPS, ok, margin=1.0)
    # numpy scalars are the numbers they hold
    f32 = score_union_fixed(FUSED, PARTS, TRACKS, TRUTHS, FPS, {"greedy1": np.float32(0.7), "baseline": np.int64(5)}, margin=1.0)
    assert f32.parts == (("greedy1", float(np.float32(0.7))), ("baseline", 5.0))
    results = evaluate_tracks(TRACKS, TRUTHS, FPS, rules=("greedy1",), margin=1.0)
    with pytest.raises(InvalidValueError, match="baseline not scored in the paper view"):
        score_union_zfa(FUSED, PARTS, results, TRACKS, TRUTHS, FPS, margin=1.0, view="paper")


def test_only_fusions_whose_rules_are_all_scored():
    assert unions_for(("greedy1", "greedy2", "isd", "baseline")) == {FUSED: PARTS, ANY: ANY_PARTS}
    assert unions_for(("greedy1", "baseline")) == {FUSED: PARTS}
    assert unions_for(("greedy1", "greedy2")) == {}
    assert set(UNIONS) == {FUSED, ANY} and union_label(FUSED) == "Greedy 1 ∨ Single-frame"
    assert union_label(ANY) == "Greedy 1 ∨ Greedy 2 ∨ ISD ∨ Single-frame"


def test_the_detectors_alarm_is_every_rule_of_the_shipped_thresholds():
    # the fused alarm named the detector's is the set of rules the real profile declares at the shipped
    # thresholds (a declaration of any rule with a threshold raises the detector's alarm)
    from skysentry.detect.config import real_thresholds

    # (the detector's key of the ISD threshold, −log10 of the out-of-image mass, is ``isd_log10``)
    assert {"isd" if k == "isd_log10" else k for k in real_thresholds()} == set(ANY_PARTS)


def _evaluation(rules=PARTS) -> Evaluation:
    st_ = StatisticsSet(tracks=TRACKS, truths=TRUTHS, fps=FPS)
    return evaluation_from_statistics(st_, EvaluateConfig(rules=rules, margin=1.0))


def test_evaluation_reports_the_fused_alarm_in_every_table(tmp_path):
    from skysentry.evaluate.report import _per_sequence_markdown, _write_csv

    ev = _evaluation()
    assert set(ev.unions) == {(FUSED, "paper"), (FUSED, "continuous")}
    md = summary_markdown(ev)
    row = next(line for line in md.splitlines() if line.startswith("| Greedy 1 ∨ Single-frame") and "3/3" in line)
    assert "Greedy 1 ≥ 0.6" in row
    assert "Greedy 1 ∨ Single-frame frame / range (m)" in _per_sequence_markdown(ev, "continuous")
    _write_csv(tmp_path / "s.csv", ev.summary_rows())
    with open(tmp_path / "s.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    fused = [r for r in rows if r["rule"] == FUSED]
    assert len(fused) == 2 and fused[0]["detected"] == "3" and fused[0]["zfa_threshold"] == ""
    assert rows[0]["thresholds"] == ""  # a rule's row leaves the fused alarm's column empty
    seq = [r for r in ev.sequence_rows() if r["rule"] == FUSED and r["view"] == "continuous"]
    assert [r["frame"] for r in seq] == [2, 4, 1]
    # without the single-frame rule there is no fused alarm
    assert _evaluation(("greedy1",)).unions == {}


def test_fixed_scores_add_the_fused_alarm():
    ev = _evaluation()
    fx = fixed_scores(ev, {"greedy1": 0.7, "baseline": 5.0}, margin=1.0, gap_s=1.0)
    assert list(fx) == ["greedy1", "baseline", FUSED]
    assert {s.sequence: s.frame for s in fx[FUSED].sequences} == {"A": 2, "B": 4, "C": 1}
    assert fx[FUSED].fa_events == 0
    assert list(fixed_scores(ev, {"greedy1": 0.7}, margin=1.0, gap_s=1.0)) == ["greedy1"]


def test_aot_confidence_of_the_single_frame_rule_is_monotone_in_the_evidence():
    from skysentry.onboard.aot import aot_score

    s = [aot_score("baseline", v) for v in (0.0, 1.0, 3.0, 53.9, 1e3, math.inf)]
    assert s == sorted(s) and all(0 < x < 1 for x in s) and s[1] == pytest.approx(0.5)
    assert s[3] < s[4] < 1 - 1e-6 + 1e-12  # not clipped flat at the shipped threshold's evidence
    assert aot_score("baseline", N) == pytest.approx(1e-6)


def test_cross_validation_holds_out_the_fused_alarm_at_each_folds_thresholds():
    from skysentry.evaluate.folds import cross_validate

    cv = cross_validate(TRACKS, TRUTHS, FPS, PARTS, far=0.0, folds=3, seed=0, margin=1.0, gap_s=0.0)
    rows = cv["per_fold"][FUSED]
    assert [r["fold"] for r in rows] == [0, 1, 2]
    detected = 0
    for i, test in enumerate(cv["assignment"]):
        th = {p: cv["per_fold"][p][i]["threshold"] for p in PARTS}
        assert rows[i]["thresholds"] == th
        det, _ = _simulate({n: TRACKS[n] for n in test}, {n: TRUTHS[n] for n in test}, th, 1.0, "continuous")
        assert rows[i]["detected"] == sum(k is not None for k in det.values())
        assert rows[i]["fa_events"] <= sum(cv["per_fold"][p][i]["fa_events"] for p in PARTS)
        detected += rows[i]["detected"]
    ho = cv["held_out"][FUSED]
    assert ho["detected"] == detected and ho["targets"] == 3
    assert ho["detected"] >= max(cv["held_out"][p]["detected"] for p in PARTS)


def test_evaluation_of_every_rule_reports_the_detectors_alarm(tmp_path):
    from skysentry.evaluate.report import write_report

    # Greedy 2 as Greedy 1 one frame later; the ISD sees sequence B at frame 2, before Greedy 1 (frame 4)
    tracks = {
        n: {
            **t,
            "greedy2": RuleTrack(stat=np.r_[0.0, t["greedy1"].stat[:-1]], row=t["greedy1"].row, col=t["greedy1"].col),
            "isd": _track([0.0, 0.0, 3.0, 3.0, 3.0] if n == "B" else [0.0] * len(t["greedy1"].stat), [1] * len(t["greedy1"].stat)),
        }
        for n, t in TRACKS.items()
    }
    st_ = StatisticsSet(tracks=tracks, truths=TRUTHS, fps=FPS)
    ev = evaluation_from_statistics(st_, EvaluateConfig(rules=ANY_PARTS, margin=1.0))
    assert set(ev.unions) == {(u, v) for u in (FUSED, ANY) for v in ("paper", "continuous")}
    four = {s.sequence: s.frame for s in ev.unions[(ANY, "continuous")].sequences}
    two = {s.sequence: s.frame for s in ev.unions[(FUSED, "continuous")].sequences}
    assert two == {"A": 2, "B": 4, "C": 1} and four == {"A": 2, "B": 2, "C": 1}
    cfg = EvaluateConfig(rules=ANY_PARTS, margin=1.0)
    write_report(ev, cfg, tmp_path)
    md = (tmp_path / "summary.md").read_text()
    assert sum(line.startswith("| Greedy 1 ∨ Greedy 2 ∨ ISD ∨ Single-frame |") for line in md.splitlines()) == 2
    with open(tmp_path / "per_sequence.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["rule"] == ANY and r["view"] == "continuous"]
    assert [r["frame"] for r in rows] == ["2", "2", "1"]
    assert (tmp_path / "fig6.png").stat().st_size > 0
