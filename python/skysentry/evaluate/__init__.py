"""skysentry.evaluate — evaluation of detectors on data sets in one layout: zero-false-alarm thresholds
(seed 000's protocol), thresholds calibrated at a false-alarm rate and scored where they were not chosen,
operating curves, cross-validation and the review page.

See ``docs/datasets.md`` (layout) and ``docs/evaluation.md`` (method and results).
"""

from __future__ import annotations

from .calibrate import RuleCalibration, calibrate, calibrate_rule
from .curve import operating_curve
from .dataset import Dataset, SequenceInfo, Truth, load_dataset, load_sequence, read_meta, read_truth
from .events import DEFAULT_GAP_S, count_events, event_bounds, gap_frames, off_target_statistics
from .fixed import FixedResult, FixedSequenceScore, score_fixed, score_thresholds
from .folds import cross_validate, split_folds
from .runner import (
    ALL_RULES,
    DEFAULT_RULES,
    EvaluateConfig,
    Evaluation,
    StatisticsSet,
    collect_statistics,
    evaluate_dataset,
    evaluate_tracks,
    extract_statistics,
    read_statistics,
    write_statistics,
)
from .zfa import VIEWS, RuleTrack, SequenceScore, ZfaResult, correct_frames, score_rule, zfa_threshold

__all__ = [
    "ALL_RULES",
    "DEFAULT_GAP_S",
    "DEFAULT_RULES",
    "Dataset",
    "EvaluateConfig",
    "Evaluation",
    "FixedResult",
    "FixedSequenceScore",
    "RuleCalibration",
    "RuleTrack",
    "SequenceInfo",
    "SequenceScore",
    "StatisticsSet",
    "Truth",
    "VIEWS",
    "ZfaResult",
    "calibrate",
    "calibrate_rule",
    "collect_statistics",
    "correct_frames",
    "count_events",
    "cross_validate",
    "evaluate_dataset",
    "evaluate_tracks",
    "event_bounds",
    "extract_statistics",
    "gap_frames",
    "load_dataset",
    "load_sequence",
    "off_target_statistics",
    "operating_curve",
    "read_meta",
    "read_statistics",
    "read_truth",
    "score_fixed",
    "score_rule",
    "score_thresholds",
    "split_folds",
    "write_statistics",
    "zfa_threshold",
]
