"""Configuration dataclasses of the renderer (all JSON-serialisable, saved next to every render)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

from ..errors import InvalidValueError

__all__ = [
    "CameraConfig",
    "CloudConfig",
    "EncounterConfig",
    "GroundConfig",
    "SceneConfig",
    "SequenceConfig",
]

T = TypeVar("T")


def _check(cond: bool, name: str, msg: str) -> None:
    if not cond:
        raise InvalidValueError(f"{name}: {msg}")


def _finite(name: str, value: float) -> None:
    _check(
        isinstance(value, int | float) and math.isfinite(float(value)),
        name,
        f"must be a finite number, got {value!r}",
    )


def _from_dict(cls: type[T], data: dict[str, Any], where: str) -> T:
    if not isinstance(data, dict):
        raise InvalidValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
    names = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - set(names)
    if unknown:
        raise InvalidValueError(f"{where}: unknown field(s) {', '.join(sorted(map(str, unknown)))}")
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        sub = _NESTED.get((cls.__name__, key))
        if sub is not None and value is not None:
            value = _from_dict(sub, value, f"{where}.{key}")
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[key] = value
    return cls(**kwargs)


class _Serialisable:
    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-serialisable dict (nested configs become nested dicts)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload, no-any-return]

    @classmethod
    def from_dict(cls: type[T], data: dict[str, Any]) -> T:
        """Build the config from :meth:`to_dict` output (unknown keys are an error)."""
        return _from_dict(cls, data, cls.__name__)


@dataclass(frozen=True, kw_only=True)
class CameraConfig(_Serialisable):
    """Pinhole camera with a simple photon-transfer noise model.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    focal_px : float or None
        Focal length in pixels. If None it follows from ``hfov_deg`` (``f = (W/2) / tan(hfov/2)``).
    hfov_deg : float
        Horizontal field of view, used only when ``focal_px`` is None.
    fps : float
        Frame rate (frames per second).
    exposure_electrons : float
        Photo-electrons collected for a scene radiance of 1.0 (the exposure: longer exposure → more
        electrons → relatively less shot noise). Radiance 1.0 maps to ``white_level`` grey levels.
    read_noise_electrons : float
        Standard deviation of the read noise (electrons).
    bit_depth : int
        8 or 16 (output dtype uint8 or uint16); ``white_level`` is ``2**bit_depth - 1``.
    psf_sigma_px : float
        Standard deviation of the Gaussian approximation of the optics' point-spread function (pixels).
    jitter_px : float
        Stationary standard deviation of the residual (post-stabilisation) camera jitter, per axis (pixels).
    jitter_corr : float
        Frame-to-frame correlation of the jitter (first-order autoregressive process, 0 ≤ ρ < 1).
    """

    width: int = 640
    height: int = 480
    focal_px: float | None = None
    hfov_deg: float = 40.0
    fps: float = 10.0
    exposure_electrons: float = 20000.0
    read_noise_electrons: float = 20.0
    bit_depth: int = 8
    psf_sigma_px: float = 0.7
    jitter_px: float = 0.3
    jitter_corr: float = 0.9

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            _check(
                isinstance(v, int) and not isinstance(v, bool) and 8 <= v <= 16384,
                f"camera.{name}",
                f"must be an integer in [8, 16384], got {v!r}",
            )
        if self.focal_px is not None:
            _finite("camera.focal_px", self.focal_px)
            _check(self.focal_px > 0, "camera.focal_px", f"must be > 0, got {self.focal_px!r}")
        _finite("camera.hfov_deg", self.hfov_deg)
        _check(0 < self.hfov_deg < 170, "camera.hfov_deg", f"must be in (0, 170), got {self.hfov_deg!r}")
        for name in ("fps", "exposure_electrons"):
            _finite(f"camera.{name}", getattr(self, name))
            _check(getattr(self, name) > 0, f"camera.{name}", f"must be > 0, got {getattr(self, name)!r}")
        for name in ("read_noise_electrons", "psf_sigma_px", "jitter_px"):
            _finite(f"camera.{name}", getattr(self, name))
            _check(getattr(self, name) >= 0, f"camera.{name}", f"must be >= 0, got {getattr(self, name)!r}")
        _finite("camera.jitter_corr", self.jitter_corr)
        _check(
            0 <= self.jitter_corr < 1, "camera.jitter_corr", f"must be in [0, 1), got {self.jitter_corr!r}"
        )
        _check(self.bit_depth in (8, 16), "camera.bit_depth", f"must be 8 or 16, got {self.bit_depth!r}")

    @property
    def f_px(self) -> float:
        """Focal length in pixels."""
        if self.focal_px is not None:
            return float(self.focal_px)
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy): the optical axis in pixel coordinates (column, row) — the image centre."""
        return ((self.width - 1) / 2.0, (self.height - 1) / 2.0)

    @property
    def white_level(self) -> int:
        return 2**self.bit_depth - 1


@dataclass(frozen=True, kw_only=True)
class CloudConfig(_Serialisable):
    """Procedural cloud field (fractal noise thresholded to a coverage).

    Parameters
    ----------
    coverage : float
        Fraction of the sky covered by cloud, in [0, 1].
    scale_px : float
        Size of the largest cloud structures (pixels).
    edge_texture : float
        Strength of the fine noise added before thresholding (ragged, textured edges), ≥ 0.
    softness : float
        Width of the cloud edge transition in noise units (> 0).
    min_feature_px : float
        Size of the finest noise octave of the cloud field and its texture (pixels, ≥ 1).
    brightness : float
        Radiance of a thick cloud (sky radiances are about 0.5–0.7).
    shading : float
        Amplitude of the internal texture (dark and bright mottling inside clouds).
    blob_density : float
        Small dark blob-like cloud features per 10⁴ cloudy pixels (the clutter the paper's kernel rejects).
    blob_sigma_px : tuple of float
        Range (min, max) of the blob Gaussian standard deviations (pixels).
    blob_contrast : tuple of float
        Range (min, max) of the blob radiance drop (radiance units; drawn log-uniformly: many faint
        features, a few strong ones).
    drift_px_per_frame : tuple of float
        Apparent drift of the cloud field (columns, rows) per frame.
    """

    coverage: float = 0.35
    scale_px: float = 160.0
    edge_texture: float = 0.35
    softness: float = 0.35
    min_feature_px: float = 6.0
    brightness: float = 0.85
    shading: float = 0.05
    blob_density: float = 3.0
    blob_sigma_px: tuple[float, float] = (1.0, 2.5)
    blob_contrast: tuple[float, float] = (0.004, 0.04)
    drift_px_per_frame: tuple[float, float] = (0.05, 0.0)

    def __post_init__(self) -> None:
        for name in (
            "coverage",
            "scale_px",
            "edge_texture",
            "softness",
            "brightness",
            "shading",
            "blob_density",
        ):
            _finite(f"clouds.{name}", getattr(self, name))
        _check(0 <= self.coverage <= 1, "clouds.coverage", f"must be in [0, 1], got {self.coverage!r}")
        _check(self.scale_px >= 2, "clouds.scale_px", f"must be >= 2, got {self.scale_px!r}")
        _check(self.softness > 0, "clouds.softness", f"must be > 0, got {self.softness!r}")
        _finite("clouds.min_feature_px", self.min_feature_px)
        _check(
            self.min_feature_px >= 1, "clouds.min_feature_px", f"must be >= 1, got {self.min_feature_px!r}"
        )
        for name in ("edge_texture", "shading", "blob_density"):
            _check(getattr(self, name) >= 0, f"clouds.{name}", f"must be >= 0, got {getattr(self, name)!r}")
        for name in ("blob_sigma_px", "blob_contrast", "drift_px_per_frame"):
            v = getattr(self, name)
            _check(len(v) == 2, f"clouds.{name}", f"must have two values, got {v!r}")
            for x in v:
                _finite(f"clouds.{name}", x)
        _check(
            0 < self.blob_sigma_px[0] <= self.blob_sigma_px[1],
            "clouds.blob_sigma_px",
            "must be 0 < min <= max",
        )
        _check(
            0 <= self.blob_contrast[0] <= self.blob_contrast[1],
            "clouds.blob_contrast",
            "must be 0 <= min <= max",
        )


@dataclass(frozen=True, kw_only=True)
class GroundConfig(_Serialisable):
    """Optional ground below the horizon.

    Parameters
    ----------
    horizon_row : float
        Image row of the horizon at zero jitter (may be outside the image).
    radiance : float
        Mean ground radiance.
    texture : float
        Standard deviation of the ground texture (radiance).
    tree_height_px : float
        Largest height of the tree line / buildings sticking up above the horizon (pixels).
    """

    horizon_row: float = 360.0
    radiance: float = 0.35
    texture: float = 0.06
    tree_height_px: float = 8.0

    def __post_init__(self) -> None:
        for name in ("horizon_row", "radiance", "texture", "tree_height_px"):
            _finite(f"ground.{name}", getattr(self, name))
        _check(self.texture >= 0, "ground.texture", "must be >= 0")
        _check(self.tree_height_px >= 0, "ground.tree_height_px", "must be >= 0")


@dataclass(frozen=True, kw_only=True)
class SceneConfig(_Serialisable):
    """Everything the renderer needs that does not change from frame to frame.

    Parameters
    ----------
    camera, clouds : CameraConfig, CloudConfig
    ground : GroundConfig or None
        None: sky only (above-horizon imaging, as in seed 000).
    sky_zenith, sky_horizon : float
        Sky radiance at the top and at the horizon (vertical brightness gradient, linear in elevation).
    sky_lateral_gradient : float
        Radiance change from the left to the right edge (sun side).
    visibility_m : float
        Meteorological visibility V for the Koschmieder law (extinction σ = 3.912 / V).
    intruder : str
        Name of the intruder's vertex set (``'cessna172'`` or ``'scaneagle'``).
    intruder_radiance : float
        Intrinsic radiance L₀ of the intruder (darker than the sky for the bottom-hat detector).
    max_shift_px : float
        Largest background shift (jitter + drift + own attitude) the canvas is sized for.
    seed : int
        Seed of every random draw (clouds, blobs, jitter, noise).
    """

    camera: CameraConfig = field(default_factory=CameraConfig)
    clouds: CloudConfig = field(default_factory=CloudConfig)
    ground: GroundConfig | None = None
    sky_zenith: float = 0.55
    sky_horizon: float = 0.72
    sky_lateral_gradient: float = 0.03
    visibility_m: float = 15000.0
    intruder: str = "cessna172"
    intruder_radiance: float = 0.25
    max_shift_px: float = 48.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "sky_zenith",
            "sky_horizon",
            "sky_lateral_gradient",
            "visibility_m",
            "intruder_radiance",
            "max_shift_px",
        ):
            _finite(name, getattr(self, name))
        _check(self.visibility_m > 0, "visibility_m", f"must be > 0, got {self.visibility_m!r}")
        _check(self.max_shift_px >= 0, "max_shift_px", "must be >= 0")
        _check(
            isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0,
            "seed",
            f"must be a non-negative integer, got {self.seed!r}",
        )
        from .aircraft import AIRCRAFT

        _check(
            self.intruder in AIRCRAFT,
            "intruder",
            f"unknown aircraft {self.intruder!r} (expected one of {', '.join(AIRCRAFT)})",
        )


@dataclass(frozen=True, kw_only=True)
class EncounterConfig(_Serialisable):
    """A straight-line encounter between the camera aircraft and the intruder.

    World frame: north-east-down, camera aircraft at the origin at the closest point of approach (CPA),
    flying north; the camera looks along its velocity (boresight north, level, pitched by ``camera_pitch_deg``).

    Parameters
    ----------
    own_speed_mps, intruder_speed_mps : float
        Cruise speeds (ScanEagle ≈ 25 m/s, Cessna 172 ≈ 60 m/s: closing ≈ 85 m/s head-on).
    heading_offset_deg : float
        Intruder heading relative to exactly head-on (0 = reciprocal course).
    miss_lateral_m, miss_vertical_m : float
        Offset of the intruder from the camera aircraft at CPA (east, up), metres.
    onset_frame : int
        First frame with the intruder in the scene (earlier frames are clutter only, like Case 10 where the
        aircraft is visually present only from frame 680).
    onset_range_m : float
        Range of the intruder at ``onset_frame``.
    camera_pitch_deg : float
        Camera elevation above the horizontal (positive = up).
    """

    own_speed_mps: float = 25.0
    intruder_speed_mps: float = 60.0
    heading_offset_deg: float = 0.0
    miss_lateral_m: float = 30.0
    miss_vertical_m: float = 15.0
    onset_frame: int = 120
    onset_range_m: float = 3400.0
    camera_pitch_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "own_speed_mps",
            "intruder_speed_mps",
            "heading_offset_deg",
            "miss_lateral_m",
            "miss_vertical_m",
            "onset_range_m",
            "camera_pitch_deg",
        ):
            _finite(name, getattr(self, name))
        _check(self.own_speed_mps >= 0 and self.intruder_speed_mps >= 0, "speeds", "must be >= 0")
        _check(self.onset_range_m > 0, "onset_range_m", "must be > 0")
        _check(
            isinstance(self.onset_frame, int) and self.onset_frame >= 0,
            "onset_frame",
            f"must be a non-negative integer, got {self.onset_frame!r}",
        )
        _check(abs(self.heading_offset_deg) < 90, "heading_offset_deg", "must be within ±90° of head-on")


@dataclass(frozen=True, kw_only=True)
class SequenceConfig(_Serialisable):
    """A whole rendered sequence: the scene, an optional encounter (None = clutter only) and its length.

    Parameters
    ----------
    scene : SceneConfig
    encounter : EncounterConfig or None
    n_frames : int
        Number of frames.
    fmt : str
        ``'png'`` (``frames/000000.png`` …) or ``'mkv'`` (lossless FFV1 ``video.mkv``).
    polarity : str
        Written to ``meta.json`` (``'dark'`` for the dark intruder against the sky).
    """

    scene: SceneConfig = field(default_factory=SceneConfig)
    encounter: EncounterConfig | None = field(default_factory=EncounterConfig)
    n_frames: int = 300
    fmt: str = "png"
    polarity: str = "dark"

    def __post_init__(self) -> None:
        _check(
            isinstance(self.n_frames, int) and self.n_frames >= 1,
            "n_frames",
            f"must be a positive integer, got {self.n_frames!r}",
        )
        # the cloud drift alone must stay on the canvas for the whole sequence (the renderer refused it
        # only at the frame that crossed, after rendering every frame before it)
        if isinstance(self.scene, SceneConfig):
            drift = max(abs(float(v)) for v in self.scene.clouds.drift_px_per_frame)
            travel = drift * (self.n_frames - 1)
            _check(
                travel <= self.scene.max_shift_px,
                "n_frames",
                f"{self.n_frames} frames of a cloud drift of {drift:g} px a frame move the background "
                f"{travel:.3g} px, beyond scene.max_shift_px = {self.scene.max_shift_px:g}: render fewer "
                "frames or raise max_shift_px",
            )
        _check(self.fmt in ("png", "mkv"), "fmt", f"must be 'png' or 'mkv', got {self.fmt!r}")
        if self.fmt == "mkv" and isinstance(self.scene, SceneConfig):
            w, h = self.scene.camera.width, self.scene.camera.height
            _check(
                w % 2 == 0 and h % 2 == 0,
                "fmt",
                f"'mkv' (FFV1 through OpenCV) keeps even frame sizes only, the camera is {w}x{h}: "
                "use 'png' or an even size",
            )
        _check(
            self.polarity in ("dark", "bright", "both"),
            "polarity",
            f"must be 'dark', 'bright' or 'both', got {self.polarity!r}",
        )


_NESTED: dict[tuple[str, str], type] = {
    ("SceneConfig", "camera"): CameraConfig,
    ("SceneConfig", "clouds"): CloudConfig,
    ("SceneConfig", "ground"): GroundConfig,
    ("SequenceConfig", "scene"): SceneConfig,
    ("SequenceConfig", "encounter"): EncounterConfig,
}
