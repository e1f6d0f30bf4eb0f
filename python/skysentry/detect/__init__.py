"""skysentry.detect — the detection front end of James, Ford & Molloy (seed 000, Section II).

Morphological pre-processing (bottom-hat / top-hat), a bank of HMM filters (eqs. (1)–(2)) and the
detection rules Greedy 1 (eq. (8)), Greedy 2 (eq. (9)) and the ISD baseline, as a streaming
:class:`Detector`. See ``docs/detection.md``.
"""

from __future__ import annotations

from . import synthetic
from .config import (
    DEFAULT_THRESHOLDS,
    FULL_PATCH,
    PAPER_PATCH,
    POLARITIES,
    RULES,
    DetectorConfig,
    resolve_patches,
)
from .detector import Declaration, Detector, FrameResult, HmmFilter, morphology, structuring_element
from .synthetic import make_sequence

__all__ = [
    "DEFAULT_THRESHOLDS",
    "FULL_PATCH",
    "PAPER_PATCH",
    "POLARITIES",
    "RULES",
    "Declaration",
    "Detector",
    "DetectorConfig",
    "FrameResult",
    "HmmFilter",
    "make_sequence",
    "morphology",
    "resolve_patches",
    "structuring_element",
    "synthetic",
]
