"""Frame-by-frame image-parameter measurement after a declaration: the imageparams stage of the loop.

The detector (seed 000) declares a pixel; the decision logic (seed 001) needs a measurement
(t, x, y, S_x, S_y) at every camera frame from then on. :class:`ImageParamsTracker` turns the
detector's per-frame output into that stream:

* on a frame with a declaration it segments around the declared pixel;
* on a frame without one (the statistic dipped below threshold, or the detector is only run until
  the first declaration) it segments around the previous measurement's centroid, searching
  ``track_radius`` pixels for the new seed — the intruder moves little between frames at 14 fps;
* each measurement is converted to camera-centred coordinates and ego-motion compensated with the
  frame's attitude rotation (:func:`compensate_ego_motion`);
* once the target grows to ``raw_switch_px`` (close to the structuring element's size, beyond which
  the morphology output hollows it out), the raw frame is segmented instead (``raw_polarity``);
* after ``max_misses`` consecutive frames without a resolved target the track is dropped and the
  tracker waits for the next declaration.

A frame without a measurement returns ``None``: the rate estimator treats it as a gap.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._numbers import real_number
from ..errors import InvalidValueError
from .egomotion import Camera, compensate_ego_motion
from .extract import ExtractionConfig, ImageParams, segment

__all__ = ["ImageParamsTracker", "Measurement"]


@dataclass(frozen=True)
class Measurement:
    """One frame's image parameters.

    Attributes
    ----------
    t : float
        Time of the frame (s).
    frame : int
        Index of the frame in the stream (counted by the tracker from 0).
    measured : ImageParams
        As segmented, in pixel coordinates (``frame="pixel"``).
    compensated : ImageParams
        Camera-centred and ego-motion compensated (``frame="reference"``): what the rate estimator and
        decision logic take (x, y, S_x, S_y).
    seeded_by : str
        ``"declaration"`` or ``"track"``: where the segmentation was seeded.
    source : str
        ``"morphology"`` or ``"raw"``: which image was segmented.
    """

    t: float
    frame: int
    measured: ImageParams
    compensated: ImageParams
    seeded_by: str
    source: str = "morphology"

    def as_row(self) -> dict[str, Any]:
        """Flat dict ``t, frame, x, y, sx, sy`` (compensated) plus the pixel-frame fields, for CSV/Parquet."""
        c, m = self.compensated, self.measured
        return {
            "t": self.t,
            "frame": self.frame,
            "x": c.x,
            "y": c.y,
            "sx": c.sx,
            "sy": c.sy,
            "px": m.x,
            "py": m.y,
            "psx": m.sx,
            "psy": m.sy,
            "row": m.row,
            "col": m.col,
            "area": m.area,
            "peak": m.peak,
            "seeded_by": self.seeded_by,
            "source": self.source,
        }


class ImageParamsTracker:
    """Stateful per-frame measurement of (x, y, S_x, S_y) from the morphology output (module docstring).

    Parameters
    ----------
    camera : Camera
        Intrinsics of the camera.
    config : ExtractionConfig, optional
        Segmentation parameters.
    compensate_size : bool
        Also ego-motion compensate S_x, S_y (by rotating the segmented outline); the paper does not.
    track_radius : int
        Search radius (pixels) for the seed around the previous centroid on frames without a
        declaration, ≥ 0.
    max_misses : int
        Consecutive unresolved frames after which the track is dropped, ≥ 1.
    prefer : str
        On a frame with a declaration while a track is active: ``"declaration"`` (default) seeds from
        the declared pixel, ``"track"`` from the previous centroid (the HMM's peak pixel can lag the
        target).
    raw_switch_px : float, optional
        Size (max of S_x, S_y, pixels) from which the raw frame passed to :meth:`update` is segmented
        instead of the morphology output — set it a little below the structuring element's size.
        None: always the morphology output.
    raw_polarity : str
        Polarity of the target in the raw frame: ``"dark"`` (visible camera, aircraft against the sky)
        or ``"bright"`` (thermal).

    Examples
    --------
    >>> import numpy as np
    >>> cam = Camera.for_image(64, 48, focal_px=600.0)
    >>> trk = ImageParamsTracker(cam)
    >>> img = np.zeros((48, 64), np.float32); img[20:23, 30:34] = 9.0
    >>> m = trk.update(img, t=0.0, declared=(21, 31))
    >>> round(m.measured.x, 2), m.measured.sx, m.seeded_by
    (31.5, 4.0, 'declaration')
    >>> trk.update(img, t=0.07).seeded_by
    'track'
    """

    def __init__(
        self,
        camera: Camera,
        *,
        config: ExtractionConfig | None = None,
        compensate_size: bool = False,
        track_radius: int = 3,
        max_misses: int = 5,
        prefer: str = "declaration",
        raw_switch_px: float | None = None,
        raw_polarity: str = "dark",
    ) -> None:
        if not isinstance(camera, Camera):
            raise InvalidValueError(f"camera must be a Camera, got {type(camera).__name__}")
        cfg = ExtractionConfig() if config is None else config
        if not isinstance(cfg, ExtractionConfig):
            raise InvalidValueError(f"config must be an ExtractionConfig, got {type(cfg).__name__}")
        for name, v, lo in (("track_radius", track_radius, 0), ("max_misses", max_misses, 1)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise InvalidValueError(f"{name} must be an integer >= {lo}, got {v!r}")
        if prefer not in ("declaration", "track"):
            raise InvalidValueError(f"unknown prefer {prefer!r} (expected 'declaration' or 'track')")
        if raw_switch_px is not None and (
            (sw := real_number(raw_switch_px)) is None or not math.isfinite(sw) or sw <= 0
        ):
            raise InvalidValueError(f"raw_switch_px must be a positive number or None, got {raw_switch_px!r}")
        if raw_polarity not in ("dark", "bright"):
            raise InvalidValueError(f"unknown raw_polarity {raw_polarity!r} (expected 'dark' or 'bright')")
        self.camera = camera
        self.config = cfg
        self.compensate_size = bool(compensate_size)
        self.track_radius = int(track_radius)
        self.max_misses = int(max_misses)
        self.prefer = prefer
        self.raw_switch_px = None if raw_switch_px is None else float(raw_switch_px)
        self.raw_polarity = raw_polarity
        self._track_cfg = dataclasses.replace(cfg, search_radius=self.track_radius)
        self.reset()

    def to_dict(self) -> dict[str, Any]:
        """The tracker's configuration (camera, extraction and tracking parameters) as a JSON-ready dict,
        to save next to results."""
        return {
            "camera": dataclasses.asdict(self.camera),
            "extraction": dataclasses.asdict(self.config),
            "compensate_size": self.compensate_size,
            "track_radius": self.track_radius,
            "max_misses": self.max_misses,
            "prefer": self.prefer,
            "raw_switch_px": self.raw_switch_px,
            "raw_polarity": self.raw_polarity,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ImageParamsTracker:
        """Rebuild a tracker from :meth:`to_dict`'s output (unknown keys are an error)."""
        known = {
            "camera",
            "extraction",
            "compensate_size",
            "track_radius",
            "max_misses",
            "prefer",
            "raw_switch_px",
            "raw_polarity",
        }
        if not isinstance(data, dict) or not {"camera", "extraction"} <= set(data) or set(data) - known:
            raise InvalidValueError(f"tracker configuration must have keys {sorted(known)}, got {data!r}")
        for key, sub in (("camera", Camera), ("extraction", ExtractionConfig)):
            fs = dataclasses.fields(sub)
            names = {f.name for f in fs}
            required = {f.name for f in fs if f.default is dataclasses.MISSING}
            value = data[key]
            # a non-mapping, unknown or missing keys were a TypeError from sub(**value)
            if not isinstance(value, dict) or set(value) - names or required - set(value):
                raise InvalidValueError(
                    f"tracker configuration: {key} must be a mapping of {sorted(names)}, got {value!r}"
                )
        rest = {k: v for k, v in data.items() if k not in ("camera", "extraction")}
        return cls(Camera(**data["camera"]), config=ExtractionConfig(**data["extraction"]), **rest)

    def reset(self) -> None:
        """Forget the track (e.g. at the start of a new encounter)."""
        self._last: tuple[int, int] | None = None
        self._misses = 0
        self._frame = -1
        self._last_t = -math.inf

    @property
    def active(self) -> bool:
        """Whether a track is held (a previous measurement to seed from)."""
        return self._last is not None

    def update(
        self,
        image: NDArray[Any],
        *,
        t: float,
        rotation: ArrayLike | None = None,
        declared: tuple[int, int] | None = None,
        raw: NDArray[Any] | None = None,
    ) -> Measurement | None:
        """Measure the intruder in this frame.

        Parameters
        ----------
        image : array (H, W)
            This frame's morphology output (the detector's ``morphology_output()``), or another image
            in which the target is a positive (``polarity="bright"``) or negative blob.
        t : float
            Frame time (s), strictly increasing.
        rotation : array (3, 3), optional
            ``R_Cref,C`` of this frame (:func:`camera_to_reference_rotation`); ``None``: no ego motion
            (fixed camera, as in seed 001 Section VII).
        declared : (row, col), optional
            This frame's declared pixel, if the detector declared.
        raw : array (H, W), optional
            The raw camera frame; segmented instead of ``image`` (with ``raw_polarity``) once the
            target's size reaches ``raw_switch_px`` (the morphology output hollows out targets larger
            than its structuring element).

        Returns
        -------
        Measurement or None
            None when there is nothing to seed from or the target is not resolved (a gap).
        """
        if (tt := real_number(t)) is None or not math.isfinite(tt):
            raise InvalidValueError(f"t must be a finite number, got {t!r}")
        if float(t) <= self._last_t:
            raise InvalidValueError(f"t must increase from frame to frame: {t} after {self._last_t}")
        if declared is not None and (not isinstance(declared, tuple | list) or len(declared) != 2):
            raise InvalidValueError(f"declared must be a (row, col) pair, got {declared!r}")
        prev = (self._last_t, self._frame)
        self._last_t = float(t)
        self._frame += 1
        try:
            return self._measure(image, t=float(t), rotation=rotation, declared=declared, raw=raw)
        except BaseException:
            # a frame that fails (a bad image, a seed outside it) is not a frame seen: its time stamp
            # stays free for a retry (it used to be used up: "t must increase … 0.0 after 0.0")
            self._last_t, self._frame = prev
            raise

    def _measure(
        self,
        image: NDArray[Any],
        *,
        t: float,
        rotation: ArrayLike | None,
        declared: tuple[int, int] | None,
        raw: NDArray[Any] | None,
    ) -> Measurement | None:
        """The body of :meth:`update` once ``t`` is accepted (no state changes before it returns)."""
        rot = np.eye(3) if rotation is None else rotation
        if declared is not None and (self._last is None or self.prefer == "declaration"):
            seed, cfg, how = (declared[0], declared[1]), self.config, "declaration"
        elif self._last is not None:
            seed, cfg, how = self._last, self._track_cfg, "track"
        else:
            return None
        seg = segment(image, seed[0], seed[1], config=cfg)
        source = "morphology"
        if raw is not None and self.raw_switch_px is not None:
            # (also when the morphology output does not resolve the target at all: a target much
            # larger than the element leaves nothing inside it)
            big = seg.params.ok and max(seg.params.sx, seg.params.sy) >= self.raw_switch_px
            if big or not seg.params.ok:
                # the target outgrows the structuring element: segment the raw frame instead
                raw_cfg = dataclasses.replace(cfg, polarity=self.raw_polarity)
                seg = segment(raw, seed[0], seed[1], config=raw_cfg)
                source = "raw"
        p = seg.params
        if not p.ok:
            if self._last is not None:
                self._misses += 1
                if self._misses >= self.max_misses:
                    self._last = None
                    self._misses = 0
            return None
        comp = compensate_ego_motion(
            p,
            self.camera,
            rot,
            compensate_size=self.compensate_size,
            edge_points=(seg.row_edge_points, seg.col_edge_points) if self.compensate_size else None,
        )
        h, w = np.shape(image)
        self._last = (min(max(int(round(p.y)), 0), h - 1), min(max(int(round(p.x)), 0), w - 1))
        self._misses = 0
        return Measurement(
            t=float(t), frame=self._frame, measured=p, compensated=comp, seeded_by=how, source=source
        )
