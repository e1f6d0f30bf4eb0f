"""Ground-anchored vertical structure of the real-video profile: mast, pole and lamp-post tops.

A ground-based camera sees masts, lamp posts and poles standing above the horizon. The morphology
answers along their whole length (a thin dark or warm line) and most strongly at their tops (a lamp
head, an antenna): a small, high-contrast feature in open sky, exactly what a distant aircraft looks
like in one frame. The clutter background removes them while the camera holds still, but not in the
frames after the camera re-points, and the single-target filter then holds them as firmly as a
target. With the target painted out of the dev clips, mast and lamp-post tops were the largest group
of far false alarms at the shipped thresholds (docs/evaluation.md, "Clutter without the target").

What tells such a top from an aircraft is not the top itself but what it stands on. The line under
it runs down to the ground. A helicopter seen from behind is also a short vertical line (its tail
boom), but it floats in the sky. :class:`GroundPoles` therefore marks, in each frame's evidence ``z``
(morphology ÷ local level, in noise levels):

1. the pixels with ``z ≥ level``, widened by one pixel to each side, so that a line tilted by up to
   about ``2 / length`` rad (a rolled camera, a leaning pole) stays one run;
2. of those, the vertical runs at least ``length`` pixels long (an opening with a ``length × 1``
   line);
3. of those runs, the 8-connected components that reach the **ground**: a pixel outside the search
   mask (the sky mask's ground and its margin) or one of the frame's bottom two rows;
4. those components grown by ``radius`` pixels (the lamp head or antenna is a few pixels wider than
   the pole), the **zone**.

The clutter background still learns the frame's ``z`` everywhere. The zone only sets the evidence
``e`` after it to 0, so the zone's flicker from frame to frame never makes a structure new to the
background. An aircraft in front of a mast loses its evidence for those frames. The defaults are
15 px, 2 noise levels and 3 px: several times the height of a MEDIUM-distance aircraft's own
vertical lines, the likelihood's dead zone less one, and the half-width of a lamp head.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .._numbers import real_number
from ..errors import InvalidValueError

__all__ = ["GroundPoles", "MAX_LENGTH", "check_poles", "zone_reference"]

#: Longest vertical run :class:`GroundPoles` can require (pixels).
MAX_LENGTH = 1001
#: Largest zone radius (pixels).
MAX_RADIUS = 64


def check_poles(length: object, level: object, radius: object) -> tuple[int | None, float, int]:
    """The three parameters, validated: ``length`` an integer in [3, 1001] or None (off), ``level``
    finite and > 0, ``radius`` an integer in [0, 64] (typed errors naming the argument)."""
    if length is not None:
        if (
            isinstance(length, bool)
            or not isinstance(length, int | np.integer)
            or not 3 <= int(length) <= MAX_LENGTH
        ):
            raise InvalidValueError(
                f"pole_length: must be an integer in [3, {MAX_LENGTH}] or None (off), got {length!r}"
            )
        length = int(length)
    lv = real_number(level)
    if lv is None or not math.isfinite(lv) or not lv > 0:
        raise InvalidValueError(f"pole_level: must be a finite number > 0 (noise levels), got {level!r}")
    if (
        isinstance(radius, bool)
        or not isinstance(radius, int | np.integer)
        or not 0 <= int(radius) <= MAX_RADIUS
    ):
        raise InvalidValueError(f"pole_radius: must be an integer in [0, {MAX_RADIUS}], got {radius!r}")
    return length, lv, int(radius)


class GroundPoles:
    """The zone of ground-anchored vertical structure in a frame's evidence (module docstring).

    ``ground``: the boolean ``(H, W)`` image of the pixels that count as ground (outside the mask;
    None: no mask); the frame's bottom two rows are added to it.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        ground: np.ndarray | None,
        *,
        length: int = 15,
        level: float = 2.0,
        radius: int = 3,
    ) -> None:
        length_, self.level, self.radius = check_poles(length, level, radius)
        if length_ is None:
            raise InvalidValueError("pole_length: GroundPoles needs a length (None is the stage off)")
        self.length = length_
        h, w = shape
        g = np.zeros((h, w), bool) if ground is None else np.array(ground, dtype=bool, copy=True)
        if g.shape != (h, w):
            raise InvalidValueError(f"ground: shape {g.shape} differs from the frame's {(h, w)}")
        # Only the zone inside the mask matters (outside it the evidence is 0 anyway), so the lines
        # are labelled within max(radius, 1) px of it (and in the bottom rows): a piece of an anchored
        # line that reaches into the mask keeps a ground pixel within 1 px of it, so it stays anchored,
        # and the zone inside the mask is that of the whole frame. Ground texture further away is not
        # labelled.
        if ground is None:
            self._region: np.ndarray | None = None
        else:
            r = max(self.radius, 1)
            region = cv2.dilate((~g).view(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8))
            region[max(h - 2, 0) :, :] = 1
            self._region = region
        g[max(h - 2, 0) :, :] = True
        self.ground = g
        anchors = g if self._region is None else g & self._region.view(bool)
        self._anchors = np.flatnonzero(anchors)
        self._widen = np.ones((1, 3), np.uint8)
        self._line = np.ones((self.length, 1), np.uint8)
        self._grow = np.ones((2 * self.radius + 1, 2 * self.radius + 1), np.uint8)
        #: the last frame's zone (None when it was empty)
        self.last_zone: np.ndarray | None = None

    def zone(self, z: np.ndarray) -> np.ndarray | None:
        """The zone of ``z`` (boolean ``(H, W)``), or None when it is empty. Outside the mask's
        ``max(radius, 1)``-px neighbourhood (where the evidence is 0) it is not computed: empty."""
        b = (z >= np.float32(self.level)).view(np.uint8)
        b = cv2.dilate(b, self._widen)
        line = cv2.morphologyEx(b, cv2.MORPH_OPEN, self._line)
        if self._region is not None:
            cv2.bitwise_and(line, self._region, dst=line)
        self.last_zone = None
        if not cv2.countNonZero(line):
            return None
        # the 8-connected components of the lines that hold an anchor pixel, filled from those pixels
        # (OpenCV's flood fill: as labelling every component and keeping the anchored labels, without
        # a look-up over the whole label image)
        flat = line.ravel()
        seeds = self._anchors[flat[self._anchors] == 1]
        if seeds.size == 0:
            return None
        w = line.shape[1]
        for i in seeds.tolist():
            r, c = divmod(i, w)
            if line[r, c] == 1:
                cv2.floodFill(line, None, (c, r), 2, flags=8)
        keep = (line == 2).view(np.uint8)
        zone = cv2.dilate(keep, self._grow).view(bool)
        self.last_zone = zone
        return zone

    def apply(self, e: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        """Set ``e`` to 0 (in place) in the zone of ``z``; return the zone (None when empty)."""
        zone = self.zone(z)
        if zone is not None:
            np.copyto(e, np.float32(0.0), where=zone)
        return zone


def zone_reference(
    z: np.ndarray, ground: np.ndarray | None, *, length: int = 15, level: float = 2.0, radius: int = 3
) -> np.ndarray:
    """The zone by its definition, on the whole frame, with ``scipy.ndimage`` (the reference of the
    tests and the benchmark; :class:`GroundPoles` agrees with it inside the mask, ``~ground``).
    OpenCV's morphology takes the frame's outside as set in an erosion and unset in a dilation:
    scipy's ``border_value``."""
    from scipy import ndimage

    length_, lv, r = check_poles(length, level, radius)
    if length_ is None:
        raise InvalidValueError("pole_length: the reference needs a length")
    zf = np.asarray(z, dtype=np.float32)
    b = ndimage.binary_dilation(zf >= np.float32(lv), structure=np.ones((1, 3), bool))
    vert = np.ones((length_, 1), bool)
    line = ndimage.binary_dilation(ndimage.binary_erosion(b, vert, border_value=1), vert, border_value=0)
    lab, _n = ndimage.label(line, structure=np.ones((3, 3), bool))
    g = np.zeros(zf.shape, bool) if ground is None else np.array(ground, dtype=bool, copy=True)
    g[max(zf.shape[0] - 2, 0) :, :] = True
    seeds = np.unique(lab[line & g])
    keep = np.isin(lab, seeds[seeds > 0])
    return ndimage.binary_dilation(keep, structure=np.ones((2 * r + 1, 2 * r + 1), bool))
