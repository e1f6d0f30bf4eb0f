"""Synthetic test sequences: a dim, sub-pixel, blurred target moving over a textured sky.

Used by the README example, the tests and the benchmarks. The background is a smooth vertical
gradient plus blobby cloud texture (smoothed random fields, static: the camera is stabilised, as in the
paper's data) plus per-frame sensor noise; the target is a Gaussian spot (dark or bright) rendered at a
sub-pixel position that moves with a constant velocity inside the paper's Fig. 3 patch (up / sideways).

Examples
--------
>>> from skysentry.detect.synthetic import make_sequence
>>> frames, truth = make_sequence((48, 64), 30, seed=1)
>>> frames.shape, frames.dtype.name, truth.dtype.names
((30, 48, 64), 'uint8', ('row', 'col', 'present'))
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidValueError
from .config import check_shape

__all__ = ["TRUTH_DTYPE", "make_sequence"]

#: dtype of the truth array: sub-pixel centre (row, col) and whether the target is in the frame.
TRUTH_DTYPE = np.dtype([("row", np.float64), ("col", np.float64), ("present", np.bool_)])


def _smooth_field(rng: np.random.Generator, shape: tuple[int, int], scale: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter

    f = gaussian_filter(rng.standard_normal(shape), sigma=max(scale, 0.5), mode="reflect")
    f -= f.mean()
    sd = f.std()
    return f / sd if sd > 0 else f


def make_sequence(
    shape: tuple[int, int],
    n_frames: int,
    *,
    seed: int,
    polarity: str = "dark",
    contrast: float = 28.0,
    sigma: float = 0.35,
    start: tuple[float, float] | None = None,
    velocity: tuple[float, float] = (-0.06, 0.04),
    appear: int | None = None,
    sky_level: float = 150.0,
    gradient: float = 30.0,
    cloud_amplitude: float = 30.0,
    cloud_scale: float = 10.0,
    noise: float = 2.0,
    dtype: type = np.uint8,
) -> tuple[np.ndarray, np.ndarray]:
    """A synthetic sequence with one dim moving target.

    Parameters
    ----------
    shape
        ``(H, W)`` of each frame.
    n_frames
        Number of frames ``T``.
    seed
        Seed of every random draw (background texture and noise).
    polarity
        ``'dark'`` (target darker than the sky, as the paper) or ``'bright'``.
    contrast
        Peak grey-level difference of the target spot.
    sigma
        Standard deviation (pixels) of the Gaussian spot (blur).
    start
        Sub-pixel ``(row, col)`` at the frame it appears; default: lower middle of the frame.
    velocity
        ``(d row, d col)`` per frame; the default moves up and right inside the paper's patch.
    appear
        First frame with the target (default ``n_frames // 4``; the target then stays while inside).
    sky_level, gradient, cloud_amplitude, cloud_scale, noise
        Background: mean level, top-to-bottom gradient, cloud texture amplitude and length scale
        (pixels), sensor noise standard deviation (grey levels).
    dtype
        ``numpy.uint8`` (0–255) or ``numpy.uint16`` (values scaled by 256).

    Returns
    -------
    frames : ndarray, shape (T, H, W)
    truth : ndarray, shape (T,), dtype :data:`TRUTH_DTYPE`
    """
    h, w = check_shape(shape)  # None was a TypeError from len()
    if isinstance(n_frames, bool) or not isinstance(n_frames, int | np.integer) or n_frames < 1:
        raise InvalidValueError(f"n_frames: must be an integer ≥ 1, got {n_frames!r}")  # 1.5: TypeError
    if polarity not in ("dark", "bright"):
        raise InvalidValueError(f"polarity: unknown value '{polarity}' (expected 'dark' or 'bright')")
    if np.dtype(dtype) not in (np.dtype(np.uint8), np.dtype(np.uint16)):
        raise InvalidValueError(f"dtype: expected uint8 or uint16, got {np.dtype(dtype)}")
    if sigma <= 0:
        raise InvalidValueError(f"sigma: must be positive, got {sigma}")
    try:
        rng = np.random.default_rng(seed)
    except (TypeError, ValueError):  # 'x': a TypeError from SeedSequence
        raise InvalidValueError(f"seed: expected a non-negative integer, got {seed!r}") from None
    rows = np.arange(h, dtype=np.float64)[:, None]
    cols = np.arange(w, dtype=np.float64)[None, :]
    sky = sky_level + gradient * (rows / max(h - 1, 1) - 0.5) + 0.0 * cols
    # blobby clouds: a thresholded smooth field gives blobs, a finer field gives texture inside them
    blobs = np.clip(_smooth_field(rng, (h, w), cloud_scale) - 0.6, 0.0, None)
    texture = 0.5 + 0.25 * _smooth_field(rng, (h, w), cloud_scale / 2.0)
    background = sky + cloud_amplitude * blobs * texture
    appear = n_frames // 4 if appear is None else int(appear)
    r0, c0 = start if start is not None else (0.7 * (h - 1), 0.45 * (w - 1))
    sign = -1.0 if polarity == "dark" else 1.0
    truth = np.zeros(n_frames, dtype=TRUTH_DTYPE)
    scale = 256.0 if np.dtype(dtype) == np.dtype(np.uint16) else 1.0
    top = 65535.0 if scale > 1 else 255.0
    frames = np.empty((n_frames, h, w), dtype=dtype)
    rad = int(np.ceil(4 * sigma)) + 1
    for k in range(n_frames):
        img = background + noise * rng.standard_normal((h, w))
        dt = k - appear
        r = r0 + velocity[0] * dt
        c = c0 + velocity[1] * dt
        present = dt >= 0 and 0 <= r <= h - 1 and 0 <= c <= w - 1
        truth[k] = (r, c, present)
        if present:
            ri, ci = int(round(r)), int(round(c))
            ra, rb = max(ri - rad, 0), min(ri + rad + 1, h)
            ca, cb = max(ci - rad, 0), min(ci + rad + 1, w)
            rr = np.arange(ra, rb)[:, None]
            cc = np.arange(ca, cb)[None, :]
            spot = np.exp(-((rr - r) ** 2 + (cc - c) ** 2) / (2 * sigma**2))
            img[ra:rb, ca:cb] += sign * contrast * spot
        frames[k] = np.clip(np.rint(img * scale), 0, top).astype(dtype)
    return frames, truth
