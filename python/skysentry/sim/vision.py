"""Vision in the loop (issue 6): camera frames → detector → image parameters → decision → avoidance.

Seed 000 (James, Ford & Molloy) stops at a declared pixel; seed 001 (Bauer et al.) starts from perfect
image parameters. :func:`run_vision_encounter` closes the loop inside the simulator's step-wise
:class:`~skysentry.sim.Simulation`: at every camera sample (Δt, seed 001 Section IV: 0.07 s)

1. the simulator gives the own position and attitude (φ, θ, ψ) and the intruder position (NED);
2. the intruder is put into the *actual* camera frame (earth → body → camera, the simulator's
   convention X_C = y_b, Y_C = z_b, Z_C = x_b) with its own attitude (nose along its velocity, wings
   level) and rendered by :class:`skysentry.scenes.Renderer` (sky, clouds, Koschmieder haze, optics
   blur, jitter, shot and read noise); the sky background is moved by the own attitude (the image
   position of the reference boresight, clouds at infinity);
3. the detector (:class:`skysentry.detect.Detector`, seed 000 eq. (1)–(2), (8)–(9)) runs on the frame;
4. after a declaration of the chosen rule, :class:`skysentry.imageparams.ImageParamsTracker` segments
   the morphology output (the raw frame once the target outgrows the structuring element) around the
   declared pixel — then around its own track — and ego-motion compensates the centroid with the known
   attitude (seed 001, Section IV), giving (x, y, S_x, S_y) in the reference camera;
5. the measurement (or ``None``: a gap) is fed to the simulator, whose rate estimator and decision logic
   (seed 001, Section V, ``skysentry.decide``) decide C / NC and whose Section V avoidance flies the turn.

``perception="ideal"`` (:func:`run_encounter`) keeps the simulator's own geometric projection of its
vertex set (the paper's setting); ``"vision"`` runs the chain above. The rest of the loop is the same
code, so the difference in outcome is the cost of perception.

**Focal length and thresholds.** The decision thresholds depend on the focal length in pixels: S_LIM0 =
f R_V0 / t_Cdec² and min √(k f R_V0) (seed 001, Section V, steps 2–3). :func:`vision_encounter_config`
derives both for the camera's ``focal_px`` with :func:`skysentry.decide.derive_thresholds` and writes
them into the encounter's decision parameters (unless the caller set them), so another focal length
does not silently reuse the paper's f = 600 px values. The default camera is 640 × 480 px with
f = 600 px (56° × 44° field of view), the focal length for which the paper's printed thresholds hold.

**Intruder model.** The renderer draws a vertex set of real parts (``cessna172`` by default) scaled so
its characteristic size (b + L)/2 (seed 001, Section III) equals the encounter's R; the simulator's
ideal measurement uses its own 12-vertex outline of the same size.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..detect import Detector, DetectorConfig
from ..errors import InvalidValueError
from ..imageparams import (
    CAMERA_TO_BODY,
    Camera,
    ExtractionConfig,
    ImageParamsTracker,
    Measurement,
    camera_to_reference_rotation,
    euler_to_rotation,
)
from ..scenes import AircraftModel, CloudConfig, Renderer, SceneConfig, get_aircraft
from ..scenes import CameraConfig as SceneCamera
from .core import EncounterConfig, EncounterResult, Simulation, simulate_encounter

__all__ = [
    "PERCEPTIONS",
    "FrameInfo",
    "VisionConfig",
    "VisionRun",
    "decision_thresholds",
    "declaration_on_target",
    "default_scene",
    "ned_to_camera",
    "render_radiance",
    "render_sample",
    "FRAME_COLUMNS",
    "image_params_tracker",
    "run_encounter",
    "run_vision_encounter",
    "scaled_aircraft",
    "vision_encounter_config",
]

#: Perception modes of the loop.
PERCEPTIONS = ("ideal", "vision")
#: Rules whose declarations can seed the image-parameter tracker.
SEED_RULES = ("greedy1", "greedy2", "isd", "isd_log10", "baseline")


def default_scene() -> SceneConfig:
    """The default sky of the loop: the renderer's defaults with light clouds and no residual jitter.

    Light cloud cover (15 %) with the renderer's small dark blob features; no residual jitter (0 px):
    the attitude is known exactly in seed 001's SIL, so any remaining camera shake is an extra error
    source, available as ``scene.camera.jitter_px``.
    """
    return SceneConfig(
        camera=SceneCamera(jitter_px=0.0),
        clouds=CloudConfig(coverage=0.0),
    )


def _default_detector() -> DetectorConfig:
    return DetectorConfig(
        # the closed loop renders a clear sky from a still camera model and was measured with seed
        # 000's measurement model (docs/closed-loop.md §5): the paper profile
        profile="paper",
        polarity="dark",
        se="rect:7",
        patch="full",
        # equal weights over the 3×3 patch: the target drifts across the image as the own aircraft
        # turns and the intruder closes; the closed loop was measured this way (docs/closed-loop.md §5)
        p_stay=None,
        thresholds={"greedy1": 0.05, "greedy2": 0.05, "isd_log10": 3.0},
    )


@dataclass(frozen=True, kw_only=True)
class VisionConfig:
    """Everything the vision chain needs besides the encounter (JSON-serialisable, saved with results).

    Parameters
    ----------
    width, height : int
        Frame size [px].
    focal_px : float
        Focal length [px]; also the simulator camera's (and so the decision thresholds', see the
        module docstring).
    scene : SceneConfig
        Sky, clouds, visibility, noise of the renderer; its camera's size, focal length and frame rate
        are replaced by ``width``, ``height``, ``focal_px`` and the encounter's Δt.
    detector : DetectorConfig
        Detection front end (default: bottom-hat 7 × 7 for a dark aircraft against the sky, the full
        3 × 3 transition patch — the paper's Fig. 3 patch has no downward move and loses intruders whose
        image drifts down — thresholds greedy1 0.05, greedy2 0.05, isd_log10 3.0; docs/closed-loop.md §5).
    rule : str
        The rule whose declarations seed the image-parameter tracker (default ``"greedy1"``: Greedy 2's
        kernel rejects targets spanning two or more pixels, which a Cessna-sized intruder does from the
        range at which it emerges from the noise).
    extraction : ExtractionConfig
        Segmentation of the morphology output (``polarity="bright"``: the bottom-hat of a dark target is
        a positive blob).
    track_radius, max_misses : int
        Tracker: seed search radius on frames without a declaration; unresolved frames before the
        track is dropped.
    raw_switch_px : float or None
        Target size from which the raw frame is segmented instead of the morphology output; None:
        one pixel less than the structuring element's larger side.
    compensate_size : bool
        Also ego-motion compensate S_x, S_y (the fix seed 001 proposes; the paper does not).
    intruder_model : str
        Renderer vertex set (``"cessna172"`` or ``"scaneagle"``), scaled to the encounter's R.
    max_shift_px : float or None
        Largest background shift the renderer's canvas holds (own attitude change); None: 0.6 f. A
        larger shift is clamped (the background then stops following the attitude).
    derive_thresholds : bool
        Derive S_LIM0 and min √(k f R_V0) for ``focal_px`` (:func:`decision_thresholds`).
    margin_px : float
        A declaration counts as on target within the truth box grown by this many pixels.
    horizon : int
        Fit horizon N of the rate estimator (seed 001, Section V: 20) used unless the encounter's
        ``decision`` sets it: 60, because the rate of a quadratic fit over N samples has a noise of
        g(N)·σ_S (g(20) = 2.1/s, g(60) = 0.42/s at Δt = 0.07 s) and measured sizes are noisy
        (σ_S ≈ 0.2–1 px), while S_LIM0 is 0.51 px/s.
    size_median : int
        Running median over this many frames applied to S_x and S_y before they are fed to the
        decision (1: none): removes single-frame segmentation flicker (a thin wing dropping out).
    """

    width: int = 640
    height: int = 480
    focal_px: float = 600.0
    scene: SceneConfig = field(default_factory=default_scene)
    detector: DetectorConfig = field(default_factory=_default_detector)
    rule: str = "greedy1"
    extraction: ExtractionConfig = field(default_factory=ExtractionConfig)
    track_radius: int = 3
    max_misses: int = 5
    raw_switch_px: float | None = None
    compensate_size: bool = False
    intruder_model: str = "cessna172"
    max_shift_px: float | None = None
    derive_thresholds: bool = True
    margin_px: float = 3.0
    horizon: int = 60
    size_median: int = 5

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= 8192:
                raise InvalidValueError(f"{name}: must be an integer in [16, 8192], got {v!r}")
        _positive("focal_px", self.focal_px)
        if not isinstance(self.scene, SceneConfig):
            raise InvalidValueError(f"scene: expected a SceneConfig, got {type(self.scene).__name__}")
        if not isinstance(self.detector, DetectorConfig):
            raise InvalidValueError(
                f"detector: expected a DetectorConfig, got {type(self.detector).__name__}"
            )
        if not isinstance(self.extraction, ExtractionConfig):
            raise InvalidValueError(
                f"extraction: expected an ExtractionConfig, got {type(self.extraction).__name__}"
            )
        if self.rule not in SEED_RULES:
            opts = ", ".join(f"'{r}'" for r in SEED_RULES)
            raise InvalidValueError(f"rule: unknown value {self.rule!r} (expected {opts})")
        if self.rule not in self.detector.thresholds:
            raise InvalidValueError(
                f"rule: the detector has no threshold for {self.rule!r}, so it never declares"
            )
        for name in ("track_radius", "max_misses"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "track_radius" else 1):
                raise InvalidValueError(f"{name}: must be a non-negative integer, got {v!r}")
        if self.raw_switch_px is not None:
            _positive("raw_switch_px", self.raw_switch_px)
        if self.max_shift_px is not None:
            _positive("max_shift_px", self.max_shift_px)
        try:
            get_aircraft(self.intruder_model)
        except InvalidValueError as exc:
            raise InvalidValueError(f"intruder_model: {exc}") from None
        _positive("margin_px", self.margin_px, allow_zero=True)
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 3:
            raise InvalidValueError(f"horizon: must be an integer >= 3, got {self.horizon!r}")
        if (
            isinstance(self.size_median, bool)
            or not isinstance(self.size_median, int)
            or self.size_median < 1
        ):
            raise InvalidValueError(f"size_median: must be a positive integer, got {self.size_median!r}")

    # -- derived --------------------------------------------------------------------------------------
    @property
    def camera(self) -> Camera:
        """Intrinsics for the image-parameter stage (principal point at the image centre)."""
        return Camera.for_image(self.width, self.height, focal_px=float(self.focal_px))

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Full horizontal and vertical field of view [deg]."""
        f = float(self.focal_px)
        return (
            math.degrees(2 * math.atan(self.width / 2 / f)),
            math.degrees(2 * math.atan(self.height / 2 / f)),
        )

    def switch_px(self) -> float:
        """The size at which the tracker switches to the raw frame."""
        if self.raw_switch_px is not None:
            return float(self.raw_switch_px)
        se = self.detector.se
        if se.startswith("rect:"):
            side = max(int(x) for x in se[5:].split("x"))
        else:
            side = 2 * int(se[5:]) + 1
        return float(max(side - 1, 2))

    def scene_for(self, dt: float, *, seed: int | None = None) -> SceneConfig:
        """The renderer scene with this camera geometry, frame rate 1/``dt`` and canvas margin."""
        cam = dataclasses.replace(
            self.scene.camera,
            width=self.width,
            height=self.height,
            focal_px=float(self.focal_px),
            fps=1.0 / dt,
        )
        shift = self.max_shift_px if self.max_shift_px is not None else 0.6 * float(self.focal_px)
        kw: dict[str, Any] = {"camera": cam, "max_shift_px": float(shift)}
        if seed is not None:
            kw["seed"] = int(seed)
        return dataclasses.replace(self.scene, **kw)

    # -- JSON -----------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (nested configurations as dicts)."""
        d: dict[str, Any] = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["scene"] = self.scene.to_dict()
        d["detector"] = self.detector.to_dict()
        d["extraction"] = dataclasses.asdict(self.extraction)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> VisionConfig:
        """Inverse of :meth:`to_dict` (unknown keys are an error)."""
        if not isinstance(d, Mapping):
            raise InvalidValueError(f"vision config: expected a mapping, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(map(str, set(d) - names))  # str: a non-string key (1) is unknown too
        if unknown:
            raise InvalidValueError(f"vision config: unknown parameter(s) {', '.join(unknown)}")
        kw = dict(d)
        if isinstance(kw.get("scene"), Mapping):
            kw["scene"] = SceneConfig.from_dict(dict(kw["scene"]))
        if isinstance(kw.get("detector"), Mapping):
            kw["detector"] = DetectorConfig.from_dict(kw["detector"])
        if isinstance(kw.get("extraction"), Mapping):
            ex = dict(kw["extraction"])
            known = {f.name for f in dataclasses.fields(ExtractionConfig)}
            bad = sorted(map(str, set(ex) - known))
            if bad:
                raise InvalidValueError(f"vision config: unknown extraction parameter(s) {', '.join(bad)}")
            kw["extraction"] = ExtractionConfig(**ex)
        return cls(**kw)


def _positive(name: str, v: Any, *, allow_zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise InvalidValueError(f"{name}: must be a finite number, got {v!r}")
    if float(v) < 0 or (float(v) == 0 and not allow_zero):
        raise InvalidValueError(f"{name}: must be {'>= 0' if allow_zero else '> 0'}, got {v!r}")
    return float(v)


# ------------------------------------------------------------------------------------------------------
# thresholds and configuration
# ------------------------------------------------------------------------------------------------------
_THRESHOLD_CACHE: dict[tuple[float, float], dict[str, float]] = {}


def decision_thresholds(focal_px: float, dt: float = 0.07) -> dict[str, float]:
    """Decision parameters of seed 001, Section V, derived for focal length ``focal_px`` [px].

    Returns ``{"s_lim0": S_LIM0, "sqrt_kfrv0_min": min √(k f R_V0)}`` from
    :func:`skysentry.decide.derive_thresholds` (steps 2–3 of Section II: S_LIM0 = f R_V0 / t_Cdec²,
    eq. (8); min √(k f R_V0), eq. (6)) — the two quantities the simulator's decision takes that scale
    with f. For f = 600 px they are the paper's 0.51 px/s and 2.1822.
    """
    f = _positive("focal_px", focal_px)
    key = (f, float(dt))
    if key not in _THRESHOLD_CACHE:
        from ..decide import ThresholdInputs, derive_thresholds
        from ..errors import InvalidValueError

        try:
            th = derive_thresholds(ThresholdInputs(focal_px=f, dt=float(dt)))
        except InvalidValueError as exc:
            # Section V has no solution for this optics (a short focal length: eq. (10), or S_LIM0
            # rounding to 0): name the input that decides it
            raise InvalidValueError(
                f"focal_px: no decision thresholds of seed 001 for f = {f:g} px at Δt = {float(dt):g} s ({exc})"
            ) from None
        _THRESHOLD_CACHE[key] = {"s_lim0": float(th["S_LIM0"]), "sqrt_kfrv0_min": float(th["min_sqrt_kfRV0"])}
    return dict(_THRESHOLD_CACHE[key])


def vision_encounter_config(
    encounter: EncounterConfig, vision: VisionConfig | None = None, *, record: bool | None = None
) -> EncounterConfig:
    """The encounter as the vision loop runs it.

    The simulator camera takes the vision camera's focal length, no pixelization (the measurement comes
    from the frames) and the image's field of view (so ``perception="ideal"`` with the same
    configuration sees only what the frames could show); the decision gets thresholds derived for the
    focal length (:func:`decision_thresholds`) unless ``encounter.decision`` already sets them.
    """
    if not isinstance(encounter, EncounterConfig):
        raise InvalidValueError(f"encounter: expected an EncounterConfig, got {type(encounter).__name__}")
    vis = VisionConfig() if vision is None else vision
    if not isinstance(vis, VisionConfig):
        raise InvalidValueError(f"vision: expected a VisionConfig, got {type(vis).__name__}")
    fov_h, fov_v = vis.fov_deg
    cam = dataclasses.replace(
        encounter.camera,
        focal_px=float(vis.focal_px),
        pixelization="none",
        compensate_size=vis.compensate_size,
        fov_h_deg=fov_h,
        fov_v_deg=fov_v,
    )
    decision = dict(encounter.decision)
    decision.setdefault("horizon", vis.horizon)
    if vis.derive_thresholds:
        for k, v in decision_thresholds(vis.focal_px, cam.dt).items():
            decision.setdefault(k, v)
    return dataclasses.replace(
        encounter,
        camera=cam,
        decision=decision,
        record=encounter.record if record is None else bool(record),
    )


def scaled_aircraft(name: str, size_m: float) -> AircraftModel:
    """The renderer's vertex set ``name`` scaled so that (b + L)/2 = ``size_m`` (seed 001, Section III)."""
    base = get_aircraft(name)
    size = _positive("size_m", size_m)
    scl = size / ((base.span_m + base.length_m) / 2.0)
    return AircraftModel(f"{name}×{scl:.3g}", tuple(p * scl for p in base.parts), base.cruise_speed_mps)


# ------------------------------------------------------------------------------------------------------
# geometry
# ------------------------------------------------------------------------------------------------------
def ned_to_camera(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """Rotation NED → camera (X_C = y_b right, Y_C = z_b down, Z_C = x_b forward): (R_EB R_BC)ᵀ."""
    return (euler_to_rotation(roll, pitch, yaw) @ CAMERA_TO_BODY).T


def _velocity_attitude(vel: NDArray[np.float64]) -> NDArray[np.float64]:
    """Body → NED of an aircraft flying along ``vel`` with wings level (heading, flight-path angle)."""
    speed = float(np.linalg.norm(vel))
    psi = math.atan2(vel[1], vel[0])
    gamma = math.asin(max(-1.0, min(1.0, -vel[2] / speed)))
    return euler_to_rotation(0.0, gamma, psi)


def _probe_velocities(enc: EncounterConfig) -> tuple[NDArray[np.float64], float]:
    """Intruder velocity (NED, constant) and the own path course, from two samples of a probe run."""
    probe = Simulation(dataclasses.replace(enc, record=False))
    a = probe.next_sample()
    probe.feed(None)
    b = probe.next_sample()
    if a is None or b is None:
        raise InvalidValueError("encounter: too short for two camera samples")
    dt = b["t"] - a["t"]
    vi = (np.asarray(b["intruder_pos"]) - np.asarray(a["intruder_pos"])) / dt
    if enc.states is not None:
        course = math.atan2(enc.states.own_vel[1], enc.states.own_vel[0])
    else:
        course = 0.0  # Section IV encounters: the own path heads north (skysentry.sim geometry)
    return vi, course


# ------------------------------------------------------------------------------------------------------
# the loop
# ------------------------------------------------------------------------------------------------------
@dataclass
class FrameInfo:
    """What the loop saw and did at one camera sample (passed to ``on_frame``)."""

    index: int
    t: float
    frame: NDArray[Any] | None
    truth: Any
    range_m: float
    result: Any
    declared: tuple[int, int] | None
    measurement: Measurement | None
    state: str | None


@dataclass
class VisionRun:
    """Result of one encounter with vision in the loop.

    Attributes
    ----------
    result : EncounterResult
        The simulator's result (decision, times, separations, NMAC; trajectories and its sample log when
        recorded).
    frames : dict of str → array
        One entry per camera sample (see :data:`FRAME_COLUMNS`).
    first_detection_time, first_detection_range_m : float or None
        First declaration of the seeding rule on the target (within the truth box + ``margin_px``).
    first_declaration : dict of rule → time
        First declaration time of every rule (on target or not).
    false_declarations : int
        Frames before the decision with a declaration of the seeding rule off the target (false alarms
        that could mislead the decision).
    off_target_declarations : int
        All off-target declarations, including those after the decision (during the avoidance turn the
        target moves tens of pixels per frame and the HMM posterior lags behind it).
    range_at_decision_m : float or None
    timing : dict of str → float
        Wall time [s] per stage (render, detect, extract, simulate) and in total.
    config : dict
        The encounter (as run) and vision configurations.
    """

    result: EncounterResult
    frames: dict[str, NDArray[Any]]
    first_detection_time: float | None
    first_detection_range_m: float | None
    first_declaration: dict[str, float]
    false_declarations: int
    off_target_declarations: int
    range_at_decision_m: float | None
    timing: dict[str, float]
    config: dict[str, Any]

    def summary(self) -> dict[str, Any]:
        """Flat per-encounter row: detection, decision, separations, NMAC, costs."""
        r = self.result
        return {
            "perception": "vision",
            "first_detection_time": self.first_detection_time,
            "range_at_detection_m": self.first_detection_range_m,
            "false_declarations": self.false_declarations,
            "n_measurements": int(np.sum(self.frames["measured"])),
            "decision": r.decision,
            "decision_time": r.decision_time,
            "range_at_decision_m": self.range_at_decision_m,
            "t_tc_true_at_decision": r.t_tc_true_at_decision,
            "min_sep_avoid_m": r.min_sep_avoid_m,
            "min_sep_no_avoid_m": r.min_sep_no_avoid_m,
            "nmac_avoid": r.nmac_avoid,
            "nmac_no_avoid": r.nmac_no_avoid,
            "lowc_avoid": r.lowc_avoid,
            "lowc_no_avoid": r.lowc_no_avoid,
            "avoidance_started": r.avoidance_started,
            "n_frames": int(self.frames["t"].size),
            "wall_s": self.timing.get("total", math.nan),
        }


#: Per-frame columns of :attr:`VisionRun.frames`.
FRAME_COLUMNS = (
    "t", "range_m", "rendered", "present", "truth_x", "truth_y", "truth_w", "truth_h",
    "greedy1", "greedy2", "isd_log10", "declared", "on_target", "decl_row", "decl_col",
    "measured", "px", "py", "psx", "psy", "x", "y", "sx", "sy", "ideal_x", "ideal_y", "ideal_sx", "ideal_sy",
    "state", "shift_x", "shift_y",
)  # fmt: skip


def _state_code(s: str | None) -> int:
    return {"collision": 1, "C": 1, "non_collision": 2, "NC": 2, "non-collision": 2}.get(s or "", 0)


def run_vision_encounter(
    encounter: EncounterConfig,
    vision: VisionConfig | None = None,
    *,
    record: bool = True,
    on_frame: Callable[[FrameInfo], None] | None = None,
    keep_frames: bool = False,
    show_progress: bool | None = False,
) -> VisionRun:
    """Fly one encounter with the vision chain in the loop (module docstring).

    Parameters
    ----------
    encounter : EncounterConfig
        The encounter (Section IV geometry or explicit states); its camera Δt is the frame interval.
    vision : VisionConfig, optional
        Camera, scene, detector and tracker settings.
    record : bool
        Keep the simulator's trajectories and sample log in the result.
    on_frame : callable, optional
        Called with a :class:`FrameInfo` after every camera sample (e.g. to write the overlay video).
    keep_frames : bool
        Pass the rendered frame in :class:`FrameInfo` (otherwise ``frame`` is None, saving nothing but the
        call's reference).
    show_progress : bool or None
        Progress bar on stderr (None: when stderr is a terminal).
    """
    vis = VisionConfig() if vision is None else vision
    enc = vision_encounter_config(encounter, vis, record=record)
    t_start = time.perf_counter()
    vi, psi_ref = _probe_velocities(enc)
    r_bn_intr = _velocity_attitude(vi)
    sim = Simulation(enc)
    scene = vis.scene_for(enc.camera.dt, seed=(vis.scene.seed * 1_000_003 + enc.seed) % 2**32)
    renderer = Renderer(scene)
    renderer.aircraft = scaled_aircraft(vis.intruder_model, enc.intruder_size)
    h, w = vis.height, vis.width
    detector = Detector((h, w), vis.detector)
    tracker = image_params_tracker(vis)
    d_ref = np.array([math.cos(psi_ref), math.sin(psi_ref), 0.0])
    rows: dict[str, list[Any]] = {c: [] for c in FRAME_COLUMNS}
    timing = {"render": 0.0, "detect": 0.0, "extract": 0.0, "simulate": 0.0}
    first_decl: dict[str, float] = {}
    first_det_t: float | None = None
    first_det_r: float | None = None
    n_false = n_false_all = 0
    decided = False
    size_hist: list[tuple[float, float]] = []
    end = getattr(getattr(sim, "_sim", None), "end_time", None)  # the core's run length, for the bar
    n_total = int(math.ceil(end / enc.camera.dt)) + 1 if isinstance(end, float) else None
    from .._io import progress

    bar = progress(iter(()), total=n_total, desc="vision loop", unit="frame", enable=show_progress)
    k = 0
    while True:
        t0 = time.perf_counter()
        s = sim.next_sample()
        timing["simulate"] += time.perf_counter() - t0
        if s is None:
            break
        t = float(s["t"])
        phi, theta, psi = (float(a) for a in s["attitude"])
        t0 = time.perf_counter()
        frame, truth, rng_m, (sx_b, sy_b) = render_sample(renderer, k, s, r_bn_intr, d_ref)
        t1 = time.perf_counter()
        res = detector.step(frame)
        t2 = time.perf_counter()
        declared = None
        for d in res.declarations:
            first_decl.setdefault(d.rule, t)
            if d.rule == vis.rule and declared is None:
                declared = (int(d.row), int(d.col))
        on_target = False
        if declared is not None:
            on_target = bool(truth.present) and declaration_on_target(truth, declared, vis.margin_px)
            if on_target and first_det_t is None:
                first_det_t, first_det_r = t, rng_m
            if not on_target:
                n_false_all += 1
                if not decided:
                    n_false += 1
        rot = camera_to_reference_rotation(phi, theta, psi, reference_yaw=psi_ref)
        m = tracker.update(
            detector.morphology_output(), t=t, rotation=rot, declared=declared, raw=frame.astype(np.float32)
        )
        t3 = time.perf_counter()
        meas = None
        if m is not None:
            c = m.compensated
            vals = (c.x, c.y, c.sx, c.sy)
            if all(math.isfinite(v) for v in vals) and c.sx > 0 and c.sy > 0:
                meas = [float(v) for v in vals]
                size_hist.append((meas[2], meas[3]))
                if vis.size_median > 1:
                    recent = np.asarray(size_hist[-vis.size_median :])
                    meas[2], meas[3] = (float(v) for v in np.median(recent, axis=0))
        if not tracker.active:
            size_hist.clear()
        state = sim.feed(meas)
        decided = decided or state in ("collision", "non-collision")
        timing["simulate"] += time.perf_counter() - t3
        timing["render"] += t1 - t0
        timing["detect"] += t2 - t1
        timing["extract"] += t3 - t2
        ideal = s["ideal"] or [math.nan] * 4
        mm = m.measured if m is not None else None
        row = {
            "t": t,
            "range_m": rng_m,
            "rendered": True,
            "present": bool(truth.present),
            "truth_x": truth.x,
            "truth_y": truth.y,
            "truth_w": truth.w,
            "truth_h": truth.h,
            "greedy1": res.greedy1,
            "greedy2": res.greedy2,
            "isd_log10": res.isd_log10,
            "declared": declared is not None,
            "on_target": on_target,
            "decl_row": declared[0] if declared else -1,
            "decl_col": declared[1] if declared else -1,
            "measured": meas is not None,
            "px": mm.x if mm else math.nan,
            "py": mm.y if mm else math.nan,
            "psx": mm.sx if mm else math.nan,
            "psy": mm.sy if mm else math.nan,
            "x": meas[0] if meas else math.nan,
            "y": meas[1] if meas else math.nan,
            "sx": meas[2] if meas else math.nan,
            "sy": meas[3] if meas else math.nan,
            "ideal_x": ideal[0],
            "ideal_y": ideal[1],
            "ideal_sx": ideal[2],
            "ideal_sy": ideal[3],
            "state": _state_code(state),
            "shift_x": sx_b,
            "shift_y": sy_b,
        }
        for key, v in row.items():
            rows[key].append(v)
        if on_frame is not None:
            on_frame(
                FrameInfo(
                    index=k,
                    t=t,
                    frame=frame if keep_frames else None,
                    truth=truth,
                    range_m=rng_m,
                    result=res,
                    declared=declared,
                    measurement=m if meas is not None else None,
                    state=state,
                )
            )
        if hasattr(bar, "update"):
            bar.update(1)
        k += 1
    if hasattr(bar, "close"):
        bar.close()
    result = sim.result()
    timing["total"] = time.perf_counter() - t_start
    frames = {c: np.asarray(v) for c, v in rows.items()}
    r_dec = None
    if result.decision_time is not None and frames["t"].size:
        r_dec = float(np.interp(result.decision_time, frames["t"], frames["range_m"]))
    return VisionRun(
        result=result,
        frames=frames,
        first_detection_time=first_det_t,
        first_detection_range_m=first_det_r,
        first_declaration=first_decl,
        false_declarations=n_false,
        off_target_declarations=n_false_all,
        range_at_decision_m=r_dec,
        timing=timing,
        config={"encounter": enc.to_dict(), "vision": vis.to_dict()},
    )


def image_params_tracker(vis: VisionConfig, camera: Camera | None = None) -> ImageParamsTracker:
    """The loop's :class:`ImageParamsTracker` for ``vis`` (``camera``: other intrinsics than ``vis.camera``)."""
    return ImageParamsTracker(
        vis.camera if camera is None else camera,
        config=vis.extraction,
        compensate_size=vis.compensate_size,
        track_radius=vis.track_radius,
        max_misses=vis.max_misses,
        raw_switch_px=vis.switch_px(),
        raw_polarity="dark" if vis.detector.polarity == "dark" else "bright",
    )


def render_sample(
    renderer: Renderer,
    k: int,
    sample: Mapping[str, Any],
    r_bn_intr: NDArray[np.float64],
    d_ref: NDArray[np.float64],
) -> tuple[NDArray[Any], Any, float, tuple[float, float]]:
    """Camera frame ``k`` of a simulator sample: ``(frame, truth, range_m, background_shift)``.

    ``sample`` is a :meth:`Simulation.next_sample` dict (own position and attitude, intruder position,
    NED); ``r_bn_intr`` the intruder's body → NED attitude; ``d_ref`` the reference boresight (NED unit
    vector) whose image position moves the sky (clouds at infinity), clamped to the renderer's canvas
    (``max_shift_px`` less the jitter). The frame is :meth:`Renderer.expose` of :func:`render_radiance`.
    """
    f = float(renderer.camera.f_px)
    max_shift = float(renderer.scene.max_shift_px)
    phi, theta, psi = (float(a) for a in sample["attitude"])
    own = np.asarray(sample["own_pos"], dtype=np.float64)
    ip = np.asarray(sample["intruder_pos"], dtype=np.float64)
    r_nc = ned_to_camera(phi, theta, psi)
    pos_cam = r_nc @ (ip - own)
    rng_m = float(np.linalg.norm(ip - own))
    # background: the reference boresight's image position (clouds at infinity)
    q = r_nc @ d_ref
    sx_b, sy_b = (f * q[0] / q[2], f * q[1] / q[2]) if q[2] > 1e-6 else (max_shift, max_shift)
    # the canvas holds max_shift_px of total shift (jitter + cloud drift + own attitude): clamp
    jx, jy = renderer.background_shift(k)
    sx_b = float(np.clip(sx_b, -max_shift + abs(jx) + 1.0, max_shift - abs(jx) - 1.0))
    sy_b = float(np.clip(sy_b, -max_shift + abs(jy) + 1.0, max_shift - abs(jy) - 1.0))
    rad, truth = render_radiance(renderer, k, pos_cam, r_nc @ r_bn_intr, (sx_b, sy_b))
    return renderer.expose(rad, k), truth, rng_m, (sx_b, sy_b)


def declaration_on_target(truth: Any, rc: tuple[int, int], margin: float) -> bool:
    """Whether the declared pixel ``rc`` = (row, col) lies in the truth box grown by ``margin`` px."""
    row, col = rc
    hw = 0.5 * (truth.w if math.isfinite(truth.w) else 0.0) + margin
    hh = 0.5 * (truth.h if math.isfinite(truth.h) else 0.0) + margin
    return abs(col - truth.x) <= hw and abs(row - truth.y) <= hh


def render_radiance(
    renderer: Renderer,
    k: int,
    pos_cam: NDArray[np.float64],
    attitude: NDArray[np.float64],
    shift: tuple[float, float],
) -> tuple[NDArray[np.float32], Any]:
    """Radiance of frame ``k`` (before noise) and its truth: the intruder at ``pos_cam`` (actual camera
    frame, metres) with body → camera rotation ``attitude``, the background moved by ``shift`` pixels.

    The renderer moves the intruder with its ``own_shift_px`` (it models the own attitude as an image
    translation); here the intruder is already placed exactly by the full attitude, so it is rendered
    over the unshifted background and transferred onto the shifted one: with L = L_bg + a t (L₀ − L_bg)
    (Koschmieder blend), the coverage a·t = (L − L_bg0) / (L₀ − L_bg0) is recovered per pixel and
    re-blended over the shifted background L_bg1 — exact for the renderer's model.
    """
    from ..errors import InvalidValueError as _IVE

    l0 = float(renderer.scene.intruder_radiance)
    try:
        rad0, truth = renderer.radiance(k, pos_cam, intruder_attitude=attitude)
    except _IVE:
        # too close to draw (projected patch > 512 px): background only
        rad0, truth = renderer.radiance(k, None)
    if truth.present or np.isfinite(truth.x):
        bg0, _ = renderer.radiance(k, None)
        bg1, _ = renderer.radiance(k, None, own_shift_px=shift)
        h, w = bg0.shape
        half = (
            (max(truth.w, truth.h) if np.isfinite(truth.w) else 0.0)
            + 8.0
            + 4.0 * renderer.camera.psf_sigma_px
        )
        r0, r1 = max(int(truth.y - half), 0), min(int(truth.y + half) + 2, h)
        c0, c1 = max(int(truth.x - half), 0), min(int(truth.x + half) + 2, w)
        if r1 > r0 and c1 > c0:
            diff = rad0[r0:r1, c0:c1] - bg0[r0:r1, c0:c1]
            d = l0 - bg0[r0:r1, c0:c1]
            at = np.where(np.abs(d) > 1e-4, diff / np.where(np.abs(d) > 1e-4, d, 1.0), 0.0)
            bg1[r0:r1, c0:c1] += at * (l0 - bg1[r0:r1, c0:c1])
        rad = bg1
    else:
        rad, _ = renderer.radiance(k, None, own_shift_px=shift)
    return rad, truth


def run_encounter(
    encounter: EncounterConfig,
    *,
    perception: str = "vision",
    vision: VisionConfig | None = None,
    record: bool = True,
    **kwargs: Any,
) -> VisionRun | EncounterResult:
    """Run one encounter with ``perception="ideal"`` (the simulator's projection) or ``"vision"``.

    With ``"ideal"`` the encounter runs exactly as :func:`skysentry.sim.simulate_encounter` with the
    same camera and thresholds as the vision run (:func:`vision_encounter_config`), so the two are
    comparable; it returns an :class:`EncounterResult`. With ``"vision"`` it returns a
    :class:`VisionRun`.
    """
    if perception not in PERCEPTIONS:
        raise InvalidValueError(f"perception: unknown value {perception!r} (expected 'ideal' or 'vision')")
    if perception == "ideal":
        enc = vision_encounter_config(encounter, vision, record=record)
        return simulate_encounter(enc)
    return run_vision_encounter(encounter, vision, record=record, **kwargs)
