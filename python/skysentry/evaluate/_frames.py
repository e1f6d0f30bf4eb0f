"""Frame source for the evaluator: a thin adapter over :mod:`skysentry.video`.

TEMPORARY fallback until the ``detect`` branch (which owns ``skysentry.video``) is merged.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import InputError

try:  # pragma: no cover - depends on the merge state
    from ..video import frame_count, read_frames  # type: ignore[import-not-found, unused-ignore]
except ImportError:  # pragma: no cover

    def read_frames(path: str | os.PathLike[str]) -> Iterator[np.ndarray]:  # type: ignore[misc]
        import cv2

        p = Path(path)
        if p.is_dir():
            for f in sorted(q for q in p.iterdir() if q.suffix.lower() == ".png"):
                img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
                if img is None:
                    raise InputError(f"{f}: unreadable frame")
                yield img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            return
        cap = cv2.VideoCapture(str(p))
        if not cap.isOpened():
            raise InputError(f"{p}: cannot open video")
        while True:
            ok, img = cap.read()
            if not ok:
                break
            yield cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        cap.release()

    def frame_count(path: str | os.PathLike[str]) -> int:  # type: ignore[misc]
        return sum(1 for _ in read_frames(path))


__all__ = ["frame_count", "read_frames"]
