"""Frame sources and sinks: video files (OpenCV) and folders of images.

Frames are 2-D grey numpy arrays, ``uint8`` or ``uint16`` as stored. Colour inputs are converted to
grey (OpenCV's BGR→grey weights); OpenCV decodes video frames as 3-channel even when written grey.

Every failure to read raises :class:`skysentry.errors.InputError` naming the file: a missing or
unreadable path, a container OpenCV cannot open, a frame that fails to decode, or a video that ends
before the frame count its header declares (truncated).

Examples
--------
>>> import numpy as np, tempfile, os
>>> from skysentry.video import write_video, read_frames
>>> frames = [np.full((32, 48), 100 + k, np.uint8) for k in range(3)]
>>> path = os.path.join(tempfile.mkdtemp(), "clip.mkv")
>>> write_video(path, frames, fps=25)
>>> [int(f[0, 0]) for f in read_frames(path)]
[100, 101, 102]
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from ._io import atomic_path, read_json
from ._numbers import real_number
from .errors import DtypeError, InputError, InvalidValueError, ShapeError

__all__ = ["FPS_RANGE", "IMAGE_SUFFIXES", "check_fps", "frame_count", "image_files", "read_frames", "write_frames", "write_video"]

#: File suffixes treated as images when INPUT is a folder.
IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm")


def _cv2():
    import cv2

    return cv2


def image_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The image files of ``folder`` sorted by name (raises InputError if there are none)."""
    folder = Path(folder)
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError(f"{folder}: folder contains no images ({', '.join(IMAGE_SUFFIXES)})")
    return files


def _path(path: object, name: str = "path") -> Path:
    """``path`` as a Path; a typed error for what is not one (None was a TypeError from Path())."""
    if not isinstance(path, str | os.PathLike):
        raise InvalidValueError(f"{name}: expected a file or folder path, got {type(path).__name__}")
    return Path(path)


def _frames(frames: object) -> Iterable[np.ndarray]:
    if not isinstance(frames, Iterable):  # None was a TypeError from enumerate()
        raise InvalidValueError(f"frames: expected an iterable of 2-D arrays, got {type(frames).__name__}")
    return frames


def _check_exists(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if not os.access(path, os.R_OK):
        raise InputError(f"{path}: not readable (permission denied)")


def _to_grey(img: np.ndarray, where: str) -> np.ndarray:
    cv2 = _cv2()
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    if img.ndim == 3 and img.shape[2] == 1:
        return np.ascontiguousarray(img[:, :, 0])
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    raise InputError(f"{where}: unsupported image layout {img.shape}")


def _read_image(path: Path) -> np.ndarray:
    cv2 = _cv2()
    _check_exists(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{path}: image cannot be decoded")
    grey = _to_grey(img, str(path))
    if grey.dtype not in (np.uint8, np.uint16):
        grey = grey.astype(np.float32)
    return grey


def _open_video(path: Path):
    cv2 = _cv2()
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise InputError(f"{path}: not a video OpenCV can open")
    return cap


def read_frames(path: str | os.PathLike[str]) -> Iterator[np.ndarray]:
    """Yield the frames of a video file or of a folder of images (sorted by name) as 2-D grey arrays.

    Parameters
    ----------
    path
        A video file OpenCV can read (e.g. FFV1 ``.mkv``/``.avi``, H.264 ``.mp4``) or a folder of images.

    Raises
    ------
    InputError
        Missing/unreadable path, undecodable container or frame, truncated video, frame size change.
    """
    p = _path(path)
    _check_exists(p)
    if p.is_dir():
        yield from _read_folder(p)
    else:
        yield from _read_video(p)


def _read_folder(folder: Path) -> Iterator[np.ndarray]:
    shape = None
    for f in image_files(folder):
        img = _read_image(f)
        if shape is not None and img.shape != shape:
            raise InputError(f"{f}: frame size {img.shape} differs from the first frame {shape}")
        shape = img.shape
        yield img


def _read_video(path: Path) -> Iterator[np.ndarray]:
    cv2 = _cv2()
    cap = _open_video(path)
    try:
        declared = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        n = 0
        shape = None
        while True:
            ok, img = cap.read()
            if not ok or img is None:
                break
            grey = _to_grey(img, f"{path} frame {n}")
            if shape is not None and grey.shape != shape:
                raise InputError(f"{path}: frame {n} size {grey.shape} differs from the first frame {shape}")
            shape = grey.shape
            n += 1
            yield grey
        if n == 0:
            raise InputError(f"{path}: no frame could be decoded")
        if declared > 0 and n < declared:
            raise InputError(f"{path}: truncated or corrupt video: decoded {n} of {declared} frames")
    finally:
        cap.release()


#: the frame rates a ``meta.json`` may state [frames/s]: from one frame in 1000 s (a time-lapse) to a
#: 100 kHz high-speed camera; beyond them a latency in seconds or a frame-rate ratio is meaningless
FPS_RANGE = (1e-3, 1e5)


def check_fps(value: object, where: str | os.PathLike[str]) -> float:
    """``meta.json``'s ``fps`` as a float, or an InputError naming ``where`` (the file): a number in
    :data:`FPS_RANGE` — not a bool, a string, NaN, or an integer too large for a float."""
    lo, hi = FPS_RANGE
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if ok and isinstance(value, int) and not lo <= value <= hi:
        ok = False  # (compared as an integer: float() of a 400-digit integer overflows)
    v = float(value) if ok else math.nan  # type: ignore[arg-type]
    if not (math.isfinite(v) and lo <= v <= hi):
        shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:37] + "..."
        raise InputError(
            f"{where}: 'fps' must be a positive number of frames per second in [{lo:g}, {hi:g}], got {shown}"
        )
    return v


def source_meta(source: str | os.PathLike[str]) -> dict:
    """The ``meta.json`` that describes a frame source (docs/datasets.md): the one in the folder itself
    (a frames folder) or beside it (``SEQ/video.mp4``, ``SEQ/frames``), as a dict; ``{}`` when there is
    none. An unreadable or non-object ``meta.json`` is an InputError naming it."""

    p = Path(source)
    for folder in ([p] if p.is_dir() else []) + [p.parent]:
        meta = folder / "meta.json"
        if meta.is_file():
            try:
                data = read_json(meta)
            except (OSError, ValueError) as exc:
                raise InputError(f"{meta}: not a readable JSON file ({exc})") from None
            if not isinstance(data, dict):
                raise InputError(f"{meta}: expected a JSON object")
            if "fps" in data:
                data["fps"] = check_fps(data["fps"], meta)
            return data
    return {}


def frame_count(path: str | os.PathLike[str]) -> int:
    """Number of frames of a video (as its header declares; counted by decoding if it declares none)
    or of a folder of images."""
    p = _path(path)
    _check_exists(p)
    if p.is_dir():
        return len(image_files(p))
    cv2 = _cv2()
    cap = _open_video(p)
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if n > 0:
            return n
        n = 0
        while cap.grab():
            n += 1
        return n
    finally:
        cap.release()


def _check_frame(k: int, f: np.ndarray, shape: tuple[int, ...] | None, allowed: tuple[type, ...]) -> None:
    if not isinstance(f, np.ndarray) or f.ndim != 2 or f.size == 0:
        raise ShapeError(f"frames[{k}]: expected a non-empty 2-D array")
    if f.dtype.type not in allowed:
        names = " or ".join(np.dtype(t).name for t in allowed)
        raise DtypeError(f"frames[{k}]: expected dtype {names}, got {f.dtype}")
    if shape is not None and f.shape != shape:
        raise ShapeError(f"frames[{k}]: shape {f.shape} differs from the first frame {shape}")


def write_video(path: str | os.PathLike[str], frames: Iterable[np.ndarray], fps: float) -> None:
    """Write 8-bit grey frames as a lossless FFV1 video (``.mkv`` or ``.avi``), atomically.

    Raises
    ------
    InvalidValueError
        Suffix other than .mkv/.avi, fps not positive, no frames.
    DtypeError, ShapeError
        A frame that is not 2-D uint8 or whose shape differs from the first.
    """
    cv2 = _cv2()
    target = _path(path)
    if target.suffix.lower() not in (".mkv", ".avi"):
        raise InvalidValueError(f"path: FFV1 video needs a .mkv or .avi suffix, got '{target.suffix}'")
    # a number, not a bool ('30' and None were a TypeError from np.isfinite, True a 1 fps video)
    rate = real_number(fps)
    if rate is None or not (math.isfinite(rate) and rate > 0):
        raise InvalidValueError(f"fps: must be a positive finite number, got {fps!r}")
    frames = _frames(frames)
    with atomic_path(target) as tmp:
        writer = None
        shape = None
        n = 0
        try:
            for k, f in enumerate(frames):
                _check_frame(k, f, shape, (np.uint8,))
                if writer is None:
                    shape = f.shape
                    if f.shape[0] % 2 or f.shape[1] % 2:
                        # OpenCV's FFmpeg writer crops an odd row or column without a word (a 3x5 frame
                        # reads back 2x4): refuse instead of corrupting the data
                        raise ShapeError(
                            f"frame 0: {f.shape[0]}x{f.shape[1]}: an FFV1 video keeps even sizes only "
                            "(OpenCV would crop the last row or column); write PNG frames instead"
                        )
                    writer = cv2.VideoWriter(
                        str(tmp), cv2.VideoWriter_fourcc(*"FFV1"), rate, (f.shape[1], f.shape[0]), isColor=False
                    )
                    if not writer.isOpened():
                        raise InputError(f"{target}: OpenCV cannot open an FFV1 writer")
                writer.write(np.ascontiguousarray(f))
                n += 1
        finally:
            if writer is not None:
                writer.release()
        if n == 0:
            raise InvalidValueError("frames: no frames to write")


def write_frames(folder: str | os.PathLike[str], frames: Iterable[np.ndarray], *, prefix: str = "frame_") -> list[Path]:
    """Write frames as PNG images ``{prefix}{k:06d}.png`` (8- or 16-bit grey), each atomically.

    Returns the written paths. ``prefix`` is part of a file name: a string without path separators
    (``'../x_'`` wrote outside ``folder``).
    """
    if not isinstance(prefix, str) or "/" in prefix or os.sep in prefix or (os.altsep or "/") in prefix:
        raise InvalidValueError(f"prefix: a file-name prefix without path separators, got {prefix!r}")
    cv2 = _cv2()
    out = _path(folder, "folder")
    frames = _frames(frames)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    shape = None
    for k, f in enumerate(frames):
        _check_frame(k, f, shape, (np.uint8, np.uint16))
        shape = f.shape
        target = out / f"{prefix}{k:06d}.png"
        with atomic_path(target) as tmp:
            if not cv2.imwrite(str(tmp), f):
                raise InputError(f"{target}: OpenCV could not write the image")
        written.append(target)
    return written
