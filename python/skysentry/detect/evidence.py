"""Measurement model of the real-video profile: scene-independent evidence and a bounded likelihood.

Seed 000's measurement (Section II-B.3) is ``b = s·y + 1`` with ``y`` the morphology output in grey
levels. Its meaning changes from scene to scene — a bottom-hat of 20 grey levels is a strong target
on a clear, quiet sky and nothing on a noisy thermal image or at a cloud edge — and it is unbounded:
one saturated 8-bit glint has a likelihood ratio of 256 per frame and outweighs a whole track. One ZFA
threshold shared by every clip then loses everywhere.

The real-video profile keeps the morphology and changes what it means:

1. **Noise normalisation (CFAR-like)**: ``z = y / max(m_local, f·m_global, y_min)`` — the hat divided
   by its local mean level ``m_local`` (a ``box × box`` box filter, OpenCV) floored by a fraction
   ``f`` of the frame's mean hat ``m_global`` and by ``y_min`` grey levels. Because the hat is ≥ 0 and
   its mean over noise is proportional to the noise's standard deviation (for Gaussian noise and a
   K×K element the top-hat's mean is a fixed multiple of σ), ``z`` is in units of the local noise
   level: the same number means the same contrast-to-clutter ratio on every sensor and in every
   scene. The local mean is a cell-averaging CFAR (Finn & Johnson): textured clutter raises its own
   reference level. The floor keeps ``z`` finite on flat regions (a per-frame MAD is 0 on most
   visible frames, so it is not used as the level).
2. **Bounded likelihood**: ``b = exp(κ·clip(e − e_0, 0, e_max))`` for the (clutter-suppressed) evidence ``e``
   — the likelihood ratio of a target of amplitude ``μ`` in unit-variance Gaussian noise is
   ``exp(μ·e − μ²/2)``, log-linear in ``e``; the cap ``e_max`` bounds one pixel's ratio per frame by
   ``exp(κ·e_max)``, so no single pixel and no single frame can outweigh a track.

The HMM of eqs. (1)–(2) is unchanged; it is run on ``y' = b − 1`` with ``s = 1``, which is
``b = s·y' + 1`` exactly.

3. **Coarser scales (optional, ``DetectorConfig.scales``)**: the hat of a K×K element responds to
   structure narrower than K pixels; an aircraft of 15–40 px (a near one, or any aircraft on a
   high-resolution sensor) is seen only at its corners. :func:`add_coarse_evidence` repeats step 1
   on the frame averaged down by each factor f (OpenCV ``INTER_AREA``, the box of step 1 divided by
   f) and raises ``z`` to the coarse evidence replicated over the f×f pixels it covers (a scale-space
   maximum: in units of each scale's own local noise level, the numbers are comparable). Every pixel
   hypothesis of the filter inside the block then sees the coarse likelihood, as it should for "the
   target is at this pixel" given a measurement of the block.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import cv2
import numpy as np

from .. import _core
from .._numbers import real_number
from ..errors import DtypeError, InvalidValueError, ShapeError

__all__ = [
    "add_coarse_evidence",
    "add_coarse_evidence_reference",
    "bounded_likelihood",
    "bounded_likelihood_reference",
    "normalised_evidence",
    "normalised_evidence_reference",
]


def normalised_evidence(
    hat: np.ndarray,
    *,
    box: int = 47,
    floor_fraction: float = 0.5,
    floor_min: float = 1.0,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """``z = hat / max(box_mean(hat), floor_fraction·mean(hat), floor_min)`` (float32).

    ``box`` odd, ≥ 3 (pixels); the box mean has reflected borders (OpenCV's ``BORDER_REFLECT``).
    See the module docstring for why this is CFAR-like. Computed by one fused, parallel Rust kernel
    (``skysentry._core.normalised_evidence``: running f64 box sums); equal to
    :func:`normalised_evidence_reference` (``cv2.blur``) within 1e-5 relative. ``out``: a
    C-contiguous float32 array of the hat's shape to write ``z`` into (and return), so that a
    stream of frames allocates nothing (2-D input only).
    """
    _check_norm(box, floor_fraction, floor_min)
    y = np.ascontiguousarray(hat, dtype=np.float32)
    if y.ndim != 2:
        return normalised_evidence_reference(y, box=box, floor_fraction=floor_fraction, floor_min=floor_min)
    return _core.normalised_evidence(
        y, box_size=box, floor_fraction=float(floor_fraction), floor_min=float(floor_min), out=out
    )


def normalised_evidence_reference(
    hat: np.ndarray, *, box: int = 47, floor_fraction: float = 0.5, floor_min: float = 1.0
) -> np.ndarray:
    """numpy + OpenCV version of :func:`normalised_evidence` (the reference of the tests)."""
    _check_norm(box, floor_fraction, floor_min)
    y = np.asarray(hat, dtype=np.float32)
    level = cv2.blur(y, (box, box), borderType=cv2.BORDER_REFLECT)
    floor = max(floor_fraction * float(y.mean(dtype=np.float64)), floor_min)
    np.maximum(level, np.float32(floor), out=level)
    return np.divide(y, level, dtype=np.float32)


def _coarse_box(box: int, factor: int) -> int:
    """The local-level box at pyramid factor ``factor``: ``box / factor`` rounded to odd, ≥ 3."""
    return max(3, (box // factor) | 1)


@functools.lru_cache(maxsize=16)
def _se_shape_cached(se: str) -> tuple[int, int]:
    from .detector import structuring_element

    kh, kw = structuring_element(se).shape
    return int(kh), int(kw)


def _se_shape(se: Any) -> tuple[int, int]:
    """The structuring element's (rows, cols), validated once per spelling: the check builds a
    :class:`DetectorConfig` (≈ 0.25 ms), which every frame of the coarse scales would otherwise pay."""
    if isinstance(se, str):
        return _se_shape_cached(se)
    from .detector import structuring_element

    kh, kw = structuring_element(se).shape  # the typed error for a non-string
    return int(kh), int(kw)


def _coarse_frame(frame: np.ndarray, factor: int, se: str) -> np.ndarray:
    """The frame averaged down by ``factor``; an InvalidValueError naming ``scales`` when that is
    smaller than the structuring element (the hat would not be defined)."""
    if not isinstance(frame, np.ndarray) or frame.ndim != 2:
        raise ShapeError(f"frame: expected a 2-D array, got {getattr(frame, 'shape', type(frame).__name__)}")
    h, w = frame.shape
    kh, kw = _se_shape(se)
    if h // factor < kh or w // factor < kw:
        raise InvalidValueError(
            f"scales: factor {factor} shrinks the {h}×{w} frame to {h // factor}×{w // factor}, smaller than "
            f"the structuring element {se} ({kh}×{kw})"
        )
    return cv2.resize(frame, (w // factor, h // factor), interpolation=cv2.INTER_AREA)


def _check_coarse(z: np.ndarray, frame: np.ndarray) -> None:
    if not isinstance(z, np.ndarray) or z.dtype != np.float32 or z.ndim != 2:
        raise DtypeError("z: expected a 2-D float32 evidence array")
    if getattr(frame, "shape", None) != z.shape:
        raise ShapeError(
            f"frame: shape {getattr(frame, 'shape', None)} differs from the evidence's {z.shape}"
        )


def _raise_to(z: np.ndarray, zs: np.ndarray) -> None:
    """``z = max(z, zs replicated)``: pixel (r, c) of ``z`` takes coarse pixel (r·hs // h, c·ws // w)."""
    h, w = z.shape
    hs, ws = zs.shape
    rows = np.minimum(np.arange(h) * hs // h, hs - 1)
    cols = np.minimum(np.arange(w) * ws // w, ws - 1)
    # the same gather in two steps, columns on the small array and then whole rows: 8-11× faster than
    # one 2-D fancy index (0.15 against 1.1 ms at 640×512, 0.6 against 6.4 ms at 1920×1080)
    np.maximum(z, np.take(np.take(zs, cols, axis=1), rows, axis=0), out=z)


def add_coarse_evidence(
    z: np.ndarray,
    frame: np.ndarray,
    *,
    scales: tuple[int, ...],
    se: str,
    polarity: str,
    box: int = 47,
    floor_fraction: float = 0.5,
    floor_min: float = 1.0,
) -> np.ndarray:
    """Raise the evidence ``z`` of ``frame`` (in place, and return it) to the evidence at each pyramid
    factor of ``scales`` after the first (step 3 of the module docstring).

    For a factor f: the frame averaged down to ``(h // f, w // f)`` (``cv2.INTER_AREA``), its hat
    (``se``, ``polarity``; the Rust morphology) and :func:`normalised_evidence` with the box
    ``box // f`` (odd, ≥ 3); pixel (r, c) of ``z`` is raised to coarse pixel
    ``(r · (h // f) // h, c · (w // f) // w)``. ``scales == (1,)`` leaves ``z`` unchanged. Equal to
    :func:`add_coarse_evidence_reference` (OpenCV morphology) within 1e-5 relative.
    """
    _check_coarse(z, frame)
    for f in scales[1:]:
        small = np.ascontiguousarray(_coarse_frame(frame, int(f), se))
        hat = _core.morphology(small, se=se, polarity=polarity)
        zs = normalised_evidence(
            hat, box=_coarse_box(box, int(f)), floor_fraction=floor_fraction, floor_min=floor_min
        )
        _raise_to(z, zs)
    return z


def add_coarse_evidence_reference(
    z: np.ndarray, frame: np.ndarray, *, scales: tuple[int, ...], se: str, polarity: str, **norm: float
) -> np.ndarray:
    """numpy + OpenCV version of :func:`add_coarse_evidence` (``cv2.morphologyEx``, ``cv2.blur``,
    ``cv2.resize`` with ``INTER_NEAREST`` for the replication), returning a new array; ``norm`` are
    :func:`add_coarse_evidence`'s ``box``, ``floor_fraction`` and ``floor_min``."""
    from .detector import structuring_element

    _check_coarse(z, frame)
    box = int(norm.pop("box", 47))

    out = np.array(z, dtype=np.float32, copy=True)
    kernel = structuring_element(se).astype(np.uint8)
    h, w = out.shape
    for f in scales[1:]:
        small = _coarse_frame(frame, int(f), se)
        img = small.astype(np.float32) if small.dtype not in (np.uint8, np.uint16) else small
        top = cv2.morphologyEx(img, cv2.MORPH_TOPHAT, kernel).astype(np.float32)
        black = cv2.morphologyEx(img, cv2.MORPH_BLACKHAT, kernel).astype(np.float32)
        hat = {"bright": top, "dark": black, "both": np.maximum(top, black)}[polarity]
        zs = normalised_evidence_reference(hat, box=_coarse_box(box, int(f)), **norm)
        np.maximum(out, cv2.resize(zs, (w, h), interpolation=cv2.INTER_NEAREST), out=out)
    return out


def _check_norm(box: int, floor_fraction: float, floor_min: float) -> None:
    if isinstance(box, bool) or not isinstance(box, int) or box < 3 or box % 2 == 0:
        raise InvalidValueError(f"norm_box: must be an odd integer ≥ 3, got {box!r}")
    if not (math.isfinite(floor_fraction) and floor_fraction >= 0):
        raise InvalidValueError(f"floor_fraction: must be finite and ≥ 0, got {floor_fraction}")
    if not (math.isfinite(floor_min) and floor_min > 0):
        raise InvalidValueError(f"floor_min: must be finite and > 0, got {floor_min}")


def bounded_likelihood(
    evidence: np.ndarray, *, kappa: float = 0.5, cap: float = 8.0, floor: float = 0.0
) -> np.ndarray:
    """``b − 1 = exp(κ·clip(e − floor, 0, cap)) − 1`` (float32, ≥ 0) for the HMM run with ``s = 1``.

    The largest per-frame likelihood ratio of one pixel is ``exp(κ·cap)`` (``e^4 ≈ 55`` with this
    function's defaults; the real profile's ``DetectorConfig.evidence_cap`` = 16 gives ``e^8 ≈ 3000``).
    Evidence up to ``floor`` counts as none (``b = 1``): the Gaussian likelihood ratio
    ``exp(μ·e − μ²/2)`` is below 1 for ``e < μ/2`` — such a pixel is evidence *against* a target of
    amplitude μ — and the core's filter takes ``b ≥ 1``, so the dead zone is the closest bounded
    form; without it the filter integrates the faint residue that a static scene leaves after
    clutter suppression, frame after frame, until it looks like a track.

    Computed by a parallel Rust kernel (``skysentry._core.bounded_likelihood``, a vectorised
    ``expm1`` within 3e-7 relative of the exact value), equal to :func:`bounded_likelihood_reference`
    (numpy's ``expm1``) within 4e-7 relative.
    """
    _check_likelihood(kappa, cap, floor)
    e = np.ascontiguousarray(evidence, dtype=np.float32)
    if e.ndim != 2:
        return bounded_likelihood_reference(e, kappa=kappa, cap=cap, floor=floor)
    return _core.bounded_likelihood(e, kappa=float(kappa), cap=float(cap), floor=float(floor))


def bounded_likelihood_reference(
    evidence: np.ndarray, *, kappa: float = 0.5, cap: float = 8.0, floor: float = 0.0
) -> np.ndarray:
    """numpy version of :func:`bounded_likelihood` (the reference of the tests)."""
    _check_likelihood(kappa, cap, floor)
    e = np.asarray(evidence, dtype=np.float32) - np.float32(floor)
    np.clip(e, 0.0, np.float32(cap), out=e)
    np.multiply(e, np.float32(kappa), out=e)
    return np.expm1(e, out=e)


def _check_likelihood(kappa: float, cap: float, floor: float) -> None:
    checked = []
    for name, v in (("kappa", kappa), ("cap", cap), ("evidence_floor", floor)):  # 'a': a TypeError
        if (x := real_number(v)) is None:
            raise InvalidValueError(f"{name}: must be a number, got {v!r}")
        checked.append(x)
    kappa, cap, floor = checked  # 10**400 is inf here (math.isfinite(10**400) was an OverflowError)
    if not (math.isfinite(kappa) and kappa > 0):
        raise InvalidValueError(f"kappa: must be finite and > 0, got {kappa}")
    if not (math.isfinite(cap) and cap > 0) or kappa * cap > 80:
        raise InvalidValueError(f"cap: must be finite, > 0 and κ·cap ≤ 80 (float32 range), got {cap}")
    if not (math.isfinite(floor) and floor >= 0):
        raise InvalidValueError(f"evidence_floor: must be finite and ≥ 0, got {floor}")
