"""Reader and validator of the skysentry dataset layout (see ``docs/datasets.md``).

::

    DATASET/SEQ/video.(mp4|avi|mkv)   or   DATASET/SEQ/frames/*.png
    DATASET/SEQ/truth.csv             frame,present,x,y,w,h,range_m  (x = column, y = row; w,h,range_m may be blank)
    DATASET/SEQ/meta.json             {"fps", "polarity", "sensor", "source", "licence"}
    DATASET/SEQ/mask.png              optional: non-zero = pixels to search (overrides automatic sky masking)

Every problem raises :class:`~skysentry.errors.InputError` whose message names the file (and the line
for ``truth.csv``).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import check_regular_file, read_json
from ..errors import InputError
from ..video import check_fps

__all__ = [
    "Dataset",
    "META_KEYS",
    "POLARITIES",
    "SequenceInfo",
    "TRUTH_COLUMNS",
    "Truth",
    "VIDEO_SUFFIXES",
    "load_dataset",
    "load_sequence",
    "read_meta",
    "read_truth",
]

TRUTH_COLUMNS = ("frame", "present", "x", "y", "w", "h", "range_m")
META_KEYS = ("fps", "polarity", "sensor", "source", "licence")
POLARITIES = ("dark", "bright", "both")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv")


@dataclass(frozen=True)
class Truth:
    """Per-frame ground truth of one sequence (NaN where a cell was blank)."""

    present: np.ndarray  # bool (n,)
    x: np.ndarray  # float (n,) column of the target centre
    y: np.ndarray  # float (n,) row of the target centre
    w: np.ndarray  # float (n,)
    h: np.ndarray  # float (n,)
    range_m: np.ndarray  # float (n,)

    @property
    def n_frames(self) -> int:
        return int(self.present.shape[0])

    @property
    def has_target(self) -> bool:
        return bool(self.present.any())

    @property
    def onset(self) -> int | None:
        """First frame with the target present (None if never)."""
        idx = np.flatnonzero(self.present)
        return int(idx[0]) if idx.size else None


@dataclass(frozen=True)
class SequenceInfo:
    """One validated sequence of a data set."""

    name: str
    path: Path
    source: Path  # the video file or the frames folder
    truth: Truth
    meta: dict[str, Any]
    n_frames: int
    mask_path: Path | None = None

    @property
    def fps(self) -> float:
        return float(self.meta["fps"])

    @property
    def polarity(self) -> str:
        return str(self.meta["polarity"])


@dataclass
class Dataset:
    """A data set: its valid sequences and, with ``keep_going``, the errors of the invalid ones."""

    root: Path
    sequences: list[SequenceInfo] = field(default_factory=list)
    errors: dict[str, str] = field(default_factory=dict)


#: the largest magnitude a truth cell may hold (pixels, frames, metres): beyond it a value is not a
#: coordinate or a range of any camera — a box of 1e300 px would cover every peak of every frame
MAX_TRUTH_VALUE = 1e9


def _num(text: str, path: Path, line: int, col: str, *, blank_ok: bool) -> float:
    t = text.strip()
    if t == "":
        if blank_ok:
            return math.nan
        raise InputError(f"{path}: line {line}: column {col!r} is blank")
    try:
        if "_" in t:  # (Python's float() reads "1_8" as 18: no CSV writer means that)
            raise ValueError(t)
        v = float(t)
    except ValueError:
        raise InputError(f"{path}: line {line}: column {col!r}: non-numeric value {t!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{path}: line {line}: column {col!r}: value {t!r} is not finite")
    if abs(v) > MAX_TRUTH_VALUE:
        raise InputError(f"{path}: line {line}: column {col!r}: {t} is beyond ±{MAX_TRUTH_VALUE:g}")
    return v


def read_truth(path: str | os.PathLike[str]) -> Truth:
    """Parse and validate ``truth.csv``.

    Rules: the header must contain every column of :data:`TRUTH_COLUMNS` (extra columns are ignored);
    ``frame`` runs 0, 1, 2, … without gaps; ``present`` is 0 or 1; ``x`` and ``y`` are required where
    ``present`` is 1; ``w``, ``h`` and ``range_m`` may be blank; ``w``, ``h``, ``range_m`` are ≥ 0.
    """
    p = Path(path)
    try:
        check_regular_file(p)  # (a FIFO would block the open: a hang)
        fh = open(p, newline="", encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"{p}: cannot open truth file: {exc.strerror or exc}") from exc
    with fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise InputError(f"{p}: empty file (expected header {','.join(TRUTH_COLUMNS)})") from None
        except (csv.Error, UnicodeDecodeError) as exc:
            raise InputError(f"{p}: line 1: cannot parse: {exc}") from exc
        names = [h.strip() for h in header]
        missing = [c for c in TRUTH_COLUMNS if c not in names]
        if missing:
            raise InputError(
                f"{p}: line 1: missing column(s) {', '.join(missing)} (expected {','.join(TRUTH_COLUMNS)})"
            )
        idx = {c: names.index(c) for c in TRUTH_COLUMNS}
        rows: list[tuple[float, ...]] = []
        line = 1
        try:
            for row in reader:
                line = reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) < len(names):
                    raise InputError(f"{p}: line {line}: {len(row)} cells, header has {len(names)}")
                if any(c.strip() for c in row[len(names) :]):
                    # (trailing empty cells, as some exporters write, are harmless)
                    raise InputError(f"{p}: line {line}: {len(row)} cells, header has {len(names)}")
                frame = _num(row[idx["frame"]], p, line, "frame", blank_ok=False)
                if frame != int(frame):
                    raise InputError(
                        f"{p}: line {line}: column 'frame': {row[idx['frame']]!r} is not an integer"
                    )
                if int(frame) != len(rows):
                    raise InputError(
                        f"{p}: line {line}: frame {int(frame)} out of sequence (expected {len(rows)}; frames are 0-based and consecutive)"
                    )
                pres_t = row[idx["present"]].strip()
                if pres_t not in ("0", "1"):
                    raise InputError(f"{p}: line {line}: column 'present' must be 0 or 1, got {pres_t!r}")
                present = pres_t == "1"
                x = _num(row[idx["x"]], p, line, "x", blank_ok=not present)
                y = _num(row[idx["y"]], p, line, "y", blank_ok=not present)
                vals = [_num(row[idx[c]], p, line, c, blank_ok=True) for c in ("w", "h", "range_m")]
                for c, v in zip(("w", "h", "range_m"), vals, strict=True):
                    if v < 0:
                        raise InputError(f"{p}: line {line}: column {c!r} must be >= 0, got {v}")
                rows.append((1.0 if present else 0.0, x, y, *vals))
        except csv.Error as exc:
            raise InputError(f"{p}: line {line}: cannot parse: {exc}") from exc
        except UnicodeDecodeError as exc:
            raise InputError(f"{p}: line {line}: not UTF-8 text: {exc}") from exc
    if not rows:
        raise InputError(f"{p}: no data rows")
    a = np.array(rows, dtype=np.float64)
    return Truth(present=a[:, 0] > 0.5, x=a[:, 1], y=a[:, 2], w=a[:, 3], h=a[:, 4], range_m=a[:, 5])


def read_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Parse and validate ``meta.json`` (keys :data:`META_KEYS`; extra keys are kept)."""
    p = Path(path)
    try:
        data = read_json(p)
    except OSError as exc:
        raise InputError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    except ValueError as exc:
        raise InputError(f"{p}: invalid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise InputError(f"{p}: expected a JSON object")
    missing = [k for k in META_KEYS if k not in data]
    if missing:
        raise InputError(f"{p}: missing key(s) {', '.join(missing)}")
    data["fps"] = check_fps(data["fps"], p)
    if data["polarity"] not in POLARITIES:
        raise InputError(f"{p}: 'polarity' must be one of {', '.join(POLARITIES)}, got {data['polarity']!r}")
    for k in ("sensor", "source", "licence"):
        if not isinstance(data[k], str):
            raise InputError(f"{p}: {k!r} must be a string")
    return data


def _source(seq: Path) -> Path:
    videos = sorted(
        q for q in seq.iterdir() if q.is_file() and q.stem == "video" and q.suffix.lower() in VIDEO_SUFFIXES
    )
    frames = seq / "frames"
    if videos and frames.is_dir():
        raise InputError(f"{seq}: has both {videos[0].name} and frames/ (keep one)")
    if len(videos) > 1:
        raise InputError(f"{seq}: several videos ({', '.join(v.name for v in videos)})")
    if videos:
        return videos[0]
    if frames.is_dir():
        return frames
    raise InputError(f"{seq}: no video.(mp4|avi|mkv) and no frames/ folder")


def count_frames(source: Path) -> int:
    """Number of frames of a video file or frames folder (:func:`skysentry.video.frame_count`)."""
    from ._frames import frame_count

    return frame_count(source)


def load_sequence(seq: str | os.PathLike[str]) -> SequenceInfo:
    """Validate one sequence folder (layout, meta, truth, frame count)."""
    path = Path(seq)
    if not path.is_dir():
        raise InputError(f"{path}: not a folder")
    source = _source(path)
    meta = read_meta(path / "meta.json")
    truth = read_truth(path / "truth.csv")
    n = count_frames(source)
    if n == 0:
        raise InputError(f"{source}: no frames")
    if n != truth.n_frames:
        raise InputError(f"{path / 'truth.csv'}: {truth.n_frames} rows but {source.name} has {n} frames")
    mask = path / "mask.png"
    return SequenceInfo(
        name=path.name,
        path=path,
        source=source,
        truth=truth,
        meta=meta,
        n_frames=n,
        mask_path=mask if mask.is_file() else None,
    )


def _is_sequence(p: Path) -> bool:
    return (
        (p / "truth.csv").exists()
        or (p / "meta.json").exists()
        or (p / "frames").is_dir()
        or any((p / f"video{s}").exists() for s in VIDEO_SUFFIXES)
    )


def load_dataset(root: str | os.PathLike[str], *, keep_going: bool = False) -> Dataset:
    """Find and validate every sequence under ``root`` (``root`` itself may be a single sequence).

    Parameters
    ----------
    root : path
    keep_going : bool
        If False (default) the first invalid sequence raises :class:`InputError`; if True its error is
        recorded in ``Dataset.errors`` and the other sequences are still returned.
    """
    r = Path(root)
    if not r.is_dir():
        raise InputError(f"{r}: data set folder does not exist")
    if _is_sequence(r):
        candidates = [r]
    else:
        candidates = sorted(p for p in r.iterdir() if p.is_dir() and not p.name.startswith((".", "_")))
    ds = Dataset(root=r)
    for c in candidates:
        try:
            ds.sequences.append(load_sequence(c))
        except InputError as exc:
            if not keep_going:
                raise
            ds.errors[c.name] = str(exc)
    if not ds.sequences and not ds.errors:
        raise InputError(
            f"{r}: empty data set (expected SEQ/ folders with video.* or frames/, truth.csv, meta.json)"
        )
    return ds
