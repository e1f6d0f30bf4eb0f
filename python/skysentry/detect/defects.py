"""Defective sensor pixels of the real-video profile: found online, their evidence removed.

A stuck, hot or dead pixel (common in uncooled thermal sensors without a factory bad-pixel map) is a
one-pixel spike that stays at the same place **in the image**. The clutter background cannot remove
it: that background lives in scene coordinates and moves with the camera. When the camera moves, the
stuck pixel moves against the scene and so keeps its evidence. The morphology answers to such a spike
as strongly as to a point target. Four stuck pixels injected into each of the 68 thermal dev clips gave
the detector without this stage 19 false-alarm events (97 an hour) at its shipped thresholds, every
off-target peak on an injected pixel or next to it; with it 6, most in the first frames a mark needs
(docs/evaluation.md, "Defective pixels").

:class:`DefectivePixels` marks a pixel as defective when, in the evidence ``z`` (morphology ÷ local
level, in noise levels), it has been an **isolated spike** for ``frames`` consecutive frames at exactly
the same pixel, while the camera moved by at least ``motion`` px over those frames. An isolated spike
means ``z`` exceeds the largest of its 8 neighbours by more than ``contrast`` and is more than twice
it. Each of the three conditions tells a sensor defect from a real target:

* *isolated*: optics spread a real target over two pixels or more, the second at half the first's
  evidence or more;
* *the same pixel for ``frames`` frames*: a target the camera follows still moves by a pixel or more in
  that time, because tracking is never that exact;
* *while the camera moved*: with a still camera a defect behaves like any static feature, and the
  clutter background removes it. So nothing is marked then, and a still point target seen by a still
  camera is never taken for a defect.

A marked pixel's evidence is replaced by the largest of its 8 neighbours. This is done before the clutter
background learns the frame, so the background never holds the spike. A marked pixel is released once
it has not been an isolated spike for ``frames`` consecutive frames: a stuck pixel passing over a bright
cloud is no spike for a while, and must not come back as new evidence when it leaves it. The camera's
motion is the clutter background's whole-pixel shift (motion estimate and registration), that is, the
displacement that leaves a stuck pixel unexplained by the background. The defaults are 10 frames
(⅓ s at 30 fps), 2 px and 3 noise levels (the likelihood's dead zone).
"""

from __future__ import annotations

import math

import numpy as np

from .. import _core
from .._numbers import real_number
from ..errors import InvalidValueError

__all__ = ["DefectivePixels", "MAX_FRAMES"]

#: Most consecutive frames :class:`DefectivePixels` can require.
MAX_FRAMES = 255


def check_defects(frames: object, motion: object, contrast: object) -> tuple[int | None, float, float]:
    """The three parameters, validated: ``frames`` an integer in [2, 255] or None (off), ``motion`` and
    ``contrast`` finite and ≥ 0 (typed errors naming the argument)."""
    if frames is not None:
        if (
            isinstance(frames, bool)
            or not isinstance(frames, int | np.integer)
            or not 2 <= int(frames) <= MAX_FRAMES
        ):
            raise InvalidValueError(
                f"defect_frames: must be an integer in [2, {MAX_FRAMES}] or None (off), got {frames!r}"
            )
        frames = int(frames)
    m = real_number(motion)
    if m is None or not math.isfinite(m) or m < 0:
        raise InvalidValueError(f"defect_motion: must be a finite number ≥ 0, got {motion!r}")
    c = real_number(contrast)
    if c is None or not math.isfinite(c) or c < 0:
        raise InvalidValueError(f"defect_contrast: must be a finite number ≥ 0, got {contrast!r}")
    return frames, m, c


class DefectivePixels:
    """Online marking of defective pixels in the evidence, and their removal (module docs)."""

    def __init__(
        self, shape: tuple[int, int], *, frames: int = 10, motion: float = 2.0, contrast: float = 3.0
    ) -> None:
        f, m, c = check_defects(frames, motion, contrast)
        if f is None:
            raise InvalidValueError("defect_frames: DefectivePixels needs a number of frames (None is off)")
        self.shape = (int(shape[0]), int(shape[1]))
        self.frames = f
        self.motion = m
        self.contrast = c
        self.reset()

    def reset(self) -> None:
        # sparse state (spikes are few): flat indices, sorted, of the pixels that were isolated spikes
        # at the last frame and for how many consecutive frames; of the marked pixels and for how many
        # consecutive frames each has not been a spike
        self._spikes = np.zeros(0, np.intp)
        self._count = np.zeros(0, np.int64)
        self._marks = np.zeros(0, np.intp)
        self._quiet = np.zeros(0, np.int64)
        # the camera's integrated displacement at the last `frames` frames
        self._pos = [(0.0, 0.0)]

    @property
    def marked(self) -> np.ndarray:
        """The pixels marked defective after the last update (a boolean image)."""
        m = np.zeros(self.shape, bool)
        m.flat[self._marks] = True
        return m

    def _ring_max(self, z: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """The largest of the 8 neighbours of the interior pixels ``idx`` (flat indices)."""
        w = self.shape[1]
        flat = z.ravel()
        best = np.full(idx.shape, -np.inf, np.float32)
        for off in (-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1):
            np.maximum(best, flat[idx + off], out=best)
        return best

    def update(self, z: np.ndarray, dy: float, dx: float) -> np.ndarray:
        """Mark with frame ``z`` (float32 evidence ≥ 0, modified in place) and the scene's shift
        ``(dy, dx)`` against the image since the previous frame; returns ``z`` with the marked pixels'
        evidence replaced by their neighbours' maximum."""
        if z.shape != self.shape:
            raise InvalidValueError(f"z: shape {z.shape} differs from the detector's {self.shape}")
        if z.dtype != np.float32 or not z.flags.c_contiguous:
            raise InvalidValueError("z: expected a C-contiguous float32 image (it is modified in place)")
        py, px = self._pos[-1]
        self._pos.append((py + float(dy), px + float(dx)))
        if len(self._pos) > self.frames:
            del self._pos[0]
        # the isolated spikes (one Rust pass: above every neighbour by `contrast` and by a factor of two,
        # so a target spread over two pixels, its second one at half its evidence or more, is not one;
        # the image's outer rows and columns never are, their neighbourhood being cut)
        spikes = _core.isolated_spikes(z, float(self.contrast)).astype(np.intp)
        # consecutive frames as a spike (counted on from the last frame where it was one already)
        n = len(self._spikes)
        if n:
            at = np.minimum(np.searchsorted(self._spikes, spikes), n - 1)
            count = np.where(self._spikes[at] == spikes, self._count[at] + 1, 1)
        else:
            count = np.ones(len(spikes), np.int64)
        self._spikes, self._count = spikes, count
        # marked pixels: quiet frames counted, released after `frames` of them (a stuck pixel over a
        # bright cloud is no spike for a while, and must not come back as new evidence when it leaves it)
        if len(self._marks):
            still = np.isin(self._marks, spikes, assume_unique=True)
            self._quiet = np.where(still, 0, self._quiet + 1)
            keep = self._quiet < self.frames
            self._marks, self._quiet = self._marks[keep], self._quiet[keep]
        # the scene's displacement over the last `frames` frames (a run that long covers them)
        (y0, x0), (y1, x1) = self._pos[0], self._pos[-1]
        if len(self._pos) >= self.frames and math.hypot(y1 - y0, x1 - x0) >= self.motion:
            new = spikes[count >= self.frames]
            new = new[~np.isin(new, self._marks, assume_unique=True)]
            if len(new):
                marks = np.concatenate([self._marks, new])
                order = np.argsort(marks, kind="stable")
                self._marks = marks[order]
                self._quiet = np.concatenate([self._quiet, np.zeros(len(new), np.int64)])[order]
        if len(self._marks):
            z.ravel()[self._marks] = self._ring_max(z, self._marks)
        return z
