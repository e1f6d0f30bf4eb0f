"""Track confirmation (M of N) of the real-video profile, as a per-frame statistic.

A rule of seed 000 declares when its statistic crosses ``h`` in one frame. A clutter peak that flickers
from place to place crosses it for a frame here and there; a target holds its position. Confirmation
declares at frame k only once the rule's statistic is above ``h`` in frame k itself **and** its peak
has held a **consistent position** in ``M`` of the last ``N`` frames (the current one included) with
the statistic above ``h`` in each; the declaration is the frame of confirmation, so latency is
counted honestly.

It is computed exactly, for every threshold at once, as one number per frame — the **confirmed
statistic**

``c_k = min(s_k, the M-th largest of { s_j : k − N < j ≤ k, peak_j consistent with peak_k })``

(``floor`` — the lowest value the statistic can take — when fewer than M frames are consistent),
because ``c_k ≥ h`` ⟺ ``s_k ≥ h`` and at least M of the last N frames have ``s_j ≥ h`` at a position
consistent with the current peak. So the zero-false-alarm and fixed-threshold machinery of
``skysentry.evaluate`` applies unchanged, and a declaration at threshold ``h`` is ``c_k ≥ h``.

Why the current frame must itself cross ``h`` (session 9; until then ``c_k`` was the M-th largest
alone): without it a frame whose own statistic has fallen declares on the strength of the frames
before it. On V_AIRPLANE_037 the camera re-points by 270 px between two frames; the posterior stays
where the target was, its peak is consistent with the target's last two peaks, and the M-th largest
of those carried the target's statistic to a frame where the peak is on empty sky — the clip's
limiting false alarm. Measured on dev + real (docs/evaluation.md, "Confirmation"): 2 of 3, ISD
66 → 82 of 131, Greedy 1 101 → 102, Greedy 2 and the single-frame baseline unchanged.

**Consistent position**: within ``radius`` pixels (Chebyshev) of the current peak either in image
coordinates or in scene coordinates (the image position minus the camera motion accumulated since
frame j). A target that a pan/tilt camera follows holds its image position while the scene slides
past; a target seen by a still or stabilised camera holds its scene position (and moves slowly in
it). Either is a track; a peak that jumps between clutter features is neither.
"""

from __future__ import annotations

import math
from collections import deque

from ..errors import InvalidValueError

__all__ = ["Confirmation"]


class Confirmation:
    """M-of-N confirmation of one rule's (statistic, peak) series.

    Parameters
    ----------
    m, n
        Confirm when ``m`` of the last ``n`` frames agree (``1 ≤ m ≤ n ≤ 1000``). ``m = n = 1`` is no
        confirmation (``c_k = s_k``).
    radius
        Largest distance (pixels, Chebyshev) between two peaks of one track.
    floor
        The confirmed statistic of a frame without M consistent frames: the lowest value the rule's
        statistic can take (so it never declares there, and tables and plots stay finite).
    """

    def __init__(self, m: int = 3, n: int = 5, *, radius: float = 3.0, floor: float = -math.inf) -> None:
        for name, v in (("confirm_m", m), ("confirm_n", n)):
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 1000:
                raise InvalidValueError(f"{name}: must be an integer in [1, 1000], got {v!r}")
        if m > n:
            raise InvalidValueError(f"confirm_m ({m}) must not exceed confirm_n ({n})")
        if not (isinstance(radius, int | float) and math.isfinite(radius) and radius >= 0):
            raise InvalidValueError(f"confirm_radius: must be finite and ≥ 0, got {radius!r}")
        self.m, self.n, self.radius, self.floor = m, n, float(radius), float(floor)
        # (statistic, image row, image col, scene row, scene col)
        self._hist: deque[tuple[float, float, float, float, float]] = deque(maxlen=n)
        self._cam = [0.0, 0.0]  # camera motion accumulated since the start (rows, cols)

    def reset(self) -> None:
        self._hist.clear()
        self._cam = [0.0, 0.0]

    def update(self, statistic: float, peak: tuple[int, int], dy: float = 0.0, dx: float = 0.0) -> float:
        """Feed frame k's statistic and peak and the scene motion since frame k−1; return ``c_k``."""
        self._cam[0] += dy
        self._cam[1] += dx
        r, c = float(peak[0]), float(peak[1])
        entry = (float(statistic), r, c, r - self._cam[0], c - self._cam[1])
        self._hist.append(entry)
        if self.m == 1 and self.n == 1:
            return entry[0]
        rad = self.radius
        vals = [
            s
            for s, hr, hc, sr, sc in self._hist
            if (abs(hr - r) <= rad and abs(hc - c) <= rad)
            or (abs(sr - entry[3]) <= rad and abs(sc - entry[4]) <= rad)
        ]
        if len(vals) < self.m:
            return self.floor
        vals.sort(reverse=True)
        return min(entry[0], vals[self.m - 1])
