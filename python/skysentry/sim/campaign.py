"""The Table I simulation campaign of seed 001 (Section VI): grid, execution, Parquet, resume, Dask.

Grid: R ∈ {1.2, 5, 10, 20, 40, 60} m with Table I's three intruder speeds each, CPA ∈ {0, 10, 20, 60,
120}, β = −75:25:75° (7 horizontal directions) × α = −30:15:30° (5 vertical), own speed 20 m/s:
6 × 3 × 5 × 35 = 3150 encounters. τ is "cyclicly varied using a counter" over 0°, 90°, 180°, −90°:
the counter is the encounter's index in the grid order (R, V_i, CPA, β, α).

Execution: batches of encounters, each one Rust call per encounter (GIL released), on local worker
processes (spawn start method, one thread each) or on a Dask cluster (``scheduler="tcp://..."``).
Each finished batch is written atomically as one Parquet part under ``OUT/parts/``; a re-run with the
same configuration skips the parts already there (resume). A dead local worker breaks the pool: the
unfinished batches are resubmitted to a fresh pool; Dask reschedules the tasks of a lost worker.
Failed encounters are rows with ``status = "failed"`` and the reason, never dropped.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import hashlib
import json
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .._io import atomic_open, atomic_path, progress, read_json
from ..errors import InputError, InvalidValueError
from .core import (
    AVOIDANCE_PROFILES,
    SIZE_MEASURES,
    AvoidanceConfig,
    CameraConfig,
    EncounterConfig,
    EncounterResult,
)

__all__ = [
    "TABLE1_SPEEDS",
    "VARIANTS",
    "CampaignConfig",
    "build_grid",
    "fa_rate",
    "load_results",
    "paper_table1",
    "run_batch",
    "run_campaign",
    "summarize",
    "summary_markdown",
    "variant_settings",
    "variants_markdown",
    "write_summary",
]

#: Table I's intruder speeds [m/s] per size R [m].
TABLE1_SPEEDS: dict[float, tuple[float, float, float]] = {
    1.2: (17.0, 20.0, 23.0),
    5.0: (10.0, 25.0, 40.0),
    10.0: (37.0, 64.0, 127.0),
    20.0: (52.0, 145.0, 256.0),
    40.0: (133.0, 222.0, 265.0),
    60.0: (205.0, 241.0, 257.0),
}
TABLE1_CPAS = (0.0, 10.0, 20.0, 60.0, 120.0)
BETAS = tuple(float(b) for b in range(-75, 76, 25))
ALPHAS = tuple(float(a) for a in range(-30, 31, 15))
TAUS = (0.0, 90.0, 180.0, -90.0)

#: Campaign variants: the paper's setting, the Section VI diagnostics / proposed fix, and
#: ``perspective`` (attitude-compensated sizes, size rule on image and perspective-corrected rates).
VARIANTS = ("paper", "fixed-attitude", "rectangle", "size-compensated", "perspective")


def variant_settings(variant: str) -> tuple[dict[str, Any], str, dict[str, Any]]:
    """The camera keyword arguments, intruder shape and decision defaults of a campaign ``variant``
    (:data:`VARIANTS`; shared by Table I, ``campaign sample`` and ``simulate``)."""
    if variant not in VARIANTS:
        opts = ", ".join(f"'{v}'" for v in VARIANTS)
        raise InvalidValueError(f"variant: unknown value {variant!r} (expected {opts})")
    camera = {
        "compensate_size": variant in ("size-compensated", "perspective"),
        "fixed_attitude": variant in ("fixed-attitude", "rectangle"),
    }
    shape = "rectangle" if variant == "rectangle" else "aircraft"
    return camera, shape, {"size_rates": "min" if variant == "perspective" else "image"}


THREAD_ENV = ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_NUM_THREADS")


@dataclass(frozen=True, kw_only=True)
class CampaignConfig:
    """A campaign: the grid, the variant and the base encounter settings (saved as JSON beside the results).

    ``variant``: ``paper`` (centroid compensated, sizes not, 3-D vertex set); ``fixed-attitude`` (camera
    at the reference attitude); ``rectangle`` (R × R square parallel to the image plane, attitude fixed —
    the paper's diagnostic was run on the fixed-attitude case); ``size-compensated`` (sizes compensated too);
    ``perspective`` (sizes compensated as ``size-compensated``, and the decision's size rule must hold for
    both the image size rates and the perspective-corrected ones, ``decision.size_rates = 'min'``;
    docs/campaign-table1.md).
    The paper's four variants decide on the image size rates unless ``decision`` says otherwise.
    The default is ``perspective`` (session 8: 0 % false alarms at CPA 120, 0 missed collisions, 0 induced
    NMACs on Table I); ``paper`` is Section VI as printed.
    """

    variant: str = "perspective"
    seed: int = 0
    own_speed: float = 20.0
    sizes: tuple[float, ...] = tuple(TABLE1_SPEEDS)
    speeds: dict[float, tuple[float, ...]] = field(default_factory=lambda: dict(TABLE1_SPEEDS))
    cpas: tuple[float, ...] = TABLE1_CPAS
    betas: tuple[float, ...] = BETAS
    alphas: tuple[float, ...] = ALPHAS
    taus: tuple[float, ...] = TAUS
    turbulence: str = "none"
    t_before: float | None = None
    t_after: float = 10.0
    pixelization: str = "centroid"
    batch_size: int = 50
    decision: dict[str, Any] = field(default_factory=dict)
    avoidance: str = "safe"
    both_equipped: bool = False
    size_measure: str = "bounding_box"

    def __post_init__(self) -> None:
        _check_avoidance(self.avoidance)
        if self.size_measure not in SIZE_MEASURES:
            opts = ", ".join(f"'{v}'" for v in SIZE_MEASURES)
            raise InvalidValueError(f"size_measure: unknown value {self.size_measure!r} (expected {opts})")
        if not isinstance(self.both_equipped, bool):
            raise InvalidValueError(f"both_equipped: must be true or false, got {self.both_equipped!r}")
        variant_settings(self.variant)
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise InvalidValueError(f"seed: must be a non-negative integer, got {self.seed!r}")
        if not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise InvalidValueError(f"batch_size: must be a positive integer, got {self.batch_size!r}")
        for r in self.sizes:
            if r not in self.speeds:
                raise InvalidValueError(f"speeds: no intruder speeds for size R = {r}")
        if not self.taus:
            raise InvalidValueError("taus: need at least one miss direction")

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["speeds"] = {str(k): list(v) for k, v in self.speeds.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CampaignConfig:
        return cls(**grid_kwargs_from_dict(cls, d, "campaign config"))

    def fingerprint(self) -> str:
        """Hash of the configuration (a resumed run must match it)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]

    def encounter(self, *, index: int, r: float, vi: float, cpa: float, beta: float, alpha: float) -> EncounterConfig:
        """The encounter configuration of one grid point (τ from the counter ``index``)."""
        camera, shape, decision = variant_settings(self.variant)
        cam = CameraConfig(pixelization=self.pixelization, size_measure=self.size_measure, **camera)
        decision = {**decision, **self.decision}
        return EncounterConfig(
            own_speed=self.own_speed,
            intruder_size=r,
            intruder_speed=vi,
            cpa=cpa,
            beta_h_deg=beta,
            alpha_v_deg=alpha,
            tau_deg=self.taus[index % len(self.taus)],
            intruder_shape=shape,
            t_before=self.t_before,
            t_after=self.t_after,
            seed=(self.seed * 1_000_003 + index) % 2**64,
            turbulence=self.turbulence,
            camera=cam,
            decision=decision,
            avoidance=AvoidanceConfig(profile=self.avoidance),
            both_equipped=self.both_equipped,
        )


def _check_avoidance(profile: str) -> None:
    if profile not in AVOIDANCE_PROFILES:
        opts = ", ".join(f"'{v}'" for v in AVOIDANCE_PROFILES)
        raise InvalidValueError(f"avoidance: unknown profile {profile!r} (expected {opts})")


def grid_kwargs_from_dict(cls: type, d: Mapping[str, Any], what: str) -> dict[str, Any]:
    """Keyword arguments of a grid config dataclass ``cls`` from its JSON form ``d``: unknown keys are
    an error naming ``what``; ``speeds`` keys and the grid axes become floats and tuples again."""
    if not isinstance(d, Mapping):
        raise InvalidValueError(f"{what}: expected a mapping of parameter → value, got {type(d).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(map(str, set(d) - names))  # str: a non-string key (1) is unknown too
    if unknown:
        raise InvalidValueError(f"{what}: unknown parameter(s) {', '.join(unknown)}")
    kw = dict(d)
    if "speeds" in kw:
        kw["speeds"] = {float(k): tuple(float(x) for x in v) for k, v in kw["speeds"].items()}
    for k in ("sizes", "cpas", "betas", "alphas", "taus"):
        if k in kw:
            kw[k] = tuple(float(x) for x in kw[k])
    return kw


def build_grid(cfg: Any) -> list[dict[str, Any]]:
    """Grid points in the counter order (R, V_i, CPA, β, α), each with its encounter configuration.

    ``cfg`` is a :class:`CampaignConfig` or any configuration with the same grid fields (``sizes``,
    ``speeds``, ``cpas``, ``betas``, ``alphas``) and ``encounter(index=, r=, vi=, cpa=, beta=, alpha=)``
    (the vision campaign's)."""
    rows = []
    i = 0
    for r in cfg.sizes:
        for vi in cfg.speeds[r]:
            for cpa in cfg.cpas:
                for beta in cfg.betas:
                    for alpha in cfg.alphas:
                        enc = cfg.encounter(index=i, r=r, vi=vi, cpa=cpa, beta=beta, alpha=alpha)
                        rows.append(
                            {
                                "index": i,
                                "R_m": r,
                                "V_i_mps": vi,
                                "cpa": cpa,
                                "beta_h_deg": beta,
                                "alpha_v_deg": alpha,
                                "tau_deg": enc.tau_deg,
                                "seed": enc.seed,
                                "config_json": enc.to_json(),
                            }
                        )
                        i += 1
    return rows


def _worker_init() -> None:
    for k in THREAD_ENV:
        os.environ[k] = "1"
    from ._watchdog import start as start_parent_watchdog

    start_parent_watchdog()  # a worker exits when the campaign's main process dies (even by SIGKILL)


def run_batch(points: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Simulate a batch of grid points (worker side): one row per point, failures kept with their reason."""
    from .core import simulate_encounters

    for k in THREAD_ENV:
        os.environ.setdefault(k, "1")
    crash = os.environ.get("SKYSENTRY_TEST_CRASH_ONCE")
    if crash and not os.path.exists(crash):  # test hook: this worker dies once, mid-campaign
        Path(crash).touch()
        os._exit(3)
    delay = os.environ.get("SKYSENTRY_TEST_BATCH_DELAY")
    if delay:  # test hook: make batches slow enough to interrupt a campaign in the middle
        time.sleep(float(delay))
    results = simulate_encounters([p["config_json"] for p in points])
    rows = []
    for p, (ok, text) in zip(points, results, strict=True):
        row = {k: v for k, v in p.items() if k != "config_json"}
        if ok:
            row.update(status="ok", error=None)
            row.update(EncounterResult(json.loads(text)).scalars())
        else:
            row.update(status="failed", error=text)
        rows.append(row)
    return _add_safety_flags(rows)


def _batches(points: list[dict[str, Any]], size: int) -> list[list[dict[str, Any]]]:
    return [points[i : i + size] for i in range(0, len(points), size)]


def _batch_cost(points: Sequence[dict[str, Any]]) -> float:
    """Relative cost of a batch: simulated seconds grow like √R with the adaptive start."""
    return sum(20.0 + 6.0 * p["R_m"] ** 0.5 for p in points)


def _part_path(out: Path, b: int) -> Path:
    return out / "parts" / f"part-{b:05d}.parquet"


_SCHEMA_CACHE: dict[str, Any] = {}


def _schema() -> Any:
    import pyarrow as pa

    if "s" not in _SCHEMA_CACHE:
        f64, i64, s, b = pa.float64(), pa.int64(), pa.string(), pa.bool_()
        cols = [
            ("index", i64), ("R_m", f64), ("V_i_mps", f64), ("cpa", f64), ("beta_h_deg", f64),
            ("alpha_v_deg", f64), ("tau_deg", f64), ("seed", pa.uint64()), ("status", s), ("error", s),
            ("decision", s), ("decision_time", f64), ("t_tc_true_at_decision", f64), ("t_cpa_at_decision", f64),
            ("t_tc_est_at_decision", f64), ("cpa_est_x_at_decision", f64), ("cpa_est_y_at_decision", f64),
            ("rate_dx_at_decision", f64), ("rate_dy_at_decision", f64), ("rate_dsx_at_decision", f64),
            ("rate_dsy_at_decision", f64), ("k_b_at_decision", f64), ("s_lim_at_decision", f64),
            ("x_lim_at_decision", f64), ("final_state", s), ("t_c", f64), ("miss_distance_m", f64),
            ("cpa_true_m", f64), ("t_cpa", f64), ("cpa_true_rel", f64), ("min_sep_avoid_m", f64),
            ("t_min_sep_avoid", f64), ("min_sep_no_avoid_m", f64), ("t_min_sep_no_avoid", f64),
            ("min_hsep_avoid_m", f64), ("min_hsep_no_avoid_m", f64), ("nmac_avoid", b), ("nmac_no_avoid", b),
            ("lowc_avoid", b), ("lowc_no_avoid", b), ("avoidance_started", b), ("avoidance_time", f64),
            ("hold_time", f64), ("return_time", f64), ("turn_direction", i64), ("n_samples", i64),
            ("n_visible", i64), ("sample_phase", f64), ("duration", f64), ("avoidance_declined", b),
            ("predicted_rel_miss_paper", f64), ("predicted_rel_miss_mirror", f64),
            ("predicted_rel_miss_straight", f64), ("cpa_se_x_at_decision", f64), ("cpa_se_y_at_decision", f64),
            ("bearing_at_decision_deg", f64), ("turn_reversed", b), ("reversal_time", f64), ("check_size_m", f64),
            ("check_range_m", f64), ("check_sep_keep_m", f64), ("check_sep_reverse_m", f64),
            ("intruder_decision", s), ("intruder_decision_time", f64), ("intruder_avoidance_time", f64),
            ("intruder_turn_direction", i64),
        ]  # fmt: skip
        cols += _safety_fields()
        _SCHEMA_CACHE["s"] = pa.schema(cols)
    return _SCHEMA_CACHE["s"]


def _safety_fields() -> list[tuple[str, Any]]:
    """The derived safety columns of :mod:`skysentry.sim.safety` as Arrow fields."""
    import pyarrow as pa

    from .safety import SAFETY_COLUMNS

    types = {"bool": pa.bool_(), "f64": pa.float64()}
    return [(n, types[t]) for n, t in SAFETY_COLUMNS]


def _add_safety_flags(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    from .safety import encounter_flags

    for r in rows:
        r.update(encounter_flags(r))
    return rows


def _write_part(path: Path, rows: list[dict[str, Any]], schema: Any = None) -> None:
    """Write one batch's rows as a Parquet part (atomic: a resumed campaign never sees half a part)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema() if schema is None else schema
    cols = {n: [r.get(n) for r in rows] for n in schema.names}
    table = pa.table(cols, schema=schema)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def _prepare_out(out: Path, cfg: Any, n: int, *, kind: str | None = None) -> None:
    """Create ``out`` with the campaign's configuration, or check that it holds the same campaign."""
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / "campaign.json"
    meta: dict[str, Any] = {"campaign": cfg.to_dict(), "fingerprint": cfg.fingerprint(), "n_encounters": n}
    if kind is not None:
        meta["kind"] = kind
    if cfg_path.exists():
        try:
            old = read_json(cfg_path)
        except (OSError, ValueError) as exc:
            raise InputError(f"out: cannot read {cfg_path}: {exc}") from None
        if old.get("fingerprint") != meta["fingerprint"]:
            raise InputError(f"out: {out} holds a different campaign (fingerprint {old.get('fingerprint')}); use a new directory")
    else:
        with atomic_open(cfg_path) as fh:
            json.dump(meta, fh, indent=2)


def run_campaign(
    cfg: CampaignConfig,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    show_progress: bool | None = None,
    limit_batches: int | None = None,
    on_batch: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the campaign into ``out``; returns timing and counts.

    Parameters
    ----------
    workers
        Local worker processes (default: all cores); ignored with ``scheduler``.
    scheduler
        ``tcp://HOST:PORT`` of a Dask distributed scheduler.
    limit_batches
        Stop after this many new batches (testing interruption).
    """
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise InvalidValueError(f"workers: must be at least 1, got {workers}")
    if scheduler is not None and not scheduler.startswith("tcp://"):
        raise InvalidValueError(f"scheduler: expected tcp://HOST:PORT, got {scheduler!r}")
    out = Path(out)
    points = build_grid(cfg)
    batches = _batches(points, cfg.batch_size)
    _prepare_out(out, cfg, len(points))
    todo = [b for b in range(len(batches)) if not _part_path(out, b).exists()]
    if limit_batches is not None:
        todo = todo[:limit_batches]
    # longest batches first (large intruders start earlier, so they simulate longer): a short tail
    todo = sorted(todo, key=lambda b: -_batch_cost(batches[b]))
    done_before = sum(len(batches[b]) for b in range(len(batches)) if b not in set(todo) and _part_path(out, b).exists())
    t0 = time.perf_counter()
    bar = progress(
        iter(()), total=len(points), desc=f"campaign {cfg.variant}", unit="enc", enable=show_progress
    )
    if hasattr(bar, "update"):
        bar.update(done_before)  # type: ignore[attr-defined]

    def finished(b: int, rows: list[dict[str, Any]]) -> None:
        _write_part(_part_path(out, b), rows)
        if hasattr(bar, "update"):
            bar.update(len(rows))  # type: ignore[attr-defined]
        if on_batch is not None:
            on_batch(b)

    n_restarts = 0
    if scheduler:
        _run_dask(scheduler, batches, todo, finished)
    else:
        n_restarts = _run_local(batches, todo, finished, workers or os.cpu_count() or 1)
    if hasattr(bar, "close"):
        bar.close()  # type: ignore[attr-defined]
    wall = time.perf_counter() - t0
    n_new = sum(len(batches[b]) for b in todo)
    return {
        "n_encounters": len(points),
        "n_run": n_new,
        "n_resumed": done_before,
        "wall_s": wall,
        "rate_per_s": n_new / wall if wall > 0 else float("nan"),
        "pool_restarts": n_restarts,
        "complete": all(_part_path(out, b).exists() for b in range(len(batches))),
    }


def _run_local(
    batches: list[list[dict[str, Any]]],
    todo: list[int],
    finished: Callable[[int, list[dict[str, Any]]], None],
    workers: int,
    *,
    batch_fn: Callable[[Sequence[dict[str, Any]]], list[dict[str, Any]]] = run_batch,
    in_process_single: bool = False,
) -> int:
    """Run the batches ``todo`` on ``workers`` spawned processes (one thread each), calling ``finished``
    as each completes; a broken pool (a dead worker) is restarted and its unfinished batches resubmitted.
    ``batch_fn`` must be a module-level function (it is pickled by name). With ``in_process_single``
    one worker runs in this process (no pool start-up)."""
    if workers < 1:
        raise InvalidValueError(f"workers: must be at least 1, got {workers}")
    for k in THREAD_ENV:  # inherited by the spawned workers
        os.environ[k] = "1"
    if workers == 1 and in_process_single:
        for b in todo:
            finished(b, batch_fn(batches[b]))
        return 0
    ctx = multiprocessing.get_context("spawn")
    pending = list(todo)
    restarts = 0
    while pending:
        remaining = set(pending)
        try:
            with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
                futs = {pool.submit(batch_fn, batches[b]): b for b in pending}
                for fut in cf.as_completed(futs):
                    b = futs[fut]
                    finished(b, fut.result())
                    remaining.discard(b)
        except cf.process.BrokenProcessPool:
            restarts += 1
            if restarts > 5:
                raise
        pending = [b for b in pending if b in remaining]
    return restarts


def _run_dask(
    scheduler: str,
    batches: list[list[dict[str, Any]]],
    todo: list[int],
    finished: Callable[[int, list[dict[str, Any]]], None],
    *,
    batch_fn: Callable[[Sequence[dict[str, Any]]], list[dict[str, Any]]] = run_batch,
    key_prefix: str = "skysentry-batch",
) -> None:
    """Run the batches ``todo`` on a Dask distributed cluster (each task retried up to 3 times, so a
    lost worker's batches are recomputed elsewhere), calling ``finished`` as each completes."""
    if not scheduler.startswith("tcp://"):
        raise InvalidValueError(f"scheduler: expected tcp://HOST:PORT, got {scheduler!r}")
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover
        raise InputError("scheduler: Dask is not installed (pip install 'skysentry[dist]')") from None
    with Client(scheduler, timeout="20s") as client:
        futs = {client.submit(batch_fn, batches[b], key=f"{key_prefix}-{b}-{id(batches)}", retries=3, pure=False): b for b in todo}
        for fut in as_completed(list(futs)):
            finished(futs[fut], fut.result())


def load_results(out: str | os.PathLike[str]) -> Any:
    """All rows of a campaign directory as a pyarrow Table, sorted by index."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted((Path(out) / "parts").glob("part-*.parquet"))
    if not parts:
        raise InputError(f"out: no results under {out}")
    t = pa.concat_tables([pq.read_table(p) for p in parts])
    return t.sort_by("index")


def paper_table1() -> dict[tuple[float, float], dict[float, float]]:
    """The paper's Table I (percent C decisions) keyed by (R, V_i) then CPA."""
    text = resources.files("skysentry.sim").joinpath("data/table1_paper.csv").read_text()
    rows = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    reader = csv.DictReader(rows)
    out: dict[tuple[float, float], dict[float, float]] = {}
    for r in reader:
        out[(float(r["R_m"]), float(r["V_i_mps"]))] = {
            c: float(r[f"cpa_{int(c)}"]) for c in TABLE1_CPAS
        }
    return out


def summarize(table: Any) -> list[dict[str, Any]]:
    """Table I layout: percent C decisions per (R, V_i) and CPA, with counts and failures."""
    rows = table.to_pylist()
    cells: dict[tuple[float, float, float], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["R_m"], r["V_i_mps"], r["cpa"]), []).append(r)
    paper = paper_table1()
    out = []
    for (rr, vi) in sorted({(k[0], k[1]) for k in cells}):
        line: dict[str, Any] = {"R_m": rr, "V_i_mps": vi}
        for c in sorted({k[2] for k in cells if k[0] == rr and k[1] == vi}):
            cell = cells[(rr, vi, c)]
            n = len(cell)
            n_c = sum(1 for x in cell if x["decision"] == "C")
            line[f"pct_C_cpa_{c:g}"] = 100.0 * n_c / n
            line[f"n_cpa_{c:g}"] = n
            line[f"failed_cpa_{c:g}"] = sum(1 for x in cell if x["status"] != "ok")
            line[f"paper_cpa_{c:g}"] = paper.get((rr, vi), {}).get(c)
        out.append(line)
    return out


def summary_markdown(summary: Iterable[dict[str, Any]], *, title: str = "") -> str:
    """Markdown table: ours / paper per CPA column."""
    summary = list(summary)
    cpas = sorted({float(k.split("_")[-1]) for s in summary for k in s if k.startswith("pct_C_cpa_")})
    head = "| R [m] | V_i [m/s] | " + " | ".join(f"CPA {c:g}: ours / paper" for c in cpas) + " |"
    sep = "|---|---|" + "---|" * len(cpas)
    lines = ([f"### {title}", ""] if title else []) + [head, sep]
    for s in summary:
        cells = []
        for c in cpas:
            ours = s.get(f"pct_C_cpa_{c:g}")
            pap = s.get(f"paper_cpa_{c:g}")
            fail = s.get(f"failed_cpa_{c:g}", 0)
            txt = f"{ours:.1f} / {'—' if pap is None else f'{pap:g}'}"
            if fail:
                txt += f" ({fail} failed)"
            cells.append(txt)
        lines.append(f"| {s['R_m']:g} | {s['V_i_mps']:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_summary(out: str | os.PathLike[str], *, title: str = "") -> list[dict[str, Any]]:
    """Write ``summary.csv`` and ``summary.md`` (Table I, then the safety tables of
    :mod:`skysentry.sim.safety`), ``safety.csv`` and ``safety.png`` into ``out``; return the summary rows."""
    from .safety import write_safety

    out = Path(out)
    table = load_results(out)
    summary = summarize(table)
    safety_md = write_safety(out, table.to_pylist(), title=title)
    keys = list(summary[0]) if summary else []
    with atomic_open(out / "summary.csv", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(summary)
    with atomic_open(out / "summary.md") as fh:
        fh.write(summary_markdown(summary, title=title) + "\n" + safety_md)
    return summary


def fa_rate(summary: Iterable[dict[str, Any]], cpa: float = 120.0) -> float:
    """Largest percent of C decisions at ``cpa`` over the rows (the paper's false-alarm rate)."""
    vals = [s[f"pct_C_cpa_{cpa:g}"] for s in summary if f"pct_C_cpa_{cpa:g}" in s]
    return max(vals) if vals else float("nan")


def variants_markdown(dirs: dict[str, str | os.PathLike[str]]) -> str:
    """One Markdown table of several finished campaigns: per (R, V_i) and CPA the percent of C decisions
    of each variant (in the order given) beside the paper's Table I, then the false-alarm rates at CPA = 120."""
    summaries = {name: {(s["R_m"], s["V_i_mps"]): s for s in summarize(load_results(d))} for name, d in dirs.items()}
    names = list(summaries)
    first = summaries[names[0]]
    cpas = sorted({float(k.split("_")[-1]) for s in first.values() for k in s if k.startswith("pct_C_cpa_")})
    paper = paper_table1()
    head = "| R [m] | V_i [m/s] | " + " | ".join(f"CPA {c:g}" for c in cpas) + " |"
    lines = [
        f"Each cell: {' / '.join(names)} / **paper** (percent of C decisions, 35 encounters per cell).",
        "",
        head,
        "|---|---|" + "---|" * len(cpas),
    ]
    for key in sorted(first):
        cells = []
        for c in cpas:
            vals = [summaries[n].get(key, {}).get(f"pct_C_cpa_{c:g}") for n in names]
            txt = " / ".join("—" if v is None else f"{v:.1f}" for v in vals)
            pap = paper.get(key, {}).get(c)
            cells.append(f"{txt} / **{'—' if pap is None else f'{pap:g}'}**")
        lines.append(f"| {key[0]:g} | {key[1]:g} | " + " | ".join(cells) + " |")
    lines += ["", "| variant | max % C at CPA 120 (false alarms) | min % C at CPA ≤ 20 (detections) |", "|---|---|---|"]
    for n in names:
        rows = list(summaries[n].values())
        det = min(min(r[f"pct_C_cpa_{c:g}"] for c in cpas if c <= 20) for r in rows)
        lines.append(f"| {n} | {fa_rate(rows):.1f} | {det:.1f} |")
    return "\n".join(lines) + "\n"
