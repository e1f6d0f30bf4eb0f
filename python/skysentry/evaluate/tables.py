"""Per-frame statistics tables as CSV (``stats/SEQ.csv``): one row per frame, the statistic and peak
pixel of every rule (a leaf module, shared by the runner and the statistics cache)."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from .._io import atomic_open
from ..errors import InputError

__all__ = ["NOISE_COLUMNS", "STAT_COLUMNS", "read_statistics", "write_statistics"]

STAT_COLUMNS = (
    "frame",
    "greedy1", "greedy1_row", "greedy1_col",
    "greedy2", "greedy2_row", "greedy2_col",
    "isd", "isd_log10", "isd_row", "isd_col",
    "baseline", "baseline_row", "baseline_col",
    "noise_sigma", "coarse",
)  # fmt: skip
#: the real profile's noise gate per frame (``FrameResult.noise_sigma``, ``.coarse`` as 1/0; NaN in the
#: paper profile or with the gate off); tables written before session 19 lack them and read as NaN
NOISE_COLUMNS = ("noise_sigma", "coarse")
_LEGACY_COLUMNS = STAT_COLUMNS[: -len(NOISE_COLUMNS)]


def write_statistics(path: str | os.PathLike[str], table: dict[str, np.ndarray]) -> None:
    """Write a statistics table as CSV (atomically)."""
    with atomic_open(path, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(STAT_COLUMNS)
        n = table["frame"].shape[0]
        for k in range(n):
            row = []
            for c in STAT_COLUMNS:
                v = table[c][k]
                row.append(
                    int(v)
                    if (c == "frame" or c.endswith(("_row", "_col"))) and math.isfinite(v)
                    else repr(float(v))
                )
            wr.writerow(row)


def read_statistics(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a statistics table written by :func:`write_statistics`."""
    p = Path(path)
    try:
        with open(p, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise InputError(f"{p}: cannot read statistics: {exc}") from exc
    if not rows or tuple(rows[0]) not in (STAT_COLUMNS, _LEGACY_COLUMNS):
        raise InputError(f"{p}: line 1: expected header {','.join(STAT_COLUMNS)}")
    cols = tuple(rows[0])
    try:
        a = np.array([[float(x) for x in r] for r in rows[1:]], dtype=np.float64).reshape(-1, len(cols))
    except ValueError as exc:
        raise InputError(f"{p}: non-numeric value: {exc}") from exc
    out = {c: a[:, i] for i, c in enumerate(cols)}
    for c in STAT_COLUMNS[len(cols) :]:  # a table from before the noise gate
        out[c] = np.full(a.shape[0], np.nan)
    return out
