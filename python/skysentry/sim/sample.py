"""Statistical encounters beyond the Table I grid: ``skysentry campaign sample --n N --seed S``.

Each encounter is drawn independently from documented distributions (one ``numpy`` generator seeded with
``seed``; encounter ``i`` also gets its own simulator seed for the sampling phase):

* intruder size R [m]: log-uniform on [``r_min``, ``r_max``] (default 1.2–60 m, Table I's range), and its
  speed V_i uniform between the Section III size–speed bounds V_min(R), V_max(R) (eq. (4)–(5), Fig. 2:
  the intruder class follows from the size–speed curves — UAVs 10–40 m/s below 7 m, GA and transport
  aircraft above);
* heading: horizontal direction angle β uniform on [−``beta_max``, ``beta_max``] (default ±90°) and
  vertical angle α uniform on [−``alpha_max``, ``alpha_max``] (default ±30°), Section IV's geometry;
* miss distance D_a [m] uniform on [0, ``miss_max_m``] (default 600 m ≈ the 2000 ft well-clear radius;
  the simulator's CPA is D_a / R) in the direction τ uniform on [−180°, 180°) of the image plane, so the
  vertical offset at the CPA is D_a sin τ;
* own airspeed V_o uniform on [``own_speed_min``, ``own_speed_max``] (default 17–23 m/s, the cruise range).

The encounters run on the Table I campaign's machinery (:mod:`skysentry.sim.campaign`: batches on local
spawned workers or a Dask scheduler, atomic Parquet parts, resume by skipping finished parts, the same
per-encounter columns plus ``own_speed_mps`` and ``miss_m``). ``summary.md`` gives the risk ratio,
induced-NMAC rate, LoWC ratio and alert rate with 95 % intervals (:mod:`skysentry.sim.safety`) overall
and per intruder class.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import atomic_open, progress
from ..errors import InvalidValueError
from .campaign import (
    _check_avoidance,
    _part_path,
    _prepare_out,
    _run_dask,
    _run_local,
    _schema,
    _write_part,
    load_results,
    run_batch,
    variant_settings,
)
from .core import AvoidanceConfig, CameraConfig, EncounterConfig
from .safety import safety_metrics, write_safety

__all__ = ["SampleConfig", "draw_encounters", "run_sample", "sample_summary_markdown", "write_sample_summary"]

#: Intruder classes of the summary (by size R [m]).
CLASSES = (("UAV, R < 7 m", 0.0, 7.0), ("GA, 7 <= R < 20 m", 7.0, 20.0), ("large, R >= 20 m", 20.0, math.inf))


@dataclass(frozen=True, kw_only=True)
class SampleConfig:
    """A statistical encounter set (saved as ``campaign.json`` beside its results)."""

    n: int = 1000
    seed: int = 0
    r_min: float = 1.2
    r_max: float = 60.0
    beta_max_deg: float = 90.0
    alpha_max_deg: float = 30.0
    miss_max_m: float = 600.0
    own_speed_min: float = 17.0
    own_speed_max: float = 23.0
    avoidance: str = "safe"
    both_equipped: bool = False
    batch_size: int = 200
    variant: str = "perspective"

    def __post_init__(self) -> None:
        if not isinstance(self.n, int) or isinstance(self.n, bool) or not 1 <= self.n <= 10_000_000:
            raise InvalidValueError(f"n: must be an integer in [1, 10000000], got {self.n!r}")
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise InvalidValueError(f"seed: must be a non-negative integer, got {self.seed!r}")
        if not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise InvalidValueError(f"batch_size: must be a positive integer, got {self.batch_size!r}")
        for name in ("r_min", "r_max", "beta_max_deg", "alpha_max_deg", "miss_max_m", "own_speed_min", "own_speed_max"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(v):
                raise InvalidValueError(f"{name}: must be a finite number, got {v!r}")
        if not 0 < self.r_min <= self.r_max <= 70:
            raise InvalidValueError(f"r_min, r_max: need 0 < r_min <= r_max <= 70 m, got {self.r_min}, {self.r_max}")
        if not 0 <= self.beta_max_deg <= 90:
            raise InvalidValueError(f"beta_max_deg: must be in [0, 90], got {self.beta_max_deg}")
        if not 0 <= self.alpha_max_deg <= 60:
            raise InvalidValueError(f"alpha_max_deg: must be in [0, 60], got {self.alpha_max_deg}")
        if not 0 <= self.miss_max_m <= 5000:
            raise InvalidValueError(f"miss_max_m: must be in [0, 5000] m, got {self.miss_max_m}")
        if not 10 <= self.own_speed_min <= self.own_speed_max <= 30:
            raise InvalidValueError(
                f"own_speed_min, own_speed_max: need 10 <= min <= max <= 30 m/s, got {self.own_speed_min}, "
                f"{self.own_speed_max}"
            )
        _check_avoidance(self.avoidance)
        variant_settings(self.variant)
        if not isinstance(self.both_equipped, bool):
            raise InvalidValueError(f"both_equipped: must be true or false, got {self.both_equipped!r}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SampleConfig:
        """From the JSON form; a configuration saved before ``variant`` existed flew the paper's camera
        and decision, so it reads as ``variant = 'paper'``."""
        if not isinstance(d, Mapping):
            raise InvalidValueError(f"sample config: expected a mapping of parameter → value, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(map(str, set(d) - names))  # str: a non-string key (1) is unknown too
        if unknown:
            raise InvalidValueError(f"sample config: unknown parameter(s) {', '.join(unknown)}")
        return cls(**{"variant": "paper", **dict(d)})

    def fingerprint(self) -> str:
        """Hash of the configuration (a resumed run must match it). ``variant = 'paper'`` is left out, so
        a sample saved before the field existed (it flew the paper's camera) still resumes."""
        d = self.to_dict()
        if d["variant"] == "paper":
            del d["variant"]
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def draw_encounters(cfg: SampleConfig) -> dict[str, Any]:
    """The drawn parameters of all ``cfg.n`` encounters as numpy arrays (see the module docstring)."""
    import numpy as np

    from ..decide import speed_bounds

    rng = np.random.default_rng(cfg.seed)
    n = cfg.n
    r = np.exp(rng.uniform(math.log(cfg.r_min), math.log(cfg.r_max), n))
    u = rng.uniform(0.0, 1.0, n)
    bounds = np.array([speed_bounds(float(x))[::2] for x in r])  # (V_min, V_max)
    vi = bounds[:, 0] + u * (bounds[:, 1] - bounds[:, 0])
    beta = rng.uniform(-cfg.beta_max_deg, cfg.beta_max_deg, n)
    alpha = rng.uniform(-cfg.alpha_max_deg, cfg.alpha_max_deg, n)
    miss = rng.uniform(0.0, cfg.miss_max_m, n)
    tau = rng.uniform(-180.0, 180.0, n)
    vo = rng.uniform(cfg.own_speed_min, cfg.own_speed_max, n)
    seeds = rng.integers(0, 2**63, n, dtype=np.int64).astype(np.uint64)
    return {"R_m": r, "V_i_mps": vi, "beta_h_deg": beta, "alpha_v_deg": alpha, "miss_m": miss, "tau_deg": tau,
            "own_speed_mps": vo, "seed": seeds}  # fmt: skip


def _points(cfg: SampleConfig, lo: int, hi: int, d: Mapping[str, Any]) -> list[dict[str, Any]]:
    pts = []
    avoid = AvoidanceConfig(profile=cfg.avoidance)
    camera, shape, decision = variant_settings(cfg.variant)
    for i in range(lo, hi):
        r = float(d["R_m"][i])
        enc = EncounterConfig(
            own_speed=float(d["own_speed_mps"][i]),
            intruder_size=r,
            intruder_speed=float(d["V_i_mps"][i]),
            cpa=float(d["miss_m"][i]) / r,
            beta_h_deg=float(d["beta_h_deg"][i]),
            alpha_v_deg=float(d["alpha_v_deg"][i]),
            tau_deg=float(d["tau_deg"][i]),
            seed=int(d["seed"][i]),
            avoidance=avoid,
            both_equipped=cfg.both_equipped,
            camera=CameraConfig(**camera),
            intruder_shape=shape,
            decision=decision,
        )
        pts.append(
            {
                "index": i, "R_m": r, "V_i_mps": enc.intruder_speed, "cpa": enc.cpa, "beta_h_deg": enc.beta_h_deg,
                "alpha_v_deg": enc.alpha_v_deg, "tau_deg": enc.tau_deg, "seed": enc.seed,
                "own_speed_mps": enc.own_speed, "miss_m": float(d["miss_m"][i]), "config_json": enc.to_json(),
            }
        )  # fmt: skip
    return pts


def _sample_schema() -> Any:
    import pyarrow as pa

    base = _schema()
    return pa.schema([*base, pa.field("own_speed_mps", pa.float64()), pa.field("miss_m", pa.float64())])


def run_sample(
    cfg: SampleConfig,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    show_progress: bool | None = None,
    limit_batches: int | None = None,
) -> dict[str, Any]:
    """Run (or resume) the statistical encounter set into ``out``; returns timing and counts."""
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise InvalidValueError(f"workers: must be at least 1, got {workers}")
    if scheduler is not None and not scheduler.startswith("tcp://"):
        raise InvalidValueError(f"scheduler: expected tcp://HOST:PORT, got {scheduler!r}")
    out = Path(out)
    _prepare_out(out, cfg, cfg.n, kind="sample")
    d = draw_encounters(cfg)
    nb = math.ceil(cfg.n / cfg.batch_size)
    todo = [b for b in range(nb) if not _part_path(out, b).exists()]
    if limit_batches is not None:
        todo = todo[:limit_batches]
    # only the batches still to run are built (a resumed 100000-encounter set skips the finished ones)
    batches: list[list[dict[str, Any]]] = [[] for _ in range(nb)]
    for b in todo:
        batches[b] = _points(cfg, b * cfg.batch_size, min(cfg.n, (b + 1) * cfg.batch_size), d)
    done_before = sum(min(cfg.batch_size, cfg.n - b * cfg.batch_size) for b in range(nb) if b not in set(todo))
    schema = _sample_schema()
    bar = progress(iter(()), total=cfg.n, desc="campaign sample", unit="enc", enable=show_progress)
    if hasattr(bar, "update"):
        bar.update(done_before)  # type: ignore[attr-defined]

    def finished(b: int, rows: list[dict[str, Any]]) -> None:
        _write_part(_part_path(out, b), rows, schema)
        batches[b] = []
        if hasattr(bar, "update"):
            bar.update(len(rows))  # type: ignore[attr-defined]

    t0 = time.perf_counter()
    if scheduler:
        _run_dask(scheduler, batches, todo, finished, batch_fn=run_batch, key_prefix="skysentry-sample")
    else:
        _run_local(batches, todo, finished, workers or os.cpu_count() or 1)
    if hasattr(bar, "close"):
        bar.close()  # type: ignore[attr-defined]
    wall = time.perf_counter() - t0
    n_new = cfg.n - done_before if limit_batches is None else sum(
        min(cfg.batch_size, cfg.n - b * cfg.batch_size) for b in todo
    )
    return {
        "n_encounters": cfg.n,
        "n_run": n_new,
        "n_resumed": done_before,
        "wall_s": wall,
        "rate_per_s": n_new / wall if wall > 0 else float("nan"),
        "complete": all(_part_path(out, b).exists() for b in range(nb)),
    }


def _fmt_ci(p: float, ci: tuple[float, float], scale: float = 100.0, unit: str = " %") -> str:
    if not math.isfinite(p):
        return "—"
    return f"{scale * p:.3g}{unit} [{scale * ci[0]:.3g}, {scale * ci[1]:.3g}]"


def sample_summary_markdown(rows: list[Mapping[str, Any]], cfg: SampleConfig | None = None) -> str:
    """Markdown: per intruder class and overall, the safety metrics with 95 % intervals."""
    head = (
        "| group | n | NMAC with / without | risk ratio [95 %] | induced NMAC rate [95 %] | LoWC ratio [95 %] "
        "| alert rate [95 %] | late alerts |"
    )
    lines = []
    if cfg is not None:
        lines += [
            f"# Statistical encounters: n = {cfg.n}, seed {cfg.seed}, avoidance {cfg.avoidance}, variant {cfg.variant}",
            "",
        ]
    lines += [head, "|---|---|---|---|---|---|---|---|"]
    groups = [(name, [r for r in rows if lo <= r["R_m"] < hi]) for name, lo, hi in CLASSES]
    groups.append(("**all**", list(rows)))
    for name, g in groups:
        m = safety_metrics(g)
        rr = "—" if not math.isfinite(m["risk_ratio"]) else (
            f"{m['risk_ratio']:.3f} [{m['risk_ratio_ci'][0]:.3f}, {m['risk_ratio_ci'][1]:.3f}]"
        )  # fmt: skip
        lw = "—" if not math.isfinite(m["lowc_ratio"]) else (
            f"{m['lowc_ratio']:.3f} [{m['lowc_ratio_ci'][0]:.3f}, {m['lowc_ratio_ci'][1]:.3f}]"
        )  # fmt: skip
        lines.append(
            f"| {name} | {m['n']}" + (f" ({m['failed']} failed)" if m["failed"] else "")
            + f" | {m['nmac_avoid']} / {m['nmac_no_avoid']} | {rr} "
            f"| {_fmt_ci(m['induced_nmac_rate'], m['induced_nmac_rate_ci'])} | {lw} "
            f"| {_fmt_ci(m['alert_rate'], m['alert_rate_ci'])} | {m['late_alerts']} |"
        )  # fmt: skip
    return "\n".join(lines) + "\n"


def write_sample_summary(out: str | os.PathLike[str]) -> str:
    """Write ``summary.md``, ``safety.csv`` and ``safety.png`` into ``out``; return the Markdown."""
    out = Path(out)
    meta = json.loads((out / "campaign.json").read_text())
    cfg = SampleConfig.from_dict(meta["campaign"])
    rows = load_results(out).to_pylist()
    md = sample_summary_markdown(rows, cfg)
    write_safety(out, rows, title=f"statistical encounters (n = {cfg.n})")
    with atomic_open(out / "summary.md") as fh:
        fh.write(md)
    return md


def sample_command(args: Any) -> int:
    """``skysentry campaign sample``: draw, run (or resume) and summarise."""
    for flag, value, default in (
        ("--perception", getattr(args, "perception", "ideal"), "ideal"),
        ("--turbulence", getattr(args, "turbulence", "none"), "none"),
        ("--pixelization", getattr(args, "pixelization", "centroid"), "centroid"),
        ("--size-measure", getattr(args, "size_measure", "bounding_box"), "bounding_box"),
    ):
        if value not in (default, None):
            raise InvalidValueError(f"{flag}: not available with campaign sample (only with table1)")
    variant = getattr(args, "variant", None) or SampleConfig().variant
    if variant == "all":
        raise InvalidValueError("--variant: 'all' is not available with campaign sample (name one variant)")
    cfg = SampleConfig(
        n=args.n, seed=args.seed, avoidance=args.avoidance or "safe", both_equipped=args.both_equipped,
        batch_size=200 if args.batch_size is None else args.batch_size, variant=variant,
    )  # fmt: skip
    info = run_sample(
        cfg, args.out, workers=args.workers, scheduler=args.scheduler,
        show_progress=False if args.no_progress else None,
    )  # fmt: skip
    write_sample_summary(args.out)
    m = safety_metrics(load_results(args.out).to_pylist())
    rr = m["risk_ratio"]
    # no NMAC without avoidance among the encounters: the ratio is 0 / 0, undefined (said, not "nan")
    ratio = (
        f"{rr:.3f} [{m['risk_ratio_ci'][0]:.3f}, {m['risk_ratio_ci'][1]:.3f}]"
        if math.isfinite(rr)
        else "undefined (no NMAC without avoidance)"
    )
    print(
        f"sample: {info['n_encounters']} encounters ({info['n_run']} run, {info['n_resumed']} resumed) in "
        f"{info['wall_s']:.1f} s; risk ratio {ratio}, induced NMAC {m['induced_nmac']} of {m['n']}; summary in "
        f"{Path(args.out) / 'summary.md'}"
    )
    return 0
