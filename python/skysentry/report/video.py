"""Camera-view video with overlays (detection box, crosshair, text), written atomically with OpenCV.

pip's OpenCV cannot encode H.264, so the codec follows the file suffix:

=========  ======  =====================================================================
suffix     codec   use
=========  ======  =====================================================================
``.webm``  VP8     plays in every browser; embeddable in the HTML report (lossy: viewing only)
``.mkv``   FFV1    lossless (data, archives); most browsers do not play it
``.avi``   MJPG    widely playable desktop video (lossy: viewing only)
=========  ======  =====================================================================

Overlays are drawn after an optional integer up-scaling (nearest neighbour), so a 1–10 pixel target
stays visible and the text stays legible on small frames.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .._io import atomic_path
from .._numbers import real_number
from ..errors import DtypeError, InputError, InvalidValueError, ShapeError, StateError

__all__ = ["CODECS", "OverlayVideoWriter", "draw_overlay", "to_display"]

#: File suffix → OpenCV FourCC.
CODECS = {".webm": "VP80", ".mkv": "FFV1", ".avi": "MJPG"}

Colour = tuple[int, int, int]


def to_display(frame: NDArray[Any], *, display_range: tuple[float, float] | None = None) -> NDArray[np.uint8]:
    """Map a grey (H, W) or BGR (H, W, 3) frame to 8-bit BGR for display.

    ``display_range=(lo, hi)`` maps lo → 0 and hi → 255 (clipped); default: identity for uint8,
    0..65535 for uint16, and 0..1 for floating frames whose values lie in [0, 1], else 0..255.
    """
    img = np.asarray(frame)
    if not isinstance(frame, np.ndarray):
        raise DtypeError(f"frame must be a numpy array, got {type(frame).__name__}")
    if img.dtype == np.bool_ or not (
        np.issubdtype(img.dtype, np.integer) or np.issubdtype(img.dtype, np.floating)
    ):
        raise DtypeError(f"frame must have an integer or floating dtype, got {img.dtype}")
    if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)):
        raise ShapeError(f"frame must have shape (H, W) or (H, W, 3), got {img.shape}")
    if img.size == 0:
        raise ShapeError("frame must not be empty")
    out: NDArray[Any]
    if display_range is None:
        if img.dtype == np.uint8:
            out = img
        elif img.dtype == np.uint16:
            out = (img >> 8).astype(np.uint8)
        else:
            f = img.astype(np.float64)
            if not np.all(np.isfinite(f)):
                raise InvalidValueError("frame contains NaN or infinite values")
            scale = 255.0 if (f.min() >= 0.0 and f.max() <= 1.0) else 1.0
            out = np.clip(np.rint(f * scale), 0, 255).astype(np.uint8)
    else:
        lo, hi = (float(v) for v in display_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise InvalidValueError(f"display_range must be (lo, hi) with lo < hi, got {display_range!r}")
        f = img.astype(np.float64)
        if not np.all(np.isfinite(f)):
            raise InvalidValueError("frame contains NaN or infinite values")
        out = np.clip(np.rint((f - lo) * (255.0 / (hi - lo))), 0, 255).astype(np.uint8)
    if out.ndim == 2:
        out = cv2.cvtColor(out, cv2.COLOR_GRAY2BGR)
    return np.ascontiguousarray(out)


def _check_scale(scale: object) -> int:
    if isinstance(scale, bool) or not isinstance(scale, int | np.integer) or not 1 <= int(scale) <= 16:
        raise InvalidValueError(f"scale must be an integer in 1..16, got {scale!r}")
    return int(scale)


def draw_overlay(
    frame: NDArray[Any],
    *,
    box: Sequence[float] | None = None,
    crosshair: Sequence[float] | None = None,
    text: Iterable[str] = (),
    scale: int = 1,
    box_pad: int = 2,
    box_colour: Colour = (0, 220, 0),
    crosshair_colour: Colour = (0, 0, 255),
    text_colour: Colour = (255, 255, 255),
    display_range: tuple[float, float] | None = None,
) -> NDArray[np.uint8]:
    """Draw the overlays on a copy of ``frame`` and return it as 8-bit BGR (up-scaled by ``scale``).

    Parameters
    ----------
    frame : array (H, W) or (H, W, 3)
        The camera frame (grey, or BGR).
    box : (x, y, w, h), optional
        Box centre (x = column, y = row, pixel centres at integers) and size in source pixels — e.g.
        the measured (x, y, S_x, S_y). The outline is drawn ``box_pad`` output pixels outside it.
    crosshair : (x, y), optional
        A crosshair (e.g. the declared pixel, or the truth) in source pixels.
    text : iterable of str
        Lines written top-left (with a dark outline for legibility on any sky).
    scale : int
        Integer up-scaling (nearest neighbour) before drawing, 1..16.
    box_pad : int
        Clearance in output pixels between the box and its outline (≥ 0).
    """
    s = _check_scale(scale)
    if isinstance(box_pad, bool) or not isinstance(box_pad, int | np.integer) or box_pad < 0:
        raise InvalidValueError(f"box_pad must be an integer >= 0, got {box_pad!r}")
    img: NDArray[Any] = to_display(frame, display_range=display_range)
    if s > 1:
        img = cv2.resize(img, (img.shape[1] * s, img.shape[0] * s), interpolation=cv2.INTER_NEAREST)
    else:
        img = img.copy()

    def to_out(x: float, y: float) -> tuple[float, float]:
        # source pixel centre (x, y) → output pixel coordinates
        return (x + 0.5) * s - 0.5, (y + 0.5) * s - 0.5

    if box is not None:
        if len(box) != 4 or not all(math.isfinite(float(v)) for v in box):
            raise InvalidValueError(f"box must be (x, y, w, h) with finite values, got {box!r}")
        bx, by, bw, bh = (float(v) for v in box)
        if bw < 0 or bh < 0:
            raise InvalidValueError(f"box size must be >= 0, got {box!r}")
        cx, cy = to_out(bx, by)
        # the outline is drawn `box_pad` output pixels outside the box so it does not hide the target
        hw, hh = max(bw * s / 2.0, 1.5) + box_pad, max(bh * s / 2.0, 1.5) + box_pad
        p0 = (int(math.floor(cx - hw)), int(math.floor(cy - hh)))
        p1 = (int(math.ceil(cx + hw)), int(math.ceil(cy + hh)))
        cv2.rectangle(img, p0, p1, box_colour, 1, cv2.LINE_8)
    if crosshair is not None:
        if len(crosshair) != 2 or not all(math.isfinite(float(v)) for v in crosshair):
            raise InvalidValueError(f"crosshair must be (x, y) with finite values, got {crosshair!r}")
        cx, cy = to_out(float(crosshair[0]), float(crosshair[1]))
        ci, cj = int(round(cx)), int(round(cy))
        gap, arm = 4 + s, 12 + 2 * s
        for a, b in (
            ((ci - arm, cj), (ci - gap, cj)),
            ((ci + gap, cj), (ci + arm, cj)),
            ((ci, cj - arm), (ci, cj - gap)),
            ((ci, cj + gap), (ci, cj + arm)),
        ):
            cv2.line(img, a, b, crosshair_colour, 1, cv2.LINE_8)
    lines = list(text)
    if lines:
        font_scale = max(0.35, min(img.shape[1] / 900.0, 1.0))
        step = int(round(22 * font_scale)) + 4
        for k, line in enumerate(lines):
            org = (6, 6 + step * (k + 1) - 4)
            cv2.putText(img, str(line), org, cv2.FONT_HERSHEY_SIMPLEX, font_scale, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(
                img, str(line), org, cv2.FONT_HERSHEY_SIMPLEX, font_scale, text_colour, 1, cv2.LINE_AA
            )
    return np.asarray(img, dtype=np.uint8)


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """File descriptor 2 sent to /dev/null for the block (native libraries print there directly)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class OverlayVideoWriter:
    """Write a camera-view video with overlays, atomically: the file appears only on a clean close.

    Parameters
    ----------
    path : path-like
        Output file; the suffix chooses the codec (:data:`CODECS`).
    fps : float
        Frame rate (the paper's camera: 1 / 0.07 s ≈ 14.3 fps).
    scale : int
        Integer up-scaling of every frame before drawing (see :func:`draw_overlay`).
    display_range : (lo, hi), optional
        Grey-level mapping for non-uint8 frames (fixed for the whole video, so no flicker).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> with OverlayVideoWriter(os.path.join(d, "v.mkv"), fps=14.3) as vw:
    ...     for k in range(3):
    ...         vw.write(np.full((48, 64), 128, np.uint8), box=(30.0, 20.0, 3.0, 2.0), text=[f"frame {k}"])
    >>> vw.frames
    3
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        fps: float,
        scale: int = 1,
        display_range: tuple[float, float] | None = None,
    ) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in CODECS:
            raise InvalidValueError(
                f"{self.path}: unsupported video suffix {self.path.suffix!r} (expected one of {', '.join(CODECS)})"
            )
        if (rate := real_number(fps)) is None or not (math.isfinite(rate) and rate > 0):
            raise InvalidValueError(f"fps must be a positive number, got {fps!r}")
        self.fps = float(fps)
        self.scale = _check_scale(scale)
        self.display_range = display_range
        self.fourcc = CODECS[suffix]
        self.frames = 0
        self._stack = contextlib.ExitStack()
        self._tmp: Path | None = None
        self._writer: Any = None
        self._size: tuple[int, int] | None = None
        self._closed = False

    def __enter__(self) -> OverlayVideoWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def write(self, frame: NDArray[Any], **overlay: Any) -> None:
        """Draw ``overlay`` (the keyword arguments of :func:`draw_overlay`: box, crosshair, text, colours)
        on ``frame`` and append it. All frames must have the same shape."""
        if self._closed:
            raise StateError("the video writer is closed")
        if "scale" in overlay or "display_range" in overlay:
            raise InvalidValueError("scale and display_range are set on the writer, not per frame")
        img = draw_overlay(frame, scale=self.scale, display_range=self.display_range, **overlay)
        size = (img.shape[1], img.shape[0])
        if self._writer is None:
            tmp = self._stack.enter_context(atomic_path(self.path))
            self._tmp = tmp
            custom = self.fourcc != CODECS.get(self.path.suffix.lower())
            # FFmpeg prints from C while the writer opens: for a codec the caller chose (detect
            # --record-fourcc) that it does not know, "OpenCV: FFMPEG: tag … is not found" (kept off the
            # one error line), and for our own .webm "tag 0x30385056/'VP80' is not supported with codec
            # id 139 … fallback" before it writes VP8 all the same (noise in every demo's output)
            with _quiet_stderr():
                writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter.fourcc(*self.fourcc), self.fps, size, True)
            if not writer.isOpened():
                self.abort()
                what = f"--record-fourcc {self.fourcc}: " if custom else ""
                raise InputError(f"{what}OpenCV cannot open a {self.fourcc} video writer for {self.path}")
            self._writer = writer
            self._size = size
        elif size != self._size:
            raise ShapeError(
                f"frame {self.frames} has size {size[1]}x{size[0]} (after scaling) but the video is "
                f"{self._size[1]}x{self._size[0]}"  # type: ignore[index]
            )
        self._writer.write(img)
        self.frames += 1

    def close(self) -> Path:
        """Finish the file and move it into place. A video with no frames is an error (no file)."""
        if self._closed:
            return self.path
        if self._writer is None:
            self._closed = True
            raise StateError(f"no frames were written to {self.path}")
        self._writer.release()
        self._closed = True
        self._stack.close()  # renames the temporary file onto self.path
        return self.path

    def abort(self) -> None:
        """Discard the video: release the encoder and remove the temporary file."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._closed = True
        with contextlib.suppress(_Abort):
            self._stack.__exit__(_Abort, _Abort(), None)


class _Abort(Exception):
    """Raised into the atomic_path context to make it discard the temporary file."""
