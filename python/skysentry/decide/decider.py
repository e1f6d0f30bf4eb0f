"""Rate estimation and the streaming collision decision of Bauer et al. (seed 001).

:class:`RateEstimator` is the moving-horizon quadratic fit of Section V; :class:`Decider` turns the
image parameters ``t, x, y, S_x, S_y`` into collision (C) / non-collision (NC) decisions with the
thresholds of Section V; :func:`decide_track` runs it over a whole track. The work is done in the
Rust core (``crates/skysentry-core/src/decide``); see ``docs/decision.md`` for the logic.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from .._io import atomic_open
from ..errors import InvalidValueError, ShapeError
from . import _validate as v

__all__ = [
    "STATE_NAMES",
    "DecisionConfig",
    "DecisionStep",
    "DecisionTimeline",
    "Decider",
    "RateEstimator",
    "decide_track",
]

#: Names of the decision states (codes 0, 1, 2 of :attr:`DecisionTimeline.state`).
STATE_NAMES = ("undecided", "collision", "non-collision")
X_LIM_RULES = ("modified", "original", "fixed")
SIZE_RULES = ("either", "both")
#: Size rates of the size rule: the image rates (the paper, default), perspective-corrected, or the
#: smaller of the two.
SIZE_RATES = ("image", "perspective", "min")


def _default_sqrt_kfrv0_min(focal_px: float) -> float:
    # min √(k f R_V0) of Section V: R = 0.5 m, V_o + V_i = 23 + 40 m/s, k = 1 (see derive_thresholds)
    return math.sqrt(focal_px * 0.5 / (23.0 + 40.0))


@dataclass(frozen=True)
class DecisionConfig:
    """Configuration of the :class:`Decider` (mirrors the Rust ``DecisionConfig``).

    Defaults are the values of the paper's Section VI campaign: the modified rule with CPA_C = 20.

    Parameters
    ----------
    focal_px : float
        Focal length [px] (600).
    horizon : int
        Fit horizon N [samples] (20).
    s_lim0 : float
        Size-rate limit for ``k_b = 1`` [px/s] (0.51).
    sqrt_kfrv0_min : float or None
        ``min √(k f R_V0)`` (None: ``√(focal_px · 0.5/63)`` = 2.1822 at 600 px).
    x_lim_rule : {'modified', 'original', 'fixed'}
        ``'modified'``: ``x_LIM = CPA_C (√(k_b S_LIM0) + 1/(√k_b min√(f R_V0)))²``;
        ``'original'``: corrected eq. (10) with ``r_max``; ``'fixed'``: ``x_lim``.
    cpa_c : float
        CPA_C of the rule (20).
    r_max : float or None
        ``max(r)`` of eq. (9) (required by ``'original'``; the paper prints 0.766).
    x_lim : float or None
        Fixed position-rate limit [px/s] (required by ``'fixed'``).
    kb_exponent : float
        Exponent of eq. (7) (0.8).
    use_kb : bool
        Scale the limits with ``k_b`` of the measured angles (True).
    fixed_s_lim : float or None
        Fixed size-rate limit [px/s] replacing ``k_b S_LIM0``.
    size_rule : {'either', 'both'}
        C needs ``dS_x/dt`` or (``'both'``: and) ``dS_y/dt`` above ``S_LIM``.
    max_gap : float or None
        Reset the rate windows after a time gap longer than this [s] (None: never).
    size_rates : {'image', 'perspective', 'min'}
        ``'image'`` (default): the size rule compares ``Ṡ`` with ``S_LIM``, as the paper.
        ``'perspective'``: it compares ``Ṡ + S c``, the rate of the intruder's angular extent in
        pixels at its present image position (c = d/dt of the log of the pixel-to-angle factor,
        ``skysentry-core`` ``decide::perspective``; docs/decision.md); equal to ``Ṡ`` on the image
        centre and whenever the line of sight is fixed (a collision course). ``'min'``: the smaller of
        the two per axis — the growth must exceed ``S_LIM`` under both models of the intruder's extent,
        eq. (1)'s plate facing the camera and its bounding sphere (a real body's box lies between).
    """

    focal_px: float = 600.0
    horizon: int = 20
    s_lim0: float = 0.51
    sqrt_kfrv0_min: float | None = None
    x_lim_rule: str = "modified"
    cpa_c: float = 20.0
    r_max: float | None = None
    x_lim: float | None = None
    kb_exponent: float = 0.8
    use_kb: bool = True
    fixed_s_lim: float | None = None
    size_rule: str = "either"
    max_gap: float | None = None
    size_rates: str = "image"

    def validate(self) -> None:
        """Raise :class:`~skysentry.errors.InvalidValueError` naming the first bad field."""
        v.positive("focal_px", self.focal_px)
        v.horizon("horizon", self.horizon)
        v.positive("s_lim0", self.s_lim0)
        v.optional_positive("sqrt_kfrv0_min", self.sqrt_kfrv0_min)
        v.choice("x_lim_rule", self.x_lim_rule, X_LIM_RULES)
        v.positive("cpa_c", self.cpa_c)
        if self.x_lim_rule == "original":
            if self.r_max is None:
                raise InvalidValueError("r_max: required by x_lim_rule='original'")
            v.finite("r_max", self.r_max)
        if self.x_lim_rule == "fixed":
            if self.x_lim is None:
                raise InvalidValueError("x_lim: required by x_lim_rule='fixed'")
            v.positive("x_lim", self.x_lim)
        v.non_negative("kb_exponent", self.kb_exponent)
        if not isinstance(self.use_kb, bool):
            raise InvalidValueError(f"use_kb: expected a bool, got {type(self.use_kb).__name__}")
        v.optional_positive("fixed_s_lim", self.fixed_s_lim)
        v.choice("size_rule", self.size_rule, SIZE_RULES)
        v.optional_positive("max_gap", self.max_gap)
        v.choice("size_rates", self.size_rates, SIZE_RATES)

    def resolved_sqrt_kfrv0_min(self) -> float:
        """``sqrt_kfrv0_min`` or its default for ``focal_px``."""
        if self.sqrt_kfrv0_min is not None:
            return float(self.sqrt_kfrv0_min)
        return _default_sqrt_kfrv0_min(float(self.focal_px))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DecisionConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        if not isinstance(d, Mapping):
            raise InvalidValueError(f"DecisionConfig: expected a mapping of field → value, got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(map(str, set(d) - known))  # str: a non-string key (1) is unknown too
        if unknown:
            raise InvalidValueError(f"{unknown[0]}: unknown DecisionConfig field")
        return cls(**dict(d))

    @classmethod
    def from_thresholds(cls, thresholds: Mapping[str, float], *, rule: str = "modified", **kw: Any) -> DecisionConfig:
        """Build from a :func:`~skysentry.decide.derive_thresholds` result.

        ``rule='modified'`` takes CPA_C of the modified rule, ``'original'`` CPA_C and ``max r`` of eq. (10).
        """
        rule = v.choice("rule", rule, ("modified", "original"))
        if not isinstance(thresholds, Mapping):  # None was a TypeError, {} a KeyError
            raise InvalidValueError(
                f"thresholds: expected a derive_thresholds() result, got {type(thresholds).__name__}"
            )
        need = ("S_LIM0", "min_sqrt_kfRV0") + (("max_r",) if rule == "original" else ())
        if missing := [k for k in need if k not in thresholds]:
            raise InvalidValueError(f"thresholds: missing {', '.join(missing)}")
        inp = getattr(thresholds, "inputs", None)
        base: dict[str, Any] = {
            "s_lim0": v.finite("thresholds['S_LIM0']", thresholds["S_LIM0"]),
            "sqrt_kfrv0_min": v.finite("thresholds['min_sqrt_kfRV0']", thresholds["min_sqrt_kfRV0"]),
            "x_lim_rule": rule,
        }
        if inp is not None:
            base["focal_px"] = float(inp.focal_px)
            base["horizon"] = int(inp.horizon)
            base["kb_exponent"] = float(inp.kb_exponent)
            base["cpa_c"] = float(inp.cpa_c_modified if rule == "modified" else inp.cpa_c)
        if rule == "original":
            base["r_max"] = v.finite("thresholds['max_r']", thresholds["max_r"])
        return cls.from_dict({**base, **kw})  # an unknown keyword was a TypeError from __init__


@dataclass(frozen=True)
class DecisionStep:
    """What the decider knows after one sample (see the Rust ``DecisionStep``)."""

    t: float
    #: ``(dx/dt, dy/dt, dS_x/dt, dS_y/dt)`` [px/s], None before N samples.
    rates: tuple[float, float, float, float] | None
    #: The size rates compared with ``S_LIM`` (``rates[2:]`` with ``size_rates='image'``).
    decision_size_rates: tuple[float, float] | None
    k_b: float
    s_lim: float
    x_lim: float
    #: ``S_x/(dS_x/dt)`` [s] when the size grows.
    t_tc: float | None
    #: ``(CPA_x, CPA_y)`` of eq. (3) when both sizes grow.
    cpa: tuple[float, float] | None
    state: str
    first_decision: tuple[float, str] | None


class RateEstimator:
    """Streaming moving-horizon least-squares quadratic rate estimator (Section V).

    Fits ``x_f = a2 s² + a1 s + a0`` to the last ``horizon`` samples and returns ``2 a2 s_i + a1`` at
    the newest one. Time stamps must increase strictly and may be irregular; a gap longer than
    ``max_gap`` restarts the window.

    Parameters
    ----------
    horizon : int
        N >= 3.
    max_gap : float, optional
        Gap [s] after which the window resets.

    Examples
    --------
    >>> est = RateEstimator(3)
    >>> [None if r is None else round(r, 9) for r in (est.push(t, t * t) for t in (0.0, 1.0, 2.0))]
    [None, None, 4.0]
    """

    def __init__(self, horizon: int, *, max_gap: float | None = None) -> None:
        n = v.horizon("horizon", horizon)
        g = v.optional_positive("max_gap", max_gap)
        self._inner = _core.QuadraticRate(n, g)
        self._last: float | None = None

    @property
    def horizon(self) -> int:
        return int(self._inner.horizon)

    @property
    def max_gap(self) -> float | None:
        return self._inner.max_gap

    def __len__(self) -> int:
        return len(self._inner)

    def push(self, t: float, value: float) -> float | None:
        """Add one sample; the rate at ``t`` once ``horizon`` samples are in the window."""
        tt = v.finite("t", t)
        vv = v.finite("value", value)
        if self._last is not None and tt <= self._last:
            raise InvalidValueError(f"t: time must be strictly increasing, got {tt} after {self._last}")
        r = self._inner.push(tt, vv)
        self._last = tt
        return r

    def push_many(self, t: Any, value: Any) -> np.ndarray:
        """Add many samples; the rates (NaN while the window is not full)."""
        ta = v.array1d("t", t)
        va = v.array1d("value", value)
        if ta.size != va.size:
            raise ShapeError(f"value: length {va.size} differs from t's length {ta.size}")
        if ta.size:
            prev = np.concatenate([[-np.inf if self._last is None else self._last], ta[:-1]])
            bad = ta <= prev
            if bad.any():
                i = int(np.argmax(bad))
                raise InvalidValueError(f"t: time must be strictly increasing, got {ta[i]} at index {i}")
        out = self._inner.push_many(ta, va)
        if ta.size:
            self._last = float(ta[-1])
        return out

    def reset(self) -> None:
        """Forget every sample."""
        self._inner.reset()
        self._last = None


@dataclass(frozen=True)
class DecisionTimeline:
    """Decision timeline of a track: one row per sample (columnar, numpy arrays).

    Columns: ``t, x, y, sx, sy`` (input), ``dx, dy, dsx, dsy`` (rates, NaN before N samples),
    ``dsx_decision, dsy_decision`` (the size rates compared with ``S_LIM``), ``k_b``,
    ``s_lim``, ``x_lim``, ``t_tc``, ``cpa_x``, ``cpa_y`` (NaN where undefined) and ``state``
    (0/1/2 = undecided/collision/non-collision). ``first_decision`` is ``(t, state)`` or None.
    """

    columns: dict[str, np.ndarray]
    first_decision: tuple[float, str] | None
    config: DecisionConfig

    COLUMN_ORDER = (
        "t", "x", "y", "sx", "sy", "dx", "dy", "dsx", "dsy", "dsx_decision", "dsy_decision", "k_b", "s_lim", "x_lim", "t_tc", "cpa_x", "cpa_y", "state",
    )

    def __len__(self) -> int:
        return int(self.columns["t"].size)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def state_names(self) -> list[str]:
        """The state of every row as a name."""
        return [STATE_NAMES[int(s)] for s in self.columns["state"]]

    def rows(self) -> list[dict[str, Any]]:
        """One dict per sample."""
        names = self.state_names
        out = []
        for i in range(len(self)):
            row: dict[str, Any] = {k: float(self.columns[k][i]) for k in self.COLUMN_ORDER if k != "state"}
            row["state"] = names[i]
            out.append(row)
        return out

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the timeline as CSV (atomically: a failure leaves no file)."""
        names = self.state_names
        with atomic_open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.COLUMN_ORDER)
            for i in range(len(self)):
                # a quantity not yet defined (before the fit has N samples) is an empty cell, not "nan"
                vals = (float(self.columns[k][i]) for k in self.COLUMN_ORDER[:-1])
                w.writerow([repr(v) if math.isfinite(v) else "" for v in vals] + [names[i]])
        cfg_path = os.fspath(path) + ".config.json"
        with atomic_open(cfg_path, "w") as fh:
            json.dump({"decision_config": self.config.to_dict(), "first_decision": self.first_decision}, fh, indent=2)


def _native(cfg: DecisionConfig) -> Any:
    inner = _core.Decider(
        focal_px=float(cfg.focal_px),
        horizon=int(cfg.horizon),
        s_lim0=float(cfg.s_lim0),
        sqrt_kfrv0_min=cfg.resolved_sqrt_kfrv0_min(),
        x_lim_rule=cfg.x_lim_rule,
        cpa_c=float(cfg.cpa_c),
        r_max=None if cfg.r_max is None else float(cfg.r_max),
        x_lim=None if cfg.x_lim is None else float(cfg.x_lim),
        kb_exponent=float(cfg.kb_exponent),
        use_kb=bool(cfg.use_kb),
        fixed_s_lim=None if cfg.fixed_s_lim is None else float(cfg.fixed_s_lim),
        size_rule=cfg.size_rule,
        max_gap=None if cfg.max_gap is None else float(cfg.max_gap),
        size_rates=cfg.size_rates,
    )
    # finite but extreme fields whose limits overflow (s_lim0=1e308, sqrt_kfrv0_min=5e-324) gave
    # x_LIM = inf at every step: NC could never be declared
    for what, limit in (("x_LIM", inner.x_lim), ("S_LIM", inner.s_lim)):
        if not math.isfinite(limit(1.0)):
            raise InvalidValueError(
                f"config: {what}(k_b = 1) = {limit(1.0)} is not finite "
                "(s_lim0, sqrt_kfrv0_min or cpa_c too large or too small)"
            )
    return inner


def _finite_result(args: str, what: str, value: float) -> float:
    """``value`` as a float, or :class:`InvalidValueError` naming ``args`` when it is not finite: finite
    but extreme inputs (``x_lim(1e308)``, ``x_lim(5e-324)``) overflowed to inf."""
    out = float(value)
    if not math.isfinite(out):
        raise InvalidValueError(f"{args}: {what} = {out} is not finite (too large or too small)")
    return out


def _check_rates(cols: dict[str, np.ndarray], horizon: int, max_gap: float | None) -> None:
    """Refuse a timeline whose rate fit failed where its window was full: time stamps too close together
    (1e-300 s apart) or too large, or values too large, make the fit singular and its rates NaN —
    silently, for the whole track. Names the argument: the fit of each input alone tells which."""
    t = cols["t"]
    starts = np.zeros(t.size, np.int64)  # index of the first sample of each row's window segment
    if max_gap is not None and t.size > 1:
        cut = np.flatnonzero(np.diff(t) > max_gap) + 1
        starts[cut] = cut
        starts = np.maximum.accumulate(starts)
    full = np.arange(t.size) - starts + 1 >= horizon
    rates = np.stack([cols[k] for k in ("dx", "dy", "dsx", "dsy")])
    bad = full & ~np.isfinite(rates).all(axis=0)
    if not bad.any():
        return
    i = int(np.argmax(bad))
    j = i - horizon + 1
    for name in ("t", "x", "y", "sx", "sy"):
        values = np.zeros_like(t) if name == "t" else cols[name]
        if not np.isfinite(_core.QuadraticRate(horizon, max_gap).push_many(t, values)[i]):
            if name == "t":
                raise InvalidValueError(
                    f"t: the rate fit of the {horizon} samples at t = {float(t[j])!r} … {float(t[i])!r} (index {j}–{i}) is "
                    "singular: time stamps too close together or too large"
                )
            raise InvalidValueError(
                f"{name}: the rate fit of the {horizon} samples at index {j}–{i} is singular: values too large"
            )
    raise InvalidValueError(f"t: the rate fit of the {horizon} samples at index {j}–{i} is not finite")


class Decider:
    """Streaming collision / non-collision decider (Sections II, V, VII).

    NC when a position rate leaves ``±x_LIM`` (even if the size rates exceed too), C when the position
    rates stay within ``±x_LIM`` and the size rate exceeds ``S_LIM = k_b S_LIM0``, undecided otherwise.
    The first decision is latched in ``first_decision``.

    Parameters
    ----------
    config : DecisionConfig, optional
        The configuration (paper defaults).

    Examples
    --------
    >>> d = Decider()
    >>> d.step(0.0, 0.0, 0.0, 2.0, 2.0).state
    'undecided'
    """

    def __init__(self, config: DecisionConfig | None = None) -> None:
        cfg = DecisionConfig() if config is None else config
        if not isinstance(cfg, DecisionConfig):
            raise InvalidValueError(f"config: expected DecisionConfig, got {type(cfg).__name__}")
        cfg.validate()
        self.config = cfg
        self._inner = _native(cfg)
        self._last: float | None = None

    def step(self, t: float, x: float, y: float, sx: float, sy: float) -> DecisionStep:
        """Process one sample (time [s], centroid [px] relative to the principal point, sizes [px])."""
        tt = v.finite("t", t)
        xx, yy = v.finite("x", x), v.finite("y", y)
        sxx, syy = v.positive("sx", sx), v.positive("sy", sy)
        if self._last is not None and tt <= self._last:
            raise InvalidValueError(f"t: time must be strictly increasing, got {tt} after {self._last}")
        d = self._inner.step(tt, xx, yy, sxx, syy)
        self._last = tt
        return DecisionStep(**d)

    @property
    def first_decision(self) -> tuple[float, str] | None:
        return self._inner.first_decision

    def x_lim(self, k_b: float) -> float:
        """``x_LIM(k_b)`` of this configuration."""
        kb = v.positive("k_b", k_b)
        return _finite_result("k_b", f"x_LIM({kb!r})", self._inner.x_lim(kb))

    def s_lim(self, k_b: float) -> float:
        """``S_LIM(k_b)`` of this configuration."""
        kb = v.positive("k_b", k_b)
        return _finite_result("k_b", f"S_LIM({kb!r})", self._inner.s_lim(kb))

    def k_b(self, x: float, y: float) -> float:
        """``k_b`` of eq. (7) at image position ``(x, y)``."""
        xx, yy = v.finite("x", x), v.finite("y", y)
        return _finite_result("x, y", f"k_b({xx!r}, {yy!r})", self._inner.k_b(xx, yy))

    def reset(self) -> None:
        """Forget all samples and the latched decision."""
        self._inner.reset()
        self._last = None


def decide_track(
    t: Any, x: Any, y: Any, sx: Any, sy: Any, *, config: DecisionConfig | None = None
) -> DecisionTimeline:
    """Run the decision over a whole track.

    Parameters
    ----------
    t, x, y, sx, sy : array_like
        Time [s] (strictly increasing), centroid [px] relative to the principal point, image sizes
        [px] (> 0); equal-length 1-D.
    config : DecisionConfig, optional
        Decision configuration (paper defaults).

    Returns
    -------
    DecisionTimeline

    Examples
    --------
    >>> import numpy as np
    >>> s = np.arange(0.0, 19.8, 0.07); z = 63.0 * (20.0 - s)
    >>> tl = decide_track(s, 0 * s, 0 * s, 600 / z, 600 / z)
    >>> tl.first_decision[1]
    'collision'
    """
    cfg = DecisionConfig() if config is None else config
    if not isinstance(cfg, DecisionConfig):
        raise InvalidValueError(f"config: expected DecisionConfig, got {type(cfg).__name__}")
    cfg.validate()
    ta, xa, ya, sxa, sya = v.track(t, x, y, sx, sy, horizon_n=int(cfg.horizon))
    res = _native(cfg).run(ta, xa, ya, sxa, sya)
    cols = {"t": ta, "x": xa, "y": ya, "sx": sxa, "sy": sya}
    for k in ("dx", "dy", "dsx", "dsy", "dsx_decision", "dsy_decision", "k_b", "s_lim", "x_lim", "t_tc", "cpa_x", "cpa_y", "state"):
        cols[k] = np.asarray(res[k])
    _check_rates(cols, int(cfg.horizon), None if cfg.max_gap is None else float(cfg.max_gap))
    return DecisionTimeline(columns=cols, first_decision=res["first_decision"], config=cfg)
