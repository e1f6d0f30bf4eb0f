"""OR-fusion of rules: one alarm that declares when any of its rules declares, each at its own threshold.

A detector flown on an aircraft raises one alarm, and nothing obliges that alarm to come from a single
test statistic. The temporal rules (Greedy 1 on the filter's window mass) integrate a dim target over
frames; the single-frame rule on the same noise-normalised evidence (confirmed 2 of 3) answers at once to
a target that appears strongly — on ``paper15`` every intruder appears at frame 180 in one step, and the
single-frame rule sees it tens of frames before the filter has concentrated its mass (docs/evaluation.md,
"`paper15` under the real-video profile"). The fusion **Greedy 1 ∨ single-frame** declares at frame ``k``
when ``G1_k ≥ h_G1`` or ``SF_k ≥ h_SF``, at the peak of each declaring rule (any number of rules
fuse the same way).

Scoring (the protocols of :mod:`skysentry.evaluate.zfa` and :mod:`skysentry.evaluate.fixed` applied to
the fused alarm):

* a fused frame **detects** the target when a rule declaring in it declares at a peak inside the
  grown truth box, and is a **false alarm** when one of them declares outside it (two declarations in
  one frame, one on the target and one beside it, are both: the pilot sees both alarms). In the paper
  view, where the first declaration of a sequence decides, that first fused frame must have every
  declaring peak on the target;
* **zero false alarms.** In the continuous view the thresholds for which the fusion has no false alarm
  over a data set are exactly those for which each of its rules has none: the set is a product of
  half-lines, and its least element is the tuple of the rules' own ZFA thresholds. In the paper view
  that tuple is zero-false-alarm too (at those thresholds the first declaration of each rule is correct,
  so the first fused declaration — the earliest of theirs — is too), but not always the least such point
  (a rule's false alarm after another's first declaration does not count there). The fusion is scored
  at that tuple in both views, so at ZFA it detects every sequence that one of its rules detects, at the
  earliest of their frames: **never fewer sequences, never later, than its best rule** — on any data
  set, not only the one a threshold was read off;
* **fixed thresholds** (a thresholds file): each rule at its calibrated threshold; false-alarm events are
  the runs of fused false-alarm frames (gaps merged as for one rule), so the fused rate is at most the sum
  of the rules' rates. A user who must hold a total rate R calibrates each of n rules at R / n.

Two fusions are scored (:data:`UNIONS`): **Greedy 1 ∨ single-frame**, the filter's best rule with the
rule that complements it, and **Greedy 1 ∨ Greedy 2 ∨ ISD ∨ single-frame**, the alarm the real-profile
detector actually raises with the shipped thresholds (a declaration of any rule that has a threshold).
The second can only be earlier than the first at its zero-false-alarm point (the same argument, over
four half-lines) and, at fixed thresholds, pays for it in false-alarm exposure: the union of four rules'
events. For the paper profile the single-frame statistic is the evaluator's baseline (the morphology
maximum), not a detector rule, so both rows are views of the evaluator there, not its detector's alarm.

There is no single fused statistic (the rules' scales differ: a window mass near 1 and an evidence in
noise levels), so the fusion has no operating curve of its own and no threshold in a thresholds file:
its thresholds are its rules'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from .._numbers import real_number
from ..errors import InvalidValueError
from .dataset import Truth
from .events import DEFAULT_GAP_S, count_events, gap_frames
from .fixed import FixedResult, FixedSequenceScore, detection_timing
from .rules import rule_label
from .zfa import VIEWS, RuleTrack, SequenceScore, ZfaResult, check_scoring_inputs, correct_frames

__all__ = [
    "UNIONS",
    "UnionFixedResult",
    "UnionZfaResult",
    "union_label",
    "union_thresholds_label",
    "score_union",
    "score_union_fixed",
    "score_union_zfa",
    "unions_for",
    "with_unions",
]

#: The fused alarms the evaluator scores when all their rules are scored: name → rules. The last is the
#: real-profile detector's own alarm with the shipped thresholds, which hold every rule: a declaration of
#: any of them raises it (docs/detection.md); the first is its two complementary rules alone.
UNIONS: dict[str, tuple[str, ...]] = {
    "greedy1|baseline": ("greedy1", "baseline"),
    "greedy1|greedy2|isd|baseline": ("greedy1", "greedy2", "isd", "baseline"),
}


def union_label(name: str) -> str:
    """``Greedy 1 ∨ Single-frame`` for ``greedy1|baseline``."""
    return " ∨ ".join(rule_label(r) for r in UNIONS.get(name, tuple(name.split("|"))))


def union_thresholds_label(thresholds: Sequence[tuple[str, float]]) -> str:
    """``Greedy 1 ≥ 0.999899 ∨ Single-frame ≥ 53.9025``."""
    return " ∨ ".join(f"{rule_label(r)} ≥ {h:.6g}" for r, h in thresholds)


def unions_for(rules: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """The fusions of :data:`UNIONS` whose rules are all in ``rules``."""
    return {name: parts for name, parts in UNIONS.items() if all(p in rules for p in parts)}


@dataclass(frozen=True)
class _SeqFusion:
    """One sequence under the fused alarm: the fused declaration frames, those with a declaration on the
    target (and which rule made the first of them), and those with a declaration beside it."""

    declared: np.ndarray  # bool per frame
    hit: np.ndarray  # bool per frame: some declaring rule on the target
    wrong: np.ndarray  # bool per frame: some declaring rule off the target
    hit_rule: np.ndarray  # int per frame: index of the first rule declaring on the target (−1 where none)


def _fuse(tracks: Sequence[RuleTrack], thresholds: Sequence[float], truth: Truth, margin: float) -> _SeqFusion:
    n = truth.n_frames
    declared = np.zeros(n, bool)
    hit = np.zeros(n, bool)
    wrong = np.zeros(n, bool)
    first = np.full(n, -1, np.int64)
    for i, (tr, h) in enumerate(zip(tracks, thresholds, strict=True)):
        with np.errstate(invalid="ignore"):
            d = tr.stat >= h  # NaN never declares
        ok = d & correct_frames(tr, truth, margin)
        wrong |= d & ~ok
        first[(first < 0) & ok] = i
        hit |= ok
        declared |= d
    return _SeqFusion(declared, hit, wrong, first)


def _check_parts(
    name: str,
    parts: Sequence[str],
    thresholds: Mapping[str, float],
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    margin: float,
) -> tuple[list[float], dict[str, float], float]:
    """The thresholds of ``parts`` as floats, the frame rates and the margin, after the checks every
    scoring function makes (:func:`~skysentry.evaluate.zfa.check_scoring_inputs`, for each rule's
    tracks): typed errors naming the argument, before any work."""
    if not parts:
        raise InvalidValueError(f"{name}: a fusion needs at least one rule")
    if not isinstance(thresholds, Mapping):
        raise InvalidValueError(f"{name}: thresholds must be a mapping rule → threshold")
    hs = []
    for p in parts:
        if p not in thresholds:
            raise InvalidValueError(f"{name}: no threshold for its rule {p!r}")
        h = real_number(thresholds[p])
        if h is None or math.isnan(h):
            raise InvalidValueError(
                f"{name}: threshold of {p!r} must be a number (±inf allowed), got {thresholds[p]!r}"
            )
        hs.append(h)
    if not isinstance(tracks, Mapping):
        raise InvalidValueError(f"tracks: expected a mapping of sequence names, got {type(tracks).__name__}")
    rates: dict[str, float] = {}
    for p in parts:
        bad = [s for s, t in tracks.items() if not isinstance(t, Mapping) or p not in t]
        if bad:
            raise InvalidValueError(f"tracks[{bad[0]!r}]: no track of the rule {p!r}")
        rates, margin = check_scoring_inputs({s: t[p] for s, t in tracks.items()}, truths, fps, margin=margin)
    return hs, rates, margin


@dataclass(frozen=True)
class UnionZfaResult(ZfaResult):
    """A fused alarm in one view: its rules and the threshold of each (``threshold`` is NaN: there is
    no single one); ``set_by`` the false alarms that set the rules' ZFA thresholds."""

    parts: tuple[tuple[str, float], ...] = ()
    set_by: tuple[str, ...] = ()
    fa_frames: int = 0

    def summary(self) -> dict[str, object]:
        d = super().summary()
        d["zfa_threshold"] = math.nan
        d["thresholds"] = union_thresholds_label(self.parts)
        d["zfa_set_by"] = "; ".join(self.set_by)
        d["false_frames"] = self.fa_frames
        return d


def score_union(
    name: str,
    parts: Sequence[str],
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    thresholds: Mapping[str, float],
    *,
    margin: float,
    view: str,
) -> UnionZfaResult:
    """The fused alarm of ``parts`` (``tracks[seq][rule]``) at the given thresholds of its rules, in
    ``view``: ``paper`` — the first fused declaration of a sequence decides (a declaration beside the
    target there is a miss); ``continuous`` — the first fused frame with a declaration on the target.
    ``fa_frames`` counts the fused false-alarm frames (0 at the rules' ZFA thresholds, see the module
    docs)."""
    if view not in VIEWS:
        raise InvalidValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    hs, fps, margin = _check_parts(name, parts, thresholds, tracks, truths, fps, margin)
    scores = []
    fa = 0
    for seq, t in tracks.items():
        truth = truths[seq]
        trs = [t[p] for p in parts]
        fu = _fuse(trs, hs, truth, margin)
        fa += int(fu.wrong.sum()) if view == "continuous" else 0
        decl = np.flatnonzero(fu.declared)
        k = -1
        if decl.size:
            if view == "paper":
                ok = bool(fu.hit[decl[0]] and not fu.wrong[decl[0]])
                k = int(decl[0]) if ok else -1
                fa += int(not ok)
            else:
                good = np.flatnonzero(fu.hit)
                k = int(good[0]) if good.size else -1
        if k >= 0:
            stat = float(trs[int(fu.hit_rule[k])].stat[k])
            scores.append(SequenceScore(seq, name, view, truth.has_target, True, k, *detection_timing(truth, fps[seq], k), stat))
        else:
            scores.append(SequenceScore(seq, name, view, truth.has_target, False, None, None, None, None, None))
    return UnionZfaResult(
        rule=name,
        view=view,
        threshold=math.nan,
        sequences=tuple(scores),
        parts=tuple(zip(parts, hs, strict=True)),
        fa_frames=fa,
    )


def score_union_zfa(
    name: str,
    parts: Sequence[str],
    results: Mapping[tuple[str, str], ZfaResult],
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    *,
    margin: float,
    view: str,
) -> UnionZfaResult:
    """The fused alarm at its rules' own ZFA thresholds (``results[(rule, view)]``, from
    :func:`skysentry.evaluate.zfa.score_rule`): its zero-false-alarm point (module docs)."""
    missing = [p for p in parts if (p, view) not in results]
    if missing:
        raise InvalidValueError(f"{name}: rule(s) {', '.join(missing)} not scored in the {view} view")
    th = {p: results[(p, view)].threshold for p in parts}
    res = score_union(name, parts, tracks, truths, fps, th, margin=margin, view=view)
    set_by = tuple(
        f"{rule_label(p)}: {lim.label()}" for p in parts if (lim := results[(p, view)].limiting) is not None
    )
    return replace(res, set_by=set_by)


@dataclass(frozen=True)
class UnionFixedResult(FixedResult):
    """A fused alarm at fixed thresholds of its rules (``threshold`` is NaN)."""

    parts: tuple[tuple[str, float], ...] = ()

    def summary(self) -> dict[str, object]:
        d = super().summary()
        d["threshold"] = None  # (no single one: JSON has no NaN)
        d["thresholds"] = union_thresholds_label(self.parts)
        return d


def score_union_fixed(
    name: str,
    parts: Sequence[str],
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    thresholds: Mapping[str, float],
    *,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
) -> UnionFixedResult:
    """The fused alarm at fixed thresholds of its rules, scored as
    :func:`skysentry.evaluate.fixed.score_fixed` scores one rule: the first fused frame with a
    declaration on the target, false-alarm events (runs of fused false-alarm frames, gaps ≤ ``gap_s``
    merged) and false frames — so it detects every sequence one of its rules detects, no later, at
    any thresholds."""
    hs, fps, margin = _check_parts(name, parts, thresholds, tracks, truths, fps, margin)
    out = []
    for seq, t in tracks.items():
        truth = truths[seq]
        trs = [t[p] for p in parts]
        fu = _fuse(trs, hs, truth, margin)
        f = np.where(fu.wrong, 1.0, -np.inf)
        events = count_events(f, 1.0, gap_frames(gap_s, fps[seq]))
        false = int(fu.wrong.sum())
        hours = truth.n_frames / fps[seq] / 3600.0
        good = np.flatnonzero(fu.hit)
        if good.size:
            k = int(good[0])
            stat = float(trs[int(fu.hit_rule[k])].stat[k])
            timing = detection_timing(truth, fps[seq], k)
            out.append(FixedSequenceScore(seq, name, math.nan, truth.has_target, True, k, *timing, stat, events, false, hours))
        else:
            out.append(
                FixedSequenceScore(
                    seq, name, math.nan, truth.has_target, False, None, None, None, None, None, events, false, hours
                )
            )
    return UnionFixedResult(
        rule=name, threshold=math.nan, sequences=tuple(out), gap_s=gap_s, parts=tuple(zip(parts, hs, strict=True))
    )


def with_unions(
    fixed: dict[str, FixedResult],
    tracks: Mapping[str, Mapping[str, RuleTrack]],
    truths: Mapping[str, Truth],
    fps: Mapping[str, float],
    thresholds: Mapping[str, float],
    *,
    margin: float,
    gap_s: float = DEFAULT_GAP_S,
) -> dict[str, FixedResult]:
    """``fixed`` (rules at fixed ``thresholds``) with every fused alarm of :data:`UNIONS` whose rules
    are all among ``thresholds`` added, at theirs (:func:`score_union_fixed`)."""
    for name, parts in unions_for(list(thresholds)).items():
        fixed[name] = score_union_fixed(name, parts, tracks, truths, fps, thresholds, margin=margin, gap_s=gap_s)
    return fixed
