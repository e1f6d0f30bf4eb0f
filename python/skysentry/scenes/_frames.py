"""Streaming lossless frame output (PNG folder or FFV1 video) for the renderer."""

from __future__ import annotations

from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["FrameSink"]


class FrameSink:
    """Write frames one at a time to ``folder/frames/NNNNNN.png`` or ``folder/video.mkv`` (FFV1)."""

    def __init__(self, folder: Path, fmt: str, fps: float) -> None:
        self.folder = Path(folder)
        self.fmt = fmt
        self.fps = fps
        self.count = 0
        self._writer: cv2.VideoWriter | None = None
        if fmt == "png":
            (self.folder / "frames").mkdir(parents=True, exist_ok=True)

    def write(self, img: np.ndarray) -> None:
        if self.fmt == "png":
            path = self.folder / "frames" / f"{self.count:06d}.png"
            if not cv2.imwrite(str(path), img):
                raise InputError(f"{path}: cannot write frame")
        else:
            if img.dtype != np.uint8:
                raise InputError("mkv output supports 8-bit frames only; use fmt='png' for 16-bit")
            if self._writer is None:
                path = self.folder / "video.mkv"
                h, w = img.shape
                self._writer = cv2.VideoWriter(
                    str(path), cv2.VideoWriter_fourcc(*"FFV1"), self.fps, (w, h), isColor=False
                )
                if not self._writer.isOpened():
                    raise InputError(f"{path}: cannot open FFV1 writer")
            self._writer.write(img)
        self.count += 1

    def __enter__(self) -> FrameSink:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._writer is not None:
            self._writer.release()
