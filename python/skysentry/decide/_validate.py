"""Argument checks of the decide stage: each failure names the user's argument."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import DtypeError, InvalidValueError, ShapeError


def finite(name: str, value: Any) -> float:
    """Return ``value`` as a finite float or raise :class:`InvalidValueError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidValueError(f"{name}: expected a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise InvalidValueError(f"{name}: must be finite, got {v}")
    return v


def positive(name: str, value: Any) -> float:
    """A finite float > 0."""
    v = finite(name, value)
    if v <= 0.0:
        raise InvalidValueError(f"{name}: must be > 0, got {v}")
    return v


def non_negative(name: str, value: Any) -> float:
    """A finite float >= 0."""
    v = finite(name, value)
    if v < 0.0:
        raise InvalidValueError(f"{name}: must be >= 0, got {v}")
    return v


#: Longest fit window [samples], as the core's ``decide::rates::MAX_HORIZON``: the core allocates by
#: the horizon, and a failed allocation aborts the process.
MAX_HORIZON = 100_000


def horizon(name: str, value: Any) -> int:
    """An integer fit horizon in [3, :data:`MAX_HORIZON`]."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidValueError(f"{name}: expected an integer, got {type(value).__name__}")
    n = int(value)
    if n < 3:
        raise InvalidValueError(f"{name}: the quadratic fit needs at least 3 samples, got {n}")
    if n > MAX_HORIZON:
        raise InvalidValueError(f"{name}: at most {MAX_HORIZON} samples, got {n}")
    return n


def optional_positive(name: str, value: Any) -> float | None:
    """None or a finite float > 0."""
    return None if value is None else positive(name, value)


def choice(name: str, value: Any, options: tuple[str, ...]) -> str:
    """One of ``options``."""
    if value not in options:
        listed = ", ".join(f"'{o}'" for o in options[:-1]) + f" or '{options[-1]}'"
        raise InvalidValueError(f"{name}: unknown value {value!r} (expected {listed})")
    return str(value)


def array1d(name: str, value: Any) -> np.ndarray:
    """A 1-D float64 array of finite values."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # pragma: no cover - numpy raises many kinds
        raise DtypeError(f"{name}: cannot convert to an array ({exc})") from exc
    if arr.dtype.kind not in "iuf":
        raise DtypeError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ShapeError(f"{name}: expected a 1-dimensional array, got {arr.ndim}-D")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidValueError(f"{name}: must be finite, got {arr[i]} at index {i}")
    return arr


def track(t: Any, x: Any, y: Any, sx: Any, sy: Any, *, horizon_n: int | None = None) -> tuple[np.ndarray, ...]:
    """Validate a track ``t, x, y, sx, sy``: equal-length 1-D finite arrays, sizes > 0, time strictly
    increasing, and (if given) at least ``horizon_n`` samples."""
    arrs = [array1d(n, v) for n, v in (("t", t), ("x", x), ("y", y), ("sx", sx), ("sy", sy))]
    n = arrs[0].size
    for name, a in zip(("x", "y", "sx", "sy"), arrs[1:], strict=True):
        if a.size != n:
            raise ShapeError(f"{name}: length {a.size} differs from t's length {n}")
    if n == 0:
        raise ShapeError("t: the track is empty")
    for name, a in (("sx", arrs[3]), ("sy", arrs[4])):
        bad = a <= 0
        if bad.any():
            i = int(np.argmax(bad))
            raise InvalidValueError(f"{name}: image sizes must be > 0, got {a[i]} at index {i}")
    dt = np.diff(arrs[0])
    bad = dt <= 0
    if bad.any():
        i = int(np.argmax(bad)) + 1
        raise InvalidValueError(
            f"t: time must be strictly increasing, got {arrs[0][i]} after {arrs[0][i - 1]} at index {i}"
        )
    if horizon_n is not None and horizon_n > n:
        raise InvalidValueError(f"horizon: N = {horizon_n} is longer than the track ({n} samples)")
    return tuple(arrs)
