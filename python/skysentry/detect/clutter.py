"""Persistent-clutter suppression of the real-video profile: a background of the evidence that moves
with the scene.

Static structure is not an aircraft. A tree top, a mast, the corner of a building, the horizon edge or
the vignetting of a thermal image give a morphology response frame after frame; seed 000's filter,
built to accumulate exactly such persistence, locks onto it. :class:`ClutterBackground` keeps a
running average ``B`` of the evidence ``z`` in scene coordinates — shifted with the camera motion
before each update — and passes on what the scene does not explain:

``e_k = max(z_k − g·D_r(B_{k−1}), 0)``, then ``B_k = (1 − α)·B_{k−1} + α·z_k``

(exponential forgetting, time constant ``1/α`` frames; ``D_r`` the grey dilation — the maximum over
a ``(2r+1)×(2r+1)`` neighbourhood — so a sharp static feature is still cancelled when the motion
estimate is off by up to ``r`` pixels, as in max-filter background subtraction for small-target
detection). A feature that stays put in the scene for
many frames is absorbed into ``B`` and loses its evidence; a target that moves against the scene — an
aircraft crossing it, or one the camera tracks while the scene slides past — keeps it. The first frame
initialises ``B = z`` (so it has no evidence: nothing is known to be new yet).

``B`` is moved by **whole pixels**, the fractional part of the motion being carried to the next
frame: a bilinear warp would blur point clutter every frame (a blurred background no longer cancels a
sharp mast top). Pixels that enter the view get ``B = z`` of their first frame.

With ``register = r > 0`` the whole-pixel shift is refined each frame by registering the background
against the frame itself within ``±r`` pixels (:mod:`.registration`): the integrated frame-to-frame
motion drifts like a random walk, and a one-pixel mast or wire falls out of the dilation's reach
within the background's memory.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .. import _core
from .._numbers import real_number
from ..errors import InvalidValueError, ShapeError
from .config import check_shape
from .registration import MAX_RADIUS, align_offset

__all__ = ["MIN_ALPHA", "ClutterBackground", "shift_integer"]

#: the smallest learning rate: a time constant of 10⁶ frames (9 h at 30 fps); below it the float32
#: update ``(1 − α)·B + α·z`` no longer changes ``B`` (1 − α rounds to 1) and the background is frozen
MIN_ALPHA = 1e-6


def shift_integer(img: np.ndarray, dy: int, dx: int, fill: np.ndarray | float = 0.0) -> np.ndarray:
    """``img`` moved by whole pixels ``(dy, dx)`` (rows down, columns right); uncovered pixels take
    ``fill`` (a scalar or an image of the same shape)."""
    h, w = img.shape
    out = np.array(fill, dtype=img.dtype, copy=True) if np.ndim(fill) else np.full_like(img, fill)
    if abs(dy) >= h or abs(dx) >= w:
        return out
    src_r = slice(max(-dy, 0), h - max(dy, 0))
    dst_r = slice(max(dy, 0), h - max(-dy, 0))
    src_c = slice(max(-dx, 0), w - max(dx, 0))
    dst_c = slice(max(dx, 0), w - max(-dx, 0))
    out[dst_r, dst_c] = img[src_r, src_c]
    return out


#: Largest scene motion per frame [px] :meth:`ClutterBackground.update` takes, as the core's
#: ``motion::MAX_SHIFT`` (1e19 was an OverflowError converting the whole-pixel shift to i64).
MAX_SHIFT = 1.0e6


def _evidence(z: object, shape: tuple[int, int], *, finite: bool = True) -> np.ndarray:
    """``z`` as C-contiguous float32 of ``shape``; a typed error for what is not (a string or a
    ragged list was numpy's ValueError, a complex array dropped its imaginary part) and, with
    ``finite``, for NaN or infinite values (they entered the background and stayed there: a NaN
    evidence pixel became a NaN background for good, silently). The detector's own front end passes
    ``finite=False``: its evidence comes from a frame already checked, and the scan would cost it
    ≈ 1–3 % a frame."""
    try:
        a = np.asarray(z)
        ok = a.dtype.kind in "biuf"
    except (TypeError, ValueError):
        ok = False
    if not ok:
        got = f"an array of dtype {a.dtype}" if isinstance(z, np.ndarray) else type(z).__name__
        raise InvalidValueError(f"evidence: expected a 2-D array of real numbers, got {got}")
    if a.shape != shape:
        raise ShapeError(f"evidence: shape {a.shape} differs from the background's {shape}")
    with np.errstate(over="ignore", invalid="ignore"):  # (beyond float32 → inf, refused below)
        out = np.ascontiguousarray(a, dtype=np.float32)
    # max and min propagate NaN; no frame-sized temporary (np.isfinite would allocate one). Values
    # beyond float32 (1e39 as float64) became inf in the conversion and are refused here too.
    if finite and out.size and not (math.isfinite(float(out.max())) and math.isfinite(float(out.min()))):
        bad = np.argwhere(~np.isfinite(out))[0]
        raise InvalidValueError(
            f"evidence: non-finite value {out[tuple(bad)]} at (row, col) = ({bad[0]}, {bad[1]}) "
            "(or beyond float32's range)"
        )
    return out


def _motion(dy: object, dx: object) -> tuple[float, float]:
    fy, fx = real_number(dy), real_number(dx)  # 'a' or None was a TypeError from math.isfinite
    if fy is None or fx is None:
        raise InvalidValueError(f"motion: expected two numbers (dy, dx), got ({dy!r}, {dx!r})")
    if not (math.isfinite(fy) and math.isfinite(fx)):
        raise InvalidValueError(f"motion: must be finite, got ({dy}, {dx})")
    if max(abs(fy), abs(fx)) > MAX_SHIFT:
        raise InvalidValueError(f"motion: at most {MAX_SHIFT:g} px per frame, got ({dy}, {dx})")
    return fy, fx


class ClutterBackground:
    """Running-average background of the evidence in motion-compensated coordinates.

    Parameters
    ----------
    shape
        Frame shape ``(H, W)``.
    alpha
        Learning rate ``α`` in (0, 1] (time constant ``1/α`` frames). Default 0.05 (20 frames,
        0.7 s at 30 fps): long enough that a target crossing its own size in less than that keeps its
        evidence, short enough to follow a scene that changes.
    gain
        ``g`` in ``e = max(z − g·D_r(B), 0)`` (default 1).
    radius
        ``r`` of the dilation ``D_r`` (default 1: the registration error of a whole-pixel shift is
        at most 0.5 px, plus the motion estimate's own error); 0 = no dilation.
    mode
        ``'scene'``: subtract the scene background ``B`` (everything static in the scene is
        clutter). ``'relative'``: subtract only what the scene background explains beyond a second
        background ``I`` kept in image coordinates, ``max(D_r(B) − D_r(I), 0)`` — a feature is clutter
        only if it stayed put in the scene *while the camera moved*; with a still camera a hovering
        target and a static mast top are indistinguishable by motion and both keep their evidence
        (the sky mask and the other stages must tell them apart).
    backend
        ``'rust'`` (default): one fused, parallel kernel per frame (``skysentry._core.clutter_update``);
        ``'numpy'``: the numpy + OpenCV reference. Both give the same result bit for bit.
    register
        Radius (whole pixels) of the frame-to-background registration that refines each shift
        (:func:`skysentry.detect.registration.align_offset`); 0 (default here; the detector's
        default is 1, ``DetectorConfig.clutter_register``) moves the background by the motion alone.
    first_row
        First row of the region the registration compares (the ground band: rigid scene); 0 = the
        whole frame.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        *,
        alpha: float = 0.05,
        gain: float = 1.0,
        radius: int = 1,
        mode: str = "scene",
        backend: str = "rust",
        register: int = 0,
        first_row: int = 0,
    ) -> None:
        # numpy scalars are the numbers they hold (np.float32(0.5) was refused as "not in (0, 1]")
        alpha, gain, radius, register, first_row = (
            v.item() if isinstance(v, np.generic) else v for v in (alpha, gain, radius, register, first_row)
        )
        if backend not in ("rust", "numpy"):
            raise InvalidValueError(
                f"clutter backend: unknown value '{backend}' (expected 'rust' or 'numpy')"
            )
        self.backend = backend
        if mode not in ("scene", "relative"):
            raise InvalidValueError(f"clutter_mode: unknown value '{mode}' (expected 'scene' or 'relative')")
        self.mode = mode
        self._bg_image: np.ndarray | None = None
        if isinstance(radius, bool) or not isinstance(radius, int) or not 0 <= radius <= 16:
            raise InvalidValueError(f"clutter_radius: must be an integer in [0, 16], got {radius!r}")
        self.radius = radius
        self._kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8) if radius else None
        if not (isinstance(alpha, int | float) and MIN_ALPHA <= float(alpha) <= 1.0):
            raise InvalidValueError(f"clutter_alpha: must be in [{MIN_ALPHA:g}, 1], got {alpha!r}")
        if not (isinstance(gain, int | float) and math.isfinite(gain) and gain >= 0):
            raise InvalidValueError(f"clutter_gain: must be finite and ≥ 0, got {gain!r}")
        if isinstance(register, bool) or not isinstance(register, int) or not 0 <= register <= MAX_RADIUS:
            raise InvalidValueError(
                f"clutter_register: must be an integer in [0, {MAX_RADIUS}], got {register!r}"
            )
        if isinstance(first_row, bool) or not isinstance(first_row, int) or first_row < 0:
            raise InvalidValueError(f"first_row: must be a non-negative integer, got {first_row!r}")
        self.register = register
        self.first_row = first_row
        #: frames whose shift the registration corrected (diagnostics)
        self.corrections = 0
        self.shape = check_shape(shape)  # None was a TypeError, (inf, 5) an OverflowError
        self.alpha = float(alpha)
        self.gain = float(gain)
        self._bg: np.ndarray | None = None
        self._spare: np.ndarray | None = None  # a buffer for the next background (update_evidence)
        self._carry = [0.0, 0.0]
        self.last_shift = (0, 0)

    def reset(self) -> None:
        self._bg = None
        self._spare = None
        self._bg_image = None
        self._carry = [0.0, 0.0]
        self.corrections = 0
        #: the whole-pixel shift ``(iy, ix)`` the background took at the last frame (motion and
        #: registration): how far the scene moved against the image (:mod:`.defects` reads it)
        self.last_shift = (0, 0)

    @property
    def background(self) -> np.ndarray | None:
        """A copy of the current background ``B`` (None before the first frame)."""
        return None if self._bg is None else self._bg.copy()

    def _whole_shift(self, z: np.ndarray, dy: float, dx: float) -> tuple[int, int]:
        """The whole-pixel shift of the background this frame: the motion plus the carried fraction,
        rounded (the rest carried on), refined by the registration when ``register > 0`` — the one
        place :meth:`update` and :meth:`update_evidence` take it from."""
        assert self._bg is not None
        self._carry[0] += dy
        self._carry[1] += dx
        iy, ix = round(self._carry[0]), round(self._carry[1])
        self._carry[0] -= iy
        self._carry[1] -= ix
        if self.register:
            oy, ox = align_offset(
                z, self._bg, iy, ix, radius=self.register, first_row=self.first_row, backend=self.backend
            )
            if oy or ox:
                self.corrections += 1
                iy, ix = iy + oy, ix + ox
        self.last_shift = (iy, ix)
        return iy, ix

    def update_evidence(
        self,
        z: np.ndarray,
        dy: float,
        dx: float,
        *,
        kappa: float,
        cap: float,
        floor: float,
        mask: np.ndarray | None = None,
        search_mask: np.ndarray | None = None,
        y_out: np.ndarray | None = None,
        _checked: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, tuple[float, tuple[int, int]]]:
        """:meth:`update` and the real front end's next stages in one Rust pass
        (``skysentry._core.clutter_evidence``): returns ``(e, y, (max, peak))`` with ``e`` the
        suppressed evidence zeroed outside ``mask``, ``y`` its bounded likelihood
        (:func:`skysentry.detect.evidence.bounded_likelihood`) and the first maximum of ``e`` over
        ``search_mask`` (boolean, C-contiguous; None = everywhere) — the values of the separate
        stages, bit for bit (tests/test_realvideo_speed.py). ``y_out``: a float32 buffer to write
        ``y`` into (the new background goes into the previous frame's buffer: no allocation for
        either). The numpy backend and the first frame run the separate stages."""
        from .evidence import _check_likelihood, bounded_likelihood  # (evidence imports nothing from here)

        _check_likelihood(kappa, cap, floor)
        z = _evidence(z, self.shape, finite=not _checked)  # (_checked: the detector's front end)
        dy, dx = _motion(dy, dx)
        if mask is not None and np.shape(mask) != self.shape:  # the first frame's was numpy's ValueError
            raise ShapeError(f"mask: shape {np.shape(mask)} differs from the background's {self.shape}")
        if self.backend != "rust" or self._bg is None:
            e = self.update(z, dy, dx, _checked=True)
            if mask is not None:
                e = e * mask.astype(np.float32)
            y = bounded_likelihood(e, kappa=kappa, cap=cap, floor=floor)
            return e, y, _core.argmax_masked(e, search_mask)
        iy, ix = self._whole_shift(z, dy, dx)
        old = self._bg
        e, y, self._bg, new_image, base = _core.clutter_evidence(
            z,
            old,
            self._bg_image if self.mode == "relative" else None,
            iy,
            ix,
            alpha=self.alpha,
            gain=self.gain,
            radius=self.radius,
            kappa=float(kappa),
            cap=float(cap),
            floor=float(floor),
            mask=mask,
            search_mask=search_mask,
            y_out=y_out,
            bg_out=self._spare,
        )
        self._spare = old  # B_{k−1}, no longer needed: the next frame's output buffer
        if new_image is not None:
            self._bg_image = new_image
        return e, y, base

    def update(self, z: np.ndarray, dy: float = 0.0, dx: float = 0.0, *, _checked: bool = False) -> np.ndarray:
        """Feed the evidence of the next frame and the scene motion since the previous one; return
        the clutter-suppressed evidence ``e`` (float32, ≥ 0). Raises
        :class:`~skysentry.errors.InvalidValueError` for NaN or infinite evidence."""
        z = _evidence(z, self.shape, finite=not _checked)
        dy, dx = _motion(dy, dx)
        a = np.float32(self.alpha)
        if self._bg is None:
            self._bg = z.copy()
            if self.mode == "relative":
                self._bg_image = z.copy()
                return z.copy()  # nothing is known to be clutter yet
            return np.zeros_like(z)
        iy, ix = self._whole_shift(z, dy, dx)
        if self.backend == "rust":
            e, self._bg, new_image = _core.clutter_update(
                z,
                self._bg,
                self._bg_image if self.mode == "relative" else None,
                iy,
                ix,
                alpha=self.alpha,
                gain=self.gain,
                radius=self.radius,
            )
            if new_image is not None:
                self._bg_image = new_image
            return e
        bg = self._bg if (iy == 0 and ix == 0) else shift_integer(self._bg, iy, ix, fill=z)
        # (a copy without dilation: the relative mode subtracts in place, which must not touch B)
        ref = (
            bg.copy()
            if self._kernel is None
            else cv2.dilate(bg, self._kernel, borderType=cv2.BORDER_REPLICATE)
        )
        if self.mode == "relative":
            assert self._bg_image is not None
            # what the scene explains beyond what the image explains: 0 where the camera is still
            iref = self._bg_image
            if self._kernel is not None:
                iref = cv2.dilate(iref, self._kernel, borderType=cv2.BORDER_REPLICATE)
            np.subtract(ref, iref, out=ref)
            np.maximum(ref, 0.0, out=ref)
            self._bg_image *= np.float32(1.0) - a
            self._bg_image += a * z
        e = z - np.float32(self.gain) * ref
        np.maximum(e, 0.0, out=e)
        bg *= np.float32(1.0) - a
        bg += a * z
        self._bg = bg
        return e
