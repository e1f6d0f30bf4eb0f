"""Automatic sky-region segmentation (horizon detection) for frames that contain ground.

Seed 000 detects aircraft *above the horizon*; real frames also show ground, trees, buildings and poles
whose static structure dominates the morphological pre-processing and captures the HMM filter. This
module finds the sky region so that the detector searches only there.

Method (per frame, on a copy downscaled to at most ``work_width`` columns):

1. **Horizon line** — the straight line that best splits the frame into an upper "sky" and a lower
   "ground" population of the features (intensity, local texture), with the criterion
   of Otsu generalised to two features — minimum weighted within-class scatter
   ``n_s tr Σ_s + n_g tr Σ_g`` (Σ the 2×2 feature covariance of each side; features: intensity and the log
   of the 7×7 local standard deviation, each scaled to unit variance) — searched exhaustively over tilt
   angles and offsets with cumulative sums. (Ettinger et al.'s determinant criterion was tried first and
   degenerates to splits at the image border on grey frames.) Because the texture window straddles the
   boundary, the line tends to sit up to ~3 rows above the true horizon, on the safe side.
2. **Is there ground?** — the best split is accepted only if the lower side covers at least
   ``min_ground_fraction`` of the frame (2 %: about 10 rows of a 512-row frame; 3 % until session 6
   lost a true mountain corner of 2.8 % in V_HELICOPTER_043, and on the dev + real clips without the
   prior 2 % and 3 % give the same statistics), is much more textured than the sky (``texture_ratio``
   of the sides' median 7×7 textures, each at least ``texture_floor`` = 0.25 grey-level steps) or
   differs from it strongly in intensity (``min_separation`` pooled standard deviations). The floor
   matters on a sky flat to the grey level, whose median texture is 0 (quantisation noise alone
   makes ≈ 0.08): there any faint texture below a line made a ratio of 10⁴–10⁵, and a split with
   97 % of an enlarged frame below it and 0.06 grey levels between the sides' means was taken for
   ground (docs/evaluation.md §"Robustness to a narrower field of view"). The real ground of the dev
   clips has a median texture of 1.07 grey levels or more (5 % below 3.0), and the floor changes no
   dev frame's decision (at 0.5 neither). With the
   brightness prior ``ground='darker'`` only lines whose lower side is darker than the side above them
   compete in step 1 (a constrained search: a bright cloud bank does not hide a darker strip of real
   ground below it). Otherwise the frame is all sky and the function returns None.

   *The brightness prior* (``ground``; :func:`ground_prior` chooses it from a sequence's sensor): in
   daylight visible imagery the sky is brighter than the ground (a classical cue of sky segmentation
   for small aircraft, e.g. McGee, Sengupta & Hedrick, "Obstacle detection for small autonomous
   aircraft using sky segmentation", ICRA 2005), while clouds are brighter than the clear sky, so a
   "ground" side brighter than the sky above it is a cloud bank or a brighter lower sky. Measured on
   the dev + real clips and the synthetic ``paper15`` skies (docs/evaluation.md): every visible frame
   whose accepted split had the lower side brighter was such a false ground (V_AIRPLANE_037/052,
   V_HELICOPTER_030/043/054; the rendered cloud skies of ``paper15``, which have no ground at all, in
   20 of 20). In thermal imagery (white-hot) the ground *and* the clouds are warmer than the clear
   sky, so no prior is used there (``ground='any'``).
3. **Objects above the line** — trees, poles, masts and buildings that stick up above the horizon:
   pixels above the line whose fine texture (3×3 standard deviation) exceeds the sky's median by
   ``structure_k`` robust standard deviations, and by at least ``structure_floor`` (1) grey-level
   steps, are structure; structure connected to the ground joins it. The grey-level step is the
   smallest difference between two grey levels of the frame (1 in 8-bit video, 257 in 8-bit video
   stored as 16 bits): on a sky flat to the grey level (a clear sky in 8-bit video; a frame enlarged
   or denoised) the robust threshold alone collapses to 0, and the video codec's block edges — steps
   of one grey level, whose texture is at most ≈ 0.5 — pass it, as a grid that joined the ground and
   removed most of the sky with the target in it (docs/evaluation.md §"Robustness to a narrower field
   of view"). On the dev clips the robust threshold is 1.6–3.7 grey levels, so the floor does not act
   there.
4. The ground is grown by ``margin`` pixels (the morphology responds within its structuring element of
   an edge) and the mask is the rest.
5. **Objects entering from the image border** (``border_objects``) — a wire, a branch or a pole that
   reaches into the frame from its bottom or sides without touching the ground found by steps 1–3 (a
   frame without a horizon, or a pole standing where the horizon line has left the frame) is not
   removed by step 3. Structure as in step 3 (3×3 texture above the sky's median by ``structure_k``
   robust standard deviations; in a frame with ground, within the sky that steps 1–4 left) whose
   connected component touches the bottom, left or right border is removed (grown by ``margin``) when
   it is a real object and not sky: at least ``border_min_pixels`` pixels at the working resolution,
   its 90th-percentile texture at least ``border_contrast`` of the sky's 1–99 % intensity range (the
   block edges of a compressed flat sky pass the robust test, whose spread is ≈ 0 there, but have ≈ 3 %
   of the range; a wire has ≈ 25 %), on the side of the brightness prior against the sky right beside
   it (for ``ground='darker'`` its darkest tenth lies below the darkest tenth of a 2-px ring of sky
   around it by at least ``border_contrast`` of the range, and by more than its brightest tenth lies
   above the ring's brightest: a pole or a wire is darker than the sky on both sides of it, while a
   bright cloud edge, or the step between the sky and a bright bank, reaches no darker than the sky
   beside it; without a prior, ``ground='any'``, a cloud edge cannot be told from an object, so the
   step is not taken), and all such components together at most
   ``border_max_fraction`` of the sky (beyond that it is texture, not an object: nothing is removed).
   Measured on the dev + real clips (docs/evaluation.md): it removes the barbed wire that set the
   zero-false-alarm threshold of V_HELICOPTER_046 (and the one of V_HELICOPTER_047), and the lamp post
   of V_HELICOPTER_003/004 that set the ISD's.

For several frames the masks of up to ``max_frames`` evenly spaced frames are intersected (a pixel is
searched only if it is sky in all of them), which also covers a slowly panning camera.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import Any

import cv2
import numpy as np

from ..errors import InputError, InvalidValueError, ShapeError

__all__ = [
    "GROUND_OPTIONS",
    "GROUND_PRIORS",
    "HorizonEstimate",
    "estimate_horizon",
    "estimate_sky_mask",
    "floors_for_profile",
    "ground_option_for_profile",
    "ground_prior",
    "resolve_ground_prior",
    "sensor_of_source",
    "sky_mask_for_source",
]

#: brightness priors of the ground side against the sky side (step 2)
GROUND_PRIORS = ("any", "darker", "brighter")
#: what ``--sky-ground`` takes: a prior, or ``auto`` (from the sequence's sensor: :func:`ground_prior`)
GROUND_OPTIONS = ("auto", *GROUND_PRIORS)

#: words of a sensor description that mark thermal imagery (no brightness prior there)
_THERMAL_WORDS = ("thermal", "infrared", "lwir", "mwir", "swir", "nir", "ir", "flir")


def ground_prior(sensor: object) -> str:
    """The brightness prior for a sequence whose ``meta.json`` describes its sensor as ``sensor``:
    ``'any'`` for thermal imagery (a description with "thermal", "infrared", "IR", "LWIR", "MWIR",
    "SWIR", "NIR" or "FLIR" as a word) or no description, else ``'darker'`` (a visible camera: the sky
    is brighter than the ground; module docstring, step 2)."""
    if not isinstance(sensor, str) or not sensor.strip():
        return "any"
    words = "".join(ch if ch.isalnum() else " " for ch in sensor.lower()).split()
    return "any" if any(w in _THERMAL_WORDS for w in words) else "darker"


def ground_option_for_profile(option: str | None, profile: str) -> str:
    """``option``, or when it is None the detector profile's default: ``'any'`` (no prior) for the
    paper profile, whose ``paper15`` numbers were measured without one, ``'auto'`` for the real-video
    profile (docs/evaluation.md, "A brightness prior for the sky mask")."""
    if option is None:
        return "any" if profile == "paper" else "auto"
    return option


def floors_for_profile(profile: str) -> dict[str, float]:
    """The grey-level floors of steps 2 and 3 (``texture_floor``, ``structure_floor``) a detector
    profile's automatic mask uses: none for the paper profile, whose ``paper15`` numbers were measured
    before them (its rendered cloud skies, flat to the grey level, are where they act: 5–7 of each
    seed's 18 masks differ by 0.2–2.2 % of the frame), the defaults for the real-video profile."""
    return {"texture_floor": 0.0, "structure_floor": 0.0} if profile == "paper" else {}


def resolve_ground_prior(option: str, sensor: object) -> str:
    """The prior to use: ``option`` (``'any'``, ``'darker'``, ``'brighter'``), or with ``'auto'`` the
    one :func:`ground_prior` gives for ``sensor``."""
    if option == "auto":
        return ground_prior(sensor)
    _check_prior(option)
    return option


def sensor_of_source(source: str | os.PathLike[str]) -> str | None:
    """The ``sensor`` of the ``meta.json`` that describes a frame source (docs/datasets.md): the one in
    the folder itself (a frames folder) or beside it (``SEQ/video.mp4``, ``SEQ/frames``); None when
    there is none or it has no ``sensor``. An unreadable ``meta.json`` is an InputError naming it."""
    from ..video import source_meta

    sensor = source_meta(source).get("sensor")
    return sensor if isinstance(sensor, str) else None


def _check_prior(ground: str) -> None:
    if ground not in GROUND_PRIORS:
        raise InvalidValueError(f"ground: unknown value {ground!r} (expected 'any', 'darker' or 'brighter')")


class HorizonEstimate:
    """The best horizon line of one frame: ``row(c) = row0 + slope · (c - cx)`` (full-resolution pixels)."""

    def __init__(
        self, row0: float, slope: float, cx: float, score: float, has_ground: bool, stats: dict[str, float]
    ) -> None:
        self.row0 = row0
        self.slope = slope
        self.cx = cx
        self.score = score
        self.has_ground = has_ground
        self.stats = stats

    def row_at(self, cols: np.ndarray) -> np.ndarray:
        return self.row0 + self.slope * (np.asarray(cols, dtype=np.float64) - self.cx)

    def __repr__(self) -> str:
        return f"HorizonEstimate(row0={self.row0:.1f}, slope={self.slope:.3f}, has_ground={self.has_ground})"


def _as_frame(frame: np.ndarray, name: str = "frame") -> np.ndarray:
    a = np.asarray(frame)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if a.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        # 8- and 16-bit colour stays in its own grey levels (the floors of steps 2 and 3 count in
        # them), as `skysentry.video` converts it; other types in float32
        a = cv2.cvtColor(a if a.dtype in (np.uint8, np.uint16) else a.astype(np.float32), code)
    if a.ndim != 2:
        raise ShapeError(f"{name} must be a 2-D grey image, got shape {a.shape}")
    if a.shape[0] < 16 or a.shape[1] < 16:
        raise ShapeError(f"{name} must be at least 16×16 pixels, got {a.shape}")
    if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
        raise ShapeError(f"{name} must be a real numeric image, got dtype {a.dtype}")
    a = a.astype(np.float32)
    if not np.all(np.isfinite(a)):
        raise InvalidValueError(f"{name} contains NaN or infinite values")
    lo, hi = float(a.min()), float(a.max())
    if max(abs(lo), abs(hi)) > 1e6:  # float frames far beyond 16-bit grey levels: the squared texture
        # statistics below would overflow float32; the mask depends on relative levels only, so map
        # the frame's range onto [0, 65535] (computed in float64)
        a = ((a.astype(np.float64) - lo) * (65535.0 / (hi - lo) if hi > lo else 0.0)).astype(np.float32)
    return a


def _features(small: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    g = cv2.GaussianBlur(small, (0, 0), 1.0)
    m = cv2.blur(g, (7, 7))
    m2 = cv2.blur(g * g, (7, 7))
    tex = np.sqrt(np.clip(m2 - m * m, 0, None))
    return g, tex


def _best_split(
    feat: np.ndarray, h: int, w: int, angles: np.ndarray, sign: int = 0
) -> tuple[float, float, float, np.ndarray]:
    """Otsu (between-class scatter) criterion over lines; returns (row0 at centre column, slope, J, per-pixel 'above' mask).
    ``sign`` < 0 (> 0): only lines whose lower side is darker (brighter) in feature 0 (intensity) compete."""
    rows, cols = np.mgrid[0:h, 0:w]
    cx = (w - 1) / 2.0
    x = feat.reshape(-1, 2).astype(np.float64)
    n = x.shape[0]
    best = (-math.inf, 0.0, 0.0)
    lo, hi = int(0.02 * n), int(0.98 * n)
    for slope in np.tan(angles):
        d = (rows - slope * (cols - cx)).ravel()  # line offset of each pixel
        order = np.argsort(d, kind="stable")
        xs = x[order]
        c1 = np.cumsum(xs, axis=0)
        c2 = np.cumsum(xs[:, :, None] * xs[:, None, :], axis=0)
        k = np.arange(lo, hi, max(1, (hi - lo) // 400))
        na = (k + 1).astype(np.float64)
        nb = n - na
        ma = c1[k] / na[:, None]
        mb = (c1[-1] - c1[k]) / nb[:, None]
        sa = c2[k] / na[:, None, None] - ma[:, :, None] * ma[:, None, :]
        sb = (c2[-1] - c2[k]) / nb[:, None, None] - mb[:, :, None] * mb[:, None, :]
        # Otsu / Fisher: maximise the between-class scatter = minimise the weighted within-class scatter
        within = na * np.trace(sa, axis1=1, axis2=2) + nb * np.trace(sb, axis1=1, axis2=2)
        j = -within / n
        if sign:
            j = np.where(np.sign(mb[:, 0] - ma[:, 0]) == np.sign(sign), j, -math.inf)
        i = int(np.argmax(j))
        if not math.isfinite(j[i]):
            continue
        if j[i] > best[0]:
            best = (float(j[i]), float(slope), float(d[order[k[i]]]))
    jbest, slope, off = best
    above = (rows - slope * (cols - cx)) <= off
    return off, slope, jbest, above


def estimate_horizon(
    frame: np.ndarray,
    *,
    work_width: int = 320,
    max_tilt_deg: float = 20.0,
    min_ground_fraction: float = 0.02,
    texture_ratio: float = 2.0,
    min_separation: float = 3.0,
    ground: str = "any",
    texture_floor: float = 0.25,
) -> HorizonEstimate:
    """Find the horizon line of one frame and decide whether the frame has ground (steps 1–2 above;
    ``ground`` the brightness prior of step 2, ``texture_floor`` its least texture in grey-level
    steps)."""
    _check_prior(ground)
    _check_floor("texture_floor", texture_floor)
    a = _as_frame(frame)
    h0, w0 = a.shape
    scale = min(1.0, work_width / w0)
    small = cv2.resize(
        a, (max(16, int(round(w0 * scale))), max(16, int(round(h0 * scale)))), interpolation=cv2.INTER_AREA
    )
    h, w = small.shape
    g, tex = _features(small)
    # normalise features so the criterion does not depend on the grey-level units
    sd = float(g.std()) or 1.0
    lt = np.log(tex + 0.5)
    feat = np.stack([g / sd, lt / (float(lt.std()) or 1.0)], axis=-1)
    angles = np.radians(np.arange(-max_tilt_deg, max_tilt_deg + 1e-9, 2.5))
    # the brightness prior restricts the lines that compete (a constrained search, so a bright cloud
    # bank does not hide a darker strip of real ground below it)
    sign = {"any": 0, "darker": -1, "brighter": 1}[ground]
    off, slope, jbest, above = _best_split(feat, h, w, angles, sign)
    below = ~above
    frac = float(below.mean())
    tex_s = float(np.median(tex[above])) if above.any() else 0.0
    tex_g = float(np.median(tex[below])) if below.any() else 0.0
    gi_s, gi_g = g[above], g[below]
    if gi_s.size > 1 and gi_g.size > 1:
        pooled = math.sqrt(0.5 * (float(gi_s.var()) + float(gi_g.var()))) or 1e-6
        diff = float(gi_g.mean()) - float(gi_s.mean())  # ground side minus sky side
        sep = abs(diff) / pooled
    else:
        diff, sep = 0.0, 0.0
    # textures below `texture_floor` grey-level steps count as that floor: on a sky flat to the grey
    # level the sky's median texture is 0 and any faint texture below a line was "much more textured"
    step = _grey_step(a)
    floor = texture_floor * step
    ratio = (max(tex_g, floor) + 1e-6) / (max(tex_s, floor) + 1e-6)
    has_ground = frac >= min_ground_fraction and (ratio >= texture_ratio or sep >= min_separation)
    if not math.isfinite(jbest):  # no line satisfies the prior
        has_ground = False
    if ground == "darker":
        has_ground = has_ground and diff < 0
    elif ground == "brighter":
        has_ground = has_ground and diff > 0
    stats = {
        "ground_fraction": frac,
        "texture_ratio": ratio,
        "separation": sep,
        "ground_minus_sky": diff,  # mean grey level of the ground side minus the sky side
        "sky_texture": tex_s,  # median 7×7 texture of each side (grey levels)
        "ground_texture": tex_g,
        "grey_step": step,  # the frame's smallest difference between two grey levels (the floors' unit)
        "scale": scale,
    }
    cx = (w0 - 1) / 2.0
    return HorizonEstimate(
        row0=(off + 0.5) / scale - 0.5, slope=slope, cx=cx, score=jbest, has_ground=has_ground, stats=stats
    )


def _mask_one(
    a: np.ndarray,
    hor: HorizonEstimate,
    *,
    work_width: int,
    margin: int,
    structure_k: float,
    structure_floor: float = 1.0,
) -> np.ndarray:
    h0, w0 = a.shape
    scale = min(1.0, work_width / w0)
    small = cv2.resize(
        a, (max(16, int(round(w0 * scale))), max(16, int(round(h0 * scale)))), interpolation=cv2.INTER_AREA
    )
    h, w = small.shape
    g, tex = _features(small)
    rows, cols = np.mgrid[0:h, 0:w]
    line = (hor.row0 + 0.5) * scale - 0.5 + hor.slope * (cols - (w - 1) / 2.0)
    ground = rows > line
    sky = ~ground
    if sky.sum() < 32:
        return np.zeros((h0, w0), dtype=bool)
    # structure above the line: pixels whose fine texture (3×3 standard deviation) is far above the sky's
    m1 = cv2.blur(g, (3, 3))
    m2 = cv2.blur(g * g, (3, 3))
    tex3 = np.sqrt(np.clip(m2 - m1 * m1, 0, None))
    t_s = tex3[sky]
    med_t = float(np.median(t_s))
    mad_t = float(np.median(np.abs(t_s - med_t))) * 1.4826 + 1e-3
    # ... and by at least `structure_floor` grey-level steps: on a sky flat to the grey level the
    # median and the MAD are 0, and the robust test alone would pass every one-step edge
    thr = max(med_t + structure_k * mad_t, structure_floor * hor.stats["grey_step"])  # (from step 2)
    struct = sky & (tex3 > thr)
    seed = ground | struct
    n, lab = cv2.connectedComponents(seed.astype(np.uint8), connectivity=8)
    touching = np.unique(lab[ground])
    grown = np.isin(lab, touching[touching > 0])
    full = cv2.resize(grown.astype(np.uint8), (w0, h0), interpolation=cv2.INTER_NEAREST).astype(bool)
    if margin > 0:
        kern = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * margin + 1, 2 * margin + 1))
        full = cv2.dilate(full.astype(np.uint8), kern).astype(bool)
    return ~full


def _check_floor(name: str, v: object) -> None:
    if (
        isinstance(v, bool)
        or not isinstance(v, int | float | np.integer | np.floating)
        or not (math.isfinite(v) and v >= 0)
    ):
        raise InvalidValueError(f"{name} must be a finite number >= 0, got {v!r}")


def _grey_step(a: np.ndarray) -> float:
    """The smallest positive difference between two grey levels of ``a`` (frames above 10⁶ pixels
    are read at every other row and column); 0 for a constant frame."""
    v = np.unique(a[::2, ::2] if a.size > 1_000_000 else a)
    return float(np.diff(v).min()) if v.size > 1 else 0.0


def _border_objects(
    a: np.ndarray,
    *,
    work_width: int,
    margin: int,
    structure_k: float,
    ground: str,
    min_pixels: int,
    contrast: float,
    max_fraction: float,
    sky: np.ndarray | None = None,
) -> np.ndarray | None:
    """Step 5 of the module docstring: the mask (True = sky) without the structure that enters from the
    bottom, left or right border, or None when there is none. ``sky`` (full resolution, True = sky so
    far): where steps 1–4 found ground, only structure in their sky counts (statistics there too)."""
    h0, w0 = a.shape
    scale = min(1.0, work_width / w0)
    small = cv2.resize(
        a, (max(16, int(round(w0 * scale))), max(16, int(round(h0 * scale)))), interpolation=cv2.INTER_AREA
    )
    g, _tex = _features(small)
    h, w = g.shape
    m1 = cv2.blur(g, (3, 3))
    m2 = cv2.blur(g * g, (3, 3))
    tex3 = np.sqrt(np.clip(m2 - m1 * m1, 0, None))
    if sky is None:
        allowed = np.ones((h, w), dtype=bool)
    else:
        allowed = cv2.resize(sky.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).astype(bool)
        if allowed.sum() < 32:
            return None
    t_s, g_s = tex3[allowed], g[allowed]
    med_t = float(np.median(t_s))
    mad_t = float(np.median(np.abs(t_s - med_t))) * 1.4826 + 1e-3
    struct = (tex3 > med_t + structure_k * mad_t) & allowed
    n, lab, cstats, _ = cv2.connectedComponentsWithStats(struct.astype(np.uint8), connectivity=8)
    spread = float(np.percentile(g_s, 99) - np.percentile(g_s, 1))
    keep = np.zeros(n, dtype=bool)
    for i in range(1, n):
        x, y, cw, ch, area = (int(v) for v in cstats[i])
        if area < min_pixels or not (y + ch >= h or x == 0 or x + cw >= w):
            continue
        y0, y1, x0, x1 = max(0, y - 3), min(h, y + ch + 3), max(0, x - 3), min(w, x + cw + 3)
        sel = lab[y0:y1, x0:x1] == i
        gw = g[y0:y1, x0:x1]
        if float(np.percentile(tex3[y0:y1, x0:x1][sel], 90)) < contrast * spread:
            continue
        # its polarity against its own surroundings (a 2-px ring in the sky), whatever the sky's
        # gradient across the frame: how far its darkest tenth reaches below the ring's darkest, against
        # how far its brightest reaches above the ring's brightest (a pole or wire is darker than the sky
        # on both sides of it; a cloud edge, or the step to a bright bank, reaches no darker than it)
        ring = (cv2.dilate(sel.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) & ~sel) & allowed[
            y0:y1, x0:x1
        ]
        if not ring.any():
            continue
        lo, hi = (float(v) for v in np.percentile(gw[sel], (10, 90)))
        r_lo, r_hi = (float(v) for v in np.percentile(gw[ring], (10, 90)))
        below, above = r_lo - lo, hi - r_hi  # how far it reaches past the sky beside it, each way
        need = contrast * spread
        if ground == "darker" and not (below >= need and below > above):
            continue
        if ground == "brighter" and not (above >= need and above > below):
            continue
        keep[i] = True
    if not keep.any():
        return None
    obj = keep[lab]
    if float(obj.sum()) > max_fraction * float(allowed.sum()):
        return None
    full = cv2.resize(obj.astype(np.uint8), (w0, h0), interpolation=cv2.INTER_NEAREST)
    if margin > 0:
        full = cv2.dilate(full, cv2.getStructuringElement(cv2.MORPH_RECT, (2 * margin + 1, 2 * margin + 1)))
    return ~full.astype(bool)


def estimate_sky_mask(
    frames: np.ndarray | Sequence[np.ndarray] | Iterable[np.ndarray],
    *,
    margin: int = 4,
    max_frames: int = 5,
    work_width: int = 320,
    max_tilt_deg: float = 20.0,
    min_ground_fraction: float = 0.02,
    texture_ratio: float = 2.0,
    min_separation: float = 3.0,
    structure_k: float = 8.0,
    structure_floor: float = 1.0,
    texture_floor: float = 0.25,
    ground: str = "any",
    border_objects: bool = True,
    border_min_pixels: int = 20,
    border_contrast: float = 0.1,
    border_max_fraction: float = 0.1,
) -> np.ndarray | None:
    """Estimate the region to search (True = sky) of a frame or a sequence of frames.

    Parameters
    ----------
    frames : ndarray (H, W) or (T, H, W), or a sequence/iterable of 2-D frames
        Grey frames (colour frames are converted).
    margin : int
        Pixels by which the ground (and what sticks up from it) is grown before it is removed.
    max_frames : int
        How many evenly spaced frames of a sequence are segmented; their sky masks are intersected.
    work_width : int
        Frames are segmented downscaled to at most this many columns.
    max_tilt_deg, min_ground_fraction, texture_ratio, min_separation, structure_k
        See the module docstring (steps 1–3).
    texture_floor, structure_floor
        The least texture steps 2 and 3 count, in grey-level steps (the smallest difference between
        two grey levels of the frame): 0.25 and 1 (module docstring).
    ground : str
        Brightness prior of the ground side (step 2): ``'any'`` (default), ``'darker'`` (visible
        imagery: the sky is brighter than the ground) or ``'brighter'``; :func:`ground_prior` picks
        it from a sensor description.
    border_objects, border_min_pixels, border_contrast, border_max_fraction
        Step 5 (module docstring): remove structure entering from the bottom, left or right border
        that steps 1–4 did not attach to the ground, on the side of the brightness prior (so only with
        ``ground`` ``'darker'`` or ``'brighter'``; ``border_objects=False``: steps 1–4 only).

    Returns
    -------
    ndarray of bool (H, W) or None
        None when no sampled frame has ground or an object entering from the border (search the
        whole frame).

    Examples
    --------
    >>> import numpy as np
    >>> sky = np.full((64, 80), 180.0); sky[48:] = 60 + 40 * np.random.default_rng(0).random((16, 80))
    >>> m = estimate_sky_mask(sky, margin=2)
    >>> bool(m[:40].all()), bool(m[50:].any())
    (True, False)
    """
    if isinstance(margin, bool) or not isinstance(margin, int | np.integer) or margin < 0:
        raise InvalidValueError(f"margin must be a non-negative integer, got {margin!r}")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int | np.integer) or max_frames < 1:
        raise InvalidValueError(f"max_frames must be a positive integer, got {max_frames!r}")
    if not 0 < min_ground_fraction < 1:
        raise InvalidValueError(f"min_ground_fraction must be in (0, 1), got {min_ground_fraction!r}")
    _check_prior(ground)
    _check_floor("structure_floor", structure_floor)
    _check_floor("texture_floor", texture_floor)
    if (
        isinstance(border_min_pixels, bool)
        or not isinstance(border_min_pixels, int | np.integer)
        or border_min_pixels < 1
    ):
        raise InvalidValueError(f"border_min_pixels must be a positive integer, got {border_min_pixels!r}")
    for name, v in (
        ("border_contrast", border_contrast),
        ("border_max_fraction", border_max_fraction),
    ):
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 1:
            raise InvalidValueError(f"{name} must be a number in [0, 1], got {v!r}")
    if isinstance(frames, np.ndarray) and frames.ndim == 2:
        stack: list[np.ndarray] = [frames]
    elif isinstance(frames, np.ndarray) and frames.ndim == 3 and frames.shape[-1] not in (3, 4):
        stack = list(frames)
    elif isinstance(frames, np.ndarray) and frames.ndim == 3:
        stack = [frames]
    else:
        stack = list(frames)
    if not stack:
        raise ShapeError("frames is empty")
    idx = np.unique(np.linspace(0, len(stack) - 1, min(max_frames, len(stack))).round().astype(int))
    mask: np.ndarray | None = None
    shape = None
    for i in idx:
        a = _as_frame(stack[i], f"frames[{i}]")
        if shape is None:
            shape = a.shape
        elif a.shape != shape:
            raise ShapeError(f"frames[{i}] has shape {a.shape}, expected {shape}")
        hor = estimate_horizon(
            a,
            work_width=work_width,
            max_tilt_deg=max_tilt_deg,
            min_ground_fraction=min_ground_fraction,
            texture_ratio=texture_ratio,
            min_separation=min_separation,
            ground=ground,
            texture_floor=texture_floor,
        )
        m = (
            _mask_one(
                a,
                hor,
                work_width=work_width,
                margin=int(margin),
                structure_k=structure_k,
                structure_floor=float(structure_floor),
            )
            if hor.has_ground
            else None
        )
        if border_objects and ground != "any" and (m is None or m.any()):
            found = _border_objects(
                a,
                work_width=work_width,
                margin=int(margin),
                structure_k=structure_k,
                ground=ground,
                min_pixels=int(border_min_pixels),
                contrast=float(border_contrast),
                max_fraction=float(border_max_fraction),
                sky=m,
            )
            if found is not None:
                m = found if m is None else (m & found)
        if m is None:
            continue
        mask = m if mask is None else (mask & m)
    return mask


def sky_mask_for_source(
    source: str | os.PathLike[str], *, margin: int = 4, max_frames: int = 5, **kwargs: Any
) -> np.ndarray | None:
    """:func:`estimate_sky_mask` on ``max_frames`` evenly spaced frames of a video file or image folder.

    The source is read with :func:`skysentry.video.read_frames` (only the sampled frames are kept).
    Extra keyword arguments are passed to :func:`estimate_sky_mask`. Returns None when no sampled frame
    has ground; raises InputError when the mask would select no pixel (ground only).
    """
    from ..video import frame_count, read_frames

    if isinstance(max_frames, bool) or not isinstance(max_frames, int | np.integer) or max_frames < 1:
        raise InvalidValueError(f"max_frames must be a positive integer, got {max_frames!r}")
    n = frame_count(source)
    want = set(
        np.unique(np.linspace(0, max(n - 1, 0), min(max_frames, max(n, 1))).round().astype(int)).tolist()
    )
    numbered = [(k, f) for k, f in enumerate(read_frames(source)) if k in want]
    if not numbered:
        raise ShapeError(f"{source}: no frames")
    try:
        # checked here under the source's own frame numbers (estimate_sky_mask numbers its sample)
        for k, f in numbered:
            _as_frame(f, f"frame {k}")
        mask = estimate_sky_mask([f for _, f in numbered], margin=margin, max_frames=max_frames, **kwargs)
    except (ShapeError, InvalidValueError) as exc:  # (frames too small, NaN pixels, …): name the source
        raise type(exc)(f"{source}: {exc}") from None
    if mask is not None and not mask.any():
        # A detector restricted to no pixel cannot run: say so instead of failing later on the mask.
        raise InputError(
            f"{source}: the automatic sky mask found no sky (the frames show ground only); "
            "give a mask or switch automatic sky masking off"
        )
    return mask
