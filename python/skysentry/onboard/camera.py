"""The camera file of ``skysentry watch --camera FILE.json``: resolution, focal length, mounting.

A JSON object with exactly these keys (docs/onboard.md §4)::

    {"width": 640, "height": 480, "focal_px": 600.0,
     "mount_roll_deg": 0.0, "mount_pitch_deg": 0.0, "mount_yaw_deg": 0.0}

``focal_px`` may be replaced by ``hfov_deg`` (full horizontal field of view, f = (W/2) / tan(hfov/2));
``cx``, ``cy`` (principal point, default the image centre) and ``fps`` (nominal frame rate) are
optional. The mounting angles are the aerospace 3-2-1 Euler angles (yaw, pitch, roll) of the camera's
*forward-looking* frame relative to the body: all zero is the simulator's camera (X_C = y_b right,
Y_C = z_b down, Z_C = x_b forward, :data:`skysentry.imageparams.CAMERA_TO_BODY`); ``mount_pitch_deg = 10``
tilts the optical axis 10° up. Missing or unknown keys are an :class:`~skysentry.errors.InputError`
naming the file and the key.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._io import read_json
from ..errors import InputError, InvalidValueError
from ..imageparams import CAMERA_TO_BODY, Camera, euler_to_rotation

__all__ = ["CameraMount", "load_camera"]

_REQUIRED = ("width", "height", "mount_roll_deg", "mount_pitch_deg", "mount_yaw_deg")
_OPTIONAL = ("focal_px", "hfov_deg", "cx", "cy", "fps")


@dataclass(frozen=True, kw_only=True)
class CameraMount:
    """Camera intrinsics and mounting on the airframe (module docstring).

    Parameters
    ----------
    width, height : int
        Frame size [px]; a frame of another size is an error.
    focal_px : float
        Focal length [px].
    mount_roll_deg, mount_pitch_deg, mount_yaw_deg : float
        Mounting of the camera relative to the body axes [deg] (all zero: looking along the nose).
    cx, cy : float or None
        Principal point [px] (None: the image centre ((W−1)/2, (H−1)/2)).
    fps : float or None
        Nominal frame rate [Hz] (None: the source's).
    """

    width: int = 640
    height: int = 480
    focal_px: float = 600.0
    mount_roll_deg: float = 0.0
    mount_pitch_deg: float = 0.0
    mount_yaw_deg: float = 0.0
    cx: float | None = None
    cy: float | None = None
    fps: float | None = None

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= 16384:
                raise InvalidValueError(f"{name}: must be an integer in [16, 16384], got {v!r}")
        for name in ("focal_px", "mount_roll_deg", "mount_pitch_deg", "mount_yaw_deg", "cx", "cy", "fps"):
            v = getattr(self, name)
            if v is None and name in ("cx", "cy", "fps"):
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
                raise InvalidValueError(f"{name}: must be a finite number, got {v!r}")
        if float(self.focal_px) <= 0:
            raise InvalidValueError(f"focal_px: must be > 0, got {self.focal_px!r}")
        if self.fps is not None and float(self.fps) <= 0:
            raise InvalidValueError(f"fps: must be > 0, got {self.fps!r}")

    @property
    def intrinsics(self) -> Camera:
        """Pinhole intrinsics for the image-parameter stage (seed 001, eq. (1))."""
        cam = Camera.for_image(self.width, self.height, focal_px=float(self.focal_px))
        if self.cx is None and self.cy is None:
            return cam
        cx = cam.cx if self.cx is None else float(self.cx)
        cy = cam.cy if self.cy is None else float(self.cy)
        return Camera(focal_px=float(self.focal_px), cx=cx, cy=cy)

    @property
    def camera_to_body(self) -> NDArray[np.float64]:
        """R_BC: camera frame → body frame, ``R_mount · CAMERA_TO_BODY``."""
        r_mount = euler_to_rotation(
            math.radians(self.mount_roll_deg),
            math.radians(self.mount_pitch_deg),
            math.radians(self.mount_yaw_deg),
        )
        return r_mount @ CAMERA_TO_BODY

    @property
    def hfov_deg(self) -> float:
        """Full horizontal field of view [deg]."""
        return math.degrees(2.0 * math.atan(self.width / 2.0 / float(self.focal_px)))

    def to_dict(self) -> dict[str, Any]:
        """The camera file's content (``cx``, ``cy``, ``fps`` only when set)."""
        d = asdict(self)
        return {k: v for k, v in d.items() if v is not None}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, source: str = "camera file") -> CameraMount:
        """Build from the camera file's mapping; missing or unknown keys name ``source``."""
        if not isinstance(d, Mapping):
            raise InputError(f"{source}: expected a JSON object, got {type(d).__name__}")
        missing = [k for k in _REQUIRED if k not in d]
        if "focal_px" not in d and "hfov_deg" not in d:
            missing.append("focal_px (or hfov_deg)")
        if missing:
            raise InputError(f"{source}: missing key(s) {', '.join(missing)}")
        unknown = sorted(map(str, set(d) - set(_REQUIRED) - set(_OPTIONAL)))  # str: an int key too
        if unknown:
            raise InputError(f"{source}: unknown key(s) {', '.join(unknown)}")
        if "focal_px" in d and "hfov_deg" in d:
            raise InputError(f"{source}: give focal_px or hfov_deg, not both")
        kw = {k: d[k] for k in d if k != "hfov_deg"}
        try:
            if "hfov_deg" in d:
                h = d["hfov_deg"]
                if isinstance(h, bool) or not isinstance(h, int | float) or not 0 < float(h) < 180:
                    raise InvalidValueError(f"hfov_deg: must be inside (0, 180), got {h!r}")
                w = d["width"]
                if isinstance(w, bool) or not isinstance(w, int):
                    raise InvalidValueError(f"width: must be an integer, got {w!r}")
                kw["focal_px"] = (w / 2.0) / math.tan(math.radians(float(h)) / 2.0)
            return cls(**kw)
        except InvalidValueError as exc:
            raise InputError(f"{source}: {exc}") from None

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the camera file (atomically)."""
        from .._io import atomic_open

        with atomic_open(path, "w") as fh:
            json.dump(self.to_dict(), fh, indent=2)
            fh.write("\n")


def load_camera(path: str | os.PathLike[str]) -> CameraMount:
    """Read ``--camera FILE.json`` (module docstring); errors name the file."""
    p = Path(path)
    try:
        data = read_json(p)
    except FileNotFoundError:
        raise InputError(f"--camera: {p}: no such file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"--camera: {p}: not readable JSON ({exc})") from None
    return CameraMount.from_dict(data, source=f"--camera: {p}")
