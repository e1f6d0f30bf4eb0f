"""Property: ``Detector.step`` never yields a NaN statistic for an accepted input and configuration.

Hypothesis draws the dtype (uint8, uint16, float32), pixel values up to each dtype's extremes (float32:
±FLT_MAX, subnormals, signed zeros), the scale up to the largest the configuration accepts, masks and
polarities. Every frame is either refused with a typed skysentry error (and the detector stays usable)
or gives statistics that are all non-NaN; Greedy 1 and ISD stay in [0, 1], Greedy 2 in [−1, 1]
(docs/errors.md: overflow is an error up front, never a silent NaN state).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from skysentry.detect import Detector, DetectorConfig
from skysentry.detect.config import FLOAT32_MAX
from skysentry.errors import InvalidValueError, SkysentryError

F32 = np.finfo(np.float32)
SHAPES = st.tuples(st.integers(1, 12), st.integers(1, 12))


def _elements(dtype: np.dtype) -> st.SearchStrategy:
    if dtype == np.float32:
        # exact float32 values (hypothesis ≥ 6.1xx refuses a Python float that float32 cannot hold)
        extremes = st.sampled_from(
            [float(np.float32(v)) for v in (F32.max, -F32.max, F32.tiny, -0.0, 0.0, 1e-45, 3e38, -3e38, 1e30)]
        )
        return st.one_of(
            st.floats(-1e6, 1e6, width=32),
            st.floats(width=32, allow_nan=False, allow_infinity=False),
            extremes,
        )
    info = np.iinfo(dtype)
    return st.one_of(st.integers(info.min, info.max), st.sampled_from([info.min, info.max]))


@st.composite
def case(draw: st.DrawFn) -> tuple[DetectorConfig, list[np.ndarray]]:
    dtype = np.dtype(draw(st.sampled_from([np.uint8, np.uint16, np.float32])))
    shape = draw(SHAPES)
    frames = draw(st.lists(hnp.arrays(dtype, shape, elements=_elements(dtype)), min_size=1, max_size=4))
    scale = draw(
        st.one_of(
            st.sampled_from([0.0, 1.0, 1.0 / 256, 1e-30, 1e30, FLOAT32_MAX / 1024]),
            st.floats(0.0, FLOAT32_MAX / 512, allow_nan=False),
        )
    )
    mask = draw(st.one_of(st.none(), hnp.arrays(np.bool_, shape).filter(lambda m: bool(m.any()))))
    polarity = draw(st.sampled_from(["dark", "bright", "both"]))
    se = draw(st.sampled_from(["rect:1", "rect:3", "rect:5", "disk:1"]))
    p_enter = draw(st.sampled_from([0.0, 0.01, 1.0]))
    p_exit = draw(st.sampled_from([0.0, 0.01, 1.0]))
    cfg = DetectorConfig(scale=scale, mask=mask, polarity=polarity, se=se, p_enter=p_enter, p_exit=p_exit)
    return cfg, frames


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case())
def test_step_never_yields_nan(c: tuple[DetectorConfig, list[np.ndarray]]) -> None:
    cfg, frames = c
    try:
        det = Detector(frames[0].shape, cfg)
    except SkysentryError:  # e.g. a frame smaller than the structuring element: refused, typed
        return
    for f in frames:
        try:
            r = det.step(f)
        except InvalidValueError:
            continue  # refused up front; the state is unchanged and the next frame may be stepped
        for name in ("greedy1", "greedy2", "isd", "isd_log10"):
            v = getattr(r, name)
            assert not math.isnan(v), (name, f.dtype, cfg.scale, float(f.min()), float(f.max()))
        assert 0.0 <= r.greedy1 <= 1.0 + 1e-6
        assert -1.0 - 1e-6 <= r.greedy2 <= 1.0 + 1e-6
        assert 0.0 <= r.isd <= 1.0 + 1e-6
        assert r.isd_log10 >= 0.0
        post = det.posterior()
        assert np.isfinite(post).all()


@settings(max_examples=40, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_config_scale_is_bounded_or_refused(scale: float) -> None:
    """Any scale either builds a detector whose uint8 evidence stays in float32, or is refused typed."""
    try:
        cfg = DetectorConfig(scale=scale)
    except SkysentryError:
        return
    assert math.isfinite(cfg.scale) and cfg.scale * 255 + 1 <= FLOAT32_MAX
