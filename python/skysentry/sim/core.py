"""One encounter: configuration dataclasses, the one-call simulator and the step-wise API.

The simulation itself runs in the Rust core (``skysentry._core``); this module validates the
configuration in Python (so errors name the user's argument), serialises it to JSON and decodes the
result. See ``docs/simulator.md`` for the models and the choices made.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..errors import InvalidValueError, StateError

__all__ = [
    "AvoidanceConfig",
    "CameraConfig",
    "EncounterConfig",
    "EncounterResult",
    "ExplicitStates",
    "Simulation",
    "aerosonde_parameters",
    "level_turn",
    "simulate_encounter",
    "simulate_encounters",
]

_SHAPES = ("aircraft", "rectangle")
_MISS = ("image", "perpendicular")
_TURB = ("none", "light", "moderate")
#: Avoidance profiles (:class:`AvoidanceConfig`).
AVOIDANCE_PROFILES = ("paper", "checked", "bearing_rate", "safe")
#: Image size measures of the simulated camera (docs/simulator.md, "Camera").
SIZE_MEASURES = ("bounding_box", "feret")


def _finite(name: str, v: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name}: must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise InvalidValueError(f"{name}: must be finite, got {f}")
    if positive and f <= 0:
        raise InvalidValueError(f"{name}: must be positive, got {f}")
    if nonneg and f < 0:
        raise InvalidValueError(f"{name}: must be >= 0, got {f}")
    return f


def _overrides(name: str, v: Any) -> str:
    """The JSON of a mapping of parameter overrides, or InvalidValueError naming ``name``."""
    if not isinstance(v, Mapping):
        raise InvalidValueError(f"{name}: expected a mapping of parameter → value, got {type(v).__name__}")
    try:
        return json.dumps(dict(v))
    except (TypeError, ValueError) as exc:  # a value JSON cannot write (object()), a non-str key
        raise InvalidValueError(f"{name}: {exc}") from None


def _choice(name: str, v: str, options: tuple[str, ...]) -> str:
    if v not in options:
        opts = ", ".join(f"'{o}'" for o in options)
        raise InvalidValueError(f"{name}: unknown value {v!r} (expected {opts})")
    return v


@dataclass(frozen=True, kw_only=True)
class CameraConfig:
    """Pinhole camera (Section IV): focal length [px], sampling Δt [s], options.

    ``compensate_size`` is the paper's proposed fix (Section VI); ``fixed_attitude`` its diagnostic
    (own orientation fixed); ``fov_h_deg``/``fov_v_deg`` a finite field of view (None = unlimited,
    as the paper); ``size_measure``: ``"bounding_box"`` (the paper's S_x, S_y) or ``"feret"`` (the
    projected vertex set's largest extent as both sizes; ``crates/skysentry-core/src/sim/sizemeasure.rs``).
    """

    focal_px: float = 600.0
    dt: float = 0.07
    pixelization: str = "centroid"
    compensate_size: bool = False
    fixed_attitude: bool = False
    fov_h_deg: float | None = None
    fov_v_deg: float | None = None
    size_measure: str = "bounding_box"

    def __post_init__(self) -> None:
        _choice("camera.pixelization", self.pixelization, ("none", "centroid", "full"))
        _choice("camera.size_measure", self.size_measure, SIZE_MEASURES)
        _finite("camera.focal_px", self.focal_px, positive=True)
        _finite("camera.dt", self.dt, positive=True)
        for n in ("fov_h_deg", "fov_v_deg"):
            v = getattr(self, n)
            if v is not None and not 0 < _finite(f"camera.{n}", v) < 180:
                raise InvalidValueError(f"camera.{n}: must be inside (0, 180), got {v}")


@dataclass(frozen=True, kw_only=True)
class AvoidanceConfig:
    """Section V avoidance: turn towards the intruder until it is at ±``hold_bearing_deg``.

    ``profile``: ``"paper"`` (Section V as printed), ``"checked"`` (the same manoeuvre, its direction —
    or not turning at all — chosen by the miss each option is predicted to give from the image
    parameters; ``crates/skysentry-core/src/sim/predict.rs``), ``"bearing_rate"`` (turn away from the
    side the bearing drifts to) or ``"safe"`` (the turn ``"checked"`` chooses, reversed once when a
    check during the turn, with the range from the turn's parallax, predicts the reversal safer;
    ``crates/skysentry-core/src/sim/selfcheck.rs``); docs/simulator.md.
    """

    enabled: bool = True
    profile: str = "safe"
    hold_bearing_deg: float = 80.0
    tolerance_deg: float = 2.0

    def __post_init__(self) -> None:
        _choice("avoidance.profile", self.profile, AVOIDANCE_PROFILES)
        if not 0 < _finite("avoidance.hold_bearing_deg", self.hold_bearing_deg) < 180:
            raise InvalidValueError(f"avoidance.hold_bearing_deg: must be inside (0, 180), got {self.hold_bearing_deg}")
        _finite("avoidance.tolerance_deg", self.tolerance_deg, positive=True)


@dataclass(frozen=True, kw_only=True)
class ExplicitStates:
    """Straight-line NED states [m, m/s] of both aircraft (e.g. from a DAIDALUS file)."""

    own_pos: tuple[float, float, float]
    own_vel: tuple[float, float, float]
    intruder_pos: tuple[float, float, float]
    intruder_vel: tuple[float, float, float]

    def __post_init__(self) -> None:
        for n in ("own_pos", "own_vel", "intruder_pos", "intruder_vel"):
            v = getattr(self, n)
            if not hasattr(v, "__len__") or isinstance(v, str):  # None or 5 was a TypeError from len()
                raise InvalidValueError(f"states.{n}: expected 3 values, got {v!r}")
            if len(v) != 3:
                raise InvalidValueError(f"states.{n}: expected 3 values, got {len(v)}")
            for c in v:
                _finite(f"states.{n}", c)


@dataclass(frozen=True, kw_only=True)
class EncounterConfig:
    """One encounter (Section IV geometry unless ``states`` is given).

    Parameters
    ----------
    own_speed
        Own airspeed V_o [m/s].
    intruder_size, intruder_speed
        R [m] and V_i [m/s].
    cpa
        Relative miss distance; D_a = R_0 · scl · CPA = R · CPA [m].
    beta_h_deg, alpha_v_deg
        Horizontal (β) and vertical (α) direction angles [deg] (see docs/simulator.md for the α/β
        resolution).
    tau_deg
        Miss direction τ [deg]: 0 right, 90 down, 180 left, −90 up (reference image plane).
    t_before
        Start this many seconds before the crossing t_c; None (default): adaptive — where the size
        rate of eq. (2) is ``start_rate_fraction`` · S_LIM0, clamped to [20, 90] s, plus N Δt.
    decision, autopilot
        Overrides of the decision (``horizon``, ``s_lim0``, ``x_lim_rule``, ``cpa_c``, ...) and
        autopilot (``phi_max_deg``, ...) parameters; unknown keys are rejected by the core.

    Examples
    --------
    >>> from skysentry.sim import EncounterConfig, simulate_encounter
    >>> r = simulate_encounter(EncounterConfig(intruder_size=1.2, intruder_speed=20.0, cpa=0.0))
    >>> r.decision
    'C'
    """

    own_speed: float = 20.0
    intruder_size: float = 1.2
    intruder_speed: float = 20.0
    cpa: float = 0.0
    beta_h_deg: float = 0.0
    alpha_v_deg: float = 0.0
    tau_deg: float = 0.0
    r0: float = 1.2
    miss_plane: str = "image"
    intruder_shape: str = "aircraft"
    t_before: float | None = None
    start_rate_fraction: float = 0.25
    t_after: float = 10.0
    altitude: float = 300.0
    dt: float = 0.01
    seed: int = 0
    sample_phase: float | None = None
    turbulence: str = "none"
    camera: CameraConfig = field(default_factory=CameraConfig)
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)
    decision: Mapping[str, Any] = field(default_factory=dict)
    autopilot: Mapping[str, Any] = field(default_factory=dict)
    states: ExplicitStates | None = None
    record: bool = False
    both_equipped: bool = False

    def __post_init__(self) -> None:
        _finite("own_speed", self.own_speed, positive=True)
        _finite("intruder_size", self.intruder_size, positive=True)
        _finite("intruder_speed", self.intruder_speed, positive=True)
        _finite("cpa", self.cpa, nonneg=True)
        for n in ("beta_h_deg", "alpha_v_deg"):
            if abs(_finite(n, getattr(self, n))) >= 90:
                raise InvalidValueError(f"{n}: must be inside (-90, 90), got {getattr(self, n)}")
        _finite("tau_deg", self.tau_deg)
        _finite("r0", self.r0, positive=True)
        if self.t_before is not None:
            _finite("t_before", self.t_before, positive=True)
        _finite("start_rate_fraction", self.start_rate_fraction, positive=True)
        _finite("t_after", self.t_after, positive=True)
        _finite("altitude", self.altitude, positive=True)
        _finite("dt", self.dt, positive=True)
        _choice("miss_plane", self.miss_plane, _MISS)
        _choice("intruder_shape", self.intruder_shape, _SHAPES)
        _choice("turbulence", self.turbulence, _TURB)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed < 2**64:
            raise InvalidValueError(f"seed: must be an integer in [0, 2**64), got {self.seed!r}")
        if self.sample_phase is not None:
            _finite("sample_phase", self.sample_phase, nonneg=True)
        for n in ("decision", "autopilot"):  # None or [1, 2] was a TypeError from dict()
            _overrides(n, getattr(self, n))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-serialisable), the core's field names."""
        d = dataclasses.asdict(self)
        d["decision"] = dict(self.decision)
        d["autopilot"] = dict(self.autopilot)
        if self.states is None:
            d["states"] = None
        return d

    def to_json(self) -> str:
        """JSON for the core."""
        return json.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EncounterConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`InvalidValueError`."""
        if not isinstance(d, Mapping):
            raise InvalidValueError(f"config: expected a mapping of parameter → value, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(map(str, set(d) - names))  # str: a non-string key (1) is unknown too
        if unknown:
            raise InvalidValueError(f"config: unknown parameter(s) {', '.join(unknown)}")
        kw = dict(d)
        if isinstance(kw.get("camera"), Mapping):
            kw["camera"] = _sub(CameraConfig, "camera", kw["camera"])
        if isinstance(kw.get("avoidance"), Mapping):
            kw["avoidance"] = _sub(AvoidanceConfig, "avoidance", kw["avoidance"])
        if isinstance(kw.get("states"), Mapping):
            kw["states"] = _sub(ExplicitStates, "states", kw["states"])
        return cls(**kw)


def _sub(cls: Any, name: str, d: Mapping[str, Any]) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(map(str, set(d) - names))
    if unknown:
        raise InvalidValueError(f"{name}: unknown parameter(s) {', '.join(unknown)}")
    required = [
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and f.name not in d
    ]
    if required:  # was a TypeError from __init__ ("missing 3 required keyword-only arguments")
        raise InvalidValueError(f"{name}: missing parameter(s) {', '.join(required)}")
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
    return cls(**kw)


@dataclass(frozen=True)
class EncounterResult:
    """Result of one encounter: the core's fields as attributes (see docs/simulator.md).

    ``trajectory`` and ``samples`` hold numpy arrays when the run was recorded.
    """

    data: dict[str, Any]

    def __getattr__(self, name: str) -> Any:
        try:
            return self.data[name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def trajectory(self) -> dict[str, np.ndarray] | None:
        tr = self.data.get("trajectory")
        return None if tr is None else {k: np.asarray(v) for k, v in tr.items()}

    @property
    def samples(self) -> dict[str, np.ndarray] | None:
        s = self.data.get("samples")
        return None if s is None else {k: np.asarray(v, dtype=float) for k, v in s.items()}

    def scalars(self) -> dict[str, Any]:
        """Flat dict of the scalar fields (arrays split into named columns)."""
        out: dict[str, Any] = {}
        for k, v in self.data.items():
            if k in ("trajectory", "samples"):
                continue
            if k == "cpa_est_at_decision":
                v = v or [None, None]
                out["cpa_est_x_at_decision"], out["cpa_est_y_at_decision"] = v
            elif k == "cpa_se_at_decision":
                v = v or [None, None]
                out["cpa_se_x_at_decision"], out["cpa_se_y_at_decision"] = v
            elif k == "rates_at_decision":
                v = v or [None] * 4
                for n, x in zip(("dx", "dy", "dsx", "dsy"), v, strict=True):
                    out[f"rate_{n}_at_decision"] = x
            else:
                out[k] = v
        return out


def simulate_encounter(config: EncounterConfig) -> EncounterResult:
    """Run one encounter end to end in the Rust core (GIL released).

    Raises :class:`~skysentry.errors.InvalidValueError` for a bad configuration.
    """
    if not isinstance(config, EncounterConfig):
        raise InvalidValueError(f"config: expected an EncounterConfig, got {type(config).__name__}")
    return EncounterResult(json.loads(_core.simulate_encounter_json(config.to_json())))


def simulate_encounters(configs_json: list[str]) -> list[tuple[bool, str]]:
    """Run encounters one after another in this thread (campaign batches): ``(ok, json_or_error)``."""
    return _core.simulate_batch_json(list(configs_json))


def level_turn(va: float, delta_deg: float = 90.0, *, autopilot: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Fig. 7 check: a level turn of ``delta_deg`` at airspeed ``va`` [m/s].

    Returns ``time_s`` (course first reaches the new course), ``altitude_loss_m`` and ``path``
    (array of t, north, east).
    """
    _finite("va", va, positive=True)
    _finite("delta_deg", delta_deg)  # 'x' was a ValueError from float()
    t, dh, path = _core.level_turn(
        float(va), float(delta_deg), autopilot_json=None if autopilot is None else _overrides("autopilot", autopilot)
    )
    return {"time_s": t, "altitude_loss_m": dh, "path": np.asarray(path)}


def aerosonde_parameters() -> list[tuple[str, float, str]]:
    """The Aerosonde parameter table of the core: (name, value, source)."""
    return list(_core.aerosonde_parameters())


class Simulation:
    """Step-wise encounter (vision in the loop).

    Each camera sample: :meth:`next_sample` returns a dict with ``t``, ``own_pos``, ``attitude``
    (φ, θ, ψ), ``intruder_pos`` (NED) and ``ideal`` (compensated ``[x, y, sx, sy]`` or None); answer it
    with :meth:`feed` — the ideal measurement, your own (e.g. from a detector on a rendered frame; use
    :meth:`compensate` for raw pixel centroids), or None (no detection).

    Examples
    --------
    >>> from skysentry.sim import EncounterConfig, Simulation
    >>> sim = Simulation(EncounterConfig(cpa=0.0))
    >>> while (s := sim.next_sample()) is not None:
    ...     _ = sim.feed(s["ideal"])
    >>> sim.result().decision
    'C'
    """

    def __init__(self, config: EncounterConfig) -> None:
        if not isinstance(config, EncounterConfig):
            raise InvalidValueError(f"config: expected an EncounterConfig, got {type(config).__name__}")
        self._sim = _core.Simulation(config.to_json())
        self._pending = False

    def next_sample(self) -> dict[str, Any] | None:
        """Advance to the next camera sample (None at the end)."""
        s = self._sim.next_sample()
        if s is None:
            self._pending = False
            return None
        self._pending = True
        t, own, att, intr, ideal = s
        return {"t": t, "own_pos": own, "attitude": att, "intruder_pos": intr, "ideal": ideal}

    def feed(self, measurement: Any = None) -> str | None:
        """Supply ``[x, y, sx, sy]`` (compensated centroid, sizes > 0) or None; returns the state."""
        if not self._pending:
            raise StateError("feed: no pending camera sample: call next_sample() first")
        m = None
        if measurement is not None:
            try:
                vals = list(measurement)
            except TypeError:  # 5 was a TypeError ('int' object is not iterable)
                vals = None
            if vals is None or isinstance(measurement, str | bytes):
                raise InvalidValueError(f"measurement: expected [x, y, sx, sy] or None, got {measurement!r}")
            if len(vals) != 4:
                raise InvalidValueError(f"measurement: expected [x, y, sx, sy], got {len(vals)} values")
            m = [
                _finite(f"measurement.{n}", v, positive=n in ("sx", "sy"))
                for n, v in zip(("x", "y", "sx", "sy"), vals, strict=True)
            ]
        out = self._sim.feed(m)
        self._pending = False
        return out

    def compensate(self, raw_x: float, raw_y: float) -> tuple[float, float] | None:
        """Ego-motion compensate a raw pixel centroid with the pending sample's attitude.

        Raises :class:`InvalidValueError` for a NaN or infinite centroid (a NaN was propagated into the
        result) and for one so far out (1e308) that the compensated centroid is not finite."""
        x, y = _finite("raw_x", raw_x), _finite("raw_y", raw_y)
        out = self._sim.compensate(x, y)
        if out is not None and not all(math.isfinite(v) for v in out):
            raise InvalidValueError(
                f"raw_x, raw_y: the compensated centroid of ({x!r}, {y!r}) is not finite {tuple(out)!r}: "
                "too far from the image"
            )
        return out

    @property
    def time(self) -> float:
        return self._sim.time

    @property
    def finished(self) -> bool:
        return self._sim.finished

    def result(self) -> EncounterResult:
        """Result (complete once :attr:`finished`)."""
        return EncounterResult(json.loads(self._sim.result_json()))
