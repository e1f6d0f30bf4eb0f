"""Sensor-noise estimate of a frame, and the noise gate of the coarse evidence scales (real profile).

Why. The real profile's evidence divides the morphology output by its local level, floored at one
grey level (:mod:`skysentry.detect.evidence`). On the dev clips the sky is flat to within the 8-bit
quantisation, so an aircraft's contrast in grey levels *is* its evidence, far above the likelihood's
cap; once the sensor resolves its own noise, the same aircraft has only ``C / (1.37 σ)`` local noise
levels (the 5×5 hat of white noise averages 1.37 σ), and the shipped thresholds, which need about 12
of them held from frame to frame, lose it: with σ = 3 grey levels added to the 131 dev + real clips,
Greedy 1 at the shipped thresholds fell from 107 to 47 clips (docs/evaluation.md, §"Robustness to
sensor noise"). The evidence of the frame averaged down by 4 (``DetectorConfig.scales = (1, 4)``)
has a fourth of the noise and keeps most of those aircraft (72), but on clean footage it also raises
extended clutter and costs detections (107 → 103 at zero false alarms). So the real profile measures
the noise and uses the coarse scales only where the evidence is noise-limited:
:class:`NoiseGate`.

The estimate (:func:`noise_sigma`) is Immerkær's (1996, "Fast noise variance estimation", CVIU 64(2)):
the frame convolved with ``M = [[1, −2, 1], [−2, 4, −2], [1, −2, 1]]``, the difference of two
Laplacians, which cancels every plane and most smooth structure; for white Gaussian noise of σ the
result is Gaussian with standard deviation ``6 σ`` (``Σ M² = 36``). Immerkær averages ``|M ⊛ I|``
over the frame; here the average is *trimmed* to the 90 % smallest values, so that edges, texture
and the target (a minority of the pixels) do not count as noise: for a half-normal variable the mean
below its 90th percentile is ``0.6574`` times its scale, hence ``σ̂ = trimmed mean / (6 · 0.6574)``.
It is expressed in **grey-level steps** — the smallest difference between two grey levels of the
frame (1 for 8-bit video; 64 for a 10-bit signal written as ``64·v`` in 16-bit words; 1 for
floating-point frames) — so that the gate means the same for every sample format: "the sensor's
noise is resolved by its samples, several steps above the quantisation".
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .._numbers import real_number
from ..errors import InvalidValueError, ShapeError

__all__ = ["NOISE_MASK", "NoiseGate", "noise_sigma", "grey_step"]

#: Immerkær's mask (the difference of two 3×3 Laplacians).
NOISE_MASK = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], dtype=np.float32)

#: E[|X| ; |X| < q₀.₉] / 0.9 for a standard half-normal |X| (q₀.₉ = 1.6449: its 90th percentile).
_TRIM = 0.9
_HALF_NORMAL_TRIMMED = math.sqrt(2.0 / math.pi) * (1.0 - math.exp(-0.5 * 1.6448536269514722**2)) / _TRIM

#: frames above this many pixels are estimated on every other row and column
_SUBSAMPLE_ABOVE = 400_000


def grey_step(frame: np.ndarray) -> float:
    """The smallest positive difference between two grey levels of an integer ``frame`` (read at
    every other row and column above 400 000 pixels), 1.0 for a floating-point frame or a frame of one
    grey level."""
    a = _plane(frame)
    if not np.issubdtype(a.dtype, np.integer):
        return 1.0
    sample = a[::2, ::2] if a.size > _SUBSAMPLE_ABOVE else a
    if a.dtype.itemsize <= 2 and a.dtype.kind == "u":
        v = np.flatnonzero(np.bincount(sample.ravel(), minlength=1))  # the levels present, sorted
    else:
        v = np.unique(sample)
    return float(np.diff(v).min()) if v.size > 1 else 1.0


def noise_sigma(frame: np.ndarray, *, step: float | None = None) -> float:
    """Standard deviation of the frame's white noise, in grey-level steps (module docstring).

    ``step``: the grey-level step to divide by (default: :func:`grey_step` of the frame). A frame
    smaller than 3×3 is a :class:`~skysentry.errors.ShapeError`; a frame holding NaN or ±inf an
    :class:`~skysentry.errors.InvalidValueError`. A frame flat to within its quantisation gives 0.
    """
    a = _plane(frame)
    if a.shape[0] < 3 or a.shape[1] < 3:
        raise ShapeError(
            f"frame: the noise estimate needs at least 3×3 pixels, got {a.shape[0]}×{a.shape[1]}"
        )
    if step is None:
        step = grey_step(a)
    s = real_number(step)
    if s is None or not math.isfinite(s) or s <= 0:
        raise InvalidValueError(f"step: must be a finite number > 0, got {step!r}")
    f = a.astype(np.float32, copy=False)
    if not np.issubdtype(a.dtype, np.integer) and not np.isfinite(f).all():
        raise InvalidValueError("frame: holds NaN or infinite values")
    r = np.abs(cv2.filter2D(f, cv2.CV_32F, NOISE_MASK, borderType=cv2.BORDER_REFLECT)[1:-1, 1:-1])
    if r.size > _SUBSAMPLE_ABOVE:
        r = r[::2, ::2]
    r = r.ravel()
    k = int(_TRIM * r.size)
    if k < 1:
        return 0.0
    kept = np.partition(r, k - 1)[:k]
    return float(kept.mean(dtype=np.float64)) / (6.0 * _HALF_NORMAL_TRIMMED) / s


def _plane(frame: np.ndarray) -> np.ndarray:
    if not isinstance(frame, np.ndarray) or frame.ndim != 2:
        raise ShapeError(f"frame: expected a 2-D array, got {getattr(frame, 'shape', type(frame).__name__)}")
    return frame


class NoiseGate:
    """Whether a stream of frames is noise-limited: the coarse evidence scales' switch.

    On the first frame and every ``every`` frames after it (default 30: a second of 30 fps video)
    :func:`noise_sigma` is measured and folded into a running estimate ``σ̄ ← σ̄ + w·(σ̂ − σ̄)``
    (w = 0.25; the first estimate starts it). The gate opens when ``σ̄ ≥ level`` grey-level steps
    and closes again below ``0.8·level`` (hysteresis, so a clip whose noise sits at the level does
    not switch every estimate). The grey-level step is read from the first frame. ``level=None`` keeps the gate closed. :meth:`update` returns the state for the
    frame it is given, so the decision is causal.
    """

    WEIGHT = 0.25
    HYSTERESIS = 0.8

    def __init__(self, level: float | None, *, every: int = 30) -> None:
        check_noise_gate(level, every)
        self.level = None if level is None else float(level)
        self.every = int(every)
        self.reset()

    def reset(self) -> None:
        self.sigma: float | None = None
        self.open = False
        self._step: float | None = None
        self._count = 0

    def update(self, frame: np.ndarray) -> bool:
        """Fold ``frame`` in (every ``every`` frames) and return whether the gate is open for it."""
        if self.level is None:
            return False
        if self._count % self.every == 0:
            if self._step is None:
                self._step = grey_step(frame)
            s = noise_sigma(frame, step=self._step)
            self.sigma = s if self.sigma is None else self.sigma + self.WEIGHT * (s - self.sigma)
            if self.open:
                self.open = self.sigma >= self.HYSTERESIS * self.level
            else:
                self.open = self.sigma >= self.level
        self._count += 1
        return self.open


def check_noise_gate(level: object, every: object = 30) -> None:
    """InvalidValueError naming ``noise_gate`` / ``noise_every`` for a bad gate level or period."""
    if level is not None:
        v = real_number(level)
        if v is None or isinstance(level, bool) or not math.isfinite(v) or not 0 < v <= 1e6:
            raise InvalidValueError(
                f"noise_gate: must be a number in (0, 1e6] grey-level steps or None (off), got {level!r}"
            )
    if isinstance(every, bool) or not isinstance(every, int | np.integer) or not 1 <= int(every) <= 10_000:
        raise InvalidValueError(f"noise_every: must be an integer in [1, 10000] frames, got {every!r}")
