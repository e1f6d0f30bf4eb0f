"""The moving-horizon quadratic rate estimator against numpy.polyfit and closed-form rates."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skysentry import InvalidValueError, ShapeError
from skysentry.decide import RateEstimator


def polyfit_rates(t, v, n):
    """Reference: numpy.polyfit on every full window, derivative 2 a2 s_i + a1 at the newest sample
    (time centred on the newest sample for conditioning; the derivative is the same polynomial's)."""
    out = np.full(t.size, np.nan)
    for i in range(n - 1, t.size):
        s = t[i - n + 1 : i + 1] - t[i]
        a2, a1, _ = np.polyfit(s, v[i - n + 1 : i + 1], 2)
        out[i] = a1  # 2 a2 * 0 + a1
    return out


def test_equals_polyfit_irregular_stamps():
    rng = np.random.default_rng(0)
    t = 1000.0 + np.cumsum(rng.uniform(0.03, 0.11, 400))
    v = 50 * np.sin(t) + 3 * t + rng.normal(0, 0.5, t.size)
    est = RateEstimator(20)
    got = est.push_many(t, v)
    ref = polyfit_rates(t, v, 20)
    assert np.isnan(got[:19]).all()
    np.testing.assert_allclose(got[19:], ref[19:], rtol=1e-9, atol=1e-9 * np.abs(ref[19:]).max())


def test_push_and_push_many_agree():
    t = np.linspace(0, 5, 60)
    v = t**3
    a = RateEstimator(7)
    b = RateEstimator(7)
    one = [a.push(ti, vi) for ti, vi in zip(t, v, strict=True)]
    many = b.push_many(t, v)
    np.testing.assert_allclose([np.nan if r is None else r for r in one], many, rtol=1e-13)


def test_converges_to_closed_form_rate():
    # x = f X/Z of a straight-line intruder: closed-form dx/ds = -f X_a / (V_z t^2)
    f, xa, vz, tc = 600.0, 30.0, -60.0, 30.0
    errs = []
    for dt in (0.07, 0.035, 0.0175):
        s = np.arange(0.0, 20.0, dt)
        tt = tc - s
        x = f * xa / (-vz * tt)
        got = RateEstimator(20).push_many(s, x)
        exact = -f * xa / (vz * tt**2)
        errs.append((np.abs(got[19:] - exact[19:]) / exact[19:]).max())
    # lag of the fit is O((N dt)^2): halving dt quarters the error
    assert errs[0] < 1e-2
    assert errs[1] == pytest.approx(errs[0] / 4, rel=0.15)
    assert errs[2] == pytest.approx(errs[1] / 4, rel=0.15)


def test_gap_resets_window():
    est = RateEstimator(3, max_gap=0.5)
    assert est.push(0.0, 0.0) is None
    assert est.push(0.1, 1.0) is None
    assert est.push(0.2, 2.0) == pytest.approx(10.0)
    assert est.push(2.0, 3.0) is None  # gap of 1.8 s > 0.5 s: fresh window
    assert len(est) == 1
    assert est.push(2.1, 4.0) is None
    assert est.push(2.2, 5.0) == pytest.approx(10.0)


def test_no_gap_reset_by_default_uses_irregular_window():
    est = RateEstimator(3)
    for s in (0.0, 0.1, 2.0):
        r = est.push(s, 2.0 * s)
    assert r == pytest.approx(2.0)


times = st.lists(st.floats(0.01, 0.2), min_size=25, max_size=60).map(lambda d: np.cumsum(d))


@settings(max_examples=40, deadline=None)
@given(times, st.floats(-1e4, 1e4), st.integers(3, 20), st.integers(0, 2**31 - 1))
def test_shift_of_time_origin_does_not_change_rates(t, shift, n, seed):
    v = np.random.default_rng(seed).normal(0, 10, t.size)
    a = RateEstimator(n).push_many(t, v)
    b = RateEstimator(n).push_many(t + shift, v)
    scale = np.nanmax(np.abs(a)) + 1.0
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7 * scale)


@settings(max_examples=40, deadline=None)
@given(times, st.floats(0.01, 100.0), st.integers(3, 20), st.integers(0, 2**31 - 1))
def test_scaling_time_scales_rates(t, c, n, seed):
    v = np.random.default_rng(seed).normal(0, 10, t.size)
    a = RateEstimator(n).push_many(t, v)
    b = RateEstimator(n).push_many(c * t, v)
    scale = np.nanmax(np.abs(a)) + 1.0
    np.testing.assert_allclose(b, a / c, rtol=1e-6, atol=1e-7 * scale / c)


def test_bad_horizon():
    with pytest.raises(InvalidValueError, match="horizon"):
        RateEstimator(2)
    with pytest.raises(InvalidValueError, match="horizon"):
        RateEstimator(3.5)  # type: ignore[arg-type]


def test_bad_max_gap():
    with pytest.raises(InvalidValueError, match="max_gap"):
        RateEstimator(3, max_gap=0.0)


def test_time_not_increasing():
    est = RateEstimator(3)
    est.push(1.0, 0.0)
    with pytest.raises(InvalidValueError, match="t: time must be strictly increasing"):
        est.push(1.0, 0.0)
    with pytest.raises(InvalidValueError, match="t:"):
        est.push_many(np.array([2.0, 1.5]), np.array([0.0, 0.0]))


def test_nan_values():
    est = RateEstimator(3)
    with pytest.raises(InvalidValueError, match="value"):
        est.push(0.0, float("nan"))
    with pytest.raises(InvalidValueError, match="t"):
        est.push_many(np.array([np.nan]), np.array([0.0]))


def test_length_mismatch():
    with pytest.raises(ShapeError, match="value"):
        RateEstimator(3).push_many(np.arange(4.0), np.arange(3.0))


def test_native_rechecks():
    from skysentry import _core

    q = _core.QuadraticRate(3)
    q.push(0.0, 0.0)
    with pytest.raises(InvalidValueError, match="t"):
        q.push(0.0, 1.0)
    with pytest.raises(InvalidValueError, match="horizon"):
        _core.QuadraticRate(1)
