"""Non-heuristic threshold selection of Bauer et al. (seed 001), Sections II, III and V.

:func:`derive_thresholds` runs steps 1–6 of Section II as worked in Section V — ``t_Cdec``,
``S_LIM0``, ``min √(k f R_V0)``, ``max(r)`` (eq. 9), the ``k_b`` range (eq. 7), ``x_LIM`` (corrected
eq. 10 and the modified rule), ``t_xdel``/``M_max`` and ``CPA_NC`` (eq. 11–12) — in the Rust core and
returns every intermediate keyed by the paper's symbol with the equation it comes from.

The equations themselves are re-exported one function each (``k_b_eq7``, ``x_lim_eq10``, ...).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from .. import _core
from ..errors import InvalidValueError, SkysentryError
from . import _validate as v

__all__ = [
    "IntruderClass",
    "ThresholdInputs",
    "Thresholds",
    "derive_thresholds",
    "focal_length_from_printed",
    "table1_speeds",
    "TABLE1_SIZES",
    "speed_bounds",
    "vi0",
    "dv_plus",
    "dv_minus",
    "pinhole_eq1",
    "eq2_params",
    "cpa_eq3",
    "time_to_collision",
    "r_v0_eq6",
    "k_eq6",
    "k_b_eq7",
    "t_cdec_eq8",
    "delta_t_pixel_eq9",
    "r_eq9",
    "x_lim_eq10",
    "cpa_c_eq10",
    "x_lim_modified",
    "cpa_nc_coefficient_eq12",
    "cpa_nc_eq12",
    "m_max_txdel",
]

def _checked(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Equation ``fn`` of the Rust core with the package's error contract: an argument the core cannot
    convert (None for a tuple, −1 for a count) is an :class:`InvalidValueError` (was a TypeError or an
    OverflowError), and so is a result that is not finite — finite but extreme inputs (1e308, 5e-324)
    overflowed to inf or NaN; the message names the arguments."""
    name = fn.__name__
    params = tuple(inspect.signature(fn).parameters)

    @functools.wraps(fn)
    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            out = fn(*args, **kwargs)
        except SkysentryError:
            raise
        except (TypeError, ValueError, OverflowError) as exc:
            raise InvalidValueError(f"{name}: {exc} (arguments: {', '.join(params)})") from None
        vals = out if isinstance(out, tuple) else (out,)
        if not all(math.isfinite(x) for x in vals if isinstance(x, float)):
            given = ", ".join([*(f"{p}={a!r}" for p, a in zip(params, args, strict=False)), *(f"{k}={a!r}" for k, a in kwargs.items())])
            raise InvalidValueError(
                f"{name}: the result {out!r} is not finite at {given}: an argument is too large or too small"
            )
        return out

    return call


# Equations, implemented in the Rust core (crates/skysentry-core/src/decide/).
speed_bounds = _checked(_core.speed_bounds)
vi0 = _checked(_core.vi0)
dv_plus = _checked(_core.dv_plus)
dv_minus = _checked(_core.dv_minus)
pinhole_eq1 = _checked(_core.pinhole_eq1)
eq2_params = _checked(_core.eq2_params)
cpa_eq3 = _checked(_core.cpa_eq3)
time_to_collision = _checked(_core.time_to_collision)
r_v0_eq6 = _checked(_core.r_v0_eq6)
k_eq6 = _checked(_core.k_eq6)
k_b_eq7 = _checked(_core.k_b_eq7)
t_cdec_eq8 = _checked(_core.t_cdec_eq8)
delta_t_pixel_eq9 = _checked(_core.delta_t_pixel_eq9)
r_eq9 = _checked(_core.r_eq9)
x_lim_eq10 = _checked(_core.x_lim_eq10)
cpa_c_eq10 = _checked(_core.cpa_c_eq10)
x_lim_modified = _checked(_core.x_lim_modified)
cpa_nc_coefficient_eq12 = _checked(_core.cpa_nc_coefficient_eq12)
cpa_nc_eq12 = _checked(_core.cpa_nc_eq12)
_m_max_txdel = _checked(_core.m_max_txdel)


@functools.wraps(_core.m_max_txdel)
def m_max_txdel(t0: float, dt: float, horizon: int, max_steps: int = 10000) -> int:
    # the horizon bounded first: the core allocates by it (10**9 aborted the process)
    return int(_m_max_txdel(t0, dt, v.horizon("horizon", horizon), max_steps))


@dataclass(frozen=True)
class IntruderClass:
    """Design intruder of one class for ``t_Cdec`` and ``min R_V0`` (Section V, step 1).

    Parameters
    ----------
    size_min : float
        Minimum (design) size ``R`` [m].
    speed_max : float or None
        Maximum speed [m/s]; ``None`` takes it from the size–speed curves at ``size_min``.
    separation : float
        Required minimum separation after the avoidance turn [m].
    """

    size_min: float
    speed_max: float | None
    separation: float

    def validate(self, name: str) -> None:
        v.positive(f"{name}.size_min", self.size_min)
        v.optional_positive(f"{name}.speed_max", self.speed_max)
        v.positive(f"{name}.separation", self.separation)


def _length(x: Any) -> int:
    """``len(x)``, or −1 for what has none (None, a number)."""
    try:
        return len(x)
    except TypeError:
        return -1


def _grid3(name: str, g: Any) -> tuple[float, float, float]:
    if not isinstance(g, (tuple, list)) or len(g) != 3:
        raise InvalidValueError(f"{name}: expected (start, step, stop), got {g!r}")
    a, s, b = (v.finite(name, x) for x in g)
    if s <= 0:
        raise InvalidValueError(f"{name}: step must be > 0, got {s}")
    if b < a:
        raise InvalidValueError(f"{name}: stop {b} < start {a}")
    return (a, s, b)


@dataclass(frozen=True)
class ThresholdInputs:
    """Inputs of the threshold selection; the defaults are the paper's values (Sections III–VI).

    Parameters
    ----------
    focal_px : float
        Focal length [px]; 600 (not printed, follows from the printed numbers, see
        :func:`focal_length_from_printed`).
    dt : float
        Sampling interval Δt [s] (0.07, Section IV).
    own_speed : (float, float)
        Own-craft speed range [m/s] (17–23, Section III).
    size_sweep : (float, float, float)
        Intruder size sweep ``R = start : step : stop`` [m] (0.5 : 0.5 : 80).
    uav, ga : IntruderClass
        Design intruders: UAV R = 1 m with the curve speed (40 m/s) and 20 m; GA R = 7.5 m,
        72 m/s (printed; the curves give 94.7 m/s at 7.5 m) and 150 m (Section V).
    turn_time : float
        90° avoidance turn time [s] (4).
    t_cdec_round : float
        Rounding step of the ``t_Cdec`` increments (0.1 s: 20/63 ≈ 0.3, 150/95 ≈ 1.6); 0 = none.
    s_lim0_round : float
        ``S_LIM0`` is rounded *down* to a multiple of this (0.01: 0.5151 → 0.51); 0 = none.
    cpa_c, cpa_c_modified : float
        CPA_C of eq. (10) (10) and of the modified rule (20).
    horizon : int
        Fit horizon N (20).
    t_xdel_t0 : float
        ``t_TC`` around which ``t_xdel`` is computed [s] (4).
    alpha_grid, beta_grid : (float, float, float)
        Direction grids [deg] of the ``min √(k f R_V0)`` sweep (−30:10:30, −90:10:90).
    kb_alpha_grid, kb_beta_grid : (float, float, float)
        Direction grids [deg] of the ``k_b`` range (−30:1:30, −75:1:75).
    kb_own_speeds : tuple of float
        Own speeds of the ``k_b`` range sweep (20 m/s reproduces 4.064; empty = ``own_speed``).
    kb_exponent : float
        Exponent of eq. (7) (0.8).
    r_max : float or None
        Override of ``max(r)`` of eq. (9) (``None``: derived; the paper prints 0.766).
    kb_max : float or None
        Override of the upper end of the ``k_b`` range (``None``: derived).
    """

    focal_px: float = 600.0
    dt: float = 0.07
    own_speed: tuple[float, float] = (17.0, 23.0)
    size_sweep: tuple[float, float, float] = (0.5, 0.5, 80.0)
    uav: IntruderClass = field(default_factory=lambda: IntruderClass(1.0, None, 20.0))
    ga: IntruderClass = field(default_factory=lambda: IntruderClass(7.5, 72.0, 150.0))
    turn_time: float = 4.0
    t_cdec_round: float = 0.1
    s_lim0_round: float = 0.01
    cpa_c: float = 10.0
    cpa_c_modified: float = 20.0
    horizon: int = 20
    t_xdel_t0: float = 4.0
    alpha_grid: tuple[float, float, float] = (-30.0, 10.0, 30.0)
    beta_grid: tuple[float, float, float] = (-90.0, 10.0, 90.0)
    kb_alpha_grid: tuple[float, float, float] = (-30.0, 1.0, 30.0)
    kb_beta_grid: tuple[float, float, float] = (-75.0, 1.0, 75.0)
    kb_own_speeds: tuple[float, ...] = (20.0,)
    kb_exponent: float = 0.8
    r_max: float | None = None
    kb_max: float | None = None

    def validate(self) -> None:
        """Raise :class:`~skysentry.errors.InvalidValueError` naming the first bad field."""
        v.positive("focal_px", self.focal_px)
        v.positive("dt", self.dt)
        if isinstance(self.own_speed, str) or _length(self.own_speed) != 2:  # None: a TypeError from len()
            raise InvalidValueError(f"own_speed: expected (min, max), got {self.own_speed!r}")
        lo, hi = (v.positive("own_speed", s) for s in self.own_speed)
        if hi < lo:
            raise InvalidValueError(f"own_speed: max {hi} < min {lo}")
        a, _, _ = _grid3("size_sweep", self.size_sweep)
        if a <= 0:
            raise InvalidValueError(f"size_sweep: sizes must be > 0, got start {a}")
        for name in ("uav", "ga"):
            cls = getattr(self, name)
            if not isinstance(cls, IntruderClass):  # None was an AttributeError ('validate')
                raise InvalidValueError(f"{name}: expected an IntruderClass, got {type(cls).__name__}")
            cls.validate(name)
        v.positive("turn_time", self.turn_time)
        v.non_negative("t_cdec_round", self.t_cdec_round)
        v.non_negative("s_lim0_round", self.s_lim0_round)
        v.positive("cpa_c", self.cpa_c)
        v.positive("cpa_c_modified", self.cpa_c_modified)
        v.horizon("horizon", self.horizon)
        v.positive("t_xdel_t0", self.t_xdel_t0)
        for name in ("alpha_grid", "beta_grid", "kb_alpha_grid", "kb_beta_grid"):
            _grid3(name, getattr(self, name))
        if isinstance(self.kb_own_speeds, str) or _length(self.kb_own_speeds) < 0:
            raise InvalidValueError(f"kb_own_speeds: expected a tuple of speeds, got {self.kb_own_speeds!r}")
        for s in self.kb_own_speeds:
            v.positive("kb_own_speeds", s)
        v.non_negative("kb_exponent", self.kb_exponent)
        if self.r_max is not None:
            v.finite("r_max", self.r_max)
        v.optional_positive("kb_max", self.kb_max)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (tuples become lists)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ThresholdInputs:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        if not isinstance(d, Mapping):
            raise InvalidValueError(f"ThresholdInputs: expected a mapping of field → value, got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(map(str, set(d) - known))  # str: a non-string key (1) is unknown too
        if unknown:
            raise InvalidValueError(f"{unknown[0]}: unknown ThresholdInputs field")
        kw: dict[str, Any] = dict(d)
        intruder = {f.name for f in dataclasses.fields(IntruderClass)}
        for k in ("uav", "ga"):
            if k in kw and isinstance(kw[k], Mapping):
                if set(kw[k]) != intruder:
                    raise InvalidValueError(f"{k}: expected the keys {', '.join(sorted(intruder))}, got {sorted(map(str, kw[k]))}")
                kw[k] = IntruderClass(**kw[k])
        for k in ("own_speed", "size_sweep", "alpha_grid", "beta_grid", "kb_alpha_grid", "kb_beta_grid", "kb_own_speeds"):
            if k in kw and isinstance(kw[k], list | tuple):  # anything else is left to validate() to refuse
                kw[k] = tuple(kw[k])
        return cls(**kw)


@dataclass(frozen=True)
class Thresholds(Mapping[str, float]):
    """Result of :func:`derive_thresholds`: a read-only mapping symbol → value (``data``).

    ``equations[key]`` names the equation (or section) of each value, ``descriptions[key]`` says what it
    is; ``inputs`` are the :class:`ThresholdInputs` used.
    """

    data: dict[str, float]
    equations: dict[str, str]
    descriptions: dict[str, str]
    inputs: ThresholdInputs

    def __getitem__(self, key: str) -> float:
        return self.data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.data)

    def __len__(self) -> int:
        return len(self.data)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict: ``{"inputs": ..., "values": ..., "equations": ..., "descriptions": ...}``."""
        return {
            "inputs": self.inputs.to_dict(),
            "values": dict(self.data),
            "equations": dict(self.equations),
            "descriptions": dict(self.descriptions),
        }

    def to_json(self, **kwargs: Any) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), **kwargs)

    def table(self) -> str:
        """A fixed-width text table: symbol, value, equation, description."""
        w = max(len(k) for k in self.data)
        lines = [f"{'symbol':<{w}}  {'value':>12}  {'equation':<16}  description"]
        for k, val in self.data.items():
            lines.append(f"{k:<{w}}  {val:>12.6g}  {self.equations[k]:<16}  {self.descriptions[k]}")
        return "\n".join(lines)


def derive_thresholds(inputs: ThresholdInputs | None = None) -> Thresholds:
    """Run the threshold selection of Section V (steps 1–6 of Section II).

    Parameters
    ----------
    inputs : ThresholdInputs, optional
        The inputs; the paper's by default.

    Returns
    -------
    Thresholds
        Every intermediate keyed by the paper's symbol (``t_Cdec_UAV``, ``S_LIM0``, ``min_sqrt_kfRV0``,
        ``max_r``, ``k_b_max``, ``x_LIM_orig_min``, ``M_max``, ``t_xdel``, ``CPA_NC_min``, ...).

    Examples
    --------
    >>> th = derive_thresholds()
    >>> round(th["t_Cdec_UAV"], 1), round(th["t_Cdec_GA"], 1), th["S_LIM0"]
    (4.3, 5.6, 0.51)
    >>> round(th["min_sqrt_kfRV0"], 4), int(th["M_max"])
    (2.1822, 2)
    """
    inp = ThresholdInputs() if inputs is None else inputs
    if not isinstance(inp, ThresholdInputs):
        raise InvalidValueError(f"inputs: expected ThresholdInputs, got {type(inp).__name__}")
    inp.validate()
    items = _core.derive_thresholds(
        focal_px=float(inp.focal_px),
        dt=float(inp.dt),
        own_speed=(float(inp.own_speed[0]), float(inp.own_speed[1])),
        size_sweep=tuple(float(x) for x in inp.size_sweep),
        uav=(float(inp.uav.size_min), None if inp.uav.speed_max is None else float(inp.uav.speed_max), float(inp.uav.separation)),
        ga=(float(inp.ga.size_min), None if inp.ga.speed_max is None else float(inp.ga.speed_max), float(inp.ga.separation)),
        turn_time=float(inp.turn_time),
        t_cdec_round=float(inp.t_cdec_round),
        s_lim0_round=float(inp.s_lim0_round),
        cpa_c=float(inp.cpa_c),
        cpa_c_modified=float(inp.cpa_c_modified),
        horizon=int(inp.horizon),
        t_xdel_t0=float(inp.t_xdel_t0),
        alpha_grid=tuple(float(x) for x in inp.alpha_grid),
        beta_grid=tuple(float(x) for x in inp.beta_grid),
        kb_alpha_grid=tuple(float(x) for x in inp.kb_alpha_grid),
        kb_beta_grid=tuple(float(x) for x in inp.kb_beta_grid),
        kb_own_speeds=[float(x) for x in inp.kb_own_speeds],
        kb_exponent=float(inp.kb_exponent),
        r_max=None if inp.r_max is None else float(inp.r_max),
        kb_max=None if inp.kb_max is None else float(inp.kb_max),
    )
    bad = [(k, val) for k, val, _, _ in items if not math.isfinite(val)]
    if bad:  # finite but extreme inputs (cpa_c=1e308) overflowed
        raise InvalidValueError(
            f"inputs: {bad[0][0]} = {bad[0][1]} is not finite; an input is too large or too small"
        )
    return Thresholds(
        data={k: val for k, val, _, _ in items},
        equations={k: e for k, _, e, _ in items},
        descriptions={k: d for k, _, _, d in items},
        inputs=inp,
    )


#: Intruder sizes of Table I [m].
TABLE1_SIZES = (1.2, 5.0, 10.0, 20.0, 40.0, 60.0)


def table1_speeds(
    sizes: tuple[float, ...] = TABLE1_SIZES,
    *,
    own_speeds: tuple[float, float, float] = (17.0, 20.0, 23.0),
    small_size: float = 1.2,
    size_for: Mapping[float, float] | None = None,
) -> dict[float, tuple[float, float, float]]:
    """The speed columns of Table I: ``(V_min, V_mid, V_max)`` from the size–speed curves (eq. (4)–(5)).

    The R = 1.2 m row of Table I uses the own speeds 17/20/23 m/s instead (``small_size``), and its
    R = 10 m row matches the curves at R = 9 m (``size_for`` defaults to ``{10.0: 9.0}``, the curves at
    R = 10 give 39/72/147 m/s).

    Parameters
    ----------
    sizes : tuple of float
        Intruder sizes [m].
    own_speeds : (float, float, float)
        Speeds of the ``small_size`` row.
    small_size : float
        Size whose row uses ``own_speeds``.
    size_for : mapping, optional
        Size at which each row's curves are evaluated.

    Returns
    -------
    dict
        size → (V_min, V_mid, V_max) [m/s], unrounded.

    Examples
    --------
    >>> {r: tuple(round(s) for s in v) for r, v in table1_speeds((5.0, 40.0)).items()}
    {5.0: (10, 25, 40), 40.0: (133, 222, 265)}
    """
    mapping = {10.0: 9.0} if size_for is None else dict(size_for)
    out: dict[float, tuple[float, float, float]] = {}
    for r in sizes:
        rr = v.positive("sizes", r)
        if math.isclose(rr, small_size):
            out[r] = (float(own_speeds[0]), float(own_speeds[1]), float(own_speeds[2]))
        else:
            out[r] = tuple(speed_bounds(float(mapping.get(rr, rr))))  # type: ignore[assignment]
    return out


def _interval_from_printed(printed: float, decimals: int, *, truncated: bool) -> tuple[float, float]:
    half = 0.5 * 10.0**-decimals
    if truncated:
        return (printed, printed + 2 * half)
    return (printed - half, printed + half)


def focal_length_from_printed(inputs: ThresholdInputs | None = None) -> dict[str, tuple[float, float]]:
    """Show that f = 600 px follows from the printed numbers (f itself is not printed).

    ``S_LIM0 = f min(R_V0) / t_Cdec²`` (printed 0.51 UAV, 1.51 GA, truncated to two decimals) and
    ``min √(k f R_V0) = 2.1822`` (rounded to four decimals) each bound ``f`` to an interval; the
    intersection contains 600 and no other round value.

    Returns
    -------
    dict
        ``{"S_LIM0_UAV": (lo, hi), "S_LIM0_GA": (lo, hi), "min_sqrt_kfRV0": (lo, hi),
        "intersection": (lo, hi)}`` in px.
    """
    base = ThresholdInputs() if inputs is None else inputs
    th = derive_thresholds(dataclasses.replace(base, focal_px=1.0, s_lim0_round=0.0, r_max=0.0))
    res: dict[str, tuple[float, float]] = {}
    # with f = 1 the derived quantities are per unit focal length
    lo, hi = _interval_from_printed(0.51, 2, truncated=True)
    res["S_LIM0_UAV"] = (lo / th["S_LIM0_UAV"], hi / th["S_LIM0_UAV"])
    lo, hi = _interval_from_printed(1.51, 2, truncated=True)
    res["S_LIM0_GA"] = (lo / th["S_LIM0_GA"], hi / th["S_LIM0_GA"])
    lo, hi = _interval_from_printed(2.1822, 4, truncated=False)
    k1 = th["min_sqrt_kfRV0"] ** 2  # = min(k R_V0) at f = 1
    res["min_sqrt_kfRV0"] = (lo * lo / k1, hi * hi / k1)
    res["intersection"] = (max(r[0] for r in res.values()), min(r[1] for r in res.values()))
    return res
