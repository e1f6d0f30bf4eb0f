"""Camera-centred coordinates and ego-motion compensation of image parameters from known attitude.

Seed 001, Section IV: "Ego motion of own craft was compensated in (x, y) centroid position but was not
compensated in intruder size (S_x, S_y)", with "the own craft attitude known without errors". The
rate estimator differentiates x, y, S_x, S_y; a roll or yaw of the own craft moves the whole image and
would show up as a huge dx/dt. Compensation re-expresses each measurement in a *reference camera*
whose orientation does not move with the own craft's attitude (by default level, with a fixed
heading), so that only the intruder's relative motion remains.

Frames (all right-handed):

* **camera** ``C``: X_C right (image x, columns), Y_C down (image y, rows), Z_C along the optical axis.
  The pinhole model of seed 001, eq. (1): ``x = f X/Z``, ``y = f Y/Z`` with (x, y) relative to the
  principal point.
* **body** ``B``: x forward, y right, z down. The default camera looks straight ahead:
  X_C = y_B, Y_C = z_B, Z_C = x_B (:data:`CAMERA_TO_BODY`).
* **earth** ``E``: north, east, down (NED). Body attitude by the aerospace 3-2-1 Euler angles
  (yaw ψ, pitch θ, roll φ): ``R_EB = Rz(ψ) Ry(θ) Rx(φ)``.
* **reference camera** ``C_ref``: the camera of a virtual craft with zero roll and pitch and heading
  ψ_ref, ``R_E,Cref = Rz(ψ_ref) · CAMERA_TO_BODY``.

Compensation of one image point (x, y) (camera-centred): form the ray ``d_C = (x, y, f)``, rotate it
``d_ref = R · d_C`` with ``R = R_Cref,C = R_E,Cref^T · R_EB · R_BC``, and re-project
``x' = f d_ref,x / d_ref,z``, ``y' = f d_ref,y / d_ref,z``. For a pure yaw by θ this is
``x' = f tan(atan(x/f) + θ)``.

Sizes are not compensated by default (the paper). With ``compensate_size=True`` the outline of the
blob is rotated and re-projected and its extents taken: the segmented outline points
(:attr:`Segmentation.edge_points`) when given, else the four corners of the box ``x ± S_x/2,
y ± S_y/2`` (which over-estimates the extents under roll: a rolled box's bounding box is larger).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._numbers import real_number
from ..errors import InvalidValueError, ShapeError
from .extract import ImageParams

__all__ = [
    "CAMERA_TO_BODY",
    "Camera",
    "camera_to_reference_rotation",
    "compensate_ego_motion",
    "compensate_points",
    "euler_to_rotation",
    "to_camera_centred",
]

#: Rotation R_BC from the default forward-looking camera frame to the body frame (columns: X_C, Y_C,
#: Z_C expressed in body axes): X_C = body y (right), Y_C = body z (down), Z_C = body x (forward).
CAMERA_TO_BODY: NDArray[np.float64] = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
CAMERA_TO_BODY.setflags(write=False)


def _finite(name: str, value: object) -> float:
    v = real_number(value)
    if v is None:
        raise InvalidValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(v):
        raise InvalidValueError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class Camera:
    """Pinhole intrinsics: focal length and principal point in pixels (seed 001, eq. (1)).

    Attributes
    ----------
    focal_px : float
        Focal length f in pixels (> 0).
    cx, cy : float
        Principal point in pixel coordinates (centre of pixel (row, col) is (col, row)).
    """

    focal_px: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        f = _finite("focal_px", self.focal_px)
        if f <= 0:
            raise InvalidValueError(f"focal_px must be > 0, got {self.focal_px!r}")
        _finite("cx", self.cx)
        _finite("cy", self.cy)

    @classmethod
    def for_image(cls, width: int, height: int, *, focal_px: float) -> Camera:
        """Camera with the principal point at the image centre, ``((width-1)/2, (height-1)/2)``."""
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise InvalidValueError(f"{name} must be a positive integer, got {v!r}")
        return cls(focal_px=focal_px, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)

    def to_json(self) -> str:
        """Serialise to JSON."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Camera:
        """Build from the JSON of :meth:`to_json`."""
        try:
            data = json.loads(text)
        except (TypeError, ValueError) as exc:  # None: TypeError; not JSON: JSONDecodeError
            raise InvalidValueError(f"Camera JSON: not readable ({exc})") from None
        if not isinstance(data, dict) or set(data) != {"focal_px", "cx", "cy"}:
            raise InvalidValueError("Camera JSON must be an object with keys focal_px, cx, cy")
        return cls(**data)


def _numbers(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a float64 array; a typed error for what is not real numbers (a string, a ragged list:
    numpy's ValueError; '1.5' or a complex array would have been taken silently)."""
    try:
        a = np.asarray(value)
        if a.dtype.kind in "iufO":
            return a.astype(np.float64)
    except (TypeError, ValueError):
        pass
    got = f"an array of dtype {value.dtype}" if isinstance(value, np.ndarray) else type(value).__name__
    raise InvalidValueError(f"{name} must be real numbers, got {got}")


def _rotation(name: str, rotation: ArrayLike) -> NDArray[np.float64]:
    r = _numbers(name, rotation)
    if r.shape != (3, 3):
        raise ShapeError(f"{name} must have shape (3, 3), got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise InvalidValueError(f"{name} contains NaN or infinite values")
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) <= 0:
        raise InvalidValueError(f"{name} must be a proper rotation matrix (orthonormal, det = +1)")
    return r


def euler_to_rotation(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """Body-to-earth (NED) rotation ``R_EB = Rz(yaw) Ry(pitch) Rx(roll)`` (aerospace 3-2-1), radians."""
    phi = _finite("roll", roll)
    theta = _finite("pitch", pitch)
    psi = _finite("yaw", yaw)
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    rz = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cf, -sf], [0.0, sf, cf]])
    return rz @ ry @ rx


def camera_to_reference_rotation(
    roll: float,
    pitch: float,
    yaw: float,
    *,
    reference_yaw: float = 0.0,
    camera_to_body: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Rotation ``R_Cref,C`` from the camera frame at the current attitude to the reference camera.

    ``R = (Rz(reference_yaw) R_BC)^T · R_EB(roll, pitch, yaw) · R_BC``: the reference camera is the same
    camera mounted on a level craft heading ``reference_yaw`` (module docstring). Angles in radians.

    Parameters
    ----------
    roll, pitch, yaw : float
        Own-craft attitude (aerospace 3-2-1 Euler angles, NED).
    reference_yaw : float
        Heading of the reference camera (e.g. the path heading before the encounter).
    camera_to_body : array (3, 3), optional
        Mounting rotation R_BC; defaults to :data:`CAMERA_TO_BODY` (forward-looking).
    """
    r_bc = CAMERA_TO_BODY if camera_to_body is None else _rotation("camera_to_body", camera_to_body)
    r_eb = euler_to_rotation(roll, pitch, yaw)
    r_e_ref = euler_to_rotation(0.0, 0.0, _finite("reference_yaw", reference_yaw)) @ r_bc
    return r_e_ref.T @ r_eb @ r_bc


def compensate_points(
    x: ArrayLike, y: ArrayLike, rotation: ArrayLike, *, focal_px: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotate camera-centred image points into the reference camera and re-project (module docstring).

    ``d = R (x, y, f)^T``; ``x' = f d_x / d_z``, ``y' = f d_y / d_z`` — the inverse pinhole of seed 001
    eq. (1), a rotation, and eq. (1) again.

    Parameters
    ----------
    x, y : array_like
        Camera-centred coordinates (pixels), broadcastable.
    rotation : array (3, 3)
        ``R_Cref,C`` (e.g. from :func:`camera_to_reference_rotation`).
    focal_px : float
        Focal length in pixels.

    Raises
    ------
    InvalidValueError
        For inputs that are not finite real numbers, a non-rotation, a point that the rotation carries
        behind the reference camera (``d_z <= 0``), or one whose re-projection is not finite.
    ShapeError
        When ``x`` and ``y`` do not broadcast.
    """
    f = _finite("focal_px", focal_px)
    if f <= 0:
        raise InvalidValueError(f"focal_px must be > 0, got {focal_px!r}")
    r = _rotation("rotation", rotation)
    xn, yn = _numbers("x", x), _numbers("y", y)
    try:
        xa, ya = np.broadcast_arrays(xn, yn)
    except ValueError:
        raise ShapeError(f"x and y must be broadcastable, got shapes {xn.shape} and {yn.shape}") from None
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
        raise InvalidValueError("x and y must be finite")
    with np.errstate(over="ignore", invalid="ignore"):
        d = r @ np.stack([xa.ravel(), ya.ravel(), np.full(xa.size, f)])
        if np.any(d[2] <= 0.0):
            raise InvalidValueError("rotation carries the line of sight behind the reference camera (d_z <= 0)")
        xo = (f * d[0] / d[2]).reshape(xa.shape)
        yo = (f * d[1] / d[2]).reshape(xa.shape)
    if not (np.all(np.isfinite(xo)) and np.all(np.isfinite(yo))):  # x = 1e308 gave inf
        raise InvalidValueError("x, y: too large to compensate (the re-projected point is not finite)")
    return xo, yo


def _points(name: str, a: ArrayLike) -> NDArray[np.float64]:
    pts = _numbers(name, a)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise ShapeError(f"{name} must have shape (n, 2) with n >= 1, got {pts.shape}")
    return pts


def to_camera_centred(params: ImageParams, camera: Camera) -> ImageParams:
    """Shift pixel-frame image parameters to the principal point: ``x - c_x``, ``y - c_y`` (sizes unchanged)."""
    if not isinstance(params, ImageParams):
        raise InvalidValueError(f"params must be ImageParams, got {type(params).__name__}")
    if not isinstance(camera, Camera):  # None was an AttributeError
        raise InvalidValueError(f"camera must be a Camera, got {type(camera).__name__}")
    if params.frame != "pixel":
        raise InvalidValueError(f"params must be in the 'pixel' frame, got frame={params.frame!r}")
    return dataclasses.replace(params, x=params.x - camera.cx, y=params.y - camera.cy, frame="centred")


def compensate_ego_motion(
    params: ImageParams,
    camera: Camera,
    rotation: ArrayLike,
    *,
    compensate_size: bool = False,
    edge_points: ArrayLike | None = None,
) -> ImageParams:
    """Ego-motion-compensated image parameters in the reference camera (seed 001, Section IV).

    The centroid is rotated and re-projected (:func:`compensate_points`). Sizes are kept as measured
    (the paper) unless ``compensate_size`` — then the outline (``edge_points``, pixel-frame ``(x, y)``
    rows as in :attr:`Segmentation.edge_points`, else the four box corners) is rotated and S_x, S_y are
    its extents in the reference camera.

    Parameters
    ----------
    params : ImageParams
        Measured parameters in the ``"pixel"`` or ``"centred"`` frame.
    camera : Camera
        Intrinsics of the camera that took the frame.
    rotation : array (3, 3)
        ``R_Cref,C`` for the frame's attitude (:func:`camera_to_reference_rotation`).
    compensate_size : bool
        Also compensate S_x, S_y (the fix proposed in seed 001, Section VI).
    edge_points : array (n, 2) or pair of arrays, optional
        Outline points in pixel coordinates used when ``compensate_size``: one array (both extents
        from all points), or ``(row_edges, col_edges)`` (:attr:`Segmentation.row_edge_points`,
        :attr:`Segmentation.col_edge_points`) — S_x from the rotated per-row edges and S_y from the
        rotated per-column edges, each measured across the edges that define it (better under roll,
        where a row crosses a long, slanted, blurred side at a grazing angle).

    Returns
    -------
    ImageParams
        ``frame="reference"``; a not-``ok`` input is returned with its centroid compensated and NaN sizes.
    """
    if not isinstance(params, ImageParams):
        raise InvalidValueError(f"params must be ImageParams, got {type(params).__name__}")
    if not isinstance(camera, Camera):
        raise InvalidValueError(f"camera must be a Camera, got {type(camera).__name__}")
    px, py = _finite("params.x", params.x), _finite("params.y", params.y)  # 'a' was a TypeError
    if params.frame == "pixel":
        xc, yc = px - camera.cx, py - camera.cy
    elif params.frame == "centred":
        xc, yc = px, py
    else:
        raise InvalidValueError(
            f"params must be in the 'pixel' or 'centred' frame, got frame={params.frame!r}"
        )
    xr, yr = compensate_points(xc, yc, rotation, focal_px=camera.focal_px)
    sx, sy = params.sx, params.sy
    if compensate_size and params.ok:
        if edge_points is not None:
            if isinstance(edge_points, tuple) and len(edge_points) == 2:
                for_x, for_y = (_points(f"edge_points[{i}]", p) for i, p in enumerate(edge_points))
            else:
                for_x = for_y = _points("edge_points", edge_points)
        else:
            hx, hy = _finite("params.sx", params.sx) / 2.0, _finite("params.sy", params.sy) / 2.0
            for_x = for_y = np.array(
                [
                    [px - hx, py - hy],
                    [px + hx, py - hy],
                    [px - hx, py + hy],
                    [px + hx, py + hy],
                ]
            ) + ((camera.cx, camera.cy) if params.frame == "centred" else (0.0, 0.0))
        qx, _ = compensate_points(
            for_x[:, 0] - camera.cx, for_x[:, 1] - camera.cy, rotation, focal_px=camera.focal_px
        )
        _, qy = compensate_points(
            for_y[:, 0] - camera.cx, for_y[:, 1] - camera.cy, rotation, focal_px=camera.focal_px
        )
        with np.errstate(over="ignore"):
            sx = float(qx.max() - qx.min())
            sy = float(qy.max() - qy.min())
        if not (math.isfinite(sx) and math.isfinite(sy)):  # extents of +-1e308 gave inf
            raise InvalidValueError("compensate_size: the compensated size is not finite (the outline is too large)")
    return dataclasses.replace(params, x=float(xr), y=float(yr), sx=sx, sy=sy, frame="reference")
