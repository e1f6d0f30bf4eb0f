"""The evaluator: run the detector once per sequence, keep per-frame statistics, score ZFA thresholds.

The detector is run once per sequence and every frame's statistic and peak pixel of every rule is kept
(a declaration uses the peak pixel of its rule), so the zero-false-alarm thresholds of
:mod:`skysentry.evaluate.zfa` are computed exactly instead of by a threshold sweep.

Rules scored: ``greedy1`` (eq. (8): max_i X̂_k^i), ``greedy2`` (eq. (9): max_i ζ^i(X̂_k)), ``isd`` (the
baseline ISD rule of seed 000's ref. [14]: 1 − X̂_k^{N+1}; scored on the detector's
``isd_log10 = −log10 X̂_k^{N+1}``, a strictly increasing function of it, because 1 − X̂^{N+1} rounds to
1.0 in floating point once the filter is confident — thresholds of ``isd`` are therefore reported on the
−log10 scale), and ``baseline`` (single-frame: the maximum of the morphology output of the frame, at
its arg-max; no temporal filter — in the real-video profile the maximum of the evidence the filter
sees, after normalisation and clutter suppression, confirmed like the other rules, so the comparison
asks only what the temporal filter adds).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import progress
from ..errors import DtypeError, InputError, InvalidValueError, ShapeError
from .dataset import Dataset, SequenceInfo, Truth, load_dataset
from .events import DEFAULT_GAP_S
from .fusion import UnionZfaResult, score_union_zfa, unions_for
from .rules import ALL_RULES, DEFAULT_RULES, RULE_COLUMN, RULE_LABEL
from .tables import STAT_COLUMNS, read_statistics, write_statistics
from .zfa import VIEWS, RuleTrack, ZfaResult, score_rule

__all__ = [
    "ALL_RULES",
    "DEFAULT_RULES",
    "RULE_COLUMN",
    "RULE_LABEL",
    "STAT_COLUMNS",
    "EvaluateConfig",
    "StatisticsSet",
    "Evaluation",
    "evaluate_dataset",
    "collect_statistics",
    "evaluate_tracks",
    "extract_statistics",
    "noise_summary",
    "read_statistics",
    "write_statistics",
]


@dataclass(frozen=True, kw_only=True)
class EvaluateConfig:
    """Options of an evaluation (saved as ``config.json`` next to the results).

    Parameters
    ----------
    rules : tuple of str
        Rules to score (from :data:`ALL_RULES`).
    margin : float
        Pixels by which the truth box is grown before a declaration counts as correct.
    polarity : str
        ``'auto'`` (each sequence's ``meta.json``), ``'dark'``, ``'bright'`` or ``'both'``.
    sky : str
        ``'auto'``: estimate a sky mask per sequence (used only where the frames have ground);
        ``'off'``: search the whole frame. A ``mask.png`` in a sequence folder, or ``mask``, overrides it.
    mask : str or None
        Path of a user mask image (non-zero = search) applied to every sequence of that size.
    sky_margin : int
        Margin (pixels) of the automatic sky mask.
    sky_ground : str or None
        Brightness prior of the automatic sky mask's ground (:mod:`skysentry.detect.sky`, steps 2
        and 5): ``'auto'`` (from each sequence's ``meta.json`` sensor — ``'darker'`` for a visible
        camera, ``'any'`` for thermal imagery or no sensor given:
        :func:`skysentry.detect.sky.ground_prior`), ``'any'`` (no prior), ``'darker'`` or
        ``'brighter'``. None (default): the detector profile's — ``'auto'`` for the real-video profile
        (measured in docs/evaluation.md, "A brightness prior for the sky mask": on the dev + real clips
        and on ``paper15`` it detects more than ``'any'``), ``'any'`` for the paper profile, whose
        ``paper15`` numbers were measured with that mask. Resolved when the configuration is made.
    border : int
        Width of the band along the image border that is not searched (the morphology there sees padded
        data, and the HMM's transition patch piles probability against the top edge); 0 = search all.
    evidence_border : int
        Width of the band that gets no evidence (``b = 1``), ≤ ``border``. Between the two bands the
        filter keeps its evidence but is not searched, so a cloud streak cut by the searched region's
        edge does not look compact to eq. (9) (default 2: the rows a 5×5 bottom-hat's padding reaches
        most).
    detector : dict
        Overrides of :class:`skysentry.detect.DetectorConfig` (``se``, ``patch``, ``p_enter``, ...).
    keep_going : bool
        Score the valid sequences when some are invalid (their errors are reported).
    figure_sequence : str or None
        Sequence shown in the Fig. 5-like plot (default: the first with a target).
    gap_s : float
        Gaps (seconds) of up to this inside one false-alarm event (:mod:`skysentry.evaluate.events`).
    review_worst : int
        False alarms per rule on the review page (:mod:`skysentry.evaluate.review`).
    late_s : float
        A target first declared more than this many seconds after it appears is *late* on the review page.
    """

    rules: tuple[str, ...] = DEFAULT_RULES
    margin: float = 3.0
    polarity: str = "auto"
    sky: str = "auto"
    mask: str | None = None
    sky_margin: int = 4
    sky_ground: str | None = None
    border: int = 4
    evidence_border: int = 2
    detector: dict[str, Any] = field(default_factory=dict)
    keep_going: bool = False
    figure_sequence: str | None = None
    gap_s: float = DEFAULT_GAP_S
    review_worst: int = 10
    late_s: float = 2.0

    def __post_init__(self) -> None:
        bad = [r for r in self.rules if r not in ALL_RULES]
        if bad or not self.rules:
            raise InvalidValueError(
                f"rules: unknown rule(s) {', '.join(bad) or '(none given)'} (expected {', '.join(ALL_RULES)})"
            )
        if not (isinstance(self.margin, int | float) and math.isfinite(self.margin) and self.margin >= 0):
            raise InvalidValueError(f"margin must be a finite number >= 0, got {self.margin!r}")
        if self.polarity not in ("auto", "dark", "bright", "both"):
            raise InvalidValueError(
                f"polarity must be 'auto', 'dark', 'bright' or 'both', got {self.polarity!r}"
            )
        if self.sky not in ("auto", "off"):
            raise InvalidValueError(f"sky must be 'auto' or 'off', got {self.sky!r}")
        from ..detect.sky import GROUND_OPTIONS, ground_option_for_profile

        profile = self.detector.get("profile", "real") if isinstance(self.detector, dict) else "real"
        object.__setattr__(self, "sky_ground", ground_option_for_profile(self.sky_ground, profile))
        if self.sky_ground not in GROUND_OPTIONS:
            raise InvalidValueError(
                f"sky_ground must be 'auto', 'any', 'darker' or 'brighter', got {self.sky_ground!r}"
            )
        for name in ("sky_margin", "border", "evidence_border"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise InvalidValueError(f"{name} must be a non-negative integer, got {v!r}")
        for name in ("gap_s", "late_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise InvalidValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if (
            isinstance(self.review_worst, bool)
            or not isinstance(self.review_worst, int)
            or self.review_worst < 0
        ):
            raise InvalidValueError(f"review_worst must be a non-negative integer, got {self.review_worst!r}")
        if self.evidence_border > self.border:
            raise InvalidValueError(
                f"evidence_border ({self.evidence_border}) must not exceed border ({self.border})"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Evaluation:
    """Results of an evaluation: per rule and view a :class:`ZfaResult`, plus bookkeeping."""

    results: dict[tuple[str, str], ZfaResult]
    truths: dict[str, Truth]
    tracks: dict[str, dict[str, RuleTrack]]
    fps: dict[str, float]
    errors: dict[str, str] = field(default_factory=dict)
    masks: dict[str, str] = field(default_factory=dict)  # sequence → 'auto', 'none', 'user', 'file'
    sequences: dict[str, SequenceInfo] = field(default_factory=dict)  # where the frames are (review page)
    #: the real profile's noise gate per sequence (:func:`noise_summary`; absent when it was off)
    noise: dict[str, dict[str, float]] = field(default_factory=dict)
    #: fused alarms (:mod:`skysentry.evaluate.fusion`) per (name, view), at their rules' ZFA thresholds
    unions: dict[tuple[str, str], UnionZfaResult] = field(default_factory=dict)

    def summary_rows(self) -> list[dict[str, object]]:
        return [r.summary() for r in (*self.results.values(), *self.unions.values())]

    def sequence_rows(self) -> list[dict[str, object]]:
        return [s.to_dict() for r in (*self.results.values(), *self.unions.values()) for s in r.sequences]

    def noise_line(self, most: int = 8) -> str | None:
        """One line on the real profile's noise gate over the evaluated sequences (None when it was
        off or the profile is the paper's): in how many the evidence used the coarse scales, the
        sequences with the largest share of such frames (at most ``most``), and the range of the
        per-sequence median noise estimates."""
        if not self.noise:
            return None
        opened = sorted(
            ((v["coarse_fraction"], k) for k, v in self.noise.items() if v["coarse_fraction"] > 0),
            key=lambda t: (-t[0], t[1]),
        )
        sig = [v["sigma_median"] for v in self.noise.values()]
        head = (
            f"noise gate: coarse evidence scales in {len(opened)} of {len(self.noise)} sequences; "
            f"median noise per sequence {min(sig):.2f}–{max(sig):.2f} grey-level steps"
        )
        if not opened:
            return head
        shown = ", ".join(f"{k} {100 * f:.0f} %" for f, k in opened[:most])
        more = f", and {len(opened) - most} more" if len(opened) > most else ""
        return f"{head} ({shown}{more} of their frames)"


# -- statistics ----------------------------------------------------------------------------------------
def _load_mask(path: str | os.PathLike[str], shape: tuple[int, int]) -> np.ndarray:
    import cv2

    p = Path(path)
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{p}: cannot read mask image")
    if img.shape != shape:
        raise InputError(f"{p}: mask is {img.shape[1]}x{img.shape[0]}, frames are {shape[1]}x{shape[0]}")
    return img > 0


def _peak(pk: Any) -> tuple[int, int]:
    if pk is None:
        return (-1, -1)
    r, c = pk
    return int(r), int(c)


def extract_statistics(seq: SequenceInfo, config: EvaluateConfig) -> tuple[dict[str, np.ndarray], str]:
    """Run the detector over one sequence; return the per-frame statistics table and the mask kind used.

    Table columns: :data:`STAT_COLUMNS` (rows and columns of each rule's peak pixel; -1 when none).
    """
    from ..detect import Detector, DetectorConfig
    from ..detect.sky import floors_for_profile, resolve_ground_prior, sky_mask_for_source
    from ._frames import read_frames

    frames = read_frames(seq.source)
    try:
        first = next(iter(frames))
    except StopIteration:
        raise InputError(f"{seq.source}: no frames") from None
    shape = first.shape[:2]
    check_truth_in_frame(seq, shape)
    mask: np.ndarray | None = None
    kind = "none"
    if config.mask is not None:
        mask, kind = _load_mask(config.mask, shape), "user"
    elif seq.mask_path is not None:
        mask, kind = _load_mask(seq.mask_path, shape), "file"
    elif config.sky == "auto":
        ground = resolve_ground_prior(config.sky_ground, seq.meta.get("sensor"))
        profile = config.detector.get("profile", "real")
        mask = sky_mask_for_source(
            seq.source, margin=config.sky_margin, ground=ground, **floors_for_profile(profile)
        )
        kind = "auto" if mask is not None else "none"
    search: np.ndarray | None = None
    if config.border > 0:
        if 2 * config.border >= min(shape):
            raise InvalidValueError(f"border={config.border} leaves nothing of a {shape[1]}x{shape[0]} frame")

        def inner(b: int) -> np.ndarray:
            m = np.zeros(shape, dtype=bool)
            m[b : shape[0] - b, b : shape[1] - b] = True
            return m

        sky = mask
        search = inner(config.border) if sky is None else (sky & inner(config.border))
        mask = inner(config.evidence_border) if sky is None else (sky & inner(config.evidence_border))
        if not search.any():
            raise InvalidValueError(
                f"{seq.source}: the sky mask and border={config.border} leave no pixel to search"
            )
    polarity = seq.polarity if config.polarity == "auto" else config.polarity
    overrides = dict(config.detector)
    overrides["polarity"] = polarity
    if mask is not None:
        overrides["mask"] = mask
    if search is not None and (mask is None or (search != mask).any()):
        overrides["search_mask"] = search
    det_cfg = DetectorConfig(**overrides)
    searched = search if search is not None else mask  # the region the rules and the baseline search
    det = Detector(shape, det_cfg)
    n = seq.n_frames
    table = {c: np.full(n, np.nan) for c in STAT_COLUMNS}
    table["frame"] = np.arange(n, dtype=np.float64)

    def _all() -> Any:
        yield first
        yield from frames

    k = -1
    for k, frame in enumerate(progress(_all(), total=n, desc=seq.name, unit="frame")):
        if k >= n:
            raise InputError(f"{seq.source}: more frames than the {n} rows of {seq.path / 'truth.csv'}")
        res = det.step(frame)
        table["greedy1"][k] = res.greedy1
        table["greedy1_row"][k], table["greedy1_col"][k] = _peak(res.greedy1_peak)
        table["greedy2"][k] = res.greedy2
        table["greedy2_row"][k], table["greedy2_col"][k] = _peak(res.greedy2_peak)
        table["isd"][k] = res.isd
        table["isd_log10"][k] = res.isd_log10
        table["isd_row"][k], table["isd_col"][k] = _peak(res.isd_peak)
        if res.noise_sigma is not None:  # the real profile's noise gate (NaN when off or paper)
            table["noise_sigma"][k] = res.noise_sigma
            table["coarse"][k] = 1.0 if res.coarse else 0.0
        if res.evidence_max is not None and res.evidence_peak is not None:
            # real profile: the single-frame baseline on the evidence the filter sees (confirmed)
            table["baseline"][k] = res.evidence_max
            table["baseline_row"][k], table["baseline_col"][k] = res.evidence_peak
            continue
        morph = np.asarray(det.morphology_output(), dtype=np.float64).reshape(shape)
        if searched is not None:
            morph = np.where(searched, morph, -np.inf)
        idx = int(np.argmax(morph))
        table["baseline"][k] = morph.flat[idx]
        table["baseline_row"][k], table["baseline_col"][k] = divmod(idx, shape[1])
    if k + 1 != n:
        raise InputError(f"{seq.source}: {k + 1} frames read but {seq.path / 'truth.csv'} has {n} rows")
    return table, kind


def check_truth_in_frame(seq: Any, shape: tuple[int, ...]) -> None:
    """A target centre more than one frame size outside the frame is a broken truth file (wrong
    columns, units or image size), not a target entering the view: refuse it, naming file and row."""
    h, w = int(shape[0]), int(shape[1])
    t = seq.truth
    x, y = np.asarray(t.x, dtype=float), np.asarray(t.y, dtype=float)
    bad = np.asarray(t.present, dtype=bool) & ((x < -w) | (x > 2 * w) | (y < -h) | (y > 2 * h))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{seq.path / 'truth.csv'}: frame {k}: target centre ({x[k]:g}, {y[k]:g}) lies far outside the "
            f"{w}x{h} frame ({int(bad.sum())} such row(s))"
        )


def tracks_from_table(table: dict[str, np.ndarray], rules: tuple[str, ...]) -> dict[str, RuleTrack]:
    """Per-rule :class:`RuleTrack` from a statistics table."""
    out = {}
    for r in rules:
        col = RULE_COLUMN[r]
        base = "isd" if r in ("isd", "isd_log10") else r
        out[r] = RuleTrack(stat=table[col], row=table[f"{base}_row"], col=table[f"{base}_col"])
    return out


# -- scoring -------------------------------------------------------------------------------------------
def evaluate_tracks(
    tracks: dict[str, dict[str, RuleTrack]],
    truths: dict[str, Truth],
    fps: dict[str, float],
    *,
    rules: tuple[str, ...],
    margin: float,
) -> dict[tuple[str, str], ZfaResult]:
    """Score every rule in both views from per-sequence tracks (``tracks[seq][rule]``)."""
    out = {}
    for rule in rules:
        per_seq = {name: t[rule] for name, t in tracks.items()}
        for view in VIEWS:
            out[(rule, view)] = score_rule(rule, per_seq, truths, fps, margin=margin, view=view)
    return out


@dataclass
class StatisticsSet:
    """Per-frame statistics of the sequences of one or several data sets (``tracks[seq][rule]``).

    The input of every threshold-setting and scoring step (ZFA, calibration, fixed thresholds, the
    operating curve): those are post-processing of these tables.
    """

    tracks: dict[str, dict[str, RuleTrack]] = field(default_factory=dict)
    truths: dict[str, Truth] = field(default_factory=dict)
    fps: dict[str, float] = field(default_factory=dict)
    masks: dict[str, str] = field(default_factory=dict)
    polarities: dict[str, str] = field(default_factory=dict)
    sequences: dict[str, SequenceInfo] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    noise: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def hours(self) -> float:
        """Hours of video: Σ frames / fps / 3600 over the sequences."""
        return sum(self.truths[n].n_frames / self.fps[n] for n in self.truths) / 3600.0

    def update(self, other: StatisticsSet) -> None:
        for name in ("tracks", "truths", "fps", "masks", "polarities", "sequences", "errors", "noise"):
            getattr(self, name).update(getattr(other, name))


def collect_statistics(
    ds: Dataset,
    cfg: EvaluateConfig,
    *,
    out: Path | None = None,
    show_progress: bool | None = None,
    prefix: str = "",
    cache: str | os.PathLike[str] | None = None,
) -> StatisticsSet:
    """Run the detector over every sequence of ``ds`` (:func:`extract_statistics`); with ``out``, write
    ``out/stats/SEQ.csv``. Sequence keys are ``prefix + name`` (distinct keys when data sets are pooled).
    With ``cache`` (a folder), tables are reused when nothing they depend on changed
    (:mod:`skysentry.evaluate.cache`)."""
    from .cache import load_cached, store_cached

    st = StatisticsSet(errors={prefix + k: v for k, v in ds.errors.items()})
    for seq in progress(
        ds.sequences, total=len(ds.sequences), desc="sequences", unit="seq", enable=show_progress
    ):
        key = prefix + seq.name
        hit = load_cached(cache, seq, cfg) if cache is not None else None
        try:
            try:
                table, kind = hit if hit is not None else extract_statistics(seq, cfg)
            except (ShapeError, DtypeError) as exc:
                # the frames themselves (too small, a dtype or size that changes mid-stream): a bad input
                # file like any other, named, and skipped with --keep-going
                msg = str(exc)
                raise InputError(msg if msg.startswith(str(seq.source)) else f"{seq.source}: {msg}") from None
        except InputError as exc:
            if not cfg.keep_going:
                raise
            st.errors[key] = str(exc)
            continue
        if cache is not None and hit is None:
            store_cached(cache, seq, cfg, table, kind)
        if out is not None:
            write_statistics(out / "stats" / f"{seq.name}.csv", table)
        st.tracks[key] = tracks_from_table(table, cfg.rules)
        st.truths[key] = seq.truth
        st.fps[key] = seq.fps
        st.masks[key] = kind
        st.polarities[key] = seq.polarity if cfg.polarity == "auto" else cfg.polarity
        st.sequences[key] = seq
        gate = noise_summary(table)
        if gate is not None:
            st.noise[key] = gate
    return st


def noise_summary(table: dict[str, np.ndarray]) -> dict[str, float] | None:
    """The noise gate over one sequence's statistics table: the median of the running noise estimate
    (grey-level steps) and the fraction of frames whose evidence used the coarse scales; None when
    the table has no estimate (paper profile, gate off, a table from before the gate)."""
    sigma = np.asarray(table.get("noise_sigma", ()), dtype=np.float64)
    coarse = np.asarray(table.get("coarse", ()), dtype=np.float64)
    ok = np.isfinite(sigma)
    if not ok.any():
        return None
    return {
        "sigma_median": float(np.median(sigma[ok])),
        "coarse_fraction": float(np.mean(coarse[ok] > 0.5)),
    }


def evaluate_dataset(
    dataset: str | os.PathLike[str] | Dataset,
    config: EvaluateConfig | None = None,
    *,
    out_dir: str | os.PathLike[str] | None = None,
    show_progress: bool | None = None,
    thresholds: Any = None,
    stats_cache: str | os.PathLike[str] | None = None,
) -> Evaluation:
    """Evaluate a data set: statistics per sequence, ZFA thresholds, tables and figures (if ``out_dir``).

    ``thresholds`` (a :class:`skysentry.detect.thresholds_file.ThresholdsFile`, already checked against
    ``config``) adds the scores at those fixed thresholds to the written report (``fixed_*.csv/.md``, the
    operating curve's marks and the review page); ``stats_cache`` reuses statistics tables
    (:mod:`skysentry.evaluate.cache`).
    """
    cfg = config or EvaluateConfig()
    ds = dataset if isinstance(dataset, Dataset) else load_dataset(dataset, keep_going=cfg.keep_going)
    names = sorted(seq.name for seq in ds.sequences)
    if cfg.figure_sequence is not None and cfg.figure_sequence not in names:
        raise InvalidValueError(
            f"--figure-sequence: no sequence {cfg.figure_sequence!r} in the data set ({', '.join(names)})"
        )
    out = Path(out_dir) if out_dir is not None else None
    st = collect_statistics(ds, cfg, out=out, show_progress=show_progress, cache=stats_cache)
    if not st.tracks:
        raise InputError(f"{ds.root}: no sequence could be evaluated ({len(st.errors)} error(s))")
    ev = evaluation_from_statistics(st, cfg)
    if out is not None:
        from .report import write_report

        write_report(ev, cfg, out, thresholds=thresholds)
    return ev


def evaluation_from_statistics(st: StatisticsSet, cfg: EvaluateConfig) -> Evaluation:
    """ZFA scores of every rule in both views from a :class:`StatisticsSet`."""
    results = evaluate_tracks(st.tracks, st.truths, st.fps, rules=cfg.rules, margin=cfg.margin)
    unions = {
        (name, view): score_union_zfa(
            name, parts, results, st.tracks, st.truths, st.fps, margin=cfg.margin, view=view
        )
        for name, parts in unions_for(cfg.rules).items()
        for view in VIEWS
    }
    return Evaluation(
        results=results,
        truths=st.truths,
        tracks=st.tracks,
        fps=st.fps,
        errors=st.errors,
        masks=st.masks,
        sequences=st.sequences,
        noise=st.noise,
        unions=unions,
    )
