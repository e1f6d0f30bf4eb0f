"""A cache of per-frame statistics tables (``--stats-cache DIR`` of ``evaluate`` and ``calibrate``).

Running the detector is the whole cost of an evaluation; calibrating and then evaluating the same data
set at the calibrated thresholds would run it twice. With a cache folder, each sequence's table
(:func:`~skysentry.evaluate.runner.write_statistics`) is stored as ``DIR/<id>_<key>_<SEQ>.csv`` beside
its key ``DIR/<id>_<key>_<SEQ>.json`` (``<id>``: a hash of the sequence folder's absolute path,
``<key>``: a hash of the key, so several configurations live side by side), and read back instead of
running the detector only when the key matches exactly:

* the detector configuration (:func:`skysentry.detect.thresholds_file.detector_fingerprint`), the
  sequence's polarity and the evaluate options that change the statistics (sky, sky margin, border,
  evidence border, user mask with its size and modification time);
* the frame source (absolute path, size and modification time of the video file or frames folder; of
  ``mask.png`` too) and the number of truth rows;
* the code: skysentry's version, the size and modification time of the compiled core, and a hash of the
  Python sources of :mod:`skysentry.detect` and of the statistics extraction.

A frames folder's modification time changes when frames are added or removed, not when one is rewritten
in place: clear the cache after editing frames.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_open, read_json
from ..errors import InputError
from .tables import read_statistics, write_statistics

if TYPE_CHECKING:
    from .dataset import SequenceInfo
    from .runner import EvaluateConfig

__all__ = ["cache_key", "load_cached", "store_cached"]


def _stamp(p: Path | None) -> list[Any] | None:
    if p is None:
        return None
    s = p.stat()
    return [str(p.resolve()), s.st_size, s.st_mtime_ns]


@lru_cache(maxsize=1)
def _code_stamp() -> str:
    from .. import __version__

    pkg = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(__version__.encode())
    for so in sorted(pkg.glob("_core*")):
        st = so.stat()
        h.update(f"{so.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    for src in [*sorted((pkg / "detect").glob("*.py")), pkg / "evaluate" / "runner.py", pkg / "video.py"]:
        h.update(src.read_bytes())
    return h.hexdigest()


def cache_key(seq: SequenceInfo, cfg: EvaluateConfig) -> dict[str, Any]:
    """Everything the statistics table of ``seq`` depends on (see the module docstring)."""
    from ..detect import DetectorConfig
    from ..detect.sky import resolve_ground_prior
    from ..detect.thresholds_file import detector_fingerprint

    return json.loads(
        json.dumps(
            {
                "code": _code_stamp(),
                "detector": detector_fingerprint(DetectorConfig(**cfg.detector)),
                "polarity": seq.polarity if cfg.polarity == "auto" else cfg.polarity,
                "sky": cfg.sky,
                "sky_margin": cfg.sky_margin,
                "sky_ground": resolve_ground_prior(cfg.sky_ground, seq.meta.get("sensor")),
                "border": cfg.border,
                "evidence_border": cfg.evidence_border,
                "user_mask": _stamp(Path(cfg.mask)) if cfg.mask is not None else None,
                "source": _stamp(seq.source),
                "mask_file": _stamp(seq.mask_path),
                "rows": seq.n_frames,
            }
        )
    )


def _paths(root: Path, seq: SequenceInfo, key: dict[str, Any]) -> tuple[Path, Path]:
    ident = hashlib.sha1(str(seq.path.resolve()).encode()).hexdigest()[:10]
    kh = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]
    return root / f"{ident}_{kh}_{seq.name}.csv", root / f"{ident}_{kh}_{seq.name}.json"


def load_cached(
    root: str | os.PathLike[str], seq: SequenceInfo, cfg: EvaluateConfig
) -> tuple[dict[str, np.ndarray], str] | None:
    """The cached (table, mask kind) of ``seq`` if its key matches, else None."""
    key = cache_key(seq, cfg)
    csv_path, key_path = _paths(Path(root), seq, key)
    try:
        stored = read_json(key_path)  # (a corrupt key of any kind is a cache miss)
    except (OSError, ValueError):
        return None
    if not isinstance(stored, dict) or stored.get("key") != key or not csv_path.is_file():
        return None
    try:
        table = read_statistics(csv_path)
    except InputError:
        return None
    if table["frame"].shape[0] != seq.n_frames:
        return None
    return table, str(stored.get("mask_kind", "none"))


def store_cached(
    root: str | os.PathLike[str],
    seq: SequenceInfo,
    cfg: EvaluateConfig,
    table: dict[str, np.ndarray],
    kind: str,
) -> None:
    """Store ``seq``'s table and its key (the table first: a key never points at a missing table)."""
    key = cache_key(seq, cfg)
    csv_path, key_path = _paths(Path(root), seq, key)
    write_statistics(csv_path, table)
    with atomic_open(key_path) as fh:
        json.dump({"sequence": str(seq.path), "mask_kind": kind, "key": key}, fh, indent=1)
