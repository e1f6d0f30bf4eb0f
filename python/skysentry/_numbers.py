"""One test of "is this argument a real number?" for the argument checks of the whole package.

A real number is a Python ``int`` or ``float`` or a numpy integer or floating scalar — not a ``bool``
(``True`` is not a frame rate), not a string, not a complex number. Its value comes back as a Python
``float``; an integer beyond float's range (``10**400``) as ±inf, so that the caller's finiteness check
refuses it (``float(10**400)`` and ``math.isfinite(10**400)`` raise ``OverflowError``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["real_number"]


def real_number(v: object) -> float | None:
    """``v`` as a float if it is a real number (numpy's scalars too), else None; ±inf for an integer
    too large for a float."""
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | float | np.integer | np.floating):
        return None
    try:
        return float(v)
    except OverflowError:  # an int beyond 1.8e308
        return math.inf if v > 0 else -math.inf
