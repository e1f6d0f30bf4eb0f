"""Annotated detector video and AOT results for ``skysentry detect --record FILE --aot FILE``.

:class:`DetectionRecorder` draws on every frame where the detector looked and what it declared: a
crosshair on Greedy 1's peak pixel (the posterior maximum, seed 000 eq. (8)), a box of the structuring
element's size around each declared pixel, and a caption with the frame number, the three statistics
and the rules that declared. The suffix of the file picks the codec (``.mkv``: lossless FFV1, the
default; ``.avi``: MJPG; ``.webm``: VP8), or ``fourcc`` names another one OpenCV can write.
:class:`DeclarationTracks` gives declarations stable track ids for the AOT results (a declaration within
``radius`` pixels of a track's last one, at most ``max_gap`` frames later, continues it).
"""

from __future__ import annotations

import os
from typing import Any

from numpy.typing import NDArray

__all__ = ["DeclarationTracks", "DetectionRecorder", "se_size"]


def se_size(se: str) -> tuple[int, int]:
    """(rows, cols) of a structuring element string (``rect:K``, ``rect:RxC``, ``disk:R``)."""
    kind, _, arg = se.partition(":")
    if kind == "rect":
        parts = [int(x) for x in arg.split("x")]
        return (parts[0], parts[-1])
    r = int(arg)
    return (2 * r + 1, 2 * r + 1)


class DetectionRecorder:
    """Write the annotated video (module docstring); atomic like every output."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        fps: float,
        se: str,
        thresholds: dict[str, float],
        fourcc: str | None = None,
    ) -> None:
        from ..report.video import CODECS, OverlayVideoWriter

        self.writer = (
            OverlayVideoWriter(path, fps=fps) if fourcc is None else _custom(path, fps, fourcc, CODECS)
        )
        self.box = se_size(se)
        self.thresholds = dict(thresholds)

    def write(self, frame: NDArray[Any], result: Any) -> None:
        from ..report.video import draw_overlay

        peak = (float(result.greedy1_peak[1]), float(result.greedy1_peak[0]))
        rules = sorted({d.rule for d in result.declarations})
        text = [
            f"frame {result.frame}",
            f"greedy1 {result.greedy1:.4f}  greedy2 {result.greedy2:.4f}  ISD -log10 {result.isd_log10:.2f}",
            "declared: " + (", ".join(rules) if rules else "-"),
        ]
        box = None
        if result.declarations:
            d = result.declarations[0]
            box = (float(d.col), float(d.row), float(self.box[1]), float(self.box[0]))
        img = frame
        for d in result.declarations[1:]:
            img = draw_overlay(img, box=(float(d.col), float(d.row), float(self.box[1]), float(self.box[0])))
        self.writer.write(img, box=box, crosshair=peak, text=text)

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def _custom(path: str | os.PathLike[str], fps: float, fourcc: str, codecs: dict[str, str]) -> Any:
    from ..errors import InvalidValueError
    from ..report.video import OverlayVideoWriter

    if len(fourcc) != 4:
        raise InvalidValueError(f"--record-fourcc: expected 4 characters, got {fourcc!r}")
    w = OverlayVideoWriter(path, fps=fps)
    w.fourcc = fourcc
    return w


class DeclarationTracks:
    """Stable ids for declarations of one rule across frames (module docstring)."""

    def __init__(self, *, radius: float = 5.0, max_gap: int = 5) -> None:
        self.radius = float(radius)
        self.max_gap = int(max_gap)
        self._tracks: dict[int, tuple[int, int, int]] = {}  # id → (frame, row, col)
        self._next = 1

    def assign(self, frame: int, row: int, col: int) -> int:
        best, dist = None, self.radius
        for tid, (f, r, c) in self._tracks.items():
            if 0 < frame - f <= self.max_gap:
                d = max(abs(r - row), abs(c - col))
                if d <= dist:
                    best, dist = tid, d
        if best is None:
            best = self._next
            self._next += 1
        self._tracks[best] = (frame, row, col)
        return best
