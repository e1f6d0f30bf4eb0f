"""Campaigns with vision in the loop (issue 6, item 3): grid, local workers or Dask, Parquet, resume.

Each encounter of a grid (R, V_i, CPA, β, α; τ cycled by the grid counter as in seed 001 Section IV
and :mod:`skysentry.sim.campaign`) is flown twice: with ``perception="vision"`` (every camera frame
rendered, detected, measured: :func:`skysentry.sim.vision.run_vision_encounter`) and with
``perception="ideal"`` (the simulator's projection, same camera, same thresholds) for comparison. One
row per encounter: range at first detection, decision and its time, true t_TC at decision, minimum
separation with and without avoidance, NMAC, and the ideal run's decision and separation.

Execution mirrors :mod:`skysentry.sim.campaign`: batches of encounters on local worker processes
(``spawn`` start method, one thread each, all cores) or on a Dask cluster (``scheduler="tcp://..."``,
tasks retried when a worker is lost); each finished batch is one Parquet part written atomically under
``OUT/parts/``, so an interrupted campaign resumes without redoing a finished encounter; a failed
encounter is a row with ``status="failed"`` and its reason.

**Cost.** The vision run renders and detects every frame: at 640 × 480 about 9–12 ms per frame on one
core of this machine (renderer ≈ 8 ms, detector ≈ 2 ms, image parameters ≈ 1 ms), i.e. 4–6 s per
encounter of ≈ 470 frames. The default grid (:data:`DEFAULT_GRID`, 72 encounters) runs in 2.5 min on two
free cores (7 min while other sessions loaded the machine); see ``docs/performance.md`` (Issue 6).

**Run length.** ``t_before="auto"`` starts each encounter when the intruder's image would span
``start_size_px`` pixels (f R / Z), capped to [``t_before_min``, ``t_before_max``]: frames before the
intruder can be seen only cost time.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._io import atomic_open, progress, read_json
from ..errors import InputError, InvalidValueError
from .campaign import (
    TABLE1_SPEEDS,
    TAUS,
    THREAD_ENV,
    _part_path,
    _prepare_out,
    _run_dask,
    _run_local,
    _write_part,
    build_grid,
    grid_kwargs_from_dict,
)
from .core import AVOIDANCE_PROFILES, AvoidanceConfig, EncounterConfig
from .safety import SAFETY_COLUMNS, encounter_flags, write_safety
from .vision import PERCEPTIONS, VisionConfig

__all__ = [
    "DEFAULT_GRID",
    "VisionCampaignConfig",
    "build_vision_grid",
    "campaign_command",
    "load_vision_campaign_config",
    "load_vision_results",
    "run_vision_batch",
    "run_vision_campaign",
    "summarize_vision",
    "write_vision_summary",
]

#: Default grid: R = 5 and 10 m with Table I's speeds, CPA 0 / 20 / 60 / 120, β = −25 / 0 / 25°, level.
DEFAULT_GRID: dict[str, Any] = {
    "sizes": (5.0, 10.0),
    "speeds": {5.0: TABLE1_SPEEDS[5.0], 10.0: TABLE1_SPEEDS[10.0]},
    "cpas": (0.0, 20.0, 60.0, 120.0),
    "betas": (-25.0, 0.0, 25.0),
    "alphas": (0.0,),
}


@dataclass(frozen=True, kw_only=True)
class VisionCampaignConfig:
    """A vision campaign: grid, encounter settings and the vision chain (saved as JSON beside results).

    Parameters
    ----------
    sizes, speeds, cpas, betas, alphas, taus
        The grid (as :class:`skysentry.sim.CampaignConfig`); defaults :data:`DEFAULT_GRID`.
    perception : str
        ``"vision"`` (default: each encounter also flown ideally for comparison) or ``"ideal"`` only.
    seed : int
        Campaign seed (sampling phases; renderer seeds per encounter).
    own_speed : float
        V_o [m/s].
    t_before : float or "auto"
        Seconds before the nominal crossing, or ``"auto"`` (module docstring).
    start_size_px, t_before_min, t_before_max : float
        The ``"auto"`` rule.
    t_after : float
        Seconds after the closest approach.
    vision : VisionConfig
        Camera, scene, detector, tracker.
    batch_size : int
        Encounters per task.
    avoidance : str
        Avoidance profile (:data:`skysentry.sim.core.AVOIDANCE_PROFILES`; default ``"safe"``, the
        simulator's default since session 7). A saved configuration without it predates the field and
        was flown with ``"paper"`` (:func:`load_vision_campaign_config` reads it so).
    variant : str
        ``"perspective"`` (default since session 8, as Table I's: the blob's outline compensated for the
        own attitude, ``vision.compensate_size``, and the size rule on the image and perspective-corrected
        rates, ``decision.size_rates = "min"``) or ``"paper"`` (the measured sizes as they are, the size
        rule on the image rates). A saved configuration without it predates the field and flew
        ``"paper"`` (:func:`load_vision_campaign_config` reads it so).
    """

    sizes: tuple[float, ...] = DEFAULT_GRID["sizes"]
    speeds: dict[float, tuple[float, ...]] = field(default_factory=lambda: dict(DEFAULT_GRID["speeds"]))
    cpas: tuple[float, ...] = DEFAULT_GRID["cpas"]
    betas: tuple[float, ...] = DEFAULT_GRID["betas"]
    alphas: tuple[float, ...] = DEFAULT_GRID["alphas"]
    taus: tuple[float, ...] = TAUS
    perception: str = "vision"
    seed: int = 0
    own_speed: float = 20.0
    t_before: float | str = "auto"
    start_size_px: float = 1.5
    t_before_min: float = 10.0
    t_before_max: float = 30.0
    t_after: float = 3.0
    vision: VisionConfig = field(default_factory=VisionConfig)
    batch_size: int = 2
    avoidance: str = "safe"
    variant: str = "perspective"

    def __post_init__(self) -> None:
        if self.variant not in ("paper", "perspective"):
            raise InvalidValueError(
                f"variant: unknown value {self.variant!r} (expected 'paper' or 'perspective' with vision)"
            )
        if self.perception not in PERCEPTIONS:
            raise InvalidValueError(
                f"perception: unknown value {self.perception!r} (expected 'ideal' or 'vision')"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise InvalidValueError(f"seed: must be a non-negative integer, got {self.seed!r}")
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise InvalidValueError(f"batch_size: must be a positive integer, got {self.batch_size!r}")
        for r in self.sizes:
            if r not in self.speeds:
                raise InvalidValueError(f"speeds: no intruder speeds for size R = {r}")
        for name in ("sizes", "cpas", "betas", "alphas", "taus"):
            if not getattr(self, name):
                raise InvalidValueError(f"{name}: need at least one value")
        if self.t_before != "auto" and not (
            isinstance(self.t_before, int | float) and math.isfinite(self.t_before) and self.t_before > 0
        ):
            raise InvalidValueError(f"t_before: must be a positive number or 'auto', got {self.t_before!r}")
        for name in ("start_size_px", "t_before_min", "t_before_max", "t_after", "own_speed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise InvalidValueError(f"{name}: must be a positive number, got {v!r}")
        if self.t_before_min > self.t_before_max:
            raise InvalidValueError("t_before_min: must not exceed t_before_max")
        if self.avoidance not in AVOIDANCE_PROFILES:
            opts = ", ".join(f"'{v}'" for v in AVOIDANCE_PROFILES)
            raise InvalidValueError(f"avoidance: unknown value {self.avoidance!r} (expected {opts})")
        if not isinstance(self.vision, VisionConfig):
            raise InvalidValueError(f"vision: expected a VisionConfig, got {type(self.vision).__name__}")

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["speeds"] = {str(k): list(v) for k, v in self.speeds.items()}
        for k in ("sizes", "cpas", "betas", "alphas", "taus"):
            d[k] = list(d[k])
        d["vision"] = self.vision.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> VisionCampaignConfig:
        kw = grid_kwargs_from_dict(cls, d, "vision campaign config")
        if isinstance(kw.get("vision"), Mapping):
            kw["vision"] = VisionConfig.from_dict(kw["vision"])
        return cls(**kw)

    def fingerprint(self) -> str:
        """Hash of the configuration (a resumed run must match it); ``variant = 'paper'`` is left out, so
        a campaign saved before the field existed still resumes."""
        d = self.to_dict()
        if d["variant"] == "paper":
            del d["variant"]
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def t_before_for(self, r: float, vi: float, beta: float, alpha: float) -> float:
        """Seconds before the crossing for one grid point (``"auto"``: module docstring)."""
        if self.t_before != "auto":
            return float(self.t_before)
        closing = self.own_speed + vi * math.cos(math.radians(beta)) * math.cos(math.radians(alpha))
        z = float(self.vision.focal_px) * r / self.start_size_px
        return float(min(max(z / max(closing, 1.0), self.t_before_min), self.t_before_max))

    def encounter(
        self, *, index: int, r: float, vi: float, cpa: float, beta: float, alpha: float
    ) -> EncounterConfig:
        """The encounter configuration of one grid point (τ from the counter ``index``)."""
        return EncounterConfig(
            own_speed=self.own_speed,
            intruder_size=r,
            intruder_speed=vi,
            cpa=cpa,
            beta_h_deg=beta,
            alpha_v_deg=alpha,
            tau_deg=self.taus[index % len(self.taus)],
            t_before=self.t_before_for(r, vi, beta, alpha),
            t_after=self.t_after,
            seed=(self.seed * 1_000_003 + index) % 2**64,
            avoidance=AvoidanceConfig(profile=self.avoidance),
            decision={"size_rates": "min"} if self.variant == "perspective" else {},
        )

    def effective_vision(self) -> VisionConfig:
        """The vision chain as flown: ``vision``, with the sizes compensated under ``perspective``."""
        if self.variant == "perspective":
            return dataclasses.replace(self.vision, compensate_size=True)
        return self.vision


def build_vision_grid(cfg: VisionCampaignConfig) -> list[dict[str, Any]]:
    """Grid points in the counter order (R, V_i, CPA, β, α) — the Table I campaign's
    :func:`~skysentry.sim.campaign.build_grid` over this grid — each with the perception and the vision
    configuration as JSON."""
    vis_json = json.dumps(cfg.effective_vision().to_dict())
    rows = build_grid(cfg)
    for row in rows:
        row["perception"] = cfg.perception
        row["vision_json"] = vis_json
    return rows


_SCHEMA_FIELDS: tuple[tuple[str, str], ...] = (
    ("index", "i64"), ("R_m", "f64"), ("V_i_mps", "f64"), ("cpa", "f64"), ("beta_h_deg", "f64"),
    ("alpha_v_deg", "f64"), ("tau_deg", "f64"), ("seed", "u64"), ("perception", "str"), ("status", "str"),
    ("error", "str"), ("first_detection_time", "f64"), ("range_at_detection_m", "f64"),
    ("false_declarations", "i64"), ("n_measurements", "i64"), ("decision", "str"), ("decision_time", "f64"),
    ("range_at_decision_m", "f64"), ("t_tc_true_at_decision", "f64"), ("min_sep_avoid_m", "f64"),
    ("min_sep_no_avoid_m", "f64"), ("nmac_avoid", "bool"), ("nmac_no_avoid", "bool"),
    ("avoidance_started", "bool"), ("cpa_true_m", "f64"), ("n_frames", "i64"), ("wall_s", "f64"),
    ("ideal_decision", "str"), ("ideal_decision_time", "f64"), ("ideal_t_tc_true_at_decision", "f64"),
    ("ideal_min_sep_avoid_m", "f64"), ("ideal_nmac_avoid", "bool"), ("t_before", "f64"),
    ("lowc_avoid", "bool"), ("lowc_no_avoid", "bool"),
    *SAFETY_COLUMNS,
)  # fmt: skip


def _schema() -> Any:
    import pyarrow as pa

    types = {
        "i64": pa.int64(),
        "f64": pa.float64(),
        "u64": pa.uint64(),
        "str": pa.string(),
        "bool": pa.bool_(),
    }
    return pa.schema([(n, types[t]) for n, t in _SCHEMA_FIELDS])


def run_vision_batch(points: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Fly a batch of grid points (worker side): one row per point, failures kept with their reason."""
    from .core import simulate_encounter
    from .vision import run_vision_encounter, vision_encounter_config

    for k in THREAD_ENV:
        os.environ.setdefault(k, "1")
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover
        pass
    crash = os.environ.get("SKYSENTRY_TEST_CRASH_ONCE")
    if crash and not os.path.exists(crash):  # test hook: this worker dies once, mid-campaign
        Path(crash).touch()
        os._exit(3)
    rows = []
    for p in points:
        row: dict[str, Any] = {k: v for k, v in p.items() if k not in ("config_json", "vision_json")}
        try:
            enc = EncounterConfig.from_dict(json.loads(p["config_json"]))
            vis = VisionConfig.from_dict(json.loads(p["vision_json"]))
            row["t_before"] = enc.t_before
            t0 = time.perf_counter()
            ideal = simulate_encounter(vision_encounter_config(enc, vis, record=False))
            row.update(
                ideal_decision=ideal.decision,
                ideal_decision_time=ideal.decision_time,
                ideal_t_tc_true_at_decision=ideal.t_tc_true_at_decision,
                ideal_min_sep_avoid_m=ideal.min_sep_avoid_m,
                ideal_nmac_avoid=ideal.nmac_avoid,
                cpa_true_m=ideal.cpa_true_m,
            )
            if p["perception"] == "vision":
                run = run_vision_encounter(enc, vis, record=False)
                row.update(run.summary())
                row["cpa_true_m"] = run.result.cpa_true_m
            else:
                row.update(
                    decision=ideal.decision,
                    decision_time=ideal.decision_time,
                    t_tc_true_at_decision=ideal.t_tc_true_at_decision,
                    min_sep_avoid_m=ideal.min_sep_avoid_m,
                    min_sep_no_avoid_m=ideal.min_sep_no_avoid_m,
                    nmac_avoid=ideal.nmac_avoid,
                    nmac_no_avoid=ideal.nmac_no_avoid,
                    lowc_avoid=ideal.lowc_avoid,
                    lowc_no_avoid=ideal.lowc_no_avoid,
                    avoidance_started=ideal.avoidance_started,
                    wall_s=time.perf_counter() - t0,
                )
            row.update(status="ok", error=None)
        except Exception as exc:  # noqa: BLE001 - recorded as a failed encounter with its reason
            row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        row.update(encounter_flags(row))
        rows.append(row)
    return rows


def run_vision_campaign(
    cfg: VisionCampaignConfig,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    show_progress: bool | None = None,
    limit_batches: int | None = None,
) -> dict[str, Any]:
    """Run (or resume) the vision campaign into ``out``; returns timing and counts.

    Parameters
    ----------
    workers
        Local worker processes (default: all cores); ignored with ``scheduler``.
    scheduler
        ``tcp://HOST:PORT`` of a Dask distributed scheduler.
    limit_batches
        Stop after this many new batches (testing interruption).
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidValueError(f"workers: must be at least 1, got {workers}")
    if scheduler is not None and not scheduler.startswith("tcp://"):
        raise InvalidValueError(f"scheduler: expected tcp://HOST:PORT, got {scheduler!r}")
    out = Path(out)
    points = build_vision_grid(cfg)
    batches = [points[i : i + cfg.batch_size] for i in range(0, len(points), cfg.batch_size)]
    _prepare_out(out, cfg, len(points), kind="vision")
    todo = [b for b in range(len(batches)) if not _part_path(out, b).exists()]
    if limit_batches is not None:
        todo = todo[:limit_batches]
    todo_set = set(todo)
    done_before = sum(
        len(batches[b]) for b in range(len(batches)) if b not in todo_set and _part_path(out, b).exists()
    )
    t0 = time.perf_counter()
    bar = progress(
        iter(()), total=len(points), desc=f"campaign ({cfg.perception})", unit="enc", enable=show_progress
    )
    if hasattr(bar, "update"):
        bar.update(done_before)

    def finished(b: int, rows: list[dict[str, Any]]) -> None:
        _write_part(_part_path(out, b), rows, _schema())
        if hasattr(bar, "update"):
            bar.update(len(rows))

    restarts = 0
    if scheduler:
        _run_dask(
            scheduler, batches, todo, finished, batch_fn=run_vision_batch, key_prefix="skysentry-vision"
        )
    else:
        restarts = _run_local(
            batches,
            todo,
            finished,
            workers or os.cpu_count() or 1,
            batch_fn=run_vision_batch,
            in_process_single=True,  # the campaign's cost is the frames, not the pool
        )
    if hasattr(bar, "close"):
        bar.close()
    wall = time.perf_counter() - t0
    n_new = sum(len(batches[b]) for b in todo)
    return {
        "n_encounters": len(points),
        "n_run": n_new,
        "n_resumed": done_before,
        "wall_s": wall,
        "s_per_encounter": wall / n_new if n_new else float("nan"),
        "pool_restarts": restarts,
        "complete": all(_part_path(out, b).exists() for b in range(len(batches))),
    }


def load_vision_results(out: str | os.PathLike[str]) -> Any:
    """All rows of a vision campaign directory as a pyarrow Table, sorted by index."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted((Path(out) / "parts").glob("part-*.parquet"))
    if not parts:
        raise InputError(f"out: no results under {out}")
    return pa.concat_tables([pq.read_table(p) for p in parts]).sort_by("index")


def _pct(n: int, d: int) -> float:
    return 100.0 * n / d if d else float("nan")


def summarize_vision(table: Any) -> list[dict[str, Any]]:
    """Per (R, V_i, CPA): encounters, detection rate and median range, % C (vision and ideal), % NMAC
    with avoidance (vision and ideal) and without, median decision t_TC."""
    import numpy as np

    rows = table.to_pylist()
    cells: dict[tuple[float, float, float], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["R_m"], r["V_i_mps"], r["cpa"]), []).append(r)
    out = []
    for key in sorted(cells):
        cell = cells[key]
        ok = [x for x in cell if x["status"] == "ok"]
        n = len(ok)
        det = [x["range_at_detection_m"] for x in ok if x.get("range_at_detection_m") is not None]
        ttc = [x["t_tc_true_at_decision"] for x in ok if x.get("t_tc_true_at_decision") is not None]
        out.append(
            {
                "R_m": key[0],
                "V_i_mps": key[1],
                "cpa": key[2],
                "n": len(cell),
                "failed": len(cell) - n,
                "detected_pct": _pct(len(det), n),
                "median_detection_range_m": float(np.median(det)) if det else float("nan"),
                "pct_C": _pct(sum(x["decision"] == "C" for x in ok), n),
                "pct_NC": _pct(sum(x["decision"] == "NC" for x in ok), n),
                "pct_C_ideal": _pct(sum(x["ideal_decision"] == "C" for x in ok), n),
                "median_t_tc_at_decision_s": float(np.median(ttc)) if ttc else float("nan"),
                "pct_nmac_avoid": _pct(sum(bool(x["nmac_avoid"]) for x in ok), n),
                "pct_nmac_avoid_ideal": _pct(sum(bool(x["ideal_nmac_avoid"]) for x in ok), n),
                "pct_nmac_no_avoid": _pct(sum(bool(x["nmac_no_avoid"]) for x in ok), n),
                "median_wall_s": float(np.median([x["wall_s"] for x in ok])) if ok else float("nan"),
            }
        )
    return out


def _md(summary: list[dict[str, Any]]) -> str:
    head = (
        "| R [m] | V_i [m/s] | CPA | n | detected | median det. range [m] | C % vision / ideal | NC % vision "
        "| median t_TC at decision [s] | NMAC % vision / ideal / no avoidance |"
    )
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        lines.append(
            f"| {s['R_m']:g} | {s['V_i_mps']:g} | {s['cpa']:g} | {s['n']}"
            + (f" ({s['failed']} failed)" if s["failed"] else "")
            + f" | {s['detected_pct']:.0f} % | {_num(s['median_detection_range_m'])} "
            f"| {s['pct_C']:.0f} / {s['pct_C_ideal']:.0f} | {s['pct_NC']:.0f} | {_num(s['median_t_tc_at_decision_s'], 1)} "
            f"| {s['pct_nmac_avoid']:.0f} / {s['pct_nmac_avoid_ideal']:.0f} / {s['pct_nmac_no_avoid']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def _num(v: float, nd: int = 0) -> str:
    return "–" if not math.isfinite(v) else f"{v:.{nd}f}"


def write_vision_summary(out: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Write ``summary.csv``, ``summary.md``, ``detection_ranges.png``, ``decision_vs_cpa.png`` and
    ``report.html`` (table and figures, self-contained) into ``out``; return the summary rows."""
    import io

    import numpy as np

    from ..report import Report, plot_decision_vs_cpa, plot_detection_ranges

    out = Path(out)
    table = load_vision_results(out)
    summary = summarize_vision(table)
    keys = list(summary[0]) if summary else []
    with atomic_open(out / "summary.csv", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(summary)
    md = _md(summary) + "\n" + write_safety(out, table.to_pylist(), title="vision campaign")
    with atomic_open(out / "summary.md") as fh:
        fh.write(md)
    rows = [r for r in table.to_pylist() if r["status"] == "ok"]
    rep = Report("skysentry campaign: vision in the loop")
    rep.section("Summary")
    n_fail = table.num_rows - len(rows)
    rep.text(
        f"{table.num_rows} encounters ({n_fail} failed). Per encounter: range at first detection, the decision and "
        "its true time to collision, minimum separation and NMAC — with vision in the loop and, for the same "
        "camera and thresholds, with the ideal projection."
    )
    rep.table(summary)
    if rows:
        ranges = np.array(
            [np.nan if r["range_at_detection_m"] is None else r["range_at_detection_m"] for r in rows]
        )
        groups = np.array([f"{r['R_m']:g} m" for r in rows])
        fig1 = plot_detection_ranges(ranges, groups=groups, group_label="R", title="range at first detection")
        cpa = np.array([r["cpa"] for r in rows] * 2)
        dec = [r["decision"] if r["decision"] in ("C", "NC") else "" for r in rows] + [
            r["ideal_decision"] if r["ideal_decision"] in ("C", "NC") else "" for r in rows
        ]
        grp = np.array(["vision"] * len(rows) + ["ideal"] * len(rows))
        fig2 = plot_decision_vs_cpa(
            cpa, dec, groups=grp, group_label="perception", title="decision against CPA"
        )
        for name, fig in (("detection_ranges.png", fig1), ("decision_vs_cpa.png", fig2)):
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=110)
            with atomic_open(out / name, "wb") as fh:
                fh.write(buf.getvalue())
        rep.section("Figures")
        rep.figure(
            fig1, "Range at first detection (greedy rule, on target) per intruder size; NaN = not detected."
        )
        rep.figure(
            fig2, "Percent C decisions (top) and undecided (bottom) against CPA, vision and ideal perception."
        )
    if rows:
        cols = ("index", "R_m", "V_i_mps", "cpa", "beta_h_deg", "alpha_v_deg", "tau_deg",
                "range_at_detection_m", "decision", "t_tc_true_at_decision", "min_sep_avoid_m",
                "nmac_avoid", "ideal_decision", "ideal_min_sep_avoid_m")  # fmt: skip
        rep.section("Encounters")
        rep.table([{c: r.get(c) for c in cols} for r in rows])
    meta = json.loads((out / "campaign.json").read_text())
    rep.section("Configuration")
    rep.json(meta, caption="campaign configuration (JSON)")
    rep.write(out / "report.html")
    return summary


def load_vision_campaign_config(path: str | os.PathLike[str]) -> VisionCampaignConfig:
    """Read a :class:`VisionCampaignConfig` from JSON: its :meth:`~VisionCampaignConfig.to_dict`, or a
    campaign's ``campaign.json`` (which holds it under ``"campaign"``) to repeat that campaign."""
    p = Path(path)
    try:
        data = read_json(p)
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: not a readable JSON configuration ({exc})") from None
    if isinstance(data, dict) and isinstance(data.get("campaign"), dict):
        data = data["campaign"]
    if not isinstance(data, dict):
        raise InputError(f"{p}: expected a JSON object")
    # saved before the fields existed: those campaigns flew the paper's turn, camera and size rule
    data = {"avoidance": "paper", "variant": "paper", **data}
    return VisionCampaignConfig.from_dict(data)


def campaign_command(args: Any) -> int:
    """``skysentry campaign GRID --perception vision --out DIR [--seed S] [--workers N] [--scheduler ADDR]
    [--vision-config FILE.json]``.

    Runs the vision campaign on :data:`DEFAULT_GRID` (the Table I grid, 3150 encounters, would take hours
    with every frame rendered: 4–6 s of one core per encounter) and writes the Parquet parts,
    ``campaign.json``, ``summary.csv``/``.md``, the two figures and ``report.html`` into ``--out``.
    """
    variant = getattr(args, "variant", None)
    if variant not in ("paper", "perspective", None):
        raise InvalidValueError("--variant: only 'paper' or 'perspective' is available with --perception vision")
    if getattr(args, "turbulence", "none") not in ("none", None):
        raise InvalidValueError("--turbulence: not available with --perception vision (calm air only)")
    if getattr(args, "both_equipped", False):
        raise InvalidValueError("--both-equipped: not available with --perception vision")
    path = getattr(args, "vision_config", None)
    avoidance = getattr(args, "avoidance", None)
    if path:
        cfg = load_vision_campaign_config(path)  # the file's avoidance profile unless --avoidance is given
        if avoidance:
            cfg = dataclasses.replace(cfg, avoidance=avoidance)
        if variant:
            cfg = dataclasses.replace(cfg, variant=variant)
    else:
        cfg = VisionCampaignConfig(
            seed=int(args.seed), avoidance=avoidance or "safe", variant=variant or VisionCampaignConfig.variant
        )
    out = Path(args.out)
    info = run_vision_campaign(
        cfg,
        out,
        workers=args.workers,
        scheduler=args.scheduler,
        show_progress=False if getattr(args, "no_progress", False) else None,
    )
    summary = write_vision_summary(out)
    n = sum(s["n"] for s in summary)
    det = sum(s["detected_pct"] * s["n"] for s in summary if math.isfinite(s["detected_pct"])) / max(n, 1)
    print(
        f"vision: {info['n_encounters']} encounters ({info['n_run']} run, {info['n_resumed']} resumed) in "
        f"{info['wall_s']:.1f} s ({info['s_per_encounter']:.1f} s per encounter); {det:.0f} % detected; "
        f"summary in {out / 'summary.md'}, report {out / 'report.html'}"
    )
    return 0
