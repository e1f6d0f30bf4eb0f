"""Rule names of the evaluator, the statistics column each is scored on, labels, and the detector's name.

A leaf module (no imports from the rest of :mod:`skysentry.evaluate`), so the runner, the report, the
calibration and the review page can all use it without importing each other.
"""

from __future__ import annotations

__all__ = ["ALL_RULES", "DEFAULT_RULES", "DETECTOR_RULE", "RULE_COLUMN", "RULE_LABEL", "rule_label"]

ALL_RULES = ("greedy1", "greedy2", "isd", "isd_log10", "baseline")
DEFAULT_RULES = ("greedy1", "greedy2", "isd", "baseline")
#: which column of the statistics table each rule is scored on
RULE_COLUMN = {
    "greedy1": "greedy1",
    "greedy2": "greedy2",
    "isd": "isd_log10",
    "isd_log10": "isd_log10",
    "baseline": "baseline",
}
RULE_LABEL = {
    "greedy1": "Greedy 1",
    "greedy2": "Greedy 2",
    "isd": "ISD",
    "isd_log10": "ISD (log10)",
    "baseline": "Single-frame",
}
#: the :class:`skysentry.detect.DetectorConfig` thresholds key of each rule (``isd`` is scored on the
#: −log10 scale, which is the detector's ``isd_log10``); the single-frame baseline is a detector rule of
#: the real-video profile only (``baseline``; the paper profile's is the morphology maximum, not declared).
DETECTOR_RULE: dict[str, str | None] = {
    "greedy1": "greedy1",
    "greedy2": "greedy2",
    "isd": "isd_log10",
    "isd_log10": "isd_log10",
    "baseline": "baseline",
}


def rule_label(rule: str) -> str:
    return RULE_LABEL.get(rule, rule)
