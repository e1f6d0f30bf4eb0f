"""Camera-motion estimation for the real-video profile: global translation by phase correlation.

Real footage moves: a pan/tilt platform that follows its target shifts the scene by many pixels per
frame (one of the Svanström clips jumps 18 px in a frame), and a camera fixed to an aircraft turns
with its attitude. Seed 000's filter assumes a still image, so its posterior stays behind the scene.
:class:`PhaseCorrelationMotion` estimates the translation between consecutive frames by phase
correlation (Kuglin & Hines) of Hanning-windowed copies reduced by ``reduce`` with area averaging
(OpenCV), the integer peak refined to sub-pixel by the side-peak ratio of Foroosh, Zerubia & Berthod
(IEEE TIP 11(3), 2002): ``δ = C(±1) / (C(±1) + C(0))`` toward the larger neighbour. On a textured
640×512 scene reduced to 160×128 it measures sub-pixel shifts to ≈ 0.03 px (tests/test_realvideo.py checks 0.1 px);
``cv2.phaseCorrelate``'s own sub-pixel step was tried first and is biased toward the integer (a
0.5-px shift read as 0.05 px), which would let a clutter background drift off the scene. The
detector then moves the HMM posterior with it before the prediction step (the core's
``HmmFilter.shift``, mass conserving, mass leaving the image to the out-of-image state) and moves its
clutter background by whole pixels.

The estimate is **rejected** (zero motion assumed, counted in :attr:`PhaseCorrelationMotion.failures`)
when the correlation peak is weak (``response < min_response``: a featureless sky, a blurred frame)
or the shift is implausibly large (more than ``max_fraction`` of the reduced frame): a wrong shift
would corrupt the posterior, a missed one only leaves it behind for a frame.

**Ground band** (``DetectorConfig(motion="ground")``): in a sky-dominated frame the correlation peak
follows whatever texture fills the frame — drifting clouds — rather than the rigid scene, and the
estimate of one visible clip (V_HELICOPTER_003) drifts 0.15 px/frame from the motion of a lamp post on
the ground: 5 px in 35 frames, so a clutter background moved with it no longer cancels static structure.
Where the search mask shows ground — a band of rows at the bottom of the frame mostly outside the mask
(:func:`ground_band`) — the correlation is computed on that band alone: a rectangle, so no mask edge
(which would not move) enters the correlation window; otherwise on the whole frame.

Where the camera attitude is known (``skysentry watch`` with an autopilot), the shift comes from the
attitude change instead (:func:`shift_from_attitude`), as ``imageparams/egomotion`` does for the
closed loop.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .. import _core
from ..errors import InvalidValueError, ShapeError

__all__ = [
    "PhaseCorrelationMotion",
    "ground_band",
    "phase_correlate",
    "shift_from_attitude",
    "shift_from_rotation",
]


class PhaseCorrelationMotion:
    """Frame-to-frame global translation ``(dy, dx)`` in full-resolution pixels.

    Parameters
    ----------
    reduce
        Integer reduction factor of the frame before correlation (area average). Default 4: a
        640×512 frame is correlated at 160×128, which still resolves the 0.25-px steps of the peak's
        sub-pixel fit (×4 → 1 px) and costs ≈ 0.3 ms.
    min_response
        Smallest accepted height of the phase-correlation peak (0–1; 1 = a pure translation).
        Default 0.05: noise alone gives peaks of a few 1/√(pixels) ≈ 0.02 at 160×128.
    max_fraction
        Largest accepted shift as a fraction of the reduced frame's size (default 0.25).
    first_row
        Correlate only rows ``first_row:`` of each frame (the ground band of :func:`ground_band`);
        None = the whole frame.
    reuse_spectrum
        The fast path (default True): each frame's windowed FFT is kept as the next frame's
        reference (one forward FFT a frame instead of two) and an integer frame whose sides are
        multiples of a power-of-two ``reduce`` is reduced in Rust (``skysentry._core.area_reduce``)
        instead of ``cv2.resize`` on a float copy; the same numbers bit for bit. False: both FFTs
        and OpenCV, as first written (the reference of the tests).
    """

    def __init__(
        self,
        *,
        reduce: int = 4,
        min_response: float = 0.05,
        max_fraction: float = 0.25,
        first_row: int | None = None,
        reuse_spectrum: bool = True,
    ) -> None:
        if first_row is not None and (
            isinstance(first_row, bool) or not isinstance(first_row, int) or first_row < 0
        ):
            raise InvalidValueError(
                f"motion first_row: must be a non-negative integer or None, got {first_row!r}"
            )
        self.first_row = first_row
        self.reuse_spectrum = bool(reuse_spectrum)
        if isinstance(reduce, bool) or not isinstance(reduce, int) or not 1 <= reduce <= 64:
            raise InvalidValueError(f"motion reduce: must be an integer in [1, 64], got {reduce!r}")
        if not (isinstance(min_response, int | float) and 0.0 <= float(min_response) <= 1.0):
            raise InvalidValueError(f"motion min_response: must be in [0, 1], got {min_response!r}")
        if not (isinstance(max_fraction, int | float) and 0.0 < float(max_fraction) <= 0.5):
            raise InvalidValueError(f"motion max_fraction: must be in (0, 0.5], got {max_fraction!r}")
        self.reduce = reduce
        self.min_response = float(min_response)
        self.max_fraction = float(max_fraction)
        self._prev: np.ndarray | None = None
        # the windowed spectrum of ``_prev`` (None until computed): each frame's transform is reused
        # as the next frame's reference, so one forward FFT a frame instead of two
        self._prev_spec: np.ndarray | None = None
        self._window: np.ndarray | None = None
        self.failures = 0
        self.frames = 0

    def reset(self) -> None:
        self._prev = None
        self._prev_spec = None
        self.failures = 0
        self.frames = 0

    def _small(self, frame: np.ndarray) -> np.ndarray:
        if self.first_row is not None and self.first_row < frame.shape[0]:
            frame = frame[self.first_row :]  # the band only is converted (rows: still contiguous)
        r = self.reduce
        if (
            self.reuse_spectrum  # (the reference path keeps OpenCV)
            and r in (2, 4, 8, 16)
            and frame.dtype in (np.uint8, np.uint16)
            and frame.shape[0] % r == 0
            and frame.shape[1] % r == 0
            and frame.flags.c_contiguous
        ):
            # the block means from the integer frame in Rust: OpenCV's INTER_AREA result bit for
            # bit (exact sums; tests/test_realvideo_speed.py) without the float copy of the frame
            return _core.area_reduce(frame, r)
        f = np.asarray(frame, dtype=np.float32)
        if self.reduce == 1:
            return np.ascontiguousarray(f)
        h, w = f.shape
        size = (max(w // self.reduce, 1), max(h // self.reduce, 1))
        return cv2.resize(f, size, interpolation=cv2.INTER_AREA)

    def update(self, frame: np.ndarray) -> tuple[float, float, bool]:
        """Feed the next frame; return ``(dy, dx, ok)``: the scene's motion from the previous frame
        (rows down, columns right) and whether the estimate was accepted (``(0, 0, False)`` on the
        first frame and on a rejected estimate)."""
        if frame.ndim != 2:
            raise ShapeError(f"frame: expected a 2-D array, got {frame.ndim}-D")
        small = self._small(frame)
        prev, self._prev = self._prev, small
        prev_spec, self._prev_spec = self._prev_spec, None
        self.frames += 1
        if prev is None or prev.shape != small.shape or min(small.shape) < 8:
            return 0.0, 0.0, False
        if float(small.std()) < 1e-3 or float(prev.std()) < 1e-3:  # no texture: nothing to correlate
            self.failures += 1
            return 0.0, 0.0, False
        if self._window is None or self._window.shape != small.shape:
            self._window = cv2.createHanningWindow((small.shape[1], small.shape[0]), cv2.CV_32F)
            prev_spec = None  # computed with another window
        fa = prev_spec if prev_spec is not None else _spectrum(prev, self._window)
        fb = _spectrum(small, self._window)
        self._prev_spec = fb if self.reuse_spectrum else None
        sy, sx, response = _correlate_spectra(fa, fb, small.shape)
        h, w = small.shape
        ok = (
            math.isfinite(sx)
            and math.isfinite(sy)
            and response >= self.min_response
            and abs(sx) <= self.max_fraction * w
            and abs(sy) <= self.max_fraction * h
        )
        if not ok:
            self.failures += 1
            return 0.0, 0.0, False
        return float(sy) * self.reduce, float(sx) * self.reduce, True


def ground_band(
    mask: np.ndarray | None, *, min_rows: int = 32, fraction: float = 0.5, border: int = 8
) -> int | None:
    """First row of the ground band of a search mask (True = searched sky), or None.

    The band is the run of rows, ending at the bottom of the frame (the last ``border`` rows, which a
    border margin removes from any mask, are skipped when the run is sought), in which more than
    ``fraction`` of the pixels — ``border`` columns at each side left out — are outside the mask. It
    must hold at least ``min_rows`` rows (32: enough texture for a phase correlation at the default
    reduction ×4, 8 rows there); a frame without one (all sky, or ground only at the top) gives None,
    and the motion is then measured on the whole frame."""
    if mask is None:
        return None
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ShapeError(f"mask: expected a 2-D array, got {m.ndim}-D")
    h, w = m.shape
    inner = m[:, border : w - border] if w > 4 * border else m
    ground = (~inner).mean(axis=1) > fraction
    r = h - 1 - border if h > 4 * border else h - 1
    while r >= 0 and ground[r]:
        r -= 1
    top = r + 1
    return top if h - top >= min_rows else None


def _subpixel(c_minus: float, c0: float, c_plus: float) -> float:
    # Foroosh et al. (2002), eq. (13)-(14): the side peak's share of the main peak, toward the larger side
    if c_plus >= c_minus:
        return c_plus / (c_plus + c0) if c_plus > 0 else 0.0
    return -c_minus / (c_minus + c0) if c_minus > 0 else 0.0


def phase_correlate(
    a: np.ndarray, b: np.ndarray, window: np.ndarray | None = None
) -> tuple[float, float, float]:
    """Translation ``(dy, dx)`` of ``b`` relative to ``a`` (``b(r, c) ≈ a(r − dy, c − dx)``) and the
    height of the phase-correlation peak (0–1), with the sub-pixel refinement of Foroosh et al."""
    if a.shape != b.shape or a.ndim != 2:
        raise ShapeError(f"phase_correlate: shapes {a.shape} and {b.shape} differ or are not 2-D")
    return _correlate_spectra(_spectrum(a, window), _spectrum(b, window), a.shape)


def _spectrum(a: np.ndarray, window: np.ndarray | None) -> np.ndarray:
    """The real 2-D FFT of the (windowed) image: the half-spectrum :func:`_correlate_spectra` takes."""
    return np.fft.rfft2(a if window is None else a * window)


def _correlate_spectra(fa: np.ndarray, fb: np.ndarray, shape: tuple[int, int]) -> tuple[float, float, float]:
    """:func:`phase_correlate` from the two half-spectra of images of ``shape``."""
    cross = fb * np.conj(fa)
    cross /= np.maximum(np.abs(cross), 1e-12)
    corr = np.fft.irfft2(cross, s=shape)
    h, w = shape
    i = int(np.argmax(corr))
    r0, c0 = divmod(i, w)
    peak = float(corr[r0, c0])
    dy = _subpixel(float(corr[(r0 - 1) % h, c0]), peak, float(corr[(r0 + 1) % h, c0]))
    dx = _subpixel(float(corr[r0, (c0 - 1) % w]), peak, float(corr[r0, (c0 + 1) % w]))
    y = r0 if r0 <= h // 2 else r0 - h
    x = c0 if c0 <= w // 2 else c0 - w
    return y + dy, x + dx, peak


def shift_from_attitude(d_yaw: float, d_pitch: float, focal_px: float) -> tuple[float, float]:
    """Image shift ``(dy, dx)`` of distant scene points when a forward-looking camera turns by
    ``d_yaw`` (right positive) and ``d_pitch`` (up positive) radians: ``dx = −f·tan(d_yaw)``,
    ``dy = +f·tan(d_pitch)`` (small rotations about the optical centre; roll is not a translation
    and is ignored here)."""
    for name, v in (("d_yaw", d_yaw), ("d_pitch", d_pitch), ("focal_px", focal_px)):
        if not math.isfinite(v):
            raise InvalidValueError(f"{name}: must be finite, got {v}")
    if focal_px <= 0:
        raise InvalidValueError(f"focal_px: must be positive, got {focal_px}")
    return focal_px * math.tan(d_pitch), -focal_px * math.tan(d_yaw)


def shift_from_rotation(r_prev: np.ndarray, r_now: np.ndarray, focal_px: float) -> tuple[float, float] | None:
    """Image shift ``(dy, dx)`` at the principal point of distant scene points when the camera's
    orientation (camera → world rotation matrices, camera axes x right, y down, z forward) changes from
    ``r_prev`` to ``r_now``: the world direction seen at the centre, ``r_prev·(0, 0, f)``, is seen at
    ``f·(c_x, c_y)/c_z`` with ``c = r_nowᵀ·r_prev·(0, 0, f)``. None when it has gone behind the camera."""
    if not (math.isfinite(focal_px) and focal_px > 0):
        raise InvalidValueError(f"focal_px: must be finite and positive, got {focal_px}")
    a, b = np.asarray(r_prev, dtype=float), np.asarray(r_now, dtype=float)
    if a.shape != (3, 3) or b.shape != (3, 3) or not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise InvalidValueError("rotation: expected finite 3×3 matrices")
    c = b.T @ (a @ np.array([0.0, 0.0, focal_px]))
    if c[2] <= 1e-9 * focal_px:
        return None
    return float(focal_px * c[1] / c[2]), float(focal_px * c[0] / c[2])
