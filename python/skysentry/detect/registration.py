"""Frame-to-background registration of the clutter background (real-video profile).

:class:`~skysentry.detect.clutter.ClutterBackground` moves its background ``B`` by the *integrated*
frame-to-frame camera motion. Every estimate is off by a few tenths of a pixel, and the sum of those
errors is a random walk: over the background's memory (``1/α`` = 20 frames) it drifts by about a
pixel, and a mast, a pole or a wire one pixel wide is then no longer cancelled by the dilated
background. Measured on real pan/tilt footage (docs/evaluation.md, "Frame-to-background
registration"): the pole top of IR_HELICOPTER_028 kept an evidence of ≈ 22 noise levels while the
camera panned 1.3 px/frame past it; registered, ≈ 7.

Mosaicking and video stabilisation remove such drift by registering each frame against the model,
not only against the previous frame. :func:`align_offset` does it as a local refinement of the
predicted whole-pixel shift ``(dy, dx)``: among the offsets within ``±radius`` it picks the one that
minimises the mean absolute difference between the frame's evidence ``z`` and the moved background,

``C(oy, ox) = mean_Ω |z(r, c) − B(r − dy − oy, c − dx − ox)|``,

``Ω`` the rows from ``first_row`` down (the ground band where there is one: the rigid scene, not the
drifting clouds) inside ``border``, restricted to where every candidate's source pixel is inside the
image so that the costs compare. The L1 cost on the *evidence* is dominated by the sharp static
structure that the background exists to cancel; sky noise and a small moving target hardly change
it. Ties (relative 1e-9) keep the prediction, then the smaller ``|oy| + |ox|``.

The kernel is ``skysentry._core.align_search`` (Rust, one parallel pass for all candidates);
:func:`align_costs_reference` is the numpy formula it is tested against.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..errors import InvalidValueError, ShapeError

__all__ = ["MAX_RADIUS", "align_costs_reference", "align_offset", "choose_offset"]

#: the largest search radius accepted (whole pixels)
MAX_RADIUS = 8


def _check(z: np.ndarray, bg: np.ndarray, radius: int) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(radius, bool) or not isinstance(radius, int | np.integer) or not 0 <= radius <= MAX_RADIUS:
        raise InvalidValueError(f"clutter_register: must be an integer in [0, {MAX_RADIUS}], got {radius!r}")
    z = np.ascontiguousarray(z, dtype=np.float32)
    bg = np.ascontiguousarray(bg, dtype=np.float32)
    if z.ndim != 2:
        raise ShapeError(f"evidence: expected a 2-D array, got {z.ndim}-D")
    if bg.shape != z.shape:
        raise ShapeError(f"background: shape {bg.shape} differs from the evidence's {z.shape}")
    return z, bg


def align_offset(
    z: np.ndarray,
    bg: np.ndarray,
    dy: int,
    dx: int,
    *,
    radius: int = 1,
    first_row: int = 0,
    border: int = 4,
    backend: str = "rust",
) -> tuple[int, int]:
    """The whole-pixel offset ``(oy, ox)`` to add to the predicted background shift ``(dy, dx)``
    (module docstring). ``(0, 0)`` when ``radius`` is 0 or no region is common to every candidate."""
    z, bg = _check(z, bg, radius)
    h, w = z.shape
    if abs(int(dy)) >= h or abs(int(dx)) >= w:
        return (0, 0)  # no region common to the frame and the moved background
    if backend == "rust":
        oy, ox, _ = _core.align_search(
            z, bg, int(dy), int(dx), radius=int(radius), first_row=int(first_row), border=int(border)
        )
        return int(oy), int(ox)
    if backend != "numpy":
        raise InvalidValueError(
            f"registration backend: unknown value '{backend}' (expected 'rust' or 'numpy')"
        )
    costs = align_costs_reference(z, bg, dy, dx, radius=radius, first_row=first_row, border=border)
    return (0, 0) if costs is None else choose_offset(costs)


def align_costs_reference(
    z: np.ndarray, bg: np.ndarray, dy: int, dx: int, *, radius: int = 1, first_row: int = 0, border: int = 4
) -> np.ndarray | None:
    """``C(oy, ox)`` as a ``(2r+1, 2r+1)`` float64 array (numpy reference of the Rust kernel), or
    None when no region is common to every candidate."""
    z, bg = _check(z, bg, radius)
    h, w = z.shape
    r = int(radius)
    if r == 0:
        return None
    r_lo, r_hi = max(first_row, border, dy + r, 0), min(h - border, h + dy - r)
    c_lo, c_hi = max(border, dx + r, 0), min(w - border, w + dx - r)
    if r_lo >= r_hi or c_lo >= c_hi:
        return None
    zz = z[r_lo:r_hi, c_lo:c_hi].astype(np.float64)
    out = np.empty((2 * r + 1, 2 * r + 1))
    for i, oy in enumerate(range(-r, r + 1)):
        for j, ox in enumerate(range(-r, r + 1)):
            sy, sx = dy + oy, dx + ox
            src = bg[r_lo - sy : r_hi - sy, c_lo - sx : c_hi - sx].astype(np.float64)
            out[i, j] = np.abs(zz - src).mean()
    return out


def choose_offset(costs: np.ndarray) -> tuple[int, int]:
    """The offset of least cost of a ``(2r+1, 2r+1)`` cost array; ties (relative 1e-9) keep the
    zero offset, then the smaller ``|oy| + |ox|``, then the first in row-major order."""
    k = costs.shape[0]
    r = k // 2
    order = sorted(
        ((oy, ox) for oy in range(-r, r + 1) for ox in range(-r, r + 1)), key=lambda o: abs(o[0]) + abs(o[1])
    )
    best, best_c = (0, 0), float(costs[r, r])
    for oy, ox in order:
        c = float(costs[oy + r, ox + r])
        if c < best_c - 1e-9 * abs(best_c):
            best, best_c = (oy, ox), c
    return best
