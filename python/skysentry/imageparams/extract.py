"""Segment the intruder around a declared pixel and measure its image parameters (x, y, S_x, S_y).

Seed 001 (Bauer et al.) takes the intruder image centroid (x, y) and the intruder image sizes
(S_x, S_y) as given (its eq. (1): ``x = f X/Z``, ``S_x = f R_x/Z``); seed 000 (James, Ford & Molloy)
stops at a declared pixel. This module measures the four image parameters from a frame — normally the
detector's morphology output, where the target is a positive blob over a near-zero background —
around the pixel the detector declared.

Method (every number below is a field of :class:`ExtractionConfig`):

1. **Seed.** The brightest pixel (largest ``polarity``-signed value) within ``search_radius`` pixels
   (Chebyshev distance) of the declared pixel (ties: the one nearest the declared pixel). The HMM's
   declared pixel can lag the target by a pixel or two, so the seed is searched, not assumed.
2. **Window and background.** A square window of half-size ``window`` around the seed, clipped to the
   image. The background ``b`` is estimated from the window's outer ring (``ring`` pixels wide):
   ``background="plane"`` (default) fits a plane by least squares and refits without the ring pixels
   more than 3σ off (clutter, the target's tail), so a sky gradient across a large window on a raw
   frame is not taken for contrast; ``"median"`` uses the ring's median. The noise ``σ`` is 1.4826 ×
   the median absolute deviation of the ring about the background. The ring rather than the whole
   window: a close, large target may cover most of the window. The window is background-subtracted
   and b = 0 from here on.
3. **Threshold.** ``t = b + fraction · (p − b)`` with ``p`` the seed value, raised to at least
   ``b + min_snr · σ``. The default ``fraction = 0.15`` is low on purpose: an aircraft's wings are
   often thinner than a pixel, so after area sampling and optical blur they are only 10–25 % of the
   fuselage's contrast; a half-maximum threshold would measure the fuselage alone (on the renderer's
   head-on Cessna at 800 m: S_x = 2.6 px for a true 12.1 px). If ``p < b + min_snr · σ`` the target is
   not resolved and the result has ``ok = False``.
4. **Component.** The 8-connected component of ``{pixel ≥ t}`` that contains the seed
   (``cv2.connectedComponentsWithStats``). If it comes within ``margin`` pixels of the background
   ring on a window side that is not the image border, the window is doubled (up to ``max_window``)
   and steps 2–4 are redone; a component still truncated at ``max_window`` gives ``ok = False``. An
   unresolved peak (step 3) also doubles the window before giving up, because a ring that lies
   inside a target larger than the window sees no contrast.
5. **Centroid.** Intensity-weighted mean of pixel positions with weights ``max(v − b, 0)`` over the
   component grown by ``grow`` pixels (a (2·grow+1)² dilation, so the blurred tails below the
   threshold contribute symmetrically and a sub-pixel shift is not quantised by the threshold).
6. **Sizes** (``size_method="local"``, the default). ``S_x`` is the horizontal extent of the
   component with each edge placed where the profile falls to ``size_level`` (½) of its *local*
   plateau: in every row of the component, from the leftmost (rightmost) component pixel the profile
   is followed inward up the blurred edge until it stops rising by more than the noise (at most
   ``edge_width`` pixels) — that is the plateau of this part of the target (a wing's level, not the
   fuselage's) — and the crossing of ``b + size_level · (plateau − b)`` is interpolated linearly
   between pixel centres. ``S_x`` = max right edge − min left edge, over the rows that pass through
   the core (whose maximum reaches ``size_level`` of the peak: a wing's row passes through the
   fuselage, a row of noisy blur tail above the target does not). ``S_y`` likewise per column. At the
   image border the edge is put half a pixel beyond the last pixel. Why half the local plateau: the
   edge of a blurred part of uniform contrast lies where its profile crosses half its plateau (for a
   symmetric PSF), so each part's extent is its geometric extent — the paper's "maximum horizontal
   size of the vertex set in the image plane" (Section IV). ``size_method="threshold"`` instead puts
   every edge at the segmentation threshold ``t`` (then use ``fraction = 0.5``: the half-maximum
   extent of a single uniform blob). The edge points are returned
   (:attr:`Segmentation.edge_points`) so sizes can be ego-motion compensated by rotating the outline.

Coordinates: pixel ``(row, col)`` has its centre at ``(x, y) = (col, row)`` — OpenCV's convention; x
grows to the right, y downwards.

Note on the morphology output: a bottom-hat/top-hat with an ``s × s`` structuring element keeps only
structures narrower than ``s``. A close intruder that outgrows the element is hollowed out in the
morphology output; segment the raw frame instead (``polarity="dark"`` for a dark aircraft against
the sky; the plane background removes the sky gradient) — :class:`ImageParamsTracker` switches
automatically with ``raw_switch_px``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .._numbers import real_number
from ..errors import DtypeError, InvalidValueError, ShapeError

__all__ = [
    "ExtractionConfig",
    "ImageParams",
    "Segmentation",
    "extract_image_params",
    "segment",
]

_MAD_TO_SIGMA = 1.4826  # 1 / Phi^-1(3/4): MAD → standard deviation for Gaussian noise
_POLARITIES = ("bright", "dark")
_SIZE_METHODS = ("local", "threshold")


@dataclass(frozen=True)
class ImageParams:
    """The intruder's image parameters of seed 001, eq. (1), measured in one frame.

    Attributes
    ----------
    x, y : float
        Centroid: x horizontal (column direction, right), y vertical (row direction, down), in pixels.
        In ``frame="pixel"`` coordinates the centre of pixel (row, col) is (col, row); in
        ``"centred"`` they are relative to the principal point; in ``"reference"`` they are
        camera-centred coordinates in the ego-motion-compensated reference camera (see
        :func:`skysentry.imageparams.compensate_ego_motion`).
    sx, sy : float
        Image sizes S_x (horizontal) and S_y (vertical) in pixels: extents of the segmented blob at the
        threshold crossing.
    row, col : int
        The seed pixel of the blob (its brightest pixel near the declared pixel).
    area : int
        Number of pixels in the segmented component (0 when not ``ok``).
    peak : float
        Seed value above the background estimate (contrast, grey levels of the input).
    ok : bool
        False when the target is not resolved (peak below ``min_snr`` noise levels) or its component is
        truncated by the largest window; x and y are then the seed pixel, sx and sy are NaN.
    frame : str
        ``"pixel"``, ``"centred"`` or ``"reference"``: the coordinate frame of x, y.
    """

    x: float
    y: float
    sx: float
    sy: float
    row: int
    col: int
    area: int
    peak: float
    ok: bool
    frame: str = "pixel"

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (JSON-serialisable)."""
        return dataclasses.asdict(self)


#: Largest ``ExtractionConfig.grow``: a tail of a blurred target is a few pixels wide (grow = 2 leaves
#: under 0.05 px of centroid bias), and the dilation kernel is ``(2·grow + 1)²`` bytes.
MAX_GROW = 64


@dataclass(frozen=True, kw_only=True)
class ExtractionConfig:
    """Parameters of the segmentation in :func:`segment` (see the module docstring for the method).

    Attributes
    ----------
    fraction : float
        Segmentation threshold as a fraction of the peak above background, in (0, 1). Low (0.15) so
        thin parts (wings) stay connected; with ``size_method="threshold"`` use 0.5.
    min_snr : float
        The threshold is at least ``min_snr`` robust noise levels above background, and a peak below
        that is "not resolved" (``ok = False``). ≥ 0.
    search_radius : int
        Chebyshev radius around the declared pixel searched for the seed (brightest) pixel. ≥ 0.
    window : int
        Initial half-size of the square analysis window, ≥ 2.
    max_window : int
        Largest half-size the window may be doubled to, ≥ ``window``.
    ring : int
        Width in pixels of the window's outer ring used for the background estimate, ≥ 1 and
        < ``window``.
    margin : int
        Clearance in pixels the component must keep from the background ring, else the window grows;
        ≥ 0. It keeps the blurred tail of the target out of the background estimate.
    grow : int
        Dilation radius of the component for the centroid weights, in [0, :data:`MAX_GROW`]. The
        weights are then not cut at the threshold, which would bias a sub-pixel centroid of a small
        blurred target (grow = 1: up to 0.18 px on 3-px blobs; grow = 2: under 0.05 px).
    polarity : str
        ``"bright"`` (target above background: morphology output, thermal) or ``"dark"`` (target below
        background: raw visible frame of an aircraft against the sky; the image is negated).
    background : str
        Background model over the window, from its ring: ``"plane"`` (robust plane fit: follows sky
        gradients on raw frames) or ``"median"`` (a constant).
    size_method : str
        ``"local"`` (edges at ``size_level`` of the local plateau) or ``"threshold"`` (edges at the
        segmentation threshold).
    size_level : float
        Fraction of the local plateau at which an edge is placed, in (0, 1); ½ for a symmetric PSF.
    edge_width : int
        Most pixels the edge search follows the profile inward to find the local plateau, ≥ 1 (covers
        blurs up to σ ≈ edge_width / 2.5).
    """

    fraction: float = 0.15
    min_snr: float = 4.0
    search_radius: int = 2
    window: int = 10
    max_window: int = 128
    ring: int = 2
    margin: int = 3
    grow: int = 2
    polarity: str = "bright"
    size_method: str = "local"
    background: str = "plane"
    size_level: float = 0.5
    edge_width: int = 3

    def __post_init__(self) -> None:
        _check_real("fraction", self.fraction)
        if not 0.0 < self.fraction < 1.0:
            raise InvalidValueError(f"fraction must be in (0, 1), got {self.fraction!r}")
        _check_real("min_snr", self.min_snr)
        if self.min_snr < 0:
            raise InvalidValueError(f"min_snr must be >= 0, got {self.min_snr!r}")
        for name, lo in (
            ("search_radius", 0),
            ("window", 2),
            ("max_window", 2),
            ("ring", 1),
            ("margin", 0),
            ("grow", 0),
            ("edge_width", 1),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise InvalidValueError(f"{name} must be an integer, got {value!r}")
            if value < lo:
                raise InvalidValueError(f"{name} must be >= {lo}, got {value!r}")
        if self.grow > MAX_GROW:  # the dilation kernel is (2·grow + 1)² bytes: 10**6 asked for 3.6 TiB
            raise InvalidValueError(f"grow must be <= {MAX_GROW}, got {self.grow!r}")
        if self.max_window < self.window:
            raise InvalidValueError(f"max_window ({self.max_window}) must be >= window ({self.window})")
        if self.ring >= self.window:
            raise InvalidValueError(f"ring ({self.ring}) must be < window ({self.window})")
        _check_real("size_level", self.size_level)
        if not 0.0 < self.size_level < 1.0:
            raise InvalidValueError(f"size_level must be in (0, 1), got {self.size_level!r}")
        if self.background not in ("plane", "median"):
            raise InvalidValueError(f"unknown background {self.background!r} (expected 'plane' or 'median')")
        if self.size_method not in _SIZE_METHODS:
            raise InvalidValueError(
                f"unknown size_method {self.size_method!r} (expected 'local' or 'threshold')"
            )
        if self.polarity not in _POLARITIES:
            raise InvalidValueError(f"unknown polarity {self.polarity!r} (expected 'bright' or 'dark')")

    def to_json(self) -> str:
        """Serialise to JSON (round-trips through :meth:`from_json`)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> ExtractionConfig:
        """Build from the JSON written by :meth:`to_json`; unknown keys are an error."""
        try:
            data = json.loads(text)
        except (TypeError, ValueError) as exc:  # None: TypeError; not JSON: JSONDecodeError
            raise InvalidValueError(f"ExtractionConfig JSON: not readable ({exc})") from None
        if not isinstance(data, dict):
            raise InvalidValueError("ExtractionConfig JSON must be an object")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(map(str, set(data) - names))
        if unknown:
            raise InvalidValueError(f"unknown ExtractionConfig field(s): {', '.join(unknown)}")
        return cls(**data)


@dataclass(frozen=True)
class Segmentation:
    """Full result of :func:`segment`: the image parameters plus what they were measured from.

    Attributes
    ----------
    params : ImageParams
        The measured parameters (pixel frame).
    background, noise, threshold : float
        Robust background, robust noise level and the threshold used (in polarity-signed grey levels;
        the threshold is NaN when the target is not resolved, ``params.ok`` False, as are its sizes).
    window : tuple of int
        ``(row0, row1, col0, col1)``: the final analysis window, half-open, in image pixels.
    mask : ndarray of bool
        The component, shape ``(row1 - row0, col1 - col0)`` (empty when not ``ok``).
    edge_points : ndarray, shape (n, 2)
        The sub-pixel edges of the outline as ``(x, y)`` image coordinates: first the per-row
        left/right edges (``n_row_edges`` of them, which define S_x), then the per-column top/bottom
        edges (which define S_y).
    n_row_edges : int
        Number of leading rows of ``edge_points`` that are per-row (left/right) edges.
    """

    params: ImageParams
    background: float
    noise: float
    threshold: float
    window: tuple[int, int, int, int]
    mask: NDArray[np.bool_] = field(repr=False)
    edge_points: NDArray[np.float64] = field(repr=False)
    n_row_edges: int = 0

    @property
    def row_edge_points(self) -> NDArray[np.float64]:
        """The per-row left/right edges (their x extent is S_x)."""
        return self.edge_points[: self.n_row_edges]

    @property
    def col_edge_points(self) -> NDArray[np.float64]:
        """The per-column top/bottom edges (their y extent is S_y)."""
        return self.edge_points[self.n_row_edges :]


def _check_real(name: str, value: object) -> None:
    v = real_number(value)
    if v is None:
        raise InvalidValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(v):
        raise InvalidValueError(f"{name} must be finite, got {value!r}")


def _as_image(image: object) -> NDArray[np.float64]:
    if not isinstance(image, np.ndarray):
        raise DtypeError(f"image must be a numpy array, got {type(image).__name__}")
    if image.dtype == np.bool_ or not (
        np.issubdtype(image.dtype, np.integer) or np.issubdtype(image.dtype, np.floating)
    ):
        raise DtypeError(f"image must have an integer or floating dtype, got {image.dtype}")
    if image.ndim != 2:
        raise ShapeError(f"image must be 2-dimensional, got shape {image.shape}")
    if image.size == 0:
        raise ShapeError(f"image must not be empty, got shape {image.shape}")
    return image  # type: ignore[return-value]


def _check_pixel(row: object, col: object, shape: tuple[int, ...]) -> tuple[int, int]:
    out = []
    for name, value, n in (("row", row, shape[0]), ("col", col, shape[1])):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise InvalidValueError(f"{name} must be an integer pixel index, got {value!r}")
        if not 0 <= int(value) < n:
            raise InvalidValueError(f"{name} = {value} is outside the image (0 <= {name} < {n})")
        out.append(int(value))
    return out[0], out[1]


def _crossing(inside: float, outside: float, t: float) -> float:
    """Fraction of the way from the inside pixel centre to the outside one where the profile crosses t."""
    denom = inside - outside
    if denom <= 0.0:  # cannot happen for inside >= t > outside; guard anyway
        return 0.5
    return float(min(max((inside - t) / denom, 0.0), 1.0))


def _edge_1d(prof: NDArray[np.float64], j: int, step: int, level: float, reach: int, border: bool) -> float:
    """Sub-pixel position (profile index) where ``prof`` falls through ``level`` going from pixel ``j``
    in direction ``step`` (±1). Walks outward at most ``reach`` pixels while still above the level, or
    inward to the first pixel at or above it. ``border``: the profile ends at the image border there."""
    n = prof.shape[0]
    k = j
    if prof[k] >= level:
        for _ in range(reach):
            if 0 <= k + step < n and prof[k + step] >= level:
                k += step
            else:
                break
        if not 0 <= k + step < n:
            return k + step * 0.5 if border else float(k)
        return k + step * _crossing(float(prof[k]), float(prof[k + step]), level)
    while 0 <= k - step < n and prof[k] < level:
        k -= step
    if prof[k] < level:  # pragma: no cover - the level never exceeds the inward maximum
        return float(j)
    return k + step * _crossing(float(prof[k]), float(prof[k + step]), level)


def _edges(
    values: NDArray[np.float64],
    mask: NDArray[np.bool_],
    t: float,
    background: float,
    peak_value: float,
    noise: float,
    r0: int,
    c0: int,
    shape: tuple[int, int],
    cfg: ExtractionConfig,
) -> tuple[float, float, float, float, NDArray[np.float64], int]:
    """Sub-pixel edges of the component outline, per row (left/right) and per column (top/bottom).

    ``size_method="threshold"``: where the profile crosses the segmentation threshold ``t``.
    ``size_method="local"``: where it crosses ``size_level`` of the *local* level, the largest value
    within ``edge_width`` pixels inside the outline pixel (module docstring, step 6).
    """
    height, width = shape
    win_h, win_w = mask.shape
    pts: list[tuple[float, float]] = []
    ext = [math.inf, -math.inf, math.inf, -math.inf]  # left, right, top, bottom
    local = cfg.size_method == "local"
    ew = cfg.edge_width

    # a rise of less than `tol` per pixel counts as the plateau (noise, or the flat top of a part)
    tol = max(noise, 0.02 * (peak_value - background))

    def level_for(prof: NDArray[np.float64], j: int, step: int) -> float:
        if not local:
            return t
        # walk inward up the blurred edge until it flattens out (at most edge_width pixels): the
        # local plateau of this part of the outline (a wing's level, not the fuselage's)
        k = j
        for _ in range(ew):
            nxt = k - step
            if not 0 <= nxt < prof.shape[0] or prof[nxt] <= prof[k] + tol:
                break
            k = nxt
        plateau = float(prof[k])
        if 0 <= k - step < prof.shape[0]:
            plateau = max(plateau, float(prof[k - step]))
        return background + cfg.size_level * (plateau - background)

    # "local": only rows (columns) that pass through the core — whose maximum inside the component
    # reaches size_level of the peak — define S_x (S_y). A thin wing's row passes through the fuselage
    # and counts; a row made only of the blurred, noisy tail above or below the target does not.
    core = background + cfg.size_level * (peak_value - background)
    masked = np.where(mask, values, -np.inf)
    for ri in np.flatnonzero(mask.any(axis=1)):
        if local and masked[ri].max() < core:
            continue
        cols = np.flatnonzero(mask[ri])
        prof = values[ri]
        for j, step, slot in ((int(cols[0]), -1, 0), (int(cols[-1]), 1, 1)):
            border = (step < 0 and c0 == 0) or (step > 0 and c0 + win_w == width)
            xe = c0 + _edge_1d(prof, j, step, level_for(prof, j, step), ew if local else 0, border)
            pts.append((xe, float(r0 + int(ri))))
            ext[slot] = min(ext[slot], xe) if slot == 0 else max(ext[slot], xe)
    n_row = len(pts)
    for cj in np.flatnonzero(mask.any(axis=0)):
        if local and masked[:, cj].max() < core:
            continue
        rows = np.flatnonzero(mask[:, cj])
        prof = values[:, cj]
        for i, step, slot in ((int(rows[0]), -1, 2), (int(rows[-1]), 1, 3)):
            border = (step < 0 and r0 == 0) or (step > 0 and r0 + win_h == height)
            ye = r0 + _edge_1d(prof, i, step, level_for(prof, i, step), ew if local else 0, border)
            pts.append((float(c0 + int(cj)), ye))
            ext[slot] = min(ext[slot], ye) if slot == 2 else max(ext[slot], ye)
    return ext[0], ext[1], ext[2], ext[3], np.asarray(pts, dtype=np.float64).reshape(-1, 2), n_row


def _fit_background(
    values: NDArray[np.float64], ring: NDArray[np.bool_], model: str
) -> tuple[NDArray[np.float64], float]:
    """Background level over the window and the robust noise, from the ring pixels (step 2).

    ``"median"``: a constant, the ring's median. ``"plane"``: a plane a0 + a1·row + a2·col fitted by
    least squares to the ring, refitted once without the ring pixels more than 3σ from the first fit
    (clutter or the target's tail); it follows a sky gradient across a large window, which a constant
    would turn into false contrast and an inflated noise estimate. σ = 1.4826 × MAD of the residuals.
    """
    z = values[ring]
    if model == "median":
        b = float(np.median(z))
        return np.full(values.shape, b), _MAD_TO_SIGMA * float(np.median(np.abs(z - b)))
    rr, cc = np.nonzero(ring)
    a = np.column_stack([np.ones(rr.size), rr.astype(np.float64), cc.astype(np.float64)])
    coef = np.linalg.lstsq(a, z, rcond=None)[0]
    resid = z - a @ coef
    sigma = _MAD_TO_SIGMA * float(np.median(np.abs(resid - np.median(resid))))
    keep = np.abs(resid - np.median(resid)) <= 3.0 * sigma if sigma > 0 else np.ones(z.size, dtype=bool)
    if keep.sum() >= 6:
        coef = np.linalg.lstsq(a[keep], z[keep], rcond=None)[0]
        resid = z - a @ coef
    offset = float(np.median(resid))  # least squares → median level (robust to the remaining tail)
    sigma = _MAD_TO_SIGMA * float(np.median(np.abs(resid - offset)))
    gr, gc = np.mgrid[0 : values.shape[0], 0 : values.shape[1]]
    return coef[0] + offset + coef[1] * gr + coef[2] * gc, sigma


#: the largest pixel magnitude the moments of eq. (1) take without overflowing float64 (the weighted
#: second moments multiply a value by squared coordinates: 1e307 gave x = NaN with ok = True)
MAX_IMAGE_VALUE = 1e100
_TOO_LARGE = f"image values beyond ±{MAX_IMAGE_VALUE:g}: the moments of eq. (1) would overflow; scale the image"


def segment(
    image: NDArray[Any], row: int, col: int, *, config: ExtractionConfig | None = None
) -> Segmentation:
    """Segment the intruder around the declared pixel and measure x, y, S_x, S_y (seed 001, eq. (1)).

    Parameters
    ----------
    image : ndarray, shape (H, W)
        Morphology output (or background-subtracted frame) in grey levels; any integer or floating
        dtype, finite values.
    row, col : int
        The declared pixel (e.g. a detector declaration's peak pixel).
    config : ExtractionConfig, optional
        Segmentation parameters; defaults to ``ExtractionConfig()``.

    Returns
    -------
    Segmentation
        ``.params`` holds the :class:`ImageParams`.

    Raises
    ------
    DtypeError, ShapeError, InvalidValueError
        For a non-array or non-numeric image, a non-2-D or empty image, NaN/inf pixels, or a declared
        pixel outside the image.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((21, 21), np.float32)
    >>> img[8:13, 9:12] = 10.0
    >>> p = segment(img, 10, 10).params
    >>> (round(p.x, 3), round(p.y, 3), round(p.sx, 3), round(p.sy, 3))
    (10.0, 10.0, 3.0, 5.0)
    """
    cfg = ExtractionConfig() if config is None else config
    if not isinstance(cfg, ExtractionConfig):
        raise InvalidValueError(f"config must be an ExtractionConfig, got {type(cfg).__name__}")
    img = _as_image(image)
    r_decl, c_decl = _check_pixel(row, col, img.shape)
    height, width = img.shape
    sign = 1.0 if cfg.polarity == "bright" else -1.0

    # 1. seed: brightest pixel near the declared one
    sr = cfg.search_radius
    sr0, sr1 = max(r_decl - sr, 0), min(r_decl + sr + 1, height)
    sc0, sc1 = max(c_decl - sr, 0), min(c_decl + sr + 1, width)
    patch = sign * np.asarray(img[sr0:sr1, sc0:sc1], dtype=np.float64)
    if not np.all(np.isfinite(patch)):
        raise InvalidValueError("image contains NaN or infinite values near the declared pixel")
    if patch.size and float(np.abs(patch).max()) > MAX_IMAGE_VALUE:
        raise InvalidValueError(_TOO_LARGE)
    # ties (a flat-topped target) go to the pixel nearest the declared one, then row-major order
    pr, pc = np.nonzero(patch == patch.max())
    dist = np.maximum(np.abs(pr + sr0 - r_decl), np.abs(pc + sc0 - c_decl))
    k = int(np.argmin(dist))
    seed_r, seed_c = sr0 + int(pr[k]), sc0 + int(pc[k])

    half = cfg.window
    while True:
        # 2. window and robust background from its outer ring
        r0, r1 = max(seed_r - half, 0), min(seed_r + half + 1, height)
        c0, c1 = max(seed_c - half, 0), min(seed_c + half + 1, width)
        values = sign * np.asarray(img[r0:r1, c0:c1], dtype=np.float64)
        if not np.all(np.isfinite(values)):
            raise InvalidValueError("image contains NaN or infinite values in the analysis window")
        if values.size and float(np.abs(values).max()) > MAX_IMAGE_VALUE:
            raise InvalidValueError(_TOO_LARGE)
        ring_mask = np.zeros(values.shape, dtype=bool)
        ring_w = cfg.ring
        ring_mask[:ring_w, :] = True
        ring_mask[-ring_w:, :] = True
        ring_mask[:, :ring_w] = True
        ring_mask[:, -ring_w:] = True
        level, noise = _fit_background(values, ring_mask, cfg.background)
        seed_level = float(level[seed_r - r0, seed_c - c0])
        values = values - level  # background-subtracted: the background is 0 from here on
        background = 0.0
        peak_val = float(values[seed_r - r0, seed_c - c0])
        contrast = peak_val - background
        floor = cfg.min_snr * noise
        if contrast <= 0.0 or contrast < floor:
            # Not resolved — or the ring lies inside a target larger than the window: grow and retry.
            if half >= cfg.max_window or (r0 == 0 and c0 == 0 and r1 == height and c1 == width):
                return _not_ok(seed_r, seed_c, contrast, sign * seed_level, noise, (r0, r1, c0, c1))
            half = min(2 * half, cfg.max_window)
            continue
        # 3. threshold
        t = background + max(cfg.fraction * contrast, floor)
        if t >= peak_val:  # min_snr floor equal to the contrast: keep at least the seed pixel
            t = np.nextafter(peak_val, -math.inf)
        # 4. connected component containing the seed
        binary = (values >= t).astype(np.uint8)
        _, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
        lab = int(labels[seed_r - r0, seed_c - c0])
        x0, y0, w, h, area = (int(v) for v in stats[lab])
        # the component must keep `margin` pixels clear of the background ring (the blurred tail
        # must not reach the ring), except on sides where the window is cut by the image border
        guard = cfg.ring + cfg.margin
        touches = (
            (y0 < guard and r0 > 0)
            or (y0 + h > values.shape[0] - guard and r1 < height)
            or (x0 < guard and c0 > 0)
            or (x0 + w > values.shape[1] - guard and c1 < width)
        )
        if not touches:
            break
        if half >= cfg.max_window:
            return _not_ok(seed_r, seed_c, contrast, sign * seed_level, noise, (r0, r1, c0, c1))
        half = min(2 * half, cfg.max_window)

    mask = labels == lab
    # 5. intensity-weighted centroid over the grown component
    if cfg.grow > 0:
        kernel = np.ones((2 * cfg.grow + 1, 2 * cfg.grow + 1), np.uint8)
        support = cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
    else:
        support = mask
    weights = np.where(support, np.maximum(values - background, 0.0), 0.0)
    wsum = float(weights.sum())
    rr, cc = np.mgrid[r0:r1, c0:c1]
    x = float((weights * cc).sum() / wsum)
    y = float((weights * rr).sum() / wsum)
    # 6. sizes from sub-pixel threshold crossings
    left, right, top, bottom, pts, n_row = _edges(
        values, mask, float(t), background, peak_val, noise, r0, c0, (height, width), cfg
    )
    params = ImageParams(
        x=x,
        y=y,
        sx=float(right - left),
        sy=float(bottom - top),
        row=seed_r,
        col=seed_c,
        area=area,
        peak=contrast,
        ok=True,
    )
    return Segmentation(
        params=params,
        background=sign * seed_level,
        noise=noise,
        threshold=sign * (float(t) + seed_level),
        window=(r0, r1, c0, c1),
        mask=mask,
        edge_points=pts,
        n_row_edges=n_row,
    )


def _not_ok(
    r: int, c: int, contrast: float, background: float, noise: float, window: tuple[int, int, int, int]
) -> Segmentation:
    params = ImageParams(
        x=float(c), y=float(r), sx=math.nan, sy=math.nan, row=r, col=c, area=0, peak=contrast, ok=False
    )
    return Segmentation(
        params=params,
        background=background,
        noise=noise,
        threshold=math.nan,
        window=window,
        mask=np.zeros((0, 0), dtype=bool),
        edge_points=np.zeros((0, 2), dtype=np.float64),
    )


def extract_image_params(
    image: NDArray[Any], row: int, col: int, *, config: ExtractionConfig | None = None
) -> ImageParams:
    """Image parameters (x, y, S_x, S_y) of the intruder around the declared pixel (seed 001, eq. (1)).

    Shorthand for ``segment(image, row, col, config=config).params``; see :func:`segment`.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((15, 15), np.float32)
    >>> img[6:9, 5:10] = 4.0
    >>> p = extract_image_params(img, 7, 7)
    >>> p.ok, p.sx, p.sy
    (True, 5.0, 3.0)
    """
    return segment(image, row, col, config=config).params
