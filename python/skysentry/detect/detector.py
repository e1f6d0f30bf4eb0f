"""The streaming detection front end: morphology → HMM filter bank → detection rules.

:class:`Detector` wraps the Rust core (``skysentry._core.Detector``): each :meth:`Detector.step`
borrows the numpy frame without copying, releases the GIL, and runs one fused parallel pass (see
``docs/detection.md``). Memory is fixed after construction.

Examples
--------
>>> from skysentry.detect import Detector
>>> from skysentry.detect.synthetic import make_sequence
>>> frames, truth = make_sequence((60, 80), 40, seed=2)
>>> det = Detector(frames.shape[1:], thresholds={"greedy1": 0.3})
>>> results = list(det.run(frames))
>>> results[-1].frame, det.frame_index
(40, 40)
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from .._numbers import real_number
from .._parallel import ensure_pool
from ..errors import DtypeError, InvalidValueError, ShapeError, StateError
from .config import FLOAT32_MAX, DetectorConfig, check_scale, check_shape
from .realvideo import RealVideoFrontEnd

__all__ = ["Declaration", "Detector", "FrameResult", "HmmFilter", "morphology", "structuring_element"]

_DTYPES = (np.uint8, np.uint16, np.float32)


@dataclass(frozen=True)
class Declaration:
    """Rule ``rule`` crossed its threshold at ``frame`` at pixel ``(row, col)`` with value ``statistic``."""

    frame: int
    rule: str
    row: int
    col: int
    statistic: float


@dataclass(frozen=True)
class FrameResult:
    """Statistics of one frame (k = ``frame``, counted from 1).

    ``greedy1`` = max_i X̂^i (eq. (8)); ``greedy2`` = max_i ζ^i (eq. (9)); ``isd`` = 1 − X̂^{N+1};
    ``isd_log10`` = −log10 X̂^{N+1} (keeps its resolution when ``isd`` has saturated at 1.0). Peaks
    are ``(row, col)``; ``isd_peak`` is the MAP pixel of the filter giving the ISD statistic.
    """

    frame: int
    greedy1: float
    greedy1_peak: tuple[int, int]
    greedy2: float
    greedy2_peak: tuple[int, int]
    isd: float
    isd_log10: float
    isd_peak: tuple[int, int]
    declarations: tuple[Declaration, ...]
    #: real profile: the single-frame baseline on the evidence the filter sees (max over the search
    #: region) and its peak; None in the paper profile (its baseline is the morphology maximum)
    evidence_max: float | None = None
    evidence_peak: tuple[int, int] | None = None
    #: real profile: the scene motion ``(dy, dx)`` applied this frame (None in the paper profile)
    motion: tuple[float, float] | None = None
    #: real profile: the unconfirmed statistics ``{rule: value}`` (the fields above are confirmed)
    raw: dict[str, float] | None = None
    #: real profile: the noise gate's running estimate of the frames' white noise (grey-level steps)
    #: and whether the evidence used ``noise_scales`` this frame; both None with ``noise_gate=None``
    noise_sigma: float | None = None
    coarse: bool | None = None


def _check_frame(frame: Any, arg: str = "frame") -> np.ndarray:
    if not isinstance(frame, np.ndarray):
        raise DtypeError(f"{arg}: expected a numpy array, got {type(frame).__name__}")
    if frame.ndim != 2:
        raise ShapeError(f"{arg}: expected a 2-D array, got {frame.ndim}-D")
    if frame.size == 0:
        raise ShapeError(f"{arg}: array is empty {frame.shape}")
    if frame.dtype.type not in _DTYPES:
        raise DtypeError(f"{arg}: expected dtype uint8, uint16 or float32, got {frame.dtype}")
    if not frame.flags.c_contiguous:
        raise DtypeError(f"{arg}: must be C-contiguous (use numpy.ascontiguousarray)")
    return frame


def _check_frame_range(frame: np.ndarray, scale: float) -> None:
    """Evidence ``b = scale·y + 1`` must stay finite in float32: y ≤ 255 (uint8), 65535 (uint16) or a
    float frame's max − min (the largest morphology output)."""
    if frame.dtype == np.uint8:
        return  # bounded by DetectorConfig (scale × 255)
    if frame.dtype == np.uint16:
        y_max, what = 65535.0, "the uint16 maximum"
    else:
        lo, hi = float(frame.min()), float(frame.max())
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise InvalidValueError("frame: NaN or infinite pixel values")
        y_max, what = hi - lo, "the frame's max − min"
        if y_max > FLOAT32_MAX / 2:  # the morphology output (closing − frame) itself would overflow
            raise InvalidValueError(
                f"frame: pixel values span {lo:.3g} … {hi:.3g}, a range float32 cannot hold "
                f"(max − min must stay below {FLOAT32_MAX / 2:.3g}); rescale the frames"
            )
    check_scale(scale, y_max, what)


def _check_index(index: Any, n: int) -> int:
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise InvalidValueError(f"index: expected an integer filter index, got {index!r}")
    if not 0 <= int(index) < n:
        raise InvalidValueError(f"index: filter {index} out of range (bank of {n})")
    return int(index)


def _check_motion(motion: Any) -> tuple[float, float] | None:
    """``motion`` of :meth:`Detector.step`: None or a pair ``(dy, dx)`` of finite real numbers (numpy's
    too). 'ab' was a ValueError from float('a'), 5 a TypeError, (1.0,) an IndexError, (1, 2, 3) a
    silent (1, 2)."""
    if motion is None:
        return None
    try:
        vals = tuple(motion)
    except TypeError:
        vals = ()
    nums = [real_number(v) for v in vals] if len(vals) == 2 else []
    if isinstance(motion, str | bytes | Mapping) or len(nums) != 2 or None in nums:
        raise InvalidValueError(f"motion: expected None or (dy, dx) as two numbers, got {motion!r}")
    dy, dx = nums
    if not (math.isfinite(dy) and math.isfinite(dx)):
        raise InvalidValueError(f"motion: must be finite, got {motion!r}")
    return dy, dx


def _check_mask_shapes(cfg: DetectorConfig, shape: tuple[int, int]) -> None:
    for name in ("mask", "search_mask"):
        m = getattr(cfg, name)
        if m is not None and m.shape != shape:
            raise ShapeError(f"{name}: shape {m.shape} does not match the frame shape {shape}")


def morphology(image: np.ndarray, *, se: str = "rect:5", polarity: str = "dark") -> np.ndarray:
    """Morphological pre-processing (Section II-A) of one frame, float32 grey levels.

    ``'dark'``: bottom-hat ``[I ⊕ S] ⊖ S − I``; ``'bright'``: top-hat ``I − [I ⊖ S] ⊕ S``; ``'both'``:
    per-pixel max. Pixels outside the image are ignored (OpenCV's ``morphologyEx`` default).
    """
    DetectorConfig(polarity=polarity, se=se)  # validates with argument names
    return _core.morphology(_check_frame(image, "image"), se=se, polarity=polarity)


def structuring_element(se: str) -> np.ndarray:
    """The structuring element ``se`` as a boolean mask."""
    DetectorConfig(se=se)
    return _core.structuring_element(se)


class Detector:
    """Streaming detector over ``shape = (H, W)`` frames.

    Parameters
    ----------
    shape
        Frame shape ``(H, W)``; every frame must have it.
    config
        A :class:`DetectorConfig` (default: the paper's settings).
    **overrides
        Fields of :class:`DetectorConfig` replacing those of ``config`` (without ``config``: the
        fields of a new ``DetectorConfig(**overrides)``, whose profile-dependent defaults follow
        ``profile``).

    Notes
    -----
    Threading contract: a detector is one stream of frames, stepped by one thread at a time. A call
    to :meth:`step`, :meth:`reset` or :meth:`posterior` while another thread is inside one of them
    raises :class:`~skysentry.errors.StateError` (never a silent race); serialise the calls yourself
    or use one detector per thread (docs/errors.md). Detectors on different threads run in parallel:
    the Rust core releases the GIL.
    """

    def __init__(
        self, shape: tuple[int, int], config: DetectorConfig | None = None, **overrides: Any
    ) -> None:
        if config is not None and not isinstance(config, DetectorConfig):
            raise InvalidValueError(f"config: expected a DetectorConfig, got {type(config).__name__}")
        ensure_pool()  # the process's first detector decides the main thread's place in the pool
        names = {f.name for f in dataclasses.fields(DetectorConfig)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise InvalidValueError(f"unknown detector option(s): {', '.join(unknown)}")
        if config is None:
            # built from the overrides, so that e.g. profile="paper" resolves the paper's defaults
            cfg = DetectorConfig(**overrides)
        else:
            cfg = dataclasses.replace(config, **overrides) if overrides else config
        h, w = check_shape(shape)
        _check_mask_shapes(cfg, (h, w))
        self._config = cfg
        self._shape = (h, w)
        self._dtype: np.dtype | None = None
        self._lock = threading.Lock()
        self._frame = 0
        self._real: RealVideoFrontEnd | None = None
        if cfg.profile == "real":
            sh, sw = _core.structuring_element(cfg.se).shape
            if h < sh or w < sw:  # as the paper profile's core refuses it, at construction
                raise ShapeError(f"frame: {h}x{w} is smaller than the structuring element ({sh}x{sw})")
            self._real = RealVideoFrontEnd((h, w), cfg)
            return
        self._core = _core.Detector(
            h,
            w,
            polarity=cfg.polarity,
            se=cfg.se,
            patches=cfg.patches(),
            p_enter=float(cfg.p_enter),
            p_exit=float(cfg.p_exit),
            scale=float(cfg.scale),
            thresholds=dict(cfg.thresholds),
            mask=cfg.mask,
            search_mask=cfg.search_mask,
        )

    @property
    def config(self) -> DetectorConfig:
        return self._config

    @property
    def shape(self) -> tuple[int, int]:
        return self._shape

    @property
    def frame_index(self) -> int:
        """Index of the last frame processed (0 before the first)."""
        if self._real is not None:
            return self._frame
        return int(self._core.frame_index)

    @property
    def n_filters(self) -> int:
        if self._real is not None:
            return self._real.n_filters
        return int(self._core.n_filters)

    def step(self, frame: np.ndarray, *, motion: tuple[float, float] | None = None) -> FrameResult:
        """Process one frame (2-D uint8/uint16/float32, C-contiguous) and return its statistics.

        ``motion`` (real profile): the scene's shift ``(dy, dx)`` in pixels since the previous frame
        when it is known from outside (e.g. the autopilot's attitude change), instead of the image
        estimate.

        Raises
        ------
        ShapeError
            Not 2-D, empty, or a shape different from the detector's.
        DtypeError
            Unsupported dtype, not C-contiguous, or a dtype different from the first frame's.
        InvalidValueError
            NaN or infinite pixels, or pixels so large that ``scale·y + 1`` overflows float32 (the
            detector state is then unchanged); a ``motion`` that is not two finite numbers.
        StateError
            Another thread is inside :meth:`step` of this detector. A detector is a stream: one
            thread steps it (or serialise the calls yourself); use one detector per thread otherwise.
        """
        _check_frame(frame)
        if motion is not None:
            motion = _check_motion(motion)
        if frame.shape != self._shape:
            raise ShapeError(
                f"frame: shape {frame.shape} differs from the detector's {self._shape} (changed mid-stream?)"
            )
        if self._dtype is not None and frame.dtype != self._dtype:
            raise DtypeError(f"frame: dtype changed mid-stream from {self._dtype} to {frame.dtype}")
        if self._real is not None:
            _check_frame_range(frame, 0.0)  # the real profile's evidence is scale-free
            with self._exclusive("step"):
                return self._step_real(frame, motion)
        _check_frame_range(frame, float(self._config.scale))
        # the lock of `_exclusive`, inline: this path runs thousands of times a second, where the
        # context manager's generator costs ≈ 1 µs a frame
        if not self._lock.acquire(blocking=False):
            raise self._busy("step")
        try:
            k, g1, p1, g2, p2, isd, isdl, pi, decl = self._core.step(frame)
        finally:
            self._lock.release()
        self._dtype = frame.dtype
        # positional: the field order of FrameResult (keywords cost ≈ 0.5 µs a frame here)
        return FrameResult(
            k,
            g1,
            p1,
            g2,
            p2,
            isd,
            isdl,
            pi,
            tuple([Declaration(k, rule, r, c, v) for rule, r, c, v in decl]) if decl else (),
        )

    def _step_real(self, frame: np.ndarray, motion: tuple[float, float] | None) -> FrameResult:
        assert self._real is not None
        if frame.dtype == np.float32 and not np.isfinite(frame).all():
            raise InvalidValueError("frame: contains NaN or infinite pixels")
        out = self._real.step(frame, motion)
        self._dtype = frame.dtype
        self._frame += 1
        k = self._frame
        conf = out["confirmed"]
        g1, p1 = conf["greedy1"]
        g2, p2 = conf["greedy2"]
        il, pi = conf["isd_log10"]
        isd = -math.expm1(-il * math.log(10.0)) if math.isfinite(il) else (0.0 if il < 0 else 1.0)
        bv, bp = conf["baseline"]
        values = {"greedy1": g1, "greedy2": g2, "isd": isd, "isd_log10": il, "baseline": bv}
        peaks = {"greedy1": p1, "greedy2": p2, "isd": pi, "isd_log10": pi, "baseline": bp}
        decl = tuple(
            Declaration(k, rule, int(peaks[rule][0]), int(peaks[rule][1]), float(values[rule]))
            for rule, h in self._config.thresholds.items()
            if values[rule] >= h
        )
        return FrameResult(
            frame=k,
            greedy1=float(g1),
            greedy1_peak=p1,
            greedy2=float(g2),
            greedy2_peak=p2,
            isd=float(isd),
            isd_log10=float(il),
            isd_peak=pi,
            declarations=decl,
            evidence_max=float(bv),
            evidence_peak=bp,
            motion=out["motion"],
            raw={r: v for r, (v, _p) in out["raw"].items()},
            noise_sigma=out["noise"]["sigma"],
            coarse=out["noise"]["coarse"],
        )

    @contextlib.contextmanager
    def _exclusive(self, what: str) -> Iterator[None]:
        """One call at a time: the Rust state is borrowed mutably while the GIL is released."""
        if not self._lock.acquire(blocking=False):
            raise self._busy(what)
        try:
            yield
        finally:
            self._lock.release()

    @staticmethod
    def _busy(what: str) -> StateError:
        return StateError(
            f"{what}: another thread is using this Detector; a detector is one stream, stepped by one "
            "thread at a time (serialise the calls, or use one Detector per thread)"
        )

    def run(self, frames: Iterable[np.ndarray]) -> Iterator[FrameResult]:
        """Step every frame of ``frames`` lazily, yielding each result."""
        for f in frames:
            yield self.step(f)

    def reset(self) -> None:
        """Back to the initial condition π = 1/(N+1), frame 0 (the configuration is kept)."""
        with self._exclusive("reset"):
            if self._real is not None:
                self._real.reset()
                self._frame = 0
            else:
                self._core.reset()
            self._dtype = None

    def posterior(self, index: int = 0) -> np.ndarray:
        """Copy of the pixel posterior X̂^i (float32, ``(H, W)``) of filter ``index`` of the bank
        (real profile: motion hypotheses of ``config.bank`` outer, patches inner)."""
        i = _check_index(index, self.n_filters)
        with self._exclusive("posterior"):
            if self._real is not None:
                return self._real.posterior(i)
            return self._core.posterior(i)

    def _min_log_out(self) -> float:
        if self._real is not None:
            return self._real.log_out_min()
        return min(self._core.log_out(i) for i in range(self.n_filters))

    @property
    def out_of_image_probability(self) -> float:
        """X̂^{N+1} (the smallest over the bank: the filter the ISD statistic uses)."""
        return math.exp(self._min_log_out())

    @property
    def out_of_image_log10(self) -> float:
        """log10 X̂^{N+1} (carried in log form: exact far below 1e−300)."""
        return self._min_log_out() / math.log(10.0)

    def morphology_output(self) -> np.ndarray:
        """Copy of the last frame's morphology output (float32 grey levels, ``(H, W)``; zeros before
        the first frame and after a failed step)."""
        if self._real is not None:
            return self._real.hat.copy()
        return self._core.morphology_output()


class HmmFilter:
    """The HMM filter bank of eqs. (1)–(2) alone, stepped on measurement images ``y`` (float32 ≥ 0).

    Exposed for tests, benchmarks and research; :class:`Detector` is the front end.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        *,
        patch: Any = "paper",
        p_stay: float | None = 0.5,
        p_enter: float = 0.01,
        p_exit: float = 0.01,
        scale: float = 1.0,
        mask: np.ndarray | None = None,
        search_mask: np.ndarray | None = None,
    ) -> None:
        ensure_pool()
        cfg = DetectorConfig(
            profile="paper",
            patch=patch,
            p_stay=p_stay,
            p_enter=p_enter,
            p_exit=p_exit,
            scale=scale,
            mask=mask,
            search_mask=search_mask,
            se="rect:1",
        )
        h, w = check_shape(shape)
        _check_mask_shapes(cfg, (h, w))
        self._shape = (h, w)
        self._core = _core.HmmFilter(
            h,
            w,
            patches=cfg.patches(),
            p_enter=float(p_enter),
            p_exit=float(p_exit),
            scale=float(scale),
            mask=cfg.mask,
            search_mask=cfg.search_mask,
        )

    def step(self, y: np.ndarray) -> list[tuple[float, tuple[int, int], float, tuple[int, int], float]]:
        """One step; per filter ``(greedy1, peak, greedy2, peak, ln X̂^{N+1})``."""
        if not isinstance(y, np.ndarray) or y.dtype != np.float32:
            raise DtypeError("y: expected a float32 numpy array")
        if y.shape != self._shape:
            raise ShapeError(f"y: shape {y.shape} differs from {self._shape}")
        return self._core.step(np.ascontiguousarray(y))

    def reset(self) -> None:
        self._core.reset()

    def posterior(self, index: int = 0) -> np.ndarray:
        return self._core.posterior(_check_index(index, int(self._core.n_filters)))

    def log_out(self, index: int = 0) -> float:
        """ln X̂^{N+1} of filter ``index``."""
        return float(self._core.log_out(_check_index(index, int(self._core.n_filters))))
