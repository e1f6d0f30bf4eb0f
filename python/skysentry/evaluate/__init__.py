"""skysentry.evaluate — zero-false-alarm evaluation of detectors on data sets in one layout.

See ``docs/datasets.md`` (layout) and ``docs/evaluation.md`` (method and results).
"""

from __future__ import annotations

from .dataset import Dataset, SequenceInfo, Truth, load_dataset, load_sequence, read_meta, read_truth
from .runner import (
    ALL_RULES,
    DEFAULT_RULES,
    EvaluateConfig,
    Evaluation,
    evaluate_dataset,
    evaluate_tracks,
    extract_statistics,
    read_statistics,
    write_statistics,
)
from .zfa import VIEWS, RuleTrack, SequenceScore, ZfaResult, correct_frames, score_rule, zfa_threshold

__all__ = [
    "ALL_RULES",
    "DEFAULT_RULES",
    "Dataset",
    "EvaluateConfig",
    "Evaluation",
    "RuleTrack",
    "SequenceInfo",
    "SequenceScore",
    "Truth",
    "VIEWS",
    "ZfaResult",
    "correct_frames",
    "evaluate_dataset",
    "evaluate_tracks",
    "extract_statistics",
    "load_dataset",
    "load_sequence",
    "read_meta",
    "read_statistics",
    "read_truth",
    "score_rule",
    "write_statistics",
    "zfa_threshold",
]
