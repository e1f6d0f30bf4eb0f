"""Miss distances of ``COLLISION`` from a bearing-only track: the decision's CPA × an assumed intruder size.

A single camera measures no range, but seed 001's decision estimates the closest point of approach in
units of the intruder's size: with the pinhole model of eq. (2),

    x = −f (R_x/V_z · CPA/t_TC − V_x/V_z),   S_x = −f R_x/(V_z t_TC),

the rates give eq. (3), ``CPA_x = (dx/dt)/(dS_x/dt) = X_a/R_x`` (and ``CPA_y = (dy/dt)/(dS_y/dt) =
Y_a/R_y``), where (X_a, Y_a) is where the intruder crosses the plane Z = 0 of the decision's camera frame
(the plane through the own craft perpendicular to that frame's optical axis). Given an assumed intruder
size R [m] (``skysentry watch --intruder-size``, default :data:`DEFAULT_INTRUDER_SIZE_M`):

* ``X_a = CPA_x · R`` — R is the intruder's horizontal extent, the one S_x measures;
* ``Y_a = CPA_y · R · S_y/S_x`` — its vertical extent follows from the measured aspect ratio, since
  S_x = f R_x/Z and S_y = f R_y/Z at the same range Z;
* the miss vector m_D = (X_a, Y_a, 0) (camera axes: X right, Y down, Z forward) is rotated into the
  local level frame (north, east, down) by ``R_ND``: with the autopilot's attitude the decision works in
  the *reference* camera (the camera with its mounting on a level craft heading ψ_ref, the heading when
  the track started; :func:`skysentry.imageparams.camera_to_reference_rotation`), so R_ND = Rz(ψ_ref)·R_BC;
  image-only, in the camera itself, and R_ND = R_BC (the mounting only: the craft is assumed level);
* ``horizontal_minimum_delta = hypot(m_N, m_E)``, ``altitude_minimum_delta = |m_D|`` [m], both ≥ 0, as
  ArduPilot's AP_Avoidance fills them (``closest_approach_xy``, ``fabs`` of ``closest_approach_z``).

For a level camera looking along the path this is the lateral and the vertical offset of the intruder's
straight path; a camera pitched by θ puts part of Y_a into the horizontal (the plane Z = 0 tilts with the
axis). It is the paper's miss distance at Z = 0, equal to the minimum distance when the relative velocity
is along the optical axis and larger otherwise. It scales with R: the default, the smallest intruder the
decision is designed for, makes the reported distances a lower bound of the true ones for every larger
intruder — the conservative side for an alert.

**Unknown.** Where no estimate exists (no track, fewer than N samples, a size that does not grow: the
decision has no CPA) both fields are NaN. The ``COLLISION`` definition in pymavlink's ``common.xml``
gives these two fields no ``invalid`` value of their own; NaN is the common dialect's convention for an
unknown float (74 fields carry ``invalid="NaN"``, e.g. ``WIND_COV``: "NAN if unknown").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidValueError

__all__ = ["DEFAULT_INTRUDER_SIZE_M", "MissDistance", "check_intruder_size", "miss_distance"]

#: Default assumed intruder size R [m]: seed 001's small-UAV intruder (Section V, "For UAV intruder
#: R = 1 m"), the class whose t_Cdec = 4.3 s gives the shipped S_LIM0 = f R_V0/t_Cdec² = 0.51 px/s (eq. 8).
DEFAULT_INTRUDER_SIZE_M = 1.0


@dataclass(frozen=True)
class MissDistance:
    """Miss distance estimate [m] (module docstring).

    ``horizontal``, ``vertical``: the ``COLLISION`` fields (≥ 0); ``camera``: (X_a, Y_a) in the decision's
    camera frame (X right, Y down); ``ned``: the miss vector in the local level frame (north, east, down).
    """

    horizontal: float
    vertical: float
    camera: tuple[float, float]
    ned: tuple[float, float, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "horizontal_m": self.horizontal,
            "vertical_m": self.vertical,
            "camera_m": list(self.camera),
            "ned_m": list(self.ned),
        }


def check_intruder_size(size: float, option: str = "--intruder-size") -> float:
    """A finite intruder size > 0 [m]; the error names ``option``."""
    if isinstance(size, bool) or not isinstance(size, int | float) or not math.isfinite(size) or size <= 0:
        raise InvalidValueError(f"{option}: must be a finite number of metres > 0, got {size!r}")
    return float(size)


def miss_distance(
    cpa: tuple[float, float] | None,
    sizes: tuple[float, float] | None,
    *,
    intruder_size: float,
    rotation: ArrayLike,
) -> MissDistance | None:
    """Miss distance from the decision's CPA (seed 001, eqs. (2)–(3); module docstring).

    Parameters
    ----------
    cpa : (CPA_x, CPA_y) or None
        Eq. (3) from the decision step (None: no estimate → None).
    sizes : (S_x, S_y) or None
        The sizes fed to the decision at that step [px] (their ratio gives R_y/R_x).
    intruder_size : float
        Assumed horizontal size R of the intruder [m].
    rotation : array (3, 3)
        R_ND: the decision's camera frame → the local level NED frame.

    Returns
    -------
    MissDistance or None
        None where any input is missing or not finite.

    Examples
    --------
    >>> from skysentry.imageparams import CAMERA_TO_BODY
    >>> m = miss_distance((30.0, -5.0), (10.0, 4.0), intruder_size=1.0, rotation=CAMERA_TO_BODY)
    >>> round(m.horizontal, 6), round(m.vertical, 6)
    (30.0, 2.0)
    """
    r = check_intruder_size(intruder_size, "intruder_size")
    if cpa is None or sizes is None:
        return None
    cx, cy = (float(v) for v in cpa)
    sx, sy = (float(v) for v in sizes)
    if not all(math.isfinite(v) for v in (cx, cy, sx, sy)) or sx <= 0 or sy <= 0:
        return None
    rot: NDArray[np.float64] = np.asarray(rotation, dtype=np.float64)
    if rot.shape != (3, 3):
        raise InvalidValueError(f"rotation: expected a 3x3 matrix, got shape {rot.shape}")
    x_a = cx * r
    y_a = cy * r * sy / sx
    m = rot @ np.array([x_a, y_a, 0.0])
    return MissDistance(
        horizontal=float(math.hypot(m[0], m[1])),
        vertical=float(abs(m[2])),
        camera=(x_a, y_a),
        ned=(float(m[0]), float(m[1]), float(m[2])),
    )
