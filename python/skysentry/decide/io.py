"""Track files of the decide stage: CSV with columns ``t, x, y, sx, sy``."""

from __future__ import annotations

import csv
import io
import math
import os

import numpy as np

from .._io import check_regular_file
from ..errors import InputError

__all__ = ["TRACK_COLUMNS", "read_track_csv", "write_track_csv"]

#: Required columns of a track CSV.
TRACK_COLUMNS = ("t", "x", "y", "sx", "sy")


def read_track_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a track CSV (header with at least ``t, x, y, sx, sy``; extra columns are ignored).

    Raises
    ------
    InputError
        Missing/unreadable file, missing column, or a cell that is not a number (names file and line).
    """
    p = os.fspath(path)
    try:
        check_regular_file(p)  # (a FIFO would block the open: a hang)
        with open(p, newline="", encoding="utf-8-sig") as f:
            fh = io.StringIO(f.read(), newline="")  # read whole: a binary file fails here, named
    except OSError as exc:
        raise InputError(f"{p}: cannot read track file ({exc.strerror or exc})") from exc
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text CSV file (undecodable bytes)") from None
    with fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        if not header:
            raise InputError(f"{p}: empty file (expected a header with columns {', '.join(TRACK_COLUMNS)})")
        reader.fieldnames = header
        missing = [c for c in TRACK_COLUMNS if c not in header]
        if missing:
            raise InputError(f"{p}: missing column(s) {', '.join(missing)} (header: {', '.join(header)})")
        cols: dict[str, list[float]] = {c: [] for c in TRACK_COLUMNS}
        for row in reader:
            line = reader.line_num
            for c in TRACK_COLUMNS:
                cell = row.get(c)
                if cell is None:
                    raise InputError(f"{p}:{line}: column {c} is missing in this row")
                try:
                    val = float(cell)
                except ValueError:
                    raise InputError(f"{p}:{line}: column {c}: not a number: {cell!r}") from None
                cols[c].append(val)
    if not cols["t"]:
        raise InputError(f"{p}: the track has no rows")
    return {c: np.asarray(v, dtype=np.float64) for c, v in cols.items()}


def write_track_csv(path: str | os.PathLike[str], t, x, y, sx, sy) -> None:
    """Write a track CSV (atomically)."""
    from .._io import atomic_open

    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TRACK_COLUMNS)
        for row in zip(t, x, y, sx, sy, strict=True):
            w.writerow([repr(float(v)) if math.isfinite(float(v)) else str(float(v)) for v in row])
